"""Everything that produces a residual action, behind one SB3-style `predict` interface."""

from mahru_gym.policies.baselines import (
    ClassicStabilizer,
    ResidualPolicy,
    StabilizerGains,
    ZeroResidual,
)
from mahru_gym.policies.gate import DisturbanceGate, GatedEnv, GatedPolicy
from mahru_gym.policies.lean import LeanProfile
from mahru_gym.policies.loading import PolicyError, TrainedPolicy, load_policy, shipped_names
from mahru_gym.policies.mirrored import MirroredPolicy, mirror_asymmetry
from mahru_gym.policies.stabilized import StabilizedEnv, StabilizedPolicy

__all__ = [
    "ClassicStabilizer",
    "DisturbanceGate",
    "GatedEnv",
    "GatedPolicy",
    "LeanProfile",
    "MirroredPolicy",
    "PolicyError",
    "ResidualPolicy",
    "StabilizedEnv",
    "StabilizedPolicy",
    "StabilizerGains",
    "TrainedPolicy",
    "ZeroResidual",
    "load_policy",
    "mirror_asymmetry",
    "shipped_names",
]
