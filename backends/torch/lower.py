"""Lower the graph IR to the Torch backend: a template context, rendered to one readable Python module.

``run`` of a window splits the schedule in three (the window plan, :func:`snnspec.lowered.window_plan`): tasks *before* the stepped group
are evaluated time-batched (one matrix multiply over the window; neuron recurrences by a generated
autograd Function whose backward is the symbolic adjoint), the *group* (populations behind plastic or
delayed projections, and the plasticity itself) steps, checkpointed in segments, and the tasks *after* it
are time-batched again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from snnspec import lowered
from snnspec.backends.torch.lower_group import fused_group
from snnspec.backends.torch.lower_neuron import constants_of, neuron_context, stateless_changed
from snnspec.backends.torch.lower_rule import rule_constants, rule_context
from snnspec.backends.torch.printer import mangle
from snnspec.codegen import render
from snnspec.ir.build import IR
from snnspec.ir.nodes import PopulationNode, ProjectionEdge
from snnspec.ir.passes import Task

TEMPLATES = Path(__file__).parent / "templates"


@dataclass
class _Net:
    ir: IR
    lines_before: list[dict[str, Any]] = field(default_factory=list)  # task records (templates/tasks.py.j2)
    lines_after: list[dict[str, Any]] = field(default_factory=list)
    body: list[dict[str, Any]] = field(default_factory=list)
    carry: list[str] = field(default_factory=list)  # state keys carried through the group
    win: list[str] = field(default_factory=list)  # window tensors the group reads
    group_outs: list[str] = field(default_factory=list)  # nodes whose per-step values leave the group
    tensors: list[dict[str, Any]] = field(default_factory=list)
    state: list[dict[str, Any]] = field(default_factory=list)
    masks: dict[str, dict[str, Any]] = field(default_factory=dict)


def _tensor_meta(t: lowered.Tensor) -> dict[str, Any]:
    """A lowered tensor as the generated module's META record."""
    if t.kind in ("neuron", "rule"):
        assert t.source is not None
        d: dict[str, Any] = {"name": t.name, "shape": t.shape, "learnable": t.learnable, "fan_in": t.fan_in}
        if t.source.init is not None:
            d["init"] = t.source.init.to_dict()
        else:
            d["value"] = t.source.value
        return d
    d = {"name": t.name, "shape": t.shape, "learnable": t.learnable, "init": t.init, "fan_in": t.fan_in}
    if t.mask:
        d["mask"] = True
    return d


class _TaskPrinter:
    """The records of the step tasks (``templates/tasks.py.j2``): each task's target, its inputs as window
    tensors (time-batched, before and after the group) or as per-step values (inside the stepped group)."""

    def __init__(self, ir: IR, low: lowered.Lowered, in_group: list[str], pop_variant: dict[str, str],
                 rule_variant: dict[str, str]) -> None:
        self.ir, self.low, self.in_group = ir, low, in_group
        self.pop_variant, self.rule_variant = pop_variant, rule_variant
        self.win: list[str] = []  # window tensors the group reads, in first-use order

    def window_of(self, node: str, flat: bool = True) -> str:
        """The window tensor [T, B, ...] of ``node``'s values."""
        kind = self.ir.node(node).kind
        if kind == "input":
            inp = self.ir.node(node)
            return f'X["{node}"]' + (".flatten(-2)" if inp.history > 1 and flat else "")
        return ("Y_" if kind == "population" else "O_") + node

    def local_of(self, node: str, flat: bool = True) -> str:
        """The per-step value of ``node`` inside the group."""
        kind = self.ir.node(node).kind
        if node in self.in_group:
            return ("y_" if kind == "population" else "o_") + node
        w = self.window_of(node, flat)
        if w not in self.win:
            self.win.append(w)
        return f"w_{_ident(w)}[k]"

    def module(self, name: str, batched: bool) -> dict[str, Any]:
        m = self.ir.node(name)
        if m.module == "constant":
            like = 'tw.unsqueeze(-1)' if batched else "t.unsqueeze(-1)"
            expr = f'self.mods["{name}"]({like})'
        else:
            srcs = [self.window_of(s) if batched else self.local_of(s) for s in m.sources]
            if m.module == "conv_history":
                srcs = [self.window_of(m.sources[0], flat=False) if batched else self.local_of(m.sources[0], flat=False)]
            inner = srcs[0] if len(srcs) == 1 else f"torch.cat([{', '.join(srcs)}], -1)"
            expr = f'self.mods["{name}"]({inner})'
        return {"kind": "module", "name": name, "module": m.module, "target": f"O_{name}" if batched else f"o_{name}",
                "expr": expr, "lazy": batched and name not in self.low.essential}

    def current_terms(self, pop: PopulationNode, batched: bool) -> list[str]:
        """The input current of ``pop``: one term per incoming projection (plastic: W0 and the per-sample dW;
        delayed: the source's output of the step before)."""
        terms = []
        for e in self.low.incoming(pop.name):
            W = f'P["{e.name}__W"]'
            b = f' + P["{e.name}__b"]' if e.bias else ""
            if e.plastic:
                src = f"{e.name}__delay" if e.delay else self.local_of(e.source)
                terms.append(f"{src} @ {W} + torch.bmm({src}.unsqueeze(1), {e.name}__dW).squeeze(1){b}")
            elif e.delay:
                terms.append(f"{e.name}__delay @ {W}{b}")
            else:
                src = self.window_of(e.source) if batched else self.local_of(e.source)
                terms.append(f"{src} @ {W}{b}")
        return terms

    def population(self, pop: PopulationNode, batched: bool) -> dict[str, Any]:
        consts = constants_of(pop)
        changed = stateless_changed(pop.model, consts) if batched else None
        return {"kind": "population", "name": pop.name, "model": pop.model.name, "size": pop.size,
                "variant": self.pop_variant[pop.name], "terms": self.current_terms(pop, batched),
                "mode": "step" if not batched else "window" if changed is None else "stateless",
                "state": [f"{pop.name}__{v}" for v in pop.model.state],
                "changed": [f"{pop.name}__{v}" for v in pop.model.state if changed and v in changed],
                "params": [f'P["{pop.name}__{p}"]' for p in pop.model.params if p not in consts]}

    def batched(self, task: Task) -> dict[str, Any]:
        """A task before or after the group, over the whole window."""
        if task.kind == "module":
            return self.module(task.name, batched=True)
        return self.population(self.low.populations[task.name], batched=True)

    def plasticity(self, e: ProjectionEdge) -> dict[str, Any]:
        """One step of ``e``'s rule inside the group: its keyword arguments, modulators sliced from their routes."""
        assert e.rule is not None
        src = f"{e.name}__delay" if e.delay else self.local_of(e.source)  # what reached the synapse this step
        kw = [f'W0=P["{e.name}__W"]', f"s_pre={src}.unsqueeze(-1)", f"s_post=y_{e.target}.unsqueeze(-2)", "t=t.view(-1, 1, 1)"]
        for m, index in e.rule.modulators.items():
            r = self.low.routes[f"{e.name}.{m}"]
            sl = f"{self.local_of(r.source)}[:, {r.lo}:{r.hi}]"
            shaped = {"pre": f"{sl}.unsqueeze(-1)", "post": f"{sl}.unsqueeze(-2)", "projection": f"{sl}.unsqueeze(-1)",
                      "synapse": f"{sl}.reshape(-1, {e.pre}, {e.post})"}[index]
            kw.append(f"{mangle(m)}={shaped}")
        kw += [f'{mangle(p)}=P["{e.name}__{p}"]' for p in e.rule.params if p not in rule_constants(e)]
        outs = [f"{e.name}__{v}" for v in e.rule.state] + [f"{e.name}__dW"]
        return {"kind": "plasticity", "name": e.name, "rule": e.rule.name, "variant": self.rule_variant[e.name],
                "state": outs, "kw": kw, "masked": e.masked}


def lower(ir: IR, exact: bool = False, batched: bool = True) -> dict[str, Any]:
    """The template context of the whole generated module; ``exact`` keeps the gradient through resets;
    ``batched=False`` steps every task under autograd (no time-batched windows: a reference)."""
    low = lowered.lower(ir)
    net = _Net(ir)
    g = ir.graph
    pops, projs = low.populations, low.projections
    net.tensors = [_tensor_meta(t) for t in low.tensors]
    net.masks = dict(low.masks)
    net.state = [{"name": v.name, "shape": v.shape, "init": v.init} for v in low.state]

    plan = lowered.window_plan(ir, batched)
    before, group, after = plan.before, plan.group, plan.after
    # in schedule order (a set here made the generated code depend on PYTHONHASHSEED)
    in_group = list(dict.fromkeys(t.name for t in group if t.kind != "plasticity"))

    # one generated neuron function per (model, inlined constants), one rule function per (rule, constants)
    variants, pop_variant = lowered.variant_names(
        (p.name, p.model.name, (p.model.name, tuple(sorted(low.pop_constants[p.name].items())))) for p in pops.values())
    _, rule_variant = lowered.variant_names(
        (e.name, e.rule.name, (e.rule.name, tuple(sorted(low.rule_constants[e.name].items())))) for e in projs if e.rule is not None)
    tp = _TaskPrinter(ir, low, in_group, pop_variant, rule_variant)
    window_of = tp.window_of

    net.lines_before = [tp.batched(task) for task in before]
    if group:  # the stepped group
        for kind, name in group:
            if kind == "module":
                net.body.append(tp.module(name, batched=False))
            elif kind == "population":
                pop = pops[name]
                net.body.append(tp.population(pop, batched=False))
                net.carry += [f"{name}__{v}" for v in pop.model.state]
            else:
                rec = tp.plasticity(low.projection(name))
                net.body.append(rec)
                net.carry += rec["state"]
        for e in projs:
            if e.delay:
                net.body.append({"kind": "delay", "name": e.name, "source": tp.local_of(e.source)})
                net.carry.append(f"{e.name}__delay")
        net.carry = list(dict.fromkeys(net.carry))
        # per-step values needed after the group
        later = {s for task in after for s in _task_sources(ir, task)} | {o["node"] for o in g.graph["outputs"].values()}
        # every population's per-step output leaves the group (outputs, later tasks, or probes of hidden spikes)
        net.group_outs = [n for n in in_group if n in later or ir.node(n).kind == "population"]
    net.lines_after = [tp.batched(task) for task in after]
    net.win = tp.win

    outputs = {name: window_of(o["node"]) for name, o in g.graph["outputs"].items()}
    probes = {p.name: window_of(p.name) for p in pops.values()}  # run(outputs=("h1",)): a population's output
    neurons_used = {p.model.name: p.model for p in pops.values()}
    learnable = {m: {k for k, pd in next(p for p in pops.values() if p.model.name == m).params.items() if pd.learnable}
                 for m in neurons_used}
    rules = {rule_variant[e.name]: rule_context(e, rule_variant[e.name]) for e in projs if e.rule is not None}
    neuron_ctx = {name: neuron_context(neurons_used[key[0]], learnable[key[0]], exact, dict(key[1]), name)
                  for key, name in variants.items()}
    fused = fused_group(ir, group, in_group, low.routes, {p: neuron_ctx[pop_variant[p]] for p in pops},
                         {e.name: rules[rule_variant[e.name]] for e in projs if e.rule is not None}, window_of) if group else None
    needed_inputs = sorted({s for m in ir.nodes("module") for s in m.sources if ir.node(s).kind == "input"} |
                           {e.source for e in projs if ir.node(e.source).kind == "input"} |
                           {d["ir"].source for _, _, d in g.edges(data=True) if d["ir"].kind == "route" and ir.node(d["ir"].source).kind == "input"})
    meta = {
        "name": ir.name,
        "tensors": net.tensors,
        "masks": net.masks,
        "modules": low.modules_meta(),
        "state": net.state,
        "inputs": low.inputs_meta(),
        "needed_inputs": needed_inputs,
        "outputs": low.outputs_meta(),
        "probes": sorted(p.name for p in pops.values()),
        "synapse_state": low.synapse_state,
        "synapse_elements": sum(e.pre * e.post for e in projs if e.rule is not None),
        "surrogates": {m: [d.spike.surrogate, d.spike.slope] if d.spike else ["fast_sigmoid", 1.0] for m, d in neurons_used.items()},
    }
    return {
        "plain": not batched,
        "name": ir.name,
        "neurons": list(neuron_ctx.values()),
        "fused": fused,
        "rules": list(rules.values()),
        "meta": meta,
        "before": net.lines_before,
        "after": net.lines_after,
        "body": net.body,
        "carry": net.carry,
        "win": net.win,
        "win_names": [f"w_{_ident(w)}" for w in net.win],
        "group_outs": net.group_outs,
        "group_out_locals": [("y_" if ir.node(n).kind == "population" else "o_") + n for n in net.group_outs],
        "group_out_windows": [window_of(n) for n in net.group_outs],
        "outputs": outputs,
        "probes": probes,
        "schedule": low.schedule_lines(),
        "partition": {"before": before, "group": group, "after": after},
        "files": ir.spec.files,
    }


def _ident(expr: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in expr).strip("_").replace("__", "_")


def _task_sources(ir: IR, task: Task) -> set[str]:
    kind, name = task
    if kind == "module":
        return set(ir.node(name).sources)
    if kind == "population":
        return {e.source for e in ir.projections() if e.target == name}
    return set()


def generate(ir: IR, digest: str = "", exact: bool = False, batched: bool = True) -> str:
    """The generated module's source text (``exact``: no detached resets, for gradient checks)."""
    import pprint

    from snnspec import __version__

    ctx = lower(ir, exact=exact, batched=batched)
    meta_text = pprint.pformat(ctx.pop("meta"), indent=1, width=110, sort_dicts=False)
    return render(TEMPLATES, "network.py.j2", meta_text=meta_text, version=__version__, digest=digest, **ctx)
