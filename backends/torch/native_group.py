"""The stepped group as one native CPU kernel: every batch row runs all T steps with its plastic state in cache.

Stepped eagerly (``Runtime._loop``), each step of a plastic projection streams every per-sample synapse
tensor (``[B, pre, post]``: the weights' deviation ``dW`` and the rule's synapse traces) through memory a
dozen times, forward and backward. But the rows of a batch never interact inside the group, so the kernel
here turns the loops around: for one batch row at a time (rows in parallel) it runs the whole window, the
row's state — a few ``pre × post`` arrays — staying in the core's cache.

One step of a row, in the group's task order: each population's current (the time-batched part ``Iext``
computed outside, plus ``s_pre · dW`` of every plastic projection into it, plus ``s · W`` of projections from
other group populations: this step's output, or through a one-step delay state), its neuron step, then each
rule step. The C is printed from the same SSA programs and adjoint plans as the other kernels
(``native_source.neuron_step_lines`` / ``neuron_adjoint_lines``, ``native_source.rule_forward_nest`` /
``rule_backward_nest``, printed by ``native_group_source.py``).

The backward walks each row's window backwards with the bars of the row's state in a frame of its own, and
saves nothing of synapse size per step. Where every rule's synapse states invert (affine in themselves,
``snnspec.expr.invert``) it runs the steps in reverse from the final frame (``<name>_bwdr``): each step's synapse
states from the next step's, the rest of the frame from small frames the forward saved. Otherwise it
recomputes: it reruns the window from the start state into T + 1 frames, or, where they do not fit
``REPLAY_BYTES``, in segments of K = ⌈√T⌉ steps from checkpoints every K steps (kept by the forward, or
recomputed), the last segment first: one more forward pass of the group (two with recomputed checkpoints). Weight gradients through currents are formed
outside the C: the time-batched matmul's by autograd, the in-group projections' from the saved output windows
and the kernel's ``∂L/∂Iext``.
"""

from __future__ import annotations

import ctypes
import math
from typing import Any

from snnspec.backends.torch.native import KINDS, Native


class NativeGroup(Native):
    """The group kernel: ``forward`` / ``backward`` allocate outputs and gradients and call the C."""

    def __init__(self, source: str | None, layout: dict[str, Any]) -> None:
        super().__init__(source)
        self.layout = layout
        self._pool: list[Any] = []  # checkpoint buffers whose backward has run

    def call(self, fname: str, T: int, B: int, ptrs: list[Any], kinds: list[str], slopes: list[float]) -> None:  # type: ignore[override]
        """Run ``<fname>_<f32|f64>`` (backward segments of ``segment`` steps) on ``ptrs`` (None: a null pointer)."""
        import torch

        like = ptrs[0]
        fn = getattr(self._lib, f"{fname}_{'f32' if like.dtype == torch.float32 else 'f64'}")
        arr = (ctypes.c_void_p * len(ptrs))(*[None if t is None else t.data_ptr() for t in ptrs])
        ks = (ctypes.c_int64 * max(1, len(kinds)))(*[KINDS.get(k, 0) for k in kinds])
        ss = (ctypes.c_double * max(1, len(slopes)))(*slopes)
        K = segment(T, self.layout["frame"] * like.element_size())
        fn(ctypes.c_int64(T), ctypes.c_int64(B), ctypes.c_int64(K), arr, ks, ss, ctypes.c_int(torch.get_num_threads()))

    def take(self, n: int, like: Any) -> Any:
        """A buffer of ``n`` elements like ``like``: a returned one if one fits (a fresh one of this size would
        page-fault on every window: it is above glibc's largest mmap threshold), else a new one."""
        with self._lock:
            for k, buf in enumerate(self._pool):
                if buf.numel() == n and buf.dtype == like.dtype and buf.device == like.device:
                    return self._pool.pop(k)
        return like.new_empty(n)

    def give(self, buf: Any) -> None:
        """Return a buffer from ``take`` once its backward has run (one kept per size)."""
        with self._lock:
            if not any(b.numel() == buf.numel() and b.dtype == buf.dtype for b in self._pool):
                self._pool.append(buf)

    def ready(self, kinds: list[str], *tensors: Any) -> bool:
        """Whether the kernel may run: built, every population's surrogate kind compiled in (its model's or
        smooth), every tensor a CPU float32/float64 one of one dtype."""
        allowed = self.layout["kinds"]
        if any(KINDS.get(k, -1) not in (allowed[p], KINDS["smooth"]) for p, k in enumerate(kinds)):
            return False
        return self.ok(*tensors, contiguous=False)


#: the forward keeps the backward's checkpoints (one row frame per K steps per sample) up to this many bytes; beyond
#: it the backward recomputes them (at batch 2048 keeping 1 GB of them was no faster: 2.27 against 2.19 s a window)
CHECKPOINT_BYTES = 256 << 20


#: per thread, the frames one backward segment replays into may take this many bytes: then the segment is the
#: whole window (no checkpoints at all; SMA, T 30: 31 frames, 3 MB, and 54 against 59 ms a window at K = 6)
REPLAY_BYTES = 8 << 20


#: a reversible group's backward walks the window backwards, without replay, when T · log_gain is at most this:
#: rounding errors of the reconstructed synapse states then grow by at most e^2 over the window (SMA: log_gain
#: 0.005 a step, so windows up to 400 steps). Negative: always replay
REVERSE_LOG_GAIN = 2.0


def reverses(layout: dict[str, Any], T: int) -> bool:
    """Whether the backward of a window of T steps runs the steps in reverse (``<name>_bwdr``)."""
    return bool(layout.get("reversible")) and T * layout.get("log_gain", 0.0) <= REVERSE_LOG_GAIN


def segment(T: int, frame_bytes: int = 0) -> int:
    """The backward's segment length K: T when T + 1 row frames fit ``REPLAY_BYTES``, else ⌈√T⌉ (T / K
    checkpoints and K + 1 frames per row)."""
    if (T + 1) * frame_bytes <= REPLAY_BYTES:
        return max(T, 1)
    return max(1, math.isqrt(T - 1) + 1) if T > 1 else 1


def run(ng: NativeGroup, sgs: list[tuple[str, float]], tw: Any, iext: list[Any], wins: list[Any], qparams: list[list[Any]],
        rparams: list[list[Any]], pstates: list[list[Any]], rstates: list[list[Any]], dense: list[Any] | None = None,
        dstates: list[Any] | None = None) -> list[Any]:
    """The group over the window: per population its output window, then every final state (populations',
    then rules', in the order given). ``iext``: per population the time-batched part of its current
    ``[T, B, N]``; ``wins``: the windows the rules read (presynaptic spikes, modulators) ``[T, B, width]``;
    ``qparams``: per population its neuron parameters; ``rparams``: per rule W0 then its parameters; ``dense``:
    the weights of the projections between populations of the group; ``dstates``: their delay states."""
    flat = ([tw] + [x.contiguous() for x in iext] + [w.contiguous() for w in wins]
            + [q.contiguous() for qs in qparams for q in qs] + [q.contiguous() for qs in rparams for q in qs]
            + [w.contiguous() for w in dense or []]
            + [s.contiguous() for ss in pstates for s in ss] + [s.contiguous() for ss in rstates for s in ss]
            + [s.contiguous() for s in dstates or []])
    return list(_GroupFn.apply(ng, [k for k, _ in sgs], [float(s) for _, s in sgs], *flat))


def _split(ng: NativeGroup, flat: tuple[Any, ...]) -> dict[str, list[Any]]:
    lay = ng.layout
    n_p, n_w = len(lay["pops"]), len(lay["widths"])
    n_q = sum(p["params"] for p in lay["pops"])
    n_r = sum(r["params"] for r in lay["rules"])
    n_ps = sum(p["states"] for p in lay["pops"])
    n_rs = sum(r["states"] for r in lay["rules"])
    n_dw = len(lay.get("dense", []))
    n_ds = sum(1 for d in lay.get("dense", []) if d["delay"])
    cuts = [1, n_p, n_w, n_q, n_r, n_dw, n_ps, n_rs, n_ds]
    out, k = {}, 0
    for name, n in zip(("tw", "iext", "wins", "q", "r", "dw", "ps", "rs", "ds"), cuts):
        out[name] = list(flat[k:k + n])
        k += n
    return out


class _GroupFn:
    """Wrapped lazily into a torch.autograd.Function (torch imports only where used)."""

    _fn: Any = None

    @classmethod
    def apply(cls, *args: Any) -> Any:
        if cls._fn is None:
            cls._fn = _make_fn()
        return cls._fn.apply(*args)


def _make_fn() -> Any:
    import torch
    from torch.autograd.function import once_differentiable

    class GroupFn(torch.autograd.Function):
        @staticmethod
        def forward(ctx, ng: NativeGroup, kinds: list[str], slopes: list[float], *flat: Any) -> Any:  # type: ignore[override]
            parts = _split(ng, flat)
            tw = parts["tw"][0]
            T, B = tw.shape[0], tw.shape[1] if tw.dim() > 1 else 1
            like = parts["iext"][0]
            outs = [like.new_empty((T, B, p["N"])) for p in ng.layout["pops"]]
            itot = [like.new_empty((T, B, p["N"])) for p in ng.layout["pops"]]
            finals = [torch.empty_like(s) for s in parts["ps"] + parts["rs"] + parts["ds"]]
            inputs = ([tw] + parts["iext"] + parts["wins"] + parts["q"] + parts["r"] + parts["dw"] + parts["ps"] + parts["rs"]
                      + parts["ds"])
            ctx.set_materialize_grads(False)  # an output the loss does not reach: None (a null bar), not zeros
            grad = any(ctx.needs_input_grad)
            ctx.reverse = grad and reverses(ng.layout, T)
            # reversed: per step the frame's small part (not per synapse); else the row frames every K steps for the
            # replay, where they fit the budget (else the backward recomputes them)
            nf = like.new_empty(B * T * ng.layout["small"]) if ctx.reverse else None
            n_seg = -(-T // segment(T, ng.layout["frame"] * like.element_size()))
            n_cp = B * n_seg * ng.layout["frame"]  # (one segment: the start state is the only checkpoint)
            keep = grad and not ctx.reverse and n_seg > 1 and n_cp * like.element_size() <= CHECKPOINT_BYTES
            cp = ng.take(n_cp, like) if keep else None
            ng.call(f"{ng.layout['name']}_fwd", T, B, inputs + outs + itot + finals + [cp, nf], kinds, slopes)
            ctx.ng, ctx.kinds, ctx.slopes, ctx.T, ctx.B = ng, kinds, slopes, T, B
            ctx.cp, ctx.nf, ctx.n_fin = cp, nf, len(finals) if ctx.reverse else 0
            ctx.save_for_backward(*inputs, *outs, *itot, *(finals if ctx.reverse else []))
            return tuple(outs + finals)

        @staticmethod
        @once_differentiable  # the C adjoint is not itself differentiated: a double backward raises
        def backward(ctx, *grads: Any) -> Any:  # type: ignore[override]
            ng: NativeGroup = ctx.ng
            saved = ctx.saved_tensors
            fins = list(saved[len(saved) - ctx.n_fin:])
            saved = saved[:len(saved) - ctx.n_fin]
            n_p = len(ng.layout["pops"])
            n_in = len(saved) - 2 * n_p
            parts = _split(ng, saved[:n_in])
            g_out = [None if g is None else g.contiguous() for g in grads[:n_p]]
            g_fin = [None if g is None else g.contiguous() for g in grads[n_p:]]
            g_iext = [torch.zeros_like(x) for x in parts["iext"]]
            g_wins = [torch.zeros_like(x) for x in parts["wins"]]
            g_q = [torch.zeros_like(x) for x in parts["q"]]
            g_r = [torch.zeros_like(x) for x in parts["r"]]
            g_st = [torch.empty_like(x) for x in parts["ps"] + parts["rs"] + parts["ds"]]
            grads_ = g_out + g_fin + g_iext + g_wins + g_q + g_r + g_st
            if ctx.reverse:
                # (nf stays with the graph: a second backward, retain_graph=True, reads it again)
                ng.call(f"{ng.layout['name']}_bwdr", ctx.T, ctx.B, list(saved) + [ctx.nf] + fins + grads_, ctx.kinds, ctx.slopes)
            else:
                ng.call(f"{ng.layout['name']}_bwd", ctx.T, ctx.B, list(saved) + [ctx.cp] + grads_, ctx.kinds, ctx.slopes)
            if ctx.cp is not None:
                ng.give(ctx.cp)
                ctx.cp = None
            # a projection between populations of the group: dL/dW = sum over steps and rows of s (its source's
            # output, or for a delayed one the output of the step before) times the bar of the target's current
            outs = saved[n_in:n_in + n_p]
            g_dw, delays, delayed = [], iter(parts["ds"]), []
            for d in ng.layout.get("dense", []):
                src = outs[d["source"]]
                if d["delay"]:
                    src = torch.cat([next(delays).unsqueeze(0), src[:-1]])
                delayed.append(src)
                # (a delayed plastic projection's entry: its weights are the rule's W0, their gradient below)
                g_dw.append(None if d.get("plastic") else
                            src.reshape(-1, src.shape[-1]).t() @ g_iext[d["target"]].reshape(-1, g_iext[d["target"]].shape[-1]))
            k = 0
            for r in ng.layout["rules"]:  # W0 of a plastic projection from the group: its current's part too
                if r.get("src_pop") is not None:
                    src = delayed[r["src_delay"]] if r.get("src_delay") is not None else outs[r["src_pop"]]
                    gi = g_iext[r["pop"]]
                    g_r[k] += src.reshape(-1, src.shape[-1]).t() @ gi.reshape(-1, gi.shape[-1])
                k += r["params"]
            return (None, None, None, None, *g_iext, *g_wins, *g_q, *g_r, *g_dw, *g_st)

    return GroupFn
