"""Discretise a differential equation ``dx/dt = f`` into the one-step update the backends run.

Two methods, as Brian2's ``method=`` (``dt`` stays a symbol here; the checker inlines its value):

    euler   x <- x + dt * f(x)
    exact   for f linear in x, f = a x + b with a, b free of x (other variables are held at their values
            at the start of the step):
                a = 0:   x <- x + dt * b
                else:    x <- x * exp(a dt) + (b / a) * (exp(a dt) - 1)
            so dv/dt = -v / tau becomes v <- v * exp(-dt / tau), the decay users otherwise hand-write.

``a = df/dx`` comes from the symbolic derivative (``expr.diff``) and ``b = f(x = 0)``; a right-hand side
whose derivative still contains ``x`` is not linear and ``exact`` refuses it.
"""

from __future__ import annotations

from snnspec.expr.diff import ZERO, add, call, depends, diff, div, mul, rename, simplify, sub
from snnspec.expr.nodes import Equation, Num, Sym
from snnspec.expr.parse import ExprError

METHODS = ("exact", "euler")
DT = Sym(0, "dt")


def integrate(eq: Equation, method: str) -> Equation:
    """The update ``x = step`` of the ODE ``eq`` (an ``Equation`` with ``ode``) by ``method``."""
    if not eq.ode:
        return eq
    x, f = eq.target, eq.expr
    if method == "euler":
        step = add(Sym(eq.target_col, x), mul(DT, f))
    elif method == "exact":
        a = diff(f, x)
        if depends(a, x):
            raise ExprError(
                f"d{x}/dt is not linear in {x}, so method 'exact' cannot integrate it (its derivative in {x} "
                f"is {a}); set 'method: euler'",
                eq.target_col,
            )
        b = simplify(rename(f, {x: ZERO}))
        if isinstance(a, Num) and a.value == 0.0:
            step = add(Sym(eq.target_col, x), mul(DT, b))
        else:
            growth = call("exp", mul(a, DT))
            step = add(mul(Sym(eq.target_col, x), growth), mul(div(b, a), sub(growth, Num(0, 1.0))))
    else:  # pragma: no cover - validated by the spec language
        raise ValueError(f"unknown integration method {method!r}; choose from {', '.join(METHODS)}")
    return Equation(x, simplify(step), eq.text, eq.target_col)


