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

    With ``flat_observations=True`` an agent's observation is one float32 ``Box``: its rows
    in the same key order (sorted by name), masks as 0.0 / 1.0, as
    ``gymnasium.spaces.flatten`` of its ``Dict`` observation would give (key -> slice in
    ``observation_slices``). That is the form SuperSuit's ``pettingzoo_env_to_vec_env_v1`` and
    ``concat_vec_envs_v1`` hand to Stable-Baselines3's ``MlpPolicy`` (they need every agent to
    have the same spaces: a team of one robot kind). ``flat_actions`` is accepted and changes
    nothing: every agent's action already is one ``Box``.

    Every agent gets the team reward and the same ``terminated``/``truncated`` flags; when the
    episode ends all agents leave ``agents`` together, and ``step`` raises
    :class:`gymnasium.error.ResetNeeded` until the next ``reset``. ``infos[agent]`` holds the
    robot's true planar pose (``true_pose``) and, after a step, whether it ``collided``.

    An action of the wrong shape, with a NaN / inf entry, or for an unknown agent raises
    ``ValueError`` naming the agent, before anything is commanded.

    ``kwargs`` go to :class:`~teamloc.envs.team.TeamLocalizationEnv` (scenario, reward,
    render_mode, ...).
    """

    metadata = {"name": "teamloc_team_v0", "render_modes": ["rgb_array", "rerun"]}

    def __init__(self, flat_observations: bool = False, **kwargs: Any) -> None:
        kwargs.pop("flat_actions", None)  # agents' actions are Boxes either way
        self.flat_observations = bool(flat_observations)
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
            rows = spaces.Dict({k: _row_space(team_obs[k], i) for k in self._keys})
            self._obs_spaces[name] = _flat_space(rows) if self.flat_observations else rows
            dim = 3 if self._is_air[i] else 2
            self._act_spaces[name] = spaces.Box(-1.0, 1.0, (dim,), np.float32)
        self.observation_slices, start = {}, 0
        for k in self._keys:
            width = int(np.prod(team_obs[k].shape[1:]))
            self.observation_slices[k] = slice(start, start + width)
            start += width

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
        """Step the team with each agent's action (zeros for a live agent without one).

        Raises
        ------
        ValueError
            An unknown agent, or an action that is not a finite array of the agent's shape.
        gymnasium.error.ResetNeeded
            Before ``reset``, or after the episode ended.
        """
        team = self.env.world.team
        unknown = [a for a in actions if a not in self._act_spaces]
        if unknown:
            raise ValueError(
                f"actions name unknown agent {unknown[0]!r}; agents are {self.possible_agents}"
            )
        act: dict[str, np.ndarray] = {}
        if len(team.ground):
            act["wheels"] = np.zeros((len(team.ground), 2))
        if len(team.air):
            act["quad_velocity"] = np.zeros((len(team.air), 3))
        for i, name in enumerate(self.possible_agents):
            if name in actions:
                key = "quad_velocity" if self._is_air[i] else "wheels"
                act[key][self._slot[i]] = self._agent_action(name, actions[name])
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

    def _agent_action(self, name: str, value: Any) -> np.ndarray:
        shape = self._act_spaces[name].shape
        what = "x/y/z velocity set-point" if shape == (3,) else "left/right wheel speeds"
        try:
            # None became a 0-d NaN and complex values lost their imaginary part.
            if value is None or np.iscomplexobj(value):
                raise TypeError
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            kind = type(value).__name__
            if isinstance(value, np.ndarray):
                kind = f"an array of {value.dtype}"
            raise ValueError(
                f"action of agent {name!r} must be a real numeric array of shape {shape} "
                f"({what}), got {kind}"
            ) from None
        if arr.shape != shape:
            raise ValueError(
                f"action of agent {name!r} must have shape {shape} ({what}), got {arr.shape}"
            )
        if not np.isfinite(arr).all():
            raise ValueError(
                f"action of agent {name!r} is not finite ({arr.tolist()}): {what} must be "
                "finite (values outside [-1, 1] are clipped)"
            )
        return arr

    def _split(self, obs: dict[str, np.ndarray]) -> dict[str, Any]:
        out = {}
        for i, name in enumerate(self.possible_agents):
            if name not in self.agents:
                continue
            if self.flat_observations:
                out[name] = np.concatenate(
                    [np.asarray(obs[k][i], np.float32).ravel() for k in self._keys]
                )
            else:
                out[name] = {k: obs[k][i].copy() for k in self._keys}
        return out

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


def _flat_space(rows: spaces.Dict) -> spaces.Box:
    """One float32 Box of a Dict of 1-D Box and MultiBinary spaces, in its key order."""
    low, high = [], []
    for space in rows.spaces.values():
        if isinstance(space, spaces.MultiBinary):
            low.append(np.zeros(space.shape, np.float32))
            high.append(np.ones(space.shape, np.float32))
        else:
            low.append(np.asarray(space.low, np.float32))
            high.append(np.asarray(space.high, np.float32))
    return spaces.Box(np.concatenate(low), np.concatenate(high), dtype=np.float32)


def _row_space(space: spaces.Space, i: int) -> spaces.Space:
    """Row ``i`` of a 2-D Box or MultiBinary space."""
    if isinstance(space, spaces.MultiBinary):
        return spaces.MultiBinary(int(space.n[1]))
    assert isinstance(space, spaces.Box)
    return spaces.Box(space.low[i], space.high[i], space.shape[1:], space.dtype)
