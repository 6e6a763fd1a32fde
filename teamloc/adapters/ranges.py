"""Inputs from inter-robot ranges: mean distances per pair, and ranges with dead reckoning for
the relative-pose estimators (Shames et al. Problem 2).

Real ranges are one-way (``i`` measures ``j`` at its own instant) but both directions measure
the same distance, so pairs are unordered here: ``(min, max)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teamloc.adapters.pooling import tick_window
from teamloc.geometry import wrap_angle
from teamloc.sim.recording import Recording


def pair_ranges(
    ranges: np.ndarray, n: int, group: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean range of every unordered robot pair, both directions pooled, per group of rows.

    Parameters
    ----------
    ranges : numpy.ndarray
        A ``ranges`` stream (fields ``i``, ``j``, ``range``) or a part of one.
    n : int
        Number of robots.
    group : numpy.ndarray, optional
        (k,) non-negative integer group of each row (e.g. its tick); default one group.

    Returns
    -------
    groups : numpy.ndarray
        (e,) group of each mean, ascending.
    edges : numpy.ndarray
        (e, 2) int64 pairs ``i < j``, ascending within a group.
    distances : numpy.ndarray
        (e,) mean range [m].

    Examples
    --------
    >>> r = np.zeros(3, dtype=[("i", np.int16), ("j", np.int16), ("range", float)])
    >>> r["i"], r["j"], r["range"] = [0, 1, 2], [1, 0, 0], [1.0, 1.2, 2.0]
    >>> g, e, d = pair_ranges(r, 3)
    >>> e.tolist(), d.tolist()
    ([[0, 1], [0, 2]], [1.1, 2.0])
    """
    i, j = ranges["i"].astype(np.int64), ranges["j"].astype(np.int64)
    key = np.minimum(i, j) * n + np.maximum(i, j)
    if group is not None:
        key = np.asarray(group).astype(np.int64) * (n * n) + key
    keys, inv = np.unique(key, return_inverse=True)
    mean = np.bincount(inv, weights=ranges["range"]) / np.bincount(inv)
    groups, pair = np.divmod(keys, n * n)
    return groups, np.column_stack([pair // n, pair % n]).astype(np.int64), mean


@dataclass(frozen=True)
class RangeOdometry:
    """Inputs of ``estimators.relpose.relative_pose_from_ranges`` for one robot pair.

    Attributes
    ----------
    ticks : numpy.ndarray
        (k,) ticks with a range between the pair.
    a : numpy.ndarray
        (k, 2) robot A's dead-reckoned positions in A's start frame at those ticks.
    b : numpy.ndarray
        (k, 2) robot B's, in B's start frame.
    d : numpy.ndarray
        (k,) the ranges (mean of both directions where both were measured).
    truth_p, truth_phi : numpy.ndarray, float
        B's start position and heading in A's start frame, from ground truth (for
        evaluation): ``b_in_A = p + R(phi) b``.
    """

    ticks: np.ndarray
    a: np.ndarray
    b: np.ndarray
    d: np.ndarray
    truth_p: np.ndarray
    truth_phi: float


def range_odometry(
    rec: Recording, robot_a: int, robot_b: int, tick: int = 0, window: int | None = None
) -> RangeOdometry:
    """Ranges between two ground robots with both robots' dead reckoning, over a window.

    The start frames are the robots' frames at the recording's first odometry tick (the
    origin of ``rec.odometry``); the truth of (p, phi) is computed from ground truth there.

    Parameters
    ----------
    rec : Recording
        A recording with ``ranges`` and ``odometry`` at the range ticks.
    robot_a, robot_b : int
        The two robots (must differ).
    tick : int, default 0
        First tick of the window.
    window : int, optional
        Number of ticks; default to the end of the recording.

    Returns
    -------
    RangeOdometry
        The pair's ranges, dead reckoning and true relative start pose.

    Raises
    ------
    ValueError
        If the robots are the same, the window is shorter than one tick, or a robot has no
        odometry at some range tick.

    Examples
    --------
    >>> ro = range_odometry(rec, 0, 1)  # doctest: +SKIP
    >>> ro.a.shape == (len(ro.d), 2)  # doctest: +SKIP
    True
    """
    if robot_a == robot_b:
        raise ValueError("range_odometry: robot_a and robot_b must differ")
    window = rec.n_ticks - tick if window is None else window
    r = tick_window(rec.ranges, tick, window)
    pair = ((r["i"] == robot_a) & (r["j"] == robot_b)) | ((r["i"] == robot_b) & (r["j"] == robot_a))
    r = r[pair]
    ticks, inv = np.unique(r["tick"], return_inverse=True)
    d = np.bincount(inv, weights=r["range"]) / np.bincount(inv)
    pos = {robot: _odometry_at(rec.odometry, robot, ticks) for robot in (robot_a, robot_b)}
    odo = rec.odometry
    t0 = int(odo["tick"].min()) if len(odo) else 0
    yaw = rec.yaw()[t0]
    xa, xb = rec.truth[t0, robot_a, :2], rec.truth[t0, robot_b, :2]
    ca, sa = np.cos(yaw[robot_a]), np.sin(yaw[robot_a])
    rel = xb - xa
    p = np.array([ca * rel[0] + sa * rel[1], -sa * rel[0] + ca * rel[1]])
    return RangeOdometry(
        ticks=ticks,
        a=pos[robot_a],
        b=pos[robot_b],
        d=d,
        truth_p=p,
        truth_phi=float(wrap_angle(yaw[robot_b] - yaw[robot_a])),
    )


def _odometry_at(odo: np.ndarray, robot: int, ticks: np.ndarray) -> np.ndarray:
    """(k, 2) dead-reckoned x, y of ``robot`` at ``ticks`` from an ``odometry`` stream."""
    mine = odo[odo["robot"] == robot]
    idx = np.searchsorted(mine["tick"], ticks)
    if len(mine) == 0 or np.any(idx >= len(mine)) or np.any(mine["tick"][idx] != ticks):
        raise ValueError(f"range_odometry: robot {robot} has no odometry at some range ticks")
    return np.column_stack([mine["x"][idx], mine["y"][idx]])
