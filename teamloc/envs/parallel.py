"""PettingZoo ``ParallelEnv`` view of ``TeamLocalization-v0``: every robot is an agent.

Needs the optional ``pettingzoo`` extra (``pip install teamloc[pettingzoo]``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from teamloc.envs.team import TeamLocalizationEnv
from teamloc.sim.recording import is_ground


class TeamParallelEnv(ParallelEnv):
    """One agent per robot, named as in the scenario, sharing the team's reward.

    Agent ``i``'s observation is row ``i`` of every array of the team observation (see
    :class:`~teamloc.envs.team.TeamLocalizationEnv`): what it measured itself — azimuth,
    elevation and range of each robot (N,) with masks, landmark bearings (L,) with a mask,
    and its own odometry (4,). Its action is its own command: ``Box(-1, 1, (2,))`` wheel
    speeds for an e-puck, ``Box(-1, 1, (3,))`` velocity set-point for a quadrotor (same
    scaling as the team env). A live agent missing from the action dict gets zeros (stop).

    Every agent gets the team reward and the same ``terminated``/``truncated`` flags; when the
    episode ends all agents leave ``agents`` together. ``infos[agent]`` holds the robot's true
    planar pose (``true_pose``) and, after a step, whether it ``collided``.

    ``kwargs`` go to :class:`~teamloc.envs.team.TeamLocalizationEnv` (scenario, reward,
    render_mode, ...).
    """

    metadata = {"name": "teamloc_team_v0", "render_modes": ["rgb_array", "rerun"]}

    def __init__(self, **kwargs: Any) -> None:
        self.env = TeamLocalizationEnv(**kwargs)
        team = self.env.world.team
        self.possible_agents = list(team.names)
        self.agents: list[str] = []
        self.render_mode = self.env.render_mode
        self.metadata = {**type(self).metadata, "render_fps": self.env.metadata["render_fps"]}
        # Position of each robot within its kind's action array.
        self._slot = np.zeros(team.n, dtype=int)
        self._slot[team.ground] = np.arange(len(team.ground))
        self._slot[team.air] = np.arange(len(team.air))
        self._is_air = ~is_ground(team.kinds)
        team_obs = self.env.observation_space
        # Every array of the team observation is per robot: agent i gets row i of each.
        self._keys = list(team_obs.spaces)
        # Built once: PettingZoo wants the same space object on every call.
        self._obs_spaces = {}
        self._act_spaces = {}
        for i, name in enumerate(self.possible_agents):
            self._obs_spaces[name] = spaces.Dict(
                {k: _row_space(team_obs[k], i) for k in self._keys}
            )
            dim = 3 if self._is_air[i] else 2
            self._act_spaces[name] = spaces.Box(-1.0, 1.0, (dim,), np.float32)

    def observation_space(self, agent: str) -> spaces.Dict:
        """The agent's rows of the team observation space."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """Wheel speeds (e-puck) or a velocity set-point (quadrotor), in [-1, 1]."""
        return self._act_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, dict[str, Any]]]:
        """Reset the team env; every agent is live again."""
        obs, info = self.env.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        return self._split(obs), self._split_info(info)

    def step(self, actions: dict[str, np.ndarray]):
        """Step the team with each agent's action (zeros for a live agent without one)."""
        team = self.env.world.team
        act: dict[str, np.ndarray] = {}
        if len(team.ground):
            act["wheels"] = np.zeros((len(team.ground), 2), np.float32)
        if len(team.air):
            act["quad_velocity"] = np.zeros((len(team.air), 3), np.float32)
        for i, name in enumerate(self.possible_agents):
            if name in actions:
                key = "quad_velocity" if self._is_air[i] else "wheels"
                act[key][self._slot[i]] = actions[name]
        obs, reward, terminated, truncated, info = self.env.step(act)
        agents = self.agents
        out = (
            self._split(obs),
            dict.fromkeys(agents, float(reward)),
            dict.fromkeys(agents, terminated),
            dict.fromkeys(agents, truncated),
            self._split_info(info),
        )
        if terminated or truncated:
            self.agents = []
        return out

    def render(self) -> np.ndarray | None:
        """The team env's frame."""
        return self.env.render()

    def close(self) -> None:
        """Close the team env."""
        self.env.close()

    def _split(self, obs: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
        return {
            name: {k: obs[k][i].copy() for k in self._keys}
            for i, name in enumerate(self.possible_agents)
            if name in self.agents
        }

    def _split_info(self, info: dict[str, Any]) -> dict[str, dict[str, Any]]:
        out = {}
        for i, name in enumerate(self.possible_agents):
            if name not in self.agents:
                continue
            d: dict[str, Any] = {"true_pose": info["true_poses"][i]}
            if "collided" in info:
                d["collided"] = bool(info["collided"][i])
            out[name] = d
        return out


def _row_space(space: spaces.Space, i: int) -> spaces.Space:
    """Row ``i`` of a 2-D Box or MultiBinary space."""
    if isinstance(space, spaces.MultiBinary):
        return spaces.MultiBinary(int(space.n[1]))
    assert isinstance(space, spaces.Box)
    return spaces.Box(space.low[i], space.high[i], space.shape[1:], space.dtype)
