"""Piovan (2010) Sec. 4.6 and chapter 5 on teams simulated in MuJoCo, not synthetic geometry.

The synthetic studies live in :mod:`teamloc.experiments.orientation_study`; these run the same
estimators on bearings from the simulator's ray-cast angle-of-arrival sensor (Gaussian noise of
``sigma_deg`` on every azimuth, and on the elevation of pairs with a quadrotor, measured in the
observer's body frame; line of sight blocked by pillars and robot bodies), read through
:func:`~teamloc.adapters.mutual_bearings` and
:func:`~teamloc.adapters.edge_rotations`.

``piovan_sim_ring``
    Ring teams (the shipped ``ring`` scenario generalised): ``n`` static e-pucks evenly on a
    circle, ``SPACING`` metres between neighbours, uniformly random headings; the bearing range
    reaches the ``hops`` nearest neighbours on each side (halfway between the ``hops``-th and
    the next chord), so the mutual graph is the ring (``hops = 1``: one cycle, where the ring
    closed form eq. 4.5/4.6 applies) or a circulant graph with ``(hops - 1) n + 1``
    independent cycles.
``piovan_sim_cycles``
    Random teams: ``n`` static e-pucks at random poses (the scenario's own layout draw) in a
    4 x 4 m open arena or one with 4 random pillars (as the shipped ``pillars`` scenario), the
    bearing ``max_range`` grown to grow the number of independent cycles ``m - n + 1``.
``piovan_sim_3d``
    Quadrotor teams (chapter 5): ``n`` quadrotors take off to altitudes in [0.5, 1.5] m and
    either hover (level bodies) or cruise between two waypoints (bodies tilted by up to ~25
    deg while they accelerate); mutual 3-D bearings at one tick feed
    :func:`~teamloc.estimators.orientation.synchronize_3d`, compared with the true rotations
    ``R_0^T R_i`` and with the planar :func:`synchronize` on the azimuths alone.

Per planar trial, as in Fig. 4.3: the mean squared error per edge (rad^2) of the measurements
``y`` (eq. 3.2), of the ring formula (rings only), of (4.7) with fundamental and minimum cycle
bases, of ``synchronize`` (weighted by :func:`edge_rotations`), and the Cramer-Rao bound of an
unbiased edge estimate ``mean diag(B J^+ B^T)``, ``J = B^T W B`` (``sigma_y^2 (n - 1) / m`` for
equal weights), on the largest connected component of the mutual graph (the whole team when
connected; random teams are redrawn up to ``MAX_DRAWS`` times to get a connected one).

Frames: e-pucks at rest do not pitch (tilt < 1e-8 rad here), so the body-frame azimuths of a
static team are planar and ``ticks`` consecutive ticks can be pooled (circular means, weights
from the sample counts). Quadrotors are measured at a single tick: they move, and the truth
rotation at that tick is the reference.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from teamloc.adapters import edge_rotations, mutual_bearings
from teamloc.estimators.graphs import (
    connected_components,
    disk_graph,
    incidence_matrix,
    triangles,
)
from teamloc.estimators.orientation import (
    cycle_distributed,
    orientation_crlb,
    synchronize,
    synchronize_3d,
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
from teamloc.experiments.rings import ring_edge_angles
from teamloc.geometry import quat_to_matrix, wrap_angle, yaw_of
from teamloc.sim.recording import Recording
from teamloc.sim.scenario import load_scenario
from teamloc.sim.world import World

__all__ = [
    "SPACING",
    "planar_row",
    "quad_team_scenario",
    "random_team_scenario",
    "ring_scenario",
]

SENSING_RATE = 20.0  # Hz, the simulator's default
SPACING = 0.6  # m between ring neighbours
ARENA = 4.0  # m, side of the random teams' arena (as the shipped open and pillars scenarios)
MAX_DRAWS = 20  # random layouts tried for a connected mutual graph
CD_TOL = 1e-9
CD_MAX_ITERS = 200_000
QUAD_ALTITUDE = (0.5, 1.5)  # m
CLIMB_RATE = 0.5  # m/s, as teamloc.sim.motion
QUAD_SETTLE = {"hover": 1.0, "cruise": 2.0}  # s after the highest quadrotor reached altitude
QUAD_SENSING_RATE = 10.0  # Hz


def _sensors(max_range: float, sigma_deg: float) -> dict:
    noise = {"kind": "gaussian", "std_deg": sigma_deg} if sigma_deg > 0 else {"kind": "none"}
    return {
        "bearing": {"max_range": max_range, "noise": noise},
        "range": {"enabled": False},
        "landmark_bearing": {"enabled": False},
        "odometry": {"enabled": False},
        "quad_odometry": {"enabled": False},
    }


def _scenario_seed(seed: int, draw: int = 0) -> int:
    """A scenario seed (the simulator's own streams: layout, noise) from the trial seed."""
    return int(np.random.SeedSequence([seed, draw]).generate_state(1)[0])


# --------------------------------------------------------------------------------------------
# scenarios
# --------------------------------------------------------------------------------------------


def ring_scenario(n: int, hops: int, sigma_deg: float, seed: int, ticks: int = 1) -> dict:
    """A ring team: ``n`` static e-pucks on a circle of radius ``SPACING / (2 sin(pi / n))``
    with uniform random headings.

    Parameters
    ----------
    n : int
        Number of robots.
    hops : int
        Neighbours seen on each side, in ``[1, n // 2]``: the bearing range is halfway between
        the ``hops``-th and the next chord ``2 R sin(pi k / n)`` (just beyond the diameter
        when ``hops = n / 2``).
    sigma_deg : float
        Azimuth noise [deg] (0: none).
    seed : int
        The trial's seed (headings and the simulator's streams).
    ticks : int, default 1
        Sensing ticks simulated.

    Returns
    -------
    dict
        A scenario for :class:`~teamloc.sim.world.World`.

    Raises
    ------
    ValueError
        If ``hops`` is out of range.

    Examples
    --------
    >>> ring_scenario(6, 1, 1.0, seed=3)["robots"][0]["count"]
    6
    """
    if not 1 <= hops <= n // 2:
        raise ValueError(f"hops must be in [1, n // 2] = [1, {n // 2}], got {hops}")
    radius = SPACING / (2 * np.sin(np.pi / n))
    chord = 2 * radius * np.sin(np.pi * np.array([hops, hops + 1]) / n)
    reach = 0.5 * (chord[0] + chord[1]) if 2 * hops < n else 1.05 * chord[0]
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
    angle = 2 * np.pi * np.arange(n) / n
    heading = rng.uniform(-np.pi, np.pi, n)
    poses = [
        [radius * np.cos(a), radius * np.sin(a), h] for a, h in zip(angle, heading, strict=True)
    ]
    size = 2 * radius + 1.0
    return {
        "name": f"ring{n}-hops{hops}",
        "seed": _scenario_seed(seed),
        "duration": ticks / SENSING_RATE,
        "sensing_rate": SENSING_RATE,
        "arena": {"kind": "open", "size": [size, size]},
        "robots": [{"kind": "epuck", "count": n, "motion": "static", "poses": poses}],
        "sensors": _sensors(float(reach), sigma_deg),
    }


def random_team_scenario(
    arena: str, n: int, max_range: float, sigma_deg: float, seed: int, ticks: int = 1
) -> dict:
    """A random team: ``n`` static e-pucks at random poses in an ``ARENA`` x ``ARENA`` m open
    arena or one with 4 random pillars of radius 0.15-0.3 m (as the shipped ``pillars``
    scenario); the poses and pillars are drawn by the scenario loader from the seed.

    Parameters
    ----------
    arena : {"open", "pillars"}
        The arena.
    n : int
        Number of robots.
    max_range : float
        Bearing range [m].
    sigma_deg : float
        Azimuth noise [deg].
    seed : int
        The scenario's seed.
    ticks : int, default 1
        Sensing ticks simulated.

    Returns
    -------
    dict
        A scenario for :class:`~teamloc.sim.world.World`.

    Raises
    ------
    ValueError
        On an unknown arena.

    Examples
    --------
    >>> random_team_scenario("pillars", 10, 2.0, 1.0, seed=1)["arena"]["n_pillars"]
    4
    """
    if arena not in ("open", "pillars"):
        raise ValueError(f"arena must be 'open' or 'pillars', got {arena!r}")
    table: dict = {"kind": arena, "size": [ARENA, ARENA]}
    if arena == "pillars":
        table |= {"n_pillars": 4, "pillar_radius": [0.15, 0.3]}
    return {
        "name": f"{arena}-{n}",
        "seed": seed,
        "duration": ticks / SENSING_RATE,
        "sensing_rate": SENSING_RATE,
        "arena": table,
        "robots": [{"kind": "epuck", "count": n, "motion": "static"}],
        "sensors": _sensors(max_range, sigma_deg),
    }


def quad_team_scenario(n: int, max_range: float, sigma_deg: float, motion: str, seed: int) -> dict:
    """A quadrotor team: ``n`` quadrotors at random positions (0.5 m apart) and headings that
    take off to random altitudes in ``QUAD_ALTITUDE``.

    The run lasts until the highest one has been at its altitude for ``QUAD_SETTLE[motion]``
    seconds.

    Parameters
    ----------
    n : int
        Number of quadrotors.
    max_range : float
        Bearing range [m].
    sigma_deg : float
        Azimuth and elevation noise [deg].
    motion : {"hover", "cruise"}
        ``"hover"`` holds the altitude; ``"cruise"`` shuttles at 0.8 m/s between two
        waypoints 1.2 m apart (bodies tilt while they accelerate).
    seed : int
        The trial's seed.

    Returns
    -------
    dict
        A scenario for :class:`~teamloc.sim.world.World`.

    Raises
    ------
    ValueError
        On an unknown motion.

    Examples
    --------
    >>> len(quad_team_scenario(4, 3.0, 0.5, "hover", seed=2)["robots"])
    4
    """
    if motion not in QUAD_SETTLE:
        raise ValueError(f"motion must be one of {sorted(QUAD_SETTLE)}, got {motion!r}")
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
    xy = np.zeros((0, 2))
    while len(xy) < n:
        p = rng.uniform(-1.2, 1.2, 2)
        if np.all(np.linalg.norm(xy - p, axis=1) > 0.5):
            xy = np.vstack([xy, p])
    altitude = rng.uniform(*QUAD_ALTITUDE, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    groups = []
    for p, a, h in zip(xy, altitude, heading, strict=True):
        g = {"kind": "quadrotor", "count": 1, "altitude": float(a), "poses": [[*p, h]]}
        if motion == "hover":
            g["motion"] = "hover"
        else:
            d = rng.normal(size=2)
            d *= 0.6 / np.linalg.norm(d)
            g |= {"motion": "waypoints", "speed": 0.8, "waypoints": [list(p + d), list(p - d)]}
        groups.append(g)
    return {
        "name": f"quadrotors{n}-{motion}",
        "seed": _scenario_seed(seed),
        "duration": float(np.ceil(altitude.max() / CLIMB_RATE + QUAD_SETTLE[motion])),
        "sensing_rate": QUAD_SENSING_RATE,
        "arena": {"kind": "open", "size": [ARENA, ARENA], "height": 2.0},
        "robots": groups,
        "sensors": _sensors(max_range, sigma_deg),
    }


# --------------------------------------------------------------------------------------------
# planar estimates and errors
# --------------------------------------------------------------------------------------------


def _mse(est: np.ndarray, truth: np.ndarray) -> float:
    return float(np.mean(wrap_angle(est - truth) ** 2))


def _edge_crlb_mse(n: int, edges: np.ndarray, sigma_y: np.ndarray) -> float:
    """Mean over edges of the CRLB of an unbiased edge-angle estimate: ``diag(B J^+ B^T)``."""
    B = incidence_matrix(n, edges).toarray()
    J = B.T @ (B / sigma_y[:, None] ** 2)
    return float(np.mean(np.einsum("ea,ab,eb->e", B, np.linalg.pinv(J), B)))


def _largest_component(n: int, edges: np.ndarray) -> np.ndarray:
    """Nodes (ascending) of the largest connected component (the smallest-indexed on ties)."""
    labels = connected_components(n, edges).labels
    return np.flatnonzero(labels == np.argmax(np.bincount(labels)))


def planar_row(
    n: int, edges: np.ndarray, y: np.ndarray, sigma_y: np.ndarray, yaw: np.ndarray
) -> Row:
    """Fig. 4.3's quantities for one connected graph.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : numpy.ndarray
        (m, 2) edges ``i < j``.
    y : numpy.ndarray
        (m,) measured relative rotations [rad].
    sigma_y : numpy.ndarray
        (m,) standard deviation of each ``y`` [rad] (all zero: noise-free).
    yaw : numpy.ndarray
        (n,) true headings [rad].

    Returns
    -------
    dict
        MSE per edge of ``y``, of the ring formula (NaN unless the graph is one cycle), of
        (4.7) with both bases and of ``synchronize`` against the true edge angles
        ``yaw_j - yaw_i``; the edge CRLB; node MSE relative to node 0 against the node CRLB;
        the (4.4) costs (weights ``1 / sigma_y^2``, unit weights when noise-free), whether
        ``synchronize`` certified and was not worse, iteration counts and wall times.

    Examples
    --------
    >>> e = np.array([[0, 1], [1, 2], [0, 2]])
    >>> yaw = np.array([0.0, 0.5, 1.0])
    >>> row = planar_row(3, e, yaw[e[:, 1]] - yaw[e[:, 0]], np.zeros(3), yaw)
    >>> row["is_ring"], row["mse_ring"] < 1e-20
    (True, True)
    """
    m = len(edges)
    y_true = wrap_angle(yaw[edges[:, 1]] - yaw[edges[:, 0]])
    noisy = bool(np.all(sigma_y > 0))
    w = 1.0 / sigma_y**2 if noisy else np.ones(m)
    start = time.perf_counter()
    sync = synchronize(n, edges, y, weights=w)
    t_sync = time.perf_counter() - start
    start = time.perf_counter()
    cd = cycle_distributed(n, edges, y, max_iters=CD_MAX_ITERS, tol=CD_TOL, history=False)
    t_cd = time.perf_counter() - start
    cdm = cycle_distributed(
        n, edges, y, cycles="minimum", max_iters=CD_MAX_ITERS, tol=CD_TOL, history=False
    )
    ring = ring_edge_angles(n, edges, y)
    mse_ring = np.nan if ring is None else _mse(ring, y_true)
    B = incidence_matrix(n, edges)
    cost_cd = float(np.sum(w * wrap_angle(B @ cd.theta - y) ** 2))
    node_crlb = orientation_crlb(n, edges, sigma_y) if noisy else np.zeros(n)
    return {
        "n_nodes": n,
        "n_edges": m,
        "n_cycles": m - n + 1,
        "is_ring": ring is not None,
        "mse_meas": _mse(y, y_true),
        "mse_ring": mse_ring,
        "mse_cd": _mse(cd.psi, y_true),
        "mse_cd_min": _mse(cdm.psi, y_true),
        "mse_sync": _mse(sync.psi, y_true),
        "mse_crlb": _edge_crlb_mse(n, edges, sigma_y) if noisy else 0.0,
        "node_mse_sync": float(np.mean(wrap_angle(sync.theta - (yaw - yaw[0])) ** 2)),
        "node_mse_crlb": float(np.mean(node_crlb**2)),
        "cost_sync": sync.cost,
        "cost_cd_consistent": cost_cd,
        "sync_not_worse": bool(sync.cost <= cost_cd * (1 + 1e-9) + 1e-15),
        "certified": sync.certified,
        "cd_iterations": cd.iterations,
        "cd_min_iterations": cdm.iterations,
        "cd_converged": cd.converged and cdm.converged,
        "sync_ms": 1e3 * t_sync,
        "cd_ms": 1e3 * t_cd,
    }


def _planar_trial(rec: Recording, ticks: int, sigma_deg: float) -> Row:
    """Fig. 4.3's row on the largest component of the mutual graph of ticks [0, ticks)."""
    mb = mutual_bearings(rec, 0, window=ticks)
    sigma = np.deg2rad(sigma_deg)
    er = edge_rotations(mb, sigma if sigma > 0 else 1.0)
    if len(er.edges) == 0:
        raise ValueError("no mutual bearing pairs: raise max_range")
    nodes = _largest_component(rec.n_robots, er.edges)
    local = np.full(rec.n_robots, -1)
    local[nodes] = np.arange(len(nodes))
    keep = np.isin(er.edges[:, 0], nodes)
    edges = local[er.edges[keep]]
    sigma_y = er.sigma[keep] if sigma > 0 else np.zeros(len(edges))
    yaw = rec.yaw()[0, nodes]
    row = planar_row(len(nodes), edges, er.y[keep], sigma_y, yaw)
    row["n_robots"] = rec.n_robots
    row["connected"] = len(nodes) == rec.n_robots
    return row


def _simulate(scenario: dict) -> tuple[Recording, float]:
    start = time.perf_counter()
    rec = World(scenario).run()
    return rec, time.perf_counter() - start


# --------------------------------------------------------------------------------------------
# trials
# --------------------------------------------------------------------------------------------

RING = "piovan_sim_ring"
CYCLES = "piovan_sim_cycles"
SIM3D = "piovan_sim_3d"


def ring_trial(seed: int, n: int, hops: int, sigma_deg: float, ticks: int = 1) -> Row:
    """One ring team: Fig. 4.3's row and the simulation time.

    Parameters
    ----------
    seed : int
        The trial's seed.
    n, hops, sigma_deg, ticks
        As :func:`ring_scenario`.

    Returns
    -------
    dict
        :func:`planar_row` on the largest component of the mutual graph, ``n_robots``,
        ``connected``, ``hops``, ``draws`` (1) and ``sim_s``.

    Raises
    ------
    ValueError
        If the team has no mutual pair.

    Examples
    --------
    >>> ring_trial(1, 6, 1, 0.0)["is_ring"]  # doctest: +SKIP
    True
    """
    rec, sim_s = _simulate(ring_scenario(n, hops, sigma_deg, seed, ticks))
    return {**_planar_trial(rec, ticks, sigma_deg), "hops": hops, "draws": 1, "sim_s": sim_s}


def random_team_trial(
    seed: int, arena: str, max_range: float, sigma_deg: float, n: int = 10, ticks: int = 1
) -> Row:
    """One random team: Fig. 4.3's row on a connected mutual graph.

    Layouts are drawn until the disk graph of ``max_range`` is connected (cheap, before
    simulating) and then the simulated mutual graph, which occlusion can cut, is connected
    too; after ``MAX_DRAWS`` the last draw's largest component is used.

    Parameters
    ----------
    seed : int
        The trial's seed.
    arena, max_range, sigma_deg, n, ticks
        As :func:`random_team_scenario`.

    Returns
    -------
    dict
        :func:`planar_row`, ``n_robots``, ``connected``, ``draws`` and the total ``sim_s``.

    Raises
    ------
    ValueError
        On an unknown arena, or a team without mutual pairs.

    Examples
    --------
    >>> random_team_trial(11, "open", 2.0, 0.0)["connected"]  # doctest: +SKIP
    True
    """
    sim_total = 0.0
    for draw in range(MAX_DRAWS):
        sc = random_team_scenario(arena, n, max_range, sigma_deg, _scenario_seed(seed, draw), ticks)
        xy = np.array([r.pose[:2] for r in load_scenario(sc).robots])
        last = draw == MAX_DRAWS - 1
        if connected_components(n, disk_graph(xy, max_range)).count > 1 and not last:
            continue
        rec, sim_s = _simulate(sc)
        sim_total += sim_s
        mb = mutual_bearings(rec, 0, window=ticks)
        if connected_components(n, mb.edges).count == 1 or last:
            break
    row = _planar_trial(rec, ticks, sigma_deg)
    return {**row, "draws": draw + 1, "sim_s": sim_total}


def _geodesic(R: np.ndarray) -> np.ndarray:
    """Rotation angles [rad] of rotation matrices (..., 3, 3)."""
    return np.arccos(np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0))


def quad_trial(seed: int, n: int, max_range: float, sigma_deg: float, motion: str) -> Row:
    """One quadrotor team at its last tick.

    Parameters
    ----------
    seed : int
        The trial's seed.
    n, max_range, sigma_deg, motion
        As :func:`quad_team_scenario`.

    Returns
    -------
    dict
        Graph facts; 3-D rotations (``synchronize_3d``) against the truth ``R_0^T R_i``; edge
        rotations before (triangle-resolved, Lemma 10 + Proposition 22) and after averaging;
        the yaw error of the 3-D estimate and of planar ``synchronize`` on the azimuths (which
        assumes level bodies); tilt and altitude spread; solver time and ``sim_s``.

    Raises
    ------
    ValueError
        On an unknown motion, or a team without mutual pairs.

    Examples
    --------
    >>> quad_trial(5, 4, 6.0, 0.0, "hover")["localizable"]  # doctest: +SKIP
    True
    """
    rec, sim_s = _simulate(quad_team_scenario(n, max_range, sigma_deg, motion, seed))
    tick = rec.n_ticks - 1
    mb = mutual_bearings(rec, tick)
    if len(mb.edges) == 0:
        raise ValueError("no mutual bearing pairs: raise max_range")
    e = mb.edges
    R = quat_to_matrix(rec.truth[tick, :, 3:7].astype(float))
    yaw = yaw_of(rec.truth[tick, :, 3:7])
    u_ij, u_ji = mb.directions()
    start = time.perf_counter()
    res = synchronize_3d(n, e, u_ij, u_ji)
    est_ms = 1e3 * (time.perf_counter() - start)
    err = _rotation_errors(n, e, R, res)
    others = res.localizable & (np.arange(n) > 0)
    world = R[0] @ res.rotations[others]  # estimated body -> world, given node 0's attitude
    yaw3 = np.arctan2(world[:, 1, 0], world[:, 0, 0])
    er = edge_rotations(mb)
    flat = synchronize(n, e, er.y)
    in0 = flat.localizable & (np.arange(n) > 0)
    tilt = np.degrees(np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0)))  # body z from world z
    comps = connected_components(n, e)
    return {
        "n_edges": len(e),
        "n_triangles": len(triangles(n, e)[0]),
        "n_cycles": len(e) - n + comps.count,
        "localizable": bool(res.localizable.all()),
        "frac_localizable": float(res.localizable.mean()),
        "rot_rms_deg": _rms_deg(err["node"]),
        "rot_max_deg": float(np.degrees(err["node"].max())) if len(err["node"]) else np.nan,
        "edge_mse_meas": float(np.mean(err["meas"] ** 2)) if len(err["meas"]) else np.nan,
        "edge_mse_sync": float(np.mean(err["sync"] ** 2)) if len(err["sync"]) else np.nan,
        "yaw_rms_deg_3d": _rms_deg(wrap_angle(yaw3 - yaw[others])),
        "yaw_rms_deg_planar": _rms_deg(wrap_angle(flat.theta[in0] - (yaw[in0] - yaw[0]))),
        "tilt_max_deg": float(tilt.max()),
        "altitude_spread": float(np.ptp(rec.truth[tick, :, 2])),
        "gn_converged": res.converged,
        "est_ms": est_ms,
        "sim_s": sim_s,
    }


def _rotation_errors(n: int, e: np.ndarray, R: np.ndarray, res) -> dict[str, np.ndarray]:
    """Geodesic errors [rad] of ``synchronize_3d``: ``node`` (R_i^1 against R_0^T R_i over
    the localizable nodes but node 0), ``meas`` (the triangle-resolved edge rotations) and
    ``sync`` (the estimate's edge rotations), both against R_i^T R_j on the resolved edges."""
    loc = res.localizable
    others = loc & (np.arange(n) > 0)
    rel_true = np.einsum("ba,nbc->nac", R[0], R)  # R_0^T R_i
    node_err = _geodesic(np.swapaxes(res.rotations[others], 1, 2) @ rel_true[others])
    edge_true = np.swapaxes(R[e[:, 0]], 1, 2) @ R[e[:, 1]]  # R_i^T R_j
    used = res.resolved_edges & loc[e[:, 0]] & loc[e[:, 1]]
    meas_err = _geodesic(np.swapaxes(res.relative[used], 1, 2) @ edge_true[used])
    est_edge = np.swapaxes(res.rotations[e[used, 0]], 1, 2) @ res.rotations[e[used, 1]]
    sync_err = _geodesic(np.swapaxes(est_edge, 1, 2) @ edge_true[used])
    return {"node": node_err, "meas": meas_err, "sync": sync_err}


def _rms_deg(x: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(x**2)))) if len(x) else np.nan


# --------------------------------------------------------------------------------------------
# reports
# --------------------------------------------------------------------------------------------

# column, label, marker, face colour, marker size (nested sizes keep coinciding series
# visible), colour
_PLANAR_SERIES = [
    ("mse_meas", "measurements y (eq. 3.2)", "o", "none", 7, "C0"),
    ("mse_ring", "ring formula (4.5)-(4.6)", "D", "none", 10, "C1"),
    ("mse_cd", "(4.7), fundamental cycles", "o", None, 8, "C2"),
    ("mse_cd_min", "(4.7), minimum cycle basis", "s", None, 5, "C3"),
    ("mse_sync", "synchronize (certified LS)", "x", None, 7, "C4"),
    ("mse_crlb", "CRLB mean diag(B J⁺ Bᵀ)", "_", None, 14, "k"),
]
_PLANAR_EXTRA = ["node_mse_sync", "node_mse_crlb", "n_nodes", "sync_ms", "cd_ms", "sim_s"]


def _mean(rows: list[Row], key: str) -> float:
    vals = np.array([r[key] for r in rows], dtype=float)
    return float(np.nanmean(vals)) if np.isfinite(vals).any() else np.nan


def _groups(rows: list[Row], keys: list[str]) -> list[tuple[tuple, list[Row]]]:
    out: dict[tuple, list[Row]] = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return sorted(out.items(), key=lambda kv: tuple(_order(v) for v in kv[0]))


def _order(v) -> tuple:
    """Numbers before strings, each in natural order."""
    return (0, float(v), "") if isinstance(v, int | float) else (1, 0.0, str(v))


def planar_summary(rows: list[Row], keys: list[str]) -> list[Row]:
    """Per group of ``keys``: trials, mean number of cycles, the mean of every MSE series
    (the ring's over ring graphs only) and counts of certified / not-worse / connected.

    Parameters
    ----------
    rows : list of dict
        Planar trial rows (:func:`ring_trial`, :func:`random_team_trial`).
    keys : list of str
        The grouping parameters.

    Returns
    -------
    list of dict
        One summary per group, numbers before strings, each in natural order.

    Examples
    --------
    >>> planar_summary([], ["n"])
    []
    """
    out = []
    for values, sel in _groups(rows, keys):
        s: Row = dict(zip(keys, values, strict=True))
        s["trials"] = len(sel)
        s["n_cycles"] = _mean(sel, "n_cycles")
        for k in [k for k, *_ in _PLANAR_SERIES] + _PLANAR_EXTRA:
            s[k] = _mean(sel, k)
        for k in ("certified", "sync_not_worse", "connected", "cd_converged"):
            s[k] = sum(bool(r[k]) for r in sel)
        out.append(s)
    return out


def _table(summary: list[Row], columns: list[str]) -> list[str]:
    return markdown_table(columns, ([fmt(s[c], ".4g") for c in columns] for s in summary))


def _planar_report(
    name: str, title: str, keys: list[str], panel_keys: list[str]
) -> Callable[[list[Row], Path], list[Path]]:
    """The report of a planar study: a summary table per group of ``keys`` and MSE panels
    against the number of cycles, one per group of ``panel_keys``."""

    def report(rows: list[Row], out_dir: Path) -> list[Path]:
        out_dir = Path(out_dir)
        summary = planar_summary(rows, keys)
        md = write_markdown(out_dir / f"{name}.md", _planar_lines(title, keys, rows, summary))
        csv_path = write_csv(out_dir / f"{name}.csv", rows)
        return [md, csv_path, _planar_png(title, summary, panel_keys, out_dir / f"{name}.png")]

    return report


def _planar_lines(title: str, keys: list[str], rows: list[Row], summary: list[Row]) -> list[str]:
    columns = [*keys, "trials"]
    if "n_cycles" not in keys:
        columns.append("n_cycles")
    series = [k for k, *_ in _PLANAR_SERIES]
    columns += [k for k in series if np.isfinite([s[k] for s in summary]).any()]
    columns += _PLANAR_EXTRA
    columns += ["certified", "sync_not_worse", "connected"]
    return [
        f"{title} MSE per edge [rad²] (means over trials) against the number of independent "
        "cycles m - n + 1 of the mutual graph (its largest component). node_mse: "
        "orientations relative to the component's first robot against the node CRLB. "
        "sigma_deg: the simulated sensor's azimuth noise (one tick: y has variance "
        "2 sigma²). certified / sync_not_worse / connected: trial counts.",
        "",
        f"Over all {len(rows)} trials: synchronize certified on "
        f"{sum(bool(r['certified']) for r in rows)}, its (4.4) cost ≤ that of (4.7)'s "
        f"consistent angles on {sum(bool(r['sync_not_worse']) for r in rows)}, (4.7) "
        f"converged on {sum(bool(r['cd_converged']) for r in rows)}, whole team connected "
        f"on {sum(bool(r['connected']) for r in rows)}.",
        "",
        *_table(summary, columns),
    ]


def _planar_png(title: str, summary: list[Row], panel_keys: list[str], path: Path) -> Path:
    panels = _groups(summary, panel_keys)
    cols = min(2, len(panels))
    n_rows = -(-len(panels) // cols)
    fig, axes = pyplot().subplots(n_rows, cols, figsize=(6.5 * cols, 4.5 * n_rows), squeeze=False)
    for ax, (values, part) in zip(axes.ravel(), panels, strict=False):
        part = sorted(part, key=lambda s: s["n_cycles"])
        x = np.array([s["n_cycles"] for s in part])
        for key, label, marker, face, size, color in _PLANAR_SERIES:
            yv = np.array([s[key] for s in part])
            if not np.isfinite(yv).any():
                continue
            mew = 1.5 if key == "mse_crlb" else 1.0
            ax.plot(x, yv, marker, ls="", color=color, mfc=face, ms=size, mew=mew, label=label)
        ax.set_xlabel("number of independent cycles m - n + 1")
        ax.set_ylabel("mean squared error per edge [rad²]")
        what = ", ".join(f"{k} = {v}" for k, v in zip(panel_keys, values, strict=True))
        ax.set_title(f"{title} {what}", fontsize=10)
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(panels) :]:
        ax.set_visible(False)
    return save_figure(fig, path)


_QUAD_COLUMNS = [
    "n_edges",
    "n_triangles",
    "n_cycles",
    "frac_localizable",
    "rot_rms_deg",
    "rot_max_deg",
    "edge_mse_meas",
    "edge_mse_sync",
    "yaw_rms_deg_3d",
    "yaw_rms_deg_planar",
    "tilt_max_deg",
    "altitude_spread",
    "est_ms",
    "sim_s",
]
_QUAD_KEYS = ["motion", "n", "max_range", "sigma_deg"]


def quad_summary(rows: list[Row]) -> list[Row]:
    """Per (motion, n, max_range, sigma_deg): trials, how many teams were localizable, and
    the mean of every numeric column (errors over the localizable nodes and resolved edges).

    Parameters
    ----------
    rows : list of dict
        The rows of ``piovan_sim_3d`` (:func:`quad_trial`).

    Returns
    -------
    list of dict
        One summary per group, in natural order of the group values.

    Examples
    --------
    >>> quad_summary([])
    []
    """
    out = []
    for values, sel in _groups(rows, _QUAD_KEYS):
        s: Row = dict(zip(_QUAD_KEYS, values, strict=True))
        s["trials"] = len(sel)
        s["localizable"] = sum(bool(r["localizable"]) for r in sel)
        for k in _QUAD_COLUMNS:
            s[k] = _mean(sel, k)
        out.append(s)
    return out


def _quad_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """The quadrotor study's table (means per group) and a PNG per motion: edge rotation MSE
    and heading errors against the number of cycles."""
    out_dir = Path(out_dir)
    summary = quad_summary(rows)
    lines = [
        "Quadrotor teams (Piovan chapter 5), one tick after take-off, means over trials. "
        "rot_*: geodesic error of R_i^1 = R_0^T R_i from synchronize_3d over the localizable "
        "nodes; edge_mse_meas / edge_mse_sync [rad²]: squared geodesic error of the edge "
        "rotations R_i^T R_j resolved per triangle (Lemma 10 + Proposition 22) and after "
        "rotation averaging; yaw_rms_deg_3d: heading of the 3-D estimate (given node 0's "
        "attitude); yaw_rms_deg_planar: planar synchronize on the azimuths alone (assumes "
        "level bodies); tilt_max_deg: the team's largest body tilt; localizable: trials whose "
        "whole team was localizable (triangles joining every node to node 0).",
        "",
        *_table(summary, [*_QUAD_KEYS, "trials", "localizable", *_QUAD_COLUMNS]),
    ]
    md = write_markdown(out_dir / "piovan_sim_3d.md", lines)
    csv_path = write_csv(out_dir / "piovan_sim_3d.csv", rows)
    return [md, csv_path, _quad_png(rows, summary, out_dir / "piovan_sim_3d.png")]


def _quad_png(rows: list[Row], summary: list[Row], path: Path) -> Path:
    motions = sorted({r["motion"] for r in rows})
    fig, axes = pyplot().subplots(len(motions), 2, figsize=(12, 4.2 * len(motions)), squeeze=False)
    for (a1, a2), motion in zip(axes, motions, strict=True):
        for k, sig in enumerate(sorted({r["sigma_deg"] for r in rows})):
            part = sorted(
                (s for s in summary if s["motion"] == motion and s["sigma_deg"] == sig),
                key=lambda s: s["n_cycles"],
            )
            x = np.array([s["n_cycles"] for s in part])
            c = f"C{k}"
            a1.plot(x, [s["edge_mse_meas"] for s in part], "o", mfc="none", color=c, ms=8)
            a1.plot(x, [s["edge_mse_sync"] for s in part], "x", color=c, ms=7)
            a1.plot([], [], "s", color=c, label=f"σ = {sig:g}°")
            a2.plot(x, [s["yaw_rms_deg_planar"] for s in part], "o", mfc="none", color=c, ms=8)
            a2.plot(x, [s["yaw_rms_deg_3d"] for s in part], "x", color=c, ms=7)
            a2.plot([], [], "s", color=c, label=f"σ = {sig:g}°")
        _quad_axes(a1, a2, motion)
    return save_figure(fig, path)


def _quad_axes(a1, a2, motion: str) -> None:
    """Legend entries, scales and titles of one motion's two panels."""
    a1.plot([], [], "o", mfc="none", color="k", label="per triangle (before averaging)")
    a1.plot([], [], "x", color="k", label="synchronize_3d")
    a2.plot([], [], "o", mfc="none", color="k", label="planar synchronize on azimuths")
    a2.plot([], [], "x", color="k", label="synchronize_3d")
    a1.set_yscale("log")
    a1.set_xlabel("number of independent cycles m - n + 1")
    a1.set_ylabel("edge rotation MSE [rad²]")
    a1.set_title(f"{motion}: edge rotations R_i^T R_j", fontsize=10)
    a2.set_yscale("log")
    a2.set_xlabel("number of independent cycles m - n + 1")
    a2.set_ylabel("heading RMS error [deg]")
    a2.set_title(f"{motion}: headings relative to node 0", fontsize=10)
    for ax in (a1, a2):
        ax.legend(fontsize=7)


RING_KEYS = ("n", "hops", "sigma_deg")
CYCLES_KEYS = ("arena", "sigma_deg", "max_range")
SIGMAS_DEG = [1.0, 5.73]  # 5.73 deg = 0.1 rad, the synthetic Fig. 4.3's noise

register(
    Experiment(
        name=RING,
        description="Piovan Fig. 4.3 on simulated ring teams: n static e-pucks on a circle, "
        "bearing range over `hops` neighbours; ring formula, (4.7), synchronize, CRLB",
        grid={"n": [6, 8, 12, 16], "hops": [1, 2, 3], "sigma_deg": SIGMAS_DEG},
        trial=ring_trial,
        report=_planar_report(
            RING, "Ring teams (MuJoCo).", ["n", "hops", "sigma_deg"], ["sigma_deg"]
        ),
        trials=50,
        fixed={"ticks": 1},
    )
)
register(
    Experiment(
        name=CYCLES,
        description="Piovan Fig. 4.3 on simulated random teams: 10 static e-pucks in the open "
        "and pillars arenas, bearing max_range grown to grow the cycles; (4.7), synchronize, "
        "CRLB",
        grid={
            "arena": ["open", "pillars"],
            "max_range": [1.5, 2.0, 2.5, 3.0, 4.0, 6.0],
            "sigma_deg": SIGMAS_DEG,
        },
        trial=random_team_trial,
        report=_planar_report(
            CYCLES,
            "Random teams (MuJoCo).",
            ["arena", "sigma_deg", "max_range"],
            ["arena", "sigma_deg"],
        ),
        trials=30,
        fixed={"n": 10, "ticks": 1},
    )
)
register(
    Experiment(
        name=SIM3D,
        description="Piovan chapter 5 on simulated quadrotor teams (hovering or cruising at "
        "different altitudes): synchronize_3d vs true rotations, and planar synchronize",
        grid={
            "motion": ["hover", "cruise"],
            "n": [4, 6, 8],
            "max_range": [2.0, 3.0, 6.0],
            "sigma_deg": [0.5, 2.0],
        },
        trial=quad_trial,
        report=_quad_report,
        trials=20,
    )
)
