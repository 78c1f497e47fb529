"""The batched environment: standing, terminations and resets, determinism, time-outs, history."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from snnspec.sim.config import EnvConfig
from snnspec.sim.engine import QuadrupedSim
from snnspec.sim.env import QuadrupedEnv
from snnspec.sim.observations import OBS_DIM, field_slices
from snnspec.sim.randomization import PRIVILEGED_DIM
from snnspec.sim.robot import TORQUE_LIMIT


def quiet_config(**overrides: object) -> EnvConfig:
    """Paper defaults without observation noise and without reset perturbations."""
    data: dict = {
        "noise": {"enabled": False},
        "reset": {"joint_pos_scale": [1.0, 1.0], "base_lin_vel": 0.0, "base_ang_vel": 0.0},
    }
    data.update(overrides)
    return EnvConfig.from_dict(data)


def test_standing_keyframe_holds_height() -> None:
    """Standing keyframe, zero action, default PD (Kp 20, Kd 0.5): trunk height within 5 % for 2 s."""
    env = QuadrupedEnv(2, quiet_config(), seed=0)
    env.reset()
    h0 = env.sim.qpos[:, 2].copy()
    heights = []
    for _ in range(int(2.0 / env.dt)):
        _, _, _, terminated, truncated, _ = env.step(torch.zeros(2, 12))
        assert not terminated.any() and not truncated.any()
        heights.append(env.sim.qpos[:, 2].copy())
    heights = np.array(heights)
    assert np.all(np.abs(heights / h0 - 1.0) < 0.05), (heights.min(), heights.max(), h0)
    env.close()


def test_standing_feet_do_not_creep() -> None:
    """Loaded feet hold their place (elliptic cone, impratio 100): < 1 mm of drift in 2 s at zero action.
    MuJoCo's default pyramidal cone with impratio 1 let them creep outwards ~8 mm/s (docs/sim.md)."""
    import mujoco

    env = QuadrupedEnv(1, quiet_config(), seed=0)
    env.reset()
    sim = env.sim
    m = sim.base_model
    d = mujoco.MjData(m)

    def feet() -> np.ndarray:
        mujoco.mj_setState(m, d, sim.state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_kinematics(m, d)
        return np.array([d.geom(f"{leg}_foot").xpos[:2] for leg in ("FL", "FR", "RL", "RR")])

    for _ in range(10):
        env.step(torch.zeros(1, 12))
    start = feet()
    for _ in range(int(2.0 / env.dt)):
        env.step(torch.zeros(1, 12))
    drift = np.linalg.norm(feet() - start, axis=1)
    assert drift.max() < 1e-3, drift
    env.close()


def test_joints_follow_a_gait_frequency_target() -> None:
    """The PD joints have the bandwidth a gait needs: with the robot floating (no gravity, no contacts) a 2 Hz,
    +-0.25 rad target (action +-1) is followed at >= 0.8 of its amplitude. Menagerie's passive damping 2 N m s/rad
    on top of the paper's Kp 20 / Kd 0.5 cut this to 0.54 (0.40 at 3 Hz) and no policy learned to step."""
    env = QuadrupedEnv(1, quiet_config(), seed=0)
    env.reset()
    sim = env.sim
    sim.base_model.opt.gravity[:] = 0.0
    sim.state[0, sim.layout.qpos.start + 2] = 1.0
    q = []
    for t in range(150):
        env.step(torch.full((1, 12), float(np.sin(2 * np.pi * 2.0 * t * env.dt))))
        if t >= 50:
            q.append(sim.qpos[0, 7:].copy())
    assert sim.qpos[0, 2] > 0.9  # still floating
    ratio = np.ptp(np.array(q), axis=0) / 0.5
    assert ratio.min() >= 0.8, ratio
    env.close()


def test_step_shapes_and_dtypes() -> None:
    env = QuadrupedEnv(3, EnvConfig(), seed=0)
    obs, priv = env.reset()
    assert obs.shape == (3, OBS_DIM) and obs.dtype == torch.float32
    assert priv.shape == (3, PRIVILEGED_DIM)
    obs, priv, rew, term, trunc, info = env.step(torch.zeros(3, 12))
    assert rew.shape == (3,) and term.dtype == torch.bool and trunc.dtype == torch.bool
    assert set(info["reward_terms"]) == {
        "tracking_lin_vel", "tracking_ang_vel", "lin_vel_z", "ang_vel_xy", "torques", "dof_acc",
        "action_rate", "collision", "feet_air_time",
    }
    assert torch.all(rew >= 0)
    assert env.history.shape == (3, env.cfg.history_len, 60)
    env.close()


def test_pd_gains_reach_the_physics_per_robot() -> None:
    """The torque of the last substep equals clip(g (Kp (q* - q) - Kd qdot)) with each robot's own gains."""
    cfg = quiet_config(randomization={
        "motor_gain": {"enabled": True, "low": 0.8, "high": 1.2},
        "kp": {"enabled": True, "low": 12.5, "high": 37.5},
        "kd": {"enabled": True, "low": 0.25, "high": 0.75},
    })
    sim = QuadrupedSim(6, cfg, seed=3)
    sim.reset()
    rng = np.random.default_rng(0)
    a = rng.uniform(-2, 2, (6, 12))
    sim.step(a)
    lay = sim.layout
    before_last = sim._out_state[:, -2]  # state at the start of the last substep
    q, qd = before_last[:, lay.qpos][:, 7:], before_last[:, lay.qvel][:, 6:]
    g, kp, kd = sim.params[:, 0:1], sim.params[:, 1:2], sim.params[:, 2:3]
    q_target = sim._q0 + 0.25 * a
    expect = np.clip(g * (kp * (q_target - q) - kd * qd), -TORQUE_LIMIT, TORQUE_LIMIT)
    np.testing.assert_allclose(sim._out_sensor[:, -1, lay.torque], expect, atol=1e-8)
    assert len(np.unique(sim.params[:, 1])) == 6
    sim.close()


def test_random_policy_terminates_and_resets_per_robot() -> None:
    cfg = EnvConfig.from_dict({"noise": {"enabled": False}})
    sim = QuadrupedSim(8, cfg, seed=1)
    sim.reset()
    rng = np.random.default_rng(0)
    n_term = 0
    for t in range(150):
        steps_before = sim.episode_step.copy()
        r = sim.step(rng.uniform(-6, 6, (8, 12)))
        done = r.terminated | r.truncated
        assert not np.any(r.terminated & r.truncated)
        assert not r.truncated.any()  # far from the 20 s limit
        # finished robots restart, the others carry on
        np.testing.assert_array_equal(sim.episode_step[done], 0)
        np.testing.assert_array_equal(sim.episode_step[~done], steps_before[~done] + 1)
        if done.any():
            ids = np.flatnonzero(done)
            np.testing.assert_array_equal(r.info["done_ids"], ids)
            np.testing.assert_array_equal(r.info["episode_length"][ids], steps_before[ids] + 1)
            # the reset robots are back standing, with cleared action and history buffers
            assert np.all(sim.qpos[ids, 2] > 0.2)
            assert np.all(sim.history[ids] == 0) and np.all(sim.actions[ids] == 0)
            np.testing.assert_array_equal(r.obs[ids, 36:48], 0.0)
            assert not np.allclose(r.info["final_obs"][ids], r.obs[ids])
            n_term += len(ids)
            # terminated robots really touched the ground with the trunk or flipped
            lay = sim.layout
            trunk_force = np.linalg.norm(sim._out_sensor[ids, -1][:, lay.contact_force[0]], axis=1)
            flipped = r.info["final_obs"][ids, 8] > 0.0
            assert np.all((trunk_force > 1.0) | flipped)
    assert n_term >= 3, n_term
    sim.close()


def _trajectory(seed: int, steps: int = 25) -> tuple[np.ndarray, np.ndarray]:
    cfg = EnvConfig.from_dict({
        "randomization": {"friction": {"enabled": True, "low": 0.1, "high": 2.75},
                          "kp": {"enabled": True, "low": 12.5, "high": 37.5}},
        "terrain": {"preset": "table1", "size": 8.0, "spawn_half_width": 2.0},
    })
    sim = QuadrupedSim(4, cfg, seed=seed)
    obs, _ = sim.reset()
    rng = np.random.default_rng(123)
    all_obs, all_rew = [obs], []
    for _ in range(steps):
        r = sim.step(rng.uniform(-1, 1, (4, 12)))
        all_obs.append(r.obs)
        all_rew.append(r.reward)
    sim.close()
    return np.array(all_obs), np.array(all_rew)


def test_same_seed_same_trajectory() -> None:
    o1, r1 = _trajectory(7)
    o2, r2 = _trajectory(7)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    o3, _ = _trajectory(8)
    assert not np.array_equal(o1, o3)


def test_time_outs_are_flagged_as_time_outs() -> None:
    cfg = quiet_config(episode_length_s=0.2)  # 10 policy steps
    env = QuadrupedEnv(3, cfg, seed=0)
    env.reset()
    for t in range(1, 11):
        obs, _, _, term, trunc, info = env.step(torch.zeros(3, 12))
        assert not term.any()
        if t < 10:
            assert not trunc.any()
        else:
            assert trunc.all() and info["time_outs"].all()
            assert torch.all(info["episode_length"] == 10)
            assert torch.all(torch.as_tensor(env.sim.episode_step) == 0)
    env.close()


def test_history_holds_observation_action_pairs() -> None:
    sim = QuadrupedSim(2, quiet_config(), seed=0)
    obs0, _ = sim.reset()
    a1, a2 = np.full((2, 12), 0.1), np.full((2, 12), -0.2)
    r1 = sim.step(a1)
    r2 = sim.step(a2)
    h = sim.history
    np.testing.assert_allclose(h[:, -1, :48], r1.obs)
    np.testing.assert_allclose(h[:, -1, 48:], a2)
    np.testing.assert_allclose(h[:, -2, :48], obs0)
    np.testing.assert_allclose(h[:, -2, 48:], a1)
    assert np.all(h[:, :-2] == 0)
    np.testing.assert_allclose(r2.obs[:, field_slices()["actions"]], a2)
    sim.close()


def test_commands_resampled_in_range_and_observed() -> None:
    cfg = quiet_config(commands={"lin_vel_x": [0.5, 1.0], "lin_vel_y": [-0.2, 0.0], "ang_vel_yaw": [0.1, 0.3]})
    sim = QuadrupedSim(32, cfg, seed=0)
    obs, _ = sim.reset()
    c = sim.commands
    assert np.all((c[:, 0] >= 0.5) & (c[:, 0] <= 1.0))
    assert np.all((c[:, 1] >= -0.2) & (c[:, 1] <= 0.0))
    assert np.all((c[:, 2] >= 0.1) & (c[:, 2] <= 0.3))
    np.testing.assert_allclose(obs[:, 9:12], c * [2.0, 2.0, 0.25], rtol=1e-6)
    sim.close()


def test_observation_noise_switch() -> None:
    noisy = QuadrupedSim(4, EnvConfig(), seed=0)
    clean = QuadrupedSim(4, EnvConfig.from_dict({"noise": {"enabled": False}}), seed=0)
    o_noisy, _ = noisy.reset()
    o_clean, _ = clean.reset()
    diff = o_noisy - o_clean
    # noise on base velocities, gravity, joint positions and velocities only, within the scaled bounds
    assert np.all(diff[:, 9:12] == 0) and np.all(diff[:, 36:] == 0)
    assert np.all(np.abs(diff[:, 0:3]) <= 0.2 + 1e-6) and np.all(np.abs(diff[:, 24:36]) <= 0.075 + 1e-6)
    assert np.any(diff[:, 0:9] != 0)
    noisy.close()
    clean.close()


def test_standing_zero_action_reward_is_nonnegative_and_dt_scaled() -> None:
    cfg = quiet_config(commands={"lin_vel_x": [0.0, 0.0], "lin_vel_y": [0.0, 0.0], "ang_vel_yaw": [0.0, 0.0]})
    sim = QuadrupedSim(2, cfg, seed=0)
    sim.reset()
    for _ in range(50):
        r = sim.step(np.zeros((2, 12)))
    # standing still on a zero command tracks perfectly: exp(0) * scale * dt
    np.testing.assert_allclose(r.info["reward_terms"]["tracking_lin_vel"], 1.0 * 0.02, rtol=1e-3)
    np.testing.assert_allclose(r.info["reward_terms"]["tracking_ang_vel"], 0.5 * 0.02, rtol=1e-3)
    np.testing.assert_allclose(r.info["reward_terms"]["feet_air_time"], 0.0)
    np.testing.assert_allclose(r.info["reward_terms"]["collision"], 0.0)
    total = sum(r.info["reward_terms"].values())
    np.testing.assert_allclose(r.reward, np.maximum(total, 0), rtol=1e-5)
    sim.close()


def test_invalid_actions_shape() -> None:
    sim = QuadrupedSim(2, EnvConfig(), seed=0)
    sim.reset()
    with pytest.raises(ValueError):
        sim.step(np.zeros((3, 12)))
    sim.close()


def test_trajectory_does_not_depend_on_the_thread_count() -> None:
    runs = []
    for nthread in (0, 2):
        cfg = EnvConfig.from_dict({"nthread": nthread, "randomization": {"kp": {"enabled": True}}})
        sim = QuadrupedSim(6, cfg, seed=9)
        sim.reset()
        rng = np.random.default_rng(0)
        out = [sim.step(rng.uniform(-1, 1, (6, 12))).obs for _ in range(15)]
        runs.append(np.array(out))
        sim.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_snapshot_restore_continues_bit_for_bit() -> None:
    """A sim rebuilt from a snapshot (the trainer's resume) continues exactly as the original: physics,
    commands, timers, resets, noise and randomised parameters (friction models included)."""
    cfg = EnvConfig.from_dict({"episode_length_s": 0.4, "randomization": {"friction": {"enabled": True}, "kp": {"enabled": True}}})
    rng = np.random.default_rng(0)
    actions = rng.uniform(-2, 2, size=(40, 6, 12))
    a = QuadrupedSim(6, cfg, seed=4)
    a.reset()
    for k in range(15):
        a.step(actions[k])
    snap = a.snapshot()
    b = QuadrupedSim(6, cfg, seed=99)  # another seed: everything must come from the snapshot
    b.reset()
    b.restore(snap)
    for k in range(15, 40):  # crosses time-outs (20 steps) and resets
        ra, rb = a.step(actions[k]), b.step(actions[k])
        assert np.array_equal(ra.obs, rb.obs) and np.array_equal(ra.reward, rb.reward)
        assert np.array_equal(ra.priv, rb.priv) and np.array_equal(ra.truncated, rb.truncated)
    a.close()
    b.close()


def test_perturbed_reset_starts_no_foot_below_the_ground() -> None:
    """Joints scaled by U(0.5, 1.5) reach up to 10 cm below the keyframe's feet; the reset lifts the trunk so
    that no foot starts deeper than the keyframe's, and leaves the unperturbed keyframe where it is."""
    sim = QuadrupedSim(256, EnvConfig.from_dict({"noise": {"enabled": False}}), seed=3)
    sim.reset()
    feet = sim._lowest_foot(sim.qpos)
    assert np.all(feet >= sim._key_foot_z - 1e-9), feet.min()
    assert sim._key_foot_z > -0.005  # the settled keyframe's feet touch the floor (soft-contact depth)
    lifted = sim.qpos[:, 2] - sim._s0[sim.layout.qpos][2]
    assert lifted.max() > 0.03 and lifted.min() >= 0.0
    assert np.mean(lifted > 1e-6) > 0.5, np.mean(lifted > 1e-6)  # most scaled legs reach below the keyframe's feet
    sim.close()
    quiet = QuadrupedSim(2, quiet_config(), seed=0)
    quiet.reset()
    np.testing.assert_array_equal(quiet.qpos, np.tile(quiet._s0[quiet.layout.qpos], (2, 1)))
    quiet.close()
