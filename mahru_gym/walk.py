"""`python -m mahru_gym.walk` / `mahru-walk`: the nominal gait walking MAHRU-R in MuJoCo.

The paper's pattern -> whole-body CoM-Jacobian IK -> torque feed-forward -> position servos,
open loop (no feedback beyond the servos). Prints the metrics; optionally writes them as JSON,
a headless video and reference-vs-measured ZMP/CoM plots.

Examples:
    python -m mahru_gym.walk --path zigzag --json out/zigzag.json --video out/zigzag.mp4 --plot
    python -m mahru_gym.walk --velocity 0.15 0 0 --duration 6 --velocity 0.05 0.04 0.15 --duration 6

Exit status (`EXIT_WALKED`, `EXIT_FELL`, `EXIT_BAD_INPUT`, `EXIT_INTERNAL`): 0 walked, 1 fell or
diverged, 2 bad input (checked before simulating), 3 internal error; see `EPILOG`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from mahru_gym.config import load_yaml
from mahru_gym.errors import ConfigError, MahruGymError, mujoco_gl_message
from mahru_gym.sim.config import MAX_WALK_S, SimConfig, load_sim_config
from mahru_gym.walking.build import reference_for_path, reference_for_velocity
from mahru_gym.walking.cli import check_output_path, one_line, write_output
from mahru_gym.walking.config import WalkingConfig, load_walking_config
from mahru_gym.walking.paths import PATHS

EXIT_WALKED, EXIT_FELL, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3

EPILOG = f"""\
walk length:
  a --velocity schedule (the sum of its --duration) or a path (its planned walk) may last at
  most {MAX_WALK_S:g} s (MAX_WALK_S); the robot then stops and stands for the sim config's tail_s.

outputs:
  --json must end in .json, --video in .mp4 and --plot in .png; missing parent folders are
  created. Every output path is checked before simulating. --video renders offscreen
  (MUJOCO_GL=egl unless MUJOCO_GL is set).

exit status:
  {EXIT_WALKED}  walked: the walk ended standing
  {EXIT_FELL}  fell or diverged (the metrics are still printed and written)
  {EXIT_BAD_INPUT}  bad input: option, config, schedule, infeasible walk, output path (one line on
     stderr naming the field; nothing simulated)
  {EXIT_INTERNAL}  internal error, a bug (one line on stderr, no traceback)
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mahru-walk",
        description=__doc__.split("\n\n")[0],
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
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
    p.add_argument(
        "--duration",
        type=float,
        action="append",
        help=f"seconds for each --velocity, in (0, {MAX_WALK_S:g}], {MAX_WALK_S:g} s in all",
    )
    p.add_argument("--walking-config", type=Path, help="walking YAML (configs/walking.yaml)")
    p.add_argument("--sim-config", type=Path, help="simulation YAML (configs/sim.yaml)")
    p.add_argument("--json", type=Path, metavar="FILE.json", help="write the metrics as JSON")
    p.add_argument("--video", type=Path, metavar="FILE.mp4", help="record a headless video")
    p.add_argument(
        "--plot",
        nargs="?",
        const=True,
        default=None,
        metavar="PNG",
        help="reference vs measured ZMP/CoM plot, must end in .png (default out/walk_<path>.png)",
    )
    return p


def _schedule(args) -> list[tuple[tuple[float, float, float], float]]:
    """The `(command, duration)` pairs of the options, every one checked (`ConfigError`)."""
    velocities, durations = args.velocity or [], args.duration or []
    if velocities and (args.path or args.steps is not None):
        raise ConfigError(
            f"{'--path' if args.path else '--steps'}: a named walk, not with --velocity (give one "
            "or the other)"
        )
    if not velocities:
        if durations:
            raise ConfigError("--duration: only with --velocity (one duration per --velocity)")
        return []
    if len(durations) != len(velocities):
        raise ConfigError(
            f"--duration: give one duration per --velocity (got {len(durations)} for "
            f"{len(velocities)})"
        )
    for i, (cmd, dur) in enumerate(zip(velocities, durations, strict=True), start=1):
        if not all(math.isfinite(c) for c in cmd):
            raise ConfigError(
                f"--velocity #{i} = {' '.join(f'{c:g}' for c in cmd)}: expected 3 finite numbers "
                "VX VY YAW_RATE [m/s, m/s, rad/s]"
            )
        if not (math.isfinite(dur) and 0 < dur <= MAX_WALK_S):
            raise ConfigError(
                f"--duration #{i} = {dur:g} s is out of range; allowed (0, {MAX_WALK_S:g}] s"
            )
    total = math.fsum(durations)
    if total > MAX_WALK_S:
        raise ConfigError(
            f"--duration: the schedule lasts {total:g} s in all; allowed at most {MAX_WALK_S:g} s "
            "(the sum of --duration)"
        )
    return [(tuple(cmd), dur) for cmd, dur in zip(velocities, durations, strict=True)]


def _outputs(args, name: str) -> tuple[Path | None, Path | None, Path | None]:
    """`--json`, `--video` and `--plot` paths, each checked (`OutputError`), or None."""
    png = None
    if args.plot is not None:
        png = Path(f"out/walk_{name}.png") if args.plot is True else Path(args.plot)
    for path, suffix, option in (
        (args.json, ".json", "--json"),
        (args.video, ".mp4", "--video"),
        (png, ".png", "--plot"),
    ):
        if path is not None:
            check_output_path(path, suffix, option)
    return args.json, args.video, png


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (`EXIT_WALKED`, `EXIT_FELL`, `EXIT_BAD_INPUT`,
    `EXIT_INTERNAL`)."""
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except MahruGymError as exc:
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - a bug: one line, not a traceback
        gl = mujoco_gl_message(exc)  # MuJoCo's import refused the user's MUJOCO_GL
        if gl is not None:
            print(gl, file=sys.stderr)
            return EXIT_BAD_INPUT
        print(f"internal error ({type(exc).__name__}): {one_line(exc)}", file=sys.stderr)
        return EXIT_INTERNAL


def _run(args) -> int:
    wcfg = (
        load_walking_config(load_yaml(args.walking_config))
        if args.walking_config
        else WalkingConfig()
    )
    scfg = load_sim_config(load_yaml(args.sim_config)) if args.sim_config else SimConfig()
    pairs = _schedule(args)
    name = "velocity" if pairs else (args.path or "straight")
    json_path, video_path, png = _outputs(args, name)
    if video_path is not None:
        # MuJoCo reads MUJOCO_GL once, when it is first imported (just below): headless EGL
        os.environ.setdefault("MUJOCO_GL", "egl")
    from mahru_gym.sim.runner import CommandChange, check_sole_limits, check_walk, run_walk
    from mahru_gym.sim.session import WalkSession
    from mahru_gym.sim.video import open_video

    schedule: list[CommandChange] = []
    if pairs:
        ref = reference_for_velocity(pairs[0][0], wcfg.gait, wcfg.limits)
        t = 0.0
        for cmd, dur in pairs:
            schedule.append(CommandChange(t, cmd))
            t += dur
        schedule.append(CommandChange(min(t, MAX_WALK_S), None))
    else:
        params = {} if args.steps is None else {"steps": args.steps}
        ref = reference_for_path(name, wcfg.gait, wcfg.limits, **params)
    check_walk(ref, schedule)

    session = WalkSession(scfg)
    check_sole_limits(wcfg.limits, session.spec)  # the planner's soles are the model's
    recorder = None if video_path is None else open_video(video_path, session.model)
    t0 = time.perf_counter()
    try:
        result = run_walk(session, ref, schedule, recorder)
        if session.end is None:
            raise RuntimeError(f"the walk did not end ({result.metrics['end_reason']})")
    except BaseException:
        if recorder is not None:  # no partial video
            recorder.close()
            video_path.unlink(missing_ok=True)
        raise
    wall = time.perf_counter() - t0
    if recorder is not None:
        write_output("--video", video_path, lambda _: recorder.close())
    metrics = {"path": name, **result.metrics, "wall_time_s": wall}
    print(json.dumps(metrics, indent=2))
    for c in metrics.get("clipped_commands", []):
        print(
            f"note: command {c['asked']} at t = {c['t']} s clipped to {c['used']} (step limits)",
            file=sys.stderr,
        )
    print_zmp_outside_note(ref, wcfg.limits)
    if json_path is not None:
        write_output("--json", json_path, lambda p: p.write_text(json.dumps(metrics, indent=2)))
    if png is not None:
        from mahru_gym.plots import plot_pattern

        log = result.log
        arrays = {"t": log["t"], "zmp": log["zmp_ref"], "com": log["com_ref"]}
        measured = {"measured": {"t": log["t"], "zmp": log["zmp"], "com": log["com"]}}
        write_output(
            "--plot",
            png,
            lambda p: plot_pattern(
                arrays,
                ref.generator.footholds(),
                p,
                (session.spec.foot_length_m, session.spec.foot_width_m),
                title=f"MAHRU-R in MuJoCo, {name}: reference vs measured (ankle F/T) ZMP and CoM",
                extra=measured,
            ),
        )
        print(f"wrote {png}", file=sys.stderr)
    return EXIT_FELL if metrics["fell"] else EXIT_WALKED


def print_zmp_outside_note(ref, limits) -> None:
    """The walking CLI's note (`python -m mahru_gym.walking`) where the planned ZMP leaves the
    planned soles (`walking.support.zmp_outside_note`): the plan's emitted phases (the whole
    walk, or up to a fall) sampled every 5 ms."""
    import numpy as np

    from mahru_gym.walking.support import zmp_outside_note

    gen = ref.generator
    if gen.t_end <= gen.t_start:  # nothing planned (a walk that ended before its first phase)
        return
    # before the last emitted phase's end: a sample at it would plan the next phase (a walk
    # that fell would show a landing it never planned)
    times = np.arange(gen.t_start, gen.t_end - 1e-9, 0.005)
    arrays = ref.sample_arrays(times)
    note = zmp_outside_note(arrays, limits.foot_length, limits.foot_width)
    if note:
        print(note, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
