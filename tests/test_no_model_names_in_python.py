"""Python knows the language, not the models: no neuron, rule or schedule name appears in Python code."""

from __future__ import annotations

import io
import re
import tokenize

import yaml

from conftest import EXAMPLES, ROOT, SPECS


def _model_names() -> set[str]:
    names: set[str] = set()
    for p in list(SPECS.rglob("*.yaml")) + list(EXAMPLES.rglob("*.yaml")):
        data = yaml.safe_load(p.read_text()) or {}
        for section in ("neurons", "rules", "schedules"):
            names |= set((data.get(section) or {}).keys())
    return names


def test_no_model_name_in_python() -> None:
    names = _model_names()
    assert {"lif", "li", "dual_eligibility", "stdp_pair", "stabilisation"} <= names
    pattern = re.compile(r"\b(" + "|".join(sorted(map(re.escape, names), key=len, reverse=True)) + r")\b")
    offences = []
    for folder in ("snnspec", "backends"):
        for py in (ROOT / folder).rglob("*.py"):
            src = py.read_text()
            for tok in tokenize.generate_tokens(io.StringIO(src).readline):
                if tok.type in (tokenize.NAME, tokenize.STRING, tokenize.COMMENT) and pattern.search(tok.string):
                    offences.append(f"{py.relative_to(ROOT)}:{tok.start[0]}: {pattern.search(tok.string).group(0)}")
    assert not offences, "model names in Python:\n" + "\n".join(offences)
