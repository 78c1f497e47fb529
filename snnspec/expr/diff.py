"""Symbolic differentiation and simplification of expression trees.

The Torch backend generates the adjoint (reverse-mode) code of neuron updates from these derivatives, so
a time window of a population runs forward and backward without an autograd node per element-wise op.
Piecewise functions differentiate piecewise (``min``, ``max``, ``clip``, ``where``); comparisons, ``sign``
and ``%``'s integer part have zero derivative almost everywhere.
"""

from __future__ import annotations

from snnspec.expr.evaluate import evaluate
from snnspec.expr.nodes import Binary, Call, Compare, Logic, Node, Num, Sym, Unary
from snnspec.expr.parse import ExprError

ZERO = Num(0, 0.0)
ONE = Num(0, 1.0)


def _is(n: Node, v: float) -> bool:
    return isinstance(n, Num) and n.value == v


def add(a: Node, b: Node) -> Node:
    if _is(a, 0):
        return b
    if _is(b, 0):
        return a
    return fold(Binary(0, "+", a, b))


def sub(a: Node, b: Node) -> Node:
    if _is(b, 0):
        return a
    if _is(a, 0):
        return neg(b)
    return fold(Binary(0, "-", a, b))


def mul(a: Node, b: Node) -> Node:
    if _is(a, 0) or _is(b, 0):
        return ZERO
    if _is(a, 1):
        return b
    if _is(b, 1):
        return a
    if _is(a, -1):
        return neg(b)
    if _is(b, -1):
        return neg(a)
    if isinstance(a, Unary) and a.op == "-":  # pull signs out: -(a b) is one negation of the result
        return neg(mul(a.operand, b))
    if isinstance(b, Unary) and b.op == "-":
        return neg(mul(a, b.operand))
    return fold(Binary(0, "*", a, b))


def div(a: Node, b: Node) -> Node:
    if _is(a, 0):
        return ZERO
    if _is(b, 1):
        return a
    return fold(Binary(0, "/", a, b))


def neg(a: Node) -> Node:
    if isinstance(a, Num):
        return Num(0, -a.value)
    if isinstance(a, Unary) and a.op == "-":
        return a.operand
    return Unary(0, "-", a)


def call(fn: str, *args: Node) -> Node:
    return fold(Call(0, fn, tuple(args)))


def fold(n: Node) -> Node:
    """Evaluate a node whose children are all numbers."""
    if isinstance(n, (Num, Sym)):
        return n
    if all(isinstance(c, Num) for c in n.children()):
        try:
            return Num(0, evaluate(n, {}))
        except ExprError:
            return n
    return n


def simplify(n: Node) -> Node:
    """Bottom-up constant folding and removal of 0/1 identities."""
    if isinstance(n, (Num, Sym)):
        return n
    if isinstance(n, Unary):
        o = simplify(n.operand)
        return neg(o) if n.op == "-" else (o if n.op == "+" else fold(Unary(n.col, n.op, o)))
    if isinstance(n, Binary):
        a, b = simplify(n.left), simplify(n.right)
        return {"+": add, "-": sub, "*": mul, "/": div}.get(n.op, lambda x, y: fold(Binary(n.col, n.op, x, y)))(a, b)
    if isinstance(n, Compare):
        return fold(Compare(n.col, n.op, simplify(n.left), simplify(n.right)))
    if isinstance(n, Logic):
        return fold(Logic(n.col, n.op, simplify(n.left), simplify(n.right)))
    if isinstance(n, Call):
        return fold(Call(n.col, n.fn, tuple(simplify(a) for a in n.args)))
    raise TypeError(n)  # pragma: no cover


def diff(n: Node, x: str) -> Node:
    """d n / d x, simplified."""
    return simplify(_d(n, x))


def depends(n: Node, x: str) -> bool:
    return any(isinstance(s, Sym) and s.name == x for s in n.walk())


def _d(n: Node, x: str) -> Node:
    if not depends(n, x):
        return ZERO
    if isinstance(n, Sym):
        return ONE
    if isinstance(n, Unary):
        return neg(_d(n.operand, x)) if n.op == "-" else (_d(n.operand, x) if n.op == "+" else ZERO)
    if isinstance(n, (Compare, Logic)):
        return ZERO
    if isinstance(n, Binary):
        a, b, da, db = n.left, n.right, _d(n.left, x), _d(n.right, x)
        if n.op == "+":
            return add(da, db)
        if n.op == "-":
            return sub(da, db)
        if n.op == "*":
            return add(mul(da, b), mul(a, db))
        if n.op == "/":
            return sub(div(da, b), div(mul(a, db), mul(b, b)))
        if n.op == "%":
            if depends(b, x):
                raise TypeError(f"cannot differentiate '{n}' with respect to '{x}' (the divisor of % varies)")
            return da
        if n.op == "**":
            if not depends(b, x):
                return mul(mul(b, fold(Binary(0, "**", a, sub(b, ONE)))), da)
            # a**b = exp(b log a)
            return mul(n, add(mul(db, call("log", a)), div(mul(b, da), a)))
    if isinstance(n, Call):
        args = n.args
        d = [_d(a, x) for a in args]
        f = n.fn
        if f == "exp":
            return mul(n, d[0])
        if f == "log":
            return div(d[0], args[0])
        if f == "sqrt":
            return div(d[0], mul(Num(0, 2.0), n))
        if f == "tanh":
            return mul(sub(ONE, mul(n, n)), d[0])
        if f == "sigmoid":
            return mul(mul(n, sub(ONE, n)), d[0])
        if f == "abs":
            return mul(call("sign", args[0]), d[0])
        if f == "sign":
            return ZERO
        if f in ("min", "max"):  # a tie splits the gradient evenly (as torch.minimum / torch.maximum do)
            first, second = ("<", ">") if f == "min" else (">", "<")
            tie = mul(Num(0, 0.5), add(d[0], d[1]))
            return call("where", Compare(0, first, args[0], args[1]), d[0],
                        call("where", Compare(0, second, args[0], args[1]), d[1], tie))
        if f == "clip":  # inclusive bounds, as torch.clamp: on a bound the gradient goes to the value
            v, lo, hi = args
            inside = Logic(0, "and", Compare(0, ">=", v, lo), Compare(0, "<=", v, hi))
            return call("where", inside, d[0], call("where", Compare(0, "<", v, lo), d[1], d[2]))
        if f == "where":
            return call("where", args[0], d[1], d[2])
    raise TypeError(f"cannot differentiate {n}")  # pragma: no cover


def rename(n: Node, mapping: dict[str, Node | str]) -> Node:
    """Substitute symbols: a string renames, a node replaces."""
    if isinstance(n, Sym):
        m = mapping.get(n.name)
        if m is None:
            return n
        return Sym(n.col, m) if isinstance(m, str) else m
    if isinstance(n, Num):
        return n
    if isinstance(n, Unary):
        return Unary(n.col, n.op, rename(n.operand, mapping))
    if isinstance(n, Binary):
        return Binary(n.col, n.op, rename(n.left, mapping), rename(n.right, mapping))
    if isinstance(n, Compare):
        return Compare(n.col, n.op, rename(n.left, mapping), rename(n.right, mapping))
    if isinstance(n, Logic):
        return Logic(n.col, n.op, rename(n.left, mapping), rename(n.right, mapping))
    if isinstance(n, Call):
        return Call(n.col, n.fn, tuple(rename(a, mapping) for a in n.args))
    raise TypeError(n)  # pragma: no cover
