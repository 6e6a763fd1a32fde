"""The simulated world: MuJoCo physics, controllers and sensors on one event clock.

Time is counted in physics steps. Three periodic events fall on whole steps:

* sensing (``sensing_rate``): truth, bearings, ranges, landmark bearings and odometry are
  recorded (tick 0 is the initial state, the last tick is ``duration``); the encoders are
  read and dead reckoning advances at this rate;
* control (``control_rate``): motion planners (or external commands from an environment)
  set wheel speeds and quadrotor position set-points;
* attitude (100 Hz, only with quadrotors): the quadrotors' inner loop sets motor thrusts.

Between events MuJoCo advances with ``mj_step(m, d, nstep)`` in C. At a step where several
events coincide the order is sensing, control, attitude, so a tick sees the state before the
commands computed at the same instant act. The control event, with the attitude event of the
same step, is one compiled call on the MjData arrays (:mod:`teamloc.sim.events`), and so is an
attitude event of its own.
"""

from __future__ import annotations

import operator
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from teamloc.geometry import yaw_of
from teamloc.models.scene import EYE, build_scene
from teamloc.sim.control import QuadController
from teamloc.sim.events import (
    DONE,
    DRAW,
    SENSE,
    advance_packed,
    advance_sensing_packed,
    attitude_event,
    control_event,
    control_finish,
    event_index,
    mj_step_address,
    pack_loop,
)
from teamloc.sim.motion import AirMotion, GroundMotion
from teamloc.sim.recording import Recording, stream_dtype
from teamloc.sim.registry import SENSORS
from teamloc.sim.scenario import Scenario, load_scenario, seed_streams
from teamloc.sim.sensing import Sensors, TeamIndex

# s, quadrotor inner loop (100 Hz): flights matched those at 250 Hz to a millimetre, for 2.5x
# fewer loop events
ATTITUDE_PERIOD = 0.01
# MuJoCo's C mj_step, which the compiled event loop calls between events, and its
# mj_kinematics, which it calls before a sensing tick.
_MJ_STEP, _MJ_KINEMATICS = mj_step_address(), mj_step_address("mj_kinematics")
# Sensing ticks whose rows wait to be copied into the world's buffers (World._sense).
STAGE_TICKS = 64


class _Buffer:
    """Append-only record array, stored as a list of fixed-size chunks: no per-tick list of
    arrays, no regrowth copies, and :meth:`take` joins the chunks once into the final array.

    A chunk holds :data:`CHUNK_BYTES` (rounded up to whole rows): large enough that the C
    allocator maps each one on its own (glibc maps every block of 32 MiB or more), so the rows
    not yet written take no memory (zero pages are mapped on first write) and a chunk freed
    goes back to the system at once instead of leaving a hole in the heap.
    """

    CHUNK_BYTES = 32 << 20

    def __init__(self, dtype: np.dtype, chunk_bytes: int | None = None) -> None:
        # A stream's record layout, or a float sub-array layout for the per-tick poses (a
        # list of small (N, 7) arrays left its freed heap in the process after the run).
        self.dtype = np.dtype(dtype)
        size = self.CHUNK_BYTES if chunk_bytes is None else chunk_bytes
        self.chunk_rows = max(1, -(-size // self.dtype.itemsize))
        self._chunks: list[np.ndarray] = []  # allocated on the first rows
        self._free = 0  # rows left in the last chunk
        self._taken = False
        self._last_bytes: np.ndarray | None = None  # the last chunk as bytes, made on use
        self.n = 0

    def __getstate__(self) -> dict[str, Any]:
        """The attributes for ``pickle`` and ``copy``, without the byte view of the last chunk
        (a copy would get it detached from its own chunk; it is made again on use)."""
        return {**self.__dict__, "_last_bytes": None}

    def extend(self, rows: np.ndarray) -> None:
        """Append ``rows`` (cast to the buffer's layout field by field)."""
        k = len(rows)
        if 0 < k <= self._free and rows.dtype == self.dtype and rows.flags.c_contiguous:
            self._extend_bytes(np.frombuffer(rows, np.uint8), k)
            return
        done = 0
        while done < k:
            if not self._free:
                self._new_chunk()
            last = self._chunks[-1]
            at = len(last) - self._free
            m = min(k - done, self._free)
            last[at : at + m] = rows[done : done + m]
            done += m
            self._free -= m
            self.n += m

    def extend_many(self, parts: list[np.ndarray]) -> None:
        """Append each array of ``parts`` in turn, as :meth:`extend` would.

        Parts of the buffer's own layout that fit in the last chunk together are one join
        of their bytes, copied into it: ``np.concatenate`` of record arrays promotes their
        fields array by array, and a byte view of each part (``np.frombuffer``) costs about
        1.5 us, where ``bytes.join`` reads each part's buffer for about 0.1 us (and refuses
        a part that is not C-contiguous: no per-part flag checks).
        """
        if not parts:
            return
        dtype = self.dtype
        own = all(p.dtype is dtype or p.dtype == dtype for p in parts)
        data = _joined(parts) if own else None
        if data is None:  # another layout, or a part not C-contiguous
            for rows in parts:
                self.extend(rows)
            return
        k = len(data) // dtype.itemsize
        if not self._free and k <= self.chunk_rows:
            self._new_chunk()  # the first rows, or the last chunk full: as extend would
        if not 0 < k <= self._free:
            for rows in parts:
                self.extend(rows)
            return
        self._extend_bytes(np.frombuffer(data, np.uint8), k)

    def _new_chunk(self) -> None:
        """Start a chunk (zeros: its pages are mapped when first written)."""
        self._chunks.append(np.zeros(self.chunk_rows, dtype=self.dtype))
        self._free = self.chunk_rows
        self._last_bytes = None

    def _extend_bytes(self, data: np.ndarray, k: int) -> None:
        """Append ``k`` rows of the buffer's own layout, given as their bytes (uint8), that
        fit in the last chunk, as one byte copy: numpy copies structured rows field by field,
        about 3x slower per tick."""
        last = self._chunks[-1]
        if self._last_bytes is None:
            self._last_bytes = last.view(np.uint8)
        at = (len(last) - self._free) * self.dtype.itemsize
        self._last_bytes[at : at + len(data)] = data
        self._free -= k
        self.n += k

    def array(self) -> np.ndarray:
        """A copy of the rows so far."""
        out = np.zeros(self.n, dtype=self.dtype)
        at = 0
        for chunk in self._chunks:
            m = min(len(chunk), self.n - at)
            out[at : at + m] = chunk[:m]
            at += m
        return out

    def take(self) -> np.ndarray:
        """The rows so far as one array, handed over without a second copy: each chunk is
        freed as soon as it is moved into the array, so that joining them needs one chunk
        more than the rows. The array becomes the buffer's only chunk (full: later rows go
        to new chunks, it is never written again), so the caller shares it with the buffer;
        a second :meth:`take` returns a copy (:meth:`array`)."""
        if self._taken:
            return self.array()
        if len(self._chunks) == 1:
            # One chunk: its rows are the array (the rows never written take no memory);
            # under half full, a copy of them, so that a short run's recording does not keep
            # 32 MiB of address space per stream (a limit on it failed sweeps of many).
            out = self._chunks[0][: self.n]
            if 2 * self.n < len(self._chunks[0]):
                out = out.copy()
            self._chunks, self._free, self._taken = [out], 0, True
            self._last_bytes = None
            return out
        out = np.zeros(self.n, dtype=self.dtype)
        chunks, self._chunks = self._chunks[::-1], []
        at = 0
        while chunks:
            chunk = chunks.pop()
            m = min(len(chunk), self.n - at)
            out[at : at + m] = chunk[:m]
            at += m
            del chunk  # freed here (the list held the only other reference)
        self._chunks, self._free, self._taken = [out], 0, True
        self._last_bytes = None
        return out


class World:
    """A scenario's MuJoCo world with its controllers and sensors.

    Use :meth:`run` for a whole scenario, or :meth:`reset` / :meth:`step` for a step-wise
    interface (one control period per step; external commands via :meth:`command`).

    Attributes
    ----------
    spec : mujoco.MjSpec
        The scene as :func:`teamloc.models.scene.build_scene` composed it (arena, robots
        attached under ``"<name>/"``, cameras, lights); edit it and ``spec.compile()`` for a
        changed model, or write it out with :meth:`save_xml`.
    model, data : mujoco.MjModel, mujoco.MjData
        The compiled model and the simulation state.
    """

    def __init__(self, scenario: Scenario | str | os.PathLike | dict[str, Any]) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        sc = self.scenario
        self.spec = build_scene(sc.layout, sc.placements, sc.physics_dt)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.team = TeamIndex(self.model, [r.name for r in sc.robots], sc.kinds)
        self.steps_per_control = round(1.0 / (sc.control_rate * sc.physics_dt))
        self.steps_per_sense = round(1.0 / (sc.sensing_rate * sc.physics_dt))
        self.steps_per_attitude = max(1, round(ATTITUDE_PERIOD / sc.physics_dt))
        self.total_steps = round(sc.duration / sc.physics_dt)
        self.control_period = self.steps_per_control * sc.physics_dt
        self.reset()

    # --- state -----------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Back to the initial state; ``seed`` replaces the scenario seed for noise/motion."""
        sc = self.scenario
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        seqs = seed_streams(sc.seed if seed is None else seed)
        rngs = {k: np.random.default_rng(v) for k, v in seqs.items()}
        team = self.team
        self.ground = GroundMotion([sc.robots[i] for i in team.ground], sc.layout, rngs["motion"])
        self.air = AirMotion([sc.robots[i] for i in team.air], sc.layout, rngs["motion"])
        self.quad = QuadController(len(team.air))
        self.quad.armed[:] = self.air.armed
        self.leaders = np.array([max(sc.robots[i].leader, 0) for i in team.ground], dtype=int)
        self.sensors = Sensors(self.model, team, sc.sensors, rngs, 1.0 / sc.sensing_rate)
        # The odometry sensors' state (dead-reckoned poses), read by the environments.
        self.wheels = self.sensors["odometry"]
        self.quad_odo = self.sensors["quad_odometry"]
        self.step_index = 0
        self.tick = 0
        # External commands (World.command): copied into these, used while the flags are set.
        n_g, n_a = len(team.ground), len(team.air)
        self._commands = (np.zeros((n_g, 2)), np.zeros((n_a, 3)), np.zeros((n_a, 3)), np.zeros(n_a))
        self._wheels_commanded = False
        self._air_commanded = False
        self._index = event_index(team, self.leaders)
        self._bind()
        self._buffers = {
            cls.stream.name: _Buffer(stream_dtype(cls.stream.name, sc.precision)) for cls in SENSORS
        }
        self._times: list[float] = []
        self._truth = _Buffer(np.dtype((sc.precision, (team.n, 7))))
        self._staged: list[tuple[dict[str, np.ndarray], np.ndarray]] = []
        # Ticks recorded in blocks (_record_ticks), not yet copied into the buffers: per call
        # of the loop, the blocks' views and their offsets before and after.
        self._spans: list[tuple[list[np.ndarray], list[int], list[int]]] = []
        self._span_ticks = 0
        self.last_measurement: dict[str, np.ndarray] | None = None
        self._sensed: tuple[int, np.ndarray] | None = None  # step and poses of the last tick

    # The event kernels' arguments hold views of the MjData arrays, which a pickled or copied
    # world would get as detached copies: they are left out and bound again to its own MjData.
    _BOUND = ("_event_args", "_attitude_args", "_clock", "_mj_step", "_sense_args", "_loop")

    def _bind(self) -> None:
        """Build the event kernels' argument tuples: the MjData arrays, where each robot lives
        in them, and the planners' and controller's state (all updated in place); the clock
        and the C ``mj_step`` call (its address, the model's and the data's) of the loop."""
        d = self.data
        mj = (d.qpos, d.qvel, d.ctrl, d.xmat)
        quad = self.quad.state()
        ground, air = self.ground.state(), self.air.state()
        self._event_args = (mj, self._index, ground, air, quad, self._commands)
        self._attitude_args = (mj, self._index, quad)
        sc = self.scenario
        steps = (self.steps_per_sense, self.steps_per_control, self.steps_per_attitude)
        self._clock = (sc.physics_dt, self.control_period, *steps, len(self.team.air) > 0)
        self._mj_step = (_MJ_STEP, self.model._address, d._address)
        self._sense_args = False  # looked up by the first _advance_to (_sensing_in_loop)
        self._loop = None  # packed by the first _advance_to (_packed_loop)

    def _sensing_in_loop(self) -> tuple | None:
        """The arguments with which the event loop runs the sensing tick's compiled part
        (``mj_kinematics``, the sensing kernel: analytic backend, no Python reach; the
        shipped sensors' rows), or ``None`` where Python runs it. Looked up on first use after
        :meth:`_bind`, so that the sensors bind their methods as they are then (a benchmark
        may wrap them)."""
        if self._sense_args is False:
            tick = self.sensors.compiled_tick(self.data)
            self._sense_args = None if tick is None else (_MJ_KINEMATICS, *tick)
        return self._sense_args

    def _packed_loop(self) -> tuple:
        """The compiled loop of :meth:`_advance_to` and its packed arguments
        (:func:`teamloc.sim.events.pack_loop`), built on first use after :meth:`_bind` (after
        :meth:`_sensing_in_loop`, which a benchmark may set to ``None`` first); also whether
        it runs the sensing tick's compiled part, and whether it records the ticks too (the
        shipped sensors' rows and the truth in blocks: :meth:`_record_ticks`)."""
        if self._loop is None:
            sensing = self._sensing_in_loop()
            loop = advance_packed if sensing is None else advance_sensing_packed
            args = (self._clock, self._mj_step, (0, ()) if sensing is None else sensing)
            packed = pack_loop(*args, *self._event_args)
            self._loop = loop, packed, sensing is not None, sensing is not None and sensing[3]
        return self._loop

    def __getstate__(self) -> dict[str, Any]:
        """The world's attributes for ``pickle`` and ``copy``, without the bound views and
        the ``MjSpec`` (which pickles not: it is built again from the scenario). The ticks
        recorded in blocks are copied into the buffers first (the blocks are not kept)."""
        self._flush()
        return {k: v for k, v in self.__dict__.items() if k not in self._BOUND + ("spec",)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore :meth:`__getstate__`'s attributes, build the spec again and bind the
        kernels to this MjData."""
        self.__dict__.update(state)
        sc = self.scenario
        self.spec = build_scene(sc.layout, sc.placements, sc.physics_dt)
        self._bind()

    def save_xml(self, path: str | os.PathLike) -> Path:
        """Write the scene as MJCF (``spec.to_xml()``), loadable on its own with
        ``mujoco.MjModel.from_xml_path`` (same bodies, geoms, joints and actuators; physics
        equal to within the XML's number formatting, about 1e-9 after one step).

        ``mujoco.mj_saveLastXML`` does not work here: it saves the last model *loaded from
        XML*, and this one was built with :class:`mujoco.MjSpec`.

        Parameters
        ----------
        path : str or os.PathLike
            The ``.xml`` file (its folder is created).

        Returns
        -------
        pathlib.Path
            ``path``.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.spec.to_xml(), encoding="utf-8")
        return path

    @property
    def time(self) -> float:
        """Simulated time [s] (whole physics steps)."""
        return self.step_index * self.scenario.physics_dt

    @property
    def done(self) -> bool:
        """Whether the scenario's duration is reached."""
        return self.step_index >= self.total_steps

    def poses(self) -> np.ndarray:
        """(N, 7) world poses x y z qw qx qy qz of the robots' body frames."""
        return self.data.qpos[self.team.pose_idx]

    def sensed_poses(self) -> np.ndarray:
        """:meth:`poses` as a read-only array: where the last sensing tick was at the current
        step, a view of the poses it recorded (no second gather: an environment's step ends on
        a tick), else a copy made read-only."""
        sensed = self._sensed
        if sensed is not None and sensed[0] == self.step_index:
            return sensed[1].view()
        poses = self.poses()
        poses.setflags(write=False)
        return poses

    def planar_poses(self) -> np.ndarray:
        """(N, 3) x, y, yaw."""
        p = self.poses()
        return np.column_stack([p[:, 0], p[:, 1], yaw_of(p[:, 3:7])])

    # --- commands --------------------------------------------------------------------------
    def command(
        self,
        wheels: np.ndarray | None = None,
        quad_position: np.ndarray | None = None,
        quad_velocity: np.ndarray | None = None,
        quad_yaw: np.ndarray | None = None,
    ) -> None:
        """External commands for the next control periods (replacing the motion planners).

        The values are copied: changing the arrays afterwards does not change the commands.

        Parameters
        ----------
        wheels : numpy.ndarray, optional
            (N_ground, 2) left/right wheel speeds [rad/s], clipped to the e-puck's limit by
            the actuators; ``None`` returns the e-pucks to their planners.
        quad_position : numpy.ndarray, optional
            (N_air, 3) position set-points [m] (arms every quadrotor); ``None`` returns the
            quadrotors to their planners.
        quad_velocity : numpy.ndarray, optional
            (N_air, 3) velocity feed-forward [m/s] (default zero).
        quad_yaw : numpy.ndarray, optional
            (N_air,) heading set-points [rad] (default the planners' ones).

        Raises
        ------
        ValueError
            An array that does not broadcast to its shape above.
        """
        wheel_cmd, position, velocity, yaw = self._commands
        if wheels is not None:
            wheel_cmd[:] = np.asarray(wheels, dtype=float)
        self._wheels_commanded = wheels is not None
        if quad_position is not None:
            # Every array checked before any is written: a bad one changes no command.
            new = [
                np.broadcast_to(np.asarray(value, dtype=float), buffer.shape)
                for value, buffer in (
                    (quad_position, position),
                    (0.0 if quad_velocity is None else quad_velocity, velocity),
                    (self.air.yaw_ref if quad_yaw is None else quad_yaw, yaw),
                )
            ]
            position[:], velocity[:], yaw[:] = new
            self.quad.armed[:] = True
        self._air_commanded = quad_position is not None

    # --- events ----------------------------------------------------------------------------
    def _sense(self, prepared: bool = False) -> None:
        """One sensing tick: every sensor's rows and the true poses, staged for the buffers
        (``prepared``: the event loop ran ``mj_kinematics`` and the compiled part of the
        tick, :meth:`teamloc.sim.sensing.Sensors.compiled_tick`); where the event loop
        records its ticks, the tick's compiled part run from here and recorded the same way
        (:meth:`_record_ticks`).

        The rows are kept as they are (read-only: they are also ``last_measurement``)
        and copied into the buffers every :data:`STAGE_TICKS` ticks, a few calls per stream:
        right after MuJoCo's steps the caches are cold and each small copy costs about four
        times what it does hot, which made the per-tick copies a tenth of a tick.
        """
        d = self.data
        if not prepared:
            # mj_step leaves positions integrated but derived quantities (site, body and geom
            # poses, which the sensors and ray casts use) one step behind: refresh them.
            mujoco.mj_kinematics(self.model, d)
        now = self.time
        if self._packed_loop()[3]:
            start = self.sensors.record_offsets()
            self.sensors.run_tick(self.tick, d, now)
            self._record_ticks(start, self.tick + 1)
            return
        meas = self.sensors.measure(self.tick, d, now, prepared)
        # The caller's own dict of the rows, which are read-only views: replacing or deleting
        # its entries cannot reach the staged rows (the recording's), nor can writing to them.
        self.last_measurement = dict(meas)
        poses = self.poses()  # a copy (fancy indexing), read-only: also sensed_poses()
        poses.setflags(write=False)
        self._sensed = (self.step_index, poses)
        self._staged.append((meas, poses))
        self._times.append(now)
        self.tick += 1
        if len(self._staged) >= STAGE_TICKS:
            self._flush()

    def _record_ticks(self, start: list[int], tick: int) -> None:
        """Record the ticks from ``self.tick`` to ``tick`` (excluded) that the compiled tick
        wrote into its blocks since their offsets were ``start``: their span in the blocks
        (copied into the buffers every :data:`STAGE_TICKS` ticks, :meth:`_flush`), their
        times, and the last tick as ``last_measurement`` and :meth:`sensed_poses`; then the
        blocks that are nearly full are renewed (the spans keep the old ones).

        So a run makes no Python object per tick: the event loop runs the ticks inside its
        compiled call and comes back once per call (or when a block is nearly full).
        """
        fused = self.sensors.fused_rows
        self._spans.append((fused.views(), start, self.sensors.record_offsets()))
        self._span_ticks += tick - self.tick
        ks, dt = self.steps_per_sense, self.scenario.physics_dt
        self._times.extend((t * ks) * dt for t in range(self.tick, tick))  # as self.time
        self.tick = tick
        self.last_measurement = fused.last()
        self._sensed = ((tick - 1) * ks, fused.last_poses())
        fused.renew()
        if self._span_ticks >= STAGE_TICKS:
            self._flush()

    def _flush(self) -> None:
        """Copy the staged ticks' rows and poses, or the spans of the recorded ones, into the
        buffers, in tick order."""
        if self._spans:
            self._flush_spans()
        staged, self._staged = self._staged, []
        if not staged:
            return
        for name, buffer in self._buffers.items():
            buffer.extend_many([meas[name] for meas, _ in staged if len(meas[name])])
        self._truth.extend(_stack([poses for _, poses in staged]))

    def _flush_spans(self) -> None:
        """Copy the recorded ticks' spans into the buffers: per stream, the spans that follow
        each other in one block are one slice (usually one per stream)."""
        spans, self._spans, self._span_ticks = self._spans, [], 0
        names = self.sensors.fused_rows.names
        for s, buffer in enumerate([*(self._buffers[name] for name in names), self._truth]):
            runs: list[list] = []
            for views, a, b in spans:
                if runs and runs[-1][0] is views[s] and runs[-1][2] == a[s]:
                    runs[-1][2] = b[s]
                elif b[s] > a[s]:
                    runs.append([views[s], a[s], b[s]])
            parts = [view[a:b] for view, a, b in runs]
            if s < len(names):
                buffer.extend_many(parts)
            elif parts:
                buffer.extend(np.concatenate(parts))  # once per flush: a few parts

    def _control(self, attitude: bool) -> None:
        """Planners (or the external commands), go-to-goal and the quadrotors' position
        loop, then with ``attitude`` the attitude event of the same step: one compiled call,
        and a second after the planners' draws where they draw."""
        wheels, air = self._wheels_commanded, self._air_commanded
        args = self._event_args
        if control_event(self.time, self.control_period, wheels, air, attitude, *args):
            self._draw_and_finish(attitude)

    def _draw_and_finish(self, attitude: bool) -> None:
        """The rest of a control event whose planners flagged a robot (it arrived or got
        stuck): new goals from the motion generator, the e-pucks' first (the order of the
        draws is part of the recording), then the compiled rest of the event."""
        wheels, air = self._wheels_commanded, self._air_commanded
        if not wheels and self.ground.flags.any():
            self.ground.renew_goals(self.time)
        if not air and self.air.flags.any():
            self.air.renew_targets()
        control_finish(self.control_period, wheels, air, attitude, *self._event_args)

    def _attitude(self) -> None:
        """The quadrotors' attitude loop and mixer: one compiled call."""
        attitude_event(*self._attitude_args)

    def _advance_to(self, target: int) -> None:
        """Run events and physics up to physics step ``target`` (events at it not yet run;
        a sensing tick due at it is sensed where the event loop runs the tick's compiled
        part, else by :meth:`_final_tick`).

        The compiled loop (:func:`teamloc.sim.events.advance`, its arguments packed) runs the
        events and MuJoCo's steps, and comes back here only for a sensing tick or the planners'
        draws. A world whose ``_control`` or ``_attitude`` is replaced on the instance (the
        tests' reference events, the event benchmark's timers) runs :meth:`_advance_stepwise`
        instead: the same events, in the same order, one Python call each.
        """
        if "_control" in self.__dict__ or "_attitude" in self.__dict__ or _callbacks_set():
            self._advance_stepwise(target)
            return
        skip = False
        flags = (self._wheels_commanded, self._air_commanded)
        loop, packed, prepared, recorded = self._packed_loop()
        sensors = self.sensors
        while True:
            start = sensors.record_offsets() if recorded else None
            k, why, tick = loop(self.step_index, target, self.tick, skip, *flags, packed)
            self.step_index = k
            if tick != self.tick:  # ticks the loop ran and left in its blocks
                self._record_ticks(start, tick)
            if why == DONE:
                return
            skip = why == DRAW
            if why == SENSE:
                self._sense(prepared)
                if k == target:  # the tick due at the target: nothing left before it
                    return
            elif why == DRAW:  # the control event at k flagged a robot
                self._draw_and_finish(len(self.team.air) > 0 and k % self.steps_per_attitude == 0)

    def _advance_stepwise(self, target: int) -> None:
        """:meth:`_advance_to` event by event in Python (``mujoco.mj_step`` between)."""
        has_air = len(self.team.air) > 0
        ks, kc, ka = self.steps_per_sense, self.steps_per_control, self.steps_per_attitude
        m, d = self.model, self.data
        while self.step_index < target:
            k = self.step_index
            if k % ks == 0 and self.tick == k // ks:
                self._sense()
            attitude = has_air and k % ka == 0
            if k % kc == 0:
                self._control(attitude)  # and the attitude event of the step, if any
            elif attitude:
                self._attitude()
            nxt = min(target, _next_multiple(k, ks), _next_multiple(k, kc))
            if has_air:
                nxt = min(nxt, _next_multiple(k, ka))
            mujoco.mj_step(m, d, nxt - k)
            self.step_index = nxt

    def step(self, control_periods: int = 1) -> None:
        """Advance by whole control periods (the environments' step).

        Raises
        ------
        TypeError
            ``control_periods`` not an integer.
        ValueError
            ``control_periods`` negative (0 senses a tick due now, as after a reset).
        """
        control_periods = operator.index(control_periods)  # 2.5 desynchronised the world
        if control_periods < 0:
            raise ValueError(f"control_periods: must be >= 0, got {control_periods}")
        self._advance_to(
            min(self.total_steps, self.step_index + control_periods * self.steps_per_control)
        )
        self._final_tick()

    def _final_tick(self) -> None:
        k = self.step_index
        if k % self.steps_per_sense == 0 and self.tick == k // self.steps_per_sense:
            self._sense()

    def run(self, progress: Callable[[float], None] | None = None) -> Recording:
        """Simulate the scenario's whole duration from the current state; returns the
        recording of every tick so far."""
        chunk = max(1, round(1.0 / self.scenario.physics_dt))  # report once per simulated second
        while self.step_index < self.total_steps:
            self._advance_to(min(self.total_steps, self.step_index + chunk))
            if progress is not None:
                progress(self.time)
        self._final_tick()
        return self.recording()

    def recording(self) -> Recording:
        """The recording of every tick sensed so far.

        Once the world is :attr:`done`, the first call hands the stream arrays over without
        copying them (the world's buffers and the recording share them; nothing writes them
        again) and keeps the per-tick poses as views of the recording's truth; every other
        call returns copies. A run then holds its streams and its truth once.
        """
        sc = self.scenario
        self._flush()
        return Recording(
            times=np.array(self._times),
            kinds=np.array(sc.kinds),
            truth=self._truth.take() if self.done else self._truth.array(),
            landmarks=self.team.landmark_pos,
            config=sc.to_dict(),
            names=np.array([r.name for r in sc.robots]),
            meta={
                "source": "teamloc.sim",
                "mujoco": mujoco.__version__,
                "eye_offsets": [EYE[k].tolist() for k in sc.kinds],
            },
            **{
                name: buf.take() if self.done else buf.array()
                for name, buf in self._buffers.items()
            },
        )


def _joined(arrays: list[np.ndarray]) -> bytes | None:
    """The bytes of ``arrays`` one after the other, or ``None`` if one is not C-contiguous
    (numpy lends only those as a plain buffer)."""
    try:
        return b"".join(arrays)
    except TypeError:  # bytes.join: "expected a bytes-like object"
        return None


def _stack(arrays: list[np.ndarray]) -> np.ndarray:
    """``np.stack(arrays)`` of equal C-contiguous arrays as one join of their bytes (the
    staged poses: ``np.stack`` spent about 2 us per array checking and copying them)."""
    first = arrays[0]
    if not all(a.flags.c_contiguous and a.shape == first.shape for a in arrays):
        return np.stack(arrays)
    flat = np.frombuffer(b"".join(arrays), first.dtype)
    return flat.reshape(len(arrays), *first.shape)


_CALLBACKS = tuple(
    getattr(mujoco, name)
    for name in (
        "get_mjcb_control",
        "get_mjcb_passive",
        "get_mjcb_act_bias",
        "get_mjcb_act_dyn",
        "get_mjcb_act_gain",
        "get_mjcb_sensor",
        "get_mjcb_time",
        "get_mjcb_contactfilter",
    )
    if hasattr(mujoco, name)
)


def _callbacks_set() -> bool:
    """Whether a MuJoCo callback (``mujoco.set_mjcb_control`` …) is installed: then the
    bindings' ``mj_step`` runs, which turns a Python error in the callback into an exception
    (called by address, MuJoCo's default error handler would end the process)."""
    for get in _CALLBACKS:  # a loop: any() of a generator took twice as long
        if get() is not None:
            return True
    return False


def _next_multiple(k: int, period: int) -> int:
    return (k // period + 1) * period


def simulate(scenario: Scenario | str | os.PathLike | dict[str, Any]) -> Recording:
    """Build the world and run it: the recording of the whole scenario."""
    return World(scenario).run()
