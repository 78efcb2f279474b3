"""Named walks: straight, backward, side steps, turns in place, the paper's square and zigzag.

Every path starts from the feet side by side at the nominal width around the origin, heading +x,
and is built with the shared placement rule of `planner` (one step command per step, closing step
at the end). Decisions: the square's corners turn in place at the paper's 15 deg/stride (the paper
does not say whether its corners advance); the zigzag alternates heading segments of +2, -4, +4, -2
strides at 10 deg/stride with Ts 0.95 s, Td 0.15 s (paper Fig 13's timing).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from mahru_gym.config import check_optional_type, finite_float, is_integer, is_real, short_repr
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


def _amount(
    path: str, name: str, value, unit: str, positive: bool = False, other: str = ""
) -> float:
    """`value` as a float for the checks of parameter `name` of `path`: a real number (NumPy's
    too, not a bool), finite and >= 0 (> 0 if `positive`); `PlanningError` naming `name` and
    what is allowed otherwise (`other`: the path that goes the other way, for a negative one).
    The path keeps the given value for its arithmetic."""
    allowed = f"{'> 0' if positive else '>= 0'} {unit}"
    if not is_real(value):
        raise PlanningError(
            f"path {path!r}: {name}: expected a real number {allowed}, got {short_repr(value)}"
        )
    x = finite_float(value)
    if x is None:
        raise PlanningError(
            f"path {path!r}: {name} = {short_repr(value)}: expected a finite number {allowed}"
        )
    if x < 0 or (positive and x == 0):
        hint = f"; for the other direction use the path {other!r}" if other and x < 0 else ""
        raise PlanningError(
            f"path {path!r}: {name} = {short_repr(value)}: expected {allowed}{hint}"
        )
    return x


def _count(path: str, name: str, value) -> int:
    """A step count parameter: an int (NumPy's too, not a bool) in [0, MAX_STEPS]."""
    if not is_integer(value) or not 0 <= value <= MAX_STEPS:
        raise PlanningError(
            f"path {path!r}: {name}: expected an integer in [0, {MAX_STEPS}], got "
            f"{short_repr(value)}"
        )
    return int(value)


def _at_most(path: str, n_steps: float, what: str) -> None:
    """Refuse a walk of more than `MAX_STEPS` steps (`n_steps` may be a float, even inf)."""
    if not n_steps <= MAX_STEPS:
        raise PlanningError(
            f"path {path!r}: {what} would make {n_steps:.6g} steps; allowed at most {MAX_STEPS}"
        )


def _strides(ratio: float) -> float:
    """`round(ratio)`, the stride count of a turn; `ratio` itself where it is beyond any walk
    (it may be inf, which `round` refuses)."""
    return round(ratio) if ratio <= 2 * MAX_STEPS else ratio


def _straight(g: GaitConfig, steps: int = 10, step_length: float = 0.2):
    _amount("straight", "step_length", step_length, "m", other="backward")
    return [(step_length / g.step_duration, 0.0, 0.0)] * steps, "right", g


def _backward(g: GaitConfig, steps: int = 10, step_length: float = 0.15):
    _amount("backward", "step_length", step_length, "m", other="straight")
    return [(-step_length / g.step_duration, 0.0, 0.0)] * steps, "right", g


def _side(sign: float, g: GaitConfig, steps: int = 10, stride: float = 0.1):
    path, other = ("side_left", "side_right") if sign > 0 else ("side_right", "side_left")
    _amount(path, "stride", stride, "m", other=other)
    vy = sign * stride / (2 * g.step_duration)
    return [(0.0, vy, 0.0)] * steps, ("left" if sign > 0 else "right"), g


def _turn(sign: float, g: GaitConfig, angle_deg: float = 90.0, per_stride_deg: float = 22.5):
    path, other = ("turn_left", "turn_right") if sign > 0 else ("turn_right", "turn_left")
    angle = _amount(path, "angle_deg", angle_deg, "deg", other=other)
    per_stride = _amount(path, "per_stride_deg", per_stride_deg, "deg", positive=True)
    _at_most(
        path, 2 * _strides(angle / per_stride), "angle_deg / per_stride_deg (2 steps a stride)"
    )
    strides = max(1, round(angle_deg / per_stride_deg))
    wz = sign * math.radians(angle_deg / strides) / (2 * g.step_duration)
    return [(0.0, 0.0, wz)] * (2 * strides), ("left" if sign > 0 else "right"), g


def _square(
    g: GaitConfig, side_steps: int = 6, step_length: float = 0.2, per_stride_deg: float = 15.0
):
    n_side = _count("square", "side_steps", side_steps)
    _amount("square", "step_length", step_length, "m")
    per_stride = _amount("square", "per_stride_deg", per_stride_deg, "deg", positive=True)
    n_turn = 2 * _strides(90.0 / per_stride)
    _at_most("square", 4 * (n_side + n_turn), "side_steps and per_stride_deg")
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
    _amount("zigzag", "step_length", step_length, "m")
    _amount("zigzag", "per_stride_deg", per_stride_deg, "deg (the segments' signs set the turn)")
    if isinstance(segments, (str, bytes)) or not hasattr(segments, "__iter__"):
        raise PlanningError(
            f"path 'zigzag': segments: expected a sequence of integers (strides per heading "
            f"segment, signed: + turns left), got {short_repr(segments)}"
        )
    segments = tuple(segments)
    for seg in segments:
        if not is_integer(seg) or abs(seg) > MAX_STEPS:
            raise PlanningError(
                f"path 'zigzag': segments: expected integers in [-{MAX_STEPS}, {MAX_STEPS}], got "
                f"{short_repr(seg)}"
            )
    _at_most("zigzag", 2 * sum(abs(int(seg)) for seg in segments), "the segments")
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
    """Build the named walk `name` (one of `PATHS`); `params` override its defaults.

    Raises:
        PlanningError: for an unknown `name`, or parameters of the wrong type or out of range
            (named in the message).
    """
    if not isinstance(name, str):
        raise PlanningError(
            f"path: expected a path name (a string), one of {', '.join(PATHS)}; got "
            f"{type(name).__name__} {short_repr(name)}"
        )
    check_optional_type(gait, GaitConfig, "gait", PlanningError)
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
        if not is_integer(n):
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
    if len(steps) < 3:  # the generator's minimum (N >= 7 phases); a side walk has no closing step
        given = ", ".join(f"{k} = {v!r}" for k, v in params.items()) or "its defaults"
        raise PlanningError(
            f"path {name!r} with {given} makes {len(steps)} footsteps; the method needs at "
            "least 3 (more steps, or a larger angle_deg)"
        )
    return NamedPath(name, gait, left, right, steps, tuple(tuple(c) for c in cmds))


def path_command(commands: tuple[Command, ...], phase_index: int) -> Command:
    """The step command of a named walk in progress at a reference phase (`commands`:
    `NamedPath.commands`; `phase_index`: `ReferenceSample.phase_index`). Phase 1 is the start's
    double support, footstep j swings in phase 2j + 2 after the double support 2j + 1; before
    the walk it is the first command, after the last commanded step (0, 0, 0)."""
    j = max(int(phase_index) - 1, 0) // 2
    return tuple(commands[j]) if j < len(commands) else (0.0, 0.0, 0.0)
