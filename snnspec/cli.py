"""The ``snnspec`` command line: validate, compile, run, train, adapt-test and schema.

Exit codes: 0 success, 2 invalid spec or usage, 1 an internal error (a bug: please report it). Set
``SNNSPEC_DEBUG=1`` to see the traceback of an internal error.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

app = typer.Typer(
    name="snnspec",
    help="A declarative compiler for spiking neural networks with on-line plasticity: YAML specs in, "
    "a graph IR and generated backend code out.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _fail(message: str, code: int = 2) -> None:
    typer.echo(message, err=True)
    raise typer.Exit(code)


def _guard(fn):
    """Run a command body: SpecError -> exit 2 with its message; anything else -> exit 1, no traceback."""

    def run(*args, **kwargs):
        from snnspec.errors import SpecError

        try:
            return fn(*args, **kwargs)
        except SpecError as exc:
            _fail(f"error: {exc}" if not exc.diagnostics else str(exc))
        except typer.Exit:
            raise
        except KeyboardInterrupt:
            _fail("interrupted", 130)
        except Exception as exc:  # pragma: no cover - a bug, reported without a traceback
            if os.environ.get("SNNSPEC_DEBUG"):
                raise
            _fail(f"internal error: {type(exc).__name__}: {exc} (set SNNSPEC_DEBUG=1 for the traceback)", 1)

    run.__name__ = fn.__name__
    run.__doc__ = fn.__doc__
    return run


SpecArg = Annotated[Path, typer.Argument(help="the spec file (YAML)", show_default=False, metavar="SPEC")]


def _network_spec_only(spec: Path, command: str) -> None:
    """``compile`` and ``run`` take network specs: an experiment spec exits 2 naming the network specs it trains."""
    from snnspec.train.experiment import is_experiment

    if not is_experiment(spec):
        return
    from snnspec.errors import SpecError
    from snnspec.spec.loader import display_path
    from snnspec.train.experiment import load_experiment

    try:
        policies = list(dict.fromkeys(display_path(Path(p.policy)) for p in load_experiment(spec).phases))
    except (SpecError, OSError, ValueError):  # the hint only; the error below stands without it
        policies = []
    which = f"; its phases train {', '.join(policies)}" if policies else ""
    _fail(f"error: {spec} is an experiment spec (kind: experiment), and '{command}' takes a network spec{which}. "
          f"Train it with: snnspec train {spec}")


@app.command()
def validate(
    spec: SpecArg,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print nothing on success")] = False,
    profile: Annotated[Optional[str], typer.Option("--profile", "-p", help="experiment specs: check with this profile applied")] = None,
    set_: Annotated[list[str], typer.Option("--set", metavar="KEY=VALUE", help="experiment specs: check with this override (repeatable)")] = [],
) -> None:
    """Check a spec: YAML, schema, includes, equations, symbols, scopes, shapes, cycles and sizes. An
    experiment spec (kind: experiment) is checked with its profile and overrides applied, and so is every
    network spec its phases train.

    Exits 0 when valid, 2 with one located message (file:line:col: field: cause) otherwise."""

    @_guard
    def body() -> None:
        from snnspec.ir.build import build_ir
        from snnspec.spec.check import check_spec
        from snnspec.spec.loader import load_spec
        from snnspec.train.experiment import is_experiment

        t0 = time.perf_counter()
        if is_experiment(spec):
            from snnspec.train.experiment import check_policies, load_experiment

            exp = load_experiment(spec, profile=profile, overrides=set_)
            lines = check_policies(exp)
            if not quiet:
                typer.echo(f"{spec}: ok (experiment '{exp.name}', profile {exp.profile}: {'; '.join(lines)}; "
                           f"{1000 * (time.perf_counter() - t0):.0f} ms)")
            return
        if profile is not None or set_:
            _fail(f"error: --profile and --set apply to experiment specs (kind: experiment); {spec} is a network spec")
        loaded = load_spec(spec)
        if loaded.root.network is None:
            checked = check_spec(loaded)
            what = f"library: {len(checked.neurons)} neuron models, {len(checked.rules)} rules, {len(loaded.schedules)} schedules"
        else:
            ir = build_ir(loaded)
            c = ir.cost
            what = f"network '{ir.name}': {c['populations']} populations, {c['neurons']} neurons, {c['synapses']} synapses ({c['plastic_synapses']} plastic)"
        if not quiet:
            typer.echo(f"{spec}: ok ({what}; {1000 * (time.perf_counter() - t0):.0f} ms)")

    body()


@app.command("compile")
def compile_(
    spec: SpecArg,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", metavar="DIR", help="output folder (default: build/<spec name>)")] = None,
    png: Annotated[Optional[bool], typer.Option("--png/--no-png", help="draw the graph to graph.png (default: when Graphviz is installed; --png falls back to matplotlib)", show_default=False)] = None,
    backend: Annotated[list[str], typer.Option("--backend", "-b", metavar="NAME", help="generate code for this backend (repeatable): torch, fixed (also writes the quantisation report), or an installed one")] = ["torch"],
) -> None:
    """Compile a network spec: write the IR (ir.json, graph.dot, graph.png), summary.txt and, per backend,
    the generated code (torch/<name>.py) to the folder."""

    @_guard
    def body() -> None:
        from snnspec import backend as backends
        from snnspec.api import generate_code
        from snnspec.ir.build import build_ir
        from snnspec.ir.export import write_outputs, write_text

        _network_spec_only(spec, "compile")
        for b in backend:
            if b not in backends.names():
                _fail(f"error: unknown backend '{b}' (available: {', '.join(backends.names())})")
        ir = build_ir(spec)
        folder = out if out is not None else Path("build") / ir.name
        written, summary, notes = write_outputs(ir, folder, png=png)
        for b in backend:
            code, _ = generate_code(ir, b)
            (folder / b).mkdir(exist_ok=True)
            target = folder / b / f"{ir.name}.py"
            write_text(target, code)
            written.append(target)
            written += backends.get(b).compile_outputs(ir, folder / b)  # e.g. fixed: the quantisation report
            for message in getattr(backends.get(b), "warnings", lambda _ir: [])(ir):
                typer.echo(f"warning ({b}): {message}", err=True)
        typer.echo(summary)
        for note in notes:
            typer.echo(f"note: {note}", err=True)
        typer.echo(f"wrote {', '.join(str(p) for p in written)}")

    body()


@app.command("run")
def run_(
    spec: SpecArg,
    steps: Annotated[int, typer.Option("--steps", "-n", min=1, help="how many steps to simulate")] = 1000,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", metavar="DIR", help="output folder (default: runs/<spec name>)")] = None,
    batch: Annotated[int, typer.Option("--batch", min=1, help="independent samples run side by side")] = 1,
    backend: Annotated[str, typer.Option("--backend", "-b", metavar="NAME", help="torch or fixed (float reference of the fixed-point programs)")] = "torch",
    state: Annotated[list[str], typer.Option("--state", "-s", metavar="POP.VAR", help="also record this state variable after every step (repeatable), e.g. a.v")] = [],
    seed: Annotated[int, typer.Option("--seed", help="seed of the initial weights")] = 0,
) -> None:
    """Simulate a network from its spec alone (every input needs a 'source': poisson, constant or step) and
    write DIR/run.npz: the spikes of every spiking population (spikes.<pop>), every output (out.<name>), the
    chosen states (state.<pop>.<var>), all [steps, batch, size], and t_ms."""

    @_guard
    def body() -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        from snnspec.api import BACKENDS
        from snnspec.simulate import save, simulate

        _network_spec_only(spec, "run")
        if backend not in BACKENDS:
            _fail(f"error: unknown backend '{backend}' (available: {', '.join(BACKENDS)})")
        columns = (TextColumn("simulating"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
        with Progress(*columns, transient=True, disable=not sys.stderr.isatty()) as bar:
            task = bar.add_task("run", total=steps)
            record = simulate(spec, steps, batch=batch, backend=backend, seed=seed, states=state,
                              progress=lambda n: bar.advance(task, n))
        folder = out if out is not None else Path("runs") / spec.stem
        target = save(record, folder)
        dt_ms = float(record["t_ms"][0])
        for key, value in record.items():
            if key.startswith("spikes."):
                rate = value.mean() * 1000.0 / dt_ms
                typer.echo(f"{key[7:]}: {value.shape[2]} neurons, {rate:.2f} Hz mean rate")
        typer.echo(f"wrote {target} ({', '.join(k for k in record if k != 't_ms')}; {steps} steps of {dt_ms:g} ms)")

    body()


@app.command()
def train(
    spec: SpecArg,
    profile: Annotated[Optional[str], typer.Option("--profile", "-p", metavar="NAME", help="a profile of the experiment (default: its default_profile), e.g. paper, cpu, smoke")] = None,
    phase: Annotated[list[str], typer.Option("--phase", metavar="NAME", help="run only this phase (repeatable, in the experiment's order; a phase starts from the previous enabled phase's policy in the run directory)")] = [],
    run_dir: Annotated[Optional[Path], typer.Option("--run-dir", metavar="DIR", help="where the run is written (default: runs/<name>-<profile>-<time>)")] = None,
    resume: Annotated[Optional[Path], typer.Option("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", metavar="N", help="seed of weights, environment and action noise (default: the experiment's)")] = None,
    device: Annotated[str, typer.Option("--device", metavar="DEVICE", help="where the networks and the update run: cpu or cuda (the environment stays on the CPU)")] = "cpu",
    threads: Annotated[Optional[int], typer.Option("--threads", min=1, metavar="N", help="threads for torch and MuJoCo (default: the env's nthread)")] = None,
    set_: Annotated[list[str], typer.Option("--set", metavar="KEY=VALUE", help="override a value of the experiment, e.g. --set phases.pretrain.lr=5e-4 (repeatable; YAML values)")] = [],
    start_from: Annotated[Optional[Path], typer.Option("--start-from", metavar="POLICY", help="a policy folder that stands in for the result of the phase before the first one run (e.g. --phase sma --phase plastic --start-from policies/sma_nonplastic_cpu)")] = None,
) -> None:
    """Train an experiment spec (kind: experiment): its phases in order, each from the previous one's policy.

    Writes DIR/experiment.yaml (resolved), per phase a resumable checkpoint after every iteration, kept
    checkpoints, metrics.csv, TensorBoard events and the phase's policy. Exit codes: 0 done, 2 bad spec, option or
    run directory, 3 training stopped (NaN/Inf, a full disk), 130 interrupted (resume with --resume DIR)."""

    @_guard
    def body() -> None:
        from snnspec.train.experiment import load_experiment
        from snnspec.train.runner import TrainError, default_run_dir
        from snnspec.train.runner import train as run_train

        if resume is not None and run_dir is not None and resume != run_dir:
            _fail("error: give either --resume DIR or --run-dir DIR, not both")
        exp = load_experiment(spec, profile=profile, overrides=set_)
        root = resume if resume is not None else (run_dir or default_run_dir(exp))
        if start_from is not None and not (start_from / "weights.pt").is_file():
            _fail(f"error: --start-from {start_from}: not a policy folder (no weights.pt)")
        bar = _TrainProgress()
        try:
            with bar:
                summaries = run_train(exp, root, seed=seed, phases=phase or None, device=device, resume=resume is not None,
                                      threads=threads, start_from=start_from, progress=bar.update, echo=bar.echo)
        except TrainError as exc:
            _fail(f"error: {exc}", exc.code)
        except KeyboardInterrupt:
            _fail(f"interrupted; continue with: snnspec train {spec} --resume {root}", 130)
        for name, s in summaries.items():
            walk = s.get("first_walk") or s.get("last_walk") or {}
            walked = f"walks at {s['first_walk']['samples']:,} samples" if s.get("first_walk") else "does not walk yet"
            typer.echo(f"{name}: {s.get('iterations')} iterations, {s.get('samples', 0):,} samples, {s.get('minutes')} min; "
                       f"{walked} (walk test vx {walk.get('vx', float('nan')):.3f} m/s, falls {walk.get('falls', '-')})")
        typer.echo(f"run: {root}")

    body()


class _TrainProgress:
    """A rich progress bar per phase (iterations, ETA, the latest return and walk test); plain lines when
    stderr is not a terminal."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.console = Console(stderr=True)
        self.live = self.console.is_terminal
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                            TimeRemainingColumn(), TextColumn("{task.fields[info]}"), console=self.console,
                            disable=not self.live)
        self.tasks: dict[str, int] = {}

    def __enter__(self) -> "_TrainProgress":
        self.bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.__exit__(*exc)  # type: ignore[arg-type]

    def echo(self, message: str) -> None:
        self.console.print(message, highlight=False, soft_wrap=True)  # a long path stays on one line

    def update(self, phase: str, iteration: int, total: int, row: dict) -> None:
        def f(key: str, fmt: str) -> str:
            v = row.get(key)
            return format(v, fmt) if isinstance(v, (int, float)) else "-"

        info = (f"reward/step {f('reward_per_step', '.4f')}  return {f('return_mean', '.2f')}  "
                f"len {f('episode_length', '.0f')}  walk vx {f('walk/vx', '.3f')}")
        if phase not in self.tasks:
            self.tasks[phase] = self.bar.add_task(phase, total=total, completed=iteration - 1, info="")
        self.bar.update(self.tasks[phase], completed=iteration, info=info)
        if not self.live and (iteration == 1 or iteration % 10 == 0 or iteration == total or "walk/vx" in row and row["walk/vx"] is not None):
            self.console.print(f"{phase} {iteration}/{total}: {info}", highlight=False, soft_wrap=True)


@app.command("adapt-test")
def adapt_test(
    run_dir: Annotated[Optional[Path], typer.Argument(help="a run directory of snnspec train: its pretrain, plastic, sma and estimator policies are compared", show_default=False, metavar="RUN")] = None,
    policy: Annotated[list[str], typer.Option("--policy", metavar="LABEL=DIR", help="another contender: a policy folder under a label (repeatable), e.g. 'non-adaptive SNN=policies/sma_nonplastic_cpu'")] = [],
    scenario: Annotated[list[str], typer.Option("--scenario", metavar="NAME", help="motor_gain (1.0 -> 0.8), kp (20 -> 12.5), redraw (every robot's four parameters drawn from Table 1's ranges, and drawn again at the step: the training distribution), or PARAM=FROM:TO with PARAM one of motor_gain, kp, kd, friction (e.g. kp=20:15); repeatable (default: motor_gain and kp)")] = [],
    robots: Annotated[int, typer.Option("--robots", min=1, help="robots per contender and scenario")] = 64,
    seconds: Annotated[float, typer.Option("--seconds", min=6.0, help="episode length (s)")] = 20.0,
    step_at: Annotated[float, typer.Option("--step-at", min=5.0, help="when the parameter steps (s)")] = 10.0,
    seed: Annotated[int, typer.Option("--seed", help="the robots' seed (held out from training)")] = 12345,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", metavar="DIR", help="where adapt_test.json and the PNG figures go (default: RUN/adapt_test, else adapt_test/)")] = None,
    threads: Annotated[int, typer.Option("--threads", min=1, metavar="N", help="torch threads")] = 2,
    frozen: Annotated[bool, typer.Option("--frozen", help="also run every plastic contender with its plasticity off (dW held at 0 after every control step): the ablation that says whether the plasticity does the adapting; prints the paired difference per window with its standard error over robots")] = False,
    blind: Annotated[bool, typer.Option("--blind", help="also run every contender that reads the privileged vector e with e held at its pre-step value (the robots still change), and every estimator-driven one with phi's history window held: what knowing the change is worth, as a paired difference like --frozen's")] = False,
) -> None:
    """Step a motor parameter mid-episode and compare how the policies recover.

    Flat ground, a 0.5 m/s forward command, nominal parameters until --step-at, then the motor gain 1.0 -> 0.8
    (or Kp 20 -> 12.5, or any --scenario PARAM=FROM:TO) without a reset. Prints per contender the forward
    velocity and tracking reward in the 5 s before the step, the first 2 s after it and the last 5 s; writes
    adapt_test.json (with standard errors over robots), the velocity over time and, for plastic policies,
    modulators, ||dW|| and a spike raster of the plastic layer."""

    @_guard
    def body() -> None:
        import json

        from snnspec import policy as policy_io
        from snnspec.train import adapt_test as at
        from snnspec.train.runner import configure_threads

        named = []
        for item in policy:
            label, sep, folder = item.partition("=")
            if not sep or not label or not folder:
                _fail(f"error: --policy {item}: expected LABEL=DIR")
            named.append((label, Path(folder)))
        if run_dir is not None and not run_dir.is_dir():
            _fail(f"error: {run_dir}: no such run directory")
        pairs = at.contenders(run_dir, named)
        if not pairs:
            _fail("error: no policies to test: give a run directory with trained phases, or --policy LABEL=DIR")
        for sc in scenario:
            try:
                at.parse_scenario(sc)
            except at.ScenarioError as exc:
                _fail(f"error: --scenario {exc}")
        if step_at + 2 > seconds or seconds - 5 < step_at:
            _fail(f"error: --step-at {step_at:g} must leave at least 5 s after it (--seconds {seconds:g})")
        configure_threads(threads)
        loaded = []
        for label, folder in pairs:
            try:
                pol = policy_io.load(folder)
            except policy_io.PolicyError as exc:
                _fail(f"error: {exc}")
            loaded.append((label, folder, pol, ""))
            if frozen and at.plastic_layer(pol) is not None:
                loaded.append((f"{label}, dW=0", folder, pol, "frozen"))
            if blind and {"privileged", "history"} & set(pol.net.ir.inputs_read(["action"])):
                loaded.append((f"{label}, blind", folder, pol, "blind"))
        target = out or ((run_dir / "adapt_test") if run_dir is not None else Path("adapt_test"))
        traces, report = [], {"robots": robots, "seconds": seconds, "step_at": step_at, "seed": seed, "results": []}
        for sc in scenario or list(at.SCENARIOS):
            typer.echo(f"\n{at.parse_scenario(sc)[3]} at t = {step_at:g} s ({robots} robots, {seconds:g}-s episodes, command 0.5 m/s)")
            typer.echo(f"{'contender':<22} {'vx before':>9} {'first 2s':>9} {'last 5s':>9}   {'track before':>12} {'first 2s':>9} {'last 5s':>9}  falls")
            effects = []
            plain: dict[Path, at.Trace] = {}
            for label, folder, pol, variant in loaded:
                tr = at.run(pol, label, sc, robots=robots, seconds=seconds, step_at=step_at, seed=seed,
                            frozen=variant == "frozen", blind=variant == "blind",
                            privileged=policy_io.privileged_mode(folder))
                s = tr.summary(seconds)
                entry = {"contender": label, "policy": str(folder), "scenario": sc, "frozen": variant == "frozen",
                         "blind": variant == "blind", **s}
                if not variant:
                    plain[folder] = tr
                elif robots > 1:  # the same robots as the plain twin: a paired difference
                    twin = plain[folder]
                    key, what = ("plasticity_effect", "dW=0") if variant == "frozen" else ("information_effect", "blind")
                    for field in ("vx", "tracking"):
                        e = at.paired_effect(twin, tr, seconds, field)
                        entry[key if field == "vx" else f"{key}_tracking"] = e
                        effects.append(f"{twin.name + ' minus ' + what:<30} {field:<8} " + "  ".join(
                            f"{w} {e[k]:+.3f} ± {e[k + '_se']:.3f}" for w, k in (("before", "before"), ("first 2s", "after_2s"), ("last 5s", "last_5s"))))
                traces.append(tr)
                report["results"].append(entry)
                typer.echo(f"{label:<22} {s['vx_before']:>9.3f} {s['vx_after_2s']:>9.3f} {s['vx_last_5s']:>9.3f}   "
                           f"{s['tracking_before']:>12.3f} {s['tracking_after_2s']:>9.3f} {s['tracking_last_5s']:>9.3f}  {s['falls']:>5}")
            if effects:
                typer.echo("effect of the plasticity (minus dW=0) or of knowing e (minus blind) on vx (m/s) and on the tracking reward, mean ± standard error over the same robots:")
                for line in effects:
                    typer.echo(f"  {line}")
        written = at.figures(traces, target, seconds)
        (target / "adapt_test.json").write_text(json.dumps(report, indent=2) + "\n")
        typer.echo(f"\nwrote {target / 'adapt_test.json'} and {len(written)} figures in {target}")

    body()


@app.command()
def export(
    checkpoints: Annotated[list[Path], typer.Argument(help="checkpoints of a run (RUN/<phase>/ckpt_000100.pt or checkpoint.pt), or phase folders (their checkpoint.pt)", show_default=False, metavar="CKPT")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", metavar="DIR", help="the policy folder to write (one checkpoint only; default: policy_<iteration> beside each checkpoint)")] = None,
    force: Annotated[bool, typer.Option("--force", help="overwrite a policy folder that exists")] = False,
) -> None:
    """Write training checkpoints as policy folders, so that any kept iteration of a phase can be run, walk-tested
    or adapt-tested like the phase's final policy (e.g. snnspec export runs/x/expert/ckpt_*.pt, then
    snnspec adapt-test --policy "100=runs/x/expert/policy_000100" ...)."""

    @_guard
    def body() -> None:
        from snnspec.train.export import ExportError
        from snnspec.train.export import export as run_export

        if out is not None and len(checkpoints) > 1:
            _fail(f"error: -o/--out names one policy folder, but {len(checkpoints)} checkpoints were given")
        for path in checkpoints:
            try:
                folder, m = run_export(path, out, force=force)
            except ExportError as exc:
                _fail(f"error: {exc}")
            walk = m.get("last_walk") or {}
            seen = f"; last walk test vx {walk['vx']:.3f} m/s at iteration {walk['iteration']}" if walk.get("vx") is not None else ""
            typer.echo(f"wrote {folder} (phase '{m['phase']}', iteration {m['iterations']}, {m['samples']:,} samples{seen})")

    body()


@app.command()
def schema(
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="write to this file instead of stdout")] = None,
) -> None:
    """Print the JSON Schema of the spec language (for editor completion, e.g. yaml-language-server): network
    and library specs, and experiment specs (kind: experiment)."""

    @_guard
    def body() -> None:
        import json
        from typing import Union

        from pydantic import TypeAdapter

        from snnspec.spec.models import SpecFile
        from snnspec.train.experiment import ExperimentFile

        schema = TypeAdapter(Union[ExperimentFile, SpecFile]).json_schema(by_alias=True)
        schema["title"] = "snnspec spec (network, library or experiment)"
        text = json.dumps(schema, indent=2)
        if out is None:
            typer.echo(text)
        else:
            out.write_text(text + "\n")
            typer.echo(f"wrote {out}")

    body()


def _version(value: bool) -> None:
    if value:
        from snnspec import __version__

        typer.echo(f"snnspec {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="print the version and exit")] = False,
) -> None:
    """A declarative compiler for spiking neural networks with on-line plasticity: YAML specs in, a graph IR
    and generated backend code out. Every invalid spec ends with exit code 2 and one located message."""


def main() -> None:
    """Console entry point."""
    try:
        app()
    except SystemExit as exc:  # typer/click exit codes pass through
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()
