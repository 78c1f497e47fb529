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
from conftest import fuzz_examples, window_with_grads  # noqa: E402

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


@settings(max_examples=fuzz_examples(25), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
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
def rule_specs(draw, index: str = "post") -> str:
    """A random rule; its modulator ``M`` per post- (or pre-) synaptic neuron, read on that side only."""
    pre = ["x_pre", "s_pre", "g"] + (["M"] if index == "pre" else [])
    post = ["x_post", "s_post", "g"] + (["M"] if index == "post" else [])
    syn = list(dict.fromkeys(pre + post + ["M", "E", "lr", "W"]))
    e_pre = draw(rule_expressions(pre, 2))
    e_post = draw(rule_expressions(post, 2))
    e_syn = draw(rule_expressions(syn, 2))
    e_w = draw(rule_expressions(syn, 2))
    # the pre trace plain linear half the time (x_pre = g x_pre + s_pre: an input's bar is then one final's bar,
    # which the step itself adds to: the case a "passed straight through" shortcut once got wrong)
    u_pre = draw(st.sampled_from([f"clip(g * x_pre + s_pre + 0.1 * {e_pre}, -3, 3)", "g * x_pre + s_pre"]))
    # the synapse updates clipped (the group's backward replays the window), or affine in E and W with constant
    # coefficients (it runs the steps in reverse, snnspec/expr/invert.py), W's update after E's or before it
    # (then it reads E before the step: inverted in that order; clipped, E may read W after its update)
    form = draw(st.sampled_from(["clipped", "clipped_w_first", "affine", "affine_w_first"]))
    u_e = f"clip(g * E + lr * {e_syn}, -3, 3)"
    u_w = f"clip(W + 0.05 * M * E + 0.01 * {e_w} + 0.02 * q, -2, 2)"
    if form.startswith("affine"):
        free = [x for x in syn if x not in ("E", "W")]
        u_e = f"0.9 * E + lr * {draw(rule_expressions(free, 2))}"
        u_w = f"W + 0.05 * M * E + 0.01 * {draw(rule_expressions(free + ['E'] * (form == 'affine'), 2))} + 0.02 * q"
    # half the time a second synapse state F, read by W, reading E after its update (inverted after E)
    two = draw(st.booleans())
    u_f = "clip(0.8 * F + 0.1 * E * s_pre, -3, 3)" if form.startswith("clipped") else "0.8 * F + 0.1 * E * s_pre - 0.05 * x_post"
    updates = [f"E = {u_e}"] + ([f"F = {u_f}"] if two else []) + [f"W = {u_w}" + (" + 0.03 * F" if two else "")]
    if form.endswith("w_first"):  # W first (clipped: E's update may read W after W's update)
        updates = updates[-1:] + updates[:-1]
    f_state = "\n      F: {scope: synapse}" if two else ""
    update_lines = "".join(f"      - {u}\n" for u in updates)
    return f"""snnspec: 1
name: rule_fuzz
include: [lib/neurons]
rules:
  random_rule:
    parameters:
      g: {{value: 0.8, learnable: true}}
      lr: {{scope: synapse, init: {{dist: uniform, low: 0.0, high: 0.5}}, learnable: true}}
    modulators:
      M: {{index: {index}}}
    state:
      x_pre: {{scope: pre}}
      x_post: {{scope: post}}
      E: {{scope: synapse}}{f_state}
      q: {{scope: post}}
    update:
      - q = 0.5 * s_post + 0.1 * x_post
      - x_pre = {u_pre}
      - x_post = clip(g * x_post + s_post + 0.1 * {e_post}, -3, 3)
{update_lines}network:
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


@settings(max_examples=fuzz_examples(20), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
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


def _native_used(model) -> bool:
    import sys

    mod = sys.modules[type(model).__module__]
    kernels = [v for k, v in vars(mod).items() if k.startswith("NATIVE_")]
    return bool(kernels) and all(k.lib() is not None for k in kernels)


@settings(max_examples=fuzz_examples(25), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(spec=neuron_specs(), seed=st.integers(0, 1000), smooth=st.booleans())
def test_native_window_equals_eager(spec: str, seed: int, smooth: bool, tmp_path_factory, monkeypatch) -> None:
    """The window loops as generated C (backends/torch/native.py) against the eager Torch loops: outputs,
    final states and gradients (input, weights and learnable neuron parameters) equal to float64 rounding."""
    path: Path = tmp_path_factory.mktemp("native") / "fuzz.yaml"
    path.write_text(spec)
    model = snnspec.load(path, dtype=torch.float64, seed=seed, surrogate="smooth" if smooth else None)
    if not _native_used(model):
        pytest.skip("no C compiler: the native kernels are not built")
    g = torch.Generator().manual_seed(seed)
    T, B = 7, 3
    X = torch.rand(T, B, 3, generator=g, dtype=torch.float64) * 2.0
    w = torch.randn(T, B, 2, generator=g, dtype=torch.float64)
    results = []
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        model.zero_grad()
        x = X.clone().requires_grad_(True)
        out, st_end = model.run({"x": x}, model.init_state(B), outputs=("y", "p"))
        (out["y"] * w).sum().backward()
        grads = {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}
        results.append((out, st_end, x.grad.clone(), grads))
    (o1, s1, gx1, gp1), (o0, s0, gx0, gp0) = results
    for k in o0:
        torch.testing.assert_close(o1[k], o0[k], rtol=1e-12, atol=1e-12, msg=lambda m: f"output {k}: {m}\n{spec}")
    for k in s0:
        torch.testing.assert_close(s1[k], s0[k], rtol=1e-12, atol=1e-12, msg=lambda m: f"state {k}: {m}\n{spec}")
    torch.testing.assert_close(gx1, gx0, rtol=1e-10, atol=1e-12, msg=lambda m: f"input gradient: {m}\n{spec}")
    assert gp1.keys() == gp0.keys()
    for k in gp0:
        torch.testing.assert_close(gp1[k], gp0[k], rtol=1e-10, atol=1e-12, msg=lambda m: f"{k}: {m}\n{spec}")


def _group_kernel(model):
    import sys

    return sys.modules[type(model).__module__].NATIVE_group


def _two_plastic(spec: str, index: str, recurrent: bool | str = False) -> str:
    """The random rule on two plastic projections into two stepped populations, one of which also has a
    non-plastic input and the other learnable neuron parameters; the modulator per pre- or post-synaptic neuron."""
    head = spec.split("network:")[0] + """neurons:
  lif_learn:
    parameters:
      alpha: {value: 0.85, learnable: true}
      v_th: {init: {dist: uniform, low: 0.8, high: 1.2}, scope: neuron, learnable: true}
    state:
      v: 0.0
    update:
      - v = alpha * v + I
    spike:
      condition: v >= v_th
      reset: subtract
      surrogate: {function: atan, slope: 2.0}
"""
    m_rec = None
    if recurrent:  # b recurrent through a delay, c fed by b in the same step, plastic b -> c inside the group
        m_b, m_c = {"pre": ("m[0:4]", "m[4:7]"), "post": ("m[0:3]", "m[3:5]"), "synapse": ("m[0:12]", "m[12:18]")}[index]
        rule = ""
        if recurrent == "plastic":  # the delayed b -> b plastic too: its rule sees the delayed spikes
            m_rec = {"pre": "m[7:10]", "post": "m[5:8]", "synapse": "m[18:27]"}[index]
            rule = " rule: random_rule,"
        middle = f"""    - {{name: rec, from: b, to: b, delay: 1,{rule} weight: {{dist: uniform, low: -0.5, high: 0.8}}}}
    - {{name: p2, from: b, to: c, rule: random_rule, weight: {{dist: uniform, low: 0.0, high: 1.0}}}}
    - {{name: bc, from: b, to: c, weight: {{dist: uniform, low: -0.5, high: 0.5}}}}
"""
    else:
        m_b, m_c = {"pre": ("m[0:4]", "m[4:8]"), "post": ("m[0:3]", "m[3:5]"), "synapse": ("m[0:12]", "m[12:20]")}[index]
        middle = """    - {name: p2, from: a, to: c, rule: random_rule, weight: {dist: uniform, low: 0.0, high: 1.0}}
    - {from: x, to: b, weight: {dist: uniform, low: -0.5, high: 0.5}}
"""
    rec_route = f'    - {{from: "{m_rec}", to: rec.M}}\n' if m_rec else ""
    return head + f"""network:
  inputs:
    x: {{size: 3}}
    m: {{size: 30}}
  populations:
    a: {{model: lif, size: 4}}
    b: {{model: lif, size: 3}}
    c: {{model: lif_learn, size: 2}}
  readouts:
    y: {{model: li, size: 2, params: {{beta: 0.5}}}}
  projections:
    - {{from: x, to: a, weight: {{dist: uniform, low: 0.0, high: 1.5}}}}
    - {{name: p1, from: a, to: b, rule: random_rule, weight: {{dist: uniform, low: 0.0, high: 1.0}}}}
{middle}    - {{from: b, to: y}}
    - {{from: c, to: y}}
  routes:
    - {{from: "{m_b}", to: p1.M}}
    - {{from: "{m_c}", to: p2.M}}
{rec_route}  outputs:
    y: y
"""


@settings(max_examples=fuzz_examples(16), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data(), seed=st.integers(0, 1000), index=st.sampled_from(["pre", "post", "synapse"]), smooth=st.booleans(),
       T=st.sampled_from([1, 2, 5, 7]), segments=st.sampled_from(["reversed", "reversed", "one", "kept", "recomputed"]),
       recurrent=st.sampled_from([False, True, "plastic"]))
def test_native_group_equals_eager(data, seed: int, index: str, smooth: bool, T: int, segments: str, recurrent: bool | str,
                                   tmp_path_factory, monkeypatch) -> None:
    """The stepped group as one C kernel per batch row (backends/torch/native_group.py) against the eager
    stepped loop: outputs, final states and the gradients of parameters, inputs and start states, from random
    start states, the backward running the steps in reverse (affine rules), replaying them in one segment or in
    ⌈√T⌉-step ones (checkpoints kept by the forward or recomputed); feed-forward, or with a
    delayed recurrent projection (plastic or not), a same-step projection and a plastic one between populations
    of the group."""
    from snnspec.backends.torch import native_group

    spec = data.draw(rule_specs(index))
    path: Path = tmp_path_factory.mktemp("group") / "group.yaml"
    path.write_text(_two_plastic(spec, index, recurrent))
    model = snnspec.load(path, dtype=torch.float64, seed=seed, surrogate="smooth" if smooth else None)
    if not _native_used(model):
        pytest.skip("no C compiler: the native kernels are not built")
    affine = "clip(W" not in spec and "clip(g * E" not in spec  # the rule's synapse updates drawn affine
    assert _group_kernel(model).layout["reversible"] == affine, spec  # (their inverses do not read each other)
    # set every time (hypothesis runs all examples inside one monkeypatch): "reversed" where the rules invert
    # (else replayed in one segment), "one" replayed in one segment, else in segments of ⌈√T⌉ steps, their
    # checkpoints kept by the forward or recomputed
    monkeypatch.setattr(native_group, "REVERSE_LOG_GAIN", 2.0 if segments == "reversed" else -1.0)
    monkeypatch.setattr(native_group, "REPLAY_BYTES", (8 << 20) if segments in ("reversed", "one") else 0)
    monkeypatch.setattr(native_group, "CHECKPOINT_BYTES", 0 if segments == "recomputed" else (1 << 30))
    reverse = affine and segments == "reversed" and native_group.reverses(_group_kernel(model).layout, T)
    calls: list[str] = []
    original = native_group.NativeGroup.call
    monkeypatch.setattr(native_group.NativeGroup, "call", lambda self, f, *a: (calls.append(f), original(self, f, *a))[1])
    g = torch.Generator().manual_seed(seed)
    B = 3
    X = {"x": torch.rand(T, B, 3, generator=g, dtype=torch.float64) * 2.0,
         "m": torch.randn(T, B, 30, generator=g, dtype=torch.float64)}
    w = torch.randn(T, B, 2, generator=g, dtype=torch.float64)
    start = {k: v + 0.3 * torch.rand(v.shape, generator=g, dtype=torch.float64) for k, v in model.init_state(B).items()}
    results = []
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        results.append(window_with_grads(model, X, start, w, outputs=("y", "b", "c")))
        if native == "1":
            assert calls == ["group_fwd", "group_bwdr" if reverse else "group_bwd"], calls  # the group ran in C
    (o1, s1, g1), (o0, s0, g0) = results
    for k in o0:
        torch.testing.assert_close(o1[k], o0[k], rtol=1e-12, atol=1e-12, msg=lambda m: f"output {k}: {m}\n{spec}")
    for k in s0:
        torch.testing.assert_close(s1[k], s0[k], rtol=1e-12, atol=1e-12, msg=lambda m: f"state {k}: {m}\n{spec}")
    for k in g0.keys() | g1.keys():  # the kernel hands back a zero where autograd has none (a start nothing reads)
        ref = g0.get(k, torch.zeros_like(g1[k]) if k in g1 else None)
        torch.testing.assert_close(g1.get(k, torch.zeros_like(ref)), ref, rtol=1e-9, atol=1e-11, msg=lambda m: f"{k}: {m}\n{spec}")
