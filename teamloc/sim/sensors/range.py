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
from teamloc.sim.frames import eye_positions
from teamloc.sim.sensors.base import (
    ROBOTS,
    UPPER_PAIRS,
    ObsValue,
    PairObservation,
    PairSensor,
    SenseFrame,
    distance_rows,
    reach_mask,
)
from teamloc.sim.streams import Graph, Metric, Stream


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
    eyes = eye_positions(rec)
    return np.linalg.norm(eyes[rows["tick"], rows["j"]] - eyes[rows["tick"], rows["i"]], axis=1)


def range_errors(rec: Any) -> np.ndarray:
    """(M,) signed range error [m] of every range row against truth."""
    return rec.ranges["range"] - true_ranges(rec)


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


def range_high(settings: Any) -> float:
    """Upper end [m] of a range reading in practice: reach plus bias and six noise sigmas."""
    return float(settings.max_range + abs(settings.bias) + 6.0 * settings.noise_std)


class RangeSensor(PairSensor):
    """Two-way ranging between robots (see the module docstring)."""

    section = "range"
    settings = RangeSettings
    stream = RANGES
    seed_stream = "range"
    targets = ROBOTS

    def reach(self, frame: SenseFrame) -> np.ndarray:
        """The unordered robot pairs (i < j) within ``max_range``."""
        cols = frame.targets(ROBOTS)
        return reach_mask(
            frame.dist[:, cols], frame.az[:, cols], self.cfg.max_range, np.inf, UPPER_PAIRS
        )

    def measure_pairs(self, frame: SenseFrame, pairs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The rows of the measurable ``pairs``, with noise and dropout."""
        return distance_rows(RANGES, frame, pairs, self.cfg, self.rng)

    @classmethod
    def observation(cls, settings: RangeSettings, layout: Any) -> PairObservation:
        """The dense arrays an environment shows (see :mod:`teamloc.envs.observation`)."""
        high = float(np.float32(range_high(settings)))
        return PairObservation(
            values=(ObsValue("range", "range", 0.0, high, clip=True),),
            mask="range_mask",
            symmetric=True,
        )
