"""The rollout window of an on-policy iteration and its advantages (GAE with time-out bootstrap).

Per step t and robot b the buffer keeps what PPO needs: the inputs the actor saw, the action taken, its
log-probability and the Gaussian's mean (for the KL), the value, the reward, and two flags: ``done`` (the
episode ended after this step: termination or time-out) and ``timeout``. The actor's state at the window's
start is kept too, so a minibatch can re-run its robots' window (``trajectories.py``).

Generalised advantage estimation (Schulman et al. 2016), with V_T the value after the window:

    r'_t   = r_t + gamma * V(s_t) * timeout_t                 (a time-out is not a failure: bootstrap)
    delta_t = r'_t + gamma * V_{t+1} * (1 - done_t) - V_t
    A_t     = delta_t + gamma * lambda * (1 - done_t) * A_{t+1},    returns R_t = A_t + V_t

The bootstrap uses V of the step's own observation, as rsl_rl does (the observation after the time-out
belongs to the new episode after the env's same-step reset).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator

import torch
from torch import Tensor


def gae(rewards: Tensor, values: Tensor, dones: Tensor, timeouts: Tensor, last_value: Tensor,
        gamma: float, lam: float) -> tuple[Tensor, Tensor]:
    """(advantages, returns), all ``[T, B]``; ``last_value`` is ``[B]``."""
    T = rewards.shape[0]
    r = rewards + gamma * values * timeouts.to(values.dtype)
    notdone = 1.0 - dones.to(values.dtype)
    adv = torch.zeros_like(values)
    running = torch.zeros_like(last_value)
    for t in reversed(range(T)):
        nxt = last_value if t == T - 1 else values[t + 1]
        delta = r[t] + gamma * nxt * notdone[t] - values[t]
        running = delta + gamma * lam * notdone[t] * running
        adv[t] = running
    return adv, adv + values


@dataclass
class Rollout:
    """A ``[T, B]`` window of transitions (tensors on the trainer's device)."""

    T: int
    B: int
    obs: Tensor
    privileged: Tensor
    actions: Tensor
    log_prob: Tensor
    mean: Tensor
    values: Tensor
    rewards: Tensor
    dones: Tensor
    timeouts: Tensor
    start_state: dict[str, Tensor] = field(default_factory=dict)
    advantages: Tensor | None = None
    returns: Tensor | None = None

    @classmethod
    def empty(cls, T: int, B: int, obs_dim: int, priv_dim: int, act_dim: int, device: torch.device) -> Rollout:
        z = lambda *s: torch.zeros(*s, device=device)  # noqa: E731
        return cls(T, B, z(T, B, obs_dim), z(T, B, priv_dim), z(T, B, act_dim), z(T, B), z(T, B, act_dim),
                   z(T, B), z(T, B), torch.zeros(T, B, dtype=torch.bool, device=device),
                   torch.zeros(T, B, dtype=torch.bool, device=device))

    def finish(self, last_value: Tensor, gamma: float, lam: float) -> None:
        self.advantages, self.returns = gae(self.rewards, self.values, self.dones, self.timeouts, last_value, gamma, lam)

    def minibatches(self, epochs: int, count: int, generator: torch.Generator) -> Iterator[Rollout]:
        """``epochs`` passes over the robots, each shuffled (``generator``, on the CPU) and split into ``count``
        sets of robots; the last set takes the remainder."""
        per = max(1, self.B // count)
        for _ in range(epochs):
            order = torch.randperm(self.B, generator=generator).to(self.obs.device)
            for k in range(count):
                ids = order[k * per:(k + 1) * per] if k < count - 1 else order[k * per:]
                if len(ids):
                    yield self.robots(ids)

    def robots(self, ids: Tensor) -> Rollout:
        """The sub-window of robots ``ids`` (a minibatch)."""
        pick = lambda x: x[:, ids]  # noqa: E731
        return Rollout(self.T, len(ids), pick(self.obs), pick(self.privileged), pick(self.actions),
                       pick(self.log_prob), pick(self.mean), pick(self.values), pick(self.rewards),
                       pick(self.dones), pick(self.timeouts), {k: v[ids] for k, v in self.start_state.items()},
                       None if self.advantages is None else pick(self.advantages),
                       None if self.returns is None else pick(self.returns))
