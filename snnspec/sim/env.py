"""Torch-native batched environment for the trainer: tensors in, tensors out.

    env = QuadrupedEnv(num_envs=1024, cfg=EnvConfig(), seed=0, device="cpu")
    obs, priv = env.reset()                                  # (N, 48), (N, PRIVILEGED_DIM)
    obs, priv, reward, terminated, truncated, info = env.step(actions)   # actions (N, 12)

Robots whose episode ended are reset inside ``step`` (same-step auto-reset): the returned ``obs``/``priv``
rows already belong to the new episode, and ``info["final_obs"]``/``info["final_priv"]`` (present when any
robot finished) hold the last observation of the finished episode in those rows. ``truncated`` flags
time-outs (the trainer bootstraps on them), ``terminated`` trunk contacts and flips; never both.
``info["reward_terms"]`` maps each active reward term to its (N,) scaled contribution.
``auto_reset=False`` (evaluations) leaves finished robots running where they are; ``env.terminated_once``
flags the robots that terminated since their last reset. ``env.set_commands`` and ``env.set_parameters`` change
chosen robots' command or (motor gain, Kp, Kd, friction) mid-episode, until their next reset.
``env.history`` is (N, history_len, 60): the last (observation, action) pairs, newest last; a pair is the
observation a policy saw and the action it took from it; zeros before the episode's first step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from snnspec.sim.config import EnvConfig
from snnspec.sim.engine import ACTION_DIM, HISTORY_DIM, OBS_DIM, QuadrupedSim
from snnspec.sim.randomization import PRIVILEGED_DIM


class QuadrupedEnv:
    """Batched A1 environment (``QuadrupedSim``) behind a torch interface."""

    obs_dim = OBS_DIM
    action_dim = ACTION_DIM
    privileged_dim = PRIVILEGED_DIM
    history_dim = HISTORY_DIM

    def __init__(
        self,
        num_envs: int,
        cfg: EnvConfig | None = None,
        seed: int = 0,
        device: str | torch.device = "cpu",
        *,
        auto_reset: bool = True,
    ) -> None:
        self.sim = QuadrupedSim(num_envs, cfg, seed, auto_reset=auto_reset)
        self.cfg = self.sim.cfg
        self.num_envs = num_envs
        self.device = torch.device(device)
        self.dt = self.sim.dt
        self.max_episode_steps = self.sim.max_episode_steps

    def _t(self, a: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(a)).to(self.device)

    def reset(self) -> tuple[torch.Tensor, torch.Tensor]:
        obs, priv = self.sim.reset()
        return self._t(obs), self._t(priv)

    def step(
        self, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, dict[str, Any]]:
        a = actions.detach().to("cpu", torch.float64).numpy() if isinstance(actions, torch.Tensor) else actions
        r = self.sim.step(a)
        info: dict[str, Any] = {}
        for key, value in r.info.items():
            if key == "reward_terms":
                info[key] = {k: self._t(v.astype(np.float32)) for k, v in value.items()}
            elif key == "done_ids":
                info[key] = self._t(value)
            elif value.dtype == np.float64:
                info[key] = self._t(value.astype(np.float32))
            else:
                info[key] = self._t(value)
        return (
            self._t(r.obs), self._t(r.priv), self._t(r.reward), self._t(r.terminated), self._t(r.truncated), info,
        )

    @property
    def history(self) -> torch.Tensor:
        """(N, history_len, 48 + 12) copy of the (observation, action) history."""
        return self._t(self.sim.history.copy())

    @property
    def privileged(self) -> torch.Tensor:
        return self._t(self.sim.priv.copy())

    @property
    def parameters(self) -> torch.Tensor:
        """(N, 4) raw (motor gain, Kp, Kd, friction) in physical units."""
        return self._t(self.sim.params.astype(np.float32))

    @property
    def commands(self) -> torch.Tensor:
        """(N, 3) current (vx, vy, yaw rate) commands."""
        return self._t(self.sim.commands.astype(np.float32))

    @property
    def terminated_once(self) -> torch.Tensor:
        """(N,) bool: the robot terminated at least once since its last reset (for runs without auto-reset)."""
        return self._t(self.sim.terminated_once.copy())

    @property
    def observations(self) -> torch.Tensor:
        """(N, 48) the current observation (after any ``set_commands``)."""
        return self._t(self.sim.obs.copy())

    def set_commands(self, env_ids: torch.Tensor | np.ndarray, commands: torch.Tensor | np.ndarray) -> None:
        """Set (vx, vy, yaw rate) for robots ``env_ids`` (one row, or one per robot) until their next reset."""
        self.sim.set_commands(_np(env_ids), _np(commands))

    def set_parameters(self, env_ids: torch.Tensor | np.ndarray, params: torch.Tensor | np.ndarray) -> None:
        """Set exact (motor gain, Kp, Kd, friction) for robots ``env_ids`` until their next reset."""
        self.sim.set_parameters(_np(env_ids), _np(params))

    def snapshot(self) -> dict[str, Any]:
        """Everything needed to continue this env bit for bit (``QuadrupedSim.snapshot``)."""
        return self.sim.snapshot()

    def restore(self, snap: dict[str, Any]) -> None:
        self.sim.restore(snap)

    def close(self) -> None:
        self.sim.close()


def _np(x: torch.Tensor | np.ndarray) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)
