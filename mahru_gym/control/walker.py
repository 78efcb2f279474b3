"""The walking controller: reference sample -> whole-body IK -> torque feed-forward -> servo ctrl.

Open loop: it never reads the simulated robot's state. `compute(t)` returns the MuJoCo `ctrl`
vector of the position servos, `ctrl = q_ref + (kv qd_ref + tau_ff) / kp`, so that a servo with
stiffness kp and damping kv applies `kp (q_ref - q) + kv (qd_ref - qd) + tau_ff`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mahru_gym.control.feedforward import Feedforward, left_load_fraction
from mahru_gym.control.ik import N_TASK, IkConfig, IkResult, IkTargets, WholeBodyIK, rot_z
from mahru_gym.robot.model import RobotSpec
from mahru_gym.walking.footsteps import wrap_angle
from mahru_gym.walking.reference import ReferenceSample


@dataclass(frozen=True)
class ControlOutput:
    """One control tick: servo command and what produced it."""

    ctrl: np.ndarray  # (34,) MuJoCo ctrl
    q_ref: np.ndarray  # (34,) joint targets [rad]
    qd_ref: np.ndarray  # (34,) [rad/s]
    tau_ff: np.ndarray  # (34,) [N m]
    ik: IkResult
    sample: ReferenceSample


def ik_targets(
    s: ReferenceSample,
    com_offset: np.ndarray | None = None,
    com_offset_vel: np.ndarray | None = None,
    com_offset_acc: np.ndarray | None = None,
) -> IkTargets:
    """Task references from a reference sample, plus an optional CoM offset (3,) [m] with its
    velocity (3,) [m/s] and acceleration (3,) [m/s^2] (world frame), so that the IK's joint
    rates and the feed-forward see the motion the offset causes.

    The soles follow the footholds' yaw (flat ground); the pelvis is upright with the mean yaw
    of the two feet.
    """
    lf, rf = s.left_foot, s.right_foot
    lv, rv, la, ra = s.left_foot_vel, s.right_foot_vel, s.left_foot_acc, s.right_foot_acc
    yaw_p = rf[3] + wrap_angle(lf[3] - rf[3]) / 2
    xdot = np.zeros(N_TASK)
    xddot = np.zeros(N_TASK)
    xdot[0:3], xddot[0:3] = s.com_vel, s.com_acc
    xdot[3:6], xddot[3:6] = lv[:3], la[:3]
    xdot[8], xddot[8] = lv[3], la[3]
    xdot[9:12], xddot[9:12] = rv[:3], ra[:3]
    xdot[14], xddot[14] = rv[3], ra[3]
    xdot[17] = 0.5 * (lv[3] + rv[3])
    xddot[17] = 0.5 * (la[3] + ra[3])
    if com_offset_vel is not None:
        xdot[0:3] += com_offset_vel
    if com_offset_acc is not None:
        xddot[0:3] += com_offset_acc
    p_com = s.com if com_offset is None else s.com + com_offset
    return IkTargets(p_com, lf[:3], rot_z(lf[3]), rf[:3], rot_z(rf[3]), rot_z(yaw_p), xdot, xddot)


class WalkingController:
    """Tracks reference samples (`WalkingReference.sample`) with the robot's position servos.

    Args:
        model: Pinocchio model of MAHRU-R.
        spec: the *nominal* robot's numbers (servo gains): the controller never reads the
            simulated (possibly randomized) model.
        q_home: Pinocchio configuration to start the IK from (bent knees).
        ik_config: IK settings.
        feedforward: add the inverse-dynamics torque feed-forward (FIELD_NOTES: essential).
    """

    def __init__(
        self,
        model: pin.Model,
        spec: RobotSpec,
        q_home: np.ndarray,
        ik_config: IkConfig | None = None,
        feedforward: bool = True,
    ) -> None:
        self.model = model
        self.spec = spec
        self.ik = WholeBodyIK(model, q_home, ik_config)
        self.ff = Feedforward(model, self.ik.fid_l, self.ik.fid_r) if feedforward else None
        self.kp, self.kv = spec.kp, spec.kv

    def compute(
        self,
        s: ReferenceSample,
        com_offset: np.ndarray | None = None,
        com_offset_vel: np.ndarray | None = None,
        com_offset_acc: np.ndarray | None = None,
    ) -> ControlOutput:
        """Servo command for the reference sample `s` (the caller samples the reference once per
        tick) and an optional CoM offset with its rates (see `ik_targets`)."""
        res = self.ik.solve(ik_targets(s, com_offset, com_offset_vel, com_offset_acc))
        q_ref, qd_ref = res.q[7:], res.v[6:]
        if self.ff is not None:
            alpha = left_load_fraction(s.zmp, s.left_foot, s.right_foot, int(s.support))
            jac = self.ik.task_jacobian  # at res.q: the IK's last kinematics
            tau = self.ff.torques(res.q, res.v, res.a, alpha, jac[3:9], jac[9:15])
        else:
            tau = np.zeros_like(q_ref)
        ctrl = q_ref + (self.kv * qd_ref + tau) / self.kp
        return ControlOutput(ctrl=ctrl, q_ref=q_ref, qd_ref=qd_ref, tau_ff=tau, ik=res, sample=s)
