"""Random neuron models written as YAML: the generated window adjoint must equal plain autograd.

Hypothesis draws equations over the model's own symbols (nested arithmetic, tanh, sigmoid, exp, min, max,
clip, where), a surrogate and a reset; the spec must validate, generate and run, and the time-batched window
(symbolic adjoint) must give the same outputs and gradients as the same spec compiled with
``batched=False`` (every step under autograd), and as repeated ``step``.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

torch = pytest.importorskip("torch")

import snnspec  # noqa: E402

SYMBOLS = ["v", "u", "I", "a", "b", "c"]


def expressions(depth: int) -> st.SearchStrategy[str]:
    leaf = st.one_of(st.sampled_from(SYMBOLS), st.sampled_from(["0.5", "1.5", "-0.25", "2.0"]))
    if depth == 0:
        return leaf
    sub = expressions(depth - 1)
    return st.one_of(
        leaf,
        st.tuples(sub, st.sampled_from(["+", "-", "*"]), sub).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        sub.map(lambda e: f"tanh({e})"),
        sub.map(lambda e: f"sigmoid({e})"),
        sub.map(lambda e: f"exp(-abs({e}))"),
        st.tuples(st.sampled_from(["min", "max"]), sub, sub).map(lambda t: f"{t[0]}({t[1]}, {t[2]})"),
        st.tuples(sub, sub, sub).map(lambda t: f"where({t[0]} > 0, {t[1]}, {t[2]})"),
    )


@st.composite
def neuron_specs(draw) -> str:
    ev = draw(expressions(3))
    eu = draw(expressions(2))
    surrogate = draw(st.sampled_from(["fast_sigmoid", "atan", "sigmoid", "triangle", "straight_through"]))
    reset = draw(st.sampled_from(["subtract", "to_value", "none"]))
    detach = draw(st.booleans())
    la, lb = draw(st.booleans()), draw(st.booleans())
    return f"""snnspec: 1
name: fuzz
include: [lib/neurons]
neurons:
  random_model:
    parameters:
      a: {{value: 0.7, learnable: {str(la).lower()}}}
      b: {{value: 0.3, learnable: {str(lb).lower()}}}
      c: {{init: {{dist: uniform, low: 0.1, high: 0.9}}, scope: neuron, learnable: true}}
    state:
      v: 0.0
      u: 0.1
    update:
      - v = clip(a * v + {ev} + I, -4, 4)
      - u = clip(b * u + 0.1 * {eu}, -4, 4)
    spike:
      condition: v >= 1.0
      reset: {reset}
      surrogate: {{function: {surrogate}, slope: 2.0}}
      detach_reset: {str(detach).lower()}
network:
  inputs:
    x: {{size: 3}}
  populations:
    p: {{model: random_model, size: 5}}
  readouts:
    y: {{model: li, size: 2, params: {{beta: 0.5}}}}
  projections:
    - {{from: x, to: p, weight: {{dist: uniform, low: 0.0, high: 1.0}}}}
    - {{from: p, to: y}}
  outputs:
    y: y
"""


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(spec=neuron_specs(), seed=st.integers(0, 1000))
def test_window_adjoint_equals_stepwise_autograd(spec: str, seed: int, tmp_path_factory) -> None:
    path: Path = tmp_path_factory.mktemp("fuzz") / "fuzz.yaml"
    path.write_text(spec)
    model = snnspec.load(path, dtype=torch.float64, seed=seed)
    g = torch.Generator().manual_seed(seed)
    T, B = 6, 2
    X = torch.rand(T, B, 3, generator=g, dtype=torch.float64) * 2.0
    w = torch.randn(T, B, 2, generator=g, dtype=torch.float64)
    out, st_run = model.run({"x": X}, model.init_state(B))
    (out["y"] * w).sum().backward()
    g_window = {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}
    ref = snnspec.load(path, dtype=torch.float64, seed=seed, batched=False)
    out_ref, _ = ref.run({"x": X}, ref.init_state(B))
    (out_ref["y"] * w).sum().backward()
    torch.testing.assert_close(out_ref["y"], out["y"])
    for name, p in ref.named_parameters():  # a parameter the output does not depend on: None = zeros
        if name in g_window:
            ref_grad = p.grad if p.grad is not None else torch.zeros_like(p)
            torch.testing.assert_close(g_window[name], ref_grad, rtol=1e-9, atol=1e-10, msg=lambda m: f"{name}: {m}\n{spec}")
    model.zero_grad()
    state = model.init_state(B)
    loss = torch.zeros((), dtype=torch.float64)
    ys = []
    for k in range(T):
        o, state = model.step({"x": X[k]}, state)
        ys.append(o["y"])
        loss = loss + (o["y"] * w[k]).sum()
    loss.backward()
    torch.testing.assert_close(torch.stack(ys), out["y"].detach())
    for name, p in model.named_parameters():
        if name in g_window:
            torch.testing.assert_close(g_window[name], p.grad, rtol=1e-9, atol=1e-10, msg=lambda m: f"{name}: {m}\n{spec}")


def rule_expressions(symbols: list[str], depth: int) -> st.SearchStrategy[str]:
    leaf = st.one_of(st.sampled_from(symbols), st.sampled_from(["0.5", "-0.25", "1.5"]))
    if depth == 0:
        return leaf
    sub = rule_expressions(symbols, depth - 1)
    return st.one_of(
        leaf,
        st.tuples(sub, st.sampled_from(["+", "-", "*"]), sub).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        sub.map(lambda e: f"tanh({e})"),
        st.tuples(st.sampled_from(["min", "max"]), sub, sub).map(lambda t: f"{t[0]}({t[1]}, {t[2]})"),
        st.tuples(sub, sub, sub).map(lambda t: f"where({t[0]} > 0, {t[1]}, {t[2]})"),
    )


@st.composite
def rule_specs(draw) -> str:
    pre = ["x_pre", "s_pre", "g"]
    post = ["x_post", "s_post", "M", "g"]
    syn = pre + post + ["E", "lr", "W"]
    e_pre = draw(rule_expressions(pre, 2))
    e_post = draw(rule_expressions(post, 2))
    e_syn = draw(rule_expressions(syn, 2))
    e_w = draw(rule_expressions(syn, 2))
    return f"""snnspec: 1
name: rule_fuzz
include: [lib/neurons]
rules:
  random_rule:
    parameters:
      g: {{value: 0.8, learnable: true}}
      lr: {{scope: synapse, init: {{dist: uniform, low: 0.0, high: 0.5}}, learnable: true}}
    modulators:
      M: {{index: post}}
    state:
      x_pre: {{scope: pre}}
      x_post: {{scope: post}}
      E: {{scope: synapse}}
    update:
      - x_pre = clip(g * x_pre + s_pre + 0.1 * {e_pre}, -3, 3)
      - x_post = clip(g * x_post + s_post + 0.1 * {e_post}, -3, 3)
      - E = clip(g * E + lr * {e_syn}, -3, 3)
      - W = clip(W + 0.05 * M * E + 0.01 * {e_w}, -2, 2)
network:
  inputs:
    x: {{size: 3}}
    m: {{size: 3}}
  populations:
    a: {{model: lif, size: 4}}
    b: {{model: lif, size: 3}}
  readouts:
    y: {{model: li, size: 2, params: {{beta: 0.5}}}}
  projections:
    - {{from: x, to: a, weight: {{dist: uniform, low: 0.0, high: 1.5}}}}
    - {{name: plastic, from: a, to: b, rule: random_rule, weight: {{dist: uniform, low: 0.0, high: 1.0}}}}
    - {{from: b, to: y}}
  routes:
    - {{from: m, to: plastic.M}}
  outputs:
    y: y
"""


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(spec=rule_specs(), seed=st.integers(0, 1000))
def test_rule_adjoint_equals_plain_autograd(spec: str, seed: int, tmp_path_factory) -> None:
    """Random rules: the generated rule adjoint (with checkpointed segments) equals autograd of the plain step."""
    path: Path = tmp_path_factory.mktemp("rule") / "rule_fuzz.yaml"
    path.write_text(spec)
    g = torch.Generator().manual_seed(seed)
    T, B = 7, 2
    X = {"x": torch.rand(T, B, 3, generator=g, dtype=torch.float64) * 2.0,
         "m": torch.randn(T, B, 3, generator=g, dtype=torch.float64)}
    w = torch.randn(T, B, 2, generator=g, dtype=torch.float64)
    grads, outs = [], []
    for kw in ({"checkpoint_steps": 3}, {"batched": False}):
        model = snnspec.load(path, dtype=torch.float64, seed=seed, **kw)
        out, st_ = model.run(X, model.init_state(B))
        ((out["y"] * w).sum() + model.trace_penalty(st_)).backward()
        outs.append(out["y"].detach())
        grads.append({n: (p.grad if p.grad is not None else torch.zeros_like(p)) for n, p in model.named_parameters()})
    torch.testing.assert_close(outs[0], outs[1])
    for name in grads[0]:
        torch.testing.assert_close(grads[0][name], grads[1][name], rtol=1e-9, atol=1e-10, msg=lambda m: f"{name}: {m}\n{spec}")
