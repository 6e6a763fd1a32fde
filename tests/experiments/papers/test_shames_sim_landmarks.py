"""Shames et al. landmark localization on MuJoCo e-pucks: seeded flat trials, sane errors,
tracking, reports."""

import math

import numpy as np
import pytest

from teamloc.experiments.papers import shames_sim_landmarks as sl
from teamloc.experiments.registry import get, trial_seed

NAMES = [sl.AGENTS, sl.LANDMARKS_EXP, sl.TRACKING]


def _untimed(row):
    return {k: v for k, v in row.items() if not k.startswith("time")}


@pytest.fixture(scope="module")
def first_rows():
    """One trial at each experiment's first grid point (and its seed)."""
    out = {}
    for name in NAMES:
        exp = get(name)
        point = next(exp.points())
        seed = trial_seed(name, point, 0)
        out[name] = (point, seed, exp.trial(seed, **point))
    return out


@pytest.mark.parametrize("name", NAMES)
def test_trials_are_seeded_and_flat(name, first_rows):
    point, seed, row = first_rows[name]
    assert all(isinstance(v, int | float | bool | str) for v in row.values())
    # Same seed, same physics and noise: the same row (timings aside).
    if name == sl.AGENTS:
        assert _untimed(get(name).trial(seed, **point)) == _untimed(row)


def test_formation_scenario_starts_in_formation():
    sc = sl.formation_scenario(np.random.default_rng(3), 4, 3, 0.5, 2.0)
    lead = np.array(sc["robots"][0]["poses"][0])
    c, s = math.cos(lead[2]), math.sin(lead[2])
    for p, off in zip(sc["robots"][1]["poses"], sc["robots"][1]["offsets"], strict=True):
        np.testing.assert_allclose(p[:2], lead[:2] + np.array([[c, -s], [s, c]]) @ off)
    assert len(sc["arena"]["landmarks"]) == 3
    assert sc["sensors"]["landmark_bearing"]["noise"]["std_deg"] == 0.5
    with pytest.raises(ValueError, match="agents"):
        sl.formation_scenario(np.random.default_rng(0), 7, 2, 0.1, 1.0)


def test_static_errors_are_small_at_low_noise(first_rows):
    _, _, row = first_rows[sl.AGENTS]  # 3 agents, 0.1 deg
    exact = np.array([row[f"err_exact_{k}"] for k in range(5)])
    ml = np.array([row[f"err_ml_{k}"] for k in range(5)])
    assert np.isfinite(exact).sum() >= 2 and np.nanmax(exact) < 0.15
    assert np.all(np.isfinite(ml) == np.isfinite(exact)) and row["mean_solutions_exact"] >= 2
    _, _, row = first_rows[sl.LANDMARKS_EXP]  # 2 landmarks, 0.1 deg: the same kind of run
    assert np.nanmedian([row[f"err_ml_{k}"] for k in range(5)]) < 0.15


def test_track_sigma_grows_with_the_noise():
    assert sl.track_sigma(0.1) < sl.track_sigma(1.0) and sl.track_sigma(0.0) == pytest.approx(0.05)


def test_tracking_mirror_pair_needs_a_heading(first_rows):
    _, _, row = first_rows[sl.TRACKING]  # 0.1 deg
    assert row["fraction_used"] > 0.3
    # The reflection in the landmarks' bisector moves every agent by the same distances:
    # continuity and step lengths never single out a branch of the signed solution sets.
    for m in ("continuity", "steps"):
        assert row[f"true_signed_{m}"] == 0 and row[f"wrong_signed_{m}"] == 0
        assert row[f"branches_end_signed_{m}"] >= 2
    assert row["solutions_orientation"] <= row["solutions_signed"] / 2 + 1e-9
    assert row["true_orientation_steps"] > 0.5 and row["true_bearings_steps"] > 0.5
    assert row["oracle_err_signed"] < 0.1


def test_reports_render(tmp_path, first_rows):
    for name in NAMES:
        point, _, row = first_rows[name]
        rows = [{**point, "trial": 0, **row}, {**point, "trial": 1, **row}]
        paths = get(name).report(rows, tmp_path)
        assert paths[0].suffix == ".md" and all(p.stat().st_size > 0 for p in paths)
        assert "|---" in paths[0].read_text()
