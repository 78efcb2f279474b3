"""The MAHRU-R model: asset paths, names in qpos order, loaders for MuJoCo and Pinocchio.

One MJCF (``assets/mahru_r.xml``) is the single source of truth. MuJoCo loads it through a
scene file that includes it; Pinocchio parses the same robot file, whose ``<freejoint>``
becomes a free-flyer root, so both models have ``nq = 41`` and ``nv = 40`` with the joints
in the same order. Configurations differ only in the root quaternion order and velocity
frames; see :mod:`mahru_gym.robot.convert`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from mahru_gym.errors import ModelError
from mahru_gym.robot.convert import mj_qpos_to_pin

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

_REQUIRED = (
    (mujoco.mjtObj.mjOBJ_JOINT, (ROOT_JOINT, *ACTUATED_JOINTS)),
    (mujoco.mjtObj.mjOBJ_ACTUATOR, ACTUATED_JOINTS),
    (mujoco.mjtObj.mjOBJ_SITE, (IMU_SITE, *SOLE_SITES, *ANKLE_FT_SITES, *WRIST_FT_SITES)),
    (mujoco.mjtObj.mjOBJ_GEOM, (HEAD_GEOM, *FOOT_GEOMS)),
    (
        mujoco.mjtObj.mjOBJ_SENSOR,
        IMU_SENSORS + FORCE_SENSORS + TORQUE_SENSORS + LEG_JOINTPOS_SENSORS + LEG_JOINTVEL_SENSORS,
    ),
    (mujoco.mjtObj.mjOBJ_KEY, (HOME_KEYFRAME,)),
)


def load_mujoco(scene: str = "flat") -> mujoco.MjModel:
    """Compiles a MuJoCo scene with MAHRU-R in it.

    Args:
        scene: ``"flat"`` (plane floor) or ``"terrain"`` (128 x 128 heightfield named
            ``"terrain"`` over 10 m x 10 m, flat until the caller writes ``hfield_data``).

    Returns:
        The compiled model (timestep 1 ms, implicitfast integrator).

    Raises:
        ModelError: if ``scene`` is unknown or the model lacks a required name.
    """
    if scene not in SCENE_XMLS:
        raise ModelError(f"unknown scene {scene!r}; allowed: {', '.join(map(repr, SCENE_XMLS))}")
    model = mujoco.MjModel.from_xml_path(str(SCENE_XMLS[scene]))
    check_mujoco_model(model)
    return model


def check_mujoco_model(model: mujoco.MjModel) -> None:
    """Checks that ``model`` has every joint, actuator, site, sensor and key this package names.

    Raises:
        ModelError: naming the missing items, or if the actuated joints are not in qpos order.
    """
    missing = [
        f"{obj.name.removeprefix('mjOBJ_').lower()} {name!r}"
        for obj, names in _REQUIRED
        for name in names
        if mujoco.mj_name2id(model, obj, name) < 0
    ]
    if missing:
        raise ModelError(f"MAHRU-R model lacks: {', '.join(missing)}")
    adr = [int(model.joint(name).qposadr[0]) for name in ACTUATED_JOINTS]
    if adr != list(range(7, 7 + len(ACTUATED_JOINTS))):
        raise ModelError(f"actuated joints must occupy qpos[7:41] in the order {ACTUATED_JOINTS}")


@dataclass(frozen=True)
class RobotSpec:
    """Numbers of MAHRU-R that planners and controllers need, read from a compiled model.

    Attributes:
        total_mass_kg: whole-robot mass [kg].
        foot_length_m: sole length along the foot x axis [m].
        foot_width_m: sole width along the foot y axis [m].
        p_lfoot_lsole: left sole site in the left foot (ankle-roll) body frame, (3,) [m].
        p_rfoot_rsole: right sole site in the right foot body frame, (3,) [m].
        hip_spacing_m: lateral distance between the two hip centres [m].
        thigh_length_m: hip centre to knee axis [m].
        shank_length_m: knee axis to ankle axis [m].
        q_lower: lower joint limits of the 34 actuated joints, (34,) [rad].
        q_upper: upper joint limits, (34,) [rad].
        torque_limit: actuator torque limits (symmetric), (34,) [N*m].
        kp: servo stiffness, (34,) [N*m/rad].
        kv: servo damping, (34,) [N*m*s/rad].
        timestep_s: physics time step [s].
    """

    total_mass_kg: float
    foot_length_m: float
    foot_width_m: float
    p_lfoot_lsole: np.ndarray
    p_rfoot_rsole: np.ndarray
    hip_spacing_m: float
    thigh_length_m: float
    shank_length_m: float
    q_lower: np.ndarray
    q_upper: np.ndarray
    torque_limit: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    timestep_s: float


def robot_spec(model: mujoco.MjModel) -> RobotSpec:
    """Reads a :class:`RobotSpec` from a compiled MuJoCo model (robot or scene).

    Raises:
        ModelError: if the foot geoms are not boxes.
    """
    left_foot = model.geom(FOOT_GEOMS[0])
    if left_foot.type[0] != mujoco.mjtGeom.mjGEOM_BOX:
        raise ModelError(f"foot geom {FOOT_GEOMS[0]!r} must be a box to define the sole size")
    jnt = [model.joint(name).id for name in ACTUATED_JOINTS]
    act = [model.actuator(name).id for name in ACTUATED_JOINTS]
    hips = [model.body(model.joint(f"{s}_hip_yaw").bodyid[0]).pos for s in ("left", "right")]
    return RobotSpec(
        total_mass_kg=float(model.body_subtreemass[model.body(PELVIS_BODY).id]),
        foot_length_m=2.0 * float(left_foot.size[0]),
        foot_width_m=2.0 * float(left_foot.size[1]),
        p_lfoot_lsole=model.site(LEFT_SOLE_SITE).pos.copy(),
        p_rfoot_rsole=model.site(RIGHT_SOLE_SITE).pos.copy(),
        hip_spacing_m=float(hips[0][1] - hips[1][1]),
        thigh_length_m=float(-model.body("left_shank").pos[2]),
        shank_length_m=float(-model.body("left_ankle_link").pos[2]),
        q_lower=model.jnt_range[jnt, 0].copy(),
        q_upper=model.jnt_range[jnt, 1].copy(),
        torque_limit=model.actuator_forcerange[act, 1].copy(),
        kp=model.actuator_gainprm[act, 0].copy(),
        kv=-model.actuator_biasprm[act, 2].copy(),
        timestep_s=float(model.opt.timestep),
    )


def load_pinocchio() -> pin.Model:
    """Builds the Pinocchio model of MAHRU-R from the same robot MJCF as MuJoCo.

    The free joint ``root`` becomes a free-flyer (q = pos, quat x,y,z,w; v local frame).
    Every MJCF site is an ``OP_FRAME`` of the same name (the sole frames ``left_sole`` and
    ``right_sole`` included; they are added from the MuJoCo sites if a parser skips them).
    ``effortLimit`` is filled from the actuators' ``forcerange``, the root translation limits
    are set to +-inf, and ``referenceConfigurations["home"]`` holds the home keyframe in
    Pinocchio's convention.

    Raises:
        ModelError: if the joint order differs from MuJoCo's or the root is not a free flyer.
    """
    model = pin.buildModelFromMJCF(str(ROBOT_XML))
    mj_model = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    names = tuple(model.names)[1:]
    if names != (ROOT_JOINT, *ACTUATED_JOINTS):
        raise ModelError(f"Pinocchio joint order {names} differs from {ACTUATED_JOINTS}")
    if model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ModelError(f"root joint parsed as {model.joints[1].shortname()}, not a free flyer")
    for site in (IMU_SITE, *SOLE_SITES, *ANKLE_FT_SITES, *WRIST_FT_SITES):
        if not model.existFrame(site):
            add_site_frame(model, mj_model, site)
    effort = model.effortLimit.copy()
    effort[6:] = [mj_model.actuator(name).forcerange[1] for name in ACTUATED_JOINTS]
    model.effortLimit = effort
    lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    lower[:3], upper[:3] = -np.inf, np.inf
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    model.referenceConfigurations[HOME_KEYFRAME] = mj_qpos_to_pin(mj_model.key(HOME_KEYFRAME).qpos)
    return model


def add_site_frame(
    model: pin.Model, mj_model: mujoco.MjModel, site: str, frame_name: str | None = None
) -> int:
    """Adds a Pinocchio ``OP_FRAME`` at the pose of a MuJoCo site.

    Args:
        model: Pinocchio model built from the same MJCF as ``mj_model`` (modified in place).
        mj_model: compiled MuJoCo model holding ``site``.
        site: MuJoCo site name.
        frame_name: name of the new frame (default: the site name).

    Returns:
        The new frame's id.
    """
    mj_site = mj_model.site(site)
    body = mj_model.body(mj_site.bodyid[0]).name
    parent = model.getFrameId(body, pin.BODY)
    if parent >= len(model.frames):
        raise ModelError(f"Pinocchio model has no body frame {body!r} for site {site!r}")
    quat_wxyz = mj_site.quat
    T_body_site = pin.SE3(pin.Quaternion(*quat_wxyz).toRotationMatrix(), mj_site.pos.copy())
    T_joint_site = model.frames[parent].placement * T_body_site
    frame = pin.Frame(
        frame_name or site, model.frames[parent].parentJoint, parent, T_joint_site, pin.OP_FRAME
    )
    return model.addFrame(frame)
