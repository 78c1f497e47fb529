"""``on_pre`` / ``on_post`` blocks of a rule: statements gated by this step's pre- / postsynaptic spikes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import snnspec
from snnspec.errors import SpecError
from snnspec.ir.build import build_ir

BASE = """snnspec: 1
name: NAME
include: [lib/neurons]
rules:
  stdp:
    parameters: {alpha_x: exp(-1/10), A_plus: 0.02, A_minus: 0.03}
    state: {x_pre: {scope: pre}, x_post: {scope: post}}
    update:
      - x_pre = alpha_x * x_pre
      - x_post = alpha_x * x_post
BODY
network:
  inputs: {x: {size: 6}}
  populations: {b: {model: lif, size: 5}}
  readouts: {y: {model: li, size: 2}}
  projections:
    - {name: p, from: x, to: b, rule: stdp, weight: {dist: uniform, low: 0.0, high: 0.8}}
    - {from: b, to: y}
  outputs: {y: y}
"""
EVENTS = """    on_pre:
      - x_pre += 1
      - W -= A_minus * x_post
    on_post:
      - x_post += 1
      - W += A_plus * x_pre
"""
GATED = """      - x_pre = x_pre + s_pre * 1
      - W = W - s_pre * (A_minus * x_post)
      - x_post = x_post + s_post * 1
      - W = W + s_post * (A_plus * x_pre)
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(text.replace("NAME", name))
    return p


def run(path: Path, backend: str, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if backend == "torch":
        import torch

        m = snnspec.load(path, backend="torch", dtype=torch.float64, seed=2)
        with torch.no_grad():
            out, st = m.run({"x": torch.tensor(x)}, m.init_state(x.shape[1]))
        return out["y"].numpy(), st["p__dW"].numpy()
    m = snnspec.load(path, backend="fixed", mode="float", seed=2)
    out, st = m.run({"x": x}, m.init_state(x.shape[1]))
    return out["y"], st["p__dW"]


@pytest.mark.equivalence
@pytest.mark.parametrize("backend", ["torch", "fixed"])
def test_events_equal_their_gated_form_on_random_spikes(tmp_path: Path, backend: str) -> None:
    """Pre spikes drawn at random (the input), post spikes from LIF neurons: the event form and the gated
    form it stands for give the same outputs and the same weight changes, to rounding error."""
    events = write(tmp_path, "events", BASE.replace("BODY", EVENTS))
    gated = write(tmp_path, "gated", BASE.replace("BODY", "").replace("      - x_post = alpha_x * x_post\n", "      - x_post = alpha_x * x_post\n" + GATED))
    x = (np.random.default_rng(4).random((80, 3, 6)) < 0.3).astype(np.float64)
    (ya, da), (yb, db) = run(events, backend, x), run(gated, backend, x)
    assert np.abs(da).max() > 0  # the rule ran
    np.testing.assert_allclose(ya, yb, rtol=0, atol=1e-12)
    np.testing.assert_allclose(da, db, rtol=0, atol=1e-12)


def error(tmp_path: Path, body: str) -> str:
    with pytest.raises(SpecError) as exc:
        build_ir(str(write(tmp_path, "bad", BASE.replace("BODY", body))))
    return str(exc.value)


def test_event_errors_are_located(tmp_path: Path) -> None:
    msg = error(tmp_path, "    on_post:\n      - x_pre += 1\n")
    assert msg.endswith("bad.yaml:12:9: rules.stdp.on_post[0]: 'x_pre' is per presynaptic neuron, but 'on_post' runs "
                        "per postsynaptic spike; change it in 'on_pre' or 'update'"), msg
    msg = error(tmp_path, "    on_pre:\n      - dx_pre/dt = -x_pre\n")
    assert "rules.stdp.on_pre[0]: a differential equation belongs in 'update'" in msg, msg
    msg = error(tmp_path, "    on_pre:\n      - A_plus += 1\n")
    assert "rules.stdp.on_pre[0]: cannot assign to parameter 'A_plus'" in msg, msg
    msg = error(tmp_path, "    on_pre:\n      - W += bogus\n")
    assert "rules.stdp.on_pre[0]: unknown symbol 'bogus' in rule 'stdp'" in msg, msg
