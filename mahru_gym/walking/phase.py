"""One executed phase of the walking pattern: its ZMP quartic, CoM closed form and footholds."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from functools import cached_property

import numpy as np

from mahru_gym.walking import lipm
from mahru_gym.walking.footsteps import Footstep

_COSH, _SINH = np.cosh, np.sinh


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

    def evaluate_floats(self, tau: float) -> list[float]:
        """`evaluate(tau)` at one float time as a flat list `[c_x, c_y, c'_x, c'_y, c''_x, c''_y,
        p_x, p_y, p'_x, p'_y]` (no third derivative): the expressions of
        `lipm.evaluate_phase_at`, bit for bit (tests/test_walking_sampling.py compares them with
        the array path), without building arrays (the reference's per-tick path)."""
        w, t = self.omega, tau
        ch, sh = float(_COSH(w * t)), float(_SINH(w * t))  # numpy's, as in the array path
        t2 = t * t
        t3 = t2 * t
        w2 = w * w
        b, cc = self._coeff_lists
        out = [0.0] * 10
        for k, (b4, b3, b2, b1, b0, k1, k2, q2, q1, q0) in enumerate(zip(*b, *cc, strict=True)):
            out[k] = k1 * ch + (k2 / w) * sh + b4 * t2 * t2 + b3 * t3 + q2 * t2 + q1 * t + q0
            out[2 + k] = w * k1 * sh + k2 * ch + 4 * b4 * t3 + 3 * b3 * t2 + 2 * q2 * t + q1
            out[4 + k] = w2 * k1 * ch + w * k2 * sh + 12 * b4 * t2 + 6 * b3 * t + 2 * q2
            out[6 + k] = b4 * t2 * t2 + b3 * t3 + b2 * t2 + b1 * t + b0
            out[8 + k] = 4 * b4 * t3 + 3 * b3 * t2 + 2 * b2 * t + b1
        return out

    def evaluate(self, tau: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """`(c, c', c'', c''', p, p')` at local times `tau` [s]; see `lipm.evaluate_phase`."""
        if np.ndim(tau) == 0:
            return lipm.evaluate_phase_at(self.omega, *self._coeff_lists, float(tau))
        return lipm.evaluate_phase(self.omega, self.zmp_coeffs, self.com_coeffs, tau)
