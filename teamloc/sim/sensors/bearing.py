"""Inter-robot bearing (angle of arrival): ``[sensors.bearing]`` -> the ``bearings`` stream.

Each robot measures the azimuth (and, where a quadrotor is involved, the elevation) of every
other robot's sensor origin within ``max_range`` and its field of view, in its own body frame,
when the line between the eyes is clear (``line_of_sight``), with angular noise, dropout and
outliers. E-pucks carry planar sensors: between two e-pucks the elevation is reported as 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from teamloc.geometry import bearing_in_frame, wrap_angle
from teamloc.sim.config import (
    NoiseConfig,
    boolean,
    fov,
    noise,
    positive,
    probability,
    setting,
)
from teamloc.sim.frames import by_chunks, frames
from teamloc.sim.sensors.base import OTHER_ROBOTS, ROBOTS, AngleSensor
from teamloc.sim.streams import Graph, Metric, Rays, Stream


def true_bearings(
    rec: Any,
    rows: np.ndarray | None = None,
    frames_: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free azimuth and elevation of bearing rows from the recording's truth.

    Parameters
    ----------
    rec : Recording
        The recording.
    rows : numpy.ndarray, optional
        Bearing rows (default: ``rec.bearings``).
    frames_ : tuple, optional
        :func:`teamloc.sim.frames.frames` of ``rec``, when computed already.

    Returns
    -------
    azimuth, elevation : numpy.ndarray
        (M,) [rad], at the rows' tick.
    """
    rows = rec.bearings if rows is None else rows
    rot, eyes = frames(rec) if frames_ is None else frames_
    t, i, j = rows["tick"], rows["observer"], rows["target"]
    return bearing_in_frame(rot[t, i], eyes[t, j] - eyes[t, i])


def bearing_errors(rec: Any) -> np.ndarray:
    """(M,) absolute azimuth error [deg] of every bearing row against truth."""
    frames_ = frames(rec)

    def errors(rows: np.ndarray) -> np.ndarray:
        az, _ = true_bearings(rec, rows, frames_)
        return np.rad2deg(np.abs(wrap_angle(rows["azimuth"] - az)))

    return by_chunks(rec.bearings, errors)


BEARINGS = Stream(
    name="bearings",
    fields=(
        ("tick", np.int32),
        ("observer", np.int16),
        ("target", np.int16),
        ("time", np.float64),
        ("azimuth", np.float64),
        ("elevation", np.float64),
    ),
    index={"tick": "tick", "observer": "robot", "target": "robot"},
    meaning="inter-robot angle of arrival",
    ends=("observer", "target"),
    views=(
        Graph("world/sensing/bearing_graph", (60, 160, 60)),
        Rays("world/sensing/bearing_rays", error_series="errors/bearing_abs_error_deg"),
    ),
    metrics=(Metric("bearing_abs_error_deg", "bearing |error| vs truth", "deg", bearing_errors),),
)


@dataclass(frozen=True)
class BearingSettings:
    """``[sensors.bearing]``: reach [m], field of view [deg], angular noise, dropout and
    outlier probabilities, and whether other robots and obstacles occlude."""

    enabled: bool = setting(True, boolean)
    max_range: float = setting(2.0, positive)
    fov_deg: float = setting(360.0, fov)
    noise: NoiseConfig = setting(NoiseConfig(), noise)
    dropout: float = setting(0.0, probability)
    outlier_rate: float = setting(0.0, probability)
    line_of_sight: bool = setting(True, boolean)


class BearingSensor(AngleSensor):
    """Angle of arrival between robots (see the module docstring)."""

    section = "bearing"
    settings = BearingSettings
    stream = BEARINGS
    seed_stream = "bearing"
    targets = ROBOTS
    pair_rule = OTHER_ROBOTS
    obs_keys = ("azimuth", "elevation", "bearing_mask")
