"""SMA phase 1's cost on this machine: one A2C window (30 control steps of the plastic SNN, 4 network steps each)
at a given number of robots -- collection (closed-loop forward, no graph) and the environment apart from the
update (the window re-run under autograd and its backward) -- and the peak memory of the process.

    python benchmarks/sma_phase.py                       # 256, 1,024 and 2,048 robots, one process each
    python benchmarks/sma_phase.py --robots 2048 --segment 0 --device cuda

Each size runs in its own process (peak RSS only grows), from the committed pre-trained SNN
(``policies/sma_nonplastic_cpu``) on the real environment, with randomisation on as in the phase; it prints a
JSON line per size: seconds of the network's collection forward, the env's steps, the update, samples/s of the
whole window and of each part, and the peak RSS (and on CUDA the peak allocated GPU memory).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def one(robots: int, segment: str, device: str, threads: int, windows: int) -> dict:
    import torch

    from snnspec.sim.config import EnvConfig
    from snnspec.train.experiment import load_experiment
    from snnspec.train.phase_run import PhaseRun  # noqa: F401  (import cost outside the timing)
    from snnspec.train.runner import configure_threads, phase_class

    configure_threads(threads)
    exp = load_experiment(ROOT / "specs" / "sma_quadruped.yaml", profile="cpu",
                          overrides=[f"phases.sma.num_envs={robots}", f"phases.sma.checkpoint_steps={segment}"])
    plan = exp.phase("sma")
    assert isinstance(plan.env, EnvConfig)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        run = phase_class("a2c")(plan, Path(tmp), seed=0, device=device, start_from=ROOT / "policies" / "sma_nonplastic_cpu",
                                 echo=lambda s: None)
        rows = []
        for _ in range(windows + 1):  # the first window warms the kernels and the allocator
            a = time.perf_counter()
            data, stats = run.collect()
            b = time.perf_counter()
            run.update(data)
            c = time.perf_counter()
            rows.append((b - a, stats["time/env_s"], c - b))
        run.env.close()
    rows = rows[1:]
    med = lambda xs: sorted(xs)[len(xs) // 2]  # noqa: E731
    collect, env, update = med([r[0] for r in rows]), med([r[1] for r in rows]), med([r[2] for r in rows])
    n = robots * plan.settings.bptt
    out = {"robots": robots, "segment": run.segment(min(robots, run.cfg.update_chunk or robots)), "update_chunk": run.cfg.update_chunk, "device": device, "threads": threads, "windows": windows,
           "collect_s": round(collect, 2), "of_which_env_s": round(env, 2), "update_s": round(update, 2),
           "samples_per_s": round(n / (collect + update)), "collect_samples_per_s": round(n / collect),
           "update_samples_per_s": round(n / update),
           "peak_rss_gb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, 2)}
    if device.startswith("cuda"):
        out["peak_cuda_gb"] = round(torch.cuda.max_memory_allocated() / 2**30, 2)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, nargs="*", default=[256, 1024, 2048])
    ap.add_argument("--segment", default="auto", help="checkpoint_steps of the update: auto, 0 (whole window) or N")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--windows", type=int, default=3, help="timed windows per size (median)")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.robots[0], args.segment, args.device, args.threads, args.windows)), flush=True)
        return
    for n in args.robots:
        cmd = [sys.executable, __file__, "--one", "--robots", str(n), "--segment", args.segment, "--device", args.device,
               "--threads", str(args.threads), "--windows", str(args.windows)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        line = r.stdout.strip().splitlines()[-1] if r.returncode == 0 and r.stdout.strip() else json.dumps(
            {"robots": n, "error": (r.stderr.strip().splitlines() or ["failed"])[-1]})
        print(line, flush=True)


if __name__ == "__main__":
    main()
