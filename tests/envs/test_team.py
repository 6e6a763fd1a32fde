"""TeamLocalization-v0: API conformance, spaces, determinism, episode ends, rewards, and that the
observation carries sensor data only."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import teamloc.envs  # noqa: F401  (registers the ids)
from teamloc.envs import TeamLocalizationEnv, rewards
from teamloc.models.scene import EPUCK_MAX_WHEEL_SPEED

ENV_ID = "teamloc/TeamLocalization-v0"


def rollout(env, seed, steps, action_seed=0):
    """Observations of a seeded reset and ``steps`` random actions (seeded separately)."""
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(action_seed)
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(env.action_space.sample())
        out.append(obs)
    return out


def assert_obs_equal(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize("reward", ["cycles", "rigid", "orientation"])
def test_check_env_passes_without_warnings(small, reward):
    env = gym.make(ENV_ID, scenario=small, reward=reward)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_check_env_default_scenario_and_mixed_team(mixed):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(ENV_ID).unwrapped, skip_render_check=True)
        check_env(gym.make(ENV_ID, scenario=mixed).unwrapped, skip_render_check=True)


def test_module_prefixed_id_registers_without_import():
    code = (
        "import gymnasium as gym; "
        "env = gym.make('teamloc.envs:teamloc/TeamLocalization-v0'); "
        "print(env.observation_space['azimuth'].shape)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "(10, 10)"


def test_spaces_match_the_team(small, mixed):
    env = TeamLocalizationEnv(scenario=mixed)
    assert env.action_space["wheels"].shape == (3, 2)
    assert env.action_space["quad_velocity"].shape == (2, 3)
    for space in env.action_space.values():
        assert np.all(space.low == -1) and np.all(space.high == 1)
    obs = env.observation_space
    assert obs["azimuth"].shape == obs["bearing_mask"].shape == (5, 5)
    assert obs["landmark_azimuth"].shape == (5, 1)
    assert obs["odometry"].shape == (5, 4)
    assert {s.dtype for k, s in obs.items() if "mask" not in k} == {np.dtype(np.float32)}
    small["arena"]["landmarks"] = []
    env = TeamLocalizationEnv(scenario=small)
    assert "landmark_azimuth" not in env.observation_space.spaces
    assert list(env.action_space.spaces) == ["wheels"]


def test_scenario_option_accepts_a_toml_file(tmp_path):
    path = tmp_path / "team.toml"
    path.write_text(
        "seed = 1\nduration = 0.5\nphysics_dt = 0.01\ncontrol_rate = 20.0\n"
        '[[robots]]\nkind = "epuck"\ncount = 3\n'
    )
    env = gym.make(ENV_ID, scenario=str(path))
    obs, _ = env.reset(seed=0)
    assert obs["azimuth"].shape == (3, 3)
    with pytest.raises(ValueError, match="reward"):
        gym.make(ENV_ID, scenario=str(path), reward="nope")


@pytest.mark.parametrize(
    "options, message",
    [
        ({"observe_estimate": "false"}, "observe_estimate: True or False, got 'false'"),
        ({"observe_estimate": 1}, "observe_estimate: True or False"),
        ({"render_size": (0, -1)}, r"render_size: each side in \[1, 16384\]"),
        ({"render_size": (360.5, 480)}, "render_size: whole numbers of pixels"),
        ({"render_size": 360}, r"render_size: \(height, width\)"),
    ],
)
def test_bad_options_are_one_line_errors_at_construction(small, options, message):
    with pytest.raises(ValueError, match=message):
        TeamLocalizationEnv(scenario=small, **options)


@pytest.mark.parametrize("reward", ["orientation", "cycles"])
def test_a_perfect_score_is_positive_zero(small, reward):
    """A lone robot has nothing to be wrong about: its rewards are +0.0, not -0.0."""
    small["robots"] = [{"kind": "epuck", "count": 1}]
    env = TeamLocalizationEnv(scenario=small, reward=reward)
    env.reset(seed=0)
    for _ in range(3):
        _, r, *_ = env.step(env.action_space.sample())
        assert r == 0.0 and np.copysign(1.0, r) == 1.0


def test_same_seed_same_observations_other_seed_other_noise(small):
    a = rollout(TeamLocalizationEnv(scenario=small), seed=3, steps=10)
    b = rollout(TeamLocalizationEnv(scenario=small), seed=3, steps=10)
    for x, y in zip(a, b, strict=True):
        assert_obs_equal(x, y)
    c = rollout(TeamLocalizationEnv(scenario=small), seed=4, steps=10)
    assert not np.array_equal(a[-1]["azimuth"], c[-1]["azimuth"])
    # An unseeded reset after a seeded one continues the episode seed sequence reproducibly.
    env = TeamLocalizationEnv(scenario=small)
    env.reset(seed=3)
    first, _ = env.reset()
    env.reset(seed=3)
    again, _ = env.reset()
    assert_obs_equal(first, again)


def test_actions_are_scaled_to_the_wheel_limit_and_clipped(small):
    env = TeamLocalizationEnv(scenario=small)
    env.reset(seed=0)
    ctrl = env.world.data.ctrl[env.world.team.wheel_act]
    action = {"wheels": np.tile(np.float32([[1.0, -0.5]]), (4, 1))}
    env.step(action)
    ctrl = env.world.data.ctrl[env.world.team.wheel_act]
    np.testing.assert_allclose(ctrl[:, 0], EPUCK_MAX_WHEEL_SPEED)
    np.testing.assert_allclose(ctrl[:, 1], -0.5 * EPUCK_MAX_WHEEL_SPEED)
    # Out-of-range actions act like the bound.
    a = TeamLocalizationEnv(scenario=small)
    b = TeamLocalizationEnv(scenario=small)
    a.reset(seed=1)
    b.reset(seed=1)
    big = {"wheels": np.full((4, 2), 7.0, np.float32)}
    one = {"wheels": np.ones((4, 2), np.float32)}
    for _ in range(3):
        oa, *_ = a.step(big)
        ob, *_ = b.step(one)
    assert_obs_equal(oa, ob)


def test_truncation_at_the_scenario_duration_and_time_limit(small):
    env = TeamLocalizationEnv(scenario=small)  # 1 s at 20 Hz: 20 steps
    assert env.max_steps == 20
    env.reset(seed=0)
    stop = {"wheels": np.zeros((4, 2), np.float32)}
    for k in range(1, 21):
        _, _, terminated, truncated, info = env.step(stop)
        assert not terminated
        assert truncated == (k == 20)
    assert info["time"] == pytest.approx(1.0)
    limited = gym.make(ENV_ID, scenario=small, max_episode_steps=5)
    limited.reset(seed=0)
    flags = [limited.step(stop)[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]


def head_on(gap=0.2):
    return {
        "seed": 0,
        "duration": 5.0,
        "physics_dt": 0.01,
        "control_rate": 20.0,
        "arena": {"size": [2.0, 2.0]},
        "robots": [{"kind": "epuck", "count": 2, "poses": [[-gap / 2, 0, 0], [gap / 2, 0, np.pi]]}],
    }


def test_collision_terminates_unless_disabled():
    forward = {"wheels": np.ones((2, 2), np.float32)}
    env = TeamLocalizationEnv(scenario=head_on())
    env.reset(seed=0)
    steps, terminated = 0, False
    while not terminated and steps < 40:
        _, _, terminated, truncated, info = env.step(forward)
        steps += 1
    assert terminated and not truncated and steps < 20
    assert info["collided"].all() and not info["outside"].any()
    env = TeamLocalizationEnv(scenario=head_on(), terminate_on_collision=False)
    env.reset(seed=0)
    assert not any(env.step(forward)[2] for _ in range(30))


def test_leaving_the_arena_terminates():
    env = TeamLocalizationEnv(scenario=head_on(1.0), terminate_on_collision=False)
    env.reset(seed=0)
    # Put robot 1 down outside the boundary walls (the floor extends beyond them).
    qpos = env.world.team.qpos[1]
    env.world.data.qpos[qpos] = 1.3
    _, _, terminated, _, info = env.step({"wheels": np.zeros((2, 2), np.float32)})
    assert terminated and info["outside"].tolist() == [False, True]


def test_reward_is_the_cycle_rank_of_the_observed_mutual_graph(small):
    env = TeamLocalizationEnv(scenario=small)
    env.reset(seed=0)
    for _ in range(5):
        obs, reward, _, _, info = env.step(env.action_space.sample())
        mask = obs["bearing_mask"].astype(bool)
        edges = rewards.mutual_edges(mask)
        assert reward == rewards.independent_cycles(4, edges) == info["cycles"]


def test_orientation_reward_is_small_with_accurate_bearings(small):
    small["sensors"]["bearing"]["noise"] = {"kind": "gaussian", "std_deg": 0.1}
    env = TeamLocalizationEnv(scenario=small, reward="orientation")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(env.action_space.sample())
    assert info["components"] == 1
    assert -np.deg2rad(0.5) < reward <= 0
    assert info["orientation_error"].shape == (4,)


# --- the observation holds sensor data only -------------------------------------------------


def test_observation_is_the_sensor_stream_of_the_tick(small):
    """Every entry equals the recorded measurement of the same tick; nothing else is set."""
    env = TeamLocalizationEnv(scenario=small)
    obs_list = rollout(env, seed=2, steps=6)
    rec = env.world.recording()
    for tick, obs in enumerate(obs_list):
        b = rec.at_tick("bearings", tick)
        az = np.zeros((4, 4), np.float32)
        az[b["observer"], b["target"]] = b["azimuth"]
        np.testing.assert_array_equal(obs["azimuth"], az)
        assert obs["bearing_mask"].sum() == len(b)
        r = rec.at_tick("ranges", tick)
        np.testing.assert_array_equal(obs["range"][r["i"], r["j"]], r["range"].astype(np.float32))
        assert obs["range_mask"].sum() == 2 * len(r)
        lb = rec.at_tick("landmark_bearings", tick)
        assert obs["landmark_mask"].sum() == len(lb)
        odo = rec.at_tick("odometry", tick)
        expected = np.column_stack([odo["x"], odo["y"], np.zeros(4), odo["theta"]])
        np.testing.assert_array_equal(obs["odometry"], expected.astype(np.float32))


def test_observation_ignores_the_true_state(small):
    """Scrambling every true pose/velocity array of the simulator leaves the observation of the
    current tick unchanged: it is built from the sensor outputs only."""
    env = TeamLocalizationEnv(scenario=small)
    env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(env.action_space.sample())
    d = env.world.data
    rng = np.random.default_rng(0)
    for name in ("qpos", "qvel", "xpos", "xquat", "xmat", "site_xpos", "site_xmat", "geom_xpos"):
        arr = getattr(d, name)
        arr[:] = rng.normal(size=arr.shape)
    assert_obs_equal(obs, env._observation())


def rotated(scenario, quarter_turns=1):
    """The same scene turned about the world z axis (square open arena, no obstacles)."""
    out = {**scenario, "arena": {**scenario["arena"]}, "robots": [dict(scenario["robots"][0])]}
    a = quarter_turns * np.pi / 2
    c, s = np.cos(a), np.sin(a)
    out["arena"]["landmarks"] = [
        [c * x - s * y, s * x + c * y] for x, y in scenario["arena"]["landmarks"]
    ]
    out["robots"][0]["poses"] = [
        [c * x - s * y, s * x + c * y, float(np.angle(np.exp(1j * (t + a))))]
        for x, y, t in scenario["robots"][0]["poses"]
    ]
    return out


def test_observation_is_invariant_to_turning_the_whole_world(small):
    """Robots, landmarks and arena turned by 90 degrees: every true pose changes, every sensor
    reading stays the same (same noise draws), so the observations must not change either."""
    small["robots"][0]["poses"] = [
        [-0.5, -0.4, 0.3],
        [0.4, -0.3, 2.0],
        [0.2, 0.5, -1.0],
        [-0.6, 0.4, 3.0],
    ]
    a, b = TeamLocalizationEnv(scenario=small), TeamLocalizationEnv(scenario=rotated(small))
    obs_a, info_a = a.reset(seed=7)
    obs_b, info_b = b.reset(seed=7)
    a.action_space.seed(1)
    for _ in range(10):
        action = a.action_space.sample()
        obs_a, _, _, _, info_a = a.step(action)
        obs_b, _, _, _, info_b = b.step(action)
        for k in obs_a:
            np.testing.assert_allclose(obs_a[k], obs_b[k], atol=2e-5, err_msg=k)
    turned = info_a["true_poses"][:, :2] @ np.array([[0.0, 1.0], [-1.0, 0.0]])
    np.testing.assert_allclose(info_b["true_poses"][:, :2], turned, atol=1e-3)
    assert np.abs(info_b["true_poses"][:, :2] - info_a["true_poses"][:, :2]).max() > 0.3


def test_an_enabled_landmark_range_sensor_joins_the_observation(small):
    assert "landmark_range" not in TeamLocalizationEnv(scenario=small).observation_space.spaces
    small["sensors"]["landmark_range"] = {"enabled": True, "noise_std": 0.0}
    env = TeamLocalizationEnv(scenario=small)
    assert env.observation_space["landmark_range"].shape == (4, 2)
    obs_list = rollout(env, seed=1, steps=3)
    rec = env.world.recording()
    for tick, obs in enumerate(obs_list):
        lr = rec.at_tick("landmark_ranges", tick)
        assert len(lr) and obs["landmark_range_mask"].sum() == len(lr)
        np.testing.assert_array_equal(
            obs["landmark_range"][lr["observer"], lr["landmark"]], lr["range"].astype(np.float32)
        )
        assert env.observation_space.contains(obs)


# --- the on-line localizer -----------------------------------------------------------------


def _drive(env, steps, seed=0):
    obs, info = env.reset(seed=seed)
    rewards = []
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        rewards.append(r)
        if term or trunc:
            break
    return obs, info, np.array(rewards)


def test_localization_reward_is_minus_the_online_error(small):
    small["duration"] = 2.0
    small["sensors"]["landmark_bearing"] = {"max_range": 5.0}
    env = TeamLocalizationEnv(small, reward="localization", terminate_on_collision=False)
    env.action_space.seed(1)
    obs, info, rewards = _drive(env, 40)
    # A robot not yet placed costs 1 m: the reward starts near -1 * (unplaced fraction).
    assert np.all((rewards >= -1.0) & (rewards <= 0.0)) and rewards[0] < rewards[-1]
    assert info["localized"].all()
    err = info["localization_error"]
    # Two landmarks seen by bearing only: a weak geometry (a few centimetres here).
    assert np.all(np.isfinite(err)) and err.max() < 0.15
    assert rewards[-1] == pytest.approx(-err.mean())
    # The estimate is the localizer's, not the truth: it is close to, not equal to it.
    assert err.min() > 0


def test_observe_estimate_adds_the_estimate_within_its_spaces(small, mixed):
    # The mixed team sees one landmark only: the world frame is not observable and nobody is
    # localized (reported as such, never guessed); the small team is placed at once.
    for sc, placed in ((small, True), (mixed, False)):
        env = TeamLocalizationEnv(sc, observe_estimate=True)
        check_env(env, skip_render_check=True)
        env.action_space.seed(2)
        obs, info, _ = _drive(env, 15)
        assert env.observation_space.contains(obs)
        mask = obs["estimate_mask"].astype(bool)
        assert np.array_equal(mask, info["localized"]) and mask.any() == placed
        if not placed:
            assert not obs["estimate_position"].any() and np.isinf(info["localization_error"]).all()
            continue
        true = info["true_poses"]
        err = np.linalg.norm(obs["estimate_position"][mask, :2] - true[mask, :2], axis=1)
        assert err.max() < 0.1
        assert (
            np.all(obs["estimate_std"][mask, 0] > 0) and not obs["estimate_position"][~mask].any()
        )


def test_localization_reward_in_the_team_frame_without_landmarks(small):
    small["arena"]["landmarks"] = []
    small["duration"] = 2.0
    env = TeamLocalizationEnv(small, reward="localization", terminate_on_collision=False)
    env.action_space.seed(3)
    _, info, rewards = _drive(env, 30)
    loc = info["localized"]
    assert loc[0] and np.isfinite(info["localization_error"][loc]).all()
    assert info["localization_error"][loc].max() < 0.05 and rewards[-1] > -1.0


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_observe_estimate_survives_every_seed(small, seed):
    # Seed 1 raised LinAlgError in the cold start: a candidate formation with an agent that
    # had no measurement among the others made a singular Gauss-Newton system.
    env = TeamLocalizationEnv(small, observe_estimate=True)
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(15):
        obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
