"""Tests for teamloc.estimators.bearing (Kennedy et al.)."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from teamloc.estimators.bearing import (
    angle_constraint_matrix,
    bearing_constraint_matrix,
    global_bearing_embedding,
    relative_bearing_embedding,
    rigid_components,
    rigid_components_reference,
    triangle_constraint_matrix,
)
from teamloc.estimators.metrics import component_error
from teamloc.estimators.rigidity import bar_rigid_components, pebble_game_components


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
        (dict(n=1), "n must be an integer number of nodes >= 2"),
        (dict(n=2.5), "n must be an integer"),
        (dict(edges=[[0, 1, 2]]), r"edges must have shape \(m, 2\)"),
        (dict(edges=[[0, 7], [1, 2]]), r"edges must hold node indices in \[0, 3\)"),
        (dict(edges=[[0, 0], [1, 2]]), "self-loops"),
        (dict(edges=np.zeros((0, 2), int)), "empty"),
        (dict(directions=[[1, 0]]), r"directions must have shape"),
        (dict(directions=[[1, 0], [0, 0]]), "zero-length"),
        (dict(directions=[[1, 0], [np.nan, 1]]), "NaN"),
        (dict(d=4), "d must be 2 or 3"),
        (dict(ranges=[1.0]), "ranges must have shape"),
        (dict(ranges=[np.nan, np.nan]), "no finite entry"),
        (dict(ranges=[-1.0, np.nan]), "positive"),
        (dict(weights=[1.0, 0.0]), "weights must be positive and finite"),
        (dict(tol=-1.0), "tol"),
    ],
)
def test_global_bad_input_names_the_problem(kwargs, match):
    args = dict(n=3, edges=[[0, 1], [1, 2]], directions=[[1, 0], [0, 1]])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        global_bearing_embedding(**args)


# --- global bearings: maximal rigid components ------------------------------------------------


def _partition(components):
    return sorted(tuple(c.edges.tolist()) for c in components)


def _check_components(components, p, e):
    """Contract checks shared by every case: a partition of the edges, nodes = endpoints,
    each embedding equal to the truth up to translation and scale."""
    all_edges = np.sort(np.concatenate([c.edges for c in components]))
    assert np.array_equal(all_edges, np.arange(len(e)))
    for c in components:
        assert np.array_equal(c.nodes, np.unique(e[c.edges]))
        assert c.positions.shape == (len(c.nodes), p.shape[1])
        assert _same_up_to_translation_scale(c.positions, p[c.nodes])


def _both(p, e, **kw):
    u = _directions(p, e)
    fast = rigid_components(len(p), e, u, **kw)
    ref = rigid_components_reference(len(p), e, u, **kw)
    assert _partition(fast) == _partition(ref)
    _check_components(fast, p, e)
    _check_components(ref, p, e)
    return fast


def test_two_triangles_sharing_a_vertex_are_two_components():
    p = np.array([[0, 0], [1, 0], [0.5, 1], [2, 0.2], [1.6, 1.1]])
    e = np.array([[0, 1], [1, 2], [0, 2], [1, 3], [3, 4], [1, 4]])
    comps = _both(p, e)
    assert _partition(comps) == [(0, 1, 2), (3, 4, 5)]
    assert [c.nodes.tolist() for c in comps] == [[0, 1, 2], [1, 3, 4]]
    assert not any(c.degenerate for c in comps)


@pytest.mark.parametrize(
    "p",
    [
        [[0, 0], [2, 0], [3, 2], [0, 1]],
        # The parallelogram trap: opposite sides keep equal lengths in every solution, yet the
        # sides are not rigid together.
        [[0, 0], [2, 0], [3, 1], [1, 1]],
    ],
)
def test_four_cycle_is_four_single_edge_components(p):
    e = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    comps = _both(np.asarray(p, float), e)
    assert _partition(comps) == [(0,), (1,), (2,), (3,)]


def test_pendant_edge_is_its_own_component():
    p = np.array([[0, 0], [1, 0], [0.3, 0.9], [2, 2]])
    e = np.array([[0, 1], [1, 2], [2, 0], [2, 3], [3, 2]])  # the pendant measured both ways
    comps = _both(p, e)
    assert _partition(comps) == [(0, 1, 2), (3, 4)]


def test_disconnected_graph_and_isolated_nodes():
    p = np.array([[0, 0], [1, 0], [0, 1], [5, 5], [6, 5], [5, 6], [9, 9], [3, 3]], float)
    e = np.array([[0, 1], [1, 2], [0, 2], [3, 4], [4, 5], [3, 5], [5, 7]])  # node 6 isolated
    comps = _both(p, e)
    assert [c.nodes.tolist() for c in comps] == [[0, 1, 2], [3, 4, 5], [5, 7]]


def test_collinear_triangle_splits_and_is_flagged():
    p = np.array([[0, 0], [1, 0], [3, 0], [1, 2]])
    e = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [3, 1]])
    # Generically (pebble game) all five edges are one rigid body; on this geometry nodes 0, 1,
    # 2 are collinear and node 1 can slide, so only the triangle 0-1-3 stays rigid.
    assert len(pebble_game_components(4, e, 2, 3).components) == 1
    comps = _both(p, e)
    assert _partition(comps) == [(0, 3, 4), (1,), (2,)]
    assert all(c.degenerate for c in comps)


def test_prism_with_concurrent_legs_flexes_by_a_homothety():
    # Two triangles joined by three legs whose lines meet in one point: scaling one triangle
    # about that point keeps every direction, so the generically rigid prism splits.
    c = np.array([1.0, 2.0 / 3.0])
    t0 = np.array([[0, 0], [2, 0], [1, 2]], float)
    e = np.array([[0, 1], [1, 2], [0, 2], [3, 4], [4, 5], [3, 5], [0, 3], [1, 4], [2, 5]])
    p = np.r_[t0, c + 1.7 * (t0 - c)]
    assert _partition(_both(p, e)) == [(0, 1, 2), (3, 4, 5), (6,), (7,), (8,)]
    p[3] += [0.1, 0.3]  # generic legs: one rigid body
    assert _partition(_both(p, e)) == [tuple(range(9))]


@pytest.mark.parametrize("d", [2, 3])
def test_fast_equals_reference_on_random_graphs(d):
    rng = np.random.default_rng(100 + d)
    nontrivial = 0
    for _ in range(25):
        n = int(rng.integers(5, 30))
        p = rng.uniform(0, 1, (n, d))
        e = _disc_graph(p, rng.uniform(0.25, 0.6))
        if len(e) == 0:
            continue
        e = e[rng.permutation(len(e))]
        comps = _both(p, e)
        nontrivial += sum(len(c.nodes) > 2 for c in comps)
        # Every input edge lies in exactly one component, two components share <= 1 node.
        sets = [set(c.nodes.tolist()) for c in comps]
        assert all(len(a & b) <= 1 for i, a in enumerate(sets) for b in sets[i + 1 :])
    assert nontrivial > 10  # the cases exercise more than single edges


def test_fast_equals_independent_bar_rigidity_in_2d():
    rng = np.random.default_rng(7)
    for _ in range(20):
        n = int(rng.integers(6, 40))
        p = rng.uniform(0, 1, (n, 2))
        e = _disc_graph(p, rng.uniform(0.2, 0.45))
        if len(e) == 0:
            continue
        comps = rigid_components(n, e, _directions(p, e))
        bodies = bar_rigid_components(n, e, p)
        for c in comps:
            for k in c.edges:
                assert np.array_equal(bodies[k], c.nodes)


def test_two_tetrahedra_sharing_a_vertex_in_3d():
    rng = np.random.default_rng(8)
    p = rng.normal(size=(7, 3))
    e = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    e = np.r_[e, np.where(e == 0, 0, e + 3)]
    comps = _both(p, e)
    assert _partition(comps) == [tuple(range(6)), tuple(range(6, 12))]


def test_noise_keeps_overconstrained_components_whole():
    rng = np.random.default_rng(9)
    p = rng.uniform(0, 4, (12, 2))
    e = _disc_graph(p, 4.5)  # nearly complete: heavily redundant, one rigid body
    u = _directions(p, e)
    phi = np.arctan2(u[:, 1], u[:, 0]) + rng.normal(0, np.deg2rad(1.0), len(e))
    comps = rigid_components(12, e, np.c_[np.cos(phi), np.sin(phi)])
    assert len(comps) == 1 and comps[0].residual > 1e-4 and comps[0].flex_residual > 1e-2


@pytest.mark.parametrize("fn", [rigid_components, rigid_components_reference])
def test_components_bad_input_names_the_problem(fn):
    with pytest.raises(ValueError, match="directions must have shape"):
        fn(3, [[0, 1], [1, 2]], [1.0, 0.0])
    with pytest.raises(ValueError, match=r"in \[0, 3\)"):
        fn(3, [[0, 1], [1, 3]], [[1, 0], [0, 1]])
    with pytest.raises(ValueError, match="tol"):
        fn(3, [[0, 1], [1, 2]], [[1, 0], [0, 1]], tol=np.nan)


# --- relative bearings (Sec. IV) -----------------------------------------------------------


def _angle(p, i, j, k):
    a, b = p[j] - p[i], p[k] - p[i]
    return np.mod(
        np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], (a * b).sum(-1)), 2 * np.pi
    )


def _rows(p, triples):
    t = np.asarray(triples)
    return np.c_[t, _angle(p, t[:, 0], t[:, 1], t[:, 2])]


def _all_pair_angles(p, radius):
    """Every node measures the angle between every pair of nodes it sees (Table I setup)."""
    vis = np.linalg.norm(p[:, None] - p[None], axis=2) < radius
    np.fill_diagonal(vis, False)
    triples = []
    for i in range(len(p)):
        nb = np.flatnonzero(vis[i])
        a, b = np.triu_indices(len(nb), 1)
        triples.append(np.c_[np.full(len(a), i), nb[a], nb[b]])
    return _rows(p, np.concatenate(triples))


def _triangle_angles(p):
    """Interior angles of the counter-clockwise triangle p[0], p[1], p[2]."""
    return _angle(p, 0, 1, 2), _angle(p, 1, 2, 0), _angle(p, 2, 0, 1)


def test_angle_constraint_matrix_is_eq16():
    rng = np.random.default_rng(20)
    for _ in range(20):
        p, theta = rng.normal(size=(3, 2)), rng.uniform(0, 2 * np.pi)
        x = p.ravel()
        gamma = _angle(p, 0, 1, 2)
        la, lb = np.linalg.norm(p[1] - p[0]), np.linalg.norm(p[2] - p[0])
        M = angle_constraint_matrix(theta)
        assert np.allclose(M, M.T)
        assert np.isclose(x @ M @ x, 2 * la * lb * np.sin(theta - gamma))
        assert abs(x @ angle_constraint_matrix(gamma) @ x) < 1e-12


def test_triangle_matrix_is_psd_with_4d_null_space_and_eq24_eigenvalues():
    rng = np.random.default_rng(21)
    J = np.kron(np.eye(3), [[0.0, -1.0], [1.0, 0.0]])
    for _ in range(50):
        p = rng.normal(size=(3, 2))
        if _angle(p, 0, 1, 2) > np.pi:
            p = p[[0, 2, 1]]
        ti, tj, tk = _triangle_angles(p)
        assert np.isclose(ti + tj + tk, np.pi)
        M = triangle_constraint_matrix(ti, tj)
        ev = np.linalg.eigvalsh(M)
        scale = np.abs(ev).max()
        assert ev.min() > -1e-12 * scale
        assert np.count_nonzero(ev < 1e-10 * scale) == 4
        # Corrected eq. 24: a double eigenvalue 3 - cos 2ti - cos 2tj - cos(2ti + 2tj).
        lam = 3 - np.cos(2 * ti) - np.cos(2 * tj) - np.cos(2 * ti + 2 * tj)
        assert np.allclose(ev[4:], lam)
        # The null space: translations, the triangle itself and its 90-degree rotation.
        x = p.ravel()
        tx = np.tile([1.0, 0.0], 3)
        for v in (x, J @ x, tx, np.roll(tx, 1)):
            assert np.linalg.norm(M @ v) < 1e-10 * scale * np.linalg.norm(v)
        # Any pair of angles completed to pi gives a PSD matrix (Sec. IV-C relies on it).
        a, b = rng.uniform(-0.5, 3.5, 2)
        assert np.linalg.eigvalsh(triangle_constraint_matrix(a, b)).min() > -1e-9
    # Vectorised over angles.
    assert triangle_constraint_matrix(np.full(4, 0.5), np.full(4, 1.0)).shape == (4, 6, 6)


def test_relative_noise_free_exact_recovery_up_to_similarity():
    rng = np.random.default_rng(22)
    p = rng.uniform(0, 4, (20, 2))
    res = relative_bearing_embedding(20, _all_pair_angles(p, 3.0))
    assert res.components and all(c.rigid for c in res.components)
    for c in res.components:
        assert c.positions.shape == (len(c.nodes), 2)
        assert np.isclose(np.sqrt((c.positions**2).sum(1).mean()), 1.0)
        assert c.eigenvalues[0] < 1e-12 < c.eigenvalues[2]
    # No reflection allowed: the angles fix the handedness.
    err = component_error(res.components, p, reflection=False)
    assert err.mean < 1e-9
    # A mirrored truth does not fit.
    assert component_error(res.components, p * [1, -1]).mean > 0.05
    assert 0.5 < res.proportion_triangular <= 1


def test_relative_sparse_path_on_1000_nodes():
    rng = np.random.default_rng(23)
    p = rng.uniform(0, 28, (1000, 2))
    res = relative_bearing_embedding(1000, _all_pair_angles(p, 2.0))
    assert len(res.components[0].nodes) > 600  # 1200+ unknowns: sparse eigensolver
    assert component_error(res.components, p).mean < 1e-8


def test_relative_two_triangles_sharing_a_vertex_are_two_components():
    p = np.array([[0, 0], [1, 0], [0.5, 1], [2, 0.2], [1.6, 1.1]])
    rows = _rows(p, [(0, 1, 2), (1, 2, 0), (2, 0, 1), (1, 3, 4), (3, 4, 1), (4, 1, 3)])
    res = relative_bearing_embedding(5, rows)
    assert sorted(c.nodes.tolist() for c in res.components) == [[0, 1, 2], [1, 3, 4]]
    assert component_error(res.components, p).mean < 1e-12


def test_transitive_extension_lemma2():
    p = np.array([[0, 0], [2, 0], [1, 1.5], [1, -1.5], [2.5, -2.5]])
    triangle = [(0, 1, 2), (1, 2, 0), (2, 0, 1)]
    # Node 3 measures the angle between 0 and 1, node 0 the angle between 2 and 3: triangle
    # (0, 1, 3) has one measured angle (at 3) and one implied (at 0, through the embedding).
    rows = _rows(p, triangle + [(3, 0, 1), (0, 2, 3)])
    plain = relative_bearing_embedding(5, rows, extend=False)
    assert [c.nodes.tolist() for c in plain.components] == [[0, 1, 2]]
    assert np.isclose(plain.proportion_triangular, 3 / 5)
    res = relative_bearing_embedding(5, rows)
    (c,) = res.components
    assert c.nodes.tolist() == [0, 1, 2, 3] and c.n_extended == 1
    assert res.used.all() and res.proportion_triangular == 1.0
    assert np.isclose(res.proportion_measured_triangles, 3 / 5)
    assert component_error(res.components, p).mean < 1e-12
    # Iterated: node 4 attaches to {1, 3} only once node 3 is in.
    res = relative_bearing_embedding(
        5, _rows(p, triangle + [(3, 0, 1), (0, 2, 3), (4, 1, 3), (1, 0, 4)])
    )
    (c,) = res.components
    assert c.nodes.tolist() == [0, 1, 2, 3, 4] and c.n_extended == 2 and res.rounds >= 2
    assert component_error(res.components, p).mean < 1e-12
    # Beyond the paper: node 3 seen from 0 and 1 (two implied angles), measuring nothing.
    res = relative_bearing_embedding(5, _rows(p, triangle + [(0, 2, 3), (1, 2, 3)]))
    assert res.components[0].nodes.tolist() == [0, 1, 2, 3]
    assert component_error(res.components, p).mean < 1e-12


def test_relative_duplicates_and_reversed_rows_are_merged():
    rng = np.random.default_rng(24)
    p = rng.uniform(0, 4, (10, 2))
    rows = _all_pair_angles(p, 3.5)
    flipped = rows[:, [0, 2, 1, 3]].copy()
    flipped[:, 3] = np.mod(2 * np.pi - rows[:, 3], 2 * np.pi)
    a = relative_bearing_embedding(10, rows)
    b = relative_bearing_embedding(10, np.r_[rows, flipped])
    assert [c.nodes.tolist() for c in a.components] == [c.nodes.tolist() for c in b.components]
    for ca, cb in zip(a.components, b.components, strict=True):
        assert component_error([cb], p).mean < 1e-9
        assert len(ca.triangles) == len(cb.triangles)


def test_relative_noise_and_weights():
    rng = np.random.default_rng(25)
    p = rng.uniform(0, 4, (20, 2))
    rows = _all_pair_angles(p, 3.0)
    noisy = rows.copy()
    noisy[:, 3] = np.mod(rows[:, 3] + rng.normal(0, np.deg2rad(0.3), len(rows)), 2 * np.pi)
    err = component_error(relative_bearing_embedding(20, noisy).components, p).mean
    assert 1e-5 < err < 0.02  # metres on a 4 m square
    # A few grossly wrong angles: weighting them down recovers the accuracy.
    bad = noisy.copy()
    bad[:20:4, 3] = np.mod(bad[:20:4, 3] + 1.0, 2 * np.pi)
    w = np.ones(len(rows))
    w[:20:4] = 1e-6
    e_bad = component_error(relative_bearing_embedding(20, bad).components, p).mean
    e_w = component_error(relative_bearing_embedding(20, bad, weights=w).components, p).mean
    assert e_w < 0.5 * e_bad and np.isclose(e_w, err, rtol=0.05)


def test_flat_triangles_are_dropped_and_reported():
    p = np.array([[0, 0], [1, 0], [2, 0], [1, 1]], float)
    rows = _rows(p, [(0, 1, 2), (1, 0, 2), (0, 1, 3), (1, 3, 0), (3, 0, 1)])
    res = relative_bearing_embedding(4, rows)
    assert res.n_flat == 1
    assert [c.nodes.tolist() for c in res.components] == [[0, 1, 3]]


@pytest.mark.parametrize(
    "angles, match",
    [
        (np.zeros((3, 3)), r"shape \(K, 4\)"),
        (np.zeros((0, 4)), "empty"),
        ([[0, 1, 5, 0.5]], "outside"),
        ([[0, 1, 1, 0.5]], "distinct"),
        ([[0, 1.5, 2, 0.5]], "integer"),
        ([[0, 1, 2, 45.0]], "degrees"),
        ([[0, 1, 2, np.nan]], "NaN"),
    ],
)
def test_relative_bad_input_names_the_problem(angles, match):
    with pytest.raises(ValueError, match=match):
        relative_bearing_embedding(4, angles)
    with pytest.raises(ValueError, match="weights"):
        relative_bearing_embedding(4, [[0, 1, 2, 0.5]], weights=[-1.0])


# --- reliability: numeric settings fail fast, with one line naming the argument ---------------


def test_integral_float_dimension_and_nan_angles_are_rejected():
    """d = 2.0 passed ``d in (2, 3)`` and then shaped arrays with a float; NaN angles gave NaN
    constraint matrices."""
    with pytest.raises(ValueError, match=r"^d must be 2 or 3, got 2\.0$"):
        global_bearing_embedding(3, [[0, 1], [1, 2]], [[1, 0], [0, 1]], d=2.0)
    with pytest.raises(ValueError, match=r"^theta: must hold finite angles"):
        angle_constraint_matrix(np.nan)
    with pytest.raises(ValueError, match=r"^theta_k: must hold finite angles"):
        triangle_constraint_matrix(0.9, 1.2, [np.inf])


_E2 = [[0, 1], [1, 2]]
_U2 = [[1.0, 0.0], [0.0, 1.0]]
_ROWS = [(0, 1, 2, 0.5), (1, 2, 0, 1.0), (2, 0, 1, 1.6)]
BEARING_CASES = [
    pytest.param(call, name, bad, id=f"{fn}-{name}-{bad}")
    for fn, name, bads, call in [
        (
            "global_bearing_embedding",
            "tol",
            (np.nan, np.inf, -1.0),
            lambda v: global_bearing_embedding(3, _E2, _U2, tol=v),
        ),
        (
            "global_bearing_embedding",
            "d",
            (np.nan, np.inf, -1.0),
            lambda v: global_bearing_embedding(3, _E2, _U2, d=v),
        ),
        (
            "rigid_components",
            "tol",
            (np.nan, np.inf, -1.0),
            lambda v: rigid_components(3, _E2, _U2, tol=v),
        ),
        (
            "rigid_components_reference",
            "tol",
            (np.nan, np.inf, -1.0),
            lambda v: rigid_components_reference(3, _E2, _U2, tol=v),
        ),
        (
            "relative_bearing_embedding",
            "tol",
            (np.nan, np.inf, -1.0),
            lambda v: relative_bearing_embedding(3, _ROWS, tol=v),
        ),
        (
            "angle_constraint_matrix",
            "theta",
            (np.nan, np.inf, -np.inf),
            lambda v: angle_constraint_matrix(v),
        ),
        (
            "triangle_constraint_matrix",
            "theta_i",
            (np.nan, np.inf, -np.inf),
            lambda v: triangle_constraint_matrix(v, 1.2),
        ),
        (
            "triangle_constraint_matrix",
            "theta_j",
            (np.nan, np.inf, -np.inf),
            lambda v: triangle_constraint_matrix(0.9, v),
        ),
        (
            "triangle_constraint_matrix",
            "theta_k",
            (np.nan, np.inf, -np.inf),
            lambda v: triangle_constraint_matrix(0.9, 1.2, v),
        ),
    ]
    for bad in bads
]


@pytest.mark.parametrize(("call", "name", "bad"), BEARING_CASES)
def test_every_numeric_setting_rejects_nan_inf_and_negatives(call, name, bad):
    with pytest.raises(ValueError, match=rf"^{name}:? must ") as info:
        call(bad)
    assert "\n" not in str(info.value)
