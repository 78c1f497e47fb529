"""Keep freed host memory mapped, so that training loops on the CPU do not page-fault every window.

A BPTT window allocates the same large tensors (time-batched currents, saved states, gradients) every
iteration and frees them at its end. glibc's malloc returns freed memory at the top of the heap to the kernel
once more than ``M_TRIM_THRESHOLD`` (dynamically 2x the mmap threshold, at most 64 MiB) is free, and serves
blocks above ``M_MMAP_THRESHOLD`` with fresh ``mmap``s; either way the next window touches fresh pages, and the
kernel zeroes and maps them one 4 KiB page at a time. Measured here (2 cores, SMA policy network, B 256, T 30):
≈ 15,000 page faults per forward+backward, and 20-30 % of its time.

:func:`keep_freed_memory` raises both thresholds (mmap to its ceiling, 32 MiB; trim to 1 GiB), process-wide,
through ``mallopt``, and turns the per-block ``mmap`` off (``M_MMAP_MAX`` 0): 32 MiB is glibc's ceiling for the
threshold, and a block above it (one synapse state of SMA at batch 1024: 1024 × 128 × 64 floats, 32 MiB) was
mapped afresh every step — 12,600 page faults and half the time of a B 1024 closed-loop ``step`` (36 against 19
ms). Blocks allocated on the main thread then come from the heap and are reused once freed (thread arenas
still map blocks of ≥ 64 MiB, whatever the setting). The costs: freed memory at the top of the heap stays
resident up to the trim threshold, and a large block freed below a live one (a one-off evaluation at a larger
batch) stays resident as a hole in the heap, with no bound — :func:`release_freed_memory` (``malloc_trim``)
hands such memory back. ``snnspec.load`` calls :func:`keep_freed_memory` for models on the CPU unless
``SNNSPEC_KEEP_FREED_MEMORY=0``; off glibc neither does anything.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
M_MMAP_MAX = -4
MMAP_THRESHOLD_MAX = 32 << 20  # glibc refuses larger values on 64-bit (HEAP_MAX_SIZE / 2)
TRIM_THRESHOLD = 1 << 30

_applied: bool | None = None


def enabled_by_environment() -> bool:
    """False when ``SNNSPEC_KEEP_FREED_MEMORY`` is set to 0/false/no/off."""
    return os.environ.get("SNNSPEC_KEEP_FREED_MEMORY", "1").strip().lower() not in ("0", "false", "no", "off")


def keep_freed_memory(trim_threshold: int = TRIM_THRESHOLD, mmap_threshold: int = MMAP_THRESHOLD_MAX) -> bool:
    """Set glibc's trim and mmap thresholds and turn its per-block mmap off (once per process); True when glibc
    accepted all three."""
    global _applied
    if _applied is not None:
        return _applied
    _applied = False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl, macOS, Windows): nothing to do
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    ok_mmap = mallopt(M_MMAP_THRESHOLD, int(mmap_threshold)) == 1
    ok_trim = mallopt(M_TRIM_THRESHOLD, min(int(trim_threshold), 2**31 - 1)) == 1
    ok_max = mallopt(M_MMAP_MAX, 0) == 1  # blocks above the threshold from the heap too (see above)
    _applied = ok_mmap and ok_trim and ok_max
    return _applied


def release_freed_memory() -> bool:
    """Hand freed heap memory back to the kernel now (glibc ``malloc_trim(0)``: the top of the heap and whole
    free pages inside it); True when glibc released something. Call it after a one-off large allocation."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        trim = libc.malloc_trim
    except (OSError, AttributeError):
        return False
    trim.argtypes, trim.restype = (ctypes.c_size_t,), ctypes.c_int
    return trim(0) == 1


def state() -> str:
    """One line for reports: whether the thresholds were raised in this process."""
    if _applied is None:
        return "glibc malloc defaults"
    if _applied:
        return (f"glibc malloc: mmap threshold {MMAP_THRESHOLD_MAX >> 20} MiB, trim threshold {TRIM_THRESHOLD >> 20} MiB, "
                "no per-block mmap")
    return "glibc malloc defaults (mallopt unavailable or refused)"
