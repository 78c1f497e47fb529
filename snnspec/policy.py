"""Trained policies as folders: the network spec, its weights and the metrics of the run that made them.

    policies/sma_nonplastic_cpu/
        policy.yaml     the network spec (includes resolve against the standard library)
        weights.pt      {"net": state dict of the generated network, "log_std": [A], "drive": how a control
                        step drives the network (steps_per_input, reset, readout), "spec_sha256": ...}
        metrics.json    what the run measured (walk test, samples, minutes, command line) and how the
                        environment defined the privileged vector e ("env": {"privileged": ...})

    policy = snnspec.policy.load("policies/sma_nonplastic_cpu")      # an ActorCritic, ready to step
    state = policy.init_state(64)
    action, state = policy.act(obs, privileged, state)
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any


class PolicyError(Exception):
    """A policy folder is missing a file, or its weights do not fit its spec."""


def save(folder: Path, policy: Any, spec_path: Path, metrics: dict[str, Any], text: str | None = None) -> None:
    """Write ``policy`` (an ``ActorCritic``) and the spec it was compiled from into ``folder`` (atomically
    per file: a reader never sees a half-written one). ``text``: the spec as it was read when the policy was
    built (a run passes it, so that an edit of the file during the run does not reach the folder); None reads
    ``spec_path`` now."""
    import torch

    folder.mkdir(parents=True, exist_ok=True)
    if text is None:
        text = Path(spec_path).read_text(encoding="utf-8")
    tmp = folder / ".policy.yaml.tmp"
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, folder / "policy.yaml")
    weights = {"net": {k: v.detach().cpu() for k, v in policy.net.state_dict().items()},
               "log_std": policy.log_std.detach().cpu(), "drive": policy.drive.to_dict(),
               "spec_sha256": hashlib.sha256(text.encode()).hexdigest()}
    tmp = folder / ".weights.pt.tmp"
    torch.save(weights, tmp)
    os.replace(tmp, folder / "weights.pt")
    tmp = folder / ".metrics.json.tmp"
    tmp.write_text(json.dumps(metrics, indent=2) + "\n")
    os.replace(tmp, folder / "metrics.json")


def load(folder: str | os.PathLike[str], device: str = "cpu") -> Any:
    """The ``ActorCritic`` stored in ``folder``."""
    import torch

    import snnspec
    from snnspec.train.actor_critic import ActorCritic, Drive

    folder = Path(folder)
    for name in ("policy.yaml", "weights.pt"):
        if not (folder / name).is_file():
            raise PolicyError(f"{folder} is not a policy folder: {name} is missing")
    weights = torch.load(folder / "weights.pt", map_location="cpu", weights_only=True)
    net = snnspec.load(folder / "policy.yaml", backend="torch", device=device)
    policy = ActorCritic(net, int(weights["log_std"].numel()), drive=Drive.of(weights.get("drive")))
    try:
        net.load_state_dict(weights["net"])
    except RuntimeError as exc:
        raise PolicyError(f"{folder}/weights.pt does not fit {folder}/policy.yaml: {exc}") from None
    with torch.no_grad():
        policy.log_std.copy_(weights["log_std"])
    return policy


def metrics(folder: str | os.PathLike[str]) -> dict[str, Any]:
    path = Path(folder) / "metrics.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def privileged_mode(folder: str | os.PathLike[str]) -> str:
    """How the run that trained the policy in ``folder`` defined the privileged vector e (``EnvConfig.privileged``:
    "raw", "effective" or "effective_delta"): from its metrics.json, else from the resolved experiment.yaml in
    the folder or in the run directory two levels up (runs/NAME/PHASE/policy); "raw" where none says."""
    import yaml

    folder = Path(folder)
    m = metrics(folder)
    if isinstance(m.get("env"), dict) and "privileged" in m["env"]:
        return str(m["env"]["privileged"])
    for path in (folder / "experiment.yaml", folder.parent.parent / "experiment.yaml"):
        if path.is_file():
            data = _mapping(yaml.safe_load(path.read_text(encoding="utf-8")))
            name = m.get("phase") if isinstance(m.get("phase"), str) else None  # hand-written metrics may differ
            own = _mapping(_mapping(_mapping(data.get("phases")).get(name)).get("env"))
            return str(own.get("privileged") or _mapping(data.get("env")).get("privileged") or "raw")
    return "raw"


def _mapping(value: Any) -> dict:
    """``value`` if it is a mapping, else an empty one (a hand-edited YAML file may hold anything)."""
    return value if isinstance(value, dict) else {}


def privileged_mismatch(folder: str | os.PathLike[str], mode: str) -> str | None:
    """Why the policy in ``folder`` cannot act in an environment whose privileged vector is ``mode``: its
    actor reads e and was trained with e defined otherwise; None when it can (or its actor does not read e)."""
    from snnspec.ir.build import build_ir

    folder = Path(folder)
    theirs = privileged_mode(folder)
    if theirs == mode or not (folder / "policy.yaml").is_file():
        return None
    if "privileged" not in build_ir(str(folder / "policy.yaml")).inputs_read(["action"]):
        return None
    return (f"the policy in {folder} reads the privileged vector e as 'privileged: {theirs}' defined it, but "
            f"this environment has 'privileged: {mode}'; set env.privileged: {theirs}")


def transfer(policy: Any, folder: Path) -> list[str]:
    """Initialise ``policy``'s network from the policy in ``folder`` where names and shapes agree (a phase
    starting from the previous one's result); returns the names taken. Projections match by their endpoints
    when their names differ: the plastic spec's ``plastic`` (h2 -> h3) takes the pre-trained ``h2_h3`` weights
    as its W0. The action std is the new phase's own (its ``init_std``)."""
    import torch

    from snnspec.ir.build import build_ir

    weights = torch.load(folder / "weights.pt", map_location="cpu", weights_only=True)
    given = dict(weights["net"])
    if (folder / "policy.yaml").is_file():
        theirs = {(e.source, e.target): e.name for e in build_ir(str(folder / "policy.yaml")).projections()}
        for e in policy.net.ir.projections():
            src = theirs.get((e.source, e.target))
            if src is None or src == e.name:
                continue
            for suffix in ("__W", "__b"):
                key = f"params.{src}{suffix}"
                if key in given and f"params.{e.name}{suffix}" not in given:
                    given[f"params.{e.name}{suffix}"] = given.pop(key)
    own = policy.net.state_dict()
    taken = [k for k, v in given.items() if k in own and own[k].shape == v.shape]
    policy.net.load_state_dict({k: given[k] for k in taken}, strict=False)
    return taken
