"""SMA's phase 1: A2C with truncated BPTT through the plastic synapses (the loop: ``phase_run.py``).

One iteration is one window of ``bptt`` control steps of every robot, then one optimiser step:

* **collect** (no graph): the actor steps closed-loop, carrying its whole state -- membranes (fresh every
  control step under ``reset: per_input``), synaptic traces, eligibility traces, the per-robot plastic
  deviation dW and the step counter t of the rule's schedules -- from window to window; a robot's state
  is reset the step after its episode ends. Actions a ~ N(mean, std^2) from the phase's generator.
* **update**: the window is re-run from its saved start state with the stored observations and the same
  resets (``unroll``), this time under autograd, so the loss reaches mu and the rule's parameters through
  the plastic dynamics of every step of the window (BPTT, cut at the window's start: the start state is
  detached). With A_t the GAE advantages (``rollout.gae``) and R_t the returns,

      L = -mean_t,b[ A_t,b log pi(a_t,b | s) ] + c_v mean (V_t,b - R_t,b)^2 - c_e H[pi]
          + c_trace mean_t[ penalty(state_t) ]

  where penalty is the mean square of the per-synapse rule state (eligibility traces, dW;
  ``Runtime.trace_penalty``). Gradient norm clipped, Adam, lr x ``lr_decay`` per window (the paper's A2C).

The re-run costs a second forward pass but keeps collection free of autograd (the environment runs between
the steps) and lets the update be one graph of the whole window; the re-run's means equal the collected ones.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor
from torch.utils.checkpoint import checkpoint

from snnspec.train.phase_run import PhaseRun
from snnspec.train.rollout import Rollout


@dataclass
class Unrolled:
    """The re-run of a window: per step the action mean, the value and the trace penalty; the final state."""

    mean: Tensor  # [T, B, A]
    value: Tensor  # [T, B]
    penalty: Tensor  # [T]
    state: dict[str, Tensor]


def unroll(policy: Any, data: Rollout, penalty: bool = True, segment: int = 0) -> Unrolled:
    """Re-run ``data``'s window from its start state, resetting robot b's state after each ``dones[t, b]``
    (under autograd if enabled: BPTT through the whole window); ``penalty``: compute the trace penalty.
    ``segment`` > 0 checkpoints the graph every ``segment`` control steps: only the state at segment
    boundaries is kept for the backward pass, which re-runs each segment's forward (memory for time)."""
    keys = list(data.start_state)

    def run(t0: int, t1: int, *flat: Tensor) -> tuple[Tensor, ...]:
        state = dict(zip(keys, flat))
        means, values, pens = [], [], []
        for t in range(t0, t1):
            mean, state = policy.act(data.obs[t], data.privileged[t], state)
            means.append(mean)
            values.append(policy.value(data.obs[t], data.privileged[t]))
            if penalty:
                pens.append(policy.net.trace_penalty(state))
            if bool(data.dones[t].any()):
                state = policy.reset_rows(state, data.dones[t])
        pen = torch.stack(pens) if pens else torch.zeros(0, device=data.obs.device)
        return (torch.stack(means), torch.stack(values), pen, *(state[k] for k in keys))

    step = segment if segment > 0 and torch.is_grad_enabled() else data.T
    flat = tuple(data.start_state[k] for k in keys)
    parts = []
    for t0 in range(0, data.T, step):
        t1 = min(data.T, t0 + step)
        out = checkpoint(run, t0, t1, *flat, use_reentrant=False) if step < data.T else run(t0, t1, *flat)
        parts.append(out[:3])
        flat = out[3:]
    return Unrolled(torch.cat([p[0] for p in parts]), torch.cat([p[1] for p in parts]),
                    torch.cat([p[2] for p in parts]), dict(zip(keys, flat)))


class A2CPhaseRun(PhaseRun):
    algorithm = "a2c"

    def param_groups(self) -> list[dict[str, Any]]:
        """The pre-trained weights at ``actor_lr``; mu, the rules' parameters and the rest at ``lr``
        (``PhaseRun.taken_and_new_groups``)."""
        return self.taken_and_new_groups()

    @torch.no_grad()
    def collect(self) -> tuple[Rollout, dict[str, Any]]:
        from snnspec.train.ppo import NonFiniteError

        cfg, env, policy, dev = self.cfg, self.env, self.policy, self.device
        T, B = cfg.bptt, cfg.num_envs
        data = Rollout.empty(T, B, env.obs_dim, env.privileged_dim, env.action_dim, dev)
        data.start_state = {k: v.clone() for k, v in self.state.items()}
        obs, priv, state = self.obs.to(dev), self.priv.to(dev), self.state
        std = policy.std
        terms: dict[str, float] = {}
        env_s = 0.0
        for t in range(T):
            mean, state = policy.act(obs, priv, state)
            if not bool(torch.isfinite(mean).all()):
                raise NonFiniteError("the action mean (collection)")
            action = mean + std * torch.randn(mean.shape, generator=self.generator).to(dev)
            data.obs[t], data.privileged[t], data.actions[t], data.mean[t] = obs, priv, action, mean
            data.values[t] = policy.value(obs, priv)
            a = time.perf_counter()
            obs_n, priv_n, reward, done, truncated = self.step_env(action, terms, T)
            env_s += time.perf_counter() - a
            state = self.record_step(data, t, reward, done, truncated, state, {}, {})
            obs, priv = obs_n.to(dev), priv_n.to(dev)
        data.finish(policy.value(obs, priv), cfg.gamma, cfg.lam)
        self.obs, self.priv, self.state = obs, priv, state
        stats = {**self.episode_stats(), "reward_per_step": float(data.rewards.mean()),
                 **{f"reward/{k}": v for k, v in terms.items()}, "time/env_s": env_s,
                 "plastic/dW_norm": self.dw_norm(state),
                 "plastic/t_mean": float(state["t"].float().mean()) if "t" in state else 0.0}
        return data, stats

    def update(self, data: Rollout) -> dict[str, Any]:
        """One optimiser step on the window. The robots are re-run in chunks of ``update_chunk``, each
        backpropagated at once with its share of the loss, so the gradient is the whole window's (up to the order
        of the sums) while the graph held in memory is one chunk's."""
        from snnspec.train.ppo import NonFiniteError

        cfg, policy = self.cfg, self.policy
        adv = data.advantages
        assert adv is not None and data.returns is not None
        if cfg.normalize_advantages:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        data.advantages = adv
        B = data.B
        chunk = cfg.update_chunk or B
        self.optimizer.zero_grad(set_to_none=True)
        sums = {"policy": 0.0, "value": 0.0, "penalty": 0.0}
        replay = 0.0
        for c0 in range(0, B, chunk):
            part = data.robots(torch.arange(c0, min(B, c0 + chunk), device=data.obs.device)) if chunk < B else data
            share = part.B / B
            u = unroll(policy, part, penalty=cfg.trace_penalty > 0, segment=self.segment(part.B))
            log_prob = policy.distribution(u.mean).log_prob(part.actions).sum(-1)
            policy_loss = -(part.advantages * log_prob).mean()
            value_loss = (u.value - part.returns).pow(2).mean()
            penalty = u.penalty.mean() if len(u.penalty) else torch.zeros((), device=u.value.device)
            loss = share * (policy_loss + cfg.value_coef * value_loss + cfg.trace_penalty * penalty)
            if not bool(torch.isfinite(loss)):
                raise NonFiniteError("the A2C loss")
            loss.backward()
            for k, v in (("policy", policy_loss), ("value", value_loss), ("penalty", penalty)):
                sums[k] += share * float(v.detach())
            replay = max(replay, float((u.mean.detach() - part.mean).abs().max()))
        entropy = policy.distribution(torch.zeros(1, policy.log_std.shape[0], device=policy.device, dtype=policy.dtype)).entropy().sum()
        (-cfg.entropy * entropy).backward()  # the Gaussian's entropy depends on the log std alone
        grads = {g["name"]: _grad_norm(g["params"]) for g in self.optimizer.param_groups}
        norm = torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.max_grad_norm)
        if not bool(torch.isfinite(norm)):
            raise NonFiniteError("the gradient")
        self.optimizer.step()
        for g in self.optimizer.param_groups:
            g["lr"] *= cfg.lr_decay
        return {"loss/policy": sums["policy"], "loss/value": sums["value"], "entropy": float(entropy.detach()),
                "loss/trace_penalty": sums["penalty"], "grad_norm": float(norm),
                **{f"grad/{k}": v for k, v in grads.items()}, "replay_error": replay,
                "lr": float(self.optimizer.param_groups[0]["lr"]), "std": float(policy.std.detach().mean())}

    def segment(self, robots: int) -> int:
        """Control steps per checkpointed segment of the update of ``robots`` robots: ``checkpoint_steps``, or
        with ``auto`` none while the chunk's saved activations stay under ``memory_budget_gb`` (measured for the
        SMA network: about five per-synapse tensors per robot and control step, 170 MB at 1,024 robots), else
        the segment length s = sqrt(0.6 T) that minimises T/s boundary states (~0.6 of a step's activations)
        plus one segment's activations."""
        c = self.cfg.checkpoint_steps
        if c != "auto":
            return int(c)
        per_step = robots * self.policy.net.META.get("synapse_elements", 0) * 4 * 5
        if per_step * self.cfg.bptt <= self.cfg.memory_budget_gb * 2**30:
            return 0
        return max(1, round(math.sqrt(0.6 * self.cfg.bptt)))

    def columns(self) -> list[str]:
        return (self.common_columns()
                + ["loss/policy", "loss/value", "entropy", "loss/trace_penalty", "grad_norm", "grad/actor",
                   "grad/plastic", "grad/critic", "replay_error", "lr", "std", "plastic/dW_norm", "plastic/t_mean"]
                + self.tail_columns() + ["samples_per_s"])


def _grad_norm(params: list[torch.nn.Parameter]) -> float:
    gs = [p.grad.detach().flatten() for p in params if p.grad is not None]
    return float(torch.cat(gs).norm()) if gs else 0.0
