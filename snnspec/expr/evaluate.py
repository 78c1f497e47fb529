"""Constant folding: evaluate an expression tree over known numbers (parameter values, init bounds)."""

from __future__ import annotations

import math
from typing import Mapping

from snnspec.expr.nodes import FUNCTIONS, Binary, Call, Compare, Logic, Node, Num, Sym, Unary
from snnspec.expr.parse import ExprError

_BIN = {
    "+": lambda a, b: a + b,
    "-": lambda a, b: a - b,
    "*": lambda a, b: a * b,
    "/": lambda a, b: a / b,
    "**": lambda a, b: a**b,
    "%": lambda a, b: math.fmod(a, b),
}
_CMP = {
    "<": lambda a, b: a < b,
    "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b,
    "==": lambda a, b: a == b,
    "!=": lambda a, b: a != b,
}


def evaluate(node: Node, env: Mapping[str, float]) -> float:
    """Evaluate ``node`` with symbols from ``env``; math errors become :class:`ExprError`."""
    try:
        out = _eval(node, env)
    except ZeroDivisionError:
        raise ExprError("division by zero", node.col) from None
    except (OverflowError, ValueError) as exc:
        if isinstance(exc, ExprError):
            raise
        raise ExprError(f"math error: {exc}", node.col) from None
    if isinstance(out, complex) or not math.isfinite(out):
        raise ExprError(f"expression evaluates to {out}, not a finite number", node.col)
    return float(out)


def _eval(n: Node, env: Mapping[str, float]) -> float:
    if isinstance(n, Num):
        return n.value
    if isinstance(n, Sym):
        if n.name not in env:
            raise ExprError(f"'{n.name}' has no constant value here", n.col)
        return env[n.name]
    if isinstance(n, Unary):
        v = _eval(n.operand, env)
        return -v if n.op == "-" else (v if n.op == "+" else float(not v))
    if isinstance(n, Binary):
        return _BIN[n.op](_eval(n.left, env), _eval(n.right, env))
    if isinstance(n, Compare):
        return float(_CMP[n.op](_eval(n.left, env), _eval(n.right, env)))
    if isinstance(n, Logic):
        a = _eval(n.left, env)
        if n.op == "and":
            return float(bool(a) and bool(_eval(n.right, env)))
        return float(bool(a) or bool(_eval(n.right, env)))
    if isinstance(n, Call):
        return float(FUNCTIONS[n.fn][1](*(_eval(a, env) for a in n.args)))
    raise ExprError(f"cannot evaluate {type(n).__name__}", n.col)  # pragma: no cover
