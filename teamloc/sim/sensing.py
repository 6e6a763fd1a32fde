"""Sensing in the MuJoCo world: where the team lives in the model, line of sight by ray
casting, and the sensor suite that runs every registered sensor at each sensing tick.

* Geometry: from every robot's sensor origin ("eye" site) to every other eye and every
  landmark, the world vector, its length, and the azimuth and elevation in the observer's body
  frame (one numba kernel per tick).
* Line of sight is decided by real ray casting against the MuJoCo geometry, by one of two
  backends (scenario key ``sensors.line_of_sight_backend``): ``"analytic"``
  (:class:`teamloc.sim.line_of_sight.AnalyticCaster`, exact ray tests against the scene's
  primitives in numba) or ``"mujoco"`` (:class:`RayCaster`: one ``mj_multiRay`` call per
  observer casts to every candidate target at once; the reference, and the one for scenes
  whose rays see meshes). Both give the same visibility. Between two robots
  the test is symmetric (the segment between the eyes is clear iff the ray from either eye first
  hits the other robot), so each unordered pair is cast once, from the lower index, and serves
  both directions and every sensor that needs it. Rays see static occluders and robot bodies
  (geom groups 1-2), never the floor or wheels; the observer's own body is excluded.
* :class:`Sensors` builds each sensor of :data:`teamloc.sim.registry.SENSORS` from its scenario
  settings and generator, and per tick: computes the geometry, asks the pair sensors which pairs
  are within reach, casts the rays that the line-of-sight ones need, and collects every
  sensor's rows.

All noise is ours (MJCF ``noise`` is never applied by MuJoCo).
"""

from __future__ import annotations

import warnings
from typing import Any

import mujoco
import numpy as np
from numba import njit

from teamloc.models.scene import RAY_GEOMGROUP
from teamloc.sim.line_of_sight import AnalyticCaster, UnsupportedGeomError
from teamloc.sim.recording import AIR_KINDS, is_ground
from teamloc.sim.registry import SENSORS
from teamloc.sim.sensors.base import LANDMARKS, ROBOTS, PairSensor, SenseFrame, Sensor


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
        self.ground = np.flatnonzero(is_ground(self.kinds))
        self.air = np.flatnonzero(np.isin(self.kinds, AIR_KINDS))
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
        """Which masked (observer, target) pairs see each other.

        A ray is clear when its first hit is a geom of its target.

        Parameters
        ----------
        data : mujoco.MjData
            The state (kinematics up to date).
        eye : numpy.ndarray
            (N, 3) ray origins.
        rel : numpy.ndarray
            (N, N + L, 3) world vectors from each eye to each target point.
        dist : numpy.ndarray
            (N, N + L) their lengths.
        mask : numpy.ndarray
            (N, N + L) bool, the rays to cast.

        Returns
        -------
        numpy.ndarray
            (N, N + L) bool, True where a cast ray reached its target.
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


def line_of_sight_caster(
    model: mujoco.MjModel, team: TeamIndex, backend: str
) -> AnalyticCaster | RayCaster:
    """The line-of-sight caster of ``backend``.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled scene.
    team : TeamIndex
        Where the team lives in it.
    backend : str
        ``"analytic"`` or ``"mujoco"``.

    Returns
    -------
    AnalyticCaster or RayCaster
        Either has ``cast(data, eye, rel, dist, mask)``. ``"analytic"`` falls back to the
        MuJoCo caster, with a :class:`UserWarning` naming the geom, when a geom the rays see
        has no exact test (a mesh, say).

    Raises
    ------
    ValueError
        An unknown backend.
    """
    if backend == "analytic":
        try:
            return AnalyticCaster(model, team)
        except UnsupportedGeomError as e:
            warnings.warn(f"{e}; the mujoco backend is used", UserWarning, stacklevel=2)
            return RayCaster(model, team)
    if backend == "mujoco":
        return RayCaster(model, team)
    raise ValueError(f"line_of_sight_caster: unknown backend {backend!r}")


class Sensors:
    """Every registered sensor of the team; :meth:`measure` gives one tick's rows.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled scene.
    team : TeamIndex
        Where the team lives in it.
    cfg : SensorsConfig
        The scenario's sensor settings (by section).
    rngs : dict
        Generator per seed stream (``rngs[sensor.seed_stream]``).
    period : float
        Sensing period [s].
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        team: TeamIndex,
        cfg: Any,
        rngs: dict[str, np.random.Generator],
        period: float,
    ) -> None:
        self.team, self.cfg, self.period = team, cfg, period
        self.rays = line_of_sight_caster(model, team, cfg.line_of_sight_backend)
        self.n, self.n_lm = team.n, len(team.landmark_pos)
        # Built in registration order: sensors sharing a generator draw in that order.
        self.sensors: dict[str, Sensor] = {
            cls.section: cls(cfg[cls.section], team, rngs[cls.seed_stream]) for cls in SENSORS
        }
        # Settings are fixed for the world's life: which pair sensors run, and which of them
        # need a clear line (robot targets, landmark targets), decided once.
        self._pairs = [s for s in self.sensors.values() if isinstance(s, PairSensor) and s.enabled]
        self._sight = {
            kind: [s for s in self._pairs if s.line_of_sight and s.targets == kind]
            for kind in (ROBOTS, LANDMARKS)
        }

    def __getitem__(self, section: str) -> Sensor:
        """The sensor of scenario section ``section``."""
        return self.sensors[section]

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

    def measure(
        self, tick: int, data: mujoco.MjData, time: float | None = None
    ) -> dict[str, np.ndarray]:
        """Every sensor's rows for the current state (kinematics up to date).

        Parameters
        ----------
        tick : int
            The tick index written to the rows.
        data : mujoco.MjData
            The state.
        time : float, optional
            The tick's time [s] for the rows' ``time`` (default ``data.time``).

        Returns
        -------
        dict
            Stream name -> rows, for every registered sensor (empty when disabled).
        """
        eye, rel, dist, az, el = self.geometry(data)
        frame = SenseFrame(
            tick=tick,
            time=float(data.time if time is None else time),
            period=self.period,
            data=data,
            n=self.n,
            eye=eye,
            rel=rel,
            dist=dist,
            az=az,
            el=el,
        )
        pairs = self._visible_pairs(frame, data)
        out = {}
        for sensor in self.sensors.values():
            if isinstance(sensor, PairSensor):
                got = pairs.get(sensor)
                rows = sensor.empty() if got is None else sensor.measure_pairs(frame, got)
            else:
                rows = sensor.measure(frame)
            out[sensor.stream.name] = rows
        return out

    def _visible_pairs(
        self, frame: SenseFrame, data: mujoco.MjData
    ) -> dict[PairSensor, tuple[np.ndarray, np.ndarray]]:
        """(observers, targets) each enabled pair sensor can measure: within its reach, and in
        sight where it needs line of sight (one ray cast for all of them)."""
        n = self.n
        reach = {sensor: sensor.reach(frame) for sensor in self._pairs}
        need = {ROBOTS: np.zeros((n, n), bool), LANDMARKS: np.zeros((n, self.n_lm), bool)}
        for kind, sensors in self._sight.items():
            for sensor in sensors:
                need[kind] |= reach[sensor]
        mask = _ray_mask(need[ROBOTS], need[LANDMARKS])
        seen = self.rays.cast(data, frame.eye, frame.rel, frame.dist, mask)
        clear = {ROBOTS: seen[:, :n] | seen[:, :n].T, LANDMARKS: seen[:, n:]}
        out = {}
        for sensor in self._pairs:
            ok = reach[sensor] & clear[sensor.targets] if sensor.line_of_sight else reach[sensor]
            out[sensor] = np.nonzero(ok)
        return out


@njit(cache=True)
def _ray_mask(need_robots, need_landmarks):
    """The rays to cast (N, N + L): one per unordered robot pair that a line-of-sight sensor
    needs in either direction (from the lower index), and every needed landmark ray."""
    n, n_lm = need_landmarks.shape
    mask = np.zeros((n, n + n_lm), np.bool_)
    for i in range(n):
        for j in range(i + 1, n):
            mask[i, j] = need_robots[i, j] or need_robots[j, i]
        for j in range(n_lm):
            mask[i, n + j] = need_landmarks[i, j]
    return mask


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
