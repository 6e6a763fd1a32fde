"""Global and relative bearings, checked on noise-free simulated recordings."""

import numpy as np
import pytest

from teamloc.adapters.bearings import (
    azimuth_matrix,
    global_bearings,
    global_bearings_3d,
    pair_angles,
    pair_bearings,
    relative_bearing_angles,
)
from teamloc.geometry import quat_to_matrix, wrap_angle

PLANAR_TOL = 2e-3  # the e-pucks' body frames pitch a little while they accelerate


def test_global_bearings_are_world_directions(rec):
    edges, dirs = global_bearings(rec, 10)
    p = rec.truth[10, :, :2]
    true = p[edges[:, 1]] - p[edges[:, 0]]
    true /= np.linalg.norm(true, axis=1, keepdims=True)
    np.testing.assert_allclose(dirs, true, atol=PLANAR_TOL)
    # A compass that is off by a constant turns every direction by it.
    _, turned = global_bearings(rec, 10, headings=rec.yaw()[10] + 0.3)
    ang = np.arctan2(turned[:, 1], turned[:, 0]) - np.arctan2(dirs[:, 1], dirs[:, 0])
    np.testing.assert_allclose(wrap_angle(ang), 0.3, atol=1e-12)
    headings = rec.yaw()[10].copy()
    headings[edges[0, 0]] = np.nan  # no heading: that observer's bearings are left out
    e2, _ = global_bearings(rec, 10, headings=headings)
    assert edges[0, 0] not in e2[:, 0] and len(e2) < len(edges)


def test_global_bearings_3d_are_world_directions(air_rec):
    rec = air_rec
    tick = rec.n_ticks - 1
    tilt = np.degrees(np.arccos(quat_to_matrix(rec.truth[tick, :, 3:7])[:, 2, 2]))
    p = rec.truth[tick, :, :3]
    assert np.ptp(p[:, 2]) > 0.1 and tilt.max() > 0.2  # 3-D, and the bodies are tilted
    edges, dirs = global_bearings_3d(rec, tick)
    assert len(edges) == 12
    true = p[edges[:, 1]] - p[edges[:, 0]]
    true /= np.linalg.norm(true, axis=1, keepdims=True)
    np.testing.assert_allclose(dirs, true, atol=1e-9)  # the eye is the body origin: exact
    # Given rotations are used as they are: the identity leaves body-frame directions.
    _, body = global_bearings_3d(rec, tick, rotations=np.broadcast_to(np.eye(3), (4, 3, 3)))
    rot = quat_to_matrix(rec.truth[tick, edges[:, 0], 3:7])
    np.testing.assert_allclose(np.einsum("kab,kb->ka", rot, body), true, atol=1e-9)
    # A window pools each pair's rows, each rotated by the attitude at its own tick.
    e2, d2 = global_bearings_3d(rec, tick - 1, window=2)
    np.testing.assert_array_equal(e2, edges)
    np.testing.assert_allclose(np.linalg.norm(d2, axis=1), 1.0)
    assert np.max(np.linalg.norm(d2 - dirs, axis=1)) < 0.05
    with pytest.raises(ValueError, match="rotations"):
        global_bearings_3d(rec, tick, rotations=np.eye(3))


def test_relative_angles_match_geometry(rec):
    rows = relative_bearing_angles(rec, 20)
    assert len(rows) > 5
    i, j, k = rows[:, :3].astype(int).T
    p = rec.truth[20, :, :2]
    a_j = np.arctan2(*(p[j] - p[i])[:, ::-1].T)
    a_k = np.arctan2(*(p[k] - p[i])[:, ::-1].T)
    np.testing.assert_allclose(wrap_angle(rows[:, 3] - (a_k - a_j)), 0, atol=PLANAR_TOL)
    assert np.all((rows[:, 3] >= 0) & (rows[:, 3] < 2 * np.pi)) and np.all(j < k)


def test_row_level_cores():
    obs, tgt = np.array([0, 0, 0, 1]), np.array([1, 2, 1, 2])
    az = np.array([0.1, 1.0, 0.3, -0.5])
    edges, mean = pair_bearings(3, obs, tgt, az)
    assert edges.tolist() == [[0, 1], [0, 2], [1, 2]] and edges.dtype == np.int64
    np.testing.assert_allclose(mean, [0.2, 1.0, -0.5])
    rows = pair_angles(3, obs, tgt, az)
    np.testing.assert_allclose(rows, [[0, 1, 2, 0.8]])  # only robot 0 saw two robots
    assert pair_angles(3, obs[:1], tgt[:1], az[:1]).shape == (0, 4)


def test_azimuth_matrix_marks_unseen_pairs(rec):
    az = azimuth_matrix(rec, 15)
    seen = np.zeros((rec.n_robots, rec.n_robots), bool)
    b = rec.bearings[rec.bearings["tick"] == 15]
    seen[b["observer"], b["target"]] = True
    np.testing.assert_array_equal(np.isfinite(az), seen)
