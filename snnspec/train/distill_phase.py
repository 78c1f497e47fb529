"""Distillation (DAgger) from a trained teacher actor into the phase's policy (the loop: ``phase_run.py``).

Collection: every control step the student steps (carrying its state, as in PPO), the teacher labels the
observation, and robot b executes the teacher's action with probability beta (drawn per robot and step from the
phase's generator), else the student's mean plus ``action_noise``; beta = max(0, 1 - k / beta_iterations) at
iteration k, so the student soon drives and is taught on its own states (Ross et al. 2011). Update: epochs x
minibatches of robots, each re-running its robots' window from the saved state (``ActorCritic.window``, BPTT
through the whole window), loss = mean ||mu - a_teacher||^2 + value_coef * mean (V - R)^2 with R the GAE
returns of the executed actions (the critic is fitted on the student's behaviour for the PPO phase that follows).

A plastic student (its synaptic traces, eligibility and dW carry from control step to control step) is re-run
step by step like SMA's A2C window (``a2c_phase.unroll``): the imitation loss then reaches the modulators'
encoder and the rule's parameters through the plastic dynamics of the window, and, as in A2C, what
``--start-from`` provided learns at ``actor_lr`` while what the phase adds learns at ``lr``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import torch

from snnspec.train.a2c_phase import unroll
from snnspec.train.phase_run import PhaseRun
from snnspec.train.rollout import Rollout


def load_teacher(path: Path) -> Any:
    """A deterministic actor obs (N, 48) -> action (N, 12): an rsl_rl checkpoint or an snnspec policy folder."""
    if path.is_dir():
        from snnspec import policy as policy_io

        pol = policy_io.load(path)
        state: dict[str, Any] = {}

        def act(obs: torch.Tensor, priv: torch.Tensor) -> torch.Tensor:
            nonlocal state
            if not state or next(iter(state.values())).shape[0] != obs.shape[0]:
                state = pol.init_state(obs.shape[0])
            a, state = pol.act(obs, priv, state)
            return a

        return act
    from snnspec.sim.rsl_rl_env import load_actor

    actor = load_actor(path)
    return lambda obs, priv: actor(obs)


class DistillPhaseRun(PhaseRun):
    algorithm = "distill"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        assert self.plan.teacher is not None
        if self.plan.teacher.is_dir():
            from snnspec import policy as policy_io
            from snnspec.train.runner import TrainError

            why = policy_io.privileged_mismatch(self.plan.teacher, self.env.cfg.privileged)
            if why:
                raise TrainError(f"phase '{self.plan.name}': the teacher: {why}")
        self.teacher = load_teacher(self.plan.teacher)

    def param_groups(self) -> list[dict[str, Any]]:
        return self.taken_and_new_groups()

    @property
    def beta(self) -> float:
        n = self.cfg.beta_iterations
        return max(0.0, 1.0 - self.iteration / n) if n else 0.0

    @torch.no_grad()
    def collect(self) -> tuple[Rollout, dict[str, Any]]:
        cfg, env, policy, dev = self.cfg, self.env, self.policy, self.device
        T, B = cfg.steps_per_env, cfg.num_envs
        data = Rollout.empty(T, B, env.obs_dim, env.privileged_dim, env.action_dim, dev)
        data.start_state = {k: v.clone() for k, v in self.state.items()}
        obs, priv, state = self.obs, self.priv, self.state
        beta = self.beta
        terms: dict[str, float] = {}
        rates: dict[str, float] = {}
        env_s, agree = 0.0, 0.0
        for t in range(T):
            mean, value, state, fr = policy.step(obs.to(dev), priv.to(dev), state, rates=bool(policy.spiking))
            target = self.teacher(obs.cpu(), priv.cpu()).to(dev, mean.dtype)
            use_teacher = (torch.rand(B, generator=self.generator) < beta).to(dev)
            noise = torch.randn(mean.shape, generator=self.generator).to(dev) * cfg.action_noise
            action = torch.where(use_teacher[:, None], target, mean + noise)
            data.obs[t], data.privileged[t], data.actions[t] = obs.to(dev), priv.to(dev), target
            data.mean[t], data.values[t] = mean, value
            agree += float((mean - target).square().mean()) / T
            a = time.perf_counter()
            obs, priv, reward, done, truncated = self.step_env(action, terms, T)
            env_s += time.perf_counter() - a
            state = self.record_step(data, t, reward, done, truncated, state, fr, rates)
        _, last_value, _, _ = policy.step(obs.to(dev), priv.to(dev), dict(state))
        data.finish(last_value, cfg.gamma, cfg.lam)
        self.obs, self.priv, self.state = obs, priv, state
        stats = {**self.episode_stats(), "reward_per_step": float(data.rewards.mean()),
                 **{f"reward/{k}": v for k, v in terms.items()}, **{f"rate/{k}": v for k, v in rates.items()},
                 "time/env_s": env_s, "beta": beta, "rollout_mse": agree, "plastic/dW_norm": self.dw_norm(state)}
        return data, stats

    def update(self, data: Rollout) -> dict[str, float]:
        from snnspec.train.ppo import NonFiniteError, check_finite

        cfg, policy = self.cfg, self.policy
        sums = {"loss/imitation": 0.0, "loss/value": 0.0}
        n = 0
        for mb in data.minibatches(cfg.epochs, cfg.minibatches, self.generator):
            if policy.carried_state:
                u = unroll(policy, mb, penalty=False)
                mean, value = u.mean, u.value
            else:
                mean, value = policy.window(mb.obs, mb.privileged, mb.start_state, mb.dones)
            if not bool(torch.isfinite(mean).all()):
                raise NonFiniteError("the action mean (re-run of a minibatch)")
            imitation = (mean - mb.actions).square().mean()
            value_loss = (value - mb.returns).square().mean()
            loss = imitation + cfg.value_coef * value_loss
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            check_finite(policy, loss)
            torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.max_grad_norm)
            self.optimizer.step()
            check_finite(policy)
            sums["loss/imitation"] += float(imitation.detach())
            sums["loss/value"] += float(value_loss.detach())
            n += 1
        return {**{k: v / max(n, 1) for k, v in sums.items()}, "lr": float(self.optimizer.param_groups[0]["lr"])}

    def columns(self) -> list[str]:
        return (self.common_columns() + ["beta", "rollout_mse", "loss/imitation", "loss/value", "lr", "plastic/dW_norm"]
                + self.tail_columns())
