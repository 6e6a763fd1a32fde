"""Inputs of team localization: the team's description and its measurement streams as arrays.

:class:`TeamModel` says what the robots are (ground or aerial, sensor heights) and where the
known landmarks are; :class:`TeamData` holds a run's measurements as record arrays, one row per
measurement, each with the index of the tick it belongs to:

* ``odometry`` (:data:`ODOMETRY_DTYPE`): ``(tick, robot, delta, covariance)`` - the body-frame
  increment of ``robot`` from tick ``tick - 1`` to ``tick`` (see
  :mod:`teamloc.estimators.odometry`);
* ``bearings`` (:data:`BEARING_DTYPE`): ``(tick, observer, target, azimuth, elevation,
  sigma_azimuth, sigma_elevation, observer_offset, target_offset)`` - the target's sensor
  origin seen from the observer's, in the observer's level body frame; an infinite
  ``sigma_elevation`` means the elevation was not measured (planar sensors);
* ``ranges`` (:data:`RANGE_DTYPE`): ``(tick, i, j, range, sigma, i_offset, j_offset)``;
* ``landmark_bearings`` and ``landmark_ranges`` likewise, to landmark indices.

Offsets ``(dx, dy, dyaw)`` are each robot's motion, in its body frame, from its pose at the
tick to its pose at the instant the measurement was taken (zero for sensors that measure at
the ticks; the motion compensation of sensors that do not).

Examples
--------
>>> import numpy as np
>>> model = TeamModel(kinds=("ground", "ground"))
>>> data = TeamData(times=np.array([0.0, 0.1]), n_robots=2)
>>> data.n_ticks, len(data.bearings), model.n_robots
(2, 0, 2)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from teamloc.estimators.graphs import (
    MAX_NODES,
    as_float_array,
    shown,
    validate_count,
    validate_number,
)

__all__ = [
    "BEARING_DTYPE",
    "LANDMARK_BEARING_DTYPE",
    "LANDMARK_RANGE_DTYPE",
    "ODOMETRY_DTYPE",
    "RANGE_DTYPE",
    "ScalarFactors",
    "TeamData",
    "TeamModel",
    "check_rows",
    "empty_rows",
    "synthesize",
    "tie_ticks",
]

ODOMETRY_DTYPE = np.dtype(
    [
        ("tick", np.int32),
        ("robot", np.int32),
        ("delta", np.float64, 4),
        ("covariance", np.float64, (4, 4)),
    ]
)
BEARING_DTYPE = np.dtype(
    [
        ("tick", np.int32),
        ("observer", np.int32),
        ("target", np.int32),
        ("azimuth", np.float64),
        ("elevation", np.float64),
        ("sigma_azimuth", np.float64),
        ("sigma_elevation", np.float64),
        ("observer_offset", np.float64, 3),
        ("target_offset", np.float64, 3),
    ]
)
RANGE_DTYPE = np.dtype(
    [
        ("tick", np.int32),
        ("i", np.int32),
        ("j", np.int32),
        ("range", np.float64),
        ("sigma", np.float64),
        ("i_offset", np.float64, 3),
        ("j_offset", np.float64, 3),
    ]
)
LANDMARK_BEARING_DTYPE = np.dtype(
    [
        ("tick", np.int32),
        ("observer", np.int32),
        ("landmark", np.int32),
        ("azimuth", np.float64),
        ("elevation", np.float64),
        ("sigma_azimuth", np.float64),
        ("sigma_elevation", np.float64),
        ("observer_offset", np.float64, 3),
    ]
)
LANDMARK_RANGE_DTYPE = np.dtype(
    [
        ("tick", np.int32),
        ("observer", np.int32),
        ("landmark", np.int32),
        ("range", np.float64),
        ("sigma", np.float64),
        ("observer_offset", np.float64, 3),
    ]
)
STREAMS = {
    "odometry": ODOMETRY_DTYPE,
    "bearings": BEARING_DTYPE,
    "ranges": RANGE_DTYPE,
    "landmark_bearings": LANDMARK_BEARING_DTYPE,
    "landmark_ranges": LANDMARK_RANGE_DTYPE,
}
KINDS = ("ground", "air")
# Rows of one stream: a 24-robot team's bearings of a whole hour at 20 Hz are 4e7; 2**31
# rows (136 GiB) failed with MemoryError (found by the fuzz tests).
MAX_ROWS = 10**8


def _check_stream_name(stream: str) -> None:
    if not isinstance(stream, str) or stream not in STREAMS:
        raise ValueError(f"stream: one of {', '.join(STREAMS)}, got {shown(stream)}")


def empty_rows(stream: str, n: int = 0) -> np.ndarray:
    """A zero-filled record array of ``n`` rows of ``stream`` (offsets zero, sigmas 1).

    Parameters
    ----------
    stream : str
        One of ``"odometry"``, ``"bearings"``, ``"ranges"``, ``"landmark_bearings"``,
        ``"landmark_ranges"``.
    n : int
        Number of rows.

    Returns
    -------
    ndarray
        Rows of the stream's dtype (:data:`ODOMETRY_DTYPE` etc.), to be filled in.

    Raises
    ------
    ValueError
        An unknown stream, or ``n`` not an integer in ``[0, MAX_ROWS]``.

    Examples
    --------
    >>> rows = empty_rows("ranges", 2)
    >>> rows["i"], rows["j"], rows["range"] = 0, [1, 2], [1.5, 2.5]
    >>> rows.dtype.names, rows["sigma"].tolist()
    (('tick', 'i', 'j', 'range', 'sigma', 'i_offset', 'j_offset'), [1.0, 1.0])
    """
    _check_stream_name(stream)
    rows = np.zeros(validate_count(n, "n", maximum=MAX_ROWS), dtype=STREAMS[stream])
    for name in rows.dtype.names:
        if name.startswith("sigma"):
            rows[name] = 1.0
    return rows


@dataclass(frozen=True)
class TeamModel:
    """What the robots are and where the landmarks are.

    Attributes
    ----------
    kinds : tuple of str
        ``"ground"`` (planar: state x, y, yaw; height fixed) or ``"air"`` (x, y, z, yaw) per
        robot.
    ground_z : (N,) ndarray
        World height of each ground robot's body origin [m] (ignored for aerial robots).
    eye_dz : (N,) ndarray
        Height of each robot's sensor origin above its body origin [m].
    landmarks : (L, 3) ndarray
        Known landmark positions in the world frame [m] (empty: none).
    """

    kinds: tuple[str, ...]
    ground_z: np.ndarray | None = None
    eye_dz: np.ndarray | None = None
    landmarks: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        try:
            kinds = tuple(str(k) for k in self.kinds)
        except TypeError:  # None, a number, a 0-d array
            raise ValueError(
                f"TeamModel.kinds: a sequence of {KINDS}, got {shown(self.kinds)}"
            ) from None
        bad = [k for k in kinds if k not in KINDS]
        if bad:
            raise ValueError(f"TeamModel.kinds: each one of {KINDS}, got {bad[0]!r}")
        if not kinds:
            raise ValueError("TeamModel.kinds: at least one robot")
        n = len(kinds)
        object.__setattr__(self, "kinds", kinds)
        for name in ("ground_z", "eye_dz"):
            v = getattr(self, name)
            arr = np.zeros(n) if v is None else as_float_array(v, f"TeamModel.{name}").reshape(-1)
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"TeamModel.{name}: {n} finite values, got shape {arr.shape}")
            object.__setattr__(self, name, arr)
        lm = as_float_array(self.landmarks, "TeamModel.landmarks")
        if lm.ndim == 0:
            raise ValueError(f"TeamModel.landmarks: (L, 2) or (L, 3) finite, got {lm.shape}")
        lm = lm.reshape(-1, lm.shape[-1]) if lm.size else np.zeros((0, 3))
        if lm.shape[1] == 2:
            lm = np.column_stack([lm, np.zeros(len(lm))])
        if lm.shape[1] != 3 or not np.all(np.isfinite(lm)):
            raise ValueError(f"TeamModel.landmarks: (L, 2) or (L, 3) finite, got {lm.shape}")
        object.__setattr__(self, "landmarks", lm)

    @property
    def n_robots(self) -> int:
        return len(self.kinds)

    @property
    def air(self) -> np.ndarray:
        """(N,) bool: the aerial robots."""
        return np.array([k == "air" for k in self.kinds])

    @property
    def dof(self) -> np.ndarray:
        """(N,) state dimension of each robot: 3 (ground) or 4 (air)."""
        return np.where(self.air, 4, 3)


@dataclass(frozen=True)
class TeamData:
    """A run's measurements (see the module docstring for the streams).

    Attributes
    ----------
    times : (T,) ndarray
        Tick times [s], strictly increasing.
    n_robots : int
        Number of robots N (indices 0..N-1).
    odometry, bearings, ranges, landmark_bearings, landmark_ranges : record arrays
        Sorted by ``tick``.
    """

    times: np.ndarray
    n_robots: int
    odometry: np.ndarray = field(default_factory=lambda: empty_rows("odometry"))
    bearings: np.ndarray = field(default_factory=lambda: empty_rows("bearings"))
    ranges: np.ndarray = field(default_factory=lambda: empty_rows("ranges"))
    landmark_bearings: np.ndarray = field(default_factory=lambda: empty_rows("landmark_bearings"))
    landmark_ranges: np.ndarray = field(default_factory=lambda: empty_rows("landmark_ranges"))

    def __post_init__(self) -> None:
        times = as_float_array(self.times, "TeamData.times").reshape(-1)
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ValueError("TeamData.times: finite and strictly increasing")
        object.__setattr__(self, "times", times)
        n = self.n_robots
        if isinstance(n, bool | np.bool_) or not isinstance(n, int | np.integer) or n <= 0:
            raise ValueError(f"TeamData.n_robots: a positive integer, got {shown(n)}")
        if n > MAX_NODES:
            raise ValueError(f"TeamData.n_robots: at most {MAX_NODES}, got {n}")
        for name, dtype in STREAMS.items():
            rows = np.asarray(getattr(self, name))
            if rows.dtype != dtype:
                raise ValueError(f"TeamData.{name}: dtype must be teamloc's {name} layout")
            if rows.ndim != 1:  # a 2-d array of the layout reached the numba checks
                raise ValueError(f"TeamData.{name}: a 1-d array of rows, got shape {rows.shape}")
            object.__setattr__(self, name, rows)

    @property
    def n_ticks(self) -> int:
        return len(self.times)

    def validate(self, model: TeamModel) -> None:
        """Check every stream against the model and the tick grid.

        Parameters
        ----------
        model : TeamModel
            The team the data are of (its robot count and landmarks).

        Raises
        ------
        ValueError
            Unsorted ticks, a tick, robot or landmark index out of range, a robot measuring
            itself, a non-finite value, or a non-positive sigma; the message names the stream
            and the field.

        Examples
        --------
        >>> model = TeamModel(kinds=("ground", "ground"))
        >>> rows = empty_rows("ranges", 1)
        >>> rows["i"], rows["j"], rows["range"], rows["tick"] = 0, 1, 2.0, 5
        >>> TeamData(times=np.array([0.0, 0.1]), n_robots=2, ranges=rows).validate(model)
        Traceback (most recent call last):
        ...
        ValueError: TeamData.ranges.tick: indices must be in [0, 2), got 5
        """
        if model.n_robots != self.n_robots:
            raise ValueError(
                f"TeamData.n_robots: {self.n_robots}, but the model has {model.n_robots} robots"
            )
        n, n_lm, t = self.n_robots, len(model.landmarks), self.n_ticks
        for name in STREAMS:
            rows = getattr(self, name)
            if not len(rows):
                continue
            _check_range(rows["tick"], t, f"{name}.tick")
            if np.any(np.diff(rows["tick"]) < 0):
                raise ValueError(f"TeamData.{name}.tick: rows must be sorted by tick")
            check_rows(name, rows, n, n_lm)

    def at_tick(self, tick: int) -> dict[str, np.ndarray | float]:
        """The rows of every stream at one tick, as keyword arguments of
        :meth:`teamloc.estimators.team_localization.TeamLocalizer.update` (with ``time``).

        Parameters
        ----------
        tick : int
            Index into ``times``.

        Returns
        -------
        dict
            ``time`` (float) and each stream's rows at the tick (views).

        Raises
        ------
        ValueError
            ``tick`` not an integer in ``[0, n_ticks)``.

        Examples
        --------
        >>> rows = empty_rows("ranges", 1)
        >>> rows["i"], rows["j"], rows["range"] = 0, 1, 2.0
        >>> data = TeamData(times=np.array([0.0, 0.1]), n_robots=2, ranges=rows)
        >>> kw = data.at_tick(0)
        >>> sorted(kw)
        ['bearings', 'landmark_bearings', 'landmark_ranges', 'odometry', 'ranges', 'time']
        >>> kw["time"], len(kw["ranges"]), len(data.at_tick(1)["ranges"])
        (0.0, 1, 0)
        """
        tick = validate_count(tick, "tick", maximum=self.n_ticks - 1)
        out: dict[str, np.ndarray] = {"time": float(self.times[tick])}
        for name in STREAMS:
            rows = getattr(self, name)
            lo, hi = np.searchsorted(rows["tick"], [tick, tick + 1])
            out[name] = rows[lo:hi]
        return out

    def without(self, streams: tuple[str, ...] = (), robots: tuple[int, ...] = ()) -> TeamData:
        """A copy with whole streams emptied, and, when ``robots`` is given, only those robots'
        rows removed from the ``streams`` named (e.g. landmark sightings of robots 3 and 4).

        Parameters
        ----------
        streams : tuple of str
            The streams to empty or thin out.
        robots : tuple of int
            If given, only the rows whose first robot field (``robot``, ``observer`` or
            ``i``) is one of these are removed; a range measured by another robot to one of
            them stays.

        Returns
        -------
        TeamData
            The copy (the other streams shared, not copied).

        Raises
        ------
        ValueError
            An unknown stream name, or a robot that is not an index.

        Examples
        --------
        >>> rows = empty_rows("ranges", 2)
        >>> rows["i"], rows["j"], rows["range"] = [0, 1], [1, 2], 2.0
        >>> data = TeamData(times=np.array([0.0]), n_robots=3, ranges=rows)
        >>> len(data.without(("ranges",)).ranges)
        0
        >>> data.without(("ranges",), robots=(1,)).ranges["i"].tolist()  # robot 1's range gone
        [0]
        """
        kwargs = {name: getattr(self, name) for name in STREAMS}
        if not isinstance(streams, tuple | list) or not isinstance(robots, tuple | list):
            raise ValueError("streams, robots: tuples of stream names and robot indices")
        robots = tuple(validate_count(r, "robots", maximum=self.n_robots - 1) for r in robots)
        for name in streams:
            if not isinstance(name, str) or name not in STREAMS:
                raise ValueError(f"streams: each one of {', '.join(STREAMS)}, got {shown(name)}")
            rows = kwargs[name]
            if robots:
                first = rows.dtype.names[1]
                kwargs[name] = rows[~np.isin(rows[first], robots)]
            else:
                kwargs[name] = rows[:0]
        return TeamData(times=self.times, n_robots=self.n_robots, **kwargs)


_ROBOT_FIELDS = {
    "odometry": ("robot",),
    "bearings": ("observer", "target"),
    "ranges": ("i", "j"),
    "landmark_bearings": ("observer",),
    "landmark_ranges": ("observer",),
}
# The float fields, sub-arrays included (delta, covariance, offsets: their dtype's kind is
# "V", its base's "f"; testing the kind alone let a NaN odometry delta through to NaN
# estimates - found by the fuzz tests).
_FLOAT_FIELDS = {
    name: tuple(f for f in dtype.names if dtype[f].base.kind == "f")
    for name, dtype in STREAMS.items()
}


def check_rows(stream: str, rows: np.ndarray, n_robots: int, n_landmarks: int) -> None:
    """Check one stream's rows (not their ticks) against the team's size.

    What :meth:`TeamData.validate` and the localizers' streaming ``update`` check of every
    stream.

    Parameters
    ----------
    stream : str
        The stream's name (a key of the layouts, see :func:`empty_rows`).
    rows : ndarray
        Its rows, of the stream's dtype.
    n_robots, n_landmarks : int
        The team's size and the number of known landmarks.

    Raises
    ------
    ValueError
        A robot or landmark index out of range, a robot measuring itself, a non-finite value
        (an infinite ``sigma_elevation`` is allowed: not measured), a non-positive sigma, or an
        odometry covariance that is not symmetric with a non-negative diagonal; the message
        names the stream and the field.

    Examples
    --------
    >>> rows = empty_rows("ranges", 1)
    >>> rows["i"], rows["j"], rows["range"] = 0, 1, 2.0
    >>> check_rows("ranges", rows, n_robots=2, n_landmarks=0)  # fine: no output
    >>> check_rows("ranges", rows, n_robots=1, n_landmarks=0)
    Traceback (most recent call last):
    ...
    ValueError: TeamData.ranges.j: indices must be in [0, 1), got 1
    """
    _check_stream_name(stream)
    if not isinstance(rows, np.ndarray) or rows.dtype != STREAMS[stream] or rows.ndim != 1:
        raise ValueError(f"rows: a 1-d array of teamloc's {stream} layout")
    validate_count(n_robots, "n_robots", minimum=1, maximum=MAX_NODES)
    validate_count(n_landmarks, "n_landmarks")
    if not len(rows):
        return
    for f in _ROBOT_FIELDS[stream]:
        if _first_outside(rows[f], n_robots) >= 0:
            _check_range(rows[f], n_robots, f"{stream}.{f}")
    if stream.startswith("landmark") and _first_outside(rows["landmark"], n_landmarks) >= 0:
        _check_range(rows["landmark"], n_landmarks, f"{stream}.landmark")
    for f in _FLOAT_FIELDS[stream]:
        vals = rows[f].reshape(len(rows), -1)
        code = _float_problem(vals, f.startswith("sigma"), f == "sigma_elevation")
        if code == 1:
            raise ValueError(f"TeamData.{stream}.{f}: values must be finite")
        if code == 2:
            raise ValueError(f"TeamData.{stream}.{f}: must be > 0")
    if stream in ("bearings", "ranges"):
        a, b = _ROBOT_FIELDS[stream]
        if np.any(rows[a] == rows[b]):
            raise ValueError(f"TeamData.{stream}: a robot cannot measure itself ({a} == {b})")
    if stream == "odometry" and not _covariances_ok(rows["covariance"]):
        raise ValueError("TeamData.odometry.covariance: must be symmetric, >= 0 diagonal")


@njit(cache=True)
def _first_outside(values, upper):
    for k in range(values.shape[0]):
        if values[k] < 0 or values[k] >= upper:
            return k
    return -1


@njit(cache=True)
def _float_problem(vals, is_sigma, inf_ok):
    """0: fine; 1: not finite; 2: a sigma that is not positive."""
    for k in range(vals.shape[0]):
        for c in range(vals.shape[1]):
            v = vals[k, c]
            if v != v:
                return 1
            if is_sigma:
                if not v > 0:
                    return 2
                if v == np.inf and not inf_ok:
                    return 1
            elif v == np.inf or v == -np.inf:
                return 1
    return 0


@njit(cache=True)
def _covariances_ok(cov):
    for k in range(cov.shape[0]):
        scale = 0.0
        for i in range(4):
            if cov[k, i, i] < 0 or cov[k, i, i] != cov[k, i, i]:
                return False
            scale = max(scale, cov[k, i, i])
        for i in range(4):
            for j in range(i + 1, 4):
                if abs(cov[k, i, j] - cov[k, j, i]) > 1e-9 * max(scale, 1e-300):
                    return False
    return True


def _check_range(values: np.ndarray, upper: int, name: str) -> None:
    if len(values) and (values.min() < 0 or values.max() >= upper):
        bad = values[(values < 0) | (values >= upper)][0]
        raise ValueError(f"TeamData.{name}: indices must be in [0, {upper}), got {bad}")


@dataclass(frozen=True)
class ScalarFactors:
    """Measurements as scalar factors (one row per measured number), the solvers' form.

    Attributes
    ----------
    kind : (m,) int
        :data:`teamloc.estimators.team_factors.FACTOR_KINDS` index.
    a, b : (m,) int
        Observer robot; target robot (robot factors) or landmark index.
    z, sigma : (m,) float
        Measured value and its standard deviation.
    oa, ob : (m, 4) float
        Observer / target motion offsets ``(dx, dy, dyaw, dz)`` from the factor's tick pose
        to the measurement instant (body frame, level); ``(m, 3)`` arrays are taken as
        ``dz = 0``.
    tick : (m,) int
        Tick of each factor.
    """

    kind: np.ndarray
    a: np.ndarray
    b: np.ndarray
    z: np.ndarray
    sigma: np.ndarray
    oa: np.ndarray
    ob: np.ndarray
    tick: np.ndarray

    def __post_init__(self) -> None:
        for name in ("oa", "ob"):
            off = getattr(self, name)
            if off.ndim == 2 and off.shape[1] == 3:  # no vertical motion given
                object.__setattr__(self, name, np.column_stack([off, np.zeros(len(off))]))

    def __len__(self) -> int:
        return len(self.kind)

    @classmethod
    def empty(cls) -> ScalarFactors:
        i, f = np.zeros(0, np.int64), np.zeros(0)
        return cls(i, i, i, f, f, np.zeros((0, 3)), np.zeros((0, 3)), i)

    @classmethod
    def from_rows(
        cls,
        bearings: np.ndarray,
        ranges: np.ndarray,
        landmark_bearings: np.ndarray,
        landmark_ranges: np.ndarray,
    ) -> ScalarFactors:
        """One factor per azimuth, measured elevation (finite sigma) and range of the rows."""
        parts = []
        for rows, a, b, oa, ob, kinds in (
            (bearings, "observer", "target", "observer_offset", "target_offset", (0, 1)),
            (landmark_bearings, "observer", "landmark", "observer_offset", None, (3, 4)),
        ):
            if not len(rows):
                continue
            for kind, value, sig in zip(
                kinds, ("azimuth", "elevation"), ("sigma_azimuth", "sigma_elevation"), strict=True
            ):
                sel = rows if kind in (0, 3) else rows[np.isfinite(rows[sig])]
                if len(sel):
                    parts.append(
                        (
                            kind,
                            sel[a],
                            sel[b],
                            sel[value],
                            sel[sig],
                            sel[oa],
                            sel[ob] if ob else np.zeros((len(sel), 3)),
                            sel["tick"],
                        )
                    )
        for rows, a, b, oa, ob, kind in (
            (ranges, "i", "j", "i_offset", "j_offset", 2),
            (landmark_ranges, "observer", "landmark", "observer_offset", None, 5),
        ):
            if len(rows):
                parts.append(
                    (
                        kind,
                        rows[a],
                        rows[b],
                        rows["range"],
                        rows["sigma"],
                        rows[oa],
                        rows[ob] if ob else np.zeros((len(rows), 3)),
                        rows["tick"],
                    )
                )
        if not parts:
            return cls.empty()
        return cls(
            kind=np.concatenate([np.full(len(p[1]), p[0], np.int64) for p in parts]),
            a=np.concatenate([p[1] for p in parts]).astype(np.int64),
            b=np.concatenate([p[2] for p in parts]).astype(np.int64),
            z=np.concatenate([p[3] for p in parts]).astype(float),
            sigma=np.concatenate([p[4] for p in parts]).astype(float),
            oa=np.concatenate([p[5] for p in parts]).astype(float).reshape(-1, 3),
            ob=np.concatenate([p[6] for p in parts]).astype(float).reshape(-1, 3),
            tick=np.concatenate([p[7] for p in parts]).astype(np.int64),
        )

    def select(self, mask: np.ndarray) -> ScalarFactors:
        """The rows where ``mask`` (bool or index array) selects.

        Parameters
        ----------
        mask : (m,) bool ndarray or int ndarray
            Which factors to keep (a boolean mask, or indices).

        Returns
        -------
        ScalarFactors
            The selected factors, in the order of ``mask``.

        Examples
        --------
        >>> lb = empty_rows("landmark_bearings", 1)  # sigma_elevation 1: elevation measured
        >>> rg = empty_rows("ranges", 1)
        >>> rg["i"], rg["j"], rg["range"] = 0, 1, 2.0
        >>> none = empty_rows("bearings"), empty_rows("landmark_ranges")
        >>> f = ScalarFactors.from_rows(none[0], rg, lb, none[1])
        >>> f.kind.tolist(), f.select(f.kind == 2).z.tolist(), f.select(np.array([1])).kind.tolist()
        ([3, 4, 2], [2.0], [4])
        """
        mask = np.asarray(mask) if not isinstance(mask, slice) else mask
        if isinstance(mask, np.ndarray) and mask.dtype == bool and mask.all():
            return self  # frozen: sharing the arrays is safe
        return ScalarFactors(
            *(getattr(self, f)[mask] for f in ("kind", "a", "b", "z", "sigma", "oa", "ob", "tick"))
        )

    @staticmethod
    def concatenate(parts: list[ScalarFactors]) -> ScalarFactors:
        if not parts:
            return ScalarFactors.empty()
        names = ("kind", "a", "b", "z", "sigma", "oa", "ob", "tick")
        return ScalarFactors(*(np.concatenate([getattr(p, f) for p in parts]) for f in names))


def synthesize(
    model: TeamModel,
    poses: np.ndarray,
    times: np.ndarray,
    *,
    rng: np.random.Generator | None = None,
    sigma_bearing: float = 0.01,
    sigma_range: float = 0.02,
    odometry_sigma: tuple[float, float] = (1e-3, 1e-3),
    max_range: float = np.inf,
    streams: tuple[str, ...] = tuple(STREAMS),
    outlier_rate: float = 0.0,
) -> TeamData:
    """Measurements of a team moving along known poses (no physics): the input of tests,
    bounds and benchmarks that need the exact truth.

    Parameters
    ----------
    model : TeamModel
    poses : (T, N, 4) array_like
        True ``(x, y, z, yaw)`` of every robot at every tick (a ground robot's z is its
        model height, whatever is given).
    times : (T,) array_like
        Tick times [s].
    rng : numpy.random.Generator, optional
        Noise source; None gives noise-free measurements (the sigmas are still reported).
    sigma_bearing, sigma_range : float
        Bearing [rad] and range [m] standard deviations (> 0).
    odometry_sigma : (float, float)
        Standard deviation of each increment's position coordinates [m] and yaw [rad] (> 0).
    max_range : float
        Pairs farther apart than this are not measured [m].
    streams : tuple of str
        The streams to fill.
    outlier_rate : float
        Fraction of bearings replaced by uniform angles (with the nominal sigma), in [0, 1).

    Returns
    -------
    TeamData
        Every pair within ``max_range`` measured at every tick: azimuths (elevations where an
        aerial robot is involved), ranges once per unordered pair, landmark bearings and
        ranges, odometry increments between consecutive ticks.

    Raises
    ------
    ValueError
        One line naming the argument: ``model`` not a TeamModel, ``poses`` not finite of
        shape (T, N, 4) with ``times`` (T,), a sigma not a finite number > 0, ``max_range``
        not > 0, ``outlier_rate`` outside [0, 1), unknown ``streams``, ``rng`` not a Generator.

    Examples
    --------
    >>> model = TeamModel(kinds=("ground", "ground"))
    >>> poses = np.zeros((2, 2, 4)); poses[:, 1, 0] = 1.0
    >>> data = synthesize(model, poses, np.array([0.0, 0.1]))
    >>> data.bearings["azimuth"].round(6).tolist(), data.ranges["range"].tolist()
    ([0.0, -3.141593, 0.0, -3.141593], [1.0, 1.0])
    """
    if not isinstance(model, TeamModel):
        raise ValueError(f"model: a TeamModel, got {type(model).__name__}")
    X = as_float_array(poses, "poses").copy()
    times = as_float_array(times, "times")
    T = len(X) if X.ndim else 0
    n = model.n_robots
    if X.shape != (T, n, 4) or times.shape != (T,):
        raise ValueError(f"poses: shape (T, {n}, 4) with T = len(times), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("poses: must be finite")
    for name, v in (("sigma_bearing", sigma_bearing), ("sigma_range", sigma_range)):
        validate_number(v, name, above=0.0)
    if not isinstance(odometry_sigma, tuple | list) or len(odometry_sigma) != 2:
        raise ValueError(f"odometry_sigma: a pair (position, yaw), got {shown(odometry_sigma)}")
    for v in odometry_sigma:
        validate_number(v, "odometry_sigma", above=0.0)
    if not (isinstance(max_range, int | float | np.floating | np.integer) and max_range > 0):
        raise ValueError(f"max_range: must be a number > 0 (inf: no limit), got {shown(max_range)}")
    validate_number(outlier_rate, "outlier_rate", at_least=0.0)
    if not outlier_rate < 1:
        raise ValueError(f"outlier_rate: must be in [0, 1), got {outlier_rate!r}")
    if not isinstance(streams, tuple | list) or not all(
        isinstance(k, str) and k in STREAMS for k in streams
    ):
        raise ValueError(f"streams: names from {', '.join(STREAMS)}, got {shown(streams)}")
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: a numpy.random.Generator or None, got {type(rng).__name__}")
    air = model.air
    X[..., 2] = np.where(air, X[..., 2], model.ground_z)
    eye = X[..., :3].copy()
    eye[..., 2] += model.eye_dz
    noisy = rng is not None
    out: dict[str, np.ndarray] = {}
    if "odometry" in streams and T > 1:
        out["odometry"] = _synth_odometry(X, air, odometry_sigma, rng)
    targets = [("robot", eye)]
    if len(model.landmarks):
        targets.append(("landmark", np.broadcast_to(model.landmarks, (T, *model.landmarks.shape))))
    for kind, pts in targets:
        k, i, j = np.nonzero(np.ones((T, n, pts.shape[1]), bool))
        if kind == "robot":
            keep = i != j
            k, i, j = k[keep], i[keep], j[keep]
        d = pts[k, j] - eye[k, i]
        rho = np.hypot(d[:, 0], d[:, 1])
        dist = np.linalg.norm(d, axis=1)
        keep = dist <= max_range
        k, i, j, d, rho, dist = k[keep], i[keep], j[keep], d[keep], rho[keep], dist[keep]
        az = np.arctan2(d[:, 1], d[:, 0]) - X[k, i, 3]
        el = np.arctan2(d[:, 2], rho)
        measured_el = air[i] | (air[j] if kind == "robot" else False)
        if noisy:
            az = az + sigma_bearing * rng.standard_normal(len(az))
            el = el + sigma_bearing * rng.standard_normal(len(el)) * measured_el
            if outlier_rate > 0:
                bad = rng.random(len(az)) < outlier_rate
                az[bad] = rng.uniform(-np.pi, np.pi, int(bad.sum()))
            dist = dist + sigma_range * rng.standard_normal(len(dist))
        name = "bearings" if kind == "robot" else "landmark_bearings"
        if name in streams:
            rows = empty_rows(name, len(k))
            rows["tick"], rows["observer"], rows[rows.dtype.names[2]] = k, i, j
            rows["azimuth"] = (az + np.pi) % (2 * np.pi) - np.pi
            rows["elevation"] = np.where(measured_el, el, 0.0)
            rows["sigma_azimuth"] = sigma_bearing
            rows["sigma_elevation"] = np.where(measured_el, sigma_bearing, np.inf)
            out[name] = rows
        name = "ranges" if kind == "robot" else "landmark_ranges"
        if name in streams:
            once = i < j if kind == "robot" else np.ones(len(k), bool)
            rows = empty_rows(name, int(once.sum()))
            first, second = ("i", "j") if kind == "robot" else ("observer", "landmark")
            rows["tick"], rows[first], rows[second] = k[once], i[once], j[once]
            rows["range"], rows["sigma"] = dist[once], sigma_range
            out[name] = rows
    return TeamData(times=times, n_robots=n, **out)


def _synth_odometry(X, air, sigma, rng) -> np.ndarray:
    T, n = X.shape[:2]
    a, b = X[:-1].reshape(-1, 4), X[1:].reshape(-1, 4)
    c, s = np.cos(a[:, 3]), np.sin(a[:, 3])
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    dyaw = (b[:, 3] - a[:, 3] + np.pi) % (2 * np.pi) - np.pi
    delta = np.column_stack([c * dx + s * dy, -s * dx + c * dy, b[:, 2] - a[:, 2], dyaw])
    robot = np.tile(np.arange(n), T - 1)
    std = np.array([sigma[0], sigma[0], sigma[0], sigma[1]], dtype=float)
    std = np.repeat(std[None], len(delta), axis=0)
    std[~air[robot], 2] = 0.0  # a ground robot's height does not change
    if rng is not None:
        delta = delta + std * rng.standard_normal(delta.shape)
    rows = empty_rows("odometry", len(delta))
    rows["tick"], rows["robot"] = np.repeat(np.arange(1, T), n), robot
    rows["delta"] = delta
    rows["covariance"] = np.einsum("ki,ij->kij", std**2, np.eye(4))
    return rows


def tie_ticks(
    data: TeamData, model: TeamModel, frame: str = "world", reference: int = 0
) -> np.ndarray:
    """Each robot's first tick at which its measurements tie it to the estimate's frame.

    In the world frame a robot is tied by a sighting of a landmark; in either frame, by a
    robot-to-robot measurement with a robot tied at or before that tick (transitively, at the
    same tick too); in the team frame the reference robot is tied at tick 0.

    Parameters
    ----------
    data : TeamData
        The run's measurements.
    model : TeamModel
        The team the data are of (the ties depend on the data only).
    frame : str
        ``"world"`` or ``"team"`` (the estimate's frame).
    reference : int
        The team frame's reference robot.

    Returns
    -------
    (N,) int ndarray
        The tick, or -1 for robots never tied.

    Raises
    ------
    ValueError
        ``frame`` not ``"world"`` or ``"team"``, ``reference`` not a robot index.

    Examples
    --------
    >>> model = TeamModel(kinds=("ground",) * 3)
    >>> rows = empty_rows("ranges", 2)
    >>> rows["tick"], rows["i"], rows["j"] = [1, 4], [0, 1], [1, 0]
    >>> tie_ticks(TeamData(times=np.arange(5.0), n_robots=3, ranges=rows), model, "team").tolist()
    [0, 1, -1]
    """
    n = data.n_robots
    if frame not in ("world", "team"):
        raise ValueError(f"frame: 'world' or 'team', got {shown(frame)}")
    reference = validate_count(reference, "reference", maximum=n - 1)
    tie = np.full(n, -1, dtype=np.int64)
    if frame == "team":
        tie[reference] = 0
    first_lm = {}
    for name in ("landmark_bearings", "landmark_ranges"):
        rows = getattr(data, name)
        for r in np.unique(rows["observer"]):
            t = int(rows["tick"][rows["observer"] == r].min())
            first_lm[int(r)] = min(first_lm.get(int(r), t), t)
    if frame == "world":
        for r, t in first_lm.items():
            tie[r] = t
    pairs = [
        (data.bearings["tick"], data.bearings["observer"], data.bearings["target"]),
        (data.ranges["tick"], data.ranges["i"], data.ranges["j"]),
    ]
    tick = np.concatenate([p[0] for p in pairs])
    a = np.concatenate([p[1] for p in pairs])
    b = np.concatenate([p[2] for p in pairs])
    order = np.argsort(tick, kind="stable")
    tick, a, b = tick[order], a[order], b[order]
    changed = True
    while changed:  # a few passes settle chains within a tick
        changed = False
        for t, i, j in zip(tick, a, b, strict=True):
            for u, v in ((i, j), (j, i)):
                if 0 <= tie[u] <= t and (tie[v] < 0 or tie[v] > t):
                    tie[v] = t
                    changed = True
    return tie
