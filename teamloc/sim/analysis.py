"""Ground-truth comparisons of a :class:`Recording`: true bearings, odometry in the world frame,
and the summary figures ``teamloc demo`` / ``teamloc info`` print.

Sensor origins: simulated recordings carry each robot's eye offset (body frame) in
``meta["eye_offsets"]``; recordings without it (real data) use the body origin.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from teamloc.geometry import bearing_in_frame, quat_to_matrix, wrap_angle
from teamloc.sim.recording import Recording


def eye_offsets(rec: Recording) -> np.ndarray:
    """(N, 3) sensor origin of each robot in its body frame."""
    off = rec.meta.get("eye_offsets")
    return np.zeros((rec.n_robots, 3)) if off is None else np.asarray(off, dtype=float)


def frames(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """(T, N, 3, 3) true body→world rotations and (T, N, 3) sensor-origin positions."""
    rot = quat_to_matrix(rec.truth[..., 3:7])
    return rot, rec.truth[..., :3] + np.einsum("tnij,nj->tni", rot, eye_offsets(rec))


def eye_positions(rec: Recording) -> np.ndarray:
    """(T, N, 3) true world positions of the robots' sensor origins."""
    return frames(rec)[1]


def true_bearings(
    rec: Recording,
    rows: np.ndarray | None = None,
    frames_: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free azimuth and elevation for bearing rows (default: ``rec.bearings``);
    ``frames_`` may pass :func:`frames` computed once."""
    rows = rec.bearings if rows is None else rows
    rot, eyes = frames(rec) if frames_ is None else frames_
    t, i, j = rows["tick"], rows["observer"], rows["target"]
    return bearing_in_frame(rot[t, i], eyes[t, j] - eyes[t, i])


def true_landmark_bearings(
    rec: Recording,
    rows: np.ndarray | None = None,
    frames_: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free azimuth and elevation for landmark-bearing rows."""
    rows = rec.landmark_bearings if rows is None else rows
    rot, eyes = frames(rec) if frames_ is None else frames_
    t, i, lm = rows["tick"], rows["observer"], rows["landmark"]
    return bearing_in_frame(rot[t, i], rec.landmarks[lm] - eyes[t, i])


def true_ranges(rec: Recording, rows: np.ndarray | None = None) -> np.ndarray:
    """Noise-free eye-to-eye distances for range rows."""
    rows = rec.ranges if rows is None else rows
    eyes = eye_positions(rec)
    return np.linalg.norm(eyes[rows["tick"], rows["j"]] - eyes[rows["tick"], rows["i"]], axis=1)


def odometry_in_world(rec: Recording) -> np.ndarray:
    """Dead-reckoned ground-robot poses mapped into the world through each robot's true start
    pose: a copy of ``rec.odometry`` whose x, y, theta are world-frame."""
    odo = rec.odometry.copy()
    if len(odo) == 0:
        return odo
    r = odo["robot"]
    yaw0 = rec.yaw()[0, r]
    x0, y0 = rec.truth[0, r, 0], rec.truth[0, r, 1]
    c, s = np.cos(yaw0), np.sin(yaw0)
    odo["x"] = x0 + c * rec.odometry["x"] - s * rec.odometry["y"]
    odo["y"] = y0 + s * rec.odometry["x"] + c * rec.odometry["y"]
    odo["theta"] = wrap_angle(yaw0 + rec.odometry["theta"])
    return odo


def odometry_errors(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Per odometry row: position error [m] and heading error [rad] against truth."""
    odo = odometry_in_world(rec)
    t, r = odo["tick"], odo["robot"]
    pos = np.hypot(odo["x"] - rec.truth[t, r, 0], odo["y"] - rec.truth[t, r, 1])
    head = wrap_angle(odo["theta"] - rec.yaw()[t, r])
    return pos, head


def summary_metrics(rec: Recording) -> dict[str, Any]:
    """Counts plus error figures against ground truth (NaN truth, e.g. real data with Vicon
    gaps, is left out)."""
    out = rec.summary()
    if len(rec.bearings):
        az, _ = true_bearings(rec)
        err = np.abs(wrap_angle(rec.bearings["azimuth"] - az))
        out["bearing_abs_error_deg"] = _stats(np.rad2deg(err))
    if len(rec.landmark_bearings):
        az, _ = true_landmark_bearings(rec)
        err = np.abs(wrap_angle(rec.landmark_bearings["azimuth"] - az))
        out["landmark_bearing_abs_error_deg"] = _stats(np.rad2deg(err))
    if len(rec.ranges):
        out["range_error_m"] = _stats(rec.ranges["range"] - true_ranges(rec), signed=True)
    if len(rec.odometry):
        pos, head = odometry_errors(rec)
        last = rec.odometry["tick"] == rec.odometry["tick"].max()
        out["odometry_final_drift_m"] = _stats(pos[last])
        out["odometry_final_heading_error_deg"] = _stats(np.rad2deg(np.abs(head[last])))
    return out


def _stats(x: np.ndarray, signed: bool = False) -> dict[str, float]:
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return {"n": 0}
    s = {"n": int(len(x)), "mean": float(np.mean(x)), "median": float(np.median(x))}
    if signed:
        s["std"] = float(np.std(x))
    else:
        s["p90"] = float(np.percentile(x, 90))
        s["max"] = float(np.max(x))
    return s
