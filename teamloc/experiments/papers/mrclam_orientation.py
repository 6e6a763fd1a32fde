"""Orientation localization from mutual bearings on real robots: UTIAS MRCLAM dataset 6.

Piovan's methods (the ring formula eq. 4.5/4.6 and the cycle-distributed iteration (4.7), where
the mutual graph has cycles) and the certified :func:`~teamloc.estimators.orientation.synchronize`
run on the robot-to-robot camera sightings of MRCLAM, window by window, against the Vicon
headings (errors of every robot relative to a reference robot of its component, wrapped).

The data and the window
-----------------------
MRCLAM sightings are one-way: robot ``i`` detects ``j``'s barcode at one instant, ``j`` detects
``i`` at another (bearing sigma about 0.4 deg, range sigma about 0.09 m). In dataset 6 the team
of 5 makes about 4.4 robot sightings per second; the median time from a sighting to the nearest
reciprocal one is 38 s, and only 11 % have one within 0.25 s. A mutual pair therefore has to be
assembled within a window, and the robots move meanwhile (up to 0.09 m/s and 0.57 rad/s, so
3 deg of turn in 0.1 s, ten times the bearing noise).

The run is cut into consecutive windows of ``window`` seconds (the Recording's tick grid,
:func:`~teamloc.sim.datasets.mrclam_recording` with ``tick = window``). An ordered pair seen both
ways in a window is a mutual edge. Every sighting of those pairs is brought to one reference
instant per window, ``t_ref`` (the mean time of its mutual sightings), then each direction's
azimuths are averaged (circular mean) and eq. 3.2 gives ``y = theta_j - theta_i`` at ``t_ref``.
``motion`` says how sightings are brought to ``t_ref``:

``"none"``
    As measured, as if simultaneous (Piovan's static model).
``"odometry"``
    With dead reckoning of the logged (v, omega) (exact arcs), by the motion-compensated
    windows of :func:`~teamloc.adapters.windows.windowed_rows` (mutual rows, motion
    ``"odometry"``): the observer's motion between the sighting and ``t_ref`` exactly, the
    target's rotated into the observer's frame by the pair's relative heading from a first pass
    (its error, about 0.01 rad, times a displacement of at most 0.09 m/s times the offset, is
    negligible).
``"odometry_lag"``
    The same with the logged velocities delayed by ``odometry_lag`` seconds (0.2 s): in
    dataset 6 the logged (v, omega) lead the Vicon motion by 0.16-0.22 s depending on the robot
    (:func:`odometry_latency`: cross-correlation of omega with Vicon's heading rate), while the
    camera bearings agree with Vicon at zero lag (landmark bearings fit best within +-0.05 s), so
    the logged values behave like commands executed 0.2 s later. This one number is
    calibrated with ground truth; ``"odometry"`` shows what the data give without it.

Choice of window (the report states it from the sweep): the longest window, with
``"odometry_lag"``, whose 90th-percentile heading error stays within ``WINDOW_RULE`` (1.5) times
that of the shortest window. Compensation keeps the error near the bearing-noise level while
the window grows, so a longer window turns more of the run into usable mutual pairs (2 s: 3.5
times the run time of 0.25 s windows, with p90 1.47 times larger); beyond about 5 s the
dead-reckoning drift dominates. Cycles of mutual edges need windows of 30 s or more in this
dataset, so the cycle methods can only be shown where drift is large.

Per window the estimators run on the whole mutual graph (5 robots; each connected component has
its own reference, Theorem 11): ``tree`` (the measurements ``y`` integrated along a spanning
tree: no cycle information), ``sync`` (weights from the sample counts,
:func:`~teamloc.adapters.edge_rotations`), and where the graph has cycles ``cd``
and ``cd_min`` ((4.7) with fundamental / minimum cycle bases), and ``ring`` on components that
are one cycle. Errors are evaluated where Vicon has both robots (dataset 6's Robot1 track ends
at 771.9 s).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teamloc.adapters import (
    MutualBearings,
    edge_rotations,
    mutual_bearings_per_window,
    truth_poses,
    truth_samples,
    velocity_samples,
    windowed_rows,
)
from teamloc.estimators.graphs import connected_components
from teamloc.estimators.orientation import absolute_orientations, cycle_distributed, synchronize
from teamloc.experiments.datasets import DEFAULT_DATASET, ODOMETRY_LAG, load_dataset
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import (
    fmt,
    markdown_table,
    pyplot,
    save_figure,
    write_csv,
    write_markdown,
)
from teamloc.experiments.rings import ring_edge_angles
from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import MrclamData, mrclam_recording

__all__ = [
    "DEFAULT_DATASET",
    "WINDOW_RULE",
    "WindowSet",
    "chosen_window",
    "evaluate_window",
    "mutual_windows",
    "odometry_latency",
]

WINDOW_RULE = 1.5  # p90 growth over the shortest window accepted for a longer one
BEARING_SIGMA_DEG = 0.4  # robot-to-robot bearing noise of MRCLAM (Leung et al. 2011)
MOTIONS = ("none", "odometry", "odometry_lag")
METHODS = ("tree", "sync", "cd", "cd_min", "ring")
CD_TOL = 1e-9
CD_MAX_ITERS = 100_000


def odometry_latency(data: MrclamData, lags: np.ndarray | None = None) -> np.ndarray:
    """How far each robot's logged velocities lead its ground-truth motion.

    Parameters
    ----------
    data : MrclamData
        The parsed dataset.
    lags : numpy.ndarray, optional
        Candidate lags [s]; default -0.1 to 0.5 s in 20 ms steps.

    Returns
    -------
    numpy.ndarray
        (robots,) the lag [s] that best aligns each robot's logged omega with Vicon's heading
        rate (least squares over a 50 ms grid of the Vicon span; positive: the log leads).

    Examples
    --------
    >>> odometry_latency(load_dataset(DEFAULT_DATASET))  # doctest: +SKIP
    array([0.2 , 0.16, 0.22, 0.18, 0.2 ])
    """
    lags = np.arange(-0.1, 0.5, 0.02) if lags is None else lags
    out = np.empty(data.n_robots)
    for r in range(data.n_robots):
        g, o = truth_samples(data, r), velocity_samples(data, r)
        t = np.arange(max(g[0, 0], o[0, 0]) + 1.0, min(g[-1, 0], o[-1, 0]) - 1.0, 0.05)
        rate = np.gradient(np.unwrap(truth_poses(data, r, t)[:, 2]), t)
        cost = [np.mean((np.interp(t - lag, o[:, 0], o[:, 2]) - rate) ** 2) for lag in lags]
        out[r] = lags[int(np.argmin(cost))]
    return out


# --------------------------------------------------------------------------------------------
# windows of mutual sightings
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WindowSet:
    """The windows of a run that hold mutual pairs, with the azimuths brought to ``t_ref``.

    Attributes
    ----------
    window : float
        Window length [s].
    n_windows : int
        Number of windows in the run (with or without mutual pairs).
    n_robots : int
        Number of robots.
    ticks : numpy.ndarray
        (w,) index of each window with mutual pairs (the Recording's tick).
    t_ref : numpy.ndarray
        (w,) reference instant of each [s, dataset clock]: the mean time of its mutual
        sightings.
    pairs : list of MutualBearings
        (w,) mutual pairs per window (azimuths at ``t_ref``; ``counts`` the sightings behind
        each direction).
    max_offset : numpy.ndarray
        (w,) largest ``|t - t_ref|`` over the window's mutual sightings [s].
    compensation_s : float
        Wall time spent on windowing and motion compensation [s].
    """

    window: float
    n_windows: int
    n_robots: int
    ticks: np.ndarray
    t_ref: np.ndarray
    pairs: list[MutualBearings]
    max_offset: np.ndarray
    compensation_s: float


def mutual_windows(
    data: MrclamData,
    window: float,
    motion: str = "odometry_lag",
    lag: float = ODOMETRY_LAG,
    start: float | None = None,
    end: float | None = None,
) -> WindowSet:
    """Cut the run into windows and assemble each one's mutual pairs (module docstring).

    Parameters
    ----------
    data : MrclamData
        The parsed dataset.
    window : float
        Window length [s].
    motion : {"none", "odometry", "odometry_lag"}, default "odometry_lag"
        How sightings are brought to each window's reference instant.
    lag : float, default 0.2
        Delay of the logged velocities with ``"odometry_lag"`` [s].
    start, end : float, optional
        The span of the run [s, dataset clock]; default all of it.

    Returns
    -------
    WindowSet
        The windows with mutual pairs.

    Raises
    ------
    ValueError
        On an unknown motion, or a span shorter than one window.

    Examples
    --------
    >>> ws = mutual_windows(load_dataset(DEFAULT_DATASET), 2.0, start=100.0, end=300.0)
    ... # doctest: +SKIP
    >>> ws.n_windows  # doctest: +SKIP
    100
    """
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {MOTIONS}, got {motion!r}")
    rec = mrclam_recording(data, tick=window, start=start, end=end)
    model = "none" if motion == "none" else "odometry"
    shift = lag if motion == "odometry_lag" else 0.0
    start_s = time.perf_counter()
    rows = windowed_rows(
        rec, data, "bearings", motion=model, lag=shift, reference="mean", mutual=True
    )
    comp_s = time.perf_counter() - start_s
    ticks, pairs = mutual_bearings_per_window(rows)
    bounds = rows.bounds()
    gap = np.abs(rows.time - rows.t_ref)
    offset = np.array([gap[bounds[w] : bounds[w + 1]].max() for w in ticks]).reshape(-1)
    return WindowSet(
        window=float(window),
        n_windows=rec.n_ticks,
        n_robots=rec.n_robots,
        ticks=ticks,
        t_ref=rows.t_ref[bounds[ticks]],
        pairs=pairs,
        max_offset=offset,
        compensation_s=comp_s,
    )


# --------------------------------------------------------------------------------------------
# estimates and errors per window
# --------------------------------------------------------------------------------------------


def _errors(theta: np.ndarray, truth: np.ndarray, labels: np.ndarray, nodes: np.ndarray) -> list:
    """Heading errors of ``nodes`` relative to the first node of their component that has
    ground truth (the reference); wrapped, [rad]."""
    out = []
    have = nodes & np.isfinite(truth)
    for c in np.unique(labels[have]):
        members = np.flatnonzero(have & (labels == c))
        ref, rest = members[0], members[1:]
        out += wrap_angle((theta[rest] - theta[ref]) - (truth[rest] - truth[ref])).tolist()
    return out


def _ring_psi(n: int, edges: np.ndarray, y: np.ndarray, labels: np.ndarray, c: int):
    """Ring formula on component ``c`` when it is one cycle: its edge rows and angles."""
    rows = np.flatnonzero(labels[edges[:, 0]] == c)
    nodes = np.unique(edges[rows])
    local = np.full(n, -1)
    local[nodes] = np.arange(len(nodes))
    psi = ring_edge_angles(len(nodes), local[edges[rows]], y[rows])
    return None if psi is None else (rows, psi)


def _ring_errors(n, e, y, labels, ring_components, truth) -> list | None:
    """Heading errors of the ring formula on the components that are one cycle (None when
    none is)."""
    psi = y.copy()
    ring_nodes = np.zeros(n, dtype=bool)
    for c in ring_components:
        ring = _ring_psi(n, e, y, labels, int(c))
        if ring is not None:
            psi[ring[0]] = ring[1]
            ring_nodes |= labels == c
    if not ring_nodes.any():
        return None
    theta = absolute_orientations(n, e, psi).theta
    return _errors(theta, truth, labels, ring_nodes)


def _timed(f, *args, **kwargs):
    start = time.perf_counter()
    out = f(*args, **kwargs)
    return out, 1e3 * (time.perf_counter() - start)


def evaluate_window(mb: MutualBearings, truth: np.ndarray, sigma: float) -> dict:
    """Every method's heading errors on one window, its runtime and graph facts.

    Parameters
    ----------
    mb : MutualBearings
        The window's mutual pairs.
    truth : numpy.ndarray
        (n,) Vicon headings at ``t_ref`` [rad] (NaN where missing).
    sigma : float
        The bearing noise [rad] (for the weights).

    Returns
    -------
    dict
        ``errors`` {method: list of heading errors [rad]} for ``tree``, ``sync`` and, on the
        components with cycles, ``cd``, ``cd_min``, ``ring`` (one-cycle components),
        ``sync_cyc`` and ``tree_cyc`` (``sync`` / ``tree`` on the robots where ``cd`` runs);
        ``ms`` {method: runtime}; ``all_joined``, ``cycles``, ``ring`` flags and ``edges``.

    Examples
    --------
    >>> res = evaluate_window(mb, truth, np.deg2rad(0.4))  # doctest: +SKIP
    """
    n, e = mb.n, mb.edges
    er = edge_rotations(mb, sigma)
    comps = connected_components(n, e)
    labels = comps.labels
    size = np.bincount(labels, minlength=comps.count)
    m_c = np.bincount(labels[e[:, 0]], minlength=comps.count)
    cyclic_c = m_c > size - 1
    joined = size[labels] >= 2
    cyclic = cyclic_c[labels]
    out: dict = {"errors": {}, "ms": {}}
    tree, out["ms"]["tree"] = _timed(lambda: absolute_orientations(n, e, er.y).theta)
    sync, out["ms"]["sync"] = _timed(lambda: synchronize(n, e, er.y, weights=er.weights).theta)
    out["errors"]["tree"] = _errors(tree, truth, labels, joined)
    out["errors"]["sync"] = _errors(sync, truth, labels, joined)
    if cyclic.any():
        kw = {"max_iters": CD_MAX_ITERS, "tol": CD_TOL, "history": False}
        cd, out["ms"]["cd"] = _timed(cycle_distributed, n, e, er.y, **kw)
        cdm = cycle_distributed(n, e, er.y, cycles="minimum", **kw)
        out["errors"]["cd"] = _errors(cd.theta, truth, labels, cyclic)
        out["errors"]["cd_min"] = _errors(cdm.theta, truth, labels, cyclic)
        out["errors"]["sync_cyc"] = _errors(sync, truth, labels, cyclic)
        out["errors"]["tree_cyc"] = _errors(tree, truth, labels, cyclic)
        rings = np.flatnonzero(cyclic_c & (m_c == size))
        ring = _ring_errors(n, e, er.y, labels, rings, truth)
        if ring is not None:
            out["errors"]["ring"] = ring
    out["all_joined"] = comps.count == 1
    out["cycles"] = bool(cyclic.any())
    out["ring"] = "ring" in out["errors"]
    out["edges"] = len(e)
    return out


# --------------------------------------------------------------------------------------------
# the experiment
# --------------------------------------------------------------------------------------------

NAME = "mrclam_orientation"
SERIES = ("tree", "sync", "cd", "cd_min", "ring", "sync_cyc", "tree_cyc")


@functools.lru_cache(maxsize=2)
def _latency(path: str) -> float:
    return float(np.mean(odometry_latency(load_dataset(path))))


def orientation_trial(
    seed: int,
    window: float,
    motion: str,
    dataset: str = DEFAULT_DATASET,
    odometry_lag: float = ODOMETRY_LAG,
    start: float = 0.0,
    end: float = math.inf,
    bearing_sigma_deg: float = BEARING_SIGMA_DEG,
) -> Row:
    """The whole run (or ``[start, end)``) cut into windows, every method on every window.

    Parameters
    ----------
    seed : int
        Unused: real data has no randomness (deterministic).
    window : float
        Window length [s].
    motion : {"none", "odometry", "odometry_lag"}
        How sightings are brought to each window's reference instant.
    dataset : str, default "MRCLAM_Dataset6"
        Dataset name or path.
    odometry_lag : float, default 0.2
        Delay of the logged velocities with ``"odometry_lag"`` [s].
    start, end : float
        The span [s, dataset clock] (``end = inf``: to the end).
    bearing_sigma_deg : float, default 0.4
        Bearing noise for the weights [deg].

    Returns
    -------
    dict
        Window counts and fractions (with pairs, all robots joined, cycles, a ring,
        evaluated), edges and sightings per window, the median offset, per method the count,
        median and 90th percentile of the heading errors [deg], runtimes [ms] and the
        measured latency of the log [s].

    Raises
    ------
    ValueError
        On an unknown motion.

    Examples
    --------
    >>> orientation_trial(0, 2.0, "odometry_lag", end=300.0)["sync_n"] > 0  # doctest: +SKIP
    True
    """
    del seed
    data = load_dataset(str(dataset))
    ws = mutual_windows(data, window, motion, odometry_lag, start, None if math.isinf(end) else end)
    truth = np.column_stack([truth_poses(data, r, ws.t_ref)[:, 2] for r in range(ws.n_robots)])
    errors: dict[str, list] = {k: [] for k in SERIES}
    ms: dict[str, list] = {"tree": [], "sync": [], "cd": []}
    flags = {"all_joined": 0, "cycles": 0, "ring": 0, "evaluated": 0}
    edges, counts = [], []
    for w, mb in enumerate(ws.pairs):
        res = evaluate_window(mb, truth[w], np.deg2rad(bearing_sigma_deg))
        for k, v in res["errors"].items():
            errors[k] += v
        for k, v in res["ms"].items():
            ms[k].append(v)
        for k in ("all_joined", "cycles", "ring"):
            flags[k] += bool(res[k])
        flags["evaluated"] += bool(res["errors"]["sync"])
        edges.append(res["edges"])
        counts += mb.counts.ravel().tolist()
    row = _coverage_row(ws, flags, edges, counts)
    for k in SERIES:
        e = np.degrees(np.abs(errors[k]))
        row[f"{k}_n"] = len(e)
        row[f"{k}_med_deg"] = float(np.median(e)) if len(e) else np.nan
        row[f"{k}_p90_deg"] = float(np.percentile(e, 90)) if len(e) else np.nan
    row["compensation_ms"] = 1e3 * ws.compensation_s / max(len(ws.pairs), 1)
    for k, v in ms.items():
        row[f"{k}_ms"] = float(np.median(v)) if v else np.nan
    row["measured_latency_s"] = _latency(str(dataset))
    return row


def _coverage_row(ws: WindowSet, flags: dict, edges: list, counts: list) -> Row:
    total = max(ws.n_windows, 1)
    return {
        "n_windows": ws.n_windows,
        "windows_with_pairs": len(ws.pairs),
        "frac_pairs": len(ws.pairs) / total,
        "frac_all_robots": flags["all_joined"] / total,
        "frac_cycles": flags["cycles"] / total,
        "frac_ring": flags["ring"] / total,
        "frac_evaluated": flags["evaluated"] / total,
        "edges_per_window": float(np.mean(edges)) if edges else 0.0,
        "sightings_per_direction": float(np.mean(counts)) if counts else 0.0,
        "max_offset_med_s": float(np.median(ws.max_offset)) if len(ws.pairs) else np.nan,
    }


# --------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------

_COVERAGE = [
    "windows_with_pairs",
    "frac_pairs",
    "frac_all_robots",
    "frac_cycles",
    "frac_ring",
    "edges_per_window",
    "sightings_per_direction",
    "max_offset_med_s",
    "sync_n",
    "sync_med_deg",
    "sync_p90_deg",
    "compensation_ms",
    "sync_ms",
]
_CYCLIC = [
    "frac_cycles",
    "cd_n",
    "cd_med_deg",
    "cd_p90_deg",
    "cd_min_med_deg",
    "cd_min_p90_deg",
    "ring_n",
    "ring_med_deg",
    "ring_p90_deg",
    "sync_cyc_med_deg",
    "sync_cyc_p90_deg",
    "tree_cyc_med_deg",
    "tree_cyc_p90_deg",
    "cd_ms",
]


def _table(rows: list[Row], columns: list[str]) -> list[str]:
    cells = ([fmt(r["window"]), r["motion"], *(fmt(r[c]) for c in columns)] for r in rows)
    return markdown_table(["window_s", "motion", *columns], cells)


def chosen_window(rows: list[Row]) -> Row | None:
    """The window the report recommends.

    Parameters
    ----------
    rows : list of dict
        Trial rows (``window``, ``motion``, ``sync_p90_deg``).

    Returns
    -------
    dict or None
        The row of the longest ``"odometry_lag"`` window whose synchronize p90 error is
        within :data:`WINDOW_RULE` times that of the shortest window; None without such rows.

    Examples
    --------
    >>> rows = [{"window": w, "motion": "odometry_lag", "sync_p90_deg": p}
    ...         for w, p in ((0.5, 2.0), (2.0, 2.9), (5.0, 3.5))]
    >>> chosen_window(rows)["window"]
    2.0
    """
    lag = sorted((r for r in rows if r["motion"] == "odometry_lag"), key=lambda r: r["window"])
    lag = [r for r in lag if math.isfinite(r["sync_p90_deg"])]
    if not lag:
        return None
    limit = WINDOW_RULE * lag[0]["sync_p90_deg"]
    return [r for r in lag if r["sync_p90_deg"] <= limit][-1]


def _covered_s(r: Row) -> float:
    """Run time [s] inside windows where synchronize could run."""
    return r["windows_with_pairs"] * r["window"]


def _headline(rows: list[Row]) -> list[str]:
    c = chosen_window(rows)
    if c is None:
        return []
    first = min((r for r in rows if r["motion"] == "odometry_lag"), key=lambda r: r["window"])
    growth = c["sync_p90_deg"] / first["sync_p90_deg"]
    coverage = _covered_s(c) / max(_covered_s(first), 1e-12)
    return [
        f"**Chosen window: {c['window']:g} s, odometry-compensated (lag "
        f"{c['odometry_lag']:g} s).** synchronize: median heading error "
        f"{c['sync_med_deg']:.2f}°, 90th percentile {c['sync_p90_deg']:.2f}° over "
        f"{c['sync_n']} robot headings (relative to a reference robot) in "
        f"{c['windows_with_pairs']} of {c['n_windows']} windows: it could run in "
        f"{100 * c['frac_pairs']:.1f} % of the windows (at least one mutual pair), "
        f"{_covered_s(c):.0f} s of the run; all robots were joined in "
        f"{100 * c['frac_all_robots']:.1f} %, and the mutual graph had a cycle (cycle methods) in "
        f"{100 * c['frac_cycles']:.1f} %. Runtime per window (median): "
        f"{c['compensation_ms']:.2f} ms of motion compensation, {c['sync_ms']:.2f} ms for "
        f"synchronize. Why: the longest window whose p90 is within {WINDOW_RULE:g}× that of the "
        f"shortest ({first['window']:g} s: p90 {first['sync_p90_deg']:.2f}°, "
        f"{_covered_s(first):.0f} s of the run); here "
        f"{growth:.2f}× with {coverage:.1f}× the coverage. Longer "
        "windows let dead-reckoning drift dominate.",
        "",
    ]


def _caption(rows: list[Row]) -> str:
    if not rows:
        return ""
    source = Path(str(rows[0]["dataset"])).name
    return (
        f"Orientation localization from mutual bearings on {source}: windows of `window_s` "
        "seconds tiling the run, heading errors of every robot relative to the first robot of "
        "its mutual-graph component that has Vicon truth, wrapped, in degrees (median / 90th "
        "percentile over all robots and windows). frac_*: fraction of all windows with at least "
        "one mutual pair (synchronize runs), with all robots joined, with a cycle (the cycle "
        "methods run), with a ring component (the ring formula runs). motion: how sightings "
        "are brought to a common instant (none / dead reckoning / dead reckoning with the "
        f"logged velocities delayed by the lag; measured latency of the log: "
        f"{rows[0]['measured_latency_s']:.2f} s)."
    )


def _report(rows: list[Row], out_dir: Path) -> list[Path]:
    """The coverage and synchronize table, the table of windows with cycles, the chosen
    window, and three panels: errors against the window length, where the estimators can
    run, and the cycle methods."""
    out_dir = Path(out_dir)
    rows = sorted(rows, key=lambda r: (MOTIONS.index(r["motion"]), r["window"]))
    lines = [
        _caption(rows),
        "",
        *_headline(rows),
        "### Coverage and synchronize",
        "",
        *_table(rows, _COVERAGE),
        "",
        "### Windows with cycles: (4.7), ring formula, and synchronize / tree on the same "
        "components",
        "",
        *_table([r for r in rows if r["frac_cycles"] > 0], _CYCLIC),
    ]
    md = write_markdown(out_dir / f"{NAME}.md", lines)
    csv_path = write_csv(out_dir / f"{NAME}.csv", rows)
    fig, (a1, a2, a3) = pyplot().subplots(1, 3, figsize=(17, 4.6))
    chosen = chosen_window(rows)
    _errors_panel(a1, rows, chosen)
    _coverage_panel(a2, rows, chosen)
    _cycles_panel(a3, rows)
    return [md, csv_path, save_figure(fig, out_dir / f"{NAME}.png")]


def _errors_panel(ax, rows: list[Row], chosen: Row | None) -> None:
    for k, motion in enumerate(m for m in MOTIONS if any(r["motion"] == m for r in rows)):
        part = [r for r in rows if r["motion"] == motion]
        x = np.array([r["window"] for r in part])
        ax.plot(
            x, [r["sync_med_deg"] for r in part], "o-", color=f"C{k}", label=f"{motion}: median"
        )
        ax.plot(x, [r["sync_p90_deg"] for r in part], "s--", color=f"C{k}", label=f"{motion}: p90")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("window [s]")
    ax.set_ylabel("heading error [deg]")
    ax.set_title("synchronize on mutual pairs vs window length", fontsize=10)
    if chosen:
        ax.axvline(chosen["window"], color="0.6", lw=0.8)
    ax.legend(fontsize=7)


def _coverage_panel(ax, rows: list[Row], chosen: Row | None) -> None:
    part = [r for r in rows if r["motion"] == rows[0]["motion"]] if rows else []
    x = np.array([r["window"] for r in part])
    for key, label in (
        ("frac_pairs", "≥ 1 mutual pair (synchronize)"),
        ("frac_all_robots", "all robots joined"),
        ("frac_cycles", "a cycle ((4.7))"),
        ("frac_ring", "a ring component (ring formula)"),
    ):
        ax.plot(x, [r[key] for r in part], "o-", label=label)
    ax.set_xscale("log")
    ax.set_xlabel("window [s]")
    ax.set_ylabel("fraction of windows")
    ax.set_title("where the estimators can run", fontsize=10)
    if chosen:
        ax.axvline(chosen["window"], color="0.6", lw=0.8)
    ax.legend(fontsize=7)


def _cycles_panel(ax, rows: list[Row]) -> None:
    cyc = [r for r in rows if r["motion"] == "odometry_lag" and r["cd_n"] > 0]
    names = ["tree_cyc", "cd", "cd_min", "ring", "sync_cyc"]
    labels = ["tree (no cycles)", "(4.7) fund.", "(4.7) min.", "ring formula", "synchronize"]
    width = 0.8 / max(len(cyc), 1)
    for k, r in enumerate(cyc):
        pos = np.arange(len(names)) + (k - (len(cyc) - 1) / 2) * width
        med = [r[f"{m}_med_deg"] for m in names]
        ax.bar(pos, med, width, color=f"C{k}", label=f"{r['window']:g} s (median)")
        ax.plot(pos, [r[f"{m}_p90_deg"] for m in names], "k_", ms=12)
    ax.set_xticks(np.arange(len(names)), labels, fontsize=8)
    ax.set_ylabel("heading error [deg] (bars: median, ticks: p90)")
    ax.set_title("windows with cycles (odometry_lag)", fontsize=10)
    if cyc:
        ax.legend(fontsize=7)


register(
    Experiment(
        name=NAME,
        description="MRCLAM dataset 6: orientation localization from mutual bearings in "
        "windows (ring formula, (4.7) where cycles exist, synchronize) against Vicon headings; "
        "window length and motion compensation swept",
        grid={"window": [0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0], "motion": list(MOTIONS)},
        trial=orientation_trial,
        report=_report,
        trials=1,
        fixed={
            "dataset": DEFAULT_DATASET,
            "odometry_lag": ODOMETRY_LAG,
            "start": 0.0,
            "end": math.inf,
            "bearing_sigma_deg": BEARING_SIGMA_DEG,
        },
    )
)
