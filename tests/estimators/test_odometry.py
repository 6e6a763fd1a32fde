"""Odometry increment models."""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.estimators.odometry import (
    MotionNoise,
    between,
    compose,
    differential_drive_increments,
    track_increments,
    unicycle_increments,
)
from teamloc.geometry import integrate_unicycle, wrap_angle

R, B, TPR = 0.0205, 0.053, 1000


def test_compose_and_between_are_inverse():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 4))
    d = rng.normal(size=(50, 4))
    b = compose(a, d)
    np.testing.assert_allclose(
        between(a, b), np.column_stack([d[:, :3], wrap_angle(d[:, 3])]), atol=1e-12
    )
    np.testing.assert_allclose(compose(a, between(a, b)), b, atol=1e-12)


def test_wheel_increments_reproduce_the_simulators_dead_reckoning():
    """The simulator dead-reckons with the same midpoint model: composing the increments of its
    own encoder counts gives its own dead-reckoned pose, exactly."""
    from teamloc.sim import World

    sc = {
        "duration": 5.0,
        "robots": [{"kind": "epuck", "count": 2, "motion": "random_waypoints"}],
    }
    rec = World(sc).run()
    for r in range(2):
        o = rec.odometry[rec.odometry["robot"] == r]
        inc = differential_drive_increments(
            np.diff(o["left_ticks"].astype(int)), np.diff(o["right_ticks"].astype(int)),
            ticks_per_rev=TPR, wheel_radius=R, wheel_separation=B,
        )  # fmt: skip
        pose = np.zeros((1, 4))
        for d in inc.delta:
            pose = compose(pose, d[None])
        assert pose[0, 0] == pytest.approx(o["x"][-1], abs=1e-9)
        assert pose[0, 1] == pytest.approx(o["y"][-1], abs=1e-9)
        assert wrap_angle(pose[0, 3] - o["theta"][-1]) == pytest.approx(0, abs=1e-9)


def test_wheel_covariance_matches_monte_carlo():
    rng = np.random.default_rng(1)
    dl, dr = np.array([80]), np.array([120])
    inc = differential_drive_increments(
        dl, dr, ticks_per_rev=TPR, wheel_radius=R, wheel_separation=B, slip_per_m=1e-5
    )
    res = 2 * np.pi * R / TPR
    sl, sr = dl * res, dr * res
    var = res**2 / 6 + 1e-5 * np.abs(np.array([sl[0], sr[0]]))
    samples = []
    for _ in range(40000):
        el, er = rng.normal(0, np.sqrt(var))
        l, r_ = sl[0] + el, sr[0] + er
        ds, dth = 0.5 * (l + r_), (r_ - l) / B
        samples.append([ds * np.cos(dth / 2), ds * np.sin(dth / 2), dth])
    C = np.cov(np.array(samples).T)
    model = inc.covariance[0][np.ix_([0, 1, 3], [0, 1, 3])]
    model[1, 1] -= 1e-5 * 0.5 * (sl[0] + sr[0]) + 1e-12  # the sideways slip the model adds on top
    np.testing.assert_allclose(model, C, rtol=0.05, atol=1e-11)
    assert np.linalg.eigvalsh(inc.covariance[0][np.ix_([0, 1, 3], [0, 1, 3])]).min() > 0


def test_unicycle_increments_compose_to_the_exact_integration():
    t = np.arange(0, 10, 0.01)
    v = 0.1 + 0.05 * np.sin(t)
    w = 0.3 * np.cos(0.7 * t)
    ticks = np.arange(0.0, 9.0, 0.2)
    inc = unicycle_increments(t, v, w, ticks)
    pose = np.zeros((1, 4))
    for d in inc.delta:
        pose = compose(pose, d[None])
    exact = integrate_unicycle(t, v, w, ticks[-1:], ticks[0])[0]
    np.testing.assert_allclose(pose[0, [0, 1, 3]], exact, atol=1e-12)


def test_track_increments_and_noise_model():
    noise = MotionNoise(floor=0.0, along_per_m=1e-3, heading_per_rad=1e-2, per_s=2e-4)
    poses = np.array([[0.0, 0, 0, 0], [1.0, 0, 0, 0], [1.0, 0, 0, np.pi / 2]])
    inc = track_increments(poses, np.array([0.0, 1.0, 3.0]), noise)
    np.testing.assert_allclose(inc.delta, [[1, 0, 0, 0], [0, 0, 0, np.pi / 2]], atol=1e-12)
    assert inc.covariance[0, 0, 0] == pytest.approx(1e-3 * 1 + 2e-4 * 1)
    assert inc.covariance[1, 3, 3] == pytest.approx(1e-2 * np.pi / 2)
    assert inc.covariance[1, 0, 0] == pytest.approx(2e-4 * 2)


@pytest.mark.parametrize(
    "call, match",
    [
        (
            lambda: differential_drive_increments(
                [1], [1, 2], ticks_per_rev=1, wheel_radius=1, wheel_separation=1
            ),
            "shapes",
        ),
        (
            lambda: differential_drive_increments(
                [1], [1], ticks_per_rev=0, wheel_radius=1, wheel_separation=1
            ),
            "ticks_per_rev",
        ),
        (
            lambda: differential_drive_increments(
                [1], [1], ticks_per_rev=1, wheel_radius=-1, wheel_separation=1
            ),
            "wheel_radius",
        ),
        (lambda: MotionNoise(along_per_m=-1.0), "along_per_m"),
        (lambda: unicycle_increments([0.0], [1.0], [0.0], [0.0]), "tick_times"),
        (lambda: track_increments(np.zeros((3, 3)), [0, 1, 2]), "shape"),
        (lambda: track_increments(np.zeros((2, 4)), [1.0, 0.0]), "increasing"),
    ],
)
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_compose_increments_matches_composition_and_monte_carlo():
    from teamloc.estimators.odometry import compose, compose_increments
    from teamloc.geometry import wrap_angle

    rng = np.random.default_rng(4)
    a = np.array([[0.3, -0.1, 0.05, 0.7]])
    b = np.array([[0.2, 0.15, -0.02, -0.4]])
    ca = np.diag([1e-4, 4e-4, 1e-4, 9e-4])[None]
    cb = np.diag([2e-4, 1e-4, 1e-4, 4e-4])[None]
    d, cov = compose_increments(a, ca, b, cb)
    p = np.array([[1.0, 2.0, 0.5, -2.0]])
    np.testing.assert_allclose(compose(compose(p, a), b), compose(p, d), atol=1e-12)
    # Monte Carlo of the composed increment (additive errors on its components, the
    # convention of increment covariances): first order holds for small noise.
    n = 200_000
    sa = a + rng.multivariate_normal(np.zeros(4), ca[0], n)
    sb = b + rng.multivariate_normal(np.zeros(4), cb[0], n)
    err = compose(sa, sb) - d
    err[:, 3] = wrap_angle(err[:, 3])
    np.testing.assert_allclose(np.cov(err.T), cov[0], rtol=0.05, atol=2e-6)
