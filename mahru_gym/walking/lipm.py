"""Linear inverted pendulum: closed-form solution per phase for a quartic ZMP (docs/METHOD.md §2).

One horizontal axis at a time, or several at once along a trailing "axis" dimension. Every
polynomial uses local time `tau = t - t_start` in `[0, dT]`. ZMP coefficients are stored highest
power first: `b = [b4, b3, b2, b1, b0]`, and the unknown vector of a phase is
`beta = [b4, b3, b2, b1]` (b0 is the phase's start way-point).

The boundary state is `X = [omega * (c - p), c']` (translation invariant; docs/METHOD.md §2).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from mahru_gym.errors import ConfigError

GRAVITY = 9.81  # [m/s^2]


def omega_of(com_height_m: float, gravity: float = GRAVITY) -> float:
    """Natural frequency `omega = sqrt(g / z_c)` [1/s] of the LIPM at CoM height `z_c` [m]."""
    if com_height_m <= 0.0:
        raise ConfigError(f"com_height_m = {com_height_m} m is out of range; allowed > 0 m")
    return math.sqrt(gravity / com_height_m)


def transition_a(omega: float, dt: float) -> np.ndarray:
    """State transition `A(dT)` (2, 2) of the homogeneous LIPM over a phase of duration `dt` [s]."""
    c, s = math.cosh(omega * dt), math.sinh(omega * dt)
    return np.array([[c, s], [s, c]])


def transition_b(omega: float, dt: float) -> np.ndarray:
    """Input matrix `B(dT)` (2, 4) mapping `beta = [b4, b3, b2, b1]` to the end state (eq 5)."""
    w, t = omega, dt
    c, s = math.cosh(w * t), math.sinh(w * t)
    w2, w3 = w * w, w * w * w
    return np.array(
        [
            [
                -24 * c / w3 + 12 * t * t / w + 24 / w3,
                -6 * s / w2 + 6 * t / w,
                -2 * c / w + 2 / w,
                -s,
            ],
            [
                -24 * s / w3 + 4 * t**3 + 24 * t / w2,
                -6 * c / w2 + 3 * t * t + 6 / w2,
                -2 * s / w + 2 * t,
                1 - c,
            ],
        ]
    )


def cost_q(dt: float) -> np.ndarray:
    """`Q(T) = int_0^T g g^T`, `g = [4 tau^3, 3 tau^2, 2 tau, 1]` (4, 4) (docs/METHOD.md §2.3)."""
    t = dt
    return np.array(
        [
            [16 / 7 * t**7, 2 * t**6, 8 / 5 * t**5, t**4],
            [2 * t**6, 9 / 5 * t**5, 3 / 2 * t**4, t**3],
            [8 / 5 * t**5, 3 / 2 * t**4, 4 / 3 * t**3, t**2],
            [t**4, t**3, t**2, t],
        ]
    )


def row_f(dt: float) -> np.ndarray:
    """`F(T) = [T^4, T^3, T^2, T]`: `F beta = p(T) - b0`."""
    return np.array([dt**4, dt**3, dt**2, dt])


def row_g(dt: float) -> np.ndarray:
    """`G(T) = [4T^3, 3T^2, 2T, 1]`: `G beta = p'(T)`."""
    return np.array([4 * dt**3, 3 * dt**2, 2 * dt, 1.0])


ROW_H = np.array([0.0, 0.0, 0.0, 1.0])  # H beta = p'(0)


@lru_cache(maxsize=1024)
def transition_pair(omega: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Cached, read-only `(A(dT), B(dT))`: walks repeat a handful of durations."""
    a, b = transition_a(omega, dt), transition_b(omega, dt)
    a.setflags(write=False)
    b.setflags(write=False)
    return a, b


@lru_cache(maxsize=1024)
def row_g_cached(dt: float) -> np.ndarray:
    """Cached, read-only `row_g(dt)`."""
    g = row_g(dt)
    g.setflags(write=False)
    return g


def propagate(omega: float, dt: float, x: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """End state `X_i = A X_{i-1} + B beta` for states `x` (2, n_axes) and `beta` (4, n_axes)."""
    a, b = transition_pair(omega, dt)
    return a @ x + b @ beta


def com_coefficients(omega: float, b: np.ndarray, c0: np.ndarray, v0: np.ndarray) -> np.ndarray:
    """Closed-form CoM coefficients `[K1, K2, q2, q1, q0]` (5, n_axes) of one phase (eq 3).

    Args:
        omega: LIPM frequency [1/s].
        b: ZMP coefficients (5, n_axes), `[b4, b3, b2, b1, b0]`.
        c0: CoM position at the phase start (n_axes,) [m].
        v0: CoM velocity at the phase start (n_axes,) [m/s].
    """
    w2 = omega * omega
    w4 = w2 * w2
    out = []  # float arithmetic per axis: cheaper than a dozen tiny array operations
    for b4, b3, b2, b1, b0, c, v in zip(*b.tolist(), c0.tolist(), v0.tolist(), strict=True):
        q1 = 6 * b3 / w2 + b1
        q0 = b0 + 2 * b2 / w2 + 24 * b4 / w4
        out.append((c - q0, v - q1, 12 * b4 / w2 + b2, q1, q0))
    return np.array(out).T.copy()


def evaluate_phase(
    omega: float, b: np.ndarray, ccoef: np.ndarray, tau: np.ndarray | float
) -> tuple[np.ndarray, ...]:
    """CoM and ZMP of one phase at local times `tau`.

    Args:
        omega: LIPM frequency [1/s].
        b: ZMP coefficients (5, n_axes) `[b4, b3, b2, b1, b0]`.
        ccoef: output of `com_coefficients` (5, n_axes).
        tau: local time(s) [s], scalar or (M,).

    Returns:
        `(c, c', c'', c''', p, p')`, each (M, n_axes) (or (n_axes,) for scalar tau) [m, m/s, ...].
    """
    tau = np.asarray(tau, dtype=float)
    scalar = tau.ndim == 0
    t = np.atleast_1d(tau)[:, None]
    w = omega
    ch, sh = np.cosh(w * t), np.sinh(w * t)
    b4, b3, b2, b1, b0 = b
    k1, k2, q2, q1, q0 = ccoef
    t2 = t * t
    t3 = t2 * t
    c = k1 * ch + (k2 / w) * sh + b4 * t2 * t2 + b3 * t3 + q2 * t2 + q1 * t + q0
    cd = w * k1 * sh + k2 * ch + 4 * b4 * t3 + 3 * b3 * t2 + 2 * q2 * t + q1
    cdd = w * w * k1 * ch + w * k2 * sh + 12 * b4 * t2 + 6 * b3 * t + 2 * q2
    cddd = w**3 * k1 * sh + w * w * k2 * ch + 24 * b4 * t + 6 * b3
    p = b4 * t2 * t2 + b3 * t3 + b2 * t2 + b1 * t + b0
    pd = 4 * b4 * t3 + 3 * b3 * t2 + 2 * b2 * t + b1
    out = (c, cd, cdd, cddd, p, pd)
    return tuple(o[0] for o in out) if scalar else out


def evaluate_phase_at(
    omega: float, b: list[list[float]], ccoef: list[list[float]], tau: float
) -> tuple[np.ndarray, ...]:
    """`evaluate_phase` at one local time `tau` [s], the coefficients given as nested lists
    (`b.tolist()`, `ccoef.tolist()`): the same expressions in float arithmetic, several times
    faster than the array path for the one sample per tick that a controller reads."""
    w, t = omega, tau
    ch, sh = float(np.cosh(w * t)), float(np.sinh(w * t))  # numpy's, as in the array path
    t2 = t * t
    t3 = t2 * t
    w2, w3 = w * w, w**3
    out: list[list[float]] = [[], [], [], [], [], []]
    for b4, b3, b2, b1, b0, k1, k2, q2, q1, q0 in zip(*b, *ccoef, strict=True):
        out[0].append(k1 * ch + (k2 / w) * sh + b4 * t2 * t2 + b3 * t3 + q2 * t2 + q1 * t + q0)
        out[1].append(w * k1 * sh + k2 * ch + 4 * b4 * t3 + 3 * b3 * t2 + 2 * q2 * t + q1)
        out[2].append(w2 * k1 * ch + w * k2 * sh + 12 * b4 * t2 + 6 * b3 * t + 2 * q2)
        out[3].append(w3 * k1 * sh + w2 * k2 * ch + 24 * b4 * t + 6 * b3)
        out[4].append(b4 * t2 * t2 + b3 * t3 + b2 * t2 + b1 * t + b0)
        out[5].append(4 * b4 * t3 + 3 * b3 * t2 + 2 * b2 * t + b1)
    return tuple(np.array(out))
