"""The corpus of invalid specs: each must fail with exactly its expected located message."""

from __future__ import annotations

from pathlib import Path

import pytest

from snnspec.errors import SpecError
from snnspec.ir.build import build_ir

CORPUS = Path(__file__).parent / "bad_specs"


def _cases() -> list[tuple[str, str]]:
    rows = []
    for line in (CORPUS / "expected.txt").read_text().splitlines():
        name, message = line.split("\t", 1)
        rows.append((name, message.replace("\\n", "\n")))  # a spec with several errors: one line each
    return rows


CASES = _cases()


def error_of(path: str) -> str:
    try:
        build_ir(path)
    except SpecError as exc:
        return str(exc)
    raise AssertionError(f"{path} was accepted")


def test_corpus_is_large_and_complete() -> None:
    files = {p.name for p in CORPUS.glob("*.yaml")}
    assert len(CASES) >= 30
    assert files == {name for name, _ in CASES}, "every corpus file needs an expected message (and vice versa)"


@pytest.mark.parametrize(("name", "message"), CASES, ids=[c[0] for c in CASES])
def test_bad_spec_message(name: str, message: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(CORPUS)
    got = error_of(name)
    assert got == message
    assert "Traceback" not in got


def test_missing_path(tmp_path: Path) -> None:
    msg = error_of(str(tmp_path / "nope.yaml"))
    assert msg.endswith("nope.yaml: no such file")


def test_directory(tmp_path: Path) -> None:
    msg = error_of(str(tmp_path))
    assert msg.endswith(": is a directory, not a spec file")


def test_nul_byte(tmp_path: Path) -> None:
    p = tmp_path / "nul.yaml"
    p.write_bytes(b"snnspec: 1\nname: a\x00b\n")
    assert error_of(str(p)).endswith("nul.yaml:2:8: file contains a NUL byte")


def test_huge_file_refused_before_parsing(tmp_path: Path) -> None:
    p = tmp_path / "huge.yaml"
    p.write_bytes(b"snnspec: 1\n" + b"#" * (5 * 2**20))
    assert "specs are limited to 4 MiB" in error_of(str(p))


def test_deep_nesting(tmp_path: Path) -> None:
    p = tmp_path / "deep.yaml"
    p.write_text("snnspec: 1\nname: " + "[" * 200 + "]" * 200 + "\n")
    msg = error_of(str(p))
    assert "deeper than" in msg


def test_every_schema_error_is_reported(tmp_path: Path) -> None:
    p = tmp_path / "two.yaml"
    p.write_text("snnspec: 1\nnam: a\ndocs: b\n")
    first, second = error_of(str(p)).splitlines()
    assert first.endswith("two.yaml:2:1: nam: unknown field 'nam' (did you mean 'name'?)")
    assert second.endswith("two.yaml:3:1: docs: unknown field 'docs' (did you mean 'doc'?)")


def test_every_error_of_definitions_and_of_the_network_is_reported_in_file_order(tmp_path: Path) -> None:
    """One run names each broken definition (rules, neurons, schedules), then — in a spec whose definitions
    are sound — each broken population and projection; lines in file order."""
    p = tmp_path / "many.yaml"
    p.write_text(
        "snnspec: 1\n"
        "rules:\n"
        "  r1: {update: [W = W + bogus1]}\n"
        "neurons:\n"
        "  n1: {state: {v: 0.0}, update: [v = v + bogus2]}\n"
        "  n2: {state: {v: 0.0}, update: [w = v]}\n"
        "schedules:\n"
        "  s1: {expr: t + bogus3}\n"
    )
    lines = error_of(str(p)).splitlines()
    assert [ln.split(": ", 2)[1] for ln in lines] == ["rules.r1.update[0]", "neurons.n1.update[0]", "neurons.n2.update[0]", "schedules.s1.expr"]
    q = tmp_path / "net.yaml"
    q.write_text(
        "snnspec: 1\n"
        "include: [lib/neurons]\n"
        "network:\n"
        "  inputs: {x: {size: 2}}\n"
        "  populations: {a: {model: lif, size: 2}, b: {model: lifx, size: 2}}\n"
        "  readouts: {y: {model: lii, size: 2}}\n"
        "  outputs: {y: y}\n"
    )
    lines = error_of(str(q)).splitlines()
    assert len(lines) == 2 and "unknown neuron model 'lifx'" in lines[0] and "unknown neuron model 'lii'" in lines[1]
    r = tmp_path / "proj.yaml"
    r.write_text(
        "snnspec: 1\n"
        "include: [lib/neurons]\n"
        "network:\n"
        "  inputs: {x: {size: 2}}\n"
        "  readouts: {y: {model: li, size: 2}}\n"
        "  projections: [{from: xx, to: y}, {from: x, to: yy}, {from: x, to: y}]\n"
        "  outputs: {y: y}\n"
    )
    lines = error_of(str(r)).splitlines()
    assert len(lines) == 2 and "unknown source 'xx'" in lines[0] and "unknown target 'yy'" in lines[1]


def test_past_twenty_errors_the_rest_are_counted(tmp_path: Path) -> None:
    p = tmp_path / "lots.yaml"
    p.write_text("snnspec: 1\nneurons:\n" + "".join(f"  n{i}: {{state: {{v: 0.0}}, update: [v = q{i}]}}\n" for i in range(25)))
    lines = error_of(str(p)).splitlines()
    assert len(lines) == 21 and lines[-1].strip() == "(and 5 more errors)"


def test_long_expression_column(tmp_path: Path) -> None:
    """Columns point into quoted strings too."""
    p = tmp_path / "q.yaml"
    p.write_text('snnspec: 1\nschedules:\n  s: {expr: "exp(1/t) + bogus"}\n')
    assert error_of(str(p)).endswith("q.yaml:3:25: schedules.s.expr: a schedule is a function of t (and constants) only; unknown symbol 'bogus'")
