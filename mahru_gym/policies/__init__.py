"""Everything that produces a residual action, behind one SB3-style `predict` interface."""

from mahru_gym.policies.baselines import (
    ClassicStabilizer,
    ResidualPolicy,
    StabilizerGains,
    ZeroResidual,
)

__all__ = ["ClassicStabilizer", "ResidualPolicy", "StabilizerGains", "ZeroResidual"]
