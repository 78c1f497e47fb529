"""The ``quantization:`` section of a spec: fixed-point formats per variable class, rounding and overflow.

A profile says, per class of variable (inputs, weights, membrane, traces, eligibility traces, modulators,
outputs, tensor parameters, constants, tabulated schedules), how many bits a value has, how many of them
are fractional and whether it is signed; how right shifts round (``floor``, ``nearest`` or ``stochastic``
from a seeded counter-based hash) and what happens when an assignment leaves the representable range
(``saturate``, ``wrap`` or ``error``). A spec may name a base profile (``use: loihi`` reads
``specs/lib/quant/loihi.yaml``) and override any field; ``variables`` overrides single variables by their
network name (``h1.v``, ``plastic.E_plus``, ``plastic.W``, ``obs``).

The semantics the fixed-point backend gives these numbers are in ``docs/fixed-backend.md``.
"""

from __future__ import annotations

from pathlib import Path as FsPath
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from snnspec.spec.models import Model, Name

Rounding = Literal["floor", "nearest", "stochastic"]
Overflow = Literal["saturate", "wrap", "error"]
Storage = Literal["int8", "int16", "int32", "int64"]
STORAGE_BITS = {"int8": 8, "int16": 16, "int32": 32, "int64": 64}
#: the variable classes of a profile, in the order the report lists them
CLASSES = ("input", "weight", "plastic_weight", "membrane", "current", "trace", "eligibility", "modulator",
           "output", "parameter", "constant", "schedule")


class Format(Model):
    """A fixed-point format: the integer x represents x / 2**frac. ``frac`` left out (on weights, tensor
    parameters and schedules) means a shared exponent chosen at compile time from the largest magnitude the
    initialisation can draw, so the values use all ``bits``. ``storage`` is the container the value must fit."""

    bits: Annotated[int, Field(ge=1, le=64)]
    frac: Annotated[int, Field(ge=-32, le=62)] | None = None
    signed: bool = True
    overflow: Overflow | None = None
    storage: Storage | None = None

    @model_validator(mode="after")
    def _fits(self) -> "Format":
        if self.storage is not None and self.bits > STORAGE_BITS[self.storage]:
            raise ValueError(f"a {self.bits}-bit value does not fit its {self.storage} storage "
                             f"(at most {STORAGE_BITS[self.storage]} bits)")
        if self.bits > 63 and self.signed is False:
            raise ValueError("an unsigned value has at most 63 bits (the backend computes in int64)")
        return self


class Quantization(Model):
    """A quantisation profile (see the module docstring). Every class format is optional here; the
    resolved profile (base profile plus these overrides) must give them all."""

    use: Name | None = Field(None, description="base profile: specs/lib/quant/<use>.yaml (default loihi)")
    doc: str = ""
    rounding: Rounding | None = None
    overflow: Overflow | None = None
    seed: Annotated[int, Field(ge=0, lt=2**31)] | None = None
    t_max: Annotated[int, Field(ge=1, le=1_000_000)] | None = Field(
        None, description="schedules in t are tabulated for t = 1..t_max and held at t_max beyond")
    blas: bool | None = Field(None, description="integer matrix products through float64 BLAS where provably exact "
                              "(default true); false: int64 matmul")
    input: Format | None = None
    weight: Format | None = None
    plastic_weight: Format | None = None
    membrane: Format | None = None
    current: Format | None = None
    trace: Format | None = None
    eligibility: Format | None = None
    modulator: Format | None = None
    output: Format | None = None
    parameter: Format | None = None
    constant: Format | None = None
    schedule: Format | None = None
    variables: dict[str, Format] = {}


def profile_dir() -> FsPath:
    from snnspec.spec.loader import library_root

    return library_root() / "lib" / "quant"


def resolve_profile(spec: Any) -> tuple[dict[str, Any], Any, tuple]:
    """The resolved profile of a loaded spec as a plain dict, with the source and path to report errors at.

    The root file's ``quantization`` (if any) is applied over its base profile (``use``, default ``loihi``)."""
    from snnspec.spec.loader import parse_file

    own: Quantization | None = getattr(spec.root, "quantization", None)
    base_name = (own.use if own is not None else None) or "loihi"
    path = profile_dir() / f"{base_name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in profile_dir().glob("*.yaml"))
        from snnspec.errors import did_you_mean

        raise spec.src.error(("quantization", "use"), f"unknown quantisation profile '{base_name}'"
                             f"{did_you_mean(base_name, known)} (profiles: {', '.join(known)})")
    base_model, base_src = parse_file(path)
    base = base_model.quantization
    if base is None:
        raise base_src.error((), "a quantisation profile file needs a 'quantization' section")
    out: dict[str, Any] = {}
    for layer in (base, own):
        if layer is None:
            continue
        for key in layer.model_fields_set:
            val = getattr(layer, key)
            if key == "variables":
                out.setdefault("variables", {}).update(val)
            elif key not in ("use", "doc"):
                out[key] = val
    src, where = (spec.src, ("quantization",)) if own is not None else (base_src, ("quantization",))
    missing = [c for c in ("rounding", "overflow", "seed", "t_max", *CLASSES) if c not in out]
    if missing:
        raise src.error(where, f"the quantisation profile leaves out {', '.join(missing)}", key=True)
    out.setdefault("variables", {})
    return out, src, where


__all__ = ["CLASSES", "Format", "Quantization", "resolve_profile", "STORAGE_BITS"]
