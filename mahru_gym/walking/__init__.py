"""The walking pattern generator of Hong, Oh, You & Oh (2009) and everything around it.

Pure numpy (and scipy for the preview-control baseline): no MuJoCo, no Pinocchio.
"""

from mahru_gym.walking.build import (
    reference_for_path,
    reference_for_velocity,
    reference_from_footsteps,
)
from mahru_gym.walking.config import FootstepLimits, GaitConfig, WalkingConfig, load_walking_config
from mahru_gym.walking.footsteps import Footstep, FootstepList, FootstepSource
from mahru_gym.walking.generator import PatternGenerator
from mahru_gym.walking.paths import PATHS, NamedPath, named_path
from mahru_gym.walking.phase import Phase, Support
from mahru_gym.walking.planner import VelocityFootstepPlanner
from mahru_gym.walking.reference import ReferenceSample, WalkingReference

__all__ = [
    "PATHS",
    "Footstep",
    "FootstepLimits",
    "FootstepList",
    "FootstepSource",
    "GaitConfig",
    "NamedPath",
    "PatternGenerator",
    "Phase",
    "ReferenceSample",
    "Support",
    "VelocityFootstepPlanner",
    "WalkingConfig",
    "WalkingReference",
    "load_walking_config",
    "named_path",
    "reference_for_path",
    "reference_for_velocity",
    "reference_from_footsteps",
]
