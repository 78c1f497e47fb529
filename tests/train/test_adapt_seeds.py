"""benchmarks/adapt_seeds.py: adaptation tests of several training seeds combined, the spread taken over runs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest


def _entry(label: str, vx_before: float, vx_last: float, **extra: object) -> dict:
    return {"contender": label, "scenario": "motor_gain", "frozen": False, "blind": False, "vx_before": vx_before,
            "vx_after_2s": vx_last, "vx_last_5s": vx_last, "retained": round(vx_last / vx_before, 4), **extra}


def _effect(last: float, se: float) -> dict:
    return {"before": 0.0, "before_se": 0.0, "after_2s": last, "after_2s_se": se, "last_5s": last, "last_5s_se": se}


def _report(folder: Path, label: str, vx_last: float, e_last: float, with_reference: bool) -> Path:
    results = [_entry(label, 0.5, vx_last),
               {**_entry(f"{label}, blind", 0.5, vx_last - e_last), "blind": True,
                "information_effect": _effect(e_last, 0.01)},
               {**_entry(f"{label}, dW=0", 0.5, 0.3), "frozen": True, "plasticity_effect": _effect(vx_last - 0.3, 0.02)}]
    if with_reference:
        results.append(_entry("blind SNN", 0.5, 0.35))
    folder.mkdir()
    (folder / "adapt_test.json").write_text(json.dumps(
        {"robots": 256, "seconds": 20.0, "step_at": 10.0, "seed": 777, "results": results}))
    return folder


def test_seeds_are_combined_with_the_spread_over_runs(benchmark_script, tmp_path: Path, capsys) -> None:
    mod = benchmark_script("adapt_seeds")
    a = _report(tmp_path / "a", "F s0", 0.30, 0.06, with_reference=False)
    b = _report(tmp_path / "b", "F s1", 0.40, 0.00, with_reference=True)
    out = tmp_path / "summary.json"
    assert mod.main([str(a), str(b / "adapt_test.json"), "--contender", "F*", "--json", str(out)]) == 0
    s = json.loads(out.read_text())["scenarios"]["motor_gain"]
    rows = {r["contender"]: r for r in s["rows"]}
    # the reference of report b serves report a too: the same robots
    assert rows["F s0"]["vs_reference"] == pytest.approx(-0.05)
    assert rows["F s1"]["knowing_e"] == [0.0, 0.01]
    summ = s["summary"]
    assert summ["runs"] == 2
    m, se = summ["knowing_e"]
    assert m == pytest.approx(0.03) and se == pytest.approx(0.03)  # std of (0.06, 0) / sqrt 2
    assert summ["plasticity"][0] == pytest.approx(0.05)
    assert summ["faster_than_reference"] == 1 and summ["retains_more_than_reference"] == 1
    assert summ["knowing_e_above_2se"] == 1 and summ["knowing_e_below_2se"] == 0
    assert "over 2 runs" in capsys.readouterr().out
    one = tmp_path / "one.json"
    assert mod.main([str(a), "--contender", "F*", "--json", str(one)]) == 0
    assert json.loads(one.read_text())["scenarios"]["motor_gain"]["summary"]["knowing_e"][1] is None  # no NaN


def test_one_run_has_no_spread_and_no_match_is_an_error(benchmark_script, tmp_path: Path, capsys) -> None:
    mod = benchmark_script("adapt_seeds")
    assert math.isnan(mod.mean_se([0.1])[1])
    a = _report(tmp_path / "a", "F s0", 0.30, 0.06, with_reference=True)
    assert mod.main([str(a), "--contender", "nothing*"]) == 2
    assert "no contender matches" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="not an adapt-test report"):
        (tmp_path / "x.json").write_text("[]")
        mod.main([str(tmp_path / "x.json")])
