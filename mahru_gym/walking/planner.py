"""Footsteps from velocity commands (omni-directional) and the placement rule shared with paths.

Placement rule (one step): a *centre frame* (x, y, yaw) between the feet advances once per step,
and the landing foot is put at `centre + (0, +-step_width/2)` in the new centre frame. For a step
command `(vx, vy, yaw_rate)` and step duration `T = Ts + Td` the centre moves, in its own frame, by

* `dx = vx T` on every step;
* `dy = 2 vy T` on steps of the *leading* foot (the left foot for vy > 0), 0 on the others;
* `dyaw = 2 yaw_rate T` on steps of the leading foot (the left foot for yaw_rate > 0), 0 otherwise,

so the feet never cross: the foot on the side of the motion opens first and the other one
closes. Without turning the mean velocity is the command. With a yaw rate, each step translates
before it turns, so the heading (the feet's mean yaw) leads the direction of travel by about
`yaw_rate T / 2`: in the heading frame the walk gains a lateral velocity of about
`-vx yaw_rate T / 2` (-0.022 m/s at (0.2, 0, 0.2); docs/METHOD.md §6.2 has the measured table
and the fix that was not adopted).

Clipping rule for velocity commands (documented, never silent: `VelocityFootstepPlanner.clipped`):
each component is clipped to the range implied by the step limits, `vx` in
`[-max_step_backward/T, max_step_forward/T]`, `|vy| <= max_side_step/(2T)`,
`|yaw_rate| <= max_turn/(2T)`. Combined turning and translation can still put a landing outside
the limits relative to the stance foot: its `(dx, lateral, dyaw)` in the stance frame is then
clipped to the limits (counted in `VelocityFootstepPlanner.clipped_steps`), and if it still comes
closer than `min_foot_clearance` to the stance foot it is pushed outward along the stance foot's
lateral axis until the gap is met. The floor is level: each landing is at the height of the stance
sole it steps from (`z`, 0 on the env's ground). Explicit footsteps are never clipped: they are
validated and rejected with a `FootstepError` (`footsteps.FootstepList`).
"""

from __future__ import annotations

import math

from mahru_gym.config import finite_float, short_repr
from mahru_gym.errors import ConfigError, FootstepError
from mahru_gym.walking.config import FootstepLimits, GaitConfig
from mahru_gym.walking.footsteps import (
    Footstep,
    Side,
    check_start_feet,
    clear_by_lateral_axis,
    foot_gap,
    mean_heading,
    other_side,
    start_feet,
    wrap_angle,
)

Pose2 = tuple[float, float, float]  # (x [m], y [m], yaw [rad])


def compose(frame: Pose2, dx: float, dy: float, dyaw: float) -> Pose2:
    """`frame (+) (dx, dy, dyaw)`: translate in the frame's own axes, then rotate."""
    x, y, yaw = frame
    c, s = math.cos(yaw), math.sin(yaw)
    return x + c * dx - s * dy, y + s * dx + c * dy, wrap_angle(yaw + dyaw)


def command_bounds(
    limits: FootstepLimits, gait: GaitConfig
) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """`(lo, hi)` of `vx` [m/s], `vy` [m/s] and `yaw_rate` [rad/s] that the step limits allow
    (module doc): velocity commands are clipped to these ranges."""
    t = gait.step_duration
    return (
        (-limits.max_step_backward / t, limits.max_step_forward / t),
        (-limits.max_side_step / (2 * t), limits.max_side_step / (2 * t)),
        (-limits.max_turn / (2 * t), limits.max_turn / (2 * t)),
    )


def check_command(
    command, limits: FootstepLimits, gait: GaitConfig, field: str = "command"
) -> None:
    """A `ConfigError` naming `field`, the component and its range if a command `(vx, vy,
    yaw_rate)` lies outside `command_bounds` (for callers that refuse instead of clipping)."""
    bounds = command_bounds(limits, gait)
    for v, axis, (lo, hi) in zip(command, ("vx", "vy", "yaw_rate"), bounds, strict=True):
        if not lo - 1e-9 <= float(v) <= hi + 1e-9:
            raise ConfigError(
                f"{field}: {axis} = {v} is beyond the step limits; allowed [{lo:g}, {hi:g}]"
            )


def step_increment(
    command: tuple[float, float, float], side: Side, step_duration: float
) -> tuple[float, float, float]:
    """Centre-frame increment `(dx, dy, dyaw)` of a step of foot `side` (module doc)."""
    vx, vy, wz = command
    lead_y = (vy > 0) == (side == "left")
    lead_yaw = (wz > 0) == (side == "left")
    return (
        vx * step_duration,
        2 * vy * step_duration if lead_y else 0.0,
        2 * wz * step_duration if lead_yaw else 0.0,
    )


def place_foot(centre: Pose2, side: Side, step_width: float, z: float = 0.0) -> Footstep:
    """The sole of `side` at its nominal place in the centre frame, at height `z` [m]."""
    x, y, yaw = compose(centre, 0.0, step_width / 2 if side == "left" else -step_width / 2, 0.0)
    return Footstep(side, x, y, yaw, z)


def start_centre(left: Footstep, right: Footstep) -> Pose2:
    """Centre frame of two start feet: midpoint, mean heading."""
    yaw = mean_heading(left.yaw, right.yaw)
    return (left.x + right.x) / 2, (left.y + right.y) / 2, wrap_angle(yaw)


def footsteps_from_commands(
    start_left: Footstep,
    start_right: Footstep,
    commands: list[tuple[float, float, float]],
    first_swing: Side,
    gait: GaitConfig,
    close: bool = True,
) -> list[Footstep]:
    """Landings for one step command each (no clipping); optionally a closing step at the end.

    The closing step puts the last swing foot beside the other at the nominal width; it is added
    only when the feet are not already side by side. The floor is level: each landing is at
    the height of the sole it steps from (the other foot's).
    """
    centre = start_centre(start_left, start_right)
    side = first_swing
    steps: list[Footstep] = []
    stance = start_right if first_swing == "left" else start_left
    last_inc = (1.0, 0.0, 0.0)
    for cmd in commands:
        last_inc = step_increment(cmd, side, gait.step_duration)
        centre = compose(centre, *last_inc)
        stance = place_foot(centre, side, gait.step_width, stance.z)
        steps.append(stance)
        side = other_side(side)
    if close and (not steps or any(abs(v) > 1e-12 for v in last_inc)):
        steps.append(place_foot(centre, side, gait.step_width, stance.z))
    return steps


class VelocityFootstepPlanner:
    """Footstep source driven by `(vx, vy, yaw_rate)` commands that may change at any time.

    Velocities are in the centre frame (x forward, y left) [m/s, m/s, rad/s]. A new command or a
    stop request replaces every landing that is not committed yet; committed landings (the swing
    target of the next single support, fixed when the phase before it is planned, and all
    before it) never change.
    """

    def __init__(
        self,
        gait: GaitConfig,
        limits: FootstepLimits,
        start_left: Footstep,
        start_right: Footstep,
        command: tuple[float, float, float] = (0.0, 0.0, 0.0),
        first_swing: Side | None = None,
        min_steps: int = 3,
    ) -> None:
        # as `FootstepList` refuses them (crossed, overlapping or too distant feet)
        check_start_feet(start_left, start_right, limits, gait.step_width)
        self.gait, self.limits, self.min_steps = gait, limits, min_steps
        self.clipped = False
        self.clipped_steps = 0
        self._clip_flags: list[bool] = []  # per landing of `_steps`: clipped when planned
        self._command = self._clip(command)
        if first_swing is None:
            vx, vy, wz = self._command
            lead = vy if abs(vy) > 1e-12 else wz
            first_swing = "left" if lead > 1e-12 else "right"
        self._first, self._stance = start_feet(start_left, start_right, first_swing)
        self._first_swing: Side = first_swing
        self._centres: list[Pose2] = [start_centre(start_left, start_right)]
        self._steps: list[Footstep] = []
        self._closing: list[bool] = []
        self._committed = 0
        self._stopping = False
        self._final = False  # stop planned: no landing will ever be added

    # -- commands -------------------------------------------------------------------------------
    def _clip(self, command: tuple[float, float, float]) -> tuple[float, float, float]:
        if isinstance(command, (str, bytes)):
            command = (command,)  # refused below, not read character by character
        try:
            command = tuple(command)
        except TypeError:
            command = (command,)
        if len(command) != 3 or not all((finite_float(c) is not None) for c in command):
            raise FootstepError(
                f"command: expected finite (vx, vy, yaw_rate), 3 real numbers, got "
                f"{short_repr(command)}"
            )
        bounds = command_bounds(self.limits, self.gait)
        out = tuple(min(max(float(c), lo), hi) for c, (lo, hi) in zip(command, bounds, strict=True))
        self.clipped = out != tuple(float(c) for c in command)
        return out  # type: ignore[return-value]

    @property
    def command(self) -> tuple[float, float, float]:
        """The current (clipped) command [m/s, m/s, rad/s]."""
        return self._command

    def set_command(self, vx: float, vy: float, yaw_rate: float) -> tuple[float, float, float]:
        """Change the command; returns the clipped command actually used."""
        if self._stopping:
            raise FootstepError("command: the walk is stopping; start a new walk to move again")
        self._command = self._clip((vx, vy, yaw_rate))
        self._truncate()
        return self._command

    def request_stop(self) -> None:
        """End the walk as soon as possible: one closing step after the committed ones.

        The closing landings are planned at once and the list is then final: committing them
        later (the generator does when it plans the stop) never adds landings.
        """
        if self._stopping:
            return
        self._truncate()
        self._stopping = True
        while len(self._steps) <= self._committed or len(self._steps) < self.min_steps:
            self._extend()
        self._final = True

    @property
    def committed(self) -> int:
        """Number of landings fixed for good (the frontier `move_landing` may still move)."""
        return self._committed

    @property
    def stopping(self) -> bool:
        """Whether a stop was requested (no landing moves any more)."""
        return self._stopping

    def move_landing(self, j: int, x: float, y: float) -> tuple[Footstep, bool]:
        """Move landing `j` (the committed frontier: the target of the swing under way, or of
        the coming one) to `(x, y)` [m, world], clipped by the documented rule in the frame of
        its stance foot; the uncommitted landings after it are re-planned from the moved one.

        Returns the landing used and whether it was clipped.
        """
        if self._stopping:
            raise FootstepError("move_landing: the walk is stopping")
        if j != self._committed or j < 1 or j > len(self._steps):
            raise FootstepError(
                f"move_landing: landing {j} is not the committed frontier ({self._committed})"
            )
        old = self._steps[j - 1]
        stance = self._stance_of(j)
        before = self.clipped_steps
        wanted = Footstep(old.side, float(x), float(y), old.yaw, old.z)
        foot = self._keep_clear(stance, self._clip_step(stance, wanted))
        clipped = self.clipped_steps > before or (foot.x, foot.y) != (wanted.x, wanted.y)
        self.clipped_steps = before  # a clipped residual is reported by the caller, not counted
        self._clip_flags[j - 1] = clipped  # the landing as it stands now
        cx, cy, cyaw = self._centres[j]
        self._centres[j] = (cx + foot.x - old.x, cy + foot.y - old.y, cyaw)
        self._steps[j - 1] = foot
        self._truncate()
        return foot, clipped

    def _truncate(self) -> None:
        k = self._committed
        del self._steps[k:], self._closing[k:], self._centres[k + 1 :], self._clip_flags[k:]

    @property
    def clipped_landings(self) -> int:
        """How many of the walk's landings as planned now were clipped to the limits
        (`clipped_steps` also counts the clips of landings planned ahead and re-planned since)."""
        return sum(self._clip_flags)

    # -- FootstepSource -------------------------------------------------------------------------
    @property
    def first_moving_start(self) -> Footstep:
        return self._first

    @property
    def stance_start(self) -> Footstep:
        return self._stance

    def commit(self, j: int) -> None:
        while len(self._steps) < j:
            if self._extend() is None:
                raise FootstepError(f"commit: landing {j} does not exist")
        self._committed = max(self._committed, j)

    def get(self, j: int) -> Footstep | None:
        while len(self._steps) < j:
            if self._extend() is None:
                return None
        return self._steps[j - 1] if j >= 1 else None

    def _side(self, j: int) -> Side:
        return self._first_swing if j % 2 == 1 else other_side(self._first_swing)

    def _stance_of(self, j: int) -> Footstep:
        if j == 1:
            return self._stance
        return self._steps[j - 2]

    def _extend(self) -> Footstep | None:
        j = len(self._steps) + 1
        if self._final:
            return None
        cmd = (0.0, 0.0, 0.0) if self._stopping else self._command
        side = self._side(j)
        inc = step_increment(cmd, side, self.gait.step_duration)
        centre = compose(self._centres[-1], *inc)
        stance = self._stance_of(j)
        before = self.clipped_steps
        wanted = place_foot(centre, side, self.gait.step_width, stance.z)  # a level floor
        foot = self._keep_clear(stance, self._clip_step(stance, wanted))
        self._steps.append(foot)
        self._centres.append(centre)
        self._closing.append(self._stopping or all(abs(v) < 1e-12 for v in cmd))
        self._clip_flags.append(self.clipped_steps > before)
        return foot

    def _clip_step(self, stance: Footstep, foot: Footstep) -> Footstep:
        """Clip the landing's `(dx, lateral, dyaw)` in the stance frame to the limits."""
        lim = self.limits
        dx, dy, dyaw = foot.relative_to(stance)
        sign = 1.0 if foot.side == "left" else -1.0
        cdx = min(max(dx, -lim.max_step_backward), lim.max_step_forward)
        lat = min(max(sign * dy, lim.min_step_width), self.gait.step_width + lim.max_side_step)
        cyaw = min(max(dyaw, -lim.max_turn), lim.max_turn)
        if max(abs(cdx - dx), abs(sign * lat - dy), abs(cyaw - dyaw)) < 1e-9:
            return foot  # within the limits (up to rounding)
        self.clipped_steps += 1
        x, y, yaw = compose((stance.x, stance.y, stance.yaw), cdx, sign * lat, cyaw)
        return Footstep(foot.side, x, y, yaw, foot.z)

    def _keep_clear(self, stance: Footstep, foot: Footstep) -> Footstep:
        """Push `foot` outward in the stance frame until the sole gap is met (module doc)."""
        sign = 1.0 if foot.side == "left" else -1.0
        c, s = math.cos(stance.yaw), math.sin(stance.yaw)
        for _ in range(200):
            if clear_by_lateral_axis(stance, foot, self.limits) or (
                foot_gap(stance, foot, self.limits) >= self.limits.min_foot_clearance
            ):
                return foot
            foot = Footstep(
                foot.side, foot.x - s * sign * 0.002, foot.y + c * sign * 0.002, foot.yaw, foot.z
            )
        raise FootstepError("command: could not place a landing clear of the stance foot")
