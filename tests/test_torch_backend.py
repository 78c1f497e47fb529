"""Torch backend: gradients against finite differences, the SMA step against the paper's equations,
step == run, row resets and truncation, for the library rule and for the rule written in examples/."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

import snnspec  # noqa: E402
from conftest import EXAMPLES, SPECS, window_with_grads  # noqa: E402

HERE = Path(__file__).parent


def _gradcheck(model, inputs: dict, T: int, B: int, out_name: str, skip: tuple[str, ...] = ()) -> None:
    """Autograd against central differences for every input and every learnable parameter (but ``skip``)."""
    fixed = {n: p.detach() for n, p in model.named_parameters() if n.split(".")[-1] in skip}
    names = [n for n, p in model.named_parameters() if n not in fixed]
    params = [p.detach().clone().requires_grad_(True) for n, p in model.named_parameters() if n not in fixed]
    in_names = list(inputs)
    in_vals = [inputs[k].detach().clone().requires_grad_(True) for k in in_names]
    weights = torch.randn(T, B, 1, dtype=torch.float64)

    def f(*flat):
        ins = dict(zip(in_names, flat[: len(in_names)]))
        ps = {**fixed, **dict(zip(names, flat[len(in_names):]))}
        out, _ = torch.func.functional_call(model, ps, (ins, model.init_state(B)))
        return (out[out_name] * weights).sum()

    assert torch.autograd.gradcheck(f, (*in_vals, *params), eps=1e-6, atol=1e-5, rtol=1e-4)


def test_gradients_through_plasticity_match_finite_differences() -> None:
    torch.manual_seed(0)
    model = snnspec.load(HERE / "specs" / "tiny_plastic.yaml", dtype=torch.float64, surrogate="smooth", checkpoint_steps=4)
    names = {n.split(".")[-1] for n, _ in model.named_parameters()}
    # every learnable rule parameter of the spec, the neuron parameters and the weights
    assert {"plastic__lr", "plastic__alpha_x", "plastic__gamma", "plastic__scale", "a__alpha", "b__alpha", "y__beta",
            "x_a__W", "plastic__W", "b_y__W"} <= names
    T, B = 12, 2
    inputs = {"x": torch.rand(T, B, 3, dtype=torch.float64) * 2.0, "m": torch.randn(T, B, 7, dtype=torch.float64)}
    _gradcheck(model, inputs, T, B, "y")


def test_example_rule_gradient_check() -> None:
    """The triplet STDP written as YAML only, in a network with a learnable readout leak."""
    spec = (EXAMPLES / "triplet_stdp.yaml").read_text()
    model = snnspec.load(EXAMPLES / "triplet_stdp.yaml", dtype=torch.float64, surrogate="smooth", checkpoint_steps=0)
    learnable = {n.split(".")[-1] for n, _ in model.named_parameters()}
    assert {"plastic__A2_plus", "plastic__A3_plus", "plastic__A2_minus", "plastic__A3_minus"} <= learnable
    assert "triplet_stdp" in spec
    T, B = 8, 1
    # feed-forward and plastic weights are checked on the tiny network; here the inputs and the rule's own parameters
    _gradcheck(model, {"x": torch.rand(T, B, 20, dtype=torch.float64) * 3.0}, T, B, "out", skip=("x_a__W", "plastic__W"))


def _variant_with_random_modulators(tmp_path: Path) -> Path:
    """specs/sma.yaml with the modulators taken from an input instead of mu, so they can be random."""
    text = (SPECS / "sma.yaml").read_text()
    text = text.replace("include: [lib/neurons, lib/three_factor]", "include: [lib/neurons, lib/three_factor]")
    text = text.replace("    privileged:\n", "    mods:\n      size: 192\n    privileged:\n", 1)
    text = text.replace('"mu[0:128]"', '"mods[0:128]"').replace('"mu[128:192]"', '"mods[128:192]"')
    p = tmp_path / "sma_random_mods.yaml"
    p.write_text(text)
    return p


def _reference_sma_step(P: dict, st: dict, obs, mods, t: int) -> tuple[dict, dict]:
    """One step of SMA from the paper's equations, written out by hand (no generated code)."""
    alpha, gamma, alpha_x = math.exp(-1 / 10), math.exp(-1 / 200), math.exp(-1 / 10)
    new = dict(st)
    spikes = {}
    x = obs
    for layer, W in (("h1", P["obs_h1__W"]), ("h2", P["h1_h2__W"])):
        v = alpha * st[layer] + x @ W  # v <- alpha v + I
        s = (v >= 1.0).to(v.dtype)  # spike when v >= 1
        new[layer] = v - s * 1.0  # reset by subtraction
        spikes[layer] = x = s
    W = P["plastic__W"] + st["dW"]  # the per-sample plastic weights W(t)
    v = alpha * st["h3"] + torch.einsum("bi,bij->bj", x, W)
    s3 = (v >= 1.0).to(v.dtype)
    new["h3"] = v - s3
    spikes["h3"] = s3
    # traces x <- alpha_x x + s; dual eligibility; W <- W + 1e-3 eta(t) (m+_i E+_ij + m-_j E-_ij)
    s_pre, s_post = x, s3
    xp = alpha_x * st["x_pre"] + s_pre
    xq = alpha_x * st["x_post"] + s_post
    lr = P["plastic__lr"]
    Ep = gamma * st["E_plus"] + lr * xp[:, :, None] * s_post[:, None, :]
    Em = gamma * st["E_minus"] - lr * xq[:, None, :] * s_pre[:, :, None]
    eta = math.exp(1.0 / t) - 1.0
    m_plus, m_minus = mods[:, :128], mods[:, 128:]
    W_new = W + 1e-3 * eta * (m_plus[:, :, None] * Ep + m_minus[:, None, :] * Em)
    new.update(x_pre=xp, x_post=xq, E_plus=Ep, E_minus=Em, dW=W_new - P["plastic__W"])
    new["joints"] = 0.0 * st["joints"] + s3 @ P["h3_joints__W"]  # li readout with beta = 0
    return new, spikes


def test_generated_step_equals_paper_reference(tmp_path: Path) -> None:
    torch.manual_seed(1)
    model = snnspec.load(_variant_with_random_modulators(tmp_path), dtype=torch.float64)
    P = {k: v.detach() for k, v in model.tensors().items()}
    B, steps = 3, 200
    st = model.init_state(B)
    ref = {k: torch.zeros(B, n, dtype=torch.float64) for k, n in (("h1", 512), ("h2", 128), ("h3", 64), ("joints", 12))}
    ref.update(x_pre=torch.zeros(B, 128, dtype=torch.float64), x_post=torch.zeros(B, 64, dtype=torch.float64),
               E_plus=torch.zeros(B, 128, 64, dtype=torch.float64), E_minus=torch.zeros(B, 128, 64, dtype=torch.float64),
               dW=torch.zeros(B, 128, 64, dtype=torch.float64))
    rates = {"h1": 0.0, "h2": 0.0, "h3": 0.0}
    with torch.no_grad():
        for t in range(1, steps + 1):
            obs = torch.randn(B, 48, dtype=torch.float64)
            mods = torch.randn(B, 192, dtype=torch.float64)
            out, st = model.step({"obs": obs, "mods": mods, "privileged": torch.zeros(B, 4, dtype=torch.float64)}, st)
            ref, spikes = _reference_sma_step(P, ref, obs, mods, t)
            for layer in ("h1", "h2", "h3", "joints"):
                torch.testing.assert_close(st[f"{layer}__v"], ref[layer], rtol=1e-9, atol=1e-9)
            for name in ("x_pre", "E_plus", "E_minus", "dW"):
                torch.testing.assert_close(st[f"plastic__{name}"].reshape(ref[name].shape), ref[name], rtol=1e-9, atol=1e-12)
            torch.testing.assert_close(st["plastic__x_post"].reshape(B, 64), ref["x_post"], rtol=1e-9, atol=1e-12)
            torch.testing.assert_close(out["action"], ref["joints"], rtol=1e-9, atol=1e-9)
            for layer in rates:
                rates[layer] += spikes[layer].mean().item() / steps
    assert st["t"].tolist() == [200.0] * B
    assert all(r > 0.01 for r in rates.values()), f"the check needs spikes in every layer: {rates}"
    assert st["plastic__dW"].abs().max() > 0, "the weights must have moved"


def test_delayed_plastic_projection_equals_a_hand_reference() -> None:
    """A plastic recurrent projection with delay 1 (tests/specs/recurrent_plastic.yaml): its current is the
    previous step's spikes through W0 + dW, and the rule sees those delayed spikes as s_pre. (The current once
    read W0 alone — plasticity had no effect on a delayed projection — and the rule the undelayed spikes.)
    Also the fixed backend's float reference, an independent lowering, agrees."""
    model = snnspec.load(HERE / "specs" / "recurrent_plastic.yaml", dtype=torch.float64)
    P = {k: v.detach() for k, v in model.tensors().items()}
    g = torch.Generator().manual_seed(6)
    T, B = 40, 3
    X = {"x": torch.rand(T, B, 3, generator=g, dtype=torch.float64) * 1.5, "m": torch.randn(T, B, 10, generator=g, dtype=torch.float64)}
    with torch.no_grad():
        out, st = model.run(X, model.init_state(B), outputs=("y", "a"))
    alpha, gamma, alpha_x = math.exp(-1 / 10), math.exp(-1 / 200), math.exp(-1 / 10)
    v, prev = torch.zeros(B, 5, dtype=torch.float64), torch.zeros(B, 5, dtype=torch.float64)
    xp, xq = torch.zeros(B, 5, dtype=torch.float64), torch.zeros(B, 5, dtype=torch.float64)
    Ep, Em, dW = (torch.zeros(B, 5, 5, dtype=torch.float64) for _ in range(3))
    for k in range(T):
        t = k + 1
        v = alpha * v + X["x"][k] @ P["x_a__W"] + torch.einsum("bi,bij->bj", prev, P["rec__W"] + dW)
        s = (v >= 1.0).to(v.dtype)
        v = v - s
        torch.testing.assert_close(out["a"][k], s)
        xp, xq = alpha_x * xp + prev, alpha_x * xq + s  # s_pre: the delayed spikes
        Ep = gamma * Ep + P["rec__lr"] * xp[:, :, None] * s[:, None, :]
        Em = gamma * Em - P["rec__lr"] * xq[:, None, :] * prev[:, :, None]
        m_plus, m_minus = X["m"][k][:, :5], X["m"][k][:, 5:]
        dW = dW + 0.5 * (math.exp(1.0 / t) - 1.0) * (m_plus[:, :, None] * Ep + m_minus[:, None, :] * Em)
        prev = s
    torch.testing.assert_close(st["rec__dW"], dW, rtol=1e-9, atol=1e-12)
    assert out["a"].mean() > 0.05 and dW.abs().max() > 0.05, "the check needs spikes and weights that move"
    fl = snnspec.load(HERE / "specs" / "recurrent_plastic.yaml", backend="fixed", mode="float")
    fl.load_torch(model)
    of, sf = fl.run({k: v.numpy() for k, v in X.items()}, fl.init_state(B))
    assert abs(of["y"] - out["y"].numpy()).max() < 1e-12
    assert abs(sf["rec__dW"].reshape(B, 5, 5) - dW.numpy()).max() < 1e-12


@pytest.mark.parametrize("backward", ["reversed", "replayed"])
def test_delayed_plastic_projection_runs_in_the_group_kernel(backward: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The delayed plastic a -> a of tests/specs/recurrent_plastic.yaml in the group kernel (its delay state an
    entry of the frame, its presynaptic bars that entry's): outputs, final states and every gradient (weights,
    rule parameters, inputs, start states with the delay state's) equal the eager loop's."""
    from snnspec.backends.torch import native_group

    model = snnspec.load(HERE / "specs" / "recurrent_plastic.yaml", dtype=torch.float64)
    if _group_kernel(model).lib() is None:
        pytest.skip("no C compiler: the native kernels are not built")
    monkeypatch.setattr(native_group, "REVERSE_LOG_GAIN", 2.0 if backward == "reversed" else -1.0)
    calls: list[str] = []
    original = native_group.NativeGroup.call
    monkeypatch.setattr(native_group.NativeGroup, "call", lambda self, f, *a: (calls.append(f), original(self, f, *a))[1])
    g = torch.Generator().manual_seed(8)
    T, B = 12, 3
    X = {"x": torch.rand(T, B, 3, generator=g, dtype=torch.float64) * 1.5, "m": torch.randn(T, B, 10, generator=g, dtype=torch.float64)}
    start = {k: v + 0.3 * torch.rand(v.shape, generator=g, dtype=torch.float64) for k, v in model.init_state(B).items()}
    results = []
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        results.append(window_with_grads(model, X, start))
    assert calls == ["group_fwd", "group_bwdr" if backward == "reversed" else "group_bwd"], calls
    (o1, s1, g1), (o0, s0, g0) = results
    torch.testing.assert_close(o1["y"], o0["y"], rtol=1e-12, atol=1e-12)
    for k in s0:
        torch.testing.assert_close(s1[k], s0[k], rtol=1e-12, atol=1e-12, msg=lambda m: f"state {k}: {m}")
    assert "start rec__delay" in g0 and g1.keys() == g0.keys()
    for k in g0:
        torch.testing.assert_close(g1[k], g0[k], rtol=1e-9, atol=1e-11, msg=lambda m: f"{k}: {m}")


def test_step_repeated_equals_run() -> None:
    torch.manual_seed(2)
    model = snnspec.load(SPECS / "sma.yaml")
    T, B = 25, 4
    X = {"obs": torch.randn(T, B, 48) * 3.0, "privileged": torch.randn(T, B, 4)}
    st0 = model.init_state(B)
    with torch.no_grad():
        out_run, st_run = model.run(X, st0)
        st = st0
        acts, vals = [], []
        for k in range(T):
            o, st = model.step({n: v[k] for n, v in X.items()}, st)
            acts.append(o["action"])
            vals.append(o["value"])
    torch.testing.assert_close(torch.stack(acts), out_run["action"])
    torch.testing.assert_close(torch.stack(vals), out_run["value"])
    for k in st:
        torch.testing.assert_close(st[k], st_run[k])


@pytest.mark.parametrize("spec", ["sma_nonplastic.yaml", "sma.yaml"])
def test_window_gradients_equal_plain_autograd(spec: str) -> None:
    """The time-batched windows (generated adjoints) and the rule's generated adjoint equal plain autograd:
    the same spec compiled with batched=False steps every task under autograd."""
    torch.manual_seed(3)
    fast = snnspec.load(SPECS / spec, dtype=torch.float64)
    ref = snnspec.load(SPECS / spec, dtype=torch.float64, batched=False)
    T, B = 8, 3
    X = {"obs": torch.randn(T, B, 48, dtype=torch.float64), "privileged": torch.randn(T, B, 4, dtype=torch.float64)}
    grads = []
    for model in (fast, ref):
        out, st = model.run(X, model.init_state(B))
        (out["action"].pow(2).sum() + out["value"].sum() + model.trace_penalty(st)).backward()
        grads.append({n: p.grad for n, p in model.named_parameters() if p.grad is not None})
    assert grads[0].keys() == grads[1].keys() and all(g.abs().sum() > 0 for g in grads[0].values())
    for n in grads[0]:
        torch.testing.assert_close(grads[0][n], grads[1][n], rtol=1e-9, atol=1e-12, msg=lambda m: f"{n}: {m}")


def test_reset_rows_and_detach() -> None:
    model = snnspec.load(SPECS / "sma.yaml")
    B = 3
    st = model.init_state(B)
    X = {"obs": torch.randn(5, B, 48) * 3.0, "privileged": torch.randn(5, B, 4)}
    _, st = model.run(X, st)
    done = torch.tensor([False, True, False])
    reset = model.reset_rows(st, done)
    fresh = model.init_state(B)
    for k in st:
        torch.testing.assert_close(reset[k][1], fresh[k][1])
        torch.testing.assert_close(reset[k][0], st[k][0])
        torch.testing.assert_close(reset[k][2], st[k][2])
    assert reset["t"].tolist() == [5.0, 0.0, 5.0]
    st = model.init_state(B)
    out, st = model.run(X, st)
    det = model.detach_state(st)
    assert all(not v.requires_grad for v in det.values())
    pen = model.trace_penalty(st)
    assert pen.ndim == 0 and pen.item() >= 0


def test_gradient_reaches_modulator_module_and_rule_parameters() -> None:
    torch.manual_seed(4)
    model = snnspec.load(SPECS / "sma.yaml")
    T, B = 12, 8
    X = {"obs": torch.randn(T, B, 48) * 3.0, "privileged": torch.randn(T, B, 4)}
    out, st = model.run(X, model.init_state(B), outputs=("action",))
    (out["action"].pow(2).mean() + 1e-2 * model.trace_penalty(st)).backward()
    grads = {n: p.grad for n, p in model.named_parameters()}
    assert grads["params.plastic__lr"].abs().sum() > 0
    assert any(g is not None and g.abs().sum() > 0 for n, g in grads.items() if n.startswith("mods.mu."))
    assert grads["params.obs_h1__W"].abs().sum() > 0


def test_missing_input_is_named() -> None:
    model = snnspec.load(SPECS / "sma.yaml")
    with pytest.raises(KeyError, match="missing input 'privileged'"):
        model.run({"obs": torch.zeros(2, 1, 48)}, model.init_state(1))


def test_repeated_backward_gives_the_same_gradients() -> None:
    """The window's backward rewrites an internal buffer in place; a second backward must still be right."""
    torch.manual_seed(5)
    model = snnspec.load(SPECS / "sma_nonplastic.yaml")
    X = torch.randn(10, 4, 48) * 3.0
    out, _ = model.run({"obs": X}, model.init_state(4), outputs=("action",))
    loss = out["action"].pow(2).sum()
    loss.backward(retain_graph=True)
    first = {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}
    loss.backward()
    assert first
    for n, p in model.named_parameters():
        if n in first:
            torch.testing.assert_close(p.grad, 2 * first[n])


@pytest.mark.parametrize("path", [p for p in (SPECS.glob("*.yaml"))] + list(EXAMPLES.glob("*.yaml")), ids=lambda p: p.name)
def test_every_network_spec_runs_forward_and_backward(path: Path) -> None:
    from conftest import network_specs

    if path not in network_specs():
        pytest.skip("library spec")
    model = snnspec.load(path)
    T, B = 4, 2
    X = {}
    for name, meta in model.META["inputs"].items():
        shape = (T, B, meta["history"], meta["size"]) if meta["history"] > 1 else (T, B, meta["size"])
        X[name] = torch.randn(*shape)
    out, st = model.run(X, model.init_state(B))
    assert set(out) == set(model.output_names)
    loss = sum(v.float().pow(2).mean() for v in out.values())
    loss.backward()
    assert all(v.shape[:2] == (T, B) for v in out.values())
    assert st["t"].tolist() == [float(T)] * B


def test_generated_code_is_cached_by_spec_hash(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from snnspec.api import generate_code, load_module
    from snnspec.ir.build import build_ir

    monkeypatch.setenv("SNNSPEC_CACHE", str(tmp_path))
    ir = build_ir(str(SPECS / "sma.yaml"))
    load_module(ir)
    files = list((tmp_path / "torch").glob("sma_*.py"))
    assert len(files) == 1
    load_module(build_ir(str(SPECS / "sma.yaml")))
    assert list((tmp_path / "torch").glob("sma_*.py")) == files  # same spec, same file
    changed = tmp_path / "sma2.yaml"
    changed.write_text((SPECS / "sma.yaml").read_text().replace("h3: {model: lif, size: 64}", "h3: {model: lif, size: 32}")
                       .replace('"mu[128:192]"', '"mu[128:160]"'))
    assert generate_code(build_ir(str(changed)))[1] != generate_code(ir)[1]


def test_learnable_rule_parameters_follow_the_spec_init() -> None:
    model = snnspec.load(SPECS / "sma.yaml", seed=3)
    lr = dict(model.named_parameters())["params.plastic__lr"]
    assert lr.shape == (128, 64) and lr.requires_grad
    assert 0.0 <= lr.min().item() and lr.max().item() <= 1e-3 and lr.std().item() > 1e-4
    other = snnspec.load(SPECS / "sma.yaml", seed=3)
    torch.testing.assert_close(dict(other.named_parameters())["params.plastic__lr"], lr)  # seeded


def test_hidden_populations_can_be_probed() -> None:
    model = snnspec.load(SPECS / "sma.yaml")
    X = {"obs": torch.randn(6, 3, 48), "privileged": torch.randn(6, 3, 4)}
    out, _ = model.run(X, model.init_state(3), outputs=("action", "h1", "h3"))
    assert set(out) == {"action", "h1", "h3"}
    assert out["h1"].shape == (6, 3, 512) and out["h3"].shape == (6, 3, 64)
    assert set(out["h3"].unique().tolist()) <= {0.0, 1.0} and out["h1"].mean() > 0.01
    with pytest.raises(KeyError, match="unknown outputs"):
        model.run(X, model.init_state(3), outputs=("nope",))


def test_a_network_without_learnable_parameters(tmp_path: Path) -> None:
    spec = tmp_path / "fixed_weights.yaml"
    spec.write_text("snnspec: 1\nname: fixed_weights\ninclude: [lib/neurons]\nnetwork:\n  inputs:\n    x: {size: 3}\n"
                    "  populations:\n    p: {model: lif, size: 4}\n  projections:\n    - {from: x, to: p, learnable: false}\n"
                    "  outputs:\n    s: p\n")
    model = snnspec.load(spec)
    assert not list(model.parameters())
    out, _ = model.run({"x": torch.randn(5, 2, 3) * 3}, model.init_state(2))
    assert out["s"].shape == (5, 2, 4)
    model.to(torch.float64)
    assert model.init_state(1)["p__v"].dtype == torch.float64


def test_lif_window_kernel_budget() -> None:
    """The generated LIF window keeps its per-step work to three kernels forward and one backward, no per-step
    window slot for the state, and the zero-leak readout runs without a time loop (the speed of issue 3)."""
    import inspect
    import re

    model = snnspec.load(SPECS / "sma_nonplastic.yaml")
    mod = inspect.getmodule(type(model))
    src = inspect.getsource(mod.neuron_lif_window)

    def loop_body(code: str) -> list[str]:
        m = re.search(r"for k in range\(T[^\n]*\n((?:            [^\n]*\n)+)", code)
        assert m is not None
        return [line.strip() for line in m.group(1).splitlines() if line.strip()]

    fwd_src = src[: src.index("def backward")]
    bwd_src = src[src.index("def backward"):]
    kernels = [line for line in loop_body(fwd_src) if "torch." in line]
    assert len(kernels) == 3, kernels
    assert "v__0_S" in fwd_src and "v__0_W" not in fwd_src  # two rolling slots, not one per step
    bwd_kernels = [line for line in loop_body(bwd_src) if "torch." in line or ".add_(" in line]
    assert bwd_kernels == ["v__1_bar = g_I__k[k].add_(c_v__0, alpha=f_v__0)"], bwd_kernels
    run_src = inspect.getsource(type(model)._run)
    assert "neuron_li_step(I_joints, tw.unsqueeze(-1)" in run_src  # stateless readout: one call over the window


def test_native_kernels_fall_back_without_a_compiler(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No C compiler: one warning, then the eager loops, with the same results as SNNSPEC_NATIVE=0."""
    monkeypatch.setenv("SNNSPEC_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    x = {"obs": torch.randn(5, 2, 48, dtype=torch.float64), "privileged": torch.randn(5, 2, 4, dtype=torch.float64)}
    for spec in ("sma_nonplastic.yaml", "sma.yaml"):  # neuron windows; and the plastic group (native_group.py)
        monkeypatch.delenv("SNNSPEC_NATIVE", raising=False)
        model = snnspec.load(SPECS / spec, dtype=torch.float64)
        with pytest.warns(UserWarning, match="native .*kernels unavailable"):
            out, _ = model.run(x, model.init_state(2), outputs=("action",))
        monkeypatch.setenv("SNNSPEC_NATIVE", "0")
        ref, _ = model.run(x, model.init_state(2), outputs=("action",))
        torch.testing.assert_close(out["action"], ref["action"], rtol=0, atol=0)


@pytest.mark.parametrize("backward", ["reversed", "replayed"])
def test_sma_plastic_group_runs_in_c_and_equals_eager(backward: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The paper's network: its stepped group (h3 and the plastic projection) runs as the group kernel, and its
    outputs, final state and every gradient equal the eager stepped loop's; its backward runs the steps in
    reverse (the rule's synapse states inverted, snnspec/expr/invert.py) or replays the window."""
    from snnspec.backends.torch import native_group

    model = snnspec.load(SPECS / "sma.yaml", dtype=torch.float64)
    if _group_kernel(model).lib() is None:
        pytest.skip("no C compiler: the native kernels are not built")
    assert _group_kernel(model).layout["reversible"]
    if backward == "replayed":
        monkeypatch.setattr(native_group, "REVERSE_LOG_GAIN", -1.0)
    calls: list[str] = []
    original = native_group.NativeGroup.call
    monkeypatch.setattr(native_group.NativeGroup, "call", lambda self, f, *a: (calls.append(f), original(self, f, *a))[1])
    g = torch.Generator().manual_seed(3)
    T, B = 12, 3
    x = {"obs": torch.randn(T, B, 48, generator=g, dtype=torch.float64) * 2,
         "privileged": torch.randn(T, B, 4, generator=g, dtype=torch.float64)}
    w = torch.randn(T, B, 12, generator=g, dtype=torch.float64)
    results = []
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        model.zero_grad()
        out, st = model.run(x, model.init_state(B), outputs=("action", "h3"))
        ((out["action"] * w).sum() + model.trace_penalty(st)).backward()
        results.append((out, st, {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}))
    assert calls == ["group_fwd", "group_bwdr" if backward == "reversed" else "group_bwd"]
    (o1, s1, g1), (o0, s0, g0) = results
    for k in o0:
        torch.testing.assert_close(o1[k], o0[k], rtol=1e-12, atol=1e-12)
    for k in s0:
        torch.testing.assert_close(s1[k].detach(), s0[k].detach(), rtol=1e-12, atol=1e-12)
    assert g1.keys() == g0.keys() and "plastic__lr" in {k.split(".")[-1] for k in g0}
    for k in g0:
        torch.testing.assert_close(g1[k], g0[k], rtol=1e-9, atol=1e-11, msg=lambda m: f"{k}: {m}")


def test_reversed_backward_is_accurate_in_float32_over_long_windows(monkeypatch: pytest.MonkeyPatch) -> None:
    """Float32, 150 steps from a trained-looking state (large traces and dW): the reversed backward rebuilds each
    step's synapse state from the next with rounding, and its gradients still agree with the float64 eager
    loop as closely as the replaying backward's do (both against the same float64 reference)."""
    from snnspec.backends.torch import native_group

    model = snnspec.load(SPECS / "sma.yaml")
    if _group_kernel(model).lib() is None:
        pytest.skip("no C compiler: the native kernels are not built")
    assert native_group.reverses(_group_kernel(model).layout, 150)
    g = torch.Generator().manual_seed(11)
    T, B = 150, 2
    x = {"obs": torch.randn(T, B, 48, generator=g) * 2, "privileged": torch.randn(T, B, 4, generator=g)}
    w = torch.randn(T, B, 12, generator=g)
    start = model.init_state(B)
    for k in model.META["synapse_state"]:  # a state far from zero, as after many windows
        start[k] = torch.randn(start[k].shape, generator=g) * 0.5

    def grads(dtype: torch.dtype, native: str, gain: float) -> dict[str, torch.Tensor]:
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        monkeypatch.setattr(native_group, "REVERSE_LOG_GAIN", gain)
        model.to(dtype)
        model.zero_grad()
        out, st = model.run({k: v.to(dtype) for k, v in x.items()}, {k: v.to(dtype) for k, v in start.items()})
        ((out["action"] * w.to(dtype)).sum() + model.trace_penalty(st)).backward()
        return {n: p.grad.double() for n, p in model.named_parameters() if p.grad is not None}

    calls: list[str] = []
    original = native_group.NativeGroup.call
    monkeypatch.setattr(native_group.NativeGroup, "call", lambda self, f, *a: (calls.append(f), original(self, f, *a))[1])
    ref = grads(torch.float64, "0", 2.0)
    rev, rep = grads(torch.float32, "1", 2.0), grads(torch.float32, "1", -1.0)
    assert calls == ["group_fwd", "group_bwdr", "group_fwd", "group_bwd"], calls
    for k in ref:
        scale = ref[k].abs().max().item() + 1e-30
        err_rev = (rev[k] - ref[k]).abs().max().item() / scale
        err_rep = (rep[k] - ref[k]).abs().max().item() / scale
        assert err_rev < max(1e-4, 3 * err_rep), (k, err_rev, err_rep)


def test_reversed_backward_twice_with_retain_graph(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two losses on one forward (actor and critic), each its own backward with retain_graph: the reversed
    kernel runs twice and the gradients equal the eager loop's (its saved small frames once went after the
    first backward, and the second read a null pointer)."""
    from snnspec.backends.torch import native_group

    model = snnspec.load(SPECS / "sma.yaml", dtype=torch.float64)
    if _group_kernel(model).lib() is None:
        pytest.skip("no C compiler: the native kernels are not built")
    calls: list[str] = []
    original = native_group.NativeGroup.call
    monkeypatch.setattr(native_group.NativeGroup, "call", lambda self, f, *a: (calls.append(f), original(self, f, *a))[1])
    g = torch.Generator().manual_seed(4)
    x = {"obs": torch.randn(6, 2, 48, generator=g, dtype=torch.float64) * 2,
         "privileged": torch.randn(6, 2, 4, generator=g, dtype=torch.float64)}
    grads = []
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        model.zero_grad()
        out, st = model.run(x, model.init_state(2), outputs=("action", "value"))
        out["action"].pow(2).sum().backward(retain_graph=True)
        (out["action"].sum() + model.trace_penalty(st)).backward()
        grads.append({n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None})
    assert calls == ["group_fwd", "group_bwdr", "group_bwdr"], calls
    for k in grads[1]:
        torch.testing.assert_close(grads[0][k], grads[1][k], rtol=1e-9, atol=1e-11, msg=lambda m: f"{k}: {m}")


def _group_kernel(model):
    import sys

    return sys.modules[type(model).__module__].NATIVE_group


def test_window_shapes_are_checked() -> None:
    """An empty window, inputs of different T or B, a state of another batch, an input of another dtype or
    device, an integer input or a NumPy array: an error that says so (shapes for every backend: test_io_checks)."""
    model = snnspec.load(SPECS / "sma.yaml")
    ok = {"obs": torch.randn(4, 3, 48), "privileged": torch.randn(4, 3, 4)}
    with pytest.raises(ValueError, match="empty window"):
        model.run({k: v[:0] for k, v in ok.items()}, model.init_state(3))
    with pytest.raises(ValueError, match="one T and one B"):
        model.run({**ok, "privileged": torch.randn(5, 3, 4)}, model.init_state(3))
    with pytest.raises(ValueError, match="init_state\\(3\\)"):
        model.run(ok, model.init_state(2))
    with pytest.raises(ValueError, match="input 'obs' is torch.float64 on cpu but the model is torch.float32"):
        model.run({**ok, "obs": ok["obs"].double()}, model.init_state(3))
    with pytest.raises(ValueError, match="input 'obs' is torch.int64; inputs are floating point"):
        model.run({**ok, "obs": ok["obs"].long()}, model.init_state(3))
    with pytest.raises(TypeError, match="input 'obs' is a ndarray; pass a tensor"):
        model.run({**ok, "obs": ok["obs"].numpy()}, model.init_state(3))


def test_double_backward_raises_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """create_graph=True and a second backward: the generated adjoints (eager or C) are not themselves
    differentiated, and say so, instead of returning second derivatives that are silently wrong."""
    x = {"obs": torch.randn(4, 2, 48, dtype=torch.float64), "privileged": torch.randn(4, 2, 4, dtype=torch.float64)}
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        for spec, param in (("sma_nonplastic.yaml", "obs_h1__W"), ("sma.yaml", "plastic__lr")):
            model = snnspec.load(SPECS / spec, dtype=torch.float64)
            out, _ = model.run(x, model.init_state(2))
            (g,) = torch.autograd.grad(out["action"].pow(2).sum(), model.params[param], create_graph=True)
            with pytest.raises(RuntimeError, match="differentiate twice"):
                g.pow(2).sum().backward()


def test_group_kernel_chains_windows_with_resets(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two windows in one graph with a row reset between them (window 2's start-state bars are window 1's
    final-state seeds): the gradients through the group kernel equal the eager loop's."""
    grads = []
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        model = snnspec.load(SPECS / "sma.yaml", dtype=torch.float64)
        g = torch.Generator().manual_seed(5)
        xs = [{"obs": torch.randn(7, 3, 48, generator=g, dtype=torch.float64) * 2,
               "privileged": torch.randn(7, 3, 4, generator=g, dtype=torch.float64)} for _ in range(2)]
        o1, st = model.run(xs[0], model.init_state(3))
        st = model.reset_rows(st, torch.tensor([False, True, False]))
        o2, st = model.run(xs[1], st)
        (o1["action"].pow(2).sum() + o2["action"].sin().sum() + model.trace_penalty(st)).backward()
        grads.append({n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None})
    assert grads[0].keys() == grads[1].keys()
    for k in grads[1]:
        torch.testing.assert_close(grads[0][k], grads[1][k], rtol=1e-9, atol=1e-11, msg=lambda m: f"{k}: {m}")
