"""The fixed backend says when quantisation kills or bends a rule: increments that round to zero, decays that
round to 1, time constants moved by more than 1 % (``backends/fixed/quant_check.py``)."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import snnspec
from snnspec.backends.fixed.contract import QuantisationWarning
from snnspec.backends.fixed.quant_check import interval, quantised_constant, split_linear, warnings_of
from snnspec.expr.parse import parse_expr
from snnspec.ir.build import build_ir

SPEC = """snnspec: 1
name: qwarn
include: [lib/neurons]
rules:
  tiny:
    parameters: {alpha_x: ALPHA, lr: 0.05}
    state: {x: {scope: pre}}
    update:
      - x = alpha_x * x + INC * s_pre
      - W += lr * x * s_post
network:
  inputs: {u: {size: 4}}
  populations: {a: {model: lif, size: 4}, b: {model: lif, size: 3}}
  readouts: {y: {model: li, size: 1}}
  projections:
    - {from: u, to: a, weight: {dist: uniform, low: 0.5, high: 1.0}}
    - {name: p, from: a, to: b, rule: tiny, weight: {dist: uniform, low: 0.3, high: 0.8}}
    - {from: b, to: y}
  outputs: {y: y}
PROFILE"""


def spec(tmp_path: Path, inc: str = "1.0", alpha: str = "exp(-1/10)", profile: str = "") -> Path:
    p = tmp_path / "qwarn.yaml"
    p.write_text(SPEC.replace("INC", inc).replace("ALPHA", alpha).replace("PROFILE", profile))
    return p


def test_helpers() -> None:
    assert interval(parse_expr("lr * x * s_post"), {"lr": (0.1, 0.1), "x": (-2.0, 3.0), "s_post": (0.0, 1.0)}) == (-0.2, 0.30000000000000004)
    coefs, rest = split_linear(parse_expr("g * E + lr * x - 2 * y"), "E")
    assert [str(c) for c in coefs] == ["g"] and len(rest) == 2
    assert split_linear(parse_expr("E * E"), "E") is None
    assert quantised_constant(0.99501248, 12) == 4076 / 4096


def test_a_trace_increment_that_rounds_to_zero_is_reported_and_really_vanishes(tmp_path: Path) -> None:
    """1e-4 per spike into the default trace format (8 fraction bits, step 0.0039): the warning names the
    equation, the bound and the format — and in fixed point the trace, hence W, indeed never moves."""
    p = spec(tmp_path, inc="1.0e-4")
    msgs = warnings_of(build_ir(str(p)))
    assert any("'x = alpha_x * x + 1.0e-4 * s_pre' changes 'x' by at most 0.0001" in m and "'p.x' (2^-8" in m for m in msgs), msgs
    with pytest.warns(QuantisationWarning, match="rounds to zero"):
        fx = snnspec.load(p, backend="fixed")
    x = (np.random.default_rng(0).random((60, 2, 4)) < 0.5).astype(np.float64) * 2.0
    _, st = fx.run({"u": x}, fx.init_state(2))
    assert np.all(st["p__x"] == 0) and np.all(st["p__dW"] == 0)
    floats = fx.float_state(st)  # the integers back as the values they stand for
    assert floats["p__x"].dtype == np.float64 and np.all(floats["p__x"] == 0) and floats["t"][0] == 60
    fl = snnspec.load(p, backend="fixed", mode="float")  # the float reference does learn
    _, ref = fl.run({"u": x}, fl.init_state(2))
    assert np.abs(ref["p__dW"]).max() > 0
    assert np.abs(floats["a__v"] - ref["a__v"]).max() < 0.05 * np.abs(ref["a__v"]).max()  # same membranes
    # more fraction bits in the profile: no warning, and the trace moves
    ok = spec(tmp_path, inc="1.0e-4", profile="quantization:\n  variables:\n    p.x: {bits: 24, frac: 20}\n")
    assert not [m for m in warnings_of(build_ir(str(ok))) if "rounds to zero" in m]


def test_decays_that_round_to_one_or_move_a_time_constant(tmp_path: Path) -> None:
    msgs = warnings_of(build_ir(str(spec(tmp_path, alpha="exp(-1/20000)"))))
    assert any("the decay 0.99995 of 'x'" in m and "is 1 as a 12-bit constant: 'x' never decays" in m for m in msgs), msgs
    msgs = warnings_of(build_ir(str(spec(tmp_path, alpha="exp(-1/300)"))))
    assert any("time constant moves from 300 to" in m for m in msgs), msgs
    assert not warnings_of(build_ir(str(spec(tmp_path))))  # exp(-1/10), increment 1: nothing to say


def test_compile_prints_the_warnings(tmp_path: Path) -> None:
    p = spec(tmp_path, inc="1.0e-4")
    r = subprocess.run([sys.executable, "-m", "snnspec.cli", "compile", str(p), "-b", "fixed", "-o", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "warning (fixed): projection 'p' (rule 'tiny'): 'x = alpha_x * x + 1.0e-4 * s_pre' changes 'x'" in r.stderr
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        snnspec.load(spec(tmp_path), backend="fixed")  # a sound spec loads silently
