"""Quantisation-aware training (``backend="fixed", array="qat"``): the fixed-point backend's integer program
as float64 torch tensors holding integers, rounding and saturation straight-through, spikes with the
spec's surrogate. Its forward is the NumPy fixed-point model's, bit for bit; its float parameters get
gradients; after training, ``to_fixed()`` gives a NumPy fixed-point model with exactly its outputs."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import snnspec

from conftest import ROOT

torch = pytest.importorskip("torch")

SPECS = ROOT / "tests" / "specs"


def _same(a: dict, b: dict, what: str) -> None:
    assert set(a) == set(b), what
    for k in a:
        tb = b[k]
        assert torch.is_tensor(tb), (what, k)
        assert np.array_equal(np.asarray(a[k]), tb.detach().numpy()), f"{what}: {k} differs"


def _shapes(m) -> dict[str, tuple[int, ...]]:
    return {k: ((v["history"], v["size"]) if v["history"] > 1 else (v["size"],)) for k, v in m.META["inputs"].items()}


def _lockstep(spec: Path, T: int, B: int, burst: float = 0.0, seed: int = 0) -> tuple:
    a = snnspec.load(spec, backend="fixed")
    q = snnspec.load(spec, backend="fixed", array="qat")
    gen = np.random.default_rng(seed)
    sa, sq = a.init_state(B), q.init_state(B)
    _same(sa, sq, "initial state")
    a.recording, q.recording = {}, {}
    shapes = _shapes(a)
    for k in range(T):
        x = {n: gen.normal(size=(B,) + s) * (burst if burst and k % 50 == 7 else 1.0) for n, s in shapes.items()}
        oa, sa = a.step(x, sa)
        oq, sq = q.step(x, sq)
        _same(oa, oq, f"outputs at step {k}")
        _same(a.recording, q.recording, f"spikes at step {k}")
        _same(sa, sq, f"state at step {k}")
    assert a.stats == q.stats  # ranges used and overflow counters, per variable
    _same(a.P, {k: v for k, v in q.P.items()}, "parameters")
    return a, q, sa


@pytest.mark.equivalence
def test_sma_with_plasticity_forward_is_bit_exact() -> None:
    """SMA with plasticity and its host modules, 300 steps x 3 samples, input bursts that saturate."""
    a, q, st_ = _lockstep(ROOT / "specs" / "sma.yaml", T=300, B=3, burst=400.0)
    assert a.stats["obs"][2] > 0
    assert np.count_nonzero(st_["plastic__dW"]) > 0
    src = open(sys.modules[type(q).__module__].__file__).read()
    assert "runtime_qat" in src and "rt.spike(" in src and "rt.shr(" in src
    assert ">>" not in src.split("class Network")[0].split("T_MAX =")[1]  # every shift through rt.shr


@pytest.mark.equivalence
def test_reward_stdp_forward_is_bit_exact() -> None:
    """reward_stdp's dW update aligns dW by 2**38 (a 61-bit sum): computed exactly as dW + ((x + h) >> 38)."""
    a, q, st_ = _lockstep(ROOT / "examples" / "reward_stdp.yaml", T=200, B=2, burst=400.0)
    assert np.count_nonzero(st_["plastic__dW"])
    src = open(sys.modules[type(q).__module__].__file__).read()
    assert "274877906944" not in src  # the 2**38 alignment is never formed


@pytest.mark.equivalence
def test_triplet_stdp_forward_is_bit_exact_or_raises() -> None:
    """triplet_stdp clips W aligned by 2**32 (a 62-bit sum) and shifts back: computed as
    clip(W + ((Δ + h) >> 30), lo >> 30, hi >> 30), never forming the wide sum. Δ itself (at W's frac + 30)
    can pass 2**53 when the rule's products are large: the run-time check then raises, after every earlier
    step agreed bit for bit; it never gives different integers."""
    a, q, st_ = _lockstep(ROOT / "examples" / "triplet_stdp.yaml", T=300, B=3, burst=400.0)
    assert np.count_nonzero(next(v for k, v in st_.items() if k.endswith("__dW")))
    src = open(sys.modules[type(q).__module__].__file__).read()
    w_update = next(line for line in src.splitlines() if line.strip().startswith("W__1 ="))
    assert "4294967296" not in w_update and "1073741824" not in w_update  # W is never scaled by 2**32 or 2**30
    with pytest.raises(ArithmeticError, match="2\\*\\*53"):
        _lockstep(ROOT / "examples" / "triplet_stdp.yaml", T=200, B=2, burst=400.0)


@pytest.mark.equivalence
def test_stochastic_rounding_forward_is_bit_exact(tmp_path: Path) -> None:
    p = tmp_path / "sma_sr.yaml"
    p.write_text((ROOT / "specs" / "sma.yaml").read_text().replace("name: sma", "name: sma_sr_qat")
                 + "\nquantization: {rounding: stochastic, seed: 3}\n")
    _, q, _ = _lockstep(p, T=100, B=2)
    assert "rt.sround" in open(sys.modules[type(q).__module__].__file__).read()


@pytest.mark.equivalence
@pytest.mark.parametrize("policy", ["saturate", "wrap"])
def test_overflow_policies_forward_is_bit_exact(tmp_path: Path, policy: str) -> None:
    p = tmp_path / f"o_{policy}.yaml"
    p.write_text((SPECS / "fixed_overflow.yaml").read_text().replace("name: fixed_overflow", f"name: ovq_{policy}")
                 .replace("{bits: 8, frac: 4}", f"{{bits: 8, frac: 4, overflow: {policy}}}"))
    a = snnspec.load(p, backend="fixed")
    q = snnspec.load(p, backend="fixed", array="qat")
    x = np.full((6, 2, 3), 2.0)
    oa, sa = a.run({"x": x}, a.init_state(2))
    oq, sq = q.run({"x": torch.tensor(x)}, q.init_state(2))
    _same(oa, oq, "outputs")
    _same(sa, sq, "state")
    assert a.stats == q.stats and a.stats["acc.v"][2] > 0
    oq["y"][-1].sum().backward()  # the last step's membrane is clipped: saturate gives zero gradient, wrap identity
    g = q.weights["x_acc__W"].grad
    assert g is not None and torch.isfinite(g).all()
    assert (g.abs().sum() > 0) == (policy == "wrap")


def test_sma_gradients_are_finite_and_nonzero() -> None:
    q = snnspec.load(ROOT / "specs" / "sma.yaml", backend="fixed", array="qat")
    gen = np.random.default_rng(1)
    X = {n: torch.tensor(gen.normal(size=(30, 4) + s) * 2.0) for n, s in _shapes(q).items()}
    out, _ = q.run(X, q.init_state(4), outputs=["action"])
    loss = (out["action"] ** 2).mean()
    loss.backward()
    for name in ("obs_h1__W", "h1_h2__W", "plastic__W", "h3_joints__W"):
        g = q.weights[name].grad
        assert g is not None and torch.isfinite(g).all(), name
        assert float(g.abs().sum()) > 0, f"{name}: zero gradient"
    assert set(dict(q.named_parameters())) == {f"weights.{k}" for k in q.formats}


def test_training_lowers_the_loss_and_deploys_without_loss() -> None:
    """A few dozen Adam steps on a regression target; the exported NumPy fixed-point model then computes
    exactly the QAT model's outputs (and integers)."""
    q = snnspec.load(SPECS / "tiny_plastic.yaml", backend="fixed", array="qat")
    B, T = 4, 30
    g = torch.Generator().manual_seed(0)
    X = {"x": (torch.rand(T, B, 3, generator=g) < 0.5).double() * 1.5,
         "m": torch.randn(T, B, 7, generator=g, dtype=torch.float64) * 0.1}
    target = 0.5 * torch.sin(torch.linspace(0, 3, T, dtype=torch.float64))[:, None, None].expand(T, B, 2)
    opt = torch.optim.Adam(q.parameters(), lr=0.02)
    losses = []
    for _ in range(25):
        out, _ = q.run(X, q.init_state(B))
        loss = ((out["y"] - target) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.5 * losses[0], losses
    n = q.to_fixed()
    assert type(n).__mro__[1].__module__.endswith("fixed.runtime")  # the NumPy fixed-point target
    with torch.no_grad():
        oq, sq = q.run(X, q.init_state(B))
    on, sn = n.run({k: v.numpy() for k, v in X.items()}, n.init_state(B))
    _same(on, oq, "deployed outputs")
    _same(sn, sq, "deployed state")
    _same({k: v for k, v in n.P.items() if not k.endswith("__f64")},
          {k: v for k, v in q.P.items() if not k.endswith("__f64")}, "deployed integers")
    assert np.abs(on["y"] - target.numpy()).mean() < np.abs(0 - target.numpy()).mean()
    assert all(np.array_equal(v, n.dequantised()[k]) for k, v in q.dequantised().items())


def test_options_and_bounds() -> None:
    with pytest.raises(ValueError, match="fixed-point program only"):
        snnspec.load(ROOT / "specs" / "sma.yaml", backend="fixed", mode="float", array="qat")
    from snnspec.backends.fixed import runtime_qat as rq

    x = torch.tensor([-5.0, -1.0, 0.0, 3.0, 7.0], requires_grad=True)
    y = rq.shr(x + 2, 2)  # nearest: (x + 2) >> 2
    assert y.tolist() == [(int(v) + 2) >> 2 for v in x.tolist()]
    y.sum().backward()
    assert x.grad.tolist() == [0.25] * 5  # straight-through: d(x / 4)/dx
    with pytest.raises(ArithmeticError, match="2\\*\\*53"):
        rq.exact(torch.tensor([2.0**53]))
