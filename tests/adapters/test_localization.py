"""The adapter from a Recording to the team localizer."""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.adapters.localization import (
    MRCLAM_NOISE,
    TeamStream,
    load_estimates,
    parse_without,
    save_estimates,
    sensor_noise,
    team_data,
    team_model,
)
from teamloc.estimators.team_localization import TeamLocalizer, localize_team
from teamloc.sim import World
from teamloc.sim.datasets import find_dataset, has_dataset, load_mrclam

SCENARIO = {
    "name": "adapter",
    "seed": 4,
    "duration": 3.0,
    "arena": {
        "kind": "open",
        "size": [3.0, 3.0],
        "landmarks": [[0, 1.4], [0, -1.4], [1.4, 0], [-1.4, 0]],
    },
    "robots": [
        {"kind": "epuck", "count": 3, "motion": "random_waypoints"},
        {"kind": "quadrotor", "count": 1, "motion": "hover"},
    ],
    "sensors": {
        "bearing": {"noise": {"kind": "gaussian", "std_deg": 1.0}},
        "range": {"noise_std": 0.03},
    },
}


@pytest.fixture(scope="module")
def rec():
    return World(SCENARIO).run()


def test_model_and_noise_follow_the_scenario(rec):
    model = team_model(rec)
    assert model.kinds == ("ground", "ground", "ground", "air")
    assert np.allclose(model.landmarks, rec.landmarks)
    noise = sensor_noise(rec)
    assert noise.bearing == pytest.approx(np.deg2rad(1.0)) and noise.range == (0.03, 0.0)
    assert noise.landmark_bearing == pytest.approx(np.deg2rad(0.5))


def test_rows_carry_every_measurement_with_its_sigma(rec):
    model, data = team_data(rec)
    data.validate(model)
    assert len(data.bearings) == len(rec.bearings) and len(data.ranges) == len(rec.ranges)
    assert len(data.landmark_bearings) == len(rec.landmark_bearings)
    # e-puck pairs do not measure elevation; pairs with the quadrotor do.
    b = data.bearings
    planar = (b["observer"] < 3) & (b["target"] < 3)
    assert (
        np.isinf(b["sigma_elevation"][planar]).all()
        and np.isfinite(b["sigma_elevation"][~planar]).all()
    )
    # Simulated sensors measure at the ticks: no motion offsets.
    assert not b["observer_offset"].any()
    # Odometry: one increment per robot and tick after the first.
    assert len(data.odometry) == (rec.n_ticks - 1) * rec.n_robots


@pytest.mark.parametrize(
    "spec, expected",
    [
        (None, (False, (), False)),
        ("robots", (False, (), True)),
        ("landmarks", (True, (), False)),
        ("landmarks:epuck1,quadrotor3", (False, (1, 3), False)),
    ],
)
def test_parse_without(rec, spec, expected):
    assert parse_without(spec, rec.names) == expected


@pytest.mark.parametrize(
    "spec, message",
    [
        ("", "got ''"),
        ("landmarks:", "no robot named"),
        ("landmarks:epuck1,,epuck2", "an empty name"),
        ("landmarks:epuck1,epuck1", "'epuck1' named twice"),
        ("landmarks:nobody", "unknown robot 'nobody'"),
    ],
)
def test_parse_without_rejects_empty_and_repeated_names(rec, spec, message):
    with pytest.raises(ValueError, match=message):
        parse_without(spec, rec.names)


def test_without_drops_the_named_measurements(rec):
    _, full = team_data(rec)
    model, part = team_data(rec, without="landmarks:epuck1")
    assert len(part.landmark_bearings) == int(np.sum(full.landmark_bearings["observer"] != 1))
    model, rel = team_data(rec, without="landmarks")
    assert len(model.landmarks) == 0 and len(rel.landmark_bearings) == 0
    _, nor = team_data(rec, without="robots")
    assert len(nor.bearings) == 0 and len(nor.ranges) == 0
    with pytest.raises(ValueError, match="unknown robot"):
        team_data(rec, without="landmarks:nobody")


def test_stream_inputs_equal_the_batch_inputs(rec):
    """Feeding the recording's rows tick by tick through TeamStream gives the localizer the same
    answers as the batch conversion."""
    model, data = team_data(rec)
    stream = TeamStream(rec.config, rec.kinds, rec.names, rec.meta["eye_offsets"], rec.landmarks)
    online = TeamLocalizer(stream.model)
    batch = localize_team(model, data, "smoother", smooth=False)
    for k in range(rec.n_ticks):
        est = online.update(
            **stream.update_args({n: rec.at_tick(n, k) for n in rec.streams}, rec.times[k])
        )
        np.testing.assert_allclose(est.positions, batch.positions[k], atol=1e-9)


def test_estimates_round_trip(rec, tmp_path):
    model, data = team_data(rec)
    res = localize_team(model, data, "smoother")
    path = save_estimates(tmp_path, res, rec.names)
    assert path.name == "estimates.npz" and not list(tmp_path.glob("*.tmp*"))
    est = load_estimates(tmp_path)
    np.testing.assert_array_equal(est["positions"], res.positions)
    np.testing.assert_array_equal(est["smoothed_positions"], res.smoothed_positions)
    assert str(est["method"]) == "smoother" and est["names"].tolist() == rec.names.tolist()
    with pytest.raises(FileNotFoundError):
        load_estimates(tmp_path / "nothing")


@pytest.mark.skipif(not has_dataset("MRCLAM_Dataset6"), reason="MRCLAM dataset 6 not available")
def test_mrclam_rows_are_motion_compensated():
    rec = load_mrclam(find_dataset("MRCLAM_Dataset6"), tick=0.2, start=100.0, end=160.0)
    model, data = team_data(rec)
    assert model.kinds == ("ground",) * 5 and sensor_noise(rec) is MRCLAM_NOISE
    lb = data.landmark_bearings
    # Sightings between ticks carry the observer's motion to their instant (up to ~0.1 s).
    assert (
        np.abs(lb["observer_offset"]).max() > 0
        and np.abs(lb["observer_offset"][:, :2]).max() < 0.05
    )
    assert np.all(lb["sigma_azimuth"] == MRCLAM_NOISE.landmark_bearing)
