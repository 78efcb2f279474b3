"""`RobotSpec`: the numbers of MAHRU-R that planners and controllers need (read from the MJCF
by :func:`mahru_gym.robot.model.robot_spec`); plain data, no simulator import."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RobotSpec:
    """Numbers of MAHRU-R that planners and controllers need, read from a compiled model.

    Attributes:
        total_mass_kg: whole-robot mass [kg].
        foot_length_m: sole length along the foot x axis [m].
        foot_width_m: sole width along the foot y axis [m].
        p_lfoot_lsole: left sole site in the left foot (ankle-roll) body frame, (3,) [m].
        p_rfoot_rsole: right sole site in the right foot body frame, (3,) [m].
        hip_spacing_m: lateral distance between the two hip centres [m].
        thigh_length_m: hip centre to knee axis [m].
        shank_length_m: knee axis to ankle axis [m].
        q_lower: lower joint limits of the 34 actuated joints, (34,) [rad].
        q_upper: upper joint limits, (34,) [rad].
        torque_limit: actuator torque limits (symmetric), (34,) [N*m].
        kp: servo stiffness, (34,) [N*m/rad].
        kv: servo damping, (34,) [N*m*s/rad].
        timestep_s: physics time step [s].
    """

    total_mass_kg: float
    foot_length_m: float
    foot_width_m: float
    p_lfoot_lsole: np.ndarray
    p_rfoot_rsole: np.ndarray
    hip_spacing_m: float
    thigh_length_m: float
    shank_length_m: float
    q_lower: np.ndarray
    q_upper: np.ndarray
    torque_limit: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    timestep_s: float
