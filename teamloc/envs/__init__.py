"""teamloc.envs: gymnasium (and PettingZoo) environments over the simulated team.

Importing this package registers

* ``teamloc/TeamLocalization-v0`` (:class:`TeamLocalizationEnv`): one agent drives the team
  and is rewarded for keeping it localizable (or its orientation estimate accurate);
* ``teamloc/RelativePose-v0`` (:class:`RelativePoseEnv`): one e-puck drives so that its range
  and odometry make the relative pose to a second, circling e-puck well conditioned.

``gym.make("teamloc/TeamLocalization-v0", scenario=path_or_dict, render_mode=...)`` after
``import teamloc.envs``, or without the import as
``gym.make("teamloc.envs:teamloc/TeamLocalization-v0")`` (gymnasium 1.x imports the module
named before the colon; it has no plugin entry points any more).

For RL libraries that take one ``Box`` each way (Stable-Baselines3), pass
``flat_actions=True, flat_observations=True``: their layouts are in the env docstrings and in
``env.action_slices`` / ``env.observation_slices``. The envs pickle and ``copy.deepcopy``.

:func:`parallel_env` gives the PettingZoo ``ParallelEnv`` view (one agent per robot; needs
the ``pettingzoo`` extra).

Rendering: on Linux ``MUJOCO_GL`` defaults to ``egl`` (headless offscreen rendering) when it is
not set before this package — and with it MuJoCo — is first imported.
"""

from __future__ import annotations

import os
import sys
from typing import Any

if sys.platform.startswith("linux"):
    # MuJoCo picks its OpenGL backend when it is first imported.
    os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register, registry  # noqa: E402

from teamloc.envs.relpose import RELPOSE_SCENARIO, RelativePoseEnv  # noqa: E402
from teamloc.envs.team import TEAM_SCENARIO, TeamLocalizationEnv  # noqa: E402

__all__ = [
    "RELPOSE_SCENARIO",
    "TEAM_SCENARIO",
    "RelativePoseEnv",
    "TeamLocalizationEnv",
    "parallel_env",
    "register_envs",
]

ENV_IDS = ("teamloc/TeamLocalization-v0", "teamloc/RelativePose-v0")


def register_envs() -> None:
    """Register the environments with gymnasium (idempotent; done on import)."""
    for env_id, entry in zip(
        ENV_IDS,
        ("teamloc.envs.team:TeamLocalizationEnv", "teamloc.envs.relpose:RelativePoseEnv"),
        strict=True,
    ):
        if env_id not in registry:
            register(id=env_id, entry_point=entry)


def parallel_env(**kwargs: Any):
    """The PettingZoo ``ParallelEnv`` view of ``TeamLocalization-v0`` (see
    :class:`teamloc.envs.parallel.TeamParallelEnv`); ``kwargs`` go to the gymnasium env."""
    from teamloc.envs.parallel import TeamParallelEnv

    return TeamParallelEnv(**kwargs)


register_envs()
