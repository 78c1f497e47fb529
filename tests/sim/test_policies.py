"""The trained policies committed under policies/ still do what their sidecar says, on the env as it is."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from snnspec.sim.config import CommandConfig, EnvConfig
from snnspec.sim.env import QuadrupedEnv
from snnspec.sim.observations import quat_rotate_inverse
from snnspec.sim.rsl_rl_env import load_actor

POLICIES = Path(__file__).resolve().parents[2] / "policies"


@pytest.mark.parametrize("path", sorted(POLICIES.glob("*.pt")), ids=lambda p: p.stem)
def test_a_committed_mlp_walks_its_command(path: Path) -> None:
    """32 robots on a fresh seed, the sidecar's command for 6 s, noise and reset perturbation on, no auto-reset:
    mean trunk-frame vx over the last 3 s at least the sidecar's ``min_vx`` and nobody falls."""
    meta = json.loads(path.with_suffix(".json").read_text())
    actor = load_actor(path)
    cfg = EnvConfig.from_dict({"commands": CommandConfig.fixed(*meta["command"]).__dict__})
    env = QuadrupedEnv(32, cfg, seed=777, auto_reset=False)
    obs, _ = env.reset()
    vel = []
    with torch.inference_mode():
        for t in range(300):
            obs, *_ = env.step(actor(obs))
            if t >= 150:
                vel.append(quat_rotate_inverse(env.sim.qpos[:, 3:7], env.sim.qvel[:, 0:3]))
    vx = float(np.mean(vel, axis=(0, 1))[0])
    falls = int(env.terminated_once.sum())
    env.close()
    assert falls == 0 and vx >= meta["min_vx"], (vx, falls)
