"""Offscreen rendering of a rollout to GIF and MP4 (skipped where no EGL/OSMesa backend exists)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from snnspec.sim.render import gl_backend, record_rollout

pytestmark = pytest.mark.skipif(
    gl_backend() is None,
    reason="no offscreen OpenGL backend (EGL or OSMesa); install libegl1 libegl-mesa0 libgl1-mesa-dri or libosmesa6",
)


@pytest.mark.parametrize("ext", [".gif", ".mp4"])
def test_record_rollout_writes_frames(tmp_path: Path, ext: str) -> None:
    import imageio.v3 as iio
    import torch

    calls = []

    def policy(obs: torch.Tensor) -> torch.Tensor:
        calls.append(obs.shape)
        return torch.zeros(obs.shape[0], 12)

    out = record_rollout(policy, tmp_path / f"roll{ext}", steps=8, width=160, height=120, frame_skip=1)
    assert out.exists() and out.stat().st_size > 1000
    frames = iio.imread(out)
    assert frames.shape[0] == 9 and frames.shape[1:3] == (120, 160)
    assert len(calls) == 8 and calls[0] == (1, 48)
    # the robot is in the picture: frames are not uniform
    assert np.asarray(frames[0], dtype=np.float64).std() > 5.0


def test_unknown_extension(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="extension"):
        record_rollout(None, tmp_path / "x.avi", steps=1, width=64, height=48)
