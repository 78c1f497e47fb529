"""The backend contract: what a code-generation target provides, and where snnspec finds targets.

A backend is an object with

    name                         how ``snnspec.load(..., backend=name)`` and ``snnspec compile -b name`` call it
    summary                      one line for ``--help`` and error messages
    package                      the folder of its code and templates (every file in it is in the cache key)
    split_options(ir, options)   -> (generation options, model options): validate ``load``'s keyword options,
                                 raise TypeError on unknown ones; generation options enter the cache key
    generate(ir, digest, **gen)  -> the source text of the generated module
    build(module, ir, device, seed, **model)   -> the model, from the imported generated module
    compile_outputs(ir, folder)  -> extra files ``snnspec compile`` writes beside the code (may be [])
    warnings(ir)                 -> (optional) messages ``snnspec compile`` prints as warnings

Backends are registered under the entry-point group ``snnspec.backends`` (``name = "module:object"``); the
two built-in ones are also known without installation metadata. A third-party package adds one with

    [project.entry-points."snnspec.backends"]
    mine = "my_package.backend:BACKEND"

and ``snnspec compile spec.yaml -b mine`` then works without touching snnspec.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import import_module
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:  # pragma: no cover
    from snnspec.ir.build import IR

GROUP = "snnspec.backends"
BUILTIN = {
    "torch": "snnspec.backends.torch.contract:BACKEND",
    "fixed": "snnspec.backends.fixed.contract:BACKEND",
}


@runtime_checkable
class Backend(Protocol):
    name: str
    summary: str
    package: Path

    def split_options(self, ir: IR, options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]: ...

    def generate(self, ir: IR, digest: str = "", **options: Any) -> str: ...

    def build(self, module: Any, ir: IR, device: Any, seed: int, **options: Any) -> Any: ...

    def compile_outputs(self, ir: IR, folder: Path) -> list[Path]: ...


def _entry_points() -> dict[str, str]:
    from importlib.metadata import entry_points

    try:
        found = entry_points(group=GROUP)
    except Exception:  # pragma: no cover - broken installation metadata
        return {}
    return {ep.name: ep.value for ep in found}


def registry() -> dict[str, str]:
    """name -> "module:object" of every backend (built-in first, then installed ones)."""
    return {**BUILTIN, **_entry_points()}


def names() -> list[str]:
    return list(registry())


_loaded: dict[str, Backend] = {}


def get(name: str) -> Backend:
    """The backend called ``name``; ValueError names the available ones."""
    if name in _loaded:
        return _loaded[name]
    known = registry()
    if name not in known:
        raise ValueError(f"unknown backend {name!r}; available: {', '.join(known)}")
    module, _, attr = known[name].partition(":")
    obj = import_module(module)
    for part in attr.split(".") if attr else ():
        obj = getattr(obj, part)
    missing = [m for m in ("name", "summary", "package", "split_options", "generate", "build", "compile_outputs")
               if not hasattr(obj, m)]
    if missing:
        raise TypeError(f"backend {name!r} ({known[name]}) does not provide {', '.join(missing)} (see snnspec/backend.py)")
    _loaded[name] = obj  # type: ignore[assignment]
    return obj  # type: ignore[return-value]


def no_options(options: Mapping[str, Any]) -> None:
    if options:
        raise TypeError(f"unknown options {sorted(options)}")
