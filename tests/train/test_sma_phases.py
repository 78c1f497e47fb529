"""SMA's phases end to end on the smoke profile: pre-training, phase 1 (A2C through the plastic synapses),
phase 2 (the estimator), the plastic baseline; resume of phase 1; phase 2 reduces the MSE to mu; the deployed
estimator policy reads no privileged input."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from snnspec import policy as policy_io
from snnspec.train import checkpoint as ckpt

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "sma_quadruped.yaml"
FAST = ["--profile", "smoke", "--threads", "1", "--set", "env.nthread=1"]


def train(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snnspec.cli", "train", str(SPEC), *FAST, *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sma") / "run"
    r = train("--run-dir", str(root))  # every enabled phase: pretrain, sma, estimator, plastic
    assert r.returncode == 0, r.stderr
    return root


def test_every_phase_runs_and_leaves_a_policy(run: Path) -> None:
    for phase in ("pretrain", "sma", "estimator", "plastic"):
        done = json.loads((run / phase / "done.json").read_text())
        assert done["iterations"] == 2 if phase != "pretrain" else done["iterations"] == 3, phase
        assert (run / phase / "policy" / "weights.pt").is_file()
    sma = rows(run / "sma" / "metrics.csv")
    assert all(float(r["replay_error"]) < 1e-5 for r in sma)  # the update re-ran the collected window
    assert all(float(r["plastic/dW_norm"]) > 0 for r in sma)  # the synapses moved while the robots walked
    assert all(float(r["grad/plastic"]) > 0 for r in sma)  # mu and the trace rates learn
    pol = policy_io.load(run / "sma" / "policy")
    assert pol.drive.steps_per_input == 4 and pol.drive.reset == "per_input"
    assert "plastic__dW" in pol.carried_state


def test_sma_starts_from_the_pretrained_weights(run: Path) -> None:
    pre = torch.load(run / "pretrain" / "policy" / "weights.pt", weights_only=True)["net"]
    first = ckpt.load(run / "sma" / "ckpt_000002.pt")  # after 2 small steps at actor_lr
    w0 = first["policy"]["net.params.plastic__W"]
    assert torch.allclose(w0, pre["params.h2_h3__W"], atol=1e-3) and not torch.equal(w0, pre["params.h2_h3__W"])


def test_phase_one_resumes_bit_for_bit(run: Path, tmp_path: Path) -> None:
    """A crash after iteration 1 (its resume state kept): the resumed run ends where the uninterrupted one did."""
    start = ["--phase", "sma", "--start-from", str(run / "pretrain" / "policy"), "--set", "phases.sma.checkpoint_every=1"]
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert train(*start, "--run-dir", str(full)).returncode == 0
    shutil.copytree(full, cut)
    (cut / "sma" / "done.json").unlink()
    shutil.copy(cut / "sma" / "ckpt_000001.pt", cut / "sma" / "checkpoint.pt")
    r = train(*start, "--resume", str(cut))
    assert r.returncode == 0, r.stderr
    a = torch.load(full / "sma" / "policy" / "weights.pt", weights_only=True)["net"]
    b = torch.load(cut / "sma" / "policy" / "weights.pt", weights_only=True)["net"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_the_plastic_phase_alone_starts_from_a_policy_folder(run: Path, tmp_path: Path) -> None:
    """``plastic`` names ``start_from: pretrain``: --start-from stands in for that phase, not for the one before
    plastic in the experiment's order (the estimator)."""
    out = tmp_path / "plastic"
    r = train("--phase", "plastic", "--start-from", str(run / "pretrain" / "policy"), "--run-dir", str(out))
    assert r.returncode == 0, r.stderr
    assert "phase 'plastic': 19 tensors from" in r.stderr  # the message wraps before the path
    assert (out / "plastic" / "policy" / "weights.pt").is_file()


def test_the_estimator_phase_reduces_the_mse_to_mu(run: Path, tmp_path: Path) -> None:
    out = tmp_path / "est"
    r = train("--phase", "estimator", "--start-from", str(run / "sma" / "policy"), "--run-dir", str(out),
              "--set", "phases.estimator.iterations=5", "--set", "phases.estimator.epochs=8")
    assert r.returncode == 0, r.stderr
    mse = [float(r["loss/mse_first"]) for r in rows(out / "estimator" / "metrics.csv")]
    assert mse[-1] < 0.7 * mse[0], mse  # measured on each new window before its update


def test_the_estimator_can_estimate_e_for_a_frozen_mu(run: Path, tmp_path: Path) -> None:
    """``target: privileged``: phi regresses e itself (logged per field of e), mu reads phi, mu is phase 1's."""
    out = tmp_path / "est_e"
    r = train("--phase", "estimator", "--start-from", str(run / "sma" / "policy"), "--run-dir", str(out),
              "--set", "phases.estimator.policy=sma_estimator_e.yaml", "--set", "phases.estimator.iterations=5",
              "--set", "phases.estimator.epochs=8")
    assert r.returncode == 0, r.stderr
    logged = rows(out / "estimator" / "metrics.csv")
    mse = [float(x["loss/mse_first"]) for x in logged]
    assert mse[-1] < mse[0], mse
    assert {f"loss/mse_relative/{f}" for f in ("motor_gain", "kp", "kd", "friction")} <= set(logged[0])
    pol, mu_given = policy_io.load(out / "estimator" / "policy"), policy_io.load(run / "sma" / "policy")
    assert pol.net.ir.inputs_read(["action"]) == ["history", "obs"]
    for k, v in mu_given.net.state_dict().items():
        if k.startswith("mods.mu."):
            assert torch.equal(pol.net.state_dict()[k], v), k  # phase 1's mu, frozen
    assert policy_io.privileged_mode(out / "estimator" / "policy") == "raw"


def test_a_policy_reading_e_refuses_an_env_that_defines_e_otherwise(run: Path, tmp_path: Path) -> None:
    """Phase 1's policy read e as (g, Kp, Kd, mu); an estimator phase in 'privileged: effective' would feed
    its mu a different vector: a clear error, exit 2, before any training."""
    r = train("--phase", "estimator", "--start-from", str(run / "sma" / "policy"), "--run-dir", str(tmp_path / "x"),
              "--set", "env.privileged=effective")
    assert r.returncode != 0
    assert "privileged: raw" in r.stderr and "env.privileged" in r.stderr and "Traceback" not in r.stderr


def test_the_deployed_estimator_policy_reads_no_privileged_input(run: Path) -> None:
    pol = policy_io.load(run / "estimator" / "policy")
    assert pol.net.ir.inputs_read(["action"]) == ["history", "obs"]
    assert "privileged" in pol.net.ir.inputs_read(["target"])  # mu, phase 2's regression target, does
    g = torch.Generator().manual_seed(0)
    B = 3
    obs, history = torch.randn(B, 48, generator=g), torch.randn(B, 50, 60, generator=g)
    state = pol.init_state(B)
    with torch.no_grad():
        a, _ = pol.act(obs, torch.rand(B, 4, generator=g), state, history)
        b, _ = pol.act(obs, torch.full((B, 4), float("nan")), state, history)
        c, _ = pol.act(obs, None, state, history)
    assert torch.isfinite(a).all() and torch.equal(a, b) and torch.equal(a, c)


def test_adapt_test_compares_policies_across_a_mid_episode_step(run: Path, tmp_path: Path) -> None:
    out = tmp_path / "adapt"
    r = subprocess.run([sys.executable, "-m", "snnspec.cli", "adapt-test", "--policy", f"non-adaptive={run / 'pretrain' / 'policy'}",
                        "--policy", f"SMA={run / 'sma' / 'policy'}", "--scenario", "kp", "--robots", "2",
                        "--seconds", "10", "--step-at", "5", "--threads", "1", "--frozen", "--blind", "--out", str(out)],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "Kp 20 -> 12.5 at t = 5 s" in r.stdout and "non-adaptive" in r.stdout
    report = json.loads((out / "adapt_test.json").read_text())
    res = {x["contender"]: x for x in report["results"]}
    # --frozen adds the plastic contender with its plasticity off, --blind the one that reads e with e held (only those)
    assert set(res) == {"non-adaptive", "SMA", "SMA, dW=0", "SMA, blind"} and "dW_norm_last_5s" in res["SMA"] and "dW_norm_last_5s" not in res["non-adaptive"]
    assert res["SMA"]["dW_norm_last_5s"] > 0 and res["SMA, dW=0"]["dW_norm_last_5s"] == 0 and res["SMA, dW=0"]["frozen"]
    # the ablation comes with the paired difference to its plastic twin, printed and in the JSON
    assert set(res["SMA, dW=0"]["plasticity_effect"]) >= {"before", "before_se", "last_5s", "last_5s_se"}
    assert "plasticity_effect" not in res["SMA"] and "SMA minus dW=0" in r.stdout and "vx_last_5s_se" in res["SMA"]
    assert res["SMA, blind"]["blind"] and not res["SMA, blind"]["frozen"] and "SMA minus blind" in r.stdout
    assert set(res["SMA, blind"]["information_effect"]) >= {"before", "before_se", "last_5s", "last_5s_se"}
    assert set(res["SMA, dW=0"]["plasticity_effect_tracking"]) >= {"before", "before_se", "last_5s", "last_5s_se"}
    assert res["SMA, blind"]["information_effect"]["before"] == 0.0  # the same robots, told the same until the step
    assert (out / "velocity_kp.png").stat().st_size > 1000 and (out / "plastic_sma_kp.png").stat().st_size > 1000
    bad = subprocess.run([sys.executable, "-m", "snnspec.cli", "adapt-test", "--policy", "x=/nonexistent"],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert bad.returncode == 2 and "not a policy folder" in bad.stderr and "Traceback" not in bad.stderr


def test_distillation_into_a_plastic_student_reaches_mu_through_the_plasticity(run: Path, tmp_path: Path) -> None:
    """The distill phase with SMA's plastic policy as the student (state carried from step to step: re-run step by
    step) and SMA itself as the teacher: mu reaches the action only through dW, and it learns; the weights taken
    from --start-from learn at actor_lr (here ~0), what the phase adds at lr."""
    out = tmp_path / "ds"
    r = train("--phase", "distill", "--start-from", str(run / "pretrain" / "policy"), "--run-dir", str(out),
              "--set", "phases.distill.enabled=true", "--set", "phases.distill.policy=sma.yaml",
              "--set", f"phases.distill.teacher={run / 'sma' / 'policy'}", "--set", "phases.distill.num_envs=8",
              "--set", "phases.distill.steps_per_env=10", "--set", "phases.distill.iterations=2",
              "--set", "phases.distill.beta_iterations=0", "--set", "phases.distill.minibatches=1",
              "--set", "phases.distill.checkpoint_every=1", "--set", "phases.distill.lr=1e-2",
              "--set", "phases.distill.actor_lr=1e-12", "--set", "phases.distill.walk_test.every=0")
    assert r.returncode == 0, r.stderr
    assert all(float(r["plastic/dW_norm"]) > 0 for r in rows(out / "distill" / "metrics.csv"))
    first = ckpt.load(out / "distill" / "ckpt_000001.pt")["policy"]
    last = {f"net.{k}": v for k, v in torch.load(out / "distill" / "policy" / "weights.pt", weights_only=True)["net"].items()}
    mu = [k for k in first if k.startswith("net.mods.mu.")]
    assert mu and any(not torch.equal(first[k], last[k]) for k in mu)  # mu learns: its gradient came through dW
    pre = torch.load(run / "pretrain" / "policy" / "weights.pt", weights_only=True)["net"]
    assert torch.allclose(last["net.params.plastic__W"], pre["params.h2_h3__W"], atol=1e-6)  # W0 at actor_lr
