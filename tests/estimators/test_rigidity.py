"""Tests of teamloc.estimators.rigidity: the (k, l) pebble game against known rigid and flexible
graphs and against independent rank tests of rigidity matrices on random realizations, and the
bar-and-joint flex decomposition."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from teamloc.estimators import graphs as g
from teamloc.estimators.bearing import bearing_constraint_matrix
from teamloc.estimators.rigidity import bar_rigid_components, pebble_game_components


def _laman(n, edges):
    """The 2-D bar-joint (and 2-D bearing) game: k = 2, l = 3, one copy per edge."""
    return pebble_game_components(n, np.asarray(edges), 2, 3)


def _components(pg) -> list[list[int]]:
    return sorted(c.tolist() for c in pg.components)


def _random_graph(rng, n: int, m: int) -> np.ndarray:
    pairs = np.array(list(itertools.combinations(range(n), 2)))
    return pairs[rng.choice(len(pairs), size=min(m, len(pairs)), replace=False)]


def _bar_rigidity_matrix(n: int, edges: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Rows ``(p_j - p_i) . (v_j - v_i)``: the length-rigidity matrix of the framework."""
    R = np.zeros((len(edges), 2 * n))
    d = p[edges[:, 1]] - p[edges[:, 0]]
    for r, ((i, j), v) in enumerate(zip(edges, d, strict=True)):
        R[r, 2 * i : 2 * i + 2] = -v
        R[r, 2 * j : 2 * j + 2] = v
    return R


def _incremental_ranks(rows_of_edge) -> list[int]:
    """Rank gained by each edge's rows added in order (the matroid's greedy basis)."""
    out, rows, rank = [], [], 0
    for block in rows_of_edge:
        rows.append(block)
        new = np.linalg.matrix_rank(np.vstack(rows), tol=1e-8)
        out.append(int(new - rank))
        rank = new
    return out


# --- known graphs (2-D, Laman) ---------------------------------------------------------------


def test_triangle_and_complete_graph_are_rigid():
    tri = _laman(3, [[0, 1], [1, 2], [0, 2]])
    assert _components(tri) == [[0, 1, 2]] and tri.rank == 3
    assert tri.independent.tolist() == [1, 1, 1]
    k5 = _laman(5, list(itertools.combinations(range(5), 2)))
    # 2n - 3 = 7 independent edges of the 10; the other 3 are redundant.
    assert _components(k5) == [[0, 1, 2, 3, 4]] and k5.rank == 7
    assert int((k5.independent == 0).sum()) == 3
    assert set(k5.edge_component.tolist()) == {0}


def test_cycles_flex_into_single_edges():
    for n in (4, 5, 7):
        ring = [[i, (i + 1) % n] for i in range(n)]
        pg = _laman(n, ring)
        assert len(pg.components) == n and pg.rank == n
        assert sorted(pg.edge_component.tolist()) == list(range(n))
        assert all(len(c) == 2 for c in pg.components)


def test_two_triangles_sharing_a_vertex_or_an_edge():
    bowtie = _laman(5, [[0, 1], [1, 2], [0, 2], [2, 3], [3, 4], [2, 4]])
    assert _components(bowtie) == [[0, 1, 2], [2, 3, 4]]
    assert bowtie.edge_component.tolist() == [0, 0, 0, 1, 1, 1]
    diamond = _laman(4, [[0, 1], [1, 2], [0, 2], [1, 3], [2, 3]])
    assert _components(diamond) == [[0, 1, 2, 3]] and diamond.rank == 5


@pytest.mark.parametrize(
    "name, n, edges",
    [
        ("K33", 6, [[i, j] for i in range(3) for j in range(3, 6)]),
        ("prism", 6, [[0, 1], [1, 2], [0, 2], [3, 4], [4, 5], [3, 5], [0, 3], [1, 4], [2, 5]]),
    ],
)
def test_minimally_rigid_laman_graphs(name, n, edges):
    """2n - 3 edges, every subgraph sparse: rigid with no redundant edge."""
    pg = _laman(n, edges)
    assert _components(pg) == [list(range(n))], name
    assert pg.rank == 2 * n - 3 and pg.independent.min() == 1


def test_square_with_pendant_and_isolated_nodes():
    pg = _laman(6, [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [3, 4]])
    # The braced square is one body; the pendant edge its own; node 5 is in no component.
    assert _components(pg) == [[0, 1, 2, 3], [3, 4]]
    assert 5 not in np.concatenate(pg.components)


def test_repeated_pair_is_a_redundant_copy():
    pg = _laman(3, [[0, 1], [1, 0], [1, 2]])
    assert pg.independent.tolist() == [1, 0, 1]
    assert _components(pg) == [[0, 1], [1, 2]]


def test_empty_edge_list():
    pg = _laman(3, np.zeros((0, 2), int))
    assert pg.components == [] and pg.rank == 0 and pg.edge_component.shape == (0,)


def test_k1_l1_is_the_graphic_matroid():
    """(1, 1): independent sets are forests, rank n - c, components the connected ones."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        n = int(rng.integers(3, 12))
        e = _random_graph(rng, n, int(rng.integers(1, 2 * n)))
        pg = pebble_game_components(n, e, 1, 1)
        comps = g.connected_components(n, e)
        assert pg.rank == n - comps.count
        assert (pg.edge_component[:, None] == pg.edge_component).tolist() == (
            comps.labels[e[:, 0], None] == comps.labels[e[:, 0]]
        ).tolist()


# --- agreement with independent rank tests on random realizations --------------------------


def test_2d_rank_and_independence_agree_with_the_rigidity_matrix():
    """Each edge's independence equals the rank it adds to the length-rigidity matrix of a
    random (generic) realization, edge by edge in the game's order."""
    rng = np.random.default_rng(11)
    for _ in range(25):
        n = int(rng.integers(4, 10))
        e = _random_graph(rng, n, int(rng.integers(n, 2 * n + 4)))
        p = rng.normal(size=(n, 2))
        R = _bar_rigidity_matrix(n, e, p)
        pg = _laman(n, e)
        assert pg.independent.tolist() == _incremental_ranks([r[None] for r in R])
        assert pg.rank == np.linalg.matrix_rank(R, tol=1e-8)


def test_3d_bearing_rank_agrees_with_the_bearing_matrix():
    """Bearings in 3-D: k = 3, l = 4 on two copies of each edge; each edge's independent
    copies equal the rank its two rows add to the bearing constraint matrix ``A``."""
    rng = np.random.default_rng(12)
    for _ in range(15):
        n = int(rng.integers(4, 9))
        e = _random_graph(rng, n, int(rng.integers(n, 3 * n)))
        p = rng.normal(size=(n, 3))
        A = bearing_constraint_matrix(n, e, p[e[:, 1]] - p[e[:, 0]]).toarray()
        pg = pebble_game_components(n, e, k=3, l=4, multiplicity=2)
        assert pg.independent.tolist() == _incremental_ranks(
            [A[2 * r : 2 * r + 2] for r in range(len(e))]
        )
        assert pg.rank == np.linalg.matrix_rank(A, tol=1e-8)


def test_2d_components_agree_with_the_flex_decomposition():
    rng = np.random.default_rng(13)
    for _ in range(25):
        n = int(rng.integers(4, 11))
        e = _random_graph(rng, n, int(rng.integers(n - 1, 2 * n + 2)))
        pg = _laman(n, e)
        bodies = bar_rigid_components(n, e, rng.normal(size=(n, 2)))
        for k in range(len(e)):
            assert bodies[k].tolist() == pg.components[pg.edge_component[k]].tolist()


# --- bar_rigid_components ----------------------------------------------------------------------


def test_bar_rigid_components_known_frameworks():
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    ring = [[0, 1], [1, 2], [2, 3], [3, 0]]
    assert [b.tolist() for b in bar_rigid_components(4, ring, sq)] == [
        [0, 1],
        [1, 2],
        [2, 3],
        [0, 3],
    ]
    braced = bar_rigid_components(4, [*ring, [0, 2]], sq)
    assert all(b.tolist() == [0, 1, 2, 3] for b in braced)
    # Collinear triangle: generically rigid, but on this configuration it flexes (the middle
    # node moves off the line), so every edge is its own body.
    line = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert [b.tolist() for b in bar_rigid_components(3, [[0, 1], [1, 2], [0, 2]], line)] == [
        [0, 1],
        [1, 2],
        [0, 2],
    ]


# --- bad input --------------------------------------------------------------------------------


def test_bad_input_names_the_problem():
    with pytest.raises(ValueError, match="k <= l < 2k"):
        pebble_game_components(3, [[0, 1]], 2, 4)
    with pytest.raises(ValueError, match="multiplicity: must be an integer >= 1"):
        pebble_game_components(3, [[0, 1]], 2, 3, multiplicity=0)
    with pytest.raises(ValueError, match=r"edges must hold node indices in \[0, 3\)"):
        pebble_game_components(3, [[0, 3]], 2, 3)
    with pytest.raises(ValueError, match="self-loops"):
        pebble_game_components(3, [[1, 1]], 2, 3)
    with pytest.raises(ValueError, match=r"positions must be a finite \(3, 2\) array"):
        bar_rigid_components(3, [[0, 1]], np.zeros((2, 2)))


# --- reliability: numeric settings fail fast, with one line naming the argument ---------------


_P3 = np.array([[0.0, 0.0], [1.0, 0.0], [0.3, 0.9]])


def test_fractional_sparsity_counts_and_nan_tolerance_are_rejected():
    """k = 1.5, l = 2 satisfied k <= l < 2k and ran the pebble game on half pebbles; a NaN
    tol reached scipy's null_space as its rcond."""
    with pytest.raises(ValueError, match=r"^k: must be an integer >= 1, got 1\.5$"):
        pebble_game_components(3, [[0, 1]], 1.5, 2)
    with pytest.raises(ValueError, match=r"^tol: must be a finite number >= 0, got nan$"):
        bar_rigid_components(3, [[0, 1]], _P3, tol=np.nan)


RIGIDITY_CASES = [
    pytest.param(call, name, bad, id=f"{fn}-{name}-{bad}")
    for fn, name, call in [
        ("pebble_game_components", "k", lambda v: pebble_game_components(3, [[0, 1]], v, 3)),
        ("pebble_game_components", "l", lambda v: pebble_game_components(3, [[0, 1]], 2, v)),
        (
            "pebble_game_components",
            "multiplicity",
            lambda v: pebble_game_components(3, [[0, 1]], 2, 3, multiplicity=v),
        ),
        ("bar_rigid_components", "tol", lambda v: bar_rigid_components(3, [[0, 1]], _P3, tol=v)),
    ]
    for bad in (np.nan, np.inf, -1.0)
]


@pytest.mark.parametrize(("call", "name", "bad"), RIGIDITY_CASES)
def test_every_numeric_setting_rejects_nan_inf_and_negatives(call, name, bad):
    with pytest.raises(ValueError, match=rf"^{name}: must be ") as info:
        call(bad)
    assert "\n" not in str(info.value)
