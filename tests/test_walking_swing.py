"""Swing-foot trajectories: clearance, landing conditions, derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from mahru_gym.walking.swing import min_jerk, swing_trajectory

START = np.array([0.0, -0.09, 0.0, 0.0])
END = np.array([0.4, -0.05, 0.02, 0.3])


@pytest.mark.parametrize("delay", [0.0, 0.1, 0.25])
def test_swing_lifts_to_the_apex_and_lands_with_zero_velocity_and_acceleration(delay):
    s = np.linspace(0, 1, 2001)
    pos, vel, acc = swing_trajectory(START, END, s, 0.8, 0.05, delay)
    np.testing.assert_allclose(pos[0], START, atol=1e-15)
    np.testing.assert_allclose(pos[-1], END, atol=1e-15)
    for k in (0, -1):
        assert np.abs(vel[k]).max() < 1e-12 and np.abs(acc[k]).max() < 1e-9
    line = START[2] + (END[2] - START[2]) * min_jerk(np.array([0.5]))[0][0]
    assert pos[1000, 2] == pytest.approx(line + 0.05, abs=1e-12)
    assert np.all(pos[1:-1, 2] > np.minimum(START[2], END[2]))  # never below the ground line


def test_horizontal_motion_waits_for_lift_off():
    s = np.linspace(0, 0.1, 50)
    pos, vel, _ = swing_trajectory(START, END, s, 0.8, 0.05, 0.1)
    assert np.abs(pos[:, [0, 1, 3]] - START[[0, 1, 3]]).max() == 0.0
    assert pos[-1, 2] > 0.0


def test_velocity_and_acceleration_match_finite_differences():
    dur, h = 0.8, 1e-6
    s = np.linspace(0.02, 0.98, 97)
    pos, vel, acc = swing_trajectory(START, END, s, dur, 0.06, 0.1)
    p1, v1, _ = swing_trajectory(START, END, s + h / dur, dur, 0.06, 0.1)
    p0, v0, _ = swing_trajectory(START, END, s - h / dur, dur, 0.06, 0.1)
    np.testing.assert_allclose((p1 - p0) / (2 * h), vel, atol=1e-6)
    np.testing.assert_allclose((v1 - v0) / (2 * h), acc, atol=1e-4)


def test_yaw_takes_the_short_way_round():
    a, b = START.copy(), END.copy()
    a[3], b[3] = 3.0, -3.0  # 0.28 rad apart across +-pi
    pos, _, _ = swing_trajectory(a, b, np.array([1.0]), 0.8, 0.05, 0.1)
    assert pos[0, 3] == pytest.approx(3.0 + (2 * np.pi - 6.0))
