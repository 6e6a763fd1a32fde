"""RelativePose-v0: API conformance, the partner's motion, and the CRLB/estimate rewards."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from teamloc.envs import RELPOSE_SCENARIO, RelativePoseEnv
from teamloc.envs.relpose import partner_position_crlb, partner_position_error

ENV_ID = "teamloc/RelativePose-v0"
SHORT = {**RELPOSE_SCENARIO, "duration": 1.0}


@pytest.mark.parametrize("reward", ["crlb", "error"])
def test_check_env(reward):
    env = gym.make(ENV_ID, scenario=SHORT, reward=reward)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_spaces_and_true_relative_pose():
    env = RelativePoseEnv()
    assert env.action_space.shape == (2,)
    assert set(env.observation_space.spaces) == {"odometry", "range", "range_mask"}
    # Robot 1 at (0.4, 0.2) heading 2 rad, robot 0 at (-0.4, 0) heading 0.
    np.testing.assert_allclose(env.true_relative_pose, [0.8, 0.2, 2.0])
    obs, info = env.reset(seed=0)
    assert obs["range_mask"][0] == 1
    assert obs["range"][0] == pytest.approx(np.hypot(0.8, 0.2), abs=0.1)
    np.testing.assert_array_equal(obs["odometry"], 0.0)


def test_needs_two_epucks_with_ranges():
    three = {**RELPOSE_SCENARIO, "robots": [{"kind": "epuck", "count": 3}]}
    with pytest.raises(ValueError, match="two e-pucks"):
        RelativePoseEnv(scenario=three)
    no_range = {**RELPOSE_SCENARIO, "sensors": {"range": {"enabled": False}}}
    with pytest.raises(ValueError, match="range"):
        RelativePoseEnv(scenario=no_range)


def test_partner_circles_with_a_seeded_speed():
    env = RelativePoseEnv(scenario=SHORT, reward="crlb")
    turns = []
    for seed in (0, 0, 1):
        env.reset(seed=seed)
        for _ in range(20):
            obs, *_ = env.step(np.zeros(2, np.float32))
        turns.append(obs["odometry"][1].copy())
    np.testing.assert_array_equal(turns[0], turns[1])
    assert not np.allclose(turns[0], turns[2])
    assert np.hypot(*turns[0][:2]) > 0.02  # it moved; the agent's robot (stopped) did not
    np.testing.assert_allclose(obs["odometry"][0], 0.0, atol=1e-3)


def test_crlb_reward_improves_as_the_agent_moves():
    env = RelativePoseEnv(reward="crlb")
    env.reset(seed=0)
    rewards = [env.step(np.float32([0.6, 0.2]))[1] for _ in range(100)]
    assert rewards[0] == -env.cap  # one range after the first step cannot fix three unknowns
    assert -0.1 < rewards[-1] < 0 and rewards[-1] > rewards[20]


def test_crlb_matches_monte_carlo_of_the_linearised_problem():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 6, 60)
    a = np.column_stack([0.3 * np.cos(t), 0.3 * np.sin(t)])
    b = np.column_stack([0.1 * t, 0.05 * t**1.5])
    theta = np.array([0.8, 0.2, 2.0])
    sigma = 0.02
    bound = partner_position_crlb(theta, a, b, sigma, b[-1])
    # Gauss-Newton from the truth on noisy ranges: its spread approaches the bound.
    c, s = np.cos(theta[2]), np.sin(theta[2])
    d0 = np.linalg.norm(a - (theta[:2] + b @ np.array([[c, -s], [s, c]]).T), axis=1)
    errs = []
    for _ in range(300):
        d = d0 + sigma * rng.standard_normal(len(t))
        x = theta.copy()
        for _ in range(5):
            c, s = np.cos(x[2]), np.sin(x[2])
            q = x[:2] + b @ np.array([[c, -s], [s, c]]).T
            diff = q - a
            r = np.linalg.norm(diff, axis=1)
            e = diff / r[:, None]
            jac = np.column_stack(
                [e, np.einsum("ti,ti->t", e, b @ np.array([[-s, -c], [c, -s]]).T)]
            )
            x -= np.linalg.lstsq(jac, r - d, rcond=None)[0]
        errs.append(partner_position_error(x, theta, b[-1]))
    assert np.sqrt(np.mean(np.square(errs))) == pytest.approx(bound, rel=0.15)


def test_error_reward_with_the_range_estimator():
    env = RelativePoseEnv(reward="error")
    env.reset(seed=0)
    for _ in range(120):
        obs, reward, terminated, truncated, info = env.step(np.float32([0.6, 0.2]))
    assert not terminated
    assert info["error"] == -reward < 0.1
    assert np.all(np.isfinite(info["estimate"]))
