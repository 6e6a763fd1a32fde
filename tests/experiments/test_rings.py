"""The ring formula on edge lists: the walk, and the least-squares edge angles of one cycle."""

import numpy as np

from teamloc.estimators.orientation import synchronize
from teamloc.experiments.rings import ring_edge_angles, ring_order
from teamloc.geometry import wrap_angle


def test_ring_order_walks_one_cycle_only():
    # A 5-ring stored in scrambled row order and directions.
    edges = np.array([[3, 4], [1, 0], [2, 3], [0, 4], [2, 1]])
    rows, signs = ring_order(5, edges)
    theta = np.array([0.3, -1.0, 2.0, 0.5, -2.5])
    step = signs * (theta[edges[rows, 1]] - theta[edges[rows, 0]])  # along the walk
    nodes = np.where(signs > 0, edges[rows, 0], edges[rows, 1])
    assert nodes[0] == 0 and sorted(nodes) == list(range(5))
    np.testing.assert_allclose(np.sum(step), 0.0, atol=1e-12)  # a closed walk
    two_triangles = np.array([[0, 1], [1, 2], [0, 2], [3, 4], [4, 5], [3, 5]])
    assert ring_order(6, two_triangles) is None
    assert ring_order(4, np.array([[0, 1], [1, 2], [2, 3], [0, 2]])) is None
    assert ring_order(2, np.array([[0, 1], [1, 0]])) is None


def test_ring_edge_angles_are_consistent_and_least_squares():
    rng = np.random.default_rng(3)
    edges = np.array([[3, 4], [1, 0], [2, 3], [0, 4], [2, 1], [5, 0], [5, 2]])[[0, 1, 2, 4]]
    edges = np.array([[3, 4], [1, 0], [2, 3], [0, 4], [2, 1]])
    theta = rng.uniform(-np.pi, np.pi, 5)
    y = wrap_angle(theta[edges[:, 1]] - theta[edges[:, 0]] + 0.05 * rng.standard_normal(5))
    psi = ring_edge_angles(5, edges, y)
    rows, signs = ring_order(5, edges)
    np.testing.assert_allclose(wrap_angle(np.sum(signs * psi[rows])), 0.0, atol=1e-12)
    # On one cycle the ring formula is the least-squares estimate (Theorem 20).
    sync = synchronize(5, edges, y)
    np.testing.assert_allclose(wrap_angle(psi - sync.psi), 0.0, atol=1e-9)
    assert ring_edge_angles(4, np.array([[0, 1], [1, 2], [2, 3], [0, 2]]), np.zeros(4)) is None
