"""Does turning the upper body help the nominal gait survive a push? A scripted hip strategy.

The zero residual walks 0.2 m/s on flat ground (the evaluation protocol's push scenario: 4 s
warm-up, a 0.1 s torso push at one gait phase, survival = no fall within 3 s) in an env with the
torso residual (`torso_residual=True`: the IK's pelvis-orientation target turned by pitch and
roll, the CoM task held). From the first policy step that sees the push in force, the torso
action follows a fixed profile: a half-cosine rise to `amplitude` [rad] over `--rise` seconds, a
hold of `--hold` seconds, a half-cosine return over `--fall` seconds; pitch for forward and
backward pushes, roll for sideways ones (positive: leaning forward, or to the right). Everything
else stays nominal. The trials are the protocol's (`envs.scenarios.max_impulse`). Per (direction,
phase, amplitude): the largest impulse survived (bisection to `--tol`); amplitude 0 is the
nominal gait.

    .venv/bin/python benchmarks/torso_lever.py [--directions forward,left] [--phases 0,0.5]
        [--amplitudes=-0.1,0,0.1] [--rise 0.1] [--hold 1.0] [--fall 0.6] [--tol 0.5]
        [--protocol configs/eval/default.yaml] [--json FILE]

An experiment on what the upper body's rotation alone can do in this gait (docs/METHOD.md §14:
the LIPM bound leaves out the angular momentum about the CoM that such a rotation makes), not a
controller: the rule knows when the push came.
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.config import EnvConfig
from mahru_gym.envs.scenarios import max_impulse
from mahru_gym.evaluation import (
    DIRECTIONS,
    add_probe_arguments,
    probe_protocol,
    push_env_kwargs,
    push_search_kwargs,
    write_probe_json,
)

TORSO_SCALE = 0.4  # the env's largest torso_scale_rad: actions in [-1, 1] span +-0.4 rad


class TorsoAfterPush:
    """The zero residual, except the torso action's profile (see the module doc) from the first
    step that sees a push (through the env's active pushes). A policy for `envs.scenarios`
    (`predict`); its state resets with the env (simulated time going back)."""

    def __init__(self, env, pitch: float, roll: float, rise: float, hold: float, fall: float):
        self.u = env.unwrapped
        self.n = env.action_space.shape[0]
        self.a = np.array([pitch, roll]) / TORSO_SCALE
        self.rise, self.hold, self.fall = rise, hold, fall
        self._t0, self._last_t = None, math.inf

    def profile(self, tau: float) -> float:
        """The profile's value in [0, 1] at `tau` [s] after the push was seen."""
        if tau <= 0.0:
            return 0.0
        if tau < self.rise:
            return 0.5 * (1.0 - math.cos(math.pi * tau / self.rise))
        tau -= self.rise
        if tau < self.hold:
            return 1.0
        tau -= self.hold
        if tau < self.fall:
            return 0.5 * (1.0 + math.cos(math.pi * tau / self.fall))
        return 0.0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        t = self.u.sim_time
        if t < self._last_t:  # a new episode
            self._t0 = None
        self._last_t = t
        if self._t0 is None and self.u.session.active_pushes():
            self._t0 = t
        a = np.zeros(self.n, np.float32)
        if self._t0 is not None:  # the env ramps to this value over the step: its end's value
            a[-2:] = self.a * self.profile(t + self.u.dt - self._t0)
        return a, state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_probe_arguments(ap, "forward,left")
    ap.add_argument("--amplitudes", default="-0.1,0,0.1", help="peak pitch or roll [rad]")
    ap.add_argument("--rise", type=float, default=0.1, help="rise time [s]")
    ap.add_argument("--hold", type=float, default=1.0, help="hold time [s]")
    ap.add_argument("--fall", type=float, default=0.6, help="return time [s]")
    args = ap.parse_args()
    amps = [float(v) for v in args.amplitudes.split(",")]
    for a in amps:
        if not abs(a) <= TORSO_SCALE:
            ap.error(f"--amplitudes: {a} outside [-{TORSO_SCALE:g}, {TORSO_SCALE:g}] rad")
    for name in ("rise", "fall"):
        if not getattr(args, name) > 0:
            ap.error(f"--{name}: expected a time > 0 s")
    if not args.hold >= 0:
        ap.error("--hold: expected a time >= 0 s")
    protocol = probe_protocol(ap, args)  # the protocol's trials, these phases and directions
    torso = {"torso_residual": True, "torso_scale_rad": TORSO_SCALE}
    env = gym.make(f"MahruWalk-v{EnvConfig().obs_version}", **push_env_kwargs(torso, protocol))
    rows = []
    print(f"rise {args.rise:g} s, hold {args.hold:g} s, return {args.fall:g} s")
    print("| direction | phase | " + " | ".join(f"{a:+g} rad" for a in amps) + " |")
    print("|---|---|" + "---|" * len(amps))
    for d in protocol.push_directions:
        lateral = d in ("left", "right")
        for phase in protocol.push_phases:
            js = []
            for a in amps:
                pitch, roll = (0.0, a) if lateral else (a, 0.0)
                rule = TorsoAfterPush(env, pitch, roll, args.rise, args.hold, args.fall)
                j = max_impulse(env, rule, DIRECTIONS[d], phase, **push_search_kwargs(protocol))
                js.append(j)
                rows.append(
                    {"direction": d, "phase": phase, "pitch": pitch, "roll": roll,
                     "max_impulse_ns": j}
                )  # fmt: skip
            print(f"| {d} | {phase:g} | " + " | ".join(f"{j:.1f}" for j in js) + " |", flush=True)
    write_probe_json(args, rows)


if __name__ == "__main__":
    main()
