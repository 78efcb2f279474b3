"""Capture-point bounds of the linear inverted pendulum (LIPM) on an impulsive push.

With CoM height z_c and `omega = sqrt(g / z_c)`, the capture point `xi = c + c_dot / omega`
obeys `xi_dot = omega (xi - p)` with p the ZMP, which must stay in the support polygon P.
An impulse J [N s] on the total mass m shifts xi by `J / (m omega)` along its direction u.

- Without a new contact, the robot can come to rest iff xi is in P (p = xi holds it; from outside
  P every admissible p drives it further out). The largest shift along u is the distance from xi
  to P's boundary along the ray `xi + s u` ("ankle" bound, `d0`).
- A new support P' from time tau on (the next touchdown) captures a larger shift: with p on P's
  boundary where the ray leaves it, xi stays on the ray and `s(t) = d0 + (s(0) - d0) e^(omega t)`;
  it is captured iff `s(tau) <= d1`, the ray's exit distance from P'. So the largest shift is
  `d0 + (d1 - d0) e^(-omega tau)` ("one-step" bound, Koolen et al. 2012, N-step capturability,
  along one direction). Later steps add terms smaller by `e^(-omega T_step)` and are left out.

These are necessary conditions for any controller that only moves the ZMP and the landing of the
next step (the residual's ankle, CoM and foothold corrections): they ignore the angular momentum a
torso push adds, the push's duration and the joint torque limits. A controller that survives more
than the bound uses something the LIPM leaves out; one far below it has room to improve.
"""

from __future__ import annotations

import math

import numpy as np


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
    return float(np.min(slack[out] / rate[out]))


def one_step_shift(d0: float, d1: float, omega: float, tau_s: float) -> float:
    """Largest capture-point shift [m] along a ray that the current support (exit distance d0)
    and a new support from `tau_s` on (exit distance d1, same ray) capture (module doc)."""
    if tau_s < 0.0:
        raise ValueError(f"tau_s: must be >= 0, got {tau_s}")
    return d0 + max(d1 - d0, 0.0) * math.exp(-omega * tau_s)


def impulse_of_shift(shift_m: float, mass_kg: float, omega: float) -> float:
    """Impulse [N s] on the total mass that shifts the capture point by `shift_m` [m]."""
    return mass_kg * omega * shift_m
