"""The C source of the stepped group's kernel (see ``native_group.py`` for what it does and how it runs).

``group_source`` prints, from the group's populations (``GroupPop``), plastic projections (``GroupRule``) and
in-group dense projections (``GroupDense``), one C translation unit: the forward over a batch row's window, the
backward by replay or checkpointed segments, and the reversed backward where every rule's synapse states
invert. Each step is printed from the same SSA programs and adjoint plans as the other kernels
(``native_source.neuron_step_lines`` / ``neuron_adjoint_lines``, ``rule_forward_nest`` / ``rule_backward_nest``).
``frame_size`` and ``small_size`` give the row frame's layout that the runtime allocates. Printing only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from snnspec.backends.torch import native_source
from snnspec.codegen import environment, render
from snnspec.backends.torch.native_source import CPrinter, _names
from snnspec.spec import scopes


RULE_ROW = {k: scopes.flat_index(k) for k in scopes.RULE_SCOPES}  # i, j, i * Q + j, 0


@dataclass
class GroupPop:
    """A population stepped in the group: ``N`` neurons, its neuron program and native info (lower_neuron.neuron_context)."""

    name: str
    N: int
    prog: Any
    info: dict[str, Any]
    params: list[tuple[str, int]]  # unmangled parameter name, element count (1 or N)
    kind: int  # the model's surrogate kind


@dataclass
class GroupRule:
    """A plastic projection in the group: its rule program and adjoint (lower_rule.rule_context's native pieces)."""

    name: str
    P: int
    Q: int
    pop: int  # index of the target population
    src: int  # window of the presynaptic spikes
    prog: Any
    inputs: list[str]
    scopes: dict[str, str]
    finals: list[str]
    saved_outputs: list[str]
    recompute: list[Any]
    adjoint: list[Any]
    seeds: list[str]
    grads: list[str]
    passthrough: list[str]  # starts whose bar is their final's, unchanged
    state_scopes: list[str]  # per start (rule states, then dW): pre | post | synapse | projection
    mods: dict[str, tuple[int, int, str]] = field(default_factory=dict)  # input -> (window, offset, index)
    params: list[tuple[str, str]] = field(default_factory=list)  # input -> scope ("", i, j, ij); W0 first
    src_pop: int | None = None  # the presynaptic population when it is in the group (then ``src`` is unused)
    src_delay: int | None = None  # with a delay: the group's delay entry (a GroupDense marked plastic) it reads
    inverse: Any = None  # the step run backwards (snnspec.expr.invert.Inverse) where every synapse state allows it


@dataclass
class GroupDense:
    """A non-plastic projection between two populations of the group: ``W [pre, post]`` shared by the batch,
    from the source's output at this step, or through a one-step ``delay`` state (the source's previous output)."""

    name: str
    target: int
    source: int
    delay: bool
    plastic: bool = False  # the delay state of a delayed plastic projection (its current is the rule's)


def _GROUP_POP() -> Any:
    """The macros of ``templates/group_pop.c.j2`` (``forward``, ``backward``: one population's part of a step)."""
    return environment(str(native_source.TEMPLATES)).get_template("group_pop.c.j2").module


def _rule_block(r: int, rule: "GroupRule", tag: str, arrays: list[str], bufs: list[str], lines: list[str],
                tail: list[str]) -> list[str]:
    """Rule r's block of a step (``templates/group_rule.c.j2``) as lines."""
    env = environment(str(native_source.TEMPLATES)).get_template("group_rule.c.j2").module
    x = {"r": r, "P": rule.P, "Q": rule.Q, "tag": tag, "arrays": arrays, "bufs": bufs, "lines": lines, "tail": tail}
    return str(env.block(x)).split("\n")


def _size(scope: str, P: int, Q: int) -> int:
    return scopes.size(scope, P, Q)


def _param_size(sc: str, P: int, Q: int) -> int:
    return scopes.size(scopes.of_axes("i" in sc, "j" in sc), P, Q)


def _param_index(sc: str) -> str:
    return scopes.flat_index(scopes.of_axes("i" in sc, "j" in sc))


def frame_size(pops: list[GroupPop], rules: list[GroupRule], dense: list[GroupDense] | None = None) -> int:
    """Elements of one row's state frame: every population state, every rule state and dW, every delay state."""
    return (sum(p.N * len(p.prog.state) for p in pops)
            + sum(_size(sc, r.P, r.Q) for r in rules for sc in r.state_scopes)
            + sum(pops[d.source].N for d in dense or [] if d.delay))


def reversible(rules: list[GroupRule]) -> bool:
    """Whether the group's backward can run its steps in reverse: it has rules, and each inverts."""
    return bool(rules) and all(r.inverse is not None for r in rules)


def has_reversed(source: str, name: str) -> bool:
    """Whether ``group_source``'s text has the reversed backward (its rules invert and their inverses print)."""
    return f"void {name}_bwdr_f32(" in source


def small_size(pops: list[GroupPop], rules: list[GroupRule], dense: list[GroupDense] | None = None) -> int:
    """Elements of the frame that are not per synapse (what a reversible group's forward saves per step)."""
    return frame_size(pops, rules, dense) - sum(r.P * r.Q for r in rules for sc in r.state_scopes if sc == "synapse")


def group_source(name: str, pops: list[GroupPop], rules: list[GroupRule], widths: list[int],
                 dense: list[GroupDense] | None = None) -> str | None:
    """C of ``<name>_fwd_<f32|f64>``, ``<name>_bwd_<f32|f64>`` and, where the rules invert, ``<name>_bwdr_<f32|f64>``;
    None where a printer does not know something.

    Pointer order (``layout`` documents it for the caller): tw; per population Iext; per window its tensor; per
    population its parameters; per rule W0 and its parameters; the start states (populations', then rules');
    forward outputs: per population OUT, the total current ITOT, the final states, then ``cp`` (the checkpoints
    for the replaying backward, ``[B, ⌈T/K⌉, frame]``, or null) and ``nf`` (the frame's small part before each
    step for the reversed one, ``[B, T, small]``, or null). The backward takes the same inputs, OUT, ITOT and
    ``cp`` (null: recompute them) — the reversed one ``nf`` and the final states instead — then the incoming bars
    (per population g_OUT, then per final state; null for zero), then the gradients: per population Iext, per
    window, per population its parameters, per rule W0 and its parameters, per start state."""
    try:
        return _Printer(name, pops, rules, widths, dense or []).source()
    except KeyError:
        return None


class _Printer:
    def __init__(self, name: str, pops: list[GroupPop], rules: list[GroupRule], widths: list[int],
                 dense: list[GroupDense]) -> None:
        self.name, self.pops, self.rules, self.widths, self.dense = name, pops, rules, widths, dense
        # the row's state frame: per population its states, per rule its states (dW last)
        self.off: dict[tuple[str, int, int], int] = {}
        n = 0
        for p, pop in enumerate(pops):
            for s, _ in enumerate(pop.prog.state):
                self.off[("p", p, s)] = n
                n += pop.N
        for r, rule in enumerate(rules):
            for s, sc in enumerate(rule.state_scopes):
                self.off[("r", r, s)] = n
                n += _size(sc, rule.P, rule.Q)
        for d, dn in enumerate(dense):  # delay states: the source's output of the step before
            if dn.delay:
                self.off[("d", d, 0)] = n
                n += pops[dn.source].N
        self.frame = n
        self.eidx = {key: e for e, key in enumerate(self.off)}  # entry number (the step's pointer arrays)
        # reversible: every rule's synapse states invertible; the forward then saves the rest of the frame per step
        self.reversible = reversible(rules)
        self.small = [(key, off) for key, off in self.off.items()
                      if not (key[0] == "r" and rules[key[1]].state_scopes[key[2]] == "synapse")]
        self.small_size = sum(self._entry_size(key) for key, _ in self.small)

    # -- pointers -----------------------------------------------------------------------------------
    def _inputs(self) -> list[str]:
        f = ["tw"] + [f"iext{p}" for p in range(len(self.pops))] + [f"win{w}" for w in range(len(self.widths))]
        for p, pop in enumerate(self.pops):
            f += [f"q{p}_{q}" for q in range(len(pop.params))]
        for r, rule in enumerate(self.rules):
            f += [f"rp{r}_{q}" for q in range(len(rule.params))]
        f += [f"dw{d}" for d in range(len(self.dense))]
        f += [f"s{p}_{s}" for p, pop in enumerate(self.pops) for s in range(len(pop.prog.state))]
        f += [f"sr{r}_{s}" for r, rule in enumerate(self.rules) for s in range(len(rule.state_scopes))]
        f += [f"sd{d}_0" for d, dn in enumerate(self.dense) if dn.delay]
        return f

    def _fields_fwd(self) -> list[str]:
        f = self._inputs() + [f"out{p}" for p in range(len(self.pops))] + [f"itot{p}" for p in range(len(self.pops))]
        f += [f"f{p}_{s}" for p, pop in enumerate(self.pops) for s in range(len(pop.prog.state))]
        f += [f"fr{r}_{s}" for r, rule in enumerate(self.rules) for s in range(len(rule.state_scopes))]
        f += [f"fd{d}_0" for d, dn in enumerate(self.dense) if dn.delay]
        return f + ["cp", "nf"]

    def _finals(self) -> list[str]:
        f = [f"f{p}_{s}" for p, pop in enumerate(self.pops) for s in range(len(pop.prog.state))]
        f += [f"fr{r}_{s}" for r, rule in enumerate(self.rules) for s in range(len(rule.state_scopes))]
        return f + [f"fd{d}_0" for d, dn in enumerate(self.dense) if dn.delay]

    def _fields_bwdr(self) -> list[str]:
        """The reversed backward's pointers: the backward's, with the saved small frames ``nf`` and the final
        states in place of ``cp``."""
        f = self._fields_bwd()
        k = f.index("cp")
        return f[:k] + ["nf"] + self._finals() + f[k + 1:]

    def _fields_bwd(self) -> list[str]:
        f = self._inputs() + [f"out{p}" for p in range(len(self.pops))] + [f"itot{p}" for p in range(len(self.pops))]
        f += ["cp"] + [f"gout{p}" for p in range(len(self.pops))]
        f += [f"gf{p}_{s}" for p, pop in enumerate(self.pops) for s in range(len(pop.prog.state))]
        f += [f"gfr{r}_{s}" for r, rule in enumerate(self.rules) for s in range(len(rule.state_scopes))]
        f += [f"gfd{d}_0" for d, dn in enumerate(self.dense) if dn.delay]
        f += [f"giext{p}" for p in range(len(self.pops))] + [f"gwin{w}" for w in range(len(self.widths))]
        f += [f"gq{p}_{q}" for p, pop in enumerate(self.pops) for q in range(len(pop.params))]
        f += [f"grp{r}_{q}" for r, rule in enumerate(self.rules) for q in range(len(rule.params))]
        f += [f"gs{p}_{s}" for p, pop in enumerate(self.pops) for s in range(len(pop.prog.state))]
        f += [f"gsr{r}_{s}" for r, rule in enumerate(self.rules) for s in range(len(rule.state_scopes))]
        f += [f"gsd{d}_0" for d, dn in enumerate(self.dense) if dn.delay]
        return f

    # -- one step forward ---------------------------------------------------------------------------
    def _pop_record(self, p: int, forward: bool) -> dict[str, Any]:
        """Population p's part of the step for ``templates/group_pop.c.j2``: sizes, the projections into it from
        the group and where their values are, the neuron step's lines."""
        pop = self.pops[p]
        prog = pop.prog
        pr = CPrinter(_names(prog, pop.info["params"]))
        plastic = []
        for r, rule in enumerate(self.rules):
            if rule.pop == p:
                last = len(rule.state_scopes) - 1
                plastic.append({"name": rule.name, "r": r, "P": rule.P, "Q": rule.Q, "w0": rule.src_pop is not None,
                                "pre": self._pre(rule, forward), "entry": self.eidx[("r", r, last)],
                                "off": self.off[("r", r, last)], "pre_bar": self._pre_bar(r)})
        dense = []
        for d, dn in enumerate(self.dense):  # s . W of a projection from a population of the group
            if dn.target == p and not dn.plastic:
                dense.append({"name": dn.name, "d": d, "delay": dn.delay, "M": self.pops[dn.source].N,
                              "src": f"EI{self.eidx[('d', d, 0)]}" if dn.delay else f"t->Y{dn.source}",
                              "dst": f"bar[{self.off[('d', d, 0)]} + i] =" if dn.delay else f"t->YB{dn.source}[i] +="})
        return {"p": p, "N": pop.N, "row": f"(k * c->B + b) * {pop.N}", "pr": pr, "plastic": plastic, "dense": dense,
                "start": [prog.start[v] for v in prog.state], "final": [pr.sym(prog.final[v]) for v in prog.state],
                "params": [(q, j, size == 1) for j, (q, size) in enumerate(pop.params)],
                "entries": [self.eidx[("p", p, s)] for s in range(len(prog.state))],
                "offsets": [self.off[("p", p, s)] for s in range(len(prog.state))],
                "step": native_source.neuron_step_lines(prog, pop.info, pr), "out": pr.sym(prog.out)}

    def _pop_forward(self, p: int) -> list[str]:
        return str(_GROUP_POP().forward(self._pop_record(p, True))).split("\n")

    def _rule_forward(self, r: int) -> list[str]:
        rule = self.rules[r]
        n_start = len(rule.state_scopes)

        def state_ref(io: str, k: int) -> str:  # EI<e> / EO<e>: the entry's row before / after the step
            return f"{io}{self.eidx[('r', r, k)]}[{RULE_ROW[rule.state_scopes[k]]}]"

        def load(k: int, x: str, sc: Any) -> str:
            return self._rule_input(r, k, x, lambda k: state_ref("EI", k))

        nest = native_source.rule_forward_nest(rule.prog, rule.inputs, rule.scopes, rule.finals, load,
                                        lambda k, f, sc: state_ref("EO", k))
        if nest is None:
            raise KeyError(rule.name)
        lines, jvals = nest
        assert len(rule.finals) == n_start
        L = _rule_block(r, rule, "f", jvals, [], lines, [])
        self.arrays_f[r] = jvals
        return L

    def _rule_input(self, r: int, k: int, x: str, state_ref: Any) -> str:
        """C expression of the rule's input ``x`` (position ``k``) at row b, step k."""
        rule = self.rules[r]
        n_start = len(rule.state_scopes)
        if k < n_start:
            return state_ref(k)
        if x == "W0":
            return f"c->rp{r}_0[i * Q + j]"
        if x == "s_pre":
            if rule.src_delay is not None:  # the source's output of the step before, in the delay entry
                return f"EI{self.eidx[('d', rule.src_delay, 0)]}[i]"
            if rule.src_pop is not None:
                return f"t->Y{rule.src_pop}[i]"
            return f"c->win{rule.src}[(k * c->B + b) * {self.widths[rule.src]} + i]"
        if x == "s_post":
            return f"t->Y{rule.pop}[j]"
        if x == "t":
            return "tnow"
        if x in rule.mods:
            w, lo, index = rule.mods[x]
            return f"c->win{w}[(k * c->B + b) * {self.widths[w]} + {lo} + {RULE_ROW[index]}]"
        q = next(q for q, (nm, _) in enumerate(rule.params) if nm == x)
        return f"c->rp{r}_{q}[{_param_index(rule.params[q][1])}]"

    # -- one step backward --------------------------------------------------------------------------
    def _rule_backward(self, r: int) -> list[str]:
        rule = self.rules[r]
        n_start = len(rule.state_scopes)
        start_of = {x: k for k, x in enumerate(rule.inputs[:n_start])}
        final_of = {x: k for k, x in enumerate(rule.finals)}

        def frame(base: str, k: int) -> str:
            return f"{base}[{self.off[('r', r, k)]} + {RULE_ROW[rule.state_scopes[k]]}]"

        def load(x: str, sc: Any) -> str:
            if x in start_of:
                return frame("before", start_of[x])
            if x in final_of and x not in rule.inputs:  # a saved output: the state after the step
                return frame("after", final_of[x])
            return self._spikes_at_k(r, x) or self._rule_input(r, rule.inputs.index(x), x, lambda k: frame("before", k))

        def seed(x: str, sc: Any) -> str:
            return frame("bar", final_of[x])

        def store(x: str, sc: Any, v: str) -> str:
            if x in start_of:
                return f"{frame('bar', start_of[x])} = {v};"
            if x == "s_pre":
                return f"{self._pre_bar(r)}[i] += {v};"
            if x == "s_post":
                return f"t->YB{rule.pop}[j] += {v};"
            if x in rule.mods:
                w, lo, index = rule.mods[x]
                return f"c->gwin{w}[(k * c->B + b) * {self.widths[w]} + {lo} + {RULE_ROW[index]}] += {v};"
            raise KeyError(x)

        nest = native_source.rule_backward_nest(rule.prog, rule.inputs, rule.scopes, rule.saved_outputs, rule.recompute,
                                         rule.adjoint, rule.seeds, rule.grads, load, seed, store)
        if nest is None:
            raise KeyError(rule.name)
        lines, arrays, pbars = nest
        self.arrays_b[r] = arrays
        self.pbars[r] = [(buf, var, _param_size(next(sc for nm, sc in rule.params if nm == var), rule.P, rule.Q),
                          next(q for q, (nm, _) in enumerate(rule.params) if nm == var)) for buf, var, _ in pbars]
        tail = []
        # a start whose bar is neither computed nor its final's: zero (the frame still holds the final's)
        for k, x in enumerate(rule.inputs[:n_start]):
            if x not in rule.grads and x not in rule.passthrough:
                size = _size(rule.state_scopes[k], rule.P, rule.Q)
                tail.append(f"for (int64_t q = 0; q < {size}; q++) bar[{self.off[('r', r, k)]} + q] = 0;")
        return _rule_block(r, rule, "b", arrays, [buf for buf, *_ in self.pbars[r]], lines, tail)

    def _rule_inverse(self, r: int) -> list[str]:
        """The rule's step run backwards (``rule.inverse``): its synapse states before step k into ``before``
        from ``after`` and the small frame of step k (already in ``before``)."""
        rule = self.rules[r]
        inv = rule.inverse
        n_start = len(rule.state_scopes)
        start_of = {x: k for k, x in enumerate(rule.inputs[:n_start])}
        final_of = {x: k for k, x in enumerate(rule.finals)}

        def frame(base: str, k: int) -> str:
            return f"{base}[{self.off[('r', r, k)]} + {RULE_ROW[rule.state_scopes[k]]}]"

        def load(k: int, x: str, sc: Any) -> str:
            if x in final_of and x not in rule.inputs:  # an inverted state after the step
                return frame("after", final_of[x])
            if x in inv.unchanged:  # a synapse state the step leaves alone: as after it
                return frame("after", start_of[x])
            if x in start_of:  # a start that is not per synapse: the saved small frame
                return frame("before", start_of[x])
            return self._spikes_at_k(r, x) or self._rule_input(r, rule.inputs.index(x), x, lambda k: frame("before", k))

        scopes = {x: rule.scopes[x] for x in inv.inputs if x in rule.scopes}
        scopes.update({f: "bij" for f in inv.finals})
        prog = type("InverseProgram", (), {"forward": inv.forward})
        nest = native_source.rule_forward_nest(prog, inv.inputs, scopes, inv.targets, load,
                                        lambda k, f, sc: frame("before", start_of[inv.starts[k]]))
        if nest is None:
            raise KeyError(rule.name)
        lines, jvals = nest
        self.arrays_i[r] = jvals
        tail = []
        for x in inv.unchanged:  # a synapse state the step does not write
            off = self.off[("r", r, start_of[x])]
            tail.append(f"memcpy(before + {off}, after + {off}, sizeof(REAL_T) * {rule.P * rule.Q});")
        return _rule_block(r, rule, "i", jvals, [], lines, tail)

    def _pop_backward(self, p: int) -> list[str]:
        x = self._pop_record(p, False)
        prog, pr = self.pops[p].prog, x["pr"]
        plan = prog.adjoint_plan
        seed_code = {"g_out[k]": f"t->YB{p}[n]", **{f"b_{v}": f"b_{v}" for v in x["start"]}}
        x["adjoint"], new_b = native_source.neuron_adjoint_lines(
            prog, plan, x["start"], pr, seed_code, lambda code: f"IB[n] = {code}; c->giext{p}[{x['row']} + n] = IB[n];")
        # learnable parameters: their bars, summed per thread
        x["param_bars"] = [(j, size == 1, f"{c_}_bar{'' if d_ is None else ' * ' + d_}")
                           for j, (q, size) in enumerate(self.pops[p].params) for c_, d_, _ in plan.param_terms.get(q, [])]
        x["new_bars"] = ["nb_" + v if v in new_b else "(REAL_T)0" for v in x["start"]]
        text = str(_GROUP_POP().backward(x))
        return text.replace("SURRK_SFX(", f"surrp{p}_SFX(kind, ").split("\n")

    # -- the translation unit -----------------------------------------------------------------------
    def source(self) -> str:
        """The translation unit (``templates/group.c.j2``): the step printers below fill its record."""
        self.arrays_f: dict[int, list[str]] = {}
        self.arrays_b: dict[int, list[str]] = {}
        self.arrays_i: dict[int, list[str]] = {}
        self.pbars: dict[int, list[tuple[str, str, int, int]]] = {}
        # the step printers first: they register the per-thread arrays and parameter bars the structs declare
        rules_fwd = [ln for r in range(len(self.rules)) for ln in self._rule_forward(r)]
        pops_fwd = [ln for p in range(len(self.pops)) for ln in self._pop_forward(p)]
        delays_fwd = [f"    for (int64_t i = 0; i < {self.pops[dn.source].N}; i++) EO{self.eidx[('d', d, 0)]}[i] = t->Y{dn.source}[i];"
                      for d, dn in enumerate(self.dense) if dn.delay]  # the delay state: this step's output, for the next
        bwd_head = [f"    for (int64_t n = 0; n < {pop.N}; n++) t->YB{p}[n] = c->gout{p} ? c->gout{p}[(k * c->B + b) * {pop.N} + n] : 0;"
                    for p, pop in enumerate(self.pops)]
        for d, dn in enumerate(self.dense):  # a delay state's final bar: its source's output at this step
            if dn.delay:  # (a plastic one's bar before the step is then summed from zero by its rule and current)
                off = self.off[("d", d, 0)]
                zero = f" bar[{off} + i] = 0;" if dn.plastic else ""
                bwd_head.append(f"    for (int64_t i = 0; i < {self.pops[dn.source].N}; i++) {{ t->YB{dn.source}[i] += bar[{off} + i];{zero} }}")
        bwd_head += [f"    for (int64_t i = 0; i < {rule.P}; i++) t->SPB{r}[i] = 0;" for r, rule in enumerate(self.rules)]
        rules_bwd = [ln for r in reversed(range(len(self.rules))) for ln in self._rule_backward(r)]
        pops_bwd = [ln for p in reversed(range(len(self.pops))) for ln in self._pop_backward(p)]
        bwd_tail = [f"    for (int64_t i = 0; i < {rule.P}; i++) c->gwin{rule.src}[(k * c->B + b) * {self.widths[rule.src]} + i] += t->SPB{r}[i];"
                    for r, rule in enumerate(self.rules) if rule.src_pop is None]
        rules_inv: list[str] = []
        if self.reversible:  # (a rule's inverse the printer cannot print: no reversed backward, the rest stands)
            try:
                rules_inv = [ln for r in range(len(self.rules)) for ln in self._rule_inverse(r)]
            except KeyError:
                self.reversible = False
        entries = [{"e": self.eidx[key], "off": off, "size": self._entry_size(key), "kind": key[0], "i": key[1], "s": key[2]}
                   for key, off in self.off.items()]
        small, n = [], 0
        for key, off in self.small:
            small.append({"e": self.eidx[key], "off": off, "size": self._entry_size(key), "n": n})
            n += self._entry_size(key)
        param_bars = [(f"c.gq{p}_{j}", f"t.LP{p}_{j}", size) for p, pop in enumerate(self.pops)
                      for j, (_, size) in enumerate(pop.params)]
        param_bars += [(f"c.grp{r}_{q}", f"t.r{r}_{buf}", size) for r in range(len(self.rules))
                       for buf, _, size, q in self.pbars.get(r, [])]
        g = {"name": self.name, "helpers": native_source._HELPERS, "pops": self.pops, "frame": self.frame,
             "entries": len(self.off), "entries_list": entries, "small": small, "small_size": self.small_size,
             "reversible": self.reversible, "scratch": self._scratch(),
             "fields": list(dict.fromkeys(self._fields_fwd() + self._fields_bwd() + self._fields_bwdr())),
             "fields_fwd": self._fields_fwd(), "fields_bwd": self._fields_bwd(), "fields_bwdr": self._fields_bwdr(),
             "rules_fwd": rules_fwd, "pops_fwd": pops_fwd, "delays_fwd": delays_fwd, "bwd_head": bwd_head,
             "rules_bwd": rules_bwd, "pops_bwd": pops_bwd, "bwd_tail": bwd_tail, "rules_inv": rules_inv,
             "param_bars": param_bars}
        return render(native_source.TEMPLATES, "group.c.j2", g=g)

    def _scratch(self) -> list[tuple[str, int]]:
        """Per-thread arrays: (field, element count)."""
        out = []
        for p, pop in enumerate(self.pops):
            out += [(f"I{p}", pop.N), (f"Y{p}", pop.N), (f"YB{p}", pop.N), (f"IB{p}", pop.N)]
            out += [(f"LP{p}_{j}", size) for j, (_, size) in enumerate(pop.params)]
        for r, rule in enumerate(self.rules):
            out.append((f"SPB{r}", rule.P))
            out += [(f"r{r}f_{v}", rule.Q) for v in self.arrays_f.get(r, [])]
            out += [(f"r{r}b_{v}", rule.Q) for v in self.arrays_b.get(r, [])]
            out += [(f"r{r}i_{v}", rule.Q) for v in self.arrays_i.get(r, [])]
            out += [(f"r{r}_{buf}", size) for buf, _, size, _ in self.pbars.get(r, [])]
        return out

    def _entry_size(self, key: tuple[str, int, int]) -> int:
        kind, i, s = key
        if kind == "p":
            return self.pops[i].N
        if kind == "d":
            return self.pops[self.dense[i].source].N
        return _size(self.rules[i].state_scopes[s], self.rules[i].P, self.rules[i].Q)

    def _spikes_at_k(self, r: int, x: str) -> str | None:
        """Walking backwards: rule r's ``s_post`` or in-group ``s_pre`` at step k (the populations' outputs the
        forward saved, or the delay entry of the frame before the step); None for any other input."""
        rule = self.rules[r]
        if x == "s_post":
            return f"c->out{rule.pop}[(k * c->B + b) * {self.pops[rule.pop].N} + j]"
        if x == "s_pre" and rule.src_delay is not None:
            return f"before[{self.off[('d', rule.src_delay, 0)]} + i]"
        if x == "s_pre" and rule.src_pop is not None:
            return f"c->out{rule.src_pop}[(k * c->B + b) * {self.pops[rule.src_pop].N} + i]"
        return None

    def _pre_bar(self, r: int) -> str:
        """Where the bars of rule r's presynaptic values go: a window's (summed per step), the in-group source's
        output bar, or its delay entry's (the state before the step)."""
        rule = self.rules[r]
        if rule.src_delay is not None:
            return f"(bar + {self.off[('d', rule.src_delay, 0)]})"
        return f"t->SPB{r}" if rule.src_pop is None else f"t->YB{rule.src_pop}"

    def _pre(self, rule: GroupRule, forward: bool) -> str:
        """Pointer to the presynaptic values of ``rule`` at row b, step k: a window, or a group population's
        output (this step's in the forward, the saved one in the backward)."""
        if rule.src_delay is not None:  # the delay entry: the source's output of the step before
            return f"EI{self.eidx[('d', rule.src_delay, 0)]}" if forward else f"before + {self.off[('d', rule.src_delay, 0)]}"
        if rule.src_pop is None:
            return f"c->win{rule.src} + (k * c->B + b) * {self.widths[rule.src]}"
        if forward:
            return f"t->Y{rule.src_pop}"
        return f"c->out{rule.src_pop} + (k * c->B + b) * {self.pops[rule.src_pop].N}"
