"""Landmark range sensor (``[sensors.landmark_range]``): noise-free readings are the true
eye-to-landmark distances, pillars occlude it by default, it is off by default and then leaves
every recording exactly as it was, and turning it on changes no other sensor's draws."""

import numpy as np
import pytest

from teamloc.sim.analysis import summary_metrics
from teamloc.sim.scenario import ScenarioError, load_scenario
from teamloc.sim.sensors.landmark_range import (
    LandmarkRangeSensor,
    LandmarkRangeSettings,
    true_landmark_ranges,
)
from teamloc.sim.world import World

ARENA = {"kind": "open", "landmarks": [[1.5, 1.5], [-1.5, -1.2, 0.5], [1.6, -1.0]]}


def with_landmark_range(sc, **settings):
    sc["sensors"] = {**sc["sensors"], "landmark_range": {"enabled": True, **settings}}
    return sc


def test_defaults():
    cfg = LandmarkRangeSettings()
    assert not cfg.enabled and cfg.line_of_sight
    assert load_scenario({"robots": [{"kind": "epuck"}]}).sensors.landmark_range == cfg


def test_noise_free_ranges_equal_eye_to_landmark_distances(scene):
    sc = scene([[0, 0, 0.4], [1.0, 0.3, -2.0], [-0.7, 1.1, 3.1]], arena=ARENA, duration=4.0)
    sc["robots"][0]["motion"] = "random_waypoints"
    sc["robots"].append({"kind": "quadrotor", "count": 1, "poses": [[-1.0, 0.6, 0.0]]})
    rec = World(with_landmark_range(sc, noise_std=0.0, line_of_sight=False)).run()
    lr = rec.landmark_ranges
    assert len(lr) == 4 * 3 * rec.n_ticks  # within 10 m, no occlusion: every pair every tick
    np.testing.assert_allclose(lr["range"], true_landmark_ranges(rec), atol=1e-9)
    seen = World(with_landmark_range(sc, noise_std=0.0)).run().landmark_ranges
    assert 0.5 * len(lr) < len(seen) < len(lr)  # robots hide some landmarks from others
    # Independently: the eye sites' distance to the landmark sites in the final MuJoCo state.
    w = World(with_landmark_range(scene([[0.3, -0.2, 1.0]], arena=ARENA), noise_std=0.0))
    w.run()
    eye = w.data.site_xpos[w.team.eye[0]]
    last = w.last_measurement["landmark_ranges"]
    np.testing.assert_allclose(
        last["range"], np.linalg.norm(w.team.landmark_pos[last["landmark"]] - eye, axis=1)
    )
    np.testing.assert_array_equal(lr["time"], rec.times[lr["tick"]])


def test_a_pillar_occludes_unless_line_of_sight_is_off(scene):
    arena = {"kind": "pillars", "pillars": [[0.0, 0.0, 0.15]], "landmarks": [[0.8, 0.0], [0, 1]]}
    sc = with_landmark_range(scene([[-0.8, 0, 0]], arena=arena), noise_std=0.0)
    rec = World(sc).run()
    assert set(rec.landmark_ranges["landmark"].tolist()) == {1}
    sc["sensors"]["landmark_range"]["line_of_sight"] = False
    rec = World(sc).run()
    assert set(rec.landmark_ranges["landmark"].tolist()) == {0, 1}
    np.testing.assert_allclose(rec.landmark_ranges["range"], true_landmark_ranges(rec), atol=1e-9)


def test_reach(scene):
    sc = with_landmark_range(scene([[0, 0, 0]], arena=ARENA), noise_std=0.0, max_range=1.95)
    rec = World(sc).run()
    assert set(rec.landmark_ranges["landmark"].tolist()) == {2}  # 1.89 m; the others 1.98, 2.12


def test_bias_noise_and_dropout(scene):
    sc = scene([[0, 0, 0], [0.5, 0.5, 1.0]], arena=ARENA, duration=20.0)
    settings = {"noise_std": 0.03, "bias": -0.05, "dropout": 0.25, "line_of_sight": False}
    rec = World(with_landmark_range(sc, **settings)).run()
    assert len(rec.landmark_ranges) / (6 * rec.n_ticks) == pytest.approx(0.75, abs=0.03)
    res = rec.landmark_ranges["range"] - true_landmark_ranges(rec)
    assert np.mean(res) == pytest.approx(-0.05, abs=0.003)
    assert np.std(res) == pytest.approx(0.03, rel=0.05)
    s = summary_metrics(rec)
    assert s["landmark_range_error_m"]["mean"] == pytest.approx(-0.05, abs=0.003)


def test_disabled_by_default_no_rows_and_the_same_recording(scene):
    sc = scene([[0, 0, 0.4], [1.0, 0.3, -2.0]], arena=ARENA, duration=1.0)
    sc["sensors"] = {"bearing": {"dropout": 0.2}, "range": {"noise_std": 0.05}}
    default = World(sc).run()
    assert len(default.landmark_ranges) == 0
    assert "landmark_range" not in default.config["sensors"]
    explicit = dict(sc, sensors={**sc["sensors"], "landmark_range": {"enabled": False}})
    assert World(explicit).run().equals(default)


def test_turning_it_on_changes_no_other_stream(scene):
    """Its own generator: every other sensor draws exactly what it drew without it."""
    sc = scene([[0, 0, 0.4], [1.0, 0.3, -2.0], [-0.5, 1.0, 1.0]], arena=ARENA, duration=2.0)
    sc["robots"][0]["motion"] = "random_waypoints"
    sc["sensors"] = {
        "bearing": {"dropout": 0.2, "outlier_rate": 0.05},
        "range": {"noise_std": 0.05, "dropout": 0.1},
        "odometry": {"tick_noise_std": 0.5},
    }
    off = World(sc).run()
    on = World(with_landmark_range(sc, dropout=0.3)).run()
    assert len(on.landmark_ranges) > 0
    for name, rows in off.streams.items():
        if name != "landmark_ranges":
            assert rows.tobytes() == getattr(on, name).tobytes(), name
    assert on.config["sensors"]["landmark_range"]["enabled"] is True
    assert load_scenario(on.config).sensors.landmark_range.dropout == 0.3


def test_bad_settings_name_the_key():
    base = {"robots": [{"kind": "epuck"}]}
    for key, value, message in [
        ("max_range", 0.0, "must be > 0"),
        ("noise_std", -0.1, "must be >= 0"),
        ("dropout", 1.0, r"must be in \[0, 1\)"),
        ("line_of_sight", "yes", "expected true or false"),
        ("fov_deg", 90.0, "unknown key"),
    ]:
        with pytest.raises(ScenarioError, match=rf"sensors\.landmark_range\.{key}: {message}"):
            load_scenario({**base, "sensors": {"landmark_range": {key: value}}})


def test_observation_declaration():
    spec = LandmarkRangeSensor.observation(LandmarkRangeSettings(max_range=4.0), None)
    assert [v.key for v in spec.values] == ["landmark_range"]
    assert spec.mask == "landmark_range_mask" and spec.values[0].clip
    assert spec.values[0].high == pytest.approx(4.0 + 6 * 0.02)
