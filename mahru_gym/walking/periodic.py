"""Periodic step module (docs/METHOD.md §4.1, paper eq 8 corrected): the seed of the first step.

It assumes the stride made of phases 3 (D), 4 (S), 5 (D), 6 (S) repeats forever, with cubic ZMP in
the double-support phases and straight lines in single support, and returns the boundary state
`X_3` that the start transient must reach. The 6x6 system is block triangular and is solved in
closed form (no least squares; the paper's "WLS" wording does not apply here: docs/METHOD.md
§5.1, E13).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mahru_gym.walking import lipm


@dataclass(frozen=True)
class PeriodicSeed:
    """Result of the periodic module, per axis (trailing dimension).

    Attributes:
        x2: state `X_2` at the start of phase 3 (2, n_axes).
        x3: state `X_3` at the end of phase 3 (2, n_axes).
        zmp_vel_t3: ZMP velocity at `t_3`, equal to `alpha_4` (n_axes,) [m/s].
        beta: coefficients `[b4, b3, b2, b1]` of phases 3..6 (4, 4, n_axes).
    """

    x2: np.ndarray
    x3: np.ndarray
    zmp_vel_t3: np.ndarray
    beta: np.ndarray


def cubic_dsp(dt: float, p_start, p_end, v_start, v_end) -> tuple[np.ndarray, np.ndarray]:
    """`(b3, b2)` of a cubic ZMP from `p_start` to `p_end` with end velocities (METHOD.md §4.1)."""
    e1 = p_end - p_start - v_start * dt
    e2 = v_end - v_start
    return (e2 * dt - 2 * e1) / dt**3, (3 * e1 - e2 * dt) / dt**2


def periodic_seed(omega: float, durations: np.ndarray, waypoints: np.ndarray) -> PeriodicSeed:
    """Solve the periodic module.

    Args:
        omega: LIPM frequency [1/s].
        durations: `dT_3, dT_4, dT_5, dT_6` (4,) [s]: D, S, D, S.
        waypoints: `P_2..P_6` (5, n_axes) [m].
    """
    dt3, dt4, dt5, dt6 = (float(d) for d in durations)
    p2, p3, p4, p5, p6 = np.asarray(waypoints, dtype=float)
    a4 = (p4 - p3) / dt4
    a6 = (p6 - p5) / dt6
    b33, b32 = cubic_dsp(dt3, p2, p3, a6, a4)
    b53, b52 = cubic_dsp(dt5, p4, p5, a4, a6)
    zeros = np.zeros_like(a4)
    beta = np.stack(
        [
            np.stack([zeros, b33, b32, a6]),
            np.stack([zeros, zeros, zeros, a4]),
            np.stack([zeros, b53, b52, a4]),
            np.stack([zeros, zeros, zeros, a6]),
        ]
    )
    a = lipm.transition_a
    b = lipm.transition_b
    drive = (
        a(omega, dt4 + dt5 + dt6) @ b(omega, dt3) @ beta[0]
        + a(omega, dt5 + dt6) @ b(omega, dt4) @ beta[1]
        + a(omega, dt6) @ b(omega, dt5) @ beta[2]
        + b(omega, dt6) @ beta[3]
    )
    total = omega * (dt3 + dt4 + dt5 + dt6)
    c, s = np.cosh(total), np.sinh(total)
    inv_a_minus_i = np.array([[c - 1, -s], [-s, c - 1]]) / (2 - 2 * c)
    x2 = inv_a_minus_i @ (-drive)
    # One step of iterative refinement against the phase-by-phase propagation the generator
    # uses: the closed form's rounding, amplified by the stride's e^(omega T) (about 2400 here),
    # left a one-stride residual |X_6 - X_2| of about 1e-10 (P7 asks < 1e-10); after it, ~1e-13.
    x = x2
    for k, dt in enumerate((dt3, dt4, dt5, dt6)):
        x = lipm.propagate(omega, dt, x, beta[k])
    x2 = x2 - inv_a_minus_i @ (x - x2)
    x3 = lipm.propagate(omega, dt3, x2, beta[0])
    return PeriodicSeed(x2=x2, x3=x3, zmp_vel_t3=a4, beta=beta)
