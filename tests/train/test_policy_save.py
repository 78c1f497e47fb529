"""A policy folder holds the spec its weights were trained from: the text the run read at its start, not the file
as it is when the run ends (an edit of the spec during a long run must not reach the saved policy)."""

from __future__ import annotations

import shutil
from pathlib import Path

import torch

import snnspec
from snnspec import policy as policy_io
from snnspec.train.actor_critic import ActorCritic

SPECS = Path(__file__).resolve().parents[2] / "specs"


def test_the_saved_spec_is_the_text_read_at_the_start(tmp_path: Path) -> None:
    spec = tmp_path / "specs" / "sma_nonplastic.yaml"
    shutil.copytree(SPECS, tmp_path / "specs")
    text = spec.read_text(encoding="utf-8")
    policy = ActorCritic(snnspec.load(spec, backend="torch", seed=1), 12, init_std=0.5)
    spec.write_text(text.replace("size: 512", "size: 256"), encoding="utf-8")  # edited while the run goes on
    policy_io.save(tmp_path / "policy", policy, spec, {"iterations": 1}, text=text)
    assert (tmp_path / "policy" / "policy.yaml").read_text(encoding="utf-8") == text
    loaded = policy_io.load(tmp_path / "policy")  # the weights fit the saved spec
    for k, v in policy.net.state_dict().items():
        torch.testing.assert_close(loaded.net.state_dict()[k], v)



def test_the_privileged_mode_a_policy_was_trained_with(tmp_path: Path) -> None:
    """metrics.json says it; older folders fall back to the run's resolved experiment.yaml; else raw."""
    policy = ActorCritic(snnspec.load(SPECS / "sma_nonplastic.yaml", backend="torch", seed=1), 12, init_std=0.5)
    new = tmp_path / "new"
    policy_io.save(new, policy, SPECS / "sma_nonplastic.yaml", {"phase": "sma", "env": {"privileged": "effective"}})
    assert policy_io.privileged_mode(new) == "effective"
    assert policy_io.privileged_mismatch(new, "raw") is None  # its actor does not read e
    old = tmp_path / "run" / "sma" / "policy"
    policy_io.save(old, policy, SPECS / "sma_nonplastic.yaml", {"phase": "sma"})
    assert policy_io.privileged_mode(old) == "raw"
    (tmp_path / "run" / "experiment.yaml").write_text(
        "# resolved\nenv: {privileged: raw}\nphases:\n  sma: {env: {privileged: effective}}\n  other: {}\n")
    assert policy_io.privileged_mode(old) == "effective"
    reads_e = ActorCritic(snnspec.load(SPECS / "sma.yaml", backend="torch", seed=1), 12, init_std=0.5)
    policy_io.save(old, reads_e, SPECS / "sma.yaml", {"phase": "other"})
    assert policy_io.privileged_mode(old) == "raw"
    assert "privileged: raw" in (policy_io.privileged_mismatch(old, "effective") or "")
    policy_io.save(old, reads_e, SPECS / "sma.yaml", {"phase": {"name": "sma", "what": "hand-written"}})
    assert policy_io.privileged_mode(old) == "raw"  # a metrics.json written by hand: no phase name to look up
