"""Orientation localization on MRCLAM: per-window estimates, mutual windows, real data."""

import math

import numpy as np
import pytest

from teamloc.adapters import MutualBearings
from teamloc.experiments.datasets import load_dataset
from teamloc.experiments.papers import mrclam_orientation as mo
from teamloc.experiments.registry import get
from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import has_dataset

needs_data = pytest.mark.skipif(
    not has_dataset(mo.DEFAULT_DATASET), reason=f"MRCLAM archive missing: {mo.DEFAULT_DATASET}"
)


def _mutual(n, edges, theta, noise=0.0, rng=None):
    """Mutual bearings of robots on a circle with headings theta (optionally noisy)."""
    p = np.column_stack([np.cos(np.arange(n)), np.sin(np.arange(n) * 1.3)])
    e = np.asarray(edges)
    d = p[e[:, 1]] - p[e[:, 0]]
    b = np.arctan2(d[:, 1], d[:, 0])
    extra = noise * rng.standard_normal((2, len(e))) if noise else np.zeros((2, len(e)))
    return MutualBearings(
        n=n,
        edges=e,
        az_ij=wrap_angle(b - theta[e[:, 0]] + extra[0]),
        az_ji=wrap_angle(b + np.pi - theta[e[:, 1]] + extra[1]),
        el_ij=np.zeros(len(e)),
        el_ji=np.zeros(len(e)),
        counts=np.ones((len(e), 2), dtype=np.int64),
    )


def test_window_methods_on_a_ring_and_a_pendant_pair():
    theta = np.array([3.0, -2.9, 0.4, 1.7, -1.0])
    # A ring 1-2-3 and a separate pair 0-4 (two components, each with its own reference).
    mb = _mutual(5, [[0, 4], [1, 2], [2, 3], [1, 3]], theta)
    truth = theta.copy()
    res = mo.evaluate_window(mb, truth, 0.01)
    assert res["cycles"] and res["ring"] and not res["all_joined"] and res["edges"] == 4
    for k in ("tree", "sync"):
        assert len(res["errors"][k]) == 3  # 4 - 0 and 2, 3 - 1
    for k in ("cd", "cd_min", "ring", "sync_cyc", "tree_cyc"):
        assert len(res["errors"][k]) == 2  # only the ring's robots
    assert all(np.abs(v).max() < 1e-9 for v in res["errors"].values())  # noise-free: exact
    # Noisy: the ring formula is the exact least squares (Theorem 20), as is (4.7) on a ring.
    noisy = mo.evaluate_window(
        _mutual(5, [[1, 2], [2, 3], [1, 3]], theta, 0.05, np.random.default_rng(1)), truth, 0.05
    )
    np.testing.assert_allclose(noisy["errors"]["ring"], noisy["errors"]["cd"], atol=1e-8)
    np.testing.assert_allclose(noisy["errors"]["ring"], noisy["errors"]["sync"], atol=1e-8)
    # A robot without ground truth is left out; the reference moves to the next robot.
    truth[1] = np.nan
    assert len(mo.evaluate_window(mb, truth, 0.01)["errors"]["sync"]) == 2


@pytest.fixture(scope="module")
def data():
    return load_dataset(str(mo.DEFAULT_DATASET))


@needs_data
def test_mutual_windows_on_real_data(data):
    ws = mo.mutual_windows(data, 2.0, "odometry_lag", start=100.0, end=300.0)
    assert ws.n_windows == 100 and len(ws.pairs) == len(ws.t_ref) == len(ws.ticks) > 3
    assert np.all(ws.max_offset <= 2.0)
    lo = 100.0 + 2.0 * ws.ticks
    assert np.all((ws.t_ref >= lo) & (ws.t_ref < lo + 2.0))
    for mb in ws.pairs:
        assert len(mb.edges) >= 1 and np.all(mb.counts >= 1)
        assert np.all(mb.edges[:, 0] < mb.edges[:, 1])
    assert ws.n_robots == 5 and all(mb.n == 5 for mb in ws.pairs)
    # Compensation moves azimuths but not which pairs are mutual in which window.
    raw = mo.mutual_windows(data, 2.0, "none", start=100.0, end=300.0)
    np.testing.assert_array_equal(raw.ticks, ws.ticks)
    assert [len(mb.edges) for mb in raw.pairs] == [len(mb.edges) for mb in ws.pairs]
    with pytest.raises(ValueError, match="motion"):
        mo.mutual_windows(data, 2.0, "teleport")


@needs_data
def test_trial_on_a_short_span_gives_finite_errors():
    point = {**get(mo.NAME).fixed, "window": 2.0, "motion": "odometry_lag"}
    point |= {"start": 100.0, "end": 300.0}
    row = get(mo.NAME).trial(0, **point)
    assert row["n_windows"] == 100 and 0 < row["frac_pairs"] <= 1
    assert row["sync_n"] > 0 and math.isfinite(row["sync_med_deg"])
    assert 0 < row["sync_med_deg"] <= row["sync_p90_deg"] < 10.0
    assert row["frac_evaluated"] <= row["frac_pairs"] and row["frac_cycles"] <= row["frac_pairs"]
    assert all(isinstance(v, int | float | bool) for v in row.values())
    assert 0.1 < row["measured_latency_s"] < 0.3  # the logged velocities lead Vicon


@needs_data
def test_compensation_beats_static_pairing_on_long_windows():
    fixed = get(mo.NAME).fixed
    rows = {m: mo.orientation_trial(0, 10.0, m, **fixed) for m in ("none", "odometry_lag")}
    assert rows["none"]["sync_n"] == rows["odometry_lag"]["sync_n"] > 20
    assert rows["odometry_lag"]["sync_p90_deg"] < 0.5 * rows["none"]["sync_p90_deg"]


@needs_data
def test_report_renders(tmp_path):
    exp = get(mo.NAME)
    rows = []
    for window in (2.0, 30.0):
        point = {**exp.fixed, "window": window, "motion": "odometry_lag", "end": 300.0}
        rows.append({**point, "trial": 0, **exp.trial(0, **point)})
    out = exp.report(rows, tmp_path)
    assert [p.name for p in out] == [f"{mo.NAME}.{x}" for x in ("md", "csv", "png")]
    text = out[0].read_text()
    assert "**Chosen window: 2 s" in text and "| 30 | odometry_lag |" in text
    assert out[2].stat().st_size > 10_000


def test_window_rule_picks_the_longest_window_within_the_p90_limit():
    def row(window, p90, motion="odometry_lag"):
        return {"window": window, "motion": motion, "sync_p90_deg": p90}

    rows = [row(0.25, 2.0), row(1.0, 2.9), row(2.0, 3.1), row(5.0, 2.5), row(10.0, float("nan"))]
    assert mo.chosen_window(rows + [row(30.0, 1.0, "none")])["window"] == 5.0
    assert mo.chosen_window([row(1.0, 1.0, "none")]) is None
