"""``snnspec run``: simulate a network from its spec alone (every input drawn by its ``source``) and record it.

    record = simulate("net.yaml", steps=1000, batch=1, backend="torch", states=["a.v"])
    record["spikes.a"]      # [steps, batch, size] 0/1 of every spiking population
    record["state.a.v"]     # [steps, batch, size] a chosen state variable, after each step
    record["out.y"]         # every output of the network
    record["t_ms"]          # [steps] time at the end of each step

Without states the run goes in windows of ``chunk`` steps (inputs drawn a window at a time); with states it
goes step by step, as the state is only seen between calls.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import nullcontext
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from snnspec.errors import Diagnostic, SpecError, did_you_mean


def _np(x: Any) -> np.ndarray:
    return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)


def simulate(spec: str | os.PathLike[str], steps: int, batch: int = 1, backend: str = "torch", seed: int = 0,
             states: Iterable[str] = (), chunk: int = 100, progress: Callable[[int], None] | None = None) -> dict[str, np.ndarray]:
    """Run ``steps`` steps of ``batch`` samples; returns the record (see the module docstring)."""
    from snnspec.api import build_ir, load

    ir = build_ir(spec)
    missing = [i.name for i in ir.nodes("input") if i.source is None]
    if missing:
        raise SpecError([Diagnostic(str(spec), 0, 0, "network.inputs",
                                    f"{'inputs' if len(missing) > 1 else 'input'} {', '.join(repr(m) for m in missing)} "
                                    f"{'have' if len(missing) > 1 else 'has'} no source; 'snnspec run' drives a network "
                                    "from its spec alone: give each input a 'source' (poisson, constant or step), or "
                                    "run the model from Python with your own inputs")])
    kw: dict[str, Any] = {"mode": "float"} if backend == "fixed" else {}
    if backend == "torch":
        import torch

        kw["dtype"] = torch.float64
    model = load(ir, backend=backend, seed=seed, **kw)
    spiking = [p.name for p in ir.nodes("population") if p.model.spiking]
    state = model.init_state(batch)
    wanted = {name: name.replace(".", "__") for name in states}
    for name, key in wanted.items():
        if key not in state or key == "t":
            known = [k.replace("__", ".") for k in state if k != "t"]
            raise SpecError([Diagnostic(str(spec), 0, 0, "--state", f"unknown state '{name}'{did_you_mean(name, known)}; "
                                                                      f"this network has {', '.join(known)}")])
    rec: dict[str, list[np.ndarray]] = {}

    def keep(key: str, value: Any) -> None:
        rec.setdefault(key, []).append(_np(value))

    outputs = list(model.output_names)
    done = 0
    if backend == "torch" and not wanted:
        import torch

        with torch.no_grad():
            while done < steps:
                n = min(chunk, steps - done)
                out, state = model.run({}, state, outputs=outputs + spiking, steps=n)
                for k in outputs:
                    keep(f"out.{k}", out[k])
                for p in spiking:
                    keep(f"spikes.{p}", out[p])
                done += n
                if progress:
                    progress(n)
    else:
        ctx = _no_grad() if backend == "torch" else nullcontext()
        if backend == "fixed":
            model.recording = {}
        with ctx:
            while done < steps:
                if backend == "torch":
                    out, state = model.step({}, state, outputs=outputs + spiking)
                    spikes = {p: out[p] for p in spiking}
                else:
                    out, state = model.step({}, state)
                    spikes = {p: model.recording[p] for p in spiking}
                for k in outputs:
                    keep(f"out.{k}", out[k][None])
                for p in spiking:
                    keep(f"spikes.{p}", spikes[p][None])
                for name, key in wanted.items():
                    keep(f"state.{name}", state[key][None])
                done += 1
                if progress:
                    progress(1)
    result = {k: np.concatenate(v) for k, v in rec.items()}
    dt = ir.checked.constants["dt"]
    result["t_ms"] = np.arange(1, steps + 1) * dt
    return result


def _no_grad() -> Any:
    import torch

    return torch.no_grad()


def save(record: dict[str, np.ndarray], folder: Path) -> Path:
    """Write ``folder/run.npz`` atomically (a temporary file renamed into place)."""
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / "run.npz"
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".run-", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **record)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
