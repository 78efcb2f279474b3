"""Bad input to the session and the walking builders: a clear error naming the argument and what
is allowed (`SessionError`, `ConfigError`, `PlanningError`), never a traceback from deep inside
(NumPy, MuJoCo, Python's TypeError / OverflowError / ZeroDivisionError), never a silent
reinterpretation (a bool as 1, body -1 as the last body, a negative left turn as a right turn)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from mahru_gym.errors import ConfigError, FootstepError, PlanningError, SessionError
from mahru_gym.sim.session import WalkSession
from mahru_gym.walking.build import reference_for_path, reference_for_velocity
from mahru_gym.walking.config import GaitConfig
from mahru_gym.walking.paths import MAX_STEPS, named_path
from mahru_gym.walking.planner import VelocityFootstepPlanner


@pytest.fixture(scope="module")
def session():
    return WalkSession()


@pytest.fixture
def reference():
    return reference_for_path("straight", steps=3)


# -- WalkSession ------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", ["a", None, 1j, np.array([1.2]), True, np.bool_(True), [1.2]])
def test_step_refuses_a_time_rate_that_is_not_a_real_number(session, reference, bad):
    session.reset(reference)
    with pytest.raises(SessionError, match=r"time_rate: expected a real number in \(0, 3.0\]"):
        session.step(time_rate=bad)
    assert session.t == reference.generator.t_start  # refused before anything moved


def test_step_still_takes_numpy_rates_and_refuses_huge_ones(session, reference):
    session.reset(reference)
    session.step(time_rate=np.float64(1.0))
    with pytest.raises(SessionError, match=r"time_rate: expected in \(0, 3.0\]"):
        session.step(time_rate=10**400)


@pytest.mark.parametrize("bad", ["a", None, 999, -1, 0, 1.7, True, np.float64(1.0), 10**400])
def test_push_refuses_a_body_id_that_is_not_a_body_of_the_model(session, reference, bad):
    session.reset(reference)
    nbody = session.model.nbody
    with pytest.raises(
        SessionError, match=rf"body_id: expected an integer body id in \[1, {nbody}\)"
    ):
        session.push(bad, [10.0, 0.0, 0.0], 0.0, 0.1)
    assert session.active_pushes() == [] and session._pushes == []
    session.step()  # nothing was scheduled: the next step runs (no IndexError)


def test_push_takes_numpy_integers_and_the_last_body(session, reference):
    session.reset(reference)
    p = session.push(np.int64(session.model.nbody - 1), [1.0, 0.0, 0.0], 0.0, 0.01)
    assert p.body_id == session.model.nbody - 1 and isinstance(p.body_id, int)
    session.step()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration_s": "0.1"}, "duration_s: expected a real number of seconds > 0"),
        ({"duration_s": None}, "duration_s: expected a real number of seconds > 0"),
        ({"duration_s": True}, "duration_s: expected a real number of seconds > 0"),
        ({"duration_s": 10**400}, "duration_s = .*: expected a finite time > 0"),
        ({"duration_s": 0.0}, "duration_s = 0.0: expected a positive duration"),
        ({"t_start_s": "a"}, "t_start_s: expected a real number of seconds >= 0"),
        ({"t_start_s": None}, "t_start_s: expected a real number of seconds >= 0"),
        ({"t_start_s": False}, "t_start_s: expected a real number of seconds >= 0"),
        ({"t_start_s": -1.0}, "t_start_s = -1.0: expected a time >= the current simulated time"),
        ({"force_n": None}, "force_n: expected 3 numbers"),
        ({"force_n": [10**400, 0, 0]}, "force_n: expected 3 numbers"),
    ],
)
def test_push_refuses_bad_times_and_forces(session, reference, kwargs, match):
    session.reset(reference)
    args = {"body_id": 1, "force_n": [1.0, 0.0, 0.0], "t_start_s": 0.0, "duration_s": 0.1}
    with pytest.raises(SessionError, match=match):
        session.push(**{**args, **kwargs})


def test_push_takes_numpy_times(session, reference):
    session.reset(reference)
    p = session.push(1, [1.0, 0.0, 0.0], np.float32(0.0), np.int64(1))
    assert (p.t_start_s, p.t_end_s) == (0.0, 1.0)


@pytest.mark.parametrize("name", ["com_offset", "com_offset_vel", "pelvis_offset"])
def test_step_offsets_beyond_a_float_get_a_session_error(session, reference, name):
    session.reset(reference)
    n = 2 if name.startswith("pelvis") else 3
    with pytest.raises(SessionError, match=f"{name}: expected {n} numbers"):
        session.step(**{name: [10**400] + [0] * (n - 1)})


@pytest.mark.parametrize("bad", [None, "straight", 5])
def test_reset_refuses_what_is_not_a_walking_reference(session, bad):
    with pytest.raises(SessionError, match="reference: expected a WalkingReference"):
        session.reset(bad)


@pytest.mark.parametrize("bad", ["a", -1, 1.5, True, [3]])
def test_reset_refuses_a_seed_that_is_not_none_or_an_int_from_zero(session, reference, bad):
    for noise in (0.05, 0.0):
        with pytest.raises(SessionError, match=r"seed: expected None or an integer >= 0"):
            session.reset(reference, seed=bad, qpos_noise=noise)


def test_reset_takes_numpy_seeds_and_refuses_a_bool_noise(session, reference):
    a = session.reset(reference, seed=np.int64(3), qpos_noise=0.05).control.ctrl
    b = session.reset(reference, seed=3, qpos_noise=0.05).control.ctrl
    np.testing.assert_array_equal(a, b)
    with pytest.raises(SessionError, match="qpos_noise = False is out of range"):
        session.reset(reference, qpos_noise=False)


@pytest.mark.parametrize("bad", ["x", 5, GaitConfig()])
def test_a_session_refuses_a_config_that_is_not_a_sim_config(bad):
    with pytest.raises(SessionError, match="config: expected a SimConfig or None"):
        WalkSession(config=bad)


# -- walking builders -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (("a", 0, 0), "command: vx = 'a'"),
        ((None, 0, 0), "command: vx = None"),
        ((0.1, 0, "x"), "command: yaw_rate = 'x'"),
        ((True, 0, 0), "command: vx = True"),
        ((10**400, 0, 0), "command: vx = .* is beyond a float"),
        ("abc", "command: expected .*3 real numbers.*got the string 'abc'"),
        (5, r"command: expected \(vx, vy, yaw_rate\): 3 real numbers .*got 5"),
        ((0.1, 0.0), "command: expected .*got 2 values"),
        (None, r"command: expected \(vx, vy, yaw_rate\)"),
    ],
)
def test_reference_for_velocity_refuses_a_command_that_is_not_three_numbers(bad, match):
    with pytest.raises(ConfigError, match=match):
        reference_for_velocity(bad)


def test_reference_for_velocity_refuses_wrong_types_and_one_start_foot():
    with pytest.raises(ConfigError, match="gait: expected a GaitConfig or None"):
        reference_for_velocity((0.1, 0.0, 0.0), gait="fast")
    with pytest.raises(ConfigError, match="limits: expected a FootstepLimits or None"):
        reference_for_velocity((0.1, 0.0, 0.0), limits={})
    left = named_path("straight").start_left
    with pytest.raises(ConfigError, match="start_left, start_right: give both"):
        reference_for_velocity((0.1, 0.0, 0.0), start_left=left)
    # what worked still works: NumPy arrays and scalars, a non-finite command as before
    ref = reference_for_velocity(np.array([0.1, 0.0, 0.0]))
    assert ref.generator.source.command == (0.1, 0.0, 0.0)
    with pytest.raises(FootstepError, match="command: expected finite"):
        reference_for_velocity((math.nan, 0.0, 0.0))


@pytest.mark.parametrize("bad", [("a", 0, 0), (None, 0, 0), (True, 0, 0), (10**400, 0, 0)])
def test_the_planner_refuses_a_command_that_is_not_three_finite_numbers(bad):
    planner = reference_for_velocity((0.1, 0.0, 0.0)).generator.source
    assert isinstance(planner, VelocityFootstepPlanner)
    with pytest.raises(FootstepError, match=r"command: expected finite \(vx, vy, yaw_rate\)"):
        planner.set_command(*bad)
    assert planner.command == (0.1, 0.0, 0.0)


@pytest.mark.parametrize("bad", [["straight"], None, 5, ("turn_left",)])
def test_named_path_refuses_a_name_that_is_not_a_string(bad):
    with pytest.raises(PlanningError, match="path: expected a path name"):
        named_path(bad)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"per_stride_deg": 0}, r"per_stride_deg = 0: expected > 0 deg"),
        ({"per_stride_deg": -22.5}, r"per_stride_deg = -22.5: expected > 0 deg"),
        ({"angle_deg": math.nan}, "angle_deg = nan: expected a finite number"),
        ({"angle_deg": math.inf}, "angle_deg = inf: expected a finite number"),
        ({"angle_deg": 10**400}, "angle_deg = .*: expected a finite number"),
        ({"angle_deg": "90"}, "angle_deg: expected a real number"),
        ({"angle_deg": True}, "angle_deg: expected a real number"),
        ({"angle_deg": 1e9}, f"would make .* steps; allowed at most {MAX_STEPS}"),
        ({"per_stride_deg": 5e-324}, f"would make inf steps; allowed at most {MAX_STEPS}"),
    ],
)
def test_a_named_turn_refuses_bad_angles(params, match):
    t0 = time.perf_counter()
    with pytest.raises(PlanningError, match=match):
        named_path("turn_left", **params)
    assert time.perf_counter() - t0 < 1.0  # refused, not planned for hours


def test_a_negative_turn_angle_is_refused_naming_the_path_that_turns_the_other_way():
    with pytest.raises(PlanningError, match="angle_deg = -90.*use the path 'turn_right'"):
        named_path("turn_left", angle_deg=-90)
    with pytest.raises(PlanningError, match="angle_deg = -90.*use the path 'turn_left'"):
        named_path("turn_right", angle_deg=-90)
    # the largest turn still plans; the defaults are unchanged
    assert len(named_path("turn_left", angle_deg=22.5 * MAX_STEPS / 2).footsteps) == MAX_STEPS
    assert named_path("turn_left").footsteps[-1].yaw == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(
    ("name", "params", "match"),
    [
        ("straight", {"step_length": -0.2}, "step_length = -0.2.*use the path 'backward'"),
        ("backward", {"step_length": -0.1}, "step_length = -0.1.*use the path 'straight'"),
        ("side_left", {"stride": -0.1}, "stride = -0.1.*use the path 'side_right'"),
        ("straight", {"step_length": 10**400}, "step_length = .*expected a finite number"),
        ("square", {"per_stride_deg": 0}, "per_stride_deg = 0: expected > 0 deg"),
        ("square", {"per_stride_deg": 1e-3}, f"allowed at most {MAX_STEPS}"),
        ("square", {"side_steps": -1}, r"side_steps: expected an integer in \[0, 10000\]"),
        ("zigzag", {"per_stride_deg": -10}, "per_stride_deg = -10: expected >= 0 deg"),
        ("zigzag", {"segments": (10**6,)}, "segments: expected integers"),
        ("zigzag", {"segments": 5}, "segments: expected a sequence of integers"),
    ],
)
def test_named_paths_refuse_other_bad_parameters(name, params, match):
    with pytest.raises(PlanningError, match=match):
        named_path(name, **params)


def test_named_path_refuses_a_gait_of_the_wrong_type():
    with pytest.raises(PlanningError, match="gait: expected a GaitConfig or None"):
        named_path("straight", "fast")
