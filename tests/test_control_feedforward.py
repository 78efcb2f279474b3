"""Torque feed-forward: contact wrench split and what it does to a standing robot."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from mahru_gym.control.feedforward import Feedforward, contact_wrenches, left_load_fraction
from mahru_gym.control.ik import LWA
from mahru_gym.robot import load_mujoco, load_pinocchio, mj_qpos_to_pin, robot_spec

MODEL = load_pinocchio()


def sole_jacobians(q):
    d = MODEL.createData()
    pin.computeJointJacobians(MODEL, d, q)
    pin.updateFramePlacements(MODEL, d)
    fl, fr = MODEL.getFrameId("left_sole"), MODEL.getFrameId("right_sole")
    return pin.getFrameJacobian(MODEL, d, fl, LWA), pin.getFrameJacobian(MODEL, d, fr, LWA)


def test_contact_wrenches_produce_the_base_wrench_and_follow_the_load_split():
    rng = np.random.default_rng(0)
    q = mj_qpos_to_pin(load_mujoco().key("home").qpos)
    jl, jr = sole_jacobians(q)
    tau_base = pin.rnea(MODEL, MODEL.createData(), q, np.zeros(MODEL.nv), np.zeros(MODEL.nv))[:6]
    for alpha in (0.0, 0.3, 0.5, 1.0):
        wrench = tau_base + rng.normal(size=6)
        fl, fr = contact_wrenches(wrench, jl, jr, alpha)
        np.testing.assert_allclose(jl[:, :6].T @ fl + jr[:, :6].T @ fr, wrench, atol=1e-8)
        fl, fr = contact_wrenches(tau_base, jl, jr, alpha)
        weight = fl[2] + fr[2]
        assert abs(weight - 50.0 * 9.81) < 1.0
        assert abs(fl[2] / weight - alpha) < 0.02


def test_load_fraction_from_the_zmp_between_the_feet():
    pl, pr = np.array([0.0, 0.09]), np.array([0.0, -0.09])
    assert left_load_fraction(np.array([0.0, 0.0]), pl, pr, 0) == 0.5
    assert left_load_fraction(np.array([0.0, 0.09]), pl, pr, 0) == 1.0
    assert left_load_fraction(np.array([0.0, -0.2]), pl, pr, 0) == 0.0
    assert left_load_fraction(np.array([0.0, 0.0]), pl, pr, 2) == 0.0


def test_feedforward_removes_the_servo_sag_when_standing():
    """At home with ctrl = q_home the knees sag; with the static feed-forward they do not."""
    m = load_mujoco()
    spec = robot_spec(m)
    q_home = mj_qpos_to_pin(m.key("home").qpos)
    ff = Feedforward(MODEL, MODEL.getFrameId("left_sole"), MODEL.getFrameId("right_sole"))
    tau = ff.torques(q_home, np.zeros(MODEL.nv), np.zeros(MODEL.nv), 0.5)
    sag = {}
    for use_ff in (False, True):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        d.ctrl[:] = m.key("home").ctrl + (tau / spec.kp if use_ff else 0.0)
        for _ in range(3000):
            mujoco.mj_step(m, d)
        sag[use_ff] = np.abs(d.qpos[7:19] - m.key("home").qpos[7:19]).max()
    assert sag[False] > 0.01
    assert sag[True] < 0.1 * sag[False]
