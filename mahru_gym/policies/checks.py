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


def env_layout(env, who: str):
    """The observation layout of a mahru_gym env (`env.unwrapped.observation_layout`), or
    `ObservationError` naming `who` for any other object."""
    layout = getattr(getattr(env, "unwrapped", None), "observation_layout", None)
    if layout is None:
        raise ObservationError(
            f"{who}: expected a mahru_gym env (MahruWalk-v1, MahruWalkRobust-v1 or their -v0, from "
            f"gymnasium.make), got {type(env).__name__}"
        )
    return layout


def before_lift_off(gait_phase) -> bool:
    """Whether the observation's `gait_phase` entries (sin, cos of 2 pi phase) are exactly those
    before the first lift-off (phase 0, held for an episode's first second): the state every
    `reset` starts in."""
    return gait_phase[0] == 0.0 and gait_phase[1] == 1.0
