"""One executed phase of the walking pattern: its ZMP quartic, CoM closed form and footholds."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from functools import cached_property

import numpy as np

from mahru_gym.walking import lipm
from mahru_gym.walking.footsteps import Footstep


class Support(IntEnum):
    """Support state: the values stored in reference files (`support` array)."""

    DOUBLE = 0
    LEFT = 1
    RIGHT = 2


@dataclass(frozen=True)
class Phase:
    """A single- or double-support phase, both horizontal axes (x, y world frame).

    Attributes:
        index: phase number i (1-based, docs/METHOD.md §1.2).
        kind: "D" (double support) or "S" (single support).
        t_start: boundary time `t_{i-1}` [s].
        duration: `dT_i` [s].
        zmp_coeffs: `[b4, b3, b2, b1, b0]` per axis (5, 2), local time.
        com_start: CoM at `t_{i-1}` (2,) [m].
        com_vel_start: CoM velocity at `t_{i-1}` (2,) [m/s].
        support: `Support` state during the phase.
        left_from, left_to, right_from, right_to: sole poses at the phase start and end.
    """

    index: int
    kind: str
    t_start: float
    duration: float
    omega: float
    zmp_coeffs: np.ndarray
    com_start: np.ndarray
    com_vel_start: np.ndarray
    support: Support
    left_from: Footstep
    left_to: Footstep
    right_from: Footstep
    right_to: Footstep
    com_coeffs: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cc = lipm.com_coefficients(self.omega, self.zmp_coeffs, self.com_start, self.com_vel_start)
        object.__setattr__(self, "com_coeffs", cc)

    @property
    def t_end(self) -> float:
        return self.t_start + self.duration

    @property
    def swing_side(self) -> str | None:
        return {Support.LEFT: "right", Support.RIGHT: "left"}.get(self.support)

    @cached_property
    def _coeff_lists(self) -> tuple[list[list[float]], list[list[float]]]:
        return self.zmp_coeffs.tolist(), self.com_coeffs.tolist()

    def evaluate(self, tau: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """`(c, c', c'', c''', p, p')` at local times `tau` [s]; see `lipm.evaluate_phase`."""
        if np.ndim(tau) == 0:
            return lipm.evaluate_phase_at(self.omega, *self._coeff_lists, float(tau))
        return lipm.evaluate_phase(self.omega, self.zmp_coeffs, self.com_coeffs, tau)
