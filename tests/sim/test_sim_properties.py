"""Property tests of the pure helpers (quaternions, normalisation, noise bounds, config round trip)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from snnspec.sim.config import EnvConfig
from snnspec.sim.randomization import PRIVILEGED_FIELDS, denormalise, normalise
from snnspec.sim.terrain import fractal_noise

finite = st.floats(-10, 10, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(st.lists(finite, min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 1e-3),
       st.lists(finite, min_size=3, max_size=3))
def test_rotation_preserves_length_and_gravity_is_unit(q: list[float], v: list[float]) -> None:
    from snnspec.sim.observations import projected_gravity, quat_rotate_inverse

    qa = np.array([q]) / np.linalg.norm(q)
    va = np.array([v])
    np.testing.assert_allclose(np.linalg.norm(quat_rotate_inverse(qa, va)), np.linalg.norm(va), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(projected_gravity(qa)), 1.0, atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=4, max_size=4))
def test_normalise_round_trip(u: list[float]) -> None:
    p = np.array([[lo + x * (hi - lo) for x, (_, lo, hi) in zip(u, PRIVILEGED_FIELDS)]])
    e = normalise(p)
    assert np.all(np.abs(e) <= 1.0 + 1e-6)
    np.testing.assert_allclose(denormalise(e), p, rtol=1e-5, atol=1e-5)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 3), st.floats(1.5, 3.0), st.floats(0.3, 2.0), st.floats(0.02, 0.3), st.integers(0, 2**31))
def test_fractal_noise_bounded(octaves: int, lacunarity: float, gain: float, freq: float, seed: int) -> None:
    n = fractal_noise(24, 24, octaves=octaves, lacunarity=lacunarity, gain=gain, amplitude=1.0, frequency=freq,
                      rng=np.random.default_rng(seed))
    bound = sum(gain**k for k in range(octaves)) * np.sqrt(0.5)
    assert np.all(np.abs(n) <= bound + 1e-9)


@settings(max_examples=25, deadline=None)
@given(st.floats(5, 40), st.integers(1, 60), st.booleans(), st.sampled_from(["flat", "paper", "table1"]))
def test_config_round_trip(kp: float, hist: int, noise: bool, preset: str) -> None:
    cfg = EnvConfig.from_dict({"control": {"kp": kp}, "history_len": hist, "noise": {"enabled": noise},
                               "terrain": {"preset": preset}})
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
