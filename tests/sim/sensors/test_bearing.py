"""Bearing sensor: noise-free rows equal the geometry; reach, field of view, noise, dropout,
outliers; planar e-pucks and measured elevations with quadrotors."""

import numpy as np
import pytest

from teamloc.geometry import wrap_angle
from teamloc.sim.sensors.bearing import BearingSensor, BearingSettings, true_bearings
from teamloc.sim.world import World


def pairs(rec, tick=-1):
    t = rec.n_ticks - 1 if tick == -1 else tick
    b = rec.at_tick("bearings", t)
    return {(int(i), int(j)) for i, j in zip(b["observer"], b["target"], strict=True)}


def test_noise_free_bearings_equal_geometry(scene):
    sc = scene(
        [[0, 0, 0.4], [1.0, 0.3, -2.0], [-0.7, 1.1, 3.1], [0.2, -1.3, 1.0]],
        arena={"kind": "open", "landmarks": [[1.5, 1.5]]},
        quads=[[-1.0, -1.0, 0.0]],
        duration=4.0,
    )
    sc["robots"][0]["motion"] = "random_waypoints"
    rec = World(sc).run()
    assert len(rec.bearings) > 100
    az, el = true_bearings(rec)
    np.testing.assert_allclose(wrap_angle(rec.bearings["azimuth"] - az), 0, atol=1e-9)
    air = (rec.bearings["observer"] == 4) | (rec.bearings["target"] == 4)
    assert air.any()
    np.testing.assert_allclose(rec.bearings["elevation"][air], el[air], atol=1e-9)
    np.testing.assert_array_equal(rec.bearings["elevation"][~air], 0.0)


def test_max_range_respected(scene, noise_free):
    noise_free["bearing"] = {"noise": {"kind": "none"}, "max_range": 1.0}
    rec = World(scene([[0, 0, 0], [0.9, 0, 0], [-1.3, 0, 0]], sensors=noise_free)).run()
    assert pairs(rec) == {(0, 1), (1, 0)}


def test_field_of_view_respected(scene, noise_free):
    noise_free["bearing"] = {"noise": {"kind": "none"}, "fov_deg": 90.0}
    # robot 0 looks along +x: sees 1 (ahead), not 2 (behind) or 3 (at 90 deg left)
    rec = World(
        scene([[0, 0, 0], [1, 0.2, 0], [-1, 0, 0], [0, 1, -np.pi / 2]], sensors=noise_free)
    ).run()
    seen = pairs(rec)
    assert (0, 1) in seen and (0, 2) not in seen and (0, 3) not in seen
    assert (3, 0) in seen  # robot 3 faces -y, robot 0 is straight ahead of it
    assert np.all(np.abs(rec.bearings["azimuth"]) <= np.pi / 4 + 1e-12)


def test_line_of_sight_can_be_switched_off(scene, noise_free):
    arena = {"kind": "walls", "walls": [[0.0, -0.5, 0.0, 0.5]]}
    poses = [[-0.5, 0, 0], [0.5, 0, 0]]
    assert len(World(scene(poses, arena=arena, sensors=noise_free)).run().bearings) == 0
    noise_free["bearing"]["line_of_sight"] = False
    rec = World(scene(poses, arena=arena, sensors=noise_free)).run()
    assert pairs(rec) == {(0, 1), (1, 0)}


def test_elevation_of_quadrotor_above_ground_robot(scene):
    rec = World(scene([[0.0, 0.0, 0.7]], quads=[[1.0, 0.0, 0.0]], duration=6.0)).run()
    b = rec.at_tick("bearings", rec.n_ticks - 1)
    up = b[(b["observer"] == 0) & (b["target"] == 1)][0]
    down = b[(b["observer"] == 1) & (b["target"] == 0)][0]
    eye_g = rec.truth[-1, 0, :3] + [0, 0, 0.0075]
    dz = rec.truth[-1, 1, 2] - eye_g[2]
    dxy = np.hypot(*(rec.truth[-1, 1, :2] - eye_g[:2]))
    assert rec.truth[-1, 1, 2] == pytest.approx(1.0, abs=0.02)
    assert up["elevation"] == pytest.approx(np.arctan2(dz, dxy), abs=1e-6)
    assert up["elevation"] > np.deg2rad(40)
    assert down["elevation"] == pytest.approx(-np.arctan2(dz, dxy), abs=2e-3)  # hover tilt
    assert up["azimuth"] == pytest.approx(wrap_angle(-0.7), abs=2e-3)


def test_dropout_and_noise_statistics(scene):
    sensors = {"bearing": {"noise": {"kind": "gaussian", "std_deg": 2.0}, "dropout": 0.3}}
    sensors["bearing"]["max_range"] = 5.0
    sc = scene([[0, 0, 0], [1, 0, 1], [0, 1, 2], [-1, -1, 0]], sensors=sensors, duration=20.0)
    rec = World(sc).run()
    assert len(rec.bearings) / (12 * rec.n_ticks) == pytest.approx(0.7, abs=0.03)
    az, _ = true_bearings(rec)
    err = np.rad2deg(wrap_angle(rec.bearings["azimuth"] - az))
    assert np.std(err) == pytest.approx(2.0, rel=0.05)


def test_uniform_noise_and_outliers(scene):
    sensors = {
        "bearing": {"noise": {"kind": "uniform", "half_width_deg": 1.0}, "outlier_rate": 0.1}
    }
    rec = World(scene([[0, 0, 0], [1, 0, 1], [0, 1, 2]], sensors=sensors, duration=10.0)).run()
    az, _ = true_bearings(rec)
    err = np.abs(np.rad2deg(wrap_angle(rec.bearings["azimuth"] - az)))
    outliers = err > 1.0 + 1e-9
    assert outliers.mean() == pytest.approx(0.1 * (1 - 2 / 360), abs=0.03)


def test_observation_declares_angles_within_their_ranges():
    spec = BearingSensor.observation(BearingSettings(), None)
    assert [(v.key, v.field) for v in spec.values] == [
        ("azimuth", "azimuth"),
        ("elevation", "elevation"),
    ]
    assert spec.mask == "bearing_mask" and not spec.symmetric
    assert (
        spec.values[0].high == pytest.approx(np.pi) and spec.values[1].low == -spec.values[1].high
    )
