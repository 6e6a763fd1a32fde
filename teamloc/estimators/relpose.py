"""Robot-to-robot relative pose from inter-robot ranges and odometry (Shames, Fidan, Anderson,
Hmam 2011, Sec. VI and VIII-B, Problem 2; Zhou and Roumeliotis, T-RO 2008).

Robot A dead-reckons its positions ``a`` (n, 2) in its start frame, robot B its positions ``b``
(n, 2) in its own start frame, and they measure their distance ``d`` (n,) at the same instants.
Unknown: B's start pose in A's start frame, ``p`` (2,) and ``phi``, with

    b_in_A = p + R(phi) b,    R(phi) = [[cos, -sin], [sin, cos]]  (counter-clockwise).

The paper writes ``p_2i^1 = p_2^1 + R_2^1 p_2i^2`` with ``R_2^1 = [[cos, sin], [-sin, cos]]``,
the transpose: its angle is ``-phi`` here. The heading of B's start frame is ``phi``.

* :func:`relative_pose_from_ranges` - the global minimum of the paper's cost (25),
  ``sum_i (|a_i - p - R b_i|^2 - d_i^2)^2`` (``sigma=None``), or of the maximum-likelihood cost
  ``sum_i ((|a_i - p - R b_i| - d_i) / sigma_i)^2``; all solutions of the minimal case n = 3;
  ambiguity flags for the non-generic cases of Corollary 1 (straight-line motion, equal
  displacements, Fig. 3(b)).
* :func:`linear_relative_pose` - the linear baseline in the style of Zhou and Roumeliotis;
  ``status == "degenerate"`` (NaN pose) where its linear system cannot determine the pose
  (e.g. both robots driving straight).
* :func:`relpose_crlb` - the Cramer-Rao bound of (p, phi) for the geometry.

Units: metres and radians; ``phi`` in [-pi, pi).

Speed: the per-heading trust-region solves (:func:`_inner`) and the Levenberg-Marquardt polish
(:func:`_polish`) are scalar loops compiled with numba (``cache=True``); the branch and bound
around them stays vectorised numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from teamloc.estimators.graphs import as_float_array, validate_number, validate_weights
from teamloc.estimators.landmarks import triangle_on_circles
from teamloc.geometry import wrap_angle

__all__ = [
    "RelativePoseResult",
    "linear_relative_pose",
    "relative_pose_from_ranges",
    "relpose_cost",
    "relpose_crlb",
]

_TWO_PI = 2.0 * math.pi
# Branch and bound over phi: initial grid, split factor and number of refinement levels
# (final cells 2 pi / 1024), cap on surviving cells (a flat cost, e.g. B standing still,
# would keep every cell).
_GRID = 128
_SPLIT = 8
_LEVELS = 1
_MAX_CELLS = 512


@dataclass(frozen=True)
class RelativePoseResult:
    """Relative pose of robot B's start frame in robot A's start frame.

    Attributes
    ----------
    p
        (2,) B's start position in A's start frame (m).
    phi
        B's start heading in A's start frame (rad, [-pi, pi)); ``b_in_A = p + R(phi) b``.
    cost
        the minimized cost at (p, phi): eq. (25) in m^4 (``objective == "paper"``), the
        weighted sum of squared range residuals (``"ml"``), or eq. (25) for the linear baseline.
    ambiguous
        True when the data do not single out one pose: another distinct minimum ties
        the best (the two solutions of straight-line motion, several solutions of the minimal
        case n = 3), or the cost is flat along a direction (e.g. equal displacements of both
        robots, a robot standing still).
    solutions
        (k, 3) rows ``(p_x, p_y, phi)`` of all distinct minima found, ascending cost
        (n = 3: every exact solution), when requested; else None.
    solution_costs
        (k,) their costs, or None.
    objective
        ``"paper"``, ``"ml"`` or ``"linear"``.
    range_rms
        RMS of ``|a_i - p - R b_i| - d_i`` at the estimate (m).
    evaluations
        phi values examined by the branch and bound (0 for closed forms).
    status
        ``"ok"``: ``p`` and ``phi`` are an estimate (``ambiguous`` says whether it is the
        only one). ``"degenerate"`` (:func:`linear_relative_pose` only): its linear system
        is rank-deficient or so ill-conditioned that its solution lies beyond the ranges'
        reach (e.g. both robots driving straight, where the relative pose is unobservable to
        it); then ``p``, ``phi``, ``cost`` and ``range_rms`` are NaN, ``ambiguous`` is True and
        ``solutions`` is empty.
    message
        why the status is not ``"ok"`` ("" otherwise).
    """

    p: np.ndarray
    phi: float
    cost: float
    ambiguous: bool
    solutions: np.ndarray | None
    solution_costs: np.ndarray | None
    objective: str
    range_rms: float
    evaluations: int
    status: str = "ok"
    message: str = ""


# --------------------------------------------------------------------------------------------
# validation and costs
# --------------------------------------------------------------------------------------------


# Largest coordinate or range [m]: the search works with fourth powers of the scene's size,
# which overflowed (OverflowError) for positions of 1e308 m (found by the fuzz tests).
MAX_COORDINATE = 1e9


def _check_magnitude(name: str, x: np.ndarray) -> None:
    if x.size and np.abs(x).max() > MAX_COORDINATE:
        big = float(np.abs(x).max())
        raise ValueError(f"{name}: magnitudes at most {MAX_COORDINATE:g} m, got {big:g}")


def _check(a, b, d, min_n: int = 3):
    A = as_float_array(a, "a")
    B = as_float_array(b, "b")
    D = as_float_array(d, "d")
    if A.ndim != 2 or A.shape[1] != 2:
        raise ValueError(f"a must have shape (n, 2), got {A.shape}")
    if B.shape != A.shape:
        raise ValueError(f"b must have the shape of a {A.shape}, got {B.shape}")
    if D.shape != (A.shape[0],):
        raise ValueError(f"d must have shape ({A.shape[0]},) like a and b, got {D.shape}")
    for name, x in (("a", A), ("b", B), ("d", D)):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} must be finite")
    if np.any(D < 0):
        raise ValueError("ranges d must be non-negative")
    for name, x in (("a", A), ("b", B), ("d", D)):
        _check_magnitude(name, x)
    if A.shape[0] < min_n:
        raise ValueError(f"need at least {min_n} range measurements, got {A.shape[0]}")
    return A, B, D


def _check_p(p) -> np.ndarray:
    P = as_float_array(p, "p")
    if P.shape != (2,) or not np.all(np.isfinite(P)):
        raise ValueError(f"p: must be a finite (2,) position, got {P.tolist()}")
    _check_magnitude("p", P)
    return P


def _check_std(sigma, n: int, name: str) -> np.ndarray:
    """Non-negative standard deviations, a scalar or one per measurement, as an (n,) array."""
    s = as_float_array(sigma, name)
    try:
        s = np.broadcast_to(s, (n,))
    except ValueError:
        raise ValueError(f"{name}: must be a scalar or have shape ({n},), got {s.shape}") from None
    if not np.all(np.isfinite(s) & (s >= 0)):
        bad = s[~(np.isfinite(s) & (s >= 0))]
        raise ValueError(f"{name}: must be finite numbers >= 0, got {bad[:5].tolist()}")
    return s


def _ml_weights(s: np.ndarray, D: np.ndarray) -> np.ndarray:
    """The ML cost's squared-range weights ``1 / (s^2 (2 d + s)^2)``; a sigma so large (1e308)
    or small (1e-300) that they leave the float range made the search divide by a zero sum
    of weights (ZeroDivisionError in a numba kernel, found by the fuzz tests)."""
    with np.errstate(over="ignore", under="ignore", divide="ignore"):
        w = 1.0 / (s**2 * (2.0 * D + s) ** 2)
    if not np.all(np.isfinite(w) & (w > 0)):
        raise ValueError(
            "sigma: its weights 1 / (sigma^2 (2 d + sigma)^2) leave the float range "
            f"(sigma from {s.min():g} to {s.max():g} m)"
        )
    return w


def _check_sigma(sigma, n: int) -> np.ndarray | None:
    """Range standard deviations: None selects the paper's cost (25)."""
    return None if sigma is None else validate_weights(sigma, n, name="sigma", scalar=True)


def relpose_cost(
    a: ArrayLike,
    b: ArrayLike,
    d: ArrayLike,
    p: ArrayLike,
    phi: float,
    sigma: float | ArrayLike | None = None,
) -> float:
    """Eq. (25) at ``(p, phi)``, or the ML cost ``sum(((|a - p - R b| - d) / sigma)^2)``.

    Parameters
    ----------
    a, b : array_like, shape (n, 2)
        The robots' odometry positions, each in its own start frame (m).
    d : array_like, shape (n,)
        Measured ranges (m).
    p : array_like, shape (2,)
        B's start position in A's start frame (m), finite.
    phi : float
        B's start heading in A's start frame (rad), finite.
    sigma : float or array_like, shape (n,), optional
        Range standard deviations for the ML cost (finite, ``> 0``); None for eq. (25).

    Returns
    -------
    float
        ``sum_i (|a_i - p - R b_i|^2 - d_i^2)^2`` (m^4) or the ML cost (dimensionless).

    Raises
    ------
    ValueError
        If the arrays are not finite or of mismatched shapes, ``p`` is not a finite (2,)
        array, ``phi`` is not a finite number, or ``sigma`` is not finite and positive; a
        coordinate or range beyond :data:`MAX_COORDINATE`.

    Examples
    --------
    B's points land at (2, 0) and (2, 1), at distances 2 and ``sqrt(2)`` from A's:

    >>> a, b = [[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]]
    >>> f"{relpose_cost(a, b, [2.0, 2.0], [2.0, 0.0], 0.0):.6f}"  # (2 - 4)^2
    '4.000000'
    >>> f"{relpose_cost(a, b, [2.1, np.sqrt(2)], [2.0, 0.0], 0.0, sigma=0.1):.6f}"
    '1.000000'
    """
    A, B, D = _check(a, b, d, min_n=1)
    s = _check_sigma(sigma, len(D))
    P = _check_p(p)
    phi = validate_number(phi, "phi")
    c, sn = math.cos(phi), math.sin(phi)
    e = A - P - B @ np.array([[c, sn], [-sn, c]])
    rng = np.hypot(e[:, 0], e[:, 1])
    if s is None:
        return float(np.sum((rng**2 - D**2) ** 2))
    return float(np.sum(((rng - D) / s) ** 2))


# --------------------------------------------------------------------------------------------
# the inner problem: for fixed phi, the exact minimum over p of the squared-range cost
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Data:
    """Precomputed moments. With centred trajectories (weights w) and x = p - abar + R bbar,
    the squared-range residuals are r_i = |x - v_i|^2 - d_i^2 with v_i = at_i - R(phi) bt_i.
    Everything the inner problem needs is a quadratic form in m = (1, cos phi, sin phi),
    stored as coefficients Z of the monomials (1, c, s, c^2, cs, s^2)."""

    W: float
    abar: np.ndarray
    bbar: np.ndarray
    at: np.ndarray
    bt: np.ndarray
    d: np.ndarray
    Z: (
        np.ndarray
    )  # (6, 7): S00, S01, S11, g0, g1, ebar, sum w et^2 (S = sum w v v^T, g = sum w et v)
    lip0: float  # Lipschitz bound of sqrt(g): K(h) = 2 sqrt(lip0 + h lip1)
    lip1: float


# Picks the monomials (1, c, s, c^2, cs, s^2) of m^T (u v^T) m, m = (1, c, s), symmetrized.
_MONO = np.zeros((3, 3, 6))
for _k, (_a, _b) in enumerate([(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]):
    _MONO[_a, _b, _k] = _MONO[_b, _a, _k] = 1.0


def _prepare(A: np.ndarray, B: np.ndarray, D: np.ndarray, w: np.ndarray) -> _Data:
    W = float(w.sum())
    abar = w @ A / W
    bbar = w @ B / W
    at = A - abar
    bt = B - bbar
    jbt = np.column_stack([-bt[:, 1], bt[:, 0]])
    V = np.stack([at, -bt, -jbt], axis=-1)  # v_i = V_i m, (n, 2, 3)
    nb2 = np.sum(bt**2, 1)
    k = np.sum(at**2, 1) + nb2 - D**2
    E = np.column_stack([k, -2.0 * np.sum(at * bt, 1), -2.0 * np.sum(at * jbt, 1)])
    Ebar = w @ E / W
    Et = E - Ebar
    # sum_i w_i (u_i . m)(v_i . m) for the pairs giving S00, S01, S11, g0, g1, sum w et^2.
    U = np.stack([V[:, 0], V[:, 0], V[:, 1], V[:, 0], V[:, 1], Et])
    Vv = np.stack([V[:, 0], V[:, 1], V[:, 1], Et, Et, Et])
    outer = (U[..., :, None] * Vv[..., None, :]).reshape(6, len(w), 9)
    quad = (np.einsum("n,pnq->pq", w, outer) @ _MONO.reshape(9, 6)).T
    lin = np.array([Ebar[0], Ebar[1], Ebar[2], 0.0, 0.0, 0.0])
    Z = np.column_stack([quad[:, :5], lin, quad[:, 5]])
    return _Data(
        W=W,
        abar=abar,
        bbar=bbar,
        at=at,
        bt=bt,
        d=D,
        Z=Z,
        lip0=float(np.sum(w * D**2 * nb2)),
        lip1=float(np.sum(np.sqrt(w) * nb2)),
    )


def _inner(data: _Data, phi: np.ndarray, newton: int = 4):
    """For every phi: lower and upper bounds on g(phi) = min_x f(x, phi), the minimizer x and
    the upper bound's value.

    f(x) = W (|x|^2 + ebar)^2 + sum w (et_i - 2 x.v_i)^2 (the cross term vanishes because the
    data are centred). Its stationary points satisfy (mu I + 2 S) x = g with
    mu = W (|x|^2 + ebar); the global one has mu >= -2 sigma_min(S) (the hidden convexity of
    this generalized trust-region problem, with the lifted constraint rho = |x|^2), where the
    secular function psi(mu) = mu / W - ebar - |x(mu)|^2 is increasing and concave, so Newton
    from a point left of its root converges monotonically. Any such mu also gives the dual
    value d(mu) <= g(phi) and x(mu) a primal value >= g(phi): the bounds stay valid even if
    Newton stopped early, which is what the branch and bound needs.
    """
    phi = np.ascontiguousarray(phi, dtype=float)
    lower, upper, x = np.empty(len(phi)), np.empty(len(phi)), np.empty((len(phi), 2))
    _inner_kernel(data.Z, data.W, phi, newton, lower, upper, x)
    return lower, upper, x


@njit(cache=True)
def _primal(W, ebar, qe, g1, g2, sig1, sig2, x1, x2):
    xx = x1 * x1 + x2 * x2
    return (
        W * (xx + ebar) ** 2
        + qe
        - 4.0 * (g1 * x1 + g2 * x2)
        + 4.0 * (sig1 * x1 * x1 + sig2 * x2 * x2)
    )


@njit(cache=True)
def _inner_kernel(Z, W, phi, newton, lower, upper, x):
    """:func:`_inner` for every phi, into ``lower``, ``upper`` and ``x``."""
    m = len(phi)
    # Per phi, kept for the hard-case pass: x1, x2, short, g1, g2, sig1, sig2, ebar, qe, ca, sa.
    keep = np.empty((m, 11))
    v = np.empty(7)
    hard = False
    iw = 1.0 / W
    for q in range(m):
        c, sn = np.cos(phi[q]), np.sin(phi[q])
        for j in range(7):
            v[j] = Z[0, j] + c * Z[1, j] + sn * Z[2, j] + c * c * Z[3, j] + c * sn * Z[4, j]
            v[j] += sn * sn * Z[5, j]
        s00, s01, s11, ga, gb, ebar, qe = v[0], v[1], v[2], v[3], v[4], v[5], v[6]
        mean = 0.5 * (s00 + s11)
        rad = np.hypot(0.5 * (s00 - s11), s01)
        sig1, sig2 = mean + rad, max(mean - rad, 0.0)
        ang = 0.5 * np.arctan2(2.0 * s01, s00 - s11)
        ca, sa = np.cos(ang), np.sin(ang)
        g1 = ga * ca + gb * sa
        g2 = gb * ca - ga * sa
        delta = 2.0 * (sig1 - sig2)
        kappa = ebar + 2.0 * sig2 / W
        # In tau = mu + 2 sigma_min: psi = tau/W - kappa - g1^2/(tau + delta)^2 - g2^2/tau^2.
        # Start where psi <= 0 for sure: psi <= q - g_k^2 / (...)^2 below the upper end hi.
        g1s, g2s = g1 * g1, g2 * g2
        tiny = 1e-300 + 1e-15 * (abs(kappa) * W + sig1)
        hi = W * max(kappa, 0.0) + np.cbrt(W * (g1s + g2s)) + tiny
        rq = 1.0 / np.sqrt(max(hi / W - kappa, tiny))
        tau = max(max(min(hi, abs(g2) * rq), abs(g1) * rq - delta), tiny)
        for _ in range(newton):
            i1 = 1.0 / (tau + delta)
            i2 = 1.0 / tau
            a1, a2 = g1s * i1 * i1, g2s * i2 * i2
            psi = tau * iw - kappa - a1 - a2
            tau = max(tau - psi / (iw + 2.0 * (a1 * i1 + a2 * i2)), tiny)
        t1 = tau + delta
        x1 = g1 / t1
        x2 = g2 / tau
        mu = tau - 2.0 * sig2
        lower[q] = qe + 2.0 * mu * ebar - mu * mu / W - 2.0 * (g1 * g1 / t1 + g2 * g2 / tau)
        upper[q] = _primal(W, ebar, qe, g1, g2, sig1, sig2, x1, x2)
        # Hard case (g2 ~ 0, root at the pole of the secular function): the component along
        # the smallest eigenvector is free and takes up the constraint |x|^2 = mu / W - ebar.
        short = mu / W - ebar - x1 * x1
        hard |= short > x2 * x2
        k = keep[q]
        k[0], k[1], k[2], k[3], k[4], k[5] = x1, x2, short, g1, g2, sig1
        k[6], k[7], k[8], k[9], k[10] = sig2, ebar, qe, ca, sa
    for q in range(m):
        k = keep[q]
        x1, x2, ca, sa = k[0], k[1], k[9], k[10]
        if hard:
            # Once any heading is a hard case, every heading takes the filled point where it
            # is lower (either point is a valid upper bound).
            fill = math.copysign(math.sqrt(max(k[2], 0.0)), k[4] + 0.0)
            alt = _primal(W, k[7], k[8], k[3], k[4], k[5], k[6], x1, fill)
            if alt < upper[q]:
                x2, upper[q] = fill, alt
        x[q, 0] = x1 * ca - x2 * sa
        x[q, 1] = x1 * sa + x2 * ca
        lower[q] = max(lower[q], 0.0)
        upper[q] = max(upper[q], 0.0)


# --------------------------------------------------------------------------------------------
# local polish in (x, phi)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _evaluate_start(at, bt, d, bb, s, paper, y, grad, H):
    """Cost, gradient (into ``grad``) and convexified Hessian (into ``H``) at one start
    y = (x1, x2, phi) (centred coordinates). Paper cost: residuals r_i = |e_i|^2 - d_i^2;
    ML (``paper`` False): r_i = (|e_i| - d_i) / s_i; e_i = x - at_i + R(phi) bt_i."""
    c, sn = np.cos(y[2]), np.sin(y[2])
    f = 0.0
    g0 = g1 = g2 = 0.0
    n00 = n01 = n02 = n11 = n12 = n22 = 0.0
    s0 = s1 = s2 = s3 = s4 = s5 = 0.0
    for i in range(d.shape[0]):
        rbx = c * bt[i, 0] - sn * bt[i, 1]
        rby = sn * bt[i, 0] + c * bt[i, 1]
        ex = y[0] - at[i, 0] + rbx
        ey = y[1] - at[i, 1] + rby
        lever = -ex * rby + ey * rbx  # e . (d e / d phi), d e / d phi = (-rby, rbx)
        if paper:
            r = ex * ex + ey * ey - d[i] * d[i]
            # half the residual gradient; the residual Hessian's pieces weighted by r
            q0, q1, q2 = ex, ey, lever
            s0 += r
            s1 -= r * rby
            s2 += r * rbx
            s3 += r * (bb[i] - (ex * rbx + ey * rby))
            wg, wn = 4.0 * r, 8.0
        else:
            nr = max(np.sqrt(ex * ex + ey * ey), 1e-300)
            r = (nr - d[i]) / s[i]
            ux, uy, ut = ex / nr, ey / nr, lever / nr
            q0, q1, q2 = ux / s[i], uy / s[i], ut / s[i]
            # sum rho_i Hessian(rho_i): Hessian |e| = G^T (I - u u^T) G / |e| with G = [I | t],
            # plus u . d^2e/dphi^2 = -u . R bt in (phi, phi); weights rho / (sigma |e|).
            w = r / (s[i] * nr)
            s0 += w * (1.0 - ux * ux)
            s1 += w * (1.0 - uy * uy)
            s2 -= w * ux * uy
            s3 += w * (-rby - ux * ut)
            s4 += w * (rbx - uy * ut)
            s5 += w * (bb[i] - ut * ut - (ex * rbx + ey * rby))
            wg, wn = 2.0 * r, 2.0
        f += r * r
        g0 += wg * q0
        g1 += wg * q1
        g2 += wg * q2
        n00 += wn * q0 * q0
        n01 += wn * q0 * q1
        n02 += wn * q0 * q2
        n11 += wn * q1 * q1
        n12 += wn * q1 * q2
        n22 += wn * q2 * q2
    grad[0], grad[1], grad[2] = g0, g1, g2
    if paper:
        h00, h11 = n00 + 4.0 * s0, n11 + 4.0 * s0
        h01, h02, h12, h22 = n01, n02 + 4.0 * s1, n12 + 4.0 * s2, n22 + 4.0 * s3
    else:
        h00, h11, h22 = n00 + 2.0 * s0, n11 + 2.0 * s1, n22 + 2.0 * s5
        h01, h02, h12 = n01 + 2.0 * s2, n02 + 2.0 * s3, n12 + 2.0 * s4
    # The exact Hessian where it is positive definite (Sylvester's criterion), else the
    # Gauss-Newton one: Newton's quadratic convergence near a minimum, a descent direction
    # away from it.
    m2 = h00 * h11 - h01 * h01
    det = (
        h00 * (h11 * h22 - h12 * h12)
        - h01 * (h01 * h22 - h12 * h02)
        + h02 * (h01 * h12 - h11 * h02)
    )
    if not (h00 > 0.0 and m2 > 0.0 and det > 0.0):
        h00, h01, h02, h11, h12, h22 = n00, n01, n02, n11, n12, n22
    H[0, 0], H[0, 1], H[0, 2] = h00, h01, h02
    H[1, 0], H[1, 1], H[1, 2] = h01, h11, h12
    H[2, 0], H[2, 1], H[2, 2] = h02, h12, h22
    return f


@njit(cache=True)
def _solve3(A, b, out):
    """out = A^-1 b for a 3 x 3 system, Gaussian elimination with partial pivoting."""
    M = A.copy()
    v = b.copy()
    for k in range(3):
        p = k
        for i in range(k + 1, 3):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if p != k:
            for j in range(3):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            v[k], v[p] = v[p], v[k]
        for i in range(k + 1, 3):
            m = M[i, k] / M[k, k]
            for j in range(k, 3):
                M[i, j] -= m * M[k, j]
            v[i] -= m * v[k]
    for k in range(2, -1, -1):
        acc = v[k]
        for j in range(k + 1, 3):
            acc -= M[k, j] * out[j]
        out[k] = acc / M[k, k]


@njit(cache=True)
def _polish_kernel(at, bt, d, s, paper, y, iters, prune, prune_scale, prune_offset, f, H):
    """Levenberg-Marquardt with the exact Hessian from every start of ``y`` (S, 3) in lockstep
    (in place; costs into ``f`` (S,), convexified Hessians into ``H`` (S, 3, 3)). ``prune``:
    from the second iteration, stop once every start is converged or above
    ``prune_scale * best + prune_offset``."""
    S, n = y.shape[0], d.shape[0]
    bb = np.empty(n)
    ftol = 0.0
    for i in range(n):
        bb[i] = bt[i, 0] * bt[i, 0] + bt[i, 1] * bt[i, 1]
        ftol += d[i] ** 4
    ftol = 1e-30 * ftol if paper else 1e-30
    grad = np.empty((S, 3))
    lam = np.full(S, 1e-6)
    done = np.zeros(S, np.bool_)
    for k in range(S):
        f[k] = _evaluate_start(at, bt, d, bb, s, paper, y[k], grad[k], H[k])
    damped = np.empty((3, 3))
    step = np.empty(3)
    trial = np.empty(3)
    g2 = np.empty(3)
    H2 = np.empty((3, 3))
    for it in range(iters):
        for k in range(S):
            if done[k]:
                continue
            tr = (H[k, 0, 0] + H[k, 1, 1] + H[k, 2, 2]) / 3.0
            damped[:, :] = H[k]
            for j in range(3):
                damped[j, j] += lam[k] * (tr + 1e-300)
            _solve3(damped, -grad[k], step)
            # A predicted decrease at rounding level means converged (saves the confirming
            # step).
            dec = -0.5 * (grad[k, 0] * step[0] + grad[k, 1] * step[1] + grad[k, 2] * step[2])
            if dec <= 1e-14 * f[k] + ftol:
                done[k] = True
                continue
            for j in range(3):
                trial[j] = y[k, j] + step[j]
            f2 = _evaluate_start(at, bt, d, bb, s, paper, trial, g2, H2)
            # Converged when a step changes the cost or the point only at rounding level (an
            # accepted or a rejected one: at the minimum rounding may reject the last step).
            ymax = max(abs(y[k, 0]), abs(y[k, 1]), abs(y[k, 2]))
            smax = max(abs(step[0]), abs(step[1]), abs(step[2]))
            small = abs(f[k] - f2) <= 1e-13 * f[k] + ftol or smax <= 1e-12 * (1.0 + ymax)
            if f2 <= f[k]:
                y[k, :] = trial
                f[k] = f2
                grad[k, :] = g2
                H[k, :, :] = H2
                lam[k] = max(lam[k] * 0.1, 1e-15)
            else:
                lam[k] *= 10.0
            if small or lam[k] > 1e10:
                done[k] = True
        if done.all():
            break
        if prune and it >= 1:
            cut = prune_scale * f.min() + prune_offset
            # The best and every start that could tie it have converged; the others cannot
            # change the answer.
            if np.all(done | (f > cut)):
                break


def _polish(
    data: _Data,
    y: np.ndarray,
    s: np.ndarray | None,
    prune: tuple[float, float] | None = None,
    iters: int = 40,
):
    """Levenberg-Marquardt with the exact Hessian in (x, phi) from several starts at once (the
    residuals are far from zero at a noisy minimum, where Gauss-Newton converges slowly).
    ``prune = (scale, offset)``: after a few iterations, starts above ``scale * best + offset``
    need not converge. Returns the points (phi wrapped), their costs and convexified Hessians.
    """
    y = np.array(y, dtype=float)
    f = np.empty(len(y))
    H = np.empty((len(y), 3, 3))
    scale, offset = (1.0, 0.0) if prune is None else prune
    _polish_kernel(
        data.at,
        data.bt,
        data.d,
        np.ones(len(data.d)) if s is None else s,
        s is None,
        y,
        iters,
        prune is not None,
        scale,
        offset,
        f,
        H,
    )
    y[:, 2] = wrap_angle(y[:, 2])
    return y, f, H


# --------------------------------------------------------------------------------------------
# the global search
# --------------------------------------------------------------------------------------------


def _ml_values(data: _Data, x: np.ndarray, phi: np.ndarray, s: np.ndarray, refine: bool = True):
    """ML cost sum(((|x - v_i(phi)| - d_i) / s_i)^2) at (x, phi) pairs (centred coordinates),
    with ``refine`` after one Gauss-Newton step in x (kept where it lowers the cost): an upper
    bound of the ML inner minimum at each phi, and the point attaining it."""
    c, sn = np.cos(phi)[:, None], np.sin(phi)[:, None]
    bt = data.bt
    vx = data.at[:, 0] - (c * bt[:, 0] - sn * bt[:, 1])
    vy = data.at[:, 1] - (sn * bt[:, 0] + c * bt[:, 1])

    def at(x):
        ex, ey = x[:, :1] - vx, x[:, 1:] - vy
        r = np.maximum(np.sqrt(ex * ex + ey * ey), 1e-300)
        res = (r - data.d) / s
        return ex, ey, r, res, np.einsum("gn,gn->g", res, res)

    ex, ey, r, res, f = at(x)
    if not refine:
        return f, x
    jx, jy = ex / (r * s), ey / (r * s)
    a11, a12, a22 = np.sum(jx * jx, 1), np.sum(jx * jy, 1), np.sum(jy * jy, 1)
    b1, b2 = np.sum(jx * res, 1), np.sum(jy * res, 1)
    damp = 1e-9 * (a11 + a22) + 1e-300
    det = (a11 + damp) * (a22 + damp) - a12 * a12
    step = (
        np.column_stack([(a22 + damp) * b1 - a12 * b2, (a11 + damp) * b2 - a12 * b1]) / det[:, None]
    )
    x2 = x - step
    f2 = at(x2)[4]
    better = f2 < f
    return np.where(better, f2, f), np.where(better[:, None], x2, x)


class _HeadingSearch:
    """The bounds used by :func:`_branch_and_bound`: the inner problem at sampled headings,
    the Lipschitz rate of ``sqrt(g)`` and the cut-offs below which a cell survives. Keeps the
    best ML value seen (ML cost only), on which the ML cut-off depends."""

    def __init__(self, data: _Data, s: np.ndarray | None, margin_fn) -> None:
        self.data, self.s, self.margin_fn = data, s, margin_fn
        self.ml_best = math.inf

    def rate(self, h: np.ndarray) -> np.ndarray:
        return 2.0 * np.sqrt(self.data.lip0 + h * self.data.lip1)

    def evaluate(self, phi: np.ndarray):
        lo, up, x = _inner(self.data, phi)
        if self.s is not None:
            ml = float(_ml_values(self.data, x, phi, self.s, refine=False)[0].min())
            self.ml_best = min(self.ml_best, ml)
        return lo, up, x

    def cutoffs(self, best: float) -> tuple[float, float]:
        """(split below, keep below) on the cells' lower bounds of ``sqrt(g)``."""
        if self.s is None:
            return math.sqrt(best), math.sqrt(best + self.margin_fn(best))
        m = self.ml_best + self.margin_fn(self.ml_best)
        eps = float(np.max(self.s * (math.sqrt(m) + 1.0) / (2.0 * self.data.d + self.s)))
        cut = (1.0 + eps) * math.sqrt(m)
        return cut, cut


def _refine_headings(search: _HeadingSearch):
    """The grid of headings refined level by level: returns every sample's phi, inner
    minimizer x and upper bound, the sample indices at the ends of surviving (or parked)
    cells, and whether the cap on cells was hit with the paper cost (a flat cost)."""
    phis = np.linspace(-math.pi, math.pi, _GRID, endpoint=False)
    lo, up, xs = search.evaluate(phis)
    P, X = [phis], [xs]
    count = _GRID
    # Cells: left and right sample indices and width (the grid is periodic).
    cl = np.arange(_GRID)
    cr = np.roll(cl, -1)
    width = np.full(_GRID, _TWO_PI / _GRID)
    lo_all, up_all = lo, up
    best = float(up.min())
    flat = False
    parked = []
    for level in range(_LEVELS + 1):
        ul, ur = up_all[cl], up_all[cr]
        k = np.maximum(search.rate(np.sqrt(ul)), search.rate(np.sqrt(ur)))
        lb = 0.5 * (np.sqrt(lo_all[cl]) + np.sqrt(lo_all[cr]) - k * width)
        split_cut, keep_cut = search.cutoffs(best)
        refine = lb <= split_cut
        park = ~refine & (lb <= keep_cut)
        parked.append(np.concatenate([cl[park], cr[park]]))
        cl, cr, width = cl[refine], cr[refine], width[refine]
        if level == _LEVELS or len(cl) == 0:
            break
        if len(cl) * _SPLIT > _MAX_CELLS:
            # Paper cost: that many cells within the bound means a flat cost. ML: the bound
            # (1 + eps)^2 is loose when ranges are short compared with sigma; every end of a
            # surviving cell becomes a start instead.
            flat = search.s is None
            break
        # _SPLIT - 1 new samples inside each cell, evaluated in one batch.
        frac = np.arange(1, _SPLIT) / _SPLIT
        sub = width / _SPLIT
        new = wrap_angle((np.concatenate(P)[cl][:, None] + width[:, None] * frac).ravel())
        lo_m, up_m, x_m = search.evaluate(new)
        P.append(new)
        X.append(x_m)
        lo_all = np.concatenate([lo_all, lo_m])
        up_all = np.concatenate([up_all, up_m])
        best = min(best, float(up_m.min()))
        im = (count + np.arange(len(new))).reshape(len(cl), _SPLIT - 1)
        count += len(new)
        ends = np.column_stack([cl, im, cr])  # (cells, _SPLIT + 1) sample indices
        cl, cr = ends[:, :-1].ravel(), ends[:, 1:].ravel()
        width = np.repeat(sub, _SPLIT)
    ends = np.unique(np.concatenate([cl, cr] + parked))
    return np.concatenate(P), np.concatenate(X), up_all, ends, flat


def _ml_starts(data, s, phi_all, x_all, ends, idx) -> np.ndarray:
    """ML starts: the ML values after a Gauss-Newton step from the squared-range minimizers at
    the ends of the surviving cells; their local minima along phi join the starts ``idx``
    (the two profiles' minima can sit in different cells when some ranges are short compared
    with sigma), and every start uses its refined point, best ML value first."""
    ends = ends[np.argsort(phi_all[ends])]
    ml, xm = _ml_values(data, x_all[ends], phi_all[ends], s)
    loc = (ml <= np.roll(ml, 1)) & (ml <= np.roll(ml, -1))
    pick = np.flatnonzero(loc | np.isin(ends, idx))
    pick = pick[np.argsort(ml[pick])][:64]
    extra = idx[~np.isin(idx, ends)]
    return np.concatenate(
        [
            np.column_stack([xm[pick], phi_all[ends[pick]]]),
            np.column_stack([x_all[extra], phi_all[extra]]),
        ]
    )


def _branch_and_bound(data: _Data, s: np.ndarray | None, margin_fn):
    """Certified search over phi of the (weighted) squared-range cost f = sum w r_i^2.

    h(phi) = sqrt(g(phi)), g(phi) = min_x f, changes at most at the rate
    K(h) = 2 sqrt(sum w d^2 |bt|^2 + h sum sqrt(w) |bt|^2) (Cauchy-Schwarz on
    dg/dphi = sum 2 w r_i dr_i/dphi with |dr_i/dphi| <= 2 |x - v_i| |bt_i| and
    |x - v_i|^2 = d_i^2 + r_i at the inner minimizer; Danskin's theorem where the minimizer
    jumps), so a cell [phi_j, phi_j+1] holds no value below (h_j + h_j+1 - K Delta) / 2 with
    h from the dual lower bounds and K from the primal upper bounds of :func:`_inner`.

    Paper cost (w = 1): cells that may hold a value below the best upper bound are split into
    _SPLIT, cells that may only come within the tie margin are kept as they are, the rest are
    discarded.

    ML cost (s given, w = 1 / (s^2 (2 d + s)^2)): w r_i^2 = rho_i^2 (1 + s_i (rho_i - 1) /
    (2 d_i + s_i))^2 for the ML residuals rho_i = (|e_i| - d_i) / s_i. At the ML optimum
    sum rho^2 <= m (any ML value found, plus the tie margin), so there the factor is at most
    (1 + eps)^2 with eps = max s (sqrt(m) + 1) / (2 d + s), and g(phi*) <= (1 + eps)^2 m:
    every cell whose bound exceeds that is discarded, the rest are split. The ML optimum's
    heading is therefore never discarded.

    Returns starts (k, 3) = (x, phi): the samples at the ends of surviving cells that are local
    minima along phi (of the squared-range values, and for ML also of the ML values after one
    Gauss-Newton step from the squared-range minimizers, which are then the starts, best
    first) and the best samples; the number of samples; and whether the cap on cells was hit
    with the paper cost (a flat cost).
    """
    phi_all, x_all, up_all, ends, flat = _refine_headings(_HeadingSearch(data, s, margin_fn))
    # Starts: samples at the ends of surviving cells that are local minima along phi.
    order = np.argsort(phi_all)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    us = up_all[order]
    locmin = (us <= np.roll(us, 1)) & (us <= np.roll(us, -1))
    idx = ends[locmin[rank[ends]]] if len(ends) else np.zeros(0, int)
    idx = np.unique(np.append(idx, int(np.argmin(up_all))))
    if s is not None:
        return _ml_starts(data, s, phi_all, x_all, ends, idx), len(phi_all), flat
    if len(idx) > 64:
        idx = idx[np.argsort(up_all[idx])[:64]]
    return np.column_stack([x_all[idx], phi_all[idx]]), len(phi_all), flat


def _trilateration_starts(data: _Data, y: np.ndarray, s: np.ndarray, keep: int = 2):
    """For the headings of ``y``: the ``keep`` best pairwise intersections of the range circles
    (centres v_i(phi), radii d_i) under the ML cost. With short ranges and large sigma the ML
    trilateration at one heading can have a second basin that no squared-range minimizer (or
    its reflection) falls into; its minimum lies near such intersections."""
    n = len(data.d)
    i, j = np.triu_indices(n, 1)
    c, sn = np.cos(y[:, 2])[:, None], np.sin(y[:, 2])[:, None]
    bt = data.bt
    v = np.stack(
        [
            data.at[:, 0] - (c * bt[:, 0] - sn * bt[:, 1]),
            data.at[:, 1] - (sn * bt[:, 0] + c * bt[:, 1]),
        ],
        axis=-1,
    )  # (H, n, 2)
    ci, cj = v[:, i], v[:, j]
    ri, rj = data.d[i], data.d[j]
    delta = cj - ci
    dist = np.maximum(np.sqrt(np.sum(delta * delta, -1)), 1e-12)
    along = (ri**2 - rj**2 + dist**2) / (2.0 * dist)
    h = np.sqrt(np.maximum(ri**2 - along**2, 0.0))
    unit = delta / dist[..., None]
    base = ci + along[..., None] * unit
    perp = np.stack([-unit[..., 1], unit[..., 0]], -1) * h[..., None]
    pts = np.concatenate([base + perp, base - perp], axis=1)  # (H, 2 pairs, 2)
    e = pts[:, :, None, :] - v[:, None]
    res = (np.sqrt(np.sum(e * e, -1)) - data.d) / s
    f = np.einsum("hkn,hkn->hk", res, res)
    best = np.argsort(f, axis=1)[:, :keep]
    x = np.take_along_axis(pts, best[..., None], axis=1).reshape(-1, 2)
    return np.column_stack([x, np.repeat(y[:, 2], keep)])


def _reflect_start(data: _Data, y: np.ndarray) -> np.ndarray:
    """Reflect x in the principal axis of the anchors v_i(phi) (through their centroid, the
    origin of the centred coordinates)."""
    c, sn = np.cos(y[:, 2]), np.sin(y[:, 2])
    mono = np.stack([np.ones_like(c), c, sn, c * c, c * sn, sn * sn], axis=-1)
    s00, s01, s11 = (mono @ data.Z[:, :3]).T
    ang = 0.5 * np.arctan2(2.0 * s01, s00 - s11)
    u = np.column_stack([np.cos(ang), np.sin(ang)])
    x = y[:, :2]
    out = y.copy()
    out[:, :2] = 2.0 * np.sum(x * u, 1)[:, None] * u - x
    return out


def _to_original(data: _Data, y: np.ndarray) -> np.ndarray:
    """(x, phi) in centred coordinates -> (p_x, p_y, phi): p = x + abar - R(phi) bbar."""
    c, sn = np.cos(y[:, 2]), np.sin(y[:, 2])
    bx, by = data.bbar
    px = y[:, 0] + data.abar[0] - (c * bx - sn * by)
    py = y[:, 1] + data.abar[1] - (sn * bx + c * by)
    return np.column_stack([px, py, y[:, 2]])


def _distinct(sol: np.ndarray, cost: np.ndarray, scale: float):
    order = np.argsort(cost, kind="stable")
    keep: list[int] = []
    for o in order:
        if all(
            abs(float(wrap_angle(sol[o, 2] - sol[k, 2]))) > 1e-6
            or np.max(np.abs(sol[o, :2] - sol[k, :2])) > 1e-6 * scale
            for k in keep
        ):
            keep.append(int(o))
    return np.array(keep, dtype=int)


def _minimal_case_poses(A: np.ndarray, B: np.ndarray, D: np.ndarray, scale: float):
    """n = 3: every exact pose from :func:`~teamloc.estimators.landmarks.triangle_on_circles`
    (anchors a_i, radii d_i, the rigid triangle b), or None when there is none."""
    # Parametrise the largest range circle (a zero range would be a point, not a circle).
    o = np.roll(np.arange(3), -int(np.argmax(D)))
    if min(np.hypot(*(B[o[1]] - B[o[0]])), np.hypot(*(B[o[2]] - B[o[0]]))) > 1e-9 * scale:
        sol = triangle_on_circles(A[o], D[o], B[o])
        ok = sol.residual <= 1e-7 * scale
        if np.any(ok):
            return sol.poses[ok]
    return None


def _exact_result(A, B, D, exact: np.ndarray, s, all_solutions: bool) -> RelativePoseResult:
    """The minimal case's exact poses, best cost first; several make the result ambiguous."""
    costs = np.array([relpose_cost(A, B, D, q[:2], q[2], s) for q in exact])
    order = np.argsort(costs, kind="stable")
    exact, costs = exact[order], costs[order]
    best = exact[0]
    return RelativePoseResult(
        p=best[:2].copy(),
        phi=float(wrap_angle(best[2])),
        cost=float(costs[0]),
        ambiguous=bool(len(exact) > 1),
        solutions=exact if all_solutions else None,
        solution_costs=costs if all_solutions else None,
        objective="paper" if s is None else "ml",
        range_rms=_range_rms(A, B, D, best),
        evaluations=0,
    )


@dataclass(frozen=True)
class _TieMargin:
    """How far above the best cost another minimum still ties it: ``threshold`` noise
    variances (ML: chi-square units; paper cost: the estimated residual variance
    ``best / dof``), plus ``atol`` for rounding."""

    threshold: float
    dof: int
    atol: float
    paper: bool

    def __call__(self, best: float) -> float:
        var = best / self.dof if self.paper else 1.0
        return self.threshold * var + self.atol

    def prune(self) -> tuple[float, float]:
        """``(scale, offset)`` with ``best + 2 margin(best) = scale * best + offset``."""
        if self.paper:
            return (1.0 + 2.0 * self.threshold / self.dof, 2.0 * self.atol)
        return (1.0, 2.0 * (self.threshold + self.atol))


def _search_starts(data: _Data, s: np.ndarray | None, margin: _TieMargin):
    """Starts of the polish: the branch and bound's, their reflections, and for ML with short
    ranges the best circle intersections. Also the number of headings sampled and whether
    the cost is flat."""
    starts, nev, flat = _branch_and_bound(data, s, margin)
    # The search keeps one inner minimizer per heading; a tied one at the same heading (the
    # mirror of x in the anchors' line when v_i(phi) are nearly collinear, e.g. straight-line
    # motion at constant speeds) is reached from the reflected start.
    starts = np.concatenate([starts, _reflect_start(data, starts)])
    if s is not None and np.max(s / np.maximum(data.d, 1e-300)) > 0.25:
        # Only ranges within a few sigma make the ML and squared-range inner problems differ
        # enough to hide an ML basin from the starts above.
        starts = np.concatenate([starts, _trilateration_starts(data, starts[:2], s)])
    return starts, nev, flat


def _flat_minimum(data: _Data, H: np.ndarray, scale: float) -> bool:
    """A flat direction of the cost at the minimum (Hessian ``H``, phi scaled by the
    trajectory size), or a trajectory of B too short to fix phi."""
    lscale = float(np.sqrt(np.mean(np.sum(data.bt**2, 1)))) + 1e-300
    Hs = H * np.array([1.0, 1.0, 1.0 / lscale])[:, None] * np.array([1.0, 1.0, 1.0 / lscale])
    ev = np.linalg.eigvalsh(0.5 * (Hs + Hs.T))
    return bool(ev[0] <= 1e-9 * max(ev[-1], 1e-300) or lscale < 1e-9 * scale)


def _searched_result(
    A, B, D, s, scale: float, all_solutions: bool, ambiguity_threshold: float
) -> RelativePoseResult:
    """The global search of :func:`relative_pose_from_ranges` and the polish of its starts."""
    n = len(D)
    # Squared-range weights: 1 for (25); for ML 1 / (s^2 (2 d + s)^2), the first-order
    # equivalent 1 / (4 s^2 d^2) kept finite for ranges short compared with sigma.
    w = np.ones(n) if s is None else _ml_weights(s, D)
    data = _prepare(A, B, D, w)
    margin = _TieMargin(
        threshold=ambiguity_threshold,
        dof=max(n - 3, 1),
        atol=1e-20 * n * scale**4 if s is None else 1e-20 * n,
        paper=s is None,
    )
    starts, nev, flat = _search_starts(data, s, margin)
    y, f, H = _polish(data, starts, s, None if all_solutions else margin.prune())
    sol = _to_original(data, y)
    keep = _distinct(sol, f, scale)
    sol, f, H = sol[keep], f[keep], H[keep]
    tie = len(f) > 1 and f[1] <= f[0] + margin(float(f[0]))
    best = sol[0]
    return RelativePoseResult(
        p=best[:2].copy(),
        phi=float(best[2]),
        cost=float(f[0]),
        ambiguous=bool(tie or _flat_minimum(data, H[0], scale) or flat),
        solutions=sol if all_solutions else None,
        solution_costs=f if all_solutions else None,
        objective="paper" if s is None else "ml",
        range_rms=_range_rms(A, B, D, best),
        evaluations=nev,
    )


def relative_pose_from_ranges(
    a: ArrayLike,
    b: ArrayLike,
    d: ArrayLike,
    sigma: float | ArrayLike | None = None,
    all_solutions: bool = False,
    *,
    ambiguity_threshold: float = 1.0,
) -> RelativePoseResult:
    """Relative pose of robot B's start frame in robot A's, from ranges and both odometries.

    Problem 2, Sec. VI and VIII-B: the global minimum of the paper's cost (25) or of the
    maximum-likelihood cost, over ``(p, phi)`` with ``b_in_A = p + R(phi) b``.

    Parameters
    ----------
    a : array_like, shape (n, 2)
        A's positions in A's start frame (odometry), metres.
    b : array_like, shape (n, 2)
        B's positions in B's start frame (odometry), metres.
    d : array_like, shape (n,)
        Measured ranges between A and B at the same instants, metres, ``n >= 3``.
    sigma : float or array_like, shape (n,), optional
        None for the paper's cost (25); a range standard deviation for the maximum-likelihood
        cost. With odometry noise, use the effective range standard deviation
        ``sqrt(sigma_range^2 + sigma_odom_a^2 + sigma_odom_b^2)`` (per-axis odometry
        variances; :func:`relpose_crlb` uses the same model).
    all_solutions : bool, optional
        Return every distinct minimum found in ``solutions`` (n = 3: every exact solution of
        the minimal case).
    ambiguity_threshold : float, optional
        A second minimum whose cost exceeds the best by at most this many noise variances (ML:
        chi-square units; paper cost: units of the estimated residual variance
        ``cost / (n - 3)``) makes the result ``ambiguous``; a finite number ``>= 0``.

    Returns
    -------
    RelativePoseResult
        The pose, its cost, the ambiguity flag and (on request) every minimum found.

    Raises
    ------
    ValueError
        If ``a``, ``b``, ``d`` are not finite arrays of matching shapes with ``n >= 3`` (and
        within :data:`MAX_COORDINATE`), a range is negative, ``sigma`` is not finite and
        positive (or so far from 1 that its weights leave the float range), or
        ``ambiguity_threshold`` is not a finite number ``>= 0`` (one line naming it).

    Notes
    -----
    The paper minimizes (25) by SOS relaxation (17 s per solve). Here the problem is reduced
    to one dimension: for a fixed heading phi, (25) is a squared-range trilateration in p whose
    global minimum is a generalized trust-region problem solved exactly through its secular
    equation (:func:`_inner`), with dual lower bounds. A branch and bound over phi with a
    rigorous Lipschitz bound on ``sqrt(min_p cost)`` (:func:`_branch_and_bound`) discards every
    heading cell that cannot beat the best value found, down to cells of 2 pi / 1024; every
    surviving local minimum is polished by Levenberg-Marquardt with the exact Hessian in
    (p, phi). The result is the global minimum of (25) up to that resolution (a basin narrower
    than a final cell that does not contain the sampled minimum of its cell is the only way to
    miss it). For the ML cost the search runs on the squared-range cost weighted by
    1 / (sigma^2 (2 d + sigma)^2), its first-order equivalent, which is within a known factor
    of the ML cost wherever the ML residuals are bounded by the best ML value
    found (see :func:`_branch_and_bound`): the search keeps every heading cell that this bound
    cannot exclude, so the ML optimum's heading survives. The ML polish starts from the local
    minima, among the surviving cells' ends, of both profiles (ML values after a Gauss-Newton
    step in p), and, when some range is below four sigma, for the two best headings also from
    the best pairwise intersections of the range circles, because with ranges short
    compared with sigma the ML trilateration at one heading can have a second basin. The
    heading bound itself is rigorous; that the starts reach the global minimum is checked
    against a dense search over headings in the tests.

    n = 3 is the minimal case, the three-agent problem of Sec. IV-C with the anchors a_i, radii
    d_i and the rigid triangle b (chirality fixed, B's frame is not mirrored): every exact
    solution comes from :func:`teamloc.estimators.landmarks.triangle_on_circles` (at most 6);
    if there is none (inconsistent data) the search above returns the least-squares pose.

    For n >= 4 the solution is unique generically (Corollary 1). Non-generic data are
    ``ambiguous``: both robots on straight lines (the reflection of B's path in A's line gives a
    second exact solution; at constant speeds the ranges are a quadratic in time and there are
    four, not the paper's two), equal displacements of both robots (the paper's Fig. 3(b): then
    B's position relative to A never changes and p is only known up to a circle), a robot
    standing still (phi, or the rotation about A, unobservable). The search keeps one inner
    minimizer per heading, so a tie at the same heading (the second and fourth straight-line
    solutions) is reached from the start reflected in the anchors' principal axis.

    Examples
    --------
    Noise-free ranges between two robots on curved paths recover B's start pose exactly:

    >>> from teamloc.geometry import rot2
    >>> t = np.linspace(0.0, 3.0, 8)
    >>> a = np.column_stack([t, 0.3 * t**2])
    >>> b = np.column_stack([np.sin(t), 1.0 - np.cos(t)])
    >>> p, phi = np.array([4.0, -1.0]), 0.8
    >>> b_in_a = p + b @ rot2(phi).T
    >>> res = relative_pose_from_ranges(a, b, np.linalg.norm(a - b_in_a, axis=1))
    >>> np.round(res.p, 6).tolist(), f"{res.phi:.6f}", res.ambiguous
    ([4.0, -1.0], '0.800000', False)
    """
    A, B, D = _check(a, b, d)
    s = _check_sigma(sigma, len(D))
    ambiguity_threshold = validate_number(ambiguity_threshold, "ambiguity_threshold", at_least=0.0)
    scale = float(max(np.abs(A).max(), np.abs(B).max(), D.max(), 1e-12))
    exact = _minimal_case_poses(A, B, D, scale) if len(D) == 3 else None
    if exact is not None:
        return _exact_result(A, B, D, exact, s, all_solutions)
    return _searched_result(A, B, D, s, scale, all_solutions, ambiguity_threshold)


def _range_rms(A, B, D, q) -> float:
    c, sn = math.cos(q[2]), math.sin(q[2])
    e = A - q[:2] - B @ np.array([[c, sn], [-sn, c]])
    return float(np.sqrt(np.mean((np.hypot(e[:, 0], e[:, 1]) - D) ** 2)))


# --------------------------------------------------------------------------------------------
# baseline and bound
# --------------------------------------------------------------------------------------------


def linear_relative_pose(a: ArrayLike, b: ArrayLike, d: ArrayLike) -> RelativePoseResult:
    """Linear baseline in the style of Zhou and Roumeliotis (T-RO 2008).

    Expanding ``|a_i - p - R b_i|^2 = d_i^2`` gives equations linear in
    ``z = (|p|^2, p, R^T p, cos phi, sin phi)``::

        |p|^2 - 2 a_i.p + 2 b_i.(R^T p) - 2 cos(phi) a_i.b_i + 2 sin(phi) a_i x b_i
            = d_i^2 - |a_i|^2 - |b_i|^2,

    solved by least squares ignoring the constraints between the entries of z (n >= 7); with
    n = 6, or another one-dimensional null space that moves the heading, the null direction
    is fixed by ``cos^2 + sin^2 = 1`` (the root with the lower cost (25)).
    ``phi = atan2(sin, cos)``. When one robot drives straight (or along an axis of its frame)
    the system loses rank but the heading and ``p`` (or ``R^T p``, then ``p = R (R^T p)``)
    stay determined.

    Parameters
    ----------
    a, b : array_like, shape (n, 2)
        The robots' odometry positions, each in its own start frame (m), ``n >= 6``.
    d : array_like, shape (n,)
        Measured ranges (m).

    Returns
    -------
    RelativePoseResult
        ``cost`` is (25) at the estimate; ``ambiguous`` flags a rank-deficient system (e.g.
        straight-line motion); ``solutions`` holds the candidate poses. ``status`` is
        ``"degenerate"`` when the system cannot determine the pose: it is rank-deficient and
        its null directions leave the heading, or both ``p`` and ``R^T p``, free (both robots
        driving straight: rank 3 or 4; a robot standing still), or it is so ill-conditioned
        that its solution lies beyond the ranges' reach (``|p| > 10 max_i (|a_i| + |b_i| +
        d_i)``). ``p``, ``phi``, ``cost`` and ``range_rms`` are then NaN, ``solutions`` is
        empty and ``message`` says why.

    Raises
    ------
    ValueError
        If the arrays are not finite, beyond :data:`MAX_COORDINATE`, of mismatched shapes, or
        ``n < 6``.

    Examples
    --------
    >>> from teamloc.geometry import rot2
    >>> t = np.linspace(0.0, 3.0, 8)
    >>> a = np.column_stack([t, 0.3 * t**2])
    >>> b = np.column_stack([np.sin(t), 1.0 - np.cos(t)])
    >>> d = np.linalg.norm(a - ([4.0, -1.0] + b @ rot2(0.8).T), axis=1)
    >>> res = linear_relative_pose(a, b, d)
    >>> res.status, np.round(res.p, 6).tolist(), f"{res.phi:.6f}", res.ambiguous
    ('ok', [4.0, -1.0], '0.800000', False)

    Both robots driving straight (B at a varying speed): the linear system has rank 4 and
    the pose is not observable from it.

    >>> line_a = np.column_stack([t, 0.0 * t])
    >>> line_b = np.column_stack([0.5 * t**1.5, 0.0 * t])
    >>> d = np.linalg.norm(line_a - ([4.0, -1.0] + line_b @ rot2(0.8).T), axis=1)
    >>> res = linear_relative_pose(line_a, line_b, d)
    >>> res.status, res.p.tolist(), res.ambiguous
    ('degenerate', [nan, nan], True)
    >>> res.message.startswith("the linear system has rank 4")
    True
    """
    A, B, D = _check(a, b, d, min_n=6)
    n = len(D)
    cands, rank, why = _linear_candidates(A, B, D)
    if not cands:
        return _degenerate_linear(why)
    poses = np.array([[z[1], z[2], math.atan2(z[6], z[5])] for z in cands])
    # |a_i - p - R b_i| = d_i bounds |p| by |a_i| + |b_i| + d_i: a solution far beyond is the
    # ill-conditioned system's amplified noise, not a pose.
    reach = float(np.max(np.hypot(A[:, 0], A[:, 1]) + np.hypot(B[:, 0], B[:, 1]) + D))
    with np.errstate(over="ignore", invalid="ignore"):
        dist = np.where(np.isfinite(poses).all(1), np.hypot(poses[:, 0], poses[:, 1]), np.inf)
    near = dist <= 10.0 * reach
    if not near.any():
        return _degenerate_linear(
            f"the linear system (rank {rank}) is ill-conditioned: its solution |p| = "
            f"{dist.min():.3g} m lies beyond the ranges' reach of {reach:.3g} m"
        )
    poses = poses[near]
    costs = np.array([relpose_cost(A, B, D, q[:2], q[2]) for q in poses])
    order = np.argsort(costs, kind="stable")
    poses, costs = poses[order], costs[order]
    best = poses[0]
    rms = _range_rms(A, B, D, best)
    # n = 6: the constraint picks one of two roots; ambiguous only if they fit about as well.
    tied = len(costs) > 1 and costs[1] <= 2.0 * costs[0] + 1e-20 * n * float(D.max()) ** 4
    return RelativePoseResult(
        p=best[:2].copy(),
        phi=float(wrap_angle(best[2])),
        cost=float(costs[0]),
        ambiguous=bool((rank < 7 and n > 6) or tied),
        solutions=poses,
        solution_costs=costs,
        objective="linear",
        range_rms=rms,
        evaluations=0,
        status="ok",
        message="",
    )


def _degenerate_linear(message: str) -> RelativePoseResult:
    """The result of :func:`linear_relative_pose` when its system cannot fix the pose."""
    return RelativePoseResult(
        p=np.full(2, np.nan),
        phi=math.nan,
        cost=math.nan,
        ambiguous=True,
        solutions=np.zeros((0, 3)),
        solution_costs=np.zeros(0),
        objective="linear",
        range_rms=math.nan,
        evaluations=0,
        status="degenerate",
        message=message,
    )


def _linear_candidates(
    A: np.ndarray, B: np.ndarray, D: np.ndarray
) -> tuple[list[np.ndarray], int, str]:
    """Least-squares solutions ``z`` of the linear system of :func:`linear_relative_pose`
    (columns scaled to unit norm), its numerical rank, and why there is none.

    With full rank 7 the solution is unique. A one-dimensional null space that moves
    ``(cos, sin)`` is fixed by ``cos^2 + sin^2 = 1`` (both roots). Otherwise only the entries
    of ``z`` that no null direction moves are known: enough when ``(cos, sin)`` and either
    ``p`` or ``R^T p`` are among them (one robot driving straight, or along an axis of its
    frame: its column of the system vanishes), with ``p = R (R^T p)`` in the latter case;
    else (e.g. both robots driving straight, rank 3 or 4) the pose is not observable.
    """
    n = len(D)
    M = np.column_stack(
        [
            np.ones(n),
            -2 * A,
            2 * B,
            -2 * np.sum(A * B, 1),
            2 * (A[:, 0] * B[:, 1] - A[:, 1] * B[:, 0]),
        ]
    )
    rhs = D**2 - np.sum(A**2, 1) - np.sum(B**2, 1)
    norm = np.linalg.norm(M, axis=0)
    # A zero column (e.g. a path along an axis) is an unknown the data never see.
    col = np.where(norm > 0, norm, 1.0)
    U, sv, Vt = np.linalg.svd(M / col, full_matrices=True)
    rank = int(np.sum(sv > 1e-10 * sv[0]))
    z0 = Vt[:rank].T @ ((U[:, :rank].T @ rhs) / sv[:rank]) / col
    if rank == 7:
        return [z0], rank, ""
    known = np.linalg.norm(Vt[rank:], axis=0) < 1e-8  # entries no null direction moves
    if rank == 6 and not (known[5] and known[6]):
        null = Vt[6] / col
        # (c0 + t nc)^2 + (s0 + t ns)^2 = 1
        qa = null[5] ** 2 + null[6] ** 2
        qb = 2 * (z0[5] * null[5] + z0[6] * null[6])
        qc = z0[5] ** 2 + z0[6] ** 2 - 1.0
        disc = qb * qb - 4 * qa * qc
        if disc >= 0:
            roots = [(-qb + sgn * math.sqrt(disc)) / (2 * qa) for sgn in (1.0, -1.0)]
            return [z0 + t * null for t in roots], rank, ""
        # No root: the point of the null line closest to the unit circle.
        return [z0 - qb / (2 * qa) * null], rank, ""
    if known[5] and known[6] and known[1] and known[2]:
        return [z0], rank, ""
    if known[5] and known[6] and known[3] and known[4]:
        z = z0.copy()
        c, sn = z[5], z[6]
        z[1:3] = [c * z[3] - sn * z[4], sn * z[3] + c * z[4]]
        return [z], rank, ""
    why = (
        f"the linear system has rank {rank} < 7 and leaves the heading or the position free "
        "(e.g. both robots driving straight): the relative pose is not observable from it"
    )
    return [], rank, why


def relpose_crlb(
    a: ArrayLike,
    b: ArrayLike,
    p: ArrayLike,
    phi: float,
    sigma_range: float | ArrayLike,
    sigma_odometry: float | ArrayLike = 0.0,
) -> np.ndarray:
    """Cramer-Rao bound on the covariance of an unbiased estimate of ``(p_x, p_y, phi)``.

    Model: ``d_i = |a_i - p - R(phi) b_i| + noise`` with range noise ``sigma_range`` and
    independent isotropic noise of standard deviation ``sigma_odometry`` per axis on every
    reported position ``a_i`` and ``b_i``. Eliminating the unknown true positions (nuisance
    parameters, each seen by one odometry reading) leaves the effective range variance
    ``sigma_range^2 + 2 sigma_odometry^2``, because the range's gradient with respect to either
    position is a unit vector. Correlated (integrated) odometry errors are not modelled.

    Parameters
    ----------
    a, b : array_like, shape (n, 2)
        The true trajectories, each in its own start frame (m).
    p : array_like, shape (2,)
        B's start position in A's start frame (m).
    phi : float
        B's start heading in A's start frame (rad).
    sigma_range : float or array_like, shape (n,)
        Range noise standard deviation (m).
    sigma_odometry : float or array_like, shape (n,), optional
        Odometry noise per axis (m); 0 where a position is exact, such as the start.

    Returns
    -------
    ndarray, shape (3, 3)
        The bound (m^2, m rad, rad^2); ``inf`` entries when the Fisher information is
        singular.

    Raises
    ------
    ValueError
        If ``a`` and ``b`` differ in shape or are not finite, ``p`` or ``phi`` is not finite
        (or a coordinate is beyond :data:`MAX_COORDINATE`),
        or a standard deviation is negative, not finite (one line naming it), or gives a zero
        effective variance.

    Examples
    --------
    >>> from teamloc.geometry import rot2
    >>> t = np.linspace(0.0, 3.0, 8)
    >>> a = np.column_stack([t, 0.3 * t**2])
    >>> b = np.column_stack([np.sin(t), 1.0 - np.cos(t)])
    >>> C = relpose_crlb(a, b, [4.0, -1.0], 0.8, sigma_range=0.01)
    >>> np.round(np.sqrt(np.diag(C)), 6).tolist()
    [0.009027, 0.010149, 0.006982]
    """
    A = as_float_array(a, "a")
    B = as_float_array(b, "b")
    if A.ndim != 2 or A.shape[1] != 2 or B.shape != A.shape:
        raise ValueError(f"a and b must have the same shape (n, 2), got {A.shape}, {B.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError("a and b must be finite")
    _check_magnitude("a", A)  # 1e308: the SVD of the information did not converge
    _check_magnitude("b", B)
    n = len(A)
    P = _check_p(p)
    phi = validate_number(phi, "phi")
    sr = _check_std(sigma_range, n, "sigma_range")
    so = _check_std(sigma_odometry, n, "sigma_odometry")
    var = sr**2 + 2.0 * so**2
    if np.any(var <= 0):
        raise ValueError("every range needs a positive effective variance")
    c, sn = math.cos(phi), math.sin(phi)
    rb = B @ np.array([[c, sn], [-sn, c]])
    e = A - P - rb
    u = e / np.maximum(np.hypot(e[:, 0], e[:, 1]), 1e-300)[:, None]
    jrb = np.column_stack([-rb[:, 1], rb[:, 0]])
    J = np.column_stack([-u, -np.sum(u * jrb, 1)])
    F = (J / var[:, None]).T @ J
    sv = np.linalg.svd(F, compute_uv=False)
    if sv[-1] <= 1e-12 * sv[0]:
        return np.full((3, 3), np.inf)
    return np.linalg.inv(F)
