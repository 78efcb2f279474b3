"""The Kajita (2003) preview-control baseline."""

from __future__ import annotations

import numpy as np

from mahru_gym.walking.preview import preview_gains, run_preview, waypoint_reference
from tests.conftest import straight_generator


def test_preview_gains_have_the_textbook_shape():
    g = preview_gains(0.65, 0.005)
    assert g.n_preview == 320
    assert g.gi > 0 and np.all(g.gx > 0)
    assert g.gd[0] == -g.gi and np.all(g.gd < 0)
    assert abs(g.gd[-1]) < 0.01 * abs(g.gd).max()  # preview gains decay over 1.6 s
    # steady state: a constant reference with the CoM on it needs no jerk
    assert abs(g.gd.sum() + g.gx[0]) / g.gx[0] < 0.01


def test_preview_servo_tracks_the_waypoint_reference_and_obeys_the_cart_table():
    gen = straight_generator(steps=6)
    tb, wp = gen.waypoint_table()
    gains = preview_gains(0.65, 0.005)
    out = run_preview(
        gains, lambda k, t: waypoint_reference(t, tb, wp), tb[-1] + 1.0, wp[0], t_start=-1.6
    )
    ref = waypoint_reference(out["t"], tb, wp)
    err = out["zmp"] - ref
    assert np.sqrt((err**2).mean()) < 0.01
    np.testing.assert_allclose(out["zmp"], out["com"] - 0.65 / 9.81 * out["com_acc"], atol=1e-12)
    np.testing.assert_allclose(out["com"][-1], wp[-1], atol=2e-3)
