"""Rough terrain: a heightfield from Perlin (gradient) fractal noise, generated deterministically from a seed.

Interpretation of the paper's parameters (documented in docs/sim.md):

* ``horizontal_scale`` H is metres per heightfield sample (Isaac Gym / legged_gym's convention);
* ``vertical_scale`` V is metres per unit of noise;
* the noise is defined on the sample grid: octave k samples gradient noise at sample coordinates times
  ``frequency * lacunarity**k`` (cycles per sample) and weighs it by ``amplitude * gain**k``, so

      h(i, j) = V * sum_{k < octaves} amplitude * gain**k * perlin(frequency * lacunarity**k * (j, i))

  in metres. Changing H stretches the same pattern horizontally (Table 1's H 0.8 gives ten times wider
  features than the paper's H 0.08).

Perlin noise: random unit gradients on the integer lattice, the quintic fade 6t^5 - 15t^4 + 10t^3, and
bilinear blending of the four corner dot products; it is zero on lattice points and lies in about
[-0.71, 0.71].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: named presets: (vertical_scale m, horizontal_scale m per sample)
TERRAIN_PRESETS: dict[str, tuple[float, float]] = {"paper": (0.35, 0.08), "table1": (0.25, 0.8)}


def _fade(t: np.ndarray) -> np.ndarray:
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def perlin2d(nrow: int, ncol: int, frequency: float, rng: np.random.Generator) -> np.ndarray:
    """Gradient noise sampled at (x, y) = frequency * (col, row) on an ``nrow x ncol`` grid."""
    x = np.arange(ncol, dtype=np.float64) * frequency
    y = np.arange(nrow, dtype=np.float64) * frequency
    nx, ny = int(np.floor(x[-1])) + 2, int(np.floor(y[-1])) + 2
    angle = rng.uniform(0.0, 2.0 * np.pi, size=(ny, nx))
    gx, gy = np.cos(angle), np.sin(angle)

    x0 = np.floor(x).astype(np.int64)
    y0 = np.floor(y).astype(np.int64)
    fx = (x - x0)[None, :]
    fy = (y - y0)[:, None]
    xi, yi = x0[None, :], y0[:, None]

    def corner(dx: int, dy: int) -> np.ndarray:
        gxc = gx[yi + dy, xi + dx]
        gyc = gy[yi + dy, xi + dx]
        return gxc * (fx - dx) + gyc * (fy - dy)

    u, v = _fade(fx), _fade(fy)
    n00, n10, n01, n11 = corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1)
    nx0 = n00 + u * (n10 - n00)
    nx1 = n01 + u * (n11 - n01)
    return nx0 + v * (nx1 - nx0)


def fractal_noise(
    nrow: int,
    ncol: int,
    *,
    octaves: int,
    lacunarity: float,
    gain: float,
    amplitude: float,
    frequency: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Sum of ``octaves`` Perlin layers; layer k has frequency f*lacunarity^k and weight amplitude*gain^k."""
    out = np.zeros((nrow, ncol))
    for k in range(octaves):
        out += amplitude * gain**k * perlin2d(nrow, ncol, frequency * lacunarity**k, rng)
    return out


@dataclass(frozen=True)
class Heightfield:
    """Heights in metres on a regular grid centred on the world origin.

    ``heights[i, j]`` is the ground height at x = x0 + j*H, y = y0 + i*H (row index along y, as MuJoCo's
    hfield), with x0 = -(ncol-1)*H/2 and y0 = -(nrow-1)*H/2.
    """

    heights: np.ndarray
    horizontal_scale: float

    @property
    def nrow(self) -> int:
        return int(self.heights.shape[0])

    @property
    def ncol(self) -> int:
        return int(self.heights.shape[1])

    @property
    def half_extent(self) -> tuple[float, float]:
        """(half size along x, half size along y) in metres."""
        return (
            (self.ncol - 1) * self.horizontal_scale / 2.0,
            (self.nrow - 1) * self.horizontal_scale / 2.0,
        )

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of the heights at world points (clamped to the field's edge)."""
        hx, hy = self.half_extent
        cx = np.clip((np.asarray(x, dtype=np.float64) + hx) / self.horizontal_scale, 0, self.ncol - 1)
        cy = np.clip((np.asarray(y, dtype=np.float64) + hy) / self.horizontal_scale, 0, self.nrow - 1)
        j0 = np.minimum(np.floor(cx).astype(np.int64), self.ncol - 2)
        i0 = np.minimum(np.floor(cy).astype(np.int64), self.nrow - 2)
        tx, ty = cx - j0, cy - i0
        h = self.heights
        top = h[i0, j0] * (1 - tx) + h[i0, j0 + 1] * tx
        bot = h[i0 + 1, j0] * (1 - tx) + h[i0 + 1, j0 + 1] * tx
        return top * (1 - ty) + bot * ty


def generate_heightfield(
    *,
    size: float,
    vertical_scale: float,
    horizontal_scale: float,
    octaves: int = 2,
    lacunarity: float = 2.5,
    gain: float = 1.5,
    amplitude: float = 1.0,
    frequency: float = 0.05,
    seed: int = 0,
) -> Heightfield:
    """A square field ``size`` metres wide: ``round(size / H) + 1`` samples per side, heights in metres."""
    if horizontal_scale <= 0 or size <= 0:
        raise ValueError("terrain size and horizontal_scale must be positive")
    n = int(round(size / horizontal_scale)) + 1
    if n < 2:
        raise ValueError(f"terrain of size {size} m at {horizontal_scale} m per sample has fewer than 2 samples")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7E22A1]))
    noise = fractal_noise(
        n, n, octaves=octaves, lacunarity=lacunarity, gain=gain, amplitude=amplitude,
        frequency=frequency, rng=rng,
    )
    return Heightfield(heights=vertical_scale * noise, horizontal_scale=float(horizontal_scale))
