"""Checkpoints: atomic writes (a failed write keeps the previous file, leaves no temporary) and named errors."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest
import torch

from snnspec.train import checkpoint as ckpt


def test_a_full_disk_keeps_the_last_good_checkpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "checkpoint.pt"
    ckpt.save({"iteration": 1, "w": torch.ones(3)}, path)

    def full(obj, f, *a, **k):  # torch.save into a full disk: some bytes, then ENOSPC
        f.write(b"partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", full)
    with pytest.raises(ckpt.CheckpointError, match="No space left on device"):
        ckpt.save({"iteration": 2}, path)
    monkeypatch.undo()
    assert ckpt.load(path)["iteration"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]  # no temporary left behind


def test_unreadable_and_foreign_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(ckpt.CheckpointError, match="no checkpoint at"):
        ckpt.load(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00garbage")
    with pytest.raises(ckpt.CheckpointError, match="not a readable snnspec checkpoint"):
        ckpt.load(bad)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(ckpt.CheckpointError, match="not an snnspec training checkpoint"):
        ckpt.load(foreign)
