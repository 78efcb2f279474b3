"""What is a scripted step timing after a push worth on top of a saved policy?

A saved policy with the timing residual (default `lean`) walks the evaluation protocol's push
scenario (its env, 4 s warm-up, a 0.1 s torso push at one gait phase, survival = no fall within
3 s). From the first policy step that sees the push in force in a single support until that
support ends, its `gait_rate` action is replaced by the rule of `policies.step_timing` (rate
`1 + gain h`, h = clip(cos d + s sin d), blended with the policy's own by |h|); everything else
is the policy's (the env's action low-pass, if the policy has one, smooths the rule's action too).
The rule knows when and where the push came (privileged, as the teacher of
`training.distill --teach timing`, which it is). Per (direction, phase, gain): the largest
impulse survived (bisection to `--tol`); gain 0 is the policy alone (no blend). The last line per
direction is the weakest phase (the protocol's 90 % impulse over the phases given).

    .venv/bin/python benchmarks/timing_rule.py [--policy lean] [--gains 0,0.5]
        [--directions forward,backward,left,right] [--phases 0,0.125,...] [--tol 0.5]
        [--protocol configs/eval/default.yaml] [--json FILE]
    .venv/bin/python benchmarks/timing_rule.py --trace [--policy lean]

`--trace` applies no rule: it prints the policy's own playback rate (`1 + timing_scale a` of its
deterministic `gait_rate` action) walking the protocol's env unpushed, and in the second after a
0.1 s push at 4 s of 15 N s forward and backward and 9 N s to each side: does the policy time its
steps by the push?
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.errors import MahruGymError
from mahru_gym.evaluation import (
    add_probe_arguments,
    probe_protocol,
    protocol_max_impulse,
    push_env_kwargs,
    write_probe_json,
)
from mahru_gym.policies import load_policy
from mahru_gym.policies.step_timing import PushTiming

ALL_PHASES = "0,0.125,0.25,0.375,0.5,0.625,0.75,0.875"


class TimingAfterPush:
    """`policy`'s action with the gait rate of `policies.step_timing.PushTiming` (gain `gain`;
    0: the policy alone), fed at each step's start with the env's planned support and the push
    in force (the session's active pushes, the env's `last_push` record: what the step before
    returned in `info`); a policy for `envs.scenarios` (`predict`), its state reset with the env
    (simulated time going back)."""

    def __init__(self, env, policy, gain: float) -> None:
        self.u = env.unwrapped
        self.policy, self.gain = policy, gain
        self.index = list(self.u.observation_layout.action_names).index("gait_rate")
        self.rule = PushTiming(gain, self.u.config.timing_scale)
        self._last_t = math.inf

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        a, _ = self.policy.predict(obs, deterministic=True)
        a = np.array(a, np.float32)
        u, t = self.u, self.u.sim_time
        if t < self._last_t:  # a new episode
            self.rule.reset()
        self._last_t = t
        push = u.last_push if u.session.active_pushes() else None  # = the step's info["push"]
        self.rule.observe(u.support, push)
        if self.gain > 0:
            a[self.index] = self.rule.action(float(a[self.index]))
        return a, state


TRACE_PUSHES = {  # [N] for 0.1 s at 4 s, heading frame
    "unpushed": None,
    "15 N s forward": (150.0, 0.0, 0.0),
    "15 N s backward": (-150.0, 0.0, 0.0),
    "9 N s left": (0.0, 90.0, 0.0),
    "9 N s right": (0.0, -90.0, 0.0),
}


def trace(env, policy) -> None:
    """The policy's own playback rate before and in the second after each push of
    `TRACE_PUSHES` (7 s episodes from the env's seed-0 reset)."""
    u = env.unwrapped
    index = list(u.observation_layout.action_names).index("gait_rate")
    scale = u.config.timing_scale
    print("| push | mean abs(rate - 1) before | rate min / max / mean in the second after | fell |")
    print("|---|---|---|---|")
    for label, force in TRACE_PUSHES.items():
        obs, _ = env.reset(seed=0)
        if force is not None:
            u.schedule_push(force, 0.1, start_s=4.0)
        rates, times, fell = [], [], False
        for _ in range(350):
            a, _ = policy.predict(obs, deterministic=True)
            rates.append(1.0 + scale * float(np.clip(a[index], -1.0, 1.0)))
            times.append(u.sim_time)
            obs, _, term, trunc, _ = env.step(a)
            fell = bool(term)
            if term or trunc:
                break
        r, t = np.array(rates), np.array(times)
        after = r[(t >= 4.0) & (t < 5.0)]
        during = "" if force is None else " / ".join(f"{v:.2f}" for v in (min(after), max(after)))
        during += "" if force is None else f" / {after.mean():.2f}"
        print(f"| {label} | {np.abs(r[t < 4.0] - 1.0).mean():.3f} | {during} | {fell} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_probe_arguments(ap, "forward,backward,left,right")
    ap.set_defaults(phases=ALL_PHASES)
    ap.add_argument("--policy", default="lean", help="a saved policy with the timing residual")
    ap.add_argument("--gains", default="0,0.5", help="the rule's rate gains (0: the policy)")
    ap.add_argument("--trace", action="store_true", help="the policy's own rate after pushes")
    args = ap.parse_args()
    gains = [float(v) for v in args.gains.split(",")]
    for g in gains:
        if not 0.0 <= g <= 0.9:
            ap.error(f"--gains: {g} outside [0, 0.9]")
    protocol = probe_protocol(ap, args)
    try:
        policy = load_policy(args.policy)
    except MahruGymError as exc:
        ap.error(str(exc))
    if not policy.env_kwargs.get("timing_residual"):
        ap.error(f"--policy {args.policy}: has no timing residual (timing_residual: true)")
    env = gym.make(policy.env_id, **push_env_kwargs(policy.env_kwargs, protocol))
    scale = env.unwrapped.config.timing_scale
    for g in gains:
        if g > scale:
            ap.error(f"--gains: {g} above the policy's timing_scale {scale} (its rates' range)")
    if args.trace:
        print(f"{args.policy} ({policy.env_id}), its own playback rate")
        trace(env, policy)
        return
    print(f"{args.policy} ({policy.env_id}), the step-timing rule after a push")
    print("| direction | phase | " + " | ".join(f"gain {g:g}" for g in gains) + " |")
    print("|---|---|" + "---|" * len(gains))
    rows = []
    for d in protocol.push_directions:
        per_gain: list[list[float]] = [[] for _ in gains]
        for phase in protocol.push_phases:
            js = []
            for k, g in enumerate(gains):
                j = protocol_max_impulse(env, TimingAfterPush(env, policy, g), d, phase, protocol)
                js.append(j)
                per_gain[k].append(j)
                rows.append({"direction": d, "phase": phase, "gain": g, "max_impulse_ns": j})
            print(f"| {d} | {phase:g} | " + " | ".join(f"{j:.1f}" for j in js) + " |", flush=True)
        print(f"| {d} | weakest | " + " | ".join(f"{min(v):.1f}" for v in per_gain) + " |")
    write_probe_json(args, rows)


if __name__ == "__main__":
    main()
