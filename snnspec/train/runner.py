"""``snnspec train``: an experiment's phases, in order, in a run directory that can be resumed.

    RUN/
      experiment.yaml       the resolved experiment (profile and --set overrides applied)
      run.json              name, profile, overrides, seed, digest of the resolved experiment
      <phase>/
        checkpoint.pt       the resume state, rewritten atomically after every iteration
        ckpt_<it>.pt        kept every ``checkpoint_every`` iterations and at the phase's end
        metrics.csv         one row per iteration (tensorboard/ holds the same as event files)
        policy/             the phase's result (``snnspec.policy``): the next phase starts from it
        done.json           written when the phase finished, with its summary

A resumed run (``--resume RUN``) continues from ``<phase>/checkpoint.pt``: network weights and state, the
optimiser, the learning rate, the torch generator that draws action noise and minibatches, and the whole
environment (``QuadrupedSim.snapshot``: physics, commands, timers, the four NumPy streams), so on the CPU it
continues bit for bit as the uninterrupted run would have; at most the iteration in flight is lost.
"""

from __future__ import annotations

import dataclasses

import hashlib
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import yaml

from snnspec.train.experiment import Experiment, PhasePlan

#: what each algorithm needs to run; algorithms the spec language knows but this version cannot run are absent
IMPLEMENTED = ("ppo", "distill", "a2c", "estimator")


class TrainError(Exception):
    """Training cannot start or had to stop; ``code`` is the exit status (2 bad input, 3 stopped)."""

    def __init__(self, message: str, code: int = 2) -> None:
        super().__init__(message)
        self.code = code


def experiment_digest(exp: Experiment, seed: int) -> str:
    """sha256 of the resolved experiment with each policy path replaced by its spec file's contents' hash
    (a run directory moved to another checkout still resumes)."""
    data = json.loads(json.dumps(exp.data))
    data["seed"] = seed

    def sha(path: str) -> str:
        p = Path(path)
        return hashlib.sha256((p / "weights.pt" if p.is_dir() else p).read_bytes()).hexdigest()

    data["policy"] = sha(data["policy"])
    for p in data.get("phases", {}).values():
        for key in ("policy", "teacher", "start_from"):
            if p.get(key) and p[key] not in data["phases"]:  # a teacher phase's policy is made by the run
                p[key] = sha(p[key])
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


@dataclass
class RunDir:
    root: Path

    @property
    def meta_path(self) -> Path:
        return self.root / "run.json"

    def phase(self, name: str) -> Path:
        return self.root / name

    def done(self, name: str) -> dict[str, Any] | None:
        p = self.phase(name) / "done.json"
        return json.loads(p.read_text()) if p.is_file() else None


def prepare(exp: Experiment, root: Path, seed: int, resume: bool) -> RunDir:
    """Create (or check, with ``resume``) the run directory."""
    run = RunDir(root)
    digest = experiment_digest(exp, seed)
    if resume:
        if not root.is_dir():
            raise TrainError(f"--resume {root}: no such run directory")
        if not run.meta_path.is_file():
            raise TrainError(f"--resume {root}: not a run directory (no run.json)")
        try:
            meta = json.loads(run.meta_path.read_text())
        except (OSError, ValueError) as exc:
            raise TrainError(f"--resume {root}: run.json is unreadable ({exc})") from None
        if meta.get("digest") != digest:
            was = f"{meta.get('experiment')} (profile {meta.get('profile')}, seed {meta.get('seed')}, overrides {meta.get('overrides')})"
            now = f"{exp.name} (profile {exp.profile}, seed {seed}, overrides {exp.overrides})"
            raise TrainError(f"--resume {root}: the run was made from another experiment or settings: {was}; "
                             f"now {now}. Resume with the same spec, --profile, --seed and --set values")
        return run
    if root.exists() and any(root.iterdir()):
        raise TrainError(f"the run directory {root} exists and is not empty; continue it with --resume {root} or choose another --run-dir")
    try:
        root.mkdir(parents=True, exist_ok=True)
        (root / "experiment.yaml").write_text(
            f"# resolved from {exp.path} (profile {exp.profile}, overrides {exp.overrides}, seed {seed})\n"
            + yaml.safe_dump(exp.data, sort_keys=False))
        meta = {"experiment": exp.name, "spec": exp.path, "profile": exp.profile, "overrides": exp.overrides,
                "seed": seed, "digest": digest, "created": time.strftime("%Y-%m-%dT%H:%M:%S"), "argv": sys.argv}
        run.meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    except OSError as exc:
        raise TrainError(f"cannot create the run directory {root}: {exc.strerror or exc}", 3) from None
    return run


def default_run_dir(exp: Experiment) -> Path:
    return Path("runs") / f"{exp.name}-{exp.profile or 'default'}-{time.strftime('%Y%m%d-%H%M%S')}"


def configure_threads(n: int) -> None:
    """One thread budget for both pools: torch's and MuJoCo's rollout threads take turns (collection, then
    update), and OpenMP threads must not spin after a kernel while MuJoCo runs (``OMP_WAIT_POLICY``)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import torch

    torch.set_num_threads(max(1, n))


def train(exp: Experiment, run_root: Path, *, seed: int | None = None, phases: list[str] | None = None,
          device: str = "cpu", resume: bool = False, threads: int | None = None, start_from: Path | None = None,
          progress: Callable[[str, int, int, dict[str, Any]], None] | None = None,
          echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the experiment's enabled phases (or those named in ``phases``, in the experiment's order) in
    ``run_root``; returns each phase's summary. ``start_from`` (a policy folder) stands in for the result of
    the phase before the first one run (``--phase sma --start-from policies/sma_nonplastic_cpu``: the
    pre-trained policy for ``sma`` and for ``plastic``, which starts from ``pretrain`` too)."""
    seed = exp.spec.seed if seed is None else seed
    enabled = [p for p in exp.phases if p.settings.enabled]
    if phases:
        named = {exp.phase(n).name for n in phases}
        plans = [p for p in exp.phases if p.name in named]
    else:
        plans = enabled
    missing = [p for p in plans if p.algorithm not in IMPLEMENTED]
    if missing:
        names = ", ".join(f"'{p.name}' ({p.algorithm})" for p in missing)
        runnable = [p.name for p in enabled if p.algorithm in IMPLEMENTED]
        raise TrainError(f"phase {names}: this version of snnspec cannot run that algorithm yet; "
                         f"run the implemented phases with --phase {' --phase '.join(runnable)}")
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise TrainError(f"--device {device}: CUDA is not available on this machine")
    run = prepare(exp, run_root, seed, resume)
    configure_threads(threads or max(p.env.nthread for p in plans))
    summaries: dict[str, Any] = {}
    order = [p.name for p in enabled]
    stand_in: dict[str, Path] = {}
    if start_from is not None and plans:
        stand_in[_starts_from(plans[0], order)] = start_from  # "": the first phase of the experiment
    for plan in plans:
        done = run.done(plan.name)
        if done is not None:
            echo(f"phase '{plan.name}' already finished ({done.get('iterations')} iterations); skipped")
            summaries[plan.name] = done
            continue
        if plan.name not in order:
            raise TrainError(f"phase '{plan.name}' is disabled (enabled: false) in this experiment or profile")
        k = order.index(plan.name)
        before = _starts_from(plan, order)
        previous = stand_in.get(before) or plan.start_policy or (run.phase(before) / "policy" if before else None)
        if before not in stand_in and (run.phase(plan.name) / "checkpoint.pt").is_file():
            previous = None  # a resumed phase: its checkpoint holds the weights
        elif before not in stand_in and previous is not None and not (previous / "weights.pt").is_file():
            raise TrainError(f"phase '{plan.name}' starts from phase '{before}''s policy, which {run.root} does not hold yet; run that phase first")
        if plan.teacher_phase is not None:
            teacher = run.phase(plan.teacher_phase) / "policy"
            if not (teacher / "weights.pt").is_file():
                raise TrainError(f"phase '{plan.name}' distils phase '{plan.teacher_phase}''s policy, which {run.root} "
                                 f"does not hold yet; run that phase first, or give a teacher with "
                                 f"--set phases.{plan.name}.teacher=PATH")
            plan = dataclasses.replace(plan, teacher=teacher)
        runner = phase_class(plan.algorithm)(plan, run.phase(plan.name), seed=seed + k, device=device,
                                             start_from=previous, progress=progress, echo=echo)
        summaries[plan.name] = runner.run()
    return summaries


def _starts_from(plan: PhasePlan, order: list[str]) -> str:
    """The phase whose policy ``plan`` starts from: its ``start_from`` (a phase, or the policy folder it names),
    else the previous enabled phase ("" for the first, or for a disabled one)."""
    if plan.settings.start_from:
        return plan.settings.start_from
    k = order.index(plan.name) if plan.name in order else 0
    return order[k - 1] if k > 0 else ""


def phase_class(algorithm: str) -> Any:
    """The ``PhaseRun`` subclass of an algorithm (phases as data: the spec names the algorithm)."""
    if algorithm == "ppo":
        from snnspec.train.ppo_phase import PPOPhaseRun

        return PPOPhaseRun
    if algorithm == "distill":
        from snnspec.train.distill_phase import DistillPhaseRun

        return DistillPhaseRun
    if algorithm == "a2c":
        from snnspec.train.a2c_phase import A2CPhaseRun

        return A2CPhaseRun
    if algorithm == "estimator":
        from snnspec.train.estimator_phase import EstimatorPhaseRun

        return EstimatorPhaseRun
    raise TrainError(f"algorithm '{algorithm}' is not implemented")
