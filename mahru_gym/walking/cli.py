"""`python -m mahru_gym.walking` / `mahru-pattern`: plan a walk, write the sampled reference to
an `.npz`, optionally plot it like the paper's figures.

Examples:
    python -m mahru_gym.walking --path square --plot
    python -m mahru_gym.walking --velocity 0.15 0.0 0.1 --duration 8 --out out/vel.npz
    python -m mahru_gym.walking --json steps.json --dt 0.002 --method preview
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from mahru_gym.config import load_yaml
from mahru_gym.errors import MahruGymError
from mahru_gym.walking.build import reference_for_path, reference_from_footsteps
from mahru_gym.walking.config import WalkingConfig, load_walking_config
from mahru_gym.walking.footstep_file import load_footstep_file
from mahru_gym.walking.generator import PatternGenerator
from mahru_gym.walking.paths import PATHS, start_pose
from mahru_gym.walking.planner import VelocityFootstepPlanner
from mahru_gym.walking.preview import preview_gains, run_preview, waypoint_reference
from mahru_gym.walking.reference import WalkingReference


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mahru-pattern", description=__doc__.split("\n\n")[0])
    src = p.add_mutually_exclusive_group()
    src.add_argument("--path", choices=sorted(PATHS), help="named walk (default: straight)")
    src.add_argument(
        "--velocity",
        nargs=3,
        type=float,
        metavar=("VX", "VY", "YAW_RATE"),
        help="velocity command [m/s, m/s, rad/s] (needs --duration)",
    )
    src.add_argument("--json", type=Path, metavar="FILE", help="JSON footstep file")
    p.add_argument("--duration", type=float, help="seconds of walking for --velocity")
    p.add_argument("--steps", type=int, help="number of steps for straight/backward/side paths")
    p.add_argument(
        "--config", type=Path, help="walking YAML (gait + limits), e.g. configs/walking.yaml"
    )
    p.add_argument(
        "--method",
        choices=("analytic", "preview"),
        default="analytic",
        help="analytic: the paper's generator; preview: Kajita 2003 baseline",
    )
    p.add_argument("--dt", type=float, default=0.005, help="sample step [s] (default 0.005)")
    p.add_argument("--out", type=Path, default=Path("out/pattern.npz"), help="output .npz")
    p.add_argument(
        "--plot",
        nargs="?",
        const=True,
        default=None,
        metavar="PNG",
        help="also write paper-style plots (default name: OUT with .png)",
    )
    return p


def _plan(args, cfg: WalkingConfig) -> tuple[WalkingReference, str]:
    if args.velocity is not None:
        if args.duration is None or not 0 < args.duration <= 600:
            raise MahruGymError("--duration: required with --velocity, in (0, 600] s")
        left, right = start_pose(cfg.gait)
        planner = VelocityFootstepPlanner(cfg.gait, cfg.limits, left, right, tuple(args.velocity))
        if planner.clipped:
            print(f"note: command clipped to {planner.command}", file=sys.stderr)
        gen = PatternGenerator(cfg.gait, planner)
        gen.extend_to(args.duration)
        planner.request_stop()
        gen.run_to_end()
        return WalkingReference(gen), f"velocity {tuple(args.velocity)} for {args.duration} s"
    if args.json is not None:
        ff = load_footstep_file(args.json, cfg.gait)
        ref = reference_from_footsteps(
            ff.gait, ff.start_left, ff.start_right, ff.footsteps, cfg.limits
        )
        return ref, f"footsteps from {args.json}"
    name = args.path or "straight"
    params = {} if args.steps is None else {"steps": args.steps}
    ref = reference_for_path(name, cfg.gait, cfg.limits, **params)
    return ref, f"path {name}"


def sample_reference(
    ref: WalkingReference, dt: float, tail_s: float = 0.5
) -> dict[str, np.ndarray]:
    """Sample the whole walk (plus `tail_s` of rest) every `dt` seconds."""
    gen = ref.generator
    gen.run_to_end()
    times = np.arange(gen.t_start, gen.t_end + tail_s + 1e-12, dt)
    arrays = ref.sample_arrays(times)
    arrays["boundary_times"], arrays["waypoints"] = gen.waypoint_table()
    return arrays


def apply_preview(arrays: dict[str, np.ndarray], com_height: float, dt: float) -> None:
    """Replace CoM and ZMP by the Kajita preview-control pattern on the same way-points."""
    tb, wp = arrays["boundary_times"], arrays["waypoints"]
    gains = preview_gains(com_height, dt)
    lead = gains.n_preview * dt  # start one preview horizon early: no start-up transient
    out = run_preview(
        gains,
        lambda k, t: waypoint_reference(t, tb, wp),
        arrays["t"][-1],
        wp[0],
        t_start=arrays["t"][0] - lead,
    )
    k0 = len(out["t"]) - len(arrays["t"])
    z = np.full((len(arrays["t"]), 1), com_height)
    arrays["com"] = np.hstack([out["com"][k0:], z])
    arrays["com_vel"] = np.hstack([out["com_vel"][k0:], 0 * z])
    arrays["com_acc"] = np.hstack([out["com_acc"][k0:], 0 * z])
    arrays["zmp"] = out["zmp"][k0:]


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if not 1e-4 <= args.dt <= 0.05:
            raise MahruGymError(
                f"--dt = {args.dt} is out of range; allowed [0.0001, 0.05] s (>= 20 Hz)"
            )
        cfg = load_walking_config(load_yaml(args.config)) if args.config else WalkingConfig()
        t0 = time.perf_counter()
        ref, what = _plan(args, cfg)
        ref.generator.run_to_end()
        t_plan = time.perf_counter() - t0
        arrays = sample_reference(ref, args.dt)
        if args.method == "preview":
            apply_preview(arrays, ref.gait.com_height, args.dt)
    except MahruGymError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(args.out, **arrays)
    gen = ref.generator
    n_steps = len(gen.footholds()) - 2
    print(
        f"{what}: {n_steps} footsteps, {gen.n_phases} phases, {gen.t_end:.2f} s walk, "
        f"planned in {t_plan * 1e3:.1f} ms ({args.method}); wrote {args.out}"
    )
    if args.plot is not None:
        from mahru_gym.plots import plot_pattern

        png = args.out.with_suffix(".png") if args.plot is True else Path(args.plot)
        lim = cfg.limits
        plot_pattern(
            arrays,
            gen.footholds(),
            png,
            (lim.foot_length, lim.foot_width),
            title=f"{what} ({args.method})",
        )
        print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
