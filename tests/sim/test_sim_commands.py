"""Commands (legged_gym's handling: resampling, zeroed small xy, heading), per-robot setters mid-episode,
evaluation without auto-reset."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from snnspec.sim.config import CommandConfig, ConfigError, EnvConfig
from snnspec.sim.engine import QuadrupedSim
from snnspec.sim.env import QuadrupedEnv
from snnspec.sim.observations import field_slices, heading

QUIET = {"noise": {"enabled": False}, "reset": {"joint_pos_scale": [1.0, 1.0], "base_lin_vel": 0.0, "base_ang_vel": 0.0}}
CMD = field_slices()["commands"]


def sim_with(commands: dict, n: int = 64, **extra: object) -> QuadrupedSim:
    return QuadrupedSim(n, EnvConfig.from_dict({**QUIET, "commands": commands, **extra}), seed=3)


def test_small_xy_commands_are_zeroed() -> None:
    sim = sim_with({"min_lin_vel": 0.5}, n=256)
    sim.reset()
    norm = np.linalg.norm(sim.commands[:, :2], axis=1)
    assert np.all((norm == 0) | (norm >= 0.5))
    assert 0.05 < np.mean(norm == 0) < 0.5  # pi * 0.5^2 / 4 of the square, about 0.2
    sim.close()


def test_zero_lin_vel_y_prob_makes_straight_commands() -> None:
    sim = sim_with({"zero_lin_vel_y_prob": 0.3, "min_lin_vel": 0.0}, n=512)
    sim.reset()
    straight = np.mean(sim.commands[:, 1] == 0.0)
    assert 0.2 < straight < 0.4
    assert np.all(sim.commands[:, 0] != 0.0)  # vx is left alone
    sim.close()
    default = sim_with({"min_lin_vel": 0.0}, n=512)
    default.reset()
    assert np.all(default.commands[:, 1] != 0.0)
    default.close()


def test_commands_resampled_every_resampling_time() -> None:
    sim = sim_with({"resampling_time_s": 0.1, "heading_command": False})  # 5 policy steps
    sim.reset()
    first = sim.commands.copy()
    for t in range(1, 11):
        sim.step(np.zeros((64, 12)))
        if t < 5:
            np.testing.assert_array_equal(sim.commands, first)
        if t == 5:
            assert np.all(np.any(sim.commands != first, axis=1))
            np.testing.assert_allclose(sim.obs[:, CMD], (sim.commands * [2.0, 2.0, 0.25]).astype(np.float32))
            second = sim.commands.copy()
        if 5 < t < 10:
            np.testing.assert_array_equal(sim.commands, second)
    sim.close()


def test_held_commands_without_resampling() -> None:
    sim = sim_with({"resampling_time_s": 0.0, "heading_command": False}, n=8)
    sim.reset()
    first = sim.commands.copy()
    for _ in range(30):
        sim.step(np.zeros((8, 12)))
    np.testing.assert_array_equal(sim.commands, first)
    sim.close()


def test_heading_command_sets_the_yaw_rate_from_the_heading_error() -> None:
    sim = sim_with({"heading_command": True, "heading_gain": 0.5}, n=32)
    sim.reset()
    rng = np.random.default_rng(0)
    for _ in range(10):
        sim.step(rng.normal(0, 0.3, size=(32, 12)))
    yaw = heading(sim.qpos[:, 3:7])
    err = np.angle(np.exp(1j * (sim.heading_target - yaw)))  # wrapped to (-pi, pi]
    np.testing.assert_allclose(sim.commands[:, 2], np.clip(0.5 * err, -1.0, 1.0), atol=1e-9)
    assert np.all(np.abs(sim.heading_target) <= np.pi)
    sim.close()


def test_heading_of_a_yawed_trunk() -> None:
    for angle in (-2.5, -0.3, 0.0, 1.0, 3.0):
        quat = np.array([[np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]])
        np.testing.assert_allclose(heading(quat), [angle], atol=1e-12)


def test_fixed_commands() -> None:
    sim = QuadrupedSim(16, EnvConfig.from_dict({"commands": CommandConfig.fixed(0.5).__dict__}), seed=0)
    sim.reset()
    for _ in range(5):
        sim.step(np.zeros((16, 12)))
        np.testing.assert_array_equal(sim.commands, np.tile([0.5, 0.0, 0.0], (16, 1)))
    sim.close()


def test_set_commands_mid_episode_held_until_reset() -> None:
    sim = sim_with({"resampling_time_s": 0.1, "heading_command": True}, n=6)
    sim.reset()
    for _ in range(3):
        sim.step(np.zeros((6, 12)))
    sim.set_commands(np.array([1, 4]), np.array([0.5, 0.0, 0.0]))
    np.testing.assert_allclose(sim.obs[[1, 4]][:, CMD], [[1.0, 0.0, 0.0]] * 2)
    others = sim.commands[[0, 2, 3, 5]].copy()
    for _ in range(12):  # past two resampling times and with heading control on
        sim.step(np.zeros((6, 12)))
        np.testing.assert_array_equal(sim.commands[[1, 4]], [[0.5, 0.0, 0.0]] * 2)
    assert np.any(sim.commands[[0, 2, 3, 5]] != others)
    sim.reset_idx(np.array([1]))
    assert not sim.command_hold[1] and sim.command_hold[4]
    sim.close()


def test_set_parameters_mid_episode_reach_the_pd_law() -> None:
    # one physics substep per control step: the torque sensor reads the PD law at the state before the step
    cfg = EnvConfig.from_dict({**QUIET, "control": {"decimation": 1}})
    env = QuadrupedEnv(2, cfg, seed=0)
    env.reset()
    a = np.full((2, 12), 0.3)
    env.step(torch.from_numpy(a))
    sim = env.sim
    q, qd = sim.qpos[:, 7:].copy(), sim.qvel[:, 6:].copy()
    np.testing.assert_allclose(q[0], q[1])
    env.set_parameters(torch.tensor([1]), torch.tensor([[0.8, 12.5, 0.25, 1.0]]))
    np.testing.assert_allclose(env.parameters[1].numpy(), [0.8, 12.5, 0.25, 1.0], rtol=1e-6)
    np.testing.assert_allclose(env.privileged[1, :3].numpy(), [-1.0, -1.0, -1.0], atol=1e-6)
    sim.step(a)
    tau = sim._out_sensor[:, -1][:, sim.layout.torque]
    target = sim._q0 + 0.25 * a[0]
    for i, (g, kp, kd) in enumerate([(1.0, 20.0, 0.5), (0.8, 12.5, 0.25)]):
        want = np.clip(g * (kp * (target - q[i]) - kd * qd[i]), -33.5, 33.5)
        np.testing.assert_allclose(tau[i], want, rtol=1e-6, atol=1e-6)
    env.close()


def test_no_auto_reset_flags_robots_that_terminated() -> None:
    # flip_gravity_z -2 terminates every robot at every step: an evaluation run keeps them going anyway
    cfg = EnvConfig.from_dict({**QUIET, "termination": {"flip_gravity_z": -2.0}})
    env = QuadrupedEnv(3, cfg, seed=0, auto_reset=False)
    env.reset()
    assert not env.terminated_once.any()
    for _ in range(5):
        *_, terminated, _, info = env.step(torch.zeros(3, 12))
        assert terminated.all() and "final_obs" not in info
    assert env.terminated_once.all()
    np.testing.assert_array_equal(env.sim.episode_step, [5, 5, 5])
    env.sim.reset_idx(np.array([0]))
    np.testing.assert_array_equal(env.terminated_once.numpy(), [False, True, True])
    env.close()


@pytest.mark.parametrize("bad", [{"resampling_time_s": -1.0}, {"heading": [1.0, -1.0]}, {"min_lin_vel": -0.1}, {"zero_lin_vel_y_prob": 1.5}])
def test_bad_command_config(bad: dict) -> None:
    with pytest.raises(ConfigError, match="commands"):
        EnvConfig.from_dict({"commands": bad})
