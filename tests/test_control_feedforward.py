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


def random_configuration(rng):
    """A random configuration: base within 1 m of the origin in any orientation, every joint
    uniform within its limits."""
    quat = rng.normal(size=4)
    q = np.concatenate(
        [rng.uniform(-1.0, 1.0, 3), quat / np.linalg.norm(quat), np.zeros(MODEL.nq - 7)]
    )
    q[7:] = rng.uniform(MODEL.lowerPositionLimit[7:], MODEL.upperPositionLimit[7:])
    return q


def test_contact_wrenches_reproduce_the_base_wrench_at_a_random_configuration():
    """At random configurations and loads (RNEA of random v, a), for alpha in {0, 0.3, 1}: the
    sole wrenches reproduce the free-flyer rows exactly, the unloaded foot carries nothing in
    single support, and in double support the split is the alpha-weighted least-norm one
    (`f_l / alpha` and `f_r / (1 - alpha)` come from one multiplier `y`), which shares the
    vertical load in about the ratio alpha; under gravity alone the two forces hold the weight.

    Mutations caught (each seen failing): the weights swapped in the normal matrix
    (`(1 - alpha) A_l A_l^T + alpha A_r A_r^T`); the unweighted least-norm split (alpha = 0.5
    in the returned forces and the normal matrix); the left-only branch (alpha = 1) putting the
    load on the right foot; the weights swapped in the returned forces."""
    rng = np.random.default_rng(3)
    weight = pin.computeTotalMass(MODEL) * 9.81
    for _ in range(4):
        q = random_configuration(rng)
        jl, jr = sole_jacobians(q)
        d = MODEL.createData()
        tau_dyn = pin.rnea(MODEL, d, q, rng.normal(size=MODEL.nv), rng.normal(size=MODEL.nv))
        tau_static = pin.rnea(MODEL, d, q, np.zeros(MODEL.nv), np.zeros(MODEL.nv))
        for tau_base in (tau_dyn[:6], tau_static[:6]):
            scale = np.abs(tau_base).max()
            for alpha in (0.0, 0.3, 1.0):
                fl, fr = contact_wrenches(tau_base, jl, jr, alpha)
                full = jl.T @ fl + jr.T @ fr  # the generalised force of the wrenches
                np.testing.assert_allclose(full[:6], tau_base, rtol=0, atol=1e-12 * scale)
                if alpha == 0.0:
                    assert not fl.any() and np.abs(fr).max() > 0.1 * scale
                elif alpha == 1.0:
                    assert not fr.any() and np.abs(fl).max() > 0.1 * scale
                else:
                    y_l = np.linalg.solve(jl[:, :6], fl) / alpha
                    y_r = np.linalg.solve(jr[:, :6], fr) / (1.0 - alpha)
                    np.testing.assert_allclose(y_l, y_r, rtol=0, atol=1e-12 * np.abs(y_l).max())
                    assert abs(fl[2] / (fl[2] + fr[2]) - alpha) < 0.05
            # static: the feet hold the weight (vertical), no net horizontal force
            fl, fr = contact_wrenches(tau_static[:6], jl, jr, 0.3)
            np.testing.assert_allclose(fl[:3] + fr[:3], [0.0, 0.0, weight], atol=1e-9)


def test_feedforward_includes_the_joint_damping_torque():
    """With a nonzero v, the joint torques exceed those of the same model without damping by
    exactly `damping * v` (the free-flyer rows have no damping, so the contact wrenches do not
    change).

    Mutation caught (seen failing): the `tau += m.damping * v` line dropped."""
    assert not MODEL.damping[:6].any() and MODEL.damping[6:].min() > 0
    undamped = pin.Model(MODEL)
    undamped.damping[:] = 0.0
    fid_l, fid_r = MODEL.getFrameId("left_sole"), MODEL.getFrameId("right_sole")
    ff, ff0 = Feedforward(MODEL, fid_l, fid_r), Feedforward(undamped, fid_l, fid_r)
    rng = np.random.default_rng(4)
    q = mj_qpos_to_pin(load_mujoco().key("home").qpos)
    q[7:] += rng.uniform(-0.05, 0.05, MODEL.nq - 7)
    v, a = rng.normal(size=MODEL.nv), rng.normal(size=MODEL.nv)
    for alpha in (0.0, 0.3, 1.0):
        tau, tau0 = ff.torques(q, v, a, alpha), ff0.torques(q, v, a, alpha)
        np.testing.assert_allclose(tau - tau0, MODEL.damping[6:] * v[6:], rtol=0, atol=1e-9)
    # and it is not a small effect at walking speeds (0.3 N m s/rad at 1 rad/s on the legs)
    assert np.abs(tau - tau0).max() > 0.1
    # at v = 0 the damping does not matter
    zero = np.zeros(MODEL.nv)
    np.testing.assert_allclose(ff.torques(q, zero, a, 0.3), ff0.torques(q, zero, a, 0.3), atol=1e-9)


def test_the_load_split_of_coincident_soles_is_even_not_a_division_by_zero():
    p = np.array([0.1, 0.2, 0.0])
    assert left_load_fraction(np.array([0.3, 0.0]), p, p.copy(), 0) == 0.5
    # apart, the ZMP's projection on the line from the right sole to the left one
    assert left_load_fraction(np.array([0.0, 0.05]), [0.0, 0.1], [0.0, -0.1], 0) == 0.75
