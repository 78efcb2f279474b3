"""The scripted lean of the upper body after a push (the torso residual's hip strategy).

One profile, used by `benchmarks/torso_lever.py` (a lean on top of the nominal gait or a saved
policy) and by the privileged teacher of `training/distill.py`: from the first policy step that
sees a push, a half-cosine rise to the full lean over `rise_s`, a hold of `hold_s`, a
half-cosine return over `fall_s` (docs/METHOD.md §14).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LeanProfile:
    """Times [s]; the full lean `lean_rad` [rad] for a push of at least `full_ns` [N s]."""

    lean_rad: float = 0.2
    full_ns: float = 10.0
    rise_s: float = 0.1
    hold_s: float = 1.0
    fall_s: float = 0.6

    def value(self, tau: float) -> float:
        """The profile in [0, 1] at `tau` [s] after the push was first seen."""
        if tau <= 0.0:
            return 0.0
        if tau < self.rise_s:
            return 0.5 * (1.0 - math.cos(math.pi * tau / self.rise_s))
        tau -= self.rise_s
        if tau < self.hold_s:
            return 1.0
        tau -= self.hold_s
        if tau < self.fall_s:
            return 0.5 * (1.0 + math.cos(math.pi * tau / self.fall_s))
        return 0.0

    def lean(self, direction_rad: float, impulse_ns: float) -> np.ndarray:
        """(pitch, roll) [rad] at the hold for a push in `direction_rad` (heading frame: 0
        forward, pi/2 left) of `impulse_ns`: toward the push (pitch > 0 leans forward, roll > 0
        to the right), `lean_rad` times min(1, impulse / `full_ns`)."""
        a = self.lean_rad * min(1.0, impulse_ns / self.full_ns)
        return np.array([a * math.cos(direction_rad), -a * math.sin(direction_rad)])
