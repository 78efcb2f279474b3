"""Solve a symmetric standing pose with flat soles and a given CoM height.

The ``home`` keyframe in ``assets/mahru_r.xml`` is the output of :func:`solve_standing_pose`
at 0.65 m; regenerate it after editing the model with::

    python -m mahru_gym.robot.keyframe
"""

from __future__ import annotations

import mujoco
import numpy as np

from mahru_gym.errors import ModelError
from mahru_gym.robot.names import ROBOT_XML, SOLE_SITES

#: Arm posture of the home keyframe [rad]: arms slightly away from the body, elbows bent.
HOME_ARM_POSE = {
    "left_shoulder_roll": 0.1,
    "right_shoulder_roll": -0.1,
    "left_elbow": -0.3,
    "right_elbow": -0.3,
}


def solve_standing_pose(
    model: mujoco.MjModel,
    com_height_m: float = 0.65,
    joint_pose: dict[str, float] | None = None,
    tol_m: float = 1e-10,
) -> np.ndarray:
    """Finds a standing ``qpos``: soles flat at z = 0, CoM at ``com_height_m`` over the feet.

    The pelvis stays upright with zero yaw, hip yaw/roll and ankle roll are zero (feet at the
    hip spacing), and both legs share hip pitch ``h`` and knee ``k`` with ankle pitch
    ``-(h + k)`` so the soles stay flat. Newton's method on ``(h, k)`` puts the whole-body CoM
    at ``com_height_m`` above the soles and over the midpoint of the sole centres in x; the
    root is then placed so that the sole centres lie at x = 0, z = 0.

    Args:
        model: compiled MAHRU-R model (robot or scene).
        com_height_m: CoM height above the soles [m].
        joint_pose: fixed angles [rad] of other joints (default :data:`HOME_ARM_POSE`).
        tol_m: convergence tolerance on the CoM residual [m].

    Returns:
        qpos (nq,) in MuJoCo convention.

    Raises:
        ModelError: if Newton's method does not converge.
    """
    data = mujoco.MjData(model)
    qpos = model.qpos0.copy()
    for name, angle in (HOME_ARM_POSE if joint_pose is None else joint_pose).items():
        qpos[model.joint(name).qposadr[0]] = angle
    x = np.array([-0.4, 0.8])
    for _ in range(50):
        r = _residual(model, data, qpos, x, com_height_m)
        if np.max(np.abs(r)) < tol_m:
            return _place_on_floor(model, data, _set_legs(model, qpos, x))
        jac = np.empty((2, 2))
        for i, dx in enumerate(np.eye(2) * 1e-7):
            jac[:, i] = (_residual(model, data, qpos, x + dx, com_height_m) - r) / 1e-7
        x = x - np.linalg.solve(jac, r)
    raise ModelError(f"standing pose for a CoM height of {com_height_m} m did not converge")


def _set_legs(model: mujoco.MjModel, qpos: np.ndarray, x: np.ndarray) -> np.ndarray:
    qpos = qpos.copy()
    hip, knee = x
    for side in ("left", "right"):
        for joint, angle in (("hip_pitch", hip), ("knee", knee), ("ankle_pitch", -hip - knee)):
            qpos[model.joint(f"{side}_{joint}").qposadr[0]] = angle
    return qpos


def _soles_and_com(model, data, qpos):
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    p_world_soles = np.array([data.site(name).xpos for name in SOLE_SITES])
    return p_world_soles.mean(axis=0), data.subtree_com[0].copy()


def _residual(model, data, qpos, x, com_height_m):
    p_world_mid, p_world_com = _soles_and_com(model, data, _set_legs(model, qpos, x))
    return np.array(
        [p_world_com[0] - p_world_mid[0], p_world_com[2] - p_world_mid[2] - com_height_m]
    )


def _place_on_floor(model, data, qpos):
    p_world_mid, _ = _soles_and_com(model, data, qpos)
    qpos = qpos.copy()
    qpos[0] -= p_world_mid[0]
    qpos[2] -= p_world_mid[2]
    return qpos


def format_keyframe(qpos: np.ndarray, name: str = "home", digits: int = 7) -> str:
    """Formats ``<key>`` MJCF text with ``qpos`` and ``ctrl = qpos[7:]`` (servo holds it)."""

    def fmt(values: np.ndarray) -> str:
        text = (f"{v:.{digits}f}".rstrip("0").rstrip(".") for v in values)
        return " ".join("0" if t in ("", "-0") else t for t in text)

    return f'<key name="{name}"\n  qpos="{fmt(qpos)}"\n  ctrl="{fmt(qpos[7:])}"/>'


def main() -> None:
    """Prints the home keyframe of the robot MJCF, to paste into ``<keyframe>``."""
    model = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    print(format_keyframe(solve_standing_pose(model)))


if __name__ == "__main__":
    main()
