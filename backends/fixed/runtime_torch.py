"""The Torch integer emulation of the fixed-point backend: the generated integer program on int64 tensors.

``snnspec.load(spec, backend="fixed", array="torch")`` generates the same module as the NumPy target (the
same formats, constants, shifts and rounding sites from :class:`lower.FixedPrinter`) with its few array
calls spelled ``xp.`` instead of ``np.``; ``xp`` (below) gives them NumPy's integer semantics over torch
tensors. The helpers mirror :mod:`runtime` one for one (``fit`` with its counters, ``quantise``,
``dequantise``, ``imatmul``, ``sround``, ``table``), so a model of this target is bit-exact with the NumPy
model of the same spec and seed: every state variable, spike, weight and overflow counter is equal.

Parameters are drawn exactly as the NumPy runtime draws them (same generator, same seed) and quantised by
it, then held as int64 tensors. ANN modules (mlp, conv_history, constant) stay float64 NumPy on the host, as
in the NumPy target: their inputs leave the tensors and their outputs come back as float64 tensors, so
their quantised outputs are identical. CPU only in this slice (tables are module-level CPU tensors).

This module imports torch; nothing imports it unless the torch array target is asked for.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping

import numpy as np
import torch

from snnspec import io_checks
from snnspec.backends.fixed import runtime as nprt
from snnspec.backends.fixed.runtime import FixedOverflowError  # noqa: F401  (the same error as the NumPy target)

M32 = nprt.M32
I64, F64 = torch.int64, torch.float64


def _t(x: Any, dtype: torch.dtype = I64) -> torch.Tensor:
    """x as a tensor of ``dtype`` (a tensor of that dtype is returned as it is)."""
    if torch.is_tensor(x):
        return x if x.dtype == dtype else x.to(dtype)
    if isinstance(x, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(x)).to(dtype)
    return torch.as_tensor(x, dtype=dtype)


# ------------------------------------------------------------------------------------- arithmetic
def fit(x: Any, lo: int, hi: int, policy: str, key: str, ST: dict[str, list[int]] | None) -> torch.Tensor:
    """:func:`runtime.fit` on int64 tensors: saturate, wrap or raise; range and count in ``ST[key]``."""
    x = _t(x)
    if x.numel() == 0:
        return x
    mn_t, mx_t = torch.aminmax(x)
    mn, mx = int(mn_t), int(mx_t)
    if nprt.account(ST, key, mn, mx, lo, hi, policy, lambda: int(torch.count_nonzero((x < lo) | (x > hi)))):
        return x
    if policy == "wrap":
        span = hi - lo + 1
        return ((x - lo) & (span - 1)) + lo
    return torch.clamp(x, lo, hi)


def quantise(x: Any, frac: int, lo: int, hi: int, policy: str, key: str, ST: dict[str, list[int]] | None) -> torch.Tensor:
    """floor(x * 2**frac + 1/2) in float64 (the same IEEE operations as NumPy), then fitted."""
    q = torch.floor(_t(x, F64) * 2.0**frac + 0.5)
    q = torch.clamp(q, -(2.0**62), 2.0**62).to(I64)
    return fit(q, lo, hi, policy, key, ST)


def dequantise(x: Any, frac: int) -> torch.Tensor:
    return _t(x, F64) * 2.0**-frac


def imatmul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """The integer product a @ b (b per sample when 3-d). As in :func:`runtime.imatmul` it goes through
    float64, which the generator uses only where every partial sum is proven below 2**53, so the int64
    result is exact (and the same integers as an int64 matmul)."""
    af = a.to(F64)
    bf = b if b.dtype == F64 else b.to(F64)
    out = torch.matmul(af[:, None, :], bf)[:, 0] if b.dim() == 3 else af @ bf
    return out.to(I64)


def hash32(seed: int, site: int, t: Any, idx: Any) -> torch.Tensor:
    """:func:`runtime.hash32` on int64 tensors (no intermediate reaches 2**63)."""
    h = (_t(t) & M32) * 0x7FEB352D + (seed * 0x9E3779B1 + site * 0x85EBCA77) + _t(idx)
    h = h & M32
    h = h ^ (h >> 16)
    h = (h * 0x7FEB352D) & M32
    h = h ^ (h >> 15)
    h = (h * 0x2C1B3C6D) & M32
    return h ^ (h >> 16)


def _draw(h: torch.Tensor, k: int) -> torch.Tensor:
    return h >> (32 - k) if k <= 32 else h << (k - 32)


def sround(x: Any, k: int, site: int, rng: tuple[int, torch.Tensor]) -> torch.Tensor:
    """:func:`runtime.sround`: (x + r) >> k, r from the hash of (seed, site, the row's t, flat index)."""
    x = _t(x)
    seed, t = rng
    if x.dim():
        B = x.shape[0]
        n = x.numel() // max(B, 1)
        idx = torch.arange(n, dtype=I64, device=x.device).reshape((1,) + tuple(x.shape[1:]))
        tt = _t(t).reshape((-1,) + (1,) * (x.dim() - 1))
    else:
        idx, tt = torch.zeros((), dtype=I64), _t(t)
    return (x + _draw(hash32(seed, site, tt, idx), k)) >> k


def sround_shared(x: Any, k: int, site: int, rng: tuple[int, torch.Tensor]) -> torch.Tensor:
    """:func:`runtime.sround_shared`: a value with no batch axis, t = 0 and idx its flat index."""
    x = _t(x)
    idx = torch.arange(x.numel(), dtype=I64, device=x.device).reshape(x.shape)
    return (x + _draw(hash32(rng[0], site, torch.zeros((), dtype=I64), idx), k)) >> k


def table(fn: Callable[[float], float], t_max: int, frac: int, bits: int, signed: bool) -> torch.Tensor:
    """:func:`runtime.table` (the same Python ``math`` values) as an int64 tensor."""
    return torch.from_numpy(nprt.table(fn, t_max, frac, bits, signed))


fsign = nprt.fsign


class _XP:
    """The array calls of the generated code (``xp.``) with NumPy's semantics on int64 tensors; a Python
    int operand becomes an int64 tensor, so no dtype promotion differs from NumPy's int64 arithmetic."""

    int64 = I64

    @staticmethod
    def minimum(a: Any, b: Any) -> torch.Tensor:
        return torch.minimum(_t(a), _t(b))

    @staticmethod
    def maximum(a: Any, b: Any) -> torch.Tensor:
        return torch.maximum(_t(a), _t(b))

    @staticmethod
    def clip(x: Any, lo: Any, hi: Any) -> torch.Tensor:
        return torch.minimum(torch.maximum(_t(x), _t(lo)), _t(hi))  # NumPy's definition (lo > hi gives hi)

    @staticmethod
    def where(c: Any, a: Any, b: Any) -> torch.Tensor:
        return torch.where(_t(c, torch.bool), _t(a), _t(b))

    @staticmethod
    def abs(x: Any) -> torch.Tensor:
        return torch.abs(_t(x))

    @staticmethod
    def sign(x: Any) -> torch.Tensor:
        return torch.sign(_t(x))

    @staticmethod
    def matmul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return torch.matmul(a, b)

    @staticmethod
    def concatenate(xs: list[Any], axis: int = 0) -> torch.Tensor:
        return torch.cat([_t(x, F64) if not torch.is_tensor(x) else x for x in xs], dim=axis)

    @staticmethod
    def subtract(a: Any, b: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
        if out is b:  # a - b into b, exactly: -b + a
            return b.neg_().add_(_t(a))
        return torch.sub(_t(a), b, out=out)

    @staticmethod
    def negative(a: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
        if out is a:
            return a.neg_()
        return torch.neg(a, out=out)


xp = _XP()


# ---------------------------------------------------------------------------------------- modules
class HostModule:
    """A float64 NumPy module of :mod:`runtime` called with tensors: the same function of the same
    weights, so its outputs (and their quantisation) equal the NumPy target's."""

    def __init__(self, module: Any) -> None:
        self.module = module

    def __call__(self, x: Any) -> torch.Tensor:
        a = x.detach().cpu().numpy() if torch.is_tensor(x) else np.asarray(x)
        return torch.from_numpy(np.ascontiguousarray(self.module(a), dtype=np.float64))


# ---------------------------------------------------------------------------------------- runtime
class Runtime(nprt.Runtime):
    """The model API of :class:`runtime.Runtime` on int64 tensors: ``init_state`` and ``step`` give
    ``dict[str, Tensor]``, outputs are float64 tensors; inputs may be arrays or tensors."""

    def __init__(self, seed: int = 0) -> None:
        if self.META["mode"] != "fixed":
            raise ValueError("the torch array target emulates the fixed-point program only")
        super().__init__(seed)  # the NumPy runtime's draws from the same seed: the same parameters
        self.masks = {k: _t(v) for k, v in self.masks.items()}
        self.host_mods = self.mods
        self.mods = {k: HostModule(m) for k, m in self.host_mods.items()}

    # -- parameters ---------------------------------------------------------------------------
    def load_tensors(self, values: Mapping[str, Any]) -> None:
        """As :meth:`runtime.Runtime.load_tensors` (quantised by the NumPy code), then held as tensors."""
        values = {k: (v.detach().double().cpu().numpy() if torch.is_tensor(v) else v) for k, v in values.items()}
        super().load_tensors(values)
        for name in values:
            self.P[name] = _t(self.P[name])
            self.P[name + "__f64"] = _t(self.P[name + "__f64"], F64)

    def load_torch(self, model: Any) -> None:
        mods, self.mods = self.mods, self.host_mods  # the host modules take the Torch model's layers in place
        try:
            super().load_torch(model)
        finally:
            self.mods = mods

    def dequantised(self) -> dict[str, np.ndarray]:
        fmts = {t["name"]: t["format"] for t in self.META["tensors"]}
        return {k: nprt.dequantise(v.numpy(), fmts[k]["frac"]) for k, v in self.P.items() if k in fmts}

    def load_numpy(self, model: nprt.Runtime) -> None:
        """Take the integers and host modules of a NumPy fixed-point model of the same spec, as they are."""
        for k, v in model.P.items():
            self.P[k] = _t(v, F64 if k.endswith("__f64") else I64).clone()
        self.float_tensors = {k: np.array(v) for k, v in model.float_tensors.items()}
        self.host_mods = model.mods
        self.mods = {k: HostModule(m) for k, m in model.mods.items()}

    # -- state --------------------------------------------------------------------------------
    def init_state(self, batch: int) -> dict[str, torch.Tensor]:  # type: ignore[override]
        return {k: _t(v).clone() for k, v in super().init_state(batch).items()}

    def reset_rows(self, state: Mapping[str, torch.Tensor], done: Any) -> dict[str, torch.Tensor]:  # type: ignore[override]
        done = _t(done, torch.bool)
        io_checks.check_done(done, state)
        fresh = self.init_state(done.shape[0])
        return {k: torch.where(done.reshape((-1,) + (1,) * (v.dim() - 1)), fresh[k], v) for k, v in state.items()}

    # -- running --------------------------------------------------------------------------------
    def step(self, inputs: Mapping[str, Any], state: Mapping[str, torch.Tensor], outputs: Iterable[str] | None = None
             ) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:  # type: ignore[override]
        X = {k: _t(v, F64) for k, v in self._add_sources(inputs, state, None).items()}
        names = self._checked_names(X, outputs, state)
        out, st = self._step(self.P, X, dict(state), self.stats, {self.META["outputs"][n] for n in names})
        return ({k: v for k, v in out.items() if k in names} if outputs is not None else out), st

    def run(self, inputs: Mapping[str, Any], state: Mapping[str, torch.Tensor], outputs: Iterable[str] | None = None,
            steps: int | None = None) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:  # type: ignore[override]
        need = list(self.output_names if outputs is None else outputs)
        inputs = self._add_sources(inputs, state, self._given_steps(inputs, steps))
        T = self._window_steps(inputs)
        st = dict(state)
        outs: dict[str, list[torch.Tensor]] = {k: [] for k in need}
        for k in range(T):
            o, st = self.step({n: v[k] for n, v in inputs.items()}, st, need)
            for n in need:
                outs[n].append(o[n])
        return {n: torch.stack(v) for n, v in outs.items()}, st


__all__ = ["FixedOverflowError", "Runtime", "dequantise", "fit", "hash32", "imatmul", "quantise", "sround",
           "sround_shared", "table", "xp"]
