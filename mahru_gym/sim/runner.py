"""Run a whole walk in MuJoCo: optional online velocity-command schedule, video, metrics."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mahru_gym.errors import ConfigError
from mahru_gym.sim.config import MAX_WALK_S
from mahru_gym.sim.metrics import WalkLog, walk_metrics
from mahru_gym.sim.session import Ending, EndReason, WalkSession
from mahru_gym.walking.footsteps import FootstepList, mean_heading
from mahru_gym.walking.planner import VelocityFootstepPlanner
from mahru_gym.walking.reference import WalkingReference


@dataclass(frozen=True)
class CommandChange:
    """At time `t` [s]: new velocity command `(vx, vy, yaw_rate)`, or a stop request if None."""

    t: float
    command: tuple[float, float, float] | None


@dataclass
class WalkResult:
    log: dict[str, np.ndarray]
    metrics: dict
    frames: int = 0


def planned_duration(reference: WalkingReference) -> float | None:
    """Duration [s] from the first to the last phase of a walk whose footsteps are all known (a
    `FootstepList` source: first DSP, one SSP per landing, the DSPs between them, last DSP);
    None for an online source (a `VelocityFootstepPlanner`: its stop ends the walk)."""
    source = reference.generator.source
    if not isinstance(source, FootstepList):
        return None
    g, n = reference.gait, len(source.footsteps)
    steps = n * g.ssp_duration + (n - 1) * g.dsp_duration
    return g.first_dsp_duration + steps + g.last_dsp_duration


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def _finite_command(command) -> bool:
    try:
        return len(command) == 3 and all(_finite(c) for c in command)
    except TypeError:
        return False


def check_sole_limits(limits, spec) -> None:
    """The planner's sole size (`FootstepLimits.foot_length`, `foot_width`) must be the robot's
    (`RobotSpec`, read from the MJCF: one source of truth): a smaller one plans soles into each
    other. `ConfigError` naming the keys otherwise."""
    if (limits.foot_length, limits.foot_width) != (
        round(spec.foot_length_m, 9),
        round(spec.foot_width_m, 9),
    ):
        raise ConfigError(
            f"limits.foot_length/foot_width = {limits.foot_length}/{limits.foot_width} m differ "
            f"from the model's soles {spec.foot_length_m:.3f}/{spec.foot_width_m:.3f} m (the "
            "MJCF's); allowed: the model's"
        )


def check_walk(
    reference: WalkingReference,
    schedule: Sequence[CommandChange] = (),
    max_s: float = MAX_WALK_S,
) -> list[CommandChange]:
    """Check a walk before simulating it; returns the schedule sorted by time.

    Every change must be at a finite time in `[t_start, t_start + max_s]` (`t_start` the
    reference's start) with a command of 3 finite numbers or None (stop), no command may follow
    the stop, a schedule needs a `VelocityFootstepPlanner` source, and a footstep walk must last
    at most `max_s` (`planned_duration`).

    Raises:
        ConfigError: naming the change (`schedule[i]`, in the order given) or the duration.
    """
    if not (_finite(max_s) and 0 < float(max_s) <= MAX_WALK_S):
        raise ConfigError(f"max_s = {max_s!r} is out of range; allowed (0, {MAX_WALK_S:g}] s")
    planner = reference.generator.source
    if schedule and not isinstance(planner, VelocityFootstepPlanner):
        raise ConfigError(
            "schedule: a command schedule needs a velocity reference (VelocityFootstepPlanner "
            f"footstep source), got a {type(planner).__name__}"
        )
    t0 = reference.generator.t_start
    for i, c in enumerate(schedule):
        if not isinstance(c, CommandChange):
            raise ConfigError(f"schedule[{i}]: expected a CommandChange, got {c!r}")
        if not (_finite(c.t) and t0 <= float(c.t) <= t0 + max_s):
            raise ConfigError(
                f"schedule[{i}].t = {c.t!r} s is out of range; allowed [{t0:g}, {t0 + max_s:g}] s "
                f"(the walk may last at most max_s = {max_s:g} s)"
            )
        if c.command is not None and not _finite_command(c.command):
            raise ConfigError(
                f"schedule[{i}].command = {c.command!r}: expected 3 finite numbers "
                "(vx [m/s], vy [m/s], yaw_rate [rad/s]) or None (stop)"
            )
    pending = sorted(schedule, key=lambda c: c.t)
    stops = [c.t for c in pending if c.command is None]
    if stops and any(c.command is not None and c.t > stops[0] for c in pending):
        raise ConfigError("schedule: no velocity command may follow the stop request")
    duration = planned_duration(reference)
    if duration is not None and duration > max_s + 1e-9:
        raise ConfigError(
            f"the walk lasts {duration:g} s ({len(planner.footsteps)} footsteps); allowed at "
            f"most {max_s:g} s (MAX_WALK_S); plan fewer steps"
        )
    return pending


def run_walk(
    session: WalkSession,
    reference: WalkingReference,
    schedule: Sequence[CommandChange] = (),
    recorder=None,
    max_s: float = MAX_WALK_S,
    seed: int | None = None,
) -> WalkResult:
    """Simulate `reference` until the walk ends (plus the session's tail), a fall or divergence.

    Args:
        schedule: online command changes, applied to the reference's `VelocityFootstepPlanner`.
        recorder: object with `maybe_capture(model, data, t)` (video), or None.
        max_s: the longest walk [s from the reference's start], at most `MAX_WALK_S`: the
            schedule's changes (its stop included) and the end of a footstep walk must come by
            then (`check_walk`, before anything is simulated); the closing steps after the stop
            and the session's tail are simulated beyond it. A walk never told to stop ends with
            `TIME_LIMIT` at `max_s`.

    Raises:
        ConfigError: for a schedule or walk that `check_walk` refuses (nothing simulated).
    """
    pending = check_walk(reference, schedule, max_s)
    planner = reference.generator.source
    gait = reference.gait
    open_ended = isinstance(planner, VelocityFootstepPlanner) and not any(
        c.command is None for c in pending
    )
    t0 = reference.generator.t_start
    slack = (
        gait.first_dsp_duration
        + 4 * gait.step_duration
        + gait.last_dsp_duration
        + session.config.tail_s
        + 1.0
    )
    t_limit = t0 + max_s + (0.0 if open_ended else slack)
    clipped = []
    log = WalkLog()
    tick = session.reset(reference, seed=seed)
    while session.end is None and session.t < t_limit - 1e-9:
        # a change at time T reaches the reference before it is sampled at the first tick end
        # >= T (the session samples the reference once per tick, at the tick's end)
        while pending and session.t + session.dt >= pending[0].t - 1e-9:
            change = pending.pop(0)
            if change.command is None:
                planner.request_stop()
            else:
                used = planner.set_command(*change.command)
                if planner.clipped:
                    clipped.append(
                        {"t": change.t, "asked": list(change.command), "used": list(used)}
                    )
        tick = session.step()
        log.record(tick)
        if recorder is not None:
            recorder.maybe_capture(session.model, session.data, session.t)
    ending = session.end or Ending(EndReason.TIME_LIMIT, f"{session.t - t0:g} s")
    gen = reference.generator
    feet = gen.footholds()
    last_two = feet[-2:]
    final_yaw = mean_heading(last_two[1].yaw, last_two[0].yaw)
    final_zmp = gen.final_zmp() if gen.finished else tick.control.sample.com[:2]
    arrays = log.arrays()
    spec = session.spec
    metrics = walk_metrics(
        arrays,
        final_zmp,
        final_yaw,
        (spec.foot_length_m, spec.foot_width_m),
        fell=ending.reason.is_failure,
        reason=str(ending),
    )
    if isinstance(planner, VelocityFootstepPlanner):
        metrics["clipped_commands"] = clipped
        metrics["clipped_steps"] = planner.clipped_landings  # of the walk's own landings
    return WalkResult(arrays, metrics, getattr(recorder, "frames", 0))
