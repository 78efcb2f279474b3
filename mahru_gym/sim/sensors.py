"""The robot's own sensors, read from the MJCF's sensors: pelvis IMU, leg encoders, ankle F/T.

Only what a real MAHRU-R measures (no simulator state): `SensorReader.read(data)` returns a
`SensorFrame`; noise and bias are added by the caller (the env draws them from its generator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mahru_gym.frozen import filled
from mahru_gym.robot.names import (
    FORCE_SENSORS,
    IMU_ACCEL_SENSOR,
    IMU_GYRO_SENSOR,
    IMU_QUAT_SENSOR,
    LEG_JOINTPOS_SENSORS,
    LEG_JOINTVEL_SENSORS,
    TORQUE_SENSORS,
)


def gravity_in_frame(quat_wxyz: np.ndarray) -> np.ndarray:
    """Unit gravity direction (3,) in the frame of orientation `quat_wxyz` (w, x, y, z; world
    from frame): (0, 0, -1) when upright."""
    w, x, y, z = quat_wxyz.tolist()
    # third row of R (world from frame) is the world z axis in the frame
    r0, r1, r2 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    n = -max(math.sqrt(r0 * r0 + r1 * r1 + r2 * r2), 1e-12)
    return np.array([r0 / n, r1 / n, r2 / n])


@dataclass(frozen=True)
class SensorFrame:
    """One reading. Frames: IMU quantities in the IMU (pelvis) frame; F/T in the sensor sites.

    Attributes:
        quat_wxyz: IMU orientation (4,), w, x, y, z (world from IMU).
        gyro: angular velocity (3,) [rad/s].
        accel: specific force (3,) [m/s^2] (reads +g upward when still).
        q_leg: leg joint angles (12,) [rad], `LEG_JOINTS` order.
        qd_leg: leg joint velocities (12,) [rad/s].
        ankle_force: (2, 3) [N], left, right: the ankle link on the foot, sensor frame.
        ankle_torque: (2, 3) [N m].
    """

    quat_wxyz: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    q_leg: np.ndarray
    qd_leg: np.ndarray
    ankle_force: np.ndarray
    ankle_torque: np.ndarray

    @property
    def gravity_in_imu(self) -> np.ndarray:
        """Unit gravity direction (3,) in the IMU frame (0, 0, -1 when upright)."""
        return gravity_in_frame(self.quat_wxyz)


class SensorReader:
    """Addresses of the sensors in `data.sensordata` for one compiled model."""

    def __init__(self, model: mujoco.MjModel) -> None:
        def adr(name: str, n: int) -> np.ndarray:
            s = model.sensor(name)
            if int(s.dim[0]) != n:
                raise ValueError(f"sensor {name!r}: expected dimension {n}, got {s.dim[0]}")
            return np.arange(int(s.adr[0]), int(s.adr[0]) + n)

        self._quat = adr(IMU_QUAT_SENSOR, 4)
        self._gyro = adr(IMU_GYRO_SENSOR, 3)
        self._accel = adr(IMU_ACCEL_SENSOR, 3)
        self._q = np.array([adr(n, 1)[0] for n in LEG_JOINTPOS_SENSORS])
        self._qd = np.array([adr(n, 1)[0] for n in LEG_JOINTVEL_SENSORS])
        self._force = np.stack([adr(n, 3) for n in FORCE_SENSORS[:2]])
        self._torque = np.stack([adr(n, 3) for n in TORQUE_SENSORS[:2]])

    def addresses(self) -> np.ndarray:
        """The `sensordata` addresses `read` reads (46,), in its order: the IMU quaternion 4,
        gyro 3, accelerometer 3, leg encoders 12 and joint velocities 12, ankle forces 6 and
        torques 6 (left xyz, right xyz)."""
        parts = (self._quat, self._gyro, self._accel, self._q, self._qd)
        return np.concatenate([*parts, self._force.ravel(), self._torque.ravel()])

    def read(self, data: mujoco.MjData) -> SensorFrame:
        s = data.sensordata
        return filled(  # fancy indexing copies
            SensorFrame,
            quat_wxyz=s[self._quat],
            gyro=s[self._gyro],
            accel=s[self._accel],
            q_leg=s[self._q],
            qd_leg=s[self._qd],
            ankle_force=s[self._force],
            ankle_torque=s[self._torque],
        )
