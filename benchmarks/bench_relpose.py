"""Relative pose from ranges and odometry (issue 5, part 7): speed, global optimality, accuracy.

Every figure is measured in this one run (the machine is shared: times are medians over
instances of the fastest of a few repeats, and every ratio compares numbers from this run).

1. Speed: :func:`relative_pose_from_ranges` (paper cost (25) and ML) and the linear baseline
   for n = 4 ... 20. Target: median < 2 ms. The paper's SOS solve took 17.17 s, its linear
   method 0.01 s.
2. Global minimum: on random instances the reported cost is compared with a dense reference
   search that shares no code with the solver (a 1-degree heading grid, the squared-range
   linear least-squares position for each heading refined by Gauss-Newton from it and from
   four offsets, all vectorised over headings and starts; then Levenberg-Marquardt with
   finite-difference Jacobians in (p, phi) from the eight best local minima of that heading
   profile). Target: 100 % (ours <= reference within 1e-9).
3. Monte Carlo: errors of the ML estimate vs the linear baseline over 10 range-noise levels,
   and the RMS error relative to the Cramer-Rao bound. Targets: ours <= linear at every
   level; within 10 % of the CRLB at moderate noise.

Usage: python benchmarks/bench_relpose.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from teamloc.estimators.relpose import (
    linear_relative_pose,
    relative_pose_from_ranges,
    relpose_crlb,
)


def _rot(phi: float) -> np.ndarray:
    return np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])


def instance(rng: np.random.Generator, n: int, sd: float = 0.0):
    """Two random walks (steps ~ 0.4 m), B's start pose uniform in [-2, 2]^2 x [-pi, pi)."""
    a = np.cumsum(np.vstack([[0.0, 0.0], rng.normal(size=(n - 1, 2)) * 0.4]), 0)
    b = np.cumsum(np.vstack([[0.0, 0.0], rng.normal(size=(n - 1, 2)) * 0.4]), 0)
    p, phi = rng.uniform(-2, 2, 2), float(rng.uniform(-math.pi, math.pi))
    d = np.linalg.norm(a - p - b @ _rot(phi).T, axis=1)
    return a, b, np.abs(d + sd * rng.normal(size=n)), p, phi


def timed(fn, *args, repeats: int = 3, **kw) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args, **kw)
        best = min(best, time.perf_counter() - t0)
    return best


def reference_cost(a, b, d, sigma) -> float:
    """Dense reference search (independent of the solver; see the module docstring)."""
    phis = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    c, s = np.cos(phis), np.sin(phis)
    rb = np.stack(
        [c[:, None] * b[:, 0] - s[:, None] * b[:, 1], s[:, None] * b[:, 0] + c[:, None] * b[:, 1]],
        -1,
    )
    v = a[None] - rb  # |a_i - p - R b_i| = |v_i - p|
    # linear least squares per heading: |p|^2 - 2 v.p = d^2 - |v|^2, differences to the mean
    vm = v.mean(1, keepdims=True)
    rhs = d**2 - np.sum(v * v, -1)
    A = -2.0 * (v - vm)
    y = rhs - rhs.mean(1, keepdims=True)
    AtA = np.einsum("gni,gnj->gij", A, A)
    Aty = np.einsum("gni,gn->gi", A, y)
    p_lin = np.linalg.solve(AtA + 1e-12 * np.eye(2), Aty[..., None])[..., 0]
    offs = np.array([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    P = (p_lin[:, None] + offs[None] * (1.0 + d.mean())).reshape(-1, 2)  # (G * 5, 2)
    V = np.repeat(v, len(offs), axis=0)
    w = np.ones_like(d) if sigma is None else 1.0 / sigma
    for _ in range(15):
        e = P[:, None] - V
        r = np.maximum(np.sqrt(np.sum(e * e, -1)), 1e-12)
        if sigma is None:
            res, J = r * r - d * d, 2.0 * e
        else:
            res, J = (r - d) * w, e / r[..., None] * w
        JtJ = np.einsum("kni,knj->kij", J, J) + 1e-9 * np.eye(2)
        P = P - np.linalg.solve(JtJ, np.einsum("kni,kn->ki", J, res)[..., None])[..., 0]
    e = P[:, None] - V
    r = np.sqrt(np.sum(e * e, -1))
    f = np.sum((r * r - d * d) ** 2, 1) if sigma is None else np.sum(((r - d) * w) ** 2, 1)
    f = f.reshape(len(phis), len(offs))
    j = np.argmin(f, 1)
    g = f[np.arange(len(phis)), j]
    Pg = P.reshape(len(phis), len(offs), 2)[np.arange(len(phis)), j]
    # Refine the eight best local minima of the heading profile in (p, phi): Levenberg-Marquardt
    # with finite-difference Jacobians, vectorised over the starts.
    locmin = np.flatnonzero((g <= np.roll(g, 1)) & (g <= np.roll(g, -1)))
    pick = locmin[np.argsort(g[locmin])[:8]]
    Y = np.column_stack([Pg[pick], phis[pick]])

    def residuals(Y):
        c, s = np.cos(Y[:, 2])[:, None], np.sin(Y[:, 2])[:, None]
        ex = a[:, 0] - Y[:, :1] - (c * b[:, 0] - s * b[:, 1])
        ey = a[:, 1] - Y[:, 1:2] - (s * b[:, 0] + c * b[:, 1])
        r = np.sqrt(ex * ex + ey * ey)
        return r * r - d * d if sigma is None else (r - d) * w

    lam = np.full(len(Y), 1e-3)
    res = residuals(Y)
    f = np.sum(res * res, 1)
    for _ in range(60):
        J = np.stack([(residuals(Y + h) - residuals(Y - h)) / 2e-7 for h in 1e-7 * np.eye(3)], -1)
        JtJ = np.einsum("kni,knj->kij", J, J)
        step = -np.linalg.solve(
            JtJ + lam[:, None, None] * np.eye(3) * (np.trace(JtJ, axis1=1, axis2=2)[:, None, None]),
            np.einsum("kni,kn->ki", J, res)[..., None],
        )[..., 0]
        res2 = residuals(Y + step)
        f2 = np.sum(res2 * res2, 1)
        ok = f2 < f
        Y = np.where(ok[:, None], Y + step, Y)
        res = np.where(ok[:, None], res2, res)
        f = np.where(ok, f2, f)
        lam = np.where(ok, lam * 0.3, lam * 10.0)
    return float(min(g.min(), f.min()))


def calibration_us() -> float:
    """Microseconds per small numpy operation right now (about 0.4 on an idle core here): a
    larger figure means the shared machine is busy and every time below is inflated alike."""
    a, b = np.ones(10), np.ones(10)
    best = math.inf
    for _ in range(20):
        t0 = time.perf_counter()
        for _ in range(1000):
            a + b
        best = min(best, (time.perf_counter() - t0) / 1000)
    return best * 1e6


def bench_speed(rng, count: int) -> None:
    print(
        "1. speed (median over instances of the fastest of 3 repeats; a small numpy operation "
        f"takes {calibration_us():.2f} us now)"
    )
    print(f"   {'n':>4} {'paper (25) ms':>14} {'ML ms':>8} {'linear ms':>10} {'paper/linear':>13}")
    allp, allm = [], []
    for n in (4, 6, 10, 15, 20):
        tp, tm, tl = [], [], []
        for _ in range(count):
            a, b, d, _, _ = instance(rng, n, 0.05)
            tp.append(timed(relative_pose_from_ranges, a, b, d))
            tm.append(timed(relative_pose_from_ranges, a, b, d, sigma=0.05))
            if n >= 6:
                tl.append(timed(linear_relative_pose, a, b, d))
        allp += tp
        allm += tm
        lin = f"{1e3 * np.median(tl):10.3f}" if tl else f"{'-':>10}"
        ratio = f"{np.median(tp) / np.median(tl):13.1f}" if tl else f"{'-':>13}"
        print(f"   {n:4d} {1e3 * np.median(tp):14.3f} {1e3 * np.median(tm):8.3f} {lin} {ratio}")
    mp, mm = 1e3 * np.median(allp), 1e3 * np.median(allm)
    print(f"   (numpy operation after the timings: {calibration_us():.2f} us)")
    print(
        f"   all n in 4..20: median paper {mp:.3f} ms, ML {mm:.3f} ms (target < 2 ms: "
        f"{'met' if max(mp, mm) < 2 else 'NOT met'}); vs the paper's SOS 17.17 s: "
        f"{17.17e3 / mp:,.0f}x faster"
    )


def bench_global(rng, count: int) -> None:
    print(
        f"2. global minimum vs dense reference ({count} instances per cost, n = 4 ... 20, "
        "range noise 0.01 - 0.5 m)"
    )
    for label, use_sigma in (("paper (25)", False), ("ML", True)):
        ok, worst, t0 = 0, 0.0, time.perf_counter()
        for _ in range(count):
            n = int(rng.integers(4, 21))
            sd = float(rng.choice([0.01, 0.05, 0.1, 0.3, 0.5]))
            a, b, d, _, _ = instance(rng, n, sd)
            sigma = sd if use_sigma else None
            ours = relative_pose_from_ranges(a, b, d, sigma=sigma).cost
            ref = reference_cost(a, b, d, sigma)
            gap = (ours - ref) / max(ref, 1e-300)
            worst = max(worst, gap)
            ok += ours <= ref * (1 + 1e-9) + 1e-18
        print(
            f"   {label:>10}: ours <= reference on {ok}/{count} = {100 * ok / count:.1f} % "
            f"(largest relative excess {worst:.2e}; {time.perf_counter() - t0:.0f} s)"
        )


def bench_monte_carlo(rng, trials: int, geometries: int) -> None:
    print(
        f"3. Monte Carlo: {geometries} geometries (n = 10) x {trials} trials per noise level; "
        "RMS position error [m] and heading error [rad]"
    )
    levels = np.geomspace(0.01, 0.5, 10)
    geos = [instance(rng, 10) for _ in range(geometries)]
    crlb = [relpose_crlb(a, b, p, phi, 1.0) for a, b, _, p, phi in geos]  # scales with sd^2
    print(
        f"   {'sigma':>6} {'ML |dp|':>8} {'lin |dp|':>9} {'ML |dphi|':>10} {'lin |dphi|':>11} "
        f"{'ML rms/CRLB p':>14} {'phi':>6}"
    )
    all_le = True
    for sd in levels:
        ep, el, fp, fl, sp, sf, cp, cf = [], [], [], [], [], [], [], []
        for (a, b, d0, p, phi), C in zip(geos, crlb, strict=True):
            noise = rng.normal(size=(trials, len(d0))) * sd
            for k in range(trials):
                d = np.abs(d0 + noise[k])
                r = relative_pose_from_ranges(a, b, d, sigma=sd)
                lin = linear_relative_pose(a, b, d)
                ep.append(np.linalg.norm(r.p - p))
                el.append(np.linalg.norm(lin.p - p))
                fp.append(abs(math.remainder(r.phi - phi, 2 * math.pi)))
                fl.append(abs(math.remainder(lin.phi - phi, 2 * math.pi)))
            sp.append(np.mean(np.square(ep[-trials:])))
            sf.append(np.mean(np.square(fp[-trials:])))
            cp.append(sd**2 * (C[0, 0] + C[1, 1]))
            cf.append(sd**2 * C[2, 2])
        rp_, rf_ = math.sqrt(np.mean(sp) / np.mean(cp)), math.sqrt(np.mean(sf) / np.mean(cf))
        le = np.mean(ep) <= np.mean(el) and np.mean(fp) <= np.mean(fl)
        all_le &= le
        print(
            f"   {sd:6.3f} {np.mean(ep):8.4f} {np.mean(el):9.4f} {np.mean(fp):10.4f} "
            f"{np.mean(fl):11.4f} {rp_:14.3f} {rf_:6.3f}{'' if le else '  (ML worse)'}"
        )
    print(
        f"   mean errors <= linear at every level: {'yes' if all_le else 'NO'}; "
        "RMS/CRLB ratios are sqrt(mean squared error / mean CRLB) over the geometries"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer instances (a smoke run)")
    args = ap.parse_args()
    rng = np.random.default_rng(2011)
    bench_speed(rng, 10 if args.quick else 60)
    bench_global(rng, 50 if args.quick else 1000)
    bench_monte_carlo(rng, 20 if args.quick else 100, 5 if args.quick else 20)


if __name__ == "__main__":
    main()
