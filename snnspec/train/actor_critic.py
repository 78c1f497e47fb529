"""A compiled network spec as PPO's actor-critic: the spec's ``action`` output is the mean of a Gaussian policy,
its ``value`` output the critic. Nothing here knows whether the actor spikes: an SNN and an MLP spec
(``specs/sma_nonplastic.yaml``, ``specs/mlp_policy.yaml``) go through the same calls.

    pi(a | s) = N(mu_theta(s), diag(exp(log_std)^2)),   log_std learned, one per action (init log(init_std))

``step`` runs one closed-loop control step and carries the network state; ``window`` re-runs a stored window
of robots from their saved start state, cutting it at episode ends (``trajectories.py``), in one
``model.run`` -- the time-batched path of the generated code, not T single steps.

The *drive* (an experiment's ``actor:`` setting) says how a control step maps onto network steps: K =
``steps_per_input`` network steps on the same observation, the action the mean (or last) of the K readouts;
with ``reset: per_input`` every control step starts from the fresh *neuron* state (membranes); the synapse
state (plastic weights, traces) and the step counter carry, so a plastic layer keeps adapting across control
steps. Without plastic state a stored window then re-runs as one batch of T·B independent K-step sequences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor, nn

from snnspec.train import trajectories


@dataclass(frozen=True)
class Drive:
    steps_per_input: int = 1
    reset: str = "never"  # or "per_input"
    readout: str = "mean"  # or "last"

    @classmethod
    def of(cls, settings: Any) -> "Drive":
        if settings is None:
            return cls()
        if isinstance(settings, dict):
            return cls(**settings)
        return cls(settings.steps_per_input, settings.reset, settings.readout)

    @property
    def plain(self) -> bool:
        return self.steps_per_input == 1 and self.reset == "never"

    def to_dict(self) -> dict[str, Any]:
        return {"steps_per_input": self.steps_per_input, "reset": self.reset, "readout": self.readout}


class ActorCritic(nn.Module):
    def __init__(self, net: Any, action_dim: int, init_std: float = 1.0, drive: Drive | None = None) -> None:
        super().__init__()
        self.net = net
        self.drive = drive or Drive()
        dtype = next((p.dtype for p in net.parameters()), torch.float32)
        self.log_std = nn.Parameter(torch.full((action_dim,), math.log(init_std), device=net.device, dtype=dtype))
        ir = net.ir
        #: spiking populations, whose firing rates are logged
        self.spiking = [p.name for p in ir.nodes("population") if p.model.spiking]
        pops = {p.name for p in ir.nodes("population")}
        names = [s["name"] for s in net.META["state"]]
        #: the neuron states (reset every control step under ``reset: per_input``) and the rest that carries
        self.neuron_state = [k for k in names if k.split("__")[0] in pops]
        self.carried_state = [k for k in names if k not in self.neuron_state and k != "t"]

    def parameter_groups(self) -> tuple[list[nn.Parameter], list[nn.Parameter]]:
        """(actor's, critic's) parameters: the critic is the module behind the spec's ``value`` output."""
        critic = self.net.META["outputs"]["value"]
        actor, value = [], []
        for name, p in self.named_parameters():
            (value if name.startswith(f"net.mods.{critic}.") else actor).append(p)
        return actor, value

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

    def fresh_neurons(self, batch: int) -> dict[str, Tensor]:
        """The initial neuron states (membranes) of ``batch`` samples, without the synapse state."""
        dev, dt = self.device, self.dtype
        return {s["name"]: torch.full((batch, *s["shape"]), float(s["init"]), device=dev, dtype=dt)
                for s in self.net.META["state"] if s["name"] in self.neuron_state}

    def reset_rows(self, state: dict[str, Tensor], done: Tensor) -> dict[str, Tensor]:
        return self.net.reset_rows(state, done)

    def value(self, obs: Tensor, privileged: Tensor) -> Tensor:
        """The critic alone, ``[..., B]``: the module behind the spec's ``value`` output on its sources (no
        network step; the critic of an actor-critic spec reads the inputs, not the populations)."""
        return self.module(self.net.META["outputs"]["value"], self._inputs(obs, privileged)).squeeze(-1)

    def module(self, name: str, x: dict[str, Tensor]) -> Tensor:
        """A module of the spec (an MLP, a history convolution) on its input sources ``x`` alone; a source that
        is itself a module (mu reading phi's estimate of e) is evaluated first."""
        mods = self.net.META["modules"]
        meta = mods.get(name)
        if meta is None or not all(s in x or s in mods for s in meta["sources"]):
            raise ValueError(f"'{name}' is not a module over the inputs {sorted(x)}")
        src = meta["sources"]
        if not src:  # a learned constant: the leading shape of any input
            return self.net.mods[name](next(iter(x.values())))
        given = [x[s] if s in x else self.module(s, x) for s in src]
        return self.net.mods[name](given[0] if len(given) == 1 else torch.cat(given, -1))

    @property
    def reads_history(self) -> bool:
        """Whether the actor reads the (observation, action) history (an estimator-driven policy)."""
        return "history" in self.net.ir.inputs_read(["action"])

    def _inputs(self, obs: Tensor, privileged: Tensor | None, history: Tensor | None = None) -> dict[str, Tensor]:
        x = {"obs": obs.to(self.device, self.dtype)}
        if privileged is not None:
            x["privileged"] = privileged.to(self.device, self.dtype)
        if history is not None:
            x["history"] = history.to(self.device, self.dtype)
        return x

    def _driven(self, x: dict[str, Tensor], state: dict[str, Tensor], outputs: tuple[str, ...]
                ) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        """K network steps on the frames ``x`` ([N, ...]); outputs [N, ...] (mean or last over the K steps)."""
        K = self.drive.steps_per_input
        n = next(iter(x.values())).shape[0]
        if self.drive.reset == "per_input":
            if self.carried_state and state:  # fresh membranes, the plastic state carries
                state = {**state, **self.fresh_neurons(n)}
            else:
                state = {**self.net.init_state(n), **({"t": state["t"]} if "t" in state else {})}
        out, state = self.net.run({k: v.unsqueeze(0).expand(K, *v.shape) for k, v in x.items()}, state, outputs=outputs)
        pick = (lambda y: y.mean(0)) if self.drive.readout == "mean" else (lambda y: y[-1])
        return {k: (pick(v) if k == "action" else v) for k, v in out.items()}, state

    def step(self, obs: Tensor, privileged: Tensor, state: dict[str, Tensor], rates: bool = False
             ) -> tuple[Tensor, Tensor, dict[str, Tensor], dict[str, float]]:
        """(mean [B, A], value [B], next state, firing rates per spiking population if ``rates``)."""
        x = self._inputs(obs, privileged)
        extra = tuple(self.spiking) if rates else ()
        if self.drive.plain:
            out, state = self.net.step(x, state, outputs=("action", "value", *extra))
            value = out["value"]
        else:
            out, state = self._driven(x, state, ("action", *extra))
            value = self.net.step(x, self.net.init_state(obs.shape[0]), outputs=("value",))[0]["value"]
        fr = {p: float(out[p].float().mean()) for p in extra}
        return out["action"], value.squeeze(-1), state, fr

    def act(self, obs: Tensor, privileged: Tensor | None, state: dict[str, Tensor], history: Tensor | None = None
            ) -> tuple[Tensor, dict[str, Tensor]]:
        """The deterministic policy (the mean) for evaluations and SMA's phases; the critic is not run.
        ``history`` ([B, H, 60]) feeds an estimator-driven actor."""
        x = self._inputs(obs, privileged, history)
        if self.drive.plain:
            out, state = self.net.step(x, state, outputs=("action",))
        else:
            out, state = self._driven(x, state, ("action",))
        return out["action"], state

    def probe(self, obs: Tensor, privileged: Tensor | None, state: dict[str, Tensor], probes: tuple[str, ...],
              history: Tensor | None = None) -> tuple[Tensor, dict[str, Tensor], dict[str, Tensor]]:
        """``act`` that also returns ``probes`` (outputs or populations) of the control step's last network
        step, [B, ...] (the adapt test's modulators and spike raster)."""
        x = self._inputs(obs, privileged, history)
        if self.drive.plain:
            out, state = self.net.step(x, state, outputs=("action", *probes))
            return out["action"], state, {k: out[k] for k in probes}
        out, state = self._driven(x, state, ("action", *probes))
        return out["action"], state, {k: out[k][-1] for k in probes}

    def window(self, obs: Tensor, privileged: Tensor, start: dict[str, Tensor], dones: Tensor) -> tuple[Tensor, Tensor]:
        """Re-run a ``[T, B]`` window: (mean [T, B, A], value [T, B]). Robot b's first piece starts from
        ``start``'s row b, pieces after a ``dones[t, b]`` from a fresh state."""
        if self.drive.reset == "per_input":  # every control step is its own K-step sequence
            if self.carried_state:
                raise ValueError(f"window(): with reset: per_input the plastic state {self.carried_state} carries from "
                                 "step to step; re-run such a window step by step (a2c_phase.py)")
            T, B = obs.shape[:2]
            x = self._inputs(obs.reshape(T * B, -1), privileged.reshape(T * B, -1))
            out, _ = self._driven(x, {}, ("action",))
            value = self.net.run({k: v.unsqueeze(0) for k, v in x.items()}, self.net.init_state(T * B), outputs=("value",))[0]["value"]
            return out["action"].reshape(T, B, -1), value.reshape(T, B)
        K = self.drive.steps_per_input
        if K > 1:  # K network steps per frame; an episode ends after a frame's last step
            obs, privileged = obs.repeat_interleave(K, 0), privileged.repeat_interleave(K, 0)
            d = torch.zeros(dones.shape[0] * K, dones.shape[1], dtype=torch.bool, device=dones.device)
            d[K - 1::K] = dones
            dones = d
        pieces = trajectories.split(dones)
        state = {k: v[pieces.robot] for k, v in start.items()}
        if not bool(pieces.first.all()):
            state = self.net.reset_rows(state, ~pieces.first)
        out, _ = self.net.run(self._inputs(pieces.pad(obs), pieces.pad(privileged)), state, outputs=("action", "value"))
        mean, value = pieces.unpad(out["action"]), pieces.unpad(out["value"]).squeeze(-1)
        if K > 1:
            T = mean.shape[0] // K
            mean = mean.reshape(T, K, *mean.shape[1:])
            mean = mean.mean(1) if self.drive.readout == "mean" else mean[:, -1]
            value = value[K - 1::K]
        return mean, value

    def distribution(self, mean: Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(mean, self.std.expand_as(mean), validate_args=False)
