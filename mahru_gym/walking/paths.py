"""Named walks: straight, backward, side steps, turns in place, the paper's square and zigzag.

Every path starts from the feet side by side at the nominal width around the origin, heading +x,
and is built with the shared placement rule of `planner` (one step command per step, closing step
at the end). Decisions: the square's corners turn in place at the paper's 15 deg/stride (the paper
does not say whether its corners advance); the zigzag alternates heading segments of +2, -4, +4, -2
strides at 10 deg/stride with Ts 0.95 s, Td 0.15 s (paper Fig 13's timing).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mahru_gym.errors import PlanningError
from mahru_gym.walking.config import GaitConfig
from mahru_gym.walking.footsteps import Footstep, Side
from mahru_gym.walking.planner import footsteps_from_commands

Command = tuple[float, float, float]


@dataclass(frozen=True)
class NamedPath:
    """A ready-to-plan walk."""

    name: str
    gait: GaitConfig
    start_left: Footstep
    start_right: Footstep
    footsteps: list[Footstep]
    #: the step command (vx, vy, yaw_rate) [m/s, m/s, rad/s] each footstep was placed from, in
    #: order (the closing step, if any, has none)
    commands: tuple[Command, ...] = ()


def start_pose(gait: GaitConfig) -> tuple[Footstep, Footstep]:
    w = gait.step_width / 2
    return Footstep("left", 0.0, w, 0.0), Footstep("right", 0.0, -w, 0.0)


def _straight(g: GaitConfig, steps: int = 10, step_length: float = 0.2):
    return [(step_length / g.step_duration, 0.0, 0.0)] * steps, "right", g


def _backward(g: GaitConfig, steps: int = 10, step_length: float = 0.15):
    return [(-step_length / g.step_duration, 0.0, 0.0)] * steps, "right", g


def _side(sign: float, g: GaitConfig, steps: int = 10, stride: float = 0.1):
    vy = sign * stride / (2 * g.step_duration)
    return [(0.0, vy, 0.0)] * steps, ("left" if sign > 0 else "right"), g


def _turn(sign: float, g: GaitConfig, angle_deg: float = 90.0, per_stride_deg: float = 22.5):
    strides = max(1, round(angle_deg / per_stride_deg))
    wz = sign * math.radians(angle_deg / strides) / (2 * g.step_duration)
    return [(0.0, 0.0, wz)] * (2 * strides), ("left" if sign > 0 else "right"), g


def _square(
    g: GaitConfig, side_steps: int = 6, step_length: float = 0.2, per_stride_deg: float = 15.0
):
    fwd = (step_length / g.step_duration, 0.0, 0.0)
    strides = round(90.0 / per_stride_deg)
    turn = (0.0, 0.0, math.radians(per_stride_deg) / (2 * g.step_duration))
    cmds: list[Command] = []
    for _ in range(4):
        cmds += [fwd] * side_steps + [turn] * (2 * strides)
    return cmds, "right", g


def _zigzag(
    g: GaitConfig,
    step_length: float = 0.2,
    per_stride_deg: float = 10.0,
    segments: tuple[int, ...] = (2, -4, 4, -2),
):
    g = g.replace(ssp_duration=0.95, dsp_duration=0.15)
    vx = step_length / g.step_duration
    wz = math.radians(per_stride_deg) / (2 * g.step_duration)
    cmds: list[Command] = []
    for seg in segments:
        cmds += [(vx, 0.0, math.copysign(wz, seg))] * (2 * abs(seg))
    return cmds, "left", g


PATHS: dict[str, Callable[..., tuple[list[Command], Side, GaitConfig]]] = {
    "straight": _straight,
    "backward": _backward,
    "side_left": lambda g, **kw: _side(+1.0, g, **kw),
    "side_right": lambda g, **kw: _side(-1.0, g, **kw),
    "turn_left": lambda g, **kw: _turn(+1.0, g, **kw),
    "turn_right": lambda g, **kw: _turn(-1.0, g, **kw),
    "square": _square,
    "zigzag": _zigzag,
}


#: the paths with a `steps` parameter, and its largest value (the walk CLI allows 600 s: fewer)
STEP_COUNT_PATHS = ("straight", "backward", "side_left", "side_right")
MAX_STEPS = 10000


def named_path(name: str, gait: GaitConfig | None = None, **params) -> NamedPath:
    """Build the named walk `name` (one of `PATHS`); `params` override its defaults."""
    if name not in PATHS:
        raise PlanningError(f"path: unknown path {name!r}; allowed: {', '.join(PATHS)}")
    gait = gait or GaitConfig()
    if "steps" in params:
        n = params["steps"]
        if name not in STEP_COUNT_PATHS:
            raise PlanningError(
                f"steps: only the paths {', '.join(STEP_COUNT_PATHS)} take a step count; "
                f"{name!r} does not"
            )
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, numbers.Integral):
            raise PlanningError(f"steps: expected an integer in [2, {MAX_STEPS}], got {n!r}")
        n = params["steps"] = int(n)
        if not 2 <= n <= MAX_STEPS:
            raise PlanningError(f"steps: expected an integer in [2, {MAX_STEPS}], got {n!r}")
    try:
        cmds, first, gait = PATHS[name](gait, **params)
    except TypeError as exc:
        raise PlanningError(f"path {name!r}: bad parameters {params} ({exc})") from exc
    left, right = start_pose(gait)
    steps = footsteps_from_commands(left, right, cmds, first, gait)
    return NamedPath(name, gait, left, right, steps, tuple(tuple(c) for c in cmds))


def path_command(commands: tuple[Command, ...], phase_index: int) -> Command:
    """The step command of a named walk in progress at a reference phase (`commands`:
    `NamedPath.commands`; `phase_index`: `ReferenceSample.phase_index`). Phase 1 is the start's
    double support, footstep j swings in phase 2j + 2 after the double support 2j + 1; before
    the walk it is the first command, after the last commanded step (0, 0, 0)."""
    j = max(int(phase_index) - 1, 0) // 2
    return tuple(commands[j]) if j < len(commands) else (0.0, 0.0, 0.0)
