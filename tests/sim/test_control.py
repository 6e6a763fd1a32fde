"""Controllers: unicycle-to-wheel mapping, go-to-goal in closed loop, and the quadrotor's
motor mixer and cascade checked against the MuJoCo model's actuators."""

import mujoco
import numpy as np
import pytest

from teamloc.geometry import wrap_angle
from teamloc.models.scene import (
    EPUCK_MAX_WHEEL_SPEED,
    EPUCK_WHEEL_RADIUS,
    EPUCK_WHEEL_SEPARATION,
    QUAD_MASS,
    QUAD_MAX_THRUST,
    ArenaLayout,
    RobotPlacement,
    build_scene,
)
from teamloc.sim.control import GRAVITY, MIXER, QuadController, go_to_goal, unicycle_to_wheels


def unicycle_of(wheels):
    """(v, omega) of left/right wheel speeds (the inverse map, differential drive)."""
    left, right = wheels[..., 0] * EPUCK_WHEEL_RADIUS, wheels[..., 1] * EPUCK_WHEEL_RADIUS
    return 0.5 * (left + right), (right - left) / EPUCK_WHEEL_SEPARATION


def test_unicycle_to_wheels_inverts_the_drive_and_keeps_curvature_at_the_limit():
    v, w = np.array([0.05, 0.0, -0.03]), np.array([0.0, 1.0, 0.5])
    back = unicycle_of(unicycle_to_wheels(v, w))
    np.testing.assert_allclose(back[0], v, atol=1e-15)
    np.testing.assert_allclose(back[1], w, atol=1e-14)
    fast = unicycle_to_wheels(np.array([0.5]), np.array([2.0]))
    assert np.abs(fast).max() == pytest.approx(EPUCK_MAX_WHEEL_SPEED)
    fv, fw = unicycle_of(fast)
    assert fw[0] / fv[0] == pytest.approx(2.0 / 0.5)


def drive_kinematic(pose, goal, final=None, steps=2000, dt=0.02):
    """Integrate go_to_goal's commands with the ideal differential-drive kinematics."""
    pose = np.array(pose, dtype=float)
    for _ in range(steps):
        cmd = go_to_goal(pose[None, :2], pose[None, 2], np.array([goal]), 0.1, final)
        v, w = unicycle_of(cmd[0])
        pose += dt * np.array([v * np.cos(pose[2]), v * np.sin(pose[2]), w])
    return pose, cmd[0]


def test_go_to_goal_arrives_and_stops():
    pose, last = drive_kinematic([0.0, 0.0, 0.0], [0.6, 0.4])
    assert np.hypot(pose[0] - 0.6, pose[1] - 0.4) < 0.02
    np.testing.assert_array_equal(last, [0.0, 0.0])


def test_go_to_goal_behind_turns_on_the_spot_first():
    cmd = go_to_goal(np.zeros((1, 2)), np.zeros(1), np.array([[-1.0, 0.1]]), 0.1)
    v, w = unicycle_of(cmd[0])
    assert v == pytest.approx(0.0, abs=1e-15) and w > 0  # goal to the left-behind
    pose, _ = drive_kinematic([0.0, 0.0, 0.0], [-0.5, 0.05])
    assert np.hypot(pose[0] + 0.5, pose[1] - 0.05) < 0.02


def test_go_to_goal_turns_to_the_final_heading_on_arrival():
    pose, _ = drive_kinematic([0.0, 0.0, 0.0], [0.3, 0.0], final=np.array([np.pi / 2]))
    assert abs(wrap_angle(pose[2] - np.pi / 2)) < 0.01
    assert np.hypot(pose[0] - 0.3, pose[1]) < 0.02


@pytest.fixture(scope="module")
def quad_model():
    layout = ArenaLayout(size=np.array([2.0, 2.0]))
    model = build_scene(layout, [RobotPlacement("quadrotor", "q", (0.0, 0.0, 0.0))]).compile()
    return model, mujoco.MjData(model)


@pytest.mark.parametrize(
    "wrench",
    [
        (QUAD_MASS * GRAVITY, 0.0, 0.0, 0.0),
        (0.3, 1e-3, 0.0, 0.0),
        (0.3, 0.0, -1e-3, 0.0),
        (0.3, 0.0, 0.0, 5e-4),
        (0.35, 2e-4, -3e-4, 1e-4),
    ],
)
def test_mixer_thrusts_reproduce_collective_thrust_and_moments(quad_model, wrench):
    """Motor thrusts from MIXER, applied to the MuJoCo model's four actuators, give back the
    commanded collective thrust (body z) and body moments."""
    model, data = quad_model
    motors = MIXER @ np.array(wrench)
    assert np.all((motors >= 0) & (motors <= QUAD_MAX_THRUST))
    mujoco.mj_resetData(model, data)
    data.ctrl[:] = motors
    mujoco.mj_forward(model, data)
    # Free joint at the identity orientation: force and torque in world = body axes.
    f = data.qfrc_actuator[:6]
    np.testing.assert_allclose(f[:3], [0.0, 0.0, wrench[0]], atol=1e-12)
    np.testing.assert_allclose(f[3:5], wrench[1:3], atol=1e-12)
    # Yaw: the MJCF gear is km/kf rounded to 0.025127 m, the mixer uses 7.94e-12 / 3.16e-10
    # = 0.0251266 m (1.7e-5 apart; left as it is, recordings must not change).
    assert f[5] == pytest.approx(wrench[3], rel=2e-5, abs=1e-12)


def test_cascade_holds_a_hover():
    ctl = QuadController(2)
    ctl.armed[:] = [True, False]
    pos = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    ctl.position_step(pos, np.zeros((2, 3)), pos, np.zeros((2, 3)), np.zeros(2), 0.02)
    np.testing.assert_allclose(ctl.force[0], [0, 0, QUAD_MASS * GRAVITY])
    motors = ctl.attitude_step(np.stack([np.eye(3)] * 2), np.zeros((2, 3)))
    np.testing.assert_allclose(motors[0], QUAD_MASS * GRAVITY / 4)
    np.testing.assert_array_equal(motors[1], 0.0)  # not armed: motors off


def test_cascade_tilts_towards_a_set_point_within_the_tilt_limit():
    ctl = QuadController(1)
    ctl.armed[:] = True
    pos = np.array([[0.0, 0.0, 1.0]])
    ctl.position_step(pos, np.zeros((1, 3)), pos + [5.0, 0.0, 0.0], np.zeros((1, 3)), [0.0], 0.02)
    b3 = ctl.r_des[0][:, 2]
    assert b3[0] > 0  # body z leans towards +x
    assert np.arccos(b3[2]) == pytest.approx(ctl.g.max_tilt, rel=1e-6)
