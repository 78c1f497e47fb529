"""Rule steps run backwards (snnspec/expr/invert.py): which invert, and that the inverse gives back the state."""

from __future__ import annotations

import math
import random
from pathlib import Path

import pytest

from conftest import SPECS
from snnspec import lowered
from snnspec.codegen import rule_adjoint
from snnspec.expr.evaluate import evaluate
from snnspec.expr.invert import Inverse
from snnspec.ir.build import build_ir

RULE = """snnspec: 1
name: inv
include: [lib/neurons]
rules:
  r:
    parameters:
      g: {{value: 0.8, learnable: true}}
      lr: {{scope: synapse, init: {{dist: uniform, low: 0.0, high: 0.5}}, learnable: true}}
    modulators:
      M: {{index: post}}
    state:
      x_pre: {{scope: pre}}
      x_post: {{scope: post}}
      E: {{scope: synapse}}
      F: {{scope: synapse}}
    update:
{updates}
network:
  inputs:
    x: {{size: 3}}
    m: {{size: 2}}
  populations:
    a: {{model: lif, size: 3}}
    b: {{model: lif, size: 2}}
  projections:
    - {{from: x, to: a}}
    - {{name: p, from: a, to: b, rule: r}}
  routes:
    - {{from: m, to: p.M}}
  outputs:
    y: b
"""


def _parts(path: Path, projection: str) -> dict:
    """The rule step's program and its inputs and finals, from the backend-independent adjoint analysis."""
    e = next(e for e in build_ir(path).projections() if e.name == projection)
    adj = rule_adjoint(e.rule, e.rule_params, lowered.constants(e.rule_params))
    return {"prog": adj.prog, "inputs": adj.inputs, "finals": adj.final, "state_scopes": adj.state_scopes, "adjoint": adj}


def _inverse(parts: dict) -> Inverse | None:
    return parts["adjoint"].inverse()


def _rule(tmp_path: Path, *updates: str) -> Inverse | None:
    path = tmp_path / "inv.yaml"
    path.write_text(RULE.format(updates="\n".join(f"      - {u}" for u in updates)))
    return _inverse(_parts(path, "p"))


def _round_trip(parts: dict, inv: Inverse, seed: int = 0) -> None:
    """Random scalar inputs through the step, then its inverse: every inverted state comes back."""
    rnd = random.Random(seed)
    env = {x: rnd.uniform(-1, 1) for x in parts["inputs"]}
    env["t"] = 3.0
    for a in parts["prog"].forward:
        env[a.target] = evaluate(a.expr, env)
    back = {x: env[x] for x in inv.inputs}
    for a in inv.forward:
        back[a.target] = evaluate(a.expr, back)
    for start, target in zip(inv.starts, inv.targets):
        assert back[target] == pytest.approx(env[start], rel=1e-12, abs=1e-12), start


def test_the_papers_rule_inverts() -> None:
    """Dual eligibility traces and the additive three-factor update: both traces by 1/γ, dW exactly."""
    parts = _parts(SPECS / "sma.yaml", "plastic")
    inv = _inverse(parts)
    assert inv is not None
    assert inv.starts == ["E_plus__0", "E_minus__0", "dW__0"] and not inv.unchanged
    assert inv.log_gain == pytest.approx(1 / 200)  # γ = exp(-1/200)
    for seed in range(5):
        _round_trip(parts, inv, seed)


def test_an_update_reading_a_state_before_its_own_update_inverts_in_order(tmp_path: Path) -> None:
    """W's update first reads E before E's update: E is inverted first, then W from it."""
    inv = _rule(tmp_path, "x_pre = 0.9 * x_pre + s_pre", "x_post = 0.9 * x_post + s_post",
                "W = W + M * E * x_post", "E = 0.95 * E + lr * x_pre * s_post")
    assert inv is not None and inv.starts == ["E__0", "dW__0"]
    assert inv.log_gain == pytest.approx(-math.log(0.95))
    path = tmp_path / "inv.yaml"
    _round_trip(_parts(path, "p"), inv)


@pytest.mark.parametrize("update, why", [
    ("E = clip(0.9 * E + lr * x_pre, -1, 1)", "clipped"),
    ("E = E * x_pre + s_post", "a coefficient that varies"),
    ("E = g * E + s_post", "a learnable coefficient"),
    ("E = 0 * E + s_post", "no memory"),
    ("E = tanh(E) + s_post", "a function of the state"),
])
def test_updates_that_do_not_invert(tmp_path: Path, update: str, why: str) -> None:
    assert _rule(tmp_path, "x_pre = 0.9 * x_pre + s_pre", "x_post = 0.9 * x_post + s_post", update,
                 "W = W + M * E") is None, why


def test_a_clipped_weight_does_not_invert_but_a_state_left_alone_does(tmp_path: Path) -> None:
    assert _rule(tmp_path, "x_pre = 0.9 * x_pre + s_pre", "x_post = 0.9 * x_post + s_post",
                 "E = 0.9 * E + x_pre * s_post", "W = clip(W + M * E, -1, 1)") is None
    inv = _rule(tmp_path, "x_pre = 0.9 * x_pre + s_pre", "x_post = 0.9 * x_post + s_post", "W = W + M * x_pre * x_post")
    assert inv is not None and inv.unchanged == ["E__0", "F__0"] and inv.starts == ["dW__0"] and inv.log_gain == 0


def test_a_state_left_alone_and_read_by_another_update_is_an_input_of_the_inverse(tmp_path: Path) -> None:
    """E never written, W's update reads it: W inverts with E as it is (found by review: the inverse read a name
    it was never given, and the whole group kernel was lost)."""
    inv = _rule(tmp_path, "x_pre = 0.9 * x_pre + s_pre", "x_post = 0.9 * x_post + s_post", "W = W + M * E * x_pre")
    assert inv is not None and inv.unchanged == ["E__0", "F__0"] and "E__0" in inv.inputs
    _round_trip(_parts(tmp_path / "inv.yaml", "p"), inv)


def test_states_whose_inverses_read_each_other_are_refused(tmp_path: Path) -> None:
    """W's update reads E before E's update and E's reads W after it: each |a| is 1, but the coupled backward map
    grows like 2.6^T (found by review), so no inverse; W reading E one way only is fine."""
    assert _rule(tmp_path, "x_pre = 0.9 * x_pre + s_pre", "x_post = 0.9 * x_post + s_post",
                 "W = W + 5 * E", "E = E - W") is None
    assert _rule(tmp_path, "x_pre = 0.9 * x_pre + s_pre", "x_post = 0.9 * x_post + s_post",
                 "W = W + 5 * E", "E = E - x_pre") is not None


def test_a_rule_reading_the_weight_after_its_update_loads_and_runs_as_eager(tmp_path: Path, monkeypatch) -> None:
    """``W = W + ...`` then ``E = ... W``: the additive-weight fold (codegen._fold_additive_weight) once dropped
    ``W__1`` while E still read it, and the spec did not load. Now the C group kernel equals the eager loop."""
    import torch

    import snnspec

    path = tmp_path / "inv.yaml"
    path.write_text(RULE.format(updates="\n".join(f"      - {u}" for u in [
        "x_pre = 0.9 * x_pre + s_pre", "x_post = 0.9 * x_post + s_post", "W = W + 0.1 * M * E", "E = 0.9 * E - 0.1 * W * s_post"])))
    model = snnspec.load(path, dtype=torch.float64)
    g = torch.Generator().manual_seed(2)
    x = {"x": torch.rand(6, 3, 3, generator=g, dtype=torch.float64) * 2, "m": torch.randn(6, 3, 2, generator=g, dtype=torch.float64)}
    res = []
    for native in ("1", "0"):
        monkeypatch.setenv("SNNSPEC_NATIVE", native)
        model.zero_grad()
        out, st = model.run(x, model.init_state(3))
        (out["y"].sum() + model.trace_penalty(st)).backward()
        res.append((out["y"].detach(), {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}))
    torch.testing.assert_close(res[0][0], res[1][0], rtol=1e-12, atol=1e-12)
    for k in res[1][1]:
        torch.testing.assert_close(res[0][1][k], res[1][1][k], rtol=1e-9, atol=1e-11, msg=lambda m: f"{k}: {m}")


def test_three_states_invert_in_dependency_order(tmp_path: Path) -> None:
    """W first, reading E and F before their updates; F reads E after its update: E, then F, then W."""
    inv = _rule(tmp_path, "x_pre = 0.9 * x_pre + s_pre", "x_post = 0.9 * x_post + s_post", "W = W + M * E + 0.5 * F",
                "E = 0.9 * E + lr * x_pre * s_post", "F = 0.8 * F + E * s_pre - 0.1 * x_post")
    assert inv is not None and inv.starts == ["E__0", "F__0", "dW__0"]
    assert inv.log_gain == pytest.approx(-math.log(0.8))
    _round_trip(_parts(tmp_path / "inv.yaml", "p"), inv)
