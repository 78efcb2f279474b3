"""Does a longer step help the nominal gait survive a push? A fixed foothold offset after a push.

The zero residual walks 0.2 m/s on flat ground (the evaluation protocol's push scenario: 4 s
warm-up, a 0.1 s torso push at one gait phase, survival = no fall within 3 s). For `--hold-s`
seconds after the push starts, the foothold residual asks for a fixed landing offset along the
push (0: the nominal gait); everything else stays nominal. Per offset: the largest impulse
survived (bisection to `--tol`), and how the pattern re-plans to the moved landing (the largest
change of the planned CoM velocity along the push, over the 1.5 s after the push, against the
unmoved walk at the same impulse-free instant).

    .venv/bin/python benchmarks/step_shift.py [--phase 0.0] [--direction forward]
        [--offsets 0,0.03,0.06,0.1] [--json FILE]

This is an experiment on what the env's pattern does with a moved landing, not a controller: a
capture-point step needs the landing along the push, and the numbers say whether the rest of
the walk lets such a step help.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.scenarios import phase_crossed
from mahru_gym.evaluation import DIRECTIONS

WARMUP_S, DURATION_S, SETTLE_S = 4.0, 0.1, 3.0


def make_env():
    return gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0), episode_s=12.0, foothold_residual=True)


def trial(env, impulse_ns, direction_rad, phase, offset_m, hold_s, record=False):
    """(survived, planned CoM velocity along the push per step after the push)."""
    u = env.unwrapped
    c, s = math.cos(direction_rad), math.sin(direction_rad)
    # the foothold action is in the stance-sole frame; the walk heads +x (no turning)
    fx, fy = offset_m * c / u.scales.foothold_m, offset_m * s / u.scales.foothold_m
    obs, info = env.reset(seed=0)
    prev, pushed, vel = info["gait_phase"], None, []
    while True:
        a = np.zeros(env.action_space.shape, np.float32)
        if pushed is not None and u.sim_time < pushed + hold_s:
            a[6:8] = (fx, fy)
        obs, _, terminated, truncated, info = env.step(a)
        ph = info["gait_phase"]
        if pushed is None and u.sim_time >= WARMUP_S and phase_crossed(prev, ph, phase):
            f = impulse_ns / DURATION_S
            u.schedule_push((f * c, f * s, 0.0), DURATION_S)
            pushed = u.sim_time
        prev = ph
        if pushed is not None and record and u.sim_time <= pushed + 1.5:
            v = u._tick.reference.com_vel
            vel.append(float(v[0] * c + v[1] * s))
        if terminated:
            return False, vel
        if pushed is not None and u.sim_time >= pushed + DURATION_S + SETTLE_S:
            return True, vel


def max_impulse(env, direction_rad, phase, offset_m, hold_s, tol, hi=40.0):
    lo = 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if trial(env, mid, direction_rad, phase, offset_m, hold_s)[0]:
            lo = mid
        else:
            hi = mid
    return lo


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--phase", type=float, default=0.0)
    ap.add_argument("--direction", choices=sorted(DIRECTIONS), default="forward")
    ap.add_argument("--offsets", default="0,0.03,0.06,0.1", help="landing offsets [m]")
    ap.add_argument("--hold-s", type=float, default=0.8, help="offset held this long [s]")
    ap.add_argument("--tol", type=float, default=0.5, help="bisection tolerance [N s]")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    env = make_env()
    d = DIRECTIONS[args.direction]
    _, v0 = trial(env, 0.0, d, args.phase, 0.0, args.hold_s, record=True)
    rows = []
    print(f"push {args.direction} at gait phase {args.phase}, offset held {args.hold_s} s")
    print("| landing offset [m] | largest impulse [N s] | planned CoM velocity change [m/s] |")
    print("|---|---|---|")
    for off in (float(v) for v in args.offsets.split(",")):
        j = max_impulse(env, d, args.phase, off, args.hold_s, args.tol)
        _, v = trial(env, 0.0, d, args.phase, off, args.hold_s, record=True)
        n = min(len(v), len(v0))
        dv = float(np.max(np.abs(np.subtract(v[:n], v0[:n])))) if n else 0.0
        rows.append({"offset_m": off, "max_impulse_ns": j, "plan_com_vel_change": dv})
        print(f"| {off:.2f} | {j:.1f} | {dv:.3f} |", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps({"args": vars(args) | {"json": str(args.json)}, "rows": rows}, indent=2)
        )


if __name__ == "__main__":
    main()
