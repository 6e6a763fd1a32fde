"""Tests for teamloc.estimators.visibility."""

import numpy as np
import pytest

from teamloc.estimators.visibility import (
    MODELS,
    random_layout,
    random_nodes,
    random_pillars,
    random_walls,
    segments_blocked,
    visibility_graph,
)


def _blocked_slow(a, b, walls, pillars, thickness=0.0, samples=4001):
    """Independent per-pair reference: sample the segment densely and test each point
    against the occluders' regions (a thin wall is crossed when the signed side flips)."""
    t = np.linspace(0, 1, samples)[:, None]
    pts = a + t * (b - a)
    for x0, y0, x1, y1 in walls:
        c, d = np.array([x0, y0]), np.array([x1, y1])
        u = (d - c) / np.linalg.norm(d - c)
        rel = pts - c
        along = rel @ u
        across = rel[:, 0] * u[1] - rel[:, 1] * u[0]
        within = (along >= 0) & (along <= np.linalg.norm(d - c))
        if thickness > 0 and np.any(within & (np.abs(across) < thickness / 2)):
            return True
        flips = np.flatnonzero(np.diff(np.sign(across)) != 0)
        if thickness == 0 and np.any(within[flips] | within[np.minimum(flips + 1, samples - 1)]):
            return True
    for x, y, r in pillars:
        if np.min(np.hypot(pts[:, 0] - x, pts[:, 1] - y)) < r:
            return True
    return False


def test_hand_built_occlusions():
    p = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [2.0, 2.0]])
    wall = np.array([[1.0, -1.0, 1.0, 1.0]])  # x = 1 from y = -1 to 1
    g = visibility_graph(p, 10.0, walls=wall)
    assert not g.adjacency[0, 1] and g.adjacency[2, 3] and g.adjacency[0, 2]
    assert not g.adjacency[0, 3]  # the diagonal crosses x = 1 at y = 1: touching blocks
    assert g.n_in_range == 6 and len(g.edges) == 3
    pillar = np.array([[1.0, 2.0, 0.2]])
    g = visibility_graph(p, 10.0, pillars=pillar)
    assert not g.adjacency[2, 3] and g.adjacency[0, 1]
    assert np.array_equal(g.adjacency, g.adjacency.T) and not g.adjacency.diagonal().any()
    # Range only.
    g = visibility_graph(p, 2.5)
    assert g.edges.tolist() == [[0, 1], [0, 2], [1, 3], [2, 3]]


def test_thick_walls_are_rectangles():
    wall = np.array([[0.0, 0.0, 2.0, 0.0]])
    a, b = np.array([[2.05, -1.0]]), np.array([[2.05, 1.0]])  # passes just beyond the end
    assert not segments_blocked(a, b, wall)[0]
    assert not segments_blocked(a, b, wall, wall_thickness=0.2)[0]  # boxes do not round ends
    a2, b2 = np.array([[-1.0, 0.08]]), np.array([[3.0, 0.08]])  # parallel, 8 cm off the line
    assert not segments_blocked(a2, b2, wall)[0]
    assert segments_blocked(a2, b2, wall, wall_thickness=0.2)[0]
    assert not segments_blocked(a2, b2, wall, wall_thickness=0.1)[0]


def test_collinear_overlap_blocks():
    wall = np.array([[1.0, 0.0, 2.0, 0.0]])
    assert segments_blocked([[0.0, 0.0]], [[3.0, 0.0]], wall)[0]
    assert not segments_blocked([[2.5, 0.0]], [[3.0, 0.0]], wall)[0]


@pytest.mark.parametrize("thickness", [0.0, 0.1])
def test_matches_a_slow_reference_on_random_layouts(thickness):
    rng = np.random.default_rng(int(thickness * 10))
    checked = blocked = 0
    for k in range(6):
        model = ("walls", "pillars")[k % 2]
        lay = random_layout(
            model, rng, n=12, max_range=10.0, wall_thickness=thickness, clearance=0.1
        )
        g = lay.graph()
        for i in range(12):
            for j in range(i + 1, 12):
                exp = _blocked_slow(
                    lay.positions[i], lay.positions[j], lay.walls, lay.pillars, thickness
                )
                assert g.adjacency[i, j] == (not exp)
                checked += 1
                blocked += exp
    assert blocked > 20 and checked - blocked > 20


def test_node_bodies_can_occlude():
    p = np.array([[0.0, 0.0], [1.0, 0.01], [2.0, 0.0]])
    assert visibility_graph(p, 5.0).adjacency[0, 2]
    g = visibility_graph(p, 5.0, node_radius=0.05)
    assert not g.adjacency[0, 2] and g.adjacency[0, 1] and g.adjacency[1, 2]


def test_layouts_are_seeded_and_respect_clearance():
    for model in MODELS:
        a = random_layout(model, np.random.default_rng(1), clearance=0.1, min_separation=0.1)
        b = random_layout(model, np.random.default_rng(1), clearance=0.1, min_separation=0.1)
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.walls, b.walls)
        assert a.positions.shape == (20, 2) and a.model == model
        assert np.all((a.positions >= 0) & (a.positions <= 4))
        assert a.walls.shape == ((2, 4) if model == "walls" else (0, 4))
        assert a.pillars.shape == ((4, 3) if model == "pillars" else (0, 3))
        d = np.linalg.norm(a.positions[:, None] - a.positions[None], axis=2)
        assert d[np.triu_indices(20, 1)].min() >= 0.1
        if len(a.pillars):
            dp = np.linalg.norm(a.positions[:, None] - a.pillars[None, :, :2], axis=2)
            assert np.all(dp >= a.pillars[:, 2] + 0.1)
        if len(a.walls):
            s = segments_blocked(a.positions - [0.1, 0], a.positions + [0.1, 0], a.walls)
            assert not s.any()
    w = random_walls(np.random.default_rng(2), 3, 4.0, 2.0)
    assert np.allclose(np.hypot(w[:, 2] - w[:, 0], w[:, 3] - w[:, 1]), 2.0)
    pl = random_pillars(np.random.default_rng(2), 2, 4.0, 0.1, 0.5)
    assert np.allclose(np.linalg.norm(pl[0, :2] - pl[1, :2]), 0.5)


def test_large_graph_is_fast_and_consistent():
    rng = np.random.default_rng(3)
    p = rng.uniform(0, 30, (3000, 2))
    walls, pillars = random_walls(rng, 10, 30, 4), random_pillars(rng, 10, 30)
    g = visibility_graph(p, 2.0, walls, pillars)
    d = np.linalg.norm(p[g.edges[:, 1]] - p[g.edges[:, 0]], axis=1)
    assert np.all(d <= 2.0) and np.all(g.edges[:, 0] < g.edges[:, 1])
    assert g.n_in_range > len(g.edges) > 0
    assert not segments_blocked(p[g.edges[:, 0]], p[g.edges[:, 1]], walls, pillars).any()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: visibility_graph(np.zeros((3, 3))), r"positions must have shape"),
        (lambda: visibility_graph([[0, 0], [np.nan, 1]]), "NaN"),
        (lambda: visibility_graph([[0, 0], [1, 1]], 0.0), "max_range"),
        (lambda: visibility_graph([[0, 0], [1, 1]], 2, walls=[[0, 0, 1]]), "walls must have"),
        (lambda: visibility_graph([[0, 0], [1, 1]], 2, walls=[[0, 0, 0, 0]]), "zero-length"),
        (lambda: visibility_graph([[0, 0], [1, 1]], 2, pillars=[[0, 0, -1]]), "radii"),
        (lambda: visibility_graph([[0, 0], [1, 1]], node_radius=-1), "node_radius"),
        (lambda: segments_blocked([[0, 0]], [[1, 1], [2, 2]]), "p0 and p1"),
        (lambda: random_layout("fog", np.random.default_rng(0)), "unknown visibility model"),
        (
            lambda: random_nodes(np.random.default_rng(0), 50, 1.0, min_separation=0.5),
            "could not place",
        ),
    ],
)
def test_bad_input_names_the_problem(call, match):
    with pytest.raises(ValueError, match=match):
        call()
