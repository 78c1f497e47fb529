"""Experiment specs: the policy, the environment and the training phases of a run, as one validated YAML file.

    snnspec: 1
    kind: experiment
    policy: sma_nonplastic.yaml          # the network spec the phases train (beside this file or in specs/)
    env: {...}                           # any EnvConfig field (snnspec/sim/config.py)
    phases:                              # run in this order; each starts from the previous one's checkpoint
      pretrain: {algorithm: ppo, ...}
    profiles:                            # named sets of dotted overrides; --profile picks one
      smoke: {phases.pretrain.iterations: 2, env.episode_length_s: 2}
    default_profile: cpu

``load_experiment`` validates the file as written, applies the profile and the ``--set KEY=VALUE``
overrides, and validates the result again, so every error names a place: ``file:line:col: path: cause`` for
the file, the profile entry that set a value, or ``--set KEY=VALUE`` for the command line. The environment
section is checked by the same pydantic machinery (:mod:`snnspec.train.env_schema`) and then by
``EnvConfig.validate``.
"""

from __future__ import annotations

import copy
import os
import re
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import Field, ValidationError

from snnspec.errors import Diagnostic, Path, SpecError, did_you_mean, format_path
from snnspec.spec.diagnose import pydantic_diagnostics
from snnspec.spec.models import Model, Name
from snnspec.spec.yamlpos import SourceFile, load_yaml, read_text
from snnspec.train.env_schema import env_section_model, prune_none

PosInt = Annotated[int, Field(gt=0)]
PosFloat = Annotated[float, Field(gt=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]
EnvSection = env_section_model()


class WalkTest(Model):
    """The walk test: ``robots`` robots on flat ground with the held-out ``seed``, the command fixed to
    ``command`` for ``seconds`` (no auto-reset), the deterministic policy, the phase's sensor noise and reset
    perturbation. Score: mean trunk-frame forward velocity after ``skip_s``; *walks* = score >= ``min_vx`` and
    no robot fell."""

    every: Annotated[int, Field(ge=0)] = Field(10, description="iterations between walk tests (0: never)")
    robots: PosInt = 64
    seconds: PosFloat = 20.0
    skip_s: Annotated[float, Field(ge=0)] = 4.0
    command: Annotated[list[float], Field(min_length=3, max_length=3)] = [0.5, 0.0, 0.0]
    min_vx: float = 0.35
    seed: int = 12345
    stop_when_walks: bool = Field(False, description="end the phase at its first walk")


class ActorDrive(Model):
    """How the trainer drives the actor network each control step. ``steps_per_input`` network steps see the
    same observation; ``reset: per_input`` starts each control step from the fresh neuron state (a stateless
    policy: a spike flip cannot echo through later steps), ``never`` carries it; ``readout`` takes the action as
    the ``mean`` of the K steps' outputs or the ``last``. The default (1, never) is the paper's recurrent use."""

    steps_per_input: PosInt = 1
    reset: Literal["never", "per_input"] = "never"
    readout: Literal["mean", "last"] = "mean"


class PhaseBase(Model):
    """What every phase has: whether it runs, its network spec and environment changes, the policy it starts
    from, its time budget, checkpoints and walk test."""

    doc: str = ""
    enabled: bool = Field(True, description="false: the phase is skipped (a profile may turn phases off)")
    policy: Optional[str] = Field(None, description="network spec trained here (default: the experiment's)")
    env: EnvSection = Field(default_factory=EnvSection, description="env fields changed for this phase")  # type: ignore[valid-type]
    start_from: Optional[str] = Field(None, min_length=1, description="the phase whose policy this one starts from, or a policy folder relative to this file (e.g. a committed one under policies/); default: the previous enabled phase")
    checkpoint_every: PosInt = Field(50, description="iterations between kept checkpoints (resume state: every iteration)")
    max_minutes: Optional[PosFloat] = Field(None, description="wall-clock budget of the phase")
    walk_test: WalkTest = Field(default_factory=WalkTest)


class PPOPhase(PhaseBase):
    """PPO for a stateful actor (``snnspec/train/ppo.py``); defaults are the paper's pre-training settings."""

    algorithm: Literal["ppo"]
    num_envs: PosInt = 10_000
    steps_per_env: PosInt = 25
    iterations: PosInt = 2000
    epochs: PosInt = 5
    minibatches: PosInt = 4
    lr: PosFloat = Field(1e-3, description="learning rate of the critic, and of the actor unless actor_lr is set")
    actor_lr: Optional[PosFloat] = Field(None, description="learning rate of the actor (network, log std) if not lr")
    lr_schedule: Literal["decay", "adaptive", "fixed"] = Field(
        "decay", description="decay: lr x lr_decay per iteration (the paper); adaptive: rsl_rl's KL rule")
    lr_decay: Annotated[float, Field(gt=0, le=1)] = 0.999
    lr_min: Annotated[float, Field(ge=0)] = 1e-5
    desired_kl: PosFloat = 0.01
    clip: PosFloat = 0.2
    gamma: Fraction = 0.99
    lam: Fraction = 0.95
    entropy: Annotated[float, Field(ge=0)] = 0.01
    value_coef: Annotated[float, Field(ge=0)] = 1.0
    clipped_value_loss: bool = True
    max_grad_norm: PosFloat = 1.0
    init_std: PosFloat = 1.0
    actor: ActorDrive = Field(default_factory=ActorDrive)


class DistillPhase(PhaseBase):
    """Behaviour cloning with DAgger (Ross et al. 2011): the phase's policy (the student) learns to output the
    ``teacher``'s action on the states it visits. Each control step the teacher's action is executed with
    probability beta = max(0, 1 - iteration / beta_iterations) per robot, else the student's (plus
    ``action_noise``); the loss, through each robot's whole window, is ||mu_student - a_teacher||^2 plus
    ``value_coef`` times the critic's GAE regression, so the next phase starts with a fitted critic."""

    algorithm: Literal["distill"]
    teacher: str = Field(min_length=1, description="an rsl_rl actor checkpoint (.pt) or an snnspec policy folder, relative to this file, or the name of an earlier phase of this experiment, whose policy it distils")
    num_envs: PosInt = 1024
    steps_per_env: PosInt = 24
    iterations: PosInt = 100
    epochs: PosInt = 1
    minibatches: PosInt = 4
    lr: PosFloat = Field(1e-3, description="learning rate of the critic, and of the actor unless actor_lr is set")
    actor_lr: Optional[PosFloat] = None
    beta_iterations: Annotated[int, Field(ge=0)] = Field(10, description="iterations over which the teacher's share of executed actions falls from 1 to 0")
    action_noise: Annotated[float, Field(ge=0)] = Field(0.0, description="std of the noise added to executed student actions")
    gamma: Fraction = 0.99
    lam: Fraction = 0.95
    value_coef: Annotated[float, Field(ge=0)] = 1.0
    max_grad_norm: PosFloat = 1.0
    init_std: PosFloat = Field(1.0, description="the action std the phase's policy is saved with")
    actor: ActorDrive = Field(default_factory=ActorDrive)


class A2CPhase(PhaseBase):
    """SMA's A2C with truncated BPTT through the plastic synapses (the paper's phase 1)."""

    algorithm: Literal["a2c"]
    num_envs: PosInt = 2048
    bptt: PosInt = Field(30, description="steps per truncated-BPTT window (one optimiser step per window)")
    iterations: PosInt = 5000
    lr: PosFloat = 3e-4
    lr_decay: Annotated[float, Field(gt=0, le=1)] = 0.999
    gamma: Fraction = 0.99
    lam: Fraction = 0.95
    entropy: Annotated[float, Field(ge=0)] = 0.005
    value_coef: Annotated[float, Field(ge=0)] = 1.0
    max_grad_norm: PosFloat = 1.0
    trace_penalty: Annotated[float, Field(ge=0)] = Field(
        1e-2, description="coefficient of the mean square of the plastic state (eligibility traces, dW)")
    actor_lr: Optional[PosFloat] = Field(
        None, description="learning rate of the actor weights taken from the previous phase (default: lr); "
        "the new ones (mu, the rule's parameters, any tensor the start policy lacks) and the critic learn at lr")
    normalize_advantages: bool = True
    checkpoint_steps: Union[Literal["auto"], Annotated[int, Field(ge=0)]] = Field(
        "auto", description="control steps per recomputed segment of the update's graph (0: keep it whole; "
        "auto: segments when the window would exceed memory_budget_gb)")
    memory_budget_gb: PosFloat = 3.0
    update_chunk: Annotated[int, Field(ge=0)] = Field(
        256, description="robots re-run and backpropagated at once in the update; the gradients of the chunks add "
        "up to the window's (0: all robots at once)")
    init_std: PosFloat = 1.0
    actor: ActorDrive = Field(default_factory=ActorDrive)


    @property
    def steps_per_env(self) -> int:
        return self.bptt


class EstimatorPhase(PhaseBase):
    """SMA's phase 2: the estimator phi regresses mu's modulators on-policy (RMA's phase 2)."""

    algorithm: Literal["estimator"]
    num_envs: PosInt = 2048
    steps_per_env: PosInt = 30
    iterations: PosInt = 1000
    lr: PosFloat = 5e-4
    epochs: PosInt = Field(4, description="passes of the regression over each window's samples")
    minibatches: PosInt = 4
    action_noise: Annotated[float, Field(ge=0)] = Field(0.0, description="std of the noise on the executed actions (0: the mean)")
    init_std: PosFloat = Field(1.0, description="the action std the phase's policy is saved with")
    actor: ActorDrive = Field(default_factory=ActorDrive)


Phase = Annotated[Union[PPOPhase, DistillPhase, A2CPhase, EstimatorPhase], Field(discriminator="algorithm")]
ALGORITHMS = ("ppo", "distill", "a2c", "estimator")


class ExperimentFile(Model):
    """An experiment: the policy, the environment, the training phases in order, and named profiles."""

    snnspec: Literal[1] = Field(description="spec language version")
    kind: Literal["experiment"]
    name: Optional[Name] = None
    doc: str = ""
    policy: str = Field(min_length=1, description="the network spec the phases train (path beside this file or in specs/)")
    seed: int = 0
    env: EnvSection = Field(default_factory=EnvSection)  # type: ignore[valid-type]
    phases: dict[Name, Phase] = Field(min_length=1)
    profiles: dict[Name, dict[str, Any]] = Field(
        {}, description="named overrides: {dotted.key: value}, the same keys as --set")
    default_profile: Optional[Name] = None


# ----------------------------------------------------------------------------------------- loading
@dataclass(frozen=True)
class Origin:
    """Where an overridden value came from (a profile entry in the file, or --set on the command line)."""

    file: str
    line: int = 0
    col: int = 0


class MergedSource(SourceFile):
    """A ``SourceFile`` whose overridden paths report the place of the override."""

    origins: dict[Path, Origin]

    def __init__(self, base: SourceFile, data: Any, origins: dict[Path, Origin]) -> None:
        super().__init__(base.path, data, base.values, base.keys)
        self.origins = origins

    def diag(self, path: Path, message: str, key: bool = False, col_offset: int = 0) -> Diagnostic:
        p = tuple(path)
        for n in range(len(p), 0, -1):
            o = self.origins.get(p[:n])
            if o is not None:
                return Diagnostic(o.file, o.line, o.col, format_path(path), message)
        return super().diag(path, message, key=key, col_offset=col_offset)


@dataclass
class PhasePlan:
    """One phase, resolved: its settings, the network spec it trains and its environment."""

    name: str
    settings: PPOPhase | DistillPhase | A2CPhase | EstimatorPhase
    policy: FsPath
    env: Any  # EnvConfig
    teacher: Optional[FsPath] = None  # distill phases: the teacher actor (file or policy folder)
    teacher_phase: Optional[str] = None  # distill phases: the earlier phase whose policy is the teacher
    start_policy: Optional[FsPath] = None  # ``start_from`` given as a policy folder, not a phase

    @property
    def algorithm(self) -> str:
        return self.settings.algorithm


@dataclass
class Experiment:
    """A validated experiment with its profile and overrides applied."""

    path: str
    spec: ExperimentFile
    data: dict[str, Any]  # the resolved document (profiles dropped), as written to a run's experiment.yaml
    profile: Optional[str]
    overrides: list[str] = field(default_factory=list)
    phases: list[PhasePlan] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.spec.name or FsPath(self.path).stem

    def phase(self, name: str) -> PhasePlan:
        for p in self.phases:
            if p.name == name:
                return p
        raise SpecError([Diagnostic(self.path, 0, 0, "phases", f"no phase '{name}'{did_you_mean(name, [p.name for p in self.phases])}; the experiment has {', '.join(p.name for p in self.phases)}")])


def is_experiment(path: str | os.PathLike[str]) -> bool:
    """Does the YAML file at ``path`` say ``kind: experiment`` at its top level? (cheap; errors say no)."""
    try:
        text = FsPath(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    return re.search(r"(?m)^kind:\s*['\"]?experiment['\"]?\s*(#.*)?$", text) is not None


def _validate(data: Any, src: SourceFile) -> ExperimentFile:
    try:
        return ExperimentFile.model_validate(data)
    except ValidationError as exc:
        raise SpecError(pydantic_diagnostics(exc, ExperimentFile, src)) from None


def parse_override(text: str) -> tuple[str, Any]:
    """``"phases.pretrain.lr=5e-4"`` -> ``("phases.pretrain.lr", 5e-4)``; the value is YAML (lists, mappings, numbers)."""
    key, sep, raw = text.partition("=")
    origin = f"--set {text}"
    if not sep or not key.strip():
        raise SpecError([Diagnostic(origin, 0, 0, "", "expected KEY=VALUE, e.g. --set phases.pretrain.lr=5e-4")])
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", key.strip()):
        raise SpecError([Diagnostic(origin, 0, 0, "", f"'{key}' is not a dotted key such as phases.pretrain.lr")])
    if not raw.strip():
        raise SpecError([Diagnostic(origin, 0, 0, key, "missing value after '='")])
    try:
        value = load_yaml(raw, origin).data
    except SpecError as exc:
        raise SpecError([Diagnostic(origin, 0, 0, key, d.message) for d in exc.diagnostics]) from None
    return key.strip(), value


def _apply(data: dict[str, Any], key: str, value: Any, origin: Origin, origins: dict[Path, Origin]) -> None:
    """Set dotted ``key`` in ``data``; an unknown phase or profile name is an error here (pydantic would only
    say that the new phase lacks an algorithm); an unknown field is left for pydantic's did-you-mean."""
    parts = tuple(key.split("."))
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if parts[0] == "phases" and i == 1 and part not in node:
            hint = did_you_mean(part, node)
            raise SpecError([Diagnostic(origin.file, origin.line, origin.col, key, f"unknown phase '{part}'{hint}; phases: {', '.join(node)}")])
        nxt = node.get(part) if isinstance(node, dict) else None
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise SpecError([Diagnostic(origin.file, origin.line, origin.col, key, f"'{'.'.join(parts[:i + 1])}' is {type(nxt).__name__}, not a mapping")])
        node = nxt
    node[parts[-1]] = copy.deepcopy(value)
    origins[parts] = origin


def _beside(base: FsPath, text: str) -> FsPath:
    """A path the experiment file names (a teacher, a policy folder to start from): absolute, or relative to the
    file's folder ``base``."""
    path = FsPath(text)
    return (path if path.is_absolute() else base / path).resolve()


def _resolve_policy(name: str, base: FsPath, src: SourceFile, path: Path) -> FsPath:
    from snnspec.spec.loader import library_root

    for folder in (base, library_root()):
        for cand in (folder / name, folder / f"{name}.yaml"):
            if cand.is_file():
                return cand.resolve()
    known = sorted(p.name for p in base.glob("*.yaml"))
    raise src.error(path, f"cannot find the policy spec '{name}'{did_you_mean(name, known)} (looked beside {src.path} and in the standard library)")


def _env_config(data: dict[str, Any], src: SourceFile, path: Path, own: dict[str, Any] | None = None) -> Any:
    """``EnvConfig`` of ``data``; its semantic errors are located at the field the message names, under
    ``path`` when the phase's own ``env`` (``own``) set it, else under the experiment's ``env``."""
    from snnspec.sim.config import ConfigError, EnvConfig

    try:
        return EnvConfig.from_dict(data)
    except ConfigError as exc:
        message = str(exc)
        m = re.match(r"([a-z_]+(\.[a-z_0-9]+)*)", message)
        sub = tuple(m.group(1).split(".")) if m else ()
        node: Any = own
        for part in sub:
            node = node.get(part) if isinstance(node, dict) else None
        where = path if own is None or node is not None else ("env",)
        raise src.error(where + sub, message) from None


def _merge_env(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge_env(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def load_experiment(path: str | os.PathLike[str], profile: Optional[str] = None,
                    overrides: list[str] | tuple[str, ...] = ()) -> Experiment:
    """Read, validate and resolve an experiment spec (profile, then ``overrides`` in order)."""
    name = str(path)
    src = load_yaml(read_text(path, name), name)
    if not isinstance(src.data, dict):
        raise src.error((), "an experiment spec must be a mapping with 'snnspec: 1' and 'kind: experiment' at the top")
    raw = _validate(src.data, src)
    data = copy.deepcopy(src.data)
    origins: dict[Path, Origin] = {}
    chosen = profile if profile is not None else raw.default_profile
    if chosen is not None:
        if chosen not in raw.profiles:
            where: Path = ("default_profile",) if profile is None else ()
            msg = f"unknown profile '{chosen}'{did_you_mean(chosen, raw.profiles)}; profiles: {', '.join(raw.profiles) or 'none'}"
            if profile is None:
                raise src.error(where, msg)
            raise SpecError([Diagnostic(f"--profile {chosen}", 0, 0, "", msg)])
        for key, value in raw.profiles[chosen].items():
            pos = src.pos(("profiles", chosen, key), key=True)
            origin = Origin(src.path, pos.line, pos.col)
            if key.split(".")[0] in ("profiles", "default_profile"):
                raise SpecError([Diagnostic(origin.file, origin.line, origin.col, f"profiles.{chosen}.{key}", "a profile cannot change profiles")])
            _apply(data, key, value, origin, origins)
    for text in overrides:
        key, value = parse_override(text)
        if key.split(".")[0] in ("profiles", "default_profile"):
            raise SpecError([Diagnostic(f"--set {text}", 0, 0, key, "use --profile to choose a profile")])
        _apply(data, key, value, Origin(f"--set {text}"), origins)
    merged = MergedSource(src, data, origins)
    spec = _validate(data, merged)
    base = FsPath(name).resolve().parent
    exp = Experiment(name, spec, {}, chosen, list(overrides))
    env_base = prune_none(spec.env.model_dump())
    errors: list[Diagnostic] = []
    try:
        _env_config(env_base, merged, ("env",))
    except SpecError as exc:
        errors += exc.diagnostics
    for pname, settings in spec.phases.items():
        try:
            where = ("phases", pname, "policy") if settings.policy else ("policy",)
            policy = _resolve_policy(settings.policy or spec.policy, base, merged, where)
            own = prune_none(settings.env.model_dump())
            env = _env_config(_merge_env(env_base, own), merged, ("phases", pname, "env"), own)
            start_policy = None
            if settings.start_from is not None and (settings.start_from not in spec.phases or settings.start_from == pname):
                folder = _beside(base, settings.start_from)
                if settings.start_from == pname or not (folder / "weights.pt").is_file():
                    others = [n for n in spec.phases if n != pname]
                    raise merged.error(("phases", pname, "start_from"), f"no phase '{settings.start_from}' to start from"
                                       f"{did_you_mean(settings.start_from, others)}, and no policy folder at {folder}; "
                                       f"the other phases: {', '.join(others)}")
                start_policy = folder
            teacher, teacher_phase = None, None
            if isinstance(settings, DistillPhase) and settings.teacher in spec.phases:
                order = list(spec.phases)
                if order.index(settings.teacher) >= order.index(pname):
                    raise merged.error(("phases", pname, "teacher"), f"the teacher '{settings.teacher}' must be a phase "
                                       f"before '{pname}' (its policy is what this phase distils)")
                teacher_phase = settings.teacher
            elif isinstance(settings, DistillPhase):
                teacher = _beside(base, settings.teacher)
                if not (teacher.is_file() or (teacher / "weights.pt").is_file()):
                    raise merged.error(("phases", pname, "teacher"), f"no teacher at {teacher} (an rsl_rl actor checkpoint, an snnspec policy folder relative to {name}, or an earlier phase)")
            exp.phases.append(PhasePlan(pname, settings, policy, env, teacher, teacher_phase, start_policy))
        except SpecError as exc:
            errors += exc.diagnostics
    if errors:
        raise SpecError(list(dict.fromkeys(errors)))
    resolved = {k: v for k, v in data.items() if k not in ("profiles", "default_profile")}
    resolved["policy"] = str(_resolve_policy(spec.policy, base, merged, ("policy",)))
    for pname, settings in spec.phases.items():
        if settings.policy:
            resolved["phases"][pname]["policy"] = str(exp.phase(pname).policy)
        if exp.phase(pname).teacher is not None:
            resolved["phases"][pname]["teacher"] = str(exp.phase(pname).teacher)
        if exp.phase(pname).start_policy is not None:
            resolved["phases"][pname]["start_from"] = str(exp.phase(pname).start_policy)
    exp.data = resolved
    return exp


def check_policies(exp: Experiment) -> list[str]:
    """Validate every phase's network spec (the compiler's own located errors); returns one line per spec."""
    from snnspec.ir.build import build_ir

    lines = []
    for p in exp.phases:
        ir = build_ir(p.policy)
        outputs = ir.graph.graph["outputs"]
        if "action" not in outputs or "value" not in outputs:
            raise SpecError([Diagnostic(str(p.policy), 0, 0, "network.outputs",
                                        f"phase '{p.name}' trains this spec, which needs outputs 'action' and 'value' (it has {', '.join(outputs) or 'none'})")])
        start = f" from {p.start_policy}" if p.start_policy is not None else ""
        lines.append(f"{p.name}: {p.algorithm} on {ir.name}{start}" + ("" if p.settings.enabled else " (off)"))
    return lines


def json_schema() -> dict[str, Any]:
    return ExperimentFile.model_json_schema(by_alias=True)


__all__ = ["Experiment", "ExperimentFile", "PhasePlan", "load_experiment", "is_experiment", "parse_override"]
