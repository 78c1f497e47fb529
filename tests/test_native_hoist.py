"""Loop-invariant work out of the synapse loop (native_source._HoistPrinter): a rule reading ``sigmoid`` of a
post-scoped, ``exp`` of a pre-scoped and ``tanh`` of a projection-scalar learnable parameter. The native kernels
(the group kernel, replayed or reversed, and the per-rule kernel) equal the eager loops, outputs and gradients;
and their C evaluates those functions outside the innermost (i, j) loop."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

import snnspec  # noqa: E402
from conftest import ROOT, window_with_grads  # noqa: E402

# pull: the plastic part pulled back to W0 at a per-post rate sigmoid(kr) (not invertible: the group replays);
# additive: an increment only (the group's backward runs the steps in reverse). Both read a post trace q (a j-level
# value with a sigmoid of its own; a rule with no state of its own is tests/test_rule_w0.py's)
UPDATES = {
    "pull": "W = W0 + (1 - sigmoid(kr)) * (W - W0) + bound * sigmoid(kr) * exp(kp) * tanh(c) * M * N * s_pre * q",
    "additive": "W = W + bound * sigmoid(kr) * exp(kp) * tanh(c) * M * (N + s_pre) * q - 0.01 * exp(-kp) * sigmoid(kr)",
}

SPEC = """snnspec: 1
name: hoist
include: [{lib}]

rules:
  hoisted:
    parameters:
      bound: {{value: 0.3}}
      kr: {{init: {{dist: uniform, low: -1.5, high: 1.5}}, scope: post, learnable: true}}
      kp: {{init: {{dist: uniform, low: -1.0, high: 0.5}}, scope: pre, learnable: true}}
      c: {{value: 0.7, learnable: true}}
    modulators:
      M: {{index: post}}
      N: {{index: pre}}
    state:
      q: {{scope: post}}
    update:
      - q = sigmoid(kr) * q + s_post
      - {update}

network:
  inputs:
    x: {{size: 3}}
    m: {{size: 4}}
    n: {{size: 5}}
  populations:
    a: {{model: lif, size: 5}}
    b: {{model: lif, size: 4}}
  readouts:
    y: {{model: li, size: 2, params: {{beta: 0.5}}}}
  projections:
    - {{from: x, to: a, weight: {{dist: uniform, low: 0.2, high: 1.2}}}}
    - {{name: plastic, from: a, to: b, rule: hoisted, weight: {{dist: uniform, low: 0.0, high: 0.8}}}}
    - {{from: b, to: y}}
  routes:
    - {{from: m, to: plastic.M}}
    - {{from: n, to: plastic.N}}
  outputs:
    y: y
"""


def _model(tmp_path: Path, form: str):
    path = tmp_path / f"hoist_{form}.yaml"
    path.write_text(SPEC.format(lib=ROOT / "specs" / "lib" / "neurons", update=UPDATES[form]))
    return snnspec.load(path, dtype=torch.float64, seed=5)


def _module(model):
    return sys.modules[type(model).__module__]


def _inputs(seed: int, T: int = 12, B: int = 3) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {"x": torch.rand(T, B, 3, generator=g, dtype=torch.float64) * 1.5,
            "m": torch.randn(T, B, 4, generator=g, dtype=torch.float64),
            "n": torch.randn(T, B, 5, generator=g, dtype=torch.float64)}


def _start(model, B: int, seed: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {k: v + 0.3 * torch.rand(v.shape, generator=g, dtype=torch.float64) for k, v in model.init_state(B).items()}


def _compare(results) -> None:
    (o1, s1, g1), (o0, s0, g0) = results
    torch.testing.assert_close(o1["y"], o0["y"], rtol=1e-12, atol=1e-12)
    for k in s0:
        torch.testing.assert_close(s1[k], s0[k], rtol=1e-12, atol=1e-12, msg=lambda m: f"state {k}: {m}")
    assert g1.keys() == g0.keys()
    for name in ("plastic__kr", "plastic__kp", "plastic__c", "plastic__W"):  # the hoisted parameters have gradients
        k = next(k for k in g0 if k.endswith(name))
        assert g0[k].abs().max() > 1e-6, f"the check needs a gradient of {name}"
    for k in g0:
        torch.testing.assert_close(g1[k], g0[k], rtol=1e-9, atol=1e-11, msg=lambda m: f"{k}: {m}")


@pytest.mark.parametrize("form", ["pull", "additive"])
def test_group_kernel_equals_eager(form: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from snnspec.backends.torch import native_group

    model = _model(tmp_path, form)
    group = _module(model).NATIVE_group
    if group.lib() is None:
        pytest.skip("no C compiler: the native kernels are not built")
    assert group.layout["reversible"] == (form == "additive")
    calls: list[str] = []
    original = native_group.NativeGroup.call
    monkeypatch.setattr(native_group.NativeGroup, "call", lambda self, f, *a: (calls.append(f), original(self, f, *a))[1])
    X, start = _inputs(1), _start(model, 3, 2)
    results = []
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        results.append(window_with_grads(model, X, start))
    assert calls == ["group_fwd", "group_bwdr" if form == "additive" else "group_bwd"], calls
    _compare(results)


def test_rule_kernel_equals_eager(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The group kernel off: the stepped loop calls the per-rule kernel (forward and adjoint) every step."""
    from snnspec.backends.torch import native

    model = _model(tmp_path, "pull")
    mod = _module(model)
    if mod.NATIVE_rule_hoisted.lib() is None:
        pytest.skip("no C compiler: the native kernels are not built")
    monkeypatch.setattr(mod.NATIVE_group, "ready", lambda *a, **k: False)
    calls: list[str] = []
    original = native.NativeRule._run
    monkeypatch.setattr(native.NativeRule, "_run", lambda self, f, *a: (calls.append(f), original(self, f, *a))[1])
    T = 12
    X, start = _inputs(3, T), _start(model, 3, 4)
    results = []
    for flag in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", flag)
        results.append(window_with_grads(model, X, start))
    assert calls.count("rule_hoisted_fwd") == T and calls.count("rule_hoisted_bwd") == T, calls
    _compare(results)


def _bodies(text: str, head: str) -> list[str]:
    """The bodies of the loops ``head {`` in ``text`` (braces matched)."""
    out = []
    for m in re.finditer(re.escape(head) + r"\s*\{", text):
        depth, k = 1, m.end()
        while depth:
            depth += {"{": 1, "}": -1}.get(text[k], 0)
            k += 1
        out.append(text[m.end():k - 1])
    return out


@pytest.mark.parametrize("form", ["pull", "additive"])
def test_transcendentals_are_outside_the_synapse_loop(form: str, tmp_path: Path) -> None:
    """In every rule loop nest of both C sources (forward, adjoint, inverse; float and double) the synapse loop
    ``for i: for j:`` evaluates no sigmoid, exp or tanh: they are computed per j, per i or per row before it."""
    mod = _module(_model(tmp_path, form))
    calls = ("sgm_f32(", "sgm_f64(", "exp(", "tanh(")
    for kernel in (mod.NATIVE_rule_hoisted, mod.NATIVE_group):
        source = kernel.source
        assert source is not None
        # (the rule's loop nests: the rule kernels' functions, the group's rule blocks)
        j_loop = "for (int64_t j = 0; j < Q; j++)"
        nests = _bodies(source, "for (int64_t i = 0; i < P; i++)")
        inner = [body for nest in nests for body in _bodies(nest, j_loop)]
        assert len(nests) >= 4 and len(inner) == len(nests)  # forward, adjoint (, inverse) in float and double
        for body in inner:
            assert not any(c in body for c in calls), body
        # the functions are still there, outside: per post (sigmoid, in the j loops before the i loop), per pre
        # (exp, in the i loop before the j loop) and per row (tanh)
        per_post = [body for body in _bodies(source, j_loop) if body not in inner]
        assert any("sgm_f32(" in body for body in per_post) and any("sgm_f64(" in body for body in per_post)
        per_pre = "".join(nests)
        for body in inner:
            per_pre = per_pre.replace(body, "")
        assert "exp(" in per_pre
        assert "tanh(" in source
