"""Wheel odometry of the e-pucks: ``[sensors.odometry]`` -> the ``odometry`` stream.

Encoders count cumulative ticks from the wheel joint angles (``ticks_per_rev``), optionally with
a random walk on the readings (``tick_noise_std``, one step per sensing tick) and a per-wheel
calibration error (``radius_error_std``: dead reckoning believes in the nominal radius while the
wheels differ). Dead reckoning follows the differential-drive model of Shames et al. (2011)
Sec. IX in the counter-clockwise convention: Δs = (Δs_r + Δs_l)/2, Δθ = (Δs_r − Δs_l)/b (right
wheel on the robot's −y side), x += Δs cos(θ + Δθ/2), y += Δs sin(θ + Δθ/2), in each robot's
start frame. (The paper writes Δθ with the opposite sign because its angles are clockwise.)

The encoders are read and dead reckoning advances at every sensing tick, recorded or not
(``enabled`` only decides whether rows are written); the generator is shared with the
quadrotor odometry (seed stream ``odometry``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from teamloc.geometry import wrap_angle
from teamloc.models.scene import EPUCK_WHEEL_RADIUS, EPUCK_WHEEL_SEPARATION
from teamloc.sim.config import boolean, nonnegative, positive_int, setting
from teamloc.sim.sensors.base import RowObservation, SenseFrame, Sensor
from teamloc.sim.streams import DeadReckoning, Metric, Stream


def odometry_in_world(rec: Any) -> np.ndarray:
    """Dead-reckoned ground-robot poses mapped into the world through each robot's true start
    pose.

    Parameters
    ----------
    rec : Recording
        The recording.

    Returns
    -------
    numpy.ndarray
        A copy of ``rec.odometry`` whose x, y, theta are world-frame.
    """
    odo = rec.odometry.copy()
    if len(odo) == 0:
        return odo
    r = odo["robot"]
    yaw0 = rec.yaw()[0, r]
    x0, y0 = rec.truth[0, r, 0], rec.truth[0, r, 1]
    c, s = np.cos(yaw0), np.sin(yaw0)
    odo["x"] = x0 + c * rec.odometry["x"] - s * rec.odometry["y"]
    odo["y"] = y0 + s * rec.odometry["x"] + c * rec.odometry["y"]
    odo["theta"] = wrap_angle(yaw0 + rec.odometry["theta"])
    return odo


def odometry_errors(rec: Any) -> tuple[np.ndarray, np.ndarray]:
    """Per odometry row: position error [m] and heading error [rad] against truth."""
    odo = odometry_in_world(rec)
    t, r = odo["tick"], odo["robot"]
    pos = np.hypot(odo["x"] - rec.truth[t, r, 0], odo["y"] - rec.truth[t, r, 1])
    head = wrap_angle(odo["theta"] - rec.yaw()[t, r])
    return pos, head


def final_drift(rec: Any) -> np.ndarray:
    """Position error [m] of each robot's dead reckoning at the last odometry tick."""
    pos, _ = odometry_errors(rec)
    return pos[rec.odometry["tick"] == rec.odometry["tick"].max()]


def final_heading_error(rec: Any) -> np.ndarray:
    """Absolute heading error [deg] of each robot's dead reckoning at the last odometry tick."""
    _, head = odometry_errors(rec)
    return np.rad2deg(np.abs(head[rec.odometry["tick"] == rec.odometry["tick"].max()]))


ODOMETRY = Stream(
    name="odometry",
    fields=(
        ("tick", np.int32),
        ("robot", np.int16),
        ("left_ticks", np.int32),
        ("right_ticks", np.int32),
        ("x", np.float64),
        ("y", np.float64),
        ("theta", np.float64),
    ),
    index={"tick": "tick", "robot": "robot"},
    meaning="ground robots: cumulative encoder ticks and the dead-reckoned pose in the "
    "robot's start frame",
    views=(DeadReckoning("world/paths/odometry", "world/odometry", "errors/odometry_drift_m"),),
    metrics=(
        Metric("odometry_final_drift_m", "odometry drift at the end", "m", final_drift),
        Metric(
            "odometry_final_heading_error_deg",
            "odometry heading error at the end",
            "deg",
            final_heading_error,
        ),
    ),
)


@dataclass(frozen=True)
class OdometrySettings:
    """``[sensors.odometry]``: encoder resolution, calibration error (relative, per wheel,
    drawn once per robot) and tick-reading random walk [ticks per sensing tick]."""

    enabled: bool = setting(True, boolean)
    ticks_per_rev: int = setting(1000, positive_int)
    radius_error_std: float = setting(0.0, nonnegative)
    tick_noise_std: float = setting(0.0, nonnegative)


def odometry_high(layout: Any) -> float:
    """Half-width [m] of the odometry position bounds: twice the arena's largest extent (dead
    reckoning stays within the arena plus its drift)."""
    return 2.0 * float(max(np.hypot(*layout.size), layout.height))


class WheelOdometry(Sensor):
    """Encoders and dead reckoning of the team's e-pucks (see the module docstring).

    ``ticks`` (N_g, 2) are the last encoder readings, ``pose`` (N_g, 3) the dead-reckoned
    x, y, theta in each robot's start frame.
    """

    section = "odometry"
    settings = OdometrySettings
    stream = ODOMETRY
    seed_stream = "odometry"
    frame_angles = False  # the encoders and the MjData state only

    def __init__(self, settings: OdometrySettings, team: Any, rng: np.random.Generator) -> None:
        super().__init__(settings, team, rng)
        self.tpr = settings.ticks_per_rev
        n = len(team.ground)
        # Calibration error: the dead reckoning believes in the nominal radius while the
        # actual wheels differ by this factor; equivalently, the believed radius is scaled.
        self.radius = EPUCK_WHEEL_RADIUS * (
            1.0 + settings.radius_error_std * rng.standard_normal((n, 2))
        )
        self.tick_noise_std = settings.tick_noise_std
        self.noise = np.zeros((n, 2))
        self.ticks = np.zeros((n, 2), dtype=np.int64)
        self.pose = np.zeros((n, 3))
        self._started = False
        self._rad_per_tick = 2.0 * np.pi / self.tpr

    def _walk_noise(self) -> None:
        """One step of the tick-noise random walk (one draw per wheel)."""
        if self.tick_noise_std > 0:
            self.noise += self.tick_noise_std * self.rng.standard_normal(self.noise.shape)

    def read_ticks(self, data: Any) -> np.ndarray:
        """(N_g, 2) left/right encoder readings now (advances the tick-noise walk)."""
        self._walk_noise()
        ticks = np.empty_like(self.ticks)
        _encoder_ticks(data.qpos, self.team.wheel_qpos, self.tpr, self.noise, ticks)
        return ticks

    def update(self, data: Any) -> None:
        """Read the encoders and dead-reckon the motion since the last reading (``ticks`` and
        ``pose`` change in place)."""
        self._advance(data, self.empty(), 0)

    def rows(self, tick: int) -> np.ndarray:
        """One row per e-puck: the current readings and pose."""
        out = np.empty(len(self.team.ground), dtype=ODOMETRY.dtype())
        _fill_rows(out, tick, self.team.ground, self.ticks, self.pose)
        return out

    def idle(self) -> bool:
        """Without robots of its kind: no rows, no state (see :meth:`measure`)."""
        return len(self.team.ground) == 0

    def measure(self, frame: SenseFrame) -> np.ndarray:
        """Advance the state to this tick; its rows when enabled."""
        if len(self.team.ground) == 0:
            return self.empty()
        n = len(self.team.ground) if self.enabled else 0
        return self._advance(frame.data, np.empty(n, dtype=ODOMETRY.dtype()), frame.tick)

    def _advance(self, data: Any, out: np.ndarray, tick: int) -> np.ndarray:
        """:meth:`update`, then the rows of ``tick`` into ``out`` (none where it is empty):
        one compiled call. Returns ``out``."""
        self._walk_noise()
        _odometry_tick(
            data.qpos,
            self.team.wheel_qpos,
            self.tpr,
            self.noise,
            self._started,
            self._rad_per_tick,
            self.radius,
            self.ticks,
            self.pose,
            tick,
            self.team.ground,
            out,
        )
        self._started = True
        return out

    @classmethod
    def observation(cls, settings: OdometrySettings, layout: Any) -> RowObservation:
        """The robots\' rows of the ``"odometry"`` array (x, y, z, yaw columns)."""
        b = odometry_high(layout)
        return RowObservation("odometry", (("x", 0), ("y", 1), ("theta", 3)), (b, b, b, np.pi))


@njit(cache=True)
def _encoder_ticks(qpos, wheel_qpos, tpr, noise, out):
    """Cumulative encoder ticks of the wheel joints ``qpos[wheel_qpos]``, noise walk added."""
    for k in range(out.shape[0]):
        for s in range(2):
            angle = qpos[wheel_qpos[k, s]]
            out[k, s] = np.int64(np.floor(angle * tpr / (2.0 * np.pi) + noise[k, s]))


@njit(cache=True)
def _odometry_tick(
    qpos, wheel_qpos, tpr, noise, started, rad_per_tick, radius, ticks, pose, tick, robots, out
):
    """Read the encoders into ``ticks``; after the first reading, dead-reckon ``pose`` by the
    ticks since the last one; then the rows of ``tick`` into ``out`` (if not empty)."""
    now = np.empty_like(ticks)
    _encoder_ticks(qpos, wheel_qpos, tpr, noise, now)
    if started:
        _dead_reckon(now - ticks, rad_per_tick, radius, pose)
    ticks[:] = now
    _fill_rows(out, tick, robots, ticks, pose)


@njit(cache=True)
def _fill_rows(out, tick, robots, ticks, pose):
    """Every field of the odometry rows ``out``: tick, robot, encoder ticks, pose."""
    for k in range(out.shape[0]):
        row = out[k]
        row.tick, row.robot = tick, robots[k]
        row.left_ticks, row.right_ticks = ticks[k, 0], ticks[k, 1]
        row.x, row.y, row.theta = pose[k, 0], pose[k, 1], pose[k, 2]


@njit(cache=True)
def _dead_reckon(dticks, rad_per_tick, radius, pose):
    """Shames et al. Sec. IX, counter-clockwise: midpoint update of (x, y, theta) in place."""
    for k in range(pose.shape[0]):
        ds_l = dticks[k, 0] * rad_per_tick * radius[k, 0]
        ds_r = dticks[k, 1] * rad_per_tick * radius[k, 1]
        s = 0.5 * (ds_l + ds_r)
        dth = (ds_r - ds_l) / EPUCK_WHEEL_SEPARATION
        mid = pose[k, 2] + 0.5 * dth
        pose[k, 0] += s * np.cos(mid)
        pose[k, 1] += s * np.sin(mid)
        pose[k, 2] = (pose[k, 2] + dth + np.pi) % (2.0 * np.pi) - np.pi
