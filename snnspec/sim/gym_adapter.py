"""Gymnasium interfaces: a batched ``VectorEnv`` over ``QuadrupedSim`` and a single-robot ``Env``.

``QuadrupedVectorEnv`` follows Gymnasium 1.x's autoreset modes; by default same-step
(``AutoresetMode.SAME_STEP``): when a robot's episode ends, the returned observation is already the first of its next episode, and
``infos["final_obs"]`` (an object array, ``None`` for robots that did not finish; mask ``infos["_final_obs"]``)
holds the last observation of the finished one. ``infos["privileged"]`` is e(t) (N, PRIVILEGED_DIM) and
``infos["reward_terms"]`` the per-term rewards.

``SingleQuadrupedEnv`` is one robot behind ``gymnasium.Env`` (no internal reset: a vector wrapper resets it),
used for the ``SyncVectorEnv`` baseline of the benchmark.

The action space is Box(-action_bound, action_bound) with action_bound 1 by default (the nominal range of a
policy's output; the environment itself clips at +-``control.clip_actions``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from snnspec.sim.config import EnvConfig
from snnspec.sim.engine import ACTION_DIM, OBS_DIM, QuadrupedSim


def _spaces(cfg: EnvConfig, action_bound: float) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs = gym.spaces.Box(-cfg.obs_clip, cfg.obs_clip, shape=(OBS_DIM,), dtype=np.float32)
    act = gym.spaces.Box(-action_bound, action_bound, shape=(ACTION_DIM,), dtype=np.float32)
    return obs, act


class QuadrupedVectorEnv(VectorEnv):
    """N robots stepped together; numpy in and out.

    ``autoreset_mode``: ``SAME_STEP`` (default, the batched env's native behaviour), ``NEXT_STEP`` (Gymnasium's
    default: a finished robot returns its terminal observation, and on the next ``step`` its action is
    ignored and it returns its reset observation with reward 0) or ``DISABLED`` (call
    ``reset(options={"reset_mask": mask})``). Gymnasium's observation/reward wrappers accept only the last two.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        cfg: EnvConfig | None = None,
        seed: int = 0,
        action_bound: float = 1.0,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
    ) -> None:
        mode = autoreset_mode if isinstance(autoreset_mode, AutoresetMode) else AutoresetMode(autoreset_mode)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.sim = QuadrupedSim(num_envs, cfg, seed, auto_reset=mode == AutoresetMode.SAME_STEP)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.sim.cfg, action_bound)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._pending_reset = np.zeros(num_envs, dtype=bool)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self.sim.reseed(seed if isinstance(seed, int) else int(seed[0]))
        mask = None if options is None else options.get("reset_mask")
        if mask is None:
            self.sim.reset()
            self._pending_reset[:] = False
        else:
            ids = np.flatnonzero(np.asarray(mask, dtype=bool))
            self.sim.reset_idx(ids)
            self._pending_reset[ids] = False
        return self.sim.obs.copy(), {"privileged": self.sim.priv.copy(), "_privileged": np.ones(self.num_envs, dtype=bool)}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        r = self.sim.step(actions)
        n = self.num_envs
        obs, reward = r.obs, r.reward.astype(np.float64)
        terminated, truncated = r.terminated.copy(), r.truncated.copy()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            ids = np.flatnonzero(self._pending_reset)
            if len(ids):  # these robots finished last step: reset them, ignoring this step's action
                self.sim.reset_idx(ids)
                obs[ids] = self.sim.obs[ids]
                reward[ids] = 0.0
                for term_values in r.info["reward_terms"].values():
                    term_values[ids] = 0.0
                terminated[ids] = False
                truncated[ids] = False
            self._pending_reset = terminated | truncated
        infos: dict[str, Any] = {
            "privileged": self.sim.priv.copy(),
            "_privileged": np.ones(n, dtype=bool),
            "reward_terms": r.info["reward_terms"],
            "_reward_terms": np.ones(n, dtype=bool),
        }
        done_ids = r.info["done_ids"]
        if self.autoreset_mode == AutoresetMode.SAME_STEP and len(done_ids):
            final = np.full(n, None, dtype=object)
            for i in done_ids.tolist():
                final[i] = r.info["final_obs"][i]
            mask = np.zeros(n, dtype=bool)
            mask[done_ids] = True
            infos["final_obs"] = final
            infos["_final_obs"] = mask
            infos["final_info"] = {
                "episode_return": r.info["episode_return"],
                "_episode_return": mask,
                "episode_length": r.info["episode_length"],
                "_episode_length": mask,
            }
            infos["_final_info"] = mask
        return obs, reward, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        self.sim.close()


class SingleQuadrupedEnv(gym.Env):
    """One robot (``QuadrupedSim`` with N = 1, no thread pool, no internal reset)."""

    metadata = {"render_modes": []}

    def __init__(self, cfg: EnvConfig | None = None, seed: int = 0, action_bound: float = 1.0) -> None:
        self.sim = QuadrupedSim(1, cfg, seed, auto_reset=False)
        self.observation_space, self.action_space = _spaces(self.sim.cfg, action_bound)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self.sim.reseed(seed)
        obs, priv = self.sim.reset()
        return obs[0], {"privileged": priv[0]}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        r = self.sim.step(np.asarray(action, dtype=np.float64)[None, :])
        info = {"privileged": r.priv[0], "reward_terms": {k: float(v[0]) for k, v in r.info["reward_terms"].items()}}
        return r.obs[0], float(r.reward[0]), bool(r.terminated[0]), bool(r.truncated[0]), info

    def close(self) -> None:
        self.sim.close()
