"""RL libraries on the environments: Stable-Baselines3's checker and PPO, and SuperSuit's vector
envs of the PettingZoo view (optional: ``pip install teamloc[rl]``)."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402

# Mesa's software EGL (llvmpipe, behind the rgb_array tests) and triton's bundled LLVM clash:
# importing triton after an EGL context exists segfaults, and torch imports it (through
# torch._dynamo) when PPO makes its optimizer. Import it here, at collection, before any test
# renders.
import torch._dynamo  # noqa: E402, F401
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402

from teamloc.envs import RELPOSE_SCENARIO, RelativePoseEnv, TeamLocalizationEnv  # noqa: E402

FLAT = {"flat_actions": True, "flat_observations": True}


@pytest.fixture(autouse=True)
def one_torch_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda sc: TeamLocalizationEnv(scenario=sc["small"], **FLAT), id="small"),
        pytest.param(lambda sc: TeamLocalizationEnv(scenario=sc["mixed"], **FLAT), id="mixed"),
        pytest.param(
            lambda sc: TeamLocalizationEnv(scenario=sc["small"], observe_estimate=True, **FLAT),
            id="estimate",
        ),
        pytest.param(lambda sc: TeamLocalizationEnv(**FLAT), id="default"),
        pytest.param(
            lambda sc: RelativePoseEnv(scenario={**RELPOSE_SCENARIO, "duration": 1.0}, **FLAT),
            id="relpose",
        ),
    ],
)
def test_sb3_check_env_passes_without_warnings(make, small, mixed):
    env = make({"small": small, "mixed": mixed})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)


def test_sb3_check_env_warns_on_the_default_dict_spaces(small):
    """Why the flat options exist: SB3 takes neither the Dict action nor (N, N) arrays."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(TeamLocalizationEnv(scenario=small))
    messages = " ".join(str(w.message) for w in caught)
    assert "observation azimuth has an unconventional shape" in messages
    assert "action space is not based off a numpy array" in messages


def test_ppo_trains_on_the_flat_team_env(small):
    env = gym.make("teamloc/TeamLocalization-v0", scenario=small, **FLAT)
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))
    env.step(action)


def test_ppo_trains_on_the_flat_relative_pose_env():
    env = RelativePoseEnv(scenario={**RELPOSE_SCENARIO, "duration": 2.0}, reward="crlb", **FLAT)
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512


def test_supersuit_vector_envs_of_the_parallel_view(small):
    ss = pytest.importorskip("supersuit")
    pytest.importorskip("pettingzoo")
    from teamloc.envs import parallel_env

    par = parallel_env(scenario=small, flat_observations=True)
    venv = ss.pettingzoo_env_to_vec_env_v1(par)
    venv = ss.concat_vec_envs_v1(venv, 2, num_cpus=0, base_class="stable_baselines3")
    assert venv.num_envs == 8  # 2 copies x 4 robots
    assert venv.observation_space == par.observation_space("epuck0")
    obs = venv.reset()
    assert obs.shape == (8, *par.observation_space("epuck0").shape) and obs.dtype == np.float32
    venv.action_space.seed(0)
    for step in range(20):  # the episodes (1 s at 20 Hz) end together after 20 steps
        obs, reward, done, _ = venv.step(np.stack([venv.action_space.sample() for _ in range(8)]))
        assert reward.shape == (8,) and done.all() == (step == 19)
    # PPO on the robots as 8 parallel agents (ConcatVecEnv has no seed(): no seed= here).
    torch.manual_seed(0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, device="cpu")
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    venv.close()
