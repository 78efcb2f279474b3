"""Left-right mirror images of observations and actions (reflection through the sagittal plane).

MAHRU-R is left-right symmetric and so is the gait: a walk mirrored through the robot's x-z plane
is the same walk half a stride later (the other foot leads). A reflection maps polar vectors
(positions, velocities, forces, the specific force) to `(x, -y, z)` and axial ones (angular
velocities, torques, rotation axes) to `(-x, y, -z)`; a joint of one leg maps to its twin on the
other, with the sign `(-ax, ay, -az) . a_twin` of their axes (read from the model: roll and yaw
joints flip, pitch joints keep); the gait phase moves by half a stride; the support one-hot swaps
left and right; yaws and lateral offsets flip. Every map is a signed permutation (`MirrorMap`),
its own inverse.

A policy of a symmetric robot need not be symmetric: `mahru_gym.policies.MirroredPolicy` averages
one with its mirror image.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mahru_gym.control.residual import action_names
from mahru_gym.errors import ConfigError
from mahru_gym.robot.names import LEFT_LEG_JOINTS, RIGHT_LEG_JOINTS

_POLAR = (1.0, -1.0, 1.0)
_AXIAL = (-1.0, 1.0, -1.0)


@dataclass(frozen=True)
class MirrorMap:
    """`mirror(x)[i] = sign[i] * x[index[i]]` (a signed permutation, its own inverse)."""

    index: np.ndarray
    sign: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.sign * np.asarray(x)[..., self.index]


def leg_joint_signs(model: mujoco.MjModel) -> np.ndarray:
    """(6,) sign of each left leg joint's twin on the right, from the joint axes in the world
    frame at the model's reference pose (module doc). Raises `ConfigError` if a pair is not
    mirror-symmetric (axes neither equal nor opposite)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    signs = []
    for left, right in zip(LEFT_LEG_JOINTS, RIGHT_LEG_JOINTS, strict=True):
        a_l = data.xaxis[model.joint(left).id] * _AXIAL
        a_r = data.xaxis[model.joint(right).id]
        s = float(a_l @ a_r)
        if abs(abs(s) - 1.0) > 1e-9:
            raise ConfigError(f"mirror: joints {left} and {right} are not mirror images")
        signs.append(np.sign(s))
    return np.array(signs)


def _legs(start: int, signs: np.ndarray, index: list, sign: list) -> None:
    """Two blocks of 6 (left, right) starting at `start`: each side takes the other's value."""
    for k in range(6):
        index[start + k], sign[start + k] = start + 6 + k, signs[k]
        index[start + 6 + k], sign[start + 6 + k] = start + k, signs[k]


def _vector(start: int, parity, sign: list) -> None:
    """A 3-vector at `start`: polar or axial signs."""
    for k in range(3):
        sign[start + k] = parity[k]


def observation_mirror(layout, model: mujoco.MjModel) -> MirrorMap:
    """The mirror of `ObservationLayout` `layout`'s vector (raw units, before normalization)."""
    n = layout.size
    index, sign = list(range(n)), [1.0] * n
    sl = layout.slices

    def at(name: str) -> int:
        return sl[name].start

    _vector(at("gravity_imu"), _POLAR, sign)
    _vector(at("gyro"), _AXIAL, sign)
    _vector(at("accel"), _POLAR, sign)
    signs = leg_joint_signs(model)
    _legs(at("q_leg"), signs, index, sign)
    _legs(at("qd_leg"), signs, index, sign)
    for name, parity in (("ankle_force", _POLAR), ("ankle_torque", _AXIAL)):
        s0 = at(name)
        for k in range(3):  # left xyz <-> right xyz
            index[s0 + k], index[s0 + 3 + k] = s0 + 3 + k, s0 + k
            sign[s0 + k] = sign[s0 + 3 + k] = parity[k]
    for name in ("zmp_meas", "com_meas", "com_vel_meas", "com_plan", "com_vel_plan", "zmp_plan"):
        sign[at(name) + 1] = -1.0  # (x, y[, z]) in a stance-sole frame: the lateral flips
    s0 = at("swing_plan")  # (x, y, yaw) of the other sole
    sign[s0 + 1] = sign[s0 + 2] = -1.0
    s0 = at("gait_phase")  # (sin, cos) of 2 pi phase: half a stride on
    sign[s0] = sign[s0 + 1] = -1.0
    s0 = at("support")  # (double, left, right)
    index[s0 + 1], index[s0 + 2] = s0 + 2, s0 + 1
    s0 = at("command")  # (vx, vy, yaw rate)
    sign[s0 + 1] = sign[s0 + 2] = -1.0
    act = action_mirror(layout.action_names, model)
    s0 = at("prev_action")
    for k in range(len(act.index)):
        index[s0 + k], sign[s0 + k] = s0 + int(act.index[k]), float(act.sign[k])
    return MirrorMap(np.array(index), np.array(sign))


def action_mirror(names: tuple[str, ...], model: mujoco.MjModel) -> MirrorMap:
    """The mirror of a residual action with these names (`control.residual.action_names`):
    lateral CoM and landing offsets flip, the ankle servo offsets swap sides with their joints'
    signs (`leg_joint_signs`: roll flips, pitch keeps), the rate and the torso pitch keep, the
    torso roll flips."""
    b = (False, True)
    known = {action_names(f, t, r) for f in b for t in b for r in b}
    if tuple(names) not in known:
        raise ConfigError(f"mirror: unknown action layout {names!r}")
    idx = {n: i for i, n in enumerate(names)}
    index, sign = list(range(len(names))), [1.0] * len(names)
    for n in ("com_y", "foothold_y", "torso_roll"):
        if n in idx:
            sign[idx[n]] = -1.0
    joint_sign = dict(zip(LEFT_LEG_JOINTS, leg_joint_signs(model), strict=True))
    for joint in ("ankle_pitch", "ankle_roll"):
        s = float(joint_sign[f"left_{joint}"])
        left, right = idx[f"left_{joint}"], idx[f"right_{joint}"]
        index[left], index[right] = right, left
        sign[left] = sign[right] = s
    return MirrorMap(np.array(index), np.array(sign))


def mirror_maps(env) -> tuple[MirrorMap, MirrorMap]:
    """The observation and action mirror maps of a `MahruWalkEnv` (wrapped or not)."""
    u = env.unwrapped
    layout, model = u.observation_layout, u.session.model
    return observation_mirror(layout, model), action_mirror(layout.action_names, model)
