"""Kennedy et al., the 12-quadrotor variant: formations of 12 quadrotors in 4 x 4 m simulated in
MuJoCo, localized from their ray-cast bearings.

The paper (Sec. V, Fig. 5 bottom row, Table I lower half) uses recorded formations of 12
kQuadNano quadrotors of 21 cm from Kushleyev et al. (RSS 2012) with synthetic angles. Ours are
Crazyflie-sized (9.2 cm hulls, :mod:`teamloc.models`), but the formations keep the paper's
spacing: no two quadrotors closer than :data:`MIN_SPACING` = 21 cm, in 3-D or horizontally (each
takes off vertically below its slot, so slots never share a column). Six formations
(:data:`FORMATIONS`), each spanning two or more altitudes between 0.5 and 1.6 m.

One trial: the formation is turned by a random angle about z and shifted at random inside the
4 x 4 m arena (centred on the origin), each quadrotor starts on the floor below its slot with a
random heading, takes off and holds its slot (``hover`` at its altitude). With ``walls`` or
``pillars`` two random walls or two random pillar pairs (Kennedy et al. Fig. 4, the generator of
:mod:`teamloc.estimators.visibility`) stand in the arena, as tall as it, at least
:data:`OCCLUDER_CLEARANCE` from every slot. The simulator's ray-cast bearing sensor measures
azimuth and elevation in each body frame (range ``visibility`` metres, or 1.5 m with walls or
pillars; occluded by walls, pillars and the other quadrotors' hulls; angle noise ``noise``
on both). At the last tick (``duration``, the team hovering):

* global bearings in 3-D (Sec. III, d = 3): every bearing rotated into the world frame by the
  observer's TRUE attitude (the compass-and-IMU case,
  :func:`~teamloc.adapters.global_bearings_3d`), maximal rigid components
  (Theorems 2-3, :func:`~teamloc.estimators.bearing.rigid_components`) and the embedding of
  the whole team (:func:`~teamloc.estimators.bearing.global_bearing_embedding`, ``d=3``);
* relative bearings in 2-D (Sec. IV, as the paper's Table I for quadrotors): the angle at each
  quadrotor between every pair it sees, measured in its levelled frame (roll and pitch from
  the IMU; the heading cancels), embedded by triangles.

Errors are the paper's measure (Sec. V-B, :func:`~teamloc.estimators.metrics.component_error`):
each component with three or more nodes is aligned to the truth on its own (Procrustes, a
similarity) and the point distances are averaged (mm). ``error_fixed_rotation_mm`` aligns by
translation and scale only: global bearings fix the orientation too. Two-node components carry
no shape and are left out; ``node_coverage`` says how many nodes the others cover.
``nullspace_dim`` (of the whole team's problem, translations included: 4 when rigid) is
counted at the estimator's default tolerance, so it is meaningful for noise-free runs;
``rigid`` (one component holds all 12) comes from the components and holds under noise.
``n_in_range`` counts the pairs within the sensor's range, of which ``n_pairs`` were seen:
the rest were occluded by walls, pillars or the hulls of quadrotors in between (slots in a
line, such as a grid's rows, hide each other).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from teamloc.adapters import global_bearings_3d
from teamloc.estimators.bearing import (
    RigidComponent,
    global_bearing_embedding,
    relative_bearing_embedding,
    rigid_components,
)
from teamloc.estimators.metrics import align, component_error
from teamloc.estimators.visibility import random_pillars, random_walls
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import (
    draw_components,
    log_bars,
    markdown_table,
    ordered,
    pyplot,
    save_figure,
    summary_stats,
    write_markdown,
    write_table_csv,
)
from teamloc.geometry import quat_to_matrix

N_QUADS = 12
MIN_SPACING = 0.21  # m: the paper's kQuadNano diameter, kept as the minimum slot spacing
ARENA = 4.0  # m, side of the square the formation flies in (centred on the origin)
ARENA_HEIGHT = 2.0  # m: walls and pillars are this tall
EDGE_MARGIN = 0.25  # m from a slot to the arena's edge
OCCLUDER_CLEARANCE = 0.12  # m from a slot (hull centre) to a wall face or pillar: 5 cm of air
WALL_THICKNESS = 0.02  # m
SENSING_RATE = 5.0  # Hz: only the last tick is evaluated
FORMATIONS = ["grid", "ring", "two_rings", "chevron", "helix", "lattice"]
VISIBILITY = ["1.5", "2", "3", "4", "walls", "pillars"]
NOISE = ["none", "U1", "N0.5", "N0.3", "N0.1"]
NOISE_LABEL = {
    "none": "none",
    "U1": "U(-1°, 1°)",
    "N0.5": "N(0, 0.5²)",
    "N0.3": "N(0, 0.3²)",
    "N0.1": "N(0, 0.1²)",
}


def formation_slots(name: str) -> np.ndarray:
    """The 12 slots of a formation.

    ``grid`` 4 x 3 at 0.8 m, rows stepped 0.8 / 1.1 / 1.4 m; ``ring`` of radius 1.3 m,
    alternately at 0.9 and 1.3 m; ``two_rings`` an outer hexagon (1.4 m, at 0.8 m) around an
    inner one turned by 30 deg (0.7 m, at 1.5 m); ``chevron`` a V of two arms of six, 0.45 m
    apart along each arm, 35 deg off the axis, climbing 0.1 m per slot from 0.8 m; ``helix``
    one turn of radius 1.1 m from 0.5 to 1.6 m; ``lattice`` two 3 x 2 layers 1 m apart (0.8 and
    1.5 m), the upper one offset by half a cell.

    Parameters
    ----------
    name : str
        One of :data:`FORMATIONS`.

    Returns
    -------
    numpy.ndarray
        (12, 3) slots [m]: x, y centred on the origin, z the altitude.

    Raises
    ------
    ValueError
        If the formation is unknown.

    Examples
    --------
    >>> sorted(set(formation_slots("ring")[:, 2].tolist()))
    [0.9, 1.3]
    """
    if name == "grid":
        x, y = np.meshgrid([-1.2, -0.4, 0.4, 1.2], [-0.8, 0.0, 0.8])
        z = np.repeat([[0.8], [1.1], [1.4]], 4, axis=1)
        p = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    elif name == "ring":
        a = np.arange(12) * np.pi / 6
        p = np.column_stack([1.3 * np.cos(a), 1.3 * np.sin(a), np.tile([0.9, 1.3], 6)])
    elif name == "two_rings":
        a = np.arange(6) * np.pi / 3
        outer = np.column_stack([1.4 * np.cos(a), 1.4 * np.sin(a), np.full(6, 0.8)])
        b = a + np.pi / 6
        inner = np.column_stack([0.7 * np.cos(b), 0.7 * np.sin(b), np.full(6, 1.5)])
        p = np.vstack([outer, inner])
    elif name == "chevron":
        s = 0.3 + 0.45 * np.arange(6)
        a = np.deg2rad(35.0)
        arms = [np.column_stack([-s * np.cos(a), side * s * np.sin(a)]) for side in (1, -1)]
        z = np.tile(0.8 + 0.1 * np.arange(6), 2)
        p = np.column_stack([np.vstack(arms), z])
    elif name == "helix":
        a = np.arange(12) * np.pi / 6
        p = np.column_stack([1.1 * np.cos(a), 1.1 * np.sin(a), 0.5 + 0.1 * np.arange(12)])
    elif name == "lattice":
        x, y = np.meshgrid([-1.0, 0.0, 1.0], [-0.5, 0.5])
        low = np.column_stack([x.ravel(), y.ravel(), np.full(6, 0.8)])
        high = low + [0.5, 0.5, 0.7]
        p = np.vstack([low, high])
    else:
        raise ValueError(f"unknown formation {name!r}; known: {', '.join(FORMATIONS)}")
    p = p.astype(float)
    p[:, :2] -= p[:, :2].mean(axis=0)
    return p


def _segment_distance(points: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """(P, W) distance from points (P, 2) to wall centre lines (W, 4)."""
    a, b = walls[None, :, :2], walls[None, :, 2:]
    ab = b - a
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    return np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=-1)


def draw_scene(
    name: str, visibility: str, rng: np.random.Generator, max_tries: int = 1000
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The scene of one trial (module docstring): the formation turned and shifted at random,
    random headings, and the occluders, clear of every slot.

    Parameters
    ----------
    name : str
        The formation.
    visibility : str
        A range in metres, ``"walls"`` or ``"pillars"``.
    rng : numpy.random.Generator
        The scene's random stream.
    max_tries : int, default 1000
        Draws before giving up.

    Returns
    -------
    slots : numpy.ndarray
        (12, 3) positions in the world frame (arena centred on the origin).
    yaw : numpy.ndarray
        (12,) headings [rad].
    walls : numpy.ndarray
        (k, 4) wall segments.
    pillars : numpy.ndarray
        (k, 3) pillars ``x, y, radius``.

    Raises
    ------
    ValueError
        If no placement clear of the occluders is found.

    Examples
    --------
    >>> slots, yaw, walls, pillars = draw_scene("grid", "walls", np.random.default_rng(0))
    >>> slots.shape, walls.shape
    ((12, 3), (2, 4))
    """
    slots = formation_slots(name)
    room = ARENA / 2 - EDGE_MARGIN
    for _ in range(max_tries):
        a = rng.uniform(-np.pi, np.pi)
        c, s = np.cos(a), np.sin(a)
        xy = slots[:, :2] @ np.array([[c, s], [-s, c]])
        free = np.maximum(room - np.abs(xy).max(axis=0), 0.0)
        xy = xy + rng.uniform(-free, free)
        walls, pillars = np.zeros((0, 4)), np.zeros((0, 3))
        # The paper's occluders, drawn in its 4 x 4 m square, then centred like the arena.
        if visibility == "walls":
            walls = random_walls(rng, 2, ARENA) - ARENA / 2
        elif visibility == "pillars":
            pillars = random_pillars(rng, 2, ARENA)
            pillars[:, :2] -= ARENA / 2
        if np.all(np.abs(xy) <= room):
            d_wall = _segment_distance(xy, walls) - WALL_THICKNESS / 2
            d_pillar = np.linalg.norm(xy[:, None] - pillars[None, :, :2], axis=2) - pillars[:, 2]
            if np.all(d_wall >= OCCLUDER_CLEARANCE) and np.all(d_pillar >= OCCLUDER_CLEARANCE):
                yaw = rng.uniform(-np.pi, np.pi, N_QUADS)
                return np.column_stack([xy, slots[:, 2]]), yaw, walls, pillars
    raise ValueError(f"could not place formation {name!r} clear of the {visibility} occluders")


def _sensor_noise(noise: str) -> dict[str, Any]:
    if noise == "none":
        return {"kind": "none"}
    if noise == "U1":
        return {"kind": "uniform", "half_width_deg": 1.0}
    if noise.startswith("N"):
        try:
            return {"kind": "gaussian", "std_deg": float(noise[1:])}
        except ValueError:
            pass
    raise ValueError(f"noise must be 'none', 'U1' or 'N<sigma in degrees>', got {noise!r}")


def bearing_range(visibility: str, occluded_range: float) -> float:
    """The sensor range of a visibility label.

    Parameters
    ----------
    visibility : str
        A range in metres, ``"walls"`` or ``"pillars"``.
    occluded_range : float
        The range with walls or pillars [m].

    Returns
    -------
    float
        The range [m].

    Raises
    ------
    ValueError
        If ``visibility`` is neither a number nor ``"walls"`` / ``"pillars"``.

    Examples
    --------
    >>> bearing_range("2", 1.5), bearing_range("walls", 1.5)
    (2.0, 1.5)
    """
    if visibility in ("walls", "pillars"):
        return occluded_range
    try:
        return float(visibility)
    except ValueError:
        raise ValueError(
            f"visibility must be a range in metres or 'walls'/'pillars', got {visibility!r}"
        ) from None


def scenario(
    slots: np.ndarray,
    yaw: np.ndarray,
    walls: np.ndarray,
    pillars: np.ndarray,
    max_range: float,
    noise: str,
    duration: float,
    seed: int,
) -> dict[str, Any]:
    """The scenario of one trial: 12 quadrotors taking off below their slots and hovering at
    their altitudes; bearings only (no ranges, landmarks or odometry).

    Parameters
    ----------
    slots, yaw, walls, pillars : numpy.ndarray
        The scene (:func:`draw_scene`).
    max_range : float
        Bearing sensor range [m].
    noise : str
        ``"none"``, ``"U1"`` or ``"N<sigma in degrees>"`` (on azimuth and elevation).
    duration : float
        Simulated time [s].
    seed : int
        The simulator's seed.

    Returns
    -------
    dict
        A scenario for :class:`~teamloc.sim.world.World`.

    Raises
    ------
    ValueError
        On an unknown noise level.

    Examples
    --------
    >>> sc = scenario(*draw_scene("ring", "2", np.random.default_rng(0)), 2.0, "U1", 5.0, 1)
    >>> len(sc["robots"]), sc["sensors"]["bearing"]["noise"]["kind"]
    (12, 'uniform')
    """
    extent = max(
        ARENA / 2,
        float(np.abs(walls).max(initial=0.0)) + 0.05,
        float((np.abs(pillars[:, :2]) + pillars[:, 2:3]).max(initial=0.0)) + 0.05,
    )
    return {
        "name": "kennedy-quadrotors",
        "seed": seed,
        "duration": duration,
        "sensing_rate": SENSING_RATE,
        "arena": {
            "kind": "walls" if len(walls) else ("pillars" if len(pillars) else "open"),
            "size": [2 * extent, 2 * extent],
            "height": ARENA_HEIGHT,
            "walls": walls.tolist(),
            "pillars": pillars.tolist(),
            "wall_thickness": WALL_THICKNESS,
        },
        "robots": [
            {
                "kind": "quadrotor",
                "name": f"quad{k}",
                "poses": [[float(x), float(y), float(h)]],
                "motion": "hover",
                "altitude": float(z),
            }
            for k, ((x, y, z), h) in enumerate(zip(slots, yaw, strict=True))
        ],
        "sensors": {
            "bearing": {"max_range": max_range, "noise": _sensor_noise(noise)},
            "range": {"enabled": False},
            "landmark_bearing": {"enabled": False},
            "quad_odometry": {"enabled": False},
        },
    }


def simulate_trial(
    seed: int, formation_name: str, visibility: str, noise: str, duration: float, max_range: float
):
    """The trial's scene and simulated run.

    Parameters
    ----------
    seed : int
        The trial's seed (scene and simulator streams).
    formation_name, visibility, noise : str
        As :func:`quadrotors_trial`.
    duration : float
        Simulated time [s].
    max_range : float
        Bearing sensor range [m].

    Returns
    -------
    tuple
        ``(rec, walls, pillars)``, deterministic in ``seed``.

    Examples
    --------
    >>> rec, walls, pillars = simulate_trial(1, "grid", "walls", "none", 5.0, 1.5)
    ... # doctest: +SKIP
    """
    from teamloc.sim.world import World  # MuJoCo only where a trial simulates

    scene_seq, sim_seq = np.random.SeedSequence(seed).spawn(2)
    slots, yaw, walls, pillars = draw_scene(
        formation_name, visibility, np.random.default_rng(scene_seq)
    )
    sim_seed = int(sim_seq.generate_state(1, np.uint64)[0])
    sc = scenario(slots, yaw, walls, pillars, max_range, noise, duration, sim_seed)
    return World(sc).run(), walls, pillars


def _shape_error(comps: list, truth: np.ndarray, rotation: bool = True) -> float:
    """Mean point distance (mm) over the components of three or more nodes (NaN if none)."""
    big = [c for c in comps if len(c.nodes) >= 3]
    if not big:
        return float("nan")
    return 1000 * component_error(big, truth, rotation=rotation).mean


def level_angles(n: int, edges: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Relative bearings in the levelled frames, from world-frame directions.

    Azimuths are taken in the world frame; their difference does not depend on the observer's
    heading, so the angles are those measured in its levelled frame (roll and pitch removed).

    Parameters
    ----------
    n : int
        Number of robots.
    edges : numpy.ndarray
        (m, 2) (observer, target), one per ordered pair.
    directions : numpy.ndarray
        (m, 3) world-frame unit vectors from observer to target.

    Returns
    -------
    numpy.ndarray
        (r, 4) rows ``(i, j, k, theta)``: the counter-clockwise angle at ``i`` from the
        horizontal projection of the direction to ``j`` to that of ``k``, in [0, 2 pi), for
        every observer and pair ``j < k`` it saw (the input of
        :func:`~teamloc.estimators.bearing.relative_bearing_embedding`).

    Examples
    --------
    >>> d = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.5]])
    >>> np.round(level_angles(3, np.array([[0, 1], [0, 2]]), d), 4).tolist()
    [[0.0, 1.0, 2.0, 1.5708]]
    """
    az = np.full((n, n), np.nan)
    az[edges[:, 0], edges[:, 1]] = np.arctan2(directions[:, 1], directions[:, 0])
    seen = np.isfinite(az)
    upper = np.arange(n)[:, None] < np.arange(n)[None, :]
    i, j, k = np.nonzero(seen[:, :, None] & seen[:, None, :] & upper[None])
    return np.column_stack([i, j, k, np.mod(az[i, k] - az[i, j], 2 * np.pi)])


def evaluate(rec, tick: int, max_range: float) -> tuple[Row, list[RigidComponent], np.ndarray]:
    """The statistics of one tick (module docstring), its rigid components and edges.

    Parameters
    ----------
    rec : Recording
        The simulated run.
    tick : int
        The tick evaluated.
    max_range : float
        The sensor's range, to count the pairs in range (``n_in_range``) that walls, pillars
        or hulls occluded.

    Returns
    -------
    row : dict
        Pair counts, tilt, rigidity, components, coverage, null-space dimension and errors of
        the global (3-D) and relative (2-D) problems.
    components : list of RigidComponent
        The global problem's maximal rigid components.
    edges : numpy.ndarray
        (m, 2) its (observer, target) pairs.

    Examples
    --------
    >>> row, comps, edges = evaluate(rec, rec.n_ticks - 1, 1.5)  # doctest: +SKIP
    """
    n = rec.n_robots
    truth = rec.truth[tick, :, :3].astype(float)
    quat = rec.truth[tick, :, 3:7].astype(float)
    rot = quat_to_matrix(quat)
    edges, dirs = global_bearings_3d(rec, tick)
    gap = np.linalg.norm(truth[:, None] - truth[None], axis=2)[np.triu_indices(n, 1)]
    row: Row = {
        "n_in_range": int(np.count_nonzero(gap <= max_range)),
        "n_bearings": len(edges),
        "n_pairs": len({(min(a, b), max(a, b)) for a, b in edges.tolist()}),
        "max_tilt_deg": float(np.degrees(np.arccos(np.clip(rot[:, 2, 2], -1, 1))).max()),
        "rigid": False,
        "n_components": 0,
        "largest_component": 0,
        "n_nontrivial": 0,
        "node_coverage": 0.0,
        "nullspace_dim": 0,
        "error_mm": float("nan"),
        "error_fixed_rotation_mm": float("nan"),
        "embedding_error_mm": float("nan"),
        "rel_error_mm": float("nan"),
        "rel_proportion_triangular": 0.0,
        "rel_node_coverage": 0.0,
    }
    if len(edges) == 0:
        return row, [], edges
    comps = rigid_components(n, edges, dirs)
    big = [c for c in comps if len(c.nodes) >= 3]
    covered = np.unique(np.concatenate([c.nodes for c in big])) if big else np.zeros(0)
    emb = global_bearing_embedding(n, edges, dirs, d=3)
    rigid = len(comps) == 1 and len(comps[0].nodes) == n
    row.update(
        rigid=rigid,
        n_components=len(comps),
        largest_component=max(len(c.nodes) for c in comps),
        n_nontrivial=len(big),
        node_coverage=len(covered) / n,
        nullspace_dim=emb.nullspace_dim,
        error_mm=_shape_error(comps, truth),
        error_fixed_rotation_mm=_shape_error(comps, truth, rotation=False),
    )
    if rigid:
        row["embedding_error_mm"] = 1000 * float(np.mean(align(emb.positions, truth).residuals))
    angles = level_angles(n, edges, dirs)
    if len(angles):
        rel = relative_bearing_embedding(n, angles)
        row["rel_proportion_triangular"] = rel.proportion_triangular
        if rel.components:
            row["rel_error_mm"] = 1000 * component_error(rel.components, truth[:, :2]).mean
            nodes = np.unique(np.concatenate([c.nodes for c in rel.components]))
            row["rel_node_coverage"] = len(nodes) / n
    return row, comps, edges


def quadrotors_trial(
    seed: int,
    formation: str,
    visibility: str,
    noise: str,
    duration: float = 5.0,
    occluded_range: float = 1.5,
) -> Row:
    """One trial (module docstring): simulate, then evaluate the last tick.

    Parameters
    ----------
    seed : int
        The trial's seed.
    formation : str
        One of :data:`FORMATIONS`.
    visibility : str
        A range in metres, ``"walls"`` or ``"pillars"``.
    noise : str
        ``"none"``, ``"U1"`` or ``"N<sigma in degrees>"``.
    duration : float, default 5.0
        Simulated time [s] (the team hovers at the end).
    occluded_range : float, default 1.5
        Sensor range with walls or pillars [m].

    Returns
    -------
    dict
        ``seed`` and the row of :func:`evaluate`.

    Raises
    ------
    ValueError
        On an unknown formation, visibility model or noise level.

    Examples
    --------
    >>> quadrotors_trial(1, "grid", "2", "none")["n_components"]  # doctest: +SKIP
    1
    """
    max_range = bearing_range(visibility, occluded_range)
    rec, _, _ = simulate_trial(seed, formation, visibility, noise, duration, max_range)
    row, _, _ = evaluate(rec, rec.n_ticks - 1, max_range)
    return {"seed": seed, **row}


def _label(v: str) -> str:
    return v if v in ("walls", "pillars") else f"{v} m"


def _cell(values) -> str:
    m, sd, med, k = summary_stats(values)
    if not k:
        return "–"
    return f"{m:.3g} ± {sd:.2g} ({med:.3g})"


def _select(rows: list[Row], **kw) -> list[Row]:
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def quadrotors_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """The quadrotor variant's tables and figures.

    Parameters
    ----------
    rows : list of dict
        The run's rows (:func:`quadrotors_trial`).
    out_dir : Path
        Where to write.

    Returns
    -------
    list of Path
        ``kennedy_quadrotors.md`` (global bearings in 3-D; relative bearings in 2-D as the
        paper's Table I for quadrotors; structure per formation), a CSV of the cells, and two
        PNGs: the errors, and the rigid components of one trial per visibility model (Fig. 5
        bottom row).

    Examples
    --------
    >>> paths = quadrotors_report(rows, Path("runs/kq"))  # doctest: +SKIP
    """
    out_dir = Path(out_dir)
    vis = ordered((r["visibility"] for r in rows), VISIBILITY)
    noises = ordered((r["noise"] for r in rows), NOISE)
    forms = ordered((r["formation"] for r in rows), FORMATIONS)
    lines = _global_lines(rows, vis, noises) + [""] + _relative_lines(rows, vis, noises)
    lines += [""] + _structure_lines(rows, vis, forms)
    md = write_markdown(out_dir / "kennedy_quadrotors.md", lines)
    csv_path = _cells_csv(rows, forms, vis, noises, out_dir / "kennedy_quadrotors.csv")
    return [md, csv_path, _errors_png(rows, vis, noises, out_dir), _components_png(rows, out_dir)]


def _noise_rows(rows, vis, noises, key) -> list[list[str]]:
    return [
        [NOISE_LABEL.get(z, z)]
        + [_cell([r[key] for r in _select(rows, visibility=v, noise=z)]) for v in vis]
        for z in noises
    ]


def _global_lines(rows: list[Row], vis: list[str], noises: list[str]) -> list[str]:
    table = _noise_rows(rows, vis, noises, "error_mm")
    for name, key in (
        ("whole team rigid", "rigid"),
        ("nodes in components of ≥ 3", "node_coverage"),
    ):
        values = [np.mean([float(r[key]) for r in _select(rows, visibility=v)]) for v in vis]
        table.append([name] + [f"{x:.3f}" for x in values])
    occluded = [
        1
        - sum(r["n_pairs"] for r in _select(rows, visibility=v))
        / max(1, sum(r["n_in_range"] for r in _select(rows, visibility=v)))
        for v in vis
    ]
    table.append(
        ["pairs in range occluded (walls, pillars, hulls)"] + [f"{o:.3f}" for o in occluded]
    )
    return [
        "### Global bearings in 3-D (true attitude), maximal rigid components",
        "",
        "Reconstruction error (mm, mean ± std (median) over trials, all formations) of the "
        "rigid components with three or more nodes, each aligned to the truth by a similarity.",
        "",
        *markdown_table(["noise"] + [_label(v) for v in vis], table),
    ]


def _relative_lines(rows: list[Row], vis: list[str], noises: list[str]) -> list[str]:
    table = _noise_rows(rows, vis, noises, "rel_error_mm")
    prop = [
        np.mean([r["rel_proportion_triangular"] for r in _select(rows, visibility=v)]) for v in vis
    ]
    table.append(["proportion triangular"] + [f"{x:.3f}" for x in prop])
    return [
        "### Relative bearings in 2-D (levelled frames), triangle components",
        "",
        "As Kennedy et al. Table I for quadrotors: error (mm) of the triangle-constrained "
        "components in the horizontal plane after a similarity alignment; last row: the "
        "proportion of angle constraints in triangles.",
        "",
        *markdown_table(["noise"] + [_label(v) for v in vis], table),
    ]


def _structure_lines(rows: list[Row], vis: list[str], forms: list[str]) -> list[str]:
    table = []
    for f in forms:
        cells = []
        for v in vis:
            rs = _select(rows, formation=f, visibility=v)
            cells.append(
                f"{np.mean([float(r['rigid']) for r in rs]):.2f} / "
                f"{np.mean([r['largest_component'] for r in rs]):.1f}"
                if rs
                else "–"
            )
        table.append([f] + cells)
    return [
        "### Structure per formation (global bearings; all noise levels)",
        "",
        "Fraction of trials where the whole team is one rigid component / mean size of the "
        "largest component.",
        "",
        *markdown_table(["formation"] + [_label(v) for v in vis], table),
    ]


def _cells_csv(rows, forms, vis, noises, path: Path) -> Path:
    """Per (formation, visibility, noise): trials, rigid / coverage means, error statistics."""
    header = ["formation", "visibility", "noise", "trials", "rigid", "node_coverage"]
    header += [f"{k}_{s}" for k in ("error_mm", "rel_error_mm") for s in ("mean", "std", "median")]
    header += ["rel_proportion_triangular"]
    lines = []
    for f in forms:
        for v in vis:
            for z in noises:
                rs = _select(rows, formation=f, visibility=v, noise=z)
                if not rs:
                    continue
                stats = [
                    f"{x:.6g}"
                    for k in ("error_mm", "rel_error_mm")
                    for x in summary_stats([r[k] for r in rs])[:3]
                ]
                means = [
                    f"{np.mean([float(r[k]) for r in rs]):.6g}" for k in ("rigid", "node_coverage")
                ]
                prop = f"{np.mean([r['rel_proportion_triangular'] for r in rs]):.6g}"
                lines.append([f, v, z, len(rs), *means, *stats, prop])
    return write_table_csv(path, header, lines)


def _errors_png(rows: list[Row], vis: list[str], noises: list[str], out_dir: Path) -> Path:
    noisy = [z for z in noises if z != "none"]
    fig, axes = pyplot().subplots(1, 2, figsize=(12, 4.2), sharey=True)
    x = np.arange(len(vis))
    width = 0.8 / max(len(noisy), 1)
    for ax, key, title in (
        (axes[0], "error_mm", "global bearings, 3-D (true attitude)"),
        (axes[1], "rel_error_mm", "relative bearings, 2-D (levelled)"),
    ):
        for q, z in enumerate(noisy):
            stats = [
                summary_stats([r[key] for r in _select(rows, visibility=v, noise=z)]) for v in vis
            ]
            log_bars(
                ax, x + (q - (len(noisy) - 1) / 2) * width, stats, width, NOISE_LABEL.get(z, z)
            )
        ax.set_yscale("log")
        ax.set_xticks(x, [_label(v) for v in vis])
        ax.set_title(title, fontsize=10)
    axes[0].set_ylabel("reconstruction error (mm)")
    axes[0].legend(fontsize=8)
    fig.suptitle(
        "12 simulated quadrotors in formation, 4 x 4 m: mean ± std over trials; ticks: median",
        fontsize=11,
    )
    return save_figure(fig, out_dir / "kennedy_quadrotors_errors.png")


def _components_png(rows: list[Row], out_dir: Path) -> Path:
    """Fig. 5 bottom row: one trial per visibility model (1.5 m, walls, pillars, or the first
    three run) of the formation with the most components on average (the least trivial
    picture), with the quietest noise run, re-simulated from its seed; altitude as colour."""
    quiet = ordered((r["noise"] for r in rows), NOISE)[0]
    form = max(
        ordered((r["formation"] for r in rows), FORMATIONS),
        key=lambda f: np.mean([r["n_components"] for r in rows if r["formation"] == f]),
    )
    wanted = [v for v in ("1.5", "walls", "pillars") if any(r["visibility"] == v for r in rows)]
    panels = []
    for v in wanted or ordered((r["visibility"] for r in rows), VISIBILITY)[:3]:
        cand = _select(rows, visibility=v, noise=quiet, formation=form)
        if cand:
            panels.append(min(cand, key=lambda r: r["trial"]))
    fig, axes = pyplot().subplots(
        1, max(len(panels), 1), figsize=(4.6 * max(len(panels), 1), 4.6), squeeze=False
    )
    for ax, r in zip(axes[0], panels, strict=False):
        _components_panel(fig, ax, r)
    fig.suptitle(
        "Maximal rigid components of 12 hovering quadrotors, 3-D global bearings (top view; "
        "grey: two-node components)",
        fontsize=10,
    )
    return save_figure(fig, out_dir / "kennedy_quadrotors_components.png")


def _components_panel(fig, ax, r: Row) -> None:
    """Re-simulate a row's trial and draw its last tick's components."""
    max_range = bearing_range(r["visibility"], float(r["occluded_range"]))
    rec, walls, pillars = simulate_trial(
        int(r["seed"]), r["formation"], r["visibility"], r["noise"], float(r["duration"]), max_range
    )
    tick = rec.n_ticks - 1
    _, comps, edges = evaluate(rec, tick, max_range)
    p = rec.truth[tick, :, :3]
    dots = draw_components(ax, p, edges, comps, walls, pillars, node_values=p[:, 2])
    half = ARENA / 2
    ax.set_xlim(-half - 0.1, half + 0.1)
    ax.set_ylim(-half - 0.1, half + 0.1)
    ax.set_aspect("equal")
    ax.set_title(
        f"{r['formation']}, {_label(r['visibility'])}: {len(comps)} component(s)", fontsize=10
    )
    fig.colorbar(dots, ax=ax, shrink=0.7, label="altitude (m)")


register(
    Experiment(
        name="kennedy_quadrotors",
        description="Kennedy et al., 12-quadrotor variant: six formations of 12 Crazyflie-sized "
        "quadrotors (>= 21 cm apart) hovering at several altitudes in 4 x 4 m, simulated in "
        "MuJoCo; 3-D global bearings (true attitude) -> rigid components and embedding, and "
        "2-D relative-bearing triangles, per visibility model and angle noise",
        grid={"formation": FORMATIONS, "visibility": VISIBILITY, "noise": NOISE},
        trial=quadrotors_trial,
        report=quadrotors_report,
        trials=10,
        fixed={"duration": 5.0, "occluded_range": 1.5},
    )
)
