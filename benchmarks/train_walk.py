"""Who walks first on this machine: rsl_rl's MLP PPO or the spiking policy of ``snnspec train --profile cpu``?

    pip install rsl-rl-lib                       # or: pip install -e '.[rl]'
    python benchmarks/train_walk.py              # each contender until it walks or 30 minutes, one after the other
    python benchmarks/train_walk.py --only snn --set phases.distill.epochs=3       # one contender, a variant

The contenders run one after the other (on 2 cores, running them at once would halve both), each in its own
process: rsl_rl through ``benchmarks/env_learnable.py`` (1,024 robots, 24 steps, the legged_gym config; its walk
test is 10 s long, the last 6 s scored) and the snnspec trainer on ``specs/sma_quadruped.yaml``'s cpu profile,
phases ``distill`` (DAgger from ``policies/mlp_a1_walk.pt``) then ``pretrain`` (PPO), each until it walks (its
walk test: 20 s, scored after 4 s). The SNN's time includes the distillation; the teacher's own training (run H
of docs/training.md, 44 min) is not repeated here. ``--set`` values go to snnspec (experiment keys) and, for ``env.*`` keys, to the MLP
too, so both train on the same environment. Prints one JSON line: per contender samples and wall minutes to
"walks" (null if it did not), its collection and update seconds per iteration and samples/s, and
``snn_vs_mlp_wall`` (wall minutes to walk, SNN over MLP; null unless both walked; where only the SNN walked,
``snn_vs_mlp_wall_at_most`` bounds it by the MLP's whole budget). Goal: <= 1.0. ``--device`` reaches the
snnspec trainer only (the rsl_rl side runs on the CPU).
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_mlp(minutes: float, env_sets: list[str], device: str) -> dict:
    cmd = [sys.executable, str(ROOT / "benchmarks" / "env_learnable.py"), "--max-minutes", str(minutes)]
    for s in env_sets:
        cmd += ["--set", s.removeprefix("env.")]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        return {"error": (out.stderr or out.stdout)[-2000:]}
    r = json.loads(lines[-1])
    per_iteration = r["samples"] / max(r["iterations"], 1)
    return {"walks": r["walks"], "samples_to_walk": r["samples_to_walk"], "minutes_to_walk": r["minutes_to_walk"],
            "samples": r["samples"], "minutes": r["minutes"], "collect_s_per_iteration": r["env_s_per_iteration"],
            "update_s_per_iteration": r["rest_s_per_iteration"],
            "samples_per_s": samples_per_s(per_iteration, r["env_s_per_iteration"], r["rest_s_per_iteration"]),
            "curve": r["curve"]}


def samples_per_s(per_iteration: float, collect_s: float, update_s: float) -> dict:
    """Throughput of collection and update apart, and of the whole iteration."""
    rate = lambda s: round(per_iteration / s) if s > 0 else None  # noqa: E731
    return {"collection": rate(collect_s), "update": rate(update_s), "overall": rate(collect_s + update_s)}


def run_snn(minutes: float, sets: list[str], device: str, run_dir: Path) -> dict:
    """The cpu profile's phases up to PPO pre-training (distill, then pretrain); "walks" is the run's first walk."""
    cmd = [sys.executable, "-m", "snnspec.cli", "train", str(ROOT / "specs" / "sma_quadruped.yaml"), "--profile", "cpu",
           "--phase", "distill", "--phase", "pretrain", "--run-dir", str(run_dir), "--device", device,
           "--set", f"phases.pretrain.max_minutes={minutes}"]
    for s in sets:
        cmd += ["--set", s]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0:
        return {"error": (out.stderr or out.stdout)[-2000:]}
    result: dict = {"phases": {}, "run_dir": str(run_dir)}
    samples = minutes_before = 0.0
    first = None
    for phase in ("distill", "pretrain"):
        done = run_dir / phase / "done.json"
        if not done.is_file():
            continue
        summary = json.loads(done.read_text())
        with open(run_dir / phase / "metrics.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        fw = summary.get("first_walk")
        if fw and first is None:
            first = {"samples": samples + fw["samples"], "minutes": round(minutes_before + fw["minutes"], 2), "phase": phase}
        collect_s = round(statistics.median(float(r["time/collect_s"]) for r in rows), 3)
        update_s = round(statistics.median(float(r["time/update_s"]) for r in rows), 3)
        result["phases"][phase] = {
            "iterations": summary["iterations"], "samples": summary["samples"], "minutes": summary["minutes"],
            "walks": summary["walks"], "last_walk": summary.get("last_walk"),
            "collect_s_per_iteration": collect_s, "update_s_per_iteration": update_s,
            "samples_per_s": samples_per_s(summary["samples"] / max(summary["iterations"], 1), collect_s, update_s),
            "curve": [[int(r["samples"]), float(r["walk/vx"]), int(float(r["walk/falls"]))] for r in rows if r["walk/vx"]],
        }
        samples += summary["samples"]
        minutes_before += summary["minutes"]
    result.update(walks=first is not None, samples_to_walk=first and first["samples"],
                  minutes_to_walk=first and first["minutes"], walked_in=first and first["phase"],
                  samples=samples, minutes=round(minutes_before, 2))
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="wall-clock budget of each contender")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="experiment override for snnspec; env.* keys also reach the MLP's environment")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--run-dir", type=Path, default=None, help="the snnspec run directory (default: a temporary one)")
    ap.add_argument("--only", choices=("mlp", "snn"), default=None)
    args = ap.parse_args()
    env_sets = [s for s in args.sets if s.startswith("env.")]
    result: dict = {"minutes_budget": args.minutes, "sets": args.sets, "device": args.device}
    if args.only != "snn":
        result["mlp"] = run_mlp(args.minutes, env_sets, args.device)
    if args.only != "mlp":
        with tempfile.TemporaryDirectory() as tmp:
            result["snn"] = run_snn(args.minutes, args.sets, args.device, args.run_dir or Path(tmp) / "run")
    m, s = result.get("mlp", {}), result.get("snn", {})
    result["snn_vs_mlp_wall"] = (round(s["minutes_to_walk"] / m["minutes_to_walk"], 3)
                                 if s.get("minutes_to_walk") and m.get("minutes_to_walk") else None)
    # the MLP used its whole budget without walking: its time to walk is longer, so the ratio is below this
    result["snn_vs_mlp_wall_at_most"] = (round(s["minutes_to_walk"] / m["minutes"], 3)
                                         if s.get("minutes_to_walk") and m.get("walks") is False else None)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
