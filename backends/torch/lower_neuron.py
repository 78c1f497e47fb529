"""One neuron model as the Torch backend prints it (``records.NeuronKernel``): the eager step, the window's
forward writing what the backward reads into window buffers, and the backward loop of the symbolic adjoint
(``codegen.neuron_program``) as few kernels as possible; the same window as C where ``native_source`` prints it."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from snnspec import lowered
from snnspec.backends.torch import native_source
from snnspec.backends.torch.native import KINDS
from snnspec.backends.torch.printer import TorchPrinter, mangle, write_into
from snnspec.backends.torch.records import NeuronKernel
from snnspec.codegen import NeuronProgram, neuron_program
from snnspec.ir.nodes import PopulationNode
from snnspec.spec.check import NeuronDef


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
