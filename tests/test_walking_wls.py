"""docs/METHOD.md §10, P8 and P18: the steady QP(4) block, checked against an independent raw build.

The raw system here follows the paper's eqs 10-16 literally (raw coefficients, gamma/kappa rows,
eq 15/16 with W^-1); the library uses the normalised, (u, s)-scaled KKT of docs/METHOD.md §3.1.
"""

from __future__ import annotations

import numpy as np

from mahru_gym.walking import lipm, wls
from tests.conftest import straight_generator

W = lipm.omega_of(0.65)


def raw_system(dts, wts, wps, x_s, v_s, x_f, v_f):
    """Paper eqs 10-13 in raw coefficients: (Phi, xi, W, U) for one axis."""
    m = len(dts)
    phi = np.zeros((2 * m + 3, 4 * m))
    xi = np.zeros(2 * m + 3)
    for k in range(m):
        a_rest = lipm.transition_a(W, sum(dts[k + 1 :]))
        phi[0:2, 4 * k : 4 * k + 4] = a_rest @ lipm.transition_b(W, dts[k])
        phi[2 + k, 4 * k : 4 * k + 4] = lipm.row_f(dts[k])
        xi[2 + k] = wps[k + 1] - wps[k]
    xi[0:2] = x_f - lipm.transition_a(W, sum(dts)) @ x_s
    phi[2 + m, 0:4] = lipm.ROW_H
    xi[2 + m] = v_s
    for k in range(m - 1):
        phi[3 + m + k, 4 * k : 4 * k + 4] = lipm.row_g(dts[k])
        phi[3 + m + k, 4 * k + 4 : 4 * k + 8] = -lipm.ROW_H
    phi[2 + 2 * m, 4 * (m - 1) :] = lipm.row_g(dts[-1])
    xi[2 + 2 * m] = v_f
    wmat = np.zeros((4 * m, 4 * m))
    u = np.zeros(4 * m)
    for k in range(m):
        wmat[4 * k : 4 * k + 4, 4 * k : 4 * k + 4] = wts[k] * lipm.cost_q(dts[k])
        u[4 * k : 4 * k + 4] = (wps[k + 1] - wps[k]) / dts[k] * wts[k] * lipm.row_f(dts[k])
    return phi, xi, wmat, u


def mid_walk_horizon():
    """A real steady horizon: state and way-points at boundary n = 9 of the nominal walk."""
    gen = straight_generator()
    n = 9
    p = gen.phases[n]  # phase n+1
    x_s = np.stack([W * (p.com_start - p.zmp_coeffs[4]), p.com_vel_start])
    v_s = gen.phases[n - 1].evaluate(gen.phases[n - 1].duration)[5]
    wps = np.stack([gen.waypoint(i) for i in range(n, n + 5)])
    dts = tuple(gen.duration(i) for i in range(n + 1, n + 5))
    wts = tuple(gen.weight(i) for i in range(n + 1, n + 5))
    return dts, wts, wps, x_s, v_s, p


def test_steady_block_rank_residual_and_optimality():
    dts, wts, wps, x_s, v_s, phase = mid_walk_horizon()
    beta = wls.solve_block(W, dts, wts, wps, x_s, v_s, x_s, v_s)  # (4, 4, 2)
    np.testing.assert_allclose(beta[0], phase.zmp_coeffs[:4], rtol=0, atol=1e-12)
    for a in range(2):
        phi, xi, wmat, u = raw_system(dts, wts, wps[:, a], x_s[:, a], v_s[a], x_s[:, a], v_s[a])
        tau = beta[:, :, a].reshape(-1)
        assert np.linalg.matrix_rank(phi) == 11
        scale = np.abs(phi).max(axis=1)
        assert np.abs((phi @ tau - xi) / scale).max() < 1e-10
        cost = lambda t, wmat=wmat, u=u: 0.5 * t @ wmat @ t - u @ t  # noqa: E731
        _, _, vt = np.linalg.svd(phi)
        null = vt[11:]  # 5 redundant DOF
        assert null.shape == (5, 16)
        rng = np.random.default_rng(a)
        for _ in range(50):
            d = rng.normal(size=5) @ null
            for eps in (1e-3, -1e-3, 1e-1):
                assert cost(tau + eps * d) > cost(tau)


def test_verbatim_eqs_15_16_agree_with_robust_kkt_at_nominal_timings():
    dts, wts, wps, x_s, v_s, _ = mid_walk_horizon()
    beta = wls.solve_block(W, dts, wts, wps, x_s, v_s, x_s, v_s)
    for a in range(2):
        phi, xi, wmat, u = raw_system(dts, wts, wps[:, a], x_s[:, a], v_s[a], x_s[:, a], v_s[a])
        winv = np.linalg.inv(wmat)
        pw = winv @ phi.T @ np.linalg.inv(phi @ winv @ phi.T)
        tau = pw @ xi - pw @ (phi @ winv @ u) + winv @ u  # eq 15
        for k in range(4):
            tt = np.linspace(0, dts[k], 50)
            p_v = np.polyval(np.append(tau[4 * k : 4 * k + 4], 0.0), tt)
            p_r = np.polyval(np.append(beta[k, :, a], 0.0), tt)
            span = np.ptp(wps[:, a]) + 1e-3
            assert np.abs(p_v - p_r).max() < 1e-6 * max(1.0, span)


def test_long_phases_stay_well_posed_where_raw_rows_are_collinear():
    """Four 2 s phases: the raw dynamic rows are numerically collinear (docs/METHOD.md §3.1), the
    scaled KKT is not."""
    dts, wts = (2.0, 2.0, 2.0, 2.0), (1.0, 100.0, 1.0, 100.0)
    wps = np.array([[0.0], [0.1], [0.1], [0.3], [0.3]])
    x_s = np.array([[0.05], [0.1]])
    beta = wls.solve_block(W, dts, wts, wps, x_s, np.zeros(1), x_s, np.zeros(1))
    phi, xi, _, _ = raw_system(dts, wts, wps[:, 0], x_s[:, 0], 0.0, x_s[:, 0], 0.0)
    sv = np.linalg.svd(phi[:2], compute_uv=False)
    assert sv[1] / sv[0] < 1e-12  # the paper's kappa = gamma tau rows, raw
    # the robust solution still meets every constraint (relative to each row's scale)
    res = (phi @ beta[:, :, 0].reshape(-1) - xi) / np.abs(phi).max(axis=1)
    assert np.abs(res[2:]).max() < 1e-10
    # and meets the dynamic rows in their scaled (u, s) form (docs/METHOD.md §3.1, step 2)
    t_end = np.cumsum(dts)
    u_terms = [
        np.exp(-W * t_end[k]) * (lipm.transition_b(W, dts[k]).sum(0) @ beta[k, :, 0])
        for k in range(4)
    ]
    s_terms = [
        np.exp(-W * (t_end[-1] - t_end[k]))
        * ((lipm.transition_b(W, dts[k]) * [[1], [-1]]).sum(0) @ beta[k, :, 0])
        for k in range(4)
    ]
    u_s, s_s = x_s[0, 0] + x_s[1, 0], x_s[0, 0] - x_s[1, 0]
    e = np.exp(-W * t_end[-1])
    assert abs(sum(u_terms) - (e * u_s - u_s)) < 1e-12 * max(1.0, max(map(abs, u_terms)))
    assert abs(sum(s_terms) - (s_s - e * s_s)) < 1e-12 * max(1.0, max(map(abs, s_terms)))


def test_operator_cache_reuses_factorisations():
    wls.kkt_operator.cache_clear()
    args = (W, (0.2, 0.8, 0.2, 0.8), (1.0, 100.0, 1.0, 100.0))
    op1 = wls.kkt_operator(*args)
    op2 = wls.kkt_operator(*args)
    assert op1 is op2
    assert wls.kkt_operator.cache_info().hits == 1
