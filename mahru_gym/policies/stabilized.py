"""A residual policy acting on top of the classic stabilizer: the two actions summed.

`StabilizedPolicy(policy, env)` acts `clip(s(o) + a(o), -1, 1)`: the classic stabilizer's
residual (`policies.baselines.ClassicStabilizer`, its default gains) plus the policy's, in the
env's action units. For a policy trained on the nominal gait that is a composition without
training; evaluation specs: `stabilized:NAME_OR_FOLDER` (`training.evaluate --policy
stabilized:symmetric`), also with `mirrored:` inside (`stabilized:mirrored:timing`). The sum runs
in the policy's env, so a policy's `action_deadband` applies to it (the env's action interface).

`StabilizedEnv(env)` is the same sum on the env side, for training a residual on top of the
stabilizer (`training.train` with `stabilized: true`): `step(a)` steps the env with
`clip(s(o) + a, -1, 1)` for the last observation `o`. Such a run's `policy.json` says
`"stabilized": true`, and `load_policy` returns it as a `StabilizedPolicy`: a policy acting in
`StabilizedEnv` and the `StabilizedPolicy` of it in the plain env produce the same walk (tested).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mahru_gym.policies.baselines import ClassicStabilizer, StabilizerGains
from mahru_gym.policies.checks import checked_observation, env_layout


def summed(stabilizer_action, residual) -> np.ndarray:
    """The action the env gets: the stabilizer's plus the residual, clipped to [-1, 1] (float32);
    the one sum of `StabilizedPolicy` and `StabilizedEnv`."""
    total = np.asarray(residual, np.float64) + stabilizer_action
    return np.clip(total, -1.0, 1.0).astype(np.float32)


class StabilizedPolicy:
    """`policy` (anything with `predict`) plus the classic stabilizer of the env it acts in.
    Deterministic actions. Every other attribute is the wrapped policy's (`env_id`,
    `env_kwargs`, `make_env`, `check_env`, the spaces of a `TrainedPolicy`)."""

    stateful = True  # the stabilizer's filter and latch: one call per policy step

    def __init__(self, policy, env, gains: StabilizerGains | None = None) -> None:
        env_layout(env, "StabilizedPolicy", policy)  # an env of the policy's observations
        self.policy = policy
        self.stabilizer = ClassicStabilizer(env, gains)

    def __getattr__(self, name: str):
        if name == "policy":  # not set yet (e.g. while unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.policy, name)

    def reset(self) -> None:
        """Forget the stabilizer's state (single and batched) and the wrapped policy's, where it
        has one (a latch or gate inside)."""
        self.stabilizer.reset_all()
        inner = getattr(self.policy, "reset", None)
        if callable(inner):
            inner()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = checked_observation(observation, self.stabilizer.layout.size)
        a, _ = self.policy.predict(obs, episode_start=episode_start, deterministic=True)
        s, _ = self.stabilizer.predict(obs, episode_start=episode_start)
        return summed(s, a), state


class StabilizedEnv(gym.Wrapper):
    """`env` with the classic stabilizer in the loop: an action is a residual on top of the
    stabilizer's action for the last observation (module doc). The reward, observation and info
    are the env's, for the summed action (its action-rate and magnitude terms included)."""

    def __init__(self, env: gym.Env, gains: StabilizerGains | None = None) -> None:
        super().__init__(env)
        self.stabilizer = ClassicStabilizer(env, gains)
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.stabilizer.reset()
        self._obs = obs
        return obs, info

    def step(self, action):
        if self._obs is None:  # the env's own error (step before reset)
            return self.env.step(action)
        s, _ = self.stabilizer.predict(self._obs)
        obs, reward, terminated, truncated, info = self.env.step(summed(s, action))
        self._obs = obs
        return obs, reward, terminated, truncated, info
