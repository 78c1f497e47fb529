"""Running the native CPU kernels: a generated C source, compiled on first use, called through ``ctypes``.

The generated Torch module embeds the C that ``native_source.py`` (neuron windows, rule steps) and
``native_group_source.py`` (the stepped group) printed; :class:`Native` / :class:`NativeRule` compile it on
first use (``native_build.py``: the system C compiler, a cache keyed by source and CPU) and call it on
contiguous (or strided, for rules) float32/float64 CPU tensors. Without a compiler, on other devices or with
``SNNSPEC_NATIVE=0`` the eager loops run instead (same results up to rounding).
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import threading
from typing import Any

from snnspec.backends.torch import native_build

#: the surrogate kinds as the kernels number them
KINDS = {"fast_sigmoid": 0, "superspike": 0, "atan": 1, "sigmoid": 2, "smooth": 3, "triangle": 4, "straight_through": 5}


class Native:
    """A generated C source, compiled on first use; ``ok(*tensors)`` says whether it may run on them."""

    _lock = threading.Lock()

    def __init__(self, source: str | None, kinds: tuple[int, ...] | None = None) -> None:
        self.source = source
        self.kinds = kinds  # surrogate kinds compiled in (None: all, or the code has no surrogate)
        self._lib: Any = None
        self._failed = source is None

    def enabled(self) -> bool:
        return not self._failed and os.environ.get("SNNSPEC_NATIVE", "1").strip().lower() not in ("0", "false", "no", "off")

    def ok(self, *tensors: Any, kind: str | None = None, contiguous: bool = True) -> bool:
        """Whether the kernels may run on ``tensors`` (None entries skipped): enabled, built, ``kind`` compiled
        in, all tensors on the CPU with one float32/float64 dtype (and contiguous, unless the caller passes strides)."""
        import torch

        if not self.enabled() or kind is not None and self.kinds is not None and KINDS.get(kind, -1) not in self.kinds:
            return False
        ts = [t for t in tensors if t is not None]
        if any(not isinstance(t, torch.Tensor) for t in ts):
            return False
        dtype = ts[0].dtype
        return dtype in (torch.float32, torch.float64) and all(
            t.device.type == "cpu" and t.dtype == dtype and (t.is_contiguous() or not contiguous) for t in ts
        ) and self.lib() is not None

    def lib(self) -> Any:
        if self._lib is not None or self._failed:
            return self._lib
        with self._lock:
            if self._lib is None and not self._failed:
                try:
                    self._lib = native_build.build(self.source or "")
                except (OSError, subprocess.SubprocessError) as e:  # no compiler, or it refused: eager loops
                    self._failed = True
                    import warnings

                    warnings.warn(f"snnspec: native neuron kernels unavailable ({e}); using the eager loops", stacklevel=3)
        return self._lib

    def call(self, fname: str, dtype: Any, T: int, B: int, N: int, ptrs: list[Any], pn: list[int], kind: str, slope: float) -> None:
        import torch

        fn = getattr(self._lib, f"{fname}_{'f32' if dtype == torch.float32 else 'f64'}")
        arr = (ctypes.c_void_p * len(ptrs))(*[None if t is None else t.data_ptr() for t in ptrs])
        pns = (ctypes.c_int64 * max(1, len(pn)))(*pn)
        fn(ctypes.c_int64(T), ctypes.c_int64(B), ctypes.c_int64(N), arr, pns, ctypes.c_int(KINDS.get(kind, 0)),
           ctypes.c_double(slope), ctypes.c_int(torch.get_num_threads()))


def strides_bij(t: Any) -> tuple[int, int, int]:
    """Strides of ``t`` over (b, i, j) as the rules broadcast it ([B, pre, post], or [pre, post] without batch)."""
    shape, stride = list(t.shape), list(t.stride())
    while len(shape) < 3:
        shape.insert(0, 1)
        stride.insert(0, 0)
    return tuple(0 if n == 1 else s for n, s in zip(shape[-3:], stride[-3:]))  # type: ignore[return-value]


def _unit_j(t: Any) -> Any:
    """``t`` with unit stride along the post-synaptic index (what the C kernels assume), copied only if needed."""
    return t if t.dim() == 0 or t.shape[-1] == 1 or t.stride(-1) == 1 else t.contiguous()


class NativeRule(Native):
    """A rule step's forward in C: ``forward(inputs, out_shapes)`` allocates the outputs and runs the kernel."""

    def forward(self, fname: str, B: int, P: int, Q: int, inputs: list[Any], out_scopes: list[str]) -> list[Any]:
        like = inputs[0]
        inputs = [_unit_j(t) for t in inputs]
        outs = [like.new_empty(((B,) if "b" in sc else ()) + (P if "i" in sc else 1, Q if "j" in sc else 1)) for sc in out_scopes]
        self._run(f"{fname}_fwd", B, P, Q, list(inputs) + outs)
        return outs

    def backward(self, fname: str, B: int, P: int, Q: int, saved: list[Any], seeds: list[Any], seed_like: list[int],
                 grad_of: list[int], zeroed: list[bool]) -> list[Any]:
        """Gradients of ``saved[k]`` for k in ``grad_of`` (``zeroed``: a parameter, summed over the batch)."""
        import torch

        saved = [_unit_j(t) for t in saved]
        seeds = [torch.zeros_like(saved[k]) if t is None else _unit_j(t) for t, k in zip(seeds, seed_like)]
        grads = [torch.zeros_like(saved[k]) if z else torch.empty_like(saved[k]) for k, z in zip(grad_of, zeroed)]
        self._run(f"{fname}_bwd", B, P, Q, list(saved) + list(seeds) + grads)
        return grads

    def _run(self, fname: str, B: int, P: int, Q: int, ptrs: list[Any]) -> None:
        """Call ``<fname>_<f32|f64>`` on ``ptrs`` with their (b, i, j) strides."""
        import torch

        st = [s for t in ptrs for s in strides_bij(t)]
        fn = getattr(self._lib, f"{fname}_{'f32' if ptrs[0].dtype == torch.float32 else 'f64'}")
        arr = (ctypes.c_void_p * len(ptrs))(*[t.data_ptr() for t in ptrs])
        sts = (ctypes.c_int64 * len(st))(*st)
        fn(ctypes.c_int64(B), ctypes.c_int64(P), ctypes.c_int64(Q), arr, sts, ctypes.c_int(torch.get_num_threads()))
