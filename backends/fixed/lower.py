"""Lower the graph IR to the fixed-point NumPy backend: integer programs, rendered to one readable module.

Every value of a step is an ``int64`` NumPy array ``x`` standing for ``x / 2**frac``. Each SSA value of
the programs of :mod:`snnspec.codegen` gets a format, inferred bottom-up (:class:`FixedPrinter`):
variables have their declared format (the spec's ``quantization`` profile), constants a mantissa of the
profile's constant bits with their own exponent, products keep the finer of their operands' (or the
target's) fractional bits after an arithmetic shift with the declared rounding, sums align their operands
by exact left shifts. Every assignment to a variable is rescaled to its format and then saturated,
wrapped or checked (counted per variable). Expressions in ``t`` alone (schedules such as η(t)) become
quantised tables over t = 1..t_max. The exact rules are in ``docs/fixed-backend.md``.

``mode="float"`` prints the same programs as plain float64 NumPy (the float reference of the benchmark
and of the float-vs-fixed tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from snnspec import lowered
from snnspec.backends.fixed.records import FixedNeuron, FixedRule
from snnspec.codegen import Printer, neuron_program, render, rule_program
from snnspec.errors import SpecError  # noqa: F401  (raised through SourceFile.error)
from snnspec.expr.evaluate import evaluate
from snnspec.expr.nodes import Binary, Call, Compare, Logic, Node, Num, Sym, Unary
from snnspec.ir.build import IR
from snnspec.ir.nodes import PopulationNode, ProjectionEdge
from snnspec.spec import scopes
from snnspec.spec.quant import CLASSES, resolve_profile

TEMPLATES = Path(__file__).parent / "templates"
RESERVED = {"np", "rt", "math", "self", "P", "X", "st", "ST", "T", "k", "t", "tc", "rng", "tag", "I", "s", "arg",
            "TAB", "mode"}
MAX_MAG = 62  # an int64 intermediate keeps |x| < 2**62
QAT_MAG = 53  # the QAT target computes in float64, exact for integers below 2**53


def mangle(name: str) -> str:
    return lowered.mangle(name, RESERVED)


# ----------------------------------------------------------------------------------------- formats
@dataclass(frozen=True)
class Fmt:
    """A resolved variable format: ``bits`` (with the sign bit when ``signed``), ``frac``, overflow policy."""

    bits: int
    frac: int
    signed: bool
    overflow: str
    cls: str

    @property
    def lo(self) -> int:
        return -(1 << (self.bits - 1)) if self.signed else 0

    @property
    def hi(self) -> int:
        return (1 << (self.bits - 1)) - 1 if self.signed else (1 << self.bits) - 1

    @property
    def mag(self) -> int:
        return self.bits - 1 if self.signed else self.bits

    def to_dict(self) -> dict[str, Any]:
        return {"class": self.cls, "bits": self.bits, "frac": self.frac, "signed": self.signed,
                "overflow": self.overflow, "lo": self.lo, "hi": self.hi}


def int_bits(bound: float) -> int:
    """Integer bits e with bound < 2**e (0 for a zero bound)."""
    if bound <= 0 or not math.isfinite(bound):
        return 0
    return math.floor(math.log2(bound)) + 1


def init_bound(init: Any, fan_in: int = 1) -> float:
    """The largest magnitude an init can draw (normal: |mean| + 4 std; beyond that saturates)."""
    a, s = init.args, abs(float(init.scale))
    if init.dist == "constant":
        return abs(a["value"]) * s
    if init.dist == "uniform":
        return max(abs(a["low"]), abs(a["high"])) * s
    if init.dist == "normal":
        return (abs(a["mean"]) + 4 * abs(a["std"])) * s
    return float(a.get("gain", 1.0)) / math.sqrt(max(fan_in, 1)) * s


class Profile:
    """The resolved profile of a network and the format of each of its variables."""

    def __init__(self, ir: IR) -> None:
        self.data, self.src, self.where = resolve_profile(ir.spec)
        self.rounding: str = self.data["rounding"]
        self.overflow: str = self.data["overflow"]
        self.seed: int = self.data["seed"]
        self.t_max: int = self.data["t_max"]
        self.const_bits: int = self.data["constant"].bits
        self.used: dict[str, Fmt] = {}
        self.float_constants = "exact"
        self.array = "numpy"  # the target of the generated module: numpy, or torch (int64 tensors, same integers)

    def fmt(self, key: str, cls: str, bound: float | None = None, register: bool = True) -> Fmt:
        f = self.data["variables"].get(key) or self.data[cls]
        frac = f.frac
        if frac is None:
            frac = (f.bits - 1 if f.signed else f.bits) - int_bits(bound if bound is not None else 1.0)
        out = Fmt(f.bits, frac, f.signed, f.overflow or self.overflow, cls)
        if register:
            self.used[key] = out
        return out

    def check_variables(self) -> None:
        for key in self.data["variables"]:
            if key not in self.used:
                from snnspec.errors import did_you_mean

                raise self.src.error(self.where + ("variables", key), f"unknown variable '{key}' in the quantisation "
                                     f"profile{did_you_mean(key, self.used)}", key=True)


# ---------------------------------------------------------------------------------------- printing
@dataclass
class Val:
    """An int64 expression standing for code / 2**frac, with |code| < 2**mag."""

    code: str
    frac: int
    mag: int
    scope: tuple = ()  # which axes it varies along: (batch, neuron) or (batch, pre, post); () for a number
    temp: bool = False  # code names a fresh int64 array this expression owns (it may be updated in place)
    # the QAT target only (float64 holding integers, exact below 2**53): ``lsh`` = (code, j) when this value is
    # code << j; ``hi`` = (sign, code, j, rest: Val) when it is sign * (code << j) + rest, so that a later right
    # shift by k <= j is computed exactly as sign * (code << (j - k)) + (rest >> k) without forming the wide sum;
    # ``clip`` = (x, lo, hi) when it is clip(x, lo, hi) of such an x with literal bounds (a monotone rounding
    # commutes with the clip: clip(x, lo, hi) >> k = clip(x >> k, lo >> k, hi >> k))
    lsh: tuple | None = None
    hi: tuple | None = None
    clip: tuple | None = None

    @property
    def literal(self) -> int | None:
        try:
            return int(self.code.strip("()"))
        except ValueError:
            return None


def _join(a: tuple, b: tuple) -> tuple:
    if not a or not b:
        return a or b
    return tuple(x or y for x, y in zip(a, b))


def _only_t(n: Node) -> bool:
    syms = {s.name for s in n.symbols()}
    return syms == {"t"} and not isinstance(n, Sym)


def _needs_table(n: Node) -> bool:
    """An expression in t that integer arithmetic cannot compute exactly (a call, a division, a power)."""
    if isinstance(n, Call):
        return True
    if isinstance(n, Binary) and n.op in ("/", "**", "%"):
        return True
    return any(_needs_table(c) for c in n.children())


class FixedPrinter(Printer):
    """Expressions as int64 NumPy over fixed-point values (see the module docstring)."""

    def __init__(self, env: dict[str, Val], profile: Profile, where: str, tables: list[dict[str, Any]]) -> None:
        self.env = env
        self.p = profile
        self.where = where  # for messages: "neuron model m, equation ..."
        self.tables = tables
        self.sites = 0
        self.stmts: list[str] = []
        self.ns = "xp" if getattr(profile, "array", "numpy") in ("torch", "qat") else "np"
        self.qat = getattr(profile, "array", "numpy") == "qat"

    # -- the array target: ``numpy`` (``np.`` calls) or ``torch`` (``xp.``: the numpy-like namespace of
    # runtime_torch over int64 tensors); the integer program is the same, only these spellings differ
    ns = "np"  # set from the profile's ``array`` in __init__

    def ints(self, code: str) -> str:
        """A boolean array as int64 0/1."""
        if self.qat:
            return f"({code}).double()"
        return f"({code}).long()" if self.ns == "xp" else f"({code}).astype(np.int64)"

    def flush(self) -> list[str]:
        out, self.stmts = self.stmts, []
        return out

    # -- helpers ------------------------------------------------------------------------------
    located: Any = None  # the Located definition of the model or rule being printed, for errors

    def fail(self, message: str) -> SpecError:
        if self.located is not None:
            return self.located.error(("update",), f"{message} (the fixed-point backend)", key=True)
        return self.p.src.error(self.p.where, f"{self.where}: {message} (the fixed-point backend)", key=True)

    def const(self, c: float) -> Val:
        """c as a mantissa of the profile's constant bits with its own exponent (trailing zeros dropped)."""
        if c == 0:
            return Val("0", 0, 0)
        f = self.p.const_bits - int_bits(abs(c))
        m = math.floor(abs(c) * 2.0**f + 0.5)
        while m and m % 2 == 0 and f > 0:
            m //= 2
            f -= 1
        m = -m if c < 0 else m
        return Val(str(m) if m >= 0 else f"({m})", f, abs(m).bit_length())

    def at(self, c: float, frac: int) -> Val:
        """c as an integer literal at ``frac`` fractional bits (nearest)."""
        m = math.floor(c * 2.0**frac + 0.5)
        return Val(str(m) if m >= 0 else f"({m})", frac, abs(m).bit_length())

    # -- straight-line code: in functions (``inplace``) every array operation gets a temporary, and an
    # operation on a temporary of the result's shape updates it in place (no allocation, half the passes)
    inplace = False

    def emit(self, code: str, frac: int, mag: int, scope: tuple, temp: bool = True) -> Val:
        if not self.inplace or not scope:
            return Val(f"({code})", frac, mag, scope)
        name = f"_t{self.ntemp}"
        self.ntemp += 1
        self.stmts.append(f"{name} = {code}")
        return Val(name, frac, mag, scope, temp)

    def update(self, v: Val, stmt: str, frac: int, mag: int) -> Val:
        self.stmts.append(stmt)
        return Val(v.code, frac, mag, v.scope, True)

    def op(self, op: str, a: Val, b: Val, frac: int, mag: int) -> Val:
        """``a op b`` for op in + - *, in place on a temporary operand of the result's shape."""
        scope = _join(a.scope, b.scope)
        if self.inplace and scope:
            if a.temp and a.scope == scope:
                return self.update(a, f"{a.code} {op}= {b.code}", frac, mag)
            if b.temp and b.scope == scope:
                stmt = f"{b.code} {op}= {a.code}" if op in "+*" else f"{self.ns}.subtract({a.code}, {b.code}, out={b.code})"
                return self.update(b, stmt, frac, mag)
        return self.emit(f"{a.code} {op} {b.code}", frac, mag, scope)

    def shift(self, v: Val, k: int) -> Val:
        """v >> k with the profile's rounding (k < 0: an exact left shift)."""
        if k == 0:
            return v
        lit = v.literal
        if k < 0:
            if lit is not None:
                return Val(str(lit << -k), v.frac - k, v.mag - k)
            if self.inplace and v.temp:
                return self.update(v, f"{v.code} <<= {-k}", v.frac - k, v.mag - k)
            if self.qat:  # float64 holding integers: an exact multiplication (checked below 2**53 by val)
                out = self.emit(f"{v.code} * {1 << -k}", v.frac - k, v.mag - k, v.scope)
                out.lsh = (v.code, -k)
                return out
            return self.emit(f"{v.code} << {-k}", v.frac - k, v.mag - k, v.scope)
        if v.mag == 0:
            return Val("0", v.frac - k, 0)
        mode = self.p.rounding
        frac, mag = v.frac - k, max(v.mag - k + (mode != "floor"), 1)
        if self.qat and v.lsh is not None and v.lsh[1] >= k:  # (c·2^j + h) >> k = c·2^(j-k), as h < 2^k (any rounding)
            if mode == "stochastic":
                self.sites += 1  # the site numbering stays the NumPy target's
            base, j = v.lsh
            out = Val(base if j == k else f"({base} * {1 << (j - k)})", frac, v.mag - k, v.scope)
            if j > k:
                out.lsh = (base, j - k)
            return out
        if self.qat and v.clip is not None and v.clip[0].hi[2] >= k:
            x, lo, hi = v.clip
            xs = self.shift(x, k)
            g = (lambda c: c >> k) if mode == "floor" else (lambda c: (c + (1 << (k - 1))) >> k)
            out = Val(f"{self.ns}.clip({xs.code}, {g(lo.literal)}, {g(hi.literal)})", frac, mag, v.scope)
            return out
        if self.qat and v.hi is not None and v.hi[2] >= k:  # floor((c·2^j + r + h) / 2^k) = c·2^(j-k) + floor((r + h) / 2^k)
            sign, base, j, rest = v.hi
            low = self.shift(self.narrow(rest), k)
            high = base if j == k else f"{base} * {1 << (j - k)}"
            out = Val(f"({low.code} {'+' if sign > 0 else '-'} {high})", frac, mag, v.scope)
            if j > k:
                out.hi = (sign, base, j - k, low)
            return out
        if mode == "stochastic":
            self.sites += 1
            fn = "sround" if v.scope and v.scope[0] else "sround_shared"  # no batch axis: the same draw for every sample
            return self.emit(f"rt.{fn}({v.code}, {k}, {self.site_base + self.sites}, rng)", frac, mag, v.scope)
        if self.inplace and v.scope:
            if not v.temp:
                v = self.emit(f"{v.code} + {1 << (k - 1)}" if mode == "nearest" else f"{v.code} >> {k}", frac, mag, v.scope)
                if mode == "floor":
                    return v
            elif mode == "nearest":
                self.stmts.append(f"{v.code} += {1 << (k - 1)}")
            return self.update(v, f"{v.code} >>= {k}", frac, mag)
        if self.qat:  # floor(x / 2**k) forward, straight-through backward (runtime_qat.shr)
            code = f"rt.shr({v.code}, {k})" if mode == "floor" else f"rt.shr({v.code} + {1 << (k - 1)}, {k})"
            return Val(code, frac, mag, v.scope)
        code = f"({v.code} >> {k})" if mode == "floor" else f"(({v.code} + {1 << (k - 1)}) >> {k})"
        return Val(code, frac, mag, v.scope)

    def narrow(self, v: Val) -> Val:
        """QAT: v, checked below 2**53 at run time where its bound passes (see runtime_qat.exact)."""
        return v if v.mag <= QAT_MAG else Val(f"rt.exact({v.code})", v.frac, v.mag, v.scope)

    site_base = 0
    prefix = "net"
    ntemp = 0
    t_scope: tuple = ()

    def rescale(self, v: Val, frac: int) -> Val:
        return self.shift(v, v.frac - frac)

    def align(self, a: Val, b: Val) -> tuple[Val, Val]:
        """Both at the finer fractional count (exact left shifts), or as fine as int64 allows."""
        f = max(a.frac, b.frac)
        need = max(a.mag + f - a.frac, b.mag + f - b.frac) + 1
        if need > MAX_MAG:
            f -= need - MAX_MAG
        return self.rescale(a, f), self.rescale(b, f)

    # -- typed evaluation -------------------------------------------------------------------
    def val(self, n: Node, hint: int) -> Val:
        v = self._val(n, hint)
        if self.qat and v.mag > QAT_MAG:  # the static bound passes float64's exact integers: checked at run time
            if v.literal is not None:
                raise self.fail(f"a constant needs {v.mag} bits; the QAT target (float64 holding integers) is exact "
                                f"below 2**{QAT_MAG}")
            return Val(f"rt.exact({v.code})", v.frac, v.mag, v.scope, hi=v.hi, clip=v.clip)
        return v

    def _val(self, n: Node, hint: int) -> Val:
        if isinstance(n, Num):
            return self.at(n.value, hint)
        if isinstance(n, Sym):
            if n.name not in self.env:
                raise self.fail(f"symbol '{n.name}' has no fixed-point format")
            return self.env[n.name]
        if _only_t(n) and _needs_table(n):
            return self.table(n)
        if isinstance(n, Unary):
            if n.op == "+":
                return self.val(n.operand, hint)
            v = self.val(n.operand, hint)
            if n.op == "-":
                if self.inplace and v.temp:
                    return self.update(v, f"{self.ns}.negative({v.code}, out={v.code})", v.frac, v.mag)
                return self.emit(f"-{v.code}", v.frac, v.mag, v.scope)
            return self.emit(self.ints(f"{v.code} == 0"), 0, 1, v.scope)
        if isinstance(n, Binary):
            if n.op in "+-":
                return self.sum(n.op, n.left, n.right, hint)
            if n.op == "*":
                return self.product(n.left, n.right, hint)
            if n.op == "/" and isinstance(n.right, Num) and n.right.value != 0:
                return self.product(n.left, Num(0, 1.0 / n.right.value), hint)
            if n.op == "**" and isinstance(n.right, Num) and float(n.right.value).is_integer() and 1 <= n.right.value <= 8:
                out = n.left
                for _ in range(int(n.right.value) - 1):
                    out = Binary(0, "*", out, n.left)
                return self.val(out, hint)
            raise self.fail(f"'{n.op}' needs a constant right operand in fixed point (or an expression in t alone)")
        if isinstance(n, Compare):
            a, b = self.pair(n.left, n.right, hint)
            return self.emit(self.ints(f"{a.code} {n.op} {b.code}"), 0, 1, _join(a.scope, b.scope))
        if isinstance(n, Logic):
            a, b = self.val(n.left, hint), self.val(n.right, hint)
            op = "&" if n.op == "and" else "|"
            return self.emit(self.ints(f"({a.code} != 0) {op} ({b.code} != 0)"), 0, 1, _join(a.scope, b.scope))
        if isinstance(n, Call):
            return self.call_val(n, hint)
        raise TypeError(n)  # pragma: no cover

    def pair(self, x: Node, y: Node, hint: int) -> tuple[Val, Val]:
        """Two operands at one fractional count (a number takes the other's)."""
        if isinstance(x, Num) and not isinstance(y, Num):
            b = self.val(y, hint)
            return self.at(x.value, b.frac), b
        if isinstance(y, Num) and not isinstance(x, Num):
            a = self.val(x, hint)
            return a, self.at(y.value, a.frac)
        return self.align(self.val(x, hint), self.val(y, hint))

    def sum(self, op: str, x: Node, y: Node, hint: int) -> Val:
        a, b = self.pair(x, y, hint)
        excess = max(a.mag, b.mag) + 1 - MAX_MAG
        if excess > 0:  # both one step coarser, so that the sum fits
            a, b = self.shift(a, excess + 1), self.shift(b, excess + 1)
        out = self.op(op, a, b, a.frac, max(a.mag, b.mag) + 1)
        if self.qat and out.mag > QAT_MAG:  # remember the exact left shift (see Val.hi)
            # the other operand is used as it is: narrow(), checked at run time where its bound passes 2**53
            neg = lambda v: v if op == "+" else Val(f"(-{v.code})", v.frac, v.mag, v.scope)  # noqa: E731
            if a.hi is not None and b.hi is None:  # (s·c·2^j + r) ± b = s·c·2^j + (r ± b)
                r = a.hi[3]
                out.hi = a.hi[:3] + (Val(f"({self.narrow(r).code} {op} {self.narrow(b).code})", r.frac,
                                         max(r.mag, b.mag) + 1, out.scope),)
            elif b.hi is not None and a.hi is None:  # a ± (s·c·2^j + r) = ±s·c·2^j + (a ± r)
                r = b.hi[3]
                out.hi = ((b.hi[0] if op == "+" else -b.hi[0]),) + b.hi[1:3] + (
                    Val(f"({self.narrow(a).code} {op} {self.narrow(r).code})", r.frac, max(r.mag, a.mag) + 1, out.scope),)
            elif a.lsh is not None and b.hi is None:
                out.hi = (1, a.lsh[0], a.lsh[1], self.narrow(neg(b)))
            elif b.lsh is not None and a.hi is None:
                out.hi = (1 if op == "+" else -1, b.lsh[0], b.lsh[1], self.narrow(a))
        return out

    def product(self, x: Node, y: Node, hint: int) -> Val:
        """An exact int64 product (fractional counts add); when the magnitude bound would pass 2**62, the
        finer operand is first shifted right (rounded) just enough."""
        a = self.const(x.value) if isinstance(x, Num) else self.val(x, hint)
        b = self.const(y.value) if isinstance(y, Num) else self.val(y, hint)
        excess = a.mag + b.mag - MAX_MAG
        if excess > 0:
            if a.frac >= b.frac:
                a = self.shift(a, excess + 1)
            else:
                b = self.shift(b, excess + 1)
        if a.mag <= 1 and a.frac == 0 and a.literal is None:
            a, b = b, a
        if b.mag <= 1 and b.frac == 0 and a.literal is None and b.literal is None:  # a spike or a boolean
            return self.op("*", a, b, a.frac, a.mag)
        return self.op("*", a, b, a.frac + b.frac, a.mag + b.mag)

    def call_val(self, n: Call, hint: int) -> Val:
        fn = n.fn
        if fn == "abs":
            v = self.val(n.args[0], hint)
            return self.emit(f"{self.ns}.abs({v.code})", v.frac, v.mag, v.scope)
        if fn == "sign":
            v = self.val(n.args[0], hint)
            return self.emit(f"{self.ns}.sign({v.code})", 0, 1, v.scope)
        if fn in ("min", "max"):
            a, b = self.pair(n.args[0], n.args[1], hint)
            return self.emit(f"{self.ns}.{'minimum' if fn == 'min' else 'maximum'}({a.code}, {b.code})", a.frac, max(a.mag, b.mag),
                             _join(a.scope, b.scope))
        if fn == "clip":
            x = self.val(n.args[0], hint)
            lo, hi = (self.at(a.value, x.frac) if isinstance(a, Num) else self.rescale(self.val(a, hint), x.frac)
                      for a in n.args[1:])
            out = self.emit(f"{self.ns}.clip({x.code}, {lo.code}, {hi.code})", x.frac, max(x.mag, lo.mag, hi.mag),
                            _join(x.scope, _join(lo.scope, hi.scope)))
            if (self.qat and x.hi is not None and lo.literal is not None and hi.literal is not None
                    and self.p.rounding != "stochastic"):
                out.clip = (x, lo, hi)
            return out
        if fn == "where":
            c = self.val(n.args[0], hint)
            a, b = self.pair(n.args[1], n.args[2], hint)
            return self.emit(f"{self.ns}.where({c.code} != 0, {a.code}, {b.code})", a.frac, max(a.mag, b.mag),
                             _join(c.scope, _join(a.scope, b.scope)))
        raise self.fail(f"'{fn}' of a variable has no fixed-point form (only expressions in t alone are tabulated)")

    def table(self, n: Node) -> Val:
        """A quantised table of ``n`` over t = 1..t_max (index t, held at t_max beyond)."""
        fmt_ = self.p.data["schedule"]
        values = [evaluate(n, {"t": float(t)}) for t in range(1, self.p.t_max + 1)]
        bound = max(abs(v) for v in values)
        frac = fmt_.frac if fmt_.frac is not None else (fmt_.bits - 1 if fmt_.signed else fmt_.bits) - int_bits(bound)
        name = f"TAB_{self.prefix}_{len(self.tables)}"
        self.tables.append({"name": name, "frac": frac, "code": MathPrinter()(n), "text": str(n),
                            "bits": fmt_.bits, "signed": fmt_.signed})
        return Val(f"{name}[tc]", frac, fmt_.bits - 1 if fmt_.signed else fmt_.bits, self.t_scope)

    def assign(self, n: Node, fmt: Fmt, key: str) -> str:
        """Code of ``n`` rescaled to ``fmt`` and fitted to its range (saturate / wrap / error, counted)."""
        v = self.rescale(self.val(n, fmt.frac), fmt.frac)
        return f'rt.fit({v.code}, {fmt.lo}, {fmt.hi}, "{fmt.overflow}", {key}, ST)'


class MathPrinter(Printer):
    """An expression in t as Python ``math`` (tables are built with the functions constant folding uses)."""

    _FN = {"exp": "math.exp", "log": "math.log", "sqrt": "math.sqrt", "tanh": "math.tanh", "abs": "abs"}

    def call(self, fn: str, args: list[str], nodes: tuple) -> str:
        if fn in self._FN:
            return f"{self._FN[fn]}({args[0]})"
        if fn == "sigmoid":
            return f"(1.0 / (1.0 + math.exp(-({args[0]}))))"
        if fn == "sign":
            return f"rt.fsign({args[0]})"
        if fn in ("min", "max"):
            return f"{fn}({', '.join(args)})"
        if fn == "clip":
            return f"min(max({args[0]}, {args[1]}), {args[2]})"
        return f"({args[1]} if {args[0]} else {args[2]})"

    def logic(self, op: str, a: str, b: str) -> str:
        return f"({a} {op} {b})"

    def lnot(self, a: str) -> str:
        return f"(not {a})"

    def binary(self, op: str, a: str, b: str) -> str:
        return f"math.fmod({a}, {b})" if op == "%" else f"({a} {op} {b})"


class FloatPrinter(Printer):
    """The float64 NumPy reference of the same programs. With ``const_bits`` every number is printed as
    its fixed-point mantissa times a power of two (the constants the fixed-point code multiplies by)."""

    def __init__(self, const_bits: int | None = None) -> None:
        self.const_bits = const_bits

    def num(self, v: float) -> str:
        if self.const_bits is None or v == 0:
            return repr(float(v))
        f = self.const_bits - int_bits(abs(v))
        return repr(math.copysign(math.floor(abs(v) * 2.0**f + 0.5) * 2.0**-f, v))

    _FN = {"exp": "np.exp", "log": "np.log", "sqrt": "np.sqrt", "tanh": "np.tanh", "abs": "np.abs", "sign": "np.sign"}

    def sym(self, name: str) -> str:
        return name if "__" in name or name in ("I", "t", "s", "arg", "s_pre", "s_post") else mangle(name)

    def call(self, fn: str, args: list[str], nodes: tuple) -> str:
        if fn in self._FN:
            return f"{self._FN[fn]}({args[0]})"
        if fn == "sigmoid":
            return f"(1.0 / (1.0 + np.exp(-({args[0]}))))"
        if fn in ("min", "max"):
            return f"np.{'minimum' if fn == 'min' else 'maximum'}({', '.join(args)})"
        if fn == "clip":
            return f"np.clip({', '.join(args)})"
        return f"np.where({args[0]} != 0, {args[1]}, {args[2]})"

    def compare(self, op: str, a: str, b: str) -> str:
        return f"({a} {op} {b}).astype(np.float64)"

    def logic(self, op: str, a: str, b: str) -> str:
        return f"((({a}) != 0) {'&' if op == 'and' else '|'} (({b}) != 0)).astype(np.float64)"

    def lnot(self, a: str) -> str:
        return f"(({a}) == 0).astype(np.float64)"

    def binary(self, op: str, a: str, b: str) -> str:
        return f"np.fmod({a}, {b})" if op == "%" else f"({a} {op} {b})"


# ----------------------------------------------------------------------------------------- neurons
def constants_of(params: dict[str, Any]) -> dict[str, float]:
    """Parameters fixed at compile time (not learnable, one value per population or projection)."""
    return lowered.constants(params)


def param_bound(p: Any, fan_in: int = 1) -> float:
    return init_bound(p.init, fan_in) if p.init is not None else abs(float(p.value))


def neuron_context(pop: PopulationNode, prof: Profile, mode: str, variant: str, in_fmt: Fmt | None,
                   fmts: dict[str, Fmt], pfmts: dict[str, Fmt], site_base: int = 0, located: Any = None) -> FixedNeuron:
    model = pop.model
    consts = constants_of(pop.params)
    prog = neuron_program(model, with_adjoint=False, constants=consts)
    lines: list[str] = []
    tables: list[dict[str, Any]] = []
    if mode == "float":
        pr = FloatPrinter(prof.const_bits if prof.float_constants == "quantised" else None)
        for a in prog.forward:
            if a.kind == "spike":
                lines.append(f"s = (arg {'>' if model.spike.strict else '>='} 0).astype(np.float64)")
                lines.append("s_det = s")
            else:
                lines.append(f"{a.target} = {pr(a.expr)}")
    else:
        full = (True, True)  # scopes: (batch, neuron)
        env = {prog.start[v]: Val(prog.start[v], fmts[v].frac, fmts[v].mag, full) for v in model.state}
        assert in_fmt is not None
        env["I"] = Val("I", in_fmt.frac, in_fmt.mag, full)
        env["t"] = Val("t", 0, 31, (True, False))
        for p in prog.params:
            env[p] = Val(mangle(p), pfmts[p].frac, pfmts[p].mag, (False, pop.params[p].scope == "neuron"))
        pr = FixedPrinter(env, prof, f"neuron model {model.name}", tables)
        pr.inplace, pr.t_scope = prof.array != "qat", (True, False)  # QAT: expressions (autograd, no in-place)
        pr.located = located
        pr.prefix = variant
        pr.site_base = site_base
        for a in prog.forward:
            if a.kind == "spike":
                if pr.qat:  # the step forward, the spec's surrogate (in real units of arg) backward
                    sg = model.spike
                    lines.append(f"s = rt.spike(arg, {env['arg'].frac}, {bool(sg.strict)}, {sg.surrogate!r}, {float(sg.slope)!r})")
                else:
                    lines.append("s = " + pr.ints(f"arg {'>' if model.spike.strict else '>='} 0"))
                env["s"] = env["s_det"] = Val("s", 0, 1, full)  # no gradients here: the detached spike is the spike
                continue
            base = a.target.split("__")[0]
            if "__" in a.target and base in model.state:
                f = fmts[base]
                code = pr.assign(a.expr, f, "tag + " + repr("." + base))
                lines += pr.flush()
                lines.append(f"{a.target} = {code}")
                env[a.target] = Val(a.target, f.frac, f.mag, full)
            else:  # an intermediate (the spike argument): its natural format
                v = pr.val(a.expr, 0)
                lines += pr.flush()
                lines.append(f"{a.target} = {v.code}")
                env[a.target] = Val(a.target, v.frac, v.mag, v.scope)
    return FixedNeuron(
        name=variant,
        model=model.name,
        doc=model.doc.strip().replace("\n", " "),
        equations=[e.text for e in model.update],
        constants=consts,
        formats={v: f.to_dict() for v, f in fmts.items()},
        start=[prog.start[v] for v in model.state],
        final=[prog.final[v] for v in model.state],
        params=[mangle(p) for p in prog.params],
        out=prog.out,
        lines=lines,
        tables=tables,
    )


def rule_context(e: ProjectionEdge, prof: Profile, mode: str, variant: str, fmts: dict[str, Fmt],
                 pfmts: dict[str, Fmt], wfmt: Fmt | None, spre: Val | None, spost: Val | None,
                 mfmts: dict[str, Fmt], site_base: int, located: Any = None) -> FixedRule:
    rule = e.rule
    assert rule is not None
    consts = constants_of(e.rule_params)
    prog = rule_program(rule, consts)
    lines: list[str] = []
    tables: list[dict[str, Any]] = []
    sites = 0
    if mode == "float":
        pr = FloatPrinter(prof.const_bits if prof.float_constants == "quantised" else None)
        for a in prog.forward:
            lines.append(f"{a.target if '__' in a.target else mangle(a.target)} = {pr(a.expr)}")
    else:
        # scopes: (batch, pre, post)
        sc = {k: scopes.axes(k) for k in scopes.RULE_SCOPES}
        env: dict[str, Val] = {prog.start[v]: Val(prog.start[v], fmts[v].frac, fmts[v].mag, (True, *sc[vd.scope]))
                               for v, vd in rule.state.items()}
        assert wfmt is not None and spre is not None and spost is not None
        env["W0"] = Val("W0", wfmt.frac, wfmt.mag, (False, True, True))
        env["dW__0"] = Val("dW__0", wfmt.frac, wfmt.mag, (True, True, True))
        env["s_pre"] = Val(spre.code, spre.frac, spre.mag, (True, True, False))
        env["s_post"] = Val(spost.code, spost.frac, spost.mag, (True, False, True))
        env["t"] = Val("t", 0, 31, (True, False, False))
        for m, index in rule.modulators.items():
            env[m] = Val(mangle(m), mfmts[m].frac, mfmts[m].mag, (True, *sc[index]))
        for p in rule.params:
            if p not in consts:
                env[p] = Val(mangle(p), pfmts[p].frac, pfmts[p].mag, (False, *sc[e.rule_params[p].scope]))
        pr = FixedPrinter(env, prof, f"rule {rule.name}", tables)
        pr.inplace, pr.t_scope = prof.array != "qat", (True, False, False)
        pr.located = located
        pr.site_base = site_base
        pr.prefix = variant
        for a in prog.forward:
            base = a.target.split("__")[0]
            if "__" in a.target and (base in rule.state or base == "dW" or (base == "W" and a.target != "W__0")):
                f = wfmt if base in ("W", "dW") else fmts[base]
                code = pr.assign(a.expr, f, "tag + " + repr("." + base))
                lines += pr.flush()
                lines.append(f"{a.target} = {code}")
                scope = (True, True, True) if base in ("W", "dW") else (True, *sc[rule.state[base].scope])
                env[a.target] = Val(a.target, f.frac, f.mag, scope)
            else:  # a schedule or another intermediate: its natural format (a table for expressions in t)
                v = pr.val(a.expr, 0)
                lines += pr.flush()
                name = mangle(a.target)
                lines.append(f"{name} = {v.code}")
                env[a.target] = Val(name, v.frac, v.mag, v.scope)
        sites = pr.sites
    return FixedRule(
        name=variant,
        rule=rule.name,
        doc=rule.doc.strip().replace("\n", " "),
        equations=[q.eq.text for q in rule.update],
        schedules={k: str(v) for k, v in rule.schedules.items()},
        constants=consts,
        formats={**{v: f.to_dict() for v, f in fmts.items()}, **({"W": wfmt.to_dict()} if wfmt else {})},
        start=[prog.start[v] for v in rule.state] + [prog.start["W"]],
        final=[prog.final[v] for v in rule.state] + [prog.weight],
        modulators=[mangle(m) for m in rule.modulators],
        params=[mangle(p) for p in rule.params if p not in consts],
        lines=lines,
        tables=tables,
        sites=sites,
    )


# ------------------------------------------------------------------------------------------ network
@dataclass
class _Formats:
    """Every fixed-point format of one network, in the order the profile hands them out: per node the format of
    its per-step output (``out``), per population its states, input current and non-constant parameters, per
    projection its weight (and bias, under ``"<name>.b"``) and, for a rule, its (states, parameters, modulators)."""

    out: dict[str, Fmt]
    pop: dict[str, dict[str, Fmt]]
    pop_params: dict[str, dict[str, Fmt]]
    current: dict[str, Fmt]
    weight: dict[str, Fmt]
    rule: dict[str, tuple[dict[str, Fmt], dict[str, Fmt], dict[str, Fmt]]]
    low: lowered.Lowered

    def tensor(self, t: lowered.Tensor) -> Fmt:
        if t.kind == "weight":
            return self.weight[t.owner]
        if t.kind == "bias":
            return self.weight[t.owner + ".b"]
        return self.pop_params[t.owner][t.param] if t.kind == "neuron" else self.rule[t.owner][1][t.param]

    def state(self, v: lowered.State) -> Fmt:
        if v.kind == "neuron":
            return self.pop[v.owner][v.var]
        if v.kind == "delay":
            return self.out[self.low.projection(v.owner).source]
        if v.kind == "rule":
            return self.rule[v.owner][0][v.var]
        return self.weight[v.owner] if v.kind == "dW" else Fmt(31, 0, True, "wrap", "counter")


def _formats(low: lowered.Lowered, prof: Profile) -> _Formats:
    f = _Formats({}, {}, {}, {}, {}, {}, low)
    for name in list(low.inputs) + list(low.modules):  # a module feeding a projection is quantised like an input
        f.out[name] = prof.fmt(name, "input", register=low.feeds(name))
    for p in low.populations.values():
        cls = "output" if p.role == "readout" else "membrane"
        f.pop[p.name] = {v: prof.fmt(f"{p.name}.{v}", cls) for v in p.model.state}
        f.current[p.name] = prof.fmt(f"{p.name}.{p.model.input}", "current")
        f.pop_params[p.name] = {pname: prof.fmt(f"{p.name}.{pname}", "parameter", param_bound(pd))
                                for pname, pd in p.params.items() if pname not in low.pop_constants[p.name]}
        f.out[p.name] = Fmt(1, 0, False, "saturate", "spike") if p.model.spiking else f.pop[p.name][p.model.output]
    for e in low.projections:
        f.weight[e.name] = prof.fmt(f"{e.name}.W", "plastic_weight" if e.plastic else "weight", init_bound(e.weight, e.pre))
        if e.bias:
            f.weight[e.name + ".b"] = prof.fmt(f"{e.name}.b", "weight", 1.0 / math.sqrt(max(e.pre, 1)))
        if e.rule is not None:
            pf = {pname: prof.fmt(f"{e.name}.{pname}", "parameter", param_bound(pd, e.pre))
                  for pname, pd in e.rule_params.items() if pname not in low.rule_constants[e.name]}
            sf = {v: prof.fmt(f"{e.name}.{v}", "eligibility" if vd.scope == "synapse" else "trace")
                  for v, vd in e.rule.state.items()}
            mf = {m: prof.fmt(f"{e.name}.{m}", "modulator") for m in e.rule.modulators}
            f.rule[e.name] = (sf, pf, mf)
            prof.used[f"{e.name}.dW"] = f.weight[e.name]  # the per-sample deviation of the plastic weights, W = W0 + dW
    return f


def _functions(ir: IR, low: lowered.Lowered, fm: _Formats, prof: Profile, mode: str
               ) -> tuple[dict[tuple, FixedNeuron], dict[str, str], dict[tuple, FixedRule], dict[str, str]]:
    """The generated functions, one per (model or rule, constants, formats), and each owner's variant name."""
    def neuron_key(p: PopulationNode) -> tuple:
        return (p.model.name, tuple(sorted(low.pop_constants[p.name].items())),
                tuple(sorted((k, f) for k, f in fm.pop[p.name].items())), fm.current[p.name],
                tuple(sorted(fm.pop_params[p.name].items())))

    pops = low.populations
    names, pop_variant = lowered.variant_names((p.name, p.model.name, neuron_key(p)) for p in pops.values())
    first = {}
    for p in pops.values():
        first.setdefault(neuron_key(p), p)
    neurons: dict[tuple, FixedNeuron] = {}
    for i, (key, variant) in enumerate(names.items()):
        p = first[key]
        neurons[key] = neuron_context(p, prof, mode, variant, fm.current[p.name], fm.pop[p.name], fm.pop_params[p.name],
                                      site_base=500_000 + 1000 * i, located=ir.spec.neurons.get(p.model.name))

    def rule_key(e: ProjectionEdge) -> tuple:
        sf, pf, mf = fm.rule[e.name]
        return (e.rule.name, tuple(sorted(low.rule_constants[e.name].items())), tuple(sorted(sf.items())),
                tuple(sorted(pf.items())), tuple(sorted(mf.items())), fm.weight[e.name], fm.out[e.source], fm.out[e.target])

    plastic = [e for e in low.projections if e.rule is not None]
    rnames, rule_variant = lowered.variant_names((e.name, e.rule.name, rule_key(e)) for e in plastic)
    rfirst: dict[tuple, ProjectionEdge] = {}
    for e in plastic:
        rfirst.setdefault(rule_key(e), e)
    rules: dict[tuple, FixedRule] = {}
    site_base = 0
    for key, variant in rnames.items():
        e = rfirst[key]
        sf, pf, mf = fm.rule[e.name]
        rules[key] = rule_context(e, prof, mode, variant, sf, pf, fm.weight[e.name], _val_of(fm.out[e.source], "s_pre"),
                                  _val_of(fm.out[e.target], "s_post"), mf, site_base, located=ir.spec.rules.get(e.rule.name))
        site_base += rules[key].sites + 1000
    return neurons, pop_variant, rules, rule_variant


def _quantisation(f: Fmt) -> dict[str, Any]:
    return {"frac": f.frac, "lo": f.lo, "hi": f.hi, "overflow": f.overflow}


class _StepPrinter:
    """The records of the step's tasks, in schedule order (``templates/tasks.py.j2``): inputs and modules
    quantised at the boundary, each population's input current aligned and rescaled to its format, each rule's
    keyword arguments (modulators quantised), delays."""

    def __init__(self, ir: IR, low: lowered.Lowered, fm: _Formats, prof: Profile, fixed: bool, array: str,
                 pop_variant: dict[str, str], rule_variant: dict[str, str]) -> None:
        self.ir, self.low, self.fm, self.prof, self.fixed, self.array = ir, low, fm, prof, fixed, array
        self.xp = "xp" if array in ("torch", "qat") else "np"
        self.pop_variant, self.rule_variant = pop_variant, rule_variant
        self.pr = FixedPrinter({}, prof, "network", [])
        self.pr.site_base = 10**6

    def local(self, node: str) -> str:
        kind = self.ir.node(node).kind
        if kind == "input":
            return f"x_{node}"
        return ("y_" if kind == "population" else "o_") + node

    def quantised(self, node: str) -> str:
        """The per-step integer output of a node (inputs and modules are quantised at the boundary)."""
        kind = self.ir.node(node).kind
        if kind == "population" or not self.fixed:
            return self.local(node)
        return f"q_{node}"

    def input(self, name: str) -> dict[str, Any]:
        low = self.low
        return {"kind": "input", "name": name, "flatten": low.inputs[name].history > 1,
                "quantise": _quantisation(self.fm.out[name]) if self.fixed and low.feeds(name) else None}

    def module(self, name: str) -> dict[str, Any]:
        m, low = self.low.modules[name], self.low
        srcs = [_float_of(s, self.ir, self.fm.out, self.fixed) for s in m.sources]
        arg = srcs[0] if len(srcs) == 1 else f"{self.xp}.concatenate([{', '.join(srcs)}], -1)"
        if m.module == "constant":
            arg = "x_like"
        return {"kind": "module", "name": m.name, "module": m.module, "call": f'self.mods["{m.name}"]({arg})',
                "lazy": m.name not in low.essential,
                "quantise": _quantisation(self.fm.out[m.name]) if self.fixed and low.feeds(m.name) else None}

    def population(self, name: str) -> dict[str, Any]:
        p, fm, prof, xp = self.low.populations[name], self.fm, self.prof, self.xp
        terms: list[Val] = []
        fterms: list[str] = []
        for e in self.low.incoming(p.name):
            src = f'st["{e.name}__delay"]' if e.delay else self.quantised(e.source)
            W = f'(P["{e.name}__W"] + st["{e.name}__dW"])' if e.plastic else f'P["{e.name}__W"]'
            sf = fm.out[e.source]
            mag = sf.mag + fm.weight[e.name].mag + int_bits(e.pre)
            if self.array == "qat" and mag > QAT_MAG:
                raise prof.src.error(prof.where, f"projection {e.name}: partial sums need {mag} bits; the QAT "
                                     f"target (float64 holding integers) is exact below 2**{QAT_MAG}", key=True)
            if self.fixed and mag <= 53 and (prof.data.get("blas", True) or self.array == "qat"):  # partial sums below 2**53: BLAS is exact
                code = f"rt.imatmul({src}, {W})" if e.plastic else f'rt.imatmul({src}, P["{e.name}__W__f64"])'
            else:
                code = f"{xp}.matmul({src}[:, None, :], {W})[:, 0]" if e.plastic else f"({src} @ {W})"
            terms.append(Val(code, sf.frac + fm.weight[e.name].frac, mag, (True, True)))
            fterms.append(code)
            if e.bias:
                bf = fm.weight[e.name + ".b"]
                terms.append(Val(f'P["{e.name}__b"]', bf.frac, bf.mag, (False, True)))
                fterms.append(f'P["{e.name}__b"]')
        if self.fixed:
            cf = fm.current[p.name]
            total = terms[0] if terms else Val("0", cf.frac, 0)
            for tv in terms[1:]:
                a, b = self.pr.align(total, tv)
                total = Val(f"{a.code} + {b.code}", a.frac, max(a.mag, b.mag) + 1, (True, True))
            total = self.pr.rescale(total, cf.frac)
            current = f'rt.fit({total.code}, {cf.lo}, {cf.hi}, "{cf.overflow}", "{p.name}.{p.model.input}", ST)'
        else:
            current = " + ".join(fterms) or "0.0"
        return {"kind": "population", "name": p.name, "model": p.model.name, "size": p.size, "current": current,
                "variant": self.pop_variant[p.name], "state": [f'st["{p.name}__{v}"]' for v in p.model.state],
                "params": [f'P["{p.name}__{q}"]' for q in p.model.params if q in fm.pop_params[p.name]]}

    def plasticity(self, name: str) -> dict[str, Any]:
        e = self.low.projection(name)
        assert e.rule is not None
        pre = f'st["{e.name}__delay"]' if e.delay else self.quantised(e.source)  # delayed: what reached the synapse
        kw = [f"s_pre={pre}[:, :, None]", f"s_post=y_{e.target}[:, None, :]"]
        for m, index in e.rule.modulators.items():
            r = self.low.routes[f"{e.name}.{m}"]
            sl = f"{self.local(r.source)}[:, {r.lo}:{r.hi}]"
            if self.fixed:
                mf = self.fm.rule[e.name][2][m]
                sl = f'rt.quantise({sl}, {mf.frac}, {mf.lo}, {mf.hi}, "{mf.overflow}", "{e.name}.{m}", ST)'
            shaped = {"pre": f"{sl}[:, :, None]", "post": f"{sl}[:, None, :]", "projection": f"{sl}[:, :, None]",
                      "synapse": f"{sl}.reshape(-1, {e.pre}, {e.post})"}[index]
            kw.append(f"{mangle(m)}={shaped}")
        consts = constants_of(e.rule_params)
        kw += [f'{mangle(q)}=P["{e.name}__{q}"]' for q in e.rule.params if q not in consts]
        kw.append(f'W0=P["{e.name}__W"]')
        return {"kind": "plasticity", "name": e.name, "rule": e.rule.name, "variant": self.rule_variant[e.name],
                "state": [f'st["{e.name}__{v}"]' for v in e.rule.state] + [f'st["{e.name}__dW"]'], "kw": kw,
                "masked": e.density < 1.0}

    def output(self, node: str) -> str:
        kind = self.ir.node(node).kind
        if kind in ("module", "input") or not self.fixed:
            return self.local(node)
        return f"rt.dequantise({self.local(node)}, {self.fm.out[node].frac})"


def lower(ir: IR, mode: str = "fixed", constants: str = "exact", array: str = "numpy") -> dict[str, Any]:
    """The template context of the generated module (``mode``: ``fixed`` or ``float``; in float mode
    ``constants="quantised"`` multiplies by the constants the fixed-point code uses)."""
    if mode not in ("fixed", "float"):
        raise ValueError(f"unknown mode {mode!r}")
    if array not in ("numpy", "torch", "qat"):
        raise ValueError(f"unknown array target {array!r}; available: numpy, torch, qat")
    if array in ("torch", "qat") and mode != "fixed":
        raise ValueError("the torch array target emulates the fixed-point program only (mode='fixed')")
    fixed = mode == "fixed"
    prof = Profile(ir)
    prof.float_constants = constants
    prof.array = array
    low = lowered.lower(ir)
    fm = _formats(low, prof)
    tensors = [_tensor(t, fm.tensor(t)) for t in low.tensors if not t.constant]
    state = [{"name": v.name, "shape": v.shape, "init": v.init, "format": fm.state(v).to_dict()} for v in low.state]
    neurons, pop_variant, rules, rule_variant = _functions(ir, low, fm, prof, mode)

    # the step, in schedule order (task records, printed by templates/tasks.py.j2)
    sp = _StepPrinter(ir, low, fm, prof, fixed, array, pop_variant, rule_variant)
    body: list[dict[str, Any]] = [sp.input(name) for name in low.inputs]
    for op in ir.schedule:
        if op["op"] == "module":
            body.append(sp.module(op["name"]))
        elif op["op"] == "population":
            body.append(sp.population(op["name"]))
        elif op["op"] == "plasticity":
            body.append(sp.plasticity(op["projection"]))
    body += [{"kind": "delay", "name": e.name, "source": sp.quantised(e.source)} for e in low.projections if e.delay]
    outputs = {oname: sp.output(o["node"]) for oname, o in ir.graph.graph["outputs"].items()}
    prof.check_variables()
    all_tables = [t for n in neurons.values() for t in n.tables] + [t for r in rules.values() for t in r.tables]
    meta = {
        "name": ir.name,
        "mode": mode,
        "tensors": tensors,
        "masks": low.masks,
        "modules": low.modules_meta(),
        "state": state,
        "inputs": low.inputs_meta(),
        "outputs": low.outputs_meta(),
        "formats": {k: f.to_dict() for k, f in prof.used.items()},
        "rounding": prof.rounding,
        "seed": prof.seed,
        "t_max": prof.t_max,
    }
    return {
        "name": ir.name,
        "mode": mode,
        "fixed": fixed,
        "neurons": list(neurons.values()),
        "rules": list(rules.values()),
        "meta": meta,
        "body": body,
        "outputs": outputs,
        "uses_tables": bool(all_tables),
        "schedule": low.schedule_lines(),
        "files": ir.spec.files,
        "profile": {"rounding": prof.rounding, "seed": prof.seed, "t_max": prof.t_max},
        "array": array,
        "xp": sp.xp,
    }


def _val_of(f: Fmt, code: str) -> Val:
    return Val(code, f.frac, f.mag)


def _float_of(node: str, ir: IR, out_fmt: dict[str, Fmt], fixed: bool) -> str:
    """A node's per-step value as float (modules read floats)."""
    kind = ir.node(node).kind
    if kind == "input":
        return f"x_{node}"
    if kind == "module":
        return f"o_{node}"
    if not fixed:
        return f"y_{node}"
    return f"rt.dequantise(y_{node}, {out_fmt[node].frac})"


def _tensor(t: lowered.Tensor, f: Fmt) -> dict[str, Any]:
    """A lowered tensor with its format, as the generated module's META record."""
    if t.kind == "weight":
        d = {"name": t.name, "shape": t.shape, "init": t.init, "fan_in": t.fan_in, "format": f.to_dict()}
        if t.mask:
            d["mask"] = True
        return d
    if t.kind == "bias":
        return {"name": t.name, "shape": t.shape, "fan_in": t.fan_in, "format": f.to_dict(), "init": t.init}
    assert t.source is not None
    d = {"name": t.name, "shape": t.shape, "fan_in": t.fan_in, "format": f.to_dict()}
    if t.source.init is not None:
        d["init"] = t.source.init.to_dict()
    else:
        d["value"] = t.source.value
    return d


def profile_key(ir: IR) -> str:
    """A hash of the resolved quantisation profile (part of the cache key of generated code)."""
    import hashlib
    import json

    data, _, _ = resolve_profile(ir.spec)
    blob = json.dumps({k: (v.model_dump() if hasattr(v, "model_dump") else
                           {n: f.model_dump() for n, f in v.items()} if isinstance(v, dict) else v)
                       for k, v in data.items()}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def generate(ir: IR, digest: str = "", mode: str = "fixed", constants: str = "exact", profile: str | None = None,
             array: str = "numpy") -> str:
    """The generated module's source text (options as :func:`lower`; ``profile`` is the cache key of
    :func:`profile_key`, read by the cache only)."""
    import pprint

    from snnspec import __version__

    ctx = lower(ir, mode=mode, constants=constants, array=array)
    meta_text = pprint.pformat(ctx.pop("meta"), indent=1, width=110, sort_dicts=False)
    return render(TEMPLATES, "network.py.j2", meta_text=meta_text, version=__version__, digest=digest, **ctx)


__all__ = ["CLASSES", "FixedPrinter", "FloatPrinter", "Fmt", "Profile", "generate", "lower", "profile_key"]
