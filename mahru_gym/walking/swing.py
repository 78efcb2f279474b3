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


def _min_jerk_at(s: float) -> tuple[float, float, float]:
    """`min_jerk` of one value, float arithmetic (the same expressions)."""
    s = min(max(s, 0.0), 1.0)
    s2 = s * s
    h = s2 * s * (10 - 15 * s + 6 * s2)
    return h, 30 * s2 * ((1 - s) * (1 - s)), 60 * s * (1 - s) * (1 - 2 * s)


def swing_at_floats(
    x0: float,
    y0: float,
    z0: float,
    yaw0: float,
    end: tuple[float, float, float, float],
    s: float,
    duration_s: float,
    height_m: float,
    delay: float,
) -> tuple[list[float], list[float], list[float]]:
    """`swing_at` from floats to lists of floats (the reference's per-tick path)."""
    d0 = end[0] - x0
    d1 = end[1] - y0
    d2 = end[2] - z0
    d3 = wrap_angle(end[3] - yaw0)
    span = 1.0 - 2.0 * delay
    hh, dhh, ddhh = _min_jerk_at((s - delay) / span)
    hv, dhv, ddhv = _min_jerk_at(s)
    sc = min(max(s, 0.0), 1.0)
    # array `x**2` is `x*x`; array `x**3` is numpy's pow, not Python's: keep the array path's bits
    bump = 64 * float(_POW(sc, 3)) * float(_POW(1 - sc, 3))
    dbump = 192 * (sc * sc) * ((1 - sc) * (1 - sc)) * (1 - 2 * sc)
    ddbump = 384 * sc * (1 - sc) * (5 * sc * sc - 5 * sc + 1)
    v_scale, a_scale = span * duration_s, (span * duration_s) ** 2
    pos = [x0 + d0 * hh, y0 + d1 * hh, z0 + d2 * hv + height_m * bump, yaw0 + d3 * hh]
    vel = [
        d0 * dhh / v_scale,
        d1 * dhh / v_scale,
        (d2 * dhv + height_m * dbump) / duration_s,
        d3 * dhh / v_scale,
    ]
    acc = [
        d0 * ddhh / a_scale,
        d1 * ddhh / a_scale,
        (d2 * ddhv + height_m * ddbump) / duration_s**2,
        d3 * ddhh / a_scale,
    ]
    return pos, vel, acc


_POW = np.power


def swing_at(
    start: np.ndarray, end: np.ndarray, s: float, duration_s: float, height_m: float, delay: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`swing_trajectory` at one normalised time `s`: position, velocity, acceleration (4,) each,
    in float arithmetic (a controller reads one sample per tick)."""
    x0, y0, z0, yaw0 = (float(v) for v in start)
    pos, vel, acc = swing_at_floats(
        x0, y0, z0, yaw0, tuple(float(v) for v in end), s, duration_s, height_m, delay
    )
    return np.array(pos), np.array(vel), np.array(acc)
