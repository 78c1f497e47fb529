"""The lowered model: what every backend prints, built once from the IR.

The IR (``ir/``) is a graph; a backend needs tables. This module makes them, the same for every target:

    tensors   every parameter and weight of the generated module, named ``owner__param``, in the order
              populations (their parameters), then projections (W, b, the rule's parameters)
    state     every per-sample state variable, ``owner__var``: neuron states, delay lines, rule states and the
              plastic deviation ``dW`` of each plastic projection (W = W0 + dW), and the step counter ``t``
    constants the parameters fixed at compile time (not learnable, one value per population or projection),
              which the generated functions inline; one generated function per (model, constants) "variant"
    routes    the slice of a module's output that feeds each rule modulator, with the modulator's scope
    essential the modules the dynamics need (they feed a population or a modulator), not only an output
    window    the window plan: the schedule's tasks split into those evaluated over a whole window at once
              before the stepped group, the group (stepped), and those batched again after it

A backend adds its own annotations (the fixed backend a format per tensor and state) and prints.
"""

from __future__ import annotations

import keyword
from collections.abc import Hashable, Iterable
from dataclasses import dataclass, field
from typing import Any

import networkx as nx

from snnspec.ir.build import IR
from snnspec.ir.nodes import InputNode, ModuleNode, PopulationNode, ProjectionEdge, RouteEdge
from snnspec.ir.passes import Task, task_graph
from snnspec.spec import scopes
from snnspec.spec.check import ParamDef


def mangle(name: str, reserved: Iterable[str]) -> str:
    """A spec symbol as a target-language name: keywords and the generated code's own names get a trailing '_'."""
    return name + "_" if keyword.iskeyword(name) or name in reserved else name


def constants(params: dict[str, ParamDef]) -> dict[str, float]:
    """The parameters fixed at compile time: not learnable, one plain value per population or projection."""
    return {k: float(p.value) for k, p in params.items()
            if not p.learnable and p.scope in ("population", "projection") and p.init is None and p.value is not None}


@dataclass(frozen=True)
class Tensor:
    """A parameter or weight of the generated module. ``kind``: ``neuron`` or ``rule`` (a parameter of the
    owner's model or rule, from ``source``), ``weight`` (a projection's W) or ``bias``; ``constant`` parameters
    are also inlined into the generated functions."""

    name: str
    kind: str
    owner: str  # the population or projection
    param: str  # the parameter's name, or W, b
    shape: list[int]
    fan_in: int
    learnable: bool
    source: ParamDef | None = None
    init: dict[str, Any] | None = None  # weight and bias initialisers
    mask: bool = False  # a sparse weight: pruned synapses held at zero
    constant: bool = False


@dataclass(frozen=True)
class State:
    """A per-sample state variable: ``kind`` is ``neuron`` (of ``owner``'s model), ``delay``, ``rule`` (scope
    ``scope``), ``dW`` or ``counter`` (``t``)."""

    name: str
    kind: str
    owner: str
    var: str
    shape: list[int]
    init: float
    scope: str = ""


@dataclass(frozen=True)
class Route:
    """``modulator = source[lo:hi]`` for ``projection.modulator``, indexed by ``index`` (a rule scope)."""

    projection: str
    modulator: str
    source: str
    lo: int
    hi: int
    index: str


@dataclass(frozen=True)
class WindowPlan:
    """The schedule's tasks in three runs, each in schedule order: ``before`` and ``after`` the stepped
    ``group`` a backend may evaluate over a whole window at once (one matrix multiply for all steps); the group
    must step, because its tasks read what its own plasticity or delays wrote in an earlier step."""

    before: list[Task]
    group: list[Task]
    after: list[Task]


def window_plan(ir: IR, batched: bool = True) -> WindowPlan:
    """The group holds every population with a plastic or delayed input, every plasticity task, the sources
    of delayed projections, and whatever lies on a path between two of them. ``batched=False`` steps
    everything (a plain stepped reference)."""
    tg = task_graph(ir)
    order = [Task(s["op"], s.get("name") or s.get("projection")) for s in ir.schedule if s["op"] != "store_delayed"]
    if not batched:
        return WindowPlan([], order, [])
    stepped: set[Task] = set()
    for e in ir.projections():
        if e.plastic:
            stepped |= {Task("population", e.target), Task("plasticity", e.name)}
        if e.delay:
            stepped.add(Task("population", e.target))
            kind = ir.node(e.source).kind
            if kind in ("population", "module"):
                stepped.add(Task(kind, e.source))
    changed = True
    while changed and stepped:
        changed = False
        for n in tg.nodes:
            if n in stepped:
                continue
            if nx.ancestors(tg, n) & stepped and nx.descendants(tg, n) & stepped:
                stepped.add(n)
                changed = True
    after = {n for s in stepped for n in nx.descendants(tg, s)} - stepped
    return WindowPlan([n for n in order if n not in stepped and n not in after], [n for n in order if n in stepped],
                      [n for n in order if n in after])


@dataclass
class Lowered:
    """The tables of one network (see the module docstring)."""

    ir: IR
    populations: dict[str, PopulationNode]
    projections: list[ProjectionEdge]
    inputs: dict[str, InputNode]
    modules: dict[str, ModuleNode]
    tensors: list[Tensor] = field(default_factory=list)
    state: list[State] = field(default_factory=list)
    masks: dict[str, dict[str, Any]] = field(default_factory=dict)
    routes: dict[str, Route] = field(default_factory=dict)  # by "projection.modulator"
    essential: set[str] = field(default_factory=set)
    pop_constants: dict[str, dict[str, float]] = field(default_factory=dict)
    rule_constants: dict[str, dict[str, float]] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.ir.name

    @property
    def synapse_state(self) -> list[str]:
        """The per-synapse rule states and dW of every plastic projection (what the trace penalty covers)."""
        return [s.name for s in self.state if s.kind == "dW" or (s.kind == "rule" and s.scope == "synapse")]

    def projection(self, name: str) -> ProjectionEdge:
        return next(e for e in self.projections if e.name == name)

    def incoming(self, pop: str) -> list[ProjectionEdge]:
        """The projections into ``pop``, in network order (their currents add up)."""
        return [e for e in self.projections if e.target == pop]

    def feeds(self, node: str) -> bool:
        """Whether ``node`` is the source of a projection."""
        return any(e.source == node for e in self.projections)

    def inputs_meta(self) -> dict[str, dict[str, Any]]:
        return {i.name: {"size": i.size, "history": i.history, **({"source": i.source} if i.source else {})}
                for i in self.inputs.values()}

    def outputs_meta(self) -> dict[str, str]:
        return {name: o["node"] for name, o in self.ir.graph.graph["outputs"].items()}

    def modules_meta(self) -> dict[str, dict[str, Any]]:
        return {m.name: m.to_dict() for m in self.modules.values()}

    def schedule_lines(self) -> list[str]:
        return [f"{s['op']} {s.get('name') or s.get('projection') or ''}".strip() for s in self.ir.schedule]


def variant_names(owners: Iterable[tuple[str, str, Hashable]]) -> tuple[dict[Hashable, str], dict[str, str]]:
    """Name one generated function per distinct ``key`` of ``(owner, base, key)``: the first key of a base is
    called ``base``, the next ones ``base_2``, ``base_3`` ... Returns (name per key in first-seen order, name
    per owner)."""
    names: dict[Hashable, str] = {}
    per_owner: dict[str, str] = {}
    count: dict[str, int] = {}
    for owner, base, key in owners:
        if key not in names:
            count[base] = count.get(base, 0) + 1
            names[key] = base if count[base] == 1 else f"{base}_{count[base]}"
        per_owner[owner] = names[key]
    return names, per_owner


def essential_modules(ir: IR) -> set[str]:
    """Modules whose output the dynamics need (they feed a population or a modulator), not just an output."""
    g = ir.graph
    return {m.name for m in ir.nodes("module")
            if any(ir.node(d).kind in ("population", "modulator") for d in nx.descendants(g, m.name))}


def lower(ir: IR) -> Lowered:
    """The lowered model of ``ir``."""
    low = Lowered(ir, {p.name: p for p in ir.nodes("population")}, ir.projections(),
                  {i.name: i for i in ir.nodes("input")}, {m.name: m for m in ir.nodes("module")})
    for p in low.populations.values():
        consts = constants(p.params)
        low.pop_constants[p.name] = consts
        for pname, pd in p.params.items():
            low.tensors.append(Tensor(f"{p.name}__{pname}", "neuron", p.name, pname, [p.size] if pd.scope == "neuron" else [], 1,
                                      pd.learnable, source=pd, constant=pname in consts))
        for v, vd in p.model.state.items():
            low.state.append(State(f"{p.name}__{v}", "neuron", p.name, v, [p.size], vd.init))
    for e in low.projections:
        w = f"{e.name}__W"
        low.tensors.append(Tensor(w, "weight", e.name, "W", [e.pre, e.post], e.pre, e.learnable, init=e.weight.to_dict(),
                                  mask=e.masked))
        if e.masked:
            low.masks[w] = e.mask_recipe()
        if e.bias:
            low.tensors.append(Tensor(f"{e.name}__b", "bias", e.name, "b", [e.post], e.pre, e.learnable,
                                      init={"dist": "kaiming_uniform", "scale": 1.0}))
        if e.delay:
            low.state.append(State(f"{e.name}__delay", "delay", e.name, "delay", [e.pre], 0.0))
        if e.rule is None:
            continue
        consts = constants(e.rule_params)
        low.rule_constants[e.name] = consts
        for pname, pd in e.rule_params.items():
            low.tensors.append(Tensor(f"{e.name}__{pname}", "rule", e.name, pname, scopes.shape(pd.scope, e.pre, e.post), e.pre,
                                      pd.learnable, source=pd, constant=pname in consts))
        for v, vd in e.rule.state.items():
            low.state.append(State(f"{e.name}__{v}", "rule", e.name, v, scopes.shape(vd.scope, e.pre, e.post),
                                   vd.init, vd.scope))
        low.state.append(State(f"{e.name}__dW", "dW", e.name, "dW", [e.pre, e.post], 0.0, "synapse"))
    low.state.append(State("t", "counter", "", "t", [], 0.0))
    for _, _, d in ir.graph.edges(data=True):
        r = d["ir"]
        if isinstance(r, RouteEdge):
            proj, mod = r.target.split(".", 1)
            low.routes[r.target] = Route(proj, mod, r.source, r.lo, r.hi, low.projection(proj).rule.modulators[mod])
    low.essential = essential_modules(ir)
    return low
