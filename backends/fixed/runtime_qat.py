"""The differentiable fake-quantised target of the fixed-point backend (quantisation-aware training).

``snnspec.load(spec, backend="fixed", array="qat")`` generates the integer program of :class:`lower.FixedPrinter`
(the same formats, constants, shift amounts and rounding sites as the NumPy target) as expressions over
float64 torch tensors that hold integers. Every operation is exact in the forward pass: products and sums
of integers below 2**53 (the lowering refuses an intermediate or a matrix product whose bound passes
2**53), multiplications by powers of two, and the wrapped rounding and saturation below, so the forward
values are the integers of the NumPy target, bit for bit. The backward pass:

- a right shift ``shr(x, k) = floor(x / 2**k)`` (the rounding add of ``nearest`` is an ordinary add): the
  straight-through estimator, d/dx = 2**-k (the derivative of the real-valued x / 2**k);
- stochastic rounding ``(x + r) >> k``: the same (r is the hash draw of the emulation, no gradient);
- saturation ``fit`` (policy ``saturate``): clipped straight-through, gradient 1 inside [lo, hi] and 0
  outside (``torch.clamp``); ``wrap``: identity (its forward wraps, its gradient ignores the wrap);
  ``error`` raises as in the NumPy target;
- a spike ``s = (arg >= 0)``: the spec's surrogate σ'(arg · 2**-frac) · 2**-frac (the derivative in the
  integer units of arg of the surrogate in real units, the Torch backend's functions);
- comparisons, ``where`` conditions and ``sign``: zero gradient.

Parameters are float ``nn.Parameter``s (the master copy, one per tensor of ``META["tensors"]``, initialised
to the NumPy runtime's draws from the same seed); each step quantises them as the NumPy ``load_tensors``
does, ``floor(w · 2**frac + 1/2)`` fitted to the format, with a straight-through rounding. :meth:`Runtime.to_fixed`
loads them into a NumPy fixed-point model, which then computes the same integers (the same float64
operations quantise the same floats). Host modules (mlp, conv_history, constant) stay the NumPy modules
and get no gradients. CPU, float64.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

import numpy as np
import torch

from snnspec.backends.fixed import runtime as nprt
from snnspec.backends.fixed import runtime_torch as rtt
from snnspec.backends.fixed.runtime import FixedOverflowError  # noqa: F401  (the same error as the NumPy target)

F64, I64 = torch.float64, torch.int64
EXACT = 2.0**53  # float64 holds every integer below this exactly


def _f(x: Any) -> torch.Tensor:
    """x as a float64 tensor (a float64 tensor is returned as it is)."""
    if torch.is_tensor(x):
        return x if x.dtype == F64 else x.to(F64)
    if isinstance(x, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(x)).to(F64)
    return torch.as_tensor(x, dtype=F64)


def _a(x: Any) -> torch.Tensor:
    """An operand of ``xp``: a tensor as it is, a Python int as int64 (so int64 counters stay integer), else float64."""
    if torch.is_tensor(x):
        return x
    if isinstance(x, (bool, int, np.integer)):
        return torch.as_tensor(int(x), dtype=I64)
    return _f(x)


# ------------------------------------------------------------------------------ straight-through ops
class _Shr(torch.autograd.Function):
    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, k: int) -> torch.Tensor:  # type: ignore[override]
        ctx.k = k
        return torch.floor(x * 2.0**-k)  # exact: a power-of-two scaling and a floor of a float64

    @staticmethod
    def backward(ctx: Any, g: torch.Tensor) -> tuple[torch.Tensor, None]:  # type: ignore[override]
        return g * 2.0**-ctx.k, None


def shr(x: Any, k: int) -> torch.Tensor:
    """The arithmetic right shift x >> k on float64 integers: floor(x / 2**k); straight-through backward."""
    return _Shr.apply(_f(x), k)


class _Round(torch.autograd.Function):
    @staticmethod
    def forward(ctx: Any, x: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        return torch.floor(x + 0.5)

    @staticmethod
    def backward(ctx: Any, g: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        return g


class _Replace(torch.autograd.Function):
    """Forward ``y`` (computed without gradient), backward the identity into x (wrap's straight-through)."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        return y

    @staticmethod
    def backward(ctx: Any, g: torch.Tensor) -> tuple[torch.Tensor, None]:  # type: ignore[override]
        return g, None


def surrogate_grad(x: torch.Tensor, kind: str, slope: float) -> torch.Tensor:
    from snnspec.backends.torch.runtime import surrogate_grad as sg

    return sg(x, kind, slope)


class _Spike(torch.autograd.Function):
    @staticmethod
    def forward(ctx: Any, arg: torch.Tensor, frac: int, strict: bool, kind: str, slope: float) -> torch.Tensor:  # type: ignore[override]
        ctx.save_for_backward(arg)
        ctx.frac, ctx.kind, ctx.slope = frac, kind, slope
        return ((arg > 0) if strict else (arg >= 0)).to(F64)

    @staticmethod
    def backward(ctx: Any, g: torch.Tensor) -> tuple[Any, ...]:  # type: ignore[override]
        (arg,) = ctx.saved_tensors
        scale = 2.0**-ctx.frac
        return g * surrogate_grad(arg * scale, ctx.kind, ctx.slope) * scale, None, None, None, None


def spike(arg: Any, frac: int, strict: bool, kind: str, slope: float) -> torch.Tensor:
    """The spike (arg >= 0, or > 0 when strict) of an argument at ``frac`` fractional bits; surrogate backward."""
    return _Spike.apply(_f(arg), frac, strict, kind, slope)


# ------------------------------------------------------------------------------------- arithmetic
def _check_exact(x: torch.Tensor, mn: float, mx: float, key: str) -> None:
    if mn <= -EXACT or mx >= EXACT:
        raise ArithmeticError(f"{key}: a value reached 2**53; the QAT target is exact below (the lowering's bound "
                              "analysis should have refused this program)")


def fit(x: Any, lo: int, hi: int, policy: str, key: str, ST: dict[str, list[int]] | None) -> torch.Tensor:
    """:func:`runtime.fit` on float64 integers: saturate (clipped STE), wrap (identity STE) or raise; the
    range and the count in ``ST[key]`` as in the NumPy target."""
    x = _f(x)
    if x.numel() == 0:
        return x
    mn_t, mx_t = torch.aminmax(x.detach())
    mn, mx = float(mn_t), float(mx_t)
    _check_exact(x, mn, mx, key)
    xd = x.detach()
    if nprt.account(ST, key, int(mn), int(mx), lo, hi, policy, lambda: int(torch.count_nonzero((xd < lo) | (xd > hi)))):
        return x
    if policy == "wrap":
        span = hi - lo + 1
        y = (((x.detach().to(I64) - lo) & (span - 1)) + lo).to(F64)
        return _Replace.apply(x, y)
    return torch.clamp(x, float(lo), float(hi))


def quantise(x: Any, frac: int, lo: int, hi: int, policy: str, key: str, ST: dict[str, list[int]] | None) -> torch.Tensor:
    """floor(x · 2**frac + 1/2) (the NumPy target's float64 operations) with a straight-through rounding, fitted."""
    q = _Round.apply(_f(x) * 2.0**frac)
    q = torch.clamp(q, -(2.0**62), 2.0**62)
    return fit(q, lo, hi, policy, key, ST)


def dequantise(x: Any, frac: int) -> torch.Tensor:
    return _f(x) * 2.0**-frac


def imatmul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """The integer product a @ b (b per sample when 3-d) in float64; the lowering uses it only where every
    partial sum is proven below 2**53 (the QAT target refuses the others), so it is exact."""
    a, b = _f(a), _f(b)
    return torch.matmul(a[:, None, :], b)[:, 0] if b.dim() == 3 else a @ b


def sround(x: Any, k: int, site: int, rng: tuple[int, torch.Tensor]) -> torch.Tensor:
    """:func:`runtime.sround`: (x + r) >> k with the emulation's draws r; straight-through backward."""
    x = _f(x)
    seed, t = rng
    if x.dim():
        B = x.shape[0]
        n = x.numel() // max(B, 1)
        idx = torch.arange(n, dtype=I64).reshape((1,) + tuple(x.shape[1:]))
        tt = rtt._t(t).reshape((-1,) + (1,) * (x.dim() - 1))
    else:
        idx, tt = torch.zeros((), dtype=I64), rtt._t(t)
    return shr(x + rtt._draw(rtt.hash32(seed, site, tt, idx), k).to(F64), k)


def sround_shared(x: Any, k: int, site: int, rng: tuple[int, torch.Tensor]) -> torch.Tensor:
    """:func:`runtime.sround_shared` (t = 0, idx the flat index); straight-through backward."""
    x = _f(x)
    idx = torch.arange(x.numel(), dtype=I64).reshape(x.shape)
    return shr(x + rtt._draw(rtt.hash32(rng[0], site, torch.zeros((), dtype=I64), idx), k).to(F64), k)


def table(fn: Any, t_max: int, frac: int, bits: int, signed: bool) -> torch.Tensor:
    """:func:`runtime.table` as a float64 tensor (indexed by the int64 step counter)."""
    return torch.from_numpy(nprt.table(fn, t_max, frac, bits, signed).astype(np.float64))


fsign = nprt.fsign


class _XP:
    """The array calls of the generated code (``xp.``) on float64 tensors holding integers (the step
    counter ``t`` stays int64, so ``minimum(t, T_MAX)`` indexes the tables)."""

    int64 = I64

    @staticmethod
    def minimum(a: Any, b: Any) -> torch.Tensor:
        return torch.minimum(*torch.broadcast_tensors(*_same(a, b)))

    @staticmethod
    def maximum(a: Any, b: Any) -> torch.Tensor:
        return torch.maximum(*torch.broadcast_tensors(*_same(a, b)))

    @staticmethod
    def clip(x: Any, lo: Any, hi: Any) -> torch.Tensor:
        return xp.minimum(xp.maximum(x, lo), hi)  # NumPy's definition (lo > hi gives hi)

    @staticmethod
    def where(c: Any, a: Any, b: Any) -> torch.Tensor:
        a, b = _same(a, b)
        return torch.where(_a(c).to(torch.bool), a, b)

    @staticmethod
    def abs(x: Any) -> torch.Tensor:
        return torch.abs(_a(x))

    @staticmethod
    def sign(x: Any) -> torch.Tensor:
        return torch.sign(_a(x)).detach()

    @staticmethod
    def matmul(a: Any, b: Any) -> torch.Tensor:
        return torch.matmul(_f(a), _f(b))

    @staticmethod
    def concatenate(xs: list[Any], axis: int = 0) -> torch.Tensor:
        return torch.cat([_f(x) for x in xs], dim=axis)

    @staticmethod
    def subtract(a: Any, b: Any, out: Any = None) -> torch.Tensor:
        return _a(a) - _a(b)

    @staticmethod
    def negative(a: Any, out: Any = None) -> torch.Tensor:
        return -_a(a)


def _same(a: Any, b: Any) -> tuple[torch.Tensor, torch.Tensor]:
    """Two operands of one dtype: float64 unless both are integer."""
    a, b = _a(a), _a(b)
    if a.dtype != b.dtype:
        a, b = _f(a), _f(b)
    return a, b


xp = _XP()


# ---------------------------------------------------------------------------------------- runtime
class Runtime(torch.nn.Module, rtt.Runtime):
    """A fixed-point network as an ``nn.Module``: ``init_state``/``step``/``run`` as the other targets
    (float64 tensors holding integers; ``t`` int64), forward values equal to the NumPy fixed-point model's,
    and float parameters in ``self.weights`` (an ``nn.ParameterDict`` keyed by tensor name) that get gradients."""

    def __init__(self, seed: int = 0) -> None:
        torch.nn.Module.__init__(self)
        rtt.Runtime.__init__(self, seed)
        self.init_seed = seed
        self.formats = {t["name"]: t["format"] for t in self.META["tensors"]}
        self.weights = torch.nn.ParameterDict(
            {name: torch.nn.Parameter(torch.from_numpy(np.array(self.float_tensors[name], dtype=np.float64)))
             for name in self.formats})
        self.fmasks = {k: v.to(F64) for k, v in self.masks.items()}

    # -- parameters ---------------------------------------------------------------------------
    def floats(self) -> dict[str, torch.Tensor]:
        """The float parameters as the network uses them (masked where a projection is sparse)."""
        return {k: (w * self.fmasks[k] if k in self.fmasks else w) for k, w in self.weights.items()}

    def quantised(self) -> dict[str, torch.Tensor]:
        """The parameters quantised to their formats (straight-through), as float64 integers."""
        P: dict[str, torch.Tensor] = {}
        for name, w in self.floats().items():
            f = self.formats[name]
            P[name] = quantise(w, f["frac"], f["lo"], f["hi"], f["overflow"], name.replace("__", "."), None)
            P[name + "__f64"] = P[name]
        return P

    def load_tensors(self, values: Mapping[str, Any]) -> None:
        """Set parameters from float arrays (as :meth:`runtime.Runtime.load_tensors`) and the float master copy."""
        super().load_tensors(values)
        if "weights" in self._modules:
            with torch.no_grad():
                for name in values:
                    self.weights[name].copy_(torch.from_numpy(np.array(self.float_tensors[name], dtype=np.float64)))

    def dequantised(self) -> dict[str, np.ndarray]:
        """The quantised parameters as the floats they stand for (as the NumPy target's ``dequantised``)."""
        with torch.no_grad():
            P = self.quantised()
        return {k: nprt.dequantise(P[k].numpy(), self.formats[k]["frac"]) for k in self.formats}

    def load_numpy(self, model: nprt.Runtime) -> None:
        """Take the float parameters and host modules of a NumPy fixed-point model of the same spec."""
        self.load_tensors(model.float_tensors)
        self.host_mods = model.mods
        self.mods = {k: rtt.HostModule(m) for k, m in model.mods.items()}

    def export(self) -> dict[str, np.ndarray]:
        """The trained float parameters (masked), for ``load_tensors`` of any fixed-point target."""
        return {k: v.detach().cpu().numpy().copy() for k, v in self.floats().items()}

    def to_fixed(self) -> nprt.Runtime:
        """A NumPy fixed-point model of the same spec with the trained parameters (and the same host
        modules): it computes this model's forward integers."""
        from snnspec.api import load

        model = load(self.ir, backend="fixed", seed=self.init_seed)
        model.load_tensors(self.export())
        model.mods = self.host_mods
        return model

    # -- state --------------------------------------------------------------------------------
    def init_state(self, batch: int) -> dict[str, torch.Tensor]:  # type: ignore[override]
        return {k: (v if k == "t" else v.to(F64)) for k, v in super().init_state(batch).items()}

    # -- running --------------------------------------------------------------------------------
    def step(self, inputs: Mapping[str, Any], state: Mapping[str, torch.Tensor], outputs: Iterable[str] | None = None
             ) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:  # type: ignore[override]
        self.P = self.quantised()
        return super().step(inputs, state, outputs)

    def run(self, inputs: Mapping[str, Any], state: Mapping[str, torch.Tensor], outputs: Iterable[str] | None = None,
            steps: int | None = None) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:  # type: ignore[override]
        return super().run(inputs, state, outputs, steps)

    def forward(self, inputs: Mapping[str, Any], state: Mapping[str, torch.Tensor], outputs: Iterable[str] | None = None
                ) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
        return self.run(inputs, state, outputs)


__all__ = ["FixedOverflowError", "Runtime", "dequantise", "fit", "imatmul", "quantise", "shr", "spike", "sround",
           "sround_shared", "table", "xp"]


def exact(x: Any) -> torch.Tensor:
    """x itself, after checking |x| < 2**53. The lowering wraps every value whose static bound passes 2**53
    in this check: each float64 operation on exact integers whose true result is below 2**53 is exact, and one
    whose true result is not gives a float of at least 2**53 (rounding is monotone), which this raises on, so
    the forward values are the integers of the NumPy target or an error, never silently different."""
    x = _f(x)
    if x.numel():
        m = float(torch.amax(torch.abs(x.detach())))
        if m >= EXACT:
            raise ArithmeticError(f"a fixed-point intermediate reached {m:.3g} >= 2**53: the QAT target (float64 "
                                  "holding integers) is exact below; narrow the formats of this program")
    return x
