"""Lower the graph IR to the fixed-point NumPy backend: integer programs, rendered to one readable module.

Every value of a step is an ``int64`` NumPy array ``x`` standing for ``x / 2**frac``. Each SSA value of
the programs of :mod:`snnspec.codegen` gets a format, inferred bottom-up (:class:`FixedPrinter`):
variables have their declared format (the spec's ``quantization`` profile), constants a mantissa of the
profile's constant bits with their own exponent, products keep the finer of their operands' (or the
target's) fractional bits after an arithmetic shift with the declared rounding, sums align their operands
by exact left shifts. Every assignment to a variable is rescaled to its format and then saturated,
wrapped or checked (counted per variable). Expressions in ``t`` alone (schedules such as η(t)) become
quantised tables over t = 1..t_max. The exact rules are in ``docs/fixed-backend.md``.

``mode="float"`` prints the same programs as plain float64 NumPy (the float reference of the benchmark
and of the float-vs-fixed tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from snnspec import lowered
from snnspec.backends.fixed.formats import Fmt, Profile, init_bound, int_bits
from snnspec.backends.fixed.printer import QAT_MAG, FixedPrinter, FloatPrinter, Val, mangle
from snnspec.backends.fixed.records import FixedNeuron, FixedRule
from snnspec.codegen import neuron_program, render, rule_program
from snnspec.ir.build import IR
from snnspec.ir.nodes import PopulationNode, ProjectionEdge
from snnspec.spec import scopes
from snnspec.spec.quant import CLASSES, resolve_profile

TEMPLATES = Path(__file__).parent / "templates"


# ----------------------------------------------------------------------------------------- neurons
def constants_of(params: dict[str, Any]) -> dict[str, float]:
    """Parameters fixed at compile time (not learnable, one value per population or projection)."""
    return lowered.constants(params)


def param_bound(p: Any, fan_in: int = 1) -> float:
    return init_bound(p.init, fan_in) if p.init is not None else abs(float(p.value))


def neuron_context(pop: PopulationNode, prof: Profile, mode: str, variant: str, in_fmt: Fmt | None,
                   fmts: dict[str, Fmt], pfmts: dict[str, Fmt], site_base: int = 0, located: Any = None) -> FixedNeuron:
    model = pop.model
    consts = constants_of(pop.params)
    prog = neuron_program(model, with_adjoint=False, constants=consts)
    lines: list[str] = []
    tables: list[dict[str, Any]] = []
    if mode == "float":
        pr = FloatPrinter(prof.const_bits if prof.float_constants == "quantised" else None)
        for a in prog.forward:
            if a.kind == "spike":
                lines.append(f"s = (arg {'>' if model.spike.strict else '>='} 0).astype(np.float64)")
                lines.append("s_det = s")
            else:
                lines.append(f"{a.target} = {pr(a.expr)}")
    else:
        full = (True, True)  # scopes: (batch, neuron)
        env = {prog.start[v]: Val(prog.start[v], fmts[v].frac, fmts[v].mag, full) for v in model.state}
        assert in_fmt is not None
        env["I"] = Val("I", in_fmt.frac, in_fmt.mag, full)
        env["t"] = Val("t", 0, 31, (True, False))
        for p in prog.params:
            env[p] = Val(mangle(p), pfmts[p].frac, pfmts[p].mag, (False, pop.params[p].scope == "neuron"))
        pr = FixedPrinter(env, prof, f"neuron model {model.name}", tables)
        pr.inplace, pr.t_scope = prof.array != "qat", (True, False)  # QAT: expressions (autograd, no in-place)
        pr.located = located
        pr.prefix = variant
        pr.site_base = site_base
        for a in prog.forward:
            if a.kind == "spike":
                if pr.qat:  # the step forward, the spec's surrogate (in real units of arg) backward
                    sg = model.spike
                    lines.append(f"s = rt.spike(arg, {env['arg'].frac}, {bool(sg.strict)}, {sg.surrogate!r}, {float(sg.slope)!r})")
                else:
                    lines.append("s = " + pr.ints(f"arg {'>' if model.spike.strict else '>='} 0"))
                env["s"] = env["s_det"] = Val("s", 0, 1, full)  # no gradients here: the detached spike is the spike
                continue
            base = a.target.split("__")[0]
            if "__" in a.target and base in model.state:
                f = fmts[base]
                code = pr.assign(a.expr, f, "tag + " + repr("." + base))
                lines += pr.flush()
                lines.append(f"{a.target} = {code}")
                env[a.target] = Val(a.target, f.frac, f.mag, full)
            else:  # an intermediate (the spike argument): its natural format
                v = pr.val(a.expr, 0)
                lines += pr.flush()
                lines.append(f"{a.target} = {v.code}")
                env[a.target] = Val(a.target, v.frac, v.mag, v.scope)
    return FixedNeuron(
        name=variant,
        model=model.name,
        doc=model.doc.strip().replace("\n", " "),
        equations=[e.text for e in model.update],
        constants=consts,
        formats={v: f.to_dict() for v, f in fmts.items()},
        start=[prog.start[v] for v in model.state],
        final=[prog.final[v] for v in model.state],
        params=[mangle(p) for p in prog.params],
        out=prog.out,
        lines=lines,
        tables=tables,
    )


def rule_context(e: ProjectionEdge, prof: Profile, mode: str, variant: str, fmts: dict[str, Fmt],
                 pfmts: dict[str, Fmt], wfmt: Fmt | None, spre: Val | None, spost: Val | None,
                 mfmts: dict[str, Fmt], site_base: int, located: Any = None) -> FixedRule:
    rule = e.rule
    assert rule is not None
    consts = constants_of(e.rule_params)
    prog = rule_program(rule, consts)
    lines: list[str] = []
    tables: list[dict[str, Any]] = []
    sites = 0
    if mode == "float":
        pr = FloatPrinter(prof.const_bits if prof.float_constants == "quantised" else None)
        for a in prog.forward:
            lines.append(f"{a.target if '__' in a.target else mangle(a.target)} = {pr(a.expr)}")
    else:
        # scopes: (batch, pre, post)
        sc = {k: scopes.axes(k) for k in scopes.RULE_SCOPES}
        env: dict[str, Val] = {prog.start[v]: Val(prog.start[v], fmts[v].frac, fmts[v].mag, (True, *sc[vd.scope]))
                               for v, vd in rule.state.items()}
        assert wfmt is not None and spre is not None and spost is not None
        env["W0"] = Val("W0", wfmt.frac, wfmt.mag, (False, True, True))
        env["dW__0"] = Val("dW__0", wfmt.frac, wfmt.mag, (True, True, True))
        env["s_pre"] = Val(spre.code, spre.frac, spre.mag, (True, True, False))
        env["s_post"] = Val(spost.code, spost.frac, spost.mag, (True, False, True))
        env["t"] = Val("t", 0, 31, (True, False, False))
        for m, index in rule.modulators.items():
            env[m] = Val(mangle(m), mfmts[m].frac, mfmts[m].mag, (True, *sc[index]))
        for p in rule.params:
            if p not in consts:
                env[p] = Val(mangle(p), pfmts[p].frac, pfmts[p].mag, (False, *sc[e.rule_params[p].scope]))
        pr = FixedPrinter(env, prof, f"rule {rule.name}", tables)
        pr.inplace, pr.t_scope = prof.array != "qat", (True, False, False)
        pr.located = located
        pr.site_base = site_base
        pr.prefix = variant
        for a in prog.forward:
            base = a.target.split("__")[0]
            if "__" in a.target and (base in rule.state or base == "dW" or (base == "W" and a.target != "W__0")):
                f = wfmt if base in ("W", "dW") else fmts[base]
                code = pr.assign(a.expr, f, "tag + " + repr("." + base))
                lines += pr.flush()
                lines.append(f"{a.target} = {code}")
                scope = (True, True, True) if base in ("W", "dW") else (True, *sc[rule.state[base].scope])
                env[a.target] = Val(a.target, f.frac, f.mag, scope)
            else:  # a schedule or another intermediate: its natural format (a table for expressions in t)
                v = pr.val(a.expr, 0)
                lines += pr.flush()
                name = mangle(a.target)
                lines.append(f"{name} = {v.code}")
                env[a.target] = Val(name, v.frac, v.mag, v.scope)
        sites = pr.sites
    return FixedRule(
        name=variant,
        rule=rule.name,
        doc=rule.doc.strip().replace("\n", " "),
        equations=[q.eq.text for q in rule.update],
        schedules={k: str(v) for k, v in rule.schedules.items()},
        constants=consts,
        formats={**{v: f.to_dict() for v, f in fmts.items()}, **({"W": wfmt.to_dict()} if wfmt else {})},
        start=[prog.start[v] for v in rule.state] + [prog.start["W"]],
        final=[prog.final[v] for v in rule.state] + [prog.weight],
        modulators=[mangle(m) for m in rule.modulators],
        params=[mangle(p) for p in rule.params if p not in consts],
        lines=lines,
        tables=tables,
        sites=sites,
    )


# ------------------------------------------------------------------------------------------ network
@dataclass
class _Formats:
    """Every fixed-point format of one network, in the order the profile hands them out: per node the format of
    its per-step output (``out``), per population its states, input current and non-constant parameters, per
    projection its weight (and bias, under ``"<name>.b"``) and, for a rule, its (states, parameters, modulators)."""

    out: dict[str, Fmt]
    pop: dict[str, dict[str, Fmt]]
    pop_params: dict[str, dict[str, Fmt]]
    current: dict[str, Fmt]
    weight: dict[str, Fmt]
    rule: dict[str, tuple[dict[str, Fmt], dict[str, Fmt], dict[str, Fmt]]]
    low: lowered.Lowered

    def tensor(self, t: lowered.Tensor) -> Fmt:
        if t.kind == "weight":
            return self.weight[t.owner]
        if t.kind == "bias":
            return self.weight[t.owner + ".b"]
        return self.pop_params[t.owner][t.param] if t.kind == "neuron" else self.rule[t.owner][1][t.param]

    def state(self, v: lowered.State) -> Fmt:
        if v.kind == "neuron":
            return self.pop[v.owner][v.var]
        if v.kind == "delay":
            return self.out[self.low.projection(v.owner).source]
        if v.kind == "rule":
            return self.rule[v.owner][0][v.var]
        return self.weight[v.owner] if v.kind == "dW" else Fmt(31, 0, True, "wrap", "counter")


def _formats(low: lowered.Lowered, prof: Profile) -> _Formats:
    f = _Formats({}, {}, {}, {}, {}, {}, low)
    for name in list(low.inputs) + list(low.modules):  # a module feeding a projection is quantised like an input
        f.out[name] = prof.fmt(name, "input", register=low.feeds(name))
    for p in low.populations.values():
        cls = "output" if p.role == "readout" else "membrane"
        f.pop[p.name] = {v: prof.fmt(f"{p.name}.{v}", cls) for v in p.model.state}
        f.current[p.name] = prof.fmt(f"{p.name}.{p.model.input}", "current")
        f.pop_params[p.name] = {pname: prof.fmt(f"{p.name}.{pname}", "parameter", param_bound(pd))
                                for pname, pd in p.params.items() if pname not in low.pop_constants[p.name]}
        f.out[p.name] = Fmt(1, 0, False, "saturate", "spike") if p.model.spiking else f.pop[p.name][p.model.output]
    for e in low.projections:
        f.weight[e.name] = prof.fmt(f"{e.name}.W", "plastic_weight" if e.plastic else "weight", init_bound(e.weight, e.pre))
        if e.bias:
            f.weight[e.name + ".b"] = prof.fmt(f"{e.name}.b", "weight", 1.0 / math.sqrt(max(e.pre, 1)))
        if e.rule is not None:
            pf = {pname: prof.fmt(f"{e.name}.{pname}", "parameter", param_bound(pd, e.pre))
                  for pname, pd in e.rule_params.items() if pname not in low.rule_constants[e.name]}
            sf = {v: prof.fmt(f"{e.name}.{v}", "eligibility" if vd.scope == "synapse" else "trace")
                  for v, vd in e.rule.state.items()}
            mf = {m: prof.fmt(f"{e.name}.{m}", "modulator") for m in e.rule.modulators}
            f.rule[e.name] = (sf, pf, mf)
            prof.used[f"{e.name}.dW"] = f.weight[e.name]  # the per-sample deviation of the plastic weights, W = W0 + dW
    return f


def _functions(ir: IR, low: lowered.Lowered, fm: _Formats, prof: Profile, mode: str
               ) -> tuple[dict[tuple, FixedNeuron], dict[str, str], dict[tuple, FixedRule], dict[str, str]]:
    """The generated functions, one per (model or rule, constants, formats), and each owner's variant name."""
    def neuron_key(p: PopulationNode) -> tuple:
        return (p.model.name, tuple(sorted(low.pop_constants[p.name].items())),
                tuple(sorted((k, f) for k, f in fm.pop[p.name].items())), fm.current[p.name],
                tuple(sorted(fm.pop_params[p.name].items())))

    pops = low.populations
    names, pop_variant = lowered.variant_names((p.name, p.model.name, neuron_key(p)) for p in pops.values())
    first = {}
    for p in pops.values():
        first.setdefault(neuron_key(p), p)
    neurons: dict[tuple, FixedNeuron] = {}
    for i, (key, variant) in enumerate(names.items()):
        p = first[key]
        neurons[key] = neuron_context(p, prof, mode, variant, fm.current[p.name], fm.pop[p.name], fm.pop_params[p.name],
                                      site_base=500_000 + 1000 * i, located=ir.spec.neurons.get(p.model.name))

    def rule_key(e: ProjectionEdge) -> tuple:
        sf, pf, mf = fm.rule[e.name]
        return (e.rule.name, tuple(sorted(low.rule_constants[e.name].items())), tuple(sorted(sf.items())),
                tuple(sorted(pf.items())), tuple(sorted(mf.items())), fm.weight[e.name], fm.out[e.source], fm.out[e.target])

    plastic = [e for e in low.projections if e.rule is not None]
    rnames, rule_variant = lowered.variant_names((e.name, e.rule.name, rule_key(e)) for e in plastic)
    rfirst: dict[tuple, ProjectionEdge] = {}
    for e in plastic:
        rfirst.setdefault(rule_key(e), e)
    rules: dict[tuple, FixedRule] = {}
    site_base = 0
    for key, variant in rnames.items():
        e = rfirst[key]
        sf, pf, mf = fm.rule[e.name]
        rules[key] = rule_context(e, prof, mode, variant, sf, pf, fm.weight[e.name], _val_of(fm.out[e.source], "s_pre"),
                                  _val_of(fm.out[e.target], "s_post"), mf, site_base, located=ir.spec.rules.get(e.rule.name))
        site_base += rules[key].sites + 1000
    return neurons, pop_variant, rules, rule_variant


def _quantisation(f: Fmt) -> dict[str, Any]:
    return {"frac": f.frac, "lo": f.lo, "hi": f.hi, "overflow": f.overflow}


class _StepPrinter:
    """The records of the step's tasks, in schedule order (``templates/tasks.py.j2``): inputs and modules
    quantised at the boundary, each population's input current aligned and rescaled to its format, each rule's
    keyword arguments (modulators quantised), delays."""

    def __init__(self, ir: IR, low: lowered.Lowered, fm: _Formats, prof: Profile, fixed: bool, array: str,
                 pop_variant: dict[str, str], rule_variant: dict[str, str]) -> None:
        self.ir, self.low, self.fm, self.prof, self.fixed, self.array = ir, low, fm, prof, fixed, array
        self.xp = "xp" if array in ("torch", "qat") else "np"
        self.pop_variant, self.rule_variant = pop_variant, rule_variant
        self.pr = FixedPrinter({}, prof, "network", [])
        self.pr.site_base = 10**6

    def local(self, node: str) -> str:
        kind = self.ir.node(node).kind
        if kind == "input":
            return f"x_{node}"
        return ("y_" if kind == "population" else "o_") + node

    def quantised(self, node: str) -> str:
        """The per-step integer output of a node (inputs and modules are quantised at the boundary)."""
        kind = self.ir.node(node).kind
        if kind == "population" or not self.fixed:
            return self.local(node)
        return f"q_{node}"

    def input(self, name: str) -> dict[str, Any]:
        low = self.low
        return {"kind": "input", "name": name, "flatten": low.inputs[name].history > 1,
                "quantise": _quantisation(self.fm.out[name]) if self.fixed and low.feeds(name) else None}

    def module(self, name: str) -> dict[str, Any]:
        m, low = self.low.modules[name], self.low
        srcs = [_float_of(s, self.ir, self.fm.out, self.fixed) for s in m.sources]
        arg = srcs[0] if len(srcs) == 1 else f"{self.xp}.concatenate([{', '.join(srcs)}], -1)"
        if m.module == "constant":
            arg = "x_like"
        return {"kind": "module", "name": m.name, "module": m.module, "call": f'self.mods["{m.name}"]({arg})',
                "lazy": m.name not in low.essential,
                "quantise": _quantisation(self.fm.out[m.name]) if self.fixed and low.feeds(m.name) else None}

    def population(self, name: str) -> dict[str, Any]:
        p, fm, prof, xp = self.low.populations[name], self.fm, self.prof, self.xp
        terms: list[Val] = []
        fterms: list[str] = []
        for e in self.low.incoming(p.name):
            src = f'st["{e.name}__delay"]' if e.delay else self.quantised(e.source)
            W = f'(P["{e.name}__W"] + st["{e.name}__dW"])' if e.plastic else f'P["{e.name}__W"]'
            sf = fm.out[e.source]
            mag = sf.mag + fm.weight[e.name].mag + int_bits(e.pre)
            if self.array == "qat" and mag > QAT_MAG:
                raise prof.src.error(prof.where, f"projection {e.name}: partial sums need {mag} bits; the QAT "
                                     f"target (float64 holding integers) is exact below 2**{QAT_MAG}", key=True)
            if self.fixed and mag <= 53 and (prof.data.get("blas", True) or self.array == "qat"):  # partial sums below 2**53: BLAS is exact
                code = f"rt.imatmul({src}, {W})" if e.plastic else f'rt.imatmul({src}, P["{e.name}__W__f64"])'
            else:
                code = f"{xp}.matmul({src}[:, None, :], {W})[:, 0]" if e.plastic else f"({src} @ {W})"
            terms.append(Val(code, sf.frac + fm.weight[e.name].frac, mag, (True, True)))
            fterms.append(code)
            if e.bias:
                bf = fm.weight[e.name + ".b"]
                terms.append(Val(f'P["{e.name}__b"]', bf.frac, bf.mag, (False, True)))
                fterms.append(f'P["{e.name}__b"]')
        if self.fixed:
            cf = fm.current[p.name]
            total = terms[0] if terms else Val("0", cf.frac, 0)
            for tv in terms[1:]:
                a, b = self.pr.align(total, tv)
                total = Val(f"{a.code} + {b.code}", a.frac, max(a.mag, b.mag) + 1, (True, True))
            total = self.pr.rescale(total, cf.frac)
            current = f'rt.fit({total.code}, {cf.lo}, {cf.hi}, "{cf.overflow}", "{p.name}.{p.model.input}", ST)'
        else:
            current = " + ".join(fterms) or "0.0"
        return {"kind": "population", "name": p.name, "model": p.model.name, "size": p.size, "current": current,
                "variant": self.pop_variant[p.name], "state": [f'st["{p.name}__{v}"]' for v in p.model.state],
                "params": [f'P["{p.name}__{q}"]' for q in p.model.params if q in fm.pop_params[p.name]]}

    def plasticity(self, name: str) -> dict[str, Any]:
        e = self.low.projection(name)
        assert e.rule is not None
        pre = f'st["{e.name}__delay"]' if e.delay else self.quantised(e.source)  # delayed: what reached the synapse
        kw = [f"s_pre={pre}[:, :, None]", f"s_post=y_{e.target}[:, None, :]"]
        for m, index in e.rule.modulators.items():
            r = self.low.routes[f"{e.name}.{m}"]
            sl = f"{self.local(r.source)}[:, {r.lo}:{r.hi}]"
            if self.fixed:
                mf = self.fm.rule[e.name][2][m]
                sl = f'rt.quantise({sl}, {mf.frac}, {mf.lo}, {mf.hi}, "{mf.overflow}", "{e.name}.{m}", ST)'
            shaped = {"pre": f"{sl}[:, :, None]", "post": f"{sl}[:, None, :]", "projection": f"{sl}[:, :, None]",
                      "synapse": f"{sl}.reshape(-1, {e.pre}, {e.post})"}[index]
            kw.append(f"{mangle(m)}={shaped}")
        consts = constants_of(e.rule_params)
        kw += [f'{mangle(q)}=P["{e.name}__{q}"]' for q in e.rule.params if q not in consts]
        kw.append(f'W0=P["{e.name}__W"]')
        return {"kind": "plasticity", "name": e.name, "rule": e.rule.name, "variant": self.rule_variant[e.name],
                "state": [f'st["{e.name}__{v}"]' for v in e.rule.state] + [f'st["{e.name}__dW"]'], "kw": kw,
                "masked": e.masked}

    def output(self, node: str) -> str:
        kind = self.ir.node(node).kind
        if kind in ("module", "input") or not self.fixed:
            return self.local(node)
        return f"rt.dequantise({self.local(node)}, {self.fm.out[node].frac})"


def lower(ir: IR, mode: str = "fixed", constants: str = "exact", array: str = "numpy") -> dict[str, Any]:
    """The template context of the generated module (``mode``: ``fixed`` or ``float``; in float mode
    ``constants="quantised"`` multiplies by the constants the fixed-point code uses)."""
    if mode not in ("fixed", "float"):
        raise ValueError(f"unknown mode {mode!r}")
    if array not in ("numpy", "torch", "qat"):
        raise ValueError(f"unknown array target {array!r}; available: numpy, torch, qat")
    if array in ("torch", "qat") and mode != "fixed":
        raise ValueError("the torch array target emulates the fixed-point program only (mode='fixed')")
    fixed = mode == "fixed"
    prof = Profile(ir)
    prof.float_constants = constants
    prof.array = array
    low = lowered.lower(ir)
    fm = _formats(low, prof)
    tensors = [_tensor(t, fm.tensor(t)) for t in low.tensors if not t.constant]
    state = [{"name": v.name, "shape": v.shape, "init": v.init, "format": fm.state(v).to_dict()} for v in low.state]
    neurons, pop_variant, rules, rule_variant = _functions(ir, low, fm, prof, mode)

    # the step, in schedule order (task records, printed by templates/tasks.py.j2)
    sp = _StepPrinter(ir, low, fm, prof, fixed, array, pop_variant, rule_variant)
    body: list[dict[str, Any]] = [sp.input(name) for name in low.inputs]
    for op in ir.schedule:
        if op["op"] == "module":
            body.append(sp.module(op["name"]))
        elif op["op"] == "population":
            body.append(sp.population(op["name"]))
        elif op["op"] == "plasticity":
            body.append(sp.plasticity(op["projection"]))
    body += [{"kind": "delay", "name": e.name, "source": sp.quantised(e.source)} for e in low.projections if e.delay]
    outputs = {oname: sp.output(o["node"]) for oname, o in ir.graph.graph["outputs"].items()}
    prof.check_variables()
    all_tables = [t for n in neurons.values() for t in n.tables] + [t for r in rules.values() for t in r.tables]
    meta = {
        "name": ir.name,
        "mode": mode,
        "tensors": tensors,
        "masks": low.masks,
        "modules": low.modules_meta(),
        "state": state,
        "inputs": low.inputs_meta(),
        "outputs": low.outputs_meta(),
        "formats": {k: f.to_dict() for k, f in prof.used.items()},
        "rounding": prof.rounding,
        "seed": prof.seed,
        "t_max": prof.t_max,
    }
    return {
        "name": ir.name,
        "mode": mode,
        "fixed": fixed,
        "neurons": list(neurons.values()),
        "rules": list(rules.values()),
        "meta": meta,
        "body": body,
        "outputs": outputs,
        "uses_tables": bool(all_tables),
        "schedule": low.schedule_lines(),
        "files": ir.spec.files,
        "profile": {"rounding": prof.rounding, "seed": prof.seed, "t_max": prof.t_max},
        "array": array,
        "xp": sp.xp,
    }


def _val_of(f: Fmt, code: str) -> Val:
    return Val(code, f.frac, f.mag)


def _float_of(node: str, ir: IR, out_fmt: dict[str, Fmt], fixed: bool) -> str:
    """A node's per-step value as float (modules read floats)."""
    kind = ir.node(node).kind
    if kind == "input":
        return f"x_{node}"
    if kind == "module":
        return f"o_{node}"
    if not fixed:
        return f"y_{node}"
    return f"rt.dequantise(y_{node}, {out_fmt[node].frac})"


def _tensor(t: lowered.Tensor, f: Fmt) -> dict[str, Any]:
    """A lowered tensor with its format, as the generated module's META record."""
    if t.kind == "weight":
        d = {"name": t.name, "shape": t.shape, "init": t.init, "fan_in": t.fan_in, "format": f.to_dict()}
        if t.mask:
            d["mask"] = True
        return d
    if t.kind == "bias":
        return {"name": t.name, "shape": t.shape, "fan_in": t.fan_in, "format": f.to_dict(), "init": t.init}
    assert t.source is not None
    d = {"name": t.name, "shape": t.shape, "fan_in": t.fan_in, "format": f.to_dict()}
    if t.source.init is not None:
        d["init"] = t.source.init.to_dict()
    else:
        d["value"] = t.source.value
    return d


def profile_key(ir: IR) -> str:
    """A hash of the resolved quantisation profile (part of the cache key of generated code)."""
    import hashlib
    import json

    data, _, _ = resolve_profile(ir.spec)
    blob = json.dumps({k: (v.model_dump() if hasattr(v, "model_dump") else
                           {n: f.model_dump() for n, f in v.items()} if isinstance(v, dict) else v)
                       for k, v in data.items()}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def generate(ir: IR, digest: str = "", mode: str = "fixed", constants: str = "exact", profile: str | None = None,
             array: str = "numpy") -> str:
    """The generated module's source text (options as :func:`lower`; ``profile`` is the cache key of
    :func:`profile_key`, read by the cache only)."""
    import pprint

    from snnspec import __version__

    ctx = lower(ir, mode=mode, constants=constants, array=array)
    meta_text = pprint.pformat(ctx.pop("meta"), indent=1, width=110, sort_dicts=False)
    return render(TEMPLATES, "network.py.j2", meta_text=meta_text, version=__version__, digest=digest, **ctx)


__all__ = ["CLASSES", "FixedPrinter", "FloatPrinter", "Fmt", "Profile", "generate", "lower", "profile_key"]
