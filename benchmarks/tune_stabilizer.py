"""Coordinate search of the `ClassicStabilizer` gains on the nominal push scenario.

Scenario: `MahruWalk-v0`, command (0.2, 0, 0) m/s on flat ground, a 0.1 s push on the torso
forward / backward / left / right at the search phases (default 0.125 and 0.625), the largest
impulse survived by bisection (tol 1 N s). Objective: the weakest direction's largest impulse
(min over directions of the min over phases), ties broken by the sum over the table. A gain
set that falls unpushed scores 0. The best gains are then reported on held-out phases too and
checked unpushed on the flat `path="straight"` walk (no fall; com_tracking similar to the zero
residual).

    .venv/bin/python benchmarks/tune_stabilizer.py            # search, ~10 min on 2 cores
    .venv/bin/python benchmarks/tune_stabilizer.py --report   # only evaluate the defaults
    .venv/bin/python benchmarks/tune_stabilizer.py --foothold [--report]
        # the stabilizer in the 8-D env (foothold_residual=True: capture-point stepping with
        # k_step, k_step_y); the zero residual stays the 6-D nominal gait
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from multiprocessing import Pool

import gymnasium as gym

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.scenarios import max_impulse
from mahru_gym.policies import ClassicStabilizer, StabilizerGains, ZeroResidual

DIRECTIONS = {"forward": 0.0, "backward": math.pi, "left": math.pi / 2, "right": -math.pi / 2}
SEARCH_PHASES = (0.125, 0.625)
REPORT_PHASES = (0.375, 0.875)
EPISODE_S = 10.0

_ENVS: dict = {}
FOOTHOLD = False  # set by --foothold (inherited by the forked workers)


def _env(foothold: bool = False):
    if foothold not in _ENVS:
        _ENVS[foothold] = gym.make(
            "MahruWalk-v0",
            command=(0.2, 0.0, 0.0),
            episode_s=EPISODE_S,
            foothold_residual=foothold,
        )
    return _ENVS[foothold]


def _policy(env, gains):
    return ZeroResidual(env) if gains is None else ClassicStabilizer(env, StabilizerGains(**gains))


def _job(args):
    gains, direction, phase, hi, tol = args
    env = _env(FOOTHOLD and gains is not None)
    return max_impulse(env, _policy(env, gains), DIRECTIONS[direction], phase, hi_ns=hi, tol_ns=tol)


def table(pool, gains, phases, hi, tol):
    """{direction: {phase: impulse}} for one gain set (None: the zero residual)."""
    jobs = [(gains, d, p, hi, tol) for d in DIRECTIONS for p in phases]
    out = pool.map(_job, jobs, chunksize=1)
    res: dict = {d: {} for d in DIRECTIONS}
    for (_, d, p, _, _), v in zip(jobs, out, strict=True):
        res[d][p] = v
    return res


def score(tab) -> tuple[float, float]:
    weakest = min(min(row.values()) for row in tab.values())
    return weakest, sum(sum(row.values()) for row in tab.values())


def fmt_row(name, tab, phases):
    cells = [f"{tab[d][p]:5.1f}" for d in DIRECTIONS for p in phases]
    return f"| {name} | " + " | ".join(cells) + f" | {score(tab)[0]:5.1f} |"


def header(phases):
    cols = [f"{d[:4]}@{p:g}" for d in DIRECTIONS for p in phases]
    return "| gains | " + " | ".join(cols) + " | weakest |\n|---|" + "---|" * (len(cols) + 1)


def unpushed(gains, seed=0):
    """Flat straight walk: (fell, sum of com_tracking, mean com error proxy, steps); with
    --foothold a 0.2 m/s walk for 20 s, the stabilizer in the 8-D env (a named path has no
    foothold residual), the zero residual in the 6-D one."""
    if FOOTHOLD:
        env = gym.make(
            "MahruWalk-v0",
            command=(0.2, 0.0, 0.0),
            episode_s=20.0,
            foothold_residual=gains is not None,
        )
    else:
        env = gym.make("MahruWalk-v0", path="straight", episode_s=60.0)
    pol = _policy(env, gains)
    obs, _ = env.reset(seed=seed)
    total, n = 0.0, 0
    while True:
        obs, _, term, trunc, info = env.step(pol.predict(obs)[0])
        total += info["reward_terms"]["com_tracking"]
        n += 1
        if term or trunc:
            return bool(term), total, total / n, n


def short(g: dict) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in g.items() if v is not None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--tol", type=float, default=1.0, help="bisection tolerance [N s]")
    ap.add_argument("--hi", type=float, default=30.0, help="bisection upper bound [N s]")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-zero", action="store_true", help="skip the zero residual's table")
    ap.add_argument("--no-holdout", action="store_true", help="skip the held-out phases")
    ap.add_argument("--report", action="store_true", help="no search: evaluate the defaults")
    ap.add_argument("--foothold", action="store_true", help="stabilizer in the 8-D env")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    global FOOTHOLD
    FOOTHOLD = args.foothold
    t0 = time.perf_counter()
    hi, tol = args.hi, args.tol
    defaults = dataclasses.asdict(StabilizerGains())
    log = []
    with Pool(args.workers) as pool:
        print(header(SEARCH_PHASES), flush=True)
        zero = None
        if not args.no_zero:
            zero = table(pool, None, SEARCH_PHASES, hi, tol)
            print(fmt_row("zero residual", zero, SEARCH_PHASES), flush=True)
        best = dict(defaults)
        best_tab = table(pool, best, SEARCH_PHASES, hi, tol)
        best_s = score(best_tab)
        print(fmt_row(short(best), best_tab, SEARCH_PHASES), flush=True)
        log.append({"gains": dict(best), "table": best_tab, "score": best_s})
        if not args.report:
            grid = {
                # pass 1 (from k_dcm -0.1: k_dcm -0.15, k_dcm_y -0.2, k_zmp_pitch +-0.5,
                # k_zmp_roll 0.5) and pass 2 (k_dcm 0, k_tilt 0.5, 1.0) lowered the weakest
                # impulse or the unpushed tracking; pass 3: the other tilt sign (-0.5 kept).
                # Pass 4 (tol 1 N s, hi 30; table in the commit / README): k_tilt_pitch 0 (the
                # pitch tilt term cost 1-2 N s fwd/back), then k_dcm -0.1 with dcm_filter_hz 5
                # (better than zero everywhere; -0.15 at 5 Hz or -0.1 at 2 Hz lose forward),
                # k_com -0.2 (position only: forward -1.8), k_zmp_roll 0.2 (weak lateral -1.9).
                # --foothold: k_step 0.3/0.5/0.75/1/2/3 (both axes), k_step_y 0.3/0.5 with
                # k_step 0/0.25, dead band 0.02 m, latch, outward-only: k_step_y 0.3, k_step 0
                # is the best that keeps forward; stepping adds <= the tolerance.
                "dcm_filter_hz": [2.0],
                "k_dcm": [-0.15],
            }
            if FOOTHOLD:
                grid = {"k_step_y": [0.5], "k_step": [0.25]}
            ref = unpushed(None)[2]
            for key, values in grid.items():
                for v in values:
                    cand = {**best, key: v}
                    fell, _, per_step, _ = unpushed(cand)
                    if fell or per_step < 0.98 * ref:
                        print(
                            f"| {short(cand)} | unpushed: fell={fell}, com_tracking/step "
                            f"{per_step:.3f} (zero {ref:.3f}): rejected |",
                            flush=True,
                        )
                        continue
                    tab = table(pool, cand, SEARCH_PHASES, hi, tol)
                    s = score(tab)
                    log.append({"gains": cand, "table": tab, "score": s})
                    mark = " *" if s > best_s else ""
                    print(fmt_row(short(cand), tab, SEARCH_PHASES) + mark, flush=True)
                    if s > best_s:
                        best, best_tab, best_s = cand, tab, s
                if key == "k_dcm" and best["k_dcm_y"] is None:
                    best = {**best, "k_dcm_y": best["k_dcm"]}
        print(f"\nbest: {short(best)}  weakest {best_s[0]:.1f} N s, sum {best_s[1]:.1f}")
        zero_r = best_r = None
        if not args.no_holdout:  # (benchmarks/baseline_disturbances.py covers all 8 phases)
            print("\nheld-out phases " + ", ".join(f"{p:g}" for p in REPORT_PHASES))
            print(header(REPORT_PHASES))
            zero_r = table(pool, None, REPORT_PHASES, hi, tol)
            best_r = table(pool, best, REPORT_PHASES, hi, tol)
            print(fmt_row("zero residual", zero_r, REPORT_PHASES))
            print(fmt_row(short(best), best_r, REPORT_PHASES))
        checks = pool.map(unpushed, [None, best])
    print("\nunpushed flat straight walk (path='straight')")
    print("| policy | fell | steps | com_tracking sum | per step |\n|---|---|---|---|---|")
    for name, (fell, tot, mean, n) in zip(("zero residual", "stabilizer"), checks, strict=True):
        print(f"| {name} | {fell} | {n} | {tot:.2f} | {mean:.4f} |")
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "best": best,
                    "zero": zero,
                    "search_log": log,
                    "held_out": {"zero": zero_r, "best": best_r},
                    "unpushed": checks,
                },
                f,
                indent=1,
                default=str,
            )


if __name__ == "__main__":
    main()
