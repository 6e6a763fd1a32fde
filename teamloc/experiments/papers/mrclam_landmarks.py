"""Landmark-based cooperative localization (Shames et al. 2011) on real robots: UTIAS MRCLAM
dataset 6.

Agents that measure the angle subtended by two landmarks and their mutual distances
(Sec. III-V) need simultaneous sightings; MRCLAM's robots photograph landmarks at their own
camera instants (about 4 frames per second each, a ~60 deg field of view). The run is cut into
consecutive windows of ``window`` seconds; each window's centre ``t_c`` is one *instant*.
Every landmark sighting in the window is carried to the observer's body frame at ``t_c`` with
its own range and the observer's dead reckoning between the two instants (the
motion-compensated windows of :func:`~teamloc.adapters.windows.windowed_rows`, motion
``"odometry"``; the logged velocities delayed by 0.2 s, the latency measured by
``mrclam_orientation``), then each landmark's azimuths are averaged on the circle.
Robot-to-robot ranges in the window (both one-way directions) are averaged per pair, without
compensation (the pair's distance changes by at most ~0.09 m per second of window).

How rare the paper's configuration is: three robots that see the same two landmarks with all
three ranges among them in one window. The team sees landmarks in clusters (the camera's
narrow view), so the count is tiny (``shames3``: none in 1800 half-second or 900
one-second windows, one in 450 two-second windows, where the noisy equations had no real
solution). Where it happens, every solution of
:func:`~teamloc.estimators.landmarks.two_landmark_solutions` is scored by the closest one.
So the module also evaluates what the data do support, with
:func:`~teamloc.estimators.landmarks.localize_formation` (ML cost; subtended-angle sigma
0.015 rad, range sigma 0.09 m):

``resection``
    each robot alone from its own angles (three or more landmarks, Sec. V-A: ``n_agents = 1``;
    of m landmarks the m - 1 neighbouring angles, :func:`landmark_rows`);
``team``
    the robots together: those with two or more angles, then, repeatedly, any robot whose
    angles plus ranges to robots already placed give at least two constraints (one angle and
    one range: the "two agents + ranges" case, two mirror solutions), solved jointly with the
    ranges among them. ``cooperative`` counts robots the team places that could not resect.

Each estimate's predicted standard deviation (:func:`predicted_std`: the ML Jacobian's
Fisher information at the estimate) separates the well-conditioned fixes from the others:
landmarks seen within a few degrees of each other make the circles almost coincide, and
errors of metres follow. ``confident`` keeps estimates with a predicted sigma of at most
0.3 m (no ground truth involved).

Temporal disambiguation: per robot, the candidate positions of each team solution (every
distinct minimum) with a predicted sigma of at most 1 m are followed with
:func:`~teamloc.estimators.landmarks.track_branches`, the misfit being the robot's odometry
chord between consecutive instants where it was placed (heading-free odometry), its sigma per
step 5 cm of odometry and both fixes' predicted sigmas in quadrature (one fixed 0.3 m instead
lost the track 59 times at 1 s windows, 28 times so).
Reported: the tracked branch's error beside the lowest-cost candidate's and the closest
candidate's, how often tracking changed the choice, merges, recoveries and losses.

Errors are against Vicon at ``t_c`` (robot-instants without Vicon are not scored, dataset
6's Robot1 after 771.9 s); runtime is per solver call.
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teamloc.adapters import circular_mean, odometry_poses, pair_ranges, windowed_rows
from teamloc.estimators.landmarks import (
    localize_formation,
    track_branches,
    two_landmark_solutions,
)
from teamloc.experiments.datasets import DEFAULT_DATASET, ODOMETRY_LAG, load_dataset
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
from teamloc.sim.datasets import mrclam_recording
from teamloc.sim.recording import Recording

__all__ = [
    "DEFAULT_DATASET",
    "Instant",
    "LandmarkRun",
    "evaluate",
    "instants",
    "landmark_rows",
    "predicted_std",
]

NAME = "mrclam_landmarks"
WINDOWS = [0.5, 1.0, 2.0]
# Subtended-angle sigma [rad]: two compensated azimuths, each with a robust sigma of 0.0104 rad
# against Vicon in dataset 6 (the raw ones 0.0123).
SIGMA_ANGLE = 0.015
SIGMA_RANGE = 0.09  # m
CONFIDENT = 0.3  # m, predicted sigma of a "confident" fix
# m: the tracker's misfit per step is this odometry-chord error plus both fixes' predicted
# errors, in quadrature
TRACK_ODOMETRY_SIGMA = 0.05
# Fixes fed to the tracker: predicted sigma at most this [m]; the worse ones (metres off) would
# leave every gate and restart the tracker.
TRACK_MAX_STD = 1.0
MERGE_TOL = 0.01  # m, candidates of one robot closer than this are one


@dataclass(frozen=True)
class Instant:
    """The observations of one window, brought to its centre.

    Attributes
    ----------
    t : float
        The centre ``t_c`` [s, dataset clock].
    azimuths : list of dict
        Per robot, {landmark: azimuth [rad] in the body frame at ``t``}.
    edges : numpy.ndarray
        (e, 2) robot pairs ``i < j`` ranged in the window.
    distances : numpy.ndarray
        (e,) their mean range [m].
    """

    t: float
    azimuths: list[dict[int, float]]
    edges: np.ndarray
    distances: np.ndarray


@functools.lru_cache(maxsize=4)
def _recording(path: str, window: float, start: float, end: float) -> Recording:
    """The run on a tick grid of ``window`` seconds (``end = 0``: to the dataset's end)."""
    data = load_dataset(str(path))
    return mrclam_recording(data, tick=window, start=start, end=end if end > 0 else None)


def instants(
    path: str,
    window: float,
    lag: float = ODOMETRY_LAG,
    start: float = 0.0,
    end: float = 0.0,
) -> tuple[list[Instant], np.ndarray]:
    """Every window of a span as an instant: its landmark azimuths carried to the window's
    centre, and its robot pairs' mean ranges.

    Parameters
    ----------
    path : str
        Dataset name or path.
    window : float
        Window length [s].
    lag : float, default 0.2
        Delay of the logged velocities [s].
    start, end : float, default 0.0
        The span [s, dataset clock] (``end = 0``: the dataset's end).

    Returns
    -------
    instants : list of Instant
        (K,) one per window.
    truth : numpy.ndarray
        (K, n, 2) Vicon positions at the centres (NaN where missing).

    Raises
    ------
    ValueError
        If ``window`` is not positive.

    Examples
    --------
    >>> insts, truth = instants(DEFAULT_DATASET, 2.0, end=120.0)  # doctest: +SKIP
    >>> len(insts), truth.shape  # doctest: +SKIP
    (60, (60, 5, 2))
    """
    if not window > 0:
        raise ValueError(f"window must be positive, got {window}")
    rec = _recording(str(path), float(window), float(start), float(end))
    n, K, n_lm = rec.n_robots, rec.n_ticks, rec.n_landmarks
    rows = windowed_rows(
        rec, load_dataset(str(path)), "landmark_bearings", motion="odometry", lag=lag
    )
    key = (rows.window * n + rows.observer) * n_lm + rows.target
    mean, count = circular_mean(key, rows.azimuth, K * n * n_lm)
    azimuths = [[{} for _ in range(n)] for _ in range(K)]
    for kk in np.flatnonzero(count).tolist():
        tick, robot = divmod(kk // n_lm, n)
        azimuths[tick][robot][kk % n_lm] = float(mean[kk])
    ticks, edges, distances = pair_ranges(rec.ranges, n, group=rec.ranges["tick"])
    bounds = np.searchsorted(ticks, np.arange(K + 1))
    out = [
        Instant(
            t=float(rec.times[tick]),
            azimuths=azimuths[tick],
            edges=edges[bounds[tick] : bounds[tick + 1]],
            distances=distances[bounds[tick] : bounds[tick + 1]],
        )
        for tick in range(K)
    ]
    return out, np.ascontiguousarray(rec.truth[:, :, :2])


def landmark_rows(azimuths: dict[int, float], agent: int = 0) -> np.ndarray:
    """The angles one robot measures between neighbouring landmarks.

    Parameters
    ----------
    azimuths : dict
        {landmark: azimuth [rad]} of the m landmarks the robot saw.
    agent : int, default 0
        The robot's index in the rows.

    Returns
    -------
    numpy.ndarray
        (m - 1, 4) rows ``(agent, j, l, theta)``, ``j < l``: the angles between neighbours
        in azimuth order, leaving out the largest gap (independent differences, each below pi
        unless the landmarks surround the robot evenly); angles within 1e-9 rad of 0 or pi are
        dropped.

    Examples
    --------
    >>> landmark_rows({3: 0.5, 7: -0.2, 1: 0.1}, agent=2).round(4).tolist()
    [[2.0, 1.0, 7.0, -0.3], [2.0, 1.0, 3.0, 0.4]]
    """
    if len(azimuths) < 2:
        return np.zeros((0, 4))
    lms = np.array(sorted(azimuths, key=azimuths.get))
    a = np.array([azimuths[int(m)] for m in lms])
    gaps = np.mod(np.diff(a, append=a[0] + 2 * np.pi), 2 * np.pi)
    skip = int(np.argmax(gaps))
    rows = []
    for q in range(len(lms)):
        if q == skip:
            continue
        j, l_ = int(lms[q]), int(lms[(q + 1) % len(lms)])
        theta = float(wrap_angle(azimuths[l_] - azimuths[j]))
        if j > l_:
            j, l_, theta = l_, j, -theta
        if 1e-9 < abs(theta) < math.pi - 1e-9:
            rows.append((agent, j, l_, theta))
    return np.array(rows, dtype=float).reshape(-1, 4)


def predicted_std(positions, landmarks, angles, edges, sigma_angle: float, sigma_range: float):
    """Predicted position standard deviation of each agent under the ML model.

    Parameters
    ----------
    positions : numpy.ndarray
        (n, 2) the estimate.
    landmarks : numpy.ndarray
        (L, 2) landmark positions.
    angles : numpy.ndarray
        (k, 4) the subtended-angle rows ``(agent, j, l, theta)``.
    edges : numpy.ndarray
        (e, 2) ranged agent pairs.
    sigma_angle, sigma_range : float
        Angle [rad] and range [m] noise (independent).

    Returns
    -------
    numpy.ndarray
        (n,) ``sqrt(trace)`` of each agent's block of the inverse Fisher information at
        ``positions`` [m]; ``inf`` where the position is not determined.

    Examples
    --------
    >>> L = np.array([[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0]])
    >>> ang = np.array([[0, 0, 1, np.pi / 2], [0, 1, 2, np.pi / 2]])
    >>> bool(0.005 < predicted_std(np.zeros((1, 2)), L, ang, [], 0.01, 1.0)[0] < 0.05)
    True
    """
    P = np.asarray(positions, dtype=float)
    L = np.asarray(landmarks, dtype=float)
    n = len(P)
    rows = []
    for agent, j, l_, _ in np.asarray(angles).reshape(-1, 4):
        i = int(agent)
        a, b = L[int(j)] - P[i], L[int(l_)] - P[i]
        g = np.array([-a[1], a[0]]) / (a @ a) - np.array([-b[1], b[0]]) / (b @ b)
        row = np.zeros(2 * n)
        row[2 * i : 2 * i + 2] = g / sigma_angle
        rows.append(row)
    for i, j in np.asarray(edges, dtype=int).reshape(-1, 2):
        u = P[i] - P[j]
        u = u / max(float(np.hypot(*u)), 1e-12)
        row = np.zeros(2 * n)
        row[2 * i : 2 * i + 2], row[2 * j : 2 * j + 2] = (
            u / sigma_range,
            -u / sigma_range,
        )
        rows.append(row)
    J = np.array(rows).reshape(-1, 2 * n)
    F = J.T @ J
    sv = np.linalg.svd(F, compute_uv=False) if len(F) else np.zeros(0)
    if len(sv) == 0 or sv[-1] <= 1e-12 * max(sv[0], 1e-300):
        return np.full(n, math.inf)
    C = np.linalg.inv(F)
    return np.sqrt(np.maximum(C[0::2, 0::2].diagonal() + C[1::2, 1::2].diagonal(), 0.0))


def _place(inst: Instant, rows: list[np.ndarray]) -> list[int]:
    """Robots the team can place: two or more angles, then any robot whose angles plus ranges
    to placed robots number at least two (repeated until nothing changes)."""
    placed = [r for r in range(len(rows)) if len(rows[r]) >= 2]
    changed = True
    while changed:
        changed = False
        for r in range(len(rows)):
            if r in placed:
                continue
            ranged = sum(
                1 for i, j in inst.edges if (i == r and j in placed) or (j == r and i in placed)
            )
            if len(rows[r]) + ranged >= 2:
                placed.append(r)
                changed = True
    return sorted(placed)


@dataclass(frozen=True)
class LandmarkRun:
    """Results over the K instants of a run (n robots).

    Attributes
    ----------
    times : numpy.ndarray
        (K,) instant times [s].
    truth : numpy.ndarray
        (K, n, 2) Vicon positions (NaN where missing).
    angles : numpy.ndarray
        (K, n) angles (subtended) each robot measured.
    resect, resect_std : numpy.ndarray
        (K, n, 2) / (K, n) single-robot fixes and their predicted sigma (NaN where a robot saw
        fewer than three landmarks or the solve failed).
    team, team_std : numpy.ndarray
        The same for the joint solve.
    cooperative : numpy.ndarray
        (K, n) placed by the team but not resectable.
    candidates : dict
        {(k, robot): (c, 2)} the distinct positions of ``robot`` over the team solution's
        minima, best first (the tracker's input).
    shames3 : numpy.ndarray
        (s, 3) rows ``(k, n_solutions, closest error [m])`` of the instants with three robots
        seeing a common landmark pair with all three ranges.
    resect_ms, team_ms : numpy.ndarray
        Solver wall times [ms].
    """

    times: np.ndarray
    truth: np.ndarray
    angles: np.ndarray
    resect: np.ndarray
    resect_std: np.ndarray
    team: np.ndarray
    team_std: np.ndarray
    cooperative: np.ndarray
    candidates: dict
    shames3: np.ndarray
    resect_ms: np.ndarray
    team_ms: np.ndarray


def _solve(L, rows: np.ndarray, edges: np.ndarray, dist: np.ndarray, n: int):
    t0 = time.perf_counter()
    res = localize_formation(
        L,
        rows,
        edges.reshape(-1, 2),
        dist,
        n_agents=n,
        cost="ml",
        sigma_angle=SIGMA_ANGLE,
        sigma_distance=SIGMA_RANGE,
    )
    return res, 1e3 * (time.perf_counter() - t0)


def _shames3(inst: Instant, L: np.ndarray, truth: np.ndarray):
    """(n_solutions, closest error) of the first triple of mutually ranged robots that see a
    common landmark pair, or None."""
    dist = {(int(i), int(j)): d for (i, j), d in zip(inst.edges, inst.distances, strict=True)}
    n = len(inst.azimuths)
    for tri in itertools.combinations(range(n), 3):
        pairs = [(tri[0], tri[1]), (tri[0], tri[2]), (tri[1], tri[2])]
        if not all(p in dist for p in pairs):
            continue
        common = sorted(set.intersection(*(set(inst.azimuths[a]) for a in tri)))
        for j, l_ in itertools.combinations(common, 2):
            d = wrap_angle(np.array([inst.azimuths[a][l_] - inst.azimuths[a][j] for a in tri]))
            r = two_landmark_solutions(np.abs(d), [dist[p] for p in pairs], L[[j, l_]], np.sign(d))
            T = truth[list(tri)]
            err = (
                min(float(np.mean(np.linalg.norm(S - T, axis=1))) for S in r.solutions)
                if len(r.solutions) and np.all(np.isfinite(T))
                else math.nan
            )
            return len(r.solutions), err
    return None


def _resect(L: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray | None, float, float]:
    """One robot alone from its own angles: its fix (None if the solve failed), the fix's
    predicted sigma and the solve time [ms]."""
    own = rows.copy()
    own[:, 0] = 0
    res, ms = _solve(L, own, np.zeros((0, 2)), np.zeros(0), 1)
    if res.status != "ok":
        return None, math.nan, ms
    return res.positions[0], predicted_std(res.positions, L, own, [], SIGMA_ANGLE, 1.0)[0], ms


def _team(L: np.ndarray, inst: Instant, rows: list[np.ndarray]):
    """The joint solve of the robots the team can place (:func:`_place`), or None when
    nothing couples them: ``(placed, result, A, E, time [ms])``."""
    placed = _place(inst, rows)
    index = {r: i for i, r in enumerate(placed)}
    use = [e for e, (i, j) in enumerate(inst.edges) if i in index and j in index]
    if not (len(placed) >= 2 and use):
        return None
    A = np.concatenate([rows[r] for r in placed]).reshape(-1, 4)
    A[:, 0] = [index[int(a)] for a in A[:, 0]]
    E = np.array([[index[int(i)], index[int(j)]] for i, j in inst.edges[use]])
    res, ms = _solve(L, A, E, inst.distances[use], len(placed))
    return placed, res, A, E, ms


def _distinct(c: np.ndarray) -> np.ndarray:
    """The candidates of one robot, best first, without those within ``MERGE_TOL`` of a
    better one."""
    keep = [0]
    for q in range(1, len(c)):
        if np.min(np.linalg.norm(c[keep] - c[q], axis=1)) > MERGE_TOL:
            keep.append(q)
    return c[keep]


@functools.lru_cache(maxsize=4)
def evaluate(
    path: str,
    window: float,
    lag: float = ODOMETRY_LAG,
    start: float = 0.0,
    end: float = 0.0,
) -> LandmarkRun:
    """Resection, the team solve and the Shames triples at every instant.

    Parameters
    ----------
    path : str
        Dataset name or path.
    window, lag, start, end
        As :func:`instants`.

    Returns
    -------
    LandmarkRun
        The run's results (cached per arguments: the trial and the report share them).

    Raises
    ------
    ValueError
        If ``window`` is not positive.

    Examples
    --------
    >>> run = evaluate(DEFAULT_DATASET, 2.0, end=120.0)  # doctest: +SKIP
    """
    L = np.ascontiguousarray(
        _recording(str(path), float(window), float(start), float(end)).landmarks[:, :2]
    )
    insts, truth = instants(path, window, lag, start, end)
    K, n = truth.shape[:2]
    resect, team = np.full((K, n, 2), np.nan), np.full((K, n, 2), np.nan)
    resect_std, team_std = np.full((K, n), np.nan), np.full((K, n), np.nan)
    angles, coop = np.zeros((K, n), int), np.zeros((K, n), bool)
    cands, shames, rt_res, rt_team = {}, [], [], []
    for k, inst in enumerate(insts):
        rows = [landmark_rows(inst.azimuths[r], r) for r in range(n)]
        angles[k] = [len(x) for x in rows]
        for r in range(n):
            if len(rows[r]) >= 2:
                fix, std, ms = _resect(L, rows[r])
                rt_res.append(ms)
                if fix is not None:
                    resect[k, r], resect_std[k, r] = fix, std
        joint = _team(L, inst, rows)
        if joint is not None:
            placed, res, A, E, ms = joint
            rt_team.append(ms)
            if res.status == "ok":
                sub = np.array(placed)
                team[k, sub] = res.positions
                team_std[k, sub] = predicted_std(res.positions, L, A, E, SIGMA_ANGLE, SIGMA_RANGE)
                coop[k, sub] = angles[k, sub] < 2
                for i, r in enumerate(placed):
                    cands[(k, r)] = _distinct(res.solutions[:, i])
        else:  # nothing couples the robots
            team[k], team_std[k] = resect[k], resect_std[k]
            for r in np.flatnonzero(np.isfinite(resect[k, :, 0])):
                cands[(k, int(r))] = resect[k, r][None]
        s3 = _shames3(inst, L, truth[k])
        if s3 is not None:
            shames.append((k, *s3))
    return LandmarkRun(
        times=np.array([i.t for i in insts]),
        truth=truth,
        angles=angles,
        resect=resect,
        resect_std=resect_std,
        team=team,
        team_std=team_std,
        cooperative=coop,
        candidates=cands,
        shames3=np.array(shames, dtype=float).reshape(-1, 3),
        resect_ms=np.array(rt_res),
        team_ms=np.array(rt_team),
    )


@dataclass(frozen=True)
class Tracked:
    """Per-robot tracking of the team's candidates.

    Attributes
    ----------
    tracked, lowest, closest : numpy.ndarray
        (K, n, 2) the tracked branch's position, the lowest-cost candidate and the candidate
        closest to the truth (NaN where not tracked).
    changed : numpy.ndarray
        (K, n) where the tracked branch is not the lowest-cost candidate.
    merges, recovered, lost : int
        The tracker's merges, recoveries and losses, summed over the robots.
    """

    tracked: np.ndarray
    lowest: np.ndarray
    closest: np.ndarray
    changed: np.ndarray
    merges: int
    recovered: int
    lost: int


def track(path: str, window: float, run: LandmarkRun, lag: float = ODOMETRY_LAG) -> Tracked:
    """Follow each robot's candidate positions over time.

    :func:`~teamloc.estimators.landmarks.track_branches` per robot over the instants where
    the team placed it with a predicted sigma of at most :data:`TRACK_MAX_STD`, with the
    odometry chord between them as the step length.

    Parameters
    ----------
    path : str
        Dataset name or path (for the dead reckoning).
    window : float
        Window length [s] of ``run``.
    run : LandmarkRun
        The run's results (:func:`evaluate`).
    lag : float, default 0.2
        Delay of the logged velocities [s].

    Returns
    -------
    Tracked
        The tracked, lowest-cost and closest positions and the tracker's events.

    Examples
    --------
    >>> tr = track(DEFAULT_DATASET, 2.0, evaluate(DEFAULT_DATASET, 2.0, end=120.0))
    ... # doctest: +SKIP
    """
    data = load_dataset(str(path))
    K, n = run.truth.shape[:2]
    tracked, lowest, closest = (np.full((K, n, 2), np.nan) for _ in range(3))
    changed = np.zeros((K, n), bool)
    merges = recovered = lost = 0
    for r in range(n):
        ks = sorted(
            k for (k, rr) in run.candidates if rr == r and run.team_std[k, r] <= TRACK_MAX_STD
        )
        if not ks:
            continue
        sets = [run.candidates[(k, r)][:, None, :] for k in ks]
        xy = odometry_poses(data, r, run.times[ks] - lag, 0.0)[:, :2]
        steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)[:, None]
        std = run.team_std[ks, r]
        sigma = np.sqrt(TRACK_ODOMETRY_SIGMA**2 + std[:-1] ** 2 + std[1:] ** 2)[:, None]
        tr = track_branches(sets, sigma=sigma, step_lengths=steps)
        merges += len(tr.merges)
        recovered += len(tr.recovered)
        lost += len(tr.lost)
        for q, k in enumerate(ks):
            c = run.candidates[(k, r)]
            b = int(tr.branch_index[q])  # every instant has candidates: always a branch
            tracked[k, r] = c[b]
            lowest[k, r] = c[0]
            changed[k, r] = b > 0
            if np.all(np.isfinite(run.truth[k, r])):
                closest[k, r] = c[int(np.argmin(np.linalg.norm(c - run.truth[k, r], axis=1)))]
    return Tracked(
        tracked=tracked,
        lowest=lowest,
        closest=closest,
        changed=changed,
        merges=merges,
        recovered=recovered,
        lost=lost,
    )


def _err(est: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(K, n) position errors [m], NaN where either is missing."""
    return np.linalg.norm(est - truth, axis=-1)


def mrclam_landmarks_trial(
    seed: int,
    window: float,
    dataset: str = DEFAULT_DATASET,
    lag: float = ODOMETRY_LAG,
    start: float = 0.0,
    end: float = 0.0,
) -> Row:
    """One window length over ``[start, end)``.

    Parameters
    ----------
    seed : int
        Unused: real data has no randomness (deterministic).
    window : float
        Window length [s].
    dataset : str, default "MRCLAM_Dataset6"
        Dataset name or path.
    lag : float, default 0.2
        Delay of the logged velocities [s].
    start, end : float, default 0.0
        The span [s, dataset clock] (``end = 0``: the dataset's end).

    Returns
    -------
    dict
        Instants; the Shames triples' count, fraction, solutions and closest error; per mode
        (resection, team) where it could run, coverage and errors (all and confident fixes),
        solve time; the cooperative fixes; the tracking's coverage, errors (tracked, lowest-cost,
        closest) and events.

    Examples
    --------
    >>> row = mrclam_landmarks_trial(0, 2.0, end=120.0)  # doctest: +SKIP
    """
    run = evaluate(str(dataset), float(window), lag, start, end)
    tr = track(str(dataset), float(window), run, lag)
    K = run.truth.shape[0]
    scored = np.all(np.isfinite(run.truth), axis=-1)
    row: Row = {
        "instants": K,
        "fraction_with_angle": float(np.mean((run.angles >= 1).any(axis=1))),
        "shames3_instants": len(run.shames3),
        "shames3_fraction": len(run.shames3) / K if K else math.nan,
        "shames3_median_err": percentile(run.shames3[:, 2], 50),
        "shames3_mean_solutions": float(run.shames3[:, 1].mean()) if len(run.shames3) else math.nan,
    }
    for mode, est, std in (
        ("resection", run.resect, run.resect_std),
        ("team", run.team, run.team_std),
    ):
        row |= _mode_stats(mode, est, std, scored, run)
    e_coop = np.where(scored & run.cooperative, _err(run.team, run.truth), np.nan)
    row["cooperative_coverage"] = float((run.cooperative & scored).sum() / max(scored.sum(), 1))
    row["cooperative_median_err"] = percentile(e_coop, 50)
    row["cooperative_p90_err"] = percentile(e_coop, 90)
    return row | _tracking_stats(run, tr, scored)


def _mode_stats(mode: str, est, std, scored, run: LandmarkRun) -> Row:
    """Where a mode could run, its coverage and errors (all and confident fixes), solve time."""
    have = np.isfinite(est[..., 0])
    e = np.where(scored, _err(est, run.truth), np.nan)
    conf = have & (std <= CONFIDENT)
    ms = run.resect_ms if mode == "resection" else run.team_ms
    return {
        f"{mode}_fraction_instants": float(have.any(axis=1).mean()),
        f"{mode}_coverage": float((have & scored).sum() / max(scored.sum(), 1)),
        f"{mode}_median_err": percentile(e[have], 50),
        f"{mode}_p90_err": percentile(e[have], 90),
        f"{mode}_confident_coverage": float((conf & scored).sum() / max(scored.sum(), 1)),
        f"{mode}_confident_median_err": percentile(e[conf], 50),
        f"{mode}_confident_p90_err": percentile(e[conf], 90),
        f"{mode}_median_ms": percentile(ms, 50),
    }


def _tracking_stats(run: LandmarkRun, tr: Tracked, scored: np.ndarray) -> Row:
    fed = np.isfinite(tr.tracked[..., 0])
    row: Row = {"tracked_coverage": float((fed & scored).sum() / max(scored.sum(), 1))}
    for label, est in (("tracked", tr.tracked), ("lowest", tr.lowest), ("closest", tr.closest)):
        e = _err(est, run.truth)
        row[f"{label}_median_err"] = percentile(e, 50)
        row[f"{label}_p90_err"] = percentile(e, 90)
    multi = np.array(
        [len(run.candidates[(k, r)]) > 1 for k, r in zip(*np.nonzero(fed), strict=True)]
    )
    row["fraction_multiple_candidates"] = float(multi.mean()) if len(multi) else math.nan
    row["tracking_changed"] = int(tr.changed.sum())
    row["tracking_merges"] = tr.merges
    row["tracking_recovered"] = tr.recovered
    row["tracking_lost"] = tr.lost
    return row


def _modes_table(rows: list[Row]) -> list[str]:
    header = [
        "window [s]",
        "instants",
        "with an angle",
        "shames3 instants (fraction)",
        "shames3 solutions / closest error",
        "mode",
        "could run (instants)",
        "coverage",
        "median / p90 error",
        "confident coverage",
        "confident median / p90",
        "median time [ms]",
    ]
    table = []
    for r in rows:
        for mode in ("resection", "team"):
            table.append(
                [
                    f"{r['window']:g}",
                    str(r["instants"]),
                    f"{r['fraction_with_angle']:.3f}",
                    f"{r['shames3_instants']} ({r['shames3_fraction']:.4f})",
                    f"{fmt(r['shames3_mean_solutions'], '.1f')} / "
                    f"{fmt(r['shames3_median_err'], '.3f')}",
                    mode,
                    f"{r[f'{mode}_fraction_instants']:.3f}",
                    f"{r[f'{mode}_coverage']:.3f}",
                    f"{fmt(r[f'{mode}_median_err'], '.3f')} / {fmt(r[f'{mode}_p90_err'], '.3f')}",
                    f"{r[f'{mode}_confident_coverage']:.3f}",
                    f"{fmt(r[f'{mode}_confident_median_err'], '.3f')} / "
                    f"{fmt(r[f'{mode}_confident_p90_err'], '.3f')}",
                    fmt(r[f"{mode}_median_ms"], ".1f"),
                ]
            )
    return markdown_table(header, table)


def _tracking_table(rows: list[Row]) -> list[str]:
    header = [
        "window [s]",
        "cooperative coverage",
        "cooperative median / p90",
        "tracked coverage",
        "fixes with several candidates",
        "tracked median / p90",
        "lowest-cost median / p90",
        "closest median / p90",
        "tracking changed the choice",
        "merges",
        "recoveries",
        "losses",
    ]

    def pair(r: Row, label: str) -> str:
        return f"{fmt(r[f'{label}_median_err'], '.3f')} / {fmt(r[f'{label}_p90_err'], '.3f')}"

    table = [
        [
            f"{r['window']:g}",
            f"{r['cooperative_coverage']:.3f}",
            pair(r, "cooperative"),
            f"{r['tracked_coverage']:.3f}",
            fmt(r["fraction_multiple_candidates"], ".3f"),
            pair(r, "tracked"),
            pair(r, "lowest"),
            pair(r, "closest"),
            str(r["tracking_changed"]),
            str(r["tracking_merges"]),
            str(r["tracking_recovered"]),
            str(r["tracking_lost"]),
        ]
        for r in rows
    ]
    return markdown_table(header, table)


def mrclam_landmarks_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Availability and error tables per window length; CDFs of the errors for 1 s windows
    (or the first window run).

    Parameters
    ----------
    rows : list of dict
        The run's rows (:func:`mrclam_landmarks_trial`).
    out_dir : Path
        Where to write.

    Returns
    -------
    list of Path
        ``mrclam_landmarks.md``, ``.csv`` and, with rows, ``.png``.

    Examples
    --------
    >>> paths = mrclam_landmarks_report(rows, Path("runs/ml"))  # doctest: +SKIP
    """
    out_dir = Path(out_dir)
    rows = sorted(rows, key=lambda r: r["window"])
    first = rows[0] if rows else {}
    dataset = str(first.get("dataset", DEFAULT_DATASET))
    lines = [
        (
            f"Landmark-based localization on MRCLAM {Path(dataset).name}: consecutive windows, "
            "landmark bearings carried to the window centre by dead reckoning (lag 0.2 s), "
            "ranges averaged per pair. shames3: instants with three robots seeing a common "
            "landmark pair and all three ranges (two_landmark_solutions, closest solution). "
            "resection: each robot from its own >= 3 landmarks; team: joint ML solve with the "
            "ranges (robots with one angle and a range to a placed robot join: cooperative). "
            f"coverage: fraction of robot-instants with Vicon that got a fix; confident: "
            f"predicted sigma <= {CONFIDENT} m. Errors [m] against Vicon."
        ),
        "",
        *_modes_table(rows),
        "",
        (
            "Cooperation and temporal disambiguation: team fixes with a predicted sigma <= "
            f"{TRACK_MAX_STD} m tracked per robot (track_branches, odometry step lengths, "
            f"per-step sigma: {TRACK_ODOMETRY_SIGMA} m of odometry and both fixes' predicted "
            "sigmas in quadrature); errors of the tracked branch, of the lowest-cost candidate "
            "(no tracking) and of the candidate closest to the truth (oracle), over those fixes."
        ),
        "",
        *_tracking_table(rows),
    ]
    paths = [
        write_markdown(out_dir / f"{NAME}.md", lines),
        write_csv(out_dir / f"{NAME}.csv", rows),
    ]
    if rows:
        pick = next((r for r in rows if r["window"] == 1.0), rows[0])
        paths.append(_errors_png(dataset, pick, out_dir / f"{NAME}.png"))
    return paths


def _errors_png(dataset: str, pick: Row, path: Path) -> Path:
    """CDFs of the fixes' errors and predicted against actual error, for one window length."""
    run = evaluate(
        dataset,
        float(pick["window"]),
        pick.get("lag", ODOMETRY_LAG),
        pick.get("start", 0.0),
        pick.get("end", 0.0),
    )
    fig, axes = pyplot().subplots(1, 2, figsize=(12, 4.5))
    scored = np.all(np.isfinite(run.truth), axis=-1)
    for mode, est, std in (
        ("resection", run.resect, run.resect_std),
        ("team", run.team, run.team_std),
    ):
        e = _err(est, run.truth)[scored & np.isfinite(est[..., 0])]
        plot_cdf(axes[0], e, label=mode)
        s = std[scored & np.isfinite(est[..., 0])]
        axes[1].loglog(s, e, ".", ms=3, alpha=0.5, label=mode)
    axes[0].set(xscale="log", xlabel="position error [m]", ylabel="fraction of fixes")
    axes[0].set_title(f"window {pick['window']:g} s")
    axes[1].axvline(CONFIDENT, color="k", lw=0.8)
    axes[1].set(xlabel="predicted sigma [m]", ylabel="error [m]")
    axes[1].set_title("predicted vs actual error")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Landmark-based localization on MRCLAM (real robots, Vicon truth)")
    return save_figure(fig, path)


register(
    Experiment(
        name=NAME,
        description="Shames landmark-based localization on MRCLAM dataset 6: how rare three "
        "robots on a common landmark pair with ranges are, single-robot resection and the "
        "cooperative ML solve with ranges, motion-compensated windows, tracked per robot",
        grid={"window": WINDOWS},
        trial=mrclam_landmarks_trial,
        report=mrclam_landmarks_report,
        trials=1,
        fixed={
            "dataset": DEFAULT_DATASET,
            "lag": ODOMETRY_LAG,
            "start": 0.0,
            "end": 0.0,
        },
    )
)
