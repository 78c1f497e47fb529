"""Forward + backward time of the SMA policy SNN in snnspec's Torch backend, against snnTorch, Norse and an MLP floor.

    python benchmarks/torch_backend.py                      # CPU, 2 threads, batch 256, 30 steps, 10 runs
    python benchmarks/torch_backend.py --device cuda        # the same on a GPU
    python benchmarks/torch_backend.py --skip-peers         # snnspec and the floor only

Every contender runs the same non-plastic network, 48 -> 512 -> 128 -> 64 LIF -> 12 linear readout
(alpha = exp(-1/10), threshold 1, reset by subtraction, no biases), on the same input x [T, B, 48] and the
same fixed random target [T, B, 12]. One iteration = zero the grads, run the T steps, MSE of the 12
readouts over all steps, backward. After warm-up iterations the contenders are timed in turn, one iteration
each per round, for --runs rounds (a shared machine's drifting speed then hits all alike); medians reported.

  snnspec   specs/sma_nonplastic.yaml through snnspec.load(..., backend="torch")
  snntorch  snnTorch `Leaky` neurons (fast-sigmoid surrogate, slope 25)
  norse     Norse `LIFBoxCell` with dt = 1 and 1/tau_mem = 1 - alpha (see bench_norse)
  floor     the same Linear shapes with ReLU over all T*B rows at once: the matrix-multiply floor
  plastic   specs/sma.yaml (the 128 -> 64 projection plastic) in snnspec, same batch; its peak memory is
            measured for one window at --big-batch in a separate process
  plastic_floor  the floor plus the plastic network's encoder mu (its own module) over all T*B rows: the
            matmuls the plastic network does before any plasticity
  plastic_const  specs/sma_plastic.yaml: the same plastic projection and rule, its modulators learned
            constants instead of mu(e) (no encoder): the cost of the plasticity alone

Ends with one JSON line. Ratios: vs_snntorch = snntorch_ms / snnspec_ms (> 1: snnspec faster), vs_norse
likewise, vs_floor = snnspec_ms / floor_ms, plastic_vs_nonplastic = plastic_ms / snnspec_ms, and for context
plastic_vs_plastic_floor = plastic_ms / plastic_floor_ms, plastic_floor_vs_nonplastic,
plastic_const_vs_nonplastic = plastic_const_ms / snnspec_ms.
Goals (issue 3): vs_snntorch >= 2, vs_norse > 1, vs_floor <= 1.25, plastic_vs_nonplastic <= 2,
plastic_peak_mb <= 4096 at batch 2048. A contender that cannot run is reported as null with the reason.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import torch
import torch.nn.functional as F
from torch import nn

try:
    from snnspec import host_memory
except ImportError:  # snnspec not installed: its contenders are reported unavailable, the peers still run
    host_memory = None

ROOT = Path(__file__).resolve().parents[1]
NONPLASTIC_SPEC = ROOT / "specs" / "sma_nonplastic.yaml"
PLASTIC_SPEC = ROOT / "specs" / "sma.yaml"
PLASTIC_CONST_SPEC = ROOT / "specs" / "sma_plastic.yaml"  # the plastic projection, constant modulators, no mu

SIZES = (48, 512, 128, 64, 12)  # obs -> h1 -> h2 -> h3 -> joints
ALPHA = math.exp(-1 / 10)  # membrane decay per step
THRESHOLD = 1.0
SLOPE = 25.0  # fast-sigmoid surrogate slope


# ----------------------------------------------------------------------------------------------- options


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 2)[2],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="where to run (default cpu)")
    ap.add_argument("--batch", type=int, default=256, help="batch size B of the timed runs (default 256)")
    ap.add_argument("--steps", type=int, default=30, help="time steps T per window (default 30)")
    ap.add_argument("--runs", type=int, default=10, help="timed rounds, one iteration per contender each (default 10)")
    ap.add_argument("--warmup", type=int, default=3, help="untimed iterations before the timed ones (default 3)")
    ap.add_argument("--threads", type=int, default=2, help="torch.set_num_threads (default 2)")
    ap.add_argument("--skip-peers", action="store_true", help="do not run snnTorch and Norse (reported as null)")
    ap.add_argument(
        "--big-batch",
        type=int,
        default=2048,
        help="batch of the plastic window whose peak memory is measured in a subprocess; 0 skips it (default 2048)",
    )
    ap.add_argument("--compile", action="store_true", help="snnspec.load(..., compile=True): torch.compile the plasticity kernels")
    ap.add_argument(
        "--system-malloc",
        action="store_true",
        help="keep glibc's malloc thresholds (default: raise them for every contender, see snnspec.host_memory)",
    )
    ap.add_argument("--seed", type=int, default=0, help="seed of the input, the target and the shared weights")
    # Internal: the subprocess that runs one plastic window and reports its peak memory.
    ap.add_argument("--plastic-window-child", action="store_true", help=argparse.SUPPRESS)
    return ap.parse_args(argv)


# ----------------------------------------------------------------------------------------- shared problem


@dataclass
class Result:
    name: str
    times_ms: list[float] = field(default_factory=list)
    reason: str | None = None  # why it did not run
    actions: torch.Tensor | None = None  # readouts of one forward on the shared weights (sanity check)
    rates: list[float] | None = None  # spike rate of h1, h2, h3 in that forward
    note: str = ""
    copied: bool = False  # snnspec only: whether the shared weights went into its projections
    iteration: Callable[[], None] | None = None  # one forward + backward, ready to time

    @property
    def ms(self) -> float | None:
        return statistics.median(self.times_ms) if self.times_ms else None


def seeded_weights(seed: int, device: str, gain: float = 3.0) -> list[torch.Tensor]:
    """One weight matrix per projection, [out, in] (nn.Linear's layout): uniform, bound gain / sqrt(fan-in).

    nn.Linear's default (gain 1) leaves h2 and h3 almost silent on this input; gain 3 makes every layer fire
    at about 20 %, the regime of a working policy. Dense timings do not depend on it; the sanity check does.
    """
    gen = torch.Generator().manual_seed(seed)
    weights = []
    for n_in, n_out in zip(SIZES[:-1], SIZES[1:]):
        bound = gain / math.sqrt(n_in)
        weights.append((torch.rand(n_out, n_in, generator=gen) * 2 - 1).mul_(bound).to(device))
    return weights


def make_data(seed: int, steps: int, batch: int, device: str) -> tuple[torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed + 1)
    x = torch.randn(steps, batch, SIZES[0], generator=gen)
    target = torch.randn(steps, batch, SIZES[-1], generator=gen)
    return x.to(device), target.to(device)


def sync(device: str) -> None:
    if device == "cuda":
        torch.cuda.synchronize()


def fwd_bwd(module: nn.Module, forward: Callable[[], torch.Tensor], target: torch.Tensor, warmup: int):
    """One iteration (zero the grads, forward() -> readouts [T, B, 12], MSE, backward), run `warmup` times."""

    def iteration() -> None:
        module.zero_grad(set_to_none=True)
        loss = F.mse_loss(forward(), target)
        loss.backward()

    for _ in range(warmup):
        iteration()
    return iteration


def time_round_robin(results: list[Result], args: argparse.Namespace) -> None:
    """--runs rounds of one timed iteration per contender, in turn; appends ms to each result's times_ms."""
    for _ in range(args.runs):
        for r in results:
            if r.reason:
                continue
            sync(args.device)
            t0 = time.perf_counter()
            try:
                r.iteration()
            except Exception as e:  # noqa: BLE001 - only with --warmup 0 can a failure first show here
                traceback.print_exc()
                r.reason, r.times_ms = f"{type(e).__name__}: {e}", []
                continue
            sync(args.device)
            r.times_ms.append((time.perf_counter() - t0) * 1000)


def cpu_busy_s() -> tuple[float, float] | None:
    """(seconds of CPU busy on the whole machine, seconds used by this process and its children), Linux only."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None
    busy = sum(fields) - fields[3] - fields[4]  # all but idle and iowait
    own = os.times()
    return busy / os.sysconf("SC_CLK_TCK"), own.user + own.system + own.children_user + own.children_system


def linear(n_in: int, n_out: int, weight: torch.Tensor, scale: float = 1.0) -> nn.Linear:
    layer = nn.Linear(n_in, n_out, bias=False, device=weight.device)
    with torch.no_grad():
        layer.weight.copy_(weight * scale)
    return layer


# ---------------------------------------------------------------------------------------------- snnspec


COMPILE = False  # --compile: hand the plasticity kernels to torch.compile


def load_snnspec(spec: Path, device: str):
    """The compiled model, or raises RuntimeError with a readable reason."""
    try:
        import snnspec
    except ImportError as e:
        raise RuntimeError(f"cannot import snnspec ({e}); run `pip install -e .`") from e
    if not hasattr(snnspec, "load"):
        raise RuntimeError("snnspec.load does not exist yet (the Torch backend is still being written)")
    return snnspec.load(str(spec), backend="torch", device=device, compile=COMPILE)


def spec_input_sizes(model, spec: Path) -> dict[str, int]:
    """Input name -> size: `model.input_sizes` when the backend has it, else the spec's network.inputs."""
    sizes = getattr(model, "input_sizes", None)
    if sizes:
        return dict(sizes)
    import yaml

    inputs = yaml.safe_load(spec.read_text())["network"]["inputs"]
    return {name: (entry["size"] if isinstance(entry, dict) else int(entry)) for name, entry in inputs.items()}


def spec_inputs(model, spec: Path, x: torch.Tensor, seed: int) -> dict[str, torch.Tensor]:
    """`obs` is the shared x; any other declared input (SMA's `privileged`) is fixed random data."""
    steps, batch, _ = x.shape
    gen = torch.Generator().manual_seed(seed + 2)
    inputs = {}
    for name, size in spec_input_sizes(model, spec).items():
        inputs[name] = x if name == "obs" else torch.randn(steps, batch, size, generator=gen).to(x.device)
    return inputs


def snnspec_projection_weights(model) -> list[torch.Tensor] | None:
    """The four projection weights as [out, in] views, found by shape; None unless each is unambiguous.

    The critic's and mu's layers have other shapes. Where a shape repeats (the plastic projection's per-synapse
    learning rates have its weight's shape), only parameters named like a weight (...W, ...weight) count."""
    named = [(name, p) for name, p in model.named_parameters() if p.dim() == 2]
    found = []
    for n_in, n_out in zip(SIZES[:-1], SIZES[1:]):
        hits = [(name, p if p.shape == (n_out, n_in) else p.t()) for name, p in named
                if p.shape in ((n_out, n_in), (n_in, n_out))]
        if len(hits) > 1:
            hits = [(name, p) for name, p in hits if name.endswith(("W", "weight"))]
        if len(hits) != 1:
            return None
        found.append(hits[0][1])
    return found


def copy_weights_into(model, weights: list[torch.Tensor]) -> bool:
    """Puts the shared weights into the model's projections (in place); False if they cannot be found."""
    found = snnspec_projection_weights(model)
    if found is None:
        return False
    with torch.no_grad():
        for param_view, w in zip(found, weights):
            param_view.copy_(w)
    return True


def snnspec_forward(model, inputs: dict[str, torch.Tensor], batch: int, outputs=("action",)):
    def forward():
        state = model.init_state(batch)
        out, _ = model.run(inputs, state, outputs=outputs)
        return out["action"]

    return forward


NATIVE: bool | None = None  # whether snnspec ran its generated C kernels (set by bench_snnspec)


def native_kernels(model, device: str) -> bool:
    """True when the generated module's native CPU kernels build and are enabled (SNNSPEC_NATIVE, a C compiler)."""
    mod = sys.modules[type(model).__module__]
    kernels = [v for k, v in vars(mod).items() if k.startswith("NATIVE_")]
    return device == "cpu" and bool(kernels) and all(k.enabled() and k.lib() is not None for k in kernels)


def bench_snnspec(args, x, target, weights) -> Result:
    res = Result("snnspec", note=f"{NONPLASTIC_SPEC.relative_to(ROOT)}, backend torch")
    model = load_snnspec(NONPLASTIC_SPEC, args.device)
    res.copied = copy_weights_into(model, weights)
    inputs = spec_inputs(model, NONPLASTIC_SPEC, x, args.seed)
    forward = snnspec_forward(model, inputs, args.batch)
    global NATIVE
    NATIVE = native_kernels(model, args.device)
    res.note += f", native CPU kernels {'on' if NATIVE else 'off'}"
    with torch.no_grad():
        res.actions = forward().detach()
        try:  # spike rates, if run() can emit the hidden populations
            state = model.init_state(args.batch)
            out, _ = model.run(inputs, state, outputs=("action", "h1", "h2", "h3"))
            res.rates = [out[p].float().mean().item() for p in ("h1", "h2", "h3")]
        except Exception as e:  # noqa: BLE001 - optional diagnostics only
            res.note += f" (hidden spikes not among run()'s outputs: {type(e).__name__})"
    res.iteration = fwd_bwd(model, forward, target, args.warmup)
    return res


def bench_plastic(args, x, target, weights, name: str = "plastic", spec: Path = PLASTIC_SPEC) -> Result:
    res = Result(name, note=f"{spec.relative_to(ROOT)}, backend torch")
    model = load_snnspec(spec, args.device)
    res.copied = copy_weights_into(model, weights)
    res.note += "" if res.copied else " (its own weights: projections not found by shape)"
    forward = snnspec_forward(model, spec_inputs(model, spec, x, args.seed), args.batch)
    res.iteration = fwd_bwd(model, forward, target, args.warmup)
    return res


def bench_plastic_const(args, x, target, weights) -> Result:
    return bench_plastic(args, x, target, weights, "plastic_const", PLASTIC_CONST_SPEC)


def resident_bytes(reset_peak: bool = False) -> tuple[int, int]:
    """(current, peak) resident memory of this process in bytes.

    Linux: VmRSS and VmHWM, after resetting the peak to the current value when asked (/proc/self/clear_refs 5).
    getrusage's ru_maxrss cannot be reset, and a child starts with its parent's peak as its own (the kernel
    carries the forking process's high-water mark across exec), which here hid the whole window behind the
    parent's earlier runs. Elsewhere: ru_maxrss for both, so the parent's peak can mask the child's.
    """
    try:
        if reset_peak:
            Path("/proc/self/clear_refs").write_text("5")
        status = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines())
        return int(status["VmRSS"].split()[0]) * 1024, int(status["VmHWM"].split()[0]) * 1024
    except (OSError, KeyError, ValueError):
        maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        maxrss *= 1 if sys.platform == "darwin" else 1024  # bytes on macOS, kB on Linux
        return maxrss, maxrss


def plastic_window_child(args) -> None:
    """Subprocess: one forward + backward window of the plastic net at --batch; prints one JSON line."""
    torch.set_num_threads(args.threads)
    model = load_snnspec(PLASTIC_SPEC, args.device)
    copy_weights_into(model, seeded_weights(args.seed, args.device))
    x, target = make_data(args.seed, args.steps, args.batch, args.device)
    inputs = spec_inputs(model, PLASTIC_SPEC, x, args.seed)
    forward = snnspec_forward(model, inputs, args.batch)
    # Baseline after imports, model construction and the input data.
    if args.device == "cuda":
        torch.cuda.synchronize()
        torch.cuda.reset_peak_memory_stats()
        base = torch.cuda.memory_allocated()
    else:
        base, _ = resident_bytes(reset_peak=True)
    t0 = time.perf_counter()
    model.zero_grad(set_to_none=True)
    F.mse_loss(forward(), target).backward()
    sync(args.device)
    window_ms = (time.perf_counter() - t0) * 1000
    if args.device == "cuda":
        peak = torch.cuda.max_memory_allocated()
    else:
        _, peak = resident_bytes()
    method = ("torch.cuda.max_memory_allocated" if args.device == "cuda" else
              "VmHWM - VmRSS" if Path("/proc/self/clear_refs").exists() else "ru_maxrss")
    print(json.dumps({"peak_mb": (peak - base) / 2**20, "abs_peak_mb": peak / 2**20, "window_ms": window_ms,
                      "method": method}))


def measure_plastic_peak(args) -> dict:
    """Runs plastic_window_child at --big-batch in a fresh interpreter; returns its JSON (or a reason)."""
    cmd = [sys.executable, __file__, "--plastic-window-child", "--device", args.device, "--batch", str(args.big_batch),
           "--steps", str(args.steps), "--threads", str(args.threads), "--seed", str(args.seed)] + (["--compile"] if args.compile else []) + (
        ["--system-malloc"] if args.system_malloc else [])
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if r.returncode != 0:
        tail = (r.stderr.strip().splitlines() or ["(no stderr)"])[-1]
        return {"reason": f"the batch-{args.big_batch} window failed (rc {r.returncode}): {tail}"}
    return json.loads(r.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------------------------- snnTorch


def bench_snntorch(args, x, target, weights) -> Result:
    import snntorch
    from snntorch import surrogate

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.fc = nn.ModuleList(linear(i, o, w) for i, o, w in zip(SIZES[:-1], SIZES[1:], weights))
            self.lif = nn.ModuleList(
                snntorch.Leaky(beta=ALPHA, threshold=THRESHOLD, spike_grad=surrogate.fast_sigmoid(slope=SLOPE),
                               reset_mechanism="subtract")
                for _ in range(3)
            )

        def forward(self, x, record=None):
            mems = [lif.reset_mem() for lif in self.lif]
            readouts = []
            for x_t in x:
                h = x_t
                for k in range(3):
                    h, mems[k] = self.lif[k](self.fc[k](h), mems[k])
                    if record is not None:
                        record[k] += h.mean().item() / len(x)
                readouts.append(self.fc[3](h))  # the readout: the linear output of the last spikes
            return torch.stack(readouts)

    net = Net()
    res = Result("snntorch", note=f"snnTorch {snntorch.__version__} Leaky, fast_sigmoid(25), reset subtract")
    with torch.no_grad():
        res.rates = [0.0, 0.0, 0.0]
        res.actions = net(x, record=res.rates)
    res.iteration = fwd_bwd(net, lambda: net(x), target, args.warmup)
    return res


# ------------------------------------------------------------------------------------------------ Norse


def bench_norse(args, x, target, weights) -> Result:
    import norse
    from norse.torch import LIFBoxCell, LIFBoxParameters
    from norse.torch.functional.reset import reset_subtract

    # LIFBoxCell integrates dv = dt/tau_mem * (v_leak - v + I). With dt = 1, 1/tau_mem = 1 - alpha and
    # v_leak = 0 that is v <- alpha*v + (1 - alpha)*I, so the weights feeding each cell are scaled by
    # 1/(1 - alpha): exactly v <- alpha*v + W x. Norse's "super" surrogate is 1/(|x| + 1)^2 and ignores its
    # alpha argument in Norse 1.1, so the slope is 1 there (the forward pass and the cost are unaffected).
    decay = 1 - ALPHA
    as_t = lambda v: torch.as_tensor(v, device=args.device)  # noqa: E731
    p = LIFBoxParameters(tau_mem_inv=as_t(decay), v_leak=as_t(0.0), v_th=as_t(THRESHOLD), v_reset=as_t(0.0),
                         method="super", alpha=as_t(SLOPE), reset_method=reset_subtract)

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            scales = (1 / decay, 1 / decay, 1 / decay, 1.0)
            self.fc = nn.ModuleList(linear(i, o, w, s) for i, o, w, s in zip(SIZES[:-1], SIZES[1:], weights, scales))
            self.lif = nn.ModuleList(LIFBoxCell(p, dt=1.0) for _ in range(3))

        def forward(self, x, record=None):
            states = [None, None, None]
            readouts = []
            for x_t in x:
                h = x_t
                for k in range(3):
                    h, states[k] = self.lif[k](self.fc[k](h), states[k])
                    if record is not None:
                        record[k] += h.mean().item() / len(x)
                readouts.append(self.fc[3](h))
            return torch.stack(readouts)

    net = Net()
    res = Result("norse", note=f"Norse {norse.__version__} LIFBoxCell, dt 1, 1/tau_mem 1-alpha, reset subtract")
    with torch.no_grad():
        res.rates = [0.0, 0.0, 0.0]
        res.actions = net(x, record=res.rates)
    res.iteration = fwd_bwd(net, lambda: net(x), target, args.warmup)
    return res


# ------------------------------------------------------------------------------------------------ floor


def bench_floor(args, x, target, weights) -> Result:
    """The same four matmuls with ReLU over all T*B rows at once: what any SNN of these shapes costs at least."""
    net = nn.Sequential(*(m for i, o, w in zip(SIZES[:-1], SIZES[1:], weights) for m in (linear(i, o, w), nn.ReLU())))
    net = net[:-1]  # linear readout
    rows, flat_target = x.reshape(-1, SIZES[0]), target.reshape(-1, SIZES[-1])

    def forward():
        return net(rows)

    res = Result("floor", note=f"MLP {'-'.join(map(str, SIZES))} ReLU over {rows.shape[0]} rows")
    res.iteration = fwd_bwd(net, forward, flat_target, args.warmup)
    return res


def bench_plastic_floor(args, x, target, weights) -> Result:
    """The floor's matmuls plus the plastic network's own encoder mu (its module, copied from the compiled
    sma.yaml) over all T*B rows: what the plastic network costs at least before any plasticity."""
    import copy

    mu = copy.deepcopy(load_snnspec(PLASTIC_SPEC, args.device).mods["mu"])
    net = nn.Sequential(*(m for i, o, w in zip(SIZES[:-1], SIZES[1:], weights) for m in (linear(i, o, w), nn.ReLU())))[:-1]
    both = nn.ModuleList([net, mu])
    rows, flat_target = x.reshape(-1, SIZES[0]), target.reshape(-1, SIZES[-1])
    gen = torch.Generator().manual_seed(args.seed + 2)
    n_priv = mu.net[0].in_features
    priv = torch.randn(rows.shape[0], n_priv, generator=gen).to(args.device)

    def forward():
        return net(rows) + mu(priv).mean(-1, keepdim=True)  # mu's output reaches the loss: its backward runs

    res = Result("plastic_floor", note=f"the floor + mu MLP {n_priv}-{'-'.join(str(m.out_features) for m in mu.net if isinstance(m, nn.Linear))} "
                                       f"over {rows.shape[0]} rows")
    res.iteration = fwd_bwd(both, forward, flat_target, args.warmup)
    return res


# ------------------------------------------------------------------------------------------------- main


def attempt(name: str, fn, *fn_args) -> Result:
    """Runs one contender; a failure becomes a null result with its reason (the traceback goes to stderr)."""
    try:
        return fn(*fn_args)
    except ImportError as e:  # a peer that is not installed: the bench extra, see docs/benchmarks.md
        return Result(name, reason=f"cannot import it ({e}); install the peers as docs/benchmarks.md says")
    except RuntimeError as e:
        if "snnspec.load does not exist" not in str(e) and "cannot import snnspec" not in str(e):
            traceback.print_exc()
        return Result(name, reason=str(e))
    except Exception as e:  # noqa: BLE001 - a broken contender must not hide the others
        traceback.print_exc()
        return Result(name, reason=f"{type(e).__name__}: {e}")


def allocator_state() -> str:
    return "glibc malloc defaults (snnspec not importable)" if host_memory is None else host_memory.state()


def ratio(a: float | None, b: float | None) -> float | None:
    return round(a / b, 3) if a is not None and b else None


def main() -> None:
    args = parse_args()
    global COMPILE
    COMPILE = args.compile
    if args.device == "cuda" and not torch.cuda.is_available():
        sys.exit("--device cuda: torch sees no CUDA device")
    # The allocator is process-wide: set it (or not) before any contender allocates, the same for all of them.
    if args.system_malloc:
        os.environ["SNNSPEC_KEEP_FREED_MEMORY"] = "0"
    elif host_memory is not None:
        host_memory.keep_freed_memory()
    if args.plastic_window_child:
        plastic_window_child(args)
        return
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    x, target = make_data(args.seed, args.steps, args.batch, args.device)
    print(f"torch {torch.__version__}, device {args.device}, {torch.get_num_threads()} threads, "
          f"batch {args.batch}, {args.steps} steps, median of {args.runs} rounds after {args.warmup} warm-ups")
    print(f"allocator (all contenders): {allocator_state()}")

    weights = seeded_weights(args.seed, args.device)  # shared by every contender
    results: dict[str, Result] = {}
    results["snnspec"] = attempt("snnspec", bench_snnspec, args, x, target, weights)
    for name, fn in (("snntorch", bench_snntorch), ("norse", bench_norse)):
        skipped = Result(name, reason="--skip-peers")
        results[name] = skipped if args.skip_peers else attempt(name, fn, args, x, target, weights)
    results["floor"] = attempt("floor", bench_floor, args, x, target, weights)
    results["plastic"] = attempt("plastic", bench_plastic, args, x, target, weights)
    results["plastic_floor"] = attempt("plastic_floor", bench_plastic_floor, args, x, target, weights)
    results["plastic_const"] = attempt("plastic_const", bench_plastic_const, args, x, target, weights)
    busy0, wall0 = cpu_busy_s(), time.perf_counter()
    time_round_robin([r for r in results.values() if r.iteration is not None], args)
    # CPU that other processes used during the timed rounds, in cores on average: it inflates every time.
    busy1, wall = cpu_busy_s(), time.perf_counter() - wall0
    others = None if busy0 is None or busy1 is None else max(0.0, (busy1[0] - busy0[0]) - (busy1[1] - busy0[1])) / wall
    peak = {"reason": "--big-batch 0"} if args.big_batch <= 0 else (
        {"reason": "snnspec unavailable"} if results["plastic"].reason else measure_plastic_peak(args))

    ms = {name: (round(r.ms, 2) if r.ms is not None else None) for name, r in results.items()}
    summary = {
        "snnspec_ms": ms["snnspec"],
        "snntorch_ms": ms["snntorch"],
        "norse_ms": ms["norse"],
        "floor_ms": ms["floor"],
        "plastic_ms": ms["plastic"],
        "plastic_peak_mb": round(peak["peak_mb"], 1) if "peak_mb" in peak else None,
        "plastic_peak_method": peak.get("method"),
        "plastic_big_window_ms": round(peak["window_ms"], 1) if "window_ms" in peak else None,
        "vs_snntorch": ratio(ms["snntorch"], ms["snnspec"]),
        "vs_norse": ratio(ms["norse"], ms["snnspec"]),
        "vs_floor": ratio(ms["snnspec"], ms["floor"]),
        "plastic_vs_nonplastic": ratio(ms["plastic"], ms["snnspec"]),
        "plastic_floor_ms": ms["plastic_floor"],
        "plastic_vs_plastic_floor": ratio(ms["plastic"], ms["plastic_floor"]),
        "plastic_floor_vs_nonplastic": ratio(ms["plastic_floor"], ms["snnspec"]),
        "plastic_const_ms": ms["plastic_const"],
        "plastic_const_vs_nonplastic": ratio(ms["plastic_const"], ms["snnspec"]),
        "device": args.device,
        "batch": args.batch,
        "steps": args.steps,
        "threads": torch.get_num_threads(),
        "big_batch": args.big_batch,
        "other_cpu_load": None if others is None else round(others, 2),
        "allocator": allocator_state(),
        "native_kernels": NATIVE,
        "unavailable": {name: r.reason for name, r in results.items() if r.reason},
    }
    if "reason" in peak:
        summary["unavailable"]["plastic_peak_mb"] = peak["reason"]

    # ---- the table
    print()
    if others is not None and others > 0.1:
        print(f"WARNING: other processes kept {others:.2f} cores busy during the timed rounds; the times are inflated.")
    print(f"{'contender':13s} {'median ms':>10s} {'min':>8s} {'max':>8s}  configuration / reason")
    for name, r in results.items():
        if r.reason:
            print(f"{name:13s} {'-':>10s} {'':8s} {'':8s}  unavailable: {r.reason}")
        else:
            print(f"{name:13s} {r.ms:10.2f} {min(r.times_ms):8.2f} {max(r.times_ms):8.2f}  {r.note}")
    if "peak_mb" in peak:
        print(f"plastic window at batch {args.big_batch}: peak {peak['peak_mb']:.1f} MB above baseline "
              f"(absolute {peak['abs_peak_mb']:.1f} MB, {peak['method']}), {peak['window_ms']:.1f} ms "
              "(one cold window)")
    else:
        print(f"plastic window peak memory not measured ({peak['reason']})")
    print()
    goals = (("vs_snntorch", ">= 2"), ("vs_norse", "> 1"), ("vs_floor", "<= 1.25"), ("plastic_vs_nonplastic", "<= 2"))
    for key, goal in goals:
        value = summary[key]
        print(f"{key:22s} {('-' if value is None else f'{value:.3f}'):>8s}   goal {goal}")
    if summary["plastic_floor_vs_nonplastic"] is not None:
        print(f"  (the plastic network's matmuls alone, the floor plus its encoder mu, take {ms['plastic_floor']:.1f} ms = "
              f"{summary['plastic_floor_vs_nonplastic']:.2f} x the non-plastic network; plastic = "
              f"{summary['plastic_vs_plastic_floor']:.2f} x that floor)")
    if summary["plastic_const_vs_nonplastic"] is not None:
        print(f"  (the same plastic projection with constant modulators, no encoder: {ms['plastic_const']:.1f} ms = "
              f"{summary['plastic_const_vs_nonplastic']:.2f} x the non-plastic network)")
    print(f"{'plastic_peak_mb':22s} {('-' if summary['plastic_peak_mb'] is None else summary['plastic_peak_mb']):>8}   "
          f"goal <= 4096 at batch 2048")

    # ---- sanity check (printed, not asserted): same weights -> spike rates of the same order
    print()
    spec = results["snnspec"]
    print("sanity: the same seeded weights in every contender" + (
        "" if spec.reason or spec.copied else " but snnspec (its projection weights were not found by shape)"))
    ref = next((r for r in results.values() if r.actions is not None), None)
    if ref is None:
        print("  skipped: no SNN contender ran")
    for name, r in results.items():
        if r.actions is None:
            continue
        rates = "n/a" if r.rates is None else " ".join(f"{v:.3f}" for v in r.rates)
        rel = (r.actions - ref.actions).norm().item() / max(ref.actions.norm().item(), 1e-12)
        print(f"  {name:10s} spike rate h1 h2 h3: {rates:20s} readout rms {r.actions.pow(2).mean().sqrt().item():.4f}"
              f"   |a - a_{ref.name}| / |a_{ref.name}| = {rel:.3f}")
    if "snntorch" in results and results["snntorch"].actions is not None:
        print("  (snnTorch subtracts the threshold after the decay, v <- beta*v + I - theta*s_prev, and fires on"
              " v > theta:\n   its spike trains drift away from the others', so only its rates should agree, in order)")
    if not spec.reason and not spec.copied:
        print("  (snnspec ran on its own weights: its readouts are not comparable with the peers')")

    print(json.dumps(summary))


if __name__ == "__main__":
    main()
