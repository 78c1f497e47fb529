"""``snnspec export``: a training checkpoint as a policy folder, so that any kept iteration of a phase can be
evaluated (walk test, adapt-test) like the phase's final policy -- learning curves of what the robot does.

    RUN/<phase>/ckpt_000100.pt   ->   RUN/<phase>/policy_000100/{policy.yaml, weights.pt, metrics.json}

The network is rebuilt from the run's resolved ``experiment.yaml`` (the phase's policy spec, its drive and the
privileged vector e it was trained with) and takes the checkpoint's weights. The spec text is the one the run
read: the checkpoint's own (checkpoints record it), else the finished phase's ``policy/policy.yaml``, else the
spec file the experiment names (an older checkpoint of an unfinished phase; an edit since then shows as weights
that do not fit, which is reported).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any


class ExportError(Exception):
    """The checkpoint cannot be turned into a policy folder; the message says which file and why."""


def checkpoint_path(path: Path) -> Path:
    """``path`` itself, or a phase folder's resume checkpoint (``checkpoint.pt``)."""
    return path / "checkpoint.pt" if path.is_dir() else path


def default_output(ckpt_file: Path, iteration: int) -> Path:
    """``RUN/<phase>/policy_<iteration>`` beside the checkpoint."""
    return ckpt_file.parent / f"policy_{iteration:06d}"


def _spec_text(snap: dict[str, Any], phase_dir: Path, spec_file: Path) -> tuple[str, str]:
    """(the policy spec's text, where it came from)."""
    if isinstance(snap.get("spec_text"), str):
        return snap["spec_text"], "the checkpoint"
    final = phase_dir / "policy" / "policy.yaml"
    if final.is_file():
        return final.read_text(encoding="utf-8"), str(final)
    if not spec_file.is_file():
        raise ExportError(f"the checkpoint does not record its policy spec, and {spec_file} (the experiment's) is gone")
    return spec_file.read_text(encoding="utf-8"), str(spec_file)


def export(path: Path, out: Path | None = None, *, force: bool = False) -> tuple[Path, dict[str, Any]]:
    """Write the checkpoint at ``path`` (a ``ckpt_*.pt``/``checkpoint.pt`` file, or a phase folder) as a policy
    folder at ``out`` (default: ``policy_<iteration>`` beside it); returns (the folder, its metrics)."""
    from snnspec import policy as policy_io
    from snnspec.errors import SpecError
    from snnspec.sim.env import QuadrupedEnv
    from snnspec.train import checkpoint as ckpt
    from snnspec.train.actor_critic import ActorCritic, Drive
    from snnspec.train.experiment import load_experiment

    import snnspec

    ckpt_file = checkpoint_path(Path(path))
    try:
        snap = ckpt.load(ckpt_file)
    except ckpt.CheckpointError as exc:
        raise ExportError(str(exc)) from None
    phase_dir = ckpt_file.parent
    run_dir = phase_dir.parent
    resolved = run_dir / "experiment.yaml"
    if not resolved.is_file():
        raise ExportError(f"{ckpt_file}: no {resolved} beside it; export reads the run directory that "
                          "`snnspec train` wrote (RUN/<phase>/<checkpoint>)")
    name = snap.get("phase")
    try:
        plan = load_experiment(resolved).phase(str(name))
    except SpecError as exc:
        raise ExportError(f"{resolved}: {exc}") from None
    iteration = int(snap.get("iteration", 0))
    out = Path(out) if out is not None else default_output(ckpt_file, iteration)
    if out.exists() and any(out.iterdir()) and not force:
        raise ExportError(f"{out} exists and is not empty; choose another -o or pass --force to overwrite it")

    text, spec_from = _spec_text(snap, phase_dir, Path(plan.policy))
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / Path(plan.policy).name
        spec.write_text(text, encoding="utf-8")
        try:
            net = snnspec.load(spec, backend="torch", device="cpu")
        except SpecError as exc:
            raise ExportError(f"the policy spec from {spec_from} no longer compiles: {exc}") from None
    policy = ActorCritic(net, QuadrupedEnv.action_dim, plan.settings.init_std, Drive.of(plan.settings.actor))
    try:
        policy.load_state_dict(snap["policy"])
    except (RuntimeError, KeyError) as exc:
        raise ExportError(f"{ckpt_file}: its weights do not fit the policy spec from {spec_from}: {exc}") from None
    samples = iteration * plan.settings.num_envs * plan.settings.steps_per_env
    metrics = {"phase": plan.name, "algorithm": plan.algorithm, "policy_spec": str(plan.policy),
               "iterations": iteration, "samples": samples, "minutes": round(float(snap.get("elapsed_s", 0.0)) / 60, 2),
               "exported_from": str(ckpt_file), "first_walk": snap.get("first_walk"), "last_walk": snap.get("last_walk"),
               "env": {"privileged": plan.env.privileged}}
    policy_io.save(out, policy, spec, metrics, text=text)
    return out, metrics
