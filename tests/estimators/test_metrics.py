"""Tests for teamloc.estimators.metrics."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teamloc.estimators.metrics import align, angle_difference, component_error, rms, rmse


def _random_rotation(rng, d):
    if d == 2:
        a = rng.uniform(-np.pi, np.pi)
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()


@pytest.mark.parametrize("d", [2, 3])
def test_similarity_recovered_exactly(d):
    rng = np.random.default_rng(d)
    X = rng.normal(size=(12, d))
    R, s, t = _random_rotation(rng, d), 2.7, rng.normal(size=d)
    Y = s * X @ R.T + t
    a = align(X, Y)
    assert np.allclose(a.rotation, R) and np.isclose(a.scale, s) and np.allclose(a.translation, t)
    assert a.rms < 1e-12 and not a.reflected
    assert np.allclose(a.apply(X[:3]), Y[:3])


@pytest.mark.parametrize("d", [2, 3])
def test_rigid_alignment_keeps_unit_scale(d):
    rng = np.random.default_rng(10 + d)
    X = rng.normal(size=(10, d))
    R = _random_rotation(rng, d)
    Y = 2.0 * X @ R.T
    a = align(X, Y, scale=False)
    assert a.scale == 1.0 and np.allclose(a.rotation, R)
    assert a.rms > 0.5  # the scale mismatch is an error, not absorbed


def test_translation_and_scale_only():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(8, 2))
    a = align(X, 3 * X + [1, 2], rotation=False)
    assert np.allclose(a.rotation, np.eye(2)) and np.isclose(a.scale, 3) and a.rms < 1e-12
    # A rotated copy cannot be explained without a rotation.
    assert align(X, X[:, ::-1] * [-1, 1], rotation=False, scale=False).rms > 0.1
    with pytest.raises(ValueError, match="not positive"):
        align(X, -X, rotation=False)


@pytest.mark.parametrize("d", [2, 3])
def test_reflection_is_not_hidden_unless_allowed(d):
    rng = np.random.default_rng(20 + d)
    X = rng.normal(size=(15, d))
    mirror = np.eye(d)
    mirror[0, 0] = -1
    Y = X @ mirror
    proper = align(X, Y)
    assert not proper.reflected and np.isclose(np.linalg.det(proper.rotation), 1)
    assert proper.rms > 0.1
    free = align(X, Y, reflection=True)
    assert free.reflected and free.rms < 1e-12


def test_weights_favour_the_heavy_points():
    rng = np.random.default_rng(5)
    X = rng.normal(size=(10, 2))
    Y = X.copy()
    Y[0] += 5.0  # one outlier
    w = np.ones(10)
    w[0] = 1e-9
    a = align(X, Y, weights=w)
    assert np.allclose(a.residuals[1:], 0, atol=1e-6) and a.residuals[0] > 4


def test_component_error_aligns_each_component_separately():
    rng = np.random.default_rng(6)
    truth = rng.uniform(0, 4, (8, 2))
    c1 = (np.array([0, 1, 2, 3]), 0.1 * truth[:4] + 7)
    R = _random_rotation(rng, 2)
    c2 = (np.array([3, 4, 5, 6, 7]), 3.0 * truth[3:] @ R.T)
    err = component_error([c1, c2], truth)
    assert err.mean < 1e-12 and err.n_points == 9 and err.n_components == 2
    # A known perturbation of one point: error appears, pooled over all points.
    bad = (c1[0], c1[1].copy())
    bad[1][0] += 0.005  # 0.05 in truth units (the component is at scale 0.1)
    e = component_error([bad, c2], truth)
    assert 0 < e.mean < 0.05 and np.isclose(e.rms, np.sqrt(e.mean_squared))


def test_component_error_accepts_result_objects():
    class C:
        nodes = np.array([0, 1, 2])
        positions = np.array([[0.0, 0], [1, 0], [0, 1]])

    assert component_error([C()], np.array([[0.0, 0], [2, 0], [0, 2]])).mean < 1e-12


def test_helpers():
    assert np.isclose(rms([3.0, -4.0]), np.sqrt(12.5))
    assert np.allclose(rms(np.array([[3.0, 4.0], [0, 0]]), axis=1), [np.sqrt(12.5), 0])
    assert np.isclose(rmse([[0.0, 0], [0, 0]], [[3.0, 4], [0, 0]]), np.sqrt(12.5))
    d = angle_difference(np.pi - 0.1, -np.pi + 0.1)
    assert np.isclose(d, -0.2)
    assert -np.pi <= angle_difference(np.pi, 0) < np.pi


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: align(np.zeros((3, 2)), np.zeros((4, 2))), "shapes differ"),
        (lambda: align(np.zeros((3, 4)), np.zeros((3, 4))), r"shape \(n, 2\)"),
        (lambda: align([[np.nan, 0]], [[0, 0]]), "NaN"),
        (lambda: align(np.zeros((3, 2)), np.ones((3, 2))), "coincide"),
        (lambda: align(np.eye(2), np.eye(2), weights=[1, -1]), "weights"),
        (lambda: component_error([], np.zeros((2, 2))), "no components"),
        (lambda: component_error([([0], [[0, 0]])], np.zeros((2, 2))), "at least two"),
        (lambda: component_error([([0, 5], np.eye(2))], np.zeros((2, 2))), "outside"),
        (lambda: rmse([1, 2], [1, 2, 3]), "shapes differ"),
    ],
)
def test_bad_input_names_the_problem(call, match):
    with pytest.raises(ValueError, match=match):
        call()
