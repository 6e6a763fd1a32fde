"""Write a :class:`Recording` to a rerun ``.rrd`` file (rerun-sdk 0.41, no viewer needed).

Entities (world frame, z up, metres):

* ``world/arena/...`` (static): floor, walls, pillars, landmarks — from ``rec.config["arena"]``
  when the recording is simulated; landmarks always.
* ``world/robots/<name>``: the true pose over time (``Transform3D`` columns), with static
  shapes below it: an e-puck is a cylinder, a quadrotor an ellipsoid hull, two capsule arms
  and four rotor discs (the front pair red), a robot of real data a generic cylinder; every
  robot has a heading arrow (``.../heading``). ``world/paths/truth``: the whole true paths
  (static line strips).
* Every stream of :data:`teamloc.sim.registry.STREAMS` with rows, drawn as its declaration
  says (:mod:`teamloc.sim.streams`): :class:`~teamloc.sim.streams.Graph` views as edges
  between the sensor origins (or to the landmark) per tick (``world/sensing/bearing_graph``,
  ``range_graph``, ``landmark_range_graph``); :class:`~teamloc.sim.streams.Rays` as arrows
  from the observer along the *measured* direction, rotated to the world by its true pose, as
  long as the true distance (``world/sensing/bearing_rays``, ``landmark_rays``), with the
  mean absolute azimuth error per tick (``errors/bearing_abs_error_deg``);
  :class:`~teamloc.sim.streams.DeadReckoning` as the dead-reckoned paths mapped into the
  world through the true start poses (``world/paths/odometry``), their current points
  (``world/odometry``) and the drift per robot (``errors/odometry_drift_m/<name>``).
* Anything in ``extras`` (estimates from experiments): ``{entity: (ticks, positions)}``;
  ``extra_logging(stream, time_columns)`` may log any further entities (e.g. rigid components
  coloured) into the same stream.

Time series carry a legend name per robot and quantity (``rr.SeriesLines``) and the default
blueprint (:func:`blueprint`) plots them one unit per panel ("position error [m]", "angle
error [deg]", ...), the unit read from the entity path (a ``_m`` / ``_mm`` / ``_deg`` suffix
of a path segment, e.g. ``errors/odometry_drift_m`` or ``errors_deg/...``); the top view's
camera frames the arena.

Everything time-varying goes through ``send_columns``: per-call ``rr.log`` would cost ~100x
more for long runs. The per-tick views of the streams (graphs, rays, error means, current
dead-reckoned points) are sent in windows of :data:`CHUNK_TICKS` ticks, each window built,
sent and flushed to the file before the next, so that the memory a log needs beside the
recording stays bounded by one window (the per-tick geometry, its Arrow arrays, rerun's
encoding) whatever the run's length; the true poses go window by window too (one send per
robot and window), the drift series in one send per robot at the end. Timelines: ``tick``
(sequence) and ``sim_time`` (duration: the recording's times rounded to whole nanoseconds,
exactly).

Each file is its own rerun recording: a fresh random recording id (uuid4) under the
scenario's name as application id, so runs of one scenario open side by side instead of
merging. The simulation and every other output stay byte-identical for a seed; an ``.rrd``
differs from run to run by its ids and log times.
"""

from __future__ import annotations

import bisect
import os
import re
import uuid
from collections.abc import Callable, Iterable
from functools import cached_property
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from numba import njit

from teamloc.geometry import wrap_angle, wxyz_to_xyzw
from teamloc.sim.analysis import frames, odometry_errors, odometry_in_world
from teamloc.sim.recording import Recording
from teamloc.sim.registry import STREAMS
from teamloc.sim.streams import DeadReckoning, Graph, Rays, Stream

APP_ID = "teamloc"  # application id of recordings without a scenario name
# Per robot kind: colour. "ground" (real data) is drawn as a generic robot, not to the scale of
# any platform.
KIND_COLORS = {"epuck": (230, 120, 40), "quadrotor": (40, 120, 230), "ground": (200, 90, 90)}
HEADING_COLOR = (40, 30, 30)
RAY_COLOR, LANDMARK_RAY_COLOR = (40, 110, 40, 150), (200, 150, 20, 150)
FRONT_ROTOR_COLOR, REAR_ROTOR_COLOR = (230, 60, 40), (200, 200, 200)
# Cylinder bodies (body frame): radius, length, centre height. The e-puck's is its chassis
# (teamloc/models/epuck.xml), the ground robot's a generic 0.1 m x 0.1 m drum.
CYLINDER_BODY = {"epuck": (0.035, 0.05, 0.0075), "ground": (0.1, 0.1, 0.05)}
# The quadrotor (teamloc/models/quadrotor.xml): motors on the diagonals at +-QUAD_ARM,
# 23 mm rotor radius, a flat ellipsoid for the board and battery.
QUAD_ARM, QUAD_ROTOR_RADIUS = 0.0325, 0.023
QUAD_HULL_HALF = (0.022, 0.016, 0.008)
# Heading arrow: from the body's top, this long (m).
HEADING_LENGTH = {"epuck": 0.09, "quadrotor": 0.11, "ground": 0.22}
BODY_TOP = {"epuck": 0.035, "quadrotor": 0.01, "ground": 0.11}
# A time series' unit, from its entity path: a path segment ending in _m, _mm or _deg.
UNIT_TITLES = {"m": "position error [m]", "mm": "error [mm]", "deg": "angle error [deg]"}
_UNIT_RE = re.compile(r"(?:^|_)(m|mm|deg)$")
# Flat copies of the walls and pillars, drawn in the top view instead of the full-height ones.
FOOTPRINTS = "world/arena/footprints"
# rerun's 3-D views have a 55 degree vertical field of view.
RERUN_FOV_Y = np.deg2rad(55.0)
# Ticks per window of the per-tick stream views: each window's columns are built, sent and
# flushed to the file before the next. 500 ticks (25 s at 20 Hz; ~90k bearing rows for 20
# e-pucks): a 600 s log of 20 e-pucks needs ~55 MB beside its 157 MB recording (one send per
# entity needed ~480 MB), in 0.6x the CPU time of one send per entity; 250 or 1000 ticks
# change either by a few percent.
CHUNK_TICKS = 500
TimeColumns = list[rr.TimeColumn]


def series_unit(entity: str) -> str | None:
    """The unit of a time series entity by the naming convention: the last path segment
    ending in ``_m``, ``_mm`` or ``_deg`` (``errors/odometry_drift_m/epuck0`` -> ``"m"``,
    ``errors_deg/estimate/epuck0`` -> ``"deg"``); ``None`` without one."""
    for part in reversed(entity.strip("/").split("/")):
        found = _UNIT_RE.search(part)
        if found:
            return found.group(1)
    return None


def top_view_eye(rec: Recording, aspect: float = 1.0) -> rrb.EyeControls3D:
    """A camera straight above the arena (world +y up in the image) at the height where the
    floor (arena, true paths, landmarks) fills the 55 degree vertical field of view of a
    panel of width/height ``aspect`` with a 5 % margin."""
    (x0, y0), (x1, y1) = _extent(rec)
    half = 0.5 * max(y1 - y0, (x1 - x0) / aspect) * 1.05
    distance = half / np.tan(RERUN_FOV_Y / 2)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return rrb.EyeControls3D(
        position=[cx, cy, distance], look_target=[cx, cy, 0.0], eye_up=[0.0, 1.0, 0.0]
    )


def _extent(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper x-y corners of what the top view shows: the floor (simulated runs),
    the true paths and the landmarks, at least a metre across."""
    arena = rec.config.get("arena", {}) if isinstance(rec.config, dict) else {}
    pts = [rec.truth[..., :2].reshape(-1, 2).astype(float), rec.landmarks[:, :2]]
    if "size" in arena:
        half = np.asarray(arena["size"], dtype=float) / 2
        pts.append(np.array([-half, half]))
    pts = np.concatenate(pts)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        return np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = np.maximum(0.5 - (hi - lo) / 2, 0.0)
    return lo - pad, hi + pad


def _ray_entities() -> list[str]:
    """The entities of every registered stream's :class:`~teamloc.sim.streams.Rays` view."""
    return [v.entity for st in STREAMS.values() for v in st.views if isinstance(v, Rays)]


def blueprint(rec: Recording | None = None, series: Iterable[str] = ()) -> rrb.Blueprint:
    """3-D view, top view (a map: camera fitted to the floor, flat footprints instead of the
    full-height walls and pillars, no boundary walls, no labels), and one time-series panel
    per unit.

    Parameters
    ----------
    rec : Recording, optional
        Frames the top view (without: a camera 9 m above the origin).
    series : iterable of str
        The time series entities; each panel holds those of one unit (:func:`series_unit`),
        titled by ``UNIT_TITLES`` (e.g. "position error [m]") and in its order; series
        without a unit get a panel per top-level entity, after those.
    """
    eye = (
        top_view_eye(rec, aspect=1.6)
        if rec is not None
        else rrb.EyeControls3D(position=[0.0, 0.0, 9.0], look_target=[0, 0, 0], eye_up=[0, 1, 0])
    )
    panels: dict[str, list[str]] = {title: [] for title in UNIT_TITLES.values()}
    for entity in series:
        unit = series_unit(entity)
        title = UNIT_TITLES[unit] if unit else entity.strip("/").split("/")[0]
        panels.setdefault(title, []).append("+ /" + entity.strip("/"))
    plots = [
        # Errors grow from zero: the top-left corner is where a legend hides the least.
        rrb.TimeSeriesView(
            origin="/",
            contents=contents,
            name=title,
            plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop),
        )
        for title, contents in panels.items()
        if contents
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="3-D"),
            rrb.Vertical(
                rrb.Spatial3DView(
                    origin="world",
                    name="top view",
                    # a map: footprints instead of full-height walls and pillars, no boundary
                    # walls (they would hide the floor's edge), no labels (they would crowd it)
                    contents=[
                        "+ $origin/**",
                        "- /world/arena/boundary",
                        "- /world/arena/walls",
                        "- /world/arena/pillars",
                        # rays follow the graph edges: at map scale they only thicken them
                        *(f"- /{ray}" for ray in _ray_entities()),
                    ],
                    eye_controls=eye,
                    defaults=[
                        rr.Cylinders3D.from_fields(show_labels=False),
                        rr.Ellipsoids3D.from_fields(show_labels=False),
                        rr.Points3D.from_fields(show_labels=False),
                        rr.LineStrips3D.from_fields(show_labels=False),
                        rr.Arrows3D.from_fields(show_labels=False),
                    ],
                ),
                *plots,
                row_shares=[3] + [2] * len(plots),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def log_recording(
    rec: Recording,
    path: str | os.PathLike,
    extras: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
    rays_every: int = 1,
    extra_logging: Callable[[rr.RecordingStream, TimeColumns], None] | None = None,
    layout: rrb.Blueprint | None = None,
    recording_id: str | None = None,
    chunk_ticks: int = CHUNK_TICKS,
) -> Path:
    """Write ``rec`` (and optional estimate tracks) to a rerun file.

    The application id is the scenario's name (``rec.config["name"]``, else ``"teamloc"``).
    The time-varying entities are built and written ``chunk_ticks`` ticks at a time, each
    window flushed to the file before the next is built, so that the memory this needs beyond
    the recording is bounded by one window whatever the run's length.

    Parameters
    ----------
    rec : Recording
        The recording.
    path : str or os.PathLike
        The ``.rrd`` file to write (its folder is created).
    extras : dict, optional
        ``{entity: (ticks, positions)}`` point tracks (e.g. estimates).
    rays_every : int
        Draw :class:`~teamloc.sim.streams.Rays` views only at every k-th tick (graphs are
        always drawn), to keep files of long runs small.
    extra_logging : callable, optional
        ``extra_logging(stream, time_columns)`` logs further entities into the same stream.
    layout : rerun.blueprint.Blueprint, optional
        The file's default blueprint (default :func:`blueprint` of the recording and of every
        time series logged, also by ``extra_logging``).
    recording_id : str, optional
        The rerun recording id (default a fresh uuid4: each file is its own recording).
    chunk_ticks : int
        Ticks per window (default :data:`CHUNK_TICKS`). The file holds the same entities and
        values for any window; only its chunks differ.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        ``rays_every`` or ``chunk_ticks`` below 1.
    """
    if rays_every < 1:
        raise ValueError(f"rays_every: must be >= 1, got {rays_every}")
    if chunk_ticks < 1:
        raise ValueError(f"chunk_ticks: must be >= 1, got {chunk_ticks}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Written under a temporary name and renamed when complete: a killed or failed run never
    # leaves a truncated file under the final name.
    tmp = path.with_name(f".{path.name}.partial")
    try:
        _write(rec, tmp, extras, rays_every, extra_logging, layout, recording_id, chunk_ticks)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _write(rec, path, extras, rays_every, extra_logging, layout, recording_id, chunk_ticks) -> None:
    name = rec.config.get("name") if isinstance(rec.config, dict) else None
    stream = rr.RecordingStream(str(name or APP_ID), recording_id=recording_id or str(uuid.uuid4()))
    stream.save(str(path))
    series = _Series(stream)
    series.stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _static_world(stream, rec)
    _log_truth(stream, rec)
    scene = _Scene(rec, rays_every)
    # Each stream view's logger: its static entities now, its per-tick ones window by window
    # (each window sent and written to the file, flush, before the next is built), what it
    # gathered over the windows at the end.
    loggers = [
        (VIEWS[type(view)](series, scene, s, view), getattr(rec, s.name))
        for s in STREAMS.values()
        if len(getattr(rec, s.name))
        for view in s.views
    ]
    start = [0] * len(loggers)  # each stream's first row of the window
    for t0 in range(0, rec.n_ticks, chunk_ticks):
        window = _Window(scene, t0, min(rec.n_ticks, t0 + chunk_ticks))
        _log_poses(stream, window)
        for k, (logger, rows) in enumerate(loggers):
            # A binary search on the strided tick field: np.searchsorted would first copy
            # the whole field (O(rows) per window).
            end = bisect.bisect_left(rows["tick"], window.t1, start[k])
            logger.window(window, rows[start[k] : end])
            start[k] = end
        del window
        stream.flush()
    for logger, _ in loggers:
        logger.finish()
    _log_extras(stream, rec, extras or {})
    if extra_logging is not None:
        extra_logging(series, scene.time_columns)
    # Sent last, so that its plots hold every series logged (extra_logging's too).
    stream.send_blueprint(
        blueprint(rec, series.entities) if layout is None else layout,
        make_active=True,
        make_default=True,
    )
    stream.flush()
    stream.disconnect()


class _Series:
    """The recording stream, noting the entities that get time series (``rr.Scalars``) for
    the blueprint's plots; everything else is forwarded. ``extra_logging`` receives this."""

    def __init__(self, stream: rr.RecordingStream) -> None:
        self.stream = stream
        self.entities: list[str] = []

    def __getattr__(self, name: str):
        return getattr(self.stream, name)

    def _note(self, entity: str) -> None:
        if entity not in self.entities:
            self.entities.append(entity)

    def send_columns(self, entity: str, indexes, columns, **kwargs) -> None:
        """``RecordingStream.send_columns``, noting scalar series."""
        if any(_is_scalar(c) for c in columns):
            self._note(entity)
        self.stream.send_columns(entity, indexes=indexes, columns=columns, **kwargs)

    def log(self, entity: str, *entities, **kwargs) -> None:
        """``RecordingStream.log``, noting scalar series."""
        if any(isinstance(e, rr.Scalars) for e in entities):
            self._note(entity)
        self.stream.log(entity, *entities, **kwargs)

    def legend(self, entity: str, name: str) -> None:
        """A time series' legend name (static), noting the series."""
        self._note(entity)
        self.stream.log(entity, rr.SeriesLines(names=[name]), static=True)

    def scalars(self, entity: str, times: TimeColumns, values: np.ndarray, name: str) -> None:
        """One time series with its legend name."""
        self.send_columns(entity, indexes=times, columns=rr.Scalars.columns(scalars=values))
        self.legend(entity, name)


def _is_scalar(column) -> bool:
    descriptor = getattr(column, "component_descriptor", None)
    return descriptor is not None and str(descriptor()).startswith("Scalars:")


class _Scene:
    """What the views share over the whole run: the recording, ``rays_every`` and the time
    columns of every tick (for ``extra_logging``)."""

    def __init__(self, rec: Recording, rays_every: int) -> None:
        self.rec, self.rays_every = rec, rays_every

    @cached_property
    def time_columns(self) -> TimeColumns:
        return _time_columns(self.rec, np.arange(self.rec.n_ticks))


class _Window:
    """The ticks ``[t0, t1)`` the views log in one go: their time columns, and the true frames
    and points of each tick (the robots' sensor origins flattened by (tick - t0, robot), then
    the landmarks)."""

    def __init__(self, scene: _Scene, t0: int, t1: int) -> None:
        self.scene, self.rec, self.rays_every = scene, scene.rec, scene.rays_every
        self.t0, self.t1 = t0, t1
        self.time_columns = _time_columns(self.rec, np.arange(t0, t1))

    @cached_property
    def _frames(self) -> tuple[np.ndarray, np.ndarray]:
        rec = self.rec
        # frames() reads truth, meta and n_robots; per tick, so a window's are the run's rows
        rot, eyes = frames(
            SimpleNamespace(
                truth=rec.truth[self.t0 : self.t1], meta=rec.meta, n_robots=rec.n_robots
            )
        )
        points = np.concatenate([eyes.reshape(-1, 3), rec.landmarks.reshape(-1, 3)])
        return np.ascontiguousarray(rot.reshape(-1, 9)), points

    @property
    def rot(self) -> np.ndarray:
        """((t1 - t0) N, 9) flattened body-to-world rotations."""
        return self._frames[0]

    @property
    def points(self) -> np.ndarray:
        """((t1 - t0) N + L, 3) sensor origins, then landmarks."""
        return self._frames[1]

    def ends(self, s: Stream, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices into :attr:`points` of each row's observer and target (rows of the
        window's ticks)."""
        tick = rows["tick"].astype(np.int64) - self.t0
        src = tick * self.rec.n_robots + rows[s.ends[0]]
        target = rows[s.ends[1]].astype(np.int64)
        if s.target_kind == "landmark":
            return src, len(self.points) - self.rec.n_landmarks + target
        return src, tick * self.rec.n_robots + target

    def per_tick(self, stream, entity: str, ticks: np.ndarray, columns) -> None:
        """One column send of variable-length batches, one per tick of the window (rows
        sorted by tick; a tick without rows gets an empty batch)."""
        counts = np.bincount(ticks - self.t0, minlength=self.t1 - self.t0)
        stream.send_columns(entity, indexes=self.time_columns, columns=columns.partition(counts))


def sim_time_ns(times: np.ndarray) -> np.ndarray:
    """Times [s] as whole nanoseconds (int64), rounded: rerun's own conversion of float
    seconds truncates, which put 8 of 601 ticks of a 30 s run 1 ns early."""
    return np.round(np.asarray(times, dtype=float) * 1e9).astype(np.int64)


def time_columns(rec: Recording, ticks: np.ndarray) -> TimeColumns:
    """The ``tick`` and ``sim_time`` index columns of the given ticks."""
    ticks = np.asarray(ticks, dtype=np.int64)
    return [
        rr.TimeColumn("tick", sequence=ticks),
        rr.TimeColumn("sim_time", duration=sim_time_ns(rec.times[ticks]).astype("m8[ns]")),
    ]


_time_columns = time_columns


def _log_truth(stream: rr.RecordingStream, rec: Recording) -> None:
    """True paths and each robot's body shape (static); the poses go window by window
    (:func:`_log_poses`)."""
    truth = rec.truth
    finite = np.all(np.isfinite(truth), axis=2)
    lo, hi = _extent(rec)
    # Heading arrows at least 1/30 of the floor's extent: about 10 px in the top view.
    arrow = float(np.max(hi - lo)) / 30
    stream.log(
        "world/paths/truth",
        rr.LineStrips3D(
            [truth[finite[:, r], r, :3] for r in range(rec.n_robots)],
            colors=[KIND_COLORS[str(k)] for k in rec.kinds],
            labels=[str(n) for n in rec.names],
            show_labels=False,  # labels at a path's middle would crowd the robots' own
            radii=0.004,
        ),
        static=True,
    )
    for r, name in enumerate(rec.names):
        _log_body(stream, f"world/robots/{name}", str(rec.kinds[r]), str(name), arrow)


def _log_poses(stream: rr.RecordingStream, window: _Window) -> None:
    """Each robot's true pose at the window's ticks (one send per robot; ticks where the
    pose is not finite are left out). Sent per window like the streams: one send of the
    whole run left ~25 MB of rerun's allocations resident until the file was closed."""
    rec = window.rec
    truth = rec.truth[window.t0 : window.t1]
    finite = np.all(np.isfinite(truth), axis=2)
    for r, name in enumerate(rec.names):
        ok = finite[:, r]
        stream.send_columns(
            f"world/robots/{name}",
            indexes=_time_columns(rec, window.t0 + np.flatnonzero(ok)),
            columns=rr.Transform3D.columns(
                translation=truth[ok, r, :3], quaternion=wxyz_to_xyzw(truth[ok, r, 3:7])
            ),
        )


def _log_body(stream: rr.RecordingStream, path: str, kind: str, label: str, arrow: float) -> None:
    """A robot's static shapes in its body frame (module docstring), a dot of constant
    screen size at its origin (``.../marker``: visible at any zoom) and its heading arrow,
    at least ``arrow`` long."""
    color = KIND_COLORS[kind]
    stream.log(
        f"{path}/marker",
        rr.Points3D(
            [[0, 0, BODY_TOP[kind]]], radii=rr.components.Radius.ui_points(4.0), colors=[color]
        ),
        static=True,
    )
    if kind == "quadrotor":
        stream.log(
            f"{path}/body",
            rr.Ellipsoids3D(
                centers=[[0, 0, 0]],
                half_sizes=[QUAD_HULL_HALF],
                colors=[color],
                labels=[label],
                fill_mode="solid",
            ),
            static=True,
        )
        diag = QUAD_ARM * np.array([[1, -1], [-1, -1], [-1, 1], [1, 1]])  # motors m1..m4
        stream.log(
            f"{path}/arms",
            rr.Capsules3D(
                lengths=[2 * QUAD_ARM * np.sqrt(2)] * 2,
                radii=[0.003] * 2,
                translations=[[*diag[1], 0], [*diag[2], 0]],
                # each capsule's axis (z) turned onto its diagonal: m2 -> m4, m3 -> m1
                rotation_axis_angles=[
                    rr.RotationAxisAngle(axis=[-1, 1, 0], degrees=90),
                    rr.RotationAxisAngle(axis=[1, 1, 0], degrees=90),
                ],
                colors=[(30, 30, 30)],
            ),
            static=True,
        )
        stream.log(
            f"{path}/rotors",
            rr.Cylinders3D(
                centers=np.column_stack([diag, np.full(4, 0.006)]),
                radii=[QUAD_ROTOR_RADIUS] * 4,
                lengths=[0.002] * 4,
                colors=[FRONT_ROTOR_COLOR, REAR_ROTOR_COLOR, REAR_ROTOR_COLOR, FRONT_ROTOR_COLOR],
                fill_mode="solid",
            ),
            static=True,
        )
    else:
        radius, length, centre = CYLINDER_BODY[kind]
        stream.log(
            f"{path}/body",
            rr.Cylinders3D(
                centers=[[0, 0, centre]],
                radii=[radius],
                lengths=[length],
                colors=[color],
                labels=[label],
                fill_mode="solid",
            ),
            static=True,
        )
    top = BODY_TOP[kind]
    stream.log(
        f"{path}/heading",
        rr.Arrows3D(
            origins=[[0, 0, top]],
            vectors=[[max(HEADING_LENGTH[kind], arrow), 0, 0]],
            colors=[HEADING_COLOR],
            radii=rr.components.Radius.ui_points(1.5),
        ),
        static=True,
    )


class _ViewLog:
    """A stream view's logger: static entities on construction, the per-tick ones by
    :meth:`window` (the stream's rows of the window's ticks), what it gathered at
    :meth:`finish`."""

    def __init__(self, series: _Series, scene: _Scene, s: Stream, view) -> None:
        self.series, self.scene, self.s, self.view = series, scene, s, view

    def window(self, window: _Window, rows: np.ndarray) -> None:
        raise NotImplementedError

    def finish(self) -> None:
        pass


class _GraphLog(_ViewLog):
    """Edges from each row's observer to its target, per tick."""

    def __init__(self, series: _Series, scene: _Scene, s: Stream, view: Graph) -> None:
        super().__init__(series, scene, s, view)
        _style(series, view.entity, view.color, view.radius)

    def window(self, window: _Window, rows: np.ndarray) -> None:
        src, dst = window.ends(self.s, rows)
        seg = _segments(window.points, src, dst)
        window.per_tick(self.series, self.view.entity, rows["tick"], _edges(seg))


class _RaysLog(_ViewLog):
    """Arrows along the measured directions (every ``rays_every``-th tick) and, with
    ``view.error_series``, the mean absolute azimuth error per tick [deg]."""

    def __init__(self, series: _Series, scene: _Scene, s: Stream, view: Rays) -> None:
        super().__init__(series, scene, s, view)
        # Thin and see-through: unstyled, rerun's default arrows hid the graph edges they
        # follow.
        color = LANDMARK_RAY_COLOR if s.target_kind == "landmark" else RAY_COLOR
        arrows = rr.Arrows3D.from_fields(colors=[color], radii=[0.0012])
        series.log(view.entity, arrows, static=True)
        if view.error_series is not None:
            series.legend(view.error_series, f"{s.name}: mean |azimuth error|")

    def window(self, window: _Window, rows: np.ndarray) -> None:
        view = self.view
        src, dst = window.ends(self.s, rows)
        vec, az_true = _measured_rays(
            window.rot,
            window.points,
            src,
            dst,
            rows["azimuth"].astype(float),
            rows["elevation"].astype(float),
        )
        tk = rows["tick"]
        if view.error_series is not None:
            _log_mean_error(self.series, window, view.error_series, tk, rows["azimuth"] - az_true)
        keep = tk % window.rays_every == 0
        arrows = rr.Arrows3D.columns(origins=window.points[src[keep]], vectors=vec[keep])
        window.per_tick(self.series, view.entity, tk[keep], arrows)


def _log_mean_error(
    series: _Series, window: _Window, entity: str, ticks: np.ndarray, err: np.ndarray
) -> None:
    """Mean |wrapped angle error| [deg] per tick, at the window's ticks with rows."""
    deg = np.rad2deg(np.abs(wrap_angle(err)))
    n = window.t1 - window.t0
    counts = np.bincount(ticks - window.t0, minlength=n)
    mean = np.bincount(ticks - window.t0, weights=deg, minlength=n) / np.maximum(counts, 1)
    has = np.flatnonzero(counts > 0)
    if len(has):
        series.send_columns(
            entity,
            indexes=_time_columns(window.rec, window.t0 + has),
            columns=rr.Scalars.columns(scalars=mean[has]),
        )


class _DeadReckoningLog(_ViewLog):
    """Dead-reckoned paths mapped into the world through the true start poses (static, at
    the end), their current points per tick, the drift per robot (one series each, at the
    end). Each window maps its own rows (the per-row mapping needs only the true start poses
    and the true yaw, computed once), keeping float32 points and the drifts."""

    def __init__(self, series: _Series, scene: _Scene, s: Stream, view: DeadReckoning) -> None:
        super().__init__(series, scene, s, view)
        rec = scene.rec
        self.robots = np.unique(getattr(rec, s.name)["robot"])
        yaw = rec.yaw()
        # odometry_in_world / odometry_errors read odometry, truth and yaw()
        self._rec = SimpleNamespace(odometry=None, truth=rec.truth, yaw=lambda: yaw)
        self.paths: dict[int, list[np.ndarray]] = {int(r): [] for r in self.robots}
        self.drift: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {
            int(r): [] for r in self.robots
        }
        for r in self.robots:
            series.legend(f"{view.errors}/{rec.names[r]}", f"{rec.names[r]} {s.name} drift")

    def window(self, window: _Window, rows: np.ndarray) -> None:
        self._rec.odometry = rows
        odo = odometry_in_world(self._rec)
        pos_err, _ = odometry_errors(self._rec)
        # rerun stores points as float32: the same values, half the memory
        pts = np.column_stack([odo["x"], odo["y"], np.full(len(odo), 0.005)]).astype(np.float32)
        window.per_tick(
            self.series, self.view.points, odo["tick"], rr.Points3D.columns(positions=pts)
        )
        for r in self.robots:
            sel = odo["robot"] == r
            self.paths[int(r)].append(pts[sel])
            self.drift[int(r)].append((odo["tick"][sel], pos_err[sel]))

    def finish(self) -> None:
        rec, view = self.scene.rec, self.view
        self.series.log(
            view.paths,
            rr.LineStrips3D(
                [np.concatenate(self.paths[int(r)]) for r in self.robots],
                labels=[str(rec.names[r]) for r in self.robots],
                show_labels=False,
                colors=[(120, 120, 120)],
                radii=0.003,
            ),
            static=True,
        )
        self.paths.clear()
        for r in self.robots:
            ticks, err = (np.concatenate(x) for x in zip(*self.drift.pop(int(r)), strict=True))
            self.series.send_columns(
                f"{view.errors}/{rec.names[r]}",
                indexes=_time_columns(rec, ticks),
                columns=rr.Scalars.columns(scalars=err),
            )


VIEWS = {Graph: _GraphLog, Rays: _RaysLog, DeadReckoning: _DeadReckoningLog}


def _log_extras(stream, rec: Recording, extras: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    for entity, (ticks, positions) in extras.items():
        ticks = np.asarray(ticks)
        stream.send_columns(
            entity,
            indexes=_time_columns(rec, ticks),
            columns=rr.Points3D.columns(positions=positions),
        )


# --- the arena ------------------------------------------------------------------------------
def _static_world(stream: rr.RecordingStream, rec: Recording) -> None:
    """Floor and boundary (simulated recordings), walls, pillars and landmarks, static."""
    arena = rec.config.get("arena", {}) if isinstance(rec.config, dict) else {}
    h = float(arena.get("height", 0.3))
    if "size" in arena:
        _log_floor(stream, *arena["size"], h)
    walls = np.asarray(arena.get("walls", []), dtype=float).reshape(-1, 4)
    pillars = np.asarray(arena.get("pillars", []), dtype=float).reshape(-1, 3)
    # Full height for the 3-D view; 1 cm footprints for the top view, where full-height
    # walls and pillars would lean out of the floor in perspective.
    for root, height in (("world/arena", h), (FOOTPRINTS, 0.01)):
        if len(walls):
            th = float(arena.get("wall_thickness", 0.02))
            _log_walls(stream, f"{root}/walls", walls, th, height)
        if len(pillars):
            stream.log(
                f"{root}/pillars",
                rr.Cylinders3D(
                    centers=np.column_stack([pillars[:, :2], np.full(len(pillars), height / 2)]),
                    radii=pillars[:, 2],
                    lengths=np.full(len(pillars), height),
                    colors=[(115, 115, 180)],
                    fill_mode="solid",
                ),
                static=True,
            )
    if rec.n_landmarks:
        stream.log(
            "world/arena/landmarks",
            rr.Points3D(
                rec.landmarks,
                radii=0.03,
                colors=[(240, 190, 30)],
                labels=[f"L{k}" for k in range(rec.n_landmarks)],
            ),
            static=True,
        )


def _log_floor(stream: rr.RecordingStream, sx: float, sy: float, h: float) -> None:
    stream.log(
        "world/arena/floor",
        rr.Boxes3D(
            centers=[[0, 0, -0.005]],
            half_sizes=[[sx / 2, sy / 2, 0.005]],
            colors=[(140, 150, 140)],
            fill_mode="solid",
        ),
        static=True,
    )
    t = 0.05
    stream.log(
        "world/arena/boundary",
        rr.Boxes3D(
            centers=[
                [0, sy / 2 + t, h / 2],
                [0, -sy / 2 - t, h / 2],
                [sx / 2 + t, 0, h / 2],
                [-sx / 2 - t, 0, h / 2],
            ],
            half_sizes=[[sx / 2 + 2 * t, t, h / 2]] * 2 + [[t, sy / 2, h / 2]] * 2,
            colors=[(150, 150, 160)],
        ),
        static=True,
    )


def _log_walls(
    stream: rr.RecordingStream, path: str, walls: np.ndarray, th: float, h: float
) -> None:
    mid = (walls[:, :2] + walls[:, 2:]) / 2
    length = np.hypot(*(walls[:, 2:] - walls[:, :2]).T)
    ang = np.arctan2(walls[:, 3] - walls[:, 1], walls[:, 2] - walls[:, 0])
    stream.log(
        path,
        rr.Boxes3D(
            centers=np.column_stack([mid, np.full(len(walls), h / 2)]),
            half_sizes=np.column_stack(
                [length / 2, np.full(len(walls), th / 2), np.full(len(walls), h / 2)]
            ),
            quaternions=[rr.Quaternion(xyzw=[0, 0, np.sin(a / 2), np.cos(a / 2)]) for a in ang],
            colors=[(190, 140, 100)],
            fill_mode="solid",
        ),
        static=True,
    )


# --- kernels and arrow arrays -----------------------------------------------------------------
def _edges(segments: np.ndarray) -> rr.ComponentColumnList:
    """Graph edges, (E, 2, 3) end points, as two-point line strips. The Arrow array is built
    here in one go: rerun's own conversion of a strips array walks the strips in Python."""
    dtype = rr.components.LineStrip3DBatch._ARROW_DATATYPE
    inner = pa.FixedSizeListArray.from_arrays(
        pa.array(segments.astype(np.float32, copy=False).ravel()), type=dtype.value_type
    )
    offsets = pa.array(np.arange(0, 2 * len(segments) + 1, 2, dtype=np.int32))
    return rr.LineStrips3D.columns(strips=pa.ListArray.from_arrays(offsets, inner, type=dtype))


@njit(cache=True)
def _segments(points, a, b):
    """(E, 2, 3) float32 end points ``points[a]``, ``points[b]`` of each edge."""
    out = np.empty((a.shape[0], 2, 3), dtype=np.float32)
    for k in range(a.shape[0]):
        for c in range(3):
            out[k, 0, c] = points[a[k], c]
            out[k, 1, c] = points[b[k], c]
    return out


@njit(cache=True)
def _measured_rays(rot, points, a, b, az, el):
    """For rays from ``points[a]`` to ``points[b]`` measured by the frames ``rot[a]`` (flattened
    body→world matrices, indexed like the observers' points): the world vector along the
    *measured* direction (az, el) as long as the true ray (float32), and the true azimuth in
    the observer's frame."""
    n = a.shape[0]
    vec = np.empty((n, 3), dtype=np.float32)
    az_true = np.empty(n)
    for k in range(n):
        r = rot[a[k]]
        dx = points[b[k], 0] - points[a[k], 0]
        dy = points[b[k], 1] - points[a[k], 1]
        dz = points[b[k], 2] - points[a[k], 2]
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        az_true[k] = np.arctan2(
            r[1] * dx + r[4] * dy + r[7] * dz, r[0] * dx + r[3] * dy + r[6] * dz
        )
        ce = np.cos(el[k]) * length
        lx, ly, lz = ce * np.cos(az[k]), ce * np.sin(az[k]), np.sin(el[k]) * length
        vec[k, 0] = r[0] * lx + r[1] * ly + r[2] * lz
        vec[k, 1] = r[3] * lx + r[4] * ly + r[5] * lz
        vec[k, 2] = r[6] * lx + r[7] * ly + r[8] * lz
    return vec, az_true


def _style(stream: rr.RecordingStream, path: str, color, radius: float) -> None:
    """One static colour and radius for every strip an entity ever has (rerun broadcasts a
    single value to all instances)."""
    stream.log(path, rr.LineStrips3D.from_fields(colors=[color], radii=[radius]), static=True)
