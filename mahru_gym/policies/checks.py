"""Argument checks shared by the policies' `predict` and constructors."""

from __future__ import annotations

import math

import numpy as np

from mahru_gym.errors import ObservationError


def checked_observation(observation, size: int) -> np.ndarray:
    """`observation` as a float64 array of shape (size,) or (batch, size).

    Raises:
        ObservationError: not numbers, another shape, or a non-finite value (the env's
            observations are always finite: a NaN here is a caller's bug, not a state).
    """
    try:
        obs = np.asarray(observation, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ObservationError(
            f"observation: expected numbers of shape ({size},) or (batch, {size}), got "
            f"{type(observation).__name__} ({exc})"
        ) from None
    if obs.ndim not in (1, 2) or obs.shape[-1] != size:
        raise ObservationError(
            f"observation: expected shape ({size},) or (batch, {size}), got {obs.shape}"
        )
    if not math.isfinite(obs.sum()) and not np.isfinite(obs).all():
        bad = np.argwhere(~np.isfinite(obs))[0].tolist()
        raise ObservationError(f"observation: a non-finite value at index {bad}")
    return obs


def env_layout(env, who: str, policy=None):
    """The observation layout of a mahru_gym env (`env.unwrapped.observation_layout`), or
    `ObservationError` naming `who` for any other object, or, with the `policy` a wrapper
    wraps, for an env whose observations differ in size from the policy's
    (`observation_space`, where it has one): refused when the wrapper is built, not at its
    first `predict`."""
    layout = getattr(getattr(env, "unwrapped", None), "observation_layout", None)
    if layout is None:
        raise ObservationError(
            f"{who}: expected a mahru_gym env (MahruWalk-v1, MahruWalkRobust-v1 or their -v0, from "
            f"gymnasium.make), got {type(env).__name__}"
        )
    space = getattr(policy, "observation_space", None)
    if space is not None and space.shape != (layout.size,):
        raise ObservationError(
            f"{who}: the policy's observations {space.shape} are not the env's "
            f"({layout.size},); wrap it in the env it was trained in"
        )
    return layout


def before_lift_off(gait_phase) -> bool:
    """Whether the observation's `gait_phase` entries (sin, cos of 2 pi phase) are exactly those
    before the first lift-off (phase 0, held for an episode's first second): the state every
    `reset` starts in."""
    return gait_phase[0] == 0.0 and gait_phase[1] == 1.0
