"""Load a spec file and everything it includes into one :class:`Spec` with a source for every definition.

Includes resolve relative to the including file first, then against the standard library (``specs/`` of
the repository, installed as ``snnspec.specs``); ``.yaml`` may be left off. A file reached twice (a
diamond) is loaded once; a file that includes itself, directly or not, is an include cycle.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any, Generic, TypeVar

from pydantic import ValidationError

from snnspec.errors import Path, SpecError, did_you_mean
from snnspec.spec.diagnose import pydantic_diagnostics
from snnspec.spec.models import NeuronModel, Rule, Schedule, SpecFile
from snnspec.spec.yamlpos import SourceFile, load_yaml, read_text

T = TypeVar("T")
MAX_INCLUDE_DEPTH = 32


def library_root() -> FsPath:
    """The standard library folder: ``specs/`` beside the package, installed or not."""
    here = FsPath(__file__).resolve().parents[2] / "specs"
    if here.is_dir():
        return here
    try:
        from importlib.resources import files

        return FsPath(str(files("snnspec.specs")))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - broken install
        return here


@dataclass
class Located(Generic[T]):
    """A definition with the file and field path it came from (for errors)."""

    name: str
    value: T
    src: SourceFile
    path: Path

    def error(self, sub: Path, message: str, key: bool = False, col_offset: int = 0) -> SpecError:
        return self.src.error(self.path + tuple(sub), message, key=key, col_offset=col_offset)


@dataclass
class Spec:
    """The root file plus the merged definitions of everything it includes."""

    root: SpecFile
    src: SourceFile
    neurons: dict[str, Located[NeuronModel]] = field(default_factory=dict)
    rules: dict[str, Located[Rule]] = field(default_factory=dict)
    schedules: dict[str, Located[Schedule]] = field(default_factory=dict)
    constants: dict[str, Located[float | str]] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.root.name or FsPath(self.src.path).stem


def display_path(path: FsPath) -> str:
    """A path as the user would type it: relative to the working directory when inside it."""
    try:
        return os.path.relpath(path)
    except ValueError:  # pragma: no cover - other drive on Windows
        return str(path)


def parse_file(path: FsPath, display: str | None = None) -> tuple[SpecFile, SourceFile]:
    """Read, parse and validate one file (no includes)."""
    name = display or display_path(path)
    src = load_yaml(read_text(path, name), name)
    if not isinstance(src.data, dict):
        raise src.error((), f"a spec must be a mapping with 'snnspec: 1' at the top, not {type(src.data).__name__}")
    if "snnspec" not in src.data:
        raise src.error((), "missing 'snnspec: 1' (the spec language version) at the top of the file")
    try:
        model = SpecFile.model_validate(src.data)
    except ValidationError as exc:
        raise SpecError(pydantic_diagnostics(exc, SpecFile, src)) from None
    return model, src


def load_spec(path: str | os.PathLike[str]) -> Spec:
    """Load ``path`` and its includes; raise :class:`SpecError` on the first problem."""
    root_path = FsPath(path)
    model, src = parse_file(root_path, display=str(path))
    spec = Spec(model, src)
    loaded: dict[FsPath, tuple[SpecFile, SourceFile]] = {_key(root_path): (model, src)}
    order: list[FsPath] = []
    _visit(_key(root_path), model, src, [], loaded, order)
    for fp in order:  # included files first, the root last
        m, s = loaded[fp]
        spec.files.append(s.path)
        _merge(spec.neurons, m.neurons, s, "neurons", "neuron model")
        _merge(spec.rules, m.rules, s, "rules", "rule")
        _merge(spec.schedules, m.schedules, s, "schedules", "schedule")
        _merge(spec.constants, m.constants, s, "constants", "constant")
    return spec


def _key(p: FsPath) -> FsPath:
    try:
        return p.resolve()
    except OSError:  # pragma: no cover
        return p.absolute()


def _visit(fp: FsPath, model: SpecFile, src: SourceFile, stack: list[FsPath], loaded: dict, order: list) -> None:
    stack = stack + [fp]
    for i, inc in enumerate(model.include):
        target = _resolve_include(inc, fp.parent, src, ("include", i))
        if target in stack:
            chain = " -> ".join(display_path(p) for p in stack[stack.index(target):] + [target])
            raise src.error(("include", i), f"include cycle: {chain}")
        if len(stack) >= MAX_INCLUDE_DEPTH:
            raise src.error(("include", i), f"includes nested deeper than {MAX_INCLUDE_DEPTH} files")
        if target in loaded:
            continue
        sub_model, sub_src = parse_file(target)
        loaded[target] = (sub_model, sub_src)
        if sub_model.network is not None:
            raise sub_src.error(("network",), f"an included file may define neurons, rules and schedules, not a network (included from {src.path})", key=True)
        _visit(target, sub_model, sub_src, stack, loaded, order)
    if fp not in order:
        order.append(fp)


def _resolve_include(name: str, base: FsPath, src: SourceFile, path: Path) -> FsPath:
    lib = library_root()
    tried: list[FsPath] = []
    for folder in (base, lib):
        for cand in (folder / name, folder / f"{name}.yaml"):
            tried.append(cand)
            if cand.is_file():
                return _key(cand)
            if cand.is_dir() and cand == folder / name:
                continue
    known = [str(p.relative_to(lib).with_suffix("")) for p in sorted(lib.rglob("*.yaml"))] if lib.is_dir() else []
    known += [str(p.relative_to(base).with_suffix("")) for p in sorted(base.glob("*.yaml"))]
    hint = did_you_mean(name.removesuffix(".yaml"), known)
    raise src.error(path, f"cannot find include '{name}'{hint} (looked beside {src.path} and in the standard library {display_path(lib)})")


_LIBRARY_INDEX: dict[str, dict[str, str]] | None = None


def _library_index() -> dict[str, dict[str, str]]:
    """{section: {name: include name}} of every includable file of the standard library (read once)."""
    global _LIBRARY_INDEX
    if _LIBRARY_INDEX is None:
        import yaml

        index: dict[str, dict[str, str]] = {"neurons": {}, "rules": {}, "schedules": {}, "constants": {}}
        lib = library_root()
        for path in sorted(lib.rglob("*.yaml")) if lib.is_dir() else []:
            try:
                data = yaml.safe_load(path.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, yaml.YAMLError):  # pragma: no cover - a broken library file
                continue
            if not isinstance(data, dict) or "network" in data:
                continue
            include = str(path.relative_to(lib).with_suffix(""))
            for section, names in index.items():
                for name in data.get(section) or {}:
                    names.setdefault(str(name), include)
        _LIBRARY_INDEX = index
    return _LIBRARY_INDEX


def library_hint(section: str, name: str, spec: Spec) -> str:
    """"; it is defined in lib/stdp.yaml — add 'lib/stdp' to include" when the standard library defines
    ``name`` in a file the spec does not include; else ""."""
    include = _library_index().get(section, {}).get(name)
    if include is None:
        return ""
    path = library_root() / f"{include}.yaml"
    if any(_key(FsPath(f)) == _key(path) for f in spec.files):
        return ""
    return f"; it is defined in {include}.yaml of the standard library — add '{include}' to include"


def _merge(into: dict[str, Located[Any]], items: dict[str, Any], src: SourceFile, section: str, what: str) -> None:
    for name, value in items.items():
        if name in into:
            prev = into[name]
            pos = prev.src.pos(prev.path, key=True)
            raise src.error((section, name), f"{what} '{name}' is already defined in {prev.src.path}:{pos.line}", key=True)
        into[name] = Located(name, value, src, (section, name))
