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

BACKENDS = ("torch", "fixed")


def cache_dir() -> Path:
    """Where generated modules are cached: ``$SNNSPEC_CACHE`` or ``~/.cache/snnspec``."""
    return Path(os.environ.get("SNNSPEC_CACHE") or Path.home() / ".cache" / "snnspec")


def _backend(name: str):
    if name == "torch":
        from snnspec.backends.torch import lower

        return lower
    if name == "fixed":
        from snnspec.backends.fixed import lower as fixed_lower

        return fixed_lower
    raise ValueError(f"unknown backend {name!r}; available: {', '.join(BACKENDS)}")


#: Compiler modules outside the backends that shape generated code (the IR itself is hashed as data).
_SHARED_SOURCES = ("codegen.py", "errors.py", "expr", "ir", "spec")


def digest_sources(backend: str) -> list[Path]:
    """Every file whose change can change ``backend``'s generated code: the backend's whole package (lowering,
    templates, the C printers whose output the generated module embeds, runtimes) and the shared compiler."""
    mod = _backend(backend)
    here = Path(__file__).parent
    files = [p for p in Path(mod.__file__).parent.rglob("*") if p.suffix in (".py", ".j2")]
    for name in _SHARED_SOURCES:
        path = here / name
        files += [path] if path.is_file() else list(path.rglob("*.py"))
    return sorted(p for p in files if "__pycache__" not in p.parts)


_sources_cache: dict[tuple, str] = {}


def _sources_hash(paths: list[Path]) -> str:
    """sha256 over the files' names and contents, memoised on (path, mtime, size) so repeated loads are cheap."""
    key = tuple((str(p), *(lambda st: (st.st_mtime_ns, st.st_size))(p.stat())) for p in paths)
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
    return _backend(backend).generate(ir, digest=d, **options), d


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
    """Compile ``spec`` for ``backend`` and build the model.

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
    if (backend == "fixed" or str(device).startswith("cpu")) and host_memory.enabled_by_environment():
        host_memory.keep_freed_memory()  # no page faults on every window's fresh tensors (see host_memory)
    if backend == "fixed":  # options: mode ("fixed", or "float": the float64 NumPy reference), constants (float mode),
        # array ("numpy", or "torch": the same integer program on int64 torch tensors, the Torch integer emulation;
        # or "qat": the same program on float64 tensors with straight-through rounding, an nn.Module for QAT)
        from snnspec.backends.fixed.lower import profile_key

        gen = {"mode": options.pop("mode", "fixed"), "profile": profile_key(ir)}  # the profile is in the cache key
        if "constants" in options:
            gen["constants"] = options.pop("constants")
        array = options.pop("array", "numpy")
        if array != "numpy":  # only named when not the default: the NumPy target's cache key is unchanged
            gen["array"] = array
        if options:
            raise TypeError(f"unknown options {sorted(options)}")
        model = load_module(ir, backend, **gen).Network(seed=seed)
        model.ir = ir
        return model
    surrogate = options.pop("surrogate", None)
    batched = bool(options.pop("batched", True))
    module = load_module(ir, backend, exact=surrogate == "smooth", batched=batched)
    import torch

    ckpt = options.pop("checkpoint_steps", None)
    model = module.Network(device=device, dtype=options.pop("dtype", torch.float32), seed=seed, surrogate=surrogate,
                           compile=bool(options.pop("compile", False)))
    if options:
        raise TypeError(f"unknown options {sorted(options)}")
    if ckpt is not None:
        model.checkpoint_steps = int(ckpt)
    model.ir = ir
    return model
