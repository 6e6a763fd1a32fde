"""Inputs of the orientation estimators: mutual bearing pairs and their relative rotations.

Two robots that see each other give their relative heading (Piovan eq. 3.2):
``theta_j - theta_i = az_ij - az_ji + pi`` for planar robots, where ``az_ij`` is the azimuth
of j in i's body frame. :class:`MutualBearings` holds a window's mutual pairs (the input of
``estimators.orientation.synchronize_3d`` through :meth:`MutualBearings.directions`);
:func:`edge_rotations` turns them into the planar estimators' edge angles and weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teamloc.adapters.pooling import circular_mean, tick_window
from teamloc.adapters.windows import WindowedRows
from teamloc.geometry import wrap_angle
from teamloc.sim.recording import Recording


@dataclass(frozen=True)
class MutualBearings:
    """Mutual angle-of-arrival pairs of a window (inputs of ``estimators.orientation``).

    Attributes
    ----------
    n : int
        Number of robots.
    edges : numpy.ndarray
        (m, 2) pairs ``i < j`` where i saw j and j saw i in the window.
    az_ij, az_ji : numpy.ndarray
        (m,) azimuth of j measured by i, and of i measured by j [rad] (circular means over
        the window).
    el_ij, el_ji : numpy.ndarray
        (m,) elevations likewise (0 for planar e-puck pairs).
    counts : numpy.ndarray
        (m, 2) number of samples behind each direction (weights: variance / count).
    """

    n: int
    edges: np.ndarray
    az_ij: np.ndarray
    az_ji: np.ndarray
    el_ij: np.ndarray
    el_ji: np.ndarray
    counts: np.ndarray

    def directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors of j in i's frame and of i in j's frame.

        Returns
        -------
        u_ij, u_ji : numpy.ndarray
            (m, 3) ``(cos el cos az, cos el sin az, sin el)`` of each direction.

        Examples
        --------
        >>> mb = MutualBearings(2, np.array([[0, 1]]), np.array([0.0]), np.array([np.pi]),
        ...                     np.zeros(1), np.zeros(1), np.ones((1, 2), int))
        >>> np.round(mb.directions()[1], 12).tolist()
        [[-1.0, 0.0, 0.0]]
        """

        def unit(az, el):
            return np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])

        return unit(self.az_ij, self.el_ij), unit(self.az_ji, self.el_ji)


def mutual_pairs(
    n: int,
    observer: np.ndarray,
    target: np.ndarray,
    azimuth: np.ndarray,
    elevation: np.ndarray | None = None,
) -> MutualBearings:
    """The mutual pairs of a set of bearing rows, each direction averaged on the circle.

    Parameters
    ----------
    n : int
        Number of robots.
    observer, target : numpy.ndarray
        (k,) robot indices of each row.
    azimuth : numpy.ndarray
        (k,) azimuth of the target in the observer's frame [rad].
    elevation : numpy.ndarray, optional
        (k,) elevations [rad]; without them the pairs' elevations are 0 (planar robots).

    Returns
    -------
    MutualBearings
        Pairs ``i < j`` seen both ways, in ascending (i, j) order.

    Examples
    --------
    >>> mb = mutual_pairs(3, np.array([0, 1, 2]), np.array([1, 0, 0]), np.array([0.1, 3.0, 1.0]))
    >>> mb.edges.tolist(), mb.counts.tolist()
    ([[0, 1]], [[1, 1]])
    """
    key = np.asarray(observer).astype(np.int64) * n + target
    az, count = circular_mean(key, azimuth, n * n)
    seen = (count > 0).reshape(n, n)
    i, j = np.nonzero(np.triu(seen & seen.T, 1))
    ij, ji = i * n + j, j * n + i
    if elevation is None:
        el_ij = el_ji = np.zeros(len(i))
    else:
        el, _ = circular_mean(key, elevation, n * n)
        el_ij, el_ji = el[ij], el[ji]
    return MutualBearings(
        n=n,
        edges=np.column_stack([i, j]).astype(np.int64),
        az_ij=az[ij],
        az_ji=az[ji],
        el_ij=el_ij,
        el_ji=el_ji,
        counts=np.column_stack([count[ij], count[ji]]),
    )


def mutual_bearings(rec: Recording, tick: int, window: int = 1) -> MutualBearings:
    """The mutual bearing pairs of ticks ``[tick, tick + window)`` of a recording.

    Parameters
    ----------
    rec : Recording
        Simulated or real recording.
    tick : int
        First tick of the window.
    window : int, default 1
        Number of ticks pooled (robots that do not move, or real sightings at different
        instants).

    Returns
    -------
    MutualBearings
        The window's mutual pairs with their elevations.

    Raises
    ------
    ValueError
        If ``window`` is smaller than 1.

    Examples
    --------
    >>> mutual_bearings(rec, 40).edges  # doctest: +SKIP
    array([[0, 3], [1, 2]])
    """
    b = tick_window(rec.bearings, tick, window)
    return mutual_pairs(rec.n_robots, b["observer"], b["target"], b["azimuth"], b["elevation"])


def mutual_bearings_per_window(rows: WindowedRows) -> tuple[np.ndarray, list[MutualBearings]]:
    """The mutual pairs of every window of motion-compensated rows.

    Parameters
    ----------
    rows : WindowedRows
        Bearing rows from :func:`~teamloc.adapters.windows.windowed_rows` (their azimuths as
        carried to each window's reference instant; elevations 0).

    Returns
    -------
    windows : numpy.ndarray
        (w,) indices of the windows with at least one mutual pair, ascending.
    pairs : list of MutualBearings
        (w,) their mutual pairs.

    Examples
    --------
    >>> windows, pairs = mutual_bearings_per_window(rows)  # doctest: +SKIP
    """
    bounds = rows.bounds()
    windows, pairs = [], []
    for w in np.flatnonzero(np.diff(bounds)):
        sl = slice(bounds[w], bounds[w + 1])
        mb = mutual_pairs(rows.n_robots, rows.observer[sl], rows.target[sl], rows.azimuth[sl])
        if len(mb.edges):
            windows.append(w)
            pairs.append(mb)
    return np.array(windows, dtype=np.int64), pairs


@dataclass(frozen=True)
class EdgeRotations:
    """Inputs of the planar orientation estimators (``synchronize``, ``cycle_distributed``,
    ``orientation_crlb``) from one window's mutual pairs.

    Attributes
    ----------
    n : int
        Number of robots.
    edges : numpy.ndarray
        (m, 2) pairs ``i < j`` (as in :class:`MutualBearings`).
    y : numpy.ndarray
        (m,) relative rotation ``theta_j - theta_i`` of each pair (Piovan eq. 3.2) [rad].
    sigma : numpy.ndarray
        (m,) standard deviation of ``y`` [rad] (small-noise model, see :func:`edge_rotations`).
    weights : numpy.ndarray
        (m,) inverse variances ``1 / sigma^2`` [rad^-2].
    """

    n: int
    edges: np.ndarray
    y: np.ndarray
    sigma: np.ndarray
    weights: np.ndarray


def edge_rotations(mb: MutualBearings, sigma: float = 1.0) -> EdgeRotations:
    """Relative rotations of the mutual pairs with per-edge weights from the sample counts.

    Each direction's azimuth is the circular mean of ``c`` samples with independent noise of
    standard deviation ``sigma`` [rad], so it has variance ``sigma^2 / c`` (small noise), and
    ``y = az_ij - az_ji + pi`` has ``sigma_y^2 = sigma^2 (1 / c_ij + 1 / c_ji)``: ``2 sigma^2``
    for single samples (Piovan eq. 4.1).

    Parameters
    ----------
    mb : MutualBearings
        A window's mutual pairs.
    sigma : float, default 1.0
        Azimuth noise [rad]; with the default (an unknown sensor noise) the weights are
        relative, and only matter where counts differ.

    Returns
    -------
    EdgeRotations
        Edge angles, their standard deviations and weights.

    Raises
    ------
    ValueError
        If ``sigma`` is not positive and finite.

    Examples
    --------
    >>> mb = MutualBearings(2, np.array([[0, 1]]), np.array([0.3]), np.array([np.pi]),
    ...                     np.zeros(1), np.zeros(1), np.array([[1, 1]]))
    >>> er = edge_rotations(mb, sigma=0.1)
    >>> round(float(er.y[0]), 6), round(float(er.sigma[0]), 6)
    (0.3, 0.141421)
    """
    if not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma must be positive and finite, got {sigma!r}")
    # eq. 3.2 as in estimators.orientation.relative_rotations, which rejects empty windows
    y = wrap_angle(mb.az_ij - mb.az_ji + np.pi)
    var = sigma**2 * np.sum(1.0 / np.asarray(mb.counts, dtype=float), axis=1)
    sd = np.sqrt(var)
    return EdgeRotations(n=mb.n, edges=mb.edges, y=y, sigma=sd, weights=1.0 / var)
