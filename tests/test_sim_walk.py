"""The nominal gait in MuJoCo, open loop: short walks in CI with the issue's tracking bounds."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mahru_gym.errors import ConfigError, SessionError
from mahru_gym.sim.config import SimConfig
from mahru_gym.sim.measure import contact_cop, ft_zmp
from mahru_gym.sim.runner import CommandChange, run_walk
from mahru_gym.sim.session import EndReason, WalkSession
from mahru_gym.walking import GaitConfig
from mahru_gym.walking.build import reference_for_path, reference_for_velocity


@pytest.fixture(scope="module")
def session():
    return WalkSession()


def assert_walked_well(metrics):
    """Bounds at about 2x the measured performance of these short walks (CoM RMS 1.3-1.4 mm,
    final position 1.5-1.6 mm, ZMP >= 4.4 cm inside, torque <= 44 %), not the issue's outer
    targets (2 cm, 5 cm, 95 %). Mutation caught: dropping the `kv * qd_ref` servo term (the
    damping feed-forward is too small to show here: tests/test_control_feedforward.py checks it)."""
    assert not metrics["fell"], metrics["end_reason"]
    assert metrics["end_reason"] == "done"
    assert metrics["com_rms_error_m"] <= 0.003
    assert metrics["final_position_error_m"] <= 0.004
    assert metrics["final_heading_error_rad"] <= math.radians(0.5)
    assert metrics["zmp_inside_fraction"] == 1.0
    assert metrics["zmp_max_outside_m"] <= -0.02
    assert metrics["peak_torque_ratio"] < 0.6


def test_ft_zmp_equals_the_contact_centre_of_pressure_when_standing(session):
    m, d = session.model, session.data
    session.reset(reference_for_path("straight", steps=3))
    for _ in range(1500):
        mujoco.mj_step(m, d)
    zmp, fz = ft_zmp(m, d, session.sensors)
    np.testing.assert_allclose(zmp, contact_cop(m, d), atol=1e-7)  # measured: 5e-10 m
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
    ref = reference_for_velocity((0.15, 0.0, 0.0))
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


def test_a_diverging_simulation_ends_the_episode_with_a_reason(session, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    session.reset(reference_for_path("straight", steps=3))
    session.step()
    session.data.qvel[:] = np.nan
    session.step()
    assert session.end is not None and session.end.reason is EndReason.DIVERGED


def test_a_non_finite_command_ends_the_episode_instead_of_reaching_mujoco(session):
    session.reset(reference_for_path("straight", steps=3))
    session.step()
    session.step(com_offset=np.array([np.nan, 0.0, 0.0]))
    assert session.end.reason is EndReason.DIVERGED
    assert "non-finite servo command" in session.end.detail
    assert np.all(np.isfinite(session.data.ctrl))


def test_ft_zmp_tracks_the_contact_centre_of_pressure_while_walking(session):
    """Walking loads the feet with shear forces and roll/pitch moments: the F/T formula's
    torque and shear terms must have the right signs to match MuJoCo's contact CoP."""
    session.reset(reference_for_path("turn_left"))
    errs = []
    n = round(6.0 / session.dt)
    for _ in range(n):
        tick = session.step()
        cop = contact_cop(session.model, session.data)
        if tick.zmp is not None and cop is not None:
            errs.append(np.linalg.norm(tick.zmp - cop))
    assert len(errs) > 0.8 * n
    assert np.sqrt(np.mean(np.square(errs))) < 0.002


def test_a_fall_ends_the_episode_with_a_reason(session):
    session.reset(reference_for_path("straight", steps=3))
    session.data.qvel[0] = 3.0  # a hard shove forward
    for _ in range(400):
        session.step()
        if session.end is not None:
            break
    assert session.end is not None and session.end.reason is EndReason.FELL


def test_torque_demand_is_reported_beyond_the_clipped_actuator_force(session):
    session.reset(reference_for_path("straight", steps=3))
    offset = np.zeros(34)
    # left ankle pitch target ramped 1 rad off over the tick: the sole is on the ground, so the
    # joint hardly moves and the servo asks for kp * (up to 1 rad) = up to 1500 N m > 130 N m
    offset[4] = 1.0
    tick = session.step(ctrl_offset=offset)
    assert tick.torque_ratio == pytest.approx(1.0)
    # sampled every 5 ms: the demand is far beyond the limit
    assert tick.torque_demand_ratio > 3.0


def test_stepping_an_ended_episode_raises_instead_of_resuming(session):
    session.reset(reference_for_path("straight", steps=3))
    session.step(com_offset=np.array([np.nan, 0.0, 0.0]))
    assert session.end.reason is EndReason.DIVERGED
    with pytest.raises(SessionError, match="episode has ended"):
        session.step()
    assert session.end.reason is EndReason.DIVERGED  # not silently resumed


def test_wrong_offsets_and_stepping_before_reset_get_clear_errors(session):
    with pytest.raises(SessionError, match="reset"):
        WalkSession().step()
    session.reset(reference_for_path("straight", steps=3))
    with pytest.raises(SessionError, match=r"ctrl_offset: expected shape \(34,\)"):
        session.step(ctrl_offset=np.zeros(3))
    with pytest.raises(SessionError, match="com_offset: expected 3 numbers"):
        session.step(com_offset="abc")
    with pytest.raises(SessionError, match="qpos_noise"):
        session.reset(reference_for_path("straight", steps=3), qpos_noise=float("nan"))


def test_the_tick_pairs_the_measurement_with_the_reference_at_the_same_instant(session):
    ref = reference_for_path("straight", steps=3)
    session.reset(ref)
    for _ in range(50):
        tick = session.step()
    assert tick.reference.t == pytest.approx(tick.t)
    assert tick.sim_time == pytest.approx(50 * session.dt)
    np.testing.assert_array_equal(tick.reference.com, ref.sample(tick.t).com)


def test_the_start_pose_is_solved_for_the_gait_com_height(session):
    """The start pose comes from the gait, not from a keyframe solved at one CoM height."""
    for z in (0.62, 0.68):
        ref = reference_for_path("straight", steps=3, gait=GaitConfig(com_height=z))
        tick = session.reset(ref)
        assert tick.com[2] == pytest.approx(z, abs=1e-6)
        assert tick.com[:2] == pytest.approx(ref.sample(0.0).com[:2], abs=1e-6)


def test_an_unreachable_com_height_is_refused_before_walking(session):
    with pytest.raises(ConfigError, match="com_height"):
        session.reset(reference_for_path("straight", steps=3, gait=GaitConfig(com_height=0.8)))


def test_a_com_offset_moves_the_measured_com_the_same_way(session):
    """Mutation caught: flipping the sign of the CoM offset in `ik_targets`."""
    ends = {}
    for sign in (0.0, 1.0):
        session.reset(reference_for_path("straight", steps=3))
        for _ in range(200):
            tick = session.step(com_offset=np.array([0.0, sign * 0.02, 0.0]))
        ends[sign] = tick.com[1] - tick.reference.com[1]
    assert ends[1.0] - ends[0.0] == pytest.approx(0.02, abs=0.006)


def test_a_scheduled_push_delivers_its_impulse_exactly():
    """Free-floating, without gravity (no contact, no weight), the robot's linear momentum changes
    by exactly F * duration: the push is applied on every physics step inside its window and on
    no other (one extra or missing 1 ms step would be a 1 % error)."""
    session = WalkSession()
    session.reset(reference_for_path("straight", steps=3))
    m, d = session.model, session.data
    m.opt.gravity[:] = 0.0
    d.qpos[2] += 1.0
    mujoco.mj_forward(m, d)
    mass = session.spec.total_mass_kg
    start_s = session.sim_time + 1.5 * session.dt + 0.0023  # inside the second tick
    session.push(m.body("torso").id, (60.0, -30.0, 10.0), start_s, 0.1)
    before = session.step().com_vel * mass
    for _ in range(40):
        tick = session.step()
    # 1e-3 N s: implicit joint damping perturbs it ~1e-4; one 1 ms step too many is 0.06 N s
    np.testing.assert_allclose(tick.com_vel * mass - before, [6.0, -3.0, 1.0], atol=1e-3)
    assert not np.any(d.xfrc_applied)


def test_the_tick_zmp_is_the_ft_zmp_of_the_measure_module(session):
    """The session's float-arithmetic F/T ZMP is `measure.ft_zmp`, in single and double support."""
    session.reset(reference_for_path("straight", steps=3))
    supports = set()
    for _ in range(round(3.0 / session.dt)):
        tick = session.step()
        zmp, fz = ft_zmp(session.model, session.data, session.sensors)
        np.testing.assert_allclose(tick.foot_fz, fz, rtol=0, atol=1e-9)
        np.testing.assert_allclose(tick.zmp, zmp, rtol=0, atol=1e-12)
        supports.add(int(tick.reference.support))
    assert supports == {0, 1, 2}


def test_a_delayed_command_reaches_the_servos_on_its_physics_step():
    """`latency_s` of 2 ms (not a multiple of the 20 ms tick): each tick's target ramp starts
    after exactly 2 physics steps and lasts one tick, so the servo target (`act`) is the
    command 2 ms after the tick's end. Segments: the delay, then every 5 ms (torque samples);
    sensors on every step, so that no segment is split for them."""
    session = WalkSession(substep_sensors=True)
    start = session.reset(reference_for_path("straight", steps=3)).control.ctrl
    session.latency_s = 0.002
    seen = []
    step = mujoco.mj_step

    def spy(model, data, nstep=1):
        seen.append((nstep, data.ctrl.copy(), data.act.copy()))
        step(model, data, nstep=nstep)

    mujoco.mj_step = spy
    try:
        first = session.step().control.ctrl
        second = session.step().control.ctrl
    finally:
        mujoco.mj_step = step
    assert [n for n, _, _ in seen] == [2, 5, 5, 5, 3] * 2
    dt = session.dt
    assert not seen[0][1].any()  # the rate before the first command: hold the start pose
    for k in (1, 2, 3, 4, 5):  # the first ramp, from 2 ms into tick 1 to 2 ms into tick 2
        np.testing.assert_allclose(seen[k][1], (first - start) / dt, rtol=1e-12, atol=1e-12)
    for k in (6, 7, 8, 9):
        np.testing.assert_allclose(seen[k][1], (second - first) / dt, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(seen[1][2], start, atol=1e-12)  # the ramps start and end on
    np.testing.assert_allclose(seen[6][2], first, atol=1e-12)  # the commands


def test_the_latency_changes_only_before_an_episodes_first_step():
    """The command queue holds target rates: a latency changed mid-episode ran one ramp too
    long or cut it, and the servo targets stayed off (3.6e-4 rad) for the rest of the episode.
    A step after such a change is refused by name; set before a reset (also after an episode
    that stepped) or before the first step, it applies; out of range, refused as before."""
    ref = reference_for_path("straight", steps=3)
    session = WalkSession()
    session.latency_s = 0.01  # before any reset
    session.reset(ref)
    session.latency_s = 0.002  # right after the reset
    session.step()
    session.latency_s = 0.002  # the same value: nothing changes
    session.step()
    session.latency_s = 0.0
    with pytest.raises(SessionError, match="latency_s = 0.0 s was set during the episode"):
        session.step()
    session.latency_s = np.float32(0.004)  # before the next reset: fine, a NumPy number too
    session.reset(ref)
    session.step()
    assert session.latency_s == pytest.approx(0.004)
    for bad in (-0.001, 2.0, float("nan"), True, "0.01"):
        with pytest.raises(SessionError, match="latency_s"):
            session.latency_s = bad


def test_a_session_without_torque_statistics_simulates_the_same_in_fewer_mujoco_calls():
    """`torque_stats=False` (the env's sessions): the same states bit for bit, under a delayed
    command and a push that starts and ends inside ticks, with the physics in one `mj_step` call
    between those events instead of one per 5 ms torque sample, and NaN torque ratios. Mutation
    caught (seen failing): the segments of the torque samples kept without the statistics."""
    ref = reference_for_path("straight", steps=3)
    sessions = [
        WalkSession(substep_sensors=True),
        WalkSession(torque_stats=False, substep_sensors=True),
    ]
    calls = [[], []]
    step = mujoco.mj_step
    for k, s in enumerate(sessions):
        s.reset(ref)
        s.latency_s = 0.002
        s.push(s.model.body("torso").id, (40.0, 20.0, 0.0), s.sim_time + 0.0303, 0.1)

        def spy(model, data, nstep=1, seen=calls[k]):
            seen.append(nstep)
            step(model, data, nstep=nstep)

        mujoco.mj_step = spy
        try:
            ticks = [s.step() for _ in range(12)]
        finally:
            mujoco.mj_step = step
        if k == 0:
            assert all(0.0 < t.torque_ratio <= 1.0 for t in ticks)
        else:
            assert all(
                math.isnan(t.torque_ratio) and math.isnan(t.torque_demand_ratio) for t in ticks
            )
    a, b = (s.data for s in sessions)
    for field in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert sum(calls[0]) == sum(calls[1]) == 12 * 20
    # per tick: the 2 ms delay, then one call (split where the push starts and ends)
    assert calls[1][:2] == [2, 18] and len(calls[1]) == 2 * 12 + 2
    assert len(calls[0]) > len(calls[1]) + 30
    with pytest.raises(SessionError, match="torque_stats"):
        WalkSession(torque_stats=1)


@pytest.mark.parametrize("scene", ["flat", "terrain"])
def test_sensors_computed_only_on_each_ticks_last_physics_step_read_the_same(scene):
    """Without `substep_sensors` (the default) MuJoCo's sensor stage runs only on a tick's last
    physics step: the states, every sensor reading and every tick's measurement are the ones of
    sensors on every step, bit for bit, under a delayed command and a push inside ticks, in the
    env's one-call physics and the 5 ms torque segments; the model's own flags are restored.
    Mutation caught (seen failing): the sensors on a tick's first step instead of its last."""
    ref = reference_for_path("straight", steps=3)
    runs = []
    for torque_stats in (True, False):
        for substep in (True, False):
            s = WalkSession(scene=scene, torque_stats=torque_stats, substep_sensors=substep)
            s.reset(ref)
            s.latency_s = 0.003
            s.push(s.model.body("torso").id, (40.0, 20.0, 0.0), s.sim_time + 0.0303, 0.1)
            flags = s.model.opt.disableflags
            ticks = [s.step() for _ in range(40)]
            assert s.model.opt.disableflags == flags
            d = s.data
            zmps = np.array([t.zmp for t in ticks])
            runs.append((d.qpos.copy(), d.qvel.copy(), d.sensordata.copy(), zmps))
    for a, b in ((runs[0], runs[1]), (runs[2], runs[3])):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    assert np.abs(runs[1][2]).sum() > 0.0  # the readings are there
    with pytest.raises(SessionError, match="substep_sensors"):
        WalkSession(substep_sensors="no")


@pytest.mark.parametrize("ik_hz", [200.0, 100.0, 50.0])
def test_a_com_offset_given_between_ik_solves_is_not_ignored(ik_hz):
    """At any IK rate, a CoM offset set on a tick between two solves re-solves the segment's
    end with it: the same offset from the same tick moves the CoM alike at every rate."""
    session = WalkSession(SimConfig(control_hz=200.0, ik_hz=ik_hz))
    session.reset(reference_for_path("straight", steps=3))
    for k in range(201):
        tick = session.step(com_offset=np.array([0.0, 0.02 if k >= 1 else 0.0, 0.0]))
    assert tick.com[1] - tick.reference.com[1] == pytest.approx(0.02, abs=0.006)


def test_the_ik_rate_must_divide_the_control_rate():
    with pytest.raises(ConfigError, match="ik_hz"):
        SimConfig(control_hz=200.0, ik_hz=80.0)
    assert SimConfig(control_hz=200.0, ik_hz=50.0).ik_every == 4
    assert SimConfig().ik_every == 1  # the default: one solve per 50 Hz tick


def test_the_terrain_scene_at_zero_height_walks_like_the_flat_scene():
    """The whole sole collides with the heightfield: a flat heightfield gives the flat walk
    (to a few mm; the contact points differ from the plane's)."""
    metrics = {}
    for scene in ("flat", "terrain"):
        result = run_walk(WalkSession(scene=scene), reference_for_path("straight", steps=6))
        metrics[scene] = result.metrics
        assert not result.metrics["fell"]
    for key, tol in (("com_rms_error_m", 0.002), ("final_position_error_m", 0.003)):
        assert abs(metrics["flat"][key] - metrics["terrain"][key]) < tol, key


def test_a_walk_never_told_to_stop_ends_with_time_limit_at_max_s(session):
    result = run_walk(session, reference_for_velocity((0.1, 0.0, 0.0)), max_s=0.5)
    assert session.end is None and not result.metrics["fell"]
    assert result.metrics["end_reason"].startswith("time_limit")
    assert result.log["t"][-1] == pytest.approx(0.5)


def test_reset_refuses_a_fall_height_above_the_start_pelvis():
    with pytest.raises(ConfigError, match=r"fall_height_m = 0.7 m .* pelvis height 0.6"):
        WalkSession(SimConfig(fall_height_m=0.7)).reset(reference_for_path("straight", steps=3))
    with pytest.raises(ConfigError, match="swing_height"):
        GaitConfig(swing_height=0.0)
    assert GaitConfig(swing_height=0.01).swing_height == 0.01


def test_a_seeded_walk_is_reproducible_and_the_seed_matters():
    """Same seed and joint noise: the same walk bit for bit; another seed: another walk."""
    ends = []
    for seed in (3, 3, 4):
        s = WalkSession()
        s.reset(reference_for_path("straight", steps=3), seed=seed, qpos_noise=0.01)
        for _ in range(150):
            s.step()
        ends.append(s.data.qpos.copy())
    np.testing.assert_array_equal(ends[0], ends[1])
    assert not np.array_equal(ends[0], ends[2])


def _measured_step_times(session, rate: float) -> tuple[float, float, str | None]:
    """Simulated times of the first measured lift-off and touchdown (ankle F/T load of the
    first swing foot < 20 N, then > 150 N) of a straight walk played at `rate`, and the end."""
    session.reset(reference_for_path("straight", steps=4))
    lift = land = None
    while session.end is None and session.data.time < 9.0:
        tick = session.step(time_rate=rate)
        fz = tick.foot_fz
        if lift is None and min(fz) < 20.0:
            lift = (tick.sim_time, int(np.argmin(fz)))
        if lift is not None and land is None and fz[lift[1]] > 150.0:
            land = tick.sim_time
    assert tick.t == pytest.approx(rate * tick.sim_time, abs=1e-9)  # the reference clock
    return lift[0], land, session.end and session.end.reason


@pytest.mark.parametrize("rate", [1.25, 0.8])
def test_a_playback_rate_lifts_and_lands_the_feet_that_much_sooner_or_later(session, rate):
    """The reference runs `rate` times as fast as the simulation: the measured first lift-off
    and touchdown come at their nominal simulated times / rate, and the walk still ends well."""
    lift1, land1, end1 = _measured_step_times(session, 1.0)
    lift, land, end = _measured_step_times(session, rate)
    assert lift == pytest.approx(lift1 / rate, abs=0.03)
    assert land == pytest.approx(land1 / rate, abs=0.03)
    assert end1 is EndReason.DONE
    assert end in (EndReason.DONE, None)  # a slower walk is still walking at 9 s
    tick = session.step(time_rate=rate) if session.end is None else None
    if tick is not None:  # the slower walk tracks its (slower) pattern
        assert np.abs(tick.com[:2] - tick.reference.com[:2]).max() < 0.005


def test_the_playback_rate_scales_the_reference_derivatives_the_controller_gets(session):
    ref = reference_for_path("straight", steps=3)
    session.reset(ref)
    for _ in range(60):
        tick = session.step(time_rate=1.3)
    nominal = ref.sample(tick.t)
    np.testing.assert_array_equal(tick.reference.com, nominal.com)
    np.testing.assert_allclose(tick.reference.com_vel, 1.3 * nominal.com_vel, rtol=1e-12)
    np.testing.assert_allclose(tick.control.sample.com_acc, 1.69 * nominal.com_acc, rtol=1e-12)


def test_a_bad_playback_rate_gets_a_clear_error(session):
    session.reset(reference_for_path("straight", steps=3))
    for bad in (0.0, -1.0, float("nan"), 3.5):
        with pytest.raises(SessionError, match=r"time_rate: expected in \(0, 3.0\]"):
            session.step(time_rate=bad)
    hermite = WalkSession(SimConfig(control_hz=200.0, ik_hz=50.0))
    hermite.reset(reference_for_path("straight", steps=3))
    with pytest.raises(SessionError, match="time_rate: a rate other than 1 needs one IK solve"):
        hermite.step(time_rate=1.1)
    hermite.step(time_rate=1.0)  # the paper's timing works at any IK rate
