"""One PPO iteration: collect a window from N robots, then ``ppo.update`` (the loop: ``phase_run.py``).

Collection runs the actor closed-loop, one ``step`` per control step, carrying its state and resetting a
robot's state the step after its episode ended; actions are a ~ N(mean, std^2) drawn from the phase's own
torch generator (on the CPU, whatever the device), so a resumed run draws the same noise. The critic's value
after the window bootstraps GAE (``rollout.py``).
"""

from __future__ import annotations

import time
from typing import Any

import torch

from snnspec.train.phase_run import PhaseRun
from snnspec.train.rollout import Rollout


class PPOPhaseRun(PhaseRun):
    algorithm = "ppo"

    @torch.no_grad()
    def collect(self) -> tuple[Rollout, dict[str, Any]]:
        from snnspec.train.ppo import NonFiniteError

        cfg, env, policy, dev = self.cfg, self.env, self.policy, self.device
        T, B = cfg.steps_per_env, cfg.num_envs
        data = Rollout.empty(T, B, env.obs_dim, env.privileged_dim, env.action_dim, dev)
        data.start_state = {k: v.clone() for k, v in self.state.items()}
        obs, priv, state = self.obs.to(dev), self.priv.to(dev), self.state
        std = policy.std
        terms: dict[str, float] = {}
        rates: dict[str, float] = {}
        env_s = 0.0
        for t in range(T):
            mean, value, state, fr = policy.step(obs, priv, state, rates=bool(policy.spiking))
            if not bool(torch.isfinite(mean).all()):
                raise NonFiniteError("the action mean (collection)")
            noise = torch.randn(mean.shape, generator=self.generator).to(dev)
            action = mean + std * noise
            data.obs[t], data.privileged[t], data.actions[t] = obs, priv, action
            data.mean[t], data.values[t] = mean, value
            data.log_prob[t] = policy.distribution(mean).log_prob(action).sum(-1)
            a = time.perf_counter()
            obs_n, priv_n, reward, done, truncated = self.step_env(action, terms, T)
            env_s += time.perf_counter() - a
            state = self.record_step(data, t, reward, done, truncated, state, fr, rates)
            obs, priv = obs_n.to(dev), priv_n.to(dev)
        _, last_value, _, _ = policy.step(obs, priv, dict(state))
        data.finish(last_value, cfg.gamma, cfg.lam)
        self.obs, self.priv, self.state = obs, priv, state
        stats = {**self.episode_stats(), "reward_per_step": float(data.rewards.mean()),
                 **{f"reward/{k}": v for k, v in terms.items()}, **{f"rate/{k}": v for k, v in rates.items()},
                 "time/env_s": env_s}
        return data, stats

    def update(self, data: Rollout) -> dict[str, Any]:
        from snnspec.train import ppo

        cfg = self.cfg
        upd = ppo.update(self.policy, self.optimizer, data, cfg, self.generator)
        if cfg.lr_schedule == "decay":
            for g in self.optimizer.param_groups:
                g["lr"] = max(cfg.lr_min, g["lr"] * cfg.lr_decay)
        return {"loss/policy": upd.policy_loss, "loss/value": upd.value_loss, "entropy": upd.entropy,
                "approx_kl": upd.approx_kl, "clip_fraction": upd.clip_fraction, "lr": upd.lr,
                "lr_critic": float(self.optimizer.param_groups[1]["lr"]), "std": upd.std}

    def columns(self) -> list[str]:
        return (self.common_columns()
                + ["loss/policy", "loss/value", "entropy", "approx_kl", "clip_fraction", "lr", "lr_critic", "std"]
                + self.tail_columns())
