"""LIPM capture-point bounds (walking.capture) against geometry and integrated LIPM dynamics."""

import math

import numpy as np
import pytest

from mahru_gym.walking.capture import (
    capture_point,
    impulse_of_shift,
    one_step_shift,
    ray_exit_distance,
)
from mahru_gym.walking.footsteps import sole_corner_points
from tests.conftest import load_benchmark

SQUARE = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])


def test_ray_exit_distance_square():
    assert ray_exit_distance([0, 0], SQUARE, [1, 0]) == pytest.approx(0.5)
    assert ray_exit_distance([0, 0], SQUARE, [1, 1]) == pytest.approx(0.5 * math.sqrt(2))
    assert ray_exit_distance([0.2, -0.1], SQUARE, [0, -3]) == pytest.approx(0.4)
    # outside on the ray's side: negative, so `shift <= distance` is never met
    assert ray_exit_distance([0.7, 0], SQUARE, [1, 0]) == pytest.approx(-0.2)


def test_ray_exit_distance_rotated_sole():
    yaw, hl = 0.3, 0.11
    sole = np.array(sole_corner_points(1.0, 2.0, yaw, 2 * hl, 0.12))
    u = [math.cos(yaw), math.sin(yaw)]  # along the sole: half its length from the centre
    assert ray_exit_distance([1.0, 2.0], sole, u) == pytest.approx(hl, abs=1e-12)


def test_ray_exit_distance_bad_input():
    with pytest.raises(ValueError, match="direction"):
        ray_exit_distance([0, 0], SQUARE, [0, 0])
    with pytest.raises(ValueError, match="polygon"):
        ray_exit_distance([0, 0], SQUARE[:2], [1, 0])


def _lipm_final_offset(s0: float, d0: float, d1: float, omega: float, tau: float) -> float:
    """Integrate the 1-D LIPM (x'' = omega^2 (x - p)) from x = 0 with the capture point at s0:
    the ZMP at the best admissible point (the capture point itself when inside the support,
    else the support edge d0, and d1 after tau); returns the capture point after 3 s."""
    dt = 1e-4
    x, v = 0.0, s0 * omega
    for k in range(int(3.0 / dt)):
        xi = x + v / omega
        edge = d0 if k * dt < tau else d1
        p = min(xi, edge)
        a = omega**2 * (x - p)
        v += a * dt
        x += v * dt
    return x + v / omega


def test_one_step_shift_is_the_lipm_capture_limit():
    omega, d0, d1, tau = math.sqrt(9.81 / 0.65), 0.06, 0.25, 0.3
    s_max = one_step_shift(d0, d1, omega, tau)
    assert d0 < s_max < d1
    inside = _lipm_final_offset(0.97 * s_max, d0, d1, omega, tau)
    outside = _lipm_final_offset(1.03 * s_max, d0, d1, omega, tau)
    assert inside <= d1 + 1e-6  # captured by the new support
    assert outside > 2.0  # diverged


def test_one_step_shift_limits():
    omega = 3.9
    assert one_step_shift(0.05, 0.2, omega, 0.0) == pytest.approx(0.2)
    assert one_step_shift(0.05, 0.2, omega, 50.0) == pytest.approx(0.05)
    assert one_step_shift(0.05, 0.01, omega, 0.1) == pytest.approx(0.05)  # no gain
    with pytest.raises(ValueError, match="tau_s"):
        one_step_shift(0.05, 0.2, omega, -0.1)


def test_capture_point_and_impulse():
    omega = 4.0
    xi = capture_point(np.array([0.1, 0.0, 0.65]), np.array([0.4, -0.2, 0.0]), omega)
    np.testing.assert_allclose(xi, [0.2, -0.05])
    # an impulse J changes the CoM velocity by J / m, the capture point by J / (m omega)
    assert impulse_of_shift(0.05, 50.0, omega) == pytest.approx(10.0)


def test_push_bound_is_necessary_for_the_nominal_gait():
    """At the weakest forward and stance-side phase (right after lift-off), the LIPM bounds are
    ordered and positive, and a push 10 % above the foothold bound topples the nominal gait (the
    bound is a necessary condition: an under-estimate would let the robot survive it)."""
    import gymnasium as gym

    from mahru_gym.envs.scenarios import push_trial
    from mahru_gym.evaluation import load_protocol
    from mahru_gym.policies import ZeroResidual

    mod = load_benchmark("push_bound")
    protocol = load_protocol(mod.ROOT / "configs" / "eval" / "default.yaml")
    b = mod.bounds_at_phase(0.0, protocol)
    assert b["support"] == "LEFT" and 0.5 < b["tau_s"] <= 0.8
    env = gym.make("MahruWalk-v0", command=tuple(protocol.command), episode_s=10.0)
    zero = ZeroResidual(env)
    for name in ("forward", "left"):
        r = b[name]
        assert 5.0 < r["ankle"] <= r["step"] <= r["foothold"] <= r["both"] < 40.0
        assert r["step"] <= r["timing"] <= r["both"]  # a sooner touchdown only adds
        ang = mod.DIRECTIONS[name]
        assert not push_trial(env, zero, 1.1 * r["foothold"], ang, 0.0, warmup_s=4.0)
    fast = b["forward"]  # 0.78 s before touchdown: the faster pattern catches more
    assert fast["timing"] > fast["step"] + 1.0 and fast["both"] > fast["foothold"] + 1.0
    slow = mod.bounds_at_phase(0.0, protocol, timing_scale=0.0)  # no timing residual
    for name in ("forward", "left"):
        assert slow[name]["timing"] == pytest.approx(slow[name]["step"])
        assert slow[name]["both"] == pytest.approx(slow[name]["foothold"])
