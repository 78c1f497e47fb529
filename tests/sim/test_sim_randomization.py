"""Domain randomisation: ranges, e(t), friction in the models, grid mode, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from snnspec.sim.config import EnvConfig
from snnspec.sim.engine import QuadrupedSim
from snnspec.sim.randomization import PRIVILEGED_DIM, PRIVILEGED_FIELDS, denormalise, effective, normalise

ALL_ON = {
    "motor_gain": {"enabled": True, "low": 0.8, "high": 1.2},
    "kp": {"enabled": True, "low": 12.5, "high": 37.5},
    "kd": {"enabled": True, "low": 0.25, "high": 0.75},
    "friction": {"enabled": True, "low": 0.1, "high": 2.75},
}


def test_privileged_layout() -> None:
    assert PRIVILEGED_DIM == 4
    assert [f[0] for f in PRIVILEGED_FIELDS] == ["motor_gain", "kp", "kd", "friction"]
    p = np.array([[0.8, 12.5, 0.25, 0.1], [1.2, 37.5, 0.75, 2.75], [1.0, 20.0, 0.5, 1.0]])
    e = normalise(p)
    np.testing.assert_allclose(e[0], -1.0)
    np.testing.assert_allclose(e[1], 1.0)
    np.testing.assert_allclose(e[2], [0.0, -0.4, 0.0, 2 * 0.9 / 2.65 - 1], atol=1e-6)
    np.testing.assert_allclose(denormalise(e), p, atol=1e-5)


def test_defaults_are_nominal() -> None:
    sim = QuadrupedSim(3, EnvConfig(), seed=0)
    _, priv = sim.reset()
    np.testing.assert_allclose(sim.params, [[1.0, 20.0, 0.5, 1.0]] * 3)
    assert all(m is sim.base_model for m in sim.models)
    np.testing.assert_allclose(priv, normalise(sim.params))
    sim.close()


def test_uniform_values_in_range_and_reach_e_and_models() -> None:
    cfg = EnvConfig.from_dict({"randomization": ALL_ON})
    sim = QuadrupedSim(64, cfg, seed=5)
    _, priv = sim.reset()
    p = sim.params
    for k, (name, lo, hi) in enumerate(PRIVILEGED_FIELDS):
        assert np.all((p[:, k] >= lo - 1e-9) & (p[:, k] <= hi + 1e-9)), name
        assert p[:, k].std() > 0.1 * (hi - lo), name  # really spread over the range
    np.testing.assert_allclose(priv, normalise(p))
    assert np.all(np.abs(priv) <= 1.0 + 1e-6)
    for i in range(64):
        np.testing.assert_allclose(sim.models[i].geom_friction[:, 0], p[i, 3])
    # resampled when a robot resets; e(t) follows
    old = p[[3, 10]].copy()
    sim.reset_idx(np.array([3, 10]))
    assert not np.allclose(sim.params[[3, 10]], old)
    np.testing.assert_allclose(sim.priv, normalise(sim.params))
    sim.close()


def test_randomisation_is_deterministic_from_the_seed() -> None:
    cfg = EnvConfig.from_dict({"randomization": ALL_ON})
    a, b, c = (QuadrupedSim(16, cfg, seed=s) for s in (1, 1, 2))
    for s in (a, b, c):
        s.reset()
    np.testing.assert_array_equal(a.params, b.params)
    assert not np.allclose(a.params, c.params)
    for s in (a, b, c):
        s.close()


def test_each_parameter_switchable() -> None:
    cfg = EnvConfig.from_dict({"randomization": {"kd": {"enabled": True, "low": 0.25, "high": 0.75}}})
    sim = QuadrupedSim(16, cfg, seed=0)
    sim.reset()
    np.testing.assert_allclose(sim.params[:, [0, 1, 3]], [[1.0, 20.0, 1.0]] * 16)
    assert sim.params[:, 2].std() > 0.05
    sim.close()


def test_grid_mode_sets_exact_values() -> None:
    cfg = EnvConfig.from_dict({"randomization": {"mode": "grid", "grid_points": 5, "kp": {"enabled": True, "low": 12.5, "high": 37.5}}})
    sim = QuadrupedSim(12, cfg, seed=0)
    sim.reset()
    grid = np.linspace(12.5, 37.5, 5)
    np.testing.assert_allclose(sim.params[:, 1], grid[np.arange(12) % 5])
    np.testing.assert_allclose(sim.params[:, [0, 2, 3]], [[1.0, 0.5, 1.0]] * 12)
    sim.reset_idx(np.arange(12))  # fixed across resets
    np.testing.assert_allclose(sim.params[:, 1], grid[np.arange(12) % 5])
    sim.close()


def test_grid_mode_product_of_two_parameters() -> None:
    cfg = EnvConfig.from_dict({"randomization": {"mode": "grid", "grid_points": 3, "motor_gain": {"enabled": True, "low": 0.8, "high": 1.2}, "friction": {"enabled": True, "low": 0.1, "high": 2.75}}})
    sim = QuadrupedSim(9, cfg, seed=0)
    sim.reset()
    pairs = {(round(g, 6), round(f, 6)) for g, f in sim.params[:, [0, 3]]}
    assert len(pairs) == 9
    sim.close()


def test_set_parameters_exact() -> None:
    sim = QuadrupedSim(3, EnvConfig(), seed=0)
    sim.reset()
    sim.set_parameters(np.array([1]), np.array([[1.1, 30.0, 0.6, 0.4]]))
    np.testing.assert_allclose(sim.params[1], [1.1, 30.0, 0.6, 0.4])
    np.testing.assert_allclose(sim.models[1].geom_friction[:, 0], 0.4)
    assert sim.models[0] is sim.base_model
    np.testing.assert_allclose(sim.priv[1], normalise(sim.params[1:2])[0])
    sim.close()


def _observations(params: list[float], steps: int = 60) -> np.ndarray:
    """One robot from one seed under the same random actions: its observations [steps, 48]."""
    sim = QuadrupedSim(1, EnvConfig(), seed=3)
    sim.reset()
    sim.set_parameters(np.array([0]), np.array([params]))
    rng = np.random.default_rng(0)
    out = [sim.step(0.5 * rng.standard_normal((1, 12))).obs[0] for _ in range(steps)]
    sim.close()
    return np.array(out)


def test_motor_gain_acts_only_through_g_kp_and_g_kd() -> None:
    """tau = clip(g (Kp e - Kd qdot)): a robot with gain 0.8 at (Kp 20, Kd 0.5) moves exactly as one with gain
    1 at (16, 0.4) -- what makes g unobservable, and the 'effective' privileged vector the observable one."""
    weak = _observations([0.8, 20.0, 0.5, 1.0])
    np.testing.assert_array_equal(weak, _observations([1.0, 16.0, 0.4, 1.0]))
    assert np.abs(weak - _observations([1.0, 20.0, 0.5, 1.0])).max() > 0.05  # the gain does act


def test_effective_privileged_vector() -> None:
    p = np.array([[0.8, 20.0, 0.5, 1.0], [1.0, 16.0, 0.4, 1.0], [1.2, 30.0, 0.6, 0.4]])
    np.testing.assert_allclose(effective(p)[2], [1.0, 36.0, 0.72, 0.4])
    sims = {m: QuadrupedSim(3, EnvConfig.from_dict({"privileged": m}), seed=0) for m in ("raw", "effective")}
    for mode, sim in sims.items():
        sim.reset()
        sim.set_parameters(np.arange(3), p)
        np.testing.assert_allclose(sim.priv, normalise(effective(p) if mode == "effective" else p), atol=1e-6)
        sim.close()
    np.testing.assert_allclose(sims["effective"].priv[0], sims["effective"].priv[1], atol=1e-6)
    assert not np.allclose(sims["raw"].priv[0], sims["raw"].priv[1])
    with pytest.raises(ValueError, match="privileged"):
        EnvConfig.from_dict({"privileged": "true"})


def test_effective_delta_is_zero_at_the_nominal_robot() -> None:
    """``privileged: effective_delta``: the effective e minus the nominal robot's -- zero at nominal, and the
    same differences between robots as the effective e."""
    p = np.array([[1.0, 20.0, 0.5, 1.0], [0.8, 20.0, 0.5, 1.0], [1.0, 16.0, 0.4, 1.0], [1.2, 30.0, 0.6, 0.4]])
    sim = QuadrupedSim(4, EnvConfig.from_dict({"privileged": "effective_delta"}), seed=0)
    sim.reset()
    sim.set_parameters(np.arange(4), p)
    np.testing.assert_allclose(sim.priv[0], 0.0, atol=1e-6)
    np.testing.assert_allclose(sim.priv[1], sim.priv[2], atol=1e-6)  # the gain step is a Kp and Kd step
    eff = normalise(effective(p))
    np.testing.assert_allclose(sim.priv - sim.priv[0], eff - eff[0], atol=1e-6)
    sim.close()


def test_friction_changes_the_physics() -> None:
    """A robot pushed sideways slides farther on low friction than on high friction."""
    base = {"noise": {"enabled": False}, "reset": {"joint_pos_scale": [1.0, 1.0], "base_lin_vel": 0.0, "base_ang_vel": 0.0}}
    sim = QuadrupedSim(2, EnvConfig.from_dict(base), seed=0)
    sim.reset()
    sim.set_parameters(np.array([0, 1]), np.array([[1.0, 20.0, 0.5, 0.1], [1.0, 20.0, 0.5, 2.5]]))
    sim.state[:, sim.layout.qvel.start + 1] = 1.5  # 1.5 m/s sideways
    for _ in range(25):
        sim.step(np.zeros((2, 12)))
    slide = np.abs(sim.qpos[:, 1])
    assert slide[0] > 1.5 * slide[1], slide
    sim.close()


@pytest.mark.parametrize("bad", [{"mode": "random"}, {"kp": {"low": 3.0, "high": 1.0}}])
def test_bad_randomisation_config(bad: dict) -> None:
    with pytest.raises(ValueError):
        EnvConfig.from_dict({"randomization": bad})


def test_grouping_robots_by_model_does_not_change_results() -> None:
    """The rollout sees robots grouped by friction model; results must equal the ungrouped order's."""
    cfg = EnvConfig.from_dict({"randomization": ALL_ON})
    grouped, plain = QuadrupedSim(12, cfg, seed=4), QuadrupedSim(12, cfg, seed=4)
    grouped.reset()
    plain.reset()
    assert grouped._order is not None and not np.array_equal(grouped._order, np.arange(12))
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = rng.uniform(-1, 1, (12, 12))
        plain._order, plain._sorted_models = None, plain.models  # force the ungrouped path
        r1, r2 = grouped.step(a), plain.step(a)
        np.testing.assert_array_equal(r1.obs, r2.obs)
        np.testing.assert_array_equal(r1.reward, r2.reward)
    grouped.close()
    plain.close()


def test_parameters_resampled_mid_episode() -> None:
    """``resampling_time_s``: every robot draws new parameters at multiples of that time within an episode (its
    privileged input follows), except robots whose parameters ``set_parameters`` fixed; 0 keeps them."""
    cfg = {"randomization": {**ALL_ON, "resampling_time_s": 0.1}, "episode_length_s": 20.0}
    sim = QuadrupedSim(4, EnvConfig.from_dict(cfg), seed=3)
    sim.reset()
    every = int(round(0.1 / sim.dt))
    sim.set_parameters(np.array([3]), np.array([[1.1, 30.0, 0.6, 0.4]]))
    start = sim.params.copy()
    seen = [start]
    for k in range(1, 2 * every + 1):
        sim.step(np.zeros((4, 12)))
        if k % every:
            np.testing.assert_array_equal(sim.params, seen[-1])  # held between resampling times
        else:
            assert not np.allclose(sim.params[:3], seen[-1][:3])
            seen.append(sim.params.copy())
        np.testing.assert_allclose(sim.priv, normalise(sim.params), atol=1e-6)
    np.testing.assert_allclose(sim.params[3], [1.1, 30.0, 0.6, 0.4])
    for i in range(3):  # the friction of the physics follows too
        np.testing.assert_allclose(sim.models[i].geom_friction[:, 0], sim.params[i, 3])
    sim.close()

    still = QuadrupedSim(4, EnvConfig.from_dict({"randomization": ALL_ON}), seed=3)
    still.reset()
    before = still.params.copy()
    for _ in range(2 * every):
        still.step(np.zeros((4, 12)))
    np.testing.assert_array_equal(still.params[~still.terminated_once], before[~still.terminated_once])
    still.close()


def test_negative_resampling_time_is_refused() -> None:
    with pytest.raises(ValueError, match="resampling_time_s"):
        EnvConfig.from_dict({"randomization": {"resampling_time_s": -1.0}})
