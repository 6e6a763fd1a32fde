"""Range sensor: one noise-free row per unordered pair equal to the eye distance; reach,
line of sight, bias and noise, clipping at zero."""

import numpy as np
import pytest

from teamloc.sim.sensors.range import RangeSensor, RangeSettings, range_high, true_ranges
from teamloc.sim.world import World


def test_noise_free_ranges_equal_eye_distances(scene):
    sc = scene([[0, 0, 0.3], [1.2, 0.4, 1.0], [-0.5, 0.9, 2.0]], quads=[[0.8, -1.0, 0.0]])
    sc["duration"] = 3.0
    rec = World(sc).run()
    assert len(rec.ranges) == 6 * rec.n_ticks  # every unordered pair, every tick
    assert np.all(rec.ranges["i"] < rec.ranges["j"])
    np.testing.assert_allclose(rec.ranges["range"], true_ranges(rec), atol=1e-9)


def test_max_range_respected(scene, noise_free):
    noise_free["range"] = {"noise_std": 0.0, "max_range": 1.5}
    rec = World(scene([[0, 0, 0], [0.9, 0, 0], [-1.3, 0, 0]], sensors=noise_free)).run()
    r = rec.at_tick("ranges", 0)
    assert {(int(a), int(b)) for a, b in zip(r["i"], r["j"], strict=True)} == {(0, 1), (0, 2)}


def test_line_of_sight_option(scene, noise_free):
    arena = {"kind": "walls", "walls": [[0.0, -0.5, 0.0, 0.5]]}
    noise_free["range"] = {"noise_std": 0.0, "line_of_sight": True}
    rec = World(scene([[-0.5, 0, 0], [0.5, 0, 0]], arena=arena, sensors=noise_free)).run()
    assert len(rec.ranges) == 0
    rec = World(scene([[-0.5, 0, 0], [0.5, 0, 0]], arena=arena)).run()
    assert len(rec.ranges) == rec.n_ticks  # through-wall UWB by default


def test_bias_noise_and_dropout_statistics(scene):
    sensors = {"range": {"noise_std": 0.05, "bias": 0.1, "dropout": 0.2}}
    sc = scene([[0, 0, 0], [1, 0, 1], [0, 1, 2], [-1, -1, 0]], sensors=sensors, duration=20.0)
    rec = World(sc).run()
    assert len(rec.ranges) / (6 * rec.n_ticks) == pytest.approx(0.8, abs=0.03)
    res = rec.ranges["range"] - true_ranges(rec)
    assert np.mean(res) == pytest.approx(0.1, abs=0.005)
    assert np.std(res) == pytest.approx(0.05, rel=0.05)


def test_readings_never_negative(scene):
    sensors = {"range": {"noise_std": 0.0, "bias": -5.0}}
    rec = World(scene([[0, 0, 0], [0.5, 0, 0]], sensors=sensors)).run()
    assert len(rec.ranges) and np.all(rec.ranges["range"] == 0.0)


def test_observation_high_covers_bias_and_six_sigma():
    cfg = RangeSettings(max_range=2.0, bias=-0.1, noise_std=0.05)
    assert range_high(cfg) == pytest.approx(2.4)
    spec = RangeSensor.observation(cfg, None)
    assert spec.symmetric and spec.values[0].clip and spec.values[0].high == pytest.approx(2.4)
