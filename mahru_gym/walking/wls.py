"""Constrained weighted least squares over M consecutive quartic ZMP phases (docs/METHOD.md §3).

`QP(M)` finds the ZMP coefficients of M phases that pass through the way-points, are C1 at the
internal boundaries, start and end with given ZMP velocities and drive the LIPM from a start state
to a target state, while minimising `1/2 sum_k w_k int (p' - alpha_k)^2`.

Numerics follow docs/METHOD.md §3.1: time-normalised unknowns `a_kj = b_kj dT_k^j`, dynamic rows
in divergent / convergent (u, s) form with exponential scaling, unit max-norm rows, and a direct
LU solve of the KKT system (never `W^-1` of raw coefficients). For fixed timings the map from the
right-hand side to the solution is linear and is factorised once: `KktOperator` holds the inverse
of the scaled KKT matrix, and `kkt_operator` caches operators by (omega, durations, weights).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.linalg

from mahru_gym.errors import PlanningError
from mahru_gym.walking import lipm

Q1 = lipm.cost_q(1.0)  # normalised cost matrix Q(1), cond 7.0e3
_ONES = np.ones(4)
_G1 = np.array([4.0, 3.0, 2.0, 1.0])


@dataclass(frozen=True, eq=False)
class KktOperator:
    """Factorised `QP(M)` for fixed timings; `solve` is a matrix product.

    Attributes:
        omega: LIPM frequency [1/s].
        durations: phase durations (M,) [s].
        weights: phase weights (M,) (only ratios matter).
        inverse: inverse of the scaled KKT matrix (6M+3, 6M+3).
        phi: scaled constraint matrix in normalised unknowns (2M+3, 4M).
        row_scale: factor applied to each constraint row (2M+3,).
        scale: normalisation `beta = scale * a` per unknown (4M,).
        e_total: `exp(-omega sum dT)`, derived.
    """

    omega: float
    durations: np.ndarray
    weights: np.ndarray
    inverse: np.ndarray
    phi: np.ndarray
    row_scale: np.ndarray
    scale: np.ndarray
    e_total: float = field(init=False)
    _dts_col: np.ndarray = field(init=False, repr=False)
    _wts_col: np.ndarray = field(init=False, repr=False)
    _row_scale_col: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "e_total", float(np.exp(-self.omega * self.durations.sum())))
        object.__setattr__(self, "_dts_col", self.durations[:, None])
        object.__setattr__(self, "_wts_col", self.weights[:, None])
        object.__setattr__(self, "_row_scale_col", self.row_scale[:, None])

    @property
    def n_phases(self) -> int:
        return len(self.durations)

    def rhs(
        self,
        waypoints: np.ndarray,
        x_start: np.ndarray,
        v_start: np.ndarray,
        x_target: np.ndarray,
        v_target: np.ndarray,
    ) -> np.ndarray:
        """Right-hand side of the scaled KKT system (6M+3, n_axes). Shapes as in `solve`."""
        m = self.n_phases
        waypoints = np.asarray(waypoints, dtype=float)
        dp = waypoints[1:] - waypoints[:-1]  # (M, A)
        out = np.empty((6 * m + 3, waypoints.shape[1]))
        # U^T in normalised unknowns: alpha_k w_k, four times per phase
        out[: 4 * m].reshape(m, 4, -1)[:] = ((dp / self._dts_col) * self._wts_col)[:, None, :]
        xi = out[4 * m :]
        e = self.e_total  # dynamic rows in (u, s) form: e u_f - u_s and s_f - e s_s
        (c_s, v_s), (c_f, v_f) = x_start.tolist(), x_target.tolist()
        xi[0] = [e * (a + b) - (c + d) for a, b, c, d in zip(c_f, v_f, c_s, v_s, strict=True)]
        xi[1] = [(a - b) - e * (c - d) for a, b, c, d in zip(c_f, v_f, c_s, v_s, strict=True)]
        xi[2 : 2 + m] = dp
        xi[2 + m] = v_start
        xi[3 + m : 2 + 2 * m] = 0.0
        xi[2 + 2 * m] = v_target
        xi *= self._row_scale_col
        return out

    def solve(
        self,
        waypoints: np.ndarray,
        x_start: np.ndarray,
        v_start: np.ndarray,
        x_target: np.ndarray,
        v_target: np.ndarray,
        n_out: int | None = None,
    ) -> np.ndarray:
        """Solve `QP(M)`.

        Args:
            waypoints: `P_0..P_M` (M+1, n_axes) [m].
            x_start: start state `[omega (c - P_0), c']` (2, n_axes).
            v_start: start ZMP velocity (n_axes,) [m/s].
            x_target: target state at the block end (2, n_axes).
            v_target: end ZMP velocity (n_axes,) [m/s].
            n_out: return only the first `n_out` phases (default all).

        Returns:
            `beta` (n_out, 4, n_axes): raw coefficients `[b4, b3, b2, b1]` per phase.
        """
        k = self.n_phases if n_out is None else n_out
        rhs = self.rhs(waypoints, x_start, v_start, x_target, v_target)
        a = self.inverse[: 4 * k] @ rhs
        return (a * self.scale[: 4 * k, None]).reshape(k, 4, -1)


def build_operator(
    omega: float, durations: tuple[float, ...], weights: tuple[float, ...]
) -> KktOperator:
    """Assemble and factorise the scaled KKT system of `QP(M)` (uncached)."""
    dts = np.asarray(durations, dtype=float)
    wts = np.asarray(weights, dtype=float)
    m = len(dts)
    if m < 1 or len(wts) != m:
        raise PlanningError("durations and weights must have the same length >= 1")
    if np.any(dts <= 0) or np.any(wts <= 0):
        raise PlanningError(f"durations and weights must be > 0, got {dts}, {wts}")
    n = 4 * m
    scale = np.concatenate([dt ** -np.arange(4, 0, -1.0) for dt in dts])
    w_mat = np.zeros((n, n))
    for k in range(m):
        w_mat[4 * k : 4 * k + 4, 4 * k : 4 * k + 4] = wts[k] / dts[k] * Q1
    t_end = np.cumsum(dts)
    t_total = t_end[-1]
    phi = np.zeros((2 * m + 3, n))
    for k in range(m):
        bk = lipm.transition_b(omega, dts[k]) * scale[4 * k : 4 * k + 4]
        sl = slice(4 * k, 4 * k + 4)
        phi[0, sl] = np.exp(-omega * t_end[k]) * (bk[0] + bk[1])
        phi[1, sl] = np.exp(-omega * (t_total - t_end[k])) * (bk[0] - bk[1])
        phi[2 + k, sl] = _ONES
    phi[2 + m, 0:4] = lipm.ROW_H / dts[0]
    for k in range(m - 1):
        phi[3 + m + k, 4 * k : 4 * k + 4] = _G1 / dts[k]
        phi[3 + m + k, 4 * k + 4 : 4 * k + 8] = -lipm.ROW_H / dts[k + 1]
    phi[2 + 2 * m, 4 * (m - 1) :] = _G1 / dts[-1]
    row_scale = 1.0 / np.abs(phi).max(axis=1)
    phi *= row_scale[:, None]
    kkt = np.block([[w_mat, phi.T], [phi, np.zeros((2 * m + 3, 2 * m + 3))]])
    lu = scipy.linalg.lu_factor(kkt)
    # one right-hand side per solve: OpenBLAS threads the multi-column triangular solve at some
    # sizes (33 x 33 here), and its last bits then depend on the thread count, so the same seed
    # walked differently on machines with other core counts; the single-column solve does not
    inverse = np.column_stack([scipy.linalg.lu_solve(lu, e) for e in np.eye(kkt.shape[0])])
    for arr in (dts, wts, inverse, phi, row_scale, scale):
        arr.setflags(write=False)  # shared through the cache
    return KktOperator(omega, dts, wts, inverse, phi, row_scale, scale)


@lru_cache(maxsize=256)
def kkt_operator(
    omega: float, durations: tuple[float, ...], weights: tuple[float, ...]
) -> KktOperator:
    """Cached `build_operator`: repeated timings (the common case) cost one dictionary look-up."""
    return build_operator(omega, durations, weights)


def solve_block(
    omega: float,
    durations: tuple[float, ...],
    weights: tuple[float, ...],
    waypoints: np.ndarray,
    x_start: np.ndarray,
    v_start: np.ndarray,
    x_target: np.ndarray,
    v_target: np.ndarray,
    n_out: int | None = None,
) -> np.ndarray:
    """Solve `QP(M)` with a cached operator; see `KktOperator.solve` for shapes and units."""
    op = kkt_operator(float(omega), tuple(map(float, durations)), tuple(map(float, weights)))
    return op.solve(waypoints, x_start, v_start, x_target, v_target, n_out)


def clear_caches() -> None:
    """Empty every cache of the generator's hot path (KKT operators, `A`, `B`, `G` per duration):
    for cold-start timings."""
    kkt_operator.cache_clear()
    lipm.transition_pair.cache_clear()
    lipm.row_g_cached.cache_clear()
