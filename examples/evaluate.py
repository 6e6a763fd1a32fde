"""Evaluate policies: mean reward and localization error.

``TeamLocalization-v0`` (cycle-count reward): the localization error is that of the orientation
estimate a team could compute from the observation alone,
:func:`teamloc.estimators.orientation.synchronize` on each tick's mutual bearings, compared with
the true headings in ``info`` (robots not connected to robot 0 count as an uninformed guess,
pi / sqrt(3) rad).

``RelativePose-v0`` (estimate-error reward): the error of robot 1's position placed by the
range + odometry relative-pose estimate, at the end of the episode.

    .venv/bin/python examples/evaluate.py [--episodes 3] [--steps 200]
"""

import argparse

import gymnasium as gym
import numpy as np
from policies import KeepInSight, random_policy

import teamloc.envs  # noqa: F401  (registers the ids)
from teamloc.envs.rewards import mutual_edges, orientation_error


def heading_error(obs: dict[str, np.ndarray], info: dict) -> float:
    """RMS orientation error [rad] of the estimate from this observation."""
    n = len(obs["azimuth"])
    edges = mutual_edges(obs["bearing_mask"].astype(bool))
    az = obs["azimuth"].astype(float)
    rms, _ = orientation_error(
        n,
        edges,
        az[edges[:, 0], edges[:, 1]],
        az[edges[:, 1], edges[:, 0]],
        info["true_poses"][:, 2],
    )
    return rms


def evaluate(policy, episodes: int, steps: int) -> dict[str, float]:
    env = gym.make("teamloc/TeamLocalization-v0", max_episode_steps=steps)
    rewards, errors, lengths = [], [], []
    for episode in range(episodes):
        obs, info = env.reset(seed=episode)
        env.action_space.seed(episode)
        done, k = False, 0
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(env.action_space, obs))
            rewards.append(reward)
            errors.append(heading_error(obs, info))
            done, k = terminated or truncated, k + 1
        lengths.append(k)
    env.close()
    return {
        "reward": float(np.mean(rewards)),
        "heading_error_deg": float(np.rad2deg(np.mean(errors))),
        "episode_length": float(np.mean(lengths)),
    }


def drive_in_arcs(space, obs) -> np.ndarray:
    """RelativePose heuristic: forward on alternating left and right arcs, so that the path
    is neither straight nor parallel to the partner's (both leave the pose ambiguous)."""
    left = (obs["odometry"][0, 2] % (2 * np.pi)) < np.pi
    return np.float32([0.3, 0.7]) if left else np.float32([0.7, 0.3])


def evaluate_relpose(policy, episodes: int, steps: int) -> dict[str, float]:
    env = gym.make("teamloc/RelativePose-v0", max_episode_steps=steps)
    rewards, final = [], []
    for episode in range(episodes):
        obs, info = env.reset(seed=episode)
        env.action_space.seed(episode)
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(env.action_space, obs))
            rewards.append(reward)
            done = terminated or truncated
        final.append(info["error"])
    env.close()
    return {"reward": float(np.mean(rewards)), "final_error_m": float(np.mean(final))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--steps", type=int, default=200, help="steps per episode at most")
    args = parser.parse_args()
    print(f"{'policy':<14} {'mean reward':>12} {'heading RMS error':>18} {'episode length':>15}")
    for name, policy in (("random", random_policy), ("keep-in-sight", KeepInSight())):
        r = evaluate(policy, args.episodes, args.steps)
        print(
            f"{name:<14} {r['reward']:>12.2f} {r['heading_error_deg']:>16.2f} deg "
            f"{r['episode_length']:>15.0f}"
        )
    print(f"\nRelativePose-v0 {'':<6} {'mean reward':>12} {'final position error':>21}")
    for name, policy in (("random", random_policy), ("arcs", drive_in_arcs)):
        r = evaluate_relpose(policy, args.episodes, args.steps)
        print(f"{name:<22} {r['reward']:>12.3f} {r['final_error_m']:>19.3f} m")


if __name__ == "__main__":
    main()
