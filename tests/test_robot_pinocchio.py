"""MuJoCo and Pinocchio built from the same MJCF agree; state conversion round-trips."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from mahru_gym.errors import ModelError
from mahru_gym.robot import (
    ACTUATED_JOINTS,
    HOME_KEYFRAME,
    ROBOT_XML,
    ROOT_JOINT,
    SOLE_SITES,
    add_site_frame,
    load_pinocchio,
    mj_qacc_to_pin,
    mj_qfrc_to_pin,
    mj_qpos_to_pin,
    mj_qvel_to_pin,
    pin_a_to_mj,
    pin_q_to_mj,
    pin_tau_to_mj,
    pin_v_to_mj,
)

N_SAMPLES = 25
TOL = 1e-9


@pytest.fixture(scope="module")
def mj_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ROBOT_XML))


@pytest.fixture(scope="module")
def pin_model() -> pin.Model:
    return load_pinocchio()


def random_state(mj_model: mujoco.MjModel, rng: np.random.Generator) -> tuple:
    """Random MuJoCo (qpos, qvel): random root pose and unit quaternion, joints within limits."""
    qpos = np.empty(mj_model.nq)
    qpos[:3] = rng.uniform(-2.0, 2.0, 3)
    quat = rng.normal(size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    lo, hi = mj_model.jnt_range[1:].T
    qpos[7:] = rng.uniform(lo, hi)
    return qpos, rng.normal(0.0, 1.0, mj_model.nv)


def test_pinocchio_model_matches_mujoco_structure(mj_model, pin_model) -> None:
    assert (pin_model.nq, pin_model.nv) == (mj_model.nq, mj_model.nv)
    assert tuple(pin_model.names)[1:] == (ROOT_JOINT, *ACTUATED_JOINTS)
    assert pin_model.joints[1].shortname() == "JointModelFreeFlyer"
    total = sum(inertia.mass for inertia in pin_model.inertias)
    assert total == pytest.approx(mujoco.mj_getTotalmass(mj_model), abs=1e-12)
    np.testing.assert_allclose(pin_model.armature[6:], mj_model.dof_armature[6:])
    np.testing.assert_allclose(pin_model.lowerPositionLimit[7:], mj_model.jnt_range[1:, 0])
    np.testing.assert_allclose(pin_model.upperPositionLimit[7:], mj_model.jnt_range[1:, 1])
    np.testing.assert_allclose(pin_model.effortLimit[6:], mj_model.actuator_forcerange[:, 1])
    home = mj_qpos_to_pin(mj_model.key(HOME_KEYFRAME).qpos)
    np.testing.assert_allclose(pin_model.referenceConfigurations[HOME_KEYFRAME], home)


def test_sole_sites_are_pinocchio_op_frames(pin_model) -> None:
    for name in SOLE_SITES:
        assert pin_model.existFrame(name)
        assert pin_model.frames[pin_model.getFrameId(name)].type == pin.OP_FRAME


def test_add_site_frame_reproduces_the_parsed_sole_frame(mj_model) -> None:
    model = load_pinocchio()
    for name in SOLE_SITES:
        fid = add_site_frame(model, mj_model, name, frame_name=f"{name}_copy")
        parsed = model.frames[model.getFrameId(name)]
        assert model.frames[fid].parentJoint == parsed.parentJoint
        np.testing.assert_allclose(
            model.frames[fid].placement.homogeneous, parsed.placement.homogeneous
        )


def test_com_and_sole_frames_agree_at_random_configurations(mj_model, pin_model) -> None:
    rng = np.random.default_rng(1)
    mj_data, pin_data = mujoco.MjData(mj_model), pin_model.createData()
    sole_ids = [pin_model.getFrameId(name) for name in SOLE_SITES]
    err_pos, err_rot = 0.0, 0.0
    for _ in range(N_SAMPLES):
        mj_data.qpos[:], _ = random_state(mj_model, rng)
        mujoco.mj_kinematics(mj_model, mj_data)
        mujoco.mj_comPos(mj_model, mj_data)
        q = mj_qpos_to_pin(mj_data.qpos)
        pin.forwardKinematics(pin_model, pin_data, q)
        pin.updateFramePlacements(pin_model, pin_data)
        com = pin.centerOfMass(pin_model, pin_data, q)
        err_pos = max(err_pos, np.abs(com - mj_data.subtree_com[0]).max())
        for name, fid in zip(SOLE_SITES, sole_ids, strict=True):
            T_world_sole = pin_data.oMf[fid]
            err_pos = max(err_pos, np.abs(T_world_sole.translation - mj_data.site(name).xpos).max())
            R_mj = mj_data.site(name).xmat.reshape(3, 3)
            err_rot = max(err_rot, np.abs(T_world_sole.rotation - R_mj).max())
    assert err_pos < TOL
    assert err_rot < TOL


def test_com_and_sole_velocities_agree_at_random_states(mj_model, pin_model) -> None:
    rng = np.random.default_rng(2)
    mj_data, pin_data = mujoco.MjData(mj_model), pin_model.createData()
    sole_vel_mj = np.empty(6)
    for _ in range(N_SAMPLES):
        mj_data.qpos[:], mj_data.qvel[:] = random_state(mj_model, rng)
        mujoco.mj_forward(mj_model, mj_data)
        mujoco.mj_subtreeVel(mj_model, mj_data)
        q, v = mj_qpos_to_pin(mj_data.qpos), mj_qvel_to_pin(mj_data.qpos, mj_data.qvel)
        pin.centerOfMass(pin_model, pin_data, q, v)
        np.testing.assert_allclose(pin_data.vcom[0], mj_data.subtree_linvel[0], rtol=0, atol=TOL)
        pin.updateFramePlacements(pin_model, pin_data)
        for name in SOLE_SITES:
            site_id = mj_model.site(name).id
            mujoco.mj_objectVelocity(
                mj_model, mj_data, mujoco.mjtObj.mjOBJ_SITE, site_id, sole_vel_mj, 1
            )  # [angular; linear] in the site frame
            fid = pin_model.getFrameId(name)
            twist = pin.getFrameVelocity(pin_model, pin_data, fid, pin.LOCAL)
            np.testing.assert_allclose(twist.angular, sole_vel_mj[:3], rtol=0, atol=TOL)
            np.testing.assert_allclose(twist.linear, sole_vel_mj[3:], rtol=0, atol=TOL)


def test_inverse_dynamics_agree_with_acceleration_and_force_conversion(mj_model, pin_model):
    rng = np.random.default_rng(3)
    mj_data, pin_data = mujoco.MjData(mj_model), pin_model.createData()
    m_qacc = np.empty(mj_model.nv)
    for _ in range(5):
        mj_data.qpos[:], mj_data.qvel[:] = random_state(mj_model, rng)
        qacc = rng.normal(0.0, 1.0, mj_model.nv)
        mujoco.mj_forward(mj_model, mj_data)
        mujoco.mj_mulM(mj_model, mj_data, m_qacc, qacc)
        qfrc_mj = m_qacc + mj_data.qfrc_bias  # M includes armature; bias: gravity, Coriolis
        q = mj_qpos_to_pin(mj_data.qpos)
        v = mj_qvel_to_pin(mj_data.qpos, mj_data.qvel)
        a = mj_qacc_to_pin(mj_data.qpos, mj_data.qvel, qacc)
        tau = pin.rnea(pin_model, pin_data, q, v, a)
        np.testing.assert_allclose(tau, mj_qfrc_to_pin(mj_data.qpos, qfrc_mj), rtol=0, atol=1e-8)


def test_conversions_round_trip_single_and_batched(mj_model) -> None:
    rng = np.random.default_rng(4)
    states = [random_state(mj_model, rng) for _ in range(8)]
    qpos = np.array([s[0] for s in states])
    qvel = np.array([s[1] for s in states])
    qacc = rng.normal(size=qvel.shape)
    q, v = mj_qpos_to_pin(qpos), mj_qvel_to_pin(qpos, qvel)
    np.testing.assert_array_equal(q[:, 3:7], qpos[:, [4, 5, 6, 3]])
    np.testing.assert_array_equal(pin_q_to_mj(q), qpos)
    np.testing.assert_allclose(pin_v_to_mj(q, v), qvel, rtol=0, atol=1e-12)
    a = mj_qacc_to_pin(qpos, qvel, qacc)
    np.testing.assert_allclose(pin_a_to_mj(q, v, a), qacc, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pin_tau_to_mj(q, mj_qfrc_to_pin(qpos, qacc)), qacc, atol=1e-12)
    for i in range(len(states)):  # batched == one at a time
        np.testing.assert_allclose(mj_qvel_to_pin(qpos[i], qvel[i]), v[i], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(v[:, 3:], qvel[:, 3:])  # angular and joint parts unchanged


def test_conversion_rejects_mismatched_lengths() -> None:
    with pytest.raises(ModelError, match="expected nq - 1 = 40"):
        mj_qvel_to_pin(np.r_[0, 0, 0, 1, 0, 0, 0, np.zeros(34)], np.zeros(41))
    with pytest.raises(ModelError, match="length >= 7"):
        mj_qpos_to_pin(np.zeros(3))
