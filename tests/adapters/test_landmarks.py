"""Subtended landmark angles, ranges and bearing signs, on noise-free simulated e-pucks."""

import numpy as np
import pytest

from teamloc.adapters.landmarks import (
    heading_free_bearings,
    landmark_angles,
    subtended_angles,
    triangle_orientation,
)
from teamloc.geometry import wrap_angle
from teamloc.sim.world import World

NOISE_FREE = {
    "bearing": {"noise": {"kind": "none"}, "max_range": 3.0},
    "range": {"noise_std": 0.0},
    "landmark_bearing": {"noise": {"kind": "none"}},
}

PLANAR_TOL = 2e-3  # the e-pucks' body frames pitch a little while they accelerate


def _signed_angle(u, v):
    return np.arctan2(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0], np.sum(u * v, -1))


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
