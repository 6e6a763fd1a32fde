"""Kinematics, quadrotor control, the event clock, the recording and determinism of the
simulated world."""

import copy

import mujoco
import numpy as np
import pytest

from teamloc.geometry import wrap_angle
from teamloc.models.scene import EPUCK_WHEEL_RADIUS, EPUCK_WHEEL_SEPARATION
from teamloc.sim.recording import stream_dtype
from teamloc.sim.world import World, _Buffer


def one_epuck(duration=10.0, **extra):
    return {
        "seed": 1,
        "duration": duration,
        "arena": {"kind": "open", "size": [6.0, 6.0]},
        "robots": [{"kind": "epuck", "count": 1, "poses": [[0.0, 0.0, 0.3]], **extra}],
    }


def drive(world, wheels, periods):
    world.command(wheels=np.array([wheels], dtype=float))
    world.step(periods)


@pytest.mark.parametrize("wheels", [(3.0, 3.0), (6.0, 6.0), (-2.0, 4.0), (1.0, 5.5)])
def test_wheel_speeds_give_forward_speed_and_spin_rate(wheels):
    w = World(one_epuck())
    drive(w, wheels, 50)  # 1 s to reach the commanded wheel speeds
    p0, t0 = w.planar_poses()[0].copy(), w.time
    yaws = [p0[2]]
    for _ in range(100):
        drive(w, wheels, 1)
        yaws.append(w.planar_poses()[0, 2])
    p1, dt = w.planar_poses()[0], w.time - t0
    wl, wr = wheels
    v_expected = 0.5 * (wl + wr) * EPUCK_WHEEL_RADIUS
    spin_expected = (wr - wl) * EPUCK_WHEEL_RADIUS / EPUCK_WHEEL_SEPARATION
    spin = (np.unwrap(yaws)[-1] - yaws[0]) / dt
    assert spin == pytest.approx(spin_expected, rel=0.05, abs=1e-3)
    # Forward speed along the arc: chord length over an arc of angle a is 2 R sin(a/2).
    a = spin * dt
    chord = np.hypot(*(p1[:2] - p0[:2]))
    arc = chord if abs(a) < 1e-6 else chord * (a / 2) / np.sin(a / 2)
    if abs(v_expected) > 1e-9 and abs(a) < 2 * np.pi:
        assert arc / dt == pytest.approx(abs(v_expected), rel=0.03)


def test_robot_cannot_drive_through_a_wall():
    sc = one_epuck(duration=6.0)
    sc["arena"] = {"kind": "walls", "size": [6.0, 6.0], "walls": [[0.3, -1.0, 0.3, 1.0]]}
    sc["robots"][0]["poses"] = [[0.0, 0.0, 0.0]]
    w = World(sc)
    drive(w, (6.0, 6.0), 300)
    x = w.planar_poses()[0, 0]
    assert x < 0.3 - 0.01 - 0.035 + 0.005  # chassis stops at the wall face


def quad(motion="hover", **extra):
    return {
        "seed": 2,
        "duration": 20.0,
        "arena": {"kind": "open"},
        "robots": [
            {
                "kind": "quadrotor",
                "count": 1,
                "poses": [[0.5, 0.2, 0.3]],
                "altitude": 1.0,
                "motion": motion,
                **extra,
            }
        ],
    }


def test_quadrotor_takes_off_and_hovers():
    rec = World(quad()).run()
    hover = rec.times >= 8.0  # 10 s of hover after take-off and settling
    err = np.linalg.norm(rec.truth[hover, 0, :3] - [0.5, 0.2, 1.0], axis=1)
    assert err.max() < 0.02
    tilt = 2 * np.arccos(np.clip(np.abs(rec.truth[:, 0, 3]), 0, 1))  # includes yaw
    yaw_err = np.abs(wrap_angle(rec.yaw()[:, 0] - 0.3))
    assert np.all(tilt < np.deg2rad(30)) and yaw_err.max() < np.deg2rad(2)


def test_quadrotor_tracks_waypoints():
    wps = [[1.0, 0.0], [1.0, 1.0, 1.5], [-1.0, 1.0]]
    rec = World(quad("waypoints", loop=False, waypoints=wps)).run()
    pos = rec.truth[:, 0, :3]
    for wp in ([1.0, 0.0, 1.0], [1.0, 1.0, 1.5], [-1.0, 1.0, 1.0]):
        assert np.linalg.norm(pos - wp, axis=1).min() < 0.06
    np.testing.assert_allclose(pos[-1], [-1.0, 1.0, 1.0], atol=0.02)
    assert np.all(pos[:, 2] < 1.6)


def test_static_quadrotor_stays_on_the_floor():
    rec = World(quad("static")).run()
    assert np.all(rec.truth[:, 0, 2] < 0.02)


def test_formation_holds_offset_to_leader():
    sc = {
        "seed": 3,
        "duration": 25.0,
        "arena": {"kind": "open", "size": [5.0, 5.0]},
        "robots": [
            {
                "kind": "epuck",
                "count": 1,
                "poses": [[-1.0, 0.0, 0.0]],
                "motion": "waypoints",
                "waypoints": [[1.0, 0.0]],
                "loop": False,
            },
            {
                "kind": "epuck",
                "count": 1,
                "poses": [[-1.5, 0.4, 0.0]],
                "motion": "formation",
                "leader": 0,
                "offsets": [[-0.3, 0.3]],
            },
        ],
    }
    rec = World(sc).run()
    lead, fol = rec.truth[-1, 0, :2], rec.truth[-1, 1, :2]
    np.testing.assert_allclose(fol - lead, [-0.3, 0.3], atol=0.03)


def test_same_seed_same_bytes():
    sc = {
        "seed": 11,
        "duration": 3.0,
        "arena": {"kind": "pillars", "landmarks": [[0, 1.5]]},
        "robots": [
            {"kind": "epuck", "count": 4, "motion": "random_waypoints"},
            {"kind": "quadrotor", "count": 1, "motion": "random_waypoints"},
        ],
    }
    a, b = World(sc).run(), World(sc).run()
    assert a.equals(b)
    w = World(dict(sc, seed=12))
    assert not w.run().equals(a)


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_buffer_chunks_join_to_the_rows_appended(precision):
    # Batches of every size, some larger than a chunk, some empty, in the float64 layout
    # (cast to the buffer's field by field): the chunked storage gives the rows appended.
    rng = np.random.default_rng(3)
    src = stream_dtype("bearings")
    buf = _Buffer(
        stream_dtype("bearings", precision), chunk_bytes=7 * stream_dtype("bearings").itemsize
    )
    assert buf.chunk_rows == (7 if precision == "float64" else 10)
    batches = []
    for k in [0, 1, 3, 6, 7, 8, 0, 13, 2, 21, 5, 1, 30]:
        rows = np.zeros(k, dtype=src)
        for field in src.names:
            rows[field] = rng.integers(0, 1000, k) if src[field].kind == "i" else rng.random(k)
        batches.append(rows)
        buf.extend(rows)
    want = np.concatenate(batches).astype(stream_dtype("bearings", precision))
    got = buf.array()
    assert got.dtype == want.dtype and got.tobytes() == want.tobytes()
    assert buf.n == len(want) and len(buf._chunks) == -(-len(want) // buf.chunk_rows) > 9
    got[:] = np.zeros(1, dtype=got.dtype)  # a copy: the buffer keeps its rows
    taken = buf.take()
    assert taken.tobytes() == want.tobytes()
    # handed over, not copied: the array is the buffer's only storage; then copies
    assert len(buf._chunks) == 1 and buf._chunks[0] is taken
    again = buf.take()
    assert again.tobytes() == want.tobytes() and not np.shares_memory(again, taken)
    more = np.ones(4, dtype=src)
    buf.extend(more)  # later rows go to a new chunk: the taken array is never written
    assert taken.tobytes() == want.tobytes()
    assert buf.array().tobytes() == np.concatenate([want, more.astype(want.dtype)]).tobytes()
    empty = _Buffer(stream_dtype("ranges", precision))
    assert empty.take().dtype == stream_dtype("ranges", precision) and len(empty.take()) == 0


def test_buffer_byte_copies_rows_of_its_layout_and_copies_keep_their_own_chunks():
    # Rows of the buffer's own layout that fit in the last chunk are one byte copy into a
    # cached view of it; a copy of the buffer must write its own chunk, not the original's.
    dt = stream_dtype("ranges")
    buf = _Buffer(dt, chunk_bytes=5 * dt.itemsize)
    rows = np.zeros(3, dtype=dt)
    rows["range"] = [1.0, 2.0, 3.0]
    buf.extend(rows)
    twin = copy.deepcopy(buf)
    buf.extend(rows[:2])
    twin.extend(rows[2:])
    assert buf.array()["range"].tolist() == [1.0, 2.0, 3.0, 1.0, 2.0]
    assert twin.array()["range"].tolist() == [1.0, 2.0, 3.0, 3.0]
    buf.extend(rows)  # past the chunk: split, field by field
    assert buf.array()["range"].tolist() == [1.0, 2.0, 3.0, 1.0, 2.0, 1.0, 2.0, 3.0]


def test_a_finished_world_hands_its_streams_over():
    sc = {
        "seed": 4,
        "duration": 1.0,
        "arena": {"kind": "open", "size": [3.0, 3.0], "landmarks": [[0, 1.0]]},
        "robots": [
            {"kind": "epuck", "count": 3, "poses": [[0, 0, 0], [0.5, 0, 3.1], [0, 0.5, -1.6]]},
            {"kind": "quadrotor", "count": 1, "altitude": 0.5},
        ],
    }
    w = World(sc)
    w.step(5)
    early = w.recording()  # mid-run: copies, the buffers go on filling
    assert len(early.bearings) and not np.shares_memory(
        early.bearings, w._buffers["bearings"]._chunks[0]
    )
    rec = w.run()
    assert rec.n_ticks == 21 and len(rec.bearings) > len(early.bearings)
    for name, buf in w._buffers.items():
        arr = getattr(rec, name)
        assert len(arr) == 0 or (len(buf._chunks) == 1 and buf._chunks[0] is arr), name
    assert w._truth.n == 21 and w._truth._chunks[0] is rec.truth  # the poses too
    again = w.recording()  # another call once done: equal copies
    assert again.equals(rec) and not np.shares_memory(again.bearings, rec.bearings)
    assert not np.shares_memory(again.truth, rec.truth)
    np.testing.assert_array_equal(rec.bearings[: len(early.bearings)], early.bearings)


def test_reset_replays_the_run():
    sc = one_epuck(duration=2.0, motion="random_waypoints")
    w = World(sc)
    a = w.run()
    w.reset()
    assert w.run().equals(a)


def test_tick_times_cover_the_duration():
    sc = one_epuck(duration=1.0)
    rec = World(sc).run()
    np.testing.assert_allclose(rec.times, np.arange(21) * 0.05, atol=1e-12)


def test_last_measurement_is_the_tick_rows_by_stream():
    w = World(one_epuck(duration=1.0))
    w.step(3)
    meas = w.last_measurement
    assert set(meas) >= {"bearings", "ranges", "landmark_bearings", "odometry"}
    odo = meas["odometry"]
    assert odo["tick"][0] == w.tick - 1
    np.testing.assert_array_equal(odo["x"], w.wheels.pose[:, 0])
    rec = w.recording()
    assert rec.n_ticks == w.tick and rec.odometry[-1].tobytes() == odo[-1].tobytes()
    assert w.quad_odo is w.sensors["quad_odometry"]


def test_save_xml_round_trips(tmp_path):
    # mj_saveLastXML only saves a model loaded from XML; World.save_xml writes the MjSpec.
    sc = {
        "seed": 2,
        "duration": 1.0,
        "arena": {"kind": "pillars", "size": [3.0, 3.0], "n_pillars": 2, "landmarks": [[0, 1.4]]},
        "robots": [
            {"kind": "epuck", "count": 2, "motion": "random_waypoints"},
            {"kind": "quadrotor", "count": 1, "altitude": 0.8},
        ],
    }
    w = World(sc)
    with pytest.raises(Exception, match="XML"):
        mujoco.mj_saveLastXML(str(tmp_path / "last.xml"), w.model)
    path = w.save_xml(tmp_path / "out" / "scene.xml")
    assert path == tmp_path / "out" / "scene.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    a = w.model
    for attr in ("nbody", "ngeom", "njnt", "nq", "nu", "nsite", "ncam", "nlight"):
        assert getattr(m, attr) == getattr(a, attr), attr
    assert [m.geom(g).name for g in range(m.ngeom)] == [a.geom(g).name for g in range(a.ngeom)]
    np.testing.assert_array_equal(m.geom_group, a.geom_group)
    # One physics step from the same state and commands: equal to the XML's number format.
    d0, d1 = w.data, mujoco.MjData(m)
    w.step(4)  # a moving state: e-pucks driving, the quadrotor taking off
    d1.qpos[:], d1.qvel[:], d1.ctrl[:] = d0.qpos, d0.qvel, d0.ctrl
    d1.time = d0.time
    mujoco.mj_step(a, d0)
    mujoco.mj_step(m, d1)
    np.testing.assert_allclose(d1.qpos, d0.qpos, atol=1e-9)
    np.testing.assert_allclose(d1.qvel, d0.qvel, atol=1e-6)


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_extend_many_stores_the_rows_and_chunks_of_extend_one_by_one(precision):
    # Groups of batches (read-only ones too, as staged ticks are) of the buffer's layout or
    # not, filling chunks exactly, crossing their ends, larger than a chunk, strided.
    rng = np.random.default_rng(5)
    dt = stream_dtype("bearings", precision)
    one, many = (_Buffer(dt, chunk_bytes=9 * dt.itemsize) for _ in range(2))
    for group in ([2, 3, 4], [0, 5], [9], [1, 1], [20, 3], [], [4, 4, 4], [3, -6, 2]):
        parts = []
        for k in group:
            rows = np.zeros(
                abs(k), dtype=stream_dtype("bearings", precision if k % 2 else "float64")
            )
            rows["azimuth"] = rng.random(abs(k))
            rows = rows[::2] if k < 0 else rows  # every other row: not C-contiguous
            rows.flags.writeable = False
            parts.append(rows)
            one.extend(rows)
        many.extend_many(parts)
    assert many.n == one.n and len(many._chunks) == len(one._chunks)
    assert many.array().tobytes() == one.array().tobytes()


# --- the outside tester's findings on the compiled loop --------------------------------------
TEAM = {
    "seed": 4,
    "duration": 5.0,
    "robots": [{"kind": "epuck", "count": 4}, {"kind": "quadrotor", "count": 1}],
}


def _same(a, b):
    return a.equals(b)


def test_changing_last_measurement_does_not_change_the_recording():
    reference = World(TEAM).run()
    world, seen = World(TEAM), None
    while not world.done:
        world.step(1)
        m = world.last_measurement
        if m is None or m is seen:  # no tick in this control period
            continue
        seen = m
        with pytest.raises(ValueError):
            m["odometry"].flags.writeable = True
        m["bearings"] = m["bearings"][:1]  # a user filtering rows for their own use
        m.pop("odometry")  # or consuming them
    assert _same(world.recording(), reference)


def test_an_error_in_a_mujoco_callback_is_an_exception():
    world = World(TEAM)

    def control(model, data):
        raise RuntimeError("from the callback")

    mujoco.set_mjcb_control(control)
    try:
        with pytest.raises(RuntimeError, match="from the callback"):
            world.step(1)
    finally:
        mujoco.set_mjcb_control(None)
    world.reset()
    assert _same(world.run(), World(TEAM).run())  # the compiled loop again


@pytest.mark.parametrize(
    "count, error", [(2.5, TypeError), (np.float64(2.0), TypeError), (-1, ValueError)]
)
def test_step_takes_a_whole_number_of_periods(count, error):
    world = World(TEAM)
    with pytest.raises(error, match="integer" if error is TypeError else "control_periods"):
        world.step(count)
    assert world.step_index == 0
    world.step(np.int64(2))
    assert world.step_index == 2 * world.steps_per_control


def test_a_world_pickles_and_copies_mid_run():
    import pickle

    world = World(TEAM)
    world.step(7)
    twins = [copy.deepcopy(world), pickle.loads(pickle.dumps(world))]
    reference = world.run()
    for twin in twins:
        assert _same(twin.run(), reference)
        assert twin.spec is not None


def test_a_short_run_does_not_keep_its_buffers_chunks():
    rec = World(dict(TEAM, duration=1.0)).run()
    for name, rows in rec.streams.items():
        base = rows if rows.base is None else rows.base
        assert base.nbytes < _Buffer.CHUNK_BYTES // 2, name
