"""Names of MAHRU-R's joints, bodies, sites and sensors in the MJCF, and its asset paths.

Plain constants (no MuJoCo or Pinocchio import), so that the controllers and the pattern layer
can name the robot's parts without loading a simulator; the loaders are in
:mod:`mahru_gym.robot.model`.
"""

from __future__ import annotations

from pathlib import Path

ASSETS_DIR = Path(__file__).resolve().parent / "assets"
ROBOT_XML = ASSETS_DIR / "mahru_r.xml"
SCENE_XMLS = {"flat": ASSETS_DIR / "scene_flat.xml", "terrain": ASSETS_DIR / "scene_terrain.xml"}

ROOT_JOINT = "root"
PELVIS_BODY = "pelvis"
TORSO_BODY = "torso"
HEAD_GEOM = "head"
HOME_KEYFRAME = "home"
TERRAIN_HFIELD = "terrain"

_LEG = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
_ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_yaw", "wrist_pitch")
_HAND = ("thumb", "index", "middle", "ring")

LEFT_LEG_JOINTS = tuple(f"left_{j}" for j in _LEG)
RIGHT_LEG_JOINTS = tuple(f"right_{j}" for j in _LEG)
LEFT_ARM_JOINTS = tuple(f"left_{j}" for j in _ARM)
RIGHT_ARM_JOINTS = tuple(f"right_{j}" for j in _ARM)
LEFT_HAND_JOINTS = tuple(f"left_{j}" for j in _HAND)
RIGHT_HAND_JOINTS = tuple(f"right_{j}" for j in _HAND)
HEAD_JOINTS = ("neck_yaw", "neck_pitch")
LEG_JOINTS = LEFT_LEG_JOINTS + RIGHT_LEG_JOINTS
#: The 34 actuated joints in qpos order (qpos[7:], qvel[6:], ctrl[:]).
ACTUATED_JOINTS = (
    LEG_JOINTS
    + LEFT_ARM_JOINTS
    + LEFT_HAND_JOINTS
    + RIGHT_ARM_JOINTS
    + RIGHT_HAND_JOINTS
    + HEAD_JOINTS
)

IMU_SITE = "imu"
LEFT_SOLE_SITE = "left_sole"
RIGHT_SOLE_SITE = "right_sole"
SOLE_SITES = (LEFT_SOLE_SITE, RIGHT_SOLE_SITE)
ANKLE_FT_SITES = ("left_ankle_ft", "right_ankle_ft")
WRIST_FT_SITES = ("left_wrist_ft", "right_wrist_ft")
FOOT_GEOMS = ("left_foot", "right_foot")

IMU_GYRO_SENSOR = "imu_gyro"
IMU_ACCEL_SENSOR = "imu_accel"
IMU_QUAT_SENSOR = "imu_quat"
IMU_LINVEL_SENSOR = "imu_linvel"
IMU_SENSORS = (IMU_GYRO_SENSOR, IMU_ACCEL_SENSOR, IMU_QUAT_SENSOR, IMU_LINVEL_SENSOR)
#: Force/torque sensor names, in the order left ankle, right ankle, left wrist, right wrist.
FORCE_SENSORS = ("left_ankle_force", "right_ankle_force", "left_wrist_force", "right_wrist_force")
TORQUE_SENSORS = (
    "left_ankle_torque",
    "right_ankle_torque",
    "left_wrist_torque",
    "right_wrist_torque",
)
LEG_JOINTPOS_SENSORS = tuple(f"{j}_pos" for j in LEG_JOINTS)
LEG_JOINTVEL_SENSORS = tuple(f"{j}_vel" for j in LEG_JOINTS)
