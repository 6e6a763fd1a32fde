"""The environments pickle and deep-copy with their whole state: a copy made mid-episode goes on
exactly like the original."""

import copy
import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from teamloc.envs import RELPOSE_SCENARIO, RelativePoseEnv, TeamLocalizationEnv

ROUND_TRIPS = {
    "pickle": lambda env: pickle.loads(pickle.dumps(env)),
    "deepcopy": copy.deepcopy,
}


def assert_same(a, b):
    """Equal step results or observations (dicts, arrays, floats, infos) entry by entry."""
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_same(a[k], b[k])
    elif isinstance(a, tuple):
        for x, y in zip(a, b, strict=True):
            assert_same(x, y)
    else:
        np.testing.assert_array_equal(a, b)


def actions(space, n, seed=0):
    space.seed(seed)
    return [space.sample() for _ in range(n)]


@pytest.mark.parametrize("how", ROUND_TRIPS)
@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda sc: TeamLocalizationEnv(scenario=sc["mixed"]), id="mixed-team"),
        pytest.param(
            lambda sc: TeamLocalizationEnv(
                scenario=sc["small"], reward="localization", observe_estimate=True
            ),
            id="localizer",
        ),
        pytest.param(
            lambda sc: TeamLocalizationEnv(
                scenario=sc["small"], flat_actions=True, flat_observations=True
            ),
            id="flat",
        ),
        pytest.param(
            lambda sc: RelativePoseEnv(scenario={**RELPOSE_SCENARIO, "duration": 1.0}),
            id="relpose",
        ),
    ],
)
def test_a_copy_mid_episode_continues_like_the_original(make, how, small, mixed):
    env = make({"small": small, "mixed": mixed})
    env.reset(seed=0)
    for a in actions(env.action_space, 4, seed=1):
        env.step(a)
    clone = ROUND_TRIPS[how](env)
    assert clone.world.data is not env.world.data
    assert isinstance(clone.world.spec, mujoco.MjSpec)  # rebuilt from the scenario
    # Same observations, rewards, flags and infos for the same actions: the MuJoCo state
    # (quadrotor controllers included), the noise streams and the estimators came along.
    for a in actions(env.action_space, 5, seed=2):
        assert_same(clone.step(a), env.step(a))
    # The env's own generator too: the next unseeded episodes match.
    assert_same(clone.reset(), env.reset())


def test_the_copy_is_independent_of_the_original(small):
    env = TeamLocalizationEnv(scenario=small)
    env.reset(seed=3)
    clone = copy.deepcopy(env)
    for a in actions(clone.action_space, 3):
        clone.step(a)
    assert env.steps == 0 and env.world.time == 0.0 and clone.world.time > 0


@pytest.mark.parametrize("how", ROUND_TRIPS)
def test_fresh_and_wrapped_envs_round_trip(small, how):
    fresh = ROUND_TRIPS[how](TeamLocalizationEnv(scenario=small))
    assert_same(fresh.reset(seed=4), TeamLocalizationEnv(scenario=small).reset(seed=4))
    wrapped = gym.make("teamloc/TeamLocalization-v0", scenario=small, max_episode_steps=6)
    wrapped.reset(seed=0)
    for a in actions(wrapped.action_space, 3):
        wrapped.step(a)
    clone = ROUND_TRIPS[how](wrapped)
    for a in actions(wrapped.action_space, 3, seed=5):
        assert_same(clone.step(a), wrapped.step(a))  # the TimeLimit count came along too


def test_a_rendering_env_copies_and_renders_the_same_frame(small):
    env = TeamLocalizationEnv(scenario=small, render_mode="rgb_array", render_size=(48, 64))
    env.reset(seed=0)
    frame = env.render()
    clone = copy.deepcopy(env)  # the renderer is not copied; the copy makes its own
    np.testing.assert_array_equal(clone.render(), frame)
    env.close()
    clone.close()
