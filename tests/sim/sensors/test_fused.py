"""The shipped sensors' rows in one compiled call (teamloc.sim.sensors.fused) against the suite's
sensor-by-sensor path: the same bytes tick by tick, blocks renewed without touching rows
already handed out, rows that cannot be made writeable, and the fallback where it must."""

import copy

import numpy as np
import pytest

import teamloc.sim.sensing as sensing
import teamloc.sim.sensors.fused as fused
from teamloc.sim.world import World

BASE = {
    "seed": 11,
    "duration": 1.5,
    "arena": {"kind": "pillars", "size": [4.0, 4.0], "landmarks": [[0, 1.5], [1.5, 0]]},
    "robots": [
        {"kind": "epuck", "count": 5, "motion": "random_waypoints"},
        {"kind": "quadrotor", "count": 2, "motion": "random_waypoints"},
    ],
    "sensors": {
        "bearing": {"dropout": 0.2, "outlier_rate": 0.1},
        "range": {"dropout": 0.3, "bias": 0.05},
        "landmark_range": {"enabled": True, "dropout": 0.1},
        "odometry": {"tick_noise_std": 0.7, "radius_error_std": 0.01},
        "quad_odometry": {"velocity_bias_walk": 0.05},
    },
}


def variant(**changes):
    sc = copy.deepcopy(BASE)
    for section, settings in changes.items():
        if section == "robots":
            sc["robots"] = settings
        else:
            sc["sensors"].setdefault(section, {}).update(settings)
    return sc


VARIANTS = {
    "all": BASE,
    "odometry off": variant(odometry={"enabled": False}),
    "quad odometry off": variant(quad_odometry={"enabled": False}),
    "pairs off": variant(
        bearing={"enabled": False},
        range={"enabled": False},
        landmark_bearing={"enabled": False},
        landmark_range={"enabled": False},
    ),
    "no quadrotors": variant(robots=[{"kind": "epuck", "count": 4}]),
    "no e-pucks": variant(robots=[{"kind": "quadrotor", "count": 3}]),
    # The event loop makes the rows inside its compiled call with the analytic backend; with
    # the mujoco one, Python calls the same kernel after the cast.
    "mujoco backend": {**BASE, "sensors": {**BASE["sensors"], "line_of_sight_backend": "mujoco"}},
}


def ticks(world):
    """Each tick's rows, as bytes by stream, and the recording."""
    seen = []
    while not world.done:
        world.step(1)
        seen.append({k: v.tobytes() for k, v in world.last_measurement.items()})
    return seen, world.recording()


@pytest.mark.parametrize("name", VARIANTS)
def test_fused_rows_are_the_sensor_by_sensor_rows(name, monkeypatch):
    sc = VARIANTS[name]
    one = World(sc)
    one.step(0)
    assert one.sensors._tick_rows is not None
    assert (one._sense_args is None) == (name == "mujoco backend")
    a, rec_a = ticks(one)
    monkeypatch.setattr(sensing, "fusable", lambda *args: False)
    other = World(sc)
    other.step(0)
    assert other.sensors._tick_rows is None
    b, rec_b = ticks(other)
    assert a == b
    assert rec_a.equals(rec_b)
    for key, value in rec_a.arrays().items():
        assert value.tobytes() == rec_b.arrays()[key].tobytes(), key


def test_renewed_blocks_leave_the_rows_handed_out_alone(monkeypatch):
    reference, _ = ticks(World(BASE))
    monkeypatch.setattr(fused, "_BLOCK_TICKS", 1)
    monkeypatch.setattr(fused, "_BLOCK_BYTES", 1)  # a block of one tick's room: renewed often
    world = World(BASE)
    kept = []
    while not world.done:
        world.step(1)
        kept.append(world.last_measurement)
    assert [{k: v.tobytes() for k, v in m.items()} for m in kept] == reference
    assert world.recording().equals(World(BASE).run())


def test_the_loop_records_its_ticks_without_python_and_a_copy_goes_on_alike():
    world = World(BASE)
    assert world._packed_loop()[3]  # the ticks are recorded from the loop's blocks
    calls = []
    sense = world._sense
    world._sense = lambda prepared=False: calls.append(prepared) or sense(prepared)
    world.step(20)
    assert calls == [] and world.tick > 5
    del world._sense
    twin = copy.deepcopy(world)  # the recorded spans go to the buffers first
    reference = World(BASE).run()
    assert world.run().equals(reference)
    assert twin.run().equals(reference)


def test_rows_measured_outside_the_world_are_not_recorded():
    world = World(BASE)
    while not world.done:
        world.step(2)
        world.sensors.measure(999, world.data)  # e.g. a probe of the current geometry
    rec = world.recording()
    assert len(rec.bearings) and len(rec.odometry)
    for name in ("bearings", "ranges", "landmark_bearings", "odometry", "quad_odometry"):
        rows = getattr(rec, name)
        assert not (rows["tick"] == 999).any(), name
        assert np.all(np.diff(rows["tick"]) >= 0), name
    assert len(rec.times) == world.tick == len(rec.truth)


def test_rows_cannot_be_made_writeable():
    world = World(BASE)
    world.step(3)
    assert world.sensors._tick_rows is not None
    for name, rows in world.last_measurement.items():
        with pytest.raises(ValueError):
            rows.flags.writeable = True
        assert not rows.flags.writeable, name


def test_an_overridden_sensor_takes_the_sensor_by_sensor_path():
    world = World(BASE)
    odometry = world.sensors["odometry"]
    calls = []

    def measure(frame, real=odometry.measure):
        calls.append(frame.tick)
        return real(frame)

    odometry.measure = measure
    world.step(10)
    assert world.sensors._tick_rows is None
    assert world.tick > 2 and calls == list(range(world.tick))
    assert np.all(world.last_measurement["odometry"]["tick"] == world.tick - 1)
