"""The stepped group as one native kernel (``native_group_source`` prints it, ``native_group`` runs it): what
the kernel is called with, gathered per population and per rule, or None where it does not apply."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from snnspec.backends.torch.native import KINDS
from snnspec.backends.torch.records import NeuronKernel, RuleKernel
from snnspec.ir.build import IR
from snnspec.ir.nodes import ProjectionEdge
from snnspec.ir.passes import Task


def _width(ir: IR, node: str) -> int:
    n = ir.node(node)
    return n.size * n.history if n.kind == "input" else n.size


@dataclass
class _GroupParts:
    """What the stepped group's kernel is called with, gathered per population, rule and dense projection."""

    pop_names: list[str]
    windows: list[str] = field(default_factory=list)  # window tensors the kernel reads (inputs, modulators)
    widths: list[int] = field(default_factory=list)
    gpops: list[Any] = field(default_factory=list)  # native_group_source.GroupPop
    iext: list[str] = field(default_factory=list)  # each population's current from outside the group
    qparams: list[list[str]] = field(default_factory=list)
    pstates: list[list[str]] = field(default_factory=list)
    models: list[str] = field(default_factory=list)
    dense: list[Any] = field(default_factory=list)  # native_group_source.GroupDense
    dense_w: list[str] = field(default_factory=list)
    dstates: list[str] = field(default_factory=list)
    grules: list[Any] = field(default_factory=list)  # native_group_source.GroupRule
    rparams: list[list[str]] = field(default_factory=list)
    rstates: list[list[str]] = field(default_factory=list)

    def win(self, ir: IR, node: str, window_of: Any) -> int:
        w = window_of(node)
        if w not in self.windows:
            self.windows.append(w)
            self.widths.append(_width(ir, node))
        return self.windows.index(w)


def _group_population(ir: IR, g: _GroupParts, name: str, in_group: list[str], ctx: NeuronKernel,
                      rules: dict[str, RuleKernel], window_of: Any) -> bool:
    """Add population ``name`` to the kernel's parts; False where the kernel does not apply to it."""
    from snnspec.backends.torch import native_group_source as ng

    pop = ir.node(name)
    if ctx.native_info is None:
        return False
    terms, biases = [], []
    for e in ir.projections():
        if e.target != name:
            continue
        inside = e.source in in_group
        if (inside and e.source not in g.pop_names) or (e.delay and not inside):
            return False  # a module in the group or a delayed input
        if e.plastic and (e.masked or rules[e.name].native_parts is None):
            return False
        b = f'P["{e.name}__b"]' if e.bias else None
        if inside and not e.plastic:  # between populations of the group: in the kernel
            g.dense.append(ng.GroupDense(e.name, len(g.gpops), g.pop_names.index(e.source), bool(e.delay)))
            g.dense_w.append(f'P["{e.name}__W"]')
            if e.delay:
                g.dstates.append(f'st["{e.name}__delay"]')
            biases += [b] if b else []
        elif inside:  # plastic from a population of the group: s @ (W0 + dW) in the kernel
            biases += [b] if b else []
            if e.delay:  # its delay state, an entry of the frame like a dense projection's
                g.dense.append(ng.GroupDense(e.name, len(g.gpops), g.pop_names.index(e.source), True, plastic=True))
                g.dense_w.append(f'P["{e.name}__W"]')
                g.dstates.append(f'st["{e.name}__delay"]')
        else:
            terms.append(f'{window_of(e.source)} @ P["{e.name}__W"]' + (f" + {b}" if b else ""))
    prog = ctx.program
    params = [(q, pop.size if pop.params[q].scope == "neuron" else 1) for q in prog.params]
    kind = KINDS[pop.model.spike.surrogate] if pop.model.spike else KINDS["fast_sigmoid"]
    g.gpops.append(ng.GroupPop(name, pop.size, prog, ctx.native_info, params, kind))
    g.iext.append(" + ".join((terms or [f"tw.new_zeros((T, tw.shape[1], {pop.size}))"]) + biases))
    g.qparams.append([f'P["{name}__{q}"]' for q, _ in params])
    g.pstates.append([f'st["{name}__{v}"]' for v in pop.model.state])
    g.models.append(pop.model.name)
    return True


def _group_rule(ir: IR, g: _GroupParts, e: ProjectionEdge, in_group: list[str], routes: dict[str, Any],
                rule: RuleKernel, window_of: Any) -> bool:
    """Add the plasticity of ``e`` to the kernel's parts; False where a modulator comes from inside the group."""
    from snnspec.backends.torch import native_group_source as ng

    adj = rule.native_parts
    assert e.rule is not None and adj is not None
    mods = {}
    for m, index in e.rule.modulators.items():
        r = routes[f"{e.name}.{m}"]
        if r.source in in_group:
            return False
        mods[m] = (g.win(ir, r.source, window_of), r.lo, index)
    inside = e.source in in_group
    # an input whose bar is a final's passed through (s_pre of x_pre = a x_pre + s_pre): the step kernel hands
    # the seed back; here the bar is stored like any other (only a start's stays in place, in the frame)
    n_start = len(adj.state_scopes)
    grads = adj.grad_inputs + [x for x in adj.passthrough if x not in adj.inputs[:n_start]]
    params = [("W0", "ij")] + [(p, adj.index[p]) for p in adj.params]
    g.grules.append(ng.GroupRule(
        name=e.name, P=e.pre, Q=e.post, pop=g.pop_names.index(e.target),
        src=-1 if inside else g.win(ir, e.source, window_of), grads=grads, mods=mods, prog=adj.prog,
        inputs=adj.inputs, scopes=adj.index, finals=adj.final, saved_outputs=adj.saved_outputs,
        recompute=adj.recompute, adjoint=adj.lines, seeds=adj.seeds, passthrough=list(adj.passthrough),
        state_scopes=adj.state_scopes, params=params,
        src_pop=g.pop_names.index(e.source) if inside else None,
        src_delay=next((d for d, dn in enumerate(g.dense) if dn.name == e.name), None) if e.delay else None,
        inverse=adj.inverse()))
    g.rparams.append([f'P["{e.name}__W"]'] + [f'P["{e.name}__{q}"]' for q, _ in params[1:]])
    g.rstates.append([f'st["{e.name}__{v}"]' for v in e.rule.state] + [f'st["{e.name}__dW"]'])
    return True


def fused_group(ir: IR, group: list[Task], in_group: list[str], routes: dict[str, Any], neurons: dict[str, NeuronKernel],
                 rules: dict[str, RuleKernel], window_of: Any) -> dict[str, Any] | None:
    """The stepped group as one native kernel (native_group.py), or None where it does not apply: the group holds
    only populations and rules, a population's inputs come from outside the group (plastic or not, no delay) or
    from a population of the group (plastic or not, delayed or not), its model prints as C, every rule prints as C
    and reads its modulators from outside the group."""
    from snnspec.backends.torch import native_group_source as ng

    if any(t.kind not in ("population", "plasticity") for t in group):
        return None
    g = _GroupParts([t.name for t in group if t.kind == "population"])
    for name in g.pop_names:
        if not _group_population(ir, g, name, in_group, neurons[name], rules, window_of):
            return None
    for t in group:
        if t.kind == "plasticity":
            e = next(x for x in ir.projections() if x.name == t.name)
            if not _group_rule(ir, g, e, in_group, routes, rules[e.name], window_of):
                return None
    source = ng.group_source("group", g.gpops, g.grules, g.widths, g.dense)
    if source is None:
        return None
    gpops, grules, dense = g.gpops, g.grules, g.dense
    layout = {"name": "group", "kinds": [p.kind for p in gpops], "widths": g.widths,
              "frame": ng.frame_size(gpops, grules, dense),
              "pops": [{"N": p.N, "params": len(p.params), "states": len(p.prog.state)} for p in gpops],
              "rules": [{"params": len(r.params), "states": len(r.state_scopes), "pop": r.pop, "src_pop": r.src_pop,
                         "src_delay": r.src_delay} for r in grules],
              "dense": [{"target": d.target, "source": d.source, "delay": d.delay, "plastic": d.plastic} for d in dense],
              # the backward runs the steps in reverse (no replay) where every rule's synapse states invert
              "reversible": ng.has_reversed(source, "group"),
              "log_gain": max([0.0] + [r.inverse.log_gain for r in grules if r.inverse is not None]),
              "small": ng.small_size(gpops, grules, dense)}
    lst = lambda xs: "[" + ", ".join(xs) + "]"  # noqa: E731
    lines = [f"I_{name} = {term}" for name, term in zip(g.pop_names, g.iext)]
    targets = ([f"Y_{n}" for n in g.pop_names] + [s for ss in g.pstates for s in ss] + [s for ss in g.rstates for s in ss]
               + g.dstates)
    args = [f"[{', '.join(f'self.sg({m!r})' for m in g.models)}]", "tw", lst([f"I_{n}" for n in g.pop_names]),
            lst(g.windows), lst([lst(q) for q in g.qparams]), lst([lst(q) for q in g.rparams]),
            lst([lst(q) for q in g.pstates]), lst([lst(q) for q in g.rstates])] + ([lst(g.dense_w), lst(g.dstates)] if dense else [])
    lines.append(f"{', '.join(targets)} = rt_group.run(NATIVE_group, {', '.join(args)})")
    ready = [f"self.sg({m!r})[0]" for m in g.models]
    tensors = (g.windows + [q for qs in g.qparams + g.rparams for q in qs] + g.dense_w
               + [s for ss in g.pstates + g.rstates for s in ss] + g.dstates)
    return {"source": source, "layout": layout, "lines": lines, "ready": f"[{', '.join(ready)}], {', '.join(tensors)}"}
