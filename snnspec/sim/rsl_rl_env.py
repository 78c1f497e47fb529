"""rsl_rl adapter: ``QuadrupedEnv`` as an rsl_rl ``VecEnv`` (rsl-rl-lib >= 3, observations as a TensorDict).

    from rsl_rl.runners import OnPolicyRunner
    env = RslRlVecEnv(num_envs=1024, cfg=EnvConfig(), seed=0)
    train_cfg["obs_groups"] = RslRlVecEnv.OBS_GROUPS          # actor: policy; critic: policy + privileged
    OnPolicyRunner(env, train_cfg, log_dir, device="cpu").learn(300)

Observation groups: ``policy`` is the 48-dim observation, ``privileged`` the normalised e(t) (4). ``step``
returns ``(obs, rewards, dones, extras)`` with ``extras["time_outs"]`` (truncations, which rsl_rl bootstraps
with gamma * V) and ``extras["log"]`` (the mean of each reward term this step, keys ``/reward/<term>``, and the
mean yaw and forward-velocity commands). ``episode_length_buf`` reads and writes the simulator's per-robot
step counter, so rsl_rl's ``init_at_random_ep_len`` staggers the robots' time-outs as in legged_gym.

The adapter duck-types rsl_rl's ``VecEnv`` (no import of rsl_rl); it needs ``tensordict``, which rsl-rl-lib
depends on (``pip install rsl-rl-lib``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from snnspec.sim.config import EnvConfig
from snnspec.sim.env import QuadrupedEnv


def _tensordict() -> Any:
    try:
        from tensordict import TensorDict
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError(
            "snnspec.sim.rsl_rl_env needs tensordict (installed with rsl-rl-lib: pip install rsl-rl-lib)"
        ) from exc
    return TensorDict


class RslRlVecEnv:
    """The batched A1 behind rsl_rl's ``VecEnv`` interface; see the module docstring."""

    OBS_GROUPS: dict[str, list[str]] = {"actor": ["policy"], "critic": ["policy", "privileged"]}

    def __init__(
        self,
        num_envs: int | None = None,
        cfg: EnvConfig | None = None,
        seed: int = 0,
        device: str = "cpu",
        *,
        env: QuadrupedEnv | None = None,
    ) -> None:
        if env is None:
            if num_envs is None:
                raise ValueError("RslRlVecEnv needs num_envs or an existing env")
            env = QuadrupedEnv(num_envs, cfg, seed=seed, device=device)
        self.env = env
        self.num_envs = env.num_envs
        self.num_actions = env.action_dim
        self.max_episode_length = env.max_episode_steps
        self.device = env.device
        self.cfg = env.cfg.to_dict()
        self._TensorDict = _tensordict()
        obs, priv = env.reset()
        self._obs = self._group(obs, priv)

    # ------------------------------------------------------------------ rsl_rl's VecEnv
    @property
    def episode_length_buf(self) -> torch.Tensor:
        """(N,) int64 policy steps since each robot's episode start (a view of the simulator's counter)."""
        return torch.from_numpy(self.env.sim.episode_step)

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        steps = value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else np.asarray(value)
        self.env.sim.episode_step[:] = np.clip(steps.astype(np.int64), 0, self.max_episode_length - 1)

    def get_observations(self) -> Any:
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[Any, torch.Tensor, torch.Tensor, dict[str, Any]]:
        obs, priv, reward, terminated, truncated, info = self.env.step(actions)
        self._obs = self._group(obs, priv)
        dones = (terminated | truncated).to(torch.long)
        log = {f"/reward/{k}": v.mean() for k, v in info["reward_terms"].items()}
        extras = {"time_outs": truncated.to(torch.float32), "log": log}
        if "final_obs" in info:
            extras["final_obs"] = info["final_obs"]
        return self._obs, reward, dones, extras

    # ------------------------------------------------------------------ helpers
    def _group(self, obs: torch.Tensor, priv: torch.Tensor) -> Any:
        return self._TensorDict({"policy": obs, "privileged": priv}, batch_size=[self.num_envs], device=self.device)

    def close(self) -> None:
        self.env.close()
