"""Capture-point bounds of the linear inverted pendulum (LIPM) on an impulsive push.

With CoM height z_c and `omega = sqrt(g / z_c)`, the capture point `xi = c + c_dot / omega`
obeys `xi_dot = omega (xi - p)` with p the ZMP, which must stay in the support polygon P.
An impulse J [N s] on the total mass m shifts xi by `J / (m omega)` along its direction u.

- Without a new contact, the robot can come to rest iff xi is in P (p = xi holds it; from outside
  P every admissible p drives it further out). The largest shift along u is the distance from xi
  to P's boundary along the ray `xi + s u` ("ankle" bound, `d0`).
- A new support P' from time tau on (the next touchdown): with any ZMP history in P until tau,
  `xi(tau) = e^(omega tau) xi(0) - (e^(omega tau) - 1) p_bar` with `p_bar` a weighted mean of the
  ZMP, so a point in P; the robot is captured iff `xi(tau)` is in P'. So the capturable
  capture points are the Minkowski sum `(1 - a) P + a P'`, `a = e^(-omega tau)`
  (`one_step_polygon`), and the largest shift along u is the ray's exit distance from it
  (Koolen et al. 2012, N-step capturability, one step). `one_step_shift`, the ZMP held on the
  ray (`d0 + (d1 - d0) a`), is the part of that set on the ray only: it can be much smaller,
  since a ZMP at a corner off the ray steers xi toward the new support's far corner. Later steps
  add terms smaller by `e^(-omega T_step)` (about 0.02 at the paper's timing) and are left out.

Under the LIPM with an instantaneous push through the CoM these are the largest capturable
impulses for a controller that only moves the ZMP and the next landing. The protocol's push
differs both ways: a constant force over D seconds counts as an instantaneous impulse of
`J (1 - e^(-omega D)) / (omega D)` (0.83 J at 0.1 s: the bounds x 1.21 where the push ends
before the touchdown), and a push at the torso, above the CoM, adds angular momentum the LIPM
leaves out (worth a factor between 1 and about 1.4 against the robot; docs/METHOD.md §14).
"""

from __future__ import annotations

import math

import numpy as np

from mahru_gym.walking.support import convex_hull


def capture_point(com_xy: np.ndarray, com_vel_xy: np.ndarray, omega: float) -> np.ndarray:
    """Instantaneous capture point (2,) [m] of a CoM position (2,) [m] and velocity (2,) [m/s]."""
    return np.asarray(com_xy, float)[:2] + np.asarray(com_vel_xy, float)[:2] / omega


def ray_exit_distance(point: np.ndarray, polygon: np.ndarray, direction: np.ndarray) -> float:
    """Distance [m] along the unit `direction` (2,) from `point` (2,) to the boundary of a convex
    counter-clockwise `polygon` (K, 2). Negative when the point is outside the polygon on the
    ray's side (the ray would have to go back), so that `shift <= distance` stays the capture
    condition. Raises ValueError for a degenerate polygon or a zero direction."""
    poly = np.asarray(polygon, float)
    u = np.asarray(direction, float)
    if poly.ndim != 2 or poly.shape[0] < 3 or poly.shape[1] != 2:
        raise ValueError(f"polygon: expected (K >= 3, 2) vertices, got shape {poly.shape}")
    norm = math.hypot(u[0], u[1])
    if norm < 1e-12:
        raise ValueError("direction: must be a nonzero (2,) vector")
    u = u / norm
    p = np.asarray(point, float)[:2]
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)  # outward for CCW
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    slack = np.einsum("ij,ij->i", normals, poly - p)  # >= 0 on each edge's inner side
    rate = normals @ u
    out = rate > 1e-12
    if not np.any(out):
        raise ValueError("polygon: unbounded along direction (not a closed CCW polygon)")
    hi = float(np.min(slack[out] / rate[out]))  # where the ray's line leaves the polygon
    back = rate < -1e-12
    lo = float(np.max(slack[back] / rate[back])) if np.any(back) else -math.inf
    side = ~(out | back)  # edges parallel to the ray: the line is on their inner side or not
    if lo > hi + 1e-12 or np.any(slack[side] < -1e-12):
        return -math.inf  # the ray's line misses the polygon: no shift along it captures
    return hi


def one_step_polygon(current: np.ndarray, new: np.ndarray, omega: float, tau_s: float):
    """The capture points (a convex CCW polygon) from which the LIPM is captured by a ZMP in the
    support polygon `current` until `tau_s` and in `new` (convex, CCW) after it: the Minkowski
    sum `(1 - a) current + a new`, `a = e^(-omega tau_s)` (module doc)."""
    if tau_s < 0.0:
        raise ValueError(f"tau_s: must be >= 0, got {tau_s}")
    a = math.exp(-omega * tau_s)
    p, q = np.asarray(current, float), np.asarray(new, float)
    return convex_hull(((1.0 - a) * p[:, None, :] + a * q[None, :, :]).reshape(-1, 2))


def one_step_shift(d0: float, d1: float, omega: float, tau_s: float) -> float:
    """Largest capture-point shift [m] along a ray that the current support (exit distance d0)
    and a new support from `tau_s` on (exit distance d1, same ray) capture with the ZMP held on
    the ray (module doc): a lower estimate of the exit distance of `one_step_polygon`."""
    if tau_s < 0.0:
        raise ValueError(f"tau_s: must be >= 0, got {tau_s}")
    return d0 + max(d1 - d0, 0.0) * math.exp(-omega * tau_s)


def impulse_of_shift(shift_m: float, mass_kg: float, omega: float) -> float:
    """Impulse [N s] on the total mass that shifts the capture point by `shift_m` [m]."""
    return mass_kg * omega * shift_m
