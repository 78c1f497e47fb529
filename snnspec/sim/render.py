"""Offscreen rendering of a rollout to MP4 (imageio-ffmpeg) or GIF, with MuJoCo's renderer on EGL or OSMesa.

The GL backend: ``MUJOCO_GL`` if it names egl or osmesa, else the first of egl, osmesa that can create a
context (each probed once in a subprocess, so a failed probe cannot poison this process's PyOpenGL).
``gl_backend()`` returns ``None`` when neither works; Debian packages: libegl1 libegl-mesa0 libgl1-mesa-dri
(EGL on Mesa's software rasteriser) or libosmesa6 (see .ci/apt-packages.txt).
"""

from __future__ import annotations

import functools
import importlib
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from snnspec.sim.config import EnvConfig

_PROBE = (
    "import mujoco, importlib; m = importlib.import_module('mujoco.' + {name!r}); "
    "c = m.GLContext(16, 16); c.make_current(); c.free()"
)


def _probe(name: str) -> bool:
    env = dict(os.environ, MUJOCO_GL=name, PYOPENGL_PLATFORM=name)
    try:
        r = subprocess.run(
            [sys.executable, "-c", _PROBE.format(name=name)], env=env, capture_output=True, timeout=60
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


@functools.lru_cache(maxsize=1)
def gl_backend() -> str | None:
    """The offscreen GL backend to use ("egl" or "osmesa"), or None if neither works here."""
    wanted = os.environ.get("MUJOCO_GL", "").lower().strip()
    candidates = [wanted] if wanted in ("egl", "osmesa") else ["egl", "osmesa"]
    current = os.environ.get("PYOPENGL_PLATFORM", "").lower()
    for name in candidates:
        if current and current != name and "OpenGL" in sys.modules:
            continue  # PyOpenGL is already bound to another platform in this process
        if _probe(name):
            return name
    return None


class OffscreenRenderer:
    """Renders MjData frames from a named camera into RGB arrays (H, W, 3) uint8."""

    def __init__(self, model: Any, width: int = 640, height: int = 480) -> None:
        import mujoco

        backend = gl_backend()
        if backend is None:
            raise RuntimeError(
                "no offscreen OpenGL backend: install EGL (libegl1 libegl-mesa0 libgl1-mesa-dri) or libosmesa6"
            )
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
        gl = importlib.import_module(f"mujoco.{backend}")
        width = min(width, model.vis.global_.offwidth)
        height = min(height, model.vis.global_.offheight)
        self.width, self.height = width, height
        self._ctx = gl.GLContext(width, height)
        self._ctx.make_current()
        self._model = model
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._option = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)

    def render(self, data: Any, camera: str = "track") -> np.ndarray:
        import mujoco

        self._ctx.make_current()
        cam = self._camera
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = self._model.camera(camera).id
        mujoco.mjv_updateScene(
            self._model, data, self._option, self._pert, cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        mujoco.mjr_render(self._rect, self._scene, self._con)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return np.flipud(self._rgb).copy()

    def close(self) -> None:
        if self._ctx is not None:
            self._con.free()
            self._ctx.free()
            self._ctx = None


def write_video(frames: list[np.ndarray], path: str | Path, fps: float) -> Path:
    """Write RGB frames to ``path``; the extension picks the format (.mp4 via ffmpeg, .gif)."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ext = path.suffix.lower()
    if ext == ".gif":
        imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    elif ext in (".mp4", ".m4v", ".mov"):
        with imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=8, quality=7) as w:
            for f in frames:
                w.append_data(f)
    else:
        raise ValueError(f"unsupported video extension {ext!r}: use .mp4 or .gif")
    return path


def record_rollout(
    policy: Callable[[Any], Any] | None,
    path: str | Path,
    *,
    steps: int = 250,
    cfg: EnvConfig | None = None,
    seed: int = 0,
    num_envs: int = 1,
    width: int = 640,
    height: int = 480,
    frame_skip: int | None = None,
    camera: str = "track",
) -> Path:
    """Roll ``policy`` (obs tensor (N, 48) -> action tensor (N, 12); None = zero actions) for ``steps`` control
    steps and write robot 0's frames to ``path`` (.mp4 or .gif). GIFs keep every 2nd frame by default."""
    import mujoco
    import torch

    from snnspec.sim.env import QuadrupedEnv
    from snnspec.sim.robot import STATE_SPEC

    env = QuadrupedEnv(num_envs, cfg, seed=seed)
    sim = env.sim
    skip = frame_skip if frame_skip is not None else (2 if str(path).lower().endswith(".gif") else 1)
    renderer = OffscreenRenderer(sim.base_model, width, height)
    data = mujoco.MjData(sim.base_model)
    frames: list[np.ndarray] = []

    def snap() -> None:
        mujoco.mj_setState(sim.base_model, data, sim.state[0], STATE_SPEC)
        mujoco.mj_forward(sim.base_model, data)
        frames.append(renderer.render(data, camera))

    try:
        obs, _ = env.reset()
        snap()
        with torch.no_grad():
            for t in range(steps):
                act = torch.zeros(num_envs, env.action_dim) if policy is None else policy(obs)
                obs, _, _, _, _, _ = env.step(act)
                if (t + 1) % skip == 0:
                    snap()
    finally:
        renderer.close()
        env.close()
    return write_video(frames, path, fps=1.0 / (sim.dt * skip))
