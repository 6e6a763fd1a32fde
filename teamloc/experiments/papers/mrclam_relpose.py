"""Robot-to-robot relative pose from ranges and odometry (Shames et al. 2011, Sec. VI and
VIII-B, Problem 2) on real robots: UTIAS MRCLAM dataset 6.

Every unordered pair (A, B) of the five robots, over sliding windows ``[t0, t0 + window)``
(``stride`` seconds apart): the ranges measured between them in the window, in *both*
directions (MRCLAM sightings are one-way, ``A -> B`` and ``B -> A`` at their own camera time
stamps; both are measurements of the same distance), with each robot's dead reckoning at the
exact time stamp of each range, expressed in the robot's own frame at ``t0``. The unknown is
B's pose at ``t0`` in A's frame at ``t0`` (``b_in_A = p + R(phi) b``, counter-clockwise; the
paper's rotation is the transpose), scored against Vicon at ``t0``.

Odometry latency: MRCLAM logs (v, omega) about 0.16-0.22 s before Vicon sees the motion (the
latency ``mrclam_orientation`` measures), so with ``lag = 0.2`` the pose at a range's time
stamp ``t`` is the dead reckoning at ``t - lag`` (origin ``t0 - lag``); ``lag = 0`` uses the
log as stamped. The grid runs both. The windows, their ranges and both robots' dead reckoning
come from the motion-compensated windows of :func:`~teamloc.adapters.windows.windowed_rows`
(explicit windows, each row carried to its window's start).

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

from teamloc.adapters import (
    WindowedRows,
    end_time,
    odometry_poses,
    truth_poses,
    velocity_samples,
    windowed_rows,
)
from teamloc.estimators.relpose import (
    linear_relative_pose,
    relative_pose_from_ranges,
    relpose_crlb,
)
from teamloc.experiments.datasets import DEFAULT_DATASET, load_dataset
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import (
    fmt,
    markdown_table,
    plot_cdf,
    pyplot,
    save_figure,
    write_csv,
    write_markdown,
)
from teamloc.experiments.stats import percentile
from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import MrclamData, measurement_times, mrclam_recording
from teamloc.sim.recording import Recording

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
def _recording(path: str) -> Recording:
    """The whole run on the loader's default tick grid (only its streams and their exact
    time stamps are used: the windows are explicit)."""
    return mrclam_recording(load_dataset(path))


def _ranges(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Robot-to-robot ranges of the whole run: observer, target, range [m], exact time [s]
    (barcodes mapped and spurious ones dropped by the loader)."""
    rec = _recording(path)
    r = rec.ranges
    t = measurement_times(rec, "ranges")
    return r["i"].astype(int), r["j"].astype(int), r["range"].astype(float), t


@functools.lru_cache(maxsize=2)
def range_noise_model(path: str, bin_width: float = 0.5, min_count: int = 30) -> tuple:
    """A range noise model ``sigma(d) = c0 + c1 d`` calibrated against Vicon on the first half
    of the run (range time stamps before their median).

    The robust standard deviation (1.4826 MAD) of ``range - true distance`` in ``bin_width``
    bins of the true distance (bins with at least ``min_count`` ranges), fitted by least
    squares weighted by the bin counts. Dataset 6: 0.018 + 0.033 d, i.e. 5 cm at 1 m, 15 cm at
    4 m.

    Parameters
    ----------
    path : str
        Dataset name or path.
    bin_width : float, default 0.5
        Distance bin [m].
    min_count : int, default 30
        Ranges a bin needs.

    Returns
    -------
    tuple of float
        ``(c0, c1)`` [m, m/m].

    Raises
    ------
    ValueError
        If fewer than two bins have enough ranges with Vicon.

    Examples
    --------
    >>> c0, c1 = range_noise_model(DEFAULT_DATASET)  # doctest: +SKIP
    """
    data = load_dataset(str(path))
    obs, tgt, rng, t = _ranges(str(path))
    true = np.full(len(rng), np.nan)
    for a in np.unique(obs):
        for b in np.unique(tgt):
            sel = (obs == a) & (tgt == b)
            if sel.any():
                pa, pb = truth_poses(data, int(a), t[sel]), truth_poses(data, int(b), t[sel])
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

    Attributes
    ----------
    robot_a, robot_b : int
        Robot indices (A < B; Robot{k+1} is index k).
    t0 : float
        Window start [s, dataset clock]; the frames are the robots' frames at ``t0``.
    times : numpy.ndarray
        (k,) exact time stamps of the ranges [s], both directions, ascending.
    a, b : numpy.ndarray
        (k, 2) dead-reckoned positions of A and B at ``times`` in their frames at ``t0``
        (with the window's odometry lag).
    d : numpy.ndarray
        (k,) the ranges [m].
    truth_p, truth_phi : numpy.ndarray, float
        B's pose at ``t0`` in A's frame from Vicon (NaN without Vicon).
    a_true, b_true : numpy.ndarray
        (k, 2) Vicon positions at ``times`` in the true frames at ``t0`` (for the CRLB; NaN
        where Vicon is missing).
    dr_true, dr_same : numpy.ndarray
        (3,) the dead-reckoning baselines' (p_x, p_y, phi) (module docstring; NaN where the
        prior needs Vicon that is missing).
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
        """Whether Vicon has both robots at ``t0`` (the window's error can be scored).

        Returns
        -------
        bool
            True when the true relative pose is finite.

        Examples
        --------
        >>> pair_windows(DEFAULT_DATASET, 60.0, 0.2)[0][0].scored  # doctest: +SKIP
        True
        """
        return bool(np.all(np.isfinite(self.truth_p)))


def _window_starts(stop_time: float, window: float, stride: float, start: float, end: float):
    stop = stop_time if end <= 0 else min(end, stop_time)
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
    """The windows of every robot pair with enough ranges.

    Parameters
    ----------
    path : str
        Dataset name or path.
    window : float
        Window length [s].
    lag : float
        Delay of the logged velocities [s], at least 0.
    stride : float, default 15.0
        Seconds between window starts: windows start at ``start + k stride`` and end by
        ``end``.
    min_ranges : int, default 10
        Ranges a window needs, at least 3.
    start, end : float, default 0.0
        The span [s, dataset clock] (``end = 0``: the dataset's end).

    Returns
    -------
    windows : list of PairWindow
        Pair-major, then by window start.
    candidates : int
        The (pair, window) combinations examined.

    Raises
    ------
    ValueError
        If ``window`` or ``stride`` is not positive, ``min_ranges < 3`` or ``lag < 0``.

    Examples
    --------
    >>> windows, candidates = pair_windows(DEFAULT_DATASET, 60.0, 0.2, 30.0, end=300.0)
    ... # doctest: +SKIP
    """
    if not (window > 0 and stride > 0 and min_ranges >= 3 and lag >= 0):
        raise ValueError("need window > 0, stride > 0, min_ranges >= 3 and lag >= 0")
    data = load_dataset(str(path))
    starts = _window_starts(end_time(data), window, stride, start, end)
    rows = windowed_rows(
        _recording(str(path)),
        data,
        "bearings",
        motion="odometry",
        lag=lag,
        reference="start",
        starts=starts,
        length=window,
    )
    bounds = rows.bounds()
    n = rows.n_robots
    out, candidates = [], 0
    for ra in range(n):
        for rb in range(ra + 1, n):
            prior = _prior(data, ra, rb)
            for w, t0 in enumerate(starts):
                candidates += 1
                o, g = (
                    rows.observer[bounds[w] : bounds[w + 1]],
                    rows.target[bounds[w] : bounds[w + 1]],
                )
                idx = np.flatnonzero(((o == ra) & (g == rb)) | ((o == rb) & (g == ra))) + bounds[w]
                if len(idx) >= min_ranges:
                    out.append(_pair_window(data, rows, idx, ra, rb, t0, lag, prior))
    return out, candidates


def _prior(data: MrclamData, ra: int, rb: int) -> tuple[float, np.ndarray, np.ndarray]:
    """The pair's prior time (the first instant both robots log odometry) and both true poses
    there."""
    t_prior = max(velocity_samples(data, ra)[0, 0], velocity_samples(data, rb)[0, 0])
    prior_a = truth_poses(data, ra, np.array([t_prior]))[0]
    prior_b = truth_poses(data, rb, np.array([t_prior]))[0]
    return t_prior, prior_a, prior_b


def _position(rows: WindowedRows, idx: np.ndarray, robot: int) -> np.ndarray:
    """(k, 2) ``robot``'s dead-reckoned positions at the rows' instants, in its frame at the
    window start (it is the observer or the target of each row)."""
    mine = (rows.observer[idx] == robot)[:, None]
    return np.where(mine, rows.observer_motion[idx], rows.target_motion[idx])[:, :2]


def _pair_window(data, rows, idx, ra: int, rb: int, t0: float, lag: float, prior) -> PairWindow:
    """One pair's window: the inputs, Vicon truth and both dead-reckoning baselines."""
    times = rows.time[idx]
    t_prior, prior_a, prior_b = prior
    ga = truth_poses(data, ra, np.array([t0]))[0]
    gb = truth_poses(data, rb, np.array([t0]))[0]
    truth_p, truth_phi = _relative(ga, gb)
    # Dead reckoning from t_prior to t0, for the baselines.
    move_a = odometry_poses(data, ra, np.array([t0 - lag]), t_prior - lag)[0]
    move_b = odometry_poses(data, rb, np.array([t0 - lag]), t_prior - lag)[0]
    wa = _compose(prior_a, move_a)
    p_true, phi_true = _relative(wa, _compose(prior_b, move_b))
    p_same, phi_same = _relative(wa, _compose(prior_a, move_b))
    return PairWindow(
        robot_a=ra,
        robot_b=rb,
        t0=float(t0),
        times=times,
        a=_position(rows, idx, ra),
        b=_position(rows, idx, rb),
        d=rows.distance[idx],
        truth_p=truth_p,
        truth_phi=truth_phi,
        a_true=_in_frame(truth_poses(data, ra, times), ga),
        b_true=_in_frame(truth_poses(data, rb, times), gb),
        dr_true=np.array([*p_true, phi_true]),
        dr_same=np.array([*p_same, phi_same]),
    )


@dataclass(frozen=True)
class WindowErrors:
    """Per window (arrays of length K over the windows that could run) and per estimator
    (dicts keyed by :data:`ESTIMATORS`).

    Attributes
    ----------
    windows : list of PairWindow
        The inputs.
    candidates : int
        (pair, window) combinations examined (the denominator of "could run").
    pos : dict
        Position errors ``|p_hat - p|`` [m] (NaN where not scored; inf where the estimate is
        not finite).
    head : dict
        Heading errors ``|wrap(phi_hat - phi)|`` [rad] (pi where not finite).
    ambiguous : dict
        The estimator's ambiguity flag (False for the dead-reckoning baselines).
    runtime_s : dict
        Wall time of each call [s] (0 for the baselines, which are arithmetic).
    crlb_pos, crlb_head : numpy.ndarray
        (K,) sqrt of the CRLB's position trace [m] and heading variance [rad] for the true
        geometry (NaN where Vicon is missing at a range time stamp).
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
    """Every estimator on every window of :func:`pair_windows`.

    Parameters
    ----------
    path, window, lag, stride, min_ranges, start, end
        As :func:`pair_windows`.

    Returns
    -------
    WindowErrors
        Errors, flags, runtimes and bounds (cached per argument set: the trial and the report
        of a run share it).

    Raises
    ------
    ValueError
        On invalid window parameters.

    Examples
    --------
    >>> ev = evaluate(DEFAULT_DATASET, 60.0, 0.2, 30.0, end=300.0)  # doctest: +SKIP
    """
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
    return WindowErrors(
        windows=windows,
        candidates=candidates,
        pos=pos,
        head=head,
        ambiguous=amb,
        runtime_s=rt,
        crlb_pos=crlb_pos,
        crlb_head=crlb_head,
    )


def _q(x: np.ndarray, q: float) -> float:
    """A percentile of the errors (NaN, not scored, left out; infinite ones kept)."""
    return percentile(x, q, keep_inf=True)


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
    """One window length and odometry lag over every pair.

    Parameters
    ----------
    seed : int
        Unused: real data has no randomness (deterministic).
    window : float
        Window length [s].
    lag : float
        Delay of the logged velocities [s].
    dataset : str, default "MRCLAM_Dataset6"
        Dataset name or path.
    stride, min_ranges, start, end
        As :func:`pair_windows`.

    Returns
    -------
    dict
        Candidates, windows run and scored, median ranges per window, the median CRLB, per
        estimator the median and p90 position and heading errors, ambiguity rate and median
        time, and how often ML beats the linear method.

    Raises
    ------
    ValueError
        On invalid window parameters.

    Examples
    --------
    >>> row = mrclam_relpose_trial(0, 60.0, 0.2, stride=30.0, end=300.0)  # doctest: +SKIP
    """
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


def _span(first: Row) -> tuple[float, float]:
    return first.get("start", 0.0), first.get("end", 0.0)


def mrclam_relpose_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Summary table over (window, lag), a per-pair table and CDFs for the chosen setting.

    Parameters
    ----------
    rows : list of dict
        The run's rows (:func:`mrclam_relpose_trial`).
    out_dir : Path
        Where to write.

    Returns
    -------
    list of Path
        ``mrclam_relpose.md``, ``.csv`` and, with rows, ``.png``.

    Examples
    --------
    >>> paths = mrclam_relpose_report(rows, Path("runs/mr"))  # doctest: +SKIP
    """
    out_dir = Path(out_dir)
    rows = sorted(rows, key=lambda r: (r["window"], r["lag"]))
    first = rows[0] if rows else {}
    dataset = str(first.get("dataset", DEFAULT_DATASET))
    kw = {k: first.get(k, v) for k, v in (("stride", STRIDE), ("min_ranges", MIN_RANGES))}
    lines = [_caption(dataset, kw, _span(first)), "", *_summary_table(rows)]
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
            *_span(first),
        )
        lines += ["", *_pair_lines(ev, c)]
        paths.append(_relpose_png(ev, rows, c, out_dir / f"{NAME}.png"))
    md = write_markdown(out_dir / f"{NAME}.md", lines)
    return [md, write_csv(out_dir / f"{NAME}.csv", rows), *paths]


def _caption(dataset: str, kw: dict, span: tuple[float, float]) -> str:
    return (
        f"Relative pose from ranges + odometry on MRCLAM {Path(dataset).name}, every robot "
        f"pair, sliding windows {kw['stride']:g} s apart over [{span[0]:g}, "
        f"{span[1] or 'end'}) s, at least {kw['min_ranges']} ranges (both directions) per "
        "window; errors against Vicon at the window start. ML: sigma = 0.09 m; DR, true "
        "prior: dead reckoning from the true relative pose at the first odometry instant; "
        "DR, B at A's pose: from the wrong prior that B started at A's pose. CRLB: range-only "
        "bound of the true geometry (sigma 0.09 m, exact odometry)."
    )


def _summary_table(rows: list[Row]) -> list[str]:
    header = ["window [s]", "lag [s]", "could run", "scored", "median ranges"]
    header += [f"median / p90 pos [m] {_LABELS[m]}" for m in ESTIMATORS]
    header += ["CRLB pos median [m]"]
    header += [f"median / p90 heading [deg] {_LABELS[m]}" for m in ESTIMATORS]
    header += ["CRLB heading median [deg]", "ambiguous ML / (25) / linear"]
    header += ["median time ML / (25) / linear [ms]", "ML better than linear"]
    table = []
    for r in rows:
        table.append(
            [
                f"{r['window']:g}",
                f"{r['lag']:g}",
                f"{r['windows_run']}/{r['candidates']} = {fmt(r['fraction_run'], '.2f')}",
                str(r["windows_scored"]),
                fmt(r["median_ranges"], ".0f"),
                *(
                    f"{fmt(r[f'median_pos_{m}'], '.2f')} / {fmt(r[f'p90_pos_{m}'], '.2f')}"
                    for m in ESTIMATORS
                ),
                fmt(r["median_crlb_pos_m"], ".2f"),
                *(
                    f"{fmt(r[f'median_head_deg_{m}'], '.1f')} / "
                    f"{fmt(r[f'p90_head_deg_{m}'], '.1f')}"
                    for m in ESTIMATORS
                ),
                fmt(r["median_crlb_head_deg"], ".1f"),
                " / ".join(fmt(r[f"ambiguous_{m}"], ".2f") for m in ("ml", "paper", "linear")),
                " / ".join(fmt(r[f"median_ms_{m}"], ".2f") for m in ("ml", "paper", "linear")),
                fmt(r["ml_beats_linear"], ".2f"),
            ]
        )
    return markdown_table(header, table)


def _pair_lines(ev: WindowErrors, c: Row) -> list[str]:
    """Per robot pair: windows and the median position error of every estimator."""
    pair = np.array([(w.robot_a, w.robot_b) for w in ev.windows]).reshape(-1, 2)
    table = []
    for ra, rb in sorted({tuple(p) for p in pair.tolist()}):
        sel = (pair[:, 0] == ra) & (pair[:, 1] == rb)
        table.append(
            [
                f"Robot{ra + 1}-Robot{rb + 1}",
                str(int(np.sum(sel & np.isfinite(ev.pos["ml"])))),
                *(fmt(_q(ev.pos[m][sel], 50), ".2f") for m in ESTIMATORS),
                fmt(_q(ev.crlb_pos[sel], 50), ".2f"),
            ]
        )
    return [
        f"Per pair, window {c['window']:g} s, lag {c['lag']:g} s: median position error [m].",
        "",
        *markdown_table(["pair", "windows", *(_LABELS[m] for m in ESTIMATORS), "CRLB"], table),
    ]


def _relpose_png(ev: WindowErrors, rows: list[Row], c: Row, path: Path) -> Path:
    fig, axes = pyplot().subplots(1, 3, figsize=(16, 4.5))
    _cdf_panels(axes[0], axes[1], ev)
    axes[0].set_title(f"window {c['window']:g} s, lag {c['lag']:g} s")
    _window_panel(axes[2], rows)
    fig.suptitle("Relative pose from ranges and odometry on MRCLAM (real robots, Vicon truth)")
    return save_figure(fig, path)


def _cdf_panels(ax_pos, ax_head, ev: WindowErrors) -> None:
    """CDFs of the position and heading errors of every estimator and of the CRLB."""
    for m, ls in zip(ESTIMATORS, ("-", "-", "--", ":", "-.", "-."), strict=True):
        for ax, err, scale, cap in (
            (ax_pos, ev.pos[m], 1.0, PLOT_MAX[0]),
            (ax_head, ev.head[m], 180 / np.pi, PLOT_MAX[1]),
        ):
            # The linear method can land astronomically far away: draw those at the edge.
            plot_cdf(ax, np.minimum(err[~np.isnan(err)] * scale, cap), ls, label=_LABELS[m])
    for ax, crlb, scale, cap in (
        (ax_pos, ev.crlb_pos, 1.0, PLOT_MAX[0]),
        (ax_head, ev.crlb_head, 180 / np.pi, PLOT_MAX[1]),
    ):
        plot_cdf(ax, np.minimum(crlb[np.isfinite(crlb)] * scale, cap), "k-", lw=2, label="CRLB")
    ax_pos.set(xscale="log", xlabel="position error [m]", ylabel="fraction of windows")
    ax_head.set(xscale="log", xlabel="heading error [deg]", ylabel="fraction of windows")
    for ax in (ax_pos, ax_head):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)


def _window_panel(ax, rows: list[Row]) -> None:
    """Median position error against the window length, per estimator and lag."""
    for m, mk in zip(("ml", "paper", "linear"), ("o", "s", "^"), strict=True):
        for lag, ls in ((0.0, "--"), (0.2, "-")):
            rs = [r for r in rows if r["lag"] == lag]
            if rs:
                ax.plot(
                    [r["window"] for r in rs],
                    [r[f"median_pos_{m}"] for r in rs],
                    marker=mk,
                    ls=ls,
                    label=f"{_LABELS[m]}, lag {lag:g} s",
                )
    ax.set(yscale="log", xlabel="window [s]", ylabel="median position error [m]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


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
