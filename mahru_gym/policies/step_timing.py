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
