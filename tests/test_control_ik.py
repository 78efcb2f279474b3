"""Whole-body IK: Jacobians against finite differences, convergence, limits, v and a."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from mahru_gym.control.ik import IkTargets, WholeBodyIK, rot_z
from mahru_gym.control.walker import ik_targets
from mahru_gym.robot import load_mujoco, load_pinocchio, mj_qpos_to_pin
from mahru_gym.walking.build import reference_for_path

MODEL = load_pinocchio()
HOME = mj_qpos_to_pin(load_mujoco().key("home").qpos)


def perturbed(rng, scale=0.1):
    q = pin.integrate(
        MODEL, HOME, np.concatenate([rng.normal(size=6) * 0.05, np.zeros(MODEL.nv - 6)])
    )
    q[7:19] += rng.uniform(-scale, scale, 12)
    return q


def task_values(ik: WholeBodyIK, q):
    d = ik.data
    pin.framesForwardKinematics(MODEL, d, q)
    com = pin.centerOfMass(MODEL, d, q)
    return com, d.oMf[ik.fid_l].copy(), d.oMf[ik.fid_r].copy(), d.oMf[ik.fid_pelvis].copy()


def test_task_jacobian_matches_finite_differences():
    ik = WholeBodyIK(MODEL, HOME)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = perturbed(rng)
        ik._kinematics(q)
        jac = ik._jac.copy()
        h = 1e-6
        for k in rng.choice(MODEL.nv, 12, replace=False):
            dv = np.zeros(MODEL.nv)
            dv[k] = h
            c0, l0, r0, p0 = task_values(ik, pin.integrate(MODEL, q, -dv))
            c1, l1, r1, p1 = task_values(ik, pin.integrate(MODEL, q, dv))
            fd = np.concatenate(
                [
                    (c1 - c0) / (2 * h),
                    (l1.translation - l0.translation) / (2 * h),
                    pin.log3(l1.rotation @ l0.rotation.T) / (2 * h),
                    (r1.translation - r0.translation) / (2 * h),
                    pin.log3(r1.rotation @ r0.rotation.T) / (2 * h),
                    pin.log3(p1.rotation @ p0.rotation.T) / (2 * h),
                ]
            )
            np.testing.assert_allclose(jac[:, k], fd, atol=2e-7)


def targets_at(ik, q):
    c, lf, rf, p = task_values(ik, q)
    return IkTargets.at_rest(
        c, lf.translation, lf.rotation, rf.translation, rf.rotation, p.rotation
    )


def test_converges_on_reachable_targets_in_a_few_steps():
    rng = np.random.default_rng(1)
    for _ in range(5):
        ik = WholeBodyIK(MODEL, HOME)
        goal = perturbed(rng, 0.15)
        tg = targets_at(ik, goal)
        res = [ik.solve(tg).residual for _ in range(4)]
        assert res[-1] < 1e-10
        assert res[1] < res[0] * 0.1  # Newton: fast convergence
        np.testing.assert_allclose(ik.q[7:19], goal[7:19], atol=1e-7)


def test_unreachable_target_respects_joint_limits_and_reports_the_residual():
    ik = WholeBodyIK(MODEL, HOME)
    tg = targets_at(ik, HOME)
    tg.p_lsole = tg.p_lsole + np.array([0.0, 0.0, 0.6])  # knee would have to fold past its limit
    for _ in range(20):
        out = ik.solve(tg)
    legs = out.q[ik.leg_q]
    assert np.all(legs >= MODEL.lowerPositionLimit[ik.leg_q] - 1e-12)
    assert np.all(legs <= MODEL.upperPositionLimit[ik.leg_q] + 1e-12)
    assert out.limited
    assert 0.05 < out.residual < 1.0 and np.isfinite(out.residual)


@pytest.mark.parametrize(("path", "times"), [("straight", (2.5, 3.3)), ("turn_left", (2.4, 3.5))])
def test_velocity_and_acceleration_realise_the_task_rates(path, times):
    """v and a against finite differences of converged IK solutions, in single support (swing)
    and double support, walking straight and turning (yaw rates and the classical-acceleration
    drift of rotating frames are exercised by the turn). Times avoid phase boundaries."""
    ref = reference_for_path(path, steps=4) if path == "straight" else reference_for_path(path)
    h = 1e-4
    for t in times:
        qs, res = [], None
        for dt in (-h, 0.0, h):
            ik = WholeBodyIK(MODEL, HOME)
            for _ in range(6):
                r = ik.solve(ik_targets(ref.sample(t + dt)))
            qs.append(r.q)
            if dt == 0.0:
                res = r
        v_fd = pin.difference(MODEL, qs[0], qs[2]) / (2 * h)
        a_fd = (pin.difference(MODEL, qs[1], qs[2]) - pin.difference(MODEL, qs[0], qs[1])) / h**2
        np.testing.assert_allclose(res.v, v_fd, atol=1e-5)
        np.testing.assert_allclose(res.a, a_fd, atol=5e-3 * max(1.0, np.abs(a_fd).max()))
        if path == "turn_left":
            assert np.abs(res.v[5]) > 0.01  # the pelvis really yaws here


def test_non_finite_targets_keep_the_last_solution():
    ik = WholeBodyIK(MODEL, HOME)
    tg = targets_at(ik, HOME)
    good = ik.solve(tg).q
    tg.p_com = np.array([np.nan, 0.0, 0.65])
    bad = ik.solve(tg)
    assert bad.residual == float("inf") and np.all(np.isnan(bad.v))
    np.testing.assert_array_equal(bad.q, good)
    tg.p_com = targets_at(ik, HOME).p_com
    assert ik.solve(tg).residual < 1e-9  # and it recovers


@pytest.mark.parametrize("yaw", [0.0, 0.4, -2.5])
def test_ik_targets_follow_the_feet_heading(yaw):
    ref = reference_for_path("straight", steps=4)
    s = ref.sample(0.1)
    s.left_foot[3] = yaw
    s.right_foot[3] = yaw
    tg = ik_targets(s)
    np.testing.assert_allclose(tg.R_pelvis, rot_z(yaw), atol=1e-12)
    np.testing.assert_allclose(tg.R_lsole, rot_z(yaw), atol=1e-12)


def test_pelvis_yaw_is_the_wrapped_mean_when_the_feet_straddle_pi():
    """Feet at +179 deg and -179 deg (heading pi): the pelvis target is the mean across the
    wrap-around (pi), not the naive mean (0, facing backwards), and the IK reaches it: soles and
    pelvis at the target rotations (compared as rotation matrices, not raw angles).

    Mutation caught (seen failing): `ik_targets` using the naive mean `(lf[3] + rf[3]) / 2`
    instead of `rf[3] + wrap_angle(lf[3] - rf[3]) / 2`.
    """
    # the home posture turned by pi about the world z axis
    base = pin.XYZQUATToSE3(HOME[:7])
    turned = HOME.copy()
    turned[:7] = pin.SE3ToXYZQUAT(pin.SE3(rot_z(np.pi), np.zeros(3)) * base)
    ik = WholeBodyIK(MODEL, turned)
    com, lf, rf, _ = task_values(ik, turned)
    yaw_l, yaw_r = np.deg2rad(179.0), np.deg2rad(-179.0)
    s = reference_for_path("straight", steps=4).sample(0.0)
    s = dataclasses.replace(
        s,
        com=com,
        com_vel=np.zeros(3),
        com_acc=np.zeros(3),
        left_foot=np.array([*lf.translation, yaw_l]),
        right_foot=np.array([*rf.translation, yaw_r]),
        left_foot_vel=np.zeros(4),
        left_foot_acc=np.zeros(4),
        right_foot_vel=np.zeros(4),
        right_foot_acc=np.zeros(4),
    )
    tg = ik_targets(s)
    np.testing.assert_allclose(tg.R_pelvis, rot_z(np.pi), atol=1e-12)
    np.testing.assert_allclose(tg.R_lsole, rot_z(yaw_l), atol=1e-12)
    np.testing.assert_allclose(tg.R_rsole, rot_z(yaw_r), atol=1e-12)
    for _ in range(6):
        out = ik.solve(tg)
    assert out.residual < 1e-10 and not out.limited
    _, lf, rf, pelvis = task_values(ik, out.q)
    np.testing.assert_allclose(lf.rotation, rot_z(yaw_l), atol=1e-9)
    np.testing.assert_allclose(rf.rotation, rot_z(yaw_r), atol=1e-9)
    np.testing.assert_allclose(pelvis.rotation, rot_z(np.pi), atol=1e-9)
    np.testing.assert_allclose(lf.translation, s.left_foot[:3], atol=1e-9)
    np.testing.assert_allclose(rf.translation, s.right_foot[:3], atol=1e-9)
    # each foot turned 1 deg from the pelvis, in opposite directions: the hips yaw, barely
    assert np.abs(out.q[7:19] - HOME[7:19]).max() < 0.1


def test_ik_config_needs_at_least_one_newton_step():
    """`iterations=0` never moved the solution (the compiled core refused it, the Python path
    accepted it)."""
    from mahru_gym.control.ik import IkConfig
    from mahru_gym.errors import ConfigError

    assert IkConfig(iterations=np.int64(2)).iterations == 2
    for bad in (0, -1, True, 1.5):
        with pytest.raises(ConfigError, match="iterations: expected an integer >= 1"):
            IkConfig(iterations=bad)
