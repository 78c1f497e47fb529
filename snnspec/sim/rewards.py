"""The paper's reward terms (legged_gym's definitions), each scaled by its coefficient times the policy dt.

With phi(e) = exp(-||e||^2 / sigma), sigma = 0.25, and dt = 0.02 s the policy step:

    tracking_lin_vel   1.0    phi(cmd_xy - v_xy)                  (legged_gym tracks the xy components)
    tracking_ang_vel   0.5    phi(cmd_yaw - w_z)
    lin_vel_z         -2.0    v_z^2                               (the "ninth term"; legged_gym's base config)
    ang_vel_xy        -0.05   ||w_xy||^2
    torques           -2e-4   ||tau||^2                           (tau after the clip, last substep)
    dof_acc           -2.5e-7 ||(qdot_t - qdot_{t-1}) / dt||^2
    action_rate       -0.01   ||a_t - a_{t-1}||^2
    collision         -1.0    number of thigh and calf geoms in contact (net force > 0.1 N)
    feet_air_time      1.0    sum_f (t_air,f - 0.5) at each touchdown, only when ||cmd_xy|| > 0.1

Each term r_i = scale_i * dt * raw_i (legged_gym multiplies every scale by dt); the total sum_i r_i is
clipped at 0 when ``only_positive_rewards`` is set. A zero scale removes the term. The coefficients listed
are the defaults (``RewardConfig``); all nine are on by default.
"""

from __future__ import annotations

import numpy as np

from snnspec.sim.config import RewardConfig

REWARD_TERMS: tuple[str, ...] = (
    "tracking_lin_vel",
    "tracking_ang_vel",
    "lin_vel_z",
    "ang_vel_xy",
    "torques",
    "dof_acc",
    "action_rate",
    "collision",
    "feet_air_time",
)


def active_terms(cfg: RewardConfig) -> tuple[str, ...]:
    return tuple(t for t in REWARD_TERMS if getattr(cfg, t) != 0.0)


def update_feet_air_time(
    air_time: np.ndarray, last_contact: np.ndarray, contact: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Advance the per-foot air timers in place; returns (air time at touchdown (0 elsewhere), first_contact).

    A foot counts as in contact if it touches now or touched at the previous step (legged_gym's filter
    against flickering contacts); its timer is credited at the first contact and then reset.
    """
    contact_filt = contact | last_contact
    last_contact[:] = contact
    first_contact = (air_time > 0.0) & contact_filt
    air_time += dt
    at_touchdown = np.where(first_contact, air_time, 0.0)
    air_time[contact_filt] = 0.0
    return at_touchdown, first_contact


def compute_rewards(
    cfg: RewardConfig,
    dt: float,
    *,
    commands: np.ndarray,
    base_lin_vel: np.ndarray,
    base_ang_vel: np.ndarray,
    torques: np.ndarray,
    dof_vel: np.ndarray,
    last_dof_vel: np.ndarray,
    actions: np.ndarray,
    last_actions: np.ndarray,
    n_collisions: np.ndarray,
    air_time_at_touchdown: np.ndarray,
    first_contact: np.ndarray,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Returns (total (N,), {term: scaled value (N,)}) for the active terms."""
    terms: dict[str, np.ndarray] = {}
    sigma = cfg.tracking_sigma
    if cfg.tracking_lin_vel:
        err = np.sum(np.square(commands[:, :2] - base_lin_vel[:, :2]), axis=1)
        terms["tracking_lin_vel"] = np.exp(-err / sigma)
    if cfg.tracking_ang_vel:
        terms["tracking_ang_vel"] = np.exp(-np.square(commands[:, 2] - base_ang_vel[:, 2]) / sigma)
    if cfg.lin_vel_z:
        terms["lin_vel_z"] = np.square(base_lin_vel[:, 2])
    if cfg.ang_vel_xy:
        terms["ang_vel_xy"] = np.sum(np.square(base_ang_vel[:, :2]), axis=1)
    if cfg.torques:
        terms["torques"] = np.sum(np.square(torques), axis=1)
    if cfg.dof_acc:
        terms["dof_acc"] = np.sum(np.square((dof_vel - last_dof_vel) / dt), axis=1)
    if cfg.action_rate:
        terms["action_rate"] = np.sum(np.square(actions - last_actions), axis=1)
    if cfg.collision:
        terms["collision"] = n_collisions.astype(np.float64)
    if cfg.feet_air_time:
        air = np.sum(np.where(first_contact, air_time_at_touchdown - cfg.air_time_target, 0.0), axis=1)
        moving = np.linalg.norm(commands[:, :2], axis=1) > cfg.air_time_min_command
        terms["feet_air_time"] = air * moving
    total = np.zeros(commands.shape[0])
    for name, raw in terms.items():
        scaled = raw * (getattr(cfg, name) * dt)
        terms[name] = scaled
        total += scaled
    if cfg.only_positive_rewards:
        np.maximum(total, 0.0, out=total)
    return total, terms
