"""How much of a policy's action depends on e after a motor-gain step, for an expert that reads e directly and a
plastic student that must carry it through dW (the diagnostic of docs/training.md, "DS").

    python benchmarks/e_share.py --teacher runs/BE3/sma/policy --student runs/DS/distill/policy

Flat ground, a 0.5 m/s command, ``--robots`` robots of ``--seed`` driven by the teacher; the motor gain steps
1.0 -> 0.8 at 10 s. Over the last 5 s it prints three mean squares over robots, steps and joints: the teacher's
action with the true e minus with e of before the step (what knowing e changes in the teacher's action), the
same for the student (a twin run on the same observations with e held, so its dW sees the old e), and teacher
minus student (what the student leaves of the teacher).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--teacher", required=True, help="a policy folder that reads privileged")
    ap.add_argument("--student", required=True, help="a plastic policy folder that reads privileged")
    ap.add_argument("--robots", type=int, default=128)
    ap.add_argument("--seed", type=int, default=777)
    ap.add_argument("--gain", type=float, default=0.8, help="the motor gain after the step")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()

    from snnspec import policy as policy_io
    from snnspec.train.adapt_test import scenario_env

    torch.set_num_threads(args.threads)
    teacher, student = policy_io.load(args.teacher), policy_io.load(args.student)
    R = args.robots
    env, nominal, changed = scenario_env(f"motor_gain=1.0:{args.gain}", R, 20.0, args.seed)
    ids = np.arange(R)
    obs, _ = env.reset()
    env.set_parameters(ids, nominal)
    priv = told = env.privileged
    ts, ss, sb = teacher.init_state(R), student.init_state(R), student.init_state(R)
    out: dict[str, list[float]] = {"teacher: true e minus e held": [], "student: true e minus e held": [],
                                   "teacher minus student": []}
    steps, k0 = int(round(20 / env.dt)), int(round(10 / env.dt))
    try:
        with torch.no_grad():
            for k in range(steps):
                if k == k0:
                    told = priv
                    env.set_parameters(ids, changed)
                    priv = env.privileged
                a_t, ts_next = teacher.act(obs, priv, ts)
                a_s, ss = student.act(obs, priv, ss)
                a_b, sb = student.act(obs, told if k >= k0 else priv, sb)
                if k >= k0 + int(round(5 / env.dt)):
                    a_t0, _ = teacher.act(obs, told, ts)
                    out["teacher: true e minus e held"].append(float((a_t - a_t0).square().mean()))
                    out["student: true e minus e held"].append(float((a_s - a_b).square().mean()))
                    out["teacher minus student"].append(float((a_t - a_s).square().mean()))
                ts = ts_next
                obs, priv, *_ = env.step(a_t)
    finally:
        env.close()
    for k, v in out.items():
        print(f"{k:<32} {np.mean(v):.5f}  (mean square of the action, last 5 s after the gain step)")


if __name__ == "__main__":
    main()
