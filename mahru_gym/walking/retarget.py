"""Retargeting a swing foot in flight (the foothold residual).

A landing moved while its foot swings gets a smooth correction added to the swing trajectory:
for each change `delta` (x, y) [m] made at swing fraction `s_k`, the horizontal position gains
`delta * h(u)`, `u = (s - s_k) / (s_end - s_k)` clipped to [0, 1], with the quintic
`h(u) = 10u^3 - 15u^4 + 6u^5` (h = h' = h'' = 0 at u = 0, h = 1, h' = h'' = 0 at u = 1). So
position, velocity and acceleration stay continuous at the change, and the foot reaches the new
landing at `s_end` (the end of the swing's horizontal motion), landing vertically as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SwingChange:
    """A landing change of `delta_xy` (2,) [m] at swing fraction `s_start` of phase `phase`,
    for the foot on `side`, blended in until fraction `s_end`."""

    phase: int
    side: str
    s_start: float
    s_end: float
    delta_xy: tuple[float, float]


def blend(u: np.ndarray | float):
    """`h(u), h'(u), h''(u)` of the quintic blend, u clipped to [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    u2 = u * u
    h = u2 * u * (10.0 - 15.0 * u + 6.0 * u2)
    hd = 30.0 * u2 * (1.0 - 2.0 * u + u2)
    hdd = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2)
    return h, hd, hdd


def correction(changes: list[SwingChange], s, duration_s: float):
    """Summed horizontal correction at swing fraction(s) `s`: position, velocity [m/s] and
    acceleration [m/s^2], each of shape (2,) for a float `s` or (M, 2) for an array."""
    s = np.asarray(s, dtype=float)
    pos = np.zeros(s.shape + (2,))
    vel = np.zeros_like(pos)
    acc = np.zeros_like(pos)
    for c in changes:
        span = c.s_end - c.s_start
        h, hd, hdd = blend((s - c.s_start) / span)
        d = np.asarray(c.delta_xy)
        k = 1.0 / (span * duration_s)
        pos += np.multiply.outer(h, d)
        vel += np.multiply.outer(hd * k, d)
        acc += np.multiply.outer(hdd * k * k, d)
    return pos, vel, acc


def correction_floats(changes: list[SwingChange], s: float, duration_s: float) -> list[float]:
    """`correction` at one float swing fraction as `[px, py, vx, vy, ax, ay]`: the same float
    expressions in the same order, bit for bit (tests/test_foothold.py compares them), without
    numpy (the reference's per-tick path: a landing re-read every policy step during a swing
    leaves tens of changes)."""
    px = py = vx = vy = ax = ay = 0.0
    for c in changes:
        span = c.s_end - c.s_start
        u = (s - c.s_start) / span
        u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
        u2 = u * u
        h = u2 * u * (10.0 - 15.0 * u + 6.0 * u2)
        hd = 30.0 * u2 * (1.0 - 2.0 * u + u2)
        hdd = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2)
        dx, dy = c.delta_xy
        k = 1.0 / (span * duration_s)
        hk = hd * k
        hkk = hdd * k * k
        px += h * dx
        py += h * dy
        vx += hk * dx
        vy += hk * dy
        ax += hkk * dx
        ay += hkk * dy
    return [px, py, vx, vy, ax, ay]
