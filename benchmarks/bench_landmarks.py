"""Two-landmark cooperative localization (issue 5, parts 2-5): speed and exactness.

Every figure is measured in this one run (the machine is shared: times are medians over
problems of the fastest of a few repeats; a calibration loop of small numpy operations is
timed alongside so that a slow moment shows).

1. :func:`two_landmark_solutions` on random noise-free problems: median time per problem
   (target < 1 ms), the distribution of solution counts (at most 12), how often the truth is
   among the solutions to 1e-8 (relative to half the landmark separation).
2. The same on noisy measurements, and :func:`localize_formation` for 4-6 agents (two
   landmarks) and 3 agents with 3-5 landmarks.
3. :func:`sensitivity_map` over a 200 x 200 grid (Fig. 9(b)).

Usage: python benchmarks/bench_landmarks.py [--quick]
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from collections import Counter

import numpy as np

from teamloc.estimators.landmarks import (
    localize_formation,
    sensitivity_map,
    subtended_angles,
    two_landmark_solutions,
)


def problem(rng: np.random.Generator):
    """Random landmarks and three agents on side +1 (canonical coordinates up to 4 h)."""
    L = rng.normal(size=(2, 2)) * 3.0
    u = (L[1] - L[0]) / np.linalg.norm(L[1] - L[0])
    n = np.array([-u[1], u[0]])
    h = np.linalg.norm(L[1] - L[0]) / 2
    X = np.column_stack([rng.uniform(0.05, 4.0, 3), rng.uniform(-3.0, 3.0, 3)]) * h
    T = L.mean(0) + X[:, :1] * n + X[:, 1:] * (-u)
    lam, _ = subtended_angles(T, L)
    d = np.array([np.linalg.norm(T[i] - T[j]) for i, j in ((0, 1), (0, 2), (1, 2))])
    return T, lam, d, L, h


def best_of(fn, *args, repeats: int = 3, **kw) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args, **kw)
        best = min(best, time.perf_counter() - t0)
    return best


def calibration_us() -> float:
    """Microseconds per small numpy operation right now (about 0.4 on an idle core here)."""
    a, b = np.ones(10), np.ones(10)
    t0 = time.perf_counter()
    for _ in range(20000):
        a + b
    return (time.perf_counter() - t0) / 20000 * 1e6


def bench_two_landmarks(rng, count: int) -> None:
    print(f"1. two_landmark_solutions, {count} random noise-free problems")
    times, counts, found, mults = [], Counter(), 0, Counter()
    for _ in range(count):
        T, lam, d, L, h = problem(rng)
        times.append(best_of(two_landmark_solutions, lam, d, L))
        r = two_landmark_solutions(lam, d, L)
        counts[len(r.solutions)] += 1
        mults.update(r.multiplicity.tolist())
        found += np.abs(r.solutions - T).max(axis=(1, 2)).min() <= 1e-8 * h
    med = 1e3 * np.median(times)
    print(
        f"   median {med:.3f} ms, 90th percentile {1e3 * np.percentile(times, 90):.3f} ms "
        f"(target < 1 ms: {'met' if med < 1 else 'NOT met'}); numpy op now "
        f"{calibration_us():.2f} us"
    )
    print(f"   truth among the solutions (1e-8 h): {found}/{count}")
    print("   solution counts: " + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())))
    print(f"   multiplicities seen: {dict(sorted(mults.items()))}")


def bench_noisy_and_formations(rng, count: int) -> None:
    print(f"2. noisy inputs and formations ({count} problems each)")
    times, none = [], 0
    for _ in range(count):
        T, lam, d, L, h = problem(rng)
        lam_n = np.clip(lam + 0.01 * rng.normal(size=3), 1e-3, math.pi - 1e-3)
        d_n = d * (1 + 0.01 * rng.normal(size=3))
        times.append(best_of(two_landmark_solutions, lam_n, d_n, L))
        none += two_landmark_solutions(lam_n, d_n, L).status != "ok"
    print(
        f"   two_landmark_solutions, 0.01 rad / 1 % noise: median "
        f"{1e3 * np.median(times):.3f} ms; no real solution in {none}/{count}"
    )
    L2 = np.array([[0.0, 1.0], [0.0, -1.0]])
    for n_agents in (4, 5, 6):
        ts = []
        for _ in range(max(count // 20, 3)):
            P = np.column_stack([rng.uniform(0.3, 3, n_agents), rng.uniform(-2, 2, n_agents)])
            ang, E, D = measurements(P, L2, [(0, 1)], rng, 0.005)
            t0 = time.perf_counter()
            localize_formation(L2, ang, E, D)
            ts.append(time.perf_counter() - t0)
        print(
            f"   localize_formation, {n_agents} agents / 2 landmarks: median "
            f"{1e3 * np.median(ts):.1f} ms"
        )
    P = np.array([[5.0, -3.0], [2.0, 1.0], [1.0, 4.0]])
    for m in (3, 4, 5):
        Lm = np.column_stack([np.linspace(-2, 2, m), np.array([1.0, -1.0, 0.5, -0.5, 0.0])[:m]])
        ts = []
        for _ in range(max(count // 20, 3)):
            ang, E, D = measurements(P, Lm, list(itertools.combinations(range(m), 2)), rng, 0.005)
            t0 = time.perf_counter()
            localize_formation(Lm, ang, E, D)
            ts.append(time.perf_counter() - t0)
        print(
            f"   localize_formation, 3 agents / {m} landmarks: median {1e3 * np.median(ts):.1f} ms"
        )


def measurements(P, L, pairs, rng, sa):
    ang = []
    for i, p in enumerate(P):
        for j, k in pairs:
            a, b = L[j] - p, L[k] - p
            ang.append((i, j, k, math.atan2(a[0] * b[1] - a[1] * b[0], a @ b) + sa * rng.normal()))
    E = np.array(list(itertools.combinations(range(len(P)), 2)))
    return np.array(ang), E, np.linalg.norm(P[E[:, 0]] - P[E[:, 1]], axis=1)


def bench_sensitivity() -> None:
    L = np.array([[0.0, 10.0], [0.0, -10.0]])
    fixed = np.array([[20.0, 30.0], [40.0, -25.0], [0.0, 0.0]])
    xs, ys = np.linspace(0.5, 100, 200), np.linspace(-50, 50, 200)
    t = best_of(sensitivity_map, L, fixed, xs, ys)
    print(
        f"3. sensitivity_map 200 x 200 (Fig. 9(b)): {1e3 * t:.1f} ms "
        f"({1e6 * t / 40000:.2f} us per grid point)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer problems (a smoke run)")
    args = ap.parse_args()
    rng = np.random.default_rng(2011)
    bench_two_landmarks(rng, 300 if args.quick else 3000)
    bench_noisy_and_formations(rng, 100 if args.quick else 1000)
    bench_sensitivity()


if __name__ == "__main__":
    main()
