"""Does a small step along the gradient do what the gradient says? PPO's premise, measured for an actor spec.

    python benchmarks/snn_sensitivity.py sma_nonplastic.yaml mlp_policy.yaml
    python benchmarks/snn_sensitivity.py sma_nonplastic.yaml:4:per_input        # K = 4 steps per input, reset

For each actor (a network spec, optionally ``:K:reset`` for the trainer's drive), 256 robots collect two
24-step windows with the fresh policy on ``specs/sma_quadruped.yaml``'s environment; then every actor weight
moves by -eps * sign(g), g the gradient of PPO's surrogate loss (the direction of Adam's first step), and the
window is re-run. Printed per eps: KL(old || new) per step, mean |d mu|, the actual change of the surrogate loss
and the change a linear model predicts (-eps * |g|_1). A smooth actor (the MLP) matches the prediction; an actor
whose output jumps with every spike flip does not, and PPO's small trust-region steps turn into noise.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from snnspec.train.actor_critic import Drive
from snnspec.train.experiment import load_experiment
from snnspec.train.ppo import gaussian_kl
from snnspec.train.ppo_phase import PPOPhaseRun

ROOT = Path(__file__).resolve().parents[1]


def measure(arg: str, eps_values: tuple[float, ...] = (1e-4, 1e-5, 1e-6)) -> None:
    spec, *rest = arg.split(":")
    drive = Drive(int(rest[0]), rest[1] if len(rest) > 1 else "never") if rest else Drive()
    sets = ["phases.pretrain.num_envs=256", f"phases.pretrain.policy={spec}",
            f"phases.pretrain.actor.steps_per_input={drive.steps_per_input}", f"phases.pretrain.actor.reset={drive.reset}"]
    exp = load_experiment(ROOT / "specs" / "sma_quadruped.yaml", overrides=sets)
    run = PPOPhaseRun(exp.phase("pretrain"), Path("/nonexistent"), seed=0, echo=lambda s: None)
    for _ in range(2):
        data, stats = run.collect()
    pol = run.policy
    mean, _ = pol.window(data.obs, data.privileged, data.start_state, data.dones)
    adv = (data.advantages - data.advantages.mean()) / data.advantages.std()
    logp = pol.distribution(mean).log_prob(data.actions).sum(-1)
    loss = -(torch.exp(logp - data.log_prob) * adv).mean()
    pol.zero_grad()
    loss.backward()
    actor, _ = pol.parameter_groups()
    movable = [p for p in actor if p is not pol.log_std]
    base = [p.detach().clone() for p in movable]
    grads = [p.grad.detach().clone() if p.grad is not None else torch.zeros_like(p) for p in movable]
    rates = {k[5:]: round(v, 3) for k, v in stats.items() if k.startswith("rate/")}
    print(f"{arg}: firing rates {rates}, mean |mu| {mean.abs().mean().item():.3f}")
    for eps in eps_values:
        with torch.no_grad():
            for p, b, g in zip(movable, base, grads):
                p.copy_(b - eps * g.sign())
            moved, _ = pol.window(data.obs, data.privileged, data.start_state, data.dones)
            kl = gaussian_kl(data.mean, pol.std, moved, pol.std).mean().item()
            lp = pol.distribution(moved).log_prob(data.actions).sum(-1)
            dloss = -(torch.exp(lp - data.log_prob) * adv).mean().item() - loss.item()
            for p, b in zip(movable, base):
                p.copy_(b)
        pred = -eps * sum(g.abs().sum().item() for g in grads)
        print(f"   eps {eps:g}: KL {kl:.2e}  |d mu| {(moved - mean).abs().mean().item():.2e}  "
              f"d loss {dloss:+.2e}  (linear prediction {pred:+.2e})")
    run.env.close()


if __name__ == "__main__":
    torch.set_num_threads(2)
    for a in sys.argv[1:] or ["sma_nonplastic.yaml", "sma_nonplastic.yaml:4:per_input", "mlp_policy.yaml"]:
        measure(a)
