"""Tests of teamloc.estimators.graphs: edge checks, components, forests, cycle bases."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from teamloc.estimators import graphs as g


def _rgg(n: int, deg: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return g.disk_graph(rng.random((n, 2)), np.sqrt(deg / (np.pi * n)))


def _gf2_rank(M: np.ndarray) -> int:
    A = (np.asarray(M) % 2).astype(np.uint8)
    rank = 0
    for col in range(A.shape[1]):
        rows = np.flatnonzero(A[rank:, col]) + rank
        if rows.size == 0:
            continue
        A[[rank, rows[0]]] = A[[rows[0], rank]]
        hit = np.flatnonzero(A[:, col])
        hit = hit[hit != rank]
        A[hit] ^= A[rank]
        rank += 1
        if rank == A.shape[0]:
            break
    return rank


def _all_cycles(n: int, edges: np.ndarray) -> list[frozenset[int]]:
    """Every simple cycle as a set of edge ids (brute force DFS, tiny graphs only)."""
    ids = {frozenset(map(int, e)): k for k, e in enumerate(edges)}
    adj = {i: set() for i in range(n)}
    for a, b in edges:
        adj[int(a)].add(int(b))
        adj[int(b)].add(int(a))
    found = set()

    def dfs(start, node, path):
        for nb in adj[node]:
            if nb == start and len(path) >= 3:
                ring = path + [start]
                found.add(frozenset(ids[frozenset(p)] for p in zip(ring, ring[1:], strict=False)))
            elif nb > start and nb not in path:
                dfs(start, nb, path + [nb])

    for s in range(n):
        dfs(s, s, [s])
    return list(found)


def _brute_mcb_weight(n: int, edges: np.ndarray) -> int:
    m = len(edges)
    cycles = sorted(_all_cycles(n, edges), key=len)
    basis: dict[int, int] = {}
    total = 0
    for cyc in cycles:
        bits = sum(1 << e for e in cyc)
        while bits:
            low = (bits & -bits).bit_length() - 1
            if low not in basis:
                basis[low] = bits
                total += len(cyc)
                break
            bits ^= basis[low]
    comps = g.connected_components(n, edges)
    assert len(basis) == m - n + comps.count
    return total


# --------------------------------------------------------------------------------------------


def test_validate_edges_rejects_bad_graphs():
    with pytest.raises(ValueError, match="edges is empty"):
        g.validate_edges(3, np.zeros((0, 2), dtype=int))
    with pytest.raises(ValueError, match="n must be an integer number of nodes >= 1"):
        g.validate_edges(0, [[0, 1]])
    with pytest.raises(ValueError, match="self-loops"):
        g.validate_edges(3, [[0, 1], [2, 2]])
    with pytest.raises(ValueError, match="duplicate"):
        g.validate_edges(3, [[0, 1], [1, 2], [1, 0]])
    with pytest.raises(ValueError, match="duplicate"):
        g.validate_edges(3, [[0, 1], [0, 1]])
    with pytest.raises(ValueError, match=r"in \[0, 3\), got min 0, max 3"):
        g.validate_edges(3, [[0, 3]])
    with pytest.raises(ValueError, match="shape"):
        g.validate_edges(3, [0, 1, 2])
    with pytest.raises(ValueError, match="integer"):
        g.validate_edges(3, [[0, 1.5]])
    with pytest.raises(ValueError, match="integer"):
        g.validate_edges(3, [[0, np.nan]])
    with pytest.raises(ValueError, match="integer number"):
        g.validate_edges(2.0, [[0, 1]])
    e = g.validate_edges(4, np.array([[0, 1.0], [3, 2]]))
    assert e.dtype == np.int64 and e.tolist() == [[0, 1], [3, 2]]
    assert g.validate_edges(4, [], allow_empty=True).shape == (0, 2)


def test_validate_edges_duplicates_agree_with_a_set_of_pairs():
    """The duplicate test equals an independent count of unordered pairs, on random lists."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(2, 7))
        e = rng.integers(0, n, (int(rng.integers(1, 9)), 2))
        e = e[e[:, 0] != e[:, 1]]
        if not len(e):
            continue
        unique = len({frozenset(map(int, r)) for r in e}) == len(e)
        if unique:
            assert g.validate_edges(n, e).tolist() == e.tolist()
        else:
            with pytest.raises(ValueError, match="duplicate"):
                g.validate_edges(n, e)
        # Accepted either way when duplicates are allowed, rows and orientation untouched.
        assert g.validate_edges(n, e, allow_duplicates=True).tolist() == e.tolist()


def test_validate_edges_options():
    # n=None: no node count, indices only need to be non-negative whole numbers.
    assert g.validate_edges(None, [[7, 2]]).tolist() == [[7, 2]]
    with pytest.raises(ValueError, match=r"in \[0, n\), got min -1"):
        g.validate_edges(None, [[-1, 2]])
    with pytest.raises(ValueError, match="duplicate"):
        g.validate_edges(None, [[7, 2], [2, 7]])
    # min_nodes and the argument name in the message.
    with pytest.raises(ValueError, match="n must be an integer number of nodes >= 2, got 1"):
        g.validate_edges(1, [[0, 0]], min_nodes=2)
    with pytest.raises(ValueError, match=r"pairs must have shape \(m, 2\)"):
        g.validate_edges(3, [[0, 1, 2]], name="pairs")
    with pytest.raises(ValueError, match="edges must hold integer node indices in"):
        g.validate_edges(3, [["a", "b"]])
    with pytest.raises(ValueError, match="n must be an integer"):
        g.validate_edges(True, [[0, 1]])
    assert g.validate_node_count(np.int32(5)) == 5
    assert type(g.validate_node_count(np.int32(5))) is int


def test_validate_weights():
    assert g.validate_weights(None, 2).tolist() == [1.0, 1.0]
    w = g.validate_weights([1, 2, 3], 3)
    assert w.dtype == float and w.tolist() == [1.0, 2.0, 3.0]
    assert g.validate_weights(2.0, 3, scalar=True).tolist() == [2.0, 2.0, 2.0]
    with pytest.raises(ValueError, match=r"weights must have shape \(3,\), got \(\)"):
        g.validate_weights(2.0, 3)
    with pytest.raises(ValueError, match=r"sigma must be a scalar or have shape \(3,\)"):
        g.validate_weights([1.0, 2.0], 3, name="sigma", scalar=True)
    for bad in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match=r"weights must be positive and finite .* rows \[1\]"):
            g.validate_weights([1.0, bad, 1.0], 3)


def _estimator_calls(edges):
    """Every estimator entry point that takes a node count and an edge list."""
    from teamloc.estimators import bearing, orientation, rigidity

    m = len(edges)
    u2 = np.tile([[1.0, 0.0]], (m, 1))
    u3 = np.tile([[1.0, 0.0, 0.0]], (m, 1))
    z = np.zeros(m)
    return {
        "graphs.validate_edges": lambda: g.validate_edges(3, edges),
        "bearing.global_bearing_embedding": lambda: bearing.global_bearing_embedding(3, edges, u2),
        "bearing.rigid_components": lambda: bearing.rigid_components(3, edges, u2),
        "bearing.rigid_components_reference": lambda: bearing.rigid_components_reference(
            3, edges, u2
        ),
        "bearing.bearing_constraint_matrix": lambda: bearing.bearing_constraint_matrix(
            3, edges, u2
        ),
        "orientation.synchronize": lambda: orientation.synchronize(3, edges, z),
        "orientation.cycle_distributed": lambda: orientation.cycle_distributed(3, edges, z),
        "orientation.absolute_orientations": lambda: orientation.absolute_orientations(3, edges, z),
        "orientation.orientation_crlb": lambda: orientation.orientation_crlb(3, edges, 1.0),
        "orientation.synchronize_3d": lambda: orientation.synchronize_3d(3, edges, u3, -u3),
        "orientation.localizability_3d": lambda: orientation.localizability_3d(3, edges),
        "rigidity.pebble_game_components": lambda: rigidity.pebble_game_components(3, edges, 2, 3),
    }


@pytest.mark.parametrize("name", list(_estimator_calls(np.array([[0, 1]]))))
def test_every_estimator_uses_the_one_edge_check(name):
    """Out-of-range and self-loop edges give the validator's message from every entry point."""
    with pytest.raises(ValueError, match=r"^edges must hold node indices in \[0, 3\), got"):
        _estimator_calls(np.array([[0, 1], [1, 5]]))[name]()
    with pytest.raises(ValueError, match=r"^edges must join two distinct nodes; rows \[1\]"):
        _estimator_calls(np.array([[0, 1], [2, 2]]))[name]()


def test_duplicate_policy_per_estimator():
    """Graph estimators reject a repeated pair; bearing and pebble-game inputs are measurement
    rows (a pair seen from both ends) and accept it."""
    from teamloc.estimators import bearing, orientation, rigidity

    e = np.array([[0, 1], [1, 2], [0, 2], [1, 0]])
    with pytest.raises(ValueError, match="duplicate"):
        orientation.synchronize(3, e, np.zeros(4))
    with pytest.raises(ValueError, match="duplicate"):
        orientation.relative_rotations(e, np.zeros(4), np.zeros(4))
    p = np.array([[0.0, 0.0], [1.0, 0.0], [0.3, 0.8]])
    d = p[e[:, 1]] - p[e[:, 0]]
    res = bearing.global_bearing_embedding(3, e, d / np.linalg.norm(d, axis=1)[:, None])
    once = bearing.global_bearing_embedding(3, e[:3], (d / np.linalg.norm(d, axis=1)[:, None])[:3])
    np.testing.assert_allclose(res.positions, once.positions, atol=1e-12)
    assert rigidity.pebble_game_components(3, e, 2, 3).independent.tolist() == [1, 1, 1, 0]


def test_orient_edges_low_to_high_and_sign():
    o = g.orient_edges([[3, 1], [0, 2], [5, 4]])
    assert o.edges.tolist() == [[1, 3], [0, 2], [4, 5]]
    assert o.flipped.tolist() == [True, False, True]
    assert o.sign.tolist() == [-1.0, 1.0, -1.0]


def test_incidence_components_and_edge_ids():
    e = g.validate_edges(7, [[0, 1], [2, 1], [4, 5], [6, 4]])
    B = g.incidence_matrix(7, e)
    theta = np.arange(7.0) ** 2
    assert np.allclose(B @ theta, theta[e[:, 1]] - theta[e[:, 0]])
    c = g.connected_components(7, e)
    assert c.count == 3
    assert c.roots.tolist() == [0, 3, 4]
    assert c.labels.tolist() == [0, 0, 0, 1, 2, 2, 2]
    assert g.edge_ids(7, e, [1, 5, 0], [2, 4, 6]).tolist() == [1, 2, -1]


def test_disk_graph_and_triangles_match_brute_force():
    rng = np.random.default_rng(0)
    p = rng.random((40, 2))
    e = g.disk_graph(p, 0.3)
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    brute = np.argwhere(np.triu(d < 0.3, k=1))
    assert np.array_equal(e, brute)
    tri, sides = g.triangles(40, e)
    adj = d < 0.3
    brute_tri = [
        t
        for t in itertools.combinations(range(40), 3)
        if adj[t[0], t[1]] and adj[t[1], t[2]] and adj[t[0], t[2]]
    ]
    assert tri.tolist() == [list(t) for t in brute_tri]
    assert np.array_equal(np.sort(e[sides[:, 0]], axis=1), tri[:, [0, 1]])
    assert np.array_equal(np.sort(e[sides[:, 1]], axis=1), tri[:, [1, 2]])
    assert np.array_equal(np.sort(e[sides[:, 2]], axis=1), tri[:, [0, 2]])


def test_spanning_forest_and_path_sums():
    e = g.validate_edges(300, _rgg(300, 6, 1))
    n = 300
    comps = g.connected_components(n, e)
    f = g.spanning_forest(n, e, components=comps)
    child = np.flatnonzero(f.parent_edge >= 0)
    assert f.tree_mask.sum() == n - comps.count == child.size
    # one root per component, parents one level up, parent edges join node and parent
    assert np.array_equal(np.sort(comps.labels[f.roots]), np.arange(comps.count))
    assert np.all(f.depth[child] == f.depth[f.parent[child]] + 1)
    pe = e[f.parent_edge[child]]
    assert np.all(np.sort(pe, axis=1) == np.sort(np.column_stack([child, f.parent[child]]), 1))
    # breadth-first: depth is the hop distance from the root
    theta = np.random.default_rng(2).normal(size=n) * 10
    root_of = np.empty(comps.count, dtype=int)
    root_of[comps.labels[f.roots]] = f.roots
    ps = g.path_sums(f, g.incidence_matrix(n, e) @ theta)
    assert np.allclose(ps, theta - theta[root_of[comps.labels]], atol=1e-10)
    # explicit roots
    f2 = g.spanning_forest(n, e, roots=comps.roots, components=comps)
    assert np.all(f2.depth[comps.roots] == 0)
    with pytest.raises(ValueError, match="one node of every"):
        g.spanning_forest(n, e, roots=comps.roots[:-1], components=comps)


def test_central_root_halves_depth_on_a_path():
    n = 41
    e = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    f = g.spanning_forest(n, e)
    assert f.roots.tolist() == [20]
    assert f.depth.max() == 20


@pytest.mark.parametrize("kind", ["fundamental", "minimum"])
def test_cycle_bases_are_bases_of_the_cycle_space(kind):
    n = 120
    e = g.validate_edges(n, _rgg(n, 7, 3))
    comps = g.connected_components(n, e)
    cb = g.cycle_basis(n, e, kind)
    C = cb.matrix.toarray()
    r = len(e) - n + comps.count
    assert C.shape == (r, len(e))
    assert set(np.unique(C)) <= {-1.0, 0.0, 1.0}
    assert np.abs(C @ g.incidence_matrix(n, e).toarray()).max() == 0
    assert np.linalg.matrix_rank(C) == r
    assert _gf2_rank(C) == r
    assert np.array_equal(cb.lengths, np.count_nonzero(C, axis=1))
    # each row is a closed walk: every node has even degree in it
    deg = np.zeros((r, n))
    for col in (0, 1):
        np.add.at(deg, (slice(None), e[:, col]), np.abs(C))
    assert np.all(deg % 2 == 0)


def test_fundamental_basis_has_one_chord_per_cycle():
    n = 80
    e = g.validate_edges(n, _rgg(n, 7, 4))
    cb = g.fundamental_cycle_basis(n, e)
    chords = np.flatnonzero(~cb.forest.tree_mask)
    C = cb.matrix.toarray()
    assert np.array_equal(C[:, chords], np.eye(len(chords)))
    F = C @ C.T
    assert np.linalg.eigvalsh(F)[0] >= 1 - 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_minimum_cycle_basis_weight_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = 8
    pairs = np.array(list(itertools.combinations(range(n), 2)))
    e = pairs[rng.random(len(pairs)) < 0.45]
    if len(e) == 0:
        e = pairs[:1]
    e = g.validate_edges(n, e)
    cb = g.minimum_cycle_basis(n, e)
    assert cb.lengths.sum() == _brute_mcb_weight(n, e)
    assert cb.lengths.sum() <= g.fundamental_cycle_basis(n, e).lengths.sum()


def test_minimum_cycle_basis_on_known_graphs():
    # 5 x 5 grid: the 16 unit squares
    k = 5
    idx = np.arange(k * k).reshape(k, k)
    e = np.vstack(
        [
            np.column_stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()]),
            np.column_stack([idx[:-1, :].ravel(), idx[1:, :].ravel()]),
        ]
    )
    cb = g.minimum_cycle_basis(k * k, e)
    assert cb.lengths.tolist() == [4] * 16
    # complete graph K6: all triangles; Petersen graph: six 5-cycles
    k6 = np.array(list(itertools.combinations(range(6), 2)))
    assert g.minimum_cycle_basis(6, k6).lengths.tolist() == [3] * 10
    outer = [(i, (i + 1) % 5) for i in range(5)]
    spokes = [(i, i + 5) for i in range(5)]
    inner = [(5 + i, 5 + (i + 2) % 5) for i in range(5)]
    pet = np.array(outer + spokes + inner)
    assert g.minimum_cycle_basis(10, pet).lengths.tolist() == [5] * 6
    # a forest has no cycles
    assert g.minimum_cycle_basis(4, np.array([[0, 1], [2, 3]])).matrix.shape == (0, 2)
    with pytest.raises(ValueError, match="must be 'fundamental' or 'minimum'"):
        g.cycle_basis(4, np.array([[0, 1]]), "shortest")


def test_minimum_cycle_basis_scales_to_large_sparse_graphs():
    n = 1000
    e = g.validate_edges(n, _rgg(n, 8, 5))
    cb = g.minimum_cycle_basis(n, e)
    fb = g.fundamental_cycle_basis(n, e)
    assert cb.matrix.shape == fb.matrix.shape
    assert cb.lengths.sum() < 0.7 * fb.lengths.sum()
    assert np.abs(cb.matrix @ g.incidence_matrix(n, e)).max() == 0


# --------------------------------------------------------------------------------------------
# reliability: indices however large, and the shared scalar checks
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [3, None])
@pytest.mark.parametrize(
    "bad",
    [1e20, -1e20, 2.0**63, np.inf, -np.inf],
    ids=["1e20", "-1e20", "2^63", "inf", "-inf"],
)
def test_validate_edges_huge_indices_fail_on_the_value_not_after_a_wrapping_cast(n, bad, recwarn):
    """Casting 1e20 to int64 wrapped it round to -2^63 (with a numpy RuntimeWarning) and the
    message showed that number; the range test now runs on the values as given."""
    with pytest.raises(ValueError, match=r"^edges must hold (integer )?node indices in \[0, ") as e:
        g.validate_edges(n, [[0, 1], [1, bad]])
    assert "9223372036854775808" not in str(e.value)
    if np.isfinite(bad):
        assert f"{bad:g}" in str(e.value)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_validate_edges_rejects_every_non_index_type_with_a_value_error(recwarn):
    cases = [
        (np.array([[0, 2**63 + 5]], dtype=np.uint64), r"got min 0, max 9\.22337e\+18"),
        ([[0, 1 + 0j]], "got complex128"),
        ([[True, False]], "got bool"),
        ([["0", "1"]], "got <U1"),
        ([[0, None]], "got object"),
        ([[0, 1], [2]], r"must have shape \(m, 2\), got rows numpy cannot stack"),
    ]
    for edges, match in cases:
        with pytest.raises(ValueError, match=r"^edges .*" + match):
            g.validate_edges(3, edges)
    # without a node count the indices must stay below 2^53 (exact as floats)
    assert g.validate_edges(None, [[0, 2**53 - 1]]).tolist() == [[0, 2**53 - 1]]
    with pytest.raises(ValueError, match=r"^edges must hold node indices in \[0, n\)"):
        g.validate_edges(None, [[0, 2**53]])
    assert len(recwarn) == 0  # no cast warnings (RuntimeWarning, ComplexWarning)


def test_validate_number_and_count():
    assert g.validate_number(np.float32(0.5), "tol", above=0) == 0.5
    assert g.validate_number(np.array(2.0), "x") == 2.0
    assert g.validate_number(0, "tol", at_least=0) == 0.0
    assert g.validate_number(1, "p", at_least=0, at_most=1) == 1.0
    for value, kw, msg in [
        (-1, dict(above=0), "root_tol: must be a finite number > 0, got -1"),
        (0.0, dict(above=0), "root_tol: must be a finite number > 0, got 0.0"),
        (np.float64(np.nan), {}, "root_tol: must be a finite number, got nan"),
        (np.inf, dict(at_least=0), "root_tol: must be a finite number >= 0, got inf"),
        (True, {}, "root_tol: must be a finite number, got True"),
        ("1e-3", {}, "root_tol: must be a finite number, got '1e-3'"),
        (None, {}, "root_tol: must be a finite number, got None"),
        ([0.1], {}, "root_tol: must be a finite number, got [0.1]"),
        (np.ones(3), {}, "root_tol: must be a finite number, got an array of shape (3,)"),
        (2.0, dict(above=0, at_most=1), "root_tol: must be a finite number in (0, 1], got 2.0"),
        (2.0, dict(at_most=1), "root_tol: must be a finite number <= 1, got 2.0"),
    ]:
        with pytest.raises(ValueError) as e:
            g.validate_number(value, "root_tol", **kw)
        assert str(e.value) == msg
    assert g.validate_count(np.int64(3), "k", minimum=1) == 3
    assert g.validate_count(np.array(4), "k") == 4
    for value, kw, msg in [
        (-5, {}, "max_iters: must be an integer >= 0, got -5"),
        (0, dict(minimum=1), "max_iters: must be an integer >= 1, got 0"),
        (3, dict(maximum=2), "max_iters: must be an integer in [0, 2], got 3"),
        (10.0, {}, "max_iters: must be an integer >= 0, got 10.0"),
        (np.nan, {}, "max_iters: must be an integer >= 0, got nan"),
        (False, {}, "max_iters: must be an integer >= 0, got False"),
    ]:
        with pytest.raises(ValueError) as e:
            g.validate_count(value, "max_iters", **kw)
        assert str(e.value) == msg


RING = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
GRAPH_CASES = [
    pytest.param(call, name, bad, id=f"{fn}-{name}-{bad}")
    for fn, name, call in [
        ("disk_graph", "radius", lambda v: g.disk_graph([[0.0, 0.0], [1.0, 0.0]], v)),
        ("minimum_cycle_basis", "max_nodes", lambda v: g.minimum_cycle_basis(4, RING, v)),
    ]
    for bad in (np.nan, np.inf, -1.0)
]


@pytest.mark.parametrize(("call", "name", "bad"), GRAPH_CASES)
def test_every_numeric_setting_rejects_nan_inf_and_negatives(call, name, bad):
    with pytest.raises(ValueError, match=rf"^{name}: must be ") as info:
        call(bad)
    assert "\n" not in str(info.value)
