"""Running a rule step backwards: each per-synapse state from its value after the step.

A backward pass through plastic weights needs every step's synapse state. Replaying the window forward keeps
them all (or recomputes them from checkpoints); a step that is *affine* in each synapse state,

    X' = a · X + b,        a a nonzero number, b free of X,

needs neither: walking the window backwards, ``X = (X' − b) / a`` gives the state before the step from the
state after it, with ``b`` evaluated from what is known at that point — values that are not per synapse (saved,
they are small), inputs, parameters, and the other synapse states after the step (or before it, once
inverted: states are inverted in an order where ``b`` reads only known ones). The eligibility traces and the
additive weight update of pair-based and three-factor rules all have this form (``E' = γ E + lr x s``,
``dW' = dW + η (m⁺ E⁺' + m⁻ E⁻')``); a clipped or multiplicative update does not, and keeps the replay.

Rounding: the inverse adds about an ulp of the state per step and divides what came before by ``|a|``, so over
T steps an error grows by up to ``|a|^-T``; ``log_gain`` (``max(0, −ln|a|)`` over the states) lets the caller
invert only where ``T · log_gain`` stays small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import networkx as nx

from snnspec.expr.diff import ZERO, add, div, mul, neg, rename, simplify, sub
from snnspec.expr.nodes import Assign, Binary, Node, Num, Sym, Unary


@dataclass
class Inverse:
    """One rule step run backwards: ``forward`` (SSA assignments, in order) computes ``targets[k]``, the value of
    synapse state ``starts[k]`` before the step, from ``inputs`` (every input of the step that is not an inverted
    start, and ``finals``, the inverted states' values after it)."""

    starts: list[str]
    finals: list[str]
    targets: list[str]
    inputs: list[str]
    forward: list[Any]
    unchanged: list[str]  # synapse states the step never writes: before = after
    log_gain: float


class _NotAffine(Exception):
    pass


def invert_step(forward: list[Any], inputs: list[str], starts: list[str], finals: list[str]) -> Inverse | None:
    """The inverse of a step (``forward``: SSA assignments with ``.target``/``.expr``) for the states whose
    values before and after it are ``starts[k]`` and ``finals[k]``; None if one of them is not affine in itself
    with a constant nonzero coefficient."""
    expr = {a.target: a.expr for a in forward}
    unknown = set(starts)
    deps: dict[str, set[str]] = {x: ({x} if x in unknown else set()) for x in inputs}
    for a in forward:
        deps[a.target] = set().union(*(deps.get(s.name, set()) for s in a.expr.symbols()))
    final = dict(zip(starts, finals))
    unchanged = [x for x in starts if final[x] == x]  # never written: before = after, an input
    final_of = {f: x for x, f in final.items() if f != x}
    known = set(unchanged)  # states whose value before the step is known: these, then each one inverted
    rec: dict[str, tuple[float, Node]] = {}
    pending = [x for x in starts if x not in known]
    while pending:
        progress = False
        for x in list(pending):
            try:
                a, b = _affine(expr[final[x]], x, expr, deps, final_of, known)
            except _NotAffine:
                continue
            if a == 0 or not math.isfinite(a):
                return None
            rec[x] = (a, b)
            known.add(x)
            pending.remove(x)
            progress = True
        if not progress:
            return None
    # the states' inverses read each other (b: another state after the step, or before it once inverted); a cycle
    # couples them, and then the error growth is the coupled map's, not bounded by each |a|: refused
    reads = {x: {final_of.get(s.name, s.name) for s in b.symbols()} & set(rec) - {x} for x, (_, b) in rec.items()}
    if not nx.is_directed_acyclic_graph(nx.DiGraph([(x, y) for x, ys in reads.items() for y in ys])):
        return None
    # the program: the assignments the b's read (none depends on a start), then the inverses in the order found
    order = list(rec)
    targets = {x: f"{x}__inv" for x in order}
    needed: set[str] = set()
    for x in order:
        needed |= {s.name for s in rec[x][1].symbols()}
    prog = []
    for a in reversed(forward):
        if a.target in needed and a.target not in final_of:
            if deps[a.target] - set(unchanged):  # reads an inverted start: not supported (b may name them directly)
                return None
            prog.append(a)
            needed |= {s.name for s in a.expr.symbols()}
    prog = prog[::-1]
    for x in order:
        a, b = rec[x]
        diff_ = sub(Sym(0, final[x]), b)  # times 1/a: a multiply in the loop, not a division
        value = simplify(diff_ if a == 1 else mul(diff_, Num(0, 1.0 / a)))
        prog.append(Assign(targets[x], rename(value, dict(targets))))  # an inverted start in b: its new value
    outer = [x for x in inputs if x not in unknown] + unchanged + [final[x] for x in order]
    gain = max([0.0] + [max(0.0, -math.log(abs(rec[x][0]))) for x in order])
    return Inverse(order, [final[x] for x in order], [targets[x] for x in order], outer, prog,
                   unchanged, gain)


def _affine(n: Node, x: str, expr: dict[str, Node], deps: dict[str, set[str]], final_of: dict[str, str],
            known: set[str]) -> tuple[float, Node]:
    """(a, b) with n = a·x + b; b reads no unknown start (other finals are leaves); raises _NotAffine."""
    if isinstance(n, Num):
        return 0.0, n
    if isinstance(n, Sym):
        name = n.name
        if name == x:
            return 1.0, ZERO
        if name in final_of:  # another state's value after the step: known in the backward walk
            return 0.0, n
        d = deps.get(name, set())
        if not (d - known):  # an input, a known start, or a value that depends on none but known starts
            return 0.0, n
        if name in expr:
            return _affine(expr[name], x, expr, deps, final_of, known)
        raise _NotAffine(name)  # another start, not inverted yet
    if isinstance(n, Unary) and n.op in "+-":
        a, b = _affine(n.operand, x, expr, deps, final_of, known)
        return (-a, neg(b)) if n.op == "-" else (a, b)
    if isinstance(n, Binary) and n.op in ("+", "-", "*", "/"):
        a1, b1 = _affine(n.left, x, expr, deps, final_of, known)
        a2, b2 = _affine(n.right, x, expr, deps, final_of, known)
        if n.op == "+":
            return a1 + a2, add(b1, b2)
        if n.op == "-":
            return a1 - a2, sub(b1, b2)
        if n.op == "*":
            if a1 == 0 and a2 == 0:
                return 0.0, mul(b1, b2)
            if a2 == 0 and isinstance(b2, Num):
                return a1 * b2.value, mul(b1, b2)
            if a1 == 0 and isinstance(b1, Num):
                return a2 * b1.value, mul(b1, b2)
            raise _NotAffine("*")
        if a2 == 0 and isinstance(b2, Num) and b2.value != 0:
            return a1 / b2.value, div(b1, b2)
        if a1 == 0 and a2 == 0:
            return 0.0, div(b1, b2)
        raise _NotAffine("/")
    # anything else (calls, comparisons, powers): only as a value free of unknown starts
    if not any(isinstance(s, Sym) and (deps.get(s.name, set()) - known or s.name == x) and s.name not in final_of
               for s in n.walk()):
        return 0.0, n
    raise _NotAffine(type(n).__name__)
