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
    rotation : (d, d) orthogonal (proper unless ``reflection=True`` allowed otherwise).
    translation : (d,)
    scale : positive scale (1.0 when not estimated).
    aligned : (n, d) the transformed source.
    residuals : (n,) Euclidean distances between ``aligned`` and the target.
    rms : weighted RMS of ``residuals``.
    reflected : ``det(rotation) < 0``.
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    aligned: np.ndarray
    residuals: np.ndarray
    rms: float
    reflected: bool

    def apply(self, points) -> np.ndarray:
        """Map further points of the source frame into the target frame."""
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
    source,
    target,
    *,
    scale: bool = True,
    rotation: bool = True,
    reflection: bool = False,
    weights=None,
) -> Alignment:
    """Least-squares similarity / rigid / translation(+scale) alignment of ``source`` onto
    ``target`` (both (n, d), rows corresponding), Umeyama's closed form.

    Raises ``ValueError`` for mismatched shapes, non-finite values, non-positive weights, or a
    scale that is undefined (all source points coincide, or a rotation-free fit whose best
    scale is not positive).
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
    mean : mean point distance after alignment over all component nodes (a node shared by two
        components counts once per component), the headline number of Kennedy et al. Table I.
    mean_squared : mean squared point distance.
    rms : ``sqrt(mean_squared)``.
    distances : (total,) the point distances, component after component.
    n_points : total points counted.
    n_components : components aligned.
    """

    mean: float
    mean_squared: float
    rms: float
    distances: np.ndarray
    n_points: int
    n_components: int


def component_error(
    components: Iterable,
    truth,
    *,
    scale: bool = True,
    rotation: bool = True,
    reflection: bool = False,
) -> ComponentError:
    """Kennedy et al.'s error measure (Sec. V-B): every rigid component's embedding is aligned
    to the ground truth on its own (Procrustes; a similarity by default, since bearings fix no
    scale), then point distances are pooled over the components.

    The paper says "mean squared distances" but reports millimetres; ``mean`` (the mean
    distance, in the truth's units) is the quantity with those units and the headline here,
    ``mean_squared`` and ``rms`` are given too.

    ``components``: objects with ``nodes`` (indices into ``truth``) and ``positions`` (rows
    aligned with ``nodes``), or ``(nodes, positions)`` pairs. Components of fewer than two
    points carry no shape and are rejected.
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
    return ComponentError(float(dist.mean()), ms, float(np.sqrt(ms)), dist, len(dist), count)


def rms(x, axis=None) -> float | np.ndarray:
    """Root mean square of ``x`` (over ``axis``; all entries by default)."""
    a = np.asarray(x, dtype=float)
    return np.sqrt(np.mean(a**2, axis=axis))


def rmse(estimate, truth) -> float:
    """RMS of the Euclidean row distances between two (n, d) arrays (or of the differences of
    two 1-D arrays)."""
    a, b = np.asarray(estimate, dtype=float), np.asarray(truth, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} vs {b.shape}")
    diff = a - b
    return float(np.sqrt(np.mean(diff**2) * (diff.shape[1] if diff.ndim == 2 else 1)))


def angle_difference(a, b) -> np.ndarray:
    """``a - b`` wrapped to ``[-pi, pi)``, for angle errors."""
    return (
        np.mod(np.asarray(a, dtype=float) - np.asarray(b, dtype=float) + np.pi, 2 * np.pi) - np.pi
    )
