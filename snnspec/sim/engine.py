"""The batched quadruped simulation in NumPy: N robots, one ``mujoco.rollout`` call per control step.

Each control step: actions -> control vector (per-robot g, Kp, Kd in ctrl, see ``robot.py``) -> one
``Rollout.rollout`` of ``decimation`` physics substeps for all robots on a persistent thread pool (the PD law
runs inside every substep, in C) -> vectorised observations, rewards, terminations over the stacked states
and sensors -> per-robot resets of the finished robots. No Python loops over robots except when building the
model list for robots whose friction changed at a reset.

``QuadrupedEnv`` (env.py) wraps this with torch tensors; ``gym_adapter.py`` with Gymnasium's API.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import mujoco.rollout
import numpy as np

from snnspec.sim import observations as obs_mod
from snnspec.sim.config import EnvConfig
from snnspec.sim.randomization import PRIVILEGED_DIM, ParameterSampler, privileged_vector
from snnspec.sim.rewards import active_terms, compute_rewards, update_feet_air_time
from snnspec.sim.robot import (
    DEFAULT_JOINT_POS,
    LEGS,
    NUM_CTRL,
    NUM_JOINTS,
    STATE_SPEC,
    Layout,
    ModelBank,
    layout_of,
    load_model,
)
from snnspec.sim.terrain import Heightfield, generate_heightfield

OBS_DIM = obs_mod.OBS_DIM
ACTION_DIM = obs_mod.ACTION_DIM
HISTORY_DIM = OBS_DIM + ACTION_DIM

# sensor groups inside CONTACT_GEOMS: trunk, 4 thighs + 4 calves, 4 feet
_TRUNK = 0
_LIMBS = slice(1, 9)
_FEET = slice(9, 13)


@dataclass
class StepResult:
    obs: np.ndarray  # (N, 48) float32, after auto-reset
    priv: np.ndarray  # (N, PRIVILEGED_DIM) float32, after auto-reset
    reward: np.ndarray  # (N,) float32
    terminated: np.ndarray  # (N,) bool
    truncated: np.ndarray  # (N,) bool, time-outs that did not also terminate
    info: dict[str, Any]


def build_heightfield(cfg: EnvConfig, seed: int) -> Heightfield | None:
    t = cfg.terrain
    if t.preset == "flat":
        return None
    v, h = t.scales()
    return generate_heightfield(
        size=t.size, vertical_scale=v, horizontal_scale=h, octaves=t.octaves, lacunarity=t.lacunarity,
        gain=t.gain, amplitude=t.amplitude, frequency=t.frequency, seed=seed if t.seed is None else t.seed,
    )


class QuadrupedSim:
    """N A1 robots, NumPy in and out. See the module docstring for the per-step pipeline."""

    def __init__(
        self, num_envs: int, cfg: EnvConfig | None = None, seed: int = 0, *, auto_reset: bool = True
    ) -> None:
        self.cfg = cfg = cfg if cfg is not None else EnvConfig()
        self.auto_reset = auto_reset
        cfg.validate()
        if num_envs < 1:
            raise ValueError("num_envs must be >= 1")
        self.num_envs = n = int(num_envs)
        self.seed = int(seed)
        self._seed_streams(self.seed)
        c = cfg.control
        self.dt = cfg.policy_dt
        self.decimation = c.decimation
        self.max_episode_steps = cfg.max_episode_steps

        self.heightfield = build_heightfield(cfg, self.seed)
        base = load_model(self.heightfield)
        base.opt.timestep = c.sim_dt
        base.jnt_actfrcrange[1:] = [-c.torque_limit, c.torque_limit]
        self.base_model = base
        self.layout: Layout = layout_of(base)
        self.bank = ModelBank(base, cfg.randomization.friction_resolution)
        self.models: list[mujoco.MjModel] = [base] * n
        self._order: np.ndarray | None = None  # robots grouped by model for the rollout (None: one model)
        self._sorted_models: list[mujoco.MjModel] = self.models
        nthread = max(0, int(cfg.nthread)) if n > 1 else 0
        self._datas = [mujoco.MjData(base) for _ in range(max(1, nthread))]
        self._rollout = mujoco.rollout.Rollout(nthread=nthread)

        lay = self.layout
        d = mujoco.MjData(base)
        mujoco.mj_resetDataKeyframe(base, d, base.key("stand").id)
        self._s0 = np.empty(lay.nstate)
        mujoco.mj_getState(base, d, self._s0, STATE_SPEC)
        self._q0 = DEFAULT_JOINT_POS.copy()
        self._kin = d  # scratch data for the reset's foot kinematics
        self._feet = np.array([base.geom(f"{leg}_foot").id for leg in LEGS])
        self._key_foot_z = float(self._lowest_foot(self._s0[None, lay.qpos])[0])

        self.state = np.tile(self._s0, (n, 1))
        self._ctrl = np.zeros((n, self.decimation, NUM_CTRL))
        self._out_state = np.zeros((n, self.decimation, lay.nstate))
        self._out_sensor = np.zeros((n, self.decimation, lay.nsensor))
        self._warmstart = np.zeros((n, base.nv))

        self.sampler = ParameterSampler(cfg, n, self._rng_params)
        self.params = np.zeros((n, PRIVILEGED_DIM))
        self.priv = np.zeros((n, PRIVILEGED_DIM), dtype=np.float32)
        self.commands = np.zeros((n, 3))
        self.heading_target = np.zeros(n)  # world-frame target heading (heading commands)
        self.command_hold = np.zeros(n, dtype=bool)  # commands set by set_commands, kept until the next reset
        self.param_hold = np.zeros(n, dtype=bool)  # parameters set by set_parameters, kept until the next reset
        self.terminated_once = np.zeros(n, dtype=bool)  # terminated at least once since its last reset
        rs = cfg.commands.resampling_time_s
        self._resample_steps = int(round(rs / self.dt)) if rs > 0 else 0
        ps = cfg.randomization.resampling_time_s
        self._param_resample_steps = int(round(ps / self.dt)) if ps > 0 else 0
        self.actions = np.zeros((n, ACTION_DIM))
        self.last_dof_vel = np.zeros((n, NUM_JOINTS))
        self.air_time = np.zeros((n, len(LEGS)))
        self.last_contact = np.zeros((n, len(LEGS)), dtype=bool)
        self.episode_step = np.zeros(n, dtype=np.int64)
        self.episode_return = np.zeros(n)
        self.history = np.zeros((n, cfg.history_len, HISTORY_DIM), dtype=np.float32)
        self.obs = np.zeros((n, OBS_DIM), dtype=np.float32)
        self._noise = obs_mod.noise_vector(cfg.noise) if cfg.noise.enabled else None
        self.reward_terms = active_terms(cfg.rewards)

    def _seed_streams(self, seed: int) -> None:
        streams = np.random.SeedSequence(seed).spawn(4)
        self._rng_params, self._rng_cmd, self._rng_reset, self._rng_noise = (
            np.random.default_rng(s) for s in streams
        )

    def reseed(self, seed: int) -> None:
        """Restart the random streams (parameters, commands, reset perturbations, noise) from ``seed``.
        The terrain keeps the seed it was built with."""
        self.seed = int(seed)
        self._seed_streams(self.seed)
        self.sampler.rng = self._rng_params

    #: every array that changes while robots run (with the four random streams: the whole simulation state)
    _SNAPSHOT = ("state", "params", "priv", "commands", "heading_target", "command_hold", "param_hold", "terminated_once",
                 "actions", "last_dof_vel", "air_time", "last_contact", "episode_step", "episode_return",
                 "history", "obs")

    def snapshot(self) -> dict[str, Any]:
        """A copy of everything a resumed run needs to continue bit for bit (``restore`` takes it back);
        the terrain and the config are not included: rebuild the sim with the same ones."""
        out: dict[str, Any] = {k: getattr(self, k).copy() for k in self._SNAPSHOT}
        out["rng"] = [g.bit_generator.state for g in (self._rng_params, self._rng_cmd, self._rng_reset, self._rng_noise)]
        return out

    def restore(self, snap: dict[str, Any]) -> None:
        """Take back a ``snapshot`` of a sim with the same number of robots and config."""
        for k in self._SNAPSHOT:
            cur = getattr(self, k)
            if k == "param_hold" and k not in snap:  # a snapshot from before mid-episode resampling existed
                cur[...] = False
                continue
            v = np.asarray(snap[k])
            if v.shape != cur.shape:
                raise ValueError(f"snapshot field '{k}' has shape {v.shape}, this sim {cur.shape}")
            cur[...] = v
        for g, s in zip((self._rng_params, self._rng_cmd, self._rng_reset, self._rng_noise), snap["rng"]):
            g.bit_generator.state = s
        self.models = [self.base_model if f == 1.0 else self.bank.get(f) for f in self.params[:, 3].tolist()]
        self._regroup()

    # ------------------------------------------------------------------ state views
    @property
    def qpos(self) -> np.ndarray:
        return self.state[:, self.layout.qpos]

    @property
    def qvel(self) -> np.ndarray:
        return self.state[:, self.layout.qvel]

    # ------------------------------------------------------------------ reset
    def _lowest_foot(self, qpos: np.ndarray) -> np.ndarray:
        """(k,) world z of the lowest foot sphere's bottom for each row of ``qpos`` (k, nq), on flat ground."""
        m, d = self.base_model, self._kin
        out = np.empty(len(qpos))
        radius = m.geom_size[self._feet, 0]
        for i, q in enumerate(qpos):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            out[i] = np.min(d.geom_xpos[self._feet, 2] - radius)
        return out

    def reset(self) -> tuple[np.ndarray, np.ndarray]:
        """Reset every robot; returns (obs (N, 48), priv (N, PRIVILEGED_DIM))."""
        self.reset_idx(np.arange(self.num_envs))
        return self.obs.copy(), self.priv.copy()

    def reset_idx(self, ids: np.ndarray) -> None:
        """Start a new episode for robots ``ids``: new parameters, command, perturbed standing pose."""
        ids = np.asarray(ids, dtype=np.int64)
        k = len(ids)
        if k == 0:
            return
        cfg, lay = self.cfg, self.layout
        self._draw_parameters(ids)
        self.command_hold[ids] = False
        self.param_hold[ids] = False
        self.terminated_once[ids] = False
        self._resample_commands(ids)

        r, rng = cfg.reset, self._rng_reset
        s = np.tile(self._s0, (k, 1))
        qpos = s[:, lay.qpos]
        qvel = s[:, lay.qvel]
        joints = qpos[:, 7:] * rng.uniform(r.joint_pos_scale[0], r.joint_pos_scale[1], size=(k, NUM_JOINTS))
        qpos[:, 7:] = np.clip(joints, lay.joint_range[:, 0], lay.joint_range[:, 1])
        # scaled joints can reach 10 cm below the keyframe's feet: lift the trunk so that no foot starts deeper
        qpos[:, 2] += np.maximum(0.0, self._key_foot_z - self._lowest_foot(qpos))
        qvel[:, 0:3] = rng.uniform(-r.base_lin_vel, r.base_lin_vel, size=(k, 3))
        qvel[:, 3:6] = rng.uniform(-r.base_ang_vel, r.base_ang_vel, size=(k, 3))
        qvel[:, 6:] = 0.0
        if self.heightfield is not None:
            w = cfg.terrain.spawn_half_width
            xy = rng.uniform(-w, w, size=(k, 2))
            qpos[:, 0:2] = xy
            # lift the standing pose by the highest ground under the trunk's footprint (0.2 m x 0.15 m)
            ground = np.max(
                [self.heightfield.height_at(xy[:, 0] + dx, xy[:, 1] + dy) for dx in (-0.2, 0.2) for dy in (-0.15, 0.15)],
                axis=0,
            )
            qpos[:, 2] += ground + 0.02
        s[:, lay.qpos] = qpos
        s[:, lay.qvel] = qvel
        s[:, 0] = 0.0
        self.state[ids] = s

        self.actions[ids] = 0.0
        self.last_dof_vel[ids] = 0.0
        self.air_time[ids] = 0.0
        self.last_contact[ids] = False
        self.episode_step[ids] = 0
        self.episode_return[ids] = 0.0
        self.history[ids] = 0.0
        self._update_heading_commands(ids)
        self.obs[ids] = self._observe(ids)

    # ------------------------------------------------------------------ commands
    def _resample_commands(self, ids: np.ndarray) -> None:
        """New (vx, vy, yaw rate or target heading) for robots ``ids``; short xy commands zeroed (legged_gym)."""
        cr = self.cfg.commands
        yaw_range = cr.heading if cr.heading_command else cr.ang_vel_yaw
        lo = np.array([cr.lin_vel_x[0], cr.lin_vel_y[0], yaw_range[0]])
        hi = np.array([cr.lin_vel_x[1], cr.lin_vel_y[1], yaw_range[1]])
        c = self._rng_cmd.uniform(lo, hi, size=(len(ids), 3))
        if cr.zero_lin_vel_y_prob > 0:  # no extra draw otherwise: the default command stream is unchanged
            c[:, 1] *= self._rng_cmd.random(len(ids)) >= cr.zero_lin_vel_y_prob
        c[:, :2] *= (np.linalg.norm(c[:, :2], axis=1) >= cr.min_lin_vel)[:, None]
        if cr.heading_command:
            self.heading_target[ids] = c[:, 2]
            c[:, 2] = 0.0  # set from the heading error by _update_heading_commands
        self.commands[ids] = c

    def _update_heading_commands(self, ids: np.ndarray | None = None) -> None:
        """Yaw-rate command = clip(gain * wrap(heading* - heading)) for heading-commanded robots not held."""
        cr = self.cfg.commands
        if not cr.heading_command:
            return
        ids = np.flatnonzero(~self.command_hold) if ids is None else ids[~self.command_hold[ids]]
        if len(ids) == 0:
            return
        heading = obs_mod.heading(self.state[ids][:, self.layout.qpos][:, 3:7])
        err = np.mod(self.heading_target[ids] - heading + np.pi, 2 * np.pi) - np.pi
        self.commands[ids, 2] = np.clip(cr.heading_gain * err, cr.ang_vel_yaw[0], cr.ang_vel_yaw[1])

    def set_commands(self, ids: np.ndarray, commands: np.ndarray) -> None:
        """Set (vx, vy, yaw rate) for robots ``ids`` from now until their next reset (no resampling, no heading
        control for them); the current observation's command fields are updated too."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        c = np.array(commands, dtype=np.float64).reshape(-1, 3)
        c = np.broadcast_to(c, (len(ids), 3))
        self.commands[ids] = c
        self.command_hold[ids] = True
        sl = obs_mod.field_slices()["commands"]
        self.obs[ids, sl] = (c * obs_mod.scale_vector()[sl]).astype(np.float32)

    def set_parameters(self, ids: np.ndarray, params: np.ndarray) -> None:
        """Set exact (motor gain, Kp, Kd, friction) for robots ``ids`` until their next reset (evaluation grids)."""
        ids = np.asarray(ids, dtype=np.int64)
        params = np.array(params, dtype=np.float64).reshape(len(ids), PRIVILEGED_DIM)
        params[:, 3] = self.bank.quantise(params[:, 3])
        self._apply_params(ids, params)
        self.param_hold[ids] = True

    def _draw_parameters(self, ids: np.ndarray) -> None:
        """New parameters for robots ``ids`` from the sampler: at a reset, and mid-episode every
        ``randomization.resampling_time_s``."""
        params = self.sampler.sample(ids)
        if self.cfg.randomization.friction.enabled:
            params[:, 3] = self.bank.quantise(params[:, 3])
        self._apply_params(ids, params)

    def _apply_params(self, ids: np.ndarray, params: np.ndarray) -> None:
        old_friction = self.params[ids, 3]
        self.params[ids] = params
        self.priv[ids] = privileged_vector(params, self.cfg.privileged)
        changed = ids[params[:, 3] != old_friction]
        for i in changed.tolist():
            f = self.params[i, 3]
            self.models[i] = self.base_model if f == 1.0 else self.bank.get(f)
        if len(changed):
            self._regroup()

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> StepResult:
        """Advance every robot by one control step (``decimation`` physics substeps) and auto-reset."""
        cfg, lay = self.cfg, self.layout
        c = cfg.control
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.num_envs, ACTION_DIM), -c.clip_actions, c.clip_actions)
        prev_obs = self.obs

        sensor = self._simulate(a)
        qpos, qvel = self.state[:, lay.qpos], self.state[:, lay.qvel]
        quat = qpos[:, 3:7]
        base_lin_vel = obs_mod.quat_rotate_inverse(quat, qvel[:, 0:3])
        base_ang_vel = qvel[:, 3:6]
        gravity = obs_mod.projected_gravity(quat)
        dof_pos, dof_vel = qpos[:, 7:], qvel[:, 6:]
        torques = sensor[:, lay.torque]
        self.episode_step += 1
        if self._resample_steps:
            due = (self.episode_step % self._resample_steps == 0) & ~self.command_hold
            if due.any():
                self._resample_commands(np.flatnonzero(due))
        self._update_heading_commands()
        force = np.linalg.norm(sensor[:, lay.contact_force], axis=2)  # (N, 13)

        rc = cfg.rewards
        foot_contact = force[:, _FEET] > rc.foot_contact_force
        at_touchdown, first_contact = update_feet_air_time(self.air_time, self.last_contact, foot_contact, self.dt)
        n_coll = np.count_nonzero(force[:, _LIMBS] > rc.collision_contact_force, axis=1)
        total, terms = compute_rewards(
            rc, self.dt, commands=self.commands, base_lin_vel=base_lin_vel, base_ang_vel=base_ang_vel,
            torques=torques, dof_vel=dof_vel, last_dof_vel=self.last_dof_vel, actions=a,
            last_actions=self.actions, n_collisions=n_coll, air_time_at_touchdown=at_touchdown,
            first_contact=first_contact,
        )
        self.episode_return += total

        tc = cfg.termination
        terminated = (force[:, _TRUNK] > tc.trunk_contact_force) | (gravity[:, 2] > tc.flip_gravity_z)
        time_out = self.episode_step >= self.max_episode_steps
        truncated = time_out & ~terminated
        self.terminated_once |= terminated

        hist = self.history
        hist[:, :-1] = hist[:, 1:]
        hist[:, -1, :OBS_DIM] = prev_obs
        hist[:, -1, OBS_DIM:] = a
        self.actions = a
        self.last_dof_vel = dof_vel.copy()
        self.obs = obs_mod.compute_observations(
            base_lin_vel=base_lin_vel, base_ang_vel=base_ang_vel, gravity=gravity, commands=self.commands,
            dof_pos=dof_pos, default_dof_pos=self._q0, dof_vel=dof_vel, actions=a, clip=cfg.obs_clip,
            noise=self._noise, rng=self._rng_noise,
        )

        done = terminated | truncated
        if self._param_resample_steps:  # new parameters from the next step on (the robots about to reset excepted)
            due = (self.episode_step % self._param_resample_steps == 0) & ~self.param_hold & ~done
            if due.any():
                self._draw_parameters(np.flatnonzero(due))
        info: dict[str, Any] = {"reward_terms": terms, "time_outs": truncated.copy()}
        done_ids = np.flatnonzero(done)
        info["done_ids"] = done_ids
        if len(done_ids) and self.auto_reset:
            info["final_obs"] = self.obs.copy()
            info["final_priv"] = self.priv.copy()
            info["episode_return"] = self.episode_return.copy()
            info["episode_length"] = self.episode_step.copy()
            self.reset_idx(done_ids)
        return StepResult(
            obs=self.obs.copy(), priv=self.priv.copy(), reward=total.astype(np.float32),
            terminated=terminated, truncated=truncated, info=info,
        )

    def _simulate(self, a: np.ndarray) -> np.ndarray:
        """One control step of physics for every robot; updates ``state``, returns the last substep's sensors.

        Robots are handed to the rollout grouped by model (``_order``), so consecutive robots on a thread
        share their MjModel in cache; outputs are scattered back to the robots' own rows."""
        c = self.cfg.control
        order = self._order
        params = self.params if order is None else self.params[order]
        if order is not None:
            a = a[order]
        g, kp, kd = params[:, 0:1], params[:, 1:2], params[:, 2:3]
        gkp = g * kp
        ctrl = self._ctrl
        ctrl[:, :, 0:12] = (gkp * (self._q0 + c.action_scale * a))[:, None, :]
        ctrl[:, :, 12:24] = gkp[:, None, :]
        ctrl[:, :, 24:36] = (g * kd)[:, None, :]
        state0 = self.state if order is None else self.state[order]
        models = self.models if order is None else self._sorted_models
        self._rollout.rollout(
            models, self._datas, state0, ctrl, skip_checks=True, nstep=self.decimation,
            initial_warmstart=self._warmstart, state=self._out_state, sensordata=self._out_sensor,
        )
        if order is None:
            self.state[:] = self._out_state[:, -1]
            return self._out_sensor[:, -1]
        self.state[order] = self._out_state[:, -1]
        sensor = np.empty((self.num_envs, self.layout.nsensor))
        sensor[order] = self._out_sensor[:, -1]
        return sensor

    def _regroup(self) -> None:
        """Recompute the model-grouped robot order after models changed (None when all share one model)."""
        ids = np.fromiter((id(m) for m in self.models), dtype=np.int64, count=self.num_envs)
        if np.all(ids == ids[0]):
            self._order = None
            self._sorted_models = self.models
            return
        self._order = np.argsort(ids, kind="stable")
        self._sorted_models = [self.models[i] for i in self._order.tolist()]

    # ------------------------------------------------------------------ observations
    def _observe(self, ids: np.ndarray) -> np.ndarray:
        lay = self.layout
        s = self.state[ids]
        qpos, qvel = s[:, lay.qpos], s[:, lay.qvel]
        quat = qpos[:, 3:7]
        return obs_mod.compute_observations(
            base_lin_vel=obs_mod.quat_rotate_inverse(quat, qvel[:, 0:3]), base_ang_vel=qvel[:, 3:6],
            gravity=obs_mod.projected_gravity(quat), commands=self.commands[ids], dof_pos=qpos[:, 7:],
            default_dof_pos=self._q0, dof_vel=qvel[:, 6:], actions=self.actions[ids], clip=self.cfg.obs_clip,
            noise=self._noise, rng=self._rng_noise,
        )

    def close(self) -> None:
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None  # type: ignore[assignment]
