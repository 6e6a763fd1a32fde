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
from numba import njit

from teamloc.models.scene import ArenaLayout
from teamloc.sim.scenario import RobotConfig

ARRIVE_GROUND = 0.03  # m
ARRIVE_AIR = 0.05  # m
STUCK_WINDOW = 5.0  # s without 2 cm of progress → a new random waypoint
CLIMB_RATE = 0.5  # m/s


def free_points(
    rng: np.random.Generator, layout: ArenaLayout, n: int, clearance: float
) -> np.ndarray:
    """Points drawn uniformly in the arena's free space.

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator (the motion stream).
    layout : ArenaLayout
        The arena.
    n : int
        Number of points.
    clearance : float
        Minimum distance [m] from the arena's edge, every pillar and every wall.

    Returns
    -------
    numpy.ndarray
        (n, 2) points x, y [m].
    """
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
        self.mode_code = np.array([_MODE_CODE[m] for m in self.mode], dtype=np.int8)
        self.offsets = np.array([r.offset for r in self.robots]).reshape(n, 2)
        self.goal[self.random_mode] = free_points(rng, layout, int(self.random_mode.sum()), 0.12)
        self.progress_xy = self.start[:, :2].copy()
        self.progress_t = np.zeros(n)
        self.final = np.full(n, np.nan)
        # What the compiled update flags per robot (arrived, stuck); filled in place.
        self.flags = np.zeros(n, dtype=np.int8)

    def goals(
        self, t: float, xy: np.ndarray, yaw: np.ndarray, leader_pose: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance the planners to time ``t``: the goal of each robot now.

        Waypoint robots move on to their next waypoint on arrival (or stop after the last
        without ``loop``); random-waypoint robots draw a new goal on arrival or after
        ``STUCK_WINDOW`` s without progress; formation robots aim at their offset point in the
        leader's body frame and at its heading.

        Parameters
        ----------
        t : float
            Simulated time [s].
        xy : numpy.ndarray
            (n, 2) these robots' true positions [m].
        yaw : numpy.ndarray
            (n,) their true headings [rad].
        leader_pose : numpy.ndarray
            (n, 3) true planar pose of each robot's formation leader (ignored for other
            modes).

        Returns
        -------
        goal : numpy.ndarray
            (n, 2) goal points [m].
        final : numpy.ndarray
            (n,) heading to turn to on arrival [rad] (NaN: any).
        """
        if ground_update(t, xy, leader_pose, self.state()):
            self.renew_goals(t)
        return self.goal, self.final

    def state(self) -> tuple[np.ndarray, ...]:
        """The arrays :func:`ground_update` and go-to-goal work on: modes, offsets, goals,
        final headings, progress points and times, flags, speeds (updated in place, never
        rebound, so the tuple stays valid for the planner's life)."""
        return (
            self.mode_code,
            self.offsets,
            self.goal,
            self.final,
            self.progress_xy,
            self.progress_t,
            self.flags,
            self.speed,
        )

    def renew_goals(self, t: float) -> None:
        """Act on the flags of the last update: next waypoints, new random goals.

        The random goals come from the motion generator, all renewed robots in one draw.

        Parameters
        ----------
        t : float
            Simulated time [s] of the update (a stuck robot's progress clock restarts).
        """
        flags = self.flags
        for k in np.flatnonzero((flags == _ARRIVED) & self.waypoint_mode & ~self.done):
            wps = self.robots[k].waypoints
            nxt = self.index[k] + 1
            if nxt >= len(wps) and not self.robots[k].loop:
                self.done[k] = True
                continue
            self.index[k] = nxt % len(wps)
            self.goal[k] = wps[self.index[k], :2]
        renew = (flags > 0) & self.random_mode
        if renew.any():
            self.goal[renew] = free_points(self.rng, self.layout, int(renew.sum()), 0.12)
            self.progress_t[renew & (flags == _STUCK)] = t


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
        # What the compiled checks flag per quadrotor (climbed, arrived); filled in place.
        self.flags = np.zeros(n, dtype=np.int8)

    def _waypoint(self, k: int) -> np.ndarray:
        w = self.robots[k].waypoints[self.index[k]]
        z = self.altitude[k] if len(w) < 3 or np.isnan(w[2]) else w[2]
        return np.array([w[0], w[1], z])

    def setpoints(self, dt: float, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance the carrots by one control period.

        Quadrotors climb straight up at ``CLIMB_RATE`` until within ``ARRIVE_AIR`` of their
        altitude, then the set-point travels to the current waypoint at the cruise speed;
        on arrival the next waypoint (or a random one) becomes the target.

        Parameters
        ----------
        dt : float
            Control period [s].
        pos : numpy.ndarray
            (n, 3) the quadrotors' true positions [m].

        Returns
        -------
        pos_ref : numpy.ndarray
            (n, 3) position set-points [m].
        vel_ref : numpy.ndarray
            (n, 3) velocity feed-forward [m/s] (zero once a carrot reached its target).
        yaw_ref : numpy.ndarray
            (n,) heading set-points [rad] (the start headings).
        """
        state = self.state()
        if air_events(pos, state):
            self.renew_targets()
        vel = np.empty_like(self.ref)
        advance_carrots(dt, state, vel)
        return self.ref.copy(), vel, self.yaw_ref.copy()

    def state(self) -> tuple[np.ndarray, ...]:
        """The arrays :func:`air_events` and :func:`advance_carrots` work on: targets,
        altitudes, airborne and armed flags, set-points, speeds, headings, flags (updated in
        place, never rebound, so the tuple stays valid for the planner's life)."""
        return (
            self.target,
            self.altitude,
            self.airborne,
            self.armed,
            self.ref,
            self.speed,
            self.yaw_ref,
            self.flags,
        )

    def renew_targets(self) -> None:
        """Act on the flags of the last check: take-offs done, next or new random targets.

        Random targets come from the motion generator: one draw per quadrotor that finished
        its climb (in index order), then one draw for all that reached a random target.
        """
        flags = self.flags
        for k in np.flatnonzero(flags == _CLIMBED):
            self.airborne[k] = True
            if self.mode[k] == "waypoints":
                self.target[k] = self._waypoint(k)
            elif self.mode[k] == "random_waypoints":
                self.target[k, :2] = free_points(self.rng, self.layout, 1, 0.15)[0]
        at_target = flags == _ARRIVED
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


# Per-robot arithmetic of the planners, compiled (see teamloc.sim.control on why).
_MODE_CODE = {"static": 0, "waypoints": 1, "random_waypoints": 2, "formation": 3, "hover": 4}
_ARRIVED, _STUCK, _CLIMBED = 1, 2, 3


@njit(cache=True)
def ground_update(t, xy, leader_pose, state):
    """One control period of the ground planners' arithmetic, in place on ``state``.

    Parameters
    ----------
    t : float
        Simulated time [s].
    xy, leader_pose : numpy.ndarray
        (n, 2) true positions [m], (n, 3) true planar poses of the formation leaders.
    state : tuple
        :meth:`GroundMotion.state`.

    Returns
    -------
    bool
        Whether a robot arrived or got stuck: then :meth:`GroundMotion.renew_goals` must run
        before the goals are used.
    """
    mode, offsets, goal, final, progress_xy, progress_t, flags, _ = state
    flags[:] = 0
    _ground_update(t, xy, leader_pose, mode, offsets, goal, final, progress_xy, progress_t, flags)
    return flags.any()


@njit(cache=True)
def air_events(pos, state):
    """The air planners' checks of one control period (``state``: :meth:`AirMotion.state`).

    Parameters
    ----------
    pos : numpy.ndarray
        (n, 3) true positions [m].
    state : tuple
        :meth:`AirMotion.state`; its flags are filled.

    Returns
    -------
    bool
        Whether a quadrotor finished its climb or reached its target: then
        :meth:`AirMotion.renew_targets` must run before the carrots advance.
    """
    target, altitude, airborne, armed, _, _, _, flags = state
    flags[:] = 0
    _air_events(pos, target, altitude, airborne, armed, flags)
    return flags.any()


@njit(cache=True)
def advance_carrots(dt, state, vel):
    """Move the set-points (``state``: :meth:`AirMotion.state`) by one period ``dt`` [s];
    ``vel`` (n, 3) gets their feed-forward velocities."""
    target, altitude, airborne, _, ref, speed, _, _ = state
    _advance_carrots(ref, target, altitude, airborne, speed, dt, vel)


@njit(cache=True)
def _ground_update(t, xy, leader_pose, mode, offsets, goal, final, progress_xy, progress_t, flags):
    """Formation and static goals in place; flags robots that arrived or got stuck."""
    for k in range(xy.shape[0]):
        if mode[k] == 3:  # formation: the offset point in the leader's body frame
            c, s = np.cos(leader_pose[k, 2]), np.sin(leader_pose[k, 2])
            goal[k, 0] = leader_pose[k, 0] + c * offsets[k, 0] - s * offsets[k, 1]
            goal[k, 1] = leader_pose[k, 1] + s * offsets[k, 0] + c * offsets[k, 1]
            final[k] = leader_pose[k, 2]
            continue
        if mode[k] == 0:
            goal[k, 0], goal[k, 1] = xy[k, 0], xy[k, 1]
            continue
        dx, dy = goal[k, 0] - xy[k, 0], goal[k, 1] - xy[k, 1]
        if dx * dx + dy * dy < ARRIVE_GROUND * ARRIVE_GROUND:
            flags[k] = _ARRIVED
        if mode[k] == 2:
            mx, my = xy[k, 0] - progress_xy[k, 0], xy[k, 1] - progress_xy[k, 1]
            if mx * mx + my * my > 0.02 * 0.02:
                progress_xy[k, 0], progress_xy[k, 1] = xy[k, 0], xy[k, 1]
                progress_t[k] = t
            elif flags[k] == 0 and t - progress_t[k] > STUCK_WINDOW:
                flags[k] = _STUCK


@njit(cache=True)
def _air_events(pos, target, altitude, airborne, armed, flags):
    """Flags quadrotors that reached their altitude (take-off done) or their target."""
    for q in range(pos.shape[0]):
        if not armed[q]:
            continue
        if not airborne[q]:
            if abs(pos[q, 2] - altitude[q]) < ARRIVE_AIR:
                flags[q] = _CLIMBED
            continue
        d = 0.0
        for a in range(3):
            d += (pos[q, a] - target[q, a]) ** 2
        if d < ARRIVE_AIR * ARRIVE_AIR:
            flags[q] = _ARRIVED


@njit(cache=True)
def _advance_carrots(ref, target, altitude, airborne, speed, dt, vel):
    """Move each set-point towards its target (straight up until airborne) by at most one
    period's travel; ``vel`` gets the feed-forward velocity (zero on arrival)."""
    for q in range(ref.shape[0]):
        v = speed[q] if airborne[q] else CLIMB_RATE
        if airborne[q]:
            gx, gy, gz = target[q, 0], target[q, 1], target[q, 2]
        else:
            gx, gy, gz = ref[q, 0], ref[q, 1], altitude[q]
        dx, dy, dz = gx - ref[q, 0], gy - ref[q, 1], gz - ref[q, 2]
        dist = np.sqrt(dx**2 + dy**2 + dz**2)
        step = min(dist, v * dt)
        scale = max(dist, 1e-12)
        ux, uy, uz = dx / scale, dy / scale, dz / scale
        ref[q, 0] += ux * step
        ref[q, 1] += uy * step
        ref[q, 2] += uz * step
        moving = dist > v * dt
        vel[q, 0] = ux * v if moving else 0.0
        vel[q, 1] = uy * v if moving else 0.0
        vel[q, 2] = uz * v if moving else 0.0
