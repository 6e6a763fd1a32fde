"""Rigidity machinery for bearing (parallel-drawing) problems: the combinatorial pebble game
and an independent numerical rigid-body decomposition used to cross-check it.

Why a pebble game: with directions measured in a common frame, a framework in ``R^d`` can only
translate and scale (``d + 1`` trivial motions) and each edge removes ``d - 1`` degrees of
freedom. For generic directions the independent edge sets are those of the count matroid
``(d - 1)|E'| <= d|V'| - (d + 1)`` for every subgraph on at least two nodes (Whiteley's
parallel-redrawing theorem; in 2-D this is Laman's count, the same matroid as bar-joint
rigidity). That is ``(k, l) = (d, d + 1)`` sparsity of the multigraph carrying ``d - 1`` copies
of every edge, which the ``(k, l)`` pebble game of Lee and Streinu ("Pebble game algorithms and
sparse graphs", 2008) decides in ``O(n m)`` worst case and about linear time on the sparse,
mostly flexible graphs of sensor networks. Its rigid components (maximal tight vertex sets)
are the generic maximal rigid subproblems of Kennedy et al. Theorem 2; two of them share at
most one vertex, so their edge sets partition the edges.

The pebble game sees only the graph. On non-generic directions (collinear nodes, concurrent
connecting lines) a generically rigid component can flex; :mod:`teamloc.estimators.bearing`
checks every component numerically on the actual directions and refines the ones that fail.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numba import njit
from numpy.typing import ArrayLike

from teamloc.estimators.graphs import (
    _small_adjacency,
    validate_count,
    validate_edges,
    validate_number,
)

__all__ = ["PebbleComponents", "bar_rigid_components", "pebble_game_components"]


@dataclass(frozen=True)
class PebbleComponents:
    """Generic rigid components from the ``(k, l)`` pebble game.

    Attributes
    ----------
    edge_component
        (m,) component index of every input edge.
    components
        node arrays, one per component (sorted node indices).
    independent
        (m,) number of independent copies of each edge (``< multiplicity`` marks a
        redundant, i.e. over-constraining, edge).
    rank
        generic rank of the constraint system (number of independent copies).
    """

    edge_component: np.ndarray
    components: list[np.ndarray]
    independent: np.ndarray
    rank: int


class _PebbleGame:
    """The ``(k, l)`` pebble game on a directed multigraph (Lee and Streinu, Algorithms 1-2)."""

    def __init__(self, n: int, k: int, l: int) -> None:
        self.k, self.l = k, l
        self.peb = [k] * n
        self.out: list[list[int]] = [[] for _ in range(n)]
        self.seen = [0] * n
        self.parent = [-1] * n
        self.stamp = 0

    def find(self, root: int, u: int, v: int, dead=None, dead_mark=0, visited=None) -> bool:
        """Draw one free pebble to ``root`` from a vertex outside ``{u, v}`` along directed
        edges, reversing the path. Vertices with ``dead[x] == dead_mark`` are known to reach no
        free pebble and are not expanded. ``visited`` collects the search's vertices."""
        self.stamp += 1
        stamp, seen, parent, peb, out = self.stamp, self.seen, self.parent, self.peb, self.out
        seen[root] = stamp
        stack = [root]
        if visited is not None:
            visited.append(root)
        while stack:
            x = stack.pop()
            for y in out[x]:
                if seen[y] == stamp:
                    continue
                seen[y] = stamp
                parent[y] = x
                if peb[y] > 0 and y != u and y != v:
                    z = y
                    while z != root:
                        x = parent[z]
                        out[x].remove(z)
                        out[z].append(x)
                        z = x
                    peb[y] -= 1
                    peb[root] += 1
                    return True
                if visited is not None:
                    visited.append(y)
                if dead is None or dead[y] != dead_mark:
                    stack.append(y)
        return False

    def gather(self, u: int, v: int, need: int) -> bool:
        """Collect ``need`` free pebbles on ``u`` and ``v`` (fails iff they span a tight set)."""
        peb, k = self.peb, self.k
        while peb[u] + peb[v] < need:
            if peb[u] < k and self.find(u, u, v):
                continue
            if peb[v] < k and self.find(v, u, v):
                continue
            return False
        return True

    def insert(self, u: int, v: int) -> bool:
        if not self.gather(u, v, self.l + 1):
            return False
        if self.peb[u] > 0:
            self.peb[u] -= 1
            self.out[u].append(v)
        else:
            self.peb[v] -= 1
            self.out[v].append(u)
        return True


# --------------------------------------------------------------------------------------------
# the same game, compiled
# --------------------------------------------------------------------------------------------

# pebble_game_components plays the game in compiled loops up to this many nodes (the Python
# game above cost ~100 us per call on the 10-robot team of the rigid reward, at every env
# step). The results (independent copies, components) do not depend on how the searches run:
# which copies are independent is a matroid property of the edge order, and rigid components
# are unique. Module state so that the tests can set it to -1 and compare both paths.
_COMPILED_PEBBLE_NODES = 10**6


@njit(cache=True)
def _pebble_find(root, u, v, peb, out, outdeg, seen, parent, stamp, stack, dead, mark, visited):
    # _PebbleGame.find on arrays: out[x, :outdeg[x]] are x's out-edges in order (at most k,
    # one per pebble x has given away). mark 0: nothing is dead. Returns (found, visited count).
    seen[root] = stamp
    stack[0] = root
    top = 1
    visited[0] = root
    nvis = 1
    while top > 0:
        top -= 1
        x = stack[top]
        for t in range(outdeg[x]):
            y = out[x, t]
            if seen[y] == stamp:
                continue
            seen[y] = stamp
            parent[y] = x
            if peb[y] > 0 and y != u and y != v:
                z = y
                while z != root:
                    p = parent[z]
                    # reverse p -> z: drop z from p's out-edges (first occurrence, order kept)
                    s = 0
                    while out[p, s] != z:
                        s += 1
                    for q in range(s, outdeg[p] - 1):
                        out[p, q] = out[p, q + 1]
                    outdeg[p] -= 1
                    out[z, outdeg[z]] = p
                    outdeg[z] += 1
                    z = p
                peb[y] -= 1
                peb[root] += 1
                return True, nvis
            visited[nvis] = y
            nvis += 1
            if mark == 0 or dead[y] != mark:
                stack[top] = y
                top += 1
    return False, nvis


@njit(cache=True)
def _gather(a, b, need, k, peb, out, outdeg, seen, parent, stamp, stack, rigid, visited):
    """Gather ``need`` pebbles on the edge (a, b) by searches from ``a``, then ``b``, as
    ``_PebbleGame`` does; returns whether it could, and the search stamp reached."""
    while peb[a] + peb[b] < need:
        found = False
        if peb[a] < k:
            stamp += 1
            found, _ = _pebble_find(
                a, a, b, peb, out, outdeg, seen, parent, stamp, stack, rigid, 0, visited
            )
        if not found and peb[b] < k:
            stamp += 1
            found, _ = _pebble_find(
                b, a, b, peb, out, outdeg, seen, parent, stamp, stack, rigid, 0, visited
            )
        if not found:
            return False, stamp
    return True, stamp


@njit(cache=True)
def _pebble_play(n, e, k, l, multiplicity):
    """The pebble game and the component read-out of :func:`pebble_game_components` (the
    same steps as ``_PebbleGame`` and ``_read_components``). Returns the independent copies
    per edge and their sum (the rank; -1 if the invariant check failed), every edge's
    component, and the components' sorted nodes (flat) with their offsets."""
    m = e.shape[0]
    peb = np.full(n, k, dtype=np.int64)
    out = np.full((n, k), -1, dtype=np.int64)
    outdeg = np.zeros(n, dtype=np.int64)
    seen = np.zeros(n, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    stack = np.empty(n, dtype=np.int64)
    visited = np.empty(n, dtype=np.int64)
    rigid = np.zeros(n, dtype=np.int64)
    floppy = np.zeros(n, dtype=np.int64)
    stamp = 0
    independent = np.zeros(m, dtype=np.int64)
    for idx in range(m):
        a, b = e[idx, 0], e[idx, 1]
        for _ in range(multiplicity):
            # gather l + 1 pebbles on (a, b), then insert the copy
            ok, stamp = _gather(a, b, l + 1, k, peb, out, outdeg, seen, parent, stamp, stack,
                                rigid, visited)  # fmt: skip
            if not ok:
                break
            if peb[a] > 0:
                peb[a] -= 1
                out[a, outdeg[a]] = b
                outdeg[a] += 1
            else:
                peb[b] -= 1
                out[b, outdeg[b]] = a
                outdeg[b] += 1
            independent[idx] += 1
    ptr, nbr, nid = _small_adjacency(n, e)  # neighbours in edge order, each entry's edge row
    edge_component = np.full(m, -1, dtype=np.int64)
    nodes = np.empty(2 * m + n, dtype=np.int64)
    offsets = np.zeros(m + 1, dtype=np.int64)
    members = np.empty(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    ncomp = 0
    for e0 in range(m):
        if edge_component[e0] >= 0:
            continue
        u, v = e[e0, 0], e[e0, 1]
        # gather l pebbles on the base edge
        ok, stamp = _gather(u, v, l, k, peb, out, outdeg, seen, parent, stamp, stack, rigid,
                            visited)  # fmt: skip
        if not ok:
            return independent, -1, edge_component, nodes[:0], offsets[:1]
        mark = ncomp + 1
        rigid[u] = mark
        rigid[v] = mark
        members[0] = u
        members[1] = v
        count = 2
        queue[0] = u
        queue[1] = v
        top = 2
        while top > 0:
            top -= 1
            x = queue[top]
            for t in range(ptr[x], ptr[x + 1]):
                y = nbr[t]
                if rigid[y] == mark or floppy[y] == mark:
                    continue
                if peb[y] > 0:
                    floppy[y] = mark
                    continue
                stamp += 1
                found, nvis = _pebble_find(
                    y, u, v, peb, out, outdeg, seen, parent, stamp, stack, rigid, mark, visited
                )
                if found:
                    floppy[y] = mark
                    continue
                for s in range(nvis):
                    z = visited[s]
                    if rigid[z] != mark:
                        rigid[z] = mark
                        members[count] = z
                        count += 1
                        queue[top] = z
                        top += 1
        for s in range(count):
            z = members[s]
            for t in range(ptr[z], ptr[z + 1]):
                if rigid[nbr[t]] == mark and edge_component[nid[t]] < 0:
                    edge_component[nid[t]] = ncomp
        start = offsets[ncomp]
        if start + count > nodes.size:
            grown = np.empty(2 * nodes.size + count, dtype=np.int64)
            grown[:start] = nodes[:start]
            nodes = grown
        nodes[start : start + count] = np.sort(members[:count])
        offsets[ncomp + 1] = start + count
        ncomp += 1
    return independent, independent.sum(), edge_component, nodes, offsets[: ncomp + 1]


def pebble_game_components(
    n: int, edges: ArrayLike, k: int, l: int, multiplicity: int = 1
) -> PebbleComponents:
    """Generic rigid components of the ``(k, l)``-sparsity matroid by the pebble game.

    The multigraph carries ``multiplicity`` copies of each edge; for bearing problems in
    ``R^d`` use ``k = d``, ``l = d + 1``, ``multiplicity = d - 1`` (in 2-D: Laman's count).
    After the game has kept a maximal independent set, components are read off as in Jacobs
    and Hendrickson's 2-D cluster decomposition, generalised to ``(k, l)``: with ``l`` pebbles
    pinned on a base edge ``(u, v)``, a vertex ``w`` is in the base's component iff no pebble
    can be drawn to ``w`` (its reach is then a tight set containing ``u``, ``v`` and ``w``).
    Every vertex seen by a failed search is in the component too, and such vertices are never
    expanded again, so each component costs about one search per vertex plus one per boundary
    vertex. The game runs in compiled loops: 15 us a call for 10 nodes and 16 edges, checks
    included, against 90 us for the same game in Python (kept as ``_PebbleGame``); its results
    do not depend on the order of the searches.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Node pairs; a repeated pair is a further copy of the edge (a multigraph).
    k, l : int
        The sparsity counts, integers with ``1 <= k <= l < 2k``: every subgraph on ``n'``
        nodes keeps at most ``k n' - l`` independent edge copies.
    multiplicity : int, optional
        Copies of each edge, an integer ``>= 1``.

    Returns
    -------
    PebbleComponents
        The component of every edge, the components' nodes, the independent copies per edge
        and the generic rank.

    Raises
    ------
    ValueError
        If ``k``, ``l`` or ``multiplicity`` is not an integer, ``k <= l < 2k`` or
        ``multiplicity >= 1`` fails (one line naming it), or ``n`` or ``edges`` are invalid.

    Examples
    --------
    In 2-D (Laman, ``k = 2, l = 3``) the complete graph on four nodes is one rigid body with
    one redundant edge; a 4-cycle flexes, every edge its own component:

    >>> K4 = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    >>> pg = pebble_game_components(4, K4, 2, 3)
    >>> [c.tolist() for c in pg.components], pg.rank, pg.independent.tolist()
    ([[0, 1, 2, 3]], 5, [1, 1, 1, 1, 1, 0])
    >>> square = [[0, 1], [1, 2], [2, 3], [3, 0]]
    >>> [c.tolist() for c in pebble_game_components(4, square, 2, 3).components]
    [[0, 1], [1, 2], [2, 3], [0, 3]]
    """
    # Plain ints in range skip the checks (validate_count would return them unchanged): this
    # runs at every step of the rigid reward, where the three calls were a tenth of its cost.
    plain = type(k) is int and type(l) is int and type(multiplicity) is int
    if not (plain and k >= 1 and l >= 0 and multiplicity >= 1):
        k = validate_count(k, "k", minimum=1)
        l = validate_count(l, "l", minimum=0)
        multiplicity = validate_count(multiplicity, "multiplicity", minimum=1)
    if not k <= l < 2 * k:
        raise ValueError(f"k, l: need k <= l < 2k, got k={k}, l={l}")
    # A multigraph: repeated pairs are further copies of the edge.
    edges = validate_edges(n, edges, allow_empty=True, allow_duplicates=True)
    if n <= _COMPILED_PEBBLE_NODES:
        out = _pebble_play(n, edges, k, l, multiplicity)
        independent, rank, edge_component, nodes, offsets = out
        if rank < 0:
            raise AssertionError("pebble game invariant broken: cannot pin l pebbles on an edge")
        ends = offsets.tolist()
        return PebbleComponents(
            edge_component=edge_component,
            # disjoint slices of one fresh array: as independent as separate arrays
            components=[nodes[a:b] for a, b in zip(ends[:-1], ends[1:], strict=True)],
            independent=independent,
            rank=rank,
        )
    game = _PebbleGame(n, k, l)
    el = edges.tolist()
    independent = np.zeros(len(el), dtype=np.int64)
    for idx, (a, b) in enumerate(el):
        for _ in range(multiplicity):
            if not game.insert(a, b):
                break
            independent[idx] += 1
    edge_component, comps = _read_components(game, n, el)
    return PebbleComponents(
        edge_component=edge_component,
        components=comps,
        independent=independent,
        rank=int(independent.sum()),
    )


def _read_components(
    game: _PebbleGame, n: int, el: list[list[int]]
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The rigid components of a finished game: grow each from a base edge with ``l``
    pebbles pinned on it, over the vertices to which no pebble can be drawn (those seen by a
    failed search join too and are never expanded again). Returns every edge's component and
    the components' sorted nodes."""
    m = len(el)
    nbr: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for idx, (a, b) in enumerate(el):
        nbr[a].append((b, idx))
        nbr[b].append((a, idx))
    edge_component = np.full(m, -1, dtype=np.int64)
    comps: list[np.ndarray] = []
    rigid = [0] * n
    floppy = [0] * n
    peb = game.peb
    for e0 in range(m):
        if edge_component[e0] >= 0:
            continue
        u, v = el[e0]
        if not game.gather(u, v, game.l):
            raise AssertionError("pebble game invariant broken: cannot pin l pebbles on an edge")
        mark = len(comps) + 1
        rigid[u] = rigid[v] = mark
        members = [u, v]
        queue = [u, v]
        while queue:
            x = queue.pop()
            for y, _ in nbr[x]:
                if rigid[y] == mark or floppy[y] == mark:
                    continue
                seen: list[int] = []
                if peb[y] > 0 or game.find(y, u, v, rigid, mark, seen):
                    floppy[y] = mark
                    continue
                for z in seen:
                    if rigid[z] != mark:
                        rigid[z] = mark
                        members.append(z)
                        queue.append(z)
        cid = len(comps)
        for z in members:
            for y, idx in nbr[z]:
                if rigid[y] == mark and edge_component[idx] < 0:
                    edge_component[idx] = cid
        comps.append(np.array(sorted(members), dtype=np.int64))
    return edge_component, comps


def bar_rigid_components(
    n: int, edges: ArrayLike, positions: ArrayLike, tol: float = 1e-8
) -> list[np.ndarray]:
    """Rigid components of a 2-D bar-and-joint framework, from its infinitesimal flexes.

    Computed independently of the pebble game and of the bearing matrices. In 2-D the
    parallel-drawing constraint ``n_e . (x_j - x_i) = 0`` with ``n_e`` normal to the edge is
    the length-rigidity row of the configuration rotated by 90 degrees, so both have the same
    rank and the same rigid components on every configuration; trivial motions differ (scale
    there, rotation here). A node ``x`` belongs to the body of edge ``(a, b)`` iff every flex
    moves ``x`` by the rigid motion that the flex gives ``a`` and ``b``. Dense: meant for
    validation on up to a few hundred nodes.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Bars (node pairs).
    positions : array_like, shape (n, 2)
        The configuration.
    tol : float, optional
        Relative singular-value threshold of the rigidity matrix's null space, a finite
        number ``>= 0``.

    Returns
    -------
    list of ndarray
        For every edge, the sorted nodes of its rigid body.

    Raises
    ------
    ValueError
        If ``n``, ``edges`` or ``positions`` are invalid, or ``tol`` is not a finite number
        ``>= 0``.

    Examples
    --------
    A triangle with a pendant bar: the triangle's edges share one body, the pendant is its
    own.

    >>> P = np.array([[0.0, 0.0], [1.0, 0.0], [0.3, 0.9], [2.0, 1.0]])
    >>> [b.tolist() for b in bar_rigid_components(4, [[0, 1], [1, 2], [0, 2], [1, 3]], P)]
    [[0, 1, 2], [0, 1, 2], [0, 1, 2], [1, 3]]
    """
    edges = validate_edges(n, edges, allow_empty=True, allow_duplicates=True)
    tol = validate_number(tol, "tol", at_least=0.0)
    p = np.asarray(positions, dtype=float)
    if p.shape != (n, 2) or not np.all(np.isfinite(p)):
        raise ValueError(f"positions must be a finite ({n}, 2) array, got shape {p.shape}")
    m = len(edges)
    dvec = p[edges[:, 1]] - p[edges[:, 0]]
    R = np.zeros((m, 2 * n))
    rows = np.arange(m)
    for c in range(2):
        R[rows, 2 * edges[:, 0] + c] = -dvec[:, c]
        R[rows, 2 * edges[:, 1] + c] = dvec[:, c]
    F = scipy.linalg.null_space(R / np.linalg.norm(dvec, axis=1)[:, None], rcond=tol)
    vel = F.reshape(n, 2, -1)  # vel[x, :, f]: velocity of node x in flex f
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    scale = np.abs(F).max() if F.size else 1.0
    out = []
    for a, b in edges:
        rel = p[b] - p[a]
        # The flex's angular velocity from the pair (a, b); the edge keeps |rel| fixed so the
        # relative velocity is perpendicular to rel.
        omega = np.einsum("c,cf->f", J @ rel, vel[b] - vel[a]) / (rel @ rel)
        pred = vel[a][None] + np.einsum("cd,xd,f->xcf", J, p - p[a], omega)
        dev = np.abs(pred - vel).max(axis=(1, 2))
        out.append(np.flatnonzero(dev <= 1e-6 * scale))
    return out
