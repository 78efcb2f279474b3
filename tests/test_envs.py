"""The Gymnasium env: API checks, determinism, the zero action, rewards, pushes, terrain,
randomization and config errors (CI smoke rollouts)."""

from __future__ import annotations

import math
import pickle
import sys
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import mahru_gym  # noqa: F401  (registers the ids)
from mahru_gym.envs import MahruWalkEnv
from mahru_gym.envs.config import SECTIONS, EnvConfig, env_config_from_sections
from mahru_gym.envs.rewards import TERMS
from mahru_gym.errors import ConfigError, SessionError
from mahru_gym.sim import terrain
from mahru_gym.sim.session import WalkSession
from mahru_gym.walking.build import reference_for_velocity


def rollout(env, actions, seed=0):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), info


@pytest.mark.parametrize(
    "env_id", ["MahruWalk-v1", "MahruWalkRobust-v1", "MahruWalk-v0", "MahruWalkRobust-v0"]
)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(env_id):
    if env_id.endswith("-v0"):  # Gymnasium says a -v0 id is out of date: made outside
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        if not env_id.endswith("-v0"):
            env = gym.make(env_id)
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped)


def test_both_make_forms_and_the_robust_kwargs():
    a = gym.make("mahru_gym:MahruWalk-v0").unwrapped
    assert isinstance(a, MahruWalkEnv) and not a.config.pushes and a.scene == "flat"
    b = gym.make("MahruWalkRobust-v0", pushes=False, randomize=False, terrain_amplitude_m=0.02)
    u = b.unwrapped
    assert (u.config.pushes, u.config.randomize, u.config.terrain_amplitude_m) == (
        False,
        False,
        0.02,
    )
    assert u.scene == "terrain"


def test_reset_and_step_are_deterministic_for_a_seed():
    env = gym.make("MahruWalkRobust-v0", push_impulse_max_ns=30.0, push_interval_min_s=0.5)
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (120, 6)).astype(np.float32)
    o1, r1, _ = rollout(env, actions, seed=7)
    o2, r2, _ = rollout(env, actions, seed=7)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    o3, _, _ = rollout(env, actions, seed=8)
    assert not np.array_equal(o1[:5], o3[:5])


def test_zero_action_is_the_nominal_gait_bit_for_bit():
    env = gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0)).unwrapped
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.zeros(6, np.float32))
    session = WalkSession()
    session.reset(reference_for_velocity((0.2, 0.0, 0.0)))
    for _ in range(50 * env.config.decimation):
        session.step()
    np.testing.assert_array_equal(env.data.qpos, session.data.qpos)
    np.testing.assert_array_equal(env.data.ctrl, session.data.ctrl)


@pytest.mark.parametrize("policy_hz", [50.0, 8.0])
def test_the_com_residual_reaches_the_ik_once_per_solve_with_the_ramp_velocity(policy_hz):
    """The CoM action ramps over the policy period in the heading frame, and the IK solves once
    per solve interval for the end of it. At 50 Hz (one control tick per policy step) the tick
    passes the target itself and the ramp velocity (target - previous) / period, turned by the
    tick's heading: one IK solve per step. At 8 Hz (25 ticks of 200 Hz, IK at 50 Hz) every tick
    passes the ramp's value at the end of the solve interval it is in: one solve per interval,
    the values on the ramp, the last one the target. The ankle offsets are held over the period.

    Mutations caught (seen failing): the ramp velocity's sign flipped; the per-tick ramp value
    (k + 1) / n passed instead (a solve per tick at 8 Hz)."""
    # turning at 50 Hz (the heading rotates the offset); straight at 8 Hz, where a heading that
    # turns within the 25 ticks would change the world-frame offset, and re-solve, every tick
    turn = 0.2 if policy_hz == 50.0 else 0.0
    env = gym.make(
        "MahruWalk-v0", command=(0.1, 0.0, turn), action_filter_hz=0.0, policy_hz=policy_hz
    )
    u = env.unwrapped
    env.reset(seed=0)
    calls, solves = [], []
    real_step, real_compute = u.session.step, u.session.controller.compute

    def spy(com, ctrl, vel, acc, time_rate, pelvis=None, pelvis_rate=None):
        assert time_rate == 1.0  # no timing residual: the paper's timing
        assert pelvis is None and pelvis_rate is None  # no torso residual
        r = u._tick.reference  # the heading the env used: of the reference before the tick
        calls.append((com.copy(), ctrl.copy(), vel.copy(), acc.copy(), r.left_foot, r.right_foot))
        return real_step(com, ctrl, vel, acc, time_rate)

    def count(*args, **kwargs):
        solves.append(1)
        return real_compute(*args, **kwargs)

    u.session.step = spy
    u.session.controller.compute = count
    zero = np.zeros(6, np.float32)
    for _ in range(int(4 * policy_hz)):  # walk and turn a while, so the heading is not zero
        env.step(zero)
    a = np.array([0.5, -0.25, 0.1, 0, 0, -0.2], np.float32)
    every = u.session.config.ik_every
    for step in range(3):
        calls.clear()
        solves.clear()
        g0 = u._ticks
        env.step(a)
        n, period = len(calls), u.dt
        grid = sum(1 for g in range(g0, g0 + n) if g % every == 0)  # the IK's own solve ticks
        assert n == u.config.decimation == {50.0: 1, 8.0: 25}[policy_hz]
        assert every == {50.0: 1, 8.0: 4}[policy_hz]
        target = a[:2].astype(float) * u.config.com_scale_m
        rate = target / period if step == 0 else np.zeros(2)  # held after the first step
        heading_frame = []
        for com, ctrl, vel, acc, lf, rf in calls:
            yaw = 0.5 * (lf[3] + rf[3])
            rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
            assert abs(yaw) > 0.1 or turn == 0.0
            heading_frame.append(rot.T @ com[:2])
            np.testing.assert_allclose(vel[:2], rot @ rate, atol=1e-9)
            assert com[2] == vel[2] == 0.0 and not acc.any()
            assert np.count_nonzero(ctrl) == 2  # left pitch and right roll offsets, held
        h = np.array(heading_frame)
        np.testing.assert_allclose(h[-1], target, atol=1e-12)
        distinct = [k for k in range(n) if k == 0 or not np.array_equal(h[k], h[k - 1])]
        # the CoM offset adds no solve, except one where a step starts between two solves and
        # changes the offset or its rate there (step 1: the ramp's rate drops to 0)
        extra = 1 if g0 % every and step < 2 else 0
        assert len(solves) == grid + extra
        if step == 0:  # on the ramp from zero: fractions of the target, rising
            frac = h @ target / (target @ target)
            np.testing.assert_allclose(h, np.outer(frac, target), atol=1e-12)
            assert np.all(np.diff(frac) >= 0) and 0 < frac[0] and frac[-1] == pytest.approx(1)
            assert len(distinct) == grid == (1 if policy_hz == 50.0 else 7)  # a value per solve
    env.close()


def test_reward_is_the_sum_of_its_terms():
    env = gym.make("MahruWalkRobust-v0")
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(30):
        _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        assert set(info["reward_terms"]) >= {"alive", "com_tracking", "zmp_margin", "action_rate"}
        assert tuple(info["reward_terms"]) == TERMS
        assert r == pytest.approx(sum(info["reward_terms"].values()), abs=1e-12)
        if term or trunc:
            break


def test_info_keys_and_the_observation_layout():
    env = gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0))
    obs, info = env.reset(seed=0)
    lay = env.unwrapped.observation_layout
    assert lay.size == obs.shape[0]
    assert lay["command"].stop - lay["command"].start == 3
    np.testing.assert_allclose(obs[lay["command"]], [0.2, 0.0, 0.0])
    np.testing.assert_allclose(obs[lay["gravity_imu"]], [0, 0, -1], atol=1e-6)
    phases = []
    for _ in range(150):
        obs, _, _, _, info = env.step(np.zeros(6, np.float32))
        phases.append(info["gait_phase"])
        for k in ("failure", "reward_terms", "sim_time", "support", "push", "foothold_clipped"):
            assert k in info
    assert 0.0 <= min(phases) and max(phases) < 1.0
    # the plan and the measured robot agree relative to their stance soles (no drift)
    np.testing.assert_allclose(obs[lay["com_meas"]], obs[lay["com_plan"]], atol=0.01)


def test_a_scheduled_push_delivers_its_impulse_and_is_reported():
    env = gym.make("MahruWalk-v0", command=(0.0, 0.0, 0.0)).unwrapped
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(6, np.float32))
    env.schedule_push((0.0, 50.0, 0.0), 0.1)  # left, in the heading frame
    reported = None
    vy0 = env.session.data.qvel[1]
    for _ in range(10):
        _, _, _, _, info = env.step(np.zeros(6, np.float32))
        reported = reported or info["push"]
    # the robot was pushed to the left (the exact impulse is checked free-floating in
    # tests/test_sim_walk.py)
    assert env.session.data.qvel[1] - vy0 > 0.02
    assert reported["impulse_ns"] == pytest.approx(5.0)
    assert reported["direction_rad"] == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(reported["force_n"], [0.0, 50.0, 0.0], atol=1e-9)
    # the info's record is the caller's: editing it leaves the env's own (`last_push`) alone
    reported["force_n"][1], reported["impulse_ns"] = 999.0, 0.0
    assert env.last_push["force_n"][1] == pytest.approx(50.0)
    assert env.last_push["impulse_ns"] == pytest.approx(5.0)


def test_a_queued_push_keeps_its_force_when_the_caller_reuses_the_array():
    """The env's push queue and `WalkSession.push` copy the force: a script that fills one
    array for several pushes gets each push's own force (the array was once kept, so every
    queued push took the last one written)."""
    env = gym.make("MahruWalk-v0", command=(0.0, 0.0, 0.0)).unwrapped
    env.reset(seed=0)
    f = np.array([0.0, 50.0, 0.0])
    env.schedule_push(f, 0.1, start_s=0.2, frame="world")
    f[:] = (0.0, -80.0, 0.0)
    env.schedule_push(f, 0.1, start_s=0.5, frame="world")
    f[:] = np.nan
    forces = []
    for _ in range(30):
        *_, info = env.step(np.zeros(6, np.float32))
        if info["push"] is not None and (not forces or forces[-1] != info["push"]["force_n"]):
            forces.append(info["push"]["force_n"])
    assert [list(v) for v in forces] == [[0.0, 50.0, 0.0], [0.0, -80.0, 0.0]]
    g = np.array([10.0, 0.0, 0.0])
    push = env.session.push(env.torso_id, g, 1.0, 0.1)
    g[:] = np.nan
    np.testing.assert_array_equal(push.force_n, [10.0, 0.0, 0.0])


def test_set_config_refuses_the_compiled_ik_switch():
    """`native_ik` builds the session's controller: changing it later would be ignored."""
    env = gym.make("MahruWalk-v0").unwrapped
    with pytest.raises(ConfigError, match="native_ik: cannot change after construction"):
        env.set_config(native_ik=True)


def test_a_diverging_sensor_reading_is_clipped_to_the_bound_and_nan_becomes_zero():
    """`observe` clips before the float32 cast: a finite reading beyond float32's range (a
    diverging joint velocity) is observed as +-OBS_BOUND, as the docs say, not as 0 (the
    float32 inf that `nan_to_num` used to zero); +-inf the same; NaN as 0."""
    import dataclasses

    import mahru_gym.envs.observations as ob
    from mahru_gym.envs.observations import OBS_BOUND, observe

    env = gym.make("MahruWalk-v1", command=(0.2, 0.0, 0.0)).unwrapped
    env.reset(seed=0)
    seen = []
    ob.observe = lambda *a, **k: seen.append((a, k)) or observe(*a, **k)  # Estimator.observe's
    try:
        env.step(np.zeros(6, np.float32))
    finally:
        ob.observe = observe
    ((args, kwargs),) = seen
    sf = args[3]
    qd = sf.qd_leg.copy()
    qd[:4] = (1e39, -1e39, np.inf, np.nan)
    obs = observe(*args[:3], dataclasses.replace(sf, qd_leg=qd), *args[4:], **kwargs).obs
    k = env.observation_layout["qd_leg"].start
    assert obs.dtype == np.float32
    np.testing.assert_array_equal(obs[k : k + 4], [OBS_BOUND, -OBS_BOUND, OBS_BOUND, 0.0])
    untouched = observe(*args, **kwargs).obs
    np.testing.assert_array_equal(obs[k + 4 :], untouched[k + 4 :])


def test_an_incline_beyond_the_heightfields_range_is_refused_when_the_env_is_made():
    """0.05 rad (the key's upper bound) rises 0.575 m over the 11.5 m from the flat patch to
    the field's edge, above the heightfield's 0.5 m: refused by name at construction and in
    set_config (it used to fail at every reset with the heights' span); 0.04 rad walks."""
    with pytest.raises(ConfigError, match=r"terrain_slope_rad = 0.05 .* <= 0.0434 rad"):
        gym.make("MahruWalk-v1", terrain_slope_rad=0.05)
    # the limit printed is allowed (rounded down: 0.04345 rad was printed 0.0435, refused)
    gym.make("MahruWalk-v1", terrain_slope_rad=0.0434)
    env = gym.make("MahruWalk-v1", terrain_slope_rad=0.04)
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"terrain_slope_rad = 0.04 with terrain_amplitude_m"):
        env.unwrapped.set_config(terrain_amplitude_m=0.1)


@pytest.mark.parametrize("cell_m, scale_m", [(0.06, 0.15), (0.24, 0.48)])
def test_the_flat_patch_must_cover_the_start_soles_cells(cell_m, scale_m):
    """A flat patch smaller than the heightfield cells under the start pose's soles put the
    robot on the bumps at reset (an audit: with terrain_flat_radius_m 0 the soles started 4-6
    cm inside 10 cm bumps and the first step threw the pelvis up at 1.1-1.4 m/s). Refused by
    name with the smallest radius allowed; at that radius the ground under the soles is
    exactly flat and nothing penetrates at reset."""
    from mahru_gym.sim.terrain import height_at

    kw = {"terrain_amplitude_m": 0.1, "terrain_cell_m": cell_m, "terrain_scale_m": scale_m}
    with pytest.raises(ConfigError, match=r"terrain_flat_radius_m = 0.1 m: the robot would st"):
        gym.make("MahruWalk-v1", terrain_flat_radius_m=0.1, **kw)
    flat = gym.make("MahruWalk-v1", **kw).unwrapped
    with pytest.raises(ConfigError, match="allowed terrain_flat_radius_m >= ") as exc:
        flat.set_config(terrain_flat_radius_m=0.1)
    least = float(str(exc.value).split(">= ")[1].split(" m")[0])
    assert 0.2 < least < 0.5  # the default 0.5 m is allowed with every cell size
    env = gym.make("MahruWalk-v1", terrain_flat_radius_m=least, **kw)
    u = env.unwrapped
    for seed in range(3):
        env.reset(seed=seed)
        d = u.data  # the soles rest on z = 0 (no contact, or one at the surface)
        assert min((d.contact[i].dist for i in range(d.ncon)), default=0.0) > -1e-4
        for sid in u.session.sensors.sole_ids:  # the ground under the soles' corners
            x, y, _ = d.site_xpos[sid]
            for dx in (-0.12, 0.12):
                for dy in (-0.07, 0.07):
                    assert height_at(u.model, x + dx, y + dy) == 0.0
        env.step(np.zeros(env.action_space.shape))
        assert abs(d.qvel[2]) < 0.05  # not thrown up by the ground


def test_actions_and_pushes_that_are_not_real_numbers_are_refused_by_name():
    """Strings, objects, complex numbers, booleans, ragged lists and integers beyond a float
    (which NumPy raised on deep inside, or converted with a warning) are a `SessionError` /
    `ConfigError` naming the argument; NumPy's float32 numbers are numbers."""
    env = gym.make("MahruWalk-v1").unwrapped
    env.reset(seed=0)
    for bad in ("abcdef", {"a": 1}, ["a"] * 6, [10**400, 0, 0, 0, 0, 0], np.ones(6, complex),
                np.ones(6, bool), [[1, 2], [3]]):  # fmt: skip
        with pytest.raises(SessionError, match="action: expected"):
            env.step(bad)
    env.step([0, 0, 0, 0, 0, 0])  # a list of ints is an action
    for kw, message in (
        ({"duration_s": 10**400}, "duration_s: expected a number"),
        ({"duration_s": True}, "duration_s: expected a number"),
        ({"duration_s": 0.1, "start_s": 10**400}, "start_s: expected a time"),
    ):
        with pytest.raises(ConfigError, match=message):
            env.schedule_push((0.0, 50.0, 0.0), **kw)
    for force in ((10**400, 0, 0), (True, 0, 0), np.ones(3, complex), ("1", "0", "0")):
        with pytest.raises(ConfigError, match="force_n: expected 3 finite real numbers"):
            env.schedule_push(force, 0.1)  # (a bool was taken as 1 N, a string as its number)
    # finite but past the bound: turned into the world frame it overflowed inside `step`
    with pytest.raises(ConfigError, match=r"force_n: a component of 1\.7e\+308 N is out of range"):
        env.schedule_push((1.7e308, 1.7e308, 0.0), 0.1)
    env.schedule_push((1e9, -1e9, 0.0), 0.001)  # the bound itself is a force
    for force in (  # real numbers in any form are a force
        (np.array(1.0), np.array(0.0), np.array(0.0)),
        np.array([1.0, 0.0, 0.0], dtype=object),
        [np.float32(1.0), np.int64(0), 0.0],
        np.ones(3, np.float16),
    ):
        env.schedule_push(force, 0.1)
    env.schedule_push((0.0, 50.0, 0.0), np.float32(0.1), start_s=np.float32(1.0))


def test_terrain_regenerates_per_seed_and_keeps_a_flat_start():
    env = gym.make("MahruWalk-v0", terrain_amplitude_m=0.03).unwrapped
    env.reset(seed=0)
    h0 = env.model.hfield_data.copy()
    env.reset(seed=0)
    np.testing.assert_array_equal(h0, env.model.hfield_data)
    env.reset(seed=1)
    assert not np.array_equal(h0, env.model.hfield_data)
    _, _, _, _, _, elev = terrain.hfield_geometry(env.model)
    assert h0.max() * elev == pytest.approx(0.03)
    assert terrain.height_at(env.model, 0.0, 0.0) == 0.0


def test_a_coarser_terrain_cell_samples_the_same_area_and_makes_fewer_sole_contacts():
    def standing_contacts(cell):
        env = gym.make(
            "MahruWalk-v0", terrain_amplitude_m=0.02, terrain_cell_m=cell, terrain_scale_m=0.24
        ).unwrapped
        env.reset(seed=0)
        _, nrow, ncol, hx, hy, _ = terrain.hfield_geometry(env.model)
        assert terrain.cell_size_m(env.model) == pytest.approx(cell)
        assert (hx, hy) == (12.0, 12.0) and nrow == ncol == round(24 / cell) + 1
        assert terrain.height_at(env.model, 0.0, 0.0) == 0.0  # the flat start patch
        env.step(np.zeros(6, np.float32))  # standing at the start: both soles on the ground
        return env.session.data.ncon

    fine, coarse = standing_contacts(0.06), standing_contacts(0.12)
    # one contact per triangle prism under a sole: a quarter of the cells, far fewer contacts
    assert coarse >= 8 and coarse <= fine / 2


def test_the_terrain_scale_must_span_two_cells():
    with pytest.raises(ConfigError, match=r"terrain_scale_m = 0.15: must be >= 2 terrain cells"):
        gym.make("MahruWalk-v0", terrain_amplitude_m=0.02, terrain_cell_m=0.12)
    gym.make("MahruWalk-v0", terrain_cell_m=0.12)  # flat ground: no heightfield, no rule
    with pytest.raises(ConfigError, match="terrain_cell_m: cannot change after construction"):
        gym.make("MahruWalk-v0", terrain_amplitude_m=0.02).unwrapped.set_config(
            terrain_cell_m=0.12, terrain_scale_m=0.24
        )


def test_a_random_action_rollout_with_the_strongest_disturbances_never_raises():
    env = gym.make(
        "MahruWalkRobust-v0",
        push_impulse_max_ns=100.0,
        push_interval_min_s=0.2,
        push_interval_max_s=0.5,
        terrain_amplitude_m=0.1,
        terrain_scale_m=0.12,
        episode_s=5.0,
    )
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    ends = 0
    for _ in range(2000):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        if term or trunc:
            ends += 1
            if term:
                assert info["failure"] in ("fell", "diverged")
            env.reset()
    assert ends > 0


def test_a_nan_action_ends_the_episode_cleanly_and_stepping_on_raises():
    env = gym.make("MahruWalk-v0").unwrapped
    env.reset(seed=0)
    _, r, term, _, info = env.step(np.full(6, np.nan, np.float32))
    assert term and info["failure"] == "diverged"
    # every term named, as on any other step (the fall only: a logger of terms by name)
    assert tuple(info["reward_terms"]) == TERMS and r == sum(info["reward_terms"].values()) < 0
    with pytest.raises(SessionError, match="ended"):
        env.step(np.zeros(6, np.float32))
    with pytest.raises(SessionError, match="shape"):
        env.reset(seed=0)
        env.step(np.zeros(5, np.float32))


def test_randomization_changes_the_simulated_model_only():
    env = gym.make("MahruWalk-v0", randomize=True).unwrapped
    nominal_kp = env.session.spec.kp.copy()
    env.reset(seed=0)
    m1 = env.model.body_mass.copy()
    env.reset(seed=1)
    assert not np.array_equal(m1, env.model.body_mass)
    assert not np.array_equal(env.model.actuator_gainprm[:, 0], nominal_kp)
    np.testing.assert_array_equal(env.session.spec.kp, nominal_kp)  # the controller's numbers
    env2 = gym.make("MahruWalk-v0").unwrapped
    env2.reset(seed=0)
    np.testing.assert_array_equal(env2.model.actuator_gainprm[:, 0], nominal_kp)


def test_a_randomized_com_shift_moves_every_bodys_simulated_com():
    """Each body's simulated CoM is where its randomized `body_ipos` puts it, in the body
    frame. Bodies compiled with the CoM at their origin (8 links here) are flagged
    `body_sameframe` BODY, and before MuJoCo 4 `mj_setConst` kept the flag: their shift never
    reached the simulation (seen failing with mujoco 3.2.7)."""
    env = gym.make("MahruWalk-v0", randomize=True).unwrapped
    env.reset(seed=0)
    m, d = env.model, env.data
    assert np.count_nonzero(~np.any(env.randomizer.nominal["body_ipos"][1:], axis=1)) > 0
    mujoco.mj_kinematics(m, d)
    for b in range(1, m.nbody):
        local = d.xmat[b].reshape(3, 3).T @ (d.xipos[b] - d.xpos[b])
        np.testing.assert_allclose(local, m.body_ipos[b], atol=1e-12, err_msg=m.body(b).name)
    env.set_config(randomize=False)  # and the nominal flags come back with the nominal model
    env.reset(seed=2)
    np.testing.assert_array_equal(m.body_sameframe, env.randomizer.nominal["body_sameframe"])
    env.close()


def test_calm_episodes_have_no_disturbance_and_come_at_their_rate():
    """With `calm_episode_prob`, an episode of the robust env is, at that rate, the nominal
    gait's own conditions: flat heightfield, nominal model, no pushes (sensor noise stays).

    Mutation caught (seen failing): the calm config not passed to the push queue (pushes in
    calm episodes)."""
    calm_env = gym.make(
        "MahruWalkRobust-v0",
        calm_episode_prob=1.0,
        push_interval_min_s=0.3,
        push_interval_max_s=0.4,
        episode_s=2.0,
    ).unwrapped
    nominal = gym.make("MahruWalk-v0").unwrapped
    nominal.reset(seed=0)
    for seed in range(2):
        _, info = calm_env.reset(seed=seed)
        assert info["calm"]
        assert not np.any(calm_env.model.hfield_data)
        np.testing.assert_array_equal(calm_env.model.body_mass, nominal.model.body_mass)
        pushed = False
        while True:
            _, _, term, trunc, info = calm_env.step(np.zeros(6, np.float32))
            pushed |= info["push"] is not None
            if term or trunc:
                break
        assert not pushed and not term
    mixed = gym.make("MahruWalkRobust-v0", calm_episode_prob=0.3).unwrapped
    calm = [mixed.reset(seed=k)[1]["calm"] for k in range(200)]
    assert 0.2 < np.mean(calm) < 0.4
    _, info = gym.make("MahruWalkRobust-v0").unwrapped.reset(seed=0)
    assert not info["calm"]


def test_path_mode_truncates_when_the_walk_is_over():
    env = gym.make("MahruWalk-v0", path="turn_left", episode_s=60.0)
    env.reset(seed=0)
    for _ in range(3000):
        _, _, term, trunc, info = env.step(np.zeros(6, np.float32))
        if term or trunc:
            break
    assert trunc and not term
    assert 10.0 < info["sim_time"] < 13.0


def test_the_gait_phase_advances_at_the_named_walks_own_step_timing():
    """`zigzag` steps in 0.95 + 0.15 s, not the default 0.8 + 0.2: from the first lift-off the
    gait phase advances by 0.5 dt / (Ts + Td) every policy step, across the lift-offs too (with
    the default timing it crawled at 0.0084 and jumped 0.034 at each lift-off: 11 degrees of
    the observation's phase angle)."""
    env = gym.make("MahruWalk-v1", path="zigzag")
    env.reset(seed=0)
    gait = env.unwrapped.session.reference.gait
    assert (gait.ssp_duration, gait.dsp_duration) == (0.95, 0.15)
    phases = []
    for _ in range(200):
        phases.append(env.step(np.zeros(env.action_space.shape, np.float32))[4]["gait_phase"])
    phases = np.array(phases)
    walking = phases[np.argmax(phases > 0) :]
    step = np.mod(np.diff(walking), 1.0)
    assert len(step) > 100
    np.testing.assert_allclose(step, 0.5 * 0.02 / 1.1, rtol=0, atol=1e-9)


def test_time_limit_comes_from_episode_s_and_policy_hz():
    env = gym.make("MahruWalk-v0", episode_s=1.0, policy_hz=25.0)
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, term, trunc, _ = env.step(np.zeros(6, np.float32))
        if term or trunc:
            break
    assert trunc and steps == 25


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"policy_hz": 30.0}, "policy_hz = 30 is not a rate of whole control ticks"),
        ({"policy_hz": 200 / 3}, "policy_hz = 66.66666667 is not a rate of whole control"),
        ({"policy_hz": 50.0000001}, "policy_hz = 50.0000001 is not a rate of whole control"),
        ({"terrain_amplitude_m": np.True_}, "terrain_amplitude_m"),
        ({"episode_s": -1.0}, r"episode_s = -1.0 is out of range; allowed \[0.5, 300.0\] s"),
        ({"terrain_scale_m": 0.05}, r"terrain_scale_m = 0.05 is out of range; allowed \[0.12"),
        ({"pushes": 1}, "pushes: expected true or false"),
        ({"command": (0.1, 0.0)}, "command: expected"),
        ({"command": 5}, r"command: expected \(vx, vy, yaw_rate\), three finite numbers"),
        ({"command": (10**400, 0, 0)}, r"command: expected \(vx, vy, yaw_rate\)"),
        ({"path": "moonwalk"}, "path: unknown walk 'moonwalk'"),
        ({"command_vy_max": 0.12}, r"command_vy_max = 0.12 is out of range; allowed \[-0.075"),
        ({"command": (5.0, 0.0, 0.0)}, r"command: vx = 5.0 is beyond the step limits; allowed \["),
        ({"command": (0.1, 0.0, -0.5)}, r"command: yaw_rate = -0.5 is beyond the step limits"),
        ({"push_impulse_min_ns": 30.0}, "push_impulse_min_ns = 30.0 is above"),
        ({"command_change_max_s": 0.3}, r"command_change_min_s = 0.0 s with command_change_max_s"),
        ({"command_change_max_s": 5.0}, r"allowed command_change_min_s in \[0.5, "),
        ({"color": "red"}, "color: unknown env argument"),
        ({"terrain_amplitude_m": 0.02, "episode_s": 100.0}, "episode_s = 100.0 s: at the fastest"),
    ],
)
def test_invalid_config_values_raise_clear_errors(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        gym.make("MahruWalk-v0", **kwargs)


def test_a_numpy_bool_is_a_flag():
    """`pushes=np.True_` (a mask's element) was refused as "expected true or false"."""
    env = gym.make("MahruWalk-v1", pushes=np.True_, randomize=np.False_)
    assert env.unwrapped.config.pushes is True and env.unwrapped.config.randomize is False


def test_command_changes_come_at_the_configured_intervals():
    """Mid-episode command changes every U(min, max) s, as configured (the draw used to raise
    the minimum to 0.5 s silently, and a maximum below that crashed every reset)."""
    env = gym.make("MahruWalk-v1", command_change_min_s=0.5, command_change_max_s=0.6).unwrapped
    k = env.observation_layout["command"]
    obs, _ = env.reset(seed=3)
    times, last = [], obs[k].copy()
    for step in range(1, 150):  # 3 s at 50 Hz
        obs, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        assert not (term or trunc)
        if not np.array_equal(obs[k], last):
            times.append(step * 0.02)
            last = obs[k].copy()
    gaps = np.diff([0.0, *times])
    assert len(times) >= 4 and gaps.min() >= 0.5 - 1e-9 and gaps.max() <= 0.6 + 0.02 + 1e-9


def test_the_yaml_spells_out_every_default_in_its_section():
    from mahru_gym.config import load_yaml

    path = __import__("pathlib").Path(__file__).resolve().parents[1] / "configs" / "env.yaml"
    data = load_yaml(path)
    assert env_config_from_sections(data) == EnvConfig()
    assert sorted(k for keys in data.values() for k in keys) == sorted(EnvConfig().to_dict())
    assert set(data) == set(SECTIONS)
    with pytest.raises(ConfigError, match="pushes.episode_s: unknown key"):
        env_config_from_sections({"pushes": {"episode_s": 3.0}})


def test_the_env_pickles_and_runs_in_vector_envs():
    env = gym.make("MahruWalk-v0").unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert clone.config == env.config
    venv = gym.vector.SyncVectorEnv([lambda: gym.make("MahruWalk-v0")] * 2)
    obs, _ = venv.reset(seed=0)
    obs, *_ = venv.step(np.zeros((2, 6), np.float32))
    assert obs.shape == (2, env.observation_layout.size)
    venv.close()


def test_the_stabilizer_beats_the_zero_residual_on_a_short_push_scenario():
    # walking 0.2 m/s, a 0.1 s push to the left at gait phase 0.125 (left stance, right swing:
    # the weakest lateral case). Scan 9.0-11.5 N s: the zero residual survives 9.0, 9.9, 10.2
    # and falls at 9.3, 9.6, 10.5, 10.8, 11.5 (not monotone); ClassicStabilizer (default gains,
    # 6-D env) survives 9.0-10.8 and falls at 11.5. Two impulses inside the zero's failures.
    import math

    from mahru_gym.envs.scenarios import push_trial
    from mahru_gym.policies import ClassicStabilizer, ZeroResidual

    env = gym.make("MahruWalk-v0", command=(0.2, 0.0, 0.0), episode_s=10.0)
    for impulse in (9.45, 10.65):
        push = dict(impulse_ns=impulse, direction_rad=math.pi / 2, phase=0.125)
        assert not push_trial(env, ZeroResidual(env), **push), impulse
        assert push_trial(env, ClassicStabilizer(env), **push), impulse


def test_the_env_runs_in_async_and_subprocess_vector_envs():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # worker processes do not inherit the registration: the "module:id" form imports mahru_gym
    venv = gym.vector.AsyncVectorEnv([lambda: gym.make("mahru_gym:MahruWalk-v0")] * 2)
    obs, _ = venv.reset(seed=0)
    obs, *_ = venv.step(np.zeros((2, 6), np.float32))
    assert obs.shape[0] == 2 and np.all(np.isfinite(obs))
    venv.close()
    sb3 = SubprocVecEnv([lambda: gym.make("mahru_gym:MahruWalk-v0")] * 2)
    obs = sb3.reset()
    obs, rewards, dones, infos = sb3.step(np.zeros((2, 6), np.float32))
    assert obs.shape[0] == 2 and len(infos) == 2 and "reward_terms" in infos[0]
    sb3.close()


def egl_python(code: str) -> str:
    """The last line `code` prints, run in a fresh Python with `MUJOCO_GL=egl` (it applies only
    before MuJoCo's first import)."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.split("\n")[-2]


def test_rgb_array_frames_render_headless_and_follow_the_robot():
    """`render_mode="rgb_array"` gives (height, width, 3) uint8 frames of the tracking camera on
    the terrain scene (EGL, in a fresh process so that MUJOCO_GL applies); a frame after a
    second of walking differs from the first."""

    code = (
        "import gymnasium as gym, numpy as np, mahru_gym\n"
        "env = gym.make('MahruWalkRobust-v0', render_mode='rgb_array', width=64, height=48)\n"
        "env.reset(seed=0); a = env.render()\n"
        "for _ in range(50): env.step(np.zeros(6, np.float32))\n"
        "b = env.render(); env.close()\n"
        "print(a.shape, a.dtype, int(np.abs(a.astype(int) - b).sum() > 0), int(a.std() > 1))\n"
    )
    assert egl_python(code) == "(48, 64, 3) uint8 1 1"


def test_two_rendering_envs_in_one_process_each_show_their_own_terrain():
    """A reset's new heightfield goes to the resetting env's own OpenGL context: with two envs
    rendering in one process it went to whichever rendered last (the resetting env kept its
    old terrain, the other showed the new one)."""

    code = (
        "import gymnasium as gym, numpy as np, mahru_gym\n"
        "kw = dict(render_mode='rgb_array', terrain_amplitude_m=0.08, terrain_scale_m=0.3,\n"
        "          width=96, height=72)\n"
        "a, b, fresh = (gym.make('MahruWalk-v1', **kw) for _ in range(3))\n"
        "a.reset(seed=1); a.render(); b.reset(seed=2); b2 = b.render()\n"
        "a.reset(seed=3); a3 = a.render(); fresh.reset(seed=3); f3 = fresh.render()\n"
        "d = lambda x, y: float(np.abs(x.astype(int) - y).mean())\n"
        "print(d(a3, f3), d(b.render(), b2), d(b2, f3) > 1)\n"
    )
    assert egl_python(code) == "0.0 0.0 True"


def test_action_deadband_is_a_soft_threshold_before_the_filter():
    """With `action_deadband = w`, actions with |a| <= w walk the nominal gait bit for bit and
    any action `a` moves the robot exactly as `sign(a) (|a| - w)` without the dead band (the
    filter runs after it); the action penalty still sees the policy's own action.

    Mutations caught (seen failing): the dead band applied after the filter; a hard threshold
    (a kept unshrunk above w)."""
    from mahru_gym.control.residual import deadband

    np.testing.assert_allclose(
        deadband(np.array([-0.5, -0.2, 0.0, 0.1, 0.3, 1.0]), 0.2),
        [-0.3, 0.0, 0.0, 0.0, 0.1, 0.8],
        atol=1e-15,
    )
    kw = {"command": (0.15, 0.0, 0.1), "action_filter_hz": 5.0}
    rng = np.random.default_rng(3)
    small = rng.uniform(-0.3, 0.3, (60, 6)).astype(np.float32)
    big = rng.uniform(-1.0, 1.0, (60, 6)).astype(np.float32)
    runs = {}
    for name, width, actions in (
        ("nominal", 0.0, np.zeros_like(small)),
        ("small", 0.3, small),
        ("big", 0.3, big),
        ("shrunk", 0.0, deadband(big.astype(np.float64), 0.3)),
    ):
        env = gym.make("MahruWalk-v0", action_deadband=width, **kw)
        env.reset(seed=0)
        rewards = []
        for a in actions:
            _obs, r, term, trunc, info = env.step(a)
            rewards.append(info["reward_terms"]["action"])
            assert not (term or trunc)
        runs[name] = (env.unwrapped.data.qpos.copy(), rewards)
    np.testing.assert_array_equal(runs["small"][0], runs["nominal"][0])
    np.testing.assert_array_equal(runs["big"][0], runs["shrunk"][0])
    assert not np.array_equal(runs["big"][0], runs["nominal"][0])
    assert min(runs["small"][1]) < 0.0  # penalised on the policy's action, not the applied one


def test_the_action_filter_is_a_first_order_low_pass_at_its_cutoff():
    """`action_filter_hz = f`: the applied action is `y += k (a - y)` from 0 at the reset, with
    k = 1 - exp(-2 pi f dt) (0.467 at 5 Hz and a 50 Hz policy): the filtered env walks exactly
    as an unfiltered one given that sequence. (A coefficient without its 2 pi passed every
    other test.)"""
    rng = np.random.default_rng(5)
    actions = rng.uniform(-0.6, 0.6, (40, 6))
    k = 1.0 - math.exp(-2 * math.pi * 5.0 * 0.02)  # the env's expression
    y, filtered = np.zeros(6), []
    for a in actions:
        y = y + k * (a - y)
        filtered.append(y)
    ends = []
    for hz, seq in ((5.0, actions), (0.0, filtered)):
        env = gym.make("MahruWalk-v0", command=(0.15, 0.0, 0.0), action_filter_hz=hz)
        env.reset(seed=0)
        for a in seq:
            assert not any(env.step(a)[2:4])
        ends.append(env.unwrapped.data.qpos.copy())
    np.testing.assert_array_equal(ends[0], ends[1])


def test_the_control_rate_is_one_tick_per_policy_step_from_50_hz_up():
    """Policy rates >= 50 Hz get one control tick per step; slower ones the smallest multiple
    >= 50 Hz with a whole number of 1 ms physics steps per tick; the env's session runs it."""
    from mahru_gym.envs.config import control_rate

    rates = (5, 8, 10, 20, 25, 40, 50, 100, 200)
    assert [control_rate(p) for p in rates] == [50, 200, 50, 100, 50, 200, 50, 100, 200]
    env = gym.make("MahruWalk-v0", policy_hz=20.0)
    u = env.unwrapped
    assert u.session.config.control_hz == 100.0 and u.config.decimation == 5
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(6, np.float32))
    assert info["sim_time"] == pytest.approx(0.05)
    env.close()


def test_sensor_noise_has_the_configured_spread_per_channel():
    from mahru_gym.envs.observations import add_sensor_noise

    env = gym.make("MahruWalk-v0", sensor_noise=True).unwrapped
    env.reset(seed=0)
    sf = env.sensors.read(env.session.data)
    c, rng, bias = env.config, np.random.default_rng(0), np.array([0.01, -0.02])
    draws = [add_sensor_noise(sf, c, rng, bias) for _ in range(4000)]
    expected = {
        "gyro": (c.noise_gyro, 3),
        "accel": (c.noise_accel, 3),
        "q_leg": (c.noise_joint_pos, 12),
        "qd_leg": (c.noise_joint_vel, 12),
        "ankle_force": (c.noise_force_n, 6),
        "ankle_torque": (c.noise_torque_nm, 6),
    }
    for name, (std, n) in expected.items():
        d = np.array([getattr(f, name).ravel() - getattr(sf, name).ravel() for _, f in draws])
        assert d.shape[1] == n
        np.testing.assert_allclose(d.std(axis=0), std, rtol=0.08, err_msg=name)
        np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=4 * std / np.sqrt(len(d)))
    g = np.array([gr - sf.gravity_in_imu for gr, _ in draws])  # bias (pitch, -roll, 0) + noise
    np.testing.assert_allclose(g.mean(axis=0), [-0.02, -0.01, 0.0], atol=1e-3)
    np.testing.assert_allclose(g.std(axis=0), c.noise_gravity, rtol=0.08)


def test_push_lateral_scale_narrows_the_impulse_range_sideways_only():
    from mahru_gym.envs.config import EnvConfig
    from mahru_gym.envs.perturbations import draw_push, lateral_factor

    round_cfg = EnvConfig(pushes=True, push_impulse_min_ns=10.0, push_impulse_max_ns=30.0)
    oval = round_cfg.replace(push_lateral_scale=0.5)
    rng_r, rng_o, rng = (np.random.default_rng(5) for _ in range(3))
    draws = [
        (draw_push(rng_r, round_cfg, 0.0, 0.001), draw_push(rng_o, oval, 0.0, 0.001))
        for _ in range(4000)
    ]
    for r, o in draws:
        # scale 1: the plain draws, in their order (seeded runs unchanged by the new key)
        plain = (rng.uniform(2.0, 4.0), rng.uniform(0.1, 0.1), rng.uniform(10, 30))
        assert (r.start_s, r.duration_s, r.impulse_ns) == plain
        assert r.direction_rad == rng.uniform(-np.pi, np.pi)
        # scale 0.5: the same draw, its impulse times the ellipse's radius in its direction
        assert (o.start_s, o.duration_s, o.direction_rad) == (
            r.start_s,
            r.duration_s,
            r.direction_rad,
        )
        c, s = np.cos(r.direction_rad), np.sin(r.direction_rad)
        assert o.impulse_ns == pytest.approx(r.impulse_ns / np.sqrt(c**2 + (s / 0.5) ** 2))
    side = [o.impulse_ns for _, o in draws if abs(np.sin(o.direction_rad)) > 0.99]
    ahead = [o.impulse_ns for _, o in draws if abs(np.cos(o.direction_rad)) > 0.99]
    assert 14.0 < max(side) <= 15.0 and 5.0 <= min(side) < 6.0  # 0.5 x [10, 30]
    assert 29.0 < max(ahead) <= 30.0 and min(ahead) >= 9.5
    assert lateral_factor(0.0, 0.5) == 1.0
    assert lateral_factor(np.pi / 2, 0.5) == pytest.approx(0.5)


def test_push_liftoff_window_starts_the_random_pushes_only_just_after_a_lift_off():
    """With `push_liftoff_window` w each random push starts at a tick whose gait phase is
    within w of a stride after a lift-off (phase 0 or 0.5), waiting for it when it falls due
    outside; at the default 0.5 the same seed's pushes start as drawn, some of them outside."""

    def push_phases(window):
        env = MahruWalkEnv(
            command=(0.2, 0.0, 0.0),
            pushes=True,
            push_interval_min_s=0.6,
            push_interval_max_s=1.0,
            push_impulse_min_ns=1.0,  # small: the walk goes on
            push_impulse_max_ns=2.0,
            push_liftoff_window=window,
            episode_s=8.0,
        )
        env.reset(seed=4)
        starts, done, out = set(), False, []
        while not done:
            phase, t0 = env.gait_phase, env.sim_time
            *_, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
            push = info["push"]
            if push is not None and push["start_s"] not in starts:
                starts.add(push["start_s"])
                assert t0 - 1e-9 <= push["start_s"] < info["sim_time"]  # began in this step
                out.append(phase)  # the phase at the step's start (a step: 0.01 of it)
            done = term or trunc
        assert info["failure"] is None
        return out

    def near_liftoff(phase, w):  # the step's phase plus one step's advance reaches [0, w)
        return (phase + 0.01) % 0.5 < w + 0.01

    narrow = push_phases(0.05)
    assert len(narrow) >= 5 and all(near_liftoff(p, 0.05) for p in narrow), narrow
    anywhere = push_phases(0.5)
    assert len(anywhere) >= 5 and not all(near_liftoff(p, 0.05) for p in anywhere), anywhere


def test_the_timing_residual_adds_the_gait_rate_and_its_zero_is_the_paper_timing():
    kw = dict(command=(0.2, 0.0, 0.0), foothold_residual=True)
    plain, timed = MahruWalkEnv(**kw), MahruWalkEnv(timing_residual=True, **kw)
    names = timed.observation_layout.action_names
    assert names == (*plain.observation_layout.action_names, "gait_rate")
    assert timed.action_space.shape == (9,) and timed.observation_space.shape == (
        plain.observation_space.shape[0] + 1,
    )
    o1, _ = plain.reset(seed=3)
    o2, _ = timed.reset(seed=3)
    for _ in range(60):
        o1, *_ = plain.step(np.zeros(8, np.float32))
        o2, *_ = timed.step(np.zeros(9, np.float32))
    np.testing.assert_array_equal(o2[:-1], o1)
    np.testing.assert_array_equal(timed.session.data.qpos, plain.session.data.qpos)
    with pytest.raises(ConfigError, match="timing_residual: cannot change"):
        timed.set_config(timing_residual=False)


@pytest.mark.parametrize("a, rate", [(1.0, 1.5), (-1.0, 0.5), (0.4, 1.2)])
def test_the_gait_rate_action_plays_the_pattern_that_much_faster(a, rate):
    env = MahruWalkEnv(command=(0.2, 0.0, 0.0), timing_residual=True, timing_scale=0.5)
    env.reset(seed=0)
    action = np.zeros(7, np.float32)
    action[6] = a
    t0, sim0 = env.session.t, env.sim_time
    for _ in range(25):
        env.step(action)
    assert env.sim_time - sim0 == pytest.approx(0.5)
    assert env.session.t - t0 == pytest.approx(rate * 0.5)


def test_the_terrain_reach_check_counts_the_fastest_playback_rate_and_set_config_checks_it():
    gym.make("MahruWalkRobust-v0", episode_s=30.0)  # fits the 12 m terrain at the paper's timing
    with pytest.raises(ConfigError, match="at playback rate 1.9 the walk may reach 15.8 m"):
        gym.make("MahruWalkRobust-v0", episode_s=30.0, timing_residual=True, timing_scale=0.9)
    env = MahruWalkEnv(terrain_amplitude_m=0.02, episode_s=20.0)
    with pytest.raises(ConfigError, match="episode_s = 100.0 s: at the fastest command"):
        env.set_config(episode_s=100.0)
    assert env.config.episode_s == 20.0  # refused: unchanged


def test_set_config_changes_the_action_scales():
    env = MahruWalkEnv(command=(0.2, 0.0, 0.0), timing_residual=True, timing_scale=0.5)
    env.set_config(timing_scale=0.9, com_scale_m=0.05)
    env.reset(seed=0)
    action = np.zeros(7, np.float32)
    action[6] = 1.0
    t0 = env.session.t
    env.step(action)
    assert env.session.t - t0 == pytest.approx(1.9 * env.dt)
    np.testing.assert_allclose(env.scales.vector(False, True)[[0, 6]], [0.05, 0.9])


def test_above_the_ik_rate_the_timing_env_solves_every_tick_and_walks_the_same_gait():
    """At a 100 Hz policy (control 100 Hz, IK 50 Hz with a Hermite curve between solves) the
    timing residual solves the IK every tick instead: a zero gait rate walks the same gait
    within 1e-4 (m, rad) after 1 s, not bit for bit."""
    kw = dict(command=(0.2, 0.0, 0.0), policy_hz=100.0)
    plain, timed = MahruWalkEnv(**kw), MahruWalkEnv(timing_residual=True, **kw)
    assert (plain.session.config.ik_every, timed.session.config.ik_every) == (2, 1)
    plain.reset(seed=0)
    timed.reset(seed=0)
    for _ in range(100):
        plain.step(np.zeros(6, np.float32))
        timed.step(np.zeros(7, np.float32))
    diff = np.abs(timed.session.data.qpos - plain.session.data.qpos).max()
    assert 0.0 < diff < 1e-4


def test_a_push_trial_cut_short_by_the_time_limit_is_not_a_success():
    """A trial whose episode ends before the settling window is over saw no survival; the
    protocol's push episode leaves room for the wait, the push and the window. Mutation
    caught (seen failing): a truncated trial after the push counted as survived."""
    from mahru_gym.envs.scenarios import push_trial
    from mahru_gym.evaluation import Protocol, push_env_kwargs
    from mahru_gym.policies import ZeroResidual

    trial = dict(impulse_ns=2.0, direction_rad=0.0, phase=0.25, warmup_s=1.0, settle_s=3.0)
    short = gym.make("MahruWalk-v1", command=(0.2, 0.0, 0.0), episode_s=3.5)
    assert not push_trial(short, ZeroResidual(short), **trial)
    kwargs = push_env_kwargs({}, Protocol(push_warmup_s=1.0, push_settle_s=3.0))
    env = gym.make("MahruWalk-v1", **kwargs)
    assert push_trial(env, ZeroResidual(env), **trial)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is Linux's")
def test_human_rendering_without_a_display_raises_instead_of_ending_the_interpreter(monkeypatch):
    """GLFW's failure inside MuJoCo's viewer ended the process (exit status 1, no exception)."""
    from mahru_gym.envs.rendering import RenderError

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("MahruWalk-v0", render_mode="human")
    env.reset(seed=0)
    with pytest.raises(RenderError, match='use render_mode="rgb_array" with MUJOCO_GL=egl'):
        env.render()
    env.close()


def test_an_action_outside_the_box_walks_as_its_clipped_value_and_stays_the_callers():
    """Entries beyond [-1, 1] act as the bound, bit for bit (observation, reward, the state
    and the observed previous action), -0.0 passes as itself, in range or not; the caller's
    array (float32 or float64) is neither changed nor kept by the env."""
    wild = np.array([2.5, -3.0, -0.0, 0.4, 1.0 + 1e-12, -1.0], dtype=np.float64)
    tame = np.array([1.0, -1.0, -0.0, 0.4, 1.0, -1.0])
    inside = np.array([0.1, -0.2, -0.0, 0.3, 0.0, -0.5], dtype=np.float32)
    envs = [gym.make("MahruWalk-v1", command=(0.2, 0.0, 0.0)).unwrapped for _ in range(2)]
    for e in envs:
        e.reset(seed=3)
    inside64 = inside.astype(np.float64)
    cases = ((wild, tame), (inside, inside64), (inside64, inside64.copy()), (wild, tame))
    for given, clipped in cases:
        before = given.copy()
        a, b = envs[0].step(given), envs[1].step(clipped.copy())
        np.testing.assert_array_equal(given, before)  # not clipped in place
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        kept = envs[0]._prev_action
        assert kept is not given and np.signbit(kept[2])  # -0.0 stays -0.0
        given[2] = 0.5  # the caller reuses its buffer: the env's copy does not follow
        assert kept[2] == 0.0 and np.signbit(kept[2])
        given[2] = -0.0
    np.testing.assert_array_equal(envs[0].data.qpos, envs[1].data.qpos)
