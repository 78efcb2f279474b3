"""Named reward terms; the reward is their sum (weights from `EnvConfig`).

Tracking terms compare the simulated robot with the pattern *relative to the stance sole* (the
measured robot against the measured sole, the plan against the planned sole), so an episode of any
length scores the walk, not the open-loop drift. The reward may use simulator state (it is not an
observation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mahru_gym.envs.config import EnvConfig


@dataclass(frozen=True)
class RewardInputs:
    """What one policy step measured, all in consistent units.

    Attributes:
        com_error_m: CoM error relative to the stance sole (2,) [m] (horizontal).
        com_vel_error: CoM velocity error relative to the stance sole (2,) [m/s].
        tilt_rad: pelvis tilt from vertical [rad].
        zmp_margin_m: signed distance of the measured ZMP inside the planned support polygon
            [m] (positive inside), None when no foot is loaded.
        slip_speed: horizontal speed of the loaded feet, summed [m/s].
        action, prev_action: (n,) in [-1, 1].
        failed: the episode ends in a fall or divergence at this step.
    """

    com_error_m: np.ndarray
    com_vel_error: np.ndarray
    tilt_rad: float
    zmp_margin_m: float | None
    slip_speed: float
    action: np.ndarray
    prev_action: np.ndarray
    failed: bool


#: the names of `reward_terms`, in its order (every step's `info["reward_terms"]` has them all)
TERMS = (
    "alive",
    "com_tracking",
    "velocity_tracking",
    "upright",
    "zmp_margin",
    "foot_slip",
    "action",
    "action_rate",
    "fall",
)


def reward_terms(r: RewardInputs, c: EnvConfig) -> dict[str, float]:
    """The weighted terms (their sum is the reward)."""
    # scalar terms in `math` (numpy scalar functions cost microseconds each; same values)
    e2 = float(r.com_error_m.dot(r.com_error_m))
    v2 = float(r.com_vel_error.dot(r.com_vel_error))
    margin = -c.zmp_margin_m if r.zmp_margin_m is None else r.zmp_margin_m
    da = r.action - r.prev_action
    return {
        "alive": c.w_alive,
        "com_tracking": c.w_com * math.exp(-e2 / c.com_sigma_m**2),
        "velocity_tracking": c.w_velocity * math.exp(-v2 / c.velocity_sigma**2),
        "upright": c.w_upright * math.cos(min(r.tilt_rad, math.pi / 2)),
        "zmp_margin": c.w_zmp * min(max(margin / c.zmp_margin_m, -1.0), 1.0),
        "foot_slip": -c.w_slip * r.slip_speed,
        "action": -c.w_action * float(r.action.dot(r.action)) / len(r.action),
        "action_rate": -c.w_action_rate * float(da.dot(da)) / len(r.action),
        "fall": -c.w_fall if r.failed else 0.0,
    }
