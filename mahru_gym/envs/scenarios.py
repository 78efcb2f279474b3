"""Seeded disturbance scenarios on an env, for any policy with `predict`: one push trial, the
largest impulse survived (bisection), and a rough-ground walk.

A push trial walks from reset until `warmup_s` has passed and the gait phase reaches `phase`
(in [0, 1) over a stride), pushes the torso for `duration_s` in a heading-frame direction
(0 forward, pi/2 left) and succeeds if the robot does not fall within `settle_s` after the push.
"""

from __future__ import annotations

import math

import numpy as np

from mahru_gym.errors import ConfigError


def _act(policy, obs: np.ndarray) -> np.ndarray:
    action, _ = policy.predict(obs, deterministic=True)
    return action


PHASE_EPS = 1e-6  # of a stride (2 us of a 2 s stride); a policy step advances it by ~0.01


def phase_crossed(prev: float, now: float, phase: float) -> bool:
    """Whether the gait phase reached `phase` between two readings, `prev` excluded and `now`
    included (forward, modulo 1: it wraps from 1 to 0), both to `PHASE_EPS` (a reading that
    close counts as there, so one crossing is counted once): the env's phase is a
    float sum that lands a hair short of the quarter strides (0.24999999999998535 at a 0.25
    push), and it holds just short of the next lift-off (`1 - 1e-9` of a half stride) until the
    reference's support switches; without the tolerance those pushes came one policy step
    (0.01 of a stride) late."""
    ahead = (phase - prev) % 1.0  # how far the target lies ahead of the last reading
    moved = (now - prev) % 1.0
    return PHASE_EPS < ahead <= moved + PHASE_EPS  # (a `prev` within the tolerance counted)


def push_force(impulse_ns: float, direction_rad: float, duration_s: float) -> tuple:
    """The constant force (x, y, z) [N] that gives `impulse_ns` over `duration_s` toward
    `direction_rad` (0 along x, pi/2 along y; the heading frame of a walk that heads along
    world x)."""
    f = impulse_ns / duration_s
    return (f * math.cos(direction_rad), f * math.sin(direction_rad), 0.0)


def push_trial(
    env,
    policy,
    impulse_ns: float,
    direction_rad: float,
    phase: float,
    duration_s: float = 0.1,
    warmup_s: float = 4.0,
    settle_s: float = 3.0,
    seed: int = 0,
) -> bool:
    """Whether the robot survives one push (see module doc)."""
    u = env.unwrapped
    obs, info = env.reset(seed=seed)
    prev = info["gait_phase"]
    pushed_at = None
    while True:
        obs, _, terminated, truncated, info = env.step(_act(policy, obs))
        if terminated:
            return False
        if truncated:  # the time limit came before the push or its settling window: no
            return False  # survival was seen (the protocol's episode leaves room for both)
        ph = info["gait_phase"]
        if pushed_at is None and u.sim_time >= warmup_s:
            if phase_crossed(prev, ph, phase):
                u.schedule_push(push_force(impulse_ns, direction_rad, duration_s), duration_s)
                pushed_at = u.sim_time
        prev = ph
        if pushed_at is not None and u.sim_time >= pushed_at + duration_s + settle_s:
            return True


def max_impulse(
    env,
    policy,
    direction_rad: float,
    phase: float,
    hi_ns: float = 60.0,
    tol_ns: float = 0.5,
    **trial,
) -> float:
    """Largest impulse [N s] survived, by bisection on [0, hi_ns] to `tol_ns` (assumes survival
    is monotone in the impulse; 0 if even the smallest push is not survived).

    Raises:
        ConfigError: `hi_ns` not a finite number > 0, or `tol_ns` not in [1e-6 hi_ns, hi_ns]
            (a finer tolerance than the impulse's float spacing would bisect forever).
    """
    if not (isinstance(hi_ns, (int, float)) and math.isfinite(hi_ns) and hi_ns > 0):
        raise ConfigError(f"hi_ns: expected a finite number > 0 N s, got {hi_ns!r}")
    if not (isinstance(tol_ns, (int, float)) and 1e-6 * hi_ns <= tol_ns <= hi_ns):
        raise ConfigError(
            f"tol_ns: expected a number in [{1e-6 * hi_ns:g}, {hi_ns:g}] N s (1e-6 hi_ns to "
            f"hi_ns), got {tol_ns!r}"
        )
    lo, hi = 0.0, hi_ns
    if push_trial(env, policy, hi, direction_rad, phase, **trial):
        return hi
    while hi - lo > tol_ns:
        mid = 0.5 * (lo + hi)
        if push_trial(env, policy, mid, direction_rad, phase, **trial):
            lo = mid
        else:
            hi = mid
    return lo


def terrain_walk(env, policy, seed: int) -> tuple[bool, float]:
    """Walk one episode from `reset(seed)`: (survived, seconds walked)."""
    obs, _ = env.reset(seed=seed)
    while True:
        obs, _, terminated, truncated, info = env.step(_act(policy, obs))
        if terminated or truncated:
            return not terminated, info["sim_time"]
