"""SMA's phase 1 (``a2c_phase.py``): the window re-run carries the plastic state across control steps and
windows and resets it at episode ends, and the loss reaches mu only through the plasticity, with the
gradient a finite difference predicts."""

from __future__ import annotations

from pathlib import Path

import torch

import snnspec
from snnspec.train.a2c_phase import unroll
from snnspec.train.actor_critic import ActorCritic, Drive
from snnspec.train.rollout import Rollout

TINY = Path(__file__).resolve().parents[1] / "specs" / "tiny_sma.yaml"
K = 2  # network steps per control step


def policy(surrogate: str | None = None, seed: int = 4) -> ActorCritic:
    net = snnspec.load(TINY, backend="torch", dtype=torch.float64, seed=seed, surrogate=surrogate)
    return ActorCritic(net, 2, init_std=0.5, drive=Drive(K, "per_input"))


def window(T: int, B: int, seed: int = 0) -> Rollout:
    g = torch.Generator().manual_seed(seed)
    data = Rollout.empty(T, B, 5, 2, 2, torch.device("cpu"))
    data.obs = (torch.rand(T, B, 5, generator=g) * 3).double()
    data.privileged = (torch.rand(1, B, 2, generator=g) * 2 - 1).double().expand(T, B, 2).contiguous()
    return data


def reference(pol: ActorCritic, data: Rollout, start: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Robot by robot through the generated network's ``run``: per control step K steps from fresh membranes
    with the plastic state carried, the action the mean of the K readouts; everything fresh after a done."""
    net = pol.net
    means, finals = [], []
    for b in range(data.B):
        st = {k: v[b:b + 1].clone() for k, v in start.items()}
        row = []
        for t in range(data.T):
            fresh = net.init_state(1)
            st = {k: (fresh[k] if k in pol.neuron_state else v) for k, v in st.items()}
            x = {"obs": data.obs[t, b:b + 1].expand(K, 1, 5), "privileged": data.privileged[t, b:b + 1].expand(K, 1, 2)}
            out, st = net.run(x, st, outputs=("action",))
            row.append(out["action"].mean(0)[0])
            if bool(data.dones[t, b]):
                st = net.init_state(1)
        means.append(torch.stack(row))
        finals.append(st)
    state = {k: torch.cat([f[k] for f in finals]) for k in finals[0]}
    return torch.stack(means, 1), state


def started(pol: ActorCritic, B: int) -> dict[str, torch.Tensor]:
    """A start state with plastic history (not the fresh one)."""
    state = pol.init_state(B)
    g = torch.Generator().manual_seed(11)
    with torch.no_grad():
        for _ in range(5):
            _, state = pol.act(torch.rand(B, 5, generator=g).double() * 3, torch.rand(B, 2, generator=g).double(), state)
    return state


def test_window_carries_the_plastic_state_and_resets_it_at_episode_ends() -> None:
    pol = policy()
    T, B = 8, 3
    data = window(T, B)
    data.dones[2, 0] = data.dones[5, 1] = data.dones[6, 1] = True  # robot 2 runs through
    data.start_state = started(pol, B)
    assert float(data.start_state["plastic__dW"].abs().sum()) > 0
    with torch.no_grad():
        u = unroll(pol, data)
    ref_mean, ref_state = reference(pol, data, data.start_state)
    assert torch.allclose(u.mean, ref_mean, rtol=0, atol=1e-12)
    for k, v in ref_state.items():
        assert torch.allclose(u.state[k], v, rtol=0, atol=1e-12), k
    # the step counter of the stabilisation schedule counts network steps from the episode's start
    assert u.state["t"].tolist() == [float(K * (T - 3)), float(K * 1), float(data.start_state["t"][2]) + K * T]
    assert float(u.state["plastic__dW"][2].abs().sum()) > 0
    # two windows with the state carried between them are the one long window
    first, second = window(T, B), window(T, B)
    for w in (first, second):
        w.obs, w.privileged, w.dones = data.obs[:4], data.privileged[:4], data.dones[:4]
        w.T = 4
    second.obs, second.privileged, second.dones = data.obs[4:], data.privileged[4:], data.dones[4:]
    first.start_state = data.start_state
    with torch.no_grad():
        u1 = unroll(pol, first)
        second.start_state = u1.state
        u2 = unroll(pol, second)
    assert torch.allclose(torch.cat([u1.mean, u2.mean]), u.mean, rtol=0, atol=1e-12)


def test_mu_gradient_goes_through_the_plasticity_and_matches_finite_differences() -> None:
    pol = policy(surrogate="smooth", seed=7)
    T, B = 6, 2
    data = window(T, B, seed=3)
    data.start_state = pol.init_state(B)
    weight = torch.randn(T, B, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(1))

    def loss() -> torch.Tensor:
        return (unroll(pol, data, penalty=False).mean * weight).sum()

    w = pol.net.mods["mu"].net[0].weight
    pol.zero_grad()
    loss().backward()
    grad = w.grad.clone()
    assert float(grad.abs().max()) > 1e-8
    eps = 1e-6
    fd = torch.zeros_like(w)
    with torch.no_grad():
        for idx in [(0, 0), (2, 1), (5, 0), (3, 1)]:
            w[idx] += eps
            up = loss()
            w[idx] -= 2 * eps
            down = loss()
            w[idx] += eps
            fd[idx] = (up - down) / (2 * eps)
            assert abs(float(fd[idx] - grad[idx])) <= 1e-6 * max(1.0, abs(float(grad[idx]))), (idx, fd[idx], grad[idx])
    # mu reaches the loss only through the rule: with the trace rates at 0 (no eligibility, no dW) its
    # gradient vanishes
    with torch.no_grad():
        pol.net.params["plastic__lr"].zero_()
    pol.zero_grad()
    loss().backward()
    assert w.grad is None or float(w.grad.abs().max()) == 0.0


def test_the_update_in_robot_chunks_has_the_whole_windows_gradient() -> None:
    """``update_chunk``: re-running and backpropagating the robots in chunks adds up to the one-pass gradient."""
    from types import SimpleNamespace

    from snnspec.train.a2c_phase import A2CPhaseRun

    T, B = 5, 5
    data = window(T, B, seed=5)
    data.dones[2, 1] = True
    g = torch.Generator().manual_seed(2)
    data.actions = torch.randn(T, B, 2, generator=g, dtype=torch.float64)
    grads = []
    for chunk in (0, 2):
        run = A2CPhaseRun.__new__(A2CPhaseRun)
        run.policy = policy(seed=9)
        run.cfg = SimpleNamespace(normalize_advantages=True, update_chunk=chunk, trace_penalty=0.1, value_coef=1.0,
                                  entropy=0.005, max_grad_norm=1e9, lr_decay=1.0, checkpoint_steps=0, bptt=T,
                                  memory_budget_gb=1.0)
        run.optimizer = torch.optim.SGD(run.policy.parameters(), lr=0.0)
        run.optimizer.param_groups[0]["name"] = "all"
        part = window(T, B, seed=5)
        part.dones, part.actions = data.dones, data.actions
        part.start_state = started(run.policy, B)
        with torch.no_grad():
            part.mean = unroll(run.policy, part, penalty=False).mean
        part.advantages = torch.randn(T, B, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
        part.returns = torch.randn(T, B, generator=torch.Generator().manual_seed(4), dtype=torch.float64)
        out = run.update(part)
        assert out["replay_error"] == 0.0
        grads.append({n: p.grad.clone() for n, p in run.policy.named_parameters() if p.grad is not None})
    assert grads[0].keys() == grads[1].keys() and "net.mods.mu.net.0.weight" in grads[0]
    for n in grads[0]:
        assert torch.allclose(grads[0][n], grads[1][n], rtol=1e-10, atol=1e-13), n


def test_what_the_start_policy_did_not_provide_learns_at_lr() -> None:
    """The A2C phase's groups: tensors taken from ``--start-from`` at ``actor_lr``; mu, the rule's parameters and
    any network tensor the start policy lacked (here: a projection it is pretended not to have) at ``lr``."""
    from types import SimpleNamespace

    from snnspec import policy as policy_io
    from snnspec.train.a2c_phase import A2CPhaseRun

    root = Path(__file__).resolve().parents[2]
    run = A2CPhaseRun.__new__(A2CPhaseRun)
    run.policy = ActorCritic(snnspec.load(root / "specs" / "sma.yaml"), 12, 0.3)
    run.cfg = SimpleNamespace(lr=3e-4, actor_lr=3e-5)
    run.transferred = []  # a phase without --start-from
    names = {id(p): n for n, p in run.policy.named_parameters()}

    def groups() -> dict[str, set[str]]:
        return {g["name"]: {names[id(p)] for p in g["params"]} for g in run.param_groups()}

    fresh = groups()
    run.transferred = policy_io.transfer(run.policy, root / "policies" / "sma_nonplastic_cpu")
    assert groups() == fresh  # the start policy provides exactly the non-plastic network
    assert {"net.params.plastic__lr", "net.mods.mu.net.0.weight", "log_std"} <= fresh["plastic"]
    assert "net.params.obs_h1__W" in fresh["actor"]
    run.transferred = [k for k in run.transferred if k != "params.obs_h1__W"]
    g = groups()
    assert "net.params.obs_h1__W" in g["plastic"] and "net.params.obs_h1__W" not in g["actor"]
    assert {g2["name"]: g2["lr"] for g2 in run.param_groups()} == {"actor": 3e-5, "plastic": 3e-4, "critic": 3e-4}
