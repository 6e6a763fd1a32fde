"""Motion-compensated windows of real measurements: the one adapter that cuts a real-data
recording's sightings into windows and carries each to its window's reference instant.

Real robots measure asynchronously (MRCLAM: each camera frame at its own time stamp), so an
estimator that needs simultaneous measurements gets a window of them, and the robots move
within it. :func:`windowed_rows` assigns every row of a bearing stream (and its row-aligned
ranges) to windows, gives each window a reference instant and expresses each row as seen at
that instant, under a motion model:

``"none"``
    As measured, as if the window's sightings were simultaneous.
``"odometry"``
    The observer's dead-reckoned planar motion between the sighting and the reference instant
    (exact arcs of the logged velocities, delayed by ``lag``) moves the sighted point into the
    observer's frame at the reference instant (:func:`~teamloc.adapters.motion.compensate`,
    using the row's range). With ``mutual=True`` the target's own motion is removed too: it
    is rotated into the observer's frame by the pair's relative heading from a first,
    observer-only pass (eq. 3.2 of Piovan on the window's mutual pairs).
``"heading"``
    Only the observer's dead-reckoned heading change is added to the azimuth (a rotation, no
    range needed).
``"true_heading"``
    The azimuth rotated into the world frame by the observer's ground-truth heading at the
    sighting's own instant (a perfect compass: an upper bound; the reference instant plays no
    part).

Windows are the recording's ticks (a recording built with ``tick = window length``), or
explicit intervals ``[start, start + length)`` that may overlap (a row then appears once per
window). Exact instants come from the measurement time stamps
(:func:`~teamloc.sim.datasets.measurement_times`) and the poses between ticks from the source
(:mod:`teamloc.adapters.sources`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from teamloc.adapters.motion import compensate, relative_motion
from teamloc.adapters.pooling import circular_mean
from teamloc.adapters.sources import odometry_poses, truth_poses
from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import MrclamData, measurement_times
from teamloc.sim.recording import Recording

MOTIONS = ("none", "odometry", "heading", "true_heading")
REFERENCES = ("centre", "start", "mean")
# Each bearing stream with its row-aligned range stream and its target field.
_STREAMS = {
    "bearings": ("ranges", "target"),
    "landmark_bearings": ("landmark_ranges", "landmark"),
}


@dataclass(frozen=True)
class WindowedRows:
    """The rows of a bearing stream cut into windows and carried to reference instants.

    Rows are in window order, and within a window in the stream's order (tick windows) or
    in time order (explicit windows).

    Attributes
    ----------
    n_robots : int
        Number of robots of the recording.
    n_windows : int
        Number of windows (with or without rows).
    index : numpy.ndarray
        (k,) row of the stream each entry comes from.
    window : numpy.ndarray
        (k,) window of each entry, ascending.
    observer, target : numpy.ndarray
        (k,) int64 observer and target (a robot, or a landmark for landmark bearings).
    time : numpy.ndarray
        (k,) instant of the measurement [s].
    t_ref : numpy.ndarray
        (k,) reference instant of its window [s].
    azimuth : numpy.ndarray
        (k,) azimuth [rad] as the motion model carries it: in the observer's body frame at
        ``t_ref`` (the world frame for ``"true_heading"``).
    distance : numpy.ndarray
        (k,) the row-aligned range [m].
    observer_motion, target_motion : numpy.ndarray or None
        (k, 3) pose of the observer's (target robot's) frame at ``time`` in its frame at
        ``t_ref``, for the dead-reckoning models ``"odometry"`` and ``"heading"``
        (``target_motion`` for robot targets only); None otherwise.
    """

    n_robots: int
    n_windows: int
    index: np.ndarray
    window: np.ndarray
    observer: np.ndarray
    target: np.ndarray
    time: np.ndarray
    t_ref: np.ndarray
    azimuth: np.ndarray
    distance: np.ndarray
    observer_motion: np.ndarray | None
    target_motion: np.ndarray | None

    def bounds(self) -> np.ndarray:
        """Where each window's entries start and end.

        Returns
        -------
        numpy.ndarray
            (n_windows + 1,) offsets: window ``w`` holds entries ``bounds[w]:bounds[w + 1]``.

        Examples
        --------
        >>> rows.bounds()  # doctest: +SKIP
        array([0, 3, 3, 7])
        """
        return np.searchsorted(self.window, np.arange(self.n_windows + 1))


@dataclass(frozen=True)
class _Windows:
    """Window membership: each entry's stream row and window, and each window's instants."""

    n: int
    index: np.ndarray
    window: np.ndarray
    centre: np.ndarray
    start: np.ndarray | None
    explicit: bool


def windowed_rows(
    rec: Recording,
    source: MrclamData,
    stream: str = "bearings",
    *,
    motion: str = "none",
    lag: float = 0.0,
    reference: str = "centre",
    mutual: bool = False,
    starts: np.ndarray | None = None,
    length: float | None = None,
) -> WindowedRows:
    """Cut a real-data recording's sightings into windows and carry each to its window's
    reference instant (module docstring).

    Parameters
    ----------
    rec : Recording
        A real-data recording whose bearing streams are row-aligned with its range streams
        and carry exact time stamps (:func:`~teamloc.sim.datasets.mrclam_recording`).
    source : MrclamData
        Where poses at exact instants come from (dead reckoning, ground truth).
    stream : {"bearings", "landmark_bearings"}, default "bearings"
        Robot-to-robot or landmark sightings.
    motion : {"none", "odometry", "heading", "true_heading"}, default "none"
        The motion model.
    lag : float, default 0.0
        Delay [s] of the logged velocities: the pose at ``t`` is the dead reckoning at
        ``t - lag`` (logged commands executed later).
    reference : {"centre", "start", "mean"}, default "centre"
        Each window's reference instant: its centre, its start, or the mean instant of its
        (kept) rows.
    mutual : bool, default False
        Keep only the rows whose reverse sighting (target -> observer) is in the same window
        (``stream="bearings"`` only); with ``"odometry"`` the targets' motion is removed too.
    starts : numpy.ndarray, optional
        (w,) starts of explicit windows [s]; default the recording's ticks.
    length : float, optional
        Length of the explicit windows [s], with ``starts``.

    Returns
    -------
    WindowedRows
        The windowed, carried rows.

    Raises
    ------
    ValueError
        On an unknown stream, motion or reference, a non-finite lag, ``mutual`` on landmark
        sightings, ``starts`` without a positive ``length``, or range and bearing streams that
        are not row-aligned.

    Examples
    --------
    Landmark sightings in 1 s windows, carried to each window's centre by odometry whose
    logged velocities lead the motion by 0.2 s:

    >>> rec = mrclam_recording(data, tick=1.0)  # doctest: +SKIP
    >>> rows = windowed_rows(rec, data, "landmark_bearings", motion="odometry", lag=0.2)
    ... # doctest: +SKIP
    """
    _check(stream, motion, lag, reference, mutual, starts, length)
    sel = _select(rec, stream, mutual, starts, length)
    t_ref = _reference(reference, sel.windows, sel.window, sel.time)
    azimuth, own, their = _carried(rec.n_robots, source, stream, motion, lag, mutual, sel, t_ref)
    return WindowedRows(
        n_robots=rec.n_robots,
        n_windows=sel.windows.n,
        index=sel.index,
        window=sel.window,
        observer=sel.observer,
        target=sel.target,
        time=sel.time,
        t_ref=t_ref,
        azimuth=azimuth,
        distance=sel.distance,
        observer_motion=own,
        target_motion=their,
    )


@dataclass(frozen=True)
class _Selection:
    """The rows kept, each with its window, observer, target, instant and measurements."""

    windows: _Windows
    index: np.ndarray
    window: np.ndarray
    observer: np.ndarray
    target: np.ndarray
    time: np.ndarray
    azimuth: np.ndarray
    distance: np.ndarray


def _select(rec: Recording, stream: str, mutual: bool, starts, length) -> _Selection:
    """Assign the stream's rows to windows (keeping only mutual ones with ``mutual``)."""
    range_stream, target_field = _STREAMS[stream]
    rows, ranges = getattr(rec, stream), getattr(rec, range_stream)
    _check_aligned(rows, ranges, stream)
    time = measurement_times(rec, stream)
    win = _tick_windows(rec, rows) if starts is None else _explicit_windows(time, starts, length)
    index, window = win.index, win.window
    observer = rows["observer"][index].astype(np.int64)
    target = rows[target_field][index].astype(np.int64)
    if mutual:
        keep = _mutual(rec.n_robots, win.n, window, observer, target)
        index, window, observer, target = index[keep], window[keep], observer[keep], target[keep]
    return _Selection(
        windows=win,
        index=index,
        window=window,
        observer=observer,
        target=target,
        time=time[index],
        azimuth=rows["azimuth"][index].astype(float),
        distance=ranges["range"][index].astype(float),
    )


def _carried(n: int, source, stream, motion, lag, mutual, sel: _Selection, t_ref: np.ndarray):
    """The rows' azimuths under the motion model, and the observers' (targets') motions."""
    azimuth, own, their = sel.azimuth, None, None
    if motion in ("odometry", "heading"):
        carry = _Carry(source, lag, sel.windows.explicit, sel.window, sel.time, t_ref)
        own = carry.motion(sel.observer)
        their = carry.motion(sel.target) if stream == "bearings" else None
    if motion == "odometry":
        keys = (n, sel.windows.n, sel.window, sel.observer, sel.target) if mutual else None
        azimuth = _compensated(azimuth, sel.distance, own, their, keys)
    elif motion == "heading":
        azimuth = azimuth + own[:, 2]
    elif motion == "true_heading":
        azimuth = azimuth + _true_headings(source, sel.observer, sel.time)
    return azimuth, own, their


def _check(stream, motion, lag, reference, mutual, starts, length) -> None:
    if stream not in _STREAMS:
        raise ValueError(f"stream must be one of {tuple(_STREAMS)}, got {stream!r}")
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {MOTIONS}, got {motion!r}")
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}, got {reference!r}")
    if not math.isfinite(lag):
        raise ValueError(f"lag must be a finite number of seconds, got {lag!r}")
    if mutual and stream != "bearings":
        raise ValueError("mutual: only robot-to-robot sightings (stream='bearings') are mutual")
    if starts is not None and not (length is not None and length > 0):
        raise ValueError(f"length must be positive with explicit window starts, got {length!r}")


def _check_aligned(rows: np.ndarray, ranges: np.ndarray, stream: str) -> None:
    robots = "i" in ranges.dtype.names
    observer, target = (ranges["i"], ranges["j"]) if robots else (ranges["observer"], None)
    aligned = len(rows) == len(ranges) and np.array_equal(rows["observer"], observer)
    if aligned and robots:
        aligned = np.array_equal(rows["target"], target)
    elif aligned:
        aligned = np.array_equal(rows["landmark"], ranges["landmark"])
    if not aligned:
        raise ValueError(f"{stream}: the range stream is not row-aligned with the bearings")


def _tick_windows(rec: Recording, rows: np.ndarray) -> _Windows:
    """The recording's ticks as the windows: each row in the window of its tick."""
    if "tick" in rec.config and "start" in rec.config:
        tick = float(rec.config["tick"])
        start = float(rec.config["start"]) + tick * np.arange(rec.n_ticks)
    else:  # not a real-data tick grid: no window starts to refer to
        start = None
    return _Windows(
        n=rec.n_ticks,
        index=np.arange(len(rows)),
        window=rows["tick"].astype(np.int64),
        centre=rec.times,
        start=start,
        explicit=False,
    )


def _explicit_windows(time: np.ndarray, starts: np.ndarray, length: float) -> _Windows:
    """Windows ``[start, start + length)`` by exact instant; a row may be in several."""
    starts = np.asarray(starts, dtype=np.float64)
    order = np.argsort(time, kind="stable")
    sorted_time = time[order]
    parts = []
    for s in starts:
        lo, hi = np.searchsorted(sorted_time, [s, s + length])
        parts.append(order[lo:hi])
    counts = [len(p) for p in parts]
    return _Windows(
        n=len(starts),
        index=np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64),
        window=np.repeat(np.arange(len(starts)), counts),
        centre=starts + length / 2,
        start=starts,
        explicit=True,
    )


def _mutual(n: int, n_windows: int, window, observer, target) -> np.ndarray:
    """Whether each row's reverse sighting (target -> observer) is in the same window."""
    seen = np.zeros((n_windows, n * n), dtype=bool)
    seen[window, observer * n + target] = True
    return seen[window, target * n + observer]


def _reference(reference: str, win: _Windows, window: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(k,) reference instant of each row's window."""
    if reference == "centre":
        return win.centre[window]
    if reference == "start":
        if win.start is None:
            raise ValueError("reference='start': the recording has no tick grid (config tick)")
        return win.start[window]
    present, inv = np.unique(window, return_inverse=True)
    mean = np.bincount(inv, weights=t, minlength=len(present)) / np.bincount(inv)
    return mean[inv]


@dataclass(frozen=True)
class _Carry:
    """Dead reckoning of robots between their rows' instants and reference instants."""

    source: MrclamData
    lag: float
    explicit: bool
    window: np.ndarray
    t: np.ndarray
    t_ref: np.ndarray

    def motion(self, robots: np.ndarray) -> np.ndarray:
        """How each row's robot moved between the row's instant and its reference instant.

        Tick windows (many, short): both instants of every row are dead-reckoned from the
        clock's zero, one integration per robot, and differenced. Explicit windows (few,
        long): each window's rows are integrated from its reference instant.

        Parameters
        ----------
        robots : numpy.ndarray
            (k,) the robot of each row (its observer, or its target).

        Returns
        -------
        numpy.ndarray
            (k, 3) pose of ``robots[k]``'s frame at ``t[k]`` in its frame at ``t_ref[k]``.
        """
        out = np.empty((len(robots), 3))
        if not self.explicit:
            for r in np.unique(robots):
                sel = robots == r
                k = int(sel.sum())
                times = np.concatenate([self.t[sel], self.t_ref[sel]]) - self.lag
                pose = odometry_poses(self.source, int(r), times, 0.0)
                out[sel] = relative_motion(pose[:k], pose[k:])
            return out
        bounds = np.searchsorted(self.window, np.arange(self.window.max(initial=-1) + 2))
        for w in np.flatnonzero(np.diff(bounds)):
            lo, hi = bounds[w], bounds[w + 1]
            origin = self.t_ref[lo] - self.lag
            for r in np.unique(robots[lo:hi]):
                sel = np.flatnonzero(robots[lo:hi] == r) + lo
                out[sel] = odometry_poses(self.source, int(r), self.t[sel] - self.lag, origin)
        return out


def _compensated(azimuth, distance, own, their, keys) -> np.ndarray:
    """Odometry-compensated azimuths: the observer's motion, and with ``keys`` (mutual rows:
    ``(n, n_windows, window, observer, target)``) the target's too, rotated by the pair's
    relative heading from an observer-only first pass (eq. 3.2)."""
    first = compensate(azimuth, distance, own)
    if keys is None or their is None:
        return first
    n, n_windows, window, observer, target = keys
    key = window * n * n + observer * n + target
    rev = window * n * n + target * n + observer
    mean, _ = circular_mean(key, first, n_windows * n * n)
    phi = wrap_angle(mean[key] - mean[rev] + np.pi)  # theta_target - theta_observer
    return compensate(azimuth, distance, own, their, phi)


def _true_headings(source: MrclamData, observer: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(k,) ground-truth heading of each row's observer at the row's instant (NaN outside
    the ground truth's span)."""
    heading = np.full(len(t), np.nan)
    for r in np.unique(observer):
        sel = observer == r
        heading[sel] = truth_poses(source, int(r), t[sel])[:, 2]
    return heading
