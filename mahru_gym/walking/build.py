"""Shortcuts that wire footsteps, generator and reference together."""

from __future__ import annotations

import numpy as np

from mahru_gym.config import check_optional_type, is_real, short_repr
from mahru_gym.errors import ConfigError
from mahru_gym.walking.config import FootstepLimits, GaitConfig, WalkingConfig
from mahru_gym.walking.footsteps import Footstep, FootstepList
from mahru_gym.walking.generator import PatternGenerator
from mahru_gym.walking.paths import NamedPath, named_path, start_pose
from mahru_gym.walking.planner import VelocityFootstepPlanner
from mahru_gym.walking.reference import WalkingReference


def reference_from_footsteps(
    gait: GaitConfig,
    start_left: Footstep,
    start_right: Footstep,
    footsteps: list[Footstep],
    limits: FootstepLimits | None = None,
    com_xy: np.ndarray | None = None,
    zmp_xy: np.ndarray | None = None,
    t_start: float = 0.0,
) -> WalkingReference:
    """A reference for an explicit, validated footstep list (raises `FootstepError`; and
    `ConfigError` for a gait that contradicts the limits, `WalkingConfig`'s checks)."""
    limits = limits or FootstepLimits()
    WalkingConfig(gait, limits)
    source = FootstepList(start_left, start_right, footsteps, limits, gait.step_width)
    gen = PatternGenerator(gait, source, com_xy=com_xy, zmp_xy=zmp_xy, t_start=t_start)
    return WalkingReference(gen)


def reference_for_path(
    name: str,
    gait: GaitConfig | None = None,
    limits: FootstepLimits | None = None,
    t_start: float = 0.0,
    **params,
) -> WalkingReference:
    """A reference for a named path (`paths.PATHS`); the path may override the gait timing."""
    return reference_of_path(named_path(name, gait, **params), limits, t_start)


def reference_of_path(
    path: NamedPath, limits: FootstepLimits | None = None, t_start: float = 0.0
) -> WalkingReference:
    """A reference for a built named walk (`paths.named_path`), on the path's own gait."""
    return reference_from_footsteps(
        path.gait, path.start_left, path.start_right, path.footsteps, limits, t_start=t_start
    )


def _velocity_command(command) -> tuple:
    """`command` as a tuple of 3 real numbers (NumPy's too, not bools); `ConfigError` naming
    `command` otherwise. The values are kept as given (the planner checks they are finite)."""
    allowed = "(vx, vy, yaw_rate): 3 real numbers [m/s, m/s, rad/s]"
    if isinstance(command, (str, bytes)):
        raise ConfigError(f"command: expected {allowed}, got the string {short_repr(command)}")
    try:
        values = tuple(command)
    except TypeError:
        raise ConfigError(f"command: expected {allowed}, got {short_repr(command)}") from None
    if len(values) != 3:
        raise ConfigError(f"command: expected {allowed}, got {len(values)} values")
    for v, axis in zip(values, ("vx", "vy", "yaw_rate"), strict=True):
        if not is_real(v):
            raise ConfigError(f"command: {axis} = {short_repr(v)}; expected {allowed}")
        try:
            float(v)
        except OverflowError:
            raise ConfigError(
                f"command: {axis} = {short_repr(v)} is beyond a float; expected {allowed}"
            ) from None
    return values


def reference_for_velocity(
    command: tuple[float, float, float],
    gait: GaitConfig | None = None,
    limits: FootstepLimits | None = None,
    start_left: Footstep | None = None,
    start_right: Footstep | None = None,
    t_start: float = 0.0,
) -> WalkingReference:
    """A reference driven online by velocity commands `(vx, vy, yaw_rate)` [m/s, m/s, rad/s].

    The footstep source is a `VelocityFootstepPlanner` (`reference.generator.source`): change the
    command with `set_command`, end the walk with `request_stop`. The start feet default to the
    named paths' start pose (side by side at the nominal width around the origin, heading +x).
    A command beyond the step limits is clipped by the planner's documented rule
    (`planner.clipped` says so).

    Raises:
        ConfigError: for a `command` that is not 3 real numbers, a `gait`, `limits` or start
            foot of the wrong type, or only one of `start_left` and `start_right`.
        FootstepError: start feet that are not a left and a right foot in a feasible stance
            (`footsteps.check_start_feet`, as `FootstepList` checks them).
    """
    command = _velocity_command(command)
    check_optional_type(gait, GaitConfig, "gait")
    check_optional_type(limits, FootstepLimits, "limits")
    check_optional_type(start_left, Footstep, "start_left")
    check_optional_type(start_right, Footstep, "start_right")
    if (start_left is None) != (start_right is None):
        raise ConfigError(
            "start_left, start_right: give both start feet or neither (the default start pose)"
        )
    gait, limits = gait or GaitConfig(), limits or FootstepLimits()
    WalkingConfig(gait, limits)  # the gait against the limits (ConfigError)
    if start_left is None or start_right is None:
        start_left, start_right = start_pose(gait)
    planner = VelocityFootstepPlanner(gait, limits, start_left, start_right, command)
    return WalkingReference(PatternGenerator(gait, planner, t_start=t_start))
