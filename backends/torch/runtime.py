"""Runtime of the generated Torch code: surrogate spikes, broadcasting helpers and the model API.

Generated modules subclass :class:`Runtime` and implement ``_run`` (a window of T steps); ``step`` is a
window of one. State is a flat ``dict[str, Tensor]``: per neuron ``[B, N]``; per rule scope
``pre [B, pre, 1]``, ``post [B, 1, post]``, ``synapse [B, pre, post]``, ``projection [B, 1, 1]``, so the
rule equations broadcast without reshapes; the plastic weights are stored as ``W0 + dW`` with the
per-sample deviation ``dW`` in the state (gradients reach the learned ``W0`` through every step).
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping

import numpy as np
import torch
from torch import nn
from torch.utils.checkpoint import checkpoint

from snnspec import initializers, io_checks, sources

Tensor = torch.Tensor

# ------------------------------------------------------------------------------------- surrogates
def surrogate_grad(x: Tensor, kind: str, slope: float) -> Tensor:
    """σ'(x), the pseudo-derivative of the spike step H(x)."""
    if kind in ("fast_sigmoid", "superspike"):  # SuperSpike's is the fast sigmoid's derivative
        return x.abs().mul_(slope).add_(1.0).pow_(-2)  # 1 / (slope |x| + 1)^2, one buffer
    if kind == "atan":
        return (slope / 2.0) / (1.0 + (math.pi / 2.0 * slope * x) ** 2)
    if kind == "sigmoid" or kind == "smooth":
        sg = torch.sigmoid(slope * x)
        return slope * sg * (1.0 - sg)
    if kind == "triangle":
        return torch.clamp(1.0 - slope * x.abs(), min=0.0) * slope
    if kind == "straight_through":
        return torch.ones_like(x)
    raise ValueError(f"unknown surrogate {kind!r}")


def surrogate_grad_(buf: Tensor, kind: str, slope: float) -> Tensor:
    """σ'(buf) written into the fresh buffer ``buf``."""
    if kind in ("fast_sigmoid", "superspike"):
        return buf.abs_().mul_(slope).add_(1.0).pow_(-2)  # four passes over the window, no new buffer
    return buf.copy_(surrogate_grad(buf, kind, slope))


def surrogate_grad_inplace(ctx: Any, buf: Tensor, kind: str, slope: float, theta: Any = None) -> Tensor:
    """σ'(buf - theta) computed into ``buf`` itself, once per autograd node (a repeated backward reuses it)."""
    if getattr(ctx, "_surrogate_done", False):
        return buf
    if theta is not None:
        buf.sub_(theta)
    surrogate_grad_(buf, kind, slope)
    ctx._surrogate_done = True
    return buf


def heaviside(x: Tensor, strict: bool, kind: str, slope: float) -> Tensor:
    """The forward spike: H(x) (x > 0 when strict); in ``smooth`` mode the sigmoid itself."""
    if kind == "smooth":
        return torch.sigmoid(slope * x)
    return (x > 0).to(x.dtype) if strict else (x >= 0).to(x.dtype)


class SpikeFn(torch.autograd.Function):
    """s = H(x) forward, σ'(x) backward."""

    @staticmethod
    def forward(ctx: Any, x: Tensor, kind: str, slope: float, strict: bool) -> Tensor:
        ctx.save_for_backward(x)
        ctx.kind, ctx.slope = kind, slope
        return heaviside(x, strict, kind, slope)

    @staticmethod
    def backward(ctx: Any, g: Tensor):
        (x,) = ctx.saved_tensors
        return g * surrogate_grad(x, ctx.kind, ctx.slope), None, None, None


def spike(x: Tensor, kind: str, slope: float, strict: bool = False) -> Tensor:
    if kind == "smooth":
        return torch.sigmoid(slope * x)
    return SpikeFn.apply(x, kind, slope, strict)


# ---------------------------------------------------------------------------------------- helpers
def _t(x: Any, like: Tensor) -> Tensor:
    return x if isinstance(x, Tensor) else torch.as_tensor(x, dtype=like.dtype, device=like.device)


def _like(*xs: Any) -> Tensor:
    """The tensor whose dtype and device numbers adopt: a floating-point one where there is one."""
    tensors = [x for x in xs if isinstance(x, Tensor)]
    return next((x for x in tensors if x.is_floating_point()), tensors[0])


def minimum(a: Any, b: Any) -> Tensor:
    ref = _like(a, b)
    return torch.minimum(_t(a, ref), _t(b, ref))


def maximum(a: Any, b: Any) -> Tensor:
    ref = _like(a, b)
    return torch.maximum(_t(a, ref), _t(b, ref))


def clip(x: Any, lo: Any, hi: Any) -> Tensor:
    """torch.clamp: on a bound the gradient goes to x (inclusive), like the symbolic derivative."""
    if not isinstance(x, Tensor):
        return minimum(maximum(x, lo), hi)
    return torch.clamp(x, min=lo, max=hi)


def where(c: Any, a: Any, b: Any, like: Tensor | None = None) -> Tensor:
    ref = like if like is not None else _like(a, b, c)
    cond = c if isinstance(c, Tensor) else _t(c, ref)
    cond = cond if cond.dtype == torch.bool else cond != 0
    return torch.where(cond, _t(a, ref), _t(b, ref))


def land(a: Any, b: Any) -> Tensor:
    ref = _like(a, b)
    return (_t(a, ref) != 0) & (_t(b, ref) != 0)


def lor(a: Any, b: Any) -> Tensor:
    ref = _like(a, b)
    return (_t(a, ref) != 0) | (_t(b, ref) != 0)


def lnot(a: Tensor) -> Tensor:
    return a == 0


def sum_to(g: Tensor, shape: torch.Size) -> Tensor:
    """Sum a broadcast gradient back to ``shape`` (the adjoint of broadcasting)."""
    if g.shape == shape:
        return g
    lead = g.dim() - len(shape)
    if lead:
        g = g.sum(dim=tuple(range(lead)))
    dims = tuple(i for i, n in enumerate(shape) if n == 1 and g.shape[i] != 1)
    return g.sum(dim=dims, keepdim=True) if dims else g


def _bshape(*shapes: tuple[int, ...]) -> tuple[int, ...]:
    """The broadcast of ``shapes``: ``torch.broadcast_shapes`` without its symbolic-shape machinery, which made
    an eager SMA window at B 8 (one thread) take 54 instead of 39 ms."""
    nd = max((len(s) for s in shapes), default=0)
    out = [1] * nd
    for s in shapes:
        off = nd - len(s)
        for i, n in enumerate(s):
            if n != 1:
                o = out[off + i]
                if o == 1:
                    out[off + i] = n
                elif o != n:
                    raise RuntimeError(f"shapes {[tuple(x) for x in shapes]} do not broadcast")
    return tuple(out)


_SPLITS: dict[tuple[Any, ...], tuple[tuple[bool, ...], list[int], int]] = {}  # shapes -> (outer?, reduced, nd)


def _split_factors(shape: torch.Size, factors: tuple[Any, ...]) -> tuple[float, list[Tensor], list[Tensor], list[int], int]:
    """(number, inner, outer, reduced dims) of a product summed to ``shape``: outer factors are constant along
    every summed dimension, so they can multiply the (small) sum instead of the (large) product. The split
    depends on the shapes only and is memoised by them (an eager window asks the same dozen a step)."""
    num, tensors = 1.0, []
    for f in factors:
        if isinstance(f, Tensor):
            tensors.append(f)
        else:
            num *= float(f)
    key = (tuple(shape), *(t.shape for t in tensors))
    split = _SPLITS.get(key)
    if split is None:
        nd = max(len(shape), *(t.dim() for t in tensors))
        full = (1,) * nd + _bshape(*(t.shape for t in tensors))
        full = full[len(full) - nd:]
        target = (1,) * (nd - len(shape)) + tuple(shape)
        reduced = [d for d in range(nd) if target[d] == 1 and full[d] != 1]
        is_outer = tuple(bool(reduced) and all(((1,) * (nd - t.dim()) + tuple(t.shape))[d] == 1 for d in reduced)
                         for t in tensors)
        split = _SPLITS[key] = (is_outer, reduced, nd)
        if len(_SPLITS) > 4096:  # shapes of many batch sizes: start afresh rather than grow without bound
            _SPLITS.clear()
    is_outer, reduced, nd = split
    outer = [t for t, o in zip(tensors, is_outer) if o]
    inner = [t for t, o in zip(tensors, is_outer) if not o]
    return num, inner, outer, list(reduced), nd


def _product(ts: list[Tensor]) -> Tensor:
    """The product of ``ts``, smallest first, in one fresh buffer where the shapes allow."""
    ts = sorted(ts, key=lambda t: t.numel())
    acc = ts[0] * ts[1]
    for t in ts[2:]:
        acc = acc.mul_(t) if _bshape(acc.shape, t.shape) == acc.shape else acc * t
    return acc


def sum_prod(shape: torch.Size, *factors: Any) -> Tensor:
    """``sum_to(f1 * f2 * ..., shape)`` in fewer passes over the large operands (the rules' adjoints): numbers and
    factors constant along the summed dimensions multiply the sum; the rest multiply smallest first, in place."""
    num, inner, outer, reduced, nd = _split_factors(shape, factors)
    if not inner:
        out = outer[0] if len(outer) == 1 else _product(outer)
    else:
        out = inner[0] if len(inner) == 1 else _product(inner)
        off = nd - out.dim()
        dims = tuple(d - off for d in reduced if d >= off and out.shape[d - off] != 1)
        out = out.sum(dim=dims, keepdim=True) if dims else out
        if outer:
            out = out * (outer[0] if len(outer) == 1 else _product(outer))
    return sum_to(out * num if num != 1.0 else out, shape)


def acc_prod(acc: Tensor, sign: float, shape: torch.Size, *factors: Any) -> Tensor:
    """``acc + sign * sum_to(f1 * f2 * ..., shape)``; with nothing to sum, one ``torch.addcmul``."""
    num, inner, outer, reduced, _ = _split_factors(shape, factors)
    if not reduced and len(inner) >= 2:
        k_big = max(range(len(inner)), key=lambda k: inner[k].numel())
        big = inner[k_big]
        rest = inner[:k_big] + inner[k_big + 1:]  # by position: a factor may repeat
        small = rest[0] if len(rest) == 1 else _product(rest)
        if _bshape(big.shape, small.shape) == acc.shape:
            return torch.addcmul(acc, big, small, value=sign * num)
    return torch.add(acc, sum_prod(shape, *factors), alpha=sign)


def add_prods(*monomials: tuple[Any, ...]) -> Any:
    """``Σ sign · f1 · f2 · ...`` over the monomials ``(sign, f1, f2, ...)`` (a rule's update): each product is one
    ``addcmul`` of its largest tensor with the product of the others, accumulated in one buffer."""
    acc: Any = None
    owned = False  # acc is a buffer made here (safe to update in place), not one of the operands
    const = 0.0
    for sign, *fs in monomials:
        num, ts = float(sign), []
        for f in fs:
            if isinstance(f, Tensor):
                ts.append(f)
            else:
                num *= float(f)
        if not ts:
            const += num
            continue
        k_big = max(range(len(ts)), key=lambda k: ts[k].numel())
        big = ts[k_big]
        rest = ts[:k_big] + ts[k_big + 1:]  # by position: a factor may repeat (lr * lr)
        small: Any = None if not rest else rest[0] if len(rest) == 1 else _product(rest)
        if acc is None:
            acc = big if small is None else big * small
            owned = small is not None
            if num != 1.0:
                acc, owned = (acc.mul_(num) if owned else acc * num), True
            continue
        shape = _bshape(acc.shape, big.shape, *(() if small is None else (small.shape,)))
        if owned and shape == acc.shape:
            acc = acc.add_(big, alpha=num) if small is None else acc.addcmul_(big, small, value=num)
        else:
            acc = torch.add(acc, big, alpha=num) if small is None else torch.addcmul(acc, big, small, value=num)
            owned = True
    if acc is None:
        return const
    return acc + const if const else acc


ACTIVATIONS = {
    "identity": nn.Identity,
    "relu": nn.ReLU,
    "elu": nn.ELU,
    "tanh": nn.Tanh,
    "sigmoid": nn.Sigmoid,
    "leaky_relu": nn.LeakyReLU,
    "softplus": nn.Softplus,
}


def draw(init: Mapping[str, Any], shape: tuple[int, ...], gen: np.random.Generator, fan_in: int = 1) -> Tensor:
    """A float64 tensor drawn from an IR init (``snnspec.initializers``: the same values in every backend), so
    a float64 model holds the spec's values exactly."""
    return torch.from_numpy(initializers.draw(init, shape, gen, fan_in))


def _assign(p: Tensor, value: np.ndarray) -> None:
    """Replace a module parameter by a drawn float64 value (the model is cast to its dtype afterwards)."""
    p.data = torch.from_numpy(np.ascontiguousarray(value))


# ---------------------------------------------------------------------------------------- modules
NARROW_IN = 64  # Linear layers with at most this many inputs take their weight gradient as (X^T G)^T


class _NarrowLinearFn(torch.autograd.Function):
    """y = x W^T + b with the weight gradient computed as (x^T g)^T.

    For a layer with few inputs over many rows (mu's 4 -> 256 on T*B = 7680 rows) MKL's ``g^T x`` (the
    [out, rows] x [rows, in] product torch's own Linear backward forms) is 4x slower on this machine's CPU
    than ``x^T g`` transposed: 1.7 vs 0.4 ms. The arithmetic is the same."""

    @staticmethod
    def forward(ctx: Any, x: Tensor, weight: Tensor, bias: Tensor | None) -> Tensor:
        ctx.save_for_backward(x, weight)
        ctx.has_bias = bias is not None
        return nn.functional.linear(x, weight, bias)

    @staticmethod
    def backward(ctx: Any, g: Tensor):
        x, weight = ctx.saved_tensors
        g2, x2 = g.reshape(-1, g.shape[-1]), x.reshape(-1, x.shape[-1])
        gx = g @ weight if ctx.needs_input_grad[0] else None
        gw = (x2.t() @ g2).t() if ctx.needs_input_grad[1] else None
        gb = g2.sum(0) if ctx.has_bias and ctx.needs_input_grad[2] else None
        return gx, gw, gb


class Linear(nn.Linear):
    """``nn.Linear`` (same parameters, same state_dict) whose backward suits narrow inputs (``_NarrowLinearFn``)."""

    def forward(self, x: Tensor) -> Tensor:
        if self.in_features > NARROW_IN or not torch.is_grad_enabled():
            return super().forward(x)
        return _NarrowLinearFn.apply(x, self.weight, self.bias)


class MLP(nn.Module):
    def __init__(self, layers: list[list[int]], activation: str, output_activation: str, gen: np.random.Generator) -> None:
        super().__init__()
        mods: list[nn.Module] = []
        for i, (a, b) in enumerate(layers):
            lin = Linear(a, b)
            W, bias = initializers.linear_params(gen, a, b)
            _assign(lin.weight, W.T)
            _assign(lin.bias, bias)
            mods.append(lin)
            mods.append(ACTIVATIONS[activation if i < len(layers) - 1 else output_activation]())
        self.net = nn.Sequential(*mods)

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


class ConvHistory(nn.Module):
    """Per-step linear embedding, 1-D convolutions over the window, a linear head (RMA's adaptation module)."""

    def __init__(self, meta: Mapping[str, Any], gen: np.random.Generator) -> None:
        super().__init__()
        act = ACTIVATIONS[meta["activation"]]
        (a, b) = meta["layers"][0]
        self.embed = nn.Sequential(Linear(a, b), act())
        convs: list[nn.Module] = []
        for c in meta["convs"]:
            convs += [nn.Conv1d(c["in"], c["out"], c["kernel"], c["stride"]), act()]
        self.convs = nn.Sequential(*convs)
        (a, b) = meta["layers"][-1]
        self.head = nn.Sequential(Linear(a, b), ACTIVATIONS[meta["output_activation"]]())
        params = initializers.conv_history_params(meta, gen)
        for lin, (W, bias) in ((self.embed[0], params["embed"]), (self.head[0], params["head"])):
            _assign(lin.weight, W.T)
            _assign(lin.bias, bias)
        for conv, (W, bias) in zip(self.convs[0::2], params["convs"]):
            _assign(conv.weight, W)
            _assign(conv.bias, bias)

    def forward(self, x: Tensor) -> Tensor:  # x: [..., H, F]
        lead = x.shape[:-2]
        h = self.embed(x.reshape(-1, *x.shape[-2:]))  # [N, H, E]
        h = self.convs(h.transpose(1, 2))  # [N, C, L]
        return self.head(h.flatten(1)).reshape(*lead, -1)


class Constant(nn.Module):
    def __init__(self, meta: Mapping[str, Any], gen: np.random.Generator) -> None:
        super().__init__()
        self.value = nn.Parameter(draw(meta["init"], (meta["size"],), gen))
        self.act = ACTIVATIONS[meta["output_activation"]]()

    def forward(self, like: Tensor) -> Tensor:  # like: any tensor [..., *] giving the leading shape
        return self.act(self.value).expand(*like.shape[:-1], -1)


# ---------------------------------------------------------------------------------------- runtime
class _Inputs(dict):
    """The inputs of a window; a missing one is named in the error."""

    def __init__(self, data: Mapping[str, Tensor], known: Mapping[str, Any]) -> None:
        super().__init__(data)
        self.known = known

    def __missing__(self, key: str) -> Tensor:
        raise KeyError(f"missing input '{key}' (size {self.known[key]['size']}); this network reads {list(self.known)}")


class Runtime(nn.Module, io_checks.ModelIO):
    """The model API every generated network shares.

    ``init_state(B)``, ``step(inputs, state)``, ``run(window, state)``, ``reset_rows(state, done)``,
    ``detach_state(state)``, ``trace_penalty(state)``. Inputs are dicts by input name: ``[B, size]`` for
    a step, ``[T, B, size]`` for a window (``[..., history, size]`` for windowed inputs)."""

    META: dict[str, Any] = {}
    #: segment length of the checkpointed stepped loop; None: checkpoint only when the window's per-synapse
    #: activations would exceed ``checkpoint_budget`` bytes (recomputation costs a second forward pass)
    checkpoint_steps: int | None = None
    checkpoint_budget: int = 2 << 30

    def __init__(self, device: str | torch.device = "cpu", dtype: torch.dtype = torch.float32, seed: int = 0,
                 surrogate: str | None = None, compile: bool = False) -> None:
        super().__init__()
        if compile:
            self.compile_kernels()
        meta = self.META
        self.surrogate_override = surrogate  # "smooth": sigmoid forward everywhere (for gradient checks)
        gen = np.random.default_rng(seed)  # the fixed backend draws the same values from the same seed
        self.params = nn.ParameterDict()
        self._buffers_names: list[str] = []
        for t in meta["tensors"]:
            value = draw(t["init"], tuple(t["shape"]), gen, t.get("fan_in", 1)) if "init" in t else torch.full(tuple(t["shape"]), float(t["value"]), dtype=torch.float64)
            if t.get("mask"):
                m = meta["masks"][t["name"]]
                mask = torch.from_numpy(initializers.connectivity_mask(tuple(t["shape"]), m["p"], m["seed"], m.get("rows"))).to(value.dtype)
                self.register_buffer(t["name"] + "__mask", mask)
                value = value * mask
            if t["learnable"]:
                self.params[t["name"]] = nn.Parameter(value)
            else:
                self.register_buffer(t["name"], value)
                self._buffers_names.append(t["name"])
        self.mods = nn.ModuleDict()
        for name, m in meta["modules"].items():
            if m["module"] == "mlp":
                self.mods[name] = MLP(m["layers"], m["activation"], m["output_activation"], gen)
            elif m["module"] == "conv_history":
                self.mods[name] = ConvHistory(m, gen)
            else:
                self.mods[name] = Constant(m, gen)
        self.to(device=device, dtype=dtype)
        self._dtype = dtype
        self._device = torch.device(device)

    def compile_kernels(self) -> None:
        """Hand the plasticity kernels of this generated module to ``torch.compile`` (fused loops: far fewer
        passes over the per-sample weights; the first call compiles, which takes seconds)."""
        import sys

        kernels = getattr(sys.modules[type(self).__module__], "KERNELS", {})
        for name, fn in list(kernels.items()):
            if not getattr(fn, "_snnspec_compiled", False):
                compiled = torch.compile(fn, dynamic=False)
                compiled._snnspec_compiled = True
                kernels[name] = compiled

    # -- parameters ---------------------------------------------------------------------------
    def tensors(self) -> dict[str, Tensor]:
        """Every parameter and constant by its generated name (weights masked where sparse)."""
        out: dict[str, Tensor] = {n: getattr(self, n) for n in self._buffers_names}
        for n, p in self.params.items():
            out[n] = p * getattr(self, n + "__mask") if n + "__mask" in self._buffers else p
        return out

    @property
    def device(self) -> torch.device:
        return self._device

    def _apply(self, fn, recurse=True):  # keep the recorded device in step with .to()/.cuda()
        out = super()._apply(fn, recurse)
        first = next(iter(self.buffers()), None) if hasattr(self, "_dtype") else None
        if first is None and hasattr(self, "_dtype"):
            first = next(iter(self.parameters()), None)
        if first is not None:
            self._device = first.device
            if first.is_floating_point():
                self._dtype = first.dtype
        return out

    # -- state --------------------------------------------------------------------------------
    def init_state(self, batch: int) -> dict[str, Tensor]:
        """The state of ``batch`` fresh samples (step counter 0: the first step is t = 1)."""
        dev, dt = self.device, self._dtype
        st: dict[str, Tensor] = {}
        for s in self.META["state"]:
            st[s["name"]] = torch.full((batch, *s["shape"]), float(s["init"]), device=dev, dtype=dt)
        return st

    def reset_rows(self, state: Mapping[str, Tensor], done: Tensor) -> dict[str, Tensor]:
        """Reset the rows where ``done`` (bool ``[B]``) to the initial state; other rows are untouched."""
        done = torch.as_tensor(done, device=self.device)
        io_checks.check_done(done, state)
        fresh = self.init_state(done.shape[0])
        out = {}
        for k, v in state.items():
            mask = done.view(-1, *([1] * (v.dim() - 1))).to(torch.bool)
            out[k] = torch.where(mask, fresh[k], v)
        return out

    @staticmethod
    def detach_state(state: Mapping[str, Tensor]) -> dict[str, Tensor]:
        """Cut the graph (truncated BPTT): the same values, no history."""
        return {k: v.detach() for k, v in state.items()}

    def trace_penalty(self, state: Mapping[str, Tensor]) -> Tensor:
        """The synaptic trace penalty: mean square of every per-synapse rule state and plastic deviation dW,
        averaged over samples and summed over plastic projections (scale it by the spec's coefficient)."""
        terms = [state[k].pow(2).mean() for k in self.META["synapse_state"]]
        return torch.stack(terms).sum() if terms else torch.zeros((), device=self.device)

    # -- running --------------------------------------------------------------------------------
    def _check_inputs(self, inputs: Mapping[str, Tensor], lead: tuple[str, ...]) -> None:
        """Raise a readable error unless every input the network reads is a float tensor ``[*lead, (history,) size]``."""
        io_checks.check_inputs(self.META["inputs"], inputs, lead)
        for k, v in inputs.items():
            if k not in self.META["inputs"]:
                continue
            if not isinstance(v, Tensor):
                raise TypeError(f"input '{k}' is a {type(v).__name__}; pass a tensor (torch.as_tensor(x, dtype={self._dtype}))")
            if not v.is_floating_point():
                raise ValueError(f"input '{k}' is {v.dtype}; inputs are floating point ({self._dtype}): pass it as .to({self._dtype})")

    def _drawn(self, given: Mapping[str, Tensor], state: Mapping[str, Tensor], steps: int | None) -> dict[str, Tensor]:
        """The sourced inputs not in ``given`` (``snnspec.sources``, drawn on the host from the rows' step
        counters ``state["t"]`` for a whole window at once), ``[T, B, size]``; T is ``steps``, or the leading
        size of the given inputs."""
        if all(k in given for k in sources.sourced(self.META["inputs"])):
            return {}
        if "t" not in state:
            raise KeyError("the state has no step counter 't'; pass the state of init_state(batch)")
        if steps is None:
            if not given:
                raise ValueError("this network draws every input itself (inputs.*.source): pass steps=T to run()")
            steps = int(next(iter(given.values())).shape[0])
        t0 = state["t"].detach().cpu().numpy().astype(np.int64)
        gen = sources.fill(self.META["inputs"], given, t0, steps)
        return {k: torch.from_numpy(v).to(self._dtype).to(self.device) for k, v in gen.items()}

    def run(self, inputs: Mapping[str, Tensor], state: Mapping[str, Tensor], outputs: Iterable[str] | None = None,
            steps: int | None = None) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        """Run a window: ``inputs[name]`` is ``[T, B, ...]``; returns outputs ``[T, B, size]`` and the new state.
        ``outputs`` may also name populations (their spikes, or a non-spiking model's output): probes.
        Inputs with a source (``inputs.*.source``) are drawn when not given; ``steps`` is T when none is."""
        inputs = {**inputs, **self._drawn(inputs, state, steps)}
        need = set(self.output_names if outputs is None else outputs)
        probes = set(self.META.get("probes", ()))
        unknown = need - set(self.output_names) - probes
        if unknown:
            raise KeyError(f"unknown outputs {sorted(unknown)}; this network has {self.output_names} and the populations {sorted(probes)}")
        self._check_inputs(inputs, io_checks.WINDOW)
        T, B = io_checks.window_size(self.META["inputs"], inputs)
        dev = self.device
        for k, v in inputs.items():
            other_device = v.device.type != dev.type or (dev.index is not None and v.device.index not in (None, dev.index))
            if v.is_floating_point() and v.dtype != self._dtype or other_device:
                raise ValueError(f"input '{k}' is {v.dtype} on {v.device} but the model is {self._dtype} on {self.device}: "
                                 f"pass it as .to({self._dtype}, '{self.device}') or load the model with dtype={v.dtype}")
        io_checks.check_state((v["name"] for v in self.META["state"]), state, B)
        inputs = _Inputs(inputs, self.META["inputs"])
        nodes = {self.META["outputs"].get(n, n) for n in need}
        out, st = self._run(self.tensors(), inputs, dict(state), T, nodes)
        return {k: v for k, v in out.items() if k in need}, st

    def forward(self, inputs: Mapping[str, Tensor], state: Mapping[str, Tensor], outputs: Iterable[str] | None = None
                ) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        """``run`` (so that ``torch.func.functional_call`` and hooks work)."""
        return self.run(inputs, state, outputs)

    def step(self, inputs: Mapping[str, Tensor], state: Mapping[str, Tensor], outputs: Iterable[str] | None = None
             ) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        """One step: ``inputs[name]`` is ``[B, ...]``; returns outputs ``[B, size]`` and the new state."""
        inputs = {**inputs, **{k: v[0] for k, v in self._drawn(inputs, state, 1).items()}}
        self._check_inputs(inputs, io_checks.STEP)
        out, st = self.run({k: v.unsqueeze(0) for k, v in inputs.items()}, state, outputs)
        return {k: v[0] for k, v in out.items()}, st

    def _loop(self, body: Any, T: int, carry: tuple[Tensor, ...], win: tuple[Tensor, ...]) -> tuple[tuple[Tensor, ...], list[Tensor]]:
        """Step ``body(k, carry, win) -> (carry, outs)`` over the window, checkpointing segments under autograd
        so backpropagation through the plastic weights keeps only the segment boundaries."""
        seg = T
        if torch.is_grad_enabled():
            if self.checkpoint_steps is None:
                ref = carry[0] if carry else None
                batch = ref.shape[0] if ref is not None else 1
                per_step = batch * self.META.get("synapse_elements", 0) * 4 * 4  # ~4 live synapse tensors a step
                seg = 5 if per_step * T > self.checkpoint_budget else T
            elif self.checkpoint_steps:
                seg = self.checkpoint_steps

        # per-step views of every window, formed once: autograd then gathers their gradients in one node at the
        # end, where indexing each step (a select) would fill a zero window-sized gradient per use per step
        steps = tuple(w.unbind(0) for w in win)

        def segment(k0: int, k1: int, *flat: Tensor):
            c = flat
            outs: list[list[Tensor]] = []
            for k in range(k0, k1):
                c, o = body(k, c, steps)
                outs.append(o)
            stacked = [torch.stack(col) for col in zip(*outs)] if outs and outs[0] else []
            return (*c, *stacked)

        pieces: list[list[Tensor]] = []
        n = len(carry)
        for k0 in range(0, T, seg):
            k1 = min(T, k0 + seg)
            if seg < T:
                res = checkpoint(segment, k0, k1, *carry, use_reentrant=False)
            else:
                res = segment(k0, k1, *carry)
            carry = tuple(res[:n])
            pieces.append(list(res[n:]))
        outs = [torch.cat(col) for col in zip(*pieces)] if pieces and pieces[0] else []
        return carry, outs

    def _run(self, P: dict[str, Tensor], X: Mapping[str, Tensor], st: dict[str, Tensor], T: int, need: set[str]
             ) -> tuple[dict[str, Tensor], dict[str, Tensor]]:  # pragma: no cover - generated
        raise NotImplementedError
