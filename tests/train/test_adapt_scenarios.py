"""adapt-test's scenarios: the issue's two by name, any parameter step as PARAM=FROM:TO, located errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from snnspec.train import adapt_test as at

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "policies" / "sma_nonplastic_cpu"


def test_named_and_custom_scenarios_parse() -> None:
    assert at.parse_scenario("motor_gain") == (0, 1.0, 0.8, "motor gain 1.0 -> 0.8")
    assert at.parse_scenario("kp") == (1, 20.0, 12.5, "Kp 20 -> 12.5")
    assert at.parse_scenario("kp=20:15") == (1, 20.0, 15.0, "Kp 20 -> 15")
    assert at.parse_scenario("friction=1:0.3")[:3] == (3, 1.0, 0.3)
    assert at.parse_scenario("kd=0.5:0.25")[:3] == (2, 0.5, 0.25)
    assert at.slug("kp=20:15") == "kp_20_15" and at.slug("motor_gain") == "motor_gain"


@pytest.mark.parametrize("text, cause", [("kp=20", "PARAM=FROM:TO"), ("mass=1:2", "PARAM=FROM:TO"),
                                         ("kp=a:15", "must be numbers"), ("kp=20:-1", "positive"),
                                         ("kp=20:nan", "positive"), ("gain", "PARAM=FROM:TO")])
def test_bad_scenarios_say_why(text: str, cause: str) -> None:
    with pytest.raises(at.ScenarioError, match=cause):
        at.parse_scenario(text)


@pytest.mark.skipif(not (POLICY / "weights.pt").is_file(), reason="the committed non-adaptive SNN is not here")
def test_a_custom_step_changes_the_robot_only_after_it() -> None:
    from snnspec import policy as policy_io

    pol = policy_io.load(POLICY)
    kw = dict(robots=4, seconds=7.0, step_at=5.0, seed=5)
    same = at.run(pol, "x", "kp=20:20", **kw)
    soft = at.run(pol, "x", "kp=20:10", **kw)
    k = int(round(5.0 / same.dt))
    assert np.array_equal(same.vx[:k], soft.vx[:k])  # identical robots until the step
    assert not np.allclose(same.vx[k + 5:], soft.vx[k + 5:])  # softer legs after it
    # the paired difference per window: exactly 0 before the step, and a per-robot standard error beside it
    e = at.paired_effect(soft, same, 7.0)
    assert e["before"] == 0.0 and e["before_se"] == 0.0 and e["after_2s"] != 0.0 and e["after_2s_se"] > 0
    assert e["last_5s"] == round(float((soft.vx_robots[-250:].mean(0) - same.vx_robots[-250:].mean(0)).mean()), 4)
    assert soft.vx_robots.shape == (350, 4) and np.allclose(soft.vx_robots.mean(1), soft.vx)
    # the same for the tracking reward, the quantity training maximises
    t = at.paired_effect(soft, same, 7.0, "tracking")
    assert t["before"] == 0.0 and t["after_2s"] != 0.0 and t["after_2s_se"] > 0
    assert soft.tracking_robots.shape == (350, 4) and np.allclose(soft.tracking_robots.mean(1), soft.tracking)
    assert ((soft.tracking_robots > 0) & (soft.tracking_robots <= 1)).all()
    s = soft.summary(7.0)
    assert s["vx_before_se"] == round(float(soft.vx_robots[:250].mean(0).std(ddof=1) / 2), 4)
    assert s["tracking_before_se"] == round(float(soft.tracking_robots[:250].mean(0).std(ddof=1) / 2), 4)


SMA = ROOT / "policies" / "sma_cpu"


@pytest.mark.skipif(not (SMA / "weights.pt").is_file(), reason="the committed SMA policy is not here")
def test_a_blind_run_keeps_the_pre_step_e_from_the_policy_only() -> None:
    """``blind``: the robots' Kp steps, but mu keeps seeing the old e, so SMA's modulators do not move."""
    from snnspec import policy as policy_io

    pol = policy_io.load(SMA)
    kw = dict(robots=2, seconds=6.0, step_at=5.0, seed=5)
    told = at.run(pol, "x", "kp=20:12.5", **kw)
    blind = at.run(pol, "x", "kp=20:12.5", blind=True, **kw)
    k = int(round(5.0 / told.dt))
    assert np.array_equal(told.vx[:k], blind.vx[:k]) and np.array_equal(told.modulators[:k], blind.modulators[:k])
    assert np.allclose(blind.modulators[k:], blind.modulators[k - 1]) and not np.allclose(told.modulators[k:], told.modulators[k - 1])
    # the modulators reach the plastic weights (with this rule too weakly to change the gait within 1 s)
    assert np.array_equal(told.dw_norm[:k], blind.dw_norm[:k]) and not np.array_equal(told.dw_norm[k + 5:], blind.dw_norm[k + 5:])


@pytest.mark.skipif(not (SMA / "weights.pt").is_file(), reason="the committed SMA policy is not here")
def test_an_effective_e_policy_sees_the_gain_step_as_softer_gains() -> None:
    """With ``privileged="effective"`` the gain step 1.0 -> 0.8 reaches mu as the e of (1, 16, 0.4, mu), the
    robot that moves identically; before the step (g = 1) both definitions give mu the same e."""
    from snnspec import policy as policy_io

    pol = policy_io.load(SMA)
    kw = dict(robots=2, seconds=5.5, step_at=5.0, seed=5, privileged="effective")
    gain = at.run(pol, "x", "motor_gain", **kw)
    env, nominal, changed = at.scenario_env("motor_gain", 2, 1.0, 5, privileged="effective")
    try:
        env.reset()
        env.set_parameters(np.arange(2), changed)
        assert np.allclose(env.privileged.numpy()[:, :3], [0.0, 2 * (16 - 12.5) / 25 - 1, 2 * (0.4 - 0.25) / 0.5 - 1])
    finally:
        env.close()
    raw = at.run(pol, "x", "motor_gain", **{**kw, "privileged": "raw"})
    k = int(round(5.0 / gain.dt))
    assert np.allclose(gain.modulators[:k], raw.modulators[:k])  # at g = 1 the two definitions agree
    assert not np.allclose(gain.modulators[k + 1], raw.modulators[k + 1])


def test_the_redraw_scenario_draws_table_1_parameters_the_same_for_every_contender() -> None:
    before, after = at.redrawn_parameters(64, 12345)
    again, _ = at.redrawn_parameters(64, 12345)
    assert np.array_equal(before, again) and before.shape == (64, 4) and not np.allclose(before, after)
    low, high = np.array([0.8, 12.5, 0.25, 0.1]), np.array([1.2, 37.5, 0.75, 2.75])
    for p in (before, after):
        assert (p >= low).all() and (p <= high).all() and (p.std(0) > 0.1 * (high - low)).all()
    assert at.parse_scenario("redraw")[0] == -1


@pytest.mark.skipif(not (SMA / "weights.pt").is_file(), reason="the committed SMA policy is not here")
def test_a_redraw_run_changes_every_robot_at_the_step() -> None:
    from snnspec import policy as policy_io

    pol = policy_io.load(SMA)
    tr = at.run(pol, "x", "redraw", robots=2, seconds=6.0, step_at=5.0, seed=5)
    k = int(round(5.0 / tr.dt))
    m = tr.modulators  # mu(e) averaged over the robots: constant while e is, moving at the step
    assert np.allclose(m[1:k], m[0]) and not np.allclose(m[k + 1], m[k - 1])


def test_the_cli_rejects_a_bad_scenario_before_loading_anything() -> None:
    r = subprocess.run([sys.executable, "-m", "snnspec.cli", "adapt-test", "--policy", f"x={POLICY}",
                        "--scenario", "kp=20"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 2 and "--scenario kp=20" in r.stderr and "PARAM=FROM:TO" in r.stderr
    assert "Traceback" not in r.stderr
