"""LIPM capture-point bounds (walking.capture) against geometry and integrated LIPM dynamics."""

import math

import numpy as np
import pytest

from mahru_gym.walking.capture import (
    capture_point,
    impulse_of_shift,
    one_step_polygon,
    one_step_shift,
    ray_exit_distance,
)
from mahru_gym.walking.footsteps import sole_corner_points
from mahru_gym.walking.support import convex_hull
from tests.conftest import load_benchmark

SQUARE = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])


def test_ray_exit_distance_square():
    assert ray_exit_distance([0, 0], SQUARE, [1, 0]) == pytest.approx(0.5)
    assert ray_exit_distance([0, 0], SQUARE, [1, 1]) == pytest.approx(0.5 * math.sqrt(2))
    assert ray_exit_distance([0.2, -0.1], SQUARE, [0, -3]) == pytest.approx(0.4)
    # outside on the ray's side: negative, so `shift <= distance` is never met
    assert ray_exit_distance([0.7, 0], SQUARE, [1, 0]) == pytest.approx(-0.2)


def test_ray_exit_distance_is_minus_infinity_where_the_rays_line_misses_the_polygon():
    """Beside the polygon, the ray passing it: no shift along it lands inside (it read a
    meaningless positive distance: 44.7 N s "ankle" bounds backward in push_bound.py)."""
    assert ray_exit_distance([0.7, 0.7], SQUARE, [-1, 0]) == -math.inf
    assert ray_exit_distance([0.0, 0.7], SQUARE, [1, 0]) == -math.inf
    assert ray_exit_distance([-0.7, 0.0], SQUARE, [1, 0]) == pytest.approx(1.2)  # passes through


def test_the_one_step_polygon_is_the_lipm_capture_set_and_holds_the_on_ray_estimate():
    """A sole ahead of a capture point, the next double support ahead and to the side: the ray's
    exit from `(1 - a) P + a P'` is where a constant ZMP in P still brings the capture point into
    P' at the touchdown (integrated LIPM, a grid of ZMPs over P), just above it none does, and it
    is at least the estimate with the ZMP held on the ray, here well above it (the ZMP at a corner
    off the ray steers the capture point toward the new support's far corner)."""
    omega, tau = 3.885, 0.3
    sole = np.array(sole_corner_points(0.0, 0.06, 0.0, 0.22, 0.12))
    new = convex_hull(np.vstack([sole, np.array(sole_corner_points(0.25, -0.12, 0.0, 0.22, 0.12))]))
    xi0, u = np.array([0.02, 0.03]), np.array([1.0, 0.0])
    s_max = ray_exit_distance(xi0, one_step_polygon(sole, new, omega, tau), u)
    on_ray = one_step_shift(
        ray_exit_distance(xi0, sole, u), ray_exit_distance(xi0, new, u), omega, tau
    )
    assert s_max > on_ray + 0.02
    g = np.linspace(0.0, 1.0, 41)
    lo, hi = sole.min(axis=0), sole.max(axis=0)
    zmps = np.array(
        [[lo[0] + a * (hi[0] - lo[0]), lo[1] + b * (hi[1] - lo[1])] for a in g for b in g]
    )
    grow = math.exp(omega * tau)

    def captured(shift: float, tol: float) -> bool:  # some ZMP lands xi(tau) in P' (to tol)
        xi_tau = grow * (xi0 + shift * u) - (grow - 1.0) * zmps  # the LIPM's closed form
        return any(_inside(x, new, tol) for x in xi_tau)

    assert captured(0.999 * s_max, 5e-3)
    assert not captured(1.02 * s_max, 0.0)


def _inside(x, polygon, tol: float) -> bool:
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return bool(np.all(np.einsum("ij,ij->i", normals, np.asarray(x) - polygon) <= tol))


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
    ordered and positive, at least the estimates with the ZMP held on the push's ray, and a push
    10 % above the foothold bound topples the nominal gait."""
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
        assert r["step on ray"] <= r["step"] and r["foothold on ray"] <= r["foothold"]
        ang = mod.DIRECTIONS[name]
        assert not push_trial(env, zero, 1.1 * r["foothold"], ang, 0.0, warmup_s=4.0)
    fast = b["forward"]  # 0.78 s before touchdown: the faster pattern catches more
    assert fast["timing"] > fast["step"] + 1.0 and fast["both"] > fast["foothold"] + 1.0
    slow = mod.bounds_at_phase(0.0, protocol, timing_scale=0.0)  # no timing residual
    for name in ("forward", "left"):
        assert slow[name]["timing"] == pytest.approx(slow[name]["step"])
        assert slow[name]["both"] == pytest.approx(slow[name]["foothold"])
