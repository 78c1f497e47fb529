"""The fixed-point NumPy backend: profiles, integer semantics against a pure-Python reference, overflow
policies, the model API, the CLI report, and float-vs-fixed agreement on the SMA network."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import snnspec
from snnspec.backends.fixed import runtime as rt
from snnspec.errors import SpecError

from conftest import ROOT

SPECS = ROOT / "tests" / "specs"

# ------------------------------------------------------------------------- a pure-Python reference
def py_shift(x: int, k: int, mode: str) -> int:
    """x / 2**k as the docs define it: floor, or nearest with halves up."""
    if k <= 0:
        return x << -k
    return x >> k if mode == "floor" else (x + (1 << (k - 1))) >> k


def py_fit(x: int, bits: int, policy: str) -> int:
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    if policy == "wrap":
        return ((x - lo) % (1 << bits)) + lo
    return min(max(x, lo), hi)


def py_const(c: float, bits: int) -> tuple[int, int]:
    """The constant's mantissa and exponent: ``bits`` of magnitude, trailing zeros dropped."""
    e = math.floor(math.log2(abs(c))) + 1
    f = bits - e
    m = math.floor(abs(c) * 2.0**f + 0.5)
    while m and m % 2 == 0 and f > 0:
        m, f = m // 2, f - 1
    return (m if c > 0 else -m), f


NEURON_SPEC = """snnspec: 1
name: fixed_semantics
neurons:
  decaying:
    parameters:
      a: {a}
      th: 1.0
    state:
      v: 0.0
    update:
      - v = a * v + I
    spike:
      condition: v >= th
network:
  inputs:
    x: {{size: 1}}
  populations:
    p: {{model: decaying, size: 4}}
  projections:
    - {{from: x, to: p, weight: {{dist: constant, value: 0.5}}}}
  outputs:
    s: p
quantization:
  rounding: {rounding}
  overflow: {overflow}
  membrane: {{bits: 20, frac: 12}}
  current: {{bits: 20, frac: 12}}
"""

_models: dict[tuple, object] = {}


def neuron_module(tmp: Path, a: float, rounding: str, overflow: str):
    key = (a, rounding, overflow)
    if key not in _models:
        path = tmp / f"sem_{len(_models)}.yaml"
        path.write_text(NEURON_SPEC.format(a=a, rounding=rounding, overflow=overflow))
        _models[key] = snnspec.load(path, backend="fixed")
    return _models[key]


@pytest.fixture(scope="module")
def tmp_module(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fixed")


# --------------------------------------------------------------------------------------- profiles
def test_default_profile_is_loihi_like() -> None:
    m = snnspec.load(ROOT / "specs" / "sma.yaml", backend="fixed")
    f = m.META["formats"]
    assert f["obs_h1.W"]["bits"] == 8 and f["h1.v"]["bits"] == 24 and f["obs"]["bits"] == 16
    assert f["plastic.E_plus"]["class"] == "eligibility" and f["plastic.x_pre"]["class"] == "trace"
    assert f["plastic.m_plus"]["class"] == "modulator" and f["joints.v"]["class"] == "output"
    # 8-bit weights with a shared exponent: the largest initial weight uses the top of the range
    W = m.P["obs_h1__W"]
    assert W.dtype == np.int64 and 64 <= np.abs(W).max() <= 127


def test_storage_too_narrow_is_a_located_error() -> None:
    with pytest.raises(SpecError) as e:
        snnspec.load(SPECS / "fixed_bad_storage.yaml", backend="fixed")
    assert str(e.value).endswith("fixed_bad_storage.yaml:15:13: quantization.membrane: a 40-bit value does not fit "
                                 "its int32 storage (at most 32 bits)")


@pytest.mark.parametrize("block, message", [
    ("quantization: {use: loihii}",
     "14:21: quantization.use: unknown quantisation profile 'loihii' (did you mean 'loihi'?)"),
    ("quantization: {variables: {h.vv: {bits: 8, frac: 4}}}",
     "14:28: quantization.variables.h.vv: unknown variable 'h.vv' in the quantisation profile (did you mean 'h.v'?)"),
    ("quantization: {rounding: nearestt}",
     "14:26: quantization.rounding: the string 'nearestt' is not allowed (did you mean 'nearest'?)"),
    ("quantization: {membrane: {bits: 8, fraq: 4}}",
     "14:36: quantization.membrane.fraq: unknown field 'fraq' (did you mean 'frac'?)"),
])
def test_bad_profiles_are_located(tmp_path: Path, block: str, message: str) -> None:
    text = (SPECS / "fixed_bad_storage.yaml").read_text().split("quantization:")[0] + block + "\n"
    p = tmp_path / "q.yaml"
    p.write_text(text)
    with pytest.raises(SpecError) as e:
        snnspec.load(p, backend="fixed")
    assert f"q.yaml:{message}" in str(e.value)


# ------------------------------------------------------------------------------------- semantics
@settings(max_examples=60, deadline=None)
@given(x=st.integers(-(2**40), 2**40), k=st.integers(-8, 30), mode=st.sampled_from(["floor", "nearest"]))
def test_shift_codes_match_reference(x: int, k: int, mode: str) -> None:
    from snnspec.backends.fixed.printer import FixedPrinter, Val

    class P:  # the parts of a profile the printer reads
        rounding = mode
    pr = FixedPrinter({}, P(), "test", [])  # type: ignore[arg-type]
    v = pr.shift(Val("x", 20, 41), k)
    got = eval(v.code, {"x": np.array([x], dtype=np.int64), "np": np, "rt": rt})  # the generated text itself
    assert int(np.asarray(got)[0]) == py_shift(x, k, mode)


@settings(max_examples=80, deadline=None)
@given(xs=st.lists(st.integers(-(2**20), 2**20), min_size=1, max_size=6), bits=st.integers(2, 16),
       policy=st.sampled_from(["saturate", "wrap"]))
def test_fit_matches_reference(xs: list[int], bits: int, policy: str) -> None:
    ST: dict = {}
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    got = rt.fit(np.array(xs, dtype=np.int64), lo, hi, policy, "v", ST)
    assert got.tolist() == [py_fit(x, bits, policy) for x in xs]
    assert ST["v"][2] == sum(1 for x in xs if x < lo or x > hi)
    assert ST["v"][0] == min(xs + [0]) and ST["v"][1] == max(xs + [0])


def test_fit_error_policy_raises() -> None:
    with pytest.raises(rt.FixedOverflowError, match="left the range"):
        rt.fit(np.array([5, 300]), -128, 127, "error", "v", {})


@settings(max_examples=40, deadline=None)
@given(x=st.integers(-(2**30), 2**30), k=st.integers(1, 20), seed=st.integers(0, 1000), t=st.integers(1, 10**6))
def test_stochastic_rounding_is_a_floor_or_a_ceiling_and_reproducible(x: int, k: int, seed: int, t: int) -> None:
    xs = np.full((2, 50), x, dtype=np.int64)
    tt = np.array([t, t + 1], dtype=np.int64)
    a = rt.sround(xs, k, 3, (seed, tt))
    b = rt.sround(xs, k, 3, (seed, tt))
    assert np.array_equal(a, b)
    assert set(np.unique(a).tolist()) <= {x >> k, (x >> k) + 1}
    c = rt.sround_shared(xs[0], k, 3, (seed, tt))  # a value with no batch axis
    assert set(np.unique(c).tolist()) <= {x >> k, (x >> k) + 1}


def test_stochastic_rounding_is_unbiased() -> None:
    x = np.full((4, 25_000), 5 * 2**8 + 77, dtype=np.int64)  # 5.30078125 at 8 fractional bits
    got = rt.sround(x, 8, 1, (0, np.arange(1, 5, dtype=np.int64)))
    assert abs(got.mean() - x[0, 0] / 256) < 0.01
    # a pure-Python reference of the counter-based hash
    def h32(seed: int, site: int, t: int, idx: int) -> int:
        M = 0xFFFFFFFF
        h = (seed * 0x9E3779B1 + site * 0x85EBCA77 + (t & M) * 0x7FEB352D + idx) & M
        h ^= h >> 16
        h = (h * 0x7FEB352D) & M
        h ^= h >> 15
        h = (h * 0x2C1B3C6D) & M
        return h ^ (h >> 16)
    for i in (0, 1, 7, 24_999):
        r = h32(0, 1, 3, i) >> (32 - 8)
        assert got[2, i] == (int(x[2, i]) + r) >> 8


@pytest.mark.parametrize("rounding", ["floor", "nearest"])
@pytest.mark.parametrize("policy", ["saturate", "wrap"])
@settings(max_examples=25, deadline=None)
@given(v0=st.lists(st.integers(-(2**19), 2**19 - 1), min_size=4, max_size=4),
       I=st.lists(st.integers(-(2**19), 2**19 - 1), min_size=4, max_size=4),
       a=st.sampled_from([0.9048374180359595, 0.7, 0.995, 0.3]))
def test_generated_neuron_step_matches_reference(tmp_module: Path, rounding: str, policy: str, v0, I, a) -> None:
    m = neuron_module(tmp_module, a, rounding, policy)
    mod = sys.modules[type(m).__module__]
    fn = next(getattr(mod, n) for n in dir(mod) if n.startswith("neuron_"))
    ST: dict = {}
    t = np.ones((1, 1), dtype=np.int64)
    s, v2 = fn(np.array([I], dtype=np.int64), t, (0, t[:, 0]), ST, "p", np.array([v0], dtype=np.int64))
    mant, f = py_const(a, 12)
    th = 1 << 12
    for j in range(4):
        v1 = py_fit(py_shift(mant * v0[j] + (I[j] << f), f, rounding), 20, policy)
        spike = int(v1 - th >= 0)
        assert s[0, j] == spike
        assert v2[0, j] == py_fit(v1 - spike * th, 20, policy)


# -------------------------------------------------------------------------------------- overflow
def test_overflow_is_saturated_and_counted() -> None:
    m = snnspec.load(SPECS / "fixed_overflow.yaml", backend="fixed")
    out, _ = m.run({"x": np.full((5, 2, 3), 2.0)}, m.init_state(2))
    assert np.all(out["y"][0] == 6.0) and np.all(out["y"][1:] == 127 / 16)  # saturated at the top of [-8, 8)
    rep = {r["variable"]: r for r in m.report()}
    assert rep["acc.v"]["overflows"] == 4 * 2 * 2 and rep["acc.v"]["range"] == [-8.0, 127 / 16]
    assert rep["acc.v"]["used"][1] > 8  # the range the assignments produced, before saturation


@pytest.mark.parametrize("policy", ["error", "wrap"])
def test_overflow_policies(tmp_path: Path, policy: str) -> None:
    text = (SPECS / "fixed_overflow.yaml").read_text().replace("{bits: 8, frac: 4}", f"{{bits: 8, frac: 4, overflow: {policy}}}")
    p = tmp_path / "o.yaml"
    p.write_text(text)
    m = snnspec.load(p, backend="fixed")
    if policy == "error":
        with pytest.raises(rt.FixedOverflowError, match="acc.v"):
            m.run({"x": np.full((5, 2, 3), 2.0)}, m.init_state(2))
    else:
        out, _ = m.run({"x": np.full((2, 1, 3), 2.0)}, m.init_state(1))
        # step 2: 0.5 * 6 + 6 = 9 = 144/16 wraps to 144 - 256 = -112
        assert out["y"][1, 0, 0] == -112 / 16


# ------------------------------------------------------------------------------------------- API
def test_api_step_run_reset() -> None:
    m = snnspec.load(ROOT / "specs" / "sma.yaml", backend="fixed")
    r = np.random.default_rng(0)
    X = {"obs": r.normal(size=(6, 3, 48)), "privileged": r.normal(size=(6, 3, 4))}
    out, s1 = m.run(X, m.init_state(3))
    assert out["action"].shape == (6, 3, 12) and out["value"].shape == (6, 3, 1)
    st_ = m.init_state(3)
    for k in range(6):
        o, st_ = m.step({n: v[k] for n, v in X.items()}, st_)
        assert np.array_equal(o["action"], out["action"][k])
    assert all(np.array_equal(st_[k], s1[k]) for k in s1)
    only, s2 = m.run(X, m.init_state(3), outputs=("action",))  # the critic is not computed
    assert list(only) == ["action"] and np.array_equal(only["action"], out["action"])
    assert all(np.array_equal(s2[k], s1[k]) for k in s1)
    assert all(v.dtype == np.int64 for v in s1.values())
    fresh = m.init_state(3)
    r2 = m.reset_rows(s1, np.array([True, False, True]))
    for k in s1:
        assert np.array_equal(r2[k][0], fresh[k][0]) and np.array_equal(r2[k][1], s1[k][1])


def test_cli_writes_module_and_report(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from snnspec.cli import app

    res = CliRunner().invoke(app, ["compile", str(ROOT / "specs" / "sma.yaml"), "-o", str(tmp_path), "--backend", "fixed", "--no-png"])
    assert res.exit_code == 0, res.output
    src = (tmp_path / "fixed" / "sma.py").read_text()
    step = src.split("def _step")[1]
    assert "def rule_" in src and "rt.fit(" in src and "np.float" not in step and "np.float" not in src.split("class Network")[0]
    rep = (tmp_path / "fixed" / "quantization.txt").read_text()
    assert "plastic.E_plus" in rep and "overflows" in rep


# ---------------------------------------------------------------------------------- equivalence
def _agreement(spec: Path, T: int, B: int, seed: int = 1):
    """Fixed vs the float64 reference of the same quantised model (weights, constants, inputs)."""
    fx = snnspec.load(spec, backend="fixed")
    fl = snnspec.load(spec, backend="fixed", mode="float", constants="quantised")
    fl.load_tensors(fx.dequantised())
    r = np.random.default_rng(seed)
    frac = {k: fx.META["formats"][k]["frac"] for k in fx.input_sizes if k in fx.META["formats"]}
    X = {k: r.normal(size=(T, B, v)) for k, v in fx.input_sizes.items()}
    X = {k: (np.floor(v * 2.0 ** frac[k] + 0.5) / 2.0 ** frac[k] if k in frac else v) for k, v in X.items()}
    sa, sb = fx.init_state(B), fl.init_state(B)
    fx.recording, fl.recording = {}, {}
    for k in range(T):
        oa, sa = fx.step({n: v[k] for n, v in X.items()}, sa)
        ob, sb = fl.step({n: v[k] for n, v in X.items()}, sb)
        yield k, fx, fl, oa, ob


@pytest.mark.equivalence
def test_sma_float_vs_fixed_spikes_and_readout() -> None:
    """Spike agreement >= 99 % of neuron-steps (every spiking population) over 100 steps, and the readout
    bound: the readout (li, beta = 0) is exactly s_h3 @ W, so |y_fixed - y_float| <= |Δs_h3| @ |W| + 2^-(f+1)
    elementwise, with f the output's fractional bits."""
    spec = ROOT / "specs" / "sma.yaml"
    agree: dict[str, list[float]] = {}
    for k, fx, fl, oa, ob in _agreement(spec, T=100, B=8):
        for p, s in fx.recording.items():
            if p != "joints":
                agree.setdefault(p, []).append(float((s == fl.recording[p]).mean()))
        W = np.abs(fx.dequantised()["h3_joints__W"])
        ds = np.abs(fx.recording["h3"] - fl.recording["h3"])
        bound = ds @ W + 2.0 ** -(fx.META["formats"]["joints.v"]["frac"] + 1) + 1e-12
        assert np.all(np.abs(oa["action"] - ob["action"]) <= bound)
    rates = {p: float(np.mean(v)) for p, v in agree.items()}
    assert min(rates.values()) >= 0.99, rates
    assert np.allclose(oa["value"], ob["value"])  # the critic is a float module on the host in both


@pytest.mark.equivalence
def test_tiny_plastic_float_vs_fixed() -> None:
    spec = SPECS / "tiny_plastic.yaml"
    same = total = 0
    for k, fx, fl, oa, ob in _agreement(spec, T=60, B=16):
        for p, s in fx.recording.items():
            if p != "y":
                same += int((s == fl.recording[p]).sum())
                total += s.size
    assert same / total >= 0.99


@pytest.mark.parametrize("spec", __import__("conftest").network_specs(), ids=lambda p: p.name)
def test_every_network_spec_runs_in_fixed_point(spec: Path) -> None:
    m = snnspec.load(spec, backend="fixed")
    gen = np.random.default_rng(0)
    X = {k: gen.normal(size=(3, 2) + ((v["history"], v["size"]) if v["history"] > 1 else (v["size"],)))
         for k, v in m.META["inputs"].items()}
    out, st_ = m.run(X, m.init_state(2))
    assert all(np.all(np.isfinite(v)) for v in out.values())
    assert all(v.dtype == np.int64 for v in st_.values())


@pytest.mark.equivalence
def test_float_reference_equals_the_torch_backend() -> None:
    """The float64 NumPy reference (the same generated programs as the fixed-point code) against the Torch
    backend with the same weights: SMA with plasticity, 40 steps, to rounding error; and a fixed-point
    model takes the Torch weights too."""
    torch = pytest.importorskip("torch")
    spec = ROOT / "specs" / "sma.yaml"
    tm = snnspec.load(spec, backend="torch", dtype=torch.float64)
    fl = snnspec.load(spec, backend="fixed", mode="float")
    fl.load_torch(tm)
    B, T = 4, 40
    r = np.random.default_rng(0)
    X = {k: r.normal(size=(T, B, v)) for k, v in fl.input_sizes.items()}
    with torch.no_grad():
        ot, _ = tm.run({k: torch.tensor(v) for k, v in X.items()}, tm.init_state(B))
    of, _ = fl.run(X, fl.init_state(B))
    for k in ot:
        assert np.allclose(ot[k].numpy(), of[k], rtol=0, atol=1e-12), k
    fx = snnspec.load(spec, backend="fixed")
    fx.load_torch(tm)
    W = tm.tensors()["obs_h1__W"].detach().numpy()
    assert np.abs(fx.dequantised()["obs_h1__W"] - W).max() <= 2.0 ** -(fx.META["formats"]["obs_h1.W"]["frac"] + 1)


def test_function_of_a_variable_is_a_located_error(tmp_path: Path) -> None:
    p = tmp_path / "f.yaml"
    p.write_text("""snnspec: 1
neurons:
  squash:
    state: {v: 0.0}
    update:
      - v = tanh(0.5 * v + I)
    output: v
network:
  inputs: {x: {size: 2}}
  readouts: {r: {model: squash, size: 2}}
  projections: [{from: x, to: r}]
  outputs: {y: r}
""")
    with pytest.raises(SpecError) as e:
        snnspec.load(p, backend="fixed")
    assert "f.yaml:5:5: neurons.squash.update: 'tanh' of a variable has no fixed-point form" in str(e.value)
    assert snnspec.load(p, backend="fixed", mode="float").META["mode"] == "float"


def test_stochastic_rounding_network_is_seeded(tmp_path: Path) -> None:
    """SMA with stochastic rounding: the same seed gives the same integers, another seed other ones, and
    the spikes still agree with nearest rounding almost everywhere."""
    base = (ROOT / "specs" / "sma.yaml").read_text()
    models = {}
    for name, extra in (("s0", "rounding: stochastic, seed: 0"), ("s0b", "rounding: stochastic, seed: 0"),
                        ("s1", "rounding: stochastic, seed: 1"), ("near", "rounding: nearest")):
        p = tmp_path / f"{name}.yaml"
        p.write_text(base.replace("name: sma", f"name: sma_{name}") + f"\nquantization: {{{extra}}}\n")
        models[name] = snnspec.load(p, backend="fixed")
    gen = np.random.default_rng(0)
    X = {"obs": gen.normal(size=(20, 2, 48)), "privileged": gen.normal(size=(20, 2, 4))}
    outs = {k: m.run(X, m.init_state(2))[1] for k, m in models.items()}
    assert all(np.array_equal(outs["s0"][k], outs["s0b"][k]) for k in outs["s0"])
    assert not np.array_equal(outs["s0"]["plastic__E_plus"], outs["s1"]["plastic__E_plus"])
    v0, vn = outs["s0"]["h1__v"], outs["near"]["h1__v"]
    assert np.abs(v0 - vn).max() * 2.0 ** -16 < 0.5


def test_profile_change_regenerates(tmp_path: Path) -> None:
    p = tmp_path / "o.yaml"
    text = (SPECS / "fixed_overflow.yaml").read_text()
    p.write_text(text)
    a = snnspec.load(p, backend="fixed")
    p.write_text(text.replace("{bits: 8, frac: 4}", "{bits: 12, frac: 4}"))
    b = snnspec.load(p, backend="fixed")
    assert a.META["formats"]["acc.v"]["bits"] == 8 and b.META["formats"]["acc.v"]["bits"] == 12


def test_blas_products_equal_int64_products(tmp_path: Path) -> None:
    base = (ROOT / "specs" / "sma.yaml").read_text()
    p = tmp_path / "noblas.yaml"
    p.write_text(base.replace("name: sma", "name: sma_noblas") + "\nquantization: {blas: false}\n")
    a, b = snnspec.load(ROOT / "specs" / "sma.yaml", backend="fixed"), snnspec.load(p, backend="fixed")
    assert "rt.imatmul" not in open(sys.modules[type(b).__module__].__file__).read()
    gen = np.random.default_rng(0)
    X = {"obs": gen.normal(size=(10, 3, 48)), "privileged": gen.normal(size=(10, 3, 4))}
    sa, sb = a.run(X, a.init_state(3))[1], b.run(X, b.init_state(3))[1]
    assert all(np.array_equal(sa[k], sb[k]) for k in sa)


@pytest.mark.equivalence
def test_sma_fixed_vs_unquantised_float_pooled_agreement() -> None:
    """The stronger reading of the goal: against the float model with *exact* constants (exp(-1/10), not its
    12-bit mantissa) and the same weights, >= 99 % of all spiking neuron-steps agree over 100 steps (measured
    99.6 %; per population h1 99.99 %, h2 99.4 %, h3 97.4 %: quantisation error compounds with depth)."""
    spec = ROOT / "specs" / "sma.yaml"
    fx = snnspec.load(spec, backend="fixed")
    fl = snnspec.load(spec, backend="fixed", mode="float", constants="exact")
    fl.load_tensors(fx.dequantised())
    r = np.random.default_rng(1)
    T, B = 100, 8
    frac = {k: fx.META["formats"][k]["frac"] for k in fx.input_sizes if k in fx.META["formats"]}
    X = {k: r.normal(size=(T, B, v)) for k, v in fx.input_sizes.items()}
    X = {k: (np.floor(v * 2.0 ** frac[k] + 0.5) / 2.0 ** frac[k] if k in frac else v) for k, v in X.items()}
    sa, sb = fx.init_state(B), fl.init_state(B)
    fx.recording, fl.recording = {}, {}
    same = total = 0
    for k in range(T):
        _, sa = fx.step({n: v[k] for n, v in X.items()}, sa)
        _, sb = fl.step({n: v[k] for n, v in X.items()}, sb)
        for p, s in fx.recording.items():
            if p != "joints":
                same += int((s == fl.recording[p]).sum())
                total += s.size
    assert same / total >= 0.99, same / total


@pytest.mark.equivalence
@pytest.mark.parametrize("spec", ["tests/specs/sparse_plastic.yaml", "tests/specs/field_inputs.yaml", "specs/sma.yaml",
                                  "specs/sma_estimator.yaml"])
def test_both_backends_build_the_same_network_from_a_seed(spec: str) -> None:
    """One RNG (``snnspec.initializers``) for both backends: the same seed gives the same weights, sparse
    connectivity masks and module parameters (MLPs, constants, RMA's convolutions), and — without copying
    anything across — the same outputs of a 30-step run with plasticity."""
    torch = pytest.importorskip("torch")
    tm = snnspec.load(ROOT / spec, backend="torch", dtype=torch.float64, seed=5)
    fl = snnspec.load(ROOT / spec, backend="fixed", mode="float", seed=5)
    tt = {k: v.detach().numpy() for k, v in tm.tensors().items()}
    for name, value in fl.float_tensors.items():
        assert np.array_equal(tt[name], value), name
    for name, mask in fl.masks.items():
        assert np.array_equal(getattr(tm, name + "__mask").numpy(), mask), name
    for name, mod in fl.mods.items():
        if hasattr(mod, "layers"):  # MLP: W [in, out]
            lins = [m for m in tm.mods[name].net if hasattr(m, "weight")]
            for lin, (W, b) in zip(lins, mod.layers, strict=True):
                assert np.array_equal(lin.weight.detach().numpy().T, W) and np.array_equal(lin.bias.detach().numpy(), b)
        elif hasattr(mod, "convs"):  # conv_history
            tmod = tm.mods[name]
            assert np.array_equal(tmod.embed[0].weight.detach().numpy().T, mod.embed[0])
            assert np.array_equal(tmod.head[0].bias.detach().numpy(), mod.head[1])
            for conv, (W, b, _, _) in zip(tmod.convs[0::2], mod.convs, strict=True):
                assert np.array_equal(conv.weight.detach().numpy(), W) and np.array_equal(conv.bias.detach().numpy(), b)
        else:  # constant
            assert np.array_equal(tm.mods[name].value.detach().numpy(), mod.value)
    if spec.startswith("tests/specs/sparse"):
        assert 0 < fl.masks["plastic__W"].mean() < 1 and 0 < fl.masks["x_a__W"].mean() < 1
    if spec.startswith("tests/specs/field"):
        assert fl.masks["x_a__W"][:2].sum() == 0 and fl.masks["x_a__W"][2:].all()
    B, T = 3, 30
    r = np.random.default_rng(1)
    frames = lambda i: (i["history"],) if i.get("history", 1) > 1 else ()  # noqa: E731
    X = {k: r.normal(size=(T, B, *frames(i), i["size"])) for k, i in fl.META["inputs"].items()}
    with torch.no_grad():
        ot, _ = tm.run({k: torch.tensor(v) for k, v in X.items()}, tm.init_state(B))
    of, _ = fl.run(X, fl.init_state(B))
    for k in ot:
        assert np.allclose(ot[k].numpy(), of[k], rtol=0, atol=1e-12), k
