"""docs/METHOD.md §4.1 and P7 (§10): the periodic step module (paper eq 8, corrected)."""

from __future__ import annotations

import numpy as np
import pytest

from mahru_gym.walking import lipm
from mahru_gym.walking.periodic import periodic_seed

W = lipm.omega_of(0.65)
DTS = np.array([0.2, 0.8, 0.2, 0.8])


def sagittal(step=0.2, slope=0.0):
    """P_2..P_6 of a straight walk: SSP 4 on the foot at `step`, SSP 6 at 2*step."""
    d = slope * 0.8 / 2
    return np.array([[d], [step - d], [step + d], [2 * step - d], [2 * step + d]])


def lateral(width=0.18):
    y = width / 2
    return np.array([[y], [-y], [-y], [y], [y]])


def test_one_stride_returns_to_its_start_state():
    for wps in (sagittal(), lateral(), sagittal(slope=0.25)):
        seed = periodic_seed(W, DTS, wps)
        x = seed.x2
        for k in range(4):
            x = lipm.propagate(W, DTS[k], x, seed.beta[k])
        assert np.abs(x - seed.x2).max() < 1e-12  # P7 asks < 1e-10; refined seed: ~1e-13


def test_closed_form_equals_the_full_6x6_system_of_eq_8():
    """Build D and E literally (E1 corrected) and solve them densely."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        dts = rng.uniform(0.1, 1.2, 4)
        p = np.cumsum(rng.uniform(-0.2, 0.3, 5))
        seed = periodic_seed(W, dts, p[:, None])
        a = lambda t: lipm.transition_a(W, t)  # noqa: E731
        b = lambda t: lipm.transition_b(W, t)  # noqa: E731
        dt3, dt4, dt5, dt6 = dts
        a4, a6 = (p[2] - p[1]) / dt4, (p[4] - p[3]) / dt6
        f3 = lambda t: np.array([t**3, t**2])  # noqa: E731
        g3 = lambda t: np.array([3 * t**2, 2 * t])  # noqa: E731
        d = np.zeros((6, 6))
        d[0:2, 0:2] = a(dts.sum()) - np.eye(2)
        d[0:2, 2:4] = a(dt4 + dt5 + dt6) @ b(dt3)[:, 1:3]
        d[0:2, 4:6] = a(dt6) @ b(dt5)[:, 1:3]
        d[2, 2:4], d[3, 4:6], d[4, 2:4], d[5, 4:6] = f3(dt3), f3(dt5), g3(dt3), g3(dt5)
        gamma = (
            a(dt4 + dt5 + dt6) @ b(dt3)[:, 3] * a6
            + a(dt5 + dt6) @ b(dt4)[:, 3] * a4
            + a(dt6) @ b(dt5)[:, 3] * a4
            + b(dt6)[:, 3] * a6
        )
        e = np.concatenate(
            [-gamma, [p[1] - p[0] - a6 * dt3, p[3] - p[2] - a4 * dt5, a4 - a6, a6 - a4]]
        )
        z = np.linalg.solve(d, e)
        np.testing.assert_allclose(seed.x2[:, 0], z[:2], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(seed.beta[0, 1:3, 0], z[2:4], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(seed.beta[2, 1:3, 0], z[4:6], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    ("wps", "c_minus_p", "cdot"),
    [
        (sagittal(), -0.0671, 0.2852),
        (lateral(), 0.0634, -0.2253),
        (sagittal(slope=0.25), 0.0168, 0.1787),
    ],
)
def test_reference_values_of_spec_12_2(wps, c_minus_p, cdot):
    """docs/METHOD.md §12.2 (lateral: stance on the right foot here, so both signs mirror the
    table's)."""
    seed = periodic_seed(W, DTS, wps)
    assert seed.x3[0, 0] / W == pytest.approx(c_minus_p, abs=5e-4)
    assert seed.x3[1, 0] == pytest.approx(cdot, abs=5e-4)
    assert seed.zmp_vel_t3[0] == pytest.approx((wps[2, 0] - wps[1, 0]) / 0.8)
