"""Sensors, computed from the simulated MuJoCo state at the sensing rate.

* Inter-robot bearing (angle of arrival) and range, and landmark bearing, from the sensor
  origins ("eye" sites). Line of sight is decided by real ray casting against the MuJoCo
  geometry: one ``mj_multiRay`` call per observer casts to every candidate target (robots
  with a higher index and landmarks) at once. Between two robots the test is symmetric — the
  segment between the eyes is clear iff the ray from either eye first hits the other robot —
  so each unordered pair is cast once and the result serves both directions and the range
  sensor. Rays see static occluders and robot bodies (geom groups 1–2), never the floor or
  wheels; the observer's own body is excluded.
* Azimuth is ``atan2(y, x)`` of the target's eye in the observer's body frame, wrapped to
  [-pi, pi); elevation the angle above the body x-y plane. E-pucks carry planar sensors: the
  elevation between two e-pucks, and from an e-puck to a landmark, is reported as 0; it is
  measured (with noise) whenever the observer or the target is a quadrotor.
* Wheel encoders: cumulative ticks from the wheel joint angles, dead-reckoned with the
  differential-drive model of Shames et al. (2011) Sec. IX in the counter-clockwise
  convention: Δs = (Δs_r + Δs_l)/2, Δθ = (Δs_r − Δs_l)/b (right wheel on the robot's −y side),
  x += Δs cos(θ + Δθ/2), y += Δs sin(θ + Δθ/2). (The paper writes Δθ with the opposite
  sign because its angles are clockwise.)
* Quadrotor odometry: horizontal body velocity (in the yawed, level frame), vertical velocity
  and yaw rate, each with white noise, the velocities also with a random-walk bias,
  integrated in the quadrotor's start frame.

All noise is ours (MJCF ``noise`` is never applied by MuJoCo); each sensor draws from its own
generator.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit

from teamloc.geometry import wrap_angle
from teamloc.models.scene import (
    EPUCK_WHEEL_RADIUS,
    EPUCK_WHEEL_SEPARATION,
    RAY_GEOMGROUP,
)
from teamloc.sim.recording import (
    BEARING_DTYPE,
    LANDMARK_BEARING_DTYPE,
    ODOMETRY_DTYPE,
    QUAD_ODOMETRY_DTYPE,
    RANGE_DTYPE,
)
from teamloc.sim.scenario import SensorsConfig


class TeamIndex:
    """Where each robot of the team lives in the compiled model."""

    def __init__(self, model: mujoco.MjModel, names: list[str], kinds: list[str]) -> None:
        self.names, self.kinds = names, np.array(kinds)
        self.n = len(names)
        self.body = np.array([model.body(f"{n}/{k}").id for n, k in zip(names, kinds, strict=True)])
        self.eye = np.array([model.site(f"{n}/eye").id for n in names])
        jnt = [model.joint(f"{n}/root") for n in names]
        self.qpos = np.array([j.qposadr[0] for j in jnt])
        self.qvel = np.array([j.dofadr[0] for j in jnt])
        self.ground = np.flatnonzero(self.kinds == "epuck")
        self.air = np.flatnonzero(self.kinds == "quadrotor")
        # Index arrays into qpos/qvel, built once (the hot paths only gather).
        self.pose_idx = self.qpos[:, None] + np.arange(7)  # x y z qw qx qy qz
        self.air_pos_idx = self.qpos[self.air][:, None] + np.arange(3)
        self.air_quat_idx = self.qpos[self.air][:, None] + np.arange(3, 7)
        self.air_vel_idx = self.qvel[self.air][:, None] + np.arange(3)  # world frame
        self.air_omega_idx = self.qvel[self.air][:, None] + np.arange(3, 6)  # body frame
        self.air_body = self.body[self.air]
        g = [names[i] for i in self.ground]
        self.wheel_qpos = np.array(
            [[model.joint(f"{n}/{s}").qposadr[0] for s in ("left", "right")] for n in g],
            dtype=int,
        ).reshape(-1, 2)
        self.wheel_act = np.array(
            [[model.actuator(f"{n}/{s}_motor").id for s in ("left", "right")] for n in g],
            dtype=int,
        ).reshape(-1, 2)
        self.motor_act = np.array(
            [[model.actuator(f"{names[i]}/thrust{k}").id for k in range(1, 5)] for i in self.air],
            dtype=int,
        ).reshape(-1, 4)
        # geom -> robot index (or -1): a ray's first hit tells which robot it met.
        root = model.body_rootid[model.geom_bodyid]
        robot_of_body = np.full(model.nbody, -1)
        robot_of_body[self.body] = np.arange(self.n)
        self.geom_robot = robot_of_body[root]
        n_lm = sum(1 for k in range(model.ngeom) if model.geom(k).name.startswith("landmark"))
        self.landmark_geom = np.array(
            [model.geom(f"landmark{k}").id for k in range(n_lm)], dtype=int
        )
        self.landmark_pos = np.array(
            [model.site(f"landmark{k}").pos.copy() for k in range(n_lm)]
        ).reshape(-1, 3)
        # Sensing targets are robots 0..N-1 then landmarks N..N+L-1; each geom belongs to at
        # most one target, so "the ray met its target" is one comparison.
        self.geom_target = self.geom_robot.copy()
        self.geom_target[self.landmark_geom] = self.n + np.arange(n_lm)


class RayCaster:
    """Line of sight by ``mj_multiRay``, one call per observer.

    The rays of a tick come as a boolean (N, N + L) mask over observers × targets (robots, then
    landmarks), listed by :func:`_ray_list` grouped by observer, so the only Python loop is the
    one ``mj_multiRay`` call per observer that has rays.
    """

    def __init__(self, model: mujoco.MjModel, team: TeamIndex) -> None:
        self.model, self.team = model, team
        cap = team.n * (team.n + len(team.landmark_geom))
        self._geomid = np.zeros(cap, dtype=np.int32)
        self._dist = np.zeros(cap)
        self._body = team.body.tolist()

    def cast(
        self,
        data: mujoco.MjData,
        eye: np.ndarray,
        rel: np.ndarray,
        dist: np.ndarray,
        mask: np.ndarray,
    ) -> np.ndarray:
        """Which masked (observer, target) pairs see each other: (N, N + L) bool.

        ``rel`` (N, N + L, 3) are the world vectors from each eye to each target point and
        ``dist`` their lengths. A ray is clear when its first hit is a geom of its target.
        """
        rows, starts, cutoff, tgt, flat = _ray_list(rel, dist, mask)
        total = len(tgt)
        geomid, out = self._geomid[:total], self._dist[:total]
        model, body = self.model, self._body
        for k, i in enumerate(rows.tolist()):
            a, b = int(starts[k]), int(starts[k + 1])
            mujoco.mj_multiRay(
                model,
                data,
                eye[i],
                flat[3 * a : 3 * b],
                RAY_GEOMGROUP,
                1,
                body[i],
                geomid[a:b],
                out[a:b],
                None,
                b - a,
                float(cutoff[k]),
            )
        return _ray_hits(mask.shape, rows, starts, tgt, geomid, self.team.geom_target)


@njit(cache=True, error_model="numpy")
def _ray_list(rel, dist, mask):
    """The masked rays grouped by observer: observers with rays, their offsets into the ray
    list, their cutoffs (longest ray + 5 cm), the targets, and the unit directions (flat)."""
    n, m = mask.shape
    total = 0
    for i in range(n):
        for j in range(m):
            total += mask[i, j]
    rows = np.empty(n, np.int64)
    starts = np.empty(n + 1, np.int64)
    cutoff = np.empty(n)
    tgt = np.empty(total, np.int64)
    flat = np.empty(3 * total)
    k = n_rows = 0
    for i in range(n):
        first, longest = k, 0.0
        for j in range(m):
            if mask[i, j]:
                r = dist[i, j]
                # mj_multiRay reports distances in units of |vec|: unit directions give metres.
                flat[3 * k], flat[3 * k + 1], flat[3 * k + 2] = (
                    rel[i, j, 0] / r,
                    rel[i, j, 1] / r,
                    rel[i, j, 2] / r,
                )
                tgt[k] = j
                longest = max(longest, r)
                k += 1
        if k > first:
            rows[n_rows], starts[n_rows], cutoff[n_rows] = i, first, longest + 0.05
            n_rows += 1
    starts[n_rows] = k
    return rows[:n_rows], starts[: n_rows + 1], cutoff[:n_rows], tgt, flat


@njit(cache=True)
def _ray_hits(shape, rows, starts, tgt, geomid, geom_target):
    """(N, N + L) bool: the rays whose first hit is a geom of their own target."""
    seen = np.zeros(shape, np.bool_)
    for k in range(rows.shape[0]):
        for q in range(starts[k], starts[k + 1]):
            g = geomid[q]
            if g >= 0 and geom_target[g] == tgt[q]:
                seen[rows[k], tgt[q]] = True
    return seen


@njit(cache=True)
def _candidates(dist, az, n, b_max, b_half_fov, r_max, lm_max, lm_half_fov):
    """Pairs within reach and field of view (a negative ``*_max`` disables that sensor):
    bearings (N, N) off the diagonal, ranges (N, N) with i < j, landmark bearings (N, L)."""
    m = dist.shape[1]
    bear = np.zeros((n, n), np.bool_)
    ranged = np.zeros((n, n), np.bool_)
    lm = np.zeros((n, m - n), np.bool_)
    for i in range(n):
        for j in range(n):
            if j != i and dist[i, j] <= b_max and abs(az[i, j]) <= b_half_fov:
                bear[i, j] = True
            if j > i and dist[i, j] <= r_max:
                ranged[i, j] = True
        for j in range(n, m):
            if dist[i, j] <= lm_max and abs(az[i, j]) <= lm_half_fov:
                lm[i, j - n] = True
    return bear, ranged, lm


@njit(cache=True)
def _ray_mask(bear, ranged, lm, bearing_los, range_los):
    """The rays to cast (N, N + L): one per unordered robot pair that a line-of-sight sensor
    needs (from the lower index), and every landmark candidate."""
    n, n_lm = lm.shape
    mask = np.zeros((n, n + n_lm), np.bool_)
    for i in range(n):
        for j in range(i + 1, n):
            mask[i, j] = (bearing_los and (bear[i, j] or bear[j, i])) or (
                range_los and ranged[i, j]
            )
        for j in range(n_lm):
            mask[i, n + j] = lm[i, j]
    return mask


class Sensors:
    """All exteroceptive sensors of the team; :meth:`measure` gives one tick's rows."""

    def __init__(
        self,
        model: mujoco.MjModel,
        team: TeamIndex,
        cfg: SensorsConfig,
        rngs: dict[str, np.random.Generator],
    ) -> None:
        self.team, self.cfg = team, cfg
        self.rays = RayCaster(model, team)
        self.rng_bearing = rngs["bearing"]
        self.rng_range = rngs["range"]
        self.rng_landmark = rngs["landmark_bearing"]
        n, n_lm = team.n, len(team.landmark_pos)
        air = np.zeros(n, dtype=bool)
        air[team.air] = True
        self.measures_elevation = air[:, None] | air[None, :]
        self.air_landmark = np.repeat(air[:, None], n_lm, axis=1)
        self.n, self.n_lm = n, n_lm
        # Reach and half field of view per sensor for _candidates (-1: sensor disabled).
        b, r, lb = cfg.bearing, cfg.range, cfg.landmark_bearing

        def half_fov(fov_deg: float) -> float:
            return np.inf if fov_deg >= 360.0 else float(np.deg2rad(fov_deg) / 2)

        self._reach = (
            b.max_range if b.enabled else -1.0,
            half_fov(b.fov_deg),
            r.max_range if r.enabled else -1.0,
            lb.max_range if lb.enabled else -1.0,
            half_fov(lb.fov_deg),
        )

    def geometry(self, data: mujoco.MjData) -> tuple[np.ndarray, ...]:
        """Noise-free geometry of every (observer, target) pair, targets being the robots'
        eyes then the landmarks: eyes (N, 3), world vectors (N, N + L, 3), distances, and the
        azimuths and elevations in the observers' body frames (N, N + L)."""
        team = self.team
        eye = data.site_xpos[team.eye]
        rot = data.xmat[team.body]
        m = self.n + self.n_lm
        rel = np.empty((self.n, m, 3))
        dist, az, el = np.empty((self.n, m)), np.empty((self.n, m)), np.empty((self.n, m))
        _pair_geometry(eye, rot, team.landmark_pos, rel, dist, az, el)
        return eye, rel, dist, az, el

    def measure(self, tick: int, data: mujoco.MjData) -> tuple[np.ndarray, ...]:
        """(bearings, ranges, landmark_bearings) record arrays for the current state."""
        n = self.n
        eye, rel, dist, az, el = self.geometry(data)
        b, r, lb = self.cfg.bearing, self.cfg.range, self.cfg.landmark_bearing
        bear, rng_ok, lm = _candidates(dist, az, n, *self._reach)
        # One ray per unordered robot pair (line of sight is symmetric), plus landmark rays.
        need = _ray_mask(bear, rng_ok, lm, b.line_of_sight, r.line_of_sight)
        seen = self.rays.cast(data, eye, rel, dist, need)
        vis = seen[:, :n] | seen[:, :n].T

        bearings = _bearing_rows(
            BEARING_DTYPE,
            tick,
            np.nonzero(bear & vis if b.line_of_sight else bear) if b.enabled else None,
            az,
            el,
            self.measures_elevation,
            b.noise,
            b.dropout,
            b.outlier_rate,
            self.rng_bearing,
        )
        ranges = np.zeros(0, dtype=RANGE_DTYPE)
        if r.enabled:
            i, j = np.nonzero(rng_ok & vis if r.line_of_sight else rng_ok)
            if r.dropout > 0:
                keep = self.rng_range.random(len(i)) >= r.dropout
                i, j = i[keep], j[keep]
            ranges = np.empty(len(i), dtype=RANGE_DTYPE)
            ranges["tick"], ranges["i"], ranges["j"] = tick, i, j
            # A ranging radio never reports a negative distance.
            ranges["range"] = np.maximum(
                dist[i, j] + r.bias + r.noise_std * self.rng_range.standard_normal(len(i)), 0.0
            )
        lmb = _bearing_rows(
            LANDMARK_BEARING_DTYPE,
            tick,
            np.nonzero(lm & seen[:, n:]) if lb.enabled else None,
            az[:, n:],
            el[:, n:],
            self.air_landmark,
            lb.noise,
            lb.dropout,
            0.0,
            self.rng_landmark,
        )
        return bearings, ranges, lmb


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


@njit(cache=True)
def _pair_geometry(eye, rot, landmarks, rel, dist, az, el):
    """From each eye to every eye and landmark: world vector, length, body-frame azimuth and
    elevation (``rot`` rows are flattened body→world matrices, as in ``mjData.xmat``)."""
    n = eye.shape[0]
    for i in range(n):
        r = rot[i]
        for j in range(rel.shape[1]):
            p = eye[j] if j < n else landmarks[j - n]
            dx, dy, dz = p[0] - eye[i, 0], p[1] - eye[i, 1], p[2] - eye[i, 2]
            rel[i, j, 0], rel[i, j, 1], rel[i, j, 2] = dx, dy, dz
            dist[i, j] = np.sqrt(dx * dx + dy * dy + dz * dz)
            bx = r[0] * dx + r[3] * dy + r[6] * dz  # Rᵀ (p − eye)
            by = r[1] * dx + r[4] * dy + r[7] * dz
            bz = r[2] * dx + r[5] * dy + r[8] * dz
            az[i, j] = np.arctan2(by, bx)
            el[i, j] = np.arctan2(bz, np.hypot(bx, by))


def _bearing_rows(dtype, tick, pairs, az, el, measures_el, noise, dropout, outlier_rate, rng):
    """Record rows (tick, observer, target-or-landmark, azimuth, elevation) of the index
    ``pairs`` (i, j) into ``az``/``el`` with noise, dropout and outliers drawn from ``rng``;
    elevation is reported only where ``measures_el`` (planar e-puck pairs report 0)."""
    if pairs is None:
        return np.zeros(0, dtype=dtype)
    i, j = pairs
    if dropout > 0:
        keep = rng.random(len(i)) >= dropout
        i, j = i[keep], j[keep]
    rows = np.empty(len(i), dtype=dtype)
    names = dtype.names
    rows[names[0]], rows[names[1]], rows[names[2]] = tick, i, j
    azimuth = az[i, j]
    measured = measures_el[i, j]
    elevation = np.where(measured, el[i, j], 0.0)
    if noise.kind != "none":
        azimuth = azimuth + noise.sample(rng, len(i))
        elevation = np.where(measured, elevation + noise.sample(rng, len(i)), 0.0)
    if outlier_rate > 0:
        out = rng.random(len(i)) < outlier_rate
        azimuth[out] = rng.uniform(-np.pi, np.pi, int(out.sum()))
    rows["azimuth"] = wrap_angle(azimuth)
    rows["elevation"] = np.clip(elevation, -np.pi / 2, np.pi / 2)
    return rows


class WheelOdometry:
    """Encoders and dead reckoning for the team's e-pucks (see the module docstring)."""

    def __init__(
        self,
        team: TeamIndex,
        ticks_per_rev: int,
        rng: np.random.Generator,
        radius_error_std: float = 0.0,
        tick_noise_std: float = 0.0,
    ) -> None:
        self.team = team
        self.tpr = ticks_per_rev
        self.rng = rng
        n = len(team.ground)
        # Calibration error: the dead reckoning believes in the nominal radius while the
        # actual wheels differ by this factor; equivalently, the believed radius is scaled.
        self.radius = EPUCK_WHEEL_RADIUS * (1.0 + radius_error_std * rng.standard_normal((n, 2)))
        self.tick_noise_std = tick_noise_std
        self.noise = np.zeros((n, 2))
        self.ticks = np.zeros((n, 2), dtype=np.int64)
        self.pose = np.zeros((n, 3))
        self._started = False

    def read_ticks(self, data: mujoco.MjData) -> np.ndarray:
        angle = data.qpos[self.team.wheel_qpos]
        if self.tick_noise_std > 0:
            self.noise += self.tick_noise_std * self.rng.standard_normal(self.noise.shape)
        return np.floor(angle * self.tpr / (2.0 * np.pi) + self.noise).astype(np.int64)

    def update(self, data: mujoco.MjData) -> None:
        ticks = self.read_ticks(data)
        if not self._started:
            self.ticks, self._started = ticks, True
            return
        _dead_reckon(ticks - self.ticks, 2.0 * np.pi / self.tpr, self.radius, self.pose)
        self.ticks = ticks

    def rows(self, tick: int) -> np.ndarray:
        out = np.zeros(len(self.team.ground), dtype=ODOMETRY_DTYPE)
        out["tick"], out["robot"] = tick, self.team.ground
        out["left_ticks"], out["right_ticks"] = self.ticks[:, 0], self.ticks[:, 1]
        out["x"], out["y"], out["theta"] = self.pose.T
        return out


class QuadOdometry:
    """Integrated noisy body velocity for the team's quadrotors (see the module docstring)."""

    def __init__(
        self,
        team: TeamIndex,
        rng: np.random.Generator,
        velocity_noise_std: float,
        yaw_rate_noise_std: float,
        velocity_bias_walk: float,
    ) -> None:
        self.team, self.rng = team, rng
        n = len(team.air)
        self.sv, self.sw, self.walk = velocity_noise_std, yaw_rate_noise_std, velocity_bias_walk
        self.bias = np.zeros((n, 3))
        self.pose = np.zeros((n, 4))  # x y z yaw in the start frame

    def update(self, data: mujoco.MjData, dt: float) -> None:
        if dt <= 0:
            return
        team = self.team
        n = len(team.air)
        self.bias += self.walk * np.sqrt(dt) * self.rng.standard_normal((n, 3))
        noise = self.sv * self.rng.standard_normal((n, 3))
        rate_noise = self.sw * self.rng.standard_normal(n)
        _integrate_body_velocity(
            data.qvel[team.air_vel_idx],
            data.qvel[team.air_omega_idx],
            data.xmat[team.air_body],
            self.bias + noise,
            rate_noise,
            dt,
            self.pose,
        )

    def rows(self, tick: int) -> np.ndarray:
        out = np.zeros(len(self.team.air), dtype=QUAD_ODOMETRY_DTYPE)
        out["tick"], out["robot"] = tick, self.team.air
        out["x"], out["y"], out["z"], out["yaw"] = self.pose.T
        return out
