"""`benchmarks/push_failure.py`: its angles and one fall and one survival, on the simulator."""

import math

import gymnasium as gym
import numpy as np

from mahru_gym.evaluation import Protocol, make_controller, push_env_kwargs
from tests.conftest import load_benchmark


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def test_zyx_angles_invert_the_composition():
    pf = load_benchmark("push_failure")
    yaw, pitch, roll = 0.7, -0.3, 0.2
    r = _rot(2, yaw) @ _rot(1, pitch) @ _rot(0, roll)
    np.testing.assert_allclose(pf.zyx_angles(r.ravel()), (yaw, pitch, roll), atol=1e-12)
    # leaning forward (the body's x axis pointing down) is a positive pitch
    x_axis = _rot(1, 0.4) @ np.array([1.0, 0.0, 0.0])
    assert x_axis[2] < 0 and pf.zyx_angles(_rot(1, 0.4).ravel())[1] > 0


def test_a_hard_push_falls_after_it_and_a_light_one_survives():
    pf = load_benchmark("push_failure")
    p = Protocol(push_warmup_s=1.5, push_settle_s=2.0, workers=1)
    env = gym.make("MahruWalk-v0", **push_env_kwargs({}, p))
    zero = make_controller("zero", env)
    hard = pf.failure_row(env, zero, 40.0, "forward", 0.25, p)
    assert not hard["survived"] and "pelvis" in hard["reason"]
    assert 0.0 < hard["t_fall_s"] <= 2.1  # within the settle time after the push began
    assert max(abs(hard["roll_rad"]), abs(hard["pitch_rad"])) > 0.5  # tipped over
    assert pf.failure_row(env, zero, 2.0, "forward", 0.25, p) == {
        "impulse_ns": 2.0,
        "survived": True,
    }
