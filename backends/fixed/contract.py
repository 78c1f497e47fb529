"""The fixed-point backend behind the backend contract (``snnspec/backend.py``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any


class QuantisationWarning(UserWarning):
    """A rule or model term that the fixed-point formats of the spec make ineffective or inexact."""


class FixedBackend:
    name = "fixed"
    summary = "integer NumPy code with the bit widths the spec declares (and its float64 reference)"
    package = Path(__file__).parent

    def split_options(self, ir: Any, options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
        """Generation: ``mode`` ("fixed", or "float": the float64 NumPy reference), ``constants`` (float mode),
        ``array`` ("numpy"; "torch": the same integer program on int64 tensors; "qat": on float64 tensors with
        straight-through rounding, an nn.Module for QAT). No model options."""
        from snnspec.backends.fixed.lower import profile_key

        options = dict(options)
        gen: dict[str, Any] = {"mode": options.pop("mode", "fixed"), "profile": profile_key(ir)}  # the profile: in the cache key
        if "constants" in options:
            gen["constants"] = options.pop("constants")
        array = options.pop("array", "numpy")
        if array != "numpy":  # only named when not the default: the NumPy target's cache key is unchanged
            gen["array"] = array
        if options:
            raise TypeError(f"unknown options {sorted(options)}")
        return gen, {}

    def generate(self, ir: Any, digest: str = "", **options: Any) -> str:
        from snnspec.backends.fixed.lower import generate, profile_key

        options.setdefault("profile", profile_key(ir))  # generate_code(ir, "fixed") without load's options
        return generate(ir, digest=digest, **options)

    def build(self, module: Any, ir: Any, device: Any, seed: int, **options: Any) -> Any:
        import warnings

        if module.Network.META.get("mode") == "fixed":
            from snnspec.backends.fixed.quant_check import warnings_of

            for message in warnings_of(ir, module.Network.META["formats"]):
                warnings.warn(message, QuantisationWarning, stacklevel=3)
        return module.Network(seed=seed)

    def warnings(self, ir: Any) -> list[str]:
        """What quantisation silently breaks in ``ir`` (``quant_check.py``): increments that round to zero,
        decays that round to 1, time constants moved by more than 1 %."""
        from snnspec.backends.fixed.quant_check import warnings_of

        return warnings_of(ir)

    def compile_outputs(self, ir: Any, folder: Path) -> list[Path]:
        """The quantisation report of a calibration run (NumPy)."""
        import warnings

        from snnspec.backends.fixed.runtime import write_report

        with warnings.catch_warnings():  # the calibration run loads the model: its warnings are printed by compile
            warnings.simplefilter("ignore", QuantisationWarning)
            return write_report(ir, folder)


BACKEND = FixedBackend()
