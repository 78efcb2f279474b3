"""A walk's log and its metrics (the numbers `python -m mahru_gym.walk --json` writes)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mahru_gym.sim.session import Tick
from mahru_gym.walking.footsteps import Footstep, wrap_angle
from mahru_gym.walking.phase import Support
from mahru_gym.walking.support import signed_distance_outside, support_polygon


@dataclass
class WalkLog:
    """Per-tick records of a simulated walk (lists while recording; `arrays()` at the end).

    Measurements are taken at the end of each tick and compared with the reference at that
    same time (`Tick.reference`).
    """

    t: list = field(default_factory=list)
    com: list = field(default_factory=list)
    com_ref: list = field(default_factory=list)
    zmp: list = field(default_factory=list)
    zmp_ref: list = field(default_factory=list)
    support: list = field(default_factory=list)
    left_ref: list = field(default_factory=list)
    right_ref: list = field(default_factory=list)
    pelvis: list = field(default_factory=list)
    pelvis_yaw: list = field(default_factory=list)
    torque_ratio: list = field(default_factory=list)
    torque_demand_ratio: list = field(default_factory=list)
    ik_residual: list = field(default_factory=list)
    ik_limited: list = field(default_factory=list)
    reason: str | None = None

    def record(self, tick: Tick) -> None:
        """Log one tick against the reference sampled at the same instant (`tick.reference`)."""
        s = tick.reference
        self.t.append(tick.t)
        self.com.append(tick.com)
        self.com_ref.append(s.com)
        self.zmp.append(tick.zmp if tick.zmp is not None else np.full(2, np.nan))
        self.zmp_ref.append(s.zmp)
        self.support.append(int(s.support))
        self.left_ref.append(s.left_foot)
        self.right_ref.append(s.right_foot)
        self.pelvis.append(tick.pelvis)
        self.pelvis_yaw.append(tick.pelvis_yaw)
        self.torque_ratio.append(tick.torque_ratio)
        self.torque_demand_ratio.append(tick.torque_demand_ratio)
        self.ik_residual.append(tick.control.ik.residual)
        self.ik_limited.append(tick.control.ik.limited)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.__dict__.items() if isinstance(v, list)}


def zmp_margins(log: dict[str, np.ndarray], foot_length: float, foot_width: float) -> np.ndarray:
    """Signed distance (M,) [m] of the measured ZMP outside the *planned* support polygon (the
    reference feet and support state; negative = inside). NaN where no ZMP was measured."""
    out = np.full(len(log["t"]), np.nan)
    for k, (z, sup, lf, rf) in enumerate(
        zip(log["zmp"], log["support"], log["left_ref"], log["right_ref"], strict=True)
    ):
        if np.any(np.isnan(z)):
            continue
        left = Footstep("left", lf[0], lf[1], lf[3])
        right = Footstep("right", rf[0], rf[1], rf[3])
        poly = support_polygon(left, right, Support(sup), foot_length, foot_width)
        out[k] = signed_distance_outside(z, poly)
    return out


def walk_metrics(
    log: dict[str, np.ndarray],
    final_zmp: np.ndarray,
    final_yaw: float,
    foot_size: tuple[float, float],
    fell: bool,
    reason: str | None,
) -> dict[str, float | bool | str | None]:
    """The walk's metrics, from the tick-end log (each measurement against the reference at the
    same time): `com_rms_error_m` / `com_max_error_m`, the horizontal distance of the simulated
    whole-body CoM from the pattern's CoM over every tick; `final_position_error_m`, the last
    CoM from `final_zmp` (the plan's final ZMP, the midpoint of the last two footholds, for a
    finished walk; the caller passes the reference CoM at the end for one that fell or ran out
    of time, so there it is the last tracking error, not a distance from the goal);
    `final_heading_error_rad`, the pelvis yaw from `final_yaw`; `zmp_inside_fraction` and
    `zmp_max_outside_m`, the measured (F/T) ZMP against the planned support polygon at the same
    instant (`zmp_margins`: negative inside; ticks without a loaded foot left out);
    `peak_torque_ratio`, the largest |actuator force| over its limit; the IK's clipped fraction
    and largest residual."""
    if len(log["t"]) == 0:
        raise ValueError("walk_metrics: the log is empty (no control tick was simulated)")
    com, ref = log["com"][:, :2], log["com_ref"][:, :2]
    margins = zmp_margins(log, *foot_size)
    valid = ~np.isnan(margins)
    zerr = log["zmp"] - log["zmp_ref"]
    zerr = zerr[~np.isnan(zerr).any(axis=1)]
    path = np.linalg.norm(np.diff(com, axis=0), axis=1).sum() if len(com) > 1 else 0.0
    return {
        "fell": bool(fell),
        "end_reason": reason,
        "duration_s": float(log["t"][-1] - log["t"][0]),
        "distance_m": float(np.linalg.norm(com[-1] - com[0])),
        "path_length_m": float(path),
        "final_position_error_m": float(np.linalg.norm(com[-1] - final_zmp)),
        "final_heading_error_rad": float(abs(wrap_angle(float(log["pelvis_yaw"][-1]) - final_yaw))),
        "com_rms_error_m": float(np.sqrt(np.mean(np.sum((com - ref) ** 2, axis=1)))),
        "com_max_error_m": float(np.max(np.linalg.norm(com - ref, axis=1))),
        "zmp_rms_error_m": float(np.sqrt(np.mean(np.sum(zerr**2, axis=1))))
        if len(zerr)
        else math.nan,
        "zmp_inside_fraction": float(np.mean(margins[valid] <= 0.0)) if valid.any() else 0.0,
        "zmp_max_outside_m": float(np.max(margins[valid])) if valid.any() else math.nan,
        "peak_torque_ratio": float(np.max(log["torque_ratio"])),
        "peak_torque_demand_ratio": float(np.max(log["torque_demand_ratio"])),
        "ik_limited_fraction": float(np.mean(log["ik_limited"])),
        "max_ik_residual": float(np.max(log["ik_residual"])),
    }
