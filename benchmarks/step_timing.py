"""Do shorter steps help the nominal gait survive a push? A fixed playback rate after a push.

The zero residual walks 0.2 m/s on flat ground (the evaluation protocol's push scenario: 4 s
warm-up, a 0.1 s torso push at one gait phase, survival = no fall within 3 s) in an env with the
timing residual (`timing_residual=True`). From the first policy step that sees the push in force
(one 20 ms step after it starts, as a controller would) until the support changes (the rest of
the pushed single support, or of the double support), the gait-rate action plays the paper's
pattern at a fixed rate (1: the nominal gait); everything else stays nominal. The trials are the
protocol's (`envs.scenarios.max_impulse`). Per (direction, phase, rate): the largest impulse
survived (bisection to `--tol`).

    .venv/bin/python benchmarks/step_timing.py [--directions forward] [--phases 0,0.5]
        [--rates 1,1.25,1.5,1.75] [--tol 0.5] [--protocol configs/eval/default.yaml] [--json FILE]

An experiment on what step timing alone can do in this gait (docs/METHOD.md §14: the weakest
forward phases are 0.78 s from the next touchdown), not a controller: the rule knows when the
push came.
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.evaluation import (
    add_probe_arguments,
    probe_protocol,
    protocol_max_impulse,
    push_env_kwargs,
    write_probe_json,
)
from mahru_gym.sim.session import TIME_RATE_MAX
from mahru_gym.walking.cli import float_list

TIMING_SCALE = 0.9  # the env's largest: rates 0.1 to 1.9


class RateAfterPush:
    """The zero residual, except the playback rate `rate` from the first step that sees a push
    until the planned support changes (seen through the env's active pushes). A policy for
    `envs.scenarios` (`predict`); its state resets with the env (simulated time going back)."""

    def __init__(self, env, rate: float) -> None:
        self.u = env.unwrapped
        self.a = (rate - 1.0) / TIMING_SCALE  # the gait-rate action
        self.n = env.action_space.shape[0]
        self._last_t, self._support = math.inf, None
        self._done = False

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        s, t = self.u.session, self.u.sim_time
        if t < self._last_t:  # a new episode
            self._support, self._done = None, False
        self._last_t = t
        support = self.u.support
        if self._support is None and not self._done and s.active_pushes():
            self._support = support
        a = np.zeros(self.n, np.float32)
        if self._support is not None:
            if support == self._support:
                a[-1] = self.a
            else:
                self._support, self._done = None, True
        return a, state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_probe_arguments(ap, "forward")
    ap.add_argument("--rates", type=float_list, default="1,1.25,1.5,1.75", help="playback rates")
    args = ap.parse_args()
    rates = args.rates
    for r in rates:
        if not 1.0 - TIMING_SCALE <= r <= min(1.0 + TIMING_SCALE, TIME_RATE_MAX):
            ap.error(f"--rates: {r} outside [{1 - TIMING_SCALE:g}, {1 + TIMING_SCALE:g}]")
    protocol = probe_protocol(ap, args)  # the protocol's trials, these phases and directions
    timing = {"timing_residual": True, "timing_scale": TIMING_SCALE}
    env = gym.make("MahruWalk-v0", **push_env_kwargs(timing, protocol))
    rows = []
    print("| direction | phase | " + " | ".join(f"rate {r:g}" for r in rates) + " |")
    print("|---|---|" + "---|" * len(rates))
    for d in protocol.push_directions:
        for phase in protocol.push_phases:
            js = []
            for r in rates:
                j = protocol_max_impulse(env, RateAfterPush(env, r), d, phase, protocol)
                js.append(j)
                rows.append({"direction": d, "phase": phase, "rate": r, "max_impulse_ns": j})
            print(f"| {d} | {phase:g} | " + " | ".join(f"{j:.1f}" for j in js) + " |", flush=True)
    write_probe_json(args, rows)


if __name__ == "__main__":
    main()
