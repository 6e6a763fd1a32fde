"""Cold start: each seed method places a robot exactly from noise-free data, and ambiguous
data place nobody."""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.estimators.cold_start import SEED_METHODS, ColdStartConfig
from teamloc.estimators.team_data import TeamData, TeamModel, synthesize
from teamloc.estimators.team_localization import LocalizerConfig, localize_team
from teamloc.estimators.team_metrics import to_team_frame
from teamloc.geometry import wrap_angle

DT = 0.1


def _placed(res, robot):
    return [p for p in res.placements if p.robot == robot]


def _check_exact(res, X, robot, frame_truth=None):
    truth = X if frame_truth is None else frame_truth
    ok = res.localized[:, robot]
    assert ok[-1]
    err = np.linalg.norm(res.positions[ok, robot, :2] - truth[ok, robot, :2], axis=1)
    yaw = np.abs(wrap_angle(res.yaw[ok, robot] - truth[ok, robot, 3]))
    assert err.max() < 1e-6 and yaw.max() < 1e-6


def _keep(data: TeamData, **streams) -> TeamData:
    kw = {
        name: getattr(data, name)
        for name in ("odometry", "bearings", "ranges", "landmark_bearings", "landmark_ranges")
    }
    for name, keep in streams.items():
        rows = kw[name]
        kw[name] = rows[keep(rows)] if callable(keep) else rows[:0]
    return TeamData(times=data.times, n_robots=data.n_robots, **kw)


def test_landmark_registration(wandering, landmarks):
    X = wandering(1, 30, DT, seed=1, arena=0.5)
    model = TeamModel(kinds=("ground",), landmarks=landmarks)
    res = localize_team(model, synthesize(model, X, np.arange(30) * DT), "smoother")
    assert _placed(res, 0)[0].method == "landmark_registration"
    _check_exact(res, X, 0)


def test_bearings_only_resection(wandering, landmarks):
    X = wandering(1, 30, DT, seed=2, arena=0.5)
    model = TeamModel(kinds=("ground",), landmarks=landmarks)
    data = _keep(synthesize(model, X, np.arange(30) * DT), landmark_ranges=None)
    res = localize_team(model, data, "smoother")
    assert _placed(res, 0)[0].method == "bearings"
    _check_exact(res, X, 0)


def test_mutual_bearings_in_the_team_frame(wandering):
    X = wandering(2, 30, DT, seed=3)
    model = TeamModel(kinds=("ground", "ground"))
    res = localize_team(model, synthesize(model, X, np.arange(30) * DT), "smoother")
    p = _placed(res, 1)[0]
    assert p.method in ("mutual_bearings", "range_bearing_registration") and p.anchors == (0,)
    tp, ty = to_team_frame(X[..., :3], X[..., 3])
    _check_exact(res, X, 1, np.concatenate([tp, ty[..., None]], -1))


def test_range_bearing_track_when_only_the_placed_robot_sees(wandering):
    X = wandering(2, 60, DT, seed=4)
    model = TeamModel(kinds=("ground", "ground"))
    data = _keep(
        synthesize(model, X, np.arange(60) * DT),
        bearings=lambda b: b["observer"] == 0,
        ranges=lambda r: r["i"] == 0,
    )
    res = localize_team(model, data, "smoother")
    # Its own sightings of nothing: placed from the placed robot's sightings of it along its
    # odometry track (aligned positions, or bearing lines once it has moved too little).
    assert _placed(res, 1)[0].method in ("range_bearing_track", "bearings")
    tp, ty = to_team_frame(X[..., :3], X[..., 3])
    _check_exact(res, X, 1, np.concatenate([tp, ty[..., None]], -1))


def test_ranges_and_odometry(wandering):
    X = wandering(2, 120, DT, seed=5, speed=0.2)
    model = TeamModel(kinds=("ground", "ground"))
    data = _keep(synthesize(model, X, np.arange(120) * DT), bearings=None)
    cfg = LocalizerConfig(cold_start=ColdStartConfig(min_factors=20))
    res = localize_team(model, data, "smoother", cfg)
    assert _placed(res, 1)[0].method == "ranges_odometry"
    tp, ty = to_team_frame(X[..., :3], X[..., 3])
    _check_exact(res, X, 1, np.concatenate([tp, ty[..., None]], -1))


def test_two_landmark_bearings_are_not_enough(landmarks):
    """A robot standing still that sees two landmarks by bearing only could be anywhere on an
    arc: it must stay not localized."""
    X = np.zeros((40, 1, 4))
    X[:, 0, :2] = [0.3, -0.2]
    model = TeamModel(kinds=("ground",), landmarks=landmarks[:2])
    data = _keep(synthesize(model, X, np.arange(40) * DT), landmark_ranges=None)
    res = localize_team(model, data, "smoother")
    assert not res.localized.any()


@pytest.mark.parametrize("seed", range(4))
def test_two_landmark_bearings_with_little_motion_place_nobody(landmarks, seed):
    """Turning on the spot with 5 cm of drift between two landmarks, noisy azimuths: a wrong
    point of the arc can fit them better than the truth with a tight-looking covariance, so
    nothing may be placed until the robot's motion gives parallax; then it is placed right."""
    T = 200
    X = np.zeros((T, 1, 4))
    s = np.minimum(np.arange(T) * DT / 5.0, 1.0)  # 5 s of turning in place, then driving
    X[:, 0, 0] = 0.3 + 0.05 * s + 1.5 * np.clip(np.arange(T) * DT - 5.0, 0, None) / 15.0
    X[:, 0, 1] = -0.2
    X[:, 0, 3] = wrap_angle(0.6 * np.minimum(np.arange(T) * DT, 5.0))
    model = TeamModel(kinds=("ground",), landmarks=landmarks[:2])
    data = _keep(
        synthesize(model, X, np.arange(T) * DT, rng=np.random.default_rng(seed)),
        landmark_ranges=None,
    )
    res = localize_team(model, data, "smoother")
    turning = np.arange(T) * DT < 5.0
    assert not res.localized[turning].any()
    ok = res.localized[:, 0]
    if ok.any():  # placed once it moved: near the truth, never far along the arc
        err = np.linalg.norm(res.positions[ok, 0, :2] - X[ok, 0, :2], axis=1)
        sigma = np.sqrt(res.covariance[ok, 0, 0, 0] + res.covariance[ok, 0, 1, 1])
        # Two landmarks remain weak geometry (up to 4 sigma seen): far from the 16 sigma of a
        # point along the arc.
        assert err.max() < 0.3 and (err / sigma).max() < 5


def test_every_method_is_named():
    assert set(SEED_METHODS) >= {
        "gauge",
        "landmark_registration",
        "bearings",
        "mutual_bearings",
        "ranges_odometry",
    }
    with pytest.raises(ValueError, match="horizon"):
        ColdStartConfig(horizon=0)


def _mutual_resection(poses, robot, ranged):
    """Noise-free mutual azimuths between ``robot`` and each other robot at one tick (and
    their ranges if ``ranged``), as the cold start buffers them for ``robot``."""
    from teamloc.estimators import team_factors as tf
    from teamloc.estimators.cold_start import _Resection
    from teamloc.estimators.team_data import ScalarFactors

    rows = []  # kind, a, b, z, observer-is-robot
    for b in range(len(poses)):
        if b == robot:
            continue
        for a, t in ((robot, b), (b, robot)):
            d = poses[t, :2] - poses[a, :2]
            rows.append((tf.AZIMUTH, a, t, wrap_angle(np.arctan2(d[1], d[0]) - poses[a, 3])))
        if ranged:
            rows.append((tf.RANGE, b, robot, np.hypot(*(poses[b, :2] - poses[robot, :2]))))
    m = len(rows)
    kind, a, b, z = (np.array(c) for c in zip(*rows, strict=True))
    f = ScalarFactors(kind, a, b, z.astype(float), np.full(m, 0.01), np.zeros((m, 3)),
                      np.zeros((m, 3)), np.zeros(m, int))  # fmt: skip
    other = np.where(a == robot, b, a)
    return _Resection(robot=robot, f=f, q=np.zeros((m, 4)), known=poses[other],
                      known_cov=np.zeros((m, 4, 4)), observer=a == robot)  # fmt: skip


@pytest.mark.parametrize("n_placed, ranged", [(1, True), (2, False), (3, True)])
def test_mutual_bearings_seed_is_frame_localization_exact(n_placed, ranged):
    """The mutual-bearing seed (frame localization of the robot with the placed robots it
    sees: synchronized headings, bearing embedding, scale from a range or from two placed
    robots) is the robot's pose on noise-free data."""
    from teamloc.estimators.cold_start import ColdStart

    rng = np.random.default_rng(n_placed)
    poses = np.zeros((n_placed + 1, 4))
    poses[:, :2] = rng.uniform(-2, 2, (n_placed + 1, 2))
    poses[:, 3] = rng.uniform(-np.pi, np.pi, n_placed + 1)
    robot = n_placed
    cs = ColdStart(TeamModel(kinds=("ground",) * (n_placed + 1)), "team")
    res = _mutual_resection(poses, robot, ranged)
    seeds = [pose for pose, method in cs._mutual_seeds(res, 0.0) if method == "mutual_bearings"]
    frame = seeds[0]  # frame localization first, then the bearing lines
    np.testing.assert_allclose(frame[:2], poses[robot, :2], atol=1e-9)
    assert abs(wrap_angle(frame[3] - poses[robot, 3])) < 1e-9
