"""Shared fixtures: paths of the repository's specs."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
EXAMPLES = ROOT / "examples"


@pytest.fixture
def root() -> Path:
    return ROOT


def network_specs() -> list[Path]:
    """Every spec in the repository that defines a network."""
    out = []
    for p in sorted(list(SPECS.glob("*.yaml")) + list(EXAMPLES.glob("*.yaml"))):
        if "\nnetwork:" in p.read_text():
            out.append(p)
    return out
