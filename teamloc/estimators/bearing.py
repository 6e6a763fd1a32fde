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

Conventions: positions are ``(n, d)`` arrays, the stacked vector ``x`` is
node-major (``x[d*i + c]`` is coordinate ``c`` of node ``i``), angles in radians, 2-D
rotations counter-clockwise. Results are small frozen dataclasses.

Where this departs from the paper (each is explained where it is implemented):

* eq. 2: ``d - 1`` orthonormal rows per edge instead of the 3 cross-product rows (same
  ``A^T A``);
* Theorem 3: the paper's per-coordinate row-parallelism test is necessary but not sufficient;
  the rank-one test of a node's whole block is used. The paper's ``O(k n^3)`` scan is kept only
  as the reference; :func:`rigid_components` uses a pebble game plus a numeric check;
* eq. 16-18 with counter-clockwise angles need ``R_{theta - pi/2}`` for Theorem 5's matrix to
  be positive (not negative) semidefinite, and eq. 24's last term is ``cos(2 t_i + 2 t_j)``;
* the transitive extension also accepts triangles with two implied angles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike

from teamloc.estimators.graphs import (
    MAX_WEIGHT,
    as_float_array,
    shown,
    validate_edges,
    validate_node_count,
    validate_number,
    validate_weights,
)
from teamloc.estimators.rigidity import pebble_game_components
from teamloc.geometry import rot2

__all__ = [
    "GlobalBearingResult",
    "RelativeBearingResult",
    "RelativeComponent",
    "RigidComponent",
    "angle_constraint_matrix",
    "bearing_constraint_matrix",
    "global_bearing_embedding",
    "relative_bearing_embedding",
    "rigid_components",
    "rigid_components_reference",
    "triangle_constraint_matrix",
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


def _check_edges(n: int, edges) -> tuple[int, np.ndarray]:
    """Bearing problems take measured rows, not graph edges: a pair may be measured several
    times and from both ends, so duplicates (in either sense) are accepted."""
    n = validate_node_count(n, minimum=2)  # not None: the embedding needs the node count
    e = validate_edges(n, edges, allow_duplicates=True, min_nodes=2)
    return n, e


def _check_directions(directions, m: int, d: int) -> np.ndarray:
    if isinstance(d, bool) or not isinstance(d, int | np.integer) or d not in (2, 3):
        raise ValueError(f"d must be 2 or 3, got {shown(d)}")
    u = as_float_array(directions, "directions")
    if u.shape != (m, d):
        raise ValueError(f"directions must have shape (m, d) = ({m}, {d}), got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise ValueError("directions contain NaN or inf")
    # Rows of 1e308 overflow the norm (inf: the row became 0 or NaN, and an eigen-solver
    # failed to converge - found by the fuzz tests); such rows are scaled down first.
    scale = np.abs(u).max(axis=1, initial=0.0)
    u = np.where(scale[:, None] > 1e150, u / np.maximum(scale, 1.0)[:, None], u)
    norm = np.linalg.norm(u, axis=1)
    bad = np.flatnonzero(norm < 1e-12)
    if bad.size:
        raise ValueError(f"directions has zero-length rows at {bad[:5].tolist()}")
    # Unit vectors are the contract; normalising also accepts displacement vectors.
    return u / norm[:, None]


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
    n: int,
    edges: ArrayLike,
    directions: ArrayLike,
    weights: ArrayLike | None = None,
    *,
    _checked: bool = False,
) -> sp.csr_matrix:
    """The sparse constraint matrix ``A`` of eq. 2-3.

    ``A x = 0`` iff every edge vector ``x_j - x_i`` is parallel to its measured direction.
    The paper stacks the 3 rows of the cross-product matrix ``[d]_x`` per edge (rank 2) in
    3-D. Here each edge contributes ``d - 1`` rows, an orthonormal basis of the complement of
    its direction: the same constraint and the same ``A^T A = sum (I - d d^T)`` (Brand's H_E,
    Theorem 1), without the redundant row.

    Parameters
    ----------
    n : int
        Number of nodes, at least 2.
    edges : array_like, shape (m, 2)
        Measured pairs ``(i, j)``; a pair may appear more than once and in both senses.
    directions : array_like, shape (m, d)
        Directions from ``i`` to ``j`` (normalised here), ``d`` 2 or 3.
    weights : array_like, shape (m,), optional
        Positive edge weights (e.g. inverse variances); rows are scaled by ``sqrt(w)``.
    _checked : bool, optional
        Internal: the inputs are already validated arrays (skips the checks).

    Returns
    -------
    scipy.sparse.csr_matrix, shape ((d-1) m, d n)
        ``A``, node-major columns (``x[d*i + c]`` is coordinate ``c`` of node ``i``).

    Raises
    ------
    ValueError
        If ``n``, ``edges``, ``directions`` or ``weights`` are invalid.

    Examples
    --------
    >>> P = np.array([[0.0, 0.0], [2.0, 0.0], [0.5, 1.5]])
    >>> e = np.array([[0, 1], [1, 2], [2, 0]])
    >>> A = bearing_constraint_matrix(3, e, P[e[:, 1]] - P[e[:, 0]])
    >>> A.shape, float(np.abs(A @ P.ravel()).max())
    ((3, 6), 0.0)
    """
    if not _checked:
        n, e = _check_edges(n, edges)
        u = as_float_array(directions, "directions")
        d = u.shape[1] if u.ndim == 2 else -1
        u = _check_directions(u, len(e), d)
        w = validate_weights(weights, len(e), at_most=MAX_WEIGHT)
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
        return _Modes(values=vals, vectors=vecs, exact_count=True)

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
            return _Modes(values=vals, vectors=vecs, exact_count=done)
        k = min(4 * k, kmax, _SPARSE_MAX_MODES)


# --------------------------------------------------------------------------------------------
# global bearings: embedding (Sec. III)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GlobalBearingResult:
    """Embedding from global bearings.

    Attributes
    ----------
    positions
        (n, d) one solution of ``A x = 0`` (least squares under noise): centroid at the
        origin; scaled to metres by ``ranges`` when given, otherwise to RMS distance 1 from the
        centroid. The sign is chosen so that most edges point along their measured direction.
    nullspace_dim
        dimension of the numerical null space of ``A`` including the ``d``
        translations: ``d + 1`` for a consistent rigid problem, more when flexible, ``d`` when
        noise leaves no exact scale mode (see ``mode_residuals``).
    rigid
        the graph is connected and at most one non-translation mode is null, i.e. the
        embedding is unique up to translation and scale.
    residual
        RMS over edges of the perpendicular misfit ``|(I - d d^T)(x_j - x_i)|`` of
        ``positions`` (metres when scaled by ``ranges``).
    eigenvalues
        the smallest eigenvalues of ``A^T A`` off the translations (those computed).
    mode_residuals
        the same modes as RMS perpendicular misfit per edge for an embedding of
        RMS radius 1, the dimensionless quantity compared with ``tol``.
    nullspace_exact
        False when a large flexible problem's null space was only bounded below.
    connected
        whether the measurement graph is connected.
    n_reversed
        edges whose embedded vector points against the measured direction (only
        possible on flexible or inconsistent problems, since ``A`` sees lines, not senses).
    scale
        the factor applied to the RMS-radius-1 embedding (1.0 without ``ranges``).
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


def _check_bearing_ranges(ranges, m: int) -> np.ndarray | None:
    """Measured edge lengths, NaN where unmeasured; at least one finite and all positive."""
    if ranges is None:
        return None
    r = as_float_array(ranges, "ranges")
    if r.shape != (m,):
        raise ValueError(f"ranges must have shape ({m},), got {r.shape}")
    known = np.isfinite(r)
    if not known.any():
        raise ValueError("ranges has no finite entry: nothing to fix the scale with")
    if np.any(r[known] <= 0):
        raise ValueError("ranges must be positive where given")
    return r


def _range_scale(x: np.ndarray, e: np.ndarray, ranges: np.ndarray) -> float:
    """Least-squares factor fitting the embedded lengths of the ranged edges to the ranges."""
    known = np.isfinite(ranges)
    lengths = np.linalg.norm(x[e[known, 1]] - x[e[known, 0]], axis=1)
    denom = float(lengths @ lengths)
    if denom <= 0:
        raise ValueError("the edges with ranges have zero length in the embedding")
    return float(lengths @ ranges[known]) / denom


def global_bearing_embedding(
    n: int,
    edges: ArrayLike,
    directions: ArrayLike,
    d: int = 2,
    ranges: ArrayLike | None = None,
    *,
    weights: ArrayLike | None = None,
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
    n : int
        Number of nodes, at least 2.
    edges : array_like, shape (m, 2)
        ``edges[k] = (i, j)``. Rows are measurements: a pair may appear more than once and in
        both senses (each row is one measured direction).
    directions : array_like, shape (m, d)
        Unit vectors from node ``edges[k][0]`` to ``edges[k][1]`` in the common frame (rows
        are normalised; zero rows are rejected).
    d : {2, 3}, optional
        Dimension.
    ranges : array_like, shape (m,), optional
        Measured lengths of the edges, NaN where unmeasured; when given, the scale is the
        least-squares fit of the embedded lengths to the finite ranges.
    weights : array_like, shape (m,), optional
        Positive edge weights (e.g. inverse bearing variances).
    tol : float, optional
        A mode is null when its RMS perpendicular misfit per edge, at RMS radius 1, is at most
        ``tol`` (about an angle in radians times a relative edge length). Noise-free data give
        about 1e-15; with noisy bearings set ``tol`` above the noise to count the scale mode.
        A finite number ``>= 0``.

    Returns
    -------
    GlobalBearingResult
        The embedding, its null-space dimension, rigidity and residuals.

    Raises
    ------
    ValueError
        If ``n`` or ``edges`` are invalid (:func:`teamloc.estimators.graphs.validate_edges`),
        ``directions`` is not a finite (m, d) array without zero rows, ``d`` is not 2 or 3,
        ``ranges`` or ``weights`` are malformed, or ``tol`` is not a finite number ``>= 0``.

    Examples
    --------
    A noise-free triangle with one range is recovered up to translation:

    >>> P = np.array([[0.0, 0.0], [2.0, 0.0], [0.5, 1.5]])
    >>> e = np.array([[0, 1], [1, 2], [2, 0]])
    >>> u = P[e[:, 1]] - P[e[:, 0]]
    >>> res = global_bearing_embedding(3, e, u, ranges=[2.0, np.nan, np.nan])
    >>> res.rigid, res.nullspace_dim, f"{res.scale:.6f}"
    (True, 3, '1.105542')
    >>> (np.round(res.positions - res.positions[0], 6) + 0.0).tolist()
    [[0.0, 0.0], [2.0, 0.0], [0.5, 1.5]]
    """
    n, e = _check_edges(n, edges)
    u = _check_directions(directions, len(e), d)
    w = validate_weights(weights, len(e), at_most=MAX_WEIGHT)
    tol = validate_number(tol, "tol", at_least=0.0)
    rng_ = _check_bearing_ranges(ranges, len(e))

    m = len(e)
    A = bearing_constraint_matrix(n, e, u, w, _checked=True)
    L = (A.T @ A).tocsr()
    # Converting the dimensionless tol into an eigenvalue threshold (inverse of _mode_residuals).
    null_level = tol * tol * m / n  # a float product: inf for tol = 1e308 (** raised)
    modes = _smallest_modes(L, n, d, 2, null_level=null_level)
    res = _mode_residuals(modes.values, n, m)
    n_null = int(np.count_nonzero(res <= tol))
    connected = _is_connected(n, e)

    x = _orient_and_normalise(modes.vectors[:, 0].reshape(n, d), e, u)
    scale = 1.0
    if rng_ is not None:
        scale = _range_scale(x, e, rng_)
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
    nodes
        sorted node indices.
    edges
        indices into the input edges (all edges among ``nodes`` that belong to it).
    positions
        (len(nodes), d) its embedding, rows aligned with ``nodes``: centred, RMS radius
        1, sign agreeing with the measured senses (translation and scale are free).
    residual
        RMS perpendicular misfit per edge of ``positions`` (0 up to rounding without
        noise).
    flex_residual
        the same for the next mode, the smallest flex; a component is rigid when it
        exceeds ``tol`` (``inf`` for two-node components, which cannot flex).
    degenerate
        the component came from splitting a generically rigid component that flexes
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
        if a < b:
            nodes, pos = np.array([a, b]), np.stack([-c, c])
        else:
            nodes, pos = np.array([b, a]), np.stack([c, -c])
        out.append(
            RigidComponent(
                nodes=nodes,
                edges=np.sort(groups[g]),
                positions=pos,
                residual=float(np.sqrt(sq[g] / counts[g])),
                flex_residual=np.inf,
                degenerate=degenerate,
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
        out.append(
            RigidComponent(
                nodes=nodes,
                edges=np.sort(g),
                positions=x,
                residual=r0,
                flex_residual=r1,
                degenerate=degenerate,
            )
        )
    return out + _pair_components(pairs, e, u, degenerate)


def _sorted(components: list[RigidComponent]) -> list[RigidComponent]:
    return sorted(components, key=lambda c: int(c.edges[0]))


def _validate_components_input(n, edges, directions, tol):
    n, e = _check_edges(n, edges)
    u = as_float_array(directions, "directions")
    if u.ndim != 2:
        raise ValueError(f"directions must have shape (m, d), got {u.shape}")
    u = _check_directions(u, len(e), u.shape[1])
    tol = validate_number(tol, "tol", at_least=0.0)
    return n, e, u


def rigid_components(
    n: int, edges: ArrayLike, directions: ArrayLike, tol: float = 1e-6
) -> list[RigidComponent]:
    """Maximal rigid subproblems of a global-bearing problem (Theorems 2-3), fast.

    The components' edge sets partition the edges (Theorem 2); each component is embedded up
    to translation and scale. Definition used: a node set ``V`` with its edges is rigid when the
    subproblem restricted to them has exactly the ``d + 1`` trivial solutions.

    Parameters
    ----------
    n : int
        Number of nodes, at least 2.
    edges : array_like, shape (m, 2)
        Measured pairs ``(i, j)``; a pair may appear more than once and in both senses (each
        row is one measured direction and belongs to one component).
    directions : array_like, shape (m, d)
        Directions from ``i`` to ``j`` in the common frame, ``d`` 2 or 3.
    tol : float, optional
        A component flexes when its second-smallest mode's RMS misfit is at most ``tol`` (as
        in :func:`global_bearing_embedding`), a finite number ``>= 0``.

    Returns
    -------
    list of RigidComponent
        Sorted by their first edge.

    Raises
    ------
    ValueError
        If ``n``, ``edges`` or ``directions`` are invalid or ``tol`` is not a finite number
        ``>= 0``.

    Notes
    -----
    Method: (1) the pebble game (:mod:`teamloc.estimators.rigidity`) finds the generic rigid
    components from the graph alone, in about linear time; (2) each component with three or
    more nodes is checked on the actual directions: its second-smallest mode off the
    translations must have RMS misfit above ``tol``; (3) a component that flexes (non-generic
    geometry) is split with the Theorem-3 method on that subproblem alone
    (:func:`rigid_components_reference`) and flagged ``degenerate``. Numerically rigid subsets
    are generically rigid, so they always lie inside one generic component and this
    refinement finds them all.

    This replaces the paper's ``O(k n^3)`` null-space scan of the whole problem. It avoids the
    parallelogram trap: edges whose lengths keep constant ratios in every solution (opposite
    sides of a parallelogram) are not thereby rigid together; only shared rigid bodies are.

    Under noise a redundantly constrained component has no exact scale mode; it is still one
    component (its flex modes stay large), embedded by least squares.

    Examples
    --------
    Two triangles sharing a vertex are two rigid bodies (they can rotate about it):

    >>> P = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.0], [0.5, 2.5], [2.0, 2.2]])
    >>> e = np.array([[0, 1], [1, 2], [0, 2], [2, 3], [3, 4], [2, 4]])
    >>> comps = rigid_components(5, e, P[e[:, 1]] - P[e[:, 0]])
    >>> [(c.nodes.tolist(), c.edges.tolist()) for c in comps]
    [([0, 1, 2], [0, 1, 2]), ([2, 3, 4], [3, 4, 5])]
    """
    n, e, u = _validate_components_input(n, edges, directions, tol)
    d = u.shape[1]
    pg = pebble_game_components(n, e, k=d, l=d + 1, multiplicity=d - 1)
    order = np.argsort(pg.edge_component, kind="stable")
    bounds = np.flatnonzero(np.diff(pg.edge_component[order])) + 1
    groups = np.split(order, bounds)

    out: list[RigidComponent] = []
    pairs, small, large = [], {}, []
    for g, nodes in zip(groups, pg.components, strict=True):
        if len(nodes) == 2:
            pairs.append(g)
        elif len(nodes) <= _BATCH_NODES:
            small.setdefault(len(nodes), []).append((g, nodes))
        else:
            large.append((g, nodes))
    checked = []
    for members in small.values():
        gs, ns = zip(*members, strict=True)
        checked += zip(gs, ns, *_embed_batch(n, e, u, list(gs), np.stack(ns)), strict=True)
    for g, nodes in large:
        checked.append(
            (g, nodes, *_embed_subproblem(_local_problem(e, nodes, g, n), u[g], len(nodes), d))
        )
    for g, nodes, x, r0, r1 in checked:
        if r1 > tol:
            out.append(
                RigidComponent(
                    nodes=nodes, edges=np.sort(g), positions=x, residual=r0, flex_residual=r1
                )
            )
            continue
        e_loc = _local_problem(e, nodes, g, n)
        for sub in rigid_components_reference(len(nodes), e_loc, u[g], tol=tol):
            out.append(
                RigidComponent(
                    nodes=nodes[sub.nodes],
                    edges=np.sort(g[sub.edges]),
                    positions=sub.positions,
                    residual=sub.residual,
                    flex_residual=sub.flex_residual,
                    degenerate=True,
                )
            )
    return _sorted(out + _pair_components(pairs, e, u))


# Components up to this many nodes are embedded together, one batched eigh per size: many
# tiny eigh calls and sparse-matrix constructions otherwise dominate on large sparse graphs.
_BATCH_NODES = 40


def _embed_batch(n: int, e: np.ndarray, u: np.ndarray, groups: list[np.ndarray], nodes: np.ndarray):
    """:func:`_embed_subproblem` for ``G`` components of equal node count at once.

    ``nodes`` (G, nc) sorted node indices; builds the dense ``A^T A`` blocks
    ``(I - u u^T)`` of every edge directly. Returns (positions list, residuals, flex
    residuals)."""
    G, nc = nodes.shape
    d = u.shape[1]
    idx = np.concatenate(groups)
    owner = np.repeat(np.arange(G), [len(g) for g in groups])
    # Local indices: nodes are sorted within each component, so the keys g * n + node are
    # globally sorted.
    keys = (np.arange(G)[:, None] * n + nodes).ravel()
    a = np.searchsorted(keys, owner * n + e[idx, 0]) - owner * nc
    b = np.searchsorted(keys, owner * n + e[idx, 1]) - owner * nc
    P = np.eye(d) - u[idx, :, None] * u[idx, None, :]
    L = np.zeros((G, nc, nc, d, d))
    np.add.at(L, (owner, a, a), P)
    np.add.at(L, (owner, b, b), P)
    np.add.at(L, (owner, a, b), -P)
    np.add.at(L, (owner, b, a), -P)
    N = nc * d
    L = L.transpose(0, 1, 3, 2, 4).reshape(G, N, N)
    T = _translation_basis(nc, d)
    mu = np.abs(L).sum(axis=2).max(axis=1) + 1.0
    _, vecs = np.linalg.eigh(L + mu[:, None, None] * (T @ T.T))
    vecs = vecs[:, :, :2]
    vals = np.maximum(np.einsum("gik,gij,gjk->gk", vecs, L, vecs), 0.0)
    m_c = np.bincount(owner, minlength=G)
    res = np.sqrt(vals * nc / m_c[:, None])
    swap = res[:, 1] < res[:, 0]
    first = np.where(swap[:, None], vecs[:, :, 1], vecs[:, :, 0]).reshape(G, nc, d)
    x = first - first.mean(axis=1, keepdims=True)
    x /= np.sqrt((x**2).sum(axis=2).mean(axis=1))[:, None, None]
    sense = np.zeros(G)
    np.add.at(sense, owner, np.einsum("kc,kc->k", x[owner, b] - x[owner, a], u[idx]))
    x *= np.where(sense < 0, -1.0, 1.0)[:, None, None]
    r = np.sort(res, axis=1)
    return list(x), r[:, 0].tolist(), r[:, 1].tolist()


def rigid_components_reference(
    n: int, edges: ArrayLike, directions: ArrayLike, tol: float = 1e-6
) -> list[RigidComponent]:
    """Maximal rigid subproblems by the paper's Theorem-3 method.

    The reference (test oracle) for :func:`rigid_components`. Dense; ``O(m n k)`` per connected
    component here (the paper builds a full ``n x n`` cosine matrix per node, ``O(k n^3)``).

    Parameters
    ----------
    n : int
        Number of nodes, at least 2.
    edges : array_like, shape (m, 2)
        Measured pairs ``(i, j)``; a pair may appear more than once and in both senses.
    directions : array_like, shape (m, d)
        Directions from ``i`` to ``j`` in the common frame, ``d`` 2 or 3.
    tol : float, optional
        Null-space threshold on the RMS misfit of a mode (as in
        :func:`global_bearing_embedding`), a finite number ``>= 0``.

    Returns
    -------
    list of RigidComponent
        Sorted by their first edge.

    Raises
    ------
    ValueError
        If ``n``, ``edges`` or ``directions`` are invalid or ``tol`` is not a finite number
        ``>= 0``.

    Notes
    -----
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

    Examples
    --------
    >>> P = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.0], [0.5, 2.5], [2.0, 2.2]])
    >>> e = np.array([[0, 1], [1, 2], [0, 2], [2, 3], [3, 4], [2, 4]])
    >>> comps = rigid_components_reference(5, e, P[e[:, 1]] - P[e[:, 0]])
    >>> [(c.nodes.tolist(), c.edges.tolist()) for c in comps]
    [([0, 1, 2], [0, 1, 2]), ([2, 3, 4], [3, 4, 5])]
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


# --------------------------------------------------------------------------------------------
# relative bearings in 2-D (Sec. IV)
# --------------------------------------------------------------------------------------------

_TWO_PI = 2.0 * np.pi
# A triangle whose smallest interior |sin| is below this is flat: it fixes no shape (its
# constraint matrix vanishes) and is left out instead of silently flexing a component.
_FLAT_SIN = 1e-6


def _finite_angles(theta, name: str) -> np.ndarray:
    th = as_float_array(theta, name)
    if not np.all(np.isfinite(th)):
        raise ValueError(f"{name}: must hold finite angles (rad), found NaN or inf")
    return th


def angle_constraint_matrix(theta: float | ArrayLike) -> np.ndarray:
    """The constraint matrix ``M^i_jk`` of eq. 17-18 for node order ``(i, j, k)``.

    ``x^T M x = 0`` iff the angle at ``i`` from ``x_j - x_i`` to ``x_k - x_i``
    (counter-clockwise) is ``theta`` or ``theta + pi``. Sign convention: the paper writes
    ``R_{theta + pi/2}`` (eq. 16); with counter-clockwise angles that makes Theorem 5's
    combination negative semidefinite, so this uses ``R_{theta - pi/2} = -R_{theta + pi/2}``
    (the same zero set). Then ``x^T M x = 2 |x_j - x_i| |x_k - x_i| sin(theta - gamma)`` with
    ``gamma`` the embedded angle.

    Parameters
    ----------
    theta : float or array_like
        Angles (rad), finite.

    Returns
    -------
    ndarray, shape (..., 6, 6)
        One matrix per angle, on the stacked ``(x_i, x_j, x_k)``.

    Raises
    ------
    ValueError
        If an angle is NaN or infinite.

    Examples
    --------
    >>> M = angle_constraint_matrix(0.7)
    >>> x = np.array([0.0, 0.0, 1.0, 0.0, 2 * np.cos(0.7), 2 * np.sin(0.7)])
    >>> M.shape, bool(abs(x @ M @ x) < 1e-12)
    ((6, 6), True)
    >>> f"{x @ angle_constraint_matrix(0.2) @ x:.6f}"  # 2 |x_j| |x_k| sin(0.2 - 0.7)
    '-1.917702'
    """
    th = _finite_angles(theta, "theta")
    R = rot2(th - np.pi / 2)
    Rt = np.swapaxes(R, -1, -2)
    Z = np.zeros_like(R)
    rows = [[R + Rt, -R, -Rt], [-Rt, Z, Rt], [-R, R, Z]]
    return np.concatenate([np.concatenate(r, axis=-1) for r in rows], axis=-2)


def _permute_blocks(M: np.ndarray, order: tuple[int, int, int]) -> np.ndarray:
    """Re-express a (..., 6, 6) matrix written for node order ``order`` in order (0, 1, 2)."""
    out = np.zeros_like(M)
    for a, ia in enumerate(order):
        for b, ib in enumerate(order):
            out[..., 2 * ia : 2 * ia + 2, 2 * ib : 2 * ib + 2] = M[
                ..., 2 * a : 2 * a + 2, 2 * b : 2 * b + 2
            ]
    return out


def triangle_constraint_matrix(
    theta_i: float | ArrayLike, theta_j: float | ArrayLike, theta_k: float | ArrayLike | None = None
) -> np.ndarray:
    """Theorem 5's triangle matrix ``M = sin(t_i) M_i + sin(t_j) M_j + sin(t_k) M_k``.

    For a counter-clockwise triangle ``(i, j, k)`` with interior angles ``t_i`` (at ``i``, from
    ``j`` to ``k``), ``t_j`` (at ``j``, from ``k`` to ``i``) and ``t_k``. ``M`` is positive
    semidefinite with a 4-dimensional null space (translations, rotation, scale of the one
    triangle with these angles) and a double eigenvalue ``3 - cos 2t_i - cos 2t_j -
    cos(2t_i + 2t_j) = 2 (sin^2 t_i + sin^2 t_j + sin^2 t_k)``. The paper's eq. 24 prints
    ``cos(2t_i - 2t_j)`` in the last term; the plus sign is the correct one (checked
    numerically, and it is symmetric in the three angles as it must be). The eigenvalue is
    non-negative for any ``t_i, t_j`` once ``t_k`` completes the sum to ``pi``, which is why
    Sec. IV-C can complete noisy pairs of angles to exact triangles.

    Parameters
    ----------
    theta_i, theta_j : float or array_like
        Interior angles at ``i`` and ``j`` (rad), finite.
    theta_k : float or array_like, optional
        Interior angle at ``k`` (finite); default ``pi - theta_i - theta_j``.

    Returns
    -------
    ndarray, shape (..., 6, 6)
        Node order ``(i, j, k)``.

    Raises
    ------
    ValueError
        If an angle is NaN or infinite.

    Examples
    --------
    >>> ev = np.linalg.eigvalsh(triangle_constraint_matrix(0.9, 1.2))
    >>> (np.round(ev, 6) + 0.0).tolist()
    [0.0, 0.0, 0.0, 0.0, 4.454857, 4.454857]
    >>> t = np.array([0.9, 1.2, np.pi - 2.1])
    >>> f"{2 * np.sum(np.sin(t) ** 2):.6f}"
    '4.454857'
    """
    ti = _finite_angles(theta_i, "theta_i")
    tj = _finite_angles(theta_j, "theta_j")
    tk = np.pi - ti - tj if theta_k is None else _finite_angles(theta_k, "theta_k")
    Mi = angle_constraint_matrix(ti)
    Mj = _permute_blocks(angle_constraint_matrix(tj), (1, 2, 0))
    Mk = _permute_blocks(angle_constraint_matrix(tk), (2, 0, 1))
    s = np.sin
    return s(ti)[..., None, None] * Mi + s(tj)[..., None, None] * Mj + s(tk)[..., None, None] * Mk


def _assemble(n: int, tri: np.ndarray, mats: np.ndarray) -> sp.csr_matrix:
    """Sum (T, 6, 6) blocks on node triples (T, 3) into a sparse (2n, 2n) matrix (eq. 19)."""
    idx = (2 * tri[:, :, None] + np.arange(2)[None, None, :]).reshape(len(tri), 6)
    rows = np.broadcast_to(idx[:, :, None], mats.shape).ravel()
    cols = np.broadcast_to(idx[:, None, :], mats.shape).ravel()
    return sp.csr_matrix((mats.ravel(), (rows, cols)), shape=(2 * n, 2 * n))


@dataclass(frozen=True)
class _Angles:
    """Angle measurements merged per (vertex, unordered pair): ``theta`` is the angle at
    ``vert`` from ``lo`` to ``hi`` (``lo < hi``), ``w`` the summed weight."""

    vert: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    theta: np.ndarray
    w: np.ndarray


def _merge_angles(vert, lo, hi, theta, w, n: int):
    """Canonicalise to ``lo < hi`` and merge duplicates by weighted circular mean.
    Returns the merged :class:`_Angles` and, for every input entry, its merged index."""
    swap = lo > hi
    lo, hi = np.where(swap, hi, lo), np.where(swap, lo, hi)
    theta = np.where(swap, _TWO_PI - theta, theta)
    key = (vert.astype(np.int64) * n + lo) * n + hi
    uniq, first, inv = np.unique(key, return_index=True, return_inverse=True)
    z = np.zeros(len(uniq), dtype=complex)
    np.add.at(z, inv, w * np.exp(1j * theta))
    ws = np.bincount(inv, weights=w, minlength=len(uniq))
    merged = _Angles(vert[first], lo[first], hi[first], np.mod(np.angle(z), _TWO_PI), ws)
    return merged, inv


@dataclass(frozen=True)
class _Constraints:
    """Triangle constraints (Sec. IV-C): one per pair of known angles of a triangle.

    ``tri`` (P, 3) counter-clockwise node triples, ``theta`` (P, 3) their completed interior
    angles, ``w`` (P,) weights, ``key`` (P,) identity (triple and which two vertices supplied
    the angles) used to avoid counting a constraint twice when components merge.
    """

    tri: np.ndarray
    theta: np.ndarray
    w: np.ndarray
    key: np.ndarray

    @staticmethod
    def empty() -> _Constraints:
        z = np.zeros(0)
        return _Constraints(np.zeros((0, 3), np.int64), np.zeros((0, 3)), z, z.astype(np.int64))

    def __add__(self, other: _Constraints) -> _Constraints:
        key = np.concatenate([self.key, other.key])
        _, keep = np.unique(key, return_index=True)
        keep.sort()
        return _Constraints(
            np.concatenate([self.tri, other.tri])[keep],
            np.concatenate([self.theta, other.theta])[keep],
            np.concatenate([self.w, other.w])[keep],
            key[keep],
        )

    def matrix(self, nodes: np.ndarray, n: int) -> sp.csr_matrix:
        local = np.full(n, -1, dtype=np.int64)
        local[nodes] = np.arange(len(nodes))
        mats = triangle_constraint_matrix(*self.theta.T) * self.w[:, None, None]
        return _assemble(len(nodes), local[self.tri], mats)


def _triangles(ang: _Angles, n: int):
    """Triangle detection and Sec. IV-C completion.

    Groups the merged angles by node triple; a triple with angles at two or three of its
    vertices is a triangle (Lemma 1). Orientation comes from the measured angles (the sign of
    the sum of their sines in the sorted order), interior angles are then in ``(0, pi)`` up to
    noise, and every pair of measured angles is completed to an exact triangle (third angle
    ``pi`` minus the two), giving one Theorem-5 matrix per pair with weight ``w_a w_b / (w_a +
    w_b)`` (the inverse variance of the completed angle when weights are inverse variances).

    Returns (constraints, triangle index of each constraint, triangle triples (G, 3) sorted,
    mask over ``ang`` of the angles used, number of flat triangles dropped).
    """
    trip = np.sort(np.stack([ang.vert, ang.lo, ang.hi], 1), axis=1)
    tkey = (trip[:, 0] * n + trip[:, 1]) * n + trip[:, 2]
    uniq, first, inv = np.unique(tkey, return_index=True, return_inverse=True)
    G = len(uniq)
    pos = np.argmax(trip == ang.vert[:, None], axis=1)  # which vertex of the triple measured
    # Cyclic angle in the sorted order (p, q, r): at q the measured angle runs p -> r, the
    # cyclic one r -> p.
    alpha = np.where(pos == 1, _TWO_PI - ang.theta, ang.theta)
    A = np.full((G, 3), np.nan)
    W = np.zeros((G, 3))
    src = np.full((G, 3), -1, dtype=np.int64)
    A[inv, pos] = alpha
    W[inv, pos] = ang.w
    src[inv, pos] = np.arange(len(ang.vert))
    ccw = np.nansum(np.sin(A), axis=1) >= 0
    tri_nodes = trip[first]
    # Counter-clockwise order: (p, q, r) as is, or (p, r, q) with angles 2 pi - alpha.
    order = np.where(ccw[:, None], [0, 1, 2], [0, 2, 1])
    nodes = np.take_along_axis(tri_nodes, order, 1)
    beta = np.take_along_axis(np.where(ccw[:, None], A, _TWO_PI - A), order, 1)
    beta = np.mod(beta + np.pi, _TWO_PI) - np.pi
    Wo = np.take_along_axis(W, order, 1)
    so = np.take_along_axis(src, order, 1)

    gids, thetas, ws, keys = [], [], [], []
    used = np.zeros(len(ang.vert), bool)
    good = np.zeros(G, bool)
    flat = np.zeros(G, bool)
    for a, b, c in ((0, 1, 2), (1, 2, 0), (0, 2, 1)):
        th = np.zeros((G, 3))
        th[:, a], th[:, b] = beta[:, a], beta[:, b]
        th[:, c] = np.pi - beta[:, a] - beta[:, b]
        ok = ~np.isnan(th[:, c])
        is_flat = ok & (np.abs(np.sin(th)).min(axis=1) < _FLAT_SIN)
        flat |= is_flat
        ok &= ~is_flat
        good |= ok
        g = np.flatnonzero(ok)
        gids.append(g)
        thetas.append(th[g])
        ws.append(Wo[g, a] * Wo[g, b] / (Wo[g, a] + Wo[g, b]))
        # Identity: the triple and (by its sorted position) the completed vertex.
        keys.append(uniq[g] * 3 + order[g, c])
        used[so[g, a]] = True
        used[so[g, b]] = True
    gid = np.concatenate(gids)
    cons = _Constraints(
        nodes[gid], np.concatenate(thetas), np.concatenate(ws), np.concatenate(keys)
    )
    renumber = np.cumsum(good) - 1
    return cons, renumber[gid], tri_nodes[good], used, int(np.count_nonzero(flat & ~good))


@dataclass(frozen=True)
class RelativeComponent:
    """A rigid, triangulated component of a relative-bearing problem.

    Attributes
    ----------
    nodes
        sorted node indices.
    positions
        (len(nodes), 2) embedding, rows aligned with ``nodes``: centred, RMS radius 1,
        rotation arbitrary (relative bearings cannot see it), handedness fixed by the angles.
    triangles
        (T, 3) counter-clockwise node triples whose constraints the embedding uses
        (measured triangles and those created by the transitive extension).
    eigenvalues
        the three smallest eigenvalues of the combined matrix off the translations,
        for the embedding at RMS radius 1 and per constraint: the first two (the embedding and
        its 90-degree rotation) are 0 without noise, the third measures how rigid it is.
    rigid
        the third eigenvalue exceeds ``tol``.
    n_extended
        nodes added by the transitive extension (Lemma 2), not by measured triangles.
    """

    nodes: np.ndarray
    positions: np.ndarray
    triangles: np.ndarray
    eigenvalues: np.ndarray
    rigid: bool
    n_extended: int


@dataclass(frozen=True)
class RelativeBearingResult:
    """Relative-bearing embedding (Kennedy et al. Sec. IV).

    Attributes
    ----------
    components
        the rigid triangulated components, largest first.
    proportion_triangular
        fraction of the input angle rows used in some triangle constraint
        (measured triangles or transitive extension), the last row of the paper's Table I.
    used
        (K,) bool, which input rows those are.
    proportion_measured_triangles
        the same counting only triangles present in the data.
    n_triangles
        measured triangles (triples with at least two angles).
    n_flat
        triangles dropped as flat (collinear nodes): reported, they fix no shape.
    rounds
        transitive-extension rounds until nothing more could be added.
    """

    components: list[RelativeComponent]
    proportion_triangular: float
    used: np.ndarray
    proportion_measured_triangles: float
    n_triangles: int
    n_flat: int
    rounds: int


def _embed_triangulated(cons: _Constraints, nodes: np.ndarray, n: int):
    """Eq. 26: the eigenvector of the smallest eigenvalue off the translations of the summed
    constraint matrices. Because every constraint is invariant under rotation, the matrix
    commutes with the 90-degree rotation and that eigenvalue is double (embedding and its
    rotation), so one eigenvector is the whole answer; the four smallest eigenvectors of the
    paper are these two and the two translations."""
    M = cons.matrix(nodes, n)
    nc = len(nodes)
    modes = _smallest_modes(M, nc, 2, 3)
    x = modes.vectors[:, 0].reshape(nc, 2)
    x = x - x.mean(0)
    x /= np.sqrt((x**2).sum(1).mean())
    return x, modes.values * nc / max(len(cons.w), 1)


def _check_angles(n: int, angles, weights):
    a = as_float_array(angles, "angles")
    if a.ndim != 2 or a.shape[1] != 4:
        raise ValueError(f"angles must have shape (K, 4) rows (i, j, k, theta), got {a.shape}")
    if len(a) == 0:
        raise ValueError("angles is empty")
    if not np.all(np.isfinite(a)):
        raise ValueError("angles contain NaN or inf")
    ijk = a[:, :3]
    if np.any(ijk != np.round(ijk)):
        raise ValueError("angles columns i, j, k must hold integer node indices")
    ijk = ijk.astype(np.int64)
    if ijk.min() < 0 or ijk.max() >= n:
        raise ValueError(f"angles hold node indices outside [0, {n})")
    same = (ijk[:, 0] == ijk[:, 1]) | (ijk[:, 0] == ijk[:, 2]) | (ijk[:, 1] == ijk[:, 2])
    if np.any(same):
        raise ValueError(
            f"angles rows need three distinct nodes; rows {np.flatnonzero(same)[:5].tolist()}"
        )
    th = a[:, 3]
    if np.any(th < -1e-9) or np.any(th >= _TWO_PI + 1e-9):
        raise ValueError("angles theta must be radians in [0, 2 pi) (degrees given?)")
    w = validate_weights(weights, len(a), at_most=MAX_WEIGHT)
    return ijk, np.mod(th, _TWO_PI), w


def _bearing_from(P: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    d = P[j] - P[i]
    return np.arctan2(d[:, 1], d[:, 0])


def _lookup(sorted_keys: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions of ``keys`` in ``sorted_keys`` and whether they are there."""
    if len(sorted_keys) == 0:
        return np.zeros(len(keys), np.int64), np.zeros(len(keys), bool)
    idx = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return idx, sorted_keys[idx] == keys


@dataclass(frozen=True)
class _Implied:
    """Directions ``i -> w`` from nodes ``i`` inside an embedded component to nodes ``w``
    outside it, in the component's frame: one per (i, w) pair, weighted circular means over
    the angles that give it. ``sel`` are the angle rows used, ``inverse`` maps each to its
    pair, ``keys`` are the sorted pair keys ``i * n + w`` (``src`` = i, ``tgt`` = w)."""

    sel: np.ndarray
    inverse: np.ndarray
    keys: np.ndarray
    src: np.ndarray
    tgt: np.ndarray
    phi: np.ndarray
    w: np.ndarray


def _implied_bearings(ang: _Angles, inV: np.ndarray, pos: np.ndarray, n: int) -> _Implied:
    """Every angle a node ``i`` in ``V`` measures between some ``k`` in ``V`` and a node ``w``
    outside, plus the embedded direction ``i -> k``, gives the direction ``i -> w``."""
    v, lo, hi = ang.vert, ang.lo, ang.hi
    sel = np.flatnonzero(inV[v] & (inV[lo] ^ inV[hi]))
    k = np.where(inV[lo[sel]], lo[sel], hi[sel])
    wout = np.where(inV[lo[sel]], hi[sel], lo[sel])
    rel = np.where(k == lo[sel], ang.theta[sel], _TWO_PI - ang.theta[sel])
    phi = _bearing_from(pos, v[sel], k) + rel
    bkey = v[sel] * n + wout
    bu, binv = np.unique(bkey, return_inverse=True)
    z = np.zeros(len(bu), complex)
    np.add.at(z, binv, ang.w[sel] * np.exp(1j * phi))
    return _Implied(
        sel=sel,
        inverse=binv,
        keys=bu,
        src=bu // n,
        tgt=bu % n,
        phi=np.angle(z),
        w=np.bincount(binv, weights=ang.w[sel], minlength=len(bu)),
    )


class _AngleRecords:
    """Angle records of candidate triangles, as columns; ``tag`` is the source angle row
    (``>= 0``) or ``-1 - b`` for implied bearing ``b``."""

    def __init__(self) -> None:
        self.v, self.lo, self.hi, self.theta, self.w, self.tag = [], [], [], [], [], []

    def add(self, v, lo, hi, theta, w, tag) -> None:
        for col, x in zip(
            (self.v, self.lo, self.hi, self.theta, self.w, self.tag),
            (v, lo, hi, theta, w, tag),
            strict=True,
        ):
            col.append(x)

    def add_implied(self, imp: _Implied, pos: np.ndarray, i, j, w_, idx) -> None:
        """The angle at ``i`` (in V) from ``j`` (in V) to ``w_`` (outside) of implied bearing
        ``idx``."""
        th = np.mod(imp.phi[idx] - _bearing_from(pos, i, j), _TWO_PI)
        self.add(i, j, w_, th, imp.w[idx], -1 - idx)


def _lemma2_records(
    recs: _AngleRecords, ang: _Angles, inV: np.ndarray, imp: _Implied, pos: np.ndarray, n: int
) -> None:
    """Lemma 2: ``w`` outside measures the angle between ``i`` and ``j`` in V; with it, the
    implied angles at ``i`` and at ``j``."""
    m1 = np.flatnonzero(~inV[ang.vert] & inV[ang.lo] & inV[ang.hi])
    if not m1.size:
        return
    w1, i1, j1 = ang.vert[m1], ang.lo[m1], ang.hi[m1]
    for a_, b_ in ((i1, j1), (j1, i1)):
        idx, has = _lookup(imp.keys, a_ * n + w1)
        recs.add_implied(imp, pos, a_[has], b_[has], w1[has], idx[has])
    recs.add(w1, i1, j1, ang.theta[m1], ang.w[m1], m1)


def _two_implied_records(recs: _AngleRecords, imp: _Implied, pos: np.ndarray) -> None:
    """Two implied angles: ``w`` seen from two nodes of V (rigid by Lemma 1 as well)."""
    if len(imp.tgt) <= 1:
        return
    order = np.argsort(imp.tgt, kind="stable")
    tg = imp.tgt[order]
    starts = np.flatnonzero(np.r_[True, tg[1:] != tg[:-1]])
    counts = np.diff(np.r_[starts, len(tg)])
    for c in np.unique(counts[counts > 1]):
        grp = order[starts[counts == c][:, None] + np.arange(c)]  # (G, c)
        ia, ib = np.triu_indices(c, 1)
        x_, y_ = grp[:, ia].ravel(), grp[:, ib].ravel()
        recs.add_implied(imp, pos, imp.src[x_], imp.src[y_], imp.tgt[x_], x_)
        recs.add_implied(imp, pos, imp.src[y_], imp.src[x_], imp.tgt[x_], y_)


def _extension(
    ang: _Angles, nodes: np.ndarray, P: np.ndarray, n: int
) -> tuple[_Constraints, np.ndarray]:
    """One round of the transitive extension for one embedded component ``V`` (Lemma 2, Sec.
    IV-C): reconcile through the embedding, then add nodes ``w`` outside ``V`` that close a
    rigid triangle ``(i, j, w)`` with ``i, j`` in ``V``.

    Known angles of such a triangle: at ``w`` the measured angle between ``i`` and ``j``; at
    ``i`` an implied one, from ``i``'s measured angle between some ``k`` in ``V`` and ``w`` plus
    the embedded direction ``i -> k`` (averaged over all such ``k``). Lemma 2 is the case
    "angle at ``w`` plus one implied angle"; this also accepts two implied angles (``w`` seen by
    ``i`` and ``j`` but measuring nothing itself), which is just as rigid by Lemma 1 and which
    the paper does not use.

    Returns (constraints, used mask over ``ang``) for the triangles found.
    """
    inV = np.zeros(n, bool)
    inV[nodes] = True
    pos = np.full((n, 2), np.nan)
    pos[nodes] = P
    imp = _implied_bearings(ang, inV, pos, n)
    recs = _AngleRecords()
    _lemma2_records(recs, ang, inV, imp, pos, n)
    _two_implied_records(recs, imp, pos)
    if not recs.v:
        return _Constraints.empty(), np.zeros(len(ang.vert), bool)
    cat = np.concatenate
    tags = cat(recs.tag)
    merged, inv = _merge_angles(
        cat(recs.v), cat(recs.lo), cat(recs.hi), cat(recs.theta), cat(recs.w), n
    )
    cons, _, _, used_m, _ = _triangles(merged, n)
    used = np.zeros(len(ang.vert), bool)
    used_tags = tags[used_m[inv]]
    used[used_tags[used_tags >= 0]] = True
    bidx = -1 - used_tags[used_tags < 0]
    used[imp.sel[np.isin(imp.inverse, bidx)]] = True
    return cons, used


def _triangle_components(
    cons: _Constraints, cons_tri: np.ndarray, tri: np.ndarray, n: int
) -> list[dict]:
    """Edge-adjacent triangles (sharing two nodes) grouped into components, each embedded:
    triangles and node pairs as one bipartite graph."""
    T = len(tri)
    comps: list[dict] = []
    if T:
        pairs = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]])
        _, pinv = np.unique(pairs[:, 0] * n + pairs[:, 1], return_inverse=True)
        size = T + pinv.max() + 1
        g = sp.coo_matrix((np.ones(3 * T), (np.tile(np.arange(T), 3), T + pinv)), (size, size))
        _, lab = csgraph.connected_components(g, directed=False)
        tlab = lab[:T]
        c_lab = tlab[cons_tri]
        for c in np.unique(tlab):
            sel = c_lab == c
            part = _Constraints(cons.tri[sel], cons.theta[sel], cons.w[sel], cons.key[sel])
            comps.append({"nodes": np.unique(tri[tlab == c]), "cons": part, "ext": 0})
    for c in comps:
        c["pos"], c["eig"] = _embed_triangulated(c["cons"], c["nodes"], n)
    return comps


def _extend_components(
    comps: list[dict], ang: _Angles, used: np.ndarray, n: int
) -> tuple[list[dict], int]:
    """Transitive extension rounds until nothing changes: every component grows by the nodes
    that close rigid triangles with it (and is re-embedded), components sharing two nodes
    merge. Marks the angle rows used in ``used`` (in place); returns the components and the
    number of rounds."""
    rounds = 0
    while comps:
        rounds += 1
        changed = False
        for c in comps:
            new, u_mask = _extension(ang, c["nodes"], c["pos"], n)
            if not len(new.w):
                continue
            add = np.setdiff1d(np.unique(new.tri), c["nodes"])
            used |= u_mask
            c["nodes"] = np.union1d(c["nodes"], add)
            c["cons"] = c["cons"] + new
            c["ext"] += len(add)
            c["pos"], c["eig"] = _embed_triangulated(c["cons"], c["nodes"], n)
            changed = True
        comps, merged = _merge_components(comps, n)
        if not (changed or merged):
            break
    return comps, rounds


def _relative_components(comps: list[dict], tol: float) -> list[RelativeComponent]:
    """The result components, largest first."""
    out = [
        RelativeComponent(
            nodes=c["nodes"],
            positions=c["pos"],
            triangles=c["cons"].tri[np.unique(c["cons"].key // 3, return_index=True)[1]],
            eigenvalues=c["eig"],
            rigid=bool(len(c["eig"]) < 3 or c["eig"][2] > tol),
            n_extended=int(c["ext"]),
        )
        for c in comps
    ]
    out.sort(key=lambda c: (-len(c.nodes), int(c.nodes[0])))
    return out


def relative_bearing_embedding(
    n: int,
    angles: ArrayLike,
    weights: ArrayLike | None = None,
    *,
    extend: bool = True,
    tol: float = 1e-9,
) -> RelativeBearingResult:
    """Embedding from relative bearings in 2-D (Kennedy et al. Sec. IV).

    Pipeline: merge duplicate measurements; detect triangles (a node triple with angles at two
    or more of its vertices, Lemma 1) and turn every pair of their angles into an exact
    triangle constraint (Sec. IV-C, Theorem 5, ``M`` positive semidefinite); group the
    triangles into edge-adjacent components (sharing two nodes); embed each by eq. 26 (sparse
    eigensolver for large components); then, if ``extend``, repeat the transitive extension
    and merge components that come to share two nodes, until nothing changes.

    Parameters
    ----------
    n : int
        Number of nodes, at least 2.
    angles : array_like, shape (K, 4)
        Rows ``(i, j, k, theta)``: the angle at node ``i`` from the direction of ``j`` to the
        direction of ``k``, counter-clockwise, in ``[0, 2 pi)``. Duplicates and both orders
        (``theta`` and ``2 pi - theta``) are merged.
    weights : array_like, shape (K,), optional
        Positive weights, e.g. inverse angle variances.
    extend : bool, optional
        Run the transitive extension.
    tol : float, optional
        A component is ``rigid`` when its third eigenvalue (per constraint, RMS radius 1)
        exceeds ``tol``, a finite number ``>= 0``.

    Returns
    -------
    RelativeBearingResult
        The rigid triangulated components and the proportion of angles used.

    Raises
    ------
    ValueError
        If ``n`` is not an integer >= 2, ``angles`` is not a finite (K, 4) array of three
        distinct node indices in ``[0, n)`` and an angle in ``[0, 2 pi)``, ``weights`` is
        malformed, or ``tol`` is not a finite number ``>= 0``.

    Notes
    -----
    Transitive extension (Lemma 2, Sec. IV-C): once a component ``V`` is embedded, every angle
    a node ``i`` in ``V`` measures between some ``k`` in ``V`` and an outside node ``w`` gives
    the direction ``i -> w`` in ``V``'s frame; a triangle ``(i, j, w)`` with ``i, j`` in ``V``
    and two known angles (``w``'s measured angle between ``i`` and ``j`` plus one such implied
    angle: the paper's Lemma 2; or two implied angles, which the paper does not use but which
    is rigid by Lemma 1 as well) adds ``w`` with that triangle's constraints, and ``V`` is
    re-embedded. Angles are not composed at a node (``theta^i_jl`` from ``theta^i_jk +
    theta^i_kl``) before triangle detection; with every pair of neighbours measured, as in the
    paper's experiments, that would add nothing. Constraints in no triangle are not used (the
    paper's scope); the embedding can seed an iterative refinement that uses them.

    Examples
    --------
    Every angle of a noise-free quadrilateral: one rigid component, equal to the truth up to
    a similarity.

    >>> from teamloc.estimators.metrics import align
    >>> P = np.array([[0.0, 0.0], [2.0, 0.0], [2.5, 1.5], [0.5, 2.0]])
    >>> rows = []
    >>> for i in range(4):
    ...     for j in range(4):
    ...         for k in range(j + 1, 4):
    ...             if i not in (j, k):
    ...                 a = np.arctan2(*(P[k] - P[i])[::-1]) - np.arctan2(*(P[j] - P[i])[::-1])
    ...                 rows.append((i, j, k, a % (2 * np.pi)))
    >>> res = relative_bearing_embedding(4, rows)
    >>> [(c.nodes.tolist(), c.rigid) for c in res.components], res.proportion_triangular
    ([([0, 1, 2, 3], True)], 1.0)
    >>> c = res.components[0]
    >>> bool(align(c.positions, P[c.nodes]).rms < 1e-12)
    True
    """
    n = validate_node_count(n, minimum=2)
    ijk, theta, w = _check_angles(n, angles, weights)
    tol = validate_number(tol, "tol", at_least=0.0)
    ang, row_of = _merge_angles(ijk[:, 0], ijk[:, 1], ijk[:, 2], theta, w, n)
    cons, cons_tri, tri, used0, n_flat = _triangles(ang, n)
    comps = _triangle_components(cons, cons_tri, tri, n)
    # Triangle components can share two nodes without sharing a triangle side.
    comps, _ = _merge_components(comps, n)
    used = used0.copy()
    rounds = 0
    if extend:
        comps, rounds = _extend_components(comps, ang, used, n)
    used_rows = used[row_of]
    return RelativeBearingResult(
        components=_relative_components(comps, tol),
        proportion_triangular=float(used_rows.mean()),
        used=used_rows,
        proportion_measured_triangles=float(used0[row_of].mean()),
        n_triangles=len(tri),
        n_flat=n_flat,
        rounds=rounds,
    )


def _merge_components(comps: list[dict], n: int) -> tuple[list[dict], bool]:
    """Merge components sharing two or more nodes (edge-adjacent rigid bodies) and re-embed."""
    if len(comps) < 2:
        return comps, False
    rows = np.concatenate([np.full(len(c["nodes"]), i) for i, c in enumerate(comps)])
    cols = np.concatenate([c["nodes"] for c in comps])
    memb = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(comps), n))
    overlap = (memb @ memb.T).tocoo()
    link = (overlap.data >= 2) & (overlap.row != overlap.col)
    if not link.any():
        return comps, False
    g = sp.coo_matrix(
        (np.ones(link.sum()), (overlap.row[link], overlap.col[link])), shape=(len(comps),) * 2
    )
    k, lab = csgraph.connected_components(g, directed=False)
    out = []
    for c in range(k):
        members = [comps[i] for i in np.flatnonzero(lab == c)]
        if len(members) == 1:
            out.append(members[0])
            continue
        cons = members[0]["cons"]
        for mm in members[1:]:
            cons = cons + mm["cons"]
        nodes = np.unique(np.concatenate([mm["nodes"] for mm in members]))
        merged = {"nodes": nodes, "cons": cons, "ext": sum(mm["ext"] for mm in members)}
        merged["pos"], merged["eig"] = _embed_triangulated(cons, nodes, n)
        out.append(merged)
    return out, True
