"""Tests of teamloc.estimators.orientation (Piovan chapters 3-5 and the certified estimator)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teamloc.estimators import graphs as g
from teamloc.estimators import orientation as o
from teamloc.geometry import wrap_angle

TWO_PI = 2 * np.pi


def wrap(x):
    return (np.asarray(x) + np.pi) % TWO_PI - np.pi


def azimuths(p, theta, edges, sigma=0.0, rng=None):
    """Mutual azimuths measured in each node's own frame (independent of the module)."""
    d = p[edges[:, 1]] - p[edges[:, 0]]
    a = np.arctan2(d[:, 1], d[:, 0]) - theta[edges[:, 0]]
    b = np.arctan2(-d[:, 1], -d[:, 0]) - theta[edges[:, 1]]
    if sigma:
        a = a + sigma * rng.standard_normal(len(edges))
        b = b + sigma * rng.standard_normal(len(edges))
    return wrap(a), wrap(b)


def network(n, radius, sigma, seed, theta=None):
    rng = np.random.default_rng(seed)
    p = rng.random((n, 2))
    th = rng.uniform(-np.pi, np.pi, n) if theta is None else theta
    e = g.disk_graph(p, radius)
    a, b = azimuths(p, th, e, sigma, rng)
    return p, th, e, o.relative_rotations(e, a, b)


def rel_err(est, theta):
    """Angle error of estimates relative to node 0."""
    return np.abs(wrap(est - (theta - theta[0])))


def ring_graph(n):
    return np.column_stack([np.arange(n), (np.arange(n) + 1) % n])


# --------------------------------------------------------------------------------------------
# eq. 3.2, ring (Theorem 20)
# --------------------------------------------------------------------------------------------


def test_relative_rotations_are_theta_j_minus_theta_i():
    p, th, e, y = network(30, 0.5, 0.0, 0)
    assert np.all((y >= -np.pi) & (y < np.pi))
    assert np.allclose(wrap(y - (th[e[:, 1]] - th[e[:, 0]])), 0, atol=1e-12)
    a, b = azimuths(p, th, e)
    # reversing an edge swaps the azimuths and negates the relative rotation
    y_rev = o.relative_rotations(e[:, ::-1], b, a)
    assert np.allclose(wrap(y_rev + y), 0, atol=1e-12)


def _ring_brute_force(y):
    """min |psi - y|^2 s.t. sum(psi) = 2 pi k over k, each by a KKT solve."""
    n = len(y)
    best = None
    for k in range(-3, 4):
        K = np.zeros((n + 1, n + 1))
        K[:n, :n] = 2 * np.eye(n)
        K[:n, n] = K[n, :n] = 1.0
        sol = np.linalg.solve(K, np.r_[2 * y, TWO_PI * k])
        cost = np.sum((sol[:n] - y) ** 2)
        if best is None or cost < best[0]:
            best = (cost, sol[:n])
    return best


@pytest.mark.parametrize("seed", range(5))
def test_ring_formula_is_the_least_squares_solution(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 12))
    y = wrap(rng.uniform(-np.pi, np.pi, n))  # inconsistent, large cycle errors
    psi = o.ring_estimate(y)
    cost, ref = _ring_brute_force(y)
    assert np.allclose(wrap(psi - ref), 0, atol=1e-12)
    assert np.isclose(np.sum(wrap(psi - y) ** 2), cost)
    assert abs(wrap(psi.sum())) < 1e-12


def test_ring_is_exact_noise_free_and_near_pi():
    n = 7
    th = np.r_[0.0, np.full(n - 1, np.pi - 1e-3) * (-1) ** np.arange(n - 1)]
    y = wrap(np.roll(th, -1) - th)
    assert np.allclose(wrap(o.ring_estimate(y) - y), 0, atol=1e-14)
    e = ring_graph(n)
    s = o.synchronize(n, e, y)
    assert np.max(rel_err(s.theta, th)) < 1e-9
    with pytest.raises(ValueError, match="n >= 3"):
        o.ring_estimate([0.1, 0.2])


# --------------------------------------------------------------------------------------------
# noise-free exact recovery
# --------------------------------------------------------------------------------------------


def _graphs():
    rng = np.random.default_rng(7)
    n = 25
    tree = np.column_stack([np.arange(1, n), rng.integers(0, np.arange(1, n))])
    _, _, rgg, _ = network(60, 0.3, 0.0, 8)
    return {"ring": (12, ring_graph(12)), "tree": (n, tree), "random": (60, rgg)}


@pytest.mark.parametrize("name", ["ring", "tree", "random"])
def test_noise_free_exact_recovery(name):
    n, e = _graphs()[name]
    th = np.random.default_rng(1).uniform(-np.pi, np.pi, n)
    p = np.random.default_rng(2).random((n, 2))
    y = o.relative_rotations(e, *azimuths(p, th, e))
    s = o.synchronize(n, e, y)
    assert s.theta[0] == 0.0
    assert np.max(rel_err(s.theta, th)[s.localizable]) < 1e-9
    assert s.certified and s.cost < 1e-18
    cd = o.cycle_distributed(n, e, y)
    assert cd.converged and cd.iterations == 0
    assert np.max(rel_err(cd.theta, th)) < 1e-9
    orient = o.absolute_orientations(n, e, y)
    assert np.max(rel_err(orient.theta, th)) < 1e-9 and orient.consistency < 1e-12


def test_disconnected_graph_gets_one_reference_per_component():
    p, th, e, _ = network(40, 0.3, 0.0, 3)
    # two copies side by side, the second shifted by 40 nodes
    n = 80
    th2 = np.r_[th, np.random.default_rng(4).uniform(-np.pi, np.pi, 40)]
    e2 = np.vstack([e, e + 40])
    p2 = np.vstack([p, p])
    y = o.relative_rotations(e2, *azimuths(p2, th2, e2))
    comps = g.connected_components(n, e2)
    s = o.synchronize(n, e2, y)
    assert np.array_equal(s.components, comps.labels)
    assert np.array_equal(s.references, comps.roots)
    assert np.array_equal(s.localizable, comps.labels == comps.labels[0])
    assert not s.localizable.all()
    # every component is exact relative to its own reference
    ref = s.references[s.components]
    assert np.max(np.abs(wrap(s.theta - (th2 - th2[ref])))) < 1e-9
    assert np.all(s.theta[s.references] == 0)
    orient = o.absolute_orientations(n, e2, y, reference=45)
    assert orient.theta[45] == 0 and orient.localizable[45] and not orient.localizable[0]
    assert np.max(np.abs(wrap(orient.theta - (th2 - th2[orient.references[comps.labels]])))) < 1e-9
    crlb = o.orientation_crlb(n, e2, 0.1)
    assert crlb[0] == 0 and np.all(np.isinf(crlb[~s.localizable]))
    assert np.all(np.isfinite(crlb[s.localizable]))


def test_absolute_orientations_report_inconsistency():
    n = 5
    e = ring_graph(n)
    y = np.full(n, 0.3)  # cycle sum 1.5: inconsistent
    orient = o.absolute_orientations(n, e, y)
    assert np.isclose(orient.consistency, 1.5)
    with pytest.raises(ValueError, match="reference"):
        o.absolute_orientations(n, e, y, reference=n)


# --------------------------------------------------------------------------------------------
# eq. 4.7 / Theorem 21
# --------------------------------------------------------------------------------------------


def test_cycle_distributed_converges_below_the_bound_and_flags_above():
    p, th, e, y = network(30, 0.35, 0.05, 11)
    n = 30
    base = o.cycle_distributed(n, e, y, max_iters=20000)
    lam = base.lambda_max
    assert base.converged and base.kappa == pytest.approx(2 / (1 + lam))
    assert base.cycle_error_max[-1] <= 1e-9
    assert base.kappa_limit == pytest.approx(2 / lam)
    # Theorem 21's sufficient range, and beyond it up to the true limit 2 / lambda_max
    for kappa in (0.5 * 2 / (1 + lam), 0.97 * 2 / lam):
        r = o.cycle_distributed(n, e, y, kappa=kappa, max_iters=50000, history=False)
        assert r.converged
        assert np.allclose(wrap(r.psi - base.psi), 0, atol=1e-7)
    above = o.cycle_distributed(n, e, y, kappa=1.05 * 2 / lam, max_iters=3000, history=False)
    assert not above.converged and above.iterations == 3000
    assert above.cycle_error_max[-1] > 1e-3
    with pytest.raises(ValueError, match="kappa"):
        o.cycle_distributed(n, e, y, kappa=-1.0)


def test_cycle_distributed_history_and_contraction():
    p, th, e, y = network(10, 2.0, 0.1, 12)  # complete graph K10, as in Fig. 4.1/4.2
    n = 10
    r = o.cycle_distributed(n, e, y, max_iters=5000)
    m, cycles = len(e), len(e) - n + 1
    assert r.psi_history.shape == (r.iterations + 1, m)
    assert r.cycle_error_history.shape == (r.iterations + 1, cycles)
    assert np.allclose(r.psi_history[0], y)
    assert np.allclose(wrap(r.psi_history[-1] - r.psi), 0)
    norms = np.linalg.norm(r.cycle_error_history, axis=1)
    C = r.cycles.matrix.toarray()
    ev = np.linalg.eigvalsh(C @ C.T)
    rate = max(abs(1 - r.kappa * ev[0]), abs(1 - r.kappa * ev[-1]))
    # the sharpened Theorem 21: |eps(t+1)| <= max_i |1 - kappa lambda_i| |eps(t)|
    assert np.all(norms[1:] <= rate * norms[:-1] + 1e-13)  # rounding floor of C psi
    assert np.allclose(r.cycle_error_max, np.abs(r.cycle_error_history).max(axis=1))


@pytest.mark.parametrize("cycles", ["fundamental", "minimum"])
def test_cycle_distributed_limit_is_the_projection_onto_its_subspace(cycles):
    p, th, e, y = network(40, 0.3, 0.05, 13)
    n = 40
    r = o.cycle_distributed(n, e, y, cycles=cycles, max_iters=100000, tol=1e-12, history=False)
    assert r.converged
    C = r.cycles.matrix.toarray()
    # psi - y lies in the row space of C (the normal space of the affine subspace)
    d = wrap(r.psi - y)
    mu, *_ = np.linalg.lstsq(C.T, d, rcond=None)
    assert np.max(np.abs(C.T @ mu - d)) < 1e-9
    s = o.synchronize(n, e, y)
    assert np.max(np.abs(wrap(r.psi - s.psi))) < 1e-8
    assert np.isclose(np.sum(wrap(r.psi - y) ** 2), s.cost, rtol=1e-8)


def test_minimum_basis_uses_larger_step():
    p, th, e, y = network(50, 0.3, 0.02, 14)
    f = o.cycle_distributed(50, e, y, history=False, max_iters=50000)
    mn = o.cycle_distributed(50, e, y, cycles="minimum", history=False, max_iters=50000)
    assert mn.cycles.lengths.sum() < f.cycles.lengths.sum()
    assert mn.lambda_max < f.lambda_max and mn.kappa > f.kappa
    assert f.lambda_min == 1.0 and 0 < mn.lambda_min
    assert mn.kappa == pytest.approx(2 / (min(mn.lambda_min, 1.0) + mn.lambda_max))
    assert f.converged and mn.converged


# --------------------------------------------------------------------------------------------
# synchronize: optimality and certificate
# --------------------------------------------------------------------------------------------


def _brute_force_44(n, e, y, w):
    """Global minimum of (4.4) by enumerating integer corrections on fundamental cycles."""
    fb = g.fundamental_cycle_basis(n, e)
    C = fb.matrix.toarray()
    k0 = np.rint(C @ y / TWO_PI)
    best = np.inf
    W = np.diag(w)
    for dk in itertools.product((-1, 0, 1), repeat=C.shape[0]):
        k = k0 + np.array(dk)
        # projection of y onto C psi = 2 pi k in the W-metric
        lam = np.linalg.solve(C @ np.linalg.solve(W, C.T), C @ y - TWO_PI * k)
        psi = y - np.linalg.solve(W, C.T @ lam)
        best = min(best, float(np.sum(w * (psi - y) ** 2)))
    return best


@pytest.mark.parametrize("seed", range(4))
def test_synchronize_is_the_global_least_squares_optimum(seed):
    rng = np.random.default_rng(seed)
    n = 6
    pairs = np.array(list(itertools.combinations(range(n), 2)))
    e = pairs[rng.choice(len(pairs), 9, replace=False)]
    e = e[np.argsort(e[:, 0] * n + e[:, 1])]
    if g.connected_components(n, e).count > 1:
        e = np.vstack([e, np.column_stack([np.arange(n - 1), np.arange(1, n)])])
        e = np.unique(np.sort(e, axis=1), axis=0)
    th = rng.uniform(-np.pi, np.pi, n)
    w = rng.uniform(0.5, 2.0, len(e))
    y = wrap(th[e[:, 1]] - th[e[:, 0]] + 0.3 * rng.standard_normal(len(e)) / np.sqrt(w))
    s = o.synchronize(n, e, y, weights=w)
    best = _brute_force_44(n, e, y, w)
    assert s.cost == pytest.approx(best, rel=1e-9, abs=1e-12)
    assert s.lower_bound <= s.cost + 1e-12 and s.gap >= -1e-12
    # the weighted normal equations of the exact projection
    B = g.incidence_matrix(n, e)
    assert np.max(np.abs(B.T @ (w * s.residual))) < 1e-9


def test_certificate_holds_at_low_noise_and_bounds_are_consistent():
    p, th, e, y = network(200, 0.15, 0.01, 21)
    s = o.synchronize(200, e, y)
    assert s.certified and abs(s.certificate) < 1e-8
    assert s.lower_bound <= s.chordal_cost + 1e-12
    assert s.lower_bound <= s.cost and s.gap < 1e-4 * s.cost
    # no random start beats the certified chordal optimum
    B = g.incidence_matrix(200, e)
    rng = np.random.default_rng(0)
    for _ in range(3):
        t = s.theta + 0.3 * rng.standard_normal(200)
        for _ in range(300):
            r = B @ t - y
            t -= 0.05 * (B.T @ (2 * np.sin(r)))
        assert np.sum(2 * (1 - np.cos(B @ t - y))) >= s.chordal_cost - 1e-9


def test_certificate_of_a_non_optimal_point_is_negative():
    # A ring with a full 2 pi twist: theta_k = 2 pi k / n is a critical point of the chordal
    # cost with y = 0, but not the optimum (theta = 0); the certificate must reject it.
    n = 12
    e = ring_graph(n)
    y = np.zeros(n)
    B = g.incidence_matrix(n, e)
    W = o._connection_matrix(n, e, y, np.ones(n))
    twisted = TWO_PI * np.arange(n) / n
    cert = o._certify(n, W, B, y, np.ones(n), twisted, 1e-8)
    assert not cert.certified and cert.lam_min < -0.1
    assert cert.lower_bound <= 0.0 + 1e-12  # the true optimum has cost 0
    good = o._certify(n, W, B, y, np.ones(n), np.zeros(n), 1e-8)
    assert good.certified


def test_sparse_certificate_path_agrees_with_dense():
    p, th, e, y = network(500, 0.09, 0.05, 22)
    n = 500
    s = o.synchronize(n, e, y)
    B = g.incidence_matrix(n, e)
    W = o._connection_matrix(n, e, y, np.ones(len(e)))
    x = np.exp(1j * s.theta)
    lam = np.real(np.conj(x) * (W @ x))
    S = (np.diag(lam) - W.toarray()).astype(complex)
    dense = np.linalg.eigvalsh(S)[0]
    import scipy.sparse as sp

    sparse_val = o._lambda_min_hermitian(sp.csc_array(S), 1e-8 * lam.max())
    assert abs(sparse_val - dense) < 1e-8
    # a matrix with a clearly negative eigenvalue goes down the other path
    S2 = S - 0.5 * np.eye(n)
    assert abs(o._lambda_min_hermitian(sp.csc_array(S2), 1e-8) - (dense - 0.5)) < 1e-6
    assert B.shape == (len(e), n)


def test_wrap_around_near_pi():
    n = 30
    rng = np.random.default_rng(30)
    th = np.pi - 1e-4 * rng.random(n) * np.where(rng.random(n) < 0.5, 1, -1)
    th = wrap(th + np.where(rng.random(n) < 0.5, 0, 2e-4))
    p, _, e, y = network(n, 0.4, 0.0, 31, theta=th)
    s = o.synchronize(n, e, y)
    assert np.max(rel_err(s.theta, th)) < 1e-9
    assert np.all((s.theta >= -np.pi) & (s.theta < np.pi))
    assert np.all((s.psi >= -np.pi) & (s.psi < np.pi))
    cd = o.cycle_distributed(n, e, y)
    assert np.max(rel_err(cd.theta, th)) < 1e-9
    _, _, _, yn = network(n, 0.4, 0.01, 31, theta=th)
    sn = o.synchronize(n, e, yn)
    assert sn.certified and np.max(rel_err(sn.theta, th)) < 0.05
    edge = np.array([np.pi, -np.pi, -np.pi - 1e-15, np.pi - 1e-15, -1e-17, 3 * np.pi, -5 * np.pi])
    wrapped = wrap_angle(edge)
    assert np.all((wrapped >= -np.pi) & (wrapped < np.pi))
    assert np.allclose(np.exp(1j * wrapped), np.exp(1j * edge))


def test_weights_downweight_bad_edges():
    p, th, e, _ = network(40, 0.35, 0.0, 40)
    rng = np.random.default_rng(41)
    sig = np.where(rng.random(len(e)) < 0.2, 0.5, 0.01)
    y = wrap(th[e[:, 1]] - th[e[:, 0]] + sig * rng.standard_normal(len(e)))
    sw = o.synchronize(40, e, y, weights=1 / sig**2)
    su = o.synchronize(40, e, y)
    rms = [np.sqrt(np.mean(rel_err(r.theta, th) ** 2)) for r in (sw, su)]
    assert rms[0] < 0.7 * rms[1]


# --------------------------------------------------------------------------------------------
# Cramer-Rao bound
# --------------------------------------------------------------------------------------------


def test_crlb_is_effective_resistance_and_is_attained():
    n = 10
    p, th, e, _ = network(n, 0.6, 0.0, 50)
    sig = 0.05
    crlb = o.orientation_crlb(n, e, sig)
    B = g.incidence_matrix(n, e).toarray()
    Lp = np.linalg.pinv(B.T @ B / sig**2)
    reff = Lp[0, 0] + np.diag(Lp) - 2 * Lp[0]
    assert np.allclose(crlb**2, reff)
    assert np.allclose(o.orientation_crlb(n, e, np.full(len(e), sig)), crlb)
    rng = np.random.default_rng(51)
    err = []
    for _ in range(300):
        y = wrap(th[e[:, 1]] - th[e[:, 0]] + sig * rng.standard_normal(len(e)))
        err.append(wrap(o.synchronize(n, e, y).theta - (th - th[0])))
    ratio = np.sqrt(np.mean(np.square(err)) / np.mean(crlb**2))
    assert 0.9 < ratio < 1.1


def test_crlb_sparse_path_matches_dense():
    _, _, e, _ = network(700, 0.08, 0.0, 52)
    n = 700
    comps = g.connected_components(n, e)
    nodes = np.flatnonzero((comps.labels == comps.labels[0]) & (np.arange(n) > 0))
    B = g.incidence_matrix(n, e)
    J = (B.T @ B).tocsc()[nodes][:, nodes]
    dense = np.diag(np.linalg.inv(J.toarray()))
    assert np.allclose(o._inverse_diagonal(J.tocsc(), block=128), dense, rtol=1e-10)


# --------------------------------------------------------------------------------------------
# frame localization (Problem 7, Proposition 13)
# --------------------------------------------------------------------------------------------


def test_frame_localization_noise_free():
    n = 30
    p, th, e, _ = network(n, 0.45, 0.0, 60)
    a, b = azimuths(p, th, e)
    truth = (p - p[0]) @ np.array(
        [[np.cos(th[0]), -np.sin(th[0])], [np.sin(th[0]), np.cos(th[0])]]
    )  # rows: R(theta_0)^T (p_i - p_0)
    ranges = np.full(len(e), np.nan)
    ranges[3] = np.linalg.norm(p[e[3, 1]] - p[e[3, 0]])
    fr = o.frame_localization(n, e, a, b, ranges)
    assert fr.rigid and fr.scale_fixed and fr.frame_localizable
    assert np.max(np.abs(fr.positions - truth)) < 1e-9
    assert np.max(rel_err(fr.theta, th)) < 1e-9
    free = o.frame_localization(n, e, a, b)
    assert free.rigid and not free.scale_fixed and not free.frame_localizable
    s = np.sum(free.positions * truth) / np.sum(free.positions**2)
    assert s > 0 and np.max(np.abs(s * free.positions - truth)) < 1e-9
    with pytest.raises(ValueError, match="connected"):
        o.frame_localization(4, np.array([[0, 1], [2, 3]]), a[:2], b[:2])


# --------------------------------------------------------------------------------------------
# 3-D (chapter 5)
# --------------------------------------------------------------------------------------------


def network3(n, edges, sigma=0.0, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((n, 3))
    R = Rotation.random(n, random_state=seed).as_matrix()
    d = p[edges[:, 1]] - p[edges[:, 0]]
    d /= np.linalg.norm(d, axis=1)[:, None]
    uij = np.einsum("kba,kb->ka", R[edges[:, 0]], d) + sigma * rng.standard_normal(d.shape)
    uji = np.einsum("kba,kb->ka", R[edges[:, 1]], -d) + sigma * rng.standard_normal(d.shape)
    return p, R, uij, uji


def rot_err(est, R):
    truth = np.einsum("ba,kbc->kac", R[0], R)
    return np.max(np.linalg.norm(est - truth, axis=(1, 2)))


def strip(n):
    return np.array([(i, i + 1) for i in range(n - 1)] + [(i, i + 2) for i in range(n - 2)])


def test_feasible_rotations_lemma_10():
    e = np.array(list(itertools.combinations(range(5), 2)))
    _, R, uij, uji = network3(5, e)
    fr = o.feasible_rotations(uij, uji)
    assert np.allclose(np.einsum("kab,kb->ka", fr.H, uji), -uij)
    assert np.allclose(np.linalg.det(fr.H), 1)
    # the true R_j^i = exp(beta hat(u_ij)) H: R H^T fixes u_ij
    Rji = np.einsum("kba,kbc->kac", R[e[:, 0]], R[e[:, 1]])
    assert np.allclose(np.einsum("kab,kcb,kc->ka", Rji, fr.H, uij), uij)
    # degenerate: parallel and antiparallel bearings
    u = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    fd = o.feasible_rotations(u, u)
    assert np.allclose(np.einsum("kab,kb->ka", fd.H, u), -u) and np.allclose(fd.alpha, np.pi)
    assert np.allclose(o.feasible_rotations(u, -u).H, np.eye(3))


def test_three_node_complete_graph_double_root_lemma_23():
    e = np.array([[0, 1], [1, 2], [0, 2]])
    _, R, uij, uji = network3(3, e, seed=3)
    loc = o.localizability_3d(3, e)
    # The thesis says two solutions, not localizable (Lemma 23) ...
    assert not loc.thesis_localizable
    # ... but for real data the two roots of eq. 5.3 coincide: a unique (double) solution.
    sol = o.triangle_solutions(3, e, uij, uji)
    assert abs(sol.discriminant[0]) < 1e-12
    assert np.max(np.abs(wrap(sol.roots[0, 0] - sol.roots[0, 1]))) < 1e-6
    assert sol.closure[0] < 1e-12
    assert loc.localizable and loc.resolved_edges.all()
    res = o.synchronize_3d(3, e, uij, uji)
    assert rot_err(res.rotations, R) < 1e-9
    # Generic (noisy) data: two distinct exact solutions O(sqrt(noise)) apart, as Lemma 23
    # describes, and their midpoint within O(noise) of the truth.
    for seed in range(20):
        _, R, uij, uji = network3(3, e, 1e-6, seed)
        sol = o.triangle_solutions(3, e, uij, uji)
        if sol.discriminant[0] > 0:
            break
    fr = o.feasible_rotations(uij, uji)
    for k in range(2):
        Rs = [o._rodrigues(fr.axis[i], sol.roots[0, k, i]) @ fr.H[i] for i in range(3)]
        assert np.linalg.norm(Rs[0] @ Rs[1] @ Rs[2].T - np.eye(3)) < 1e-9
    spread = np.max(np.abs(wrap(sol.roots[0, 0] - sol.roots[0, 1])))
    assert spread > 1e-5
    assert rot_err(o.synchronize_3d(3, e, uij, uji).rotations, R) < 1e-4


@pytest.mark.parametrize(
    "name,n,edges",
    [
        ("strip", 9, strip(9)),
        ("K5", 5, np.array(list(itertools.combinations(range(5), 2)))),
        (
            "octahedron",
            6,
            np.array(
                [(i, j) for i, j in itertools.combinations(range(6), 2) if j != i + 3 or i >= 3]
            ),
        ),
    ],
)
def test_3d_triangulation_noise_free_recovery(name, n, edges):
    _, R, uij, uji = network3(n, edges, seed=5)
    loc = o.localizability_3d(n, edges)
    assert loc.localizable and loc.thesis_localizable, loc.reason
    res = o.synchronize_3d(n, edges, uij, uji)
    assert res.converged and res.localizable.all()
    assert rot_err(res.rotations, R) < 1e-9
    assert np.allclose(res.rotations[0], np.eye(3))
    assert res.cost < 1e-20


def test_3d_noisy_errors_scale_with_noise_and_pendant_nodes_are_not_localizable():
    e = np.vstack([strip(7), [[6, 7]]])  # node 7 hangs on a bridge
    errs = []
    for sigma in (1e-3, 1e-4):
        _, R, uij, uji = network3(8, e, sigma, seed=9)
        res = o.synchronize_3d(8, e, uij, uji)
        assert res.localizable[:7].all() and not res.localizable[7]
        assert np.all(np.isnan(res.rotations[7])) and np.isnan(res.beta[-1])
        errs.append(rot_err(res.rotations[:7], R[:7]))
    assert errs[0] < 0.02 and 5 < errs[0] / errs[1] < 20  # linear in the noise
    loc = o.localizability_3d(8, e)
    assert not loc.localizable and "[7]" in loc.reason
    assert loc.thesis_localizable  # Lemma 28 overlooks the bridge
    # a 4-cycle alone leaves a free rotation (no triangle)
    assert not o.localizability_3d(4, ring_graph(4)).localizable


def test_frame_localization_3d_noise_free():
    n = 6
    e = np.array(list(itertools.combinations(range(n), 2)))
    p, R, uij, uji = network3(n, e, seed=8)
    ranges = np.full(len(e), np.nan)
    ranges[0] = np.linalg.norm(p[1] - p[0])
    fr = o.frame_localization_3d(n, e, uij, uji, ranges)
    truth = (p - p[0]) @ R[0]  # rows: R_0^T (p_i - p_0)
    assert fr.frame_localizable
    assert np.max(np.abs(fr.positions - truth)) < 1e-9


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


def test_bad_input_raises_value_error_naming_the_problem():
    e = ring_graph(4)
    y = np.zeros(4)
    for fn in (
        lambda e_, y_: o.synchronize(4, e_, y_),
        lambda e_, y_: o.cycle_distributed(4, e_, y_),
        lambda e_, y_: o.absolute_orientations(4, e_, y_),
    ):
        with pytest.raises(ValueError, match=r"shape \(4,\)"):
            fn(e, y[:3])
        with pytest.raises(ValueError, match="NaN"):
            fn(e, np.r_[y[:3], np.nan])
        with pytest.raises(ValueError, match="inf"):
            fn(e, np.r_[y[:3], np.inf])
        with pytest.raises(ValueError, match="self-loops"):
            fn(np.vstack([e, [[2, 2]]]), np.zeros(5))
        with pytest.raises(ValueError, match="duplicate"):
            fn(np.vstack([e, [[1, 0]]]), np.zeros(5))
        with pytest.raises(ValueError, match="edges is empty"):
            fn(np.zeros((0, 2), dtype=int), np.zeros(0))
    with pytest.raises(ValueError, match="az_ji"):
        o.relative_rotations(e, y, y[:3])
    with pytest.raises(ValueError, match="NaN"):
        o.relative_rotations(e, y, np.r_[y[:3], np.nan])
    with pytest.raises(ValueError, match="edges is empty"):
        o.relative_rotations(np.zeros((0, 2)), [], [])
    with pytest.raises(ValueError, match="duplicate"):
        o.relative_rotations([[0, 1], [1, 0]], [0, 0], [0, 0])
    with pytest.raises(ValueError, match="weights"):
        o.synchronize(4, e, y, weights=[1, 1, 1, -1])
    with pytest.raises(ValueError, match="sigma"):
        o.orientation_crlb(4, e, 0.0)
    with pytest.raises(ValueError, match="u_ji"):
        o.synchronize_3d(4, e, np.ones((4, 3)), np.ones((3, 3)))
    with pytest.raises(ValueError, match="zero-length"):
        o.feasible_rotations(np.ones((4, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="ranges"):
        o.frame_localization(4, e, y, y, ranges=np.ones(3))


# --------------------------------------------------------------------------------------------
# reliability: numeric settings fail fast, with one line naming the argument
# --------------------------------------------------------------------------------------------


def test_synchronize_rejects_a_negative_iteration_count():
    """``max_iters=-5`` ran no iteration and returned the spanning-tree start silently."""
    _, _, e, y = network(20, 0.5, 0.05, 1)
    with pytest.raises(
        ValueError, match=r"^max_iters: must be an integer in \[0, 1000000\], got -5$"
    ):
        o.synchronize(20, e, y, max_iters=-5)
    with pytest.raises(ValueError, match=r"^tol: must be a finite number >= 0, got nan$"):
        o.synchronize(20, e, y, tol=np.nan)
    e3 = np.array([[0, 1], [1, 2], [0, 2]])
    _, _, uij, uji = network3(3, e3, seed=3)
    with pytest.raises(ValueError, match=r"^tol: must be a finite number >= 0, got nan$"):
        o.synchronize_3d(3, e3, uij, uji, tol=np.nan)
    with pytest.raises(
        ValueError, match=r"^max_iters: must be an integer in \[0, 1000000\], got -5$"
    ):
        o.synchronize_3d(3, e3, uij, uji, max_iters=-5)


def _orientation_calls():
    """(function, parameter, call with that parameter set) for every numeric setting."""
    _, _, e, y = network(20, 0.5, 0.05, 1)
    ring = ring_graph(4)
    yr = np.array([0.5, 0.7, -0.2, -0.6])
    e3 = np.array([[0, 1], [1, 2], [0, 2]])
    _, _, uij, uji = network3(3, e3, seed=3)
    return [
        ("cycle_distributed", "kappa", lambda v: o.cycle_distributed(4, ring, yr, kappa=v)),
        ("cycle_distributed", "max_iters", lambda v: o.cycle_distributed(4, ring, yr, max_iters=v)),
        ("cycle_distributed", "tol", lambda v: o.cycle_distributed(4, ring, yr, tol=v)),
        ("synchronize", "tol", lambda v: o.synchronize(20, e, y, tol=v)),
        ("synchronize", "max_iters", lambda v: o.synchronize(20, e, y, max_iters=v)),
        ("synchronize_3d", "tol", lambda v: o.synchronize_3d(3, e3, uij, uji, tol=v)),
        ("synchronize_3d", "max_iters", lambda v: o.synchronize_3d(3, e3, uij, uji, max_iters=v)),
        ("absolute_orientations", "reference",
         lambda v: o.absolute_orientations(4, ring, yr, reference=v)),
        ("orientation_crlb", "sigma", lambda v: o.orientation_crlb(4, ring, v)),
    ]  # fmt: skip


ORIENTATION_CASES = [
    pytest.param(call, name, bad, id=f"{fn}-{name}-{bad}")
    for fn, name, call in _orientation_calls()
    for bad in (np.nan, np.inf, -1.0)
]


@pytest.mark.parametrize(("call", "name", "bad"), ORIENTATION_CASES)
def test_every_numeric_setting_rejects_nan_inf_and_negatives(call, name, bad):
    # (orientation_crlb's sigma is a per-edge array check: "sigma must be positive ...")
    with pytest.raises(ValueError, match=rf"^{name}:? must be ") as info:
        call(bad)
    assert "\n" not in str(info.value)


def test_every_numeric_setting_accepts_a_valid_value():
    good = {"max_iters": 10, "reference": 1, "kappa": 0.3, "tol": 1e-6, "sigma": 0.1}
    for _fn, name, call in _orientation_calls():
        call(good[name])
