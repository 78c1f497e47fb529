"""Can meta-learning through the plastic synapses find an adaptation at all? A task only plasticity can solve.

Each robot's plant is y = g * a with a hidden gain g ~ U(0.5, 1.5); the policy sees the command c (U(0.2, 1),
new every control step) and must output a = c / g. g reaches the network only through mu(g) -> the modulators
of the plastic projection (``examples/meta_gain.yaml``), so with dW = 0 the best it can do is one mapping
c -> a for all g. Two networks are trained from the same initialisation on the same robots by BPTT through the
plastic dynamics, the loss L = mean_t (g a_t - c_t)^2 differentiated through the plant (``--mode grad``:
no policy-gradient noise, which isolates the meta-gradient through the plasticity), in truncated windows
whose start state is detached, as SMA's phase 1:

* **plastic**: the spec as written (mu, the rule's trace rates and the weights all learn);
* **no plasticity**: the same with the rule's learnable per-synapse parameters (the trace rates) at 0 and
  frozen: no eligibility, so dW stays 0 (the non-adaptive peer). Holding dW at 0 after every control step, as
  ``adapt-test --frozen`` does, is not enough here: the eligibility traces carry and the plasticity acts
  within the control step's 4 network steps, a channel this network learns to use.

``--step-at N`` draws a second gain at control step N of every episode (the adapt test's mid-episode step).
Evaluation on held-out robots: the tracking error (RMS of g a - c, relative to c's RMS) per part of the
episode, for both networks and for the plastic one with its trace rates set to 0 (the ablation); the oracle's
is 0, the best single mapping's sqrt(1 - E[g]^2 / E[g^2]) = 0.277.
One JSON line at the end. Example:

    python benchmarks/plastic_meta_toy.py --episodes 150
    python benchmarks/plastic_meta_toy.py --episodes 150 --step-at 50
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


#: the RMS of the command c ~ U(0.2, 1): errors are reported relative to it
C_RMS = float(np.sqrt((0.2 ** 2 + 0.2 * 1.0 + 1.0 ** 2) / 3))


def gains(n: int, gen: torch.Generator) -> torch.Tensor:
    return 0.5 + torch.rand(n, generator=gen)


def episode_inputs(robots: int, steps: int, step_at: int, gen: torch.Generator) -> tuple[torch.Tensor, ...]:
    """(commands [T, B], gains [T, B]) of one episode: the gain stepped at ``step_at`` if > 0."""
    c = 0.2 + 0.8 * torch.rand(steps, robots, generator=gen)
    g = gains(robots, gen).expand(steps, robots).clone()
    if step_at > 0:
        g[step_at:] = gains(robots, gen)
    return c, g


def run_episode(policy, c: torch.Tensor, g: torch.Tensor, window: int,
                optimizer: torch.optim.Optimizer | None, mode: str = "grad",
                gen: torch.Generator | None = None) -> torch.Tensor:
    """One episode of all robots from a fresh state, in windows of ``window`` control steps (an optimiser step
    after each if ``optimizer``); returns the per-step squared error of the mean action [T, B] (detached).

    ``mode`` "grad": the loss is the squared error itself, differentiated through the plant. "pg": the plant is
    a black box, as the quadruped is to A2C: a ~ N(mean, std^2), reward r = -(g a - c)^2, and the actor's loss
    -A log pi(a) with the advantage A = r - V(obs, g) (the critic regressed on r, no bootstrap), normalised
    per window; the gradient reaches mu through log pi's mean, i.e. through the plastic state of every
    earlier step of the window (BPTT).

    A spec whose ``obs`` has 4 entries also sees the previous step's plant output y and executed action a
    (feedback: g = y / a can then be read off the observation by a fixed network, as a quadruped reads its
    own velocity and last action)."""
    T, B = c.shape
    state = policy.init_state(B)
    ones = torch.ones(B)
    feedback = policy.net.META["inputs"]["obs"]["size"] == 4
    y_prev, a_prev = torch.zeros(B), torch.zeros(B)
    errs: list[torch.Tensor] = []
    pg: list[tuple[torch.Tensor, ...]] = []
    for t0 in range(0, T, window):
        state = {k: v.detach() for k, v in state.items()}
        y_prev, a_prev = y_prev.detach(), a_prev.detach()
        loss = torch.zeros(())
        for t in range(t0, min(T, t0 + window)):
            obs = torch.stack([c[t], ones, y_prev, a_prev] if feedback else [c[t], ones], -1)
            priv = (2 * (g[t] - 1.0)).unsqueeze(-1)  # [0.5, 1.5] -> [-1, 1]
            a, state = policy.act(obs, priv, state)
            e = (g[t] * a[:, 0] - c[t]) ** 2
            errs.append(e.detach())
            if mode == "grad":
                loss = loss + e.mean()
            elif optimizer is not None:
                sample = a.detach() + policy.std * torch.randn(a.shape, generator=gen)
                reward = -(g[t] * sample[:, 0] - c[t]) ** 2
                value = policy.value(obs, priv)
                logp = policy.distribution(a).log_prob(sample).sum(-1)
                pg.append((reward, value, logp))
            executed = sample[:, 0] if mode == "pg" and optimizer is not None else a[:, 0]
            y_prev, a_prev = g[t] * executed, executed
        if optimizer is not None and mode == "pg":
            r, v, lp = (torch.stack(x) for x in zip(*pg))
            adv = (r - v).detach()
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            loss = -(adv * lp).mean() + 0.5 * (v - r).pow(2).mean()
            pg.clear()
        if optimizer is not None:
            optimizer.zero_grad(set_to_none=True)
            (loss / window if mode == "grad" else loss).backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
            optimizer.step()
    return torch.stack(errs)


def build(spec: str, seed: int, init_std: float = 0.2):
    import snnspec
    from snnspec.train.actor_critic import ActorCritic, Drive

    net = snnspec.load(spec, backend="torch", seed=seed)
    return ActorCritic(net, 1, init_std, Drive(4, "per_input", "mean"))


def rule_rates(policy) -> list[torch.nn.Parameter]:
    """The learnable per-synapse parameters of the plastic projections' rules (SMA's rule: the trace rates)."""
    ir, params = policy.net.ir, dict(policy.named_parameters())
    return [params[f"net.params.{e.name}__{k}"] for e in ir.projections() if e.plastic
            for k, d in e.rule_params.items() if d.learnable and d.scope == "synapse"]


class NoPlasticity:
    """Within the block the rule's trace rates are 0 (no eligibility, dW = 0); restored after it."""

    def __init__(self, policy) -> None:
        self.rates = rule_rates(policy)

    def __enter__(self) -> None:
        self.saved = [p.detach().clone() for p in self.rates]
        with torch.no_grad():
            for p in self.rates:
                p.zero_()

    def __exit__(self, *exc: object) -> None:
        with torch.no_grad():
            for p, v in zip(self.rates, self.saved):
                p.copy_(v)


def parts(err: torch.Tensor, step_at: int) -> dict[str, float]:
    """Relative RMS tracking error over episode parts: the first 10 steps, the rest before the step, the first 10
    after it and the rest, each relative to c's RMS (C_RMS)."""
    T = err.shape[0]
    bounds = {"first 10": (0, 10)}
    end = step_at if step_at > 0 else T
    bounds["10..step" if step_at > 0 else "10..end"] = (10, end)
    if step_at > 0:
        bounds["step..+10"] = (step_at, step_at + 10)
        bounds["+10..end"] = (step_at + 10, T)
    return {k: float(err[a:b].mean().sqrt()) / C_RMS for k, (a, b) in bounds.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(ROOT / "examples" / "meta_gain.yaml"))
    ap.add_argument("--robots", type=int, default=128)
    ap.add_argument("--episodes", type=int, default=150, help="training episodes per network")
    ap.add_argument("--steps", type=int, default=100, help="control steps per episode")
    ap.add_argument("--window", type=int, default=25, help="truncated-BPTT window (control steps)")
    ap.add_argument("--step-at", type=int, default=0, help="control step of the mid-episode gain step (0: none)")
    ap.add_argument("--mode", choices=["grad", "pg"], default="grad",
                    help="grad: BPTT of the tracking error through the plant; pg: policy gradient (A2C-like)")
    ap.add_argument("--init-std", type=float, default=0.2, help="pg: the initial action std (learned)")
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    if not Path(args.spec).is_file():
        ap.error(f"--spec {args.spec}: no such file")
    if args.step_at and not 10 < args.step_at < args.steps - 10:
        ap.error(f"--step-at {args.step_at} must leave 10 control steps on either side (--steps {args.steps})")
    if min(args.robots, args.episodes, args.steps, args.window) < 1:
        ap.error("--robots, --episodes, --steps and --window must be positive")
    torch.set_num_threads(args.threads)
    from snnspec.errors import SpecError

    results: dict[str, dict[str, float]] = {}
    curves: dict[str, list[float]] = {}
    t_start = time.perf_counter()
    for name, plastic in (("plastic", True), ("no plasticity", False)):
        torch.manual_seed(args.seed)
        try:
            policy = build(args.spec, args.seed, args.init_std)
        except SpecError as exc:
            sys.exit(f"{exc}")
        if not plastic:
            with torch.no_grad():
                for p in rule_rates(policy):
                    p.zero_()
                    p.requires_grad_(False)
        opt = torch.optim.Adam([p for p in policy.parameters() if p.requires_grad], lr=args.lr)
        gen = torch.Generator().manual_seed(args.seed + 1)
        curve = []
        for ep in range(args.episodes):
            c, g = episode_inputs(args.robots, args.steps, args.step_at, gen)
            err = run_episode(policy, c, g, args.window, opt, args.mode, gen)
            curve.append(float(err.mean().sqrt()) / C_RMS)
            if (ep + 1) % max(1, args.episodes // 10) == 0:
                print(f"{name:14s} episode {ep + 1:4d}: relative rms error {np.mean(curve[-10:]):.4f}", flush=True)
        curves[name] = curve
        test = torch.Generator().manual_seed(10_000 + args.seed)
        c, g = episode_inputs(256, args.steps, args.step_at, test)
        with torch.no_grad():
            results[name] = parts(run_episode(policy, c, g, args.steps, None), args.step_at)
            if plastic:
                with NoPlasticity(policy):
                    results["plastic, trace rates 0"] = parts(run_episode(policy, c, g, args.steps, None), args.step_at)
    print(f"\nrelative RMS tracking error on 256 held-out robots (0 = the oracle a = c / g); "
          f"{time.perf_counter() - t_start:.0f} s")
    keys = list(next(iter(results.values())))
    print(f"{'':24s}" + "".join(f"{k:>12s}" for k in keys))
    for name, r in results.items():
        print(f"{name:24s}" + "".join(f"{r[k]:12.4f}" for k in keys))
    print(json.dumps({"args": vars(args), "results": results,
                      "curves": {k: [round(x, 5) for x in v] for k, v in curves.items()}}))


if __name__ == "__main__":
    main()
