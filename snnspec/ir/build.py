"""Build the graph IR from a checked spec, then run the passes in order.

    load_spec ─▶ check_spec ─▶ build_graph ─▶ passes.schedule ─▶ passes.cost ─▶ IR

``build_graph`` resolves names (models, rules, overrides, routes) and infers every shape; each problem
is raised at the field that caused it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import networkx as nx

from snnspec.errors import Collector, Path, SpecError, did_you_mean, suggest
from snnspec.ir.nodes import FeedEdge, InputNode, ModulatorNode, ModuleNode, PopulationNode, ProjectionEdge, RouteEdge
from snnspec.spec import scopes
from snnspec.spec.check import Checked, InitDef, ParamDef, check_spec, constant, init_def
from snnspec.spec.loader import Located, Spec, library_hint, load_spec
from snnspec.spec.models import ConstantModule, ConvHistoryModule, FieldConnectivity, Init, MlpModule, Network

_ROUTE_SOURCE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[\s*(-?\d*)\s*:\s*(-?\d*)\s*\])?\s*$")
_ROUTE_TARGET = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\.\s*([A-Za-z_][A-Za-z0-9_]*)\s*$")


@dataclass
class IR:
    """The compiled network: the graph, the checked definitions and where everything came from."""

    graph: nx.MultiDiGraph
    checked: Checked

    @property
    def spec(self) -> Spec:
        return self.checked.spec

    @property
    def name(self) -> str:
        return self.graph.graph["name"]

    def nodes(self, kind: str) -> list[Any]:
        return [d["ir"] for _, d in self.graph.nodes(data=True) if d["ir"].kind == kind]

    def node(self, name: str) -> Any:
        return self.graph.nodes[name]["ir"]

    def projections(self) -> list[ProjectionEdge]:
        edges = [d["ir"] for _, _, d in self.graph.edges(data=True) if d["ir"].kind == "projection"]
        return sorted(edges, key=lambda e: e.index)

    def inputs_read(self, outputs: list[str] | tuple[str, ...]) -> list[str]:
        """The network inputs that the named outputs depend on (their ancestors in the graph): a deployed
        policy's ``action`` may not read ``privileged`` even though its training targets do."""
        wanted = self.graph.graph["outputs"]
        found: set[str] = set()
        for name in outputs:
            node = wanted[name]["node"] if name in wanted else name
            found |= {n for n in nx.ancestors(self.graph, node) | {node} if self.node(n).kind == "input"}
        return sorted(found)

    @property
    def schedule(self) -> list[dict[str, Any]]:
        return self.graph.graph["schedule"]

    @property
    def cost(self) -> dict[str, Any]:
        return self.graph.graph["cost"]


def build_ir(spec_or_path: Spec | str, check_limits: bool = True) -> IR:
    """Load (if given a path), check, build and run every pass; raise :class:`SpecError` on any problem."""
    from snnspec.ir import passes

    spec = load_spec(spec_or_path) if not isinstance(spec_or_path, Spec) else spec_or_path
    checked = check_spec(spec)
    if spec.root.network is None:
        raise spec.src.error((), "this spec defines no 'network' (a library spec validates but does not compile)")
    graph = build_graph(checked)
    ir = IR(graph, checked)
    passes.cost(ir, check_limits=check_limits)  # sizes first: refuse absurd specs before anything else
    passes.schedule(ir)
    return ir


class _Ctx:
    def __init__(self, checked: Checked) -> None:
        self.checked = checked
        self.spec = checked.spec
        self.src = checked.spec.src
        assert checked.spec.root.network is not None
        self.net: Network = checked.spec.root.network

    def error(self, path: Path, message: str, key: bool = False, col_offset: int = 0) -> SpecError:
        return self.src.error(("network",) + tuple(path), message, key=key, col_offset=col_offset)

    def located(self, path: Path) -> Located[Any]:
        return Located("network", None, self.src, ("network",) + tuple(path))


def _override(ctx: _Ctx, path: Path, base: dict[str, ParamDef], overrides: dict[str, Any], owner: str) -> dict[str, ParamDef]:
    """Apply ``params:`` overrides of a population or rule binding to the definition's parameters."""
    out = {k: ParamDef(p.name, p.scope, p.value, p.init, p.learnable) for k, p in base.items()}
    env = {**ctx.checked.constants, **{k: p.value for k, p in out.items() if p.value is not None}}
    loc = ctx.located(path)
    for name, v in overrides.items():
        if name not in out:
            hint = did_you_mean(name, out)
            known = f"; it has {', '.join(out)}" if out and not hint else ""
            raise ctx.error(path + (name,), f"{owner} has no parameter '{name}'{hint}{known}", key=True)
        p = out[name]
        if isinstance(v, Init):
            p.init, p.value = init_def(loc, (name,), v, env), None
        else:
            p.value, p.init = constant(loc, (name,), v, env), None
            env[name] = p.value
    return out


def build_graph(checked: Checked) -> nx.MultiDiGraph:
    ctx = _Ctx(checked)
    net = ctx.net
    g = nx.MultiDiGraph(name=checked.spec.name, doc=checked.spec.root.doc or net.doc)
    where: dict[str, Path] = {}

    def add(name: str, payload: Any, path: Path) -> None:
        if name in where:
            first = ctx.src.pos(("network",) + where[name], key=True)
            raise ctx.error(path, f"the name '{name}' is already used (line {first.line}); inputs, populations, readouts and modules share one namespace", key=True)
        where[name] = path
        g.add_node(name, ir=payload)

    # Each phase checks every item and reports all their errors at once; a phase with errors stops the build
    # before the next (whose checks would only repeat them: a projection to a population that failed).
    errors = Collector()

    # inputs
    for name, inp in net.inputs.items():
        with errors.item():
            fields = [(f.name, f.size, f.scale) for f in inp.fields]
            if fields and sum(f[1] for f in fields) != inp.size:
                total = sum(f[1] for f in fields)
                raise ctx.error(("inputs", name, "fields"), f"the field sizes add up to {total}, but the input has size {inp.size}")
            seen: set[str] = set()
            for i, (fname, _, _) in enumerate(fields):
                if fname in seen:
                    raise ctx.error(("inputs", name, "fields", i, "name"), f"field name '{fname}' is used twice")
                seen.add(fname)
            add(name, InputNode(name, inp.size, inp.history, fields, source=_source(ctx, name, inp)), ("inputs", name))

    # populations and readouts
    for section, role in (("populations", "hidden"), ("readouts", "readout")):
        for name, pop in getattr(net, section).items():
            with errors.item():
                if pop.model not in checked.neurons:
                    hint = library_hint("neurons", pop.model, ctx.spec) or suggest(pop.model, checked.neurons)
                    raise ctx.error((section, name, "model"), f"unknown neuron model '{pop.model}'{hint}")
                model = checked.neurons[pop.model]
                if role == "readout" and model.spiking:
                    raise ctx.error((section, name, "model"), f"a readout needs a non-spiking model; '{pop.model}' spikes (use a model without 'spike', or put it under populations)")
                params = _override(ctx, (section, name, "params"), model.params, pop.params, f"neuron model '{pop.model}'")
                add(name, PopulationNode(name, pop.size, model, params, role), (section, name))

    errors.raise_if_any()

    # modules (shapes need their sources, which may be other modules: resolve in dependency order)
    pending = dict(net.modules)
    progress = True
    while pending and progress:
        progress = False
        for name, mod in list(pending.items()):
            srcs = [] if isinstance(mod, ConstantModule) else mod.source
            for i, s in enumerate(srcs):
                if s not in where and s not in pending:
                    known = list(where) + list(net.modules)
                    raise ctx.error(("modules", name, "from", i), f"unknown source '{s}'{suggest(s, known)}")
            if any(s in pending for s in srcs):
                continue
            add(name, _module(ctx, g, name, mod), ("modules", name))
            for s in srcs:
                g.add_edge(s, name, key=f"{s}->{name}", ir=FeedEdge(s, name))
            del pending[name]
            progress = True
    if pending:
        name = next(iter(pending))
        raise ctx.error(("modules", name, "from"), f"modules {', '.join(pending)} read from each other in a cycle")

    # projections
    names: dict[str, int] = {}
    for i, proj in enumerate(net.projections):
        with errors.item():
            path: Path = ("projections", i)
            for end, ref in (("from", proj.source), ("to", proj.target)):
                if ref not in where:
                    raise ctx.error(path + (end,), f"unknown {'source' if end == 'from' else 'target'} '{ref}'{suggest(ref, where)}")
            src, dst = g.nodes[proj.source]["ir"], g.nodes[proj.target]["ir"]
            if dst.kind != "population":
                raise ctx.error(path + ("to",), f"a projection must end at a population or readout; '{proj.target}' is {'an' if dst.kind == 'input' else 'a'} {dst.kind}")
            if src.kind == "input" and src.history > 1:
                raise ctx.error(path + ("from",), f"input '{proj.source}' is a window of {src.history} frames; windows feed modules, not projections")
            pname = proj.name or f"{proj.source}_{proj.target}"
            if pname in names:
                raise ctx.error(path + (("name",) if proj.name else ()), f"projection name '{pname}' is already used by projections[{names[pname]}]; give it a 'name'")
            names[pname] = i
            density, seed, rows = 1.0, None, None
            if isinstance(proj.connectivity, FieldConnectivity):
                rows = _field_rows(ctx, path + ("connectivity",), proj.connectivity, src)
                density = len(rows) / src.out_size
                if density == 1.0:
                    rows = None  # every field connects: dense
            elif not isinstance(proj.connectivity, str):
                density, seed = proj.connectivity.p, proj.connectivity.seed
            weight = init_def(ctx.located(path), ("weight",), proj.weight, ctx.checked.constants)
            rule, rule_params = None, {}
            if proj.rule is not None:
                rname = proj.rule.name
                if rname not in checked.rules:
                    hint = library_hint("rules", rname, ctx.spec) or suggest(rname, checked.rules)
                    raise ctx.error(path + ("rule",), f"unknown rule '{rname}'{hint}")
                rule = checked.rules[rname]
                if not rule.writes_weight:
                    raise ctx.error(path + ("rule",), f"rule '{rname}' never assigns W, so it cannot make a projection plastic (it is a fragment for 'extends')")
                rule_params = _override(ctx, path + ("rule", "params"), rule.params, proj.rule.params, f"rule '{rname}'")
            edge = ProjectionEdge(pname, proj.source, proj.target, src.out_size, dst.size, weight, proj.bias,
                                  proj.learnable, proj.delay, density, seed, rows, rule, rule_params, index=i)
            g.add_edge(proj.source, proj.target, key=pname, ir=edge)
    errors.raise_if_any()

    for name, pop in net.populations.items():
        if not any(d["ir"].kind == "projection" for _, _, d in g.in_edges(name, data=True)):
            raise ctx.error(("populations", name), f"population '{name}' receives no projection", key=True)
    for name in net.readouts:
        if not any(d["ir"].kind == "projection" for _, _, d in g.in_edges(name, data=True)):
            raise ctx.error(("readouts", name), f"readout '{name}' receives no projection", key=True)

    _routes(ctx, g)

    # outputs
    outputs: dict[str, dict[str, Any]] = {}
    for oname, ref in net.outputs.items():
        if ref not in where:
            raise ctx.error(("outputs", oname), f"unknown node '{ref}'{suggest(ref, where)}")
        node = g.nodes[ref]["ir"]
        outputs[oname] = {"node": ref, "size": node.out_size}
    g.graph["outputs"] = outputs
    return g


def _field_rows(ctx: _Ctx, path: Path, conn: FieldConnectivity, src: Any) -> list[int]:
    """The presynaptic rows of a projection that reads only some named fields of its source input."""
    if src.kind != "input" or not src.fields:
        what = f"input '{src.name}' names no fields" if src.kind == "input" else f"'{src.name}' is a {src.kind}, not an input"
        raise ctx.error(path + ("kind",), f"field connectivity needs an input with 'fields' as its source; {what}")
    if (conn.include is None) == (conn.exclude is None):
        raise ctx.error(path, "give exactly one of 'include' and 'exclude' (the fields that connect, or those that do not)")
    spans, at = {}, 0
    for fname, size, _ in src.fields:
        spans[fname] = range(at, at + size)
        at += size
    key = "include" if conn.include is not None else "exclude"
    listed = conn.include if conn.include is not None else conn.exclude
    assert listed is not None
    for i, fname in enumerate(listed):
        if fname not in spans:
            raise ctx.error(path + (key, i), f"input '{src.name}' has no field '{fname}'{suggest(fname, spans)}")
        if fname in listed[:i]:
            raise ctx.error(path + (key, i), f"field '{fname}' is listed twice")
    kept = [f for f in spans if (f in listed) == (key == "include")]
    if not kept:
        raise ctx.error(path + (key,), f"no field of input '{src.name}' would connect")
    return [r for f in kept for r in spans[f]]


def _source(ctx: _Ctx, name: str, inp: Any) -> dict[str, Any] | None:
    """An input's source with its numbers resolved (constants, dt): what ``snnspec/sources.py`` draws."""
    src = inp.source
    if src is None:
        return None
    path: Path = ("inputs", name, "source")
    loc = ctx.located(path)
    env = ctx.checked.constants
    dt = env["dt"]
    if inp.history > 1:
        raise ctx.error(path, f"an input with a source gives one frame per step; '{name}' has history {inp.history}", key=True)
    if src.poisson is not None:
        rates = src.poisson.rate if isinstance(src.poisson.rate, list) else [src.poisson.rate]
        sub: Path = ("poisson", "rate")
        if isinstance(src.poisson.rate, list) and len(rates) != inp.size:
            raise loc.error(sub, f"{len(rates)} rates for an input of size {inp.size}: give one rate, or one per input")
        probs = []
        for i, r in enumerate(rates):
            at = sub + ((i,) if isinstance(src.poisson.rate, list) else ())
            hz = constant(loc, at, r, env)
            if hz < 0 or hz * dt / 1000.0 > 1.0:
                raise loc.error(at, f"a rate of {hz:g} Hz at dt = {dt:g} ms is not a spike probability per step "
                                    f"(rate * dt / 1000 = {hz * dt / 1000:g}; it must lie in [0, 1])")
            probs.append(hz * dt / 1000.0)
        return {"kind": "poisson", "p": probs, "shared": src.poisson.shared, "seed": src.poisson.seed}
    if src.constant is not None:
        return {"kind": "constant", "value": constant(loc, ("constant", "value"), src.constant.value, env)}
    st = src.step
    assert st is not None
    start, stop = (constant(loc, ("step", k), getattr(st, k), env) for k in ("start", "stop"))
    if not start < stop:
        raise loc.error(("step", "stop"), f"stop ({stop:g} ms) must come after start ({start:g} ms)")
    return {"kind": "step", "value": constant(loc, ("step", "value"), st.value, env), "start": start,
            "stop": None if math.isinf(stop) else stop, "dt": dt}


def _module(ctx: _Ctx, g: nx.MultiDiGraph, name: str, mod: Any) -> ModuleNode:
    path: Path = ("modules", name)
    if isinstance(mod, ConstantModule):
        init = init_def(ctx.located(path), ("init",), mod.init, ctx.checked.constants)
        return ModuleNode(name, "constant", [], 0, mod.size, [], output_activation=mod.output_activation, init=init)
    sizes = [g.nodes[s]["ir"].out_size for s in mod.source]
    in_size = sum(sizes)
    if isinstance(mod, MlpModule):
        dims = [in_size, *mod.hidden, mod.size]
        layers = list(zip(dims[:-1], dims[1:]))
        return ModuleNode(name, "mlp", list(mod.source), in_size, mod.size, layers, mod.activation, mod.output_activation)
    assert isinstance(mod, ConvHistoryModule)
    if len(mod.source) != 1 or g.nodes[mod.source[0]]["ir"].kind != "input" or g.nodes[mod.source[0]]["ir"].history < 2:
        raise ctx.error(path + ("from",), "conv_history reads one input with 'history' > 1 (a window of frames)")
    src = g.nodes[mod.source[0]]["ir"]
    length, channels = src.history, mod.embed
    convs = []
    layers = [(src.size, mod.embed)]
    for i, c in enumerate(mod.convs):
        new_len = (length - c.kernel) // c.stride + 1
        if new_len < 1:
            raise ctx.error(path + ("convs", i, "kernel"), f"kernel {c.kernel} does not fit the {length} remaining time steps (history {src.history})")
        convs.append({"in": channels, "out": c.channels, "kernel": c.kernel, "stride": c.stride, "length_out": new_len})
        length, channels = new_len, c.channels
    layers.append((channels * length, mod.size))
    return ModuleNode(name, "conv_history", list(mod.source), src.size, mod.size, layers, mod.activation,
                      mod.output_activation, convs=convs, history=src.history)


def _routes(ctx: _Ctx, g: nx.MultiDiGraph) -> None:
    projections = {d["ir"].name: d["ir"] for _, _, d in g.edges(data=True) if d["ir"].kind == "projection"}
    routed: dict[str, int] = {}
    for i, route in enumerate(ctx.net.routes):
        path: Path = ("routes", i)
        m = _ROUTE_SOURCE.match(route.source)
        if not m:
            raise ctx.error(path + ("from",), f"expected 'module' or 'module[lo:hi]', got {route.source!r}")
        sname, lo_s, hi_s = m.group(1), m.group(2), m.group(3)
        if sname not in g.nodes or g.nodes[sname]["ir"].kind not in ("module", "input"):
            cands = [n for n in g.nodes if g.nodes[n]["ir"].kind in ("module", "input")]
            raise ctx.error(path + ("from",), f"unknown module '{sname}'{did_you_mean(sname, cands)}; routes start at a module (or input)")
        size = g.nodes[sname]["ir"].out_size
        lo = int(lo_s) if lo_s else 0
        hi = int(hi_s) if hi_s else size
        if not (0 <= lo < hi <= size):
            raise ctx.error(path + ("from",), f"slice [{lo}:{hi}] is outside '{sname}' (size {size})")
        t = _ROUTE_TARGET.match(route.target)
        if not t:
            raise ctx.error(path + ("to",), f"expected 'projection.modulator', got {route.target!r}")
        pname, mname = t.group(1), t.group(2)
        if pname not in projections:
            raise ctx.error(path + ("to",), f"unknown projection '{pname}'{did_you_mean(pname, projections)}")
        proj = projections[pname]
        if proj.rule is None:
            raise ctx.error(path + ("to",), f"projection '{pname}' has no rule, so it has no modulators")
        if mname not in proj.rule.modulators:
            mods = proj.rule.modulators
            hint = did_you_mean(mname, mods) or (f"; it has {', '.join(mods)}" if mods else "; it has none")
            raise ctx.error(path + ("to",), f"rule '{proj.rule.name}' has no modulator '{mname}'{hint}")
        index = proj.rule.modulators[mname]
        need = scopes.size(index, proj.pre, proj.post)
        if hi - lo != need:
            raise ctx.error(path, f"shape mismatch: '{pname}.{mname}' is indexed by {index} and needs {need} values, but {route.source.strip()} gives {hi - lo}")
        mod_node = f"{pname}.{mname}"
        if mod_node in routed:
            raise ctx.error(path + ("to",), f"'{mod_node}' is already routed by routes[{routed[mod_node]}]")
        routed[mod_node] = i
        g.add_node(mod_node, ir=ModulatorNode(mod_node, pname, mname, index, need))
        g.add_edge(sname, mod_node, key=f"{sname}->{mod_node}", ir=RouteEdge(sname, mod_node, lo, hi))
        g.add_edge(mod_node, proj.target, key=f"{mod_node}->{pname}", ir=FeedEdge(mod_node, proj.target))
    for pname, proj in projections.items():
        if proj.rule is None:
            continue
        for mname in proj.rule.modulators:
            if f"{pname}.{mname}" not in routed:
                raise ctx.error(("projections", proj.index, "rule"), f"modulator '{mname}' of rule '{proj.rule.name}' on projection '{pname}' is not routed (add a route to '{pname}.{mname}')")


__all__ = ["IR", "build_ir", "build_graph", "InitDef"]
