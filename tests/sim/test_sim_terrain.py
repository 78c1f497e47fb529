"""Perlin fractal terrain: determinism, presets, the heightfield in MuJoCo, robots spawned on it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from snnspec.sim.config import EnvConfig
from snnspec.sim.engine import QuadrupedSim
from snnspec.sim.robot import load_model
from snnspec.sim.terrain import TERRAIN_PRESETS, fractal_noise, generate_heightfield, perlin2d


def test_generation_is_deterministic() -> None:
    kw = dict(size=6.0, vertical_scale=0.35, horizontal_scale=0.08)
    a = generate_heightfield(seed=3, **kw).heights
    b = generate_heightfield(seed=3, **kw).heights
    c = generate_heightfield(seed=4, **kw).heights
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == (76, 76)


def test_perlin_properties() -> None:
    rng = np.random.default_rng(0)
    n = perlin2d(41, 41, 0.25, rng)
    # gradient noise vanishes on the integer lattice (every 4th sample at frequency 0.25)
    np.testing.assert_allclose(n[::4, ::4], 0.0, atol=1e-12)
    assert np.abs(n).max() <= np.sqrt(0.5) + 1e-9
    assert n.std() > 0.05
    # smooth: neighbouring samples differ far less than the range
    assert np.abs(np.diff(n, axis=1)).max() < 0.5


def test_fractal_sum_weights_octaves() -> None:
    one = fractal_noise(30, 30, octaves=1, lacunarity=2.5, gain=1.5, amplitude=1.0, frequency=0.1, rng=np.random.default_rng(1))
    two = fractal_noise(30, 30, octaves=2, lacunarity=2.5, gain=1.5, amplitude=1.0, frequency=0.1, rng=np.random.default_rng(1))
    second = perlin2d(30, 30, 0.25, _skip_first(np.random.default_rng(1)))
    np.testing.assert_allclose(two, one + 1.5 * second, atol=1e-12)


def _skip_first(rng: np.random.Generator) -> np.random.Generator:
    perlin2d(30, 30, 0.1, rng)  # consume the first octave's gradients
    return rng


def test_presets_and_scales() -> None:
    assert TERRAIN_PRESETS == {"paper": (0.35, 0.08), "table1": (0.25, 0.8)}
    cfg = EnvConfig.from_dict({"terrain": {"preset": "table1"}})
    assert cfg.terrain.scales() == (0.25, 0.8)
    assert EnvConfig().terrain.preset == "flat"
    hf = generate_heightfield(size=8.0, vertical_scale=0.25, horizontal_scale=0.8, seed=0)
    assert hf.heights.shape == (11, 11) and hf.half_extent == (4.0, 4.0)
    # heights scale linearly with V
    hf2 = generate_heightfield(size=8.0, vertical_scale=0.5, horizontal_scale=0.8, seed=0)
    np.testing.assert_allclose(hf2.heights, 2 * hf.heights)


def test_mujoco_heightfield_matches_the_generated_heights() -> None:
    hf = generate_heightfield(size=4.0, vertical_scale=0.35, horizontal_scale=0.08, seed=2)
    m = load_model(hf)
    d = mujoco.MjData(m)
    d.qpos[:3] = [0, 0, 50]  # move the robot out of the way of the rays
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(0)
    for _ in range(20):
        i, j = rng.integers(0, hf.nrow), rng.integers(0, hf.ncol)
        x = -hf.half_extent[0] + j * hf.horizontal_scale
        y = -hf.half_extent[1] + i * hf.horizontal_scale
        gid = np.zeros(1, np.int32)
        dist = mujoco.mj_ray(m, d, np.array([x, y, 5.0]), np.array([0, 0, -1.0]), None, 1, -1, gid)
        assert m.geom(int(gid[0])).name == "terrain"
        assert 5.0 - dist == pytest.approx(hf.heights[i, j], abs=1e-5)
        assert hf.height_at(x, y) == pytest.approx(hf.heights[i, j], abs=1e-9)


def test_robots_spawn_on_rough_terrain_and_stand() -> None:
    cfg = EnvConfig.from_dict({
        "terrain": {"preset": "table1", "size": 12.0, "spawn_half_width": 4.0},
        "noise": {"enabled": False},
        "reset": {"joint_pos_scale": [1.0, 1.0], "base_lin_vel": 0.0, "base_ang_vel": 0.0},
    })
    sim = QuadrupedSim(6, cfg, seed=0)
    sim.reset()
    assert sim.heightfield is not None
    xy = sim.qpos[:, :2]
    assert np.all(np.abs(xy) <= 4.0) and xy.std() > 0.5
    for _ in range(40):
        sim.step(np.zeros((6, 12)))
    ground = sim.heightfield.height_at(sim.qpos[:, 0], sim.qpos[:, 1])
    clearance = sim.qpos[:, 2] - ground
    assert np.all((clearance > 0.1) & (clearance < 0.4)), clearance
    sim.close()
