"""Measurements from the simulated sensors: ZMP from the ankle F/T sensors, contact CoP, pose.

Sensor convention (measured, see `robot/assets/README.md`): each ankle F/T reads the wrench that
the ankle link exerts on the foot, in the `*_ankle_ft` site frame, torque about the site. The
ground reaction on a foot is then `f_g = -f - m_foot g` and `tau_g = -tau - r_c x (m_foot g)`
(foot inertia neglected, its weight compensated; `r_c` from the sensor to the foot's CoM).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mahru_gym.robot.names import ANKLE_FT_SITES, SOLE_SITES

FZ_MIN_N = 15.0  # a foot carrying less than this does not count for the ZMP


@dataclass(frozen=True)
class FootWrenchSensors:
    """Ids and constants of the two ankle F/T sensors (left, right)."""

    site_ids: tuple[int, int]
    sole_ids: tuple[int, int]
    force_adr: tuple[int, int]
    torque_adr: tuple[int, int]
    foot_body_ids: tuple[int, int]
    # the foot's mass below the sensor [kg], read when the session is built: under domain
    # randomization (link masses +-10 %) the weight compensation keeps this nominal mass, as a
    # robot's own estimator would (about 1 N of a 250 N load), while the foot's CoM position is
    # the simulated one's (`xipos`)
    foot_mass: tuple[float, float]

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> FootWrenchSensors:
        sites = tuple(model.site(n).id for n in ANKLE_FT_SITES)
        bodies = tuple(int(model.site_bodyid[s]) for s in sites)
        return cls(
            site_ids=sites,
            sole_ids=tuple(model.site(n).id for n in SOLE_SITES),
            force_adr=tuple(
                int(model.sensor(f"{s}_ankle_force").adr[0]) for s in ("left", "right")
            ),
            torque_adr=tuple(
                int(model.sensor(f"{s}_ankle_torque").adr[0]) for s in ("left", "right")
            ),
            foot_body_ids=bodies,
            foot_mass=tuple(float(model.body_mass[b]) for b in bodies),
        )


def zmp_of_feet(feet) -> tuple[tuple[float, float] | None, list[float]]:
    """The ZMP of the ground reactions under the feet, from each foot's F/T wrench (float
    arithmetic; the formula of `ft_zmp`).

    Args:
        feet: per foot `(rot, f, tau, p, c, w, sole_z)`: the sensor site's rotation (9 floats,
            row-major, site to world axes), the F/T force and torque in the site frame (3 floats
            each) [N, N m], the site position (3) and the foot's CoM (x, y) in world axes [m],
            the foot's weight along z (`mass * gravity_z`, negative) [N] and the sole's height
            [m].

    Returns:
        The ZMP (x, y) [m] (None if no foot carries `FZ_MIN_N`) and each foot's vertical ground
        reaction [N].
    """
    num_x = num_y = den = 0.0
    fz = []
    for (r0, r1, r2, r3, r4, r5, r6, r7, r8), (f0, f1, f2), (t0, t1, t2), p, c, w, sole_z in feet:
        px, py, pz = p
        cx, cy = c
        # ground reaction: f_g = -(R f + w e_z), tau_g = -R tau - r_c x (0, 0, w)
        gx = -(r0 * f0 + r1 * f1 + r2 * f2)
        gy = -(r3 * f0 + r4 * f1 + r5 * f2)
        gzf = -(r6 * f0 + r7 * f1 + r8 * f2 + w)
        tx = -(r0 * t0 + r1 * t1 + r2 * t2) - (cy - py) * w
        ty = -(r3 * t0 + r4 * t1 + r5 * t2) + (cx - px) * w
        fz.append(gzf)
        if gzf < FZ_MIN_N:
            continue
        h = pz - sole_z
        num_x += (px - (ty + h * gx) / gzf) * gzf
        num_y += (py + (tx - h * gy) / gzf) * gzf
        den += gzf
    return ((num_x / den, num_y / den) if den > 0 else None), fz


def ground_wrenches(model: mujoco.MjModel, data: mujoco.MjData, s: FootWrenchSensors):
    """Ground reaction `(force (3,), torque (3,) about the sensor, sensor position (3,))` per
    foot, world frame [N, N m, m]. Gravity is taken along world z (as in the scenes)."""
    gz = model.opt.gravity[2]
    out = []
    for k in range(2):
        rot = data.site_xmat[s.site_ids[k]].reshape(3, 3)
        a = s.force_adr[k]
        b = s.torque_adr[k]
        f = rot @ data.sensordata[a : a + 3]
        tau = rot @ data.sensordata[b : b + 3]
        pos = data.site_xpos[s.site_ids[k]]
        w = s.foot_mass[k] * gz  # foot weight, along z
        r_c = data.xipos[s.foot_body_ids[k]] - pos
        f[2] += w
        # tau_g = -tau - r_c x (0, 0, w)
        tau_g = np.array([-tau[0] - r_c[1] * w, -tau[1] + r_c[0] * w, -tau[2]])
        out.append((-f, tau_g, pos.copy()))
    return out


def ft_zmp(
    model: mujoco.MjModel, data: mujoco.MjData, s: FootWrenchSensors
) -> tuple[np.ndarray | None, np.ndarray]:
    """Measured ZMP (2,) [m] from both ankle F/T sensors (standard two-foot formula), or None if
    neither foot carries `FZ_MIN_N`; and the vertical loads (2,) [N]."""
    num, den = np.zeros(2), 0.0
    fz = np.zeros(2)
    for k, (f, tau, pos) in enumerate(ground_wrenches(model, data, s)):
        fz[k] = f[2]
        if f[2] < FZ_MIN_N:
            continue
        h = pos[2] - data.site_xpos[s.sole_ids[k]][2]
        p = np.array([pos[0] - (tau[1] + h * f[0]) / f[2], pos[1] + (tau[0] - h * f[1]) / f[2]])
        num += p * f[2]
        den += f[2]
    return (num / den if den > 0 else None), fz


def contact_cop(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray | None:
    """Centre of pressure (2,) [m] of the robot's contacts with the floor (geoms of the world
    body), from MuJoCo's contact forces: ground truth for the F/T estimate on flat ground."""
    num, den = np.zeros(2), 0.0
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if (b1 == 0) == (b2 == 0):  # not a robot-floor contact (e.g. foot on foot)
            continue
        mujoco.mj_contactForce(model, data, i, f6)
        f_world = c.frame.reshape(3, 3).T @ f6[:3]  # force on geom2 from geom1... in world axes
        fz = f_world[2] if b1 == 0 else -f_world[2]  # vertical force of the floor on the robot
        num += c.pos[:2] * fz
        den += fz
    return num / den if den > 1e-6 else None


def pelvis_pose(data: mujoco.MjData, b: int) -> tuple[np.ndarray, float, float]:
    """Pelvis (body id `b`) position (3,) [m], yaw [rad] and tilt from vertical [rad]."""
    rot = data.xmat[b].reshape(3, 3)
    yaw = float(np.arctan2(rot[1, 0], rot[0, 0]))
    tilt = float(np.arccos(np.clip(rot[2, 2], -1.0, 1.0)))
    return data.xpos[b].copy(), yaw, tilt
