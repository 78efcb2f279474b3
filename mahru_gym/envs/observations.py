"""The observation: what a real MAHRU-R senses, plus the plan, relative to the robot itself.

`ObservationLayout` is the table of (name, slice, unit); `Estimator` turns a `SensorFrame` into
the robot-relative quantities with the *nominal* Pinocchio model (forward kinematics from the
encoders and the IMU orientation), so nothing privileged enters: the measured CoM and the soles
come from kinematics with the nominal masses, as on the real robot.

"Relative to the stance sole": positions and velocities are expressed in the yaw-only frame of the
stance sole (x along the sole, z up). The stance side is the planned support foot in single
support and, in double support, the foot nearer the planned ZMP; the measured robot uses the same
side as the plan. So open-loop drift cancels: an episode of any length sees the walk, not the
accumulated error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mahru_gym.control.ik import LWA
from mahru_gym.control.residual import ACTION_NAMES, FOOTHOLD_NAMES
from mahru_gym.robot.model import LEFT_SOLE_SITE, LEG_JOINTS, RIGHT_SOLE_SITE
from mahru_gym.sim.sensors import SensorFrame
from mahru_gym.walking.phase import Support

GRAVITY = 9.81


@dataclass(frozen=True)
class Field:
    name: str
    size: int
    unit: str
    doc: str


def base_fields(n_action: int) -> tuple[Field, ...]:
    return (
        Field("gravity_imu", 3, "", "unit gravity direction in the pelvis IMU frame"),
        Field("gyro", 3, "rad/s", "pelvis angular velocity (IMU frame)"),
        Field("accel", 3, "g", "pelvis specific force / 9.81 (IMU frame)"),
        Field("q_leg", 12, "rad", f"leg joint angles ({', '.join(LEG_JOINTS)})"),
        Field("qd_leg", 12, "rad/s", "leg joint velocities"),
        Field("ankle_force", 6, "m g", "ankle F/T forces (left xyz, right xyz) / weight"),
        Field("ankle_torque", 6, "m g 0.1 m", "ankle F/T torques / (weight x 0.1 m)"),
        Field("zmp_meas", 2, "m", "F/T ZMP relative to the measured stance sole"),
        Field("com_meas", 3, "m", "kinematic CoM relative to the measured stance sole"),
        Field("com_vel_meas", 3, "m/s", "its velocity relative to the stance sole"),
        Field("com_plan", 3, "m", "pattern CoM relative to the planned stance sole"),
        Field("com_vel_plan", 2, "m/s", "pattern CoM velocity, planned stance-sole frame"),
        Field("zmp_plan", 2, "m", "pattern ZMP relative to the planned stance sole"),
        Field("swing_plan", 3, "m, rad", "planned other sole (x, y, yaw) rel. planned stance"),
        Field("gait_phase", 2, "", "sin, cos of 2 pi gait_phase"),
        Field("support", 3, "", "one-hot: double, left, right (planned)"),
        Field("command", 3, "m/s, m/s, rad/s", "velocity command (vx, vy, yaw rate)"),
        Field("prev_action", n_action, "", "previous action in [-1, 1]"),
    )


class ObservationLayout:
    """Names, slices and units of the observation vector (`env.unwrapped.observation_layout`)."""

    def __init__(self, foothold: bool) -> None:
        names = ACTION_NAMES + (FOOTHOLD_NAMES if foothold else ())
        self.action_names = names
        self.fields = base_fields(len(names))
        self.slices: dict[str, slice] = {}
        start = 0
        for f in self.fields:
            self.slices[f.name] = slice(start, start + f.size)
            start += f.size
        self.size = start

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def table(self) -> str:
        """The layout as a Markdown table (the env docstring and README show it)."""
        rows = ["| name | slice | unit | meaning |", "|---|---|---|---|"]
        for f in self.fields:
            s = self.slices[f.name]
            rows.append(f"| `{f.name}` | {s.start}:{s.stop} | {f.unit} | {f.doc} |")
        return "\n".join(rows)


def yaw_frame(p: np.ndarray, yaw: float):
    """A function mapping world points (3,) to the yaw-only frame at `p` with heading `yaw`."""
    c, s = np.cos(yaw), np.sin(yaw)

    def to_local(x: np.ndarray) -> np.ndarray:
        d = x - p
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], *d[2:]])

    return to_local


def rotate_yaw(v: np.ndarray, yaw: float) -> np.ndarray:
    """World vector (2,) or (3,) into a frame of heading `yaw`."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], *v[2:]])


def stance_side(support: int, alpha_left: float) -> str:
    """The stance sole: the support foot in single support, the loaded one in double support."""
    if support == Support.LEFT:
        return "left"
    if support == Support.RIGHT:
        return "right"
    return "left" if alpha_left >= 0.5 else "right"


@dataclass(frozen=True)
class Kinematics:
    """Measured (estimated) robot, world-aligned at the pelvis, from the sensors."""

    com: np.ndarray  # (3,)
    com_vel: np.ndarray  # (3,) relative to a fixed base point (base linear velocity unknown)
    soles: dict[str, tuple[np.ndarray, float, np.ndarray]]  # side -> (position, yaw, velocity)


class Estimator:
    """Forward kinematics of the nominal model from the encoders and the IMU."""

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.leg_q = np.array([model.joints[model.getJointId(j)].idx_q for j in LEG_JOINTS])
        self.leg_v = np.array([model.joints[model.getJointId(j)].idx_v for j in LEG_JOINTS])
        self.fids = {
            "left": model.getFrameId(LEFT_SOLE_SITE),
            "right": model.getFrameId(RIGHT_SOLE_SITE),
        }

    def kinematics(self, s: SensorFrame, q_rest: np.ndarray) -> Kinematics:
        """`q_rest`: Pinocchio configuration supplying the unsensed joints (arms, head)."""
        m, d = self.model, self.data
        q = q_rest.copy()
        q[:3] = 0.0
        w, x, y, z = s.quat_wxyz
        q[3:7] = (x, y, z, w)
        q[self.leg_q] = s.q_leg
        v = np.zeros(m.nv)
        v[3:6] = s.gyro  # free-flyer angular velocity in the base (IMU) frame
        v[self.leg_v] = s.qd_leg
        pin.centerOfMass(m, d, q, v, False)  # also runs first-order forward kinematics
        soles = {}
        for side, fid in self.fids.items():
            oMf = pin.updateFramePlacement(m, d, fid)
            r = oMf.rotation
            vel = pin.getFrameVelocity(m, d, fid, LWA).linear
            soles[side] = (oMf.translation.copy(), float(np.arctan2(r[1, 0], r[0, 0])), vel.copy())
        return Kinematics(d.com[0].copy(), d.vcom[0].copy(), soles)
