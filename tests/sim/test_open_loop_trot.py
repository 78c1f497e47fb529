"""benchmarks/open_loop_trot.py: legged_gym's inertials are applied exactly; the mirrored trot runs."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def _olt():
    spec = importlib.util.spec_from_file_location("open_loop_trot", ROOT / "benchmarks" / "open_loop_trot.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_legged_gym_inertials_reproduce_its_urdf() -> None:
    import mujoco

    from snnspec.sim.robot import load_model

    olt = _olt()
    m = load_model()
    mass = m.body_mass.sum()
    olt.use_legged_gym_inertials(m)
    t = m.body("trunk").id
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.body_iquat[t])
    rot = rot.reshape(3, 3)
    assert np.allclose(rot @ np.diag(m.body_inertia[t]) @ rot.T, olt.LEGGED_GYM_TRUNK_INERTIA, atol=1e-9)
    assert np.allclose(m.body_ipos[t], olt.LEGGED_GYM_TRUNK_COM)
    assert np.allclose(m.body_ipos[m.body("FL_hip").id], (-0.003311, 0.000635, 3.1e-05))
    assert np.allclose(m.body_ipos[m.body("RR_hip").id], (0.003311, -0.000635, 3.1e-05))
    assert m.body_mass.sum() == mass  # the masses are the same in both models


def test_the_mirrored_trot_scores_both_directions() -> None:
    r = _olt().mirrored_trot(2.5, 0.1, 0.05, seconds=3.5, inertia="legged_gym")
    assert r["inertia"] == "legged_gym" and r["forward"] is not None and r["backward"] is not None
    assert abs(r["forward"]) < 1.5 and abs(r["backward"]) < 1.5
