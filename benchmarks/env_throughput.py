"""Control steps per second of the batched quadruped environment against the physics limit and Gymnasium.

    python benchmarks/env_throughput.py [--num-envs 1024] [--threads 2] [--steps 50] [--rounds 5] [--gym-steps 20]

In one run, with the same models (all four Table 1 randomisations on unless --no-randomize):

1. env: ``QuadrupedEnv`` (torch tensors in and out), random actions U(-1, 1), observations, noise, rewards,
   terminations and auto-resets computed every control step;
2. physics limit: the env's own models stepped by ONE ``mujoco.rollout`` call over all control steps (no
   Python per step; the controls precomputed with each robot's gains), physics steps/s / decimation;
   also, for reference, the same physics with one ``rollout`` call per control step and nothing else;
3. gym: ``gymnasium.vector.SyncVectorEnv`` of ``num_envs`` single-robot ``SingleQuadrupedEnv``s.

Prints each measurement, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np


_GEN = None


def bench_env(env, steps: int, warmup: int) -> float:
    import torch

    global _GEN
    gen = _GEN = _GEN if _GEN is not None else torch.Generator().manual_seed(0)
    n = env.num_envs
    for _ in range(warmup):
        env.step(torch.rand(n, 12, generator=gen) * 2 - 1)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(torch.rand(n, 12, generator=gen) * 2 - 1)
    return n * steps / max(time.perf_counter() - t0, 1e-9)


def _controls(sim, actions: np.ndarray) -> np.ndarray:
    """(N, T * decimation, 36) control vectors for actions (N, T, 12) with each robot's g, Kp, Kd."""
    c = sim.cfg.control
    g, kp, kd = (sim.params[:, k][:, None, None] for k in range(3))
    n, t, _ = actions.shape
    ctrl = np.empty((n, t, 36))
    ctrl[:, :, 0:12] = g * kp * (sim._q0 + c.action_scale * actions)
    ctrl[:, :, 12:24] = g * kp
    ctrl[:, :, 24:36] = g * kd
    return np.ascontiguousarray(np.repeat(ctrl, c.decimation, axis=1))


def bench_physics_limit(sim, steps: int, nthread: int) -> tuple[float, float]:
    """(control steps/s of one long rollout, control steps/s of one rollout call per control step)."""
    import mujoco
    import mujoco.rollout

    n, dec = sim.num_envs, sim.decimation
    rng = np.random.default_rng(1)
    ctrl = _controls(sim, rng.uniform(-1, 1, (n, steps, 12)))
    state0 = sim.state.copy()
    datas = [mujoco.MjData(sim.base_model) for _ in range(nthread)]
    lay = sim.layout
    out_s = np.empty((n, steps * dec, lay.nstate))
    out_sd = np.empty((n, steps * dec, lay.nsensor))
    warm = np.zeros((n, sim.base_model.nv))
    with mujoco.rollout.Rollout(nthread=nthread) as ro:
        ro.rollout(sim.models, datas, state0, ctrl[:, :dec].copy(), skip_checks=True, nstep=dec,
                   initial_warmstart=warm, state=out_s[:, :dec], sensordata=out_sd[:, :dec])  # warm-up
        t0 = time.perf_counter()
        ro.rollout(sim.models, datas, state0, ctrl, skip_checks=True, nstep=steps * dec,
                   initial_warmstart=warm, state=out_s, sensordata=out_sd)
        long_rate = n * steps / (time.perf_counter() - t0)

        s = state0.copy()
        o_s = np.empty((n, dec, lay.nstate))
        o_sd = np.empty((n, dec, lay.nsensor))
        t0 = time.perf_counter()
        for k in range(steps):
            c = np.ascontiguousarray(ctrl[:, k * dec:(k + 1) * dec])
            ro.rollout(sim.models, datas, s, c, skip_checks=True, nstep=dec, initial_warmstart=warm,
                       state=o_s, sensordata=o_sd)
            s[:] = o_s[:, -1]
        per_step_rate = n * steps / (time.perf_counter() - t0)
    return long_rate, per_step_rate


def bench_gym(cfg, num_envs: int, steps: int) -> float:
    import gymnasium as gym

    from snnspec.sim.gym_adapter import SingleQuadrupedEnv

    venv = gym.vector.SyncVectorEnv(
        [lambda i=i: SingleQuadrupedEnv(cfg, seed=i) for i in range(num_envs)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    venv.reset(seed=0)
    rng = np.random.default_rng(2)
    venv.step(rng.uniform(-1, 1, (num_envs, 12)).astype(np.float32))
    t0 = time.perf_counter()
    for _ in range(steps):
        venv.step(rng.uniform(-1, 1, (num_envs, 12)).astype(np.float32))
    rate = num_envs * steps / (time.perf_counter() - t0)
    venv.close()
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=50, help="control steps per round for the env and the limit")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--gym-envs", type=int, default=None, help="single-robot envs in the SyncVectorEnv (default num-envs)")
    ap.add_argument("--gym-steps", type=int, default=20)
    ap.add_argument("--no-randomize", action="store_true", help="nominal parameters instead of Table 1 ranges")
    ap.add_argument("--terrain", default="flat", choices=["flat", "paper", "table1"])
    args = ap.parse_args()

    import torch

    torch.set_num_threads(args.threads)
    from snnspec.sim.config import EnvConfig
    from snnspec.sim.env import QuadrupedEnv

    rand = {} if args.no_randomize else {
        name: {"enabled": True, "low": lo, "high": hi}
        for name, lo, hi in (("motor_gain", 0.8, 1.2), ("kp", 12.5, 37.5), ("kd", 0.25, 0.75), ("friction", 0.1, 2.75))
    }
    cfg = EnvConfig.from_dict({"nthread": args.threads, "randomization": rand, "terrain": {"preset": args.terrain, "seed": 0}})
    env = QuadrupedEnv(args.num_envs, cfg, seed=0)
    env.reset()
    print(f"{args.num_envs} robots, {args.threads} threads, {len(env.sim.bank)} friction models, {args.terrain} ground, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")

    # interleaved in short rounds, each timed from the env's current state, best of each: the two sides see
    # the same robot states and the same machine load (the CPUs may be shared with other work)
    bench_env(env, 0, args.warmup)
    env_rates, limits, per_steps = [], [], []
    for rep in range(args.rounds):
        env_rates.append(bench_env(env, args.steps, 0))
        lim, per = bench_physics_limit(env.sim, args.steps, args.threads)
        limits.append(lim)
        per_steps.append(per)
        print(f"round {rep}: env {env_rates[-1]:8.0f}   physics limit {lim:8.0f} ({lim * env.sim.decimation:.0f} "
              f"physics steps/s)   rollout per control step, no env {per:8.0f}   control steps/s")
    env_rate, limit, per_step = max(env_rates), max(limits), max(per_steps)
    print(f"env (torch API, obs + rewards + resets):   {env_rate:10.0f} control steps/s (best of {args.rounds})")
    print(f"physics limit (one long mujoco.rollout):   {limit:10.0f} control steps/s (best of {args.rounds})")
    print(f"rollout once per control step, no env:     {per_step:10.0f} control steps/s (best of {args.rounds})")
    env.close()

    gym_envs = args.gym_envs or args.num_envs
    gym_rate = bench_gym(cfg, gym_envs, args.gym_steps)
    print(f"gymnasium SyncVectorEnv ({gym_envs} single envs): {gym_rate:10.0f} control steps/s")

    print(json.dumps({
        "env_steps_s": round(env_rate, 1),
        "physics_limit_steps_s": round(limit, 1),
        "ratio_to_limit": round(env_rate / limit, 3),
        "gym_sync_steps_s": round(gym_rate, 1),
        "ratio_to_gym": round(env_rate / gym_rate, 2),
        "rollout_per_step_steps_s": round(per_step, 1),
        "num_envs": args.num_envs,
        "threads": args.threads,
        "terrain": args.terrain,
    }))


if __name__ == "__main__":
    main()
