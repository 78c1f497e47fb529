"""``snnspec export``: a kept checkpoint of a phase as a policy folder that runs like the phase's final policy."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from snnspec import policy as policy_io

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "sma_quadruped.yaml"
FAST = ["--profile", "smoke", "--phase", "pretrain", "--threads", "1", "--set", "env.nthread=1"]


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snnspec.cli", *args], capture_output=True, text=True,
                          timeout=240, cwd=ROOT)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("export") / "run"
    r = cli("train", str(SPEC), *FAST, "--set", "phases.pretrain.iterations=4", "--run-dir", str(root))
    assert r.returncode == 0, r.stderr
    return root


def test_the_last_checkpoint_exports_to_the_phase_s_policy(run: Path, tmp_path: Path) -> None:
    r = cli("export", str(run / "pretrain" / "ckpt_000004.pt"), "-o", str(tmp_path / "p4"))
    assert r.returncode == 0, r.stderr
    assert "iteration 4" in r.stdout
    a = torch.load(tmp_path / "p4" / "weights.pt", weights_only=True)
    b = torch.load(run / "pretrain" / "policy" / "weights.pt", weights_only=True)
    assert a.keys() == b.keys() and a["drive"] == b["drive"] and a["spec_sha256"] == b["spec_sha256"]
    assert a["net"].keys() == b["net"].keys() and all(torch.equal(a["net"][k], b["net"][k]) for k in a["net"])
    assert torch.equal(a["log_std"], b["log_std"])
    m = policy_io.metrics(tmp_path / "p4")
    assert m["phase"] == "pretrain" and m["iterations"] == 4 and m["exported_from"].endswith("ckpt_000004.pt")
    assert policy_io.privileged_mode(tmp_path / "p4") == policy_io.privileged_mode(run / "pretrain" / "policy")
    pol = policy_io.load(tmp_path / "p4")
    action, _ = pol.act(torch.zeros(2, 48), torch.zeros(2, 4), pol.init_state(2))
    assert action.shape == (2, 12)


def test_an_earlier_checkpoint_exports_beside_it_with_its_own_weights(run: Path, tmp_path: Path) -> None:
    """Two checkpoints at once, default folders (policy_<iteration> beside each); iteration 2 is not the end."""
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    shutil.rmtree(copy / "pretrain" / "policy")  # the spec text comes from the checkpoint itself
    r = cli("export", str(copy / "pretrain" / "ckpt_000002.pt"), str(copy / "pretrain"))
    assert r.returncode == 0, r.stderr
    p2, p4 = copy / "pretrain" / "policy_000002", copy / "pretrain" / "policy_000004"
    assert policy_io.metrics(p2)["iterations"] == 2 and policy_io.metrics(p4)["iterations"] == 4  # checkpoint.pt
    assert (p2 / "policy.yaml").read_text() == (run / "pretrain" / "policy" / "policy.yaml").read_text()
    w2 = torch.load(p2 / "weights.pt", weights_only=True)["net"]
    w4 = torch.load(p4 / "weights.pt", weights_only=True)["net"]
    assert any(not torch.equal(w2[k], w4[k]) for k in w2)
    r = cli("export", str(copy / "pretrain" / "ckpt_000002.pt"))
    assert r.returncode == 2 and "exists and is not empty" in r.stderr and "--force" in r.stderr
    assert cli("export", str(copy / "pretrain" / "ckpt_000002.pt"), "--force").returncode == 0


def test_bad_input_is_named_without_a_traceback(run: Path, tmp_path: Path) -> None:
    lone = tmp_path / "ckpt_000002.pt"
    shutil.copy(run / "pretrain" / "ckpt_000002.pt", lone)
    cases = {
        str(tmp_path / "missing.pt"): "no checkpoint at",
        str(run / "pretrain" / "metrics.csv"): "is not a readable snnspec checkpoint",
        str(lone): "export reads the run directory",
    }
    for path, message in cases.items():
        r = cli("export", path)
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, (path, r.stderr)
    r = cli("export", str(run / "pretrain" / "ckpt_000002.pt"), str(run / "pretrain"), "-o", str(tmp_path / "x"))
    assert r.returncode == 2 and "one policy folder" in r.stderr
