"""The scripted lean of the upper body after a push (the torso residual's hip strategy).

One profile, used by `benchmarks/torso_lever.py` (a lean on top of the nominal gait or a saved
policy) and by the privileged teacher of `training/distill.py` (`LeanTeacher`, which
`benchmarks/timing_rule.py` uses too): from the first policy step that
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


class LeanTeacher:
    """The privileged lean of `n` envs of a vector env, in torso-action units (`scale_rad`): the
    teacher of `training/distill.py` and the scripted lean of `benchmarks/timing_rule.py`.

    Call `lean(dt)` for the action of the coming step, then `observe(infos, dones)` with what
    that step returned. A push is seen at the first step end whose `info["push"]` is set (the
    env's push in force then); a new push (another start time) restarts the profile; an ended
    episode (`dones`, the vector env's auto-reset) forgets it.

    `source_scale_rad`: None for a source without the torso residual (its observation lacks
    the two torso previous-action entries, the last two; its label gains the lean's two dims);
    else the `torso_scale_rad` of a source that has it: its observation's torso entries are
    turned into its own units, and its label's torso dims are the lean while the profile acts
    (value > 0) and its own torso action, in this env's units (the same angles), otherwise.
    `roll_only`: only the roll is taught (the pitch stays the source's own, or 0 for a source
    without the torso residual). `lateral_only`: only a push within 60 degrees of sideways
    (|sin d| >= 0.5) starts the lean; any other push ends a lean in progress, so the labels of
    the others are the source's own. `additive`: while the profile acts, the taught dims are the
    source's own torso action plus the lean (clipped to [-1, 1]), not the lean alone (the same
    for a source without the torso residual, whose own is 0)."""

    def __init__(
        self,
        n: int,
        profile: LeanProfile,
        scale_rad: float,
        source_scale_rad: float | None = None,
        roll_only: bool = False,
        lateral_only: bool = False,
        additive: bool = False,
    ) -> None:
        self.profile, self.scale = profile, float(scale_rad)
        self.roll_only = bool(roll_only)
        self.lateral_only, self.additive = bool(lateral_only), bool(additive)
        self.source_scale = None if source_scale_rad is None else float(source_scale_rad)
        self.t = np.zeros(n)  # simulated time at the last step end [s]
        self.t0 = np.full(n, np.nan)  # when the push was first seen [s], nan: none
        self.start = np.full(n, np.nan)  # the push's start time (tells pushes apart) [s]
        self.peak = np.zeros((n, 2))  # (pitch, roll) at the hold [rad]

    def observe(self, infos, dones) -> None:
        for i, (info, done) in enumerate(zip(infos, dones, strict=True)):
            if done:
                self.t[i], self.t0[i], self.start[i] = 0.0, np.nan, np.nan
                self.peak[i] = 0.0
                continue
            self.t[i] = info["sim_time"]
            push = info.get("push")
            if push is not None and push["start_s"] != self.start[i]:
                d = push["direction_rad"]
                self.start[i] = push["start_s"]
                if self.lateral_only and abs(math.sin(d)) < 0.5:  # not taught: the source's own
                    self.t0[i], self.peak[i] = np.nan, 0.0
                else:
                    self.t0[i], self.peak[i] = self.t[i], self.profile.lean(d, push["impulse_ns"])

    def _profile(self, dt: float) -> np.ndarray:
        """(n,) the profile's value at the coming step's end, 0 where no push was seen."""
        out = np.zeros(len(self.t))
        for i in np.flatnonzero(~np.isnan(self.t0)):
            out[i] = self.profile.value(self.t[i] + dt - self.t0[i])
        return out

    def lean(self, dt: float, value: np.ndarray | None = None) -> np.ndarray:
        """(n, 2) torso actions for the coming step: the profile's value at its end (the env
        ramps to the action over the step); `value`: that value (`_profile(dt)`) if known."""
        value = self._profile(dt) if value is None else value
        return self.peak * value[:, None] / self.scale

    def source_obs(self, obs: np.ndarray) -> np.ndarray:
        """The source's observation: without the two torso previous-action entries, or with
        them in the source's units."""
        if self.source_scale is None:
            return obs[:, :-2]
        out = np.array(obs, dtype=np.float64)
        out[:, -2:] *= self.scale / self.source_scale
        return out

    def label(self, base: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The teacher's actions (n, this env's) for the source's `base` actions, and where
        the lean is taught (|lean| > 0.05 in action units)."""
        value = self._profile(dt)
        lean = self.lean(dt, value)
        if self.source_scale is None:
            if self.roll_only:
                lean[:, 0] = 0.0
            label = np.concatenate([base, lean], axis=1).astype(np.float32)
        else:
            label = np.array(base, dtype=np.float64)
            own = label[:, -2:] * (self.source_scale / self.scale)
            acting = (value > 0.0)[:, None] & np.array([not self.roll_only, True])
            leaned = np.clip(own + lean, -1.0, 1.0) if self.additive else lean
            label[:, -2:] = np.where(acting, leaned, own)
            taught = lean[:, 1:] if self.roll_only else lean
            return label.astype(np.float32), np.abs(taught).max(axis=1) > 0.05
        return label, np.abs(label[:, -2:]).max(axis=1) > 0.05
