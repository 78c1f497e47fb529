"""Closed-loop latency of one ``model.step`` (T = 1, no gradients): what a rollout pays per control step.

    python benchmarks/torch_step.py                       # specs/sma.yaml, CPU, 2 threads, B 1 64 256 1024
    python benchmarks/torch_step.py --batch 256 2048 --spec specs/sma_nonplastic.yaml
    python benchmarks/torch_step.py --device cuda

Each batch size: ``--warmup`` untimed steps, then ``--steps`` timed ones, the state fed back as a rollout does
(every tenth step a third of the rows reset with ``reset_rows``, as robots fall); prints the median and the
10th/90th percentiles in ms and the minor page faults per step, and ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", type=Path, default=ROOT / "specs" / "sma.yaml", help="the network (default specs/sma.yaml)")
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 64, 256, 1024], help="batch sizes (default 1 64 256 1024)")
    ap.add_argument("--steps", type=int, default=200, help="timed steps per batch size (default 200)")
    ap.add_argument("--warmup", type=int, default=30, help="untimed steps first (default 30)")
    ap.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    ap.add_argument("--device", default="cpu", help="cpu (default) or cuda")
    args = ap.parse_args()

    import torch

    import snnspec

    if args.device.startswith("cuda") and not torch.cuda.is_available():
        sys.exit("--device cuda: torch sees no CUDA device")
    torch.set_num_threads(args.threads)
    model = snnspec.load(args.spec, device=args.device)
    sizes = {name: ((meta["size"],) if meta.get("history", 1) == 1 else (meta["history"], meta["size"]))
             for name, meta in model.META["inputs"].items()}
    sync = torch.cuda.synchronize if args.device.startswith("cuda") else (lambda: None)
    print(f"{args.spec.name}, torch {torch.__version__}, {args.device}, {torch.get_num_threads()} threads")
    print(f"{'batch':>6s} {'median ms':>10s} {'p10':>8s} {'p90':>8s} {'faults/step':>12s}")
    rows = []
    g = torch.Generator().manual_seed(0)
    for B in args.batch:
        x = {k: torch.randn(B, *n, generator=g).to(args.device) for k, n in sizes.items()}
        done = torch.zeros(B, dtype=torch.bool, device=args.device)
        done[: max(1, B // 3)] = True
        state = model.init_state(B)
        times = []
        with torch.no_grad():
            for i in range(args.warmup + args.steps):
                if i == args.warmup:
                    faults0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
                sync()
                t0 = time.perf_counter()
                out, state = model.step(x, state)
                if i % 10 == 9:
                    state = model.reset_rows(state, done)
                sync()
                if i >= args.warmup:
                    times.append((time.perf_counter() - t0) * 1e3)
        faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults0) / args.steps
        q = statistics.quantiles(times, n=10)
        row = {"batch": B, "median_ms": round(statistics.median(times), 3), "p10_ms": round(q[0], 3),
               "p90_ms": round(q[-1], 3), "faults_per_step": round(faults, 1)}
        rows.append(row)
        print(f"{B:6d} {row['median_ms']:10.3f} {row['p10_ms']:8.3f} {row['p90_ms']:8.3f} {row['faults_per_step']:12.1f}")
    print(json.dumps({"spec": str(args.spec.relative_to(ROOT)) if args.spec.is_relative_to(ROOT) else str(args.spec),
                      "device": args.device, "threads": torch.get_num_threads(), "rows": rows}))


if __name__ == "__main__":
    main()
