"""Expressions as integer NumPy for the fixed-point backend (``FixedPrinter``: formats inferred bottom-up,
shifts, rounding, saturation, tables for expressions in t), as plain float64 (``FloatPrinter``, the float
reference) and as Python ``math`` (``MathPrinter``, compile-time constants)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from snnspec import lowered
from snnspec.backends.fixed.formats import Fmt, Profile, int_bits
from snnspec.codegen import Printer
from snnspec.errors import SpecError
from snnspec.expr.evaluate import evaluate
from snnspec.expr.nodes import Binary, Call, Compare, Logic, Node, Num, Sym, Unary

RESERVED = {"np", "rt", "math", "self", "P", "X", "st", "ST", "T", "k", "t", "tc", "rng", "tag", "I", "s", "arg",
            "TAB", "mode"}
MAX_MAG = 62  # an int64 intermediate keeps |x| < 2**62
QAT_MAG = 53  # the QAT target computes in float64, exact for integers below 2**53


def mangle(name: str) -> str:
    return lowered.mangle(name, RESERVED)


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
