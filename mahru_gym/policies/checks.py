"""Argument checks shared by the policies' `predict` and constructors."""

from __future__ import annotations

import math

import numpy as np

from mahru_gym.config import real_array
from mahru_gym.errors import ObservationError


def checked_observation(observation, size: int) -> np.ndarray:
    """`observation` as a float64 array of shape (size,) or (batch, size).

    Raises:
        ObservationError: not numbers, another shape, or a non-finite value (the env's
            observations are always finite: a NaN here is a caller's bug, not a state).
    """
    obs = real_array(observation)  # as `env.step`'s actions: no booleans, complex numbers
    if obs is None:  # (NumPy dropped their imaginary part with a warning) or strings
        try:
            what = f"{np.asarray(observation).dtype} values"
        except (TypeError, ValueError, OverflowError) as exc:  # ragged, unconvertible
            what = str(exc)
        raise ObservationError(
            f"observation: expected real numbers of shape ({size},) or (batch, {size}), got "
            f"{type(observation).__name__} ({what})"
        )
    if obs.ndim not in (1, 2) or obs.shape[-1] != size:
        raise ObservationError(
            f"observation: expected shape ({size},) or (batch, {size}), got {obs.shape}"
        )
    if not math.isfinite(obs.sum()) and not np.isfinite(obs).all():
        bad = np.argwhere(~np.isfinite(obs))[0].tolist()
        raise ObservationError(f"observation: a non-finite value at index {bad}")
    return obs


def policy_action_names(policy) -> tuple[str, ...] | None:
    """The action names `policy` acts with, where it tells: a baseline's env layout (`layout`),
    or those of the env a trained policy names (`env_id`, `env_kwargs`, resolved as the env
    resolves them: `envs.config.env_action_names`); None for a policy that tells neither."""
    from mahru_gym.envs.config import env_action_names

    layout = getattr(policy, "layout", None)
    names = getattr(layout, "action_names", None)
    if names is not None:
        return tuple(names)
    env_id, kw = getattr(policy, "env_id", None), getattr(policy, "env_kwargs", None)
    if isinstance(env_id, str) and isinstance(kw, dict):
        return env_action_names(env_id, kw)
    return None


def env_layout(env, who: str, policy=None):
    """The observation layout of a mahru_gym env (`env.unwrapped.observation_layout`), or
    `ObservationError` naming `who` for any other object, or, with the `policy` a wrapper
    wraps, for an env whose observations differ in size from the policy's
    (`observation_space`, where it has one) or whose actions are other residuals than the
    policy's (`policy_action_names`; two layouts can share a size: the foothold and the torso
    residual both make 79 observations): refused when the wrapper is built, not at its first
    `predict`."""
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
    names = None if policy is None else policy_action_names(policy)
    if names is not None and names != tuple(layout.action_names):
        extra = [n for n in names if n not in layout.action_names]
        missing = [n for n in layout.action_names if n not in names]
        raise ObservationError(
            f"{who}: the policy acts on {len(names)} residuals and the env on "
            f"{len(layout.action_names)} (policy only: {extra or 'none'}; env only: "
            f"{missing or 'none'}); wrap it in an env with the residuals it was made for"
        )
    return layout


def before_lift_off(gait_phase) -> bool:
    """Whether the observation's `gait_phase` entries (sin, cos of 2 pi phase) are exactly those
    before the first lift-off (phase 0, held for an episode's first second): the state every
    `reset` starts in."""
    return gait_phase[0] == 0.0 and gait_phase[1] == 1.0


def at_reset(gait_phase, com_vel_plan) -> bool:
    """Whether an observation is that of a `reset`: its `gait_phase` entries before the first
    lift-off (`before_lift_off`) and its planned CoM velocity `com_vel_plan` at rest (exactly 0;
    the plan moves from the first step on). An episode's start is told by it, not by the phase
    alone, which is held through the first second of walking: a rule that reset on the phase
    would reset at every step of that second (and one that ended in its first second, a fall,
    left the phase unchanged for the next episode)."""
    return before_lift_off(gait_phase) and not np.any(com_vel_plan)
