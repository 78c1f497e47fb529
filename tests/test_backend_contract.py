"""The backend contract: a third backend, defined outside snnspec and registered by an entry point, is used by
``snnspec compile`` and ``snnspec.load`` without touching the package."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from snnspec import backend

ROOT = Path(__file__).resolve().parents[1]

MINI = '''"""A minimal snnspec backend: it prints the network as JSON (a population and projection table)."""
import json
from pathlib import Path


class Mini:
    name = "mini"
    summary = "the network as a JSON table (a test backend)"
    package = Path(__file__).parent / "mini_pkg"

    def split_options(self, ir, options):
        options = dict(options)
        gen = {"indent": int(options.pop("indent", 1))}
        if options:
            raise TypeError(f"unknown options {sorted(options)}")
        return gen, {}

    def generate(self, ir, digest="", indent=1):
        table = {
            "digest": digest,
            "populations": {p.name: {"size": p.size, "model": p.model.name} for p in ir.nodes("population")},
            "projections": [[e.source, e.target, e.rule.name if e.rule else None] for e in ir.projections()],
        }
        return "import json\\n\\nTABLE = json.loads(" + repr(json.dumps(table, indent=indent)) + ")\\n"

    def build(self, module, ir, device, seed):
        return module

    def compile_outputs(self, ir, folder):
        path = folder / "mini.txt"
        path.write_text(f"{len(list(ir.nodes('population')))} populations\\n")
        return [path]


BACKEND = Mini()
'''


def install_mini(where: Path) -> dict[str, str]:
    (where / "mini_pkg").mkdir()
    (where / "mini_pkg" / "__init__.py").write_text("")
    (where / "mini_backend.py").write_text(MINI)
    dist = where / "mini_backend-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mini-backend\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[snnspec.backends]\nmini = mini_backend:BACKEND\n")
    return {**os.environ, "PYTHONPATH": f"{where}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}


def test_a_third_backend_compiles_sma_through_the_cli(tmp_path: Path) -> None:
    env = install_mini(tmp_path)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "snnspec.cli", "compile", "specs/sma.yaml", "-b", "mini", "-o", str(out)],
                       capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    scope: dict = {}
    exec((out / "mini" / "sma.py").read_text(), scope)
    table = scope["TABLE"]
    assert table["populations"]["h3"]["size"] == 64 and ["h2", "h3", "dual_eligibility"] in table["projections"]
    assert (out / "mini" / "mini.txt").read_text() == "4 populations\n"
    script = ("import snnspec\n"
              "m = snnspec.load('specs/sma.yaml', backend='mini', indent=2)\n"
              "print(sorted(m.TABLE['populations']))\n"
              "try:\n    snnspec.load('specs/sma.yaml', backend='mini', bogus=1)\nexcept TypeError as e:\n    print(e)\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == ["['h1', 'h2', 'h3', 'joints']", "unknown options ['bogus']"]
    r = subprocess.run([sys.executable, "-m", "snnspec.cli", "compile", "specs/sma.yaml", "-b", "nope", "-o", str(out)],
                       capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert r.returncode == 2 and "unknown backend 'nope' (available: torch, fixed, mini)" in r.stderr


def test_the_builtin_backends_keep_the_contract() -> None:
    for name in ("torch", "fixed"):
        be = backend.get(name)
        assert isinstance(be, backend.Backend) and be.name == name and be.package.is_dir()
    with pytest.raises(ValueError, match="unknown backend 'nope'; available: torch, fixed"):
        backend.get("nope")
