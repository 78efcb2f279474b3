"""ZeroResidual vs the tuned ClassicStabilizer, without (6-D env) and with the foothold residual
(8-D env, capture-point stepping), under pushes and on rough ground (seeded).

(a) Pushes: `MahruWalk-v0` at 0.2 m/s on flat ground, a 0.1 s torso push at 8 evenly spaced gait
    phases (0, 0.125, ..., 0.875) x 4 directions; the largest impulse survived by bisection to
    0.5 N s (`--quick`: 4 phases, 1 N s). Per direction: min over phases, median, full table.
(b) Terrain: 20 s walks at 0.2 m/s over terrain_amplitude_m 0, 0.01, 0.02, 0.03 with `--seeds`
    seeds (default 10); success = no fall.

    .venv/bin/python benchmarks/baseline_disturbances.py [--quick] [--seeds N] [--json FILE]
    (--seeds 0: pushes only)
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from multiprocessing import Pool

import gymnasium as gym

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.scenarios import max_impulse, terrain_walk
from mahru_gym.policies import ClassicStabilizer, StabilizerGains, ZeroResidual
from mahru_gym.walking.cli import positive_int

DIRECTIONS = {"forward": 0.0, "backward": math.pi, "left": math.pi / 2, "right": -math.pi / 2}
#: name -> (policy class, foothold_residual of its env)
POLICIES = {
    "zero residual": (ZeroResidual, False),
    "stabilizer": (ClassicStabilizer, False),
    "stabilizer + foothold": (ClassicStabilizer, True),
}
AMPLITUDES = (0.0, 0.01, 0.02, 0.03)
COMMAND = (0.2, 0.0, 0.0)
_ENVS: dict = {}


def _env(amplitude: float | None, foothold: bool):
    key = (amplitude, foothold)
    if key not in _ENVS:
        if amplitude is None:  # push scenario: flat, long enough for warm-up + settle
            _ENVS[key] = gym.make(
                "MahruWalk-v0", command=COMMAND, episode_s=10.0, foothold_residual=foothold
            )
        else:
            _ENVS[key] = gym.make(
                "MahruWalk-v0",
                command=COMMAND,
                episode_s=20.0,
                terrain_amplitude_m=amplitude,
                foothold_residual=foothold,
            )
    return _ENVS[key]


def _policy(name, env):
    return POLICIES[name][0](env)


def _push_job(args):
    name, direction, phase, hi, tol = args
    env = _env(None, POLICIES[name][1])
    return max_impulse(env, _policy(name, env), DIRECTIONS[direction], phase, hi_ns=hi, tol_ns=tol)


def _terrain_job(args):
    name, amplitude, seed = args
    env = _env(amplitude, POLICIES[name][1])
    return terrain_walk(env, _policy(name, env), seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="4 phases, tol 1 N s")
    ap.add_argument("--seeds", type=int, default=10, help="terrain seeds per amplitude (0: none)")
    ap.add_argument("--hi", type=float, default=40.0, help="bisection upper bound [N s]")
    ap.add_argument("--workers", type=positive_int, default=2)
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    t0 = time.perf_counter()
    phases = [k / 4 for k in range(4)] if args.quick else [k / 8 for k in range(8)]
    tol = 1.0 if args.quick else 0.5
    print(f"stabilizer gains: {StabilizerGains()}")
    print(f"pushes: 0.1 s torso push, walking {COMMAND[0]} m/s, tol {tol} N s, hi {args.hi} N s")
    jobs = [(n, d, p, args.hi, tol) for n in POLICIES for d in DIRECTIONS for p in phases]
    tjobs = [(n, a, s) for n in POLICIES for a in AMPLITUDES for s in range(args.seeds)]
    with Pool(args.workers) as pool:
        pushes = pool.map(_push_job, jobs, chunksize=1)
        t_push = time.perf_counter() - t0
        walks = pool.map(_terrain_job, tjobs, chunksize=1)
    push_tab = {n: {d: {} for d in DIRECTIONS} for n in POLICIES}
    for (n, d, p, _, _), v in zip(jobs, pushes, strict=True):
        push_tab[n][d][p] = v
    print("\n(a) largest impulse survived [N s], per direction: min over phases / median")
    print("| policy | " + " | ".join(DIRECTIONS) + " |\n|---|" + "---|" * len(DIRECTIONS))
    for n in POLICIES:
        cells = [
            f"{min(push_tab[n][d].values()):.1f} / {statistics.median(push_tab[n][d].values()):.1f}"
            for d in DIRECTIONS
        ]
        print(f"| {n} | " + " | ".join(cells) + " |")
    print("\nfull table [N s]")
    print("| policy | direction | " + " | ".join(f"{p:g}" for p in phases) + " |")
    print("|---|---|" + "---|" * len(phases))
    for n in POLICIES:
        for d in DIRECTIONS:
            print(f"| {n} | {d} | " + " | ".join(f"{push_tab[n][d][p]:.1f}" for p in phases) + " |")
    terr = {n: {a: [] for a in AMPLITUDES} for n in POLICIES}
    for (n, a, _), (ok, walked) in zip(tjobs, walks, strict=True):
        terr[n][a].append((ok, walked))
    if args.seeds == 0:
        print("\n(b) terrain: skipped (--seeds 0)")
    else:
        print(f"\n(b) terrain: 20 s walks at {COMMAND[0]} m/s, {args.seeds} seeds, no fall")
        print("| policy | " + " | ".join(f"{a * 1000:g} mm" for a in AMPLITUDES) + " |")
        print("|---|" + "---|" * len(AMPLITUDES))
        for n in POLICIES:
            cells = [f"{sum(ok for ok, _ in terr[n][a])}/{args.seeds}" for a in AMPLITUDES]
            print(f"| {n} | " + " | ".join(cells) + " |")
    wall = time.perf_counter() - t0
    print(f"\nwall time {wall:.0f} s (pushes {t_push:.0f} s, terrain {wall - t_push:.0f} s)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "gains": str(StabilizerGains()),
                    "phases": phases,
                    "tol_ns": tol,
                    "pushes": push_tab,
                    "terrain": {n: {str(a): terr[n][a] for a in AMPLITUDES} for n in POLICIES},
                    "wall_s": wall,
                },
                f,
                indent=1,
            )


if __name__ == "__main__":
    main()
