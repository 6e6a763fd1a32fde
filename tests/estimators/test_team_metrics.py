"""Errors, coverage and consistency of team localization."""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.estimators.team_metrics import localization_errors, relative_pose_errors, to_team_frame


def test_nees_of_honest_gaussian_errors_is_the_dimension():
    rng = np.random.default_rng(0)
    T, N = 4000, 3
    sig = np.array([0.1, 0.2, 0.0, 0.05])
    truth_p, truth_y = np.zeros((T, N, 3)), np.zeros((T, N))
    pos = truth_p + rng.normal(size=(T, N, 3)) * sig[:3]
    yaw = rng.normal(size=(T, N)) * sig[3]
    cov = np.broadcast_to(np.diag(sig**2), (T, N, 4, 4))
    m = localization_errors(pos, yaw, cov, np.ones((T, N), bool), truth_p, truth_y)
    assert m.nees_expected == 3 and m.nees_ratio == pytest.approx(1.0, abs=0.05)
    assert m.position_rmse == pytest.approx(np.sqrt(0.1**2 + 0.2**2), rel=0.03)
    # Overconfident covariances show as a large NEES.
    m2 = localization_errors(pos, yaw, cov / 4, np.ones((T, N), bool), truth_p, truth_y)
    assert m2.nees_ratio == pytest.approx(4.0, rel=0.05)


def test_coverage_counts_from_the_tie_tick():
    loc = np.zeros((10, 2), bool)
    loc[5:, 0] = True
    loc[:, 1] = True
    z = np.zeros((10, 2, 3))
    m = localization_errors(
        z,
        np.zeros((10, 2)),
        np.broadcast_to(np.eye(4), (10, 2, 4, 4)),
        loc,
        z,
        np.zeros((10, 2)),
        tie=np.array([5, 0]),
    )
    assert m.coverage == pytest.approx(15 / 20) and m.coverage_after_tie == 1.0


def test_team_frame_and_relative_errors():
    rng = np.random.default_rng(1)
    P = rng.normal(size=(5, 3, 3))
    Y = rng.uniform(-3, 3, (5, 3))
    tp, ty = to_team_frame(P, Y)
    assert np.allclose(tp[0, 0, :2], 0) and ty[0, 0] == pytest.approx(0)
    # Relative errors do not depend on the frame: truth in two frames gives zero error.
    err = relative_pose_errors(tp, ty, np.ones((5, 3), bool), P, Y)
    assert err.shape == (5 * 6,) and err.max() < 1e-12
