"""Experiment specs: validated like every spec, with located errors for the file, its profiles and --set."""

from __future__ import annotations

from pathlib import Path

import pytest

from snnspec.errors import SpecError
from snnspec.train.experiment import is_experiment, load_experiment

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "sma_quadruped.yaml"

GOOD = """snnspec: 1
kind: experiment
policy: {policy}
env:
  noise: {{level: 0.5}}
phases:
  pretrain:
    algorithm: ppo
    num_envs: 8
profiles:
  small: {{phases.pretrain.num_envs: 4, env.commands.lin_vel_x: [0.5, 0.5]}}
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "exp.yaml"
    path.write_text(text.replace("{policy}", str(ROOT / "specs" / "sma_nonplastic.yaml")))
    return path


def errors(path: Path, **kw) -> str:
    with pytest.raises(SpecError) as exc:
        load_experiment(path, **kw)
    return str(exc.value)


def test_the_shipped_experiment_and_its_profiles_resolve() -> None:
    assert is_experiment(SPEC) and not is_experiment(ROOT / "specs" / "sma.yaml")
    for profile, envs in (("paper", 10_000), ("cpu", 1024), ("smoke", 16)):
        exp = load_experiment(SPEC, profile=profile)
        assert [p.name for p in exp.phases] == ["distill", "pretrain", "sma", "estimator", "plastic"]
        assert exp.phase("pretrain").settings.num_envs == envs
        assert exp.phase("sma").env.randomization.kp.enabled and not exp.phase("pretrain").env.randomization.kp.enabled
    assert load_experiment(SPEC).profile == "cpu"  # default_profile


@pytest.mark.parametrize("path", sorted((ROOT / "benchmarks" / "experiments").glob("*.yaml")), ids=lambda p: p.name)
def test_the_benchmark_experiments_resolve(path: Path) -> None:
    """The probes docs/training.md quotes load, and the files they name beside them exist."""
    exp = load_experiment(path)
    for plan in exp.phases:
        assert Path(plan.policy).is_file()
        assert plan.start_policy is None or (Path(plan.start_policy) / "weights.pt").is_file()


def test_profile_and_overrides_apply_in_order(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD.format(policy="{policy}"))
    exp = load_experiment(path, profile="small", overrides=["phases.pretrain.num_envs=2", "env.noise.enabled=false"])
    plan = exp.phase("pretrain")
    assert plan.settings.num_envs == 2 and plan.env.commands.lin_vel_x == (0.5, 0.5)
    assert plan.env.noise.level == 0.5 and plan.env.noise.enabled is False
    assert exp.data["phases"]["pretrain"]["num_envs"] == 2 and "profiles" not in exp.data


def test_errors_are_located_in_the_file(tmp_path: Path) -> None:
    bad = GOOD.format(policy="{policy}").replace("num_envs: 8", "num_envs: 8\n    lr: fast").replace("level: 0.5", "levle: 0.5")
    msg = errors(write(tmp_path, bad))
    assert f"{tmp_path / 'exp.yaml'}:5:11: env.noise.levle: unknown field 'levle' (did you mean 'level'?)" in msg
    assert ":10:9: phases.pretrain.lr: expected a number, got the string 'fast'" in msg
    msg = errors(write(tmp_path, GOOD.format(policy="{policy}").replace("algorithm: ppo", "algorithm: ppo2")))
    assert ":8:5: phases.pretrain" in msg and "ppo" in msg
    msg = errors(write(tmp_path, GOOD.format(policy="{policy}").replace("[0.5, 0.5]", "[0.9, 0.1]")), profile="small")
    assert ":11:53: phases.pretrain.env.commands.lin_vel_x" not in msg and ":11:" in msg and "low 0.9 > high 0.1" in msg
    msg = errors(write(tmp_path, GOOD.format(policy="nowhere.yaml")))
    assert ":3:9: policy: cannot find the policy spec 'nowhere.yaml'" in msg


def test_overrides_are_located_on_the_command_line(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD.format(policy="{policy}"))
    assert "--set phases.pretrain.num_envs=0: phases.pretrain.num_envs: must be greater than 0" in errors(path, overrides=["phases.pretrain.num_envs=0"])
    assert "unknown phase 'pretrian' (did you mean 'pretrain'?)" in errors(path, overrides=["phases.pretrian.lr=1"])
    assert "--set env.terrain.preset=hils" in errors(path, overrides=["env.terrain.preset=hils"])
    assert "expected KEY=VALUE" in errors(path, overrides=["phases.pretrain.lr"])
    assert "--profile big: unknown profile 'big'" in errors(path, profile="big")


def test_a_phase_starts_from_a_phase_or_a_policy_folder(tmp_path: Path) -> None:
    """``start_from`` names an earlier phase or a policy folder relative to the file (resolved, absolute, in the
    run's experiment.yaml); anything else is a located error that names both readings."""
    two = GOOD.format(policy="{policy}").replace("profiles:", "  tune:\n    algorithm: ppo\n    start_from: pretrain\nprofiles:")
    exp = load_experiment(write(tmp_path, two))
    assert exp.phase("tune").settings.start_from == "pretrain" and exp.phase("tune").start_policy is None
    committed = ROOT / "policies" / "sma_nonplastic_cpu"
    exp = load_experiment(write(tmp_path, two), overrides=[f"phases.tune.start_from={committed}"])
    assert exp.phase("tune").start_policy == committed and exp.data["phases"]["tune"]["start_from"] == str(committed)
    assert load_experiment(ROOT / "specs" / "sma_adaptive.yaml").phase("expert").start_policy == ROOT / "policies" / "sma_blind_nonplastic_cpu"
    msg = errors(write(tmp_path, two.replace("start_from: pretrain", "start_from: pretrian")))
    assert ":12:17: phases.tune.start_from: no phase 'pretrian' to start from (did you mean 'pretrain'?)" in msg
    assert "no policy folder at" in msg
    assert "phases.tune.start_from: no phase 'tune'" in errors(write(tmp_path, two.replace("start_from: pretrain", "start_from: tune")))
