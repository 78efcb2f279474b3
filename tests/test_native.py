"""The compiled IK + feed-forward (`mahru_gym.native`): the Python path's results to rounding.

The first test in a fresh cache builds the core (about 2 minutes; `cmeel-eigen` and `pybind11`
come with the dev extra). Set `MAHRU_GYM_SKIP_NATIVE=1` to skip these tests where no C++
compiler is available.
"""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

import mahru_gym  # noqa: F401  (registers the envs)
from mahru_gym import native
from mahru_gym.control.ik import IkConfig
from mahru_gym.control.walker import NativeIk, WalkingController
from mahru_gym.errors import ConfigError
from mahru_gym.robot import load_mujoco, load_pinocchio, mj_qpos_to_pin, robot_spec
from mahru_gym.walking.build import reference_for_path

pytestmark = pytest.mark.skipif(
    os.environ.get("MAHRU_GYM_SKIP_NATIVE") == "1", reason="MAHRU_GYM_SKIP_NATIVE=1"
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
