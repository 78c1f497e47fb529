"""benchmarks/open_loop_trot.py: legged_gym's inertials are applied exactly; the mirrored trot runs."""

from __future__ import annotations

import numpy as np


def test_legged_gym_inertials_reproduce_its_urdf(benchmark_script) -> None:
    import mujoco

    from snnspec.sim.robot import load_model

    olt = benchmark_script("open_loop_trot")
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


def test_the_mirrored_trot_scores_both_directions(benchmark_script) -> None:
    r = benchmark_script("open_loop_trot").mirrored_trot(2.5, 0.1, 0.05, seconds=3.5, inertia="legged_gym")
    assert r["inertia"] == "legged_gym" and r["forward"] is not None and r["backward"] is not None
    assert abs(r["forward"]) < 1.5 and abs(r["backward"]) < 1.5
