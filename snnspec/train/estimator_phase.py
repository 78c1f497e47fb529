"""SMA's phase 2: the estimator phi learns mu's modulators on-policy (RMA's phase 2; the loop: ``phase_run.py``).

The policy spec routes phi's output, not mu's, to the plastic synapses (``specs/sma_estimator.yaml``: outputs
``estimate`` = phi, ``target`` = mu), and it starts from phase 1's policy: the weights, the rule and mu are
phase 1's and stay frozen; only phi learns. One iteration:

* **collect** (no graph): every robot runs the phi-driven plastic policy closed-loop for ``steps_per_env``
  control steps (the executed action is the mean, plus ``action_noise``), and the window keeps each step's
  (observation, action) history -- phi's input -- and privileged vector -- mu's.
* **update**: ``epochs`` x ``minibatches`` Adam steps on  L = mean || phi(history) - mu(e) ||^2  over the
  window's samples (mu's output a fixed target). Logged: the MSE, and the MSE of the best constant guess
  (the targets' variance) as its scale.

The target may also be the privileged input itself (``target: privileged``, ``specs/sma_estimator_e.yaml``):
then phi estimates e, the frozen mu reads phi's estimate, and L = mean || phi(history) - e ||^2, logged per
field of e as well (how well each randomised quantity can be told from the history).

phi and mu are modules of the spec, evaluated on their inputs alone (``ActorCritic.module``): the regression
does not re-run the spiking network.
"""

from __future__ import annotations

import time
from typing import Any

import torch

from snnspec.train.phase_run import PhaseRun


class EstimatorPhaseRun(PhaseRun):
    algorithm = "estimator"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        from snnspec.train.runner import TrainError

        outputs = self.policy.net.META["outputs"]
        missing = [o for o in ("estimate", "target") if o not in outputs]
        if missing:
            raise TrainError(f"phase '{self.plan.name}': the policy {self.plan.policy} has no output "
                             f"{' or '.join(repr(m) for m in missing)}; an estimator phase needs 'estimate' (phi) and 'target' (mu)")
        self.estimator, self.target = outputs["estimate"], outputs["target"]
        inputs = self.policy.net.META["inputs"]
        if self.target in inputs and self.target != "privileged":
            raise TrainError(f"phase '{self.plan.name}': the output 'target' is the input '{self.target}'; an "
                             "estimator regresses a module's output or the 'privileged' input")
        need = self.policy.net.META["inputs"].get("history", {}).get("history")
        if need and need != self.env.cfg.history_len:
            raise TrainError(f"phase '{self.plan.name}': phi reads {need} history frames but the env keeps "
                             f"{self.env.cfg.history_len}; set env.history_len: {need} in the phase")

    def param_groups(self) -> list[dict[str, Any]]:
        """phi's parameters only: the policy and the rule are frozen."""
        phi = [p for n, p in self.policy.named_parameters() if n.startswith(f"net.mods.{self.net_estimator()}.")]
        return [{"params": phi, "lr": self.cfg.lr, "name": "estimator"}]

    def net_estimator(self) -> str:
        return self.policy.net.META["outputs"]["estimate"]

    @torch.no_grad()
    def collect(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        from snnspec.train.ppo import NonFiniteError

        cfg, env, policy, dev = self.cfg, self.env, self.policy, self.device
        T = cfg.steps_per_env
        hist, priv_w, rewards = [], [], []
        obs, priv, state = self.obs.to(dev), self.priv.to(dev), self.state
        terms: dict[str, float] = {}
        env_s = 0.0
        for t in range(T):
            h = env.history.to(dev)
            mean, state = policy.act(obs, priv, state, history=h)
            if not bool(torch.isfinite(mean).all()):
                raise NonFiniteError("the action mean (collection)")
            action = mean
            if cfg.action_noise > 0:
                action = mean + cfg.action_noise * torch.randn(mean.shape, generator=self.generator).to(dev)
            hist.append(h)
            priv_w.append(priv)
            a = time.perf_counter()
            obs_n, priv_n, reward, done, _ = self.step_env(action, terms, T)
            env_s += time.perf_counter() - a
            rewards.append(reward)
            if bool(done.any()):
                state = policy.reset_rows(state, done.to(dev))
            obs, priv = obs_n.to(dev), priv_n.to(dev)
        self.obs, self.priv, self.state = obs, priv, state
        data = {"history": torch.cat(hist), "privileged": torch.cat(priv_w)}
        stats = {**self.episode_stats(), "reward_per_step": float(torch.stack(rewards).mean()),
                 **{f"reward/{k}": v for k, v in terms.items()}, "time/env_s": env_s}
        return data, stats

    def update(self, data: dict[str, torch.Tensor]) -> dict[str, Any]:
        policy = self.policy
        with torch.no_grad():
            if self.target == "privileged":  # phi estimates e itself
                target = data["privileged"].to(self.device, policy.dtype)
            else:
                target = policy.module(self.target, {"privileged": data["privileged"]})
            variance = (target - target.mean(0)).pow(2).mean(0)
            baseline = float(variance.mean())
            fields = self._fields(target.shape[1])
            if fields:  # each field's error before this update, relative to its variance
                pred = policy.module(self.estimator, {"history": data["history"]})
                per_field = (pred - target).pow(2).mean(0) / variance.clamp_min(1e-12)
                per_field[variance < 1e-10] = float("nan")  # a constant field (g under 'privileged: effective')
        n = target.shape[0]
        per = max(1, n // self.cfg.minibatches)
        losses = []
        for _ in range(self.cfg.epochs):
            order = torch.randperm(n, generator=self.generator).to(target.device)
            for k in range(self.cfg.minibatches):
                ids = order[k * per:(k + 1) * per] if k < self.cfg.minibatches - 1 else order[k * per:]
                pred = policy.module(self.estimator, {"history": data["history"][ids]})
                loss = (pred - target[ids]).pow(2).mean()
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self.optimizer.step()
                losses.append(float(loss.detach()))
        out = {"loss/mse_first": losses[0], "loss/mse": losses[-1], "loss/target_variance": baseline,
               "loss/mse_relative": losses[0] / max(baseline, 1e-12)}
        out.update({f"loss/mse_relative/{f}": float(v) for f, v in zip(fields, per_field)} if fields else {})
        return {**out, "lr": float(self.optimizer.param_groups[0]["lr"])}

    def _fields(self, width: int) -> list[str]:
        """The names of e's fields when the target is e (one relative error each), else none."""
        if self.target != "privileged":
            return []
        from snnspec.sim.randomization import PARAM_NAMES

        return list(PARAM_NAMES) if width == len(PARAM_NAMES) else [f"e{k}" for k in range(width)]

    def columns(self) -> list[str]:
        width = self.policy.net.META["inputs"].get("privileged", {}).get("size", 0)
        per = [f"loss/mse_relative/{f}" for f in self._fields(width)]
        return (self.common_columns()
                + ["loss/mse_first", "loss/mse", "loss/target_variance", "loss/mse_relative", *per, "lr"]
                + self.tail_columns())
