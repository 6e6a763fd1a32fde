"""Cooperative self-localization from subtended landmark angles and inter-agent distances
(Shames, Fidan, Anderson, Hmam, "Cooperative self-localization of mobile agents", IEEE TAES
2011, Sec. III-V, VII; the temporal use of Sec. I).

Each agent measures the angle ``lambda_i`` subtended at it by two landmarks at known positions
(the difference of its bearings to them, so no heading reference is needed) and the agents
measure their distances to each other. Contents:

* :func:`subtended_circle` - the locus of an agent that sees two landmarks under ``lambda``: an
  arc of a circle through both landmarks (Sec. III) and only the arc on the side known a priori
  (Remark 1).
* :func:`two_landmark_solutions` - three agents, two landmarks (Problem 1, Theorem 4,
  Algorithm 1): every real solution exactly (at most 12), with multiplicities, the ``"none"``
  and ``"infinite"`` cases, per-solution sensitivity, and the disambiguation options of
  signed bearings (beyond the paper).
* :func:`triangle_on_circles` - the polynomial core: a rigid triangle of known shape with vertex
  ``i`` on circle ``i`` (the forward kinematics of a planar 3-RPR linkage; the paper's four-bar
  coupler curve intersected with the third circle). Also used by
  :mod:`teamloc.estimators.relpose` for the minimal relative-pose problem.
* :func:`localize_formation` - larger formations (Theorems 5 and 6, Sec. V-A extra landmarks,
  Sec. VIII-A noise): the minimum of the polynomial cost (18) (or a maximum-likelihood cost)
  started from the exact solutions of minimal subsets.
* Sensitivity (Sec. VII): :func:`measurement_jacobian` (``J_F``, eq. 15),
  :func:`jacobian_min_singular_value`, :func:`singular_geometry_determinant` (eq. 16),
  :func:`predicted_position_rms` (eq. 5) and :func:`sensitivity_map` (Fig. 9).
* :func:`track_branches` - temporal disambiguation: follow the finite solution sets over time
  and keep the branch consistent with continuity and odometry (Sec. I and its footnote 1).

Conventions: world frame x/y, metres, radians, rotations counter-clockwise.
Landmarks are numbered 0 and 1 (the paper's ``L_1`` and ``L_2``); agents 0, 1, 2 (the paper's
``T_1``, ``T_2``, ``T_3``); ``distances = [d01, d02, d12]``. ``side = +1`` means the agents are
to the left of the directed line from landmark 0 to landmark 1, ``-1`` to the right. A signed
subtended angle is ``wrap(bearing to landmark 1 - bearing to landmark 0)`` in ``(-pi, pi)``;
it is positive exactly when the agent is on side +1.

The paper states the geometry in a frame with the landmarks at ``(0, 1)`` and ``(0, -1)`` and
the circle centres ``A_i = (cot lambda_i, 0)`` on the x-axis (the perpendicular bisector). This
module uses the same *canonical frame*, scaled by half the landmark separation ``h``: origin at
the midpoint, x along the left normal of landmark 0 -> landmark 1 (side +1 is ``x > 0``), y from
landmark 1 to landmark 0. It is a rotation of the world frame (right-handed), so triangle
orientations are the same in both.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numba import njit
from numpy.typing import ArrayLike

from teamloc.estimators.graphs import (
    as_float_array,
    shown,
    validate_count,
    validate_edges,
    validate_number,
)
from teamloc.geometry import rot2, wrap_angle

__all__ = [
    "FormationResult",
    "SubtendedCircle",
    "TrackResult",
    "TrianglePlacements",
    "TwoLandmarkResult",
    "jacobian_min_singular_value",
    "localize_formation",
    "measurement_jacobian",
    "orientation_from_bearings",
    "predicted_position_rms",
    "relative_bearings_from_azimuths",
    "sensitivity_map",
    "signed_subtended_angles",
    "singular_geometry_determinant",
    "subtended_angles",
    "subtended_circle",
    "track_branches",
    "triangle_on_circles",
    "two_landmark_solutions",
]

_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------------
# small helpers and validation
# --------------------------------------------------------------------------------------------


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _perp(v: np.ndarray) -> np.ndarray:
    """Rotate by +90 degrees."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _finite(name: str, x, shape: tuple | None = None) -> np.ndarray:
    arr = as_float_array(x, name)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


# Largest coordinate [m] of an agent, landmark or grid point: the Jacobians square them, and
# at 1e308 the SVD got infinities and did not converge (LinAlgError, found by the fuzz tests).
MAX_COORDINATE = 1e9


def _check_coordinates(name: str, arr: np.ndarray) -> np.ndarray:
    if arr.size and np.abs(arr).max() > MAX_COORDINATE:
        big = float(np.abs(arr).max())
        raise ValueError(f"{name}: coordinates at most {MAX_COORDINATE:g} m, got {big:g}")
    return arr


def _check_landmarks(landmarks, count: int | None = 2) -> np.ndarray:
    L = _check_coordinates("landmarks", _finite("landmarks", landmarks))
    if L.ndim != 2 or L.shape[1] != 2 or (count is not None and L.shape[0] != count):
        want = f"({count}, 2)" if count is not None else "(m, 2)"
        raise ValueError(f"landmarks must have shape {want}, got {L.shape}")
    scale = max(1.0, float(np.abs(L).max()))
    for i, j in itertools.combinations(range(L.shape[0]), 2):
        if np.linalg.norm(L[i] - L[j]) <= 1e-12 * scale:
            raise ValueError(f"landmarks {i} and {j} coincide at {L[i].tolist()}")
    return L


def _check_subtended(subtended, n: int | None = 3, name: str = "subtended") -> np.ndarray:
    lam = _finite(name, subtended)
    if lam.ndim != 1 or (n is not None and lam.shape[0] != n):
        raise ValueError(f"{name} must have shape ({n},), got {lam.shape}")
    bad = np.flatnonzero((lam <= 0.0) | (lam >= math.pi))
    if bad.size:
        raise ValueError(
            f"{name} must lie in the open interval (0, pi); entries {bad.tolist()} are "
            f"{lam[bad].tolist()}"
        )
    # So close to 0 (5e-324) that the circle's 1 / sin(lambda) overflows: the solver then
    # computed with infinities and failed with an IndexError (found by the fuzz tests).
    with np.errstate(over="ignore", divide="ignore"):
        bad = np.flatnonzero(~np.isfinite(1.0 / np.sin(lam)))
    if bad.size:
        raise ValueError(
            f"{name} must lie in (0, pi) with a finite 1/sin; entries {bad.tolist()} are "
            f"{lam[bad].tolist()}"
        )
    return lam


def _check_side(side, n: int) -> np.ndarray:
    s = np.asarray(side)
    if s.ndim == 0:
        s = np.full(n, s)
    if s.shape != (n,):
        raise ValueError(f"side must be +1, -1 or an array of {n} of them, got shape {s.shape}")
    if not np.all((s == 1) | (s == -1)):
        raise ValueError(f"side entries must be +1 or -1, got {s.tolist()}")
    return s.astype(float)


@dataclass(frozen=True)
class _Frame:
    """The canonical frame of a landmark pair (module docstring): X = (T - mid) . [n, -u] / h."""

    mid: np.ndarray
    axes: np.ndarray  # rows: canonical x and y axes in world coordinates
    h: float

    @classmethod
    def of(cls, l0: np.ndarray, l1: np.ndarray) -> _Frame:
        d = l1 - l0
        h = 0.5 * float(np.hypot(d[0], d[1]))
        u = d / (2.0 * h)
        n = np.array([-u[1], u[0]])
        return cls(0.5 * (l0 + l1), np.stack([n, -u]), h)

    def to_canonical(self, p: np.ndarray) -> np.ndarray:
        return (p - self.mid) @ self.axes.T / self.h

    def to_world(self, x: np.ndarray) -> np.ndarray:
        return self.mid + self.h * (x @ self.axes)


# --------------------------------------------------------------------------------------------
# part 1: the circle (and arc) of an agent that sees two landmarks under a given angle
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SubtendedCircle:
    """Locus of the points that see landmarks 0 and 1 under the angle ``lambda`` (Sec. III).

    Attributes
    ----------
    centre
        (..., 2) circle centres, on the perpendicular bisector of the landmarks at signed
        distance ``side * h * cot(lambda)`` along the left normal (``h`` = half the separation;
        the paper's ``A_i = (d / (2 tan lambda_i), 0)``).
    radius
        (...) ``h / sin(lambda)`` (the paper's ``R_i = d / (2 sin lambda_i)``).
    arc_start, arc_end
        (...) world-frame angles, seen from the centre, of the ends of the
        valid arc (Remark 1): the arc runs counter-clockwise from ``arc_start`` to ``arc_end``
        and excludes the landmarks themselves. The rest of the circle sees the landmarks under
        ``pi - lambda``.
    side
        (...) +1 or -1, as given.
    """

    centre: np.ndarray
    radius: np.ndarray
    arc_start: np.ndarray
    arc_end: np.ndarray
    side: np.ndarray

    def on_valid_arc(self, points: ArrayLike, tol: float = 0.0) -> np.ndarray:
        """Whether points lie strictly on the valid side of the landmark line.

        Points on the circle then lie on the valid arc.

        Parameters
        ----------
        points : array_like, shape (..., 2)
            World positions.
        tol : float, optional
            Margin in metres (a finite number ``>= 0``): points closer than this to an arc end
            count as off the arc.

        Returns
        -------
        ndarray of bool
            One entry per point (broadcast against the circles).

        Raises
        ------
        ValueError
            If ``tol`` is not a finite number ``>= 0``.

        Examples
        --------
        >>> c = subtended_circle(np.pi / 2, [[0.0, 1.0], [0.0, -1.0]], side=1)
        >>> c.on_valid_arc([[1.0, 0.0], [-1.0, 0.0]]).tolist()
        [True, False]
        """
        tol = validate_number(tol, "tol", at_least=0.0)
        p = as_float_array(points, "points")
        ang = np.arctan2(p[..., 1] - self.centre[..., 1], p[..., 0] - self.centre[..., 0])
        span = (self.arc_end - self.arc_start) % _TWO_PI
        rel = (ang - self.arc_start) % _TWO_PI
        margin = tol / self.radius
        return (rel > margin) & (rel < span - margin)


def subtended_circle(
    subtended: float | ArrayLike, landmarks: ArrayLike, side: int | ArrayLike = 1
) -> SubtendedCircle:
    """The circle and valid arc of the points that see two landmarks under a given angle.

    Arbitrary landmark positions (Sec. III, Remark 1).

    Parameters
    ----------
    subtended : float or array_like
        Angles ``lambda`` in radians, in ``(0, pi)``.
    landmarks : array_like, shape (2, 2)
        World positions of landmarks 0 and 1.
    side : {1, -1} or array_like, optional
        +1: left of the directed line landmark 0 -> landmark 1; -1: right. Broadcast against
        ``subtended``.

    Returns
    -------
    SubtendedCircle
        Centres, radii and valid arcs, broadcast over ``subtended`` and ``side``.

    Raises
    ------
    ValueError
        If an angle is outside ``(0, pi)``, the landmarks coincide, or a side is not +1 / -1.

    Examples
    --------
    A right angle on the segment from (0, 1) to (0, -1): Thales' circle, the right half.

    >>> c = subtended_circle(np.pi / 2, [[0.0, 1.0], [0.0, -1.0]])
    >>> np.round(c.centre, 6).tolist(), float(c.radius)
    ([0.0, 0.0], 1.0)
    >>> f"{float(c.arc_start):.4f} {float(c.arc_end):.4f}"
    '-1.5708 1.5708'
    """
    lam = np.asarray(_finite("subtended", subtended))
    if np.any((lam <= 0.0) | (lam >= math.pi)):
        raise ValueError(f"subtended must lie in the open interval (0, pi), got {lam.tolist()}")
    L = _check_landmarks(landmarks)
    s = np.asarray(side)
    if not np.all((s == 1) | (s == -1)):
        raise ValueError(f"side must be +1 or -1, got {s.tolist()}")
    lam, s = np.broadcast_arrays(lam, s.astype(float))
    fr = _Frame.of(L[0], L[1])
    normal = fr.axes[0]
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        centre = fr.mid + (s * fr.h / np.tan(lam))[..., None] * normal
        radius = fr.h / np.sin(lam)
    if not (np.all(np.isfinite(centre)) and np.all(np.isfinite(radius))):
        # An angle of 5e-324 (or landmarks 1e308 apart): the circle overflows.
        raise ValueError(
            "subtended: an angle this close to 0 gives a circle beyond the float range"
        )
    ang0 = np.arctan2(L[0, 1] - centre[..., 1], L[0, 0] - centre[..., 0])
    ang1 = np.arctan2(L[1, 1] - centre[..., 1], L[1, 0] - centre[..., 0])
    # Counter-clockwise from landmark 1 to landmark 0 passes through the left side.
    start = np.where(s > 0, ang1, ang0)
    end = np.where(s > 0, ang0, ang1)
    return SubtendedCircle(centre=centre, radius=radius, arc_start=start, arc_end=end, side=s)


def subtended_angles(positions: ArrayLike, landmarks: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Unsigned subtended angles and sides of agents at known positions.

    Parameters
    ----------
    positions : array_like, shape (n, 2)
        Agent positions.
    landmarks : array_like, shape (2, 2)
        World positions of landmarks 0 and 1.

    Returns
    -------
    angles : ndarray, shape (n,)
        Angle at each agent between its directions to the landmarks, in ``[0, pi]``.
    sides : ndarray, shape (n,)
        +1 left of landmark 0 -> landmark 1, -1 right, 0 on the landmark line.

    Raises
    ------
    ValueError
        If the inputs are not finite (or beyond :data:`MAX_COORDINATE`) or the landmarks
        coincide.

    Examples
    --------
    >>> lam, side = subtended_angles([[1.0, 0.0], [-2.0, 0.0]], [[0.0, 1.0], [0.0, -1.0]])
    >>> np.round(lam, 6).tolist(), side.tolist()
    ([1.570796, 0.927295], [1.0, -1.0])
    """
    P = _finite("positions", positions)
    L = _check_landmarks(landmarks)
    a = L[0] - P
    b = L[1] - P
    signed = np.arctan2(_cross(a, b), np.sum(a * b, axis=-1))
    return np.abs(signed), np.sign(signed)


def signed_subtended_angles(
    azimuth_l0: ArrayLike, azimuth_l1: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Subtended angles and sides from body-frame azimuths of the two landmarks.

    The heading cancels in the difference; its sign is the side, which frees the solver from
    the paper's assumption that all agents are on one known side (they may straddle the line).

    Parameters
    ----------
    azimuth_l0, azimuth_l1 : array_like
        Body-frame azimuths (radians, counter-clockwise) of landmarks 0 and 1, per agent.

    Returns
    -------
    angles : ndarray
        Unsigned subtended angles in ``(0, pi)``.
    sides : ndarray
        +1 where the agent is left of landmark 0 -> landmark 1, -1 right.

    Raises
    ------
    ValueError
        If an agent is on the landmark line (angle 0 or pi) or an azimuth is not finite.

    Examples
    --------
    >>> lam, side = signed_subtended_angles([np.pi / 4, 0.1], [-np.pi / 4, 0.3])
    >>> np.round(lam, 6).tolist(), side.tolist()
    ([1.570796, 0.2], [-1.0, 1.0])
    """
    d = wrap_angle(_finite("azimuth_l1", azimuth_l1) - _finite("azimuth_l0", azimuth_l0))
    if np.any(np.abs(d) < 1e-15) or np.any(np.abs(np.abs(d) - math.pi) < 1e-15):
        raise ValueError("an agent is on the line through the landmarks (angle 0 or pi)")
    return np.abs(d), np.sign(d)


def orientation_from_bearings(azimuth_0to1: float, azimuth_0to2: float) -> int:
    """Orientation of the agent triangle (0, 1, 2) from agent 0's azimuths to agents 1 and 2.

    Pass it to :func:`two_landmark_solutions` to remove the mirror family.

    Parameters
    ----------
    azimuth_0to1, azimuth_0to2 : float
        Agent 0's body-frame azimuths (radians) of agents 1 and 2.

    Returns
    -------
    int
        +1 counter-clockwise (agent 2 is left of agent 1 as seen from agent 0), -1 clockwise.

    Raises
    ------
    ValueError
        If an azimuth is not a finite number, or the agents are collinear as seen by agent 0.

    Examples
    --------
    >>> orientation_from_bearings(0.0, 0.5), orientation_from_bearings(0.0, -0.5)
    (1, -1)
    """
    a1 = validate_number(azimuth_0to1, "azimuth_0to1")
    a2 = validate_number(azimuth_0to2, "azimuth_0to2")
    d = float(wrap_angle(a2 - a1))
    if abs(d) < 1e-15 or abs(abs(d) - math.pi) < 1e-15:
        raise ValueError("agents are collinear as seen by agent 0: no orientation")
    return 1 if d > 0 else -1


def relative_bearings_from_azimuths(
    landmark_azimuths: ArrayLike, agent_azimuths: ArrayLike
) -> np.ndarray:
    """Heading-free inter-agent bearings, measured from each agent's bearing to landmark 0.

    Input for ``relative_bearings`` of :func:`two_landmark_solutions`.

    Parameters
    ----------
    landmark_azimuths : array_like, shape (3, 2)
        Body-frame azimuths of landmarks 0 and 1 seen by each agent.
    agent_azimuths : array_like, shape (3, 3)
        ``[i, j]``: agent i's body-frame azimuth of agent j (NaN where not seen; the diagonal
        is ignored).

    Returns
    -------
    ndarray, shape (3, 3)
        ``[i, j] = wrap(az(i -> agent j) - az(i -> landmark 0))``, NaN on the diagonal.

    Raises
    ------
    ValueError
        If the shapes are not (3, 2) and (3, 3), a landmark azimuth is not finite, or an agent
        azimuth is infinite.

    Examples
    --------
    >>> la = [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]
    >>> aa = [[np.nan, 1.0, 2.0], [0.5, np.nan, 1.5], [0.0, 0.2, np.nan]]
    >>> np.round(relative_bearings_from_azimuths(la, aa), 6).tolist()
    [[nan, 0.9, 1.9], [0.2, nan, 1.2], [-0.5, -0.3, nan]]
    """
    la = as_float_array(landmark_azimuths, "landmark_azimuths")
    aa = as_float_array(agent_azimuths, "agent_azimuths")
    if la.shape != (3, 2) or aa.shape != (3, 3):
        raise ValueError(
            f"landmark_azimuths must be (3, 2) and agent_azimuths (3, 3), got {la.shape}, "
            f"{aa.shape}"
        )
    if not np.all(np.isfinite(la)):
        raise ValueError("landmark_azimuths: must be finite (rad), got NaN or inf")
    if np.any(np.isinf(aa)):
        raise ValueError("agent_azimuths: must be finite or NaN (not seen), got inf")
    out = wrap_angle(aa - la[:, :1])
    np.fill_diagonal(out, np.nan)
    return out


# --------------------------------------------------------------------------------------------
# the polynomial core: a rigid triangle with each vertex on its own circle
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrianglePlacements:
    """All real placements of a rigid triangle with vertex ``i`` on circle ``i``.

    Attributes
    ----------
    points
        (k, 3, 2) vertex positions ``q + R(theta) platform_i``.
    poses
        (k, 3) ``(q_x, q_y, theta)``, theta in [-pi, pi).
    multiplicity
        (k,) how many roots of the univariate polynomial (counted with multiplicity,
        merged within ``root_tol``) give this placement.
    residual
        (k,) max over vertices of ``| |vertex - anchor| - radius |``.
    continuum
        True when the polynomial vanishes identically (a one-parameter family of
        placements; ``points`` is then empty).
    degree
        degree of the univariate polynomial (at most 6).
    """

    points: np.ndarray
    poses: np.ndarray
    multiplicity: np.ndarray
    residual: np.ndarray
    continuum: bool
    degree: int


def _triangle_polynomial(c, R, d12, d13, gamma, alpha0):
    """The degree-6 polynomial q (ascending in t) and the coefficients (5, 5) of T0 * (1 + t^2)
    (rows x, y) and of Nc, Ns, D (rows 2-4) for the back-substitution.

    T0 = c0 + R0 (rotated by alpha0) ((1 - t^2), 2t) / (1 + t^2) parametrises circle 0
    rationally. With e = unit(T1 - T0) and T2 - T0 = d13 R(gamma) e, the circle equations of
    vertices 1 and 2 are *linear* in e = (cos beta, sin beta):
        2 d12 (T0 - c1) . e = -(|T0 - c1|^2 + d12^2 - R1^2)
        2 d13 R(-gamma)(T0 - c2) . e = -(|T0 - c2|^2 + d13^2 - R2^2),
    whose coefficients, times (1 + t^2), are quadratics in t. Cramer's rule gives
    e = (Nc, Ns) / D and |e|^2 = 1 the degree-8 polynomial Nc^2 + Ns^2 - D^2, which always has
    the factor 1 + t^2 (the circular points): dividing it out leaves degree 6, the paper's
    "at most six intersections of the coupler curve with the third circle" (Lemma 1).
    """
    # Plain floats: the polynomials have 3 to 9 coefficients, far below numpy's break-even.
    ca, sa = math.cos(alpha0), math.sin(alpha0)
    c = c.tolist()
    r0, r1, r2 = float(R[0]), float(R[1]), float(R[2])
    ex = (ca, -2.0 * sa, -ca)
    ey = (sa, 2.0 * ca, -sa)
    px = (c[0][0] + r0 * ca, -2.0 * r0 * sa, c[0][0] - r0 * ca)
    py = (c[0][1] + r0 * sa, 2.0 * r0 * ca, c[0][1] - r0 * sa)
    u1x = (px[0] - c[1][0], px[1], px[2] - c[1][0])
    u1y = (py[0] - c[1][1], py[1], py[2] - c[1][1])
    vx = (px[0] - c[2][0], px[1], px[2] - c[2][0])
    vy = (py[0] - c[2][1], py[1], py[2] - c[2][1])
    cg, sg = math.cos(gamma), math.sin(gamma)
    u2x = tuple(cg * a + sg * b for a, b in zip(vx, vy, strict=True))
    u2y = tuple(-sg * a + cg * b for a, b in zip(vx, vy, strict=True))

    def rhs(j, dist):
        # -(|T0 - c_j|^2 + dist^2 - R_j^2) (1 + t^2), with |T0 - c_j|^2 (1 + t^2)
        # = |c0 - c_j|^2 w + 2 R0 (c0 - c_j) . E + R0^2 w since |E| = w.
        dx, dy = c[0][0] - c[j][0], c[0][1] - c[j][1]
        k = dx * dx + dy * dy + r0 * r0 + dist * dist - (r1 if j == 1 else r2) ** 2
        e = [2.0 * r0 * (dx * a + dy * b) for a, b in zip(ex, ey, strict=True)]
        return (-(k + e[0]), -e[1], -(k + e[2]))

    k1, k2 = rhs(1, d12), rhs(2, d13)
    m11 = tuple(2.0 * d12 * v for v in u1x)
    m12 = tuple(2.0 * d12 * v for v in u1y)
    m21 = tuple(2.0 * d13 * v for v in u2x)
    m22 = tuple(2.0 * d13 * v for v in u2y)

    def mul(a, b):
        out = [0.0] * (len(a) + len(b) - 1)
        for i, ai in enumerate(a):
            for j, bj in enumerate(b):
                out[i + j] += ai * bj
        return out

    def sub(a, b):
        return [x - y for x, y in zip(a, b, strict=True)]

    det = sub(mul(m11, m22), mul(m12, m21))
    nc = sub(mul(k1, m22), mul(m12, k2))
    ns = sub(mul(m11, k2), mul(m21, k1))
    full = [x + y - z for x, y, z in zip(mul(nc, nc), mul(ns, ns), mul(det, det), strict=True)]
    # Exact division by 1 + t^2: f_k = q_k + q_{k-2}.
    q = [full[0], full[1]]
    for k in range(2, 7):
        q.append(full[k] - q[k - 2])
    coef = np.zeros((5, 5))
    coef[0, :3], coef[1, :3] = px, py
    coef[2], coef[3], coef[4] = nc, ns, det
    return np.array(q), coef


def _polish_triangle(c, R, S, poses, iters: int = 2):
    """Damped Gauss-Newton on the three circle equations ``|T_i - c_i| = R_i`` in the pose
    (q, theta), batched; a step is kept only where it lowers the residual, so double roots
    (singular Jacobian) are not thrown away."""

    def place(ps):
        cs, sn = np.cos(ps[:, 2:]), np.sin(ps[:, 2:])
        tx = ps[:, :1] + cs * S[:, 0] - sn * S[:, 1]
        ty = ps[:, 1:2] + sn * S[:, 0] + cs * S[:, 1]
        dx, dy = tx - c[:, 0], ty - c[:, 1]
        dist = np.sqrt(dx * dx + dy * dy)
        return tx, ty, dx, dy, dist, dist - R

    tx, ty, dx, dy, dist, r = place(poses)
    eye = np.eye(3)
    # Roots from the companion matrix are usually exact to rounding already.
    if np.max(np.abs(r)) <= 1e-13 * (1.0 + np.max(R)):
        iters = 0
    for _ in range(iters):
        inv = 1.0 / np.maximum(dist, 1e-300)
        ux, uy = dx * inv, dy * inv
        jac = np.stack([ux, uy, uy * (tx - poses[:, :1]) - ux * (ty - poses[:, 1:2])], axis=-1)
        jtj = np.einsum("kvi,kvj->kij", jac, jac)
        jtr = np.einsum("kvi,kv->ki", jac, r)
        damp = 1e-12 * np.trace(jtj, axis1=1, axis2=2)[:, None, None] + 1e-300
        cand = poses - np.linalg.solve(jtj + damp * eye, jtr[..., None])[..., 0]
        out = place(cand)
        better = np.max(np.abs(out[5]), axis=1) < np.max(np.abs(r), axis=1)
        if not better.any():
            break
        b1 = better[:, None]
        poses = np.where(b1, cand, poses)
        tx, ty, dx, dy, dist, r = (
            np.where(b1, new, old) for new, old in zip(out, (tx, ty, dx, dy, dist, r), strict=True)
        )
    poses[:, 2] = wrap_angle(poses[:, 2])
    return poses, np.stack([tx, ty], axis=-1), np.max(np.abs(r), axis=1)


def _merge(flat: np.ndarray, mult: np.ndarray, tol: float):
    """Group rows of ``flat`` (k, m) closer than ``tol`` (max-abs) to an earlier row. Returns
    the index of each group's first row, the group means (the two halves of a numerically
    split double root err in opposite directions, so their mean is far more accurate than
    either), the summed multiplicities and each row's group number."""
    close = np.max(np.abs(flat[:, None] - flat[None]), axis=-1) <= tol
    first = np.argmax(close, axis=1)
    lead = np.flatnonzero(first == np.arange(len(flat)))
    sums = np.zeros_like(flat)
    np.add.at(sums, first, flat * mult[:, None])
    tot = np.bincount(first, weights=mult, minlength=len(flat))
    group = np.searchsorted(lead, first)
    return lead, sums[lead] / tot[lead, None], tot[lead].astype(int), group


def triangle_on_circles(
    anchors: ArrayLike,
    radii: ArrayLike,
    platform: ArrayLike,
    *,
    alpha0: float | None = None,
    root_tol: float = 1e-6,
) -> TrianglePlacements:
    """Every real placement of a rigid triangle with vertex ``i`` on circle ``i``.

    The triangle ``platform`` is moved by a rotation and a translation (no reflection). This
    is Problem 1 with the triangle's chirality fixed: the paper's coupler curve (four-bar
    ``A_0 A_1 T_1 T_0`` with coupler point ``T_2``) intersected with the circle of ``T_2``
    (Sec. IV, eq. 1; the extracted equation (1) is garbled, so the elimination is re-derived in
    :func:`_triangle_polynomial`). The univariate polynomial has degree at most 6; its real
    roots are back-substituted exactly (vertices 1 and 2 from equations linear in them) and
    polished by Gauss-Newton.

    Parameters
    ----------
    anchors : array_like, shape (3, 2)
        Circle centres.
    radii : array_like, shape (3,)
        Circle radii, non-negative.
    platform : array_like, shape (3, 2)
        The triangle's vertices in its own frame.
    alpha0 : float, optional
        The direction (from its centre, a finite angle) on circle 0 parametrised by ``t = 0``;
        the point
        ``t = infinity`` (direction ``alpha0 + pi``) is not representable, so pass a direction
        whose opposite cannot be a solution (the landmark solver passes the middle of the
        valid arc). ``None`` picks 0 and rotates if the leading coefficient vanishes.
    root_tol : float, optional
        A finite number ``> 0``. Roots whose imaginary part is below this (as an angle on
        circle 0) count as real; placements closer than ``root_tol`` times the problem's size
        are merged and their
        count reported as the multiplicity (a tangency of the coupler curve and the circle is
        a double root; near-real conjugate pairs are nearly tangent real ones).

    Returns
    -------
    TrianglePlacements
        Vertex positions and poses ``(q_x, q_y, theta)`` of every placement.

    Raises
    ------
    ValueError
        If an input is not finite or of the wrong shape, a radius is negative, platform
        vertex 0 coincides with another vertex, ``alpha0`` is not finite or ``root_tol`` is not
        a finite number ``> 0``.

    Examples
    --------
    A triangle placed at ``q = (0.5, -0.2)``, ``theta = 0.4`` is among the solutions of the
    circles through its vertices:

    >>> S = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    >>> T = np.array([0.5, -0.2]) + S @ rot2(0.4).T
    >>> anchors = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
    >>> sol = triangle_on_circles(anchors, np.linalg.norm(T - anchors, axis=1), S)
    >>> sol.degree, len(sol.poses), bool(sol.residual.max() < 1e-9)
    (6, 4, True)
    >>> [0.5, -0.2, 0.4] in np.round(sol.poses, 6).tolist()
    True
    """
    c = _finite("anchors", anchors, (3, 2))
    R = _finite("radii", radii, (3,))
    S = _finite("platform", platform, (3, 2))
    if np.any(R < 0):
        raise ValueError(f"radii must be non-negative, got {R.tolist()}")
    alpha0 = None if alpha0 is None else validate_number(alpha0, "alpha0")
    root_tol = validate_number(root_tol, "root_tol", above=0.0)
    scale = max(float(np.abs(S - S[0]).max()), float(R.max()), float(np.abs(c).max()), 1e-300)
    if min(np.hypot(*(S[1] - S[0])), np.hypot(*(S[2] - S[0]))) <= 1e-12 * scale:
        raise ValueError("platform vertex 0 coincides with another vertex")
    return _solve_triangle(c, R, S, alpha0, root_tol)


def _fit_pose(S: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Least-squares rotation and translation taking the platform S (3, 2) onto T (k, 3, 2)."""
    sc = S - S.mean(0)
    tc = T - T.mean(1, keepdims=True)
    theta = np.arctan2(np.sum(_cross(sc, tc), -1), np.sum(sc * tc, axis=(-1, -2)))
    q = T.mean(1) - np.einsum("kij,j->ki", rot2(theta), S.mean(0))
    return np.column_stack([q, theta])


def _no_placements(continuum: bool, degree: int) -> TrianglePlacements:
    return TrianglePlacements(
        points=np.zeros((0, 3, 2)),
        poses=np.zeros((0, 3)),
        multiplicity=np.zeros(0, int),
        residual=np.zeros(0),
        continuum=continuum,
        degree=degree,
    )


def _solve_triangle(c, R, S, alpha0, root_tol) -> TrianglePlacements:
    """:func:`triangle_on_circles` without input validation."""
    e1, e2 = S[1] - S[0], S[2] - S[0]
    d12, d13 = math.hypot(e1[0], e1[1]), math.hypot(e2[0], e2[1])
    scale = max(float(np.abs(S - S[0]).max()), float(R.max()), float(np.abs(c).max()), 1e-300)
    gamma = math.atan2(e1[0] * e2[1] - e1[1] * e2[0], e1[0] * e2[0] + e1[1] * e2[1])
    base = math.atan2(e1[1], e1[0])
    tries = [alpha0] if alpha0 is not None else [0.0, 1.0, 2.5]
    for a0 in tries:
        q, coef = _triangle_polynomial(c, R, d12, d13, gamma, a0)
        if not np.all(np.isfinite(q)):
            # Sizes near 1e308 m overflow the degree-6 coefficients; the NaNs then left no
            # leading coefficient (IndexError, found by the fuzz tests).
            raise ValueError(f"anchors, radii, platform: too large (scale {scale:g} m) to place")
        size = float(np.sum(np.abs(coef[2:]).max(1) ** 2))
        qmax = float(np.abs(q).max())
        if size == 0.0 or qmax <= 1e-13 * size:
            return _no_placements(continuum=True, degree=0)
        if alpha0 is not None or abs(q[6]) > 1e-9 * qmax:
            break
    nz = np.flatnonzero(np.abs(q) > 1e-14 * qmax)
    degree = int(nz[-1])
    if degree > 0:
        # Roots as eigenvalues of the companion matrix (what numpy.roots does, without its
        # checks); a vanishing constant term is a root at 0 like any other.
        comp = np.eye(degree, k=-1)
        comp[0] = -q[degree - 1 :: -1] / q[degree]
        roots = np.linalg.eigvals(comp)
    else:
        roots = np.zeros(0, complex)
    # Near-real roots: the imaginary part, as an angle on circle 0 (d alpha = 2 dt / (1 + t^2)).
    near = 2.0 * np.abs(roots.imag) / (1.0 + np.abs(roots) ** 2) <= root_tol
    t = np.sort(roots.real[near])
    if t.size == 0:
        return _no_placements(continuum=False, degree=degree)
    vals = coef @ (t[None, :] ** np.arange(5)[:, None])
    T0 = vals[:2].T / (1.0 + t**2)[:, None]
    e = vals[2:4].T * np.sign(vals[4])[:, None]
    e /= np.maximum(np.hypot(e[:, 0], e[:, 1]), 1e-300)[:, None]
    theta = np.arctan2(e[:, 1], e[:, 0]) - base
    cs, sn = np.cos(theta), np.sin(theta)
    q0 = T0 - np.column_stack([cs * S[0, 0] - sn * S[0, 1], sn * S[0, 0] + cs * S[0, 1]])
    poses, T, res = _polish_triangle(c, R, S, np.column_stack([q0, theta]))
    mult = np.ones(len(T), int)
    # Repeated roots (and near-real conjugate pairs) land on one placement: merge them. Roots
    # far apart on circle 0 give distinct placements, so only close ones need the test.
    if len(t) > 1 and np.min(np.diff(2.0 * np.arctan(t))) < 1e-3:
        lead, mean, mult, _ = _merge(T.reshape(len(T), 6), mult, root_tol * scale)
        if len(lead) < len(T):
            # Re-fit the pose of averaged placements (rigid fit of the platform).
            T = mean.reshape(-1, 3, 2)
            poses = _fit_pose(S, T)
            res = np.max(np.abs(np.sqrt(np.sum((T - c) ** 2, -1)) - R), axis=1)
    return TrianglePlacements(
        points=T, poses=poses, multiplicity=mult, residual=res, continuum=False, degree=degree
    )


# --------------------------------------------------------------------------------------------
# part 2 and 3: three agents, two landmarks
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Circles:
    centre: np.ndarray
    radius: np.ndarray


@dataclass(frozen=True)
class TwoLandmarkResult:
    """All localization solutions of three agents from two landmarks (Problem 1).

    Attributes
    ----------
    status
        ``"ok"`` (finite set, ``k >= 1``), ``"none"`` (no real configuration on the valid
        arcs: e.g. distances that violate the triangle inequality, Remark 3) or ``"infinite"``
        (agents and landmarks on one circle: a continuum, Fig. 5(b); no point of it is
        returned).
    solutions
        (k, 3, 2) agent positions, world frame. Without ``orientation`` they come in
        mirror pairs about the landmarks' perpendicular bisector (Theorem 6).
    multiplicity
        (k,) root multiplicity (2 at a tangency of the coupler curve and the third
        circle, i.e. a double solution where ``J_F`` is singular; merged within ``root_tol``).
    sensitivity
        (k,) spectral norm of d(positions) / d(lambda_0..2, d01, d02, d12) in metres
        per radian-or-metre (``1 / sigma_min`` of the Jacobian; ``inf`` at singular geometry).
        The first-order position error of a noisy solution is at most this times the
        measurement error norm.
    residual
        (k,) max equation misfit in metres after polishing (0 up to rounding; larger for
        near-double roots of noisy data, which may not be exactly real).
    mirror_index
        (k,) index of each solution's mirror image in ``solutions`` (-1 if absent,
        e.g. removed by ``orientation`` or bearings).
    orientation
        (k,) +1 where the triangle (0, 1, 2) is counter-clockwise, -1 clockwise.
    bearing_residual
        (k,) RMS misfit (radians) of the inter-agent bearings when given, else
        None; solutions are then sorted by it.
    centres, radii
        the three circles (world frame), as :func:`subtended_circle`.
    continuum_radius
        the common circle's radius when ``status == "infinite"``, else None
        (its centre is ``centres[0]``).
    message
        human-readable reason for ``"none"`` / ``"infinite"``.
    """

    status: str
    solutions: np.ndarray
    multiplicity: np.ndarray
    sensitivity: np.ndarray
    residual: np.ndarray
    mirror_index: np.ndarray
    orientation: np.ndarray
    bearing_residual: np.ndarray | None
    centres: np.ndarray
    radii: np.ndarray
    continuum_radius: float | None
    message: str


@functools.lru_cache(maxsize=32)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.triu_indices(n, 1)
    i.flags.writeable = False
    j.flags.writeable = False
    return i, j


def _jacobian_natural(P: np.ndarray, L: np.ndarray) -> np.ndarray:
    """d(lambda_i, d_ij) / d(positions) for a batch (B, n, 2): rows lambda_0..n-1 then the
    distances in lexicographic pair order (01, 02, 12 for n = 3); columns node-major
    (x0, y0, x1, ...)."""
    B, n, _ = P.shape
    a = L[0] - P
    b = L[1] - P
    na = a[..., 0] ** 2 + a[..., 1] ** 2
    nb = b[..., 0] ** 2 + b[..., 1] ** 2
    # Gradient of the signed angle is perp(a)/|a|^2 - perp(b)/|b|^2; lambda = |signed angle|.
    sign = np.where(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0] >= 0, 1.0, -1.0)
    pi, pj = _pairs(n)
    m = len(pi)
    J = np.zeros((B, n + m, n, 2))
    idx = np.arange(n)
    J[:, idx, idx, 0] = sign * (b[..., 1] / nb - a[..., 1] / na)
    J[:, idx, idx, 1] = sign * (a[..., 0] / na - b[..., 0] / nb)
    diff = P[:, pi] - P[:, pj]
    u = diff / np.maximum(np.sqrt(np.sum(diff * diff, -1)), 1e-300)[..., None]
    rows = n + np.arange(m)
    J[:, rows, pi] = u
    J[:, rows, pj] = -u
    return J.reshape(B, n + m, 2 * n)


def _none_result(
    status: str,
    circ: _Circles,
    message: str,
    continuum_radius: float | None = None,
) -> TwoLandmarkResult:
    """A result without solutions (``"none"`` or ``"infinite"``), circles still reported."""
    z = np.zeros(0)
    return TwoLandmarkResult(
        status=status,
        solutions=np.zeros((0, 3, 2)),
        multiplicity=np.zeros(0, int),
        sensitivity=z,
        residual=z,
        mirror_index=np.zeros(0, int),
        orientation=np.zeros(0, int),
        bearing_residual=None,
        centres=circ.centre,
        radii=circ.radius,
        continuum_radius=continuum_radius,
        message=message,
    )


def _check_two_landmark_input(subtended, distances, landmarks, side, orientation, bearings):
    """Validated ``(lambda, distances, landmarks, sides, relative bearings or None)``."""
    lam = _check_subtended(subtended)
    dist = _finite("distances", distances, (3,))
    if np.any(dist <= 0):
        raise ValueError(f"distances must be positive, got {dist.tolist()}")
    L = _check_landmarks(landmarks)
    sides = _check_side(side, 3)
    if orientation is not None and orientation not in (-1, 1):
        raise ValueError(f"orientation must be +1, -1 or None, got {shown(orientation)}")
    rb = None
    if bearings is not None:
        rb = as_float_array(bearings, "relative_bearings")
        if rb.shape != (3, 3):
            raise ValueError(f"relative_bearings must have shape (3, 3), got {rb.shape}")
        if np.any(np.isinf(rb)):
            raise ValueError("relative_bearings must be finite or NaN (not measured)")
    return lam, dist, L, sides, rb


def _one_circle_result(
    circ: _Circles, R: np.ndarray, d12: float, cos_g: float, tol: float
) -> TwoLandmarkResult:
    """All three agents on one circle through both landmarks: the triangle can slide along it
    iff it is inscribed in a circle of that radius (Fig. 5(b)), else there is no solution."""
    sin_g = math.sqrt(max(0.0, 1.0 - cos_g**2))
    circum = d12 / (2.0 * sin_g) if sin_g > 0 else math.inf
    if abs(circum - R[0]) <= max(tol, 1e-7) * R[0]:
        return _none_result(
            "infinite",
            circ,
            "all agents lie on one circle through both landmarks: a continuum of solutions",
            float(circ.radius[0]),
        )
    return _none_result(
        "none",
        circ,
        "all three circles coincide but the triangle's circumradius differs from theirs",
    )


@dataclass(frozen=True)
class _Placed:
    """Solutions of :func:`two_landmark_solutions` being assembled (fields as in the result)."""

    points: np.ndarray
    multiplicity: np.ndarray
    residual: np.ndarray
    orientation: np.ndarray
    mirror: np.ndarray
    bearing_residual: np.ndarray | None = None


def _with_mirror_family(
    X: np.ndarray,
    mult: np.ndarray,
    res: np.ndarray,
    orientation: int | None,
    gamma: float,
    root_tol: float,
) -> _Placed:
    """The counter-clockwise solutions ``X`` (canonical frame) and, unless ``orientation``
    picks one family, their reflections in the line of centres (the clockwise family)."""
    k = len(X)
    fam = np.ones(k, int)
    mirror = np.full(k, -1)
    flip = np.array([1.0, -1.0])
    if orientation == -1:
        X, fam = X * flip, -fam
    elif orientation is None:
        X = np.concatenate([X, X * flip])
        mult = np.concatenate([mult, mult])
        res = np.concatenate([res, res])
        fam = np.concatenate([fam, -fam])
        mirror = np.concatenate([np.arange(k) + k, np.arange(k)])
        if min(gamma, math.pi - gamma) < math.sqrt(root_tol):
            # Both chiralities of a collinear triangle give the same placements: merge them.
            lead, mean, mult, group = _merge(
                X.reshape(2 * k, 6), mult, root_tol * (1.0 + np.abs(X).max())
            )
            X, res, fam = mean.reshape(-1, 3, 2), res[lead], fam[lead]
            mirror = group[mirror[lead]]
    return _Placed(points=X, multiplicity=mult, residual=res, orientation=fam, mirror=mirror)


def _bearing_misfit(P: np.ndarray, L: np.ndarray, rb: np.ndarray) -> np.ndarray | None:
    """RMS misfit (rad) of each solution (k, 3, 2) to the measured heading-free bearings, or
    None when none is measured."""
    i, j = np.nonzero(np.isfinite(rb) & ~np.eye(3, dtype=bool))
    if not i.size:
        return None
    to_j = P[:, j] - P[:, i]
    to_l0 = L[0] - P[:, i]
    pred = np.arctan2(_cross(to_l0, to_j), np.sum(to_l0 * to_j, -1))
    return np.sqrt(np.mean(wrap_angle(pred - rb[i, j]) ** 2, axis=1))


def _keep_by_bearings(sol: _Placed, bres: np.ndarray, bearing_tol: float) -> _Placed | None:
    """The solutions within ``bearing_tol`` of the bearings, best first (None if none)."""
    order = np.argsort(bres, kind="stable")
    order = order[bres[order] <= bearing_tol]
    if len(order) == 0:
        return None
    inv = np.full(len(sol.points) + 1, -1)
    inv[order] = np.arange(len(order))
    return _Placed(
        points=sol.points[order],
        multiplicity=sol.multiplicity[order],
        residual=sol.residual[order],
        orientation=sol.orientation[order],
        mirror=inv[sol.mirror[order]],
        bearing_residual=bres[order],
    )


def _two_landmark_result(sol: _Placed, L: np.ndarray, circ: _Circles) -> TwoLandmarkResult:
    """The ``"ok"`` result, with each solution's sensitivity ``1 / sigma_min(J)``."""
    sv = np.linalg.svd(_jacobian_natural(sol.points, L), compute_uv=False)
    smin = sv[:, -1]
    with np.errstate(divide="ignore"):
        sens = np.where(smin > 1e-14 * sv[:, 0], 1.0 / smin, np.inf)
    return TwoLandmarkResult(
        status="ok",
        solutions=sol.points,
        multiplicity=sol.multiplicity,
        sensitivity=sens,
        residual=sol.residual,
        mirror_index=sol.mirror,
        orientation=sol.orientation,
        bearing_residual=sol.bearing_residual,
        centres=circ.centre,
        radii=circ.radius,
        continuum_radius=None,
        message="",
    )


def two_landmark_solutions(
    subtended: ArrayLike,
    distances: ArrayLike,
    landmarks: ArrayLike,
    side: int | ArrayLike = 1,
    *,
    orientation: int | None = None,
    relative_bearings: ArrayLike | None = None,
    bearing_tol: float = 0.05,
    root_tol: float = 1e-6,
    tol: float = 1e-9,
) -> TwoLandmarkResult:
    """Every real localization of three agents from two landmarks (Problem 1, Theorem 4).

    The data are the angles each agent subtends with the two landmarks and the agents' three
    mutual distances (Algorithm 1).

    Parameters
    ----------
    subtended : array_like, shape (3,)
        Angles ``lambda_i`` in ``(0, pi)`` (radians) at agents 0, 1, 2.
    distances : array_like, shape (3,)
        ``[d01, d02, d12]`` in metres, positive.
    landmarks : array_like, shape (2, 2)
        World positions of landmarks 0 and 1.
    side : {1, -1} or array_like of shape (3,), optional
        +1 (left of the directed line landmark 0 -> landmark 1) or -1, or per-agent sides
        (from signed bearings, :func:`signed_subtended_angles`; the paper assumes one known
        side for all, Remark 1).
    orientation : {1, -1}, optional
        The orientation of the triangle (0, 1, 2) (e.g. :func:`orientation_from_bearings`).
        Keeps only that family, removing the mirror family.
    relative_bearings : array_like, shape (3, 3), optional
        Heading-free inter-agent bearings ``wrap(az(i -> j) - az(i -> landmark 0))`` (NaN
        where not measured; :func:`relative_bearings_from_azimuths`). Solutions whose RMS
        misfit exceeds ``bearing_tol`` are dropped and the rest sorted by misfit.
    bearing_tol : float, optional
        Largest RMS bearing misfit (radians) of a kept solution, a finite number ``>= 0``.
    root_tol : float, optional
        Roots of the univariate polynomial closer than this (radians of agent 0's angle on its
        circle, near-real complex pairs included) are one solution with their multiplicity;
        a finite number ``> 0``.
    tol : float, optional
        Relative tolerance of the degeneracy tests (triangle inequality, co-circularity), a
        finite number ``>= 0``.

    Returns
    -------
    TwoLandmarkResult
        ``status`` ``"ok"`` with the solutions, or ``"none"`` / ``"infinite"`` with a message.

    Raises
    ------
    ValueError
        If an angle is outside ``(0, pi)``, a distance is not positive, the landmarks coincide,
        ``side`` or ``orientation`` is not +1 / -1, ``relative_bearings`` is not (3, 3), or
        ``bearing_tol``, ``root_tol`` or ``tol`` is NaN, infinite or out of its range (one
        line naming it).

    Notes
    -----
    In the canonical frame (module docstring) agent i lies on the circle
    ``x^2 + y^2 - 2 a_i x - 1 = 0`` with ``a_i = side_i cot(lambda_i)`` through both
    landmarks. The triangle of agents has a known shape; for the counter-clockwise chirality,
    :func:`triangle_on_circles` parametrises agent 0's circle rationally with ``t = 0`` at the
    middle of its valid arc (so the unrepresentable ``t = infinity`` is the middle of the
    invalid arc), gets agents 1 and 2 from equations linear in them and all real roots of the
    degree-6 univariate polynomial. The clockwise family is exactly the reflection of the
    first in the line of centres (the perpendicular bisector; it maps every circle and every
    valid arc to itself): this is the paper's mirror coupler curve ``K'_C``, hence at most
    2 x 6 = 12 solutions. Only points on the valid arcs are kept (Remark 1).

    Degenerate cases: distances violating the triangle inequality give ``"none"`` (Remark 3);
    three coincident circles (all agents co-circular with the landmarks, Fig. 5(b)) give
    ``"infinite"`` when the triangle's circumradius equals the circle's, else ``"none"``. With
    collinear agents both chiralities coincide and every solution is reported with
    multiplicity 2 (the configuration is singular).

    On signed bearings (beyond the paper): the sign of a subtended angle fixes an agent's side
    of the landmark line, so agents may straddle it (``side`` per agent). It does *not* remove
    the mirror family: the reflection in the perpendicular bisector swaps the landmarks and
    keeps every signed subtended angle. What removes it is the orientation of the agent
    triangle, which one signed inter-agent bearing pair gives (``orientation``), or the
    heading-free inter-agent bearings (``relative_bearings``), which generically leave one
    solution.

    Examples
    --------
    Noise-free data of three agents are recovered exactly, next to their mirror images:

    >>> L = np.array([[0.0, 1.0], [0.0, -1.0]])
    >>> P = np.array([[2.0, 0.5], [3.0, -1.0], [1.5, -2.0]])
    >>> lam, side = subtended_angles(P, L)
    >>> d = np.linalg.norm(P[[0, 0, 1]] - P[[1, 2, 2]], axis=1)
    >>> res = two_landmark_solutions(lam, d, L, side)
    >>> res.status, len(res.solutions) % 2
    ('ok', 0)
    >>> float(np.abs(res.solutions - P).max(axis=(1, 2)).min()) < 1e-9
    True
    >>> ccw = two_landmark_solutions(lam, d, L, side, orientation=-1)
    >>> bool(np.all(ccw.orientation == -1)), len(ccw.solutions) == len(res.solutions) // 2
    (True, True)
    """
    lam, dist, L, sides, rb = _check_two_landmark_input(
        subtended, distances, landmarks, side, orientation, relative_bearings
    )
    bearing_tol = validate_number(bearing_tol, "bearing_tol", at_least=0.0)
    root_tol = validate_number(root_tol, "root_tol", above=0.0)
    tol = validate_number(tol, "tol", at_least=0.0)
    fr = _Frame.of(L[0], L[1])
    a = sides / np.tan(lam)
    R = 1.0 / np.sin(lam)
    circ = _Circles(fr.mid + fr.h * a[:, None] * fr.axes[0], fr.h * R)
    d01, d02, d12 = dist / fr.h
    cos_g = (d01**2 + d02**2 - d12**2) / (2.0 * d01 * d02)
    if abs(cos_g) > 1.0 + tol:
        msg = f"distances {dist.tolist()} violate the triangle inequality (Remark 3)"
        return _none_result("none", circ, msg)
    cos_g = min(1.0, max(-1.0, cos_g))
    if np.ptp(a) <= tol * (1.0 + np.abs(a).max()):
        return _one_circle_result(circ, R, d12, cos_g, tol)
    gamma = math.acos(cos_g)
    shape = np.array([[0.0, 0.0], [d01, 0.0], [d02 * math.cos(gamma), d02 * math.sin(gamma)]])
    anchors = np.column_stack([a, np.zeros(3)])
    core = _solve_triangle(anchors, R, shape, 0.0 if sides[0] > 0 else math.pi, root_tol)
    if core.continuum:
        msg = "the coupler curve contains the third circle: a continuum of solutions"
        return _none_result("infinite", circ, msg)
    keep = np.all(sides[None, :] * core.points[..., 0] > 0.0, axis=1)
    if not keep.any():
        return _none_result("none", circ, "no real configuration on the valid arcs")
    sol = _with_mirror_family(
        core.points[keep],
        core.multiplicity[keep],
        core.residual[keep],
        orientation,
        gamma,
        root_tol,
    )
    sol = dataclasses.replace(sol, points=fr.to_world(sol.points), residual=sol.residual * fr.h)
    if rb is not None:
        bres = _bearing_misfit(sol.points, L, rb)
        if bres is not None:
            sol = _keep_by_bearings(sol, bres, bearing_tol)
            if sol is None:
                msg = f"no solution agrees with the inter-agent bearings within {bearing_tol} rad"
                return _none_result("none", circ, msg)
    return _two_landmark_result(sol, L, circ)


# --------------------------------------------------------------------------------------------
# part 5: sensitivity (Sec. VII)
# --------------------------------------------------------------------------------------------


def _check_positions(positions, min_agents: int = 3) -> np.ndarray:
    P = _check_coordinates("positions", _finite("positions", positions))
    if P.ndim != 2 or P.shape[1] != 2 or P.shape[0] < min_agents:
        raise ValueError(f"positions must have shape (n >= {min_agents}, 2), got {P.shape}")
    return P


def measurement_jacobian(positions: ArrayLike, landmarks: ArrayLike) -> np.ndarray:
    """The paper's ``J_F`` (eq. 14-15), generalised to n agents.

    Rows are ``lambda_0..n-1`` then the squared distances ``D_ij = d_ij^2`` (pairs in
    lexicographic order), columns ``x0, y0, x1, y1, ...``. The angle rows are the gradient of
    the subtended angle, ``perp(a)/|a|^2 - perp(b)/|b|^2`` with ``a, b`` the vectors to the
    landmarks (sign of the agent's side), which equals the paper's ``-csc(lambda) dg/dx`` of
    eq. (12)-(13) in its frame; the extracted eq. (11) is garbled, the intended statement is
    that ``lambda_i`` does not depend on other agents.

    Parameters
    ----------
    positions : array_like, shape (n, 2)
        Agent positions, ``n >= 3``.
    landmarks : array_like, shape (2, 2)
        World positions of landmarks 0 and 1.

    Returns
    -------
    ndarray, shape (n + n(n-1)/2, 2n)
        The Jacobian.

    Raises
    ------
    ValueError
        If fewer than three agents are given, an input is not finite (or a coordinate beyond
        :data:`MAX_COORDINATE`), or the landmarks
        coincide.

    Examples
    --------
    >>> P = [[2.0, 0.5], [3.0, -1.0], [1.5, -2.0]]
    >>> J = measurement_jacobian(P, [[0.0, 1.0], [0.0, -1.0]])
    >>> J.shape, J[3].tolist()
    ((6, 6), [-2.0, 3.0, 2.0, -3.0, 0.0, 0.0])
    """
    P = _check_positions(positions)
    L = _check_landmarks(landmarks)
    return _paper_jacobian(P[None], L)[0]


def _paper_jacobian(P: np.ndarray, L: np.ndarray) -> np.ndarray:
    J = _jacobian_natural(P, L)
    n = P.shape[1]
    pi, pj = _pairs(n)
    d = np.sqrt(np.sum((P[:, pi] - P[:, pj]) ** 2, -1))
    J[:, n:] *= 2.0 * d[..., None]
    return J


def jacobian_min_singular_value(positions: ArrayLike, landmarks: ArrayLike) -> float:
    """Smallest singular value of ``J_F`` (eq. 15): near 0 is a bad geometry (Sec. VII).

    Parameters
    ----------
    positions : array_like, shape (n, 2)
        Agent positions, ``n >= 3``.
    landmarks : array_like, shape (2, 2)
        World positions of landmarks 0 and 1.

    Returns
    -------
    float
        In the units of eq. (14): radians and square metres per metre.

    Raises
    ------
    ValueError
        As :func:`measurement_jacobian`.

    Examples
    --------
    Agents on one circle through both landmarks flex along it: ``J_F`` is singular.

    >>> L = [[0.0, 1.0], [0.0, -1.0]]
    >>> f"{jacobian_min_singular_value([[1.0, 0.0], [0.6, 0.8], [0.6, -0.8]], L):.6f}"
    '0.000000'
    >>> f"{jacobian_min_singular_value([[2.0, 0.5], [3.0, -1.0], [1.5, -2.0]], L):.6f}"
    '0.025845'
    """
    return float(np.linalg.svd(measurement_jacobian(positions, landmarks), compute_uv=False)[-1])


def singular_geometry_determinant(positions: ArrayLike, landmarks: ArrayLike) -> float:
    """The determinant of eq. (16) (Theorem 7): zero exactly where ``J_F`` is singular.

    In the paper's frame (landmarks at (0, +-1)) it is ``det [x_i - a_i; y_i; a_i y_i]`` with
    ``a_i`` the x-coordinate of agent i's circle centre (the paper's ``cot lambda_i`` for
    agents with ``x > 0``; signed, so agents on either side work). It vanishes when the three
    lines joining each agent to its circle centre are concurrent (or parallel): the
    instantaneous rotation centre of a flex that keeps every agent on its circle. Equal angles
    (one common centre) are one instance.

    Parameters
    ----------
    positions : array_like, shape (3, 2)
        Agent positions.
    landmarks : array_like, shape (2, 2)
        World positions of landmarks 0 and 1.

    Returns
    -------
    float
        The determinant, dimensionless (canonical units).

    Raises
    ------
    ValueError
        If ``positions`` is not (3, 2), an agent lies on the landmark line, or the landmarks
        coincide.

    Examples
    --------
    >>> L = [[0.0, 1.0], [0.0, -1.0]]
    >>> singular_geometry_determinant([[1.0, 0.0], [0.6, 0.8], [0.6, -0.8]], L)
    0.0
    >>> f"{singular_geometry_determinant([[2.0, 0.5], [3.0, -1.0], [1.5, -2.0]], L):.6f}"
    '2.085938'
    """
    P = _check_positions(positions)
    if P.shape[0] != 3:
        raise ValueError(f"positions must have shape (3, 2), got {P.shape}")
    L = _check_landmarks(landmarks)
    fr = _Frame.of(L[0], L[1])
    X = fr.to_canonical(P)
    if np.any(np.abs(X[:, 0]) < 1e-15):
        raise ValueError("an agent lies on the landmark line: J_F is not defined (Theorem 7)")
    a = (X[:, 0] ** 2 + X[:, 1] ** 2 - 1.0) / (2.0 * X[:, 0])
    M = np.stack([X[:, 0] - a, X[:, 1], a * X[:, 1]])
    return float(np.linalg.det(M))


def predicted_position_rms(
    positions: ArrayLike, landmarks: ArrayLike, sigma_angle: float, sigma_distance: float
) -> float:
    """First-order RMS position error ``sqrt(E[dz^T dz])`` (eq. 3-5).

    For independent angle and distance noise; the paper writes it with ``J_G`` for
    ``(cos lambda, d^2)``, identical to first order.

    Parameters
    ----------
    positions : array_like, shape (n, 2)
        Agent positions, ``n >= 3``.
    landmarks : array_like, shape (2, 2)
        World positions of landmarks 0 and 1.
    sigma_angle : float
        Standard deviation of each subtended angle (rad), a finite number ``> 0``.
    sigma_distance : float
        Standard deviation of each distance (m), a finite number ``> 0``.

    Returns
    -------
    float
        RMS over all position coordinates stacked (m); ``inf`` at singular geometry.

    Raises
    ------
    ValueError
        As :func:`measurement_jacobian`, or if a sigma is not a finite number ``> 0``.

    Examples
    --------
    >>> L = [[0.0, 1.0], [0.0, -1.0]]
    >>> f"{predicted_position_rms([[2.0, 0.5], [3.0, -1.0], [1.5, -2.0]], L, 0.01, 0.01):.6f}"
    '0.401768'
    >>> predicted_position_rms([[1.0, 0.0], [0.6, 0.8], [0.6, -0.8]], L, 0.01, 0.01)
    inf
    """
    P = _check_positions(positions)
    L = _check_landmarks(landmarks)
    sigma_angle = validate_number(sigma_angle, "sigma_angle", above=0.0)
    sigma_distance = validate_number(sigma_distance, "sigma_distance", above=0.0)
    J = _jacobian_natural(P[None], L)[0]
    n = P.shape[0]
    if J.shape[0] < J.shape[1]:
        raise ValueError("need at least as many measurements as coordinates (n >= 3)")
    # Whitened by the sigmas themselves: squaring a sigma of 1e308 overflowed (OverflowError).
    std = np.concatenate([np.full(n, sigma_angle), np.full(J.shape[0] - n, sigma_distance)])
    Jw = J / std[:, None]
    sv = np.linalg.svd(Jw, compute_uv=False)
    if sv[-1] <= 1e-14 * sv[0]:
        return math.inf
    return float(math.sqrt(np.sum(1.0 / sv**2)))


def sensitivity_map(
    landmarks: ArrayLike,
    positions: ArrayLike,
    xs: ArrayLike,
    ys: ArrayLike,
    moving: int = 2,
) -> np.ndarray:
    """Smallest singular value of ``J_F`` with one agent moved over a grid (Fig. 9).

    Parameters
    ----------
    landmarks : array_like, shape (2, 2)
        World positions of landmarks 0 and 1.
    positions : array_like, shape (3, 2)
        The fixed agents (the moving agent's row is ignored).
    xs, ys : array_like
        Grid coordinates (m).
    moving : int, optional
        Index of the agent placed at every grid point, an integer in ``[0, len(positions))``.

    Returns
    -------
    ndarray, shape (len(ys), len(xs))
        NaN where the agent is on the landmark line or on another agent.

    Raises
    ------
    ValueError
        If ``moving`` is not an agent index or an input is not finite (or a coordinate beyond
        :data:`MAX_COORDINATE`).

    Examples
    --------
    >>> P = [[2.0, 0.5], [3.0, -1.0], [0.0, 0.0]]
    >>> m = sensitivity_map([[0.0, 1.0], [0.0, -1.0]], P, [1.0, 2.0, 3.0], [-1.0, 0.0])
    >>> np.round(m, 6).tolist()
    [[0.033514, 0.014795, nan], [0.022334, 0.016923, 0.010159]]
    """
    L = _check_landmarks(landmarks)
    P0 = _check_positions(positions)
    xs = _check_coordinates("xs", _finite("xs", xs).ravel())
    ys = _check_coordinates("ys", _finite("ys", ys).ravel())
    moving = validate_count(moving, "moving", maximum=P0.shape[0] - 1)
    gx, gy = np.meshgrid(xs, ys)
    B = gx.size
    P = np.broadcast_to(P0, (B,) + P0.shape).copy()
    P[:, moving, 0] = gx.ravel()
    P[:, moving, 1] = gy.ravel()
    fr = _Frame.of(L[0], L[1])
    on_line = np.abs(fr.to_canonical(P[:, moving])[:, 0]) < 1e-12
    others = np.delete(P, moving, axis=1)
    clash = np.any(np.linalg.norm(others - P[:, moving : moving + 1], axis=-1) < 1e-12, axis=1)
    bad = on_line | clash
    P[bad, moving] = P0[moving] if not np.any(bad) else P[bad, moving] + 1.0
    sv = np.linalg.svd(_paper_jacobian(P, L), compute_uv=False)[:, -1]
    sv[bad] = np.nan
    return sv.reshape(gx.shape)


# --------------------------------------------------------------------------------------------
# part 4: larger formations, extra landmarks, noise (Theorems 5-6, Sec. V, VIII-A)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FormationResult:
    """Localization of an n-agent formation from subtended angles and distances.

    Attributes
    ----------
    status
        ``"ok"``, ``"none"`` (no seed from any minimal subset) or ``"underdetermined"``
        (some agent cannot be reached with two constraints).
    positions
        (n, 2) the lowest-cost solution (world frame); NaN unless ``"ok"``.
    cost
        its cost: eq. (18) (square metres squared) for ``cost="paper"``, the weighted sum
        of squared angle and distance residuals (dimensionless) for ``cost="ml"``.
    residual
        RMS of the raw residuals at ``positions`` (m^2 for the paper cost; the ML
        residuals are split into ``angle_rms`` and ``distance_rms``).
    angle_rms, distance_rms
        RMS angle misfit (rad) and distance misfit (m) at ``positions``.
    solutions
        (k, n, 2) the distinct refined minima, ascending cost.
    costs
        (k,) their costs.
    ambiguous
        True when another distinct minimum ties the best (cost within
        ``tie_rtol * best + tie_atol``): the mirror pair of Theorem 6 with two landmarks, or the
        up-to-12 solutions of Theorem 5.
    valid
        whether ``positions`` lie on the valid arcs (every agent on the measured side of
        each landmark pair). Minima on the valid arcs come first; the paper cost (18) cannot
        see the side of a circle, so under noise its only minima may cross a landmark line.
    n_seeds
        number of starting configurations refined.
    message
        reason when not ``"ok"``.
    """

    status: str
    positions: np.ndarray
    cost: float
    residual: float
    angle_rms: float
    distance_rms: float
    solutions: np.ndarray
    costs: np.ndarray
    ambiguous: bool
    valid: bool
    n_seeds: int
    message: str


# Minimal subsets used as seeds: ranged triangles with real solutions, resections per agent.
_SEED_TRIANGLES = 3
_SEED_RESECTIONS = 3


@dataclass(frozen=True)
class _Problem:
    n: int
    L: np.ndarray
    ang_agent: np.ndarray
    ang_pair: np.ndarray  # (k, 2) landmark indices
    ang_value: np.ndarray  # signed
    centre: np.ndarray  # (k, 2) circle of each angle measurement
    radius: np.ndarray
    edges: np.ndarray
    dist: np.ndarray
    sign_margin: float
    # per agent: (x_j, y_j, x_l, y_l, angle) of its angles whose sign is reliable
    side_checks: tuple


def _parse_formation(
    landmarks, angles, edges, distances, n_agents, sign_margin: float = 0.0
) -> _Problem:
    L = _check_landmarks(landmarks, count=None)
    A = as_float_array(angles, "angles")
    if A.ndim != 2 or A.shape[1] != 4 or A.shape[0] == 0:
        raise ValueError(
            f"angles must be a (k, 4) array of (agent, landmark_j, landmark_l, signed angle), "
            f"got shape {A.shape}"
        )
    if not np.all(np.isfinite(A)):
        raise ValueError("angles must be finite")
    idx = A[:, :3]
    if np.any(idx != np.round(idx)) or np.any(idx < 0):
        raise ValueError("angles: agent and landmark indices must be non-negative integers")
    # Index bounds are tested on the floats: casting 1e20 to int first would wrap it round.
    if idx[:, 1:].max() >= L.shape[0]:
        raise ValueError(
            f"angles reference landmark {idx[:, 1:].max():g} but only {L.shape[0]} landmarks "
            "are given"
        )
    pair = idx[:, 1:].astype(np.int64)
    if np.any(pair[:, 0] == pair[:, 1]):
        raise ValueError("angles: an angle needs two different landmarks")
    val = A[:, 3]
    if np.any((np.abs(val) <= 0) | (np.abs(val) >= math.pi)):
        raise ValueError("signed subtended angles must satisfy 0 < |angle| < pi")
    # Rows are range measurements, not graph edges: a pair ranged from both ends (or twice)
    # is two rows, and both enter the cost.
    E = validate_edges(n_agents, edges, allow_empty=True, allow_duplicates=True)
    D = _finite("distances", distances)
    if D.shape != (len(E),):
        raise ValueError(
            f"distances must have one entry per edge: {len(E)} edges, {D.shape} distances"
        )
    if np.any(D <= 0):
        raise ValueError("distances must be positive")
    if n_agents is None:
        # Without a count the largest index sets it; beyond one agent per measurement (row of
        # angles, end of an edge) some agent has none, so such an index is a mistake, and
        # would allocate per agent.
        most = len(A) + 2 * len(E)
        if E.max(initial=-1) >= most:
            raise ValueError(
                f"edges must hold agent indices in [0, {most}) when n_agents is not given "
                f"(one agent per measured angle or edge end), got {E.max()}"
            )
        if idx[:, 0].max() >= most:
            raise ValueError(
                f"angles must hold agent indices in [0, {most}) when n_agents is not given "
                f"(one agent per measured angle or edge end), got {idx[:, 0].max():g}"
            )
        n = int(max(idx[:, 0].max(), E.max(initial=-1)) + 1)
    else:
        n = int(n_agents)
        # Beyond one agent per measurement some agent has none (unobservable); 1000 such
        # agents made the solve run for minutes (found by the fuzz tests).
        most = len(A) + 2 * len(E)
        if n > most:
            raise ValueError(
                f"n_agents: at most {most} (one agent per measured angle or edge end), got {n}"
            )
    if idx[:, 0].max() >= n:
        raise ValueError(f"angles must hold agent indices in [0, {n}), got {idx[:, 0].max():g}")
    agent = idx[:, 0].astype(np.int64)
    centre = np.empty((len(val), 2))
    radius = np.empty(len(val))
    for k in range(len(val)):
        c = subtended_circle(abs(val[k]), L[pair[k]], 1 if val[k] > 0 else -1)
        centre[k], radius[k] = c.centre, c.radius
    checks: list[list] = [[] for _ in range(n)]
    for a, (j, l_), v in zip(agent.tolist(), pair.tolist(), val.tolist(), strict=True):
        if sign_margin < abs(v) < math.pi - sign_margin:
            checks[a].append((*L[j].tolist(), *L[l_].tolist(), v))
    side = tuple(tuple(c) for c in checks)
    return _Problem(
        n=n,
        L=L,
        ang_agent=agent,
        ang_pair=pair,
        ang_value=val,
        centre=centre,
        radius=radius,
        edges=E,
        dist=D,
        sign_margin=sign_margin,
        side_checks=side,
    )


def _residuals(pr: _Problem, x: np.ndarray, cost: str, sa: float, sd: float):
    """Residual vector and Jacobian at the stacked positions x (2n,)."""
    return _residual_kernel(
        np.ascontiguousarray(x, dtype=float),
        pr.n,
        pr.L,
        pr.ang_agent,
        pr.ang_pair,
        pr.ang_value,
        pr.centre,
        pr.radius,
        pr.edges,
        pr.dist,
        cost == "paper",
        sa,
        sd,
    )


# error_model="numpy": a seed on a landmark gives inf residuals, as the numpy version did,
# for the least-squares solver to step away from; not a ZeroDivisionError.
@njit(cache=True, error_model="numpy")
def _residual_kernel(x, n, L, agent, pair, value, centre, radius, edges, dist, paper, sa, sd):
    """Residuals and Jacobian of (18) (``paper``: squared circle and squared distance misfits)
    or of the ML cost (angle misfit / sa, distance misfit / sd), one measurement per row."""
    k, e = value.shape[0], dist.shape[0]
    r = np.empty(k + e)
    J = np.zeros((k + e, 2 * n))
    for q in range(k):
        c = 2 * agent[q]
        tx, ty = x[c], x[c + 1]
        if paper:
            dx, dy = tx - centre[q, 0], ty - centre[q, 1]
            r[q] = dx * dx + dy * dy - radius[q] * radius[q]
            J[q, c], J[q, c + 1] = 2.0 * dx, 2.0 * dy
        else:
            ax, ay = L[pair[q, 0], 0] - tx, L[pair[q, 0], 1] - ty
            bx, by = L[pair[q, 1], 0] - tx, L[pair[q, 1], 1] - ty
            pred = np.arctan2(ax * by - ay * bx, ax * bx + ay * by)
            r[q] = ((pred - value[q] + np.pi) % (2.0 * np.pi) - np.pi) / sa
            na, nb = ax * ax + ay * ay, bx * bx + by * by
            # d(angle)/dT = perp(a) / |a|^2 - perp(b) / |b|^2, perp(v) = (-v_y, v_x)
            J[q, c] = (-ay / na + by / nb) / sa
            J[q, c + 1] = (ax / na - bx / nb) / sa
    for q in range(e):
        i, j = edges[q, 0], edges[q, 1]
        dx, dy = x[2 * i] - x[2 * j], x[2 * i + 1] - x[2 * j + 1]
        if paper:
            r[k + q] = dx * dx + dy * dy - dist[q] * dist[q]
            gx, gy = 2.0 * dx, 2.0 * dy
        else:
            nd = np.sqrt(dx * dx + dy * dy)
            r[k + q] = (nd - dist[q]) / sd
            gx, gy = dx / max(nd, 1e-300) / sd, dy / max(nd, 1e-300) / sd
        J[k + q, 2 * i], J[k + q, 2 * i + 1] = gx, gy
        J[k + q, 2 * j], J[k + q, 2 * j + 1] = -gx, -gy
    return r, J


class _CachedResiduals:
    """``fun`` and ``jac`` for scipy's least squares from one evaluation per point (MINPACK
    asks for both at every accepted point)."""

    def __init__(self, pr: _Problem, cost: str, sa: float, sd: float) -> None:
        self.args = (pr, cost, sa, sd)
        self.x: np.ndarray | None = None

    def _at(self, x: np.ndarray):
        if self.x is None or not np.array_equal(x, self.x):
            pr, cost, sa, sd = self.args
            self.x = x.copy()
            self.value = _residuals(pr, x, cost, sa, sd)
        return self.value

    def fun(self, x: np.ndarray) -> np.ndarray:
        return self._at(x)[0]

    def jac(self, x: np.ndarray) -> np.ndarray:
        return self._at(x)[1]


def _circle_pairs(c1, r1, c2, r2):
    """Intersections (0-2 points) of two circles; tangent or near-missing circles give the
    closest point pair's midpoint (useful seeds under noise)."""
    d = c2 - c1
    dd = float(np.hypot(*d))
    if dd < 1e-12 * max(r1, r2, 1.0):
        return []
    a = (r1**2 - r2**2 + dd**2) / (2 * dd)
    h2 = r1**2 - a**2
    base = c1 + a * d / dd
    if h2 <= 0:
        return [base]
    hgt = math.sqrt(h2)
    off = hgt * np.array([-d[1], d[0]]) / dd
    return [base + off, base - off]


def _valid_for(pr: _Problem, agent: int, p: np.ndarray) -> bool:
    """Whether p is on the valid side of every landmark pair the agent measures (Remark 1);
    angles within ``pr.sign_margin`` of 0 or pi are skipped, since noise may flip their sign."""
    px, py = float(p[0]), float(p[1])
    for jx, jy, lx, ly, v in pr.side_checks[agent]:
        ax, ay, bx, by = jx - px, jy - py, lx - px, ly - py
        if (ax * by - ay * bx) * v <= 0:
            return False
    return True


def _constraint_lists(pr: _Problem) -> tuple[list[list], list[list]]:
    """Per agent: its angle circles ``(centre, radius)`` and its ranged neighbours
    ``(other, distance)``, both in the problem's order."""
    circles = [[] for _ in range(pr.n)]
    for k, a in enumerate(pr.ang_agent):
        circles[int(a)].append((pr.centre[k], pr.radius[k]))
    ranged = [[] for _ in range(pr.n)]
    for (i, j), d in zip(pr.edges, pr.dist, strict=True):
        ranged[int(i)].append((int(j), d))
        ranged[int(j)].append((int(i), d))
    return circles, ranged


def _constraints(circles: list, ranged: list, placed: dict[int, np.ndarray]) -> list:
    """An agent's constraint circles: its angle circles, then a range circle around every
    placed neighbour."""
    return [*circles, *((placed[o], d) for o, d in ranged if o in placed)]


def _extend(pr: _Problem, placed: dict[int, np.ndarray], cap: int) -> list[dict]:
    """Place the remaining agents one at a time from pairs of constraint circles (trilateration
    and angle circles), best candidate by total circle misfit; branch only when an agent has
    just two constraints (its two intersection points both fit)."""
    circles, ranged = _constraint_lists(pr)
    stack, done = [placed], []
    while stack and len(done) < cap:
        cur = stack.pop()
        todo = [a for a in range(pr.n) if a not in cur]
        if not todo:
            done.append(cur)
            continue
        cons = {a: _constraints(circles[a], ranged[a], cur) for a in todo}
        agent = max(todo, key=lambda a: len(cons[a]))
        cs = cons[agent]
        if len(cs) < 2:
            continue
        cands = []
        for (c1, r1), (c2, r2) in itertools.combinations(cs[:4], 2):
            cands.extend(_circle_pairs(c1, r1, c2, r2))
        cands = [p for p in cands if _valid_for(pr, agent, p)]
        if not cands:
            continue
        P, C = np.array(cands), np.array([c for c, _ in cs])
        R = np.array([r for _, r in cs])
        off = np.hypot(P[:, None, 0] - C[None, :, 0], P[:, None, 1] - C[None, :, 1]) - R
        order = np.argsort(np.sum(off**2, axis=1))
        picks = [order[0]]
        if len(cs) == 2:
            picks = list(order[:2])
        for o in picks:
            nxt = dict(cur)
            nxt[agent] = cands[o]
            stack.append(nxt)
    return done


def _triangle_seeds(pr: _Problem, orientation: int | None, max_seeds: int) -> list[dict]:
    """Seeds from ranged agent triangles that measure a common landmark pair: every exact
    solution of :func:`two_landmark_solutions` (the first ``_SEED_TRIANGLES`` triangles with
    real solutions)."""
    dist_of = {}
    for (i, j), d in zip(pr.edges, pr.dist, strict=True):
        dist_of[(min(i, j), max(i, j))] = d
    meas = {}
    for a, (j, l_), v in zip(pr.ang_agent, pr.ang_pair, pr.ang_value, strict=True):
        key = (min(j, l_), max(j, l_))
        meas.setdefault(a, {})[key] = v if j < l_ else -v
    seeds: list[dict] = []
    triangles = 0
    for tri in itertools.combinations(range(pr.n), 3):
        if len(seeds) >= max_seeds or triangles >= _SEED_TRIANGLES:
            break
        pairs = [(tri[0], tri[1]), (tri[0], tri[2]), (tri[1], tri[2])]
        if not all(p in dist_of for p in pairs):
            continue
        common = set.intersection(*(set(meas.get(a, {})) for a in tri))
        for key in sorted(common)[:1]:
            vals = np.array([meas[a][key] for a in tri])
            sol = two_landmark_solutions(
                np.abs(vals),
                [dist_of[p] for p in pairs],
                pr.L[list(key)],
                np.sign(vals),
                orientation=orientation if tri == (0, 1, 2) else None,
            )
            triangles += len(sol.solutions) > 0
            for S in sol.solutions:
                seeds.append({tri[0]: S[0], tri[1]: S[1], tri[2]: S[2]})
    return seeds


def _resection_seeds(pr: _Problem) -> list[dict]:
    """Seeds of single agents from two of their angle circles (resection, Sec. V-A); circle
    pairs that share a landmark first, since they meet there and at the agent."""
    seeds: list[dict] = []
    for a in range(pr.n):
        ks = np.flatnonzero(pr.ang_agent == a)
        pairs = sorted(
            itertools.combinations(ks, 2),
            key=lambda kk: len(set(pr.ang_pair[kk[0]]) & set(pr.ang_pair[kk[1]])) == 0,
        )
        for k1, k2 in pairs[:_SEED_RESECTIONS]:
            for p in _circle_pairs(pr.centre[k1], pr.radius[k1], pr.centre[k2], pr.radius[k2]):
                if _valid_for(pr, a, p) and np.min(np.linalg.norm(pr.L - p, axis=1)) > 1e-9:
                    seeds.append({a: p})
    return seeds


def _scene(pr: _Problem) -> float:
    return float(np.abs(pr.L).max() + pr.dist.max(initial=0.0))


def _complete_seeds(
    pr: _Problem, seeds: list[dict], max_seeds: int, merge: float = 0.0
) -> list[dict]:
    """Seeds extended to the whole formation (:func:`_extend`), without near-copies: seeds that
    agree to 0.1 % of the scene refine to the same minimum. With ``merge`` > 0 a seed whose
    agents all lie within ``merge`` scenes of a formation completed before is not extended."""
    full = []
    near = merge * _scene(pr)
    for s in seeds:
        if near > 0 and any(all(np.max(np.abs(s[a] - f[a])) <= near for a in s) for f in full):
            continue
        full.extend(_extend(pr, s, cap=4))
        if len(full) >= max_seeds:
            break
    if not full:
        return full
    scene = _scene(pr)
    flat = np.array([np.concatenate([f[a] for a in range(pr.n)]) for f in full])
    keep: list[int] = []
    for i, x in enumerate(flat):
        if all(np.max(np.abs(x - flat[k])) > 1e-3 * scene for k in keep):
            keep.append(i)
    return [full[i] for i in keep][:max_seeds]


def _refine_seeds(
    pr: _Problem,
    full: list[dict],
    cost: str,
    sa: float,
    sd: float,
    orientation: int | None,
    merge: float = 0.0,
) -> tuple[list[np.ndarray], list[float], list[bool]]:
    """Levenberg-Marquardt on the chosen cost from every complete seed: the minima with the
    given orientation, their costs, and whether they lie on the valid arcs (with ``merge`` >
    0, seeds within ``merge`` scenes of a minimum found before are not refined again)."""
    n = pr.n
    sols, costs, valid = [], [], []
    near = merge * _scene(pr)
    for f in full:
        x0 = np.concatenate([f[a] for a in range(n)])
        if near > 0 and any(np.max(np.abs(x0 - P.ravel())) <= near for P in sols):
            continue
        res = _CachedResiduals(pr, cost, sa, sd)
        out = scipy.optimize.least_squares(
            res.fun,
            x0,
            jac=res.jac,
            method="lm",
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
            max_nfev=200,
        )
        P = out.x.reshape(n, 2)
        if orientation is not None and n >= 3:
            if np.sign(_cross(P[1] - P[0], P[2] - P[0])) != orientation:
                continue
        sols.append(P)
        costs.append(float(np.sum(out.fun**2)))
        valid.append(all(_valid_for(pr, a, P[a]) for a in range(n)))
    return sols, costs, valid


def _no_formation(status: str, n: int, n_seeds: int, message: str) -> FormationResult:
    """A result without a solution: NaN positions, infinite costs."""
    return FormationResult(
        status=status,
        positions=np.full((n, 2), np.nan),
        cost=math.inf,
        residual=math.inf,
        angle_rms=math.inf,
        distance_rms=math.inf,
        solutions=np.zeros((0, n, 2)),
        costs=np.zeros(0),
        ambiguous=False,
        valid=False,
        n_seeds=n_seeds,
        message=message,
    )


@dataclass(frozen=True)
class _FormationOptions:
    """The cost settings of :func:`localize_formation`."""

    cost: str
    sigma_angle: float
    sigma_distance: float
    tie_rtol: float
    tie_atol: float


def _best_formation(
    pr: _Problem,
    sols: list[np.ndarray],
    costs: list[float],
    valid: list[bool],
    opt: _FormationOptions,
    n_seeds: int,
) -> FormationResult:
    """Distinct refined minima, those on the valid arcs first (Remark 1), then by cost; the
    first is the estimate. (18) does not see the side of a circle, so under noise its minimum
    can cross a landmark line: then the best invalid one is reported."""
    order = np.lexsort((costs, np.logical_not(valid)))
    scale = float(np.abs(pr.L).max() + np.abs(np.array(sols)).max())
    uniq, ucost, uvalid = [], [], []
    for o in order:
        if all(np.max(np.abs(sols[o] - u)) > 1e-6 * scale for u in uniq):
            uniq.append(sols[o])
            ucost.append(costs[o])
            uvalid.append(valid[o])
    S = np.array(uniq)
    C = np.array(ucost)
    best = S[0]
    r, _ = _residuals(pr, best.ravel(), opt.cost, opt.sigma_angle, opt.sigma_distance)
    k = len(pr.ang_value)
    rr, _ = _residuals(pr, best.ravel(), "ml", 1.0, 1.0)
    tied = len(C) > 1 and C[1] <= C[0] * (1 + opt.tie_rtol) + opt.tie_atol * scale**4
    return FormationResult(
        status="ok",
        positions=best,
        cost=float(C[0]),
        residual=float(np.sqrt(np.mean(r**2))),
        angle_rms=float(np.sqrt(np.mean(rr[:k] ** 2))),
        distance_rms=float(np.sqrt(np.mean(rr[k:] ** 2))) if len(pr.dist) else 0.0,
        solutions=S,
        costs=C,
        ambiguous=bool(tied and uvalid[1] == uvalid[0]),
        valid=bool(uvalid[0]),
        n_seeds=n_seeds,
        message="" if uvalid[0] else "no minimum lies on the valid arcs; the best one is reported",
    )


def localize_formation(
    landmarks: ArrayLike,
    angles: ArrayLike,
    edges: ArrayLike,
    distances: ArrayLike,
    *,
    n_agents: int | None = None,
    cost: str = "paper",
    sigma_angle: float = 0.01,
    sigma_distance: float = 0.01,
    orientation: int | None = None,
    max_seeds: int = 48,
    tie_rtol: float = 1e-6,
    tie_atol: float = 1e-12,
    merge_seeds: float = 0.0,
) -> FormationResult:
    """Localize n agents from subtended landmark angles and inter-agent distances.

    Parameters
    ----------
    landmarks : array_like, shape (m, 2)
        World positions, ``m >= 2``.
    angles : array_like, shape (k, 4)
        Rows ``(agent, j, l, theta)``: the signed angle at ``agent`` from its bearing to
        landmark ``j`` to its bearing to landmark ``l`` (radians, ``0 < |theta| < pi``;
        positive = agent left of the directed line ``j -> l``). With unsigned angles and a
        known side pass ``side * lambda``.
    edges : array_like, shape (e, 2)
        Agent index pairs with measured ``distances``. Rows are measurements: a pair may
        appear more than once (e.g. ranged from both ends) and every row enters the cost.
    distances : array_like, shape (e,)
        Measured distances in metres, positive.
    n_agents : int, optional
        Number of agents, an integer ``>= 1`` (default: the largest index in ``angles`` and
        ``edges`` plus one).
    cost : {"paper", "ml"}, optional
        ``"paper"``: eq. (18), the sum of squared circle residuals ``|T - A|^2 - R^2`` and
        squared-distance residuals (Sec. VIII-A); ``"ml"``: maximum likelihood for independent
        Gaussian noise, ``wrap(angle misfit) / sigma_angle`` and ``distance misfit /
        sigma_distance`` (better conditioned than (18), whose circle residuals weigh agents by
        their circle radius).
    sigma_angle, sigma_distance : float, optional
        Noise standard deviations (rad, m) of the ML cost, finite numbers ``> 0``; angles
        within ``3 sigma_angle`` of 0 or pi are not used to reject solutions on the wrong side
        of their landmark line (their sign is not reliable).
    orientation : {1, -1}, optional
        Sign of the triangle (agents 0, 1, 2): drops the mirror family (Theorem 6) before
        choosing.
    max_seeds : int, optional
        Cap on starting configurations, an integer ``>= 1``.
    tie_rtol, tie_atol : float, optional
        Finite numbers ``>= 0``: another minimum within ``tie_rtol * best + tie_atol *
        scale**4`` of the best makes the result ``ambiguous`` (``scale`` the size of the
        scene).
    merge_seeds : float, optional
        A finite number ``>= 0``: a seed within this fraction of the scene's size (largest
        coordinate difference) of a formation already completed, or of a minimum already
        found, is not tried again - it lies in that minimum's basin. ``0`` (default) tries
        every seed; a few per cent makes large formations several times cheaper (an on-line
        cold start) at the small risk of missing a distinct minimum that close.

    Returns
    -------
    FormationResult
        The lowest-cost solution and every distinct minimum found (``status`` ``"ok"``), or
        ``"none"`` / ``"underdetermined"`` with a message.

    Raises
    ------
    ValueError
        One line naming the argument: ``cost`` is not ``"paper"`` or ``"ml"``, a sigma is
        not a finite number ``> 0``, ``max_seeds`` or ``n_agents`` is not an integer ``>= 1``,
        ``tie_rtol`` or ``tie_atol`` is not a finite number ``>= 0``, ``orientation`` is not
        +1 / -1, or ``angles``, ``edges`` or ``distances`` are malformed (shapes, indices that
        are not whole numbers (NaN, inf) or out of range (e.g. ``1e20``; without ``n_agents``,
        above one agent per measured angle or edge end), angles outside
        ``0 < |theta| < pi``, non-positive distances).

    Notes
    -----
    Sec. V and VIII-A; the paper minimizes (18) by SOS relaxation (Appendix III). Seeds are the
    exact solutions of minimal subsets: triangles of mutually ranged agents that measure a
    common landmark pair (:func:`two_landmark_solutions`, up to 12 each, Theorem 4; the first
    three with real solutions), and agents with two angle circles (resection, Sec. V-A; a few
    circle pairs per agent, preferring pairs that share a landmark). Each seed is extended to
    the whole formation by placing one agent at a time at the intersection of two of its
    constraint circles (distances to placed agents, its own angle circles; Theorem 5's
    globally rigid graph makes this unique generically), then refined by Levenberg-Marquardt
    on the chosen cost. Refined solutions off the valid arcs come last; the rest are merged
    and sorted. Without noise the exact solutions have zero cost: with 2 landmarks and three
    angle-measuring agents up to 12 (Theorem 5), with four or more the mirror pair (Theorem
    6), with a third landmark one (Sec. V-A). Under noise the lowest minimum among refined
    seeds is returned; the seeds from every minimal subset are what makes it the global one in
    practice (the cost is a polynomial with few, well-separated minima near the noise-free
    solutions).

    Examples
    --------
    Three agents, three landmarks, noise-free: one solution, the true formation.

    >>> L = np.array([[0.0, 1.0], [0.0, -1.0], [-1.5, 0.3]])
    >>> P = np.array([[5.0, -3.0], [2.0, 1.0], [1.0, 4.0]])
    >>> pairs = [(0, 1), (0, 2), (1, 2)]
    >>> def signed(p, j, k):
    ...     a, b = L[j] - p, L[k] - p
    ...     return np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b)
    >>> angles = [(i, j, k, signed(p, j, k)) for i, p in enumerate(P) for j, k in pairs]
    >>> edges = [(0, 1), (0, 2), (1, 2)]
    >>> d = [np.linalg.norm(P[i] - P[j]) for i, j in edges]
    >>> res = localize_formation(L, angles, edges, d)
    >>> res.status, res.ambiguous, np.round(res.positions, 6).tolist()
    ('ok', False, [[5.0, -3.0], [2.0, 1.0], [1.0, 4.0]])
    """
    if cost not in ("paper", "ml"):
        raise ValueError(f"cost must be 'paper' or 'ml', got {shown(cost)}")
    sigma_angle = validate_number(sigma_angle, "sigma_angle", above=0.0)
    sigma_distance = validate_number(sigma_distance, "sigma_distance", above=0.0)
    max_seeds = validate_count(max_seeds, "max_seeds", minimum=1)
    tie_rtol = validate_number(tie_rtol, "tie_rtol", at_least=0.0)
    tie_atol = validate_number(tie_atol, "tie_atol", at_least=0.0)
    merge_seeds = validate_number(merge_seeds, "merge_seeds", at_least=0.0)
    if n_agents is not None:
        n_agents = validate_count(n_agents, "n_agents", minimum=1)
    if orientation is not None and orientation not in (-1, 1):
        raise ValueError(f"orientation must be +1, -1 or None, got {shown(orientation)}")
    pr = _parse_formation(landmarks, angles, edges, distances, n_agents, 3.0 * sigma_angle)
    seeds = _triangle_seeds(pr, orientation, max_seeds) + _resection_seeds(pr)
    if not seeds:
        msg = (
            "no minimal subset (ranged triangle with a common landmark pair, or agent with two "
            "angles) has a real solution"
        )
        return _no_formation("none", pr.n, 0, msg)
    full = _complete_seeds(pr, seeds, max_seeds, merge_seeds)
    if not full:
        msg = "some agent has fewer than two constraints to localized agents and landmarks"
        return _no_formation("underdetermined", pr.n, len(seeds), msg)
    sols, costs, valid = _refine_seeds(
        pr, full, cost, sigma_angle, sigma_distance, orientation, merge_seeds
    )
    if not sols:
        return _no_formation("none", pr.n, len(full), "no refined seed has the given orientation")
    opt = _FormationOptions(
        cost=cost,
        sigma_angle=sigma_angle,
        sigma_distance=sigma_distance,
        tie_rtol=tie_rtol,
        tie_atol=tie_atol,
    )
    return _best_formation(pr, sols, costs, valid, opt, len(full))


# --------------------------------------------------------------------------------------------
# part 6: temporal disambiguation
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackResult:
    """The solution branch followed through time.

    Attributes
    ----------
    estimate
        (T, n, 2) the positions of the retained branch at every step: in each segment
        between losses, the history of the lowest-cost hypothesis alive at the segment's end;
        NaN at steps with an empty solution set.
    branch_index
        (T,) index into ``solution_sets[t]`` of that branch (-1 at empty steps).
    n_branches
        (T,) hypotheses alive after each step (1 = unique branch; at an empty step,
        the hypotheses coasting through it).
    merges
        steps where distinct hypotheses reached the same solution or the solution had
        multiplicity >= 2 (a double solution: afterwards the branches must be re-split, the
        paper's footnote 1).
    recovered
        steps where the number of hypotheses dropped to 1 from more.
    lost
        steps where candidates existed but none was inside any hypothesis's gate: the
        segment so far is kept and tracking restarts from that step's set.
    gaps
        steps with an empty solution set, coasted through.
    cost
        (T,) accumulated normalised motion misfit (chi-square) of the retained branch
        within its segment.
    """

    estimate: np.ndarray
    branch_index: np.ndarray
    n_branches: np.ndarray
    merges: list[int]
    recovered: list[int]
    lost: list[int]
    gaps: list[int]
    cost: np.ndarray


def _check_solution_sets(solution_sets: Sequence) -> tuple[list[np.ndarray], int]:
    """The solution sets as (k_t, n, 2) float arrays and the number of agents ``n``."""
    if (
        not isinstance(solution_sets, Sequence | np.ndarray)
        or isinstance(solution_sets, str)
        or (isinstance(solution_sets, np.ndarray) and solution_sets.ndim == 0)  # TypeError
    ):
        raise ValueError(
            f"solution_sets must be a sequence of (k, n, 2) arrays, got {shown(solution_sets)}"
        )
    sets = [as_float_array(s, "solution_sets") for s in solution_sets]
    if any(s.ndim < 2 for s in sets):
        raise ValueError("every solution set must have shape (k, n, 2) or (n, 2)")
    sets = [s.reshape(-1, *s.shape[-2:]) for s in sets]
    if len(sets) == 0:
        raise ValueError("solution_sets is empty")
    n = next((s.shape[1] for s in sets if s.size), None)
    if n is None:
        raise ValueError("every solution set is empty")
    if any(s.size and s.shape[1:] != (n, 2) for s in sets):
        raise ValueError("every solution set must have shape (k, n, 2) with the same n")
    return sets, n


def _check_track_sigma(sigma, T: int, n: int) -> np.ndarray:
    """``sigma`` broadcast to one value per transition and agent, (T-1, n)."""
    sig = _finite("sigma", sigma)
    if not np.all(sig > 0):
        raise ValueError(f"sigma must be positive, got {shown(sigma)}")
    try:
        return np.broadcast_to(sig, (max(T - 1, 0), n))
    except ValueError:
        msg = f"sigma must be a scalar or broadcast to {(T - 1, n)}, got {sig.shape}"
        raise ValueError(msg) from None


def _check_multiplicities(multiplicities, sets: list[np.ndarray]) -> list[np.ndarray]:
    if multiplicities is None:
        return [np.ones(len(s), int) for s in sets]
    if not isinstance(multiplicities, Sequence | np.ndarray) or isinstance(multiplicities, str):
        raise ValueError(
            f"multiplicities must be a sequence of arrays, got {shown(multiplicities)}"
        )
    try:
        mults = [np.asarray(m, dtype=int) for m in multiplicities]
    except (TypeError, ValueError, OverflowError):
        raise ValueError(
            f"multiplicities must hold integers, got {shown(multiplicities)}"
        ) from None
    if len(mults) != len(sets) or any(
        m.shape != (len(s),) for m, s in zip(mults, sets, strict=True)
    ):
        raise ValueError("multiplicities must match the solution sets in length")
    return mults


@dataclass(frozen=True)
class _Motion:
    """The motion model of :func:`track_branches` as cumulative sums over the steps, so that
    what odometry and the prediction variance give between any two steps is one difference.

    ``var_sum`` (T, n) prediction variances; ``disp_sum`` (T, n, 2) odometry displacements and
    ``step_sum`` (T, n) travelled lengths, None when not given."""

    var_sum: np.ndarray
    disp_sum: np.ndarray | None
    step_sum: np.ndarray | None

    @classmethod
    def of(cls, sig: np.ndarray, displacements, step_lengths, T: int, n: int) -> _Motion:
        disp = None if displacements is None else _finite("displacements", displacements)
        if disp is not None and disp.shape != (T - 1, n, 2):
            raise ValueError(f"displacements must have shape {(T - 1, n, 2)}, got {disp.shape}")
        steps = None if step_lengths is None else _finite("step_lengths", step_lengths)
        if steps is not None and steps.shape != (T - 1, n):
            raise ValueError(f"step_lengths must have shape {(T - 1, n)}, got {steps.shape}")
        return cls(
            var_sum=np.concatenate([np.zeros((1, n)), np.cumsum(sig**2, axis=0)]),
            disp_sum=None
            if disp is None
            else np.concatenate([np.zeros((1, n, 2)), np.cumsum(disp, 0)]),
            step_sum=None
            if steps is None
            else np.concatenate([np.zeros((1, n)), np.cumsum(steps, 0)]),
        )

    def chi(self, prev: np.ndarray, cand: np.ndarray, last: int, t: int) -> np.ndarray:
        """Chi-square (H, k) of moving from the hypotheses' positions ``prev`` (H, n, 2) at
        step ``last`` to the candidates ``cand`` (k, n, 2) at step ``t``."""
        var = self.var_sum[t] - self.var_sum[last]  # (n,)
        if self.step_sum is not None:
            moved = np.linalg.norm(cand[None] - prev[:, None], axis=-1)  # (H, k, n)
            return np.sum((moved - (self.step_sum[t] - self.step_sum[last])) ** 2 / var, axis=-1)
        pred = prev if self.disp_sum is None else prev + (self.disp_sum[t] - self.disp_sum[last])
        return np.sum((cand[None] - pred[:, None]) ** 2 / var[:, None], axis=(-1, -2))


# A hypothesis: (accumulated chi-square, history [(step, candidate index, cost so far), ...]).
_Hypothesis = tuple[float, list[tuple[int, int, float]]]


def _start_hypotheses(sets: list[np.ndarray], t: int, prior) -> list[_Hypothesis]:
    """One hypothesis per candidate of step ``t``, or only the one nearest ``prior``."""
    k = len(sets[t])
    if prior is None:
        return [(0.0, [(t, j, 0.0)]) for j in range(k)]
    d2 = np.sum((sets[t] - prior) ** 2, axis=(1, 2))
    return [(0.0, [(t, int(np.argmin(d2)), 0.0)])]


def _gated_continuations(
    hyps: list[_Hypothesis], chi: np.ndarray, gate: float, t: int, merges: list[int]
) -> dict[int, _Hypothesis]:
    """Every hypothesis continued into each candidate inside its gate, keyed by candidate;
    hypotheses reaching one candidate merge into the cheaper history (recorded in
    ``merges``)."""
    best_for: dict[int, _Hypothesis] = {}
    for hi, (c0, hist) in enumerate(hyps):
        for j in np.flatnonzero(chi[hi] <= gate):
            c = c0 + float(chi[hi, j])
            if int(j) in best_for:
                merges.append(t)
                if c >= best_for[int(j)][0]:
                    continue
            best_for[int(j)] = (c, hist + [(t, int(j), c)])
    return best_for


@dataclass
class _TrackLog:
    """What :func:`_follow_branches` records besides the histories (fields of TrackResult)."""

    n_branches: np.ndarray
    merges: list[int]
    recovered: list[int]
    lost: list[int]


def _follow_branches(
    sets: list[np.ndarray],
    mults: list[np.ndarray],
    motion: _Motion,
    init,
    gate: float,
    prune: float,
    max_branches: int,
) -> tuple[list[list], _TrackLog]:
    """Multiple-hypothesis tracking over the solution sets; returns the finished segment
    histories (one per loss, then the best live one) and the log."""
    T = len(sets)
    t0 = next(t for t in range(T) if len(sets[t]))
    hyps = _start_hypotheses(sets, t0, init)
    log = _TrackLog(n_branches=np.zeros(T, int), merges=[], recovered=[], lost=[])
    segments: list[list] = []  # finished histories, one per loss
    log.n_branches[t0] = len(hyps)
    if any(mults[t0][h[-1][1]] >= 2 for _, h in hyps):
        log.merges.append(t0)
    last = t0  # the last step with candidates: every live hypothesis ends there
    for t in range(t0 + 1, T):
        cand = sets[t]
        if len(cand) == 0:
            log.n_branches[t] = len(hyps)
            continue
        prev = np.array([sets[last][h[-1][1]] for _, h in hyps])  # (H, n, 2)
        best_for = _gated_continuations(hyps, motion.chi(prev, cand, last, t), gate, t, log.merges)
        if any(mults[t][j] >= 2 for j in best_for):
            log.merges.append(t)
        if not best_for:
            log.lost.append(t)
            segments.append(min(hyps, key=lambda v: v[0])[1])
            hyps = _start_hypotheses(sets, t, None)
        else:
            cbest = min(c for c, _ in best_for.values())
            hyps = sorted(
                [v for v in best_for.values() if v[0] <= cbest + prune], key=lambda v: v[0]
            )[:max_branches]
        last = t
        log.n_branches[t] = len(hyps)
        if log.n_branches[t] == 1 and log.n_branches[t - 1] > 1:
            log.recovered.append(t)
    segments.append(min(hyps, key=lambda v: v[0])[1])
    return segments, log


def track_branches(
    solution_sets: Sequence[ArrayLike],
    *,
    sigma: float | ArrayLike,
    multiplicities: Sequence[ArrayLike] | None = None,
    initial: ArrayLike | None = None,
    displacements: ArrayLike | None = None,
    step_lengths: ArrayLike | None = None,
    gate: float | None = None,
    prune: float = 25.0,
    max_branches: int = 64,
) -> TrackResult:
    """Follow the finite solution sets of successive instants along one branch.

    The branch kept is the one consistent with continuous motion and odometry (Sec. I: "there
    will be a basis for making the correct selection out of a finite number of localization
    possibilities at subsequent times").

    Parameters
    ----------
    solution_sets : sequence of array_like, each (k_t, n, 2)
        Candidate formations of the T instants (e.g. ``.solutions`` of
        :func:`two_landmark_solutions` at each instant; ``k_t`` may be 0).
    sigma : float or array_like
        Standard deviation (m, per agent and coordinate) of the motion prediction over one
        step: the odometry error per step, or the typical motion per step when only continuity
        is used; a scalar, or an array broadcastable to (T-1, n) for each transition and agent
        (e.g. the odometry error plus both fixes' predicted errors). Across several steps the
        variances add (a random walk: ``sigma * sqrt(g)`` over ``g`` equal steps).
    multiplicities : sequence of array_like, each (k_t,), optional
        ``.multiplicity`` of each set; entries >= 2 are reported as merges.
    initial : array_like, shape (n, 2), optional
        Known formation at step 0 (e.g. from a last GPS fix): only the nearest candidate
        starts a hypothesis. Otherwise every candidate does.
    displacements : array_like, shape (T-1, n, 2), optional
        World-frame displacements predicted by odometry from step t to t+1 (prediction =
        previous + the displacements since).
    step_lengths : array_like, shape (T-1, n), optional
        Heading-free distances travelled per step (wheel odometry): the misfit is ``|p_t - p_s|
        - (sum of the lengths from s to t)``, ``s`` the last step with candidates (across an
        empty step the path's length stands in for its chord: exact for straight motion).
        Without either, the prediction is the previous position (continuity only).
    gate : float, optional
        Chi-square gate per transition, a finite number ``> 0`` (default: 3 sigma per
        coordinate, ``9 * 2n``).
    prune : float, optional
        Drop hypotheses whose accumulated chi-square exceeds the best by more than this, a
        finite number ``>= 0``.
    max_branches : int, optional
        Most hypotheses kept alive, an integer ``>= 1``.

    Returns
    -------
    TrackResult
        The retained branch, its per-step candidate indices and costs, and the merges,
        recoveries, losses and gaps met on the way.

    Raises
    ------
    ValueError
        If there are no solution sets or all are empty, the sets disagree in ``n``, ``sigma``
        is not positive or does not broadcast to (T-1, n), or ``multiplicities``,
        ``displacements``, ``step_lengths`` or ``initial`` have the wrong shape; or, in one
        line naming it, ``gate`` is not a finite number ``> 0``, ``prune`` not a finite number
        ``>= 0`` or ``max_branches`` not an integer ``>= 1``.

    Notes
    -----
    Multiple-hypothesis tracking over the discrete solution sets: every hypothesis continues
    into each candidate inside its gate; hypotheses reaching the same candidate are merged
    (kept: the cheaper history), which is how a double solution shows up; after a merge the
    branches split again as the solution separates, and odometry (or nothing, in which case
    two tracks are followed, footnote 1) decides. The branch becomes unique when the others
    leave the gate or fall ``prune`` behind. An empty set (no real configuration, or no
    measurement at that instant) does not end the hypotheses: they coast to the next set with
    the odometry accumulated and the prediction's variance grown. When candidates exist but
    none is in any gate the track is lost: the best history so far is kept as a finished
    segment and the tracker restarts from the set (beyond the paper, which only states the
    principle).

    Examples
    --------
    One agent with two candidate positions per instant, a true one moving slowly and a mirror
    image jumping about; the known start picks the true branch:

    >>> truth = [[[0.0, 0.0]], [[0.1, 0.0]], [[0.2, 0.1]]]
    >>> mirror = [[[0.0, 5.0]], [[3.0, -2.0]], [[-4.0, 1.0]]]
    >>> sets = [np.array([m, t]) for t, m in zip(truth, mirror)]
    >>> res = track_branches(sets, sigma=0.2, initial=[[0.0, 0.0]])
    >>> res.branch_index.tolist(), res.n_branches.tolist()
    ([1, 1, 1], [1, 1, 1])
    >>> np.round(res.estimate[:, 0], 6).tolist()
    [[0.0, 0.0], [0.1, 0.0], [0.2, 0.1]]
    """
    sets, n = _check_solution_sets(solution_sets)
    T = len(sets)
    sig = _check_track_sigma(sigma, T, n)
    mults = _check_multiplicities(multiplicities, sets)
    motion = _Motion.of(sig, displacements, step_lengths, T, n)
    gate = 9.0 * 2 * n if gate is None else validate_number(gate, "gate", above=0.0)
    prune = validate_number(prune, "prune", at_least=0.0)
    max_branches = validate_count(max_branches, "max_branches", minimum=1)
    init = None if initial is None else _finite("initial", initial, (n, 2))
    segments, log = _follow_branches(sets, mults, motion, init, gate, prune, max_branches)
    est = np.full((T, n, 2), np.nan)
    idx = np.full(T, -1)
    cost = np.full(T, np.nan)
    for hist in segments:
        for t, j, c in hist:
            est[t] = sets[t][j]
            idx[t] = j
            cost[t] = c
    return TrackResult(
        estimate=est,
        branch_index=idx,
        n_branches=log.n_branches,
        merges=sorted(set(log.merges)),
        recovered=log.recovered,
        lost=log.lost,
        gaps=[t for t in range(T) if len(sets[t]) == 0],
        cost=cost,
    )
