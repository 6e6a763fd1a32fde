"""Write a :class:`Recording` to a rerun ``.rrd`` file (rerun-sdk 0.41, no viewer needed).

Entities (world frame, z up, metres):

* ``world/arena/...`` (static): floor, walls, pillars, landmarks — from ``rec.config["arena"]``
  when the recording is simulated; landmarks always.
* ``world/robots/<name>``: the true pose over time (``Transform3D`` columns), with a static
  body shape below it; ``world/paths/truth`` the whole true paths (static line strips).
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

Everything time-varying goes through ``send_columns`` (one call per entity): per-call
``rr.log`` would cost ~100x more for long runs. Timelines: ``tick`` (sequence) and
``sim_time`` (duration, seconds).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import cached_property
from pathlib import Path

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

APP_ID = "teamloc"
# Per robot kind: colour, and the box drawn for its body (half sizes and centre, body frame).
# "ground" (real data) is a generic box, not to the scale of any platform.
KIND_COLORS = {"epuck": (230, 120, 40), "quadrotor": (40, 120, 230), "ground": (200, 90, 90)}
BODY_HALF = {
    "epuck": (0.035, 0.035, 0.025),
    "quadrotor": (0.046, 0.046, 0.012),
    "ground": (0.1, 0.1, 0.05),
}
BODY_CENTER = {"epuck": (0.0, 0.0, 0.0075), "quadrotor": (0.0, 0.0, 0.0), "ground": (0, 0, 0.05)}
TimeColumns = list[rr.TimeColumn]


def blueprint() -> rrb.Blueprint:
    """3-D view, top view, and the error time series."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="3-D"),
            rrb.Vertical(
                rrb.Spatial3DView(
                    origin="world",
                    name="top view",
                    eye_controls=rrb.EyeControls3D(
                        position=[0.0, 0.0, 9.0], look_target=[0.0, 0.0, 0.0], eye_up=[0, 1, 0]
                    ),
                ),
                rrb.TimeSeriesView(origin="errors", name="errors"),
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
) -> Path:
    """Write ``rec`` (and optional estimate tracks) to a rerun file.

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
        The file's default blueprint (default :func:`blueprint`).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        ``rays_every`` below 1.
    """
    if rays_every < 1:
        raise ValueError(f"rays_every: must be >= 1, got {rays_every}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Written under a temporary name and renamed when complete: a killed or failed run never
    # leaves a truncated file under the final name.
    tmp = path.with_name(f".{path.name}.partial")
    try:
        _write(rec, tmp, extras, rays_every, extra_logging, layout)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _write(rec, path, extras, rays_every, extra_logging, layout) -> None:
    stream = rr.RecordingStream(APP_ID, recording_id=f"{APP_ID}-{rec.config.get('name', 'run')}")
    stream.save(str(path), default_blueprint=blueprint() if layout is None else layout)
    stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _static_world(stream, rec)
    scene = _Scene(rec, rays_every)
    _log_truth(stream, rec, scene.time_columns)
    for s in STREAMS.values():
        rows = getattr(rec, s.name)
        for view in s.views if len(rows) else ():
            VIEWS[type(view)](stream, scene, s, rows, view)
    _log_extras(stream, rec, extras or {})
    if extra_logging is not None:
        extra_logging(stream, scene.time_columns)
    stream.flush()
    stream.disconnect()


class _Scene:
    """What the views share: time columns, and the true frames and points of every tick
    (robots' sensor origins flattened by (tick, robot), then the landmarks)."""

    def __init__(self, rec: Recording, rays_every: int) -> None:
        self.rec, self.rays_every = rec, rays_every
        self.time_columns = _time_columns(rec, np.arange(rec.n_ticks))

    @cached_property
    def _frames(self) -> tuple[np.ndarray, np.ndarray]:
        rot, eyes = frames(self.rec)
        points = np.concatenate([eyes.reshape(-1, 3), self.rec.landmarks.reshape(-1, 3)])
        return np.ascontiguousarray(rot.reshape(-1, 9)), points

    @property
    def rot(self) -> np.ndarray:
        """(T N, 9) flattened body-to-world rotations."""
        return self._frames[0]

    @property
    def points(self) -> np.ndarray:
        """(T N + L, 3) sensor origins, then landmarks."""
        return self._frames[1]

    def ends(self, s: Stream, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices into :attr:`points` of each row's observer and target."""
        tick = rows["tick"].astype(np.int64)
        src = tick * self.rec.n_robots + rows[s.ends[0]]
        target = rows[s.ends[1]].astype(np.int64)
        if s.target_kind == "landmark":
            return src, len(self.points) - self.rec.n_landmarks + target
        return src, tick * self.rec.n_robots + target

    def per_tick(self, stream, entity: str, ticks: np.ndarray, columns) -> None:
        """One column send of variable-length per-tick batches (rows sorted by tick)."""
        counts = np.bincount(ticks, minlength=self.rec.n_ticks)
        stream.send_columns(entity, indexes=self.time_columns, columns=columns.partition(counts))


def _time_columns(rec: Recording, ticks: np.ndarray) -> TimeColumns:
    return [
        rr.TimeColumn("tick", sequence=ticks),
        rr.TimeColumn("sim_time", duration=rec.times[ticks]),
    ]


def _log_truth(stream: rr.RecordingStream, rec: Recording, times: TimeColumns) -> None:
    """True paths (static), each robot's body shape (static) and pose over time."""
    truth = rec.truth
    finite = np.all(np.isfinite(truth), axis=2)
    stream.log(
        "world/paths/truth",
        rr.LineStrips3D(
            [truth[finite[:, r], r, :3] for r in range(rec.n_robots)],
            colors=[KIND_COLORS[str(k)] for k in rec.kinds],
            labels=[str(n) for n in rec.names],
            radii=0.004,
        ),
        static=True,
    )
    for r, name in enumerate(rec.names):
        kind = str(rec.kinds[r])
        ok = finite[:, r]
        stream.log(
            f"world/robots/{name}/body",
            rr.Boxes3D(
                centers=[BODY_CENTER[kind]],
                half_sizes=[BODY_HALF[kind]],
                colors=[KIND_COLORS[kind]],
                labels=[str(name)],
                fill_mode="solid",
            ),
            static=True,
        )
        stream.send_columns(
            f"world/robots/{name}",
            indexes=_time_columns(rec, np.flatnonzero(ok)),
            columns=rr.Transform3D.columns(
                translation=truth[ok, r, :3], quaternion=wxyz_to_xyzw(truth[ok, r, 3:7])
            ),
        )


def _log_graph(stream, scene: _Scene, s: Stream, rows: np.ndarray, view: Graph) -> None:
    """Edges from each row's observer to its target, per tick."""
    src, dst = scene.ends(s, rows)
    seg = _segments(scene.points, src, dst)
    scene.per_tick(stream, view.entity, rows["tick"], _edges(seg))
    _style(stream, view.entity, view.color, view.radius)


def _log_rays(stream, scene: _Scene, s: Stream, rows: np.ndarray, view: Rays) -> None:
    """Arrows along the measured directions (every ``rays_every``-th tick) and, with
    ``view.error_series``, the mean absolute azimuth error per tick [deg]."""
    src, dst = scene.ends(s, rows)
    vec, az_true = _measured_rays(
        scene.rot,
        scene.points,
        src,
        dst,
        rows["azimuth"].astype(float),
        rows["elevation"].astype(float),
    )
    tk = rows["tick"]
    if view.error_series is not None:
        _log_mean_error(stream, scene.rec, view.error_series, tk, rows["azimuth"] - az_true)
    keep = tk % scene.rays_every == 0
    arrows = rr.Arrows3D.columns(origins=scene.points[src[keep]], vectors=vec[keep])
    scene.per_tick(stream, view.entity, tk[keep], arrows)


def _log_mean_error(stream, rec: Recording, entity: str, ticks: np.ndarray, err: np.ndarray):
    """Mean |wrapped angle error| [deg] per tick, at the ticks with rows."""
    deg = np.rad2deg(np.abs(wrap_angle(err)))
    counts = np.bincount(ticks, minlength=rec.n_ticks)
    mean = np.bincount(ticks, weights=deg, minlength=rec.n_ticks) / np.maximum(counts, 1)
    has = np.flatnonzero(counts > 0)
    stream.send_columns(
        entity, indexes=_time_columns(rec, has), columns=rr.Scalars.columns(scalars=mean[has])
    )


def _log_dead_reckoning(
    stream, scene: _Scene, s: Stream, rows: np.ndarray, view: DeadReckoning
) -> None:
    """Dead-reckoned paths in the world (static), current points per tick, drift per robot."""
    rec = scene.rec
    odo = odometry_in_world(rec)
    pos_err, _ = odometry_errors(rec)
    pts = np.column_stack([odo["x"], odo["y"], np.full(len(odo), 0.005)])
    robots = np.unique(odo["robot"])
    stream.log(
        view.paths,
        rr.LineStrips3D(
            [pts[odo["robot"] == r] for r in robots],
            labels=[str(rec.names[r]) for r in robots],
            colors=[(120, 120, 120)],
            radii=0.003,
        ),
        static=True,
    )
    scene.per_tick(stream, view.points, odo["tick"], rr.Points3D.columns(positions=pts))
    for r in robots:
        sel = odo["robot"] == r
        stream.send_columns(
            f"{view.errors}/{rec.names[r]}",
            indexes=_time_columns(rec, odo["tick"][sel]),
            columns=rr.Scalars.columns(scalars=pos_err[sel]),
        )


VIEWS = {Graph: _log_graph, Rays: _log_rays, DeadReckoning: _log_dead_reckoning}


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
    if len(walls):
        _log_walls(stream, walls, float(arena.get("wall_thickness", 0.02)), h)
    pillars = np.asarray(arena.get("pillars", []), dtype=float).reshape(-1, 3)
    if len(pillars):
        stream.log(
            "world/arena/pillars",
            rr.Cylinders3D(
                centers=np.column_stack([pillars[:, :2], np.full(len(pillars), h / 2)]),
                radii=pillars[:, 2],
                lengths=np.full(len(pillars), h),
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


def _log_walls(stream: rr.RecordingStream, walls: np.ndarray, th: float, h: float) -> None:
    mid = (walls[:, :2] + walls[:, 2:]) / 2
    length = np.hypot(*(walls[:, 2:] - walls[:, :2]).T)
    ang = np.arctan2(walls[:, 3] - walls[:, 1], walls[:, 2] - walls[:, 0])
    stream.log(
        "world/arena/walls",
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
