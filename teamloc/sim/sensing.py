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
from teamloc.sim.line_of_sight import AnalyticCaster, UnsupportedGeomError, _cast
from teamloc.sim.recording import AIR_KINDS, is_ground
from teamloc.sim.registry import SENSORS
from teamloc.sim.sensors.base import (
    LANDMARKS,
    AngleSensor,
    PairSensor,
    SenseFrame,
    Sensor,
    compiled_reach_rule,
    in_reach,
    reads_frame_angles,
    row_maker,
    shipped_rows,
)
from teamloc.sim.sensors.fused import TickRows, fusable, null_pack, tick_rows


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


# How Sensors.measure gets a stream's rows: listed pairs, none (disabled), the sensor's own,
# listed pairs by the sensor's packed compiled kernel (its draws inside).
_PAIRS, _EMPTY, _OWN, _PACKED = 0, 1, 2, 3


class Sensors:
    """Every registered sensor of the team; :meth:`measure` gives one tick's rows.

    A tick is two compiled calls before the sensors' own: the geometry with the reach of every
    pair sensor that has a :meth:`~teamloc.sim.sensors.base.PairSensor.reach_rule`, then the
    ray mask, the line-of-sight cast (inside the same call with the analytic backend) and the
    list of each pair sensor's measurable pairs, written to arrays allocated once. Pair sensors
    without a rule have their Python ``reach`` called between the two.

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
        self._frame = self._new_frame()
        self._plan()
        self._args: tuple | None = None  # the kernels' arguments, bound to one MjData
        self._tick_rows: TickRows | None = None  # the rows in one call, where it can (_bind)

    def __getitem__(self, section: str) -> Sensor:
        """The sensor of scenario section ``section``."""
        return self.sensors[section]

    def __getstate__(self) -> dict[str, Any]:
        """Attributes for ``pickle`` and ``copy``, without the argument tuples (views, which a
        copy would turn into arrays of their own)."""
        return {**self.__dict__, "_args": None, "_tick_rows": None}

    def _new_frame(self) -> SenseFrame:
        """The frame of every tick: its geometry arrays are allocated here, once."""
        n, m = self.n, self.n + self.n_lm
        geometry = np.zeros((n, 3)), np.zeros((n, m, 3)), *(np.zeros((n, m)) for _ in range(3))
        return SenseFrame(0, 0.0, self.period, None, n, *geometry)

    def _plan(self) -> None:
        """Settings are fixed for the world's life: which pair sensors run (their slots), their
        reach rules and line-of-sight needs as arrays for the kernels, and the arrays their
        reach and listed pairs are written to."""
        pairs = [s for s in self.sensors.values() if isinstance(s, PairSensor) and s.enabled]
        rules = [compiled_reach_rule(s) for s in pairs]
        self._python_reach = [(k, pairs[k]) for k, r in enumerate(rules) if r is None]
        rules = [(np.inf, np.inf, -1) if r is None else r for r in rules]
        n, m, s = self.n, self.n + self.n_lm, len(pairs)
        self._reach = np.zeros((s, n, m), bool)
        self._listed = np.zeros((2, s, n * m), np.int64)  # observers, targets
        self._count = np.zeros(s, np.int64)
        self._pair_args = (
            np.array([s.targets == LANDMARKS for s in pairs], np.int64),
            np.array([r[2] for r in rules], np.int64),
            np.array([r[0] for r in rules], float),
            np.array([r[1] for r in rules], float),
            self._reach,
        )
        self._sight = (self._reach, self._pair_args[0], np.array([s.line_of_sight for s in pairs]))
        self._slots = {sensor: k for k, sensor in enumerate(pairs)}
        # A lean tick computes the azimuths and elevations of the listed pairs only (about
        # half the pairs' trigonometry): where no sensor reads the frame's angles elsewhere.
        self._lean = not any(reads_frame_angles(s) for s in self.sensors.values())
        # Per angle sensor, the pairs whose elevation it reads (the rest report 0).
        self._elevation = np.zeros((s, n, m), bool)
        for k, sensor in enumerate(pairs):
            if isinstance(sensor, AngleSensor):
                off = n if sensor.targets == LANDMARKS else 0
                width = sensor.measures_elevation.shape[1]
                self._elevation[k, :, off : off + width] = sensor.measures_elevation
        self._angle = np.array([isinstance(s, AngleSensor) for s in pairs], dtype=np.bool_)

    def _steps(self) -> list[tuple]:
        """Per sensor in registration order: its stream, how its rows are made (listed pairs,
        none, its own ``measure``, listed pairs by its packed kernel), its slot and its views
        of the listed pairs. A sensor without rows (a disabled pair sensor, an idle one) gives
        one read-only empty array at every tick: making one cost about 1 us hot, five times
        that right after MuJoCo's steps. A shipped pair sensor's rows are one compiled call
        with its generator packed (:mod:`teamloc.sim.sensors.packed`): its own three to five
        calls into numpy and numba cost about twice that."""
        steps = []
        for sensor in self.sensors.values():
            k = self._slots.get(sensor, -1)
            if k >= 0:
                lists = (self._listed[0, k], self._listed[1, k])
                if shipped_rows(sensor):
                    kernel, pack = sensor.row_pack(self._frame, *lists)
                    make = (kernel, pack, sensor.stream.dtype())
                    steps.append((sensor.stream.name, _PACKED, make, k, lists))
                else:
                    steps.append((sensor.stream.name, _PAIRS, row_maker(sensor), k, lists))
            elif isinstance(sensor, PairSensor) or sensor.idle():
                none = sensor.empty()
                none.flags.writeable = False
                steps.append((sensor.stream.name, _EMPTY, none, k, ()))
            else:
                steps.append((sensor.stream.name, _OWN, sensor.measure, k, ()))
        return steps

    def _bind(self, data: mujoco.MjData) -> None:
        """The kernels' argument tuples, holding views of ``data``'s arrays, and the steps of
        :meth:`measure`, holding views of the suite's arrays (built once per ``MjData``, not
        per tick; a copy of the suite builds its own)."""
        team, f = self.team, self._frame
        rot = np.zeros((self.n, 9))
        geometry = (data.site_xpos, data.xmat, team.eye, team.body, team.landmark_pos, rot)
        frame = (f.eye, f.rel, f.dist, f.az, f.el)
        listed = (self._listed[0], self._listed[1], self._count)
        cast = None
        if isinstance(self.rays, AnalyticCaster):
            r = self.rays
            scene = (data.geom_xpos, data.geom_xmat, data.xipos, data.ximat, r.gint, r.gflt)
            cast = (*self._sight, *frame[:3], *scene, r.target_start, r.target_geoms)
            cast = (*cast, r.observer_body, *listed)
        steps = self._steps()
        self._args = (data, (*geometry, *frame, *self._pair_args), cast, listed, steps)
        self._tick_rows = self._fused_rows(steps, data)

    def _fused_rows(self, steps: list[tuple], data: mujoco.MjData) -> TickRows | None:
        """The tick's rows in one compiled call where every sensor is a shipped one
        (:func:`teamloc.sim.sensors.fused.fusable`), else ``None``."""
        sensors = self.sensors.values()
        packed = {s: step[2] for s, step in zip(sensors, steps, strict=True) if step[1] == _PACKED}
        if not fusable(self.sensors, packed):
            return None
        slots = {sensor: self._slots[sensor] for sensor in packed}
        room = self._listed.shape[2]
        args = (self._count, data, room, self.period, self.team.pose_idx)
        return TickRows(self.sensors, packed, slots, *args)

    def geometry(self, data: mujoco.MjData) -> tuple[np.ndarray, ...]:
        """Noise-free geometry of every (observer, target) pair, targets being the robots'
        eyes then the landmarks: eyes (N, 3), world vectors (N, N + L, 3), distances, and the
        azimuths and elevations in the observers' body frames (N, N + L).

        The arrays are the suite's own: the next tick overwrites them.
        """
        if self._args is None or self._args[0] is not data:
            self._bind(data)
        _geometry_and_reach(*self._args[1])
        f = self._frame
        return f.eye, f.rel, f.dist, f.az, f.el

    def compiled_tick(self, data: mujoco.MjData) -> tuple | None:
        """The compiled part of a tick bound to ``data``, for a caller that runs it itself
        (the world's event loop, with the physics; then :meth:`measure` with ``prepared``):
        the arguments of :func:`_analytic_tick`, the
        :class:`~teamloc.sim.sensors.fused.TickPack` of the rows and whether to make them
        (:func:`~teamloc.sim.sensors.fused.tick_rows` after the tick; where the rows are not
        fused, a pack that makes none). ``None`` where the tick has Python between its
        compiled parts (the mujoco backend, a sensor's Python reach)."""
        if self._args is None or self._args[0] is not data:
            self._bind(data)
        _, geometry, cast, _, _ = self._args
        if cast is None or self._python_reach:
            return None
        tick = (geometry, cast, self._lean, self._angle, self._elevation)
        if self._tick_rows is None:
            return tick, null_pack(next(iter(self.sensors.values())).rng, data), False
        return tick, self._tick_rows.pack, True

    @property
    def fused_rows(self) -> TickRows | None:
        """The shipped sensors' rows made in one compiled call, in blocks
        (:class:`~teamloc.sim.sensors.fused.TickRows`; bound by the first tick), or
        ``None``."""
        return self._tick_rows

    def record_offsets(self) -> list[int]:
        """Where :attr:`fused_rows`' blocks stand (``offsets.tolist()``): noted before and
        after ticks, it spans their rows in ``fused_rows.views()``."""
        return self._tick_rows.offsets.tolist()

    def run_tick(self, tick: int, data: mujoco.MjData, time: float) -> None:
        """The compiled part of a tick (:meth:`compiled_tick`: geometry, line of sight, the
        fused rows and true poses) run from Python on ``data`` (kinematics up to date), its
        rows left in the blocks of :attr:`fused_rows` (for a caller that records from them).

        Raises
        ------
        RuntimeError
            Where the tick has Python parts or the rows are not fused (use :meth:`measure`).
        """
        compiled = self.compiled_tick(data)
        if compiled is None or not compiled[2]:
            raise RuntimeError("run_tick: the tick is not compiled with fused rows here")
        args, pack, _ = compiled
        _analytic_tick(*args)
        tick_rows(pack, tick, float(time))

    def measure(
        self, tick: int, data: mujoco.MjData, time: float | None = None, prepared: bool = False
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
        prepared : bool, optional
            Whether the compiled part of the tick (:meth:`compiled_tick`) ran on this state
            already: then only the sensors' rows are made here, or with fused rows only
            collected.

        Returns
        -------
        dict
            Stream name -> rows, for every registered sensor (empty when disabled), read-only
            (views that cannot be made writeable). With the shipped sensors they are slices
            of row blocks that hold many ticks (:class:`~teamloc.sim.sensors.fused.TickRows`).
        """
        frame = self._frame
        frame.tick, frame.data = tick, data
        frame.time = float(data.time if time is None else time)
        if self._args is None or self._args[0] is not data:
            self._bind(data)
        _, geometry, cast, listed, _ = self._args
        if prepared:
            pass
        elif cast is not None and not self._python_reach:
            _analytic_tick(geometry, cast, self._lean, self._angle, self._elevation)
        else:
            _geometry_and_reach(*geometry, self._lean)
            self._list_pairs(frame, data)
            if self._lean:
                f = self._frame
                angles = (self._angle, self._elevation, geometry[11])
                _listed_angles(geometry[5], f.rel, f.az, f.el, *angles, *listed)
        if self._tick_rows is not None:
            fused = self._tick_rows
            out = fused.collect() if prepared else fused.rows(tick, frame.time)
            frame.data = None
            return out
        count = self._count.tolist()
        out = {}
        for name, kind, make, k, lists in self._args[4]:
            if kind == _PACKED:
                kernel, pack, dtype = make
                c = count[k]
                rows = np.empty(c, dtype)
                kept = kernel(pack, rows, tick, frame.time, c)
                out[name] = rows if kept == c else rows[:kept]  # fewer after dropout
            elif kind == _PAIRS:
                out[name] = make(frame, *lists, count[k])
            else:
                out[name] = make if kind == _EMPTY else make(frame)
        frame.data = None  # the frame keeps no MjData between ticks
        for name, rows in out.items():
            # Read-only, and a view: the caller cannot make them writeable again.
            rows.setflags(write=False)  # half the time of setting flags.writeable
            out[name] = rows.view()
        return out

    def _list_pairs(self, frame: SenseFrame, data: mujoco.MjData) -> None:
        """List the pairs each enabled pair sensor can measure (within its reach, and in sight
        where it needs line of sight; one ray cast for all of them) in ``_listed``/``_count``."""
        for k, sensor in self._python_reach:
            self._reach[k][:, frame.targets(sensor.targets)] = sensor.reach(frame)
        _, _, cast, listed, _ = self._args
        if cast is not None:
            _see_analytic(*cast)
            return
        reach, kind, los = self._sight
        mask = _los_mask(reach, kind, los, self.n)
        seen = self.rays.cast(data, frame.eye, frame.rel, frame.dist, mask)
        _list_visible(reach, kind, los, seen, self.n, *listed)


@njit(cache=True, error_model="numpy")
def _geometry_and_reach(
    site_xpos,
    xmat,
    eye_site,
    body,
    landmarks,
    rot,
    eye,
    rel,
    dist,
    az,
    el,
    kind,
    rule,
    far,
    fov,
    reach,
    lean=False,
):
    """The tick's geometry (:func:`_pair_geometry`, eyes and body rotations gathered from
    ``site_xpos``/``xmat``) and the reach (:func:`in_reach`) of every pair sensor ``s`` with a
    rule (``rule[s] >= 0``), in its block's columns of ``reach[s]`` (robots, or with
    ``kind[s]`` 1 the landmarks). With ``lean`` the azimuths and elevations are left out
    (:func:`_listed_angles` computes those that are read, after the listing)."""
    n = eye.shape[0]
    for i in range(n):
        for c in range(3):
            eye[i, c] = site_xpos[eye_site[i], c]
        for c in range(9):
            rot[i, c] = xmat[body[i], c]
    if lean:
        _pair_vectors(eye, landmarks, rel, dist)
    else:
        _pair_geometry(eye, rot, landmarks, rel, dist, az, el)
    for s in range(rule.shape[0]):
        if rule[s] < 0:
            continue
        off, width = (n, landmarks.shape[0]) if kind[s] == 1 else (0, n)
        for i in range(n):
            for j in range(width):
                c = off + j
                reach[s, i, c] = in_reach(dist[i, c], az[i, c], i, j, far[s], fov[s], rule[s])


@njit(cache=True)
def _los_mask(reach, kind, los, n):
    """The rays to cast (:func:`_ray_mask`) for the reach of the line-of-sight sensors."""
    m = reach.shape[2]
    need_robots, need_landmarks = np.zeros((n, n), np.bool_), np.zeros((n, m - n), np.bool_)
    for s in range(reach.shape[0]):
        if not los[s]:
            continue
        need = need_landmarks if kind[s] == 1 else need_robots
        off = n if kind[s] == 1 else 0
        for i in range(n):
            for j in range(need.shape[1]):
                need[i, j] |= reach[s, i, off + j]
    return _ray_mask(need_robots, need_landmarks)


@njit(cache=True)
def _list_visible(reach, kind, los, seen, n, observers, targets, count):
    """Per pair sensor ``s``: its pairs within reach and, where ``los[s]``, in sight (a robot
    pair is clear when either direction's ray was), in row-major order of its block, into
    ``observers[s]``/``targets[s]``; their number into ``count[s]``."""
    m = reach.shape[2]
    for s in range(reach.shape[0]):
        off, width = (n, m - n) if kind[s] == 1 else (0, n)
        k = 0
        for i in range(n):
            for j in range(width):
                if not reach[s, i, off + j]:
                    continue
                if los[s] and not (seen[i, j] or seen[j, i] if kind[s] == 0 else seen[i, off + j]):
                    continue
                observers[s, k], targets[s, k] = i, j
                k += 1
        count[s] = k


@njit(cache=True, error_model="numpy")
def _see_analytic(
    reach,
    kind,
    los,
    eye,
    rel,
    dist,
    xpos,
    xmat,
    xipos,
    ximat,
    gint,
    gflt,
    tstart,
    tgeom,
    obody,
    observers,
    targets,
    count,
):
    """:func:`_los_mask`, the analytic line-of-sight cast and :func:`_list_visible`, in one
    call."""
    n = eye.shape[0]
    mask = _los_mask(reach, kind, los, n)
    seen = _cast(eye, rel, dist, mask, xpos, xmat, xipos, ximat, gint, gflt, tstart, tgeom, obody)
    _list_visible(reach, kind, los, seen, n, observers, targets, count)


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
    _pair_vectors(eye, landmarks, rel, dist)
    for i in range(eye.shape[0]):
        for j in range(rel.shape[1]):
            az[i, j], el[i, j] = _angles(rot[i], rel[i, j, 0], rel[i, j, 1], rel[i, j, 2])


@njit(cache=True)
def _pair_vectors(eye, landmarks, rel, dist):
    """From each eye to every eye and landmark: world vector and length."""
    n = eye.shape[0]
    for i in range(n):
        for j in range(rel.shape[1]):
            p = eye[j] if j < n else landmarks[j - n]
            dx, dy, dz = p[0] - eye[i, 0], p[1] - eye[i, 1], p[2] - eye[i, 2]
            rel[i, j, 0], rel[i, j, 1], rel[i, j, 2] = dx, dy, dz
            dist[i, j] = np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, inline="always")
def _angles(r, dx, dy, dz, elevation=True):
    """Azimuth and elevation (0 unless ``elevation``) of the world vector (dx, dy, dz) in the
    frame of the flattened body→world matrix ``r``."""
    bx = r[0] * dx + r[3] * dy + r[6] * dz  # Rᵀ (p − eye)
    by = r[1] * dx + r[4] * dy + r[7] * dz
    bz = r[2] * dx + r[5] * dy + r[8] * dz
    return np.arctan2(by, bx), np.arctan2(bz, np.hypot(bx, by)) if elevation else 0.0


@njit(cache=True)
def _listed_angles(rot, rel, az, el, angle, elevation, kind, observers, targets, count):
    """The azimuth, and where ``elevation[s]`` the elevation (as :func:`_pair_geometry`
    computes them), of the listed pairs of every angle sensor (``angle[s]``): the only
    entries of ``az``/``el`` a lean tick reads."""
    n = rot.shape[0]
    for s in range(angle.shape[0]):
        if not angle[s]:
            continue
        off = n if kind[s] == 1 else 0
        for q in range(count[s]):
            i, c = observers[s, q], off + targets[s, q]
            need = elevation[s, i, c]
            a, e = _angles(rot[i], rel[i, c, 0], rel[i, c, 1], rel[i, c, 2], need)
            az[i, c] = a
            if need:
                el[i, c] = e


@njit(cache=True, error_model="numpy")
def _analytic_tick(geometry, cast, lean, angle, elevation):
    """A whole compiled tick with the analytic backend: :func:`_geometry_and_reach`,
    :func:`_see_analytic`, then with ``lean`` :func:`_listed_angles` (``angle``,
    ``elevation``: its sensors and pairs)."""
    _geometry_and_reach(*geometry, lean)
    _see_analytic(*cast)
    if lean:
        az, el = geometry[9], geometry[10]
        listed = (cast[1], cast[-3], cast[-2], cast[-1])  # kind, observers, targets, count
        _listed_angles(geometry[5], cast[4], az, el, angle, elevation, *listed)
