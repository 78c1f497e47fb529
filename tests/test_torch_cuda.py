"""The Torch backend on CUDA equals it on the CPU. On CUDA the eager stepped loop runs (the C kernels are CPU
only), so each test runs twice: on ``cuda`` (skipped where torch sees no GPU; `benchmarks/cuda_check.sh` runs
them with the CUDA benchmarks on a machine that has one) and on ``cpu-eager``, the same loop on the CPU
(``SNNSPEC_NATIVE=0``) — everywhere, so the tests themselves and that path stay checked without a GPU."""

from __future__ import annotations

import pytest

import snnspec
from conftest import SPECS

torch = pytest.importorskip("torch")


@pytest.fixture(params=["cuda", "cpu-eager"])
def device(request) -> str:
    """Where the device side runs; the reference side, run first in each test, is the CPU with its C kernels."""
    if request.param == "cuda" and not torch.cuda.is_available():
        pytest.skip("torch sees no CUDA device")
    return request.param


def _on(device: str, monkeypatch: pytest.MonkeyPatch) -> str:
    """The torch device of ``device``; from here on ``cpu-eager`` runs without the C kernels."""
    if device == "cpu-eager":
        monkeypatch.setenv("SNNSPEC_NATIVE", "0")
        return "cpu"
    return device

PLASTIC = ["sma.yaml", "sma_plastic.yaml", "sma_estimator.yaml"]


def _with_grads(model, X: dict, start: dict) -> tuple[dict, dict, dict]:
    """(outputs, final states, gradients of parameters, inputs and start states) of one window."""
    model.zero_grad()
    xs = {k: v.clone().requires_grad_(True) for k, v in X.items()}
    st0 = {k: v.clone().requires_grad_(k != "t") for k, v in start.items()}
    out, st1 = model.run(xs, st0, outputs=("action",))
    w = torch.linspace(-1, 1, out["action"].numel(), dtype=out["action"].dtype, device=out["action"].device)
    loss = (out["action"].flatten() * w).sum() + sum((v * (i + 1) * 0.1).sum() for i, (k, v) in enumerate(st1.items()) if k != "t")
    loss.backward()
    grads = {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}
    grads.update({f"input {k}": v.grad.clone() for k, v in xs.items() if v.grad is not None})
    grads.update({f"start {k}": v.grad.clone() for k, v in st0.items() if v.grad is not None})
    return {k: v.detach() for k, v in out.items()}, {k: v.detach() for k, v in st1.items()}, grads


def _window(spec: str, T: int = 12, B: int = 3, seed: int = 0):
    model = snnspec.load(SPECS / spec, dtype=torch.float64, seed=seed)
    g = torch.Generator().manual_seed(seed)
    X = {k: torch.randn(T, B, n, generator=g, dtype=torch.float64) * 2 for k, n in model.input_sizes.items()}
    X = {k: (v if model.META["inputs"][k].get("history", 1) == 1 else
             torch.randn(T, B, model.META["inputs"][k]["history"], model.input_sizes[k], generator=g, dtype=torch.float64))
         for k, v in X.items()}
    return model, X


@pytest.mark.parametrize("spec", PLASTIC)
def test_cuda_window_equals_cpu(spec: str, device: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Outputs, final states and every gradient (parameters, inputs, start states) of one window, float64."""
    model, X = _window(spec)
    start = model.init_state(3)
    out_c, st_c, gr_c = _with_grads(model, X, start)
    dev = _on(device, monkeypatch)
    model.to(dev)
    assert model.device.type == dev and model.init_state(2)["h1__v"].device.type == dev
    out_g, st_g, gr_g = _with_grads(model, {k: v.to(dev) for k, v in X.items()}, {k: v.to(dev) for k, v in start.items()})
    for a, b, what in ((out_c, out_g, "output"), (st_c, st_g, "state"), (gr_c, gr_g, "gradient")):
        assert a.keys() == b.keys(), what
        for k in a:
            torch.testing.assert_close(b[k].cpu(), a[k], rtol=1e-7, atol=1e-9, msg=lambda m: f"{what} {k}: {m}")


def test_cuda_step_equals_run_and_rows_reset(device: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Closed-loop steps equal the window; a reset row starts afresh while the others keep their state."""
    model, X = _window("sma.yaml", T=8)
    dev = _on(device, monkeypatch)
    model.to(dev)
    X = {k: v.to(dev) for k, v in X.items()}
    with torch.no_grad():
        out, st_run = model.run(X, model.init_state(3))
        st = model.init_state(3)
        for k in range(8):
            o, st = model.step({n: v[k] for n, v in X.items()}, st)
            torch.testing.assert_close(o["action"], out["action"][k])
        for k in st:
            torch.testing.assert_close(st[k], st_run[k])
        done = torch.tensor([False, True, False], device=dev)
        fresh = model.reset_rows(st, done)
        assert torch.equal(fresh["plastic__dW"][1], torch.zeros_like(fresh["plastic__dW"][1]))
        assert torch.equal(fresh["plastic__dW"][0], st["plastic__dW"][0])


def test_cuda_float32_window_trains(device: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The default dtype on CUDA: forward + backward of a window with the trace penalty, finite gradients that
    reach the encoder mu through the plastic weights."""
    dev = _on(device, monkeypatch)
    model = snnspec.load(SPECS / "sma.yaml", device=dev)
    X = {"obs": torch.randn(30, 64, 48, device=dev), "privileged": torch.randn(30, 64, 4, device=dev)}
    out, st = model.run(X, model.init_state(64), outputs=("action",))
    loss = out["action"].pow(2).mean() + 1e-2 * model.trace_penalty(st)
    loss.backward()
    grads = {n: p.grad for n, p in model.named_parameters() if p.grad is not None}
    assert all(torch.isfinite(g).all() for g in grads.values())
    assert any(n.startswith("mods.mu") and g.abs().sum() > 0 for n, g in grads.items())
