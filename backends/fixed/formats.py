"""Fixed-point formats: a value ``x`` stands for ``x / 2**frac`` in ``bits`` bits (``Fmt``), and the
profile that hands every variable its format from the spec's ``quantization`` section (``Profile``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from snnspec.ir.build import IR
from snnspec.spec.quant import resolve_profile

# ----------------------------------------------------------------------------------------- formats
@dataclass(frozen=True)
class Fmt:
    """A resolved variable format: ``bits`` (with the sign bit when ``signed``), ``frac``, overflow policy."""

    bits: int
    frac: int
    signed: bool
    overflow: str
    cls: str

    @property
    def lo(self) -> int:
        return -(1 << (self.bits - 1)) if self.signed else 0

    @property
    def hi(self) -> int:
        return (1 << (self.bits - 1)) - 1 if self.signed else (1 << self.bits) - 1

    @property
    def mag(self) -> int:
        return self.bits - 1 if self.signed else self.bits

    def to_dict(self) -> dict[str, Any]:
        return {"class": self.cls, "bits": self.bits, "frac": self.frac, "signed": self.signed,
                "overflow": self.overflow, "lo": self.lo, "hi": self.hi}


def int_bits(bound: float) -> int:
    """Integer bits e with bound < 2**e (0 for a zero bound)."""
    if bound <= 0 or not math.isfinite(bound):
        return 0
    return math.floor(math.log2(bound)) + 1


def init_bound(init: Any, fan_in: int = 1) -> float:
    """The largest magnitude an init can draw (normal: |mean| + 4 std; beyond that saturates)."""
    a, s = init.args, abs(float(init.scale))
    if init.dist == "constant":
        return abs(a["value"]) * s
    if init.dist == "uniform":
        return max(abs(a["low"]), abs(a["high"])) * s
    if init.dist == "normal":
        return (abs(a["mean"]) + 4 * abs(a["std"])) * s
    return float(a.get("gain", 1.0)) / math.sqrt(max(fan_in, 1)) * s


class Profile:
    """The resolved profile of a network and the format of each of its variables."""

    def __init__(self, ir: IR) -> None:
        self.data, self.src, self.where = resolve_profile(ir.spec)
        self.rounding: str = self.data["rounding"]
        self.overflow: str = self.data["overflow"]
        self.seed: int = self.data["seed"]
        self.t_max: int = self.data["t_max"]
        self.const_bits: int = self.data["constant"].bits
        self.used: dict[str, Fmt] = {}
        self.float_constants = "exact"
        self.array = "numpy"  # the target of the generated module: numpy, or torch (int64 tensors, same integers)

    def fmt(self, key: str, cls: str, bound: float | None = None, register: bool = True) -> Fmt:
        f = self.data["variables"].get(key) or self.data[cls]
        frac = f.frac
        if frac is None:
            frac = (f.bits - 1 if f.signed else f.bits) - int_bits(bound if bound is not None else 1.0)
        out = Fmt(f.bits, frac, f.signed, f.overflow or self.overflow, cls)
        if register:
            self.used[key] = out
        return out

    def check_variables(self) -> None:
        for key in self.data["variables"]:
            if key not in self.used:
                from snnspec.errors import did_you_mean

                raise self.src.error(self.where + ("variables", key), f"unknown variable '{key}' in the quantisation "
                                     f"profile{did_you_mean(key, self.used)}", key=True)
