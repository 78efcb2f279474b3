"""MAHRU-R walking on the Hong et al. (2009) pattern, with residual ankle/CoM corrections.

## Description
The humanoid MAHRU-R (1.35 m, 50 kg) walks open loop on the analytical omni-directional walking
pattern generator of Hong, Oh, You & Oh (2009) (LIPM, quartic ZMP polynomials, weighted least
squares over future ZMP way-points, periodic / transient / steady step modules), tracked by a
whole-body CoM-Jacobian IK and a torque feed-forward (`docs/METHOD.md`). The policy adds
*residual* corrections: a horizontal CoM offset and ankle pitch/roll offsets (and, optionally,
a landing offset of the swinging foot, the pattern's playback rate and an upper-body rotation)
that keep the robot up under pushes, rough ground and model errors. A zero action is the
nominal gait, bit for bit.
The env is a thin layer over `mahru_gym.sim.session.WalkSession`: physics 1 kHz with the servo
targets ramped linearly inside MuJoCo; reference, IK and servo commands once per policy step at
`policy_hz` (default 50 Hz, a divisor of 200; below 50 Hz at the smallest multiple >= 50 Hz that
divides 1 kHz).

## Action space
`Box(-1, 1, (6,), float32)` (+2 with `foothold_residual=True`, +1 with `timing_residual=True`,
+2 with `torso_residual=True`, in this order), scaled by the `*_scale*` keys:

| index | name | meaning | at +1 (default) |
|---|---|---|---|
| 0 | `com_x` | CoM target offset, heading frame, forward | +0.03 m |
| 1 | `com_y` | CoM target offset, heading frame, left | +0.03 m |
| 2 | `left_ankle_pitch` | servo target offset | +0.1 rad |
| 3 | `left_ankle_roll` | servo target offset | +0.1 rad |
| 4 | `right_ankle_pitch` | servo target offset | +0.1 rad |
| 5 | `right_ankle_roll` | servo target offset | +0.1 rad |
| 6, 7 | `foothold_x`, `foothold_y` | landing offset of the swing, stance-sole frame | +0.1 m |
| next | `gait_rate` | pattern playback rate `1 + timing_scale a` (pattern s / simulated s) | 1.5 |
| last 2 | `torso_pitch`, `torso_roll` | pelvis orientation offset (lean forward, right) | 0.1 rad |

The gait rate runs the paper's pattern faster or slower (shorter or longer steps, the same
footholds and ZMP way-points; `WalkSession.step(time_rate=...)`); with it the IK solves every
control tick (at the default 50 Hz it does anyway, and a zero `gait_rate` is the paper's timing
bit for bit; at control rates above `ik_hz` it replaces the Hermite curve between solves: the
same gait within about 1e-5, at 2-4x the IK solves). Times in `info` and `episode_s` are
simulated time; `gait_phase` follows the pattern.

The CoM and torso offsets ramp linearly over each policy period (their velocities enter the IK
and the feed-forward). The torso offset turns the IK's pelvis-orientation task (the "hip
strategy": the upper body rotates about the hips while the CoM task holds the CoM); MAHRU-R has
no waist joint, so the legs realise it. Actions are clipped to [-1, 1]; with
`action_deadband = w > 0` they then pass a soft dead band (0 for |a| <= w, else
`sign(a) (|a| - w)`: small outputs are exactly the nominal gait), and with
`action_filter_hz > 0` a first-order low-pass, before the scales. A non-finite action ends the
episode (`failure = "diverged"`).

## Observation space
`Box(-OBS_BOUND, OBS_BOUND, (n,), float32)` (`OBS_BOUND` = 100: every entry is clipped there; a
diverging simulation's NaN reads 0, and the episode ends); the layout is
`env.unwrapped.observation_layout` (names, slices, units; `observation_layout.table()` prints
it). Only what the robot senses (pelvis IMU, leg encoders, ankle F/T, with optional noise and
bias) and the plan; positions and velocities are relative to the stance sole (measured robot vs
measured sole, plan vs planned sole).

## Rewards (`info["reward_terms"]`, their sum is the reward; weights `w_*`)
alive, com_tracking (exp kernel of the CoM error relative to the stance sole), velocity_tracking
(CoM velocity vs the plan's), upright (cos tilt), zmp_margin (measured ZMP inside the planned
support polygon, clipped margin), foot_slip (speed of loaded feet), action, action_rate, fall.

## Episode end
`terminated` on a fall (pelvis height < 0.45 m or tilt > 0.8 rad) or a diverging simulation
(non-finite state or action, MuJoCo warnings); `info["failure"]` names it ("fell", "diverged").
`truncated` at `episode_s` (computed from `episode_s` and `policy_hz`) or when a named walk
(`path=NAME`) is over. Stepping after the end raises `SessionError` (call `reset`).

## Info (every step)
`failure` (None or "fell"/"diverged"), `failure_detail`, `reward_terms`, `sim_time` [s],
`gait_phase` (0 at each right-foot lift-off, 0.5 at each left-foot lift-off, linear in time in
between; 0 before the first lift-off), `support` (0 double, 1 left, 2 right), `push` (None or
`force_n`, `duration_s`, `impulse_ns`, `direction_rad`, `start_s` of the push acting at the
step's end, or of one that began in the step, also one shorter than the step), `foothold_clipped`,
`command`, `calm` (a `calm_episode_prob` episode: no pushes, flat ground, nominal model).

## Arguments
Every key of `EnvConfig` (`configs/env.yaml`) is a keyword argument, e.g. `command=(vx, vy,
yaw_rate)` (None: drawn per episode; each component within the step limits,
`walking.planner.command_bounds`, e.g. vx in [-0.2, 0.3] m/s, or a `ConfigError`), `path`,
`pushes`, `terrain_amplitude_m`, `terrain_scale_m`, `terrain_cell_m`, `randomize`,
`sensor_noise`, `episode_s`, `foothold_residual`, `policy_hz`; plus `config` (an `EnvConfig`,
or the path of a sectioned YAML file) and `render_mode` ("rgb_array", "human").

## Version history (`obs_version`; the same physics, controller and reward in every version)
- v1 (`MahruWalk-v1`, `MahruWalkRobust-v1`, the default of `EnvConfig`): the observation senses
  what this docstring says. `prev_action` is the action just taken (clipped to [-1, 1], before
  the dead band and the action filter); `zmp_meas` is the ZMP of
  the sensed (noisy) ankle wrenches in the estimated frames, relative to the measured stance
  sole; the IMU tilt bias turns the orientation that the kinematic estimate uses (and
  `gravity_imu` follows from it); the reset's readings are those of the start pose with the
  servo targets set, before any contact force: the soles touch the floor at zero depth, so
  MuJoCo has no contact yet (the ankle F/T read about 48 N a foot, the accelerometer about
  0.72 g; from the first step on the walk's, about 250 N and 1 g); on a named walk `command`
  is the step command of the footstep in progress.
- v0 (`MahruWalk-v0`, `MahruWalkRobust-v0`): the first release's observation, on which the
  shipped policies were trained, kept bit for bit: `prev_action` the action before the one just
  applied, `zmp_meas` the simulator's noise-free F/T ZMP relative to the true stance sole, the
  tilt bias on `gravity_imu` only (to first order), the reset's readings from a forward pass
  before the servo targets were set, and on a named walk a `command` drawn at random.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from mahru_gym.config import finite_float, is_integer, short_repr
from mahru_gym.control.feedforward import left_load_fraction
from mahru_gym.control.residual import (
    ResidualScales,
    ctrl_offset,
    deadband,
    scale_action,
)
from mahru_gym.envs.config import (
    RENDER_MODES,
    EnvConfig,
    check_render_mode,
    env_config_over,
    make_env_config,
)
from mahru_gym.envs.foothold import FootholdResidual
from mahru_gym.envs.observations import (
    GRAVITY,
    OBS_BOUND,
    Estimator,
    NativeEstimator,
    ObservationLayout,
    add_sensor_noise,
    noise_draw,
    stance_side,
    tilt_quaternion,
)
from mahru_gym.envs.perturbations import PushQueue, Randomizer
from mahru_gym.envs.rendering import SceneView
from mahru_gym.envs.rewards import TERMS, RewardInputs, reward_terms
from mahru_gym.errors import ConfigError, SessionError
from mahru_gym.frozen import filled
from mahru_gym.robot.names import FOOT_GEOMS, TORSO_BODY
from mahru_gym.sim import terrain
from mahru_gym.sim.config import SimConfig
from mahru_gym.sim.runner import check_sole_limits
from mahru_gym.sim.sensors import SensorReader
from mahru_gym.sim.session import Ending, EndReason, WalkSession
from mahru_gym.walking.build import reference_for_velocity, reference_of_path
from mahru_gym.walking.config import FootstepLimits, GaitConfig
from mahru_gym.walking.footsteps import mean_heading
from mahru_gym.walking.paths import named_path, path_command
from mahru_gym.walking.phase import Support
from mahru_gym.walking.planner import check_command, command_bounds
from mahru_gym.walking.support import support_distance

FIELD_MARGIN_M = 1.0  # keep this far from the heightfield's edge
SLIP_LOAD_N = 50.0  # a foot carrying more than this counts for the slip (`_slip`)
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False  # shared by every tick: a zero CoM-offset acceleration


def _push_record(info: dict | None) -> dict | None:
    """A copy of the push queue's record of the last push (its force list too): what `info`
    and `last_push` hand out, so a caller that edits it leaves the env's own record alone."""
    return None if info is None else {**info, "force_n": list(info["force_n"])}


class MahruWalkEnv(gym.Env):
    __doc__ = __doc__

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(
        self,
        config: EnvConfig | str | Path | None = None,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        **kwargs: Any,
    ) -> None:
        self.config = env_config_over(config, **kwargs)
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.gait = GaitConfig()
        self.limits = FootstepLimits()
        self._set_scales(self.config)
        self._check_command_ranges(self.config)
        self._build_session()
        self._view = SceneView(width, height, has_terrain=self.scene == "terrain")
        self.dt = 1.0 / self.config.policy_hz
        self.metadata = {**self.metadata, "render_fps": int(round(self.config.policy_hz))}
        c = self.config
        self.observation_layout = ObservationLayout(
            c.foothold_residual, c.timing_residual, c.torso_residual
        )
        n_act = len(self.observation_layout.action_names)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        self.observation_space = gym.spaces.Box(
            -OBS_BOUND, OBS_BOUND, (self.observation_layout.size,), np.float32
        )
        self._started = False

    def set_config(self, **changes: Any) -> None:
        """Change config keys between episodes (a curriculum); they apply from the next reset
        (the action scales and the reward weights from the next step, and the random pushes
        from the next one drawn: an episode under way keeps the push it has drawn already, and
        the ones after it are drawn by the new keys). Keys that would change
        the scene, the spaces or the rates are refused, and the new values are checked as at
        construction (command ranges, the terrain's reach)."""
        fixed = {
            "foothold_residual",
            "timing_residual",
            "torso_residual",
            "policy_hz",
            "path",
            "terrain_cell_m",
            "obs_version",
            "native_ik",  # the session is built with it
        }
        bad = sorted(fixed & set(changes))
        if bad:
            raise ConfigError(f"{bad[0]}: cannot change after construction; make a new env")
        new = make_env_config(self.config, **changes)
        if ("terrain" if new.rough else "flat") != self.scene:
            if new.rough:  # flat -> terrain: the key that is > 0
                key = "terrain_amplitude_m" if new.terrain_amplitude_m > 0 else "terrain_slope_rad"
            else:  # terrain -> flat: the key given (the amplitude if both are)
                only_slope = "terrain_slope_rad" in changes and "terrain_amplitude_m" not in changes
                key = "terrain_slope_rad" if only_slope else "terrain_amplitude_m"
            raise ConfigError(
                f"{key} = {getattr(new, key)}: would change the scene ({self.scene}); start the "
                "env on the terrain scene (an amplitude or a slope > 0)"
            )
        self._check_command_ranges(new)
        if new.rough:
            self._check_reach(new)
        self.config = new
        self._set_scales(new)

    # -- construction ------------------------------------------------------------------------------
    def _set_scales(self, c: EnvConfig) -> None:
        """The action scales of `c` (`scales`) and their vector in action order."""
        self.scales = ResidualScales(
            c.com_scale_m,
            c.ankle_pitch_scale_rad,
            c.ankle_roll_scale_rad,
            c.foothold_scale_m,
            c.timing_scale,
            c.torso_scale_rad,
        )
        self._scale_vec = self.scales.vector(
            c.foothold_residual, c.timing_residual, c.torso_residual
        )

    def _build_session(self) -> None:
        c = self.config
        rough = c.rough
        self.scene = "terrain" if rough else "flat"
        # the timing residual re-samples the pattern at its own rate every tick: one IK solve
        # per control tick (no Hermite curve between solves, whose knots assume the paper's
        # timing)
        sim = SimConfig(control_hz=c.control_hz, native_ik=int(c.native_ik))
        if c.timing_residual:
            sim = dataclasses.replace(sim, ik_hz=c.control_hz)
        self.session = WalkSession(
            sim,
            scene=self.scene,
            hfield_cell_m=c.terrain_cell_m if rough else None,
            torque_stats=False,  # nothing here reads them: one physics segment per tick
        )
        if rough:
            self._check_reach(c)
        check_sole_limits(self.limits, self.session.spec)
        self.sensors = SensorReader(self.session.model)
        # the compiled estimator with the compiled IK (`native_ik`): one switch for compiled code
        est = NativeEstimator if c.native_ik else Estimator
        self.estimator = est(self.session.pin_model)
        self.randomizer = Randomizer(self.session.model)
        self.torso_id = self.session.model.body(TORSO_BODY).id
        self.foot_bodies = [int(self.session.model.geom(n).bodyid[0]) for n in FOOT_GEOMS]
        if c.native_ik:  # the whole observation step in one compiled call (`_observe`)
            self.estimator.bind_sim(
                self.session.model, self.sensors, self.session.sensors.sole_ids, self.foot_bodies
            )

    def _check_reach(self, c: EnvConfig) -> None:
        """The walk of one episode at the fastest command (and playback rate) stays on the
        terrain, the terrain's bumps and incline fit its height range, and the flat patch
        covers the heightfield cells under the start pose's soles."""
        _, nrow, ncol, hx, hy, elev = terrain.hfield_geometry(self.session.model)
        terrain.check_height_range(
            c.terrain_amplitude_m, c.terrain_slope_rad, c.terrain_flat_radius_m, hx, elev
        )
        # the start pose's soles (at x = 0, y = +-step_width / 2, yaw 0), 1 cm wider all round
        spec = self.session.spec
        half_l, half_w = 0.5 * spec.foot_length_m + 0.01, 0.5 * spec.foot_width_m + 0.01
        soles = [
            (-half_l, half_l, y - half_w, y + half_w)
            for y in (0.5 * self.gait.step_width, -0.5 * self.gait.step_width)
        ]
        need = terrain.flat_radius_needed(soles, (nrow, ncol), (hx, hy))
        if c.terrain_flat_radius_m < need:
            raise ConfigError(
                f"terrain_flat_radius_m = {c.terrain_flat_radius_m} m: the robot would start on "
                f"the bumps (the heightfield cells under its start soles reach {need:.3f} m "
                f"from the start); allowed terrain_flat_radius_m >= "
                f"{math.ceil(need * 1e3) / 1e3:.3f} m here (terrain_cell_m = {c.terrain_cell_m})"
            )
        fastest = 1.0 + c.timing_scale if c.timing_residual else 1.0  # playback rate
        speed = self._max_speed(c) * fastest
        reach = speed * c.episode_s + FIELD_MARGIN_M
        if reach > min(hx, hy):
            rate = f" at playback rate {fastest:g}" if c.timing_residual else ""
            raise ConfigError(
                f"episode_s = {c.episode_s} s: at the fastest command{rate} the walk may reach "
                f"{reach:.1f} m, beyond the {min(hx, hy):.0f} m terrain; allowed episode_s <= "
                f"{(min(hx, hy) - FIELD_MARGIN_M) / max(speed, 1e-9):.0f} s here"
            )

    def _check_command_ranges(self, c: EnvConfig) -> None:
        """The fixed and the drawn commands must lie within the planner's velocity limits
        (`walking.planner.command_bounds`): an error, never a clipped command. Each component
        is checked on its own: at a corner of the ranges (e.g. (-0.2, 0.075, 0.2), faster back
        than the drawn ranges' default reach) the planner may still clip single landings
        relative to their stance foot, its documented second rule (`planner.clipped_steps`)."""
        if c.command is not None:
            check_command(c.command, self.limits, self.gait)
        bounds = command_bounds(self.limits, self.gait)
        for name, (lo, hi) in zip(("vx", "vy", "yaw_rate"), bounds, strict=True):
            for end in ("min", "max"):
                v = getattr(c, f"command_{name}_{end}")
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    raise ConfigError(
                        f"command_{name}_{end} = {v} is beyond the step limits; "
                        f"allowed [{lo:g}, {hi:g}]"
                    )

    @staticmethod
    def _max_speed(c: EnvConfig) -> float:
        if c.command is not None:
            return math.hypot(c.command[0], c.command[1])
        vx = max(abs(c.command_vx_min), abs(c.command_vx_max))
        vy = max(abs(c.command_vy_min), abs(c.command_vy_max))
        return math.hypot(vx, vy)

    @property
    def model(self) -> mujoco.MjModel:
        """The simulated MuJoCo model (randomized if `randomize`)."""
        return self.session.model

    @property
    def data(self) -> mujoco.MjData:
        return self.session.data

    @property
    def sim_time(self) -> float:
        """Simulated time since reset [s]."""
        return self.session.sim_time

    @property
    def gait_phase(self) -> float:
        return self._gait_phase(self.session.t)

    @property
    def support(self) -> int:
        return int(self._tick.reference.support)

    @property
    def last_push(self) -> dict | None:
        """The last push released to the simulation this episode (`info["push"]`'s record:
        world force [N], duration [s], impulse [N s], direction in the heading frame [rad],
        start [s]), also after it ended; None before the first. Privileged: for protocols and
        scripted rules, not for policies."""
        return _push_record(self._pushes.info)

    # -- reset -----------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options is not None and not (isinstance(options, dict) and not options):
            # None or {} (what wrappers pass); the config is set at construction
            raise ConfigError(
                f"reset: options are not used by this env, got {options!r}; set the command, "
                "pushes and terrain with gymnasium.make(...) keywords or env.unwrapped.set_config"
            )
        if seed is not None:  # NumPy's integers too (what rng.integers draws), as Python's
            if not is_integer(seed) or int(seed) < 0:
                raise ConfigError(
                    f"reset: seed: expected None or an integer >= 0, got {short_repr(seed)}"
                )
            seed = int(seed)
        super().reset(seed=seed)
        rng = self.np_random
        c = self.config
        s = self.session
        # a calm episode (`calm_episode_prob`): the nominal gait's own conditions, so that a
        # policy trained under disturbances also learns what not to correct
        self._calm = calm = c.calm_episode_prob > 0 and bool(rng.uniform() < c.calm_episode_prob)
        if calm:
            c = c.replace(
                pushes=False, randomize=False, terrain_amplitude_m=0.0, terrain_slope_rad=0.0
            )
        drawn = self.randomizer.apply(s.model, s.data, rng if c.randomize else None, c)
        s.latency_s = drawn["latency_s"]
        if self.scene == "terrain":
            _, nrow, ncol, hx, hy, _ = terrain.hfield_geometry(s.model)
            heights = terrain.make_heights(
                rng,
                (nrow, ncol),
                (hx, hy),
                c.terrain_amplitude_m,
                c.terrain_scale_m,
                c.terrain_slope_rad,
                c.terrain_flat_radius_m,
            )
            terrain.write_heights(s.model, heights)
            self._view.upload_hfield(self.model)
        self._command = self._draw_command(rng)
        self._path_commands = None
        if c.path is not None:
            path = named_path(c.path, self.gait)
            reference = reference_of_path(path, self.limits)
            if c.obs_version >= 1:  # the observed command: the one of the step in progress
                self._path_commands = path.commands
        else:
            reference = reference_for_velocity(self._command, self.gait, self.limits)
            self._command = reference.generator.source.command  # in range: checked at init
        self._next_change = self._draw_change(rng, 0.0)
        # the walk's own timing (a named path may have its own: zigzag's steps are 0.95 + 0.15
        # s), for the gait phase and the foothold residual's swing
        self._walk_gait = reference.gait
        self._tick = s.reset(reference, forward_before_targets=c.obs_version == 0)
        self._bias = self._draw_bias(rng)
        self._tilt = tilt_quaternion(self._bias)  # its rotation (the compiled observation's)
        self._pushes = PushQueue(
            rng, c, lambda: self._gait_phase(self.session.t), float(self.session.model.opt.timestep)
        )
        self._prev_action = np.zeros(self.action_space.shape, dtype=np.float64)
        self._filtered = np.zeros_like(self._prev_action)
        self._com_heading = np.zeros(2)
        self._torso = np.zeros(2)
        self._ticks = 0  # control ticks since reset (the IK's solve grid starts there)
        self._last_ssp: tuple[int, float] | None = None  # (support, start time) of the last SSP
        self._foothold = FootholdResidual(
            c.foothold_cutoff, 1.0 - self._walk_gait.swing_horizontal_delay
        )
        self._foothold_clipped = False
        self._released_before = 0
        self._started = True
        obs, aux = self._observe()
        info = self._info(None, {}, aux)
        info["randomization"] = drawn
        return obs, info

    def _draw_command(self, rng: np.random.Generator) -> tuple[float, float, float]:
        c = self.config
        if c.command is not None:
            return c.command
        return (
            float(rng.uniform(c.command_vx_min, c.command_vx_max)),
            float(rng.uniform(c.command_vy_min, c.command_vy_max)),
            float(rng.uniform(c.command_yaw_rate_min, c.command_yaw_rate_max)),
        )

    def _draw_change(self, rng: np.random.Generator, now: float) -> float:
        c = self.config
        if c.command is not None or c.path is not None or c.command_change_max_s <= 0:
            return math.inf
        return now + rng.uniform(c.command_change_min_s, c.command_change_max_s)

    def _draw_bias(self, rng: np.random.Generator) -> np.ndarray:
        c = self.config
        if not c.sensor_noise:
            return np.zeros(2)
        return rng.normal(0.0, c.bias_tilt_rad, 2)

    # -- pushes ------------------------------------------------------------------------------------
    def schedule_push(
        self, force_n, duration_s: float, start_s: float | None = None, frame: str = "heading"
    ) -> None:
        """Push the torso (at its CoM) with `force_n` (3,) [N] for `duration_s` [s] from simulated
        time `start_s` [s since reset] (None: at the next step), in the heading frame (x forward,
        y left, z up; the planned heading at the push's start, frozen for the push) or "world".
        Works whatever `pushes` says; each component of `force_n` within +-1e9 N.
        `duration_s` is a whole number of physics steps (1 ms at
        the default 1 kHz) in (0, 5] s: the force acts on whole steps, so the impulse is
        `force_n` x `duration_s`. Refused (`SessionError`) before `reset` and once the episode
        has ended; `start_s` must lie in [now, the episode's end) (`ConfigError`; the end is
        the first policy step at or after `episode_s`)."""
        if not self._started:
            raise SessionError("schedule_push: call reset() first")
        if self.session.end is not None:
            raise SessionError(
                f"schedule_push: the episode has ended ({self.session.end}); call reset() first"
            )
        start = self.sim_time if start_s is None else start_s
        # the episode ends at the first policy step at or after episode_s (`step`)
        limit = math.ceil(self.config.episode_s / self.dt - 1e-9) * self.dt
        if finite_float(start) is not None and start >= limit - 1e-9:
            raise ConfigError(
                f"start_s = {start!r}: after the episode's end; allowed [{self.sim_time:.3f}, "
                f"{limit:g}) s (episode_s = {self.config.episode_s:g}, ended at the first policy "
                "step at or after it: the push would never act)"
            )
        self._pushes.schedule(force_n, duration_s, start, frame, self.sim_time)

    # -- step --------------------------------------------------------------------------------------
    def step(self, action):
        if not self._started:
            raise SessionError("step: call reset() first")
        if self.session.end is not None:
            raise SessionError(f"step: the episode has ended ({self.session.end}); call reset()")
        self._released_before = self._pushes.released  # (info["push"]: one begun in this step)
        try:
            raw = np.asarray(action)
        except (TypeError, ValueError, OverflowError) as exc:  # ragged, unconvertible
            raise SessionError(
                f"action: expected {self.action_space.shape} numbers ({exc})"
            ) from None
        got = None if raw.dtype.kind in "fiu" else f"{raw.dtype} values"  # no bool, complex, str
        if got is None and isinstance(action, (list, tuple)):  # [True, 0.0]: NumPy casts it
            if any(np.asarray(x).dtype == np.bool_ for x in action):  # (0-d arrays too)
                got = "a bool among them"
        if got is not None:
            raise SessionError(
                f"action: expected real numbers in [-1, 1] of shape {self.action_space.shape}, "
                f"got {got}"
            )
        a = raw.astype(np.float64, copy=False)
        if a.shape != self.action_space.shape:
            raise SessionError(f"action: expected shape {self.action_space.shape}, got {a.shape}")
        s, c = self.session, self.config
        vals = a.tolist()  # (float arithmetic on a few numbers beats NumPy's calls)
        if not math.isfinite(sum(vals)) and not np.isfinite(a).all():  # the sum: a cheap test
            return self._end_nonfinite(a)
        # clipped, a new array (the caller's stays theirs): a copy where nothing is clipped
        a = a.clip(-1.0, 1.0) if min(vals) < -1.0 or max(vals) > 1.0 else a.copy()
        applied = a if c.action_deadband == 0.0 else deadband(a, c.action_deadband)
        if c.action_filter_hz > 0:
            k = 1.0 - math.exp(-2 * math.pi * c.action_filter_hz * self.dt)
            self._filtered = self._filtered + k * (applied - self._filtered)
            applied = self._filtered
        res = scale_action(
            applied, self._scale_vec, c.foothold_residual, c.timing_residual, c.torso_residual
        )
        ctrl = ctrl_offset(res.ankle_rad)
        self._foothold_clipped = False
        if res.foothold_m is not None:
            self._foothold_clipped = self._foothold.apply(s, self._tick.reference, res.foothold_m)
        # The CoM offset ramps linearly over the policy period in the heading frame (its
        # velocity enters the IK and the feed-forward: no step change of the target), turned
        # into the world frame at each tick's heading. The IK solves every `ik_every` ticks for
        # the end of its interval and interpolates in between (`control.walker.HermiteTargets`),
        # so each tick passes the ramp's value at the end of the solve interval it is in: with
        # one solve per policy period that is the target itself, the solve is not repeated at
        # every tick, and the Hermite curve between the solves carries the ramp.
        x0, y0 = self._com_heading.tolist()
        x1, y1 = res.com_heading_m.tolist()
        vx, vy = (x1 - x0) / self.dt, (y1 - y0) / self.dt
        tor = res.torso_rad  # (pitch, roll) [rad], ramped the same way, or None
        t0 = self._torso
        torso_rate = None if tor is None else (tor - t0) / self.dt
        n = c.decimation
        every = s.config.ik_every
        g0 = self._ticks
        for k in range(n):
            self._maybe_change_command()
            r = self._tick.reference
            self._pushes.release(s, self.torso_id, r, self.np_random, c)
            g = g0 + k
            frac = min(((g // every + 1) * every - g0) / n, 1.0)
            hx, hy = x0 + frac * (x1 - x0), y0 + frac * (y1 - y0)
            yaw = mean_heading(r.left_foot.item(3), r.right_foot.item(3))
            cy, sy = math.cos(yaw), math.sin(yaw)
            pelvis = None if tor is None else t0 + frac * (tor - t0)
            self._tick = s.step(
                np.array([cy * hx - sy * hy, sy * hx + cy * hy, 0.0]),
                ctrl,
                np.array([cy * vx - sy * vy, sy * vx + cy * vy, 0.0]),
                _ZERO3,
                res.time_rate,
                pelvis,
                torso_rate,
            )
            self._ticks += 1
            self._track_ssp(self._tick.reference)
            if s.end is not None:
                break
        self._com_heading = res.com_heading_m.copy()
        if tor is not None:
            self._torso = tor.copy()
        prev = self._prev_action
        # the observation's `prev_action`: the action just taken, clipped, before the dead band
        # and the filter (what the policy chose; `applied` is what reaches the scales)
        if c.obs_version >= 1:
            self._prev_action = a
        if s.end is not None and s.end.reason is EndReason.DIVERGED:
            return self._end_diverged()  # no reward on a state the simulation did not reach
        obs, aux = self._observe()
        failed = s.end is not None and s.end.reason.is_failure
        terms = reward_terms(
            filled(  # without the frozen dataclass's (slower) __init__
                RewardInputs,
                com_error_m=aux["com_error"],
                com_vel_error=aux["com_vel_error"],
                tilt_rad=self._tick.pelvis_tilt,
                zmp_margin_m=aux["zmp_margin"],
                slip_speed=aux["slip"],
                action=a,
                prev_action=prev,
                failed=failed,
            ),
            c,
        )
        reward = float(sum(terms.values()))
        self._prev_action = a
        truncated = False
        if s.end is None and self._tick.sim_time >= c.episode_s - 1e-9:  # (the tick's: now)
            truncated = True
            s.end = Ending(EndReason.TIME_LIMIT)
        elif s.end is not None and not failed:
            truncated = True  # the named walk is over
        return obs, reward, failed, truncated, self._info(s.end, terms, aux)

    def _end_nonfinite(self, a: np.ndarray):
        self.session.end = Ending(EndReason.DIVERGED, "non-finite action")
        return self._end_diverged()

    def _end_diverged(self):
        """The step that ends in a divergence (a non-finite action, servo command or state, or
        MuJoCo's reset on a warning): the fall term alone, no other term computed on a state
        the simulation did not reach."""
        obs, aux = self._observe()
        terms = {**dict.fromkeys(TERMS, 0.0), "fall": -self.config.w_fall}  # every term named
        return obs, float(terms["fall"]), True, False, self._info(self.session.end, terms, aux)

    def _maybe_change_command(self) -> None:
        if self.sim_time + 1e-9 < self._next_change:
            return
        planner = self.session.reference.generator.source
        self._command = planner.set_command(*self._draw_command(self.np_random))
        self._next_change = self._draw_change(self.np_random, self.sim_time)

    # -- gait phase ------------------------------------------------------------------------------
    def _track_ssp(self, r) -> None:
        if r.support != Support.DOUBLE:
            start = r.t - r.phase_progress * self._walk_gait.ssp_duration
            if self._last_ssp is None or abs(self._last_ssp[1] - start) > 1e-6:
                self._last_ssp = (int(r.support), start)

    def _gait_phase(self, t: float) -> float:
        if self._last_ssp is None:
            return 0.0
        support, start = self._last_ssp
        base = 0.0 if support == Support.LEFT else 0.5  # right foot lifts off in left support
        period = self._walk_gait.ssp_duration + self._walk_gait.dsp_duration
        return base + 0.5 * min((t - start) / period, 1.0 - 1e-9)

    # -- observation -----------------------------------------------------------------------------
    def _observe(self) -> tuple[np.ndarray, dict]:
        """The observation and the privileged quantities the reward needs (`observations`);
        with `native_ik` mostly in one compiled call (`_observe_native`: the ZMP margin and the
        slip's last sum stay in Python)."""
        if self.config.native_ik:
            return self._observe_native()
        return self._observe_python()

    def _observe_python(self) -> tuple[np.ndarray, dict]:
        """`_observe` step by step: the sensors, their noise, the stance sole, the estimator
        (compiled with `native_ik`), the ZMP margin and the slip."""
        s = self.session
        tick = self._tick
        r = tick.reference
        grav, sf = add_sensor_noise(
            self.sensors.read(s.data), self.config, self.np_random, self._bias
        )
        if self._path_commands is not None:
            self._command = path_command(self._path_commands, r.phase_index)
        alpha = left_load_fraction(r.zmp, r.left_foot, r.right_foot, int(r.support))
        side = stance_side(int(r.support), alpha)
        sid = s.sensors.sole_ids[0 if side == "left" else 1]
        tx, ty, _ = s.data.site_xpos[sid].tolist()
        phase = self._gait_phase(s.t)
        # the measured (estimated) robot from the sensors, nominal model, and the observation
        o = self.estimator.observe(
            tick,
            side,
            grav,
            sf,
            tick.control.ik.q,
            (tx, ty, self._site_yaw(sid)),
            phase,
            s.spec.total_mass_kg * GRAVITY,
            self._command,
            self._prev_action,
            self.config.obs_version >= 1,
        )
        return self._with_aux(o, r, self._slip(tick), phase)

    def _observe_native(self) -> tuple[np.ndarray, dict]:
        """`_observe_python` with the sensor read, the noise and tilt bias (drawn here, as
        `add_sensor_noise` draws them), the stance sole and its true pose, the estimator, the
        observation and the feet's slip velocities in one compiled call
        (`NativeEstimator.observe_sim`): the same numbers, bit for bit (tests/test_native.py)."""
        s, c = self.session, self.config
        tick = self._tick
        r = tick.reference
        noise = noise_draw(c, self.np_random) if c.sensor_noise else None
        if self._path_commands is not None:
            self._command = path_command(self._path_commands, r.phase_index)
        phase = self._gait_phase(s.t)
        o, slip_vel = self.estimator.observe_sim(
            s.model,
            s.data,
            tick,
            noise,
            self._bias,
            self._tilt,
            phase,
            s.spec.total_mass_kg * GRAVITY,
            self._command,
            self._prev_action,
            c.obs_version >= 1,
        )
        slip = 0.0  # `_slip`: the horizontal speeds of the loaded feet, summed
        for k, fz in enumerate(tick.foot_fz.tolist()):
            if fz > SLIP_LOAD_N:
                slip += math.hypot(slip_vel[2 * k], slip_vel[2 * k + 1])
        return self._with_aux(o, r, slip, phase)

    def _with_aux(self, o, r, slip: float, phase: float) -> tuple[np.ndarray, dict]:
        """`_observe`'s return: the observation of `o` (an `Observed`) and the privileged
        quantities of the reward (the ZMP margin on the planned soles of the sample `r`)."""
        aux = {
            "com_error": o.com_error_m,
            "com_vel_error": o.com_vel_error,
            "zmp_margin": self._zmp_margin(o.zmp_true, r, *o.plan_sole),
            "slip": slip,
            "phase": phase,
        }
        return o.obs, aux

    def _site_yaw(self, sid: int) -> float:
        m = self.session.data.site_xmat[sid]
        return float(math.atan2(m[3], m[0]))

    def _zmp_margin(self, zmp_true, r, px: float, py: float, pc: float, ps: float):
        """Measured ZMP, relative to the true stance sole (`zmp_true`), mapped onto the planned
        stance sole (at `px`, `py` with yaw cos/sin `pc`, `ps`), then its signed distance inside
        the planned support polygon [m] (positive inside); None when no foot is loaded."""
        if zmp_true is None:
            return None
        lx, ly, _, lyaw = r.left_foot.tolist()
        rx, ry, _, ryaw = r.right_foot.tolist()
        ux, uy = zmp_true
        zx = px + pc * ux - ps * uy
        zy = py + ps * ux + pc * uy
        spec = self.session.spec
        return -support_distance(
            (zx, zy),
            (lx, ly, lyaw),
            (rx, ry, ryaw),
            r.support,
            spec.foot_length_m,
            spec.foot_width_m,
        )

    def _slip(self, tick) -> float:
        m, d = self.session.model, self.session.data
        out = 0.0
        v6 = np.zeros(6)
        for k, b in enumerate(self.foot_bodies):
            if tick.foot_fz[k] > SLIP_LOAD_N:
                mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, v6, 0)
                out += math.hypot(v6[3], v6[4])
        return out

    def _info(self, end, terms: dict, aux: dict) -> dict:
        # the last push while one acts at the step's end, or one that began within the step
        # (a push shorter than a policy step has ended by then; one released for a start the
        # step never reached, as it ended diverged, did not act)
        active = self.session.active_pushes() or (
            self._pushes.released != self._released_before
            and self._pushes.info["start_s"] < self.sim_time - 1e-9
        )
        return {
            "failure": end.reason.value if end is not None and end.reason.is_failure else None,
            "failure_detail": str(end) if end is not None else None,
            "reward_terms": terms,
            "sim_time": self.sim_time,
            "gait_phase": aux.get("phase", 0.0),
            "support": int(self._tick.reference.support),
            "push": _push_record(self._pushes.info) if active else None,
            "foothold_clipped": self._foothold_clipped,
            "calm": self._calm,
            "command": tuple(self._command),
            # tracking relative to the stance sole (simulator truth; for evaluation, not policies)
            "com_error_m": math.hypot(*aux["com_error"].tolist()) if aux else 0.0,
            "com_vel_error": math.hypot(*aux["com_vel_error"].tolist()) if aux else 0.0,
            "zmp_margin_m": aux.get("zmp_margin") if aux else None,
        }

    # -- rendering ------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        if self.render_mode == "human":
            self._view.human(self.model, self.data)
            return None
        return self._view.rgb(self.model, self.data, self.session.root_body)

    def close(self) -> None:
        self._view.close()

    # -- pickling (vector envs, SubprocVecEnv) --------------------------------------------------
    def __getstate__(self):
        return {
            "config": self.config,
            "render_mode": self.render_mode,
            "size": self._view.size,
        }

    def __setstate__(self, state):
        self.__init__(state["config"], state["render_mode"], state["size"][0], state["size"][1])
