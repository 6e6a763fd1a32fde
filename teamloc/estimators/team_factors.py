"""Factors of the team localization problem and the block-tridiagonal normal equations.

The state of a team at one tick is one *block*: for every robot its planar position and yaw
``(x, y, yaw)`` (ground robots, whose sensor height is known) or ``(x, y, z, yaw)`` (aerial
robots). Poses are stored for every robot as ``(x, y, z, yaw)`` rows of an ``(N, 4)`` array;
``col[r, c]`` maps robot ``r``'s coordinate ``c`` to its index in the block (``-1`` for the
fixed ``z`` of a ground robot).

Factors, each a term of a nonlinear least-squares cost:

* *scalar measurements* (:data:`AZIMUTH`, :data:`ELEVATION`, :data:`RANGE` between robots;
  :data:`LANDMARK_AZIMUTH`, :data:`LANDMARK_ELEVATION`, :data:`LANDMARK_RANGE` to known
  points) inside one block. A measurement taken between ticks carries the body-frame motion
  ``(dx, dy, dyaw)`` of each robot from its tick pose to the measurement instant (motion
  compensation), so that the model is exact for the pose at the instant;
* *odometry increments* between a robot's poses in consecutive blocks;
* *priors* on one robot's pose (a cold-start placement, the gauge) or on a whole block (the
  marginalization prior of a sliding window).

Only odometry links consecutive blocks, so the Gauss-Newton normal equations of a run of
blocks are block tridiagonal; :func:`solve_block_tridiagonal` eliminates them in one forward
sweep (block Cholesky) and back-substitutes, in ``O(K n^3)`` for K blocks of size n, and
returns the marginal covariance of the last block as a by-product (the Schur complement that
the sweep ends with).

Whitening and robustness: a scalar residual ``r = z - h(x)`` enters as ``u = r / sigma``
weighted by an iteratively reweighted robust loss (Huber or Cauchy on ``u``), so gross errors
that pass the gate pull with a bounded force.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "AZIMUTH",
    "ELEVATION",
    "FACTOR_KINDS",
    "LANDMARK_AZIMUTH",
    "LANDMARK_ELEVATION",
    "LANDMARK_RANGE",
    "RANGE",
    "ROBUST_LOSSES",
    "accumulate_measurements",
    "accumulate_odometry",
    "accumulate_pose_priors",
    "measurement_jacobians",
    "predict",
    "residual",
    "solve_block_tridiagonal",
]

AZIMUTH, ELEVATION, RANGE = 0, 1, 2
LANDMARK_AZIMUTH, LANDMARK_ELEVATION, LANDMARK_RANGE = 3, 4, 5
FACTOR_KINDS = ("azimuth", "elevation", "range", "lm_azimuth", "lm_elevation", "lm_range")
ROBUST_LOSSES = ("none", "huber", "cauchy")
_ANGULAR = (True, True, False, True, True, False)


@njit(cache=True)
def _wrap(a):
    w = (a + np.pi) % (2.0 * np.pi) - np.pi
    return w - 2.0 * np.pi if w >= np.pi else w


@njit(cache=True)
def _robust_weight(u, loss, c):
    """IRLS weight of a whitened residual ``u``: 1 (least squares), Huber, or Cauchy."""
    a = abs(u)
    if loss == 1:
        return 1.0 if a <= c else c / a
    if loss == 2:
        return 1.0 / (1.0 + (u / c) ** 2)
    return 1.0


@njit(cache=True)
def _robust_cost(u, loss, c):
    a = abs(u)
    if loss == 1:
        return 0.5 * u * u if a <= c else c * (a - 0.5 * c)
    if loss == 2:
        return 0.5 * c * c * np.log1p((u / c) ** 2)
    return 0.5 * u * u


@njit(cache=True)
def _eye(pose, off, zfix, eye_dz, air):
    """World position of a robot's sensor origin at the measurement instant, its yaw then, and
    the derivative of the horizontal position with respect to the tick yaw."""
    c, s = np.cos(pose[3]), np.sin(pose[3])
    ox, oy = off[0], off[1]
    ex = pose[0] + c * ox - s * oy
    ey = pose[1] + s * ox + c * oy
    ez = (pose[2] if air else zfix) + eye_dz
    return ex, ey, ez, pose[3] + off[2], -s * ox - c * oy, c * ox - s * oy


@njit(cache=True)
def predict(kind, pa, pb, oa, ob, landmarks, b, zfix, eye_dz, air, ia, ib, ja, jb):
    """Prediction h of one scalar factor and its Jacobians ``ja``, ``jb`` (4,) with respect to
    the (x, y, z, yaw) poses ``pa`` of observer ``ia`` and ``pb`` of target robot ``ib``
    (``jb`` zero for a landmark ``b``)."""
    ax, ay, az, ayaw, adx, ady = _eye(pa, oa, zfix[ia], eye_dz[ia], air[ia])
    if kind >= LANDMARK_AZIMUTH:
        bx, by, bz = landmarks[b, 0], landmarks[b, 1], landmarks[b, 2]
        bdx = bdy = 0.0
    else:
        bx, by, bz, _, bdx, bdy = _eye(pb, ob, zfix[ib], eye_dz[ib], air[ib])
    dx, dy, dz = bx - ax, by - ay, bz - az
    rho2 = dx * dx + dy * dy
    ja[:] = 0.0
    jb[:] = 0.0
    base = kind % 3
    if base == AZIMUTH:
        h = np.arctan2(dy, dx) - ayaw
        gx, gy = -dy / rho2, dx / rho2  # d atan2 / d(dx, dy)
        gz = 0.0
    elif base == ELEVATION:
        rho = np.sqrt(rho2)
        q = rho2 + dz * dz
        h = np.arctan2(dz, rho)
        gx, gy, gz = -dz * dx / (rho * q), -dz * dy / (rho * q), rho / q
    else:
        h = np.sqrt(rho2 + dz * dz)
        gx, gy, gz = dx / h, dy / h, dz / h
    # d = eye_b - eye_a: the observer enters with a minus sign.
    ja[0], ja[1], ja[2] = -gx, -gy, -gz
    ja[3] = -(gx * adx + gy * ady) - (1.0 if base == AZIMUTH else 0.0)
    if kind < LANDMARK_AZIMUTH:
        jb[0], jb[1], jb[2] = gx, gy, gz
        jb[3] = gx * bdx + gy * bdy
    return h


@njit(cache=True)
def residual(kind, z, h):
    """``z - h``, wrapped for angles."""
    d = z - h
    return _wrap(d) if kind % 3 != RANGE else d


@njit(cache=True)
def measurement_jacobians(kind, a, b, z, oa, ob, pa, pb, landmarks, zfix, eye_dz, air):
    """Residuals ``z - h`` (angles wrapped) and Jacobians of ``h`` for scalar factors.

    Parameters
    ----------
    kind, a, b : (m,) int arrays
        Factor kind (see :data:`FACTOR_KINDS`), observer robot, target robot or landmark.
    z : (m,) float array
        Measured values [rad or m].
    oa, ob : (m, 3) float arrays
        Body-frame motion ``(dx, dy, dyaw)`` of observer / target from the tick pose to the
        measurement instant.
    pa, pb : (m, 4) float arrays
        Poses ``(x, y, z, yaw)`` of each factor's observer and target robot at its tick
        (``pb`` unused for landmark factors).
    landmarks : (L, 3) float array
    zfix, eye_dz : (N,) float arrays
        Height of each ground robot's body origin, and of each sensor origin above its body
        origin [m].
    air : (N,) bool array
        Aerial robots (their z is a state).

    Returns
    -------
    r : (m,) residuals; ja, jb : (m, 4) Jacobians of ``h`` over observer / target (x, y, z, yaw).
    """
    m = kind.shape[0]
    r = np.empty(m)
    ja = np.zeros((m, 4))
    jb = np.zeros((m, 4))
    for k in range(m):
        h = predict(
            kind[k],
            pa[k],
            pb[k],
            oa[k],
            ob[k],
            landmarks,
            b[k],
            zfix,
            eye_dz,
            air,
            a[k],
            b[k] if kind[k] < LANDMARK_AZIMUTH else a[k],
            ja[k],
            jb[k],
        )
        r[k] = residual(kind[k], z[k], h)
    return r, ja, jb


@njit(cache=True)
def _scatter_pair(H, g, col_a, col_b, ja, jb, w, u, sigma, has_b):
    """Add ``w J^T J / sigma^2`` and ``-w J^T u / sigma`` of one scalar factor to a block."""
    for p in range(4):
        ia = col_a[p]
        if ia >= 0:
            g[ia] -= w * ja[p] * u / sigma
            for q in range(4):
                ja_q = col_a[q]
                if ja_q >= 0:
                    H[ia, ja_q] += w * ja[p] * ja[q] / (sigma * sigma)
                if has_b:
                    jb_q = col_b[q]
                    if jb_q >= 0:
                        v = w * ja[p] * jb[q] / (sigma * sigma)
                        H[ia, jb_q] += v
                        H[jb_q, ia] += v
    if has_b:
        for p in range(4):
            ib = col_b[p]
            if ib >= 0:
                g[ib] -= w * jb[p] * u / sigma
                for q in range(4):
                    jb_q = col_b[q]
                    if jb_q >= 0:
                        H[ib, jb_q] += w * jb[p] * jb[q] / (sigma * sigma)


@njit(cache=True)
def accumulate_measurements(
    X, blk, kind, a, b, z, sigma, oa, ob, landmarks, zfix, eye_dz, air, col, loss, c, D, g, u_out
):
    """Add the scalar factors to the blocks' Hessians ``D`` (K, n, n) and gradients ``g``
    (K, n), at the poses ``X`` (K, N, 4); ``blk`` (m,) is each factor's block. Returns the
    robust cost; ``u_out`` (m,) receives the whitened residuals."""
    ja = np.zeros(4)
    jb = np.zeros(4)
    cost = 0.0
    for k in range(kind.shape[0]):
        t = blk[k]
        has_b = kind[k] < LANDMARK_AZIMUTH
        ib = b[k] if has_b else a[k]
        h = predict(
            kind[k],
            X[t, a[k]],
            X[t, ib],
            oa[k],
            ob[k],
            landmarks,
            b[k],
            zfix,
            eye_dz,
            air,
            a[k],
            ib,
            ja,
            jb,
        )
        u = residual(kind[k], z[k], h) / sigma[k]
        u_out[k] = u
        w = _robust_weight(u, loss, c)
        cost += _robust_cost(u, loss, c)
        _scatter_pair(D[t], g[t], col[a[k]], col[ib], ja, jb, w, u, sigma[k], has_b)
    return cost


@njit(cache=True)
def _odometry_residual(xa, xb, delta):
    """Residual ``delta - between(xa, xb)`` (4,) and the Jacobians of ``between`` (4, 4)."""
    c, s = np.cos(xa[3]), np.sin(xa[3])
    dx, dy = xb[0] - xa[0], xb[1] - xa[1]
    e = np.empty(4)
    e[0] = delta[0] - (c * dx + s * dy)
    e[1] = delta[1] - (-s * dx + c * dy)
    e[2] = delta[2] - (xb[2] - xa[2])
    e[3] = _wrap(delta[3] - (xb[3] - xa[3]))
    Ja = np.zeros((4, 4))
    Jb = np.zeros((4, 4))
    Ja[0, 0], Ja[0, 1], Ja[1, 0], Ja[1, 1] = -c, -s, s, -c
    Ja[0, 3] = -s * dx + c * dy
    Ja[1, 3] = -c * dx - s * dy
    Ja[2, 2] = -1.0
    Ja[3, 3] = -1.0
    Jb[0, 0], Jb[0, 1], Jb[1, 0], Jb[1, 1] = c, s, -s, c
    Jb[2, 2] = 1.0
    Jb[3, 3] = 1.0
    return e, Ja, Jb


@njit(cache=True)
def accumulate_odometry(X, blk, robot, delta, info, col, D, B, g, only_second):
    """Add odometry factors linking block ``blk[k]`` to ``blk[k] + 1`` for ``robot[k]``.

    ``info`` (m, 4, 4) are the increments' information matrices (zero rows/columns for the
    fixed z of ground robots). With ``only_second`` only the terms on the later pose are added
    to ``D``/``g`` (what a marginalization keeps of the factor). Returns the cost.
    """
    cost = 0.0
    for k in range(robot.shape[0]):
        t, r = blk[k], robot[k]
        e, Ja, Jb = _odometry_residual(X[t, r], X[t + 1, r], delta[k])
        om = info[k]
        oe = om @ e
        cost += 0.5 * (e @ oe)
        # h = between(xa, xb); e = delta - h: gradient of the cost is -J^T Omega e.
        ga = Ja.T @ oe
        gb = Jb.T @ oe
        Haa = Ja.T @ om @ Ja
        Hab = Ja.T @ om @ Jb
        Hbb = Jb.T @ om @ Jb
        ca = col[r]
        for p in range(4):
            ip = ca[p]
            if ip < 0:
                continue
            g[t + 1, ip] -= gb[p]
            if not only_second:
                g[t, ip] -= ga[p]
            for q in range(4):
                iq = ca[q]
                if iq < 0:
                    continue
                D[t + 1, ip, iq] += Hbb[p, q]
                if not only_second:
                    D[t, ip, iq] += Haa[p, q]
                    B[t, ip, iq] += Hab[p, q]
    return cost


@njit(cache=True)
def accumulate_pose_priors(X, blk, robot, mean, info, col, D, g):
    """Add priors ``0.5 e^T info e`` with ``e = X[blk, robot] - mean`` (yaw wrapped) to the
    blocks. Returns the cost."""
    cost = 0.0
    e = np.empty(4)
    for k in range(robot.shape[0]):
        t, r = blk[k], robot[k]
        for p in range(4):
            e[p] = X[t, r, p] - mean[k, p]
        e[3] = _wrap(e[3])
        oe = info[k] @ e
        cost += 0.5 * (e @ oe)
        cr = col[r]
        for p in range(4):
            ip = cr[p]
            if ip < 0:
                continue
            g[t, ip] += oe[p]
            for q in range(4):
                iq = cr[q]
                if iq >= 0:
                    D[t, ip, iq] += info[k, p, q]
    return cost


@njit(cache=True)
def solve_block_tridiagonal(D, B, g):
    """Solve the block-tridiagonal system ``H delta = -g``.

    ``H`` has diagonal blocks ``D`` (K, n, n) and super-diagonal blocks ``B`` (K, n, n)
    (``B[k]`` couples block k to block k + 1; ``B[K-1]`` is unused). Forward sweep
    ``S_0 = D_0``, ``S_k = D_k - B_{k-1}^T S_{k-1}^{-1} B_{k-1}``, then back substitution.

    Returns
    -------
    delta : (K, n) ndarray
    last_cov : (n, n) ndarray
        ``S_{K-1}^{-1}``, the last diagonal block of ``H^{-1}``: the marginal covariance of
        the last block.
    ok : bool
        False when a Schur complement was not positive definite (then ``delta`` is zero).
    """
    K, n = D.shape[0], D.shape[1]
    Sinv = np.empty((K, n, n))
    y = np.empty((K, n))
    delta = np.zeros((K, n))
    for k in range(K):
        if k == 0:
            S = D[0].copy()
            rhs = -g[0]
        else:
            Bt = np.ascontiguousarray(B[k - 1].T)
            S = D[k] - Bt @ (Sinv[k - 1] @ B[k - 1])
            rhs = -g[k] - Bt @ (Sinv[k - 1] @ y[k - 1])
        if not _positive_definite(S):
            return delta, np.zeros((n, n)), False
        Sinv[k] = np.linalg.inv(S)
        y[k] = rhs
    delta[K - 1] = Sinv[K - 1] @ y[K - 1]
    for k in range(K - 2, -1, -1):
        delta[k] = Sinv[k] @ (y[k] - B[k] @ delta[k + 1])
    return delta, Sinv[K - 1].copy(), True


@njit(cache=True)
def _positive_definite(S):
    """Whether S is (numerically) positive definite: its Cholesky factorization completes."""
    n = S.shape[0]
    Lm = np.zeros((n, n))
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d -= Lm[j, k] * Lm[j, k]
        if not (d > 1e-300):
            return False
        Lm[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            v = S[i, j]
            for k in range(j):
                v -= Lm[i, k] * Lm[j, k]
            Lm[i, j] = v / Lm[j, j]
    return True
