"""The foothold residual: the policy moves the landing of the swing under way (in double
support, of the coming step) in the stance-sole frame. The planner clips the landing to its
step limits, the swing is retargeted with a quintic blend (`WalkingReference.retarget_swing`)
and later landings are planned from the moved one."""

from __future__ import annotations

import math

import numpy as np

from mahru_gym.errors import ConfigError
from mahru_gym.walking.phase import Support

MIN_BLEND = 0.1
"""The shortest blend of a moved landing into its swing [fraction of the swing]: the cutoff
must lie this far before the blend's end (at the end itself, a move on the last tick before the
cutoff was blended over 1e-14 of the swing: a 0.1 m jump of the foot target, 1e13 m/s)."""


def check_cutoff(cutoff: float, swing_end: float) -> None:
    """`ConfigError` unless `0 <= cutoff <= swing_end - MIN_BLEND` (`swing_end`: the swing
    fraction where its horizontal motion ends, `1 - swing_horizontal_delay`, in (0, 1])."""
    if not (0.0 < swing_end <= 1.0 and 0.0 <= cutoff <= swing_end - MIN_BLEND + 1e-12):
        # a landing moved past the blend's end could not be retargeted (the planner would keep
        # the moved landing while the swing went to the old one), and one moved just before it
        # would jump there
        raise ConfigError(
            f"foothold_cutoff = {cutoff}: must lie in [0, {swing_end - MIN_BLEND:.3g}], at least "
            f"{MIN_BLEND} of the swing before the swing fraction where its horizontal motion "
            f"ends (1 - swing_horizontal_delay = {swing_end:.3g}), so that a moved landing is "
            "blended in smoothly"
        )


class FootholdResidual:
    """Landing offsets relative to each step's *nominal* landing (the one planned before any
    offset), so an offset held over several policy steps does not accumulate.

    Args:
        cutoff: swing progress in [0, 1) after which the landing is no longer moved.
        swing_end: swing progress at which the horizontal swing motion ends (the blend's end).
    """

    def __init__(self, cutoff: float, swing_end: float) -> None:
        check_cutoff(cutoff, swing_end)
        self.cutoff, self.swing_end = cutoff, swing_end
        self._nominal: dict = {}  # landing index -> nominal Footstep, for one episode

    def apply(self, session, sample, offset_stance_m: np.ndarray) -> bool:
        """Move the landing to its nominal plus `offset_stance_m` (2,) [m] (stance-sole frame);
        `sample` is the reference sample of the current tick. Returns whether the planner clipped
        the landing. The first step's landing never moves (the walk's start plans it into the
        pattern: its ZMP way-point and the phase after it are emitted at once; the first movable
        landing is the second, from the double support before its swing), and nothing moves once
        the walk is stopping or over, past the cutoff, or when the landing is already there."""
        ref = session.reference
        planner = ref.generator.source
        i = sample.phase_index
        if i < 1 or ref.finished or planner.stopping:
            return False
        swinging = sample.support != Support.DOUBLE
        if swinging and sample.phase_progress >= self.cutoff:
            return False
        j = i // 2 if swinging else (i + 1) // 2
        if j != planner.committed:
            return False
        stance = ref.generator.placement(j - 1)
        if j not in self._nominal:
            self._nominal[j] = planner.get(j)
        nominal = self._nominal[j]
        cy, sy = math.cos(stance.yaw), math.sin(stance.yaw)
        ox, oy = offset_stance_m
        x = nominal.x + cy * ox - sy * oy
        y = nominal.y + sy * ox + cy * oy
        current = planner.get(j)
        if abs(x - current.x) < 1e-12 and abs(y - current.y) < 1e-12:
            return False
        used, clipped = planner.move_landing(j, x, y)
        delta = (used.x - current.x, used.y - current.y)
        if max(abs(delta[0]), abs(delta[1])) > 0.0:
            if swinging:
                ref.retarget_swing(session.t, delta, self.swing_end)
            elif ref.emitted_phase(2 * j) is not None:
                # the coming swing (phase 2j) was emitted by a sample ahead with the old
                # landing: blend it to the new one from its start, or the foot would jump there
                ref.retarget_coming_swing(2 * j, delta, self.swing_end)
        return clipped
