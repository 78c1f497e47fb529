"""Mutated valid specs never produce anything but a SpecError (never a traceback)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import fuzz_examples, network_specs
from snnspec.errors import SpecError
from snnspec.ir.build import build_ir

SOURCES = [p for p in network_specs()]
TEXTS = {p.name: p.read_text() for p in SOURCES}
DATA = {p.name: yaml.safe_load(p.read_text()) for p in SOURCES}

LEAVES = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=30), st.sampled_from(["lif", "li", "h1", "mu[0:3]", "plastic.m_plus", "v = v + 1", "exp(1/t)",
                                           "dense", "mlp", "uniform", "__import__('os')", "1e400", "v >= v_th"]),
    st.lists(st.integers(0, 600), max_size=3), st.dictionaries(st.sampled_from(["size", "from", "to", "kind", "x"]), st.integers(0, 99), max_size=2),
)


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


def _check(path: Path) -> None:
    try:
        build_ir(str(path))
    except SpecError as exc:
        text = str(exc)
        assert text and "Traceback" not in text
        assert exc.diagnostics[0].message


@settings(max_examples=fuzz_examples(150), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(sorted(DATA)), data=st.data())
def test_structural_mutations(name: str, data: st.DataObject, tmp_path_factory) -> None:
    spec = copy.deepcopy(DATA[name])
    for _ in range(data.draw(st.integers(1, 3))):
        paths = _paths(spec)
        target = data.draw(st.sampled_from(paths))
        op = data.draw(st.sampled_from(["replace", "delete", "add", "rename"]))
        if not target:
            continue
        parent = spec
        for p in target[:-1]:
            parent = parent[p]
        key = target[-1]
        if op == "replace":
            parent[key] = data.draw(LEAVES)
        elif op == "delete":
            del parent[key]
        elif op == "add" and isinstance(parent, dict):
            parent[data.draw(st.sampled_from(["size", "extra", "rule", "delay", "from", "history"]))] = data.draw(LEAVES)
        elif op == "rename" and isinstance(parent, dict):
            parent[str(key) + data.draw(st.sampled_from(["s", "_", "x"]))] = parent.pop(key)
    out = tmp_path_factory.mktemp("mut") / name
    out.write_text(yaml.safe_dump(spec, sort_keys=False))
    _check(out)


@settings(max_examples=fuzz_examples(150), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(sorted(TEXTS)), data=st.data())
def test_text_mutations(name: str, data: st.DataObject, tmp_path_factory) -> None:
    text = TEXTS[name]
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, max(len(text) - 1, 0)))
        op = data.draw(st.sampled_from(["delete", "insert", "dup_line", "swap"]))
        if op == "delete":
            j = data.draw(st.integers(i, min(len(text), i + 20)))
            text = text[:i] + text[j:]
        elif op == "insert":
            text = text[:i] + data.draw(st.text(alphabet=" :-[]{}&*!#'\"\n\tabcxyz0123.,=<>()|>", max_size=8)) + text[i:]
        elif op == "dup_line":
            lines = text.splitlines(keepends=True)
            k = data.draw(st.integers(0, len(lines) - 1))
            lines.insert(k, lines[k])
            text = "".join(lines)
        else:
            lines = text.splitlines(keepends=True)
            a, b = data.draw(st.integers(0, len(lines) - 1)), data.draw(st.integers(0, len(lines) - 1))
            lines[a], lines[b] = lines[b], lines[a]
            text = "".join(lines)
    out = tmp_path_factory.mktemp("txt") / name
    out.write_text(text)
    _check(out)
