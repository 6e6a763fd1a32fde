"""Ground-truth comparisons and the summary: every stream's figures, from the registry."""

import numpy as np
import pytest

from teamloc.sim import analysis
from teamloc.sim.analysis import stats, summary_metrics
from teamloc.sim.registry import STREAMS
from teamloc.sim.world import World

SCENARIO = {
    "seed": 3,
    "duration": 2.0,
    "arena": {"kind": "open", "landmarks": [[1.0, 1.0], [-1.0, 0.5]]},
    "robots": [{"kind": "epuck", "count": 3, "poses": [[0, 0, 0], [0.8, 0, 1], [0, -0.7, 2]]}],
    "sensors": {
        "bearing": {"noise": {"kind": "gaussian", "std_deg": 1.0}},
        "range": {"noise_std": 0.01, "bias": 0.02},
        "landmark_range": {"enabled": True, "noise_std": 0.01},
    },
}


@pytest.fixture(scope="module")
def rec():
    return World(SCENARIO).run()


def test_summary_has_counts_and_every_streams_figures(rec):
    s = summary_metrics(rec)
    for name in STREAMS:
        assert s[name] == len(getattr(rec, name))
    expected = {m.key for st in STREAMS.values() if len(getattr(rec, st.name)) for m in st.metrics}
    assert expected == {
        "bearing_abs_error_deg",
        "range_error_m",
        "landmark_bearing_abs_error_deg",
        "landmark_range_error_m",
        "odometry_final_drift_m",
        "odometry_final_heading_error_deg",
    }
    assert expected <= set(s)
    assert s["bearing_abs_error_deg"]["mean"] == pytest.approx(0.8, rel=0.25)  # E|N(0,1)|
    assert s["range_error_m"]["mean"] == pytest.approx(0.02, abs=0.003)
    assert s["odometry_final_drift_m"]["n"] == 3


def test_stats_leave_out_missing_truth():
    x = np.array([1.0, np.nan, 3.0])
    assert stats(x) == {"n": 2, "mean": 2.0, "median": 2.0, "p90": 2.8, "max": 3.0}
    assert stats(x, signed=True)["std"] == 1.0
    assert stats(np.array([np.nan])) == {"n": 0}


def test_truth_helpers_are_gathered_here(rec):
    for name in analysis.__all__:
        assert callable(getattr(analysis, name))
    d = analysis.true_landmark_ranges(rec)
    np.testing.assert_allclose(rec.landmark_ranges["range"], d, atol=0.06)


def test_errors_are_the_same_in_chunks(rec, monkeypatch):
    """The error figures are computed in row chunks (bounded memory on long runs): chunks of
    7 rows, boundaries inside ticks, give the same errors as one chunk."""
    from teamloc.sim import frames

    whole = {
        m.key: m.errors(rec) for st in STREAMS.values() if len(getattr(rec, st.name))
        for m in st.metrics
    }  # fmt: skip
    monkeypatch.setattr(frames, "ROW_CHUNK", 7)
    for st in STREAMS.values():
        if len(getattr(rec, st.name)) > 7:
            for m in st.metrics:
                np.testing.assert_array_equal(m.errors(rec), whole[m.key], err_msg=m.key)
