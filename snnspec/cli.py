"""The ``snnspec`` command line: validate, compile, run and schema (training and the rest arrive with their issues).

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


@app.command()
def validate(
    spec: SpecArg,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print nothing on success")] = False,
) -> None:
    """Check a spec: YAML, schema, includes, equations, symbols, scopes, shapes, cycles and sizes.

    Exits 0 when valid, 2 with one located message (file:line:col: field: cause) otherwise."""

    @_guard
    def body() -> None:
        from snnspec.ir.build import build_ir
        from snnspec.spec.check import check_spec
        from snnspec.spec.loader import load_spec

        t0 = time.perf_counter()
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
def schema(
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="write to this file instead of stdout")] = None,
) -> None:
    """Print the JSON Schema of the spec language (for editor completion, e.g. yaml-language-server)."""

    @_guard
    def body() -> None:
        import json

        from snnspec.spec.models import SpecFile

        text = json.dumps(SpecFile.model_json_schema(by_alias=True), indent=2)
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
