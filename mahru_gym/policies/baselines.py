"""Baselines as policies: the zero residual (the nominal gait) and a classic stabilizer.

Both have SB3's `predict(obs, state=None, episode_start=None, deterministic=True) -> (action,
state)` for one observation (n,) or a batch (B, n), return float32 actions in [-1, 1], and read
the observation through the env's layout (`env.unwrapped.observation_layout`), so
`stable_baselines3.common.evaluation.evaluate_policy` works with each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mahru_gym.envs.observations import GRAVITY, ObservationLayout
from mahru_gym.policies.checks import before_lift_off, checked_observation, env_layout
from mahru_gym.policies.rows import batch_starts


class ResidualPolicy:
    """Base class: holds the layout and the action scales of an env."""

    def __init__(self, env) -> None:
        self.layout: ObservationLayout = env_layout(env, type(self).__name__)
        u = env.unwrapped
        self.n_action = len(self.layout.action_names)
        self._env = u
        self.com_height = u.gait.com_height

    @property
    def scales(self):
        """The env's action scales now (`ResidualScales`; `set_config` may change them between
        episodes)."""
        return self._env.scales

    def act(self, obs: np.ndarray) -> np.ndarray:  # one observation (n,)
        raise NotImplementedError

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = checked_observation(observation, self.layout.size)
        if obs.ndim == 1:
            return self.act(obs).astype(np.float32), state
        return np.stack([self.act(o) for o in obs]).astype(np.float32), state


class ZeroResidual(ResidualPolicy):
    """The nominal gait: always a zero residual."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(self.n_action)


@dataclass(frozen=True)
class StabilizerGains:
    """Gains of `ClassicStabilizer` (the defaults were searched by
    `benchmarks/tune_stabilizer.py` on the push scenario: flat, 0.2 m/s, 0.1 s torso pushes,
    gait phases 0.125 and 0.625, bisection tol 1 N s).

    Attributes:
        k_dcm: sagittal CoM-target shift per metre of (low-passed) DCM error [m/m]; negative,
            because the stiff position servos realise the CoM target kinematically (moving the
            body against the error accelerates it that way, which moves the ZMP the right way).
        k_dcm_y: the same, lateral [m/m] (None: equal to `k_dcm`).
        dcm_filter_hz: cut-off of a first-order low-pass on the DCM error used by `k_dcm`,
            `k_dcm_zmp` (0: unfiltered). The kinematic CoM velocity (encoder velocities and gyro)
            is noisy: unfiltered, k_dcm -0.1 lowered the lateral margin; at 5 Hz it helps.
        k_com: CoM-target shift per metre of CoM *position* error [m/m] (no velocity term).
        k_zmp_pitch, k_zmp_roll: ankle offset per metre of ZMP error [rad/m] (ankle-torque
            feedback from the F/T ZMP toward the desired ZMP); positive = negative feedback in
            the torque sense (an offset presses the sole edge the ZMP should move to).
        k_dcm_zmp: desired-ZMP shift per metre of DCM error [m/m] (the desired ZMP of the ankle
            feedback is the planned ZMP plus this times the DCM error).
        k_tilt: ankle roll offset per rad of torso tilt (gravity direction) [rad/rad]; -0.5 is
            best (in the gain search, `-v0` at its phases, +0.5 and +1 lowered every direction;
            in `-v1` at phases 0.125 and 0.625, 1 N s bisection, +0.5 lowered only the weak
            lateral side, 10 -> 8 N s; -1 falls unpushed). At -0.5 it rolls the
            ankles *with* a torso tilting sideways, keeping the soles flat under it (ankle
            compliance): the opposite sign of a textbook attitude loop, which would press the
            ZMP toward the tilt's side, is what the search found worse.
        k_tilt_pitch: the same for ankle pitch (None: equal to `k_tilt`); -0.5 cost 1-2 N s
            forward and backward, so 0.
        k_step: capture-point step adjustment (only in an env with `foothold_residual=True`):
            landing offset of the swing under way (or coming) per metre of the unfiltered DCM
            error, sagittal [m/m], stance-sole frame; offset = k_step (xi_meas - xi_plan -
            dc_prev), the DCM error of `ClassicStabilizer` (the plan shifted by the last CoM
            offset), so a push to the left moves the landing to the left.
        k_step_y: the same, lateral (None: equal to `k_step`).
        step_dead_band_m: dead band on the DCM error before `k_step` [m].
        step_latch: hold the largest offset of each swing (the plan re-plans the CoM toward
            a moved landing, which shrinks the measured error again).
        step_outward_only: only widening lateral offsets (no narrowing / cross-over steps).

    Search result: see `benchmarks/tune_stabilizer.py` and the README; in short the 6-D
    defaults beat the zero residual forward (20.6 vs 18.8 N s), backward (15.0 vs 14.1) and
    on the weak lateral side (10.3 vs 8.4) at the search phases; capture-point stepping on top
    does not add a margin larger than the bisection tolerance there. Searched again in the
    shipped `default`'s evaluation env (`tune_stabilizer.py --policy default`: sensor noise,
    the foothold residual, the default protocol's 32 cells), the best gains (`k_dcm_y` -0.3,
    `k_tilt` 0, `dcm_filter_hz` 10) gained 2.5 N s over the four directions' weakest cells
    there but 0.3 on held-out phases, and fall unpushed in the `obs_version` 0 envs, so these
    defaults stay (docs/EXPERIMENTS.md, "The stabilizer retuned in the evaluation env").
    """

    k_dcm: float = -0.1
    k_dcm_y: float | None = None
    k_zmp_pitch: float = 0.0
    k_zmp_roll: float = 0.0
    k_dcm_zmp: float = 0.0
    k_tilt: float = -0.5
    k_tilt_pitch: float | None = 0.0
    k_com: float = 0.0
    dcm_filter_hz: float = 5.0
    k_step: float = 0.0
    k_step_y: float | None = 0.3
    step_dead_band_m: float = 0.0
    step_latch: bool = False
    step_outward_only: bool = False


def lean_gravity_xy(pitch: float, roll: float) -> np.ndarray:
    """The (x, y) of the unit gravity direction in the pelvis frame of an upright robot whose
    pelvis is turned by `Ry(pitch) Rx(roll)` in its heading frame (the torso residual's lean,
    `control.walker.pelvis_rotation`) [rad]: `(sin pitch, -cos pitch sin roll)`; the IMU reads
    this much without any tilt of the robot."""
    return np.array([math.sin(pitch), -math.cos(pitch) * math.sin(roll)])


class ClassicStabilizer(ResidualPolicy):
    """Hand-tuned classic feedback on the same observation and action space.

    - DCM (capture point) feedback on the CoM target: xi = c + c'/omega (omega = sqrt(g/z_c))
      for the measured CoM (kinematic, relative to the stance sole) and the plan shifted by the
      last commanded offset dc_prev; dc = K lowpass(xi_meas - xi_plan - dc_prev) + k_com x
      (c_meas - c_plan - dc_prev), K = diag(k_dcm, k_dcm_y).
    - ZMP / ankle-torque feedback from the ankle F/T ZMP: ankle offsets proportional to the
      desired minus measured ZMP (desired = planned + k_dcm_zmp x DCM error), and to the torso
      tilt from the IMU. Both ankles get the same offsets. The tuned defaults
      (`StabilizerGains`) switch the ZMP terms off (`k_zmp_pitch = k_zmp_roll = k_dcm_zmp =
      0`): the default stabilizer is the DCM feedback on the CoM, the tilt feedback on the
      ankle roll (`k_tilt` -0.5, the value and sign the gain search found best) and, with the
      foothold residual, the lateral capture-point step. In an env with the torso residual
      the tilt is read relative to the commanded lean of the last action (`prev_action`,
      `lean_gravity_xy`), so a lean asked for by a residual on top is not fought as a tilt;
      the stabilizer itself does not lean (its torso actions are 0). `prev_action` is the
      action before the env's dead band and low-pass (and, with `obs_version` 0, the one
      before last), so with those the compensation is approximate, as `dc_prev` is.
    - With the foothold residual (`foothold_residual=True`): capture-point stepping, the
      landing of the swing under way (in double support, of the coming one) offset by
      diag(k_step, k_step_y) x (xi_meas - xi_plan - dc_prev), the unfiltered DCM error above,
      in the stance-sole frame (dead band, optional
      latch / outward-only), saturated by the action bound (foothold_scale_m) and the env's
      step limits.
    Everything in the stance-sole frame; the CoM offset is applied in the heading frame (the
    stance sole's yaw differs from the heading by at most half a turn step).

    Internal state (the DCM low-pass, the last single support, the latch): one for single
    observations (n,) and one per row of a batch (B, n) (a vector env's sub-envs, in a fixed
    order), kept apart as `policies.latch.LatchedLeanPolicy` keeps its latches: a batched call
    leaves a single-observation walk's state as it was. Each is reset by `predict(...,
    episode_start=True)` (SB3; per row in a batch) and at every step before the first lift-off
    (gait phase exactly 0: a `reset` and the first second of walking), so the DCM feedback runs
    unfiltered there and the low-pass starts at the first lift-off (unlike the lean latch and
    the disturbance gate, which reset on a `reset`'s own observation only; kept, as the baseline
    every shipped evaluation measured).

    Sign conventions (joint axes in `mahru_r.xml`, checked in simulation): ankle pitch about +y,
    > 0 turns the foot toes-down against the shank: it presses the toes (the ZMP moves forward
    at once) and, the sole being flat on the ground, tilts the body back. Ankle roll about +x,
    > 0 presses the right (-y) sole edge (the ZMP moves to -y) and tilts the body left. The
    gravity direction in the IMU frame has x > 0 when the torso leans forward and y > 0 when it
    leans left. The foothold offset: +y is a landing further left (checked: a left push moves
    the landing left).
    """

    stateful = True  # the DCM low-pass, the last single support, the step latch

    def __init__(self, env, gains: StabilizerGains | None = None) -> None:
        super().__init__(env)
        self.gains = gains or StabilizerGains()
        self.omega = float(np.sqrt(GRAVITY / self.com_height))
        self.dt = float(env.unwrapped.dt)
        g = self.gains
        self._k = np.array([g.k_dcm, g.k_dcm if g.k_dcm_y is None else g.k_dcm_y])
        self._k_step = np.array([g.k_step, g.k_step if g.k_step_y is None else g.k_step_y])
        names = self.layout.action_names
        i = names.index("torso_pitch") if "torso_pitch" in names else None
        self._torso = None if i is None else slice(i, i + 2)  # the torso actions, if any
        self._rows: dict = {}
        self.reset()

    def reset(self) -> None:
        """Forget the internal state (DCM low-pass, last single support, step latch) of single
        observations (a batch's rows: `predict`'s `episode_start`, or `reset_all`)."""
        self._filt, self._latch, self._latch_key, self._last_ssp = self._fresh()

    def reset_all(self) -> None:
        """Forget the internal state of single observations and of every batch row."""
        self.reset()
        self._rows.clear()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = checked_observation(observation, self.layout.size)
        if obs.ndim == 1:
            if episode_start is not None and bool(np.ravel(episode_start)[0]):
                self.reset()
            return self.act(obs).astype(np.float32), state
        starts = batch_starts(type(self).__name__, episode_start, len(obs))
        out = []
        # the rows' states pass through the attributes `act` reads; the single observation's
        # state is kept aside and put back (a batch does not move a single-observation walk)
        single = (self._filt, self._latch, self._latch_key, self._last_ssp)
        try:
            for b, o in enumerate(obs):  # one internal state per row (a vector env's sub-env)
                if b not in self._rows:
                    self._rows[b] = self._fresh()
                self._filt, self._latch, self._latch_key, self._last_ssp = self._rows[b]
                if bool(starts[b]):
                    self.reset()
                out.append(self.act(o))
                self._rows[b] = (self._filt, self._latch, self._latch_key, self._last_ssp)
        finally:
            self._filt, self._latch, self._latch_key, self._last_ssp = single
        return np.stack(out).astype(np.float32), state

    @staticmethod
    def _fresh():
        return (None, np.zeros(2), None, None)

    def act(self, obs: np.ndarray) -> np.ndarray:
        L, g = self.layout, self.gains
        if before_lift_off(obs[L["gait_phase"]]):  # a reset and the first second (class doc)
            self.reset()
        c_m, v_m = obs[L["com_meas"]][:2], obs[L["com_vel_meas"]][:2]
        c_p, v_p = obs[L["com_plan"]][:2], obs[L["com_vel_plan"]]
        dc_prev = obs[L["prev_action"]][0:2] * self.scales.com_m
        pos_err = c_m - c_p - dc_prev
        raw = pos_err + (v_m - v_p) / self.omega
        if g.dcm_filter_hz > 0:
            k = 1.0 - np.exp(-2 * np.pi * g.dcm_filter_hz * self.dt)
            self._filt = raw.copy() if self._filt is None else self._filt + k * (raw - self._filt)
            dcm_err = self._filt
        else:
            dcm_err = raw
        zmp_des = obs[L["zmp_plan"]] + g.k_dcm_zmp * dcm_err
        zmp_err = zmp_des - obs[L["zmp_meas"]]
        grav = obs[L["gravity_imu"]][:2]
        if self._torso is not None:  # a commanded lean of the upper body is not a tilt error
            pitch, roll = obs[L["prev_action"]][self._torso] * self.scales.torso_rad
            grav = grav - lean_gravity_xy(float(pitch), float(roll))
        a = np.zeros(self.n_action)
        a[0:2] = (self._k * dcm_err + g.k_com * pos_err) / self.scales.com_m
        k_tp = g.k_tilt if g.k_tilt_pitch is None else g.k_tilt_pitch
        pitch = g.k_zmp_pitch * zmp_err[0] + k_tp * grav[0]
        roll = -g.k_zmp_roll * zmp_err[1] - g.k_tilt * grav[1]
        a[[2, 4]] = pitch / self.scales.ankle_pitch_rad
        a[[3, 5]] = roll / self.scales.ankle_roll_rad
        if "foothold_x" in self.layout.action_names:
            sup = int(np.argmax(obs[L["support"]]))  # 0 double, 1 left, 2 right (planned)
            if sup != 0:
                self._last_ssp = sup
                swing = "right" if sup == 1 else "left"
            elif self._last_ssp is not None:  # the coming swing: the last stance foot
                swing = "left" if self._last_ssp == 1 else "right"
            else:
                swing = None
            e = raw
            db = g.step_dead_band_m
            e = np.sign(e) * np.maximum(np.abs(e) - db, 0.0)
            off = self._k_step * e
            if g.step_outward_only and swing is not None:
                off[1] = max(off[1], 0.0) if swing == "left" else min(off[1], 0.0)
            if g.step_latch:
                if swing != self._latch_key:
                    self._latch_key = swing
                    self._latch = np.zeros(2)
                big = np.abs(off) > np.abs(self._latch)
                self._latch = np.where(big, off, self._latch)
                off = self._latch
            a[6:8] = off / self.scales.foothold_m
        return np.clip(a, -1.0, 1.0)
