"""The recurrent minibatch: re-running a stored window from its start state, cut at the dones, gives exactly
the log-probabilities and values the closed-loop rollout computed step by step."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

import snnspec
from snnspec.train.actor_critic import ActorCritic, Drive

SPECS = Path(__file__).resolve().parents[2] / "specs"


@pytest.mark.parametrize("spec", ["sma_nonplastic.yaml", "mlp_policy.yaml"])
def test_window_reproduces_the_rollout(spec: str) -> None:
    torch.manual_seed(0)
    net = snnspec.load(SPECS / spec, backend="torch", dtype=torch.float64, seed=3)
    policy = ActorCritic(net, 12, init_std=0.7)
    T, B = 12, 5
    obs = torch.randn(T, B, 48, dtype=torch.float64) * 2
    priv = torch.randn(T, B, 4, dtype=torch.float64)
    dones = torch.zeros(T, B, dtype=torch.bool)
    dones[3, 1] = dones[7, 1] = dones[0, 4] = dones[11, 2] = True
    # a start state from some earlier steps (not the fresh one)
    state = policy.init_state(B)
    for _ in range(4):
        _, _, state, _ = policy.step(torch.randn(B, 48, dtype=torch.float64), torch.randn(B, 4, dtype=torch.float64), state)
    start = {k: v.clone() for k, v in state.items()}
    actions = torch.randn(T, B, 12, dtype=torch.float64)
    means, values, logps = [], [], []
    with torch.no_grad():
        for t in range(T):
            mean, value, state, _ = policy.step(obs[t], priv[t], state)
            means.append(mean)
            values.append(value)
            logps.append(policy.distribution(mean).log_prob(actions[t]).sum(-1))
            state = policy.reset_rows(state, dones[t])
        mean_w, value_w = policy.window(obs, priv, start, dones)
    logp_w = policy.distribution(mean_w).log_prob(actions).sum(-1)
    assert torch.allclose(mean_w, torch.stack(means), rtol=0, atol=1e-12)
    assert torch.allclose(value_w, torch.stack(values), rtol=0, atol=1e-12)
    assert torch.allclose(logp_w, torch.stack(logps), rtol=0, atol=1e-10)
    if spec == "sma_nonplastic.yaml":  # the cut matters: without it robot 1 would go on from its old state
        wrong, _ = policy.window(obs, priv, start, torch.zeros_like(dones))
        assert not torch.allclose(wrong[8:, 1], mean_w[8:, 1])


@pytest.mark.parametrize("drive", [Drive(4, "per_input", "mean"), Drive(3, "never", "last"), Drive(2, "never", "mean")])
def test_driven_window_reproduces_the_rollout(drive: Drive) -> None:
    """K network steps per control step (``actor:`` in an experiment): the window re-run equals the rollout."""
    torch.manual_seed(1)
    net = snnspec.load(SPECS / "sma_nonplastic.yaml", backend="torch", dtype=torch.float64, seed=2)
    policy = ActorCritic(net, 12, drive=drive)
    T, B = 6, 4
    obs = torch.randn(T, B, 48, dtype=torch.float64) * 2
    priv = torch.randn(T, B, 4, dtype=torch.float64)
    dones = torch.zeros(T, B, dtype=torch.bool)
    dones[2, 1] = dones[4, 3] = True
    state = policy.init_state(B)
    _, _, state, _ = policy.step(obs[0], priv[0], state)
    start = {k: v.clone() for k, v in state.items()}
    means, values = [], []
    with torch.no_grad():
        for t in range(T):
            mean, value, state, _ = policy.step(obs[t], priv[t], state)
            means.append(mean)
            values.append(value)
            state = policy.reset_rows(state, dones[t])
        mean_w, value_w = policy.window(obs, priv, start, dones)
    assert torch.allclose(mean_w, torch.stack(means), rtol=0, atol=1e-12)
    assert torch.allclose(value_w, torch.stack(values), rtol=0, atol=1e-12)
    assert float(mean_w.abs().mean()) > 0
