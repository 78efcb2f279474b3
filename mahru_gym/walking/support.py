"""Support polygons of the real soles and the distance of a ZMP outside them."""

from __future__ import annotations

import math

import numpy as np

from mahru_gym.walking.footsteps import SOLE_CORNER_SIGNS, Footstep, sole_corners
from mahru_gym.walking.phase import Support


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2) of points (M, 2), counter-clockwise (Andrew's monotone chain)."""
    pts = np.unique(np.round(points, 12), axis=0)
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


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
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    side = np.einsum("ij,ij->i", point - polygon, normals)
    if np.all(side <= 0):
        return float(side.max())
    best = np.inf
    for a, e in zip(polygon, edges, strict=True):
        t = np.clip(np.dot(point - a, e) / np.dot(e, e), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(point - (a + t * e))))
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
    hl, hw = 0.5 * length, 0.5 * width
    if support == Support.LEFT:
        return _rect_distance(px, py, *left, hl, hw)
    if support == Support.RIGHT:
        return _rect_distance(px, py, *right, hl, hw)
    pts = []
    for x, y, yaw in (left, right):
        c, s = math.cos(yaw), math.sin(yaw)
        for sx, sy in SOLE_CORNER_SIGNS:
            pts.append((x + sx * hl * c - sy * hw * s, y + sx * hl * s + sy * hw * c))
    hull = _hull_floats(pts)
    n = len(hull)
    inside_depth = -math.inf
    outside = False
    for i in range(n):
        ax, ay = hull[i]
        bx, by = hull[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        norm = math.hypot(ex, ey)
        side = ((px - ax) * ey - (py - ay) * ex) / norm  # outward normal (ey, -ex) of a CCW hull
        if side > 0.0:
            outside = True
        inside_depth = max(inside_depth, side)
    if not outside:
        return inside_depth
    best = math.inf
    for i in range(n):
        ax, ay = hull[i]
        bx, by = hull[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        t = min(max(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        best = min(best, math.hypot(px - ax - t * ex, py - ay - t * ey))
    return best


def _hull_floats(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """`convex_hull` on a list of float pairs (counter-clockwise, monotone chain)."""
    pts = sorted({(round(x, 12), round(y, 12)) for x, y in points})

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
