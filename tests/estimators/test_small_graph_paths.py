"""The compiled small-graph paths (graphs, :func:`synchronize`) against the scipy.sparse ones.

Small graphs take compiled loops (components, breadth-first search and spanning forests in
:mod:`teamloc.estimators.graphs` up to 64 nodes, the numerical part of
:func:`teamloc.estimators.orientation.synchronize` on dense arrays up to 56); the module
thresholds set to -1 force the sparse paths. Both must give the same results: exactly for
every discrete output (forests, components, iteration counts, the certificate's verdict, the
winning start), to rounding for the floating-point ones.
"""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.estimators import graphs as g
from teamloc.estimators import orientation as o
from teamloc.geometry import wrap_angle


def _sparse(monkeypatch) -> None:
    monkeypatch.setattr(g, "_SMALL_GRAPH_NODES", -1)
    monkeypatch.setattr(o, "_SMALL_SYNC_NODES", -1)


def _random_graph(rng: np.random.Generator, kind: str) -> tuple[int, np.ndarray]:
    """A graph of a given family, rows shuffled and edges randomly oriented."""
    n = int(rng.integers(1, 57))
    if kind == "tree":
        e = np.array([[int(rng.integers(0, i)), i] for i in range(1, n)]).reshape(-1, 2)
    elif kind == "cycle":
        n = max(n, 3)
        e = np.array([[i, (i + 1) % n] for i in range(n)])
    elif kind == "dense":
        e = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.7])
    elif kind == "disconnected":
        p = rng.uniform(0.02, 0.15)
        e = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < p])
    else:  # sparse random graph with cycles
        p = rng.uniform(0.1, 0.4)
        e = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < p])
    e = e.reshape(-1, 2).astype(np.int64)
    if len(e) == 0:
        n, e = max(n, 2), np.array([[0, 1]])
    e = e[rng.permutation(len(e))]
    flip = rng.random(len(e)) < 0.5
    e[flip] = e[flip][:, ::-1]
    return n, e


KINDS = ["tree", "cycle", "dense", "disconnected", "random"]


@pytest.mark.parametrize("kind", KINDS)
def test_graph_helpers_match_sparse(kind, monkeypatch):
    rng = np.random.default_rng(KINDS.index(kind))
    for _ in range(150):
        n, e = _random_graph(rng, kind)
        c = g.connected_components(n, e)
        r = np.array([rng.choice(np.flatnonzero(c.labels == k)) for k in range(c.count)])
        small = (c, g._bfs_from(n, e, r), g.spanning_forest(n, e), g.spanning_forest(n, e, r))
        with monkeypatch.context() as mp:
            _sparse(mp)
            ref = (
                g.connected_components(n, e),
                g._bfs_from(n, e, r),
                g.spanning_forest(n, e),
                g.spanning_forest(n, e, r),
            )
        assert small[0].count == ref[0].count
        for a, b in [
            (small[0].labels, ref[0].labels),
            (small[0].roots, ref[0].roots),
            *zip(small[1], ref[1], strict=True),
        ]:
            assert a.dtype == b.dtype and np.array_equal(a, b)
        for fs, fr in zip(small[2:], ref[2:], strict=True):
            for name in ("roots", "parent", "parent_edge", "parent_sign", "depth", "tree_mask"):
                a, b = getattr(fs, name), getattr(fr, name)
                assert a.dtype == b.dtype and np.array_equal(a, b), name


def _close(a: float, b: float, scale: float) -> bool:
    # 1e-12 relative; near zero (noise-free costs, bounds below 1e-12 * scale) relative to the
    # cost's scale, sum(w), since rounding there is ~eps * sum(w) on either path.
    return abs(a - b) <= 1e-12 * max(abs(a), abs(b), scale)


def _is_tie(small: o.SyncResult, ref: o.SyncResult, w: np.ndarray) -> bool:
    """Neither start certified and both at the same chordal cost to rounding (typically both
    reached the same uncertified point, e.g. on a component whose best critical point is not
    certified): which one "did better" is decided by the last bits (the sparse path flips too
    under any perturbation), so the paths may keep different starts."""
    return (
        small.init != ref.init
        and not small.certified
        and not ref.certified
        and _close(small.chordal_cost, ref.chordal_cost, 1e-3 * float(np.sum(w)))
    )


def _assert_same(small: o.SyncResult, ref: o.SyncResult, w: np.ndarray) -> None:
    tie = _is_tie(small, ref, w)
    for name in ("theta", "psi", "residual"):
        a, b = getattr(small, name), getattr(ref, name)
        assert a.shape == b.shape
        assert np.max(np.abs(wrap_angle(a - b)), initial=0.0) <= 1e-12, name
    for name in ("cost", "chordal_cost", "lower_bound", "gap", "certificate"):
        a, b = getattr(small, name), getattr(ref, name)
        if tie and name != "cost" and name != "chordal_cost":
            # the certificate of the other start's end point: equal where both converged,
            # otherwise (max_iters reached) of two points 1e-14 apart
            assert abs(a - b) <= 1e-6 * max(abs(a), abs(b), float(np.sum(w))), name
            continue
        assert _close(a, b, float(np.sum(w))), name
    for name in ("components", "localizable", "references"):
        a, b = getattr(small, name), getattr(ref, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    for name in ("certified", "iterations", "projections") + (() if tie else ("init",)):
        assert getattr(small, name) == getattr(ref, name), name
        assert type(getattr(small, name)) is type(getattr(ref, name)), name


@pytest.mark.parametrize("kind", KINDS)
def test_synchronize_small_path_matches_sparse(kind, monkeypatch):
    rng = np.random.default_rng(100 + KINDS.index(kind))
    inits = set()
    ties = 0
    for trial in range(160):
        n, e = _random_graph(rng, kind)
        theta = rng.uniform(-np.pi, np.pi, n)
        sigma = [0.0, 0.01, 0.2, 1.0][trial % 4]
        y = wrap_angle(theta[e[:, 1]] - theta[e[:, 0]] + sigma * rng.standard_normal(len(e)))
        w = rng.uniform(0.1, 10.0, len(e)) if trial % 3 == 0 else None
        kwargs = {"max_iters": int(rng.integers(0, 4))} if trial % 17 == 0 else {}
        small = o.synchronize(n, e, y, w, **kwargs)
        with monkeypatch.context() as mp:
            _sparse(mp)
            ref = o.synchronize(n, e, y, w, **kwargs)
        ww = np.ones(len(e)) if w is None else w
        _assert_same(small, ref, ww)
        ties += _is_tie(small, ref, ww)
        inits.add((ref.init, ref.certified))
    assert ties <= 16  # only at the largest noise (sigma = 1 rad), and rare there
    if kind in ("dense", "random", "cycle"):
        # the anchored restart (uncertified tree start) is exercised too
        assert ("tree", True) in inits and len(inits) > 1


def test_synchronize_threshold_is_the_node_count(monkeypatch):
    # At the thresholds (56 nodes for synchronize, 64 for the graph helpers) and past them.
    rng = np.random.default_rng(7)
    assert o._SMALL_SYNC_NODES == 56 and g._SMALL_GRAPH_NODES == 64
    for n in (56, 57, 64, 65):
        e = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.08])
        e = np.vstack([e, [[i, i + 1] for i in range(n - 1)]])
        e = np.unique(np.sort(e, axis=1), axis=0)
        theta = rng.uniform(-np.pi, np.pi, n)
        y = wrap_angle(theta[e[:, 1]] - theta[e[:, 0]] + 0.1 * rng.standard_normal(len(e)))
        small = o.synchronize(n, e, y)
        with monkeypatch.context() as mp:
            _sparse(mp)
            ref = o.synchronize(n, e, y)
        _assert_same(small, ref, np.ones(len(e)))


def _outcome(*args, **kwargs):
    try:
        return g.validate_edges(*args, **kwargs)
    except ValueError as exc:
        return str(exc)


def test_validate_edges_compiled_check_matches_numpy():
    # int64 edges take the compiled check; the same edges as int32 (or lists of floats) go
    # through the numpy checks. Same edges back, or the same message.
    rng = np.random.default_rng(3)
    for trial in range(400):
        n = int(rng.integers(1, 12))
        m = int(rng.integers(1, 15))
        e = rng.integers(-1 if trial % 7 == 0 else 0, n + (trial % 5 == 0), (m, 2))
        for kw in ({}, {"allow_duplicates": True}):
            for nn in (n, None):
                fast = _outcome(nn, e, **kw)
                slow = _outcome(nn, e.astype(np.int32), **kw)
                if isinstance(slow, str):
                    assert fast == slow
                else:
                    assert fast.dtype == slow.dtype and np.array_equal(fast, slow)
                    assert fast is not e  # a copy, as before


def test_pebble_game_compiled_matches_python(monkeypatch):
    # The compiled game against the Python one: 2-D Laman (k, l) = (2, 3), 3-D bearings
    # (3, 4) with two copies per edge, (1, 1) forests, and other (k, l); multigraph copies,
    # disconnected graphs, isolated nodes and no edges.
    from teamloc.estimators import rigidity as rg

    rng = np.random.default_rng(11)
    for _ in range(300):
        n = int(rng.integers(1, 30))
        p = rng.uniform(0.0, 0.6) ** 1.5
        e = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < p])
        e = e.reshape(-1, 2).astype(np.int64)
        if len(e) and rng.random() < 0.3:
            e = np.vstack([e, e[rng.integers(0, len(e), int(rng.integers(1, 4)))]])
        e = e[rng.permutation(len(e))]
        flip = rng.random(len(e)) < 0.5
        e[flip] = e[flip][:, ::-1]
        for k, l, mult in ((2, 3, 1), (3, 4, 2), (1, 1, 1), (2, 2, 1), (3, 5, 1)):
            small = rg.pebble_game_components(n, e, k, l, mult)
            with monkeypatch.context() as mp:
                mp.setattr(rg, "_COMPILED_PEBBLE_NODES", -1)
                ref = rg.pebble_game_components(n, e, k, l, mult)
            assert type(small.rank) is int and small.rank == ref.rank
            for a, b in (
                (small.independent, ref.independent),
                (small.edge_component, ref.edge_component),
            ):
                assert a.dtype == b.dtype and np.array_equal(a, b)
            assert len(small.components) == len(ref.components)
            for a, b in zip(small.components, ref.components, strict=True):
                assert a.dtype == b.dtype and np.array_equal(a, b)
