"""The residual action map: a policy action in [-1, 1] -> offsets on the nominal gait.

Action order (the env's contract): `[com_x, com_y, left_ankle_pitch, left_ankle_roll,
right_ankle_pitch, right_ankle_roll]`, then `[foothold_x, foothold_y]` with the foothold residual,
then `[gait_rate]` with the timing residual, then `[torso_pitch, torso_roll]` with the torso
residual. The CoM offset is in the heading frame (x forward, y left) [m]; the ankle offsets are
added to the servo targets [rad]; the foothold offset [m] is in the stance-sole frame; the gait
rate is the pattern's playback rate, `1 + timing * a` (the reference clock runs that much faster
than the simulated one: shorter or longer steps, with the pattern's own footholds and ZMP
way-points); the torso offset [rad] turns the IK's pelvis-orientation target about the heading
frame's y axis (pitch, positive leans forward) and then its x axis (roll, positive leans right),
with the CoM task held: the upper body's rotation, the "hip strategy" of push recovery.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mahru_gym.frozen import filled
from mahru_gym.robot.names import ACTUATED_JOINTS

ANKLE_NAMES = ("left_ankle_pitch", "left_ankle_roll", "right_ankle_pitch", "right_ankle_roll")
#: indices of the ankle servos in the 34-vector of actuators (ctrl order)
ANKLE_CTRL = np.array([ACTUATED_JOINTS.index(n) for n in ANKLE_NAMES])
ACTION_NAMES = ("com_x", "com_y", *ANKLE_NAMES)
FOOTHOLD_NAMES = ("foothold_x", "foothold_y")
TIMING_NAMES = ("gait_rate",)
TORSO_NAMES = ("torso_pitch", "torso_roll")


def action_names(foothold: bool, timing: bool, torso: bool = False) -> tuple[str, ...]:
    """The action vector's names, in order, for the residuals switched on."""
    return (
        ACTION_NAMES
        + (FOOTHOLD_NAMES if foothold else ())
        + (TIMING_NAMES if timing else ())
        + (TORSO_NAMES if torso else ())
    )


@dataclass(frozen=True)
class ResidualScales:
    """Offsets at |action| = 1."""

    com_m: float = 0.03
    ankle_pitch_rad: float = 0.1
    ankle_roll_rad: float = 0.1
    foothold_m: float = 0.1
    timing: float = 0.5  # gait-rate change at |action| = 1 (rate in [1 - timing, 1 + timing])
    torso_rad: float = 0.1  # pelvis pitch and roll offset at |action| = 1

    def vector(self, foothold: bool, timing: bool = False, torso: bool = False) -> np.ndarray:
        base = [self.com_m, self.com_m, *(self.ankle_pitch_rad, self.ankle_roll_rad) * 2]
        return np.array(
            base
            + ([self.foothold_m] * 2 if foothold else [])
            + ([self.timing] if timing else [])
            + ([self.torso_rad] * 2 if torso else [])
        )


@dataclass(frozen=True)
class Residual:
    """Physical offsets of one action.

    Attributes:
        com_heading_m: CoM offset (2,) in the heading frame [m].
        ankle_rad: ankle offsets (4,) in `ANKLE_NAMES` order [rad].
        foothold_m: landing offset (2,) in the stance-sole frame [m], or None.
        time_rate: the pattern's playback rate (1: the paper's timing).
        torso_rad: pelvis (pitch, roll) offset (2,) in the heading frame [rad], or None.
    """

    com_heading_m: np.ndarray
    ankle_rad: np.ndarray
    foothold_m: np.ndarray | None
    time_rate: float = 1.0
    torso_rad: np.ndarray | None = None


def deadband(action: np.ndarray, width: float) -> np.ndarray:
    """Soft dead band (shrinkage) of an action: 0 where |a| <= width, else a shrunk by width
    toward 0, `sign(a) (|a| - width)`; continuous, so a residual fades in without a jump. The
    largest output is 1 - width."""
    return np.sign(action) * np.maximum(np.abs(action) - width, 0.0)


def scale_action(
    action: np.ndarray,
    scales: np.ndarray,
    foothold: bool,
    timing: bool = False,
    torso: bool = False,
) -> Residual:
    """Map an action (n,) in [-1, 1] (already clipped) to physical offsets; `scales` is
    `ResidualScales.vector(foothold, timing, torso)`."""
    x = action * scales
    n = 6 + 2 * foothold + timing + 2 * torso
    if len(x) != n:
        raise ValueError(
            f"action: expected {n} values (foothold {foothold}, timing {timing}, torso {torso}),"
            f" got {len(x)}"
        )
    k = 6 + 2 * foothold  # the gait rate's index, if any
    rate = 1.0 + float(x[k]) if timing else 1.0
    return filled(  # without the frozen dataclass's (slower) __init__: once per env step
        Residual,
        com_heading_m=x[0:2],
        ankle_rad=x[2:6],
        foothold_m=x[6:8] if foothold else None,
        time_rate=rate,
        torso_rad=x[n - 2 : n] if torso else None,
    )


def ctrl_offset(ankle_rad: np.ndarray, n_ctrl: int = len(ACTUATED_JOINTS)) -> np.ndarray:
    """The 34-vector of servo-target offsets with the ankle entries set."""
    out = np.zeros(n_ctrl)
    out[ANKLE_CTRL] = ankle_rad
    return out
