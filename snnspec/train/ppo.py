"""PPO (Schulman et al. 2017) for a stateful actor, read top to bottom: one ``update`` per rollout window.

For ``epochs`` passes, the robots are shuffled and split into ``minibatches`` sets of robots; each set re-runs
its robots' whole window from the state saved at the window's start (``ActorCritic.window``) and takes one
optimiser step on

    L = -E[min(rho A, clip(rho, 1 - eps, 1 + eps) A)] + c_v E[(V - R)^2 or its clipped form] - c_H E[H(pi)]

with rho = pi(a|s) / pi_old(a|s), advantages normalised per minibatch, gradients clipped to ``max_grad_norm``.
Learning rates (the actor's and the critic's parameter groups): ``decay`` multiplies them by ``lr_decay`` after every iteration (the paper's schedule, applied by
the runner), ``adaptive`` divides or multiplies the actor's by 1.5 after each minibatch when the KL to the
rollout's policy leaves [0.5, 2] x ``desired_kl`` (rsl_rl's rule; the critic's stays), ``fixed`` leaves them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from snnspec.train.actor_critic import ActorCritic
from snnspec.train.rollout import Rollout


class NonFiniteError(RuntimeError):
    """A loss, gradient or weight became NaN or Inf; ``what`` names the tensor."""

    def __init__(self, what: str) -> None:
        super().__init__(what)
        self.what = what


@dataclass
class UpdateStats:
    policy_loss: float
    value_loss: float
    entropy: float
    approx_kl: float
    clip_fraction: float
    lr: float
    std: float


def gaussian_kl(mu0: Tensor, std0: Tensor, mu1: Tensor, std1: Tensor) -> Tensor:
    """KL(N0 || N1) summed over the action dimensions."""
    return (torch.log(std1 / std0) + (std0.square() + (mu0 - mu1).square()) / (2.0 * std1.square()) - 0.5).sum(-1)


def check_finite(policy: ActorCritic, loss: Tensor | None = None) -> None:
    """Raise ``NonFiniteError`` naming the first non-finite loss, gradient or weight."""
    if loss is not None and not bool(torch.isfinite(loss).all()):
        raise NonFiniteError("the loss")
    for name, p in policy.named_parameters():
        if p.grad is not None and not bool(torch.isfinite(p.grad).all()):
            raise NonFiniteError(f"the gradient of {name}")
        if not bool(torch.isfinite(p).all()):
            raise NonFiniteError(f"the weight {name}")


def update(policy: ActorCritic, optimizer: torch.optim.Optimizer, data: Rollout, cfg: Any,
           generator: torch.Generator) -> UpdateStats:
    """One PPO update on a finished rollout (``data.advantages`` set); ``cfg`` is a ``PPOPhase``."""
    assert data.advantages is not None and data.returns is not None
    sums = dict(policy=0.0, value=0.0, entropy=0.0, kl=0.0, clip=0.0)
    n = 0
    old_std = policy.std.detach().clone()
    for mb in data.minibatches(cfg.epochs, cfg.minibatches, generator):
        mean, value = policy.window(mb.obs, mb.privileged, mb.start_state, mb.dones)
        for what, x in (("the action mean", mean), ("the value", value)):
            if not bool(torch.isfinite(x).all()):
                raise NonFiniteError(f"{what} (re-run of a minibatch)")
        dist = policy.distribution(mean)
        log_prob = dist.log_prob(mb.actions).sum(-1)
        entropy = dist.entropy().sum(-1).mean()
        with torch.no_grad():
            kl = gaussian_kl(mb.mean, old_std, mean, policy.std).mean()
        if cfg.lr_schedule == "adaptive":
            factor = 1 / 1.5 if kl > 2.0 * cfg.desired_kl else (1.5 if 0.0 < kl < 0.5 * cfg.desired_kl else 1.0)
            for g in optimizer.param_groups:
                if g.get("name", "actor") == "actor":  # the KL is the actor's; the critic keeps its rate
                    g["lr"] = min(1e-2, max(cfg.lr_min, g["lr"] * factor))
        adv = mb.advantages
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        ratio = torch.exp(log_prob - mb.log_prob)
        surrogate = torch.min(ratio * adv, torch.clamp(ratio, 1.0 - cfg.clip, 1.0 + cfg.clip) * adv)
        policy_loss = -surrogate.mean()
        if cfg.clipped_value_loss:
            clipped = mb.values + (value - mb.values).clamp(-cfg.clip, cfg.clip)
            value_loss = torch.max((value - mb.returns).square(), (clipped - mb.returns).square()).mean()
        else:
            value_loss = (value - mb.returns).square().mean()
        loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy * entropy
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        check_finite(policy, loss)
        torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.max_grad_norm)
        optimizer.step()
        check_finite(policy)
        with torch.no_grad():
            sums["policy"] += float(policy_loss)
            sums["value"] += float(value_loss)
            sums["entropy"] += float(entropy)
            sums["kl"] += float(kl)
            sums["clip"] += float(((ratio - 1.0).abs() > cfg.clip).float().mean())
        n += 1
    n = max(n, 1)
    return UpdateStats(sums["policy"] / n, sums["value"] / n, sums["entropy"] / n, sums["kl"] / n,
                       sums["clip"] / n, float(optimizer.param_groups[0]["lr"]), float(policy.std.detach().mean()))
