"""Parse spec expressions and equations safely.

Python's own tokenizer and parser read the text (``ast.parse``), then a whitelist converts the tree to
:mod:`snnspec.expr.nodes`. Nothing is ever evaluated as Python: names, attribute access, subscripts,
lambdas, keywords and every call outside :data:`FUNCTIONS` are refused with the column of the offence.
"""

from __future__ import annotations

import ast
import math
import re

from snnspec.expr.nodes import (
    CONSTANTS,
    FUNCTIONS,
    Binary,
    Call,
    Compare,
    Equation,
    Logic,
    Node,
    Num,
    Sym,
    Unary,
)

MAX_LENGTH = 4000
MAX_DEPTH = 60


class ExprError(ValueError):
    """A problem in an expression string; ``col`` is the 0-based offset into that string."""

    def __init__(self, message: str, col: int = 0) -> None:
        super().__init__(message)
        self.message = message
        self.col = col


_BIN = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**", ast.Mod: "%"}
_UN = {ast.USub: "-", ast.UAdd: "+", ast.Not: "not"}
_CMP = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
_BOOL = {ast.And: "and", ast.Or: "or"}


def _check_text(text: object) -> str:
    if not isinstance(text, str):
        raise ExprError(f"expected an expression string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExprError(f"expression is {len(text)} characters long (limit {MAX_LENGTH})")
    if not text.strip():
        raise ExprError("empty expression")
    if "\n" in text.strip():
        raise ExprError("an expression must be on one line")
    return text


def _syntax(exc: SyntaxError, text: str) -> ExprError:
    col = max((exc.offset or 1) - 1, 0)
    msg = (exc.msg or "invalid syntax").replace("invalid syntax. ", "")
    return ExprError(f"syntax error in '{text.strip()}': {msg}", min(col, len(text)))


def parse_expr(text: str) -> Node:
    """Parse one expression, e.g. ``alpha * v + I`` or ``v >= v_th``."""
    text = _check_text(text)
    return _expr_at(text.strip(), len(text) - len(text.lstrip()))


def _expr_at(body: str, lead: int, what: str = "expression") -> Node:
    """The expression ``body`` (stripped) that starts at column ``lead`` of the text the user wrote."""
    try:
        tree = ast.parse(body, mode="eval")
    except SyntaxError as exc:
        err = _syntax(exc, body)
        err.col += lead
        raise err from None
    except (RecursionError, MemoryError, ValueError):
        raise ExprError(f"{what} too deeply nested") from None
    try:
        return _convert(tree.body, lead, 0)
    except RecursionError:
        raise ExprError(f"{what} too deeply nested") from None


#: ``dv/dt = ...``: a differential equation (not Python; recognised before the Python parser sees it)
_ODE = re.compile(r"d\s*([A-Za-z_][A-Za-z0-9_]*)\s*/\s*dt\s*=(?!=)")


def parse_equation(text: str) -> Equation:
    """Parse ``target = expr`` (or ``target += expr``, ``-=``, ``*=``), or the ODE ``dtarget/dt = expr``."""
    text = _check_text(text)
    lead = len(text) - len(text.lstrip())
    body = text.strip()
    ode = _ODE.match(body)
    if ode is not None:
        return _parse_ode(body, lead, ode)
    try:
        tree = ast.parse(body, mode="exec")
    except SyntaxError as exc:
        err = _syntax(exc, body)
        err.col += lead
        raise err from None
    except (RecursionError, MemoryError, ValueError):
        raise ExprError("equation too deeply nested") from None
    if len(tree.body) != 1:
        raise ExprError("expected one equation 'name = expression'", lead)
    stmt = tree.body[0]
    try:
        if isinstance(stmt, ast.Assign):
            if len(stmt.targets) != 1 or not isinstance(stmt.targets[0], ast.Name):
                raise ExprError("the left-hand side must be a single variable name", lead + stmt.col_offset)
            target = stmt.targets[0]
            expr = _convert(stmt.value, lead, 0)
        elif isinstance(stmt, ast.AugAssign) and type(stmt.op) in (ast.Add, ast.Sub, ast.Mult, ast.Div):
            if not isinstance(stmt.target, ast.Name):
                raise ExprError("the left-hand side must be a single variable name", lead + stmt.col_offset)
            target = stmt.target
            rhs = _convert(stmt.value, lead, 0)
            expr = Binary(rhs.col, _BIN[type(stmt.op)], Sym(lead + target.col_offset, target.id), rhs)
        elif isinstance(stmt, ast.Expr):
            raise ExprError(f"expected an equation 'name = expression', got the expression '{body}'", lead)
        else:
            raise ExprError("expected an equation 'name = expression'", lead)
    except RecursionError:
        raise ExprError("equation too deeply nested") from None
    name = target.id
    _check_name(name, lead + target.col_offset)
    return Equation(name, expr, body, lead + target.col_offset)


def _parse_ode(body: str, lead: int, m: re.Match[str]) -> Equation:
    rhs = body[m.end():]
    at = lead + m.end() + len(rhs) - len(rhs.lstrip())
    if not rhs.strip():
        raise ExprError(f"the differential equation of '{m.group(1)}' has no right-hand side", lead + m.end())
    expr = _expr_at(rhs.strip(), at, "equation")
    _check_name(m.group(1), lead + m.start(1))
    return Equation(m.group(1), expr, body, lead + m.start(1), ode=True)


def _check_name(name: str, col: int) -> None:
    if name in FUNCTIONS or name in CONSTANTS:
        raise ExprError(f"'{name}' is a built-in {'function' if name in FUNCTIONS else 'constant'}", col)
    if name.startswith("__"):
        raise ExprError(f"names may not start with '__': '{name}'", col)


def _convert(n: ast.AST, lead: int, depth: int) -> Node:
    if depth > MAX_DEPTH:
        raise ExprError(f"expression nested deeper than {MAX_DEPTH} levels", lead + getattr(n, "col_offset", 0))
    col = lead + getattr(n, "col_offset", 0)
    d = depth + 1
    if isinstance(n, ast.Constant):
        v = n.value
        if isinstance(v, bool):
            return Num(col, 1.0 if v else 0.0)
        if isinstance(v, (int, float)):
            f = float(v)
            if not math.isfinite(f):
                raise ExprError(f"number {v!r} is not finite", col)
            return Num(col, f)
        raise ExprError(f"only numbers are allowed as literals, not {type(v).__name__} {v!r}", col)
    if isinstance(n, ast.Name):
        _check_name_use(n.id, col)
        if n.id in CONSTANTS:
            return Num(col, CONSTANTS[n.id])
        return Sym(col, n.id)
    if isinstance(n, ast.BinOp) and type(n.op) in _BIN:
        return Binary(col, _BIN[type(n.op)], _convert(n.left, lead, d), _convert(n.right, lead, d))
    if isinstance(n, ast.UnaryOp) and type(n.op) in _UN:
        operand = _convert(n.operand, lead, d)
        if isinstance(operand, Num) and _UN[type(n.op)] == "-":
            return Num(col, -operand.value)
        return Unary(col, _UN[type(n.op)], operand)
    if isinstance(n, ast.Compare):
        if len(n.ops) != 1 or type(n.ops[0]) not in _CMP:
            raise ExprError("chained comparisons are not supported; combine them with 'and'", col)
        return Compare(col, _CMP[type(n.ops[0])], _convert(n.left, lead, d), _convert(n.comparators[0], lead, d))
    if isinstance(n, ast.BoolOp):
        out = _convert(n.values[0], lead, d)
        for v in n.values[1:]:
            out = Logic(col, _BOOL[type(n.op)], out, _convert(v, lead, d))
        return out
    if isinstance(n, ast.Call):
        if not isinstance(n.func, ast.Name):
            raise ExprError("only built-in functions can be called", col)
        fn = n.func.id
        if fn not in FUNCTIONS:
            from snnspec.errors import did_you_mean

            raise ExprError(
                f"unknown function '{fn}'{did_you_mean(fn, FUNCTIONS)}; available: {', '.join(sorted(FUNCTIONS))}",
                col,
            )
        if n.keywords:
            raise ExprError(f"'{fn}' takes positional arguments only", col)
        arity = FUNCTIONS[fn][0]
        if len(n.args) != arity:
            raise ExprError(f"'{fn}' takes {arity} argument{'s' if arity > 1 else ''}, got {len(n.args)}", col)
        return Call(col, fn, tuple(_convert(a, lead, d) for a in n.args))
    if isinstance(n, ast.IfExp):
        raise ExprError("use where(condition, a, b) instead of 'a if condition else b'", col)
    if isinstance(n, ast.Attribute):
        raise ExprError("attribute access is not part of the expression language", col)
    if isinstance(n, ast.Subscript):
        raise ExprError("indexing is not part of the expression language: scopes broadcast automatically", col)
    kind = type(n).__name__
    raise ExprError(f"'{kind}' is not part of the expression language", col)


def _check_name_use(name: str, col: int) -> None:
    if name.startswith("__"):
        raise ExprError(f"names may not start with '__': '{name}'", col)
    if name in FUNCTIONS:
        raise ExprError(f"'{name}' is a function; call it as {name}(...)", col)
