"""Poses and logs at exact instants from a real-data source.

A :class:`~teamloc.sim.recording.Recording` of real data samples ground truth and dead
reckoning at its tick times only; an evaluation that carries each measurement to its own
instant needs the poses in between. Today these come from the parsed dataset
(:class:`~teamloc.sim.datasets.MrclamData`); each kind of access goes through exactly one
function here, so that reading them from the Recording's raw streams instead (logged
velocities and ground-truth samples with their own time stamps) is a change in this module
only. Nothing else in the package reads these attributes of ``MrclamData``.
"""

from __future__ import annotations

import numpy as np

from teamloc.sim.datasets import MrclamData


def velocity_samples(source: MrclamData, robot: int) -> np.ndarray:
    """The logged velocity odometry of one robot.

    Parameters
    ----------
    source : MrclamData
        The parsed dataset.
    robot : int
        Robot index (0-based).

    Returns
    -------
    numpy.ndarray
        (M, 3) time [s, dataset clock], forward velocity v [m/s], angular velocity omega
        [rad/s], in time order.

    Raises
    ------
    IndexError
        If ``robot`` is not a robot of the dataset.

    Examples
    --------
    >>> velocity_samples(data, 0)[:, 0]  # doctest: +SKIP
    array([ 0.   ,  0.015, ...])
    """
    return source.odometry[robot]


def truth_samples(source: MrclamData, robot: int) -> np.ndarray:
    """The ground-truth (Vicon) samples of one robot.

    Parameters
    ----------
    source : MrclamData
        The parsed dataset.
    robot : int
        Robot index (0-based).

    Returns
    -------
    numpy.ndarray
        (M, 4) time [s], x [m], y [m], theta [rad], strictly increasing times.

    Raises
    ------
    IndexError
        If ``robot`` is not a robot of the dataset.

    Examples
    --------
    >>> truth_samples(data, 0).shape  # doctest: +SKIP
    (70000, 4)
    """
    return source.groundtruth[robot]


def truth_poses(source: MrclamData, robot: int, times: np.ndarray) -> np.ndarray:
    """Ground-truth poses of one robot at arbitrary instants (interpolated).

    Parameters
    ----------
    source : MrclamData
        The parsed dataset.
    robot : int
        Robot index (0-based).
    times : numpy.ndarray
        (M,) instants [s, dataset clock], any order.

    Returns
    -------
    numpy.ndarray
        (M, 3) x [m], y [m], theta [rad] (heading interpolated on the circle); NaN outside
        the robot's ground-truth span.

    Raises
    ------
    IndexError
        If ``robot`` is not a robot of the dataset.

    Examples
    --------
    >>> truth_poses(data, 0, np.array([10.0, 20.0])).shape  # doctest: +SKIP
    (2, 3)
    """
    return source.truth_at(robot, times)


def odometry_poses(
    source: MrclamData, robot: int, times: np.ndarray, origin_time: float
) -> np.ndarray:
    """Dead-reckoned poses of one robot at arbitrary instants, in its frame at ``origin_time``.

    The logged (v, omega) are held between samples and integrated exactly as arcs (the model
    of the Recording's ``odometry`` stream).

    Parameters
    ----------
    source : MrclamData
        The parsed dataset.
    robot : int
        Robot index (0-based).
    times : numpy.ndarray
        (M,) instants [s, dataset clock], any order.
    origin_time : float
        Instant whose pose is the frame (the pose there is (0, 0, 0)).

    Returns
    -------
    numpy.ndarray
        (M, 3) x [m], y [m], theta [rad] (wrapped to [-pi, pi)).

    Raises
    ------
    IndexError
        If ``robot`` is not a robot of the dataset.

    Examples
    --------
    >>> odometry_poses(data, 0, np.array([5.0]), 5.0)  # doctest: +SKIP
    array([[0., 0., 0.]])
    """
    return source.dead_reckoning(robot, times, origin_time)


def end_time(source: MrclamData) -> float:
    """The latest time stamp of the source's robot files.

    Parameters
    ----------
    source : MrclamData
        The parsed dataset.

    Returns
    -------
    float
        The instant [s, dataset clock].

    Examples
    --------
    >>> end_time(data)  # doctest: +SKIP
    900.5
    """
    return source.end_time
