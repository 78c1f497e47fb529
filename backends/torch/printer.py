"""Expressions as PyTorch for the Torch backend's generated module: names, in-place writes, helpers."""

from __future__ import annotations

from typing import Any

from snnspec import lowered
from snnspec.codegen import Printer

RESERVED = {"torch", "rt", "math", "self", "P", "X", "st", "T", "k", "c", "win", "need", "ctx", "tw", "kind", "slope",
            "strict", "I", "t", "s", "arg", "s_det", "outs", "sg"}


def mangle(name: str) -> str:
    """Spec symbols as Python names (keywords and the generated code's own names get a trailing '_')."""
    return lowered.mangle(name, RESERVED)


_OUT_FN = {"+": "torch.add", "-": "torch.sub", "*": "torch.mul", "/": "torch.div"}


def write_into(pr: "TorchPrinter", node: Any, out: str) -> str:
    """``out`` receives ``node``: the top operation writes in place (``torch.sub(a, b, out=...)``)
    when it can, else a copy."""
    from snnspec.expr.nodes import Binary, Num

    if isinstance(node, Binary) and node.op == "+":  # c * x + y in one kernel, written in place
        for prod, other in ((node.left, node.right), (node.right, node.left)):
            if isinstance(prod, Binary) and prod.op == "*" and not isinstance(other, Num):
                c, x = (prod.left, prod.right) if isinstance(prod.left, Num) else (prod.right, prod.left)
                if isinstance(c, Num) and not isinstance(x, Num):
                    return f"torch.add({pr.top(other)}, {pr.top(x)}, alpha={c.value!r}, out={out})"
    if isinstance(node, Binary) and node.op in _OUT_FN:
        a, b = node.left, node.right
        if isinstance(a, Num) and node.op in "+*":
            a, b = b, a
        if not isinstance(a, Num):
            return f"{_OUT_FN[node.op]}({pr.top(a)}, {pr.top(b)}, out={out})"
    return f"{out}.copy_({pr.top(node)})"


class TorchPrinter(Printer):
    """Expressions as PyTorch: tensors everywhere, helpers where Python floats may meet tensors."""

    _FN = {"exp": "torch.exp", "log": "torch.log", "sqrt": "torch.sqrt", "tanh": "torch.tanh",
           "sigmoid": "torch.sigmoid", "abs": "torch.abs", "sign": "torch.sign"}

    def __init__(self, keep: set[str] | None = None) -> None:
        self.keep = keep or set()  # generated names printed as they are

    def sym(self, name: str) -> str:
        return name if name in self.keep or "__" in name else mangle(name)

    def call(self, fn: str, args: list[str], nodes: tuple) -> str:
        if fn == "__surrogate__":
            return f"rt.surrogate_grad({args[0]}, kind, slope)"
        if fn in self._FN:
            return f"{self._FN[fn]}({args[0]})"
        helper = {"min": "minimum", "max": "maximum", "clip": "clip", "where": "where"}[fn]
        from snnspec.expr.nodes import Num

        if fn == "where" and isinstance(nodes[1], Num) and isinstance(nodes[2], Num):
            # both branches are numbers: take dtype and device from a value the condition reads
            ref = next(iter(nodes[0].symbols()), None)
            if ref is not None:
                return f"rt.where({', '.join(args)}, like={self.sym(ref.name)})"
        return f"rt.{helper}({', '.join(args)})"

    def logic(self, op: str, a: str, b: str) -> str:
        return f"rt.{'land' if op == 'and' else 'lor'}({a}, {b})"

    def expr(self, n: Any) -> str:
        from snnspec.expr.nodes import Binary, Num

        # c * x + y (and y + c * x) in one kernel: torch.add(y, x, alpha=c)
        if isinstance(n, Binary) and n.op == "+":
            for prod, other in ((n.left, n.right), (n.right, n.left)):
                if isinstance(prod, Binary) and prod.op == "*" and not isinstance(other, Num):
                    c, x = (prod.left, prod.right) if isinstance(prod.left, Num) else (prod.right, prod.left)
                    if isinstance(c, Num) and not isinstance(x, Num):
                        return f"torch.add({self.top(other)}, {self.top(x)}, alpha={c.value!r})"
        return super().expr(n)

    def lnot(self, a: str) -> str:
        return f"rt.lnot({a})"
