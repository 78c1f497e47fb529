"""Lower the graph IR to the Torch backend: a template context, rendered to one readable Python module.

``run`` of a window splits the schedule in three (the window plan, :func:`snnspec.lowered.window_plan`): tasks *before* the stepped group
are evaluated time-batched (one matrix multiply over the window; neuron recurrences by a generated
autograd Function whose backward is the symbolic adjoint), the *group* (populations behind plastic or
delayed projections, and the plasticity itself) steps, checkpointed in segments, and the tasks *after* it
are time-batched again.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from snnspec import lowered
from snnspec.backends.torch import native_source
from snnspec.backends.torch.native import KINDS
from snnspec.backends.torch.records import NeuronKernel, RuleKernel
from snnspec.codegen import NeuronProgram, Printer, neuron_program, render, rule_adjoint
from snnspec.ir.build import IR
from snnspec.ir.nodes import PopulationNode, ProjectionEdge
from snnspec.ir.passes import Task
from snnspec.spec.check import NeuronDef

TEMPLATES = Path(__file__).parent / "templates"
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


# ----------------------------------------------------------------------------------------- neurons
def constants_of(pop: PopulationNode) -> dict[str, float]:
    """Parameters of ``pop`` fixed at compile time: not learnable, one value per population."""
    return lowered.constants(pop.params)


def _window_name(prog: NeuronProgram, name: str) -> str:
    """The window buffer [T, ...] that holds ``name``'s value at every step."""
    if name == prog.out:
        return "OUT"
    return {"I": "I_w", "s_det": "s_W" if prog.out != "s" else "OUT"}.get(name, f"{name}_W")


def _fused_threshold(prog: NeuronProgram, pr: TorchPrinter) -> tuple[tuple[str, str] | None, Any, list]:
    """A threshold ``arg = x - theta`` read only by the spike and its surrogate: the forward compares x with
    theta directly (one kernel fewer a step) and the backward forms arg over the whole window at once.
    Returns ((x, theta printed) or None, arg's definition, the partials that read arg)."""
    from snnspec.expr.nodes import Binary, Sym

    plan = prog.adjoint_plan
    arg_def = next((a for a in prog.forward if a.target == "arg"), None)
    arg_readers = [p for p in plan.partials if "arg" in {x.name for x in p[1].symbols()}]
    if (arg_def is not None and isinstance(arg_def.expr, Binary) and arg_def.expr.op == "-"
            and isinstance(arg_def.expr.left, Sym) and arg_def.expr.left.name not in ("I",)
            and {x.name for x in arg_def.expr.right.symbols()} <= set(prog.params)
            and len(arg_readers) <= 1 and all(str(p[1]) == "__surrogate__(arg)" for p in arg_readers)
            and not any("arg" in {x.name for x in a.expr.symbols()} for a in prog.forward if a.kind not in ("spike",) and a.target != "arg")):
        return (arg_def.expr.left.name, pr.top(arg_def.expr.right)), arg_def, arg_readers
    return None, arg_def, arg_readers


def _window_partials(prog: NeuronProgram, pr: TorchPrinter, start: list[str], fused: tuple[str, str] | None,
                     arg_readers: list) -> list[dict[str, str]]:
    """The backward's partial derivatives, each formed once over the whole window from the window buffers."""
    from snnspec.expr.diff import rename

    plan = prog.adjoint_plan
    wmap: dict[str, Any] = {n: _window_name(prog, n) for n in set(plan.saved) | set(start) | {"I", "s_det"}}
    wmap["t"] = "tw.unsqueeze(-1)"
    partials = [{"name": n, "code": pr(rename(e, wmap)) if w else pr(e)} for n, e, w in plan.partials]
    # arg_W is read by the surrogate only: turn it into σ'(arg) in place (no new window-sized buffer)
    if len(arg_readers) == 1 and str(arg_readers[0][1]) == "__surrogate__(arg)":
        for d in partials:
            if d["name"] == arg_readers[0][0]:
                if fused is not None:  # arg was never stored: form it over the window, then convert it
                    x_w = f"{fused[0]}_W"
                    others = " ".join(o["code"] for o in partials if o is not d)
                    if re.search(rf"\b{x_w}\b", others) or fused[0] in start:
                        d["code"] = f"rt.surrogate_grad_(torch.sub({x_w}, {fused[1]}), kind, slope)"
                    else:  # read by nothing else: converted in its own buffer
                        d["code"] = f"rt.surrogate_grad_inplace(ctx, {x_w}, kind, slope, {fused[1]})"
                else:
                    d["code"] = "rt.surrogate_grad_inplace(ctx, arg_W, kind, slope)"
    return partials


def _forward_window(prog: NeuronProgram, pr: TorchPrinter, fused: tuple[str, str] | None, strict: bool,
                    uses_s_det: bool, saved_set: set[str], rolling: list[str]) -> list[str]:
    """One step of the window's forward: values the backward needs are written straight into their window
    buffers; a start state the backward never reads (``rolling``) uses two slots in turn instead of T."""
    finals = {prog.final[v]: prog.start[v] for v in prog.state}

    def next_slot(v: str) -> str:
        return f"{v}_S__k[(k + 1) % 2]" if v in rolling else f"{v}_W__k[k + 1]"

    fwin: list[str] = []
    for a in prog.forward:
        if fused is not None and a.target == "arg":
            continue
        if a.kind == "spike":
            x, theta = fused if fused is not None else ("arg", "0.0")
            diff_code = f"{x} - {theta}" if fused is not None else "arg"
            fwin.append(f"s = {'torch.gt' if strict else 'torch.ge'}({x}, {theta}, out=OUT__k[k]) if kind != 'smooth' else "
                        f"OUT__k[k].copy_(rt.heaviside({diff_code}, {strict}, kind, slope))")
            if uses_s_det:
                fwin.append("s_det = s")
            continue
        targets = []
        if a.target in finals:
            targets.append(next_slot(finals[a.target]))
        if a.target == prog.out:
            targets.append("OUT__k[k]")
        if a.target in saved_set:
            targets.append(f"{a.target}_W__k[k]")
        if not targets:
            fwin.append(f"{a.target} = {pr(a.expr)}")
            continue
        fwin.append(f"{a.target} = {write_into(pr, a.expr, targets[0])}")
        fwin.extend(f"{tgt}.copy_({a.target})" for tgt in targets[1:])
    for v in prog.state:  # a state variable no equation changes
        if prog.final[v] == prog.start[v]:
            fwin.append(f"{next_slot(prog.start[v])}.copy_({prog.start[v]})")
    return fwin


def _backward_chain(prog: NeuronProgram, start: list[str]) -> dict[str, list]:
    """The adjoint recurrence's lines, with the per-step views of window buffers formed once before the loop."""
    plan = prog.adjoint_plan
    chain = _chain_lines(plan, start, {n: e for n, e, _ in plan.partials})
    stepped = sorted(set(re.findall(r"\b(\w+)\[k\]", " ".join(line["code"] for line in chain["lines"]))))
    for line in chain["lines"]:
        line["code"] = re.sub(r"\b(\w+)\[k\]", lambda m: f"{m.group(1)}__k[k]" if m.group(1) in stepped else m.group(0), line["code"])
    if stepped:
        chain["prelude"].append(f"{', '.join(x + '__k' for x in stepped)}, = {', '.join(x + '.unbind(0)' for x in stepped)},")
    return chain


def _param_grads(prog: NeuronProgram) -> list[tuple[str, str | None]]:
    """(parameter, its gradient over the window from the kept bars, or None) for each tensor parameter."""
    plan = prog.adjoint_plan
    param_grads: list[tuple[str, str | None]] = []
    for p in prog.params:
        terms = plan.param_terms.get(p)
        if not terms:
            param_grads.append((mangle(p), None))
            continue
        parts = [f"{c}_BAR" if d is None else f"{c}_BAR * {d}" for c, d, w in terms]
        param_grads.append((mangle(p), " + ".join(parts)))
    return param_grads


def neuron_context(model: NeuronDef, learnable: set[str], exact: bool = False, constants: dict[str, float] | None = None,
                   variant: str | None = None) -> NeuronKernel:
    """The record of one neuron variant: its eager step, the window's forward and the adjoint's backward as
    PyTorch, and the same window as C where ``native_source`` can print it."""
    prog: NeuronProgram = neuron_program(model, learnable=learnable, detach_reset=False if exact else None,
                                         constants=constants)
    plan = prog.adjoint_plan
    assert plan is not None
    pr = TorchPrinter(keep={"I", "t", "s", "arg", "s_det"})
    fwd = []
    for a in prog.forward:
        if a.kind == "spike":
            fwd.append({"target": "s", "kind": "spike"})
        else:
            fwd.append({"target": a.target, "code": pr(a.expr), "kind": a.kind})
    uses_s_det = any(a.kind == "reset" and "s_det" in {x.name for x in a.expr.symbols()} for a in prog.forward)
    start = [prog.start[v] for v in prog.state]
    strict = bool(model.spike.strict) if model.spike else False
    saved_set = set(plan.saved) - set(start)
    fused, arg_def, arg_readers = _fused_threshold(prog, pr)
    if fused is not None:
        saved_set.discard("arg")
        if fused[0] not in start:
            saved_set.add(fused[0])
    partials = _window_partials(prog, pr, start, fused, arg_readers)
    read_back = " ".join(d["code"] for d in partials)
    rolling = [v for v in start if not re.search(rf"\b{v}_W\b", read_back)]
    fwin = _forward_window(prog, pr, fused, strict, uses_s_det, saved_set, rolling)
    chain = _backward_chain(prog, start)
    in_chain = {x for x, _, _ in plan.chain}
    params = prog.params
    param_grads = _param_grads(prog)
    saved = sorted(n for n in saved_set if _window_name(prog, n) != "OUT")
    # the same program as C for the CPU (native_source.py); it writes the bars that parameter gradients read per step,
    # and the partial derivatives those gradients need are formed over the window after it (torch)
    grad_code = " ".join(code for _, code in param_grads if code)
    param_partials = [d for d in partials if re.search(rf"\b{d['name']}\b", grad_code)]
    source, native_kinds = None, None
    if prog.out not in start:
        info = {"start": start, "rolling": rolling, "saved": saved, "out": prog.out, "strict": strict, "params": prog.params,
                "kept": plan.kept_bars, "arg_def": arg_def.expr if fused is not None and arg_def is not None else None,
                "kinds": sorted({KINDS[model.spike.surrogate], KINDS["smooth"]}) if model.spike else None}
        source = native_source.window_source(f"neuron_{variant or model.name}", prog, info)
        native_kinds = info["kinds"] if source is not None and "switch (kind)" in source else None
    uses_t = any("t" in {x.name for x in a.expr.symbols()} for a in prog.forward if a.kind != "spike")
    return NeuronKernel(
        name=variant or model.name,
        uses_t=uses_t,
        model=model.name,
        constants=constants or {},
        doc=model.doc.strip().replace("\n", " "),
        equations=[e.text for e in model.update],
        params=[mangle(p) for p in params],
        state=prog.state,
        start=start,
        final=[prog.final[v] for v in prog.state],
        out=prog.out,
        spiking=model.spiking,
        strict=bool(model.spike.strict) if model.spike else False,
        forward=fwd,
        forward_window=fwin,
        rolling=rolling,
        native=source,
        native_kinds=native_kinds,
        reads_input=bool(re.search(r"\bI_w\b", read_back + " ".join(c or "" for _, c in param_grads))),
        uses_s_det=uses_s_det,
        saved=saved,
        partials=partials,
        chain=chain["lines"],
        chain_prelude=chain["prelude"],
        chain_epilogue=chain["epilogue"],
        kept=plan.kept_bars,
        zero_starts=[v for v in start if v not in in_chain],
        input_in_chain="I" in in_chain,
        param_grads=param_grads,
        param_partials=param_partials,
        surrogate=(model.spike.surrogate, model.spike.slope) if model.spike else ("fast_sigmoid", 1.0),
        program=prog,
        native_info=info if source is not None else None,
    )


def stateless_changed(model: NeuronDef, constants: dict[str, float]) -> set[str] | None:
    """The state variables a step writes, when no equation reads the state at the start of the step (a readout
    with zero leak, ``v = I``): then steps are independent and the window is one elementwise pass. None if not."""
    prog = neuron_program(model, with_adjoint=False, constants=constants)
    starts = set(prog.start.values())
    if prog.out in starts or any(starts & {x.name for x in a.expr.symbols()} for a in prog.forward):
        return None
    return {v for v in prog.state if prog.final[v] != prog.start[v]}


@dataclass
class _BarRow:
    """One line of the backward loop: ``target = sum(sums) + sum(bar * factor for prods)``, written into ``out``
    when set. A product is (bar, factor code, whether the factor is a number)."""

    target: str | None
    sums: list[str]
    prods: list[tuple[str, str, bool]]
    out: str | None = None

    def reads(self, name: str) -> bool:
        return name in self.sums or name in [p[0] for p in self.prods]


def _bar_uses(rows: list[_BarRow]) -> dict[str, int]:
    n: dict[str, int] = {}
    for r in rows:
        for name in r.sums + [p[0] for p in r.prods]:
            n[name] = n.get(name, 0) + 1
    return n


def _drop_aliases(rows: list[_BarRow], protected: set[str]) -> list[_BarRow]:
    """A pure alias (one sum, no product) of a bar defined in this step or a seed: substituted, no line."""
    alias: dict[str, str] = {}

    def last_use(name: str) -> int:
        return max((i for i, r in enumerate(rows) if r.reads(name)), default=-1)

    for i, r in enumerate(rows):
        r.sums = [alias.get(a, a) for a in r.sums]
        r.prods = [(alias.get(a, a), b, num) for a, b, num in r.prods]
        if r.target not in protected and r.target != "g_I[k]" and len(r.sums) == 1 and not r.prods:
            src = r.sums[0]
            redefined = next((j for j, q in enumerate(rows) if q.target == src and j > i), None)
            if redefined is not None and last_use(r.target) > redefined:  # the source changes before the last use
                continue
            alias[r.target] = src
            r.target = None
    return [r for r in rows if r.target is not None]


def _inline_products(rows: list[_BarRow], protected: set[str]) -> list[_BarRow]:
    """A bar that is one product and feeds one sum is inlined there; only definitions earlier in this step may
    be (b_* read at the top is last step's)."""
    n_uses = _bar_uses(rows)
    defs: dict[str, _BarRow] = {}
    for r in rows:
        for name in list(r.sums):
            d = defs.get(name)
            if (d is not None and n_uses.get(name) == 1 and not d.sums and len(d.prods) == 1 and not r.prods
                    and d.target not in protected):
                r.sums.remove(name)
                r.prods.append(d.prods[0])
                d.target = None  # drop the inlined line
        assert r.target is not None
        defs[r.target] = r
    rows = [r for r in rows if r.target is not None]
    # the input's bar is written straight into g_I[k]
    target_of_i = next((r for r in rows if r.target == "g_I[k]"), None)
    if target_of_i is not None and not target_of_i.prods and len(target_of_i.sums) == 1:
        src = next((r for r in rows if r.target == target_of_i.sums[0]), None)
        if src is not None:
            src.out = "g_I[k]"
            rows.remove(target_of_i)
    for r in rows:
        if r.target == "g_I[k]":
            r.out = "g_I[k]"
    return rows


def _hoist_output_terms(rows: list[_BarRow], prelude: list[str]) -> set[int]:
    """g_out[k] * (window partial or number) in the row that writes g_I[k]: one product over the whole window
    before the loop. Returns the rows that now add into g_I[k] in place."""
    hoisted: set[int] = set()
    for i, r in enumerate(rows):
        if r.out != "g_I[k]":
            continue
        direct = [p for p in r.prods if p[0] == "g_out[k]" and (p[2] or p[1].endswith("[k]"))]
        for a, b, num in direct:
            whole = b if num else b[: -len("[k]")]
            if i not in hoisted:
                prelude.append(f"torch.mul(g_out, {whole}, out=g_I)  # the terms straight from the outputs, all steps at once")
            else:
                prelude.append(f"g_I.add_(g_out, alpha={whole})" if num else f"g_I.addcmul_(g_out, {whole})")
            hoisted.add(i)
            r.prods.remove((a, b, num))
    return hoisted


def _forward_scales(rows: list[_BarRow], carried: set[str], hoisted: set[int], prelude: list[str], epilogue: list[str]) -> None:
    """Scale forwarding of carried bars b_v = x̄ · number read by exactly one single-kernel row of the next step:
    never formed in the loop, the factor folded into the kernel that reads it."""
    n_uses = _bar_uses(rows)
    for r in list(rows):
        tgt = r.target
        if tgt not in carried or r.sums or len(r.prods) != 1 or not r.prods[0][2] or n_uses.get(tgt) != 1:
            continue
        user = next(u for u in rows if tgt in u.sums)
        if len(user.sums) + len(user.prods) > (1 if rows.index(user) in hoisted else 2) or rows.index(user) > rows.index(r):
            continue
        bar, factor, _ = r.prods[0]
        v = tgt[2:]
        prelude.append(f"c_{v}, f_{v} = {tgt}, 1.0  # {tgt} = c_{v} * f_{v}: the factor is folded into the next step's add")
        user.sums.remove(tgt)
        user.prods.append((f"c_{v}", f"f_{v}", True))
        r.target, r.sums, r.prods, r.out = f"c_{v}, f_{v}", [], [], f"{bar}, {factor}"
        epilogue.append(f"{tgt} = c_{v} * f_{v}")


def _bar_code(r: _BarRow, hoisted: bool) -> str:
    """One row as the fewest kernels: ``torch.addcmul`` / ``torch.add(..., alpha=c)`` / in-place adds."""
    sums, prods, out = r.sums, r.prods, r.out
    if hoisted:  # g_I[k] already holds the hoisted terms: add the rest in place
        if len(sums) == 1 and not prods:
            return f"g_I[k].add_({sums[0]})"
        if not sums and len(prods) == 1:
            a, b, is_num = prods[0]
            return f"g_I[k].add_({a}, alpha={b})" if is_num else f"g_I[k].addcmul_({a}, {b})"
        if not sums and not prods:
            return "g_I[k]"
        return "g_I[k].add_(" + " + ".join(sums + [f"{a} * {b}" for a, b, _ in prods]) + ")"
    o = f", out={out}" if out else ""
    if len(sums) == 1 and len(prods) == 1:
        a, b, is_num = prods[0]
        return f"torch.add({sums[0]}, {a}, alpha={b}{o})" if is_num else f"torch.addcmul({sums[0]}, {a}, {b}{o})"
    if not sums and len(prods) == 1 and not prods[0][2]:
        return f"torch.mul({prods[0][0]}, {prods[0][1]}{o})"
    if len(sums) == 2 and not prods:
        return f"torch.add({sums[0]}, {sums[1]}{o})"
    code = " + ".join(sums + [f"{a} * {b}" for a, b, _ in prods]) or "zero"
    return f"{out}.copy_({code})" if out else code


def _chain_lines(plan: Any, start: list[str], partial_expr: dict[str, Any]) -> dict[str, list]:
    """The backward time loop as few kernels as possible: a bar that is one product and feeds one sum is
    inlined there, ``y + a * b`` becomes ``torch.addcmul`` (``torch.add(..., alpha=c)`` for a number c), and
    the input's bar is written straight into ``g_I[k]``. Two rewrites take kernels out of the loop:

    - *hoisting*: the terms of the input's bar that come straight from the outputs, ``g_out[k] · D[k]``, are
      one product over the whole window before the loop, written into ``g_I``; the loop adds the rest in place;
    - *scale forwarding*: a carried bar that is one product with a number, ``b_v = x̄ · c``, is never formed:
      the next step reads ``x̄`` (still in its buffer) with the factor ``c`` folded into the kernel that uses
      it; only the bar of the window's initial state is formed, after the loop.

    Returns ``{"prelude": [...], "lines": [...], "epilogue": [...]}`` (code before, inside and after the loop)."""
    from snnspec.expr.nodes import Num

    rows = []
    for x, seeds, terms in plan.chain:
        target = "g_I[k]" if x == "I" else (f"b_{x}" if x in start else f"{x}_bar")
        sums = list(seeds) + [f"{c}_bar" for c, d, w in terms if d is None]
        prods = [(f"{c}_bar", f"{d}[k]" if w else d, isinstance(partial_expr[d], Num)) for c, d, w in terms if d is not None]
        rows.append(_BarRow(target, sums, prods))
    carried = {f"b_{v}" for v in start}
    kept = {f"{c}_bar" for c in plan.kept_bars}  # stored per step for parameter gradients: keep their names
    rows = _drop_aliases(rows, carried | kept)
    rows = _inline_products(rows, carried | kept)
    prelude: list[str] = []
    epilogue: list[str] = []
    hoisted = _hoist_output_terms(rows, prelude)
    _forward_scales(rows, carried, hoisted, prelude, epilogue)
    lines = []
    for i, r in enumerate(rows):
        assert r.target is not None
        if r.target.startswith("c_") and not r.sums and not r.prods:  # a forwarded carried bar
            lines.append({"target": r.target, "code": r.out})
            continue
        lines.append({"target": r.target if r.target != "g_I[k]" else "g_I_k", "code": _bar_code(r, i in hoisted)})
    return {"prelude": prelude, "lines": lines, "epilogue": epilogue}


def rule_constants(e: ProjectionEdge) -> dict[str, float]:
    """Rule parameters of ``e`` fixed at compile time: not learnable, one value per projection."""
    return lowered.constants(e.rule_params)


def rule_context(e: ProjectionEdge, variant: str | None = None) -> RuleKernel:
    assert e.rule is not None
    consts = rule_constants(e)
    adj = rule_adjoint(e.rule, e.rule_params, consts)
    prog, start, final, inputs, params, lines = adj.prog, adj.start, adj.final, adj.inputs, adj.params, adj.lines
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
    parts = None if native_src is None or bwd_src is None else {
        "prog": prog, "inputs": inputs, "scopes": scopes, "finals": final, "saved_outputs": saved_outputs,
        "recompute": recompute, "adjoint": lines, "seeds": seeds, "grads": grad_inputs, "passthrough": list(passthrough),
        "params": [("W0", "ij")] + [(p, scopes[p]) for p in params],
        "state_scopes": adj.state_scopes, "rule_adjoint": adj,
    }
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


# ------------------------------------------------------------------------------------------ network
@dataclass
class _Net:
    ir: IR
    lines_before: list[dict[str, Any]] = field(default_factory=list)  # task records (templates/tasks.py.j2)
    lines_after: list[dict[str, Any]] = field(default_factory=list)
    body: list[dict[str, Any]] = field(default_factory=list)
    carry: list[str] = field(default_factory=list)  # state keys carried through the group
    win: list[str] = field(default_factory=list)  # window tensors the group reads
    group_outs: list[str] = field(default_factory=list)  # nodes whose per-step values leave the group
    tensors: list[dict[str, Any]] = field(default_factory=list)
    state: list[dict[str, Any]] = field(default_factory=list)
    masks: dict[str, dict[str, Any]] = field(default_factory=dict)


def _tensor_meta(t: lowered.Tensor) -> dict[str, Any]:
    """A lowered tensor as the generated module's META record."""
    if t.kind in ("neuron", "rule"):
        assert t.source is not None
        d: dict[str, Any] = {"name": t.name, "shape": t.shape, "learnable": t.learnable, "fan_in": t.fan_in}
        if t.source.init is not None:
            d["init"] = t.source.init.to_dict()
        else:
            d["value"] = t.source.value
        return d
    d = {"name": t.name, "shape": t.shape, "learnable": t.learnable, "init": t.init, "fan_in": t.fan_in}
    if t.mask:
        d["mask"] = True
    return d


class _TaskPrinter:
    """The records of the step tasks (``templates/tasks.py.j2``): each task's target, its inputs as window
    tensors (time-batched, before and after the group) or as per-step values (inside the stepped group)."""

    def __init__(self, ir: IR, low: lowered.Lowered, in_group: list[str], pop_variant: dict[str, str],
                 rule_variant: dict[str, str]) -> None:
        self.ir, self.low, self.in_group = ir, low, in_group
        self.pop_variant, self.rule_variant = pop_variant, rule_variant
        self.win: list[str] = []  # window tensors the group reads, in first-use order

    def window_of(self, node: str, flat: bool = True) -> str:
        """The window tensor [T, B, ...] of ``node``'s values."""
        kind = self.ir.node(node).kind
        if kind == "input":
            inp = self.ir.node(node)
            return f'X["{node}"]' + (".flatten(-2)" if inp.history > 1 and flat else "")
        return ("Y_" if kind == "population" else "O_") + node

    def local_of(self, node: str, flat: bool = True) -> str:
        """The per-step value of ``node`` inside the group."""
        kind = self.ir.node(node).kind
        if node in self.in_group:
            return ("y_" if kind == "population" else "o_") + node
        w = self.window_of(node, flat)
        if w not in self.win:
            self.win.append(w)
        return f"w_{_ident(w)}[k]"

    def module(self, name: str, batched: bool) -> dict[str, Any]:
        m = self.ir.node(name)
        if m.module == "constant":
            like = 'tw.unsqueeze(-1)' if batched else "t.unsqueeze(-1)"
            expr = f'self.mods["{name}"]({like})'
        else:
            srcs = [self.window_of(s) if batched else self.local_of(s) for s in m.sources]
            if m.module == "conv_history":
                srcs = [self.window_of(m.sources[0], flat=False) if batched else self.local_of(m.sources[0], flat=False)]
            inner = srcs[0] if len(srcs) == 1 else f"torch.cat([{', '.join(srcs)}], -1)"
            expr = f'self.mods["{name}"]({inner})'
        return {"kind": "module", "name": name, "module": m.module, "target": f"O_{name}" if batched else f"o_{name}",
                "expr": expr, "lazy": batched and name not in self.low.essential}

    def current_terms(self, pop: PopulationNode, batched: bool) -> list[str]:
        """The input current of ``pop``: one term per incoming projection (plastic: W0 and the per-sample dW;
        delayed: the source's output of the step before)."""
        terms = []
        for e in self.low.incoming(pop.name):
            W = f'P["{e.name}__W"]'
            b = f' + P["{e.name}__b"]' if e.bias else ""
            if e.plastic:
                src = f"{e.name}__delay" if e.delay else self.local_of(e.source)
                terms.append(f"{src} @ {W} + torch.bmm({src}.unsqueeze(1), {e.name}__dW).squeeze(1){b}")
            elif e.delay:
                terms.append(f"{e.name}__delay @ {W}{b}")
            else:
                src = self.window_of(e.source) if batched else self.local_of(e.source)
                terms.append(f"{src} @ {W}{b}")
        return terms

    def population(self, pop: PopulationNode, batched: bool) -> dict[str, Any]:
        consts = constants_of(pop)
        changed = stateless_changed(pop.model, consts) if batched else None
        return {"kind": "population", "name": pop.name, "model": pop.model.name, "size": pop.size,
                "variant": self.pop_variant[pop.name], "terms": self.current_terms(pop, batched),
                "mode": "step" if not batched else "window" if changed is None else "stateless",
                "state": [f"{pop.name}__{v}" for v in pop.model.state],
                "changed": [f"{pop.name}__{v}" for v in pop.model.state if changed and v in changed],
                "params": [f'P["{pop.name}__{p}"]' for p in pop.model.params if p not in consts]}

    def batched(self, task: Task) -> dict[str, Any]:
        """A task before or after the group, over the whole window."""
        if task.kind == "module":
            return self.module(task.name, batched=True)
        return self.population(self.low.populations[task.name], batched=True)

    def plasticity(self, e: ProjectionEdge) -> dict[str, Any]:
        """One step of ``e``'s rule inside the group: its keyword arguments, modulators sliced from their routes."""
        assert e.rule is not None
        src = f"{e.name}__delay" if e.delay else self.local_of(e.source)  # what reached the synapse this step
        kw = [f'W0=P["{e.name}__W"]', f"s_pre={src}.unsqueeze(-1)", f"s_post=y_{e.target}.unsqueeze(-2)", "t=t.view(-1, 1, 1)"]
        for m, index in e.rule.modulators.items():
            r = self.low.routes[f"{e.name}.{m}"]
            sl = f"{self.local_of(r.source)}[:, {r.lo}:{r.hi}]"
            shaped = {"pre": f"{sl}.unsqueeze(-1)", "post": f"{sl}.unsqueeze(-2)", "projection": f"{sl}.unsqueeze(-1)",
                      "synapse": f"{sl}.reshape(-1, {e.pre}, {e.post})"}[index]
            kw.append(f"{mangle(m)}={shaped}")
        kw += [f'{mangle(p)}=P["{e.name}__{p}"]' for p in e.rule.params if p not in rule_constants(e)]
        outs = [f"{e.name}__{v}" for v in e.rule.state] + [f"{e.name}__dW"]
        return {"kind": "plasticity", "name": e.name, "rule": e.rule.name, "variant": self.rule_variant[e.name],
                "state": outs, "kw": kw, "masked": e.density < 1.0}


def lower(ir: IR, exact: bool = False, batched: bool = True) -> dict[str, Any]:
    """The template context of the whole generated module; ``exact`` keeps the gradient through resets;
    ``batched=False`` steps every task under autograd (no time-batched windows: a reference)."""
    low = lowered.lower(ir)
    net = _Net(ir)
    g = ir.graph
    pops, projs = low.populations, low.projections
    net.tensors = [_tensor_meta(t) for t in low.tensors]
    net.masks = dict(low.masks)
    net.state = [{"name": v.name, "shape": v.shape, "init": v.init} for v in low.state]

    plan = lowered.window_plan(ir, batched)
    before, group, after = plan.before, plan.group, plan.after
    # in schedule order (a set here made the generated code depend on PYTHONHASHSEED)
    in_group = list(dict.fromkeys(t.name for t in group if t.kind != "plasticity"))

    # one generated neuron function per (model, inlined constants), one rule function per (rule, constants)
    variants, pop_variant = lowered.variant_names(
        (p.name, p.model.name, (p.model.name, tuple(sorted(low.pop_constants[p.name].items())))) for p in pops.values())
    _, rule_variant = lowered.variant_names(
        (e.name, e.rule.name, (e.rule.name, tuple(sorted(low.rule_constants[e.name].items())))) for e in projs if e.rule is not None)
    tp = _TaskPrinter(ir, low, in_group, pop_variant, rule_variant)
    window_of = tp.window_of

    net.lines_before = [tp.batched(task) for task in before]
    if group:  # the stepped group
        for kind, name in group:
            if kind == "module":
                net.body.append(tp.module(name, batched=False))
            elif kind == "population":
                pop = pops[name]
                net.body.append(tp.population(pop, batched=False))
                net.carry += [f"{name}__{v}" for v in pop.model.state]
            else:
                rec = tp.plasticity(low.projection(name))
                net.body.append(rec)
                net.carry += rec["state"]
        for e in projs:
            if e.delay:
                net.body.append({"kind": "delay", "name": e.name, "source": tp.local_of(e.source)})
                net.carry.append(f"{e.name}__delay")
        net.carry = list(dict.fromkeys(net.carry))
        # per-step values needed after the group
        later = {s for task in after for s in _task_sources(ir, task)} | {o["node"] for o in g.graph["outputs"].values()}
        # every population's per-step output leaves the group (outputs, later tasks, or probes of hidden spikes)
        net.group_outs = [n for n in in_group if n in later or ir.node(n).kind == "population"]
    net.lines_after = [tp.batched(task) for task in after]
    net.win = tp.win

    outputs = {name: window_of(o["node"]) for name, o in g.graph["outputs"].items()}
    probes = {p.name: window_of(p.name) for p in pops.values()}  # run(outputs=("h1",)): a population's output
    neurons_used = {p.model.name: p.model for p in pops.values()}
    learnable = {m: {k for k, pd in next(p for p in pops.values() if p.model.name == m).params.items() if pd.learnable}
                 for m in neurons_used}
    rules = {rule_variant[e.name]: rule_context(e, rule_variant[e.name]) for e in projs if e.rule is not None}
    neuron_ctx = {name: neuron_context(neurons_used[key[0]], learnable[key[0]], exact, dict(key[1]), name)
                  for key, name in variants.items()}
    fused = _fused_group(ir, group, in_group, low.routes, {p: neuron_ctx[pop_variant[p]] for p in pops},
                         {e.name: rules[rule_variant[e.name]] for e in projs if e.rule is not None}, window_of) if group else None
    needed_inputs = sorted({s for m in ir.nodes("module") for s in m.sources if ir.node(s).kind == "input"} |
                           {e.source for e in projs if ir.node(e.source).kind == "input"} |
                           {d["ir"].source for _, _, d in g.edges(data=True) if d["ir"].kind == "route" and ir.node(d["ir"].source).kind == "input"})
    meta = {
        "name": ir.name,
        "tensors": net.tensors,
        "masks": net.masks,
        "modules": low.modules_meta(),
        "state": net.state,
        "inputs": low.inputs_meta(),
        "needed_inputs": needed_inputs,
        "outputs": low.outputs_meta(),
        "probes": sorted(p.name for p in pops.values()),
        "synapse_state": low.synapse_state,
        "synapse_elements": sum(e.pre * e.post for e in projs if e.rule is not None),
        "surrogates": {m: [d.spike.surrogate, d.spike.slope] if d.spike else ["fast_sigmoid", 1.0] for m, d in neurons_used.items()},
    }
    return {
        "plain": not batched,
        "name": ir.name,
        "neurons": list(neuron_ctx.values()),
        "fused": fused,
        "rules": list(rules.values()),
        "meta": meta,
        "before": net.lines_before,
        "after": net.lines_after,
        "body": net.body,
        "carry": net.carry,
        "win": net.win,
        "win_names": [f"w_{_ident(w)}" for w in net.win],
        "group_outs": net.group_outs,
        "group_out_locals": [("y_" if ir.node(n).kind == "population" else "o_") + n for n in net.group_outs],
        "group_out_windows": [window_of(n) for n in net.group_outs],
        "outputs": outputs,
        "probes": probes,
        "schedule": low.schedule_lines(),
        "partition": {"before": before, "group": group, "after": after},
        "files": ir.spec.files,
    }


def _width(ir: IR, node: str) -> int:
    n = ir.node(node)
    return n.size * n.history if n.kind == "input" else n.size


@dataclass
class _GroupParts:
    """What the stepped group's kernel is called with, gathered per population, rule and dense projection."""

    pop_names: list[str]
    windows: list[str] = field(default_factory=list)  # window tensors the kernel reads (inputs, modulators)
    widths: list[int] = field(default_factory=list)
    gpops: list[Any] = field(default_factory=list)  # native_group_source.GroupPop
    iext: list[str] = field(default_factory=list)  # each population's current from outside the group
    qparams: list[list[str]] = field(default_factory=list)
    pstates: list[list[str]] = field(default_factory=list)
    models: list[str] = field(default_factory=list)
    dense: list[Any] = field(default_factory=list)  # native_group_source.GroupDense
    dense_w: list[str] = field(default_factory=list)
    dstates: list[str] = field(default_factory=list)
    grules: list[Any] = field(default_factory=list)  # native_group_source.GroupRule
    rparams: list[list[str]] = field(default_factory=list)
    rstates: list[list[str]] = field(default_factory=list)

    def win(self, ir: IR, node: str, window_of: Any) -> int:
        w = window_of(node)
        if w not in self.windows:
            self.windows.append(w)
            self.widths.append(_width(ir, node))
        return self.windows.index(w)


def _group_population(ir: IR, g: _GroupParts, name: str, in_group: list[str], ctx: NeuronKernel,
                      rules: dict[str, RuleKernel], window_of: Any) -> bool:
    """Add population ``name`` to the kernel's parts; False where the kernel does not apply to it."""
    from snnspec.backends.torch import native_group_source as ng

    pop = ir.node(name)
    if ctx.native_info is None:
        return False
    terms, biases = [], []
    for e in ir.projections():
        if e.target != name:
            continue
        inside = e.source in in_group
        if (inside and e.source not in g.pop_names) or (e.delay and not inside):
            return False  # a module in the group or a delayed input
        if e.plastic and (e.density < 1.0 or rules[e.name].native_parts is None):
            return False
        b = f'P["{e.name}__b"]' if e.bias else None
        if inside and not e.plastic:  # between populations of the group: in the kernel
            g.dense.append(ng.GroupDense(e.name, len(g.gpops), g.pop_names.index(e.source), bool(e.delay)))
            g.dense_w.append(f'P["{e.name}__W"]')
            if e.delay:
                g.dstates.append(f'st["{e.name}__delay"]')
            biases += [b] if b else []
        elif inside:  # plastic from a population of the group: s @ (W0 + dW) in the kernel
            biases += [b] if b else []
            if e.delay:  # its delay state, an entry of the frame like a dense projection's
                g.dense.append(ng.GroupDense(e.name, len(g.gpops), g.pop_names.index(e.source), True, plastic=True))
                g.dense_w.append(f'P["{e.name}__W"]')
                g.dstates.append(f'st["{e.name}__delay"]')
        else:
            terms.append(f'{window_of(e.source)} @ P["{e.name}__W"]' + (f" + {b}" if b else ""))
    prog = ctx.program
    params = [(q, pop.size if pop.params[q].scope == "neuron" else 1) for q in prog.params]
    kind = KINDS[pop.model.spike.surrogate] if pop.model.spike else KINDS["fast_sigmoid"]
    g.gpops.append(ng.GroupPop(name, pop.size, prog, ctx.native_info, params, kind))
    g.iext.append(" + ".join((terms or [f"tw.new_zeros((T, tw.shape[1], {pop.size}))"]) + biases))
    g.qparams.append([f'P["{name}__{q}"]' for q, _ in params])
    g.pstates.append([f'st["{name}__{v}"]' for v in pop.model.state])
    g.models.append(pop.model.name)
    return True


def _group_rule(ir: IR, g: _GroupParts, e: ProjectionEdge, in_group: list[str], routes: dict[str, Any],
                rule: RuleKernel, window_of: Any) -> bool:
    """Add the plasticity of ``e`` to the kernel's parts; False where a modulator comes from inside the group."""
    from snnspec.backends.torch import native_group_source as ng

    parts = rule.native_parts
    assert e.rule is not None and parts is not None
    mods = {}
    for m, index in e.rule.modulators.items():
        r = routes[f"{e.name}.{m}"]
        if r.source in in_group:
            return False
        mods[m] = (g.win(ir, r.source, window_of), r.lo, index)
    inside = e.source in in_group
    # an input whose bar is a final's passed through (s_pre of x_pre = a x_pre + s_pre): the step kernel hands
    # the seed back; here the bar is stored like any other (only a start's stays in place, in the frame)
    n_start = len(parts["state_scopes"])
    grads = parts["grads"] + [x for x in parts["passthrough"] if x not in parts["inputs"][:n_start]]
    program = {k: parts[k] for k in ("prog", "inputs", "scopes", "finals", "saved_outputs", "recompute", "adjoint",
                                     "seeds", "passthrough", "state_scopes", "params")}
    g.grules.append(ng.GroupRule(
        name=e.name, P=e.pre, Q=e.post, pop=g.pop_names.index(e.target),
        src=-1 if inside else g.win(ir, e.source, window_of), grads=grads, mods=mods, **program,
        src_pop=g.pop_names.index(e.source) if inside else None,
        src_delay=next((d for d, dn in enumerate(g.dense) if dn.name == e.name), None) if e.delay else None,
        inverse=parts["rule_adjoint"].inverse()))
    g.rparams.append([f'P["{e.name}__W"]'] + [f'P["{e.name}__{q}"]' for q, _ in parts["params"][1:]])
    g.rstates.append([f'st["{e.name}__{v}"]' for v in e.rule.state] + [f'st["{e.name}__dW"]'])
    return True


def _fused_group(ir: IR, group: list[Task], in_group: list[str], routes: dict[str, Any], neurons: dict[str, NeuronKernel],
                 rules: dict[str, RuleKernel], window_of: Any) -> dict[str, Any] | None:
    """The stepped group as one native kernel (native_group.py), or None where it does not apply: the group holds
    only populations and rules, a population's inputs come from outside the group (plastic or not, no delay) or
    from a population of the group (plastic or not, delayed or not), its model prints as C, every rule prints as C
    and reads its modulators from outside the group."""
    from snnspec.backends.torch import native_group_source as ng

    if any(t.kind not in ("population", "plasticity") for t in group):
        return None
    g = _GroupParts([t.name for t in group if t.kind == "population"])
    for name in g.pop_names:
        if not _group_population(ir, g, name, in_group, neurons[name], rules, window_of):
            return None
    for t in group:
        if t.kind == "plasticity":
            e = next(x for x in ir.projections() if x.name == t.name)
            if not _group_rule(ir, g, e, in_group, routes, rules[e.name], window_of):
                return None
    source = ng.group_source("group", g.gpops, g.grules, g.widths, g.dense)
    if source is None:
        return None
    gpops, grules, dense = g.gpops, g.grules, g.dense
    layout = {"name": "group", "kinds": [p.kind for p in gpops], "widths": g.widths,
              "frame": ng.frame_size(gpops, grules, dense),
              "pops": [{"N": p.N, "params": len(p.params), "states": len(p.prog.state)} for p in gpops],
              "rules": [{"params": len(r.params), "states": len(r.state_scopes), "pop": r.pop, "src_pop": r.src_pop,
                         "src_delay": r.src_delay} for r in grules],
              "dense": [{"target": d.target, "source": d.source, "delay": d.delay, "plastic": d.plastic} for d in dense],
              # the backward runs the steps in reverse (no replay) where every rule's synapse states invert
              "reversible": ng.has_reversed(source, "group"),
              "log_gain": max([0.0] + [r.inverse.log_gain for r in grules if r.inverse is not None]),
              "small": ng.small_size(gpops, grules, dense)}
    lst = lambda xs: "[" + ", ".join(xs) + "]"  # noqa: E731
    lines = [f"I_{name} = {term}" for name, term in zip(g.pop_names, g.iext)]
    targets = ([f"Y_{n}" for n in g.pop_names] + [s for ss in g.pstates for s in ss] + [s for ss in g.rstates for s in ss]
               + g.dstates)
    args = [f"[{', '.join(f'self.sg({m!r})' for m in g.models)}]", "tw", lst([f"I_{n}" for n in g.pop_names]),
            lst(g.windows), lst([lst(q) for q in g.qparams]), lst([lst(q) for q in g.rparams]),
            lst([lst(q) for q in g.pstates]), lst([lst(q) for q in g.rstates])] + ([lst(g.dense_w), lst(g.dstates)] if dense else [])
    lines.append(f"{', '.join(targets)} = rt_group.run(NATIVE_group, {', '.join(args)})")
    ready = [f"self.sg({m!r})[0]" for m in g.models]
    tensors = (g.windows + [q for qs in g.qparams + g.rparams for q in qs] + g.dense_w
               + [s for ss in g.pstates + g.rstates for s in ss] + g.dstates)
    return {"source": source, "layout": layout, "lines": lines, "ready": f"[{', '.join(ready)}], {', '.join(tensors)}"}


def _ident(expr: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in expr).strip("_").replace("__", "_")


def _task_sources(ir: IR, task: Task) -> set[str]:
    kind, name = task
    if kind == "module":
        return set(ir.node(name).sources)
    if kind == "population":
        return {e.source for e in ir.projections() if e.target == name}
    return set()


def generate(ir: IR, digest: str = "", exact: bool = False, batched: bool = True) -> str:
    """The generated module's source text (``exact``: no detached resets, for gradient checks)."""
    import pprint

    from snnspec import __version__

    ctx = lower(ir, exact=exact, batched=batched)
    meta_text = pprint.pformat(ctx.pop("meta"), indent=1, width=110, sort_dicts=False)
    return render(TEMPLATES, "network.py.j2", meta_text=meta_text, version=__version__, digest=digest, **ctx)
