"""ZMP way-points from footholds (PATTERN_SPEC §8.3, decision D11).

In single support on a foot with centre `x_f` and heading `h`, the ZMP runs heel to toe from
`x_f - (d/2) h` to `x_f + (d/2) h` with `d = slope * dT_S`; the slope is applied to every SSP,
the first and the last included (D8). Double-support phases join the end of one SSP to the start
of the next; the first starts at the measured ZMP and the last ends at the midpoint of the feet.
"""

from __future__ import annotations

import numpy as np

from mahru_gym.walking.footsteps import Footstep


def ssp_waypoints(
    foot: Footstep, slope_m_s: float, ssp_duration_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """`(start, end)` ZMP way-points (2,) [m] of a single support on `foot`."""
    half = 0.5 * slope_m_s * ssp_duration_s * foot.heading
    return foot.xy - half, foot.xy + half


def rest_waypoint(a: Footstep, b: Footstep) -> np.ndarray:
    """Final rest ZMP (2,) [m]: midpoint of the two sole centres."""
    return 0.5 * (a.xy + b.xy)
