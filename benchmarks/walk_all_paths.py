"""Nominal gait in MuJoCo on every path of the walking issue; prints the metrics table.

    python benchmarks/walk_all_paths.py [--json out/walk_all.json] [--native-ik]

`--native-ik`: the IK and feed-forward in compiled code (`mahru_gym.native`, built first).

Open loop (pattern -> IK -> feed-forward -> position servos), flat ground, default configs.
Targets: no fall; CoM RMS error <= 2 cm; final position within 5 cm and heading within 3 deg of
the plan; measured (ankle F/T) ZMP inside the planned support polygon in >= 95 % of samples.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from mahru_gym.errors import OutputError
from mahru_gym.sim.config import SimConfig
from mahru_gym.sim.runner import CommandChange, run_walk
from mahru_gym.sim.session import WalkSession
from mahru_gym.walking.build import reference_for_path, reference_for_velocity
from mahru_gym.walking.cli import check_output_path

CASES = {
    "straight (20 x 0.2 m)": ("straight", {"steps": 20}),
    "backward (10 x 0.15 m)": ("backward", {"steps": 10}),
    "side_left (10 steps)": ("side_left", {"steps": 10}),
    "side_right (10 steps)": ("side_right", {"steps": 10}),
    "turn_left (90 deg)": ("turn_left", {}),
    "turn_right (90 deg)": ("turn_right", {}),
    "square (15 deg/stride)": ("square", {}),
    "zigzag (10 deg/stride)": ("zigzag", {}),
}


def velocity_case():
    ref = reference_for_velocity((0.15, 0.0, 0.0))
    sched = [
        CommandChange(4.0, (0.05, 0.05, 0.2)),
        CommandChange(9.0, (0.2, 0.0, -0.1)),
        CommandChange(14.0, None),
    ]
    return ref, sched


def passes(m) -> bool:
    return (
        not m["fell"]
        and m["com_rms_error_m"] <= 0.02
        and m["final_position_error_m"] <= 0.05
        and m["final_heading_error_rad"] <= math.radians(3)
        and m["zmp_inside_fraction"] >= 0.95
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", type=Path)
    ap.add_argument("--native-ik", action="store_true", help="the compiled IK + feed-forward")
    args = ap.parse_args()
    if args.json is not None:  # before the walks, not after them
        try:
            check_output_path(args.json, ".json", "--json")
        except OutputError as exc:
            ap.error(str(exc))
    session = WalkSession(SimConfig(native_ik=int(args.native_ik)))
    rows = {}
    for label, (name, params) in CASES.items():
        t0 = time.perf_counter()
        res = run_walk(session, reference_for_path(name, **params))
        rows[label] = {**res.metrics, "wall_s": time.perf_counter() - t0}
    ref, sched = velocity_case()
    t0 = time.perf_counter()
    res = run_walk(session, ref, sched)
    rows["velocity change (3 commands)"] = {**res.metrics, "wall_s": time.perf_counter() - t0}
    head = (
        "walk",
        "fell",
        "sim s",
        "CoM RMS cm",
        "final pos cm",
        "heading deg",
        "ZMP in %",
        "torque %",
        "wall s",
        "ok",
    )
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for label, m in rows.items():
        print(
            f"| {label} | {m['fell']} | {m['duration_s']:.1f} | {100 * m['com_rms_error_m']:.2f} | "
            f"{100 * m['final_position_error_m']:.2f} | "
            f"{math.degrees(m['final_heading_error_rad']):.2f} | "
            f"{100 * m['zmp_inside_fraction']:.1f} | {100 * m['peak_torque_ratio']:.0f} | "
            f"{m['wall_s']:.1f} | {'yes' if passes(m) else 'NO'} |"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
