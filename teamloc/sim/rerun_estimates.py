"""Team localization estimates in a rerun log, beside the recording's truth and measurements.

:func:`log_localization` writes one ``.rrd``: everything :func:`~teamloc.sim.rerun_log.
log_recording` draws (arena, true poses and paths, measurements), plus

* ``world/estimate/<name>``: each robot's estimated pose over time (``Transform3D`` columns,
  only while it is localized), with a static marker, and ``world/estimate/paths`` the whole
  estimated paths (static line strips);
* ``world/estimate/covariance``: the 2-sigma ellipse of every localized robot's horizontal
  position at every tick (flat ``Ellipsoids3D``);
* ``world/dead_reckoning/paths`` and ``world/dead_reckoning/points``: the dead-reckoning
  baseline from the same placements;
* ``errors_m/<estimate|dead_reckoning>/<name>`` (metres) and ``errors_deg/<...>/<name>``
  (degrees): error time series, named per robot and quantity (e.g. "epuck0 estimate
  heading error"), in the default blueprint's "position error [m]" and "angle error [deg]"
  panels beside the recording's own series (odometry drift, bearing error).

Estimates in a team frame (runs without landmarks) are drawn mapped into the world through the
reference robot's true first pose (the team frame's definition), so that they overlay the
truth; the errors are computed in the same way.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from teamloc.geometry import quat_from_yaw, wrap_angle, wxyz_to_xyzw, yaw_of
from teamloc.sim.recording import Recording
from teamloc.sim.rerun_log import log_recording, time_columns

__all__ = ["Estimates", "log_localization"]

ESTIMATE_COLOR = (250, 200, 40)
BASELINE_COLOR = (150, 150, 150)
ELLIPSE_COLOR = (250, 200, 40, 90)


@dataclass(frozen=True)
class Estimates:
    """One method's estimates over a recording's ticks, in the world frame.

    Attributes
    ----------
    positions : (T, N, 3) ndarray
    yaw : (T, N) ndarray
    covariance : (T, N, 4, 4) ndarray or None
    localized : (T, N) bool ndarray
    """

    positions: np.ndarray
    yaw: np.ndarray
    covariance: np.ndarray | None
    localized: np.ndarray


def _cols(rec: Recording, ticks: np.ndarray) -> list[rr.TimeColumn]:
    return time_columns(rec, ticks)


def _ellipses(pos: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres, half sizes and x-y-z-w quaternions of 2-sigma horizontal ellipses."""
    c2 = cov[:, :2, :2]
    vals, vecs = np.linalg.eigh(0.5 * (c2 + np.swapaxes(c2, 1, 2)))
    vals = np.maximum(vals, 0.0)
    half = np.column_stack(
        [2 * np.sqrt(vals[:, 1]), 2 * np.sqrt(vals[:, 0]), np.full(len(pos), 1e-3)]
    )
    angle = np.arctan2(vecs[:, 1, 1], vecs[:, 0, 1])  # direction of the larger axis
    return pos, half, wxyz_to_xyzw(quat_from_yaw(angle))


def _log_estimate(stream, rec: Recording, est: Estimates, prefix: str, color, ellipses: bool):
    names = [str(n) for n in rec.names]
    paths = []
    for r, name in enumerate(names):
        ok = est.localized[:, r] & np.all(np.isfinite(est.positions[:, r]), axis=1)
        if not ok.any():
            paths.append(np.zeros((0, 3)))
            continue
        ticks = np.flatnonzero(ok)
        paths.append(est.positions[ok, r])
        if prefix == "world/estimate":
            stream.send_columns(
                f"{prefix}/{name}",
                indexes=_cols(rec, ticks),
                columns=rr.Transform3D.columns(
                    translation=est.positions[ok, r],
                    quaternion=wxyz_to_xyzw(quat_from_yaw(est.yaw[ok, r])),
                ),
            )
            stream.log(
                f"{prefix}/{name}/marker",
                rr.Arrows3D(origins=[[0, 0, 0.03]], vectors=[[0.08, 0, 0]], colors=[color]),
                static=True,
            )
    stream.log(
        f"{prefix}/paths",
        rr.LineStrips3D(paths, colors=[color], labels=names, radii=0.003, show_labels=False),
        static=True,
    )
    flat_ok = est.localized & np.all(np.isfinite(est.positions), axis=2)
    tk, rb = np.nonzero(flat_ok)
    if prefix != "world/estimate":
        counts = np.bincount(tk, minlength=rec.n_ticks)
        stream.send_columns(
            f"{prefix}/points",
            indexes=_cols(rec, np.arange(rec.n_ticks)),
            columns=rr.Points3D.columns(positions=est.positions[tk, rb]).partition(counts),
        )
    if ellipses and est.covariance is not None and len(tk):
        centres, half, quat = _ellipses(est.positions[tk, rb], est.covariance[tk, rb])
        counts = np.bincount(tk, minlength=rec.n_ticks)
        stream.send_columns(
            f"{prefix}/covariance",
            indexes=_cols(rec, np.arange(rec.n_ticks)),
            columns=rr.Ellipsoids3D.columns(
                centers=centres, half_sizes=half, quaternions=quat
            ).partition(counts),
        )
        stream.log(
            f"{prefix}/covariance", rr.Ellipsoids3D.from_fields(colors=[ELLIPSE_COLOR]), static=True
        )


def _log_errors(series, rec: Recording, est: Estimates, label: str) -> None:
    """Position and heading error series per robot (``series``: the logger's stream, whose
    ``scalars`` names each series)."""
    true_pos, true_yaw = rec.truth[..., :3].astype(float), yaw_of(rec.truth[..., 3:7].astype(float))
    air = rec.kinds == "quadrotor"
    diff = est.positions - true_pos
    pos_err = np.where(air, np.linalg.norm(diff, axis=-1), np.linalg.norm(diff[..., :2], axis=-1))
    head_err = np.rad2deg(np.abs(wrap_angle(est.yaw - true_yaw)))
    for r, name in enumerate(rec.names):
        ok = est.localized[:, r] & np.isfinite(pos_err[:, r]) & np.isfinite(head_err[:, r])
        if not ok.any():
            continue
        ticks = np.flatnonzero(ok)
        quantity = label.replace("_", " ")
        for root, values, what in (
            ("errors_m", pos_err, "position error"),
            ("errors_deg", head_err, "heading error"),
        ):
            series.scalars(
                f"{root}/{label}/{name}",
                _cols(rec, ticks),
                values[ok, r],
                f"{name} {quantity} {what}",
            )


def log_localization(
    rec: Recording,
    estimate: Estimates,
    path: str | os.PathLike,
    baseline: Estimates | None = None,
    rays_every: int = 1,
) -> Path:
    """Write the recording, the estimates and (optionally) the dead-reckoning baseline to one
    ``.rrd`` file; returns its path."""

    def extra(stream: rr.RecordingStream, _times) -> None:
        _log_estimate(stream, rec, estimate, "world/estimate", ESTIMATE_COLOR, ellipses=True)
        _log_errors(stream, rec, estimate, "estimate")
        if baseline is not None:
            _log_estimate(
                stream, rec, baseline, "world/dead_reckoning", BASELINE_COLOR, ellipses=False
            )
            _log_errors(stream, rec, baseline, "dead_reckoning")

    return log_recording(rec, path, rays_every=rays_every, extra_logging=extra)
