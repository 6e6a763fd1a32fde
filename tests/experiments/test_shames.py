"""Smoke tests of the synthetic Shames et al. experiments: seeded flat rows, reports render."""

import math

import numpy as np
import pytest

from teamloc.estimators.landmarks import jacobian_min_singular_value
from teamloc.experiments import shames_landmarks as sl
from teamloc.experiments import shames_relpose as sr
from teamloc.experiments.registry import get, run_serial, trial_seed


def _flat(row):
    return all(isinstance(v, int | float | bool | str) for v in row.values())


@pytest.mark.parametrize(
    "name",
    [sl.COUNTS, sl.AGENTS, sl.LANDMARKS_EXP, sl.SENSITIVITY, sr.NOISE, sr.VS_LINEAR],
)
def test_trials_are_seeded_and_flat(name):
    exp = get(name)
    point = next(exp.points())
    seed = trial_seed(name, point, 0)
    row = exp.trial(seed, **point)

    def untimed(r):
        return {k: v for k, v in r.items() if not k.startswith("time")}

    assert _flat(row) and untimed(row) == untimed(exp.trial(seed, **point))


def test_counts_and_sensitivity_reports(tmp_path):
    rows = run_serial(get(sl.COUNTS), trials=3)
    assert all(r["truth_found"] for r in rows)
    out = get(sl.COUNTS).report(rows, tmp_path)
    assert {p.name for p in out} == {f"{sl.COUNTS}.{e}" for e in ("md", "csv", "png")}
    rows = run_serial(get(sl.SENSITIVITY), trials=1)
    by = {r["setup"]: r for r in rows}
    assert by["paper"]["grid_max_sv"] < 1e-9  # the printed geometry: singular everywhere
    assert by["equal_angles"]["line_min_sv"] < 1e-3 * by["equal_angles"]["line_median_sv"]
    lam = [by["equal_angles"][k] for k in ("lambda_0", "lambda_1", "lambda_2_at_min")]
    assert np.ptp(lam) < 1e-3  # the zero is where all angles are equal
    assert by["generic"]["line_min_sv"] > 1e-5
    assert all(p.stat().st_size > 0 for p in get(sl.SENSITIVITY).report(rows, tmp_path))


def test_fig9_paper_geometry_is_singular_for_any_third_agent():
    rng = np.random.default_rng(0)
    for _ in range(5):
        T = np.vstack([sl.FIG9_SETUPS["paper"][0], rng.uniform([1, -50], [100, 50])])
        assert jacobian_min_singular_value(T, sl.L_FIG9) < 1e-9


def test_relpose_trajectories_and_report(tmp_path):
    a, b, p, phi = sr.epuck_pair(np.random.default_rng(1), 10)
    assert np.allclose(a[0], 0) and np.allclose(b[0], 0)
    world_b = p + b @ np.array([[math.cos(phi), math.sin(phi)], [-math.sin(phi), math.cos(phi)]])
    assert np.all(np.abs(world_b).max(0) < 2 * np.array(sr.ARENA))
    rows = run_serial(get(sr.VS_LINEAR), trials=1)
    out = get(sr.VS_LINEAR).report(rows, tmp_path)
    assert {p.name for p in out} == {f"{sr.VS_LINEAR}.{e}" for e in ("md", "csv", "png")}
    assert all(math.isfinite(r["err_p_ml"]) and r["crlb_p"] > 0 for r in rows)
