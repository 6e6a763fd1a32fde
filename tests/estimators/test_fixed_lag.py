"""The fixed-lag window: incremental factorization and marginalization."""

from __future__ import annotations

import numpy as np

from teamloc.estimators.fixed_lag import Window


def _spd(n, rng):
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


def test_window_solution_equals_the_dense_problem_and_marginalization_is_exact():
    """A chain of blocks with odometry-like couplings: the window's step equals the dense
    solve; after marginalizing the oldest blocks, the remaining blocks' solution is still the
    full problem's (marginalization of a linear-Gaussian problem is exact)."""
    rng = np.random.default_rng(0)
    n, K = 4, 7
    own = [(_spd(n, rng), rng.normal(size=n)) for _ in range(K)]
    links = []
    for _ in range(K - 1):
        L = rng.normal(size=(2 * n, 2 * n)) * 0.5
        H = L @ L.T
        links.append((H[:n, :n], H[n:, n:], H[:n, n:], rng.normal(size=n), rng.normal(size=n)))
    Hd = np.zeros((K * n, K * n))
    gd = np.zeros(K * n)
    for k, (H, g) in enumerate(own):
        Hd[k * n : (k + 1) * n, k * n : (k + 1) * n] += H
        gd[k * n : (k + 1) * n] += g
    for k, (Hp, Hc, C, gp, gc) in enumerate(links):
        a, b = slice(k * n, (k + 1) * n), slice((k + 1) * n, (k + 2) * n)
        Hd[a, a] += Hp
        Hd[b, b] += Hc
        Hd[a, b] += C
        Hd[b, a] += C.T
        gd[a] += gp
        gd[b] += gc
    full = np.linalg.solve(Hd, -gd).reshape(K, n)
    w = Window(n, window=3)
    for k in range(K):
        H, g = own[k]
        if k == 0:
            w.append(H, g, np.zeros((n, n)))
        else:
            Hp, Hc, C, gp, gc = links[k - 1]
            w.append(H, g, C, Hp, Hc, gp, gc)
        if w.K > 3:
            w.marginalize_first()
        step = w.solve()
        # The last block of the window is the filtering solution of the blocks so far.
        sub = np.linalg.solve(
            Hd[: (k + 1) * n, : (k + 1) * n] - _later_links(links, k, n), -_g_upto(own, links, k, n)
        )
        np.testing.assert_allclose(step[-1], sub.reshape(k + 1, n)[-1], atol=1e-10)
        cov = np.linalg.inv(Hd[: (k + 1) * n, : (k + 1) * n] - _later_links(links, k, n))[-n:, -n:]
        np.testing.assert_allclose(w.last_covariance(), cov, atol=1e-10)
    np.testing.assert_allclose(step, full[-w.K :], atol=1e-10)


def _later_links(links, k, n):
    """The dense Hessian of blocks 0..k includes the first half of link k -> k+1; remove it."""
    out = np.zeros(((k + 1) * n, (k + 1) * n))
    if k < len(links):
        Hp = links[k][0]
        out[k * n :, k * n :] = Hp
    return out


def _g_upto(own, links, k, n):
    g = np.zeros((k + 1) * n)
    for j in range(k + 1):
        g[j * n : (j + 1) * n] += own[j][1]
    for j in range(k):
        _, _, _, gp, gc = links[j]
        g[j * n : (j + 1) * n] += gp
        g[(j + 1) * n : (j + 2) * n] += gc
    return g


def test_replacing_a_block_refactors_from_there():
    rng = np.random.default_rng(1)
    n = 3
    w = Window(n, window=5)
    for k in range(4):
        C = rng.normal(size=(n, n)) * 0.1
        if k == 0:
            w.append(_spd(n, rng), rng.normal(size=n), np.zeros((n, n)))
        else:
            w.append(
                _spd(n, rng), rng.normal(size=n), C, np.eye(n), np.eye(n), np.zeros(n), np.zeros(n)
            )
    w.solve()
    assert w.valid == 4
    w.set_own(2, _spd(n, rng), rng.normal(size=n))
    assert w.valid == 2
    step = w.solve()
    D, B = w.D[:4].copy(), w.B[:4].copy()
    Hd = np.zeros((4 * n, 4 * n))
    for k in range(4):
        Hd[k * n : (k + 1) * n, k * n : (k + 1) * n] = D[k]
        if k < 3:
            Hd[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = B[k]
            Hd[(k + 1) * n : (k + 2) * n, k * n : (k + 1) * n] = B[k].T
    np.testing.assert_allclose(step.ravel(), np.linalg.solve(Hd, -w.g[:4].ravel()), atol=1e-10)


def test_kept_substitutions_equal_a_fresh_solve_through_any_sequence_of_changes():
    """Appends, replaced blocks and links (Window.replace), marginalizations in random order:
    every step equals solve_block_tridiagonal on the window's current system from scratch."""
    from teamloc.estimators.team_factors import solve_block_tridiagonal

    rng = np.random.default_rng(7)
    n = 4
    w = Window(n, window=6)

    def link():
        L = rng.normal(size=(2 * n, 2 * n)) * 0.5
        H = L @ L.T
        return H[:n, :n], rng.normal(size=n), H[n:, n:], rng.normal(size=n), H[:n, n:]

    w.append(_spd(n, rng), rng.normal(size=n), np.zeros((n, n)))
    for _ in range(60):
        op = rng.integers(3)
        if op == 0 or w.K < 2:
            if w.K == w.cap:
                w.marginalize_first()
            Hp, gp, Hc, gc, C = link()
            w.append(_spd(n, rng), rng.normal(size=n), C, Hp, Hc, gp, gc)
        elif op == 1:
            ks = rng.choice(w.K, size=min(w.K, 2), replace=False)
            own = {int(k): (_spd(n, rng), rng.normal(size=n)) for k in ks}
            links = {int(j): link() for j in range(1, w.K) if rng.random() < 0.3}
            w.replace(own, links)
        else:
            w.marginalize_first()
        step = w.solve()
        fresh, cov, ok = solve_block_tridiagonal(w.D[: w.K], w.B[: w.K], w.g[: w.K])
        assert ok
        np.testing.assert_allclose(step, fresh, atol=1e-9)
        np.testing.assert_allclose(w.last_covariance(), cov, atol=1e-9)


def test_a_copied_window_continues_exactly_like_the_original():
    """Copies and pickles taken mid-run, after marginalizations have moved the live region
    along its storage, give bit-identical steps afterwards (the live arrays are views of the
    storage: a copy must rebuild them, not copy them apart)."""
    import copy
    import pickle

    rng = np.random.default_rng(3)
    n = 3

    def feed(windows, k):
        H, g = _spd(n, rng), rng.normal(size=n)
        L = rng.normal(size=(2 * n, 2 * n)) * 0.5
        Hl = L @ L.T
        args = (Hl[:n, :n], Hl[n:, n:], rng.normal(size=n), rng.normal(size=n))
        for w in windows:
            if k == 0:
                w.append(H, g, np.zeros((n, n)))
            else:
                w.append(H, g, Hl[:n, n:], args[0], args[1], args[2], args[3])
            if w.K > 4:
                w.marginalize_first()

    w = Window(n, window=4)
    for k in range(7):
        feed([w], k)
    copies = [w, copy.deepcopy(w), pickle.loads(pickle.dumps(w))]
    for k in range(7, 20):
        feed(copies, k)
        steps = [c.solve() for c in copies]
        for s in steps[1:]:
            np.testing.assert_array_equal(s, steps[0])
