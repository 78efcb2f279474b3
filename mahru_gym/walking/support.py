"""Support polygons of the real soles and the distance of a ZMP outside them."""

from __future__ import annotations

import functools
import math

import numpy as np

from mahru_gym.walking.footsteps import Footstep, sole_corner_points, sole_corners
from mahru_gym.walking.phase import Support


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2) of points (M, 2), counter-clockwise (Andrew's monotone chain)."""
    pts = np.unique(np.round(points, 12), axis=0)
    if len(pts) <= 2:
        return pts
    return np.array(_monotone_chain(pts.tolist()))


def _monotone_chain(pts: list) -> list:
    """Counter-clockwise hull of >= 3 distinct points (x, y) sorted by x, then y; collinear
    edge points dropped."""

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def support_polygon(
    left: Footstep, right: Footstep, support: Support, length: float, width: float
) -> np.ndarray:
    """Support polygon (K, 2) [m]: one sole in single support, the hull of both in double."""
    if support == Support.LEFT:
        return sole_corners(left, length, width)
    if support == Support.RIGHT:
        return sole_corners(right, length, width)
    both = np.vstack([sole_corners(left, length, width), sole_corners(right, length, width)])
    return convex_hull(both)


def signed_distance_outside(point: np.ndarray, polygon: np.ndarray) -> float:
    """Distance [m] of `point` (2,) outside a convex CCW polygon; negative inside (depth)."""
    return _polygon_distance(float(point[0]), float(point[1]), np.asarray(polygon).tolist())


def _polygon_distance(px: float, py: float, poly: list) -> float:
    """`signed_distance_outside` on float pairs: inside, the largest signed edge distance (minus
    the depth); outside, the distance to the nearest edge segment."""
    n = len(poly)
    depth = -math.inf
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        side = ((px - ax) * ey - (py - ay) * ex) / math.hypot(ex, ey)  # outward normal (ey, -ex)
        depth = max(depth, side)
    if depth <= 0.0:
        return depth
    best = math.inf
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        t = min(max(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        best = min(best, math.hypot(px - ax - t * ex, py - ay - t * ey))
    return best


def _rect_distance(px: float, py: float, x: float, y: float, yaw: float, hl: float, hw: float):
    """Signed distance [m] of (px, py) outside a sole rectangle centred at (x, y) with yaw and
    half sizes hl, hw (negative inside: minus the depth to the nearest edge)."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = px - x, py - y
    du = abs(c * dx + s * dy) - hl
    dv = abs(-s * dx + c * dy) - hw
    if du <= 0.0 and dv <= 0.0:
        return max(du, dv)
    return math.hypot(max(du, 0.0), max(dv, 0.0))


def support_distance(
    point: tuple[float, float],
    left: tuple[float, float, float],
    right: tuple[float, float, float],
    support: Support,
    length: float,
    width: float,
) -> float:
    """`signed_distance_outside(point, support_polygon(...))` in float arithmetic [m], for
    per-step use (the env's reward and observation): the feet are (x, y, yaw) [m, m, rad].
    Single support is the closed form for a rectangle; double support the hull of both soles.
    Tested equal to the polygon functions to 1e-12."""
    px, py = float(point[0]), float(point[1])
    if support == Support.LEFT:
        return _rect_distance(px, py, *left, 0.5 * length, 0.5 * width)
    if support == Support.RIGHT:
        return _rect_distance(px, py, *right, 0.5 * length, 0.5 * width)
    lf = (float(left[0]), float(left[1]), float(left[2]))  # hashable, whatever the sequence
    rt = (float(right[0]), float(right[1]), float(right[2]))
    return _polygon_distance(px, py, _double_support_hull(lf, rt, float(length), float(width)))


@functools.lru_cache(maxsize=16)
def _double_support_hull(
    left: tuple[float, float, float], right: tuple[float, float, float], length: float, width: float
) -> tuple:
    """The hull of both soles (`support_distance`), cached: the soles stand still through a
    double support, so an env computes it once there instead of every step (about 30 us)."""
    pts = sole_corner_points(*left, length, width) + sole_corner_points(*right, length, width)
    return tuple(_monotone_chain(sorted({(round(x, 12), round(y, 12)) for x, y in pts})))


def planned_zmp_outside(
    arrays: dict[str, np.ndarray], length: float, width: float, max_points: int = 200_000
) -> tuple[float, float]:
    """The largest distance [m] of the planned ZMP outside the planned support polygon over a
    sampled walk (`WalkingReference.sample_arrays`: `t`, `zmp`, `support`, `left_foot`,
    `right_foot`), and its time [s]; negative: inside everywhere, by that much at the closest.
    The generator assumes its way-points reachable (docs/METHOD.md §6.4) and never checks this;
    gait settings beyond the soles (fast steps, a steep `zmp_slope`, extreme WLS weights) put
    the ZMP outside. At most `max_points` samples, evenly strided, are checked."""
    n = len(arrays["t"])
    step = max(1, -(-n // max_points))
    worst, t_worst = -math.inf, math.nan
    zmp, sup, lf, rf, t = (
        arrays[k][::step] for k in ("zmp", "support", "left_foot", "right_foot", "t")
    )
    rows = zip(zmp.tolist(), sup.tolist(), lf.tolist(), rf.tolist(), t.tolist(), strict=True)
    for z, s, l4, r4, tk in rows:
        d = support_distance(
            z, (l4[0], l4[1], l4[3]), (r4[0], r4[1], r4[3]), Support(s), length, width
        )
        if d > worst:
            worst, t_worst = d, tk
    return worst, t_worst


def zmp_outside_note(arrays: dict[str, np.ndarray], length: float, width: float) -> str | None:
    """The CLIs' note where the planned ZMP of a sampled walk leaves the planned soles
    (`planned_zmp_outside`): None within 1 mm of them."""
    outside_m, t_s = planned_zmp_outside(arrays, length, width)
    if outside_m <= 1e-3:
        return None
    return (
        f"note: the planned ZMP leaves the planned support polygon by up to "
        f"{outside_m * 100:.1f} cm (at t = {t_s:.2f} s): the gait settings ask for more than the "
        "soles allow (fast steps, a short double support, a steep zmp_slope, extreme WLS "
        "weights, a far start offset); a robot cannot walk this pattern"
    )
