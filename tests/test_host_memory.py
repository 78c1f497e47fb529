"""snnspec.host_memory: glibc's malloc thresholds, raised by snnspec.load on the CPU unless switched off."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from snnspec import host_memory

glibc = sys.platform.startswith("linux") and os.confstr("CS_GNU_LIBC_VERSION").startswith("glibc")


def _run(code: str, **env: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, **env}, check=True)
    return out.stdout.strip()


def _faults_script(count: int, elems: int) -> str:
    """The head of a subprocess script: ``faults(n)`` counts the minor page faults of ``n`` window-like
    rounds, each writing ``count`` tensors of ``elems`` floats and freeing them together."""
    return f"""
import resource, sys, torch
from snnspec import host_memory as h
def faults(n=10):
    r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(n):
        bufs = [torch.ones({elems}) for _ in range({count})]  # every page written
        del bufs
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0
"""


def test_environment_switch(monkeypatch: pytest.MonkeyPatch) -> None:
    for off in ("0", "false", "No", "off"):
        monkeypatch.setenv("SNNSPEC_KEEP_FREED_MEMORY", off)
        assert not host_memory.enabled_by_environment()
    monkeypatch.setenv("SNNSPEC_KEEP_FREED_MEMORY", "1")
    assert host_memory.enabled_by_environment()
    monkeypatch.delenv("SNNSPEC_KEEP_FREED_MEMORY")
    assert host_memory.enabled_by_environment()


@pytest.mark.skipif(not glibc, reason="mallopt is glibc's")
def test_import_changes_nothing_and_load_raises_the_thresholds() -> None:
    code = ("import snnspec\nfrom snnspec import host_memory as h\nprint(h.state())\n"
            "snnspec.load('tests/specs/tiny_plastic.yaml')\nprint(h.state())")
    before, after = _run(code).splitlines()
    assert before == "glibc malloc defaults"
    assert after.startswith("glibc malloc: mmap threshold 32 MiB, trim threshold 1024 MiB")


@pytest.mark.skipif(not glibc, reason="mallopt is glibc's")
def test_switched_off_by_the_environment() -> None:
    code = "import snnspec\nfrom snnspec import host_memory as h\nsnnspec.load('tests/specs/tiny_plastic.yaml')\nprint(h.state())"
    assert _run(code, SNNSPEC_KEEP_FREED_MEMORY="0") == "glibc malloc defaults"


@pytest.mark.skipif(not glibc, reason="mallopt is glibc's")
def test_freed_blocks_are_reused_without_page_faults() -> None:
    """A window-like pattern (three 16 MiB tensors written, then freed together): with glibc's defaults the freed
    top of the heap is trimmed and every repeat faults its pages in again; with the thresholds raised it does not."""
    code = _faults_script(3, 4 << 20) + """
faults(2)
default = faults()
ok = h.keep_freed_memory()
faults(2)
print(default, ok, faults())
"""
    default, ok, raised = _run(code).split()
    assert ok == "True"
    assert int(default) > 10 * 1024, default  # at least 4 MiB of fresh pages per repeat
    assert int(raised) < 1000, raised


@pytest.mark.skipif(not glibc, reason="mallopt is glibc's")
def test_blocks_above_the_mmap_ceiling_are_reused_too() -> None:
    """40 MiB tensors, above glibc's 32 MiB ceiling for the mmap threshold: mapped afresh on every allocation
    by default (a closed-loop step at batch 1024 paid 12,600 faults a step), reused from the heap once raised
    (as ``snnspec.load`` does, before the model's tensors exist)."""
    code = _faults_script(2, 10 << 20) + """
ok = h.keep_freed_memory() if sys.argv[1] == "raised" else True
faults(20)  # (the heap settles in a few rounds)
print(ok, faults())
"""
    counts = {}
    for mode in ("default", "raised"):
        out = subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, check=True)
        ok, counts[mode] = out.stdout.split()
        assert ok == "True"
    assert int(counts["default"]) > 10 * 10 * 1024, counts  # 2 x 40 MiB of fresh pages per repeat
    assert int(counts["raised"]) < 1000, counts


@pytest.mark.skipif(not glibc, reason="malloc_trim is glibc's")
def test_a_freed_hole_below_a_live_block_is_released_on_request() -> None:
    """With the per-block mmap off, a large block freed below a live one stays resident (a hole in the heap);
    release_freed_memory hands it back (found by review: 1.5 GiB stayed resident)."""
    code = """
import torch
from snnspec import host_memory as h
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * 4096 >> 20
h.keep_freed_memory()
base = rss()
big = torch.ones(64 << 20)  # 256 MiB
small = torch.ones(1 << 20)  # 4 MiB above it: the big block is not at the top
del big
held = rss() - base
print(held, h.release_freed_memory(), rss() - base)
"""
    held, released, after = _run(code).split()
    assert int(held) > 200, held  # the hole stayed resident
    assert released == "True" and int(after) < 50, (held, after)
