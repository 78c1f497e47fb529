"""The A1-class quadruped model: loading the shipped MJCF, swapping in a heightfield, indices into MuJoCo's
state and sensor arrays, and the control-vector layout that carries per-robot PD gains.

Actuation (see ``assets/a1.xml``): per joint three affine actuators whose forces add up and are clamped by
the joint's ``actuatorfrcrange`` (+-33.5 N m), giving exactly

    tau = clip(g * (Kp * (q* - q) - Kd * qdot), -33.5, 33.5)

in every physics substep, with ctrl = [g*Kp*q* (12), g*Kp (12), g*Kd (12)]. So robots with different motor
gains, Kp and Kd share one MjModel; only friction needs a model of its own (``ModelBank``).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import mujoco
import numpy as np

from snnspec.sim.terrain import Heightfield

LEGS: tuple[str, ...] = ("FL", "FR", "RL", "RR")
JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{part}_joint" for leg in LEGS for part in ("hip", "thigh", "calf"))
NUM_JOINTS = 12
NUM_CTRL = 3 * NUM_JOINTS
TORQUE_LIMIT = 33.5
#: legged_gym's A1 default joint angles (the action offset q0): hip +-0.1, thigh 0.8 front / 1.0 rear, calf -1.5
DEFAULT_JOINT_POS = np.array([0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5])
CONTACT_GEOMS: tuple[str, ...] = (
    ("trunk",) + tuple(f"{leg}_thigh" for leg in LEGS) + tuple(f"{leg}_calf" for leg in LEGS)
    + tuple(f"{leg}_foot" for leg in LEGS)
)
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def asset_path() -> str:
    return str(resources.files("snnspec.sim") / "assets" / "a1.xml")


@dataclass(frozen=True)
class Layout:
    """Offsets into the FULLPHYSICS state vector and the sensordata vector."""

    nstate: int
    nsensor: int
    qpos: slice  # [x y z qw qx qy qz joints(12)]
    qvel: slice  # [v_world(3) omega_body(3) joint vel(12)]
    torque: slice  # 12 joint actuator forces (after the clamp)
    contact_found: np.ndarray  # (13,) sensordata index of "found" per CONTACT_GEOMS
    contact_force: np.ndarray  # (13, 3) sensordata indices of the net force per CONTACT_GEOMS
    joint_range: np.ndarray  # (12, 2)
    key_qpos: np.ndarray  # standing keyframe qpos


def layout_of(model: mujoco.MjModel) -> Layout:
    nq, nv = model.nq, model.nv
    nstate = mujoco.mj_stateSize(model, STATE_SPEC)
    t0 = model.sensor(f"{JOINT_NAMES[0][:-6]}_torque").adr[0]
    found, force = [], []
    for g in CONTACT_GEOMS:
        adr = int(model.sensor(f"{g}_contact").adr[0])
        found.append(adr)
        force.append([adr + 1, adr + 2, adr + 3])
    jr = np.array([model.joint(j).range for j in JOINT_NAMES])
    return Layout(
        nstate=nstate,
        nsensor=model.nsensordata,
        qpos=slice(1, 1 + nq),
        qvel=slice(1 + nq, 1 + nq + nv),
        torque=slice(int(t0), int(t0) + NUM_JOINTS),
        contact_found=np.array(found),
        contact_force=np.array(force),
        joint_range=jr,
        key_qpos=model.key("stand").qpos.copy(),
    )


def load_model(heightfield: Heightfield | None = None) -> mujoco.MjModel:
    """The shipped A1 on a plane, or on ``heightfield`` (with the plane kept below it, past its edges)."""
    if heightfield is None:
        return mujoco.MjModel.from_xml_path(asset_path())
    spec = mujoco.MjSpec.from_file(asset_path())
    h = heightfield.heights
    lo, hi = float(h.min()), float(h.max())
    span = max(hi - lo, 1e-6)
    hx, hy = heightfield.half_extent
    normalised = ((h - lo) / span).astype(np.float32)
    spec.add_hfield(
        name="terrain", nrow=heightfield.nrow, ncol=heightfield.ncol, size=[hx, hy, span, 0.1],
        userdata=normalised.ravel().tolist(),
    )
    floor = spec.geom("floor")
    floor.pos = [0.0, 0.0, lo]
    spec.worldbody.add_geom(
        name="terrain",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="terrain",
        pos=[0.0, 0.0, lo],
        contype=0,
        conaffinity=1,
        condim=3,
        friction=[1.0, 0.005, 0.0001],
        rgba=[0.45, 0.42, 0.36, 1.0],
    )
    return spec.compile()


def set_friction(model: mujoco.MjModel, friction: float) -> None:
    """Sliding friction of every geom; MuJoCo takes the max of the two geoms, so contacts see ``friction``."""
    model.geom_friction[:, 0] = friction


class ModelBank:
    """One MjModel per distinct (quantised) friction value, created on demand from a base model."""

    def __init__(self, base: mujoco.MjModel, resolution: float) -> None:
        self.base = base
        self.resolution = resolution
        self._models: dict[int, mujoco.MjModel] = {}

    def key(self, friction: float) -> int:
        return int(round(friction / self.resolution))

    def quantise(self, friction: np.ndarray) -> np.ndarray:
        return np.round(np.asarray(friction) / self.resolution) * self.resolution

    def get(self, friction: float) -> mujoco.MjModel:
        k = self.key(friction)
        m = self._models.get(k)
        if m is None:
            m = _copy_model(self.base)
            set_friction(m, k * self.resolution)
            self._models[k] = m
        return m

    def __len__(self) -> int:
        return len(self._models)


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    import copy

    return copy.copy(model)
