"""Speed of the walking pattern generator, and of the preview-control baseline on the same walk.

    python benchmarks/bench_pattern.py [--quick] [--json FILE]

Everything is timed through the public path with `time.perf_counter_ns`; the table gives the
median and the 90th percentile over many repetitions. Rows:

* steady replan: one `PatternGenerator.emit_next()` in mid-walk (QP(4), both axes), warm caches,
  footholds from a `FootstepList` (and, for comparison, from a `VelocityFootstepPlanner`, which
  places its footholds lazily inside the call);
* 20-step walk: `named_path("straight", steps=20)` -> `reference_from_footsteps` (footstep
  validation included) -> `generator.run_to_end()`, with warm caches and with cold caches
  (`wls.clear_caches()` before every run: every KKT factorisation is rebuilt);
* the same walk sampled at 200 Hz (`WalkingReference.sample_arrays`), as a controller would read it;
* preview control (Kajita 2003) over the same way-points and timing at 5 ms, with its 1.6 s
  lead-in, with precomputed gains (warm) and including the gains (cold); the ratio to the
  analytic generator;
* per 5 ms tick: `WalkingReference.sample(t)` (emitting phases as needed), `Phase.evaluate`
  (CoM and ZMP only), and one preview tick (reference window + servo step).

This is a report, not a test: the numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import bisect
import json
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mahru_gym.walking import FootstepLimits, FootstepList, PatternGenerator, named_path, wls
from mahru_gym.walking.build import reference_from_footsteps
from mahru_gym.walking.paths import start_pose
from mahru_gym.walking.planner import VelocityFootstepPlanner
from mahru_gym.walking.preview import (
    PreviewController,
    preview_gains,
    run_preview,
    waypoint_reference,
)

DT = 0.005  # control period [s]
TAIL_S = 0.5  # rest after the last phase, sampled by both methods [s]


def stats(ns: list[int], scale: float = 1e-3) -> dict[str, float]:
    """Median, p90 and mean of `ns` [ns] in units of `scale` ns^-1 (default us)."""
    a = np.asarray(ns, dtype=float) * scale
    return {
        "median": float(np.median(a)),
        "p90": float(np.percentile(a, 90)),
        "mean": float(a.mean()),
        "n": len(a),
    }


def time_calls(
    fn: Callable[[], object], reps: int, setup: Callable[[], object] | None = None
) -> list[int]:
    """Durations [ns] of `reps` calls of `fn`; `setup` (untimed) runs before each."""
    out = []
    for _ in range(reps):
        if setup is not None:
            setup()
        t0 = time.perf_counter_ns()
        fn()
        out.append(time.perf_counter_ns() - t0)
    return out


def bench_replan(reps: int) -> dict[str, dict[str, float]]:
    """One steady `emit_next` (QP(4), both axes) in mid-walk, warm caches."""
    p = named_path("straight", steps=reps // 2 + 20)
    gen = PatternGenerator(
        p.gait,
        FootstepList(p.start_left, p.start_right, p.footsteps, FootstepLimits(), p.gait.step_width),
    )
    for _ in range(10):  # start transient and a stride of warm-up
        gen.emit_next()
    fixed = time_calls(gen.emit_next, reps)
    gait, lim = p.gait, FootstepLimits()
    left, right = start_pose(gait)
    planner = VelocityFootstepPlanner(gait, lim, left, right, (0.2, 0.0, 0.1))
    gen = PatternGenerator(gait, planner)
    for _ in range(10):
        gen.emit_next()
    lazy = time_calls(gen.emit_next, reps)
    return {"replan_list": stats(fixed), "replan_velocity": stats(lazy)}


def plan_walk():
    """The 20-step walk through the public path (validation included)."""
    p = named_path("straight", steps=20)
    ref = reference_from_footsteps(p.gait, p.start_left, p.start_right, p.footsteps)
    ref.generator.run_to_end()
    return ref


def preview_walk(gains, tb: np.ndarray, wp: np.ndarray, lead: bool = True) -> dict[str, np.ndarray]:
    """Preview control over the way-points `(tb, wp)`, from `-1.6 s` (lead-in) or from 0."""
    t0 = tb[0] - gains.n_preview * gains.dt if lead else tb[0]
    return run_preview(
        gains, lambda k, t: waypoint_reference(t, tb, wp), tb[-1] + TAIL_S, wp[0], t_start=t0
    )


def bench_walk(reps: int, reps_cold: int, reps_preview: int) -> dict[str, dict[str, float]]:
    out = {}
    plan_walk()
    out["walk_warm"] = stats(time_calls(plan_walk, reps), 1e-6)
    out["walk_cold"] = stats(time_calls(plan_walk, reps_cold, setup=wls.clear_caches), 1e-6)
    ref = plan_walk()
    gen = ref.generator
    times = np.arange(gen.t_start, gen.t_end + TAIL_S + 1e-12, DT)

    def plan_and_sample():
        plan_walk().sample_arrays(times)

    out["walk_sampled"] = stats(time_calls(plan_and_sample, max(3, reps_preview)), 1e-6)
    tb, wp = gen.waypoint_table()
    gains = preview_gains(gen.gait.com_height, DT)
    out["preview_walk"] = stats(time_calls(lambda: preview_walk(gains, tb, wp), reps_preview), 1e-6)
    out["preview_gains"] = stats(
        time_calls(lambda: preview_gains(gen.gait.com_height, DT), 5), 1e-6
    )
    out["walk_ticks"] = {"n": len(times), "preview_ticks": len(preview_walk(gains, tb, wp)["t"])}
    return out


def bench_ticks(reps: int) -> dict[str, dict[str, float]]:
    """Per-tick costs at 200 Hz, ticking through whole walks until `reps` ticks."""
    samples, evals = [], []
    while len(samples) < reps:
        p = named_path("straight", steps=20)
        ref = reference_from_footsteps(p.gait, p.start_left, p.start_right, p.footsteps)
        for t in np.arange(0.0, 22.5, DT):  # phases are emitted lazily, inside some ticks
            t0 = time.perf_counter_ns()
            ref.sample(float(t))
            samples.append(time.perf_counter_ns() - t0)
        phases = ref.phases
        starts = [q.t_start for q in phases]
        for t in np.arange(0.0, phases[-1].t_end, DT):
            ph = phases[bisect.bisect_right(starts, t) - 1]
            t0 = time.perf_counter_ns()
            ph.evaluate(float(t) - ph.t_start)
            evals.append(time.perf_counter_ns() - t0)
    gen = plan_walk().generator
    tb, wp = gen.waypoint_table()
    gains = preview_gains(gen.gait.com_height, DT)
    offsets = DT * np.arange(gains.n_preview + 1)
    window = waypoint_reference(offsets, tb, wp)
    ticks, steps = [], []
    while len(ticks) < reps:
        ctl = PreviewController(gains, wp[0])
        for t in np.arange(-gains.n_preview * DT, tb[-1] + TAIL_S, DT):
            t0 = time.perf_counter_ns()
            ctl.step(waypoint_reference(t + offsets, tb, wp))
            ticks.append(time.perf_counter_ns() - t0)
        ctl = PreviewController(gains, wp[0])
        for _ in range(len(ticks) - len(steps)):
            t0 = time.perf_counter_ns()
            ctl.step(window)
            steps.append(time.perf_counter_ns() - t0)
    return {
        "tick_sample": stats(samples),
        "tick_evaluate": stats(evals),
        "tick_preview": stats(ticks),
        "tick_preview_step_only": stats(steps),
    }


ROWS = [  # key, label, unit, target
    (
        "replan_list",
        "steady replan, one emit_next (QP(4), x and y), FootstepList",
        "us",
        "<= 50 us",
    ),
    ("replan_velocity", "steady replan, VelocityFootstepPlanner (places footholds too)", "us", ""),
    ("walk_warm", "20-step walk: path + validation + run_to_end, warm caches", "ms", "<= 5 ms"),
    ("walk_cold", "20-step walk, cold caches (KKT factorisations rebuilt)", "ms", ""),
    ("walk_sampled", "20-step walk planned + sampled at 200 Hz (sample_arrays)", "ms", ""),
    ("preview_walk", "preview control, same walk at 5 ms, 1.6 s lead-in, gains given", "ms", ""),
    ("preview_gains", "preview gains (Riccati + 320 preview gains)", "ms", ""),
    ("tick_sample", "per tick: WalkingReference.sample(t) (feet, CoM, ZMP)", "us", ""),
    ("tick_evaluate", "per tick: Phase.evaluate(tau) (CoM and ZMP only)", "us", ""),
    ("tick_preview", "per tick: preview (reference window + servo step)", "us", ""),
    ("tick_preview_step_only", "per tick: preview servo step only (window given)", "us", ""),
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    ap.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args(argv)
    q = args.quick
    res = {}
    res.update(bench_replan(300 if q else 3000))
    res.update(bench_walk(20 if q else 300, 5 if q else 50, 2 if q else 10))
    res.update(bench_ticks(2000 if q else 20000))
    print(f"{'benchmark':66s} {'median':>9s} {'p90':>9s}  unit  target")
    for key, label, unit, target in ROWS:
        s = res[key]
        print(f"{label:66s} {s['median']:9.3f} {s['p90']:9.3f}  {unit:4s}  {target}")
    ratio = res["preview_walk"]["median"] / res["walk_warm"]["median"]
    ratio_s = res["preview_walk"]["median"] / res["walk_sampled"]["median"]
    res["ratio_preview_to_analytic"] = ratio
    res["ratio_preview_to_analytic_sampled"] = ratio_s
    n = res["walk_ticks"]
    print(
        f"preview / analytic: {ratio:.1f}x (plan only), {ratio_s:.1f}x (plan + 200 Hz samples); "
        f"{n['n']} analytic samples, {n['preview_ticks']} preview ticks"
    )
    if args.json:
        res["machine"] = {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "platform": platform.platform(),
            "processor": platform.processor(),
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
