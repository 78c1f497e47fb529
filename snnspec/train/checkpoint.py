"""Checkpoints written so that a crash, a SIGKILL or a full disk never leaves a half-written one behind.

``save`` writes to a temporary file in the same folder, fsyncs it and renames it over the target (atomic on
POSIX), so a reader sees the old checkpoint or the new one, never a mixture. ``load`` names what is wrong with
a file instead of raising the unpickler's error.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

FORMAT = 1


class CheckpointError(Exception):
    """A checkpoint cannot be written or read; the message says which file and why."""


def save(obj: dict[str, Any], path: Path) -> None:
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save({"format": FORMAT, **obj}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise CheckpointError(f"cannot write the checkpoint {path}: {exc.strerror or exc}") from None
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def load(path: Path) -> dict[str, Any]:
    import torch

    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # a truncated or foreign file
        raise CheckpointError(f"{path} is not a readable snnspec checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not an snnspec training checkpoint (format {FORMAT})")
    return obj
