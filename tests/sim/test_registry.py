"""The registry: one list of sensors, one map of streams, generators spawned append-only."""

import numpy as np
import pytest

from teamloc.sim.registry import SEED_STREAMS, SENSORS, STREAMS, sensor
from teamloc.sim.scenario import seed_streams
from teamloc.sim.sensors.base import PairSensor, Sensor


def test_sensors_declare_everything_once():
    sections = [cls.section for cls in SENSORS]
    assert sections == [
        "bearing",
        "range",
        "landmark_bearing",
        "odometry",
        "quad_odometry",
        "landmark_range",
    ]
    for cls in SENSORS:
        assert issubclass(cls, Sensor)
        assert STREAMS[cls.stream.name] is cls.stream
        assert cls.seed_stream in SEED_STREAMS
        defaults = cls.settings()
        assert isinstance(defaults.enabled, bool)
        if issubclass(cls, PairSensor):
            assert cls.targets in ("robots", "landmarks")
            assert cls.stream.ends is not None and cls.stream.has_time
    assert sensor("landmark_range").stream.name == "landmark_ranges"
    with pytest.raises(KeyError, match="no sensor with section 'sonar'"):
        sensor("sonar")


def test_streams_are_the_sensors_then_the_recorded_ones():
    names = list(STREAMS)
    assert names[: len(SENSORS)] == [cls.stream.name for cls in SENSORS]
    assert names[len(SENSORS) :] == ["velocity_odometry", "truth_samples"]


def test_seed_streams_are_append_only():
    """The first six generators are the ones every recording before the landmark range sensor
    was simulated with; the new sensor's generator comes after them, so spawning it changes
    none of their draws."""
    assert SEED_STREAMS[:6] == (
        "layout",
        "motion",
        "bearing",
        "range",
        "landmark_bearing",
        "odometry",
    )
    assert SEED_STREAMS[6:] == ("landmark_range",)
    old = np.random.SeedSequence(42).spawn(6)
    new = seed_streams(42)
    for name, seq in zip(SEED_STREAMS[:6], old, strict=True):
        a = np.random.default_rng(seq).random(4)
        b = np.random.default_rng(new[name]).random(4)
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(
        np.random.default_rng(new["landmark_range"]).random(4),
        np.random.default_rng(new["landmark_bearing"]).random(4),
    )


def test_wheel_and_quadrotor_odometry_share_a_generator():
    assert sensor("odometry").seed_stream == sensor("quad_odometry").seed_stream == "odometry"
