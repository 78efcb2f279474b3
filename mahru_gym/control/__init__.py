"""Whole-body control of MAHRU-R: CoM-Jacobian IK, torque feed-forward, the walking controller."""

from mahru_gym.control.feedforward import Feedforward, contact_wrenches, left_load_fraction
from mahru_gym.control.ik import IkConfig, IkResult, IkTargets, WholeBodyIK
from mahru_gym.control.walker import ControlOutput, WalkingController, ik_targets

__all__ = [
    "ControlOutput",
    "Feedforward",
    "IkConfig",
    "IkResult",
    "IkTargets",
    "WalkingController",
    "WholeBodyIK",
    "contact_wrenches",
    "ik_targets",
    "left_load_fraction",
]
