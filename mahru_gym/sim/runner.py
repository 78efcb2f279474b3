"""Run a whole walk in MuJoCo: optional online velocity-command schedule, video, metrics."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mahru_gym.sim.metrics import WalkLog, walk_metrics
from mahru_gym.sim.session import Ending, EndReason, WalkSession
from mahru_gym.walking.footsteps import wrap_angle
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


def run_walk(
    session: WalkSession,
    reference: WalkingReference,
    schedule: Sequence[CommandChange] = (),
    recorder=None,
    max_s: float = 600.0,
    seed: int | None = None,
) -> WalkResult:
    """Simulate `reference` until the walk ends (plus the session's tail), a fall or divergence.

    Args:
        schedule: online command changes, applied to the reference's `VelocityFootstepPlanner`.
        recorder: object with `maybe_capture(model, data, t)` (video), or None.
    """
    planner = reference.generator.source
    if schedule and not isinstance(planner, VelocityFootstepPlanner):
        raise TypeError("a command schedule needs a VelocityFootstepPlanner footstep source")
    pending = sorted(schedule, key=lambda c: c.t)
    stops = [c.t for c in pending if c.command is None]
    if stops and any(c.command is not None and c.t > stops[0] for c in pending):
        raise ValueError("schedule: no velocity command may follow the stop request")
    clipped = []
    log = WalkLog()
    tick = session.reset(reference, seed=seed)
    while session.end is None and session.t < max_s:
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
    ending = session.end or Ending(EndReason.TIME_LIMIT, f"{max_s} s")
    gen = reference.generator
    feet = gen.footholds()
    last_two = feet[-2:]
    final_yaw = last_two[0].yaw + wrap_angle(last_two[1].yaw - last_two[0].yaw) / 2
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
        metrics["clipped_steps"] = planner.clipped_steps
    return WalkResult(arrays, metrics, getattr(recorder, "frames", 0))
