"""Everything that produces a residual action, behind one SB3-style `predict` interface."""

from mahru_gym.policies.baselines import (
    ClassicStabilizer,
    ResidualPolicy,
    StabilizerGains,
    ZeroResidual,
)
from mahru_gym.policies.loading import PolicyError, TrainedPolicy, load_policy, shipped_names

__all__ = [
    "ClassicStabilizer",
    "PolicyError",
    "ResidualPolicy",
    "StabilizerGains",
    "TrainedPolicy",
    "ZeroResidual",
    "load_policy",
    "shipped_names",
]
