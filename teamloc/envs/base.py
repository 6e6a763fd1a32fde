"""Machinery shared by the environments: one :class:`~teamloc.sim.world.World` per env, seeding,
termination checks, offscreen rendering and rerun episode logs.

A subclass defines its spaces in ``__init__`` (after calling ``super().__init__``) and three
hooks: :meth:`WorldEnv._apply_action` (commands for one control period),
:meth:`WorldEnv._observation` and :meth:`WorldEnv._reward`. One env step is one control period
of the scenario (``1 / control_rate`` seconds). Observations are built from the sensing tick at
the end of the step (``World.last_measurement`` and the odometry), never from the simulator's
true state, which only feeds ``info``, rewards and the termination checks.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from teamloc.geometry import yaw_of
from teamloc.sim.scenario import Scenario, load_scenario
from teamloc.sim.sensors.odometry import odometry_high
from teamloc.sim.sensors.range import range_high
from teamloc.sim.world import World

ScenarioLike = Scenario | str | os.PathLike | dict[str, Any]


def odometry_bound(scenario: Scenario) -> float:
    """Half-width [m] of the odometry position boxes: twice the arena's largest extent.

    Dead reckoning stays within the arena plus its drift; the bound is never reached in
    practice, and values beyond it are clipped so that observations stay inside the space.
    """
    return odometry_high(scenario.layout)


def range_bound(scenario: Scenario) -> float:
    """Upper end [m] of the range box: the sensor's reach plus bias and six noise sigmas."""
    return range_high(scenario.sensors.range)


class WorldEnv(gym.Env[dict[str, np.ndarray], Any]):
    """Base class: a scenario's world stepped one control period per env step.

    Episodes are truncated when the scenario's ``duration`` is reached.

    Parameters
    ----------
    scenario : Scenario, str, os.PathLike or dict, optional
        Scenario file, dict or :class:`Scenario` (``None``: the subclass default).
    render_mode : str, optional
        ``None``, ``"rgb_array"`` (an (H, W, 3) ``uint8`` frame from MuJoCo's offscreen
        renderer; needs ``MUJOCO_GL=egl`` or ``osmesa`` without a display) or ``"rerun"``
        (every episode is written to ``rrd_dir`` as a rerun ``.rrd`` file when it ends, or at
        the next ``reset``/``close``; ``render()`` returns ``None``).
    terminate_on_collision : bool
        End the episode when a robot touches another robot, a wall, a pillar or a landmark
        beacon (any contact not with the floor).
    terminate_on_exit : bool
        End the episode when a robot leaves the arena's box (floor extent, from the floor to
        the arena's height).
    render_size : tuple of int
        (height, width) of ``rgb_array`` frames in pixels (at most 960 x 1280).
    rrd_dir : str or os.PathLike
        Folder for the ``"rerun"`` episode logs.

    Raises
    ------
    ValueError
        An unknown ``render_mode``.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "rerun"], "render_fps": 20}
    default_scenario: dict[str, Any]

    def __init__(
        self,
        scenario: ScenarioLike | None = None,
        render_mode: str | None = None,
        terminate_on_collision: bool = True,
        terminate_on_exit: bool = True,
        render_size: tuple[int, int] = (360, 480),
        rrd_dir: str | os.PathLike = "rerun_episodes",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        source = self.default_scenario if scenario is None else scenario
        self.scenario = source if isinstance(source, Scenario) else load_scenario(source)
        self.world = World(self.scenario)
        self.render_mode = render_mode
        self.terminate_on_collision = terminate_on_collision
        self.terminate_on_exit = terminate_on_exit
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.rrd_dir = Path(rrd_dir)
        # Per-instance copy: the frame rate is the scenario's control rate.
        self.metadata = {**type(self).metadata, "render_fps": self.scenario.control_rate}
        self.dt = 1.0 / self.scenario.control_rate
        self.max_steps = int(np.ceil(self.world.total_steps / self.world.steps_per_control))

        model = self.world.model
        self._floor = model.geom("floor").id
        self._geom_robot = self.world.team.geom_robot
        self._half = np.asarray(self.scenario.layout.size, dtype=float) / 2
        # The arena's box (floor extent, a little below the floor up to the arena's height).
        self._box = np.array([[*-self._half, -0.05], [*self._half, self.scenario.layout.height]])
        self._renderer: mujoco.Renderer | None = None
        self._camera = self._overview_camera()
        self._episode = 0
        self._unlogged_steps = 0
        self.steps = 0

    # --- gymnasium API ---------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode.

        The scenario fixes the arena and the start poses; the episode's seed (drawn from
        ``np_random``) drives the sensor noise and any scripted motion.

        Parameters
        ----------
        seed : int, optional
            Seeds ``np_random`` (gymnasium semantics: only the first reset needs one).
        options : dict, optional
            Unused.

        Returns
        -------
        observation : dict
            Sensor arrays of tick 0.
        info : dict
            Ground truth (``time``, ``true_poses``) and the subclass's figures.
        """
        super().reset(seed=seed)
        self._flush_rerun()
        self.world.reset(seed=int(self.np_random.integers(2**63 - 1)))
        self.world.step(0)  # sense tick 0: the first observation
        self.steps = 0
        self._truth = self.world.poses()
        self._episode_reset()
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One control period: apply ``action``, advance the world, sense.

        Returns
        -------
        tuple
            ``(observation, reward, terminated, truncated, info)``; ``info`` adds
            ``collided`` and ``outside`` (N,) bool.
        """
        self._apply_action(action)
        self.world.step()
        self.steps += 1
        self._unlogged_steps += 1
        self._truth = self.world.poses()
        obs = self._observation()
        reward = self._reward()
        collided, outside = self._failures()
        terminated = bool(
            (self.terminate_on_collision and collided.any())
            or (self.terminate_on_exit and outside.any())
        )
        truncated = bool(self.world.done) and not terminated
        info = self._info()
        info["collided"], info["outside"] = collided, outside
        if terminated or truncated:
            self._flush_rerun()
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The current frame (``"rgb_array"``), else ``None``."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            h, w = self.render_size
            self._renderer = mujoco.Renderer(self.world.model, h, w)
        self._renderer.update_scene(self.world.data, self._camera)
        return self._renderer.render()

    def close(self) -> None:
        """Write a pending rerun episode and release the renderer."""
        self._flush_rerun()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- hooks for subclasses --------------------------------------------------------------
    def _episode_reset(self) -> None:
        """Reset subclass state after the world has been reset (tick 0 sensed)."""

    def _apply_action(self, action: Any) -> None:
        raise NotImplementedError

    def _observation(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _reward(self) -> float:
        raise NotImplementedError

    def _info(self) -> dict[str, Any]:
        """Ground truth for analysis (never part of the observation)."""
        p = self._truth
        planar = np.column_stack([p[:, 0], p[:, 1], yaw_of(p[:, 3:7])])
        return {"time": self.world.time, "true_poses": planar}

    # --- helpers ---------------------------------------------------------------------------
    def _failures(self) -> tuple[np.ndarray, np.ndarray]:
        """(N,) robots in a contact other than with the floor; (N,) robots outside the arena."""
        d = self.world.data
        collided = np.zeros(self.world.team.n, dtype=bool)
        if d.ncon:
            g = d.contact.geom[: d.ncon]
            who = self._geom_robot[g[(g != self._floor).all(axis=1)]]
            collided[who[who >= 0]] = True
        xyz = self._truth[:, :3]
        outside = ((xyz < self._box[0]) | (xyz > self._box[1])).any(axis=1)
        return collided, outside

    def _flush_rerun(self) -> None:
        """Write the episode so far to an .rrd file (``"rerun"`` mode, once per episode)."""
        if self.render_mode != "rerun" or self._unlogged_steps == 0:
            return
        from teamloc.sim.rerun_log import log_recording

        name = f"{self.scenario.name}-episode{self._episode:04d}.rrd"
        log_recording(self.world.recording(), self.rrd_dir / name)
        self._episode += 1
        self._unlogged_steps = 0

    def _overview_camera(self) -> mujoco.MjvCamera:
        """A free camera looking down on the arena at 70 degrees from the -y side. From 1.3
        arena widths away it stays horizontally inside the walls (1.3 cos 70 = 0.44 < 0.5), so
        the near wall never hides the floor."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = (0.0, 0.0, 0.0)
        cam.distance = 1.3 * float(max(self.scenario.layout.size))
        cam.elevation = -70.0
        cam.azimuth = 90.0
        return cam
