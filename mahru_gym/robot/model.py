"""The MAHRU-R model: asset paths, names in qpos order, loaders for MuJoCo and Pinocchio.

One MJCF (``assets/mahru_r.xml``) is the single source of truth. MuJoCo loads it through a
scene file that includes it; Pinocchio parses the same robot file, whose ``<freejoint>``
becomes a free-flyer root, so both models have ``nq = 41`` and ``nv = 40`` with the joints
in the same order. Configurations differ only in the root quaternion order and velocity
frames; see :mod:`mahru_gym.robot.convert`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin

from mahru_gym.errors import ModelError
from mahru_gym.robot.convert import mj_qpos_to_pin
from mahru_gym.robot.names import (
    ACTUATED_JOINTS,
    ANKLE_FT_SITES,
    FOOT_GEOMS,
    FORCE_SENSORS,
    HEAD_GEOM,
    HOME_KEYFRAME,
    IMU_SENSORS,
    IMU_SITE,
    LEFT_SOLE_SITE,
    LEG_JOINTPOS_SENSORS,
    LEG_JOINTVEL_SENSORS,
    PELVIS_BODY,
    RIGHT_SOLE_SITE,
    ROBOT_XML,
    ROOT_JOINT,
    SCENE_XMLS,
    SOLE_SITES,
    TERRAIN_HFIELD,
    TORQUE_SENSORS,
    WRIST_FT_SITES,
)
from mahru_gym.robot.spec import RobotSpec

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


def load_mujoco(
    scene: str = "flat", ramped_servos: bool = False, hfield_cell_m: float | None = None
) -> mujoco.MjModel:
    """Compiles a MuJoCo scene with MAHRU-R in it.

    Args:
        scene: ``"flat"`` (plane floor) or ``"terrain"`` (heightfield named ``"terrain"`` over
            24 m x 24 m, 401 x 401 samples 6 cm apart, flat until the caller writes
            ``hfield_data``).
        ramped_servos: compile the MJCF's position servos with an integrated target: each
            actuator's activation ``act`` [rad] is its position target and ``ctrl`` is the
            target's rate [rad/s] (``dyntype="integrator"``, ``actearly``: the force of a step
            uses the target at its end). The servo law, gains and force limits stay the MJCF's,
            ``kp (act - q) - kv qd``; a control loop sets ``ctrl = (target - act) / T`` once per
            tick of length T and MuJoCo ramps the target linearly at the physics rate
            (`mahru_gym.sim.session`). False: plain position servos, ``ctrl`` is the target.
        hfield_cell_m: terrain scene only: the heightfield's sample spacing [m] over the same
            area (None: the scene's 6 cm). A sole box collides with every cell under it (one
            contact per triangle prism), so coarser cells make rough-ground physics cheaper.

    Returns:
        The compiled model (timestep 1 ms, implicitfast integrator).

    Raises:
        ModelError: if ``scene`` is unknown or the model lacks a required name.
    """
    if scene not in SCENE_XMLS:
        raise ModelError(f"unknown scene {scene!r}; allowed: {', '.join(map(repr, SCENE_XMLS))}")
    if hfield_cell_m is not None and scene != "terrain":
        raise ModelError(f"hfield_cell_m: only the terrain scene has a heightfield, not {scene!r}")
    if hfield_cell_m is not None and not (math.isfinite(hfield_cell_m) and hfield_cell_m > 0):
        raise ModelError(f"hfield_cell_m = {hfield_cell_m}: expected a positive length [m]")
    if ramped_servos or hfield_cell_m is not None:
        spec = mujoco.MjSpec.from_file(str(SCENE_XMLS[scene]))
        if ramped_servos:
            for act in spec.actuators:
                act.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR
                act.actearly = 1
        if hfield_cell_m is not None:
            hf = spec.hfield(TERRAIN_HFIELD)
            hf.nrow = round(2 * hf.size[1] / hfield_cell_m) + 1  # rows along y
            hf.ncol = round(2 * hf.size[0] / hfield_cell_m) + 1
            hf.userdata = np.zeros(hf.nrow * hf.ncol)  # flat, as the scene's own
        model = spec.compile()
    else:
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
