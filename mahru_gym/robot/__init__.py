"""MAHRU-R robot model: MJCF assets, names, MuJoCo and Pinocchio loaders, state conversion.

The standing-pose solver behind the ``home`` keyframe lives in
:mod:`mahru_gym.robot.keyframe` (``solve_standing_pose``); it is not re-exported here so that
``python -m mahru_gym.robot.keyframe`` runs cleanly. The names and `RobotSpec` import no
simulator; the loaders (``load_mujoco``, ``load_pinocchio``, ...) import MuJoCo on first use.
"""

from mahru_gym.robot.convert import (
    mj_qacc_to_pin,
    mj_qfrc_to_pin,
    mj_qpos_to_pin,
    mj_qvel_to_pin,
    pin_a_to_mj,
    pin_q_to_mj,
    pin_tau_to_mj,
    pin_v_to_mj,
)
from mahru_gym.robot.names import (
    ACTUATED_JOINTS,
    ANKLE_FT_SITES,
    FOOT_GEOMS,
    FORCE_SENSORS,
    HEAD_GEOM,
    HEAD_JOINTS,
    HOME_KEYFRAME,
    IMU_ACCEL_SENSOR,
    IMU_GYRO_SENSOR,
    IMU_LINVEL_SENSOR,
    IMU_QUAT_SENSOR,
    IMU_SENSORS,
    IMU_SITE,
    LEFT_ARM_JOINTS,
    LEFT_HAND_JOINTS,
    LEFT_LEG_JOINTS,
    LEFT_SOLE_SITE,
    LEG_JOINTPOS_SENSORS,
    LEG_JOINTS,
    LEG_JOINTVEL_SENSORS,
    PELVIS_BODY,
    RIGHT_ARM_JOINTS,
    RIGHT_HAND_JOINTS,
    RIGHT_LEG_JOINTS,
    RIGHT_SOLE_SITE,
    ROBOT_XML,
    ROOT_JOINT,
    SCENE_XMLS,
    SOLE_SITES,
    TERRAIN_HFIELD,
    TORQUE_SENSORS,
    TORSO_BODY,
    WRIST_FT_SITES,
)
from mahru_gym.robot.spec import RobotSpec

_LOADERS = {"add_site_frame", "check_mujoco_model", "load_mujoco", "load_pinocchio", "robot_spec"}


def __getattr__(name: str):
    """The MuJoCo/Pinocchio loaders, imported on first use: importing the names (e.g. from
    the controllers) does not import MuJoCo."""
    if name in _LOADERS:
        from mahru_gym.robot import model

        return getattr(model, name)
    raise AttributeError(f"module 'mahru_gym.robot' has no attribute {name!r}")


__all__ = [
    "ACTUATED_JOINTS",
    "ANKLE_FT_SITES",
    "FOOT_GEOMS",
    "FORCE_SENSORS",
    "HEAD_GEOM",
    "HEAD_JOINTS",
    "HOME_KEYFRAME",
    "IMU_ACCEL_SENSOR",
    "IMU_GYRO_SENSOR",
    "IMU_LINVEL_SENSOR",
    "IMU_QUAT_SENSOR",
    "IMU_SENSORS",
    "IMU_SITE",
    "LEFT_ARM_JOINTS",
    "LEFT_HAND_JOINTS",
    "LEFT_LEG_JOINTS",
    "LEFT_SOLE_SITE",
    "LEG_JOINTPOS_SENSORS",
    "LEG_JOINTS",
    "LEG_JOINTVEL_SENSORS",
    "PELVIS_BODY",
    "RIGHT_ARM_JOINTS",
    "RIGHT_HAND_JOINTS",
    "RIGHT_LEG_JOINTS",
    "RIGHT_SOLE_SITE",
    "ROBOT_XML",
    "ROOT_JOINT",
    "SCENE_XMLS",
    "SOLE_SITES",
    "TERRAIN_HFIELD",
    "TORQUE_SENSORS",
    "TORSO_BODY",
    "WRIST_FT_SITES",
    "RobotSpec",
    "add_site_frame",
    "check_mujoco_model",
    "load_mujoco",
    "load_pinocchio",
    "mj_qacc_to_pin",
    "mj_qfrc_to_pin",
    "mj_qpos_to_pin",
    "mj_qvel_to_pin",
    "pin_a_to_mj",
    "pin_q_to_mj",
    "pin_tau_to_mj",
    "pin_v_to_mj",
    "robot_spec",
]
