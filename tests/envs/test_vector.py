"""The environments in gymnasium's vector envs (in-process and in worker processes)."""

import functools

import gymnasium as gym
import numpy as np

import teamloc.envs  # noqa: F401

# The module prefix makes the id resolvable in a fresh worker process that never imported
# teamloc.envs (the "spawn" context starts one).
ENV_ID = "teamloc.envs:teamloc/TeamLocalization-v0"


def make_fns(scenario, n):
    return [functools.partial(gym.make, ENV_ID, scenario=scenario) for _ in range(n)]


def single_rollout(scenario, seed, actions):
    env = gym.make(ENV_ID, scenario=scenario)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        out.append(env.step(a)[0])
    return out


def batched_actions(space, steps):
    space.seed(0)
    return [space.sample() for _ in range(steps)]


def check_vector_env(venv, scenario):
    steps = 4
    actions = batched_actions(venv.action_space, steps)
    obs, _ = venv.reset(seed=[11, 12])
    assert obs["azimuth"].shape == (2, 4, 4) and obs["azimuth"].dtype == np.float32
    batches = [obs]
    for a in actions:
        obs, reward, terminated, truncated, info = venv.step(a)
        assert reward.shape == (2,) and terminated.shape == truncated.shape == (2,)
        assert info["true_poses"].shape == (2, 4, 3)
        batches.append(obs)
    for env_index, seed in enumerate((11, 12)):
        mine = [{k: v[env_index] for k, v in a.items()} for a in actions]
        for batch, single in zip(batches, single_rollout(scenario, seed, mine), strict=True):
            for k in single:
                np.testing.assert_array_equal(batch[k][env_index], single[k], err_msg=k)


def test_sync_vector_env_matches_single_envs(small):
    venv = gym.vector.SyncVectorEnv(make_fns(small, 2))
    check_vector_env(venv, small)
    venv.close()


def test_async_vector_env_matches_single_envs(small):
    venv = gym.vector.AsyncVectorEnv(make_fns(small, 2), context="spawn")
    try:
        check_vector_env(venv, small)
    finally:
        venv.close()


def test_vector_env_autoresets_after_truncation(small):
    venv = gym.vector.SyncVectorEnv(make_fns(small, 2))
    venv.reset(seed=0)
    zero = {"wheels": np.zeros((2, 4, 2), np.float32)}
    truncated = [venv.step(zero)[3] for _ in range(21)]
    assert truncated[19].all() and not truncated[18].any() and not truncated[20].any()
    venv.close()
