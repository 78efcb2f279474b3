"""Swing-foot trajectories between two footholds.

Normalised time `s = tau / Ts` in [0, 1]. The vertical motion is the min-jerk blend of the two
ground heights plus a lift bump `h * 64 s^3 (1 - s)^3` (apex `h` at s = 0.5). The horizontal
position and the yaw follow a min-jerk blend over `[delay, 1 - delay]`, so the foot leaves and
touches the ground vertically. Position, velocity and acceleration are all zero-velocity and
zero-acceleration at lift-off and touch-down (C2 with the stance phases).
"""

from __future__ import annotations

import numpy as np

from mahru_gym.walking.footsteps import wrap_angle


def min_jerk(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`h(s) = 10 s^3 - 15 s^4 + 6 s^5` and its first two derivatives in s, s clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    s2 = s * s
    return (
        s2 * s * (10 - 15 * s + 6 * s2),
        30 * s2 * (1 - s) ** 2,
        60 * s * (1 - s) * (1 - 2 * s),
    )


def swing_trajectory(
    start: np.ndarray,
    end: np.ndarray,
    s: np.ndarray,
    duration_s: float,
    height_m: float,
    delay: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Swing foot `[x, y, z, yaw]` at normalised times `s` (M,).

    Args:
        start, end: `[x, y, z, yaw]` (4,) at lift-off and touch-down [m, rad].
        s: normalised times in [0, 1] (M,).
        duration_s: swing (single-support) duration [s].
        height_m: lift above the line joining the two ground heights [m].
        delay: fraction of the swing at each end with vertical-only motion, in [0, 0.5).

    Returns:
        position, velocity and acceleration, each (M, 4) [m, m/s, m/s^2; rad, rad/s, rad/s^2].
    """
    s = np.atleast_1d(np.asarray(s, dtype=float))
    delta = end - start
    delta[3] = wrap_angle(float(delta[3]))
    span = 1.0 - 2.0 * delay
    hh, dhh, ddhh = min_jerk((s - delay) / span)
    hv, dhv, ddhv = min_jerk(s)
    sc = np.clip(s, 0.0, 1.0)
    bump = 64 * sc**3 * (1 - sc) ** 3
    dbump = 192 * sc**2 * (1 - sc) ** 2 * (1 - 2 * sc)
    ddbump = 384 * sc * (1 - sc) * (5 * sc * sc - 5 * sc + 1)
    pos = np.empty((len(s), 4))
    vel = np.empty_like(pos)
    acc = np.empty_like(pos)
    for k in (0, 1, 3):
        pos[:, k] = start[k] + delta[k] * hh
        vel[:, k] = delta[k] * dhh / (span * duration_s)
        acc[:, k] = delta[k] * ddhh / (span * duration_s) ** 2
    pos[:, 2] = start[2] + delta[2] * hv + height_m * bump
    vel[:, 2] = (delta[2] * dhv + height_m * dbump) / duration_s
    acc[:, 2] = (delta[2] * ddhv + height_m * ddbump) / duration_s**2
    return pos, vel, acc
