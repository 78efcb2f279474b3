"""How a push just above the largest one survived ends: the failure mode per direction and phase.

For each controller of an evaluation (`training.evaluate --json`), each push direction and
phase, this runs the protocol's push trial once at the largest impulse survived there plus the
bisection tolerance (just above the threshold), and reports what the simulator shows between
the push and the fall (simulator truth, for diagnosis; not what a policy observes): the time
from the push's start to the fall [s], the end's reason, the pelvis roll and pitch at the fall
(ZYX angles: roll about the pelvis's forward axis, + = left side up; pitch + = leaning forward)
[rad], the pelvis yaw change from the push to the fall [rad], and whether the fall came before
the next touchdown, in the single support after it, or later. A trial that survives (survival
is not monotone in the impulse near the threshold) is reported as such.

    .venv/bin/python benchmarks/push_failure.py --eval out/eval.json [--controllers zero,symmetric]
        [--directions forward,left] [--phases 0,0.5] [--json FILE]

The evaluation's protocol, env and controllers are the JSON's; only one trial runs per row (about
5 s each). A policy is rebuilt from the folder it was evaluated in, or, where that folder is not
on this machine (a shipped policy's `evaluation.json`, written on the machine that trained it),
from the name it was given (`default`: the installed shipped policy):

    .venv/bin/python benchmarks/push_failure.py \
        --eval mahru_gym/policies/shipped/default/evaluation.json --controllers default,zero
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.scenarios import push_trial
from mahru_gym.evaluation import (
    DIRECTIONS,
    Protocol,
    controller_env_kwargs,
    make_controller,
    protocol_from_mapping,
    push_env_kwargs,
    push_trial_kwargs,
    spec_policies,
)
from mahru_gym.policies.loading import PolicyError
from mahru_gym.walking.cli import float_list


def rebuild_controller(spec: str, name: str, env, source: str = "the evaluation"):
    """The controller that `source` (an evaluation JSON) ran as `spec`, rebuilt in `env`. Where
    a folder the spec names is not on this machine (a JSON written on another one, as the
    shipped policies' `evaluation.json`, whose specs are the trainer's absolute paths), it is
    rebuilt from `name`, the name it was given (`training.evaluate --policy default`: the
    installed shipped policy), with a note on stderr saying so; a spec whose folders are here
    is rebuilt from them, and fails as they fail (no other policy is tried)."""
    missing = [f for f in spec_policies(spec) if not Path(f).is_dir()]
    if not missing or name == spec:
        return make_controller(spec, env)
    try:
        controller = make_controller(name, env)
    except PolicyError as exc:
        raise PolicyError(
            f"{source}: the folder {missing[0]!r} of its controller {spec!r} is not on this "
            f"machine, and the name it was given, {name!r}, does not load: {exc}"
        ) from None
    print(
        f"note: {source}: {missing[0]!r} is not on this machine; {spec!r} rebuilt from its given "
        f"name {name!r}",
        file=sys.stderr,
    )
    return controller


def zyx_angles(xmat: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) [rad] of a rotation matrix (MuJoCo's row-major 9-vector): R = Rz Ry Rx.
    Pitch is + when the body's x axis points down (leaning forward)."""
    r = xmat.reshape(3, 3)
    return (
        math.atan2(r[1, 0], r[0, 0]),
        math.asin(max(-1.0, min(1.0, -r[2, 0]))),
        math.atan2(r[2, 1], r[2, 2]),
    )


class Recorder:
    """A controller that records the pelvis and the planned support at each policy step from
    the push on (the push is seen through the env's active pushes)."""

    def __init__(self, controller, env) -> None:
        self.controller, self.u = controller, env.unwrapped
        self.pushed_at: float | None = None
        self.trace: list[tuple[float, int, tuple[float, float, float]]] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        u = self.u
        s = u.session
        if self.pushed_at is None and s.active_pushes():
            self.pushed_at = u.sim_time
        if self.pushed_at is not None:
            pelvis = zyx_angles(s.data.xmat[s.root_body])
            self.trace.append((u.sim_time - self.pushed_at, int(u.support), pelvis))
        return self.controller.predict(observation, state, episode_start, deterministic)


def failure_row(env, controller, impulse_ns: float, direction: str, phase: float, p: Protocol):
    """One trial at `impulse_ns` with the trace's summary (see the module doc)."""
    rec = Recorder(controller, env)
    survived = push_trial(
        env, rec, impulse_ns, DIRECTIONS[direction], phase, **push_trial_kwargs(p)
    )
    end = env.unwrapped.session.end
    row = {"impulse_ns": impulse_ns, "survived": bool(survived)}
    if survived or not rec.trace:
        return row
    t_fall, _, (yaw, pitch, roll) = rec.trace[-1]
    supports = [sup for _, sup, _ in rec.trace]
    changes = sum(1 for a, b in zip(supports, supports[1:], strict=False) if a != b)
    # support changes after the push: 0 = still in the pushed phase; with a double support in
    # between, 2 changes reach the next single support
    when = (
        "before the next touchdown"
        if changes < 2
        else ("in the next single support" if changes < 4 else "later")
    )
    row.update(
        t_fall_s=round(t_fall, 3),
        reason=str(end),
        roll_rad=round(roll, 3),
        pitch_rad=round(pitch, 3),
        yaw_change_rad=round(yaw - rec.trace[0][2][0], 3),
        when=when,
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--eval", type=Path, required=True, help="training.evaluate --json output")
    ap.add_argument("--controllers", help="comma-separated names (default: all in the JSON)")
    ap.add_argument("--directions", help="comma-separated (default: the protocol's)")
    ap.add_argument("--phases", type=float_list, help="comma-separated (default: the protocol's)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    try:
        data = json.loads(args.eval.read_text())
    except (OSError, ValueError) as exc:  # missing, a folder, not UTF-8, not JSON
        ap.error(f"--eval {args.eval}: cannot read it as JSON ({exc})")
    if not isinstance(data, dict) or not isinstance(data.get("protocol"), dict):
        ap.error(f"--eval {args.eval}: not a training.evaluate --json output (no protocol)")
    p = protocol_from_mapping(data["protocol"])
    names = data.get("names", {})
    wanted = args.controllers.split(",") if args.controllers else None
    dirs = args.directions.split(",") if args.directions else list(p.push_directions)
    phases = args.phases or list(p.push_phases)
    rows = []
    print(
        "| controller | direction | phase | impulse N s | fell after s | roll | pitch | yaw change "
        "| when | reason |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spec, result in data["controllers"].items():
        name = names.get(spec, spec)
        if wanted and name not in wanted:
            continue
        kwargs = push_env_kwargs(controller_env_kwargs(spec, data["env_kwargs"]), p)
        env = gym.make(data["env_id"], **kwargs)
        controller = rebuild_controller(spec, name, env, str(args.eval))
        for d in dirs:
            for ph in phases:
                j = result["push"][d][f"{ph:.3f}"] + p.push_tol_ns
                row = {"controller": name, "direction": d, "phase": ph}
                row.update(failure_row(env, controller, j, d, ph, p))
                rows.append(row)
                if row["survived"]:
                    cells = ["survived"] + [""] * 5
                else:
                    cells = [
                        f"{row['t_fall_s']:.2f}",
                        f"{row['roll_rad']:+.2f}",
                        f"{row['pitch_rad']:+.2f}",
                        f"{row['yaw_change_rad']:+.2f}",
                        row["when"],
                        row["reason"],
                    ]
                print(
                    f"| {name} | {d} | {ph:g} | {j:.1f} | " + " | ".join(cells) + " |", flush=True
                )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2, default=str))


if __name__ == "__main__":
    main()
