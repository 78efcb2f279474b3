"""Typed configs of the walking layer: gait timing/shape and footstep limits.

Field names are those of the JSON/YAML inputs (`configs/walking.yaml`, the `gait` block of a
footstep file). Ranges are enforced by `mahru_gym.config.from_mapping`; `WalkingConfig` also
checks that gait and limits fit together.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from mahru_gym.config import from_mapping, spec, validate
from mahru_gym.errors import ConfigError


@dataclass(frozen=True)
class GaitConfig:
    """Gait of the pattern generator (docs/METHOD.md §1.2, §4.2-§4.6, §6.4). Units: m, s, m/s."""

    com_height: float = spec(0.65, 0.3, 1.2, "m", "CoM height z_c above the ZMP plane")
    ssp_duration: float = spec(0.8, 0.3, 2.0, "s", "single-support duration Ts")
    dsp_duration: float = spec(0.2, 0.05, 1.0, "s", "interior double-support duration Td")
    first_dsp_duration: float = spec(1.0, 0.6, 2.0, "s", "lengthened first DSP (paper: 0.6-2.0 s)")
    last_dsp_duration: float = spec(1.0, 0.6, 2.0, "s", "lengthened last DSP (paper: 0.6-2.0 s)")
    zmp_slope: float = spec(0.0, 0.0, 0.5, "m/s", "heel-to-toe ZMP speed in single support")
    ssp_weight: float = spec(100.0, 0.0, 1e6, "", "WLS weight of SSPs", open_lo=True)
    dsp_weight: float = spec(1.0, 0.0, 1e6, "", "WLS weight of DSPs", open_lo=True)
    equal_waypoint_fix_duration: float = spec(
        1.0, 0.0, 3.0, "s", "T_fix of the >=3-equal-way-point remedy (§6.1); 0 turns it off"
    )
    step_width: float = spec(0.18, 0.12, 0.30, "m", "nominal lateral distance of the sole centres")
    swing_height: float = spec(
        0.05,
        0.01,
        0.15,
        "m",
        "swing-foot apex above the line of its ends; at least 0.01 m (a foot that is not lifted "
        "scuffs the ground and the robot falls); below about 0.045 m the swinging foot can touch "
        "the stance foot on fast turning walks (docs/METHOD.md section 6.5)",
    )
    swing_horizontal_delay: float = spec(
        0.1, 0.0, 0.3, "", "fraction of the SSP at each end with vertical-only swing motion"
    )
    gravity: float = spec(9.81, 9.0, 10.5, "m/s^2", "gravity")

    def __post_init__(self) -> None:
        validate(self)

    @property
    def step_duration(self) -> float:
        """Duration of one step (one SSP plus one DSP) [s]."""
        return self.ssp_duration + self.dsp_duration

    def replace(self, **changes: Any) -> GaitConfig:
        """A validated copy with some fields changed."""
        return from_mapping(GaitConfig, {**dataclasses.asdict(self), **changes})


@dataclass(frozen=True)
class FootstepLimits:
    """Kinematic limits of one step, in the frame of the stance foot (x forward, y to the left)."""

    max_step_forward: float = spec(
        0.30, 0.0, 0.6, "m", "swing-foot advance ahead of the stance foot"
    )
    max_step_backward: float = spec(
        0.20, 0.0, 0.6, "m", "swing-foot position behind the stance foot"
    )
    max_side_step: float = spec(
        0.15, 0.0, 0.4, "m", "lateral distance beyond the nominal step width"
    )
    min_step_width: float = spec(0.14, 0.0, 0.4, "m", "smallest lateral distance of sole centres")
    max_turn: float = spec(0.40, 0.0, 1.0, "rad", "|yaw of swing foot - yaw of stance foot|")
    foot_length: float = spec(0.22, 0.05, 0.5, "m", "sole length (matches the MJCF)")
    foot_width: float = spec(0.12, 0.03, 0.3, "m", "sole width (matches the MJCF)")
    min_foot_clearance: float = spec(
        0.01, 0.0, 0.1, "m", "smallest gap between the two sole rectangles"
    )
    max_step_height: float = spec(
        0.15, 0.0, 0.5, "m", "|ground height z of the landing - z of the stance foot|"
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class WalkingConfig:
    """The `configs/walking.yaml` file: gait plus footstep limits, validated as a whole.

    Besides the ranges of each key, the gait and the limits must not contradict each other (checked
    on construction, `ConfigError` naming the keys): the nominal stance, soles side by side at
    `gait.step_width`, must be an allowed lateral distance (`limits.min_step_width <=
    gait.step_width`) and keep `limits.min_foot_clearance` between the soles (`gait.step_width -
    limits.foot_width`), and a turn in place by `limits.max_turn` at that width must not make the
    soles (`limits.foot_length` x `limits.foot_width`) overlap, and the heel-to-toe ZMP travel of
    a single support (`gait.zmp_slope * gait.ssp_duration`) must fit on the sole
    (`limits.foot_length`).
    """

    gait: GaitConfig = dataclasses.field(default_factory=GaitConfig)
    limits: FootstepLimits = dataclasses.field(default_factory=FootstepLimits)

    def __post_init__(self) -> None:
        if not isinstance(self.gait, GaitConfig) or not isinstance(self.limits, FootstepLimits):
            raise ConfigError("WalkingConfig: expected a GaitConfig and a FootstepLimits")
        g, lim = self.gait, self.limits
        if lim.min_step_width > g.step_width:
            raise ConfigError(
                f"limits.min_step_width = {lim.min_step_width} m is larger than gait.step_width = "
                f"{g.step_width} m; the nominal stance must be an allowed lateral distance "
                "(need min_step_width <= step_width)"
            )
        if g.step_width - lim.foot_width < lim.min_foot_clearance - 1e-12:
            raise ConfigError(
                f"limits.foot_width = {lim.foot_width} m leaves a gap of "
                f"{g.step_width - lim.foot_width:.3f} m between soles side by side at "
                f"gait.step_width = {g.step_width} m; need step_width - foot_width >= "
                f"limits.min_foot_clearance = {lim.min_foot_clearance} m"
            )
        travel = g.zmp_slope * g.ssp_duration  # the heel-to-toe way-points' distance
        if travel > lim.foot_length + 1e-12:
            raise ConfigError(
                f"gait.zmp_slope = {g.zmp_slope} m/s over gait.ssp_duration = {g.ssp_duration} s "
                f"moves the ZMP {travel:.3f} m heel to toe, beyond the sole "
                f"(limits.foot_length = {lim.foot_length} m): the way-points would lie off the "
                "foot; need zmp_slope * ssp_duration <= foot_length (docs/METHOD.md §12.3: up to "
                "0.125 m/s at 0.8 s keeps the ZMP within 0.05 m of the foot centre)"
            )
        from mahru_gym.walking.footsteps import turn_in_place_gap  # footsteps imports this module

        gap = turn_in_place_gap(lim, g.step_width, lim.max_turn)
        if gap <= 0:
            raise ConfigError(
                f"limits.foot_length = {lim.foot_length} m with limits.max_turn = {lim.max_turn} "
                f"rad: soles side by side at gait.step_width = {g.step_width} m overlap "
                f"(gap {gap:.3f} m) when turned by max_turn; shorten foot_length, lower max_turn "
                "or widen step_width"
            )


def load_walking_config(data: dict[str, Any] | None) -> WalkingConfig:
    """Validate a mapping with optional `gait` and `limits` sections."""
    return from_mapping(WalkingConfig, data)
