"""A residual policy made left-right symmetric by averaging it with its own mirror image.

`MirroredPolicy(policy, env)` acts `(a(o) + M_a a(M_o o)) / 2` with the env's mirror maps
(`mahru_gym.envs.mirror`): what the policy does, averaged with what it does in the mirrored
situation, mirrored back. No training: a trained policy need not be symmetric (the shipped ones
are not), and the average is, exactly. Evaluation specs: `mirrored:NAME_OR_FOLDER`
(`training.evaluate --policy mirrored:timing`); a policy folder whose `policy.json` says
`"mirrored": true` (`training.ship --mirrored`) loads as one (`load_policy`).
"""

from __future__ import annotations

import numpy as np

from mahru_gym.envs.mirror import mirror_maps
from mahru_gym.errors import ConfigError
from mahru_gym.policies.checks import checked_observation, env_layout


class MirroredPolicy:
    """`policy` (anything with `predict`) averaged with its mirror image, for the env it acts
    in (its observation layout and robot model give the maps). Deterministic actions. Every
    other attribute is the wrapped policy's (`env_id`, `env_kwargs`, `make_env`, `check_env`,
    the spaces of a `TrainedPolicy`)."""

    def __init__(self, policy, env) -> None:
        layout = env_layout(env, "MirroredPolicy", policy)
        if getattr(policy, "stateful", False):  # its state would advance twice per step
            raise ConfigError(
                f"MirroredPolicy: {type(policy).__name__} keeps a state over the steps, and the "
                "mirror average calls it twice a step; mirror the policy inside it instead "
                "(e.g. latched:mirrored:NAME, latched-sagittal:latched:mirrored:NAME, "
                "stabilized:mirrored:NAME, gated:mirrored:NAME)"
            )
        self.policy = policy
        self._obs_size = layout.size
        self.obs_mirror, self.act_mirror = mirror_maps(env)

    def __getattr__(self, name: str):
        if name == "policy":  # not set yet (e.g. while unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.policy, name)

    def mirror_image(self, observation) -> np.ndarray:
        """`M_a a(M_o o)`: the policy's action in the mirrored situation, mirrored back."""
        b, _ = self.policy.predict(self.obs_mirror(observation), deterministic=True)
        return self.act_mirror(b)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = checked_observation(observation, self._obs_size)
        a, _ = self.policy.predict(obs, deterministic=True)
        return (0.5 * (a + self.mirror_image(obs))).astype(np.float32), state


def mirror_asymmetry(policy, env, observations: np.ndarray) -> float:
    """RMS of `a(o) - M_a a(M_o o)` over `observations` (n, d) relative to the RMS of `a(o)`:
    0 for a symmetric policy."""
    m = MirroredPolicy(policy, env)
    a = np.array([policy.predict(o, deterministic=True)[0] for o in observations])
    b = np.array([m.mirror_image(o) for o in observations])
    return float(np.sqrt(np.mean((a - b) ** 2)) / max(np.sqrt(np.mean(a**2)), 1e-12))
