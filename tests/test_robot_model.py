"""Tests of the MAHRU-R MJCF, its names and the MuJoCo side of mahru_gym.robot."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mahru_gym.errors import ModelError
from mahru_gym.robot import (
    ACTUATED_JOINTS,
    FOOT_GEOMS,
    FORCE_SENSORS,
    HEAD_GEOM,
    HEAD_JOINTS,
    HOME_KEYFRAME,
    IMU_SITE,
    LEFT_ARM_JOINTS,
    LEFT_HAND_JOINTS,
    LEFT_LEG_JOINTS,
    LEG_JOINTPOS_SENSORS,
    LEG_JOINTS,
    LEG_JOINTVEL_SENSORS,
    PELVIS_BODY,
    RIGHT_ARM_JOINTS,
    RIGHT_HAND_JOINTS,
    RIGHT_LEG_JOINTS,
    ROBOT_XML,
    SOLE_SITES,
    TORQUE_SENSORS,
    check_mujoco_model,
    load_mujoco,
    robot_spec,
)
from mahru_gym.robot.keyframe import solve_standing_pose
from mahru_gym.sim.terrain import hfield_geometry, make_heights, write_heights

SCENES = ("flat", "terrain")
GRAVITY = 9.81
S = mujoco.mjtSensor


@pytest.fixture(scope="module")
def flat() -> mujoco.MjModel:
    return load_mujoco("flat")


def home_data(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(HOME_KEYFRAME).id)
    mujoco.mj_forward(model, data)
    return data


@pytest.mark.parametrize("scene", SCENES)
def test_scene_compiles_with_robot_options(scene: str) -> None:
    model = load_mujoco(scene)
    assert (model.nq, model.nv, model.nu) == (41, 40, 34)
    assert model.opt.timestep == pytest.approx(0.001)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.nhfield == (1 if scene == "terrain" else 0)
    # the terrain scene's own <option> adds sparse Jacobians without resetting the robot's
    sparse = mujoco.mjtJacobian.mjJAC_SPARSE
    assert (model.opt.jacobian == sparse) == (scene == "terrain")


def test_terrain_scene_keeps_sparse_jacobians_when_edited() -> None:
    """The env's path (MjSpec: ramped servos, other cells) compiles the scene's options too."""
    model = load_mujoco("terrain", ramped_servos=True, hfield_cell_m=0.12)
    assert model.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_sparse_jacobians_are_the_same_physics() -> None:
    """MuJoCo's sparse and dense constraint Jacobians (the terrain scene's choice, against
    MuJoCo's own for this model size) give the same step: the robot at home on 2 cm bumps."""
    model = load_mujoco("terrain")
    _, nrow, ncol, hx, hy, _ = hfield_geometry(model)
    rng = np.random.default_rng(0)
    write_heights(model, make_heights(rng, (nrow, ncol), (hx, hy), 0.02, 0.15, flat_radius_m=0.0))
    out = []
    for jac in (mujoco.mjtJacobian.mjJAC_DENSE, mujoco.mjtJacobian.mjJAC_SPARSE):
        model.opt.jacobian = jac
        data = home_data(model)
        ncon = data.ncon
        mujoco.mj_step(model, data)
        out.append((ncon, data.qpos.copy(), data.qvel.copy(), data.efc_force[: data.nefc].copy()))
    (n_d, q_d, v_d, f_d), (n_s, q_s, v_s, f_s) = out
    assert n_d == n_s > 8, n_d  # both soles on the bumps
    np.testing.assert_allclose(q_s, q_d, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v_s, v_d, rtol=0, atol=1e-9)
    np.testing.assert_allclose(f_s, f_d, rtol=1e-9, atol=1e-9)


def test_unknown_scene_is_a_model_error() -> None:
    with pytest.raises(ModelError, match="unknown scene 'ice'; allowed: 'flat', 'terrain'"):
        load_mujoco("ice")


def test_model_without_a_required_sensor_is_a_model_error() -> None:
    spec = mujoco.MjSpec.from_file(str(ROBOT_XML))
    spec.delete(spec.sensor("imu_gyro"))
    with pytest.raises(ModelError, match="MAHRU-R model lacks: sensor 'imu_gyro'"):
        check_mujoco_model(spec.compile())


def test_total_mass_is_table1_weight(flat: mujoco.MjModel) -> None:
    assert mujoco.mj_getTotalmass(flat) == pytest.approx(50.0, abs=0.1)
    assert robot_spec(flat).total_mass_kg == pytest.approx(50.0, abs=0.1)


def test_every_body_has_explicit_plausible_inertia(flat: mujoco.MjModel) -> None:
    masses = flat.body_mass[1:]
    assert np.all(masses > 0.0)
    inertia = flat.body_inertia[1:]
    assert np.all(inertia > 0.0)
    assert np.all(inertia.sum(axis=1) - 2.0 * inertia.max(axis=1) >= -1e-12)  # triangle rule


def test_standing_height_is_table1_height(flat: mujoco.MjModel) -> None:
    data = mujoco.MjData(flat)  # zero joint angles: straight legs, upright
    mujoco.mj_kinematics(flat, data)
    head = flat.geom(HEAD_GEOM)
    assert head.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
    head_top_z = data.geom(HEAD_GEOM).xpos[2] + head.size[0]
    sole_z = min(data.site(name).xpos[2] for name in SOLE_SITES)
    assert head_top_z - sole_z == pytest.approx(1.35, abs=0.02)
    foot = flat.geom(FOOT_GEOMS[0])
    assert data.geom(FOOT_GEOMS[0]).xpos[2] - foot.size[2] == pytest.approx(sole_z, abs=1e-9)


def test_table1_dof_groups_in_qpos_order(flat: mujoco.MjModel) -> None:
    groups = {
        LEFT_LEG_JOINTS: 6,
        RIGHT_LEG_JOINTS: 6,
        LEFT_ARM_JOINTS: 6,
        RIGHT_ARM_JOINTS: 6,
        LEFT_HAND_JOINTS: 4,
        RIGHT_HAND_JOINTS: 4,
        HEAD_JOINTS: 2,
    }
    for joints, dof in groups.items():
        assert len(joints) == dof
    assert len(ACTUATED_JOINTS) == 34
    assert flat.joint(0).name == "root" and flat.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert flat.body(flat.jnt_bodyid[0]).name == PELVIS_BODY
    names_in_qpos_order = tuple(flat.joint(j).name for j in range(1, flat.njnt))
    assert names_in_qpos_order == ACTUATED_JOINTS
    assert [flat.joint(j).qposadr[0] for j in LEG_JOINTS] == list(range(7, 19))
    assert LEFT_LEG_JOINTS[:4] == ("left_hip_yaw", "left_hip_roll", "left_hip_pitch", "left_knee")


def test_all_sensors_present_on_the_right_objects(flat: mujoco.MjModel) -> None:
    imu = flat.site(IMU_SITE)
    assert flat.body(imu.bodyid[0]).name == PELVIS_BODY
    expected = {"imu_gyro": S.mjSENS_GYRO, "imu_accel": S.mjSENS_ACCELEROMETER}
    expected |= {"imu_quat": S.mjSENS_FRAMEQUAT, "imu_linvel": S.mjSENS_VELOCIMETER}
    expected |= dict.fromkeys(FORCE_SENSORS, S.mjSENS_FORCE)
    expected |= dict.fromkeys(TORQUE_SENSORS, S.mjSENS_TORQUE)
    expected |= dict.fromkeys(LEG_JOINTPOS_SENSORS, S.mjSENS_JOINTPOS)
    expected |= dict.fromkeys(LEG_JOINTVEL_SENSORS, S.mjSENS_JOINTVEL)
    for name, sensor_type in expected.items():
        assert flat.sensor(name).type[0] == sensor_type, name
    for name in FORCE_SENSORS + TORQUE_SENSORS:
        site = flat.site(flat.sensor(name).objid[0])
        part = "foot" if "ankle" in name else "hand"
        assert flat.body(site.bodyid[0]).name == f"{name.split('_')[0]}_{part}"
    for joint, sensor in zip(LEG_JOINTS, LEG_JOINTPOS_SENSORS, strict=True):
        assert flat.joint(flat.sensor(sensor).objid[0]).name == joint


def test_actuators_are_position_servos_named_after_joints(flat: mujoco.MjModel) -> None:
    for name in ACTUATED_JOINTS:
        act = flat.actuator(name)
        assert flat.joint(act.trnid[0]).name == name
        kp, kv = act.gainprm[0], -act.biasprm[2]
        assert kp > 0 and kv > 0 and act.biasprm[1] == -kp
        assert act.forcerange[0] == -act.forcerange[1] and act.forcerange[1] > 0
        assert not act.ctrllimited[0]
    spec = robot_spec(flat)
    assert spec.torque_limit[LEG_JOINTS.index("left_knee")] >= 150.0
    assert spec.torque_limit[ACTUATED_JOINTS.index("left_index")] == pytest.approx(1.0)


def test_only_the_feet_collide(flat: mujoco.MjModel) -> None:
    floor = flat.geom("floor").id
    colliders = {
        flat.body(flat.geom_bodyid[g]).name
        for g in range(flat.ngeom)
        if g != floor and (flat.geom_contype[g] or flat.geom_conaffinity[g])
    }
    assert colliders == {"left_foot", "right_foot"}


def test_robot_spec_is_read_from_the_model(flat: mujoco.MjModel) -> None:
    spec = robot_spec(flat)
    assert (spec.foot_length_m, spec.foot_width_m) == pytest.approx((0.22, 0.12))
    np.testing.assert_allclose(spec.p_lfoot_lsole, [0.02, 0.0, -0.075])
    np.testing.assert_allclose(spec.p_rfoot_rsole, [0.02, 0.0, -0.075])
    assert spec.hip_spacing_m == pytest.approx(0.18)
    assert spec.kp.shape == spec.q_lower.shape == (34,)
    edited = load_mujoco("flat")
    edited.geom_size[edited.geom(FOOT_GEOMS[0]).id, :2] = (0.125, 0.07)
    assert robot_spec(edited).foot_length_m == pytest.approx(0.25)
    assert robot_spec(edited).foot_width_m == pytest.approx(0.14)


def test_home_com_is_over_the_feet_midpoint(flat: mujoco.MjModel) -> None:
    data = home_data(flat)
    p_world_soles = np.array([data.site(name).xpos for name in SOLE_SITES])
    np.testing.assert_allclose(p_world_soles[:, 2], 0.0, atol=1e-3)
    np.testing.assert_allclose(p_world_soles[:, :2], [[0.0, 0.09], [0.0, -0.09]], atol=1e-3)
    for name in SOLE_SITES:  # flat soles: sole frame z axis vertical
        assert data.site(name).xmat.reshape(3, 3)[2, 2] == pytest.approx(1.0, abs=1e-9)
    p_world_com = data.subtree_com[0]
    assert p_world_com[2] == pytest.approx(0.65, abs=0.005)
    np.testing.assert_allclose(p_world_com[:2], p_world_soles.mean(axis=0)[:2], atol=0.005)
    np.testing.assert_allclose(flat.key(HOME_KEYFRAME).ctrl, flat.key(HOME_KEYFRAME).qpos[7:])


def test_home_keyframe_matches_the_solver(flat: mujoco.MjModel) -> None:
    np.testing.assert_allclose(solve_standing_pose(flat), flat.key(HOME_KEYFRAME).qpos, atol=1e-6)


@pytest.mark.parametrize("scene", SCENES)
def test_noisy_control_for_one_second_raises_no_warnings(scene: str) -> None:
    model = load_mujoco(scene)
    rng = np.random.default_rng(0)
    if scene == "terrain":
        model.hfield_data[:] = rng.uniform(0.0, 0.05, model.hfield_data.shape)  # 0-1 cm bumps
    data = home_data(model)
    data.qpos[2] += 0.012
    ctrl_home = model.key(HOME_KEYFRAME).ctrl
    for _ in range(round(1.0 / model.opt.timestep)):
        data.ctrl[:] = ctrl_home + rng.normal(0.0, 0.1, model.nu)
        mujoco.mj_step(model, data)
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert np.all(np.isfinite(data.qpos))


def test_stands_still_for_five_seconds_at_home(flat: mujoco.MjModel) -> None:
    data = home_data(flat)
    z0 = data.qpos[2]
    fz = []
    for step in range(5000):
        mujoco.mj_step(flat, data)
        assert abs(data.qpos[2] - z0) < 0.02, f"pelvis moved at step {step}"
        if step >= 4000:
            fz.append([data.sensor(name).data[2] for name in FORCE_SENSORS[:2]])
    assert data.site(IMU_SITE).xmat.reshape(3, 3)[2, 2] > np.cos(np.radians(2.0))
    # Force sensors read the parent (ankle link) on the child (foot) in the site frame:
    # standing, each reads about -(weight - feet)/2 along z.
    m_feet = 2.0 * flat.body_subtreemass[flat.body("left_foot").id]
    supported = (mujoco.mj_getTotalmass(flat) - m_feet) * GRAVITY
    fz_sum = np.mean(fz, axis=0).sum()
    assert -fz_sum == pytest.approx(supported, rel=0.02)
