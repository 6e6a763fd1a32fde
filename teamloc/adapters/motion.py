"""Carrying a sighting from its own instant to a reference instant: planar motion geometry.

Real robots do not measure synchronously: a window's sightings happen at different instants
while the robots move. A sighting taken at ``t`` puts the target at ``r (cos b, sin b)`` in the
observer's frame at ``t``; knowing how the observer's frame moved between ``t`` and the
reference instant ``t_ref`` (and, for a moving target, how the target moved), the same target
seen from the frame at ``t_ref`` has the azimuth :func:`compensate` returns. The motion comes
from dead reckoning (:func:`~teamloc.adapters.windows.windowed_rows` chooses and applies the
motion model); these functions are its geometry. Poses are planar ``(x, y, theta)``, angles
counter-clockwise.
"""

from __future__ import annotations

import numpy as np

from teamloc.geometry import wrap_angle


def _rotate(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(k, 2) vectors rotated counter-clockwise by (k,) angles."""
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])


def relative_motion(pose: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Poses of the frames at ``pose`` expressed in the frames at ``ref``.

    Parameters
    ----------
    pose, ref : numpy.ndarray
        (k, 3) planar poses ``x, y, theta`` in one common frame.

    Returns
    -------
    numpy.ndarray
        (k, 3) ``(R(-theta_r) (p - p_r), wrap(theta - theta_r))``.

    Examples
    --------
    >>> relative_motion(np.array([[2.0, 1.0, 0.5]]), np.array([[1.0, 1.0, 0.0]]))
    array([[1. , 0. , 0.5]])
    """
    d = _rotate(pose[:, :2] - ref[:, :2], -ref[:, 2])
    return np.column_stack([d, wrap_angle(pose[:, 2] - ref[:, 2])])


def compensate(
    azimuth: np.ndarray,
    distance: np.ndarray,
    observer_motion: np.ndarray,
    target_motion: np.ndarray | None = None,
    phi: np.ndarray | None = None,
) -> np.ndarray:
    """Azimuths at the reference instant of targets sighted at their own instants.

    The sighting puts the target at ``q = r (cos b, sin b)`` in the observer's frame at ``t``;
    ``observer_motion`` is that frame's pose in the observer's frame at ``t_ref``, so the target
    (as it was at ``t``) lies at ``T q`` there. ``target_motion`` is the target's pose at ``t``
    in its own frame at ``t_ref``: rotated by ``phi`` into the observer's frame it is the
    target's displacement, which is removed. Without ``target_motion`` only the observer's
    motion is compensated (static targets such as landmarks).

    Parameters
    ----------
    azimuth : numpy.ndarray
        (k,) measured azimuths [rad] in the observer's body frame at ``t``.
    distance : numpy.ndarray
        (k,) measured ranges [m].
    observer_motion : numpy.ndarray
        (k, 3) observer's frame at ``t`` in its frame at ``t_ref`` (:func:`relative_motion`).
    target_motion : numpy.ndarray, optional
        (k, 3) target's frame at ``t`` in its frame at ``t_ref``.
    phi : numpy.ndarray, optional
        (k,) ``theta_target - theta_observer`` at ``t_ref`` [rad]; needed with
        ``target_motion``.

    Returns
    -------
    numpy.ndarray
        (k,) azimuths [rad] in the observer's body frame at ``t_ref``, in [-pi, pi].

    Raises
    ------
    ValueError
        If ``target_motion`` is given without ``phi``.

    Examples
    --------
    A robot that turned by +0.1 rad since the sighting sees a static target 0.1 rad less to
    the left:

    >>> compensate(np.array([0.5]), np.array([2.0]), np.array([[0.0, 0.0, -0.1]]))
    array([0.4])
    """
    if target_motion is not None and phi is None:
        raise ValueError("phi: needed with target_motion (the pair's relative heading)")
    q = distance[:, None] * np.column_stack([np.cos(azimuth), np.sin(azimuth)])
    p = observer_motion[:, :2] + _rotate(q, observer_motion[:, 2])
    if target_motion is not None:
        p = p - _rotate(target_motion[:, :2], phi)
    return np.arctan2(p[:, 1], p[:, 0])
