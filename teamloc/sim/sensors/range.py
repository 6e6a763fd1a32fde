"""Inter-robot range (two-way ranging): ``[sensors.range]`` -> the ``ranges`` stream.

Each unordered pair of robots within ``max_range`` gets one row (``i < j``): the distance
between their sensor origins plus ``bias`` and Gaussian noise, after ``dropout``, clipped at
0. Ultra-wideband radios range through walls, so ``line_of_sight`` is off by default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from teamloc.sim.config import boolean, nonnegative, number, positive, probability, setting
from teamloc.sim.frames import by_chunks, eye_positions
from teamloc.sim.sensors.base import ROBOTS, UPPER_PAIRS, DistanceSensor, range_high
from teamloc.sim.streams import Graph, Metric, Stream

__all__ = ["RANGES", "RangeSensor", "RangeSettings", "range_errors", "range_high", "true_ranges"]


def true_ranges(rec: Any, rows: np.ndarray | None = None) -> np.ndarray:
    """Noise-free eye-to-eye distances [m] of range rows (default: ``rec.ranges``).

    Parameters
    ----------
    rec : Recording
        The recording.
    rows : numpy.ndarray, optional
        Range rows.

    Returns
    -------
    numpy.ndarray
        (M,) distances at the rows' tick.
    """
    rows = rec.ranges if rows is None else rows
    return _eye_distances(eye_positions(rec), rows)


def _eye_distances(eyes: np.ndarray, rows: np.ndarray) -> np.ndarray:
    return np.linalg.norm(eyes[rows["tick"], rows["j"]] - eyes[rows["tick"], rows["i"]], axis=1)


def range_errors(rec: Any) -> np.ndarray:
    """(M,) signed range error [m] of every range row against truth."""
    eyes = eye_positions(rec)
    return by_chunks(rec.ranges, lambda rows: rows["range"] - _eye_distances(eyes, rows))


RANGES = Stream(
    name="ranges",
    fields=(
        ("tick", np.int32),
        ("i", np.int16),
        ("j", np.int16),
        ("time", np.float64),
        ("range", np.float64),
    ),
    index={"tick": "tick", "i": "robot", "j": "robot"},
    meaning="simulated: two-way ranging, one row per pair, i < j; real data: i observes j",
    ends=("i", "j"),
    views=(Graph("world/sensing/range_graph", (150, 110, 200)),),
    metrics=(Metric("range_error_m", "range error", "m", range_errors, signed=True),),
)


@dataclass(frozen=True)
class RangeSettings:
    """``[sensors.range]``: reach [m], noise std and bias [m], dropout, line of sight."""

    enabled: bool = setting(True, boolean)
    max_range: float = setting(3.0, positive)
    noise_std: float = setting(0.02, nonnegative)
    bias: float = setting(0.0, number)
    dropout: float = setting(0.0, probability)
    line_of_sight: bool = setting(False, boolean)


class RangeSensor(DistanceSensor):
    """Two-way ranging between robots (see the module docstring)."""

    section = "range"
    settings = RangeSettings
    stream = RANGES
    seed_stream = "range"
    targets = ROBOTS
    pair_rule = UPPER_PAIRS
    obs_keys = ("range", "range_mask")
    symmetric = True
