"""Initial values of a generated model, drawn once in NumPy (float64) so every backend builds the same network.

Both runtimes call these with one ``numpy.random.Generator`` seeded by the model's seed, in the same order:
first every tensor of ``META["tensors"]`` (in table order), then every module of ``META["modules"]`` (in table
order). Sparse connectivity masks draw from their own generator, seeded by the projection's ``seed``, so
they do not depend on what else the network contains.

Distributions (``init`` of the IR, times its ``scale``):

    constant          value
    uniform           U(low, high)
    normal            N(mean, std)
    kaiming_uniform   U(-gain / sqrt(fan_in), gain / sqrt(fan_in))

Module parameters follow PyTorch's default layer initialisation: every weight and bias of a layer with
fan-in ``f`` is U(-1/sqrt(f), 1/sqrt(f)); a convolution's fan-in is in_channels * kernel.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def draw(init: Mapping[str, Any], shape: tuple[int, ...], rng: np.random.Generator, fan_in: int = 1) -> np.ndarray:
    """A float64 array drawn from an IR init (``{"dist": ..., args, "scale"}``)."""
    dist, scale = init["dist"], float(init.get("scale", 1.0))
    if dist == "constant":
        out = np.full(shape, float(init["value"]))
    elif dist == "uniform":
        out = rng.uniform(float(init["low"]), float(init["high"]), shape)
    elif dist == "normal":
        out = rng.normal(float(init["mean"]), float(init["std"]), shape)
    elif dist == "kaiming_uniform":
        bound = float(init.get("gain", 1.0)) / math.sqrt(max(fan_in, 1))
        out = rng.uniform(-bound, bound, shape)
    else:  # pragma: no cover - validated by the spec language
        raise ValueError(f"unknown init distribution {dist!r}")
    return out * scale


def connectivity_mask(shape: tuple[int, ...], p: float, seed: int, rows: list[int] | None = None) -> np.ndarray:
    """The fixed mask of a projection's synapses (bool, [pre, post]): Bernoulli(p) from its own seeded
    generator (sparse connectivity), or, with ``rows``, exactly the presynaptic rows listed (the named fields
    of an input: ``connectivity: {kind: fields, ...}``)."""
    if rows is not None:
        mask = np.zeros(shape, dtype=bool)
        mask[np.asarray(rows, dtype=np.int64)] = True
        return mask
    return np.random.default_rng(seed).random(shape) < p


def _fan_uniform(rng: np.random.Generator, fan: int, shape: tuple[int, ...]) -> np.ndarray:
    bound = 1.0 / math.sqrt(max(fan, 1))
    return rng.uniform(-bound, bound, shape)


def linear_params(rng: np.random.Generator, n_in: int, n_out: int) -> tuple[np.ndarray, np.ndarray]:
    """(W [in, out], b [out]) of one linear layer."""
    return _fan_uniform(rng, n_in, (n_in, n_out)), _fan_uniform(rng, n_in, (n_out,))


def mlp_params(layers: list[list[int]], rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """One (W [in, out], b [out]) per ``[in, out]`` layer, in order."""
    return [linear_params(rng, a, b) for a, b in layers]


def conv_history_params(meta: Mapping[str, Any], rng: np.random.Generator) -> dict[str, Any]:
    """RMA's adaptation module: ``embed`` (W [a, b], b [b]), ``convs`` [(W [out, in, k], b [out])], ``head``."""
    (a, b), (c, d) = meta["layers"][0], meta["layers"][-1]
    embed = linear_params(rng, a, b)
    convs = []
    for cv in meta["convs"]:
        fan = cv["in"] * cv["kernel"]
        convs.append((_fan_uniform(rng, fan, (cv["out"], cv["in"], cv["kernel"])), _fan_uniform(rng, fan, (cv["out"],))))
    head = linear_params(rng, c, d)
    return {"embed": embed, "convs": convs, "head": head}
