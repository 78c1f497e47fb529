"""Backend-independent lowering to straight-line programs, and the one Jinja2 environment.

A neuron model's step becomes an SSA program (every assignment a fresh name), which each backend prints
with its own :class:`Printer`. For differentiable backends :func:`neuron_program` also derives the adjoint:
walking the assignments backwards, every ``y = e`` adds ``ȳ · ∂e/∂x`` to ``x̄`` for each differentiable
``x`` in ``e``; the spike ``s = H(a)`` adds ``s̄ · σ'(a)`` (the surrogate) to ``ā``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from snnspec.expr.diff import add, diff, mul, rename, simplify, sub
from snnspec.expr.nodes import Assign, Binary, Call, Compare, Logic, Node, Num, Sym, Unary
from snnspec.spec.check import NeuronDef, RuleDef

# ------------------------------------------------------------------------------------------ jinja
@lru_cache(maxsize=None)
def environment(template_dir: str):
    """The Jinja2 environment of one backend's template folder (StrictUndefined, trim_blocks)."""
    import jinja2

    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(template_dir),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


def render(template_dir: Path, template: str, **ctx: Any) -> str:
    return environment(str(template_dir)).get_template(template).render(**ctx)


def spec_hash(ir_json: dict[str, Any], backend: str, options: dict[str, Any], version: str) -> str:
    """Cache key of generated code: the resolved IR, the backend, its options and the compiler version."""
    blob = json.dumps({"ir": ir_json, "backend": backend, "options": options, "version": version}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------- printing
class Printer:
    """Print an expression tree as target code; subclasses map operators and functions."""

    def num(self, v: float) -> str:
        return repr(float(v))

    def sym(self, name: str) -> str:
        return name

    def call(self, fn: str, args: list[str], nodes: tuple[Node, ...]) -> str:
        raise NotImplementedError

    def compare(self, op: str, a: str, b: str) -> str:
        return f"({a} {op} {b})"

    def logic(self, op: str, a: str, b: str) -> str:
        raise NotImplementedError

    def lnot(self, a: str) -> str:
        raise NotImplementedError

    def binary(self, op: str, a: str, b: str) -> str:
        return f"({a} {op} {b})"

    def __call__(self, n: Node) -> str:
        return self.top(n)

    def top(self, n: Node) -> str:
        s = self.expr(n)
        return s[1:-1] if s.startswith("(") and _balanced(s[1:-1]) else s

    def expr(self, n: Node) -> str:
        if isinstance(n, Num):
            return self.num(n.value)
        if isinstance(n, Sym):
            return self.sym(n.name)
        if isinstance(n, Unary):
            inner = self.expr(n.operand)
            return f"(-{inner})" if n.op == "-" else (inner if n.op == "+" else self.lnot(inner))
        if isinstance(n, Binary):
            return self.binary(n.op, self.expr(n.left), self.expr(n.right))
        if isinstance(n, Compare):
            return self.compare(n.op, self.expr(n.left), self.expr(n.right))
        if isinstance(n, Logic):
            return self.logic(n.op, self.expr(n.left), self.expr(n.right))
        if isinstance(n, Call):
            return self.call(n.fn, [self.top(a) for a in n.args], n.args)
        raise TypeError(n)  # pragma: no cover


def _balanced(s: str) -> bool:
    depth = 0
    for ch in s:
        depth += ch == "("
        depth -= ch == ")"
        if depth < 0:
            return False
    return depth == 0


# ----------------------------------------------------------------------------------- neuron programs
@dataclass
class NeuronProgram:
    """One step of a neuron model in SSA form (and its adjoint).

    ``inputs`` are the state at the start of the step (``<var>__0``), the input current and ``t``;
    ``final`` maps each state variable to its SSA name at the end of the step; ``out`` names the emitted value."""

    model: NeuronDef
    params: list[str]
    state: list[str]
    start: dict[str, str]
    forward: list[Assign]
    final: dict[str, str]
    out: str
    spike_arg: str | None
    adjoint_plan: "Adjoint | None" = None
    grad_params: list[str] = field(default_factory=list)


def neuron_program(model: NeuronDef, learnable: set[str] | None = None, with_adjoint: bool = True,
                   detach_reset: bool | None = None, constants: dict[str, float] | None = None) -> NeuronProgram:
    """Lower ``model`` to SSA; with ``with_adjoint``, derive the reverse pass for state, input and ``learnable``.
    ``detach_reset`` overrides the model's choice (False for exact-gradient checks); ``constants`` are
    parameters whose values are inlined as numbers (so ``v - s * 1.0`` folds to ``v - s``)."""
    constants = constants or {}
    version: dict[str, int] = {v: 0 for v in model.state}
    cur: dict[str, str] = {v: f"{v}__0" for v in model.state}
    start = dict(cur)
    params = [p for p in model.params if p not in constants]
    forward: list[Assign] = []

    def current() -> dict[str, Node | str]:
        return {**cur, model.input: "I", "t": "t", **{p: p for p in params}, **{c: Num(0, v) for c, v in constants.items()}}

    for eq in model.update:
        expr = simplify(rename(eq.expr, current()))
        version[eq.target] += 1
        name = f"{eq.target}__{version[eq.target]}"
        forward.append(Assign(name, expr))
        cur[eq.target] = name
    spike_arg = None
    out = cur[model.output] if model.output in cur else "s"
    if model.spike is not None:
        sp = model.spike
        spike_arg = "arg"
        forward.append(Assign("arg", simplify(rename(sp.threshold_arg, current()))))
        forward.append(Assign("s", Sym(0, "arg"), kind="spike"))
        if sp.reset != "none":
            detach = sp.detach_reset if detach_reset is None else detach_reset
            sname = "s_det" if detach else "s"
            s = Sym(0, sname)
            v = Sym(0, cur[sp.variable])
            value = simplify(rename(sp.value, current()))
            if sp.reset == "subtract":
                new = sub(v, mul(s, value))
            else:  # to_value, written so that it is differentiable in s: v (1 - s) + s value
                new = add(mul(v, sub(Num(0, 1.0), s)), mul(s, value))
            version[sp.variable] += 1
            name = f"{sp.variable}__{version[sp.variable]}"
            forward.append(Assign(name, new, kind="reset"))
            cur[sp.variable] = name
        out = "s"
    prog = NeuronProgram(model, params, list(model.state), start, forward, dict(cur), out, spike_arg)
    if with_adjoint:
        _adjoint(prog, learnable or set())
    return prog


@dataclass
class Adjoint:
    """The reverse pass of a window, with every partial derivative hoisted out of the time loop.

    ``partials`` are ``(name, expr)`` computed once over the whole window (``window=True``: the expression
    reads per-step forward values, saved as ``<ssa>_W``) or once in all (``window=False``: parameters only).
    ``chain`` is, in reverse order, ``(x, seeds, terms)``: ``x̄ = Σ seeds + Σ c̄ · D[k]`` over the terms
    ``(c, partial name or None for 1, window?)``. ``param_terms[p]`` lists ``(c, partial, window?)``; the
    gradient of p is ``Σ_k Σ c̄[k] · D[k]``, reduced to p's shape after the loop (``c̄`` kept per step)."""

    saved: list[str]
    partials: list[tuple[str, Node, bool]]
    chain: list[tuple[str, list[str], list[tuple[str, str | None, bool]]]]
    param_terms: dict[str, list[tuple[str, str | None, bool]]]
    kept_bars: list[str]


def _adjoint(prog: NeuronProgram, learnable: set[str]) -> None:
    forward = [a for a in prog.forward]
    ssa = {a.target for a in forward} | set(prog.start.values()) | {"I"}
    diffable = (ssa | set(learnable)) - {"s_det"}
    consumers: dict[str, list[tuple[str, Node]]] = {}
    for a in forward:
        if a.kind == "spike":
            consumers.setdefault("arg", []).append((a.target, Call(0, "__surrogate__", (Sym(0, "arg"),))))
            continue
        for x in sorted({sy.name for sy in a.expr.symbols()} & diffable):
            d = diff(a.expr, x)
            if not (isinstance(d, Num) and d.value == 0):
                consumers.setdefault(x, []).append((a.target, d))
    seeds: dict[str, list[str]] = {prog.out: ["g_out[k]"]}
    for v in prog.state:
        seeds.setdefault(prog.final[v], []).append(f"b_{prog.start[v]}")
    partials: list[tuple[str, Node, bool]] = []
    saved: set[str] = set()

    def partial(c: str, x: str, d: Node) -> tuple[str | None, bool]:
        if isinstance(d, Num) and d.value == 1.0:
            return None, False
        syms = {sy.name for sy in d.symbols()}
        window = bool(syms & (ssa | {"t", "arg", "s_det"}))
        saved.update({"s" if n == "s_det" else n for n in syms & (ssa | {"arg", "s_det"})} - {"I"})
        name = f"D_{c}_{x}".replace("__", "_")
        partials.append((name, d, window))
        return name, window

    order = [a.target for a in reversed(forward)] + [prog.start[v] for v in prog.state] + ["I"]
    live: set[str] = set(seeds)
    chain = []
    for x in order:
        terms = [(c, *partial(c, x, d)) for c, d in consumers.get(x, []) if c in live]
        if not terms and x not in seeds:
            continue
        live.add(x)
        chain.append((x, seeds.get(x, []), terms))
    param_terms: dict[str, list[tuple[str, str | None, bool]]] = {}
    kept: set[str] = set()
    for p in sorted(learnable):
        terms = [(c, *partial(c, p, d)) for c, d in consumers.get(p, []) if c in live]
        if terms:
            param_terms[p] = terms
            kept |= {c for c, _, _ in terms}
    prog.adjoint_plan = Adjoint(sorted(saved), partials, chain, param_terms, sorted(kept))
    prog.grad_params = sorted(param_terms)


@dataclass
class BarTerm:
    """``x_bar = term`` (first contribution) or ``x_bar = x_bar + term``; ``term`` is reduced to x's shape."""

    var: str
    term: Node
    accumulate: bool


def straight_adjoint(forward: list[Assign], outputs: list[str], wrt: set[str]) -> tuple[list[BarTerm], set[str]]:
    """Reverse pass of straight-line SSA code: ``x̄ += ȳ · ∂y/∂x`` for every x in ``wrt``. The bars of
    ``outputs`` are given; returns the contributions in order and the names that end up with a bar."""
    defined = set(outputs)
    lines: list[BarTerm] = []
    for a in reversed(forward):
        if a.target not in defined:
            continue
        ybar = Sym(0, f"{a.target}_bar")
        for x in sorted({sy.name for sy in a.expr.symbols()} & wrt):
            d = diff(a.expr, x)
            if isinstance(d, Num) and d.value == 0:
                continue
            lines.append(BarTerm(x, mul(ybar, d), x in defined))
            defined.add(x)
    return lines, defined


@dataclass
class RuleAdjoint:
    """The reverse-mode step of a rule program, for any backend to print.

    The step maps ``inputs`` = starts (rule states, then ``dW__0``), ``W0``, ``s_pre``, ``s_post``, ``t``, the
    modulators and the non-constant parameters to ``final`` (the states after it, then the new weight). ``lines``
    are the adjoint contributions that reach an input's bar (dead code removed), ``seeds`` the finals whose bar
    comes from outside, ``saved_outputs`` the finals the backward reads (saved, not recomputed: they are the next
    step's inputs anyway), ``recompute`` the forward values it reads otherwise. ``index`` gives every input's
    index letters over (b, i, j) (``spec.scopes.index_letters``); ``passthrough`` maps an input whose bar is one
    seed handed straight back (``dW__0``'s is ``dW__1``'s) to that final's position, and ``grad_inputs`` are the
    other inputs with a gradient."""

    prog: RuleProgram
    start: list[str]
    final: list[str]
    inputs: list[str]
    params: list[str]
    index: dict[str, str]
    lines: list[BarTerm]
    has_bar: set[str]
    live: set[str]
    saved_outputs: list[str]
    recompute: list[Assign]
    seeds: list[str]
    grad_inputs: list[str]
    passthrough: dict[str, int]

    @property
    def state_scopes(self) -> list[str]:
        """The scope of every start, in order (the rule's states, then dW's ``synapse``)."""
        rule = self.prog.rule
        return [rule.state[v].scope for v in rule.state] + ["synapse"]

    def inverse(self) -> Any:
        """The step run backwards for its per-synapse states (dW included), an ``expr.invert.Inverse``, or None
        when some state cannot be recovered from the step's outputs (see ``expr/invert.py``)."""
        from snnspec.expr.invert import invert_step

        syn = [k for k, sc in enumerate(self.state_scopes) if sc == "synapse"]
        return invert_step(self.prog.forward, self.inputs, [self.inputs[k] for k in syn], [self.final[k] for k in syn])


def rule_adjoint(rule: RuleDef, rule_params: dict[str, Any], constants: dict[str, float]) -> RuleAdjoint:
    """The adjoint of one step of ``rule`` with ``constants`` inlined (see ``RuleAdjoint``)."""
    from snnspec.spec import scopes as sc

    prog = rule_program(rule, constants)
    start = [prog.start[v] for v in rule.state] + ["dW__0"]
    final = [prog.final[v] for v in rule.state] + [prog.weight]
    mods = list(rule.modulators)
    params = [p for p in rule.params if p not in constants]
    inputs = start + ["W0", "s_pre", "s_post", "t"] + mods + params
    wrt = set(inputs) - {"t"} | {a.target for a in prog.forward}
    lines, has_bar = straight_adjoint(prog.forward, list(dict.fromkeys(final)), wrt)
    # dead-code elimination: keep the contributions that reach an input's bar, and the forward values they read
    live = {x for x in inputs if x != "t"}
    kept = []
    for b in reversed(lines):
        if b.var in live:
            kept.append(b)
            live |= {sy.name.removesuffix("_bar") for sy in b.term.symbols() if sy.name.endswith("_bar")}
    lines = kept[::-1]
    has_bar = {b.var for b in lines} | set(final)
    need_fwd = {sy.name for b in lines for sy in b.term.symbols()} | {b.var for b in lines}
    saved_outputs = [f for f in dict.fromkeys(final) if f in need_fwd and f not in inputs]
    need_fwd -= set(saved_outputs)
    recompute = []
    for a in reversed(prog.forward):
        if a.target in need_fwd:
            recompute.append(a)
            need_fwd |= {sy.name for sy in a.expr.symbols()}
    recompute = recompute[::-1]
    index = {v: sc.index_letters(rule.state[v.removesuffix("__0")].scope) for v in start[:-1]}
    index.update({"dW__0": "bij", "W0": "ij", "s_pre": "bi", "s_post": "bj", "t": "b"})
    index.update({m: sc.index_letters(idx) for m, idx in rule.modulators.items()})
    index.update({p: sc.index_letters(rule_params[p].scope, batch=False) for p in params})
    seeds = [f for f in final if f in live]
    grad_inputs = [x for x in inputs if x in has_bar and x != "t"]
    # one seed passed straight through, only for a final nothing in the step reads (otherwise its bar is the
    # seed plus what the step adds to it), of the same shape
    passthrough = {}
    read_in_step = {b.var for b in lines}
    for x in grad_inputs:
        terms = [b.term for b in lines if b.var == x]
        if (len(terms) == 1 and isinstance(terms[0], Sym) and terms[0].name.endswith("_bar")
                and terms[0].name[:-4] in final and terms[0].name[:-4] in live and x not in final
                and terms[0].name[:-4] not in read_in_step
                and index.get(x) == index.get(start[final.index(terms[0].name[:-4])])):
            passthrough[x] = final.index(terms[0].name[:-4])
    grad_inputs = [x for x in grad_inputs if x not in passthrough]
    return RuleAdjoint(prog, start, final, inputs, params, index, lines, has_bar, live, saved_outputs, recompute,
                       seeds, grad_inputs, passthrough)


def used_symbols(nodes: list[Node]) -> set[str]:
    return {s.name for n in nodes for s in n.symbols()}


# ------------------------------------------------------------------------------------- rule programs
@dataclass
class RuleProgram:
    """One step of a rule in SSA form; scopes say how each value broadcasts."""

    rule: RuleDef
    start: dict[str, str]
    forward: list[Assign]
    final: dict[str, str]
    weight: str  # SSA name of W at the end


def rule_program(rule: RuleDef, constants: dict[str, float] | None = None) -> RuleProgram:
    """Lower a rule to SSA; ``constants`` are parameters inlined as numbers.

    The weights enter as the learned ``W0`` plus the per-sample deviation ``dW__0`` and leave as the new
    deviation ``dW__1`` (``W__0 = W0 + dW__0`` first, ``dW__1 = W__n - W0`` last), so a backend keeps only
    ``dW`` per sample and the gradient reaches ``W0``."""
    constants = constants or {}
    cur: dict[str, str] = {v: f"{v}__0" for v in rule.state}
    cur["W"] = "W__0"
    version = {v: 0 for v in cur}
    start = {v: f"{v}__0" for v in rule.state}
    start["W"] = "dW__0"
    forward: list[Assign] = [Assign("W__0", Binary(0, "+", Sym(0, "W0"), Sym(0, "dW__0")))]
    base: dict[str, Node | str] = {"s_pre": "s_pre", "s_post": "s_post", "t": "t", "W0": "W0"}
    base.update({p: p for p in rule.params if p not in constants})
    base.update({p: Num(0, v) for p, v in constants.items()})
    base.update({m: m for m in rule.modulators})
    for name, expr in rule.schedules.items():
        forward.append(Assign(name, simplify(rename(expr, {"t": "t", **{p: Num(0, v) for p, v in constants.items()}}))))
        base[name] = name
    for q in rule.update:
        expr = simplify(rename(q.eq.expr, {**base, **cur}))
        version[q.eq.target] += 1
        name = f"{q.eq.target}__{version[q.eq.target]}"
        forward.append(Assign(name, expr))
        cur[q.eq.target] = name
    forward.append(Assign("dW__1", Binary(0, "-", Sym(0, cur["W"]), Sym(0, "W0"))))
    _fold_additive_weight(forward)
    final = {v: cur[v] for v in rule.state}
    final["W"] = "dW__1"
    return RuleProgram(rule, start, forward, final, "dW__1")


def _fold_additive_weight(forward: list[Assign]) -> None:
    """``W__1 = W__0 + Δ`` with ``W__0 = W0 + dW__0`` read nowhere else is ``dW__1 = dW__0 + Δ``: two passes
    over the per-sample weights fewer, and exact."""
    ws = [a for a in forward if a.target.startswith("W__")]
    if len(ws) != 2:
        return
    w0, w1 = ws
    e = w1.expr
    if not (isinstance(e, Binary) and e.op == "+" and isinstance(e.left, Sym) and e.left.name == "W__0"):
        return
    readers = [a for a in forward if a is not w1 and "W__0" in {x.name for x in a.expr.symbols()}]
    if readers or "W__0" in {x.name for x in e.right.symbols()}:
        return
    # W__1 read by anything but the last line (dW__1 = W__1 - W0; E = E - W after W's update): keep it
    if any("W__1" in {x.name for x in a.expr.symbols()} for a in forward[:-1] if a is not w1):
        return
    forward.remove(w0)
    last = forward[-1]
    forward.remove(w1)
    forward[forward.index(last)] = Assign("dW__1", Binary(0, "+", Sym(0, "dW__0"), e.right))


__all__ = ["Printer", "NeuronProgram", "RuleProgram", "neuron_program", "rule_program", "render", "spec_hash"]
