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
        [--lean-rad 0.3 --torso-scale 0.4] [--directions forward,backward,left,right]
        [--phases 0,0.125,...] [--tol 0.5] [--protocol configs/eval/default.yaml] [--json FILE]
    .venv/bin/python benchmarks/timing_rule.py --trace [--policy lean]

`--trace` applies no rule: it prints the policy's own playback rate (`1 + timing_scale a` of its
deterministic `gait_rate` action) walking the protocol's env unpushed, and in the second after a
0.1 s push at 4 s of 15 N s forward and backward and 9 N s to each side: does the policy time its
steps by the push?

With `--lean-rad A` (a policy with the torso residual) the torso actions follow the scripted lean
as well (`policies.lean.LeanProfile`: A toward the push, full from 10 N s), in an env with
`torso_scale_rad` = `--torso-scale` (default the policy's, at least the policy's): the teacher of
`training.distill --teach lean+timing` (gain 0 there is the policy with the lean only). The
policy sees its torso previous actions in its own units, and its own torso actions are kept as
the same angles outside the lean's profile (`--lean-axes roll`: the pitch always the policy's
own; `--lean-pushes lateral`: only pushes within 60 degrees of sideways start the lean;
`--lean-mode add`: the lean added to the policy's own torso action). `--torso-scale S` alone
is that conversion only: the policy's own torso in an env of scale S (a control for the lean's
rows).
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym.envs.config import make_env_config
from mahru_gym.errors import MahruGymError
from mahru_gym.evaluation import (
    add_probe_arguments,
    probe_protocol,
    protocol_max_impulse,
    push_env_kwargs,
    write_probe_json,
)
from mahru_gym.policies import load_policy
from mahru_gym.policies.lean import LeanProfile, LeanTeacher
from mahru_gym.policies.step_timing import PushTiming
from mahru_gym.walking.cli import float_list

ALL_PHASES = "0,0.125,0.25,0.375,0.5,0.625,0.75,0.875"


class TimingAfterPush:
    """`policy`'s action with the gait rate of `policies.step_timing.PushTiming` (gain `gain`;
    0: the policy alone), fed at each step's start with the env's planned support and the push
    in force (the session's active pushes, the env's `last_push` record: what the step before
    returned in `info`); a policy for `envs.scenarios` (`predict`), its state reset with the env
    (simulated time going back).

    With `lean` (a policy with the torso residual, trained at `torso_scale_rad` =
    `source_torso_scale`) the torso actions follow `lean` from the first step that sees a push,
    by `policies.lean.LeanTeacher` (the distillation's teacher, fed at each step's start; the
    env's `torso_scale_rad` may differ: the policy sees and acts in its own units; without
    `lean` only that conversion)."""

    def __init__(
        self,
        env,
        policy,
        gain: float,
        lean: LeanProfile | None = None,
        source_torso_scale: float | None = None,
        roll_only: bool = False,
        lateral_only: bool = False,
        additive: bool = False,
    ) -> None:
        self.u = env.unwrapped
        self.policy, self.gain = policy, gain
        self.index = list(self.u.observation_layout.action_names).index("gait_rate")
        self.rule = PushTiming(gain, self.u.config.timing_scale)
        self.leans = lean is not None
        self.torso = None  # the lean's state, for a policy in its own torso units
        if lean is not None or source_torso_scale is not None:
            scale = self.u.config.torso_scale_rad
            own = scale if source_torso_scale is None else source_torso_scale
            self.torso = LeanTeacher(
                1, lean or LeanProfile(), scale, float(own), roll_only, lateral_only, additive
            )
            self.dt = 1.0 / self.u.config.policy_hz
        self._last_t = math.inf

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        u, t = self.u, self.u.sim_time
        if t < self._last_t:  # a new episode: both forget the last push
            self.rule.reset()
            if self.torso is not None:
                self.torso.observe([{"sim_time": 0.0}], [True])
        self._last_t = t
        # the step's info["push"] for pushes as long as a policy step or longer (a shorter one
        # is in the info of its step only)
        push = u.last_push if u.session.active_pushes() else None
        if self.torso is not None:  # pushes fed only with a lean: else it never acts
            self.torso.observe([{"sim_time": t, "push": push if self.leans else None}], [False])
            obs = self.torso.source_obs(np.asarray(obs)[None])[0]
        a, _ = self.policy.predict(obs, deterministic=True)
        a = np.array(a, np.float32)
        self.rule.observe(u.support, push)
        if self.gain > 0:
            a[self.index] = self.rule.action(float(a[self.index]))
        if self.torso is not None:
            a = self.torso.label(a[None], self.dt)[0][0]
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
    ap.add_argument(
        "--gains", type=float_list, default="0,0.5", help="the rule's rate gains (0: the policy)"
    )
    ap.add_argument("--trace", action="store_true", help="the policy's own rate after pushes")
    ap.add_argument("--lean-rad", type=float, default=0.0, help="the scripted lean too [rad]")
    ap.add_argument("--torso-scale", type=float, help="torso_scale_rad of the env [rad]")
    ap.add_argument(
        "--lean-axes", choices=("both", "roll"), default="both", help="roll: the pitch stays own"
    )
    ap.add_argument(
        "--lean-pushes", choices=("all", "lateral"), default="all", help="lateral: sideways only"
    )
    ap.add_argument(
        "--lean-mode", choices=("replace", "add"), default="replace", help="add: own + the lean"
    )
    args = ap.parse_args()
    gains = args.gains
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
    kwargs = push_env_kwargs(policy.env_kwargs, protocol)
    source_torso = lean = None
    if args.lean_rad or args.torso_scale is not None:
        if args.trace:
            ap.error("--trace reads the policy alone: without --lean-rad and --torso-scale")
        own = make_env_config(**policy.env_kwargs)
        if not own.torso_residual:
            ap.error(f"--policy {args.policy}: has no torso residual (torso_residual: true)")
        source_torso = own.torso_scale_rad
        torso = source_torso if args.torso_scale is None else args.torso_scale
        if not source_torso <= torso <= 0.4:
            ap.error(
                f"--torso-scale: {torso} outside [{source_torso:g}, 0.4] rad (from the policy's "
                "own torso_scale_rad: its torso actions must fit the scale)"
            )
        if not 0.0 <= args.lean_rad <= torso:
            ap.error(f"--lean-rad: {args.lean_rad} outside [0, --torso-scale {torso}] rad")
        kwargs["torso_scale_rad"] = torso
        lean = LeanProfile(lean_rad=args.lean_rad) if args.lean_rad > 0 else None
    env = gym.make(policy.env_id, **kwargs)
    scale = env.unwrapped.config.timing_scale
    for g in gains:
        if g > scale:
            ap.error(f"--gains: {g} above the policy's timing_scale {scale} (its rates' range)")
    if args.trace:
        print(f"{args.policy} ({policy.env_id}), its own playback rate")
        trace(env, policy)
        return
    what = "the step-timing rule" + (f" and a {args.lean_rad:g} rad lean" if lean else "")
    print(f"{args.policy} ({policy.env_id}), {what} after a push")
    print("| direction | phase | " + " | ".join(f"gain {g:g}" for g in gains) + " |")
    print("|---|---|" + "---|" * len(gains))
    rows = []
    for d in protocol.push_directions:
        per_gain: list[list[float]] = [[] for _ in gains]
        for phase in protocol.push_phases:
            js = []
            for k, g in enumerate(gains):
                rule = TimingAfterPush(
                    env,
                    policy,
                    g,
                    lean,
                    source_torso,
                    args.lean_axes == "roll",
                    args.lean_pushes == "lateral",
                    args.lean_mode == "add",
                )
                j = protocol_max_impulse(env, rule, d, phase, protocol)
                js.append(j)
                per_gain[k].append(j)
                rows.append({"direction": d, "phase": phase, "gain": g, "max_impulse_ns": j})
            print(f"| {d} | {phase:g} | " + " | ".join(f"{j:.1f}" for j in js) + " |", flush=True)
        print(f"| {d} | weakest | " + " | ".join(f"{min(v):.1f}" for v in per_gain) + " |")
    write_probe_json(args, rows)


if __name__ == "__main__":
    main()
