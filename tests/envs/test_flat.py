"""flat_actions / flat_observations: one Box each way, laid out as documented."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

from teamloc.envs import RELPOSE_SCENARIO, RelativePoseEnv, TeamLocalizationEnv

FLAT = {"flat_actions": True, "flat_observations": True}


def test_defaults_are_unchanged(mixed):
    env = TeamLocalizationEnv(scenario=mixed)
    assert isinstance(env.action_space, spaces.Dict)
    assert isinstance(env.observation_space, spaces.Dict)
    assert isinstance(RelativePoseEnv().observation_space, spaces.Dict)


def test_flat_spaces_are_single_boxes(mixed):
    env = TeamLocalizationEnv(scenario=mixed, **FLAT)
    # 2 quadrotors x 3 then 3 e-pucks x 2; N = 5 robots, L = 1 landmark: 5 N^2 + 3 N L + 4 N.
    assert env.action_space == spaces.Box(-1.0, 1.0, (12,), np.float32)
    assert isinstance(env.observation_space, spaces.Box)
    assert env.observation_space.shape == (5 * 25 + 3 * 5 + 4 * 5,)
    assert env.observation_space.dtype == np.float32
    assert list(env.observation_slices) == sorted(env.dict_observation_space.spaces)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)
        relpose = RelativePoseEnv(scenario={**RELPOSE_SCENARIO, "duration": 0.5}, **FLAT)
        check_env(relpose, skip_render_check=True)


def test_default_scenario_layout_is_as_documented():
    env = TeamLocalizationEnv(**FLAT)
    assert env.observation_space.shape == (660,)
    n, n_lm = 10, 4
    sizes = {k: s.stop - s.start for k, (s, _) in env.observation_slices.items()}
    assert sizes == {
        "azimuth": n * n,
        "bearing_mask": n * n,
        "elevation": n * n,
        "landmark_azimuth": n * n_lm,
        "landmark_elevation": n * n_lm,
        "landmark_mask": n * n_lm,
        "odometry": 4 * n,
        "range": n * n,
        "range_mask": n * n,
    }
    rel = RelativePoseEnv(**FLAT)
    assert rel.action_space == spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert {k: (s.start, s.stop) for k, (s, _) in rel.observation_slices.items()} == {
        "odometry": (0, 6),
        "range": (6, 7),
        "range_mask": (7, 8),
    }


def test_flat_observation_is_gymnasium_flatten_of_the_dict_one(small):
    small["sensors"]["landmark_range"] = {"enabled": True}
    flat = TeamLocalizationEnv(scenario=small, flat_observations=True, observe_estimate=True)
    plain = TeamLocalizationEnv(scenario=small, observe_estimate=True)
    obs_f, _ = flat.reset(seed=0)
    obs_d, _ = plain.reset(seed=0)
    plain.action_space.seed(0)
    for _ in range(3):
        action = plain.action_space.sample()
        obs_f, *_ = flat.step(action)  # flat_observations alone keeps the Dict action
        obs_d, *_ = plain.step(action)
    assert obs_f.dtype == np.float32 and flat.observation_space.contains(obs_f)
    np.testing.assert_array_equal(obs_f, spaces.flatten(plain.observation_space, obs_d))
    back = flat.unflatten_observation(obs_f)
    for k, v in obs_d.items():
        assert back[k].dtype == v.dtype
        np.testing.assert_array_equal(back[k], v, err_msg=k)
    s, shape = flat.observation_slices["range"]
    np.testing.assert_array_equal(obs_f[s].reshape(shape), obs_d["range"])
    with pytest.raises(ValueError, match="flat observation must have shape"):
        flat.unflatten_observation(obs_f[:-1])


def test_flat_action_drives_like_the_dict_action(mixed):
    flat = TeamLocalizationEnv(scenario=mixed, flat_actions=True)
    plain = TeamLocalizationEnv(scenario=mixed)
    flat.reset(seed=1)
    plain.reset(seed=1)
    plain.action_space.seed(3)
    for _ in range(4):
        action = plain.action_space.sample()
        vector = flat.flatten_action(action)
        np.testing.assert_array_equal(vector, spaces.flatten(plain.action_space, action))
        s, shape = flat.action_slices["wheels"]
        np.testing.assert_array_equal(vector[s].reshape(shape), action["wheels"])
        obs_f, r_f, *_ = flat.step(vector)
        obs_d, r_d, *_ = plain.step(action)
        assert r_f == r_d
        for k in obs_d:
            np.testing.assert_array_equal(obs_f[k], obs_d[k], err_msg=k)


def test_options_pass_through_gym_make(small):
    env = gym.make("teamloc/TeamLocalization-v0", scenario=small, **FLAT)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
