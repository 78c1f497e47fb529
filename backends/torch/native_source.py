"""The C source of the native CPU kernels: neuron windows and rule steps, printed from the SSA programs.

On the CPU a neuron window in eager PyTorch costs one pass over ``[B, N]`` per operation per step (three
forward, one backward for LIF) plus a few passes over the whole window for the partial derivatives. The same
SSA program and adjoint plan the Torch templates print are printed here as C: for every neuron (element ``i``
of ``[B, N]``) one loop over the T steps with the state in registers, reading the input current once and
writing the spikes and the saved values once; the backward likewise, partial derivatives included. A rule step
is printed as loop nests over (b, i, j) at each value's scope, and every subexpression at its own
(``_HoistPrinter``: a sigmoid of a per-post parameter inside a synapse value is computed once per j, not per synapse).

``window_source`` and ``rule_*_source`` return the C text (``None`` where a model uses something this printer
does not know); the generated Torch module embeds it, and ``native.py`` compiles (``native_build.py``) and
calls it. Printing only: nothing here compiles or runs C.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from snnspec.codegen import Printer, _balanced, environment, render
from snnspec.expr.nodes import Binary, Call, Num, Sym
from snnspec.spec import scopes


TEMPLATES = Path(__file__).parent / "templates"

_HELPERS = r"""
static inline REAL_T sgm_SFX(REAL_T x) { return x >= 0 ? 1 / (1 + exp(-x)) : exp(x) / (1 + exp(x)); }
static inline REAL_T sign_SFX(REAL_T x) { return (REAL_T)((x > 0) - (x < 0)); }
static inline REAL_T min_SFX(REAL_T a, REAL_T b) { return (a != a || b != b) ? a + b : (a < b ? a : b); }
static inline REAL_T max_SFX(REAL_T a, REAL_T b) { return (a != a || b != b) ? a + b : (a > b ? a : b); }
static inline REAL_T mod_SFX(REAL_T a, REAL_T b) { REAL_T r = fmod(a, b); return (r != 0 && ((r < 0) != (b < 0))) ? r + b : r; }
/* the spike's pseudo-derivative, one function per kind (no branch in the vectorised loops) */
static inline REAL_T surr0_SFX(REAL_T x, REAL_T slope) { REAL_T y = slope * fabs(x) + 1; return 1 / (y * y); }
static inline REAL_T surr1_SFX(REAL_T x, REAL_T slope) { REAL_T y = (REAL_T)1.5707963267948966 * slope * x; return (slope / 2) / (1 + y * y); }
static inline REAL_T surr2_SFX(REAL_T x, REAL_T slope) { REAL_T y = sgm_SFX(slope * x); return slope * y * (1 - y); }
static inline REAL_T surr3_SFX(REAL_T x, REAL_T slope) { return surr2_SFX(x, slope); }
static inline REAL_T surr4_SFX(REAL_T x, REAL_T slope) { REAL_T y = 1 - slope * fabs(x); return (y > 0 ? y : 0) * slope; }
static inline REAL_T surr5_SFX(REAL_T x, REAL_T slope) { (void)x; (void)slope; return 1; }
"""


class CPrinter(Printer):
    """Expressions as C on scalars of type ``real`` (names mapped by ``names``)."""

    _FN = {"exp": "exp", "log": "log", "sqrt": "sqrt", "tanh": "tanh", "sigmoid": "sgm_SFX", "abs": "fabs", "sign": "sign_SFX"}

    def __init__(self, names: dict[str, str]) -> None:
        self.names = names

    def num(self, v: float) -> str:
        return f"((REAL_T){float(v)!r})"

    def sym(self, name: str) -> str:
        if name not in self.names:
            raise KeyError(name)
        return self.names[name]

    def call(self, fn: str, args: list[str], nodes: tuple) -> str:
        if fn == "__surrogate__":
            return f"SURRK_SFX({args[0]}, (REAL_T)slope)"
        if fn in self._FN:
            return f"{self._FN[fn]}({args[0]})"
        if fn in ("min", "max"):
            return f"{fn}_SFX({args[0]}, {args[1]})"
        if fn == "clip":
            return f"min_SFX(max_SFX({args[0]}, {args[1]}), {args[2]})"
        if fn == "where":
            return f"(({args[0]}) != 0 ? ({args[1]}) : ({args[2]}))"
        raise KeyError(fn)

    def binary(self, op: str, a: str, b: str) -> str:
        if op == "**":
            return f"pow({a}, {b})"
        if op == "%":
            return f"mod_SFX({a}, {b})"
        return f"({a} {op} {b})"

    def compare(self, op: str, a: str, b: str) -> str:
        return f"(({a} {op} {b}) ? (REAL_T)1 : (REAL_T)0)"

    def logic(self, op: str, a: str, b: str) -> str:
        return f"((({a}) != 0 {'&&' if op == 'and' else '||'} ({b}) != 0) ? (REAL_T)1 : (REAL_T)0)"

    def lnot(self, a: str) -> str:
        return f"((({a}) == 0) ? (REAL_T)1 : (REAL_T)0)"


def _names(prog: Any, params: list[str]) -> dict[str, str]:
    names = {a.target: a.target for a in prog.forward}
    names.update({v: v for v in prog.start.values()})
    names.update({"I": "I_in", "t": "t_now", "s": "s_sp", "s_det": "s_sp", "arg": "arg_"})
    names.update({p: f"P_{p}" for p in params})
    return names


def window_source(name: str, prog: Any, info: dict[str, Any]) -> str | None:
    """C source of ``<name>_fwd_<f32|f64>`` and ``<name>_bwd_<f32|f64>`` for one neuron window
    (``templates/neuron_window.c.j2``), or None when the model uses something this printer does not know.

    ``info``: start, rolling, saved (SSA names kept per step), out, strict, params (unmangled, not inlined),
    reads_input, kept (bars kept per step), arg_def (the threshold argument's expression when it is not saved),
    kinds (the surrogate kinds compiled in)."""
    plan = prog.adjoint_plan
    pr = CPrinter(_names(prog, info["params"]))
    start, saved = info["start"], info["saved"]
    try:
        finals = {prog.start[v]: prog.final[v] for v in prog.state}
        seed_code = {"g_out[k]": "G[k * M + i]", **{f"b_{v}": f"b_{v}" for v in start}}
        adjoint, new_b = neuron_adjoint_lines(prog, plan, start, pr, seed_code, lambda code: f"GI[k * M + i] = {code};")
        w = {"name": name, "helpers": _HELPERS, "start": start, "rolling": info["rolling"], "params": info["params"],
             "saved": saved, "saved_syms": [pr.sym(x) for x in saved], "out": info["out"], "out_sym": pr.sym(prog.out),
             "final_syms": {v: pr.sym(finals[v]) for v in start}, "step": neuron_step_lines(prog, info, pr),
             "kept": info["kept"], "kept_starts": [v for v in start if v not in info["rolling"]],
             "arg_def": pr.top(info["arg_def"]) if info.get("arg_def") is not None else None,
             "load_out": info["out"] != "s" and info["out"] not in saved, "adjoint": adjoint, "new_b": new_b,
             "kinds": info["kinds"] if info.get("kinds") is not None else list(range(6))}
    except KeyError:
        return None
    return render(TEMPLATES, "neuron_window.c.j2", w=w)


def neuron_step_lines(prog: Any, info: dict[str, Any], pr: CPrinter) -> list[str]:
    """One step of one neuron as C: every SSA value from the start values (named as ``prog.start``), ``I_in``,
    ``t_now``, the parameters ``P_<name>``, ``kind`` and ``slope`` (kind 3, smooth: a sigmoid for the spike)."""
    spike_kind = "s_sp = kind == 3 ? sgm_SFX((REAL_T)slope * arg_) : ({cmp} ? (REAL_T)1 : (REAL_T)0);"
    L = []
    for a in prog.forward:
        if a.kind == "spike":
            cmp = "arg_ > 0" if info["strict"] else "arg_ >= 0"
            L.append("const REAL_T " + spike_kind.format(cmp=cmp))
            continue
        L.append(f"const REAL_T {pr.sym(a.target)} = {pr.top(a.expr)};")
    return L


def neuron_adjoint_lines(prog: Any, plan: Any, start: list[str], pr: CPrinter, seed_code: dict[str, str], gi: Any
                         ) -> tuple[list[str], list[str]]:
    """The adjoint of one neuron step as C, the forward values in scope: (lines, start values given a new bar
    ``nb_<name>``). ``seed_code`` maps ``g_out[k]`` and ``b_<start>`` to C expressions; ``gi(code)`` is the
    statement that hands back the input current's bar (``code`` "(REAL_T)0" when the current has none)."""
    L = [f"const REAL_T {dname} = {pr.top(expr)}; (void){dname};" for dname, expr, _ in plan.partials]
    new_b = []
    for x, seeds, terms in plan.chain:
        parts = [seed_code[sd] for sd in seeds] + [f"{c}_bar" if d is None else f"{c}_bar * {d}" for c, d, _ in terms]
        code = " + ".join(parts) or "(REAL_T)0"
        if x in start:
            L.append(f"const REAL_T nb_{x} = {code};")
            new_b.append(x)
        elif x == "I":
            L.append(gi(code))
        else:
            L.append(f"const REAL_T {x}_bar = {code};")
    if "I" not in {x for x, _, _ in plan.chain}:
        L.append(gi("(REAL_T)0"))
    return L, new_b


# ----------------------------------------------------------------------------------------------- rules
SCOPE_INDEX = {k: scopes.index_letters(k) for k in scopes.RULE_SCOPES}  # batch-carrying values: b, bi, bj, bij
PARAM_INDEX = {k: scopes.index_letters(k, batch=False) for k in scopes.RULE_SCOPES}  # parameters: no batch index


def _level(scope: frozenset[str]) -> str:
    return "ij" if {"i", "j"} <= scope else "i" if "i" in scope else "j" if "j" in scope else "b"


def _scopes_of(prog: Any, inputs: list[str], scopes: dict[str, str]) -> dict[str, frozenset[str]]:
    """The scope of every input and SSA value: the union of its operands' (a subset of b, i, j)."""
    scope: dict[str, frozenset[str]] = {x: frozenset(scopes[x]) for x in inputs}
    for a in prog.forward:
        scope[a.target] = frozenset().union(*(scope[s.name] for s in a.expr.symbols())) if a.expr.symbols() else frozenset()
    return scope


class _HoistPrinter(CPrinter):
    """A ``CPrinter`` for the rule loop nests that moves loop-invariant work out of the synapse loop.

    ``at(node, level)`` prints ``node`` for a statement at ``level`` (b, j, i or ij: see ``_level``). Every
    subexpression whose operands sit at a lower level (per-post values and constants inside a synapse value:
    j; per-pre ones: i; projection scalars and the row's values: b) is bound once, ``const REAL_T h_<n> = ...;``,
    in ``defs[<its level>]`` (the caller prints those lines at the head of that level's loop: the j level's
    become per-thread arrays over j like any j value) and referenced by name; so are the transcendental calls,
    powers and divisions at the statement's own level (common subexpressions within a loop body). A bound
    subexpression printed again, anywhere in the nest, reuses its name (the text is the key). Subexpressions
    that read a bar (``bars``: accumulators, not constant over a loop) stay where they are. The printed
    arithmetic is unchanged, only named: the same values up to the compiler's reassociation and contraction
    (FMA) choices, which differ around a named value."""

    _COSTLY_FN = frozenset({"exp", "log", "sqrt", "tanh", "sigmoid"})
    _COSTLY_OP = frozenset({"**", "/", "%"})

    def __init__(self, names: dict[str, str], scope: dict[str, frozenset[str]], defs: dict[str, list[str]],
                 bars: frozenset[str] = frozenset()) -> None:
        super().__init__(names)
        self.scope, self.defs, self.bars = scope, defs, bars
        self.bound: dict[str, str] = {}  # printed text -> name
        self._at: str | None = None
        self._top: Any = None
        self._lv: dict[int, tuple[Any, str | None]] = {}

    def at(self, node: Any, level: str) -> str:
        saved = self._at, self._top
        self._at, self._top = level, node
        try:
            return self.top(node)
        finally:
            self._at, self._top = saved

    def _level_of(self, n: Any) -> str | None:
        """The loop level a subexpression can be computed at; None where it reads a bar."""
        hit = self._lv.get(id(n))
        if hit is not None and hit[0] is n:
            return hit[1]
        names = [s.name for s in n.symbols()]
        lv = None if any(x in self.bars for x in names) else _level(frozenset().union(*(self.scope[x] for x in names)))
        self._lv[id(n)] = (n, lv)  # (the node kept alive with its id)
        return lv

    def _costly(self, n: Any) -> bool:
        return isinstance(n, Call) and n.fn in self._COSTLY_FN or isinstance(n, Binary) and n.op in self._COSTLY_OP

    def expr(self, n: Any) -> str:
        if self._at is None or isinstance(n, (Num, Sym)):
            return super().expr(n)
        lv = self._level_of(n)
        if lv is None:
            return super().expr(n)
        top = n is self._top
        if lv != self._at or (not top and self._costly(n)):
            return self._bind(n, lv)
        text = super().expr(n)
        return text if top else self.bound.get(_strip(text), text)

    def _bind(self, n: Any, level: str) -> str:
        text = self.at(n, level)
        name = self.bound.get(text)
        if name is None:
            name = self.bound[text] = f"h_{len(self.bound)}"
            self.defs[level].append(f"const REAL_T {name} = {text};")
        return name


def _strip(s: str) -> str:
    """``Printer.top``'s form of printed text: without a pair of outer parentheses."""
    return s[1:-1] if s.startswith("(") and _balanced(s[1:-1]) else s


def _strided(k: int, sc: frozenset[str]) -> str:
    """Index of pointer ``k`` at (b, i, j) with strides ``st`` (j: unit stride, checked by the caller)."""
    return " + ".join([f"b * st[{3 * k}]"] * ("b" in sc) + [f"i * st[{3 * k + 1}]"] * ("i" in sc) + ["j"] * ("j" in sc)) or "0"


def rule_forward_nest(prog: Any, inputs: list[str], scopes: dict[str, str], finals: list[str], load: Any, store: Any
                      ) -> tuple[list[str], list[str]] | None:
    """One step of a rule for one batch row ``b``: (C lines, names of the post-synaptic values kept in arrays
    ``S_<name>`` over j, which the caller provides). ``load(k, name, scope)`` is the C expression of input k,
    ``store(k, name, scope)`` the lvalue of output k. Loop nest: post-synaptic values (over j) > pre-synaptic
    values (over i) > synapse values (vectorised over j); each value at the level of its scope. Outputs may
    alias their inputs: every input is read before its element is written. Subexpressions sit at the level of
    their own operands (``_HoistPrinter``), not of the value they are part of."""
    scope = _scopes_of(prog, inputs, scopes)
    if any("b" not in scope[f] for f in finals):
        return None  # an output without a batch index: leave it to the eager kernel
    names = {x: f"x_{k}" for k, x in enumerate(list(inputs) + [a.target for a in prog.forward])}
    levels: dict[str, list[str]] = {"b": [], "j": [], "i": [], "ij": []}
    pr = _HoistPrinter(names, scope, levels)  # loop-invariant subexpressions bound at their own level
    for k, x in enumerate(inputs):
        levels[_level(scope[x])].append(f"const REAL_T {names[x]} = {load(k, x, scope[x])};")
    try:
        for a in prog.forward:
            lv = _level(scope[a.target])
            code = pr.at(a.expr, lv)  # (first: it may bind subexpressions at this level too)
            levels[lv].append(f"const REAL_T {names[a.target]} = {code};")
    except KeyError:
        return None
    writes: dict[str, list[str]] = {lv: [] for lv in levels}
    for k, f in enumerate(finals):
        writes[_level(scope[f])].append(f"{store(k, f, scope[f])} = {names[f]};")
    # values of the j level are needed inside the i loop: kept in arrays over j
    jvals = [ln.split(" = ")[0].split()[-1] for ln in levels["j"]]
    inner = levels["ij"] + writes["ij"]
    for v in jvals:  # inside the innermost loop the j-level values come from their arrays
        inner = [re.sub(rf"\b{v}\b", f"{v}_j", ln) for ln in inner]
    n = {"jvals": jvals, "levels": levels, "writes": writes, "inner": inner}
    return _KERNELS().forward_nest(n).splitlines(), jvals


def rule_forward_source(name: str, prog: Any, inputs: list[str], scopes: dict[str, str], finals: list[str]) -> str | None:
    """C functions ``<name>_fwd_<f32|f64>`` (see ``rule_source``): one step of a rule in one pass over the synapse
    tensors, the batch rows in parallel (``rule_forward_nest`` for each). Pointers: the inputs in ``inputs``
    order, then the outputs (``finals``); ``st``: per pointer its strides over (b, i, j), 0 where it does not vary."""
    n_in = len(inputs)
    nest = rule_forward_nest(prog, inputs, scopes, finals, lambda k, x, sc: f"P{k}[{_strided(k, sc)}]",
                             lambda k, f, sc: f"P{n_in + k}[{_strided(n_in + k, sc)}]")
    if nest is None:
        return None
    lines, jvals = nest
    kernels = _KERNELS()
    body = kernels.forward_body({"jvals": jvals, "n_ptr": n_in + len(finals), "nest": "\n".join(lines) + "\n"})
    return str(kernels.functions(f"{name}_fwd", body))


def _KERNELS() -> Any:
    """The macros of ``templates/rule_kernels.c.j2`` (``forward_nest``, ``backward_nest``, ``functions`` ...)."""
    return environment(str(TEMPLATES)).get_template("rule_kernels.c.j2").module


def rule_source(*functions: str | None) -> str | None:
    """One C translation unit: includes, the helpers for both scalar types, then ``functions``."""
    if any(f is None for f in functions):
        return None
    text = "#include <stdint.h>\n#include <stdlib.h>\n#include <tgmath.h>\n"
    for real, sfx in (("float", "f32"), ("double", "f64")):
        text += _HELPERS.replace("REAL_T", real).replace("SFX", sfx)
    return text + "".join(f for f in functions if f)


def rule_backward_nest(prog: Any, inputs: list[str], scopes: dict[str, str], saved_outputs: list[str], recompute: list[Any],
                       adjoint: list[Any], seeds: list[str], grads: list[str], load: Any, seed_load: Any, grad_store: Any
                       ) -> tuple[list[str], list[str], list[tuple[str, str, str]]] | None:
    """The adjoint of one rule step for one batch row ``b``: (C lines, arrays over j ``S_<name>`` the caller
    provides, parameter bars ``(buffer L_<name>, variable, size)`` the caller provides zeroed and sums over rows).

    Same loop nest as the forward; a bar lives at the level of its variable's scope (a scalar, an array over j,
    or, for parameters, a buffer) and every contribution is added where its term's scope puts it, so the
    reductions of ``sum_to`` happen in the loops; their bar-free subexpressions (derivative factors such as
    ``sgm (1 - sgm)``) are computed at their own level (``_HoistPrinter``). ``load(name, scope)``: an input's or
    saved output's value; ``seed_load(name, scope)``: a final's incoming bar (None: zero); ``grad_store(name, scope, value)``: the
    statement that hands back an input's bar (not called for parameters). Seeds are read before the bar of the
    same element is handed back, so they may alias."""
    scope = _scopes_of(prog, inputs, scopes)
    level = {x: _level(sc) for x, sc in scope.items()}
    param = {x for x in inputs if "b" not in scope[x]}
    bar_vars = list(dict.fromkeys([b.var for b in adjoint] + seeds + grads))
    read_bars = {s.name[:-4] for b in adjoint for s in b.term.symbols() if s.name.endswith("_bar")}
    if any("b" not in scope[v] for v in read_bars | set(seeds)):
        return None
    ids = {x: k for k, x in enumerate(list(dict.fromkeys(inputs + [a.target for a in prog.forward])))}
    fwd_names = {x: f"x_{k}" for x, k in ids.items()}

    def bar_ref(v: str) -> str:
        g = f"g_{ids[v]}"
        if v in param:
            sc = scope[v]
            ix = "i * Q + j" if {"i", "j"} <= sc else "i" if "i" in sc else "j" if "j" in sc else "0"
            return f"L_{g}[{ix}]"
        return f"A_{g}[j]" if level[v] == "j" else g

    names = dict(fwd_names)
    names.update({f"{v}_bar": bar_ref(v) for v in bar_vars})
    L: dict[str, list[str]] = {"b": [], "j": [], "i": [], "ij": []}  # loads and recomputed forward values
    # loop-invariant subexpressions of the recomputed values and of the contributions: bound in L at their level
    pr = _HoistPrinter(names, scope, L, frozenset(f"{v}_bar" for v in bar_vars))
    for x in list(inputs) + list(saved_outputs):
        L[level[x]].append(f"const REAL_T {fwd_names[x]} = {load(x, scope[x])};")
    loaded = set(inputs) | set(saved_outputs)
    try:
        for a in recompute:
            if a.target in loaded:  # a saved output (or input): loaded, not recomputed
                continue
            code = pr.at(a.expr, level[a.target])
            L[level[a.target]].append(f"const REAL_T {fwd_names[a.target]} = {code};")
        T: dict[str, list[str]] = {"b": [], "j": [], "i": [], "ij": []}  # contributions
        for bt in adjoint:
            sc = frozenset().union(*(scope[s.name[:-4]] if s.name.endswith("_bar") else scope[s.name]
                                     for s in bt.term.symbols()))
            lv = _level(sc | (scope[bt.var] - {"b"}))
            T[lv].append(f"{bar_ref(bt.var)} += {pr.at(bt.term, lv)};")
    except KeyError:
        return None
    init: dict[str, list[str]] = {"b": [], "j": [], "i": [], "ij": []}
    for v in bar_vars:
        if v in param:
            continue
        seed = (seed_load(v, scope[v]) if v in seeds else None) or "(REAL_T)0"
        init[level[v]].append(f"{bar_ref(v)} = {seed};" if level[v] == "j" else f"REAL_T {bar_ref(v)} = {seed};")
    W: dict[str, list[str]] = {"b": [], "j": [], "i": [], "ij": []}
    for v in grads:
        if v not in param:
            W[level[v]].append(grad_store(v, scope[v], bar_ref(v)))
    jvals = [ln.split(" = ")[0].split()[-1] for ln in L["j"]]
    jbars = [f"g_{ids[v]}" for v in bar_vars if v not in param and level[v] == "j"]

    def psize(v: str) -> str:
        sc = scope[v]
        return "P * Q" if {"i", "j"} <= sc else "P" if "i" in sc else "Q" if "j" in sc else "1"

    pbars = [(f"L_g_{ids[v]}", v, psize(v)) for v in bar_vars if v in param]

    # ``omp simd`` on the last j loop with the scalars it sums into; none if a parameter bar without j is summed there
    targets = [t.split(" += ")[0] for t in T["j"] if not t.startswith("A_")]
    simd = None if any(t.startswith("L_g_") and not t.endswith("j]") for t in targets) else \
        sorted({t for t in targets if not t.endswith("]")})
    n = {"arrays": jvals + jbars, "jvals": jvals, "L": L, "init": init, "T": T, "W": W, "simd": simd}
    return _KERNELS().backward_nest(n).splitlines(), jvals + jbars, pbars


def rule_backward_source(name: str, prog: Any, inputs: list[str], scopes: dict[str, str], saved_outputs: list[str],
                         recompute: list[Any], adjoint: list[Any], seeds: list[str], grads: list[str]) -> str | None:
    """C of ``<name>_bwd_<f32|f64>``: the step's adjoint (the BarTerms of ``straight_adjoint``) in one pass, the
    batch rows in parallel (``rule_backward_nest`` for each), parameter bars in per-thread buffers summed at the
    end. Pointers: inputs, saved outputs, seeds (bars of the finals, null for zero), then one gradient per name in
    ``grads`` (parameters' zeroed by the caller)."""
    n_in, n_so = len(inputs), len(saved_outputs)
    ptr = {x: k for k, x in enumerate(inputs)}
    ptr.update({x: n_in + k for k, x in enumerate(saved_outputs)})
    seed_ptr = {x: n_in + n_so + k for k, x in enumerate(seeds)}
    grad_ptr = {x: n_in + n_so + len(seeds) + k for k, x in enumerate(grads)}
    nest = rule_backward_nest(prog, inputs, scopes, saved_outputs, recompute, adjoint, seeds, grads,
                              lambda x, sc: f"P{ptr[x]}[{_strided(ptr[x], sc)}]",
                              lambda x, sc: f"P{seed_ptr[x]}[{_strided(seed_ptr[x], sc)}]",  # zeros, not null
                              lambda x, sc, v: f"P{grad_ptr[x]}[{_strided(grad_ptr[x], sc)}] = {v};")
    if nest is None:
        return None
    lines, arrays, pbars = nest
    kernels = _KERNELS()
    body = kernels.backward_body({"n_ptr": n_in + n_so + len(seeds) + len(grads), "pbars": pbars, "arrays": arrays,
                                  "grad_ptr": grad_ptr, "nest": "\n".join(lines) + "\n"})
    return str(kernels.functions(f"{name}_bwd", body))
