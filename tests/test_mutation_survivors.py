"""Properties a mutation audit found unguarded: each test here failed on a deliberate bug that
every other test let through (named in its docstring)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mahru_gym.envs.scenarios as scenarios
from mahru_gym.control.feedforward import left_load_fraction
from mahru_gym.envs.config import EnvConfig
from mahru_gym.envs.observations import _into
from mahru_gym.envs.rewards import RewardInputs, reward_terms


def test_the_load_split_follows_the_zmp_between_staggered_feet():
    """The left foot's share is the ZMP's projection on the line from the right sole to the
    left one. Mutation caught: `(zmp.x - rx)` -> `(zmp.x - lx)` (the feet side by side at the
    same x, as the other tests put them, hide it)."""
    left, right = np.array([0.2, 0.09]), np.array([0.0, -0.09])
    for zmp, share in (((0.1, 0.0), 0.5), ((0.2, 0.09), 1.0), ((0.15, 0.045), 0.75),
                       ((0.0, -0.09), 0.0), ((0.5, 0.5), 1.0), ((-0.3, -0.3), 0.0)):  # fmt: skip
        assert left_load_fraction(np.array(zmp), left, right, 0) == pytest.approx(share, abs=1e-12)
    assert left_load_fraction(np.array((0.1, 0.0)), left, right, 1) == 1.0  # single supports
    assert left_load_fraction(np.array((0.1, 0.0)), left, right, 2) == 0.0


def test_each_reward_term_has_its_documented_sign_and_scale():
    """Every term from its inputs, with the config's weights. Mutation caught: `foot_slip`'s
    sign flipped (the sum-of-terms test cannot see a term's own value)."""
    c = EnvConfig()
    a, prev = np.array([0.5, -0.5, 0.0, 0.0, 0.0, 0.0]), np.zeros(6)
    r = RewardInputs(np.array([0.01, 0.0]), np.array([0.0, 0.1]), 0.3, 0.02, 0.5, a, prev, True)
    t = reward_terms(r, c)
    assert t["alive"] == c.w_alive
    assert t["com_tracking"] == pytest.approx(c.w_com * math.exp(-(0.01**2) / c.com_sigma_m**2))
    assert t["velocity_tracking"] == pytest.approx(
        c.w_velocity * math.exp(-(0.1**2) / c.velocity_sigma**2)
    )
    assert t["upright"] == pytest.approx(c.w_upright * math.cos(0.3))
    assert t["zmp_margin"] == pytest.approx(c.w_zmp * min(0.02 / c.zmp_margin_m, 1.0))
    assert t["foot_slip"] == pytest.approx(-c.w_slip * 0.5) and t["foot_slip"] < 0.0
    assert t["action"] == pytest.approx(-c.w_action * 0.5 / 6) and t["action"] < 0.0
    assert t["action_rate"] == pytest.approx(-c.w_action_rate * 0.5 / 6)
    assert t["fall"] == -c.w_fall
    calm = reward_terms(
        RewardInputs(np.zeros(2), np.zeros(2), 0.0, None, 0.0, prev, prev, False), c
    )
    assert calm["fall"] == 0.0 and calm["zmp_margin"] == -c.w_zmp  # no loaded foot: the worst


@pytest.mark.parametrize("threshold", [0.0, 7.3, 23.3, 59.9, 60.0])
def test_the_bisection_returns_an_impulse_survived_within_the_tolerance(monkeypatch, threshold):
    """`max_impulse` against a stand-in trial that survives exactly up to `threshold`: the
    result is survived and within one tolerance of the threshold; all survived gives `hi_ns`,
    none gives 0. Mutation caught: `return lo` -> `return hi` (an impulse not survived)."""
    calls = []

    def trial(env, policy, impulse, direction, phase, **kw):
        calls.append(impulse)
        return impulse <= threshold

    monkeypatch.setattr(scenarios, "push_trial", trial)
    got = scenarios.max_impulse(None, None, 0.0, 0.0, hi_ns=60.0, tol_ns=0.5)
    if threshold >= 60.0:
        assert got == 60.0 and calls == [60.0]
    else:
        assert got <= threshold < got + 0.5
    assert got == 0.0 or trial(None, None, got, 0, 0)


def test_the_curriculum_stops_at_its_last_level():
    """Successes keep raising the level up to the last one and no further. Mutation caught:
    `level < last` -> `level <= last` (a level past the list)."""
    from training.callbacks import Curriculum
    from training.config import train_config_from_mapping

    levels = [{"push_impulse_max_ns": float(5 * (k + 1))} for k in range(3)]
    cfg = train_config_from_mapping(
        {
            "env_id": "MahruWalkRobust-v1",
            "curriculum": levels,
            "curriculum_window": 2,
            "curriculum_success": 1.0,
        }  # fmt: skip
    )
    cur = Curriculum(cfg)
    raised = [cur.record(True) for _ in range(10)]
    assert cur.level == 2 and sum(raised) == 2
    assert cur.env_changes()["push_impulse_max_ns"] == 15.0


def test_a_world_vector_in_a_turned_sole_frame():
    """`_into(c, s, x, y)` is the world-plane vector in the frame of yaw (c, s) = (cos, sin):
    a vector written in that frame and turned into the world comes back. Mutation caught: its
    y row's sign (straight walks, at yaw 0, hide it)."""
    yaw = 0.7
    c, s = math.cos(yaw), math.sin(yaw)
    local = (0.1, 0.03)
    world = (c * local[0] - s * local[1], s * local[0] + c * local[1])
    assert _into(c, s, *world) == pytest.approx(local, abs=1e-15)
