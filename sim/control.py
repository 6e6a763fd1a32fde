"""Controllers: differential-drive go-to-goal for the e-pucks, a cascaded position/attitude
controller on the four motor thrusts for the quadrotors. Both are vectorised over robots.

Neither touches MuJoCo: they map state arrays to command arrays, so they are testable alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
from teamloc.sim.geometry import wrap_angle

GRAVITY = 9.81


def unicycle_to_wheels(v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(N,) forward speed [m/s] and turn rate [rad/s, CCW] → (N, 2) left/right wheel speeds
    [rad/s], scaled down together (keeping the curvature) to the e-puck's wheel limit."""
    half = 0.5 * EPUCK_WHEEL_SEPARATION
    wheels = np.stack([v - omega * half, v + omega * half], axis=-1) / EPUCK_WHEEL_RADIUS
    peak = np.max(np.abs(wheels), axis=-1, keepdims=True)
    return wheels * np.minimum(1.0, EPUCK_MAX_WHEEL_SPEED / np.maximum(peak, 1e-12))


def go_to_goal(
    xy: np.ndarray,
    yaw: np.ndarray,
    goal: np.ndarray,
    speed: np.ndarray,
    final_yaw: np.ndarray | None = None,
    arrive: float = 0.02,
) -> np.ndarray:
    """Wheel speeds (N, 2) that drive each robot to ``goal`` (N, 2) at up to ``speed`` m/s.

    Turns on the spot when the goal is behind (|heading error| > 90 deg), slows down over the
    last 10 cm, and — within ``arrive`` of the goal — turns to ``final_yaw`` where given
    (NaN entries: stop). Gains are chosen for the e-puck's 0.129 m/s and 4.9 rad/s limits.
    """
    d = goal - xy
    dist = np.hypot(d[:, 0], d[:, 1])
    err = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - yaw)
    v = speed * np.clip(np.cos(err), 0.0, 1.0) ** 2 * np.minimum(1.0, dist / 0.1)
    omega = 4.0 * err
    here = dist < arrive
    v = np.where(here, 0.0, v)
    if final_yaw is None:
        omega = np.where(here, 0.0, omega)
    else:
        align = np.where(np.isnan(final_yaw), 0.0, 3.0 * wrap_angle(final_yaw - yaw))
        omega = np.where(here, align, omega)
    return unicycle_to_wheels(v, omega)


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
    """Inverse of the map from the four motor thrusts to (total thrust, body torques)."""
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

    def position_step(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        pos_ref: np.ndarray,
        vel_ref: np.ndarray,
        yaw_ref: np.ndarray,
        dt: float,
    ) -> None:
        g = self.g
        kp, kd = g.pos_wn**2, 2.0 * g.pos_zeta * g.pos_wn
        err = pos_ref - pos
        self.integral = np.clip(self.integral + err * dt * self.armed[:, None], -0.2, 0.2)
        acc = kp * err + kd * (vel_ref - vel) + g.pos_ki * self.integral
        # Limit the tilt: keep the vertical part, shrink the horizontal part.
        az = np.maximum(acc[:, 2] + GRAVITY, 0.3 * GRAVITY)
        horiz = acc[:, :2]
        limit = az * np.tan(g.max_tilt)
        norm = np.hypot(horiz[:, 0], horiz[:, 1])
        horiz = horiz * np.minimum(1.0, limit / np.maximum(norm, 1e-12))[:, None]
        force = QUAD_MASS * np.column_stack([horiz, az])
        b3 = force / np.linalg.norm(force, axis=1, keepdims=True)
        # b2 = b3 × (cos ψ, sin ψ, 0), normalised; b1 = b2 × b3 (cross products written out)
        c, s = np.cos(yaw_ref), np.sin(yaw_ref)
        b2 = np.column_stack([-b3[:, 2] * s, b3[:, 2] * c, b3[:, 0] * s - b3[:, 1] * c])
        b2 /= np.linalg.norm(b2, axis=1, keepdims=True)
        b1 = np.column_stack(
            [
                b2[:, 1] * b3[:, 2] - b2[:, 2] * b3[:, 1],
                b2[:, 2] * b3[:, 0] - b2[:, 0] * b3[:, 2],
                b2[:, 0] * b3[:, 1] - b2[:, 1] * b3[:, 0],
            ]
        )
        self.force = force
        self.r_des = np.stack([b1, b2, b3], axis=-1)

    def attitude_step(self, rot: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """(Q, 3, 3) body rotations and (Q, 3) body angular velocities → (Q, 4) motor thrusts."""
        m = np.matmul(self.r_des.transpose(0, 2, 1), rot)  # R_dᵀ R
        e_r = 0.5 * (m[:, _VEE_A, _VEE_B] - m[:, _VEE_B, _VEE_A])
        wx, wy, wz = omega[:, 0], omega[:, 1], omega[:, 2]
        jx, jy, jz = QUAD_INERTIA
        wrench = np.empty((len(omega), 4))
        wrench[:, 0] = np.maximum(np.einsum("qi,qi->q", self.force, rot[:, :, 2]), 0.0)
        wrench[:, 1:] = -self._kr * e_r - self._kw * omega
        # ω × Jω, written out (np.cross costs more than the whole controller)
        wrench[:, 1] += (jz - jy) * wy * wz
        wrench[:, 2] += (jx - jz) * wx * wz
        wrench[:, 3] += (jy - jx) * wx * wy
        motors = np.clip(wrench @ MIXER.T, 0.0, QUAD_MAX_THRUST)
        motors[~self.armed] = 0.0
        return motors


_VEE_A = np.array([2, 0, 1])  # vee(E) = (E[2,1], E[0,2], E[1,0])
_VEE_B = np.array([1, 2, 0])
