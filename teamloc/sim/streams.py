"""What a measurement stream of a :class:`~teamloc.sim.recording.Recording` is: a declaration.

A :class:`Stream` names a record array of the Recording and says, in one place, what its rows
are (the record fields), which fields index ticks, robots or landmarks (so that the Recording
can check them), which fields are the (observer, target) ends of a pair measurement, how the
rerun logger draws it (:class:`Graph`, :class:`Rays`, :class:`DeadReckoning`) and which error
figures against ground truth its summary line reports (:class:`Metric`). The registry of every
stream is :data:`teamloc.sim.registry.STREAMS`.

Every stream's first field is ``tick`` (int32), the index of its sensing tick. Pair streams
carry a float64 ``time`` [s] (the measurement's own instant, on the clock of
``Recording.times``), which stays float64 when the recording stores its other floats in
single precision.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

PRECISIONS = ("float64", "float32")
TIME = "time"
# What an index field counts: its allowed range is [0, T), [0, N) or [0, L).
TICK, ROBOT, LANDMARK = "tick", "robot", "landmark"
INDEX_KINDS = (TICK, ROBOT, LANDMARK)


@dataclass(frozen=True)
class Graph:
    """Rerun view: each row as an edge from the observer's sensor origin to the target (a
    robot's sensor origin or a landmark), drawn per tick as line strips at ``entity``."""

    entity: str
    color: tuple[int, int, int]
    radius: float = 0.002


@dataclass(frozen=True)
class Rays:
    """Rerun view: each row as an arrow from the observer along the *measured* direction
    (``azimuth``, ``elevation`` rotated to the world by the observer's true pose), as long as
    the true distance, at ``entity`` (thinned by ``rays_every``). With ``error_series`` the
    mean absolute azimuth error per tick [deg] is logged there too."""

    entity: str
    error_series: str | None = None


@dataclass(frozen=True)
class DeadReckoning:
    """Rerun view of a dead-reckoned ``x, y, theta`` stream: the whole paths mapped into the
    world through the true start poses (static strips at ``paths``), the current points per
    tick at ``points``, and each robot's position error at ``errors``/<name>."""

    paths: str
    points: str
    errors: str


View = Graph | Rays | DeadReckoning


@dataclass(frozen=True)
class Metric:
    """One error figure of a stream against ground truth, for the summary line.

    Attributes
    ----------
    key : str
        Key in :func:`teamloc.sim.analysis.summary_metrics` (e.g. ``"range_error_m"``).
    label : str
        What ``teamloc info`` prints before the figures.
    unit : str
        Unit of the errors.
    errors : callable
        ``errors(rec) -> (M,) array`` of errors (NaN where truth is missing).
    signed : bool
        Signed errors (mean and std are reported) or absolute ones (mean, p90, max).
    """

    key: str
    label: str
    unit: str
    errors: Callable[[Any], np.ndarray]
    signed: bool = False


@dataclass(frozen=True)
class Stream:
    """The declaration of one record-array stream of a Recording.

    Attributes
    ----------
    name : str
        The Recording attribute, e.g. ``"bearings"``.
    fields : tuple of (str, numpy type)
        The record fields in order, ``tick`` first.
    index : dict
        Index fields and what they count: ``"tick"``, ``"robot"`` or ``"landmark"``.
    meaning : str
        One line on what a row is (the README's Recording table).
    ends : tuple of str, optional
        The (observer, target) fields of a pair measurement; the target's kind is its
        ``index`` entry (a robot or a landmark).
    views : tuple
        How :func:`teamloc.sim.rerun_log.log_recording` draws it.
    metrics : tuple of Metric
        Its error figures in :func:`teamloc.sim.analysis.summary_metrics`.

    Examples
    --------
    >>> s = Stream("pings", (("tick", np.int32), ("robot", np.int16), ("rssi", np.float64)),
    ...            {"tick": "tick", "robot": "robot"}, "received signal strength")
    >>> s.dtype("float32")["rssi"]
    dtype('float32')
    """

    name: str
    fields: tuple[tuple[str, Any], ...]
    index: dict[str, str]
    meaning: str
    ends: tuple[str, str] | None = None
    views: tuple[View, ...] = ()
    metrics: tuple[Metric, ...] = ()
    _dtypes: dict[str, np.dtype] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [f for f, _ in self.fields]
        if names[:1] != ["tick"] or self.index.get("tick") != TICK:
            raise ValueError(f"stream {self.name}: the first field must be the tick index")
        bad = [f for f, kind in self.index.items() if f not in names or kind not in INDEX_KINDS]
        if bad:
            raise ValueError(f"stream {self.name}: index field {bad[0]!r} is not a field")
        if self.ends is not None and not set(self.ends) <= set(self.index):
            raise ValueError(f"stream {self.name}: ends {self.ends} must be index fields")
        single = [
            (n, np.float32 if np.dtype(t).kind == "f" and n != TIME else t) for n, t in self.fields
        ]
        dtypes = {"float64": np.dtype(list(self.fields)), "float32": np.dtype(single)}
        object.__setattr__(self, "_dtypes", dtypes)

    def dtype(self, precision: str = "float64") -> np.dtype:
        """The record dtype; ``precision="float32"`` stores the float fields (but ``time``)
        in single precision.

        Raises
        ------
        ValueError
            ``precision`` not in :data:`PRECISIONS`.
        """
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
        return self._dtypes[precision]

    def empty(self, precision: str = "float64") -> np.ndarray:
        """An empty record array of this stream."""
        return np.zeros(0, dtype=self.dtype(precision))

    @property
    def has_time(self) -> bool:
        """Whether rows carry their own measurement instant (``time``)."""
        return any(n == TIME for n, _ in self.fields)

    @property
    def value_fields(self) -> tuple[str, ...]:
        """The float fields (``time`` included): they must be finite."""
        return tuple(n for n, t in self.fields if np.dtype(t).kind == "f")

    @property
    def target_kind(self) -> str | None:
        """``"robot"`` or ``"landmark"`` for pair streams, else ``None``."""
        return None if self.ends is None else self.index[self.ends[1]]
