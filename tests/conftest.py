"""Shared fixtures: paths of the repository's specs; a window with every gradient, for native-vs-eager checks."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
from types import ModuleType
from typing import Callable

import pytest

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
EXAMPLES = ROOT / "examples"


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture
def benchmark_script() -> Callable[[str], ModuleType]:
    """Import a script of ``benchmarks/`` by its name (they are scripts, not a package)."""

    def load(name: str) -> ModuleType:
        spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load


def fuzz_examples(n: int) -> int:
    """``n`` hypothesis examples, times ``SNNSPEC_FUZZ_SCALE`` (default 1) for a deeper search on demand:
    ``SNNSPEC_FUZZ_SCALE=20 python -m pytest tests/test_fuzz_codegen.py --hypothesis-seed=7``."""
    return max(1, round(n * float(os.environ.get("SNNSPEC_FUZZ_SCALE", "1"))))


def network_specs() -> list[Path]:
    """Every spec in the repository that defines a network."""
    out = []
    for p in sorted(list(SPECS.glob("*.yaml")) + list(EXAMPLES.glob("*.yaml"))):
        if "\nnetwork:" in p.read_text():
            out.append(p)
    return out


def window_with_grads(model, X: dict, start: dict, weight=None, outputs=None) -> tuple[dict, dict, dict]:
    """One window of ``model`` from ``start`` with gradients on every input and start state: (outputs, final
    states, gradients of the parameters, of the inputs ``input <k>`` and of the start states ``start <k>``).
    Loss: ``Σ y·weight`` (``y`` the output "y", weight 1 if None) plus each final state times 0.1 (i + 1)."""
    model.zero_grad()
    xs = {k: v.clone().requires_grad_(True) for k, v in X.items()}
    st0 = {k: v.clone().requires_grad_(k != "t") for k, v in start.items()}
    out, st1 = model.run(xs, st0, outputs=outputs)
    y = out["y"] if weight is None else out["y"] * weight
    (y.sum() + sum((v * (i + 1) * 0.1).sum() for i, (k, v) in enumerate(st1.items()) if k != "t")).backward()
    grads = {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}
    grads.update({f"input {k}": v.grad.clone() for k, v in xs.items()})
    grads.update({f"start {k}": v.grad.clone() for k, v in st0.items() if v.grad is not None})
    return {k: v.detach() for k, v in out.items()}, {k: v.detach() for k, v in st1.items()}, grads
