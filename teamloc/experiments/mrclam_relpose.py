"""Robot-to-robot relative pose from ranges and odometry (Shames et al. 2011, Sec. VI and
VIII-B, Problem 2) on real robots: UTIAS MRCLAM dataset 6.

Every unordered pair (A, B) of the five robots, over sliding windows ``[t0, t0 + window)``
(``stride`` seconds apart): the ranges measured between them in the window, in *both*
directions (MRCLAM sightings are one-way, ``A -> B`` and ``B -> A`` at their own camera time
stamps; both are measurements of the same distance), with each robot's dead reckoning at the
exact time stamp of each range, expressed in the robot's own frame at ``t0``. The unknown is
B's pose at ``t0`` in A's frame at ``t0`` (``b_in_A = p + R(phi) b``, counter-clockwise; the
paper's rotation is the transpose), scored against Vicon at ``t0``.

Odometry latency: MRCLAM logs (v, omega) about 0.16-0.22 s before Vicon sees the motion
(:func:`~teamloc.experiments.mrclam_orientation.odometry_latency`), so with ``lag = 0.2`` the
pose at a range's time stamp ``t`` is the dead reckoning at ``t - lag`` (origin ``t0 - lag``);
``lag = 0`` uses the log as stamped. The grid runs both.

A window can run when it holds at least ``min_ranges`` ranges (default 10: the linear baseline
needs 6, and fewer leave the cost nearly flat in this data); it is scored when Vicon has both
robots at ``t0`` (dataset 6's Robot1 track ends at 771.9 s). Window lengths 30, 60, 90 and
120 s are swept; longer windows hold more motion (the median CRLB falls from 1.3 m at 30 s to
0.22 m at 120 s) and run more often (38 % to 89 % of the pair windows), while the dead
reckoning drifts more within them. The errors still fall at 120 s, the setting of the per-pair
table and the plots (``CHOSEN``).

Estimators (per window):

``ml``
    :func:`~teamloc.estimators.relpose.relative_pose_from_ranges` with the maximum-likelihood
    cost, ``sigma = 0.09`` m (MRCLAM's robot-to-robot range noise; a scalar sigma does not move
    the minimum, it sets the chi-square scale of the ``ambiguous`` test).
``ml_range_model``
    The same with a per-range sigma from the measured range, ``sigma(d) = c0 + c1 d``
    (:func:`range_noise_model`: calibrated against Vicon on the first half of the run, two
    parameters; the second-half windows are out of sample). Beyond the paper, whose noise
    model has one variance.
``paper``
    The same with the paper's cost (25) (squared-range residuals).
``linear``
    :func:`~teamloc.estimators.relpose.linear_relative_pose` (Zhou-Roumeliotis style baseline).
``dr_true``
    Dead reckoning from a prior that was right once: the true relative pose at the pair's
    *prior time* (the first instant both robots log odometry, 12-16 s into the run), carried
    to ``t0`` by both robots' dead reckoning. Its error is pure odometry drift, growing with
    ``t0``.
``dr_same``
    Dead reckoning from a wrong prior: at the prior time B is assumed to start at A's pose
    (the usual "all robots start at the origin" initialisation of an unaligned team), carried
    to ``t0`` likewise.

Alongside, ``crlb`` is the range-only Cramer-Rao bound
(:func:`~teamloc.estimators.relpose.relpose_crlb`, sigma 0.09 m) of each window's *true*
geometry (Vicon trajectories at the range time stamps): how well any unbiased estimator could
do with exact odometry. It shows that this data is weakly conditioned: the robots move 1-2 m
in a minute at about 2.4 m from each other, and MRCLAM's range noise grows with distance
(about 0.05 m at 1 m, 0.15 m at 4 m, with a heavy negative tail beyond 3.5 m), so a median
window's bound on ``|p|`` is several decimetres.

Runtime: the wall time of each estimator call.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teamloc.estimators.relpose import (
    linear_relative_pose,
    relative_pose_from_ranges,
    relpose_crlb,
)
from teamloc.experiments._mrclam import DEFAULT_DATASET, load_dataset
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import write_csv
from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import (
    MrclamData,
    measurement_times,
    mrclam_recording,
)

__all__ = [
    "DEFAULT_DATASET",
    "ESTIMATORS",
    "PairWindow",
    "WindowErrors",
    "evaluate",
    "pair_windows",
]

NAME = "mrclam_relpose"
WINDOWS = [30.0, 60.0, 90.0, 120.0]
LAGS = [0.0, 0.2]
CHOSEN = (120.0, 0.2)  # window [s] and lag [s] of the per-pair table and the CDFs
STRIDE = 15.0  # s between window starts
MIN_RANGES = 10
SIGMA_RANGE = 0.09  # m, MRCLAM robot-to-robot range noise
ESTIMATORS = ("ml", "ml_range_model", "paper", "linear", "dr_true", "dr_same")
PLOT_MAX = (1e3, 180.0)  # plotted error ceilings: position [m], heading [deg]
_LABELS = {
    "ml": "ML (ours)",
    "ml_range_model": "ML, sigma(d) (ours)",
    "paper": "cost (25) (ours)",
    "linear": "linear",
    "dr_true": "DR, true prior",
    "dr_same": "DR, B at A's pose",
}


@functools.lru_cache(maxsize=2)
def _ranges(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Robot-to-robot ranges of the whole run: observer, target, range [m], exact time [s]
    (barcodes mapped and spurious ones dropped by the loader)."""
    rec = mrclam_recording(load_dataset(path))
    r = rec.ranges
    t = measurement_times(rec, "ranges")
    return r["i"].astype(int), r["j"].astype(int), r["range"].astype(float), t


@functools.lru_cache(maxsize=2)
def range_noise_model(path: str, bin_width: float = 0.5, min_count: int = 30) -> tuple:
    """``(c0, c1)`` of the range noise model ``sigma(d) = c0 + c1 d`` [m], calibrated against
    Vicon on the first half of the run (range time stamps before their median): the robust
    standard deviation (1.4826 MAD) of ``range - true distance`` in ``bin_width`` bins of the
    true distance (bins with at least ``min_count`` ranges), fitted by least squares weighted
    by the bin counts. Dataset 6: 0.018 + 0.033 d, i.e. 5 cm at 1 m, 15 cm at 4 m."""
    data = load_dataset(str(path))
    obs, tgt, rng, t = _ranges(str(path))
    true = np.full(len(rng), np.nan)
    for a in np.unique(obs):
        for b in np.unique(tgt):
            sel = (obs == a) & (tgt == b)
            if sel.any():
                pa, pb = data.truth_at(int(a), t[sel]), data.truth_at(int(b), t[sel])
                true[sel] = np.hypot(pa[:, 0] - pb[:, 0], pa[:, 1] - pb[:, 1])
    first = np.isfinite(true) & (t < np.median(t))
    err, dist = (rng - true)[first], true[first]
    centres, spread, counts = [], [], []
    for lo in np.arange(0.0, float(dist.max()), bin_width):
        e = err[(dist >= lo) & (dist < lo + bin_width)]
        if len(e) >= min_count:
            centres.append(lo + bin_width / 2)
            spread.append(1.4826 * float(np.median(np.abs(e - np.median(e)))))
            counts.append(len(e))
    if len(centres) < 2:
        raise ValueError(f"{path}: too few robot-to-robot ranges with Vicon to calibrate")
    w = np.sqrt(np.array(counts, float))
    A = np.column_stack([np.ones(len(centres)), centres]) * w[:, None]
    c0, c1 = np.linalg.lstsq(A, np.array(spread) * w, rcond=None)[0]
    return float(c0), float(c1)


def _compose(pose: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """World pose after ``motion`` (x, y, theta in the frame of ``pose``) from ``pose``."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array(
        [
            pose[0] + c * motion[0] - s * motion[1],
            pose[1] + s * motion[0] + c * motion[1],
            pose[2] + motion[2],
        ]
    )


def _relative(pa: np.ndarray, pb: np.ndarray) -> tuple[np.ndarray, float]:
    """(p, phi) of the frame at world pose ``pb`` in the frame at world pose ``pa``."""
    c, s = math.cos(pa[2]), math.sin(pa[2])
    d = pb[:2] - pa[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]]), float(wrap_angle(pb[2] - pa[2]))


def _in_frame(poses: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """(k, 2) positions of world ``poses`` (k, 3) in the frame at world pose ``origin``."""
    c, s = math.cos(origin[2]), math.sin(origin[2])
    d = poses[:, :2] - origin[:2]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


@dataclass(frozen=True)
class PairWindow:
    """One robot pair's ranges and odometry over one window (estimator inputs and truth).

    Attributes:
        robot_a, robot_b: robot indices (A < B; Robot{k+1} is index k).
        t0: window start [s, dataset clock]; the frames are the robots' frames at ``t0``.
        times: (k,) exact time stamps of the ranges [s], both directions, ascending.
        a, b: (k, 2) dead-reckoned positions of A and B at ``times`` in their frames at ``t0``
            (with the window's odometry lag).
        d: (k,) the ranges [m].
        truth_p, truth_phi: B's pose at ``t0`` in A's frame from Vicon (NaN without Vicon).
        a_true, b_true: (k, 2) Vicon positions at ``times`` in the true frames at ``t0``
            (for the CRLB; NaN where Vicon is missing).
        dr_true, dr_same: (3,) the dead-reckoning baselines' (p_x, p_y, phi) (module
            docstring; NaN where the prior needs Vicon that is missing).
    """

    robot_a: int
    robot_b: int
    t0: float
    times: np.ndarray
    a: np.ndarray
    b: np.ndarray
    d: np.ndarray
    truth_p: np.ndarray
    truth_phi: float
    a_true: np.ndarray
    b_true: np.ndarray
    dr_true: np.ndarray
    dr_same: np.ndarray

    @property
    def scored(self) -> bool:
        return bool(np.all(np.isfinite(self.truth_p)))


def _window_starts(data: MrclamData, window: float, stride: float, start: float, end: float):
    stop = data.end_time if end <= 0 else min(end, data.end_time)
    return start + stride * np.arange(max(0, math.floor((stop - start - window) / stride) + 1))


def pair_windows(
    path: str,
    window: float,
    lag: float,
    stride: float = STRIDE,
    min_ranges: int = MIN_RANGES,
    start: float = 0.0,
    end: float = 0.0,
) -> tuple[list[PairWindow], int]:
    """The windows of every robot pair with at least ``min_ranges`` ranges, and the number of
    (pair, window) candidates examined. Windows start at ``start + k stride`` and end by
    ``end`` (0: the dataset's end)."""
    if not (window > 0 and stride > 0 and min_ranges >= 3 and lag >= 0):
        raise ValueError("need window > 0, stride > 0, min_ranges >= 3 and lag >= 0")
    data = load_dataset(str(path))
    obs, tgt, rng, t = _ranges(str(path))
    starts = _window_starts(data, window, stride, start, end)
    n = data.n_robots
    out, candidates = [], 0
    for ra in range(n):
        for rb in range(ra + 1, n):
            sel = ((obs == ra) & (tgt == rb)) | ((obs == rb) & (tgt == ra))
            order = np.argsort(t[sel], kind="stable")
            tt, dd = t[sel][order], rng[sel][order]
            t_prior = max(data.odometry[ra][0, 0], data.odometry[rb][0, 0])
            prior_a = data.truth_at(ra, np.array([t_prior]))[0]
            prior_b = data.truth_at(rb, np.array([t_prior]))[0]
            for t0 in starts:
                candidates += 1
                lo, hi = np.searchsorted(tt, [t0, t0 + window])
                if hi - lo < min_ranges:
                    continue
                times, d = tt[lo:hi], dd[lo:hi]
                ga = data.truth_at(ra, np.array([t0]))[0]
                gb = data.truth_at(rb, np.array([t0]))[0]
                truth_p, truth_phi = _relative(ga, gb)
                # Dead reckoning from t_prior to t0, for the baselines.
                move_a = data.dead_reckoning(ra, np.array([t0 - lag]), t_prior - lag)[0]
                move_b = data.dead_reckoning(rb, np.array([t0 - lag]), t_prior - lag)[0]
                wa = _compose(prior_a, move_a)
                p_true, phi_true = _relative(wa, _compose(prior_b, move_b))
                p_same, phi_same = _relative(wa, _compose(prior_a, move_b))
                out.append(
                    PairWindow(
                        robot_a=ra,
                        robot_b=rb,
                        t0=float(t0),
                        times=times,
                        a=data.dead_reckoning(ra, times - lag, t0 - lag)[:, :2],
                        b=data.dead_reckoning(rb, times - lag, t0 - lag)[:, :2],
                        d=d,
                        truth_p=truth_p,
                        truth_phi=truth_phi,
                        a_true=_in_frame(data.truth_at(ra, times), ga),
                        b_true=_in_frame(data.truth_at(rb, times), gb),
                        dr_true=np.array([*p_true, phi_true]),
                        dr_same=np.array([*p_same, phi_same]),
                    )
                )
    return out, candidates


@dataclass(frozen=True)
class WindowErrors:
    """Per window (arrays of length K over the windows that could run) and per estimator
    (dicts keyed by :data:`ESTIMATORS`).

    Attributes:
        windows: the :class:`PairWindow` inputs.
        candidates: (pair, window) combinations examined (the denominator of "could run").
        pos: position errors ``|p_hat - p|`` [m] (NaN where not scored; inf where the estimate
            is not finite).
        head: heading errors ``|wrap(phi_hat - phi)|`` [rad] (pi where not finite).
        ambiguous: the estimator's ambiguity flag (False for the dead-reckoning baselines).
        runtime_s: wall time of each call [s] (0 for the baselines, which are arithmetic).
        crlb_pos, crlb_head: (K,) sqrt of the CRLB's position trace [m] and heading variance
            [rad] for the true geometry (NaN where Vicon is missing at a range time stamp).
    """

    windows: list[PairWindow]
    candidates: int
    pos: dict[str, np.ndarray]
    head: dict[str, np.ndarray]
    ambiguous: dict[str, np.ndarray]
    runtime_s: dict[str, np.ndarray]
    crlb_pos: np.ndarray
    crlb_head: np.ndarray


def _solve(w: PairWindow, method: str, noise: tuple) -> tuple[np.ndarray, bool, float]:
    """(p_x, p_y, phi), the ambiguity flag and the wall time of one estimator on a window;
    ``noise`` is the :func:`range_noise_model`."""
    if method in ("dr_true", "dr_same"):
        return getattr(w, method), False, 0.0
    t0 = time.perf_counter()
    if method == "ml":
        r = relative_pose_from_ranges(w.a, w.b, w.d, sigma=SIGMA_RANGE)
    elif method == "ml_range_model":
        # The model of the measured range (the true one is unknown to the estimator).
        sigma = np.maximum(noise[0] + noise[1] * w.d, 0.01)
        r = relative_pose_from_ranges(w.a, w.b, w.d, sigma=sigma)
    elif method == "paper":
        r = relative_pose_from_ranges(w.a, w.b, w.d)
    else:
        with np.errstate(all="ignore"):  # an ill-conditioned linear system may overflow
            r = linear_relative_pose(w.a, w.b, w.d)
    elapsed = time.perf_counter() - t0
    return np.array([*r.p, r.phi]), bool(r.ambiguous), elapsed


@functools.lru_cache(maxsize=8)
def evaluate(
    path: str,
    window: float,
    lag: float,
    stride: float = STRIDE,
    min_ranges: int = MIN_RANGES,
    start: float = 0.0,
    end: float = 0.0,
) -> WindowErrors:
    """Every estimator on every window of :func:`pair_windows` (cached per argument set: the
    trial and the report of a run share it)."""
    windows, candidates = pair_windows(path, window, lag, stride, min_ranges, start, end)
    k = len(windows)
    pos = {m: np.full(k, np.nan) for m in ESTIMATORS}
    head = {m: np.full(k, np.nan) for m in ESTIMATORS}
    amb = {m: np.zeros(k, bool) for m in ESTIMATORS}
    rt = {m: np.zeros(k) for m in ESTIMATORS}
    crlb_pos, crlb_head = np.full(k, np.nan), np.full(k, np.nan)
    noise = range_noise_model(path)
    for i, w in enumerate(windows):
        for m in ESTIMATORS:
            est, amb[m][i], rt[m][i] = _solve(w, m, noise)
            if w.scored:
                e = float(np.hypot(*(est[:2] - w.truth_p)))
                pos[m][i] = e if math.isfinite(e) else math.inf
                h = abs(float(wrap_angle(est[2] - w.truth_phi)))
                head[m][i] = h if math.isfinite(h) else math.pi
        if w.scored and np.all(np.isfinite(w.a_true)) and np.all(np.isfinite(w.b_true)):
            c = relpose_crlb(w.a_true, w.b_true, w.truth_p, w.truth_phi, SIGMA_RANGE)
            crlb_pos[i] = math.sqrt(c[0, 0] + c[1, 1])
            crlb_head[i] = math.sqrt(c[2, 2])
    return WindowErrors(windows, candidates, pos, head, amb, rt, crlb_pos, crlb_head)


def _q(x: np.ndarray, q: float) -> float:
    x = x[~np.isnan(x)]
    return float(np.percentile(x, q)) if len(x) else math.nan


def mrclam_relpose_trial(
    seed: int,
    window: float,
    lag: float,
    dataset: str = DEFAULT_DATASET,
    stride: float = STRIDE,
    min_ranges: int = MIN_RANGES,
    start: float = 0.0,
    end: float = 0.0,
) -> Row:
    """One window length and odometry lag over every pair (deterministic: real data, the
    seed is unused)."""
    ev = evaluate(str(dataset), float(window), float(lag), stride, min_ranges, start, end)
    k = len(ev.windows)
    scored = np.array([w.scored for w in ev.windows], bool)
    row: Row = {
        "candidates": ev.candidates,
        "windows_run": k,
        "fraction_run": k / ev.candidates if ev.candidates else math.nan,
        "windows_scored": int(scored.sum()),
        "median_ranges": float(np.median([len(w.d) for w in ev.windows])) if k else math.nan,
        "median_crlb_pos_m": _q(ev.crlb_pos, 50),
        "median_crlb_head_deg": math.degrees(_q(ev.crlb_head, 50)),
    }
    for m in ESTIMATORS:
        row[f"median_pos_{m}"] = _q(ev.pos[m], 50)
        row[f"p90_pos_{m}"] = _q(ev.pos[m], 90)
        row[f"median_head_deg_{m}"] = math.degrees(_q(ev.head[m], 50))
        row[f"p90_head_deg_{m}"] = math.degrees(_q(ev.head[m], 90))
        row[f"ambiguous_{m}"] = float(ev.ambiguous[m].mean()) if k else math.nan
        row[f"median_ms_{m}"] = 1e3 * _q(ev.runtime_s[m], 50)
    both = scored & np.isfinite(ev.pos["ml"])
    row["ml_beats_linear"] = (
        float(np.mean(ev.pos["ml"][both] < ev.pos["linear"][both])) if both.any() else math.nan
    )
    return row


def _fmt(x, f: str = "{:.2f}") -> str:
    return "–" if isinstance(x, float) and not math.isfinite(x) else f.format(x)


def mrclam_relpose_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Summary table over (window, lag), a per-pair table and CDFs for the chosen setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    rows = sorted(rows, key=lambda r: (r["window"], r["lag"]))
    first = rows[0] if rows else {}
    dataset = str(first.get("dataset", DEFAULT_DATASET))
    kw = {k: first.get(k, v) for k, v in (("stride", STRIDE), ("min_ranges", MIN_RANGES))}
    span = (first.get("start", 0.0), first.get("end", 0.0))
    lines = [
        (
            f"Relative pose from ranges + odometry on MRCLAM {Path(dataset).name}, every robot "
            f"pair, sliding windows {kw['stride']:g} s apart over [{span[0]:g}, "
            f"{span[1] or 'end'}) s, at least {kw['min_ranges']} ranges (both directions) per "
            "window; errors against Vicon at the window start. ML: sigma = 0.09 m; DR, true "
            "prior: dead reckoning from the true relative pose at the first odometry instant; "
            "DR, B at A's pose: from the wrong prior that B started at A's pose. CRLB: range-only "
            "bound of the true geometry (sigma 0.09 m, exact odometry)."
        ),
        "",
        "| window [s] | lag [s] | could run | scored | median ranges | "
        + " | ".join(f"median / p90 pos [m] {_LABELS[m]}" for m in ESTIMATORS)
        + " | CRLB pos median [m] | "
        + " | ".join(f"median / p90 heading [deg] {_LABELS[m]}" for m in ESTIMATORS)
        + " | CRLB heading median [deg] | ambiguous ML / (25) / linear | median time ML / (25)"
        " / linear [ms] | ML better than linear |",
        "|---" * (9 + 2 * len(ESTIMATORS)) + "|",
    ]
    for r in rows:
        cells = [
            f"{r['window']:g}",
            f"{r['lag']:g}",
            f"{r['windows_run']}/{r['candidates']} = {_fmt(r['fraction_run'])}",
            str(r["windows_scored"]),
            _fmt(r["median_ranges"], "{:.0f}"),
            *(f"{_fmt(r[f'median_pos_{m}'])} / {_fmt(r[f'p90_pos_{m}'])}" for m in ESTIMATORS),
            _fmt(r["median_crlb_pos_m"]),
            *(
                f"{_fmt(r[f'median_head_deg_{m}'], '{:.1f}')} / "
                f"{_fmt(r[f'p90_head_deg_{m}'], '{:.1f}')}"
                for m in ESTIMATORS
            ),
            _fmt(r["median_crlb_head_deg"], "{:.1f}"),
            " / ".join(_fmt(r[f"ambiguous_{m}"]) for m in ("ml", "paper", "linear")),
            " / ".join(_fmt(r[f"median_ms_{m}"]) for m in ("ml", "paper", "linear")),
            _fmt(r["ml_beats_linear"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    chosen = [r for r in rows if (r["window"], r["lag"]) == CHOSEN] or rows[-1:]
    paths = []
    if chosen:
        c = chosen[0]
        ev = evaluate(
            dataset,
            float(c["window"]),
            float(c["lag"]),
            kw["stride"],
            kw["min_ranges"],
            *span,
        )
        lines += [
            "",
            f"Per pair, window {c['window']:g} s, lag {c['lag']:g} s: median position error [m].",
            "",
            "| pair | windows | " + " | ".join(_LABELS[m] for m in ESTIMATORS) + " | CRLB |",
            "|---" * (3 + len(ESTIMATORS)) + "|",
        ]
        pair = np.array([(w.robot_a, w.robot_b) for w in ev.windows]).reshape(-1, 2)
        for ra, rb in sorted({tuple(p) for p in pair.tolist()}):
            sel = (pair[:, 0] == ra) & (pair[:, 1] == rb)
            cells = [_fmt(_q(ev.pos[m][sel], 50)) for m in ESTIMATORS]
            lines.append(
                f"| Robot{ra + 1}-Robot{rb + 1} | {int(np.sum(sel & np.isfinite(ev.pos['ml'])))}"
                f" | " + " | ".join(cells) + f" | {_fmt(_q(ev.crlb_pos[sel], 50))} |"
            )
        fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
        for m, ls in zip(ESTIMATORS, ("-", "-", "--", ":", "-.", "-."), strict=True):
            for ax, err, scale in (
                (axes[0], ev.pos[m], 1.0),
                (axes[1], ev.head[m], 180 / np.pi),
            ):
                # The linear method can land astronomically far away: draw those at the edge.
                e = np.sort(np.minimum(err[~np.isnan(err)] * scale, PLOT_MAX[ax is axes[1]]))
                if len(e):
                    ax.step(
                        e,
                        np.arange(1, len(e) + 1) / len(e),
                        ls,
                        where="post",
                        label=_LABELS[m],
                    )
        for ax, crlb, scale in (
            (axes[0], ev.crlb_pos, 1.0),
            (axes[1], ev.crlb_head, 180 / np.pi),
        ):
            e = np.sort(np.minimum(crlb[np.isfinite(crlb)] * scale, PLOT_MAX[ax is axes[1]]))
            if len(e):
                ax.step(
                    e,
                    np.arange(1, len(e) + 1) / len(e),
                    "k-",
                    lw=2,
                    where="post",
                    label="CRLB",
                )
        axes[0].set(xscale="log", xlabel="position error [m]", ylabel="fraction of windows")
        axes[1].set(xscale="log", xlabel="heading error [deg]", ylabel="fraction of windows")
        axes[0].set_title(f"window {c['window']:g} s, lag {c['lag']:g} s")
        for ax in axes[:2]:
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
        for m, mk in zip(("ml", "paper", "linear"), ("o", "s", "^"), strict=True):
            for lag, ls in ((0.0, "--"), (0.2, "-")):
                rs = [r for r in rows if r["lag"] == lag]
                if rs:
                    axes[2].plot(
                        [r["window"] for r in rs],
                        [r[f"median_pos_{m}"] for r in rs],
                        marker=mk,
                        ls=ls,
                        label=f"{_LABELS[m]}, lag {lag:g} s",
                    )
        axes[2].set(yscale="log", xlabel="window [s]", ylabel="median position error [m]")
        axes[2].legend(fontsize=7)
        axes[2].grid(alpha=0.3)
        fig.suptitle("Relative pose from ranges and odometry on MRCLAM (real robots, Vicon truth)")
        fig.tight_layout()
        png = out_dir / f"{NAME}.png"
        fig.savefig(png, dpi=120)
        plt.close(fig)
        paths.append(png)
    md = out_dir / f"{NAME}.md"
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    csv_path = out_dir / f"{NAME}.csv"
    write_csv(csv_path, rows)
    return [md, csv_path, *paths]


register(
    Experiment(
        name=NAME,
        description="Shames Problem 2 on MRCLAM dataset 6: relative pose of every robot pair "
        "from two-way one-way ranges and dead reckoning over sliding windows; ML and cost (25) "
        "global minima vs the linear method and dead reckoning from true and wrong priors",
        grid={"window": WINDOWS, "lag": LAGS},
        trial=mrclam_relpose_trial,
        report=mrclam_relpose_report,
        trials=1,
        fixed={
            "dataset": DEFAULT_DATASET,
            "stride": STRIDE,
            "min_ranges": MIN_RANGES,
            "start": 0.0,
            "end": 0.0,
        },
    )
)
