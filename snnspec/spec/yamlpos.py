"""Read YAML into plain Python data plus a map from field path to source position.

PyYAML composes the node tree (with marks); the conversion to data is ours, so that

* duplicate keys, non-string keys and unknown tags are located errors,
* plain scalars resolve the YAML 1.2 way (``1e-3`` is a float, ``yes``/``on`` stay strings),
* alias expansion is bounded (no "billion laughs"), and recursion through aliases is refused.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any

import yaml

from snnspec.errors import Diagnostic, Path, SpecError, format_path

try:  # the C composer is much faster; both give the same marks
    _Loader = yaml.CSafeLoader
except AttributeError:  # pragma: no cover - libyaml missing
    _Loader = yaml.SafeLoader

MAX_FILE_BYTES = 4 * 1024 * 1024
MAX_NODES = 200_000  # after alias expansion
MAX_DEPTH = 64

_INT = re.compile(r"^[-+]?(0|[1-9][0-9_]*)$")
_FLOAT = re.compile(r"^[-+]?([0-9][0-9_]*\.?[0-9_]*|\.[0-9_]+)([eE][-+]?[0-9]+)?$")
_SPECIAL_FLOATS = {".inf": float("inf"), "+.inf": float("inf"), "-.inf": float("-inf"), ".nan": float("nan")}
_STD = "tag:yaml.org,2002:"
_KNOWN_TAGS = {_STD + t for t in ("str", "int", "float", "bool", "null", "map", "seq", "timestamp", "binary")}


@dataclass(frozen=True)
class Pos:
    """Where a value starts (1-based line and column) and how it was written."""

    line: int
    col: int
    style: str | None = None  # None: plain; "'" or '"': quoted; "|" or ">": block
    single_line: bool = True


@dataclass
class SourceFile:
    """One loaded YAML file: its data and the position of every value and mapping key in it."""

    path: str
    data: Any
    values: dict[Path, Pos] = field(default_factory=dict)
    keys: dict[Path, Pos] = field(default_factory=dict)

    def pos(self, path: Path, key: bool = False) -> Pos:
        """Position of ``path``, or of its nearest existing ancestor."""
        table = self.keys if key else self.values
        p = tuple(path)
        while p:
            if p in table:
                return table[p]
            if not key and p in self.keys:
                return self.keys[p]
            p = p[:-1]
        return self.values.get((), Pos(1, 1))

    def diag(self, path: Path, message: str, key: bool = False, col_offset: int = 0) -> Diagnostic:
        """A diagnostic at ``path``; ``col_offset`` moves into a single-line string value."""
        pos = self.pos(path, key=key)
        col = pos.col
        if col_offset and pos.single_line and pos.style not in ("|", ">"):
            col += col_offset + (1 if pos.style in ("'", '"') else 0)
        return Diagnostic(self.path, pos.line, col, format_path(path), message)

    def error(self, path: Path, message: str, key: bool = False, col_offset: int = 0) -> SpecError:
        return SpecError([self.diag(path, message, key=key, col_offset=col_offset)])


def _err(path: str, line: int, col: int, message: str, field_path: str = "") -> SpecError:
    return SpecError([Diagnostic(path, line, col, field_path, message)])


def read_text(path: str | FsPath, display: str | None = None) -> str:
    """Read a spec file as UTF-8 text, turning every file-system problem into a located error."""
    p = FsPath(path)
    name = display or str(path)
    if not p.exists():
        raise _err(name, 0, 0, "no such file")
    if p.is_dir():
        raise _err(name, 0, 0, "is a directory, not a spec file")
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise _err(name, 0, 0, f"file is {size / 2**20:.1f} MiB; specs are limited to {MAX_FILE_BYTES // 2**20} MiB")
        raw = p.read_bytes()
    except PermissionError:
        raise _err(name, 0, 0, "permission denied") from None
    except OSError as exc:
        raise _err(name, 0, 0, f"cannot read file: {exc.strerror or exc}") from None
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = raw[: exc.start]
        line = before.count(b"\n") + 1
        col = exc.start - (before.rfind(b"\n") + 1) + 1
        raise _err(name, line, col, f"file is not valid UTF-8 (byte 0x{raw[exc.start]:02x})") from None
    if "\x00" in text:
        i = text.index("\x00")
        raise _err(name, text.count("\n", 0, i) + 1, i - (text.rfind("\n", 0, i) + 1) + 1, "file contains a NUL byte")
    return text


def load_yaml(text: str, path: str) -> SourceFile:
    """Parse ``text`` (one YAML document) into a :class:`SourceFile`."""
    if not text.strip() or all(ln.strip().startswith("#") or not ln.strip() for ln in text.splitlines()):
        raise _err(path, 0, 0, "file is empty")
    try:
        root = yaml.compose(text, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "invalid YAML"
        if exc.context and exc.problem and "expected a single document" in exc.context:
            problem = "more than one YAML document in the file (remove the '---' separator)"
        line, col = (mark.line + 1, mark.column + 1) if mark else (0, 0)
        if mark is not None and 0 <= mark.index < len(text) and text[mark.index] == "\t":
            problem = "a tab character; YAML is indented with spaces"
        raise _err(path, line, col, f"YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise _err(path, 0, 0, f"YAML error: {exc}") from None
    except RecursionError:
        raise _err(path, 0, 0, f"YAML nested deeper than {MAX_DEPTH} levels") from None
    if root is None:
        raise _err(path, 0, 0, "file is empty")
    src = SourceFile(path, None)
    builder = _Builder(src)
    src.data = builder.build(root, ())
    return src


class _Builder:
    def __init__(self, src: SourceFile) -> None:
        self.src = src
        self.count = 0
        self.active: set[int] = set()  # nodes being built, to refuse recursive aliases

    def _pos(self, node: yaml.Node) -> Pos:
        m = node.start_mark
        single = node.end_mark is None or node.end_mark.line == m.line
        return Pos(m.line + 1, m.column + 1, getattr(node, "style", None) or None, single)

    def _fail(self, node: yaml.Node, path: Path, message: str) -> SpecError:
        p = self._pos(node)
        return _err(self.src.path, p.line, p.col, message, format_path(path))

    def build(self, node: yaml.Node, path: Path) -> Any:
        self.count += 1
        if self.count > MAX_NODES:
            top = self.src.pos(path[:1], key=True)
            raise _err(self.src.path, top.line, top.col, f"YAML expands to more than {MAX_NODES} values (an alias bomb?); refused", format_path(path[:1]))
        if len(path) > MAX_DEPTH:
            raise self._fail(node, path, f"YAML nested deeper than {MAX_DEPTH} levels")
        if node.tag not in _KNOWN_TAGS:
            raise self._fail(node, path, f"unsupported YAML tag '{node.tag}'")
        self.src.values.setdefault(path, self._pos(node))
        if isinstance(node, yaml.ScalarNode):
            return self._scalar(node, path)
        if id(node) in self.active:
            raise self._fail(node, path, "recursive YAML alias")
        self.active.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                return [self.build(item, path + (i,)) for i, item in enumerate(node.value)]
            out: dict[str, Any] = {}
            for knode, vnode in node.value:
                if knode.tag == _STD + "merge":
                    raise self._fail(knode, path, "YAML merge keys ('<<') are not supported; use include")
                if not isinstance(knode, yaml.ScalarNode):
                    raise self._fail(knode, path, "mapping keys must be plain strings")
                key = knode.value
                if not knode.style and (_INT.match(key) or key in ("", "~", "null", "true", "false")):
                    raise self._fail(knode, path, f"mapping key {key or 'null'!r} must be a name, not a number or null")
                kpath = path + (key,)
                if key in out:
                    first = self.src.keys[kpath]
                    raise self._fail(knode, kpath, f"duplicate key '{key}' (first defined at line {first.line})")
                self.src.keys[kpath] = self._pos(knode)
                out[key] = self.build(vnode, kpath)
            return out
        finally:
            self.active.discard(id(node))

    def _scalar(self, node: yaml.ScalarNode, path: Path) -> Any:
        v = node.value
        if node.style:  # quoted or block scalar: always a string (the C loader says '' for plain)
            return v
        if node.tag not in (_STD + "str", _STD + "int", _STD + "float", _STD + "bool", _STD + "null"):
            # a plain scalar PyYAML resolved to e.g. a timestamp: keep the text
            return v
        if v in ("", "~", "null", "Null", "NULL"):
            return None
        if v in ("true", "True", "TRUE"):
            return True
        if v in ("false", "False", "FALSE"):
            return False
        if _INT.match(v):
            return int(v.replace("_", ""))
        if _FLOAT.match(v) and any(ch.isdigit() for ch in v):
            return float(v.replace("_", ""))
        if v.lower() in _SPECIAL_FLOATS:
            return _SPECIAL_FLOATS[v.lower()]
        return v
