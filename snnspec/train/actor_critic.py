"""A compiled network spec as PPO's actor-critic: the spec's ``action`` output is the mean of a Gaussian policy,
its ``value`` output the critic. Nothing here knows whether the actor spikes: an SNN and an MLP spec
(``specs/sma_nonplastic.yaml``, ``specs/mlp_policy.yaml``) go through the same two calls.

    pi(a | s) = N(mu_theta(s), diag(exp(log_std)^2)),   log_std learned, one per action (init log(init_std))

``step`` runs one closed-loop control step and carries the network state; ``window`` re-runs a stored window
of robots from their saved start state, cutting it at episode ends (``trajectories.py``), in one
``model.run`` -- the time-batched path of the generated code, not T single steps.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor, nn

from snnspec.train import trajectories


class ActorCritic(nn.Module):
    def __init__(self, net: Any, action_dim: int, init_std: float = 1.0) -> None:
        super().__init__()
        self.net = net
        dtype = next((p.dtype for p in net.parameters()), torch.float32)
        self.log_std = nn.Parameter(torch.full((action_dim,), math.log(init_std), device=net.device, dtype=dtype))
        ir = net.ir
        #: spiking populations, whose firing rates are logged
        self.spiking = [p.name for p in ir.nodes("population") if p.model.spiking]

    @property
    def device(self) -> torch.device:
        return self.log_std.device

    @property
    def dtype(self) -> torch.dtype:
        return self.log_std.dtype

    @property
    def std(self) -> Tensor:
        return self.log_std.exp()

    def init_state(self, batch: int) -> dict[str, Tensor]:
        return self.net.init_state(batch)

    def reset_rows(self, state: dict[str, Tensor], done: Tensor) -> dict[str, Tensor]:
        return self.net.reset_rows(state, done)

    def step(self, obs: Tensor, privileged: Tensor, state: dict[str, Tensor], rates: bool = False
             ) -> tuple[Tensor, Tensor, dict[str, Tensor], dict[str, float]]:
        """(mean [B, A], value [B], next state, firing rates per spiking population if ``rates``)."""
        outputs = ("action", "value", *self.spiking) if rates else ("action", "value")
        out, state = self.net.step(self._inputs(obs, privileged), state, outputs=outputs)
        fr = {p: float(out[p].float().mean()) for p in self.spiking} if rates else {}
        return out["action"], out["value"].squeeze(-1), state, fr

    def act(self, obs: Tensor, privileged: Tensor, state: dict[str, Tensor]) -> tuple[Tensor, dict[str, Tensor]]:
        """The deterministic policy (the mean) for evaluations; the critic is not run."""
        out, state = self.net.step(self._inputs(obs, privileged), state, outputs=("action",))
        return out["action"], state

    def window(self, obs: Tensor, privileged: Tensor, start: dict[str, Tensor], dones: Tensor) -> tuple[Tensor, Tensor]:
        """Re-run a ``[T, B]`` window: (mean [T, B, A], value [T, B]). Robot b's first piece starts from
        ``start``'s row b, pieces after a ``dones[t, b]`` from a fresh state."""
        pieces = trajectories.split(dones)
        state = {k: v[pieces.robot] for k, v in start.items()}
        if not bool(pieces.first.all()):
            state = self.net.reset_rows(state, ~pieces.first)
        out, _ = self.net.run(self._inputs(pieces.pad(obs), pieces.pad(privileged)), state, outputs=("action", "value"))
        return pieces.unpad(out["action"]), pieces.unpad(out["value"]).squeeze(-1)

    def _inputs(self, obs: Tensor, privileged: Tensor) -> dict[str, Tensor]:
        return {"obs": obs.to(self.device, self.dtype), "privileged": privileged.to(self.device, self.dtype)}

    def distribution(self, mean: Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(mean, self.std.expand_as(mean), validate_args=False)
