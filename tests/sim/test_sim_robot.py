"""The A1 model: figures from FACTS.md and the PD law inside the physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from snnspec.sim.robot import (
    DEFAULT_JOINT_POS,
    JOINT_NAMES,
    TORQUE_LIMIT,
    asset_path,
    layout_of,
    load_model,
)


def test_model_figures() -> None:
    m = load_model()
    assert m.nu == 36 and m.nq == 19 and m.nv == 18
    assert m.body("trunk").subtreemass[0] == pytest.approx(12.453, abs=1e-6)
    assert m.body("trunk").mass[0] == pytest.approx(4.713)
    assert m.body("FL_thigh").mass[0] == pytest.approx(1.013)
    assert m.body("RR_calf").mass[0] == pytest.approx(0.226)
    assert m.opt.timestep == pytest.approx(0.005)
    assert m.joint("FR_hip_joint").range == pytest.approx([-0.802851, 0.802851])
    assert m.joint("RL_thigh_joint").range == pytest.approx([-1.0472, 4.18879])
    assert m.joint("FL_calf_joint").range == pytest.approx([-2.69653, -0.916298])
    assert np.all(m.jnt_actfrcrange[1:] == [-TORQUE_LIMIT, TORQUE_LIMIT])
    assert [m.joint(i + 1).name for i in range(12)] == list(JOINT_NAMES)
    assert asset_path().endswith("assets/a1.xml")


@pytest.mark.parametrize("g,kp,kd", [(1.0, 20.0, 0.5), (1.2, 37.5, 0.25), (0.8, 12.5, 0.75)])
def test_pd_torque_is_clipped_product(g: float, kp: float, kd: float) -> None:
    """tau = clip(g * (Kp (q* - q) - Kd qdot), +-33.5) as computed by MuJoCo from the control vector."""
    m = load_model()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    lay = layout_of(m)
    exercised = False
    for _ in range(10):
        d.qvel[6:] = rng.uniform(-40, 40, 12)
        q_target = DEFAULT_JOINT_POS + rng.uniform(-1.5, 1.5, 12)
        d.ctrl[:12] = g * kp * q_target
        d.ctrl[12:24] = g * kp
        d.ctrl[24:] = g * kd
        mujoco.mj_forward(m, d)
        raw = g * (kp * (q_target - d.qpos[7:]) - kd * d.qvel[6:])
        expect = np.clip(raw, -TORQUE_LIMIT, TORQUE_LIMIT)
        np.testing.assert_allclose(d.qfrc_actuator[6:], expect, atol=1e-9)
        np.testing.assert_allclose(d.sensordata[lay.torque], expect, atol=1e-9)
        exercised |= bool(np.any(np.abs(raw) > TORQUE_LIMIT))
    assert exercised  # the clip was exercised


def test_clip_applies_after_motor_gain() -> None:
    """A torque under the limit before the gain but over it after must be clipped to the limit."""
    m = load_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    g, kp = 1.2, 20.0
    q_target = d.qpos[7:].copy()
    q_target[0] += 30.0 / kp  # Kp (q* - q) = 30 < 33.5, g * 30 = 36 > 33.5
    d.ctrl[:12], d.ctrl[12:24], d.ctrl[24:] = g * kp * q_target, g * kp, 0.0
    mujoco.mj_forward(m, d)
    assert d.qfrc_actuator[6] == pytest.approx(TORQUE_LIMIT)
