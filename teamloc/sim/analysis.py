"""Ground-truth comparisons of a :class:`Recording`: true bearings and ranges, odometry in the
world frame, and the summary figures ``teamloc demo`` / ``teamloc info`` print.

The noise-free counterparts live with their streams' declarations (one module per sensor under
:mod:`teamloc.sim.sensors`) and are gathered here; the sensor frames come from
:mod:`teamloc.sim.frames`. Sensor origins: simulated recordings carry each robot's eye offset
(body frame) in ``meta["eye_offsets"]``; recordings without it (real data) use the body origin.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from teamloc.sim.frames import eye_offsets, eye_positions, frames
from teamloc.sim.recording import Recording
from teamloc.sim.registry import STREAMS
from teamloc.sim.sensors.bearing import true_bearings
from teamloc.sim.sensors.landmark_bearing import true_landmark_bearings
from teamloc.sim.sensors.landmark_range import true_landmark_ranges
from teamloc.sim.sensors.odometry import odometry_errors, odometry_in_world
from teamloc.sim.sensors.range import true_ranges

__all__ = [
    "eye_offsets",
    "eye_positions",
    "frames",
    "odometry_errors",
    "odometry_in_world",
    "summary_metrics",
    "true_bearings",
    "true_landmark_bearings",
    "true_landmark_ranges",
    "true_ranges",
]


def summary_metrics(rec: Recording) -> dict[str, Any]:
    """Counts (:meth:`Recording.summary`) plus every stream's error figures against truth.

    Each :class:`~teamloc.sim.streams.Metric` of a stream with rows adds one entry: ``n``,
    ``mean``, ``median`` and ``std`` (signed errors) or ``p90`` and ``max`` (absolute ones).
    NaN errors (truth missing, e.g. real data with Vicon gaps) are left out.

    Parameters
    ----------
    rec : Recording
        The recording.

    Returns
    -------
    dict
        JSON-serialisable summary.

    Examples
    --------
    >>> from teamloc.sim.world import simulate
    >>> team = [{"kind": "epuck", "count": 2, "poses": [[0, 0], [0.5, 0]]}]
    >>> s = summary_metrics(simulate({"duration": 0.2, "robots": team}))
    >>> s["robots"], s["bearing_abs_error_deg"]["n"]
    ({'epuck': 2}, 10)
    """
    out = rec.summary()
    for stream in STREAMS.values():
        if len(getattr(rec, stream.name)) == 0:
            continue
        for metric in stream.metrics:
            out[metric.key] = stats(metric.errors(rec), signed=metric.signed)
    return out


def stats(x: np.ndarray, signed: bool = False) -> dict[str, float]:
    """Summary statistics of the finite values of ``x``.

    Parameters
    ----------
    x : numpy.ndarray
        Errors.
    signed : bool
        Report ``std`` (signed errors) instead of ``p90`` and ``max``.

    Returns
    -------
    dict
        ``{"n": 0}`` without finite values, else ``n``, ``mean``, ``median`` and the rest.
    """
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
