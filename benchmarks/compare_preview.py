"""The analytical generator (Hong et al. 2009) against Kajita preview control (2003), pointwise.

    python benchmarks/compare_preview.py [--json FILE] [--figure PNG]

(default figure: docs/figures/preview_comparison.png)

Both methods get the same footholds and the same phase timing: preview control tracks the
way-point ZMP reference (piecewise linear through `(t_i, P_i)` from `generator.waypoint_table()`),
the reference the analytical generator interpolates. Every signal is compared on one 5 ms grid
from -1.6 s (the preview lead-in) to 0.5 s after the walk; before t = 0 the analytical pattern and
the preview run without lead-in stand still. Columns:

* ZMP tracking error against the way-point reference, RMS and max of |p - p_ref| [mm];
* excursion outside the real support polygon (soles of `FootstepLimits`, one sole in single
  support, the hull of both in double support): max distance outside [mm] and fraction of samples
  outside [%];
* CoM jerk |c'''|, RMS and peak [m/s^3] (analytic: closed form; preview: its input);
* compute cost per 5 ms tick [us] for CoM and ZMP: analytic = planning (from the footstep list)
  plus `Phase.evaluate` at every tick, preview = `run_preview` (reference window + servo step),
  both divided by their ticks (the JSON also has the analytic cost with `WalkingReference.sample`,
  swing feet included).

Footstep change: walking straight, at the start of the double support before the swing to landing
5 (t = 4.8 s; the swing starts 0.2 s later) that landing is moved 0.05 m outward, or 0.1 m forward.
The analytic generator gets it through `FootstepList.replace_from` (committed landings cannot
change); the reference previewed by preview control changes at the same instant. Reported over the
following 2 s: max ZMP deviation from the new way-point reference, peak jerk and max excursion
outside the new support polygons, each with the same number for the unchanged walk.
"""

from __future__ import annotations

import argparse
import bisect
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from mahru_gym.walking import FootstepLimits, FootstepList, PatternGenerator, named_path
from mahru_gym.walking.preview import preview_gains, run_preview, waypoint_reference
from mahru_gym.walking.reference import WalkingReference
from mahru_gym.walking.support import signed_distance_outside, support_polygon

DT = 0.005  # [s]
TAIL_S = 0.5  # [s]
LIMITS = FootstepLimits()
WALKS = {
    "straight 10": ("straight", {"steps": 10}),
    "square": ("square", {}),
    "zigzag": ("zigzag", {}),
    "side steps": ("side_left", {}),
}
CHANGE_LANDING = 5  # a right foot of the straight walk
CHANGE_WINDOW_S = 2.0


def analytic(name: str, params: dict) -> tuple[PatternGenerator, FootstepList]:
    path = named_path(name, **params)
    src = FootstepList(
        path.start_left, path.start_right, path.footsteps, LIMITS, path.gait.step_width
    )
    return PatternGenerator(path.gait, src), src


def dense(gen: PatternGenerator, times: np.ndarray) -> dict[str, np.ndarray]:
    """Analytic CoM, jerk and ZMP (M, 2) at `times`; at rest before the first and after the last
    phase."""
    out = {k: np.zeros((len(times), 2)) for k in ("com", "jerk", "zmp")}
    first, last = gen.phases[0], gen.phases[-1]
    before, after = times < first.t_start, times >= last.t_end
    out["com"][before] = out["zmp"][before] = first.zmp_coeffs[4]
    rest = last.evaluate(last.duration)
    out["com"][after], out["zmp"][after] = rest[0], rest[4]
    for p in gen.phases:
        sel = (times >= p.t_start) & (times < p.t_end)
        if sel.any():
            c, _, _, cddd, zmp, _ = p.evaluate(times[sel] - p.t_start)
            out["com"][sel], out["jerk"][sel], out["zmp"][sel] = c, cddd, zmp
    return out


def polygons(gen: PatternGenerator, times: np.ndarray) -> list[np.ndarray]:
    """Support polygon at each time (the phase's soles; standing feet before and after)."""
    polys = [
        support_polygon(p.left_from, p.right_from, p.support, LIMITS.foot_length, LIMITS.foot_width)
        for p in gen.phases
    ]
    starts = [p.t_start for p in gen.phases]
    idx = [min(max(bisect.bisect_right(starts, t) - 1, 0), len(polys) - 1) for t in times]
    return [polys[k] for k in idx]


def metrics(times, zmp, jerk, ref, polys) -> dict[str, float]:
    err = np.linalg.norm(zmp - ref, axis=1)
    out = np.array([signed_distance_outside(p, poly) for p, poly in zip(zmp, polys, strict=True)])
    j = np.linalg.norm(jerk, axis=1)
    return {
        "zmp_err_rms_mm": 1e3 * float(np.sqrt((err**2).mean())),
        "zmp_err_max_mm": 1e3 * float(err.max()),
        "outside_max_mm": 1e3 * float(max(out.max(), 0.0)),
        "outside_frac_pct": 100 * float((out > 1e-9).mean()),
        "jerk_rms": float(np.sqrt((j**2).mean())),
        "jerk_peak": float(j.max()),
    }


def analytic_cost(name: str, params: dict) -> tuple[float, float]:
    """Seconds per 5 ms tick to plan the walk and read CoM and ZMP at every tick
    (`Phase.evaluate`), and to plan it and read the full reference (`WalkingReference.sample`,
    swing feet included), from the footstep list on."""
    path = named_path(name, **params)
    costs = []
    for full in (False, True):
        t0 = time.perf_counter()
        src = FootstepList(
            path.start_left, path.start_right, path.footsteps, LIMITS, path.gait.step_width
        )
        gen = PatternGenerator(path.gait, src)
        ref = WalkingReference(gen)
        gen.run_to_end()
        ticks = np.arange(0.0, gen.t_end + TAIL_S, DT)
        if full:
            for t in ticks:
                ref.sample(float(t))
        else:
            phases = gen.phases
            starts = [p.t_start for p in phases]
            for t in ticks[ticks < gen.t_end]:
                ph = phases[bisect.bisect_right(starts, t) - 1]
                ph.evaluate(float(t) - ph.t_start)
        costs.append((time.perf_counter() - t0) / len(ticks))
    return costs[0], costs[1]


def run_preview_on(gains, times: np.ndarray, reference_at, p0: np.ndarray, lead: bool) -> dict:
    """Preview servo on the grid `times` (first entry: start of the lead-in); without lead-in it
    starts at t = 0 and stands at `p0` before."""
    k0 = 0 if lead else int(np.searchsorted(times, -1e-9))
    res = run_preview(gains, lambda k, t: reference_at(k + k0, t), times[-1], p0, t_start=times[k0])
    n = len(times)
    out = {"zmp": np.tile(p0, (n, 1)), "com": np.tile(p0, (n, 1)), "jerk": np.zeros((n, 2))}
    for key, src in (("zmp", "zmp"), ("com", "com"), ("jerk", "com_jerk")):
        out[key][k0:] = res[src][: n - k0]
    return out


def compare_walk(label: str, name: str, params: dict, gains) -> tuple[dict, dict]:
    gen, _ = analytic(name, params)
    gen.run_to_end()
    cost, cost_feet = analytic_cost(name, params)
    tb, wp = gen.waypoint_table()
    lead = gains.n_preview * DT
    times = -lead + DT * np.arange(int(round((gen.t_end + TAIL_S + lead) / DT)) + 1)
    ref = waypoint_reference(times, tb, wp)
    polys = polygons(gen, times)
    ana = dense(gen, times)
    rows = {"analytic": metrics(times, ana["zmp"], ana["jerk"], ref, polys)}
    rows["analytic"]["cost_us_per_tick"] = 1e6 * cost
    rows["analytic"]["cost_us_per_tick_with_feet"] = 1e6 * cost_feet
    runs = {"analytic": ana}
    for method, with_lead in (("preview", True), ("preview, no lead-in", False)):
        t0 = time.perf_counter()
        pv = run_preview_on(
            gains, times, lambda k, t: waypoint_reference(t, tb, wp), wp[0], with_lead
        )
        k0 = 0 if with_lead else int(np.searchsorted(times, -1e-9))
        cost = (time.perf_counter() - t0) / (len(times) - k0)
        rows[method] = metrics(times, pv["zmp"], pv["jerk"], ref, polys)
        rows[method]["cost_us_per_tick"] = 1e6 * cost
        runs[method] = pv
    return rows, {"times": times, "ref": ref, "runs": runs, "gen": gen}


def changed_feet(feet, kind: str):
    """The straight walk's footsteps with landing `CHANGE_LANDING` moved."""
    f = feet[CHANGE_LANDING - 1]
    moved = replace(f, y=f.y - 0.05) if kind == "lateral" else replace(f, x=f.x + 0.1)
    return [*feet[: CHANGE_LANDING - 1], moved, *feet[CHANGE_LANDING:]]


def footstep_change(kind: str, gains) -> tuple[dict, dict]:
    """Move landing 5 at the start of the DSP before its swing; both methods; 2 s window."""
    nominal, _ = analytic("straight", {"steps": 10})
    nominal.run_to_end()
    t_c = nominal.phases[2 * CHANGE_LANDING - 2].t_start  # start of DSP 2m-1
    gen, src = analytic("straight", {"steps": 10})
    while gen.t_end < t_c - 1e-9:
        gen.emit_next()
    new_feet = changed_feet(list(src.footsteps), kind)
    src.replace_from(CHANGE_LANDING, new_feet[CHANGE_LANDING - 1 :])
    gen.run_to_end()
    tb0, wp0 = nominal.waypoint_table()
    tb, wp = gen.waypoint_table()
    lead = gains.n_preview * DT
    times = -lead + DT * np.arange(int(round((gen.t_end + TAIL_S + lead) / DT)) + 1)
    k_c = int(np.searchsorted(times, t_c - 1e-9))
    window = (times >= t_c - 1e-9) & (times <= t_c + CHANGE_WINDOW_S)

    def ref_at(k, t):
        return waypoint_reference(t, tb, wp) if k >= k_c else waypoint_reference(t, tb0, wp0)

    def ref_nominal(k, t):
        return waypoint_reference(t, tb0, wp0)

    out, traces = (
        {},
        {
            "times": times,
            "t_c": t_c,
            "ref_new": waypoint_reference(times, tb, wp),
            "ref_old": waypoint_reference(times, tb0, wp0),
        },
    )
    for method in ("analytic", "preview"):
        res = {}
        for case, g, rfun, tbw in (
            ("change", gen, ref_at, (tb, wp)),
            ("none", nominal, ref_nominal, (tb0, wp0)),
        ):
            sig = (
                dense(g, times)
                if method == "analytic"
                else run_preview_on(gains, times, rfun, wp0[0], True)
            )
            ref = waypoint_reference(times, *tbw)
            polys = polygons(g, times)
            w = np.flatnonzero(window)
            dev = np.linalg.norm(sig["zmp"][w] - ref[w], axis=1)
            outside = [signed_distance_outside(sig["zmp"][k], polys[k]) for k in w]
            res[case] = {
                "dev_max_mm": 1e3 * float(dev.max()),
                "jerk_peak": float(np.linalg.norm(sig["jerk"][w], axis=1).max()),
                "outside_max_mm": 1e3 * max(0.0, float(max(outside))),
            }
            if case == "change":
                traces[method] = sig
        out[method] = res
    return out, traces


def print_tables(walk_rows: dict, change_rows: dict) -> None:
    head = (
        "walk",
        "method",
        "ZMP err RMS mm",
        "ZMP err max mm",
        "outside max mm",
        "outside %",
        "jerk RMS m/s^3",
        "jerk peak m/s^3",
        "us/tick",
    )
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for walk, rows in walk_rows.items():
        for method, m in rows.items():
            print(
                f"| {walk} | {method} | {m['zmp_err_rms_mm']:.1f} | {m['zmp_err_max_mm']:.1f} | "
                f"{m['outside_max_mm']:.1f} | {m['outside_frac_pct']:.1f} | {m['jerk_rms']:.2f} | "
                f"{m['jerk_peak']:.2f} | {m['cost_us_per_tick']:.1f} |"
            )
    print()
    head = (
        "footstep change",
        "method",
        "max dev from new ref mm (no change)",
        "peak jerk m/s^3 (no change)",
        "max outside mm (no change)",
    )
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for kind, rows in change_rows.items():
        for method, r in rows.items():
            c, n = r["change"], r["none"]
            print(
                f"| {kind} | {method} | {c['dev_max_mm']:.1f} ({n['dev_max_mm']:.1f}) | "
                f"{c['jerk_peak']:.2f} ({n['jerk_peak']:.2f}) | "
                f"{c['outside_max_mm']:.1f} ({n['outside_max_mm']:.1f}) |"
            )


def plot(walk: dict, changes: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(17, 8.5))
    t = walk["times"]
    style = {
        "analytic": dict(color="tab:red"),
        "preview": dict(color="tab:blue"),
        "preview, no lead-in": dict(color="tab:green", alpha=0.8),
    }
    for a, ax in enumerate(axes[0, :2]):
        ax.plot(t, walk["ref"][:, a], color="0.5", lw=1, ls=":", label="way-point reference")
        for method in ("analytic", "preview"):
            sig = walk["runs"][method]
            ax.plot(t, sig["zmp"][:, a], lw=1, label=f"ZMP {method}", **style[method])
            ax.plot(t, sig["com"][:, a], lw=1, ls="--", label=f"CoM {method}", **style[method])
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{'xy'[a]} [m]")
        ax.set_title(f"straight walk, 10 steps: {'sagittal' if a == 0 else 'lateral'} ZMP and CoM")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax = axes[0, 2]
    sel = t < 3.0
    ax.plot(t[sel], walk["ref"][sel, 1], color="0.5", lw=1, ls=":", label="way-point reference")
    for method, sig in walk["runs"].items():
        ax.plot(t[sel], sig["zmp"][sel, 1], lw=1, label=f"ZMP {method}", **style[method])
    ax.axhspan(
        -0.09 - LIMITS.foot_width / 2,
        0.09 + LIMITS.foot_width / 2,
        color="0.9",
        zorder=0,
        label="support polygon (lateral extent)",
    )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("y [m]")
    ax.set_title("start-up: preview needs its 1.6 s lead-in")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    for col, (kind, ch) in enumerate(changes.items()):
        tc, t2 = ch["times"], ch["t_c"]
        a = 1 if kind == "lateral" else 0
        sel = (tc > t2 - 1.0) & (tc < t2 + 3.0)
        ax = axes[1, col]
        ax.plot(tc[sel], ch["ref_old"][sel, a], color="0.7", lw=1, ls=":", label="old reference")
        ax.plot(tc[sel], ch["ref_new"][sel, a], color="0.3", lw=1, ls=":", label="new reference")
        for method in ("analytic", "preview"):
            ax.plot(
                tc[sel], ch[method]["zmp"][sel, a], lw=1.2, label=f"ZMP {method}", **style[method]
            )
            ax.plot(
                tc[sel],
                ch[method]["com"][sel, a],
                lw=1,
                ls="--",
                label=f"CoM {method}",
                **style[method],
            )
        ax.axvline(t2, color="k", lw=0.8)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{'xy'[a]} [m]")
        what = "0.05 m outward" if kind == "lateral" else "0.1 m forward"
        ax.set_title(f"landing {CHANGE_LANDING} moved {what} at t = {t2:.1f} s (black line)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax = axes[1, 2]
    for kind, ls in (("lateral", "-"), ("forward", "--")):
        ch = changes[kind]
        tc, t2 = ch["times"], ch["t_c"]
        sel = (tc > t2 - 1.0) & (tc < t2 + 3.0)
        for method in ("analytic", "preview"):
            ax.plot(
                tc[sel],
                np.linalg.norm(ch[method]["jerk"][sel], axis=1),
                lw=1,
                ls=ls,
                label=f"{method}, {kind} change",
                **style[method],
            )
    ax.axvline(changes["lateral"]["t_c"], color="k", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|CoM jerk| [m/s^3]")
    ax.set_title("CoM jerk around the footstep change")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(
        "Analytical generator (Hong et al. 2009) vs preview control (Kajita et al. 2003), "
        "same footholds and timing"
    )
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", type=Path, metavar="FILE", help="also write the numbers as JSON")
    ap.add_argument("--figure", type=Path, default=Path("docs/figures/preview_comparison.png"))
    args = ap.parse_args(argv)
    gains = preview_gains(named_path("straight").gait.com_height, DT)
    walk_rows, first = {}, None
    for label, (name, params) in WALKS.items():
        rows, traces = compare_walk(label, name, params, gains)
        walk_rows[label] = rows
        first = first or traces
    change_rows, change_traces = {}, {}
    for kind in ("lateral", "forward"):
        label = f"landing {CHANGE_LANDING} {'0.05 m out' if kind == 'lateral' else '0.1 m ahead'}"
        change_rows[label], change_traces[kind] = footstep_change(kind, gains)
    print_tables(walk_rows, change_rows)
    plot(first, change_traces, args.figure)
    print(f"\nwrote {args.figure}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps({"walks": walk_rows, "footstep_change": change_rows}, indent=2)
        )
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
