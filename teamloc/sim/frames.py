"""True sensor frames of a recording: where each robot's sensor origin ("eye") is and how its
body is turned, at every tick.

Simulated recordings carry each robot's eye offset (body frame) in ``meta["eye_offsets"]``;
recordings without it (real data) use the body origin. The functions take any object with the
Recording's ``truth``, ``meta`` and ``n_robots`` (they never import the Recording itself, so that
the stream declarations may use them).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from teamloc.geometry import quat_to_matrix


def eye_offsets(rec: Any) -> np.ndarray:
    """Sensor origin of each robot in its body frame.

    Parameters
    ----------
    rec : Recording
        The recording.

    Returns
    -------
    numpy.ndarray
        (N, 3) offsets [m]; zeros without ``meta["eye_offsets"]``.
    """
    off = rec.meta.get("eye_offsets")
    return np.zeros((rec.n_robots, 3)) if off is None else np.asarray(off, dtype=float)


def frames(rec: Any) -> tuple[np.ndarray, np.ndarray]:
    """True body-to-world rotations and sensor-origin positions at every tick.

    Parameters
    ----------
    rec : Recording
        The recording.

    Returns
    -------
    rot : numpy.ndarray
        (T, N, 3, 3) rotations (NaN where truth is missing).
    eyes : numpy.ndarray
        (T, N, 3) world positions of the sensor origins [m].
    """
    rot = quat_to_matrix(rec.truth[..., 3:7])
    return rot, rec.truth[..., :3] + np.einsum("tnij,nj->tni", rot, eye_offsets(rec))


# Rows per chunk when errors are computed against truth: the per-row temporaries (rotations,
# vectors) stay a few tens of MB whatever the recording's length.
ROW_CHUNK = 1 << 17


def by_chunks(rows: np.ndarray, fn: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """``fn(rows)`` computed on consecutive chunks of at most :data:`ROW_CHUNK` rows.

    Parameters
    ----------
    rows : numpy.ndarray
        Stream rows.
    fn : callable
        Rows -> (len(rows),) float array.

    Returns
    -------
    numpy.ndarray
        (len(rows),) float64, equal to ``fn(rows)``.

    Examples
    --------
    >>> rows = np.arange(5.0)
    >>> by_chunks(rows, lambda r: 2 * r).tolist()
    [0.0, 2.0, 4.0, 6.0, 8.0]
    """
    out = np.empty(len(rows))
    for lo in range(0, len(rows), ROW_CHUNK):
        out[lo : lo + ROW_CHUNK] = fn(rows[lo : lo + ROW_CHUNK])
    return out


def eye_positions(rec: Any) -> np.ndarray:
    """(T, N, 3) true world positions of the robots' sensor origins [m] (see :func:`frames`)."""
    return frames(rec)[1]
