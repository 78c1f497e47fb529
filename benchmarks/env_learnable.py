"""Is the quadruped learnable straight ahead? rsl_rl's MLP PPO on the env until it walks a forward command.

    pip install rsl-rl-lib          # or: pip install -e '.[rl]'
    python benchmarks/env_learnable.py                          # 1,024 robots, 30 minutes at most
    python benchmarks/env_learnable.py --max-samples 8e6 --keep-going --save policies/mlp_a1_walk.pt
    python benchmarks/env_learnable.py --schedule fixed --ppo learning_rate=2e-3 --seed 2 --keep-going \
        --max-samples 6.2e6 --max-minutes 90     # walked at 4.92M samples and stayed walking (docs/training.md, S2)

The learner is rsl_rl's ``OnPolicyRunner`` with the legged_gym A1 setting: MLP actor and critic 512-256-128 ELU
with observation normalisation, PPO lr 1e-3 adaptive (desired KL 0.01), 24 steps per robot, 5 epochs x 4
minibatches, entropy 0.01, clip 0.2, gamma 0.99, lambda 0.95, grad norm 1.0; actor: the 48-dim observation,
critic: observation + privileged. The env is ``RslRlVecEnv`` over ``QuadrupedEnv(cfg=EnvConfig())`` unless
``--set`` overrides a field (``--set commands.heading_command=false``: dotted EnvConfig keys, YAML values).

Walk test every ``--eval-every`` iterations: 64 robots on another seed, command fixed to (0.5, 0, 0) for the
whole 10-s episode, no auto-reset, the deterministic policy, default sensor noise and reset perturbation; the
score is the mean trunk-frame forward velocity over the last 6 s. "Walks" = >= 0.35 m/s and no robot
terminated. Without ``--keep-going`` the run stops at its first walk. Prints one JSON line at the end.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from snnspec.sim.config import CommandConfig, EnvConfig
from snnspec.sim.env import QuadrupedEnv
from snnspec.sim.observations import quat_rotate_inverse
from snnspec.sim.rsl_rl_env import RslRlVecEnv, load_actor


def train_cfg(init_std: float = 1.0, schedule: str = "adaptive", ppo: list[str] | None = None,
              obs_normalization: bool = True) -> dict:
    """rsl_rl's runner config (legged_gym's A1 PPO); ``ppo``: ``key=value`` overrides of the algorithm section;
    ``obs_normalization=False``: the observation scales alone, as legged_gym's rsl_rl 1.x (no running mean/std)."""
    mlp = {"hidden_dims": [512, 256, 128], "activation": "elu", "obs_normalization": obs_normalization}
    cfg = {
        "num_steps_per_env": 24,
        "save_interval": 10**9,
        "obs_groups": dict(RslRlVecEnv.OBS_GROUPS),
        "actor": {
            "class_name": "MLPModel", **mlp,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": init_std, "std_type": "scalar"},
        },
        "critic": {"class_name": "MLPModel", **mlp},
        "algorithm": {
            "class_name": "PPO", "num_learning_epochs": 5, "num_mini_batches": 4, "clip_param": 0.2,
            "gamma": 0.99, "lam": 0.95, "value_loss_coef": 1.0, "entropy_coef": 0.01, "learning_rate": 1e-3,
            "max_grad_norm": 1.0, "use_clipped_value_loss": True, "schedule": schedule, "desired_kl": 0.01,
        },
        "multi_gpu": None,
        "check_for_nan": True,
    }
    for item in ppo or []:
        key, sep, raw = item.partition("=")
        if not sep or key not in cfg["algorithm"]:
            raise SystemExit(f"--ppo {item}: expected KEY=VALUE with KEY one of {', '.join(sorted(cfg['algorithm']))}")
        value, default = yaml.safe_load(raw), cfg["algorithm"][key]
        if isinstance(default, (int, float)) and not isinstance(default, bool) and isinstance(value, str):
            try:  # YAML reads 2e-3 (no dot) as a string
                value = type(default)(float(value)) if isinstance(default, float) else int(value)
            except ValueError:
                raise SystemExit(f"--ppo {item}: expected a number for {key}") from None
        cfg["algorithm"][key] = value
    return cfg


def env_config(overrides: list[str]) -> EnvConfig:
    """EnvConfig() with dotted ``key=value`` overrides (values parsed as YAML)."""
    data: dict = {}
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = yaml.safe_load(raw)
    return EnvConfig.from_dict(data)


def walk_test(policy: torch.nn.Module, base: EnvConfig, seed: int, robots: int = 64, seconds: float = 10.0,
              last: float = 6.0, command: tuple[float, float, float] = (0.5, 0.0, 0.0),
              terms: bool = False, **env_overrides: dict) -> dict:
    """Mean trunk-frame velocity over the last ``last`` s at a fixed command, no auto-reset; ``falls`` = robots
    that terminated at least once. ``terms``: also the per-step mean of every reward term as the env returns it (scale · dt included)."""
    data = {**base.to_dict(), "commands": CommandConfig.fixed(*command).__dict__}
    for key, value in env_overrides.items():
        data[key] = {**data[key], **value}
    cfg = EnvConfig.from_dict(data)
    env = QuadrupedEnv(robots, cfg, seed=seed, auto_reset=False)
    obs, priv = env.reset()
    steps = int(round(seconds / env.dt))
    tail = int(round(last / env.dt))
    vel, sums = [], {}
    with torch.inference_mode():
        for t in range(steps):
            obs, priv, reward, _, _, info = env.step(policy({"policy": obs, "privileged": priv}))
            if t >= steps - tail:
                vel.append(trunk_velocity(env))
                for k, v in {"total": reward, **info["reward_terms"]}.items():
                    sums[k] = sums.get(k, 0.0) + float(v.mean()) / tail
    falls = int(env.terminated_once.sum())
    env.close()
    v = np.mean(vel, axis=(0, 1))
    out = {"vx": round(float(v[0]), 4), "falls": falls}
    if terms:
        out.update(vy=round(float(v[1]), 4), terms={k: round(x, 5) for k, x in sums.items()})
    return out


PROBES: dict[str, dict] = {
    "forward_0.25": {"command": (0.25, 0.0, 0.0)},
    "forward_0.5": {"command": (0.5, 0.0, 0.0)},
    "forward_1.0": {"command": (1.0, 0.0, 0.0)},
    "forward_0.5_vy_0.2": {"command": (0.5, 0.2, 0.0)},
    "backward_0.5": {"command": (-0.5, 0.0, 0.0)},
    "forward_0.5_no_noise": {"command": (0.5, 0.0, 0.0), "noise": {"enabled": False}},
    "forward_0.5_exact_stand": {
        "command": (0.5, 0.0, 0.0), "reset": {"joint_pos_scale": [1.0, 1.0], "base_lin_vel": 0.0, "base_ang_vel": 0.0},
    },
    "stand_0": {"command": (0.0, 0.0, 0.0)},
}


def probe(path: Path, cfg: EnvConfig, seed: int) -> None:
    """Walk tests of a saved actor (a runner checkpoint or an actor-only one, as under policies/) under the PROBES
    variations, one JSON line each."""
    try:
        policy = load_actor(path)
    except (OSError, ValueError, RuntimeError, pickle.UnpicklingError) as exc:
        raise SystemExit(f"--probe {path}: {exc}") from None
    for name, kw in PROBES.items():
        print(json.dumps({"probe": name, **walk_test(policy, cfg, seed, terms=True, **kw)}), flush=True)


def trunk_velocity(env: QuadrupedEnv) -> np.ndarray:
    """(N, 3) noise-free trunk-frame linear velocity."""
    qpos, qvel = env.sim.qpos, env.sim.qvel
    return quat_rotate_inverse(qpos[:, 3:7], qvel[:, 0:3])


class StepTimer:
    """Wraps ``RslRlVecEnv.step`` to split an iteration into collection (env) and the rest."""

    def __init__(self, venv: RslRlVecEnv) -> None:
        self.seconds = 0.0
        self.reward = 0.0
        self.steps = 0
        inner = venv.step

        def step(actions: torch.Tensor):  # type: ignore[no-untyped-def]
            t = time.perf_counter()
            out = inner(actions)
            self.seconds += time.perf_counter() - t
            self.reward += float(out[1].mean())
            self.steps += 1
            return out

        venv.step = step  # type: ignore[method-assign]


def save_atomically(runner: object, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    runner.save(str(tmp))  # type: ignore[attr-defined]
    tmp.replace(path)


class TeeLog:
    def __init__(self, path: Path | None) -> None:
        self.f = open(path, "a") if path else None

    def __call__(self, rec: dict) -> None:
        line = json.dumps(rec)
        print(line, file=sys.stderr, flush=True)
        if self.f:
            self.f.write(line + "\n")
            self.f.flush()


def build_configs(args: argparse.Namespace) -> tuple[EnvConfig, EnvConfig]:
    """The training env's config (``--set``) and the walk test's (``--set``, then ``--eval-set``)."""
    cfg = env_config(args.overrides)
    eval_cfg = env_config(args.overrides + args.eval_overrides)
    cfg.nthread = eval_cfg.nthread = args.threads
    return cfg, eval_cfg


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-seed", type=int, default=12345)
    ap.add_argument("--eval-every", type=int, default=10, help="iterations between walk tests")
    ap.add_argument("--max-minutes", type=float, default=30.0)
    ap.add_argument("--max-samples", type=float, default=float("inf"))
    ap.add_argument("--keep-going", action="store_true", help="do not stop at the first walk")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--init-std", type=float, default=1.0, help="initial action noise std (legged_gym: 1.0)")
    ap.add_argument("--no-obs-norm", action="store_true",
                    help="no empirical observation normalisation (legged_gym's rsl_rl 1.x: the scales alone)")
    ap.add_argument("--schedule", choices=("adaptive", "fixed"), default="adaptive",
                    help="learning rate: adaptive to KL 0.01 (legged_gym) or fixed at 1e-3")
    ap.add_argument("--ppo", action="append", default=[], metavar="KEY=VALUE",
                    help="override a PPO setting, e.g. --ppo num_mini_batches=8 --ppo learning_rate=5e-4")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--eval-set", dest="eval_overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a field for the walk test only, after --set (e.g. train with randomised Kp, "
                         "test at the nominal one: --set randomization.kp.enabled=true "
                         "--eval-set randomization.kp.enabled=false)")
    ap.add_argument("--save", type=Path, default=None, help="write the final actor (rsl_rl checkpoint) here")
    ap.add_argument("--log", type=Path, default=None, help="append per-evaluation JSON lines here")
    ap.add_argument("--resume", type=Path, default=None, metavar="CKPT",
                    help="continue from a checkpoint of --save (actor, critic, optimizer; samples count from it)")
    ap.add_argument("--probe", type=Path, default=None, metavar="CKPT",
                    help="no training: walk tests of a saved actor at several commands, noise and reset settings")
    return ap


def main() -> None:
    args = parser().parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)

    from rsl_rl.runners import OnPolicyRunner

    cfg, eval_cfg = build_configs(args)
    if args.probe:
        probe(args.probe, eval_cfg, args.eval_seed)
        return
    venv = RslRlVecEnv(args.num_envs, cfg, seed=args.seed)
    learner = train_cfg(args.init_std, args.schedule, args.ppo, not args.no_obs_norm)
    runner = OnPolicyRunner(venv, learner, log_dir=None, device="cpu")
    done_before = 0
    if args.resume:
        runner.load(str(args.resume))
        done_before = int(json.loads(args.resume.with_suffix(".json").read_text())["iterations"]) if args.resume.with_suffix(".json").exists() else 0
    timer = StepTimer(venv)
    log = TeeLog(args.log)
    per_iter = args.num_envs * 24
    curve: list[dict] = []
    first_walk = None
    t0 = time.perf_counter()
    collect_s: list[float] = []
    update_s: list[float] = []
    it = done_before
    while True:
        a = time.perf_counter()
        env_s0 = timer.seconds
        runner.learn(1, init_at_random_ep_len=(it == done_before))
        total = time.perf_counter() - a
        it += 1
        collect_s.append(timer.seconds - env_s0)
        update_s.append(total - collect_s[-1])
        samples = it * per_iter
        minutes = (time.perf_counter() - t0) / 60
        if it % args.eval_every == 0:
            res = walk_test(runner.get_inference_policy(), eval_cfg, args.eval_seed)
            runner.alg.train_mode()
            walks = res["vx"] >= 0.35 and res["falls"] == 0
            rec = {"iteration": it, "samples": samples, "minutes": round(minutes, 2), **res, "walks": walks,
                   "reward_per_step": round(timer.reward / max(timer.steps, 1), 5)}
            timer.reward, timer.steps = 0.0, 0
            curve.append(rec)
            log(rec)
            if args.save:
                save_atomically(runner, args.save)
                args.save.with_suffix(".json").write_text(json.dumps({"iterations": it, "samples": samples, **rec}) + "\n")
            if walks and first_walk is None:
                first_walk = rec
                if not args.keep_going:
                    break
        if minutes >= args.max_minutes or samples >= args.max_samples:
            break
    if args.save:
        save_atomically(runner, args.save)
        last = {"iterations": it, "samples": it * per_iter, **(curve[-1] if curve and curve[-1]["iteration"] == it else {})}
        args.save.with_suffix(".json").write_text(json.dumps(last) + "\n")
    stays = first_walk is not None and all(r["walks"] for r in curve if r["iteration"] >= first_walk["iteration"])
    print(json.dumps({
        "walks": first_walk is not None,
        "samples_to_walk": first_walk["samples"] if first_walk else None,
        "minutes_to_walk": first_walk["minutes"] if first_walk else None,
        "stays_walking": stays,
        "iterations": it, "samples": it * per_iter, "minutes": round((time.perf_counter() - t0) / 60, 2),
        "env_s_per_iteration": round(float(np.median(collect_s)), 3),
        "rest_s_per_iteration": round(float(np.median(update_s)), 3),
        "curve": [[r["samples"], round(r["vx"], 3), r["falls"]] for r in curve],
        "num_envs": args.num_envs, "overrides": args.overrides, "eval_overrides": args.eval_overrides,
        "schedule": args.schedule, "ppo": args.ppo,
        "obs_normalization": not args.no_obs_norm,
    }))
    venv.close()


if __name__ == "__main__":
    main()
