"""benchmarks/plastic_meta_toy.py: meta-learning through the plastic synapses finds an adaptation that no
fixed network has (examples/meta_gain.yaml: the hidden gain reaches the network only through the modulators)."""

from __future__ import annotations

import math
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[2]

#: the best single mapping c -> a over g ~ U(0.5, 1.5), relative to c's RMS: sqrt(1 - E[g]^2 / E[g^2])
FLOOR = math.sqrt(1 - 1 / (1 + 1 / 12))


def test_meta_learned_plasticity_beats_every_fixed_network(benchmark_script) -> None:
    toy = benchmark_script("plastic_meta_toy")
    torch.manual_seed(0)
    policy = toy.build(str(ROOT / "examples" / "meta_gain.yaml"), seed=0)
    assert toy.rule_rates(policy), "the spec's rule has learnable trace rates"
    opt = torch.optim.Adam(policy.parameters(), lr=3e-3)
    gen = torch.Generator().manual_seed(1)
    for _ in range(20):
        c, g = toy.episode_inputs(32, 60, 0, gen)
        toy.run_episode(policy, c, g, 20, opt)
    c, g = toy.episode_inputs(256, 60, 0, torch.Generator().manual_seed(7))
    with torch.no_grad():
        adapted = toy.parts(toy.run_episode(policy, c, g, 60, None), 0)["10..end"]
        with toy.NoPlasticity(policy):
            ablated = toy.parts(toy.run_episode(policy, c, g, 60, None), 0)["10..end"]
    # with the plasticity the network tracks better than any fixed mapping can; without it, it cannot
    assert adapted < 0.85 * FLOOR, (adapted, FLOOR)
    assert ablated > FLOOR * 0.95 and ablated > adapted + 0.05, (ablated, adapted)
