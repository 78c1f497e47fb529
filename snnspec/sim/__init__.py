"""The paper's quadruped in MuJoCo: a batched, domain-randomised A1-class environment.

Modules: ``robot`` (the MJCF asset and its layout), ``terrain`` (Perlin heightfields), ``observations``,
``rewards``, ``randomization`` (per-robot parameters and the privileged vector), ``engine`` (the NumPy core on
``mujoco.rollout``), ``env`` (torch tensors), ``gym_adapter`` (Gymnasium), ``render`` (MP4/GIF).

Importing this package is cheap: nothing heavy is imported until a name below is used
(torch only by ``QuadrupedEnv``; mujoco by the engine).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__all__ = [
    "ACTION_DIM",
    "EnvConfig",
    "OBS_DIM",
    "OBS_FIELDS",
    "PRIVILEGED_DIM",
    "PRIVILEGED_FIELDS",
    "QuadrupedEnv",
    "QuadrupedSim",
    "QuadrupedVectorEnv",
    "SingleQuadrupedEnv",
    "record_rollout",
]

_WHERE = {
    "EnvConfig": "snnspec.sim.config",
    "OBS_FIELDS": "snnspec.sim.observations",
    "OBS_DIM": "snnspec.sim.observations",
    "ACTION_DIM": "snnspec.sim.observations",
    "PRIVILEGED_DIM": "snnspec.sim.randomization",
    "PRIVILEGED_FIELDS": "snnspec.sim.randomization",
    "QuadrupedSim": "snnspec.sim.engine",
    "QuadrupedEnv": "snnspec.sim.env",
    "QuadrupedVectorEnv": "snnspec.sim.gym_adapter",
    "SingleQuadrupedEnv": "snnspec.sim.gym_adapter",
    "record_rollout": "snnspec.sim.render",
}

if TYPE_CHECKING:  # pragma: no cover
    from snnspec.sim.config import EnvConfig
    from snnspec.sim.engine import QuadrupedSim
    from snnspec.sim.env import QuadrupedEnv
    from snnspec.sim.gym_adapter import QuadrupedVectorEnv, SingleQuadrupedEnv
    from snnspec.sim.observations import ACTION_DIM, OBS_DIM, OBS_FIELDS
    from snnspec.sim.randomization import PRIVILEGED_DIM, PRIVILEGED_FIELDS
    from snnspec.sim.render import record_rollout


def __getattr__(name: str) -> Any:
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(f"module 'snnspec.sim' has no attribute {name!r}")
    return getattr(importlib.import_module(mod), name)
