"""Fixed-point NumPy backend vs a float64 NumPy evaluation of the same network, in the same run.

    python benchmarks/fixed_backend.py [--spec specs/sma.yaml] [--repeats 3]

Both are generated from the same spec by ``backends/fixed`` (``mode="fixed"`` and ``mode="float"``): the
SMA network with its plastic projection and the host-side ANN modules (mu, critic), stepped closed-loop one
step at a time. Steps/s at batch 1 and 256 (best of ``--repeats``, interleaved so that both modes see the
same machine load); the last line is JSON with the batch-256 numbers and the ratio fixed / float.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import snnspec

ROOT = Path(__file__).resolve().parents[1]


def steps_per_s(model, batch: int, steps: int, seed: int = 0) -> float:
    gen = np.random.default_rng(seed)
    X = [{name: gen.standard_normal((batch, meta["size"]) if meta["history"] == 1 else (batch, meta["history"], meta["size"]))
          for name, meta in model.META["inputs"].items()} for _ in range(8)]
    st = model.init_state(batch)
    for k in range(3):
        _, st = model.step(X[k % 8], st)
    t0 = time.perf_counter()
    for k in range(steps):
        _, st = model.step(X[k % 8], st)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(ROOT / "specs" / "sma.yaml"))
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    fixed = snnspec.load(args.spec, backend="fixed")
    ref = snnspec.load(args.spec, backend="fixed", mode="float")
    ref.load_tensors(fixed.dequantised())
    results = {}
    for batch, steps in ((1, 400), (256, 20)):
        best = {"fixed": 0.0, "float": 0.0}
        for _ in range(args.repeats):
            for name, m in (("fixed", fixed), ("float", ref)):
                best[name] = max(best[name], steps_per_s(m, batch, steps))
        results[batch] = best
        print(f"batch {batch:>4}: fixed {best['fixed']:9.1f} steps/s   float64 {best['float']:9.1f} steps/s   "
              f"ratio {best['fixed'] / best['float']:.2f}")
    b256 = results[256]
    print(json.dumps({"spec": Path(args.spec).name, "batch": 256, "fixed_steps_s": round(b256["fixed"], 2),
                      "float_steps_s": round(b256["float"], 2), "ratio": round(b256["fixed"] / b256["float"], 3),
                      "batch1": {"fixed_steps_s": round(results[1]["fixed"], 1), "float_steps_s": round(results[1]["float"], 1),
                                 "ratio": round(results[1]["fixed"] / results[1]["float"], 3)}}))


if __name__ == "__main__":
    main()
