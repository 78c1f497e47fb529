"""One plasticity rule as the Torch backend prints it (``records.RuleKernel``): its step as sums of products,
the adjoint lines of ``codegen.rule_adjoint``, and the same step and adjoint as C (``native_source``)."""

from __future__ import annotations

from typing import Any

from snnspec import lowered
from snnspec.backends.torch import native_source
from snnspec.backends.torch.printer import TorchPrinter, mangle
from snnspec.backends.torch.records import RuleKernel
from snnspec.codegen import rule_adjoint
from snnspec.ir.nodes import ProjectionEdge


def rule_constants(e: ProjectionEdge) -> dict[str, float]:
    """Rule parameters of ``e`` fixed at compile time: not learnable, one value per projection."""
    return lowered.constants(e.rule_params)


def rule_context(e: ProjectionEdge, variant: str | None = None) -> RuleKernel:
    assert e.rule is not None
    consts = rule_constants(e)
    adj = rule_adjoint(e.rule, e.rule_params, consts)
    prog, start, final, inputs, lines = adj.prog, adj.start, adj.final, adj.inputs, adj.lines
    has_bar, live, saved_outputs, recompute = adj.has_bar, adj.live, adj.saved_outputs, adj.recompute
    pr = TorchPrinter(keep={"s_pre", "s_post", "t"})
    adjoint = []
    from snnspec.expr.nodes import Unary

    for b in lines:
        x = pr.sym(b.var)
        negative = isinstance(b.term, Unary) and b.term.op == "-"
        body = b.term.operand if negative else b.term
        factors = _factors(body)
        if len(factors) >= 2:  # a product: summed with fewer passes (numbers and small factors after the sum)
            args = ", ".join(pr.top(f) for f in factors)
            if b.accumulate:
                code = f"rt.acc_prod({x}_bar, {-1.0 if negative else 1.0}, {x}.shape, {args})"
            else:
                code = f"rt.sum_prod({x}.shape, {'-1.0, ' if negative else ''}{args})"
        else:
            term = f"rt.sum_to({pr(body)}, {x}.shape)"  # reduce, then negate
            if b.accumulate:
                code = f"{x}_bar {'-' if negative else '+'} {term}"
            else:
                code = f"-{term}" if negative else term
        adjoint.append({"target": f"{x}_bar", "code": code})
    # an output that is also an input (a state no equation changes) passes its bar straight through
    grads = []
    for i, x in enumerate(inputs):
        if x in has_bar and x != "t":
            grads.append(f"rt.sum_to({pr.sym(x)}_bar, {pr.sym(x)}.shape) if ctx.needs_input_grad[{i}] else None")
        else:
            grads.append("None")
    grads_plain = []
    for x in inputs:
        if x in has_bar and x != "t":
            grads_plain.append(f"rt.sum_to({pr.sym(x)}_bar, {pr.sym(x)}.shape)")
        else:
            grads_plain.append("None")
    # the forward step as C for the CPU (native_source.py): scopes of every input over (b, i, j)
    scopes = adj.index
    rname = f"rule_{variant or e.rule.name}"
    seeds, grad_inputs, passthrough = adj.seeds, adj.grad_inputs, adj.passthrough
    bwd_src = native_source.rule_backward_source(rname, prog, inputs, scopes, saved_outputs, recompute, lines, seeds, grad_inputs)
    native_src = native_source.rule_source(native_source.rule_forward_source(rname, prog, inputs, scopes, final))
    if native_src is not None and bwd_src is not None:
        native_src += bwd_src
    native_bwd = None if native_src is None or bwd_src is None else {
        "b_from": inputs.index("s_pre"),
        "seeds": [i for i, f in enumerate(final) if f in live],
        "seed_like": [inputs.index(start[i]) for i, f in enumerate(final) if f in live],
        "grad_of": [inputs.index(x) for x in grad_inputs],
        "zeroed": ["b" not in scopes[x] for x in grad_inputs],
        "passthrough": [(inputs.index(x), i) for x, i in passthrough.items()],
    }
    out_scopes = []
    if native_src is not None:
        sc = {x: set(scopes[x]) for x in inputs}
        for a in prog.forward:
            sc[a.target] = set().union(*(sc[y.name] for y in a.expr.symbols()))
        out_scopes = ["".join(sorted(sc[f])) for f in final]
    parts = None if native_src is None or bwd_src is None else adj  # the stepped group prints its own C from it
    return RuleKernel(
        native_parts=parts,
        native=native_src,
        native_bwd=native_bwd,
        out_scopes=out_scopes,
        pre=e.pre,
        post=e.post,
        grads_plain=grads_plain,
        inputs=[pr.sym(x) for x in inputs],
        n_inputs=len(inputs),
        adjoint=adjoint,
        grads=grads,
        seed_finals=[(pr.sym(f), i, pr.sym(start[i])) for i, f in enumerate(final) if f in live],
        saved_outputs=[pr.sym(f) for f in saved_outputs],
        recompute=[{"target": a.target if "__" in a.target else mangle(a.target), "code": pr(a.expr)} for a in recompute],
        name=variant or e.rule.name,
        constants=consts,
        doc=e.rule.doc.strip().replace("\n", " "),
        start=[prog.start[v] for v in e.rule.state] + ["dW__0"],
        state=list(e.rule.state),
        modulators=[mangle(m) for m in e.rule.modulators],
        params=[mangle(p) for p in e.rule.params if p not in consts],
        forward=[{"target": a.target if "__" in a.target else mangle(a.target), "code": _sum_of_products(pr, a.expr)}
                    for a in prog.forward],
        final=[prog.final[v] for v in e.rule.state] + [prog.weight],
        equations=[q.eq.text for q in e.rule.update],
    )


def _monomials(node: Any) -> list[tuple[float, list[Any]]] | None:
    """``node`` as a sum of signed products, distributing products over sums one level deep:
    ``a + c * (x - y)`` -> [(1, [a]), (1, [c, x]), (-1, [c, y])]. None when that does not apply (a product of two
    sums, or a single term)."""
    from snnspec.expr.nodes import Binary, Unary

    def terms(n: Any, sign: float) -> list[tuple[float, list[Any]]]:
        if isinstance(n, Binary) and n.op in "+-" and len(n.op) == 1:
            return terms(n.left, sign) + terms(n.right, sign if n.op == "+" else -sign)
        if isinstance(n, Unary) and n.op == "-":
            return terms(n.operand, -sign)
        if isinstance(n, Binary) and n.op == "*":
            parts = [terms(f, 1.0) for f in _factors(n)]
            sums = [p for p in parts if len(p) > 1]
            if len(sums) > 1:
                return [(sign, [n])]
            fixed = [f for p in parts if len(p) == 1 for f in p[0][1]]
            coef = sign
            for p in parts:
                if len(p) == 1:
                    coef *= p[0][0]
            if not sums:
                return [(coef, fixed)]
            return [(coef * sg, fixed + fs) for sg, fs in sums[0]]
        return [(sign, [n])]

    out = terms(node, 1.0)
    return out if len(out) >= 2 else None


def _sum_of_products(pr: "TorchPrinter", node: Any) -> str:
    """A rule's update as ``rt.add_prods``: each product added with one ``addcmul`` over the largest operand, in
    one buffer (``dW + c * (m+ E+ + m- E-)``: two passes over the synapse tensors instead of five)."""
    from snnspec.expr.nodes import Num

    monos = _monomials(node)
    if monos is None or not any(sum(not isinstance(f, Num) for f in fs) >= 2 for _, fs in monos):
        return pr(node)
    return "rt.add_prods(" + ", ".join("(" + ", ".join([repr(float(sg))] + [pr.top(f) for f in fs]) + ",)" for sg, fs in monos) + ")"


def _factors(node: Any) -> list[Any]:
    """The factors of a product tree ``a * (b * c)`` -> [a, b, c]; anything else is one factor."""
    from snnspec.expr.nodes import Binary

    if isinstance(node, Binary) and node.op == "*":
        return _factors(node.left) + _factors(node.right)
    return [node]
