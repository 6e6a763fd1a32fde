"""Kennedy bearing localization on MRCLAM dataset 6 (skipped without the shared archive)."""

import numpy as np
import pytest

from teamloc.experiments.papers import mrclam_bearing as mb
from teamloc.experiments.registry import get
from teamloc.sim.datasets import has_dataset

pytestmark = pytest.mark.skipif(
    not has_dataset(mb.DEFAULT_DATASET), reason="MRCLAM dataset 6 archive not available"
)
SHORT = {"start": 0.0, "end": 60.0}  # the first minute: both estimators run in some windows


def test_registered_with_the_shared_archive():
    exp = get("mrclam_bearing")
    assert exp.grid == {"method": mb.METHODS, "window": mb.WINDOWS}
    assert exp.fixed["dataset"] == "MRCLAM_Dataset6"


@pytest.mark.parametrize("method", mb.METHODS)
def test_short_span_gives_finite_errors(method):
    row = mb.mrclam_bearing_trial(0, method, 4.0, **SHORT)
    assert row["n_windows"] == 15
    assert 0 < row["fraction_run"] <= 1 and row["fraction_whole_team"] <= row["fraction_run"]
    assert 0 < row["median_error_mm"] <= row["p90_error_mm"] < 1000
    assert 0 < row["median_runtime_ms"] < 1000 and row["mean_robots_embedded"] >= 3
    if method == "global":
        assert np.isfinite(row["median_error_fixed_rotation_mm"])
    else:
        assert np.isnan(row["median_error_fixed_rotation_mm"])


def test_windows_and_report(tmp_path):
    res = mb.evaluate_windows(mb.DEFAULT_DATASET, "global", 2.0, **SHORT)
    assert len(res.times) == 30 and np.allclose(np.diff(res.times), 2.0)
    assert np.all(np.isfinite(res.error_mm) == res.ran) and np.all(res.n_robots == 5)
    rows = [
        {"method": m, "window": 4.0, "dataset": mb.DEFAULT_DATASET, **SHORT, "trial": 0}
        for m in mb.METHODS
    ]
    rows = [{**r, **mb.mrclam_bearing_trial(0, r["method"], 4.0, **SHORT)} for r in rows]
    paths = mb.mrclam_bearing_report(rows, tmp_path)
    assert [p.suffix for p in paths] == [".md", ".csv", ".png"]
    md = paths[0].read_text()
    assert "| global | 4 |" in md and "| relative | 4 |" in md and "could run" in md
    with pytest.raises(ValueError, match="method"):
        mb.evaluate_windows(mb.DEFAULT_DATASET, "magic", 1.0, **SHORT)
