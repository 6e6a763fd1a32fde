"""Pure-geometry visibility graphs for large Monte Carlo runs: the three visibility models of
Kennedy et al. Fig. 4 (fixed radius; two random walls; two pairs of random pillars).

Visibility of a node pair: the distance between the two centres is at most ``max_range`` and
the straight segment between them meets no wall and no pillar disc (optionally no other
node's disc). All tests are vectorised over pairs x occluders.

The occluder layout is plain arrays so that the simulator can build the same arena:

* ``walls`` (k, 4): ``x0 y0 x1 y1`` of each wall's centre line. With ``wall_thickness = 0``
  a wall is that segment; with ``t > 0`` it is the ``t``-wide rectangle around it (a MuJoCo box
  of half-size ``(length/2, t/2, h)`` centred on the segment's midpoint, yawed along it).
* ``pillars`` (k, 3): ``x y r`` of each pillar (a vertical cylinder of radius ``r``).

Contacts: a segment that only touches an occluder's boundary (tangent to a pillar, grazing a
wall end) counts as blocked for walls (closed segments) and as visible for pillars (open disc);
random layouts hit these cases with probability zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

__all__ = [
    "MODELS",
    "VisibilityGraph",
    "VisibilityLayout",
    "random_layout",
    "random_nodes",
    "random_pillars",
    "random_walls",
    "segments_blocked",
    "visibility_graph",
]

MODELS = ("radius", "walls", "pillars")
# Pair x occluder arrays are processed in chunks of about this many elements.
_CHUNK = 1 << 21


def _as_walls(walls) -> np.ndarray:
    w = np.zeros((0, 4)) if walls is None else np.asarray(walls, dtype=float)
    if w.ndim != 2 or w.shape[1] != 4:
        raise ValueError(f"walls must have shape (k, 4) rows x0 y0 x1 y1, got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("walls contain NaN or inf")
    if np.any(np.hypot(w[:, 2] - w[:, 0], w[:, 3] - w[:, 1]) == 0):
        raise ValueError("walls has zero-length walls")
    return w


def _as_pillars(pillars) -> np.ndarray:
    p = np.zeros((0, 3)) if pillars is None else np.asarray(pillars, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"pillars must have shape (k, 3) rows x y r, got {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p[:, 2] <= 0):
        raise ValueError("pillars must be finite with positive radii")
    return p


def _rectangles(walls: np.ndarray, thickness: float) -> np.ndarray:
    """The four sides (4k, 4) of each wall's rectangle of the given thickness."""
    a, b = walls[:, :2], walls[:, 2:]
    t = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
    nrm = np.c_[-t[:, 1], t[:, 0]] * (thickness / 2)
    c = np.stack([a + nrm, b + nrm, b - nrm, a - nrm], axis=1)  # (k, 4, 2) corners
    return np.concatenate([c, np.roll(c, -1, axis=1)], axis=2).reshape(-1, 4)


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def _segments_cross(p0, p1, s: np.ndarray) -> np.ndarray:
    """(P, S) closed-segment intersection of segments p0-p1 (P, 2) with segments s (S, 4),
    collinear overlaps included."""
    ax, ay = p0[:, 0, None], p0[:, 1, None]
    bx, by = p1[:, 0, None], p1[:, 1, None]
    cx, cy, dx, dy = (s[None, :, c] for c in range(4))
    o1 = np.sign(_cross(bx - ax, by - ay, cx - ax, cy - ay))
    o2 = np.sign(_cross(bx - ax, by - ay, dx - ax, dy - ay))
    o3 = np.sign(_cross(dx - cx, dy - cy, ax - cx, ay - cy))
    o4 = np.sign(_cross(dx - cx, dy - cy, bx - cx, by - cy))
    proper = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    collinear = (o1 == 0) & (o2 == 0)
    # Collinear: they meet iff the bounding boxes overlap.
    overlap = (
        (np.minimum(ax, bx) <= np.maximum(cx, dx))
        & (np.minimum(cx, dx) <= np.maximum(ax, bx))
        & (np.minimum(ay, by) <= np.maximum(cy, dy))
        & (np.minimum(cy, dy) <= np.maximum(ay, by))
    )
    return np.where(collinear, overlap, proper)


def _inside_rectangles(pts: np.ndarray, walls: np.ndarray, thickness: float) -> np.ndarray:
    """(P, k) whether points lie strictly inside the walls' rectangles."""
    a, b = walls[None, :, :2], walls[None, :, 2:]
    L = np.linalg.norm(b - a, axis=2)
    t = (b - a) / L[..., None]
    rel = pts[:, None, :] - a
    along = (rel * t).sum(-1)
    across = np.abs(_cross(t[..., 0], t[..., 1], rel[..., 0], rel[..., 1]))
    return (along > 0) & (along < L) & (across < thickness / 2)


def _segment_point_distance(p0, p1, c: np.ndarray) -> np.ndarray:
    """(P, K) distance from points c (K, 2) to segments p0-p1 (P, 2)."""
    d = (p1 - p0)[:, None, :]
    rel = c[None, :, :] - p0[:, None, :]
    dd = np.maximum((d * d).sum(-1), 1e-300)
    t = np.clip((rel * d).sum(-1) / dd, 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * d, axis=-1)


def segments_blocked(
    p0: ArrayLike,
    p1: ArrayLike,
    walls: ArrayLike | None = None,
    pillars: ArrayLike | None = None,
    *,
    wall_thickness: float = 0.0,
) -> np.ndarray:
    """Whether each segment ``p0[k] -> p1[k]`` meets a wall or a pillar disc.

    The primitive behind :func:`visibility_graph`, exposed for comparing against ray casts.

    Parameters
    ----------
    p0, p1 : array_like, shape (P, 2)
        Segment ends.
    walls : array_like, shape (k, 4), optional
        Wall centre lines ``x0 y0 x1 y1`` (module docstring).
    pillars : array_like, shape (k, 3), optional
        Pillars ``x y r``.
    wall_thickness : float, optional
        Wall width (m), finite and >= 0.

    Returns
    -------
    ndarray of bool, shape (P,)

    Raises
    ------
    ValueError
        If the shapes differ, the occluders are malformed, or ``wall_thickness`` is negative.

    Examples
    --------
    >>> segments_blocked([[0, 0], [0, 0]], [[2, 0], [0, 2]], walls=[[1, -1, 1, 1]]).tolist()
    [True, False]
    >>> segments_blocked([[0, 0], [0, 0]], [[2, 0], [0, 2]], pillars=[[0, 1, 0.2]]).tolist()
    [False, True]
    """
    a = np.atleast_2d(np.asarray(p0, dtype=float))
    b = np.atleast_2d(np.asarray(p1, dtype=float))
    if a.shape != b.shape or a.shape[1] != 2:
        raise ValueError(f"p0 and p1 must both have shape (P, 2), got {a.shape} and {b.shape}")
    if wall_thickness < 0 or not np.isfinite(wall_thickness):
        raise ValueError(f"wall_thickness must be finite and >= 0, got {wall_thickness!r}")
    w, pl = _as_walls(walls), _as_pillars(pillars)
    sides = _rectangles(w, wall_thickness) if wall_thickness > 0 else w
    out = np.zeros(len(a), bool)
    per = max(1, _CHUNK // max(1, len(sides) + len(pl)))
    for s in range(0, len(a), per):
        x, y = a[s : s + per], b[s : s + per]
        hit = np.zeros(len(x), bool)
        if len(sides):
            hit |= _segments_cross(x, y, sides).any(axis=1)
        if wall_thickness > 0 and len(w):
            hit |= _inside_rectangles(x, w, wall_thickness).any(axis=1)
            hit |= _inside_rectangles(y, w, wall_thickness).any(axis=1)
        if len(pl):
            hit |= (_segment_point_distance(x, y, pl[:, :2]) < pl[None, :, 2]).any(axis=1)
        out[s : s + per] = hit
    return out


@dataclass(frozen=True)
class VisibilityGraph:
    """The visibility graph of a layout (:func:`visibility_graph`).

    Attributes
    ----------
    adjacency
        (n, n) symmetric bool, no self-loops.
    edges
        (m, 2) the visible pairs ``i < j`` in lexicographic order.
    n_in_range
        pairs within ``max_range`` before occlusion (so ``n_in_range - m`` pairs were
        occluded).
    """

    adjacency: np.ndarray
    edges: np.ndarray
    n_in_range: int


def visibility_graph(
    positions: ArrayLike,
    max_range: float = np.inf,
    walls: ArrayLike | None = None,
    pillars: ArrayLike | None = None,
    *,
    wall_thickness: float = 0.0,
    node_radius: float = 0.0,
) -> VisibilityGraph:
    """The visibility graph of 2-D nodes among walls and pillars (Kennedy et al. Fig. 4).

    Parameters
    ----------
    positions : array_like, shape (n, 2)
        Node centres, ``n >= 2``.
    max_range : float, optional
        Largest visible distance (m), positive.
    walls : array_like, shape (k, 4), optional
        Wall centre lines ``x0 y0 x1 y1``.
    pillars : array_like, shape (k, 3), optional
        Pillars ``x y r``.
    wall_thickness : float, optional
        Wall width (m), finite and >= 0.
    node_radius : float, optional
        With ``node_radius > 0`` every other node occludes too, as a disc of that radius
        (robot bodies in a simulator's ray casts); it costs ``O(n^3)`` and is off by default,
        as in the paper.

    Returns
    -------
    VisibilityGraph
        Adjacency, visible pairs and the count of pairs within range.

    Raises
    ------
    ValueError
        If ``positions`` is not a finite (n >= 2, 2) array, ``max_range`` is not positive,
        ``node_radius`` is negative, or the occluders are malformed.

    Examples
    --------
    A wall on x = 1 hides node 1 from nodes 0 and 2; node 3 is out of range:

    >>> vg = visibility_graph([[0, 0], [2, 0], [0, 2], [5, 5]], 3.0, walls=[[1, -1, 1, 1]])
    >>> vg.edges.tolist(), vg.n_in_range
    ([[0, 2]], 3)
    """
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise ValueError(f"positions must have shape (n, 2) with n >= 2, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("positions contain NaN or inf")
    if not max_range > 0:
        raise ValueError(f"max_range must be positive, got {max_range!r}")
    if node_radius < 0 or not np.isfinite(node_radius):
        raise ValueError(f"node_radius must be finite and >= 0, got {node_radius!r}")
    n = len(p)
    if np.isfinite(max_range):
        pairs = cKDTree(p).query_pairs(max_range, output_type="ndarray")
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if len(pairs) else pairs
        i, j = pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)
    else:
        i, j = np.triu_indices(n, 1)
    n_in_range = len(i)
    vis = ~segments_blocked(p[i], p[j], walls, pillars, wall_thickness=wall_thickness)
    if node_radius > 0 and n > 2:
        per = max(1, _CHUNK // n)
        for s in range(0, len(i), per):
            ii, jj = i[s : s + per], j[s : s + per]
            dist = _segment_point_distance(p[ii], p[jj], p)
            dist[np.arange(len(ii)), ii] = np.inf
            dist[np.arange(len(ii)), jj] = np.inf
            vis[s : s + per] &= ~(dist < node_radius).any(axis=1)
    adj = np.zeros((n, n), bool)
    adj[i[vis], j[vis]] = True
    adj |= adj.T
    return VisibilityGraph(
        adjacency=adj, edges=np.c_[i[vis], j[vis]].reshape(-1, 2), n_in_range=n_in_range
    )


def random_walls(
    rng: np.random.Generator, n_walls: int = 2, arena: float = 4.0, length: float = 2.0
) -> np.ndarray:
    """Random walls: centres uniform in the ``arena x arena`` square, orientation uniform.

    The paper gives no wall size; half the arena side is our default.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.
    n_walls : int, optional
        Number of walls.
    arena : float, optional
        Side of the square arena (m).
    length : float, optional
        Wall length (m).

    Returns
    -------
    ndarray, shape (n_walls, 4)
        Wall centre lines ``x0 y0 x1 y1``.

    Examples
    --------
    >>> w = random_walls(np.random.default_rng(0), 3)
    >>> w.shape, np.round(np.hypot(w[:, 2] - w[:, 0], w[:, 3] - w[:, 1]), 6).tolist()
    ((3, 4), [2.0, 2.0, 2.0])
    >>> bool(np.array_equal(w, random_walls(np.random.default_rng(0), 3)))
    True
    """
    c = rng.uniform(0, arena, (n_walls, 2))
    a = rng.uniform(0, np.pi, n_walls)
    h = 0.5 * length * np.c_[np.cos(a), np.sin(a)]
    return np.c_[c - h, c + h]


def random_pillars(
    rng: np.random.Generator,
    n_pairs: int = 2,
    arena: float = 4.0,
    radius: float = 0.15,
    gap: float = 0.6,
) -> np.ndarray:
    """Random pairs of pillars: midpoints uniform in the arena, axis uniform.

    The paper gives no pillar sizes; these defaults are ours.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.
    n_pairs : int, optional
        Number of pillar pairs.
    arena : float, optional
        Side of the square arena (m).
    radius : float, optional
        Pillar radius (m).
    gap : float, optional
        Distance between the centres of a pair (m).

    Returns
    -------
    ndarray, shape (2 n_pairs, 3)
        Pillars ``x y r``, the two of each pair consecutive.

    Examples
    --------
    >>> pl = random_pillars(np.random.default_rng(0), 1)
    >>> pl.shape, f"{np.hypot(*(pl[0, :2] - pl[1, :2])):.6f}", pl[:, 2].tolist()
    ((2, 3), '0.600000', [0.15, 0.15])
    """
    c = rng.uniform(0, arena, (n_pairs, 2))
    a = rng.uniform(0, np.pi, n_pairs)
    h = 0.5 * gap * np.c_[np.cos(a), np.sin(a)]
    xy = np.stack([c - h, c + h], axis=1).reshape(-1, 2)
    return np.c_[xy, np.full(len(xy), radius)]


def random_nodes(
    rng: np.random.Generator,
    n: int,
    arena: float = 4.0,
    walls: ArrayLike | None = None,
    pillars: ArrayLike | None = None,
    *,
    clearance: float = 0.0,
    wall_thickness: float = 0.0,
    min_separation: float = 0.0,
    max_tries: int = 100,
) -> np.ndarray:
    """Random node positions in the arena, clear of the occluders and of each other.

    Uniform in the arena, at least ``clearance`` from every wall and pillar and
    ``min_separation`` from each other (so that a simulator can place bodies there).
    Rejection sampling in vectorised batches.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.
    n : int
        Number of nodes.
    arena : float, optional
        Side of the square arena (m).
    walls : array_like, shape (k, 4), optional
        Wall centre lines ``x0 y0 x1 y1``.
    pillars : array_like, shape (k, 3), optional
        Pillars ``x y r``.
    clearance : float, optional
        Smallest distance to a wall (beyond its half-thickness) or a pillar's surface (m).
    wall_thickness : float, optional
        Wall width (m).
    min_separation : float, optional
        Smallest distance between two nodes (m).
    max_tries : int, optional
        Batches drawn before giving up.

    Returns
    -------
    ndarray, shape (n, 2)

    Raises
    ------
    ValueError
        If the space is too full to place the nodes within ``max_tries`` batches, or the
        occluders are malformed.

    Examples
    --------
    >>> p = random_nodes(np.random.default_rng(0), 6, min_separation=0.5)
    >>> d = np.linalg.norm(p[:, None] - p[None], axis=-1)[np.triu_indices(6, 1)]
    >>> p.shape, bool(d.min() >= 0.5), bool(((p >= 0) & (p <= 4)).all())
    ((6, 2), True, True)
    """
    w, pl = _as_walls(walls), _as_pillars(pillars)
    out = np.zeros((0, 2))
    for _ in range(max_tries):
        cand = rng.uniform(0, arena, (4 * n + 8, 2))
        ok = np.ones(len(cand), bool)
        if len(w):
            dw = np.min(
                [
                    _segment_point_distance(w[k : k + 1, :2], w[k : k + 1, 2:], cand)[0]
                    for k in range(len(w))
                ],
                axis=0,
            )
            ok &= dw >= clearance + wall_thickness / 2
            if wall_thickness > 0:
                ok &= ~_inside_rectangles(cand, w, wall_thickness).any(axis=1)
        if len(pl):
            dp = np.linalg.norm(cand[:, None, :] - pl[None, :, :2], axis=2)
            ok &= (dp >= pl[None, :, 2] + clearance).all(axis=1)
        cand = cand[ok]
        if min_separation <= 0:
            out = np.r_[out, cand][:n]
        else:
            # Sequential by nature: each accepted node constrains the next.
            for c in cand:
                if len(out) == n:
                    break
                if len(out) == 0 or np.min(np.linalg.norm(out - c, axis=1)) >= min_separation:
                    out = np.r_[out, c[None]]
        if len(out) == n:
            return out
    raise ValueError(
        f"could not place {n} nodes with clearance {clearance} and separation {min_separation}"
    )


@dataclass(frozen=True)
class VisibilityLayout:
    """A random scene for one visibility model (:func:`random_layout`).

    :meth:`graph` gives its visibility graph; the arrays build the same arena elsewhere (e.g.
    in a simulator).

    Attributes
    ----------
    positions
        (n, 2) node positions.
    walls
        (k, 4) wall centre lines ``x0 y0 x1 y1``.
    pillars
        (k, 3) pillars ``x y r``.
    max_range
        sensing range (m).
    wall_thickness
        wall width (m).
    model
        one of :data:`MODELS`.
    arena
        side of the square arena (m).
    """

    positions: np.ndarray
    walls: np.ndarray
    pillars: np.ndarray
    max_range: float
    wall_thickness: float
    model: str
    arena: float

    def graph(self, node_radius: float = 0.0) -> VisibilityGraph:
        """The layout's visibility graph (:func:`visibility_graph`).

        Parameters
        ----------
        node_radius : float, optional
            Radius of the node discs that occlude other pairs (0: nodes do not occlude).

        Returns
        -------
        VisibilityGraph

        Examples
        --------
        >>> lay = random_layout("radius", np.random.default_rng(2), n=8, max_range=np.inf)
        >>> len(lay.graph().edges)  # no occluders, unlimited range: every pair
        28
        """
        return visibility_graph(
            self.positions,
            self.max_range,
            self.walls,
            self.pillars,
            wall_thickness=self.wall_thickness,
            node_radius=node_radius,
        )


def random_layout(
    model: str,
    rng: np.random.Generator,
    n: int = 20,
    arena: float = 4.0,
    max_range: float = 1.5,
    *,
    wall_thickness: float = 0.0,
    clearance: float = 0.0,
    min_separation: float = 0.0,
) -> VisibilityLayout:
    """A random scene for one of the visibility models (Kennedy et al. Fig. 4 / Sec. V).

    ``radius`` (range only), ``walls`` (two random walls plus the range), ``pillars`` (two
    random pairs of pillars plus the range). Occluders are drawn first, then the nodes around
    them.

    Parameters
    ----------
    model : {"radius", "walls", "pillars"}
        One of :data:`MODELS`.
    rng : numpy.random.Generator
        Source of randomness.
    n : int, optional
        Number of nodes.
    arena : float, optional
        Side of the square arena (m).
    max_range : float, optional
        Sensing range (m).
    wall_thickness, clearance, min_separation : float, optional
        As in :func:`random_nodes`.

    Returns
    -------
    VisibilityLayout
        Nodes, occluders and the range; :meth:`VisibilityLayout.graph` gives the graph.

    Raises
    ------
    ValueError
        If ``model`` is unknown or the nodes cannot be placed.

    Examples
    --------
    >>> lay = random_layout("walls", np.random.default_rng(1), n=12)
    >>> lay.walls.shape, lay.pillars.shape, lay.positions.shape
    ((2, 4), (0, 3), (12, 2))
    >>> g = lay.graph()
    >>> bool(len(g.edges) <= g.n_in_range)
    True
    """
    if model not in MODELS:
        raise ValueError(f"unknown visibility model {model!r}; known: {', '.join(MODELS)}")
    walls = random_walls(rng, 2, arena) if model == "walls" else np.zeros((0, 4))
    pillars = random_pillars(rng, 2, arena) if model == "pillars" else np.zeros((0, 3))
    pos = random_nodes(
        rng,
        n,
        arena,
        walls,
        pillars,
        clearance=clearance,
        wall_thickness=wall_thickness,
        min_separation=min_separation,
    )
    return VisibilityLayout(
        positions=pos,
        walls=walls,
        pillars=pillars,
        max_range=float(max_range),
        wall_thickness=wall_thickness,
        model=model,
        arena=arena,
    )
