"""Several adaptation tests side by side: does an effect repeat over training seeds (and robot sets)?

    python benchmarks/adapt_seeds.py at_F512s0 at_F512s1 at_F512s2 --contender 'F512*' --reference 'blind SNN'

Each argument is the output of one ``snnspec adapt-test`` (its folder or its ``adapt_test.json``). Per scenario it
prints, for every contender whose label matches ``--contender`` (a glob; the plain runs, not their ``dW=0`` or
``blind`` variants) and in the window ``--window`` (``last_5s``, ``after_2s`` or ``before``):

- its forward velocity, the fraction of its pre-step velocity it retains over the last 5 s ("kept"), and the same
  for ``--reference`` (the non-adaptive policy, run on the same robots in any of the reports) with the difference
  of the two velocities;
- the paired effects of the same file: the plasticity (minus dW = 0) and knowing e (minus blind), mean ± se
  over robots;

and then over the runs: mean ± standard error *over runs* of each difference (the seed-to-seed spread, which
the per-run errors do not contain), how many runs retain more of their velocity than the reference and walk
faster than it, and how many runs' value of e is two standard errors above (below) zero. ``--json`` writes the
same as one object.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import sys
from pathlib import Path
from typing import Any

WINDOWS = ("before", "after_2s", "last_5s")  # adapt-test's summary windows: vx_<w>, effect[<w>]


def load(path: Path) -> dict[str, Any]:
    """One adapt-test report, from its folder or its JSON file."""
    file = path / "adapt_test.json" if path.is_dir() else path
    try:
        report = json.loads(file.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SystemExit(f"error: {file}: {exc}") from None
    if not isinstance(report, dict) or "results" not in report:
        raise SystemExit(f"error: {file}: not an adapt-test report (no 'results')")
    report["file"] = str(file)
    return report


def _plain(entry: dict[str, Any]) -> bool:
    return not entry.get("frozen") and not entry.get("blind")


def _effect(entry: dict[str, Any] | None, window: str) -> tuple[float, float] | None:
    if entry is None:
        return None
    return entry[window], entry[f"{window}_se"]


def rows(reports: list[dict[str, Any]], pattern: str, reference: str, window: str) -> list[dict[str, Any]]:
    """One row per (report, scenario, matching contender): its velocity and the reference's in ``window``, and
    the paired effects of its variants in the same report. The reference may come from another report of the
    same robots (robot seed, number, episode length and step time): it is deterministic given those."""
    def robots_key(rep: dict[str, Any], sc: str) -> tuple:
        return rep.get("seed"), rep.get("robots"), rep.get("seconds"), rep.get("step_at"), sc

    refs = {robots_key(rep, e["scenario"]): e for rep in reports for e in rep["results"]
            if _plain(e) and e["contender"] == reference}
    out = []
    for rep in reports:
        by_key = {(e["scenario"], e["contender"]): e for e in rep["results"]}
        for e in rep["results"]:
            if not _plain(e) or not fnmatch.fnmatchcase(e["contender"], pattern) or e["contender"] == reference:
                continue
            sc, label = e["scenario"], e["contender"]
            ref = refs.get(robots_key(rep, sc))
            frozen = by_key.get((sc, f"{label}, dW=0"))
            blind = by_key.get((sc, f"{label}, blind"))
            vx = e[f"vx_{window}"]
            row = {"file": rep["file"], "robot_seed": rep.get("seed"), "robots": rep.get("robots"), "scenario": sc,
                   "contender": label, "vx": vx, "retained": e.get("retained"),
                   "plasticity": _effect(frozen and frozen.get("plasticity_effect"), window),
                   "knowing_e": _effect(blind and blind.get("information_effect"), window)}
            if ref is not None:
                ref_vx = ref[f"vx_{window}"]
                row.update(reference_vx=ref_vx, reference_retained=ref.get("retained"), vs_reference=vx - ref_vx)
            out.append(row)
    return out


def mean_se(values: list[float]) -> tuple[float, float]:
    """Mean and standard error of the mean over runs (nan for the error with one run)."""
    n = len(values)
    m = sum(values) / n
    if n < 2:
        return m, math.nan
    var = sum((v - m) ** 2 for v in values) / (n - 1)
    return m, math.sqrt(var / n)


def summary(scenario_rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Over the runs of one scenario: mean ± se over runs of each difference, and the counts."""
    out: dict[str, Any] = {"runs": len(scenario_rows)}
    for key in ("vs_reference", "plasticity", "knowing_e"):
        vals = [r[key] if key == "vs_reference" else r[key][0] for r in scenario_rows if r.get(key) is not None]
        if vals:
            out[key] = mean_se(vals)
    with_ref = [r for r in scenario_rows if r.get("reference_vx") is not None]
    out["faster_than_reference"] = sum(r["vs_reference"] > 0 for r in with_ref)
    out["retains_more_than_reference"] = sum(
        r["retained"] is not None and r["reference_retained"] is not None and r["retained"] > r["reference_retained"]
        for r in with_ref)
    e = [r["knowing_e"] for r in scenario_rows if r.get("knowing_e") is not None]
    out["knowing_e_above_2se"] = sum(m > 2 * s for m, s in e)
    out["knowing_e_below_2se"] = sum(m < -2 * s for m, s in e)
    return out


def _no_nan(x: Any) -> Any:
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: _no_nan(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_no_nan(v) for v in x]
    return x


def _pm(x: tuple[float, float] | None) -> str:
    return "" if x is None else f"{x[0]:+.3f} ± {x[1]:.3f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reports", nargs="+", type=Path, metavar="REPORT", help="adapt-test output folders or JSON files")
    ap.add_argument("--contender", default="*", help="glob over contender labels (default: every plain contender)")
    ap.add_argument("--reference", default="blind SNN", help="the non-adaptive contender to compare against")
    ap.add_argument("--window", default="last_5s", choices=WINDOWS, help="summary window")
    ap.add_argument("--json", type=Path, metavar="FILE", help="also write rows and summaries here")
    args = ap.parse_args(argv)
    all_rows = rows([load(p) for p in args.reports], args.contender, args.reference, args.window)
    if not all_rows:
        print(f"error: no contender matches {args.contender!r} in {len(args.reports)} report(s)", file=sys.stderr)
        return 2
    result: dict[str, Any] = {"window": args.window, "reference": args.reference, "scenarios": {}}
    for sc in dict.fromkeys(r["scenario"] for r in all_rows):
        sr = [r for r in all_rows if r["scenario"] == sc]
        print(f"\n{sc}: vx over {args.window} (m/s), reference {args.reference!r}")
        print(f"{'contender':<18} {'robots':>10} {'vx':>6} {'kept':>5} {'ref vx':>7} {'ref kept':>8} {'vs ref':>7}"
              f"  {'plasticity':>15}  {'knowing e':>15}")
        for r in sr:
            ref = (f"{r['reference_vx']:>7.3f} {r['reference_retained']:>8.3f} {r['vs_reference']:>+7.3f}"
                   if r.get("reference_vx") is not None else f"{'-':>7} {'-':>8} {'-':>7}")
            print(f"{r['contender']:<18} {str(r['robots']) + '@' + str(r['robot_seed']):>10} {r['vx']:>6.3f} "
                  f"{r['retained']:>5.3f} {ref}  {_pm(r['plasticity']):>15}  {_pm(r['knowing_e']):>15}")
        s = summary(sr)
        n = s["runs"]
        print(f"over {n} runs (mean ± se over runs): vs reference {_pm(s.get('vs_reference'))}, plasticity "
              f"{_pm(s.get('plasticity'))}, knowing e {_pm(s.get('knowing_e'))}; faster than the reference in "
              f"{s['faster_than_reference']}, retains more in {s['retains_more_than_reference']}; knowing e "
              f"> 2 se in {s['knowing_e_above_2se']}, < -2 se in {s['knowing_e_below_2se']}")
        result["scenarios"][sc] = {"rows": sr, "summary": s}
    if args.json:  # strict JSON: a spread of one run is null, not NaN
        args.json.write_text(json.dumps(_no_nan(result), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
