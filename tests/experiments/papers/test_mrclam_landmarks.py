"""Landmark-based localization on MRCLAM dataset 6 (skipped without the shared archive)."""

import math

import numpy as np
import pytest

from teamloc.adapters import truth_poses
from teamloc.experiments.datasets import load_dataset
from teamloc.experiments.papers import mrclam_landmarks as ml
from teamloc.experiments.registry import get
from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import has_dataset

pytestmark = pytest.mark.skipif(
    not has_dataset(ml.DEFAULT_DATASET), reason="MRCLAM dataset 6 archive not available"
)
SHORT = {"start": 0.0, "end": 120.0}  # two minutes in 2 s windows: a few seconds


def test_registered_with_the_shared_archive():
    exp = get(ml.NAME)
    assert exp.grid == {"window": ml.WINDOWS}
    assert exp.fixed["dataset"] == "MRCLAM_Dataset6"


def test_compensated_azimuths_agree_with_vicon():
    insts, truth = ml.instants(ml.DEFAULT_DATASET, 2.0, **SHORT)
    assert len(insts) == 60 and truth.shape == (60, 5, 2)
    data = load_dataset(ml.DEFAULT_DATASET)
    err = []
    for inst in insts:
        for r, seen in enumerate(inst.azimuths):
            pose = truth_poses(data, r, np.array([inst.t]))[0]
            for lm, az in seen.items():
                d = data.landmarks[lm] - pose[:2]
                err.append(wrap_angle(az - (math.atan2(d[1], d[0]) - pose[2])))
        assert np.all(inst.edges[:, 0] < inst.edges[:, 1]) and np.all(inst.distances > 0)
    err = np.array(err)
    assert len(err) > 200 and abs(np.median(err)) < 0.01 and np.median(np.abs(err)) < 0.02


def test_landmark_rows_and_predicted_std():
    rows = ml.landmark_rows({3: 0.5, 7: -0.2, 1: 0.1}, agent=2)
    # Azimuth order 7, 1, 3: neighbours (7, 1) and (1, 3); the largest gap (3 -> 7) is left out.
    np.testing.assert_allclose(rows, [[2, 1, 7, -0.3], [2, 1, 3, 0.4]])
    assert ml.landmark_rows({4: 0.0}).shape == (0, 4)
    L = np.array([[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0]])
    P = np.zeros((1, 2))
    ang = np.array([[0, 0, 1, math.pi / 2], [0, 1, 2, math.pi / 2]])
    std = ml.predicted_std(P, L, ang, [], 0.01, 1.0)
    assert 0.005 < std[0] < 0.05
    assert np.isinf(ml.predicted_std(P, L, ang[:1], [], 0.01, 1.0)[0])  # one angle: a circle


def test_trial_row_and_report(tmp_path):
    row = ml.mrclam_landmarks_trial(0, 2.0, **SHORT)
    assert all(isinstance(v, int | float) for v in row.values())
    assert row["instants"] == 60 and row["shames3_instants"] <= 3
    assert 0.5 < row["resection_fraction_instants"] <= 1
    assert 0 < row["resection_confident_coverage"] <= row["resection_coverage"] < 1
    assert row["resection_confident_median_err"] < 0.2 < row["resection_p90_err"]
    assert row["team_coverage"] >= row["resection_coverage"]
    assert row["tracked_p90_err"] <= row["lowest_p90_err"] + 1e-9
    rows = [{"window": 2.0, "dataset": ml.DEFAULT_DATASET, "lag": 0.2, **SHORT, **row}]
    paths = ml.mrclam_landmarks_report(rows, tmp_path)
    assert [p.suffix for p in paths] == [".md", ".csv", ".png"]
    assert "| 2 | 60 |" in paths[0].read_text()
