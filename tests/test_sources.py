"""Inputs a spec drives itself: Poisson spikes, constant and step currents (``inputs.NAME.source``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import snnspec
from snnspec.errors import SpecError
from snnspec.ir.build import build_ir

SPEC = """snnspec: 1
name: driven
include: [lib/neurons]
constants: {r: 15.0}
network:
  dt: DT
  inputs:
    noise: {size: 400, source: {poisson: {rate: r, seed: 7}}}
    drive: {size: 3, source: {step: {value: 0.8, start: 20, stop: 60}}}
  populations:
    a: {model: lif, size: 10}
  readouts: {y: {model: li, size: 3}}
  projections:
    - {from: noise, to: a, weight: {dist: uniform, low: 0.0, high: 0.2}}
    - {from: drive, to: a, weight: {dist: constant, value: 1.0}}
    - {from: a, to: y}
  outputs: {y: y}
"""


def spec(tmp_path: Path, dt: float = 1.0, text: str = SPEC) -> Path:
    p = tmp_path / "driven.yaml"
    p.write_text(text.replace("DT", repr(dt)))
    return p


def load(path: Path, backend: str):  # noqa: ANN201
    if backend == "torch":
        import torch

        return snnspec.load(path, backend="torch", dtype=torch.float64)
    return snnspec.load(path, backend="fixed", mode="float")


def as_np(x) -> np.ndarray:  # noqa: ANN001
    return x.detach().numpy() if hasattr(x, "detach") else np.asarray(x)


def test_poisson_rate_is_within_statistical_bounds() -> None:
    from snnspec import sources

    src = {"kind": "poisson", "p": [15.0 * 0.5 / 1000], "shared": False, "seed": 3}
    t = np.arange(1, 4001)[:, None] + np.zeros((1, 2), dtype=np.int64)
    s = sources.draw("noise", src, 500, t)  # 4,000 steps of 0.5 ms = 2 s, 2 rows x 500 inputs
    n = s.size
    p = 15.0 * 0.5 / 1000
    assert set(np.unique(s)) <= {0.0, 1.0}
    assert abs(s.mean() - p) < 4 * np.sqrt(p * (1 - p) / n)  # 4 sigma
    rate_hz = s.sum(axis=0).mean() / 2.0
    assert 14.0 < rate_hz < 16.0
    # independent inputs and rows: the correlation of two trains is ~0
    assert abs(np.corrcoef(s[:, 0, 0], s[:, 0, 1])[0, 1]) < 0.05
    assert abs(np.corrcoef(s[:, 0, 0], s[:, 1, 0])[0, 1]) < 0.05
    shared = sources.draw("noise", {**src, "shared": True}, 5, t)
    assert (shared == shared[:, :, :1]).all() and shared.sum() > 0
    per_input = sources.draw("noise", {**src, "p": [0.0, 0.5]}, 2, t)
    assert per_input[:, :, 0].sum() == 0 and 0.45 < per_input[:, :, 1].mean() < 0.55


@pytest.mark.parametrize("backend", ["torch", "fixed"])
def test_a_spec_runs_from_its_sources_alone_reproducibly(tmp_path: Path, backend: str) -> None:
    m = load(spec(tmp_path), backend)
    out1, st1 = m.run({}, m.init_state(2), steps=80)
    out2, _ = m.run({}, m.init_state(2), steps=80)
    np.testing.assert_array_equal(as_np(out1["y"]), as_np(out2["y"]))  # seeded
    # cut into windows, the same run (the draws follow each row's step counter)
    st = m.init_state(2)
    parts = []
    for n in (30, 50):
        o, st = m.run({}, st, steps=n)
        parts.append(as_np(o["y"]))
    np.testing.assert_allclose(np.concatenate(parts), as_np(out1["y"]), rtol=0, atol=1e-12)
    assert np.abs(as_np(out1["y"])).max() > 0


def test_both_backends_draw_the_same_inputs(tmp_path: Path) -> None:
    a, b = load(spec(tmp_path), "torch"), load(spec(tmp_path), "fixed")
    ya, _ = a.run({}, a.init_state(3), steps=60)
    yb, _ = b.run({}, b.init_state(3), steps=60)
    np.testing.assert_allclose(as_np(ya["y"]), yb["y"], rtol=0, atol=1e-9)


def test_a_given_input_replaces_its_source(tmp_path: Path) -> None:
    import torch

    m = load(spec(tmp_path), "torch")
    zeros = torch.zeros(40, 1, 400, dtype=torch.float64)
    quiet, _ = m.run({"noise": zeros}, m.init_state(1))
    driven, _ = m.run({}, m.init_state(1), steps=40)
    assert not torch.equal(quiet["y"], driven["y"])
    o, st = m.step({}, m.init_state(1))  # one step, everything drawn
    assert o["y"].shape == (1, 3) and int(st["t"][0]) == 1


def test_step_current_switches_on_and_off_in_ms(tmp_path: Path) -> None:
    from snnspec import sources

    src = build_ir(str(spec(tmp_path, dt=0.5))).graph.nodes["drive"]["ir"].source
    t = np.arange(1, 201)[:, None]
    x = sources.draw("drive", src, 3, t)[:, 0, 0]
    ms = np.arange(1, 201) * 0.5
    np.testing.assert_array_equal(x, np.where((ms >= 20) & (ms < 60), 0.8, 0.0))


def test_source_errors_are_located(tmp_path: Path) -> None:
    def err(text: str) -> str:
        with pytest.raises(SpecError) as exc:
            build_ir(str(spec(tmp_path, text=text)))
        return str(exc.value)

    msg = err(SPEC.replace("rate: r,", "rate: 2000,"))
    assert "network.inputs.noise.source.poisson.rate: a rate of 2000 Hz at dt = 1 ms is not a spike probability per step" in msg, msg
    msg = err(SPEC.replace("source: {poisson: {rate: r, seed: 7}}", "source: {poisson: {rate: r}, constant: {value: 1}}"))
    assert "a source is exactly one of poisson, constant, step; got poisson, constant" in msg, msg
    msg = err(SPEC.replace("rate: r,", "rate: [1, 2],"))
    assert "2 rates for an input of size 400" in msg, msg
    msg = err(SPEC.replace("start: 20, stop: 60", "start: 60, stop: 20"))
    assert "network.inputs.drive.source.step.stop: stop (20 ms) must come after start (60 ms)" in msg, msg
    msg = err(SPEC.replace("rate: r,", "rate: rr,"))
    assert "unknown symbol 'rr' in a constant expression (did you mean 'r'?)" in msg, msg


def test_snnspec_run_writes_spikes_outputs_and_states(tmp_path: Path) -> None:
    import subprocess
    import sys

    p = spec(tmp_path)
    cli = [sys.executable, "-m", "snnspec.cli"]
    r = subprocess.run([*cli, "run", str(p), "--steps", "120", "-o", str(tmp_path / "out"), "-s", "a.v", "--batch", "2"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "a: 10 neurons" in r.stdout and "run.npz" in r.stdout
    rec = np.load(tmp_path / "out" / "run.npz")
    assert rec["spikes.a"].shape == (120, 2, 10) and set(np.unique(rec["spikes.a"])) <= {0.0, 1.0}
    assert rec["state.a.v"].shape == (120, 2, 10) and rec["out.y"].shape == (120, 2, 3)
    np.testing.assert_allclose(rec["t_ms"], np.arange(1, 121) * 1.0)
    # the same run without states goes in windows: the same spikes
    r = subprocess.run([*cli, "run", str(p), "--steps", "120", "-o", str(tmp_path / "fast"), "--batch", "2"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    np.testing.assert_array_equal(np.load(tmp_path / "fast" / "run.npz")["spikes.a"], rec["spikes.a"])
    bad = subprocess.run([*cli, "run", "specs/sma.yaml", "-n", "3", "-o", str(tmp_path / "x")], capture_output=True,
                         text=True, timeout=120, cwd=Path(__file__).resolve().parents[1])
    assert bad.returncode == 2 and "inputs 'obs', 'privileged' have no source" in bad.stderr
    assert "Traceback" not in bad.stderr
