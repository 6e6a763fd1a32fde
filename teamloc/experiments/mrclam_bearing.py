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
time stamp (the robots turn at up to 0.57 rad/s, so the window centre's heading would be off
by degrees); the sightings of each ordered pair are averaged on the circle; the maximal rigid
components (Theorems 2-3, :func:`~teamloc.estimators.bearing.rigid_components`) are embedded.
The estimator "can run" in a window when a component of three or more robots exists (two
robots carry no shape); the whole team is localized when one component holds every robot
with ground truth (:func:`~teamloc.estimators.bearing.global_bearing_embedding` then gives
the same positions).

``method = "relative"`` (Sec. IV, 2-D relative bearings): no heading reference at all. Each
bearing is carried into the observer's body frame at the window centre with the observer's
own odometry (the heading change between the time stamp and the centre,
:meth:`~teamloc.sim.datasets.MrclamData.dead_reckoning`); the angles at each robot between
every pair it saw become the rows of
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

import csv
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teamloc.estimators.bearing import relative_bearing_embedding, rigid_components
from teamloc.estimators.metrics import component_error
from teamloc.experiments._mrclam import DEFAULT_DATASET, load_dataset
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.geometry import wrap_angle

METHODS = ["global", "relative"]
WINDOWS = [0.5, 1.0, 2.0, 4.0, 8.0]


@dataclass(frozen=True)
class WindowResults:
    """Per window (arrays of length K): centre ``times`` [s], whether the estimator ``ran``,
    its ``error_mm`` and ``error_fixed_rotation_mm`` (NaN where it did not run; the second
    NaN for ``relative``), ``runtime_s``, ``n_robots`` with ground truth, ``n_embedded``
    robots in components, ``whole`` (one component holds every robot with ground truth),
    ``n_bearings`` used, ``proportion_triangular`` (``relative``; else NaN)."""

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


def _pair_means(obs: np.ndarray, tgt: np.ndarray, angle: np.ndarray, n: int):
    """Circular mean angle per ordered pair seen: (observers, targets, angles)."""
    key = obs.astype(np.int64) * n + tgt
    keys, inv = np.unique(key, return_inverse=True)
    c = np.bincount(inv, weights=np.cos(angle))
    s = np.bincount(inv, weights=np.sin(angle))
    return keys // n, keys % n, np.arctan2(s, c)


def evaluate_windows(
    path: str, method: str, window: float, start: float = 0.0, end: float = 0.0
) -> WindowResults:
    """Run ``method`` on every window of ``[start, end)`` (``end = 0``: the dataset's end)."""
    from teamloc.sim.datasets import measurement_times, mrclam_recording

    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    data = load_dataset(str(path))
    rec = mrclam_recording(data, tick=window, start=start, end=end if end > 0 else None)
    n, k_max = rec.n_robots, rec.n_ticks
    b = rec.bearings
    t_row = measurement_times(rec, "bearings")
    obs, tgt = b["observer"].astype(np.int64), b["target"].astype(np.int64)
    if method == "global":
        heading = np.full(len(b), np.nan)
        for r in range(n):
            sel = obs == r
            heading[sel] = data.truth_at(r, t_row[sel])[:, 2]
        angle = b["azimuth"] + heading  # bearing in the Vicon frame at its own time stamp
    else:
        # Body frame at the window centre: add the heading the observer's odometry turned
        # through from the centre to the time stamp (headings add, so one integration from
        # the recording's origin serves every window).
        turn = np.zeros(len(b))
        for r in range(n):
            sel = obs == r
            t_all = np.concatenate([t_row[sel], rec.times[b["tick"][sel]]])
            theta = data.dead_reckoning(r, t_all, float(rec.times[0]))[:, 2]
            turn[sel] = wrap_angle(theta[: sel.sum()] - theta[sel.sum() :])
        angle = b["azimuth"] + turn
    bounds = np.searchsorted(b["tick"], np.arange(k_max + 1))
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
        lo, hi = bounds[k], bounds[k + 1]
        keep = has[obs[lo:hi]] & has[tgt[lo:hi]] & np.isfinite(angle[lo:hi])
        n_used[k] = keep.sum()
        if not keep.any():
            continue
        i, j, a = _pair_means(obs[lo:hi][keep], tgt[lo:hi][keep], angle[lo:hi][keep], n)
        score = np.where(has[:, None], truth, 0.0)  # rows without truth are never in a component
        t0 = time.perf_counter()
        if method == "global":
            comps = rigid_components(
                n, np.column_stack([i, j]), np.column_stack([np.cos(a), np.sin(a)])
            )
            comps = [c for c in comps if len(c.nodes) >= 3]
        else:
            az = np.full((n, n), np.nan)
            az[i, j] = a
            seen = np.isfinite(az)
            ii, jj, kk = np.nonzero(
                seen[:, :, None] & seen[:, None, :] & np.triu(np.ones((n, n), bool), 1)[None]
            )
            comps = []
            if len(ii):
                rows = np.column_stack([ii, jj, kk, np.mod(az[ii, kk] - az[ii, jj], 2 * np.pi)])
                res = relative_bearing_embedding(n, rows)
                comps = res.components
                out["proportion_triangular"][k] = res.proportion_triangular
        out["runtime_s"][k] = time.perf_counter() - t0
        if not comps:
            continue
        ran[k] = True
        nodes = np.unique(np.concatenate([c.nodes for c in comps]))
        n_emb[k] = len(nodes)
        whole[k] = any(len(c.nodes) == n_truth[k] for c in comps)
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


def _quantile(x: np.ndarray, q: float) -> float:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if len(x) else float("nan")


def _mean(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else float("nan")


def mrclam_bearing_trial(
    seed: int,
    method: str,
    window: float,
    dataset: str = DEFAULT_DATASET,
    start: float = 0.0,
    end: float = 0.0,
) -> Row:
    """One method and window length over ``[start, end)`` of the dataset (deterministic: the
    seed is unused, real data has no randomness)."""
    res = evaluate_windows(dataset, method, window, start, end)
    ran = res.ran
    return {
        "n_windows": len(ran),
        "fraction_run": float(ran.mean()),
        "fraction_whole_team": float(res.whole.mean()),
        "median_error_mm": _quantile(res.error_mm, 50),
        "p90_error_mm": _quantile(res.error_mm, 90),
        "median_error_fixed_rotation_mm": _quantile(res.error_fixed_rotation_mm, 50),
        "p90_error_fixed_rotation_mm": _quantile(res.error_fixed_rotation_mm, 90),
        "median_runtime_ms": 1000 * _quantile(res.runtime_s, 50),
        "p90_runtime_ms": 1000 * _quantile(res.runtime_s, 90),
        "mean_robots_embedded": float(res.n_embedded[ran].mean()) if ran.any() else 0.0,
        "mean_bearings_per_window": float(res.n_bearings.mean()),
        "mean_proportion_triangular": _mean(res.proportion_triangular),
    }


_COLUMNS = [
    ("n_windows", "windows", "{:d}"),
    ("mean_bearings_per_window", "bearings / window", "{:.1f}"),
    ("fraction_run", "could run", "{:.3f}"),
    ("fraction_whole_team", "whole team", "{:.3f}"),
    ("mean_robots_embedded", "robots embedded", "{:.2f}"),
    ("median_error_mm", "median error (mm)", "{:.1f}"),
    ("p90_error_mm", "p90 error (mm)", "{:.1f}"),
    ("median_error_fixed_rotation_mm", "median, rotation fixed (mm)", "{:.1f}"),
    ("p90_error_fixed_rotation_mm", "p90, rotation fixed (mm)", "{:.1f}"),
    ("median_runtime_ms", "median runtime (ms)", "{:.2f}"),
    ("p90_runtime_ms", "p90 runtime (ms)", "{:.2f}"),
    ("mean_proportion_triangular", "proportion triangular", "{:.3f}"),
]


def _fmt(fmt: str, value) -> str:
    if isinstance(value, float) and not np.isfinite(value):
        return "–"
    return fmt.format(value)


def mrclam_bearing_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """A table per method and window (markdown and CSV) and a PNG: how often each estimator
    could run, and the error distributions over the windows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    rows = sorted(rows, key=lambda r: (METHODS.index(r["method"]), r["window"]))
    first = rows[0] if rows else {}
    span = f"[{first.get('start', 0.0)}, {first.get('end', 0.0) or 'end'}) s"
    lines = [
        f"MRCLAM {Path(str(first.get('dataset', DEFAULT_DATASET))).name}, time span {span}, "
        "cut into consecutive windows. global: bearings rotated by the ground-truth heading "
        "at each time stamp (compass upper bound), maximal rigid components of >= 3 robots; "
        "relative: odometry-compensated relative bearings, triangle components. Errors after "
        "a similarity alignment per component, over the windows that ran.",
        "",
        "| method | window (s) | " + " | ".join(c[1] for c in _COLUMNS) + " |",
        "|---" * (2 + len(_COLUMNS)) + "|",
    ]
    for r in rows:
        cells = [_fmt(fmt, r[key]) for key, _, fmt in _COLUMNS]
        lines.append(f"| {r['method']} | {r['window']:g} | " + " | ".join(cells) + " |")
    md = out_dir / "mrclam_bearing.md"
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    csv_path = out_dir / "mrclam_bearing.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["method", "window_s"] + [key for key, _, _ in _COLUMNS])
        for r in rows:
            w.writerow([r["method"], r["window"]] + [r[key] for key, _, _ in _COLUMNS])

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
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
        e = np.sort(res.error_mm[np.isfinite(res.error_mm)])
        if len(e):
            frac = np.arange(1, len(e) + 1) / len(e)
            axes[1].step(e, frac, where="post", label=f"{r['window']:g} s ({len(e)} ran)")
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
    fig.tight_layout()
    png = out_dir / "mrclam_bearing.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return [md, csv_path, png]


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
