"""Shames et al. (2011) Sec. IX-A on synthetic data: agents that measure the angle subtended
by two (or more) landmarks and their mutual distances.

The paper's scenario values (Tables I-II, IV-V) are withheld from our copy, so the instances
are ours; the landmarks are at (0, 1) and (0, -1) as in the paper unless stated. Experiments:

``shames_solution_counts`` (Sec. IX-A-1, Fig. 4-5, Remark 2): three agents at random on the
side x > 0 (x up to ``x_max``, |y| <= 3), noise-free. Per trial the number of solutions of
:func:`~teamloc.estimators.landmarks.two_landmark_solutions` (on the valid arcs, mirror family
included), multiplicities, whether the truth is among them, the truth's sensitivity and the
time. The report tabulates the counts and redraws one instance with 4 and one with 8 solutions
(Fig. 4), a tangency (a double solution, Fig. 5(a)) and the co-circular continuum (Fig. 5(b)).

``shames_agents_noise`` (Sec. IX-A-3, Fig. 7): 4, 5 or 6 agents, all measuring the angle, all
pairwise distances (exact), five angle-noise levels, 20 trials. Estimates: the minimum of
eq. (18) (``paper``) and of the ML cost (``ml``) by
:func:`~teamloc.estimators.landmarks.localize_formation`. With two landmarks the mirror image
always fits equally well (Theorem 6); as the paper picks "the closest localization solution",
the orientation of agents 0-1-2 (what one signed inter-agent bearing gives) selects the family.
The error is the mean over agents of the position error norm.

``shames_landmarks_noise`` (Sec. IX-A-4, Fig. 8): the paper's agents (5, -3), (2, 1), (1, 4),
3, 4 or 5 landmarks (positions ours, :data:`LANDMARKS`), every agent measuring the angle of
every landmark pair (independent noise on each, as the paper), exact distances.

``shames_sensitivity`` (Sec. IX-A-5, Fig. 9): the smallest singular value of J_F (eq. 15) as
T3 moves along a horizontal line (Fig. 9(a)) and over [0, 100] x [-50, 50] (Fig. 9(b)),
landmarks at (0, +-10). The printed geometry cannot give the paper's Fig. 9(a): T1 = (20, 30)
and T2 = (40, -30) lie on one circle through both landmarks (centre (30, 0)) at the ends of a
diameter, so the lines joining each agent to its circle centre (eq. (16) asks when the three are
concurrent) share the line T1 T2 and J_F is singular for every T3 in the plane. Moreover, on
the printed line y = 0 (the line of the circle centres) J_F is singular exactly when T1 and T2
have equal angles, whatever T3. Setups: ``paper`` (as printed, T3 on y = 0); ``equal_angles``
(T2 moved along the same circle to 60 degrees below the centre, T3 on y = 5): sigma_min
vanishes where T3 crosses the common circle, where all three angles are equal, which is what
the paper describes; ``generic`` (T2 = (40, -25), T3 on y = 5).
"""

from __future__ import annotations

import itertools
import math
import time
from pathlib import Path

import numpy as np
import scipy.optimize

from teamloc.estimators.landmarks import (
    jacobian_min_singular_value,
    localize_formation,
    sensitivity_map,
    singular_geometry_determinant,
    subtended_angles,
    subtended_circle,
    two_landmark_solutions,
)
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import pyplot, save_figure, write_csv, write_markdown

__all__ = ["LANDMARKS", "PAPER_AGENTS", "formation_measurements"]

L_PAPER = np.array([[0.0, 1.0], [0.0, -1.0]])
PAPER_AGENTS = np.array([[5.0, -3.0], [2.0, 1.0], [1.0, 4.0]])
# Sec. IX-A-4 does not give its landmarks: ours surround the agents' bearings from the left.
LANDMARKS = np.array([[0.0, 1.0], [0.0, -1.0], [-2.0, 0.0], [-1.0, 3.0], [-1.0, -3.0]])
NOISE_LEVELS = [0.002, 0.005, 0.01, 0.02, 0.05]


def _dists(T: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.norm(T[i] - T[j]) for i, j in ((0, 1), (0, 2), (1, 2))])


def _std(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.std(x)) if len(x) > 1 else math.nan


# --------------------------------------------------------------------------------------------
# solution counts (Fig. 4-5)
# --------------------------------------------------------------------------------------------

COUNTS = "shames_solution_counts"


def _counts_trial(seed: int, x_max: float) -> Row:
    rng = np.random.default_rng(seed)
    T = np.column_stack([rng.uniform(0.05, x_max, 3), rng.uniform(-3.0, 3.0, 3)])
    lam, _ = subtended_angles(T, L_PAPER)
    d = _dists(T)
    t0 = time.perf_counter()
    r = two_landmark_solutions(lam, d, L_PAPER)
    elapsed = time.perf_counter() - t0
    err = np.abs(r.solutions - T).max(axis=(1, 2))
    i = int(np.argmin(err))
    row: Row = {
        "status": r.status,
        "n_solutions": len(r.solutions),
        "n_with_multiplicity": int(r.multiplicity.sum()),
        "max_multiplicity": int(r.multiplicity.max()),
        "truth_found": bool(err[i] < 1e-8),
        "truth_error": float(err[i]),
        "truth_sensitivity": float(r.sensitivity[i]),
        "jacobian_min_sv": jacobian_min_singular_value(T, L_PAPER),
        "time_ms": 1e3 * elapsed,
    }
    for k, (x, y) in enumerate(T):
        row[f"x{k}"], row[f"y{k}"] = float(x), float(y)
    return row


def _draw_solutions(ax, T, title: str) -> None:
    """Fig. 4 legend (Table III): agents small dots, landmarks diamonds, formations solid
    triangles, loci dashed circles (the valid arcs solid)."""
    lam, _ = subtended_angles(T, L_PAPER)
    c = subtended_circle(lam, L_PAPER, 1)
    r = two_landmark_solutions(lam, _dists(T), L_PAPER)
    for k in range(3):
        ang = np.linspace(0, 2 * math.pi, 400)
        ax.plot(
            *(c.centre[k][:, None] + c.radius[k] * np.stack([np.cos(ang), np.sin(ang)])),
            "--",
            lw=0.6,
            color=f"C{k}",
        )
        span = (c.arc_end[k] - c.arc_start[k]) % (2 * math.pi)
        arc = c.arc_start[k] + np.linspace(0, span, 200)
        ax.plot(
            *(c.centre[k][:, None] + c.radius[k] * np.stack([np.cos(arc), np.sin(arc)])),
            "-",
            lw=1.2,
            color=f"C{k}",
            alpha=0.6,
        )
    for S, m in zip(r.solutions, r.multiplicity, strict=True):
        tri = np.vstack([S, S[:1]])
        ax.plot(tri[:, 0], tri[:, 1], "-", color="0.3", lw=2.0 if m > 1 else 1.0)
        ax.plot(S[:, 0], S[:, 1], ".", color="k", ms=4)
    tri = np.vstack([T, T[:1]])
    ax.plot(tri[:, 0], tri[:, 1], "-", color="C3", lw=1.5, label="truth")
    ax.plot(L_PAPER[:, 0], L_PAPER[:, 1], "D", color="k", ms=6, label="landmarks")
    ax.set_aspect("equal")
    mult = r.multiplicity.max(initial=1)
    extra = f", multiplicities {r.multiplicity.tolist()}" if mult > 1 else ""
    if r.status != "ok":
        extra = f": status {r.status!r} (continuum, no point returned)"
    ax.set_title(f"{title}: {len(r.solutions)} solutions{extra}", fontsize=9)


def tangency_instance() -> np.ndarray:
    """A configuration where J_F is singular (eq. 16), a double solution (Fig. 5(a)).

    Returns
    -------
    numpy.ndarray
        (3, 2) agents; T2 on y = -1 where the determinant changes sign (found by bisection).

    Examples
    --------
    >>> float(tangency_instance()[2, 1])
    -1.0
    """
    T0, T1 = np.array([2.0, 2.5]), np.array([3.0, -1.5])

    def det(x):
        return singular_geometry_determinant(np.array([T0, T1, [x, -1.0]]), L_PAPER)

    xs = np.linspace(0.05, 12, 600)
    v = np.array([det(x) for x in xs])
    k = int(np.flatnonzero(np.diff(np.sign(v)))[0])
    return np.array([T0, T1, [scipy.optimize.brentq(det, xs[k], xs[k + 1], xtol=1e-15), -1.0]])


def cocircular_instance() -> np.ndarray:
    """Three agents on one circle through both landmarks: a continuum of solutions (Fig. 5(b)).

    Returns
    -------
    numpy.ndarray
        (3, 2) agents.

    Examples
    --------
    >>> c = np.array([0.7, 0.0])
    >>> bool(np.allclose(np.linalg.norm(cocircular_instance() - c, axis=1), np.hypot(0.7, 1)))
    True
    """
    a = 0.7
    ang = np.array([-0.6, 0.3, 1.1])
    return np.column_stack([a + math.hypot(a, 1) * np.cos(ang), math.hypot(a, 1) * np.sin(ang)])


def _counts_report(rows: list[Row], out_dir: Path) -> list[Path]:
    plt = pyplot()
    out_dir = Path(out_dir)
    lines = [
        "Solutions of the three-agent two-landmark problem (Theorem 4), noise-free random "
        "instances, landmarks (0, ±1), agents uniform in (0.05, x_max) x (-3, 3). Counts are of "
        "distinct solutions on the valid arcs (Remark 1), both mirror families; "
        "'with multiplicity' counts double solutions twice.",
        "",
        "| x_max | trials | truth found | median time [ms] | "
        + " | ".join(f"{k} sol." for k in range(2, 13, 2))
        + " | odd / other |",
        "|---" * 10 + "|",
    ]
    for xm in sorted({r["x_max"] for r in rows}):
        sel = [r for r in rows if r["x_max"] == xm]
        cnt = [sum(r["n_solutions"] == k for r in sel) for k in range(2, 13, 2)]
        other = len(sel) - sum(cnt)
        lines.append(
            f"| {xm:g} | {len(sel)} | {sum(r['truth_found'] for r in sel)} | "
            f"{np.median([r['time_ms'] for r in sel]):.3f} | "
            + " | ".join(f"{100 * c / len(sel):.1f} %" for c in cnt)
            + f" | {other} |"
        )
    mult = sum(r["max_multiplicity"] > 1 for r in rows)
    lines += [
        "",
        f"Random instances with a (numerically) repeated root: {mult} of {len(rows)}. "
        "Twelve distinct solutions are possible (Theorem 4) but, as in the paper, rare: "
        f"{sum(r['n_solutions'] == 12 for r in rows)} here.",
    ]
    md = write_markdown(out_dir / f"{COUNTS}.md", lines)
    csv_path = write_csv(out_dir / f"{COUNTS}.csv", rows)

    fig, axes = plt.subplots(2, 2, figsize=(11, 10))
    for ax, want in zip(axes[0], (4, 8), strict=True):
        pick = [r for r in rows if r["n_solutions"] == want]
        if pick:
            r = min(pick, key=lambda r: (r["x_max"], r["trial"]))
            T = np.array([[r[f"x{k}"], r[f"y{k}"]] for k in range(3)])
            _draw_solutions(ax, T, f"Fig. 4: x_max {r['x_max']:g}, trial {r['trial']}")
        else:
            ax.set_title(f"no instance with {want} solutions in these trials", fontsize=9)
    _draw_solutions(axes[1, 0], tangency_instance(), "Fig. 5(a): tangency")
    _draw_solutions(axes[1, 1], cocircular_instance(), "Fig. 5(b): co-circular")
    axes[1, 0].legend(fontsize=8, loc="upper left")
    return [md, csv_path, save_figure(fig, out_dir / f"{COUNTS}.png", dpi=110)]


# --------------------------------------------------------------------------------------------
# Fig. 7 and Fig. 8: noisy, over-determined formations
# --------------------------------------------------------------------------------------------

AGENTS = "shames_agents_noise"
LANDMARKS_EXP = "shames_landmarks_noise"


def formation_measurements(P, L, pairs, rng, sigma_angle):
    """What a formation measures: the signed angle of every landmark pair at every agent,
    with independent noise, and every pairwise distance (exact).

    Parameters
    ----------
    P : numpy.ndarray
        (n, 2) agent positions.
    L : numpy.ndarray
        (m, 2) landmark positions.
    pairs : list of tuple
        Landmark pairs ``(j, k)``.
    rng : numpy.random.Generator
        The noise stream.
    sigma_angle : float
        Angle noise standard deviation [rad].

    Returns
    -------
    angles : numpy.ndarray
        (n * len(pairs), 4) rows ``(agent, j, k, theta)``.
    edges : numpy.ndarray
        (e, 2) every agent pair ``i < j``.
    distances : numpy.ndarray
        (e,) their distances.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> ang, E, D = formation_measurements(PAPER_AGENTS, L_PAPER, [(0, 1)], rng, 0.0)
    >>> ang.shape, E.tolist()
    ((3, 4), [[0, 1], [0, 2], [1, 2]])
    """
    ang = []
    for i, p in enumerate(P):
        for j, k in pairs:
            a, b = L[j] - p, L[k] - p
            th = math.atan2(a[0] * b[1] - a[1] * b[0], a @ b) + sigma_angle * rng.normal()
            ang.append((i, j, k, th))
    E = np.array(list(itertools.combinations(range(len(P)), 2)))
    return np.array(ang), E, np.linalg.norm(P[E[:, 0]] - P[E[:, 1]], axis=1)


def _formation_row(P, L, ang, E, D, sigma, orientation) -> Row:
    row: Row = {}
    for cost in ("paper", "ml"):
        t0 = time.perf_counter()
        r = localize_formation(
            L,
            ang,
            E,
            D,
            cost=cost,
            sigma_angle=sigma,
            sigma_distance=1e-3,
            orientation=orientation,
        )
        row[f"time_{cost}_ms"] = 1e3 * (time.perf_counter() - t0)
        row[f"status_{cost}"] = r.status
        if r.status == "ok":
            row[f"error_{cost}"] = float(np.mean(np.linalg.norm(r.positions - P, axis=1)))
            row[f"cost_{cost}"] = r.cost
            row[f"residual_{cost}"] = r.residual
            row[f"solutions_{cost}"] = len(r.solutions)
            row[f"valid_{cost}"] = r.valid
        else:
            row[f"error_{cost}"] = math.nan
    return row


def _agents_trial(seed: int, n_agents: int, sigma_angle: float) -> Row:
    geo, noise = np.random.default_rng(seed).spawn(2)
    P = np.column_stack([geo.uniform(0.3, 3.0, n_agents), geo.uniform(-2.0, 2.0, n_agents)])
    ang, E, D = formation_measurements(P, L_PAPER, [(0, 1)], noise, sigma_angle)
    u, v = P[1] - P[0], P[2] - P[0]
    o = 1 if u[0] * v[1] - u[1] * v[0] > 0 else -1
    row = _formation_row(P, L_PAPER, ang, E, D, sigma_angle, o)
    row["jacobian_min_sv"] = jacobian_min_singular_value(P, L_PAPER)
    return row


def _landmarks_trial(seed: int, n_landmarks: int, sigma_angle: float) -> Row:
    rng = np.random.default_rng(seed)
    L = LANDMARKS[:n_landmarks]
    pairs = list(itertools.combinations(range(n_landmarks), 2))
    ang, E, D = formation_measurements(PAPER_AGENTS, L, pairs, rng, sigma_angle)
    return _formation_row(PAPER_AGENTS, L, ang, E, D, sigma_angle, None)


def _noise_report(name: str, key: str, label: str, title: str):
    def report(rows: list[Row], out_dir: Path) -> list[Path]:
        plt = pyplot()
        out_dir = Path(out_dir)
        groups = sorted({r[key] for r in rows})
        sigmas = sorted({r["sigma_angle"] for r in rows})
        lines = [
            f"{title}: mean over trials of the mean position error norm [m] (eq. (18) and ML "
            "minima; ± standard deviation; 'ok' counts trials with a solution, 'valid' those "
            "whose (18) minimum lies on the valid arcs: (18) cannot see the side of a circle).",
            "",
            f"| {label} | sigma [rad] | trials | ok | valid | eq. (18) | ML | time (18) [ms] |",
            "|---" * 8 + "|",
        ]
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for gi, g in enumerate(groups):
            m18, mml = [], []
            for s in sigmas:
                sel = [r for r in rows if r[key] == g and r["sigma_angle"] == s]
                e18 = np.array([r["error_paper"] for r in sel], dtype=float)
                eml = np.array([r["error_ml"] for r in sel], dtype=float)
                m18.append(np.nanmean(e18) if np.isfinite(e18).any() else math.nan)
                mml.append(np.nanmean(eml) if np.isfinite(eml).any() else math.nan)
                nvalid = sum(bool(r.get("valid_paper", False)) for r in sel)
                lines.append(
                    f"| {g} | {s:g} | {len(sel)} | {int(np.isfinite(e18).sum())} | {nvalid} | "
                    f"{m18[-1]:.4g} ± {_std(e18):.2g} | {mml[-1]:.4g} ± {_std(eml):.2g}"
                    f" | {np.median([r['time_paper_ms'] for r in sel]):.0f} |"
                )
            ax.plot(sigmas, m18, "o-", color=f"C{gi}", label=f"{g} {label}, eq. (18)")
            ax.plot(sigmas, mml, "s--", color=f"C{gi}", label=f"{g} {label}, ML", ms=4)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("angle noise standard deviation [rad]")
        ax.set_ylabel("mean position error [m]")
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=7)
        png = save_figure(fig, out_dir / f"{name}.png")
        md = write_markdown(out_dir / f"{name}.md", lines)
        return [md, write_csv(out_dir / f"{name}.csv", rows), png]

    return report


# --------------------------------------------------------------------------------------------
# Fig. 9: sensitivity maps
# --------------------------------------------------------------------------------------------

SENSITIVITY = "shames_sensitivity"
L_FIG9 = np.array([[0.0, 10.0], [0.0, -10.0]])
_R9 = math.sqrt(1000.0)  # the circle through (0, +-10) and (20, 30): centre (30, 0)
FIG9_SETUPS = {  # fixed agents T1, T2 and the y of T3's line
    "paper": (np.array([[20.0, 30.0], [40.0, -30.0]]), 0.0),
    "equal_angles": (
        np.array(
            [[20.0, 30.0], [30.0 + _R9 * math.cos(-math.pi / 3), _R9 * math.sin(-math.pi / 3)]]
        ),
        5.0,
    ),
    "generic": (np.array([[20.0, 30.0], [40.0, -25.0]]), 5.0),
}
LINE_X = np.linspace(0.5, 100.0, 2000)
GRID_X = np.linspace(0.5, 100.0, 240)
GRID_Y = np.linspace(-50.0, 50.0, 240)


def _fixed(setup: str) -> np.ndarray:
    return np.vstack([FIG9_SETUPS[setup][0], [[0.0, 0.0]]])


def _sensitivity_trial(seed: int, setup: str) -> Row:
    del seed  # deterministic geometry
    fixed = _fixed(setup)
    y = FIG9_SETUPS[setup][1]
    line = sensitivity_map(L_FIG9, fixed, LINE_X, [y])[0]
    k = int(np.nanargmin(line))
    T = np.vstack([FIG9_SETUPS[setup][0], [[LINE_X[k], y]]])
    lam, _ = subtended_angles(T, L_FIG9)
    grid = sensitivity_map(L_FIG9, fixed, GRID_X, GRID_Y)
    return {
        "line_y": y,
        "line_min_sv": float(line[k]),
        "line_argmin_x": float(LINE_X[k]),
        "line_median_sv": float(np.nanmedian(line)),
        "lambda_0": float(lam[0]),
        "lambda_1": float(lam[1]),
        "lambda_2_at_min": float(lam[2]),
        "grid_max_sv": float(np.nanmax(grid)),
        "grid_median_sv": float(np.nanmedian(grid)),
    }


def _sensitivity_report(rows: list[Row], out_dir: Path) -> list[Path]:
    plt = pyplot()
    out_dir = Path(out_dir)
    setups = [s for s in FIG9_SETUPS if any(r["setup"] == s for r in rows)]
    lines = [
        "Smallest singular value of J_F (eq. 15) as T3 moves (Fig. 9), landmarks (0, ±10), "
        "T1 = (20, 30). 'paper': T2 = (40, -30), T3 on y = 0, as printed (T1, T2 at the ends of "
        "a diameter of one circle through the landmarks: J_F is singular for every T3); "
        "'equal_angles': T2 on the same circle, not opposite T1, T3 on y = 5 (zero where T3 "
        "reaches that circle, all angles equal); 'generic': T2 = (40, -25), T3 on y = 5.",
        "",
        "| setup | line y | min on the line | at x | median on the line | λ1, λ2 [rad] | "
        "λ3 at the min | max over the square | median |",
        "|---" * 9 + "|",
    ]
    for setup in setups:
        r = min((r for r in rows if r["setup"] == setup), key=lambda r: r["trial"])
        lines.append(
            f"| {setup} | {r['line_y']:g} | {r['line_min_sv']:.3g} | {r['line_argmin_x']:.2f} | "
            f"{r['line_median_sv']:.3g} | {r['lambda_0']:.4f}, {r['lambda_1']:.4f} | "
            f"{r['lambda_2_at_min']:.4f} | {r['grid_max_sv']:.3g} | {r['grid_median_sv']:.3g} |"
        )
    md = write_markdown(out_dir / f"{SENSITIVITY}.md", lines)
    csv_path = write_csv(out_dir / f"{SENSITIVITY}.csv", rows)
    fig, axes = plt.subplots(len(setups), 2, figsize=(12, 4.5 * len(setups)), squeeze=False)
    for (a1, a2), setup in zip(axes, setups, strict=True):
        fixed = _fixed(setup)
        y = FIG9_SETUPS[setup][1]
        line = sensitivity_map(L_FIG9, fixed, LINE_X, [y])[0]
        a1.semilogy(LINE_X, np.maximum(line, 1e-18))
        a1.set_xlabel(f"x of T3 on y = {y:g}")
        a1.set_ylabel("σ_min(J_F)")
        a1.set_title(f"Fig. 9(a), {setup}", fontsize=10)
        grid = sensitivity_map(L_FIG9, fixed, GRID_X, GRID_Y)
        im = a2.pcolormesh(GRID_X, GRID_Y, np.log10(np.maximum(grid, 1e-18)), shading="auto")
        fig.colorbar(im, ax=a2, label="log10 σ_min(J_F)")
        a2.plot(fixed[:2, 0], fixed[:2, 1], "o", color="w", mec="k")
        a2.plot(L_FIG9[:, 0], L_FIG9[:, 1], "D", color="k")
        a2.axhline(y, color="w", lw=0.6, ls=":")
        a2.set_aspect("equal")
        a2.set_title(f"Fig. 9(b), {setup}: T3 over the square", fontsize=10)
    return [md, csv_path, save_figure(fig, out_dir / f"{SENSITIVITY}.png", dpi=110)]


EXPERIMENTS = {
    COUNTS: register(
        Experiment(
            name=COUNTS,
            description="Shames Sec. IX-A-1 / Fig. 4-5: solution counts of three agents and "
            "two landmarks (exact, <= 12), examples with 4 and 8 solutions, tangency, continuum",
            grid={"x_max": [2.0, 4.0]},
            trial=_counts_trial,
            report=_counts_report,
            trials=500,
        )
    ),
    AGENTS: register(
        Experiment(
            name=AGENTS,
            description="Shames Fig. 7: 4/5/6 angle-measuring agents, two landmarks, five angle "
            "noise levels; minimum of eq. (18) and ML (mirror family by the triangle's sign)",
            grid={"n_agents": [4, 5, 6], "sigma_angle": NOISE_LEVELS},
            trial=_agents_trial,
            report=_noise_report(
                AGENTS, "n_agents", "agents", "Fig. 7: agents vs angle noise (two landmarks)"
            ),
            trials=20,
        )
    ),
    LANDMARKS_EXP: register(
        Experiment(
            name=LANDMARKS_EXP,
            description="Shames Fig. 8: the paper's 3 agents with 3/4/5 landmarks, five angle "
            "noise levels; minimum of eq. (18) and ML",
            grid={"n_landmarks": [3, 4, 5], "sigma_angle": NOISE_LEVELS},
            trial=_landmarks_trial,
            report=_noise_report(
                LANDMARKS_EXP,
                "n_landmarks",
                "landmarks",
                "Fig. 8: landmarks vs angle noise (agents (5,-3), (2,1), (1,4))",
            ),
            trials=20,
        )
    ),
    SENSITIVITY: register(
        Experiment(
            name=SENSITIVITY,
            description="Shames Fig. 9: smallest singular value of J_F as T3 moves on a line "
            "and over a square (the printed setup is singular everywhere; two corrected ones)",
            grid={"setup": list(FIG9_SETUPS)},
            trial=_sensitivity_trial,
            report=_sensitivity_report,
            trials=1,
        )
    ),
}
