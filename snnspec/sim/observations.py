"""The 48-dimensional policy observation (legged_gym's layout and the paper's scales) and its noise.

    o = clip([v_b * 2.0, w_b * 0.25, g_b, cmd * (2.0, 2.0, 0.25), (q - q0) * 1.0, qdot * 0.05, a_prev], +-100)

v_b, w_b are the trunk's linear and angular velocity in the trunk frame, g_b the unit gravity vector in the
trunk frame ("projected gravity"). Noise U(-1, 1) * n_f * scale_f * level is added after scaling (the noise
amplitudes n_f are in physical units, as in the paper; legged_gym multiplies them by the same scales).
"""

from __future__ import annotations

import numpy as np

from snnspec.sim.config import NoiseConfig

LIN_VEL_SCALE = 2.0
ANG_VEL_SCALE = 0.25
DOF_POS_SCALE = 1.0
DOF_VEL_SCALE = 0.05

#: (name, size, scale) of every field, in order; a scale is a float or one float per component
OBS_FIELDS: list[tuple[str, int, float | tuple[float, ...]]] = [
    ("base_lin_vel", 3, LIN_VEL_SCALE),
    ("base_ang_vel", 3, ANG_VEL_SCALE),
    ("projected_gravity", 3, 1.0),
    ("commands", 3, (LIN_VEL_SCALE, LIN_VEL_SCALE, ANG_VEL_SCALE)),
    ("dof_pos", 12, DOF_POS_SCALE),
    ("dof_vel", 12, DOF_VEL_SCALE),
    ("actions", 12, 1.0),
]
OBS_DIM: int = sum(size for _, size, _ in OBS_FIELDS)
ACTION_DIM = 12


def heading(quat: np.ndarray) -> np.ndarray:
    """Yaw of the trunk's x axis in the world frame, atan2 of its world xy components (quat: w, x, y, z)."""
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    return np.arctan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))


def field_slices() -> dict[str, slice]:
    """Slice of each named field in the observation vector."""
    out, i = {}, 0
    for name, size, _ in OBS_FIELDS:
        out[name] = slice(i, i + size)
        i += size
    return out


def scale_vector() -> np.ndarray:
    """The 48 per-component scales."""
    return np.concatenate([np.broadcast_to(np.asarray(s, dtype=np.float64), (n,)) for _, n, s in OBS_FIELDS])


def noise_vector(cfg: NoiseConfig) -> np.ndarray:
    """Per-component uniform noise half-width, already multiplied by the observation scales."""
    phys = {
        "base_lin_vel": cfg.lin_vel,
        "base_ang_vel": cfg.ang_vel,
        "projected_gravity": cfg.gravity,
        "commands": 0.0,
        "dof_pos": cfg.dof_pos,
        "dof_vel": cfg.dof_vel,
        "actions": 0.0,
    }
    amp = np.concatenate([np.full(n, phys[name]) for name, n, _ in OBS_FIELDS])
    return amp * scale_vector() * (cfg.level if cfg.enabled else 0.0)


def quat_rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate world vectors ``v`` (N, 3) into the frames of unit quaternions ``q`` (N, 4), MuJoCo's (w, x, y, z):
    R(q)^T v = v (2w^2 - 1) - 2w (u x v) + 2u (u . v), with u the vector part."""
    w = q[:, :1]
    u = q[:, 1:]
    a = v * (2.0 * w * w - 1.0)
    b = np.cross(u, v) * (2.0 * w)
    c = u * (2.0 * np.sum(u * v, axis=1, keepdims=True))
    return a - b + c


def projected_gravity(q: np.ndarray) -> np.ndarray:
    """R(q)^T (0, 0, -1) without a general rotation: the third row of R^T times -1."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    out = np.empty((q.shape[0], 3))
    out[:, 0] = -2.0 * (x * z - w * y)
    out[:, 1] = -2.0 * (y * z + w * x)
    out[:, 2] = -(1.0 - 2.0 * (x * x + y * y))
    return out


def compute_observations(
    *,
    base_lin_vel: np.ndarray,
    base_ang_vel: np.ndarray,
    gravity: np.ndarray,
    commands: np.ndarray,
    dof_pos: np.ndarray,
    default_dof_pos: np.ndarray,
    dof_vel: np.ndarray,
    actions: np.ndarray,
    clip: float,
    noise: np.ndarray | None,
    rng: np.random.Generator | None,
) -> np.ndarray:
    """Assemble, scale, add noise (if ``noise`` is given) and clip; returns float32 (N, 48)."""
    n = base_lin_vel.shape[0]
    obs = np.empty((n, OBS_DIM))
    obs[:, 0:3] = base_lin_vel * LIN_VEL_SCALE
    obs[:, 3:6] = base_ang_vel * ANG_VEL_SCALE
    obs[:, 6:9] = gravity
    obs[:, 9:11] = commands[:, :2] * LIN_VEL_SCALE
    obs[:, 11] = commands[:, 2] * ANG_VEL_SCALE
    obs[:, 12:24] = (dof_pos - default_dof_pos) * DOF_POS_SCALE
    obs[:, 24:36] = dof_vel * DOF_VEL_SCALE
    obs[:, 36:48] = actions
    if noise is not None and rng is not None:
        obs += (2.0 * rng.random((n, OBS_DIM)) - 1.0) * noise
    np.clip(obs, -clip, clip, out=obs)
    return obs.astype(np.float32)
