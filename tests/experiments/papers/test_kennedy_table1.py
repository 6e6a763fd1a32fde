"""Smoke and contract tests for the Kennedy et al. experiments."""

import numpy as np
import pytest

from teamloc.experiments import visibility
from teamloc.experiments.papers import kennedy_table1 as k1
from teamloc.experiments.registry import get, trial_seed


def test_registered_with_the_papers_grid():
    exp = get("kennedy_table1")
    assert exp.grid == {"visibility": k1.VISIBILITY, "noise": k1.NOISE} and exp.trials == 100
    assert exp.fixed["visibility_backend"] == "geometry"
    assert get("kennedy_fig5").grid["visibility"] == ["radius", "walls", "pillars"]


@pytest.mark.parametrize("visibility", k1.VISIBILITY)
def test_trial_is_seeded_and_flat(visibility):
    seed = trial_seed("kennedy_table1", {"visibility": visibility}, 0)
    a = k1.table1_trial(seed, visibility, "N0.1")
    assert a == k1.table1_trial(seed, visibility, "N0.1")
    assert all(isinstance(v, int | float | str | bool) for v in a.values())
    assert 0 <= a["proportion_triangular"] <= 1
    if a["n_components"]:
        assert 0 < a["error_mm"] < 1000


def test_noise_free_geometry_is_reconstructed_exactly():
    lay = visibility.make_layout("3", np.random.default_rng(0), 20, 4.0, 1.5)
    rows = k1.all_pair_angles(lay.positions, lay.graph().adjacency)
    i, j, k, th = rows.T
    p = lay.positions
    bj = np.arctan2(*(p[j.astype(int)] - p[i.astype(int)]).T[::-1])
    bk = np.arctan2(*(p[k.astype(int)] - p[i.astype(int)]).T[::-1])
    assert np.allclose(np.mod(bk - bj, 2 * np.pi), th)
    from teamloc.estimators.bearing import relative_bearing_embedding
    from teamloc.estimators.metrics import component_error

    res = relative_bearing_embedding(20, rows)
    assert component_error(res.components, p).mean < 1e-9


def test_backends_are_pluggable_and_checked():
    calls = []

    def fake(layout):
        calls.append(layout)
        return layout.graph().adjacency

    visibility.register_visibility_backend("test-fake", fake)
    seed = 123
    assert k1.table1_trial(seed, "walls", "U1", visibility_backend="test-fake") == k1.table1_trial(
        seed, "walls", "U1"
    )
    assert len(calls) == 1
    with pytest.raises(ValueError, match="unknown visibility_backend"):
        k1.table1_trial(seed, "walls", "U1", visibility_backend="nope")
    with pytest.raises(ValueError, match="noise must be"):
        k1.table1_trial(seed, "2", "X3")
    with pytest.raises(ValueError, match="visibility must be"):
        k1.table1_trial(seed, "fog", "U1")


def test_reports_write_tables_and_figures(tmp_path):
    exp = get("kennedy_table1")
    rows = [
        {**p, "trial": t, **exp.trial(trial_seed(exp.name, p, t), **p)}
        for p in exp.points({"visibility": ["2", "walls"], "noise": ["N0.1", "U1"]})
        for t in range(3)
    ]
    paths = exp.report(rows, tmp_path)
    assert {p.suffix for p in paths} == {".md", ".csv", ".png"}
    md = (tmp_path / "kennedy_table1.md").read_text()
    assert "proportion triangular" in md and "walls" in md and "±" in md
    fig = get("kennedy_fig5")
    frows = [{**p, "trial": 0, **fig.trial(trial_seed(fig.name, p, 0), **p)} for p in fig.points()]
    assert all(r["n_components"] >= 1 for r in frows)
    (png,) = fig.report(frows, tmp_path)
    assert png.stat().st_size > 10_000


def test_point_layouts_are_unchanged_by_the_body_backends():
    # Pinned from the geometry backend before body layouts existed: the default sweep's
    # layouts (and so its published numbers) must not move.
    row = k1.table1_trial(2024, "walls", "N0.3")
    assert row["n_visible_pairs"] == 51 and row["n_angles"] == 288
    assert row["error_mm"] == pytest.approx(1.9633259694749055, rel=1e-9)


@pytest.mark.parametrize("visibility", ["1.5", "walls"])
def test_mujoco_trial_equals_geometry_with_bodies(visibility):
    seed = trial_seed("kennedy_table1", {"visibility": visibility, "mujoco": True}, 0)
    sim = k1.table1_trial(seed, visibility, "N0.5", visibility_backend="mujoco")
    geo = k1.table1_trial(seed, visibility, "N0.5", visibility_backend="geometry_bodies")
    assert sim == geo and sim["n_visible_pairs"] > 20


def test_table1_row_is_exact_without_noise_and_counts_pairs():
    lay = visibility.make_layout("2", np.random.default_rng(4), 12, 3.0, 1.5)
    adj = lay.graph().adjacency
    row = k1.table1_row(lay.positions, adj, "N0", np.random.default_rng(0))
    assert row["n_visible_pairs"] == int(np.triu(adj, 1).sum())
    assert row["n_angles"] == sum(d * (d - 1) // 2 for d in adj.sum(1))
    assert row["n_components"] >= 1 and row["error_mm"] < 1e-6
    empty = k1.table1_row(lay.positions, np.zeros_like(adj), "U1", np.random.default_rng(0))
    assert empty["n_angles"] == 0 and np.isnan(empty["error_mm"])


def test_angle_noise_levels():
    rng = np.random.default_rng(0)
    u = k1.angle_noise("U1", rng, 10_000)
    assert np.abs(u).max() <= np.deg2rad(1.0) and np.std(u) == pytest.approx(
        np.deg2rad(1.0) / np.sqrt(3), rel=0.05
    )
    assert np.std(k1.angle_noise("N0.5", rng, 10_000)) == pytest.approx(np.deg2rad(0.5), rel=0.05)
    with pytest.raises(ValueError, match="noise must be"):
        k1.angle_noise("N-1", rng, 1)


def test_backends_experiment_agrees_on_the_same_layouts(tmp_path):
    exp = get("kennedy_table1_backends")
    assert exp.fixed["visibility_backend"] == "mujoco"
    rows = [
        {**p, "trial": 0, **exp.trial(trial_seed(exp.name, p, 0), **p)}
        for p in exp.points({"visibility": ["2", "pillars"], "noise": ["U1"]})
    ]
    assert all(r["mismatched_pairs"] == 0 and r["same_row"] for r in rows)
    assert all(r["n_visible_pairs"] > 20 for r in rows)
    (md,) = exp.report(rows, tmp_path)
    assert "| pillars | U(-1°, 1°) | 1 |" in md.read_text()
