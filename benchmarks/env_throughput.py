"""Control steps per second of the batched quadruped environment against the physics limit and Gymnasium.

    python benchmarks/env_throughput.py [--num-envs 1024] [--threads 2] [--steps 50] [--rounds 6]
                                        [--gym-steps 20] [--terrain flat|paper|table1] [--no-randomize]

In one run, with the same models (all four Table 1 randomisations on unless --no-randomize):

1. env: ``QuadrupedEnv`` (torch tensors in and out), random actions U(-1, 1), observations, noise, rewards,
   terminations and auto-resets computed every control step;
2. physics limit: the env's own models stepped by ONE ``mujoco.rollout`` call over all control steps of a
   round (no Python per step; the controls precomputed with each robot's gains), from the env's current
   state; physics steps/s / decimation. For reference also the same physics with one ``rollout`` call per
   control step and nothing else;
3. gym: ``gymnasium.vector.SyncVectorEnv`` of ``num_envs`` single-robot ``SingleQuadrupedEnv``s.

1 and 2 alternate in short rounds and the best round of each counts, because the machine's CPUs may be
shared with other work; rates per CPU-second of this process (all threads) are printed too, as a
load-insensitive cross-check. Prints each measurement, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable

import numpy as np


def timed(fn: Callable[[], None], work: float) -> tuple[float, float]:
    """(work per wall second, work per CPU second of this process) of ``fn()``."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    w1, c1 = time.perf_counter(), time.process_time()
    return work / max(w1 - w0, 1e-9), work / max(c1 - c0, 1e-9)


class EnvBench:
    def __init__(self, env) -> None:
        import torch

        self.env = env
        self.gen = torch.Generator().manual_seed(0)

    def run(self, steps: int) -> tuple[float, float]:
        import torch

        env, n = self.env, self.env.num_envs

        def loop() -> None:
            for _ in range(steps):
                env.step(torch.rand(n, 12, generator=self.gen) * 2 - 1)

        return timed(loop, n * steps)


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


class PhysicsBench:
    """The env's models stepped by ``mujoco.rollout`` alone, from the env's current state."""

    def __init__(self, sim, steps: int, nthread: int) -> None:
        import mujoco
        import mujoco.rollout

        self.sim, self.steps = sim, steps
        n, dec, lay = sim.num_envs, sim.decimation, sim.layout
        self.rng = np.random.default_rng(1)
        self.datas = [mujoco.MjData(sim.base_model) for _ in range(nthread)]
        self.ro = mujoco.rollout.Rollout(nthread=nthread)
        self.out_s = np.empty((n, steps * dec, lay.nstate))
        self.out_sd = np.empty((n, steps * dec, lay.nsensor))
        self.o_s = np.empty((n, dec, lay.nstate))
        self.o_sd = np.empty((n, dec, lay.nsensor))
        self.warm = np.zeros((n, sim.base_model.nv))

    def run(self) -> tuple[tuple[float, float], tuple[float, float]]:
        sim, steps, dec, n = self.sim, self.steps, self.sim.decimation, self.sim.num_envs
        ctrl = _controls(sim, self.rng.uniform(-1, 1, (n, steps, 12)))
        state0 = sim.state.copy()

        def long() -> None:
            self.ro.rollout(sim.models, self.datas, state0, ctrl, skip_checks=True, nstep=steps * dec,
                            initial_warmstart=self.warm, state=self.out_s, sensordata=self.out_sd)

        def per_step() -> None:
            s = state0.copy()
            for k in range(steps):
                c = np.ascontiguousarray(ctrl[:, k * dec:(k + 1) * dec])
                self.ro.rollout(sim.models, self.datas, s, c, skip_checks=True, nstep=dec,
                                initial_warmstart=self.warm, state=self.o_s, sensordata=self.o_sd)
                s[:] = self.o_s[:, -1]

        return timed(long, n * steps), timed(per_step, n * steps)

    def close(self) -> None:
        self.ro.close()


def bench_gym(cfg, num_envs: int, steps: int) -> tuple[float, float]:
    import gymnasium as gym

    from snnspec.sim.gym_adapter import SingleQuadrupedEnv

    venv = gym.vector.SyncVectorEnv(
        [lambda i=i: SingleQuadrupedEnv(cfg, seed=i) for i in range(num_envs)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    venv.reset(seed=0)
    rng = np.random.default_rng(2)
    venv.step(rng.uniform(-1, 1, (num_envs, 12)).astype(np.float32))

    def loop() -> None:
        for _ in range(steps):
            venv.step(rng.uniform(-1, 1, (num_envs, 12)).astype(np.float32))

    rates = timed(loop, num_envs * steps)
    venv.close()
    return rates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=50, help="control steps per round for the env and the limit")
    ap.add_argument("--rounds", type=int, default=6)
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
        name: {"enabled": True} for name in ("motor_gain", "kp", "kd", "friction")  # Table 1 ranges
    }
    cfg = EnvConfig.from_dict(
        {"nthread": args.threads, "randomization": rand, "terrain": {"preset": args.terrain, "seed": 0}}
    )
    env = QuadrupedEnv(args.num_envs, cfg, seed=0)
    env.reset()
    print(f"{args.num_envs} robots, {args.threads} threads, {len(env.sim.bank)} friction models, {args.terrain} "
          f"ground, {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}")

    eb = EnvBench(env)
    pb = PhysicsBench(env.sim, args.steps, args.threads)
    eb.run(args.warmup)
    envs, limits, per_steps = [], [], []
    for rep in range(args.rounds):
        envs.append(eb.run(args.steps))
        lim, per = pb.run()
        limits.append(lim)
        per_steps.append(per)
        print(f"round {rep}: env {envs[-1][0]:7.0f}  physics limit {lim[0]:7.0f}  rollout per step, no env "
              f"{per[0]:7.0f}  control steps/s   (per CPU-s: {envs[-1][1]:6.0f} {lim[1]:6.0f} {per[1]:6.0f})")
    pb.close()
    env.close()
    best = lambda xs, k: max(x[k] for x in xs)  # noqa: E731
    env_rate, limit, per_step = best(envs, 0), best(limits, 0), best(per_steps, 0)
    env_cpu, limit_cpu = best(envs, 1), best(limits, 1)
    print(f"env (torch API, obs + rewards + resets):   {env_rate:10.0f} control steps/s (best of {args.rounds})")
    print(f"physics limit (one long mujoco.rollout):   {limit:10.0f} control steps/s "
          f"({limit * env.sim.decimation:.0f} physics steps/s)")
    print(f"rollout once per control step, no env:     {per_step:10.0f} control steps/s")
    print(f"per CPU-second: env {env_cpu:.0f}, physics limit {limit_cpu:.0f} (ratio {env_cpu / limit_cpu:.3f})")

    gym_envs = args.gym_envs or args.num_envs
    gym_rate, gym_cpu = bench_gym(cfg, gym_envs, args.gym_steps)
    print(f"gymnasium SyncVectorEnv ({gym_envs} single envs): {gym_rate:10.0f} control steps/s "
          f"({gym_cpu:.0f} per CPU-s)")

    print(json.dumps({
        "env_steps_s": round(env_rate, 1),
        "physics_limit_steps_s": round(limit, 1),
        "ratio_to_limit": round(env_rate / limit, 3),
        "gym_sync_steps_s": round(gym_rate, 1),
        "ratio_to_gym": round(env_rate / gym_rate, 2),
        "rollout_per_step_steps_s": round(per_step, 1),
        "ratio_to_limit_cpu": round(env_cpu / limit_cpu, 3),
        "num_envs": args.num_envs,
        "threads": args.threads,
        "terrain": args.terrain,
    }))


if __name__ == "__main__":
    main()
