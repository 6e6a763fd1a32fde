"""Shared fixtures: synthetic team trajectories (smooth, inside an arena, no physics)."""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.geometry import wrap_angle


def wander(n: int, T: int, dt: float, seed: int, arena: float = 1.5, speed: float = 0.1, air=()):
    """(T, n, 4) poses of robots driving smooth random curves that turn back at the arena's
    edge; aerial robots (indices in ``air``) also bob in height around 1 m."""
    rng = np.random.default_rng(seed)
    X = np.zeros((T, n, 4))
    X[0, :, :2] = rng.uniform(-arena, arena, (n, 2))
    X[0, :, 3] = rng.uniform(-np.pi, np.pi, n)
    is_air = np.isin(np.arange(n), list(air))
    X[:, :, 2] = np.where(is_air, 1.0, 0.0)
    w = rng.uniform(-0.5, 0.5, n)
    for k in range(1, T):
        w = 0.9 * w + 0.1 * rng.uniform(-1, 1, n)
        home = wrap_angle(np.arctan2(-X[k - 1, :, 1], -X[k - 1, :, 0]) - X[k - 1, :, 3])
        far = np.hypot(X[k - 1, :, 0], X[k - 1, :, 1]) > arena
        w = np.where(far, np.sign(home), w)
        v = speed * (1 + 0.3 * np.sin(0.05 * k + np.arange(n)))
        mid = X[k - 1, :, 3] + 0.5 * w * dt
        X[k, :, 0] = X[k - 1, :, 0] + v * dt * np.cos(mid)
        X[k, :, 1] = X[k - 1, :, 1] + v * dt * np.sin(mid)
        X[k, :, 3] = wrap_angle(X[k - 1, :, 3] + w * dt)
        X[k, :, 2] = np.where(is_air, 1.0 + 0.2 * np.sin(0.05 * k), 0.0)
    return X


@pytest.fixture
def wandering():
    return wander


LANDMARKS = np.array([[2.0, 2.0, 0.0], [-2.0, 2.0, 0.0], [2.0, -2.0, 0.0], [-2.0, -2.0, 0.0]])


@pytest.fixture
def landmarks():
    return LANDMARKS.copy()
