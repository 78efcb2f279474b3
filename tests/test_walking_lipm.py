"""docs/METHOD.md §10, P1-P4: transition matrices, cost matrix, LIPM residual, ODE check."""

from __future__ import annotations

import numpy as np
from scipy.integrate import quad, solve_ivp

from mahru_gym.walking import lipm

W = lipm.omega_of(0.65)
RNG = np.random.default_rng(0)


def test_transition_a_is_a_semigroup():
    for ta, tb in RNG.uniform(0.05, 2.0, size=(20, 2)):
        lhs = lipm.transition_a(W, ta) @ lipm.transition_a(W, tb)
        np.testing.assert_allclose(lhs, lipm.transition_a(W, ta + tb), rtol=1e-12)


def test_state_transition_matches_closed_form_phase_end():
    for _ in range(20):
        dt = RNG.uniform(0.05, 2.0)
        b = RNG.normal(size=(5, 2)) * [[1.0], [1.0], [1.0], [0.5], [0.2]]
        c0, v0 = RNG.normal(size=2) * 0.1, RNG.normal(size=2) * 0.3
        cc = lipm.com_coefficients(W, b, c0, v0)
        c, cd, *_, p, _ = lipm.evaluate_phase(W, b, cc, dt)
        x0 = np.stack([W * (c0 - b[4]), v0])
        x1 = lipm.propagate(W, dt, x0, b[:4])
        np.testing.assert_allclose(
            x1, np.stack([W * (c - p), cd]), rtol=1e-12, atol=1e-12 * np.abs(x1).max()
        )


def test_cost_matrix_matches_quadrature_and_is_spd():
    for t in (0.2, 0.8, 1.0, 2.0):
        q = lipm.cost_q(t)

        def g(tau, i):
            return np.array([4 * tau**3, 3 * tau**2, 2 * tau, 1.0])[i]

        num = np.array(
            [
                [
                    quad(lambda s, i=i, j=j, g=g: g(s, i) * g(s, j), 0, t, epsabs=0, epsrel=1e-12)[
                        0
                    ]
                    for j in range(4)
                ]
                for i in range(4)
            ]
        )
        np.testing.assert_allclose(q, num, rtol=1e-7)
        np.testing.assert_allclose(q, q.T)
        assert np.all(np.linalg.eigvalsh(q) > 0)
        np.testing.assert_allclose(np.linalg.det(q), t**16 / 10500, rtol=1e-6)


def test_lipm_residual_on_every_phase_is_below_1e12(nominal_gen):
    worst = 0.0
    for p in nominal_gen.phases:
        c, _, cdd, _, zmp, _ = p.evaluate(np.linspace(0, p.duration, 400))
        worst = max(worst, np.abs(zmp - (c - cdd / p.omega**2)).max())
    assert worst < 1e-12


def test_the_com_jerk_is_omega_squared_times_the_velocity_gap_on_both_paths(nominal_gen):
    """The LIPM differentiated once: the CoM's jerk is omega^2 (c' - p'), for the array path
    (`evaluate_phase`) and the float path of one sample per tick (`evaluate_phase_at`)."""
    worst = 0.0
    for p in nominal_gen.phases:
        w2 = p.omega**2
        _, cd, _, jerk, _, pd = p.evaluate(np.linspace(0, p.duration, 50))
        worst = max(worst, np.abs(jerk - w2 * (cd - pd)).max())
        b, k = p.zmp_coeffs.tolist(), p.com_coeffs.tolist()
        for tau in (0.0, 0.37 * p.duration, p.duration):
            _, cd1, _, jerk1, _, pd1 = lipm.evaluate_phase_at(p.omega, b, k, tau)
            worst = max(worst, np.abs(jerk1 - w2 * (cd1 - pd1)).max())
    assert worst < 1e-9


def test_closed_form_agrees_with_ode_integration(nominal_gen):
    worst = 0.0
    for p in nominal_gen.phases[::3]:
        for a in range(2):
            b = p.zmp_coeffs[:, a]

            def rhs(t, y, b=b, w2=p.omega**2):
                return [y[1], w2 * (y[0] - np.polyval(b, t))]

            sol = solve_ivp(
                rhs,
                (0, p.duration),
                [p.com_start[a], p.com_vel_start[a]],
                method="DOP853",
                rtol=1e-13,
                atol=1e-14,
            )
            c, cd, *_ = p.evaluate(p.duration)
            worst = max(worst, abs(sol.y[0, -1] - c[a]), abs(sol.y[1, -1] - cd[a]))
    assert worst < 1e-9
