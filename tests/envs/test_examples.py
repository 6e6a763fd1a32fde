"""The example policies produce valid actions from observations alone."""

import importlib.util
from pathlib import Path

from teamloc.envs import TeamLocalizationEnv

EXAMPLES = Path(__file__).parents[2] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_keep_in_sight_actions_are_in_the_action_space(small):
    policies = load("policies")
    env = TeamLocalizationEnv(scenario=small)
    obs, _ = env.reset(seed=0)
    policy = policies.KeepInSight()
    for _ in range(10):
        action = policy(env.action_space, obs)
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)
