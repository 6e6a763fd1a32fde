"""Write a :class:`Recording` to a rerun ``.rrd`` file (rerun-sdk 0.41, no viewer needed).

Entities (world frame, z up, metres):

* ``world/arena/...`` (static): floor, walls, pillars, landmarks — from ``rec.config["arena"]``
  when the recording is simulated; landmarks always.
* ``world/robots/<name>``: the true pose over time (``Transform3D`` columns), with a static
  body shape below it; ``world/paths/truth`` the whole true paths (static line strips).
* ``world/paths/odometry``: the dead-reckoned paths mapped into the world through the true
  start poses (static line strips) and ``world/odometry`` their current points.
* ``world/sensing/bearing_graph`` / ``range_graph``: measured edges at each tick (line
  strips).
* ``world/sensing/bearing_rays``: each bearing drawn from the observer along the *measured*
  direction (rotated to the world by the observer's true pose), as long as the true distance.
* ``world/sensing/landmark_rays``: likewise for landmark bearings.
* ``errors/...``: time series (bearing error, odometry drift per robot).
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
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from numba import njit

from teamloc.geometry import wrap_angle, wxyz_to_xyzw
from teamloc.sim.analysis import frames, odometry_errors, odometry_in_world
from teamloc.sim.recording import Recording

APP_ID = "teamloc"
KIND_COLORS = {"epuck": (230, 120, 40), "quadrotor": (40, 120, 230)}
GRAPH_COLORS = {"bearing": (60, 160, 60), "range": (150, 110, 200)}
BODY_HALF = {"epuck": (0.035, 0.035, 0.025), "quadrotor": (0.046, 0.046, 0.012)}
BODY_CENTER = {"epuck": (0.0, 0.0, 0.0075), "quadrotor": (0.0, 0.0, 0.0)}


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


def _static_world(stream: rr.RecordingStream, rec: Recording) -> None:
    arena = rec.config.get("arena", {}) if isinstance(rec.config, dict) else {}
    h = float(arena.get("height", 0.3))
    if "size" in arena:
        sx, sy = arena["size"]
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
    walls = np.asarray(arena.get("walls", []), dtype=float).reshape(-1, 4)
    if len(walls):
        th = float(arena.get("wall_thickness", 0.02))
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


def _send_per_tick(stream, path, ticks_of_rows, n_ticks, time_cols, make) -> None:
    """One column send of variable-length per-tick batches (rows sorted by tick)."""
    counts = np.bincount(ticks_of_rows, minlength=n_ticks)
    stream.send_columns(path, indexes=time_cols, columns=make().partition(counts))


def log_recording(
    rec: Recording,
    path: str | os.PathLike,
    extras: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
    rays_every: int = 1,
    extra_logging: Callable[[rr.RecordingStream, list[rr.TimeColumn]], None] | None = None,
    layout: rrb.Blueprint | None = None,
) -> Path:
    """Write ``rec`` (and optional estimate tracks) to ``path``; returns the path.

    ``rays_every``: draw bearing and landmark rays only at every k-th tick (the graphs are
    always drawn), to keep files of long runs small. ``layout``: the default blueprint (default
    :func:`blueprint`).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stream = rr.RecordingStream(APP_ID, recording_id=f"{APP_ID}-{rec.config.get('name', 'run')}")
    stream.save(str(path), default_blueprint=blueprint() if layout is None else layout)
    stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _static_world(stream, rec)

    t_all = np.arange(rec.n_ticks)
    times = [rr.TimeColumn("tick", sequence=t_all), rr.TimeColumn("sim_time", duration=rec.times)]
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
        cols = [
            rr.TimeColumn("tick", sequence=t_all[ok]),
            rr.TimeColumn("sim_time", duration=rec.times[ok]),
        ]
        stream.send_columns(
            f"world/robots/{name}",
            indexes=cols,
            columns=rr.Transform3D.columns(
                translation=truth[ok, r, :3], quaternion=wxyz_to_xyzw(truth[ok, r, 3:7])
            ),
        )

    if len(rec.odometry):
        odo = odometry_in_world(rec)
        pos_err, _ = odometry_errors(rec)
        pts = np.column_stack([odo["x"], odo["y"], np.full(len(odo), 0.005)])
        robots = np.unique(odo["robot"])
        stream.log(
            "world/paths/odometry",
            rr.LineStrips3D(
                [pts[odo["robot"] == r] for r in robots],
                labels=[str(rec.names[r]) for r in robots],
                colors=[(120, 120, 120)],
                radii=0.003,
            ),
            static=True,
        )
        # Rows are sorted by tick: each tick's dead-reckoned points in one partition.
        _send_per_tick(
            stream,
            "world/odometry",
            odo["tick"],
            rec.n_ticks,
            times,
            lambda: rr.Points3D.columns(positions=pts),
        )
        for r in robots:
            sel = odo["robot"] == r
            cols = [
                rr.TimeColumn("tick", sequence=odo["tick"][sel]),
                rr.TimeColumn("sim_time", duration=rec.times[odo["tick"][sel]]),
            ]
            stream.send_columns(
                f"errors/odometry_drift_m/{rec.names[r]}",
                indexes=cols,
                columns=rr.Scalars.columns(scalars=pos_err[sel]),
            )

    rot_all, eyes = frames(rec)
    # Rows index flattened (tick, robot) frames; landmarks follow the eyes in ``points``.
    rot = np.ascontiguousarray(rot_all.reshape(-1, 9))
    points = np.concatenate([eyes.reshape(-1, 3), rec.landmarks.reshape(-1, 3)])

    def flat(tick: np.ndarray, robot: np.ndarray) -> np.ndarray:
        return tick.astype(np.int64) * rec.n_robots + robot

    if len(rec.bearings):
        b = rec.bearings
        tk = b["tick"]
        src, dst = flat(tk, b["observer"]), flat(tk, b["target"])
        seg = _segments(points, src, dst)
        _send_per_tick(
            stream, "world/sensing/bearing_graph", tk, rec.n_ticks, times, lambda: _edges(seg)
        )
        _style(stream, "world/sensing/bearing_graph", GRAPH_COLORS["bearing"], 0.002)
        vec, az_true = _measured_rays(
            rot, points, src, dst, b["azimuth"].astype(float), b["elevation"].astype(float)
        )
        err = np.rad2deg(np.abs(wrap_angle(b["azimuth"] - az_true)))
        counts = np.bincount(tk, minlength=rec.n_ticks)
        mean_err = np.bincount(tk, weights=err, minlength=rec.n_ticks) / np.maximum(counts, 1)
        has = counts > 0
        stream.send_columns(
            "errors/bearing_abs_error_deg",
            indexes=[
                rr.TimeColumn("tick", sequence=t_all[has]),
                rr.TimeColumn("sim_time", duration=rec.times[has]),
            ],
            columns=rr.Scalars.columns(scalars=mean_err[has]),
        )
        keep = slice(None) if rays_every == 1 else tk % rays_every == 0
        _send_per_tick(
            stream,
            "world/sensing/bearing_rays",
            tk[keep],
            rec.n_ticks,
            times,
            lambda: rr.Arrows3D.columns(origins=seg[keep, 0], vectors=vec[keep]),
        )
    if len(rec.ranges):
        g = rec.ranges
        tk = g["tick"]
        seg = _segments(points, flat(tk, g["i"]), flat(tk, g["j"]))
        _send_per_tick(
            stream, "world/sensing/range_graph", tk, rec.n_ticks, times, lambda: _edges(seg)
        )
        _style(stream, "world/sensing/range_graph", GRAPH_COLORS["range"], 0.002)
    if len(rec.landmark_bearings):
        lb = rec.landmark_bearings[rec.landmark_bearings["tick"] % rays_every == 0]
        tk = lb["tick"]
        src = flat(tk, lb["observer"])
        dst = len(points) - rec.n_landmarks + lb["landmark"].astype(np.int64)
        vec, _ = _measured_rays(
            rot, points, src, dst, lb["azimuth"].astype(float), lb["elevation"].astype(float)
        )
        _send_per_tick(
            stream,
            "world/sensing/landmark_rays",
            tk,
            rec.n_ticks,
            times,
            lambda: rr.Arrows3D.columns(origins=points[src], vectors=vec),
        )

    for entity, (ticks, positions) in (extras or {}).items():
        ticks = np.asarray(ticks)
        cols = [
            rr.TimeColumn("tick", sequence=ticks),
            rr.TimeColumn("sim_time", duration=rec.times[ticks]),
        ]
        stream.send_columns(entity, indexes=cols, columns=rr.Points3D.columns(positions=positions))
    if extra_logging is not None:
        extra_logging(stream, times)
    stream.flush()
    stream.disconnect()
    return path
