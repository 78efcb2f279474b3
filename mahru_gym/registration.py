"""Gymnasium registration of the MAHRU-R ids (imports gymnasium only; the env module, MuJoCo and
Pinocchio load when an env is made)."""

from __future__ import annotations

import gymnasium as gym

ENTRY_POINT = "mahru_gym.envs.walk_env:MahruWalkEnv"
#: keyword arguments of the robust id (a user's keywords override them)
ROBUST_KWARGS = {
    "pushes": True,
    "terrain_amplitude_m": 0.02,
    "randomize": True,
    "sensor_noise": True,
}
ENV_IDS = ("MahruWalk-v0", "MahruWalkRobust-v0")


def register_envs() -> None:
    """Register both ids (idempotent). The time limit is the env's own `episode_s`."""
    if "MahruWalk-v0" not in gym.registry:
        gym.register(id="MahruWalk-v0", entry_point=ENTRY_POINT)
    if "MahruWalkRobust-v0" not in gym.registry:
        gym.register(id="MahruWalkRobust-v0", entry_point=ENTRY_POINT, kwargs=dict(ROBUST_KWARGS))
