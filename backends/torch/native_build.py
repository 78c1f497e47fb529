"""Compiling generated C: the system C compiler, a cache of shared libraries keyed by source and CPU.

``build(source)`` compiles ``source`` with ``cc -O3 -march=native -fopenmp`` (``$CC`` and ``$SNNSPEC_CFLAGS``
respected) into ``<cache>/native/window_<digest>.so`` — the digest covers the source, this CPU's flags and the
extra flags — atomically (a temporary file renamed into place), and loads it with ``ctypes``.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any




# --------------------------------------------------------------------------------------------- runtime
def cpu_key() -> str:
    try:
        flags = next(line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("flags"))
    except (OSError, StopIteration):
        flags = ""
    import platform

    return hashlib.sha256((platform.machine() + flags).encode()).hexdigest()[:12]


def build(source: str) -> Any:
    from snnspec.api import cache_dir

    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise OSError("no C compiler (cc) on PATH")
    extra = os.environ.get("SNNSPEC_CFLAGS", "").split()  # more compiler flags (part of the cache key)
    digest = hashlib.sha256((source + cpu_key() + " ".join(extra)).encode()).hexdigest()[:16]
    folder = cache_dir() / "native"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        folder = Path(tempfile.gettempdir()) / "snnspec-cache" / "native"
        folder.mkdir(parents=True, exist_ok=True)
    so = folder / f"window_{digest}.so"
    if not so.exists():
        src = folder / f"window_{digest}.c"
        src.write_text(source)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".so-", suffix=".so")
        os.close(fd)
        # reassociation lets the reductions over a loop (the bars of pre/post-synaptic values) vectorise
        cmd = [cc, "-O3", "-march=native", "-fopenmp", "-fassociative-math", "-fno-signed-zeros", "-fno-trapping-math",
               *extra, "-fPIC", "-shared", "-o", tmp, str(src), "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if r.returncode != 0:
            os.unlink(tmp)
            raise OSError(f"{' '.join(cmd)} failed: {r.stderr.strip()[-400:]}")
        os.replace(tmp, so)
    return ctypes.CDLL(str(so))
