"""Per-robot domain randomisation and the privileged vector e(t).

Parameters (one value per robot, resampled at that robot's reset, and mid-episode with
``randomization.resampling_time_s``):

    motor_gain g  in [0.8, 1.2]     multiplies the whole PD torque before the torque clip
    kp            in [12.5, 37.5]   N m / rad
    kd            in [0.25, 0.75]   N m s / rad
    friction mu   in [0.1, 2.75]    sliding friction of every contact

e(t) lists them in ``PRIVILEGED_FIELDS`` order, each normalised to [-1, 1] over its Table 1 range:
e_k = 2 (p_k - low_k) / (high_k - low_k) - 1 (nominal values land inside: Kp 20 -> -0.4, g 1 -> 0, ...).

The motor gain is not a quantity of its own for the dynamics: tau = clip(g (Kp (q* - q) - Kd qdot)) =
clip(g Kp (q* - q) - g Kd qdot), so robots with equal (g Kp, g Kd, mu) move identically, and nothing a
robot senses can tell g from Kp and Kd. ``privileged: effective`` (``EnvConfig``) reports the representative
of that class, e = normalise(1, g Kp, g Kd, mu) -- what an estimator from the motion can recover -- instead of
the raw parameters (``privileged: raw``, the default and the paper's). ``privileged: effective_delta`` is the
effective e minus its value at the nominal robot (g 1, Kp 20, Kd 0.5, mu 1): zero at nominal, so a pathway
that reads e is silent until the parameters differ from the nominal ones.
"""

from __future__ import annotations

import itertools

import numpy as np

from snnspec.sim.config import EnvConfig, RangeConfig

#: (name, low, high) of every privileged field, in order; low/high are the normalisation range (Table 1)
PRIVILEGED_FIELDS: list[tuple[str, float, float]] = [
    ("motor_gain", 0.8, 1.2),
    ("kp", 12.5, 37.5),
    ("kd", 0.25, 0.75),
    ("friction", 0.1, 2.75),
]
PRIVILEGED_DIM: int = len(PRIVILEGED_FIELDS)
PARAM_NAMES: tuple[str, ...] = tuple(name for name, _, _ in PRIVILEGED_FIELDS)
_LOW = np.array([lo for _, lo, _ in PRIVILEGED_FIELDS])
_HIGH = np.array([hi for _, _, hi in PRIVILEGED_FIELDS])


def nominal_parameters(cfg: EnvConfig) -> np.ndarray:
    """(4,) nominal values: motor gain, Kp, Kd from the control config, friction 1.0 (MuJoCo's default)."""
    return np.array([cfg.control.motor_gain, cfg.control.kp, cfg.control.kd, 1.0])


def normalise(params: np.ndarray) -> np.ndarray:
    """Map parameters (N, 4) to the privileged vector e (N, 4) in [-1, 1] over the Table 1 ranges."""
    return (2.0 * (params - _LOW) / (_HIGH - _LOW) - 1.0).astype(np.float32)


def effective(params: np.ndarray) -> np.ndarray:
    """(N, 4) the dynamically identical parameters with motor gain 1: (1, g Kp, g Kd, mu)."""
    p = np.array(params, dtype=np.float64)
    p[:, 1] *= p[:, 0]
    p[:, 2] *= p[:, 0]
    p[:, 0] = 1.0
    return p


#: the nominal robot's parameters (motor gain, Kp, Kd, friction)
NOMINAL = (1.0, 20.0, 0.5, 1.0)


def privileged_vector(params: np.ndarray, mode: str = "raw") -> np.ndarray:
    """The privileged vector e (N, 4) of parameters (N, 4): ``mode`` "raw", "effective" or "effective_delta"
    (module doc)."""
    if mode == "effective_delta":
        return normalise(effective(params)) - normalise(effective(np.array([NOMINAL])))
    return normalise(effective(params) if mode == "effective" else params)


def denormalise(e: np.ndarray) -> np.ndarray:
    return (np.asarray(e, dtype=np.float64) + 1.0) * 0.5 * (_HIGH - _LOW) + _LOW


class ParameterSampler:
    """Draws per-robot parameters, deterministically from its generator (uniform mode) or the robot index
    (grid mode)."""

    def __init__(self, cfg: EnvConfig, num_envs: int, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.nominal = nominal_parameters(cfg)
        r = cfg.randomization
        self.ranges: list[RangeConfig] = [getattr(r, name) for name in PARAM_NAMES]
        self.enabled = np.array([rc.enabled for rc in self.ranges])
        self._grid: np.ndarray | None = None
        if r.mode == "grid":
            axes = [
                np.linspace(rc.low, rc.high, r.grid_points) if rc.enabled else np.array([self.nominal[k]])
                for k, rc in enumerate(self.ranges)
            ]
            combos = np.array(list(itertools.product(*axes)))
            self._grid = combos[np.arange(num_envs) % len(combos)]

    @property
    def grid(self) -> np.ndarray | None:
        """(num_envs, 4) grid values in grid mode, else None."""
        return self._grid

    def sample(self, env_ids: np.ndarray) -> np.ndarray:
        """Parameters (len(env_ids), 4) for the robots ``env_ids``."""
        n = len(env_ids)
        if self._grid is not None:
            return self._grid[env_ids].copy()
        out = np.tile(self.nominal, (n, 1))
        for k, rc in enumerate(self.ranges):
            if rc.enabled:
                out[:, k] = self.rng.uniform(rc.low, rc.high, size=n)
        return out
