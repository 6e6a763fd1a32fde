"""The fixed-lag smoother's window: cached linearizations, an incremental block factorization and
marginalization by the Schur complement.

The window holds the team's poses at its last ticks (*blocks*, see
:mod:`teamloc.estimators.team_factors` for the layout) and the factors on them. Its
Gauss-Newton normal equations are block tridiagonal - diagonal blocks ``D_k``, couplings
``B_k`` from the odometry between ticks k and k + 1, gradients ``g_k`` - and are kept between
updates rather than rebuilt:

* Each block is linearized at its own point ``X_lin``: the Hessian and gradient of its own
  factors (measurements, pose priors, and, for the first block, the marginalization prior)
  and of the odometry links to its neighbours are cached. A block is linearized again only
  when its estimate has moved from ``X_lin`` by more than ``relinearize`` (metres / radians,
  the largest coordinate), as in iSAM2's fluid relinearization; 0 relinearizes every time.
* The forward sweep ``S_k = D_k - B_{k-1}^T S_{k-1}^{-1} B_{k-1}`` (the one of
  :func:`~teamloc.estimators.team_factors.solve_block_tridiagonal`) is kept as ``S_k^{-1}`` per
  block and redone only from the first block that changed: a new tick changes the last two
  blocks.
* ``S_k`` is the information of block k given everything before it, so ``S_{K-1}^{-1}`` is the
  marginal covariance of the newest tick, and marginalizing the oldest block is free: its
  Schur complement onto the next block is ``S_1`` itself. The prior it leaves
  (``Lambda = H_in - B_0^T D_0^{-1} B_0`` on block 1, with the gradient that goes with it) is
  kept with its linearization point and re-applied when that block is linearized again.

Examples
--------
>>> import numpy as np
>>> w = Window(size=1, window=3)
>>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))       # a prior pulling x0 to 1
>>> w.append(np.eye(1), np.zeros(1), -np.eye(1), coupling_prev=np.eye(1), coupling_cur=np.eye(1))
>>> np.round(w.solve().ravel(), 6).tolist()                        # x1 follows x0 by odometry
[0.666667, 0.333333]
"""

from __future__ import annotations

import numpy as np

from teamloc.estimators import team_factors as tf

__all__ = ["Window"]


class Window:
    """Block-tridiagonal normal equations of a sliding window, kept incrementally.

    This class knows matrices, not robots: callers (the team localizer) compute each block's
    contributions and hand them over. Block ``k``'s diagonal is
    ``own[k] + link_in[k] + link_out[k]`` (its own factors; its part of the odometry from
    ``k - 1``; its part of the odometry to ``k + 1``), the coupling ``B[k]`` belongs to the
    odometry from ``k`` to ``k + 1``.

    Parameters
    ----------
    size : int
        Dimension n of a block.
    window : int
        Largest number of blocks (the oldest is marginalized beyond it); the window holds
        ``window + 1`` blocks at most, between an append and the marginalization it calls for.

    Attributes
    ----------
    K : int
        Number of blocks now.
    D, B, g : ndarray
        Views of the assembled system: diagonal blocks (K, n, n), couplings (K, n, n) and
        gradients (K, n) in their first K entries (read them; change the factors through
        :meth:`set_own` and :meth:`set_link`, which keep them and the factorization current).
    Sinv : ndarray
        ``S_k^{-1}`` of the forward sweep (current for blocks ``[0, valid)``).
    valid : int
        Number of leading blocks whose factorization is current.
    Y, y_valid : ndarray, int
        The forward substitution ``y_k`` of the last solve, current for blocks
        ``[0, y_valid)`` (so a solve redoes it only from the first block that changed; the
        back substitution runs over the whole window).

    Examples
    --------
    Two scalar blocks: a prior pulls x0 to 1, another pulls x1 to 0, odometry says x1 = x0:

    >>> w = Window(size=1, window=3)
    >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
    >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
    >>> w.K, np.round(w.solve().ravel(), 6).tolist()
    (2, [0.666667, 0.333333])
    """

    _ARRAYS = ("own_H", "own_g", "in_H", "in_g", "out_H", "out_g", "D", "B", "g", "Sinv", "Y")

    def __init__(self, size: int, window: int) -> None:
        self.n, self.cap = size, window + 1
        n = size
        # Storage for two windows: dropping the first block moves the live region's start
        # instead of shifting ten arrays every tick; it is copied back once per window.
        vectors = ("own_g", "in_g", "out_g", "g", "Y")
        self._store = {
            name: np.zeros((2 * self.cap, n) if name in vectors else (2 * self.cap, n, n))
            for name in self._ARRAYS
        }
        self._start = 0
        self._views()
        self.K = 0
        self.valid = 0  # blocks [0, valid) have a current factorization
        self.y_valid = 0  # and a current forward substitution

    def _views(self) -> None:
        """The live region of every array (``self.D`` etc.), from the current start."""
        s = self._start
        for name, arr in self._store.items():
            setattr(self, name, arr[s : s + self.cap])

    # Copies and pickles keep the storage only: a copied view would no longer alias its
    # storage (numpy copies each array on its own), and the copy would drift from the original.
    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in self._ARRAYS}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._views()

    # --- building ---------------------------------------------------------------------------
    def append(
        self,
        own_H: np.ndarray,
        own_g: np.ndarray,
        cross: np.ndarray,
        coupling_prev: np.ndarray | None = None,
        coupling_cur: np.ndarray | None = None,
        grad_prev: np.ndarray | None = None,
        grad_cur: np.ndarray | None = None,
    ) -> None:
        """A new last block: its own factors, and the odometry link from the previous block
        (``coupling_prev``/``grad_prev`` on the previous block, ``coupling_cur``/``grad_cur``
        on the new one, ``cross`` between them).

        Parameters
        ----------
        own_H, own_g : (n, n), (n,) ndarray
            Hessian and gradient of the new block's own factors.
        cross : (n, n) ndarray
            Hessian block coupling the previous block to the new one (``B[K-2]`` after the
            call); ignored for the first block.
        coupling_prev, grad_prev : (n, n), (n,) ndarray, optional
            The link's Hessian and gradient on the previous block (None: zero).
        coupling_cur, grad_cur : (n, n), (n,) ndarray, optional
            The link's Hessian and gradient on the new block (None: zero).

        Raises
        ------
        RuntimeError
            The window already holds ``window + 1`` blocks (marginalize first).

        Examples
        --------
        >>> w = Window(size=1, window=3)
        >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
        >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
        >>> w.K, np.round(w.D[:2].ravel(), 6).tolist(), np.round(w.B[:2].ravel(), 6).tolist()
        (2, [2.0, 2.0], [-1.0, 0.0])
        """
        if self.K == self.cap:
            raise RuntimeError("Window.append: full; marginalize first")
        k = self.K
        self.K += 1
        self.set_own(k, own_H, own_g)
        if k > 0:
            self.set_link(k, coupling_prev, grad_prev, coupling_cur, grad_cur, cross)
        else:
            self._refresh(k)

    def set_own(self, k: int, H: np.ndarray, g: np.ndarray) -> None:
        """Replace block k's own factors' Hessian and gradient.

        Parameters
        ----------
        k : int
            The block, in ``[0, K)``.
        H, g : (n, n), (n,) ndarray
            Hessian and gradient of its own factors. They replace what
            :meth:`marginalize_first` added to the first block, so there they must include
            the marginalization prior.

        Examples
        --------
        >>> w = Window(size=1, window=3)
        >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
        >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
        >>> w.set_own(1, np.zeros((1, 1)), np.zeros(1))  # drop the prior on x1
        >>> np.round(w.solve().ravel(), 6).tolist()
        [1.0, 1.0]
        """
        self.own_H[k], self.own_g[k] = H, g
        self._refresh(k)

    def set_link(
        self,
        k: int,
        H_prev: np.ndarray | None,
        g_prev: np.ndarray | None,
        H_cur: np.ndarray | None,
        g_cur: np.ndarray | None,
        cross: np.ndarray,
    ) -> None:
        """Replace the odometry link from block k - 1 to block k.

        Parameters
        ----------
        k : int
            The later block, in ``[1, K)``.
        H_prev, g_prev : (n, n), (n,) ndarray or None
            The link's Hessian and gradient on block k - 1 (None: zero).
        H_cur, g_cur : (n, n), (n,) ndarray or None
            The link's Hessian and gradient on block k (None: zero).
        cross : (n, n) ndarray
            The coupling ``B[k-1]``.

        Examples
        --------
        >>> w = Window(size=1, window=3)
        >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
        >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
        >>> w.set_link(1, np.eye(1), np.ones(1), np.eye(1), -np.ones(1), -np.eye(1))  # x1 ~ x0 + 1
        >>> np.round(w.solve().ravel(), 6).tolist()
        [0.333333, 0.666667]
        """
        self._store_link(k, H_prev, g_prev, H_cur, g_cur, cross)
        self._refresh(k - 1)
        self._refresh(k)

    def replace(self, own: dict, links: dict) -> None:
        """Replace several blocks' own factors and several odometry links at once, each
        block's sums made once (what :meth:`set_own` and :meth:`set_link` do one at a time).

        Parameters
        ----------
        own : dict
            ``{k: (H, g)}`` as in :meth:`set_own`.
        links : dict
            ``{k: (H_prev, g_prev, H_cur, g_cur, cross)}`` as in :meth:`set_link`.

        Examples
        --------
        >>> w = Window(size=1, window=3)
        >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
        >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
        >>> one = (np.eye(1), np.ones(1), np.eye(1), -np.ones(1), -np.eye(1))  # x1 ~ x0 + 1
        >>> w.replace({1: (np.zeros((1, 1)), np.zeros(1))}, {1: one})  # and no prior on x1
        >>> np.round(w.solve().ravel(), 6).tolist()
        [1.0, 2.0]
        """
        touched = set(own)
        for k, (H, g) in own.items():
            self.own_H[k], self.own_g[k] = H, g
        for k, (H_prev, g_prev, H_cur, g_cur, cross) in links.items():
            self._store_link(k, H_prev, g_prev, H_cur, g_cur, cross)
            touched.update((k - 1, k))
        for k in sorted(touched):
            self._refresh(k)

    def _store_link(self, k, H_prev, g_prev, H_cur, g_cur, cross) -> None:
        self.out_H[k - 1] = 0.0 if H_prev is None else H_prev
        self.out_g[k - 1] = 0.0 if g_prev is None else g_prev
        self.in_H[k] = 0.0 if H_cur is None else H_cur
        self.in_g[k] = 0.0 if g_cur is None else g_cur
        self.B[k - 1] = cross

    def _refresh(self, k: int) -> None:
        np.add(self.own_H[k], self.in_H[k], out=self.D[k])
        np.add(self.own_g[k], self.in_g[k], out=self.g[k])
        if k < self.K - 1:
            self.D[k] += self.out_H[k]
            self.g[k] += self.out_g[k]
        if k == self.K - 1:
            self.B[k] = 0.0
        self.valid = min(self.valid, k)

    def invalidate(self, k: int = 0) -> None:
        """Force a new factorization from block k on: the next :meth:`factor` redoes the sweep
        from there.

        Parameters
        ----------
        k : int
            The first block to factor again.

        Examples
        --------
        >>> w = Window(size=1, window=3)
        >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
        >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
        >>> w.factor(), w.valid
        (True, 2)
        >>> w.invalidate(1); w.valid
        1
        """
        self.valid = min(self.valid, k)
        self.y_valid = min(self.y_valid, k)

    # --- solving ----------------------------------------------------------------------------
    def factor(self) -> bool:
        """Bring the forward sweep up to date, from the first block that changed.

        Returns
        -------
        bool
            False if the system is not positive definite (then nothing counts as factored).

        Examples
        --------
        >>> w = Window(size=1, window=3)
        >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
        >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
        >>> w.factor(), np.round(w.Sinv[:2].ravel(), 6).tolist()
        (True, [0.5, 0.666667])
        >>> bad = Window(size=1, window=3)
        >>> bad.append(-np.eye(1), np.zeros(1), np.zeros((1, 1)))
        >>> bad.factor()
        False
        """
        K = self.K
        if self.valid >= K:
            return True
        ok = tf._factor_blocks(self.D[:K], self.B[:K], self.Sinv[:K], self.valid)
        # The forward substitution from the first refactored block on is stale too.
        self.y_valid = min(self.y_valid, self.valid)
        self.valid = K if ok else 0
        return ok

    def solve(self) -> np.ndarray:
        """The Gauss-Newton step of the window: the solution of ``H delta = -g``.

        Returns
        -------
        (K, n) ndarray
            The step of every block from its linearization point.

        Raises
        ------
        numpy.linalg.LinAlgError
            The normal equations are not positive definite.

        Examples
        --------
        >>> w = Window(size=1, window=3)
        >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
        >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
        >>> np.round(w.solve(), 6).tolist()
        [[0.666667], [0.333333]]
        """
        if not self.factor():
            raise np.linalg.LinAlgError(
                "Window.solve: the normal equations are not positive definite"
            )
        K = self.K
        tf._forward_substitute(self.B[:K], self.Sinv[:K], self.g[:K], self.Y[:K], self.y_valid)
        self.y_valid = K
        return tf._back_substitute(self.B[:K], self.Sinv[:K], self.Y[:K])

    def last_covariance(self) -> np.ndarray:
        """Marginal covariance of the last block (after :meth:`factor` or :meth:`solve`).

        Returns
        -------
        (n, n) ndarray
            ``S_{K-1}^{-1}``, a copy.

        Examples
        --------
        >>> w = Window(size=1, window=3)
        >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
        >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
        >>> w.factor(), np.round(w.last_covariance(), 6).tolist()  # of inv([[2, -1], [-1, 2]])
        (True, [[0.666667]])
        """
        return self.Sinv[self.K - 1].copy()

    # --- marginalization --------------------------------------------------------------------
    def marginalize_first(self) -> tuple[np.ndarray, np.ndarray]:
        """Drop block 0; return the prior ``(Lambda, b)`` it leaves on the new block 0 (the
        Schur complement of its linearized factors), already added to that block's own
        factors.

        Returns
        -------
        Lambda : (n, n) ndarray
            Information of the prior (symmetric).
        b : (n,) ndarray
            Its gradient at the new block 0's linearization point.

        Raises
        ------
        RuntimeError
            Fewer than two blocks.
        numpy.linalg.LinAlgError
            The normal equations are not positive definite.

        Examples
        --------
        >>> w = Window(size=1, window=3)
        >>> w.append(np.eye(1), np.array([-1.0]), np.zeros((1, 1)))  # x0: a prior pulling it to 1
        >>> w.append(np.eye(1), np.zeros(1), -np.eye(1), np.eye(1), np.eye(1))  # x1 ~ 0, x1 ~ x0
        >>> lam, b = w.marginalize_first()
        >>> np.round(lam, 6).tolist(), np.round(b, 6).tolist()
        ([[0.5]], [-0.5])
        >>> w.K, np.round(w.solve(), 6).tolist()  # x1 as before: marginalization is exact
        (1, [[0.333333]])
        """
        if self.K < 2:
            raise RuntimeError("Window.marginalize_first: needs two blocks")
        if not self.factor():
            raise np.linalg.LinAlgError("Window.marginalize_first: not positive definite")
        # D_0^{-1} = Sinv[0] (the first block's S is its D).
        lam, b = tf._marginal_prior(self.Sinv[0], self.B[0], self.in_H[1], self.in_g[1], self.g[0])
        K = self.K
        if self._start + self.cap >= 2 * self.cap:
            for arr in self._store.values():  # back to the front, once per window
                arr[:K] = arr[self._start : self._start + K]
            self._start = 0
        self._start += 1
        self._views()
        self.K -= 1
        self.own_H[0] += lam
        self.own_g[0] += b
        self.in_H[0] = 0.0
        self.in_g[0] = 0.0
        # D_new[0] = S_1 of the old sweep: the factorization of the remaining blocks holds.
        self.D[0] = self.own_H[0] + (self.out_H[0] if self.K > 1 else 0.0)
        self.g[0] = self.own_g[0] + (self.out_g[0] if self.K > 1 else 0.0)
        self.valid = max(self.valid - 1, 0)
        # y of the new block 0 is -g[0]: the old y_1, so the kept substitution holds too.
        self.y_valid = max(self.y_valid - 1, 0)
        return lam, b
