"""Support polygons of the real soles and the distance of a ZMP outside them."""

from __future__ import annotations

import numpy as np

from mahru_gym.walking.footsteps import Footstep, sole_corners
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
