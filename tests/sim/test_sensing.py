"""Ray-cast sensing against the geometric truth."""

import numpy as np
import pytest

from teamloc.geometry import wrap_angle
from teamloc.sim.analysis import true_bearings, true_landmark_bearings, true_ranges
from teamloc.sim.world import World

NOISE_FREE = {
    "bearing": {"noise": {"kind": "none"}, "max_range": 10.0},
    "range": {"noise_std": 0.0, "max_range": 10.0},
    "landmark_bearing": {"noise": {"kind": "none"}},
}


def scene(poses, arena=None, sensors=None, quads=None, duration=0.5):
    robots = [{"kind": "epuck", "count": len(poses), "poses": poses}]
    if quads:
        robots.append({"kind": "quadrotor", "count": len(quads), "poses": quads, "altitude": 1.0})
    return {
        "seed": 5,
        "duration": duration,
        "arena": arena or {"kind": "open", "size": [4.0, 4.0]},
        "robots": robots,
        "sensors": sensors or NOISE_FREE,
    }


def pairs(rec, tick=-1):
    t = rec.n_ticks - 1 if tick == -1 else tick
    b = rec.at_tick("bearings", t)
    return {(int(i), int(j)) for i, j in zip(b["observer"], b["target"], strict=True)}


def test_noise_free_measurements_equal_geometry():
    sc = scene(
        [[0, 0, 0.4], [1.0, 0.3, -2.0], [-0.7, 1.1, 3.1], [0.2, -1.3, 1.0]],
        arena={"kind": "open", "landmarks": [[1.5, 1.5], [-1.5, -1.2, 0.5]]},
        quads=[[-1.0, -1.0, 0.0]],
        duration=4.0,
    )
    sc["robots"][0]["motion"] = "random_waypoints"
    rec = World(sc).run()
    assert len(rec.bearings) > 100 and len(rec.landmark_bearings) > 50
    az, el = true_bearings(rec)
    np.testing.assert_allclose(wrap_angle(rec.bearings["azimuth"] - az), 0, atol=1e-9)
    air = np.isin(rec.bearings["observer"], [4]) | np.isin(rec.bearings["target"], [4])
    assert air.any()
    np.testing.assert_allclose(rec.bearings["elevation"][air], el[air], atol=1e-9)
    np.testing.assert_array_equal(rec.bearings["elevation"][~air], 0.0)
    np.testing.assert_allclose(rec.ranges["range"], true_ranges(rec), atol=1e-9)
    laz, _ = true_landmark_bearings(rec)
    np.testing.assert_allclose(wrap_angle(rec.landmark_bearings["azimuth"] - laz), 0, atol=1e-9)


def test_every_pair_sees_each_other_in_the_open():
    rec = World(scene([[0, 0, 0], [1, 0, 1], [0, 1, 2]])).run()
    assert pairs(rec) == {(i, j) for i in range(3) for j in range(3) if i != j}
    assert len(rec.at_tick("ranges", 0)) == 3  # one two-way range per unordered pair


def test_wall_between_two_robots_blocks_bearing():
    arena = {"kind": "walls", "walls": [[0.0, -0.5, 0.0, 0.5]]}
    rec = World(scene([[-0.5, 0, 0], [0.5, 0, 0], [-0.5, 1.5, 0]], arena=arena)).run()
    seen = pairs(rec)
    assert (0, 1) not in seen and (1, 0) not in seen
    assert (0, 2) in seen and (2, 0) in seen
    assert (1, 2) in seen  # passes above the wall's end


def test_range_sensor_line_of_sight_option():
    arena = {"kind": "walls", "walls": [[0.0, -0.5, 0.0, 0.5]]}
    sensors = {**NOISE_FREE, "range": {"noise_std": 0.0, "line_of_sight": True}}
    rec = World(scene([[-0.5, 0, 0], [0.5, 0, 0]], arena=arena, sensors=sensors)).run()
    assert len(rec.ranges) == 0
    rec = World(scene([[-0.5, 0, 0], [0.5, 0, 0]], arena=arena)).run()
    assert len(rec.ranges) == rec.n_ticks  # through-wall UWB by default


def test_another_robot_occludes():
    rec = World(scene([[-0.6, 0, 0], [0.0, 0, 0], [0.6, 0, 0]])).run()
    seen = pairs(rec)
    assert (0, 2) not in seen and (2, 0) not in seen
    assert {(0, 1), (1, 0), (1, 2), (2, 1)} <= seen


def test_pillar_occludes_landmark():
    arena = {"kind": "pillars", "pillars": [[0.0, 0.0, 0.15]], "landmarks": [[0.8, 0.0], [0, 1]]}
    rec = World(scene([[-0.8, 0, 0]], arena=arena)).run()
    assert set(rec.landmark_bearings["landmark"].tolist()) == {1}


def test_max_range_respected():
    sensors = {
        **NOISE_FREE,
        "bearing": {"noise": {"kind": "none"}, "max_range": 1.0},
        "range": {"noise_std": 0.0, "max_range": 1.5},
    }
    rec = World(scene([[0, 0, 0], [0.9, 0, 0], [-1.3, 0, 0]], sensors=sensors)).run()
    assert pairs(rec) == {(0, 1), (1, 0)}
    r = rec.at_tick("ranges", 0)
    assert {(int(a), int(b)) for a, b in zip(r["i"], r["j"], strict=True)} == {(0, 1), (0, 2)}


def test_field_of_view_respected():
    sensors = {**NOISE_FREE, "bearing": {"noise": {"kind": "none"}, "fov_deg": 90.0}}
    # robot 0 looks along +x: sees 1 (ahead), not 2 (behind) or 3 (at 90 deg left)
    rec = World(
        scene([[0, 0, 0], [1, 0.2, 0], [-1, 0, 0], [0, 1, -np.pi / 2]], sensors=sensors)
    ).run()
    seen = pairs(rec)
    assert (0, 1) in seen and (0, 2) not in seen and (0, 3) not in seen
    assert (3, 0) in seen  # robot 3 faces -y, robot 0 is straight ahead of it
    assert np.all(np.abs(rec.bearings["azimuth"]) <= np.pi / 4 + 1e-12)


def test_elevation_of_quadrotor_above_ground_robot():
    sc = scene([[0.0, 0.0, 0.7]], quads=[[1.0, 0.0, 0.0]], duration=6.0)
    rec = World(sc).run()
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


def test_dropout_and_noise_statistics():
    sensors = {
        "bearing": {
            "noise": {"kind": "gaussian", "std_deg": 2.0},
            "dropout": 0.3,
            "max_range": 5.0,
        },
        "range": {"noise_std": 0.05, "bias": 0.1},
    }
    sc = scene([[0, 0, 0], [1, 0, 1], [0, 1, 2], [-1, -1, 0]], sensors=sensors, duration=20.0)
    rec = World(sc).run()
    expected = 12 * rec.n_ticks
    assert len(rec.bearings) / expected == pytest.approx(0.7, abs=0.03)
    az, _ = true_bearings(rec)
    err = np.rad2deg(wrap_angle(rec.bearings["azimuth"] - az))
    assert np.std(err) == pytest.approx(2.0, rel=0.05)
    res = rec.ranges["range"] - true_ranges(rec)
    assert np.mean(res) == pytest.approx(0.1, abs=0.005)
    assert np.std(res) == pytest.approx(0.05, rel=0.05)


def test_uniform_noise_and_outliers():
    sensors = {
        "bearing": {"noise": {"kind": "uniform", "half_width_deg": 1.0}, "outlier_rate": 0.1}
    }
    rec = World(scene([[0, 0, 0], [1, 0, 1], [0, 1, 2]], sensors=sensors, duration=10.0)).run()
    az, _ = true_bearings(rec)
    err = np.abs(np.rad2deg(wrap_angle(rec.bearings["azimuth"] - az)))
    outliers = err > 1.0 + 1e-9
    assert outliers.mean() == pytest.approx(0.1 * (1 - 2 / 360), abs=0.03)
