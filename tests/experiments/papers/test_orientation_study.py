"""Smoke tests of the synthetic Piovan experiments: one fast trial each, and the reports."""

import numpy as np
import pytest

from teamloc.experiments.papers import orientation_study as os_
from teamloc.experiments.registry import get, run_serial, trial_seed
from teamloc.geometry import wrap_angle


@pytest.fixture(scope="module")
def fig43_rows():
    exp = get(os_.FIG43)
    rows = run_serial(exp, trials=1)
    assert len(rows) == len(list(exp.points()))
    return rows


def test_synthetic_network_is_seeded_and_consistent():
    a = os_.synthetic_network(8, 0.6, 0.0, np.random.default_rng(3))
    b = os_.synthetic_network(8, 0.6, 0.0, np.random.default_rng(3))
    np.testing.assert_array_equal(a.edges, b.edges)
    np.testing.assert_allclose(wrap_angle(a.y - a.y_true), 0, atol=1e-12)  # noise-free eq. 3.2
    noisy = os_.synthetic_network(8, 0.6, 0.1, np.random.default_rng(3))
    np.testing.assert_array_equal(noisy.positions, a.positions)  # noise does not move nodes


def test_fig412_trial_is_seeded_and_flat():
    point = {"n": 10, "sigma": 0.1, "cycles": "minimum"}
    seed = trial_seed(os_.FIG412, point, 0)
    row = get(os_.FIG412).trial(seed, **point)
    assert row == get(os_.FIG412).trial(seed, **point)
    assert all(isinstance(v, int | float | bool) for v in row.values())
    assert row["converged"] and row["final_cycle_error"] <= os_.CD_TOL
    # Same optimum; (4.7) stops at a cycle error of 1e-9, so its cost agrees to ~1e-9.
    assert row["cost_sync"] <= row["cost_cd"] * (1 + 1e-6)
    assert row["mse_sync"] < row["mse_meas"]  # K10: 36 independent cycles average noise out


def test_fig412_report_renders(tmp_path):
    rows = run_serial(get(os_.FIG412), trials=1)
    outputs = get(os_.FIG412).report(rows, tmp_path)
    names = {p.name for p in outputs}
    assert {"piovan_fig4_1_2.md", "piovan_fig4_1_2.csv"} <= names
    assert {f"piovan_fig4_{k}_{c}.png" for k in (1, 2) for c in ("fundamental", "minimum")} <= names
    assert all(p.stat().st_size > 0 for p in outputs)
    assert "| minimum | 1 | 1 |" in (tmp_path / "piovan_fig4_1_2.md").read_text()


def test_fig43_trial_contract(fig43_rows):
    for row in fig43_rows:
        assert row["n_cycles"] == row["n_edges"] - row["n"] + 1
        assert row["certified"] and row["sync_not_worse"]
        # The CRLB of an unbiased edge estimate: sigma_y^2 (n - 1) / m.
        assert row["mse_crlb"] == pytest.approx(2 * row["sigma"] ** 2 * 9 / row["n_edges"])


def test_fig43_report_renders(fig43_rows, tmp_path):
    outputs = get(os_.FIG43).report(fig43_rows, tmp_path)
    assert [p.name for p in outputs] == [f"piovan_fig4_3.{x}" for x in ("md", "csv", "png")]
    text = outputs[0].read_text()
    assert "sigma = 0.1:" in text and "sigma = 0.5:" in text
    summary = os_.fig43_summary(fig43_rows)
    assert sum(s["trials"] for s in summary) == len(fig43_rows)
    assert outputs[2].stat().st_size > 10_000
