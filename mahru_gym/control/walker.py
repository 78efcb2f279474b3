"""The walking controller: reference sample -> whole-body IK -> torque feed-forward -> servo ctrl.

Open loop: it never reads the simulated robot's state. `compute(t)` returns the MuJoCo `ctrl`
vector of the position servos, `ctrl = q_ref + (kv qd_ref + tau_ff) / kp`, so that a servo with
stiffness kp and damping kv applies `kp (q_ref - q) + kv (qd_ref - qd) + tau_ff`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mahru_gym.control.feedforward import EPS as LOAD_EPS
from mahru_gym.control.feedforward import Feedforward, left_load_fraction
from mahru_gym.control.ik import IkConfig, IkResult, IkTargets, WholeBodyIK, rot_z
from mahru_gym.errors import ModelError
from mahru_gym.frozen import filled
from mahru_gym.robot.spec import RobotSpec
from mahru_gym.walking.footsteps import mean_heading
from mahru_gym.walking.phase import Phase
from mahru_gym.walking.reference import (
    ReferenceSample,
    WalkingReference,
    at_rate,
    sample_of_flat,
)


@dataclass(frozen=True)
class ControlOutput:
    """One control tick: servo command and what produced it."""

    ctrl: np.ndarray  # (34,) MuJoCo ctrl
    q_ref: np.ndarray  # (34,) joint targets [rad]
    qd_ref: np.ndarray  # (34,) [rad/s]
    tau_ff: np.ndarray  # (34,) [N m]
    ik: IkResult
    sample: ReferenceSample


def ik_targets(
    s: ReferenceSample,
    com_offset: np.ndarray | None = None,
    com_offset_vel: np.ndarray | None = None,
    com_offset_acc: np.ndarray | None = None,
    pelvis_offset: np.ndarray | None = None,
    pelvis_offset_rate: np.ndarray | None = None,
) -> IkTargets:
    """Task references from a reference sample, plus an optional CoM offset (3,) [m] with its
    velocity (3,) [m/s] and acceleration (3,) [m/s^2] (world frame), so that the IK's joint
    rates and the feed-forward see the motion the offset causes.

    The soles follow the footholds' yaw (flat ground); the pelvis is upright with the mean yaw
    of the two feet, or, with `pelvis_offset` = (pitch, roll) [rad] and its rates
    `pelvis_offset_rate` (2,) [rad/s] (angular accelerations 0: a linear ramp), turned by
    `R = Rz(yaw) Ry(pitch) Rx(roll)` (`pelvis_rotation`), with the exact angular velocity and
    acceleration of that product in the task rates.
    """
    lf, rf = s.left_foot, s.right_foot
    lv = s.left_foot_vel.tolist()
    rv = s.right_foot_vel.tolist()
    la = s.left_foot_acc.tolist()
    ra = s.right_foot_acc.tolist()
    cv, ca = s.com_vel.tolist(), s.com_acc.tolist()
    yaw_l, yaw_r = float(lf[3]), float(rf[3])
    yaw_p = mean_heading(yaw_l, yaw_r)
    # task order: CoM (3), left sole linear + angular (6), right sole (6), pelvis angular (3)
    xdot = np.array(
        [*cv, *lv[:3], 0.0, 0.0, lv[3], *rv[:3], 0.0, 0.0, rv[3], 0.0, 0.0, 0.5 * (lv[3] + rv[3])]
    )
    xddot = np.array(
        [*ca, *la[:3], 0.0, 0.0, la[3], *ra[:3], 0.0, 0.0, ra[3], 0.0, 0.0, 0.5 * (la[3] + ra[3])]
    )
    if com_offset_vel is not None:
        xdot[0:3] += com_offset_vel
    if com_offset_acc is not None:
        xddot[0:3] += com_offset_acc
    p_com = s.com if com_offset is None else s.com + com_offset
    if pelvis_offset is None:
        R_p = rot_z(yaw_p)
    else:
        yaw_rate = 0.5 * (lv[3] + rv[3])
        rate = (0.0, 0.0) if pelvis_offset_rate is None else pelvis_offset_rate
        R_p, w, wd = pelvis_rotation(yaw_p, yaw_rate, pelvis_offset, rate)
        xdot[15:18] += w
        xddot[15:18] += wd
    return IkTargets(p_com, lf[:3], rot_z(yaw_l), rf[:3], rot_z(yaw_r), R_p, xdot, xddot)


def pelvis_rotation(
    yaw: float, yaw_rate: float, offset, offset_rate
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pelvis orientation `R = Rz(yaw) Ry(pitch) Rx(roll)` for `offset` = (pitch, roll)
    [rad] about the heading frame's y axis, then the turned x axis, and the angular velocity
    and acceleration (3,) [rad/s, rad/s^2, world frame] that the offset's rates `offset_rate`
    (pitch rate, roll rate) add to the yaw's own (`yaw_rate` [rad/s]), for constant offset
    rates: `w = pitch' Rz e_y + roll' Rz Ry e_x`, differentiated with `d/dt (R e) = w_R x R e`.
    """
    pitch, roll = float(offset[0]), float(offset[1])
    dp, dr = float(offset_rate[0]), float(offset_rate[1])
    Rz = rot_z(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Rzy = Rz @ Ry
    e_y, e_x = Rz[:, 1], Rzy[:, 0]  # the pitch axis, the roll axis (world)
    w = dp * e_y + dr * e_x
    w_zy = np.array([0.0, 0.0, yaw_rate]) + dp * e_y  # the roll axis turns with yaw and pitch
    wd = dp * _cross(0.0, 0.0, float(yaw_rate), e_y) + dr * _cross(*(float(v) for v in w_zy), e_x)
    return Rzy @ Rx, w, wd


def _cross(a0: float, a1: float, a2: float, b) -> np.ndarray:
    """`np.cross((a0, a1, a2), b)` for a 3-vector `b`, bit for bit (the same products and
    differences), without its argument handling (about 37 us a call; two per control tick)."""
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


class NativeIk:
    """The compiled IK + feed-forward (`mahru_gym.native`) for one Pinocchio model and solver
    config: `WholeBodyIK.solve` and `Feedforward.torques` in one call. Building it costs about
    17 ms (the model crosses over serialised), so a session keeps one and hands it to
    each new `WalkingController`, which restarts it from its own start configuration.

    Raises:
        NativeError: the core is not built (the message names the build command).
        ModelError: the leg joints are not contiguous in q (the core reads them as one block).
    """

    def __init__(
        self, model: pin.Model, q_init: np.ndarray, config: IkConfig, feedforward: bool
    ) -> None:
        from mahru_gym import native

        mod = native.load()
        ik = WholeBodyIK(model, q_init, config)  # the frame ids and the joint limits
        if not isinstance(ik._leg_slice, slice):
            raise ModelError("the compiled IK needs the leg joints contiguous in q")
        self.model, self.config, self.feedforward = model, ik.config, bool(feedforward)
        self._core = mod.IkCore(
            model.saveToString(), ik.q, ik.fid_l, ik.fid_r, ik.fid_pelvis,
            ik._leg_slice.start, ik.q_lo, ik.q_hi, ik.config.iterations, ik.config.damping,
            ik.config.singular_ratio, self.feedforward, LOAD_EPS,
        )  # fmt: skip

    def reset(self, q: np.ndarray) -> None:
        """Restart the IK from configuration `q` (nq,)."""
        self._core.reset(np.asarray(q, dtype=float))

    def solve(self, t: IkTargets, alpha: float) -> tuple[IkResult, np.ndarray]:
        """`WholeBodyIK.solve(t)` and the joint torques of `Feedforward.torques` for the
        left-load fraction `alpha` (zeros without the feed-forward)."""
        q, v, a, residual, limited, tau = self._core.solve(
            t.p_com, t.p_lsole, t.R_lsole, t.p_rsole, t.R_rsole, t.R_pelvis, t.xdot, t.xddot,
            alpha,
        )  # fmt: skip
        return filled(IkResult, q=q, v=v, a=a, residual=residual, limited=limited), tau

    def set_servos(self, kp: np.ndarray, kv: np.ndarray) -> None:
        """The servos' stiffness and damping (34,) each, for `control`'s servo command."""
        self._core.set_servos(np.asarray(kp, dtype=float), np.asarray(kv, dtype=float))

    def control(self, phase: np.ndarray, t: float, rate: float, offsets: np.ndarray, pelvis: bool):
        """One tick in one compiled call: the sample of the phase (`WalkingReference
        .native_phase`) at time `t` [s] and playback rate `rate`, its IK targets with `offsets`
        (13: CoM offset, velocity, acceleration (3 each), pelvis pitch, roll and their rates,
        used if `pelvis`), the solve and the servo command: `(sample (37,), q, v, a, residual,
        limited, tau, ctrl)` (ik_core.cpp, `IkCore.control`)."""
        return self._core.control(phase, t, rate, offsets, pelvis)


class WalkingController:
    """Tracks reference samples (`WalkingReference.sample`) with the robot's position servos.

    Args:
        model: Pinocchio model of MAHRU-R.
        spec: the *nominal* robot's numbers (servo gains): the controller never reads the
            simulated (possibly randomized) model.
        q_home: Pinocchio configuration to start the IK from (bent knees).
        ik_config: IK settings.
        feedforward: add the inverse-dynamics torque feed-forward (essential: docs/METHOD.md
            §8, §13).
        native: a `NativeIk` of the same model, solver config and feed-forward switch, to
            solve in compiled code (restarted here from `q_home`); None: the Python path.
    """

    def __init__(
        self,
        model: pin.Model,
        spec: RobotSpec,
        q_home: np.ndarray,
        ik_config: IkConfig | None = None,
        feedforward: bool = True,
        native: NativeIk | None = None,
    ) -> None:
        self.model = model
        self.spec = spec
        self.ik = WholeBodyIK(model, q_home, ik_config)
        self.ff = Feedforward(model, self.ik.fid_l, self.ik.fid_r) if feedforward else None
        self.kp, self.kv = spec.kp, spec.kv
        if native is not None:
            mismatch = [
                name
                for name, ok in (
                    ("model", native.model is model),
                    ("ik_config", native.config == self.ik.config),
                    ("feedforward", native.feedforward == bool(feedforward)),
                )
                if not ok
            ]
            if mismatch:
                raise ValueError(f"native: its {mismatch[0]} differs from the controller's")
            native.reset(self.ik.q)
            native.set_servos(self.kp, self.kv)
        # with `native`, the Python `ik` and `ff` only supply the frame ids, limits and config:
        # the solution lives in the compiled core (`compute` returns it)
        self.native = native
        self._offsets = np.zeros(13)  # compute_in_phase's offsets, packed for the core

    def compute(
        self,
        s: ReferenceSample,
        com_offset: np.ndarray | None = None,
        com_offset_vel: np.ndarray | None = None,
        com_offset_acc: np.ndarray | None = None,
        pelvis_offset: np.ndarray | None = None,
        pelvis_offset_rate: np.ndarray | None = None,
    ) -> ControlOutput:
        """Servo command for the reference sample `s` (the caller samples the reference once per
        tick) and optional CoM and pelvis offsets with their rates (see `ik_targets`)."""
        targets = ik_targets(
            s, com_offset, com_offset_vel, com_offset_acc, pelvis_offset, pelvis_offset_rate
        )
        if self.native is not None:
            alpha = left_load_fraction(s.zmp, s.left_foot, s.right_foot, int(s.support))
            res, tau = self.native.solve(targets, alpha)
            q_ref, qd_ref = res.q[7:], res.v[6:]
            return _output(q_ref + (self.kv * qd_ref + tau) / self.kp, q_ref, qd_ref, tau, res, s)
        res = self.ik.solve(targets)
        q_ref, qd_ref = res.q[7:], res.v[6:]
        if self.ff is not None:
            alpha = left_load_fraction(s.zmp, s.left_foot, s.right_foot, int(s.support))
            jac = self.ik.task_jacobian  # at res.q: the IK's last kinematics
            tau = self.ff.torques(res.q, res.v, res.a, alpha, jac[3:9], jac[9:15])
        else:
            tau = np.zeros_like(q_ref)
        ctrl = q_ref + (self.kv * qd_ref + tau) / self.kp
        return ControlOutput(ctrl=ctrl, q_ref=q_ref, qd_ref=qd_ref, tau_ff=tau, ik=res, sample=s)

    def compute_in_phase(
        self,
        reference: WalkingReference,
        phase: Phase,
        t: float,
        rate: float,
        com_offset: np.ndarray | None = None,
        com_offset_vel: np.ndarray | None = None,
        com_offset_acc: np.ndarray | None = None,
        pelvis_offset: np.ndarray | None = None,
        pelvis_offset_rate: np.ndarray | None = None,
    ) -> ControlOutput:
        """`compute(at_rate(reference.sample(t), rate), ...)` in one compiled call (`native`
        only), for a time `t` [s] inside `phase` (`reference.phase_at(t)`) whose swing carries
        no landing change (`reference.has_changes`): the sample, the IK targets, the solve and
        the servo command in `NativeIk.control`, the same expressions (tests/test_native.py
        compares the two). Offsets None are zeros (the same numbers: x + 0 is x).

        Raises:
            ValueError: the controller has no compiled core, `t` lies outside `phase`, or the
                phase's swing carries a moved landing (whose correction the core leaves out).
        """
        if self.native is None:
            raise ValueError("compute_in_phase: the controller has no compiled core (native)")
        if not phase.t_start - 1e-9 <= t <= phase.t_end + 1e-9:  # (the phases' float seams)
            raise ValueError(
                f"compute_in_phase: t = {t!r} s is outside phase {phase.index} "
                f"[{phase.t_start:.6g}, {phase.t_end:.6g}) s"
            )
        if reference.has_changes(phase):
            raise ValueError(
                f"compute_in_phase: a landing of phase {phase.index} moved in flight; use "
                "compute(reference.sample(t))"
            )
        return self._in_phase(
            reference, phase, t, rate, com_offset, com_offset_vel, com_offset_acc,
            pelvis_offset, pelvis_offset_rate,
        )  # fmt: skip

    def _in_phase(
        self, reference, phase, t, rate, com_offset=None, com_offset_vel=None,
        com_offset_acc=None, pelvis_offset=None, pelvis_offset_rate=None,
    ) -> ControlOutput:  # fmt: skip
        """`compute_in_phase` past its checks (`compute_at` has made them)."""
        off = self._offsets
        off[:] = 0.0
        for k, v in enumerate((com_offset, com_offset_vel, com_offset_acc)):
            if v is not None:
                off[3 * k : 3 * k + 3] = v
        pelvis = pelvis_offset is not None
        if pelvis:
            off[9:11] = pelvis_offset
            if pelvis_offset_rate is not None:
                off[11:13] = pelvis_offset_rate
        flat, q, v, a, residual, limited, tau, ctrl = self.native.control(
            reference.native_phase(phase), t, rate, off, pelvis
        )
        sample = sample_of_flat(flat, t, phase, (t - phase.t_start) / phase.duration)
        res = filled(IkResult, q=q, v=v, a=a, residual=residual, limited=limited)
        return _output(ctrl, q[7:], v[6:], tau, res, sample)

    def compute_at(
        self, reference: WalkingReference, t: float, rate: float, *offsets
    ) -> ControlOutput:
        """The command for the reference at time `t` [s] played at `rate` (the offsets as
        `compute`'s): with `native`, inside a phase without a landing moved in flight, one
        compiled call (`compute_in_phase`'s, past its checks: `_in_phase`); elsewhere
        `compute(at_rate(reference.sample(t), rate), ...)`."""
        if self.native is not None:
            phase = reference.phase_at(t)
            if phase is not None and not reference.has_changes(phase):  # (t is inside it)
                return self._in_phase(reference, phase, t, rate, *offsets)
        return self.compute(at_rate(reference.sample(t), rate), *offsets)


def _output(ctrl, q_ref, qd_ref, tau_ff, ik, sample) -> ControlOutput:
    """A `ControlOutput` without the frozen dataclass's (slower) `__init__`."""
    return filled(
        ControlOutput, ctrl=ctrl, q_ref=q_ref, qd_ref=qd_ref, tau_ff=tau_ff, ik=ik, sample=sample
    )


class HermiteTargets:
    """Servo targets between IK solves: the controller solves every `every` control ticks, one
    solve interval ahead, and each tick reads a cubic Hermite curve through the last two
    solutions' joint positions and velocities (C1); the joint-rate targets and the torque
    feed-forward are linear between the solutions' (see `linear_rates`).

    A solve at tick time `t` is for the reference at the next solve time `t + every * dt` (the
    pattern is analytic, so the sample is known ahead). CoM and pelvis offsets given at that tick
    are used there; a tick between solves whose offsets (or their rates) differ from those of
    the last solve re-solves the segment's end with them and starts the curve afresh from the
    current targets (so an offset is never ignored; a policy that changes it every tick gets a
    solve every tick); so does a landing moved in flight since the sample ahead (the
    reference's `revision`), with the sample taken again. A tick reads the curve at its *end*
    (the session ramps the servo targets to it over the tick). The resulting `ControlOutput`
    carries the interpolated `q_ref`, `qd_ref`, `tau_ff` and `ctrl` at the tick's end, the
    reference sample there and the `IkResult` of the segment's end.

    Args:
        controller: the walking controller (its `compute` solves the knots).
        knot: the controller's output at time `t` (the first knot, e.g. at reset).
        t: its time [s]; dt: the control tick [s]; every: control ticks per solve.
    """

    # qd_ref linear between the solutions' joint velocities (True), or the Hermite curve's own
    # derivative (False): that one also feeds the ramp of a CoM-offset change into the servo
    # damping, and the robot fell 17-20 times (vs 5-6) in 1000 policy steps of random offsets
    linear_rates = True

    def __init__(
        self, controller: WalkingController, knot: ControlOutput, t: float, dt: float, every: int
    ) -> None:
        self.controller = controller
        self.dt, self.every = dt, every
        inv_kp = 1.0 / controller.kp
        self._kvkp = controller.kv * inv_kp
        self._inv_kp = inv_kp
        # rows: q0, T v0, q1, T v1, tau0, tau1, then kv/kp * (rows 0..3), tau0/kp, tau1/kp
        self._m = np.zeros((12, len(controller.kp)))
        self._tick = 0  # ticks since the last solve on the grid
        self._key = None
        self._end = knot  # the solution the curve ends at
        self._t1 = t
        self._t0, self._T = t, 1.0
        self._sample1 = knot.sample
        self._set_start(knot.q_ref, knot.qd_ref, knot.tau_ff)

    @property
    def t_end(self) -> float:
        """Time of the solve the current segment ends at [s]."""
        return self._t1

    @property
    def sample_end(self):
        """The reference sample at `t_end` (the one the segment's end was solved for)."""
        return self._sample1

    def _set_start(self, q, qd, tau) -> None:
        self._q0, self._qd0, self._tau0 = q, qd, tau

    def _set_segment(self, t0: float, end: ControlOutput) -> None:
        T = self._t1 - t0
        m = self._m
        m[0], m[1], m[2], m[3] = self._q0, T * self._qd0, end.q_ref, T * end.qd_ref
        m[4], m[5] = self._tau0, end.tau_ff
        np.multiply(m[0:4], self._kvkp, out=m[6:10])
        np.multiply(m[4:6], self._inv_kp, out=m[10:12])
        self._t0, self._T = t0, T
        self._end = end

    def _at(self, t: float) -> np.ndarray:
        """(4, n): q_ref, qd_ref, tau_ff, ctrl at time `t` of the current segment."""
        T = self._T
        s = (t - self._t0) / T
        s2 = s * s
        s3 = s2 * s
        h = [2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, 3 * s2 - 2 * s3, s3 - s2]
        if self.linear_rates:  # qd_ref: the solutions' joint velocities, linear in between
            dh = [0.0, (1.0 - s) / T, 0.0, s / T]
        else:  # qd_ref: the derivative of the Hermite curve
            dh = [
                (6 * s2 - 6 * s) / T,
                (3 * s2 - 4 * s + 1) / T,
                (6 * s - 6 * s2) / T,
                (3 * s2 - 2 * s) / T,
            ]
        z4 = [0.0, 0.0, 0.0, 0.0]
        w = np.array(
            [
                h + [0.0, 0.0] + z4 + [0.0, 0.0],
                dh + [0.0, 0.0] + z4 + [0.0, 0.0],
                z4 + [1.0 - s, s] + z4 + [0.0, 0.0],
                h + [0.0, 0.0] + dh + [1.0 - s, s],
            ]
        )
        return w @ self._m

    def output(
        self,
        t: float,
        reference,
        com_offset: np.ndarray | None = None,
        com_offset_vel: np.ndarray | None = None,
        com_offset_acc: np.ndarray | None = None,
        pelvis_offset: np.ndarray | None = None,
        pelvis_offset_rate: np.ndarray | None = None,
    ) -> ControlOutput:
        """The targets at the end `t + dt` of the tick starting at `t`, with the reference
        sample there; solves when the tick is on the solve grid or the CoM or pelvis offsets
        changed."""
        key = tuple(
            _ZERO3 if v is None else v.tolist()
            for v in (com_offset, com_offset_vel, com_offset_acc)
        ) + tuple(_ZERO2 if v is None else v.tolist() for v in (pelvis_offset, pelvis_offset_rate))
        revision = reference.revision  # a landing moved since the sample ahead
        key += (revision,)
        ctl = self.controller
        offsets = (com_offset, com_offset_vel, com_offset_acc, pelvis_offset, pelvis_offset_rate)
        if self._tick == 0:
            end = self._end
            self._set_start(end.q_ref, end.qd_ref, end.tau_ff)
            t1 = t
            for _ in range(self.every):  # the session's own accumulation of tick times
                t1 += self.dt
            self._t1 = t1
            self._sample1 = reference.sample(t1)
            self._set_segment(t, ctl.compute(self._sample1, *offsets))
        elif key != self._key:
            if revision != self._key[-1]:  # the sample ahead is stale (tick 0 set the key)
                self._sample1 = reference.sample(self._t1)
            q, qd, tau, _ = self._at(t)
            self._set_start(q, qd, tau)
            self._set_segment(t, ctl.compute(self._sample1, *offsets))
        self._key = key
        self._tick = (self._tick + 1) % self.every
        t_end = t + self.dt  # the session's own accumulation of tick times
        # the segment's last tick ends at the solve time: its sample is the one solved for
        sample = self._sample1 if self._tick == 0 else reference.sample(t_end)
        q, qd, tau, ctrl = self._at(self._t1 if self._tick == 0 else t_end)
        return _output(ctrl, q, qd, tau, self._end.ik, sample)


_ZERO3 = [0.0, 0.0, 0.0]
_ZERO2 = [0.0, 0.0]
