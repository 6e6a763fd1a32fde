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

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numba import njit

from teamloc.geometry import wrap_angle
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

    def __init__(self, settings: Any, team: TeamIndex, rng: np.random.Generator) -> None:
        self.cfg, self.team, self.rng = settings, team, rng

    @property
    def enabled(self) -> bool:
        """Whether the sensor records rows."""
        return bool(self.cfg.enabled)

    def empty(self) -> np.ndarray:
        """No rows."""
        return self.stream.empty()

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
    """A sensor of (observer, target) pairs; ``targets`` is ``"robots"`` or ``"landmarks"``."""

    targets: ClassVar[str]

    @property
    def line_of_sight(self) -> bool:
        """Whether a measurement needs a clear line between the eyes (or eye and landmark)."""
        return bool(self.cfg.line_of_sight)

    def reach(self, frame: SenseFrame) -> np.ndarray:
        """(N, M) bool: the pairs within range (and field of view); override."""
        raise NotImplementedError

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


class AngleSensor(PairSensor):
    """A bearing sensor: the azimuth of each target within ``max_range`` and the field of view
    (``fov_deg``), with angular ``noise``, ``dropout`` and (where the settings have it)
    ``outlier_rate``; the elevation too where the observer or a robot target is a quadrotor
    (e-pucks carry planar sensors: 0 between them and to landmarks).

    A subclass declares ``pair_rule`` (which pairs of the block count, see :func:`reach_mask`)
    and ``obs_keys``, the observation keys of azimuth, elevation and mask.
    """

    pair_rule: ClassVar[int]
    obs_keys: ClassVar[tuple[str, str, str]]

    def __init__(self, settings: Any, team: TeamIndex, rng: np.random.Generator) -> None:
        super().__init__(settings, team, rng)
        air = np.zeros(team.n, dtype=bool)
        air[team.air] = True
        targets = air if self.targets == ROBOTS else np.zeros(len(team.landmark_pos), bool)
        self.measures_elevation = air[:, None] | targets[None, :]
        self._half_fov = half_fov(settings.fov_deg)

    def reach(self, frame: SenseFrame) -> np.ndarray:
        """The pairs within ``max_range`` and the field of view."""
        cols = frame.targets(self.targets)
        return reach_mask(
            frame.dist[:, cols],
            frame.az[:, cols],
            self.cfg.max_range,
            self._half_fov,
            self.pair_rule,
        )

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
    pair, shown in both directions).
    """

    pair_rule: ClassVar[int]
    obs_keys: ClassVar[tuple[str, str]]
    symmetric: ClassVar[bool] = False

    def reach(self, frame: SenseFrame) -> np.ndarray:
        """The pairs within ``max_range`` (any direction)."""
        cols = frame.targets(self.targets)
        return reach_mask(
            frame.dist[:, cols], frame.az[:, cols], self.cfg.max_range, np.inf, self.pair_rule
        )

    def measure_pairs(self, frame: SenseFrame, pairs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The rows of the measurable ``pairs`` (:func:`distance_rows`)."""
        return distance_rows(self.stream, frame, pairs, self.cfg, self.rng)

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
            if (pairs == 1 and j == i) or (pairs == 2 and j <= i):
                continue
            out[i, j] = dist[i, j] <= max_range and abs(az[i, j]) <= half_fov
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
    i, j = pairs
    if dropout > 0:
        keep = rng.random(len(i)) >= dropout
        i, j = i[keep], j[keep]
    block = _block(stream, frame)
    az, el = frame.az[:, block], frame.el[:, block]
    rows = _new_rows(stream, frame, i, j)
    azimuth = az[i, j]
    measured = measures_el[i, j]
    elevation = np.where(measured, el[i, j], 0.0)
    if noise.kind != "none":
        azimuth = azimuth + noise.sample(rng, len(i))
        elevation = np.where(measured, elevation + noise.sample(rng, len(i)), 0.0)
    if outlier_rate > 0:
        out = rng.random(len(i)) < outlier_rate
        azimuth[out] = rng.uniform(-np.pi, np.pi, int(out.sum()))
    rows["azimuth"] = wrap_angle(azimuth)
    rows["elevation"] = np.clip(elevation, -np.pi / 2, np.pi / 2)
    return rows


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
    i, j = pairs
    if cfg.dropout > 0:
        keep = rng.random(len(i)) >= cfg.dropout
        i, j = i[keep], j[keep]
    dist = frame.dist[:, _block(stream, frame)]
    rows = _new_rows(stream, frame, i, j)
    rows["range"] = np.maximum(
        dist[i, j] + cfg.bias + cfg.noise_std * rng.standard_normal(len(i)), 0.0
    )
    return rows


def _block(stream: Stream, frame: SenseFrame) -> slice:
    """The frame's target columns of a pair stream's targets."""
    return frame.targets(LANDMARKS if stream.target_kind == "landmark" else ROBOTS)


def _new_rows(stream: Stream, frame: SenseFrame, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Rows of a pair stream with tick, ends and time set."""
    rows = np.empty(len(i), dtype=stream.dtype())
    rows["tick"], rows["time"] = frame.tick, frame.time
    rows[stream.ends[0]], rows[stream.ends[1]] = i, j
    return rows
