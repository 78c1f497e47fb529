"""Gymnasium adapters: spaces, same-step autoreset, the single-robot Env in a SyncVectorEnv."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from snnspec.sim.config import EnvConfig
from snnspec.sim.gym_adapter import QuadrupedVectorEnv, SingleQuadrupedEnv


def test_vector_env_spaces_and_step() -> None:
    env = QuadrupedVectorEnv(4, EnvConfig(), seed=0)
    assert isinstance(env, gym.vector.VectorEnv)
    assert env.single_observation_space == gym.spaces.Box(-100, 100, (48,), np.float32)
    assert env.single_action_space.shape == (12,)
    assert env.observation_space.shape == (4, 48) and env.action_space.shape == (4, 12)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, info = env.reset(seed=1)
    assert obs.shape == (4, 48) and obs.dtype == np.float32 and info["privileged"].shape == (4, 4)
    assert env.single_observation_space.contains(obs[0])
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert rew.shape == (4,) and term.dtype == bool and trunc.dtype == bool
    assert "tracking_lin_vel" in info["reward_terms"]
    env.close()


def test_vector_env_same_step_autoreset_reports_final_obs() -> None:
    cfg = EnvConfig.from_dict({"episode_length_s": 0.1, "noise": {"enabled": False}})  # 5 steps
    env = QuadrupedVectorEnv(3, cfg, seed=0)
    env.reset(seed=0)
    zeros = np.zeros((3, 12), dtype=np.float32)
    for _ in range(4):
        _, _, _, trunc, info = env.step(zeros)
        assert not trunc.any() and "final_obs" not in info
    obs, _, term, trunc, info = env.step(zeros)
    assert trunc.all() and not term.any()
    assert info["_final_obs"].all()
    assert all(f.shape == (48,) for f in info["final_obs"])
    assert np.all(info["final_info"]["episode_length"] == 5)
    # the returned observation already starts the next episode: zero last action, a fresh command
    np.testing.assert_array_equal(obs[:, 36:], 0.0)
    env.close()


def test_vector_env_reset_seed_is_reproducible() -> None:
    env = QuadrupedVectorEnv(2, EnvConfig(), seed=0)
    a, _ = env.reset(seed=11)
    b, _ = env.reset(seed=11)
    np.testing.assert_array_equal(a, b)
    env.close()


def test_single_env_in_sync_vector_env() -> None:
    cfg = EnvConfig.from_dict({"episode_length_s": 0.1})
    venv = gym.vector.SyncVectorEnv([lambda i=i: SingleQuadrupedEnv(cfg, seed=i) for i in range(3)])
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 48)
    done_seen = False
    for _ in range(7):
        obs, rew, term, trunc, _ = venv.step(venv.action_space.sample())
        assert obs.shape == (3, 48) and rew.shape == (3,)
        done_seen |= bool(trunc.any())
    assert done_seen
    venv.close()


def test_single_env_passes_gymnasium_checker() -> None:
    from gymnasium.utils.env_checker import check_env

    env = SingleQuadrupedEnv(EnvConfig(), seed=0)
    check_env(env, skip_render_check=True)
    env.close()


def test_vector_env_next_step_autoreset() -> None:
    mode = gym.vector.AutoresetMode.NEXT_STEP
    cfg = EnvConfig.from_dict({"episode_length_s": 0.1, "noise": {"enabled": False}})  # 5 steps
    env = QuadrupedVectorEnv(2, cfg, seed=0, autoreset_mode=mode)
    assert env.metadata["autoreset_mode"] == mode
    env.reset(seed=0)
    act = np.full((2, 12), 0.3, dtype=np.float32)
    for _ in range(4):
        env.step(act)
    obs, rew, term, trunc, _ = env.step(act)
    assert trunc.all()
    np.testing.assert_allclose(obs[:, 36:], 0.3, rtol=1e-6)  # the terminal observation
    obs, rew, term, trunc, _ = env.step(act)  # action ignored, reset observation returned
    assert not (term | trunc).any() and np.all(rew == 0.0)
    np.testing.assert_array_equal(obs[:, 36:], 0.0)
    assert np.all(env.sim.episode_step == 0)
    obs, rew, term, trunc, _ = env.step(act)  # a normal step again
    np.testing.assert_allclose(obs[:, 36:], 0.3, rtol=1e-6)
    assert np.all(env.sim.episode_step == 1)
    # Gymnasium's stateful observation wrappers accept this mode
    wrapped = gym.wrappers.vector.NormalizeObservation(env)
    wrapped.reset(seed=0)
    assert wrapped.step(act)[0].shape == (2, 48)
    env.close()


def test_vector_env_disabled_autoreset_with_mask() -> None:
    cfg = EnvConfig.from_dict({"episode_length_s": 0.04})  # 2 steps
    env = QuadrupedVectorEnv(3, cfg, seed=0, autoreset_mode="Disabled")
    env.reset(seed=0)
    zeros = np.zeros((3, 12), dtype=np.float32)
    env.step(zeros)
    _, _, _, trunc, _ = env.step(zeros)
    assert trunc.all()
    env.reset(options={"reset_mask": np.array([True, False, True])})
    np.testing.assert_array_equal(env.sim.episode_step, [0, 2, 0])
    env.close()


def test_record_episode_statistics_wrapper() -> None:
    cfg = EnvConfig.from_dict({"episode_length_s": 0.1})
    env = gym.wrappers.vector.RecordEpisodeStatistics(QuadrupedVectorEnv(2, cfg, seed=0))
    env.reset(seed=0)
    for _ in range(5):
        _, _, _, _, info = env.step(np.zeros((2, 12), dtype=np.float32))
    assert np.all(info["episode"]["l"] == 5)
    env.close()
