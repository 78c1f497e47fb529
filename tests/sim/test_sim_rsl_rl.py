"""The rsl_rl adapter: VecEnv interface, observation groups, time-outs, episode_length_buf, a real runner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("tensordict")

from snnspec.sim.config import EnvConfig  # noqa: E402
from snnspec.sim.rsl_rl_env import RslRlVecEnv, load_actor  # noqa: E402


def test_observation_groups_and_step() -> None:
    env = RslRlVecEnv(4, EnvConfig(), seed=0)
    obs = env.get_observations()
    assert obs["policy"].shape == (4, 48) and obs["privileged"].shape == (4, 4)
    assert env.num_actions == 12 and env.max_episode_length == 1000
    obs2, rew, dones, extras = env.step(torch.zeros(4, 12))
    assert rew.shape == (4,) and dones.shape == (4,) and extras["time_outs"].shape == (4,)
    assert set(extras["log"]) >= {"/reward/tracking_lin_vel", "/reward/feet_air_time"}
    assert env.get_observations() is obs2
    env.close()


def test_episode_length_buf_drives_time_outs() -> None:
    env = RslRlVecEnv(3, EnvConfig(), seed=0)
    env.step(torch.zeros(3, 12))
    np.testing.assert_array_equal(env.episode_length_buf.numpy(), [1, 1, 1])
    env.episode_length_buf = torch.tensor([0, 999, 5])  # what rsl_rl's init_at_random_ep_len writes
    _, _, dones, extras = env.step(torch.zeros(3, 12))
    np.testing.assert_array_equal(extras["time_outs"].numpy(), [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(dones.numpy(), [0, 1, 0])
    np.testing.assert_array_equal(env.episode_length_buf.numpy(), [1, 0, 6])  # robot 1 was reset
    env.close()


def test_on_policy_runner_trains_on_the_adapter(tmp_path) -> None:
    runners = pytest.importorskip("rsl_rl.runners")
    env = RslRlVecEnv(8, EnvConfig(), seed=0)
    mlp = {"class_name": "MLPModel", "hidden_dims": [32, 32], "activation": "elu", "obs_normalization": True}
    cfg = {
        "num_steps_per_env": 6, "save_interval": 100, "obs_groups": dict(RslRlVecEnv.OBS_GROUPS),
        "actor": {**mlp, "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 1.0}},
        "critic": dict(mlp),
        "algorithm": {"class_name": "PPO", "num_learning_epochs": 1, "num_mini_batches": 2},
        "multi_gpu": None,
    }
    runner = runners.OnPolicyRunner(env, cfg, log_dir=None, device="cpu")
    assert runner.alg.critic.obs_dim == 52  # the critic sees observation + privileged
    before = [p.detach().clone() for p in runner.alg.actor.parameters()]
    runner.learn(2, init_at_random_ep_len=True)
    after = list(runner.alg.actor.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after))
    policy = runner.get_inference_policy()
    act = policy(env.get_observations())
    assert act.shape == (8, 12) and torch.isfinite(act).all()
    # the saved actor loads without rsl_rl and acts identically
    runner.save(str(tmp_path / "model.pt"))
    actor = load_actor(tmp_path / "model.pt")
    obs = env.get_observations()
    torch.testing.assert_close(actor(obs["policy"]), policy(obs), rtol=0, atol=0)
    env.close()


def test_load_actor_rejects_other_files(tmp_path) -> None:
    torch.save({"weights": torch.zeros(3)}, tmp_path / "x.pt")
    with pytest.raises(ValueError, match="rsl_rl"):
        load_actor(tmp_path / "x.pt")


def _env_learnable():  # type: ignore[no-untyped-def]
    """benchmarks/env_learnable.py as a module (benchmarks/ is not a package)."""
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "env_learnable.py"
    spec = importlib.util.spec_from_file_location("env_learnable", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_env_learnable_ppo_overrides_are_typed() -> None:
    """``benchmarks/env_learnable.py --ppo``: numbers YAML reads as strings (``2e-3``) reach rsl_rl as numbers of
    the default's type; an unknown key or a non-number is refused with the accepted keys / the key named."""
    mod = _env_learnable()
    algo = mod.train_cfg(schedule="fixed", ppo=["learning_rate=2e-3", "num_mini_batches=8", "clip_param=0.1"])["algorithm"]
    assert algo["learning_rate"] == 0.002 and isinstance(algo["learning_rate"], float)
    assert algo["num_mini_batches"] == 8 and isinstance(algo["num_mini_batches"], int)
    assert algo["clip_param"] == 0.1 and algo["schedule"] == "fixed"
    with pytest.raises(SystemExit, match="learning_rate"):
        mod.train_cfg(ppo=["learning_rate=fast"])
    with pytest.raises(SystemExit, match="num_mini_batches"):
        mod.train_cfg(ppo=["minibatches=8"])


def test_env_learnable_eval_overrides_come_last() -> None:
    """``--eval-set`` is applied after ``--set`` for the walk test: train with randomised Kp, test at the
    nominal one."""
    mod = _env_learnable()
    args = mod.parser().parse_args([
        "--eval-set", "randomization.kp.enabled=false", "--set", "randomization.kp.enabled=true",
        "--set", "commands.lin_vel_x=[-0.5, 1.0]", "--threads", "1",
    ])
    cfg, test = mod.build_configs(args)
    assert cfg.randomization.kp.enabled and not test.randomization.kp.enabled
    assert tuple(test.commands.lin_vel_x) == tuple(cfg.commands.lin_vel_x) == (-0.5, 1.0)
    assert cfg.nthread == test.nthread == 1
