"""The world's control and attitude events, each one compiled call on the MjData arrays.

Between two MuJoCo calls the simulator runs its periodic events (see :mod:`teamloc.sim.world`).
Each is one numba call that reads the robots' state from ``MjData.qpos``, ``qvel`` and
``xmat`` by index, runs the compiled arithmetic of the planners (:mod:`teamloc.sim.motion`)
and controllers (:mod:`teamloc.sim.control`) on their state arrays in place, and writes
``MjData.ctrl``:

* :func:`control_event`: the planners' goals and set-points (or the external commands),
  go-to-goal to wheel speeds, and the quadrotors' position loop; then, where an attitude event
  falls on the same step (at the default rates, every control event), that event too;
* :func:`attitude_event`: the quadrotors' attitude loop and motor mixer.

The planners' random draws stay in Python, with the motion generator: when a robot arrives
or gets stuck, :func:`control_event` stops after the planners' checks and returns ``True``;
the caller then lets the planners draw their new goals
(:meth:`~teamloc.sim.motion.GroundMotion.renew_goals`, then
:meth:`~teamloc.sim.motion.AirMotion.renew_targets`) and finishes the event with
:func:`control_finish`. The arithmetic and the draws are the same operations in the same order
as the planners' and controllers' own methods, so a run gives the same bytes either way.

The arguments are tuples built once per world (:func:`event_index`, the holders' ``state()``)
whose arrays are updated in place: an event makes no numpy arrays or other Python objects but
the call's own (its scratch arrays live inside the compiled code).
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.experimental import structref
from numba.extending import intrinsic

from teamloc.geometry import wrap_scalar
from teamloc.sim.control import _go_to_goal, attitude_loop, position_loop
from teamloc.sim.motion import advance_carrots, air_events, ground_update
from teamloc.sim.sensing import _analytic_tick
from teamloc.sim.sensors.fused import tick_rows

# go_to_goal's default arrival radius [m]: the one the planners' robots use.
GROUND_ARRIVE = 0.02


def event_index(team: Any, leaders: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the event kernels read and write each robot in the MjData arrays.

    Parameters
    ----------
    team : TeamIndex
        Where the team lives in the compiled model.
    leaders : numpy.ndarray
        (N_g,) team index of each e-puck's formation leader.

    Returns
    -------
    ground : numpy.ndarray
        (N_g, 4) int64 per e-puck: its root joint's ``qpos`` address, its leader's, and its
        left and right wheel actuators.
    air : numpy.ndarray
        (N_a, 7) int64 per quadrotor: its root joint's ``qpos`` and ``qvel`` addresses, its
        body, and its four motor actuators.
    """
    g, a = team.ground, team.air
    ground = np.column_stack([team.qpos[g], team.qpos[leaders], team.wheel_act])
    air = np.column_stack([team.qpos[a], team.qvel[a], team.air_body, team.motor_act])
    return (
        np.ascontiguousarray(ground.reshape(-1, 4), dtype=np.int64),
        np.ascontiguousarray(air.reshape(-1, 7), dtype=np.int64),
    )


@njit(cache=True)
def control_event(t, dt, wheels_on, air_on, attitude, mj, index, ground, air, quad, command):
    """One control event: planners, go-to-goal, quadrotor position loop; wheel ``ctrl``.

    Parameters
    ----------
    t : float
        Simulated time [s].
    dt : float
        Control period [s].
    wheels_on, air_on : bool
        Whether the e-pucks' wheel speeds, the quadrotors' set-points, are external commands
        (``command``) instead of the planners'.
    attitude : bool
        Whether the attitude event of the same step follows (:func:`attitude_event`).
    mj : tuple
        ``(qpos, qvel, ctrl, xmat)`` of the MjData.
    index : tuple
        :func:`event_index`.
    ground, air, quad : tuple
        ``state()`` of the ground planner, the air planner and the quadrotor controller.
    command : tuple
        ``(wheels, position, velocity, yaw)``: the external commands, (N_g, 2), (N_a, 3),
        (N_a, 3) and (N_a,).

    Returns
    -------
    bool
        ``True`` when a planner flagged a robot: the event stopped after the planners'
        checks, and the caller renews the planners' goals, then calls :func:`control_finish`.
    """
    xy, yaw, leader = _ground_poses(mj[0], index[0])
    pos, vel = _air_states(mj[0], mj[1], index[1])
    pending = False
    if not wheels_on and ground_update(t, xy, leader, ground):
        pending = True
    if not air_on and air_events(pos, air):
        pending = True
    if pending:
        return True
    _act(dt, wheels_on, air_on, xy, yaw, pos, vel, mj[2], index, ground, air, quad, command)
    if attitude:
        attitude_event(mj, index, quad)
    return False


@njit(cache=True)
def control_finish(dt, wheels_on, air_on, attitude, mj, index, ground, air, quad, command):
    """The rest of a control event that :func:`control_event` left to the planners' draws
    (same arguments, but the time)."""
    xy, yaw, _ = _ground_poses(mj[0], index[0])
    pos, vel = _air_states(mj[0], mj[1], index[1])
    _act(dt, wheels_on, air_on, xy, yaw, pos, vel, mj[2], index, ground, air, quad, command)
    if attitude:
        attitude_event(mj, index, quad)


@njit(cache=True)
def attitude_event(mj, index, quad):
    """One attitude event: the quadrotors' attitude loop and mixer; motor ``ctrl``.

    Parameters
    ----------
    mj : tuple
        ``(qpos, qvel, ctrl, xmat)`` of the MjData.
    index : tuple
        :func:`event_index`.
    quad : tuple
        The quadrotor controller's ``state()``.
    """
    _, qvel, ctrl, xmat = mj
    air = index[1]
    n = air.shape[0]
    rot = np.empty((n, 3, 3))
    omega = np.empty((n, 3))
    for q in range(n):
        body = air[q, 2]
        for a in range(3):
            for b in range(3):
                rot[q, a, b] = xmat[body, 3 * a + b]
            omega[q, a] = qvel[air[q, 1] + 3 + a]  # body-frame rates
    motors = np.empty((n, 4))
    attitude_loop(rot, omega, quad, motors)
    for q in range(n):
        for k in range(4):
            ctrl[air[q, 3 + k]] = motors[q, k]


@njit(cache=True)
def _ground_poses(qpos, ground):
    """The e-pucks' planar positions and headings, and their leaders' planar poses (as
    :meth:`teamloc.sim.world.World.planar_poses` computes them)."""
    n = ground.shape[0]
    xy = np.empty((n, 2))
    yaw = np.empty(n)
    leader = np.empty((n, 3))
    for k in range(n):
        a, b = ground[k, 0], ground[k, 1]
        xy[k, 0], xy[k, 1], yaw[k] = qpos[a], qpos[a + 1], _yaw(qpos, a)
        leader[k, 0], leader[k, 1], leader[k, 2] = qpos[b], qpos[b + 1], _yaw(qpos, b)
    return xy, yaw, leader


@njit(cache=True)
def _yaw(qpos, adr):
    """:func:`teamloc.geometry.yaw_of` of the free joint at ``qpos[adr]``."""
    w, x, y, z = qpos[adr + 3], qpos[adr + 4], qpos[adr + 5], qpos[adr + 6]
    return wrap_scalar(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


@njit(cache=True)
def _air_states(qpos, qvel, air):
    """The quadrotors' world positions and velocities."""
    n = air.shape[0]
    pos = np.empty((n, 3))
    vel = np.empty((n, 3))
    for q in range(n):
        for a in range(3):
            pos[q, a] = qpos[air[q, 0] + a]
            vel[q, a] = qvel[air[q, 1] + a]
    return pos, vel


@njit(cache=True)
def _act(dt, wheels_on, air_on, xy, yaw, pos, vel, ctrl, index, ground, air, quad, command):
    """Wheel speeds to ``ctrl``, and the quadrotors' position loop, from the goals and
    set-points as they stand."""
    wheels, position, velocity, heading = command
    ground_index = index[0]
    n = ground_index.shape[0]
    if not wheels_on:
        goal, final, speed = ground[2], ground[3], ground[7]
        wheels = np.empty((n, 2))
        _go_to_goal(xy, yaw, goal, speed, final, GROUND_ARRIVE, wheels)
    for k in range(n):
        ctrl[ground_index[k, 2]] = wheels[k, 0]
        ctrl[ground_index[k, 3]] = wheels[k, 1]
    if not air_on:
        velocity = np.empty(pos.shape)
        advance_carrots(dt, air, velocity)
        position, heading = air[4], air[6]
    position_loop(pos, vel, position, velocity, heading, dt, quad)


# --- the event loop ------------------------------------------------------------------------
# Why advance returned: the target step reached, a sensing tick due, planners' draws due, or
# (with the ticks recorded in the loop) a block of rows nearly full (NONE: the events of a step
# are done, the loop goes on).
DONE, SENSE, DRAW, FULL, NONE = 0, 1, 2, 3, -1


def mj_step_address(name: str = "mj_step") -> int:
    """The address of MuJoCo's C ``mj_step(const mjModel*, mjData*)``, or of another function
    of that signature (``"mj_kinematics"``), in the library the ``mujoco`` bindings loaded
    (the same code ``mujoco.mj_step`` runs).

    Parameters
    ----------
    name : str
        The C function.

    Returns
    -------
    int
        The function's address, for :func:`advance`.
    """
    lib = ctypes.CDLL(_libmujoco())
    return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value


def _libmujoco() -> str:
    """Path of the MuJoCo shared library shipped with the bindings."""
    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    found += sorted(folder.glob("mujoco*.dll"))
    if not found:
        raise ImportError(f"no MuJoCo shared library in {folder}")
    return str(found[0])


@intrinsic
def _c_mj_call(typingctx, fn, model, data):
    """Call the C function ``void f(const mjModel*, mjData*)`` at address ``fn``
    (``mj_step``, ``mj_kinematics``) on the model and data at the addresses ``model`` and
    ``data`` (all int64): the address comes at run time, so the kernels that call it stay in
    numba's on-disk cache (a ctypes function would not)."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def advance(k, target, tick, skip, clock, flags, step, mj, index, ground, air, quad, command):
    """Run events and physics from physics step ``k`` towards ``target`` in one call, until
    the target is reached or Python has work at step ``k``.

    The loop of :meth:`teamloc.sim.world.World._advance_to` compiled: at each event step the
    control event (with the attitude event of the same step) or an attitude event, then
    MuJoCo's ``mj_step`` (its C function, once per physics step, as ``mujoco.mj_step(m, d,
    n)`` calls it) up to the next event step. MuJoCo's warnings are counted in
    ``MjData.warning`` as with the bindings; a MuJoCo *error* inside the loop (a fatal
    ``mju_error``, which the bindings turn into a Python exception) would end the process
    with MuJoCo's message instead.

    Parameters
    ----------
    k, target : int
        The current physics step and the one to stop at (events at ``target`` not run).
    tick : int
        The next sensing tick's index: a tick is due at ``k`` when ``k`` is a multiple of the
        sensing period and ``tick == k // period``.
    skip : bool
        Whether the events at ``k`` are done already (only physics from ``k`` on).
    clock : tuple
        ``(physics_dt, control_period, steps_per_sense, steps_per_control,
        steps_per_attitude, has_air)``.
    flags : tuple
        ``(wheels_on, air_on)``: whether external commands replace the planners.
    step : tuple
        ``(mj_step address, mjModel address, mjData address)``.
    mj, index, ground, air, quad, command : tuple
        As for :func:`control_event`.

    Returns
    -------
    k : int
        The step reached.
    why : int
        :data:`DONE` (``k == target``); :data:`SENSE` (a tick is due at ``k``, before its
        events: sense, then call again); :data:`DRAW` (the control event at ``k`` flagged a
        robot: the planners draw, :func:`control_finish` ends the event, then call again with
        ``skip``).
    """
    while k < target:
        why = (
            NONE if skip else _events(k, tick, clock, flags, mj, index, ground, air, quad, command)
        )
        if why != NONE:
            return k, why
        skip = False
        k = _physics(k, target, clock, step)
    return k, DONE


@njit(cache=True)
def advance_sensing(
    k, target, tick, skip, clock, flags, step, sense, mj, index, ground, air, quad, command
):
    """:func:`advance`, which at a due sensing tick also runs the compiled part of the tick:
    ``mj_kinematics``, the sensing kernel (pair geometry, reach, line of sight, listing) and,
    with the shipped sensors, their rows and the true poses
    (:func:`teamloc.sim.sensors.fused.tick_rows`).

    With the rows made here the tick is done: the loop goes on (the tick's events next) and
    Python records the ticks' rows from their blocks after the call; it returns early,
    :data:`FULL`, where a block is nearly full. Otherwise it returns :data:`SENSE` before the
    tick's events, and Python makes the rows
    (:meth:`teamloc.sim.sensing.Sensors.measure` with ``prepared``). A tick due at
    ``target`` itself (the environments' step ends on one) is run so too, at ``k == target``:
    the events at ``target`` stay for the next call, which runs them after the tick, as they
    would have been.

    Parameters
    ----------
    sense : tuple
        ``(mj_kinematics address, kernel arguments, rows pack, fused)``: the arguments of the
        sensing kernel, the pack of :func:`teamloc.sim.sensors.fused.tick_rows` and whether
        to call it after the kernel (:meth:`teamloc.sim.sensing.Sensors.compiled_tick`).
    k, target, tick, skip, clock, flags, step, mj, index, ground, air, quad, command
        As for :func:`advance`.

    Returns
    -------
    k, why : int
        As for :func:`advance`, and :data:`FULL`.
    tick : int
        The next tick's index (after the ticks the loop recorded).
    """
    fused, state = sense[3], sense[2].state
    while k < target:
        why = (
            NONE if skip else _events(k, tick, clock, flags, mj, index, ground, air, quad, command)
        )
        if why == SENSE:
            _sensing_tick(k, tick, clock[0], step, sense)
            if fused:
                tick += 1
                if state[1]:
                    return k, FULL, tick
                continue  # the tick's events next
        if why != NONE:
            return k, why, tick
        skip = False
        k = _physics(k, target, clock, step)
    ks = clock[2]
    if k % ks == 0 and tick == k // ks:
        _sensing_tick(k, tick, clock[0], step, sense)
        if not fused:
            return k, SENSE, tick
        tick += 1
    return k, DONE, tick


@njit(cache=True)
def _sensing_tick(k, tick, dt, step, sense):
    """The compiled part of sensing tick ``tick`` at step ``k`` (``dt``: the physics step):
    ``mj_kinematics``, the sensing kernel, and where the rows are fused the rows."""
    kinematics, tick_args, rows, fused = sense
    _c_mj_call(kinematics, step[1], step[2])
    _analytic_tick(*tick_args)
    if fused:
        tick_rows(rows, tick, k * dt)  # the tick's time as World.time computes it


# --- the loop's arguments, packed ----------------------------------------------------------
@structref.register
class LoopType(types.StructRef):
    """The numba type of :class:`Loop` (its fields' types as given, literals widened)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class Loop(structref.StructRefProxy):
    """The event loop's fixed arguments as one compiled record (:func:`pack_loop`).

    A call of :func:`advance` unboxes every array of its argument tuples (about 90 with the
    sensing tick's): some 12 us per call, as much as the events it runs between two ticks.
    :func:`advance_packed` unboxes this one record instead.
    """


structref.define_proxy(
    Loop, LoopType, ["clock", "step", "sense", "mj", "index", "ground", "air", "quad", "command"]
)


@njit(cache=True)
def pack_loop(clock, step, sense, mj, index, ground, air, quad, command):
    """The :class:`Loop` of these arguments (as for :func:`advance_sensing`; ``sense`` is
    ``(0, ())`` where the loop runs no sensing tick). Compiled and cached, so that building
    one costs no compilation (the proxy's own constructor is compiled in every process)."""
    return Loop(clock, step, sense, mj, index, ground, air, quad, command)


@njit(cache=True)
def advance_packed(k, target, tick, skip, wheels_on, air_on, loop):
    """:func:`advance` with the fixed arguments of a :class:`Loop` (``wheels_on``,
    ``air_on``: the ``flags``); returns ``(k, why, tick)`` as :func:`advance_sensing` does."""
    flags = (wheels_on, air_on)
    args = (loop.mj, loop.index, loop.ground, loop.air, loop.quad, loop.command)
    k, why = advance(k, target, tick, skip, loop.clock, flags, loop.step, *args)
    return k, why, tick


@njit(cache=True)
def advance_sensing_packed(k, target, tick, skip, wheels_on, air_on, loop):
    """:func:`advance_sensing` with the fixed arguments of a :class:`Loop`."""
    flags = (wheels_on, air_on)
    args = (loop.mj, loop.index, loop.ground, loop.air, loop.quad, loop.command)
    return advance_sensing(k, target, tick, skip, loop.clock, flags, loop.step, loop.sense, *args)


@njit(cache=True)
def _events(k, tick, clock, flags, mj, index, ground, air, quad, command):
    """The work at step ``k``: :data:`SENSE` (a tick is due, before the events), else the
    control or attitude event falling on it; :data:`DRAW` when the control event waits for
    the planners' draws, :data:`NONE` when the events are done."""
    dt, period, ks, kc, ka, has_air = clock
    if k % ks == 0 and tick == k // ks:
        return SENSE
    attitude = has_air and k % ka == 0
    if k % kc == 0:
        args = (mj, index, ground, air, quad, command)
        if control_event(k * dt, period, flags[0], flags[1], attitude, *args):
            return DRAW
    elif attitude:
        attitude_event(mj, index, quad)
    return NONE


@njit(cache=True, inline="always")
def _physics(k, target, clock, step):
    """MuJoCo's steps from ``k`` to the next event step (or ``target``); returns that step."""
    _, _, ks, kc, ka, has_air = clock
    nxt = min(target, (k // ks + 1) * ks, (k // kc + 1) * kc)
    if has_air:
        nxt = min(nxt, (k // ka + 1) * ka)
    fn, model, data = step
    for _ in range(nxt - k):
        _c_mj_call(fn, model, data)
    return nxt
