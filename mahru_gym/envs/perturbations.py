"""Disturbances drawn from the env's seeded generator: random pushes and domain randomization.

Randomization changes the *simulated* model only; the controller keeps planning on the nominal
robot (`WalkSession`), so a randomized mass or gain is a real disturbance, as on hardware.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mahru_gym.envs.config import EnvConfig
from mahru_gym.robot.model import FOOT_GEOMS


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


def draw_push(rng: np.random.Generator, c: EnvConfig, after_s: float) -> PushDraw:
    """The next random push, at least `push_interval_min_s` after `after_s`."""
    return PushDraw(
        start_s=after_s + rng.uniform(c.push_interval_min_s, c.push_interval_max_s),
        duration_s=rng.uniform(c.push_duration_min_s, c.push_duration_max_s),
        impulse_ns=rng.uniform(c.push_impulse_min_ns, c.push_impulse_max_ns),
        direction_rad=rng.uniform(-np.pi, np.pi),
    )


class Randomizer:
    """Restores the nominal simulated model at every reset, then (optionally) randomizes it."""

    FIELDS = (
        "geom_friction",
        "body_mass",
        "body_inertia",
        "body_ipos",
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
