"""The library's ``modulated_target`` rule (specs/lib/three_factor.yaml): D = W - W0 relaxes geometrically towards
bound_j m+_i m-_j at the rate k_j, whatever the activity; the native kernels agree with the eager loop, gradients
included (the rule's per-post rate and bound are learnable)."""

from __future__ import annotations

from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

import snnspec  # noqa: E402
from conftest import window_with_grads  # noqa: E402

SPEC = Path(__file__).parent / "specs" / "modulated_target_input.yaml"


def _inputs(T: int, B: int, seed: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {"x": torch.rand(T, B, 3, generator=g, dtype=torch.float64),
            "m": torch.tanh(torch.randn(1, B, 7, generator=g, dtype=torch.float64)).expand(T, B, 7).contiguous()}


def test_plastic_part_relaxes_to_the_modulators_target() -> None:
    model = snnspec.load(SPEC, dtype=torch.float64)
    P = {k: v.detach() for k, v in model.tensors().items()}
    T, B = 30, 3
    X = _inputs(T, B, 1)
    with torch.no_grad():
        _, st = model.run(X, model.init_state(B))
    k = P["plastic__kr"].clamp(0, 1)
    target = P["plastic__bound"] * X["m"][0, :, :3, None] * X["m"][0, :, None, 3:]
    torch.testing.assert_close(st["plastic__dW"], target * (1 - (1 - k) ** T), rtol=1e-10, atol=1e-12)
    assert float(target.abs().max()) > 0.01, "the check needs a target that is not zero"


def test_native_and_eager_windows_agree_with_gradients(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    model = snnspec.load(SPEC, dtype=torch.float64)
    group = getattr(sys.modules[type(model).__module__], "NATIVE_group", None)
    if group is None or group.lib() is None:
        pytest.skip("no group kernel (no C compiler): nothing native to compare")
    T, B = 12, 3
    X = _inputs(T, B, 2)
    start = model.init_state(B)
    results = []
    for flag in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", flag)
        results.append(window_with_grads(model, X, start))
    (o1, s1, g1), (o0, s0, g0) = results
    torch.testing.assert_close(o1["y"], o0["y"], rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(s1["plastic__dW"], s0["plastic__dW"], rtol=1e-12, atol=1e-12)
    assert {"params.plastic__kr", "params.plastic__bound"} <= g0.keys()
    for name in g0:
        torch.testing.assert_close(g1[name], g0[name], rtol=1e-9, atol=1e-11, msg=lambda m: f"{name}: {m}")
    assert float(g0["params.plastic__bound"].abs().sum()) > 0
