"""Quadrotor odometry: noise-free it follows the true motion in the start frame; the noise
terms make it drift; rows only for quadrotors."""

import numpy as np
import pytest

from teamloc.geometry import wrap_angle
from teamloc.sim.world import World


def flight(sensors=None):
    return {
        "seed": 3,
        "duration": 8.0,
        "arena": {"kind": "open"},
        "robots": [
            {"kind": "epuck", "count": 1, "poses": [[-1.0, -1.0, 0.0]]},
            {
                "kind": "quadrotor",
                "count": 1,
                "poses": [[0.5, 0.2, 0.8]],
                "altitude": 1.0,
                "motion": "waypoints",
                "waypoints": [[1.0, 1.0], [-0.5, 0.8, 1.4]],
            },
        ],
        "sensors": sensors or {},
    }


def in_start_frame(rec, q):
    yaw0 = rec.yaw()[0, q]
    d = rec.truth[:, q, :3] - rec.truth[0, q, :3]
    c, s = np.cos(yaw0), np.sin(yaw0)
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])


def test_noise_free_odometry_follows_the_truth():
    off = {"velocity_noise_std": 0.0, "yaw_rate_noise_std": 0.0, "velocity_bias_walk": 0.0}
    rec = World(flight({"quad_odometry": off})).run()
    q = rec.quad_odometry
    assert np.all(q["robot"] == 1) and len(q) == rec.n_ticks
    truth = in_start_frame(rec, 1)
    assert np.abs(truth).max() > 0.5  # it flew
    # Integrating velocities sampled at 20 Hz: centimetres over a 8 s flight.
    np.testing.assert_allclose(np.column_stack([q["x"], q["y"], q["z"]]), truth, atol=0.05)
    yaw = wrap_angle(rec.yaw()[:, 1] - rec.yaw()[0, 1])
    assert np.abs(wrap_angle(q["yaw"] - yaw)).max() < np.deg2rad(2)


def test_bias_walk_makes_it_drift():
    clean = World(flight({"quad_odometry": {"velocity_bias_walk": 0.0}})).run()
    walk = World(flight({"quad_odometry": {"velocity_bias_walk": 0.2}})).run()
    err = [
        np.linalg.norm(
            np.column_stack([r.quad_odometry[k] for k in "xyz"])[-1] - in_start_frame(r, 1)[-1]
        )
        for r in (clean, walk)
    ]
    assert err[1] > 3 * err[0]


def test_disabled_and_without_quadrotors_no_rows():
    assert len(World(flight({"quad_odometry": {"enabled": False}})).run().quad_odometry) == 0
    sc = flight()
    sc["robots"] = sc["robots"][:1]
    assert len(World(sc).run().quad_odometry) == 0
    with pytest.raises(KeyError):
        World(sc).sensors["sonar"]
