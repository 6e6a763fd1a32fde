"""Odometry as pose increments with covariances: the motion input of the team localizer.

Every robot's motion between two consecutive ticks is one *increment*: the displacement and
heading change ``(dx, dy, dz, dyaw)`` expressed in the robot's level body frame at the earlier
tick (x forward, y left, z up; the frame rotated by the robot's yaw only), with a 4 x 4
covariance over the same coordinates. Three sources produce them:

* :func:`differential_drive_increments` - wheel-encoder counts of a differential-drive robot
  (e-puck): the midpoint model ``ds = (ds_r + ds_l) / 2``, ``dyaw = (ds_r - ds_l) / b``,
  ``(dx, dy) = ds (cos dyaw/2, sin dyaw/2)``, with a covariance from independent wheel errors
  (quantization of the counts, a slip variance growing with each wheel's travel) propagated
  through the model's Jacobian;
* :func:`unicycle_increments` - logged forward and angular velocity samples (the UTIAS MRCLAM
  robots), each held constant until the next sample and integrated exactly as circular arcs;
* :func:`track_increments` - any dead-reckoned pose track (e.g. a quadrotor's integrated
  velocity odometry, or wheel odometry already integrated), differenced between ticks.

The last two take a :class:`MotionNoise` model for the covariance: variances growing with the
distance travelled, the angle turned and the time elapsed (the classic odometry motion model,
with the time term covering velocity-integrating sensors whose error grows while hovering).

:func:`compose` and :func:`between` are the group operations on 4-DoF poses
``(x, y, z, yaw)`` (planar rotation, vertical translation) that the increments live in.

Examples
--------
>>> import numpy as np
>>> inc = differential_drive_increments(
...     np.array([100]), np.array([100]), ticks_per_rev=1000, wheel_radius=0.02,
...     wheel_separation=0.05)
>>> np.round(inc.delta, 6).tolist()  # straight ahead by 100 ticks of a 2 cm wheel
[[0.012566, 0.0, 0.0, 0.0]]
>>> pose = compose(np.array([[1.0, 2.0, 0.0, np.pi / 2]]), inc.delta)
>>> np.round(pose, 6).tolist()
[[1.0, 2.012566, 0.0, 1.570796]]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from teamloc.geometry import integrate_unicycle, wrap_angle, wrap_scalar

_FLOOR = 1e-12  # [m^2], [rad^2]

__all__ = [
    "Increments",
    "MotionNoise",
    "accumulate_increments",
    "between",
    "compose",
    "compose_increments",
    "differential_drive_increments",
    "track_increments",
    "unicycle_increments",
]


@dataclass(frozen=True)
class Increments:
    """Pose increments between consecutive ticks.

    Attributes
    ----------
    delta : (K, 4) ndarray
        ``(dx, dy, dz, dyaw)`` of each increment in the level body frame of its earlier pose
        [m, m, m, rad].
    covariance : (K, 4, 4) ndarray
        Covariance of each increment over the same coordinates (the ``dz`` row and column are
        zero for ground robots, whose height does not change).
    """

    delta: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True)
class MotionNoise:
    """Variance model of one odometry increment.

    The variances grow linearly with the distance travelled ``ds`` (horizontal), the angle
    turned ``|dyaw|`` and the time elapsed ``dt``; the covariance is diagonal:

    * forward and lateral displacement: ``floor + along_per_m ds + per_s dt``;
    * vertical displacement: ``floor + vertical_per_s dt``;
    * heading change: ``floor + heading_per_m ds + heading_per_rad |dyaw| + heading_per_s dt``
      (the ``|dyaw|`` term: wheel slip while turning on the spot).

    Attributes
    ----------
    floor : float
        Variance added to every coordinate per increment [m^2 or rad^2] (a numerical floor: a
        stationary robot still has a non-singular increment covariance).
    along_per_m : float
        Displacement variance per metre travelled [m^2/m].
    heading_per_m : float
        Heading variance per metre travelled [rad^2/m].
    heading_per_rad : float
        Heading variance per radian turned [rad^2/rad].
    per_s : float
        Displacement variance per second elapsed [m^2/s] (velocity-integrating odometry).
    heading_per_s : float
        Heading variance per second elapsed [rad^2/s].
    vertical_per_s : float
        Vertical displacement variance per second [m^2/s] (quadrotors).
    """

    floor: float = 1e-8
    along_per_m: float = 1e-4
    heading_per_m: float = 1e-3
    heading_per_rad: float = 1e-3
    per_s: float = 0.0
    heading_per_s: float = 0.0
    vertical_per_s: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "floor",
            "along_per_m",
            "heading_per_m",
            "heading_per_rad",
            "per_s",
            "heading_per_s",
            "vertical_per_s",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"MotionNoise.{name}: must be finite and >= 0, got {v!r}")

    def covariance(self, delta: np.ndarray, dt: np.ndarray | float) -> np.ndarray:
        """Diagonal covariances of increments under this model.

        Parameters
        ----------
        delta : (K, 4) array_like
            Increments ``(dx, dy, dz, dyaw)`` [m, m, m, rad].
        dt : (K,) array_like or float
            Time each increment took [s].

        Returns
        -------
        (K, 4, 4) ndarray
            Their covariances over ``(dx, dy, dz, dyaw)``.

        Examples
        --------
        >>> noise = MotionNoise(floor=0.0, along_per_m=0.01, heading_per_rad=0.02, per_s=1e-3,
        ...                     heading_per_m=0.0)
        >>> cov = noise.covariance(np.array([[0.3, 0.4, 0.0, 0.5]]), 2.0)  # 0.5 m, 0.5 rad, 2 s
        >>> np.round(np.diag(cov[0]), 6).tolist()
        [0.007, 0.007, 0.0, 0.01]
        """
        delta = np.asarray(delta, dtype=float)
        dt = np.broadcast_to(np.asarray(dt, dtype=float), delta.shape[:1])
        ds = np.hypot(delta[:, 0], delta[:, 1])
        turn = np.abs(delta[:, 3])
        planar = self.floor + self.along_per_m * ds + self.per_s * dt
        out = np.zeros((len(delta), 4, 4))
        out[:, 0, 0] = out[:, 1, 1] = planar
        out[:, 2, 2] = self.floor + self.vertical_per_s * dt
        out[:, 3, 3] = (
            self.floor
            + self.heading_per_m * ds
            + self.heading_per_rad * turn
            + self.heading_per_s * dt
        )
        return out


def _poses(poses: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 4:
        raise ValueError(f"{name}: shape must be (K, 4) (x, y, z, yaw), got {p.shape}")
    return p


def compose(pose: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``pose`` (K, 4) followed by the body-frame increments ``delta`` (K, 4).

    Parameters
    ----------
    pose, delta : (K, 4) array_like
        Poses ``(x, y, z, yaw)`` in some frame and increments ``(dx, dy, dz, dyaw)`` in their
        level body frames.

    Returns
    -------
    (K, 4) ndarray
        The resulting poses, yaw wrapped to ``[-pi, pi)``.

    Examples
    --------
    >>> pose = compose(np.array([[0.0, 0, 0, np.pi]]), np.array([[1.0, 0, 0.5, 0]]))
    >>> np.round(pose, 6).tolist()
    [[-1.0, 0.0, 0.5, -3.141593]]
    """
    p, d = _poses(pose, "pose"), _poses(delta, "delta")
    c, s = np.cos(p[:, 3]), np.sin(p[:, 3])
    out = np.empty((len(p), 4))  # filled column by column: np.column_stack costs more here
    out[:, 0] = p[:, 0] + c * d[:, 0] - s * d[:, 1]
    out[:, 1] = p[:, 1] + s * d[:, 0] + c * d[:, 1]
    out[:, 2] = p[:, 2] + d[:, 2]
    out[:, 3] = wrap_angle(p[:, 3] + d[:, 3])
    return out


def between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The increments (K, 4) that take poses ``a`` to poses ``b`` (inverse of :func:`compose`).

    Parameters
    ----------
    a, b : (K, 4) array_like
        Poses ``(x, y, z, yaw)`` in one frame.

    Returns
    -------
    (K, 4) ndarray
        Increments ``(dx, dy, dz, dyaw)`` in the level body frames of ``a``, yaw wrapped to
        ``[-pi, pi)``: ``compose(a, between(a, b))`` is ``b``.

    Examples
    --------
    >>> a = np.array([[1.0, 1.0, 0.0, 0.3]])
    >>> b = compose(a, np.array([[0.2, -0.1, 0.0, 0.05]]))
    >>> np.round(between(a, b), 9).tolist()
    [[0.2, -0.1, 0.0, 0.05]]
    """
    a, b = _poses(a, "a"), _poses(b, "b")
    c, s = np.cos(a[:, 3]), np.sin(a[:, 3])
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    return np.column_stack(
        [c * dx + s * dy, -s * dx + c * dy, b[:, 2] - a[:, 2], wrap_angle(b[:, 3] - a[:, 3])]
    )


def compose_increments(
    delta_a: np.ndarray, cov_a: np.ndarray, delta_b: np.ndarray, cov_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Two independent increments in a row, and the covariance of the result (first order).

    ``compose(compose(p, a), b) == compose(p, c)`` for every pose ``p``, with ``c`` the
    returned increment; its covariance is ``F A F^T + G B G^T``, ``F`` and ``G`` the
    Jacobians of ``c`` in ``a`` and in ``b`` (``G`` rotates ``b`` by ``a``'s yaw change). A
    pose with a covariance followed by an increment is the same computation.

    Parameters
    ----------
    delta_a, delta_b : (K, 4) array_like
        Increments ``(dx, dy, dz, dyaw)``, ``delta_b`` in the body frame reached by
        ``delta_a``.
    cov_a, cov_b : (K, 4, 4) array_like
        Their covariances.

    Returns
    -------
    delta : (K, 4) ndarray
        The composed increment (yaw wrapped to ``[-pi, pi)``).
    covariance : (K, 4, 4) ndarray

    Examples
    --------
    Two 1 m steps straight ahead, each with 0.01 rad^2 of heading variance: the second step's
    end moves sideways with the first step's heading error.

    >>> step, cov = np.array([[1.0, 0, 0, 0]]), np.diag([0.0, 0, 0, 0.01])[None]
    >>> d, c = compose_increments(step, cov, step, cov)
    >>> d.round(6).tolist(), np.round(c[0].diagonal(), 6).tolist()
    ([[2.0, 0.0, 0.0, 0.0]], [0.0, 0.01, 0.0, 0.02])
    """
    a, b = _poses(delta_a, "delta_a"), _poses(delta_b, "delta_b")
    K = len(a)
    ca = np.array(cov_a, dtype=float).reshape(K, 4, 4)
    cb = np.ascontiguousarray(cov_b, dtype=float).reshape(K, 4, 4)
    acc = np.array(a, dtype=float)
    accumulate_increments(acc, ca, np.ascontiguousarray(b), cb)
    return acc, ca


@njit(cache=True)
def accumulate_increments(
    acc: np.ndarray, acc_cov: np.ndarray, delta: np.ndarray, cov: np.ndarray
) -> None:
    """:func:`compose_increments` in place, for numba callers: ``acc[k]`` (K, 4) followed by
    ``delta[k]``, and ``acc_cov[k]`` (K, 4, 4) becomes ``F acc_cov F^T + G cov G^T``.

    ``F`` is the identity but for ``d(x, y) / d yaw`` and ``G`` a rotation of the (x, y)
    plane, so both products are written out (no 4 x 4 temporaries: a localizer runs this per
    robot and tick).

    Parameters
    ----------
    acc : (K, 4) float ndarray
        Increments ``(dx, dy, dz, dyaw)`` so far; updated in place.
    acc_cov : (K, 4, 4) float ndarray
        Their covariances; updated in place.
    delta : (K, 4) float ndarray
        The next increments, in the body frames that ``acc`` reached.
    cov : (K, 4, 4) float ndarray
        Their covariances (independent of ``acc_cov``).

    Returns
    -------
    None

    Examples
    --------
    >>> acc, cov = np.array([[1.0, 0, 0, np.pi / 2]]), np.zeros((1, 4, 4))
    >>> accumulate_increments(acc, cov, np.array([[1.0, 0, 0, 0]]), np.eye(4)[None] * 0.01)
    >>> np.round(acc, 6).tolist(), np.round(cov[0].diagonal(), 6).tolist()
    ([[1.0, 1.0, 0.0, 1.570796]], [0.01, 0.01, 0.01, 0.01])
    """
    G = np.eye(4)
    for r in range(acc.shape[0]):
        c, s = np.cos(acc[r, 3]), np.sin(acc[r, 3])
        dx, dy = delta[r, 0], delta[r, 1]
        fx, fy = -s * dx - c * dy, c * dx - s * dy
        P = acc_cov[r]
        # F P F^T: rows 0 and 1 gain f * row 3, then columns 0 and 1 gain f * column 3.
        for j in range(4):
            P[0, j] += fx * P[3, j]
            P[1, j] += fy * P[3, j]
        for i in range(4):
            P[i, 0] += fx * P[i, 3]
            P[i, 1] += fy * P[i, 3]
        # + G Q G^T, G = rot(yaw) on (x, y).
        G[0, 0], G[0, 1], G[1, 0], G[1, 1] = c, -s, s, c
        Q = cov[r]
        for i in range(4):
            for j in range(4):
                v = 0.0
                for p in range(4):
                    if G[i, p] != 0.0:
                        for q in range(4):
                            v += G[i, p] * Q[p, q] * G[j, q]
                P[i, j] += v
        acc[r, 0] += c * dx - s * dy
        acc[r, 1] += s * dx + c * dy
        acc[r, 2] += delta[r, 2]
        acc[r, 3] = wrap_scalar(acc[r, 3] + delta[r, 3])


def differential_drive_increments(
    d_left: np.ndarray,
    d_right: np.ndarray,
    *,
    ticks_per_rev: int,
    wheel_radius: float,
    wheel_separation: float,
    slip_per_m: float = 1e-4,
    radius_std: float = 0.0,
    count_noise_std: float = 0.0,
) -> Increments:
    """Increments from wheel-encoder count differences of a differential-drive robot.

    Parameters
    ----------
    d_left, d_right : (K,) array_like of int
        Encoder counts of each wheel during each increment.
    ticks_per_rev : int
        Encoder counts per wheel revolution (> 0).
    wheel_radius, wheel_separation : float
        Nominal wheel radius and distance between the wheels [m] (> 0).
    slip_per_m : float
        Variance of each wheel's travel per metre it travelled [m^2/m] (slip, floor
        irregularities), >= 0.
    radius_std : float
        Relative standard deviation of the wheel radii (calibration error), >= 0; it adds
        ``(radius_std * ds_wheel)^2`` to each wheel's variance (treated as white per
        increment, which is optimistic for a systematic error over many increments).
    count_noise_std : float
        Standard deviation of a random walk on the encoder readings per increment [counts],
        >= 0.

    Returns
    -------
    Increments
        ``dz = 0``; the covariance comes from independent wheel errors: quantization (each
        count difference is the difference of two floored readings: variance
        ``2 * res^2 / 12`` with ``res`` the travel per count), slip and radius error, mapped by
        the Jacobian of the midpoint model, plus sideways slip (``slip_per_m`` times the
        distance) so that the covariance is regular.

    Raises
    ------
    ValueError
        Non-positive geometry or counts per revolution, negative noise, mismatched shapes.

    Examples
    --------
    >>> inc = differential_drive_increments(np.array([0]), np.array([50]),
    ...     ticks_per_rev=1000, wheel_radius=0.02, wheel_separation=0.05)
    >>> round(float(inc.delta[0, 3]), 6)  # turning left: right wheel ahead
    0.125664
    """
    left = np.asarray(d_left, dtype=float).ravel()
    right = np.asarray(d_right, dtype=float).ravel()
    if left.shape != right.shape:
        raise ValueError(f"d_left, d_right: shapes differ ({left.shape} vs {right.shape})")
    if not (isinstance(ticks_per_rev, int | np.integer) and ticks_per_rev > 0):
        raise ValueError(f"ticks_per_rev: must be a positive integer, got {ticks_per_rev!r}")
    for name, v in (("wheel_radius", wheel_radius), ("wheel_separation", wheel_separation)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be positive and finite, got {v!r}")
    for name, v in (
        ("slip_per_m", slip_per_m),
        ("radius_std", radius_std),
        ("count_noise_std", count_noise_std),
    ):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"{name}: must be finite and >= 0, got {v!r}")
    res = 2.0 * np.pi * wheel_radius / ticks_per_rev
    sl, sr = left * res, right * res
    ds, dth = 0.5 * (sl + sr), (sr - sl) / wheel_separation
    half = 0.5 * dth
    c, s = np.cos(half), np.sin(half)
    delta = np.column_stack([ds * c, ds * s, np.zeros_like(ds), dth])
    # Jacobian of (dx, dy, dyaw) with respect to the wheel travels (sl, sr).
    jac = np.zeros((len(ds), 4, 2))
    dhalf = np.array([-0.5, 0.5]) / wheel_separation
    for w in range(2):
        jac[:, 0, w] = 0.5 * c - ds * s * dhalf[w]
        jac[:, 1, w] = 0.5 * s + ds * c * dhalf[w]
        jac[:, 3, w] = 2.0 * dhalf[w]
    var = np.empty((len(ds), 2))
    for w, travel in enumerate((sl, sr)):
        var[:, w] = (
            res**2 / 6.0
            + slip_per_m * np.abs(travel)
            + (radius_std * travel) ** 2
            + (count_noise_std * res) ** 2
        )
    cov = np.einsum("kaw,kw,kbw->kab", jac, var, jac)
    # Two wheel errors leave the three planar coordinates' covariance of rank two; sideways
    # slip (as large as one wheel's slip along) and a numerical floor make it regular.
    cov[:, 1, 1] += slip_per_m * np.abs(ds) + _FLOOR
    cov[:, 0, 0] += _FLOOR
    cov[:, 3, 3] += _FLOOR
    return Increments(delta=delta, covariance=cov)


def unicycle_increments(
    t: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    tick_times: np.ndarray,
    noise: MotionNoise | None = None,
) -> Increments:
    """Increments between consecutive ``tick_times`` from velocity samples (zero-order hold).

    Sample ``k``'s forward velocity ``v[k]`` [m/s] and angular velocity ``w[k]`` [rad/s,
    counter-clockwise] hold on ``[t[k], t[k+1])``; the robot rests before ``t[0]`` and after
    the last sample. Each constant piece is a circular arc integrated exactly, so the result is
    exact for piecewise-constant velocities.

    Parameters
    ----------
    t, v, w : (S,) array_like
        Sample times [s] (non-decreasing) and velocities.
    tick_times : (K + 1,) array_like
        Increasing tick times [s]; increment ``k`` spans ``[tick_times[k], tick_times[k+1])``.
    noise : MotionNoise, optional
        Covariance model (default :class:`MotionNoise` ``()``).

    Returns
    -------
    Increments
        K increments.

    Examples
    --------
    >>> inc = unicycle_increments(np.array([0.0, 1.0]), np.array([0.1, 0.0]),
    ...                           np.array([np.pi, 0.0]), np.array([0.0, 1.0]))
    >>> np.round(inc.delta, 6).tolist()  # half a circle of radius 0.1/pi, in one second
    [[0.0, 0.063662, 0.0, -3.141593]]
    """
    t = np.asarray(t, dtype=float)
    v, w = np.asarray(v, dtype=float), np.asarray(w, dtype=float)
    ticks = np.asarray(tick_times, dtype=float)
    if not (t.shape == v.shape == w.shape and t.ndim == 1):
        raise ValueError("t, v, w: must be 1-D arrays of one length")
    if ticks.ndim != 1 or len(ticks) < 2 or np.any(np.diff(ticks) <= 0):
        raise ValueError("tick_times: must be increasing, at least two")
    if len(t) and np.any(np.diff(t) < 0):
        raise ValueError("t: sample times must be non-decreasing")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w))):
        raise ValueError("v, w: must be finite")
    planar = integrate_unicycle(t, v, w, ticks, float(ticks[0]))
    poses = np.column_stack([planar[:, :2], np.zeros(len(ticks)), planar[:, 2]])
    delta = between(poses[:-1], poses[1:])
    model = MotionNoise() if noise is None else noise
    return Increments(delta=delta, covariance=model.covariance(delta, np.diff(ticks)))


def track_increments(
    poses: np.ndarray, times: np.ndarray, noise: MotionNoise | None = None
) -> Increments:
    """Increments between consecutive poses of a dead-reckoned track.

    Parameters
    ----------
    poses : (K + 1, 4) array_like
        ``(x, y, z, yaw)`` of the track at each tick, in any fixed frame (the robot's odometry
        frame).
    times : (K + 1,) array_like
        The ticks' times [s], increasing.
    noise : MotionNoise, optional
        Covariance model (default :class:`MotionNoise` ``()``).

    Returns
    -------
    Increments
        K increments: :func:`between` consecutive poses, with the covariances of ``noise``.

    Raises
    ------
    ValueError
        Poses not (K + 1, 4) or not finite, times not increasing or of another length.

    Examples
    --------
    >>> track = np.array([[0.0, 0, 1, 0], [0.1, 0, 1, 0.2], [0.1, 0.1, 1.1, 0.2]])
    >>> inc = track_increments(track, np.array([0.0, 0.5, 1.0]))
    >>> np.round(inc.delta, 4).tolist()
    [[0.1, 0.0, 0.0, 0.2], [0.0199, 0.098, 0.1, 0.0]]
    """
    p = _poses(poses, "poses")
    times = np.asarray(times, dtype=float)
    if times.shape != (len(p),) or np.any(np.diff(times) <= 0):
        raise ValueError(f"times: must be increasing with one time per pose ({len(p)})")
    if not np.all(np.isfinite(p)):
        raise ValueError("poses: must be finite")
    delta = between(p[:-1], p[1:])
    model = MotionNoise() if noise is None else noise
    return Increments(delta=delta, covariance=model.covariance(delta, np.diff(times)))
