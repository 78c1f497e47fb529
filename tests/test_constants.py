"""Shared constants and the network time step ``dt``: usable in every expression, inlined, located errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import snnspec
from snnspec.errors import SpecError
from snnspec.ir.build import build_ir
from snnspec.ir.export import to_json_dict

WITH_CONSTANTS = """snnspec: 1
name: with_constants
include: [lib/three_factor]
constants:
  tau_m: 10.0               # ms
  gain: 2 * half_gain_fix   # constants may use earlier ones
  gmax: 0.8
  vth: 1.0
  eta: 1e-3
  beta_out: exp(-dt / 5)
neurons:
  lif_ode:
    parameters:
      alpha: exp(-dt / tau_m)
    state: {v: 0.0}
    update:
      - v = alpha * v + (1 - alpha) * gain * I
    spike: v >= vth
  out:
    parameters: {beta: beta_out}
    state: {v: 0.0}
    update: [v = beta * v + I]
    output: v
rules:
  capped:
    parameters:
      lr: eta * 10
    state: {x: {scope: pre, init: 0.0}}
    update:
      - x = 0.5 * x + s_pre
      - W = min(W + lr * x * s_post, gmax)
network:
  dt: DT
  inputs: {x: {size: 5}}
  populations:
    a: {model: lif_ode, size: 6}
    b: {model: lif_ode, size: 4, params: {alpha: exp(-dt / (2 * tau_m))}}
  readouts: {y: {model: out, size: 2}}
  projections:
    - {from: x, to: a, weight: {dist: uniform, low: 0, high: gmax}}
    - {name: p, from: a, to: b, rule: capped, weight: {dist: uniform, low: 0, high: gmax / 2}}
    - {from: b, to: y}
  outputs: {y: y}
"""


def literal(dt: float) -> str:
    """The same network with every constant written out as a number."""
    a, b, beta = math.exp(-dt / 10.0), math.exp(-dt / 20.0), math.exp(-dt / 5)
    return f"""snnspec: 1
name: literal
neurons:
  lif_ode:
    parameters: {{alpha: {a!r}}}
    state: {{v: 0.0}}
    update:
      - v = alpha * v + (1 - alpha) * 2.0 * I
    spike: v >= 1.0
  out:
    parameters: {{beta: {beta!r}}}
    state: {{v: 0.0}}
    update: [v = beta * v + I]
    output: v
rules:
  capped:
    parameters: {{lr: 0.01}}
    state: {{x: {{scope: pre, init: 0.0}}}}
    update:
      - x = 0.5 * x + s_pre
      - W = min(W + lr * x * s_post, 0.8)
network:
  inputs: {{x: {{size: 5}}}}
  populations:
    a: {{model: lif_ode, size: 6}}
    b: {{model: lif_ode, size: 4, params: {{alpha: {b!r}}}}}
  readouts: {{y: {{model: out, size: 2}}}}
  projections:
    - {{from: x, to: a, weight: {{dist: uniform, low: 0, high: 0.8}}}}
    - {{name: p, from: a, to: b, rule: capped, weight: {{dist: uniform, low: 0, high: 0.4}}}}
    - {{from: b, to: y}}
  outputs: {{y: y}}
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def constants_spec(tmp_path: Path, dt: float = 1.0) -> Path:
    return write(tmp_path, "c.yaml", WITH_CONSTANTS.replace("half_gain_fix", "1.0").replace("DT", repr(dt)))


@pytest.mark.parametrize("dt", [1.0, 0.5])
def test_constants_and_dt_resolve_to_their_values(tmp_path: Path, dt: float) -> None:
    ir = build_ir(str(constants_spec(tmp_path, dt)))
    c = ir.checked.constants
    assert c["dt"] == dt and c["gain"] == 2.0 and c["beta_out"] == pytest.approx(math.exp(-dt / 5))
    nodes = ir.graph.nodes
    assert nodes["a"]["ir"].params["alpha"].value == pytest.approx(math.exp(-dt / 10))
    assert nodes["b"]["ir"].params["alpha"].value == pytest.approx(math.exp(-dt / 20))
    data = to_json_dict(ir)
    assert data["graph"]["constants"]["dt"] == dt  # in the cache key: a new dt is new code
    eq = ir.checked.neurons["lif_ode"].update[0]
    assert "gain" not in {s.name for s in eq.expr.symbols()}  # inlined


@pytest.mark.parametrize("backend", ["torch", "fixed"])
def test_a_spec_with_constants_runs_as_its_literal_twin(tmp_path: Path, backend: str) -> None:
    """Constants inlined into neuron, rule, binding and weight-init expressions give exactly the network
    written with the numbers themselves (same seed: same weights, same outputs with plasticity on)."""
    kw = {"mode": "float"} if backend == "fixed" else {}
    for dt in (1.0, 0.5):
        a = snnspec.load(constants_spec(tmp_path, dt), backend=backend, seed=3, **kw)
        b = snnspec.load(write(tmp_path, "l.yaml", literal(dt)), backend=backend, seed=3, **kw)
        r = np.random.default_rng(0)
        x = r.uniform(0, 8, size=(60, 3, 5))
        if backend == "torch":
            import torch

            with torch.no_grad():
                oa, sa = a.run({"x": torch.tensor(x, dtype=torch.float32)}, a.init_state(3))
                ob, _ = b.run({"x": torch.tensor(x, dtype=torch.float32)}, b.init_state(3))
            ya, yb = oa["y"].numpy(), ob["y"].numpy()
            assert float(sa["p__dW"].abs().max()) > 0  # the rule ran
        else:
            ya, yb = a.run({"x": x}, a.init_state(3))[0]["y"], b.run({"x": x}, b.init_state(3))[0]["y"]
        assert np.abs(ya).max() > 0
        np.testing.assert_allclose(ya, yb, rtol=1e-6, atol=1e-6)


def test_local_names_shadow_constants(tmp_path: Path) -> None:
    text = WITH_CONSTANTS.replace("half_gain_fix", "1.0").replace("DT", "1.0")
    text = text.replace("parameters:\n      alpha: exp(-dt / tau_m)", "parameters:\n      alpha: exp(-dt / tau_m)\n      gain: 3.0")
    ir = build_ir(str(write(tmp_path, "s.yaml", text)))
    eq = ir.checked.neurons["lif_ode"].update[0]
    assert "gain" in {s.name for s in eq.expr.symbols()}  # the parameter, not the constant 2.0


def error(tmp_path: Path, text: str, name: str = "e.yaml") -> str:
    with pytest.raises(SpecError) as exc:
        build_ir(str(write(tmp_path, name, text)))
    return str(exc.value)


def test_constant_errors_are_located(tmp_path: Path) -> None:
    base = WITH_CONSTANTS.replace("DT", "1.0")
    msg = error(tmp_path, base.replace("half_gain_fix", "half_gian"))
    assert msg.endswith("e.yaml:6:13: constants.gain: unknown symbol 'half_gian' in a constant expression"), msg
    msg = error(tmp_path, base.replace("half_gain_fix", "1.0").replace("  gmax: 0.8", "  gmax: 0.8\n  dt: 2.0"))
    assert msg.endswith("constants.dt: 'dt' is a built-in symbol (the time step, set by 'network.dt'); pick another name for the constant"), msg
    msg = error(tmp_path, base.replace("half_gain_fix", "1.0").replace("network:\n  dt: 1.0", "network:\n  dt: -1"))
    assert msg.endswith("network.dt: dt must be > 0 (the time step in ms), got -1"), msg
    msg = error(tmp_path, base.replace("half_gain_fix", "1.0").replace("high: gmax}", "high: gmx}"))
    assert "unknown symbol 'gmx' in a constant expression (did you mean 'gmax'?)" in msg, msg


def test_a_constant_defined_twice_across_includes(tmp_path: Path) -> None:
    write(tmp_path, "lib_c.yaml", "snnspec: 1\nconstants:\n  gmax: 1.0\n")
    text = WITH_CONSTANTS.replace("half_gain_fix", "1.0").replace("DT", "1.0").replace(
        "include: [lib/three_factor]", "include: [lib/three_factor, lib_c]")
    msg = error(tmp_path, text)
    assert "constants.gmax: constant 'gmax' is already defined in" in msg and "lib_c.yaml:3" in msg, msg


def test_included_constants_are_visible(tmp_path: Path) -> None:
    write(tmp_path, "lib_c.yaml", "snnspec: 1\nconstants:\n  half_gain: 1.5\n")
    text = WITH_CONSTANTS.replace("half_gain_fix", "half_gain").replace("DT", "1.0").replace(
        "include: [lib/three_factor]", "include: [lib/three_factor, lib_c]")
    ir = build_ir(str(write(tmp_path, "ok.yaml", text)))
    assert ir.checked.constants["gain"] == 3.0
