"""The nominal gait in MuJoCo, open loop: short walks in CI with the issue's tracking bounds."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mahru_gym.sim.measure import contact_cop, ft_zmp
from mahru_gym.sim.runner import CommandChange, run_walk
from mahru_gym.sim.session import WalkSession
from mahru_gym.walking import GaitConfig, VelocityFootstepPlanner
from mahru_gym.walking.build import reference_for_path
from mahru_gym.walking.config import FootstepLimits
from mahru_gym.walking.generator import PatternGenerator
from mahru_gym.walking.paths import start_pose
from mahru_gym.walking.reference import WalkingReference


@pytest.fixture(scope="module")
def session():
    return WalkSession()


def assert_walked_well(metrics):
    assert not metrics["fell"], metrics["end_reason"]
    assert metrics["end_reason"] == "done"
    assert metrics["com_rms_error_m"] <= 0.02
    assert metrics["final_position_error_m"] <= 0.05
    assert metrics["final_heading_error_rad"] <= math.radians(3)
    assert metrics["zmp_inside_fraction"] >= 0.95
    assert metrics["peak_torque_ratio"] < 1.0


def test_ft_zmp_equals_the_contact_centre_of_pressure_when_standing(session):
    m, d = session.model, session.data
    mujoco.mj_resetDataKeyframe(m, d, session.key_id)
    for _ in range(1500):
        mujoco.mj_step(m, d)
    zmp, fz = ft_zmp(m, d, session.sensors)
    np.testing.assert_allclose(zmp, contact_cop(m, d), atol=1e-3)
    assert abs(fz.sum() - session.spec.total_mass_kg * 9.81) < 5.0


def test_short_forward_walk(session):
    ref = reference_for_path("straight", steps=4)
    result = run_walk(session, ref)
    assert_walked_well(result.metrics)
    assert result.metrics["distance_m"] == pytest.approx(0.8, abs=0.05)


def test_turn_in_place(session):
    result = run_walk(session, reference_for_path("turn_left"))
    assert_walked_well(result.metrics)
    assert result.log["pelvis_yaw"][-1] == pytest.approx(math.pi / 2, abs=math.radians(3))


def test_velocity_command_changed_mid_walk(session):
    gait = GaitConfig()
    left, right = start_pose(gait)
    planner = VelocityFootstepPlanner(gait, FootstepLimits(), left, right, (0.15, 0.0, 0.0))
    ref = WalkingReference(PatternGenerator(gait, planner))
    schedule = [CommandChange(3.0, (0.05, 0.04, 0.2)), CommandChange(6.0, None)]
    result = run_walk(session, ref, schedule)
    assert_walked_well(result.metrics)
    assert result.log["pelvis_yaw"][-1] > 0.15


def test_zero_offsets_are_the_nominal_gait_bit_for_bit(session):
    ticks = {}
    for offsets in (None, (np.zeros(3), np.zeros(34))):
        session.reset(reference_for_path("straight", steps=3))
        for _ in range(60):
            tick = session.step() if offsets is None else session.step(*offsets)
        ticks[offsets is None] = (session.data.qpos.copy(), tick.control.ctrl.copy())
    assert np.array_equal(ticks[True][0], ticks[False][0])
    assert np.array_equal(ticks[True][1], ticks[False][1])


def test_a_diverging_simulation_ends_the_episode_with_a_reason(session):
    session.reset(reference_for_path("straight", steps=3))
    session.step()
    session.data.qvel[:] = np.nan
    session.step()
    assert session.done_reason is not None and session.done_reason.startswith("diverged")


def test_a_non_finite_command_ends_the_episode_instead_of_reaching_mujoco(session):
    session.reset(reference_for_path("straight", steps=3))
    session.step()
    session.step(com_offset=np.array([np.nan, 0.0, 0.0]))
    assert session.done_reason is not None and "non-finite servo command" in session.done_reason
    assert np.all(np.isfinite(session.data.ctrl))


def test_ft_zmp_tracks_the_contact_centre_of_pressure_while_walking(session):
    """Walking loads the feet with shear forces and roll/pitch moments: the F/T formula's
    torque and shear terms must have the right signs to match MuJoCo's contact CoP."""
    session.reset(reference_for_path("turn_left"))
    errs = []
    for _ in range(1200):
        tick = session.step()
        cop = contact_cop(session.model, session.data)
        if tick.zmp is not None and cop is not None:
            errs.append(np.linalg.norm(tick.zmp - cop))
    assert len(errs) > 1000
    assert np.sqrt(np.mean(np.square(errs))) < 0.002


def test_a_fall_ends_the_episode_with_a_reason(session):
    session.reset(reference_for_path("straight", steps=3))
    session.data.qvel[0] = 3.0  # a hard shove forward
    for _ in range(400):
        session.step()
        if session.done_reason:
            break
    assert session.done_reason is not None and session.done_reason.startswith("fell")


def test_torque_demand_is_reported_beyond_the_clipped_actuator_force(session):
    session.reset(reference_for_path("straight", steps=3))
    offset = np.zeros(34)
    offset[3] = 1.0  # left knee target 1 rad off: kp * 1 rad = 1500 N m > 200 N m limit
    tick = session.step(ctrl_offset=offset)
    assert tick.torque_ratio == pytest.approx(1.0)
    assert tick.torque_demand_ratio > 5.0
