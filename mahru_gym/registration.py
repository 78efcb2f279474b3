"""Gymnasium registration of the MAHRU-R ids (imports gymnasium only; the env module, MuJoCo and
Pinocchio load when an env is made)."""

from __future__ import annotations

import warnings

import gymnasium as gym

ENTRY_POINT = "mahru_gym.envs.walk_env:MahruWalkEnv"
#: keyword arguments of the robust id (a user's keywords override them)
ROBUST_KWARGS = {
    "pushes": True,
    "terrain_amplitude_m": 0.02,
    "randomize": True,
    "sensor_noise": True,
}
#: every id: version 1 senses what the docs say; version 0 keeps the observation the shipped
#: policies were trained on (`EnvConfig.obs_version`; the same physics, controller and reward)
ENV_IDS = ("MahruWalk-v1", "MahruWalkRobust-v1", "MahruWalk-v0", "MahruWalkRobust-v0")


def register_envs() -> None:
    """Register the ids (idempotent). The time limit is the env's own `episode_s`. Making a -v0
    id is a choice (the shipped policies' observation), not a stale name: Gymnasium's
    "out of date" warning for it is silenced."""
    warnings.filterwarnings(
        "ignore", message=r".*MahruWalk(Robust)?-v0 is out of date", category=DeprecationWarning
    )
    for version in (0, 1):
        ids = {
            f"MahruWalk-v{version}": {"obs_version": version},
            f"MahruWalkRobust-v{version}": {**ROBUST_KWARGS, "obs_version": version},
        }
        for env_id, kwargs in ids.items():
            if env_id not in gym.registry:
                gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs=kwargs)
