"""Differential equations in ``update``: ``dx/dt = f`` integrated by ``method`` (exact or euler)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import snnspec
from snnspec.errors import SpecError
from snnspec.ir.build import build_ir

LEAKY = """snnspec: 1
name: leaky
neurons:
  leaky:
    method: METHOD
    parameters: {El: -65.0, tau: 10.0}
    state: {v: -50.0}
    update:
      - dv/dt = (El - v) / tau + I
    output: v
network:
  dt: 0.5
  inputs: {x: {size: 2}}
  readouts: {y: {model: leaky, size: 3}}
  projections: [{from: x, to: y, weight: {dist: constant, value: 0.0}}]
  outputs: {y: y}
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def run(path: Path, backend: str, T: int = 30, x: np.ndarray | None = None) -> dict[str, np.ndarray]:
    kw = {"mode": "float"} if backend == "fixed" else {}
    if backend == "torch":
        import torch

        kw = {"dtype": torch.float64}
    m = snnspec.load(path, backend=backend, seed=0, **kw)
    sizes = m.input_sizes
    X = {k: (x if x is not None else np.zeros((T, 2, v))) for k, v in sizes.items()}
    if backend == "torch":
        import torch

        with torch.no_grad():
            out, _ = m.run({k: torch.tensor(v) for k, v in X.items()}, m.init_state(2))
        return {k: v.numpy() for k, v in out.items()}
    return m.run(X, m.init_state(2))[0]


@pytest.mark.parametrize("backend", ["torch", "fixed"])
def test_exact_integration_is_the_closed_form(tmp_path: Path, backend: str) -> None:
    """dv/dt = (El - v)/tau from v0: v(n dt) = El + (v0 - El) exp(-n dt / tau), to rounding error."""
    y = run(write(tmp_path, "e.yaml", LEAKY.replace("METHOD", "exact")), backend)["y"]
    n = np.arange(1, 31)[:, None, None]
    want = -65.0 + 15.0 * np.exp(-n * 0.5 / 10.0)
    np.testing.assert_allclose(y, np.broadcast_to(want, y.shape), rtol=0, atol=1e-9)


@pytest.mark.parametrize("backend", ["torch", "fixed"])
def test_euler_integration_is_the_hand_step(tmp_path: Path, backend: str) -> None:
    y = run(write(tmp_path, "u.yaml", LEAKY.replace("METHOD", "euler")), backend)["y"]
    v, want = -50.0, []
    for _ in range(30):
        v = v + 0.5 * ((-65.0 - v) / 10.0)
        want.append(v)
    np.testing.assert_allclose(y[:, 0, 0], want, rtol=0, atol=1e-9)


def test_the_generated_code_shows_the_discretised_step(tmp_path: Path) -> None:
    from snnspec import api

    src, _ = api.generate_code(build_ir(str(write(tmp_path, "e.yaml", LEAKY.replace("METHOD", "exact")))), "torch")
    assert "dv/dt = (El - v) / tau + I" in src  # the equation as written, as a comment
    assert "exp(" in src  # and its exact step


CONDUCTANCE = """snnspec: 1
name: coba
constants: {Ee: 0.0, El: -60.0, taum: 20.0, taue: 5.0, vt: -50.0, vr: -60.0}
neurons:
  coba_lif:
    method: METHOD
    state: {v: -60.0, ge: 0.0}
    update:
      - dge/dt = -ge / taue
      - ge += I
      - dv/dt = (ge * (Ee - v) + El - v) / taum
    spike: {condition: v > vt, reset: to_value, value: vr}
  counter:
    state: {c: 0.0}
    update: [c = c + I]
    output: c
network:
  dt: 0.1
  inputs: {x: {size: 4}}
  populations: {n: {model: coba_lif, size: 8}}
  readouts: {count: {model: counter, size: 1}}
  projections:
    - {from: x, to: n, weight: {dist: uniform, low: 0.0, high: 0.3}}
    - {from: n, to: count, weight: {dist: constant, value: 1.0}}
  outputs: {count: count}
"""


@pytest.mark.parametrize("method", ["exact", "euler"])
def test_a_conductance_based_lif_written_as_odes_runs_on_both_backends(tmp_path: Path, method: str) -> None:
    """The issue's model: dv/dt = (ge (Ee - v) + El - v) / taum with an exponential synaptic conductance;
    it spikes under input, and both backends agree."""
    p = write(tmp_path, f"c_{method}.yaml", CONDUCTANCE.replace("METHOD", method))
    x = np.random.default_rng(0).uniform(0, 1, size=(400, 2, 4))
    a, b = run(p, "torch", x=x)["count"], run(p, "fixed", x=x)["count"]
    assert a[-1].min() > 0  # spikes were counted
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


TRACE = """snnspec: 1
name: trace_ode
include: [lib/neurons]
rules:
  hebb:
    parameters: {tau_x: 8.0, lr: 0.05}
    state: {x: {scope: pre, init: 0.0}}
    update:
      - XSTEP
      - W += lr * x * s_post
network:
  inputs: {x: {size: 5}}
  populations: {a: {model: lif, size: 6}, b: {model: lif, size: 4}}
  readouts: {y: {model: li, size: 2}}
  projections:
    - {from: x, to: a, weight: {dist: uniform, low: 0.0, high: 1.0}}
    - {name: p, from: a, to: b, rule: hebb, weight: {dist: uniform, low: 0.0, high: 0.6}}
    - {from: b, to: y}
  outputs: {y: y}
"""


def test_a_rule_trace_as_an_ode_equals_its_hand_written_decay(tmp_path: Path) -> None:
    ode = write(tmp_path, "o.yaml", TRACE.replace("- XSTEP", "- dx/dt = -x / tau_x\n      - x += s_pre"))
    hand = write(tmp_path, "h.yaml", TRACE.replace("- XSTEP", "- x = exp(-1 / tau_x) * x + s_pre"))
    x = np.random.default_rng(1).uniform(0, 3, size=(60, 2, 5))
    np.testing.assert_allclose(run(ode, "torch", x=x)["y"], run(hand, "torch", x=x)["y"], rtol=1e-12, atol=1e-12)


def error(tmp_path: Path, text: str) -> str:
    with pytest.raises(SpecError) as exc:
        build_ir(str(write(tmp_path, "bad.yaml", text)))
    return str(exc.value)


def test_ode_errors_are_located(tmp_path: Path) -> None:
    msg = error(tmp_path, LEAKY.replace("METHOD", "exact").replace("dv/dt = (El - v) / tau + I", "dv/dt = -v * v / tau"))
    assert msg.endswith(
        "bad.yaml:9:10: neurons.leaky.update[0]: dv/dt is not linear in v, so method 'exact' cannot integrate it "
        "(its derivative in v is (((-v) + (-v)) / tau)); set 'method: euler'"), msg
    msg = error(tmp_path, LEAKY.replace("METHOD", "exact").replace("dv/dt = (El - v)", "dtau/dt = (El - v)"))
    assert "cannot assign to parameter 'tau'" in msg, msg
    msg = error(tmp_path, LEAKY.replace("METHOD", "rk4"))
    assert "neurons.leaky.method" in msg and "'exact'" in msg, msg
    msg = error(tmp_path, LEAKY.replace("METHOD", "exact").replace("dv/dt = (El - v) / tau + I", "dv/dt = (El - v / tau"))
    assert "bad.yaml:9:17: neurons.leaky.update[0]: syntax error" in msg, msg
