"""Baselines as policies: the zero residual (the nominal gait) and a classic stabilizer.

Both have SB3's `predict(obs, state=None, episode_start=None, deterministic=True) -> (action,
state)` for one observation (n,) or a batch (B, n), return float32 actions in [-1, 1], and read
the observation through the env's layout (`env.unwrapped.observation_layout`), so
`stable_baselines3.common.evaluation.evaluate_policy` works with each.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mahru_gym.envs.observations import GRAVITY, ObservationLayout


class ResidualPolicy:
    """Base class: holds the layout and the action scales of an env."""

    def __init__(self, env) -> None:
        u = env.unwrapped
        self.layout: ObservationLayout = u.observation_layout
        self.n_action = len(self.layout.action_names)
        self.scales = u.scales
        self.com_height = u.gait.com_height

    def act(self, obs: np.ndarray) -> np.ndarray:  # one observation (n,)
        raise NotImplementedError

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float64)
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
    `benchmarks/tune_stabilizer.py` on the push scenario, gait phases 0.125 and 0.625).

    Attributes:
        k_dcm: sagittal CoM-target shift per metre of DCM error [m/m]; negative, because the
            stiff position servos realise the CoM target kinematically (moving the body against
            the error accelerates it that way, which moves the ZMP the right way).
        k_dcm_y: the same, lateral [m/m] (None: equal to `k_dcm`).
        k_zmp_pitch, k_zmp_roll: ankle offset per metre of ZMP error [rad/m] (ankle-torque
            feedback from the F/T ZMP toward the desired ZMP); positive = negative feedback in
            the torque sense (an offset presses the sole edge the ZMP should move to).
        k_dcm_zmp: desired-ZMP shift per metre of DCM error [m/m] (the desired ZMP of the ankle
            feedback is the planned ZMP plus this times the DCM error).
        k_tilt: ankle offset per rad of torso tilt (gravity direction) [rad/rad]; positive
            would rotate the body back toward upright quasi-statically, but the search found
            -0.5 best (+0.5 and +1 lowered every direction; -1 falls unpushed).

    Search result (flat, 0.2 m/s, 0.1 s pushes, phases 0.125/0.625, tol 1 N s): no searched set
    beats the zero residual's weakest direction (10.0 N s); these defaults reach 9.4 N s and
    track the unpushed straight walk as well as it. DCM feedback (k_dcm -0.1, -0.15) lowers
    the lateral margin (8.4, 7.5 N s); k_dcm -0.4 (the former default) falls unpushed.
    """

    k_dcm: float = 0.0
    k_dcm_y: float | None = None
    k_zmp_pitch: float = 0.0
    k_zmp_roll: float = 0.0
    k_dcm_zmp: float = 0.0
    k_tilt: float = -0.5


class ClassicStabilizer(ResidualPolicy):
    """Hand-tuned classic feedback on the same observation and action space.

    - DCM (capture point) feedback on the CoM target: xi = c + c'/omega for the measured CoM
      (kinematic, relative to the stance sole) and the plan shifted by the last commanded
      offset dc_prev; dc = K (xi_meas - xi_plan - dc_prev), K = diag(k_dcm, k_dcm_y).
    - ZMP / ankle-torque feedback from the ankle F/T ZMP: ankle offsets proportional to the
      desired minus measured ZMP (desired = planned + k_dcm_zmp x DCM error), and to the torso
      tilt from the IMU. Both ankles get the same offsets.
    Everything in the stance-sole frame; the CoM offset is applied in the heading frame (the
    stance sole's yaw differs from the heading by at most half a turn step).

    Sign conventions (joint axes in `mahru_r.xml`, checked in simulation): ankle pitch about +y,
    > 0 turns the foot toes-down against the shank: it presses the toes (the ZMP moves forward
    at once) and, the sole being flat on the ground, tilts the body back. Ankle roll about +x,
    > 0 presses the right (-y) sole edge (the ZMP moves to -y) and tilts the body left. The
    gravity direction in the IMU frame has x > 0 when the torso leans forward and y > 0 when it
    leans left.
    """

    def __init__(self, env, gains: StabilizerGains | None = None) -> None:
        super().__init__(env)
        self.gains = gains or StabilizerGains()
        self.omega = float(np.sqrt(GRAVITY / self.com_height))
        g = self.gains
        self._k = np.array([g.k_dcm, g.k_dcm if g.k_dcm_y is None else g.k_dcm_y])

    def act(self, obs: np.ndarray) -> np.ndarray:
        L, g = self.layout, self.gains
        c_m, v_m = obs[L["com_meas"]][:2], obs[L["com_vel_meas"]][:2]
        c_p, v_p = obs[L["com_plan"]][:2], obs[L["com_vel_plan"]]
        # the CoM offset commanded last step is part of the reference the robot now follows
        dc_prev = obs[L["prev_action"]][0:2] * self.scales.com_m
        dcm_err = (c_m - c_p - dc_prev) + (v_m - v_p) / self.omega
        zmp_des = obs[L["zmp_plan"]] + g.k_dcm_zmp * dcm_err
        zmp_err = zmp_des - obs[L["zmp_meas"]]  # where the ZMP should move to
        grav = obs[L["gravity_imu"]]
        a = np.zeros(self.n_action)
        a[0:2] = self._k * dcm_err / self.scales.com_m
        # pitch > 0 moves the ZMP forward and tilts the body back; roll > 0 moves the ZMP to
        # -y and tilts the body left (class docstring)
        pitch = g.k_zmp_pitch * zmp_err[0] + g.k_tilt * grav[0]
        roll = -g.k_zmp_roll * zmp_err[1] - g.k_tilt * grav[1]
        a[[2, 4]] = pitch / self.scales.ankle_pitch_rad
        a[[3, 5]] = roll / self.scales.ankle_roll_rad
        return np.clip(a, -1.0, 1.0)
