"""The Torch integer emulation (``backend="fixed", array="torch"``): the fixed-point backend's generated
integer program on int64 torch tensors, bit-exact with the NumPy fixed-point backend — every output, spike,
state variable, plastic weight and overflow counter equal at every step."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import snnspec
from snnspec.backends.fixed import runtime as rt

from conftest import ROOT

torch = pytest.importorskip("torch")

SPECS = ROOT / "tests" / "specs"


def _pair(spec: Path):
    return snnspec.load(spec, backend="fixed"), snnspec.load(spec, backend="fixed", array="torch")


def _shapes(m) -> dict[str, tuple[int, ...]]:
    return {k: ((v["history"], v["size"]) if v["history"] > 1 else (v["size"],)) for k, v in m.META["inputs"].items()}


def _same(a: dict, b: dict, what: str) -> None:
    assert set(a) == set(b), what
    for k in a:
        tb = b[k]
        assert torch.is_tensor(tb), (what, k)
        assert np.array_equal(a[k], tb.numpy()), f"{what}: {k} differs"


def _lockstep(spec: Path, T: int, B: int, seed: int = 0, burst: float = 0.0) -> tuple:
    """Both targets stepped on the same random inputs; everything compared at every step. ``burst``: every
    50th step's inputs are scaled by it (past the input format, so that saturation is counted)."""
    a, b = _pair(spec)
    _same(a.P, b.P, "parameters")
    gen = np.random.default_rng(seed)
    sa, sb = a.init_state(B), b.init_state(B)
    _same(sa, sb, "initial state")
    a.recording, b.recording = {}, {}
    shapes = _shapes(a)
    for k in range(T):
        x = {n: gen.normal(size=(B,) + s) * (burst if burst and k % 50 == 7 else 1.0) for n, s in shapes.items()}
        oa, sa = a.step(x, sa)
        ob, sb = b.step(x, sb)
        _same(oa, ob, f"outputs at step {k}")
        _same(a.recording, b.recording, f"spikes at step {k}")
        _same(sa, sb, f"state at step {k}")
        assert all(v.dtype == torch.int64 for v in sb.values())
    assert a.stats == b.stats  # ranges used and overflow counters, per variable
    _same(a.P, b.P, "parameters after the run")
    return a, b, sa


@pytest.mark.equivalence
def test_sma_with_plasticity_is_bit_exact() -> None:
    """SMA with its plasticity and host modules (mu, critic), 1,000 steps x 3 samples; input bursts every
    50 steps saturate the inputs, so the overflow counters are exercised too."""
    a, b, st_ = _lockstep(ROOT / "specs" / "sma.yaml", T=1000, B=3, burst=400.0)
    assert a.stats["obs"][2] > 0 and a.stats["obs"][2] == b.stats["obs"][2]
    assert np.count_nonzero(st_["plastic__dW"]) > 0  # the plasticity did change the weights
    assert b.report() == a.report()


@pytest.mark.equivalence
def test_triplet_stdp_is_bit_exact() -> None:
    a, b, st_ = _lockstep(ROOT / "examples" / "triplet_stdp.yaml", T=1000, B=3, burst=400.0)
    assert np.count_nonzero(next(v for k, v in st_.items() if k.endswith("__dW")))
    overflows = {k: v[2] for k, v in a.stats.items() if v[2]}
    assert overflows, "the run should saturate somewhere, so that counters are compared"
    assert overflows == {k: v[2] for k, v in b.stats.items() if v[2]}


@pytest.mark.equivalence
def test_stochastic_rounding_is_bit_exact(tmp_path: Path) -> None:
    p = tmp_path / "sma_sr.yaml"
    p.write_text((ROOT / "specs" / "sma.yaml").read_text().replace("name: sma", "name: sma_sr_torch")
                 + "\nquantization: {rounding: stochastic, seed: 3}\n")
    a, _, _ = _lockstep(p, T=150, B=2)
    assert "rt.sround" in open(sys.modules[type(a).__module__].__file__).read()


@pytest.mark.equivalence
def test_int64_products_are_bit_exact(tmp_path: Path) -> None:
    """``blas: false``: every integer product an int64 matmul (``xp.matmul`` / ``@`` on int64 tensors)."""
    p = tmp_path / "sma_noblas.yaml"
    p.write_text((ROOT / "specs" / "sma.yaml").read_text().replace("name: sma", "name: sma_noblas_torch")
                 + "\nquantization: {blas: false}\n")
    a, _, _ = _lockstep(p, T=50, B=2)
    assert "rt.imatmul" not in open(sys.modules[type(a).__module__].__file__).read()


@pytest.mark.equivalence
@pytest.mark.parametrize("policy", ["saturate", "wrap", "error"])
def test_overflow_policies_are_bit_exact(tmp_path: Path, policy: str) -> None:
    p = tmp_path / f"o_{policy}.yaml"
    p.write_text((SPECS / "fixed_overflow.yaml").read_text().replace("name: fixed_overflow", f"name: ov_{policy}")
                 .replace("{bits: 8, frac: 4}", f"{{bits: 8, frac: 4, overflow: {policy}}}"))
    a, b = _pair(p)
    x = np.full((6, 2, 3), 2.0)
    if policy == "error":
        for m in (a, b):
            with pytest.raises(rt.FixedOverflowError, match="acc.v"):
                m.run({"x": x}, m.init_state(2))
        assert a.stats == b.stats
        return
    oa, sa = a.run({"x": x}, a.init_state(2))
    ob, sb = b.run({"x": torch.tensor(x)}, b.init_state(2))  # tensors in work as arrays do
    _same(oa, ob, "outputs")
    _same(sa, sb, "state")
    assert a.stats == b.stats and a.stats["acc.v"][2] > 0


def test_generated_code_and_api() -> None:
    a, b = _pair(ROOT / "specs" / "sma.yaml")
    src_a = open(sys.modules[type(a).__module__].__file__).read()
    src_b = open(sys.modules[type(b).__module__].__file__).read()
    assert "runtime_torch" in src_b and "xp." not in src_a and "runtime_torch" not in src_a
    step_b = src_b.split("import numpy as np")[1]
    assert "np." not in step_b.replace("xp.", "").replace(".np", "")  # every array call goes through xp
    # the same program: identical once the array spellings are mapped back
    norm = src_b.replace("runtime_torch as rt", "runtime as rt").replace(".long()", ".astype(np.int64)").replace("xp.", "np.")
    body = lambda s: s.split("T_MAX =")[1].split("class Network")[0]  # noqa: E731
    assert body(norm) == body(src_a)
    # run, reset_rows, load_tensors (floats quantised as the NumPy target does) and dequantised
    gen = np.random.default_rng(0)
    X = {"obs": gen.normal(size=(5, 3, 48)), "privileged": gen.normal(size=(5, 3, 4))}
    oa, sa = a.run(X, a.init_state(3))
    ob, sb = b.run(X, b.init_state(3))
    _same(oa, ob, "run outputs")
    _same(sa, sb, "run state")
    done = np.array([True, False, True])
    _same(a.reset_rows(sa, done), b.reset_rows(sb, torch.tensor(done)), "reset rows")
    W = {k: v * 0.5 for k, v in a.dequantised().items()}
    a.load_tensors(W)
    b.load_tensors({k: torch.tensor(v) for k, v in W.items()})
    _same(a.P, b.P, "loaded parameters")
    assert all(np.array_equal(v, b.dequantised()[k]) for k, v in a.dequantised().items())
    with pytest.raises(ValueError, match="fixed-point program only"):
        snnspec.load(ROOT / "specs" / "sma.yaml", backend="fixed", mode="float", array="torch")
