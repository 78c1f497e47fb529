"""The generated-code cache key covers every source that shapes generated code (a stale cache is a silent bug)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from snnspec import api

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("backend", api.BACKENDS)
def test_every_module_used_by_code_generation_is_hashed(backend: str) -> None:
    """Generate code in a fresh interpreter and list the snnspec modules it imported: each one that is not the
    driver (api, the package root) or the simulator must be among ``digest_sources`` — the C printers
    (``native.py``, ``native_group.py``) once were not."""
    script = (
        "import json, sys\n"
        "from snnspec import api\n"
        f"api.generate_code(api.build_ir({str(ROOT / 'specs' / 'sma.yaml')!r}), {backend!r})\n"
        "print(json.dumps(sorted({m.__file__ for n, m in list(sys.modules.items())\n"
        "    if (n.startswith('snnspec') or n.startswith('backends')) and getattr(m, '__file__', None)})))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, cwd=ROOT)
    used = {Path(p).resolve() for p in json.loads(out.stdout.strip().splitlines()[-1])}
    driver = {ROOT / "snnspec" / n for n in ("__init__.py", "api.py", "backend.py", "host_memory.py")} | {ROOT / "backends" / "__init__.py"}
    hashed = {p.resolve() for p in api.digest_sources(backend)}
    missing = sorted(str(p.relative_to(ROOT)) for p in used - driver - hashed)
    assert not missing, missing
    names = {p.name for p in hashed}
    assert {"lower.py", "network.py.j2", "neuron.py.j2", "rule.py.j2", "codegen.py"} <= names
    if backend == "torch":
        assert {"native.py", "native_group.py"} <= names


def test_changing_any_hashed_source_changes_the_digest(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Point the hashed set at copies; editing one file (a C printer here) changes the key, restoring it
    restores the key."""
    ir = api.build_ir(ROOT / "specs" / "sma.yaml")
    real = api.digest_sources("torch")
    copies = []
    for i, p in enumerate(real):
        c = tmp_path / f"{i}_{p.name}"
        c.write_bytes(p.read_bytes())
        copies.append(c)
    monkeypatch.setattr(api, "digest_sources", lambda backend: copies)
    before = api.digest(ir, "torch")
    native = next(c for c in copies if c.name.endswith("_native.py"))
    text = native.read_text()
    native.write_text(text + "\n# a change to the printed C\n")
    changed = api.digest(ir, "torch")
    native.write_text(text)
    assert changed != before
    assert api.digest(ir, "torch") == before


def test_generated_code_does_not_depend_on_the_hash_seed() -> None:
    """The same spec gives byte-identical code in every interpreter (string hashing is salted per process;
    iterating a set of names once reordered a fused group's outputs)."""
    script = (
        "import hashlib\n"
        "from snnspec import api\n"
        "for spec in ('examples/reward_stdp.yaml', 'specs/sma.yaml'):\n"
        "    for b in api.BACKENDS:\n"
        "        print(hashlib.sha256(api.generate_code(api.build_ir(spec), b)[0].encode()).hexdigest())\n"
    )
    runs = set()
    for seed in ("1", "2", "3", "6"):
        env = {**__import__("os").environ, "PYTHONHASHSEED": seed}
        out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, cwd=ROOT, env=env)
        runs.add(out.stdout)
    assert len(runs) == 1
