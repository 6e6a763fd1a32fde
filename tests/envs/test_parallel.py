"""The PettingZoo ParallelEnv view (optional extra)."""

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from gymnasium import spaces  # noqa: E402
from gymnasium.error import ResetNeeded  # noqa: E402
from pettingzoo.test import parallel_api_test  # noqa: E402

from teamloc.envs import TeamLocalizationEnv, parallel_env  # noqa: E402


@pytest.mark.parametrize("scenario", ["small", "mixed"])
def test_parallel_api(scenario, request):
    env = parallel_env(scenario=request.getfixturevalue(scenario))
    parallel_api_test(env, num_cycles=50)


def test_agents_see_their_own_rows_and_command_their_own_robot(mixed):
    par = parallel_env(scenario=mixed)
    team = TeamLocalizationEnv(scenario=mixed)
    obs, infos = par.reset(seed=4)
    team_obs, _ = team.reset(seed=4)
    names = par.possible_agents
    assert names == ["epuck0", "epuck1", "epuck2", "quadrotor3", "quadrotor4"]
    assert par.action_space("epuck0").shape == (2,) and par.action_space("quadrotor3").shape == (3,)
    actions = {name: par.action_space(name).sample() for name in names}
    obs, rewards, terms, truncs, infos = par.step(actions)
    team_action = {
        "wheels": np.stack([actions[n] for n in names[:3]]),
        "quad_velocity": np.stack([actions[n] for n in names[3:]]),
    }
    team_obs, team_reward, *_ = team.step(team_action)
    for i, name in enumerate(names):
        for key, value in obs[name].items():
            np.testing.assert_array_equal(value, team_obs[key][i], err_msg=f"{name} {key}")
        assert rewards[name] == team_reward
        assert infos[name]["true_pose"].shape == (3,)
    assert set(obs) == set(rewards) == set(terms) == set(truncs) == set(names)


def test_all_agents_leave_together_at_the_end(small):
    par = parallel_env(scenario=small)
    par.reset(seed=0)
    for _ in range(20):
        _, _, _, truncs, _ = par.step({a: par.action_space(a).sample() for a in par.agents})
    assert all(truncs.values()) and par.agents == []


def test_flat_observations_are_the_agents_rows_in_one_box(mixed):
    par = parallel_env(scenario=mixed, flat_observations=True, flat_actions=True)
    plain = parallel_env(scenario=mixed)
    parallel_api_test(par, num_cycles=5)
    obs, _ = par.reset(seed=2)
    rows, _ = plain.reset(seed=2)
    for name in par.possible_agents:
        space = par.observation_space(name)
        assert isinstance(space, spaces.Box) and space.dtype == np.float32
        assert space.contains(obs[name])
        np.testing.assert_array_equal(
            obs[name], spaces.flatten(plain.observation_space(name), rows[name])
        )
        s = par.observation_slices["odometry"]
        np.testing.assert_array_equal(obs[name][s], rows[name]["odometry"])
    assert par.action_space("quadrotor3").shape == (3,)  # flat_actions changes nothing


def test_bad_agent_actions_are_named_and_nothing_is_commanded(mixed):
    par = parallel_env(scenario=mixed)
    par.reset(seed=0)
    stop = {a: np.zeros(par.action_space(a).shape, np.float32) for a in par.agents}
    with pytest.raises(ValueError, match=r"agent 'epuck1' must have shape \(2,\).*got \(3,\)"):
        par.step({**stop, "epuck1": np.zeros(3, np.float32)})
    with pytest.raises(ValueError, match="agent 'quadrotor4' is not finite"):
        par.step({**stop, "quadrotor4": np.float32([0.0, np.nan, 0.0])})
    with pytest.raises(ValueError, match="unknown agent 'epuck9'"):
        par.step({**stop, "epuck9": np.zeros(2, np.float32)})
    with pytest.raises(ValueError, match="'epuck1' must be a real numeric.*array of complex128"):
        par.step({**stop, "epuck1": np.zeros(2, complex)})
    with pytest.raises(ValueError, match="'epuck1' must be a real numeric.*got NoneType"):
        par.step({**stop, "epuck1": None})
    assert par.env.steps == 0


def test_step_after_the_episode_ended_raises(small):
    par = parallel_env(scenario=small)
    par.reset(seed=0)
    for _ in range(20):
        par.step({a: np.zeros(2, np.float32) for a in par.agents})
    assert par.agents == []
    with pytest.raises(ResetNeeded):
        par.step({})
