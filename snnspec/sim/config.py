"""Environment configuration: nested dataclasses whose defaults are the paper's (legged_gym A1) settings.

``EnvConfig.from_dict`` builds a config from plain dicts (e.g. a YAML section) and rejects unknown keys
with the dotted path of the offending key and the keys that are allowed there.
"""

from __future__ import annotations

import dataclasses
import types
from dataclasses import dataclass, field
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

#: how ``EnvConfig.privileged`` defines e (``randomization.privileged_vector``)
PRIVILEGED_MODES = ("raw", "effective", "effective_delta")

T = TypeVar("T")


class ConfigError(ValueError):
    """An invalid environment configuration (unknown key, wrong type, bad value)."""


@dataclass
class ControlConfig:
    """Joint PD control: q* = action_scale * a + q0, tau = g * (Kp (q* - q) - Kd qdot), |tau| <= torque_limit."""

    kp: float = 20.0
    kd: float = 0.5
    motor_gain: float = 1.0
    action_scale: float = 0.25
    torque_limit: float = 33.5
    clip_actions: float = 100.0
    sim_dt: float = 0.005
    decimation: int = 4


@dataclass
class CommandConfig:
    """Velocity commands (vx m/s, vy m/s, yaw rate rad/s), legged_gym's handling (the paper is silent on it).

    At each episode start and every ``resampling_time_s`` of it (0: held for the whole episode) a robot draws
    vx, vy uniformly from their ranges; an xy command shorter than ``min_lin_vel`` is zeroed (standing still is
    then a commanded task). With ``heading_command`` a target heading is drawn from ``heading`` (rad, world
    frame) instead of a yaw rate, and every policy step the yaw-rate command is
    ``clip(heading_gain * wrap(heading* - heading), ang_vel_yaw)``; without it the yaw rate is drawn from
    ``ang_vel_yaw``. ``QuadrupedSim.set_commands`` overrides all of this per robot until its next reset.

    ``zero_lin_vel_y_prob`` (not legged_gym's; default 0): the probability that a draw's vy is set to 0, so that
    straight-ahead commands (vy = 0 exactly, the walk test's) are in the training distribution and not a
    measure-zero set (docs/sim.md, "Learnability").
    """

    lin_vel_x: tuple[float, float] = (-1.0, 1.0)
    lin_vel_y: tuple[float, float] = (-1.0, 1.0)
    ang_vel_yaw: tuple[float, float] = (-1.0, 1.0)
    heading: tuple[float, float] = (-3.14159265, 3.14159265)
    heading_command: bool = True
    heading_gain: float = 0.5
    resampling_time_s: float = 10.0
    min_lin_vel: float = 0.2
    zero_lin_vel_y_prob: float = 0.0

    @classmethod
    def fixed(cls, vx: float, vy: float = 0.0, yaw: float = 0.0) -> CommandConfig:
        """One command for every robot for the whole episode (evaluations): no resampling, heading, zeroing."""
        return cls(
            lin_vel_x=(vx, vx), lin_vel_y=(vy, vy), ang_vel_yaw=(yaw, yaw), heading_command=False,
            resampling_time_s=0.0, min_lin_vel=0.0,
        )


@dataclass
class NoiseConfig:
    """Uniform observation noise U(-n, n) in physical units; scaled by the observation scales and ``level``."""

    enabled: bool = True
    level: float = 1.0
    lin_vel: float = 0.1
    ang_vel: float = 0.2
    gravity: float = 0.05
    dof_pos: float = 0.01
    dof_vel: float = 1.5


@dataclass
class RangeConfig:
    """One randomised parameter: sampled in [low, high] when enabled, else the nominal value is used."""

    enabled: bool = False
    low: float = 0.0
    high: float = 1.0


def _range(low: float, high: float) -> Any:
    return field(default_factory=lambda: RangeConfig(enabled=False, low=low, high=high))


@dataclass
class RandomizationConfig:
    """Per-robot domain randomisation (Table 1 ranges), resampled at every reset of that robot.

    ``mode = "uniform"``: each enabled parameter ~ U(low, high), independently per robot.
    ``mode = "grid"``: each enabled parameter takes ``grid_points`` evenly spaced values in [low, high];
    robot i gets combination ``i mod n_combinations`` of the Cartesian product, fixed across resets.
    Friction is quantised to ``friction_resolution`` (one MjModel per distinct friction value).
    ``resampling_time_s > 0`` also draws new parameters every that many seconds of an episode (a step change
    mid-episode, as the adaptation test makes; robots given parameters by ``set_parameters`` keep them).
    """

    mode: str = "uniform"
    grid_points: int = 5
    motor_gain: RangeConfig = _range(0.8, 1.2)
    kp: RangeConfig = _range(12.5, 37.5)
    kd: RangeConfig = _range(0.25, 0.75)
    friction: RangeConfig = _range(0.1, 2.75)
    friction_resolution: float = 0.05
    resampling_time_s: float = 0.0


@dataclass
class TerrainConfig:
    """Ground: ``preset`` is "flat" (a plane, the default), "paper" (V 0.35, H 0.08), "table1" (V 0.25,
    H 0.8) or "custom" (the vertical_scale / horizontal_scale fields). See ``terrain.py`` for the math."""

    preset: str = "flat"
    octaves: int = 2
    lacunarity: float = 2.5
    gain: float = 1.5
    amplitude: float = 1.0
    vertical_scale: float = 0.35
    horizontal_scale: float = 0.08
    frequency: float = 0.05
    size: float = 20.0
    spawn_half_width: float = 5.0
    seed: int | None = None

    def scales(self) -> tuple[float, float]:
        """(vertical_scale, horizontal_scale) after applying the preset."""
        from snnspec.sim.terrain import TERRAIN_PRESETS

        if self.preset in TERRAIN_PRESETS:
            return TERRAIN_PRESETS[self.preset]
        return (self.vertical_scale, self.horizontal_scale)


@dataclass
class RewardConfig:
    """Reward scales (multiplied by the policy dt inside the env, as legged_gym does); 0 disables a term."""

    tracking_lin_vel: float = 1.0
    tracking_ang_vel: float = 0.5
    lin_vel_z: float = -2.0
    ang_vel_xy: float = -0.05
    torques: float = -0.0002
    dof_acc: float = -2.5e-7
    action_rate: float = -0.01
    collision: float = -1.0
    feet_air_time: float = 1.0
    tracking_sigma: float = 0.25
    only_positive_rewards: bool = True
    air_time_target: float = 0.5
    air_time_min_command: float = 0.1
    foot_contact_force: float = 1.0
    collision_contact_force: float = 0.1


@dataclass
class TerminationConfig:
    """An episode terminates when the trunk touches the ground (net contact force above ``trunk_contact_force``
    N) or the robot flips (projected gravity z above ``flip_gravity_z``: 0 means tilted past 90 degrees)."""

    trunk_contact_force: float = 1.0
    flip_gravity_z: float = 0.0


@dataclass
class ResetConfig:
    """Per-robot reset: keyframe joints scaled by U(joint_pos_scale) (clipped to the joint range), base linear
    and angular velocity U(-v, v) per axis (legged_gym's A1 defaults); the trunk is raised until no foot starts
    below the keyframe's feet."""

    joint_pos_scale: tuple[float, float] = (0.5, 1.5)
    base_lin_vel: float = 0.5
    base_ang_vel: float = 0.5


@dataclass
class EnvConfig:
    """Everything the quadruped environment needs; defaults reproduce the paper's setting."""

    episode_length_s: float = 20.0
    history_len: int = 10
    obs_clip: float = 100.0
    nthread: int = 2
    #: the privileged vector e: "raw" (g, Kp, Kd, mu) or "effective" (1, g Kp, g Kd, mu), normalised; or
    #: "effective_delta", the effective e minus its nominal value
    #: (``randomization.py``: only g Kp and g Kd act on the robot)
    privileged: str = "raw"
    control: ControlConfig = field(default_factory=ControlConfig)
    commands: CommandConfig = field(default_factory=CommandConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    reset: ResetConfig = field(default_factory=ResetConfig)

    @property
    def policy_dt(self) -> float:
        return self.control.sim_dt * self.control.decimation

    @property
    def max_episode_steps(self) -> int:
        return int(round(self.episode_length_s / self.policy_dt))

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> EnvConfig:
        """Build from nested plain dicts; unknown keys raise ``ConfigError`` naming the dotted path."""
        cfg = _build(cls, data or {}, "")
        cfg.validate()
        return cfg

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def validate(self) -> None:
        c = self.control
        if c.decimation < 1 or c.sim_dt <= 0:
            raise ConfigError("control.decimation must be >= 1 and control.sim_dt > 0")
        if self.history_len < 1:
            raise ConfigError("history_len must be >= 1")
        if self.privileged not in PRIVILEGED_MODES:
            raise ConfigError(f"privileged must be one of {', '.join(PRIVILEGED_MODES)}, got {self.privileged!r}")
        if self.randomization.mode not in ("uniform", "grid"):
            raise ConfigError(f"randomization.mode must be 'uniform' or 'grid', got {self.randomization.mode!r}")
        if self.randomization.grid_points < 1:
            raise ConfigError("randomization.grid_points must be >= 1")
        if self.randomization.resampling_time_s < 0:
            raise ConfigError("randomization.resampling_time_s must be >= 0")
        if self.terrain.preset not in ("flat", "paper", "table1", "custom"):
            raise ConfigError(
                f"terrain.preset must be one of 'flat', 'paper', 'table1', 'custom', got {self.terrain.preset!r}"
            )
        for name in ("motor_gain", "kp", "kd", "friction"):
            r: RangeConfig = getattr(self.randomization, name)
            if r.low > r.high:
                raise ConfigError(f"randomization.{name}: low {r.low} > high {r.high}")
        cm = self.commands
        if cm.resampling_time_s < 0 or cm.min_lin_vel < 0 or cm.heading_gain < 0:
            raise ConfigError("commands.resampling_time_s, min_lin_vel and heading_gain must be >= 0")
        if not 0.0 <= cm.zero_lin_vel_y_prob <= 1.0:
            raise ConfigError(f"commands.zero_lin_vel_y_prob must be in [0, 1], got {cm.zero_lin_vel_y_prob}")
        for name in ("lin_vel_x", "lin_vel_y", "ang_vel_yaw", "heading"):
            lo, hi = getattr(self.commands, name)
            if lo > hi:
                raise ConfigError(f"commands.{name}: low {lo} > high {hi}")


def _build(cls: type[T], data: Any, path: str, default: Any = None) -> T:
    """``cls`` from a mapping, starting from ``default`` (the enclosing default's value) so that a partial
    mapping keeps the other defaults, e.g. ``{"kp": {"enabled": true}}`` keeps Table 1's Kp range."""
    if isinstance(data, cls):
        return data
    if not isinstance(data, dict):
        raise ConfigError(f"{path or cls.__name__}: expected a mapping for {cls.__name__}, got {type(data).__name__}")
    base = default if default is not None else cls()
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"'{path}'" if path else cls.__name__
        raise ConfigError(
            f"unknown key(s) {', '.join(repr(f'{path}.{k}' if path else k) for k in unknown)} in {where}; "
            f"valid keys: {', '.join(sorted(fields))}"
        )
    kwargs = {
        name: _coerce(hints[name], value, f"{path}.{name}" if path else name, getattr(base, name))
        for name, value in data.items()
    }
    return dataclasses.replace(base, **kwargs)  # type: ignore[type-var]


def _coerce(tp: Any, value: Any, path: str, default: Any = None) -> Any:
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return _build(tp, value, path, default)
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _coerce(args[0], value, path)
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise ConfigError(f"{path}: expected a list of {len(args)} numbers, got {value!r}")
        return tuple(_coerce(a, v, path) for a, v in zip(args, value))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {value!r}")
        return value
    return value


__all__ = [
    "CommandConfig",
    "ConfigError",
    "ControlConfig",
    "EnvConfig",
    "NoiseConfig",
    "RandomizationConfig",
    "RangeConfig",
    "ResetConfig",
    "RewardConfig",
    "TerminationConfig",
    "TerrainConfig",
]
