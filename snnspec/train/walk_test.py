"""The walk test: does the deterministic policy walk straight ahead?

``robots`` robots on flat ground, a held-out seed, the command fixed to ``command`` (default 0.5 m/s forward,
vy = yaw = 0) for ``seconds`` without auto-reset, sensor noise and reset perturbation as in training; the
score is the mean noise-free trunk-frame forward velocity after ``skip_s``. It *walks* when the score reaches
``min_vx`` and no robot terminated (fell) at any time.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from snnspec.sim.config import CommandConfig, EnvConfig
from snnspec.sim.observations import quat_rotate_inverse


def trunk_velocity(sim: Any) -> np.ndarray:
    """(N, 3) noise-free linear velocity of each trunk in its own frame."""
    return quat_rotate_inverse(sim.qpos[:, 3:7], sim.qvel[:, 0:3])


def eval_config(env: EnvConfig, command: tuple[float, float, float]) -> EnvConfig:
    """The phase's environment on flat ground with one fixed command."""
    data = env.to_dict()
    data["commands"] = CommandConfig.fixed(*command).__dict__
    data["terrain"] = {**data["terrain"], "preset": "flat"}
    return EnvConfig.from_dict(data)


@torch.no_grad()
def walk_test(policy: Any, env: EnvConfig, settings: Any) -> dict[str, Any]:
    """Run the test (``settings``: a ``WalkTest``) with ``policy`` (an ``ActorCritic``); returns
    {"vx", "vy", "falls", "walks"}."""
    from snnspec.sim.env import QuadrupedEnv

    cfg = eval_config(env, tuple(settings.command))
    robots = settings.robots
    sim_env = QuadrupedEnv(robots, cfg, seed=settings.seed, auto_reset=False)
    try:
        obs, priv = sim_env.reset()
        state = policy.init_state(robots)
        steps = max(1, int(round(settings.seconds / sim_env.dt)))
        skip = min(int(round(settings.skip_s / sim_env.dt)), steps - 1)
        vel = []
        dev = policy.device
        history = policy.reads_history
        for t in range(steps):
            action, state = policy.act(obs.to(dev), priv.to(dev), state, sim_env.history.to(dev) if history else None)
            obs, priv, *_ = sim_env.step(action.to("cpu"))
            if t >= skip:
                vel.append(trunk_velocity(sim_env.sim))
        falls = int(sim_env.terminated_once.sum())
    finally:
        sim_env.close()
    v = np.mean(vel, axis=(0, 1))
    vx = float(v[0])
    return {"vx": round(vx, 4), "vy": round(float(v[1]), 4), "falls": falls,
            "walks": bool(vx >= settings.min_vx and falls == 0)}
