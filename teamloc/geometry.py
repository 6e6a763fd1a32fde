"""Angles, rotations and quaternions: the one geometry module of teamloc.

Every layer (simulator, estimators, adapters, environments, experiments) takes these from here.

Conventions: angles in radians, wrapped to the half-open ``[-pi, pi)``; 2-D rotations
counter-clockwise; quaternions in MuJoCo's w-x-y-z order everywhere in teamloc
(:func:`wxyz_to_xyzw` is the single conversion to rerun's x-y-z-w order). The quaternion and
matrix helpers are written out rather than taken from ``scipy.spatial.transform.Rotation``
because they sit on hot paths over (T, N) arrays and must not renormalise their input (a
recording's quaternions are used exactly as MuJoCo wrote them); :func:`wrap_scalar` is the
numba form of :func:`wrap_angle` for compiled kernels.

Examples
--------
>>> import numpy as np
>>> float(wrap_angle(np.pi))
-3.141592653589793
>>> bool(wrap_angle(np.nextafter(-np.pi, -np.inf)) < np.pi)
True
>>> rot2(np.pi / 2).round(12).tolist()
[[0.0, -1.0], [1.0, 0.0]]
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "bearing_in_frame",
    "quat_from_yaw",
    "quat_to_matrix",
    "rot2",
    "unit_vectors",
    "wrap_angle",
    "wrap_scalar",
    "wxyz_to_xyzw",
    "yaw_of",
]

_TWO_PI = 2.0 * np.pi


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles to the half-open interval ``[-pi, pi)``.

    Parameters
    ----------
    a : array_like
        Angles [rad].

    Returns
    -------
    ndarray
        ``a`` plus a multiple of ``2 pi``, in ``[-pi, pi)``. The floating-point modulo rounds
        tiny negative inputs (e.g. ``nextafter(-pi, -inf)``) up to ``pi``; those are mapped to
        ``-pi`` so the range holds exactly.

    Examples
    --------
    >>> np.round(wrap_angle([np.pi, 3 * np.pi / 2, -4.0]), 6).tolist()
    [-3.141593, -1.570796, 2.283185]
    """
    w = (np.asarray(a) + np.pi) % _TWO_PI - np.pi
    return np.where(w >= np.pi, w - _TWO_PI, w)


@njit(cache=True)
def wrap_scalar(a: float) -> float:
    """:func:`wrap_angle` of one float, for numba kernels.

    Parameters
    ----------
    a : float
        Angle [rad].

    Returns
    -------
    float
        The angle wrapped to ``[-pi, pi)``.

    Examples
    --------
    >>> wrap_scalar(3 * np.pi / 2), wrap_scalar(np.pi)
    (-1.5707963267948966, -3.141592653589793)
    """
    w = (a + np.pi) % _TWO_PI - np.pi
    return w - _TWO_PI if w >= np.pi else w


def rot2(theta: np.ndarray | float) -> np.ndarray:
    """Counter-clockwise 2-D rotation matrices.

    Parameters
    ----------
    theta : array_like
        Angles [rad].

    Returns
    -------
    ndarray, shape (..., 2, 2)
        ``[[cos, -sin], [sin, cos]]`` per angle.

    Examples
    --------
    >>> (rot2(np.pi / 2) @ [1.0, 0.0]).round(12).tolist()
    [0.0, 1.0]
    >>> rot2(np.zeros(3)).shape
    (3, 2, 2)
    """
    c, s = np.cos(theta), np.sin(theta)
    out = np.empty(np.shape(theta) + (2, 2))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    return out


def unit_vectors(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Unit vectors of body-frame azimuths and elevations.

    Parameters
    ----------
    azimuth, elevation : array_like, shape (m,)
        Angles [rad]; elevation positive towards body z.

    Returns
    -------
    ndarray, shape (m, 3)
        ``(cos el cos az, cos el sin az, sin el)``.

    Examples
    --------
    >>> (unit_vectors(np.array([0.0, np.pi / 2]), np.zeros(2)).round(12) + 0.0).tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    """
    az, el = np.asarray(azimuth), np.asarray(elevation)
    return np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def yaw_of(quat: np.ndarray) -> np.ndarray:
    """Heading (rotation about world z) of w-x-y-z quaternions.

    Parameters
    ----------
    quat : ndarray, shape (..., 4)
        Unit quaternions, w-x-y-z.

    Returns
    -------
    ndarray, shape (...)
        Yaw [rad] in ``[-pi, pi)``.

    Examples
    --------
    >>> np.round(yaw_of(quat_from_yaw(np.array([0.5, -3.0]))), 6).tolist()
    [0.5, -3.0]
    """
    w, x, y, z = (quat[..., k] for k in range(4))
    return wrap_angle(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def quat_from_yaw(yaw: np.ndarray) -> np.ndarray:
    """w-x-y-z quaternions of rotations about z.

    Parameters
    ----------
    yaw : array_like
        Angles [rad].

    Returns
    -------
    ndarray, shape (..., 4)
        ``(cos(yaw/2), 0, 0, sin(yaw/2))``.

    Examples
    --------
    >>> np.round(quat_from_yaw(np.pi), 6).tolist()
    [0.0, 0.0, 0.0, 1.0]
    """
    yaw = np.asarray(yaw, dtype=float)
    out = np.zeros(yaw.shape + (4,))
    out[..., 0] = np.cos(yaw / 2)
    out[..., 3] = np.sin(yaw / 2)
    return out


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (body -> world) of unit w-x-y-z quaternions.

    Parameters
    ----------
    quat : ndarray, shape (..., 4)
        Unit quaternions, w-x-y-z, used as given (not renormalised).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        In the quaternions' float precision (at least float32).

    Examples
    --------
    >>> (quat_to_matrix(quat_from_yaw(np.pi / 2)).round(12) + 0.0).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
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
    """MuJoCo's w-x-y-z quaternion order to rerun's x-y-z-w order.

    Parameters
    ----------
    quat : ndarray, shape (..., 4)
        Quaternions, w-x-y-z.

    Returns
    -------
    ndarray, shape (..., 4)
        The same quaternions, x-y-z-w.

    Examples
    --------
    >>> wxyz_to_xyzw(np.array([1.0, 2.0, 3.0, 4.0])).tolist()
    [2.0, 3.0, 4.0, 1.0]
    """
    return np.concatenate([quat[..., 1:4], quat[..., :1]], axis=-1)


def bearing_in_frame(rot: np.ndarray, vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth and elevation of world vectors seen in body frames.

    Parameters
    ----------
    rot : ndarray, shape (..., 3, 3)
        Body -> world rotation matrices.
    vec : ndarray, shape (..., 3)
        World-frame vectors.

    Returns
    -------
    azimuth, elevation : ndarray, shape (...)
        Angles [rad] of ``rot^T vec``: azimuth counter-clockwise from body x, elevation
        towards body z.

    Examples
    --------
    A body yawed by 90 degrees sees world +x on its right (azimuth -90 degrees):

    >>> R = quat_to_matrix(quat_from_yaw(np.pi / 2))
    >>> [f"{np.degrees(a):.1f}" for a in bearing_in_frame(R, np.array([1.0, 0.0, 1.0]))]
    ['-90.0', '45.0']
    """
    body = np.einsum("...ji,...j->...i", rot, vec)
    az = np.arctan2(body[..., 1], body[..., 0])
    el = np.arctan2(body[..., 2], np.hypot(body[..., 0], body[..., 1]))
    return az, el


def _arc(
    v: np.ndarray, w: np.ndarray, dt: np.ndarray, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Displacement (dx, dy) of a constant (v, w) motion of duration dt from heading theta: a
    circular arc whose chord ``2 v/w sin(w dt/2) = v dt sinc(w dt/2)`` points along
    ``theta + w dt/2`` (np.sinc keeps the straight-line limit w -> 0 exact)."""
    half = 0.5 * w * dt
    chord = v * dt * np.sinc(half / np.pi)
    return chord * np.cos(theta + half), chord * np.sin(theta + half)


def integrate_unicycle(
    t: np.ndarray, v: np.ndarray, w: np.ndarray, query: np.ndarray, origin_time: float
) -> np.ndarray:
    """Planar pose at ``query`` times from forward/angular velocity samples (dead reckoning).

    Sample ``k``'s ``(v_k, w_k)`` holds on ``[t_k, t_{k+1})`` (zero-order hold); the robot
    is at rest before ``t_0`` and after the last sample. Each piece is integrated exactly as a
    circular arc, so the result is exact for piecewise-constant velocities.

    Parameters
    ----------
    t : (K,) array_like
        Sample times [s], non-decreasing.
    v, w : (K,) array_like
        Forward [m/s] and angular [rad/s, counter-clockwise] velocities.
    query : (M,) array_like
        Times [s], any order and range.
    origin_time : float
        The time whose pose defines the frame: the result is ``(0, 0, 0)`` there.

    Returns
    -------
    (M, 3) ndarray
        ``x, y`` [m] and ``theta`` [rad, wrapped to ``[-pi, pi)``] in the robot's body frame
        at ``origin_time`` (x forward, y left).

    Examples
    --------
    >>> pose = integrate_unicycle(np.array([0.0, 2.0]), np.array([0.5, 0.0]),
    ...                           np.array([0.0, 0.0]), np.array([1.0, 3.0]), 0.0)
    >>> pose.round(6).tolist()
    [[0.5, 0.0, 0.0], [1.0, 0.0, 0.0]]
    """
    t = np.asarray(t, dtype=np.float64)
    v, w = np.asarray(v, dtype=np.float64), np.asarray(w, dtype=np.float64)
    query = np.asarray(query, dtype=np.float64)
    if len(t) == 0:
        return np.zeros((len(query), 3))
    dt = np.diff(t)
    theta_k = np.concatenate([[0.0], np.cumsum(w[:-1] * dt)])
    dx, dy = _arc(v[:-1], w[:-1], dt, theta_k[:-1])
    x_k = np.concatenate([[0.0], np.cumsum(dx)])
    y_k = np.concatenate([[0.0], np.cumsum(dy)])

    def at(q: np.ndarray) -> np.ndarray:
        k = np.searchsorted(t, q, side="right") - 1  # last sample at or before q
        kc = np.clip(k, 0, len(t) - 1)
        moving = (k >= 0) & (k < len(t) - 1)  # at rest before the first and after the last
        tau = np.where(moving, q - t[kc], 0.0)
        ex, ey = _arc(v[kc], w[kc], tau, theta_k[kc])
        return np.stack([x_k[kc] + ex, y_k[kc] + ey, theta_k[kc] + w[kc] * tau], axis=-1)

    pose = at(query)
    origin = at(np.array([origin_time]))[0]
    c, s = np.cos(origin[2]), np.sin(origin[2])
    ddx, ddy = pose[:, 0] - origin[0], pose[:, 1] - origin[1]
    # R(-theta_o) (p - p_o): re-express in the body frame at origin_time.
    return np.stack([c * ddx + s * ddy, -s * ddx + c * ddy, wrap_angle(pose[:, 2] - origin[2])], 1)
