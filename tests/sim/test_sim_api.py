"""Import cost, observation layout, quaternion helpers, config parsing, reward helpers."""

from __future__ import annotations

import subprocess
import sys

import mujoco
import numpy as np
import pytest

from snnspec.sim.config import ConfigError, EnvConfig
from snnspec.sim.observations import (
    OBS_DIM,
    OBS_FIELDS,
    field_slices,
    noise_vector,
    projected_gravity,
    quat_rotate_inverse,
    scale_vector,
)
from snnspec.sim.rewards import REWARD_TERMS, active_terms, update_feet_air_time


def test_import_is_cheap() -> None:
    code = "import sys, snnspec.sim; print('torch' in sys.modules, 'mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


def test_observation_fields() -> None:
    assert OBS_DIM == 48
    assert [(n, s) for n, s, _ in OBS_FIELDS] == [
        ("base_lin_vel", 3), ("base_ang_vel", 3), ("projected_gravity", 3), ("commands", 3),
        ("dof_pos", 12), ("dof_vel", 12), ("actions", 12),
    ]
    sc = scale_vector()
    sl = field_slices()
    np.testing.assert_allclose(sc[sl["base_lin_vel"]], 2.0)
    np.testing.assert_allclose(sc[sl["base_ang_vel"]], 0.25)
    np.testing.assert_allclose(sc[sl["commands"]], [2.0, 2.0, 0.25])
    np.testing.assert_allclose(sc[sl["dof_vel"]], 0.05)
    nv = noise_vector(EnvConfig().noise)
    np.testing.assert_allclose(nv[sl["base_lin_vel"]], 0.2)
    np.testing.assert_allclose(nv[sl["base_ang_vel"]], 0.05)
    np.testing.assert_allclose(nv[sl["projected_gravity"]], 0.05)
    np.testing.assert_allclose(nv[sl["dof_pos"]], 0.01)
    np.testing.assert_allclose(nv[sl["dof_vel"]], 0.075)
    np.testing.assert_allclose(nv[sl["commands"]], 0.0)


def test_quaternion_helpers_match_mujoco() -> None:
    rng = np.random.default_rng(0)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v = rng.normal(size=(20, 3))
    got = quat_rotate_inverse(q, v)
    for i in range(20):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q[i])
        np.testing.assert_allclose(got[i], mat.reshape(3, 3).T @ v[i], atol=1e-12)
    g = np.tile([0.0, 0.0, -1.0], (20, 1))
    np.testing.assert_allclose(projected_gravity(q), quat_rotate_inverse(q, g), atol=1e-12)


def test_config_from_dict() -> None:
    cfg = EnvConfig.from_dict({"control": {"kp": 25}, "commands": {"lin_vel_x": [0, 1]}, "history_len": 50})
    assert cfg.control.kp == 25.0 and isinstance(cfg.control.kp, float)
    assert cfg.commands.lin_vel_x == (0.0, 1.0) and cfg.history_len == 50
    assert cfg.policy_dt == pytest.approx(0.02) and cfg.max_episode_steps == 1000
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match=r"'control\.kpp'.*valid keys: .*kp"):
        EnvConfig.from_dict({"control": {"kpp": 1}})
    with pytest.raises(ConfigError, match="unknown key"):
        EnvConfig.from_dict({"episode_length": 20})
    with pytest.raises(ConfigError, match="noise.enabled"):
        EnvConfig.from_dict({"noise": {"enabled": "yes"}})
    with pytest.raises(ConfigError, match="terrain.preset"):
        EnvConfig.from_dict({"terrain": {"preset": "mountains"}})


def test_reward_terms_switchable() -> None:
    assert len(REWARD_TERMS) == 9
    assert active_terms(EnvConfig().rewards) == REWARD_TERMS
    cfg = EnvConfig.from_dict({"rewards": {"lin_vel_z": 0.0}})
    assert "lin_vel_z" not in active_terms(cfg.rewards)


def test_feet_air_time_credit_at_touchdown() -> None:
    air = np.zeros((1, 4))
    last = np.zeros((1, 4), dtype=bool)
    dt = 0.02
    contact = np.array([[True, True, True, True]])
    update_feet_air_time(air, last, contact, dt)
    swing = np.array([[False, True, True, True]])
    for _ in range(30):  # foot 0 in the air for 30 steps (the first one still filtered as contact)
        at, first = update_feet_air_time(air, last, swing, dt)
        assert not first.any()
    at, first = update_feet_air_time(air, last, contact, dt)
    assert first[0, 0] and not first[0, 1:].any()
    assert at[0, 0] == pytest.approx(30 * dt)
    assert air[0, 0] == 0.0


def test_partial_nested_config_keeps_the_other_defaults() -> None:
    cfg = EnvConfig.from_dict({"randomization": {"kp": {"enabled": True}}, "rewards": {"collision": -0.5}})
    assert cfg.randomization.kp.enabled
    assert (cfg.randomization.kp.low, cfg.randomization.kp.high) == (12.5, 37.5)
    assert (cfg.randomization.friction.low, cfg.randomization.friction.high) == (0.1, 2.75)
    assert cfg.rewards.collision == -0.5 and cfg.rewards.tracking_lin_vel == 1.0
    assert EnvConfig().randomization.kp.enabled is False  # defaults untouched
