"""Shames et al. relative pose on MuJoCo e-pucks: seeded rows, sane errors, calibration,
reports."""

import math

import pytest

from teamloc.experiments.papers import shames_sim_relpose as sr
from teamloc.experiments.registry import get, trial_seed

NAMES = [sr.NOISE, sr.VS_LINEAR]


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


def test_trials_are_seeded_and_flat(first_rows):
    point, seed, row = first_rows[sr.NOISE]
    assert all(isinstance(v, int | float | bool | str) for v in row.values())
    # Same seed, same physics and noise: the same row (timings aside).
    assert _untimed(get(sr.NOISE).trial(seed, **point)) == _untimed(row)


def test_pair_scenario_lasts_the_ranges():
    sc = sr.pair_scenario(3, 0.1, 0.35, n=5)
    assert sc["duration"] == 4 * sr.EVERY / 20.0
    assert sc["sensors"]["range"]["noise_std"] == 0.1
    assert sc["sensors"]["odometry"]["tick_noise_std"] == 0.35


def test_relpose_is_accurate_at_low_range_noise(first_rows):
    _, _, row = first_rows[sr.VS_LINEAR]  # sigma_range 0.01 m, odometry 0.01 m
    assert row["ranges"] == sr.N_RANGES and row["odom_rms"] < 0.05
    assert row["err_p_ml"] < 0.2 and row["err_p_ml"] < row["err_p_linear"]
    assert row["crlb_p"] < 0.2
    assert sr.tick_noise_for(math.sqrt(0.1)) == sr.TICK_NOISE[0.3162]
    with pytest.raises(ValueError, match="calibration"):
        sr.tick_noise_for(0.05)


def test_reports_render(tmp_path, first_rows):
    for name in NAMES:
        point, _, row = first_rows[name]
        rows = [{**point, "trial": 0, **row}, {**point, "trial": 1, **row}]
        paths = get(name).report(rows, tmp_path)
        assert paths[0].suffix == ".md" and all(p.stat().st_size > 0 for p in paths)
        text = paths[0].read_text()
        assert "|---" in text and "realised odometry RMS" in text
