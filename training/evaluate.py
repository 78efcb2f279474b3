"""Evaluate saved policies against the zero residual and the classic stabilizer.

    python -m training.evaluate --policy default [--policy runs/other] \
        [--protocol configs/eval/default.yaml] [--parts push,terrain,nominal] \
        [--seed N] [--json out/eval.json] [--plot out/eval] [--video out/push.mp4]

Every controller runs the same seeded protocol in the same env (the first policy's training env
with the protocol's overrides). `--seed` reaches the push and terrain trials only; the nominal
walks are always seeded 0. A controller given twice (also as a shipped name and its folder) is
refused, and every controller is built once before any trial, so a bad spec fails at once.
Loading a policy unpickles data: load only trusted files.
Exit status: 0 done, 2 bad input (one line naming it), 3 internal error.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

# MuJoCo reads MUJOCO_GL once, at its first import (just below); `--video FILE`, `--video=FILE`
if any(a == "--video" or a.startswith("--video=") for a in sys.argv):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless EGL unless the user chose one
if __name__ == "__main__":  # the command: MuJoCo's import refusing MUJOCO_GL is bad input
    from mahru_gym.errors import exit_on_bad_mujoco_gl

    exit_on_bad_mujoco_gl()

import numpy as np

from mahru_gym.errors import MahruGymError, OutputError
from mahru_gym.evaluation import (
    BASELINES,
    DIRECTIONS,
    check_distinct,
    evaluate,
    load_named,
    load_protocol,
    policy_spec,
    split_spec,
)
from mahru_gym.walking.cli import check_output_dir, check_output_path, folder_arg, write_output

VIDEO_IMPULSE_NS = 10.0  # the --video push without a push part to take it from
VIDEO_PUSH_START_S = 4.0
VIDEO_PUSH_S = 0.1


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m training.evaluate", description=__doc__.split("\n")[0]
    )
    p.add_argument(
        "--policy",
        action="append",
        required=True,
        help="run folder or shipped name; mirrored:NAME averages it with its mirror image, "
        "stabilized:NAME adds the classic stabilizer's action to it, latched:NAME adds the "
        "sensed sideways lean of policies.latch, latched-sagittal:NAME its sensed fore-and-aft "
        "lean, gated:NAME puts it behind the disturbance gate of policies.gate (the shipped "
        "default is gated:lean), mean:A+B acts the mean of several policies of one env; "
        "repeat --policy to compare several",
    )
    p.add_argument("--protocol", type=Path, help="protocol YAML (configs/eval/default.yaml)")
    p.add_argument(
        "--parts",
        default="push,terrain,nominal",
        help="comma-separated parts of the protocol to run: push, terrain, nominal (default all)",
    )
    p.add_argument(
        "--seed",
        type=int,
        help="the protocol's seed instead of its own: the reset seed of every push trial and the "
        "first of the terrain walks' (seed, seed + 1, ...), so their ground, the sensor noise of "
        "an env with it and, with randomize: true, the drawn robot; the nominal walks are always "
        "seeded 0, whatever --seed",
    )
    p.add_argument("--no-baselines", action="store_true", help="skip zero and stabilizer")
    p.add_argument("--json", type=Path, help="write the results")
    p.add_argument("--plot", type=folder_arg, metavar="DIR", help="write survival plots (PNG)")
    p.add_argument(
        "--video",
        type=Path,
        metavar="FILE.mp4",
        help="video of the first policy taking a 0.1 s push 4 s into an 8 s walk at 0.2 m/s "
        "(whether it fell is printed)",
    )
    p.add_argument(
        "--video-impulse",
        type=float,
        help="its impulse [N s] (with --video only; default: the policy's 90 %%-success impulse "
        f"in that direction from this run's push part, else {VIDEO_IMPULSE_NS:g})",
    )
    p.add_argument(
        "--video-direction",
        choices=sorted(DIRECTIONS),
        help="its direction (with --video only; default left)",
    )
    return p


def _cm(value_m) -> str:
    """A length in cm, or "-" where it is not defined (None/NaN: the final position error of a
    velocity-command walk, which has no planned end)."""
    if value_m is None or not math.isfinite(value_m):
        return "-"
    return f"{100 * value_m:.2f}"


def print_tables(res: dict) -> None:
    ctrls = res["controllers"]
    label = res.get("names", {})  # spec -> the name the user gave
    cap = res.get("protocol", {}).get("push_max_ns")  # a bisection's ceiling: ">=" it

    def impulse(v: float) -> str:
        return f">={v:.1f}" if cap is not None and v >= cap - 1e-9 else f"{v:.1f}"

    for name, r in ctrls.items():
        given = label.get(name, name)
        print(f"\n## {given}" + (f" ({name})" if given != name else ""))
        if "push" in r:
            phases = sorted({ph for d in r["push"].values() for ph in d})
            print("| direction | " + " | ".join(phases) + " | 90 % impulse [N s] |")
            print("|---|" + "---|" * (len(phases) + 1))
            for d, table in r["push"].items():
                row = " | ".join(impulse(table[ph]) for ph in phases)
                print(f"| {d} | {row} | {impulse(r['push_j90_ns'][d])} |")
        if "terrain" in r:
            print("| terrain amplitude [m] | survived |")
            print("|---|---|")
            for amp, (ok, n) in sorted(r["terrain"].items()):
                print(f"| {amp} | {ok}/{n} |")
        if "nominal" in r:
            print(
                "| path | fell | CoM RMS [cm] | CoM vel RMS [m/s] "
                "| min ZMP margin (planned soles) [cm] | final pos [cm] | plan rate |"
            )
            print("|---|---|---|---|---|---|---|")
            for path, m in r["nominal"].items():
                # evaluations saved before the plan rate was measured have none
                rate = f"{m['plan_rate']:.3f}" if "plan_rate" in m else "-"
                print(
                    f"| {path} | {m['fell']} | {100 * m['com_rms_error_m']:.2f} | "
                    f"{m['com_vel_rms_error']:.3f} | {100 * m['zmp_min_margin_m']:.1f} | "
                    f"{_cm(m['final_position_error_m'])} | {rate} |"
                )


def plot(res: dict, out: Path) -> list[Path]:
    from mahru_gym.plots import pyplot

    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    ctrls = res["controllers"]
    label = res.get("names", {})  # spec -> the name the user gave (e.g. "default")
    first = next(iter(ctrls.values()))
    # one style per controller, each drawn thinner and smaller than the one before, so that a
    # controller with the same values as an earlier one does not hide it
    styles = {
        name: {
            "ls": ("-", "--", "-.", ":")[k % 4],
            "marker": "osD^v"[k % 5],
            "lw": max(2.6 - 0.6 * k, 0.8),
            "ms": max(8.0 - 1.8 * k, 3.0),
        }
        for k, name in enumerate(ctrls)
    }
    if "push" in first:
        dirs = list(first["push"])
        fig, axes = plt.subplots(1, len(dirs), figsize=(4 * len(dirs), 3.2), sharey=True)
        for ax, d in zip(np.atleast_1d(axes), dirs, strict=True):
            for name, r in ctrls.items():
                js = np.sort(list(r["push"][d].values()))
                grid = np.linspace(0, max(js.max() * 1.2, 1.0), 200)
                st = {k: v for k, v in styles[name].items() if k != "marker"}
                ax.plot(grid, [(js >= g).mean() for g in grid], label=label.get(name, name), **st)
            ax.set_title(f"push {d}")
            ax.set_xlabel("impulse [N s]")
            ax.axhline(0.9, color="grey", lw=0.5, ls="--")
        np.atleast_1d(axes)[0].set_ylabel("fraction of gait phases survived")
        np.atleast_1d(axes)[0].legend()
        fig.tight_layout()
        written.append(out / "push_survival.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    if "terrain" in first:
        fig, ax = plt.subplots(figsize=(4.5, 3.2))
        for name, r in ctrls.items():
            amps = sorted(r["terrain"], key=float)
            ax.plot(
                [100 * float(a) for a in amps],
                [r["terrain"][a][0] / r["terrain"][a][1] for a in amps],
                label=label.get(name, name),
                **styles[name],
            )
        ax.set_xlabel("terrain amplitude [cm]")
        ax.set_ylabel(f"{res['protocol']['terrain_episode_s']:g} s walks without a fall")
        ax.legend()
        fig.tight_layout()
        written.append(out / "terrain_success.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    return written


def record_video(spec: str, env, path: Path, impulse: float, direction: str) -> str:
    """Record `spec` walking in `env`, pushed by `impulse` [N s] over 0.1 s toward `direction`
    (`DIRECTIONS`, from the world x axis, along which the walk heads) 4 s in; returns what
    happened (a fall and its time, or no fall)."""
    from mahru_gym.envs.scenarios import push_force
    from mahru_gym.evaluation import make_controller
    from mahru_gym.sim.video import open_video

    ctrl = make_controller(spec, env)
    u = env.unwrapped
    rec = open_video(path, u.model)
    obs, _ = env.reset(seed=0)
    pushed = False
    force = push_force(impulse, DIRECTIONS[direction], VIDEO_PUSH_S)
    while True:
        action, _ = ctrl.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(action)
        rec.maybe_capture(u.model, u.data, u.sim_time)
        if not pushed and u.sim_time >= VIDEO_PUSH_START_S and not (term or trunc):
            u.schedule_push(force, VIDEO_PUSH_S)
            pushed = True
        if term or trunc:
            break
    rec.close()
    push = f"{impulse:g} N s push {direction} at {VIDEO_PUSH_START_S:g} s"
    if term:
        return f"{push}: it fell at {u.sim_time:.2f} s ({info.get('failure_detail')})"
    return f"{push}: no fall by the walk's end at {u.sim_time:.1f} s"


def video_impulse(res: dict, spec: str, direction: str) -> float:
    """The --video push by default: the policy's 90 %-success impulse toward `direction` in
    this run's push part, else `VIDEO_IMPULSE_NS`."""
    j = res.get("controllers", {}).get(spec, {}).get("push_j90_ns", {}).get(direction)
    return float(j) if j is not None and math.isfinite(j) and j > 0 else VIDEO_IMPULSE_NS


def check_outputs(args) -> None:
    """Refuse the output options before the evaluation runs (it takes minutes)."""
    if args.json is not None:
        check_output_path(args.json, ".json", "--json")
    if args.plot is not None:
        check_output_dir(args.plot, "--plot")
    for opt in ("video_impulse", "video_direction"):
        if args.video is None and getattr(args, opt) is not None:
            name = "--" + opt.replace("_", "-")
            raise OutputError(
                f"{name}: given without --video (it sets the push of the --video recording); "
                f"add --video FILE.mp4 or drop {name}"
            )
    if args.video is not None:
        check_output_path(args.video, ".mp4", "--video")
        imp = args.video_impulse
        if imp is not None and not 0.0 <= imp <= 1000.0:  # also refuses NaN
            raise OutputError(f"--video-impulse: expected a number in [0, 1000] N s, got {imp}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_outputs(args)
        protocol = load_protocol(args.protocol)
        if args.seed is not None:
            protocol = dataclasses.replace(protocol, seed=args.seed)
        # "mirrored:NAME": the policy averaged with its mirror image (policies.MirroredPolicy);
        # "stabilized:NAME": plus the classic stabilizer's action (policies.StabilizedPolicy)
        # "mean:A+B": the mean of several policies' actions (policies.EnsemblePolicy)
        check_distinct(args.policy, "--policy ")  # before loading (evaluate checks the specs)
        for given in args.policy:
            if split_spec(given)[1] in BASELINES:
                raise MahruGymError(
                    f"--policy {given}: {', '.join(BASELINES)} are the baselines, not saved "
                    "policies; they run in every evaluation beside the --policy ones (unless "
                    "--no-baselines); give a run folder or a shipped name"
                )
        policies = [load_named(split_spec(p)[1]) for p in args.policy]
        ref = policies[0]
        env = ref.make_env()
        for given, p in zip(args.policy, policies, strict=True):
            try:
                p.check_env(env)
            except MahruGymError as exc:  # name the policy: the first one's env is the judge
                raise MahruGymError(
                    f"--policy {given}: {exc} (the env of the first --policy, {args.policy[0]})"
                ) from None
        parts = tuple(x.strip() for x in args.parts.split(",") if x.strip())
        bad = sorted(set(parts) - {"push", "terrain", "nominal"})
        if bad or not parts:
            raise MahruGymError(
                f"--parts: {'unknown part ' + repr(bad[0]) if bad else 'no part given'}; "
                "allowed: push, terrain, nominal (comma-separated)"
            )
        empty = {
            "push": not (protocol.push_phases and protocol.push_directions),
            "terrain": not (protocol.terrain_amplitudes_m and protocol.terrain_seeds),
            "nominal": not (protocol.nominal_paths or protocol.nominal_commands),
        }
        for part in parts:
            if empty[part]:
                print(f"note: --parts {part}: the protocol lists no trial of it", file=sys.stderr)
        specs = ([] if args.no_baselines else ["zero", "stabilizer"]) + [
            split_spec(given)[0] + policy_spec(p)
            for given, p in zip(args.policy, policies, strict=True)
        ]
        t0 = time.perf_counter()
        res = evaluate(specs, ref.env_id, ref.env_kwargs, protocol, parts)
        res["wall_s"] = time.perf_counter() - t0
        res["names"] = dict(
            zip(
                specs,
                (["zero", "stabilizer"] if not args.no_baselines else []) + args.policy,
                strict=True,
            )
        )
    except MahruGymError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print_tables(res)
    print(f"\nwall time {res['wall_s']:.0f} s")
    try:
        write_outputs(args, res, specs, policies)
    except MahruGymError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def _interrupted() -> None:
    """Ctrl-C (the trial workers end with the pool, quietly): exit 130 with one line."""
    print(
        "\ninterrupted: the files reported above as written are whole; nothing else was written",
        file=sys.stderr,
    )
    sys.exit(130)


def json_safe(value):
    """`value` with every NaN or infinite float as None, so that `--json` writes standard JSON
    (`null`; NaN marks a quantity that is not defined, e.g. the final position error of a
    velocity-command walk), which strict parsers read, not the `NaN` token of Python's `json`
    (the shipped evaluations written before this were rewritten so, their checksums with them)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def write_outputs(args, res: dict, specs: list[str], policies: list) -> None:
    """The JSON, the plots and the video the options ask for (`OutputError` if one fails)."""
    if args.json:
        text = json.dumps(json_safe(res), indent=2, allow_nan=False)
        write_output("--json", args.json, lambda f: f.write_text(text))
    if args.plot:
        try:
            for f in plot(res, args.plot):
                print(f"wrote {f}", file=sys.stderr)
        except OSError as exc:
            raise OutputError(f"--plot: cannot write into '{args.plot}' ({exc})") from exc
    if args.video:
        spec = specs[len(specs) - len(policies)]  # the first policy's spec (wrappers kept)
        direction = args.video_direction or "left"
        impulse = args.video_impulse
        if impulse is None:
            impulse = video_impulse(res, spec, direction)
        try:
            what = record_video(
                spec,
                policies[0].make_env(
                    pushes=False,
                    randomize=False,
                    terrain_amplitude_m=0.0,
                    command=(0.2, 0.0, 0.0),
                    episode_s=8.0,
                ),
                args.video,
                impulse,
                direction,
            )
        except BaseException:  # a partial video is no video (Ctrl-C, a render error)
            args.video.unlink(missing_ok=True)
            raise
        print(f"wrote {args.video}: {what}", file=sys.stderr)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (KeyboardInterrupt, Exception) as exc:  # noqa: BLE001
        from training.interrupt import interrupt_signal

        if interrupt_signal(exc) is not None:  # Ctrl-C, also inside a write
            _interrupted()
        print(f"internal error ({type(exc).__name__}): {exc}", file=sys.stderr)
        sys.exit(3)
