"""ZMP way-points from footholds (docs/METHOD.md §6.4, decision D11).

In single support on a foot with centre `x_f` and heading `h`, the ZMP runs heel to toe from
`x_f - (d/2) h` to `x_f + (d/2) h` with `d = slope * dT_S`; the slope is applied to every SSP,
the first and the last included (D8). Double-support phases join the end of one SSP to the start
of the next; the first starts at the measured ZMP and the last ends at the midpoint of the feet.
"""

from __future__ import annotations

import math

from mahru_gym.walking.footsteps import Footstep

XY = tuple[float, float]


def ssp_waypoints(foot: Footstep, slope_m_s: float, ssp_duration_s: float) -> tuple[XY, XY]:
    """`(start, end)` ZMP way-points `(x, y)` [m] of a single support on `foot` (floats: the
    generator calls this for every horizon way-point)."""
    half = 0.5 * slope_m_s * ssp_duration_s
    hx, hy = half * math.cos(foot.yaw), half * math.sin(foot.yaw)
    return (foot.x - hx, foot.y - hy), (foot.x + hx, foot.y + hy)


def rest_waypoint(a: Footstep, b: Footstep) -> XY:
    """Final rest ZMP `(x, y)` [m]: midpoint of the two sole centres."""
    return 0.5 * (a.x + b.x), 0.5 * (a.y + b.y)
