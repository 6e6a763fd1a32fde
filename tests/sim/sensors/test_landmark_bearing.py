"""Landmark bearing sensor: noise-free rows equal the geometry, always occlusion aware."""

import numpy as np

from teamloc.geometry import wrap_angle
from teamloc.sim.sensors.landmark_bearing import LandmarkBearingSensor, true_landmark_bearings
from teamloc.sim.world import World


def test_noise_free_landmark_bearings_equal_geometry(scene):
    arena = {"kind": "open", "landmarks": [[1.5, 1.5], [-1.5, -1.2, 0.5]]}
    sc = scene([[0, 0, 0.4], [1.0, 0.3, -2.0]], arena=arena, quads=[[-1.0, 1.0, 0.0]])
    sc["duration"] = 4.0
    rec = World(sc).run()
    assert len(rec.landmark_bearings) > 50
    az, el = true_landmark_bearings(rec)
    np.testing.assert_allclose(wrap_angle(rec.landmark_bearings["azimuth"] - az), 0, atol=1e-9)
    air = rec.landmark_bearings["observer"] == 2
    np.testing.assert_allclose(rec.landmark_bearings["elevation"][air], el[air], atol=1e-9)
    np.testing.assert_array_equal(rec.landmark_bearings["elevation"][~air], 0.0)


def test_pillar_occludes_landmark(scene):
    arena = {"kind": "pillars", "pillars": [[0.0, 0.0, 0.15]], "landmarks": [[0.8, 0.0], [0, 1]]}
    rec = World(scene([[-0.8, 0, 0]], arena=arena)).run()
    assert set(rec.landmark_bearings["landmark"].tolist()) == {1}


def test_reach_and_field_of_view(scene, noise_free):
    arena = {"kind": "open", "landmarks": [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.9]]}
    noise_free["landmark_bearing"] = {"noise": {"kind": "none"}, "fov_deg": 180, "max_range": 1.5}
    rec = World(scene([[0, 0, 0]], arena=arena, sensors=noise_free)).run()
    assert set(rec.landmark_bearings["landmark"].tolist()) == {0}


def test_always_line_of_sight():
    assert LandmarkBearingSensor.line_of_sight.fget(None) is True
