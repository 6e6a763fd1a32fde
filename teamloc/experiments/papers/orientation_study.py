"""Piovan (2010) Sec. 4.6 on synthetic networks: the cycle-distributed estimator (4.7) beside
the certified least-squares :func:`~teamloc.estimators.orientation.synchronize` and the
Cramer-Rao bound.

``piovan_fig4_1_2``: a complete graph of 10 nodes, azimuth noise variance 0.01 (sigma = 0.1
rad on each end, so ``y`` has variance 0.02); per trial the iterations of (4.7) to a cycle error
of 1e-9 with a fundamental or a minimum cycle basis. The report redraws Fig. 4.1 (edge angles
over the iterations, with the truth, ``synchronize`` and the CRLB at the end) and Fig. 4.2
(cycle errors over the iterations, and their norm against the contraction factor
``|I - kappa C C^T|`` of the sharpened Theorem 21) from trial 0 of each grid point.

``piovan_fig4_3``: 10 nodes uniform in the unit square, a sensing disk of growing radius (so a
growing number ``m - n + 1`` of independent cycles), the same noise and a larger one
(sigma = 0.5, where wrapped cycle sums start to pick wrong affine subspaces); per trial the mean
squared error per edge of the measurements ``y``, of (4.7) with fundamental and minimum
cycles, of ``synchronize``, and the CRLB of any unbiased edge estimate,
``sigma_y^2 (n - 1) / m`` (the trace of the projection onto the consistent edge angles), plus
the (4.4) costs ``|psi - y|^2`` of both estimators. The thesis does not give ``n`` or the
radii of Fig. 4.3; 10 nodes match its Fig. 4.1. Geometries are redrawn until the disk graph is
connected, so every trial has one component (Theorem 11).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teamloc.estimators.graphs import connected_components, disk_graph, incidence_matrix
from teamloc.estimators.orientation import (
    cycle_distributed,
    orientation_crlb,
    relative_rotations,
    synchronize,
)
from teamloc.experiments.registry import Experiment, Row, register, trial_seed
from teamloc.experiments.reporting import pyplot, save_figure, write_csv, write_markdown
from teamloc.geometry import wrap_angle

__all__ = ["SyntheticNetwork", "synthetic_network"]

CD_TOL = 1e-9
CD_MAX_ITERS = 200_000


@dataclass(frozen=True)
class SyntheticNetwork:
    """A planar network with mutual azimuth sensing (Piovan Sec. 3.1 and 4.2).

    Attributes
    ----------
    positions : numpy.ndarray
        (n, 2) node positions.
    theta : numpy.ndarray
        (n,) headings [rad].
    edges : numpy.ndarray
        (m, 2) the disk graph's edges.
    az_ij, az_ji : numpy.ndarray
        (m,) noisy azimuths: each end measures the other in its own frame [rad].
    y : numpy.ndarray
        (m,) their relative rotations (eq. 4.1) [rad].
    y_true : numpy.ndarray
        (m,) the noise-free relative rotations [rad].
    """

    positions: np.ndarray
    theta: np.ndarray
    edges: np.ndarray
    az_ij: np.ndarray
    az_ji: np.ndarray
    y: np.ndarray
    y_true: np.ndarray


def synthetic_network(
    n: int,
    radius: float,
    sigma: float,
    rng: np.random.Generator,
    *,
    connected: bool = True,
    max_draws: int = 1000,
) -> SyntheticNetwork:
    """A random planar network with mutual azimuth sensing.

    Nodes uniform in the unit square with uniform headings, the disk graph of ``radius``,
    azimuths with independent ``N(0, sigma^2)`` noise on both ends. The geometry, the headings
    and the noise come from separate child generators of ``rng``, so ``sigma`` does not change
    the geometry.

    Parameters
    ----------
    n : int
        Number of nodes.
    radius : float
        Sensing disk radius.
    sigma : float
        Azimuth noise [rad] on each end.
    rng : numpy.random.Generator
        The random stream.
    connected : bool, default True
        Redraw the positions until the disk graph is connected.
    max_draws : int, default 1000
        Draws before giving up.

    Returns
    -------
    SyntheticNetwork
        The network.

    Raises
    ------
    ValueError
        If no (connected) disk graph is drawn in ``max_draws``.

    Examples
    --------
    >>> net = synthetic_network(10, 0.6, 0.1, np.random.default_rng(0))
    >>> net.y.shape == (len(net.edges),)
    True
    """
    geo, head, noise = rng.spawn(3)
    for _ in range(max_draws):
        p = geo.random((n, 2))
        e = disk_graph(p, radius)
        if len(e) and (not connected or connected_components(n, e).count == 1):
            break
    else:
        raise ValueError(f"no connected disk graph with n = {n}, radius = {radius} in {max_draws}")
    th = head.uniform(-np.pi, np.pi, n)
    d = p[e[:, 1]] - p[e[:, 0]]
    bearing = np.arctan2(d[:, 1], d[:, 0])
    az_ij = wrap_angle(bearing - th[e[:, 0]] + sigma * noise.standard_normal(len(e)))
    az_ji = wrap_angle(bearing + np.pi - th[e[:, 1]] + sigma * noise.standard_normal(len(e)))
    y = relative_rotations(e, az_ij, az_ji)
    return SyntheticNetwork(p, th, e, az_ij, az_ji, y, wrap_angle(th[e[:, 1]] - th[e[:, 0]]))


def _mse(est: np.ndarray, truth: np.ndarray) -> float:
    return float(np.mean(wrap_angle(est - truth) ** 2))


def _consistent_cost(net: SyntheticNetwork, theta: np.ndarray) -> float:
    """(4.4) cost of the consistent edge angles of ``theta``."""
    n = len(net.theta)
    return float(np.sum(wrap_angle(incidence_matrix(n, net.edges) @ theta - net.y) ** 2))


# --------------------------------------------------------------------------------------------
# Fig. 4.1 / 4.2
# --------------------------------------------------------------------------------------------

FIG412 = "piovan_fig4_1_2"


def _fig412_run(seed: int, n: int, sigma: float, cycles: str):
    net = synthetic_network(n, 2.0, sigma, np.random.default_rng(seed))
    cd = cycle_distributed(n, net.edges, net.y, cycles=cycles, max_iters=CD_MAX_ITERS, tol=CD_TOL)
    sync = synchronize(n, net.edges, net.y, weights=np.full(len(net.y), 1 / (2 * sigma**2)))
    return net, cd, sync


def _fig412_trial(seed: int, n: int, sigma: float, cycles: str) -> Row:
    net, cd, sync = _fig412_run(seed, n, sigma, cycles)
    return {
        "iterations": cd.iterations,
        "converged": cd.converged,
        "kappa": cd.kappa,
        "lambda_max": cd.lambda_max,
        "final_cycle_error": float(cd.cycle_error_max[-1]),
        "mse_meas": _mse(net.y, net.y_true),
        "mse_cd": _mse(cd.psi, net.y_true),
        "mse_sync": _mse(sync.psi, net.y_true),
        "cost_cd": float(np.sum(wrap_angle(cd.psi - net.y) ** 2)),
        "cost_sync": sync.cost / sync_weight(sigma),
        "certified": sync.certified,
    }


def sync_weight(sigma: float) -> float:
    """Weight of every edge for azimuth noise on both ends.

    Parameters
    ----------
    sigma : float
        Azimuth noise [rad].

    Returns
    -------
    float
        ``1 / sigma_y^2 = 1 / (2 sigma^2)``.

    Examples
    --------
    >>> sync_weight(0.5)
    2.0
    """
    return 1.0 / (2.0 * sigma**2)


def _edge_crlb(n: int, edges: np.ndarray, sigma_y: float) -> np.ndarray:
    """Standard deviation bound of every edge angle: ``sqrt(diag(B J^+ B^T))``."""
    B = incidence_matrix(n, edges).toarray()
    cov = B @ np.linalg.pinv(B.T @ B / sigma_y**2) @ B.T
    return np.sqrt(np.clip(np.diag(cov), 0.0, None))


_FIG412_KEYS = ["iterations", "final_cycle_error", "kappa", "lambda_max", "mse_meas", "mse_cd"]
_FIG412_KEYS += ["mse_sync", "cost_cd", "cost_sync"]


def _fig412_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """The table over trials per cycle basis, and Fig. 4.1 / 4.2 redrawn from trial 0 of
    each grid point."""
    out_dir = Path(out_dir)
    exp = _EXPERIMENTS[FIG412]
    groups = sorted({r["cycles"] for r in rows})
    md = write_markdown(out_dir / "piovan_fig4_1_2.md", _fig412_lines(rows, groups))
    outputs = [md, write_csv(out_dir / "piovan_fig4_1_2.csv", rows)]
    for c in groups:
        first = min((r for r in rows if r["cycles"] == c), key=lambda r: r["trial"])
        point = {k: first[k] for k in (*exp.fixed, *exp.grid)}
        net, cd, sync = _fig412_run(trial_seed(FIG412, point, 0), **point)
        outputs.append(_fig41_png(net, cd, sync, point, out_dir / f"piovan_fig4_1_{c}.png"))
        outputs.append(_fig42_png(cd, c, out_dir / f"piovan_fig4_2_{c}.png"))
    return outputs


def _fig412_lines(rows: list[Row], groups: list[str]) -> list[str]:
    keys = _FIG412_KEYS
    lines = [
        "Cycle-distributed iteration (4.7) on the complete graph K10, azimuth noise variance "
        f"0.01 (mean ± std over trials; tol {CD_TOL:g}). MSE: mean squared error per edge.",
        "",
        "| cycles | trials | converged | " + " | ".join(keys) + " | certified |",
        "|---" * (len(keys) + 4) + "|",
    ]
    for c in groups:
        sel = [r for r in rows if r["cycles"] == c]
        cells = [
            f"{np.mean([r[k] for r in sel]):.4g} ± {np.std([r[k] for r in sel]):.2g}" for k in keys
        ]
        conv = sum(bool(r["converged"]) for r in sel)
        cert = sum(bool(r["certified"]) for r in sel)
        lines.append(f"| {c} | {len(sel)} | {conv} | " + " | ".join(cells) + f" | {cert} |")
    return lines


def _fig41_png(net, cd, sync, point: dict, path: Path) -> Path:
    """Fig. 4.1: the edge angles over the iterations, with the truth (± the CRLB) and
    ``synchronize`` beside the final iterate."""
    n = len(net.theta)
    t = np.arange(cd.iterations + 1)
    crlb = _edge_crlb(n, net.edges, np.sqrt(2) * point["sigma"])
    fig, ax = pyplot().subplots(figsize=(7, 4.5))
    ax.plot(t, cd.psi_history, lw=0.8)
    # Truth and synchronize unwrapped next to the final iterate, at the right edge.
    end = cd.psi_history[-1]
    truth = end + wrap_angle(net.y_true - end)
    ax.errorbar(
        np.full(len(truth), t[-1] * 1.03),
        truth,
        yerr=crlb,
        fmt="o",
        ms=3,
        color="k",
        elinewidth=0.8,
        label="truth ± CRLB std",
    )
    ax.plot(
        np.full(len(truth), t[-1] * 1.06),
        end + wrap_angle(sync.psi - end),
        "x",
        color="C3",
        ms=4,
        label="synchronize",
    )
    ax.set_xlabel("iteration t")
    ax.set_ylabel("edge angle estimate ψ_e(t) [rad]")
    cycles = point["cycles"]
    ax.set_title(f"Fig. 4.1: angle estimates, K{n}, σ² = {point['sigma'] ** 2:g}, {cycles} cycles")
    ax.legend(loc="best", fontsize=8)
    return save_figure(fig, path)


def _fig42_png(cd, cycles: str, path: Path) -> Path:
    """Fig. 4.2: the cycle errors over the iterations, and their norm against the contraction
    factor ``|I - kappa C C^T|``."""
    t = np.arange(cd.iterations + 1)
    C = cd.cycles.matrix.toarray()
    ev = np.linalg.eigvalsh(C @ C.T)
    rate = max(abs(1 - cd.kappa * ev[0]), abs(1 - cd.kappa * ev[-1]))
    fig, (a1, a2) = pyplot().subplots(1, 2, figsize=(10, 4))
    a1.plot(t, cd.cycle_error_history, lw=0.8)
    a1.set_xlabel("iteration t")
    a1.set_ylabel("cycle error ε_ℓ(t) [rad]")
    a1.set_title(f"Fig. 4.2: cycle errors ({cycles} cycles)")
    norms = np.linalg.norm(cd.cycle_error_history, axis=1)
    a2.semilogy(t, np.maximum(norms, 1e-300), label="|ε(t)|")
    a2.semilogy(t, norms[0] * rate**t, "--", label=f"|ε(0)| ρ^t, ρ = |I - κF| = {rate:.3f}")
    a2.set_xlabel("iteration t")
    a2.set_ylabel("|ε(t)|")
    a2.legend(fontsize=8)
    return save_figure(fig, path)


# --------------------------------------------------------------------------------------------
# Fig. 4.3
# --------------------------------------------------------------------------------------------

FIG43 = "piovan_fig4_3"


def _fig43_trial(seed: int, n: int, sigma: float, radius: float) -> Row:
    net = synthetic_network(n, radius, sigma, np.random.default_rng(seed))
    e, m = net.edges, len(net.edges)
    sigma_y2 = 2.0 * sigma**2
    cd = cycle_distributed(n, e, net.y, max_iters=CD_MAX_ITERS, tol=CD_TOL, history=False)
    cdm = cycle_distributed(
        n, e, net.y, cycles="minimum", max_iters=CD_MAX_ITERS, tol=CD_TOL, history=False
    )
    sync = synchronize(n, e, net.y, weights=np.full(m, 1.0 / sigma_y2))
    crlb = orientation_crlb(n, e, np.sqrt(sigma_y2))
    return {
        "n_edges": m,
        "n_cycles": m - n + 1,
        "mse_meas": _mse(net.y, net.y_true),
        "mse_cd": _mse(cd.psi, net.y_true),
        "mse_cd_min": _mse(cdm.psi, net.y_true),
        "mse_sync": _mse(sync.psi, net.y_true),
        "mse_crlb": sigma_y2 * (n - 1) / m,
        "node_mse_sync": float(np.mean(wrap_angle(sync.theta - (net.theta - net.theta[0])) ** 2)),
        "node_mse_crlb": float(np.mean(crlb**2)),
        "cost_cd": float(np.sum(wrap_angle(cd.psi - net.y) ** 2)),
        "cost_cd_consistent": _consistent_cost(net, cd.theta),
        "cost_cd_min": float(np.sum(wrap_angle(cdm.psi - net.y) ** 2)),
        "cost_sync": sync.cost * sigma_y2,
        "sync_not_worse": bool(sync.cost * sigma_y2 <= _consistent_cost(net, cd.theta) + 1e-12),
        "certified": sync.certified,
        "cd_iterations": cd.iterations,
        "cd_min_iterations": cdm.iterations,
        "cd_converged": cd.converged and cdm.converged,
    }


# column, label, marker, face colour, marker size (nested sizes keep coinciding series visible)
_FIG43_SERIES = [
    ("mse_meas", "measurements |y - θ|²", "o", "none", 6),
    ("mse_cd", "(4.7), fundamental cycles", "o", None, 9),
    ("mse_cd_min", "(4.7), minimum cycle basis", "s", None, 5),
    ("mse_sync", "synchronize (certified LS)", "x", None, 6),
    ("mse_crlb", "CRLB σ_y² (n-1)/m", "_", None, 0),
]


def fig43_summary(rows: list[Row]) -> list[dict[str, float]]:
    """Per noise level and number of independent cycles: trial count and mean of every MSE
    column.

    Parameters
    ----------
    rows : list of dict
        The rows of ``piovan_fig4_3``.

    Returns
    -------
    list of dict
        ``sigma``, ``n_cycles``, ``trials`` and the means, ascending in (sigma, cycles).

    Examples
    --------
    >>> fig43_summary([])
    []
    """
    out = []
    for sig, r in sorted({(float(x["sigma"]), int(x["n_cycles"])) for x in rows}):
        sel = [x for x in rows if float(x["sigma"]) == sig and int(x["n_cycles"]) == r]
        summary = {"sigma": sig, "n_cycles": r, "trials": len(sel)}
        for key, *_ in _FIG43_SERIES:
            summary[key] = float(np.mean([x[key] for x in sel]))
        summary["node_mse_sync"] = float(np.mean([x["node_mse_sync"] for x in sel]))
        summary["node_mse_crlb"] = float(np.mean([x["node_mse_crlb"] for x in sel]))
        out.append(summary)
    return out


def _fig43_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Per noise level the cost comparison and summed MSE, the table of :func:`fig43_summary`
    and Fig. 4.3 (MSE against the number of cycles)."""
    out_dir = Path(out_dir)
    summary = fig43_summary(rows)
    sigmas = sorted({s["sigma"] for s in summary})
    md = write_markdown(out_dir / "piovan_fig4_3.md", _fig43_lines(rows, summary, sigmas))
    csv_path = write_csv(out_dir / "piovan_fig4_3.csv", rows)
    return [md, csv_path, _fig43_png(summary, sigmas, out_dir / "piovan_fig4_3.png")]


def _fig43_lines(rows: list[Row], summary: list[dict], sigmas: list[float]) -> list[str]:
    keys = [k for k, *_ in _FIG43_SERIES] + ["node_mse_sync", "node_mse_crlb"]
    lines = [
        "MSE per edge (rad²) against the number of independent cycles m - n + 1 (Fig. 4.3), "
        "means over trials; node_mse: orientations relative to node 0 against the CRLB. "
        "sigma: azimuth noise standard deviation on each end.",
        "",
    ]
    for sig in sigmas:
        sel = [r for r in rows if float(r["sigma"]) == sig]
        total = {k: float(np.sum([r[k] for r in sel])) for k in ("mse_cd", "mse_cd_min")}
        total["mse_sync"] = float(np.sum([r["mse_sync"] for r in sel]))
        lines.append(
            f"sigma = {sig:g}: synchronize's (4.4) cost |ψ - y|² ≤ that of (4.7) (its consistent "
            f"angles) on {sum(bool(r['sync_not_worse']) for r in sel)} of {len(sel)} trials; "
            f"summed MSE over the sweep: (4.7) fundamental {total['mse_cd']:.6g}, minimum "
            f"{total['mse_cd_min']:.6g}, synchronize {total['mse_sync']:.6g}; certified "
            f"{sum(bool(r['certified']) for r in sel)}; (4.7) converged "
            f"{sum(bool(r['cd_converged']) for r in sel)}."
        )
        lines.append("")
    lines += [
        "| sigma | cycles | trials | " + " | ".join(keys) + " |",
        "|---" * (len(keys) + 3) + "|",
    ]
    for s in summary:
        cells = " | ".join(f"{s[k]:.4g}" for k in keys)
        lines.append(f"| {s['sigma']:g} | {s['n_cycles']} | {s['trials']} | {cells} |")
    return lines


def _fig43_png(summary: list[dict], sigmas: list[float], path: Path) -> Path:
    fig, axes = pyplot().subplots(1, len(sigmas), figsize=(6.5 * len(sigmas), 4.5), squeeze=False)
    for ax, sig in zip(axes[0], sigmas, strict=True):
        part = [s for s in summary if s["sigma"] == sig]
        x = np.array([s["n_cycles"] for s in part])
        for key, label, marker, face, size in _FIG43_SERIES:
            yv = np.array([s[key] for s in part])
            if key == "mse_crlb":
                ax.plot(x, yv, "-", color="k", lw=1, label=label)
            else:
                ax.plot(x, yv, marker, ls="", mfc=face, ms=size, label=label)
        ax.set_xlabel("number of independent cycles m - n + 1")
        ax.set_ylabel("mean squared error per edge [rad²]")
        ax.set_title(f"Fig. 4.3: MSE, σ² = {sig**2:g} per azimuth")
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=8)
    return save_figure(fig, path)


_EXPERIMENTS = {
    FIG412: register(
        Experiment(
            name=FIG412,
            description="Piovan Fig. 4.1/4.2: cycle-distributed iteration (4.7) on K10, "
            "sigma^2 = 0.01, fundamental vs minimum cycles, with synchronize and the CRLB",
            grid={"cycles": ["fundamental", "minimum"]},
            trial=_fig412_trial,
            report=_fig412_report,
            trials=20,
            fixed={"n": 10, "sigma": 0.1},
        )
    ),
    FIG43: register(
        Experiment(
            name=FIG43,
            description="Piovan Fig. 4.3: MSE of measurements vs estimates as the number of "
            "independent cycles grows (10 nodes, disk graphs), (4.7), synchronize and the CRLB",
            grid={"sigma": [0.1, 0.5], "radius": [0.45, 0.55, 0.65, 0.8, 1.0, 1.2, 1.5]},
            trial=_fig43_trial,
            report=_fig43_report,
            trials=100,
            fixed={"n": 10},
        )
    ),
}
