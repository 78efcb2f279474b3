"""Joint-torque feed-forward of the planned motion (inverse dynamics with planned contacts).

No measured state is used: this stays open loop. The generalised forces of the reference motion
(`tau = M(q) a + h(q, v)`, Pinocchio RNEA) are split into contact wrenches on the soles and joint
torques. The free-flyer rows must be produced by the contact wrenches alone:
`[J_l^T J_r^T]_base f = tau_base`. In single support the stance wrench is unique; in double
support the load is shared by the least-norm solution weighted by the fraction `alpha` of the
load on the left foot (from where the reference ZMP lies between the feet).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from mahru_gym.control.ik import LWA

EPS = 1e-3


def left_load_fraction(
    zmp: np.ndarray, p_left: np.ndarray, p_right: np.ndarray, support: int
) -> float:
    """Fraction in [0, 1] of the vertical load on the left foot.

    Args:
        zmp: reference ZMP (2,) [m]; p_left, p_right: sole centres (>= 2,) [m].
        support: 0 double, 1 left, 2 right.
    """
    if support == 1:
        return 1.0
    if support == 2:
        return 0.0
    lx, ly = float(p_left[0]), float(p_left[1])
    rx, ry = float(p_right[0]), float(p_right[1])
    dx, dy = lx - rx, ly - ry
    d2 = dx * dx + dy * dy
    if d2 < 1e-12:  # the two sole centres on one point (no walk plans it): an even split
        return 0.5
    frac = ((float(zmp[0]) - rx) * dx + (float(zmp[1]) - ry) * dy) / d2
    return min(max(frac, 0.0), 1.0)


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`np.linalg.solve(a, b)` for one small square system (LAPACK gesv, less overhead)."""
    x, info = lapack.dgesv(a, b)[2:]
    if info != 0:
        raise np.linalg.LinAlgError("singular matrix")
    return x


def contact_wrenches(
    tau_base: np.ndarray, jac_l: np.ndarray, jac_r: np.ndarray, alpha: float
) -> tuple[np.ndarray, np.ndarray]:
    """Sole wrenches `[force, torque about the sole centre]` (6,) each, world axes [N, N m].

    Args:
        tau_base: free-flyer generalised force needed by the motion (6,).
        jac_l, jac_r: sole Jacobians (6, nv) in LOCAL_WORLD_ALIGNED.
        alpha: fraction of the load on the left foot.
    """
    a_l, a_r = jac_l[:, :6].T, jac_r[:, :6].T
    if alpha >= 1.0 - EPS:
        return _solve(a_l, tau_base), np.zeros(6)
    if alpha <= EPS:
        return np.zeros(6), _solve(a_r, tau_base)
    # least-norm solution weighted by alpha: f = W^-1 A^T (A W^-1 A^T)^-1 tau_base with
    # A = [A_l A_r], W^-1 = diag(alpha I, (1 - alpha) I)
    y = _solve(alpha * (a_l @ a_l.T) + (1.0 - alpha) * (a_r @ a_r.T), tau_base)
    return alpha * (a_l.T @ y), (1.0 - alpha) * (a_r.T @ y)


class Feedforward:
    """Computes joint torques (nv - 6,) [N m] for a reference (q, v, a) and load split."""

    def __init__(self, model: pin.Model, fid_l: int, fid_r: int) -> None:
        self.model = model
        self.data = model.createData()
        self.fid_l, self.fid_r = fid_l, fid_r

    def torques(
        self,
        q: np.ndarray,
        v: np.ndarray,
        a: np.ndarray,
        alpha: float,
        jac_l: np.ndarray | None = None,
        jac_r: np.ndarray | None = None,
    ) -> np.ndarray:
        """Joint torques for the reference `(q, v, a)` and left-load fraction `alpha`.

        `jac_l`, `jac_r`: the sole Jacobians (6, nv, LOCAL_WORLD_ALIGNED) at `q` if the caller
        already has them (the IK does); computed here otherwise.
        """
        m, d = self.model, self.data
        tau = pin.rnea(m, d, q, v, a).copy()
        tau += m.damping * v  # the joints' viscous friction, as in the MJCF
        if jac_l is None or jac_r is None:
            pin.computeJointJacobians(m, d, q)
            pin.updateFramePlacements(m, d)
            jac_l = pin.getFrameJacobian(m, d, self.fid_l, LWA)
            jac_r = pin.getFrameJacobian(m, d, self.fid_r, LWA)
        f_l, f_r = contact_wrenches(tau[:6], jac_l, jac_r, alpha)
        return (tau - jac_l.T @ f_l - jac_r.T @ f_r)[6:]
