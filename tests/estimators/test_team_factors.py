"""Factor models and the block-tridiagonal solvers of team localization."""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.estimators import team_factors as tf

AIR = np.array([False, True, False])
ZFIX = np.array([0.03, 0.0, 0.05])
EYE_DZ = np.array([0.0075, 0.0, 0.01])
LANDMARKS = np.array([[2.0, 1.0, 0.3], [-1.0, 2.0, 0.0]])


def _poses(rng):
    X = np.zeros((3, 4))
    X[:, :2] = rng.uniform(-1, 1, (3, 2))
    X[:, 3] = rng.uniform(-np.pi, np.pi, 3)
    X[1, 2] = 1.2
    X[[0, 2], 2] = ZFIX[[0, 2]]
    return X


def _h(kind, X, a, ib, b, oa, ob):
    j = np.zeros(4)
    return tf._predict(
        kind, X[a], X[ib], oa, ob, LANDMARKS, b, ZFIX, EYE_DZ, AIR, a, ib, j, j.copy()
    )


@pytest.mark.parametrize("kind", range(6))
def test_jacobians_match_finite_differences(kind):
    rng = np.random.default_rng(kind)
    eps = 1e-6
    for _ in range(20):
        X = _poses(rng)
        a, b = (0, 1) if kind < 3 else (int(rng.integers(3)), int(rng.integers(2)))
        ib = b if kind < 3 else a
        oa, ob = rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3)
        ja, jb = np.zeros(4), np.zeros(4)
        tf._predict(kind, X[a], X[ib], oa, ob, LANDMARKS, b, ZFIX, EYE_DZ, AIR, a, ib, ja, jb)
        for robot, jac in ((a, ja), (ib, jb)):
            if robot == ib and kind >= 3:
                assert not jb.any()
                continue
            for c in range(4):
                if c == 2 and not AIR[robot]:
                    continue  # a ground robot's height is not a state
                Xp, Xm = X.copy(), X.copy()
                Xp[robot, c] += eps
                Xm[robot, c] -= eps
                hp, hm = _h(kind, Xp, a, ib, b, oa, ob), _h(kind, Xm, a, ib, b, oa, ob)
                fd = tf._residual(kind, hp, hm) / (2 * eps)
                assert fd == pytest.approx(jac[c], abs=1e-7), (robot, c)


def test_predictions_are_the_geometry():
    X = np.array([[0.0, 0.0, 0.0, np.pi / 2], [1.0, 1.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    zfix, eye = np.zeros(3), np.zeros(3)
    air = np.array([False, True, False])
    j = np.zeros(4)
    z0 = np.zeros(3)
    az = tf._predict(
        tf.AZIMUTH, X[0], X[1], z0, z0, LANDMARKS, 1, zfix, eye, air, 0, 1, j, j.copy()
    )
    el = tf._predict(
        tf.ELEVATION, X[0], X[1], z0, z0, LANDMARKS, 1, zfix, eye, air, 0, 1, j, j.copy()
    )
    rg = tf._predict(tf.RANGE, X[0], X[1], z0, z0, LANDMARKS, 1, zfix, eye, air, 0, 1, j, j.copy())
    assert az == pytest.approx(np.pi / 4 - np.pi / 2)  # 45 deg in the world, the robot faces +y
    assert el == pytest.approx(np.arctan2(1.0, np.sqrt(2.0)))
    assert rg == pytest.approx(np.sqrt(3.0))
    # A motion offset moves the observer before it measures: 1 m forward along +y.
    off = np.array([1.0, 0.0, 0.0])
    rg2 = tf._predict(
        tf.RANGE, X[0], X[1], off, z0, LANDMARKS, 1, zfix, eye, air, 0, 1, j, j.copy()
    )
    assert rg2 == pytest.approx(np.sqrt(1 + 0 + 1))


def _random_system(K, n, rng, sparse_b=True):
    D = np.empty((K, n, n))
    B = np.zeros((K, n, n))
    for k in range(K):
        A = rng.normal(size=(n, n))
        D[k] = A @ A.T + n * np.eye(n)
        if sparse_b:
            for r in range(0, n, 3):
                blk = rng.normal(0, 0.3, (3, 3))[: n - r, : n - r]
                B[k, r : r + 3, r : r + 3] = blk
        else:
            B[k] = rng.normal(0, 0.3, (n, n))
    B[-1] = 0.0
    return D, B, rng.normal(size=(K, n))


def _dense(D, B):
    K, n = D.shape[:2]
    H = np.zeros((K * n, K * n))
    for k in range(K):
        H[k * n : (k + 1) * n, k * n : (k + 1) * n] = D[k]
        if k < K - 1:
            H[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = B[k]
            H[(k + 1) * n : (k + 2) * n, k * n : (k + 1) * n] = B[k].T
    return H


@pytest.mark.parametrize("K, n, sparse_b", [(1, 3, True), (6, 9, True), (5, 7, False)])
def test_block_tridiagonal_solve_equals_the_dense_solve(K, n, sparse_b):
    D, B, g = _random_system(K, n, np.random.default_rng(K * n))
    delta, cov, ok = tf.solve_block_tridiagonal(D, B, g)
    H = _dense(D, B)
    assert ok
    np.testing.assert_allclose(delta.ravel(), np.linalg.solve(H, -g.ravel()), atol=1e-12)
    np.testing.assert_allclose(cov, np.linalg.inv(H)[-n:, -n:], atol=1e-12)


def test_a_partial_sweep_equals_a_full_one():
    D, B, g = _random_system(8, 6, np.random.default_rng(3))
    full = np.empty_like(D)
    assert tf._factor_blocks(D, B, full, 0)
    part = full.copy()
    D2 = D.copy()
    D2[5] += np.eye(6)  # change block 5: blocks 0-4 of the sweep stay valid
    assert tf._factor_blocks(D2, B, part, 5)
    again = np.empty_like(D)
    assert tf._factor_blocks(D2, B, again, 0)
    np.testing.assert_allclose(part, again, atol=1e-13)
    np.testing.assert_allclose(
        tf._solve_factored(B, part, g).ravel(),
        np.linalg.solve(_dense(D2, B), -g.ravel()),
        atol=1e-12,
    )


def test_an_indefinite_system_is_reported():
    D, B, g = _random_system(3, 4, np.random.default_rng(4))
    D[1] = -np.eye(4)
    delta, _, ok = tf.solve_block_tridiagonal(D, B, g)
    assert not ok and not delta.any()


def test_gate_is_the_innovation_mahalanobis_distance():
    rng = np.random.default_rng(5)
    X = _poses(rng)
    col = np.array([[0, 1, -1, 2], [3, 4, 5, 6], [7, 8, -1, 9]])
    A = rng.normal(size=(10, 10))
    P = A @ A.T * 1e-3
    kind = np.array([tf.AZIMUTH, tf.RANGE, tf.LANDMARK_AZIMUTH])
    a, b = np.array([0, 2, 1]), np.array([1, 0, 0])
    z = np.array([0.3, 1.0, -0.2])
    sigma = np.array([0.01, 0.02, 0.01])
    o = np.zeros((3, 3))
    d2 = tf._gate(kind, a, b, z, sigma, o, o, X, P, col, LANDMARKS, ZFIX, EYE_DZ, AIR)
    pa, pb = X[a], X[np.where(kind < 3, b, a)]
    r, ja, jb = tf.measurement_jacobians(kind, a, b, z, o, o, pa, pb, LANDMARKS, ZFIX, EYE_DZ, AIR)
    for k in range(3):
        J = np.zeros(10)
        for c in range(4):
            if col[a[k], c] >= 0:
                J[col[a[k], c]] += ja[k, c]
            if kind[k] < 3 and col[b[k], c] >= 0:
                J[col[b[k], c]] += jb[k, c]
        assert d2[k] == pytest.approx(r[k] ** 2 / (J @ P @ J + sigma[k] ** 2), rel=1e-10)


def test_odometry_factor_is_zero_at_the_measured_increment():
    X = np.array([[[0.0, 0.0, 0.0, 0.5]], [[0.0, 0.0, 0.0, 0.5]]])
    c, s = np.cos(0.5), np.sin(0.5)
    X[1, 0, :2] = [c * 0.1, s * 0.1]  # 0.1 m straight ahead
    col = np.array([[0, 1, -1, 2]])
    D, B, g = np.zeros((2, 3, 3)), np.zeros((2, 3, 3)), np.zeros((2, 3))
    info = np.diag([1e4, 1e4, 0.0, 1e3])[None]
    cost = tf._accumulate_odometry(
        X,
        np.array([0]),
        np.array([0]),
        np.array([[0.1, 0.0, 0.0, 0.0]]),
        info,
        col,
        D,
        B,
        g,
        False,
        np.inf,
    )
    assert cost == pytest.approx(0.0, abs=1e-20) and np.abs(g).max() < 1e-9
    # The Hessian couples the poses (information of the increment) and is PSD.
    H = _dense(D, B)
    assert np.linalg.eigvalsh(H).min() > -1e-9 and np.abs(B[0]).max() > 0
