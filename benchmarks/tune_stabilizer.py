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
    .venv/bin/python benchmarks/tune_stabilizer.py --policy default [--protocol FILE] [--report]
        # the search in the env `training.evaluate` runs the stabilizer in beside that policy
        # (its env_kwargs under the protocol's push conditions, without its dead band and
        # action filter), on the protocol's phases, trials and bisection; objective: the sum
        # over directions of the weakest phase's impulse; a gain set whose flat walks (the
        # protocol's nominal commands) fall or track the CoM worse than the zero residual
        # (by 10 % and 2 mm) is rejected; about 1 min per gain set on 2 cores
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
from mahru_gym.evaluation import default_protocol_path
from mahru_gym.policies import ClassicStabilizer, StabilizerGains, ZeroResidual
from mahru_gym.walking.cli import positive_int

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
    ap.add_argument("--workers", type=positive_int, default=2)
    ap.add_argument("--no-zero", action="store_true", help="skip the zero residual's table")
    ap.add_argument("--no-holdout", action="store_true", help="skip the held-out phases")
    ap.add_argument("--report", action="store_true", help="no search: evaluate the defaults")
    ap.add_argument("--foothold", action="store_true", help="stabilizer in the 8-D env")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument(
        "--policy",
        help="search in this policy's evaluation env instead (a shipped name or a folder), "
        "on the protocol's phases, trials and bisection",
    )
    ap.add_argument("--protocol", default=default_protocol_path(), help="with --policy")
    ap.add_argument(
        "--passes", type=positive_int, default=2, help="with --policy: coordinate passes"
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="GAIN=VALUE",
        help="with --policy: start from (or, with --report, evaluate) these gains instead of "
        "the defaults (repeatable)",
    )
    args = ap.parse_args()
    if args.policy is not None:
        search_policy_env(args)
        return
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


# -- the search in a policy's evaluation env (--policy) -------------------------------------------
# The default search above runs in `MahruWalk-v0`; `training.evaluate` runs the stabilizer in the
# env of the policy it evaluates (its `env_kwargs` under the protocol's push conditions, without
# the policy's dead band and action filter: `evaluation.controller_env_kwargs`). `--policy NAME`
# searches there, on the protocol's own trials, bisection and phases, so that the baseline each
# ratio is taken against is tuned in the env it is evaluated in.

#: coordinate steps of the policy-env search: (gain, candidate values as functions of the best
#: value so far). Each is tried in turn; an improvement is kept at once.
POLICY_STEPS = (
    ("k_dcm", lambda v: (2.0 * v, 1.5 * v, 0.5 * v)),
    ("k_dcm_y", lambda v: (2.0 * v, 1.5 * v, 0.5 * v)),
    ("k_tilt", lambda v: (0.5 * v, 0.0)),
    ("dcm_filter_hz", lambda v: (2.0 * v, 0.5 * v)),
    ("k_step", lambda v: (0.25, 0.5) if v == 0 else (2.0 * v, 0.5 * v)),
    ("k_step_y", lambda v: (2.0 * v, 0.5 * v)),
)


def policy_env_spec(name: str, protocol_path: str):
    """(env id, the stabilizer's push env kwargs, its flat env kwargs, the protocol) of the
    policy `name` (a shipped name or a policy / run folder) under the protocol's conditions."""
    from mahru_gym.evaluation import (
        controller_env_kwargs,
        flat_env_kwargs,
        load_protocol,
        push_env_kwargs,
    )
    from mahru_gym.policies.loading import policy_folder, read_meta

    meta = read_meta(policy_folder(name))
    p = load_protocol(protocol_path)
    push = controller_env_kwargs("stabilizer", push_env_kwargs(meta["env_kwargs"], p))
    flat = controller_env_kwargs("stabilizer", flat_env_kwargs(meta["env_kwargs"]))
    return meta["env_id"], push, flat, p


def _policy_job(args):
    from mahru_gym.evaluation import _env, protocol_max_impulse  # _env: the evaluation's cache

    env_id, kwargs, p, gains, direction, phase = args
    env = _env(env_id, kwargs)
    return protocol_max_impulse(env, _policy(env, gains), direction, phase, p)


def changed(g: dict) -> str:
    """The gains of `g` that differ from `StabilizerGains`' defaults."""
    d = dataclasses.asdict(StabilizerGains())
    return ", ".join(f"{k}={v:g}" for k, v in g.items() if v != d[k]) or "the defaults"


def policy_table(pool, env_id, kwargs, p, gains):
    """{direction: {phase: impulse}} of one gain set (None: the zero residual) in the policy's
    push env, on every phase and direction of the protocol."""
    jobs = [(env_id, kwargs, p, gains, d, ph) for d in p.push_directions for ph in p.push_phases]
    out = pool.map(_policy_job, jobs, chunksize=1)
    res: dict = {d: {} for d in p.push_directions}
    for (*_, d, ph), v in zip(jobs, out, strict=True):
        res[d][ph] = v
    return res


def policy_score(tab) -> tuple[float, float]:
    """The sum over directions of the weakest phase's impulse (the four numbers every ratio of
    the README is taken on), ties broken by the sum over all cells."""
    return (
        sum(min(row.values()) for row in tab.values()),
        sum(sum(row.values()) for row in tab.values()),
    )


def weakest_row(name, tab) -> str:
    cells = " / ".join(f"{min(row.values()):5.2f}" for row in tab.values())
    return f"| {name} | {cells} | {policy_score(tab)[0]:6.2f} | {policy_score(tab)[1]:7.1f} |"


def _flat_job(args):
    """One flat walk of the protocol's nominal commands: (fell, the mean CoM error [m])."""
    env_id, kwargs, gains, cmd, seconds = args
    env = gym.make(env_id, **{**kwargs, "command": tuple(cmd), "episode_s": seconds})
    pol = _policy(env, gains)
    obs, _ = env.reset(seed=0)
    errs = []
    while True:
        obs, _, term, trunc, info = env.step(pol.predict(obs, deterministic=True)[0])
        errs.append(info["com_error_m"])
        if term or trunc:
            env.close()
            return bool(term), float(sum(errs) / len(errs))


def flat_check(pool, env_id, kwargs, p, gains):
    """[(command name, fell, mean CoM error [m])] over the protocol's nominal commands."""
    jobs = [(env_id, kwargs, gains, c[1:], p.nominal_command_s) for c in p.nominal_commands]
    out = pool.map(_flat_job, jobs, chunksize=1)
    return [(c[0], *r) for c, r in zip(p.nominal_commands, out, strict=True)]


def degrades(check, zero) -> str | None:
    """Why a gain set's flat walks are worse than the zero residual's (a fall, or a mean CoM
    error more than 10 % or 2 mm above it on some command), or None."""
    for (name, fell, err), (_, _, ref) in zip(check, zero, strict=True):
        if fell:
            return f"fell walking {name}"
        if err > max(1.1 * ref, ref + 0.002):
            return f"{name}: mean CoM error {100 * err:.2f} cm (zero residual {100 * ref:.2f})"
    return None


def parse_gain(item: str) -> tuple[str, float]:
    """`GAIN=VALUE` of `--set`: a `StabilizerGains` field and a number."""
    names = [f.name for f in dataclasses.fields(StabilizerGains)]
    key, sep, value = item.partition("=")
    if not sep or key not in names:
        raise SystemExit(f"--set {item}: expected GAIN=VALUE with GAIN one of {', '.join(names)}")
    try:
        return key, float(value)
    except ValueError:
        raise SystemExit(f"--set {item}: {value!r} is not a number") from None


def search_policy_env(args) -> None:
    t0 = time.perf_counter()
    env_id, push_kw, flat_kw, p = policy_env_spec(args.policy, args.protocol)
    print(f"env {env_id}, the stabilizer's push env of {args.policy} under {args.protocol}")
    start = dataclasses.asdict(StabilizerGains(**dict(parse_gain(x) for x in args.set)))
    log = []
    with Pool(args.workers) as pool:
        zero_flat = flat_check(pool, env_id, flat_kw, p, None)
        print("| gains | weakest phase " + " / ".join(p.push_directions) + " [N s] | sum | all |")
        print("|---|---|---|---|")
        zero = None
        if not args.no_zero:
            zero = policy_table(pool, env_id, push_kw, p, None)
            print(weakest_row("zero residual", zero), flush=True)
        best = dict(start)
        best_tab = policy_table(pool, env_id, push_kw, p, best)
        best_s = policy_score(best_tab)
        print(weakest_row(changed(best), best_tab), flush=True)
        log.append({"gains": dict(best), "table": best_tab, "score": best_s})
        for _ in range(0 if args.report else args.passes):
            improved = False
            for key, values in POLICY_STEPS:
                base = best[key]
                if base is None:  # None: equal to the sagittal gain
                    base = best[key.removesuffix("_y")]
                for v in values(base):
                    cand = {**best, key: float(v)}
                    if cand == best:
                        continue
                    why = degrades(flat_check(pool, env_id, flat_kw, p, cand), zero_flat)
                    if why is not None:
                        print(f"| {changed(cand)} | rejected: {why} | | |", flush=True)
                        log.append({"gains": cand, "rejected": why})
                        continue
                    tab = policy_table(pool, env_id, push_kw, p, cand)
                    s = policy_score(tab)
                    log.append({"gains": cand, "table": tab, "score": s})
                    mark = " *" if s > best_s else ""
                    print(weakest_row(changed(cand), tab) + mark, flush=True)
                    if s > best_s:
                        best, best_tab, best_s, improved = cand, tab, s, True
            if not improved:
                break
        best_flat = flat_check(pool, env_id, flat_kw, p, best)
    print(f"\nbest: {changed(best)}")
    print(f"weakest-phase sum {best_s[0]:.2f} N s, all cells {best_s[1]:.1f}")
    print("flat walks (fell, mean CoM error): zero residual / best")
    for (name, f0, e0), (_, f1, e1) in zip(zero_flat, best_flat, strict=True):
        print(f"  {name}: {f0} {100 * e0:.2f} cm / {f1} {100 * e1:.2f} cm")
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "policy": args.policy,
                    "protocol": args.protocol,
                    "env_id": env_id,
                    "push_env_kwargs": push_kw,
                    "best": best,
                    "zero": zero,
                    "search_log": log,
                    "flat": {"zero": zero_flat, "best": best_flat},
                },
                f,
                indent=1,
                default=str,
            )


if __name__ == "__main__":
    main()
