"""Orientation and frame localization from mutual bearings (Piovan, "On Orientation
Localization for Relative Sensing Networks", MSc thesis, UCSB 2010, chapters 3-5), plus a
certified least-squares estimator that answers the question the thesis leaves open.

Model and conventions
---------------------
Node ``i`` has heading ``theta_i`` (2-D) or rotation ``R_i`` (3-D, body -> world) and measures
the bearing of each neighbour ``j`` in its own frame: the azimuth ``az_ij = atan2`` of
``R(theta_i)^T (p_j - p_i)`` (2-D, counter-clockwise ``R``), or the unit vector
``u_ij = R_i^T vers(p_j - p_i)`` (3-D). Both ends of an edge measure (mutual sensing,
Sec. 3.1). The relative rotation of an edge ``(i, j)`` is ``R_j^i = R_i^T R_j``; in 2-D its angle
is ``theta_j - theta_i`` (the thesis's ``theta_j^i``). Angles are radians wrapped to
``[-pi, pi)``. Orientations are reported relative to a reference node (node 0, or the smallest
node of each connected component) whose orientation is 0 / the identity.

Edge angles ``y`` / ``psi`` follow the row order and orientation of the caller's ``edges``:
``y[k]`` estimates ``theta[edges[k, 1]] - theta[edges[k, 0]]``. The thesis orients every edge
from the lower to the higher index (Sec. 4.2, :func:`teamloc.estimators.graphs.orient_edges`);
the estimators here are invariant to that choice.

Contents: relative rotations (eq. 3.2), the ring least squares (eq. 4.5-4.6, Theorem 20), the
cycle-distributed iteration (eq. 4.7, Theorem 21), absolute orientations and per-component
references (Theorem 11), the certified synchroniser :func:`synchronize` (beyond the thesis),
the Cramer-Rao bound, frame localization (Problem 7, Proposition 13), and 3-D (Lemma 10,
Proposition 22, Lemmas 23-28, with an SO(3) estimator).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla
from numba import njit
from numpy.typing import ArrayLike

from teamloc.estimators.bearing import GlobalBearingResult, global_bearing_embedding
from teamloc.estimators.graphs import (
    MAX_ITERATIONS,
    MAX_WEIGHT,
    Components,
    CycleBasis,
    _small_components,
    _small_forest,
    adjacency_matrix,
    as_float_array,
    connected_components,
    cycle_basis,
    incidence_matrix,
    path_sums,
    shown,
    spanning_forest,
    triangles,
    validate_count,
    validate_edges,
    validate_node_count,
    validate_number,
    validate_weights,
)
from teamloc.geometry import wrap_angle, wrap_scalar

__all__ = [
    "CycleDistributedResult",
    "FeasibleRotations",
    "FrameResult",
    "Localizability3D",
    "Orientations",
    "Rotations3DResult",
    "SyncResult",
    "TriangleSolutions",
    "absolute_orientations",
    "cycle_distributed",
    "feasible_rotations",
    "frame_localization",
    "frame_localization_3d",
    "localizability_3d",
    "orientation_crlb",
    "relative_rotations",
    "ring_estimate",
    "synchronize",
    "synchronize_3d",
    "triangle_solutions",
]

# Dense linear algebra below this many unknowns (eigvalsh/inverse on a few hundred rows is
# cheaper than setting up ARPACK or sparse factorizations).
_DENSE_LIMIT = 400


# --------------------------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------------------------


def _check_vector(x, m: int, name: str) -> np.ndarray:
    a = as_float_array(x, name)
    if a.ndim != 1 or a.shape[0] != m:
        raise ValueError(f"{name} must have shape ({m},) to match edges, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def _check_units(u, m: int, name: str) -> np.ndarray:
    a = as_float_array(u, name)
    if a.shape != (m, 3):
        raise ValueError(f"{name} must have shape ({m}, 3) to match edges, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    # Rows of 1e308 overflow the norm (inf: the row became 0 or NaN, and an eigen-solver
    # failed to converge - found by the fuzz tests); such rows are scaled down first.
    scale = np.abs(a).max(axis=1, initial=0.0)
    a = np.where(scale[:, None] > 1e150, a / np.maximum(scale, 1.0)[:, None], a)
    norm = np.linalg.norm(a, axis=1)
    if np.any(norm < 1e-12):
        raise ValueError(f"{name} has zero-length rows at {np.flatnonzero(norm < 1e-12)[:5]}")
    return a / norm[:, None]


# --------------------------------------------------------------------------------------------
# eq. 3.2 and the ring (Sec. 4.3)
# --------------------------------------------------------------------------------------------


def relative_rotations(edges: ArrayLike, az_ij: ArrayLike, az_ji: ArrayLike) -> np.ndarray:
    """Relative rotation angle of every mutual edge from its two azimuths (eq. 3.2).

    ``y_k = proj(az_ij - az_ji + pi)`` estimates ``theta_j - theta_i`` for
    ``(i, j) = edges[k]``. With azimuth noise of standard deviation ``s`` on each end, ``y``
    has standard deviation ``sqrt(2) s`` (eq. 4.1).

    Parameters
    ----------
    edges : array_like, shape (m, 2)
        Mutual edges ``(i, j)``, each undirected pair once.
    az_ij : array_like, shape (m,)
        Azimuth of ``j`` measured by ``i`` in ``i``'s frame (rad).
    az_ji : array_like, shape (m,)
        Azimuth of ``i`` measured by ``j`` in ``j``'s frame (rad).

    Returns
    -------
    ndarray, shape (m,)
        Edge angles in ``[-pi, pi)``.

    Raises
    ------
    ValueError
        If ``edges`` is invalid (:func:`teamloc.estimators.graphs.validate_edges` without a
        node count) or an azimuth array has the wrong shape or non-finite entries.

    Examples
    --------
    >>> theta = np.array([0.0, 1.0, -2.5])
    >>> P = np.array([[0.0, 0.0], [2.0, 0.5], [1.0, 2.0]])
    >>> e = np.array([[0, 1], [1, 2], [2, 0]])
    >>> d = P[e[:, 1]] - P[e[:, 0]]
    >>> b = np.arctan2(d[:, 1], d[:, 0])
    >>> y = relative_rotations(e, b - theta[e[:, 0]], b + np.pi - theta[e[:, 1]])
    >>> np.round(y, 6).tolist(), np.round(wrap_angle(theta[e[:, 1]] - theta[e[:, 0]]), 6).tolist()
    ([1.0, 2.783185, 2.5], [1.0, 2.783185, 2.5])
    """
    e = validate_edges(None, edges)
    a = _check_vector(az_ij, len(e), "az_ij")
    b = _check_vector(az_ji, len(e), "az_ji")
    return wrap_angle(a - b + np.pi)


def ring_estimate(y: ArrayLike) -> np.ndarray:
    """Least-squares edge angles on a ring (eq. 4.5-4.6; Theorem 20).

    ``y[k]`` measures ``theta_{k+1} - theta_k`` on the ring edge ``(k, (k+1) mod n)``, so every
    edge is traversed along the cycle and the cycle vector is all ones. (The thesis stores the
    closing edge as ``y_n^1 = -y[n-1]`` with cycle-vector entry ``-1``; the result is the same.)
    The result ``psi = proj(y - proj(sum(y)) / n)`` is the orthogonal projection of ``y`` onto
    the affine subspace ``sum(psi) = 2 pi k'`` nearest to it, which is the exact minimiser of
    (4.4) on a ring (each of the ``n`` edges absorbs ``1/n`` of the wrapped cycle error).

    Parameters
    ----------
    y : array_like, shape (n,)
        Measured edge angles around the ring, ``n >= 3``.

    Returns
    -------
    ndarray, shape (n,)
        Consistent edge angles in ``[-pi, pi)``.

    Raises
    ------
    ValueError
        If ``y`` is not a finite 1-D array of at least 3 entries.

    Examples
    --------
    >>> np.round(ring_estimate([0.5, 0.7, -0.2, -0.6]), 6).tolist()
    [0.4, 0.6, -0.3, -0.7]
    """
    yy = as_float_array(y, "y")
    if yy.ndim != 1 or yy.size < 3:
        raise ValueError(f"a ring needs y of shape (n,) with n >= 3, got {yy.shape}")
    if not np.all(np.isfinite(yy)):
        raise ValueError("y contains NaN or inf")
    delta = wrap_angle(yy.sum())
    return wrap_angle(yy - delta / yy.size)


# --------------------------------------------------------------------------------------------
# absolute orientations (Theorem 11)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Orientations:
    """Node orientations from edge angles.

    Attributes
    ----------
    theta
        (n,) orientation of each node relative to its component's reference, in
        ``[-pi, pi)``; 0 at the references.
    localizable
        (n,) bool, nodes in the reference node's component. The others are not
        orientation localizable relative to it (Theorem 11); their ``theta`` is relative to the
        reference of their own component.
    components
        (n,) component label of each node.
    references
        (c,) reference node of each component (the chosen reference for its own
        component, the smallest node for the others).
    consistency
        largest ``|proj(theta_j - theta_i - psi_e)|`` over edges; 0 for consistent
        angles, otherwise ``theta`` integrates ``psi`` along a breadth-first spanning forest.
    """

    theta: np.ndarray
    localizable: np.ndarray
    components: np.ndarray
    references: np.ndarray
    consistency: float


def _references(comps: Components, reference: int) -> np.ndarray:
    refs = comps.roots.copy()
    refs[comps.labels[reference]] = reference
    return refs


def absolute_orientations(
    n: int, edges: ArrayLike, psi: ArrayLike, reference: int = 0
) -> Orientations:
    """Node orientations relative to a reference node from consistent edge angles.

    Theorem 11: ``theta_i^1`` is the sum of the relative angles along any path from the
    reference. Every connected component gets its own reference (the given one for its
    component, the smallest node for the others), and ``localizable`` says which nodes are
    orientation localizable relative to ``reference``.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Edges, each undirected pair once.
    psi : array_like, shape (m,)
        Edge angles, ``psi[k] ~ theta[edges[k, 1]] - theta[edges[k, 0]]``.
    reference : int, optional
        Reference node, in ``[0, n)``.

    Returns
    -------
    Orientations
        Orientations integrated along a breadth-first spanning forest, per-component
        references, and the largest inconsistency of ``psi`` around cycles.

    Raises
    ------
    ValueError
        If the graph or ``psi`` is invalid or ``reference`` is not a node index.

    Examples
    --------
    Two components, {0, 1, 2} and {3, 4}: node 3 is the second one's reference.

    >>> o = absolute_orientations(5, [[0, 1], [1, 2], [3, 4]], [0.5, -0.2, 1.0])
    >>> np.round(o.theta, 6).tolist(), o.localizable.tolist(), o.references.tolist()
    ([0.0, 0.5, 0.3, 0.0, 1.0], [True, True, True, False, False], [0, 3])
    """
    n = validate_node_count(n)  # not None: these functions need the node count
    e = validate_edges(n, edges)
    p = _check_vector(psi, len(e), "psi")
    reference = validate_count(reference, "reference", maximum=n - 1)
    comps = connected_components(n, e)
    refs = _references(comps, int(reference))
    forest = spanning_forest(n, e, roots=refs, components=comps)
    theta = wrap_angle(path_sums(forest, p))
    mismatch = wrap_angle(theta[e[:, 1]] - theta[e[:, 0]] - p)
    return Orientations(
        theta=theta,
        localizable=comps.labels == comps.labels[reference],
        components=comps.labels,
        references=refs,
        consistency=float(np.max(np.abs(mismatch))),
    )


# --------------------------------------------------------------------------------------------
# the cycle-distributed iteration (eq. 4.7, Theorem 21)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CycleDistributedResult:
    """Result of the cycle-distributed iteration (4.7).

    Attributes
    ----------
    psi
        (m,) final edge angles, wrapped to ``[-pi, pi)``.
    theta
        (n,) node orientations integrated from ``psi`` (see :class:`Orientations`).
    iterations
        number of updates performed.
    converged
        the largest cycle error fell to ``tol`` or below.
    kappa
        the step used.
    cycle_error_history
        (iterations + 1, r) cycle errors (4.2) of the chosen cycles before
        each update (Fig. 4.2); ``(0, r)`` when ``history=False``.
    psi_history
        (iterations + 1, m) edge angles before each update, continuous from ``y``
        (not wrapped, so the curves of Fig. 4.1 have no jumps); ``(0, m)`` when
        ``history=False``.
    cycle_error_max
        (iterations + 1,) largest absolute cycle error before each update.
    lambda_min
        smallest eigenvalue of ``F = C C^T``; for fundamental bases not computed but
        its lower bound 1 (``F = I + N N^T``).
    lambda_max
        largest eigenvalue of ``F``.
    kappa_limit
        ``2 / lambda_max``, the exact stability limit of the step.
    cycles
        the cycle set used.
    components
        (n,) component labels.
    localizable
        (n,) nodes in node 0's component.
    """

    psi: np.ndarray
    theta: np.ndarray
    iterations: int
    converged: bool
    kappa: float
    cycle_error_history: np.ndarray
    psi_history: np.ndarray
    cycle_error_max: np.ndarray
    lambda_min: float
    lambda_max: float
    kappa_limit: float
    cycles: CycleBasis
    components: np.ndarray
    localizable: np.ndarray


def _spectrum_ends(C: sp.csr_array, need_min: bool) -> tuple[float, float]:
    """Smallest and largest eigenvalues of ``F = C C^T`` (the smallest only when asked; 1.0,
    the bound for fundamental bases, otherwise). A singular ``F`` (dependent cycles) gives 0."""
    r = C.shape[0]
    if r == 0:
        return 1.0, 0.0
    if r <= _DENSE_LIMIT:
        ev = np.linalg.eigvalsh((C @ C.T).toarray())
        return (float(ev[0]) if need_min else 1.0), float(ev[-1])
    # F itself can be nearly dense for long fundamental cycles: multiply through C instead.
    CT = C.T.tocsr()
    op = spla.LinearOperator((r, r), matvec=lambda x: C @ (CT @ x), dtype=float)
    v0 = np.ones(r)
    lmax = float(spla.eigsh(op, k=1, which="LA", v0=v0, tol=1e-8, return_eigenvectors=False)[0])
    if not need_min:
        return 1.0, lmax
    F = (C @ CT).tocsc()
    try:
        lmin = spla.eigsh(F, k=1, sigma=0.0, which="LM", v0=v0, return_eigenvectors=False)[0]
    except RuntimeError:
        return 0.0, lmax
    return float(lmin), lmax


def _cycle_set(
    n: int, e: np.ndarray, cycles: Literal["fundamental", "minimum"] | CycleBasis
) -> CycleBasis:
    """The cycles to iterate over: a given basis (checked against the edges) or a new one."""
    if isinstance(cycles, CycleBasis):
        if cycles.matrix.shape[1] != len(e):
            raise ValueError(f"cycles has {cycles.matrix.shape[1]} columns, edges has {len(e)}")
        return cycles
    return cycle_basis(n, e, cycles)


@dataclass(frozen=True)
class _CycleRun:
    """The iteration's end state and its record (see :class:`CycleDistributedResult`)."""

    psi: np.ndarray
    iterations: int
    cycle_error_max: list[float]
    cycle_error_history: list[np.ndarray]
    psi_history: list[np.ndarray]


def _iterate_cycles(
    C, CT, y: np.ndarray, kappa: float, tol: float, max_iters: int, history: bool
) -> _CycleRun:
    """``psi(t+1) = psi(t) - kappa C^T proj(C psi(t))`` from ``psi(0) = y`` until every cycle
    error is at most ``tol`` or ``max_iters`` updates."""
    psi = y.copy()
    eps = wrap_angle(C @ psi)
    emax = [float(np.max(np.abs(eps), initial=0.0))]
    eps_hist = [eps] if history else []
    psi_hist = [psi.copy()] if history else []
    it = 0
    while it < max_iters and emax[-1] > tol:
        psi -= kappa * (CT @ eps)
        eps = wrap_angle(C @ psi)
        emax.append(float(np.max(np.abs(eps))))
        if history:
            eps_hist.append(eps)
            psi_hist.append(psi.copy())
        it += 1
    return _CycleRun(
        psi=psi,
        iterations=it,
        cycle_error_max=emax,
        cycle_error_history=eps_hist,
        psi_history=psi_hist,
    )


def cycle_distributed(
    n: int,
    edges: ArrayLike,
    y: ArrayLike,
    kappa: float | None = None,
    cycles: Literal["fundamental", "minimum"] | CycleBasis = "fundamental",
    max_iters: int = 10_000,
    tol: float = 1e-9,
    *,
    history: bool = True,
) -> CycleDistributedResult:
    """The thesis's cycle-distributed estimator (eq. 4.7).

    ``psi(t+1) = psi(t) - kappa C^T proj(C psi(t))``, ``psi(0) = y``, over a set of independent
    cycles (rows of ``C``: a fundamental basis from a BFS spanning forest, a minimum cycle
    basis, or a given :class:`~teamloc.estimators.graphs.CycleBasis`). Stops when every cycle
    error ``|proj(C psi)|`` is at most ``tol`` (then ``converged``) or after ``max_iters``
    updates.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Edges, each undirected pair once.
    y : array_like, shape (m,)
        Measured edge angles: ``y[k]`` estimates ``theta[edges[k, 1]] - theta[edges[k, 0]]``.
    kappa : float, optional
        Step, a finite number ``> 0``; default the optimal fixed step of the linear part (see
        Notes).
    cycles : {"fundamental", "minimum"} or CycleBasis, optional
        The cycle set.
    max_iters : int, optional
        Most updates, an integer ``>= 0``.
    tol : float, optional
        Convergence threshold on the largest cycle error (rad), a finite number ``> 0``.
    history : bool, optional
        Record the cycle errors and edge angles before each update.

    Returns
    -------
    CycleDistributedResult
        The final edge angles, the orientations they integrate to, and the run's record.

    Raises
    ------
    ValueError
        If the graph or ``y`` is invalid, ``max_iters`` is not an integer ``>= 0``, ``tol``
        or ``kappa`` is not a finite number ``> 0`` (one line naming it), or a given basis does
        not match the edges.

    Notes
    -----
    Convergence (Theorem 21, sharpened). The cycle errors evolve as
    ``eps(t+1) = proj((I - kappa F) eps(t))`` with ``F = C C^T``, and
    ``|eps(t+1)| <= |I - kappa F| |eps(t)|`` (proj never lengthens a vector), so the iteration
    converges for every ``0 < kappa < 2 / lambda_max(F)`` at the rate
    ``max_i |1 - kappa lambda_i|`` per step, and diverges (the result flags it) above the
    limit. The thesis's bound ``kappa < 2 / (1 + lambda_max)`` is sufficient but not
    necessary, and its rate ``rho = (1 - kappa)^2`` (for ``|eps|^2``) holds only when
    ``lambda_min(F) >= 1``, true for fundamental bases (``F = I + N N^T``) but not in general
    (a minimum basis can have ``lambda_min < 1``). Default ``kappa``: the optimal fixed step
    ``2 / (lambda_min + lambda_max)`` of the linear part, except that ``lambda_min >= 1`` is
    replaced by 1, so fundamental bases get Theorem 21's ``2 / (1 + lambda_max)`` (the edge of
    its range, strictly inside the true one, optimal when ``lambda_min = 1``) and other bases
    a larger, still stable step when their ``lambda_min < 1``.

    Optimality (the question left open in Sec. 4.4). Every update lies in the row space of
    ``C``, and at convergence ``C psi = 2 pi k``; so ``psi`` is the orthogonal projection of ``y``
    onto the affine subspace ``{C psi = 2 pi k}`` it ends in, i.e. the exact least-squares
    solution of (4.4) restricted to that subspace. It is the optimum of (4.4) iff that
    subspace is the best one; the subspace is essentially picked by wrapping each basis
    cycle's sum ``C y``, which long cycles get wrong at high noise. :func:`synchronize` selects
    it from a certified global estimate instead.

    Examples
    --------
    A ring of four nodes with a cycle error of 0.4 rad: each edge absorbs a quarter of it,
    as in the closed form :func:`ring_estimate`.

    >>> ring = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    >>> y = np.array([0.5, 0.7, -0.2, -0.6])
    >>> res = cycle_distributed(4, ring, y)
    >>> res.converged, np.round(res.psi, 6).tolist()
    (True, [0.4, 0.6, -0.3, -0.7])
    >>> np.round(ring_estimate(y), 6).tolist()
    [0.4, 0.6, -0.3, -0.7]
    """
    n = validate_node_count(n)  # not None: these functions need the node count
    e = validate_edges(n, edges)
    yy = _check_vector(y, len(e), "y")
    max_iters = validate_count(max_iters, "max_iters", maximum=MAX_ITERATIONS)
    tol = validate_number(tol, "tol", above=0.0)
    if kappa is not None:
        kappa = validate_number(kappa, "kappa", above=0.0)
    basis = _cycle_set(n, e, cycles)
    C = basis.matrix.astype(float).tocsr()
    CT = C.T.tocsr()
    lmin, lam = _spectrum_ends(C, need_min=basis.kind != "fundamental")
    # Optimal fixed step 2 / (lambda_min + lambda_max), with lambda_min >= 1 replaced by
    # Theorem 21's 1 (exact for fundamental bases) and a singular F falling back to it too.
    low = lmin if 0.0 < lmin < 1.0 else 1.0
    k = 2.0 / (low + lam) if kappa is None else kappa

    r, m = C.shape
    if r * m <= _DENSE_LIMIT**2:
        # Below ~1e5 entries a dense matvec is cheaper than scipy.sparse's call overhead.
        C, CT = C.toarray(), CT.toarray()
    run = _iterate_cycles(C, CT, yy, k, tol, max_iters, history)
    orient = absolute_orientations(n, e, wrap_angle(run.psi))
    return CycleDistributedResult(
        psi=wrap_angle(run.psi),
        theta=orient.theta,
        iterations=run.iterations,
        converged=run.cycle_error_max[-1] <= tol,
        kappa=k,
        cycle_error_history=np.array(run.cycle_error_history).reshape(
            len(run.cycle_error_history), r
        ),
        psi_history=np.array(run.psi_history).reshape(len(run.psi_history), m),
        cycle_error_max=np.array(run.cycle_error_max),
        lambda_min=lmin,
        lambda_max=lam,
        kappa_limit=2.0 / lam if lam > 0 else np.inf,
        cycles=basis,
        components=orient.components,
        localizable=orient.localizable,
    )


# --------------------------------------------------------------------------------------------
# certified synchronisation (beyond the thesis)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SyncResult:
    """Result of :func:`synchronize`.

    Attributes
    ----------
    theta
        (n,) orientations relative to node 0 (``theta[0] == 0``; other components relative
        to their smallest node), in ``[-pi, pi)``.
    psi
        (m,) consistent edge angles ``proj(theta_j - theta_i)``.
    cost
        the (4.4) cost ``sum_e w_e proj(psi_e - y_e)^2`` (``|psi - y|^2`` unweighted).
    certified
        the chordal estimate is a certified global optimum (``certificate >= -tol *
        max(Lambda)``).
    certificate
        smallest eigenvalue of the dual certificate ``Lambda - W`` (about 0 when
        certified, clearly negative when the relaxation is not tight there).
    lower_bound
        certified lower bound on the global minima of the chordal cost and of (4.4).
    gap
        ``cost - lower_bound`` (>= 0), a bound on how far ``cost`` can be above (4.4)'s global
        minimum.
    chordal_cost
        chordal cost of the chordal estimate.
    residual
        (m,) ``proj(psi - y)``.
    components
        (n,) component labels.
    localizable
        (n,) nodes in node 0's component.
    references
        (c,) reference node per component.
    iterations
        majorize-minimize iterations on the chordal cost.
    projections
        alternations of the (4.4) projection step.
    init
        ``"tree"`` or ``"anchored"`` (the fallback initialisation, used when the tree start
        was not certified and the anchored one did better).
    """

    theta: np.ndarray
    psi: np.ndarray
    cost: float
    certified: bool
    certificate: float
    lower_bound: float
    gap: float
    chordal_cost: float
    residual: np.ndarray
    components: np.ndarray
    localizable: np.ndarray
    references: np.ndarray
    iterations: int
    projections: int
    init: str


Solver = Callable[[np.ndarray], np.ndarray]


def _grounded_laplacian(L: sp.csr_array, refs: np.ndarray) -> Solver:
    """Solver for a weighted Laplacian with the reference of every component fixed at 0
    (returns 0 there), factored once."""
    n = L.shape[0]
    free = np.ones(n, dtype=bool)
    free[refs] = False
    idx = np.flatnonzero(free)
    if idx.size == 0:
        return lambda rhs: np.zeros(n)
    # Laplacians are SPD once grounded: symmetric ordering, no pivoting.
    lu = spla.splu(
        L[idx][:, idx].tocsc(),
        permc_spec="MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )

    def solve(rhs: np.ndarray) -> np.ndarray:
        out = np.zeros(n, dtype=np.result_type(rhs, float))
        out[idx] = lu.solve(np.ascontiguousarray(rhs[idx]))
        return out

    return solve


def _connection_matrix(n: int, e: np.ndarray, y: np.ndarray, w: np.ndarray) -> sp.csr_array:
    """Hermitian ``W`` with ``W[j, i] = w e^{i y}``: ``x^H W x = sum 2 w cos(theta_j - theta_i -
    y)`` for ``x = e^{i theta}``."""
    z = w * np.exp(1j * y)
    return sp.csr_array(
        (np.r_[z, np.conj(z)], (np.r_[e[:, 1], e[:, 0]], np.r_[e[:, 0], e[:, 1]])), shape=(n, n)
    )


def _chordal_cost(B: sp.csr_array, y: np.ndarray, w: np.ndarray, theta: np.ndarray) -> float:
    return float(np.sum(2.0 * w * (1.0 - np.cos(B @ theta - y))))


def _chordal_mm(
    theta: np.ndarray,
    B: sp.csr_array,
    BTw: sp.csr_array,
    y: np.ndarray,
    w: np.ndarray,
    solve: Solver,
    max_iters: int,
) -> tuple[np.ndarray, int]:
    """Majorize-minimize on the chordal cost ``f = sum 2 w (1 - cos r)``: its second derivative
    along each edge is at most ``2 w``, so ``f`` is majorised by its gradient plus the quadratic
    of the Laplacian ``2 L`` and the step ``-L^{-1} B^T (w sin r)`` never increases ``f``. Near
    a minimum it is Newton with the Hessian's ``cos r`` replaced by 1: linear at rate about
    ``max(1 - cos r)``, a few iterations at practical noise, one factorization for all."""
    th = theta.copy()
    for it in range(1, max_iters + 1):
        step = solve(BTw @ np.sin(B @ th - y))
        th -= step
        if np.max(np.abs(step), initial=0.0) < 1e-13:
            return th, it
    return th, max_iters


@dataclass(frozen=True)
class _Certificate:
    certified: bool
    lam_min: float
    lower_bound: float
    chordal: float


def _certify(
    n: int,
    W: sp.csr_array,
    B: sp.csr_array,
    y: np.ndarray,
    w: np.ndarray,
    theta: np.ndarray,
    tol: float,
) -> _Certificate:
    """Dual certificate of the angular-synchronisation SDP at ``x = e^{i theta}``:
    ``Lambda = diag(Re(conj(x) * (W x)))`` and ``S = Lambda - W``. ``S x = 0`` at a critical
    point; ``S >= 0`` proves ``x`` globally optimal for ``max x^H W x`` over unit-modulus ``x``
    (and the SDP tight). For any ``S``, ``W <= Lambda + mu I`` with
    ``mu = max(0, -lambda_min(S))`` gives the lower bound ``chordal(x) - n mu``."""
    x = np.exp(1j * theta)
    lam = np.real(np.conj(x) * (W @ x))
    S = (sp.diags_array(lam) - W).tocsc()
    scale = max(float(np.max(np.abs(lam), initial=0.0)), np.finfo(float).tiny)
    delta = tol * scale
    chordal = _chordal_cost(B, y, w, theta)
    if n <= _DENSE_LIMIT:
        lmin = float(np.linalg.eigvalsh(S.toarray())[0])
    else:
        lmin = _lambda_min_hermitian(S, delta)
    return _Certificate(
        certified=lmin >= -delta,
        lam_min=lmin,
        lower_bound=chordal - n * max(0.0, -lmin),
        chordal=chordal,
    )


def _lambda_min_hermitian(S: sp.csc_array, delta: float) -> float:
    """Smallest eigenvalue of a sparse Hermitian ``S`` that is expected to be about 0.

    First an LDL^H-type factorization of ``S + delta I`` without pivoting: all pivots positive
    proves ``S + delta I > 0`` (Sylvester's law of inertia). Then shift-invert Lanczos with that
    factorization gives ``lambda_min`` in a couple of iterations (the null vector is extremely
    well separated after inversion). When the factorization reveals a non-positive pivot,
    ``lambda_min < -delta`` and plain Lanczos from the bottom finds it."""
    n = S.shape[0]
    A = (S + delta * sp.eye_array(n, format="csc")).tocsc()
    try:
        lu = spla.splu(
            A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )
        pd = bool(np.array_equal(lu.perm_r, lu.perm_c) and np.all(lu.U.diagonal().real > 0))
    except RuntimeError:
        pd = False
    if pd:
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=complex)
        mu = spla.eigsh(A, k=1, sigma=0.0, OPinv=op, which="LM", return_eigenvectors=False)
        return float(np.real(mu[0])) - delta
    vals = spla.eigsh(S, k=1, which="SA", tol=1e-8, maxiter=20 * n, return_eigenvectors=False)
    return float(np.real(vals[0]))


def _anchored_init(
    n: int, W: sp.csr_array, w: np.ndarray, e: np.ndarray, refs: np.ndarray
) -> np.ndarray:
    """Least-squares relaxation with anchors: minimise ``sum w |x_j - e^{i y} x_i|^2`` over
    complex ``x`` with ``x = 1`` at the references (a linear solve with the connection
    Laplacian), then keep the phases."""
    deg = np.zeros(n)
    np.add.at(deg, e.ravel(), np.repeat(w, 2))
    Lc = (sp.diags_array(deg) - W).tocsr()
    free = np.ones(n, dtype=bool)
    free[refs] = False
    idx = np.flatnonzero(free)
    x = np.ones(n, dtype=complex)
    if idx.size:
        rhs = -(Lc[idx][:, refs] @ np.ones(len(refs)))
        x[idx] = spla.splu(Lc[idx][:, idx].tocsc(), permc_spec="MMD_AT_PLUS_A").solve(rhs)
    return np.angle(x)


def _project_44(
    theta: np.ndarray,
    B: sp.csr_array,
    BTw: sp.csr_array,
    y: np.ndarray,
    solve: Solver,
    max_rounds: int = 50,
) -> tuple[np.ndarray, int]:
    """Exact least squares of (4.4) on the affine subspace selected by ``theta``.

    (4.4) is ``min |psi - y|^2`` over ``psi = B theta + 2 pi z`` with integer ``z`` (the
    consistent edge angles). For fixed ``z`` (``y_tilde = y + 2 pi z``, the measurements
    unwrapped next to ``B theta``) it is the weighted Laplacian solve
    ``L theta = B^T W y_tilde``; re-selecting ``z`` edge by edge never increases the cost, so
    alternating reaches a fixed point in finitely many rounds (usually one)."""
    th = theta
    z_prev = None
    for rounds in range(1, max_rounds + 1):
        bt = B @ th
        y_t = bt - wrap_angle(bt - y)
        z = np.rint((y_t - y) / (2 * np.pi)).astype(np.int64)
        if z_prev is not None and np.array_equal(z, z_prev):
            return th, rounds - 1
        th = solve(BTw @ y_t)
        z_prev = z
    return th, max_rounds


@dataclass(frozen=True)
class _SyncOperators:
    """The fixed operators of :func:`synchronize`: incidence ``B``, ``B^T W``, the connection
    matrix and the grounded-Laplacian solver (factored once)."""

    B: sp.csr_array
    BTw: sp.csr_array
    W: sp.csr_array
    lap: Solver


def _chordal_estimate(
    n: int,
    e: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    comps: Components,
    ops: _SyncOperators,
    max_iters: int,
    tol: float,
) -> tuple[np.ndarray, _Certificate, int, str]:
    """Majorize-minimize on the chordal cost from the spanning-forest start, certified; if not
    certified, also from the anchored relaxation, keeping the better. Returns the estimate,
    its certificate, the iterations and which start won."""
    B, BTw, W, lap = ops.B, ops.BTw, ops.W, ops.lap
    forest = spanning_forest(n, e, components=comps)
    theta_c, iters = _chordal_mm(path_sums(forest, y), B, BTw, y, w, lap, max_iters)
    cert = _certify(n, W, B, y, w, theta_c, tol)
    init = "tree"
    if not cert.certified:
        start = _anchored_init(n, W, w, e, comps.roots)
        alt, alt_iters = _chordal_mm(start, B, BTw, y, w, lap, max_iters)
        alt_cert = _certify(n, W, B, y, w, alt, tol)
        iters += alt_iters
        if alt_cert.certified or alt_cert.chordal < cert.chordal:
            theta_c, cert, init = alt, alt_cert, "anchored"
    return theta_c, cert, iters, init


# --------------------------------------------------------------------------------------------
# small graphs: the same algorithm on dense arrays, compiled
# --------------------------------------------------------------------------------------------

# synchronize() runs its numerical part in compiled loops on dense arrays up to this many
# nodes: on a 10-robot team (at every env step) building and multiplying scipy.sparse matrices
# cost ~2.5 ms a call and numpy's per-call overhead on 10-element arrays ~0.3 ms, the
# arithmetic a few us. Measured (disk graphs, mean degree ~5, 2 shared cores): 0.13 / 0.6 ms
# against 2.7 / 3.5 ms sparse at 10 / 56 nodes, a tie at 64, the dense path losing from 72 on
# (its O(n^2 m) solve for all edge columns). Module state so that the tests can set it to -1
# and compare both paths.
_SMALL_SYNC_NODES = 56


@njit(cache=True)
def _small_edge_diff(th, e):
    # B @ th: theta_j - theta_i per edge (bit-identical to the sparse product).
    out = np.empty(e.shape[0])
    for k in range(e.shape[0]):
        out[k] = th[e[k, 1]] - th[e[k, 0]]
    return out


@njit(cache=True)
def _small_matvec(G, v):
    # G @ v by plain loops: numba's @ calls scipy's threaded BLAS (its eigvalsh, threaded the
    # same way, made a 32-node call take 100 ms instead of 0.3 ms on 2 shared cores).
    out = np.zeros(G.shape[0])
    for i in range(G.shape[0]):
        acc = 0.0
        for k in range(G.shape[1]):
            acc += G[i, k] * v[k]
        out[i] = acc
    return out


@njit(cache=True)
def _small_chordal_mm(theta, e, y, G, max_iters):
    # _chordal_mm with the step matrix G = L^{-1} B^T diag(w) (zero rows at the references).
    th = theta.copy()
    for it in range(1, max_iters + 1):
        step = _small_matvec(G, np.sin(_small_edge_diff(th, e) - y))
        th -= step
        if np.max(np.abs(step)) < 1e-13:
            return th, it
    return th, max_iters


@njit(cache=True)
def _small_dual(n, e, y, w, theta):
    # _certify's dual certificate S = Lambda - W at x = e^{i theta} (dense), the scale of
    # Lambda and the chordal cost; its smallest eigenvalue is taken by numpy outside (numba's
    # eigvalsh thrashed like its BLAS products).
    x = np.exp(1j * theta)
    S = np.zeros((n, n), dtype=np.complex128)
    Wx = np.zeros(n, dtype=np.complex128)
    for k in range(e.shape[0]):
        i, j = e[k, 0], e[k, 1]
        z = w[k] * np.exp(1j * y[k])
        S[j, i] = -z
        S[i, j] = -np.conj(z)
        Wx[j] += z * x[i]
        Wx[i] += np.conj(z) * x[j]
    lam = np.real(np.conj(x) * Wx)
    for i in range(n):
        S[i, i] = lam[i]
    scale = max(np.max(np.abs(lam)), np.finfo(np.float64).tiny)
    chordal = np.sum(2.0 * w * (1.0 - np.cos(_small_edge_diff(theta, e) - y)))
    return S, scale, chordal


@njit(cache=True)
def _small_path_sums(parent, parent_edge, parent_sign, depth, values):
    # path_sums, the same pointer doubling (same sums in the same order).
    n = parent.size
    acc = np.zeros(n)
    for i in range(n):
        if parent_edge[i] >= 0:
            acc[i] = parent_sign[i] * values[parent_edge[i]]
    anc = parent.copy()
    rounds = 0
    d = np.max(depth)
    while d > 0:
        rounds += 1
        d >>= 1
    for _ in range(rounds):
        acc = acc + acc[anc]
        anc = anc[anc]
    return acc


@njit(cache=True)
def _small_start(n, e, y, w, max_iters):
    # synchronize up to the first certificate: components, the grounded Laplacian solved for
    # all edge columns (G = L^{-1} B^T diag(w), LU), the spanning-forest start and
    # majorize-minimize from it.
    m = e.shape[0]
    labels, refs = _small_components(n, e)
    free = np.ones(n, dtype=np.bool_)
    free[refs] = False
    local = np.cumsum(free) - 1  # row of each free node in the grounded system
    k_free = n - refs.size
    G = np.zeros((n, m))
    if k_free:
        L = np.zeros((k_free, k_free))
        BTw = np.zeros((k_free, m))
        for k in range(m):
            i, j = e[k, 0], e[k, 1]
            if free[i]:
                L[local[i], local[i]] += w[k]
                BTw[local[i], k] = -w[k]
            if free[j]:
                L[local[j], local[j]] += w[k]
                BTw[local[j], k] = w[k]
            if free[i] and free[j]:
                L[local[i], local[j]] -= w[k]
                L[local[j], local[i]] -= w[k]
        X = np.linalg.solve(L, BTw)
        for i in range(n):
            if free[i]:
                G[i] = X[local[i]]
    _, parent, parent_edge, parent_sign, depth, _ = _small_forest(n, e, labels, refs, True)
    theta0 = _small_path_sums(parent, parent_edge, parent_sign, depth, y)
    theta, iters = _small_chordal_mm(theta0, e, y, G, max_iters)
    return labels, refs, G, theta, iters


@njit(cache=True)
def _small_anchored(n, e, y, w, refs, G, max_iters):
    # _anchored_init (anchored least squares with the connection Laplacian, phases kept), then
    # majorize-minimize from it.
    free = np.ones(n, dtype=np.bool_)
    free[refs] = False
    local = np.cumsum(free) - 1
    k_free = n - refs.size
    x = np.ones(n, dtype=np.complex128)
    if k_free:
        Lc = np.zeros((k_free, k_free), dtype=np.complex128)
        rhs = np.zeros(k_free, dtype=np.complex128)
        for k in range(e.shape[0]):
            i, j = e[k, 0], e[k, 1]
            z = w[k] * np.exp(1j * y[k])  # W[j, i]; W[i, j] is its conjugate
            if free[i]:
                Lc[local[i], local[i]] += w[k]
            if free[j]:
                Lc[local[j], local[j]] += w[k]
            if free[i] and free[j]:
                Lc[local[j], local[i]] -= z
                Lc[local[i], local[j]] -= np.conj(z)
            elif free[j]:  # i is a reference, x_i = 1
                rhs[local[j]] += z
            elif free[i]:
                rhs[local[i]] += np.conj(z)
        sol = np.linalg.solve(Lc, rhs)
        for i in range(n):
            if free[i]:
                x[i] = sol[local[i]]
    return _small_chordal_mm(np.angle(x), e, y, G, max_iters)


@njit(cache=True)
def _small_finish(n, e, y, w, labels, refs, G, theta_c):
    # _project_44 (exact least squares of (4.4) on the subspace selected by theta_c), then
    # orientations relative to each component's reference, edge angles, residuals and cost.
    m = e.shape[0]
    th = theta_c
    z_prev = np.zeros(m, dtype=np.int64)
    rounds = 50
    for r in range(1, 51):
        bt = _small_edge_diff(th, e)
        y_t = np.empty(m)
        z = np.empty(m, dtype=np.int64)
        for k in range(m):
            y_t[k] = bt[k] - wrap_scalar(bt[k] - y[k])
            z[k] = np.int64(np.rint((y_t[k] - y[k]) / (2 * np.pi)))
        if r > 1 and np.array_equal(z, z_prev):
            rounds = r - 1
            break
        th = _small_matvec(G, y_t)
        z_prev = z
    theta = np.empty(n)
    for i in range(n):
        theta[i] = wrap_scalar(th[i] - th[refs[labels[i]]])
    psi = np.empty(m)
    residual = np.empty(m)
    cost = 0.0
    for k in range(m):
        psi[k] = wrap_scalar(theta[e[k, 1]] - theta[e[k, 0]])
        residual[k] = wrap_scalar(psi[k] - y[k])
        cost += w[k] * residual[k] ** 2
    return theta, psi, residual, cost, rounds


def _small_certify(n: int, e, y, w, theta, tol: float) -> _Certificate:
    """:func:`_certify` for the small-graph path (dense ``eigvalsh``, as the sparse path below
    ``_DENSE_LIMIT``)."""
    S, scale, chordal = _small_dual(n, e, y, w, theta)
    lmin = float(np.linalg.eigvalsh(S)[0])
    return _Certificate(
        certified=lmin >= -tol * scale,
        lam_min=lmin,
        lower_bound=float(chordal) - n * max(0.0, -lmin),
        chordal=float(chordal),
    )


def _small_synchronize(n: int, e, y, w, max_iters: int, tol: float) -> tuple:
    """:func:`synchronize` after its input checks, for small graphs: the same steps as the
    sparse path (components, spanning-forest start, majorize-minimize, certificate, anchored
    restart, projection onto (4.4)) in compiled loops on dense arrays, the grounded Laplacian
    solved once for all edge columns (LU) so that every later solve is a matrix-vector
    product."""
    labels, refs, G, theta_c, iters = _small_start(n, e, y, w, max_iters)
    cert = _small_certify(n, e, y, w, theta_c, tol)
    init = "tree"
    if not cert.certified:
        alt, alt_iters = _small_anchored(n, e, y, w, refs, G, max_iters)
        alt_cert = _small_certify(n, e, y, w, alt, tol)
        iters += alt_iters
        if alt_cert.certified or alt_cert.chordal < cert.chordal:
            theta_c, cert, init = alt, alt_cert, "anchored"
    theta, psi, residual, cost, rounds = _small_finish(n, e, y, w, labels, refs, G, theta_c)
    return labels, refs, theta, psi, residual, float(cost), iters, rounds, cert, init


def synchronize(
    n: int,
    edges: ArrayLike,
    y: ArrayLike,
    weights: ArrayLike | None = None,
    *,
    tol: float = 1e-8,
    max_iters: int = 100,
) -> SyncResult:
    """Certified least-squares orientations for an arbitrary graph (beyond the thesis).

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Edges, each undirected pair once.
    y : array_like, shape (m,)
        Measured edge angles ``y_e ~ theta_j - theta_i`` (e.g. :func:`relative_rotations`).
    weights : array_like, shape (m,), optional
        Inverse variances ``w_e`` of the measurements (default 1).
    tol : float, optional
        Relative tolerance of the certificate, a finite number ``>= 0``: certified when the
        smallest eigenvalue of the dual certificate is at least ``-tol * max(Lambda)``.
    max_iters : int, optional
        Most majorize-minimize iterations per start, an integer ``>= 0``.

    Returns
    -------
    SyncResult
        Orientations, consistent edge angles, the (4.4) cost and the certificate.

    Raises
    ------
    ValueError
        If the graph, ``y`` or ``weights`` are invalid, ``tol`` is not a finite number ``>= 0``
        or ``max_iters`` is not an integer ``>= 0`` (one line naming it).

    Notes
    -----
    Costs. For ``y_e ~ theta_j - theta_i`` with inverse variances ``w_e``:

    * **(4.4)**, the thesis's least squares: ``sum_e w_e (psi_e - y_e)^2`` over consistent
      ``psi`` (zero wrapped error on every cycle), i.e. ``psi = B theta + 2 pi z`` with integer
      ``z``; equivalently ``sum_e w_e proj(theta_j - theta_i - y_e)^2``, the geodesic cost on
      the circle. It is piecewise quadratic: one quadratic per affine subspace ``z``.
    * **chordal**: ``sum_e w_e |e^{i theta_j} - e^{i (theta_i + y_e)}|^2 = sum 2 w_e (1 - cos
      r_e)``, the von Mises maximum likelihood; its minimisation is the angular
      synchronisation problem ``max x^H W x`` over ``|x_i| = 1``, whose SDP relaxation has the
      dual certificate ``Lambda - W >= 0`` checked here.

    Algorithm. Start from the measurements integrated along a breadth-first spanning forest
    (central roots), run majorize-minimize on the chordal cost with one factorization of the
    weighted Laplacian (:func:`_chordal_mm`), and certify the critical point reached (sparse
    ``LDL^H`` inertia test plus shift-invert Lanczos for large graphs, dense ``eigvalsh`` for
    small). If it is not certified, restart from the anchored least-squares relaxation and keep
    the better. Finally project onto (4.4): choose the integer corrections ``z`` next to the
    chordal estimate and solve the weighted Laplacian exactly; alternate to a fixed point.

    What is certified. ``certified`` and ``certificate`` concern the chordal cost: a certified
    estimate is its global minimum. The returned ``theta`` minimises (4.4) exactly on the
    affine subspace selected (and locally in ``z``). Since ``r^2 >= 2 (1 - cos r)`` for every
    ``r``, the certified chordal minimum is also a lower bound on (4.4)'s global minimum:
    ``gap = cost - lower_bound`` bounds the remaining suboptimality for (4.4) (tiny at low
    noise, where the two costs agree to fourth order in the residuals). The (4.4) estimate is
    the efficient (Cramer-Rao) estimator of the linear Gaussian model once the subspace is
    right; see :func:`orientation_crlb`.

    Each component is solved with its own reference (Theorem 11); ``theta[0] == 0``.
    Cost: a few sparse solves with one real and one complex factorization, O(n log n)-ish for
    planar-like graphs (about 0.2 s for 10,000 nodes, mean degree 8, here).

    Small graphs (at most 56 nodes, e.g. a robot team at every step of an environment) run the
    same algorithm in compiled loops on dense arrays: the grounded Laplacian is factored
    densely (LU) and solved once for all edge columns, so each majorize-minimize step and each
    projection round is one matrix-vector product; the certificate's ``eigvalsh`` is dense on
    both paths. The results equal the sparse path's to rounding (about 1e-14 here) and its
    discrete outcomes (forest, iterations, certificate, start) exactly, except where the two
    starts end uncertified with chordal costs equal to rounding and either may be kept. About
    0.1 ms for 10 nodes and 16 edges, against about 3 ms through scipy.sparse.

    Examples
    --------
    Noise-free edge angles of a 4-node graph give the orientations relative to node 0:

    >>> theta = np.array([0.0, 1.0, -2.5, 3.0])
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]])
    >>> res = synchronize(4, e, wrap_angle(theta[e[:, 1]] - theta[e[:, 0]]))
    >>> res.certified, np.round(res.theta, 6).tolist(), f"{res.cost:.1e}"
    (True, [0.0, 1.0, -2.5, 3.0], '0.0e+00')
    """
    n = validate_node_count(n)  # not None: these functions need the node count
    e = validate_edges(n, edges)
    m = len(e)
    yy = _check_vector(y, m, "y")
    w = validate_weights(weights, m, at_most=MAX_WEIGHT)
    tol = validate_number(tol, "tol", at_least=0.0)
    max_iters = validate_count(max_iters, "max_iters", maximum=MAX_ITERATIONS)
    if n <= _SMALL_SYNC_NODES:
        out = _small_synchronize(n, e, yy, w, max_iters, tol)
        labels, refs, theta, psi, residual, cost, iters, rounds, cert, init = out
    else:
        comps = connected_components(n, e)
        labels, refs = comps.labels, comps.roots
        B = incidence_matrix(n, e)
        BTw = (B.T @ sp.diags_array(w)).tocsr()
        L = (BTw @ B).tocsr()
        lap = _grounded_laplacian(L, refs)
        ops = _SyncOperators(B=B, BTw=BTw, W=_connection_matrix(n, e, yy, w), lap=lap)
        theta_c, cert, iters, init = _chordal_estimate(n, e, yy, w, comps, ops, max_iters, tol)
        theta, rounds = _project_44(theta_c, B, BTw, yy, lap)
        theta = wrap_angle(theta - theta[refs][labels])
        psi = wrap_angle(B @ theta)
        residual = wrap_angle(psi - yy)
        cost = float(np.sum(w * residual**2))
    return SyncResult(
        theta=theta,
        psi=psi,
        cost=cost,
        certified=cert.certified,
        certificate=cert.lam_min,
        lower_bound=cert.lower_bound,
        gap=cost - cert.lower_bound,
        chordal_cost=cert.chordal,
        residual=residual,
        components=labels,
        localizable=labels == labels[0],
        references=refs,
        iterations=int(iters),
        projections=int(rounds),
        init=init,
    )


def _inverse_diagonal(J: sp.csc_array, block: int = 512) -> np.ndarray:
    """``diag(J^{-1})`` of a sparse SPD matrix: with ``P J P^T = L D L^T`` (SuperLU, symmetric
    ordering, no pivoting, so ``U = D L^T``), ``(J^{-1})_ii = sum_k (L^{-1} P e_i)_k^2 / d_k``:
    one sparse triangular solve per column, in blocks of right-hand sides."""
    k = J.shape[0]
    lu = spla.splu(
        J, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )
    if not np.array_equal(lu.perm_r, lu.perm_c):
        raise RuntimeError("symmetric factorization pivoted off the diagonal (J not SPD?)")
    Lf = lu.L.tocsr()
    d = lu.U.diagonal()
    var = np.empty(k)
    for start in range(0, k, block):
        cols = np.arange(start, min(start + block, k))
        rhs = np.zeros((k, cols.size))
        rhs[lu.perm_r[cols], np.arange(cols.size)] = 1.0
        X = spla.spsolve_triangular(Lf, rhs, lower=True, unit_diagonal=True)
        var[cols] = np.einsum("ij,ij,i->j", X, X, 1.0 / d)
    return var


def orientation_crlb(n: int, edges: ArrayLike, sigma: float | ArrayLike) -> np.ndarray:
    """Cramer-Rao lower bound on each node's orientation error relative to node 0.

    ``sqrt(diag(J^{-1}))`` with the Fisher information ``J`` the weighted Laplacian
    ``B^T diag(1 / sigma^2) B`` of node 0's component, node 0 removed (small-noise Gaussian
    model ``y_e = theta_j - theta_i + n_e``, ``n_e ~ N(0, sigma_e^2)``). Equivalently the
    square root of the effective resistance between node 0 and each node with conductances
    ``1 / sigma_e^2``. Exact: dense inverse up to 1,600 nodes, otherwise one sparse triangular
    solve per node with one factorization (about 5 s for 10,000 nodes, mean degree 8, here).

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Edges, each undirected pair once.
    sigma : float or array_like, shape (m,)
        Standard deviation of each relative-rotation measurement ``y_e``; with independent
        azimuth noise of standard deviation ``s`` at both ends, ``sigma = sqrt(2) s``.

    Returns
    -------
    ndarray, shape (n,)
        Standard deviations (rad): 0 at node 0, ``inf`` outside node 0's component (not
        localizable, Theorem 11).

    Raises
    ------
    ValueError
        If the graph is invalid or ``sigma`` is missing, not positive, outside
        ``[1e-150, 1e150]`` (its information ``1 / sigma^2`` would vanish or overflow), or of
        the wrong shape.

    Examples
    --------
    On a 4-ring the opposite node has effective resistance 1 (two paths of 2 in parallel):

    >>> ring = [[0, 1], [1, 2], [2, 3], [3, 0]]
    >>> np.round(orientation_crlb(4, ring, 0.1), 6).tolist()
    [0.0, 0.086603, 0.1, 0.086603]
    """
    n = validate_node_count(n)  # not None: these functions need the node count
    e = validate_edges(n, edges)
    m = len(e)
    if sigma is None:
        raise ValueError("sigma must be given: a positive scalar or one per edge")
    s = validate_weights(sigma, m, name="sigma", scalar=True)
    # The information 1 / sigma^2 must be finite and non-zero: sigma = 1e308 made it 0 and the
    # Cholesky factorization failed (LinAlgError, found by the fuzz tests).
    if np.any((s < 1e-150) | (s > 1e150)):
        raise ValueError(f"sigma must lie in [1e-150, 1e150], got {shown(sigma)}")
    comps = connected_components(n, e)
    out = np.full(n, np.inf)
    out[0] = 0.0
    nodes = np.flatnonzero((comps.labels == comps.labels[0]) & (np.arange(n) != 0))
    if nodes.size == 0:
        return out
    B = incidence_matrix(n, e)
    J = (B.T @ sp.diags_array(1.0 / s**2) @ B).tocsr()[nodes][:, nodes]
    if nodes.size <= 4 * _DENSE_LIMIT:
        var = np.diag(sla.cho_solve(sla.cho_factor(J.toarray()), np.eye(nodes.size)))
    else:
        var = _inverse_diagonal(J.tocsc())
    out[nodes] = np.sqrt(var)
    return out


# --------------------------------------------------------------------------------------------
# frame localization (Problem 7, Proposition 13)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FrameResult:
    """Frames of all nodes in node 0's frame.

    Attributes
    ----------
    positions
        (n, d) positions in node 0's frame with node 0 at the origin (``p_i^1``);
        metres when ranges fixed the scale, otherwise unit RMS spread about the centroid.
    theta
        (n,) orientations relative to node 0 (2-D; None in 3-D).
    rotations
        (n, 3, 3) rotations relative to node 0 (3-D; None in 2-D).
    rigid
        the bearing problem has a unique solution up to translation and scale.
    scale_fixed
        at least one range fixed the scale (Proposition 13).
    frame_localizable
        ``rigid and scale_fixed`` (Proposition 13's conclusion).
    embedding
        the :class:`~teamloc.estimators.bearing.GlobalBearingResult` of the position
        step (centroid at the origin, before the shift to node 0).
    """

    positions: np.ndarray
    theta: np.ndarray | None
    rotations: np.ndarray | None
    rigid: bool
    scale_fixed: bool
    frame_localizable: bool
    embedding: GlobalBearingResult


def _check_ranges(ranges, m: int) -> np.ndarray | None:
    if ranges is None:
        return None
    r = as_float_array(ranges, "ranges")
    if r.shape != (m,):
        raise ValueError(f"ranges must have shape ({m},) to match edges, got {r.shape}")
    if np.any(np.isinf(r)):
        raise ValueError("ranges contains inf (use NaN for unmeasured edges)")
    return r


def _frame_from_directions(
    n: int, e: np.ndarray, directions: np.ndarray, d: int, ranges: np.ndarray | None
) -> tuple[np.ndarray, GlobalBearingResult, bool]:
    emb = global_bearing_embedding(n, e, directions, d=d, ranges=ranges)
    scale_fixed = ranges is not None and bool(np.any(np.isfinite(ranges)))
    return emb.positions - emb.positions[0], emb, scale_fixed


def frame_localization(
    n: int,
    edges: ArrayLike,
    az_ij: ArrayLike,
    az_ji: ArrayLike,
    ranges: ArrayLike | None = None,
    *,
    weights: ArrayLike | None = None,
    theta: ArrayLike | None = None,
) -> FrameResult:
    """Frame localization in 2-D (Problem 7): every node's position and heading in node 0's frame.

    Orientations first (:func:`synchronize`, or the given ``theta`` relative to node 0), then
    every bearing is rotated into node 0's frame, the two ends of each edge are averaged
    (``vers(e^{i(theta_i + az_ij)} - e^{i(theta_j + az_ji)})``), and positions come from the
    linear global-bearing problem
    (:func:`teamloc.estimators.bearing.global_bearing_embedding`): unique up to translation
    and scale when the graph is bearing rigid, the scale fixed by any measured range
    (Proposition 13). The thesis proves Proposition 13 via length/direction constraint
    counting (Lemma 17); here the same statement is checked numerically (null space of the
    bearing constraints).

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Mutual edges, each undirected pair once; the graph must be connected (Theorem 11).
    az_ij, az_ji : array_like, shape (m,)
        Azimuths measured at both ends (see :func:`relative_rotations`).
    ranges : array_like, shape (m,), optional
        Measured edge lengths, NaN where unmeasured.
    weights : array_like, shape (m,), optional
        Inverse variances of the edge angles, for :func:`synchronize`.
    theta : array_like, shape (n,), optional
        Known orientations relative to node 0 (skips :func:`synchronize`).

    Returns
    -------
    FrameResult
        Positions (node 0 at the origin) and orientations in node 0's frame.

    Raises
    ------
    ValueError
        If the inputs are invalid or the sensing graph is not connected.

    Examples
    --------
    Noise-free mutual bearings of four robots and one range:

    >>> theta = np.array([0.0, 1.0, -2.5, 3.0])
    >>> P = np.array([[0.0, 0.0], [2.0, 0.5], [1.0, 2.0], [-1.0, 1.5]])
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]])
    >>> d = P[e[:, 1]] - P[e[:, 0]]
    >>> b = np.arctan2(d[:, 1], d[:, 0])
    >>> rng = np.r_[np.hypot(*d[0]), np.full(4, np.nan)]
    >>> fr = frame_localization(4, e, b - theta[e[:, 0]], b + np.pi - theta[e[:, 1]], rng)
    >>> fr.frame_localizable, np.round(fr.theta, 6).tolist()
    (True, [0.0, 1.0, -2.5, 3.0])
    >>> (np.round(fr.positions, 6) + 0.0).tolist()
    [[0.0, 0.0], [2.0, 0.5], [1.0, 2.0], [-1.0, 1.5]]
    """
    n = validate_node_count(n)  # not None: these functions need the node count
    e = validate_edges(n, edges)
    m = len(e)
    a = _check_vector(az_ij, m, "az_ij")
    b = _check_vector(az_ji, m, "az_ji")
    rng = _check_ranges(ranges, m)
    if connected_components(n, e).count != 1:
        raise ValueError("frame localization needs a connected sensing graph (Theorem 11)")
    if theta is None:
        th = synchronize(n, e, relative_rotations(e, a, b), weights).theta
    else:
        th = _check_vector(theta, n, "theta")
    z = np.exp(1j * (th[e[:, 0]] + a)) - np.exp(1j * (th[e[:, 1]] + b))
    pos, emb, fixed = _frame_from_directions(n, e, np.column_stack([z.real, z.imag]), 2, rng)
    return FrameResult(
        positions=pos,
        theta=th,
        rotations=None,
        rigid=emb.rigid,
        scale_fixed=fixed,
        frame_localizable=emb.rigid and fixed,
        embedding=emb,
    )


def frame_localization_3d(
    n: int,
    edges: ArrayLike,
    u_ij: ArrayLike,
    u_ji: ArrayLike,
    ranges: ArrayLike | None = None,
    *,
    rotations: ArrayLike | None = None,
) -> FrameResult:
    """Frame localization in 3-D: every node's position and rotation in node 0's frame.

    Rotations from :func:`synchronize_3d` (or the given ``rotations`` relative to node 0),
    bearings rotated into node 0's frame and averaged over both ends
    (``vers(R_i u_ij - R_j u_ji)``), positions from the global-bearing problem in 3-D, scale
    from ``ranges``.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Mutual edges, each undirected pair once.
    u_ij, u_ji : array_like, shape (m, 3)
        Unit bearings measured at both ends, each in its own body frame.
    ranges : array_like, shape (m,), optional
        Measured edge lengths, NaN where unmeasured.
    rotations : array_like, shape (n, 3, 3), optional
        Known rotations relative to node 0 (skips :func:`synchronize_3d`).

    Returns
    -------
    FrameResult
        Positions (node 0 at the origin) and rotations in node 0's frame.

    Raises
    ------
    ValueError
        If the inputs are invalid or some node's rotation is not localizable.

    Examples
    --------
    A noise-free tetrahedron of rotated robots (see :func:`synchronize_3d`):

    >>> from teamloc.geometry import quat_to_matrix
    >>> q = np.array([[1.0, 0, 0, 0], [0.9, 0.1, -0.3, 0.2], [0.5, 0.5, 0.5, -0.5],
    ...               [0.2, -0.7, 0.1, 0.6]])
    >>> R = quat_to_matrix(q / np.linalg.norm(q, axis=1)[:, None])
    >>> P = np.array([[0.0, 0, 0], [2.0, 0.5, 0.3], [1.0, 2.0, -0.4], [0.5, 0.8, 1.5]])
    >>> e = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    >>> v = P[e[:, 1]] - P[e[:, 0]]
    >>> v /= np.linalg.norm(v, axis=1)[:, None]
    >>> u_ij = np.einsum("kba,kb->ka", R[e[:, 0]], v)
    >>> u_ji = np.einsum("kba,kb->ka", R[e[:, 1]], -v)
    >>> rng = np.r_[np.linalg.norm(P[1]), np.full(5, np.nan)]
    >>> fr = frame_localization_3d(4, e, u_ij, u_ji, rng)
    >>> fr.frame_localizable, bool(np.abs(fr.positions - P @ R[0]).max() < 1e-9)
    (True, True)
    """
    n = validate_node_count(n)  # not None: these functions need the node count
    e = validate_edges(n, edges)
    m = len(e)
    ui = _check_units(u_ij, m, "u_ij")
    uj = _check_units(u_ji, m, "u_ji")
    rng = _check_ranges(ranges, m)
    if rotations is None:
        res = synchronize_3d(n, e, ui, uj)
        if not res.localizable.all():
            bad = np.flatnonzero(~res.localizable)
            raise ValueError(f"rotations of nodes {bad[:10].tolist()} are not localizable")
        R = res.rotations
    else:
        R = as_float_array(rotations, "rotations")
        if R.shape != (n, 3, 3) or not np.all(np.isfinite(R)):
            raise ValueError(f"rotations must be a finite ({n}, 3, 3) array")
    dirs = np.einsum("kab,kb->ka", R[e[:, 0]], ui) - np.einsum("kab,kb->ka", R[e[:, 1]], uj)
    pos, emb, fixed = _frame_from_directions(n, e, dirs, 3, rng)
    return FrameResult(
        positions=pos,
        theta=None,
        rotations=R,
        rigid=emb.rigid,
        scale_fixed=fixed,
        frame_localizable=emb.rigid and fixed,
        embedding=emb,
    )


# --------------------------------------------------------------------------------------------
# 3-D (chapter 5)
# --------------------------------------------------------------------------------------------


def _hat(v: np.ndarray) -> np.ndarray:
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2
    )


def _rodrigues(axis: np.ndarray, angle) -> np.ndarray:
    """``exp(angle * hat(axis))`` for unit axes (eq. 2.4), batched."""
    K = _hat(axis)
    a = np.asarray(angle, dtype=float)[..., None, None]
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def _so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors of rotation matrices (batched; stable near 0 and near pi)."""
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    ang = np.arccos(c)
    vee = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        -1,
    )
    s = np.sin(ang)
    small = s < 1e-6
    coef = np.where(small, 0.5 + ang**2 / 12.0, ang / (2.0 * np.where(small, 1.0, s)))
    out = coef[..., None] * vee
    near_pi = small & (c < 0)
    if np.any(near_pi):
        Rp = R[near_pi]
        Bm = (Rp + np.eye(3)) / 2.0
        col = np.argmax(np.diagonal(Bm, axis1=-2, axis2=-1), axis=-1)
        ax = Bm[np.arange(len(Rp)), :, col]
        ax /= np.linalg.norm(ax, axis=-1, keepdims=True)
        sgn = np.where(np.einsum("ka,ka->k", ax, vee[near_pi]) < 0, -1.0, 1.0)
        out[near_pi] = (sgn * ang[near_pi])[:, None] * ax
    return out


def _project_so3(X: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(X)
    d = np.sign(np.linalg.det(U @ Vt))
    U[..., :, 2] *= d[..., None]
    return U @ Vt


def _signed_angle(axis: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle of the rotation about ``axis`` taking the part of ``a`` orthogonal to it onto that
    of ``b``."""
    pa = a - np.einsum("...k,...k->...", a, axis)[..., None] * axis
    pb = b - np.einsum("...k,...k->...", b, axis)[..., None] * axis
    return np.arctan2(np.einsum("...k,...k->...", axis, np.cross(pa, pb)), (pa * pb).sum(-1))


@dataclass(frozen=True)
class FeasibleRotations:
    """Lemma 10: every relative rotation compatible with one mutual 3-D bearing pair is
    ``R_j^i = exp(beta hat(u_ij)) H_ij``, ``beta in [-pi, pi)``.

    Attributes
    ----------
    H
        (m, 3, 3) the particular solution ``exp(alpha hat(e))``, ``H u_ji = -u_ij``.
    axis
        (m, 3) ``u_ij``, the axis of the free rotation.
    alpha
        (m,) angle of ``H`` in ``[0, pi]``.
    """

    H: np.ndarray
    axis: np.ndarray
    alpha: np.ndarray


def feasible_rotations(u_ij: ArrayLike, u_ji: ArrayLike) -> FeasibleRotations:
    """Lemma 10 for each edge: the one-parameter family of relative rotations of a bearing pair.

    ``e = vers(u_ij x u_ji)`` (any unit vector orthogonal to ``u_ij`` when they are parallel),
    ``alpha = atan2(|u_ij x u_ji|, -u_ij . u_ji)``, ``H = exp(alpha hat(e))``. The reversed
    edge has ``H_ji = H_ij^T`` and the same ``beta``.

    Parameters
    ----------
    u_ij : array_like, shape (m, 3)
        Bearing of ``j`` in ``i``'s frame (rows are normalised).
    u_ji : array_like, shape (m, 3)
        Bearing of ``i`` in ``j``'s frame.

    Returns
    -------
    FeasibleRotations
        ``H``, the axis ``u_ij`` and ``alpha``: ``R_j^i = exp(beta hat(u_ij)) H_ij``.

    Raises
    ------
    ValueError
        If the arrays are not finite (m, 3) arrays without zero rows.

    Examples
    --------
    ``H`` maps ``u_ji`` onto ``-u_ij``:

    >>> fr = feasible_rotations([[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    >>> (np.round(fr.H[0] @ [0.0, 1.0, 0.0], 6) + 0.0).tolist(), f"{fr.alpha[0]:.6f}"
    ([-1.0, 0.0, 0.0], '1.570796')
    """
    a = as_float_array(u_ij, "u_ij")
    m = a.shape[0] if a.ndim == 2 else -1
    ui = _check_units(a, m, "u_ij")
    uj = _check_units(u_ji, m, "u_ji")
    cross = np.cross(ui, uj)
    s = np.linalg.norm(cross, axis=1)
    alpha = np.arctan2(s, -np.einsum("ka,ka->k", ui, uj))
    # Any unit vector orthogonal to u_ij when the cross product vanishes.
    helper = np.eye(3)[np.argmin(np.abs(ui), axis=1)]
    perp = np.cross(ui, helper)
    perp /= np.linalg.norm(perp, axis=1, keepdims=True)
    ok = s > 1e-12
    axis_e = np.where(ok[:, None], cross / np.where(ok, s, 1.0)[:, None], perp)
    return FeasibleRotations(H=_rodrigues(axis_e, alpha), axis=ui, alpha=alpha)


@dataclass(frozen=True)
class TriangleSolutions:
    """Every triangle's rotation-closure equations solved (Proposition 22, Lemma 23).

    Attributes
    ----------
    triangles
        (t, 3) nodes ``a < b < c``; the cycle is traversed ``a -> b -> c -> a``.
    sides
        (t, 3) rows of ``edges`` for the sides ``(a, b), (b, c), (a, c)``.
    roots
        (t, 2, 3) Proposition 22's two solutions: the free angles (Lemma 10) of the three
        sides; the ``beta`` of an edge does not depend on the direction it is traversed.
    discriminant
        (t,) ``(a^2 + b^2 - c^2) / (a^2 + b^2)`` of eq. 5.3; negative: no real
        solution. It is exactly 0 for noise-free data of a real triangle (see below).
    beta
        (t, 3) the estimate: the double root, i.e. the midpoint of the two roots.
    closure
        (t,) ``|R_b^a R_c^b R_a^c - I|_F`` at ``beta``.
    """

    triangles: np.ndarray
    sides: np.ndarray
    roots: np.ndarray
    discriminant: np.ndarray
    beta: np.ndarray
    closure: np.ndarray


def _side_data(e, ui, uj, H, k, p_nodes):
    """For the triangle sides stored in rows ``k`` and traversed from ``p_nodes``: the bearing
    measured at the start and ``G`` with ``R_q^p = exp(beta hat(u)) G`` (``H`` or ``H^T``)."""
    fwd = e[k, 0] == p_nodes
    u = np.where(fwd[:, None], ui[k], uj[k])
    G = np.where(fwd[:, None, None], H[k], np.swapaxes(H[k], 1, 2))
    return u, G


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("...a,...a->...", x, y)


def _mv(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ab,...b->...a", M, v)


def triangle_solutions(
    n: int, edges: ArrayLike, u_ij: ArrayLike, u_ji: ArrayLike
) -> TriangleSolutions:
    """Solve every triangle's rotation closure ``R_b^a R_c^b R_a^c = I`` (Proposition 22).

    With ``R_q^p = exp(beta hat(u_pq)) G_pq`` (Lemma 10), moving the ``G``'s to the right with
    (2.6) gives Proposition 22's form ``exp(b1 hat r1) exp(b2 hat r2) exp(b3 hat r3) = R``
    with ``r1 = u_ab``, ``r2 = G_ab u_bc``, ``r3 = G_ab G_bc u_ca``, ``R = (G_ab G_bc
    G_ca)^T``. Then ``r1^T exp(b2 hat r2) r3 = r1^T R r3`` reads ``a cos b2 + b sin b2 = c``
    with ``a = r1.r3 - (r1.r2)(r2.r3)``, ``b = r1.(r2 x r3)``, ``c = r1^T R r3 - r1.r3 + a``
    (eq. 5.2-5.3). The extracted text of the Wittenburg-Lilov formulas for ``b1, b3`` is
    garbled, so they are derived directly: ``b1`` rotates ``exp(b2 hat r2) r3`` onto ``R r3``
    about ``r1``, ``b3`` rotates ``R^T r1`` onto ``exp(-b2 hat r2) r1`` about ``r3``.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Mutual edges, each undirected pair once.
    u_ij, u_ji : array_like, shape (m, 3)
        Unit bearings measured at both ends, each in its own body frame.

    Returns
    -------
    TriangleSolutions
        Per triangle: both roots, the discriminant, the estimate ``beta`` and its closure
        error.

    Raises
    ------
    ValueError
        If the graph or the bearings are invalid.

    Notes
    -----
    Where the thesis is wrong (Lemma 23). For data from a real triangle the two solutions
    coincide: the closure is singular there, because an infinitesimal change of the three
    free angles rotates the frames about the three sides, which all lie in the triangle's
    plane, so the Jacobian has rank 2 and the true solution is a double root (discriminant 0).
    Lemma 23's "two feasible configurations" rests on the data being generic, which they are
    not. So a noise-free triangle determines its relative rotations uniquely. Under noise the
    discriminant takes either sign and the two roots (when real) split by O(sqrt(noise)) about
    the true one; their midpoint ``atan2(b, a)`` (``+ pi`` when ``c < 0``) moves only by
    O(noise), which is why ``beta`` is the midpoint.

    Examples
    --------
    A noise-free tetrahedron: four triangles, each a double root that closes exactly.

    >>> from teamloc.geometry import quat_to_matrix
    >>> q = np.array([[1.0, 0, 0, 0], [0.9, 0.1, -0.3, 0.2], [0.5, 0.5, 0.5, -0.5],
    ...               [0.2, -0.7, 0.1, 0.6]])
    >>> R = quat_to_matrix(q / np.linalg.norm(q, axis=1)[:, None])
    >>> P = np.array([[0.0, 0, 0], [2.0, 0.5, 0.3], [1.0, 2.0, -0.4], [0.5, 0.8, 1.5]])
    >>> e = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    >>> v = P[e[:, 1]] - P[e[:, 0]]
    >>> v /= np.linalg.norm(v, axis=1)[:, None]
    >>> u_ij = np.einsum("kba,kb->ka", R[e[:, 0]], v)
    >>> u_ji = np.einsum("kba,kb->ka", R[e[:, 1]], -v)
    >>> sol = triangle_solutions(4, e, u_ij, u_ji)
    >>> sol.triangles.tolist()
    [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]
    >>> bool(np.abs(sol.discriminant).max() < 1e-9), bool(sol.closure.max() < 1e-9)
    (True, True)
    """
    n = validate_node_count(n)  # not None: these functions need the node count
    e = validate_edges(n, edges)
    m = len(e)
    ui = _check_units(u_ij, m, "u_ij")
    uj = _check_units(u_ji, m, "u_ji")
    H = feasible_rotations(ui, uj).H
    tri, sides = triangles(n, e)
    u1, G1 = _side_data(e, ui, uj, H, sides[:, 0], tri[:, 0])  # a -> b
    u2, G2 = _side_data(e, ui, uj, H, sides[:, 1], tri[:, 1])  # b -> c
    u3, G3 = _side_data(e, ui, uj, H, sides[:, 2], tri[:, 2])  # c -> a
    r1 = u1
    r2 = _mv(G1, u2)
    r3 = _mv(G1 @ G2, u3)
    R = np.swapaxes(G1 @ G2 @ G3, 1, 2)
    Rr3 = _mv(R, r3)
    RTr1 = _mv(np.swapaxes(R, 1, 2), r1)
    a = _dot(r1, r3) - _dot(r1, r2) * _dot(r2, r3)
    b = _dot(r1, np.cross(r2, r3))
    c = _dot(r1, Rr3) - _dot(r1, r3) + a
    rho2 = np.maximum(a**2 + b**2, np.finfo(float).tiny)
    disc = (rho2 - c**2) / rho2
    phi = np.arctan2(b, a)
    spread = np.arccos(np.clip(c / np.sqrt(rho2), -1.0, 1.0))
    mid = np.where(c >= 0, phi, phi + np.pi)

    def solve(b2: np.ndarray) -> np.ndarray:
        """(b1, b2, b3) given b2, broadcasting over trailing solution axes."""
        shape = b2.shape + (3,)
        ax2 = np.broadcast_to(r2.reshape(r2.shape[:1] + (1,) * (b2.ndim - 1) + (3,)), shape)

        def bc(v):
            return np.broadcast_to(v.reshape(v.shape[:1] + (1,) * (b2.ndim - 1) + (3,)), shape)

        v = _mv(_rodrigues(ax2, b2), bc(r3))
        b1 = _signed_angle(bc(r1), v, bc(Rr3))
        q = _mv(_rodrigues(ax2, -b2), bc(r1))
        b3 = _signed_angle(bc(r3), bc(RTr1), q)
        return wrap_angle(np.stack([b1, wrap_angle(b2), b3], axis=-1))

    roots = solve(phi[:, None] + np.array([1.0, -1.0]) * spread[:, None])
    beta = solve(mid)
    closure = np.linalg.norm(
        (_rodrigues(u1, beta[:, 0]) @ G1)
        @ (_rodrigues(u2, beta[:, 1]) @ G2)
        @ (_rodrigues(u3, beta[:, 2]) @ G3)
        - np.eye(3),
        axis=(-2, -1),
    )
    return TriangleSolutions(
        triangles=tri, sides=sides, roots=roots, discriminant=disc, beta=beta, closure=closure
    )


@dataclass(frozen=True)
class Localizability3D:
    """Orientation localizability in 3-D from the sensing graph (generic positions).

    Attributes
    ----------
    localizable
        every node's rotation is determined relative to node 0.
    localizable_nodes
        (n,) bool, nodes whose rotation is determined relative to node 0.
    resolved_edges
        (m,) bool, edges whose free angle ``beta`` is determined: the sides of
        triangles.
    triangles
        (t, 3) all triangles.
    thesis_localizable
        the thesis's verdict (Lemmas 25, 28 with Definition 27, read
        literally): at least 4 nodes, connected, and a cycle space spanned by triangles that
        each share an edge with another triangle.
    reason
        why ``localizable`` is False ("" when it is True).
    """

    localizable: bool
    localizable_nodes: np.ndarray
    resolved_edges: np.ndarray
    triangles: np.ndarray
    thesis_localizable: bool
    reason: str


def _reached_from_0(n: int, sub: np.ndarray) -> np.ndarray:
    if len(sub) == 0:
        return np.arange(n) == 0
    _, lab = csgraph.connected_components(adjacency_matrix(n, sub), directed=False)
    return lab == lab[0]


def localizability_3d(n: int, edges: ArrayLike) -> Localizability3D:
    """Orientation localizability of a 3-D network with mutual bearings (chapter 5).

    In the thesis's information model each edge confines ``R_j^i`` to a one-parameter family
    about ``u_ij`` (Lemma 10), and rotations compose to the identity around cycles (2.3).
    A triangle's closure determines the free angles of its three sides uniquely (a double root,
    see :func:`triangle_solutions`), so every side of a triangle is resolved and a node is
    localizable when sides of triangles join it to node 0. This is sufficient (longer cycles
    are not used: a lone k-cycle, k >= 4, leaves a (k - 3)-parameter family).

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Edges, each undirected pair once.

    Returns
    -------
    Localizability3D
        The verdict per node and overall, the resolved edges, and the thesis's own verdict.

    Raises
    ------
    ValueError
        If the graph is invalid.

    Notes
    -----
    This differs from the thesis in two places (``thesis_localizable`` gives the thesis's own
    verdict for comparison):

    * Lemma 23 says a 3-node complete network is not localizable (two solutions); for
      noise-free data the two solutions coincide, so it is (ill-conditioned, though: the
      exact roots of noisy data move by O(sqrt(noise)); the estimator uses their midpoint).
      Lemma 25's "at least 4 nodes" falls with it.
    * Lemma 28 (3-D triangulations) ignores bridges and pendant edges: an edge on no cycle
      keeps its free angle, and so does everything beyond it.

    Examples
    --------
    >>> K4 = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    >>> loc = localizability_3d(4, K4)
    >>> loc.localizable, loc.thesis_localizable
    (True, True)
    >>> localizability_3d(3, [[0, 1], [1, 2]]).localizable_nodes.tolist()
    [True, False, False]
    """
    n = validate_node_count(n)  # not None: these functions need the node count
    e = validate_edges(n, edges)
    m = len(e)
    tri, sides = triangles(n, e)
    resolved = np.zeros(m, dtype=bool)
    resolved[sides.ravel()] = True
    nodes = _reached_from_0(n, e[resolved])
    thesis_ok = n >= 4 and connected_components(n, e).count == 1
    if thesis_ok:
        per_edge = np.bincount(sides.ravel(), minlength=m)
        paired = np.flatnonzero(np.any(per_edge[sides] >= 2, axis=1))
        # Cycle vectors of the paired triangles traversed a -> b -> c -> a.
        C = np.zeros((paired.size, m))
        start = tri[paired][:, [0, 1, 0]]
        sign = np.where(e[sides[paired], 0] == start, 1.0, -1.0) * np.array([1.0, 1.0, -1.0])
        np.put_along_axis(C, sides[paired], sign, axis=1)
        rank = np.linalg.matrix_rank(C) if paired.size else 0
        thesis_ok = rank == m - n + 1
    ok = bool(nodes.all())
    reason = ""
    if not ok:
        bad = np.flatnonzero(~nodes)
        reason = (
            f"nodes {bad[:10].tolist()} are not joined to node 0 through sides of triangles: "
            "free angles beta stay undetermined (bridges, pendant edges, or cycles of 4 or "
            "more edges only)"
        )
    return Localizability3D(
        localizable=ok,
        localizable_nodes=nodes,
        resolved_edges=resolved,
        triangles=tri,
        thesis_localizable=bool(thesis_ok),
        reason=reason,
    )


@dataclass(frozen=True)
class Rotations3DResult:
    """Result of :func:`synchronize_3d`.

    Attributes
    ----------
    rotations
        (n, 3, 3) ``R_i^1 = R_1^T R_i`` (node i's frame into node 0's), identity at
        node 0, NaN for nodes that are not localizable.
    localizable
        (n,) bool, see :class:`Localizability3D`.
    resolved_edges
        (m,) bool, edges on a triangle (their ``beta`` is determined).
    beta
        (m,) the free angles (NaN where unresolved).
    relative
        (m, 3, 3) the resulting ``R_j^i`` (NaN where unresolved).
    cost
        ``sum |log(R_e^T R_i^T R_j)|^2`` over the edges used, at the estimate (rad^2).
    iterations
        Gauss-Newton iterations.
    converged
        the last step was below ``tol``.
    reason
        from the localizability test ("" when all nodes are localizable).
    """

    rotations: np.ndarray
    localizable: np.ndarray
    resolved_edges: np.ndarray
    beta: np.ndarray
    relative: np.ndarray
    cost: float
    iterations: int
    converged: bool
    reason: str


def synchronize_3d(
    n: int,
    edges: ArrayLike,
    u_ij: ArrayLike,
    u_ji: ArrayLike,
    *,
    max_iters: int = 50,
    tol: float = 1e-12,
) -> Rotations3DResult:
    """Rotations of a 3-D network from mutual bearings (chapter 5, made an estimator).

    1. Lemma 10 per edge, then every triangle's closure (:func:`triangle_solutions`, the
       double root); each triangle side's ``beta`` is the circular mean over its triangles,
       giving the relative rotations ``R_j^i = exp(beta hat(u_ij)) H_ij``.
    2. Rotation averaging on SO(3) over the resolved edges joined to node 0: chordal
       initialisation by anchored linear least squares (``R_0 = I``, unconstrained 3x3 blocks,
       one sparse solve with three right-hand sides, then projection onto SO(3) by SVD), then
       Gauss-Newton on ``sum |log(R_e^T R_i^T R_j)|^2`` with right perturbations. Its
       linearisation ``omega_j - R_e^T omega_i`` has a constant normal matrix (factored once),
       and its fixed points are exactly the critical points of that geodesic cost.

    Noise-free data on a localizable graph are recovered exactly. Nodes that are not
    localizable (:func:`localizability_3d`) get NaN rotations.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : array_like, shape (m, 2)
        Mutual edges, each undirected pair once.
    u_ij, u_ji : array_like, shape (m, 3)
        Unit bearings measured at both ends, each in its own body frame.
    max_iters : int, optional
        Most Gauss-Newton iterations, an integer ``>= 0``.
    tol : float, optional
        Convergence threshold on the largest rotation-vector step (rad), a finite number
        ``>= 0``.

    Returns
    -------
    Rotations3DResult
        Rotations relative to node 0, the resolved free angles and the geodesic cost.

    Raises
    ------
    ValueError
        If the graph or the bearings are invalid, ``max_iters`` is not an integer ``>= 0`` or
        ``tol`` is not a finite number ``>= 0`` (one line naming it).

    Examples
    --------
    >>> from teamloc.geometry import quat_to_matrix
    >>> q = np.array([[1.0, 0, 0, 0], [0.9, 0.1, -0.3, 0.2], [0.5, 0.5, 0.5, -0.5],
    ...               [0.2, -0.7, 0.1, 0.6]])
    >>> R = quat_to_matrix(q / np.linalg.norm(q, axis=1)[:, None])
    >>> P = np.array([[0.0, 0, 0], [2.0, 0.5, 0.3], [1.0, 2.0, -0.4], [0.5, 0.8, 1.5]])
    >>> e = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    >>> v = P[e[:, 1]] - P[e[:, 0]]
    >>> v /= np.linalg.norm(v, axis=1)[:, None]
    >>> u_ij = np.einsum("kba,kb->ka", R[e[:, 0]], v)
    >>> u_ji = np.einsum("kba,kb->ka", R[e[:, 1]], -v)
    >>> res = synchronize_3d(4, e, u_ij, u_ji)
    >>> truth = np.einsum("ba,nbc->nac", R[0], R)  # R_0^T R_i
    >>> res.converged, bool(np.abs(res.rotations - truth).max() < 1e-9)
    (True, True)
    """
    n = validate_node_count(n)  # not None: these functions need the node count
    e = validate_edges(n, edges)
    m = len(e)
    ui = _check_units(u_ij, m, "u_ij")
    uj = _check_units(u_ji, m, "u_ji")
    max_iters = validate_count(max_iters, "max_iters", maximum=MAX_ITERATIONS)
    tol = validate_number(tol, "tol", at_least=0.0)
    loc = localizability_3d(n, e)
    beta, rel = _resolved_relative_rotations(n, e, ui, uj, loc.resolved_edges)
    nodes = loc.localizable_nodes
    rotations = np.full((n, 3, 3), np.nan)
    rotations[0] = np.eye(3)
    use = np.flatnonzero(loc.resolved_edges & nodes[e[:, 0]] & nodes[e[:, 1]])
    cost, it, converged = 0.0, 0, True
    if use.size:
        idx = np.flatnonzero(nodes)  # idx[0] == 0
        local = np.full(n, -1)
        local[idx] = np.arange(idx.size)
        R, cost, it, converged = _average_rotations(
            idx.size, local[e[use, 0]], local[e[use, 1]], rel[use], max_iters, tol
        )
        rotations[idx] = R
    return Rotations3DResult(
        rotations=rotations,
        localizable=nodes,
        resolved_edges=loc.resolved_edges,
        beta=beta,
        relative=rel,
        cost=cost,
        iterations=it,
        converged=converged,
        reason=loc.reason,
    )


def _resolved_relative_rotations(
    n: int, e: np.ndarray, ui: np.ndarray, uj: np.ndarray, resolved: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Free angles ``beta`` (m,) of the triangle sides, the circular mean over their
    triangles, and the relative rotations ``R_j^i`` (m, 3, 3); NaN on unresolved edges."""
    sol = triangle_solutions(n, e, ui, uj)
    acc = np.zeros(len(e), dtype=complex)
    np.add.at(acc, sol.sides.ravel(), np.exp(1j * sol.beta).ravel())
    beta = np.where(resolved, np.angle(acc), np.nan)
    fr = feasible_rotations(ui, uj)
    rel = _rodrigues(fr.axis, np.nan_to_num(beta)) @ fr.H
    rel[~resolved] = np.nan
    return beta, rel


def _average_rotations(
    k: int, ei: np.ndarray, ej: np.ndarray, Re: np.ndarray, max_iters: int, tol: float
) -> tuple[np.ndarray, float, int, bool]:
    """Rotation averaging on SO(3) of ``k`` nodes (node 0 fixed at the identity) from the
    relative rotations ``Re`` of edges ``(ei, ej)``: chordal initialisation, then Gauss-Newton
    on the geodesic cost. Returns the rotations, the cost, the iterations and convergence."""
    ReT = np.swapaxes(Re, 1, 2)
    # Rows R_e^T Y_i - Y_j for Y_i = R_i^T; the Gauss-Newton Jacobian is the same matrix.
    A = _block_incidence(k, ei, ej, ReT)
    N = (A.T @ A).tocsc()
    lu = spla.splu(N[3:, 3:].tocsc(), permc_spec="MMD_AT_PLUS_A")
    Y = np.vstack([np.eye(3), lu.solve(-N[3:, :3].toarray())])
    R = _project_so3(np.swapaxes(Y.reshape(k, 3, 3), 1, 2))
    R[0] = np.eye(3)
    converged = False
    it = 0
    while it < max_iters and not converged:
        phi = _so3_log(ReT @ np.swapaxes(R[ei], 1, 2) @ R[ej])
        omega = np.zeros((k, 3))
        omega[1:] = lu.solve(np.asarray(A.T @ phi.ravel())[3:]).reshape(-1, 3)
        R = R @ _rodrigues_vec(omega)
        converged = bool(np.max(np.abs(omega)) < tol)
        it += 1
    phi = _so3_log(ReT @ np.swapaxes(R[ei], 1, 2) @ R[ej])
    return R, float(np.sum(phi**2)), it, converged


def _rodrigues_vec(omega: np.ndarray) -> np.ndarray:
    ang = np.linalg.norm(omega, axis=-1)
    axis = omega / np.where(ang > 0, ang, 1.0)[..., None]
    return _rodrigues(axis, ang)


def _block_incidence(k: int, ei: np.ndarray, ej: np.ndarray, M: np.ndarray) -> sp.csr_array:
    """Sparse (3 p, 3 k) matrix with block ``M[e]`` at (e, ei[e]) and ``-I`` at (e, ej[e])."""
    p = len(ei)
    r = np.arange(3)
    rows_m = (3 * np.arange(p))[:, None, None] + r[None, :, None] + 0 * r[None, None, :]
    cols_m = (3 * ei)[:, None, None] + 0 * r[None, :, None] + r[None, None, :]
    rows_i = (3 * np.arange(p))[:, None] + r[None, :]
    cols_i = (3 * ej)[:, None] + r[None, :]
    data = np.r_[M.ravel(), -np.ones(3 * p)]
    rows = np.r_[rows_m.ravel(), rows_i.ravel()]
    cols = np.r_[cols_m.ravel(), cols_i.ravel()]
    return sp.csr_array((data, (rows, cols)), shape=(3 * p, 3 * k))
