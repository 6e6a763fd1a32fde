"""Streams that only recorded (real) data fills: the simulator leaves them empty.

* ``velocity_odometry`` (tick, robot, time, v, w): the robots' logged forward [m/s] and angular
  [rad/s, counter-clockwise] velocity samples (MRCLAM's ``RobotK_Odometry.dat``), from which
  :func:`teamloc.sim.datasets.dead_reckoning` integrates the pose at any instant.
* ``truth_samples`` (tick, robot, time, x, y, theta): the raw ground-truth samples (MRCLAM's
  Vicon ``RobotK_Groundtruth.dat``), from which :func:`teamloc.sim.datasets.truth_at`
  interpolates the pose at any instant.

A row's tick is the one whose window holds its time; the last sample before a loaded window
and the first after it are kept too (in the first and last tick), so that interpolation and
dead reckoning work at every instant of the window.
"""

from __future__ import annotations

import numpy as np

from teamloc.sim.streams import Stream

VELOCITY_ODOMETRY = Stream(
    name="velocity_odometry",
    fields=(
        ("tick", np.int32),
        ("robot", np.int16),
        ("time", np.float64),
        ("v", np.float64),
        ("w", np.float64),
    ),
    index={"tick": "tick", "robot": "robot"},
    meaning="real data: logged forward and angular velocity samples",
)

TRUTH_SAMPLES = Stream(
    name="truth_samples",
    fields=(
        ("tick", np.int32),
        ("robot", np.int16),
        ("time", np.float64),
        ("x", np.float64),
        ("y", np.float64),
        ("theta", np.float64),
    ),
    index={"tick": "tick", "robot": "robot"},
    meaning="real data: raw ground-truth samples (Vicon)",
)

RECORDED_STREAMS = (VELOCITY_ODOMETRY, TRUTH_SAMPLES)
