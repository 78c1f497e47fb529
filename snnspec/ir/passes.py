"""Passes over the graph IR: cost (memory, parameters, MACs; refuses absurd sizes) and the per-step schedule.

The schedule is a topological order of *tasks*: ``module:M`` (an ANN module), ``population:P`` (sum the
inputs, update, spike, reset) and ``plasticity:R`` (the rule of projection R, after its post population,
once its pre population and its modulators are known). A projection with ``delay: 1`` reads the previous
step's output of its source, so it adds no dependency; every other cycle is an error.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import networkx as nx

from snnspec.expr.nodes import count_ops
from snnspec.ir.build import IR
from snnspec.ir.nodes import ModuleNode, PopulationNode, ProjectionEdge
from snnspec.spec import scopes

BYTES = 4  # float32
MAX_STATE_BYTES_PER_SAMPLE = 1 << 30
MAX_PARAM_BYTES = 16 << 30


def _gib(n: int) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.1f} MiB"


def _scope_size(scope: str, e: ProjectionEdge) -> int:
    return scopes.size(scope, e.pre, e.post)


def module_macs(m: ModuleNode) -> int:
    if m.module == "conv_history":
        embed = m.layers[0][0] * m.layers[0][1] * m.history
        conv = sum(c["in"] * c["out"] * c["kernel"] * c["length_out"] for c in m.convs)
        return embed + conv + m.layers[-1][0] * m.layers[-1][1]
    return sum(a * b for a, b in m.layers)


def module_params(m: ModuleNode) -> int:
    if m.module == "constant":
        return m.size
    n = sum(a * b + b for a, b in m.layers)
    return n + sum(c["in"] * c["out"] * c["kernel"] + c["out"] for c in m.convs)


def cost(ir: IR, check_limits: bool = True) -> dict[str, Any]:
    """Fill ``graph["cost"]``; with ``check_limits``, refuse specs whose estimate is absurd."""
    g = ir.graph
    state: list[tuple[int, str, tuple]] = []  # (elements per sample, what, where)
    params: list[tuple[int, str, tuple]] = []
    learnable = 0
    macs = 0
    plastic_ops = 0
    neurons = 0
    synapses = 0
    plastic_synapses = 0
    n_pop = 0
    for name, data in g.nodes(data=True):
        node = data["ir"]
        if isinstance(node, PopulationNode):
            n_pop += 1
            neurons += node.size
            section = "populations" if node.role == "hidden" else "readouts"
            state.append((node.size * (len(node.model.state) + 1), f"population '{name}'", ("network", section, name, "size")))
            for p in node.params.values():
                if p.learnable:
                    learnable += node.size if p.scope == "neuron" else 1
        elif isinstance(node, ModuleNode):
            n = module_params(node)
            params.append((n, f"module '{name}'", ("network", "modules", name, "size")))
            learnable += n
            macs += module_macs(node)
            state.append((node.size, f"module '{name}'", ("network", "modules", name, "size")))
        elif node.kind == "modulator":
            state.append((node.size, f"modulator '{name}'", ("network", "routes")))
    for e in ir.projections():
        where = ("network", "projections", e.index)
        n_syn = int(round(e.pre * e.post * e.density))
        synapses += n_syn
        macs += n_syn
        w = e.pre * e.post + (e.post if e.bias else 0)
        params.append((w, f"projection '{e.name}' ({e.pre} x {e.post})", where))
        if e.learnable:
            learnable += w
        if e.delay:
            state.append((e.pre, f"delay buffer of '{e.name}'", where))
        if e.rule is not None:
            plastic_synapses += n_syn
            per_sample = e.pre * e.post  # the per-sample plastic weights
            per_sample += sum(_scope_size(v.scope, e) for v in e.rule.state.values())
            state.append((per_sample, f"plastic projection '{e.name}' ({e.pre} x {e.post} per sample)", where))
            for p in e.rule_params.values():
                n = _scope_size(p.scope, e)
                params.append((n, f"rule parameter '{p.name}' of '{e.name}'", where))
                if p.learnable:
                    learnable += n
            plastic_ops += sum((count_ops(q.eq.expr) + 1) * _scope_size(q.scope, e) for q in e.rule.update)
    state_bytes = (sum(s[0] for s in state) + 1) * BYTES  # + the step counter
    param_bytes = sum(p[0] for p in params) * BYTES
    if check_limits:
        for total, limit, items, what in (
            (state_bytes, MAX_STATE_BYTES_PER_SAMPLE, state, "state per sample"),
            (param_bytes, MAX_PARAM_BYTES, params, "parameters"),
        ):
            if total > limit:
                biggest = max(items, key=lambda it: it[0])
                raise ir.spec.src.error(
                    biggest[2],
                    f"absurd size: the network needs an estimated {_gib(total)} of {what} ({_gib(biggest[0] * BYTES)} "
                    f"for {biggest[1]}); the limit is {_gib(limit)}. Refused before allocating anything.",
                )
    result = {
        "populations": n_pop,
        "neurons": neurons,
        "synapses": synapses,
        "plastic_synapses": plastic_synapses,
        "learnable_parameters": learnable,
        "state_bytes_per_sample": state_bytes,
        "parameter_bytes": param_bytes,
        "macs_per_step": macs,
        "plasticity_ops_per_step": plastic_ops,
    }
    g.graph["cost"] = result
    return result


class Task(NamedTuple):
    """One task of a step: ``kind`` is ``population``, ``module`` or ``plasticity`` (``name``: the projection)."""

    kind: str
    name: str

    def __str__(self) -> str:
        return f"{self.kind}:{self.name}"


def task_graph(ir: IR) -> nx.DiGraph:
    """Dependencies between the tasks of one step (zero-delay edges only)."""
    g = ir.graph
    t = nx.DiGraph()
    order = 0
    for name, data in g.nodes(data=True):
        kind = data["ir"].kind
        if kind in ("population", "module"):
            t.add_node(Task(kind, name), order=order)
            order += 1
    for e in ir.projections():
        src_kind = g.nodes[e.source]["ir"].kind
        if e.delay == 0 and src_kind in ("population", "module"):
            t.add_edge(Task(src_kind, e.source), Task("population", e.target), projection=e.name)
        if e.rule is not None:
            task = Task("plasticity", e.name)
            t.add_node(task, order=order)
            order += 1
            t.add_edge(Task("population", e.target), task)
            if src_kind in ("population", "module"):
                t.add_edge(Task(src_kind, e.source), task)
    for name, data in g.nodes(data=True):
        node = data["ir"]
        if node.kind == "module":
            for s in node.sources:
                sk = g.nodes[s]["ir"].kind
                if sk in ("population", "module"):
                    t.add_edge(Task(sk, s), Task("module", name))
        elif node.kind == "modulator":
            for src, _, ed in g.in_edges(name, data=True):
                sk = g.nodes[src]["ir"].kind
                if sk == "module":
                    t.add_edge(Task("module", src), Task("plasticity", node.projection))
    return t


def schedule(ir: IR) -> list[dict[str, Any]]:
    """Order the per-step tasks; raise at a projection closing a zero-delay cycle."""
    t = task_graph(ir)
    try:
        cycle = nx.find_cycle(t)
    except nx.NetworkXNoCycle:
        cycle = None
    if cycle:
        names = [u.name for u, _ in cycle] + [cycle[0][0].name]
        projs = [t.edges[u, v].get("projection") for u, v in cycle]
        projs = [p for p in projs if p]
        edge = max((e for e in ir.projections() if e.name in projs), key=lambda e: e.index, default=None)
        path = ("network", "projections", edge.index) if edge else ("network",)
        raise ir.spec.src.error(path, f"cycle without delay: {' -> '.join(names)}; give one of its projections 'delay: 1'")
    steps: list[dict[str, Any]] = []
    g = ir.graph
    for task in nx.lexicographical_topological_sort(t, key=lambda n: t.nodes[n]["order"]):
        kind, name = task
        if kind == "population":
            inputs = [d["ir"].name for _, _, d in sorted(g.in_edges(name, data=True), key=lambda x: getattr(x[2]["ir"], "index", 0)) if d["ir"].kind == "projection"]
            steps.append({"op": "population", "name": name, "projections": inputs})
        elif kind == "module":
            steps.append({"op": "module", "name": name})
        else:
            steps.append({"op": "plasticity", "projection": name})
    delayed = [e.name for e in ir.projections() if e.delay]
    if delayed:
        steps.append({"op": "store_delayed", "projections": delayed})
    g.graph["schedule"] = steps
    return steps
