"""Quadrotor odometry: ``[sensors.quad_odometry]`` -> the ``quad_odometry`` stream.

The horizontal body velocity (in the yawed, level frame), the vertical velocity and the yaw rate
are measured with white noise, the velocities also with a random-walk bias, and integrated in
the quadrotor's start frame (x, y, z, yaw) at every sensing tick after the first. Shares the
``odometry`` generator with the wheel odometry (drawn after it within a tick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from teamloc.sim.config import boolean, nonnegative, setting
from teamloc.sim.sensors.base import RowObservation, SenseFrame, Sensor
from teamloc.sim.sensors.odometry import odometry_high
from teamloc.sim.streams import Stream

QUAD_ODOMETRY = Stream(
    name="quad_odometry",
    fields=(
        ("tick", np.int32),
        ("robot", np.int16),
        ("x", np.float64),
        ("y", np.float64),
        ("z", np.float64),
        ("yaw", np.float64),
    ),
    index={"tick": "tick", "robot": "robot"},
    meaning="quadrotors: integrated noisy velocity, start frame",
)


@dataclass(frozen=True)
class QuadOdometrySettings:
    """``[sensors.quad_odometry]``: white noise on the velocity [m/s] and yaw rate [rad/s], and
    the random-walk bias of the velocity (std of its increment per sqrt(second))."""

    enabled: bool = setting(True, boolean)
    velocity_noise_std: float = setting(0.02, nonnegative)
    yaw_rate_noise_std: float = setting(0.01, nonnegative)
    velocity_bias_walk: float = setting(0.005, nonnegative)


class QuadOdometry(Sensor):
    """Integrated noisy body velocity of the team's quadrotors (see the module docstring).

    ``pose`` (N_a, 4) is x, y, z, yaw in each quadrotor's start frame; ``bias`` (N_a, 3) the
    current velocity bias.
    """

    section = "quad_odometry"
    settings = QuadOdometrySettings
    stream = QUAD_ODOMETRY
    seed_stream = "odometry"
    frame_angles = False  # the MjData state only

    def __init__(self, settings: QuadOdometrySettings, team: Any, rng: np.random.Generator) -> None:
        super().__init__(settings, team, rng)
        n = len(team.air)
        self.sv, self.sw = settings.velocity_noise_std, settings.yaw_rate_noise_std
        self.walk = settings.velocity_bias_walk
        self.bias = np.zeros((n, 3))
        self.pose = np.zeros((n, 4))
        self._qvel_adr = np.asarray(team.qvel[team.air], dtype=np.int64)

    def update(self, data: Any, dt: float) -> None:
        """Integrate ``dt`` seconds of the measured velocities (no-op for ``dt <= 0``).

        Parameters
        ----------
        data : mujoco.MjData
            The state (velocities and orientations of the quadrotors).
        dt : float
            Time since the last update [s].
        """
        self._advance(data, dt, self.empty(), 0)

    def rows(self, tick: int) -> np.ndarray:
        """One row per quadrotor: the current pose."""
        out = np.empty(len(self.team.air), dtype=QUAD_ODOMETRY.dtype())
        _fill_rows(out, tick, self.team.air, self.pose)
        return out

    def idle(self) -> bool:
        """Without robots of its kind: no rows, no state (see :meth:`measure`)."""
        return len(self.team.air) == 0

    def measure(self, frame: SenseFrame) -> np.ndarray:
        """Advance the state to this tick; its rows when enabled."""
        if len(self.team.air) == 0:
            return self.empty()
        out = np.empty(len(self.team.air) if self.enabled else 0, dtype=QUAD_ODOMETRY.dtype())
        return self._advance(frame.data, frame.period if frame.tick > 0 else 0.0, out, frame.tick)

    def _advance(self, data: Any, dt: float, out: np.ndarray, tick: int) -> np.ndarray:
        """:meth:`update`, then the rows of ``tick`` into ``out`` (none where it is empty):
        one compiled call. Returns ``out``."""
        if dt <= 0:
            _fill_rows(out, tick, self.team.air, self.pose)
            return out
        # One draw for the tick, the same numbers in the same order as three: the bias walk
        # (N_a, 3), the velocity noise (N_a, 3), the yaw-rate noise (N_a,).
        z = self.rng.standard_normal(7 * len(self.team.air))
        _odometry_tick(
            data.qvel,
            data.xmat,
            self._qvel_adr,
            self.team.air_body,
            z,
            self.walk * math.sqrt(dt),
            self.sv,
            self.sw,
            dt,
            self.bias,
            self.pose,
            tick,
            self.team.air,
            out,
        )
        return out

    @classmethod
    def observation(cls, settings: QuadOdometrySettings, layout: Any) -> RowObservation:
        """The robots\' rows of the ``"odometry"`` array (x, y, z, yaw columns)."""
        b = odometry_high(layout)
        return RowObservation(
            "odometry", (("x", 0), ("y", 1), ("z", 2), ("yaw", 3)), (b, b, b, np.pi)
        )


@njit(cache=True)
def _fill_rows(out, tick, robots, pose):
    """Every field of the quadrotor odometry rows ``out``: tick, robot, pose."""
    for k in range(out.shape[0]):
        row = out[k]
        row.tick, row.robot = tick, robots[k]
        row.x, row.y, row.z, row.yaw = pose[k, 0], pose[k, 1], pose[k, 2], pose[k, 3]


@njit(cache=True)
def _odometry_tick(
    qvel, xmat, qvel_adr, body, z, walk_step, sv, sw, dt, bias, pose, tick, robots, out
):
    """One update from the MjData arrays: the bias walks by ``walk_step`` times the first
    3 N_a normals ``z``, the velocity error is the bias plus ``sv`` times the next 3 N_a, the
    yaw-rate error ``sw`` times the last N_a; then :func:`_integrate_body_velocity`, and the
    rows of ``tick`` into ``out`` (if not empty)."""
    n = pose.shape[0]
    v_world, w_body = np.empty((n, 3)), np.empty((n, 3))
    rot, v_error, rate_error = np.empty((n, 9)), np.empty((n, 3)), np.empty(n)
    for q in range(n):
        rot[q] = xmat[body[q]]
        for a in range(3):
            v_world[q, a] = qvel[qvel_adr[q] + a]  # world frame
            w_body[q, a] = qvel[qvel_adr[q] + 3 + a]  # body frame
            bias[q, a] += walk_step * z[3 * q + a]
            v_error[q, a] = bias[q, a] + sv * z[3 * n + 3 * q + a]
        rate_error[q] = sw * z[6 * n + q]
    _integrate_body_velocity(v_world, w_body, rot, v_error, rate_error, dt, pose)
    _fill_rows(out, tick, robots, pose)


@njit(cache=True)
def _integrate_body_velocity(v_world, w_body, xmat, v_error, rate_error, dt, pose):
    """Quadrotor odometry step: the velocity in the yawed level frame plus its error, and the
    yaw rate about world z (z row of R times the body rate) plus its error, integrated in the
    start frame (x y z yaw) in place."""
    for q in range(pose.shape[0]):
        r = xmat[q]
        yaw = np.arctan2(r[3], r[0])  # heading of the body x axis
        c, s = np.cos(yaw), np.sin(yaw)
        vx = c * v_world[q, 0] + s * v_world[q, 1] + v_error[q, 0]
        vy = -s * v_world[q, 0] + c * v_world[q, 1] + v_error[q, 1]
        vz = v_world[q, 2] + v_error[q, 2]
        rate = r[6] * w_body[q, 0] + r[7] * w_body[q, 1] + r[8] * w_body[q, 2] + rate_error[q]
        mid = pose[q, 3] + 0.5 * rate * dt
        cm, sm = np.cos(mid), np.sin(mid)
        pose[q, 0] += (cm * vx - sm * vy) * dt
        pose[q, 1] += (sm * vx + cm * vy) * dt
        pose[q, 2] += vz * dt
        pose[q, 3] = (pose[q, 3] + rate * dt + np.pi) % (2.0 * np.pi) - np.pi
