"""Inputs a spec drives itself (``inputs.NAME.source``), drawn for a whole window at once, the same in
every backend.

    poisson    s[t, b, i] = 1 if u(seed, site, t, b * size + i) < p_i else 0,    p_i = rate_i * dt / 1000
               (``shared``: u(seed, site, t, b), one draw per step for all inputs of a row)
    constant   x[t, b, i] = value
    step       x[t, b, i] = value if start <= t * dt < stop else 0                 (ms)

``u`` is a counter-based uniform in [0, 1): ``hash32`` of (seed, site, the row's step counter t, index) /
2^32, with ``site`` a hash of the input's name. A row's spikes therefore depend only on the seed, the input
and the step — not on the batch size, on how a run is cut into windows, or on the backend — and no
generator state has to be carried in the model.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from typing import Any

import numpy as np

M32 = 0xFFFFFFFF


def hash32(seed: int, site: int, t: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """A counter-based 32-bit hash of (seed, site, t, idx), in int64 without overflow: every multiplier is
    below 2**31 and every operand below 2**32."""
    h = (seed * 0x9E3779B1 + site * 0x85EBCA77 + (t & M32) * 0x7FEB352D + idx) & M32
    h ^= h >> 16
    h = (h * 0x7FEB352D) & M32
    h ^= h >> 15
    h = (h * 0x2C1B3C6D) & M32
    h ^= h >> 16
    return h


def site_of(name: str) -> int:
    return zlib.crc32(name.encode()) & 0x7FFFFFFF


def draw(name: str, source: Mapping[str, Any], size: int, t: np.ndarray) -> np.ndarray:
    """The input ``name`` for the steps ``t`` ([T, B] int64, the step counter of each row: 1 on the first step
    after a reset), as float64 [T, B, size]."""
    T, B = t.shape
    kind = source["kind"]
    if kind == "constant":
        return np.full((T, B, size), float(source["value"]))
    if kind == "step":
        ms = t.astype(np.float64) * float(source["dt"])
        on = ms >= float(source["start"])
        if source.get("stop") is not None:
            on &= ms < float(source["stop"])
        return np.broadcast_to((on * float(source["value"]))[:, :, None], (T, B, size)).copy()
    if kind != "poisson":  # pragma: no cover - validated by the spec language
        raise ValueError(f"unknown source kind {kind!r}")
    rows = np.arange(B, dtype=np.int64)[None, :, None]
    idx = rows if source["shared"] else rows * size + np.arange(size, dtype=np.int64)[None, None, :]
    u = hash32(int(source["seed"]), site_of(name), t.astype(np.int64)[:, :, None], idx)
    p = np.asarray(source["p"], dtype=np.float64)
    threshold = np.floor(p * 2.0**32)  # u / 2^32 < p  <=>  u < p * 2^32
    return np.broadcast_to(u < threshold, (T, B, size)).astype(np.float64)


def sourced(meta_inputs: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The inputs a network draws itself."""
    return [k for k, v in meta_inputs.items() if v.get("source")]


def fill(meta_inputs: Mapping[str, Mapping[str, Any]], given: Mapping[str, Any], t0: np.ndarray, T: int) -> dict[str, np.ndarray]:
    """The sourced inputs that ``given`` does not hold, for the T steps after the rows' counters ``t0`` [B]."""
    t = np.asarray(t0, dtype=np.int64)[None, :] + np.arange(1, T + 1, dtype=np.int64)[:, None]
    return {k: draw(k, meta_inputs[k]["source"], int(meta_inputs[k]["size"]), t)
            for k in sourced(meta_inputs) if k not in given}
