"""Context checks of neuron models, rules and schedules (NESTML's "cocos"), producing resolved definitions.

Every equation is parsed, every symbol resolved in its scope, every assignment checked: only state (and,
in rules, ``W``) can be assigned, and the right-hand side must fit the target's scope:

    projection  ⊑  pre, post  ⊑  synapse          (pre ⊔ post = synapse)

so ``x_pre = ... E_plus`` (a per-synapse value into a per-neuron trace) is a shape error.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from snnspec.errors import Collector, Path, SpecError, did_you_mean, suggest
from snnspec.expr.diff import rename
from snnspec.expr.evaluate import evaluate
from snnspec.expr.integrate import integrate
from snnspec.expr.nodes import Binary, Compare, Equation, Node, Num, Sym
from snnspec.expr.parse import ExprError, parse_equation, parse_expr
from snnspec.spec import scopes
from snnspec.spec.loader import Located, Spec, library_hint
from snnspec.spec.models import Init, NeuronModel, Rule

# ------------------------------------------------------------------------------ resolved definitions
SCOPE_WORDS = scopes.WORDS
RULE_BUILTINS = {"s_pre": "pre", "s_post": "post", "W": "synapse", "W0": "synapse", "t": "projection"}


@dataclass(frozen=True)
class InitDef:
    """A distribution with constant arguments: ``scale * draw``."""

    dist: str
    args: dict[str, float]
    scale: float = 1.0

    def to_dict(self) -> dict[str, Any]:
        return {"dist": self.dist, **self.args, "scale": self.scale}


@dataclass
class ParamDef:
    """A parameter with either a constant ``value`` or an ``init`` distribution; ``scope`` sets its shape."""

    name: str
    scope: str
    value: float | None = None
    init: InitDef | None = None
    learnable: bool = False

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"scope": self.scope, "learnable": self.learnable}
        if self.init is not None:
            d["init"] = self.init.to_dict()
        else:
            d["value"] = self.value
        return d


@dataclass
class VarDef:
    """A state variable: per neuron, or per pre/post neuron, synapse or projection in a rule."""

    name: str
    scope: str
    init: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"scope": self.scope, "init": self.init}


@dataclass
class SpikeDef:
    """s = H(threshold_arg) with threshold_arg = lhs - rhs of the condition; reset of ``variable``."""

    condition: Node
    threshold_arg: Node
    variable: str
    reset: str  # subtract | to_value | none
    value: Node
    surrogate: str
    slope: float
    strict: bool = False  # '>' rather than '>='
    detach_reset: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {
            "condition": str(self.condition),
            "variable": self.variable,
            "reset": self.reset,
            "value": str(self.value),
            "surrogate": {"function": self.surrogate, "slope": self.slope},
            "detach_reset": self.detach_reset,
        }


@dataclass
class NeuronDef:
    """A checked neuron model: update equations in order, then spike and reset."""

    name: str
    doc: str
    params: dict[str, ParamDef]
    state: dict[str, VarDef]
    input: str
    update: list[Equation]
    spike: SpikeDef | None
    output: str  # "spike" for spiking models, else a state variable

    @property
    def spiking(self) -> bool:
        return self.spike is not None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "params": {k: p.to_dict() for k, p in self.params.items()},
            "state": {k: v.to_dict() for k, v in self.state.items()},
            "input": self.input,
            "update": [e.text for e in self.update],
            "spike": self.spike.to_dict() if self.spike else None,
            "output": self.output,
        }


@dataclass
class RuleEquation:
    eq: Equation
    scope: str  # the target's scope

    def to_dict(self) -> dict[str, Any]:
        return {"equation": self.eq.text, "scope": self.scope}


@dataclass
class RuleDef:
    """A checked (flattened) plasticity rule."""

    name: str
    doc: str
    params: dict[str, ParamDef]
    state: dict[str, VarDef]
    modulators: dict[str, str]  # name -> index scope
    schedules: dict[str, Node]  # name -> expression in t
    update: list[RuleEquation]
    writes_weight: bool = field(default=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "params": {k: p.to_dict() for k, p in self.params.items()},
            "state": {k: v.to_dict() for k, v in self.state.items()},
            "modulators": dict(self.modulators),
            "schedules": {k: str(v) for k, v in self.schedules.items()},
            "update": [e.to_dict() for e in self.update],
            "writes_weight": self.writes_weight,
        }


# ----------------------------------------------------------------------------------------- helpers
def _expr(loc: Located[Any], sub: Path, text: str) -> Node:
    try:
        return parse_expr(text)
    except ExprError as exc:
        raise loc.error(sub, exc.message, col_offset=exc.col) from None


def _equation(loc: Located[Any], sub: Path, text: str) -> Equation:
    try:
        return parse_equation(text)
    except ExprError as exc:
        raise loc.error(sub, exc.message, col_offset=exc.col) from None


def constant(loc: Located[Any], sub: Path, value: float | str, env: Mapping[str, float]) -> float:
    """A number, or a constant expression over ``env``, as a float."""
    if isinstance(value, (int, float)):
        return float(value)
    node = _expr(loc, sub, value)
    for s in node.symbols():
        if s.name not in env:
            hint = did_you_mean(s.name, env)
            raise loc.error(sub, f"unknown symbol '{s.name}' in a constant expression{hint}", col_offset=s.col)
    try:
        return evaluate(node, env)
    except ExprError as exc:
        raise loc.error(sub, exc.message, col_offset=exc.col) from None


def init_def(loc: Located[Any], sub: Path, init: Init, env: Mapping[str, float]) -> InitDef:
    args = {}
    for k in ("value", "low", "high", "mean", "std", "gain"):
        v = getattr(init, k)
        if v is not None:
            args[k] = constant(loc, sub + (k,), v, env)
    scale = constant(loc, sub + ("scale",), init.scale, env)
    if init.dist == "uniform" and args["low"] > args["high"]:
        raise loc.error(sub + ("low",), f"low ({args['low']:g}) is greater than high ({args['high']:g})")
    if init.dist == "normal" and args["std"] < 0:
        raise loc.error(sub + ("std",), f"std must be >= 0, got {args['std']:g}")
    return InitDef(init.dist, args, scale)


def _param(loc: Located[Any], sub: Path, name: str, p: Any, env: dict[str, float]) -> ParamDef:
    if p.value is not None and p.init is not None:
        raise loc.error(sub, f"parameter '{name}' has both 'value' and 'init'; give one")
    if p.value is None and p.init is None:
        raise loc.error(sub, f"parameter '{name}' needs a 'value' or an 'init' distribution")
    if p.init is not None:
        return ParamDef(name, p.scope, init=init_def(loc, sub + ("init",), p.init, env), learnable=p.learnable)
    value = constant(loc, sub + ("value",), p.value, env)
    if p.scope in ("population", "projection"):
        env[name] = value  # later parameters may use it
    return ParamDef(name, p.scope, value=value, learnable=p.learnable)


#: names a constant may not take, and why
RESERVED = {"dt": "the time step, set by 'network.dt'", "t": "the step counter",
            **{n: "a variable of every rule" for n in RULE_BUILTINS if n != "t"}}


#: the constants a definition checked on its own sees
DEFAULT_CONSTANTS = {"dt": 1.0}


def resolve_constants(spec: Spec) -> dict[str, float]:
    """``dt`` (the network's time step, default 1.0 ms), then every ``constants:`` entry in file order (included
    files first), each a number or an expression over ``dt`` and the constants before it."""
    net = spec.root.network
    dt_loc: Located[Any] = Located("dt", None, spec.src, ("network", "dt"))
    dt = constant(dt_loc, (), net.dt if net is not None else 1.0, {})
    if not dt > 0:
        raise dt_loc.error((), f"dt must be > 0 (the time step in ms), got {dt:g}")
    env: dict[str, float] = {"dt": dt}
    for name, loc in spec.constants.items():
        if name in RESERVED:
            raise loc.error((), f"'{name}' is a built-in symbol ({RESERVED[name]}); pick another name for the constant", key=True)
        env[name] = constant(loc, (), loc.value, env)
    return env


def inline(node: Node, consts: Mapping[str, float], local: Mapping[str, Any]) -> Node:
    """``node`` with every constant that no local name shadows replaced by its value."""
    mapping: dict[str, Node | str] = {
        s.name: Num(s.col, consts[s.name]) for s in node.symbols() if s.name in consts and s.name not in local
    }
    return rename(node, mapping) if mapping else node


def _integrate(loc: Located[Any], sub: Path, eq: Equation, method: str) -> Equation:
    """An ODE ``dx/dt = f`` as its one-step update by ``method``; other equations unchanged."""
    try:
        return integrate(eq, method)
    except ExprError as exc:
        raise loc.error(sub, exc.message, col_offset=exc.col) from None


def _unknown(loc: Located[Any], sub: Path, sym: Sym, known: Mapping[str, Any], context: str) -> SpecError:
    hint = suggest(sym.name, known)
    return loc.error(sub, f"unknown symbol '{sym.name}' in {context}{hint}", col_offset=sym.col)


# ----------------------------------------------------------------------------------------- neurons
def check_neuron(loc: Located[NeuronModel], rule_names: Mapping[str, str], consts: Mapping[str, float] | None = None) -> NeuronDef:
    """Check one neuron model. ``rule_names`` maps synapse-side symbols to their rule, for clearer errors;
    ``consts`` are the spec's constants (``dt`` included), which the model's own names shadow."""
    m = loc.value
    consts = consts if consts is not None else DEFAULT_CONSTANTS
    env: dict[str, float] = dict(consts)
    params = {n: _param(loc, ("parameters", n), n, p, env) for n, p in m.parameters.items()}
    if not m.state:
        raise loc.error((), "a neuron model needs at least one state variable (e.g. 'state: {v: 0.0}')")
    state: dict[str, VarDef] = {}
    for n, s in m.state.items():
        if n in params:
            raise loc.error(("state", n), f"'{n}' is both a parameter and a state variable", key=True)
        state[n] = VarDef(n, "neuron", constant(loc, ("state", n, "init"), s.init, env))
    if m.input in params or m.input in state:
        raise loc.error(("input",), f"the input name '{m.input}' collides with a parameter or state variable")
    symbols: dict[str, str] = {**{n: "parameter" for n in params}, **{n: "state" for n in state}, m.input: "input", "t": "counter"}

    def resolve(sub: Path, node: Node, what: str) -> Node:
        for s in node.symbols():
            if s.name in symbols or s.name in consts:
                continue
            if s.name in RULE_BUILTINS or s.name in rule_names:
                owner = f" (a variable of rule '{rule_names[s.name]}')" if s.name in rule_names else ""
                raise loc.error(
                    sub,
                    f"synapse variable '{s.name}'{owner} cannot be used in a neuron equation; a neuron model sees "
                    f"its parameters, state, its input '{m.input}' and t",
                    col_offset=s.col,
                )
            raise _unknown(loc, sub, s, {**symbols, **consts}, what)
        return inline(node, consts, symbols)

    update: list[Equation] = []
    for i, text in enumerate(m.update):
        eq = _equation(loc, ("update", i), text)
        kind = symbols.get(eq.target)
        if kind != "state":
            why = {
                "parameter": f"cannot assign to parameter '{eq.target}' (parameters are constant during a run; declare it under 'state' to make it change)",
                "input": f"cannot assign to the input '{eq.target}'",
                "counter": "cannot assign to the step counter 't'",
            }.get(kind or "", f"'{eq.target}' is not a state variable of '{loc.name}'{did_you_mean(eq.target, state)}")
            raise loc.error(("update", i), why, col_offset=eq.target_col)
        eq = _integrate(loc, ("update", i), eq, m.method)
        expr = resolve(("update", i), eq.expr, f"neuron model '{loc.name}'")
        update.append(Equation(eq.target, expr, eq.text, eq.target_col))

    spike = None
    if m.spike is not None:
        sub = ("spike", "condition")
        cond = _expr(loc, sub, m.spike.condition)
        if not isinstance(cond, Compare) or cond.op not in (">=", ">", "<=", "<"):
            raise loc.error(sub, "the spike condition must be a comparison such as 'v >= v_th'")
        cond = resolve(sub, cond, f"the spike condition of '{loc.name}'")
        assert isinstance(cond, Compare)
        arg: Node = Binary(cond.col, "-", cond.left, cond.right) if cond.op in (">=", ">") else Binary(cond.col, "-", cond.right, cond.left)
        variable = m.spike.variable
        if variable is None:
            side = cond.left if cond.op in (">=", ">") else cond.right
            if not (isinstance(side, Sym) and side.name in state):
                raise loc.error(("spike",), "name the variable to reset ('variable: v'): the condition does not start with a state variable")
            variable = side.name
        elif variable not in state:
            raise loc.error(("spike", "variable"), f"'{variable}' is not a state variable{did_you_mean(variable, state)}")
        if m.spike.value is not None:
            value = _expr(loc, ("spike", "value"), str(m.spike.value)) if isinstance(m.spike.value, str) else None
            if value is None:
                value = Num(0, float(m.spike.value))
            value = resolve(("spike", "value"), value, f"the reset value of '{loc.name}'")
        elif m.spike.reset == "subtract":
            value = cond.right if cond.op in (">=", ">") else cond.left
        else:
            value = Num(0, 0.0)
        spike = SpikeDef(cond, arg, variable, m.spike.reset, value, m.spike.surrogate.function, m.spike.surrogate.slope,
                         strict=cond.op in (">", "<"), detach_reset=m.spike.detach_reset)
        output = "spike"
        if m.output is not None and m.output != "spike":
            raise loc.error(("output",), "a spiking model emits its spikes; 'output' applies to non-spiking models")
    else:
        output = m.output or next(iter(state))
        if output not in state:
            raise loc.error(("output",), f"'{output}' is not a state variable{did_you_mean(output, state)}")
    return NeuronDef(loc.name, m.doc, params, state, m.input, update, spike, output)


# ------------------------------------------------------------------------------------------- rules
join, fits = scopes.join, scopes.fits


def flatten_rule(spec: Spec, name: str, stack: tuple[str, ...] = ()) -> tuple[dict[str, tuple[Located[Rule], Path, Any]], list[tuple[Located[Rule], int, str]]]:
    """Merge ``extends`` depth-first: entries by name (later wins), updates concatenated in order."""
    loc = spec.rules[name]
    entries: dict[str, tuple[Located[Rule], Path, Any]] = {}
    updates: list[tuple[Located[Rule], int, str]] = []
    for i, base in enumerate(loc.value.extends):
        if base in stack + (name,):
            raise loc.error(("extends", i), f"rule '{name}' extends itself through {' -> '.join(stack + (name, base))}")
        if base not in spec.rules:
            raise loc.error(("extends", i), f"unknown rule '{base}'{library_hint('rules', base, spec) or suggest(base, spec.rules)}")
        e, u = flatten_rule(spec, base, stack + (name,))
        entries.update(e)
        updates.extend(u)
    r = loc.value
    for section in ("parameters", "state", "modulators", "schedules"):
        for n, v in getattr(r, section).items():
            prev = entries.get(n)
            if prev is not None and prev[1][0] != section:
                raise loc.error((section, n), f"'{n}' is a {prev[1][0][:-1]} of rule '{prev[0].name}' and cannot become a {section[:-1]} here", key=True)
            entries[n] = (loc, (section, n), v)
    updates.extend((loc, i, text) for i, text in enumerate(r.update))
    return entries, updates


def flatten_events(spec: Spec, name: str, stack: tuple[str, ...] = ()) -> list[tuple[Located[Rule], str, int, str]]:
    """The ``on_pre`` then ``on_post`` statements of a rule and the rules it extends (bases first)."""
    loc = spec.rules[name]
    out: dict[str, list[tuple[Located[Rule], str, int, str]]] = {"on_pre": [], "on_post": []}
    for base in loc.value.extends:
        if base in spec.rules and base not in stack + (name,):
            for item in flatten_events(spec, base, stack + (name,)):
                out[item[1]].append(item)
    for section in ("on_pre", "on_post"):
        out[section].extend((loc, section, i, text) for i, text in enumerate(getattr(loc.value, section)))
    return out["on_pre"] + out["on_post"]


#: which spike gates an event block, and the target scopes it may change
EVENTS = {"on_pre": ("s_pre", ("pre", "synapse")), "on_post": ("s_post", ("post", "synapse"))}


def gate(eq: Equation, spike: str) -> Equation:
    """``x = f`` run only where ``spike`` is 1: ``x = x + spike * (f - x)``; ``x += d`` is ``x + spike * d``."""
    x, f, s = Sym(eq.target_col, eq.target), eq.expr, Sym(eq.target_col, spike)
    if isinstance(f, Binary) and f.op in ("+", "-") and f.left == x:
        expr: Node = Binary(f.col, f.op, x, Binary(f.col, "*", s, f.right))
    else:
        expr = Binary(f.col, "+", x, Binary(f.col, "*", s, Binary(f.col, "-", f, x)))
    return Equation(eq.target, expr, eq.text, eq.target_col)


def check_rule(spec: Spec, name: str, consts: Mapping[str, float] | None = None) -> RuleDef:
    loc = spec.rules[name]
    consts = consts if consts is not None else DEFAULT_CONSTANTS
    entries, updates = flatten_rule(spec, name)
    env: dict[str, float] = dict(consts)
    params: dict[str, ParamDef] = {}
    state: dict[str, VarDef] = {}
    modulators: dict[str, str] = {}
    schedules: dict[str, Node] = {}
    scopes: dict[str, str] = dict(RULE_BUILTINS)
    kinds: dict[str, str] = {"s_pre": "spike input", "s_post": "spike input", "W": "weight", "W0": "initial weight",
                             "t": "counter"}
    for n, (owner, sub, v) in entries.items():
        if n in RULE_BUILTINS:
            raise owner.error(sub, f"'{n}' is a built-in symbol of every rule (s_pre, s_post, W, W0, t); pick another name", key=True)
        section = sub[0]
        if section == "parameters":
            params[n] = _param(owner, sub, n, v, env)
            scopes[n], kinds[n] = v.scope, "parameter"
        elif section == "state":
            state[n] = VarDef(n, v.scope, constant(owner, sub + ("init",), v.init, env))
            scopes[n], kinds[n] = v.scope, "state"
        elif section == "modulators":
            modulators[n] = v.index
            scopes[n], kinds[n] = v.index, "modulator"
    for n, (owner, sub, v) in entries.items():
        if sub[0] != "schedules":
            continue
        if v.use is not None:
            if v.use not in spec.schedules:
                hint = library_hint("schedules", v.use, spec) or did_you_mean(v.use, spec.schedules)
                raise owner.error(sub + ("use",), f"unknown schedule '{v.use}'{hint}")
            sched = spec.schedules[v.use]
            node = _schedule_expr(sched, consts)
        else:
            node = _expr(owner, sub + ("expr",), str(v.expr))
            for s in node.symbols():
                if s.name == "t" or (kinds.get(s.name) == "parameter" and scopes[s.name] == "projection"):
                    continue
                if s.name in consts and s.name not in scopes:
                    continue
                raise owner.error(sub + ("expr",), f"a schedule may use t, constants and per-projection parameters only, not '{s.name}'", col_offset=s.col)
            node = inline(node, consts, scopes)
        schedules[n] = node
        scopes[n], kinds[n] = "projection", "schedule"

    eqs: list[RuleEquation] = []
    writes_weight = False
    blocks = [(owner, "update", i, text) for owner, i, text in updates] + flatten_events(spec, name)
    for owner, section, i, text in blocks:
        sub = (section, i)
        eq = _equation(owner, sub, text)
        kind = kinds.get(eq.target)
        if kind not in ("state", "weight"):
            why = {
                "parameter": f"cannot assign to parameter '{eq.target}' (parameters are constant during a run; declare it under 'state' to make it change)",
                "spike input": f"cannot assign to the spike input '{eq.target}'",
                "modulator": f"cannot assign to the modulator '{eq.target}' (modulators come from routes)",
                "schedule": f"cannot assign to the schedule '{eq.target}'",
                "counter": "cannot assign to the step counter 't'",
                "initial weight": "cannot assign to 'W0', the weight a plastic synapse starts each episode from (assign to 'W')",
            }.get(kind or "", f"'{eq.target}' is not a state variable of rule '{name}'{did_you_mean(eq.target, state)}")
            raise owner.error(sub, why, col_offset=eq.target_col)
        if section in EVENTS:
            spike, allowed = EVENTS[section]
            if eq.ode:
                raise owner.error(sub, f"a differential equation belongs in 'update' (it runs every step), not in '{section}'", col_offset=eq.target_col)
            if scopes[eq.target] not in allowed:
                raise owner.error(
                    sub,
                    f"'{eq.target}' is {SCOPE_WORDS[scopes[eq.target]]}, but '{section}' runs per "
                    f"{'pre' if section == 'on_pre' else 'post'}synaptic spike; change it in "
                    f"'{'on_post' if section == 'on_pre' else 'on_pre'}' or 'update'",
                    col_offset=eq.target_col,
                )
            eq = gate(eq, spike)
        eq = _integrate(owner, sub, eq, owner.value.method)
        rhs_scope = "projection"
        widest: Sym | None = None
        for s in eq.expr.symbols():
            if s.name not in scopes:
                if s.name in consts:
                    continue  # a constant: one value for everything
                raise _unknown(owner, sub, s, {**scopes, **consts}, f"rule '{name}'")
            new = join(rhs_scope, scopes[s.name])
            if new != rhs_scope:
                widest = s
            rhs_scope = new
        target_scope = scopes[eq.target]
        if not fits(rhs_scope, target_scope):
            assert widest is not None
            raise owner.error(
                sub,
                f"shape mismatch: '{eq.target}' is {SCOPE_WORDS[target_scope]} but the right-hand side is "
                f"{SCOPE_WORDS[rhs_scope]} (because of '{widest.name}')",
                col_offset=widest.col,
            )
        writes_weight |= eq.target == "W"
        eqs.append(RuleEquation(Equation(eq.target, inline(eq.expr, consts, scopes), eq.text, eq.target_col), target_scope))
    return RuleDef(name, loc.value.doc, params, state, modulators, schedules, eqs, writes_weight)


@dataclass
class Checked:
    """Every neuron model and rule of a spec, checked."""

    spec: Spec
    neurons: dict[str, NeuronDef]
    rules: dict[str, RuleDef]
    constants: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CONSTANTS))  # dt and the spec's constants


def _schedule_expr(loc: Located[Any], consts: Mapping[str, float]) -> Node:
    """A named schedule's expression, a function of t (and of constants, inlined)."""
    node = _expr(loc, ("expr",), str(loc.value.expr))
    for s in node.symbols():
        if s.name != "t" and s.name not in consts:
            hint = did_you_mean(s.name, ["t", *consts])
            raise loc.error(("expr",), f"a schedule is a function of t (and constants) only; unknown symbol '{s.name}'{hint}", col_offset=s.col)
    return inline(node, consts, {"t": None})


def check_spec(spec: Spec) -> Checked:
    """Check all definitions reachable from the spec (library files included)."""
    consts = resolve_constants(spec)
    errors = Collector()  # every definition is checked; all their errors are reported together
    rules: dict[str, RuleDef] = {}
    for n in spec.rules:
        with errors.item():
            rules[n] = check_rule(spec, n, consts)
    rule_vars = {v: r.name for r in rules.values() for v, d in r.state.items() if d.scope == "synapse"}
    neurons: dict[str, NeuronDef] = {}
    for n, loc in spec.neurons.items():
        with errors.item():
            neurons[n] = check_neuron(loc, rule_vars, consts)
    for loc in spec.schedules.values():
        with errors.item():
            _schedule_expr(loc, consts)
    errors.raise_if_any()
    return Checked(spec, neurons, rules, consts)
