"""The expression tree of the spec language: tiny frozen dataclasses every backend prints its own way.

``col`` is the 0-based offset of the node in the source string, so errors point at the symbol.
Booleans are numbers (true = 1) wherever arithmetic meets a comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterator

# name -> (arity, python implementation used for constant folding)
FUNCTIONS: dict[str, tuple[int, Callable[..., float]]] = {
    "exp": (1, math.exp),
    "log": (1, math.log),
    "sqrt": (1, math.sqrt),
    "tanh": (1, math.tanh),
    "sigmoid": (1, lambda x: 1.0 / (1.0 + math.exp(-x)) if x >= 0 else math.exp(x) / (1.0 + math.exp(x))),
    "abs": (1, abs),
    "sign": (1, lambda x: float((x > 0) - (x < 0))),
    "min": (2, min),
    "max": (2, max),
    "clip": (3, lambda x, lo, hi: min(max(x, lo), hi)),
    "where": (3, lambda c, a, b: a if c else b),
}
CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}
BINARY_OPS = ("+", "-", "*", "/", "**", "%")
COMPARE_OPS = ("<", "<=", ">", ">=", "==", "!=")


@dataclass(frozen=True)
class Node:
    col: int

    def children(self) -> tuple["Node", ...]:
        return ()

    def walk(self) -> Iterator["Node"]:
        yield self
        for c in self.children():
            yield from c.walk()

    def symbols(self) -> list["Sym"]:
        return [n for n in self.walk() if isinstance(n, Sym)]


@dataclass(frozen=True)
class Num(Node):
    value: float

    def __str__(self) -> str:
        return repr(float(self.value)) if not float(self.value).is_integer() else f"{float(self.value):.1f}"


@dataclass(frozen=True)
class Sym(Node):
    name: str

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class Unary(Node):
    op: str  # "-", "+", "not"
    operand: Node

    def children(self) -> tuple[Node, ...]:
        return (self.operand,)

    def __str__(self) -> str:
        return f"({self.op}{' ' if self.op == 'not' else ''}{self.operand})"


@dataclass(frozen=True)
class _Pair(Node):
    op: str
    left: Node
    right: Node

    def children(self) -> tuple[Node, ...]:
        return (self.left, self.right)

    def __str__(self) -> str:
        return f"({self.left} {self.op} {self.right})"


@dataclass(frozen=True)
class Binary(_Pair):
    """Arithmetic: ``+ - * / ** %``."""


@dataclass(frozen=True)
class Compare(_Pair):
    """``< <= > >= == !=``: 1 where true, else 0."""


@dataclass(frozen=True)
class Logic(_Pair):
    """``and``, ``or`` over truth values."""


@dataclass(frozen=True)
class Call(Node):
    fn: str
    args: tuple[Node, ...]

    def children(self) -> tuple[Node, ...]:
        return self.args

    def __str__(self) -> str:
        return f"{self.fn}({', '.join(str(a) for a in self.args)})"


@dataclass(frozen=True)
class Equation:
    """``target = expr`` (augmented forms are expanded: ``W += d`` is ``W = W + d``); with ``ode`` the
    differential equation ``d target/dt = expr``, which the checker discretises (``expr.integrate``)."""

    target: str
    expr: Node
    text: str
    target_col: int = 0
    ode: bool = False

    def __str__(self) -> str:
        return f"d{self.target}/dt = {self.expr}" if self.ode else f"{self.target} = {self.expr}"


@dataclass
class Assign:
    """One statement of a straight-line step program in SSA form: ``target = expr`` (``kind``: ``eq``, or the
    ``spike`` / ``reset`` of a neuron step)."""

    target: str
    expr: Node
    kind: str = "eq"  # eq | spike | reset


def count_ops(node: Node) -> int:
    """Arithmetic operations in ``node`` (for the cost pass)."""
    return sum(1 for n in node.walk() if isinstance(n, (Unary, Binary, Compare, Logic, Call)))
