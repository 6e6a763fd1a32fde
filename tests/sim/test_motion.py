"""Motion planners: free points, waypoints in order, random waypoints renewed when stuck,
formation goals, quadrotor take-off and carrots."""

import numpy as np
import pytest

from teamloc.models.scene import ArenaLayout
from teamloc.sim.motion import CLIMB_RATE, STUCK_WINDOW, AirMotion, GroundMotion, free_points
from teamloc.sim.scenario import load_scenario
from teamloc.sim.world import World

LAYOUT = ArenaLayout(
    size=np.array([4.0, 4.0]),
    walls=np.array([[-1.0, 1.0, 1.0, 1.0]]),
    pillars=np.array([[0.5, -0.5, 0.3]]),
)


def robots(*groups):
    sc = load_scenario({"arena": {"kind": "open", "size": [4.0, 4.0]}, "robots": list(groups)})
    return sc.robots


def test_free_points_keep_their_clearance():
    p = free_points(np.random.default_rng(0), LAYOUT, 500, 0.15)
    assert p.shape == (500, 2) and np.all(np.abs(p) <= 2.0 - 0.15)
    assert np.all(np.hypot(p[:, 0] - 0.5, p[:, 1] + 0.5) > 0.45)
    near_wall = (np.abs(p[:, 0]) <= 1.0) & (np.abs(p[:, 1] - 1.0) <= 0.15)
    assert not near_wall.any()
    again = free_points(np.random.default_rng(0), LAYOUT, 500, 0.15)
    np.testing.assert_array_equal(p, again)


def walk(motion, xy, steps, step=0.01, dt=0.02):
    """Move straight towards each goal by ``step`` per period; the goals seen in order."""
    goals = []
    for k in range(steps):
        goal, _ = motion.goals(k * dt, xy, np.zeros(len(xy)), np.zeros((len(xy), 3)))
        if not goals or not np.array_equal(goals[-1], goal[0]):
            goals.append(goal[0].copy())
        d = goal - xy
        dist = np.linalg.norm(d, axis=1, keepdims=True)
        xy = xy + d / np.maximum(dist, 1e-12) * np.minimum(dist, step)
    return goals, xy


def test_waypoints_visited_in_order_then_stop_without_loop():
    wps = [[0.5, 0.0], [0.5, 0.5], [-0.5, 0.5]]
    r = robots(
        {
            "kind": "epuck",
            "poses": [[0, 0, 0]],
            "motion": "waypoints",
            "waypoints": wps,
            "loop": False,
        }
    )
    m = GroundMotion(r, LAYOUT, np.random.default_rng(0))
    goals, xy = walk(m, np.zeros((1, 2)), 400)
    np.testing.assert_array_equal(np.array(goals), wps)
    assert m.done[0] and np.hypot(*(xy[0] - wps[-1])) < 0.03


def test_waypoints_loop():
    wps = [[0.3, 0.0], [0.0, 0.3]]
    r = robots({"kind": "epuck", "poses": [[0, 0, 0]], "motion": "waypoints", "waypoints": wps})
    goals, _ = walk(GroundMotion(r, LAYOUT, np.random.default_rng(0)), np.zeros((1, 2)), 300)
    np.testing.assert_array_equal(np.array(goals[:4]), wps + wps)


def test_a_stuck_random_walker_gets_a_new_goal():
    r = robots({"kind": "epuck", "poses": [[0, 0, 0]], "motion": "random_waypoints"})
    m = GroundMotion(r, LAYOUT, np.random.default_rng(1))
    xy = np.zeros((1, 2))
    first = m.goals(0.0, xy, np.zeros(1), np.zeros((1, 3)))[0].copy()
    assert np.array_equal(m.goals(STUCK_WINDOW - 0.1, xy, np.zeros(1), np.zeros((1, 3)))[0], first)
    renewed = m.goals(STUCK_WINDOW + 0.1, xy, np.zeros(1), np.zeros((1, 3)))[0]
    assert not np.array_equal(renewed, first)


def test_formation_goal_is_the_offset_in_the_leaders_frame_and_static_stays():
    r = robots(
        {"kind": "epuck", "poses": [[0, 0, 0]]},
        {
            "kind": "epuck",
            "poses": [[-0.5, 0.5, 0]],
            "motion": "formation",
            "leader": 0,
            "offsets": [[-0.3, 0.2]],
        },
    )
    m = GroundMotion(r, LAYOUT, np.random.default_rng(0))
    xy = np.array([[0.1, 0.2], [-0.5, 0.5]])
    leader = np.array([[9.0, 9.0, 0.0], [1.0, 2.0, np.pi / 2]])
    goal, final = m.goals(0.0, xy, np.zeros(2), leader)
    np.testing.assert_allclose(goal[1], [1.0 - 0.2, 2.0 - 0.3])
    assert final[1] == pytest.approx(np.pi / 2) and np.isnan(final[0])
    np.testing.assert_array_equal(goal[0], xy[0])


def test_quadrotor_climbs_then_carries_the_set_point_through_its_waypoints():
    wps = [[1.0, 0.0], [1.0, 1.0, 1.5]]
    r = robots(
        {
            "kind": "quadrotor",
            "poses": [[0, 0, 0]],
            "altitude": 1.0,
            "motion": "waypoints",
            "waypoints": wps,
            "loop": False,
            "speed": 0.5,
        },
    )
    m = AirMotion(r, LAYOUT, np.random.default_rng(0))
    dt, pos, refs = 0.02, np.zeros((1, 3)), []
    ref, vel, yaw = m.setpoints(dt, pos)
    assert vel[0].tolist() == [0.0, 0.0, CLIMB_RATE] and ref[0, 2] == pytest.approx(CLIMB_RATE * dt)
    for _ in range(600):
        ref, vel, yaw = m.setpoints(dt, pos)
        pos = ref.copy()  # perfect tracking
        refs.append(ref[0].copy())
    refs = np.array(refs)
    hit = [
        np.argmin(np.linalg.norm(refs - p, axis=1))
        for p in ([0, 0, 1.0], [1.0, 0, 1.0], [1.0, 1.0, 1.5])
    ]
    assert hit == sorted(hit)
    np.testing.assert_allclose(refs[-1], [1.0, 1.0, 1.5], atol=1e-9)
    speed = np.linalg.norm(np.diff(refs[hit[1] : hit[2]], axis=0), axis=1) / dt
    assert speed.max() == pytest.approx(0.5, rel=1e-6)


def test_an_epuck_in_the_simulator_visits_its_waypoints_in_order():
    wps = [[0.6, 0.0], [0.6, 0.6], [0.0, 0.6]]
    sc = {
        "seed": 2,
        "duration": 25.0,
        "arena": {"kind": "open"},
        "robots": [
            {
                "kind": "epuck",
                "poses": [[0, 0, 0]],
                "motion": "waypoints",
                "waypoints": wps,
                "loop": False,
            }
        ],
    }
    rec = World(sc).run()
    xy = rec.truth[:, 0, :2]
    d = np.array([np.linalg.norm(xy - w, axis=1) for w in wps])
    assert d.min(axis=1).max() < 0.035
    assert list(np.argmin(d, axis=1)) == sorted(np.argmin(d, axis=1))
    assert d[-1, -1] < 0.035  # stopped at the last one
