"""Pooling the rows of a window: tick windows of a stream and circular means of angles.

Every adapter pools the measurements of a window of ticks ``[tick, tick + window)``; angles
are averaged on the circle (the mean of the unit vectors' angle), so a pair seen at +179 and
-179 degrees averages to 180, not 0.
"""

from __future__ import annotations

import numpy as np


def tick_window(rows: np.ndarray, tick: int, window: int) -> np.ndarray:
    """The rows of a tick-sorted stream that fall in ticks ``[tick, tick + window)``.

    Parameters
    ----------
    rows : numpy.ndarray
        A structured stream of a :class:`~teamloc.sim.recording.Recording` (a ``tick`` field,
        sorted by it).
    tick : int
        First tick of the window.
    window : int
        Number of ticks, at least 1.

    Returns
    -------
    numpy.ndarray
        The rows of the window (a view, in stream order).

    Raises
    ------
    ValueError
        If ``window`` is smaller than 1.

    Examples
    --------
    >>> rows = np.zeros(4, dtype=[("tick", np.int32)])
    >>> rows["tick"] = [0, 1, 1, 3]
    >>> tick_window(rows, 1, 2)["tick"].tolist()
    [1, 1]
    """
    if window < 1:
        raise ValueError(f"window must be >= 1 tick, got {window}")
    lo, hi = np.searchsorted(rows["tick"], [tick, tick + window])
    return rows[lo:hi]


def circular_mean(key: np.ndarray, angle: np.ndarray, n_keys: int) -> tuple[np.ndarray, ...]:
    """Circular mean of the angles that share a key, and how many there are.

    Parameters
    ----------
    key : numpy.ndarray
        (k,) non-negative integer key of each angle, below ``n_keys``.
    angle : numpy.ndarray
        (k,) angles [rad].
    n_keys : int
        Number of keys (the length of the results).

    Returns
    -------
    mean : numpy.ndarray
        (n_keys,) ``atan2(sum sin, sum cos)`` per key [rad], in [-pi, pi]; 0 for unused keys.
    count : numpy.ndarray
        (n_keys,) number of angles per key.

    Examples
    --------
    >>> mean, count = circular_mean(np.array([0, 0, 2]), np.array([3.1, -3.1, 0.5]), 3)
    >>> np.round(np.abs(mean), 4).tolist(), count.tolist()
    ([3.1416, 0.0, 0.5], [2, 0, 1])
    """
    c = np.bincount(key, weights=np.cos(angle), minlength=n_keys)
    s = np.bincount(key, weights=np.sin(angle), minlength=n_keys)
    count = np.bincount(key, minlength=n_keys)
    return np.arctan2(s, c), count


def pair_means(
    n: int, observer: np.ndarray, target: np.ndarray, angle: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Circular mean of the angles of every ordered (observer, target) pair of ``n`` robots.

    Parameters
    ----------
    n : int
        Number of robots.
    observer, target : numpy.ndarray
        (k,) robot indices of each row, in ``[0, n)``.
    angle : numpy.ndarray
        (k,) angle of each row [rad] (typically the azimuth of the target).

    Returns
    -------
    mean : numpy.ndarray
        (n * n,) circular mean per pair, flat index ``observer * n + target``.
    count : numpy.ndarray
        (n * n,) rows per pair (0: not seen).

    Examples
    --------
    >>> mean, count = pair_means(2, np.array([0, 0]), np.array([1, 1]), np.array([0.1, 0.3]))
    >>> round(float(mean[1]), 6), count.tolist()
    (0.2, [0, 2, 0, 0])
    """
    key = np.asarray(observer).astype(np.int64) * n + target
    return circular_mean(key, angle, n * n)
