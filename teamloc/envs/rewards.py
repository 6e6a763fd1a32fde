"""Rewards of the environments, as plain functions of sensing graphs and estimates.

Localizability (from the measurements alone): the *mutual-bearing graph* has an edge ``{i, j}``
when ``i`` measured ``j``'s bearing and ``j`` measured ``i``'s at the same tick — the pairs that
give a relative orientation (Piovan 2010, eq. 3.2).

* :func:`independent_cycles`: its cycle rank ``m - n + c`` (edges, nodes, connected
  components, isolated nodes counted). Every independent cycle is one redundant relative
  rotation for the orientation estimate (Piovan, Theorem 20-21).
* :func:`largest_rigid_component`: the node count of its largest generically bearing-rigid
  component (Kennedy et al.: the ``(d, d + 1)`` pebble game with ``d - 1`` copies per edge),
  the largest sub-team whose shape the bearings fix up to translation and scale.

Estimation error (needs ground truth): :func:`orientation_error` runs the certified
synchroniser on one tick's mutual bearings.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from teamloc.estimators.graphs import union_find
from teamloc.estimators.orientation import relative_rotations, synchronize
from teamloc.estimators.rigidity import pebble_game_components
from teamloc.geometry import wrap_angle

# RMS error of an uninformed heading guess (uniform on the circle): pi / sqrt(3) rad. Robots
# whose orientation cannot be estimated relative to robot 0 count with this error.
UNINFORMED_HEADING_RMS = float(np.pi / np.sqrt(3.0))


def mutual_edges(mask: np.ndarray) -> np.ndarray:
    """(m, 2) pairs ``i < j`` where ``mask[i, j]`` and ``mask[j, i]`` (mask: (N, N) bool)."""
    m = np.asarray(mask, dtype=bool)
    i, j = np.nonzero(m & m.T)
    upper = i < j
    return np.column_stack([i[upper], j[upper]])


def connected_component_count(n: int, edges: np.ndarray) -> int:
    """Connected components of a graph on ``n`` nodes (isolated nodes count).

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : numpy.ndarray
        (m, 2) node pairs.

    Returns
    -------
    int
        The number of components.
    """
    e = np.ascontiguousarray(edges, dtype=np.int64).reshape(-1, 2)
    return int(_component_count(int(n), e))


@njit(cache=True)
def _component_count(n, edges):
    # Union-find, compiled: called at every env step, where a Python loop over the edges
    # cost about 10 us.
    return union_find(n, edges)[1]


def independent_cycles(n: int, edges: np.ndarray) -> int:
    """Cycle rank ``m - n + c`` of the graph on ``n`` nodes with ``edges`` (m, 2); 0 for a
    forest.

    Examples
    --------
    >>> independent_cycles(3, np.array([[0, 1], [1, 2], [0, 2]]))
    1
    """
    return len(edges) - n + connected_component_count(n, edges)


def largest_rigid_component(n: int, edges: np.ndarray, dim: int = 2) -> int:
    """Nodes in the largest generically bearing-rigid component.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : numpy.ndarray
        (m, 2) node pairs.
    dim : int
        Dimension of the space (2 or 3).

    Returns
    -------
    int
        Its node count (1 without edges: a single robot is trivially rigid).
    """
    if len(edges) == 0:
        return 1
    comps = pebble_game_components(
        n, np.asarray(edges, dtype=np.int64), k=dim, l=dim + 1, multiplicity=dim - 1
    )
    return max(len(c) for c in comps.components)


def orientation_error(
    n: int,
    edges: np.ndarray,
    az_ij: np.ndarray,
    az_ji: np.ndarray,
    true_yaw: np.ndarray,
) -> tuple[float, np.ndarray]:
    """Heading error of :func:`teamloc.estimators.orientation.synchronize` on mutual bearings.

    The estimate is relative to robot 0 and compared with ``true_yaw - true_yaw[0]``; robots
    outside robot 0's component of the graph count with :data:`UNINFORMED_HEADING_RMS`.

    Parameters
    ----------
    n : int
        Number of robots.
    edges : numpy.ndarray
        (m, 2) mutual-bearing pairs ``i < j``.
    az_ij, az_ji : numpy.ndarray
        (m,) i's azimuth of j and j's of i [rad].
    true_yaw : numpy.ndarray
        (N,) true headings [rad].

    Returns
    -------
    rms : float
        RMS error over the N robots [rad].
    errors : numpy.ndarray
        (N,) per-robot absolute errors [rad].
    """
    err = np.full(n, UNINFORMED_HEADING_RMS)
    err[0] = 0.0
    if len(edges):
        y = relative_rotations(edges, az_ij, az_ji)
        res = synchronize(n, edges, y)
        truth = wrap_angle(true_yaw - true_yaw[0])
        ok = res.localizable
        err[ok] = np.abs(wrap_angle(res.theta[ok] - truth[ok]))
    return float(np.sqrt(np.mean(err**2))), err
