"""The 12-quadrotor Kennedy variant: formations, exact noise-free recovery, report."""

import numpy as np
import pytest

from teamloc.experiments.papers import kennedy_quadrotors as kq
from teamloc.experiments.registry import get, trial_seed

SHORT = 1.5  # s of flight: the quadrotors are still climbing, at different altitudes


@pytest.mark.parametrize("name", kq.FORMATIONS)
def test_formations_keep_the_papers_spacing(name):
    p = kq.formation_slots(name)
    assert p.shape == (kq.N_QUADS, 3) and len(np.unique(p[:, 2])) >= 2
    iu = np.triu_indices(kq.N_QUADS, 1)
    assert np.linalg.norm(p[:, None] - p[None], axis=2)[iu].min() >= kq.MIN_SPACING
    # Each takes off below its slot: no two slots share a column.
    assert np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=2)[iu].min() >= kq.MIN_SPACING
    slots, yaw, walls, pillars = kq.draw_scene(name, "walls", np.random.default_rng(0))
    assert np.abs(slots[:, :2]).max() <= kq.ARENA / 2 - kq.EDGE_MARGIN and len(walls) == 2
    assert np.allclose(np.sort(slots[:, 2]), np.sort(p[:, 2]))


@pytest.mark.parametrize(("name", "visibility"), [("helix", "walls"), ("lattice", "2")])
def test_noise_free_trial_recovers_the_formation(name, visibility):
    seed = trial_seed("kennedy_quadrotors", {"formation": name, "visibility": visibility}, 0)
    row = kq.quadrotors_trial(seed, name, visibility, "none", duration=SHORT)
    assert row == kq.quadrotors_trial(seed, name, visibility, "none", duration=SHORT)
    assert all(isinstance(v, int | float | str | bool) for v in row.values())
    assert row["n_nontrivial"] >= 1 and row["node_coverage"] > 0.5
    # Exact up to similarity (mm): the sensors measure from the body origin, and the true
    # attitude rotates every bearing into the world frame whatever the tilt.
    assert row["error_mm"] < 1e-6 and row["error_fixed_rotation_mm"] < 1e-6
    assert row["rel_error_mm"] < 1e-6
    if row["rigid"]:
        assert row["nullspace_dim"] == 4 and row["embedding_error_mm"] < 1e-6


def test_the_quadrotors_fly_their_slots():
    rec, _, _ = kq.simulate_trial(3, "ring", "1.5", "none", 4.5, 1.5)
    start, end = rec.truth[0, :, :3], rec.truth[-1, :, :3]
    assert np.abs(end[:, :2] - start[:, :2]).max() < 0.03  # straight up from below the slot
    z = np.sort(kq.formation_slots("ring")[:, 2])
    np.testing.assert_allclose(np.sort(end[:, 2]), z, atol=0.03)


def test_noisy_trial_and_report(tmp_path):
    exp = get("kennedy_quadrotors")
    assert exp.grid["formation"] == kq.FORMATIONS and exp.fixed["duration"] == 5.0
    assert exp.grid["noise"][0] == "none" and "walls" in exp.grid["visibility"]
    grid = {"formation": ["chevron"], "visibility": ["1.5", "pillars"], "noise": ["none", "N0.5"]}
    rows = []
    for p in exp.points(grid):
        p = {**p, "duration": SHORT}
        rows.append({**p, "trial": 0, **exp.trial(trial_seed(exp.name, p, 0), **p)})
    noisy = [r for r in rows if r["noise"] == "N0.5"]
    assert all(0 < r["error_mm"] < 200 for r in noisy)
    paths = exp.report(rows, tmp_path)
    assert sorted(p.suffix for p in paths) == [".csv", ".md", ".png", ".png"]
    md = (tmp_path / "kennedy_quadrotors.md").read_text()
    assert "proportion triangular" in md and "whole team rigid" in md and "pillars" in md
    assert all(p.stat().st_size > 10_000 for p in paths if p.suffix == ".png")


def test_bad_parameters():
    with pytest.raises(ValueError, match="formation"):
        kq.formation_slots("blob")
    with pytest.raises(ValueError, match="noise"):
        kq.quadrotors_trial(0, "grid", "2", "X1", duration=0.2)
    with pytest.raises(ValueError, match="visibility"):
        kq.quadrotors_trial(0, "grid", "fog", "none", duration=0.2)
