"""Recording → estimator-input adapters, checked on noise-free simulated recordings."""

import dataclasses

import numpy as np
import pytest

from teamloc.adapters import (
    MutualBearings,
    edge_rotations,
    global_bearings,
    global_bearings_3d,
    heading_free_bearings,
    landmark_angles,
    mutual_bearings,
    range_odometry,
    relative_bearing_angles,
    subtended_angles,
    triangle_orientation,
)
from teamloc.estimators.orientation import synchronize
from teamloc.geometry import quat_to_matrix, wrap_angle
from teamloc.sim.world import World

# The sensors measure in the body frame, which pitches a little while an e-puck accelerates
# (a fraction of a degree): planar geometry agrees to ~1e-3 rad, not to round-off.
PLANAR_TOL = 2e-3

NOISE_FREE = {
    "bearing": {"noise": {"kind": "none"}, "max_range": 3.0},
    "range": {"noise_std": 0.0},
    "landmark_bearing": {"noise": {"kind": "none"}},
}


@pytest.fixture(scope="module")
def rec():
    sc = {
        "seed": 4,
        "duration": 6.0,
        "arena": {
            "kind": "pillars",
            "pillars": [[0.0, 0.0, 0.2]],
            "landmarks": [[-0.5, 1.8], [0.5, 1.8]],
        },
        "robots": [{"kind": "epuck", "count": 6, "motion": "random_waypoints"}],
        "sensors": NOISE_FREE,
    }
    return World(sc).run()


def test_mutual_bearings_give_heading_differences(rec):
    mb = mutual_bearings(rec, 40)
    assert len(mb.edges) >= 3
    yaw = rec.yaw()[40]
    i, j = mb.edges.T
    # az_ij - az_ji + pi = theta_j - theta_i for planar robots (eq. 3.2 of Piovan)
    np.testing.assert_allclose(
        wrap_angle(mb.az_ij - mb.az_ji + np.pi - (yaw[j] - yaw[i])), 0, atol=PLANAR_TOL
    )
    assert np.all(mb.counts == 1)
    wide = mutual_bearings(rec, 40, window=3)
    assert wide.counts.max() <= 3 and len(wide.edges) >= len(mb.edges)


def test_global_bearings_are_world_directions(rec):
    edges, dirs = global_bearings(rec, 10)
    p = rec.truth[10, :, :2]
    true = p[edges[:, 1]] - p[edges[:, 0]]
    true /= np.linalg.norm(true, axis=1, keepdims=True)
    np.testing.assert_allclose(dirs, true, atol=PLANAR_TOL)


@pytest.fixture(scope="module")
def air_rec():
    """Four quadrotors climbing to different altitudes and flying sideways (tilted)."""
    robots = [
        {
            "kind": "quadrotor",
            "poses": [[x, y, yaw]],
            "altitude": z,
            "motion": "waypoints",
            "waypoints": [[x + 0.6, y, z]],
            "loop": False,
        }
        for x, y, yaw, z in [
            (-1, -1, 0.3, 0.4),
            (0, -1, -2.0, 0.6),
            (-1, 0, 1.5, 0.8),
            (1, 0.5, 3.0, 0.5),
        ]
    ]
    sc = {
        "seed": 2,
        "duration": 2.0,
        "sensing_rate": 10.0,
        "robots": robots,
        "sensors": NOISE_FREE | {"bearing": {"noise": {"kind": "none"}, "max_range": 5.0}},
    }
    return World(sc).run()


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


def test_subtended_angles_and_side(rec):
    sa = subtended_angles(rec, 30)
    assert len(sa.agents) >= 3
    p = rec.truth[30, sa.agents, :2]
    lm = rec.landmarks[:, :2]
    u, v = lm[0] - p, lm[1] - p
    ang = np.arccos(np.sum(u * v, 1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1))
    np.testing.assert_allclose(sa.subtended, ang, atol=PLANAR_TOL)
    d = lm[1] - lm[0]
    left = np.sign(d[0] * (p[:, 1] - lm[0, 1]) - d[1] * (p[:, 0] - lm[0, 0]))
    np.testing.assert_array_equal(sa.side, left)
    assert np.all(sa.side == -1)  # below the landmarks: right of the line L0 -> L1
    true_d = np.linalg.norm(p[:, None] - p[None], axis=2)
    off = ~np.eye(len(p), dtype=bool)
    np.testing.assert_allclose(sa.distances[off], true_d[off], atol=PLANAR_TOL)


def test_range_odometry_closes_the_loop(rec):
    ro = range_odometry(rec, 0, 1)
    assert len(ro.d) == rec.n_ticks
    c, s = np.cos(ro.truth_phi), np.sin(ro.truth_phi)
    b_in_a = ro.truth_p + ro.b @ np.array([[c, s], [-s, c]])
    resid = np.linalg.norm(ro.a - b_in_a, axis=1) - ro.d
    assert np.abs(resid).max() < 0.01  # dead reckoning of the simulated wheels: mm-level


def test_bad_window(rec):
    with pytest.raises(ValueError, match="window"):
        mutual_bearings(rec, 0, window=0)
    with pytest.raises(ValueError, match="differ"):
        range_odometry(rec, 2, 2)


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


def _signed_angle(u, v):
    return np.arctan2(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0], np.sum(u * v, -1))


def test_landmark_angles_match_geometry(rec):
    la = landmark_angles(rec, 30)
    p, lm = rec.truth[30, :, :2], rec.landmarks[:, :2]
    agent, j, l_ = la.angles[:, :3].astype(int).T
    assert len(la.angles) >= 3 and np.all(j < l_) and np.all(la.seen[agent, j])
    true = _signed_angle(lm[j] - p[agent], lm[l_] - p[agent])
    np.testing.assert_allclose(wrap_angle(la.angles[:, 3] - true), 0, atol=PLANAR_TOL)
    i, k = la.edges.T
    assert np.all(i < k) and len(la.edges) >= 3
    np.testing.assert_allclose(la.distances, np.linalg.norm(p[i] - p[k], axis=1), atol=1e-3)
    # Two landmarks: the chain is the one pair.
    np.testing.assert_array_equal(landmark_angles(rec, 30, pairs="chain").angles, la.angles)
    with pytest.raises(ValueError, match="pairs"):
        landmark_angles(rec, 30, pairs="some")


def test_landmark_angle_chain_with_four_landmarks():
    sc = {
        "seed": 1,
        "duration": 0.2,
        "arena": {"landmarks": [[-1.0, 1.5], [1.0, 1.5], [1.5, -1.0], [-1.5, -1.2]]},
        "robots": [{"kind": "epuck", "count": 2, "poses": [[0.0, 0.2, 0.4], [0.7, 0.3, 2.0]]}],
        "sensors": NOISE_FREE,
    }
    rec = World(sc).run()
    full, chain = landmark_angles(rec, 0), landmark_angles(rec, 0, pairs="chain")
    p, lm = rec.truth[0, :, :2], rec.landmarks[:, :2]
    for r in range(2):
        assert np.sum(full.angles[:, 0] == r) == 6 and np.sum(chain.angles[:, 0] == r) == 3
        mine = chain.angles[chain.angles[:, 0] == r]
        j, l_ = mine[:, 1:3].astype(int).T
        true = _signed_angle(lm[j] - p[r], lm[l_] - p[r])
        np.testing.assert_allclose(mine[:, 3], true, atol=PLANAR_TOL)
        # The neighbours around the robot: the angles span all but the largest gap.
        az = np.sort(np.arctan2(*(lm - p[r])[:, ::-1].T))
        gaps = np.diff(np.append(az, az[0] + 2 * np.pi))
        np.testing.assert_allclose(np.abs(mine[:, 3]).sum(), 2 * np.pi - gaps.max(), atol=1e-3)


def test_triangle_orientation_and_heading_free_bearings(rec):
    p, lm = rec.truth[:, :, :2], rec.landmarks[:, :2]
    checked = 0
    for tick in range(0, rec.n_ticks, 10):
        ori = triangle_orientation(rec, tick, agents=(0, 1, 2))
        if ori is None:
            continue
        q = p[tick, [0, 1, 2]]
        u, v = q[1] - q[0], q[2] - q[0]
        assert ori == np.sign(u[0] * v[1] - u[1] * v[0])
        assert triangle_orientation(rec, tick, agents=(0, 2, 1)) == -ori
        checked += 1
    assert checked >= 5
    rb = heading_free_bearings(rec, 30, agents=(0, 1, 2), landmark=1)
    q = p[30, [0, 1, 2]]
    for a in range(3):
        for b in range(3):
            if a != b and np.isfinite(rb[a, b]):
                true = _signed_angle(lm[1] - q[a], q[b] - q[a])
                assert abs(wrap_angle(rb[a, b] - true)) < PLANAR_TOL
    assert np.all(np.isnan(np.diag(rb))) and np.isfinite(rb).sum() >= 4
    with pytest.raises(ValueError, match="landmark"):
        heading_free_bearings(rec, 30, landmark=5)
