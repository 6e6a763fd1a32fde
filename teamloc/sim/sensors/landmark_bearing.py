"""Landmark bearing: ``[sensors.landmark_bearing]`` -> the ``landmark_bearings`` stream.

Each robot measures the azimuth (and, from a quadrotor, the elevation) of every landmark within
``max_range`` and its field of view that it can see: landmark bearings are always occlusion
aware (a beacon hidden behind a pillar, a wall or another robot is not seen).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from teamloc.geometry import bearing_in_frame, wrap_angle
from teamloc.sim.config import NoiseConfig, boolean, fov, noise, positive, probability, setting
from teamloc.sim.frames import by_chunks, frames
from teamloc.sim.sensors.base import ALL_PAIRS, LANDMARKS, AngleSensor
from teamloc.sim.streams import Metric, Rays, Stream


def true_landmark_bearings(
    rec: Any,
    rows: np.ndarray | None = None,
    frames_: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free azimuth and elevation of landmark-bearing rows from the recording's truth.

    Parameters
    ----------
    rec : Recording
        The recording.
    rows : numpy.ndarray, optional
        Landmark-bearing rows (default: ``rec.landmark_bearings``).
    frames_ : tuple, optional
        :func:`teamloc.sim.frames.frames` of ``rec``, when computed already.

    Returns
    -------
    azimuth, elevation : numpy.ndarray
        (M,) [rad], at the rows' tick.
    """
    rows = rec.landmark_bearings if rows is None else rows
    rot, eyes = frames(rec) if frames_ is None else frames_
    t, i, lm = rows["tick"], rows["observer"], rows["landmark"]
    return bearing_in_frame(rot[t, i], rec.landmarks[lm] - eyes[t, i])


def landmark_bearing_errors(rec: Any) -> np.ndarray:
    """(M,) absolute azimuth error [deg] of every landmark-bearing row against truth."""
    frames_ = frames(rec)

    def errors(rows: np.ndarray) -> np.ndarray:
        az, _ = true_landmark_bearings(rec, rows, frames_)
        return np.rad2deg(np.abs(wrap_angle(rows["azimuth"] - az)))

    return by_chunks(rec.landmark_bearings, errors)


LANDMARK_BEARINGS = Stream(
    name="landmark_bearings",
    fields=(
        ("tick", np.int32),
        ("observer", np.int16),
        ("landmark", np.int16),
        ("time", np.float64),
        ("azimuth", np.float64),
        ("elevation", np.float64),
    ),
    index={"tick": "tick", "observer": "robot", "landmark": "landmark"},
    meaning="bearings to landmarks",
    ends=("observer", "landmark"),
    views=(Rays("world/sensing/landmark_rays"),),
    metrics=(
        Metric(
            "landmark_bearing_abs_error_deg",
            "landmark bearing |error|",
            "deg",
            landmark_bearing_errors,
        ),
    ),
)


@dataclass(frozen=True)
class LandmarkBearingSettings:
    """``[sensors.landmark_bearing]``: reach [m], field of view [deg], noise, dropout."""

    enabled: bool = setting(True, boolean)
    max_range: float = setting(10.0, positive)
    fov_deg: float = setting(360.0, fov)
    noise: NoiseConfig = setting(NoiseConfig(), noise)
    dropout: float = setting(0.0, probability)


class LandmarkBearingSensor(AngleSensor):
    """Bearings from robots to landmarks (see the module docstring)."""

    section = "landmark_bearing"
    settings = LandmarkBearingSettings
    stream = LANDMARK_BEARINGS
    seed_stream = "landmark_bearing"
    targets = LANDMARKS
    pair_rule = ALL_PAIRS
    obs_keys = ("landmark_azimuth", "landmark_elevation", "landmark_mask")

    @property
    def line_of_sight(self) -> bool:
        """Always: a landmark bearing needs a clear line to the beacon."""
        return True
