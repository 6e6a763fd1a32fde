"""The synthetic Shames et al. landmark experiments: seeded flat rows, the paper's geometry,
reports render."""

import math

import numpy as np
import pytest

from teamloc.estimators.landmarks import jacobian_min_singular_value, two_landmark_solutions
from teamloc.experiments.papers import shames_landmarks as sl
from teamloc.experiments.registry import get, run_serial, trial_seed


def _flat(row):
    return all(isinstance(v, int | float | bool | str) for v in row.values())


def _untimed(r):
    return {k: v for k, v in r.items() if not k.startswith("time")}


@pytest.mark.parametrize("name", [sl.COUNTS, sl.AGENTS, sl.LANDMARKS_EXP, sl.SENSITIVITY])
def test_trials_are_seeded_and_flat(name):
    exp = get(name)
    point = next(exp.points())
    seed = trial_seed(name, point, 0)
    row = exp.trial(seed, **point)
    assert _flat(row) and _untimed(row) == _untimed(exp.trial(seed, **point))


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


def test_formation_measurements_are_the_true_geometry_without_noise():
    rng = np.random.default_rng(0)
    ang, E, D = sl.formation_measurements(sl.PAPER_AGENTS, sl.LANDMARKS[:3], [(0, 2)], rng, 0.0)
    P, L = sl.PAPER_AGENTS, sl.LANDMARKS
    for i, j, k, th in ang:
        a, b = L[int(j)] - P[int(i)], L[int(k)] - P[int(i)]
        assert th == pytest.approx(math.atan2(a[0] * b[1] - a[1] * b[0], a @ b))
    np.testing.assert_allclose(D, np.linalg.norm(P[E[:, 0]] - P[E[:, 1]], axis=1))


def test_special_instances_are_singular_and_cocircular():
    # Fig. 5(a): the tangency makes a double root; Fig. 5(b): a continuum, no finite set.
    tangent = sl.tangency_instance()
    assert abs(jacobian_min_singular_value(tangent, sl.L_PAPER)) < 1e-6
    T = sl.cocircular_instance()
    centre = np.array([0.7, 0.0])
    np.testing.assert_allclose(np.linalg.norm(T - centre, axis=1), math.hypot(0.7, 1.0))
    from teamloc.estimators.landmarks import subtended_angles

    lam, _ = subtended_angles(T, sl.L_PAPER)
    d = np.array([np.linalg.norm(T[i] - T[j]) for i, j in ((0, 1), (0, 2), (1, 2))])
    assert two_landmark_solutions(lam, d, sl.L_PAPER).status != "ok"
