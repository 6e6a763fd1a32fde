"""Mutual bearing pairs and relative rotations, on noise-free simulated e-pucks."""

import dataclasses

import numpy as np
import pytest

from teamloc.adapters.orientation import (
    MutualBearings,
    edge_rotations,
    mutual_bearings,
    mutual_bearings_per_window,
    mutual_pairs,
)
from teamloc.adapters.windows import windowed_rows
from teamloc.estimators.orientation import synchronize
from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import mrclam_recording

# The sensors measure in the body frame, which pitches a little while an e-puck accelerates
# (a fraction of a degree): planar geometry agrees to ~1e-3 rad, not to round-off.
PLANAR_TOL = 2e-3


def test_mutual_bearings_give_heading_differences(rec):
    mb = mutual_bearings(rec, 40)
    assert len(mb.edges) >= 3
    yaw = rec.yaw()[40]
    i, j = mb.edges.T
    # az_ij - az_ji + pi = theta_j - theta_i for planar robots (eq. 3.2 of Piovan)
    np.testing.assert_allclose(
        wrap_angle(mb.az_ij - mb.az_ji + np.pi - (yaw[j] - yaw[i])), 0, atol=PLANAR_TOL
    )
    assert np.all(mb.counts == 1) and np.all(i < j)
    wide = mutual_bearings(rec, 40, window=3)
    assert wide.counts.max() <= 3 and len(wide.edges) >= len(mb.edges)
    with pytest.raises(ValueError, match="window"):
        mutual_bearings(rec, 0, window=0)


def test_mutual_pairs_need_both_directions():
    mb = mutual_pairs(
        4,
        np.array([0, 1, 1, 2, 3]),
        np.array([1, 0, 0, 3, 1]),
        np.array([0.1, 3.0, 3.2, 0.5, 0.7]),
        np.array([0.0, 0.1, 0.1, 0.0, 0.0]),
    )
    assert mb.edges.tolist() == [[0, 1]] and mb.counts.tolist() == [[1, 2]]
    assert mb.az_ji[0] == pytest.approx(3.1) and mb.el_ji[0] == pytest.approx(0.1)
    u_ij, u_ji = mb.directions()
    np.testing.assert_allclose(np.linalg.norm(u_ij, axis=1), 1.0)
    assert u_ji[0, 2] == pytest.approx(np.sin(0.1))
    flat = mutual_pairs(2, np.array([0, 1]), np.array([1, 0]), np.array([0.0, np.pi]))
    assert flat.el_ij.tolist() == [0.0] and flat.el_ji.tolist() == [0.0]


def test_edge_rotations_weights_from_counts(rec):
    mb = mutual_bearings(rec, 40)
    er = edge_rotations(mb, sigma=0.01)
    yaw = rec.yaw()[40]
    i, j = er.edges.T
    np.testing.assert_allclose(wrap_angle(er.y - (yaw[j] - yaw[i])), 0, atol=PLANAR_TOL)
    np.testing.assert_allclose(er.sigma, 0.01 * np.sqrt(2))  # one sample at each end (eq. 4.1)
    np.testing.assert_allclose(er.weights, 1 / er.sigma**2)
    res = synchronize(er.n, er.edges, er.y, er.weights)
    mine = res.components == res.components[0]
    err = wrap_angle(res.theta[mine] - (yaw[mine] - yaw[0]))
    assert mine.sum() >= 3 and np.abs(err).max() < 2 * PLANAR_TOL
    # Unequal counts: sigma_y^2 = sigma^2 (1 / c_ij + 1 / c_ji).
    counts = np.tile([3, 1], (len(mb.edges), 1))
    np.testing.assert_allclose(
        edge_rotations(dataclasses.replace(mb, counts=counts)).sigma, np.sqrt(1 / 3 + 1)
    )
    none = slice(0, 0)
    empty = MutualBearings(
        mb.n,
        mb.edges[none],
        *(a[none] for a in (mb.az_ij, mb.az_ji, mb.el_ij, mb.el_ji)),
        mb.counts[none],
    )
    assert edge_rotations(empty).y.shape == (0,)
    with pytest.raises(ValueError, match="sigma"):
        edge_rotations(mb, sigma=0.0)


def test_mutual_bearings_per_window_of_compensated_rows(exact):
    real = mrclam_recording(exact.data, tick=1.0, start=1.0, end=8.0)
    rows = windowed_rows(real, exact.data, motion="odometry", reference="mean", mutual=True)
    windows, pairs = mutual_bearings_per_window(rows)
    assert len(windows) == len(pairs) == 7  # every robot sees every other in every window
    bounds = rows.bounds()
    for w, mb in zip(windows, pairs, strict=True):
        assert mb.edges.tolist() == [[0, 1], [0, 2], [1, 2]]
        t_ref = rows.t_ref[bounds[w]]
        theta = exact.pose(np.arange(3), np.full(3, t_ref))[:, 2]
        y = edge_rotations(mb).y
        want = theta[mb.edges[:, 1]] - theta[mb.edges[:, 0]]
        assert np.abs(wrap_angle(y - want)).max() < 2e-3
        assert mb.counts.sum() == bounds[w + 1] - bounds[w]
