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

Visibility comes from a backend, selected with the ``visibility_backend`` parameter. A backend
maps a :class:`~teamloc.estimators.visibility.VisibilityLayout` to its (n, n) adjacency, so
every backend sees the same layout for the same seed. Built in:

* ``"geometry"`` (default): the pure-geometry generator of
  :mod:`teamloc.estimators.visibility` on the paper's point nodes;
* ``"geometry_bodies"``: the same generator with every node an e-puck body (a 35 mm disc that
  occludes the lines of sight through it);
* ``"mujoco"``: the layout built as a MuJoCo arena of static e-pucks and measured with the
  simulator's ray-cast bearing sensor (:mod:`teamloc.experiments.sim_visibility`, imported on
  first use so the geometry backends never load MuJoCo).

Layouts: point-node backends draw them as the paper does (nodes anywhere, zero-thickness
walls), so the ``"geometry"`` results are unchanged by the body backends. Body backends
(``"geometry_bodies"``, ``"mujoco"``, or any registered with ``bodies=True``) draw them with
room for the robots: node centres at least :data:`BODY_SEPARATION` apart and
:data:`BODY_CLEARANCE` from walls and pillars, walls :data:`BODY_WALL_THICKNESS` thick; on
such a layout ``"mujoco"`` and ``"geometry_bodies"`` give the same graph, hence the same
trial row for the same seed. ``kennedy_table1_backends`` runs both on every layout and
reports whether they agree.
"""

from __future__ import annotations

import csv
import importlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from teamloc.estimators.bearing import relative_bearing_embedding, rigid_components
from teamloc.estimators.metrics import component_error
from teamloc.estimators.visibility import VisibilityLayout, random_layout
from teamloc.experiments.registry import Experiment, Row, register

VISIBILITY = ["1.5", "2", "3", "4", "walls", "pillars"]
NOISE = ["U1", "N0.5", "N0.3", "N0.1"]
NOISE_LABEL = {
    "U1": "U(-1°, 1°)",
    "N0.5": "N(0, 0.5²)",
    "N0.3": "N(0, 0.3²)",
    "N0.1": "N(0, 0.1²)",
}

# E-puck bodies (teamloc.models.scene.EPUCK_RADIUS, not imported: that module loads MuJoCo).
BODY_RADIUS = 0.035  # m, chassis radius: a node's occluding disc
BODY_SEPARATION = 0.09  # m between node centres: two chassis radii plus 2 cm of play
BODY_CLEARANCE = 0.05  # m from a node centre to a wall or pillar: the chassis plus 1.5 cm
BODY_WALL_THICKNESS = 0.02  # m, the simulator's interior walls

VisibilityBackend = Callable[[VisibilityLayout], np.ndarray]
_BACKENDS: dict[str, VisibilityBackend] = {
    "geometry": lambda lay: lay.graph().adjacency,
    "geometry_bodies": lambda lay: lay.graph(node_radius=BODY_RADIUS).adjacency,
}
_BODY_BACKENDS = {"geometry_bodies", "mujoco"}
# Backends that register themselves when their module is imported, on first use.
_LAZY_BACKENDS = {"mujoco": "teamloc.experiments.sim_visibility"}


def register_visibility_backend(
    name: str, backend: VisibilityBackend, *, bodies: bool = False
) -> None:
    """Add a visibility backend: ``backend(layout) -> (n, n) bool adjacency``. ``bodies``: its
    nodes are physical robots, so its layouts are drawn with room for them (module docstring)."""
    if name in _BACKENDS and _BACKENDS[name] is not backend:
        raise ValueError(f"visibility backend {name!r} registered twice")
    _BACKENDS[name] = backend
    if bodies:
        _BODY_BACKENDS.add(name)


def has_bodies(backend: str) -> bool:
    """Whether ``backend`` places robot bodies (and so needs layouts with room for them)."""
    return backend in _BODY_BACKENDS


def make_layout(
    visibility: str,
    rng: np.random.Generator,
    n_nodes: int,
    arena: float,
    occluded_range: float,
    bodies: bool = False,
) -> VisibilityLayout:
    """The scene of one trial: ``visibility`` is a range in metres or ``walls``/``pillars``.
    ``bodies``: leave room for e-puck bodies (module docstring); the random draws differ."""
    room = _room(bodies)
    if visibility in ("walls", "pillars"):
        return random_layout(visibility, rng, n_nodes, arena, occluded_range, **room)
    try:
        radius = float(visibility)
    except ValueError:
        raise ValueError(
            f"visibility must be a range in metres or 'walls'/'pillars', got {visibility!r}"
        ) from None
    return random_layout("radius", rng, n_nodes, arena, radius, **room)


def _room(bodies: bool) -> dict[str, float]:
    """``random_layout`` keywords that leave room for robot bodies (none for point nodes)."""
    if not bodies:
        return {}
    return {
        "wall_thickness": BODY_WALL_THICKNESS,
        "clearance": BODY_CLEARANCE,
        "min_separation": BODY_SEPARATION,
    }


def visible(layout: VisibilityLayout, backend: str) -> np.ndarray:
    if backend not in _BACKENDS and backend in _LAZY_BACKENDS:
        importlib.import_module(_LAZY_BACKENDS[backend])
    if backend not in _BACKENDS:
        raise ValueError(
            f"unknown visibility_backend {backend!r}; known: "
            f"{', '.join(sorted(set(_BACKENDS) | set(_LAZY_BACKENDS)))}"
        )
    adj = np.asarray(_BACKENDS[backend](layout), dtype=bool)
    n = len(layout.positions)
    if adj.shape != (n, n):
        raise ValueError(f"backend {backend!r} returned adjacency of shape {adj.shape}")
    return adj


def all_pair_angles(positions: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
    """Rows (i, j, k, theta), ``j < k`` both seen by ``i``: the counter-clockwise angle at ``i``
    from ``j`` to ``k``. Vectorised per neighbourhood size (memory ``O(sum deg^2)``)."""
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
    """One Table I trial; see the module docstring."""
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
    noisy by ``noise`` (drawn from ``rng``), embedded by triangles (Sec. IV) and compared with
    ``positions`` after a similarity alignment per component (Sec. V-B)."""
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


def _summary(values: list[float]) -> tuple[float, float, float, int]:
    """Mean, std (ddof 1), median and count of the finite values."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if not len(v):
        return float("nan"), float("nan"), float("nan"), 0
    std = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    return float(v.mean()), std, float(np.median(v)), len(v)


def table1_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Table I as markdown and CSV (columns: visibility; rows: noise; last row: proportion
    triangular) and a PNG of the errors."""
    out_dir = Path(out_dir)
    vis = [v for v in VISIBILITY if any(r["visibility"] == v for r in rows)]
    vis += sorted({r["visibility"] for r in rows} - set(vis))
    noises = [z for z in NOISE if any(r["noise"] == z for r in rows)]
    noises += sorted({r["noise"] for r in rows} - set(noises))
    cell = {
        (v, z): _summary([r["error_mm"] for r in rows if r["visibility"] == v and r["noise"] == z])
        for v in vis
        for z in noises
    }
    prop = {
        v: _summary([r["proportion_triangular"] for r in rows if r["visibility"] == v]) for v in vis
    }

    def label(v: str) -> str:
        return v if v in ("walls", "pillars") else f"{v} m"

    lines = [
        "Reconstruction error (mm, mean ± std over trials) of the triangle-constrained "
        "components after similarity alignment; last row: proportion of angle constraints in "
        "triangles. In brackets: the median. The spread is heavy-tailed: a weakly rigid "
        "component (a long strip of triangles) has a low-cost bending mode, and the "
        "least-squares optimum of eq. 26 under noise bends it.",
        "",
        "| noise | " + " | ".join(label(v) for v in vis) + " |",
        "|---" * (len(vis) + 1) + "|",
    ]
    for z in noises:
        cells = [f"{cell[v, z][0]:.2f} ± {cell[v, z][1]:.2f} ({cell[v, z][2]:.2f})" for v in vis]
        lines.append(f"| {NOISE_LABEL.get(z, z)} | " + " | ".join(cells) + " |")
    lines.append("| proportion triangular | " + " | ".join(f"{prop[v][0]:.3f}" for v in vis) + " |")
    md = out_dir / "kennedy_table1.md"
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")

    csv_path = out_dir / "kennedy_table1.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "visibility",
                "noise",
                "error_mm_mean",
                "error_mm_std",
                "error_mm_median",
                "trials_with_components",
                "proportion_triangular",
            ]
        )
        for v in vis:
            for z in noises:
                m, sd, med, k = cell[v, z]
                w.writerow([v, z, f"{m:.6g}", f"{sd:.6g}", f"{med:.6g}", k, f"{prop[v][0]:.6g}"])

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.8 / max(len(noises), 1)
    x = np.arange(len(vis))
    for q, z in enumerate(noises):
        means = np.array([cell[v, z][0] for v in vis])
        stds = np.array([cell[v, z][1] for v in vis])
        xq = x + (q - (len(noises) - 1) / 2) * width
        # Log axis: the lower whisker stops short of zero.
        yerr = np.vstack([np.minimum(stds, 0.9 * means), stds])
        bars = ax.bar(xq, means, width, yerr=yerr, capsize=2, label=NOISE_LABEL.get(z, z))
        medians = [cell[v, z][2] for v in vis]
        ax.scatter(xq, medians, marker="_", s=60, color="k", zorder=3)
        bars.set_label(NOISE_LABEL.get(z, z))
    ax.set_yscale("log")
    ax.set_xticks(x, [label(v) for v in vis])
    ax.set_ylabel("reconstruction error (mm)")
    ax.set_title(
        "Kennedy et al. Table I: relative bearings, 20 nodes in 4 x 4 m\n"
        "bars: mean ± std over trials; ticks: median",
        fontsize=10,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    png = out_dir / "kennedy_table1.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return [md, csv_path, png]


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
    noise: the pairs whose visibility differs, and both trials' errors."""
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
    mean error of either backend (markdown)."""
    out_dir = Path(out_dir)
    vis = [v for v in VISIBILITY if any(r["visibility"] == v for r in rows)]
    vis += sorted({r["visibility"] for r in rows} - set(vis))
    noises = [z for z in NOISE if any(r["noise"] == z for r in rows)]
    noises += sorted({r["noise"] for r in rows} - set(noises))
    first = rows[0] if rows else {}
    a, b = first.get("visibility_backend", "?"), first.get("reference_backend", "?")
    lines = [
        f"Table I on e-puck body layouts, `{a}` against `{b}` on the same layouts and the same "
        "angle noise. Error: mean ± std (mm) over trials with components.",
        "",
        f"| visibility | noise | trials | visible pairs | mismatched pairs | identical rows | "
        f"error {a} (mm) | error {b} (mm) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v in vis:
        for z in noises:
            rs = [r for r in rows if r["visibility"] == v and r["noise"] == z]
            if not rs:
                continue
            ea = _summary([r["error_mm"] for r in rs])
            eb = _summary([r["ref_error_mm"] for r in rs])
            lines.append(
                f"| {v} | {NOISE_LABEL.get(z, z)} | {len(rs)} | "
                f"{sum(r['n_visible_pairs'] for r in rs)} | "
                f"{sum(r['mismatched_pairs'] for r in rs)} | "
                f"{sum(bool(r['same_row']) for r in rs)}/{len(rs)} | "
                f"{ea[0]:.3f} ± {ea[1]:.3f} | {eb[0]:.3f} ± {eb[1]:.3f} |"
            )
    md = out_dir / "kennedy_table1_backends.md"
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [md]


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
    return random_layout(visibility, rng, n_nodes, arena, max_range, **_room(has_bodies(backend)))


def fig5_trial(
    seed: int,
    visibility: str,
    visibility_backend: str = "geometry",
    n_nodes: int = 20,
    arena: float = 4.0,
    max_range: float = 1.5,
) -> Row:
    """One noise-free global-bearing configuration: its rigid components' statistics. The
    ``seed`` is returned so that the report can redraw the same scene."""
    layout = _fig5_scene(seed, visibility, n_nodes, arena, max_range, visibility_backend)
    adj = visible(layout, visibility_backend)
    i, j = np.nonzero(np.triu(adj, 1))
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
    e = np.c_[i, j]
    p = layout.positions
    u = p[j] - p[i]
    comps = rigid_components(n_nodes, e, u / np.linalg.norm(u, axis=1)[:, None])
    row.update(
        n_components=len(comps),
        largest_component=max(len(c.nodes) for c in comps),
        n_nontrivial=sum(len(c.nodes) > 2 for c in comps),
        n_degenerate=sum(c.degenerate for c in comps),
    )
    return row


def component_colours(components) -> list[tuple[float, float, float, float]]:
    """One RGBA colour per component, in the given order: tab20 colours by decreasing size
    for components of three or more nodes, grey for two-node components."""
    from matplotlib import colormaps

    cmap = colormaps["tab20"]
    order = sorted(range(len(components)), key=lambda k: -len(components[k].nodes))
    out: list[tuple[float, float, float, float]] = [(0.6, 0.6, 0.6, 1.0)] * len(components)
    colour = 0
    for k in order:
        if len(components[k].nodes) > 2:
            out[k] = cmap(colour % 20)
            colour += 1
    return out


def draw_components(ax, positions, edges, components, walls=(), pillars=(), node_values=None):
    """Top view of a global-bearing problem: every edge coloured by its maximal rigid component
    (:func:`component_colours`; grey, thin: two-node components), walls as thick lines, pillars
    as discs, nodes as dots (coloured by ``node_values`` when given). ``positions`` (n, >= 2):
    x and y are drawn. Returns the nodes' scatter (for a colour bar)."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    p = np.asarray(positions, dtype=float)[:, :2]
    e = np.asarray(edges, dtype=int).reshape(-1, 2)
    for c, col in zip(components, component_colours(components), strict=True):
        segs = np.stack([p[e[c.edges, 0]], p[e[c.edges, 1]]], axis=1)
        lw = 2.2 if len(c.nodes) > 2 else 1.0
        ax.add_collection(LineCollection(segs, colors=[col], linewidths=lw))
    for x0, y0, x1, y1 in np.asarray(walls, dtype=float).reshape(-1, 4):
        ax.plot([x0, x1], [y0, y1], color="k", lw=4, solid_capstyle="butt")
    for x, y, rad in np.asarray(pillars, dtype=float).reshape(-1, 3):
        ax.add_patch(plt.Circle((x, y), rad, color="k"))
    if node_values is None:
        return ax.scatter(p[:, 0], p[:, 1], s=14, color="k", zorder=3)
    return ax.scatter(
        p[:, 0], p[:, 1], s=30, c=node_values, cmap="viridis", edgecolors="k", zorder=3
    )


def fig5_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """One panel per visibility model (first trial of each): nodes, occluders, and every
    edge coloured by its maximal rigid component (single-edge components in grey)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    order = ["radius", "walls", "pillars"]
    panels = []
    for v in order + sorted({r["visibility"] for r in rows} - set(order)):
        trial_rows = sorted((r for r in rows if r["visibility"] == v), key=lambda r: r["trial"])
        if trial_rows:
            panels.append(trial_rows[0])
    fig, axes = plt.subplots(
        1, max(len(panels), 1), figsize=(4.2 * max(len(panels), 1), 4.4), squeeze=False
    )
    for ax, r in zip(axes[0], panels, strict=False):
        lay = _fig5_scene(
            int(r["seed"]),
            r["visibility"],
            int(r.get("n_nodes", 20)),
            float(r.get("arena", 4.0)),
            float(r.get("max_range", 1.5)),
            r.get("visibility_backend", "geometry"),
        )
        adj = visible(lay, r.get("visibility_backend", "geometry"))
        i, j = np.nonzero(np.triu(adj, 1))
        p = lay.positions
        comps = []
        if len(i):
            u = p[j] - p[i]
            comps = rigid_components(len(p), np.c_[i, j], u / np.linalg.norm(u, axis=1)[:, None])
        draw_components(ax, p, np.c_[i, j], comps, lay.walls, lay.pillars)
        ax.set_xlim(-0.2, lay.arena + 0.2)
        ax.set_ylim(-0.2, lay.arena + 0.2)
        ax.set_aspect("equal")
        title = {
            "radius": "range 1.5 m",
            "walls": "two walls + 1.5 m",
            "pillars": "two pillar pairs + 1.5 m",
        }
        ax.set_title(
            f"{title.get(r['visibility'], r['visibility'])}: {r['n_components']} components"
        )
    fig.suptitle(
        "Maximal rigid components, global bearings (Kennedy et al. Fig. 5); grey: single edges"
    )
    fig.tight_layout()
    png = out_dir / "kennedy_fig5.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return [png]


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
