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
    """Gains of `ClassicStabilizer` (searched by `benchmarks/tune_stabilizer.py`).

    Attributes:
        k_dcm: CoM-target shift per metre of DCM error [m/m]; negative, because the stiff
            position servos realise the CoM target kinematically (a shift against the error
            moves the ZMP the right way).
        k_zmp_pitch, k_zmp_roll: ankle offset per metre of ZMP error [rad/m] (ankle torque
            feedback from the F/T ZMP).
        k_tilt: ankle offset per rad of torso tilt (gravity direction) [rad/rad].
    """

    k_dcm: float = -0.4
    k_zmp_pitch: float = 0.0
    k_zmp_roll: float = 0.0
    k_tilt: float = 0.0


class ClassicStabilizer(ResidualPolicy):
    """Hand-tuned classic feedback on the same observation and action space.

    - DCM (capture point) feedback on the CoM target: xi = c + c'/omega for the measured CoM
      (kinematic, relative to the stance sole) and the plan shifted by the last commanded
      offset dc_prev; dc = k_dcm (xi_meas - xi_plan - dc_prev).
    - ZMP / ankle-torque feedback from the ankle F/T ZMP: ankle offsets proportional to the
      measured minus planned ZMP, and to the torso tilt from the IMU.
    Everything in the stance-sole frame; the CoM offset is applied in the heading frame (the
    stance sole's yaw differs from the heading by at most half a turn step).
    """

    def __init__(self, env, gains: StabilizerGains | None = None) -> None:
        super().__init__(env)
        self.gains = gains or StabilizerGains()
        self.omega = float(np.sqrt(GRAVITY / self.com_height))

    def act(self, obs: np.ndarray) -> np.ndarray:
        L, g = self.layout, self.gains
        c_m, v_m = obs[L["com_meas"]][:2], obs[L["com_vel_meas"]][:2]
        c_p, v_p = obs[L["com_plan"]][:2], obs[L["com_vel_plan"]]
        # the CoM offset commanded last step is part of the reference the robot now follows
        dc_prev = obs[L["prev_action"]][0:2] * self.scales.com_m
        dcm_err = (c_m - c_p - dc_prev) + (v_m - v_p) / self.omega
        zmp_err = obs[L["zmp_meas"]] - obs[L["zmp_plan"]]
        grav = obs[L["gravity_imu"]]
        a = np.zeros(self.n_action)
        a[0:2] = g.k_dcm * dcm_err / self.scales.com_m
        # ankle pitch > 0 tips the foot toes-down (x forward): pushes the ZMP forward
        pitch = -g.k_zmp_pitch * zmp_err[0] + g.k_tilt * grav[0]
        roll = g.k_zmp_roll * zmp_err[1] + g.k_tilt * grav[1]
        a[[2, 4]] = pitch / self.scales.ankle_pitch_rad
        a[[3, 5]] = roll / self.scales.ankle_roll_rad
        return np.clip(a, -1.0, 1.0)
