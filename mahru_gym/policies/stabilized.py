"""A residual policy acting on top of the classic stabilizer: the two actions summed.

`StabilizedPolicy(policy, env)` acts `clip(s(o) + a(o), -1, 1)`: the classic stabilizer's
residual (`policies.baselines.ClassicStabilizer`, its default gains) plus the policy's, in the
env's action units. No training: the policy was trained on the nominal gait, and the sum asks
whether the two correct different things. Evaluation specs: `stabilized:NAME_OR_FOLDER`
(`training.evaluate --policy stabilized:symmetric`), also with `mirrored:` inside
(`stabilized:mirrored:timing`). The sum runs in the policy's env, so a policy's
`action_deadband` applies to it (the env's action interface).
"""

from __future__ import annotations

import numpy as np

from mahru_gym.policies.baselines import ClassicStabilizer, StabilizerGains


class StabilizedPolicy:
    """`policy` (anything with `predict`) plus the classic stabilizer of the env it acts in.
    Deterministic actions. Every other attribute is the wrapped policy's (`env_id`,
    `env_kwargs`, `make_env`, `check_env`, the spaces of a `TrainedPolicy`)."""

    def __init__(self, policy, env, gains: StabilizerGains | None = None) -> None:
        self.policy = policy
        self.stabilizer = ClassicStabilizer(env, gains)

    def __getattr__(self, name: str):
        if name == "policy":  # not set yet (e.g. while unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.policy, name)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float64)
        a, _ = self.policy.predict(obs, deterministic=True)
        s, _ = self.stabilizer.predict(obs, episode_start=episode_start)
        return np.clip(np.asarray(a, np.float64) + s, -1.0, 1.0).astype(np.float32), state
