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
    "measurement_jacobians",
    "solve_block_tridiagonal",
]

AZIMUTH, ELEVATION, RANGE = 0, 1, 2
LANDMARK_AZIMUTH, LANDMARK_ELEVATION, LANDMARK_RANGE = 3, 4, 5
FACTOR_KINDS = ("azimuth", "elevation", "range", "lm_azimuth", "lm_elevation", "lm_range")
ROBUST_LOSSES = ("none", "huber", "cauchy")
_ANGULAR = (True, True, False, True, True, False)


@njit(cache=True, error_model="numpy")
def _wrap(a):
    w = (a + np.pi) % (2.0 * np.pi) - np.pi
    return w - 2.0 * np.pi if w >= np.pi else w


@njit(cache=True, error_model="numpy")
def _robust_weight(u, loss, c):
    """IRLS weight of a whitened residual ``u``: 1 (least squares), Huber, or Cauchy."""
    a = abs(u)
    if loss == 1:
        return 1.0 if a <= c else c / a
    if loss == 2:
        return 1.0 / (1.0 + (u / c) ** 2)
    return 1.0


@njit(cache=True, error_model="numpy")
def _robust_cost(u, loss, c):
    a = abs(u)
    if loss == 1:
        return 0.5 * u * u if a <= c else c * (a - 0.5 * c)
    if loss == 2:
        return 0.5 * c * c * np.log1p((u / c) ** 2)
    return 0.5 * u * u


@njit(cache=True, error_model="numpy")
def _eye(pose, off, zfix, eye_dz, air):
    """World position of a robot's sensor origin at the measurement instant, its yaw then, and
    the derivative of the horizontal position with respect to the tick yaw."""
    c, s = np.cos(pose[3]), np.sin(pose[3])
    ox, oy = off[0], off[1]
    ex = pose[0] + c * ox - s * oy
    ey = pose[1] + s * ox + c * oy
    ez = (pose[2] + (off[3] if off.shape[0] > 3 else 0.0) if air else zfix) + eye_dz
    return ex, ey, ez, pose[3] + off[2], -s * ox - c * oy, c * ox - s * oy


@njit(cache=True, error_model="numpy")
def _predict(kind, pa, pb, oa, ob, landmarks, b, zfix, eye_dz, air, ia, ib, ja, jb):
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
    if rho2 == 0.0 and (base != RANGE or dz == 0.0):
        # A target straight above or below the eye has no azimuth and a cone-shaped
        # elevation, coincident eyes no range direction: the factor is undefined here (NaN,
        # zero Jacobians), and every caller skips or rejects it.
        return np.nan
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


@njit(cache=True, error_model="numpy")
def _residual(kind, z, h):
    """``z - h``, wrapped for angles."""
    d = z - h
    return _wrap(d) if kind % 3 != RANGE else d


@njit(cache=True, error_model="numpy")
def measurement_jacobians(
    kind: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    z: np.ndarray,
    oa: np.ndarray,
    ob: np.ndarray,
    pa: np.ndarray,
    pb: np.ndarray,
    landmarks: np.ndarray,
    zfix: np.ndarray,
    eye_dz: np.ndarray,
    air: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residuals ``z - h`` (angles wrapped) and Jacobians of ``h`` for scalar factors.

    Each factor is evaluated at the poses given for it (no block layout): the building block
    for a solver of one's own over these factors. Numba-compiled: pass NumPy arrays of the
    dtypes below.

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
        Known landmark positions [m], indexed by ``b`` in landmark factors.
    zfix, eye_dz : (N,) float arrays
        Height of each ground robot's body origin, and of each sensor origin above its body
        origin [m].
    air : (N,) bool array
        Aerial robots (their z is a state).

    Returns
    -------
    r : (m,) ndarray
        Residuals ``z - h``, wrapped to ``[-pi, pi)`` for angles; NaN (with zero Jacobians)
        where the factor is undefined at the given poses: an azimuth or elevation to a point
        straight above or below the eye, a range between coincident points.
    ja, jb : (m, 4) ndarray
        Jacobians of ``h`` with respect to the observer's and the target robot's
        ``(x, y, z, yaw)`` at the tick (``jb`` zero for landmark factors). The z entries are
        given for every robot; a ground robot's z is not a state (its height is ``zfix``),
        so its z entry is to be ignored.

    Examples
    --------
    Robot 1 stands 2 m ahead of robot 0; robot 0 measures its azimuth as 0.5 rad and its
    range as 2 m:

    >>> kind = np.array([AZIMUTH, RANGE]); a, b = np.zeros(2, np.int64), np.ones(2, np.int64)
    >>> z = np.array([0.5, 2.0]); o = np.zeros((2, 3))
    >>> pa, pb = np.zeros((2, 4)), np.tile([2.0, 0.0, 0.0, 0.0], (2, 1))
    >>> ground = np.zeros(2), np.zeros(2), np.zeros(2, bool)  # zfix, eye_dz, air
    >>> r, ja, jb = measurement_jacobians(kind, a, b, z, o, o, pa, pb, np.zeros((0, 3)), *ground)
    >>> (np.round(r, 6) + 0.0).tolist()
    [0.5, 0.0]
    >>> (np.round(ja, 6) + 0.0).tolist()
    [[0.0, -0.5, 0.0, -1.0], [-1.0, 0.0, 0.0, 0.0]]
    >>> (np.round(jb, 6) + 0.0).tolist()
    [[0.0, 0.5, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]
    """
    m = kind.shape[0]
    r = np.empty(m)
    ja = np.zeros((m, 4))
    jb = np.zeros((m, 4))
    for k in range(m):
        h = _predict(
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
        r[k] = _residual(kind[k], z[k], h)
    return r, ja, jb


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _accumulate_measurements(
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
        h = _predict(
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
        u = _residual(kind[k], z[k], h) / sigma[k]
        u_out[k] = u
        if not np.isfinite(u):
            continue  # undefined at these poses (see _predict)
        w = _robust_weight(u, loss, c)
        cost += _robust_cost(u, loss, c)
        _scatter_pair(D[t], g[t], col[a[k]], col[ib], ja, jb, w, u, sigma[k], has_b)
    return cost


@njit(cache=True, error_model="numpy")
def _odometry_residual(xa, xb, delta, e, Ja, Jb):
    """Residual ``e = delta - between(xa, xb)`` (4,) and the Jacobians ``Ja``, ``Jb`` (4, 4)
    of ``between``, written into the given arrays."""
    c, s = np.cos(xa[3]), np.sin(xa[3])
    dx, dy = xb[0] - xa[0], xb[1] - xa[1]
    e[0] = delta[0] - (c * dx + s * dy)
    e[1] = delta[1] - (-s * dx + c * dy)
    e[2] = delta[2] - (xb[2] - xa[2])
    e[3] = _wrap(delta[3] - (xb[3] - xa[3]))
    Ja[:, :] = 0.0
    Jb[:, :] = 0.0
    Ja[0, 0], Ja[0, 1], Ja[1, 0], Ja[1, 1] = -c, -s, s, -c
    Ja[0, 3] = -s * dx + c * dy
    Ja[1, 3] = -c * dx - s * dy
    Ja[2, 2] = -1.0
    Ja[3, 3] = -1.0
    Jb[0, 0], Jb[0, 1], Jb[1, 0], Jb[1, 1] = c, s, -s, c
    Jb[2, 2] = 1.0
    Jb[3, 3] = 1.0


@njit(cache=True, error_model="numpy")
def _accumulate_odometry(X, blk, robot, delta, info, col, D, B, g, only_second, c):
    """Add odometry factors linking block ``blk[k]`` to ``blk[k] + 1`` for ``robot[k]``.

    ``info`` (m, 4, 4) are the increments' information matrices (zero rows/columns for the
    fixed z of ground robots). With ``only_second`` only the terms on the later pose are added
    to ``D``/``g`` (what a marginalization keeps of the factor). ``c`` > 0 is a Huber scale on
    the increment's Mahalanobis norm (wheels that spin while the robot is blocked;
    ``inf``: least squares), applied as an iteratively reweighted factor. Returns the cost.
    """
    cost = 0.0
    e = np.empty(4)
    oe = np.empty(4)
    Ja = np.empty((4, 4))
    Jb = np.empty((4, 4))
    OJa = np.empty((4, 4))
    OJb = np.empty((4, 4))
    for k in range(robot.shape[0]):
        t, r = blk[k], robot[k]
        _odometry_residual(X[t, r], X[t + 1, r], delta[k], e, Ja, Jb)
        om = info[k]
        for p in range(4):
            v = 0.0
            for q in range(4):
                v += om[p, q] * e[q]
            oe[p] = v
        m2 = 0.0
        for p in range(4):
            m2 += e[p] * oe[p]
        w = 1.0
        if m2 > c * c:
            norm = np.sqrt(m2)
            w = c / norm
            cost += c * norm - 0.5 * c * c
            for p in range(4):
                oe[p] *= w
        else:
            cost += 0.5 * m2
        # Omega J_a, Omega J_b (reweighted)
        for p in range(4):
            for q in range(4):
                va = 0.0
                vb = 0.0
                for m in range(4):
                    va += om[p, m] * Ja[m, q]
                    vb += om[p, m] * Jb[m, q]
                OJa[p, q] = w * va
                OJb[p, q] = w * vb
        ca = col[r]
        for p in range(4):
            ip = ca[p]
            if ip < 0:
                continue
            # h = between(xa, xb), e = delta - h: the cost's gradient is -J^T Omega e.
            ga = 0.0
            gb = 0.0
            for m in range(4):
                ga += Ja[m, p] * oe[m]
                gb += Jb[m, p] * oe[m]
            g[t + 1, ip] -= gb
            if not only_second:
                g[t, ip] -= ga
            for q in range(4):
                iq = ca[q]
                if iq < 0:
                    continue
                hbb = 0.0
                haa = 0.0
                hab = 0.0
                for m in range(4):
                    hbb += Jb[m, p] * OJb[m, q]
                    haa += Ja[m, p] * OJa[m, q]
                    hab += Ja[m, p] * OJb[m, q]
                D[t + 1, ip, iq] += hbb
                if not only_second:
                    D[t, ip, iq] += haa
                    B[t, ip, iq] += hab
    return cost


@njit(cache=True, error_model="numpy")
def _accumulate_pose_priors(X, blk, robot, mean, info, col, D, g):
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


@njit(cache=True, error_model="numpy")
def _cholesky_inplace(S, Lm):
    """Lower Cholesky factor of S into Lm; False when S is not positive definite."""
    n = S.shape[0]
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d -= Lm[j, k] * Lm[j, k]
        if not (d > 1e-300):
            return False
        Lm[j, j] = np.sqrt(d)
        inv = 1.0 / Lm[j, j]
        for i in range(j + 1, n):
            v = S[i, j]
            for k in range(j):
                v -= Lm[i, k] * Lm[j, k]
            Lm[i, j] = v * inv
        for i in range(j):
            Lm[i, j] = 0.0
    return True


_LAPACK_SIZE = 40  # from this block size on LAPACK's factorization beats the loops below


@njit(cache=True, error_model="numpy", inline="always")
def _dot_range(x, y, lo, hi):
    """``x[lo:hi] @ y[lo:hi]`` with four partial sums."""
    v0 = v1 = v2 = v3 = 0.0
    k = lo
    while k + 3 < hi:
        v0 += x[k] * y[k]
        v1 += x[k + 1] * y[k + 1]
        v2 += x[k + 2] * y[k + 2]
        v3 += x[k + 3] * y[k + 3]
        k += 4
    while k < hi:
        v0 += x[k] * y[k]
        k += 1
    return (v0 + v1) + (v2 + v3)


@njit(cache=True, error_model="numpy")
def _inverse_from_factor(L, out):
    """``(L L^T)^{-1}`` into ``out`` from a lower Cholesky factor: ``M = L^{-T}`` row by row,
    then ``out = M M^T`` by BLAS (symmetrized by copying its lower triangle up). The row
    loop's dot products keep four partial sums, so that consecutive products do not wait on
    one another's additions."""
    n = L.shape[0]
    M = np.zeros((n, n))
    d = np.empty(n)
    for i in range(n):
        d[i] = 1.0 / L[i, i]
    for j in range(n):
        Mj = M[j]
        Mj[j] = d[j]
        for i in range(j + 1, n):
            Mj[i] = -_dot_range(L[i], Mj, j, i) * d[i]
    out[:, :] = np.dot(M, M.T)
    for i in range(n):
        for j in range(i):
            out[j, i] = out[i, j]


@njit(cache=True, error_model="numpy")
def _inverse_spd(S, out):
    """Inverse of a symmetric positive definite S into ``out``; False if S is not one.
    Small blocks: Cholesky, the inverse of the factor and its Gram matrix in plain loops (no
    call overhead); large ones: LAPACK's Cholesky, then the same loops along rows."""
    n = S.shape[0]
    if n >= _LAPACK_SIZE:
        try:
            L = np.linalg.cholesky(S)
        except Exception:  # noqa: BLE001 - numba raises a generic LinAlgError
            return False
        _inverse_from_factor(L, out)
        return True
    Lm = np.zeros((n, n))
    if not _cholesky_inplace(S, Lm):
        return False
    Li = np.zeros((n, n))
    for j in range(n):
        Li[j, j] = 1.0 / Lm[j, j]
        for i in range(j + 1, n):
            v = 0.0
            for k in range(j, i):
                v -= Lm[i, k] * Li[k, j]
            Li[i, j] = v / Lm[i, i]
    for i in range(n):
        for j in range(i + 1):
            v = 0.0
            for k in range(i, n):
                v += Li[k, i] * Li[k, j]
            out[i, j] = v
            out[j, i] = v
    return True


@njit(cache=True, error_model="numpy")
def _factor_blocks(D, B, Sinv, start):
    """Forward Schur sweep of a block-tridiagonal matrix from block ``start`` on.

    ``S_k = D_k - B_{k-1}^T S_{k-1}^{-1} B_{k-1}`` (``S_start`` uses ``Sinv[start - 1]``,
    kept from an earlier sweep); ``Sinv[k]`` receives ``S_k^{-1}``. ``B`` is sparse (odometry
    couples a robot to itself only), so only its nonzeros are visited. ``S_k`` is the
    information of block k given the blocks before it: the sweep is the filter, and
    ``Sinv[K-1]`` the marginal covariance of the last block. Returns False when some ``S_k``
    is not positive definite.
    """
    K, n = D.shape[0], D.shape[1]
    S = np.empty((n, n))
    T = np.empty((n, n))
    rows = np.empty(n * n, np.int64)
    cols = np.empty(n * n, np.int64)
    vals = np.empty(n * n)
    for k in range(start, K):
        S[:, :] = D[k]
        if k > 0:
            Bp = B[k - 1]
            nnz = 0
            for m in range(n):
                for i in range(n):
                    if Bp[m, i] != 0.0:
                        rows[nnz], cols[nnz], vals[nnz] = m, i, Bp[m, i]
                        nnz += 1
            # T = S_{k-1}^{-1} B_{k-1}, then S -= B^T T
            T[:, :] = 0.0
            Sp = Sinv[k - 1]
            for q in range(nnz):
                m, i, v = rows[q], cols[q], vals[q]
                for r in range(n):
                    T[r, i] += Sp[r, m] * v
            for q in range(nnz):
                m, i, v = rows[q], cols[q], vals[q]
                for j in range(n):
                    S[i, j] -= v * T[m, j]
        if not _inverse_spd(S, Sinv[k]):
            return False
    return True


@njit(cache=True, error_model="numpy")
def _marginal_prior(Sinv0, B0, H1, g1, g0):
    """Prior on block 1 left by eliminating block 0: ``(H1 - B0^T S0^{-1} B0,
    g1 - (S0^{-1} B0)^T g0)`` (``H1``, ``g1``: the link's terms on block 1), visiting only
    the nonzeros of the sparse coupling ``B0``."""
    n = Sinv0.shape[0]
    Z = np.zeros((n, n))
    for m in range(n):
        for i in range(n):
            v = B0[m, i]
            if v != 0.0:
                for r in range(n):
                    Z[r, i] += Sinv0[r, m] * v
    lam = H1.copy()
    for m in range(n):
        for i in range(n):
            v = B0[m, i]
            if v != 0.0:
                for j in range(n):
                    lam[i, j] -= v * Z[m, j]
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (lam[i, j] + lam[j, i])
            lam[i, j] = s
            lam[j, i] = s
    b = g1.copy()
    for r in range(n):
        v = g0[r]
        for i in range(n):
            b[i] -= Z[r, i] * v
    return lam, b


@njit(cache=True, error_model="numpy")
def _offsets_from_later_pose(then, now, kind, a, b, oa, ob):
    """Motion offsets ``(dx, dy, dyaw, dz)`` of factors measured when each robot's odometry
    since a pose was ``then`` (N, 4), re-expressed from its later pose, where it is ``now``:
    the motion back from now to then, followed by the old offset."""
    n = then.shape[0]
    back = np.empty((n, 4))
    for r in range(n):
        # The motion from then to now in then's frame, inverted.
        c, s = np.cos(then[r, 3]), np.sin(then[r, 3])
        dx, dy = now[r, 0] - then[r, 0], now[r, 1] - then[r, 1]
        mx, my = c * dx + s * dy, -s * dx + c * dy
        myaw = _wrap(now[r, 3] - then[r, 3])
        cb, sb = np.cos(myaw), np.sin(myaw)
        back[r, 0] = -(cb * mx + sb * my)
        back[r, 1] = -(-sb * mx + cb * my)
        back[r, 2] = -(now[r, 2] - then[r, 2])
        back[r, 3] = -myaw
    new_a, new_b = oa.copy(), ob.copy()
    for k in range(kind.shape[0]):
        for which in range(2):
            if which == 1 and kind[k] >= LANDMARK_AZIMUTH:
                continue
            r = a[k] if which == 0 else b[k]
            off = oa[k] if which == 0 else ob[k]
            out = new_a[k] if which == 0 else new_b[k]
            c, s = np.cos(back[r, 3]), np.sin(back[r, 3])
            out[0] = back[r, 0] + c * off[0] - s * off[1]
            out[1] = back[r, 1] + s * off[0] + c * off[1]
            out[2] = back[r, 3] + off[2]
            out[3] = back[r, 2] + off[3]
    return new_a, new_b


@njit(cache=True, error_model="numpy")
def _offset_variance(jac, robots, X, motion_cov):
    """First-order variance that uncertain motion offsets add to scalar measurements:
    ``j C j^T`` with ``j`` (m, 4) the Jacobian of each measurement in its robot's pose and
    ``C`` the robot's (4, 4) motion covariance (its level body frame, yaw now) rotated into
    the world frame."""
    m = jac.shape[0]
    out = np.zeros(m)
    for k in range(m):
        r = robots[k]
        c, s = np.cos(X[r, 3]), np.sin(X[r, 3])
        C = motion_cov[r]
        # g = j R, with R the rotation of (x, y) by the robot's yaw; z and yaw unrotated.
        g0 = jac[k, 0] * c + jac[k, 1] * s
        g1 = -jac[k, 0] * s + jac[k, 1] * c
        g = (g0, g1, jac[k, 2], jac[k, 3])
        v = 0.0
        for i in range(4):
            for j in range(4):
                v += g[i] * C[i, j] * g[j]
        out[k] = max(v, 0.0)
    return out


@njit(cache=True, error_model="numpy")
def _robot_infos(covs, air):
    """(m, 4, 4) inverses of robots' (m, 4, 4) covariances over their own coordinates (x, y,
    z, yaw for air robots; x, y, yaw for ground ones, whose z rows and columns stay zero)."""
    m = covs.shape[0]
    out = np.zeros((m, 4, 4))
    for k in range(m):
        c = np.array([0, 1, 2, 3]) if air[k] else np.array([0, 1, 3])
        d = len(c)
        sub = np.empty((d, d))
        for i in range(d):
            for j in range(d):
                sub[i, j] = covs[k, c[i], c[j]]
        inv = np.linalg.inv(sub)
        for i in range(d):
            for j in range(d):
                out[k, c[i], c[j]] = inv[i, j]
    return out


@njit(cache=True, error_model="numpy")
def _forward_substitute(B, Sinv, g, Y, start):
    """``y_k = -g_k - B_{k-1}^T S_{k-1}^{-1} y_{k-1}`` into ``Y[k]`` from block ``start`` on
    (``Y[start - 1]`` kept from an earlier pass): like the sweep, a block's ``y`` changes only
    when it or an earlier block does."""
    K, n = g.shape[0], g.shape[1]
    t = np.empty(n)
    for k in range(start, K):
        for i in range(n):
            Y[k, i] = -g[k, i]
        if k > 0:
            Sp = Sinv[k - 1]
            for r in range(n):
                t[r] = _dot_range(Sp[r], Y[k - 1], 0, n)
            # Dense and branch-free: a test per entry costs more than the products it skips.
            Bp, Yk = B[k - 1], Y[k]
            for m in range(n):
                tm = t[m]
                Bm = Bp[m]
                for i in range(n):
                    Yk[i] -= Bm[i] * tm


@njit(cache=True, error_model="numpy")
def _back_substitute(B, Sinv, Y):
    """``delta_k = S_k^{-1} (y_k - B_k delta_{k+1})`` from the last block back."""
    K, n = Y.shape[0], Y.shape[1]
    t = np.empty(n)
    delta = np.zeros((K, n))
    for k in range(K - 1, -1, -1):
        for i in range(n):
            t[i] = Y[k, i]
        if k < K - 1:
            Bk = B[k]
            for i in range(n):
                t[i] -= _dot_range(Bk[i], delta[k + 1], 0, n)
        Sk = Sinv[k]
        for i in range(n):
            delta[k, i] = _dot_range(Sk[i], t, 0, n)
    return delta


@njit(cache=True, error_model="numpy")
def _solve_factored(B, Sinv, g):
    """Solve ``H delta = -g`` with the sweep of :func:`_factor_blocks` (``O(K n^2)``)."""
    Y = np.empty(g.shape)
    _forward_substitute(B, Sinv, g, Y, 0)
    return _back_substitute(B, Sinv, Y)


def solve_block_tridiagonal(
    D: np.ndarray, B: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Solve the block-tridiagonal system ``H delta = -g``.

    ``H`` is symmetric with diagonal blocks ``D``, super-diagonal blocks ``B`` and
    sub-diagonal blocks ``B^T``: the forward Schur sweep ``S_k = D_k - B_{k-1}^T S_{k-1}^{-1}
    B_{k-1}`` (block Cholesky), then forward and back substitution, in ``O(K n^3)``.

    Parameters
    ----------
    D : (K, n, n) array_like
        Diagonal blocks (symmetric).
    B : (K, n, n) array_like
        ``B[k]`` couples block k to block k + 1 (``B[K-1]`` is unused).
    g : (K, n) array_like
        Gradient blocks.

    Returns
    -------
    delta : (K, n) ndarray
        The solution, block by block.
    last_cov : (n, n) ndarray
        ``S_{K-1}^{-1}``, the last diagonal block of ``H^{-1}``: the marginal covariance of
        the last block.
    ok : bool
        False when a Schur complement was not positive definite (then ``delta`` and
        ``last_cov`` are zero).

    Examples
    --------
    >>> D = np.array([[[2.0]], [[2.0]]]); B = np.array([[[-1.0]], [[0.0]]])
    >>> delta, cov, ok = solve_block_tridiagonal(D, B, np.array([[1.0], [0.0]]))
    >>> np.round(delta.ravel(), 6).tolist(), round(float(cov[0, 0]), 6), ok
    ([-0.666667, -0.333333], 0.666667, True)
    """
    D = np.ascontiguousarray(D, dtype=float)
    B = np.ascontiguousarray(B, dtype=float)
    g = np.ascontiguousarray(g, dtype=float)
    Sinv = np.empty_like(D)
    if not _factor_blocks(D, B, Sinv, 0):
        return np.zeros_like(g), np.zeros_like(D[0]), False
    return _solve_factored(B, Sinv, g), Sinv[-1].copy(), True


@njit(cache=True, error_model="numpy")
def _block_measurements(
    X, kind, a, b, z, sigma, oa, ob, landmarks, zfix, eye_dz, air, col, loss, c, D, g
):
    """One block's scalar factors at poses X (N, 4): their Hessian added to D (n, n), gradient
    to g (n,). Returns the robust cost."""
    ja = np.zeros(4)
    jb = np.zeros(4)
    cost = 0.0
    for k in range(kind.shape[0]):
        has_b = kind[k] < LANDMARK_AZIMUTH
        ib = b[k] if has_b else a[k]
        h = _predict(
            kind[k],
            X[a[k]],
            X[ib],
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
        u = _residual(kind[k], z[k], h) / sigma[k]
        if not np.isfinite(u):
            continue  # undefined at these poses (see _predict)
        w = _robust_weight(u, loss, c)
        cost += _robust_cost(u, loss, c)
        _scatter_pair(D, g, col[a[k]], col[ib], ja, jb, w, u, sigma[k], has_b)
    return cost


@njit(cache=True, error_model="numpy")
def _propagate_covariance(P, X, delta, cov, active, col):
    """Block covariance moved through each active robot's odometry increment:
    ``F P F^T + G Q G^T`` with ``F`` the Jacobian of ``compose(x, delta)`` in x and ``G`` its
    Jacobian in delta (the rotation by the robot's yaw)."""
    n = P.shape[0]
    F = np.eye(n)
    Q = np.zeros((n, n))
    G = np.zeros((4, 4))
    for r in range(X.shape[0]):
        if not active[r]:
            continue
        c, s = np.cos(X[r, 3]), np.sin(X[r, 3])
        cr = col[r]
        F[cr[0], cr[3]] = -s * delta[r, 0] - c * delta[r, 1]
        F[cr[1], cr[3]] = c * delta[r, 0] - s * delta[r, 1]
        G[:, :] = 0.0
        G[0, 0], G[0, 1], G[1, 0], G[1, 1], G[2, 2], G[3, 3] = c, -s, s, c, 1.0, 1.0
        for p in range(4):
            if cr[p] < 0:
                continue
            for q in range(4):
                if cr[q] < 0:
                    continue
                v = 0.0
                for a in range(4):
                    for b in range(4):
                        v += G[p, a] * cov[r, a, b] * G[q, b]
                Q[cr[p], cr[q]] = v
    # F is the identity plus, per robot, d x / d yaw and d y / d yaw: rows and columns of
    # F P F^T in O(n^2) with ``yaw_of[i]`` the yaw column that row i depends on (or -1).
    yaw_of = -np.ones(n, np.int64)
    for r in range(X.shape[0]):
        if active[r]:
            cr = col[r]
            yaw_of[cr[0]] = cr[3]
            yaw_of[cr[1]] = cr[3]
    FP = P.copy()
    for i in range(n):
        k = yaw_of[i]
        if k >= 0:
            for j in range(n):
                FP[i, j] += F[i, k] * P[k, j]
    out = Q.copy()
    for i in range(n):
        for j in range(n):
            v = FP[i, j]
            k = yaw_of[j]
            if k >= 0:
                v += FP[i, k] * F[j, k]
            out[i, j] += v
    return out


@njit(cache=True, error_model="numpy")
def _gate(kind, a, b, z, sigma, oa, ob, X, P, col, landmarks, zfix, eye_dz, air):
    """Squared Mahalanobis distances of scalar factors' innovations at poses X (N, 4), with
    the block covariance P (n, n): ``r^2 / (J P J^T + sigma^2)``."""
    m = kind.shape[0]
    d2 = np.empty(m)
    ja = np.zeros(4)
    jb = np.zeros(4)
    idx = np.empty(8, np.int64)
    val = np.empty(8)
    for k in range(m):
        has_b = kind[k] < LANDMARK_AZIMUTH
        ib = b[k] if has_b else a[k]
        h = _predict(
            kind[k],
            X[a[k]],
            X[ib],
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
        r = _residual(kind[k], z[k], h)
        if not np.isfinite(r):
            d2[k] = np.inf  # undefined at these poses (see _predict): rejected
            continue
        cnt = 0
        for p in range(4):
            if col[a[k], p] >= 0:
                idx[cnt] = col[a[k], p]
                val[cnt] = ja[p]
                cnt += 1
            if has_b and col[ib, p] >= 0:
                idx[cnt] = col[ib, p]
                val[cnt] = jb[p]
                cnt += 1
        s = sigma[k] * sigma[k]
        for i in range(cnt):
            for j in range(cnt):
                s += val[i] * P[idx[i], idx[j]] * val[j]
        d2[k] = r * r / s
    return d2


@njit(cache=True, error_model="numpy")
def _ekf_updates(kind, a, b, z, sigma, oa, ob, X, P, col, landmarks, zfix, eye_dz, air):
    """Sequential extended-Kalman updates of the team state X (N, 4) and block covariance
    P (n, n) by scalar factors, in place: each relinearized at the current estimate, gain
    ``K = P J^T / (J P J^T + sigma^2)``, ``P -= (P J^T)(P J^T)^T / s`` (symmetrized)."""
    n = P.shape[0]
    ja = np.zeros(4)
    jb = np.zeros(4)
    idx = np.empty(8, np.int64)
    val = np.empty(8)
    PJ = np.empty(n)
    for k in range(kind.shape[0]):
        has_b = kind[k] < LANDMARK_AZIMUTH
        ib = b[k] if has_b else a[k]
        h = _predict(
            kind[k],
            X[a[k]],
            X[ib],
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
        r = _residual(kind[k], z[k], h)
        if not np.isfinite(r):
            continue  # undefined at this estimate (see _predict)
        cnt = 0
        for p in range(4):
            if col[a[k], p] >= 0:
                idx[cnt] = col[a[k], p]
                val[cnt] = ja[p]
                cnt += 1
            if has_b and col[ib, p] >= 0:
                idx[cnt] = col[ib, p]
                val[cnt] = jb[p]
                cnt += 1
        for i in range(n):
            v = 0.0
            for q in range(cnt):
                v += P[i, idx[q]] * val[q]
            PJ[i] = v
        s = sigma[k] * sigma[k]
        for q in range(cnt):
            s += val[q] * PJ[idx[q]]
        for r_ in range(X.shape[0]):
            for c in range(4):
                i = col[r_, c]
                if i >= 0:
                    X[r_, c] += PJ[i] / s * r
            X[r_, 3] = _wrap(X[r_, 3])
        for i in range(n):
            for j in range(i, n):
                v = P[i, j] - PJ[i] * PJ[j] / s
                P[i, j] = v
                P[j, i] = v
