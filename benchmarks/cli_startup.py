"""Cold-process wall time of `snnspec validate` and `snnspec compile` on the SMA spec (goal: <= 1 s each).

    python benchmarks/cli_startup.py [--runs 7]

Each run is a fresh interpreter through the installed console script; prints the median and the spread,
then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr}")
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--spec", default="specs/sma.yaml")
    args = ap.parse_args()
    exe = shutil.which("snnspec") or sys.exit("the snnspec console script is not installed (pip install -e .)")
    out = tempfile.mkdtemp(prefix="snnspec-bench-")
    results = {}
    for name, cmd in (("validate", [exe, "validate", args.spec]), ("compile", [exe, "compile", args.spec, "-o", out])):
        wall(cmd)  # warm the file-system cache, not the interpreter
        times = [wall(cmd) for _ in range(args.runs)]
        med = statistics.median(times)
        results[f"{name}_s"] = round(med, 3)
        print(f"{name:8s} median {med * 1000:6.0f} ms  (min {min(times) * 1000:.0f}, max {max(times) * 1000:.0f}, {args.runs} runs)")
    results["graphviz"] = shutil.which("dot") is not None
    print(json.dumps(results))


if __name__ == "__main__":
    main()
