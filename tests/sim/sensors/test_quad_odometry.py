"""Quadrotor odometry: noise-free it follows the true motion in the start frame; the noise
terms make it drift; rows only for quadrotors."""

import copy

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


def reference_update(odo, data, dt):
    """The update as array code: three draws, then the integration (what the compiled tick
    must reproduce to the bit)."""
    from teamloc.sim.sensors.quad_odometry import _integrate_body_velocity

    team, n = odo.team, len(odo.team.air)
    odo.bias += odo.walk * np.sqrt(dt) * odo.rng.standard_normal((n, 3))
    noise = odo.sv * odo.rng.standard_normal((n, 3))
    rate_noise = odo.sw * odo.rng.standard_normal(n)
    _integrate_body_velocity(
        data.qvel[team.air_vel_idx],
        data.qvel[team.air_omega_idx],
        data.xmat[team.air_body],
        odo.bias + noise,
        rate_noise,
        dt,
        odo.pose,
    )


def test_one_draw_per_tick_gives_the_bits_of_three():
    sc = flight({"quad_odometry": {"velocity_bias_walk": 0.05}})
    sc["robots"][1]["count"] = 3
    sc["robots"][1]["poses"] = [[0.5, 0.2, 0.8], [-0.5, 0.2, 0.1], [0.0, -0.6, 2.0]]
    w = World(sc)
    w.step(40)
    for _ in range(5):
        w.step(3)  # ticks of the world in between: both sides start from its state
        ref = copy.deepcopy(w.quad_odo)
        w.quad_odo.update(w.data, 0.05)
        reference_update(ref, w.data, 0.05)
        assert w.quad_odo.pose.tobytes() == ref.pose.tobytes()
        assert w.quad_odo.bias.tobytes() == ref.bias.tobytes()
    assert w.quad_odo.rng.bit_generator.state == ref.rng.bit_generator.state
    rows = w.quad_odo.rows(7)
    assert rows["tick"].tolist() == [7] * 3 and rows["robot"].tolist() == w.team.air.tolist()
    np.testing.assert_array_equal(
        np.column_stack([rows[k] for k in ("x", "y", "z", "yaw")]), ref.pose
    )
