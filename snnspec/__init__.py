"""snnspec: a declarative, spec-driven compiler for spiking neural networks with on-line plasticity.

A spec (YAML) names neuron models, plasticity rules and a network; ``load_spec`` reads it with located
errors, ``build_ir`` turns it into a networkx graph and runs the passes. Importing this package stays
cheap: torch and mujoco are imported only by the backends, the simulator and the trainer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"
__all__ = ["SpecError", "load_spec", "build_ir", "load", "__version__"]

if TYPE_CHECKING:  # pragma: no cover
    from snnspec.errors import SpecError
    from snnspec.api import load
    from snnspec.ir.build import build_ir
    from snnspec.spec.loader import load_spec


def __getattr__(name: str) -> Any:
    if name == "SpecError":
        from snnspec.errors import SpecError

        return SpecError
    if name == "load_spec":
        from snnspec.spec.loader import load_spec

        return load_spec
    if name == "load":
        from snnspec.api import load

        return load
    if name == "build_ir":
        from snnspec.ir.build import build_ir

        return build_ir
    raise AttributeError(f"module 'snnspec' has no attribute {name!r}")
