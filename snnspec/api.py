"""``snnspec.load``: spec in, a ready model of a backend out (generated code cached by a hash of the spec)."""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from snnspec import host_memory
from snnspec.ir.build import IR, build_ir

#: the built-in backends; ``snnspec.backend.names()`` lists installed ones too
BACKENDS = ("torch", "fixed")


def cache_dir() -> Path:
    """Where generated modules are cached: ``$SNNSPEC_CACHE`` or ``~/.cache/snnspec``."""
    return Path(os.environ.get("SNNSPEC_CACHE") or Path.home() / ".cache" / "snnspec")


def _backend(name: str) -> Any:
    from snnspec import backend

    return backend.get(name)


#: Compiler modules outside the backends that shape generated code (the IR itself is hashed as data).
_SHARED_SOURCES = ("codegen.py", "errors.py", "lowered.py", "expr", "ir", "spec")


def digest_sources(backend: str) -> list[Path]:
    """Every file whose change can change ``backend``'s generated code: the backend's whole package (lowering,
    templates, the C printers whose output the generated module embeds, runtimes) and the shared compiler."""
    here = Path(__file__).parent
    files = [p for p in Path(_backend(backend).package).rglob("*") if p.suffix in (".py", ".j2")]
    for name in _SHARED_SOURCES:
        path = here / name
        files += [path] if path.is_file() else list(path.rglob("*.py"))
    return sorted(p for p in files if "__pycache__" not in p.parts)


_sources_cache: dict[tuple, str] = {}


def _sources_hash(paths: list[Path]) -> str:
    """sha256 over the files' names and contents, memoised on (path, mtime, size) so repeated loads are cheap."""
    key = tuple((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in paths)
    if key not in _sources_cache:
        h = hashlib.sha256()
        for p in paths:
            h.update(p.name.encode() + b"\0" + p.read_bytes())
        _sources_cache[key] = h.hexdigest()
    return _sources_cache[key]


def digest(ir: IR, backend: str, options: dict[str, Any] | None = None) -> str:
    """Hash of the resolved IR, every source that shapes the backend's code (``digest_sources``) and the
    compiler version."""
    from snnspec import __version__
    from snnspec.codegen import spec_hash
    from snnspec.ir.export import to_json_dict

    sources = _sources_hash(digest_sources(backend))
    data = to_json_dict(ir)
    data["graph"].pop("files", None)
    return spec_hash(data, backend, {"templates": sources, **(options or {})}, __version__)


def generate_code(ir: IR, backend: str = "torch", **options: Any) -> tuple[str, str]:
    """(source text, digest) of ``ir`` for ``backend`` with code-generation ``options``."""
    d = digest(ir, backend, options)
    return _backend(backend).generate(ir, d, **options), d


def _import(path: Path, name: str) -> Any:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def load_module(ir: IR, backend: str = "torch", **options: Any) -> Any:
    """Generate (or reuse from the cache) and import the module of ``ir``."""
    source, d = generate_code(ir, backend, **options)
    folder = cache_dir() / backend
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:  # a read-only home: fall back to the temporary folder
        folder = Path(tempfile.gettempdir()) / "snnspec-cache" / backend
        folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{ir.name}_{d}.py"
    if not path.exists() or path.read_text() != source:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".gen-", suffix=".py")
        with os.fdopen(fd, "w") as f:
            f.write(source)
        os.replace(tmp, path)
    return _import(path, f"snnspec_generated_{backend}_{ir.name}_{d}")


def load(spec: str | os.PathLike[str] | IR, backend: str = "torch", device: Any = "cpu", seed: int = 0, **options: Any) -> Any:
    """Compile ``spec`` for ``backend`` (any registered one, ``snnspec/backend.py``) and build the model; the
    backend's ``split_options`` checks ``options``.

    Torch options: ``dtype`` (default float32); ``surrogate`` (override every model's surrogate; ``"smooth"``
    runs the sigmoid forward and keeps the gradient through resets, so gradients are exact: for checks);
    ``checkpoint_steps`` (segment length of the checkpointed stepped loop; 0 keeps the whole graph; default:
    checkpoint only windows too large for ``model.checkpoint_budget``); ``compile`` (hand the plasticity kernels
    to ``torch.compile``: much faster plastic steps after a compile of some seconds); ``batched=False`` (step
    every task under plain autograd, rules included, no generated adjoints: the reference the fast path is
    tested against).

    On the CPU this also raises glibc's malloc thresholds for the process (:mod:`snnspec.host_memory`);
    ``SNNSPEC_KEEP_FREED_MEMORY=0`` keeps the defaults."""
    ir = spec if isinstance(spec, IR) else build_ir(spec)
    be = _backend(backend)
    gen, model_options = be.split_options(ir, options)
    if (backend == "fixed" or str(device).startswith("cpu")) and host_memory.enabled_by_environment():
        host_memory.keep_freed_memory()  # no page faults on every window's fresh tensors (see host_memory)
    model = be.build(load_module(ir, backend, **gen), ir, device, seed, **model_options)
    model.ir = ir
    return model
