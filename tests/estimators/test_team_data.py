"""Team localization inputs: the model, the streams, synthesis and tie ticks."""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.estimators.odometry import compose
from teamloc.estimators.team_data import (
    ScalarFactors,
    TeamData,
    TeamModel,
    empty_rows,
    synthesize,
    tie_ticks,
)
from teamloc.geometry import wrap_angle


def test_model_validation():
    with pytest.raises(ValueError, match="kinds"):
        TeamModel(kinds=("ground", "boat"))
    with pytest.raises(ValueError, match="ground_z"):
        TeamModel(kinds=("ground",), ground_z=[0.0, 1.0])
    m = TeamModel(kinds=("ground", "air"), landmarks=[[1.0, 2.0]])
    assert (
        m.landmarks.shape == (1, 3) and m.dof.tolist() == [3, 4] and m.air.tolist() == [False, True]
    )


def test_synthesized_measurements_are_the_geometry(wandering):
    X = wandering(3, 5, 0.1, seed=0, air=(2,))
    model = TeamModel(kinds=("ground", "ground", "air"), landmarks=[[1.0, 1.0, 0.5]])
    data = synthesize(model, X, np.arange(5) * 0.1)
    data.validate(model)
    b = data.bearings[0]
    d = X[b["tick"], b["target"], :3] - X[b["tick"], b["observer"], :3]
    expected = wrap_angle(np.arctan2(d[1], d[0]) - X[b["tick"], b["observer"], 3])
    assert b["azimuth"] == pytest.approx(expected, abs=1e-12)
    air_rows = data.bearings[(data.bearings["observer"] == 2) | (data.bearings["target"] == 2)]
    assert np.isfinite(air_rows["sigma_elevation"]).all()
    assert np.isinf(
        data.bearings["sigma_elevation"][
            (data.bearings["observer"] < 2) & (data.bearings["target"] < 2)
        ]
    ).all()
    assert (data.ranges["i"] < data.ranges["j"]).all()
    # Odometry increments compose back to the trajectory.
    pose = X[0, 1][None]
    for row in data.odometry[data.odometry["robot"] == 1]:
        pose = compose(pose, row["delta"][None])
    assert np.allclose(pose[0, [0, 1, 3]], X[-1, 1, [0, 1, 3]])


def test_scalar_factors_count_measured_numbers():
    b = empty_rows("bearings", 2)
    b["observer"], b["target"] = [0, 1], [1, 0]
    b["sigma_elevation"] = [np.inf, 0.01]
    r = empty_rows("ranges", 1)
    lb = empty_rows("landmark_bearings", 1)
    lb["sigma_elevation"] = np.inf
    f = ScalarFactors.from_rows(b, r, lb, empty_rows("landmark_ranges"))
    assert len(f) == 2 + 1 + 1 + 1  # two azimuths, one elevation, one range, one landmark azimuth
    lm = f.kind == 3
    assert f.a[lm].tolist() == [0] and f.b[lm].tolist() == [0]  # observer 0, landmark 0


def test_tie_ticks_in_world_and_team_frames():
    model = TeamModel(kinds=("ground",) * 4, landmarks=[[0.0, 0.0]])
    lb = empty_rows("landmark_bearings", 1)
    lb["tick"], lb["observer"] = 3, 2
    r = empty_rows("ranges", 2)
    r["tick"], r["i"], r["j"] = [5, 7], [2, 1], [1, 0]
    data = TeamData(times=np.arange(10.0), n_robots=4, landmark_bearings=lb, ranges=r)
    assert tie_ticks(data, model, "world").tolist() == [7, 5, 3, -1]
    # robot 2 met robot 1 at tick 5, before robot 1 was tied (7): not tied through it
    assert tie_ticks(data, model, "team").tolist() == [0, 7, -1, -1]


def test_without_drops_streams_or_robots():
    lb = empty_rows("landmark_bearings", 3)
    lb["observer"] = [0, 1, 2]
    data = TeamData(times=np.arange(3.0), n_robots=3, landmark_bearings=lb)
    assert len(data.without(("landmark_bearings",)).landmark_bearings) == 0
    assert data.without(("landmark_bearings",), robots=(1,)).landmark_bearings[
        "observer"
    ].tolist() == [0, 2]
    with pytest.raises(ValueError, match="streams"):
        data.without(("walls",))


def test_data_rejects_a_wrong_layout():
    with pytest.raises(ValueError, match="dtype"):
        TeamData(times=np.arange(2.0), n_robots=1, ranges=np.zeros(1))
    with pytest.raises(ValueError, match="times"):
        TeamData(times=np.array([1.0, 0.0]), n_robots=1)
