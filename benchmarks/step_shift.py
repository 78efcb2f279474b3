"""Does a longer step help the nominal gait survive a push? A fixed foothold offset after a push.

The zero residual walks 0.2 m/s on flat ground (the evaluation protocol's push scenario: 4 s
warm-up, a 0.1 s torso push at one gait phase, survival = no fall within 3 s). For `--hold-s`
seconds from the first policy step that sees the push in force (one 20 ms step after it
starts, as a controller would), the foothold residual asks for a fixed landing offset along the
push (0: the nominal gait); everything else stays nominal. The trials are the protocol's
(`envs.scenarios.push_trial` / `max_impulse`). Per offset: the largest impulse
survived (bisection to `--tol`), and how the pattern re-plans to the moved landing (the largest
change of the planned CoM velocity along the push, over the 1.5 s after the push, against the
unmoved walk at the same impulse-free instant).

    .venv/bin/python benchmarks/step_shift.py [--phase 0.0] [--direction forward]
        [--offsets 0,0.03,0.06,0.1] [--json FILE]

This is an experiment on what the env's pattern does with a moved landing, not a controller: a
capture-point step needs the landing along the push, and the numbers say whether the rest of
the walk lets such a step help.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.scenarios import max_impulse, push_trial
from mahru_gym.evaluation import DIRECTIONS, Protocol, push_search_kwargs, push_trial_kwargs
from mahru_gym.walking.cli import float_list

RECORD_S = 1.5  # planned CoM velocity recorded this long after the push [s]


def make_env():
    return gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0), episode_s=12.0, foothold_residual=True)


class StepAfterPush:
    """The zero residual, except a fixed landing offset `offset_m` [m] along `direction_rad`
    for `hold_s` after a push starts (seen through the env's active pushes); records the
    planned CoM velocity along the push over the `RECORD_S` after it. A policy for
    `envs.scenarios` (`predict`); its state resets with the env (simulated time going back)."""

    def __init__(self, env, offset_m: float, direction_rad: float, hold_s: float) -> None:
        self.u = env.unwrapped
        self.hold_s = hold_s
        self.dir = (math.cos(direction_rad), math.sin(direction_rad))
        # the foothold action is in the stance-sole frame; the walk heads +x (no turning)
        self.offset = np.array(self.dir) * offset_m / self.u.scales.foothold_m
        self.n = env.action_space.shape[0]
        self._last_t, self._start, self.vel = math.inf, None, []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        s, t = self.u.session, self.u.sim_time
        if t < self._last_t:  # a new episode
            self._start, self.vel = None, []
        self._last_t = t
        if self._start is None and s.active_pushes():
            self._start = t
        a = np.zeros(self.n, np.float32)
        if self._start is not None:
            if t < self._start + self.hold_s:
                a[6:8] = self.offset
            if t <= self._start + RECORD_S:
                v = s.reference.sample(s.t).com_vel
                self.vel.append(float(v[0] * self.dir[0] + v[1] * self.dir[1]))
        return a, state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--phase", type=float, default=0.0)
    ap.add_argument("--direction", choices=sorted(DIRECTIONS), default="forward")
    ap.add_argument(
        "--offsets", type=float_list, default="0,0.03,0.06,0.1", help="landing offsets [m]"
    )
    ap.add_argument("--hold-s", type=float, default=0.8, help="offset held this long [s]")
    ap.add_argument("--tol", type=float, default=0.5, help="bisection tolerance [N s]")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    env = make_env()
    d = DIRECTIONS[args.direction]
    protocol = Protocol(push_tol_ns=args.tol)  # the default protocol's trials
    trial = push_trial_kwargs(protocol)
    nominal = StepAfterPush(env, 0.0, d, args.hold_s)
    push_trial(env, nominal, 0.0, d, args.phase, **trial)  # an empty push: the plan unmoved
    rows = []
    print(f"push {args.direction} at gait phase {args.phase}, offset held {args.hold_s} s")
    print("| landing offset [m] | largest impulse [N s] | planned CoM velocity change [m/s] |")
    print("|---|---|---|")
    for off in args.offsets:
        policy = StepAfterPush(env, off, d, args.hold_s)
        j = max_impulse(env, policy, d, args.phase, **push_search_kwargs(protocol))
        push_trial(env, policy, 0.0, d, args.phase, **trial)  # the re-plan alone
        n = min(len(policy.vel), len(nominal.vel))
        dv = float(np.max(np.abs(np.subtract(policy.vel[:n], nominal.vel[:n])))) if n else 0.0
        rows.append({"offset_m": off, "max_impulse_ns": j, "plan_com_vel_change": dv})
        print(f"| {off:.2f} | {j:.1f} | {dv:.3f} |", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2, default=str))


if __name__ == "__main__":
    main()
