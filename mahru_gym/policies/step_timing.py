"""A scripted step timing after a push: land the swinging foot sooner when it lands where the
push drives the robot, later when it lands on the other side.

The timing residual (`timing_residual`, action `gait_rate`) plays the pattern `1 + timing_scale a`
times as fast. On the nominal gait a faster pattern helps against a forward push and against a
sideways push toward the swinging foot's side (an earlier touchdown there catches the capture
point), a slower one against a backward push and a sideways push toward the stance foot's side
(the stance sole, under the fall, carries longer; the swing foot would land on the wrong side):
`benchmarks/step_timing.py`, docs/METHOD.md §14. This rule says the same in one number, the
push direction's component along the swing foot's way to its landing, left-right sign by the
swinging side:

    h = clip(cos d + s sin d, -1, 1),

d the push direction in the heading frame (0 forward, pi/2 left), s = +1 when the left foot
swings (right support), -1 when the right foot swings (left support). The rate is `1 + k h`,
blended with the policy's own by |h| (a push at 45 degrees toward the stance side has h = 0 and
leaves the policy's timing alone), for the rest of the single support in which the push is
first seen (through an env's action low-pass, if it has one, the rate follows over a few
steps). The privileged teacher of `training/distill.py --teach timing` uses it; a policy only
sees the push through its sensors.
"""

from __future__ import annotations

import math

LEFT_SUPPORT, RIGHT_SUPPORT = 1, 2  # `walking.phase.Support` values (planned support)


def timing_urgency(direction_rad: float, support: int) -> float:
    """h in [-1, 1] for a push in `direction_rad` (heading frame) during `support` (1: left
    support, the right foot swings; 2: right support, the left foot swings).

    Raises:
        ValueError: for a double support (0) or another value: no foot swings.
    """
    if support == LEFT_SUPPORT:
        side = -1.0
    elif support == RIGHT_SUPPORT:
        side = 1.0
    else:
        raise ValueError(f"support = {support!r}: expected 1 (left) or 2 (right single support)")
    return max(-1.0, min(1.0, math.cos(direction_rad) + side * math.sin(direction_rad)))


def rate_action(own: float, urgency: float, rate_gain: float, timing_scale: float) -> float:
    """The `gait_rate` action: the rule's `1 + rate_gain sign(h)` (as an action of an env with
    `timing_scale`) weighted |h|, the policy's `own` action weighted 1 - |h|."""
    w = abs(urgency)
    return (1.0 - w) * own + w * math.copysign(rate_gain, urgency) / timing_scale


class PushTiming:
    """The rule's state in one env: which single support was pushed, and the push's h.

    Call `observe(support, push)` with the state at each policy step's start (the planned
    support and the push record in force, `info["support"]` and `info["push"]` of the step
    before, or `None`), then `action(own)` for that step's gait-rate action; `reset()` at a new
    episode. A push first seen in a single support acts until that support ends; one first
    seen in a double support acts from the single support that follows, if still in force then;
    a push acts once (by its start time)."""

    def __init__(self, rate_gain: float, timing_scale: float) -> None:
        self.gain, self.scale = float(rate_gain), float(timing_scale)
        self.reset()

    def reset(self) -> None:
        self.start_s: float | None = None  # the acting push's start time (tells pushes apart)
        self.support = 0  # the pushed single support; 0: none
        self.urgency = 0.0  # its h

    def observe(self, support: int, push: dict | None) -> None:
        if self.support and support != self.support:  # that single support is over
            self.support, self.urgency = 0, 0.0
        if push is not None and push["start_s"] != self.start_s and support in (1, 2):
            self.start_s, self.support = push["start_s"], support
            self.urgency = timing_urgency(push["direction_rad"], support)

    @property
    def acting(self) -> bool:
        return self.support != 0

    def action(self, own: float) -> float:
        """The gait-rate action: `rate_action` while acting, `own` otherwise."""
        return rate_action(own, self.urgency, self.gain, self.scale) if self.support else own
