"""State conversion between MuJoCo (free joint) and Pinocchio (free flyer) conventions.

Both models order the joints identically (see :mod:`mahru_gym.robot.model`); only the root
differs:

============  ==============================  ==========================================
quantity      MuJoCo ``<freejoint>``            Pinocchio ``JointModelFreeFlyer``
============  ==============================  ==========================================
q[0:3]        position of the root in world    same
q[3:7]        quaternion w, x, y, z            quaternion x, y, z, w
v[0:3]        linear velocity, WORLD frame     linear velocity, LOCAL (root) frame
v[3:6]        angular velocity, LOCAL frame    angular velocity, LOCAL frame
a[0:3]        d/dt v[0:3] (world frame)        d/dt v[0:3] (local): R^T a_w - omega x v_loc
f[0:3]        force, WORLD frame               force, LOCAL frame
============  ==============================  ==========================================

Here R is the root orientation (root to world). Joint entries (q[7:], v[6:], ...) are equal.
Every function is pure numpy, accepts one vector ``(n,)`` or a batch ``(..., n)`` and returns
a new array.
"""

from __future__ import annotations

import numpy as np

from mahru_gym.errors import ModelError

_NQ_ROOT = 7
_NV_ROOT = 6


def mj_qpos_to_pin(qpos: np.ndarray) -> np.ndarray:
    """MuJoCo ``qpos`` (..., nq) to Pinocchio ``q`` (..., nq): quaternion w,x,y,z -> x,y,z,w."""
    q = _as_vector(qpos, _NQ_ROOT, "qpos").copy()
    q[..., 3:7] = q[..., [4, 5, 6, 3]]
    return q


def pin_q_to_mj(q: np.ndarray) -> np.ndarray:
    """Pinocchio ``q`` (..., nq) to MuJoCo ``qpos`` (..., nq): quaternion x,y,z,w -> w,x,y,z."""
    qpos = _as_vector(q, _NQ_ROOT, "q").copy()
    qpos[..., 3:7] = qpos[..., [6, 3, 4, 5]]
    return qpos


def mj_qvel_to_pin(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """MuJoCo ``qvel`` (..., nv) to Pinocchio ``v`` (..., nv) at MuJoCo ``qpos`` (..., nv + 1).

    The root linear velocity [m/s] is rotated from the world to the root frame; the angular
    velocity [rad/s] is already in the root frame in both conventions.
    """
    quat_wxyz = _root_quat_wxyz(qpos, qvel)
    v = _as_vector(qvel, _NV_ROOT, "qvel").copy()
    v[..., 0:3] = _rotate(quat_wxyz, v[..., 0:3], inverse=True)
    return v


def pin_v_to_mj(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Pinocchio ``v`` (..., nv) to MuJoCo ``qvel`` (..., nv) at Pinocchio ``q`` (..., nv + 1)."""
    quat_wxyz = _root_quat_wxyz(pin_q_to_mj(q), v)
    qvel = _as_vector(v, _NV_ROOT, "v").copy()
    qvel[..., 0:3] = _rotate(quat_wxyz, qvel[..., 0:3], inverse=False)
    return qvel


def mj_qacc_to_pin(qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray) -> np.ndarray:
    """MuJoCo ``qacc`` to Pinocchio ``a`` (both (..., nv)) at MuJoCo ``qpos``, ``qvel``.

    Pinocchio's root linear acceleration is the derivative of the local-frame velocity,
    ``R^T a_world - omega x v_local`` [m/s^2]; angular acceleration [rad/s^2] is unchanged.
    """
    quat_wxyz = _root_quat_wxyz(qpos, qacc)
    v = mj_qvel_to_pin(qpos, qvel)
    a = _as_vector(qacc, _NV_ROOT, "qacc").copy()
    a_local = _rotate(quat_wxyz, a[..., 0:3], inverse=True)
    a[..., 0:3] = a_local - np.cross(v[..., 3:6], v[..., 0:3])
    return a


def pin_a_to_mj(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Pinocchio ``a`` to MuJoCo ``qacc`` (both (..., nv)) at Pinocchio ``q``, ``v``."""
    quat_wxyz = _root_quat_wxyz(pin_q_to_mj(q), a)
    qacc = _as_vector(a, _NV_ROOT, "a").copy()
    a_local = qacc[..., 0:3] + np.cross(v[..., 3:6], v[..., 0:3])
    qacc[..., 0:3] = _rotate(quat_wxyz, a_local, inverse=False)
    return qacc


def mj_qfrc_to_pin(qpos: np.ndarray, qfrc: np.ndarray) -> np.ndarray:
    """MuJoCo generalized force (..., nv) to Pinocchio ``tau`` (..., nv) at MuJoCo ``qpos``.

    The root force [N] is rotated from the world to the root frame; the root torque [N*m]
    and the joint torques are unchanged.
    """
    quat_wxyz = _root_quat_wxyz(qpos, qfrc)
    tau = _as_vector(qfrc, _NV_ROOT, "qfrc").copy()
    tau[..., 0:3] = _rotate(quat_wxyz, tau[..., 0:3], inverse=True)
    return tau


def pin_tau_to_mj(q: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Pinocchio ``tau`` (..., nv) to a MuJoCo generalized force (..., nv) at Pinocchio ``q``."""
    quat_wxyz = _root_quat_wxyz(pin_q_to_mj(q), tau)
    qfrc = _as_vector(tau, _NV_ROOT, "tau").copy()
    qfrc[..., 0:3] = _rotate(quat_wxyz, qfrc[..., 0:3], inverse=False)
    return qfrc


def _as_vector(x: np.ndarray, min_len: int, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] < min_len:
        raise ModelError(f"{name} must have a last axis of length >= {min_len}, got {x.shape}")
    return x


def _root_quat_wxyz(qpos_mj: np.ndarray, vec: np.ndarray) -> np.ndarray:
    qpos_mj = _as_vector(qpos_mj, _NQ_ROOT, "qpos")
    vec = np.asarray(vec)
    if vec.shape[-1] != qpos_mj.shape[-1] - 1:
        raise ModelError(
            f"velocity-like vector has length {vec.shape[-1]}, expected nq - 1 = "
            f"{qpos_mj.shape[-1] - 1}"
        )
    quat = qpos_mj[..., 3:7]
    return quat / np.linalg.norm(quat, axis=-1, keepdims=True)


def _rotate(quat_wxyz: np.ndarray, vec: np.ndarray, inverse: bool) -> np.ndarray:
    """Rotates ``vec`` (..., 3) by the unit quaternion (..., 4), or by its inverse."""
    w = quat_wxyz[..., :1]
    u = -quat_wxyz[..., 1:4] if inverse else quat_wxyz[..., 1:4]
    t = 2.0 * np.cross(u, vec)
    return vec + w * t + np.cross(u, t)
