"""The walking reference: the pattern and the footholds sampled at any time and rate.

`WalkingReference` wraps a `PatternGenerator` and extends it lazily, so it can be stepped by a
controller at its own rate; after the last phase it holds the final rest state
(`p = c = P_N`, zero velocity), an exact LIPM equilibrium. `sample` (one time, a controller tick)
uses the float-arithmetic paths `Phase.evaluate(float)` and `swing.swing_at`; `sample_arrays`
(many times) evaluates each phase once over all its times. Both give the same numbers.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from mahru_gym.errors import PlanningError
from mahru_gym.frozen import filled
from mahru_gym.walking.generator import PatternGenerator
from mahru_gym.walking.phase import Phase, Support
from mahru_gym.walking.retarget import SwingChange, correction, correction_floats
from mahru_gym.walking.swing import swing_at, swing_at_floats, swing_trajectory


@dataclass(frozen=True)
class ReferenceSample:
    """Reference at time `t` [s]; world frame; feet as `[x, y, z, yaw]` of the sole centres.

    Attributes:
        com, com_vel, com_acc: CoM position (3,) [m], velocity [m/s], acceleration [m/s^2]
            (z is the constant CoM height).
        zmp, zmp_vel: ZMP (2,) [m] and its velocity (2,) [m/s].
        left_foot, right_foot: (4,) sole poses; `*_vel`, `*_acc` their derivatives. The yaw
            of a sole at rest is its foothold's, in (-pi, pi]; a swinging sole's runs from its
            lift-off yaw the short way to the landing's, so where a turn passes +-pi it may end
            2 pi from the landing's value, which the next phase holds (the same orientation;
            the walking CLI's files unwrap it over time).
        support: `Support` (0 double, 1 left, 2 right).
        phase_index: phase number i (0 before the walk, N+1 after it).
        phase_progress: `tau / dT` in [0, 1].
    """

    t: float
    com: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    zmp: np.ndarray
    zmp_vel: np.ndarray
    left_foot: np.ndarray
    left_foot_vel: np.ndarray
    left_foot_acc: np.ndarray
    right_foot: np.ndarray
    right_foot_vel: np.ndarray
    right_foot_acc: np.ndarray
    support: Support
    phase_index: int
    phase_progress: float


ARRAY_FIELDS = (
    "com",
    "com_vel",
    "com_acc",
    "zmp",
    "zmp_vel",
    "left_foot",
    "left_foot_vel",
    "left_foot_acc",
    "right_foot",
    "right_foot_vel",
    "right_foot_acc",
)


_RATE_ONE = ("com_vel", "zmp_vel", "left_foot_vel", "right_foot_vel")
_RATE_TWO = ("com_acc", "left_foot_acc", "right_foot_acc")


def at_rate(s: ReferenceSample, rate: float) -> ReferenceSample:
    """The sample `s` as seen by a clock on which the reference runs `rate` times as fast (a
    playback rate, constant over the sample's tick): the same positions, support and progress,
    velocities x `rate` and accelerations x `rate`^2 (the rate's own change is not included).
    `rate` 1 returns `s` itself."""
    if rate == 1.0:
        return s
    fields = dict(s.__dict__)
    for name in _RATE_ONE:
        fields[name] = s.__dict__[name] * rate
    r2 = rate * rate
    for name in _RATE_TWO:
        fields[name] = s.__dict__[name] * r2
    return filled(ReferenceSample, **fields)


def _check_time(t, where: str) -> None:
    """`PlanningError` unless `t` is a finite number (an infinite one would emit phases of a
    velocity walk forever, NaN would find the last phase emitted)."""
    try:
        finite = math.isfinite(t)
    except TypeError:  # a string, None
        finite = False
    if not finite:
        raise PlanningError(f"{where}: t = {t!r} is not a finite time [s]")


def sample_of_flat(a: np.ndarray, t: float, phase: Phase, progress: float) -> ReferenceSample:
    """A `ReferenceSample` of `phase` at time `t` [s] whose arrays are views of one flat (37,)
    array `a` (`_sample_in`'s order: CoM, its velocity, acceleration (3 each), ZMP, its
    velocity (2 each), each sole's pose, velocity, acceleration (4 each), left then right), set
    without the dataclass init (a controller reads one sample per tick)."""
    return filled(
        ReferenceSample,
        t=t,
        com=a[0:3],
        com_vel=a[3:6],
        com_acc=a[6:9],
        zmp=a[9:11],
        zmp_vel=a[11:13],
        left_foot=a[13:17],
        left_foot_vel=a[17:21],
        left_foot_acc=a[21:25],
        right_foot=a[25:29],
        right_foot_vel=a[29:33],
        right_foot_acc=a[33:37],
        support=phase.support,
        phase_index=phase.index,
        phase_progress=progress,
    )


class WalkingReference:
    """Samples a `PatternGenerator` at arbitrary times, emitting phases on demand."""

    def __init__(self, generator: PatternGenerator) -> None:
        self.generator = generator
        self.gait = generator.gait
        self._starts: list[float] = []
        self._changes: dict[int, list[SwingChange]] = {}  # phase index -> landing changes
        self._native: dict[int, tuple[np.ndarray, Phase]] = {}  # native_phase's cache
        # landing changes so far (`retarget_swing`, `retarget_coming_swing`): a sample taken
        # before a change is stale after it (`control.walker.HermiteTargets` re-samples)
        self.revision = 0

    @property
    def phases(self) -> list[Phase]:
        return self.generator.phases

    @property
    def finished(self) -> bool:
        """Whether the walk has ended (every phase emitted)."""
        return self.generator.finished

    @property
    def t_final(self) -> float | None:
        """End of the last phase `t_N` [s] once known."""
        return self.generator.t_end if self.generator.finished else None

    def _sync_starts(self) -> list[Phase]:
        ph = self.generator.phases
        if len(self._starts) < len(ph):
            self._starts.extend(p.t_start for p in ph[len(self._starts) :])
        return ph

    def phase_at(self, t: float) -> Phase | None:
        """The phase that holds time `t` [s] (emitted as needed), or None before the walk and
        after its last phase (where `sample` holds the rest state).

        Raises:
            PlanningError: `t` is not a finite number (as `sample`).
        """
        _check_time(t, "phase_at")
        return self._phase_at(t)

    def has_changes(self, phase: Phase) -> bool:
        """Whether a landing of `phase` moved in flight (`retarget_swing`): its samples then
        carry the retargeting correction, which `native_phase` does not."""
        return phase.index in self._changes

    def native_phase(self, phase: Phase) -> np.ndarray:
        """`phase` packed for the compiled control tick (`NativeIk.control`), cached per phase:
        (44,) `t_start`, `duration`, `omega`, support, swing side (0 none, 1 left, 2 right), the
        ZMP coefficients (5 x 2, row-major), the CoM coefficients (5 x 2), the soles
        `left_from`, `left_to`, `right_from`, `right_to` (x, y, z, yaw each), the gait's swing
        height, swing horizontal delay and CoM height."""
        cache = self._native
        packed = cache.get(phase.index)
        if packed is None or packed[1] is not phase:
            g = self.gait
            side = {None: 0.0, "left": 1.0, "right": 2.0}[phase.swing_side]
            feet = (phase.left_from, phase.left_to, phase.right_from, phase.right_to)
            arr = np.array(
                [phase.t_start, phase.duration, phase.omega, float(int(phase.support)), side]
                + np.asarray(phase.zmp_coeffs, dtype=float).ravel().tolist()
                + np.asarray(phase.com_coeffs, dtype=float).ravel().tolist()
                + [v for f in feet for v in (f.x, f.y, f.z, f.yaw)]
                + [g.swing_height, g.swing_horizontal_delay, g.com_height]
            )
            arr.flags.writeable = False  # the cache's own array
            packed = cache[phase.index] = (arr, phase)
        return packed[0]

    def _phase_at(self, t: float) -> Phase | None:
        self.generator.extend_to(t)
        ph = self._sync_starts()
        if not ph or t < ph[0].t_start or t >= self.generator.t_end:
            return None
        return ph[bisect.bisect_right(self._starts, t) - 1]

    def _feet(self, phase: Phase, tau: np.ndarray | float) -> dict[str, np.ndarray]:
        """Both soles' `[x, y, z, yaw]` with velocity and acceleration at local time(s) `tau`:
        (4,) each for a float (the float path `swing_at`), (M, 4) for an array."""
        scalar = np.ndim(tau) == 0
        swing_fn = swing_at if scalar else swing_trajectory
        out = {}
        for side in ("left", "right"):
            fr = phase.left_from if side == "left" else phase.right_from
            if phase.swing_side == side:
                to = phase.left_to if side == "left" else phase.right_to
                pos, vel, acc = swing_fn(
                    fr.pose4(),
                    to.pose4(),
                    tau / phase.duration,
                    phase.duration,
                    self.gait.swing_height,
                    self.gait.swing_horizontal_delay,
                )
            else:
                pos = fr.pose4() if scalar else np.tile(fr.pose4(), (len(tau), 1))
                vel, acc = np.zeros_like(pos), np.zeros_like(pos)
            out[f"{side}_foot"], out[f"{side}_foot_vel"], out[f"{side}_foot_acc"] = pos, vel, acc
        return out

    def _rest(self, t: float, before: bool) -> tuple[dict[str, np.ndarray], Support, int]:
        """Hold state before the first or after the last phase."""
        g = self.generator
        phase = g.phases[0] if before else g.phases[-1]
        tau = 0.0 if before else phase.duration
        c, cd, cdd, _, p, pd = phase.evaluate(tau)
        vals = self._feet(phase, tau)
        vals.update(com=c, com_vel=cd * 0, com_acc=cdd * 0, zmp=p, zmp_vel=pd * 0)
        idx = 0 if before else phase.index + 1
        return vals, Support.DOUBLE, idx

    def sample(self, t: float) -> ReferenceSample:
        """The reference at time `t` [s] (any finite time; phases are emitted as needed).

        Raises:
            PlanningError: `t` is not a finite number (an infinite one would emit phases of a
                velocity walk forever).
        """
        _check_time(t, "sample")
        phase = self._phase_at(t)
        if phase is not None:
            out = self._sample_in(phase, t)
            if phase.index in self._changes:  # a landing moved in flight (foothold residual)
                self._apply_changes(phase, t - phase.t_start, out.__dict__)
            return out
        before = not self.generator.phases or t < self.generator.phases[0].t_start
        if not before and not self.generator.finished:
            raise RuntimeError("pattern does not cover t (generator did not extend)")
        if not self.generator.phases:
            self.generator.emit_next()
        vals, support, idx = self._rest(t, before)
        progress = 0.0 if before else 1.0
        z = self.gait.com_height
        vals["com"] = np.array([*vals["com"], z])
        vals["com_vel"] = np.array([*vals["com_vel"], 0.0])
        vals["com_acc"] = np.array([*vals["com_acc"], 0.0])
        return ReferenceSample(
            t=t, support=Support(support), phase_index=idx, phase_progress=float(progress), **vals
        )

    def _sample_in(self, phase: Phase, t: float) -> ReferenceSample:
        """`sample` inside a phase: the same float expressions as `_feet` / `Phase.evaluate`,
        packed into one array (the fields are views of it) and set without the dataclass init
        (a controller reads one sample per tick)."""
        tau = t - phase.t_start
        cx, cy, vx, vy, ax, ay, px, py, pvx, pvy = phase.evaluate_floats(tau)
        z = self.gait.com_height
        flat = [cx, cy, z, vx, vy, 0.0, ax, ay, 0.0, px, py, pvx, pvy]
        swing = phase.swing_side
        for side in ("left", "right"):
            fr = phase.left_from if side == "left" else phase.right_from
            if swing == side:
                to = phase.left_to if side == "left" else phase.right_to
                pos, vel, acc = swing_at_floats(
                    fr.x,
                    fr.y,
                    fr.z,
                    fr.yaw,
                    (to.x, to.y, to.z, to.yaw),
                    tau / phase.duration,
                    phase.duration,
                    self.gait.swing_height,
                    self.gait.swing_horizontal_delay,
                )
                flat += pos
                flat += vel
                flat += acc
            else:
                flat += (fr.x, fr.y, fr.z, fr.yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        return sample_of_flat(np.array(flat), t, phase, tau / phase.duration)

    def retarget_swing(self, t: float, delta_xy, s_end: float) -> SwingChange:
        """Move the landing of the foot swinging at time `t` [s] by `delta_xy` (2,) [m] (world),
        blended in smoothly until swing fraction `s_end` (`retarget` module). The footstep source
        must move the landing by the same amount, so that the next phases start from it."""
        phase = self._phase_at(t)
        if phase is None or phase.swing_side is None:
            raise PlanningError(f"retarget_swing: no foot swings at t = {t:.3f} s")
        s0 = (t - phase.t_start) / phase.duration
        if not s0 < s_end <= 1.0:
            raise PlanningError(f"retarget_swing: swing fraction {s0:.2f} is past {s_end:.2f}")
        change = SwingChange(phase.index, phase.swing_side, s0, s_end, tuple(map(float, delta_xy)))
        self._changes.setdefault(phase.index, []).append(change)
        self.revision += 1
        return change

    def emitted_phase(self, index: int) -> Phase | None:
        """Phase `index` if the generator has emitted it already (a sample ahead emits phases
        early, e.g. the IK's solve one interval ahead), else None."""
        ph = self.generator.phases
        k = index - ph[0].index if ph else -1
        return ph[k] if 0 <= k < len(ph) and ph[k].index == index else None

    def retarget_coming_swing(self, index: int, delta_xy, s_end: float) -> SwingChange:
        """`retarget_swing` for the swing of phase `index`, emitted already but not started: a
        landing moved in the double support before it, after a sample ahead emitted the swing
        with the old landing. The blend then runs from the swing's start (fraction 0)."""
        phase = self.emitted_phase(index)
        if phase is None or phase.swing_side is None:
            raise PlanningError(f"retarget_coming_swing: phase {index} is no emitted swing")
        if not 0.0 < s_end <= 1.0:
            raise PlanningError(f"retarget_coming_swing: s_end = {s_end} is not in (0, 1]")
        change = SwingChange(index, phase.swing_side, 0.0, s_end, tuple(map(float, delta_xy)))
        self._changes.setdefault(index, []).append(change)
        self.revision += 1
        return change

    def _apply_changes(self, phase: Phase, tau, fields: dict) -> None:
        changes = self._changes[phase.index]
        side = changes[0].side
        if isinstance(tau, float):  # one tick: float arithmetic, the same numbers
            c = correction_floats(changes, tau / phase.duration, phase.duration)
            dp, dv, da = c[0:2], c[2:4], c[4:6]
        else:
            dp, dv, da = correction(changes, tau / phase.duration, phase.duration)
        for name, d in (("foot", dp), ("foot_vel", dv), ("foot_acc", da)):
            arr = fields[f"{side}_{name}"]
            arr[..., :2] = arr[..., :2] + d

    def sample_arrays(self, times: np.ndarray) -> dict[str, np.ndarray]:
        """Sample many times at once: a dict of arrays (M, ...) with the `ReferenceSample` fields
        plus `t` (M,), `support` (M,) int8, `phase_index` (M,) int32 (the values of `sample`)."""
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or len(times) == 0:
            raise PlanningError(f"times: expected a non-empty 1-D array, got shape {times.shape}")
        if not np.isfinite(times).all():
            k = int(np.flatnonzero(~np.isfinite(times))[0])
            raise PlanningError(f"times: times[{k}] = {times[k]} is not a finite time [s]")
        gen = self.generator
        gen.extend_to(float(times.max()))
        if not gen.phases:
            gen.emit_next()
        self._sync_starts()
        m = len(times)
        out: dict[str, np.ndarray] = {"t": times}
        width = {"com": 2, "com_vel": 2, "com_acc": 2, "zmp": 2, "zmp_vel": 2}
        for k in ARRAY_FIELDS:
            out[k] = np.empty((m, width.get(k, 4)))
        support = np.empty(m, dtype=np.int8)
        index = np.empty(m, dtype=np.int32)
        progress = np.empty(m)
        before = times < gen.phases[0].t_start
        after = times >= gen.t_end
        if after.any() and not gen.finished:
            raise RuntimeError("pattern does not cover t (generator did not extend)")
        for mask, is_before in ((before, True), (after, False)):
            if mask.any():
                vals, sup, idx = self._rest(0.0, is_before)
                for k, v in vals.items():
                    out[k][mask] = v
                support[mask], index[mask], progress[mask] = sup, idx, 0.0 if is_before else 1.0
        inside = np.flatnonzero(~before & ~after)
        which = np.searchsorted(np.asarray(self._starts), times[inside], side="right") - 1
        for k in np.unique(which):
            phase = gen.phases[k]
            sel = inside[which == k]
            tau = times[sel] - phase.t_start
            c, cd, cdd, _, p, pd = phase.evaluate(tau)
            vals = self._feet(phase, tau)
            vals.update(com=c, com_vel=cd, com_acc=cdd, zmp=p, zmp_vel=pd)
            if phase.index in self._changes:
                self._apply_changes(phase, tau, vals)
            for name, v in vals.items():
                out[name][sel] = v
            support[sel], index[sel] = phase.support, phase.index
            progress[sel] = tau / phase.duration
        z = np.full((m, 1), self.gait.com_height)
        out["com"] = np.hstack([out["com"], z])
        out["com_vel"] = np.hstack([out["com_vel"], 0 * z])
        out["com_acc"] = np.hstack([out["com_acc"], 0 * z])
        out["support"], out["phase_index"], out["phase_progress"] = support, index, progress
        return out
