"""The spiking policies committed under policies/<name>/ load in one call and still walk on the env as it is."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from snnspec import policy as policy_io
from snnspec.sim.config import CommandConfig, EnvConfig
from snnspec.sim.env import QuadrupedEnv
from snnspec.train.walk_test import trunk_velocity

POLICIES = Path(__file__).resolve().parents[2] / "policies"
FOLDERS = sorted(p for p in POLICIES.iterdir() if (p / "weights.pt").is_file()) if POLICIES.is_dir() else []
#: falls allowed of the 16 where a committed contender is known to fall: the blind non-adaptive SNN (B0), the
#: baseline the adaptive policies are measured against, falls 2 of 80 robots at the reset perturbation in this
#: setting (seeds 777, 1, 2, 3, 4; its metrics.json), one of them here
FALLS_ALLOWED = {"sma_blind_nonplastic_cpu": 1}


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda p: p.name)
def test_a_committed_policy_walks_forward(folder: Path) -> None:
    """16 robots on a fresh seed, (0.5, 0, 0) for 8 s with noise and reset perturbation, no auto-reset: mean
    trunk-frame vx after 3 s >= 0.3 m/s and nobody falls (``FALLS_ALLOWED``: the known exceptions)."""
    pol = policy_io.load(folder)
    assert pol.spiking, "a policy folder here holds a spiking policy"
    frames = pol.net.META["inputs"].get("history", {}).get("history")  # an estimator-driven policy's window
    cfg = EnvConfig.from_dict({"commands": CommandConfig.fixed(0.5).__dict__, "privileged": policy_io.privileged_mode(folder),
                               **({"history_len": frames} if frames else {})})
    env = QuadrupedEnv(16, cfg, seed=777, auto_reset=False)
    obs, priv = env.reset()
    state = pol.init_state(16)
    vel = []
    with torch.no_grad():
        for t in range(400):
            action, state = pol.act(obs, priv, state, env.history if frames else None)
            obs, priv, *_ = env.step(action)
            if t >= 150:
                vel.append(trunk_velocity(env.sim))
    vx = float(np.mean(vel, axis=(0, 1))[0])
    falls = int(env.terminated_once.sum())
    env.close()
    assert falls <= FALLS_ALLOWED.get(folder.name, 0) and vx >= 0.3, (vx, falls)
