"""The shipped sensors' rows of a sensing tick in one compiled call, written into row blocks.

With the shipped sensors in their registered order (bearing, range, landmark bearing, wheel
odometry, quadrotor odometry, landmark range; :data:`SHIPPED`), a tick's rows are one call of
:func:`tick_rows`: each pair sensor's packed kernel (:mod:`teamloc.sim.sensors.packed`), then the
wheel odometry's encoder walk and dead reckoning, then the quadrotor odometry's integration, and
the robots' true poses. Made one sensor at a time, a tick cost six numba calls and six record
arrays from Python (about 2 us each on a 10-robot team, twice that right after MuJoCo's steps),
more than the rows.

The rows are written into blocks, one record array per stream holding many ticks
(:class:`TickRows`), and the poses into a block of their own: a tick's rows are a read-only
slice of its stream's block, not an array of their own, so a tick makes no record arrays. A
slice cannot be made writeable (it reads the block through a read-only buffer), and a block
stays alive while any of its slices does. The world's event loop calls :func:`tick_rows` inside
its compiled call and goes on; the world then records the ticks of the call from the blocks
(their offsets before and after it), with no Python per tick.

The draws are those of the sensors' own ``measure``, in the same order on the same generators
(the two odometries share one; each pair sensor has its own), so the rows are the same bytes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, types
from numba.experimental import structref

from teamloc.sim.sensors.bearing import BearingSensor
from teamloc.sim.sensors.landmark_bearing import LandmarkBearingSensor
from teamloc.sim.sensors.landmark_range import LandmarkRangeSensor
from teamloc.sim.sensors.odometry import WheelOdometry, _dead_reckon, _encoder_ticks
from teamloc.sim.sensors.odometry import _fill_rows as _wheel_rows
from teamloc.sim.sensors.packed import distance_pack, packed_angle_rows, packed_distance_rows
from teamloc.sim.sensors.quad_odometry import QuadOdometry
from teamloc.sim.sensors.quad_odometry import _fill_rows as _quad_rows
from teamloc.sim.sensors.quad_odometry import _odometry_tick as _quad_tick
from teamloc.sim.sensors.range import RangeSensor

# The sensors :func:`tick_rows` makes, in registration order (the pair sensors first among
# themselves as bearing, range, landmark bearing, landmark range).
SHIPPED = (
    BearingSensor,
    RangeSensor,
    LandmarkBearingSensor,
    WheelOdometry,
    QuadOdometry,
    LandmarkRangeSensor,
)
_PAIR_STREAMS = (0, 1, 2, 5)  # the pair sensors' places in SHIPPED
_WHEEL, _QUAD = 3, 4
# A block holds at least this many ticks at the stream's largest tick, and about 1 MiB.
_BLOCK_TICKS, _BLOCK_BYTES = 4, 1 << 20


@structref.register
class TickPackType(types.StructRef):
    """The numba type of :class:`TickPack` (its fields' types as given, literals widened)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class TickPack(structref.StructRefProxy):
    """The fixed arguments of :func:`tick_rows` as one numba record (:func:`tick_pack`): the
    pair sensors' row packs, the odometries' state and settings, the MjData arrays they read.
    It holds views of those arrays and the generators: it is never pickled."""


_FIELDS = [
    "pairs",  # the four pair sensors' RowPacks, in _PAIR_STREAMS order
    "slots",  # (4,) each one's slot in the suite's counts; -1: disabled
    "rng",  # the odometry generator
    "wheel_int",  # (N_g, 2) wheel joint qpos addresses, (N_g,) robots
    "wheel_state",  # noise walk, ticks, dead-reckoned pose, believed radii
    "wheel_params",  # ticks per revolution, radians per tick, noise std, rows (0/1)
    "quad_int",  # qvel addresses, bodies, robots
    "quad_state",  # bias, pose
    "quad_params",  # walk, velocity noise, yaw-rate noise, rows (0/1)
    "mj",  # qpos, qvel, xmat of the MjData
    "count",  # (S,) the suite's listed pairs per pair-sensor slot (filled by its tick)
    "offsets",  # (7,) int64 where each block's next rows go (the truth's last)
    "kept",  # (7,) int64 each stream's rows of the last tick (1 pose per robot: the truth)
    "room",  # (7,) int64 the most rows a stream writes in a tick
    "blocks",  # the six streams' row blocks, in SHIPPED order (set_blocks)
    "pose_idx",  # (N, 7) the qpos addresses of the robots' poses x y z qw qx qy qz
    "truth",  # (T, N, 7) the block of the true poses, one per tick (set_blocks)
    "begun",  # (7,) int64 where each stream's rows of the last tick begin (the truth last)
    "state",  # (2,) int64: the wheel encoders read before (0/1), a block nearly full (0/1)
    "period",  # the sensing period [s]: the quadrotors' integration step after tick 0
]
structref.define_proxy(TickPack, TickPackType, _FIELDS)


@njit(cache=True)
def tick_pack(pairs, slots, rng, wheel_int, wheel_state, wheel_params, quad_int, quad_state,
              quad_params, mj, count, offsets, kept, room, blocks, pose_idx, truth, begun, state,
              period):  # fmt: skip
    """The :class:`TickPack` of these arguments (see :data:`_FIELDS`); compiled and cached,
    so that building one costs no compilation."""
    return TickPack(
        pairs, slots, rng, wheel_int, wheel_state, wheel_params, quad_int, quad_state,
        quad_params, mj, count, offsets, kept, room, blocks, pose_idx, truth, begun, state,
        period,
    )  # fmt: skip


@njit(cache=True)
def set_blocks(pack, blocks, truth):
    """Replace the pack's blocks (when one is full: every few dozen ticks). The blocks live in
    the pack because record arrays are slow arguments: numba's dispatcher types each in
    Python, about 0.5 us apiece per call."""
    pack.blocks = blocks
    pack.truth = truth


@njit(cache=True, error_model="numpy")
def tick_rows(pack, tick, time):
    """One tick's rows of the shipped sensors, and the robots' true poses, into the pack's
    blocks: each stream's at its block's offset (``pack.begun``), which advances by its rows
    (``pack.kept``).

    The world's event loop calls this inside its compiled call, right after the tick's
    geometry and line of sight; :meth:`TickRows.rows` from Python otherwise.

    Parameters
    ----------
    pack : TickPack
        The fixed arguments, the blocks and their offsets. Its ``state`` says afterwards
        whether a block has less room left than a tick may need (then the caller starts a
        new one before the next tick, :meth:`TickRows.collect`).
    tick : int
        The tick written to the rows.
    time : float
        Its time [s].
    """
    b0, b1, b2, b3, b4, b5 = pack.blocks
    pairs, slots, count, offsets, kept = pack.pairs, pack.slots, pack.count, pack.offsets, pack.kept
    started, quad_dt = pack.state[0] > 0, pack.period if tick > 0 else 0.0
    kept[0] = _pair_rows(pairs[0], slots[0], True, b0, offsets[0], tick, time, count)
    kept[1] = _pair_rows(pairs[1], slots[1], False, b1, offsets[1], tick, time, count)
    kept[2] = _pair_rows(pairs[2], slots[2], True, b2, offsets[2], tick, time, count)
    kept[3] = _wheel(pack, b3, offsets[3], tick, started)
    kept[4] = _quad(pack, b4, offsets[4], tick, quad_dt)
    kept[5] = _pair_rows(pairs[3], slots[3], False, b5, offsets[5], tick, time, count)
    kept[6] = _poses(pack.mj[0], pack.pose_idx, pack.truth, offsets[6])
    full = False
    sizes = (len(b0), len(b1), len(b2), len(b3), len(b4), len(b5), len(pack.truth))
    for s in range(7):
        pack.begun[s] = offsets[s]
        offsets[s] += kept[s]
        full |= sizes[s] - offsets[s] < pack.room[s]
    pack.state[0], pack.state[1] = 1, 1 if full else 0


@njit(cache=True)
def _poses(qpos, pose_idx, truth, at):
    """The robots' poses ``qpos[pose_idx]`` into ``truth[at]`` (none where the block has no
    room: a pack without robots); how many ticks (1 or 0)."""
    if at >= truth.shape[0]:
        return 0
    for i in range(pose_idx.shape[0]):
        for c in range(7):
            truth[at, i, c] = qpos[pose_idx[i, c]]
    return 1


@njit(cache=True, error_model="numpy", inline="always")
def _pair_rows(rows_pack, slot, angle, block, at, tick, time, count):
    """A pair sensor's rows at ``block[at:]`` (none where ``slot`` < 0); how many."""
    if slot < 0:
        return 0
    rows = block[at:]
    if angle:
        return packed_angle_rows(rows_pack, rows, tick, time, count[slot])
    return packed_distance_rows(rows_pack, rows, tick, time, count[slot])


@njit(cache=True, error_model="numpy")
def _wheel(pack, block, at, tick, started):
    """:meth:`WheelOdometry.measure`: the encoders' noise walk (one standard normal per
    wheel), their reading, dead reckoning after the first, the rows at ``block[at:]`` (none
    when the stream is disabled or there are no e-pucks); how many."""
    index, robots = pack.wheel_int
    noise, ticks, pose, radius = pack.wheel_state
    tpr, rad_per_tick, std, rows_on = pack.wheel_params
    n = robots.shape[0]
    if n == 0:
        return 0
    if std > 0:
        z = pack.rng.standard_normal(2 * n)
        for k in range(n):
            noise[k, 0] += std * z[2 * k]
            noise[k, 1] += std * z[2 * k + 1]
    now = np.empty_like(ticks)
    _encoder_ticks(pack.mj[0], index, tpr, noise, now)
    if started:
        _dead_reckon(now - ticks, rad_per_tick, radius, pose)
    ticks[:] = now
    m = n if rows_on > 0 else 0
    _wheel_rows(block[at : at + m], tick, robots, ticks, pose)
    return m


@njit(cache=True, error_model="numpy")
def _quad(pack, block, at, tick, dt):
    """:meth:`QuadOdometry.measure`: after the first tick, one draw of 7 standard normals
    per quadrotor and the integration; the rows at ``block[at:]`` (none when the stream is
    disabled or there are no quadrotors); how many."""
    adr, body, robots = pack.quad_int
    bias, pose = pack.quad_state
    walk, sv, sw, rows_on = pack.quad_params
    n = robots.shape[0]
    if n == 0:
        return 0
    m = n if rows_on > 0 else 0
    out = block[at : at + m]
    if dt <= 0:
        _quad_rows(out, tick, robots, pose)
        return m
    z = pack.rng.standard_normal(7 * n)
    _, qvel, xmat = pack.mj
    _quad_tick(qvel, xmat, adr, body, z, walk * math.sqrt(dt), sv, sw, dt, bias, pose, tick,
               robots, out)  # fmt: skip
    return m


def fusable(sensors: dict[str, Any], packed: dict[Any, tuple]) -> bool:
    """Whether :func:`tick_rows` makes every sensor's rows: the registered sensors are
    exactly :data:`SHIPPED` in order (the classes themselves, no instance overrides of
    ``measure``), each enabled pair sensor with its packed kernel (``packed``: sensor ->
    ``(kernel, pack, dtype)``)."""
    found = list(sensors.values())
    if [type(s) for s in found] != list(SHIPPED):
        return False
    if any("measure" in vars(s) or "_advance" in vars(s) for s in found):
        return False
    pairs = [found[k] for k in _PAIR_STREAMS]
    return all(s in packed or not s.enabled for s in pairs)


class TickRows:
    """A suite's rows per tick by :func:`tick_rows`, in blocks (see the module docstring).

    Parameters
    ----------
    sensors : dict
        The suite's sensors by section (:func:`fusable`).
    packed : dict
        Enabled pair sensor -> ``(kernel, pack, dtype)`` of its rows.
    slots : dict
        Pair sensor -> its slot in the suite's listed counts.
    count : numpy.ndarray
        The suite's listed pairs per slot (the array its tick fills).
    data : mujoco.MjData
        The state the odometries read (its arrays are bound here).
    pair_rows : int
        The most rows a pair sensor lists in a tick.
    period : float
        The sensing period [s].
    pose_idx : numpy.ndarray
        (N, 7) the qpos addresses of the robots' poses (the truth of each tick).

    Attributes
    ----------
    pack : TickPack
        The argument of :func:`tick_rows` (for a caller that runs it, then :meth:`last`).
    offsets : numpy.ndarray
        (7,) where each block's next rows go (the streams', then the truth's): a caller that
        records the ticks notes them before and after, and slices :meth:`views`.
    names : list of str
        The streams, in block order.
    """

    def __init__(
        self,
        sensors: dict[str, Any],
        packed: dict,
        slots: dict,
        count: np.ndarray,
        data: Any,
        pair_rows: int,
        period: float,
        pose_idx: np.ndarray,
    ) -> None:
        found = list(sensors.values())
        self.names = [s.stream.name for s in found]
        self._dtypes = [s.stream.dtype() for s in found]
        self._wheel = found[_WHEEL]
        n = len(pose_idx)
        room = [pair_rows if s.enabled else 0 for s in found]
        room[_WHEEL] = len(found[_WHEEL].team.ground) if found[_WHEEL].enabled else 0
        room[_QUAD] = len(found[_QUAD].team.air) if found[_QUAD].enabled else 0
        self._room = np.array([*room, 1], np.int64)
        # A stream without rows gives its one read-only empty array (as the suite did).
        self._none = {}
        for s, sensor in enumerate(found):
            if room[s] == 0:
                none = sensor.empty()
                none.flags.writeable = False
                self._none[s] = none.view()  # not the owner: that could be made writeable
        self.offsets, self._kept, self._begun = (np.zeros(7, np.int64) for _ in range(3))
        self._state = np.array([int(self._wheel._started), 0], np.int64)
        self._n = n
        self._blocks = [self._block(s) for s in range(6)]
        self._views = [_read_only(b) for b in self._blocks]
        self._truth = self._truth_block()
        self._truth_view = _read_only(self._truth)
        pose_idx = np.ascontiguousarray(pose_idx, np.int64)
        self.pack = self._make_pack(found, packed, slots, count, data, period, pose_idx)

    def _make_pack(self, found, packed, slots, count, data, period, pose_idx) -> TickPack:
        pairs = [found[k] for k in _PAIR_STREAMS]
        some = next((packed[s][1] for s in pairs if s in packed), None)
        if some is None:  # no pair sensor enabled: any RowPack stands in, never read
            some = _stand_in(found[0].rng)
        row_packs = tuple(packed[s][1] if s in packed else some for s in pairs)
        slot = np.array([slots[s] if s in packed else -1 for s in pairs], np.int64)
        w, q = found[_WHEEL], found[_QUAD]
        wheel_int = (np.ascontiguousarray(w.team.wheel_qpos, np.int64), _robots(w.team.ground))
        wheel_state = (w.noise, w.ticks, w.pose, w.radius)
        wheel_params = (float(w.tpr), float(w._rad_per_tick), float(w.tick_noise_std),
                        float(w.enabled))  # fmt: skip
        quad_int = (q._qvel_adr, _robots(q.team.air_body), _robots(q.team.air))
        quad_params = (float(q.walk), float(q.sv), float(q.sw), float(q.enabled))
        mj = (data.qpos, data.qvel, data.xmat)
        return tick_pack(
            row_packs, slot, w.rng, wheel_int, wheel_state, wheel_params, quad_int,
            (q.bias, q.pose), quad_params, mj, count, self.offsets, self._kept, self._room,
            tuple(self._blocks), pose_idx, self._truth, self._begun, self._state, float(period),
        )  # fmt: skip

    def _block(self, s: int) -> np.ndarray:
        """A new block for stream ``s`` (its offset back to 0)."""
        dtype, room = self._dtypes[s], int(self._room[s])
        self.offsets[s] = 0
        return np.empty(
            max(_BLOCK_TICKS * room, _BLOCK_BYTES // dtype.itemsize) if room else 0, dtype
        )

    def _truth_block(self) -> np.ndarray:
        """A new block of true poses (its offset back to 0)."""
        self.offsets[6] = 0
        return np.empty((max(_BLOCK_TICKS, _BLOCK_BYTES // (56 * max(self._n, 1))), self._n, 7))

    def rows(self, tick: int, time: float) -> dict:
        """Make the tick's rows (:func:`tick_rows`) and :meth:`collect` them.

        Parameters
        ----------
        tick : int
            The tick.
        time : float
            Its time [s].
        """
        tick_rows(self.pack, tick, time)
        return self.collect()

    def collect(self) -> dict:
        """:meth:`last`, then new blocks where one is nearly full (:meth:`renew`)."""
        out = self.last()
        self.renew()
        return out

    def last(self) -> dict:
        """The rows :func:`tick_rows` made last, by stream name: read-only slices of the
        blocks."""
        self._wheel._started = True  # as the sensor's own measure leaves it
        begun, kept = self._begun.tolist(), self._kept.tolist()
        views, none = self._views, self._none
        out = {}
        for s, name in enumerate(self.names):
            if s in none:
                out[name] = none[s]
            else:
                a = begun[s]
                out[name] = views[s][a : a + kept[s]]
        return out

    def last_poses(self) -> np.ndarray:
        """(N, 7) the true poses of the tick :func:`tick_rows` made last (read-only)."""
        return self._truth_view[int(self._begun[6])]

    def views(self) -> list[np.ndarray]:
        """The blocks as they stand, read-only, per stream in block order, then the true
        poses (T, N, 7): the rows made between two notes of :attr:`offsets` are
        ``views()[s][before[s]:after[s]]`` (no block renewed in between)."""
        return [*self._views, self._truth_view]

    def renew(self) -> None:
        """New blocks for the streams (and the truth) whose block has less room left than a
        tick needs (the old blocks live on in their slices)."""
        if not self._state[1]:
            return
        for s, block in enumerate(self._blocks):
            if len(block) - self.offsets[s] < self._room[s]:
                self._blocks[s] = self._block(s)
                self._views[s] = _read_only(self._blocks[s])
        if len(self._truth) - self.offsets[6] < 1:
            self._truth = self._truth_block()
            self._truth_view = _read_only(self._truth)
        self._state[1] = 0
        set_blocks(self.pack, tuple(self._blocks), self._truth)


def null_pack(rng: np.random.Generator, data: Any) -> TickPack:
    """A :class:`TickPack` that makes no rows (no pair sensors, no robots): what the world's
    event loop holds where the suite's rows are not fused, so that the loop has one type.

    Parameters
    ----------
    rng : numpy.random.Generator
        A generator for its type (never drawn from).
    data : mujoco.MjData
        The state (its arrays, never read).
    """
    none = np.zeros(0, np.int64)
    pairs = (_stand_in(rng),) * 4
    empty = np.zeros((0, 2)), np.zeros((0, 2), np.int64), np.zeros((0, 3)), np.zeros((0, 2))
    blocks = tuple(np.empty(0, cls.stream.dtype()) for cls in SHIPPED)
    seven = [np.zeros(7, np.int64) for _ in range(4)]
    return tick_pack(
        pairs, np.full(4, -1, np.int64), rng, (np.zeros((0, 2), np.int64), none), empty,
        (0.0, 0.0, 0.0, 0.0), (none, none, none), (np.zeros((0, 3)), np.zeros((0, 4))),
        (0.0, 0.0, 0.0, 0.0), (data.qpos, data.qvel, data.xmat), none, seven[0], seven[1],
        seven[2], blocks, np.zeros((0, 7), np.int64), np.zeros((0, 0, 7)), seven[3],
        np.zeros(2, np.int64), 0.0,
    )  # fmt: skip


def _read_only(block: np.ndarray) -> np.ndarray:
    """``block`` read through a read-only buffer: its slices cannot be made writeable (numpy
    lets a view be made writeable again where the array that owns the memory is)."""
    flat = memoryview(block.reshape(-1).view(np.uint8)).toreadonly()
    return np.frombuffer(flat, block.dtype).reshape(block.shape)


def _robots(ids: Any) -> np.ndarray:
    return np.ascontiguousarray(ids, dtype=np.int64)


def _stand_in(rng: np.random.Generator) -> Any:
    """A RowPack of ``rng`` over empty arrays (its place is never read)."""
    empty = np.zeros(0, np.int64)
    return distance_pack(rng, empty, empty, 0, np.zeros((0, 0)), 0.0, 0.0, 0.0)
