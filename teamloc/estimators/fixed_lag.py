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
* The forward sweep ``S_k = D_k - B_{k-1}^T S_{k-1}^{-1} B_{k-1}``
  (``team_factors._factor_blocks``) is kept as ``S_k^{-1}`` per block and
  redone only from the first block that changed: a new tick changes the last two blocks.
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
        Largest number of blocks (the oldest is marginalized beyond it).
    """

    _ARRAYS = ("own_H", "own_g", "in_H", "in_g", "out_H", "out_g", "D", "B", "g", "Sinv")

    def __init__(self, size: int, window: int) -> None:
        self.n, self.cap = size, window + 1
        n = size
        # Storage for two windows: dropping the first block moves the live region's start
        # instead of shifting ten arrays every tick; it is copied back once per window.
        vectors = ("own_g", "in_g", "out_g", "g")
        self._store = {
            name: np.zeros((2 * self.cap, n) if name in vectors else (2 * self.cap, n, n))
            for name in self._ARRAYS
        }
        self._start = 0
        self._views()
        self.K = 0
        self.valid = 0  # blocks [0, valid) have a current factorization

    def _views(self) -> None:
        """The live region of every array (``self.D`` etc.), from the current start."""
        s = self._start
        for name, arr in self._store.items():
            setattr(self, name, arr[s : s + self.cap])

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
        on the new one, ``cross`` between them)."""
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
        """Replace block k's own factors' Hessian and gradient."""
        self.own_H[k], self.own_g[k] = H, g
        self._refresh(k)

    def set_link(self, k: int, H_prev, g_prev, H_cur, g_cur, cross) -> None:
        """Replace the odometry link from block k - 1 to block k."""
        n = self.n
        z = np.zeros((n, n))
        self.out_H[k - 1] = z if H_prev is None else H_prev
        self.out_g[k - 1] = 0.0 if g_prev is None else g_prev
        self.in_H[k] = z if H_cur is None else H_cur
        self.in_g[k] = 0.0 if g_cur is None else g_cur
        self.B[k - 1] = cross
        self._refresh(k - 1)
        self._refresh(k)

    def _refresh(self, k: int) -> None:
        out_H = self.out_H[k] if k < self.K - 1 else 0.0
        out_g = self.out_g[k] if k < self.K - 1 else 0.0
        self.D[k] = self.own_H[k] + self.in_H[k] + out_H
        self.g[k] = self.own_g[k] + self.in_g[k] + out_g
        if k == self.K - 1:
            self.B[k] = 0.0
        self.valid = min(self.valid, k)

    def invalidate(self, k: int = 0) -> None:
        """Force a new factorization from block k on."""
        self.valid = min(self.valid, k)

    # --- solving ----------------------------------------------------------------------------
    def factor(self) -> bool:
        """Bring the forward sweep up to date; False if the system is not positive definite."""
        K = self.K
        if self.valid >= K:
            return True
        ok = tf._factor_blocks(self.D[:K], self.B[:K], self.Sinv[:K], self.valid)
        self.valid = K if ok else 0
        return ok

    def solve(self) -> np.ndarray:
        """The Gauss-Newton step (K, n) of the window (raises if not positive definite)."""
        if not self.factor():
            raise np.linalg.LinAlgError(
                "Window.solve: the normal equations are not positive definite"
            )
        return tf._solve_factored(self.B[: self.K], self.Sinv[: self.K], self.g[: self.K])

    def last_covariance(self) -> np.ndarray:
        """Marginal covariance (n, n) of the last block (after :meth:`factor`)."""
        return self.Sinv[self.K - 1].copy()

    # --- marginalization --------------------------------------------------------------------
    def marginalize_first(self) -> tuple[np.ndarray, np.ndarray]:
        """Drop block 0; return the prior ``(Lambda, b)`` it leaves on the new block 0 (the
        Schur complement of its linearized factors), already added to that block's own
        factors."""
        if self.K < 2:
            raise RuntimeError("Window.marginalize_first: needs two blocks")
        if not self.factor():
            raise np.linalg.LinAlgError("Window.marginalize_first: not positive definite")
        # D_0^{-1} = Sinv[0] (the first block's S is its D).
        Z = self.Sinv[0] @ self.B[0]
        lam = self.in_H[1] - self.B[0].T @ Z
        lam = 0.5 * (lam + lam.T)
        b = self.in_g[1] - Z.T @ self.g[0]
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
        return lam, b
