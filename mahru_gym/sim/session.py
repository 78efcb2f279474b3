"""The walking loop as a step-able, seeded object: reference -> controller -> MuJoCo.

`WalkSession` owns one MuJoCo model/data pair and the Pinocchio model; `reset(reference, seed)`
starts a walk from the `home` keyframe; `step()` advances one control tick (IK, feed-forward,
`substeps` physics steps) and measures. An episode ends with a reason: the walk is over, the robot
fell, or the simulation diverged (never an exception out of `step`). The Gymnasium env wraps it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mahru_gym.control.ik import IkConfig
from mahru_gym.control.walker import ControlOutput, WalkingController
from mahru_gym.robot.convert import mj_qpos_to_pin
from mahru_gym.robot.model import (
    HOME_KEYFRAME,
    PELVIS_BODY,
    load_mujoco,
    load_pinocchio,
    robot_spec,
)
from mahru_gym.sim.config import SimConfig
from mahru_gym.sim.measure import FootWrenchSensors, ft_zmp, pelvis_pose
from mahru_gym.walking.reference import WalkingReference


@dataclass(frozen=True)
class Tick:
    """What one control tick measured (world frame)."""

    t: float  # time at the end of the tick [s]
    com: np.ndarray  # measured CoM (3,) [m]
    zmp: np.ndarray | None  # measured ZMP from the ankle F/T (2,) [m], None if airborne
    foot_fz: np.ndarray  # vertical ground loads (left, right) [N]
    pelvis: np.ndarray  # pelvis position (3,) [m]
    pelvis_yaw: float  # [rad]
    pelvis_tilt: float  # [rad]
    torque_ratio: float  # max |actuator force| / limit during the tick (<= 1: MuJoCo clips)
    torque_demand_ratio: float  # max |servo torque before clipping| / limit during the tick
    control: ControlOutput  # reference sample, IK, servo command used in the tick


class WalkSession:
    """A simulated MAHRU-R walking open loop on the paper's pattern.

    Args:
        config: rates and episode rules.
        scene: "flat" or "terrain".
    """

    def __init__(self, config: SimConfig | None = None, scene: str = "flat") -> None:
        self.config = config or SimConfig()
        self.model = load_mujoco(scene)
        self.model.opt.timestep = 1.0 / self.config.physics_hz
        self.data = mujoco.MjData(self.model)
        self.pin_model = load_pinocchio()
        self.spec = robot_spec(self.model)
        self.sensors = FootWrenchSensors.from_model(self.model)
        self.key_id = self.model.key(HOME_KEYFRAME).id
        self.root_body = self.model.body(PELVIS_BODY).id
        self.inv_torque_limit = 1.0 / self.spec.torque_limit  # actuators in joint (ctrl) order
        self.dt = 1.0 / self.config.control_hz
        self.controller: WalkingController | None = None
        self.t = 0.0
        self.done_reason: str | None = None

    def reset(
        self, reference: WalkingReference, seed: int | None = None, qpos_noise: float = 0.0
    ) -> Tick:
        """Start a walk at the `home` keyframe (joint noise of `qpos_noise` rad if asked)."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self.key_id)
        if qpos_noise > 0.0:
            rng = np.random.default_rng(seed)
            d.qpos[7:] += rng.uniform(-qpos_noise, qpos_noise, m.nq - 7)
        mujoco.mj_forward(m, d)
        cfg = self.config
        self.controller = WalkingController(
            reference,
            self.pin_model,
            self.spec,
            mj_qpos_to_pin(m.key_qpos[self.key_id]),
            IkConfig(iterations=cfg.ik_iterations),
            feedforward=bool(cfg.feedforward),
        )
        self.t = reference.generator.t_start
        self.done_reason = None
        return self._measure(self.controller.compute(self.t), 0.0, 0.0)

    @property
    def reference(self) -> WalkingReference:
        return self.controller.reference

    def step(
        self, com_offset: np.ndarray | None = None, ctrl_offset: np.ndarray | None = None
    ) -> Tick:
        """Advance one control tick; optional CoM-target offset (3,) [m] and servo-target offset
        (34,) [rad] (the residual-policy hooks; zero/None is the nominal gait, bit for bit)."""
        m, d, spec = self.model, self.data, self.spec
        out = self.controller.compute(self.t, com_offset)
        ctrl = out.ctrl if ctrl_offset is None else out.ctrl + ctrl_offset
        if not np.all(np.isfinite(ctrl)):  # never hand NaN to MuJoCo: end the episode instead
            self.done_reason = "diverged: non-finite servo command (IK or offsets)"
            return self._measure(out, 0.0, 0.0)
        d.ctrl[:] = ctrl
        ratio = demand = 0.0
        for _ in range(self.config.substeps):
            mujoco.mj_step(m, d)
            r = float(np.max(np.abs(d.actuator_force) * self.inv_torque_limit))
            ratio = max(ratio, r)
            if r >= 0.999:  # saturated: what the servos asked for before MuJoCo clipped it
                asked = spec.kp * (d.ctrl - d.actuator_length) - spec.kv * d.actuator_velocity
                r = float(np.max(np.abs(asked) * self.inv_torque_limit))
            demand = max(demand, r)
        self.t += self.dt
        tick = self._measure(out, ratio, demand)
        self.done_reason = self._check(tick)
        return tick

    def _measure(self, out: ControlOutput, ratio: float, demand: float) -> Tick:
        m, d = self.model, self.data
        zmp, fz = ft_zmp(m, d, self.sensors)
        pos, yaw, tilt = pelvis_pose(d, self.root_body)
        com = d.subtree_com[self.root_body].copy()
        return Tick(self.t, com, zmp, fz, pos, yaw, tilt, ratio, demand, out)

    def _check(self, tick: Tick) -> str | None:
        d, cfg = self.data, self.config
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return "diverged: non-finite state"
        for w in (
            mujoco.mjtWarning.mjWARN_BADQPOS,
            mujoco.mjtWarning.mjWARN_BADQVEL,
            mujoco.mjtWarning.mjWARN_BADQACC,
            mujoco.mjtWarning.mjWARN_BADCTRL,
        ):
            if d.warning[w].number > 0:  # MuJoCo has reset the state: the episode is over
                return f"diverged: MuJoCo warning {w.name}"
        if tick.pelvis[2] < cfg.fall_height_m:
            return f"fell: pelvis height {tick.pelvis[2]:.2f} m < {cfg.fall_height_m} m"
        if tick.pelvis_tilt > cfg.fall_tilt_rad:
            return f"fell: pelvis tilt {tick.pelvis_tilt:.2f} rad > {cfg.fall_tilt_rad} rad"
        ref = self.reference
        if ref.finished and self.t >= ref.t_final + cfg.tail_s:
            return "done"
        return None
