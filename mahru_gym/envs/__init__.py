"""Gymnasium environments of MAHRU-R: `MahruWalk-v1` (flat, no disturbances) and
`MahruWalkRobust-v1` (random pushes, rough ground, domain randomization, sensor noise), and
their `-v0` (the observation the shipped policies were trained on, `EnvConfig.obs_version`).

Registered on `import mahru_gym` (`mahru_gym.registration`); also reachable as
`gymnasium.make("mahru_gym:MahruWalk-v1")`.
"""

from __future__ import annotations

from mahru_gym.envs.config import EnvConfig, env_config_from_sections
from mahru_gym.envs.walk_env import MahruWalkEnv
from mahru_gym.registration import ENV_IDS, ROBUST_KWARGS, register_envs

__all__ = [
    "ENV_IDS",
    "ROBUST_KWARGS",
    "EnvConfig",
    "MahruWalkEnv",
    "env_config_from_sections",
    "register_envs",
]
