"""Evaluation metrics: Procrustes / Umeyama alignment, component reconstruction errors, RMS
helpers. Generic over dimension (2-D and 3-D) and over estimators.

Alignment model (Umeyama 1991, "Least-squares estimation of transformation parameters between
two point patterns"): ``target ~ s R source + t``, minimising the (weighted) sum of squared
distances. Which of ``s`` and ``R`` are free depends on what the estimator could observe:

* similarity (``scale=True``): bearing-only problems, which fix nothing about scale;
* rigid (``scale=False``): when ranges fixed the scale;
* ``rotation=False``: global bearings fix the orientation, only translation (and scale) remain.

Reflections: by default ``R`` is a proper rotation (``det R = +1``); Umeyama's sign correction
picks the best proper rotation even when the unconstrained optimum is a reflection, so a
mirrored estimate shows up as a large error rather than being hidden. Pass
``reflection=True`` for problems whose handedness is truly unobservable.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from teamloc.estimators.graphs import validate_weights

__all__ = [
    "Alignment",
    "ComponentError",
    "align",
    "angle_difference",
    "component_error",
    "rms",
    "rmse",
]


@dataclass(frozen=True)
class Alignment:
    """Result of :func:`align`: ``aligned = scale * source @ rotation.T + translation``.

    Attributes
    ----------
    rotation
        (d, d) orthogonal (proper unless ``reflection=True`` allowed otherwise).
    translation
        (d,)
    scale
        positive scale (1.0 when not estimated).
    aligned
        (n, d) the transformed source.
    residuals
        (n,) Euclidean distances between ``aligned`` and the target.
    rms
        weighted RMS of ``residuals``.
    reflected
        ``det(rotation) < 0``.
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    aligned: np.ndarray
    residuals: np.ndarray
    rms: float
    reflected: bool

    def apply(self, points: ArrayLike) -> np.ndarray:
        """Map further points of the source frame into the target frame.

        Parameters
        ----------
        points : array_like, shape (k, d)
            Points in the source frame.

        Returns
        -------
        ndarray, shape (k, d)
            ``scale * points @ rotation.T + translation``.

        Examples
        --------
        >>> a = align([[0.0, 0.0], [1.0, 0.0]], [[1.0, 1.0], [1.0, 3.0]])
        >>> (np.round(a.apply([[0.5, 0.0], [0.0, 1.0]]), 6) + 0.0).tolist()
        [[1.0, 2.0], [-1.0, 1.0]]
        """
        p = np.asarray(points, dtype=float)
        return self.scale * p @ self.rotation.T + self.translation


def _points(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] not in (2, 3) or len(a) == 0:
        raise ValueError(f"{name} must have shape (n, 2) or (n, 3) with n >= 1, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def align(
    source: ArrayLike,
    target: ArrayLike,
    *,
    scale: bool = True,
    rotation: bool = True,
    reflection: bool = False,
    weights: ArrayLike | None = None,
) -> Alignment:
    """Least-squares alignment of ``source`` onto ``target``, Umeyama's closed form.

    Similarity, rigid or translation (plus scale) alignment, as the flags say (module
    docstring).

    Parameters
    ----------
    source, target : array_like, shape (n, d)
        Corresponding points, ``d`` 2 or 3.
    scale : bool, optional
        Estimate a scale (else 1).
    rotation : bool, optional
        Estimate a rotation (else the identity).
    reflection : bool, optional
        Allow an improper rotation (``det = -1``).
    weights : array_like, shape (n,), optional
        Positive point weights.

    Returns
    -------
    Alignment
        The transform, the aligned source and its residuals.

    Raises
    ------
    ValueError
        For mismatched shapes, non-finite values, non-positive weights, or a scale that is
        undefined (all source points coincide, or a rotation-free fit whose best scale is not
        positive).

    Examples
    --------
    A triangle scaled by 3, rotated by 0.5 rad and shifted is recovered exactly:

    >>> src = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    >>> c, s = np.cos(0.5), np.sin(0.5)
    >>> tgt = 3.0 * src @ np.array([[c, s], [-s, c]]) + [1.0, -2.0]
    >>> a = align(src, tgt)
    >>> f"{a.scale:.6f}", f"{np.arctan2(a.rotation[1, 0], a.rotation[0, 0]):.6f}"
    ('3.000000', '0.500000')
    >>> np.round(a.translation, 6).tolist(), bool(a.rms < 1e-12)
    ([1.0, -2.0], True)
    """
    X = _points(source, "source")
    Y = _points(target, "target")
    if X.shape != Y.shape:
        raise ValueError(f"source and target shapes differ: {X.shape} vs {Y.shape}")
    n, d = X.shape
    if weights is None:
        w = np.full(n, 1.0 / n)
    else:
        w = validate_weights(weights, n)
        w = w / w.sum()
    mx, my = w @ X, w @ Y
    Xc, Yc = X - mx, Y - my
    var_x = float(w @ (Xc**2).sum(axis=1))
    if rotation:
        cov = (Yc * w[:, None]).T @ Xc
        U, D, Vt = np.linalg.svd(cov)
        S = np.ones(d)
        if not reflection and np.linalg.det(U) * np.linalg.det(Vt) < 0:
            S[-1] = -1.0
        R = (U * S) @ Vt
        num = float(D @ S)
    else:
        R = np.eye(d)
        num = float(w @ (Xc * Yc).sum(axis=1))
    if scale:
        if var_x <= 1e-300:
            raise ValueError("source points all coincide: the scale is undefined")
        s = num / var_x
        if s <= 0:
            raise ValueError("the best scale is not positive: source and target disagree in sense")
    else:
        s = 1.0
    t = my - s * R @ mx
    aligned = s * X @ R.T + t
    res = np.linalg.norm(aligned - Y, axis=1)
    return Alignment(
        rotation=R,
        translation=t,
        scale=float(s),
        aligned=aligned,
        residuals=res,
        rms=float(np.sqrt(w @ res**2)),
        reflected=bool(np.linalg.det(R) < 0),
    )


@dataclass(frozen=True)
class ComponentError:
    """Reconstruction error over components, each aligned to the truth separately.

    Attributes
    ----------
    mean
        mean point distance after alignment over all component nodes (a node shared by two
        components counts once per component), the headline number of Kennedy et al. Table I.
    mean_squared
        mean squared point distance.
    rms
        ``sqrt(mean_squared)``.
    distances
        (total,) the point distances, component after component.
    n_points
        total points counted.
    n_components
        components aligned.
    """

    mean: float
    mean_squared: float
    rms: float
    distances: np.ndarray
    n_points: int
    n_components: int


def component_error(
    components: Iterable,
    truth: ArrayLike,
    *,
    scale: bool = True,
    rotation: bool = True,
    reflection: bool = False,
) -> ComponentError:
    """Kennedy et al.'s error measure (Sec. V-B): each component aligned to the truth alone.

    Every rigid component's embedding is aligned to the ground truth on its own (Procrustes; a
    similarity by default, since bearings fix no scale), then point distances are pooled over
    the components. The paper says "mean squared distances" but reports millimetres; ``mean``
    (the mean distance, in the truth's units) is the quantity with those units and the
    headline here, ``mean_squared`` and ``rms`` are given too.

    Parameters
    ----------
    components : iterable
        Objects with ``nodes`` (indices into ``truth``) and ``positions`` (rows aligned with
        ``nodes``), or ``(nodes, positions)`` pairs; each with at least two nodes.
    truth : array_like, shape (n, d)
        True positions.
    scale, rotation, reflection : bool, optional
        As in :func:`align`.

    Returns
    -------
    ComponentError
        Mean, mean squared and RMS distance over all component points.

    Raises
    ------
    ValueError
        If there is no component, a component has fewer than two nodes or indices outside
        ``truth``, or an alignment fails (:func:`align`).

    Examples
    --------
    >>> truth = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [5.0, 5.0]])
    >>> comps = [([0, 1, 2], 2.0 * truth[:3]), ([2, 3], truth[[2, 3]] + [0.0, 0.3])]
    >>> err = component_error(comps, truth)  # each exact up to a similarity
    >>> err.n_components, err.n_points, bool(err.mean < 1e-12)
    (2, 5, True)
    >>> # Rigid fit: the first component's points sit twice as far from its centroid.
    >>> f"{component_error(comps, truth, scale=False).rms:.6f}"  # sqrt((10 / 3) / 5)
    '0.816497'
    """
    P = _points(truth, "truth")
    dists = []
    count = 0
    for comp in components:
        nodes, pos = (comp.nodes, comp.positions) if hasattr(comp, "nodes") else comp
        nodes = np.asarray(nodes)
        if len(nodes) < 2:
            raise ValueError("a component needs at least two nodes to be aligned")
        if nodes.min() < 0 or nodes.max() >= len(P):
            raise ValueError(f"component nodes outside the truth's {len(P)} points")
        a = align(pos, P[nodes], scale=scale, rotation=rotation, reflection=reflection)
        dists.append(a.residuals)
        count += 1
    if not count:
        raise ValueError("no components to evaluate")
    dist = np.concatenate(dists)
    ms = float(np.mean(dist**2))
    return ComponentError(
        mean=float(dist.mean()),
        mean_squared=ms,
        rms=float(np.sqrt(ms)),
        distances=dist,
        n_points=len(dist),
        n_components=count,
    )


def rms(x: ArrayLike, axis: int | tuple[int, ...] | None = None) -> float | np.ndarray:
    """Root mean square.

    Parameters
    ----------
    x : array_like
        Values.
    axis : int or tuple of int, optional
        Axes to average over (default: all entries).

    Returns
    -------
    float or ndarray
        ``sqrt(mean(x^2))``.

    Examples
    --------
    >>> float(rms([3.0, 4.0])), rms([[3.0, 4.0], [0.0, 0.0]], axis=1).tolist()
    (3.5355339059327378, [3.5355339059327378, 0.0])
    """
    a = np.asarray(x, dtype=float)
    return np.sqrt(np.mean(a**2, axis=axis))


def rmse(estimate: ArrayLike, truth: ArrayLike) -> float:
    """RMS of the Euclidean row distances between two (n, d) arrays.

    For 1-D arrays, the RMS of the differences.

    Parameters
    ----------
    estimate, truth : array_like, shape (n, d) or (n,)
        Arrays of the same shape.

    Returns
    -------
    float
        ``sqrt(mean_i |estimate_i - truth_i|^2)``.

    Raises
    ------
    ValueError
        If the shapes differ.

    Examples
    --------
    >>> rmse([[0.0, 0.0], [1.0, 1.0]], [[3.0, 4.0], [1.0, 1.0]])  # distances 5 and 0
    3.5355339059327378
    """
    a, b = np.asarray(estimate, dtype=float), np.asarray(truth, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} vs {b.shape}")
    diff = a - b
    return float(np.sqrt(np.mean(diff**2) * (diff.shape[1] if diff.ndim == 2 else 1)))


def angle_difference(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """``a - b`` wrapped to ``[-pi, pi)``, for angle errors.

    Parameters
    ----------
    a, b : array_like
        Angles (rad), broadcast together.

    Returns
    -------
    ndarray
        The wrapped differences.

    Examples
    --------
    >>> f"{angle_difference(3.0, -3.0):.6f}"  # 6 rad is -0.283 rad the short way round
    '-0.283185'
    """
    return (
        np.mod(np.asarray(a, dtype=float) - np.asarray(b, dtype=float) + np.pi, 2 * np.pi) - np.pi
    )
