"""Sensor rows as observation arrays, from the registry's declarations."""

import numpy as np
import pytest

from teamloc.envs.observation import MutualBearingGraph, SensorObservation, mutual_bearing_edges
from teamloc.envs.rewards import connected_component_count, mutual_edges
from teamloc.sim.scenario import load_scenario
from teamloc.sim.world import World

SCENARIO = {
    "seed": 4,
    "duration": 1.0,
    "physics_dt": 0.01,
    "control_rate": 20.0,
    "arena": {"kind": "open", "size": [3.0, 3.0], "landmarks": [[1.2, 0.0], [0.0, 1.2]]},
    "robots": [
        {"kind": "epuck", "count": 3, "poses": [[0, 0, 0], [0.8, 0.2, 1], [-0.6, -0.6, 2]]},
        {"kind": "quadrotor", "count": 1, "poses": [[0.5, -1.0, 0]], "altitude": 0.8},
    ],
    "sensors": {"range": {"max_range": 1.0}, "landmark_range": {"enabled": True}},
}


@pytest.fixture(scope="module")
def world():
    w = World(SCENARIO)
    w.step(15)
    return w


def test_keys_follow_the_enabled_sensors():
    sc = load_scenario(SCENARIO)
    keys = set(SensorObservation(sc).spaces())
    assert keys == {
        "azimuth",
        "elevation",
        "bearing_mask",
        "range",
        "range_mask",
        "landmark_azimuth",
        "landmark_elevation",
        "landmark_mask",
        "landmark_range",
        "landmark_range_mask",
        "odometry",
    }
    off = load_scenario({**SCENARIO, "sensors": {"range": {"enabled": False}}})
    keys = set(SensorObservation(off).spaces())
    assert "range" not in keys and "landmark_range" not in keys and "azimuth" in keys
    bare = load_scenario({**SCENARIO, "arena": {"kind": "open", "size": [3.0, 3.0]}})
    assert not any(k.startswith("landmark") for k in SensorObservation(bare).spaces())


def test_arrays_are_the_rows_of_the_tick(world):
    sensing = SensorObservation(world.scenario)
    meas = world.last_measurement
    obs = sensing.observe(meas)
    spaces = sensing.spaces()
    for key, space in spaces.items():
        assert space.contains(obs[key]), key
    b = meas["bearings"]
    az = np.zeros((4, 4), np.float32)
    az[b["observer"], b["target"]] = b["azimuth"]
    np.testing.assert_array_equal(obs["azimuth"], az)
    assert obs["bearing_mask"].sum() == len(b) and obs["elevation"][:3, :3].max() == 0
    r = meas["ranges"]
    assert obs["range_mask"].sum() == 2 * len(r)  # two-way: both directions
    np.testing.assert_array_equal(obs["range"][r["j"], r["i"]], r["range"].astype(np.float32))
    lr = meas["landmark_ranges"]
    assert len(lr) and obs["landmark_range_mask"].sum() == len(lr)
    np.testing.assert_array_equal(
        obs["landmark_range"][lr["observer"], lr["landmark"]], lr["range"].astype(np.float32)
    )
    odo = np.zeros((4, 4), np.float32)
    odo[:3, [0, 1, 3]] = world.wheels.pose
    odo[3] = world.quad_odo.pose
    np.testing.assert_array_equal(obs["odometry"], odo)


def test_values_are_clipped_to_their_bounds(world):
    sensing = SensorObservation(world.scenario)
    meas = dict(world.last_measurement)
    far = meas["ranges"].copy()
    far["range"] = 50.0
    meas["ranges"] = far
    high = sensing.spaces()["range"].high.max()
    obs = sensing.observe(meas)
    assert len(far) and obs["range"][far["i"], far["j"]].max() == high


def test_mutual_edges_match_the_reward_helper(world):
    b = world.last_measurement["bearings"]
    mask = np.zeros((4, 4), bool)
    mask[b["observer"], b["target"]] = True
    edges = mutual_bearing_edges(4, b)
    np.testing.assert_array_equal(edges, mutual_edges(mask))
    assert edges.dtype == np.int64 and len(edges) > 0


def test_the_graph_buffers_give_the_helpers_edges_and_components(world):
    graph = MutualBearingGraph(4)
    b = world.last_measurement["bearings"]
    for rows in (b, b[:0], b[::-1], b[: len(b) // 2], b):  # reused buffers, each tick afresh
        edges, components = graph.update(rows)
        expected = mutual_bearing_edges(4, rows)
        np.testing.assert_array_equal(edges, expected)
        assert components == connected_component_count(4, expected)
        assert type(components) is int


def test_the_graph_of_the_bearing_mask_is_the_graph_of_the_rows(world):
    sc = load_scenario(SCENARIO)
    sensing = SensorObservation(sc)
    key = sensing.mask_of("bearings")
    assert key == "bearing_mask" and sensing.mask_of("ranges") is None  # ranges: mirrored
    graph, from_rows = MutualBearingGraph(4), MutualBearingGraph(4)
    b = world.last_measurement["bearings"]
    for rows in (b, b[:0], b[::-1], b[: len(b) // 2], b):
        meas = {**world.last_measurement, "bearings": rows}
        mask = sensing.observe(meas)[key]
        m, components = graph.update_from_mask(mask)
        edges, expected = from_rows.update(rows)
        np.testing.assert_array_equal(graph.edges(), edges)
        assert components == expected and type(m) is int and type(components) is int
        filled = MutualBearingGraph(4)  # by observe, in the same call as the mask
        sensing.observe(meas, filled)
        assert filled.counts == (m, components) == from_rows.counts
        np.testing.assert_array_equal(filled.edges(), edges)


def test_a_pair_observation_has_one_or_two_values():
    from teamloc.envs.observation import _PairPart
    from teamloc.sim.sensors.base import ObsValue, PairObservation

    three = PairObservation(tuple(ObsValue(k, k, 0.0, 1.0) for k in "abc"), mask="m")
    with pytest.raises(ValueError, match="'m': one or two values"):
        _PairPart.of("bearings", three, ("observer", "target"), (2, 2))


def test_rows_read_by_position_fill_like_field_views(world, monkeypatch):
    from teamloc.envs import observation

    sc = load_scenario(SCENARIO)
    by_position = SensorObservation(sc)
    monkeypatch.setattr(observation, "_reads_trailing", lambda layout, fields: False)
    by_views = SensorObservation(sc)
    # odometry (x, y, theta) and quad_odometry (x, y, z, yaw): their rows' trailing floats
    assert all(src[1] is None for src in by_position._row_plans[0][3])
    assert all(src[1] is not None for src in by_views._row_plans[0][3])
    meas = world.last_measurement
    assert len(meas["odometry"]) and len(meas["quad_odometry"])
    a, b = by_position.observe(meas)["odometry"], by_views.observe(meas)["odometry"]
    assert a.dtype == b.dtype == np.float32
    np.testing.assert_array_equal(a, b)


def test_only_trailing_float_fields_after_the_robot_are_read_by_position():
    from teamloc.envs.observation import _reads_trailing

    layout = (("tick", np.int32), ("robot", np.int16), ("n", np.int32), ("x", np.float64))
    assert _reads_trailing(layout, ("x",))
    assert not _reads_trailing(layout, ("n", "x"))  # an integer field
    assert not _reads_trailing((("tick", np.int32), ("x", np.float64)), ("x",))  # no robot
    many = layout + tuple((f"v{k}", np.float64) for k in range(4))
    assert not _reads_trailing(many, ("x", "v0", "v1", "v2", "v3"))  # more than four
