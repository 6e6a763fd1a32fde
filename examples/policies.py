"""Policies for ``teamloc/TeamLocalization-v0`` that read only the observation.

* :func:`random_policy`: uniform random wheel speeds.
* :class:`KeepInSight`: a flocking heuristic that keeps neighbours in sight. Each e-puck steers
  towards the mean bearing of the robots it currently sees (cohesion) unless one is closer
  than ``too_close`` by range (then it steers away), and stops turning once it sees at least
  ``enough`` of the others. Bearings and ranges are in the robot's own frame, so no common
  frame or ground truth is needed.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from teamloc.models.scene import EPUCK_MAX_WHEEL_SPEED
from teamloc.sim.control import unicycle_to_wheels


def random_policy(space: spaces.Space, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A uniform sample of the action space (the observation is ignored)."""
    return space.sample()


class KeepInSight:
    """Cohesion/separation steering on the robots' own bearings and ranges (e-pucks only)."""

    def __init__(self, enough: int = 3, too_close: float = 0.25, speed: float = 0.08) -> None:
        self.enough, self.too_close, self.speed = enough, too_close, speed

    def __call__(self, space: spaces.Space, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        seen = obs["bearing_mask"].astype(bool)
        az = obs["azimuth"].astype(float)
        rng = np.where(obs["range_mask"].astype(bool), obs["range"], np.inf)
        n = len(seen)
        heading = np.zeros(n)
        v = np.zeros(n)
        for i in range(n):
            if not seen[i].any():
                v[i], heading[i] = 0.0, 1.0  # turn on the spot to look around
                continue
            unit = np.exp(1j * az[i, seen[i]])
            near = rng[i] < self.too_close
            if near.any():
                # Away from the nearest robot (its bearing if seen, else keep going).
                j = int(np.argmin(rng[i]))
                away = -np.exp(1j * az[i, j]) if seen[i, j] else 1.0
                heading[i], v[i] = np.angle(away), self.speed
            elif seen[i].sum() < self.enough:
                heading[i], v[i] = np.angle(unit.mean()), self.speed
        # Forward only when roughly facing the wanted heading; turn proportionally.
        v = v * np.clip(np.cos(heading), 0.0, 1.0)
        wheels = unicycle_to_wheels(v, 2.0 * heading)
        return {"wheels": (wheels / EPUCK_MAX_WHEEL_SPEED).astype(np.float32)}
