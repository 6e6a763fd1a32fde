"""Frames and rotations used across the simulator, in one place.

Quaternions are MuJoCo's w-x-y-z everywhere in teamloc; :func:`wxyz_to_xyzw` is the single
conversion to rerun's x-y-z-w order.
"""

from __future__ import annotations

import numpy as np


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def yaw_of(quat: np.ndarray) -> np.ndarray:
    """Heading (rotation about world z) of w-x-y-z quaternions (..., 4), in [-pi, pi)."""
    w, x, y, z = (quat[..., k] for k in range(4))
    return wrap_angle(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def quat_from_yaw(yaw: np.ndarray) -> np.ndarray:
    """w-x-y-z quaternions (..., 4) of rotations by ``yaw`` about z."""
    yaw = np.asarray(yaw, dtype=float)
    out = np.zeros(yaw.shape + (4,))
    out[..., 0] = np.cos(yaw / 2)
    out[..., 3] = np.sin(yaw / 2)
    return out


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) (body → world) of unit w-x-y-z quaternions (..., 4)."""
    w, x, y, z = (quat[..., k] for k in range(4))
    out = np.empty(quat.shape[:-1] + (3, 3), dtype=np.result_type(quat, np.float32))
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    out[..., 0, 0] = 1 - 2 * (yy + zz)
    out[..., 0, 1] = 2 * (xy - wz)
    out[..., 0, 2] = 2 * (xz + wy)
    out[..., 1, 0] = 2 * (xy + wz)
    out[..., 1, 1] = 1 - 2 * (xx + zz)
    out[..., 1, 2] = 2 * (yz - wx)
    out[..., 2, 0] = 2 * (xz - wy)
    out[..., 2, 1] = 2 * (yz + wx)
    out[..., 2, 2] = 1 - 2 * (xx + yy)
    return out


def wxyz_to_xyzw(quat: np.ndarray) -> np.ndarray:
    """MuJoCo's w-x-y-z order → rerun's x-y-z-w order."""
    return np.concatenate([quat[..., 1:4], quat[..., :1]], axis=-1)


def bearing_in_frame(rot: np.ndarray, vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth and elevation of world vectors ``vec`` (..., 3) in frames ``rot`` (..., 3, 3)."""
    body = np.einsum("...ji,...j->...i", rot, vec)
    az = np.arctan2(body[..., 1], body[..., 0])
    el = np.arctan2(body[..., 2], np.hypot(body[..., 0], body[..., 1]))
    return az, el
