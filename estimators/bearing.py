"""Bearing-based localization and maximal rigid components (Kennedy, Daniilidis, Naroditsky,
Taylor, "Identifying maximal rigid components in bearing-based localization").

Two problems, both solved up to the transformations the measurements cannot see:

* **Global bearings** (Sec. III): every node measures unit directions to some others in a
  common frame (a compass). Positions are recovered up to translation and scale from the linear
  system ``A x = 0`` (eq. 1-3); :func:`global_bearing_embedding` solves it and
  :func:`rigid_components` splits a flexible problem into its maximal rigid subproblems
  (Theorems 2-3).
* **Relative bearings** in 2-D (Sec. IV): nodes measure only angles between pairs of others;
  triangles give positive semidefinite constraints (Theorem 5) and the embedding of each rigid
  triangulated component comes from the four smallest eigenvectors (eq. 26).

Conventions (``DESIGN.md``): positions are ``(n, d)`` arrays, the stacked vector ``x`` is
node-major (``x[d*i + c]`` is coordinate ``c`` of node ``i``), angles in radians, 2-D
rotations counter-clockwise. Results are small frozen dataclasses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from teamloc.estimators.rigidity import pebble_game_components

__all__ = [
    "GlobalBearingResult",
    "RigidComponent",
    "bearing_constraint_matrix",
    "global_bearing_embedding",
    "rigid_components",
    "rigid_components_reference",
]

# Above this many unknowns the spectral problems switch from dense eigh to sparse shift-invert
# Lanczos; dense eigh on 1200 x 1200 takes a few tenths of a second here.
_DENSE_LIMIT = 1200
# A flexible problem's null space can be huge; the sparse path stops widening its search here
# and reports the null-space dimension as a lower bound instead of an exact count.
_SPARSE_MAX_MODES = 64


# --------------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------------


def _check_n(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise ValueError(f"n must be an integer number of nodes, got {n!r}")
    if n < 2:
        raise ValueError(f"n must be at least 2 nodes, got {n}")
    return int(n)


def _check_edges(n: int, edges, name: str = "edges") -> np.ndarray:
    e = np.asarray(edges)
    if e.size == 0:
        raise ValueError(f"{name} is empty: at least one measured edge is needed")
    if e.ndim != 2 or e.shape[1] != 2:
        raise ValueError(f"{name} must have shape (m, 2), got {e.shape}")
    if not np.issubdtype(e.dtype, np.integer):
        if not np.all(np.isfinite(e)) or np.any(e != np.round(e)):
            raise ValueError(f"{name} must hold integer node indices")
    e = e.astype(np.int64)
    if e.min() < 0 or e.max() >= n:
        raise ValueError(
            f"{name} holds node indices outside [0, {n}): min {e.min()}, max {e.max()}"
        )
    loops = np.flatnonzero(e[:, 0] == e[:, 1])
    if loops.size:
        raise ValueError(f"{name} has self-loops (i == j) at rows {loops[:5].tolist()}")
    return e


def _check_directions(directions, m: int, d: int) -> np.ndarray:
    if d not in (2, 3):
        raise ValueError(f"d must be 2 or 3, got {d!r}")
    u = np.asarray(directions, dtype=float)
    if u.shape != (m, d):
        raise ValueError(f"directions must have shape (m, d) = ({m}, {d}), got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise ValueError("directions contain NaN or inf")
    norm = np.linalg.norm(u, axis=1)
    bad = np.flatnonzero(norm < 1e-12)
    if bad.size:
        raise ValueError(f"directions has zero-length rows at {bad[:5].tolist()}")
    # Unit vectors are the contract; normalising also accepts displacement vectors.
    return u / norm[:, None]


def _check_weights(weights, m: int, name: str = "weights") -> np.ndarray:
    if weights is None:
        return np.ones(m)
    w = np.asarray(weights, dtype=float)
    if w.shape != (m,):
        raise ValueError(f"{name} must have shape ({m},), got {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError(f"{name} must be finite and positive")
    return w


# --------------------------------------------------------------------------------------------
# the constraint matrix A (eq. 2-3) and its small singular modes
# --------------------------------------------------------------------------------------------


def _complement_basis(u: np.ndarray) -> np.ndarray:
    """Orthonormal bases of the orthogonal complement of each unit row of ``u``: (m, d-1, d)."""
    if u.shape[1] == 2:
        return np.stack([-u[:, 1], u[:, 0]], axis=1)[:, None, :]
    # Cross with the coordinate axis least aligned with u: never near-parallel.
    axis = np.eye(3)[np.argmin(np.abs(u), axis=1)]
    a = np.cross(u, axis)
    a /= np.linalg.norm(a, axis=1)[:, None]
    b = np.cross(u, a)
    return np.stack([a, b], axis=1)


def bearing_constraint_matrix(
    n: int, edges, directions, weights=None, *, _checked: bool = False
) -> sp.csr_matrix:
    """The sparse constraint matrix ``A`` of eq. 2-3: ``A x = 0`` iff every edge vector
    ``x_j - x_i`` is parallel to its measured direction.

    The paper stacks the 3 rows of the cross-product matrix ``[d]_x`` per edge (rank 2) in 3-D.
    Here each edge contributes ``d - 1`` rows, an orthonormal basis of the complement of its
    direction: the same constraint and the same ``A^T A = sum (I - d d^T)`` (Brand's H_E,
    Theorem 1), without the redundant row. ``weights`` (one per edge, e.g. inverse variances)
    scale the rows by ``sqrt(w)``. Shape ``((d-1) m, d n)``, node-major columns.
    """
    if not _checked:
        n = _check_n(n)
        e = _check_edges(n, edges)
        u = np.asarray(directions, dtype=float)
        d = u.shape[1] if u.ndim == 2 else -1
        u = _check_directions(u, len(e), d)
        w = _check_weights(weights, len(e))
    else:
        e, u, w = edges, directions, weights
    m, d = u.shape
    basis = _complement_basis(u) * np.sqrt(w)[:, None, None]  # (m, d-1, d)
    r = d - 1
    rows = np.broadcast_to(np.arange(m * r).reshape(m, r, 1), (m, r, d))
    cols_i = d * e[:, 0, None, None] + np.arange(d)[None, None, :]
    cols_j = d * e[:, 1, None, None] + np.arange(d)[None, None, :]
    data = np.concatenate([(-basis).ravel(), basis.ravel()])
    row = np.concatenate([rows.ravel(), rows.ravel()])
    col = np.concatenate(
        [np.broadcast_to(cols_i, (m, r, d)).ravel(), np.broadcast_to(cols_j, (m, r, d)).ravel()]
    )
    return sp.csr_matrix((data, (row, col)), shape=(m * r, d * n))


def _translation_basis(n: int, d: int) -> np.ndarray:
    """Orthonormal translations in node-major coordinates: (d n, d)."""
    t = np.zeros((d * n, d))
    for c in range(d):
        t[c::d, c] = 1.0 / np.sqrt(n)
    return t


@dataclass(frozen=True)
class _Modes:
    values: np.ndarray  # Rayleigh quotients, ascending
    vectors: np.ndarray  # (N, k) orthonormal, orthogonal to translations
    exact_count: bool  # False when the search stopped before the modes left the null space


def _smallest_modes(
    L: sp.spmatrix, n: int, d: int, k: int, null_level: float | None = None
) -> _Modes:
    """The ``k`` smallest eigenpairs of the PSD matrix ``L`` (node-major, ``d`` coordinates per
    node) on the orthogonal complement of the translations, which ``L`` annihilates exactly.

    With ``null_level`` set, more modes are computed until one exceeds it, so that the caller
    can count the numerical null space (dense: all modes; sparse: widening up to a cap).

    Dense path: translations are shifted above the spectrum (``L + mu T T^T``). Sparse path:
    Lanczos on ``P (L + delta I)^{-1} P`` (``P`` the projector off the translations), whose
    largest eigenvalues are ``1 / (lambda + delta)``; eigenvalues are then recomputed as Rayleigh
    quotients, which are accurate even where ``1/(lambda + delta)`` is not.
    """
    N = L.shape[0]
    kmax = N - d
    k = min(k, kmax)
    T = _translation_basis(n, d)
    if N <= _DENSE_LIMIT:
        Ld = L.toarray()
        mu = np.abs(Ld).sum(axis=1).max() + 1.0
        vals, vecs = np.linalg.eigh(Ld + mu * (T @ T.T))
        keep = vals < mu * (1 - 1e-9)
        vals, vecs = vals[keep][:kmax], vecs[:, keep][:, :kmax]
        if null_level is not None:
            above = np.flatnonzero(vals > null_level)
            k = max(k, above[0] + 1 if above.size else kmax)
        vals, vecs = vals[:k], vecs[:, :k]
        vals = np.maximum(np.einsum("ik,ik->k", vecs, L @ vecs), 0.0)
        return _Modes(vals, vecs, True)

    scale = float(L.diagonal().mean()) or 1.0
    delta = 1e-9 * scale
    lu = spla.splu(sp.csc_matrix(L + delta * sp.identity(N)), permc_spec="MMD_AT_PLUS_A")

    def op(b: np.ndarray) -> np.ndarray:
        b = b - T @ (T.T @ b)
        y = lu.solve(b)
        return y - T @ (T.T @ y)

    rng = np.random.default_rng(0)
    v0 = rng.standard_normal(N)
    while True:
        A = spla.LinearOperator((N, N), matvec=op, matmat=op, dtype=float)
        _, vecs = spla.eigsh(A, k=k, which="LA", v0=v0 - T @ (T.T @ v0), tol=1e-10)
        vecs -= T @ (T.T @ vecs)
        vecs, _ = np.linalg.qr(vecs)
        vals = np.maximum(np.einsum("ik,ik->k", vecs, L @ vecs), 0.0)
        order = np.argsort(vals)
        vals, vecs = vals[order], vecs[:, order]
        done = null_level is None or vals[-1] > null_level or k >= kmax
        if done or k >= _SPARSE_MAX_MODES:
            return _Modes(vals, vecs, done)
        k = min(4 * k, kmax, _SPARSE_MAX_MODES)


# --------------------------------------------------------------------------------------------
# global bearings: embedding (Sec. III)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GlobalBearingResult:
    """Embedding from global bearings.

    Attributes
    ----------
    positions : (n, d) one solution of ``A x = 0`` (least squares under noise): centroid at the
        origin; scaled to metres by ``ranges`` when given, otherwise to RMS distance 1 from the
        centroid. The sign is chosen so that most edges point along their measured direction.
    nullspace_dim : dimension of the numerical null space of ``A`` including the ``d``
        translations: ``d + 1`` for a consistent rigid problem, more when flexible, ``d`` when
        noise leaves no exact scale mode (see ``mode_residuals``).
    rigid : the graph is connected and at most one non-translation mode is null, i.e. the
        embedding is unique up to translation and scale.
    residual : RMS over edges of the perpendicular misfit ``|(I - d d^T)(x_j - x_i)|`` of
        ``positions`` (metres when scaled by ``ranges``).
    eigenvalues : the smallest eigenvalues of ``A^T A`` off the translations (those computed).
    mode_residuals : the same modes as RMS perpendicular misfit per edge for an embedding of
        RMS radius 1, the dimensionless quantity compared with ``tol``.
    nullspace_exact : False when a large flexible problem's null space was only bounded below.
    connected : whether the measurement graph is connected.
    n_reversed : edges whose embedded vector points against the measured direction (only
        possible on flexible or inconsistent problems, since ``A`` sees lines, not senses).
    scale : the factor applied to the RMS-radius-1 embedding (1.0 without ``ranges``).
    """

    positions: np.ndarray
    nullspace_dim: int
    rigid: bool
    residual: float
    eigenvalues: np.ndarray
    mode_residuals: np.ndarray
    nullspace_exact: bool
    connected: bool
    n_reversed: int
    scale: float


def _is_connected(n: int, edges: np.ndarray) -> bool:
    g = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    return csgraph.connected_components(g, directed=False)[0] == 1


def _orient_and_normalise(x: np.ndarray, edges: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Centre, scale to RMS radius 1 and pick the sign that agrees with the measured senses."""
    x = x - x.mean(axis=0)
    rms = np.sqrt((x**2).sum(axis=1).mean())
    if rms > 0:
        x = x / rms
    if np.einsum("kc,kc->", x[edges[:, 1]] - x[edges[:, 0]], u) < 0:
        x = -x
    return x


def _mode_residuals(values: np.ndarray, n: int, m: int) -> np.ndarray:
    # A unit-norm mode scaled to RMS radius 1 has |x|^2 = n, so x^T L x = n lambda over m edges.
    return np.sqrt(values * n / m)


def global_bearing_embedding(
    n: int,
    edges,
    directions,
    d: int = 2,
    ranges=None,
    *,
    weights=None,
    tol: float = 1e-6,
) -> GlobalBearingResult:
    """Positions from bearings measured in a common frame (Kennedy et al. Sec. III).

    Solves ``A x = 0`` (eq. 3) for the stacked positions; the solution space is ``x = N w``
    (eq. 11) with ``N`` the null space of ``A`` (equivalently the zero eigenvectors of Brand's
    ``H_E = A^T A``, Theorem 1). It always holds the ``d`` translations; a rigid problem adds
    exactly one more direction, the embedding itself (scale). Under noise the embedding is the
    eigenvector of the smallest eigenvalue of ``A^T A`` orthogonal to the translations: the
    least-squares solution of eq. 4 at unit norm. Large problems use a sparse shift-invert
    Lanczos solver.

    Parameters
    ----------
    n : number of nodes.
    edges : (m, 2) int, ``edges[k] = (i, j)``; duplicates and both senses are allowed.
    directions : (m, d) unit vectors from node ``edges[k][0]`` to ``edges[k][1]`` in the common
        frame (rows are normalised; zero rows are rejected).
    d : 2 or 3.
    ranges : optional (m,) measured lengths of the edges, NaN where unmeasured; when given, the
        scale is the least-squares fit of the embedded lengths to the finite ranges.
    weights : optional (m,) positive edge weights (e.g. inverse bearing variances).
    tol : a mode is null when its RMS perpendicular misfit per edge, at RMS radius 1, is at most
        ``tol`` (about an angle in radians times a relative edge length). Noise-free data give
        about 1e-15; with noisy bearings set ``tol`` above the noise to count the scale mode.
    """
    n = _check_n(n)
    e = _check_edges(n, edges)
    u = _check_directions(directions, len(e), d)
    w = _check_weights(weights, len(e))
    if not np.isfinite(tol) or tol < 0:
        raise ValueError(f"tol must be a finite non-negative number, got {tol!r}")
    rng_ = None
    if ranges is not None:
        rng_ = np.asarray(ranges, dtype=float)
        if rng_.shape != (len(e),):
            raise ValueError(f"ranges must have shape ({len(e)},), got {rng_.shape}")
        known = np.isfinite(rng_)
        if not known.any():
            raise ValueError("ranges has no finite entry: nothing to fix the scale with")
        if np.any(rng_[known] <= 0):
            raise ValueError("ranges must be positive where given")

    m = len(e)
    A = bearing_constraint_matrix(n, e, u, w, _checked=True)
    L = (A.T @ A).tocsr()
    # Converting the dimensionless tol into an eigenvalue threshold (inverse of _mode_residuals).
    null_level = tol**2 * m / n
    modes = _smallest_modes(L, n, d, 2, null_level=null_level)
    res = _mode_residuals(modes.values, n, m)
    n_null = int(np.count_nonzero(res <= tol))
    connected = _is_connected(n, e)

    x = _orient_and_normalise(modes.vectors[:, 0].reshape(n, d), e, u)
    scale = 1.0
    if rng_ is not None:
        known = np.isfinite(rng_)
        lengths = np.linalg.norm(x[e[known, 1]] - x[e[known, 0]], axis=1)
        denom = float(lengths @ lengths)
        if denom <= 0:
            raise ValueError("the edges with ranges have zero length in the embedding")
        scale = float(lengths @ rng_[known]) / denom
        x = x * scale
    dx = x[e[:, 1]] - x[e[:, 0]]
    perp = dx - np.einsum("kc,kc->k", dx, u)[:, None] * u
    residual = float(np.sqrt((perp**2).sum(axis=1).mean()))
    n_reversed = int(np.count_nonzero(np.einsum("kc,kc->k", dx, u) < 0))

    return GlobalBearingResult(
        positions=x,
        nullspace_dim=d + n_null,
        rigid=bool(connected and n_null <= 1),
        residual=residual,
        eigenvalues=modes.values,
        mode_residuals=res,
        nullspace_exact=modes.exact_count,
        connected=connected,
        n_reversed=n_reversed,
        scale=scale,
    )


# --------------------------------------------------------------------------------------------
# global bearings: maximal rigid components (Sec. III-A, Theorems 2-3)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RigidComponent:
    """One maximal rigid subproblem of a global-bearing problem.

    Attributes
    ----------
    nodes : sorted node indices.
    edges : indices into the input edges (all edges among ``nodes`` that belong to it).
    positions : (len(nodes), d) its embedding, rows aligned with ``nodes``: centred, RMS radius
        1, sign agreeing with the measured senses (translation and scale are free).
    residual : RMS perpendicular misfit per edge of ``positions`` (0 up to rounding without
        noise).
    flex_residual : the same for the next mode, the smallest flex; a component is rigid when it
        exceeds ``tol`` (``inf`` for two-node components, which cannot flex).
    degenerate : the component came from splitting a generically rigid component that flexes
        on the actual directions (collinear nodes, concurrent connecting lines, ...).
    """

    nodes: np.ndarray
    edges: np.ndarray
    positions: np.ndarray
    residual: float
    flex_residual: float
    degenerate: bool = False


def _local_problem(e: np.ndarray, nodes: np.ndarray, edge_idx: np.ndarray, n: int):
    """Relabel a subproblem's edges to local node indices 0..len(nodes)-1."""
    local = np.full(n, -1, dtype=np.int64)
    local[nodes] = np.arange(len(nodes))
    return local[e[edge_idx]]


def _embed_subproblem(
    e_loc: np.ndarray, u: np.ndarray, n_loc: int, d: int
) -> tuple[np.ndarray, float, float]:
    """Smallest two modes of a connected subproblem: (positions, residual, flex_residual)."""
    m = len(e_loc)
    A = bearing_constraint_matrix(n_loc, e_loc, u, np.ones(m), _checked=True)
    modes = _smallest_modes((A.T @ A).tocsr(), n_loc, d, 2)
    res = _mode_residuals(modes.values, n_loc, m)
    x = _orient_and_normalise(modes.vectors[:, 0].reshape(n_loc, d), e_loc, u)
    return x, float(res[0]), float(res[1]) if len(res) > 1 else np.inf


def _pair_components(
    groups: list[np.ndarray], e: np.ndarray, u: np.ndarray, degenerate: bool = False
) -> list[RigidComponent]:
    """Two-node components, vectorised: the relative direction is the principal axis of the
    (sense-aligned) measured directions, the least-squares solution of eq. 4 for two nodes."""
    if not groups:
        return []
    d = u.shape[1]
    idx = np.concatenate(groups)
    owner = np.repeat(np.arange(len(groups)), [len(g) for g in groups])
    first = np.array([e[g[0], 0] for g in groups])
    sense = np.where(e[idx, 0] == first[owner], 1.0, -1.0)
    v = u[idx] * sense[:, None]
    S = np.zeros((len(groups), d, d))
    np.add.at(S, owner, v[:, :, None] * v[:, None, :])
    _, vecs = np.linalg.eigh(S)
    axis = vecs[:, :, -1]
    mean = np.zeros((len(groups), d))
    np.add.at(mean, owner, v)
    axis *= np.where(np.einsum("gc,gc->g", axis, mean) < 0, -1.0, 1.0)[:, None]
    # Residual per edge: |v x axis| at unit half-length (RMS radius 1 puts the nodes at +-axis,
    # so edge length 2).
    perp = v - np.einsum("kc,kc->k", v, axis[owner])[:, None] * axis[owner]
    sq = np.zeros(len(groups))
    np.add.at(sq, owner, 4 * (perp**2).sum(axis=1))
    counts = np.bincount(owner, minlength=len(groups))
    out = []
    for g, (a, c) in enumerate(zip(first, axis, strict=True)):
        b = e[groups[g][0], 1]
        nodes, pos = (
            (np.array([a, b]), np.stack([-c, c]))
            if a < b
            else (
                np.array([b, a]),
                np.stack([c, -c]),
            )
        )
        out.append(
            RigidComponent(
                nodes,
                np.sort(groups[g]),
                pos,
                float(np.sqrt(sq[g] / counts[g])),
                np.inf,
                degenerate,
            )
        )
    return out


def _make_components(
    n: int,
    e: np.ndarray,
    u: np.ndarray,
    edge_groups: list[np.ndarray],
    degenerate: bool,
) -> list[RigidComponent]:
    """Embed each edge group as one rigid component (the caller vouches for rigidity)."""
    pairs, out = [], []
    for g in edge_groups:
        nodes = np.unique(e[g])
        if len(nodes) == 2:
            pairs.append(g)
            continue
        e_loc = _local_problem(e, nodes, g, n)
        x, r0, r1 = _embed_subproblem(e_loc, u[g], len(nodes), u.shape[1])
        out.append(RigidComponent(nodes, np.sort(g), x, r0, r1, degenerate))
    return out + _pair_components(pairs, e, u, degenerate)


def _sorted(components: list[RigidComponent]) -> list[RigidComponent]:
    return sorted(components, key=lambda c: int(c.edges[0]))


def _validate_components_input(n, edges, directions, tol):
    n = _check_n(n)
    e = _check_edges(n, edges)
    u = np.asarray(directions, dtype=float)
    if u.ndim != 2:
        raise ValueError(f"directions must have shape (m, d), got {u.shape}")
    u = _check_directions(u, len(e), u.shape[1])
    if not np.isfinite(tol) or tol < 0:
        raise ValueError(f"tol must be a finite non-negative number, got {tol!r}")
    return n, e, u


def rigid_components(n: int, edges, directions, tol: float = 1e-6) -> list[RigidComponent]:
    """Maximal rigid subproblems of a global-bearing problem (Theorems 2-3), fast.

    The components' edge sets partition the edges (Theorem 2); each component is embedded up
    to translation and scale. Definition used: a node set ``V`` with its edges is rigid when the
    subproblem restricted to them has exactly the ``d + 1`` trivial solutions.

    Method: (1) the pebble game (:mod:`teamloc.estimators.rigidity`) finds the generic rigid
    components from the graph alone, in about linear time; (2) each component with three or
    more nodes is checked on the actual directions: its second-smallest mode off the
    translations must have RMS misfit above ``tol`` (``tol`` as in
    :func:`global_bearing_embedding`); (3) a component that flexes (non-generic geometry) is
    split with the Theorem-3 method on that subproblem alone (:func:`rigid_components_reference`)
    and flagged ``degenerate``. Numerically rigid subsets are generically rigid, so they always
    lie inside one generic component and this refinement finds them all.

    This replaces the paper's ``O(k n^3)`` null-space scan of the whole problem. It avoids the
    parallelogram trap: edges whose lengths keep constant ratios in every solution (opposite
    sides of a parallelogram) are not thereby rigid together; only shared rigid bodies are.

    Under noise a redundantly constrained component has no exact scale mode; it is still one
    component (its flex modes stay large), embedded by least squares.
    """
    n, e, u = _validate_components_input(n, edges, directions, tol)
    d = u.shape[1]
    pg = pebble_game_components(n, e, k=d, l=d + 1, multiplicity=d - 1)
    order = np.argsort(pg.edge_component, kind="stable")
    bounds = np.flatnonzero(np.diff(pg.edge_component[order])) + 1
    groups = np.split(order, bounds)

    out: list[RigidComponent] = []
    pairs = []
    for g, nodes in zip(groups, pg.components, strict=True):
        if len(nodes) == 2:
            pairs.append(g)
            continue
        e_loc = _local_problem(e, nodes, g, n)
        x, r0, r1 = _embed_subproblem(e_loc, u[g], len(nodes), d)
        if r1 > tol:
            out.append(RigidComponent(nodes, np.sort(g), x, r0, r1))
            continue
        for sub in rigid_components_reference(len(nodes), e_loc, u[g], tol=tol):
            out.append(
                RigidComponent(
                    nodes[sub.nodes],
                    np.sort(g[sub.edges]),
                    sub.positions,
                    sub.residual,
                    sub.flex_residual,
                    True,
                )
            )
    return _sorted(out + _pair_components(pairs, e, u))


def rigid_components_reference(
    n: int, edges, directions, tol: float = 1e-6
) -> list[RigidComponent]:
    """Maximal rigid subproblems by the paper's Theorem-3 method: the reference (test oracle)
    for :func:`rigid_components`. Dense; ``O(m n k)`` per connected component here (the paper
    builds a full ``n x n`` cosine matrix per node, ``O(k n^3)``).

    For each connected component, ``N`` is an orthonormal basis of the numerical null space of
    ``A`` off the translations (modes with RMS misfit at most ``tol``; under noise at least the
    smallest mode, as the paper prescribes). Anchoring node ``i`` at the origin (eq. 13) gives
    each node ``j`` the ``d x k`` block ``B_j = N_j - N_i`` with ``x_j - x_i = B_j w``. Then
    ``j`` is rigidly attached to ``i`` iff ``B_j`` has rank one (``x_j - x_i = (c^T w) p_j``: the
    component can only scale), and ``j, k`` share a component with ``i`` iff their blocks share
    the row direction ``c`` (eq. 15).

    Correction to the paper: Theorem 3 compares the x, y, z rows of ``j`` and ``k`` pairwise
    and allows a different ratio per coordinate; per-coordinate parallelism is necessary but not
    sufficient, and is ill-defined for zero rows (nodes aligned with ``i`` along an axis). The
    test used here is that all ``2d`` rows of ``[B_j; B_k]`` span one direction.

    An edge ``(i, j)`` belongs to the component ``{i} U {k : B_k parallel to B_j}`` of anchor
    ``i``. A node whose block vanishes is forced onto ``i`` (contradictory, noisy constraints);
    its edges to ``i`` then form a two-node component.
    """
    n, e, u = _validate_components_input(n, edges, directions, tol)
    d = u.shape[1]
    m_all = len(e)
    par_tol = max(1e-6, tol)
    g = sp.coo_matrix((np.ones(m_all), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = csgraph.connected_components(g, directed=False)
    edge_label = label[e[:, 0]]
    groups: dict[tuple[int, ...], list[int]] = {}
    for c in np.unique(edge_label):
        cedges = np.flatnonzero(edge_label == c)
        nodes = np.flatnonzero(label == c)
        nc = len(nodes)
        e_loc = _local_problem(e, nodes, cedges, n)
        if nc == 2:
            groups.setdefault(tuple(nodes.tolist()), []).extend(cedges.tolist())
            continue
        A = bearing_constraint_matrix(nc, e_loc, u[cedges], np.ones(len(cedges)), _checked=True)
        L = (A.T @ A).toarray()
        T = _translation_basis(nc, d)
        mu = np.abs(L).sum(axis=1).max() + 1.0
        vals, vecs = np.linalg.eigh(L + mu * (T @ T.T))
        keep = vals < mu * (1 - 1e-9)
        vals, vecs = vals[keep], vecs[:, keep]
        res = _mode_residuals(np.maximum(vals, 0), nc, len(cedges))
        k = max(1, int(np.count_nonzero(res <= tol)))
        B = vecs[:, :k].reshape(nc, d, k)
        scale = np.abs(B).max()
        for a in range(nc):
            D = B - B[a]  # eq. 13: node a at the origin
            gram = np.einsum("jck,jdk->jcd", D, D)
            s2, gv = np.linalg.eigh(gram)
            s1 = np.sqrt(np.maximum(s2[:, -1], 0))
            rank1 = (s1 > 1e-9 * scale) & (
                np.sqrt(np.maximum(s2[:, -2], 0)) <= par_tol * np.maximum(s1, 1e-300)
            )
            dirs = np.einsum("jck,jc->jk", D, gv[:, :, -1]) / np.maximum(s1, 1e-300)[:, None]
            mine = np.flatnonzero(e_loc[:, 0] == a)
            for kk in mine:
                b = e_loc[kk, 1]
                if not rank1[b]:
                    key = (a, b)
                else:
                    cos = np.abs(dirs @ dirs[b])
                    same = rank1 & (np.sqrt(np.maximum(1 - cos**2, 0)) <= par_tol)
                    key = tuple(np.union1d(np.flatnonzero(same), [a]).tolist())
                groups.setdefault(tuple(nodes[list(key)].tolist()), []).append(int(cedges[kk]))
    edge_groups = [np.array(sorted(v), dtype=np.int64) for v in groups.values()]
    # Nodes are the endpoints of a component's edges (the contract), not the anchor's whole
    # parallel class, so that both methods report the same thing.
    return _sorted(_make_components(n, e, u, edge_groups, degenerate=False))
