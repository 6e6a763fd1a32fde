"""The sensor suite in the MuJoCo world: ray-cast line of sight shared by the sensors, the
mapping of rows per stream, and the tick time on every row."""

import mujoco
import numpy as np

from teamloc.sim.registry import SENSORS
from teamloc.sim.sensing import _ray_mask
from teamloc.sim.world import World


def pairs(rec, tick=-1, stream="bearings"):
    t = rec.n_ticks - 1 if tick == -1 else tick
    b = rec.at_tick(stream, t)
    s = {"bearings": ("observer", "target"), "landmark_bearings": ("observer", "landmark")}
    a, c = s[stream]
    return {(int(i), int(j)) for i, j in zip(b[a], b[c], strict=True)}


def test_measure_gives_every_registered_stream_with_the_tick_time(scene):
    w = World(scene([[0, 0, 0], [1, 0, 1]], quads=[[-1.0, 0.5, 0.0]]))
    w.step(7)
    mujoco.mj_kinematics(w.model, w.data)
    meas = w.sensors.measure(3, w.data, time=1.25)
    assert list(meas) == [cls.stream.name for cls in SENSORS]
    assert len(meas["bearings"]) == 6 and len(meas["landmark_ranges"]) == 0  # off by default
    for name in ("bearings", "ranges"):
        assert np.all(meas[name]["tick"] == 3) and np.all(meas[name]["time"] == 1.25)
    assert w.last_measurement is not None and set(w.last_measurement) == set(meas)


def test_recorded_rows_carry_their_tick_time(scene):
    rec = World(scene([[0, 0, 0], [1, 0, 1], [0, 1, 2]])).run()
    for name in ("bearings", "ranges"):
        rows = getattr(rec, name)
        assert len(rows)
        np.testing.assert_array_equal(rows["time"], rec.times[rows["tick"]])


def test_every_pair_sees_each_other_in_the_open(scene):
    rec = World(scene([[0, 0, 0], [1, 0, 1], [0, 1, 2]])).run()
    assert pairs(rec) == {(i, j) for i in range(3) for j in range(3) if i != j}
    assert len(rec.at_tick("ranges", 0)) == 3  # one two-way range per unordered pair


def test_wall_between_two_robots_blocks_bearing(scene):
    arena = {"kind": "walls", "walls": [[0.0, -0.5, 0.0, 0.5]]}
    rec = World(scene([[-0.5, 0, 0], [0.5, 0, 0], [-0.5, 1.5, 0]], arena=arena)).run()
    seen = pairs(rec)
    assert (0, 1) not in seen and (1, 0) not in seen
    assert (0, 2) in seen and (2, 0) in seen
    assert (1, 2) in seen  # passes above the wall's end


def test_another_robot_occludes(scene):
    rec = World(scene([[-0.6, 0, 0], [0.0, 0, 0], [0.6, 0, 0]])).run()
    seen = pairs(rec)
    assert (0, 2) not in seen and (2, 0) not in seen
    assert {(0, 1), (1, 0), (1, 2), (2, 1)} <= seen


def test_a_robot_hides_a_landmark_behind_it(scene):
    arena = {"kind": "open", "landmarks": [[1.2, 0.0], [0.0, 1.2]]}
    rec = World(scene([[-0.6, 0, 0], [0.3, 0, 0]], arena=arena)).run()
    seen = pairs(rec, stream="landmark_bearings")
    assert (0, 0) not in seen and (1, 0) in seen and (0, 1) in seen


def test_ray_mask_casts_each_unordered_pair_once():
    need_robots = np.array([[0, 1, 0], [0, 0, 0], [1, 1, 0]], dtype=bool)
    need_landmarks = np.array([[1], [0], [1]], dtype=bool)
    mask = _ray_mask(need_robots, need_landmarks)
    # (0, 1) from 0; (2, 0) and (2, 1) asked by robot 2, cast from the lower index.
    expected = np.zeros((3, 4), dtype=bool)
    expected[0, 1] = expected[0, 2] = expected[1, 2] = True
    expected[0, 3] = expected[2, 3] = True
    np.testing.assert_array_equal(mask, expected)


def test_sensors_without_rows_give_one_read_only_empty_array_per_stream(scene):
    w = World(scene([[0, 0, 0], [1, 0, 1]]))  # e-pucks only: the quadrotor odometry is idle
    assert w.sensors["quad_odometry"].idle() and not w.sensors["odometry"].idle()
    w.sensors["quad_odometry"].measure = None  # skipped: never called
    w.step(1)
    first = dict(w.last_measurement)
    w.step(1)
    for name in ("quad_odometry", "landmark_ranges"):  # idle; disabled by default
        rows = w.last_measurement[name]
        assert rows is first[name] and len(rows) == 0 and not rows.flags.writeable
        assert rows.dtype == w.sensors.sensors[name.removesuffix("s")].stream.dtype()
    assert len(w.recording().quad_odometry) == 0
