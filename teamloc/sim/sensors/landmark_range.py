"""Landmark range: ``[sensors.landmark_range]`` -> the ``landmark_ranges`` stream.

Each robot measures its distance to every landmark within ``max_range``: the distance from its
sensor origin to the landmark point plus ``bias`` and Gaussian noise of ``noise_std``, after
``dropout``, clipped at 0. By default (``line_of_sight = true``) it is occlusion aware, like the
landmark bearings: a beacon hidden behind a pillar, a wall or another robot gives no reading.

Off by default (``enabled = false``), so that scenarios written before it existed simulate
exactly as they did; it draws from its own generator (seed stream ``landmark_range``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from teamloc.sim.config import boolean, nonnegative, number, positive, probability, setting
from teamloc.sim.frames import by_chunks, eye_positions
from teamloc.sim.sensors.base import ALL_PAIRS, LANDMARKS, DistanceSensor
from teamloc.sim.streams import Graph, Metric, Stream


def true_landmark_ranges(rec: Any, rows: np.ndarray | None = None) -> np.ndarray:
    """Noise-free eye-to-landmark distances [m] of landmark-range rows.

    Parameters
    ----------
    rec : Recording
        The recording.
    rows : numpy.ndarray, optional
        Landmark-range rows (default: ``rec.landmark_ranges``).

    Returns
    -------
    numpy.ndarray
        (M,) distances at the rows' tick.
    """
    rows = rec.landmark_ranges if rows is None else rows
    return _landmark_distances(rec, eye_positions(rec), rows)


def _landmark_distances(rec: Any, eyes: np.ndarray, rows: np.ndarray) -> np.ndarray:
    at = eyes[rows["tick"], rows["observer"]]
    return np.linalg.norm(rec.landmarks[rows["landmark"]] - at, axis=1)


def landmark_range_errors(rec: Any) -> np.ndarray:
    """(M,) signed landmark-range error [m] of every row against truth."""
    eyes = eye_positions(rec)
    return by_chunks(
        rec.landmark_ranges, lambda rows: rows["range"] - _landmark_distances(rec, eyes, rows)
    )


LANDMARK_RANGES = Stream(
    name="landmark_ranges",
    fields=(
        ("tick", np.int32),
        ("observer", np.int16),
        ("landmark", np.int16),
        ("time", np.float64),
        ("range", np.float64),
    ),
    index={"tick": "tick", "observer": "robot", "landmark": "landmark"},
    meaning="ranges to landmarks",
    ends=("observer", "landmark"),
    views=(Graph("world/sensing/landmark_range_graph", (200, 150, 60)),),
    metrics=(
        Metric("landmark_range_error_m", "landmark range error", "m", landmark_range_errors, True),
    ),
)


@dataclass(frozen=True)
class LandmarkRangeSettings:
    """``[sensors.landmark_range]``: reach [m], noise std and bias [m], dropout, line of
    sight; off by default."""

    enabled: bool = setting(False, boolean)
    max_range: float = setting(10.0, positive)
    noise_std: float = setting(0.02, nonnegative)
    bias: float = setting(0.0, number)
    dropout: float = setting(0.0, probability)
    line_of_sight: bool = setting(True, boolean)


class LandmarkRangeSensor(DistanceSensor):
    """Ranges from robots to landmarks (see the module docstring)."""

    section = "landmark_range"
    settings = LandmarkRangeSettings
    stream = LANDMARK_RANGES
    seed_stream = "landmark_range"
    targets = LANDMARKS
    pair_rule = ALL_PAIRS
    obs_keys = ("landmark_range", "landmark_range_mask")
