"""Relative pose from ranges + odometry on MRCLAM dataset 6 (skipped without the archive)."""

import math

import numpy as np
import pytest

from teamloc.experiments.papers import mrclam_relpose as mr
from teamloc.experiments.registry import get
from teamloc.sim.datasets import has_dataset

pytestmark = pytest.mark.skipif(
    not has_dataset(mr.DEFAULT_DATASET), reason="MRCLAM dataset 6 archive not available"
)
# The first 300 s, windows 30 s apart: a few dozen pair windows, a few seconds.
SHORT = {"stride": 30.0, "min_ranges": mr.MIN_RANGES, "start": 0.0, "end": 300.0}


def test_registered_with_the_shared_archive():
    exp = get(mr.NAME)
    assert exp.grid == {"window": mr.WINDOWS, "lag": mr.LAGS}
    assert exp.fixed["dataset"] == "MRCLAM_Dataset6"


def test_windows_are_consistent_with_vicon():
    """The frames and the truth agree: with Vicon trajectories the ranges fit at the true pose
    to the sensor's noise (a convention error would leave metres)."""
    windows, candidates = mr.pair_windows(mr.DEFAULT_DATASET, 60.0, 0.2, **SHORT)
    assert 0 < len(windows) < candidates == 10 * 9
    res = []
    for w in windows:
        assert len(w.d) >= mr.MIN_RANGES and np.all(np.diff(w.times) >= 0)
        assert w.t0 <= w.times[0] and w.times[-1] < w.t0 + 60.0
        if w.scored and np.all(np.isfinite(w.a_true)):
            c, s = math.cos(w.truth_phi), math.sin(w.truth_phi)
            b_in_a = w.truth_p + w.b_true @ np.array([[c, s], [-s, c]])
            res.append(np.linalg.norm(w.a_true - b_in_a, axis=1) - w.d)
    res = np.concatenate(res)
    assert abs(np.median(res)) < 0.06 and np.median(np.abs(res)) < 0.12


def test_ml_beats_the_linear_baseline_and_the_wrong_prior_on_dataset6():
    ev = mr.evaluate(mr.DEFAULT_DATASET, 60.0, 0.2, **SHORT)
    med = {m: float(np.nanmedian(ev.pos[m])) for m in mr.ESTIMATORS}
    assert med["ml"] < med["linear"]
    assert med["ml"] < med["dr_same"]
    assert np.isfinite(ev.crlb_pos).sum() > 10


def test_range_noise_grows_with_distance_and_its_model_helps_out_of_sample():
    c0, c1 = mr.range_noise_model(mr.DEFAULT_DATASET)
    # MRCLAM's camera ranges: a few cm at 1 m, about 15 cm at 4 m
    assert 0.0 < c0 < 0.06 and 0.02 < c1 < 0.05
    # windows after the calibration half (range time stamps' median: about 450 s)
    ev = mr.evaluate(mr.DEFAULT_DATASET, 120.0, 0.2, 30.0, mr.MIN_RANGES, 450.0, 0.0)
    p90 = {m: float(np.nanpercentile(ev.pos[m], 90)) for m in ("ml", "ml_range_model")}
    assert p90["ml_range_model"] < p90["ml"]


def test_trial_row_and_report(tmp_path):
    row = mr.mrclam_relpose_trial(0, 60.0, 0.2, **SHORT)
    assert all(isinstance(v, int | float) for v in row.values())
    assert 0 < row["fraction_run"] <= 1 and row["windows_scored"] <= row["windows_run"]
    assert row["median_pos_ml"] < row["median_pos_linear"] and row["ml_beats_linear"] > 0.5
    rows = [{"window": 60.0, "lag": 0.2, "dataset": mr.DEFAULT_DATASET, **SHORT, **row}]
    paths = mr.mrclam_relpose_report(rows, tmp_path)
    assert [p.suffix for p in paths] == [".md", ".csv", ".png"]
    md = paths[0].read_text()
    assert "| 60 | 0.2 |" in md and "Robot1-Robot2" in md
    with pytest.raises(ValueError, match="min_ranges"):
        mr.pair_windows(mr.DEFAULT_DATASET, 60.0, 0.2, min_ranges=2)
