"""The torso residual: the IK's pelvis-orientation target turned by (pitch, roll), the CoM held."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pinocchio as pin
import pytest

import mahru_gym  # noqa: F401
from mahru_gym.control.walker import _cross, pelvis_rotation
from mahru_gym.errors import ConfigError
from mahru_gym.policies import ClassicStabilizer
from mahru_gym.sim.config import SimConfig
from mahru_gym.sim.session import WalkSession
from mahru_gym.walking.build import reference_for_path


def _rotation(t, yaw0, yaw_rate, off0, rate):
    off = (off0[0] + rate[0] * t, off0[1] + rate[1] * t)
    return pelvis_rotation(yaw0 + yaw_rate * t, yaw_rate, off, rate)


def test_the_float_cross_product_is_numpys_bit_for_bit():
    """`walker._cross` replaces `np.cross` in the per-tick pelvis rates: the same products and
    differences, so the same bits (zeros, signs and large magnitudes included)."""
    rng = np.random.default_rng(0)
    for k in range(2000):
        a = rng.standard_normal(3) * 10.0 ** rng.integers(-6, 6)
        b = rng.standard_normal(3) * 10.0 ** rng.integers(-6, 6)
        if k % 5 == 0:
            a[:2] = 0.0  # the yaw rate's (0, 0, w)
        got = _cross(*(float(v) for v in a), b)
        want = np.cross(a, b)
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))


def test_pelvis_rotation_is_rz_ry_rx_and_its_rates_are_the_derivatives():
    yaw0, yaw_rate, off0, rate = 0.7, 0.3, (0.2, -0.15), (1.5, -2.0)
    R, w, wd = _rotation(0.0, yaw0, yaw_rate, off0, rate)
    c, s = math.cos(off0[0]), math.sin(off0[0])
    x_axis = np.array([math.cos(yaw0) * c, math.sin(yaw0) * c, -s])  # Rz Ry e_x
    np.testing.assert_allclose(R[:, 0], x_axis, atol=1e-15)  # pitch > 0: the front goes down
    # the left axis: roll < 0 (a lean to the left) lowers the robot's left side
    assert R[2, 1] == pytest.approx(c * math.sin(off0[1]), abs=1e-15) and R[2, 1] < 0
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    h = 1e-5  # central differences of R(t) and of the added angular velocity
    Rp, wp, _ = _rotation(h, yaw0, yaw_rate, off0, rate)
    Rm, wm, _ = _rotation(-h, yaw0, yaw_rate, off0, rate)
    w_total = pin.log3(Rp @ Rm.T) / (2 * h)  # world-frame angular velocity of R
    np.testing.assert_allclose(w_total, w + [0.0, 0.0, yaw_rate], atol=1e-8)
    np.testing.assert_allclose((wp - wm) / (2 * h), wd, atol=1e-7)
    assert np.linalg.norm(wd) > 0.5  # the test sees the cross terms


def _walk(torso: bool, actions: np.ndarray, **kw):
    kw = {"command": (0.15, 0.03, 0.1), "episode_s": 3.0, "foothold_residual": True, **kw}
    env = gym.make("MahruWalk-v1", torso_residual=torso, **kw)
    env.reset(seed=3)
    d = env.unwrapped.session.data
    out = []
    for a in actions:
        a = np.concatenate([a, np.zeros(2 * torso)]).astype(np.float32)
        env.step(a)
        out.append(np.concatenate([d.qpos, d.qvel]))
    return np.array(out)


@pytest.mark.parametrize(
    "kw, n",
    [
        ({}, 120),  # 50 Hz: one IK solve per policy step
        ({"policy_hz": 8.0, "foothold_residual": False}, 20),  # 200 Hz ticks, Hermite between
        ({"timing_residual": True}, 120),  # the gait rate before the torso actions
    ],
)
def test_a_zero_torso_action_walks_the_same_physics_bit_for_bit(kw, n):
    n_act = 6 + 2 * kw.get("foothold_residual", True) + kw.get("timing_residual", False)
    actions = np.random.default_rng(0).uniform(-0.5, 0.5, (n, n_act))
    np.testing.assert_array_equal(_walk(True, actions, **kw), _walk(False, actions, **kw))


@pytest.mark.parametrize("policy_hz", [50.0, 8.0])
def test_the_torso_action_reaches_the_session_on_its_ramp_with_its_rate(policy_hz):
    """The torso action ramps over the policy period as the CoM offset does: each tick passes
    the ramp's value at the end of the IK solve interval it is in (at 50 Hz the target itself)
    and the ramp's rate (target - previous) / period, both [rad, rad/s]. Mutations caught (seen
    failing): the rate left out; the per-tick value (k + 1) / n instead of the solve grid's."""
    env = gym.make("MahruWalk-v1", torso_residual=True, torso_scale_rad=0.2, policy_hz=policy_hz)
    u = env.unwrapped
    env.reset(seed=0)
    calls = []
    real_step = u.session.step

    def spy(com, ctrl, vel, acc, time_rate, pelvis=None, pelvis_rate=None):
        calls.append((pelvis.copy(), pelvis_rate.copy()))
        return real_step(com, ctrl, vel, acc, time_rate, pelvis, pelvis_rate)

    u.session.step = spy
    zero = np.zeros(8, np.float32)
    for _ in range(int(policy_hz)):
        env.step(zero)
    previous = np.zeros(2)
    every, n = u.session.config.ik_every, u.config.decimation
    for a_torso in ([0.5, -0.25], [-0.3, 0.4]):
        calls.clear()
        g0 = u._ticks
        env.step(np.array([0, 0, 0, 0, 0, 0, *a_torso], np.float32))
        target = 0.2 * np.array(a_torso, np.float32).astype(float)
        assert len(calls) == n
        for k, (pelvis, rate) in enumerate(calls):
            frac = min(((g0 + k) // every + 1) * every - g0, n) / n
            np.testing.assert_allclose(pelvis, previous + frac * (target - previous), atol=1e-15)
            np.testing.assert_allclose(rate, (target - previous) * policy_hz, atol=1e-12)
        np.testing.assert_allclose(calls[-1][0], target, atol=1e-15)
        previous = target


def _pelvis_tilt(env) -> tuple[float, float]:
    """Pelvis (pitch, roll) of the simulated robot in its heading frame [rad]."""
    u = env.unwrapped
    m, d = u.session.model, u.session.data
    R = d.xmat[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pelvis")].reshape(3, 3)
    yaw = math.atan2(R[1, 0], R[0, 0])
    Rh = np.array(
        [[math.cos(yaw), math.sin(yaw), 0], [-math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    )
    Rl = Rh @ R  # Ry(pitch) Rx(roll)
    return math.asin(-Rl[2, 0]), math.atan2(Rl[2, 1], Rl[2, 2])


@pytest.mark.parametrize("action, pitch, roll", [((1.0, 0.0), 0.1, 0.0), ((0.0, -1.0), 0.0, -0.1)])
def test_the_torso_action_turns_the_simulated_pelvis_and_the_com_stays(action, pitch, roll):
    """Walking 0.2 m/s, the torso action held from 1 s: the simulated pelvis leans by the
    scale (pitch forward, roll to the right), within 0.02 rad, while the measured CoM stays
    within 1.5 cm of the nominal walk's (the CoM task holds it) and the robot walks on."""
    runs = {}
    for torso_on in (False, True):
        env = gym.make("MahruWalk-v1", command=(0.2, 0.0, 0.0), torso_residual=True, episode_s=4.0)
        obs, _ = env.reset(seed=0)
        com = env.unwrapped.observation_layout["com_meas"]
        tilts, coms = [], []
        for k in range(150):
            a = np.zeros(8, np.float32)
            if torso_on and k >= 50:
                a[6:] = action
            obs, _, term, _, _ = env.step(a)
            assert not term
            if k >= 75:
                tilts.append(_pelvis_tilt(env))
                coms.append(obs[com])
        runs[torso_on] = (np.array(tilts), np.array(coms))
    tilt, com = runs[True]
    tilt0, com0 = runs[False]
    np.testing.assert_allclose(np.median(tilt - tilt0, axis=0), [pitch, roll], atol=0.02)
    assert np.abs(com - com0)[:, :2].max() < 0.015


def test_a_pelvis_offset_between_ik_solves_is_not_ignored():
    """With the IK at 50 Hz under 200 Hz control ticks, a pelvis offset given on a tick between
    solves re-solves (as a CoM offset does): the servo command differs from the nominal one's."""
    cfg = SimConfig(control_hz=200.0, ik_hz=50.0)
    ctrls = []
    for offset in (None, (0.05, 0.0)):
        s = WalkSession(cfg)
        s.reset(reference_for_path("straight", steps=4))
        s.step()  # on the solve grid, nominal
        tick = s.step(pelvis_offset=offset)  # between solves
        ctrls.append(tick.control.ctrl)
    assert np.abs(ctrls[1] - ctrls[0]).max() > 1e-3


def test_torso_settings_are_checked_and_fixed_after_construction():
    with pytest.raises(ConfigError, match="torso_scale_rad = 0.5 is out of range"):
        gym.make("MahruWalk-v1", torso_residual=True, torso_scale_rad=0.5)
    env = gym.make("MahruWalk-v1")
    with pytest.raises(ConfigError, match="torso_residual: cannot change"):
        env.unwrapped.set_config(torso_residual=True)
    with pytest.raises(Exception, match="pelvis_offset: expected shape"):
        s = WalkSession(SimConfig())
        s.reset(reference_for_path("straight", steps=4))
        s.step(pelvis_offset=(0.1, 0.0, 0.0))


def test_the_classic_stabilizer_does_not_fight_a_commanded_lean():
    """With a residual's lean of 0.05 rad to the right held on top (the `StabilizedEnv` sum),
    the stabilizer's ankle-roll tilt feedback reads the tilt relative to the commanded lean
    (`lean_gravity_xy`): its roll offsets stay within 0.05 (in action units) of those without
    the lean. Reading the IMU's gravity as it is (the mutation, seen failing) put them 0.61
    apart."""
    rolls = {}
    for lean in (0.0, 0.5):
        env = gym.make("MahruWalk-v1", command=(0.2, 0.0, 0.0), torso_residual=True)
        stab = ClassicStabilizer(env)
        obs, _ = env.reset(seed=0)
        out = []
        for k in range(150):
            a, _ = stab.predict(obs)
            assert not a[-2:].any()  # the stabilizer itself does not lean
            if k >= 25:
                a[-1] = lean
            obs, _, term, _, _ = env.step(a)
            assert not term
            if k >= 75:
                out.append(a[[3, 5]])
        rolls[lean] = np.mean(out, axis=0)
    assert np.abs(rolls[0.5] - rolls[0.0]).max() < 0.05
