"""The adaptive recipe (specs/sma_adaptive.yaml) end to end on its smoke profile: the blind pre-training, the
expert, SMA phase 1 as a distillation of the expert (a teacher given by phase name), phase 2 estimating e for
the frozen mu; the effective e throughout."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from snnspec import policy as policy_io

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "sma_adaptive.yaml"
FAST = ["--profile", "smoke", "--threads", "1", "--set", "env.nthread=1"]
PHASES = ("distill", "pretrain", "expert", "sma", "estimator")


def train(*args: str, spec: Path = SPEC) -> subprocess.CompletedProcess:
    # a narrow console: a message that names a long path must not be wrapped (CI's clone sits deeper than ours)
    env = {**os.environ, "COLUMNS": "40"}
    return subprocess.run([sys.executable, "-m", "snnspec.cli", "train", str(spec), *FAST, *args],
                          capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("adaptive") / "run"
    r = train("--run-dir", str(root))
    assert r.returncode == 0, r.stderr
    return root


def test_every_phase_leaves_a_policy_trained_with_the_effective_e(run: Path) -> None:
    for phase in PHASES:
        folder = run / phase / "policy"
        assert (folder / "weights.pt").is_file(), phase
        assert policy_io.privileged_mode(folder) == "effective", phase
    assert "privileged" in policy_io.load(run / "expert" / "policy").net.ir.inputs_read(["action"])


def test_phase_two_estimates_e_for_the_frozen_mu_and_deploys_without_it(run: Path) -> None:
    sma, est = policy_io.load(run / "sma" / "policy"), policy_io.load(run / "estimator" / "policy")
    assert est.net.ir.inputs_read(["action"]) == ["history", "obs"]
    mu = {k: v for k, v in sma.net.state_dict().items() if k.startswith("mods.mu.")}
    assert mu and all(torch.equal(est.net.state_dict()[k], v) for k, v in mu.items())
    h = torch.randn(3, 50, 60, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():  # a module over a module: mu evaluated on phi's estimate
        e_hat = est.module("phi", {"history": h})
        assert e_hat.shape == (3, 4)
        assert torch.allclose(est.module("mu", {"history": h}), sma.module("mu", {"privileged": e_hat}))
    header = (run / "estimator" / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "loss/mse_relative/kp" in header


def test_a_teacher_phase_must_have_run(tmp_path: Path) -> None:
    """``--phase sma`` alone in a new run directory: the expert it distils is not there -- a clear error."""
    r = train("--phase", "sma", "--start-from", str(ROOT / "policies" / "sma_nonplastic_cpu"),
              "--run-dir", str(tmp_path / "x"))
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "distils phase 'expert'" in r.stderr and "phases.sma.teacher=PATH" in r.stderr


def test_a_teacher_phase_after_the_student_is_a_located_error(tmp_path: Path) -> None:
    shutil.copytree(ROOT / "specs", tmp_path / "specs")
    spec = tmp_path / "specs" / "sma_adaptive.yaml"
    text = spec.read_text()
    spec.write_text(text.replace("    teacher: expert\n", "    teacher: estimator\n"))
    r = train("--run-dir", str(tmp_path / "x"), spec=spec)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if s == "    teacher: expert")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert f"sma_adaptive.yaml:{line}" in r.stderr and "must be a phase before 'sma'" in r.stderr


def test_a_blind_estimator_run_holds_phi_s_window(run: Path) -> None:
    """adapt-test's ``blind`` for a phi-driven policy: phi's history is held at the step, so its estimate and mu's
    modulators stop moving while the robot and the policy's observation go on (the smoke policy's dW is too
    small to flip a spike in half a second, so the velocities are not compared)."""
    from snnspec.train import adapt_test as at

    pol = policy_io.load(run / "estimator" / "policy")
    kw = dict(robots=2, seconds=5.5, step_at=5.0, seed=5, privileged="effective")
    told, blind = at.run(pol, "x", "motor_gain", **kw), at.run(pol, "x", "motor_gain", blind=True, **kw)
    k = int(round(5.0 / told.dt))
    assert np.array_equal(told.vx[:k], blind.vx[:k]) and np.array_equal(told.modulators[:k], blind.modulators[:k])
    assert np.allclose(blind.modulators[k:], blind.modulators[k]) and not np.allclose(told.modulators[k + 1:], told.modulators[k])


def test_the_default_recipe_starts_from_the_committed_blind_base(tmp_path: Path) -> None:
    """The cpu profile skips the base phases and starts expert and sma from policies/sma_blind_nonplastic_cpu
    (a spec-level ``start_from`` folder); run here as the smoke expert phase with that start."""
    from snnspec.train.experiment import load_experiment

    exp = load_experiment(SPEC)
    b0 = ROOT / "policies" / "sma_blind_nonplastic_cpu"
    assert [p.name for p in exp.phases if p.settings.enabled] == ["expert", "sma", "estimator"]
    assert exp.phase("expert").start_policy == b0 and exp.phase("sma").start_policy == b0
    r = train("--phase", "expert", "--set", "phases.expert.start_from=../policies/sma_blind_nonplastic_cpu",
              "--run-dir", str(tmp_path / "x"))
    assert r.returncode == 0, r.stderr
    assert f"tensors from {b0}" in r.stdout + r.stderr
    assert (tmp_path / "x" / "expert" / "policy" / "weights.pt").is_file()
