"""The env's estimator against the simulator's truth: the IMU's gravity direction at any
orientation, and the forward kinematics of the nominal model from the encoders and the IMU
(CoM and CoM velocity relative to each sole) along a walk. Without sensor noise and on the
nominal model, the estimate is the simulated robot to rounding of the two kinematics; a
transposed IMU rotation or a flipped gyro sign (each seen failing here, and nowhere else off
the compiled path's comparison) moves them by centimetres or centimetres per second."""

from __future__ import annotations

import mujoco
import numpy as np

from mahru_gym.envs.observations import Estimator
from mahru_gym.sim.sensors import SensorReader, gravity_in_frame
from mahru_gym.sim.session import EndReason, WalkSession
from mahru_gym.walking.build import reference_for_path


def test_gravity_in_frame_is_world_down_in_the_frame_at_any_orientation():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        r = np.empty(9)
        mujoco.mju_quat2Mat(r, q)  # world from frame, row-major
        want = r.reshape(3, 3).T @ np.array([0.0, 0.0, -1.0])
        np.testing.assert_allclose(gravity_in_frame(q), want, atol=1e-12)


def test_the_estimated_com_and_its_velocity_relative_to_each_sole_are_the_simulators():
    s = WalkSession()
    m, d = s.model, s.data
    s.reset(reference_for_path("straight", steps=4))
    reader, est = SensorReader(m), Estimator(s.pin_model)
    worst_pos = worst_vel = 0.0
    fastest = 0.0
    ticks = 0
    while True:
        tick = s.step()
        if s.end is not None:
            break
        ticks += 1
        kin = est.kinematics(reader.read(d), tick.control.ik.q)
        mujoco.mj_subtreeVel(m, d)
        com, com_vel = d.subtree_com[s.root_body], d.subtree_linvel[s.root_body]
        fastest = max(fastest, float(np.abs(com_vel).max()))
        for k, side in enumerate(("left", "right")):
            sole = s.sensors.sole_ids[k]
            v6 = np.zeros(6)  # the sole site's (angular, linear) velocity, world axes
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sole, v6, 0)
            p_est, _, v_est = kin.soles[side]
            worst_pos = max(worst_pos, np.abs((kin.com - p_est) - (com - d.site_xpos[sole])).max())
            worst_vel = max(worst_vel, np.abs((kin.com_vel - v_est) - (com_vel - v6[3:])).max())
    assert s.end.reason is EndReason.DONE, s.end
    assert ticks > 200
    assert fastest > 0.15  # a walk, not a stand: the velocities are there to get wrong
    assert worst_pos < 1e-4, f"CoM relative to a sole off by {worst_pos * 1e3:.3f} mm"
    assert worst_vel < 2e-3, f"CoM velocity relative to a sole off by {worst_vel:.4f} m/s"
