"""`python -m mahru_gym.walk` / `mahru-walk`: the nominal gait walking MAHRU-R in MuJoCo.

The paper's pattern -> whole-body CoM-Jacobian IK -> torque feed-forward -> position servos,
open loop (no feedback beyond the servos). Prints the metrics; optionally writes them as JSON,
a headless video and reference-vs-measured ZMP/CoM plots.

Examples:
    python -m mahru_gym.walk --path zigzag --json out/zigzag.json --video out/zigzag.mp4 --plot
    python -m mahru_gym.walk --velocity 0.15 0 0 --duration 6 --velocity 0.05 0.04 0.15 --duration 6
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from mahru_gym.config import load_yaml
from mahru_gym.errors import MahruGymError
from mahru_gym.sim.config import SimConfig, load_sim_config
from mahru_gym.sim.runner import CommandChange, run_walk
from mahru_gym.sim.session import WalkSession
from mahru_gym.walking.build import reference_for_path, reference_for_velocity
from mahru_gym.walking.config import WalkingConfig, load_walking_config
from mahru_gym.walking.paths import PATHS
from mahru_gym.walking.reference import WalkingReference


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mahru-walk", description=__doc__.split("\n\n")[0])
    p.add_argument("--path", choices=sorted(PATHS), help="named walk (default: straight)")
    p.add_argument("--steps", type=int, help="steps for straight/backward/side paths")
    p.add_argument(
        "--velocity",
        nargs=3,
        type=float,
        action="append",
        metavar=("VX", "VY", "YAW_RATE"),
        help="velocity command [m/s, m/s, rad/s]; repeat with --duration for a schedule",
    )
    p.add_argument("--duration", type=float, action="append", help="seconds for each --velocity")
    p.add_argument("--walking-config", type=Path, help="walking YAML (configs/walking.yaml)")
    p.add_argument("--sim-config", type=Path, help="simulation YAML (configs/sim.yaml)")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the metrics as JSON")
    p.add_argument("--video", type=Path, metavar="FILE.mp4", help="record a headless video")
    p.add_argument(
        "--plot",
        nargs="?",
        const=True,
        default=None,
        metavar="PNG",
        help="reference vs measured ZMP/CoM plot (default out/walk_<path>.png)",
    )
    return p


def _reference(args, cfg: WalkingConfig) -> tuple[WalkingReference, list[CommandChange], str]:
    if args.velocity:
        durations = args.duration or []
        if len(durations) != len(args.velocity) or not all(0 < d <= 300 for d in durations):
            raise MahruGymError("--duration: give one duration in (0, 300] s per --velocity")
        ref = reference_for_velocity(tuple(args.velocity[0]), cfg.gait, cfg.limits)
        schedule, t = [], 0.0
        for cmd, dur in zip(args.velocity, durations, strict=True):
            schedule.append(CommandChange(t, tuple(cmd)))
            t += dur
        schedule.append(CommandChange(t, None))
        return ref, schedule, "velocity"
    name = args.path or "straight"
    params = {} if args.steps is None else {"steps": args.steps}
    ref = reference_for_path(name, cfg.gait, cfg.limits, **params)
    return ref, [], name


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        wcfg = (
            load_walking_config(load_yaml(args.walking_config))
            if args.walking_config
            else WalkingConfig()
        )
        scfg = load_sim_config(load_yaml(args.sim_config)) if args.sim_config else SimConfig()
        ref, schedule, name = _reference(args, wcfg)
    except MahruGymError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    session = WalkSession(scfg)
    recorder = None
    if args.video:
        from mahru_gym.sim.video import VideoRecorder

        recorder = VideoRecorder(args.video, session.model)
    t0 = time.perf_counter()
    result = run_walk(session, ref, schedule, recorder)
    wall = time.perf_counter() - t0
    if recorder is not None:
        recorder.close()
    metrics = {"path": name, **result.metrics, "wall_time_s": wall}
    print(json.dumps(metrics, indent=2))
    for c in metrics.get("clipped_commands", []):
        print(
            f"note: command {c['asked']} at t = {c['t']} s clipped to {c['used']} (step limits)",
            file=sys.stderr,
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(metrics, indent=2))
    if args.plot is not None:
        from mahru_gym.plots import plot_pattern

        png = Path(f"out/walk_{name}.png") if args.plot is True else Path(args.plot)
        log = result.log
        arrays = {"t": log["t"], "zmp": log["zmp_ref"], "com": log["com_ref"]}
        measured = {"measured": {"t": log["t"], "zmp": log["zmp"], "com": log["com"]}}
        plot_pattern(
            arrays,
            ref.generator.footholds(),
            png,
            (session.spec.foot_length_m, session.spec.foot_width_m),
            title=f"MAHRU-R in MuJoCo, {name}: reference vs measured (ankle F/T) ZMP and CoM",
            extra=measured,
        )
        print(f"wrote {png}", file=sys.stderr)
    return 1 if metrics["fell"] else 0


if __name__ == "__main__":
    sys.exit(main())
