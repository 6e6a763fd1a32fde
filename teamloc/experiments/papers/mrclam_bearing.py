"""Kennedy et al. on real robots: bearing-only localization on UTIAS MRCLAM dataset 6.

MRCLAM's five robots sight each other with monocular cameras (one-way robot-to-robot bearings,
about 4 per second for the whole team, each at its own camera time stamp). The time axis is
cut into consecutive windows of ``window`` seconds (the loader's tick grid,
:func:`teamloc.sim.datasets.mrclam_recording` with ``tick = window``); each window pools its
sightings into one static problem, evaluated against the Vicon ground truth at the window's
centre. Robots without ground truth at the centre (dataset 6's Robot1 after 771.9 s) are left
out of that window: their headings are unknown and their positions cannot be scored.

``method = "global"`` (Sec. III, d = 2; the "compass" upper bound): each bearing is rotated
into the Vicon frame by the observer's ground-truth heading interpolated at the bearing's own
time stamp (motion ``"true_heading"`` of :func:`~teamloc.adapters.windows.windowed_rows`; the
robots turn at up to 0.57 rad/s, so the window centre's heading would be off by degrees); the
sightings of each ordered pair are averaged on the circle; the maximal rigid components
(Theorems 2-3, :func:`~teamloc.estimators.bearing.rigid_components`) are embedded.
The estimator "can run" in a window when a component of three or more robots exists (two
robots carry no shape); the whole team is localized when one component holds every robot
with ground truth (:func:`~teamloc.estimators.bearing.global_bearing_embedding` then gives
the same positions).

``method = "relative"`` (Sec. IV, 2-D relative bearings): no heading reference at all. Each
bearing is carried into the observer's body frame at the window centre with the observer's
own odometry (the dead-reckoned heading change between the time stamp and the centre: motion
``"heading"`` of :func:`~teamloc.adapters.windows.windowed_rows`); the angles at each robot
between every pair it saw (:func:`~teamloc.adapters.bearings.pair_angles`) become the rows of
:func:`~teamloc.estimators.bearing.relative_bearing_embedding` (triangles, with the noise
completion of Sec. IV-C). It can run when a triangle-constrained component exists.

Errors (Sec. V-B, :func:`~teamloc.estimators.metrics.component_error`): each component is
aligned to the truth by a similarity (Procrustes) on its own; the window's error is the mean
point distance over its components (mm); medians and 90th percentiles are over the windows
that ran. ``error_fixed_rotation`` (global only) aligns by translation and scale alone, since
the compass fixes the orientation. Runtime: the estimator call per window.

The window trades availability against motion blur: the robots move at up to 0.09 m/s and
are about 2.4 m apart (median), so a 2 s window shifts a bearing by up to ~4 deg in the worst
case, against a bearing noise of ~0.3 deg (median absolute error at the exact time stamps).
The grid runs 0.5, 1, 2 and 4 s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teamloc.adapters import pair_angles, pair_bearings, windowed_rows
from teamloc.estimators.bearing import relative_bearing_embedding, rigid_components
from teamloc.estimators.metrics import component_error
from teamloc.experiments.datasets import DEFAULT_DATASET, load_dataset
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import (
    fmt,
    markdown_table,
    plot_cdf,
    pyplot,
    save_figure,
    write_markdown,
    write_table_csv,
)
from teamloc.experiments.stats import finite_mean, percentile
from teamloc.sim.datasets import mrclam_recording

METHODS = ["global", "relative"]
WINDOWS = [0.5, 1.0, 2.0, 4.0, 8.0]
# The motion model that carries each method's bearings (module docstring).
_MOTION = {"global": "true_heading", "relative": "heading"}


@dataclass(frozen=True)
class WindowResults:
    """Per window (arrays of length K) of one method over a run.

    Attributes
    ----------
    times : numpy.ndarray
        Window centres [s].
    ran : numpy.ndarray
        Whether the estimator ran (a component of three or more robots).
    error_mm, error_fixed_rotation_mm : numpy.ndarray
        Mean point error after a similarity (or translation and scale) alignment [mm]; NaN
        where it did not run (the second always NaN for ``relative``).
    runtime_s : numpy.ndarray
        Estimator wall time [s].
    n_robots : numpy.ndarray
        Robots with ground truth.
    n_embedded : numpy.ndarray
        Robots in components.
    whole : numpy.ndarray
        One component holds every robot with ground truth.
    n_bearings : numpy.ndarray
        Bearings used.
    proportion_triangular : numpy.ndarray
        Proportion of angles in triangles (``relative``; else NaN).
    """

    times: np.ndarray
    ran: np.ndarray
    error_mm: np.ndarray
    error_fixed_rotation_mm: np.ndarray
    runtime_s: np.ndarray
    n_robots: np.ndarray
    n_embedded: np.ndarray
    whole: np.ndarray
    n_bearings: np.ndarray
    proportion_triangular: np.ndarray


def _components(method: str, n: int, obs, tgt, angle) -> tuple[list, float]:
    """The method's components of one window's bearings (of three or more robots for
    ``global``), and the proportion triangular (``relative``; else NaN)."""
    if method == "global":
        edges, a = pair_bearings(n, obs, tgt, angle)
        comps = rigid_components(n, edges, np.column_stack([np.cos(a), np.sin(a)]))
        return [c for c in comps if len(c.nodes) >= 3], np.nan
    rows = pair_angles(n, obs, tgt, angle)
    if not len(rows):
        return [], np.nan
    res = relative_bearing_embedding(n, rows)
    return res.components, res.proportion_triangular


def evaluate_windows(
    path: str, method: str, window: float, start: float = 0.0, end: float = 0.0
) -> WindowResults:
    """Run ``method`` on every window of ``[start, end)``.

    Parameters
    ----------
    path : str
        Dataset name or path.
    method : {"global", "relative"}
        The estimator (module docstring).
    window : float
        Window length [s].
    start, end : float, default 0.0
        The span [s, dataset clock] (``end = 0``: the dataset's end).

    Returns
    -------
    WindowResults
        Per-window results.

    Raises
    ------
    ValueError
        On an unknown method.

    Examples
    --------
    >>> res = evaluate_windows(DEFAULT_DATASET, "global", 2.0, end=60.0)  # doctest: +SKIP
    >>> len(res.times)  # doctest: +SKIP
    30
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    data = load_dataset(str(path))
    rec = mrclam_recording(data, tick=window, start=start, end=end if end > 0 else None)
    rows = windowed_rows(rec, data, "bearings", motion=_MOTION[method])
    n, k_max = rec.n_robots, rec.n_ticks
    bounds = rows.bounds()
    out = {
        f: np.full(k_max, np.nan)
        for f in ("error_mm", "error_fixed_rotation_mm", "runtime_s", "proportion_triangular")
    }
    ran, whole = np.zeros(k_max, bool), np.zeros(k_max, bool)
    n_truth, n_emb, n_used = (np.zeros(k_max, int) for _ in range(3))
    for k in range(k_max):
        truth = rec.truth[k, :, :2]
        has = np.all(np.isfinite(truth), axis=1)
        n_truth[k] = has.sum()
        sl = slice(bounds[k], bounds[k + 1])
        obs, tgt, angle = rows.observer[sl], rows.target[sl], rows.azimuth[sl]
        keep = has[obs] & has[tgt] & np.isfinite(angle)
        n_used[k] = keep.sum()
        if not keep.any():
            continue
        t0 = time.perf_counter()
        comps, out["proportion_triangular"][k] = _components(
            method, n, obs[keep], tgt[keep], angle[keep]
        )
        out["runtime_s"][k] = time.perf_counter() - t0
        if not comps:
            continue
        ran[k] = True
        n_emb[k] = len(np.unique(np.concatenate([c.nodes for c in comps])))
        whole[k] = any(len(c.nodes) == n_truth[k] for c in comps)
        score = np.where(has[:, None], truth, 0.0)  # rows without truth are never in a component
        out["error_mm"][k] = 1000 * component_error(comps, score).mean
        if method == "global":
            out["error_fixed_rotation_mm"][k] = (
                1000 * component_error(comps, score, rotation=False).mean
            )
    return WindowResults(
        times=rec.times,
        ran=ran,
        n_robots=n_truth,
        n_embedded=n_emb,
        whole=whole,
        n_bearings=n_used,
        **out,
    )


def mrclam_bearing_trial(
    seed: int,
    method: str,
    window: float,
    dataset: str = DEFAULT_DATASET,
    start: float = 0.0,
    end: float = 0.0,
) -> Row:
    """One method and window length over ``[start, end)`` of the dataset.

    Parameters
    ----------
    seed : int
        Unused: real data has no randomness (deterministic).
    method : {"global", "relative"}
        The estimator.
    window : float
        Window length [s].
    dataset : str, default "MRCLAM_Dataset6"
        Dataset name or path.
    start, end : float, default 0.0
        The span [s, dataset clock] (``end = 0``: the dataset's end).

    Returns
    -------
    dict
        Windows, fractions that ran and held the whole team, median / p90 errors (and with
        the rotation fixed), runtimes, robots embedded, bearings per window, proportion
        triangular.

    Raises
    ------
    ValueError
        On an unknown method.

    Examples
    --------
    >>> mrclam_bearing_trial(0, "global", 4.0, end=60.0)["n_windows"]  # doctest: +SKIP
    15
    """
    res = evaluate_windows(dataset, method, window, start, end)
    ran = res.ran
    return {
        "n_windows": len(ran),
        "fraction_run": float(ran.mean()),
        "fraction_whole_team": float(res.whole.mean()),
        "median_error_mm": percentile(res.error_mm, 50),
        "p90_error_mm": percentile(res.error_mm, 90),
        "median_error_fixed_rotation_mm": percentile(res.error_fixed_rotation_mm, 50),
        "p90_error_fixed_rotation_mm": percentile(res.error_fixed_rotation_mm, 90),
        "median_runtime_ms": 1000 * percentile(res.runtime_s, 50),
        "p90_runtime_ms": 1000 * percentile(res.runtime_s, 90),
        "mean_robots_embedded": float(res.n_embedded[ran].mean()) if ran.any() else 0.0,
        "mean_bearings_per_window": float(res.n_bearings.mean()),
        "mean_proportion_triangular": finite_mean(res.proportion_triangular),
    }


_COLUMNS = [
    ("n_windows", "windows", "d"),
    ("mean_bearings_per_window", "bearings / window", ".1f"),
    ("fraction_run", "could run", ".3f"),
    ("fraction_whole_team", "whole team", ".3f"),
    ("mean_robots_embedded", "robots embedded", ".2f"),
    ("median_error_mm", "median error (mm)", ".1f"),
    ("p90_error_mm", "p90 error (mm)", ".1f"),
    ("median_error_fixed_rotation_mm", "median, rotation fixed (mm)", ".1f"),
    ("p90_error_fixed_rotation_mm", "p90, rotation fixed (mm)", ".1f"),
    ("median_runtime_ms", "median runtime (ms)", ".2f"),
    ("p90_runtime_ms", "p90 runtime (ms)", ".2f"),
    ("mean_proportion_triangular", "proportion triangular", ".3f"),
]


def mrclam_bearing_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """A table per method and window (markdown and CSV) and a PNG: how often each estimator
    could run, and the error distributions over the windows.

    Parameters
    ----------
    rows : list of dict
        The run's rows (:func:`mrclam_bearing_trial`).
    out_dir : Path
        Where to write.

    Returns
    -------
    list of Path
        ``mrclam_bearing.md``, ``.csv`` and ``.png``.

    Examples
    --------
    >>> paths = mrclam_bearing_report(rows, Path("runs/mb"))  # doctest: +SKIP
    """
    out_dir = Path(out_dir)
    rows = sorted(rows, key=lambda r: (METHODS.index(r["method"]), r["window"]))
    first = rows[0] if rows else {}
    span = f"[{first.get('start', 0.0)}, {first.get('end', 0.0) or 'end'}) s"
    table = [
        [r["method"], f"{r['window']:g}", *(fmt(r[key], spec) for key, _, spec in _COLUMNS)]
        for r in rows
    ]
    lines = [
        f"MRCLAM {Path(str(first.get('dataset', DEFAULT_DATASET))).name}, time span {span}, "
        "cut into consecutive windows. global: bearings rotated by the ground-truth heading "
        "at each time stamp (compass upper bound), maximal rigid components of >= 3 robots; "
        "relative: odometry-compensated relative bearings, triangle components. Errors after "
        "a similarity alignment per component, over the windows that ran.",
        "",
        *markdown_table(["method", "window (s)", *(c[1] for c in _COLUMNS)], table),
    ]
    md = write_markdown(out_dir / "mrclam_bearing.md", lines)
    csv_path = write_table_csv(
        out_dir / "mrclam_bearing.csv",
        ["method", "window_s"] + [key for key, _, _ in _COLUMNS],
        ([r["method"], r["window"]] + [r[key] for key, _, _ in _COLUMNS] for r in rows),
    )
    return [md, csv_path, _bearing_png(rows, out_dir / "mrclam_bearing.png")]


def _bearing_png(rows: list[Row], path: Path) -> Path:
    fig, axes = pyplot().subplots(1, 3, figsize=(15, 4.2))
    for method, marker in zip(METHODS, ("o", "s"), strict=True):
        rs = [r for r in rows if r["method"] == method]
        if not rs:
            continue
        win = [r["window"] for r in rs]
        axes[0].plot(win, [r["fraction_run"] for r in rs], marker=marker, label=method)
        for key, ls in (("median_error_mm", "-"), ("p90_error_mm", "--")):
            label = f"{method} {key.split('_')[0]}"
            axes[2].plot(win, [r[key] for r in rs], marker=marker, ls=ls, label=label)
    for r in (r for r in rows if r["method"] == "global"):
        res = evaluate_windows(r["dataset"], "global", r["window"], r["start"], r["end"])
        e = res.error_mm[np.isfinite(res.error_mm)]
        plot_cdf(axes[1], e, label=f"{r['window']:g} s ({len(e)} ran)")
    axes[0].set(xscale="log", xlabel="window (s)", ylabel="fraction of windows")
    axes[0].set_title("could run")
    axes[1].set(xscale="log", xlabel="error (mm)", ylabel="fraction of the windows that ran")
    axes[1].set_title("global bearings: error CDF per window length")
    axes[2].set(xscale="log", yscale="log", xlabel="window (s)", ylabel="error (mm)")
    axes[2].set_title("error over the windows that ran")
    for ax in (axes[0], axes[2]):
        ax.minorticks_off()
        ax.set_xticks(WINDOWS, [f"{w:g}" for w in WINDOWS])
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(
        "Kennedy et al. bearing localization on MRCLAM (5 real robots, Vicon ground truth)",
        fontsize=11,
    )
    return save_figure(fig, path)


register(
    Experiment(
        name="mrclam_bearing",
        description="Kennedy et al. on MRCLAM dataset 6: global-bearing rigid components with "
        "ground-truth headings (compass upper bound) and odometry-compensated relative-bearing "
        "triangles, over consecutive windows; errors against Vicon, runtime, availability",
        grid={"method": METHODS, "window": WINDOWS},
        trial=mrclam_bearing_trial,
        report=mrclam_bearing_report,
        trials=1,
        fixed={"dataset": DEFAULT_DATASET, "start": 0.0, "end": 0.0},
    )
)
