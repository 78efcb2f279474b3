"""The walking loop as a step-able, seeded object: reference -> controller -> MuJoCo.

`WalkSession` owns the *simulated* MuJoCo model/data pair (which an env may randomize) and the
*nominal* robot the controller plans on (Pinocchio model and `RobotSpec` read from a separately
loaded copy of the same MJCF, never modified): nothing in the controller reads the simulated
model. `reset(reference, seed)` starts a walk standing still in the pose solved (by the IK, from
the reference's first sample) for the gait, so the CoM height, step width and start feet come
from one place; `step()` advances one control tick and measures. A tick samples the reference
at its *end*, solves the IK and feed-forward for it (or reads the Hermite curve between solves,
`control.walker.HermiteTargets`; with `native_ik`, inside a phase without a landing moved in
flight, the sample, the solve and the command are one compiled call,
`WalkingController.compute_at`), and MuJoCo ramps the servo targets linearly from the last
command to this one over the tick's `substeps` physics steps, in one `mj_step` call per segment
(two for the tick's last: its last step computes the sensors, the others skip them; the
servos integrate a commanded target rate: `robot.load_mujoco(ramped_servos=True)`). So the
targets move at the physics rate without Python in the physics loop: a 50 Hz tick walks as well
as a 200 Hz tick with held targets did (docs/METHOD.md §8). The measurement at the end of a tick
is paired with the reference sampled at that same instant (`Tick.reference`), the sample the
tick's command was computed for: the reference is sampled once per tick.

An episode ends with an `Ending` (a reason from `EndReason` and a detail string): the walk is
over, the robot fell, or the simulation diverged. A diverging simulation never raises out of
`step`; a caller's mistake (stepping an ended episode, stepping before `reset`, offsets of the
wrong shape) raises `SessionError`.

Disturbance hooks: `push(...)` schedules an external force on a body for an exact time window
(applied through `xfrc_applied` on every physics step inside it), `latency_s` delays the servo
commands (actuation latency, rounded to physics steps: each target ramp starts that much later
and still lasts one tick; set before an episode's first step).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from enum import Enum

import mujoco
import numpy as np

from mahru_gym.config import check_optional_type, finite_float, is_integer, is_real, short_repr
from mahru_gym.control.ik import IkConfig, IkTargets, WholeBodyIK, rot_z
from mahru_gym.control.walker import ControlOutput, HermiteTargets, NativeIk, WalkingController
from mahru_gym.errors import ConfigError, SessionError
from mahru_gym.frozen import filled
from mahru_gym.robot.convert import mj_qpos_to_pin, pin_q_to_mj
from mahru_gym.robot.model import load_mujoco, load_pinocchio, robot_spec
from mahru_gym.robot.names import HOME_KEYFRAME, PELVIS_BODY
from mahru_gym.sim.config import SimConfig
from mahru_gym.sim.measure import FootWrenchSensors, zmp_of_feet
from mahru_gym.walking.footsteps import mean_heading
from mahru_gym.walking.reference import ReferenceSample, WalkingReference

_DIVERGENCE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)
_SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


def step_without_sensors(model: mujoco.MjModel, data: mujoco.MjData, nstep: int) -> None:
    """`nstep` physics steps in one `mj_step` call with MuJoCo's sensor stage switched off (the
    model's disable flags restored after): the same dynamics, sensors never act on them; the
    readings of those steps are not computed (`sensordata` keeps the last ones). The flag is the
    model's: two threads stepping one `MjModel` this way (the compiled tick too) can leave the
    sensors off for good; a session owns its model, and the pools here are processes."""
    flags = model.opt.disableflags
    model.opt.disableflags = flags | _SENSOR_OFF
    try:
        mujoco.mj_step(model, data, nstep=nstep)
    finally:
        model.opt.disableflags = flags


class NativeSim:
    """The session's physics segments and measurement in compiled code (`mahru_gym.native`'s
    `SimCore`, with `SimConfig.native_ik`): `WalkSession._advance` and `_measure`, and the
    state of `_check`, each one call on MuJoCo's C API on the session's own model and data
    (their `_address`), and (`tick`) a tick that nothing splits (no latency, no push, no torque
    statistics) in one call: its ramp, physics and measurement. The same MuJoCo calls and the
    same float expressions in the same order, so the physics and the measurement are the Python
    path's bit for bit (tests/test_native.py; a `native_ik` session's IK still differs from the
    Python IK by rounding). A MuJoCo
    error inside a call is raised as `mujoco.FatalError`, as the Python bindings raise it.

    Raises:
        NativeError: the core is not built (the message names the build command).
    """

    def __init__(self, model: mujoco.MjModel, sensors: FootWrenchSensors, root_body: int) -> None:
        from mahru_gym import native

        def pair(ids) -> np.ndarray:
            return np.array(ids, dtype=np.int32)

        self._core = native.load().SimCore(
            root_body, pair(sensors.site_ids), pair(sensors.sole_ids), pair(sensors.force_adr),
            pair(sensors.torque_adr), pair(sensors.foot_body_ids),
            np.array(sensors.foot_mass, dtype=float), model.nbody, model.nsite, model.nsensordata,
        )  # fmt: skip

    def advance(
        self, model: mujoco.MjModel, data: mujoco.MjData, k: int, last: bool, sensors: bool
    ) -> None:
        """`k` physics steps, the sensor stage off but on the `last` step unless `sensors`."""
        self._core.advance(model._address, data._address, k, last, sensors)

    def tick(
        self, model: mujoco.MjModel, data: mujoco.MjData, ctrl: np.ndarray, k: int, sensors: bool
    ) -> np.ndarray:
        """A tick's physics in one segment and its measurement, in one call: `ctrl` (the
        servo-target rates, (nu,)) written to `data.ctrl`, `advance(k, last=True)`, then
        `measure`'s (18,)."""
        return self._core.tick(model._address, data._address, ctrl, k, sensors)

    def measure(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """(18,): the F/T ZMP flag and x, y (NaN without), the vertical loads (2), CoM (3), its
        velocity (3), pelvis position (3), yaw, tilt, whether the state is finite, the first
        divergence warning's `mjtWarning` with a count (or -1): `SimCore.measure`."""
        return self._core.measure(model._address, data._address)


N_CTRL = 34
TIME_RATE_MAX = 3.0  # the largest reference playback rate of `WalkSession.step`
LATENCY_MAX_S = 1.0  # the largest actuation latency `latency_s` takes [s]
TORQUE_SAMPLE_S = 0.005  # the torque ratios are read at least this often [s of simulated time]


#: the start of an `Ending`'s detail where MuJoCo reset its data on a warning (a divergence)
MUJOCO_WARNING = "MuJoCo warning"


class EndReason(Enum):
    """Why an episode ended. `FELL` and `DIVERGED` are failures (Gymnasium `terminated`);
    `DONE` (the walk is over) and `TIME_LIMIT` are not (`truncated`)."""

    DONE = "done"
    FELL = "fell"
    DIVERGED = "diverged"
    TIME_LIMIT = "time_limit"

    @property
    def is_failure(self) -> bool:
        return self in (EndReason.FELL, EndReason.DIVERGED)


@dataclass(frozen=True)
class Ending:
    """The end of an episode: `reason` and a human-readable `detail`."""

    reason: EndReason
    detail: str = ""

    def __str__(self) -> str:
        return f"{self.reason.value}: {self.detail}" if self.detail else self.reason.value


@dataclass(frozen=True)
class Push:
    """An external force `force_n` (3,) [N, world frame] on body `body_id`, applied at the body's
    centre of mass during simulated time `[t_start_s, t_end_s)` (s since reset)."""

    body_id: int
    force_n: np.ndarray
    t_start_s: float
    t_end_s: float


@dataclass(frozen=True)
class Tick:
    """What one control tick measured (world frame), at the end of the tick.

    `reference` is the reference sampled at the same instant `t` (what the measurement is to be
    scored against); `control` is what the controller used during the tick.

    The kinematic quantities (CoM, its velocity, the pelvis, the F/T sites) and the sensor
    readings are MuJoCo's of the state before the tick's last physics step (`mj_step` computes
    them from the state it starts from), so they lag `t` and `sim_time` by one physics step
    (1 ms at 1 kHz: about 0.2 mm of CoM at 0.2 m/s). Every quantity of a tick describes that
    one state, so they are consistent with each other.
    """

    t: float  # reference time at the end of the tick [s]
    sim_time: float  # simulated time since reset [s]
    com: np.ndarray  # measured CoM (3,) [m]
    com_vel: np.ndarray  # measured CoM velocity (3,) [m/s]
    zmp: np.ndarray | None  # measured ZMP from the ankle F/T (2,) [m], None if airborne
    foot_fz: np.ndarray  # vertical ground loads (left, right) [N]
    pelvis: np.ndarray  # pelvis position (3,) [m]
    pelvis_yaw: float  # [rad]
    pelvis_tilt: float  # [rad]
    # torque ratios: sampled every `TORQUE_SAMPLE_S` of simulated time and at the end of each
    # physics segment of the tick (a push-window or delayed-command boundary), not after every
    # physics step; NaN in a session built with `torque_stats=False` (the env's)
    torque_ratio: float  # max |actuator force| / limit (<= 1: MuJoCo clips)
    torque_demand_ratio: float  # max |servo torque before clipping| / limit
    reference: ReferenceSample  # the reference at `t`
    control: ControlOutput  # reference sample, IK, servo command used in the tick


def _vector(value, n: int, name: str) -> np.ndarray | None:
    """`value` as a float array of shape (n,), or None; a clear error for the wrong shape."""
    if value is None:
        return None
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise SessionError(f"{name}: expected {n} numbers, got {short_repr(value)}") from None
    if arr.shape != (n,):
        raise SessionError(f"{name}: expected shape ({n},), got {arr.shape}")
    return arr


def _seconds(value, name: str, allowed: str) -> float:
    """`value` as a finite float for the checks of a time argument (the caller keeps its own
    arithmetic); `SessionError` naming `name` and what is `allowed` otherwise."""
    if not is_real(value):
        raise SessionError(
            f"{name}: expected a real number of seconds {allowed}, got {short_repr(value)}"
        )
    x = finite_float(value)
    if x is None:
        raise SessionError(f"{name} = {short_repr(value)}: expected a finite time {allowed}")
    return x


def physics_steps(duration_s: float, timestep_s: float) -> int | None:
    """`duration_s` [s] as a whole number (>= 1) of physics steps of `timestep_s` [s], or None
    where it is not one (to 1e-3 of a step, so that a float32 0.1 s is 100 steps of 1 ms;
    0.0005 s is none). A push acts on whole steps (`WalkSession.push`), so only such a duration
    applies its impulse."""
    n = duration_s / timestep_s
    k = round(n)
    return k if k >= 1 and abs(n - k) <= 1e-3 else None


def off_steps_message(name: str, duration_s, timestep_s: float) -> str | None:
    """None where the push duration `duration_s` [s] is a whole number of physics steps
    (`physics_steps`), else the error's text, naming `name` (for `WalkSession.push`, the env's
    `schedule_push` and an evaluation protocol alike)."""
    if physics_steps(float(duration_s), timestep_s) is not None:
        return None
    return (
        f"{name} = {short_repr(duration_s)}: expected a whole number of physics steps of "
        f"{timestep_s:g} s (the force acts on whole steps: another duration would apply another "
        "impulse than force x duration)"
    )


class WalkSession:
    """A simulated MAHRU-R walking open loop on the paper's pattern.

    Args:
        config: rates and episode rules.
        scene: "flat" or "terrain".
        hfield_cell_m: the terrain scene's heightfield sample spacing [m] (None: 6 cm; see
            `robot.load_mujoco`).
        torque_stats: read the torque ratios of each tick (`Tick.torque_ratio`, for the walk
            metrics); False leaves them NaN and runs a tick's physics as one segment
            between events (push windows, delayed commands) instead of one per
            `TORQUE_SAMPLE_S`: the same simulation, bit for bit, for a caller that never reads
            them (the Gymnasium env).
        substep_sensors: compute MuJoCo's sensors on every physics step (MuJoCo's default).
            False (the default) computes them only on each tick's last physics step, whose
            readings are the only ones anything reads (`Tick`, the env's observation): the
            same simulation and the same readings, bit for bit, without the sensor stage
            (the F/T sensors' and the accelerometer's post-constraint dynamics) on the other
            steps.
    """

    def __init__(
        self,
        config: SimConfig | None = None,
        scene: str = "flat",
        hfield_cell_m: float | None = None,
        torque_stats: bool = True,
        substep_sensors: bool = False,
    ) -> None:
        if not isinstance(torque_stats, bool):
            raise SessionError(f"torque_stats: expected True or False, got {torque_stats!r}")
        if not isinstance(substep_sensors, bool):
            raise SessionError(f"substep_sensors: expected True or False, got {substep_sensors!r}")
        check_optional_type(config, SimConfig, "config", SessionError)
        self.config = config or SimConfig()
        # the simulated ("true") robot
        self.model = load_mujoco(scene, ramped_servos=True, hfield_cell_m=hfield_cell_m)
        self.model.opt.timestep = 1.0 / self.config.physics_hz
        self.data = mujoco.MjData(self.model)
        self.pin_model = load_pinocchio()  # the nominal robot the controller plans on
        self.spec = robot_spec(load_mujoco(scene))  # nominal numbers, never randomized
        self.sensors = FootWrenchSensors.from_model(self.model)
        self.key_id = self.model.key(HOME_KEYFRAME).id
        self.root_body = self.model.body(PELVIS_BODY).id
        self.dt = 1.0 / self.config.control_hz
        self.torque_stats = torque_stats
        self.substep_sensors = substep_sensors
        # without torque statistics a tick's physics is one segment between events
        self._torque_every = (
            max(1, round(TORQUE_SAMPLE_S * self.config.physics_hz))
            if torque_stats
            else self.config.substeps
        )
        self._latency_s = 0.0
        self.controller: WalkingController | None = None
        self.reference: WalkingReference | None = None
        self.t = 0.0
        self.end: Ending | None = None
        self._pushes: list[Push] = []
        self._start_cache: dict[tuple, np.ndarray] = {}
        self._native: NativeIk | None = None  # the compiled IK (config.native_ik), built once
        self._native_sim: NativeSim | None = None  # the compiled physics and measurement, too
        self._measured: np.ndarray | None = None  # the last compiled measurement
        self._sample: ReferenceSample | None = None

    @property
    def latency_s(self) -> float:
        """Actuation latency [s] (module doc): each tick's servo-target ramp starts this much
        later, rounded to physics steps."""
        return self._latency_s

    @latency_s.setter
    def latency_s(self, value: float) -> None:
        """Set it between episodes or before an episode's first step; `step` refuses an episode
        whose latency changed after its first step (the queue holds target *rates*: a ramp in
        flight would run too long or be cut, and the servo targets would stay off for good)."""
        value = _seconds(value, "latency_s", f"in [0, {LATENCY_MAX_S}]")  # NumPy's, not bools
        if not (0.0 <= value <= LATENCY_MAX_S):
            raise SessionError(
                f"latency_s = {value!r} is out of range; allowed [0, {LATENCY_MAX_S}] s"
            )
        self._latency_s = value

    # -- episode ---------------------------------------------------------------------------------
    @property
    def done_reason(self) -> str | None:
        """The end of the episode as text (None while it runs)."""
        return None if self.end is None else str(self.end)

    @property
    def sim_time(self) -> float:
        """Simulated time since reset [s]."""
        return float(self.data.time)

    def reset(
        self,
        reference: WalkingReference,
        seed: int | None = None,
        qpos_noise: float = 0.0,
        forward_before_targets: bool = False,
    ) -> Tick:
        """Start a walk standing still in the pose solved for the reference's first sample.

        Args:
            reference: the walk.
            seed: seeds the joint noise.
            qpos_noise: uniform joint-angle noise [rad] added to the start pose, in [0, 0.1].
            forward_before_targets: compute the start state's sensors and measurement before
                the servo targets are set, as releases before observation version 1 did: every
                servo then pulls toward zero (an accelerometer reading of about 12 g, F/T forces
                of 1.8 body weights). The simulation is the same either way (MuJoCo's forward
                pass changes no state); only the reset's readings differ.

        Raises:
            ConfigError: if the gait's gravity differs from the model's, the start pose
                cannot be reached (e.g. a CoM height the legs cannot realise), or the config's
                `fall_height_m` is not below the start pose's pelvis height.
            SessionError: for a `reference` that is not a `WalkingReference`, a `seed` that is
                not None or an int >= 0, or a bad `qpos_noise`.
        """
        if not isinstance(reference, WalkingReference):
            raise SessionError(
                f"reference: expected a WalkingReference (e.g. walking.build.reference_for_path),"
                f" got {type(reference).__name__} {short_repr(reference)}"
            )
        if seed is not None and (not is_integer(seed) or seed < 0):
            raise SessionError(f"seed: expected None or an integer >= 0, got {short_repr(seed)}")
        if not (is_real(qpos_noise) and 0.0 <= qpos_noise <= 0.1):  # NumPy's numbers too
            raise SessionError(
                f"qpos_noise = {short_repr(qpos_noise)} is out of range; allowed [0, 0.1] rad"
            )
        m, d = self.model, self.data
        g_model = -float(m.opt.gravity[2])
        if abs(reference.gait.gravity - g_model) > 1e-9:
            raise ConfigError(
                f"gait.gravity = {reference.gait.gravity} m/s^2 differs from the model's "
                f"{g_model} m/s^2 (the pattern and the simulation must share gravity)"
            )
        self.reference = reference
        self.t = reference.generator.t_start
        self._sample = reference.sample(self.t)
        q_start = self._start_pose(self._sample)
        pelvis_z = float(q_start[2])  # the free flyer is the pelvis: its height at the start
        if self.config.fall_height_m >= pelvis_z:
            raise ConfigError(
                f"fall_height_m = {self.config.fall_height_m} m is not below the start pose's "
                f"pelvis height {pelvis_z:.3f} m: the episode would end as a fall at once; "
                f"allowed [0.1, {pelvis_z:.3f}) m here"
            )
        mujoco.mj_resetData(m, d)
        d.qpos[:] = pin_q_to_mj(q_start)
        if qpos_noise > 0.0:
            rng = np.random.default_rng(seed)
            d.qpos[7:] += rng.uniform(-qpos_noise, qpos_noise, m.nq - 7)
        if forward_before_targets:
            mujoco.mj_forward(m, d)
        cfg = self.config
        ik_config = IkConfig(iterations=cfg.ik_iterations)
        if cfg.native_ik and self._native is None:  # one compiled core per session, reused
            self._native = NativeIk(self.pin_model, q_start, ik_config, bool(cfg.feedforward))
            self._native_sim = NativeSim(self.model, self.sensors, self.root_body)
        self.controller = WalkingController(
            self.pin_model,
            self.spec,
            q_start,
            ik_config,
            feedforward=bool(cfg.feedforward),
            native=self._native,
        )
        act = [m.actuator(i) for i in range(m.nu)]
        self._inv_torque_limit = 1.0 / np.array([a.forcerange[1] for a in act])
        self._kp = m.actuator_gainprm[:, 0].copy()
        self._kv = -m.actuator_biasprm[:, 2].copy()
        self._pushes = []
        self._ctrl_queue: deque[tuple[int, np.ndarray]] = deque()
        self._substep = 0
        self._episode_latency_s: float | None = None  # fixed by the episode's first step
        self.end = None
        out = self.controller.compute(self._sample)
        d.act[:] = out.ctrl  # the servo targets start at the start pose's command, held
        d.ctrl[:] = 0.0  # (target rates)
        if not forward_before_targets:
            mujoco.mj_forward(m, d)  # the start state's sensors, with the servos holding it
        self._ramp_end = out.ctrl.copy()  # where the last commanded ramp ends
        self._interp = (
            None
            if cfg.ik_every == 1
            else HermiteTargets(self.controller, out, self.t, self.dt, cfg.ik_every)
        )
        return self._measure(out, 0.0, 0.0)

    def _start_pose(self, s: ReferenceSample) -> np.ndarray:
        """Pinocchio configuration standing still at the sample's CoM and soles (cached)."""
        key = (tuple(s.com), tuple(s.left_foot), tuple(s.right_foot))
        if key not in self._start_cache:
            q_home = mj_qpos_to_pin(self.model.key_qpos[self.key_id])
            ik = WholeBodyIK(self.pin_model, q_home, IkConfig(iterations=1))
            yaw = mean_heading(s.left_foot[3], s.right_foot[3])
            targets = IkTargets.at_rest(
                s.com,
                s.left_foot[:3],
                rot_z(s.left_foot[3]),
                s.right_foot[:3],
                rot_z(s.right_foot[3]),
                rot_z(yaw),
            )
            res = None
            for _ in range(50):
                res = ik.solve(targets)
                if res.residual < 1e-9:
                    break
            if res is None or res.residual > 1e-6 or res.limited:
                raise ConfigError(
                    f"the start pose of the gait cannot be reached (CoM height "
                    f"{s.com[2]:.3f} m, feet {s.left_foot[:2].round(3)} / "
                    f"{s.right_foot[:2].round(3)}): IK residual {res.residual:.2e}, "
                    f"joint limit {'hit' if res.limited else 'not hit'}; "
                    f"check gait.com_height and gait.step_width"
                )
            self._start_cache[key] = res.q.copy()
        return self._start_cache[key].copy()

    # -- disturbances ------------------------------------------------------------------------------
    def push(self, body_id: int, force_n, t_start_s: float, duration_s: float) -> Push:
        """Schedule a force (3,) [N, world] on body `body_id` at its CoM for `duration_s` [s]
        from simulated time `t_start_s` [s since reset]; physics steps inside the window get it.

        Raises:
            SessionError: before `reset` (which clears the pushes: one scheduled before it was
                dropped), for a `body_id` that is not an int in [1, model.nbody) (0 is the
                world, which no force moves), a `force_n` that is not 3 finite numbers, a
                `duration_s` that is not a real number > 0 or not a whole number of physics
                steps (`physics_steps`: the steps whose start lies in the window get the force,
                so a window of 0.5 steps would get a whole step's impulse, or none), or a
                `t_start_s` that is not a real
                number at or after the current simulated time (a window already passed was
                accepted and never applied; bools are refused).
        """
        if self.controller is None:
            raise SessionError("push: call reset(reference) first (reset clears the pushes)")
        nbody = self.model.nbody
        if not is_integer(body_id) or not 1 <= body_id < nbody:
            raise SessionError(
                f"body_id: expected an integer body id in [1, {nbody}) (model.nbody = {nbody}; "
                f"0 is the world), got {short_repr(body_id)}"
            )
        f = _vector(force_n, 3, "force_n")
        if f is None:
            raise SessionError("force_n: expected 3 numbers [N], got None")
        f = f.copy()  # kept until the push ends: not the caller's
        if not np.all(np.isfinite(f)):
            raise SessionError(f"force_n: expected finite numbers, got {f}")
        if _seconds(duration_s, "duration_s", "> 0") <= 0:
            raise SessionError(
                f"duration_s = {short_repr(duration_s)}: expected a positive duration"
            )
        h = float(self.model.opt.timestep)
        n = physics_steps(float(duration_s), h)
        if n is None:
            raise SessionError(off_steps_message("duration_s", duration_s, h))
        now = float(self.data.time)
        if _seconds(t_start_s, "t_start_s", ">= 0") < now - 1e-9:
            raise SessionError(
                f"t_start_s = {short_repr(t_start_s)}: expected a time >= the current simulated "
                f"time {now:.3f} s"
            )
        # the window [start, end) holds n physics steps (their start times + 1e-9 s inside it,
        # `_pushes_at`): a duration within 1e-10 s of n steps as given (0.1 s at 1 kHz: bit for
        # bit as before), one further off (a float32 0.1 s is 1.5e-9 s longer) n steps long, or
        # the step at its end would be in
        d = float(duration_s)  # (a NumPy float32 would keep the arithmetic in float32)
        span = d if abs(d - n * h) <= 1e-10 else n * h
        p = Push(int(body_id), f, float(t_start_s), float(t_start_s) + span)
        self._pushes.append(p)
        return p

    def active_pushes(self) -> list[Push]:
        """Pushes whose window contains the current simulated time."""
        if not self._pushes:
            return []
        t = self.sim_time
        return [p for p in self._pushes if p.t_start_s <= t < p.t_end_s]

    def _pushes_at(self, t: float) -> list[int]:
        """Indices of the pushes applied on the physics step that starts at time `t`."""
        t += 1e-9  # physics step k covers [t_k, t_k + h): apply if t_k is inside
        return [i for i, p in enumerate(self._pushes) if p.t_start_s <= t < p.t_end_s]

    def _apply_pushes(self, nstep: int) -> int:
        """Set `xfrc_applied` for the next physics step; return how many of the next `nstep`
        steps share that set of pushes (MuJoCo's time advances by adding the timestep)."""
        xfrc = self.data.xfrc_applied
        xfrc[:] = 0.0
        t = self.data.time
        active = self._pushes_at(t)
        for i in active:
            xfrc[self._pushes[i].body_id, :3] += self._pushes[i].force_n
        h = self.model.opt.timestep
        k = 1
        while k < nstep:
            t += h
            if self._pushes_at(t) != active:
                break
            k += 1
        return k

    # -- stepping ------------------------------------------------------------------------------
    def step(
        self,
        com_offset=None,
        ctrl_offset=None,
        com_offset_vel=None,
        com_offset_acc=None,
        time_rate: float = 1.0,
        pelvis_offset=None,
        pelvis_offset_rate=None,
    ) -> Tick:
        """Advance one control tick.

        Args:
            com_offset: CoM-target offset (3,) [m], world frame, added to the pattern's CoM.
            ctrl_offset: servo-target offset (34,) [rad], in actuator order.
            com_offset_vel, com_offset_acc: the offset's velocity (3,) [m/s] and acceleration
                (3,) [m/s^2], fed to the IK's joint rates and the feed-forward.
            time_rate: the reference's playback rate over this tick, in (0, `TIME_RATE_MAX`]:
                the reference time `t` advances `time_rate * dt` while the physics advances `dt`,
                and the sample's velocities and accelerations are scaled to simulated time
                (`walking.reference.at_rate`), for the IK's joint rates, the feed-forward and
                `Tick.reference`. 1 (the default) is the paper's timing, bit for bit. Needs one
                IK solve per tick (`ik_hz` = `control_hz`) unless 1. The `tail_s` of standing
                after the walk's end is counted on the reference clock.
            pelvis_offset: the pelvis-orientation target turned by (pitch, roll) (2,) [rad]
                about the heading frame's y axis, then the turned x axis, with the CoM task held
                (`control.walker.pelvis_rotation`): the upper body's rotation.
            pelvis_offset_rate: its rates (2,) [rad/s], fed to the IK's joint rates and the
                feed-forward.
            Zero/None offsets are the nominal gait, bit for bit. Non-finite offsets end the
            episode (`DIVERGED`) without reaching MuJoCo.

        Raises:
            SessionError: before `reset`, after the episode ended, for wrong shapes, or a
                `time_rate` out of range.
        """
        if self.controller is None:
            raise SessionError("step: call reset(reference) first")
        if self.end is not None:
            raise SessionError(f"step: the episode has ended ({self.end}); call reset()")
        com_offset = _vector(com_offset, 3, "com_offset")
        ctrl_offset = _vector(ctrl_offset, N_CTRL, "ctrl_offset")
        com_offset_vel = _vector(com_offset_vel, 3, "com_offset_vel")
        com_offset_acc = _vector(com_offset_acc, 3, "com_offset_acc")
        pelvis_offset = _vector(pelvis_offset, 2, "pelvis_offset")
        pelvis_offset_rate = _vector(pelvis_offset_rate, 2, "pelvis_offset_rate")
        offsets = (com_offset, com_offset_vel, com_offset_acc, pelvis_offset, pelvis_offset_rate)
        if self._episode_latency_s is None:
            self._episode_latency_s = self._latency_s
            self._delay_steps = int(round(self._latency_s * self.config.physics_hz))
        elif self._latency_s != self._episode_latency_s:
            raise SessionError(
                f"latency_s = {self._latency_s} s was set during the episode (it started with "
                f"{self._episode_latency_s} s): set it before reset() or before the first step"
            )
        if type(time_rate) is not float and not is_real(time_rate):
            raise SessionError(
                f"time_rate: expected a real number in (0, {TIME_RATE_MAX}] (not a bool), "
                f"got {short_repr(time_rate)}"
            )
        if time_rate != 1.0:
            if not 0.0 < time_rate <= TIME_RATE_MAX:  # also refuses NaN
                raise SessionError(
                    f"time_rate: expected in (0, {TIME_RATE_MAX}], got {short_repr(time_rate)}"
                )
            if self._interp is not None:
                raise SessionError(
                    "time_rate: a rate other than 1 needs one IK solve per control tick "
                    f"(ik_hz = control_hz; this session solves every {self.config.ik_every} ticks)"
                )
        time_rate = float(time_rate)  # a NumPy float32 would make the clock and rates float32
        t_end = self.t + self.dt * time_rate  # x 1.0 is exact: the paper's timing, bit for bit
        if self._interp is None:  # the command for the tick's end
            out = self.controller.compute_at(self.reference, t_end, time_rate, *offsets)
            nxt = out.sample
        else:
            out = self._interp.output(self.t, self.reference, *offsets)
            nxt = out.sample
        ctrl = out.ctrl if ctrl_offset is None else out.ctrl + ctrl_offset
        # never hand NaN to MuJoCo: end the episode instead (a finite sum: every entry is)
        if not math.isfinite(sum(ctrl.tolist())) and not np.isfinite(ctrl).all():
            self.end = Ending(EndReason.DIVERGED, "non-finite servo command (IK or offsets)")
            return self._measure(out, 0.0, 0.0)
        measured = None
        if (
            self._native_sim is not None
            and not self._delay_steps
            and not self._ctrl_queue
            and not self._pushes
            and not self.torque_stats
        ):  # nothing splits the tick: its ramp, physics and measurement in one compiled call
            n = self.config.substeps
            measured = self._native_sim.tick(
                self.model, self.data, self._ramp_rate(ctrl), n, self.substep_sensors
            )
            self._substep += n
            ratio = demand = math.nan  # (no torque statistics)
        else:
            self._queue_ctrl(ctrl)
            ratio, demand = self._physics()
        self.t = t_end
        self._sample = nxt
        tick = self._measure(out, ratio, demand, measured)
        self.end = self._check(tick)
        if self.end is not None and self.end.detail.startswith(MUJOCO_WARNING):
            # MuJoCo has reset its data inside the tick, its clock too: the tick's time is the
            # one it reached, its physics steps since reset (the state itself is MuJoCo's reset,
            # and the episode over)
            self.data.time = self._substep * float(self.model.opt.timestep)
            tick = dataclasses.replace(tick, sim_time=float(self.data.time))
        return tick

    def _physics(self) -> tuple[float, float]:
        """The tick's `substeps` physics steps, one segment at a time (`_advance`): segments end
        where a delayed command becomes due, the set of active pushes changes, or every
        `TORQUE_SAMPLE_S`. Returns the torque ratios (max over the segment ends)."""
        d = self.data
        q = self._ctrl_queue
        left = self.config.substeps
        ratio = demand = 0.0
        while left > 0:
            while q and q[0][0] <= self._substep:
                d.ctrl[:] = q.popleft()[1]
            k = min(left, self._torque_every)
            if q:
                k = min(k, q[0][0] - self._substep)
            if self._pushes:
                k = self._apply_pushes(k)
            self._advance(k, last=k == left)
            self._substep += k
            left -= k
            if not self.torque_stats:
                continue
            r = float((np.abs(d.actuator_force) * self._inv_torque_limit).max())
            ratio = max(ratio, r)
            if r >= 0.999:  # saturated: what the servos asked for before MuJoCo clipped it
                asked = self._kp * (d.act - d.actuator_length) - self._kv * d.actuator_velocity
                r = float((np.abs(asked) * self._inv_torque_limit).max())
            demand = max(demand, r)
        if self._pushes:
            d.xfrc_applied[:] = 0.0
            self._pushes = [p for p in self._pushes if p.t_end_s > d.time + 1e-9]
        if not self.torque_stats:
            return math.nan, math.nan
        return ratio, demand

    def _advance(self, k: int, last: bool) -> None:
        """`k` physics steps in one or two `mj_step` calls. Without `substep_sensors` the sensor
        stage is switched off except on the tick's `last` step: sensors never act on the
        dynamics, and the last step computes every reading again (`sensordata` of the state
        before that step, as MuJoCo always reports it)."""
        m, d = self.model, self.data
        if self._native_sim is not None:
            self._native_sim.advance(m, d, k, last, self.substep_sensors)
            return
        if self.substep_sensors:
            mujoco.mj_step(m, d, nstep=k)
            return
        n_off = k - 1 if last else k
        if n_off:
            step_without_sensors(m, d, n_off)
        if last:
            mujoco.mj_step(m, d)

    def _ramp_rate(self, ctrl: np.ndarray) -> np.ndarray:
        """The servo-target rate [rad/s] of the ramp from the last command to `ctrl` over one
        tick (which becomes the last command)."""
        rate = (ctrl - self._ramp_end) / self.dt
        self._ramp_end = ctrl
        return rate

    def _queue_ctrl(self, ctrl: np.ndarray) -> None:
        """Queue the ramp to `ctrl` (`_ramp_rate`), due `latency_s` after now (a delayed ramp
        still ends exactly on `ctrl`)."""
        # the episode's latency in physics steps (fixed at its first step: `step` checks it)
        self._ctrl_queue.append((self._substep + self._delay_steps, self._ramp_rate(ctrl)))

    def _measure(
        self, out: ControlOutput, ratio: float, demand: float, measured: np.ndarray | None = None
    ) -> Tick:
        """The tick's `Tick`; with the compiled core from one compiled measurement
        (`NativeSim.measure`, or `measured`, the one `NativeSim.tick` just made)."""
        m, d = self.model, self.data
        if self._native_sim is not None:
            v = self._measured = self._native_sim.measure(m, d) if measured is None else measured
            com, com_vel, pelvis = v[5:8], v[8:11], v[11:14]
            zmp, fz = (None if v[0] == 0.0 else v[1:3]), v[3:5]
            yaw, tilt = float(v[14]), float(v[15])
        else:
            zmp, fz = self._ft_zmp()
            b = self.root_body
            rot = d.xmat[b].tolist()
            yaw = math.atan2(rot[3], rot[0])
            tilt = math.acos(min(max(rot[8], -1.0), 1.0))
            # subtree linear momentum is d.subtree_linvel * mass; it needs mj_subtreeVel
            mujoco.mj_subtreeVel(m, d)
            com, com_vel = d.subtree_com[b].copy(), d.subtree_linvel[b].copy()
            pelvis = d.xpos[b].copy()
        return filled(
            Tick,
            t=self.t,
            sim_time=float(d.time),
            com=com,
            com_vel=com_vel,
            zmp=zmp,
            foot_fz=fz,
            pelvis=pelvis,
            pelvis_yaw=yaw,
            pelvis_tilt=tilt,
            torque_ratio=ratio,
            torque_demand_ratio=demand,
            reference=self._sample,
            control=out,
        )

    def _ft_zmp(self) -> tuple[np.ndarray | None, np.ndarray]:
        """`measure.ft_zmp` in float arithmetic (`measure.zmp_of_feet`; tested equal to 1e-12)."""
        m, d, s = self.model, self.data, self.sensors
        gz = float(m.opt.gravity[2])
        sd = d.sensordata
        feet = []
        for k in (0, 1):
            a, b = s.force_adr[k], s.torque_adr[k]
            feet.append(
                (
                    d.site_xmat[s.site_ids[k]].tolist(),
                    sd[a : a + 3].tolist(),
                    sd[b : b + 3].tolist(),
                    d.site_xpos[s.site_ids[k]].tolist(),
                    d.xipos[s.foot_body_ids[k]].tolist()[:2],
                    s.foot_mass[k] * gz,  # foot weight, along z
                    float(d.site_xpos[s.sole_ids[k], 2]),
                )
            )
        zmp, fz = zmp_of_feet(feet)
        return (None if zmp is None else np.array(zmp)), np.array(fz)

    def _check(self, tick: Tick) -> Ending | None:
        d, cfg = self.data, self.config
        if self._native_sim is not None:  # the state of the tick's compiled measurement
            v = self._measured
            if v[16] == 0.0:
                return Ending(EndReason.DIVERGED, "non-finite state")
            if v[17] >= 0.0:  # MuJoCo has reset the state: the episode is over
                name = mujoco.mjtWarning(int(v[17])).name
                return Ending(EndReason.DIVERGED, f"{MUJOCO_WARNING} {name}")
        else:
            if not math.isfinite(float(d.qpos.sum()) + float(d.qvel.sum())):  # cheap test first
                if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
                    return Ending(EndReason.DIVERGED, "non-finite state")
            counts = d.warning.number.tolist()
            for w in _DIVERGENCE_WARNINGS:
                if counts[w] > 0:  # MuJoCo has reset the state: the episode is over
                    return Ending(EndReason.DIVERGED, f"{MUJOCO_WARNING} {w.name}")
        if tick.pelvis[2] < cfg.fall_height_m:
            return Ending(
                EndReason.FELL, f"pelvis height {tick.pelvis[2]:.2f} m < {cfg.fall_height_m} m"
            )
        if tick.pelvis_tilt > cfg.fall_tilt_rad:
            return Ending(
                EndReason.FELL, f"pelvis tilt {tick.pelvis_tilt:.2f} rad > {cfg.fall_tilt_rad} rad"
            )
        ref = self.reference
        if ref.finished and self.t >= ref.t_final + cfg.tail_s:
            return Ending(EndReason.DONE)
        return None
