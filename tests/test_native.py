"""The compiled IK + feed-forward and estimator (`mahru_gym.native`): the Python path's results
to rounding.

The first test in a fresh cache builds the core (about 2 minutes; `cmeel-eigen` and `pybind11`
come with the dev extra). Set `MAHRU_GYM_SKIP_NATIVE=1` to skip these tests where no C++
compiler is available.
"""

from __future__ import annotations

import os
import re
import sys
import textwrap
from concurrent.futures import ThreadPoolExecutor

import gymnasium as gym
import numpy as np
import pytest

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym import native
from mahru_gym.control.ik import IkConfig
from mahru_gym.control.walker import NativeIk, WalkingController
from mahru_gym.errors import ConfigError
from mahru_gym.native.__main__ import main as native_main
from mahru_gym.robot import load_mujoco, load_pinocchio, mj_qpos_to_pin, robot_spec
from mahru_gym.walking.build import reference_for_path

pytestmark = pytest.mark.skipif(
    os.environ.get(native.SKIP_ENV) == "1", reason=f"{native.SKIP_ENV}=1"
)

MODEL = load_pinocchio()
SPEC = robot_spec(load_mujoco())
HOME = mj_qpos_to_pin(load_mujoco().key("home").qpos)


@pytest.fixture(scope="module")
def built():
    return native.build()


def controllers(iterations: int = 1, feedforward: bool = True):
    cfg = IkConfig(iterations=iterations)
    spec = SPEC
    core = NativeIk(MODEL, HOME, cfg, feedforward)
    py = WalkingController(MODEL, spec, HOME, cfg, feedforward=feedforward)
    nat = WalkingController(MODEL, spec, HOME, cfg, feedforward=feedforward, native=core)
    return py, nat


@pytest.mark.parametrize("iterations, feedforward", [(1, True), (3, True), (1, False)])
def test_native_ticks_equal_the_python_path_to_rounding(built, iterations, feedforward):
    """Along a walk with a new random CoM and pelvis offset every tick (as a residual policy
    gives), the joint targets, rates, accelerations, torques, servo commands, residuals and
    limit flags of the two paths agree."""
    py, nat = controllers(iterations, feedforward)
    ref = reference_for_path("turn_left")
    rng = np.random.default_rng(3)
    for k in range(150):
        s = ref.sample(0.5 + 0.02 * k)
        offs = dict(
            com_offset=rng.normal(0.0, 0.02, 3),
            com_offset_vel=rng.normal(0.0, 0.05, 3),
            com_offset_acc=rng.normal(0.0, 0.5, 3),
            pelvis_offset=rng.normal(0.0, 0.1, 2),
            pelvis_offset_rate=rng.normal(0.0, 0.2, 2),
        )
        a, b = py.compute(s, **offs), nat.compute(s, **offs)
        for name, tol in (("q_ref", 1e-11), ("qd_ref", 1e-10), ("tau_ff", 1e-8), ("ctrl", 1e-10)):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=tol)
        np.testing.assert_allclose(b.ik.a, a.ik.a, rtol=0, atol=1e-8)
        assert b.ik.limited == a.ik.limited
        assert b.ik.residual == pytest.approx(a.ik.residual, rel=1e-6, abs=1e-12)
        if not feedforward:
            assert not b.tau_ff.any()


@pytest.mark.parametrize("path", ["turn_left", "side_left"])
def test_native_tick_in_one_call_equals_sampling_then_computing(built, path):
    """`compute_in_phase` (the reference sample, its IK targets, the solve and the servo
    command in one compiled call) against `reference.sample` + `at_rate` + `compute` on a
    second compiled controller: along a walk (double and single support, a turn, both swing
    sides, the rest before the walk skipped), with random CoM and pelvis offsets (or none),
    playback rates other than 1, the samples agree to 1e-12 and the commands to 1e-10."""
    from mahru_gym.walking.reference import ARRAY_FIELDS, at_rate

    ref = reference_for_path(path)
    _, a = controllers()
    _, b = controllers()
    rng = np.random.default_rng(5)
    t, seen = 0.3, set()
    for k in range(400):
        rate = 1.0 if k % 3 else float(rng.uniform(0.6, 1.6))
        t += 0.02 * rate
        phase = ref.phase_at(t)
        if phase is None:
            continue
        assert not ref.has_changes(phase)
        seen.add((int(phase.support), phase.swing_side))
        offs = {}
        if k % 4:
            offs = dict(
                com_offset=rng.normal(0.0, 0.02, 3),
                com_offset_vel=rng.normal(0.0, 0.05, 3),
                com_offset_acc=rng.normal(0.0, 0.5, 3),
            )
        if k % 2:
            offs.update(pelvis_offset=rng.normal(0.0, 0.1, 2))
            if k % 5:
                offs.update(pelvis_offset_rate=rng.normal(0.0, 0.2, 2))
        want = a.compute(at_rate(ref.sample(t), rate), **offs)
        got = b.compute_in_phase(ref, phase, t, rate, **offs)
        for name in ARRAY_FIELDS:
            np.testing.assert_allclose(
                getattr(got.sample, name), getattr(want.sample, name), rtol=0, atol=1e-12
            )
        for name in ("t", "support", "phase_index", "phase_progress"):
            assert getattr(got.sample, name) == getattr(want.sample, name)
        for name, tol in (("q_ref", 1e-11), ("qd_ref", 1e-10), ("tau_ff", 1e-8), ("ctrl", 1e-10)):
            np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=0, atol=tol)
        assert got.ik.limited == want.ik.limited
    assert {(0, None), (1, "right"), (2, "left")} <= seen


def test_native_tick_in_one_call_refuses_what_it_cannot_compute(built):
    """A review: a time outside the phase was extrapolated (CoM 4 km away), a phase with a
    moved landing would lose the correction, and a controller without the core failed with an
    AttributeError; a NaN time found the last phase emitted and an infinite one emitted phases
    forever. Each is a named error now; the packed phase is read-only."""
    from mahru_gym.errors import PlanningError

    ref = reference_for_path("straight", steps=4)
    py, nat = controllers()
    phase = ref.phase_at(1.5)
    with pytest.raises(ValueError, match="outside phase"):
        nat.compute_in_phase(ref, phase, phase.t_end + 0.5, 1.0)
    with pytest.raises(ValueError, match="no compiled core"):
        py.compute_in_phase(ref, phase, 1.5, 1.0)
    for bad in (float("nan"), float("inf"), None):
        with pytest.raises(PlanningError, match="not a finite time"):
            ref.phase_at(bad)
    with pytest.raises(ValueError, match="read-only"):
        ref.native_phase(phase)[0] = 0.0
    swing = next(p for p in ref.generator.phases if p.swing_side is not None)
    ref.retarget_swing(swing.t_start + 0.2 * swing.duration, (0.01, 0.0), 0.9)
    with pytest.raises(ValueError, match="moved in flight"):
        nat.compute_in_phase(ref, swing, swing.t_start + 0.5 * swing.duration, 1.0)


def test_a_float32_time_rate_steps_as_its_float64(built):
    """A NumPy float32 playback rate made the session's clock and the Python path's rate
    arithmetic float32 (the compiled tick's was float64: 1e-9 apart in the servo command); the
    session takes it as a float."""
    from mahru_gym.sim.session import WalkSession

    outs = []
    for rate in (np.float32(1.25), float(np.float32(1.25))):
        s = WalkSession()
        s.reset(reference_for_path("straight", steps=4), seed=0)
        for _ in range(60):
            tick = s.step(time_rate=rate)
        assert type(s.t) is float
        outs.append(tick.control.ctrl)
    np.testing.assert_array_equal(outs[0], outs[1])


def test_native_session_takes_the_one_call_tick_but_for_a_moved_landing(built):
    """The compiled session steps through the one-call tick (`compute_in_phase`'s, past its
    checks: `_in_phase`) inside the phases, and through the sample and `compute` where a
    landing moved in flight (the foothold residual's correction lives in the Python sample)
    and after the walk."""
    env = gym.make("MahruWalk-v1", native_ik=True, foothold_residual=True, command=(0.2, 0, 0))
    env.reset(seed=0)
    ctrl = env.unwrapped.session.controller
    calls = {"one": 0, "two": 0}
    one, two = ctrl._in_phase, ctrl.compute

    def count(name, f):
        def g(*args, **kwargs):
            calls[name] += 1
            return f(*args, **kwargs)

        return g

    ctrl._in_phase, ctrl.compute = count("one", one), count("two", two)
    act = np.zeros(env.action_space.shape)
    for _ in range(60):
        env.step(act)
    assert calls == {"one": 60, "two": 0}
    rng = np.random.default_rng(0)
    for _ in range(100):  # landings moved in flight: the swing under way carries the change
        act[6:8] = rng.uniform(-0.5, 0.5, 2)
        env.step(act)
    assert env.unwrapped.session.reference._changes
    assert calls["two"] > 0 and calls["one"] > 60


def test_native_limits_and_bad_targets_as_the_python_path(built):
    """A CoM target out of reach clips the legs to their limits on both paths (the same
    clipped joints), and non-finite targets keep the last solution with NaN rates."""
    py, nat = controllers()
    s = reference_for_path("straight", steps=4).sample(1.0)
    limited = 0
    for k in range(10):  # the CoM raised until the knees are stretched past their limit
        offset = np.array([0.0, 0.0, 0.03 * k])
        a, b = py.compute(s, com_offset=offset), nat.compute(s, com_offset=offset)
        assert b.ik.limited == a.ik.limited
        limited += a.ik.limited
        np.testing.assert_allclose(b.q_ref, a.q_ref, rtol=0, atol=1e-9)
    assert limited >= 3  # the limit path really ran
    bad = np.array([np.nan, 0.0, 0.0])
    a, b = py.compute(s, com_offset=bad), nat.compute(s, com_offset=bad)
    assert np.isinf(a.ik.residual) and np.isinf(b.ik.residual)
    assert np.isnan(b.ik.v).all() and np.isnan(b.ik.a).all()
    np.testing.assert_allclose(b.ik.q, a.ik.q, rtol=0, atol=1e-9)  # the last solution, kept


def test_native_env_walks_as_the_python_env(built):
    """`native_ik=True` steps the same simulation to rounding: 150 policy steps of the flat env
    with random residual actions."""
    envs = [gym.make("MahruWalk-v1", native_ik=flag) for flag in (False, True)]
    for e in envs:
        e.reset(seed=1)
    assert envs[1].unwrapped.session.controller.native is not None
    assert envs[0].unwrapped.session.controller.native is None
    from mahru_gym.envs.observations import NativeEstimator

    assert isinstance(envs[1].unwrapped.estimator, NativeEstimator)
    assert not isinstance(envs[0].unwrapped.estimator, NativeEstimator)
    rng = np.random.default_rng(0)
    for _ in range(150):
        act = rng.uniform(-0.2, 0.2, envs[0].action_space.shape).astype(np.float32)
        out = [e.step(act) for e in envs]
        np.testing.assert_allclose(out[1][0], out[0][0], rtol=0, atol=1e-7)
        assert out[1][2:4] == out[0][2:4] == (False, False)  # it walks on, on both paths
    q0, q1 = (e.unwrapped.session.data.qpos for e in envs)
    np.testing.assert_allclose(q1, q0, rtol=0, atol=1e-8)
    # a reset restarts the one compiled core of the session from the new start pose
    core = envs[1].unwrapped.session._native
    envs[1].reset(seed=2)
    assert envs[1].unwrapped.session._native is core


def _noisy_pushed_env(**kwargs):
    """A flat `-v1` env with sensor noise, a tilted IMU and random pushes every 0.5-1 s (up to
    8 N s; `kwargs` add to or override these)."""
    noisy = {"sensor_noise": True, "bias_tilt_rad": 0.05, "pushes": True}
    pushes = {"push_interval_min_s": 0.5, "push_interval_max_s": 1.0, "push_impulse_max_ns": 8.0}
    return gym.make("MahruWalk-v1", **{**noisy, **pushes, **kwargs})


def test_native_estimator_equals_the_python_estimator(built):
    """The compiled estimator's kinematics (CoM, its velocity, both soles' positions, yaws and
    velocities) and its F/T ZMP agree with `Estimator`'s to rounding, on the noisy sensor
    frames of a walk with random pushes, random residual actions and a tilted IMU."""
    from mahru_gym.envs.observations import Estimator, NativeEstimator, add_sensor_noise

    env = _noisy_pushed_env()
    u = env.unwrapped
    env.reset(seed=4)
    py, nat = Estimator(u.session.pin_model), NativeEstimator(u.session.pin_model)
    rng = np.random.default_rng(1)
    zmps = pushed = 0
    for _ in range(120):
        *_, info = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape).astype(np.float32))
        pushed += info["push"] is not None
        _, sf = add_sensor_noise(u.sensors.read(u.session.data), u.config, rng, u._bias)
        q_rest = u._tick.control.ik.q
        a, b = py.kinematics(sf, q_rest), nat.kinematics(sf, q_rest)
        for x, y in ((a.com, b.com), (a.com_vel, b.com_vel)):
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-12)
        for side in ("left", "right"):
            (pa, ya, va), (pb, yb, vb) = a.soles[side], b.soles[side]
            np.testing.assert_allclose(pb, pa, rtol=0, atol=1e-12)
            np.testing.assert_allclose(vb, va, rtol=0, atol=1e-12)
            assert yb == pytest.approx(ya, abs=1e-12)
        za, zb = py.ft_zmp(sf, a), nat.ft_zmp(sf, b)
        assert (za is None) == (zb is None)
        if za is not None:
            zmps += 1
            np.testing.assert_allclose(zb, za, rtol=0, atol=1e-10)
    assert zmps > 100  # the feet carry the robot: the ZMP was compared
    assert pushed > 0
    with pytest.raises(RuntimeError, match="kinematics call first"):
        NativeEstimator(u.session.pin_model).ft_zmp(sf, a)


def _observe_args(u, rng):
    """The arguments of `Estimator.observe` as the env's `_observe` builds them (its sensor
    noise drawn from `rng`)."""
    from mahru_gym.control.feedforward import left_load_fraction
    from mahru_gym.envs.observations import GRAVITY, add_sensor_noise, stance_side

    s, tick = u.session, u._tick
    r = tick.reference
    grav, sf = add_sensor_noise(u.sensors.read(s.data), u.config, rng, u._bias)
    side = stance_side(
        int(r.support), left_load_fraction(r.zmp, r.left_foot, r.right_foot, int(r.support))
    )
    sid = s.sensors.sole_ids[0 if side == "left" else 1]
    tx, ty, _ = s.data.site_xpos[sid].tolist()
    return [
        tick, side, grav, sf, tick.control.ik.q, (tx, ty, u._site_yaw(sid)),
        u._gait_phase(s.t), s.spec.total_mass_kg * GRAVITY, u._command, u._prev_action,
        u.config.obs_version >= 1,
    ]  # fmt: skip


def _assert_same_observed(a, b) -> None:
    # float32 entries: one rounding of the float64 value may land a float32 step apart
    np.testing.assert_allclose(b.obs, a.obs, rtol=1e-6, atol=1e-6)
    assert b.obs.dtype == a.obs.dtype == np.float32 and b.obs.shape == a.obs.shape
    np.testing.assert_allclose(b.com_error_m, a.com_error_m, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.com_vel_error, a.com_vel_error, rtol=0, atol=1e-12)
    assert (b.zmp_true is None) == (a.zmp_true is None)
    if a.zmp_true is not None:
        np.testing.assert_allclose(b.zmp_true, a.zmp_true, rtol=0, atol=1e-12)
    assert b.plan_sole == a.plan_sole


@pytest.mark.parametrize(
    "obs_version, residuals",
    [(0, {}), (1, {"foothold_residual": True, "timing_residual": True, "torso_residual": True})],
)
def test_native_observation_equals_the_python_observation(built, obs_version, residuals):
    """The compiled observation (`NativeEstimator.observe`: kinematics, F/T ZMP and the
    observation in one call) agrees with `Estimator.observe`'s on the same noisy sensor frames:
    a walk with random pushes, turning commands, random residual actions and a tilted IMU, in
    every support and from either stance sole (observation version 0 with the six ankle and
    CoM residuals; version 1 with all eleven); and a tick without a loaded foot, a NaN and a
    huge sensor value are handled alike (0, the bound)."""
    assert gym.make("MahruWalk-v1", **residuals).action_space.shape == (11 if residuals else 6,)
    import dataclasses

    from mahru_gym.envs.observations import Estimator, NativeEstimator

    env = _noisy_pushed_env(
        obs_version=obs_version, command_change_min_s=1.0, command_change_max_s=2.0, **residuals
    )
    u = env.unwrapped
    env.reset(seed=5)
    py, nat = Estimator(u.session.pin_model), NativeEstimator(u.session.pin_model)
    rng = np.random.default_rng(2)
    seen = set()
    for _ in range(150):
        *_, term, trunc, info = env.step(
            rng.uniform(-0.3, 0.3, env.action_space.shape).astype(np.float32)
        )
        if term or trunc:
            env.reset(seed=int(rng.integers(100)))
        args = _observe_args(u, rng)
        seen.add((int(args[0].reference.support), args[1]))
        _assert_same_observed(py.observe(*args), nat.observe(*args))
    assert seen == {(0, "left"), (0, "right"), (1, "left"), (2, "right")}  # every valid pair
    args[0] = dataclasses.replace(args[0], zmp=None)  # no foot loaded
    a, b = py.observe(*args), nat.observe(*args)
    assert a.zmp_true is None
    _assert_same_observed(a, b)
    sf = args[3]
    args[3] = dataclasses.replace(
        sf, gyro=np.array([np.nan, 1e30, -np.inf]), q_leg=np.full(12, 1e300)
    )
    a, b = py.observe(*args), nat.observe(*args)
    assert a.obs[3] == 0.0 and a.obs[4] == 100.0 and a.obs[5] == -100.0
    _assert_same_observed(a, b)


def test_native_cores_refuse_wrong_sizes(built):
    """Built without Eigen's and Pinocchio's asserts (-DNDEBUG), the cores check the sizes
    themselves: a wrong-sized input is an exception, not a read past an array."""
    from mahru_gym.envs.observations import NativeEstimator

    est = NativeEstimator(MODEL)
    core = est._core
    q, quat, gyro, leg = HOME.copy(), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(12)
    assert core.kinematics(q, quat, gyro, leg, leg).shape == (48,)
    for args in (
        (q[:-1], quat, gyro, leg, leg),
        (q, quat, gyro, leg[:-1], leg),
        (q, quat, gyro, leg, np.zeros(13)),
    ):
        with pytest.raises(ValueError, match="wrong size"):
            core.kinematics(*args)
    with pytest.raises(TypeError):  # a fixed-size argument of another size: pybind11's refusal
        core.kinematics(q, quat[:3], gyro, leg, leg)
    sensed, foot, scalars = np.r_[quat, np.zeros(45)], np.zeros(4), np.zeros(17)
    obs, aux = core.observe(q, sensed, foot, foot, foot[:3], foot[:2], foot[:2], scalars,
                            np.zeros(3), True)  # fmt: skip
    assert obs.shape == (74,) and obs.dtype == np.float32 and aux.shape == (10,)
    for k, bad, match in (
        (1, sensed[:-1], "sensed has the wrong size"),
        (2, foot[:3], "too short"),
        (4, foot[:2], "too short"),
        (7, scalars[:-1], "17 entries"),
        (7, np.r_[3.0, scalars[1:]], "support or side"),
        (7, np.r_[0.0, 2.0, scalars[2:]], "support or side"),
    ):
        args = [q, sensed, foot, foot, foot[:3], foot[:2], foot[:2], scalars, np.zeros(3), True]
        args[k] = bad
        with pytest.raises(ValueError, match=match):
            core.observe(*args)
    nat = NativeIk(MODEL, HOME, IkConfig(iterations=1), True)
    mod = native.load()
    with pytest.raises(ValueError, match="q_init has the wrong size"):
        mod.IkCore(MODEL.saveToString(), HOME[:-1], 0, 0, 0, 7, np.zeros(12), np.zeros(12),
                   1, 1e-6, 1e-6, True, 1e-3)  # fmt: skip
    with pytest.raises(ValueError, match="one entry per leg joint"):
        mod.IkCore(MODEL.saveToString(), HOME, 0, 0, 0, 7, np.zeros(11), np.zeros(11),
                   1, 1e-6, 1e-6, True, 1e-3)  # fmt: skip
    with pytest.raises(ValueError, match="outside the model's q"):
        mod.IkCore(MODEL.saveToString(), HOME, 0, 0, 0, MODEL.nq - 5, np.zeros(12),
                   np.zeros(12), 1, 1e-6, 1e-6, True, 1e-3)  # fmt: skip
    with pytest.raises(ValueError, match="18 entries"):
        nat._core.solve(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), np.eye(3), np.eye(3),
                        np.zeros(17), np.zeros(18), 0.5)  # fmt: skip


def test_native_mismatch_and_unbuilt_are_named(built, tmp_path, monkeypatch):
    core = NativeIk(MODEL, HOME, IkConfig(iterations=1), True)
    spec = SPEC
    with pytest.raises(ValueError, match="ik_config"):
        WalkingController(MODEL, spec, HOME, IkConfig(iterations=2), native=core)
    with pytest.raises(ValueError, match="feedforward"):
        WalkingController(MODEL, spec, HOME, IkConfig(iterations=1), False, native=core)
    with pytest.raises(ValueError, match="model"):
        WalkingController(load_pinocchio(), spec, HOME, IkConfig(iterations=1), native=core)
    with pytest.raises(ConfigError, match="native_ik"):
        gym.make("MahruWalk-v1", native_ik="yes")
    # an empty cache: the message says what to run
    monkeypatch.setenv("MAHRU_GYM_NATIVE_DIR", str(tmp_path))
    monkeypatch.setattr(native, "_loaded", None)
    with pytest.raises(native.NativeError, match="python -m mahru_gym.native build"):
        native.load()
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))
    with pytest.raises(native.NativeError, match="no C\\+\\+ compiler"):
        native.build(verbose=False)


def fake_cxx(tmp_path, body: str):
    """A stand-in compiler for `$CXX` (no real compile): a Python script that runs `body` with
    `out`, the path after `-o`, set."""
    script = tmp_path / "fake-cxx"
    script.write_text(
        f"#!{sys.executable}\nimport os, shutil, sys, time\n"
        f"out = sys.argv[sys.argv.index('-o') + 1]\n{textwrap.dedent(body)}"
    )
    script.chmod(0o755)
    return script


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty build cache, nothing loaded yet; the fake compiler goes beside it."""
    monkeypatch.setenv("MAHRU_GYM_NATIVE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_loaded", None)
    return tmp_path


def test_native_broken_build_is_named_and_replaced_by_build_force(built, fresh_cache, monkeypatch):
    """A broken or truncated cached library: `load` names the file and `build --force` (not a
    raw ImportError, nor a crash); `build` leaves it, `python -m mahru_gym.native build --force`
    replaces it and the core loads. The "compiler" copies the real build (no compile)."""
    monkeypatch.setenv("FAKE_SO", str(built))
    monkeypatch.setenv("CXX", str(fake_cxx(fresh_cache, "shutil.copy(os.environ['FAKE_SO'], out)")))
    path = native.build_path()
    path.parent.mkdir(parents=True)
    # dlopen fails on the first ("file too short"); the second it maps, and would die of SIGBUS
    for broken in (b"\x7fELF", built.read_bytes()[:4096]):
        path.write_bytes(broken)
        with pytest.raises(native.NativeError, match=re.escape(str(path))) as err:
            native.load()
        assert "python -m mahru_gym.native build --force" in str(err.value)
    # cut short (the 4096 bytes): `build` compiles it again (it said "built" and kept it)
    assert native.build(verbose=False) == path and path.read_bytes() == built.read_bytes()
    # no library at all (empty, shorter than an ELF header, no magic): compiled again too (it
    # said "built" and kept it, and every load failed)
    for junk in (b"", b"\x7fELF", b"not a library" * 10):
        path.write_bytes(junk)
        assert native.build(verbose=False) == path and path.read_bytes() == built.read_bytes()
    path.write_bytes(b"\x7fELF")
    assert native_main(["build", "--force"]) == 0
    assert path.read_bytes() == built.read_bytes()
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary file left
    assert hasattr(native.load(), "IkCore")


def test_native_an_unwritable_cache_is_named_with_its_variable(fresh_cache, monkeypatch):
    """A file where the cache folder goes: `NativeError` naming the folder and
    MAHRU_GYM_NATIVE_DIR (a raw NotADirectoryError before)."""
    monkeypatch.setenv("CXX", str(fake_cxx(fresh_cache, "open(out, 'wb').write(b'x')")))
    blocker = fresh_cache / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("MAHRU_GYM_NATIVE_DIR", str(blocker))
    with pytest.raises(
        native.NativeError, match="cannot write the build cache .*MAHRU_GYM_NATIVE_DIR"
    ):
        native.build(verbose=False)


def test_native_concurrent_builds_each_publish_a_whole_file(fresh_cache, monkeypatch):
    """Two builds at once (a slow fake compiler, writing in two halves): each compiles to a
    temporary file of its own in the cache folder, both succeed, one whole file is left."""
    log = fresh_cache / "outputs.log"
    monkeypatch.setenv(
        "CXX",
        str(
            fake_cxx(
                fresh_cache,
                f"""
                with open(out, "wb") as f:
                    f.write(b"A" * 5000); f.flush(); time.sleep(0.5); f.write(b"B" * 5000)
                with open({str(log)!r}, "a") as f:
                    f.write(out + "\\n")
                """,
            )
        ),
    )
    with ThreadPoolExecutor(2) as pool:
        jobs = [pool.submit(native.build, verbose=False, force=True) for _ in range(2)]
        paths = [j.result() for j in jobs]  # re-raises a build's error
    path = native.build_path()
    assert paths == [path, path]
    assert path.read_bytes() == b"A" * 5000 + b"B" * 5000
    tmps = log.read_text().split()
    assert len(set(tmps)) == 2 and path.as_posix() not in tmps  # two own temporary files ...
    assert all(os.path.dirname(t) == str(path.parent) for t in tmps)  # ... beside the target
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # and none left over


def test_native_failed_compile_gives_its_output_and_leaves_nothing(fresh_cache, monkeypatch):
    """A compiler that fails half way: `NativeError` with the end of its output, and neither
    a library nor a temporary file in the cache."""
    body = """
    open(out, "wb").write(b"half a library")
    print("ik_core.cpp:42:1: error: boom", file=sys.stderr)
    sys.exit(1)
    """
    monkeypatch.setenv("CXX", str(fake_cxx(fresh_cache, body)))
    with pytest.raises(native.NativeError, match="compiling ik_core.cpp failed(.|\\n)*boom"):
        native.build(verbose=False)
    path = native.build_path()
    assert not path.exists() and list(path.parent.iterdir()) == []


def test_native_load_names_pybind11_as_needed_to_load(fresh_cache, monkeypatch):
    """Without pybind11 the cache key (a hash of the compile command, pybind11's include path
    in it) cannot be computed: `load` says that loading needs it too, and where it is."""
    monkeypatch.setitem(sys.modules, "pybind11", None)  # `import pybind11` raises ImportError
    with pytest.raises(native.NativeError, match="to build and to load(.|\\n)*dev extra"):
        native.load()


def _session_pair():
    """Two compiled sessions, the second with the Python physics and measurement (its
    `NativeSim` dropped after the first reset, which builds it; later resets keep the choice)."""
    from mahru_gym.sim.config import SimConfig
    from mahru_gym.sim.session import NativeSim, WalkSession

    sessions = [WalkSession(SimConfig(native_ik=1), torque_stats=False) for _ in range(2)]
    ref = reference_for_path("turn_left")
    for s in sessions:
        s.reset(ref)
    assert isinstance(sessions[0]._native_sim, NativeSim)
    sessions[1]._native_sim = None
    return sessions, ref


def _same_tick(a, b):
    for name in ("t", "sim_time", "pelvis_yaw", "pelvis_tilt"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("com", "com_vel", "foot_fz", "pelvis"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.zmp is None) == (b.zmp is None)
    if a.zmp is not None:
        np.testing.assert_array_equal(a.zmp, b.zmp)


@pytest.mark.parametrize("substep_sensors", [False, True])
def test_native_physics_and_measurement_equal_the_python_path_bit_for_bit(built, substep_sensors):
    """The compiled physics segments and measurement (`NativeSim`) step and measure the Python
    path's simulation bit for bit: a turning walk with random CoM offsets, an actuation latency
    and two pushes (the segments split at their windows), the second one a fall; every tick's
    measurement, the state, the sensors and the ending are equal."""
    sessions, ref = _session_pair()
    rng = np.random.default_rng(5)
    for s in sessions:
        s.substep_sensors = substep_sensors
        s.reset(ref, seed=3, qpos_noise=0.01)
        s.latency_s = 0.0035
        torso = s.model.body("torso").id
        s.push(torso, (0.0, 40.0, 0.0), 0.513, 0.1)
        s.push(torso, (400.0, 0.0, 0.0), 1.5, 0.2)
    ticks = 0
    while sessions[0].end is None:
        off = rng.normal(0.0, 0.01, 3)
        a, b = (s.step(off) for s in sessions)
        _same_tick(a, b)
        ticks += 1
    assert ticks > 70 and sessions[0].end == sessions[1].end
    assert sessions[0].end.reason.value == "fell"
    d0, d1 = (s.data for s in sessions)
    for name in ("qpos", "qvel", "act", "sensordata", "qacc_warmstart"):
        np.testing.assert_array_equal(getattr(d0, name), getattr(d1, name), err_msg=name)
    assert d0.time == d1.time


@pytest.mark.parametrize("substep_sensors", [False, True])
def test_native_physics_tick_in_one_call_equals_the_python_path_bit_for_bit(built, substep_sensors):
    """With no latency, no push handed to the session and no torque statistics a tick's
    physics is one compiled call (`NativeSim.tick`: the servo-target ramp, the physics and the
    measurement); pushes given mid-walk take the segment path while they are pending or
    acting, and the tick after them is one call again; both equal the Python path's simulation
    bit for bit, through a fall."""
    sessions, ref = _session_pair()
    rng = np.random.default_rng(6)
    for s in sessions:
        s.substep_sensors = substep_sensors
        s.reset(ref, seed=4, qpos_noise=0.01)
    nat = sessions[0]._native_sim
    calls = []
    real = nat.tick

    def counted(*args):
        calls.append(sessions[0].sim_time)
        return real(*args)

    nat.tick = counted
    torso = sessions[0].model.body("torso").id
    ticks = 0
    while sessions[0].end is None:
        if ticks in (20, 60):  # a push from inside the coming tick, then a fall
            force, dur = ((0.0, 40.0, 0.0), 0.1) if ticks == 20 else ((400.0, 0.0, 0.0), 0.2)
            for s in sessions:
                s.push(torso, force, s.sim_time + 0.0071, dur)
        off = rng.normal(0.0, 0.01, 3)
        a, b = (s.step(off) for s in sessions)
        _same_tick(a, b)
        ticks += 1
    assert sessions[0].end == sessions[1].end and sessions[0].end.reason.value == "fell"
    # one call for the 20 ticks before the first push and between the pushes, not during them
    assert 20 + 30 <= len(calls) < ticks - 10
    # (the ticks of 0.4 s to 0.5 s hold the first push, from 0.4071 s to 0.5071 s)
    assert not any(0.4 - 1e-9 < t < 0.5 + 1e-9 for t in calls)
    assert calls[0] == 0.0 and any(0.5 < t < 1.2 for t in calls)
    d0, d1 = (s.data for s in sessions)
    for name in ("qpos", "qvel", "act", "ctrl", "sensordata", "qacc_warmstart"):
        np.testing.assert_array_equal(getattr(d0, name), getattr(d1, name), err_msg=name)
    assert d0.time == d1.time


def test_native_session_with_torque_statistics_keeps_the_segment_path(built):
    """A compiled session with torque statistics (`WalkSession`'s default) never takes the
    one-call physics tick, which has none: its ticks read finite torque ratios, as the Python
    path's, bit for bit."""
    from mahru_gym.sim.config import SimConfig
    from mahru_gym.sim.session import WalkSession

    sessions = [WalkSession(SimConfig(native_ik=1)) for _ in range(2)]
    ref = reference_for_path("straight", steps=4)
    for s in sessions:
        s.reset(ref)
    sessions[1]._native_sim = None
    nat = sessions[0]._native_sim

    def refused(*args):
        raise AssertionError("NativeSim.tick called with torque statistics on")

    nat.tick = refused
    for _ in range(40):
        a, b = (s.step() for s in sessions)
        _same_tick(a, b)
        assert np.isfinite(a.torque_ratio) and a.torque_ratio == b.torque_ratio
        assert a.torque_demand_ratio == b.torque_demand_ratio


def test_native_measurement_names_divergence_as_the_python_path(built):
    """A servo command MuJoCo refuses (a target rate past its bound: it warns mjWARN_BADCTRL and
    zeroes the controls) ends both paths' episodes with the same reason and detail; a tick after
    a non-finite state too."""
    sessions, ref = _session_pair()
    for s in sessions:
        s.step()
    huge = np.full(34, 1e12)
    a, b = (s.step(ctrl_offset=huge) for s in sessions)
    _same_tick(a, b)
    assert sessions[0].end == sessions[1].end
    assert str(sessions[0].end) == "diverged: MuJoCo warning mjWARN_BADCTRL"
    ends = []
    for s in sessions:
        s.reset(ref)
        s.step()
        s.data.qvel[3] = np.nan  # a state gone non-finite (MuJoCo would warn on the next step)
        ends.append(str(s._check(s._measure(s.controller.compute(s._sample), 0.0, 0.0))))
    assert ends == ["diverged: non-finite state"] * 2


def test_native_physics_raises_mujocos_errors(built):
    """A MuJoCo error inside a compiled physics call (its arena overflows) is MuJoCo's own
    `FatalError` with MuJoCo's message, as on the Python path, not the process's exit; the
    compiled core refuses a model it was not built for."""
    import mujoco

    from mahru_gym.sim.measure import FootWrenchSensors
    from mahru_gym.sim.session import NativeSim

    boxes = "".join(
        f'<body pos="0 0 {0.1 + 0.25 * i}"><freejoint/><geom type="box" size=".1 .1 .1"/></body>'
        for i in range(8)
    )
    xml = f"""<mujoco><size memory="32K"/><worldbody><geom type="plane" size="5 5 .1"/>{boxes}
      <body name="foot"><freejoint/><geom type="box" size=".1 .1 .02" pos="1 1 .02"/>
      <site name="a"/><site name="b"/></body></worldbody>
      <sensor><force site="a"/><torque site="a"/></sensor></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    py_d, nat_d = mujoco.MjData(m), mujoco.MjData(m)
    with pytest.raises(mujoco.FatalError) as py_err:
        mujoco.mj_step(m, py_d, nstep=300)
    foot = m.body("foot").id
    sensors = FootWrenchSensors((0, 1), (0, 1), (0, 0), (3, 3), (foot, foot), (1.0, 1.0))
    sim = NativeSim(m, sensors, foot)
    with pytest.raises(mujoco.FatalError, match="mj_stackAlloc: out of memory") as nat_err:
        sim.advance(m, nat_d, 300, True, False)  # one segment, the sensor stage off
    assert str(nat_err.value).split(",")[0] == str(py_err.value).split(",")[0]
    assert nat_d.time == py_d.time  # the same step failed
    assert m.opt.disableflags == 0  # the sensor stage on again
    mujoco.mj_step(m, mujoco.MjData(m))  # MuJoCo's handlers are back: this one steps on
    tick_d = mujoco.MjData(m)  # the one-call tick fails the same way, before its measurement
    with pytest.raises(mujoco.FatalError, match="mj_stackAlloc: out of memory"):
        sim.tick(m, tick_d, np.zeros(m.nu), 300, False)
    assert tick_d.time == py_d.time and m.opt.disableflags == 0
    with pytest.raises(ValueError, match="one entry per actuator"):
        sim.tick(m, mujoco.MjData(m), np.zeros(m.nu + 1), 1, False)

    def raising(model, data):
        raise KeyError("from a control callback")

    mujoco.set_mjcb_control(raising)  # a Python callback's exception is raised as itself
    try:
        for step in (lambda d: mujoco.mj_step(m, d), lambda d: sim.advance(m, d, 1, True, False)):
            with pytest.raises(KeyError, match="from a control callback"):
                step(mujoco.MjData(m))
    finally:
        mujoco.set_mjcb_control(None)
    other = load_mujoco()
    with pytest.raises(ValueError, match="not the one this core was built for"):
        sim.measure(other, mujoco.MjData(other))


def test_native_physics_passes_mujocos_warnings_on(built, capfd, tmp_path, monkeypatch):
    """MuJoCo's warnings inside a compiled physics call reach MuJoCo's handler as on the Python
    path (printed and logged), not dropped."""
    import mujoco

    from mahru_gym.sim.measure import FootWrenchSensors
    from mahru_gym.sim.session import NativeSim

    monkeypatch.chdir(tmp_path)  # MuJoCo's default handler appends to ./MUJOCO_LOG.TXT
    m = mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody><body name="b"><joint name="j" type="slide"/><geom size=".1"/>
        <site name="a"/></body></worldbody><actuator><motor joint="j"/></actuator>
        <sensor><force site="a"/><torque site="a"/></sensor></mujoco>"""
    )
    b = m.body("b").id
    sim = NativeSim(m, FootWrenchSensors((0, 0), (0, 0), (0, 0), (3, 3), (b, b), (1, 1)), b)
    printed = []
    for step in (lambda d: mujoco.mj_step(m, d), lambda d: sim.advance(m, d, 1, True, False)):
        d = mujoco.MjData(m)
        d.ctrl[:] = 1e12  # MuJoCo warns (mjWARN_BADCTRL) and zeroes the controls
        step(d)
        assert d.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number == 1
        out = capfd.readouterr()
        printed.append((out.out + out.err).count("huge value in CTRL"))
    assert printed == [1, 1]
    assert (tmp_path / "MUJOCO_LOG.TXT").read_text().count("huge value in CTRL") == 2


@pytest.mark.parametrize("obs_version", [0, 1])
def test_native_observation_step_equals_the_step_by_step_one_bit_for_bit(built, obs_version):
    """The env's observation step in one compiled call (`_observe_native`: the sensor read, the
    noise and IMU tilt bias, the stance sole, the estimator and the feet's slip) gives
    `_observe_python`'s numbers bit for bit, the noise drawn the same: a pushed, turning, noisy
    walk with a tilted IMU and random residual actions, through falls and resets, both supports
    and loaded and unloaded feet. (The noisy sensors reach only the float32 observation: the
    float64 order of the noise's sums is the Python one by reading, not by this test.) A
    loaded foot's NaN velocity gives a NaN slip on both paths."""
    env = _noisy_pushed_env(native_ik=True, obs_version=obs_version, push_impulse_max_ns=25.0)
    u = env.unwrapped
    rng = np.random.default_rng(4)
    env.reset(seed=9)
    supports, loads, ends = set(), set(), 0
    for _ in range(400):
        state = u.np_random.bit_generator.state
        obs_n, aux_n = u._observe_native()
        u.np_random.bit_generator.state = state
        obs_p, aux_p = u._observe_python()
        assert obs_n.tobytes() == obs_p.tobytes()
        assert aux_n.keys() == aux_p.keys()
        for k in ("com_error", "com_vel_error"):
            assert aux_n[k].tobytes() == aux_p[k].tobytes(), k
        for k in ("zmp_margin", "slip", "phase"):
            assert aux_n[k] == aux_p[k], k
        supports.add(int(u._tick.reference.support))
        loads.add(tuple(bool(f > 50.0) for f in u._tick.foot_fz))
        _, _, term, trunc, _ = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        if term or trunc:
            ends += 1
            env.reset()
    assert supports == {0, 1, 2} and {(True, True), (True, False), (False, True)} <= loads
    assert ends > 0
    while not any(f > 50.0 for f in u._tick.foot_fz):
        env.step(np.zeros(env.action_space.shape))
    foot = u.foot_bodies[0 if u._tick.foot_fz[0] > 50.0 else 1]
    u.session.data.cvel[foot, 3] = np.nan  # mj_objectVelocity reads it
    state = u.np_random.bit_generator.state
    slip_n = u._observe_native()[1]["slip"]
    u.np_random.bit_generator.state = state
    assert np.isnan(slip_n) and np.isnan(u._observe_python()[1]["slip"])


def test_native_cli_path_refuses_force(capsys):
    """`path --force` was accepted and ignored (it compiles nothing): a usage error naming it."""
    with pytest.raises(SystemExit) as e:
        native_main(["path", "--force"])
    assert e.value.code == 2
    assert "--force applies to build only" in capsys.readouterr().err
    assert native_main(["path"]) == 0


def test_the_one_call_compute_at_takes_the_offsets_as_compute_does(built):
    """`compute_at(reference, t, rate, *offsets)` takes `compute`'s optional offsets on both
    paths: the compiled one-call branch (inside a phase) needed all five."""
    py, nat = controllers()
    ref = reference_for_path("straight", steps=4)
    t = ref.generator.t_start + 0.3
    assert ref.phase_at(t) is not None  # (the branch under test)
    for offsets in ((), (np.array([0.01, 0.0, 0.0]),)):
        want = py.compute_at(ref, t, 1.0, *offsets)
        got = nat.compute_at(ref, t, 1.0, *offsets)
        np.testing.assert_allclose(got.ctrl, want.ctrl, rtol=0, atol=1e-10)


def test_the_build_is_keyed_by_the_pybind11_and_numpy_it_compiles_against(monkeypatch):
    """Their headers and ABI are in the binary; the include path alone stays the same across
    versions."""
    import numpy
    import pybind11

    path = native.build_path()
    monkeypatch.setattr(pybind11, "__version__", "2.10.0")
    assert native.build_path() != path
    monkeypatch.undo()
    monkeypatch.setattr(numpy, "__version__", "1.26.4")
    assert native.build_path() != path
