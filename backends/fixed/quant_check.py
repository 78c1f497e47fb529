"""Warnings for rules and models that quantisation silently breaks, found before anything runs.

For every equation ``x = Σ c_k·x + d`` of a neuron model or plastic rule (terms linear in its target ``x``
and an increment ``d`` free of it), with ``x`` held in a format of ``f`` fraction bits:

- **the increment rounds to zero**: the largest |d| over its operands' ranges (states and weights over their
  formats, spikes in [0, 1], parameters at their values, modulators over their formats, schedules over
  t = 1..t_max) is below half a step, 2^-(f+1) (a whole step under floor rounding) — ``x`` never changes
  through ``d``: the 1e-4 trace increment in an 8-fraction-bit trace;
- **a decay rounds to 1**: a constant coefficient c < 1 of ``x`` whose constant-format value is 1;
- **a time constant moves**: c in (0, 1) as a constant of the profile's constant bits gives a time constant
  -1/ln(c_q) more than 1 % away from -1/ln(c).

Interval arithmetic is conservative: an operand it cannot bound (a function it does not know, a division by a
range holding 0) gives no warning.
"""

from __future__ import annotations

import math
from typing import Any

from snnspec.expr.evaluate import evaluate
from snnspec.expr.nodes import Binary, Call, Compare, Logic, Node, Num, Sym, Unary

INF = (-math.inf, math.inf)
Interval = tuple[float, float]


def interval(n: Node, env: dict[str, Interval]) -> Interval:
    """A range holding every value of ``n`` for operands in ``env``'s ranges."""
    if isinstance(n, Num):
        return (n.value, n.value)
    if isinstance(n, Sym):
        return env.get(n.name, INF)
    if isinstance(n, Unary):
        lo, hi = interval(n.operand, env)
        return (-hi, -lo) if n.op == "-" else ((lo, hi) if n.op == "+" else (0.0, 1.0))
    if isinstance(n, (Compare, Logic)):
        return (0.0, 1.0)
    if isinstance(n, Binary):
        a, b = interval(n.left, env), interval(n.right, env)
        if n.op == "+":
            return (a[0] + b[0], a[1] + b[1])
        if n.op == "-":
            return (a[0] - b[1], a[1] - b[0])
        if n.op == "*":
            prods = [x * y for x in a for y in b if not (math.isinf(x) and y == 0) and not (math.isinf(y) and x == 0)]
            return (min(prods), max(prods)) if prods else INF
        if n.op == "/" and (b[0] > 0 or b[1] < 0):
            q = [x / y for x in a for y in b]
            return (min(q), max(q))
        return INF
    if isinstance(n, Call):
        args = [interval(a, env) for a in n.args]
        monotone = {"exp": math.exp, "tanh": math.tanh, "sigmoid": lambda x: 1 / (1 + math.exp(-x))}
        if n.fn in monotone and all(map(math.isfinite, args[0])):
            f = monotone[n.fn]
            return (f(args[0][0]), f(args[0][1]))
        if n.fn == "abs":
            lo, hi = args[0]
            return (0.0 if lo <= 0 <= hi else min(abs(lo), abs(hi)), max(abs(lo), abs(hi)))
        if n.fn in ("min", "max"):
            pick = min if n.fn == "min" else max
            return (pick(args[0][0], args[1][0]), pick(args[0][1], args[1][1]))
        if n.fn == "clip":
            return (max(args[0][0], args[1][0]), min(args[0][1], args[2][1]))
        return INF
    return INF


def _terms(n: Node, sign: float = 1.0) -> list[tuple[float, Node]]:
    """``n`` as a signed sum of terms."""
    if isinstance(n, Binary) and n.op in "+-":
        return _terms(n.left, sign) + _terms(n.right, sign if n.op == "+" else -sign)
    if isinstance(n, Unary) and n.op == "-":
        return _terms(n.operand, -sign)
    return [(sign, n)]


def _uses(n: Node, x: str) -> bool:
    return any(s.name == x for s in n.symbols())


def split_linear(expr: Node, x: str) -> tuple[list[Node], list[tuple[float, Node]]] | None:
    """(coefficients of x, the terms of the increment) when ``expr`` is Σ c·x + d; None otherwise."""
    coefs: list[Node] = []
    rest: list[tuple[float, Node]] = []
    for sign, term in _terms(expr):
        if isinstance(term, Sym) and term.name == x:
            coefs.append(Num(0, sign))
        elif isinstance(term, Binary) and term.op == "*" and isinstance(term.right, Sym) and term.right.name == x and not _uses(term.left, x):
            coefs.append(term.left if sign > 0 else Unary(0, "-", term.left))
        elif isinstance(term, Binary) and term.op == "*" and isinstance(term.left, Sym) and term.left.name == x and not _uses(term.right, x):
            coefs.append(term.right if sign > 0 else Unary(0, "-", term.right))
        elif _uses(term, x):
            return None
        else:
            rest.append((sign, term))
    return coefs, rest


def quantised_constant(c: float, const_bits: int) -> float:
    """``c`` as the fixed backend holds a constant: a mantissa of ``const_bits`` with its own exponent."""
    from snnspec.backends.fixed.formats import int_bits

    if c == 0:
        return 0.0
    f = const_bits - int_bits(abs(c))  # as FixedPrinter.const
    m = math.floor(abs(c) * 2.0**f + 0.5)
    return math.copysign(m / 2.0**f, c)


def _range_of(fmt: dict[str, Any]) -> Interval:
    scale = 2.0 ** -fmt["frac"]
    return (fmt["lo"] * scale, fmt["hi"] * scale)


def _param_range(p: Any) -> Interval:
    if p.value is not None:
        return (float(p.value), float(p.value))
    from snnspec.backends.fixed.formats import init_bound

    b = init_bound(p.init)
    return (-b, b)


def warnings_of(ir: Any, formats: dict[str, dict[str, Any]] | None = None) -> list[str]:
    """Every warning of ``ir`` in its fixed-point profile (see the module docstring); ``formats``: the
    generated module's ``META["formats"]`` when at hand (else the network is lowered to get them)."""
    from snnspec.backends.fixed.formats import Profile
    from snnspec.backends.fixed.lower import lower

    fmts = formats if formats is not None else lower(ir)["meta"]["formats"]
    prof = Profile(ir)
    half = 0.5 if prof.rounding != "floor" else 1.0
    out: list[str] = []

    def check(owner: str, eq: Any, x: str, key: str, env: dict[str, Interval], consts: dict[str, float]) -> None:
        fmt = fmts.get(key)
        parts = split_linear(eq.expr, x) if fmt is not None else None
        if parts is None:
            return
        coefs, rest = parts
        step = 2.0 ** -fmt["frac"]
        if rest:
            d: Node = rest[0][1] if rest[0][0] > 0 else Unary(0, "-", rest[0][1])
            for sign, term in rest[1:]:
                d = Binary(0, "+" if sign > 0 else "-", d, term)
            lo, hi = interval(d, env)
            biggest = max(abs(lo), abs(hi))
            if 0 < biggest < half * step:
                out.append(f"{owner}: '{eq.text}' changes '{x}' by at most {biggest:.3g} a step, below "
                           f"{'half ' if half < 1 else ''}the step of its format '{key}' (2^-{fmt['frac']} = {step:.3g}): "
                           f"it rounds to zero and '{x}' never changes through it; give '{key}' more fraction bits "
                           "in the quantization profile")
        for c_node in coefs:
            try:
                c = evaluate(c_node, consts)
            except Exception:  # a coefficient that is not a constant: nothing to say
                continue
            if not 0 < c < 1:
                continue
            cq = quantised_constant(c, prof.const_bits)
            if cq >= 1.0:
                out.append(f"{owner}: the decay {c:.8g} of '{x}' in '{eq.text}' is 1 as a {prof.const_bits}-bit constant: "
                           f"'{x}' never decays; raise the profile's constant bits")
            elif cq > 0:
                tau, tau_q = -1 / math.log(c), -1 / math.log(cq)
                if abs(tau_q / tau - 1) > 0.01:
                    out.append(f"{owner}: the decay {c:.8g} of '{x}' in '{eq.text}' becomes {cq:.8g} as a "
                               f"{prof.const_bits}-bit constant: its time constant moves from {tau:.4g} to {tau_q:.4g} "
                               f"steps ({100 * (tau_q / tau - 1):+.1f} %)")

    for pop in ir.nodes("population"):
        consts = {k: float(p.value) for k, p in pop.params.items() if p.value is not None}
        env = {k: _param_range(p) for k, p in pop.params.items()}
        for v in pop.model.state:
            if f"{pop.name}.{v}" in fmts:
                env[v] = _range_of(fmts[f"{pop.name}.{v}"])
        if f"{pop.name}.{pop.model.input}" in fmts:
            env[pop.model.input] = _range_of(fmts[f"{pop.name}.{pop.model.input}"])
        env["t"] = (1.0, float(prof.t_max))
        for eq in pop.model.update:
            check(f"population '{pop.name}' (neuron model '{pop.model.name}')", eq, eq.target, f"{pop.name}.{eq.target}", env, consts)

    for e in ir.projections():
        r = e.rule
        if r is None:
            continue
        consts = {k: float(p.value) for k, p in e.rule_params.items() if p.value is not None}
        env: dict[str, Interval] = {k: _param_range(p) for k, p in e.rule_params.items()}
        env.update(s_pre=(0.0, 1.0), s_post=(0.0, 1.0), t=(1.0, float(prof.t_max)))
        w_key = f"{e.name}.dW" if f"{e.name}.dW" in fmts else f"{e.name}.W"
        for v in list(r.state) + list(r.modulators):
            if f"{e.name}.{v}" in fmts:
                env[v] = _range_of(fmts[f"{e.name}.{v}"])
        if f"{e.name}.W" in fmts:
            env["W"] = env["W0"] = _range_of(fmts[f"{e.name}.W"])
        for name, node in r.schedules.items():
            values = [evaluate(node, {**consts, "t": float(t)}) for t in range(1, prof.t_max + 1)]
            env[name] = (min(values), max(values))
        for q in r.update:
            x = q.eq.target
            check(f"projection '{e.name}' (rule '{r.name}')", q.eq, x, w_key if x == "W" else f"{e.name}.{x}", env, consts)
    return out
