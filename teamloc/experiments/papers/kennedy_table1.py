"""Kennedy et al., "Identifying maximal rigid components in bearing-based localization":
Table I (relative bearings, synthetic nodes) and Fig. 5 (rigid components, global bearings).

``kennedy_table1``: 20 random nodes in a 4 x 4 m square; visibility by range 1.5, 2, 3 or 4 m,
or two random walls, or two pairs of random pillars (both with a 1.5 m range, as the paper's
Fig. 5 caption states for those models); every node measures the angle between every pair of
nodes it sees, each angle with independent noise U(-1, 1) deg, N(0, 0.5^2), N(0, 0.3^2) or
N(0, 0.1^2) deg (the paper's text says "uniform between 0 and 1 degree"; the issue asks for
U(-1, 1), which is what is used). Per trial: relative-bearing embedding of every triangulated
component, each aligned to the truth by a similarity (Procrustes), mean point distance in mm
over those components' nodes, and the proportion of angle measurements in triangles.

``kennedy_fig5``: one noise-free global-bearing configuration per visibility model (1.5 m
range, plus walls or pillars), its maximal rigid components coloured.

Visibility comes from a backend (:mod:`teamloc.experiments.visibility`), selected with the
``visibility_backend`` parameter: ``"geometry"`` (default, the paper's point nodes),
``"geometry_bodies"`` (every node an occluding e-puck body) or ``"mujoco"`` (the layout built
as a MuJoCo arena and measured with the simulator's ray-cast bearing sensor). Body backends
draw their layouts with room for the robots, so the ``"geometry"`` results are unchanged by
them; ``kennedy_table1_backends`` runs ``"mujoco"`` and ``"geometry_bodies"`` on every layout
and reports whether they agree.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from teamloc.estimators.bearing import relative_bearing_embedding, rigid_components
from teamloc.estimators.metrics import component_error
from teamloc.estimators.visibility import VisibilityLayout, random_layout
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
from teamloc.experiments.visibility import body_room, has_bodies, make_layout, visible

VISIBILITY = ["1.5", "2", "3", "4", "walls", "pillars"]
NOISE = ["U1", "N0.5", "N0.3", "N0.1"]
NOISE_LABEL = {
    "U1": "U(-1°, 1°)",
    "N0.5": "N(0, 0.5²)",
    "N0.3": "N(0, 0.3²)",
    "N0.1": "N(0, 0.1²)",
}


def all_pair_angles(positions: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
    """Every relative bearing of a scene: the angle at each node between two nodes it sees.

    Vectorised per neighbourhood size (memory ``O(sum deg^2)``).

    Parameters
    ----------
    positions : numpy.ndarray
        (n, 2) node positions.
    adjacency : numpy.ndarray
        (n, n) bool: who sees whom.

    Returns
    -------
    numpy.ndarray
        (r, 4) rows ``(i, j, k, theta)``, ``j < k`` both seen by ``i``: the counter-clockwise
        angle at ``i`` from ``j`` to ``k``, in [0, 2 pi).

    Examples
    --------
    >>> p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    >>> rows = all_pair_angles(p, ~np.eye(3, dtype=bool))
    >>> np.round(rows[0], 4).tolist()
    [0.0, 1.0, 2.0, 1.5708]
    """
    src, dst = np.nonzero(adjacency)  # row-major: grouped by src, dst ascending
    deg = np.bincount(src, minlength=len(positions))
    start = np.r_[0, np.cumsum(deg)[:-1]]
    parts = []
    for d in np.unique(deg[deg >= 2]):
        nodes = np.flatnonzero(deg == d)
        a, b = np.triu_indices(d, 1)
        i = np.repeat(nodes, len(a))
        j = dst[(start[nodes][:, None] + a).ravel()]
        k = dst[(start[nodes][:, None] + b).ravel()]
        parts.append(np.c_[i, j, k])
    if not parts:
        return np.zeros((0, 4))
    i, j, k = np.concatenate(parts).T
    u, v = positions[j] - positions[i], positions[k] - positions[i]
    th = np.arctan2(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], (u * v).sum(1))
    return np.c_[i, j, k, np.mod(th, 2 * np.pi)]


def angle_noise(noise: str, rng: np.random.Generator, size: int) -> np.ndarray:
    """Angle noise of a Table I level.

    Parameters
    ----------
    noise : str
        ``"U1"`` (uniform in [-1, 1] deg) or ``"N<sigma>"`` (Gaussian, sigma in degrees).
    rng : numpy.random.Generator
        The noise stream.
    size : int
        Number of angles.

    Returns
    -------
    numpy.ndarray
        (size,) noise [rad].

    Raises
    ------
    ValueError
        If ``noise`` is not ``"U1"`` or ``"N<sigma>"`` with ``sigma >= 0``.

    Examples
    --------
    >>> angle_noise("N0", np.random.default_rng(0), 2).tolist()
    [0.0, 0.0]
    """
    if noise == "U1":
        return np.deg2rad(rng.uniform(-1.0, 1.0, size))
    if noise.startswith("N"):
        try:
            sigma = float(noise[1:])
        except ValueError:
            sigma = -1.0
        if sigma >= 0:
            return np.deg2rad(rng.normal(0.0, sigma, size))
    raise ValueError(f"noise must be 'U1' or 'N<sigma in degrees>', got {noise!r}")


def table1_trial(
    seed: int,
    visibility: str,
    noise: str,
    visibility_backend: str = "geometry",
    n_nodes: int = 20,
    arena: float = 4.0,
    occluded_range: float = 1.5,
) -> Row:
    """One Table I trial (module docstring): a random layout, its visibility, the noisy
    relative bearings embedded by triangles.

    Parameters
    ----------
    seed : int
        The trial's seed (layout and noise streams).
    visibility : str
        A range in metres, ``"walls"`` or ``"pillars"``.
    noise : str
        Angle noise level (:func:`angle_noise`).
    visibility_backend : str, default "geometry"
        Who-sees-whom backend (:mod:`teamloc.experiments.visibility`).
    n_nodes : int, default 20
        Number of nodes.
    arena : float, default 4.0
        Side of the square [m].
    occluded_range : float, default 1.5
        Sensing range with walls or pillars [m].

    Returns
    -------
    dict
        The row of :func:`table1_row`.

    Raises
    ------
    ValueError
        On an unknown visibility model, noise level or backend.

    Examples
    --------
    >>> table1_trial(1, "2", "N0.1")["n_angles"] > 0
    True
    """
    layout_seq, noise_seq = np.random.SeedSequence(seed).spawn(2)
    layout = make_layout(
        visibility,
        np.random.default_rng(layout_seq),
        n_nodes,
        arena,
        occluded_range,
        bodies=has_bodies(visibility_backend),
    )
    adj = visible(layout, visibility_backend)
    return table1_row(layout.positions, adj, noise, np.random.default_rng(noise_seq))


def table1_row(
    positions: np.ndarray, adjacency: np.ndarray, noise: str, rng: np.random.Generator
) -> Row:
    """Table I statistics of one scene: every angle at every node between the pairs it sees,
    noisy by ``noise``, embedded by triangles (Sec. IV) and compared with ``positions`` after a
    similarity alignment per component (Sec. V-B).

    Parameters
    ----------
    positions : numpy.ndarray
        (n, 2) true node positions.
    adjacency : numpy.ndarray
        (n, n) bool visibility.
    noise : str
        Angle noise level (:func:`angle_noise`).
    rng : numpy.random.Generator
        The noise stream.

    Returns
    -------
    dict
        ``n_visible_pairs``, ``n_angles``, ``error_mm`` / ``error_rms_mm`` (mean / RMS point
        distance over the components' nodes, NaN without components), the proportions of
        angles in triangles (``proportion_triangular``, ``proportion_measured_triangles``),
        ``n_components``, ``n_nodes_embedded``, ``n_extended``.

    Examples
    --------
    >>> p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    >>> row = table1_row(p, ~np.eye(3, dtype=bool), "N0", np.random.default_rng(0))
    >>> row["n_components"], row["error_mm"] < 1e-6
    (1, True)
    """
    n_nodes = len(positions)
    rows = all_pair_angles(positions, adjacency)
    row: Row = {
        "n_visible_pairs": int(np.count_nonzero(np.triu(adjacency, 1))),
        "n_angles": len(rows),
        "error_mm": float("nan"),
        "error_rms_mm": float("nan"),
        "proportion_triangular": 0.0,
        "proportion_measured_triangles": 0.0,
        "n_components": 0,
        "n_nodes_embedded": 0,
        "n_extended": 0,
    }
    if len(rows) == 0:
        return row
    rows[:, 3] = np.mod(rows[:, 3] + angle_noise(noise, rng, len(rows)), 2 * np.pi)
    res = relative_bearing_embedding(n_nodes, rows)
    row["proportion_triangular"] = res.proportion_triangular
    row["proportion_measured_triangles"] = res.proportion_measured_triangles
    if res.components:
        err = component_error(res.components, positions)
        row.update(
            error_mm=1000 * err.mean,
            error_rms_mm=1000 * err.rms,
            n_components=len(res.components),
            n_nodes_embedded=len(np.unique(np.concatenate([c.nodes for c in res.components]))),
            n_extended=sum(c.n_extended for c in res.components),
        )
    return row


def _levels(rows: list[Row]) -> tuple[list[str], list[str]]:
    """The visibility models and noise levels present, in the paper's order."""
    vis = ordered((r["visibility"] for r in rows), VISIBILITY)
    return vis, ordered((r["noise"] for r in rows), NOISE)


def _label(v: str) -> str:
    return v if v in ("walls", "pillars") else f"{v} m"


def table1_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Table I as markdown and CSV (columns: visibility; rows: noise; last row: proportion
    triangular) and a PNG of the errors.

    Parameters
    ----------
    rows : list of dict
        The run's rows (grid parameters, trial index, :func:`table1_row`).
    out_dir : Path
        Where to write.

    Returns
    -------
    list of Path
        ``kennedy_table1.md``, ``.csv`` and ``.png``.

    Examples
    --------
    >>> paths = table1_report(rows, Path("runs/k1"))  # doctest: +SKIP
    """
    out_dir = Path(out_dir)
    vis, noises = _levels(rows)
    cell = {
        (v, z): summary_stats(
            [r["error_mm"] for r in rows if r["visibility"] == v and r["noise"] == z]
        )
        for v in vis
        for z in noises
    }
    prop = {
        v: summary_stats([r["proportion_triangular"] for r in rows if r["visibility"] == v])
        for v in vis
    }
    md = write_markdown(out_dir / "kennedy_table1.md", _table1_lines(vis, noises, cell, prop))
    csv_path = write_table_csv(
        out_dir / "kennedy_table1.csv",
        [
            "visibility",
            "noise",
            "error_mm_mean",
            "error_mm_std",
            "error_mm_median",
            "trials_with_components",
            "proportion_triangular",
        ],
        (
            [v, z, f"{m:.6g}", f"{sd:.6g}", f"{med:.6g}", k, f"{prop[v][0]:.6g}"]
            for v in vis
            for z in noises
            for m, sd, med, k in [cell[v, z]]
        ),
    )
    return [md, csv_path, _table1_png(vis, noises, cell, out_dir / "kennedy_table1.png")]


def _table1_lines(vis: list[str], noises: list[str], cell: dict, prop: dict) -> list[str]:
    rows = [
        [NOISE_LABEL.get(z, z)]
        + [f"{cell[v, z][0]:.2f} ± {cell[v, z][1]:.2f} ({cell[v, z][2]:.2f})" for v in vis]
        for z in noises
    ]
    rows.append(["proportion triangular"] + [f"{prop[v][0]:.3f}" for v in vis])
    return [
        "Reconstruction error (mm, mean ± std over trials) of the triangle-constrained "
        "components after similarity alignment; last row: proportion of angle constraints in "
        "triangles. In brackets: the median. The spread is heavy-tailed: a weakly rigid "
        "component (a long strip of triangles) has a low-cost bending mode, and the "
        "least-squares optimum of eq. 26 under noise bends it.",
        "",
        *markdown_table(["noise"] + [_label(v) for v in vis], rows),
    ]


def _table1_png(vis: list[str], noises: list[str], cell: dict, path: Path) -> Path:
    fig, ax = pyplot().subplots(figsize=(8, 4))
    width = 0.8 / max(len(noises), 1)
    x = np.arange(len(vis))
    for q, z in enumerate(noises):
        xq = x + (q - (len(noises) - 1) / 2) * width
        log_bars(ax, xq, [cell[v, z] for v in vis], width, NOISE_LABEL.get(z, z))
    ax.set_yscale("log")
    ax.set_xticks(x, [_label(v) for v in vis])
    ax.set_ylabel("reconstruction error (mm)")
    ax.set_title(
        "Kennedy et al. Table I: relative bearings, 20 nodes in 4 x 4 m\n"
        "bars: mean ± std over trials; ticks: median",
        fontsize=10,
    )
    ax.legend(fontsize=8)
    return save_figure(fig, path)


register(
    Experiment(
        name="kennedy_table1",
        description="Kennedy et al. Table I: relative-bearing triangle embedding, 20 random "
        "nodes in 4 x 4 m, six visibility models x four angle-noise levels",
        grid={"visibility": VISIBILITY, "noise": NOISE},
        trial=table1_trial,
        report=table1_report,
        trials=100,
        fixed={
            "visibility_backend": "geometry",
            "n_nodes": 20,
            "arena": 4.0,
            "occluded_range": 1.5,
        },
    )
)


# --------------------------------------------------------------------------------------------
# Backends on the same layouts: the simulator's ray casts against the pure geometry


def backends_trial(
    seed: int,
    visibility: str,
    noise: str,
    visibility_backend: str = "mujoco",
    reference_backend: str = "geometry_bodies",
    n_nodes: int = 20,
    arena: float = 4.0,
    occluded_range: float = 1.5,
) -> Row:
    """One Table I trial run with two backends on the same body layout and the same angle
    noise.

    Parameters
    ----------
    seed : int
        The trial's seed.
    visibility, noise : str
        As :func:`table1_trial`.
    visibility_backend, reference_backend : str
        The two backends compared (defaults: MuJoCo ray casts against occluding discs).
    n_nodes, arena, occluded_range
        As :func:`table1_trial`.

    Returns
    -------
    dict
        Visible pairs of both, ``mismatched_pairs`` (pairs whose visibility differs), both
        errors and proportions triangular, and ``same_row`` (identical Table I rows).

    Raises
    ------
    ValueError
        On an unknown visibility model, noise level or backend.

    Examples
    --------
    >>> backends_trial(1, "2", "U1", "geometry_bodies")["mismatched_pairs"]
    0
    """
    layout_seq, noise_seq = np.random.SeedSequence(seed).spawn(2)
    layout = make_layout(
        visibility, np.random.default_rng(layout_seq), n_nodes, arena, occluded_range, bodies=True
    )
    adj = visible(layout, visibility_backend)
    ref = visible(layout, reference_backend)
    a = table1_row(layout.positions, adj, noise, np.random.default_rng(noise_seq))
    b = table1_row(layout.positions, ref, noise, np.random.default_rng(noise_seq))
    return {
        "n_visible_pairs": a["n_visible_pairs"],
        "ref_n_visible_pairs": b["n_visible_pairs"],
        "mismatched_pairs": int(np.count_nonzero(np.triu(adj != ref, 1))),
        "error_mm": a["error_mm"],
        "ref_error_mm": b["error_mm"],
        "proportion_triangular": a["proportion_triangular"],
        "ref_proportion_triangular": b["proportion_triangular"],
        # Rows compared as strings: NaN errors (no component) count as equal.
        "same_row": repr(a) == repr(b),
    }


def backends_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Per visibility model and noise: mismatched pairs, trials with identical rows, and the
    mean error of either backend.

    Parameters
    ----------
    rows : list of dict
        The run's rows (:func:`backends_trial`).
    out_dir : Path
        Where to write.

    Returns
    -------
    list of Path
        ``kennedy_table1_backends.md``.

    Examples
    --------
    >>> paths = backends_report(rows, Path("runs/kb"))  # doctest: +SKIP
    """
    vis, noises = _levels(rows)
    first = rows[0] if rows else {}
    a, b = first.get("visibility_backend", "?"), first.get("reference_backend", "?")
    table = []
    for v in vis:
        for z in noises:
            rs = [r for r in rows if r["visibility"] == v and r["noise"] == z]
            if rs:
                table.append(_backends_cells(v, z, rs))
    header = ["visibility", "noise", "trials", "visible pairs", "mismatched pairs"]
    header += ["identical rows", f"error {a} (mm)", f"error {b} (mm)"]
    lines = [
        f"Table I on e-puck body layouts, `{a}` against `{b}` on the same layouts and the same "
        "angle noise. Error: mean ± std (mm) over trials with components.",
        "",
        *markdown_table(header, table),
    ]
    return [write_markdown(Path(out_dir) / "kennedy_table1_backends.md", lines)]


def _backends_cells(v: str, z: str, rs: list[Row]) -> list[str]:
    ea = summary_stats([r["error_mm"] for r in rs])
    eb = summary_stats([r["ref_error_mm"] for r in rs])
    return [
        v,
        NOISE_LABEL.get(z, z),
        str(len(rs)),
        str(sum(r["n_visible_pairs"] for r in rs)),
        str(sum(r["mismatched_pairs"] for r in rs)),
        f"{sum(bool(r['same_row']) for r in rs)}/{len(rs)}",
        f"{ea[0]:.3f} ± {ea[1]:.3f}",
        f"{eb[0]:.3f} ± {eb[1]:.3f}",
    ]


register(
    Experiment(
        name="kennedy_table1_backends",
        description="Kennedy et al. Table I trials on e-puck body layouts, each run with the "
        "MuJoCo ray-cast backend and the pure-geometry backend (bodies occluding) on the same "
        "layout and noise: do the visibility graphs and the results agree?",
        grid={"visibility": VISIBILITY, "noise": NOISE},
        trial=backends_trial,
        report=backends_report,
        trials=10,
        fixed={
            "visibility_backend": "mujoco",
            "reference_backend": "geometry_bodies",
            "n_nodes": 20,
            "arena": 4.0,
            "occluded_range": 1.5,
        },
    )
)


# --------------------------------------------------------------------------------------------
# Fig. 5: rigid components with global bearings


def _fig5_scene(
    seed: int, visibility: str, n_nodes: int, arena: float, max_range: float, backend: str
) -> VisibilityLayout:
    rng = np.random.default_rng(seed)
    return random_layout(
        visibility, rng, n_nodes, arena, max_range, **body_room(has_bodies(backend))
    )


def _fig5_components(layout: VisibilityLayout, backend: str):
    """The visible pairs ``(i, j)`` of a scene and the rigid components of its noise-free
    global bearings (none without pairs)."""
    adj = visible(layout, backend)
    i, j = np.nonzero(np.triu(adj, 1))
    if len(i) == 0:
        return i, j, []
    p = layout.positions
    u = p[j] - p[i]
    return i, j, rigid_components(len(p), np.c_[i, j], u / np.linalg.norm(u, axis=1)[:, None])


def fig5_trial(
    seed: int,
    visibility: str,
    visibility_backend: str = "geometry",
    n_nodes: int = 20,
    arena: float = 4.0,
    max_range: float = 1.5,
) -> Row:
    """One noise-free global-bearing configuration: its rigid components' statistics.

    Parameters
    ----------
    seed : int
        The trial's seed (returned in the row, so that the report can redraw the scene).
    visibility : str
        ``"radius"``, ``"walls"`` or ``"pillars"`` (``random_layout`` models).
    visibility_backend : str, default "geometry"
        Who-sees-whom backend.
    n_nodes : int, default 20
        Number of nodes.
    arena : float, default 4.0
        Side of the square [m].
    max_range : float, default 1.5
        Sensing range [m].

    Returns
    -------
    dict
        ``seed``, ``n_edges``, ``n_components``, ``largest_component``, ``n_nontrivial``
        (components of three or more nodes), ``n_degenerate``.

    Examples
    --------
    >>> fig5_trial(3, "walls")["n_components"] > 0
    True
    """
    layout = _fig5_scene(seed, visibility, n_nodes, arena, max_range, visibility_backend)
    i, _, comps = _fig5_components(layout, visibility_backend)
    row: Row = {
        "seed": seed,
        "n_edges": len(i),
        "n_components": 0,
        "largest_component": 0,
        "n_nontrivial": 0,
        "n_degenerate": 0,
    }
    if len(i) == 0:
        return row
    row.update(
        n_components=len(comps),
        largest_component=max(len(c.nodes) for c in comps),
        n_nontrivial=sum(len(c.nodes) > 2 for c in comps),
        n_degenerate=sum(c.degenerate for c in comps),
    )
    return row


_FIG5_TITLES = {
    "radius": "range 1.5 m",
    "walls": "two walls + 1.5 m",
    "pillars": "two pillar pairs + 1.5 m",
}


def fig5_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """One panel per visibility model (first trial of each): nodes, occluders, and every edge
    coloured by its maximal rigid component (single-edge components in grey).

    Parameters
    ----------
    rows : list of dict
        The run's rows (:func:`fig5_trial`).
    out_dir : Path
        Where to write.

    Returns
    -------
    list of Path
        ``kennedy_fig5.png``.

    Examples
    --------
    >>> paths = fig5_report(rows, Path("runs/f5"))  # doctest: +SKIP
    """
    panels = []
    for v in ordered((r["visibility"] for r in rows), ["radius", "walls", "pillars"]):
        panels.append(min((r for r in rows if r["visibility"] == v), key=lambda r: r["trial"]))
    fig, axes = pyplot().subplots(
        1, max(len(panels), 1), figsize=(4.2 * max(len(panels), 1), 4.4), squeeze=False
    )
    for ax, r in zip(axes[0], panels, strict=False):
        _fig5_panel(ax, r)
    fig.suptitle(
        "Maximal rigid components, global bearings (Kennedy et al. Fig. 5); grey: single edges"
    )
    return [save_figure(fig, Path(out_dir) / "kennedy_fig5.png")]


def _fig5_panel(ax, r: Row) -> None:
    """Redraw a row's scene (from its seed) with its components."""
    backend = r.get("visibility_backend", "geometry")
    lay = _fig5_scene(
        int(r["seed"]),
        r["visibility"],
        int(r.get("n_nodes", 20)),
        float(r.get("arena", 4.0)),
        float(r.get("max_range", 1.5)),
        backend,
    )
    i, j, comps = _fig5_components(lay, backend)
    draw_components(ax, lay.positions, np.c_[i, j], comps, lay.walls, lay.pillars)
    ax.set_xlim(-0.2, lay.arena + 0.2)
    ax.set_ylim(-0.2, lay.arena + 0.2)
    ax.set_aspect("equal")
    ax.set_title(
        f"{_FIG5_TITLES.get(r['visibility'], r['visibility'])}: {r['n_components']} components"
    )


register(
    Experiment(
        name="kennedy_fig5",
        description="Kennedy et al. Fig. 5: maximal rigid components of random 20-node "
        "global-bearing problems (range 1.5 m; walls; pillars)",
        grid={"visibility": ["radius", "walls", "pillars"]},
        trial=fig5_trial,
        report=fig5_report,
        trials=1,
        fixed={"visibility_backend": "geometry", "n_nodes": 20, "arena": 4.0, "max_range": 1.5},
    )
)
