"""Orientation localization (issue 3 targets), all measured in this run, on one core.

1. ``synchronize`` on a random geometric graph of 10,000 nodes (unit square, mean degree about
   8), azimuth noise sigma = 0.05 rad on both ends: time (median over noise draws; target
   < 1 s), RMS orientation error relative to node 0 against the CRLB (pooled over the draws;
   target within 10 %; a single draw fluctuates a lot, since node 0's own error shifts every
   node and a few low-frequency modes carry most of the error), the same with the mean error
   removed against its own bound, and how many draws were certified.
2. ``cycle_distributed`` (eq. 4.7) on 1,000 nodes to tol 1e-9 with fundamental and minimum
   cycle bases: iterations, time (median), step and spectrum of ``C C^T``.
3. The Fig. 4.3 sweep (``piovan_fig4_3``): on how many trials ``synchronize``'s (4.4) cost
   ``|psi - y|^2`` is <= that of ``cycle_distributed`` (target: all), and the summed MSE to
   the truth of both (target: synchronize <=).
4. ``synchronize`` on team-sized graphs (10 to 64 nodes, mean degree about 5, sigma = 0.05 rad),
   the per-step call of the orientation reward: CPU time per call (``time.process_time``,
   median) on the small-graph path and on the sparse path (the module thresholds set to -1),
   interleaved, and the largest difference of the orientations between the two.

The machine is shared and noisy: times are medians. Usage:
``python benchmarks/bench_orientation.py [--quick]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

from teamloc.estimators.graphs import (  # noqa: E402
    connected_components,
    disk_graph,
    incidence_matrix,
    minimum_cycle_basis,
)
from teamloc.estimators.orientation import (  # noqa: E402
    cycle_distributed,
    orientation_crlb,
    synchronize,
)
from teamloc.experiments.registry import get, run_serial  # noqa: E402
from teamloc.geometry import wrap_angle  # noqa: E402


def rgg(rng: np.random.Generator, n: int, degree: float):
    """Random geometric graph in the unit square; nodes relabelled so that node 0 lies in the
    largest component (the orientations are relative to node 0)."""
    p = rng.random((n, 2))
    e = disk_graph(p, np.sqrt(degree / (np.pi * n)))
    comps = connected_components(n, e)
    big = np.argmax(np.bincount(comps.labels))
    perm = np.argsort(comps.labels != big, kind="stable")  # giant component first
    inv = np.empty(n, dtype=np.int64)
    inv[perm] = np.arange(n)
    return p[perm], inv[e], comps


def measure(rng, p, e, theta, sigma):
    d = p[e[:, 1]] - p[e[:, 0]]
    b = np.arctan2(d[:, 1], d[:, 0])
    a_ij = b - theta[e[:, 0]] + sigma * rng.standard_normal(len(e))
    a_ji = b + np.pi - theta[e[:, 1]] + sigma * rng.standard_normal(len(e))
    return wrap_angle(a_ij - a_ji + np.pi)


def centred_crlb(n: int, e: np.ndarray, sigma_y: float, crlb: np.ndarray) -> float:
    """RMS bound on the errors of node 0's component after removing their mean (the gauge-free
    comparison): with ``C = J^{-1}`` (node 0 fixed, a zero row for it) the centred covariance
    has trace ``trace(C) - 1^T C 1 / k``; ``trace(C)`` is ``sum(crlb^2)``, ``1^T C 1`` one
    solve."""
    nodes = np.flatnonzero(np.isfinite(crlb))
    B = incidence_matrix(n, e)
    J = (B.T @ B).tocsc()[nodes[1:]][:, nodes[1:]] / sigma_y**2
    ones = np.ones(len(nodes) - 1)
    total = ones @ spla.splu(J.tocsc()).solve(ones)
    k = len(nodes)
    return float(np.sqrt((np.sum(crlb[nodes] ** 2) - total / k) / k))


def bench_synchronize(draws: int) -> None:
    n, sigma = 10_000, 0.05
    rng = np.random.default_rng(2024)
    p, e, comps = rgg(rng, n, 8.0)
    sigma_y = np.sqrt(2) * sigma
    print(
        f"[1] synchronize: RGG n = {n}, m = {len(e)}, mean degree {2 * len(e) / n:.2f}, "
        f"{comps.count} components (largest {np.bincount(comps.labels).max()}), "
        f"sigma = {sigma} rad per azimuth, {draws} noise draws"
    )
    t0 = time.perf_counter()
    crlb = orientation_crlb(n, e, sigma_y)
    t_crlb = time.perf_counter() - t0
    loc = np.isfinite(crlb)
    bound_c = centred_crlb(n, e, sigma_y, crlb)
    times, sq, sq_c, certified, gaps = [], [], [], 0, []
    w = np.full(len(e), 1.0 / sigma_y**2)
    for _ in range(draws):
        theta = rng.uniform(-np.pi, np.pi, n)
        y = measure(rng, p, e, theta, sigma)
        t0 = time.perf_counter()
        res = synchronize(n, e, y, weights=w)
        times.append(time.perf_counter() - t0)
        err = wrap_angle(res.theta - (theta - theta[0]))[loc]
        sq.append(np.mean(err**2))
        sq_c.append(np.mean((err - err.mean()) ** 2))
        certified += res.certified
        gaps.append(res.gap / res.cost)
    bound = np.sqrt(np.mean(crlb[loc] ** 2))
    ratio = np.sqrt(np.array(sq)) / bound
    ratio_c = np.sqrt(np.array(sq_c)) / bound_c
    print(
        f"    time: median {statistics.median(times):.3f} s (min {min(times):.3f}, max "
        f"{max(times):.3f})   [target < 1 s]"
    )
    print(
        f"    RMS error relative to node 0: {np.sqrt(np.mean(sq)):.5f} rad vs CRLB {bound:.5f}: "
        f"ratio {np.sqrt(np.mean(sq)) / bound:.3f} pooled over draws (one draw: "
        f"{ratio.min():.2f}-{ratio.max():.2f}, node 0's own error shifts every node)   "
        f"[target within 10 %]"
    )
    print(
        f"    RMS error with the mean removed: {np.sqrt(np.mean(sq_c)):.5f} rad vs its CRLB "
        f"{bound_c:.5f}: ratio {np.sqrt(np.mean(sq_c)) / bound_c:.3f} pooled (one draw: "
        f"{ratio_c.min():.2f}-{ratio_c.max():.2f})"
    )
    print(
        f"    certified {certified}/{draws}; (4.4) gap bound / cost: median "
        f"{statistics.median(gaps):.1e}; CRLB computed in {t_crlb:.1f} s"
    )


def bench_cycle_distributed(repeats: int) -> None:
    n, sigma = 1000, 0.05
    rng = np.random.default_rng(7)
    p, e, comps = rgg(rng, n, 8.0)
    theta = rng.uniform(-np.pi, np.pi, n)
    y = measure(rng, p, e, theta, sigma)
    print(
        f"[2] cycle_distributed: RGG n = {n}, m = {len(e)}, r = {len(e) - n + comps.count} "
        f"independent cycles, sigma = {sigma}, tol 1e-9"
    )
    t0 = time.perf_counter()
    mcb = minimum_cycle_basis(n, e)
    print(f"    minimum cycle basis: {time.perf_counter() - t0:.2f} s")
    sync = synchronize(n, e, y)
    for kind, cycles in (("fundamental", "fundamental"), ("minimum", mcb)):
        times, res = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = cycle_distributed(
                n, e, y, cycles=cycles, tol=1e-9, max_iters=500_000, history=False
            )
            times.append(time.perf_counter() - t0)
        cost = np.sum(wrap_angle(res.psi - y) ** 2)
        print(
            f"    {kind:11s}: {res.iterations} iterations, {statistics.median(times):.2f} s "
            f"(median of {repeats}), converged {res.converged}; total cycle length "
            f"{res.cycles.lengths.sum()}, lambda_min {res.lambda_min:.4g}, lambda_max "
            f"{res.lambda_max:.4g}, kappa {res.kappa:.4g}; |psi - y|^2 {cost:.6f} "
            f"(synchronize {sync.cost:.6f})"
        )


def bench_fig43(trials: int) -> None:
    exp = get("piovan_fig4_3")
    t0 = time.perf_counter()
    rows = run_serial(exp, trials=trials)
    elapsed = time.perf_counter() - t0
    print(
        f"[3] Fig. 4.3 sweep: {len(rows)} trials ({trials} per grid point, "
        f"{len(exp.grid['radius'])} radii x {len(exp.grid['sigma'])} noise levels) in "
        f"{elapsed:.1f} s"
    )
    for sig in exp.grid["sigma"]:
        sel = [r for r in rows if r["sigma"] == sig]
        ok = sum(r["cost_sync"] <= r["cost_cd_consistent"] + 1e-12 for r in sel)
        raw = max(r["cost_sync"] - r["cost_cd"] for r in sel)
        better = sum(r["cost_sync"] < r["cost_cd_consistent"] - 1e-9 for r in sel)
        mse_cd = sum(r["mse_cd"] for r in sel)
        mse_min = sum(r["mse_cd_min"] for r in sel)
        mse_s = sum(r["mse_sync"] for r in sel)
        print(
            f"    sigma = {sig}: cost(sync) <= cost(4.7) on {ok}/{len(sel)} trials "
            f"(strictly lower on {better}; largest cost(sync) - raw cost(4.7) {raw:.1e}, the "
            f"tol-1e-9 iterate not being exactly consistent)   [target: all]"
        )
        print(
            f"      summed MSE: synchronize {mse_s:.5f}, (4.7) fundamental {mse_cd:.5f}, "
            f"minimum {mse_min:.5f}   [target: synchronize <=]; certified "
            f"{sum(bool(r['certified']) for r in sel)}/{len(sel)}"
        )


def bench_small_graphs(repeats: int) -> None:
    import teamloc.estimators.graphs as graphs
    import teamloc.estimators.orientation as orientation

    rng = np.random.default_rng(4)
    limits = (graphs._SMALL_GRAPH_NODES, orientation._SMALL_SYNC_NODES)
    print("[4] synchronize on small graphs, CPU time per call (medians), small path vs sparse:")
    for n in (10, 20, 40, 56, 64):
        cases = []
        for _ in range(5):
            _, e, _ = rgg(rng, n, 5.0)
            theta = rng.uniform(-np.pi, np.pi, n)
            y = wrap_angle(theta[e[:, 1]] - theta[e[:, 0]] + 0.05 * rng.standard_normal(len(e)))
            cases.append((n, e, y))
        times: dict[bool, list[float]] = {True: [], False: []}
        worst = 0.0
        for rep in range(repeats + 1):  # the first round warms up (and compiles)
            for c in cases:
                res = {}
                for small in (True, False):
                    graphs._SMALL_GRAPH_NODES, orientation._SMALL_SYNC_NODES = (
                        limits if small else (-1, -1)
                    )
                    t0 = time.process_time()
                    res[small] = synchronize(*c)
                    if rep:
                        times[small].append(time.process_time() - t0)
                worst = max(
                    worst, float(np.abs(wrap_angle(res[True].theta - res[False].theta)).max())
                )
        graphs._SMALL_GRAPH_NODES, orientation._SMALL_SYNC_NODES = limits
        path = "dense" if n <= limits[1] else "sparse (above the threshold)"
        print(
            f"    n = {n:2d}, m ~ {np.mean([len(c[1]) for c in cases]):.0f}: small path "
            f"({path}) {statistics.median(times[True]) * 1e6:7.0f} us, sparse "
            f"{statistics.median(times[False]) * 1e6:7.0f} us; largest |theta difference| "
            f"{worst:.1e}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer draws and trials")
    args = parser.parse_args()
    bench_synchronize(draws=5 if args.quick else 40)
    bench_cycle_distributed(repeats=1 if args.quick else 3)
    bench_fig43(trials=5 if args.quick else 30)
    bench_small_graphs(repeats=3 if args.quick else 20)


if __name__ == "__main__":
    main()
