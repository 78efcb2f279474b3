"""Disturbances drawn from the env's seeded generator: random pushes and domain randomization.

Randomization changes the *simulated* model only; the controller keeps planning on the nominal
robot (`WalkSession`), so a randomized mass or gain is a real disturbance, as on hardware.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mahru_gym.config import finite_float, real_array, short_repr
from mahru_gym.envs.config import EnvConfig
from mahru_gym.errors import ConfigError
from mahru_gym.robot.names import FOOT_GEOMS
from mahru_gym.sim.session import off_steps_message, physics_steps
from mahru_gym.walking.footsteps import mean_heading, wrap_angle


@dataclass(frozen=True)
class PushDraw:
    """A random push: start [s since reset], duration [s], impulse [N s], direction in the
    heading frame [rad] (0 forward, pi/2 left)."""

    start_s: float
    duration_s: float
    impulse_ns: float
    direction_rad: float

    @property
    def force_heading_n(self) -> np.ndarray:
        f = self.impulse_ns / self.duration_s
        return np.array([f * np.cos(self.direction_rad), f * np.sin(self.direction_rad), 0.0])


def lateral_factor(direction_rad: float, lateral_scale: float) -> float:
    """Radius in `direction_rad` (heading frame) of an ellipse with semi-axes 1 (forward /
    backward) and `lateral_scale` (sideways): the factor on a push's impulse range."""
    c, s = math.cos(direction_rad), math.sin(direction_rad)
    return 1.0 / math.sqrt(c * c + (s / lateral_scale) ** 2)


#: the largest push force component `PushQueue.schedule` takes [N]: far past what the 50 kg
#: robot survives (1e7 N for 0.1 s already makes MuJoCo reset on a warning, an episode's
#: `DIVERGED` end), and a bound where the force's turn into the world frame cannot overflow
PUSH_FORCE_MAX_N = 1e9


def draw_push(
    rng: np.random.Generator, c: EnvConfig, after_s: float, timestep_s: float
) -> PushDraw:
    """The next random push, at least `push_interval_min_s` after `after_s`. Its duration is
    U(`push_duration_min_s`, `push_duration_max_s`) rounded to whole physics steps of
    `timestep_s` (a push acts on whole steps: `WalkSession.push`; a duration on them, as the
    default 0.1 s, stays as drawn), so its force times its duration is the impulse drawn. Its
    impulse is U(`push_impulse_min_ns`, `push_impulse_max_ns`) times `lateral_factor` of its
    direction: with `push_lateral_scale` < 1 the range shrinks sideways, where the support is
    narrower (the LIPM bounds of docs/METHOD.md §14 are about half the sagittal ones); 1 keeps it
    round (and the draws identical)."""
    start = after_s + rng.uniform(c.push_interval_min_s, c.push_interval_max_s)
    duration = rng.uniform(c.push_duration_min_s, c.push_duration_max_s)
    n = physics_steps(duration, timestep_s)  # (whole steps to 1e-3 of one, as the session takes)
    if n is None or abs(duration - n * timestep_s) > 1e-10:  # the force: impulse / steps applied
        duration = max(1, round(duration / timestep_s)) * timestep_s
    impulse = rng.uniform(c.push_impulse_min_ns, c.push_impulse_max_ns)
    direction = rng.uniform(-np.pi, np.pi)
    if c.push_lateral_scale != 1.0:
        impulse *= lateral_factor(direction, c.push_lateral_scale)
    return PushDraw(start, duration, impulse, direction)


class PushQueue:
    """The pushes of one episode not yet handed to the `WalkSession`: scheduled ones
    (`schedule`) and, with `config.pushes`, the stream of random ones.

    A push in the "heading" frame is turned into the world frame at the planned heading of the
    tick it starts in, and frozen for its duration. `info` describes the last push released.
    `phase()` is the gait phase of the coming tick (read only for `push_liftoff_window`).
    """

    def __init__(self, rng: np.random.Generator, config: EnvConfig, phase, timestep_s: float):
        self.phase = phase
        self.timestep_s = timestep_s  # the physics step [s]: a push lasts whole steps
        self.pending: list[tuple[np.ndarray, float, float, str]] = []
        self.next_random: PushDraw | None = (
            draw_push(rng, config, 0.0, timestep_s) if config.pushes else None
        )
        self.info: dict | None = None
        self.released = 0  # pushes handed to the session so far (a step's info reads its count)

    def schedule(self, force_n, duration_s: float, start_s: float, frame: str, now_s: float):
        """Validate and queue a push (see `MahruWalkEnv.schedule_push`)."""
        # real numbers only (booleans, complex numbers and strings are no force), copied: the
        # caller may reuse its array
        f = real_array(force_n, copy=True)
        if f is None or f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ConfigError(
                f"force_n: expected 3 finite real numbers [N] (no booleans, complex numbers or "
                f"strings), got {short_repr(force_n)}"
            )
        size = float(np.abs(f).max())
        if not size <= PUSH_FORCE_MAX_N:  # (finite, but turned into the world frame it overflowed)
            raise ConfigError(
                f"force_n: a component of {size:.4g} N is out of range; allowed "
                f"[-{PUSH_FORCE_MAX_N:.0e}, {PUSH_FORCE_MAX_N:.0e}] N each"
            )
        if finite_float(duration_s) is None:
            raise ConfigError(
                f"duration_s: expected a number in (0, 5] s, got {short_repr(duration_s)}"
            )
        if not 0 < duration_s <= 5.0:
            raise ConfigError(f"duration_s = {duration_s!r} is out of range; allowed (0, 5] s")
        off = off_steps_message("duration_s", duration_s, self.timestep_s)
        if off is not None:
            raise ConfigError(f"{off}; allowed (0, 5] s")
        if frame not in ("heading", "world"):
            raise ConfigError(f"frame = {frame!r}; allowed: 'heading', 'world'")
        if finite_float(start_s) is None:
            raise ConfigError(
                f"start_s: expected a time [s since reset] or None, got {short_repr(start_s)}"
            )
        if start_s < now_s - 1e-9:
            raise ConfigError(f"start_s = {start_s!r}: must be >= the current time {now_s:.3f} s")
        self.pending.append((f, float(duration_s), float(start_s), frame))

    def release(self, session, body_id: int, sample, rng, config: EnvConfig) -> None:
        """Hand the pushes starting within the coming control tick to `session` (on `body_id`);
        `sample` is the tick's reference sample (its planned heading). With
        `push_liftoff_window` < 0.5 a random push that is due waits for a tick whose gait phase
        (`self.phase()`, in [0, 1): 0 and 0.5 the lift-offs) is within the window after a
        lift-off, and starts then; the next draw counts from its real end. Before the first
        lift-off the phase is 0 (in the window: a push then starts as drawn); once a walk has
        ended in a stand the phase stays just short of a lift-off, so a push due then waits for
        the next walk."""
        nxt = self.next_random
        if nxt is None and not self.pending:
            return
        horizon = session.sim_time + session.dt - 1e-9
        if nxt is not None and nxt.start_s <= horizon:
            w = config.push_liftoff_window
            if w >= 0.5 or self.phase() % 0.5 < w:
                # as drawn, or in the window at this tick (maybe after waiting for it)
                start = nxt.start_s if w >= 0.5 else max(nxt.start_s, session.sim_time)
                self.pending.append((nxt.force_heading_n, nxt.duration_s, start, "heading"))
                self.next_random = draw_push(rng, config, start + nxt.duration_s, self.timestep_s)
        keep = []
        for f, dur, start, frame in self.pending:
            if start > horizon:
                keep.append((f, dur, start, frame))
                continue
            heading = mean_heading(float(sample.left_foot[3]), float(sample.right_foot[3]))
            yaw = heading if frame == "heading" else 0.0
            c, s = np.cos(-yaw), np.sin(-yaw)
            fx, fy = float(f[0]), float(f[1])
            world = np.array([c * fx + s * fy, -s * fx + c * fy, f[2]])
            t0 = max(start, session.sim_time)
            session.push(body_id, world, t0, dur)
            self.released += 1
            self.info = {
                "force_n": world.tolist(),
                "duration_s": dur,
                "impulse_ns": float(np.linalg.norm(world) * dur),
                "direction_rad": float(math.atan2(f[1], f[0]))
                if frame == "heading"
                else float(wrap_angle(math.atan2(world[1], world[0]) - heading)),
                "start_s": t0,
            }
        self.pending = keep


class Randomizer:
    """Restores the nominal simulated model at every reset, then (optionally) randomizes it."""

    FIELDS = (
        "geom_friction",
        "body_mass",
        "body_inertia",
        "body_ipos",
        "body_sameframe",
        "actuator_gainprm",
        "actuator_biasprm",
        "actuator_forcerange",
    )

    def __init__(self, model: mujoco.MjModel) -> None:
        self.nominal = {f: getattr(model, f).copy() for f in self.FIELDS}
        self.feet = [model.geom(n).id for n in FOOT_GEOMS]

    def apply(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        rng: np.random.Generator | None,
        c: EnvConfig,
    ) -> dict[str, float]:
        """Restore, then randomize if `rng` is given; returns a summary of what was drawn.
        Returns the actuation latency to use [s]."""
        for f, v in self.nominal.items():
            getattr(model, f)[:] = v
        if rng is None:
            mujoco.mj_setConst(model, data)
            return {"latency_s": 0.0}
        # the feet have contact priority: their friction is the contact's
        mu = rng.uniform(c.friction_min, c.friction_max)
        model.geom_friction[self.feet, 0] = mu
        nb = model.nbody
        scale = rng.uniform(1 - c.mass_scale, 1 + c.mass_scale, nb)
        scale[0] = 1.0  # the world body
        model.body_mass[:] *= scale
        model.body_inertia[:] *= scale[:, None]
        model.body_ipos[1:] += rng.uniform(-c.com_shift_m, c.com_shift_m, (nb - 1, 3))
        # A body compiled with its CoM at its origin is flagged `body_sameframe` BODY, and the
        # kinematics then put its CoM at the body origin whatever `body_ipos` says; before
        # MuJoCo 4 `mj_setConst` does not recompute the flag (3.2.7 and 3.5: 8 links' shifts
        # ignored). Their inertial frame keeps the body's orientation (BODYROT).
        same = model.body_sameframe
        same[same == mujoco.mjtSameFrame.mjSAMEFRAME_BODY] = mujoco.mjtSameFrame.mjSAMEFRAME_BODYROT
        same[0] = mujoco.mjtSameFrame.mjSAMEFRAME_BODY  # the world body
        nu = model.nu
        kp = rng.uniform(1 - c.kp_scale, 1 + c.kp_scale, nu)
        kv = rng.uniform(1 - c.kp_scale, 1 + c.kp_scale, nu)
        model.actuator_gainprm[:, 0] *= kp
        model.actuator_biasprm[:, 1] *= kp  # biasprm = (0, -kp, -kv)
        model.actuator_biasprm[:, 2] *= kv
        model.actuator_forcerange[:] *= rng.uniform(1 - c.torque_limit_scale, 1.0, nu)[:, None]
        mujoco.mj_setConst(model, data)
        latency = rng.uniform(0.0, c.latency_max_s)
        return {
            "friction": float(mu),
            "mass_kg": float(model.body_mass.sum()),
            "latency_s": float(latency),
        }
