"""Motion modes: where each robot wants to go, at the control rate.

The planners see the true state (like a motion-capture-driven testbed: the robots must move
through the scenario regardless of what the estimators make of their sensors).

Ground robots (``static``, ``waypoints``, ``random_waypoints``, ``formation``) produce a goal
point per robot for :func:`teamloc.sim.control.go_to_goal`. Quadrotors (``static``,
``hover``, ``waypoints``, ``random_waypoints``) take off vertically to their altitude, then
produce a moving position set-point ("carrot") that travels to the current waypoint at the
configured speed, with a velocity feed-forward.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from teamloc.models.scene import ArenaLayout
from teamloc.sim.scenario import RobotConfig

ARRIVE_GROUND = 0.03  # m
ARRIVE_AIR = 0.05  # m
STUCK_WINDOW = 5.0  # s without 2 cm of progress → a new random waypoint
CLIMB_RATE = 0.5  # m/s


def free_points(
    rng: np.random.Generator, layout: ArenaLayout, n: int, clearance: float
) -> np.ndarray:
    """n points (x, y) uniformly in the arena's free space, ``clearance`` from every obstacle."""
    half = np.asarray(layout.size) / 2 - clearance
    out = np.zeros((0, 2))
    walls = np.asarray(layout.walls, dtype=float).reshape(-1, 4)
    while len(out) < n:
        p = rng.uniform(-half, half, size=(4 * n, 2))
        ok = np.ones(len(p), dtype=bool)
        for x, y, r in np.asarray(layout.pillars).reshape(-1, 3):
            ok &= np.hypot(p[:, 0] - x, p[:, 1] - y) > r + clearance
        for w in walls:
            a, ab = w[:2], w[2:] - w[:2]
            s = np.clip((p - a) @ ab / (ab @ ab), 0, 1)
            ok &= np.linalg.norm(p - (a + s[:, None] * ab), axis=1) > clearance
        out = np.vstack([out, p[ok]])
    return out[:n]


class _Motion:
    """What both planners keep: their robots, the arena, the motion generator, the modes."""

    def __init__(
        self,
        robots: Sequence[RobotConfig],
        layout: ArenaLayout,
        rng: np.random.Generator,
    ) -> None:
        self.robots = list(robots)
        self.layout = layout
        self.rng = rng
        self.mode = np.array([r.motion for r in self.robots], dtype="<U20")
        self.speed = np.array([r.speed for r in self.robots])
        self.index = np.zeros(len(self.robots), dtype=int)
        self.done = np.zeros(len(self.robots), dtype=bool)


class GroundMotion(_Motion):
    """Goals for the e-pucks of the team (indices into the whole team in ``robots``)."""

    def __init__(
        self,
        robots: Sequence[RobotConfig],
        layout: ArenaLayout,
        rng: np.random.Generator,
    ) -> None:
        super().__init__(robots, layout, rng)
        n = len(self.robots)
        self.start = np.array([r.pose for r in self.robots]).reshape(n, 3)
        self.goal = self.start[:, :2].copy()
        for k, r in enumerate(self.robots):
            if r.motion == "waypoints":
                self.goal[k] = r.waypoints[0, :2]
        self.waypoint_mode = self.mode == "waypoints"
        self.random_mode = self.mode == "random_waypoints"
        self.formation_mode = self.mode == "formation"
        self.static_mode = self.mode == "static"
        self.offsets = np.array([r.offset for r in self.robots]).reshape(n, 2)
        self.goal[self.random_mode] = free_points(rng, layout, int(self.random_mode.sum()), 0.12)
        self.progress_xy = self.start[:, :2].copy()
        self.progress_t = np.zeros(n)
        self.final = np.full(n, np.nan)

    def goals(
        self, t: float, xy: np.ndarray, yaw: np.ndarray, leader_pose: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Goal points (n, 2) and final headings (n,) (NaN: any).

        ``xy``/``yaw``: these robots' true planar state; ``leader_pose`` (n, 3): the true
        planar pose of each robot's formation leader (ignored for other modes).
        """
        d = self.goal - xy
        arrived = np.einsum("ij,ij->i", d, d) < ARRIVE_GROUND**2
        if self.waypoint_mode.any():
            for k in np.flatnonzero(arrived & self.waypoint_mode & ~self.done):
                wps = self.robots[k].waypoints
                nxt = self.index[k] + 1
                if nxt >= len(wps) and not self.robots[k].loop:
                    self.done[k] = True
                    continue
                self.index[k] = nxt % len(wps)
                self.goal[k] = wps[self.index[k], :2]
        rnd = self.random_mode
        if rnd.any():
            m = xy - self.progress_xy
            moved = np.einsum("ij,ij->i", m, m) > 0.02**2
            self.progress_xy[moved] = xy[moved]
            self.progress_t[moved] = t
            stuck = rnd & (t - self.progress_t > STUCK_WINDOW)
            renew = (rnd & arrived) | stuck
            if renew.any():
                self.goal[renew] = free_points(self.rng, self.layout, int(renew.sum()), 0.12)
                self.progress_t[stuck] = t
        form = self.formation_mode
        if form.any():
            off = self.offsets[form]
            lx, ly, lyaw = leader_pose[form].T
            c, s = np.cos(lyaw), np.sin(lyaw)
            self.goal[form, 0] = lx + c * off[:, 0] - s * off[:, 1]
            self.goal[form, 1] = ly + s * off[:, 0] + c * off[:, 1]
            self.final[form] = lyaw
        if self.static_mode.any():
            self.goal[self.static_mode] = xy[self.static_mode]
        return self.goal, self.final


class AirMotion(_Motion):
    """Position/velocity/yaw set-points for the quadrotors of the team."""

    def __init__(
        self,
        robots: Sequence[RobotConfig],
        layout: ArenaLayout,
        rng: np.random.Generator,
    ) -> None:
        super().__init__(robots, layout, rng)
        n = len(self.robots)
        self.altitude = np.array([r.altitude for r in self.robots])
        start = np.array([r.pose for r in self.robots]).reshape(n, 3)
        self.yaw_ref = start[:, 2].copy()
        self.ref = np.column_stack([start[:, :2], np.zeros(n)])
        self.target = np.column_stack([start[:, :2], self.altitude])
        self.airborne = np.zeros(n, dtype=bool)
        self.armed = self.mode != "static"

    def _waypoint(self, k: int) -> np.ndarray:
        w = self.robots[k].waypoints[self.index[k]]
        z = self.altitude[k] if len(w) < 3 or np.isnan(w[2]) else w[2]
        return np.array([w[0], w[1], z])

    def setpoints(self, dt: float, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance the carrots by one control period; returns (pos_ref, vel_ref, yaw_ref)."""
        climbing = self.armed & ~self.airborne
        reached = climbing & (np.abs(pos[:, 2] - self.altitude) < ARRIVE_AIR)
        for k in np.flatnonzero(reached) if climbing.any() else ():
            self.airborne[k] = True
            if self.mode[k] == "waypoints":
                self.target[k] = self._waypoint(k)
            elif self.mode[k] == "random_waypoints":
                self.target[k, :2] = free_points(self.rng, self.layout, 1, 0.15)[0]
        at_target = self.airborne & (np.linalg.norm(pos - self.target, axis=1) < ARRIVE_AIR)
        for k in np.flatnonzero(at_target & (self.mode == "waypoints") & ~self.done):
            nxt = self.index[k] + 1
            if nxt >= len(self.robots[k].waypoints) and not self.robots[k].loop:
                self.done[k] = True
                continue
            self.index[k] = nxt % len(self.robots[k].waypoints)
            self.target[k] = self._waypoint(k)
        rnd = at_target & (self.mode == "random_waypoints")
        if rnd.any():
            self.target[rnd, :2] = free_points(self.rng, self.layout, int(rnd.sum()), 0.15)
        # Climb vertically first; then let the carrot travel towards the target.
        speed = np.where(self.airborne, self.speed, CLIMB_RATE)
        goal = np.where(self.airborne[:, None], self.target, self.ref)
        goal[~self.airborne, 2] = self.altitude[~self.airborne]
        delta = goal - self.ref
        dist = np.linalg.norm(delta, axis=1)
        step = np.minimum(dist, speed * dt)
        direction = delta / np.maximum(dist, 1e-12)[:, None]
        self.ref = self.ref + direction * step[:, None]
        vel = direction * np.where(dist > speed * dt, speed, 0.0)[:, None]
        return self.ref.copy(), vel, self.yaw_ref.copy()
