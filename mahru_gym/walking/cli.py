"""`python -m mahru_gym.walking` / `mahru-pattern`: plan a walk, write the sampled reference to
an `.npz`, optionally plot it like the paper's figures.

Examples:
    python -m mahru_gym.walking --path square --plot
    python -m mahru_gym.walking --velocity 0.15 0.0 0.1 --duration 8 --out out/vel.npz
    python -m mahru_gym.walking --json steps.json --dt 0.002 --method preview

Exit status (`EXIT_OK`, `EXIT_BAD_INPUT`, `EXIT_INTERNAL`): 0 written; 2 bad input (option,
config, footstep file, infeasible walk, output path or size), one line on stderr; 3 internal error
(a bug), one line on stderr instead of a traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mahru_gym.config import load_yaml
from mahru_gym.errors import MahruGymError, OutputError
from mahru_gym.walking.build import (
    reference_for_path,
    reference_for_velocity,
    reference_from_footsteps,
)
from mahru_gym.walking.config import WalkingConfig, load_walking_config
from mahru_gym.walking.footstep_file import load_footstep_file
from mahru_gym.walking.lipm import GRAVITY
from mahru_gym.walking.paths import PATHS
from mahru_gym.walking.preview import preview_gains, run_preview, waypoint_reference
from mahru_gym.walking.reference import WalkingReference
from mahru_gym.walking.support import zmp_outside_note

EXIT_OK, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 2, 3
MAX_OUTPUT_BYTES = 256 * 2**20
"""Largest sampled reference written [bytes]: samples x values x 8 bytes, estimated before
sampling; a longer walk or a finer --dt is refused (exit 2)."""

EPILOG = f"""\
outputs:
  --out must end in .npz and --plot in .png; missing parent folders are created. The
  sampled reference (samples x values x 8 bytes) may be at most {MAX_OUTPUT_BYTES // 2**20} MiB;
  raise --dt (or plan a shorter walk) above that.

exit status:
  {EXIT_OK}  written
  {EXIT_BAD_INPUT}  bad input: option, config or footstep file, infeasible walk, output path or
     size (one line on stderr naming the field)
  {EXIT_INTERNAL}  internal error, a bug (one line on stderr, no traceback)
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mahru-pattern",
        description=__doc__.split("\n\n")[0],
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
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
    p.add_argument(
        "--out",
        type=Path,
        default=Path("out/pattern.npz"),
        help="output file, must end in .npz (default out/pattern.npz)",
    )
    p.add_argument(
        "--plot",
        nargs="?",
        const=True,
        default=None,
        metavar="PNG",
        help="also write paper-style plots, must end in .png (default name: OUT with .png)",
    )
    return p


def _plan(args: argparse.Namespace, cfg: WalkingConfig) -> tuple[WalkingReference, str]:
    if args.steps is not None and (args.velocity is not None or args.json is not None):
        raise MahruGymError(
            "--steps: only with --path (or the default straight walk); a --velocity walk is "
            "set by --duration, a --json walk by its footsteps"
        )
    if args.velocity is None and args.duration is not None:
        raise MahruGymError("--duration: only with --velocity (the seconds it is walked)")
    if args.velocity is not None:
        if args.duration is None:
            raise MahruGymError("--duration: required with --velocity, in (0, 600] s")
        if not 0 < args.duration <= 600:  # also refuses NaN
            raise MahruGymError(
                f"--duration = {args.duration:g} s is out of range; allowed (0, 600] s"
            )
        ref = reference_for_velocity(tuple(args.velocity), cfg.gait, cfg.limits)
        gen = ref.generator
        planner = gen.source
        if planner.clipped:
            print(f"note: command clipped to {planner.command}", file=sys.stderr)
        command = planner.command  # the walked one (before the stop)
        gen.extend_to(args.duration)
        planner.request_stop()
        gen.run_to_end()
        if planner.clipped_landings:
            print(
                f"note: {planner.clipped_landings} of {len(gen.footholds()) - 2} footsteps "
                "clipped to the step limits (forward, lateral or turn in the stance-foot frame)",
                file=sys.stderr,
            )
        return ref, f"velocity {command} for {args.duration} s"
    if args.json is not None:
        ff = load_footstep_file(args.json, cfg.gait)
        ref = reference_from_footsteps(  # the file's gait checked against the limits too
            ff.gait, ff.start_left, ff.start_right, ff.footsteps, cfg.limits
        )
        heights = [f.z for f in ff.footsteps if f.z != 0.0]
        if heights:
            print(
                f"note: {len(heights)} footstep{'s' * (len(heights) > 1)} at ground heights "
                "other than 0 (z in "
                f"[{min(heights):g}, {max(heights):g}] m): z moves the swing feet only; the CoM "
                f"stays com_height = {ff.gait.com_height} m above z = 0 (the paper's flat ZMP "
                "plane), so a landing more than a few cm up or down is out of the legs' reach",
                file=sys.stderr,
            )
        return ref, f"footsteps from {args.json}"
    name = args.path or "straight"
    params = {} if args.steps is None else {"steps": args.steps}
    ref = reference_for_path(name, cfg.gait, cfg.limits, **params)
    return ref, f"path {name}"


def _nearest_existing(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def positive_int(text: str) -> int:
    """An argparse `type` for a count (steps, repeats, workers): an integer >= 1 (a usage line
    and exit status 2 otherwise, not a ZeroDivisionError or an empty median later)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def float_list(text: str) -> list[float]:
    """An argparse `type` for comma-separated finite numbers ("0,0.5"): a usage line and exit
    status 2 for anything else, not a ValueError traceback after the envs are built."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return values


def folder_arg(text: str) -> Path:
    """An argparse `type` for a folder argument: a path, not an empty string (which `Path`
    reads as ".", the current folder: `--run-dir ''` wrote a run into it)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a folder path, got {text!r}")
    return Path(text)


def check_output_dir(path: Path, option: str) -> None:
    """Refuse an output folder that is a file or cannot be created or written into
    (`OutputError` naming `option`); the missing folders are created when writing."""
    parent = _nearest_existing(path)
    if not parent.is_dir():
        raise OutputError(
            f"{option}: cannot create the folder '{path}': '{parent}' is a file, not a folder"
        )
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{option}: cannot write into '{parent}'")


def check_output_path(path: Path, suffix: str, option: str) -> None:
    """Refuse an output path before anything is computed (`OutputError` naming `option`).

    The name must end in `suffix` and must not be a folder; an existing file must be writable;
    otherwise the nearest existing ancestor must be a folder in which a file can be created
    (tried with a temporary file; the missing parent folders are created when writing).
    """
    if path.suffix != suffix or not path.stem:
        raise OutputError(f"{option}: expected a file name ending in {suffix}, got '{path}'")
    try:
        if path.is_dir():
            raise OutputError(
                f"{option}: '{path}' is a folder; give a file name ending in {suffix}"
            )
        if path.exists():
            if not os.access(path, os.W_OK):
                raise OutputError(f"{option}: '{path}' exists and is not writable")
            return
        parent = _nearest_existing(path.parent)
        if not parent.is_dir():
            raise OutputError(f"{option}: cannot write '{path}': '{parent}' is not a folder")
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise OutputError(f"{option}: cannot write '{path}' ({exc.strerror or exc})") from exc


def write_output(option: str, path: Path, write: Callable[[Path], object]) -> None:
    """Create the missing parent folders of `path`, then `write(path)`; `OutputError` on failure."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write(path)
    except OSError as exc:
        raise OutputError(f"{option}: cannot write '{path}' ({exc.strerror or exc})") from exc


def replace_folder(new: Path, dst: Path, old: Path) -> None:
    """Swap the whole folder `new` in as `dst`: an existing `dst` renamed to `old`, `new`
    renamed to `dst`, then `old` removed; if the second rename fails, `old` goes back to `dst`.
    A kill at any point leaves a whole folder at `dst`, `new` or `old` (never a mix of files).
    Raises OSError (the caller names it)."""
    had = dst.exists()
    if had:
        os.replace(dst, old)
    try:
        os.replace(new, dst)
    except OSError:
        if had:
            os.replace(old, dst)
        raise
    if had:
        shutil.rmtree(old, ignore_errors=True)


def check_output_size(ref: WalkingReference, dt: float, tail_s: float = 0.5) -> int:
    """Estimated size [bytes] of `sample_reference(ref, dt, tail_s)`; `OutputError` above
    `MAX_OUTPUT_BYTES` (computed from the walk's duration, before sampling)."""
    gen = ref.generator
    duration = gen.t_end + tail_s - gen.t_start
    samples = math.floor((duration + 1e-12) / dt) + 1
    probe = ref.sample_arrays(np.array([gen.t_start]))
    values = sum(a[0].size for a in probe.values())
    size = samples * values * 8
    if size > MAX_OUTPUT_BYTES:
        need = duration * values * 8 / MAX_OUTPUT_BYTES
        hint = (
            f"raise --dt to at least {math.ceil(need * 1e5) / 1e5:g} s"
            if need <= 0.05
            else "plan a shorter walk"
        )
        raise OutputError(
            f"--dt = {dt:g} s: the output would be {size / 2**20:.0f} MiB ({samples:,} samples x "
            f"{values} values x 8 bytes), more than the limit of {MAX_OUTPUT_BYTES // 2**20} MiB; "
            f"{hint}"
        )
    return size


def sample_reference(
    ref: WalkingReference, dt: float, tail_s: float = 0.5
) -> dict[str, np.ndarray]:
    """Sample the whole walk (plus `tail_s` of rest) every `dt` seconds, the soles' yaw unwrapped
    over time (a sample's is the landing's, in (-pi, pi], and a swing's runs from its lift-off
    yaw the short way, so a walk turning past +-pi would jump by 2 pi at the touchdown)."""
    gen = ref.generator
    gen.run_to_end()
    times = np.arange(gen.t_start, gen.t_end + tail_s + 1e-12, dt)
    arrays = ref.sample_arrays(times)
    for side in ("left_foot", "right_foot"):  # continuous in the file (module doc of reference)
        arrays[side][:, 3] = np.unwrap(arrays[side][:, 3])
    arrays["boundary_times"], arrays["waypoints"] = gen.waypoint_table()
    return arrays


def apply_preview(
    arrays: dict[str, np.ndarray], com_height: float, dt: float, gravity: float = GRAVITY
) -> None:
    """Replace CoM and ZMP (and their rates) by the Kajita preview-control pattern on the same
    way-points."""
    tb, wp = arrays["boundary_times"], arrays["waypoints"]
    gains = preview_gains(com_height, dt, gravity=gravity)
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
    # the cart-table model's own ZMP rate, zmp' = com' - (z_c / g) jerk (not the analytic one's)
    arrays["zmp_vel"] = out["com_vel"][k0:] - (com_height / gravity) * out["com_jerk"][k0:]


def one_line(exc: BaseException) -> str:
    """The message of `exc` on one line (its type name if it has none)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (`EXIT_OK`, `EXIT_BAD_INPUT`, `EXIT_INTERNAL`)."""
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except MahruGymError as exc:
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - a bug: one line, not a traceback
        print(f"internal error ({type(exc).__name__}): {one_line(exc)}", file=sys.stderr)
        return EXIT_INTERNAL


def _run(args: argparse.Namespace) -> int:
    if not 1e-4 <= args.dt <= 0.05:
        raise MahruGymError(
            f"--dt = {args.dt} is out of range; allowed [0.0001, 0.05] s (>= 20 Hz)"
        )
    check_output_path(args.out, ".npz", "--out")
    png = None
    if args.plot is not None:
        png = args.out.with_suffix(".png") if args.plot is True else Path(args.plot)
        check_output_path(png, ".png", "--plot")
    cfg = load_walking_config(load_yaml(args.config)) if args.config else WalkingConfig()
    t0 = time.perf_counter()
    ref, what = _plan(args, cfg)
    ref.generator.run_to_end()
    t_plan = time.perf_counter() - t0
    check_output_size(ref, args.dt)
    arrays = sample_reference(ref, args.dt)
    if args.method == "preview":
        apply_preview(arrays, ref.gait.com_height, args.dt, ref.gait.gravity)
    lim = cfg.limits
    note = zmp_outside_note(arrays, lim.foot_length, lim.foot_width)
    if note:
        print(note, file=sys.stderr)
    write_output("--out", args.out, lambda path: np.savez(path, **arrays))
    gen = ref.generator
    n_steps = len(gen.footholds()) - 2
    print(
        f"{what}: {n_steps} footsteps, {gen.n_phases} phases, {gen.t_end:.2f} s walk, "
        f"planned in {t_plan * 1e3:.1f} ms ({args.method}); wrote {args.out}"
    )
    if png is not None:
        from mahru_gym.plots import plot_pattern

        write_output(
            "--plot",
            png,
            lambda path: plot_pattern(
                arrays,
                gen.footholds(),
                path,
                (lim.foot_length, lim.foot_width),
                title=f"{what} ({args.method})",
            ),
        )
        print(f"wrote {png}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
