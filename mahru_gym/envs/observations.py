"""The observation: what a real MAHRU-R senses, plus the plan, relative to the robot itself.

`ObservationLayout` is the table of (name, slice, unit); `Estimator` turns a `SensorFrame` into
the robot-relative quantities with the *nominal* Pinocchio model (forward kinematics from the
encoders and the IMU orientation), so nothing privileged enters: the measured CoM and the soles
come from kinematics with the nominal masses, as on the real robot.

"Relative to the stance sole": positions and velocities are expressed in the yaw-only frame of the
stance sole (x along the sole, z up). The stance side is the planned support foot in single
support and, in double support, the foot nearer the planned ZMP; the measured robot uses the same
side as the plan. So open-loop drift cancels: an episode of any length sees the walk, not the
accumulated error.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from mahru_gym.control.ik import LWA
from mahru_gym.control.residual import action_names
from mahru_gym.frozen import filled
from mahru_gym.robot.names import ANKLE_FT_SITES, LEFT_SOLE_SITE, LEG_JOINTS, RIGHT_SOLE_SITE
from mahru_gym.sim.measure import zmp_of_feet
from mahru_gym.sim.sensors import SensorFrame, gravity_in_frame
from mahru_gym.walking.footsteps import wrap_angle
from mahru_gym.walking.phase import Support

GRAVITY = 9.81
OBS_BOUND = 100.0  # every observation entry is clipped to +-this (a diverged state stays finite)
_SUPPORT_ONE_HOT = np.eye(3)  # rows: double, left, right support
# where `observe` writes the sensor block, the 26 plan/estimate scalars and the previous action
_N_SENSED = 45  # gravity_imu .. ankle_torque
_N_FIXED = 71  # .. command


@dataclass(frozen=True)
class Field:
    name: str
    size: int
    unit: str
    doc: str


def base_fields(n_action: int) -> tuple[Field, ...]:
    return (
        Field("gravity_imu", 3, "", "unit gravity direction in the pelvis IMU frame"),
        Field("gyro", 3, "rad/s", "pelvis angular velocity (IMU frame)"),
        Field("accel", 3, "g", "pelvis specific force / 9.81 (IMU frame)"),
        Field("q_leg", 12, "rad", f"leg joint angles ({', '.join(LEG_JOINTS)})"),
        Field("qd_leg", 12, "rad/s", "leg joint velocities"),
        Field("ankle_force", 6, "m g", "ankle F/T forces (left xyz, right xyz) / weight"),
        Field("ankle_torque", 6, "m g 0.1 m", "ankle F/T torques / (weight x 0.1 m)"),
        Field("zmp_meas", 2, "m", "F/T ZMP relative to the measured stance sole"),
        Field("com_meas", 3, "m", "kinematic CoM relative to the measured stance sole"),
        Field("com_vel_meas", 3, "m/s", "its velocity relative to the stance sole"),
        Field("com_plan", 3, "m", "pattern CoM relative to the planned stance sole"),
        Field("com_vel_plan", 2, "m/s", "pattern CoM velocity, planned stance-sole frame"),
        Field("zmp_plan", 2, "m", "pattern ZMP relative to the planned stance sole"),
        Field("swing_plan", 3, "m, rad", "planned other sole (x, y, yaw) rel. planned stance"),
        Field("gait_phase", 2, "", "sin, cos of 2 pi gait_phase"),
        Field("support", 3, "", "one-hot: double, left, right (planned)"),
        Field("command", 3, "m/s, m/s, rad/s", "velocity command (vx, vy, yaw rate)"),
        Field("prev_action", n_action, "", "previous action in [-1, 1]"),
    )


class ObservationLayout:
    """Names, slices and units of the observation vector (`env.unwrapped.observation_layout`)."""

    def __init__(self, foothold: bool, timing: bool = False, torso: bool = False) -> None:
        names = action_names(foothold, timing, torso)
        self.action_names = names
        self.fields = base_fields(len(names))
        self.slices: dict[str, slice] = {}
        start = 0
        for f in self.fields:
            self.slices[f.name] = slice(start, start + f.size)
            start += f.size
        self.size = start
        # `observe` writes these blocks by position
        assert self.slices["zmp_meas"].start == _N_SENSED
        assert self.slices["prev_action"].start == _N_FIXED

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def table(self) -> str:
        """The layout as a Markdown table (the env docstring and README show it)."""
        rows = ["| name | slice | unit | meaning |", "|---|---|---|---|"]
        for f in self.fields:
            s = self.slices[f.name]
            rows.append(f"| `{f.name}` | {s.start}:{s.stop} | {f.unit} | {f.doc} |")
        return "\n".join(rows)


def stance_side(support: int, alpha_left: float) -> str:
    """The stance sole: the support foot in single support, the loaded one in double support."""
    if support == Support.LEFT:
        return "left"
    if support == Support.RIGHT:
        return "right"
    return "left" if alpha_left >= 0.5 else "right"


@dataclass(frozen=True)
class Kinematics:
    """Measured (estimated) robot, world-aligned at the pelvis, from the sensors."""

    com: np.ndarray  # (3,)
    com_vel: np.ndarray  # (3,) relative to a fixed base point (base linear velocity unknown)
    soles: dict[str, tuple[np.ndarray, float, np.ndarray]]  # side -> (position, yaw, velocity)


class Estimator:
    """Forward kinematics of the nominal model from the encoders and the IMU."""

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.leg_q = np.array([model.joints[model.getJointId(j)].idx_q for j in LEG_JOINTS])
        self.leg_v = np.array([model.joints[model.getJointId(j)].idx_v for j in LEG_JOINTS])
        self.fids = {
            "left": model.getFrameId(LEFT_SOLE_SITE),
            "right": model.getFrameId(RIGHT_SOLE_SITE),
        }
        # the ankle F/T sites and, for the foot-weight compensation, each foot's nominal mass
        # and CoM in its site frame (the foot is the body of the ankle-roll joint, rigid below
        # the sensor)
        self.ft_fids = tuple(model.getFrameId(n) for n in ANKLE_FT_SITES)
        self._foot_com_site = []
        self._foot_mass = []
        for fid in self.ft_fids:
            frame = model.frames[fid]
            inertia = model.inertias[frame.parentJoint]
            self._foot_com_site.append(frame.placement.actInv(inertia.lever))
            self._foot_mass.append(float(inertia.mass))
        self._gravity_z = float(model.gravity.linear[2])
        self._v = np.zeros(model.nv)  # the velocity `kinematics` hands Pinocchio

    def kinematics(self, s: SensorFrame, q_rest: np.ndarray) -> Kinematics:
        """`q_rest`: Pinocchio configuration supplying the unsensed joints (arms, head)."""
        m, d = self.model, self.data
        q = q_rest.copy()
        q[:3] = 0.0
        w, x, y, z = s.quat_wxyz.tolist()
        q[3:7] = (x, y, z, w)
        q[self.leg_q] = s.q_leg
        v = self._v  # zero but for the entries set here
        v[3:6] = s.gyro  # free-flyer angular velocity in the base (IMU) frame
        v[self.leg_v] = s.qd_leg
        pin.centerOfMass(m, d, q, v, False)  # also runs first-order forward kinematics
        soles = {}
        for side, fid in self.fids.items():
            oMf = pin.updateFramePlacement(m, d, fid)
            r = oMf.rotation
            vel = pin.getFrameVelocity(m, d, fid, LWA).linear
            soles[side] = (oMf.translation.copy(), math.atan2(r[1, 0], r[0, 0]), vel.copy())
        return filled(Kinematics, com=d.com[0].copy(), com_vel=d.vcom[0].copy(), soles=soles)

    def ft_zmp(self, sf: SensorFrame, kin: Kinematics) -> tuple[float, float] | None:
        """After `kinematics(sf, ...)`: the ZMP from the sensed ankle wrenches (`sf`, noise
        included) in the estimated frames (world-aligned at the pelvis), by the formula of
        `sim.measure.zmp_of_feet`; None if no foot carries `FZ_MIN_N`."""
        feet = []
        sites = zip(("left", "right"), self._ft_sites(), strict=True)
        for k, (side, (rot, p, c)) in enumerate(sites):
            feet.append(
                (
                    rot,
                    sf.ankle_force[k].tolist(),
                    sf.ankle_torque[k].tolist(),
                    p,
                    c,
                    self._foot_mass[k] * self._gravity_z,
                    float(kin.soles[side][0][2]),
                )
            )
        return zmp_of_feet(feet)[0]

    def _ft_sites(self) -> list:
        """Per ankle F/T site (left, right), from the last `kinematics`: its rotation (9 floats,
        row-major), position (3) and the foot's CoM x, y (2), world-aligned at the pelvis."""
        m, d = self.model, self.data
        out = []
        for k, fid in enumerate(self.ft_fids):
            oMf = pin.updateFramePlacement(m, d, fid)
            rot = oMf.rotation
            p = oMf.translation
            c = p + rot @ self._foot_com_site[k]
            out.append((rot.ravel().tolist(), p.tolist(), c[:2].tolist()))
        return out

    def observe(
        self,
        tick,
        side: str,
        grav: np.ndarray,
        sf: SensorFrame,
        q_rest: np.ndarray,
        true_sole: tuple[float, float, float],
        phase: float,
        weight_n: float,
        command,
        prev_action: np.ndarray,
        zmp_estimated: bool,
    ) -> Observed:
        """The step's observation: the kinematics from the (noisy) sensors `grav`, `sf` and
        `q_rest` (as `kinematics`), the ZMP from the sensed wrenches in the estimated frames
        (`ft_zmp`) if `zmp_estimated` (observation version >= 1) else the simulator's relative
        to the true stance sole, and `observe` with the rest of the arguments."""
        kin = self.kinematics(sf, q_rest)
        zmp_sensed = self.ft_zmp(sf, kin) if zmp_estimated else True
        return observe(
            tick, side, grav, sf, kin, true_sole, phase, weight_n, command, prev_action, zmp_sensed
        )


_NO_NOISE = np.zeros(0)  # `observe_sim`'s empty noise and tilt


def _observed(obs: np.ndarray, aux: np.ndarray, no_zmp: bool) -> Observed:
    """`Observed` from the compiled observation's outputs (`EstimatorCore.observe`'s `aux`:
    the CoM and velocity errors, the true ZMP, the planned stance sole)."""
    a = aux.tolist()
    return filled(
        Observed,
        obs=obs,
        com_error_m=aux[0:2],
        com_vel_error=aux[2:4],
        zmp_true=None if no_zmp else (a[4], a[5]),
        plan_sole=(a[6], a[7], a[8], a[9]),
    )


class NativeEstimator(Estimator):
    """`Estimator` with its forward kinematics in compiled code (`mahru_gym.native`, the env's
    `native_ik`): one call per step instead of about 20 Pinocchio and NumPy calls. The same
    Pinocchio algorithms in the same order on the same model (it crosses over serialised), so
    the two agree to rounding (tests/test_native.py). `kinematics` and `ft_zmp` (by
    `zmp_of_feet`) are `Estimator`'s on the compiled kinematics; `observe` is the whole
    observation (kinematics, F/T ZMP and `observations.observe`) in one compiled call, the same
    expressions in the same order; `observe_sim` (after `bind_sim`) is the env's whole
    observation step on the simulator's data, the sensor read and noise included.

    Raises:
        NativeError: the core is not built (the message names the build command).
    """

    def __init__(self, model: pin.Model) -> None:
        from mahru_gym import native

        super().__init__(model)
        self._core = native.load().EstimatorCore(
            model.saveToString(),
            self.leg_q.astype(np.int32),
            self.leg_v.astype(np.int32),
            self.fids["left"],
            self.fids["right"],
            *self.ft_fids,
            *(np.asarray(c, dtype=float) for c in self._foot_com_site),
            *(mass * self._gravity_z for mass in self._foot_mass),
        )
        self._last: np.ndarray | None = None  # the last `kinematics` call's output (48,)
        self._sensed = np.empty(49)  # `observe`'s sensor block, in the core's order
        self._tick_block = np.empty(13)  # `observe_sim`'s tick block

    def kinematics(self, s: SensorFrame, q_rest: np.ndarray) -> Kinematics:
        """As `Estimator.kinematics` (the F/T sites' frames are kept for `ft_zmp`)."""
        out = self._core.kinematics(q_rest, s.quat_wxyz, s.gyro, s.q_leg, s.qd_leg)
        self._last = out
        soles = {
            "left": (out[6:9], float(out[9]), out[10:13]),
            "right": (out[13:16], float(out[16]), out[17:20]),
        }
        return filled(Kinematics, com=out[0:3], com_vel=out[3:6], soles=soles)

    def _ft_sites(self) -> list:
        if self._last is None:
            raise RuntimeError("NativeEstimator.ft_zmp needs a kinematics call first")
        f = self._last[20:].tolist()  # per site 14: rotation 9, position 3, foot CoM x, y
        return [(f[o : o + 9], f[o + 9 : o + 12], f[o + 12 : o + 14]) for o in (0, 14)]

    def bind_sim(self, model, reader, sole_sites, slip_bodies) -> None:
        """The simulated robot's sensors for `observe_sim`: the `mujoco.MjModel`, its
        `SensorReader`, the sole sites (left, right) and the bodies of the feet's slip."""
        self._core.bind_sim(
            reader.addresses().astype(np.int32),
            np.array(sole_sites, dtype=np.int32),
            np.array(slip_bodies, dtype=np.int32),
            model.nsensordata,
            model.nsite,
            model.nbody,
        )

    def observe_sim(
        self,
        model,
        data,
        tick,
        noise: np.ndarray | None,
        bias_rad: np.ndarray,
        tilt: np.ndarray | None,
        phase: float,
        weight_n: float,
        command,
        prev_action: np.ndarray,
        obs_v1: bool,
    ) -> tuple[Observed, np.ndarray]:
        """The env's observation step in one compiled call (`EstimatorCore.observe_sim`, after
        `bind_sim`): `SensorReader.read` on `data`, `add_sensor_noise` with the drawn `noise`
        (45,) (None: no sensor noise) and the IMU tilt `bias_rad` (its rotation `tilt`,
        `tilt_quaternion`), the stance sole (`stance_side`) and its true pose, and `observe`;
        also the feet's horizontal velocities (4,) (left x, y, right x, y), the slip's."""
        r = tick.reference
        z = tick.zmp
        b = self._tick_block  # filled in one assignment (fewer NumPy calls)
        cx, cy, _ = tick.com.tolist()
        vx, vy, _ = tick.com_vel.tolist()
        zf, zx, zy = (0.0, 0.0, 0.0) if z is None else (1.0, *z.tolist())
        b[:] = (int(r.support), zf, zx, zy, cx, cy, vx, vy, phase, weight_n, *command)
        obs, aux, slip = self._core.observe_sim(
            model._address,
            data._address,
            tick.control.ik.q,
            _NO_NOISE if noise is None else noise,
            bias_rad,
            _NO_NOISE if tilt is None else tilt,
            obs_v1,
            r.left_foot,
            r.right_foot,
            r.com,
            r.com_vel,
            r.zmp,
            b,
            np.asarray(prev_action, dtype=float),
        )
        return _observed(obs, aux, z is None), slip.tolist()

    def observe(
        self,
        tick,
        side: str,
        grav: np.ndarray,
        sf: SensorFrame,
        q_rest: np.ndarray,
        true_sole: tuple[float, float, float],
        phase: float,
        weight_n: float,
        command,
        prev_action: np.ndarray,
        zmp_estimated: bool,
    ) -> Observed:
        """As `Estimator.observe`, in one compiled call (`EstimatorCore.observe`; `ft_zmp`
        still reads the frames of the last `kinematics` call, not of this one)."""
        x = self._sensed
        x[0:4] = sf.quat_wxyz
        x[4:7] = grav
        x[7:10] = sf.gyro
        x[10:13] = sf.accel
        x[13:25] = sf.q_leg
        x[25:37] = sf.qd_leg
        x[37:43] = sf.ankle_force.ravel()
        x[43:49] = sf.ankle_torque.ravel()
        r = tick.reference
        z = tick.zmp
        com, cv = tick.com.tolist(), tick.com_vel.tolist()
        scalars = np.array(
            [
                int(r.support),
                0 if side == "left" else 1,
                *true_sole,
                *((0.0, 0.0, 0.0) if z is None else (1.0, float(z[0]), float(z[1]))),
                com[0],
                com[1],
                cv[0],
                cv[1],
                phase,
                weight_n,
                *command,
            ]
        )
        obs, aux = self._core.observe(
            q_rest,
            x,
            r.left_foot,
            r.right_foot,
            r.com,
            r.com_vel,
            r.zmp,
            scalars,
            np.asarray(prev_action, dtype=float),
            zmp_estimated,
        )
        return _observed(obs, aux, z is None)


@functools.lru_cache(maxsize=8)
def _noise_std(*per_channel: float) -> np.ndarray:
    """Noise std per channel of `add_sensor_noise`'s single draw (45,): gravity 3, gyro 3,
    accel 3, joint positions 12, joint velocities 12, ankle forces 6, ankle torques 6. Read-only:
    cached per config (it does not change within an env)."""
    std = np.repeat(per_channel, (3, 3, 3, 12, 12, 6, 6))
    std.flags.writeable = False
    return std


def tilt_quaternion(bias_rad) -> np.ndarray | None:
    """The rotation (w, x, y, z) of the tilt `bias_rad` (roll, pitch) [rad] about the IMU's own
    x and y axes, `exp([roll, pitch, 0])`; None for no tilt."""
    bx, by = float(bias_rad[0]), float(bias_rad[1])
    angle = math.hypot(bx, by)
    if angle == 0.0:
        return None
    k = math.sin(0.5 * angle) / angle
    return np.array([math.cos(0.5 * angle), k * bx, k * by, 0.0])


def tilted(quat_wxyz: np.ndarray, bias_rad) -> np.ndarray:
    """The orientation `quat_wxyz` (w, x, y, z) turned by the tilt `bias_rad` (roll, pitch)
    [rad] about the IMU's own x and y axes: `R exp([roll, pitch, 0])`."""
    t = tilt_quaternion(bias_rad)
    if t is None:
        return np.array(quat_wxyz, dtype=float)
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(quat_wxyz, dtype=float), t)
    return out


def noise_draw(config, rng: np.random.Generator) -> np.ndarray:
    """One step's white sensor noise (45,) of `add_sensor_noise`: one draw for all channels
    (standard normals scaled per channel; `_noise_std`'s order)."""
    c = config
    std = _noise_std(
        c.noise_gravity,
        c.noise_gyro,
        c.noise_accel,
        c.noise_joint_pos,
        c.noise_joint_vel,
        c.noise_force_n,
        c.noise_torque_nm,
    )
    return rng.standard_normal(std.size) * std


def add_sensor_noise(
    sf: SensorFrame, config, rng: np.random.Generator, bias_rad: np.ndarray
) -> tuple[np.ndarray, SensorFrame]:
    """The unit gravity direction in the IMU frame (3,) and the sensor frame, with the
    config's white noise (`noise_*`) and the episode's IMU tilt bias (`bias_rad` (2,): roll,
    pitch) added; unchanged when `sensor_noise` is off.

    The bias is an error of the IMU's orientation estimate: with `config.obs_version` 1 it
    turns the returned frame's `quat_wxyz` (what the kinematics use) and the gravity direction
    comes from that orientation; with 0 (the shipped policies' observation) only the gravity
    direction carries it, to first order, and the orientation stays the true one."""
    grav = sf.gravity_in_imu
    if not config.sensor_noise:
        return grav, sf
    quat = sf.quat_wxyz
    if config.obs_version >= 1:
        quat = tilted(quat, bias_rad)
        grav = gravity_in_frame(quat)
    w = noise_draw(config, rng)
    if config.obs_version >= 1:
        grav = grav + w[0:3]
    else:
        bx, by = bias_rad
        grav = grav + np.array([by, -bx, 0.0]) + w[0:3]
    noisy = filled(
        SensorFrame,
        quat_wxyz=quat,
        gyro=sf.gyro + w[3:6],
        accel=sf.accel + w[6:9],
        q_leg=sf.q_leg + w[9:21],
        qd_leg=sf.qd_leg + w[21:33],
        ankle_force=sf.ankle_force + w[33:39].reshape(sf.ankle_force.shape),
        ankle_torque=sf.ankle_torque + w[39:45].reshape(sf.ankle_torque.shape),
    )
    return grav, noisy


@dataclass(frozen=True)
class Observed:
    """One step's observation and the privileged quantities of the reward.

    Attributes:
        obs: the observation (n,) float32, in `ObservationLayout` order, clipped to OBS_BOUND
            (NaN, only when the simulation diverges, as 0).
        com_error_m: true CoM minus plan, relative to the true vs planned stance sole (2,) [m].
        com_vel_error: the same for the CoM velocity (2,) [m/s].
        zmp_true: F/T ZMP relative to the true stance sole (x, y) [m], None if no foot loads.
        plan_sole: planned stance sole (x, y, cos yaw, sin yaw) [m, m, -, -].
    """

    obs: np.ndarray
    com_error_m: np.ndarray
    com_vel_error: np.ndarray
    zmp_true: tuple[float, float] | None
    plan_sole: tuple[float, float, float, float]


def _into(c: float, s: float, x: float, y: float) -> tuple[float, float]:
    """World-plane vector (x, y) in a yaw frame with cos/sin (c, s)."""
    return c * x + s * y, -s * x + c * y


def observe(
    tick,
    side: str,
    grav: np.ndarray,
    sf: SensorFrame,
    kin: Kinematics,
    true_sole: tuple[float, float, float],
    phase: float,
    weight_n: float,
    command,
    prev_action: np.ndarray,
    zmp_sensed: tuple[float, float] | None | bool = True,
) -> Observed:
    """Assemble the observation from the (noisy) sensors `grav`, `sf`, the estimated
    kinematics `kin`, the plan (`tick.reference`) and the stance `side`; and the reward's
    privileged CoM errors from the simulator (`tick.com`, `tick.com_vel`, the true stance sole
    `true_sole` = (x, y, yaw) [m, m, rad]). Plane frame changes are written out in floats (this
    runs every step). `zmp_sensed`: the observation's ZMP, the F/T ZMP in the estimated frames
    (world-aligned at the pelvis, `Estimator.ft_zmp`; None: no foot loaded), or True for the
    simulator's F/T ZMP relative to the true stance sole (observation version 0)."""
    r = tick.reference
    plan = r.left_foot if side == "left" else r.right_foot
    other = r.right_foot if side == "left" else r.left_foot
    # planned stance-sole frame (yaw only)
    px, py, pz, pyaw = plan[:4].tolist()
    pc, ps = math.cos(pyaw), math.sin(pyaw)
    # measured (estimated) robot relative to the measured stance sole
    p_s, yaw_s, v_s = kin.soles[side]
    mc, ms = math.cos(yaw_s), math.sin(yaw_s)
    mx, my, mz = p_s.tolist()
    cx, cy, cz = kin.com.tolist()
    dx, dy = cx - mx, cy - my
    wx, wy, wz = kin.com_vel.tolist()
    sx, sy, sz = v_s.tolist()
    vx, vy = wx - sx, wy - sy
    # F/T ZMP (world) relative to the true stance sole
    tx, ty, tyaw = true_sole
    tc, ts = math.cos(tyaw), math.sin(tyaw)
    if tick.zmp is not None:
        zx, zy = float(tick.zmp[0]) - tx, float(tick.zmp[1]) - ty
        zmp_true = _into(tc, ts, zx, zy)
    else:
        zmp_true = None
    if zmp_sensed is True:
        zmp_obs = zmp_true
    elif zmp_sensed is None:
        zmp_obs = None
    else:  # estimated frames: relative to the measured stance sole, its yaw frame
        zmp_obs = _into(mc, ms, float(zmp_sensed[0]) - mx, float(zmp_sensed[1]) - my)
    gx, gy, gz = r.com[:3].tolist()
    ex, ey = gx - px, gy - py
    com_plan = (*_into(pc, ps, ex, ey), gz - pz)
    rvx, rvy = float(r.com_vel[0]), float(r.com_vel[1])
    com_vel_plan = _into(pc, ps, rvx, rvy)
    ex, ey = float(r.zmp[0]) - px, float(r.zmp[1]) - py
    ox, oy = float(other[0]) - px, float(other[1]) - py
    two_pi_phase = 2 * math.pi * phase
    # the sensor arrays by slices, the 26 plan and estimate scalars in one assignment
    obs = np.empty(_N_FIXED + len(prev_action))
    obs[0:3] = grav
    obs[3:6] = sf.gyro
    obs[6:9] = sf.accel
    obs[6:9] /= GRAVITY
    obs[9:21] = sf.q_leg
    obs[21:33] = sf.qd_leg
    obs[33:39] = sf.ankle_force.ravel()
    obs[33:39] /= weight_n
    obs[39:45] = sf.ankle_torque.ravel()
    obs[39:45] /= 0.1 * weight_n
    obs[_N_SENSED:_N_FIXED] = (
        *(zmp_obs if zmp_obs is not None else (0.0, 0.0)),
        *_into(mc, ms, dx, dy),
        cz - mz,
        *_into(mc, ms, vx, vy),
        wz - sz,
        *com_plan,
        *com_vel_plan,
        *_into(pc, ps, ex, ey),
        *_into(pc, ps, ox, oy),
        wrap_angle(float(other[3]) - pyaw),
        math.sin(two_pi_phase),
        math.cos(two_pi_phase),
        *_SUPPORT_ONE_HOT[int(r.support)],
        *command,
    )
    obs[_N_FIXED:] = prev_action
    # clipped in float64, then cast: a finite value beyond float32's range (a diverging state)
    # becomes +-OBS_BOUND, not inf; NaN becomes 0 (the episode ends there). For every other value
    # this is the cast then the clip, bit for bit.
    if not math.isfinite(obs.sum()) and not np.isfinite(obs).all():  # diverged: the episode ends
        obs = np.nan_to_num(obs, nan=0.0, posinf=OBS_BOUND, neginf=-OBS_BOUND)
    # = np.clip(obs, -OBS_BOUND, OBS_BOUND) (about 1 us less: 2.7 -> 1.7 us timed alone)
    np.minimum(obs, OBS_BOUND, out=obs)
    np.maximum(obs, -OBS_BOUND, out=obs)
    obs = obs.astype(np.float32)
    # privileged: the true CoM relative to the true stance sole, against the plan
    kx, ky = _into(tc, ts, float(tick.com[0]) - tx, float(tick.com[1]) - ty)
    kvx, kvy = _into(tc, ts, float(tick.com_vel[0]), float(tick.com_vel[1]))
    return Observed(
        obs=obs,
        com_error_m=np.array([kx - com_plan[0], ky - com_plan[1]]),
        com_vel_error=np.array([kvx - com_vel_plan[0], kvy - com_vel_plan[1]]),
        zmp_true=zmp_true,
        plan_sole=(px, py, pc, ps),
    )
