"""The interface every simulated sensor implements, and what they share.

A sensor is a class with a few declarations and one or two methods:

* ``section``: its scenario table ``[sensors.<section>]``; ``settings``: the frozen dataclass of
  that table's keys, defaults and checks (:func:`teamloc.sim.config.setting`);
* ``stream``: the :class:`~teamloc.sim.streams.Stream` it writes (record dtype, index ranges,
  rerun view, summary figures);
* ``seed_stream``: the name of the random generator it draws from (sensors that share a name
  share the generator);
* :meth:`Sensor.measure`: the rows of one sensing tick, from a :class:`SenseFrame`;
* :meth:`Sensor.observation`: how an environment shows those rows (or ``None``).

A :class:`PairSensor` measures (observer, target) pairs, the targets being robots or
landmarks (``targets``). It only says which pairs are within its reach
(:meth:`PairSensor.reach`); the sensor suite (:class:`teamloc.sim.sensing.Sensors`) casts one
ray per pair that any line-of-sight sensor needs and hands each sensor its visible pairs.

Sensors never import MuJoCo: a frame carries the geometry of the tick as arrays, and the
proprioceptive sensors read the ``MjData`` arrays they need from ``frame.data``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numba import njit

from teamloc.sim.sensors.packed import (
    angle_pack,
    distance_pack,
    drop_pairs,
    fill_angle_rows,
    fill_distance_rows,
    noise_code,
    packed_angle_rows,
    packed_distance_rows,
)
from teamloc.sim.streams import Stream

if TYPE_CHECKING:
    from teamloc.models.scene import ArenaLayout
    from teamloc.sim.sensing import TeamIndex

ROBOTS, LANDMARKS = "robots", "landmarks"


@dataclass(slots=True)
class SenseFrame:
    """The state of one sensing tick, as the sensors see it.

    Attributes
    ----------
    tick, time : int, float
        The tick index and its time [s] (``Recording.times[tick]``).
    period : float
        Sensing period [s].
    data : mujoco.MjData
        The simulator state (kinematics up to date).
    n : int
        Number of robots; targets ``0..n-1`` are the robots' eyes, ``n..n+L-1`` the landmarks.
    eye : numpy.ndarray
        (N, 3) world positions of the robots' sensor origins.
    rel, dist, az, el : numpy.ndarray
        From each eye to every target: world vectors (N, N + L, 3), distances, and azimuths
        and elevations in the observers' body frames (N, N + L).
    """

    tick: int
    time: float
    period: float
    data: Any
    n: int
    eye: np.ndarray
    rel: np.ndarray
    dist: np.ndarray
    az: np.ndarray
    el: np.ndarray

    def targets(self, kind: str) -> slice:
        """The target columns of ``kind`` (``"robots"`` or ``"landmarks"``)."""
        return slice(None, self.n) if kind == ROBOTS else slice(self.n, None)


@dataclass(frozen=True)
class ObsValue:
    """One dense observation array of a pair sensor: ``key`` holds field ``field`` of the rows
    at [observer, target], within [low, high] (clipped there when ``clip``)."""

    key: str
    field: str
    low: float
    high: float
    clip: bool = False


@dataclass(frozen=True)
class PairObservation:
    """A pair sensor's observation: one (N, N) or (N, L) float32 array per value (one or two
    values) and an int8 ``mask`` (1 where measured); ``symmetric`` also fills
    [target, observer] (two-way ranging)."""

    values: tuple[ObsValue, ...]
    mask: str
    symmetric: bool = False


@dataclass(frozen=True)
class RowObservation:
    """A proprioceptive sensor's observation: row ``robot`` of the (N, width) float32 array
    ``key`` gets the rows' fields in ``columns`` (field -> column), clipped to [-high, high].
    Sensors that declare the same key share the array (e.g. wheel and quadrotor odometry)."""

    key: str
    columns: tuple[tuple[str, int], ...]
    high: tuple[float, ...]


Observation = PairObservation | RowObservation


# Which pairs of a robot-to-robot block a sensor may measure (reach_mask's ``pairs``).
ALL_PAIRS, OTHER_ROBOTS, UPPER_PAIRS = 0, 1, 2


class Sensor:
    """Base class of the simulated sensors (see the module docstring).

    Parameters
    ----------
    settings : object
        The sensor's resolved ``[sensors.<section>]`` table (an instance of ``settings``).
    team : TeamIndex
        Where the team lives in the compiled model.
    rng : numpy.random.Generator
        The generator of the sensor's ``seed_stream``.
    """

    section: ClassVar[str]
    settings: ClassVar[type]
    stream: ClassVar[Stream]
    seed_stream: ClassVar[str]
    # Whether measure may read the frame's azimuths and elevations (az, el): a suite where
    # no sensor does computes only those of the pairs its compiled angle sensors list.
    frame_angles: ClassVar[bool] = True

    def __init__(self, settings: Any, team: TeamIndex, rng: np.random.Generator) -> None:
        self.cfg, self.team, self.rng = settings, team, rng

    @property
    def enabled(self) -> bool:
        """Whether the sensor records rows."""
        return bool(self.cfg.enabled)

    def empty(self) -> np.ndarray:
        """No rows."""
        return self.stream.empty()

    def idle(self) -> bool:
        """Whether :meth:`measure` gives no rows and changes nothing at every tick of this
        team (an odometry without its kind of robot): the suite then skips the call."""
        return False

    def measure(self, frame: SenseFrame) -> np.ndarray:
        """The rows of one tick (the ``stream``'s float64 layout); override."""
        raise NotImplementedError

    @classmethod
    def observation(cls, settings: Any, layout: ArenaLayout) -> Observation | None:
        """How an environment shows this sensor's rows.

        Parameters
        ----------
        settings : object
            The sensor's settings (bounds may depend on them).
        layout : ArenaLayout
            The arena (bounds may depend on its size).

        Returns
        -------
        PairObservation, RowObservation or None
            ``None``: not shown.
        """
        return None


class PairSensor(Sensor):
    """A sensor of (observer, target) pairs; ``targets`` is ``"robots"`` or ``"landmarks"``.

    Per tick the sensor suite asks which pairs are within reach, then for the rows of those it
    can measure. A new sensor implements both steps in Python: :meth:`reach` and
    :meth:`measure_pairs`. Either step may instead run in the suite's compiled tick: a sensor
    whose reach is the distance and field-of-view test of :func:`reach_mask` returns its
    parameters from :meth:`reach_rule` (and keeps the default :meth:`reach`), and
    :meth:`measure_listed` takes the measurable pairs as the suite lists them, in preallocated
    index arrays (the shipped sensors fill their rows there in one numba call). A subclass that
    overrides :meth:`reach` or :meth:`measure_pairs` below the class that supplies the compiled
    step gets its own method called (:func:`compiled_reach_rule`, :func:`row_maker`).
    """

    targets: ClassVar[str]

    @property
    def line_of_sight(self) -> bool:
        """Whether a measurement needs a clear line between the eyes (or eye and landmark)."""
        return bool(self.cfg.line_of_sight)

    def reach_rule(self) -> tuple[float, float, int] | None:
        """The reach as :func:`reach_mask`'s ``(max_range, half_fov, pairs)``, or ``None``
        (the default): the reach is :meth:`reach`'s own."""
        return None

    def reach(self, frame: SenseFrame) -> np.ndarray:
        """(N, M) bool: the pairs within range (and field of view).

        The default evaluates :meth:`reach_rule`; a sensor with another reach overrides this.

        Raises
        ------
        NotImplementedError
            Neither is implemented.
        """
        rule = self.reach_rule()
        if rule is None:
            raise NotImplementedError(f"{type(self).__name__}: implement reach or reach_rule")
        cols = frame.targets(self.targets)
        return reach_mask(frame.dist[:, cols], frame.az[:, cols], *rule)

    def measure_pairs(self, frame: SenseFrame, pairs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The rows of the measurable pairs; override.

        Parameters
        ----------
        frame : SenseFrame
            The tick.
        pairs : tuple of numpy.ndarray
            ``(observers, targets)``: the pairs within reach and, for line-of-sight sensors,
            in sight, in row-major order (target columns of the sensor's block).

        Returns
        -------
        numpy.ndarray
            The rows (the stream's float64 layout).
        """
        raise NotImplementedError

    def measure_listed(
        self, frame: SenseFrame, observers: np.ndarray, targets: np.ndarray, k: int
    ) -> np.ndarray:
        """The rows of the first ``k`` listed pairs; the default is :meth:`measure_pairs` of
        copies of them.

        Parameters
        ----------
        frame : SenseFrame
            The tick.
        observers, targets : numpy.ndarray
            int64 index arrays whose first ``k`` entries are the measurable pairs, as for
            :meth:`measure_pairs`: scratch of the suite, which may be changed in place and is
            overwritten at the next tick.
        k : int
            Number of pairs.

        Returns
        -------
        numpy.ndarray
            The rows (the stream's float64 layout).
        """
        return self.measure_pairs(frame, (observers[:k].copy(), targets[:k].copy()))


def _defined_in(cls: type, name: str) -> type:
    """The class of ``cls``'s method resolution order that defines ``name``."""
    return next(k for k in cls.__mro__ if name in vars(k))


def _overrides(cls: type, method: str, than: str) -> bool:
    """Whether ``cls`` redefines ``method`` below the class that defines ``than``."""
    a, b = _defined_in(cls, method), _defined_in(cls, than)
    return a is not b and issubclass(a, b)


def compiled_reach_rule(sensor: PairSensor) -> tuple[float, float, int] | None:
    """The sensor's :meth:`PairSensor.reach_rule` where the suite may evaluate it in its own
    kernel: ``None`` when there is none or when :meth:`PairSensor.reach` is overridden below
    the class that declares the rule (then ``reach`` is called)."""
    if _overrides(type(sensor), "reach", "reach_rule"):
        return None
    return sensor.reach_rule()


def reads_frame_angles(sensor: Sensor) -> bool:
    """Whether ``sensor`` may read a frame's azimuths and elevations beyond the pairs the
    suite lists for it.

    A pair sensor does not when it is disabled, or when its reach is a compiled rule without a
    field of view and its rows are the shipped compiled ones (:meth:`AngleSensor.measure_listed`
    reads the angles of its listed pairs only, :meth:`DistanceSensor.measure_listed` none);
    another sensor says so with its class attribute ``frame_angles``.
    """
    if not isinstance(sensor, PairSensor):
        return bool(type(sensor).frame_angles)
    if not sensor.enabled:
        return False
    rule = compiled_reach_rule(sensor)
    if rule is None or rule[1] < np.inf:
        return True
    return not shipped_rows(sensor)


def shipped_rows(sensor: PairSensor) -> bool:
    """Whether the pair sensor's rows are the shipped compiled ones: its
    :meth:`~PairSensor.measure_listed` is :class:`AngleSensor`'s or :class:`DistanceSensor`'s
    (with its ``row_pack``) and its ``measure_pairs`` not overridden below that class."""
    cls = type(sensor)
    shipped = _defined_in(cls, "measure_listed")
    if shipped not in (AngleSensor, DistanceSensor) or _defined_in(cls, "row_pack") is not shipped:
        return False
    return not _overrides(cls, "measure_pairs", "measure_listed")


def row_maker(sensor: PairSensor) -> Callable[[SenseFrame, np.ndarray, np.ndarray, int], Any]:
    """What gives the sensor's rows from the suite's listed pairs: its
    :meth:`PairSensor.measure_listed`, or the default one (through :meth:`measure_pairs`)
    when ``measure_pairs`` is overridden below the class that supplies ``measure_listed``."""
    if _overrides(type(sensor), "measure_pairs", "measure_listed"):
        return partial(PairSensor.measure_listed, sensor)
    return sensor.measure_listed


class AngleSensor(PairSensor):
    """A bearing sensor: the azimuth of each target within ``max_range`` and the field of view
    (``fov_deg``), with angular ``noise``, ``dropout`` and (where the settings have it)
    ``outlier_rate``; the elevation too where the observer or a robot target is a quadrotor
    (e-pucks carry planar sensors: 0 between them and to landmarks).

    A subclass declares ``pair_rule`` (which pairs of the block count, see :func:`reach_mask`)
    and ``obs_keys``, the observation keys of azimuth, elevation and mask. Its stream's fields
    are ``tick``, the two ends, ``time``, ``azimuth``, ``elevation``, in this order.
    """

    pair_rule: ClassVar[int]
    obs_keys: ClassVar[tuple[str, str, str]]

    def __init__(self, settings: Any, team: TeamIndex, rng: np.random.Generator) -> None:
        super().__init__(settings, team, rng)
        check_layout(self.stream, ANGLE_VALUES)
        air = np.zeros(team.n, dtype=bool)
        air[team.air] = True
        targets = air if self.targets == ROBOTS else np.zeros(len(team.landmark_pos), bool)
        self.measures_elevation = air[:, None] | targets[None, :]
        self._half_fov = half_fov(settings.fov_deg)
        # Fixed for the sensor's life: what the compiled tick needs, resolved once.
        self._dtype = self.stream.dtype()
        self._offset = 0 if self.targets == ROBOTS else team.n
        self._draw = settings.noise.sampler(rng)
        self._dropout = float(settings.dropout)
        self._outliers = float(getattr(settings, "outlier_rate", 0.0))

    def reach_rule(self) -> tuple[float, float, int]:
        """Within ``max_range`` and the field of view."""
        return float(self.cfg.max_range), self._half_fov, self.pair_rule

    def measure_pairs(self, frame: SenseFrame, pairs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The rows of the measurable ``pairs`` (:func:`angle_rows`)."""
        c = self.cfg
        outliers = getattr(c, "outlier_rate", 0.0)
        return angle_rows(
            self.stream,
            frame,
            pairs,
            self.measures_elevation,
            c.noise,
            c.dropout,
            outliers,
            self.rng,
        )

    def measure_listed(
        self, frame: SenseFrame, observers: np.ndarray, targets: np.ndarray, k: int
    ) -> np.ndarray:
        """The rows of the first ``k`` listed pairs: the same draws and rows as
        :meth:`measure_pairs`, the rows filled in one compiled call."""
        return _angle_rows(
            self._dtype,
            frame,
            (observers, targets, k, self._offset),
            self.measures_elevation,
            self._draw,
            self._dropout,
            self._outliers,
            self.rng,
        )

    def row_pack(self, frame: SenseFrame, observers: np.ndarray, targets: np.ndarray) -> tuple:
        """The compiled kernel and :class:`~teamloc.sim.sensors.packed.RowPack` that make
        :meth:`measure_listed`'s rows (the same draws) in one call per tick: ``kernel(pack,
        rows, tick, time, k)`` fills ``rows`` and returns how many it kept."""
        noise = self.cfg.noise
        scale = noise.std_deg if noise.kind == "gaussian" else noise.half_width_deg
        angles = (frame.az, frame.el, self.measures_elevation)
        rates = (self._dropout, self._outliers)
        code, scale = noise_code(noise.kind), float(np.deg2rad(scale))
        pack = angle_pack(self.rng, observers, targets, self._offset, *angles, code, scale, *rates)
        return packed_angle_rows, pack

    @classmethod
    def observation(cls, settings: Any, layout: ArenaLayout) -> PairObservation:
        """Azimuth in [-pi, pi], elevation in [-pi/2, pi/2] and the mask."""
        pi = float(np.float32(np.pi))
        azimuth, elevation, mask = cls.obs_keys
        return PairObservation(
            values=(
                ObsValue(azimuth, "azimuth", -pi, pi),
                ObsValue(elevation, "elevation", -pi / 2, pi / 2),
            ),
            mask=mask,
        )


class DistanceSensor(PairSensor):
    """A ranging sensor: the distance to each target within ``max_range`` with ``bias``,
    Gaussian noise (``noise_std``) and ``dropout``, clipped at 0 (:func:`distance_rows`).

    A subclass declares ``pair_rule`` (see :func:`reach_mask`), ``obs_keys`` (the observation
    keys of the range and its mask) and ``symmetric`` (two-way ranging: one row per unordered
    pair, shown in both directions). Its stream's fields are ``tick``, the two ends, ``time``
    and ``range``, in this order.
    """

    pair_rule: ClassVar[int]
    obs_keys: ClassVar[tuple[str, str]]
    symmetric: ClassVar[bool] = False

    def __init__(self, settings: Any, team: TeamIndex, rng: np.random.Generator) -> None:
        super().__init__(settings, team, rng)
        check_layout(self.stream, DISTANCE_VALUES)
        self._dtype = self.stream.dtype()
        self._offset = 0 if self.targets == ROBOTS else team.n

    def reach_rule(self) -> tuple[float, float, int]:
        """Within ``max_range``, any direction."""
        return float(self.cfg.max_range), np.inf, self.pair_rule

    def measure_pairs(self, frame: SenseFrame, pairs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The rows of the measurable ``pairs`` (:func:`distance_rows`)."""
        return distance_rows(self.stream, frame, pairs, self.cfg, self.rng)

    def measure_listed(
        self, frame: SenseFrame, observers: np.ndarray, targets: np.ndarray, k: int
    ) -> np.ndarray:
        """The rows of the first ``k`` listed pairs: the same draws and rows as
        :meth:`measure_pairs`, the rows filled in one compiled call."""
        listed = (observers, targets, k, self._offset)
        return _distance_rows(self._dtype, frame, listed, self.cfg, self.rng)

    def row_pack(self, frame: SenseFrame, observers: np.ndarray, targets: np.ndarray) -> tuple:
        """The compiled kernel and pack of :meth:`measure_listed`'s rows, as for
        :meth:`AngleSensor.row_pack`."""
        c = self.cfg
        noise = (float(c.bias), float(c.noise_std), float(c.dropout))
        pack = distance_pack(self.rng, observers, targets, self._offset, frame.dist, *noise)
        return packed_distance_rows, pack

    @classmethod
    def observation(cls, settings: Any, layout: ArenaLayout) -> PairObservation:
        """The range in [0, :func:`range_high`] (clipped there) and the mask."""
        value, mask = cls.obs_keys
        high = float(np.float32(range_high(settings)))
        return PairObservation(
            values=(ObsValue(value, "range", 0.0, high, clip=True),),
            mask=mask,
            symmetric=cls.symmetric,
        )


def range_high(settings: Any) -> float:
    """Upper end [m] of a range reading in practice: reach plus bias and six noise sigmas."""
    return float(settings.max_range + abs(settings.bias) + 6.0 * settings.noise_std)


def half_fov(fov_deg: float) -> float:
    """Half a field of view [rad]; ``inf`` for a full circle (no azimuth test)."""
    return np.inf if fov_deg >= 360.0 else float(np.deg2rad(fov_deg) / 2)


# The value fields that follow (tick, observer, target, time) in the compiled row layouts.
ANGLE_VALUES, DISTANCE_VALUES = ("azimuth", "elevation"), ("range",)


def check_layout(stream: Stream, values: tuple[str, ...]) -> None:
    """Check that ``stream``'s fields are ``tick``, its two ends, ``time``, then ``values``:
    the compiled row kernels write the fields by position.

    Raises
    ------
    TypeError
        Another layout.
    """
    want = ["tick", *(stream.ends or ("?", "?")), "time", *values]
    got = [name for name, _ in stream.fields]
    if got != want:
        raise TypeError(f"stream {stream.name}: fields {got}, expected {want}")


@njit(cache=True, inline="always")
def in_reach(dist, az, i, j, max_range, half_fov, pairs):
    """Whether block pair (i, j) is within reach (:func:`reach_mask`'s test of one pair)."""
    if (pairs == OTHER_ROBOTS and j == i) or (pairs == UPPER_PAIRS and j <= i):
        return False
    return dist <= max_range and abs(az) <= half_fov


@njit(cache=True)
def reach_mask(dist, az, max_range, half_fov, pairs):
    """(N, M) bool: ``dist <= max_range`` and ``|az| <= half_fov``.

    ``pairs`` is ALL_PAIRS, OTHER_ROBOTS (the diagonal dropped) or UPPER_PAIRS (only i < j,
    one row per unordered pair). Compiled: one call per sensor and tick.
    """
    n, m = dist.shape
    out = np.zeros((n, m), np.bool_)
    for i in range(n):
        for j in range(m):
            out[i, j] = in_reach(dist[i, j], az[i, j], i, j, max_range, half_fov, pairs)
    return out


def angle_rows(
    stream: Stream,
    frame: SenseFrame,
    pairs: tuple[np.ndarray, np.ndarray],
    measures_el: np.ndarray,
    noise: Any,
    dropout: float,
    outlier_rate: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Bearing rows (tick, observer, target, time, azimuth, elevation) of ``pairs``.

    Draws from ``rng`` in a fixed order: dropout, azimuth noise, elevation noise, outliers.
    Elevation is reported only where ``measures_el`` (planar e-puck pairs report 0); an outlier
    replaces the azimuth by a uniform one.

    Parameters
    ----------
    stream : Stream
        The bearing stream (its third field is the target or landmark index).
    frame : SenseFrame
        The tick.
    pairs : tuple of numpy.ndarray
        Observer and target indices (target columns of the sensor's block).
    measures_el : numpy.ndarray
        (N, M) bool, same block.
    noise : NoiseConfig
        Angular noise.
    dropout, outlier_rate : float
        Probabilities in [0, 1).
    rng : numpy.random.Generator
        The sensor's generator.

    Returns
    -------
    numpy.ndarray
        The rows, in the order of ``pairs``.
    """
    check_layout(stream, ANGLE_VALUES)
    return _angle_rows(
        stream.dtype(),
        frame,
        _listed(stream, frame, pairs),
        np.asarray(measures_el, dtype=bool),
        noise.sampler(rng),
        float(dropout),
        float(outlier_rate),
        rng,
    )


def distance_rows(
    stream: Stream,
    frame: SenseFrame,
    pairs: tuple[np.ndarray, np.ndarray],
    cfg: Any,
    rng: np.random.Generator,
) -> np.ndarray:
    """Range rows (tick, observer, target, time, range) of ``pairs``.

    The true eye-to-target distance plus ``cfg.bias`` and Gaussian noise of ``cfg.noise_std``,
    after ``cfg.dropout``; never negative (a ranging radio does not report one). Draws from
    ``rng``: dropout (when > 0), then one standard normal per kept row.

    Parameters
    ----------
    stream : Stream
        The range stream (robot or landmark targets).
    frame : SenseFrame
        The tick.
    pairs : tuple of numpy.ndarray
        Observer and target indices.
    cfg : object
        Settings with ``bias``, ``noise_std`` and ``dropout``.
    rng : numpy.random.Generator
        The sensor's generator.

    Returns
    -------
    numpy.ndarray
        The rows, in the order of ``pairs``.
    """
    check_layout(stream, DISTANCE_VALUES)
    return _distance_rows(stream.dtype(), frame, _listed(stream, frame, pairs), cfg, rng)


Listed = tuple[np.ndarray, np.ndarray, int, int]


def _listed(stream: Stream, frame: SenseFrame, pairs: tuple[np.ndarray, np.ndarray]) -> Listed:
    """``pairs`` as the row makers take them: int64 copies (dropout compacts them in place),
    their count, and the first frame column of the stream's target block."""
    i = np.array(pairs[0], dtype=np.int64).reshape(-1)
    j = np.array(pairs[1], dtype=np.int64).reshape(-1)
    offset = 0 if stream.target_kind != "landmark" else frame.n
    return i, j, len(i), offset


_NO_DRAWS = np.zeros(0)


def _angle_rows(
    dtype: np.dtype,
    frame: SenseFrame,
    listed: Listed,
    measures_el: np.ndarray,
    draw: Callable[[int], np.ndarray] | None,
    dropout: float,
    outlier_rate: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Bearing rows of the listed pairs (``draw``: the noise sampler, ``None`` for none);
    the draws as :func:`angle_rows` documents them, in Python, then one compiled call."""
    i, j, k, offset = listed
    if dropout > 0:
        k = drop_pairs(i, j, k, rng.random(k), dropout)
    az_noise = el_noise = _NO_DRAWS
    if draw is not None:
        # One call for both: the draws fill an array in order, so the first k are those of
        # draw(k) and the next k those of a second draw(k).
        both = draw(2 * k)
        az_noise, el_noise = both[:k], both[k:]
    u = outliers = _NO_DRAWS
    if outlier_rate > 0:
        u = rng.random(k)
        outliers = rng.uniform(-np.pi, np.pi, int(np.count_nonzero(u < outlier_rate)))
    rows = np.empty(k, dtype)
    noise = (draw is not None, az_noise, el_noise, outlier_rate, u, outliers)
    fill_angle_rows(
        rows, frame.tick, frame.time, i, j, offset, frame.az, frame.el, measures_el, *noise
    )
    return rows


def _distance_rows(
    dtype: np.dtype, frame: SenseFrame, listed: Listed, cfg: Any, rng: np.random.Generator
) -> np.ndarray:
    """Range rows of the listed pairs; the draws as :func:`distance_rows` documents them, in
    Python, then one compiled call."""
    i, j, k, offset = listed
    if cfg.dropout > 0:
        k = drop_pairs(i, j, k, rng.random(k), float(cfg.dropout))
    z = rng.standard_normal(k)
    rows = np.empty(k, dtype)
    bias, std = float(cfg.bias), float(cfg.noise_std)
    fill_distance_rows(rows, frame.tick, frame.time, i, j, offset, frame.dist, bias, std, z)
    return rows
