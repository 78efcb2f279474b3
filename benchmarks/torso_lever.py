"""Does turning the upper body help the nominal gait survive a push? A scripted hip strategy.

The zero residual walks 0.2 m/s on flat ground (the evaluation protocol's push scenario: 4 s
warm-up, a 0.1 s torso push at one gait phase, survival = no fall within 3 s) in an env with the
torso residual (`torso_residual=True`: the IK's pelvis-orientation target turned by pitch and
roll, the CoM task held). From the first policy step that sees the push in force, the torso
action follows a fixed profile: a half-cosine rise to `amplitude` [rad] over `--rise` seconds, a
hold of `--hold` seconds, a half-cosine return over `--fall` seconds; pitch for forward and
backward pushes, roll for sideways ones (positive: leaning forward, or to the right); with
`--delay` the profile starts that many seconds later (how late a push detector may be). Everything
else stays nominal. The trials are the protocol's (`envs.scenarios.max_impulse`). Per (direction,
phase, amplitude): the largest impulse survived (bisection to `--tol`); amplitude 0 is the
nominal gait.

With `--reactive` the lean is a classic feedback instead, one that does not know when the push
came: pitch = k e_x, roll = -k e_y for the capture-point error e = (c - c_plan) + (c' -
c'_plan) / omega of the observation's measured and planned CoM (stance-sole frame, low-passed at
5 Hz as the classic stabilizer's), with the `--amplitudes` read as the gains k [rad/m]; the
trials then survey the phases given, the lean working all the time.

With `--policy NAME` (a shipped name or run folder without the torso residual) the lean goes on
top of that policy instead of the zero residual: the policy's own env (its `env_kwargs`, e.g. its
action low-pass, which smooths the lean too) with the torso actions added, the policy acting on
the observation without the two torso entries of `prev_action` (the last two: its own
observation), amplitude 0 being the policy alone.

    .venv/bin/python benchmarks/torso_lever.py [--directions forward,left] [--phases 0,0.5]
        [--amplitudes=-0.1,0,0.1] [--delay 0] [--rise 0.1] [--hold 1.0] [--fall 0.6] [--reactive]
        [--policy NAME] [--tol 0.5] [--protocol configs/eval/default.yaml] [--json FILE]

An experiment on what the upper body's rotation alone can do in this gait (docs/METHOD.md §14:
the LIPM bound leaves out the angular momentum about the CoM that such a rotation makes), not a
controller: the scripted rule knows when the push came (the `--reactive` one does not).
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.config import EnvConfig
from mahru_gym.errors import MahruGymError
from mahru_gym.evaluation import (
    add_probe_arguments,
    probe_protocol,
    protocol_max_impulse,
    push_env_kwargs,
    write_probe_json,
)
from mahru_gym.policies import load_policy
from mahru_gym.policies.lean import LeanProfile
from mahru_gym.walking.cli import float_list
from mahru_gym.walking.lipm import GRAVITY

TORSO_SCALE = 0.4  # the env's largest torso_scale_rad: actions in [-1, 1] span +-0.4 rad


def base_action(policy, n: int):
    """The action of the controller under the lean, for an env with `n` actions (the last two
    the torso's): zeros, or `policy`'s on the observation without its last two entries."""
    if policy is None:
        return lambda obs: np.zeros(n, np.float32)

    def act(obs):
        a, _ = policy.predict(obs[:-2], deterministic=True)
        return np.concatenate([np.asarray(a, np.float32), np.zeros(2, np.float32)])

    return act


class TorsoAfterPush:
    """The zero residual (or `policy`), except the torso action's profile (see the module doc)
    from the first step that sees a push (through the env's active pushes). A policy for
    `envs.scenarios` (`predict`); its state resets with the env (simulated time going back)."""

    def __init__(
        self,
        env,
        pitch: float,
        roll: float,
        rise: float,
        hold: float,
        fall: float,
        policy=None,
        delay: float = 0.0,
    ):
        self.u = env.unwrapped
        self.n = env.action_space.shape[0]
        self.base = base_action(policy, self.n)
        self.a = np.array([pitch, roll]) / TORSO_SCALE
        self._profile = LeanProfile(rise_s=rise, hold_s=hold, fall_s=fall)
        self.delay = delay
        self._t0, self._last_t = None, math.inf

    def profile(self, tau: float) -> float:
        """The profile's value in [0, 1] at `tau` [s] after the push was seen."""
        return self._profile.value(tau - self.delay)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        t = self.u.sim_time
        if t < self._last_t:  # a new episode
            self._t0 = None
        self._last_t = t
        if self._t0 is None and self.u.session.active_pushes():
            self._t0 = t
        a = self.base(obs)
        if self._t0 is not None:  # the env ramps to this value over the step: its end's value
            a[-2:] = self.a * self.profile(t + self.u.dt - self._t0)
        return a, state


class ReactiveLean:
    """The zero residual (or `policy`) plus a lean toward the low-passed capture-point error,
    `k` [rad/m] (see the module doc); a policy for `envs.scenarios`, its filter reset with the
    env."""

    def __init__(self, env, k: float, filter_hz: float = 5.0, policy=None) -> None:
        self.u = env.unwrapped
        self.n = env.action_space.shape[0]
        self.base = base_action(policy, self.n)
        self.k, self.L = k, self.u.observation_layout
        self.omega = math.sqrt(GRAVITY / self.u.gait.com_height)
        self.alpha = 1.0 - math.exp(-2 * math.pi * filter_hz * self.u.dt)
        self._e, self._last_t = None, math.inf

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        t, L = self.u.sim_time, self.L
        if t < self._last_t:  # a new episode
            self._e = None
        self._last_t = t
        c_err = obs[L["com_meas"]][:2] - obs[L["com_plan"]][:2]
        v_err = obs[L["com_vel_meas"]][:2] - obs[L["com_vel_plan"]]
        e = c_err + v_err / self.omega
        self._e = e if self._e is None else self._e + self.alpha * (e - self._e)
        a = self.base(obs)
        lean = self.k * np.array([self._e[0], -self._e[1]]) / TORSO_SCALE
        a[-2:] = np.clip(lean, -1.0, 1.0)
        return a, state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_probe_arguments(ap, "forward,left")
    ap.add_argument(
        "--amplitudes", type=float_list, default="-0.1,0,0.1", help="peak pitch or roll [rad]"
    )
    ap.add_argument("--rise", type=float, default=0.1, help="rise time [s]")
    ap.add_argument("--hold", type=float, default=1.0, help="hold time [s]")
    ap.add_argument("--fall", type=float, default=0.6, help="return time [s]")
    ap.add_argument(
        "--delay", type=float, default=0.0, help="start the profile this late after the push [s]"
    )
    ap.add_argument("--reactive", action="store_true", help="amplitudes are gains [rad/m]")
    ap.add_argument("--policy", help="lean on top of this saved policy (default: zero residual)")
    args = ap.parse_args()
    amps = args.amplitudes
    for a in amps:
        if not args.reactive and not abs(a) <= TORSO_SCALE:
            ap.error(f"--amplitudes: {a} outside [-{TORSO_SCALE:g}, {TORSO_SCALE:g}] rad")
    for name in ("rise", "fall"):
        if not getattr(args, name) > 0:
            ap.error(f"--{name}: expected a time > 0 s")
    for name in ("hold", "delay"):
        if not getattr(args, name) >= 0:
            ap.error(f"--{name}: expected a time >= 0 s")
    protocol = probe_protocol(ap, args)  # the protocol's trials, these phases and directions
    torso = {"torso_residual": True, "torso_scale_rad": TORSO_SCALE}
    policy = None
    if args.policy:
        try:
            policy = load_policy(args.policy)
        except MahruGymError as exc:
            ap.error(str(exc))
        if policy.env_kwargs.get("torso_residual"):
            ap.error(f"--policy {args.policy}: has the torso residual already")
        env_id, kwargs = policy.env_id, {**policy.env_kwargs, **torso}
    else:
        env_id, kwargs = f"MahruWalk-v{EnvConfig().obs_version}", torso
    env = gym.make(env_id, **push_env_kwargs(kwargs, protocol))
    rows = []
    print(f"under the lean: {args.policy or 'the zero residual'} ({env_id})")
    if args.reactive:
        print("reactive lean: gains k [rad/m] on the 5 Hz capture-point error")
    else:
        print(
            f"delay {args.delay:g} s, rise {args.rise:g} s, hold {args.hold:g} s,"
            f" return {args.fall:g} s"
        )
    unit = "rad/m" if args.reactive else "rad"
    print("| direction | phase | " + " | ".join(f"{a:+g} {unit}" for a in amps) + " |")
    print("|---|---|" + "---|" * len(amps))
    for d in protocol.push_directions:
        lateral = d in ("left", "right")
        for phase in protocol.push_phases:
            js = []
            for a in amps:
                pitch, roll = (0.0, a) if lateral else (a, 0.0)
                if args.reactive:
                    rule = ReactiveLean(env, a, policy=policy)
                else:
                    rule = TorsoAfterPush(
                        env,
                        pitch,
                        roll,
                        args.rise,
                        args.hold,
                        args.fall,
                        policy=policy,
                        delay=args.delay,
                    )
                j = protocol_max_impulse(env, rule, d, phase, protocol)
                js.append(j)
                key = {"gain_rad_per_m": a} if args.reactive else {"pitch": pitch, "roll": roll}
                rows.append({"direction": d, "phase": phase, **key, "max_impulse_ns": j})
            print(f"| {d} | {phase:g} | " + " | ".join(f"{j:.1f}" for j in js) + " |", flush=True)
    write_probe_json(args, rows)


if __name__ == "__main__":
    main()
