"""The ring formula on an edge list: Piovan's closed form (eq. 4.5/4.6) where the mutual graph
is one cycle, for edges stored in any order and direction.

:func:`~teamloc.estimators.orientation.ring_estimate` takes the edge angles of a ring walked
in order; measured graphs store their edges as ``i < j`` pairs in whatever order, so the
studies first find the walk (:func:`ring_order`) and then apply the formula
(:func:`ring_edge_angles`). This is estimation, kept here until the estimators take an edge
list themselves.
"""

from __future__ import annotations

import numpy as np

from teamloc.estimators.orientation import ring_estimate


def ring_order(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The walk around a graph that is one cycle through all of its nodes.

    Parameters
    ----------
    n : int
        Number of nodes (at least 3 for a ring).
    edges : numpy.ndarray
        (m, 2) edges, any order and direction.

    Returns
    -------
    tuple of numpy.ndarray or None
        ``(rows, signs)``: the edge row of each step ``order[k] -> order[k + 1 mod n]`` of a
        walk from node 0, and its sign (+1 where the row is stored in that direction); None
        unless the graph is one cycle through all ``n`` nodes.

    Examples
    --------
    >>> rows, signs = ring_order(3, np.array([[1, 2], [0, 2], [0, 1]]))
    >>> rows.tolist(), signs.tolist()
    ([1, 0, 2], [1.0, -1.0, -1.0])
    >>> ring_order(4, np.array([[0, 1], [1, 2], [2, 3], [0, 2]])) is None
    True
    """
    e = np.asarray(edges)
    if n < 3 or len(e) != n or np.any(np.bincount(e.ravel(), minlength=n) != 2):
        return None
    rows, signs = np.zeros(n, dtype=np.int64), np.zeros(n)
    node, prev = 0, -1
    for k in range(n):
        cand = np.flatnonzero((e[:, 0] == node) | (e[:, 1] == node))
        row = cand[0] if cand[0] != prev else cand[1]
        rows[k], signs[k] = row, 1.0 if e[row, 0] == node else -1.0
        node, prev = int(e[row, 1] if e[row, 0] == node else e[row, 0]), row
        if node == 0 and k < n - 1:
            return None  # a shorter cycle: the graph has several
    return rows, signs


def ring_edge_angles(n: int, edges: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """The ring formula's edge angles for a graph that is one cycle.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : numpy.ndarray
        (n, 2) the ring's edges, any order and direction.
    y : numpy.ndarray
        (n,) measured relative rotation of each edge, ``theta_j - theta_i`` for the row
        ``(i, j)`` [rad].

    Returns
    -------
    numpy.ndarray or None
        (n,) the consistent edge angles of :func:`~teamloc.estimators.orientation.ring_estimate`
        in the rows' order and direction; None unless the graph is one cycle.

    Examples
    --------
    A triangle whose measurements do not close by 0.3 rad: each edge takes a third.

    >>> psi = ring_edge_angles(3, np.array([[0, 1], [1, 2], [0, 2]]), np.array([0.5, 0.5, 0.7]))
    >>> np.round(psi, 6).tolist()
    [0.4, 0.4, 0.8]
    """
    ring = ring_order(n, edges)
    if ring is None:
        return None
    rows, signs = ring
    psi = np.empty(len(rows))
    psi[rows] = signs * ring_estimate(signs * y[rows])
    return psi
