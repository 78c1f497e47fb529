"""Runtime of the generated fixed-point NumPy code: fitting to a format, rounding, tables and the model API.

Generated modules subclass :class:`Runtime` and implement ``_step`` (one step on integer arrays). State is
a flat ``dict[str, ndarray]`` of int64 (float64 in float mode): per neuron ``[B, N]``; per rule scope
``pre [B, pre, 1]``, ``post [B, 1, post]``, ``synapse [B, pre, post]``, ``projection [B, 1, 1]``; the plastic
weights per sample ``[B, pre, post]``; the step counter ``t`` ``[B]``. Floats appear only at the boundary:
:func:`quantise` of the inputs and the modulators, :func:`dequantise` of the outputs; ANN modules run in
float64 on the host. ``stats`` keeps per variable the integer range every assignment produced and how many
elements saturated (or wrapped): :meth:`Runtime.report` compares it with the representable range.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from snnspec import io_checks
from snnspec import sources
from snnspec.initializers import connectivity_mask, conv_history_params, draw, mlp_params
from snnspec.sources import hash32

M32 = 0xFFFFFFFF


class FixedOverflowError(ArithmeticError):
    """An assignment left its variable's range under the ``error`` overflow policy."""


# ------------------------------------------------------------------------------------- arithmetic
_MIN, _MAX = np.minimum.reduce, np.maximum.reduce


def account(ST: dict[str, list[int]] | None, key: str, mn: int, mx: int, lo: int, hi: int, policy: str,
            count_outside: Callable[[], int]) -> bool:
    """The bookkeeping every target's ``fit`` shares: widen the range used in ``ST[key]``, and when
    [mn, mx] leaves [lo, hi] count the elements outside and raise under the ``error`` policy. True: in range."""
    rec = None
    if ST is not None:
        rec = ST.get(key)
        if rec is None:
            rec = ST[key] = [min(mn, 0), max(mx, 0), 0]
        else:
            rec[0], rec[1] = min(rec[0], mn), max(rec[1], mx)
    if mn >= lo and mx <= hi:
        return True
    bad = count_outside()
    if rec is not None:
        rec[2] += bad
    if policy == "error":
        raise FixedOverflowError(f"{key}: {bad} values left the range [{lo}, {hi}] (overflow policy 'error')")
    return False


def fit(x: Any, lo: int, hi: int, policy: str, key: str, ST: dict[str, list[int]] | None) -> np.ndarray:
    """x fitted to [lo, hi]: ``saturate`` clips, ``wrap`` keeps the low bits (two's complement), ``error``
    raises. The range used and the count of fitted elements are accumulated in ``ST[key]``."""
    if not isinstance(x, np.ndarray) or x.dtype != np.int64:
        x = np.asarray(x, dtype=np.int64)
    if x.size == 0:
        return x
    mn, mx = int(_MIN(x, axis=None)), int(_MAX(x, axis=None))
    if account(ST, key, mn, mx, lo, hi, policy, lambda: int(np.count_nonzero((x < lo) | (x > hi)))):
        return x
    if policy == "wrap":
        span = hi - lo + 1
        return ((x - lo) & (span - 1)) + lo
    return np.clip(x, lo, hi)


def quantise(x: Any, frac: int, lo: int, hi: int, policy: str, key: str, ST: dict[str, list[int]] | None) -> np.ndarray:
    """A float array at the boundary as integers: floor(x * 2**frac + 1/2) (half up), then fitted."""
    q = np.floor(np.asarray(x, dtype=np.float64) * 2.0**frac + 0.5)
    q = np.clip(q, -(2.0**62), 2.0**62).astype(np.int64)
    return fit(q, lo, hi, policy, key, ST)


def dequantise(x: np.ndarray, frac: int) -> np.ndarray:
    return np.asarray(x, dtype=np.float64) * 2.0**-frac


def imatmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The integer product a @ b (b per sample when 3-d) through float64 BLAS. Exact: the generator uses
    it only where the bound analysis proves every partial sum below 2**53."""
    af = a.astype(np.float64)
    bf = b if b.dtype == np.float64 else b.astype(np.float64)
    out = np.matmul(af[:, None, :], bf)[:, 0] if b.ndim == 3 else af @ bf
    return out.astype(np.int64)


def sround(x: Any, k: int, site: int, rng: tuple[int, np.ndarray]) -> np.ndarray:
    """x >> k rounded stochastically: floor((x + r) / 2**k) with r uniform in [0, 2**k) from
    :func:`hash32` (seed, site, the row's step counter t, the element's flat index within the row)."""
    x = np.asarray(x, dtype=np.int64)
    seed, t = rng
    B = x.shape[0] if x.ndim else 1
    n = x.size // max(B, 1)
    idx = np.arange(n, dtype=np.int64).reshape((1,) + x.shape[1:]) if x.ndim else np.int64(0)
    tt = t.reshape((-1,) + (1,) * (x.ndim - 1)) if x.ndim else t
    h = hash32(seed, site, tt, idx)
    r = h >> (32 - k) if k <= 32 else h << (k - 32)
    return (x + r) >> k


def sround_shared(x: Any, k: int, site: int, rng: tuple[int, np.ndarray]) -> np.ndarray:
    """:func:`sround` of a value with no batch axis (parameters only): t = 0, idx its flat index."""
    x = np.asarray(x, dtype=np.int64)
    h = hash32(rng[0], site, np.int64(0), np.arange(x.size, dtype=np.int64).reshape(x.shape))
    r = h >> (32 - k) if k <= 32 else h << (k - 32)
    return (x + r) >> k


def table(fn: Callable[[float], float], t_max: int, frac: int, bits: int, signed: bool) -> np.ndarray:
    """round(fn(t) * 2**frac) for t = 1..t_max (nearest, half up; saturated to the bits), index 0 = t 1."""
    hi = (1 << (bits - 1)) - 1 if signed else (1 << bits) - 1
    lo = -(1 << (bits - 1)) if signed else 0
    vals = [min(max(math.floor(fn(float(t)) * 2.0**frac + 0.5), lo), hi) for t in range(1, t_max + 1)]
    return np.array(vals[:1] + vals, dtype=np.int64)


def fsign(x: float) -> float:
    return float((x > 0) - (x < 0))


# ---------------------------------------------------------------------------------------- modules
ACT = {
    "identity": lambda x: x,
    "relu": lambda x: np.maximum(x, 0.0),
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "tanh": np.tanh,
    "sigmoid": lambda x: 1.0 / (1.0 + np.exp(-x)),
    "leaky_relu": lambda x: np.where(x > 0, x, 0.01 * x),
    "softplus": lambda x: np.logaddexp(0.0, x),
}


class MLP:
    """A float64 MLP on the host (the boundary): layers as (W [in, out], b [out])."""

    def __init__(self, meta: Mapping[str, Any], gen: np.random.Generator) -> None:
        self.layers = [list(layer) for layer in mlp_params(meta["layers"], gen)]
        self.act, self.out_act = ACT[meta["activation"]], ACT[meta["output_activation"]]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        for i, (W, b) in enumerate(self.layers):
            x = x @ W + b
            x = self.act(x) if i < len(self.layers) - 1 else self.out_act(x)
        return x


class ConvHistory:
    """RMA's adaptation module in float64 on the host: a per-frame linear embedding, 1-D convolutions over
    the window, a linear head. Input ``[B, history * size]`` (frames flattened) or ``[B, history, size]``."""

    def __init__(self, meta: Mapping[str, Any], gen: np.random.Generator) -> None:
        self.history = meta["history"]
        params = conv_history_params(meta, gen)
        self.embed, self.head = params["embed"], params["head"]
        self.convs = [(W, b, cv["kernel"], cv["stride"]) for (W, b), cv in zip(params["convs"], meta["convs"])]
        self.act, self.out_act = ACT[meta["activation"]], ACT[meta["output_activation"]]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = x.reshape(x.shape[0], self.history, -1)
        h = self.act(x @ self.embed[0] + self.embed[1]).transpose(0, 2, 1)  # [B, E, H]
        for W, b, k, s in self.convs:
            win = np.lib.stride_tricks.sliding_window_view(h, k, axis=2)[:, :, ::s, :]  # [B, C, L, K]
            h = self.act(np.einsum("bclk,ock->bol", win, W) + b[:, None])
        return self.out_act(h.reshape(h.shape[0], -1) @ self.head[0] + self.head[1])


class Constant:
    def __init__(self, meta: Mapping[str, Any], gen: np.random.Generator) -> None:
        self.value = draw(meta["init"], (meta["size"],), gen)
        self.out_act = ACT[meta["output_activation"]]

    def __call__(self, like: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.out_act(self.value), like.shape[:-1] + self.value.shape).copy()


# ---------------------------------------------------------------------------------------- runtime
class Runtime(io_checks.ModelIO):
    """The model API: ``init_state(B)``, ``step(inputs, state)``, ``run(window, state)``,
    ``reset_rows(state, done)``, ``report()``; ``tensors()`` and ``load_tensors`` move weights between models
    (``load_tensors`` takes floats and quantises them)."""

    META: dict[str, Any] = {}

    def __init__(self, seed: int = 0) -> None:
        meta = self.META
        self.fixed = meta["mode"] == "fixed"
        self.seed = int(meta["seed"])
        self.stats: dict[str, list[int]] = {}
        self.recording: dict[str, np.ndarray] | None = None  # a dict: every population's output of the last step
        gen = np.random.default_rng(seed)
        self.float_tensors: dict[str, np.ndarray] = {}
        self.masks: dict[str, np.ndarray] = {}
        for t in meta["tensors"]:
            shape = tuple(t["shape"])
            value = draw(t["init"], shape, gen, t.get("fan_in", 1)) if "init" in t else np.full(shape, float(t["value"]))
            if t["name"] in meta["masks"]:
                m = meta["masks"][t["name"]]
                mask = connectivity_mask(shape, m["p"], m["seed"], m.get("rows"))
                self.masks[t["name"]] = mask.astype(np.int64 if self.fixed else np.float64)
                value = value * mask
            self.float_tensors[t["name"]] = value
        self.mods: dict[str, Any] = {}
        for name, m in meta["modules"].items():
            self.mods[name] = {"mlp": MLP, "constant": Constant, "conv_history": ConvHistory}[m["module"]](m, gen)
        self.P: dict[str, np.ndarray] = {}
        self.load_tensors(self.float_tensors)

    # -- parameters ---------------------------------------------------------------------------
    def load_tensors(self, values: Mapping[str, Any]) -> None:
        """Set parameters from float arrays (quantised to their formats in fixed mode; saturation counted
        under ``<name>``). Unknown names are an error; missing ones keep their values."""
        fmts = {t["name"]: t["format"] for t in self.META["tensors"]}
        for name, v in values.items():
            if name not in fmts:
                raise KeyError(f"unknown tensor {name!r}; this network has {sorted(fmts)}")
            v = np.asarray(v, dtype=np.float64)
            self.float_tensors[name] = v
            if self.fixed:
                f = fmts[name]
                self.P[name] = quantise(v, f["frac"], f["lo"], f["hi"], f["overflow"], name.replace("__", "."), self.stats)
                self.P[name + "__f64"] = self.P[name].astype(np.float64)  # the same integers, for rt.imatmul
            else:
                self.P[name] = v.copy()

    def load_torch(self, model: Any) -> None:
        """Take the parameters of a Torch-backend model of the same spec: its tensors (quantised here) and
        the layers of its MLP modules (floats on the host)."""
        self.load_tensors({k: v.detach().double().cpu().numpy() for k, v in model.tensors().items() if k in self.float_tensors})
        for name, mod in self.mods.items():
            if isinstance(mod, MLP):
                lins = [m for m in model.mods[name].net if hasattr(m, "weight")]
                mod.layers = [[lin.weight.detach().double().numpy().T.copy(), lin.bias.detach().double().numpy().copy()]
                              for lin in lins]

    def dequantised(self) -> dict[str, np.ndarray]:
        """The parameters as the floats they stand for (the weights a float reference should use)."""
        fmts = {t["name"]: t["format"] for t in self.META["tensors"]}
        if not self.fixed:
            return {k: v.copy() for k, v in self.P.items()}
        return {k: dequantise(v, fmts[k]["frac"]) for k, v in self.P.items() if k in fmts}

    def float_state(self, state: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """A state as the floats it stands for (each variable's integers / 2^frac; the counter ``t`` as is):
        for inspecting a fixed-point run next to a float one."""
        fmts = {s["name"]: s.get("format") for s in self.META["state"]}
        out: dict[str, np.ndarray] = {}
        for k, v in state.items():
            a = np.asarray(v.cpu() if hasattr(v, "cpu") else v)
            f = fmts.get(k)
            out[k] = a.copy() if k == "t" or not self.fixed or f is None else dequantise(a, f["frac"])
        return out

    # -- state --------------------------------------------------------------------------------
    def init_state(self, batch: int) -> dict[str, np.ndarray]:
        """The state of ``batch`` fresh samples (step counter 0: the first step is t = 1)."""
        st: dict[str, np.ndarray] = {}
        dt = np.int64 if self.fixed else np.float64
        for s in self.META["state"]:
            shape = (batch, *s["shape"])
            if s["name"] == "t":
                st["t"] = np.zeros(batch, dtype=np.int64)
            elif self.fixed:
                f = s["format"]
                st[s["name"]] = np.full(shape, quantise(s["init"], f["frac"], f["lo"], f["hi"], "saturate", s["name"], None), dtype=dt)
            else:
                st[s["name"]] = np.full(shape, float(s["init"]), dtype=dt)
        return st

    def reset_rows(self, state: Mapping[str, np.ndarray], done: Any) -> dict[str, np.ndarray]:
        """Fresh state where ``done`` (bool ``[B]``); other rows untouched."""
        done = np.asarray(done, dtype=bool)
        io_checks.check_done(done, state)
        fresh = self.init_state(done.shape[0])
        out = {}
        for k, v in state.items():
            mask = done.reshape((-1,) + (1,) * (v.ndim - 1))
            out[k] = np.where(mask, fresh[k], v)
        return out

    # -- running --------------------------------------------------------------------------------
    def _checked_names(self, X: Mapping[str, Any], outputs: Iterable[str] | None, state: Mapping[str, Any] | None = None
                       ) -> list[str]:
        """The requested output names, after checking that every input is there with a step's shape, that the
        state (when given) is this network's for the inputs' rows, and that every output exists."""
        io_checks.check_inputs(self.META["inputs"], X, io_checks.STEP)
        if state is not None:
            io_checks.check_state((s["name"] for s in self.META["state"]), state, io_checks.step_size(self.META["inputs"], X))
        missing = set(self.META["inputs"]) - set(X)
        if missing:
            raise KeyError(f"missing inputs {sorted(missing)}; this network reads {list(self.META['inputs'])}")
        names = self.output_names if outputs is None else list(outputs)
        unknown = set(names) - set(self.output_names)
        if unknown:
            raise KeyError(f"unknown outputs {sorted(unknown)}; this network has {self.output_names}")
        return names

    def _add_sources(self, inputs: Mapping[str, Any], state: Mapping[str, Any], steps: int | None) -> dict[str, Any]:
        """``inputs`` plus the sourced inputs it lacks (``snnspec.sources``): ``steps`` steps ``[T, B, size]``,
        or one step ``[B, size]`` for None; drawn from the rows' step counters ``state["t"]``."""
        names = sources.sourced(self.META["inputs"])
        if all(k in inputs for k in names):
            return dict(inputs)
        if "t" not in state:
            raise KeyError("the state has no step counter 't'; pass the state of init_state(batch)")
        t = state["t"]
        t0 = np.asarray(t.cpu() if hasattr(t, "cpu") else t, dtype=np.int64)
        gen = sources.fill(self.META["inputs"], inputs, t0, steps or 1)
        return {**inputs, **({k: v[0] for k, v in gen.items()} if steps is None else gen)}

    def _given_steps(self, inputs: Mapping[str, Any], steps: int | None) -> int:
        """T of a window: ``steps``, or the leading size of the inputs given."""
        if steps is not None:
            return int(steps)
        for v in inputs.values():
            return int(v.shape[0]) if hasattr(v, "shape") else len(v)
        raise ValueError("this network draws every input itself (inputs.*.source): pass steps=T to run()")

    def step(self, inputs: Mapping[str, Any], state: Mapping[str, np.ndarray], outputs: Iterable[str] | None = None
             ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """One step: ``inputs[name]`` is ``[B, ...]`` float; returns float outputs ``[B, size]`` and the state.
        ``outputs`` limits what is computed beyond the dynamics (e.g. not the critic)."""
        inputs = self._add_sources(inputs, state, None)
        X = {k: np.asarray(v, dtype=np.float64) for k, v in inputs.items()}
        names = self._checked_names(X, outputs, state)
        out, st = self._step(self.P, X, dict(state), self.stats, {self.META["outputs"][n] for n in names})
        return ({k: v for k, v in out.items() if k in names} if outputs is not None else out), st

    def run(self, inputs: Mapping[str, Any], state: Mapping[str, np.ndarray], outputs: Iterable[str] | None = None,
            steps: int | None = None) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """A window: ``inputs[name]`` is ``[T, B, ...]``; returns outputs ``[T, B, size]`` and the new state.
        Inputs with a source are drawn when not given (``steps``: T when no input is given)."""
        need = list(self.output_names if outputs is None else outputs)
        inputs = self._add_sources(inputs, state, self._given_steps(inputs, steps))
        T = self._window_steps(inputs)
        st = dict(state)
        outs: dict[str, list[np.ndarray]] = {k: [] for k in need}
        for k in range(T):
            o, st = self.step({n: v[k] for n, v in inputs.items()}, st, need)
            for n in need:
                outs[n].append(o[n])
        return {n: np.stack(v) for n, v in outs.items()}, st

    def _window_steps(self, inputs: Mapping[str, Any]) -> int:
        """T of a window, after checking its inputs' shapes (``[T, B, ...]``, one T and one B, T > 0)."""
        X = {k: (v if hasattr(v, "shape") else np.asarray(v)) for k, v in inputs.items()}
        io_checks.check_inputs(self.META["inputs"], X, io_checks.WINDOW)
        return io_checks.window_size(self.META["inputs"], X)[0]

    def _step(self, P: dict[str, np.ndarray], X: dict[str, np.ndarray], st: dict[str, np.ndarray],
              ST: dict[str, list[int]]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:  # pragma: no cover
        raise NotImplementedError

    # -- report ---------------------------------------------------------------------------------
    def report(self) -> list[dict[str, Any]]:
        """Per variable: its format, the representable range, the range used so far (both as reals) and the
        number of elements that were saturated (or wrapped)."""
        rows = []
        for key, f in self.META["formats"].items():
            rec = self.stats.get(key)
            scale = 2.0 ** -f["frac"]
            row = {"variable": key, "class": f["class"], "bits": f["bits"], "frac": f["frac"], "signed": f["signed"],
                   "overflow": f["overflow"], "range": [f["lo"] * scale, f["hi"] * scale]}
            if rec is not None:
                row["used"] = [rec[0] * scale, rec[1] * scale]
                span = max(abs(f["lo"]), abs(f["hi"]))
                row["headroom_bits"] = round(math.log2(span / max(abs(rec[0]), abs(rec[1]), 1)), 2)
                row["overflows"] = rec[2]
            rows.append(row)
        return rows

    def report_text(self) -> str:
        lines = [f"{'variable':<22} {'class':<14} {'bits':>4} {'frac':>4}  {'representable':<26} {'used':<26} {'overflows':>9}"]
        for r in self.report():
            rng = f"[{r['range'][0]:.4g}, {r['range'][1]:.4g}]"
            used = f"[{r['used'][0]:.4g}, {r['used'][1]:.4g}]" if "used" in r else "-"
            lines.append(f"{r['variable']:<22} {r['class']:<14} {r['bits']:>4} {r['frac']:>4}  {rng:<26} {used:<26} {r.get('overflows', '-'):>9}")
        return "\n".join(lines)


# ------------------------------------------------------------------------------------ calibration
def calibrate(model: Runtime, steps: int = 100, batch: int = 8, seed: int = 0) -> list[dict[str, Any]]:
    """Run ``model`` on standard-normal inputs (``steps`` x ``batch``, from ``seed``) and return its report:
    per variable the range used against the representable range and the overflow count."""
    gen = np.random.default_rng(seed)
    window = {}
    for name, meta in model.META["inputs"].items():
        shape = (steps, batch) + ((meta["history"], meta["size"]) if meta["history"] > 1 else (meta["size"],))
        window[name] = gen.standard_normal(shape)
    model.stats.clear()
    model.run(window, model.init_state(batch))
    return model.report()


def write_report(ir: Any, folder: Any, steps: int = 100, batch: int = 8) -> list[Any]:
    """``quantization.txt`` and ``quantization.json`` in ``folder``: the calibration report of ``ir``."""
    import json
    from pathlib import Path

    from snnspec.api import load

    model = load(ir, backend="fixed")
    rows = calibrate(model, steps, batch)
    folder = Path(folder)
    head = (f"quantisation report of {ir.name}: calibration run of {steps} steps x {batch} samples of standard-normal "
            f"inputs; rounding {model.META['rounding']}, seed {model.META['seed']}, t_max {model.META['t_max']}\n")
    (folder / "quantization.txt").write_text(head + model.report_text() + "\n")
    (folder / "quantization.json").write_text(json.dumps({"steps": steps, "batch": batch, "variables": rows}, indent=1) + "\n")
    return [folder / "quantization.txt", folder / "quantization.json"]
