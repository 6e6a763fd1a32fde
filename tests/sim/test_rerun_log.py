"""The geometry the rerun log draws: graph edges between the true sensor origins, rays along the
measured directions, and the bearing-error series against an independent computation."""

import numpy as np
import pytest

from teamloc.sim.analysis import frames, true_bearings
from teamloc.sim.rerun_log import _measured_rays, _segments
from teamloc.sim.world import simulate

SCENARIO = {
    "name": "rerun-geometry",
    "seed": 5,
    "duration": 1.5,
    "arena": {"kind": "open", "landmarks": [[0.0, 1.5], [1.5, 0.0]]},
    "robots": [
        {"kind": "epuck", "count": 3, "motion": "random_waypoints"},
        {"kind": "quadrotor", "count": 1, "altitude": 0.8},
    ],
    "sensors": {"bearing": {"noise": {"kind": "gaussian", "std_deg": 3.0}}},
}


@pytest.fixture(scope="module")
def rec():
    return simulate(SCENARIO)


def _flat(rec):
    rot, eyes = frames(rec)
    points = np.concatenate([eyes.reshape(-1, 3), rec.landmarks])
    return rot.reshape(-1, 9), eyes, points


def test_segments_are_the_true_sensor_origins(rec):
    _, eyes, points = _flat(rec)
    b = rec.bearings
    src = b["tick"].astype(np.int64) * rec.n_robots + b["observer"]
    dst = b["tick"].astype(np.int64) * rec.n_robots + b["target"]
    seg = _segments(points, src, dst)
    assert seg.dtype == np.float32 and seg.shape == (len(b), 2, 3)
    np.testing.assert_allclose(seg[:, 0], eyes[b["tick"], b["observer"]], atol=1e-6)
    np.testing.assert_allclose(seg[:, 1], eyes[b["tick"], b["target"]], atol=1e-6)


def test_bearing_rays_follow_the_measured_direction_with_the_true_length(rec):
    rot, eyes, points = _flat(rec)
    b = rec.bearings
    assert np.any(rec.kinds == "quadrotor") and np.any(b["elevation"] != 0)
    src = b["tick"].astype(np.int64) * rec.n_robots + b["observer"]
    dst = b["tick"].astype(np.int64) * rec.n_robots + b["target"]
    vec, az_true = _measured_rays(rot, points, src, dst, b["azimuth"], b["elevation"])
    # Independent: analysis.true_bearings (einsum over the rotation matrices).
    np.testing.assert_allclose(az_true, true_bearings(rec)[0], atol=1e-12)
    body = np.einsum("kji,kj->ki", rot[src].reshape(-1, 3, 3), vec.astype(float))
    np.testing.assert_allclose(np.arctan2(body[:, 1], body[:, 0]), b["azimuth"], atol=1e-5)
    el = np.arctan2(body[:, 2], np.hypot(body[:, 0], body[:, 1]))
    np.testing.assert_allclose(el, b["elevation"], atol=1e-5)
    length = np.linalg.norm(eyes[b["tick"], b["target"]] - eyes[b["tick"], b["observer"]], axis=1)
    np.testing.assert_allclose(np.linalg.norm(vec, axis=1), length, rtol=1e-6)


def test_landmark_rays_end_near_the_landmark(rec):
    rot, eyes, points = _flat(rec)
    lb = rec.landmark_bearings
    src = lb["tick"].astype(np.int64) * rec.n_robots + lb["observer"]
    dst = len(points) - rec.n_landmarks + lb["landmark"].astype(np.int64)
    vec, _ = _measured_rays(rot, points, src, dst, lb["azimuth"], lb["elevation"])
    tip = eyes[lb["tick"], lb["observer"]] + vec
    miss = np.linalg.norm(tip - rec.landmarks[lb["landmark"]], axis=1)
    dist = np.linalg.norm(rec.landmarks[lb["landmark"]] - eyes[lb["tick"], lb["observer"]], axis=1)
    # A ray of length d off by the angle noise e misses its landmark by 2 d sin(e / 2) <= d e;
    # 0.5 deg default noise, 6 sigma.
    assert len(lb) > 0 and np.all(miss <= dist * np.deg2rad(6 * 0.5 * np.sqrt(2)) + 1e-6)
