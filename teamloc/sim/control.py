"""Controllers: differential-drive go-to-goal for the e-pucks, a cascaded position/attitude
controller on the four motor thrusts for the quadrotors.

Neither touches MuJoCo: they map state arrays to command arrays, so they are testable alone.
They run at the control and attitude rates between short bursts of physics, where each numpy
call costs several microseconds (cold caches), so the per-robot arithmetic is compiled with
numba (``cache=True``: compiled once per machine) instead of spread over dozens of array ops.
The simulator calls the kernels from its compiled events (:mod:`teamloc.sim.events`) on the
controller's :meth:`QuadController.state`; the methods here are the same arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from teamloc.geometry import wrap_scalar
from teamloc.models.scene import (
    EPUCK_MAX_WHEEL_SPEED,
    EPUCK_WHEEL_RADIUS,
    EPUCK_WHEEL_SEPARATION,
    QUAD_ARM,
    QUAD_INERTIA,
    QUAD_MASS,
    QUAD_MAX_THRUST,
    QUAD_YAW_COEFF,
    QUAD_YAW_SIGNS,
)

GRAVITY = 9.81


def unicycle_to_wheels(v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Left/right wheel speeds of a unicycle command, within the e-puck's wheel limit.

    Both wheels are scaled down together when one would exceed the limit, so the curvature
    (turn rate over speed) is kept.

    Parameters
    ----------
    v : array_like
        (N,) forward speed [m/s].
    omega : array_like
        (N,) turn rate [rad/s], counter-clockwise.

    Returns
    -------
    numpy.ndarray
        (N, 2) left and right wheel speeds [rad/s].

    Examples
    --------
    >>> unicycle_to_wheels([0.041], [0.0]).round(3).tolist()
    [[2.0, 2.0]]
    """
    v, omega = np.broadcast_arrays(np.asarray(v, dtype=float), np.asarray(omega, dtype=float))
    out = np.empty(v.shape + (2,))
    _unicycle_batch(v.ravel(), omega.ravel(), out.reshape(-1, 2))
    return out


@njit(cache=True)
def _unicycle(v: float, omega: float) -> tuple[float, float]:
    half = 0.5 * EPUCK_WHEEL_SEPARATION
    left = (v - omega * half) / EPUCK_WHEEL_RADIUS
    right = (v + omega * half) / EPUCK_WHEEL_RADIUS
    scale = min(1.0, EPUCK_MAX_WHEEL_SPEED / max(abs(left), abs(right), 1e-12))
    return left * scale, right * scale


@njit(cache=True)
def _unicycle_batch(v, omega, out):
    for k in range(v.shape[0]):
        out[k, 0], out[k, 1] = _unicycle(v[k], omega[k])


def go_to_goal(
    xy: np.ndarray,
    yaw: np.ndarray,
    goal: np.ndarray,
    speed: np.ndarray,
    final_yaw: np.ndarray | None = None,
    arrive: float = 0.02,
) -> np.ndarray:
    """Wheel speeds that drive each robot to its goal point.

    Turns on the spot when the goal is behind (|heading error| > 90 deg), slows down over the
    last 10 cm, and — within ``arrive`` of the goal — turns to ``final_yaw`` where given
    (NaN entries: stop). Gains are chosen for the e-puck's 0.129 m/s and 4.9 rad/s limits.

    Parameters
    ----------
    xy : numpy.ndarray
        (N, 2) positions [m].
    yaw : numpy.ndarray
        (N,) headings [rad].
    goal : numpy.ndarray
        (N, 2) goal points [m].
    speed : array_like
        Cruise speed [m/s], (N,) or one for all.
    final_yaw : numpy.ndarray, optional
        (N,) heading to turn to on arrival [rad] (NaN or ``None``: none).
    arrive : float
        Distance [m] within which a robot has arrived.

    Returns
    -------
    numpy.ndarray
        (N, 2) left and right wheel speeds [rad/s].
    """
    n = len(xy)
    final = np.full(n, np.nan) if final_yaw is None else np.asarray(final_yaw, dtype=float)
    out = np.empty((n, 2))
    _go_to_goal(
        np.asarray(xy, dtype=float),
        np.asarray(yaw, dtype=float),
        np.asarray(goal, dtype=float),
        np.broadcast_to(np.asarray(speed, dtype=float), (n,)),
        final,
        arrive,
        out,
    )
    return out


@njit(cache=True)
def _go_to_goal(xy, yaw, goal, speed, final, arrive, out):
    for k in range(xy.shape[0]):
        dx, dy = goal[k, 0] - xy[k, 0], goal[k, 1] - xy[k, 1]
        dist = np.hypot(dx, dy)
        err = wrap_scalar(np.arctan2(dy, dx) - yaw[k])
        c = max(np.cos(err), 0.0)
        v = speed[k] * c * c * min(1.0, dist / 0.1)
        omega = 4.0 * err
        if dist < arrive:
            v = 0.0
            omega = 0.0 if np.isnan(final[k]) else 3.0 * wrap_scalar(final[k] - yaw[k])
        out[k, 0], out[k, 1] = _unicycle(v, omega)


@dataclass(frozen=True)
class QuadGains:
    """Cascade gains. Position loop: natural frequency ``pos_wn`` [rad/s], damping ``pos_zeta``;
    attitude loop (SO(3) geometric PD, Lee et al. 2010): ``att_wn``, ``att_zeta``."""

    pos_wn: float = 2.5
    pos_zeta: float = 1.0
    pos_ki: float = 0.5
    att_wn: float = 25.0
    att_zeta: float = 0.8
    max_tilt: float = np.deg2rad(25.0)


def _mixer() -> np.ndarray:
    """Inverse of the map from the four motor thrusts to (total thrust, body torques): motor
    k at (x_k, y_k) gives roll torque y_k f, pitch torque -x_k f and yaw torque
    ``QUAD_YAW_COEFF * sign_k * f``."""
    x = QUAD_ARM * np.array([1.0, -1.0, -1.0, 1.0])
    y = QUAD_ARM * np.array([-1.0, -1.0, 1.0, 1.0])
    a = np.stack([np.ones(4), y, -x, QUAD_YAW_COEFF * QUAD_YAW_SIGNS])
    return np.linalg.inv(a)


MIXER = _mixer()


class QuadController:
    """Cascaded quadrotor controller, vectorised over Q quadrotors.

    ``position_step`` (at the control rate): PID on position with gravity feed-forward →
    desired force vector (tilt-limited) and desired rotation R_d (body z along the force,
    heading ``yaw_ref``). ``attitude_step`` (at the faster attitude rate): geometric PD on
    SO(3), e_R = vee(R_dᵀR − RᵀR_d)/2, torques τ = J(−k_R e_R − k_ω ω) + ω × Jω, collective
    thrust f·(R e3), then the motor mixer with per-motor limits [0, 0.149 N].
    """

    def __init__(self, n: int, gains: QuadGains | None = None) -> None:
        self.g = gains or QuadGains()
        self.force = np.zeros((n, 3))
        self.force[:, 2] = QUAD_MASS * GRAVITY
        self.r_des = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        self.integral = np.zeros((n, 3))
        self.armed = np.zeros(n, dtype=bool)
        self._kr = QUAD_INERTIA * self.g.att_wn**2
        self._kw = QUAD_INERTIA * 2.0 * self.g.att_zeta * self.g.att_wn
        g = self.g
        # Position-loop gains kp, kd, ki and the tangent of the tilt limit, computed once.
        self._gains = np.array(
            [g.pos_wn**2, 2.0 * g.pos_zeta * g.pos_wn, g.pos_ki, np.tan(g.max_tilt)]
        )

    def state(self) -> tuple[np.ndarray, ...]:
        """The arrays :func:`position_loop` and :func:`attitude_loop` work on (updated in
        place, never rebound, so the tuple stays valid for the controller's life)."""
        return (
            self.armed,
            self.integral,
            self.force,
            self.r_des,
            self._gains,
            self._kr,
            self._kw,
            MIXER,
        )

    def position_step(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        pos_ref: np.ndarray,
        vel_ref: np.ndarray,
        yaw_ref: np.ndarray,
        dt: float,
    ) -> None:
        """One position-loop step: the desired force and attitude for the attitude loop.

        Parameters
        ----------
        pos, vel : numpy.ndarray
            (Q, 3) world positions [m] and velocities [m/s].
        pos_ref, vel_ref : numpy.ndarray
            (Q, 3) set-points [m] and velocity feed-forward [m/s].
        yaw_ref : numpy.ndarray
            (Q,) heading set-points [rad].
        dt : float
            Control period [s] (for the integral, which only runs while armed).
        """
        position_loop(
            np.asarray(pos, dtype=float),
            np.asarray(vel, dtype=float),
            np.asarray(pos_ref, dtype=float),
            np.asarray(vel_ref, dtype=float),
            np.asarray(yaw_ref, dtype=float),
            dt,
            self.state(),
        )

    def attitude_step(self, rot: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """One attitude-loop step: motor thrusts that track the desired attitude and thrust.

        Parameters
        ----------
        rot : numpy.ndarray
            (Q, 3, 3) body-to-world rotations.
        omega : numpy.ndarray
            (Q, 3) body angular velocities [rad/s].

        Returns
        -------
        numpy.ndarray
            (Q, 4) motor thrusts [N], each in [0, 0.149]; zeros for quadrotors not armed.
        """
        motors = np.empty((len(omega), 4))
        attitude_loop(
            np.asarray(rot, dtype=float), np.asarray(omega, dtype=float), self.state(), motors
        )
        return motors


@njit(cache=True)
def position_loop(pos, vel, pos_ref, vel_ref, yaw_ref, dt, state):
    """:meth:`QuadController.position_step` on the controller's ``state`` tuple."""
    armed, integral, force, r_des, gains, _, _, _ = state
    _position_step(
        pos,
        vel,
        pos_ref,
        vel_ref,
        yaw_ref,
        dt,
        armed,
        gains[0],
        gains[1],
        gains[2],
        gains[3],
        integral,
        force,
        r_des,
    )


@njit(cache=True)
def attitude_loop(rot, omega, state, motors):
    """:meth:`QuadController.attitude_step` on the controller's ``state`` tuple; ``motors``
    (Q, 4) gets the thrusts."""
    armed, _, force, r_des, _, kr, kw, mixer = state
    _attitude_step(rot, omega, r_des, force, armed, kr, kw, mixer, motors)


@njit(cache=True)
def _position_step(
    pos, vel, pos_ref, vel_ref, yaw_ref, dt, armed, kp, kd, ki, tan_tilt, integral, force, r_des
):
    # Scalars throughout: no temporary arrays (each is an allocation per quadrotor and step).
    for q in range(pos.shape[0]):
        ax = _pid_axis(q, 0, pos, vel, pos_ref, vel_ref, dt, armed, kp, kd, ki, integral)
        ay = _pid_axis(q, 1, pos, vel, pos_ref, vel_ref, dt, armed, kp, kd, ki, integral)
        az = _pid_axis(q, 2, pos, vel, pos_ref, vel_ref, dt, armed, kp, kd, ki, integral)
        # Limit the tilt: keep the vertical part, shrink the horizontal part.
        az = max(az + GRAVITY, 0.3 * GRAVITY)
        norm = np.hypot(ax, ay)
        shrink = min(1.0, az * tan_tilt / max(norm, 1e-12))
        fx, fy, fz = ax * shrink * QUAD_MASS, ay * shrink * QUAD_MASS, az * QUAD_MASS
        force[q, 0], force[q, 1], force[q, 2] = fx, fy, fz
        f_norm = np.sqrt(fx * fx + fy * fy + fz * fz)
        z0, z1, z2 = fx / f_norm, fy / f_norm, fz / f_norm  # b3
        # b2 = b3 × (cos ψ, sin ψ, 0), normalised; b1 = b2 × b3
        c, s = np.cos(yaw_ref[q]), np.sin(yaw_ref[q])
        y0, y1, y2 = -z2 * s, z2 * c, z0 * s - z1 * c
        y_norm = np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        y0, y1, y2 = y0 / y_norm, y1 / y_norm, y2 / y_norm
        r_des[q, 0, 0], r_des[q, 0, 1], r_des[q, 0, 2] = y1 * z2 - y2 * z1, y0, z0
        r_des[q, 1, 0], r_des[q, 1, 1], r_des[q, 1, 2] = y2 * z0 - y0 * z2, y1, z1
        r_des[q, 2, 0], r_des[q, 2, 1], r_des[q, 2, 2] = y0 * z1 - y1 * z0, y2, z2


@njit(cache=True)
def _pid_axis(q, a, pos, vel, pos_ref, vel_ref, dt, armed, kp, kd, ki, integral):
    """The PID acceleration of quadrotor ``q`` along axis ``a`` (the integral, clamped to
    ±0.2 m s, runs only while armed)."""
    err = pos_ref[q, a] - pos[q, a]
    if armed[q]:
        integral[q, a] = min(0.2, max(-0.2, integral[q, a] + err * dt))
    return kp * err + kd * (vel_ref[q, a] - vel[q, a]) + ki * integral[q, a]


@njit(cache=True)
def _attitude_step(rot, omega, r_des, force, armed, kr, kw, mixer, motors):
    jx, jy, jz = QUAD_INERTIA[0], QUAD_INERTIA[1], QUAD_INERTIA[2]
    for q in range(rot.shape[0]):
        if not armed[q]:
            motors[q] = 0.0
            continue
        m = r_des[q].T @ rot[q]  # R_dᵀ R
        e0 = 0.5 * (m[2, 1] - m[1, 2])  # e_R = vee(R_dᵀR − RᵀR_d) / 2
        e1 = 0.5 * (m[0, 2] - m[2, 0])
        e2 = 0.5 * (m[1, 0] - m[0, 1])
        wx, wy, wz = omega[q, 0], omega[q, 1], omega[q, 2]
        thrust = (
            force[q, 0] * rot[q, 0, 2] + force[q, 1] * rot[q, 1, 2] + force[q, 2] * rot[q, 2, 2]
        )
        thrust = max(thrust, 0.0)
        # torque = J(−k_R e_R − k_ω ω) + ω × Jω
        tx = -kr[0] * e0 - kw[0] * wx + (jz - jy) * wy * wz
        ty = -kr[1] * e1 - kw[1] * wy + (jx - jz) * wx * wz
        tz = -kr[2] * e2 - kw[2] * wz + (jy - jx) * wx * wy
        for k in range(4):
            # Summed from 0.0 in this order, as a loop over the wrench would.
            f = 0.0 + mixer[k, 0] * thrust + mixer[k, 1] * tx + mixer[k, 2] * ty
            f += mixer[k, 3] * tz
            motors[q, k] = min(max(f, 0.0), QUAD_MAX_THRUST)
