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

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mahru_gym.robot.model import LEFT_SOLE_SITE, LEG_JOINTS, PELVIS_BODY, RIGHT_SOLE_SITE

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
N_TASK = 18


@dataclass(frozen=True)
class IkConfig:
    """Settings of the CLIK solver."""

    iterations: int = 2  # Newton steps per control tick
    damping: float = 1e-8  # DLS damping lambda^2 (tiny: the system is square and well posed)
    joint_margin_rad: float = 0.01  # stay this far inside the joint limits


@dataclass
class IkTargets:
    """Task references, world frame. Shapes: (3,) vectors, (3, 3) rotations.

    Velocities are linear [m/s] and angular [rad/s]; accelerations likewise.
    """

    p_com: np.ndarray
    v_com: np.ndarray
    a_com: np.ndarray
    p_lsole: np.ndarray
    R_lsole: np.ndarray
    v_lsole: np.ndarray  # (6,) [linear, angular]
    a_lsole: np.ndarray  # (6,)
    p_rsole: np.ndarray
    R_rsole: np.ndarray
    v_rsole: np.ndarray
    a_rsole: np.ndarray
    R_pelvis: np.ndarray
    w_pelvis: np.ndarray  # (3,)
    dw_pelvis: np.ndarray  # (3,)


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
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class WholeBodyIK:
    """CoM-Jacobian CLIK of MAHRU-R on a Pinocchio model built from the MJCF.

    Args:
        model: Pinocchio model (`mahru_gym.robot.load_pinocchio()`).
        q_init: start configuration (nq,), e.g. the `home` keyframe: bent knees.
        config: solver settings.
    """

    def __init__(self, model: pin.Model, q_init: np.ndarray, config: IkConfig | None = None) -> None:
        self.model = model
        self.data = model.createData()
        self.config = config or IkConfig()
        self.q = np.array(q_init, dtype=float)
        self.fid_l = model.getFrameId(LEFT_SOLE_SITE)
        self.fid_r = model.getFrameId(RIGHT_SOLE_SITE)
        self.fid_pelvis = model.getFrameId(PELVIS_BODY, pin.BODY)
        # selected tangent-space indices: free flyer 0..5, then the 12 leg joints
        leg_v = [model.joints[model.getJointId(j)].idx_v for j in LEG_JOINTS]
        self.sel = np.array(list(range(6)) + leg_v)
        self.leg_q = np.array([model.joints[model.getJointId(j)].idx_q for j in LEG_JOINTS])
        self.q_lo = model.lowerPositionLimit[self.leg_q] + self.config.joint_margin_rad
        self.q_hi = model.upperPositionLimit[self.leg_q] - self.config.joint_margin_rad
        self._jac = np.zeros((N_TASK, model.nv))
        self._err = np.zeros(N_TASK)

    def set_posture(self, q_upper: dict[int, float]) -> None:
        """Set non-leg joints directly: {q index: angle [rad]}."""
        for i, val in q_upper.items():
            self.q[i] = val

    def _kinematics(self, q: np.ndarray) -> None:
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        self._jac[0:3] = pin.jacobianCenterOfMass(m, d, q, False)
        self._jac[3:9] = pin.getFrameJacobian(m, d, self.fid_l, LWA)
        self._jac[9:15] = pin.getFrameJacobian(m, d, self.fid_r, LWA)
        self._jac[15:18] = pin.getFrameJacobian(m, d, self.fid_pelvis, LWA)[3:6]

    def _errors(self, t: IkTargets) -> np.ndarray:
        d = self.data
        e = self._err
        e[0:3] = t.p_com - d.com[0]
        for k, (fid, p, rot) in enumerate(((self.fid_l, t.p_lsole, t.R_lsole),
                                            (self.fid_r, t.p_rsole, t.R_rsole))):
            o = 3 + 6 * k
            e[o : o + 3] = p - d.oMf[fid].translation
            e[o + 3 : o + 6] = pin.log3(rot @ d.oMf[fid].rotation.T)
        e[15:18] = pin.log3(t.R_pelvis @ d.oMf[self.fid_pelvis].rotation.T)
        return e

    def _solve_sel(self, rhs: np.ndarray) -> np.ndarray:
        js = self._jac[:, self.sel]
        lam = self.config.damping
        return np.linalg.solve(js.T @ js + lam * np.eye(len(self.sel)), js.T @ rhs)

    def solve(self, targets: IkTargets) -> IkResult:
        """Newton steps towards the targets from the last solution, then v and a."""
        m = self.model
        q = self.q
        dq = np.zeros(m.nv)
        for _ in range(self.config.iterations):
            self._kinematics(q)
            dq[self.sel] = self._solve_sel(self._errors(targets))
            q = pin.integrate(m, q, dq)
        legs = q[self.leg_q]
        limited = bool(np.any(legs < self.q_lo) or np.any(legs > self.q_hi))
        q[self.leg_q] = np.clip(legs, self.q_lo, self.q_hi)
        self._kinematics(q)
        residual = float(np.linalg.norm(self._errors(targets)))
        xdot = np.concatenate([targets.v_com, targets.v_lsole, targets.v_rsole, targets.w_pelvis])
        v = np.zeros(m.nv)
        v[self.sel] = self._solve_sel(xdot)
        drift = self._drift(q, v)
        xddot = np.concatenate([targets.a_com, targets.a_lsole, targets.a_rsole, targets.dw_pelvis])
        a = np.zeros(m.nv)
        a[self.sel] = self._solve_sel(xddot - drift)
        self.q = q
        return IkResult(q=q.copy(), v=v, a=a, residual=residual, limited=limited)

    def _drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """`Jdot v` of the 18 tasks at (q, v): classical accelerations at zero joint acceleration."""
        m, d = self.model, self.data
        out = np.empty(N_TASK)
        # second-order forward kinematics (q, v, 0) runs inside centerOfMass
        pin.centerOfMass(m, d, q, v, np.zeros(m.nv), False)
        out[0:3] = d.acom[0]
        for k, fid in enumerate((self.fid_l, self.fid_r)):
            acc = pin.getFrameClassicalAcceleration(m, d, fid, LWA)
            out[3 + 6 * k : 6 + 6 * k] = acc.linear
            out[6 + 6 * k : 9 + 6 * k] = acc.angular
        out[15:18] = pin.getFrameClassicalAcceleration(m, d, self.fid_pelvis, LWA).angular
        return out
