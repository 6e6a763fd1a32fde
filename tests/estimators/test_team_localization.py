"""The team localizers on synthetic runs (known trajectories, measurements without physics)."""

from __future__ import annotations

import numpy as np
import pytest

from teamloc.estimators.odometry import between
from teamloc.estimators.team_data import TeamData, TeamModel, empty_rows, synthesize
from teamloc.estimators.team_localization import (
    METHODS,
    LocalizerConfig,
    TeamEKF,
    TeamLocalizer,
    localize_team,
)
from teamloc.geometry import wrap_angle

DT = 0.1


def _errors(res, X):
    pos = np.linalg.norm(res.positions[..., :2] - X[..., :2], axis=-1)
    yaw = np.abs(wrap_angle(res.yaw - X[..., 3]))
    return pos, yaw


def _team_frame(X, ref=0):
    """Truth in the team frame: robot ``ref``'s first pose is the origin."""
    origin = np.repeat(X[0, ref][None], X.shape[0] * X.shape[1], axis=0)
    out = between(origin, X.reshape(-1, 4)).reshape(X.shape)
    out[..., 2] = X[..., 2]
    return out


def _nees(res, X):
    ok = res.localized
    e = np.concatenate(
        [res.positions[..., :2] - X[..., :2], wrap_angle(res.yaw - X[..., 3])[..., None]], -1
    )
    C = res.covariance[..., [0, 1, 3], :][..., [0, 1, 3]]
    return np.einsum("mi,mij,mj->m", e[ok], np.linalg.inv(C[ok]), e[ok])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("with_landmarks", [True, False])
def test_noise_free_measurements_give_the_trajectory(method, with_landmarks, wandering, landmarks):
    X = wandering(4, 60, DT, seed=1)
    model = TeamModel(
        kinds=("ground",) * 4, landmarks=landmarks if with_landmarks else np.zeros((0, 3))
    )
    data = synthesize(model, X, np.arange(60) * DT, max_range=3.0)
    res = localize_team(model, data, method)
    truth = X if with_landmarks else _team_frame(X)
    pos, yaw = _errors(res, truth)
    assert res.frame == ("world" if with_landmarks else "team")
    assert res.localized[-1].all()
    assert np.nanmax(pos) < 1e-6 and np.nanmax(yaw) < 1e-6
    if res.smoothed_positions is not None:
        assert np.nanmax(np.abs(res.smoothed_positions[..., :2] - truth[..., :2])) < 1e-6


def test_noise_free_mixed_ground_and_air_team(wandering, landmarks):
    X = wandering(4, 50, DT, seed=2, air=(3,))
    model = TeamModel(kinds=("ground", "ground", "ground", "air"), landmarks=landmarks)
    data = synthesize(model, X, np.arange(50) * DT, max_range=3.5)
    res = localize_team(model, data, "smoother")
    assert res.localized[-1].all()
    pos, yaw = _errors(res, X)
    assert np.nanmax(pos) < 1e-6 and np.nanmax(yaw) < 1e-6
    assert np.nanmax(np.abs(res.positions[:, 3, 2] - X[:, 3, 2])) < 1e-6


def test_covariances_are_honest_and_fusion_beats_dead_reckoning(wandering, landmarks):
    X = wandering(5, 300, DT, seed=3)
    model = TeamModel(kinds=("ground",) * 5, landmarks=landmarks)
    data = synthesize(
        model, X, np.arange(300) * DT, rng=np.random.default_rng(4), sigma_bearing=0.01,
        sigma_range=0.02, odometry_sigma=(3e-3, 5e-3), max_range=2.5,
    )  # fmt: skip
    rmse = {}
    for method in METHODS:
        res = localize_team(model, data, method)
        pos, _ = _errors(res, X)
        rmse[method] = np.sqrt(np.nanmean(pos**2))
        if method != "dead-reckoning":
            # mean NEES over the (x, y, yaw) of every localized robot-tick: 3 when honest
            assert 0.7 * 3 < _nees(res, X).mean() < 1.5 * 3, method
    assert rmse["smoother"] < 0.3 * rmse["dead-reckoning"]
    assert rmse["ekf"] < 0.3 * rmse["dead-reckoning"]


def test_streaming_equals_batch_with_a_window_as_long_as_the_run(wandering, landmarks):
    T = 40
    X = wandering(3, T, DT, seed=5)
    model = TeamModel(kinds=("ground",) * 3, landmarks=landmarks)
    data = synthesize(model, X, np.arange(T) * DT, rng=np.random.default_rng(6), max_range=3.0)
    cfg = LocalizerConfig(window=T + 5, iterations=5, relinearize=0.0)
    loc = TeamLocalizer(model, cfg, keep_history=True)
    for k in range(T):
        loc.update(**data.at_tick(k))
    res = localize_team(model, data, "smoother", cfg)
    window = np.stack([b.X for b in loc.blocks])
    ok = res.localized
    assert np.nanmax(np.abs(window[..., :2] - res.smoothed_positions[..., :2])[ok]) < 1e-6
    # A short window differs from the joint solution only at the level of the noise.
    short = localize_team(model, data, "smoother", LocalizerConfig(window=5))
    gap = np.linalg.norm(short.positions[..., :2] - res.positions[..., :2], axis=-1)
    assert np.nanmax(gap) < 0.02


def test_a_robot_that_never_meets_the_team_stays_not_localized(wandering, landmarks):
    X = wandering(4, 80, DT, seed=7)
    X[:, 3, :2] += 50.0  # far beyond every sensor's reach
    model = TeamModel(kinds=("ground",) * 4, landmarks=landmarks)
    data = synthesize(model, X, np.arange(80) * DT, max_range=3.0)
    for method in METHODS:
        res = localize_team(model, data, method)
        assert not res.localized[:, 3].any(), method
        assert np.isnan(res.positions[:, 3]).all() and np.isnan(res.covariance[:, 3]).all()
        assert res.localized[-1, :3].all()


def test_outliers_do_not_move_the_estimate_beyond_the_noise(wandering, landmarks):
    X = wandering(4, 200, DT, seed=8)
    model = TeamModel(kinds=("ground",) * 4, landmarks=landmarks)
    kw = dict(sigma_bearing=0.01, sigma_range=0.02, odometry_sigma=(3e-3, 5e-3), max_range=3.0)
    clean = synthesize(model, X, np.arange(200) * DT, rng=np.random.default_rng(9), **kw)
    dirty = synthesize(
        model, X, np.arange(200) * DT, rng=np.random.default_rng(9), outlier_rate=0.1, **kw
    )
    e_clean, _ = _errors(localize_team(model, clean, "smoother"), X)
    res = localize_team(model, dirty, "smoother")
    e_dirty, _ = _errors(res, X)
    assert res.rejected > 0.05 * len(dirty.bearings)
    assert np.sqrt(np.nanmean(e_dirty**2)) < 1.5 * np.sqrt(np.nanmean(e_clean**2)) + 0.005


def test_a_blocked_robot_spinning_its_wheels_is_held_by_its_measurements(wandering, landmarks):
    """Robot 1 is stuck against an obstacle for 4 s while its wheels report 0.2 m/s ahead: the
    Huber loss on odometry lets its landmark sightings hold it; plain least squares follows
    the wheels further. (The gate is off to isolate the loss: with it, the sightings of a
    robot whose confident prediction ran away are rejected until the kidnap detector drops
    it and the cold start places it again.)"""
    T, stuck = 150, slice(50, 90)
    X = wandering(2, T, DT, seed=12)
    X[stuck.start :, 1] = X[stuck.start, 1]  # it stays where it got stuck
    X[stuck.stop :, 1, 3] = X[stuck.start, 1, 3]
    model = TeamModel(kinds=("ground",) * 2, landmarks=landmarks)
    # Sightings precise enough to hold a pose against the wheels' claimed millimetre (the
    # Huber pull of each increment is bounded, the sightings' grows with the error).
    data = synthesize(
        model, X, np.arange(T) * DT, rng=np.random.default_rng(13), sigma_bearing=0.003,
        sigma_range=0.005, max_range=4.0,
    )  # fmt: skip
    odo = data.odometry.copy()
    spin = (odo["robot"] == 1) & (odo["tick"] >= stuck.start + 1) & (odo["tick"] < stuck.stop)
    odo["delta"][spin] = [0.2 * DT, 0.0, 0.0, 0.0]
    blocked = TeamData(
        times=data.times, n_robots=2, odometry=odo, bearings=data.bearings, ranges=data.ranges,
        landmark_bearings=data.landmark_bearings, landmark_ranges=data.landmark_ranges,
    )  # fmt: skip
    errs = {}
    for c in (3.0, np.inf):
        cfg = LocalizerConfig(odometry_robust_scale=c, gate_probability=1.0)
        res = localize_team(model, blocked, "smoother", cfg)
        errs[c] = _errors(res, X)[0][stuck, 1]
    assert np.sqrt(np.mean(errs[3.0] ** 2)) < 0.7 * np.sqrt(np.mean(errs[np.inf] ** 2))


def test_a_kidnapped_robot_is_detected_and_placed_again(wandering, landmarks):
    T, jump = 200, 100
    X = wandering(4, T, DT, seed=10)
    model = TeamModel(kinds=("ground",) * 4, landmarks=landmarks)
    data = synthesize(model, X, np.arange(T) * DT, rng=np.random.default_rng(11), max_range=3.0)
    # Robot 2 is carried 1 m away at tick `jump`: its measurements move, its odometry does not.
    X2 = X.copy()
    X2[jump:, 2, :2] += np.array([1.0, -0.5])
    moved = synthesize(model, X2, np.arange(T) * DT, rng=np.random.default_rng(11), max_range=3.0)
    odo = data.odometry  # the wheels never felt the jump
    kidnapped = TeamData(
        times=moved.times, n_robots=4, odometry=odo, bearings=moved.bearings, ranges=moved.ranges,
        landmark_bearings=moved.landmark_bearings, landmark_ranges=moved.landmark_ranges,
    )  # fmt: skip
    res = localize_team(model, kidnapped, "smoother")
    assert any(r == 2 and k >= jump for r, k in res.losses)
    later = [p for p in res.placements if p.robot == 2 and p.tick >= jump]
    assert later, "robot 2 was not placed again"
    pos, _ = _errors(res, X2)
    assert np.nanmax(pos[-20:, 2]) < 0.05


def test_ekf_and_smoother_agree_in_the_linear_gaussian_limit(wandering, landmarks):
    X = wandering(3, 40, DT, seed=12)
    model = TeamModel(kinds=("ground",) * 3, landmarks=landmarks)
    eps = 1e-5  # noise small enough that every model is linear over its spread
    data = synthesize(
        model, X, np.arange(40) * DT, rng=np.random.default_rng(13), sigma_bearing=eps,
        sigma_range=eps, odometry_sigma=(eps, eps), max_range=3.0,
    )  # fmt: skip
    cfg = LocalizerConfig(window=2, relinearize=0.0, iterations=3)
    a = localize_team(model, data, "smoother", cfg)
    b = localize_team(model, data, "ekf", cfg)
    ok = a.localized & b.localized
    assert ok[-1].all()
    diff = np.linalg.norm(a.positions[..., :2] - b.positions[..., :2], axis=-1)[ok]
    assert diff.max() < 0.05 * eps
    ca, cb = (
        a.covariance[ok][:, [0, 1, 3]][:, :, [0, 1, 3]],
        b.covariance[ok][:, [0, 1, 3]][:, :, [0, 1, 3]],
    )
    assert np.max(np.abs(ca - cb)) < 0.05 * np.max(np.abs(cb))


def test_streaming_update_matches_the_batch_run(wandering, landmarks):
    X = wandering(3, 30, DT, seed=14)
    model = TeamModel(kinds=("ground",) * 3, landmarks=landmarks)
    data = synthesize(model, X, np.arange(30) * DT, rng=np.random.default_rng(15), max_range=3.0)
    res = localize_team(model, data, "ekf")
    ekf = TeamEKF(model)
    for k in range(30):
        est = ekf.update(**data.at_tick(k))
        np.testing.assert_array_equal(est.positions, res.positions[k])
        np.testing.assert_array_equal(est.localized, res.localized[k])


def test_robots_without_odometry_follow_their_measurements_through_fast_turns(landmarks):
    """No odometry at all (the fallback motion model alone): robots spinning on the spot at
    2-2.5 rad/s for over a second, then driving, keep their headings from the landmark
    bearings - the fallback's random walk (``fallback_speed`` per square-root second) must not
    be so tight that the gate rejects the bearings that show the turn."""
    from dataclasses import replace

    dt, T, n = 0.05, 100, 3
    rng = np.random.default_rng(5)
    X = np.zeros((T, n, 4))
    X[0, :, :2] = rng.uniform(-1, 1, (n, 2))
    X[0, :, 3] = rng.uniform(-np.pi, np.pi, n)
    w = np.array([2.5, -2.5, 2.0])
    for k in range(1, T):
        X[k] = X[k - 1]
        if k < 25:
            X[k, :, 3] = wrap_angle(X[k - 1, :, 3] + w * dt)
        else:
            X[k, :, 0] += 0.1 * dt * np.cos(X[k - 1, :, 3])
            X[k, :, 1] += 0.1 * dt * np.sin(X[k - 1, :, 3])
    model = TeamModel(kinds=("ground",) * n, landmarks=landmarks)
    data = synthesize(model, X, np.arange(T) * dt, rng=np.random.default_rng(6), max_range=5.0)
    res = localize_team(model, replace(data, odometry=empty_rows("odometry")), "smoother")
    e = wrap_angle(res.yaw - X[..., 3])[res.localized]
    assert res.localized[1:].all()
    assert np.degrees(np.sqrt(np.mean(e**2))) < 1.0  # sigma_bearing 0.01 rad
    assert res.rejected < 0.01 * res.accepted


@pytest.mark.parametrize("method", METHODS)
def test_a_copy_taken_mid_run_continues_exactly_like_the_original(method, wandering, landmarks):
    """deepcopy and pickle of a localizer after its window has filled and slid: fed the same
    ticks, the copies give bit-identical estimates (an env copied mid-episode relies on it)."""
    import copy
    import pickle

    from teamloc.estimators.team_localization import DeadReckoning

    X = wandering(3, 60, DT, seed=21)
    model = TeamModel(kinds=("ground",) * 3, landmarks=landmarks)
    data = synthesize(model, X, np.arange(60) * DT, rng=np.random.default_rng(22), max_range=3.0)
    make = {"smoother": TeamLocalizer, "ekf": TeamEKF, "dead-reckoning": DeadReckoning}[method]
    loc = make(model, LocalizerConfig(window=10))
    for k in range(30):
        loc.update(**data.at_tick(k))
    copies = [loc, copy.deepcopy(loc), pickle.loads(pickle.dumps(loc))]
    for k in range(30, 60):
        ests = [c.update(**data.at_tick(k)) for c in copies]
        for e in ests[1:]:
            np.testing.assert_array_equal(e.positions, ests[0].positions)
            np.testing.assert_array_equal(e.covariance, ests[0].covariance)


def test_placements_record_method_and_time(wandering, landmarks):
    X = wandering(3, 40, DT, seed=16)
    model = TeamModel(kinds=("ground",) * 3)
    data = synthesize(model, X, np.arange(40) * DT, max_range=4.0)
    res = localize_team(model, data, "smoother")
    by_robot = {p.robot: p for p in res.placements}
    assert by_robot[0].method == "gauge" and by_robot[0].tick == 0
    assert {by_robot[r].method for r in (1, 2)} <= {
        "mutual_bearings",
        "range_bearing_registration",
        "range_bearing_track",
    }
    for p in res.placements:
        assert p.time == pytest.approx(data.times[p.tick])
        assert res.localized[p.tick :, p.robot].all()


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d.bearings.__setitem__("tick", d.bearings["tick"][::-1].copy()), "sorted"),
        (lambda d: d.bearings.__setitem__("target", 7), r"bearings.target.*\[0, 3\)"),
        (lambda d: d.ranges.__setitem__("range", np.nan), "ranges.range.*finite"),
        (lambda d: d.odometry.__setitem__("robot", -1), r"odometry.robot.*\[0, 3\)"),
        (lambda d: d.bearings.__setitem__("sigma_azimuth", 0.0), "sigma_azimuth.*> 0"),
    ],
)
def test_bad_input_is_a_clear_error(mutate, match, wandering):
    X = wandering(3, 10, DT, seed=17)
    model = TeamModel(kinds=("ground",) * 3)
    data = synthesize(model, X, np.arange(10) * DT, max_range=4.0)
    mutate(data)
    with pytest.raises(ValueError, match=match):
        localize_team(model, data)


def test_update_rejects_bad_rows_and_time_going_back():
    model = TeamModel(kinds=("ground", "ground"))
    loc = TeamLocalizer(model)
    loc.update(0.0)
    with pytest.raises(ValueError, match="time"):
        loc.update(0.0)
    rows = empty_rows("ranges", 1)
    rows["i"], rows["j"], rows["range"], rows["sigma"] = 0, 5, 1.0, 0.1
    with pytest.raises(ValueError, match=r"ranges.j"):
        loc.update(0.1, ranges=rows)
    with pytest.raises(ValueError, match="window"):
        LocalizerConfig(window=1)
    with pytest.raises(ValueError, match="method"):
        localize_team(model, TeamData(times=np.array([0.0]), n_robots=2), "magic")


def test_the_team_frame_is_the_reference_robots_start(wandering):
    X = wandering(3, 30, DT, seed=18)
    model = TeamModel(kinds=("ground",) * 3)
    data = synthesize(model, X, np.arange(30) * DT, max_range=4.0)
    res = localize_team(model, data, "smoother", LocalizerConfig(reference=2))
    assert [p.method for p in res.placements if p.robot == 2] == ["gauge"]
    pos, yaw = _errors(res, _team_frame(X, ref=2))
    assert np.nanmax(pos) < 1e-6 and np.nanmax(yaw) < 1e-6


@pytest.mark.parametrize("n_landmarks", [2, 4])
def test_covariance_equals_the_cramer_rao_bound_on_noise_free_data(
    n_landmarks, wandering, landmarks
):
    """Linearized at the truth (noise-free data), the on-line covariance of the smoother and of
    the EKF is the filtering Cramer-Rao bound of the same problem: nothing is counted twice
    (placements, marginalization) and nothing is lost."""
    from teamloc.estimators.team_localization import filtering_bound

    X = wandering(4, 40, DT, seed=19)
    lms = np.array([[0.0, 0.9, 0.0], [0.9, 0.0, 0.0]]) if n_landmarks == 2 else landmarks
    model = TeamModel(kinds=("ground",) * 4, landmarks=lms)
    data = synthesize(
        model,
        X,
        np.arange(40) * DT,
        max_range=5.0,
        sigma_bearing=0.0175,
        odometry_sigma=(3e-3, 5e-3),
    )
    crb = filtering_bound(model, data, X)
    for method in ("smoother", "ekf"):
        res = localize_team(model, data, method, LocalizerConfig(relinearize=0.0))
        ok = res.localized
        assert ok[-1].all()
        c = res.covariance[ok][:, [0, 1, 3]][:, :, [0, 1, 3]]
        b = crb[ok][:, [0, 1, 3]][:, :, [0, 1, 3]]
        np.testing.assert_allclose(c[-4:], b[-4:], rtol=1e-3, atol=1e-12)


# --- keyframes: one window block every k ticks -----------------------------------------------


def test_keyframes_recover_a_noise_free_run_exactly(wandering, landmarks):
    # The ticks between blocks join the next block through exact motion offsets (including a
    # quadrotor's climb), so noise-free data still give the trajectory at every tick - on
    # line, lagged and smoothed.
    T = 50
    X = wandering(4, T, DT, seed=2, air=(3,))
    X[:, 3, 2] = 1.0 + 0.02 * np.arange(T)  # a steady climb of 2 cm per tick
    model = TeamModel(kinds=("ground", "ground", "ground", "air"), landmarks=landmarks)
    data = synthesize(model, X, np.arange(T) * DT, max_range=3.5)
    res = localize_team(model, data, "smoother", LocalizerConfig(keyframe_every=3))
    assert res.localized[-1].all()
    for pos, yaw in (
        (res.positions, res.yaw),
        (res.lagged_positions, res.lagged_yaw),
        (res.smoothed_positions, res.smoothed_yaw),
    ):
        assert pos.shape == (T, 4, 3)
        ok = res.localized
        assert np.nanmax(np.abs(pos - X[..., :3])[ok]) < 1e-6
        assert np.nanmax(np.abs(wrap_angle(yaw - X[..., 3]))[ok]) < 1e-6


def test_keyframes_make_one_block_every_k_ticks_and_stream_like_the_batch(wandering, landmarks):
    T = 60
    X = wandering(3, T, DT, seed=5)
    model = TeamModel(kinds=("ground",) * 3, landmarks=landmarks)
    data = synthesize(model, X, np.arange(T) * DT, rng=np.random.default_rng(6), max_range=3.0)
    cfg = LocalizerConfig(keyframe_every=3)
    loc = TeamLocalizer(model, cfg, keep_history=True)
    res = localize_team(model, data, "smoother", cfg, smooth=False)
    for k in range(T):
        est = loc.update(**data.at_tick(k))
        np.testing.assert_array_equal(est.positions, res.positions[k])
    ticks = [b.tick for b in loc._history_blocks()]
    placed = {p.tick for p in res.placements}
    # Blocks at ticks 0, 3, 6, ... except where a placement made one at once.
    assert all(b - a <= 3 for a, b in zip(ticks, ticks[1:], strict=False))
    assert set(range(0, T, 3)) - placed <= set(ticks) or len(ticks) <= T // 3 + len(placed) + 1
    assert len(ticks) <= T // 3 + len(placed) + 1


def test_keyframes_cost_little_accuracy_on_noisy_data(wandering, landmarks):
    T = 200
    X = wandering(5, T, DT, seed=3)
    model = TeamModel(kinds=("ground",) * 5, landmarks=landmarks)
    data = synthesize(model, X, np.arange(T) * DT, rng=np.random.default_rng(4), max_range=3.0)
    rmse = {}
    for k in (1, 3):
        res = localize_team(model, data, "smoother", LocalizerConfig(keyframe_every=k))
        pos, _ = _errors(res, X)
        rmse[k] = np.sqrt(np.nanmean(pos[res.localized] ** 2))
    assert rmse[3] < 1.3 * rmse[1]


@pytest.mark.parametrize("k", [0, 1.5, 11, 100000])
def test_keyframe_every_must_be_an_integer_up_to_ten(k):
    with pytest.raises(ValueError, match="keyframe_every"):
        LocalizerConfig(keyframe_every=k)


def test_keyframes_widen_the_carried_measurements_by_the_odometry_since(wandering, landmarks):
    # The buffered measurements' sigmas grow with the odometry's uncertainty between their
    # tick and the block (first order, through each measurement's Jacobian): the on-line
    # covariance stays closer to honest than with the motion taken as exact.
    import teamloc.estimators.team_factors as tf

    T = 200
    X = wandering(5, T, DT, seed=3)
    model = TeamModel(kinds=("ground",) * 5, landmarks=landmarks)
    data = synthesize(
        model, X, np.arange(T) * DT, rng=np.random.default_rng(4), max_range=3.0,
        odometry_sigma=(3e-3, 3e-3),
    )  # fmt: skip
    cfg = LocalizerConfig(keyframe_every=5)
    widened = np.mean(_nees(localize_team(model, data, "smoother", cfg, smooth=False), X))
    exact = tf._offset_variance
    try:
        tf._offset_variance = lambda jac, robots, X, cov: np.zeros(len(jac))
        plain = np.mean(_nees(localize_team(model, data, "smoother", cfg, smooth=False), X))
    finally:
        tf._offset_variance = exact
    assert widened < 0.9 * plain
