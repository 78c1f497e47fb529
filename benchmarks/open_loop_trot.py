"""Is the quadruped's forward/backward asymmetry in the robot? An open-loop trot, with the model's fore-aft
asymmetric features switched off one at a time.

    python benchmarks/open_loop_trot.py                 # all variants, about a minute on one core

Every robot trots the diagonal pairs (FL+RR, FR+RL half a period apart) at ``--freq`` Hz: thigh target
q0 + A sin(wt), calf target q0 - L max(0, sin(wt + delta)) (a bent knee lifts the foot). Robot k takes the
phase offset delta = 2 pi k / ``--offsets``, so one run scans every lift timing; the best offsets are the
fastest forward and the fastest backward open-loop gaits of this family. No noise, no reset perturbation, flat
ground, the paper's PD; the score is the world-frame x displacement over the last 3 s of 5 s (m/s), a robot that
terminated scores nothing. Variants:

- ``stock``: the shipped A1.
- ``sym_q0``: the default pose with every thigh at 0.9 rad (legged_gym's A1: 0.8 front, 1.0 rear).
- ``no_link_com_x``: the thighs' and calves' centres of mass moved onto their links' axes (x = 0).
- ``both``: the two together — what is left is the legs' kinematics (knees pointing backwards).

Prints one JSON line per variant: best forward and backward speed with their offsets, and the speed of every
offset. ``--mirrored`` drives the feet along mirror-image paths instead (inverse kinematics), one robot
forwards and one backwards, over a grid of frequencies, strides (0: stepping in place) and lift heights;
``--inertia legged_gym`` gives it legged_gym's A1 trunk and hip inertials (its URDF: trunk CoM 12.7 mm further
forward, 50 % more pitch inertia) instead of the shipped Menagerie figures.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def trot(variant: str, freq: float, amp: float, lift: float, offsets: int, seconds: float = 5.0) -> dict:
    from snnspec.sim.config import EnvConfig
    from snnspec.sim.engine import QuadrupedSim
    from snnspec.sim.robot import DEFAULT_JOINT_POS, LEGS

    cfg = EnvConfig.from_dict({
        "noise": {"enabled": False}, "nthread": 0,
        "reset": {"joint_pos_scale": [1.0, 1.0], "base_lin_vel": 0.0, "base_ang_vel": 0.0},
        "commands": {"lin_vel_x": [0.0, 0.0], "lin_vel_y": [0.0, 0.0], "heading_command": False,
                     "ang_vel_yaw": [0.0, 0.0], "resampling_time_s": 0.0},
    })
    sim = QuadrupedSim(offsets, cfg, seed=0, auto_reset=False)
    q0 = DEFAULT_JOINT_POS.copy()
    if variant in ("sym_q0", "both"):  # the trot is built around q0; the action stays relative to the env's q0
        q0[[1, 4, 7, 10]] = 0.9
    if variant in ("no_link_com_x", "both"):
        m = sim.base_model
        for leg in LEGS:
            for part in ("thigh", "calf"):
                m.body_ipos[m.body(f"{leg}_{part}").id, 0] = 0.0
    sim.reset()
    scale = cfg.control.action_scale
    delta = 2 * np.pi * np.arange(offsets) / offsets
    leg_phase = np.array([0.0, np.pi, np.pi, 0.0])  # FL, FR, RL, RR: diagonal pairs in phase
    steps = int(round(seconds / sim.dt))
    x_at, alive = None, np.ones(offsets, dtype=bool)
    for t in range(steps):
        w = 2 * np.pi * freq * t * sim.dt
        target = np.tile(q0, (offsets, 1))
        for i in range(4):
            ph = w + leg_phase[i]
            target[:, 3 * i + 1] += amp * np.sin(ph)
            target[:, 3 * i + 2] -= lift * np.maximum(0.0, np.sin(ph + delta))
        res = sim.step((target - DEFAULT_JOINT_POS) / scale)
        alive &= ~np.asarray(res.terminated, dtype=bool)
        if t == steps - int(round(3.0 / sim.dt)) - 1:
            x_at = sim.state[:, sim.layout.qpos][:, 0].copy()
    vx = (sim.state[:, sim.layout.qpos][:, 0] - x_at) / 3.0
    vx = np.where(alive, vx, np.nan)
    sim.close()
    if not alive.any():
        return {"variant": variant, "forward": None, "backward": None, "fell": offsets}
    fwd, bwd = int(np.nanargmax(vx)), int(np.nanargmin(vx))
    return {
        "variant": variant, "forward": round(float(vx[fwd]), 3), "forward_offset": round(float(delta[fwd]), 3),
        "backward": round(float(vx[bwd]), 3), "backward_offset": round(float(delta[bwd]), 3),
        "vx_per_offset": [None if np.isnan(v) else round(float(v), 3) for v in vx],
    }


L_LINK = 0.2  # thigh and calf length (m)


def foot_of(thigh: np.ndarray, calf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sagittal foot position (x forward, z up) relative to the thigh joint."""
    x = -L_LINK * (np.sin(thigh) + np.sin(thigh + calf))
    z = -L_LINK * (np.cos(thigh) + np.cos(thigh + calf))
    return x, z


def leg_ik(x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thigh and calf angles that put the foot at (x, z), knee pointing backwards (calf < 0)."""
    d2 = x * x + z * z
    calf = -np.arccos(np.clip(d2 / (2 * L_LINK**2) - 1.0, -1.0, 1.0))
    thigh = np.arctan2(-x, -z) - calf / 2
    return thigh, calf


#: legged_gym's A1 URDF (resources/robots/a1/urdf/a1.urdf) where it differs from the shipped model's inertials
LEGGED_GYM_TRUNK_COM = (0.012731, 0.002186, 0.000515)
LEGGED_GYM_TRUNK_INERTIA = ((0.01683993, 8.3902e-05, 0.000597679), (8.3902e-05, 0.056579028, 2.5134e-05),
                            (0.000597679, 2.5134e-05, 0.064713601))
LEGGED_GYM_HIP_COM = (0.003311, 0.000635, 3.1e-05)  # x negative on the front hips, y negative on the right


def use_legged_gym_inertials(model) -> None:
    """Give a loaded model legged_gym's trunk CoM and full inertia tensor and its hip CoMs."""
    import mujoco

    from snnspec.sim.robot import LEGS

    t = model.body("trunk").id
    model.body_ipos[t] = LEGGED_GYM_TRUNK_COM
    w, v = np.linalg.eigh(np.array(LEGGED_GYM_TRUNK_INERTIA))
    if np.linalg.det(v) < 0:
        v[:, 0] *= -1
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, v.flatten())
    model.body_inertia[t], model.body_iquat[t] = w, quat
    for leg in LEGS:
        x, y, z = LEGGED_GYM_HIP_COM
        model.body_ipos[model.body(f"{leg}_hip").id] = (x if leg[0] == "R" else -x, y if leg[1] == "L" else -y, z)


def mirrored_trot(freq: float, stride: float, height: float, kp: float = 20.0, kd: float = 0.5,
                  seconds: float = 5.0, inertia: str = "shipped") -> dict:
    """Robot 0 trots forwards, robot 1 backwards, with foot paths that are exact fore-aft mirror images
    (a half-ellipse of ``stride`` by ``height`` m around q0's foot position, solved by inverse kinematics)."""
    from snnspec.sim.config import EnvConfig
    from snnspec.sim.engine import QuadrupedSim
    from snnspec.sim.robot import DEFAULT_JOINT_POS

    cfg = EnvConfig.from_dict({
        "noise": {"enabled": False}, "nthread": 0,
        "reset": {"joint_pos_scale": [1.0, 1.0], "base_lin_vel": 0.0, "base_ang_vel": 0.0},
        "commands": {"lin_vel_x": [0.0, 0.0], "lin_vel_y": [0.0, 0.0], "heading_command": False,
                     "ang_vel_yaw": [0.0, 0.0], "resampling_time_s": 0.0},
        "control": {"kp": kp, "kd": kd},
    })
    sim = QuadrupedSim(2, cfg, seed=0, auto_reset=False)
    if inertia == "legged_gym":
        use_legged_gym_inertials(sim.base_model)  # friction 1 robots step the base model itself
    sim.reset()
    q0 = DEFAULT_JOINT_POS
    x0, z0 = foot_of(q0[[1, 4, 7, 10]], q0[[2, 5, 8, 11]])
    direction = np.array([[1.0], [-1.0]])  # robot 0 forwards, robot 1 backwards
    leg_phase = np.array([0.0, np.pi, np.pi, 0.0])
    steps = int(round(seconds / sim.dt))
    x_at, alive = None, np.ones(2, dtype=bool)
    for t in range(steps):
        ph = 2 * np.pi * freq * t * sim.dt + leg_phase  # (4,)
        fx = x0 - direction * (stride / 2) * np.cos(ph)  # lifted (sin > 0): the foot travels along direction
        fz = z0 + height * np.maximum(0.0, np.sin(ph)) + 0 * direction  # (2, 4)
        thigh, calf = leg_ik(fx, fz)
        target = np.tile(q0, (2, 1))
        target[:, [1, 4, 7, 10]] = thigh
        target[:, [2, 5, 8, 11]] = calf
        res = sim.step((target - q0) / cfg.control.action_scale)
        alive &= ~np.asarray(res.terminated, dtype=bool)
        if t == steps - int(round(3.0 / sim.dt)) - 1:
            x_at = sim.state[:, sim.layout.qpos][:, 0].copy()
    vx = (sim.state[:, sim.layout.qpos][:, 0] - x_at) / 3.0
    sim.close()
    return {"kp": kp, "kd": kd, "inertia": inertia, "freq": freq, "stride": stride, "height": height,
            "forward": round(float(vx[0]), 3) if alive[0] else None,
            "backward": round(float(vx[1]), 3) if alive[1] else None}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--freq", type=float, default=2.5)
    ap.add_argument("--amp", type=float, default=0.3, help="thigh amplitude (rad)")
    ap.add_argument("--lift", type=float, default=0.375, help="calf lift (rad)")
    ap.add_argument("--offsets", type=int, default=16)
    ap.add_argument("--variant", action="append", choices=["stock", "sym_q0", "no_link_com_x", "both"])
    ap.add_argument("--mirrored", action="store_true",
                    help="instead: mirror-image foot paths forwards and backwards over a grid of strides "
                         "(stride 0: stepping in place)")
    ap.add_argument("--kp", type=float, default=20.0, help="with --mirrored (the paper: 20)")
    ap.add_argument("--kd", type=float, default=0.5, help="with --mirrored (the paper: 0.5)")
    ap.add_argument("--inertia", choices=["shipped", "legged_gym"], default="shipped",
                    help="with --mirrored: the shipped (Menagerie) inertials or legged_gym's A1 URDF's")
    args = ap.parse_args()
    if args.mirrored:
        for freq in (2.0, 2.5, 3.0):
            for stride in (0.0, 0.06, 0.1, 0.14):
                for height in (0.04, 0.07):
                    print(json.dumps(mirrored_trot(freq, stride, height, args.kp, args.kd, inertia=args.inertia)), flush=True)
        return
    for v in args.variant or ["stock", "sym_q0", "no_link_com_x", "both"]:
        print(json.dumps(trot(v, args.freq, args.amp, args.lift, args.offsets)), flush=True)


if __name__ == "__main__":
    main()
