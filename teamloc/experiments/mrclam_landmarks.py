"""Landmark-based cooperative localization (Shames et al. 2011) on real robots: UTIAS MRCLAM
dataset 6.

Agents that measure the angle subtended by two landmarks and their mutual distances
(Sec. III-V) need simultaneous sightings; MRCLAM's robots photograph landmarks at their own
camera instants (about 4 frames per second each, a ~60 deg field of view). The run is cut into
consecutive windows of ``window`` seconds; each window's centre ``t_c`` is one *instant*.
Every landmark sighting in the window is carried to the observer's body frame at ``t_c`` with
its own range and the observer's dead reckoning between the two instants
(:func:`~teamloc.experiments.mrclam_orientation.compensate`; the logged velocities delayed by
0.2 s, see ``mrclam_orientation``), then each landmark's azimuths are averaged on the circle.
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

from teamloc.estimators.landmarks import (
    localize_formation,
    track_branches,
    two_landmark_solutions,
)
from teamloc.experiments._mrclam import DEFAULT_DATASET, load_dataset
from teamloc.experiments.mrclam_orientation import (
    ODOMETRY_LAG,
    compensate,
    relative_motion,
)
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import write_csv
from teamloc.geometry import wrap_angle
from teamloc.sim.datasets import (
    measurement_times,
    mrclam_recording,
)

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

    Attributes:
        t: the centre ``t_c`` [s, dataset clock].
        azimuths: per robot, {landmark: azimuth [rad] in the body frame at ``t``}.
        edges: (e, 2) robot pairs ``i < j`` ranged in the window; distances (e,) their mean [m].
    """

    t: float
    azimuths: list[dict[int, float]]
    edges: np.ndarray
    distances: np.ndarray


def instants(
    path: str,
    window: float,
    lag: float = ODOMETRY_LAG,
    start: float = 0.0,
    end: float = 0.0,
):
    """Every window of ``[start, end)`` (``end = 0``: the dataset's end) as an
    :class:`Instant`, and the Vicon positions (K, n, 2) at the centres (NaN where missing)."""
    if not window > 0:
        raise ValueError(f"window must be positive, got {window}")
    data = load_dataset(str(path))
    rec = mrclam_recording(data, tick=window, start=start, end=end if end > 0 else None)
    n, K = rec.n_robots, rec.n_ticks
    lb, lr = rec.landmark_bearings, rec.landmark_ranges
    t_meas = measurement_times(rec, "landmark_bearings")
    k = lb["tick"].astype(int)
    obs = lb["observer"].astype(int)
    t_c = rec.times[k]
    az = np.empty(len(lb))
    for r in range(n):
        sel = obs == r
        m = int(sel.sum())
        if m == 0:
            continue
        pose = data.dead_reckoning(r, np.concatenate([t_meas[sel], t_c[sel]]) - lag, 0.0)
        az[sel] = compensate(
            lb["azimuth"][sel], lr["range"][sel], relative_motion(pose[:m], pose[m:])
        )
    key = (k * n + obs) * rec.n_landmarks + lb["landmark"].astype(int)
    keys, inv = np.unique(key, return_inverse=True)
    mean = np.arctan2(np.bincount(inv, np.sin(az)), np.bincount(inv, np.cos(az)))
    azimuths = [[{} for _ in range(n)] for _ in range(K)]
    for kk, a in zip(keys.tolist(), mean.tolist(), strict=True):
        lm = kk % rec.n_landmarks
        tick, robot = divmod(kk // rec.n_landmarks, n)
        azimuths[tick][robot][lm] = a
    rr = rec.ranges
    lo = np.minimum(rr["i"], rr["j"]).astype(int)
    hi = np.maximum(rr["i"], rr["j"]).astype(int)
    pkey = (rr["tick"].astype(int) * n + lo) * n + hi
    pkeys, pinv = np.unique(pkey, return_inverse=True)
    pmean = np.bincount(pinv, rr["range"]) / np.bincount(pinv)
    edges = [[] for _ in range(K)]
    for pk, d in zip(pkeys.tolist(), pmean.tolist(), strict=True):
        tick, rest = divmod(pk, n * n)
        edges[tick].append((rest // n, rest % n, d))
    out = []
    for tick in range(K):
        e = np.array(edges[tick], dtype=float).reshape(-1, 3)
        out.append(Instant(float(rec.times[tick]), azimuths[tick], e[:, :2].astype(int), e[:, 2]))
    truth = np.stack([data.truth_at(r, rec.times)[:, :2] for r in range(n)], axis=1)
    return out, truth


def landmark_rows(azimuths: dict[int, float], agent: int = 0) -> np.ndarray:
    """(m - 1, 4) rows ``(agent, j, l, theta)`` for the m landmarks of one robot: the angles
    between neighbours in azimuth order, leaving out the largest gap (independent differences,
    each below pi unless the landmarks surround the robot evenly)."""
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
    """(n,) predicted position standard deviation [m] of each agent: ``sqrt(trace)`` of its
    block of the inverse Fisher information of the ML model (independent angle and range
    noise) at ``positions`` (n, 2); ``inf`` where it is not determined."""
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

    Attributes:
        times: (K,) instant times [s]. truth: (K, n, 2) Vicon positions (NaN where missing).
        angles: (K, n) angles (subtended) each robot measured.
        resect, resect_std: (K, n, 2) / (K, n) single-robot fixes and their predicted sigma
            (NaN where a robot saw fewer than three landmarks or the solve failed).
        team, team_std: the same for the joint solve; cooperative (K, n) placed by the team
            but not resectable.
        candidates: {(k, robot): (c, 2)} the distinct positions of ``robot`` over the team
            solution's minima, best first (the tracker's input).
        shames3: (s, 3) rows ``(k, n_solutions, closest error [m])`` of the instants with three
            robots seeing a common landmark pair with all three ranges.
        resect_ms, team_ms: solver wall times [ms].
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


@functools.lru_cache(maxsize=4)
def evaluate(
    path: str,
    window: float,
    lag: float = ODOMETRY_LAG,
    start: float = 0.0,
    end: float = 0.0,
) -> LandmarkRun:
    """Resection, team solve and the Shames triples at every instant (cached per arguments)."""
    data = load_dataset(str(path))
    L = data.landmarks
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
                own = rows[r].copy()
                own[:, 0] = 0
                res, ms = _solve(L, own, np.zeros((0, 2)), np.zeros(0), 1)
                rt_res.append(ms)
                if res.status == "ok":
                    resect[k, r] = res.positions[0]
                    resect_std[k, r] = predicted_std(res.positions, L, own, [], SIGMA_ANGLE, 1.0)[0]
        placed = _place(inst, rows)
        sub = np.array(placed)
        index = {r: i for i, r in enumerate(placed)}
        use = [e for e, (i, j) in enumerate(inst.edges) if i in index and j in index]
        if len(placed) >= 2 and use:
            A = np.concatenate([rows[r] for r in placed]).reshape(-1, 4)
            A[:, 0] = [index[int(a)] for a in A[:, 0]]
            E = np.array([[index[int(i)], index[int(j)]] for i, j in inst.edges[use]])
            D = inst.distances[use]
            res, ms = _solve(L, A, E, D, len(placed))
            rt_team.append(ms)
            if res.status == "ok":
                team[k, sub] = res.positions
                team_std[k, sub] = predicted_std(res.positions, L, A, E, SIGMA_ANGLE, SIGMA_RANGE)
                coop[k, sub] = angles[k, sub] < 2
                for i, r in enumerate(placed):
                    c = res.solutions[:, i]
                    keep = [0]
                    for q in range(1, len(c)):
                        if np.min(np.linalg.norm(c[keep] - c[q], axis=1)) > MERGE_TOL:
                            keep.append(q)
                    cands[(k, r)] = c[keep]
        else:
            team[k], team_std[k] = (
                resect[k],
                resect_std[k],
            )  # nothing couples the robots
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
    """Per-robot tracking of the team's candidates: ``tracked``, ``lowest`` (the lowest-cost
    candidate) and ``closest`` (to the truth) positions (K, n, 2) (NaN where not tracked),
    ``changed`` (K, n) where the tracked branch is not the lowest-cost candidate, and the
    summed merges, recoveries and losses."""

    tracked: np.ndarray
    lowest: np.ndarray
    closest: np.ndarray
    changed: np.ndarray
    merges: int
    recovered: int
    lost: int


def track(path: str, window: float, run: LandmarkRun, lag: float = ODOMETRY_LAG) -> Tracked:
    """:func:`track_branches` per robot over the instants where the team placed it with a
    predicted sigma of at most :data:`TRACK_MAX_STD`, with the odometry chord between them as
    the step length."""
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
        xy = data.dead_reckoning(r, run.times[ks] - lag, 0.0)[:, :2]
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
    return Tracked(tracked, lowest, closest, changed, merges, recovered, lost)


def _err(est: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(K, n) position errors [m], NaN where either is missing."""
    return np.linalg.norm(est - truth, axis=-1)


def _q(x: np.ndarray, q: float) -> float:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if len(x) else math.nan


def mrclam_landmarks_trial(
    seed: int,
    window: float,
    dataset: str = DEFAULT_DATASET,
    lag: float = ODOMETRY_LAG,
    start: float = 0.0,
    end: float = 0.0,
) -> Row:
    """One window length over ``[start, end)`` (deterministic: the seed is unused)."""
    run = evaluate(str(dataset), float(window), lag, start, end)
    tr = track(str(dataset), float(window), run, lag)
    K = run.truth.shape[0]
    scored = np.all(np.isfinite(run.truth), axis=-1)
    row: Row = {
        "instants": K,
        "fraction_with_angle": float(np.mean((run.angles >= 1).any(axis=1))),
        "shames3_instants": len(run.shames3),
        "shames3_fraction": len(run.shames3) / K if K else math.nan,
        "shames3_median_err": _q(run.shames3[:, 2], 50),
        "shames3_mean_solutions": float(run.shames3[:, 1].mean()) if len(run.shames3) else math.nan,
    }
    for mode, est, std in (
        ("resection", run.resect, run.resect_std),
        ("team", run.team, run.team_std),
    ):
        have = np.isfinite(est[..., 0])
        e = np.where(scored, _err(est, run.truth), np.nan)
        conf = have & (std <= CONFIDENT)
        row[f"{mode}_fraction_instants"] = float(have.any(axis=1).mean())
        row[f"{mode}_coverage"] = float((have & scored).sum() / max(scored.sum(), 1))
        row[f"{mode}_median_err"] = _q(e[have], 50)
        row[f"{mode}_p90_err"] = _q(e[have], 90)
        row[f"{mode}_confident_coverage"] = float((conf & scored).sum() / max(scored.sum(), 1))
        row[f"{mode}_confident_median_err"] = _q(e[conf], 50)
        row[f"{mode}_confident_p90_err"] = _q(e[conf], 90)
        ms = run.resect_ms if mode == "resection" else run.team_ms
        row[f"{mode}_median_ms"] = _q(ms, 50)
    e_coop = np.where(scored & run.cooperative, _err(run.team, run.truth), np.nan)
    row["cooperative_coverage"] = float((run.cooperative & scored).sum() / max(scored.sum(), 1))
    row["cooperative_median_err"] = _q(e_coop, 50)
    row["cooperative_p90_err"] = _q(e_coop, 90)
    fed = np.isfinite(tr.tracked[..., 0])
    row["tracked_coverage"] = float((fed & scored).sum() / max(scored.sum(), 1))
    for label, est in (
        ("tracked", tr.tracked),
        ("lowest", tr.lowest),
        ("closest", tr.closest),
    ):
        e = _err(est, run.truth)
        row[f"{label}_median_err"] = _q(e, 50)
        row[f"{label}_p90_err"] = _q(e, 90)
    multi = np.array(
        [len(run.candidates[(k, r)]) > 1 for k, r in zip(*np.nonzero(fed), strict=True)]
    )
    row["fraction_multiple_candidates"] = float(multi.mean()) if len(multi) else math.nan
    row["tracking_changed"] = int(tr.changed.sum())
    row["tracking_merges"] = tr.merges
    row["tracking_recovered"] = tr.recovered
    row["tracking_lost"] = tr.lost
    return row


def _fmt(x, f: str = "{:.3f}") -> str:
    return "–" if isinstance(x, float) and not math.isfinite(x) else f.format(x)


def mrclam_landmarks_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Availability and error tables per window length; CDFs of the errors for 1 s windows
    (or the first window run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
        (
            "| window [s] | instants | with an angle | shames3 instants (fraction) | shames3 "
            "solutions / closest error | mode | could run (instants) | coverage | median / p90 "
            "error | confident coverage | confident median / p90 | median time [ms] |"
        ),
        "|---" * 12 + "|",
    ]
    for r in rows:
        for mode in ("resection", "team"):
            lines.append(
                f"| {r['window']:g} | {r['instants']} | {r['fraction_with_angle']:.3f} | "
                f"{r['shames3_instants']} ({r['shames3_fraction']:.4f}) | "
                f"{_fmt(r['shames3_mean_solutions'], '{:.1f}')} / "
                f"{_fmt(r['shames3_median_err'])} | {mode} | "
                f"{r[f'{mode}_fraction_instants']:.3f} | {r[f'{mode}_coverage']:.3f} | "
                f"{_fmt(r[f'{mode}_median_err'])} / {_fmt(r[f'{mode}_p90_err'])} | "
                f"{r[f'{mode}_confident_coverage']:.3f} | "
                f"{_fmt(r[f'{mode}_confident_median_err'])} / "
                f"{_fmt(r[f'{mode}_confident_p90_err'])} | "
                f"{_fmt(r[f'{mode}_median_ms'], '{:.1f}')} |"
            )
    lines += [
        "",
        (
            "Cooperation and temporal disambiguation: team fixes with a predicted sigma <= "
            f"{TRACK_MAX_STD} m tracked per robot (track_branches, odometry step lengths, "
            f"per-step sigma: {TRACK_ODOMETRY_SIGMA} m of odometry and both fixes' predicted "
            "sigmas in quadrature); errors of the tracked branch, of the lowest-cost candidate "
            "(no tracking) and of the candidate closest to the truth (oracle), over those fixes."
        ),
        "",
        (
            "| window [s] | cooperative coverage | cooperative median / p90 | tracked coverage | "
            "fixes with several candidates | tracked median / p90 | lowest-cost median / p90 | "
            "closest median / p90 | tracking changed the choice | merges | recoveries | losses |"
        ),
        "|---" * 12 + "|",
    ]
    for r in rows:
        lines.append(
            f"| {r['window']:g} | {r['cooperative_coverage']:.3f} | "
            f"{_fmt(r['cooperative_median_err'])} / {_fmt(r['cooperative_p90_err'])} | "
            f"{r['tracked_coverage']:.3f} | "
            f"{_fmt(r['fraction_multiple_candidates'])} | {_fmt(r['tracked_median_err'])} / "
            f"{_fmt(r['tracked_p90_err'])} | {_fmt(r['lowest_median_err'])} / "
            f"{_fmt(r['lowest_p90_err'])} | {_fmt(r['closest_median_err'])} / "
            f"{_fmt(r['closest_p90_err'])} | {r['tracking_changed']} | {r['tracking_merges']} | "
            f"{r['tracking_recovered']} | {r['tracking_lost']} |"
        )
    md = out_dir / f"{NAME}.md"
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    csv_path = out_dir / f"{NAME}.csv"
    write_csv(csv_path, rows)
    paths = [md, csv_path]
    if rows:
        pick = next((r for r in rows if r["window"] == 1.0), rows[0])
        run = evaluate(
            dataset,
            float(pick["window"]),
            pick.get("lag", ODOMETRY_LAG),
            pick.get("start", 0.0),
            pick.get("end", 0.0),
        )
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        scored = np.all(np.isfinite(run.truth), axis=-1)
        for mode, est, std in (
            ("resection", run.resect, run.resect_std),
            ("team", run.team, run.team_std),
        ):
            e = _err(est, run.truth)[scored & np.isfinite(est[..., 0])]
            ax = axes[0]
            if len(e):
                ax.step(
                    np.sort(e),
                    np.arange(1, len(e) + 1) / len(e),
                    where="post",
                    label=mode,
                )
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
        fig.tight_layout()
        png = out_dir / f"{NAME}.png"
        fig.savefig(png, dpi=120)
        plt.close(fig)
        paths.append(png)
    return paths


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
