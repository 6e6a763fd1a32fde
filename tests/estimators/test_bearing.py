"""Tests for teamloc.estimators.bearing (Kennedy et al.)."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from teamloc.estimators.bearing import bearing_constraint_matrix, global_bearing_embedding


def _directions(p, edges):
    v = p[edges[:, 1]] - p[edges[:, 0]]
    return v / np.linalg.norm(v, axis=1)[:, None]


def _disc_graph(p, radius):
    dist = np.linalg.norm(p[:, None] - p[None], axis=2)
    i, j = np.nonzero(np.triu(dist < radius, 1))
    return np.c_[i, j]


def _delaunay_edges(p):
    tri = Delaunay(p).simplices
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]]), axis=1)
    return np.unique(e, axis=0)


def _same_up_to_translation_scale(x, p):
    """x is p up to translation and a positive scale (global bearings fix the rotation)."""
    xc, pc = x - x.mean(0), p - p.mean(0)
    s = np.sum(xc * pc) / np.sum(xc * xc)
    return s > 0 and np.allclose(s * xc, pc, atol=1e-9 * np.abs(pc).max())


# --- global bearings: embedding ----------------------------------------------------------------


@pytest.mark.parametrize("d", [2, 3])
def test_global_exact_recovery_up_to_translation_and_scale(d):
    rng = np.random.default_rng(10 + d)
    p = rng.uniform(0, 4, (25, d))
    e = _disc_graph(p, 2.5)
    # Mixed senses: reversing an edge and its direction is the same measurement.
    flip = rng.random(len(e)) < 0.5
    e[flip] = e[flip][:, ::-1]
    res = global_bearing_embedding(25, e, _directions(p, e), d=d)
    assert res.rigid and res.connected and res.nullspace_exact
    assert res.nullspace_dim == d + 1
    assert res.positions.shape == (25, d)
    assert _same_up_to_translation_scale(res.positions, p)
    # Normalisation contract: centred, RMS radius 1, edges along (not against) their directions.
    assert np.allclose(res.positions.mean(0), 0, atol=1e-12)
    assert np.isclose(np.sqrt((res.positions**2).sum(1).mean()), 1.0)
    assert res.n_reversed == 0 and res.residual < 1e-10


@pytest.mark.parametrize("d", [2, 3])
def test_ranges_fix_the_scale(d):
    rng = np.random.default_rng(3)
    p = rng.uniform(0, 4, (15, d))
    e = _disc_graph(p, 3.0)
    ranges = np.full(len(e), np.nan)
    ranges[[0, 3]] = np.linalg.norm(p[e[[0, 3], 1]] - p[e[[0, 3], 0]], axis=1)
    res = global_bearing_embedding(15, e, _directions(p, e), d=d, ranges=ranges)
    assert np.allclose(res.positions, p - p.mean(0), atol=1e-9)
    assert res.scale > 1.0


def test_sparse_path_matches_truth_on_a_large_triangulation():
    rng = np.random.default_rng(4)
    p = rng.uniform(0, 10, (800, 2))  # 1600 unknowns: the sparse Lanczos path
    e = _delaunay_edges(p)
    res = global_bearing_embedding(800, e, _directions(p, e))
    assert res.rigid and res.nullspace_dim == 3
    assert _same_up_to_translation_scale(res.positions, p)


def test_noise_gives_least_squares_estimate_with_small_error():
    rng = np.random.default_rng(5)
    p = rng.uniform(0, 4, (30, 2))
    e = _disc_graph(p, 2.0)
    u = _directions(p, e)
    phi = np.arctan2(u[:, 1], u[:, 0]) + rng.normal(0, np.deg2rad(0.5), len(e))
    noisy = np.c_[np.cos(phi), np.sin(phi)]
    ranges = np.linalg.norm(p[e[:, 1]] - p[e[:, 0]], axis=1)
    res = global_bearing_embedding(30, e, noisy, ranges=ranges)
    err = np.linalg.norm(res.positions - (p - p.mean(0)), axis=1)
    assert err.mean() < 0.05  # metres, for 0.5 deg noise on ~1 m edges
    # Noise destroys the exact scale mode: reported, not hidden.
    assert res.nullspace_dim == 2 and res.rigid and res.residual > 1e-4
    loose = global_bearing_embedding(30, e, noisy, ranges=ranges, tol=0.05)
    assert loose.nullspace_dim == 3 and loose.rigid


def test_weights_do_not_change_a_consistent_solution():
    rng = np.random.default_rng(6)
    p = rng.uniform(0, 4, (12, 2))
    e = _disc_graph(p, 3.0)
    a = global_bearing_embedding(12, e, _directions(p, e))
    b = global_bearing_embedding(12, e, _directions(p, e), weights=rng.uniform(0.1, 10, len(e)))
    assert np.allclose(a.positions, b.positions, atol=1e-9)


@pytest.mark.parametrize(
    "name, p, e, null",
    [
        # 4-cycle: one flex (the ratio of the two side pairs) on top of translation and scale.
        ("4-cycle", [[0, 0], [2, 0], [3, 2], [0, 1]], [[0, 1], [1, 2], [2, 3], [3, 0]], 4),
        ("parallelogram", [[0, 0], [2, 0], [3, 1], [1, 1]], [[0, 1], [1, 2], [2, 3], [3, 0]], 4),
        # Collinear triangle: all three constraints are the same line, the middle node slides.
        ("collinear", [[0, 0], [1, 0], [3, 0]], [[0, 1], [1, 2], [0, 2]], 4),
        # A pendant node slides along its only edge.
        ("pendant", [[0, 0], [1, 0], [0, 1], [2, 2]], [[0, 1], [1, 2], [0, 2], [2, 3]], 4),
        ("triangle", [[0, 0], [1, 0], [0, 1]], [[0, 1], [1, 2], [0, 2]], 3),
    ],
)
def test_flexible_and_degenerate_frameworks(name, p, e, null):
    p, e = np.asarray(p, float), np.asarray(e)
    res = global_bearing_embedding(len(p), e, _directions(p, e))
    assert res.nullspace_dim == null, name
    assert res.rigid == (null == 3), name
    assert res.residual < 1e-10


def test_disconnected_graph_is_not_rigid():
    p = np.array([[0, 0], [1, 0], [0, 1], [5, 5], [6, 5], [5, 6]], float)
    e = np.array([[0, 1], [1, 2], [0, 2], [3, 4], [4, 5], [3, 5]])
    res = global_bearing_embedding(6, e, _directions(p, e))
    # Each triangle keeps its own translation and scale.
    assert not res.connected and not res.rigid and res.nullspace_dim == 6


def test_constraint_matrix_is_eq3_and_brands_matrix():
    rng = np.random.default_rng(7)
    p = rng.normal(size=(6, 3))
    e = np.array([[0, 1], [1, 2], [2, 0], [3, 4], [4, 5], [0, 5], [2, 4]])
    u = _directions(p, e)
    A = bearing_constraint_matrix(6, e, u)
    assert A.shape == (2 * len(e), 18)
    assert np.allclose(A @ p.ravel(), 0, atol=1e-12)
    # Theorem 1: A^T A equals Brand's H_E, built here from the paper's cross-product rows (eq. 2).
    H = np.zeros((18, 18))
    for (i, j), d in zip(e, u, strict=True):
        cx = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
        B = np.zeros((3, 18))
        B[:, 3 * i : 3 * i + 3], B[:, 3 * j : 3 * j + 3] = -cx, cx
        H += B.T @ B
    assert np.allclose((A.T @ A).toarray(), H)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n=1), "n must be at least 2"),
        (dict(n=2.5), "n must be an integer"),
        (dict(edges=[[0, 1, 2]]), r"edges must have shape \(m, 2\)"),
        (dict(edges=[[0, 7], [1, 2]]), "outside"),
        (dict(edges=[[0, 0], [1, 2]]), "self-loops"),
        (dict(edges=np.zeros((0, 2), int)), "empty"),
        (dict(directions=[[1, 0]]), r"directions must have shape"),
        (dict(directions=[[1, 0], [0, 0]]), "zero-length"),
        (dict(directions=[[1, 0], [np.nan, 1]]), "NaN"),
        (dict(d=4), "d must be 2 or 3"),
        (dict(ranges=[1.0]), "ranges must have shape"),
        (dict(ranges=[np.nan, np.nan]), "no finite entry"),
        (dict(ranges=[-1.0, np.nan]), "positive"),
        (dict(weights=[1.0, 0.0]), "weights must be finite and positive"),
        (dict(tol=-1.0), "tol"),
    ],
)
def test_global_bad_input_names_the_problem(kwargs, match):
    args = dict(n=3, edges=[[0, 1], [1, 2]], directions=[[1, 0], [0, 1]])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        global_bearing_embedding(**args)
