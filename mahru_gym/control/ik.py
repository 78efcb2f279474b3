"""Whole-body closed-loop IK with the CoM Jacobian (Pinocchio), as in the paper's robot.

Unknowns: the floating base (6) and the 12 leg joints. Tasks: the whole-body CoM (3), both sole
frames in 6D (12) and the pelvis orientation (3): an 18 x 18 system, solved by damped least
squares (Newton steps warm-started from the last solution, a fixed number per control tick).
Arms, hands and head follow a prescribed posture; their mass is in the CoM task, so the legs and
pelvis compensate for them.

Besides positions, `solve` returns the joint velocities and accelerations that realise the task
velocities and accelerations (`v = J^-1 xdot`, `a = J^-1 (xddot - Jdot v)`), which the dynamics
feed-forward needs.

Frames: world; sole frames at the centre of each sole's bottom face (x forward, z up); spatial
quantities of frames in `LOCAL_WORLD_ALIGNED` (origin of the frame, world axes).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from mahru_gym.errors import ConfigError
from mahru_gym.frozen import filled
from mahru_gym.robot.names import LEFT_SOLE_SITE, LEG_JOINTS, PELVIS_BODY, RIGHT_SOLE_SITE

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
N_TASK = 18


@dataclass(frozen=True)
class IkConfig:
    """Settings of the CLIK solver."""

    # Newton steps per solve (warm start; at 50 Hz with 1 the task residual is about 1e-4,
    # at most about 6e-4, m and rad together)
    iterations: int = 1
    damping: float = 1e-6  # DLS damping lambda^2, used only if the square system is singular
    joint_margin_rad: float = 0.01  # stay this far inside the joint limits
    singular_ratio: float = 1e-6  # smallest / largest LU pivot below which DLS takes over

    def __post_init__(self) -> None:
        it = self.iterations
        if isinstance(it, (bool, np.bool_)) or not isinstance(it, numbers.Integral) or it < 1:
            raise ConfigError(f"iterations: expected an integer >= 1, got {it!r}")


@dataclass
class IkTargets:
    """Task references, world frame: positions (3,) [m], rotations (3, 3), and the stacked task
    velocities `xdot` (18,) and accelerations `xddot` (18,) in task order: CoM linear (3), left
    sole linear + angular (6), right sole linear + angular (6), pelvis angular (3)
    [m/s, rad/s; m/s^2, rad/s^2] (sole quantities of the frame origin, world axes)."""

    p_com: np.ndarray
    p_lsole: np.ndarray
    R_lsole: np.ndarray
    p_rsole: np.ndarray
    R_rsole: np.ndarray
    R_pelvis: np.ndarray
    xdot: np.ndarray
    xddot: np.ndarray

    @classmethod
    def at_rest(cls, p_com, p_lsole, R_lsole, p_rsole, R_rsole, R_pelvis) -> IkTargets:
        """Targets with zero task velocity and acceleration."""
        return cls(
            p_com, p_lsole, R_lsole, p_rsole, R_rsole, R_pelvis, np.zeros(N_TASK), np.zeros(N_TASK)
        )


@dataclass(frozen=True)
class IkResult:
    """Pinocchio configuration `q` (nq,), velocity `v` (nv,), acceleration `a` (nv,) and the
    task-space residual after the last iteration (norm of the 18-vector: m and rad)."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    residual: float
    limited: bool


def rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class WholeBodyIK:
    """CoM-Jacobian CLIK of MAHRU-R on a Pinocchio model built from the MJCF.

    Args:
        model: Pinocchio model (`mahru_gym.robot.load_pinocchio()`).
        q_init: start configuration (nq,), e.g. the `home` keyframe: bent knees.
        config: solver settings.
    """

    def __init__(
        self, model: pin.Model, q_init: np.ndarray, config: IkConfig | None = None
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.config = config or IkConfig()
        self.q = np.array(q_init, dtype=float)
        self.fid_l = model.getFrameId(LEFT_SOLE_SITE)
        self.fid_r = model.getFrameId(RIGHT_SOLE_SITE)
        self.fid_pelvis = model.getFrameId(PELVIS_BODY, pin.BODY)
        # unknowns: the free flyer (v 0..5) and the 12 leg joints, which must follow it in v
        leg_v = [model.joints[model.getJointId(j)].idx_v for j in LEG_JOINTS]
        if leg_v != list(range(6, N_TASK)):
            raise ValueError("expected the leg joints right after the free flyer in v (legs first)")
        self.leg_q = np.array([model.joints[model.getJointId(j)].idx_q for j in LEG_JOINTS])
        lq = self.leg_q
        # the legs' q as a slice (a view, no fancy indexing) when contiguous, as in MAHRU-R
        contiguous = np.array_equal(lq, np.arange(lq[0], lq[0] + len(lq)))
        self._leg_slice = slice(int(lq[0]), int(lq[-1]) + 1) if contiguous else lq
        self.q_lo = model.lowerPositionLimit[self.leg_q] + self.config.joint_margin_rad
        self.q_hi = model.upperPositionLimit[self.leg_q] - self.config.joint_margin_rad
        self._jac = np.zeros((N_TASK, model.nv))
        self._err = np.zeros(N_TASK)
        self._zero_nv = np.zeros(model.nv)
        self._damp = self.config.damping * np.eye(N_TASK)
        self._kin_valid = False  # whether `data` holds the kinematics of `self.q`

    @property
    def task_jacobian(self) -> np.ndarray:
        """Task Jacobian (18, nv) at the last solution (CoM, left sole 6D, right sole 6D, pelvis
        angular; LOCAL_WORLD_ALIGNED). A view: valid until the next `solve`."""
        return self._jac

    def _kinematics(self, q: np.ndarray) -> None:
        """Frames, CoM, the task Jacobian at `q` and its LU factorisation (reused by every solve
        until the next call)."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        self._jac[0:3] = pin.jacobianCenterOfMass(m, d, False)  # reuses the joint Jacobians
        self._jac[3:9] = pin.getFrameJacobian(m, d, self.fid_l, LWA)
        self._jac[9:15] = pin.getFrameJacobian(m, d, self.fid_r, LWA)
        self._jac[15:18] = pin.getFrameJacobian(m, d, self.fid_pelvis, LWA)[3:6]
        # the task positions of `q`, read once per kinematics (every `_errors` call used to read
        # them through Pinocchio's Python accessors); copies, not views into `data`
        self._com = d.com[0].copy()
        oMf = d.oMf
        lf, rf, pf = oMf[self.fid_l], oMf[self.fid_r], oMf[self.fid_pelvis]
        self._frames = (
            lf.translation.copy(),
            lf.rotation.T.copy(),
            rf.translation.copy(),
            rf.rotation.T.copy(),
        )
        self._pelvis_rot_t = pf.rotation.T.copy()
        js = self._jac[:, :N_TASK]  # the unknowns' columns: free flyer + legs (checked in init)
        self._lu, self._piv, info = lapack.dgetrf(js)
        pivots = np.abs(np.diagonal(self._lu))
        # singular: damped least squares instead of the exact inverse. Only an exactly stretched
        # knee gets there: within the joint margin (0.01 rad) the pivot ratio stays >= 2.9e-3
        # (the clip's knee, 0.01 rad), so a target out of reach takes undamped Newton steps,
        # bounded by the joint-limit clip (`limited`), not the damped step toward the nearest pose
        self._singular = info != 0 or pivots.min() < self.config.singular_ratio * pivots.max()

    def _errors(self, t: IkTargets) -> np.ndarray:
        """Task errors (18,) at the last `_kinematics`: CoM, left sole, right sole (position, log
        of rotation), pelvis."""
        e = self._err
        p_l, rt_l, p_r, rt_r = self._frames
        e[0:3] = t.p_com - self._com
        e[3:6] = t.p_lsole - p_l
        e[6:9] = pin.log3(t.R_lsole.dot(rt_l))
        e[9:12] = t.p_rsole - p_r
        e[12:15] = pin.log3(t.R_rsole.dot(rt_r))
        e[15:18] = pin.log3(t.R_pelvis.dot(self._pelvis_rot_t))
        return e

    def _solve_tasks(self, rhs: np.ndarray) -> np.ndarray:
        """`J_s^-1 rhs` (18,) with the factorisation of the last `_kinematics` (DLS if singular)."""
        if not self._singular:
            return lapack.dgetrs(self._lu, self._piv, rhs)[0]
        js = self._jac[:, :N_TASK]
        return np.linalg.solve(js.T @ js + self._damp, js.T @ rhs)

    def solve(self, targets: IkTargets) -> IkResult:
        """Newton steps towards the targets from the last solution, then v and a.

        The kinematics (and the Jacobian's LU factors) of the last solution are kept from the
        previous call, so each tick costs one kinematics evaluation per Newton step; the final
        one serves the residual, v, a and the next tick's first step. Non-finite position or
        orientation targets leave the solution unchanged and return NaN rates and an infinite
        residual; non-finite task rates (`xdot`, `xddot`) alone give NaN joint rates after a
        normal Newton step (the session ends the episode on the non-finite servo command).
        """
        m = self.model
        q = self.q
        dq = np.zeros(m.nv)
        for it in range(self.config.iterations):
            if it > 0 or not self._kin_valid:
                self._kinematics(q)
            dq[:N_TASK] = self._solve_tasks(self._errors(targets))
            q = pin.integrate(m, q, dq)
        # a sum is finite only if every entry is (the exact test runs only when it is not)
        if not math.isfinite(q.sum()) and not np.isfinite(q).all():
            # non-finite targets: keep the last solution, say so
            self._kin_valid = False
            nan = np.full(m.nv, np.nan)
            return IkResult(q=self.q.copy(), v=nan, a=nan, residual=float("inf"), limited=False)
        legs = q[self._leg_slice]
        limited = float((legs - self.q_lo).min()) < 0.0 or float((self.q_hi - legs).min()) < 0.0
        if limited:
            q[self._leg_slice] = np.clip(legs, self.q_lo, self.q_hi)
        self._kinematics(q)  # kept for the next call's first Newton step
        self._kin_valid = True
        err = self._errors(targets)
        residual = math.sqrt(err.dot(err))
        v = np.zeros(m.nv)
        v[:N_TASK] = self._solve_tasks(targets.xdot)
        a = np.zeros(m.nv)
        a[:N_TASK] = self._solve_tasks(targets.xddot - self._drift(q, v))
        self.q = q
        return filled(IkResult, q=q.copy(), v=v, a=a, residual=residual, limited=limited)

    def _drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """`Jdot v` of the 18 tasks at (q, v): classical accelerations at zero joint acc."""
        m, d = self.model, self.data
        out = np.empty(N_TASK)
        # second-order forward kinematics (q, v, 0) runs inside centerOfMass
        pin.centerOfMass(m, d, q, v, self._zero_nv, False)
        out[0:3] = d.acom[0]
        for k, fid in enumerate((self.fid_l, self.fid_r)):
            acc = pin.getFrameClassicalAcceleration(m, d, fid, LWA)
            out[3 + 6 * k : 6 + 6 * k] = acc.linear
            out[6 + 6 * k : 9 + 6 * k] = acc.angular
        out[15:18] = pin.getFrameClassicalAcceleration(m, d, self.fid_pelvis, LWA).angular
        return out
