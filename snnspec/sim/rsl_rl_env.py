"""rsl_rl adapter: ``QuadrupedEnv`` as an rsl_rl ``VecEnv`` (rsl-rl-lib >= 3, observations as a TensorDict).

    from rsl_rl.runners import OnPolicyRunner
    env = RslRlVecEnv(num_envs=1024, cfg=EnvConfig(), seed=0)
    train_cfg["obs_groups"] = RslRlVecEnv.OBS_GROUPS          # actor: policy; critic: policy + privileged
    OnPolicyRunner(env, train_cfg, log_dir, device="cpu").learn(300)

Observation groups: ``policy`` is the 48-dim observation, ``privileged`` the normalised e(t) (4). ``step``
returns ``(obs, rewards, dones, extras)`` with ``extras["time_outs"]`` (truncations, which rsl_rl bootstraps
with gamma * V) and ``extras["log"]`` (the mean of each reward term this step, keys ``/reward/<term>``). ``episode_length_buf`` reads and writes the simulator's per-robot
step counter, so rsl_rl's ``init_at_random_ep_len`` staggers the robots' time-outs as in legged_gym.

The adapter duck-types rsl_rl's ``VecEnv`` (no import of rsl_rl); it needs ``tensordict``, which rsl-rl-lib
depends on (``pip install rsl-rl-lib``). ``load_actor(path)`` rebuilds a saved rsl_rl MLP actor as a plain
torch module (observation (N, 48) -> deterministic action mean (N, 12)), with neither rsl_rl nor tensordict.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from snnspec.sim.config import EnvConfig
from snnspec.sim.env import QuadrupedEnv


class MLPActor(torch.nn.Module):
    """An rsl_rl ``MLPModel`` actor without rsl_rl: a = MLP((o - mean) / (std + eps)), ELU between layers."""

    def __init__(self, state: dict[str, torch.Tensor], eps: float = 1e-2) -> None:
        super().__init__()
        weights = sorted(
            (k for k in state if k.startswith("mlp.") and k.endswith(".weight")), key=lambda k: int(k.split(".")[1])
        )
        if not weights:
            raise ValueError("not an rsl_rl MLP actor state (no mlp.<i>.weight entries)")
        layers: list[torch.nn.Module] = []
        for i, key in enumerate(weights):
            w = state[key]
            lin = torch.nn.Linear(w.shape[1], w.shape[0])
            lin.weight.data.copy_(w)
            lin.bias.data.copy_(state[key[: -len("weight")] + "bias"])
            layers.append(lin)
            if i < len(weights) - 1:
                layers.append(torch.nn.ELU())
        self.mlp = torch.nn.Sequential(*layers)
        n_in = state[weights[0]].shape[1]
        self.register_buffer("mean", state.get("obs_normalizer._mean", torch.zeros(1, n_in)).reshape(1, n_in).clone())
        self.register_buffer("std", state.get("obs_normalizer._std", torch.ones(1, n_in)).reshape(1, n_in).clone())
        self.eps = eps if "obs_normalizer._std" in state else 0.0

    def forward(self, obs: torch.Tensor | dict[str, torch.Tensor]) -> torch.Tensor:
        if not isinstance(obs, torch.Tensor):
            obs = obs["policy"]
        return self.mlp((obs - self.mean) / (self.std + self.eps))


def load_actor(path: str | Path) -> MLPActor:
    """The deterministic actor of an rsl_rl checkpoint (``runner.save``) as a torch module, in eval mode."""
    ckpt = torch.load(str(path), map_location="cpu", weights_only=True)
    state = ckpt.get("actor_state_dict", ckpt) if isinstance(ckpt, dict) else None
    if not isinstance(state, dict):
        raise ValueError(f"{path}: not an rsl_rl checkpoint (no actor_state_dict)")
    return MLPActor(state).eval()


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
