"""Baseline: ZMP preview control of Kajita et al. (2003), the method the paper argues against.

Cart-table model per horizontal axis, state `x = [c, c', c'']`, input the CoM jerk `u`, output
the ZMP `p = c - (z_c / g) c''`, discretised at `dt`. The servo with integral action (Katayama)
minimises `sum Qe e^2 + R u^2` with `e = p - p_ref`, using the reference `preview_s` ahead:

    u(k) = -Gi sum_{i<=k} e(i) - Gx x(k) - sum_{j=1..NL} Gd(j) p_ref(k + j)

It tracks the same way-point ZMP reference (piecewise linear through `P_i` at the boundary times
`t_i`) that the analytical generator interpolates, so both can be compared point by point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from mahru_gym.walking.lipm import GRAVITY


@dataclass(frozen=True)
class PreviewGains:
    """Discrete model and gains. `gd` (NL,) are the preview gains for `p_ref(k+1..k+NL)`."""

    dt: float
    com_height: float
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    gi: float
    gx: np.ndarray
    gd: np.ndarray

    @property
    def n_preview(self) -> int:
        return len(self.gd)


def preview_gains(
    com_height: float,
    dt: float,
    preview_s: float = 1.6,
    q_e: float = 1.0,
    r: float = 1e-6,
    gravity: float = GRAVITY,
) -> PreviewGains:
    """Optimal preview-servo gains from the discrete algebraic Riccati equation.

    Args:
        com_height: z_c [m].
        dt: control period [s].
        preview_s: preview horizon [s] (Kajita: 1.6 s).
        q_e: weight of the ZMP error; r: weight of the jerk (Kajita: 1, 1e-6).
    """
    a = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    b = np.array([[dt**3 / 6], [dt * dt / 2], [dt]])
    c = np.array([[1.0, 0.0, -com_height / gravity]])
    at = np.block([[np.eye(1), c @ a], [np.zeros((3, 1)), a]])
    bt = np.vstack([c @ b, b])
    it = np.array([[1.0], [0.0], [0.0], [0.0]])
    qt = np.zeros((4, 4))
    qt[0, 0] = q_e
    p = scipy.linalg.solve_discrete_are(at, bt, qt, np.array([[r]]))
    denom = r + (bt.T @ p @ bt).item()
    k = (bt.T @ p @ at) / denom
    gi, gx = float(k[0, 0]), k[0, 1:].copy()
    ac = at - bt @ k
    xl = -ac.T @ p @ it
    n = round(preview_s / dt)
    gd = np.empty(n)
    gd[0] = -gi
    for j in range(1, n):
        gd[j] = (bt.T @ xl).item() / denom
        xl = ac.T @ xl
    return PreviewGains(dt, com_height, a, b, c[0], gi, gx, gd)


class PreviewController:
    """The preview servo for both horizontal axes, stepped one control period at a time."""

    def __init__(self, gains: PreviewGains, com_xy: np.ndarray, zmp_xy: np.ndarray | None = None):
        self.gains = gains
        self.x = np.zeros((3, 2))
        self.x[0] = com_xy
        self.err_sum = np.zeros(2)
        p = self.zmp()
        self.err_sum = np.zeros(2) if zmp_xy is None else p - np.asarray(zmp_xy)  # usually 0
        self.jerk = np.zeros(2)

    def zmp(self) -> np.ndarray:
        """Current model ZMP (2,) [m]."""
        return self.gains.c @ self.x

    def step(self, zmp_ref_window: np.ndarray) -> np.ndarray:
        """Advance one period.

        Args:
            zmp_ref_window: `p_ref(k), p_ref(k+1), ..., p_ref(k+NL)` (NL+1, 2) [m], the reference
                as known now (it may change between calls: a sudden footstep change).

        Returns:
            The applied jerk (2,) [m/s^3].
        """
        g = self.gains
        self.err_sum += self.zmp() - zmp_ref_window[0]
        u = -g.gi * self.err_sum - g.gx @ self.x - g.gd @ zmp_ref_window[1:]
        self.x = g.a @ self.x + g.b @ u[None, :]
        self.jerk = u
        return u


def waypoint_reference(
    times: np.ndarray, boundary_times: np.ndarray, waypoints: np.ndarray
) -> np.ndarray:
    """The way-point ZMP reference at `times` (M,): piecewise linear through `(t_i, P_i)`,
    held constant outside. `waypoints` (N+1, 2) -> (M, 2) [m]."""
    return np.stack([np.interp(times, boundary_times, waypoints[:, a]) for a in range(2)], axis=1)


def run_preview(
    gains: PreviewGains,
    reference_at,
    t_end: float,
    com_xy: np.ndarray,
    t_start: float = 0.0,
) -> dict[str, np.ndarray]:
    """Run the preview servo from rest over `[t_start, t_end]`.

    Args:
        reference_at: `f(k_now, times) -> (M, 2)`: the ZMP reference for `times` as known at
            control tick `k_now` (lets a caller change the plan online).

    Returns:
        arrays `t`, `com`, `com_vel`, `com_acc`, `com_jerk` (M, 2) and `zmp` (M, 2).
    """
    dt = gains.dt
    n = int(round((t_end - t_start) / dt)) + 1
    ctl = PreviewController(gains, com_xy)
    out = {k: np.empty((n, 2)) for k in ("com", "com_vel", "com_acc", "com_jerk", "zmp")}
    ts = t_start + dt * np.arange(n)
    offsets = dt * np.arange(gains.n_preview + 1)
    for k in range(n):
        out["com"][k], out["com_vel"][k], out["com_acc"][k] = ctl.x
        out["zmp"][k] = ctl.zmp()
        out["com_jerk"][k] = ctl.step(reference_at(k, ts[k] + offsets))
    out["t"] = ts
    return out
