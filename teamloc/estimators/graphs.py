"""Sensing-graph utilities shared by the estimators: edge lists, incidence, components, spanning
forests, cycle bases and the cycle matrix; and the package's input checks (edges, weights,
node counts and scalar settings: :func:`validate_number`, :func:`validate_count`).

A graph is ``n`` nodes ``0..n-1`` and an ``(m, 2)`` integer array of undirected edges. The row
order of ``edges`` and the orientation of each row (``edges[k] = (i, j)`` read as ``i -> j``)
are the caller's; every matrix here is expressed in that order and orientation:

* incidence ``B`` (m, n): ``(B theta)[k] = theta[j] - theta[i]``;
* cycle vectors (Piovan, Definition 2): entry ``+1`` where the cycle traverses edge ``k`` from
  ``i`` to ``j``, ``-1`` where it traverses it from ``j`` to ``i``, ``0`` elsewhere; a cycle
  matrix ``C`` (r, m) stacks cycle vectors as rows (Definition 4), so ``C B = 0``.

Sec. 4.2 of the thesis fixes one orientation, from the lower to the higher index
(:func:`orient_edges`); estimators may use either, since flipping an edge flips the sign of its
measurement and of its column in ``C`` together.

Everything is vectorised with numpy and ``scipy.sparse``; the only Python loops run over tree
depth, pointer-doubling rounds, cycle lengths, or (in the greedy independence test of
:func:`minimum_cycle_basis`) over candidate cycles, with bit operations on Python integers.
Graphs of at most 64 nodes (a robot team, at every env step) take compiled loops for components,
breadth-first search and spanning forests instead: the same results, without the per-call cost
of building ``scipy.sparse`` matrices and of csgraph's input checks (about 50 us a call on 10
nodes). Valid int64 edge lists pass :func:`validate_edges` in one compiled check as well.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
from numba import njit
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

__all__ = [
    "Components",
    "CycleBasis",
    "OrientedEdges",
    "SpanningForest",
    "MAX_ITERATIONS",
    "MAX_NODES",
    "MAX_WEIGHT",
    "adjacency_matrix",
    "as_float_array",
    "connected_components",
    "cycle_basis",
    "disk_graph",
    "edge_ids",
    "fundamental_cycle_basis",
    "incidence_matrix",
    "minimum_cycle_basis",
    "orient_edges",
    "path_sums",
    "shown",
    "spanning_forest",
    "triangles",
    "validate_count",
    "validate_edges",
    "validate_node_count",
    "validate_number",
    "validate_weights",
]


# --------------------------------------------------------------------------------------------
# scalar settings: tolerances, sigmas, thresholds, iteration and seed counts
# --------------------------------------------------------------------------------------------

# Largest node count: a million robots or agents is far beyond any team, and arrays per node
# stay small; 2**40 nodes failed with MemoryError deep inside (found by the fuzz tests).
MAX_NODES = 10**6
# Largest iteration cap of an iterative solver (its defaults are 50-10000): 2**63 iterations
# with a tolerance of 0 never returned.
MAX_ITERATIONS = 10**6


def as_float_array(value: ArrayLike, name: str) -> np.ndarray:
    """``value`` as a float64 array, or a one-line ``ValueError`` naming the argument.

    What ``np.asarray(value, dtype=float)`` does, except that what it cannot convert (dicts,
    ragged rows, words, integers beyond the float range) is a ``ValueError`` instead of a
    ``TypeError`` or ``OverflowError``, and complex values are refused instead of losing their
    imaginary part (numpy only warns).

    Parameters
    ----------
    value : array_like
        Real numbers (numbers, arrays, nested lists).
    name : str
        Argument name used in the error message.

    Returns
    -------
    numpy.ndarray
        float64, any shape.

    Raises
    ------
    ValueError
        ``"<name> must be real numbers, got <value>"``.

    Examples
    --------
    >>> as_float_array([[1, 2], [3, 4.5]], "positions").tolist()
    [[1.0, 2.0], [3.0, 4.5]]
    >>> as_float_array([1j], "directions")
    Traceback (most recent call last):
    ...
    ValueError: directions must be real numbers, got [1j]
    """
    try:
        if np.iscomplexobj(value):
            raise TypeError("complex")
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be real numbers, got {_shown(value)}") from None


def shown(value: object) -> str:
    """``value`` for a one-line error message: numpy scalars as plain numbers, arrays by
    shape, anything else as its ``repr`` on one line, cut to 40 characters.

    Parameters
    ----------
    value : object
        Whatever an argument was given as.

    Returns
    -------
    str
        At most 40 characters, no line break.

    Examples
    --------
    >>> shown(np.float64(0.5)), shown(np.zeros((2, 3))), len(shown("x" * 50))
    ('0.5', 'an array of shape (2, 3)', 40)
    """
    if isinstance(value, np.ndarray) and value.ndim > 0:
        return f"an array of shape {value.shape}"
    if isinstance(value, np.ndarray | np.generic):
        value = value.item()
    text = repr(value).replace("\n", " ")
    return text if len(text) <= 40 else text[:37] + "..."


_shown = shown


def validate_number(
    value: float,
    name: str,
    *,
    above: float | None = None,
    at_least: float | None = None,
    at_most: float | None = None,
) -> float:
    """Check a real scalar setting (a tolerance, standard deviation, threshold, angle).

    The one scalar check of the package: every estimator passes its numeric settings through
    it (or :func:`validate_count`), so a NaN, an infinity or a value outside the meaningful
    range fails at once with one line that names the argument.

    Parameters
    ----------
    value : float
        A Python or numpy real number, or a 0-d array (``bool`` is rejected).
    name : str
        Argument name used in the error message.
    above : float, optional
        Exclusive lower bound (``value > above``).
    at_least : float, optional
        Inclusive lower bound (``value >= at_least``).
    at_most : float, optional
        Inclusive upper bound (``value <= at_most``).

    Returns
    -------
    float
        ``value`` as a Python ``float``.

    Raises
    ------
    ValueError
        ``"<name>: must be a finite number <range>, got <value>"`` if ``value`` is not a real
        number, is NaN or infinite, or lies outside the range.

    Examples
    --------
    >>> validate_number(np.float64(1e-6), "root_tol", above=0.0)
    1e-06
    >>> validate_number(-1, "root_tol", above=0)
    Traceback (most recent call last):
    ...
    ValueError: root_tol: must be a finite number > 0, got -1
    >>> validate_number(float("nan"), "tol", at_least=0)
    Traceback (most recent call last):
    ...
    ValueError: tol: must be a finite number >= 0, got nan
    >>> validate_number(2.0, "p", at_least=0, at_most=1)
    Traceback (most recent call last):
    ...
    ValueError: p: must be a finite number in [0, 1], got 2.0
    """
    x = value.item() if isinstance(value, np.ndarray) and value.ndim == 0 else value
    ok = isinstance(x, numbers.Real) and not isinstance(x, bool | np.bool_)
    v = float(x) if ok else math.nan
    ok = ok and math.isfinite(v)
    ok = ok and (above is None or v > above) and (at_least is None or v >= at_least)
    ok = ok and (at_most is None or v <= at_most)
    if ok:
        return v
    low = above if above is not None else at_least
    if low is not None and at_most is not None:
        span = f" in {'(' if above is not None else '['}{low:g}, {at_most:g}]"
    elif low is not None:
        span = f" {'>' if above is not None else '>='} {low:g}"
    elif at_most is not None:
        span = f" <= {at_most:g}"
    else:
        span = ""
    raise ValueError(f"{name}: must be a finite number{span}, got {_shown(value)}")


def validate_count(value: int, name: str, *, minimum: int = 0, maximum: int | None = None) -> int:
    """Check an integer setting (an iteration, seed or branch count, an index).

    Parameters
    ----------
    value : int
        A Python or numpy integer (``bool`` and floats, even whole ones, are rejected).
    name : str
        Argument name used in the error message.
    minimum : int, optional
        Smallest allowed value (default 0).
    maximum : int, optional
        Largest allowed value (default: none).

    Returns
    -------
    int
        ``value`` as a Python ``int``.

    Raises
    ------
    ValueError
        ``"<name>: must be an integer >= <minimum>, got <value>"`` (or ``in [min, max]``).

    Examples
    --------
    >>> validate_count(np.int32(48), "max_seeds", minimum=1)
    48
    >>> validate_count(-5, "max_iters")
    Traceback (most recent call last):
    ...
    ValueError: max_iters: must be an integer >= 0, got -5
    >>> validate_count(2.0, "moving", maximum=2)
    Traceback (most recent call last):
    ...
    ValueError: moving: must be an integer in [0, 2], got 2.0
    """
    x = value.item() if isinstance(value, np.ndarray) and value.ndim == 0 else value
    ok = isinstance(x, numbers.Integral) and not isinstance(x, bool | np.bool_)
    ok = ok and x >= minimum and (maximum is None or x <= maximum)
    if ok:
        return int(x)
    span = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
    raise ValueError(f"{name}: must be an integer {span}, got {_shown(value)}")


# --------------------------------------------------------------------------------------------
# edge lists
# --------------------------------------------------------------------------------------------


# Largest node index + 1 accepted without a node count (exactly representable as a float).
_MAX_INDEX = 2**53


def _index_shown(x) -> str:
    """A node index for an error message: whole numbers as integers, others as floats."""
    v = x.item()
    if float(v).is_integer() and abs(v) < _MAX_INDEX:
        return str(int(v))
    return f"{v:g}"


def validate_node_count(n: int, *, minimum: int = 1) -> int:
    """Check a number of nodes.

    Parameters
    ----------
    n : int
        Number of nodes (a Python or numpy integer; ``bool`` is rejected), at most
        :data:`MAX_NODES`.
    minimum : int, optional
        Smallest allowed value (default 1).

    Returns
    -------
    int
        ``n`` as a Python ``int``.

    Raises
    ------
    ValueError
        If ``n`` is not an integer or is below ``minimum`` or above :data:`MAX_NODES`.

    Examples
    --------
    >>> validate_node_count(np.int64(4))
    4
    >>> validate_node_count(1, minimum=2)
    Traceback (most recent call last):
    ...
    ValueError: n must be an integer number of nodes >= 2, got 1
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < minimum:
        raise ValueError(f"n must be an integer number of nodes >= {minimum}, got {_shown(n)}")
    if n > MAX_NODES:
        raise ValueError(f"n must be an integer number of nodes <= {MAX_NODES}, got {n}")
    return int(n)


def validate_edges(
    n: int | None,
    edges: ArrayLike,
    *,
    allow_empty: bool = False,
    allow_duplicates: bool = False,
    min_nodes: int = 1,
    name: str = "edges",
) -> np.ndarray:
    """Check a graph given as a node count and an edge list; the one edge check of the package.

    Parameters
    ----------
    n : int or None
        Number of nodes; indices must lie in ``[0, n)``. ``None`` when the caller has no node
        count (per-edge computations): indices must then only be non-negative (and below
        ``2**53``).
    edges : array_like, shape (m, 2)
        Integer node pairs ``(i, j)``. Floats are accepted when they hold whole numbers;
        strings, booleans, complex numbers and objects are not.
    allow_empty : bool, optional
        Accept ``m = 0`` (returns an empty ``(0, 2)`` array). Default False.
    allow_duplicates : bool, optional
        Accept an undirected pair more than once (``(i, j)`` twice, or both ``(i, j)`` and
        ``(j, i)``), for callers whose rows are measurements rather than graph edges (e.g. both
        ends of a pair measuring it). Default False.
    min_nodes : int, optional
        Smallest allowed ``n`` (default 1).
    name : str, optional
        Argument name used in error messages (default ``"edges"``).

    Returns
    -------
    ndarray of int64, shape (m, 2)
        The edges, rows and orientation as given.

    Raises
    ------
    ValueError
        One line naming the argument and the allowed range: ``n`` not an integer ``>=
        min_nodes``; ``edges`` empty (unless ``allow_empty``), not of shape ``(m, 2)`` (ragged
        rows included), not numbers (strings, objects) or not whole numbers (NaN, inf,
        fractions), indices outside ``[0, n)`` (however large: no integer overflow),
        self-loops, or repeated pairs (unless ``allow_duplicates``).

    Examples
    --------
    >>> validate_edges(3, [[0, 1], [2, 1.0]]).tolist()
    [[0, 1], [2, 1]]
    >>> validate_edges(3, [[0, 1], [1, 0]], allow_duplicates=True).tolist()
    [[0, 1], [1, 0]]
    >>> validate_edges(3, [[0, 1], [1, 0]])
    Traceback (most recent call last):
    ...
    ValueError: edges must list each undirected pair once; duplicates at rows [1]
    >>> validate_edges(3, [[0, 3]])
    Traceback (most recent call last):
    ...
    ValueError: edges must hold node indices in [0, 3), got min 0, max 3
    >>> validate_edges(3, [[0, 1e20]])
    Traceback (most recent call last):
    ...
    ValueError: edges must hold node indices in [0, 3), got min 0, max 1e+20
    """
    if n is not None:
        n = validate_node_count(n, minimum=min_nodes)
    try:
        e = np.asarray(edges)
    except (ValueError, TypeError) as exc:  # ragged rows, objects numpy cannot stack
        msg = f"{name} must have shape (m, 2), got rows numpy cannot stack ({exc})"
        raise ValueError(msg) from None
    # Valid int64 edges, the usual case (every env step), pass one compiled check; anything
    # else, and every failure, goes through the checks below for its message.
    ok = e.dtype == np.int64 and e.ndim == 2 and e.shape[1] == 2 and e.shape[0] > 0
    if ok and _edges_valid(e, -1 if n is None else n, allow_duplicates):
        return e.astype(np.int64)
    if e.size == 0:
        if allow_empty:
            return np.zeros((0, 2), dtype=np.int64)
        raise ValueError(f"{name} is empty: it must hold at least one edge (m >= 1)")
    if e.ndim != 2 or e.shape[1] != 2:
        raise ValueError(f"{name} must have shape (m, 2), got {e.shape}")
    span = "[0, n)" if n is None else f"[0, {n})"
    # Only integers and whole floats: not strings, objects, booleans or complex numbers.
    if e.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold integer node indices in {span}, got {e.dtype}")
    if e.dtype.kind == "f" and (not np.all(np.isfinite(e)) or np.any(e != np.round(e))):
        raise ValueError(
            f"{name} must hold integer node indices in {span}, found NaN, inf or fractions"
        )
    # The range test runs on the values as given: casting 1e20 (or a uint64 above 2^63) to
    # int64 first would wrap it round to a negative index, with a numpy RuntimeWarning.
    lo, hi = e.min(), e.max()
    if lo < 0 or hi >= (_MAX_INDEX if n is None else n):
        raise ValueError(
            f"{name} must hold node indices in {span}, got min {_index_shown(lo)}, "
            f"max {_index_shown(hi)}"
        )
    e = e.astype(np.int64)
    loops = np.flatnonzero(e[:, 0] == e[:, 1])
    if loops.size:
        raise ValueError(
            f"{name} must join two distinct nodes; rows {loops[:5].tolist()} are self-loops"
        )
    if not allow_duplicates:
        pair = np.sort(e, axis=1)
        order = np.lexsort((pair[:, 1], pair[:, 0]))  # stable: first occurrences lead
        same = np.all(pair[order[1:]] == pair[order[:-1]], axis=1)
        dup = order[1:][same]
        if dup.size:
            raise ValueError(
                f"{name} must list each undirected pair once; duplicates at rows "
                f"{np.sort(dup)[:5].tolist()}"
            )
    return e


@njit(cache=True)
def _edges_valid(e, n, allow_duplicates):
    # validate_edges' range, self-loop and duplicate tests on int64 edges, in one pass plus a
    # sort; False sends the caller through the numpy checks (and their messages). Without a
    # node count, indices from 2**31 on go there too, so that the pair keys cannot overflow.
    m = e.shape[0]
    hi = 0
    for k in range(m):
        a, b = e[k, 0], e[k, 1]
        if a < 0 or b < 0 or a == b:
            return False
        hi = max(hi, a, b)
    if hi >= (n if n >= 0 else 2**31):
        return False
    if allow_duplicates:
        return True
    keys = np.empty(m, dtype=np.int64)
    for k in range(m):
        keys[k] = min(e[k, 0], e[k, 1]) * (hi + 1) + max(e[k, 0], e[k, 1])
    keys.sort()
    for k in range(1, m):
        if keys[k] == keys[k - 1]:
            return False
    return True


def validate_weights(
    weights: ArrayLike | None,
    m: int,
    *,
    name: str = "weights",
    scalar: bool = False,
    at_most: float | None = None,
) -> np.ndarray:
    """Check positive per-measurement weights (or standard deviations); the one weight check.

    Parameters
    ----------
    weights : array_like, shape (m,), or None
        Positive finite values, one per edge (or measurement row). ``None`` means unweighted.
    m : int
        Number of edges (or rows) the weights belong to.
    name : str, optional
        Argument name used in error messages (default ``"weights"``).
    scalar : bool, optional
        Also accept a scalar, broadcast to all ``m`` entries (e.g. one common ``sigma``).
    at_most : float, optional
        Largest allowed value (e.g. where products of weights must stay finite).

    Returns
    -------
    ndarray of float, shape (m,)
        The weights as floats; ``np.ones(m)`` for ``None``.

    Raises
    ------
    ValueError
        If the shape is not ``(m,)`` (or scalar, when allowed) or an entry is not finite and
        positive (or above ``at_most``).

    Examples
    --------
    >>> validate_weights(None, 3).tolist()
    [1.0, 1.0, 1.0]
    >>> validate_weights(0.5, 2, name="sigma", scalar=True).tolist()
    [0.5, 0.5]
    >>> validate_weights([1.0, 0.0], 2)
    Traceback (most recent call last):
    ...
    ValueError: weights must be positive and finite (> 0), got [0.0] at rows [1]
    """
    if weights is None:
        return np.ones(m)
    w = as_float_array(weights, name)
    if scalar and w.ndim == 0:
        w = np.full(m, float(w))
    if w.shape != (m,):
        want = f"be a scalar or have shape ({m},)" if scalar else f"have shape ({m},)"
        raise ValueError(f"{name} must {want}, got {w.shape}")
    bad = np.flatnonzero(~(np.isfinite(w) & (w > 0)))
    if bad.size:
        raise ValueError(
            f"{name} must be positive and finite (> 0), got {w[bad[:5]].tolist()} at rows "
            f"{bad[:5].tolist()}"
        )
    if at_most is not None and np.any(w > at_most):
        bad = np.flatnonzero(w > at_most)
        raise ValueError(
            f"{name} must be at most {at_most:g}, got {w[bad[:5]].tolist()} at rows "
            f"{bad[:5].tolist()}"
        )
    return w


# Weights of a least-squares system enter it squared or as sqrt(w) rows of A^T A: beyond this
# the products overflowed (1e308: an eigen-solver did not converge; found by the fuzz tests).
MAX_WEIGHT = 1e150


@dataclass(frozen=True)
class OrientedEdges:
    """Edges oriented from the lower to the higher index (Piovan Sec. 4.2).

    Attributes
    ----------
    edges
        (m, 2) with ``edges[:, 0] < edges[:, 1]``, same row order as the input.
    flipped
        (m,) bool, rows whose input orientation was reversed.
    sign
        (m,) float, ``-1`` where flipped, else ``+1``: a quantity antisymmetric in the edge
        orientation (a relative angle ``theta_j - theta_i``) converts as ``sign * value``.
    """

    edges: np.ndarray
    flipped: np.ndarray
    sign: np.ndarray


def orient_edges(edges: ArrayLike) -> OrientedEdges:
    """The orientation of Piovan Sec. 4.2: each edge points from its lower to its higher index.

    Parameters
    ----------
    edges : array_like, shape (m, 2)
        Node pairs in any orientation.

    Returns
    -------
    OrientedEdges
        The re-oriented edges (same row order), which rows were flipped, and the sign that
        converts an antisymmetric per-edge quantity.

    Examples
    --------
    >>> o = orient_edges([[3, 1], [0, 2]])
    >>> o.edges.tolist(), o.flipped.tolist(), o.sign.tolist()
    ([[1, 3], [0, 2]], [True, False], [-1.0, 1.0])
    """
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    flipped = e[:, 0] > e[:, 1]
    return OrientedEdges(
        edges=np.sort(e, axis=1), flipped=flipped, sign=np.where(flipped, -1.0, 1.0)
    )


def edge_ids(n: int, edges: np.ndarray, a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Row of the undirected edge ``{a[k], b[k]}`` in ``edges`` for each ``k``.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : ndarray, shape (m, 2)
        Validated edges without duplicates (:func:`validate_edges`).
    a, b : array_like of int
        End nodes, broadcast together.

    Returns
    -------
    ndarray of int64
        Row indices, ``-1`` where the pair is not an edge.

    Examples
    --------
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]])
    >>> edge_ids(4, e, [2, 3, 1], [1, 1, 0]).tolist()
    [1, -1, 0]
    """
    key = np.sort(edges, axis=1) @ np.array([n, 1], dtype=np.int64)
    order = np.argsort(key)
    skey = key[order]
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    q = np.minimum(a, b) * n + np.maximum(a, b)
    if len(skey) == 0:
        return np.full(q.shape, -1, dtype=np.int64)
    pos = np.minimum(np.searchsorted(skey, q), len(skey) - 1)
    return np.where(skey[pos] == q, order[pos], -1)


def incidence_matrix(n: int, edges: np.ndarray) -> sp.csr_array:
    """Signed incidence matrix ``B`` (m, n), so that ``B @ theta`` gives ``theta_j - theta_i``.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : ndarray, shape (m, 2)
        Edges ``(i, j)``; row ``k`` of ``B`` has ``-1`` at ``i`` and ``+1`` at ``j``.

    Returns
    -------
    scipy.sparse.csr_array, shape (m, n)

    Examples
    --------
    >>> B = incidence_matrix(3, np.array([[0, 1], [2, 1]]))
    >>> (B @ np.array([0.0, 1.0, 3.0])).tolist()
    [1.0, -2.0]
    """
    m = len(edges)
    rows = np.repeat(np.arange(m), 2)
    data = np.tile([-1.0, 1.0], m)
    return sp.csr_array((data, (rows, edges.ravel())), shape=(m, n))


def adjacency_matrix(n: int, edges: np.ndarray, weights: ArrayLike | None = None) -> sp.csr_array:
    """Symmetric adjacency matrix, entry ``weights[k]`` (default 1) for edge ``k``.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : ndarray, shape (m, 2)
        Edges.
    weights : array_like, shape (m,), optional
        Edge weights (default 1).

    Returns
    -------
    scipy.sparse.csr_array, shape (n, n)

    Examples
    --------
    >>> adjacency_matrix(3, np.array([[0, 1], [1, 2]]), [2.0, 5.0]).toarray().tolist()
    [[0.0, 2.0, 0.0], [2.0, 0.0, 5.0], [0.0, 5.0, 0.0]]
    """
    w = np.ones(len(edges)) if weights is None else np.asarray(weights, dtype=float)
    i, j = edges[:, 0], edges[:, 1]
    return sp.csr_array((np.r_[w, w], (np.r_[i, j], np.r_[j, i])), shape=(n, n))


def disk_graph(positions: ArrayLike, radius: float) -> np.ndarray:
    """Edges of the disk (unit-disk) graph of Piovan Sec. 3.1: all pairs closer than a radius.

    Parameters
    ----------
    positions : array_like, shape (n, d)
        Finite node positions.
    radius : float
        Sensing radius, positive and finite.

    Returns
    -------
    ndarray of int64, shape (m, 2)
        Pairs ``(i, j)``, ``i < j``, sorted lexicographically.

    Raises
    ------
    ValueError
        If ``positions`` is not a finite 2-D array or ``radius`` is not a finite number > 0.

    Examples
    --------
    >>> disk_graph([[0.0, 0.0], [1.0, 0.0], [2.5, 0.0], [3.0, 0.0]], 1.1).tolist()
    [[0, 1], [2, 3]]
    """
    p = as_float_array(positions, "positions")
    # d = 0 (shape (n, 0)) made the k-d tree read out of bounds (IndexError).
    if p.ndim != 2 or p.shape[1] == 0 or not np.all(np.isfinite(p)):
        raise ValueError(f"positions must be a finite (n, d >= 1) array, got shape {p.shape}")
    radius = validate_number(radius, "radius", above=0.0)
    pairs = cKDTree(p).query_pairs(radius, output_type="ndarray").astype(np.int64)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


# --------------------------------------------------------------------------------------------
# components and spanning forests
# --------------------------------------------------------------------------------------------


# Graphs with at most this many nodes take the compiled loops below (components, breadth-first
# search, spanning forests) instead of scipy.sparse and csgraph, whose per-call overhead (~50 us)
# dominates on ~10-node graphs (components plus forest: 14 us against 1.2 ms at 10 nodes). The
# loops are O(n + m) and were faster at every size measured (3.6 against 21 ms at 10,000
# nodes); the threshold keeps large graphs on the long-tested csgraph path. Module state so
# that the tests can set it to -1 and compare the two paths.
_SMALL_GRAPH_NODES = 64


@njit(cache=True)
def union_find(n, edges):
    """Union-find over ``edges``: compiled, for per-step use on small graphs.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : numpy.ndarray
        (m, 2) int64 node pairs in ``[0, n)`` (not validated).

    Returns
    -------
    parent : numpy.ndarray
        (n,) the forest after the unions: following ``parent`` from a node reaches its
        component's smallest node.
    count : int
        The number of connected components.

    Examples
    --------
    >>> parent, count = union_find(4, np.array([[0, 1], [3, 1]]))
    >>> count, parent.tolist()
    (2, [0, 0, 2, 0])
    """
    parent = np.arange(n)
    count = n
    for k in range(edges.shape[0]):
        a, b = edges[k, 0], edges[k, 1]
        while parent[a] != a:
            a = parent[a]
        while parent[b] != b:
            b = parent[b]
        if a != b:
            parent[max(a, b)] = min(a, b)
            count -= 1
    return parent, count


@njit(cache=True)
def _small_components(n, edges):
    # Union-find, then labels in order of each component's smallest node (scanning the nodes
    # in order meets every component first at its smallest node).
    parent, _ = union_find(n, edges)
    labels = np.empty(n, dtype=np.int64)
    roots = np.empty(n, dtype=np.int64)
    count = 0
    for i in range(n):
        r = i
        while parent[r] != r:
            r = parent[r]
        parent[i] = r  # smaller than i, or i itself: already final
        if r == i:
            roots[count] = i
            labels[i] = count
            count += 1
        else:
            labels[i] = labels[r]
    return labels, roots[:count].copy()


@njit(cache=True)
def _small_adjacency(n, edges):
    # Neighbour lists (CSR) with the row of the edge behind each entry.
    deg = np.zeros(n + 1, dtype=np.int64)
    for k in range(edges.shape[0]):
        deg[edges[k, 0] + 1] += 1
        deg[edges[k, 1] + 1] += 1
    ptr = np.cumsum(deg)
    fill = ptr[:-1].copy()
    nbr = np.empty(ptr[-1], dtype=np.int64)
    eid = np.empty(ptr[-1], dtype=np.int64)
    for k in range(edges.shape[0]):
        a, b = edges[k, 0], edges[k, 1]
        nbr[fill[a]] = b
        eid[fill[a]] = k
        fill[a] += 1
        nbr[fill[b]] = a
        eid[fill[b]] = k
        fill[b] += 1
    return ptr, nbr, eid


@njit(cache=True)
def _small_bfs(ptr, nbr, eid, sources):
    # Hop distances by a plain breadth-first search, and each node's predecessor: the
    # largest-index neighbour one hop closer (with the row of that edge). That is the tie-break
    # of csgraph.dijkstra(unweighted=True), whose heap pops equally near nodes largest index
    # first (checked against it in the tests), so both paths build the same forests and every
    # estimate integrated along them agrees.
    n = ptr.size - 1
    dist = np.full(n, np.inf)
    pred = np.full(n, -9999)
    pedge = np.full(n, -1)
    queue = np.empty(n, dtype=np.int64)
    tail = 0
    for s in sources:
        if dist[s] != 0.0:
            dist[s] = 0.0
            queue[tail] = s
            tail += 1
    head = 0
    while head < tail:
        v = queue[head]
        head += 1
        for k in range(ptr[v], ptr[v + 1]):
            u = nbr[k]
            if dist[u] == np.inf:
                dist[u] = dist[v] + 1.0
                queue[tail] = u
                tail += 1
            elif dist[u] == dist[v] - 1.0 and u > pred[v]:
                pred[v] = u
                pedge[v] = eid[k]
    return dist, pred, pedge


@njit(cache=True)
def _small_bfs_from(n, edges, sources):
    ptr, nbr, eid = _small_adjacency(n, edges)
    dist, pred, _ = _small_bfs(ptr, nbr, eid, sources)
    return dist, pred


@njit(cache=True)
def _small_farthest(dist, labels, count):
    # Farthest node of each component (ties: smallest index), as _argmax_per_group.
    best = np.full(count, -1)
    for i in range(dist.size):
        c = labels[i]
        if best[c] < 0 or dist[i] > dist[best[c]]:
            best[c] = i
    return best


@njit(cache=True)
def _small_forest(n, edges, labels, sources, central):
    # spanning_forest in one compiled call: the double-sweep centres (when central) as
    # _central_roots picks them, then the forest from those roots.
    ptr, nbr, eid = _small_adjacency(n, edges)
    count = sources.size
    roots = sources.copy()
    if central:
        dist, _, _ = _small_bfs(ptr, nbr, eid, sources)
        far = _small_farthest(dist, labels, count)
        dist2, pred2, _ = _small_bfs(ptr, nbr, eid, far)
        roots = _small_farthest(dist2, labels, count)
        for c in range(count):
            for _ in range(int(dist2[roots[c]] // 2)):
                roots[c] = pred2[roots[c]]
    dist, pred, pedge = _small_bfs(ptr, nbr, eid, roots)
    parent = np.arange(n)
    sign = np.zeros(n)
    depth = np.zeros(n, dtype=np.int64)
    tree = np.zeros(edges.shape[0], dtype=np.bool_)
    for i in range(n):
        depth[i] = int(dist[i])
        if pred[i] >= 0:
            parent[i] = pred[i]
            sign[i] = 1.0 if edges[pedge[i], 0] == pred[i] else -1.0
            tree[pedge[i]] = True
    return np.sort(roots), parent, pedge, sign, depth, tree


@dataclass(frozen=True)
class Components:
    """Connected components.

    Attributes
    ----------
    count
        number of components (isolated nodes are components).
    labels
        (n,) component of each node, numbered by their smallest node.
    roots
        (count,) smallest node of each component (``roots[labels[i]] <= i``).
    """

    count: int
    labels: np.ndarray
    roots: np.ndarray


def connected_components(n: int, edges: np.ndarray) -> Components:
    """Connected components, labelled in order of their smallest node.

    Parameters
    ----------
    n : int
        Number of nodes (isolated nodes are components of their own).
    edges : ndarray, shape (m, 2)
        Edges.

    Returns
    -------
    Components
        Count, label per node and smallest node (root) per component.

    Examples
    --------
    >>> c = connected_components(5, np.array([[3, 1], [4, 2]]))
    >>> c.count, c.labels.tolist(), c.roots.tolist()
    (3, [0, 1, 2, 1, 2], [0, 1, 2])
    """
    if n <= _SMALL_GRAPH_NODES:
        labels, roots = _small_components(n, np.ascontiguousarray(edges, dtype=np.int64))
        return Components(count=len(roots), labels=labels, roots=roots)
    count, labels = csgraph.connected_components(adjacency_matrix(n, edges), directed=False)
    # Relabel so that component c is the one whose smallest node is the c-th smallest root.
    first = np.full(count, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n))
    rank = np.empty(count, dtype=np.int64)
    rank[np.argsort(first)] = np.arange(count)
    return Components(count=int(count), labels=rank[labels], roots=np.sort(first))


@dataclass(frozen=True)
class SpanningForest:
    """A breadth-first spanning forest, one tree per component.

    Attributes
    ----------
    roots
        (c,) root of each tree.
    parent
        (n,) parent node (a root is its own parent).
    parent_edge
        (n,) row of ``edges`` joining a node to its parent (-1 at roots).
    parent_sign
        (n,) ``+1`` if that edge is stored as ``(parent, node)``, ``-1`` if as
        ``(node, parent)``, 0 at roots.
    depth
        (n,) hops from the root.
    tree_mask
        (m,) bool, edges of the forest; the others are the chords.
    """

    roots: np.ndarray
    parent: np.ndarray
    parent_edge: np.ndarray
    parent_sign: np.ndarray
    depth: np.ndarray
    tree_mask: np.ndarray


def _bfs_from(n: int, edges: np.ndarray, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hop distances and BFS predecessors from a set of sources (a virtual super-root joined to
    all of them), in one csgraph call (or its compiled equivalent for small graphs)."""
    s = np.asarray(sources, dtype=np.int64)
    if n <= _SMALL_GRAPH_NODES:
        return _small_bfs_from(n, np.ascontiguousarray(edges, dtype=np.int64), s)
    aug = np.vstack([edges, np.column_stack([np.full(len(s), n), s])])
    A = adjacency_matrix(n + 1, aug)
    dist, pred = csgraph.dijkstra(A, indices=n, unweighted=True, return_predecessors=True)
    dist = dist[:n] - 1.0
    pred = pred[:n].astype(np.int64)
    pred[pred == n] = -9999
    return dist, pred


def _central_roots(n: int, edges: np.ndarray, comps: Components) -> np.ndarray:
    """One root per component near its centre: the midpoint of a double-sweep BFS path (the
    classic 2-approximation of the centre), so that tree paths and fundamental cycles stay
    short."""
    dist, _ = _bfs_from(n, edges, comps.roots)
    # Farthest node of each component from its smallest node (ties: smallest index).
    far = _argmax_per_group(dist, comps.labels, comps.count)
    dist2, pred2 = _bfs_from(n, edges, far)
    far2 = _argmax_per_group(dist2, comps.labels, comps.count)
    steps = (dist2[far2] // 2).astype(np.int64)
    cur = far2.copy()
    for k in range(int(steps.max(initial=0))):
        move = steps > k
        cur[move] = pred2[cur[move]]
    return cur


def _argmax_per_group(values: np.ndarray, labels: np.ndarray, count: int) -> np.ndarray:
    order = np.lexsort((np.arange(len(values)), -values, labels))
    first = np.searchsorted(labels[order], np.arange(count))
    return order[first]


def spanning_forest(
    n: int,
    edges: np.ndarray,
    roots: ArrayLike | None = None,
    components: Components | None = None,
) -> SpanningForest:
    """A breadth-first spanning forest, one tree per connected component.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : ndarray, shape (m, 2)
        Validated edges (:func:`validate_edges`).
    roots : array_like of int, optional
        One node per component, in any order. Default: a node near each component's centre
        (the midpoint of a double-sweep BFS path), which keeps the tree depth about half the
        diameter.
    components : Components, optional
        :func:`connected_components` of the graph, if already known.

    Returns
    -------
    SpanningForest
        Parents, parent edges and their signs, depths, and the tree-edge mask.

    Raises
    ------
    ValueError
        If ``roots`` does not hold exactly one node of every component.

    Examples
    --------
    >>> ring = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    >>> f = spanning_forest(4, ring, roots=[0])
    >>> f.parent.tolist(), f.depth.tolist(), f.tree_mask.tolist()
    ([0, 0, 3, 0], [0, 1, 2, 1], [True, False, True, True])
    """
    comps = connected_components(n, edges) if components is None else components
    if roots is not None:
        r = np.asarray(roots, dtype=np.int64).ravel()
        if len(r) != comps.count or len(np.unique(comps.labels[r])) != comps.count:
            raise ValueError("roots must hold exactly one node of every connected component")
    if n <= _SMALL_GRAPH_NODES:
        e = np.ascontiguousarray(edges, dtype=np.int64)
        central = roots is None
        out = _small_forest(n, e, comps.labels, comps.roots if central else r, central)
        return SpanningForest(*out)
    r = _central_roots(n, edges, comps) if roots is None else r
    dist, pred = _bfs_from(n, edges, r)
    depth = dist.astype(np.int64)
    parent = np.where(pred < 0, np.arange(n), pred)
    is_root = depth == 0
    child = np.flatnonzero(~is_root)
    pe = np.full(n, -1, dtype=np.int64)
    pe[child] = edge_ids(n, edges, child, parent[child])
    psign = np.zeros(n)
    psign[child] = np.where(edges[pe[child], 0] == parent[child], 1.0, -1.0)
    tree = np.zeros(len(edges), dtype=bool)
    tree[pe[child]] = True
    return SpanningForest(
        roots=np.sort(r),
        parent=parent,
        parent_edge=pe,
        parent_sign=psign,
        depth=depth,
        tree_mask=tree,
    )


def path_sums(forest: SpanningForest, values: ArrayLike) -> np.ndarray:
    """Per node, the sum of edge values along the tree path from its root.

    Each value is taken with the sign of traversal root -> node (values are given in the
    stored edge orientation). With ``values = B theta`` this returns ``theta - theta[root]``.
    Pointer doubling: O(n log depth).

    Parameters
    ----------
    forest : SpanningForest
        The tree paths.
    values : array_like, shape (m,)
        One value per edge of the graph the forest spans.

    Returns
    -------
    ndarray, shape (n,)
        0 at the roots.

    Examples
    --------
    >>> ring = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    >>> theta = np.array([0.5, 1.0, 3.0, -2.0])
    >>> f = spanning_forest(4, ring, roots=[0])
    >>> path_sums(f, incidence_matrix(4, ring) @ theta).tolist()
    [0.0, 0.5, 2.5, -2.5]
    """
    v = np.asarray(values, dtype=float)
    acc = np.zeros(len(forest.parent))
    child = forest.parent_edge >= 0
    acc[child] = forest.parent_sign[child] * v[forest.parent_edge[child]]
    anc = forest.parent.copy()
    for _ in range(int(forest.depth.max(initial=0)).bit_length()):
        acc = acc + acc[anc]
        anc = anc[anc]
    return acc


def triangles(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All triangles of a graph and the rows of their sides.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : ndarray, shape (m, 2)
        Validated edges without duplicates (:func:`validate_edges`).

    Returns
    -------
    nodes : ndarray of int64, shape (t, 3)
        Triangles ``a < b < c`` in lexicographic order.
    sides : ndarray of int64, shape (t, 3)
        Rows of ``edges`` for the sides ``(a, b), (b, c), (a, c)``.

    Examples
    --------
    >>> K4 = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    >>> t, s = triangles(4, K4)
    >>> t.tolist()
    [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]
    >>> s[0].tolist()
    [0, 3, 1]
    """
    o = np.sort(edges, axis=1)
    up = sp.csr_array((np.ones(len(o)), (o[:, 0], o[:, 1])), shape=(n, n))
    common = up[o[:, 0]].multiply(up[o[:, 1]]).tocoo()
    k, c = common.coords
    tri = np.column_stack([o[k, 0], o[k, 1], c]).astype(np.int64)
    tri = tri[np.lexsort((tri[:, 2], tri[:, 1], tri[:, 0]))]
    sides = np.column_stack(
        [
            edge_ids(n, edges, tri[:, 0], tri[:, 1]),
            edge_ids(n, edges, tri[:, 1], tri[:, 2]),
            edge_ids(n, edges, tri[:, 0], tri[:, 2]),
        ]
    )
    return tri, sides


# --------------------------------------------------------------------------------------------
# cycle bases and the cycle matrix
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CycleBasis:
    """A basis of the cycle space and its cycle matrix.

    Attributes
    ----------
    matrix
        (r, m) ``scipy.sparse.csr_array`` of ``-1, 0, +1`` (the cycle matrix ``C_f`` of
        Definition 4), ``r = m - n + components`` (Theorem 5 per component), ``matrix @ B = 0``.
    lengths
        (r,) number of edges of each cycle (``|l_i|``).
    kind
        ``"fundamental"`` or ``"minimum"``.
    forest
        the spanning forest of a fundamental basis (its chords index the rows, in edge
        order); ``None`` for a minimum basis.
    """

    matrix: sp.csr_array
    lengths: np.ndarray
    kind: str
    forest: SpanningForest | None


def _root_paths(forest: SpanningForest, m: int) -> sp.csr_array:
    """(n, m) signed indicator of the tree path root -> node of every node."""
    n = len(forest.parent)
    cur = np.arange(n)
    nodes, eids, signs = [], [], []
    for _ in range(int(forest.depth.max(initial=0))):
        live = forest.parent_edge[cur] >= 0
        nodes.append(np.flatnonzero(live))
        c = cur[live]
        eids.append(forest.parent_edge[c])
        signs.append(forest.parent_sign[c])
        cur = np.where(live, forest.parent[cur], cur)
    if not nodes:
        return sp.csr_array((n, m))
    return sp.csr_array(
        (np.concatenate(signs), (np.concatenate(nodes), np.concatenate(eids))), shape=(n, m)
    )


def fundamental_cycle_basis(
    n: int, edges: np.ndarray, forest: SpanningForest | None = None
) -> CycleBasis:
    """The fundamental cycles of a spanning forest.

    For each chord ``(u, v)`` the cycle traverses it ``u -> v`` and returns along the tree
    ``v -> u``. Rows follow the chords' order in ``edges``; each chord has entry ``+1`` in its
    own row only, so ``C C^T = I + N N^T >= I``.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : ndarray, shape (m, 2)
        Validated edges without duplicates (:func:`validate_edges`).
    forest : SpanningForest, optional
        Default: :func:`spanning_forest` (BFS from central roots).

    Returns
    -------
    CycleBasis
        ``kind == "fundamental"``, with the forest used.

    Examples
    --------
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]])
    >>> cb = fundamental_cycle_basis(4, e)
    >>> cb.matrix.shape, cb.lengths.tolist()
    ((2, 5), [3, 3])
    >>> float(abs(cb.matrix @ incidence_matrix(4, e)).max())
    0.0
    """
    f = spanning_forest(n, edges) if forest is None else forest
    m = len(edges)
    chords = np.flatnonzero(~f.tree_mask)
    P = _root_paths(f, m)
    r = len(chords)
    own = sp.csr_array((np.ones(r), (np.arange(r), chords)), shape=(r, m))
    C = (own + P[edges[chords, 0]] - P[edges[chords, 1]]).tocsr()
    C.eliminate_zeros()
    C.sort_indices()
    return CycleBasis(matrix=C, lengths=np.diff(C.indptr), kind="fundamental", forest=f)


def _first_hops(pred: np.ndarray) -> np.ndarray:
    """``hop[x, u]``: the neighbour of ``x`` on its BFS-tree path to ``u`` (-1 if ``u == x`` or
    unreachable), by pointer doubling on the rows of the predecessor matrix."""
    n = pred.shape[0]
    rows = np.arange(n, dtype=np.int32)[:, None]
    cols = np.broadcast_to(np.arange(n, dtype=np.int32), (n, n))
    ok = pred >= 0
    hop = np.where(ok & (pred != rows), pred, cols)
    # hop is idempotent on first hops (pred[x, h] == x), so composition converges.
    while True:
        nxt = hop[rows, hop]
        if np.array_equal(nxt, hop):
            break
        hop = nxt
    return np.where(ok, hop, -1)


def _accept_independent(bitsets: list[int], basis: dict[int, int], need: int) -> list[int]:
    """Matroid greedy step over GF(2): the indices of the candidate cycles (bitsets over the
    edges) independent of ``basis`` and of each other, at most ``need`` of them; ``basis``
    (an echelon form keyed by lowest set bit) grows in place."""
    accepted: list[int] = []
    for k, bits in enumerate(bitsets):
        while bits:
            low = (bits & -bits).bit_length() - 1
            row = basis.get(low)
            if row is None:
                basis[low] = bits
                accepted.append(k)
                break
            bits ^= row
        if len(accepted) == need:
            break
    return accepted


def _cycle_matrix(n: int, edges: np.ndarray, blocks: list[np.ndarray]) -> CycleBasis:
    """The signed cycle matrix of vertex-sequence blocks (one (k, L) block per length L), edge
    signs following each cycle's traversal direction."""
    m = len(edges)
    lengths = np.concatenate([np.full(len(blk), blk.shape[1]) for blk in blocks])
    nodes = np.concatenate([blk.ravel() for blk in blocks])
    nxt = np.concatenate([np.roll(blk, -1, axis=1).ravel() for blk in blocks])
    rows = np.repeat(np.arange(len(lengths)), lengths)
    eid = edge_ids(n, edges, nodes, nxt)
    sign = np.where(edges[eid, 0] == nodes, 1.0, -1.0)
    C = sp.csr_array((sign, (rows, eid)), shape=(len(lengths), m))
    C.sort_indices()
    return CycleBasis(matrix=C, lengths=lengths.astype(np.int64), kind="minimum", forest=None)


def minimum_cycle_basis(n: int, edges: np.ndarray, max_nodes: int = 3000) -> CycleBasis:
    """An exact minimum cycle basis: fewest total edges (Piovan Sec. 4.5).

    Short cycles allow a larger step ``kappa`` in the cycle-distributed iteration. Horton's
    theorem: some minimum basis consists of cycles ``P(x, u) + (u, v) + P(v, x)`` built from
    one fixed shortest-path tree per root ``x``; any cycle is a sum of isometric cycles (every
    pair of its vertices at cycle distance = graph distance) no longer than itself, so only
    isometric candidates are kept (which also removes chorded and duplicate candidates).
    Candidates are taken by increasing length and accepted greedily when independent over
    GF(2) of those accepted (matroid greedy, hence exact), stopping at rank ``m - n + c``.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : ndarray, shape (m, 2)
        Validated edges (:func:`validate_edges`).
    max_nodes : int, optional
        Largest ``n`` accepted (the all-pairs distances take ``O(n^2)`` memory), an integer
        ``>= 1``.

    Returns
    -------
    CycleBasis
        ``kind == "minimum"``; the rows have full rank ``r = m - n + c`` (independence over
        GF(2) implies independence over the reals); edge signs follow each cycle's traversal.

    Raises
    ------
    ValueError
        If ``n > max_nodes`` or ``max_nodes`` is not an integer ``>= 1``.

    Notes
    -----
    Costs: all-pairs BFS, O(n m) time and O(n^2) memory; candidates of each length are
    generated and filtered with numpy; the independence test reduces each candidate against an
    echelon basis stored as Python integers (bitsets over edges).

    Examples
    --------
    A 3 x 3 grid: four independent cycles, all 4-cycles, each orthogonal to the incidence
    matrix (``C B = 0``):

    >>> grid = [[3 * r + c, 3 * r + c + 1] for r in range(3) for c in range(2)]
    >>> grid += [[3 * r + c, 3 * r + c + 3] for r in range(2) for c in range(3)]
    >>> cb = minimum_cycle_basis(9, np.array(grid))
    >>> cb.lengths.tolist(), float(abs(cb.matrix @ incidence_matrix(9, np.array(grid))).max())
    ([4, 4, 4, 4], 0.0)
    """
    m = len(edges)
    max_nodes = validate_count(max_nodes, "max_nodes", minimum=1)
    if n > max_nodes:
        raise ValueError(
            f"minimum_cycle_basis needs O(n^2) memory; n = {n} > max_nodes = {max_nodes}"
        )
    comps = connected_components(n, edges)
    rank_target = m - n + comps.count
    if rank_target == 0:
        return CycleBasis(
            matrix=sp.csr_array((0, m)),
            lengths=np.zeros(0, dtype=np.int64),
            kind="minimum",
            forest=None,
        )
    A = adjacency_matrix(n, edges)
    dist, pred = csgraph.shortest_path(A, unweighted=True, return_predecessors=True)
    big = n + 1
    D = np.where(np.isfinite(dist), dist, big).astype(np.int32)
    pred = pred.astype(np.int32)
    hop = _first_hops(pred)
    u, v = edges[:, 0], edges[:, 1]
    du, dv = D[:, u], D[:, v]
    length = du + dv + 1
    valid = (du >= 1) & (dv >= 1) & (du < big) & (hop[:, u] != hop[:, v])

    basis: dict[int, int] = {}
    blocks: list[np.ndarray] = []  # accepted cycles, one (k, L) block per length L
    found = 0
    max_len = int(length[valid].max(initial=0))
    for L in range(3, max_len + 1):
        if found == rank_target:
            break
        xs, ks = np.nonzero(valid & (length == L))
        if xs.size == 0:
            continue
        cyc = _candidate_cycles(xs, u[ks], v[ks], du[xs, ks], pred, L)
        cyc = cyc[_isometric(cyc, D)]
        if cyc.shape[0] == 0:
            continue
        _, first = np.unique(np.sort(cyc, axis=1), axis=0, return_index=True)
        cyc = cyc[np.sort(first)]
        eids = edge_ids(n, edges, cyc, np.roll(cyc, -1, axis=1))
        accepted = _accept_independent(_bitsets(eids, m), basis, rank_target - found)
        blocks.append(cyc[accepted])
        found += len(accepted)
    if found != rank_target:
        raise RuntimeError(f"minimum cycle basis search found rank {found} < {rank_target} (a bug)")
    return _cycle_matrix(n, edges, blocks)


def _candidate_cycles(xs, us, vs, dus, pred, L: int) -> np.ndarray:
    """Vertex sequences ``x -> ... -> u -> v -> ... -> (x)`` of Horton candidates, (K, L)."""
    out = np.empty((len(xs), L), dtype=np.int64)
    for a in np.unique(dus):
        sel = np.flatnonzero(dus == a)
        b = L - 1 - a
        x, cu, cv = xs[sel], us[sel].copy(), vs[sel].copy()
        block = np.empty((len(sel), L), dtype=np.int64)
        # positions 0..a hold x..u; positions a+1..L-1 hold v..(neighbour of x)
        block[:, a] = cu
        for s in range(a, 0, -1):
            cu = pred[x, cu]
            block[:, s - 1] = cu
        block[:, a + 1] = cv
        for s in range(a + 2, a + 1 + b):
            cv = pred[x, cv]
            block[:, s] = cv
        out[sel] = block
    return out


def _isometric(cyc: np.ndarray, D: np.ndarray) -> np.ndarray:
    L = cyc.shape[1]
    p = np.arange(L)
    gap = np.abs(p[:, None] - p[None, :])
    cyc_dist = np.minimum(gap, L - gap)
    return np.all(D[cyc[:, :, None], cyc[:, None, :]] == cyc_dist, axis=(1, 2))


def _bitsets(eids: np.ndarray, m: int) -> list[int]:
    """Each row of edge ids as a Python-integer bitset over the ``m`` edges."""
    nbytes = (m + 7) // 8
    buf = np.zeros((eids.shape[0], nbytes), dtype=np.uint8)
    rows = np.broadcast_to(np.arange(eids.shape[0])[:, None], eids.shape)
    np.bitwise_or.at(buf, (rows, eids // 8), (1 << (eids % 8)).astype(np.uint8))
    return [int.from_bytes(b, "little") for b in buf]


def cycle_basis(
    n: int, edges: np.ndarray, kind: Literal["fundamental", "minimum"] = "fundamental"
) -> CycleBasis:
    """A fundamental (spanning-tree) or a minimum cycle basis.

    Parameters
    ----------
    n : int
        Number of nodes.
    edges : ndarray, shape (m, 2)
        Validated edges without duplicates (:func:`validate_edges`).
    kind : {"fundamental", "minimum"}, optional
        :func:`fundamental_cycle_basis` or :func:`minimum_cycle_basis`.

    Returns
    -------
    CycleBasis

    Raises
    ------
    ValueError
        If ``kind`` is neither.

    Examples
    --------
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]])
    >>> [int(cycle_basis(4, e, k).lengths.sum()) for k in ("fundamental", "minimum")]
    [6, 6]
    """
    if kind == "fundamental":
        return fundamental_cycle_basis(n, edges)
    if kind == "minimum":
        return minimum_cycle_basis(n, edges)
    raise ValueError(f"cycles must be 'fundamental' or 'minimum', got {shown(kind)}")
