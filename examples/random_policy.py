"""Random actions in ``teamloc/TeamLocalization-v0``: one episode in one env, then the same in
an ``AsyncVectorEnv`` with two worker processes.

    .venv/bin/python examples/random_policy.py
"""

import gymnasium as gym
import numpy as np

import teamloc.envs  # noqa: F401  (registers the ids)


def one_episode(seed: int = 0) -> None:
    env = gym.make("teamloc/TeamLocalization-v0")
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    rewards, done = [], False
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        rewards.append(reward)
        done = terminated or truncated
    how = "collision or exit" if terminated else "time limit"
    print(
        f"single env: {len(rewards)} steps ({how}), mean reward {np.mean(rewards):.2f} "
        f"independent cycles, {info['components']} component(s) at the end"
    )
    env.close()


def vector_episodes(steps: int = 100) -> None:
    # The module-prefixed id also registers the envs in workers that start a fresh interpreter
    # (the "spawn" and "forkserver" start methods).
    make = [lambda: gym.make("teamloc.envs:teamloc/TeamLocalization-v0")] * 2
    envs = gym.vector.AsyncVectorEnv(make)
    envs.reset(seed=[1, 2])
    envs.action_space.seed(0)
    total = np.zeros(envs.num_envs)
    for _ in range(steps):
        _, reward, _, _, _ = envs.step(envs.action_space.sample())
        total += reward
    print(f"2 async workers, {steps} steps each: mean reward per env {total / steps}")
    envs.close()


if __name__ == "__main__":  # AsyncVectorEnv starts worker processes: keep the guard
    one_episode()
    vector_episodes()
