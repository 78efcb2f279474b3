"""Cost of one control tick of the walking loop, by part, measured in one run.

    python benchmarks/bench_control_tick.py [--ticks 1500] [--json FILE]

Parts: reference sample (`WalkingReference.sample`), whole-body IK (`WholeBodyIK.solve`, incl.
building its targets), torque feed-forward (RNEA + contact split), and MuJoCo stepping (the
substeps of the tick). Reported as medians in microseconds over a 20-step forward walk, for
100 Hz control / 500 Hz physics (the issue's reference point) and the default 200 Hz / 1 kHz.
Target: (IK + reference) <= 30 % of the physics time at 100 Hz / 500 Hz.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import mujoco
import numpy as np

from mahru_gym.control.feedforward import left_load_fraction
from mahru_gym.control.walker import ik_targets
from mahru_gym.sim.config import SimConfig
from mahru_gym.sim.session import WalkSession
from mahru_gym.walking.build import reference_for_path


def measure(control_hz: float, physics_hz: float, ticks: int) -> dict[str, float]:
    session = WalkSession(SimConfig(control_hz=control_hz, physics_hz=physics_hz))
    ref = reference_for_path("straight", steps=20)
    session.reset(ref)
    ctl = session.controller
    m, d = session.model, session.data
    times = {"reference_us": [], "ik_us": [], "feedforward_us": [], "physics_us": []}
    clock = time.perf_counter_ns
    t = session.t
    for _ in range(ticks):
        t0 = clock()
        s = ref.sample(t)
        t1 = clock()
        res = ctl.ik.solve(ik_targets(s))
        t2 = clock()
        alpha = left_load_fraction(s.zmp, s.left_foot, s.right_foot, int(s.support))
        jac = ctl.ik.task_jacobian
        tau = ctl.ff.torques(res.q, res.v, res.a, alpha, jac[3:9], jac[9:15])
        d.ctrl[:] = res.q[7:] + (ctl.kv * res.v[6:] + tau) / ctl.kp
        t3 = clock()
        for _ in range(session.config.substeps):
            mujoco.mj_step(m, d)
        t4 = clock()
        t += session.dt
        for key, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
            times[key].append(dt / 1e3)
    assert d.qpos[2] > 0.5, "the robot fell during the benchmark"
    out = {k: float(np.median(v)) for k, v in times.items()}
    out["mj_step_us"] = out["physics_us"] / session.config.substeps
    out["ik_plus_reference_share_of_physics"] = (out["ik_us"] + out["reference_us"]) / out[
        "physics_us"
    ]
    out["tick_total_us"] = sum(
        out[k] for k in ("reference_us", "ik_us", "feedforward_us", "physics_us")
    )
    out["realtime_factor"] = 1e6 / control_hz / out["tick_total_us"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=1500)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    results = {}
    for ctrl, phys in ((100.0, 500.0), (200.0, 1000.0)):
        results[f"{ctrl:.0f}Hz/{phys:.0f}Hz"] = measure(ctrl, phys, args.ticks)
    keys = (
        "reference_us",
        "ik_us",
        "feedforward_us",
        "physics_us",
        "mj_step_us",
        "ik_plus_reference_share_of_physics",
        "realtime_factor",
    )
    print(f"{'control/physics':>16} " + " ".join(f"{k:>14}" for k in keys))
    for name, r in results.items():
        print(
            f"{name:>16} "
            + " ".join(f"{r[k]:14.3f}" if r[k] < 10 else f"{r[k]:14.1f}" for k in keys)
        )
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
