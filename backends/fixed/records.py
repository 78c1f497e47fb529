"""The records the fixed-point templates print: one per generated neuron step and one per generated rule step.

``lower.neuron_context`` and ``lower.rule_context`` fill them; ``templates/neuron.py.j2`` and
``templates/rule.py.j2`` read their fields. ``lines`` are already target code (``lower.FixedPrinter`` for the
integer step, ``FloatPrinter`` for the float64 reference); ``tables`` are the lookup tables those lines index
(functions of ``t`` or of a bounded integer, tabulated at compile time).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class FixedNeuron:
    """One neuron model with one set of inlined constants and formats (a "variant"): ``neuron_<name>``."""

    name: str  # the variant's name
    model: str  # the spec's model name
    doc: str
    equations: list[str]
    constants: dict[str, float]
    formats: dict[str, dict[str, Any]]  # per state variable: its fixed-point format (Fmt.to_dict)
    start: list[str]  # SSA names of the states at the start of a step
    final: list[str]  # ... and at its end
    params: list[str]
    out: str  # the SSA name the population emits
    lines: list[str]  # the step
    tables: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class FixedRule:
    """One rule with one set of inlined constants and formats: ``rule_<name>``; ``sites`` counts its rounding
    sites (the QAT runtime numbers them from the rule's ``site_base``)."""

    name: str
    rule: str  # the spec's rule name
    doc: str
    equations: list[str]
    schedules: dict[str, str]
    constants: dict[str, float]
    formats: dict[str, dict[str, Any]]  # per rule state, and W
    start: list[str]
    final: list[str]
    modulators: list[str]
    params: list[str]
    lines: list[str]
    tables: list[dict[str, Any]] = field(default_factory=list)
    sites: int = 0
