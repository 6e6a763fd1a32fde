"""Shames et al. (2011) Sec. IX-A on e-puck teams simulated in MuJoCo: cooperative
localization from subtended landmark angles and inter-robot ranges, with the simulated
landmark-bearing, inter-robot bearing and range sensors and wheel odometry.

The team (:func:`formation_scenario`): a leader e-puck drives a loop of radius 1.1 m at
0.08 m/s around landmarks 0 and 1 at (-0.5, 0) and (0.5, 0) (clockwise or counter-clockwise,
from a random phase); up to five followers keep the offsets :data:`OFFSETS` in the leader's
frame (``motion = "formation"``). Extra landmarks (3 to 5) stand between them
(:data:`LANDMARKS`). The geometry matters: with the landmarks 1 m apart at the arena's edge
and a tight formation 2 m away, the three circles are nearly concurrent (eq. 16) and
``sigma_min(J_F)`` is about 0.006, so 0.1 deg of bearing noise already gives decimetres;
driving around the landmarks (agents on both sides of their line, which signed bearings
allow) keeps the median ``sigma_min`` near 0.1. The agents see the landmarks by ray casting,
so a robot or a landmark pole in the way (an agent on the landmark line) hides one: those
instants cannot run. Noise: every azimuth (landmark and inter-robot) Gaussian with
``noise_deg``, the subtended angle therefore ``sqrt(2) noise_deg``; ranges 0.01 m; the wheel
odometry has only the physics' errors (about 5 mm over 18 s).

``shames_sim_agents`` (Fig. 7 on the simulator): 3, 4, 5 or 6 agents, two landmarks, five
bearing-noise levels, 20 trials of 8 s, five instants each (every 2 s). Estimates:
``exact`` (3 agents): every solution of
:func:`~teamloc.estimators.landmarks.two_landmark_solutions` from the signed subtended angles,
scored by the one closest to the truth (the paper's "closest localization solution"; up to
12 candidates); ``ml``: :func:`~teamloc.estimators.landmarks.localize_formation` with the ML
cost and the triangle orientation of agents 0-1-2 from their inter-robot bearings
(:func:`~teamloc.adapters.triangle_orientation`, part 3: with two landmarks the
mirror image always fits as well, Theorem 6), scored as returned; the report counts the
instants it flags ``ambiguous`` (a tie it cannot resolve at one instant, mostly an agent that
missed a landmark and is placed by ranges alone) and gives the errors without them.

``shames_sim_landmarks`` (Fig. 8 on the simulator): three agents, 2 to 5 landmarks, the same
noise levels; every agent measures the angle of every landmark pair it sees
(:func:`~teamloc.adapters.landmark_angles`); ``ml`` as above (the orientation
only with two landmarks; with three or more the solution is unique, Sec. V-A).

``shames_sim_tracking`` (parts 3 and 6 on the simulator): three agents, two landmarks, 20 s
runs, an instant every 0.25 s. Per instant the finite solution set of
:func:`~teamloc.estimators.landmarks.two_landmark_solutions` under three options: ``signed``
(per-agent sides from signed bearings, both mirror families), ``orientation`` (plus the
triangle orientation from inter-robot bearings), ``bearings`` (plus the heading-free
inter-robot bearings, ``relative_bearings``). Each sequence is tracked by
:func:`~teamloc.estimators.landmarks.track_branches` with three motion models: ``continuity``
(no odometry), ``steps`` (heading-free odometry: each agent's distance moved since the last
instant, the chord of its dead-reckoned path), ``displacements`` (odometry displacements
rotated into the world frame by each agent's true initial heading: a compass at the start,
an upper bound). Instants where some agent misses a landmark are left out of the sequence
and the odometry spans the gap. Per option and
model: the fraction of instants with a unique hypothesis that is the solution closest to the
truth (and with a unique wrong one; the rest are ambiguous), the retained branch's error,
merges (double solutions or hypotheses meeting), recoveries (back to a unique branch), losses,
and the branches alive at the end. The reflection in the landmarks'
bisector moves every agent by the same distances, so without ``orientation`` the mirror
pair survives every heading-free motion model: only ``displacements`` can split it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teamloc.adapters import (
    heading_free_bearings,
    landmark_angles,
    subtended_angles,
    triangle_orientation,
)
from teamloc.estimators.landmarks import (
    localize_formation,
    track_branches,
    two_landmark_solutions,
)
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import (
    fmt,
    markdown_table,
    pyplot,
    save_figure,
    write_csv,
    write_markdown,
)
from teamloc.experiments.stats import percentile
from teamloc.sim.recording import Recording
from teamloc.sim.world import World

__all__ = ["LANDMARKS", "OFFSETS", "formation_scenario", "simulate_formation"]

LANDMARKS = np.array([[-0.5, 0.0], [0.5, 0.0], [0.0, 0.5], [0.0, -0.5], [-0.35, -0.35]])
# Followers' offsets in the leader's body frame (x forward, y left) [m]: a wedge, then a chain.
OFFSETS = np.array([[-0.45, 0.45], [-0.45, -0.45], [-0.9, 0.0], [-1.35, 0.45], [-1.35, -0.45]])
LEADER_RADIUS = 1.1  # m, radius of the leader's loop around the landmarks
SPEED = 0.08  # m/s
RANGE_STD = 0.01  # m
NOISE_DEG = [0.1, 0.2, 0.5, 1.0, 2.0]  # azimuth noise levels [deg]
STATIC_DURATION = 8.0  # s
STATIC_TICKS = (0, 40, 80, 120, 160)  # every 2 s at the 20 Hz sensing rate
TRACK_DURATION = 20.0  # s
TRACK_EVERY = 5  # ticks: 0.25 s
AGENTS = "shames_sim_agents"
LANDMARKS_EXP = "shames_sim_landmarks"
TRACKING = "shames_sim_tracking"
OPTIONS = ("signed", "orientation", "bearings")
# Misfit allowed to the heading-free bearings [rad]: the solutions' own position errors (a few
# cm at 0.5 m) tilt the predicted bearings by several degrees; the candidates it must tell
# apart differ by tens of degrees.
BEARING_TOL = 0.3
MOTIONS = ("continuity", "steps", "displacements")


def formation_scenario(
    rng: np.random.Generator,
    n_agents: int,
    n_landmarks: int,
    noise_deg: float,
    duration: float,
) -> dict:
    """The team's scenario (module docstring).

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws the leader's phase and direction and the simulator's seed.
    n_agents : int
        Robots, 1 to ``len(OFFSETS) + 1`` (the leader and its followers).
    n_landmarks : int
        The first 2 to ``len(LANDMARKS)`` of :data:`LANDMARKS`.
    noise_deg : float
        Azimuth noise of the landmark and inter-robot bearing sensors [deg].
    duration : float
        Simulated time [s].

    Returns
    -------
    dict
        A scenario for :class:`~teamloc.sim.world.World`: the leader's loop, the followers in
        formation, the landmarks, the sensors.

    Raises
    ------
    ValueError
        If ``n_agents`` or ``n_landmarks`` is out of range.

    Examples
    --------
    >>> sc = formation_scenario(np.random.default_rng(3), 4, 3, 0.5, 2.0)
    >>> len(sc["arena"]["landmarks"]), sc["robots"][1]["count"]
    (3, 3)
    """
    if not (1 <= n_agents <= len(OFFSETS) + 1 and 2 <= n_landmarks <= len(LANDMARKS)):
        raise ValueError(f"1-{len(OFFSETS) + 1} agents and 2-{len(LANDMARKS)} landmarks")
    robots = _team(rng, n_agents)
    noise = {"kind": "gaussian", "std_deg": noise_deg} if noise_deg > 0 else {"kind": "none"}
    return {
        "seed": int(rng.integers(2**63)),
        "duration": duration,
        "arena": {
            "kind": "open",
            "size": [5.0, 5.0],
            "landmarks": LANDMARKS[:n_landmarks].tolist(),
        },
        "robots": robots,
        "sensors": {
            "landmark_bearing": {"max_range": 6.0, "noise": noise},
            "bearing": {"max_range": 4.0, "noise": noise},
            "range": {"max_range": 4.0, "noise_std": RANGE_STD},
        },
    }


def _team(rng: np.random.Generator, n_agents: int) -> list[dict]:
    """The leader on its loop (random phase and direction) and the followers in formation."""
    psi = rng.uniform(-math.pi, math.pi)
    turn = float(rng.choice([-1.0, 1.0]))
    ang = psi + turn * np.arange(1, 13) * math.pi / 6
    waypoints = LEADER_RADIUS * np.column_stack([np.cos(ang), np.sin(ang)])
    x0 = LEADER_RADIUS * np.array([math.cos(psi), math.sin(psi)])
    th = psi + turn * math.pi / 2  # tangent to the loop
    c, s = math.cos(th), math.sin(th)
    starts = x0 + OFFSETS[: n_agents - 1] @ np.array([[c, s], [-s, c]])
    robots = [
        {
            "kind": "epuck",
            "name": "leader",
            "poses": [[*x0, th]],
            "motion": "waypoints",
            "waypoints": waypoints.tolist(),
            "speed": SPEED,
        }
    ]
    if n_agents > 1:
        robots.append(
            {
                "kind": "epuck",
                "count": n_agents - 1,
                "name": "follower",
                "poses": [[*p, th] for p in starts],
                "motion": "formation",
                "leader": 0,
                "offsets": OFFSETS[: n_agents - 1].tolist(),
            }
        )
    return robots


def simulate_formation(
    seed: int, n_agents: int, n_landmarks: int, noise_deg: float, duration: float
) -> Recording:
    """Simulate the team of :func:`formation_scenario` drawn from ``seed``.

    Parameters
    ----------
    seed : int
        The trial's seed.
    n_agents, n_landmarks, noise_deg, duration
        As :func:`formation_scenario`.

    Returns
    -------
    Recording
        The simulated run.

    Examples
    --------
    >>> rec = simulate_formation(1, 3, 2, 0.1, 1.0)  # doctest: +SKIP
    """
    rng = np.random.default_rng(seed)
    return World(formation_scenario(rng, n_agents, n_landmarks, noise_deg, duration)).run()


def _sigma_angle(noise_deg: float) -> float:
    """Subtended-angle standard deviation [rad]: two azimuths, plus 1 mrad for the chassis'
    pitch while accelerating (noise-free runs still see ~5e-4 rad)."""
    return math.hypot(math.sqrt(2.0) * math.radians(noise_deg), 1e-3)


def _formation_error(P: np.ndarray, truth: np.ndarray) -> float:
    """Mean over agents of the position error [m]."""
    return float(np.mean(np.linalg.norm(P - truth, axis=-1)))


# --------------------------------------------------------------------------------------------
# per-instant localization (Fig. 7 and 8 on the simulator)
# --------------------------------------------------------------------------------------------


def _static_trial(seed: int, agents: int, landmarks: int, noise_deg: float) -> Row:
    rec = simulate_formation(seed, agents, landmarks, noise_deg, STATIC_DURATION)
    L = rec.landmarks[:, :2]
    sa_ = _sigma_angle(noise_deg)
    row: Row = {}
    times: dict[str, list[float]] = {"exact": [], "ml": []}
    nsol = []
    for k, tick in enumerate(STATIC_TICKS):
        truth = rec.truth[tick, :, :2]
        ori = triangle_orientation(rec, tick)
        row[f"err_exact_{k}"] = math.nan
        if agents == 3 and landmarks == 2:
            sa = subtended_angles(rec, tick)
            if len(sa.agents) == 3:
                D = sa.distances
                t0 = time.perf_counter()
                r = two_landmark_solutions(sa.subtended, [D[0, 1], D[0, 2], D[1, 2]], L, sa.side)
                times["exact"].append(time.perf_counter() - t0)
                nsol.append(len(r.solutions))
                if len(r.solutions):
                    row[f"err_exact_{k}"] = min(_formation_error(S, truth) for S in r.solutions)
        la = landmark_angles(rec, tick)
        row[f"err_ml_{k}"] = math.nan
        row[f"amb_ml_{k}"] = False
        if len(la.angles):
            t0 = time.perf_counter()
            res = localize_formation(
                L,
                la.angles,
                la.edges,
                la.distances,
                n_agents=agents,
                cost="ml",
                sigma_angle=sa_,
                sigma_distance=RANGE_STD,
                orientation=ori if landmarks == 2 else None,
            )
            times["ml"].append(time.perf_counter() - t0)
            if res.status == "ok":
                row[f"err_ml_{k}"] = _formation_error(res.positions, truth)
                row[f"amb_ml_{k}"] = bool(res.ambiguous)
    for m, ts in times.items():
        row[f"time_{m}_ms"] = 1e3 * float(np.median(ts)) if ts else math.nan
    row["mean_solutions_exact"] = float(np.mean(nsol)) if nsol else math.nan
    return row


def _instant_errors(rows: list[Row], method: str) -> np.ndarray:
    return np.array([r.get(f"err_{method}_{k}", math.nan) for r in rows for k in range(5)])


def _static_report(name: str, key: str, label: str):
    """The report of a per-instant study grouped by ``key``: a table per group and noise
    level, and median errors against the noise."""

    def report(rows: list[Row], out_dir: Path) -> list[Path]:
        out_dir = Path(out_dir)
        groups = sorted({r[key] for r in rows})
        noises = sorted({r["noise_deg"] for r in rows})
        methods = [m for m in ("exact", "ml") if np.isfinite(_instant_errors(rows, m)).any()]
        table = []
        for g in groups:
            for s in noises:
                sel = [r for r in rows if r[key] == g and r["noise_deg"] == s]
                if sel:
                    table.append(_static_cells(g, s, sel, methods))
        header = [key, "noise [deg]", "runs"]
        header += [f"{m}: ran / median / p90 [m]" for m in methods]
        header += [f"median time {' / '.join(methods)} [ms]", "mean solutions (exact)"]
        header += ["ml: ambiguous", "ml unambiguous: median / p90 [m]"]
        lines = [_static_caption(name, label), "", *markdown_table(header, table)]
        md = write_markdown(out_dir / f"{name}.md", lines)
        csv_path = write_csv(out_dir / f"{name}.csv", rows)
        png = _static_png(rows, name, key, groups, noises, methods, out_dir / f"{name}.png")
        return [md, csv_path, png]

    return report


def _static_caption(name: str, label: str) -> str:
    return (
        f"{name}: e-puck formations in MuJoCo, {label}; azimuth noise sigma (deg), range "
        f"noise {RANGE_STD} m; errors = mean over agents of |p_hat - p| at five instants "
        "per run (every 2 s of 8 s). exact: closest of all solutions of "
        "two_landmark_solutions (3 agents, signed sides); ml: localize_formation (ML) with "
        "the orientation from inter-robot bearings (two landmarks), as returned. 'ran': "
        "instants where every needed sighting existed (ray-cast occlusion) and the solver "
        "returned a solution. ml ambiguous: instants where another minimum tied the best "
        "(e.g. an agent that missed a landmark, placed by ranges alone: Theorem 5's "
        "finite set), which the single-instant estimate cannot resolve."
    )


def _static_cells(g, s: float, sel: list[Row], methods: list[str]) -> list[str]:
    """One table row: per method how often it ran and its errors; times; solution counts;
    the ML estimate's ambiguity and its errors without the ambiguous instants."""
    cells = []
    for m in methods:
        e = _instant_errors(sel, m)
        ran = f"{np.isfinite(e).mean():.2f}"
        cells.append(f"{ran} / {fmt(percentile(e, 50), '.3f')} / {fmt(percentile(e, 90), '.3f')}")
    tm = " / ".join(
        fmt(float(np.nanmedian([r[f"time_{m}_ms"] for r in sel])), ".1f")
        if any(math.isfinite(r[f"time_{m}_ms"]) for r in sel)
        else "–"
        for m in methods
    )
    ms = [r["mean_solutions_exact"] for r in sel if math.isfinite(r["mean_solutions_exact"])]
    e = _instant_errors(sel, "ml")
    amb = np.array([r[f"amb_ml_{k}"] for r in sel for k in range(5)], bool)
    ran = np.isfinite(e)
    return [
        str(g),
        f"{s:g}",
        str(len(sel)),
        *cells,
        tm,
        fmt(float(np.mean(ms)), ".2f") if ms else "–",
        fmt(float(amb[ran].mean()) if ran.any() else math.nan, ".2f"),
        f"{fmt(percentile(e[~amb], 50), '.3f')} / {fmt(percentile(e[~amb], 90), '.3f')}",
    ]


def _static_png(rows, name, key, groups, noises, methods, path: Path) -> Path:
    fig, axes = pyplot().subplots(1, len(methods), figsize=(5.5 * len(methods), 4.2), squeeze=False)
    for ax, m in zip(axes[0], methods, strict=True):
        for g in groups:
            med = [
                percentile(
                    _instant_errors([r for r in rows if r[key] == g and r["noise_deg"] == s], m),
                    50,
                )
                for s in noises
            ]
            if np.isfinite(med).any():
                ax.loglog(noises, med, "o-", label=f"{key} = {g}")
        ax.set(xlabel="azimuth noise [deg]", ylabel="median error [m]", title=m)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{name}: localization from subtended angles in MuJoCo")
    return save_figure(fig, path)


def _agents_trial(seed: int, agents: int, noise_deg: float) -> Row:
    return _static_trial(seed, agents, 2, noise_deg)


def _landmarks_trial(seed: int, landmarks: int, noise_deg: float) -> Row:
    return _static_trial(seed, 3, landmarks, noise_deg)


# --------------------------------------------------------------------------------------------
# temporal disambiguation (parts 3 and 6)
# --------------------------------------------------------------------------------------------


def track_sigma(noise_deg: float) -> float:
    """The tracker's per-step standard deviation of the motion misfit, per agent and
    coordinate.

    The per-instant localization error of this geometry, heavy-tailed (median about 0.02 m at
    0.1 deg and 0.09 m at 1 deg, several times that near singular geometry), plus the 2 cm the
    team moves in 0.25 s (the continuity model's misfit).

    Parameters
    ----------
    noise_deg : float
        Azimuth noise [deg].

    Returns
    -------
    float
        The standard deviation [m].

    Examples
    --------
    >>> round(track_sigma(1.0), 6)
    0.15
    """
    return 0.05 + 0.1 * noise_deg


def _tracking_trial(seed: int, noise_deg: float) -> Row:
    rec = simulate_formation(seed, 3, 2, noise_deg, TRACK_DURATION)
    ticks = np.arange(0, rec.n_ticks, TRACK_EVERY)
    seq = _solution_sequence(rec, ticks)
    row: Row = {
        "instants": len(ticks),
        "fraction_used": len(seq.used) / len(ticks),
        "fraction_same_side": float(np.mean(seq.same_side)) if seq.same_side else math.nan,
        "time_solve_ms": 1e3 * float(np.median(seq.t_solve)) if seq.t_solve else math.nan,
    }
    if len(seq.used) < 2:
        return row
    used = np.array(seq.used)
    truth = rec.truth[used, :3, :2]
    steps, disp = _agent_motion(rec, used)
    sigma = track_sigma(noise_deg)
    for o in OPTIONS:
        err = [
            np.mean(np.linalg.norm(S - T, axis=-1), axis=-1)
            for S, T in zip(seq.sets[o], truth, strict=True)
        ]
        row[f"solutions_{o}"] = float(np.mean([len(s) for s in seq.sets[o]]))
        row[f"oracle_err_{o}"] = float(np.median([e.min() for e in err]))
        for m in MOTIONS:
            kw = {"step_lengths": steps} if m == "steps" else {}
            if m == "displacements":
                kw = {"displacements": disp}
            tr = track_branches(seq.sets[o], sigma=sigma, multiplicities=seq.mults[o], **kw)
            row.update(_tracking_stats(f"{o}_{m}", tr, err))
    return row


@dataclass(frozen=True)
class _Sequence:
    """The instants where every option has solutions, and each option's solution sets."""

    used: list[int]
    same_side: list[bool]
    t_solve: list[float]
    sets: dict[str, list[np.ndarray]]
    mults: dict[str, list[np.ndarray]]


def _solution_sequence(rec: Recording, ticks: np.ndarray) -> _Sequence:
    """Solve every instant under every option; keep the instants where all have solutions
    (one sequence of instants for every option)."""
    L = rec.landmarks[:, :2]
    seq = _Sequence([], [], [], {o: [] for o in OPTIONS}, {o: [] for o in OPTIONS})
    for tick in ticks:
        sa = subtended_angles(rec, int(tick))
        if len(sa.agents) < 3:
            continue
        found = _instant_solutions(rec, int(tick), sa, L, seq.t_solve)
        if any(len(found[o].solutions) == 0 for o in OPTIONS):
            continue
        seq.used.append(int(tick))
        seq.same_side.append(bool(np.all(sa.side == sa.side[0])))
        for o in OPTIONS:
            seq.sets[o].append(found[o].solutions)
            seq.mults[o].append(found[o].multiplicity)
    return seq


def _instant_solutions(rec: Recording, tick: int, sa, L: np.ndarray, t_solve: list) -> dict:
    """``two_landmark_solutions`` of one instant under each option (solve times appended)."""
    D = sa.distances
    d = [D[0, 1], D[0, 2], D[1, 2]]
    ori = triangle_orientation(rec, tick)
    rb = heading_free_bearings(rec, tick)
    found = {}
    for o in OPTIONS:
        kw = {}
        if o == "orientation" and ori is not None:
            kw["orientation"] = ori
        if o == "bearings":
            kw.update(relative_bearings=rb, bearing_tol=BEARING_TOL)
        t0 = time.perf_counter()
        found[o] = two_landmark_solutions(sa.subtended, d, L, sa.side, **kw)
        t_solve.append(time.perf_counter() - t0)
    return found


def _agent_motion(rec: Recording, used: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each agent's odometry between consecutive used instants: the chord lengths (T - 1, 3)
    and the displacements (T - 1, 3, 2) rotated into the world frame by the true initial
    headings (a compass at the start)."""
    odo = rec.odometry
    xy = np.stack(
        [
            np.column_stack([odo["x"][odo["robot"] == a], odo["y"][odo["robot"] == a]])
            for a in range(3)
        ],
        axis=1,
    )[used]  # (T, 3, 2) each agent's dead reckoning in its start frame
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=-1)
    yaw0 = rec.yaw()[0, :3]
    rot = np.stack(
        [np.array([[math.cos(y), -math.sin(y)], [math.sin(y), math.cos(y)]]) for y in yaw0]
    )
    return steps, np.einsum("aij,taj->tai", rot, np.diff(xy, axis=0))


def _tracking_stats(p: str, tr, err: list[np.ndarray]) -> Row:
    """How a tracking ``tr`` did: unique and true / wrong fractions, the retained branch's
    median and p90 error, merges, recoveries, losses and branches at the end."""
    best = np.array([int(np.argmin(e)) for e in err])
    ok = tr.branch_index >= 0
    tracked_err = np.array(
        [err[t][tr.branch_index[t]] if ok[t] else math.nan for t in range(len(err))]
    )
    unique = tr.n_branches == 1
    return {
        f"true_{p}": float(np.mean(unique & (tr.branch_index == best))),
        f"wrong_{p}": float(np.mean(unique & (tr.branch_index != best))),
        f"err_{p}": percentile(tracked_err, 50),
        f"p90_{p}": percentile(tracked_err, 90),
        f"merges_{p}": len(tr.merges),
        f"recovered_{p}": len(tr.recovered),
        f"lost_{p}": len(tr.lost),
        f"branches_end_{p}": int(tr.n_branches[-1]),
    }


def _tracking_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """The tracking table per noise level, option and motion model, and the fraction of
    instants with a unique, true hypothesis against the noise."""
    out_dir = Path(out_dir)
    noises = sorted({r["noise_deg"] for r in rows})
    table = []
    for s in noises:
        sel = [r for r in rows if r["noise_deg"] == s and "solutions_signed" in r]
        table += [_tracking_cells(s, sel, o, m) for o in OPTIONS for m in MOTIONS if sel]
    header = ["noise [deg]", "runs", "used", "one side", "option", "solutions"]
    header += ["oracle error [m]", "motion", "unique + true", "unique + wrong"]
    header += ["tracked error [m]", "merges", "recoveries", "losses", "unique at end"]
    md = write_markdown(
        out_dir / f"{TRACKING}.md", [_tracking_caption(), "", *markdown_table(header, table)]
    )
    csv_path = write_csv(out_dir / f"{TRACKING}.csv", rows)
    return [md, csv_path, _tracking_png(rows, noises, out_dir / f"{TRACKING}.png")]


def _tracking_caption() -> str:
    return (
        f"{TRACKING}: three e-pucks around two landmarks in MuJoCo, {TRACK_DURATION:g} s "
        f"runs, an instant every {TRACK_EVERY / 20:g} s; track_branches over the solution "
        "sets of two_landmark_solutions. unique + true: fraction of instants where one "
        "hypothesis is left and it is the solution closest to the truth; unique + wrong: "
        "one is left and it is another solution; the rest are ambiguous (two or more "
        "hypotheses alive, e.g. the mirror pair). Tracked error: median over runs of the "
        "median error of the retained branch (ties broken by order). Merges / recoveries "
        "/ losses: mean per run; unique at end: fraction of runs ending with one branch. "
        "used: instants where every agent saw both landmarks and every option had a "
        "solution; one side: of those, all agents on one side of the landmark line (the "
        "paper's Remark 1 assumption)."
    )


def _tracking_cells(s: float, sel: list[Row], o: str, m: str) -> list[str]:
    p = f"{o}_{m}"

    def mean(key: str, spec: str) -> str:
        return format(np.mean([r[key] for r in sel]), spec)

    return [
        f"{s:g}",
        str(len(sel)),
        f"{np.mean([r['fraction_used'] for r in sel]):.2f}",
        f"{np.nanmean([r['fraction_same_side'] for r in sel]):.2f}",
        o,
        mean(f"solutions_{o}", ".2f"),
        f"{np.median([r[f'oracle_err_{o}'] for r in sel]):.3f}",
        m,
        mean(f"true_{p}", ".2f"),
        mean(f"wrong_{p}", ".2f"),
        fmt(float(np.nanmedian([r[f"err_{p}"] for r in sel])), ".3f"),
        mean(f"merges_{p}", ".1f"),
        mean(f"recovered_{p}", ".1f"),
        mean(f"lost_{p}", ".1f"),
        f"{np.mean([r[f'branches_end_{p}'] == 1 for r in sel]):.2f}",
    ]


def _tracking_png(rows: list[Row], noises: list[float], path: Path) -> Path:
    fig, axes = pyplot().subplots(1, len(OPTIONS), figsize=(15, 4.2), sharey=True)
    for ax, o in zip(axes, OPTIONS, strict=True):
        for m, mk in zip(MOTIONS, ("o", "s", "^"), strict=True):
            y = [
                np.mean(
                    [
                        r[f"true_{o}_{m}"]
                        for r in rows
                        if r["noise_deg"] == s and f"true_{o}_{m}" in r
                    ]
                )
                for s in noises
            ]
            ax.semilogx(noises, y, marker=mk, label=m)
        ax.set(xlabel="azimuth noise [deg]", title=f"option: {o}", ylim=(0, 1.05))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction of instants: unique and true")
    axes[0].legend(fontsize=8)
    fig.suptitle("Temporal disambiguation (track_branches) in MuJoCo")
    return save_figure(fig, path)


EXPERIMENTS = {
    AGENTS: register(
        Experiment(
            name=AGENTS,
            description="Shames Fig. 7 in MuJoCo: 3-6 e-pucks in formation around two landmarks, "
            "simulated landmark bearings and ranges; exact solutions (3 agents) and the ML "
            "formation estimate over five azimuth-noise levels",
            grid={"agents": [3, 4, 5, 6], "noise_deg": NOISE_DEG},
            trial=_agents_trial,
            report=_static_report(AGENTS, "agents", "two landmarks"),
            trials=20,
        )
    ),
    LANDMARKS_EXP: register(
        Experiment(
            name=LANDMARKS_EXP,
            description="Shames Fig. 8 in MuJoCo: three e-pucks, 2-5 landmarks, every landmark "
            "pair's subtended angle; ML formation estimate over five azimuth-noise levels",
            grid={"landmarks": [2, 3, 4, 5], "noise_deg": NOISE_DEG},
            trial=_landmarks_trial,
            report=_static_report(LANDMARKS_EXP, "landmarks", "three agents"),
            trials=20,
        )
    ),
    TRACKING: register(
        Experiment(
            name=TRACKING,
            description="Shames Sec. I temporal disambiguation in MuJoCo: track_branches over "
            "the solution sets of three e-pucks (signed sides / orientation / heading-free "
            "bearings) with continuity, odometry step lengths or compass displacements",
            grid={"noise_deg": [0.1, 0.5, 2.0]},
            trial=_tracking_trial,
            report=_tracking_report,
            trials=20,
        )
    ),
}
