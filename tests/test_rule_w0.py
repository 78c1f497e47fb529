"""``W0`` in a rule: the weight an episode starts from, read-only, so that a rule can pull its plastic part back
(tests/specs/decaying_plastic.yaml: dW <- (1 - decay) dW + lr M s_pre s_post). Against a hand loop, in both
backends, through finite differences, and in the group kernel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import snnspec  # noqa: E402
from conftest import window_with_grads  # noqa: E402

SPEC = Path(__file__).parent / "specs" / "decaying_plastic.yaml"


def _inputs(T: int, B: int, seed: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {"x": torch.rand(T, B, 3, generator=g, dtype=torch.float64) * 1.5,
            "m": torch.randn(T, B, 4, generator=g, dtype=torch.float64)}


def test_plastic_part_decays_towards_w0_as_a_hand_loop() -> None:
    model = snnspec.load(SPEC, dtype=torch.float64)
    P = {k: v.detach() for k, v in model.tensors().items()}
    T, B = 40, 3
    X = _inputs(T, B, 2)
    with torch.no_grad():
        out, st = model.run(X, model.init_state(B), outputs=("y", "a", "b"))
    lr, decay = P["plastic__lr"], P["plastic__decay"]
    dW = torch.zeros(B, 5, 4, dtype=torch.float64)
    norms = []
    for k in range(T):
        s_a, s_b = out["a"][k], out["b"][k]
        dW = (1 - decay) * dW + lr * X["m"][k][:, None, :] * s_a[:, :, None] * s_b[:, None, :]
        norms.append(float(dW.abs().max()))
    torch.testing.assert_close(st["plastic__dW"], dW, rtol=1e-10, atol=1e-12)
    assert out["b"].mean() > 0.05 and max(norms) > 0.05, "the check needs spikes and weights that move"
    fl = snnspec.load(SPEC, backend="fixed", mode="float")
    fl.load_torch(model)
    of, sf = fl.run({k: v.numpy() for k, v in X.items()}, fl.init_state(B))
    assert abs(of["y"] - out["y"].numpy()).max() < 1e-12
    assert abs(sf["plastic__dW"].reshape(B, 5, 4) - dW.numpy()).max() < 1e-12


def test_without_modulation_the_plastic_part_decays_geometrically() -> None:
    model = snnspec.load(SPEC, dtype=torch.float64)
    T, B = 10, 2
    X = {"x": torch.rand(T, B, 3, dtype=torch.float64), "m": torch.zeros(T, B, 4, dtype=torch.float64)}
    start = model.init_state(B)
    start["plastic__dW"] = torch.full_like(start["plastic__dW"], 0.5)
    with torch.no_grad():
        _, st = model.run(X, start)
    decay = float(model.tensors()["plastic__decay"].detach())
    torch.testing.assert_close(st["plastic__dW"], torch.full_like(st["plastic__dW"], 0.5 * (1 - decay) ** T))


def test_gradients_through_w0_and_decay_match_finite_differences() -> None:
    torch.manual_seed(0)
    model = snnspec.load(SPEC, dtype=torch.float64, surrogate="smooth", checkpoint_steps=0)
    names = [n for n, _ in model.named_parameters()]
    assert any(n.endswith("plastic__decay") for n in names) and any(n.endswith("plastic__W") for n in names)
    params = [p.detach().clone().requires_grad_(True) for _, p in model.named_parameters()]
    T, B = 8, 2
    X = _inputs(T, B, 4)
    weights = torch.randn(T, B, 1, dtype=torch.float64)

    def f(*flat):
        out, st = torch.func.functional_call(model, dict(zip(names, flat)), (X, model.init_state(B)))
        return (out["y"] * weights).sum()

    assert torch.autograd.gradcheck(f, tuple(params), eps=1e-6, atol=1e-5, rtol=1e-4)


def test_w0_rule_in_the_group_kernel_equals_eager(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    model = snnspec.load(SPEC, dtype=torch.float64)
    group = getattr(sys.modules[type(model).__module__], "NATIVE_group", None)
    if group is None or group.lib() is None:
        pytest.skip("no group kernel (no C compiler)")
    _native_equals_eager(model, 12, 3, 9, monkeypatch)


def _native_equals_eager(model, T: int, B: int, seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """One window from a perturbed start with the native kernels on and off: outputs, final states and every
    gradient agree."""
    g = torch.Generator().manual_seed(seed)
    X = _inputs(T, B, seed)
    start = {k: v + 0.3 * torch.rand(v.shape, generator=g, dtype=torch.float64) for k, v in model.init_state(B).items()}
    results = []
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        results.append(window_with_grads(model, X, start))
    (o1, s1, g1), (o0, s0, g0) = results
    torch.testing.assert_close(o1["y"], o0["y"], rtol=1e-12, atol=1e-12)
    for k in s0:
        torch.testing.assert_close(s1[k], s0[k], rtol=1e-12, atol=1e-12)
    assert g1.keys() == g0.keys()
    for k in g0:
        torch.testing.assert_close(g1[k], g0[k], rtol=1e-9, atol=1e-11, msg=lambda m: f"{k}: {m}")


def test_stateless_rule_on_the_per_rule_kernel_equals_eager(monkeypatch: pytest.MonkeyPatch) -> None:
    """A rule whose only state is dW, with the group kernel off: the per-rule C kernel's one output is the new dW
    (a tensor, as the reference kernel returns), forward and adjoint as the eager loop."""
    import sys

    from snnspec.backends.torch import native

    model = snnspec.load(SPEC, dtype=torch.float64)
    mod = sys.modules[type(model).__module__]
    rule = next((v for k, v in vars(mod).items() if k.startswith("NATIVE_rule_")), None)
    if rule is None or rule.lib() is None:
        pytest.skip("no per-rule kernel (no C compiler)")
    if getattr(mod, "NATIVE_group", None) is not None:
        monkeypatch.setattr(mod.NATIVE_group, "ready", lambda *a, **k: False)
    calls: list[str] = []
    original = native.NativeRule._run
    monkeypatch.setattr(native.NativeRule, "_run", lambda self, f, *a: (calls.append(f), original(self, f, *a))[1])
    T = 10
    _native_equals_eager(model, T, 3, 4, monkeypatch)
    assert sum(c.endswith("_fwd") for c in calls) == T, calls


def test_w0_in_integer_fixed_point_decays_like_the_float_rule() -> None:
    """The fixed backend's integer path prints ``W0`` too: with no modulation a plastic part started at 0.5
    decays as 0.5 (1 - decay)^T, up to the format's resolution."""
    model = snnspec.load(SPEC, dtype=torch.float64)
    fx = snnspec.load(SPEC, backend="fixed")
    fx.load_torch(model)
    T, B = 10, 2
    st = fx.init_state(B)
    assert st["plastic__dW"].dtype.kind == "i", "the default fixed backend runs integers"
    frac = next(s["format"]["frac"] for s in fx.META["state"] if s["name"] == "plastic__dW")
    st["plastic__dW"] = np.full_like(st["plastic__dW"], round(0.5 * 2**frac))
    X = {"x": np.random.default_rng(0).random((T, B, 3)), "m": np.zeros((T, B, 4))}
    _, end = fx.run(X, st)
    decay = float(model.tensors()["plastic__decay"].detach())
    got = fx.float_state(end)["plastic__dW"]
    want = 0.5 * (1 - decay) ** T
    assert abs(want - 0.5) > 0.1, "the check needs a visible decay"
    np.testing.assert_allclose(got, want, atol=T * 2.0**-frac)
