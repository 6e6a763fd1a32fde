"""Inputs of the bearing-only localization estimators (Kennedy et al.): global bearings, in a
common frame, and relative bearings, the angles at each robot between the robots it sees.

Azimuths are in the observer's body frame, counter-clockwise, wrapped to [-pi, pi); a row's
body-frame unit vector is ``(cos el cos az, cos el sin az, sin el)``. Every function pools a
window of ticks (each ordered pair's rows averaged on the circle); their row-level cores
(:func:`pair_bearings`, :func:`pair_angles`) take any rows, such as real sightings carried
to a common instant by :func:`~teamloc.adapters.windows.windowed_rows`.
"""

from __future__ import annotations

import numpy as np

from teamloc.adapters.pooling import pair_means, tick_window
from teamloc.geometry import quat_to_matrix
from teamloc.sim.recording import Recording


def pair_bearings(
    n: int, observer: np.ndarray, target: np.ndarray, azimuth: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One bearing per ordered pair seen: the circular mean of its rows.

    Parameters
    ----------
    n : int
        Number of robots.
    observer, target : numpy.ndarray
        (k,) robot indices of each row.
    azimuth : numpy.ndarray
        (k,) azimuth of each row [rad] (in whatever frame the rows share).

    Returns
    -------
    edges : numpy.ndarray
        (m, 2) int64 (observer, target) pairs seen, in ascending order.
    azimuths : numpy.ndarray
        (m,) their circular-mean azimuths [rad].

    Examples
    --------
    >>> e, a = pair_bearings(3, np.array([2, 0, 0]), np.array([1, 1, 1]), np.array([1, 0, 0.2]))
    >>> e.tolist(), np.round(a, 3).tolist()
    ([[0, 1], [2, 1]], [0.1, 1.0])
    """
    az, count = pair_means(n, observer, target, azimuth)
    keys = np.flatnonzero(count)
    return np.column_stack([keys // n, keys % n]).astype(np.int64), az[keys]


def pair_angles(
    n: int, observer: np.ndarray, target: np.ndarray, azimuth: np.ndarray
) -> np.ndarray:
    """Relative bearings of a set of rows: the angle at each observer between every two robots.

    Parameters
    ----------
    n : int
        Number of robots.
    observer, target : numpy.ndarray
        (k,) robot indices of each row.
    azimuth : numpy.ndarray
        (k,) azimuth of each row in the observer's frame [rad] (one frame per observer).

    Returns
    -------
    numpy.ndarray
        (r, 4) rows ``(i, j, k, theta)`` for every observer ``i`` and pair ``j < k`` it saw:
        ``theta`` the counter-clockwise angle at ``i`` from the direction of ``j`` to that of
        ``k``, in [0, 2 pi) (each pair's azimuth a circular mean). The input of
        ``estimators.bearing.relative_bearing_embedding``.

    Examples
    --------
    >>> rows = pair_angles(3, np.array([0, 0]), np.array([1, 2]), np.array([0.5, -0.5]))
    >>> np.round(rows, 4).tolist()
    [[0.0, 1.0, 2.0, 5.2832]]
    """
    az, count = pair_means(n, observer, target, azimuth)
    seen = (count > 0).reshape(n, n)
    az = az.reshape(n, n)
    i, j, k = np.nonzero(
        seen[:, :, None] & seen[:, None, :] & (np.arange(n)[:, None] < np.arange(n)[None, :])[None]
    )
    theta = np.mod(az[i, k] - az[i, j], 2 * np.pi)
    return np.column_stack([i, j, k, theta])


def azimuth_matrix(rec: Recording, tick: int, window: int = 1) -> np.ndarray:
    """Circular-mean azimuth of every ordered pair of robots over a window of ticks.

    Parameters
    ----------
    rec : Recording
        Simulated or real recording.
    tick : int
        First tick of the window.
    window : int, default 1
        Number of ticks pooled.

    Returns
    -------
    numpy.ndarray
        (N, N) azimuth of j seen by i [rad]; NaN where i did not see j.

    Raises
    ------
    ValueError
        If ``window`` is smaller than 1.

    Examples
    --------
    >>> azimuth_matrix(rec, 30)[0, 1]  # doctest: +SKIP
    1.234
    """
    n = rec.n_robots
    b = tick_window(rec.bearings, tick, window)
    az, count = pair_means(n, b["observer"], b["target"], b["azimuth"])
    return np.where(count > 0, az, np.nan).reshape(n, n)


def global_bearings(
    rec: Recording, tick: int, headings: np.ndarray | None = None, window: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Bearings rotated into a common frame ("compass" case of Kennedy et al.).

    Parameters
    ----------
    rec : Recording
        Simulated or real recording.
    tick : int
        First tick of the window.
    headings : numpy.ndarray, optional
        (N,) heading of each robot in the common frame [rad]; default the true yaw at
        ``tick`` (an upper bound: a perfect compass).
    window : int, default 1
        Number of ticks pooled.

    Returns
    -------
    edges : numpy.ndarray
        (m, 2) (observer, target), one per ordered pair seen in the window.
    directions : numpy.ndarray
        (m, 2) unit vectors from observer to target in the common frame. Pairs whose
        observer has no finite heading are left out.

    Raises
    ------
    ValueError
        If ``window`` is smaller than 1.

    Examples
    --------
    >>> edges, dirs = global_bearings(rec, 10)  # doctest: +SKIP
    """
    yaw = rec.yaw()[tick] if headings is None else np.asarray(headings, dtype=float)
    b = tick_window(rec.bearings, tick, window)
    edges, az = pair_bearings(rec.n_robots, b["observer"], b["target"], b["azimuth"])
    world = yaw[edges[:, 0]] + az
    ok = np.isfinite(world)
    return edges[ok], np.column_stack([np.cos(world), np.sin(world)])[ok]


def global_bearings_3d(
    rec: Recording, tick: int, rotations: np.ndarray | None = None, window: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Bearings (azimuth and elevation) rotated into a common 3-D frame by each observer's
    full attitude: the compass-and-IMU case of Kennedy et al. Sec. III with d = 3.

    A row's world direction is ``R_i`` times its body-frame unit vector, ``R_i`` the
    observer's body -> common frame rotation. Planar e-pucks report elevation 0, so their
    directions tilt with the chassis' small pitch.

    Parameters
    ----------
    rec : Recording
        Simulated or real recording.
    tick : int
        First tick of the window.
    rotations : numpy.ndarray, optional
        (N, 3, 3) body -> common frame rotation of each robot, used for every row of the
        window; default the true attitude at each row's own tick (an upper bound: a perfect
        compass and IMU).
    window : int, default 1
        Number of ticks pooled.

    Returns
    -------
    edges : numpy.ndarray
        (m, 2) (observer, target), one per ordered pair seen in the window.
    directions : numpy.ndarray
        (m, 3) unit vectors from observer to target in the common frame (the normalised sum
        of the pair's unit vectors over the window). Rows of robots without a finite attitude
        (missing ground truth) are left out.

    Raises
    ------
    ValueError
        If ``window`` is smaller than 1 or ``rotations`` does not have shape (N, 3, 3).

    Examples
    --------
    >>> edges, dirs = global_bearings_3d(rec, rec.n_ticks - 1)  # doctest: +SKIP
    """
    n = rec.n_robots
    b = tick_window(rec.bearings, tick, window)
    az = b["azimuth"].astype(np.float64)
    el = b["elevation"].astype(np.float64)
    local = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    obs = b["observer"].astype(np.int64)
    if rotations is None:
        rot = quat_to_matrix(rec.truth[b["tick"], obs, 3:7].astype(np.float64))
    else:
        rotations = np.asarray(rotations, dtype=np.float64)
        if rotations.shape != (n, 3, 3):
            raise ValueError(f"rotations must have shape ({n}, 3, 3), got {rotations.shape}")
        rot = rotations[obs]
    world = np.einsum("kab,kb->ka", rot, local)
    keys, inv = np.unique(obs * n + b["target"], return_inverse=True)
    total = np.zeros((len(keys), 3))
    np.add.at(total, inv, world)
    norm = np.linalg.norm(total, axis=1)
    ok = np.isfinite(norm) & (norm > 0)
    edges = np.column_stack([keys // n, keys % n])[ok].astype(np.int64)
    return edges, total[ok] / norm[ok, None]


def relative_bearing_angles(rec: Recording, tick: int, window: int = 1) -> np.ndarray:
    """Relative bearings of a window of ticks (the angles at every robot between the robots
    it saw; see :func:`pair_angles`).

    Parameters
    ----------
    rec : Recording
        Simulated or real recording.
    tick : int
        First tick of the window.
    window : int, default 1
        Number of ticks pooled.

    Returns
    -------
    numpy.ndarray
        (r, 4) rows ``(i, j, k, theta)``, ``j < k``, ``theta`` in [0, 2 pi).

    Raises
    ------
    ValueError
        If ``window`` is smaller than 1.

    Examples
    --------
    >>> relative_bearing_angles(rec, 20)[:1]  # doctest: +SKIP
    array([[0.  , 1.  , 2.  , 0.87]])
    """
    b = tick_window(rec.bearings, tick, window)
    return pair_angles(rec.n_robots, b["observer"], b["target"], b["azimuth"])
