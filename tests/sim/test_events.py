"""The compiled control and attitude events: the same commands, state and recording bytes as
the planners' and controllers' own methods called event by event, external commands copied,
and a copied world bound to its own MjData."""

import copy
import pickle
from types import MethodType

import numpy as np
import pytest

from teamloc.sim.control import go_to_goal
from teamloc.sim.events import event_index
from teamloc.sim.world import World

MIXED = {
    "seed": 11,
    "duration": 4.0,
    "arena": {"kind": "pillars", "size": [5.0, 5.0], "n_pillars": 2, "landmarks": [[0, 2.2]]},
    "robots": [
        {
            "kind": "epuck",
            "name": "lead",
            "poses": [[-1.5, -1.0, 0.0]],
            "motion": "waypoints",
            "waypoints": [[-1.3, -1.0], [-1.3, -0.8], [-1.5, -0.8]],
            "loop": False,
            "speed": 0.1,
        },
        {
            "kind": "epuck",
            "count": 2,
            "name": "fol",
            "poses": [[-1.9, -0.6, 0.0], [-1.9, -1.4, 0.0]],
            "motion": "formation",
            "leader": 0,
            "offsets": [[-0.4, 0.4], [-0.4, -0.4]],
        },
        {"kind": "epuck", "count": 5, "motion": "random_waypoints"},
        {"kind": "epuck", "count": 1, "motion": "static"},
        {"kind": "quadrotor", "count": 2, "motion": "random_waypoints", "altitude": 0.4},
        {"kind": "quadrotor", "count": 1, "motion": "hover", "altitude": 0.5},
        {"kind": "quadrotor", "count": 1, "motion": "static"},
        {
            "kind": "quadrotor",
            "count": 1,
            "motion": "waypoints",
            "altitude": 0.3,
            "speed": 0.8,
            "waypoints": [[1.0, 1.0, 0.4], [0.5, 0.5, 0.3]],
        },
    ],
    "sensors": {"odometry": {"tick_noise_std": 0.5, "radius_error_std": 0.01}},
}


def reference_control(world, attitude):
    """A control event through the planners' and controllers' methods, array by array, then
    the attitude event of the same step where there is one."""
    d, team = world.data, world.team
    dt = world.steps_per_control * world.scenario.physics_dt
    wheels, position, velocity, yaw = world._commands
    if world._wheels_commanded:
        cmd = wheels
    else:
        planar = world.planar_poses()
        mine = planar[team.ground]
        goal, final = world.ground.goals(world.time, mine[:, :2], mine[:, 2], planar[world.leaders])
        cmd = go_to_goal(mine[:, :2], mine[:, 2], goal, world.ground.speed, final)
    d.ctrl[team.wheel_act] = cmd
    pos, vel = d.qpos[team.air_pos_idx], d.qvel[team.air_vel_idx]
    if world._air_commanded:
        ref, vref, yaw_ref = position, velocity, yaw
    else:
        ref, vref, yaw_ref = world.air.setpoints(dt, pos)
    world.quad.position_step(pos, vel, ref, vref, yaw_ref, dt)
    if attitude:
        reference_attitude(world)


def reference_attitude(world):
    """An attitude event through :meth:`QuadController.attitude_step`."""
    d, team = world.data, world.team
    rot = d.xmat[team.air_body].reshape(-1, 3, 3)
    d.ctrl[team.motor_act] = world.quad.attitude_step(rot, d.qvel[team.air_omega_idx])


def with_reference_events(world):
    world._control = MethodType(reference_control, world)
    world._attitude = MethodType(reference_attitude, world)
    return world


def assert_same_bytes(a, b):
    arrays_a, arrays_b = a.arrays(), b.arrays()
    assert arrays_a.keys() == arrays_b.keys()
    for name, value in arrays_a.items():
        assert value.tobytes() == arrays_b[name].tobytes(), name


@pytest.mark.parametrize("physics_dt", [0.005, 0.002])
def test_compiled_events_record_the_bytes_of_the_reference_events(physics_dt):
    sc = {**MIXED, "physics_dt": physics_dt}
    compiled = World(sc)
    rec = compiled.run()
    reference = with_reference_events(World(sc))
    assert_same_bytes(rec, reference.run())
    # The planners did flag robots (arrivals, take-offs), so the draws were exercised.
    assert compiled.ground.index[0] > 0 and compiled.air.airborne.any()
    np.testing.assert_array_equal(compiled.air.target, reference.air.target)


def drive_with_commands(world):
    """Commands on and off as the environments give them; the poses after each period."""
    n_g, n_a = len(world.team.ground), len(world.team.air)
    out = []
    for k in range(60):
        if k == 10:
            world.command(wheels=np.tile([2.0, 3.0], (n_g, 1)))
        if k == 20:
            world.command(wheels=[1.0, -1.0], quad_position=world.poses()[world.team.air, :3] + 0.3)
        if k == 30:
            world.command(
                quad_position=np.full((n_a, 3), 0.5),
                quad_velocity=np.full((n_a, 3), 0.1),
                quad_yaw=np.full(n_a, 0.5),
            )
        if k == 45:
            world.command()
        world.step()
        out.append(world.poses().copy())
    return np.array(out)


def test_compiled_events_follow_external_commands_like_the_reference():
    compiled, reference = World(MIXED), with_reference_events(World(MIXED))
    np.testing.assert_array_equal(drive_with_commands(compiled), drive_with_commands(reference))
    assert_same_bytes(compiled.recording(), reference.recording())


def test_commands_are_copied():
    w = World(MIXED)
    wheels = np.full((len(w.team.ground), 2), 3.0)
    w.command(wheels=wheels)
    wheels[:] = -3.0
    w.step()
    np.testing.assert_array_equal(w.data.ctrl[w.team.wheel_act], 3.0)
    with pytest.raises(ValueError):
        w.command(wheels=np.zeros((3, 2)))


@pytest.mark.parametrize(
    "copy_world", [copy.deepcopy, lambda w: pickle.loads(pickle.dumps(w))], ids=["copy", "pickle"]
)
def test_a_copied_world_goes_on_like_the_original_on_its_own_data(copy_world):
    w = World(MIXED)
    w.step(40)
    w.spec = None  # MuJoCo cannot pickle an MjSpec (the environments leave it out likewise)
    twin = copy_world(w)
    qpos = twin._event_args[0][0]  # the kernels' view of qpos
    assert np.shares_memory(qpos, twin.data.qpos) and not np.shares_memory(qpos, w.data.qpos)
    w.step(60)
    twin.step(60)
    np.testing.assert_array_equal(twin.data.qpos, w.data.qpos)
    assert_same_bytes(twin.recording(), w.recording())


def test_event_index_lists_each_robot_in_the_mjdata_arrays():
    w = World(MIXED)
    team = w.team
    ground, air = event_index(team, w.leaders)
    assert ground.dtype == air.dtype == np.int64
    np.testing.assert_array_equal(ground[:, 0], team.qpos[team.ground])
    np.testing.assert_array_equal(ground[1:3, 1], team.qpos[0])  # the followers' leader
    np.testing.assert_array_equal(ground[:, 2:], team.wheel_act)
    np.testing.assert_array_equal(air[:, 1], team.qvel[team.air])
    np.testing.assert_array_equal(air[:, 2], team.air_body)
    np.testing.assert_array_equal(air[:, 3:], team.motor_act)


def stepwise(world):
    """The world on the Python event loop (its ``_control`` replaced on the instance)."""
    world._control = world._control
    return world


@pytest.mark.parametrize(
    ("physics_dt", "backend"),
    [(0.005, "analytic"), (0.0025, "analytic"), (0.002, "analytic"), (0.005, "mujoco")],
)
def test_the_compiled_loop_records_the_bytes_of_the_python_loop(physics_dt, backend):
    sc = {**MIXED, "physics_dt": physics_dt, "sensors": {**MIXED["sensors"]}}
    sc["sensors"]["line_of_sight_backend"] = backend
    compiled = World(sc)
    # The analytic tick runs inside the loop (mj_kinematics and the sensing kernel there).
    assert (compiled._sensing_in_loop() is not None) == (backend == "analytic")
    assert_same_bytes(compiled.run(), stepwise(World(sc)).run())
    assert compiled.ground.index[0] > 0  # the loop came back for the planners' draws


def test_the_compiled_loop_follows_external_commands_like_the_python_loop():
    compiled, python = World(MIXED), stepwise(World(MIXED))
    np.testing.assert_array_equal(drive_with_commands(compiled), drive_with_commands(python))
    assert_same_bytes(compiled.recording(), python.recording())


def test_the_rows_of_a_tick_are_read_only_and_recorded_as_they_were():
    w = World(MIXED)
    w.step(3)
    rows = w.last_measurement["bearings"]
    assert len(rows) and not rows.flags.writeable
    with pytest.raises(ValueError):
        rows["azimuth"] = 0.0
    rec = w.recording()
    assert rec.bearings[-len(rows) :].tobytes() == rows.tobytes()


def test_a_tick_due_where_a_step_ends_runs_inside_the_loop():
    sc = {**MIXED, "control_rate": 20.0, "sensing_rate": 20.0}
    w, python = World(sc), stepwise(World(sc))
    calls = []
    sense = w._sense
    w._sense = lambda prepared=False: calls.append(prepared) or sense(prepared)
    for world in (w, python):
        world.step(0)
        for _ in range(30):
            world.step(1)
    # Every tick ends a step and runs inside the loop, recorded from its blocks: no Python tick.
    assert calls == [] and w.tick == 31
    assert_same_bytes(w.recording(), python.recording())
