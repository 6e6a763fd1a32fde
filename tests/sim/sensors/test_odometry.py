"""Wheel odometry: encoder ticks from the joint angles, dead reckoning against the truth,
calibration and tick noise, and rows only when enabled."""

import copy
from types import SimpleNamespace

import numpy as np
import pytest

from teamloc.sim.sensors.odometry import (
    OdometrySettings,
    WheelOdometry,
    final_drift,
    odometry_errors,
    odometry_high,
    odometry_in_world,
)
from teamloc.sim.world import World


def one_epuck(duration=10.0, sensors=None, **extra):
    return {
        "seed": 1,
        "duration": duration,
        "arena": {"kind": "open", "size": [6.0, 6.0]},
        "robots": [{"kind": "epuck", "count": 1, "poses": [[0.0, 0.0, 0.3]], **extra}],
        "sensors": sensors or {},
    }


def drive(world, wheels, periods):
    world.command(wheels=np.array([wheels], dtype=float))
    world.step(periods)


def test_encoder_ticks_match_joint_angles():
    w = World(one_epuck())
    drive(w, (2.0, 5.0), 60)
    angles = w.data.qpos[w.team.wheel_qpos[0]]
    expected = np.floor(angles * 1000 / (2 * np.pi)).astype(int)
    np.testing.assert_array_equal(w.wheels.read_ticks(w.data)[0], expected)
    last = w.recording().odometry[-1]
    assert (last["left_ticks"], last["right_ticks"]) == tuple(w.wheels.ticks[0])


def test_dead_reckoning_on_a_10s_path_within_bound():
    """Waypoint path with turns: dead reckoning within 2 cm and 1 deg after 10 s."""
    sc = one_epuck(motion="waypoints", loop=True, waypoints=[[0.5, 0.0], [0.5, 0.5], [0.0, 0.4]])
    rec = World(sc).run()
    pos, head = odometry_errors(rec)
    assert np.hypot(*(rec.truth[-1, 0, :2] - rec.truth[0, 0, :2])) > 0.2  # it did move
    assert pos.max() < 0.02
    assert np.rad2deg(np.abs(head)).max() < 1.0
    world = odometry_in_world(rec)
    np.testing.assert_allclose(world["x"][0], rec.truth[0, 0, 0], atol=1e-12)
    assert final_drift(rec).shape == (1,)


def test_calibration_error_and_tick_noise_make_it_drift():
    path = {"motion": "waypoints", "loop": True, "waypoints": [[0.5, 0.0], [0.5, 0.5]]}
    clean = final_drift(World(one_epuck(**path)).run())[0]
    bad_radius = {"odometry": {"radius_error_std": 0.05}}
    assert final_drift(World(one_epuck(sensors=bad_radius, **path)).run())[0] > 5 * clean
    noisy = {"odometry": {"tick_noise_std": 3.0}}
    assert final_drift(World(one_epuck(sensors=noisy, **path)).run())[0] > 5 * clean


def test_disabled_writes_no_rows_but_keeps_reckoning():
    w = World(one_epuck(duration=2.0, sensors={"odometry": {"enabled": False}}))
    drive(w, (4.0, 4.0), 100)
    assert len(w.recording().odometry) == 0
    assert w.wheels.pose[0, 0] > 0.05  # the environments read the pose


def test_observation_bounds_follow_the_arena():
    class Layout:
        size, height = (3.0, 4.0), 2.0

    assert odometry_high(Layout) == pytest.approx(10.0)
    spec = WheelOdometry.observation(OdometrySettings(), Layout)
    assert spec.key == "odometry" and dict(spec.columns) == {"x": 0, "y": 1, "theta": 3}
    assert spec.high == (10.0, 10.0, 10.0, np.pi)


def test_compiled_tick_gives_the_bits_of_the_array_code():
    """Encoders, tick-noise walk and dead reckoning against the same steps as array code."""
    from teamloc.sim.sensors.odometry import _dead_reckon

    sc = one_epuck(sensors={"odometry": {"tick_noise_std": 2.0, "radius_error_std": 0.02}})
    w = World(sc)
    w.command(wheels=np.array([[2.0, 5.0]]))
    odo = w.wheels
    for _ in range(6):
        w.step(3)  # one tick of the world in between: both sides read the same joint angles
        ref_noise, ref_ticks, ref_pose = odo.noise.copy(), odo.ticks.copy(), odo.pose.copy()
        ref_rng = copy.deepcopy(odo.rng)
        rows = odo.measure(SimpleNamespace(data=w.data, tick=99))
        ref_noise += odo.tick_noise_std * ref_rng.standard_normal(ref_noise.shape)
        angle = w.data.qpos[w.team.wheel_qpos]
        ticks = np.floor(angle * odo.tpr / (2.0 * np.pi) + ref_noise).astype(np.int64)
        _dead_reckon(ticks - ref_ticks, 2.0 * np.pi / odo.tpr, odo.radius, ref_pose)
        assert odo.ticks.tobytes() == ticks.tobytes() and odo.pose.tobytes() == ref_pose.tobytes()
        expected = np.zeros(1, dtype=rows.dtype)
        expected["tick"], expected["robot"] = 99, w.team.ground
        expected["left_ticks"], expected["right_ticks"] = ticks[:, 0], ticks[:, 1]
        expected["x"], expected["y"], expected["theta"] = ref_pose.T
        assert rows.tobytes() == expected.tobytes()
