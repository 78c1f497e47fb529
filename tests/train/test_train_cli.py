"""``snnspec train`` end to end on the smoke profile: the run directory, resume after SIGKILL (bit for bit),
the NaN guard, and the bad-input cases (exit codes and messages, no traceback)."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "sma_quadruped.yaml"
FAST = ["--profile", "smoke", "--phase", "pretrain", "--threads", "1", "--set", "env.nthread=1"]
TIMING = ("time/", "wall_s", "env_steps_per_s")


def train(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snnspec.cli", "train", str(SPEC), *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if not k.startswith(TIMING)} for r in csv.DictReader(f)]


def weights(run: Path) -> dict[str, torch.Tensor]:
    return torch.load(run / "pretrain" / "policy" / "weights.pt", weights_only=True)["net"]


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("smoke") / "run"
    r = train(*FAST, "--set", "phases.pretrain.iterations=6", "--run-dir", str(run))
    assert r.returncode == 0, r.stderr
    return run


def test_smoke_profile_writes_a_run_directory(smoke_run: Path) -> None:
    phase = smoke_run / "pretrain"
    assert (smoke_run / "experiment.yaml").is_file() and (smoke_run / "run.json").is_file()
    assert "iterations: 6" in (smoke_run / "experiment.yaml").read_text()  # the --set value, resolved
    for name in ("checkpoint.pt", "ckpt_000002.pt", "ckpt_000006.pt", "metrics.csv", "done.json",
                 "policy/policy.yaml", "policy/weights.pt", "policy/metrics.json"):
        assert (phase / name).is_file(), name
    assert list((phase / "tensorboard").glob("events.out.tfevents.*"))
    table = rows(phase / "metrics.csv")
    assert [r["iteration"] for r in table] == ["1", "2", "3", "4", "5", "6"]
    for column in ("return_mean", "reward/tracking_lin_vel", "loss/policy", "loss/value", "entropy", "approx_kl",
                   "lr", "rate/h1", "rate/h3"):
        assert table[-1][column] != "", column
    assert table[2]["walk/vx"] != "" and table[1]["walk/vx"] == ""  # walk test every 3 iterations
    assert float(table[1]["lr"]) == pytest.approx(1e-3 * 0.999)  # the paper's decay: the lr of iteration 2's update


def test_the_trained_policy_loads_in_one_call(smoke_run: Path) -> None:
    from snnspec import policy as policy_io

    pol = policy_io.load(smoke_run / "pretrain" / "policy")
    state = pol.init_state(3)
    action, state = pol.act(torch.zeros(3, 48), torch.zeros(3, 4), state)
    assert action.shape == (3, 12)
    assert policy_io.metrics(smoke_run / "pretrain" / "policy")["iterations"] == 6


def test_resume_after_sigkill_continues_bit_for_bit(smoke_run: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "snnspec.cli", "train", str(SPEC), *FAST, "--set", "phases.pretrain.iterations=6",
           "--run-dir", str(run)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    metrics = run / "pretrain" / "metrics.csv"
    deadline = time.time() + 180
    while time.time() < deadline and proc.poll() is None:
        if metrics.is_file() and len(metrics.read_text().splitlines()) >= 4:  # header + 3 iterations
            break
        time.sleep(0.05)
    time.sleep(0.3)  # into the next iteration
    assert proc.poll() is None, "the run finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (run / "pretrain" / "done.json").exists()
    r = train(*FAST, "--set", "phases.pretrain.iterations=6", "--resume", str(run))
    assert r.returncode == 0, r.stderr
    assert "resumed at iteration" in r.stdout + r.stderr
    a, b = weights(smoke_run), weights(run)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert rows(run / "pretrain" / "metrics.csv") == rows(smoke_run / "pretrain" / "metrics.csv")


def test_resume_refuses_another_experiment_and_bad_directories(smoke_run: Path, tmp_path: Path) -> None:
    r = train(*FAST, "--set", "phases.pretrain.iterations=7", "--resume", str(smoke_run))
    assert r.returncode == 2 and "made from another experiment" in r.stderr and "Traceback" not in r.stderr
    r = train(*FAST, "--resume", str(tmp_path / "nowhere"))
    assert r.returncode == 2 and "no such run directory" in r.stderr
    r = train(*FAST, "--run-dir", str(smoke_run))
    assert r.returncode == 2 and "exists and is not empty" in r.stderr
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "run.json").write_text("{")
    r = train(*FAST, "--resume", str(broken))
    assert r.returncode == 2 and "run.json is unreadable" in r.stderr


def test_a_corrupt_checkpoint_is_named(tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert train(*FAST, "--set", "phases.pretrain.iterations=1", "--run-dir", str(run)).returncode == 0
    (run / "pretrain" / "done.json").unlink()
    (run / "pretrain" / "checkpoint.pt").write_bytes(b"not a checkpoint")
    r = train(*FAST, "--set", "phases.pretrain.iterations=1", "--resume", str(run))
    assert r.returncode == 2 and "not a readable snnspec checkpoint" in r.stderr and "Traceback" not in r.stderr


def test_nan_guard_stops_with_the_phase_iteration_and_tensor(tmp_path: Path) -> None:
    run = tmp_path / "run"
    r = train(*FAST, "--set", "phases.pretrain.lr=1e30", "--set", "phases.pretrain.lr_schedule=fixed",
              "--set", "phases.pretrain.policy=mlp_policy.yaml", "--run-dir", str(run))
    assert r.returncode == 3, r.stderr
    assert "phase 'pretrain', iteration" in r.stderr and "is not finite" in r.stderr and "Traceback" not in r.stderr
    assert "Last good checkpoint" in r.stderr


def test_bad_set_values_are_located(tmp_path: Path) -> None:
    r = train(*FAST, "--set", "phases.pretrain.lrr=1", "--run-dir", str(tmp_path / "x"))
    assert r.returncode == 2
    assert "--set phases.pretrain.lrr=1: phases.pretrain.lrr: unknown field 'lrr' (did you mean 'lr'?)" in r.stderr
    r = train("--profile", "smok", "--run-dir", str(tmp_path / "x"))
    assert r.returncode == 2 and "did you mean 'smoke'" in r.stderr
    r = train("--profile", "smoke", "--phase", "sma", "--start-from", str(tmp_path / "nothing"), "--run-dir", str(tmp_path / "x"))
    assert r.returncode == 2 and "not a policy folder" in r.stderr
    r = train("--profile", "smoke", "--set", "phases.plastic.start_from=pretrian", "--run-dir", str(tmp_path / "x"))
    assert r.returncode == 2 and "phases.plastic.start_from: no phase 'pretrian' to start from (did you mean 'pretrain'?)" in r.stderr
    assert not (tmp_path / "x").exists()


def test_the_mlp_actor_trains_through_the_same_trainer(tmp_path: Path) -> None:
    run = tmp_path / "run"
    r = train(*FAST, "--set", "phases.pretrain.policy=mlp_policy.yaml", "--set", "phases.pretrain.iterations=2",
              "--run-dir", str(run))
    assert r.returncode == 0, r.stderr
    table = rows(run / "pretrain" / "metrics.csv")
    assert len(table) == 2 and "rate/h1" not in table[0]
