"""Bearing localization performance and agreement (issue 4 targets), all measured in this run.

1. ``rigid_components`` (pebble game + numeric check) on random geometric graphs of mean degree
   3-4: 500 nodes (target < 0.5 s; the paper's Theorem-3 method took 14 s) and 10,000 nodes
   (target < 10 s).
2. The Theorem-3 reference (``rigid_components_reference``) on the same 500-node inputs and on
   a connected 500-node graph (one big null space, the paper's setting): time and speed-up.
3. Agreement: fast == reference on small random 2-D and 3-D graphs; fast == an independent 2-D
   bar-rigidity decomposition (infinitesimal flexes, no pebble game, no bearing matrix).
4. ``relative_bearing_embedding`` on 1,000 nodes (target < 2 s).

Usage: python benchmarks/bench_bearing.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial import Delaunay, cKDTree

from teamloc.estimators.bearing import (
    global_bearing_embedding,
    relative_bearing_embedding,
    rigid_components,
    rigid_components_reference,
)
from teamloc.estimators.metrics import component_error
from teamloc.estimators.rigidity import bar_rigid_components


def median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def directions(p: np.ndarray, e: np.ndarray) -> np.ndarray:
    v = p[e[:, 1]] - p[e[:, 0]]
    return v / np.linalg.norm(v, axis=1)[:, None]


def rgg(rng: np.random.Generator, n: int, degree: float, d: int = 2):
    """Random geometric graph in the unit square/cube with the given expected mean degree."""
    p = rng.uniform(0, 1, (n, d))
    vol = np.pi if d == 2 else 4 * np.pi / 3
    r = (degree / (vol * n)) ** (1 / d)
    e = cKDTree(p).query_pairs(r, output_type="ndarray")
    return p, e[rng.permutation(len(e))]


def connected_local_graph(rng: np.random.Generator, n: int, degree: float):
    """Connected planar graph of the given mean degree: a random spanning tree of the Delaunay
    triangulation plus random further Delaunay edges."""
    p = rng.uniform(0, 1, (n, 2))
    t = Delaunay(p).simplices
    e = np.unique(np.sort(np.r_[t[:, [0, 1]], t[:, [1, 2]], t[:, [0, 2]]], axis=1), axis=0)
    w = sp.coo_matrix((rng.uniform(1, 2, len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    tree = minimum_spanning_tree(w).tocoo()
    tree_e = np.c_[tree.row, tree.col]
    in_tree = {tuple(sorted(x)) for x in tree_e.tolist()}
    rest = np.array([x for x in e.tolist() if tuple(x) not in in_tree])
    extra = rest[rng.permutation(len(rest))[: int(degree * n / 2) - len(tree_e)]]
    return p, np.r_[tree_e, extra]


def partition(components) -> list[tuple[int, ...]]:
    return sorted(tuple(c.edges.tolist()) for c in components)


def stats(p, e, comps) -> str:
    sizes = sorted((len(c.nodes) for c in comps), reverse=True)
    return (
        f"n={len(p)}, m={len(e)}, mean degree {2 * len(e) / len(p):.2f}, "
        f"{len(comps)} components, largest {sizes[:3]}"
    )


def bench_fast(quick: bool) -> None:
    rng = np.random.default_rng(1)
    print("1. rigid_components (fast) on random geometric graphs")
    for n, degree, target, reps in ((500, 3.5, 0.5, 7), (10_000, 3.5, 10.0, 1 if quick else 3)):
        p, e = rgg(rng, n, degree)
        u = directions(p, e)
        t, comps = median_time(lambda p=p, e=e, u=u: rigid_components(len(p), e, u), reps)
        print(f"   {stats(p, e, comps)}")
        print(f"   median {t:.3f} s over {reps} runs (target < {target} s)")
    p, e = rgg(rng, 10_000, 4.0)
    t, comps = median_time(lambda: rigid_components(len(p), e, directions(p, e)), 1)
    print(f"   {stats(p, e, comps)}: {t:.3f} s")


def bench_reference(quick: bool) -> None:
    rng = np.random.default_rng(2)
    print("2. Theorem-3 reference vs fast, same inputs")
    cases = [("random geometric, 500 nodes", *rgg(rng, 500, 3.5))]
    cases.append(("connected local graph, 500 nodes", *connected_local_graph(rng, 500, 3.5)))
    for name, p, e in cases:
        u = directions(p, e)
        t_fast, fast = median_time(lambda p=p, e=e, u=u: rigid_components(len(p), e, u), 5)
        t_ref, ref = median_time(
            lambda p=p, e=e, u=u: rigid_components_reference(len(p), e, u), 1 if quick else 3
        )
        same = partition(fast) == partition(ref)
        print(f"   {name}: {stats(p, e, fast)}")
        print(
            f"   reference {t_ref:.3f} s, fast {t_fast:.4f} s: speed-up x{t_ref / t_fast:.1f}, "
            f"same partition: {same}"
        )


def bench_agreement(quick: bool) -> None:
    rng = np.random.default_rng(3)
    print("3. agreement on small random graphs")
    count = 30 if quick else 100
    for d in (2, 3):
        agree = nontrivial = 0
        for _ in range(count):
            n = int(rng.integers(5, 40))
            p, e = rgg(rng, n, rng.uniform(2.5, 8.0), d)
            if not len(e):
                agree += 1
                continue
            fast = rigid_components(n, e, directions(p, e))
            ref = rigid_components_reference(n, e, directions(p, e))
            agree += partition(fast) == partition(ref)
            nontrivial += sum(len(c.nodes) > 2 for c in fast)
        print(
            f"   {d}-D fast == Theorem-3 reference: {agree}/{count} graphs "
            f"({nontrivial} components > 2 nodes)"
        )
    agree = 0
    for _ in range(count):
        n = int(rng.integers(10, 120))
        p, e = rgg(rng, n, rng.uniform(2.5, 6.0))
        if not len(e):
            agree += 1
            continue
        fast = rigid_components(n, e, directions(p, e))
        bodies = bar_rigid_components(n, e, p)
        agree += all(np.array_equal(bodies[k], c.nodes) for c in fast for k in c.edges)
    print(f"   2-D fast == independent bar-rigidity decomposition: {agree}/{count} graphs")


def bench_relative(quick: bool) -> None:
    rng = np.random.default_rng(4)
    print("4. relative_bearing_embedding, 1,000 nodes")
    n = 1000
    p = rng.uniform(0, 4 * np.sqrt(n / 20), (n, 2))  # the Table I density: 20 nodes per 16 m^2
    e = cKDTree(p).query_pairs(2.0, output_type="ndarray")
    adj = np.zeros((n, n), bool)
    adj[e[:, 0], e[:, 1]] = adj[e[:, 1], e[:, 0]] = True
    rows = []
    for i in range(n):  # building test data, not timed
        nb = np.flatnonzero(adj[i])
        a, b = np.triu_indices(len(nb), 1)
        j, k = nb[a], nb[b]
        va, vb = p[j] - p[i], p[k] - p[i]
        th = np.arctan2(va[:, 0] * vb[:, 1] - va[:, 1] * vb[:, 0], (va * vb).sum(1))
        rows.append(np.c_[np.full(len(j), i), j, k, np.mod(th, 2 * np.pi)])
    angles = np.concatenate(rows)
    noisy = angles.copy()
    noisy[:, 3] = np.mod(noisy[:, 3] + np.deg2rad(rng.normal(0, 0.3, len(noisy))), 2 * np.pi)
    for name, a in (("noise-free", angles), ("N(0, 0.3 deg^2)", noisy)):
        t, res = median_time(lambda a=a: relative_bearing_embedding(n, a), 1 if quick else 3)
        err = component_error(res.components, p)
        print(
            f"   {name}: {len(a)} angles, {len(res.components)} components "
            f"(largest {len(res.components[0].nodes)}), proportion triangular "
            f"{res.proportion_triangular:.3f}, error {1000 * err.mean:.3g} mm"
        )
        print(f"   median {t:.3f} s (target < 2 s)")
    p, e = connected_local_graph(rng, 10_000, 6.0)
    t, res = median_time(lambda: global_bearing_embedding(len(p), e, directions(p, e)), 1)
    print(f"   (global_bearing_embedding, 10,000-node triangulation: {t:.3f} s, rigid {res.rigid})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and cases")
    args = ap.parse_args()
    bench_fast(args.quick)
    bench_reference(args.quick)
    bench_agreement(args.quick)
    bench_relative(args.quick)


if __name__ == "__main__":
    main()
