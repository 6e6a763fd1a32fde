"""Adapters from a :class:`~teamloc.sim.recording.Recording` to estimator inputs.

The estimators take plain arrays; these functions cut a recording (simulated or real) into
them, one module per problem:

* :mod:`~teamloc.adapters.pooling`: tick windows of a stream and circular means;
* :mod:`~teamloc.adapters.orientation`: mutual bearing pairs and relative rotations (Piovan);
* :mod:`~teamloc.adapters.bearings`: global and relative bearings (Kennedy et al.);
* :mod:`~teamloc.adapters.landmarks`: subtended landmark angles and ranges (Shames et al.);
* :mod:`~teamloc.adapters.ranges`: pair ranges, and ranges with dead reckoning (relative pose);
* :mod:`~teamloc.adapters.windows`: motion-compensated windows of real measurements, with the
  geometry in :mod:`~teamloc.adapters.motion` and the poses at exact instants in
  :mod:`~teamloc.adapters.sources`;
* :mod:`~teamloc.adapters.localization`: the team localizer's model and measurement rows
  (odometry increments, sigmas, motion compensation), and its estimates on disk.

The tick-window adapters work on ticks ``[tick, tick + window)``: ``window = 1`` is a single
sensing tick; a longer window pools measurements of robots that do not move (or, for real
data, sightings that do not happen at the same instant). Azimuths are in the observer's body
frame, counter-clockwise, wrapped to [-pi, pi); robot indices are the recording's.
"""

from teamloc.adapters.bearings import (
    azimuth_matrix,
    global_bearings,
    global_bearings_3d,
    pair_angles,
    pair_bearings,
    relative_bearing_angles,
)
from teamloc.adapters.landmarks import (
    LandmarkAngles,
    SubtendedAngles,
    heading_free_bearings,
    landmark_angles,
    subtended_angles,
    triangle_orientation,
)
from teamloc.adapters.motion import compensate, relative_motion
from teamloc.adapters.orientation import (
    EdgeRotations,
    MutualBearings,
    edge_rotations,
    mutual_bearings,
    mutual_bearings_per_window,
    mutual_pairs,
)
from teamloc.adapters.pooling import circular_mean, pair_means, tick_window
from teamloc.adapters.ranges import RangeOdometry, pair_ranges, range_odometry
from teamloc.adapters.sources import (
    end_time,
    odometry_poses,
    truth_poses,
    truth_samples,
    velocity_samples,
)
from teamloc.adapters.windows import MOTIONS, WindowedRows, windowed_rows

__all__ = [
    "MOTIONS",
    "EdgeRotations",
    "LandmarkAngles",
    "MutualBearings",
    "RangeOdometry",
    "SubtendedAngles",
    "WindowedRows",
    "azimuth_matrix",
    "circular_mean",
    "compensate",
    "edge_rotations",
    "end_time",
    "global_bearings",
    "global_bearings_3d",
    "heading_free_bearings",
    "landmark_angles",
    "mutual_bearings",
    "mutual_bearings_per_window",
    "mutual_pairs",
    "odometry_poses",
    "pair_angles",
    "pair_bearings",
    "pair_means",
    "pair_ranges",
    "range_odometry",
    "relative_bearing_angles",
    "relative_motion",
    "subtended_angles",
    "tick_window",
    "triangle_orientation",
    "truth_poses",
    "truth_samples",
    "velocity_samples",
    "windowed_rows",
]
