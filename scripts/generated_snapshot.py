"""Write the generated source of every spec for every backend option set into a folder, to diff a refactor.

    python scripts/generated_snapshot.py /tmp/before      # on the old commit
    python scripts/generated_snapshot.py /tmp/after       # on the new one
    diff -r /tmp/before /tmp/after                        # empty: generated code unchanged

Specs: ``specs/``, ``examples/`` and ``tests/specs/`` (experiment specs skipped). A generation that fails writes
its error message instead, so a changed error shows up too. The digest is left empty (it hashes the sources).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OPTIONS = {
    "torch": [{}, {"exact": True}, {"batched": False}],
    "fixed": [{}, {"mode": "float"}, {"mode": "float", "constants": "quantised"}, {"array": "torch"}, {"array": "qat"}],
}


def main(out: Path) -> int:
    from snnspec import backend as backends
    from snnspec.api import build_ir
    from snnspec.errors import SpecError

    out.mkdir(parents=True, exist_ok=True)
    specs = sorted([*ROOT.glob("specs/*.yaml"), *ROOT.glob("examples/*.yaml"), *ROOT.glob("tests/specs/**/*.yaml")])
    written = 0
    for spec in specs:
        rel = spec.relative_to(ROOT).as_posix().replace("/", "__")
        try:
            ir = build_ir(spec)
        except SpecError as err:
            (out / f"{rel}.ir-error.txt").write_text(str(err))
            continue
        except Exception as err:  # an experiment spec, or not a network
            (out / f"{rel}.skipped.txt").write_text(f"{type(err).__name__}: {err}")
            continue
        for name, option_sets in OPTIONS.items():
            be = backends.get(name)
            for opts in option_sets:
                tag = "-".join(f"{k}={v}" for k, v in opts.items()) or "default"
                try:
                    code = be.generate(ir, digest="", **opts)
                except Exception as err:
                    code = f"# {type(err).__name__}: {err}\n"
                (out / f"{rel}.{name}.{tag}.py").write_text(code)
                written += 1
    print(f"{written} generated files from {len(specs)} specs in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "generated-snapshot")))
