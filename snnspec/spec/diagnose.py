"""Turn pydantic's validation errors into located, readable diagnostics with suggestions."""

from __future__ import annotations

import re
import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from snnspec.errors import Diagnostic, Path, did_you_mean
from snnspec.spec.yamlpos import SourceFile

_TYPE_WORDS = {
    "int_type": "an integer",
    "int_from_float": "an integer",
    "float_type": "a number",
    "bool_type": "true or false",
    "string_type": "a string",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
    "list_type": "a list",
    "literal_error": None,
}


def kind_of(v: Any) -> str:
    if isinstance(v, bool):
        return f"the boolean {str(v).lower()}"
    if v is None:
        return "null"
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, str):
        return f"the string {v!r}" if len(v) < 40 else "a string"
    if isinstance(v, (int, float)):
        return f"the number {v:g}" if isinstance(v, float) else f"the number {v}"
    return f"{type(v).__name__} {v!r}"


def _clean(loc: tuple[Any, ...], data: Any) -> tuple[Path, bool]:
    """Drop pydantic's union/validator tags from ``loc``; the flag says the error is about a mapping key."""
    out: list[Any] = []
    cur = data
    is_key = False
    for i, part in enumerate(loc):
        last = i == len(loc) - 1
        if part == "[key]":
            is_key = True
            continue
        if isinstance(cur, dict) and isinstance(part, str) and part in cur:
            out.append(part)
            cur = cur[part]
        elif isinstance(cur, list) and isinstance(part, int) and 0 <= part < len(cur):
            out.append(part)
            cur = cur[part]
        elif (last and isinstance(part, str) and isinstance(cur, dict)
              and not part.startswith(("function-", "tagged-union")) and "[" not in part):
            out.append(part)  # a missing or unknown field: name it
            cur = None
        # else: a union branch or validator tag, not a place in the data
    return tuple(out), is_key


def _unwrap(tp: Any, data: Any) -> Any:
    """Reduce Annotated/Union/Optional to the branch that fits ``data``."""
    while True:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            tp = typing.get_args(tp)[0]
            continue
        if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            models = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
            if isinstance(data, dict) and models:
                kind = data.get("kind")
                for m in models:
                    f = m.model_fields.get("kind")
                    if f is not None and kind in typing.get_args(f.annotation):
                        return m
                return models[0]
            tp = args[0]
            continue
        return tp


def fields_at(root: type[BaseModel], data: Any, path: Path) -> list[str]:
    """The field names (as written in YAML) of the model that validates ``data`` at ``path``."""
    tp: Any = root
    cur = data
    for part in path:
        tp = _unwrap(tp, cur)
        origin = typing.get_origin(tp)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = next((f for n, f in tp.model_fields.items() if (f.alias or n) == part), None)
            if field is None:
                return []
            tp = field.annotation
        elif origin in (dict, typing.Dict):
            tp = typing.get_args(tp)[1]
        elif origin in (list, typing.List):
            tp = typing.get_args(tp)[0]
        else:
            return []
        cur = cur.get(part) if isinstance(cur, dict) else (cur[part] if isinstance(cur, list) and isinstance(part, int) and part < len(cur) else None)
    tp = _unwrap(tp, cur)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [f.alias or n for n, f in tp.model_fields.items()]
    return []


def _value_at(data: Any, path: Path) -> Any:
    cur = data
    for p in path:
        try:
            cur = cur[p]
        except (KeyError, IndexError, TypeError):
            return None
    return cur


def _message(err: dict[str, Any], root: type[BaseModel], data: Any, path: Path, is_key: bool) -> str:
    t = err["type"]
    value = err.get("input")
    ctx = err.get("ctx") or {}
    if is_key:
        key = path[-1] if path else value
        return f"'{key}' is not a valid name (letters, digits and single '_', starting with a letter)"
    if t == "missing":
        return f"missing required field '{path[-1]}'"
    if t == "extra_forbidden":
        fields = fields_at(root, data, path[:-1])
        hint = did_you_mean(str(path[-1]), fields)
        known = f"; known fields: {', '.join(fields)}" if fields and not hint else ""
        return f"unknown field '{path[-1]}'{hint}{known}"
    if t == "union_tag_invalid":
        expected = re.findall(r"'([^']*)'", str(ctx.get("expected_tags", "")))
        return f"unknown kind '{ctx.get('tag')}'{did_you_mean(str(ctx.get('tag')), expected)}; expected one of {', '.join(expected)}"
    if t == "union_tag_not_found":
        return f"missing required field '{str(ctx.get('discriminator', 'kind')).strip(chr(39))}'"
    if t == "literal_error":
        expected = re.findall(r"'([^']*)'|(\b\d+\b)", str(ctx.get("expected", "")))
        opts = [a or b for a, b in expected]
        shown = ", ".join(o if o.isdigit() else f"'{o}'" for o in opts)
        return f"{kind_of(value)} is not allowed{did_you_mean(str(value), opts)}; expected {'one of ' if len(opts) > 1 else ''}{shown}"
    if t in _TYPE_WORDS and _TYPE_WORDS[t]:
        return f"expected {_TYPE_WORDS[t]}, got {kind_of(value)}"
    if t == "string_pattern_mismatch":
        return f"{kind_of(value)} is not a valid name (letters, digits and single '_', starting with a letter)"
    if t in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        word = {"greater_than": "greater than", "greater_than_equal": "at least", "less_than": "less than", "less_than_equal": "at most"}[t]
        bound = next(iter(ctx.values()), "")
        return f"must be {word} {bound}, got {value}"
    if t in ("too_short", "string_too_short"):
        return "must not be empty"
    if t == "too_long":
        return "has too many items"
    if t == "value_error":
        return str(ctx.get("error", err["msg"])).removeprefix("Value error, ")
    return err["msg"][0].lower() + err["msg"][1:]


def pydantic_diagnostics(exc: ValidationError, root: type[BaseModel], src: SourceFile, prefix: Path = ()) -> list[Diagnostic]:
    """Located diagnostics for ``exc`` raised while validating ``src.data`` (or its part at ``prefix``)."""
    data = _value_at(src.data, prefix)
    seen: dict[Path, Diagnostic] = {}
    ranked: list[tuple[int, Diagnostic]] = []
    errors = exc.errors(include_url=False)
    # a misspelt required key ('form:' for 'from:') is one mistake: report it at the misspelt key
    missing = {_clean(tuple(e["loc"]), data)[0] for e in errors if e["type"] == "missing"}
    misspelt: set[Path] = set()
    for err in errors:
        if err["type"] == "extra_forbidden":
            path = _clean(tuple(err["loc"]), data)[0]
            m = re.search(r"did you mean '([^']+)'", _message(err, root, data, path, False))
            if m and path[:-1] + (m.group(1),) in missing:
                misspelt.add(path[:-1] + (m.group(1),))
    for err in errors:
        path, is_key = _clean(tuple(err["loc"]), data)
        if err["type"] == "missing" and path in misspelt:
            continue
        value = _value_at(data, path)
        # a mapping tried against the scalar branch of a union: the mapping branch's errors say more
        if err["type"] == "value_error" and isinstance(value, dict) and "got a mapping" in str(err.get("ctx", {}).get("error", "")):
            if any(e["type"] != "value_error" for e in exc.errors()):
                continue
        msg = _message(err, root, data, path, is_key)
        if err["type"] == "extra_forbidden" and (m := re.search(r"did you mean '([^']+)'", msg)) and path[:-1] + (m.group(1),) in misspelt:
            msg = msg.replace("?)", f"? '{m.group(1)}' is required and missing)")
        full = prefix + path
        key_pos = is_key or err["type"] == "extra_forbidden"
        if err["type"] == "union_tag_invalid" and isinstance(value, dict) and "kind" in value:
            full = full + ("kind",)
        diag = src.diag(full, msg, key=key_pos)
        if full in seen:
            continue
        seen[full] = diag
        ranked.append((0 if err["type"] != "missing" else 1, diag))
    ranked.sort(key=lambda r: (r[1].line or 10**9, r[1].col, r[0]))
    return [d for _, d in ranked]
