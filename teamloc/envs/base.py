"""Machinery shared by the environments: one :class:`~teamloc.sim.world.World` per env, seeding,
termination checks, offscreen rendering and rerun episode logs.

A subclass defines its spaces in ``__init__`` (after calling ``super().__init__``), then calls
:meth:`WorldEnv._finish_spaces` with its action fields (which checks actions and builds the
flat spaces), and defines three hooks: :meth:`WorldEnv._apply_action` (commands for one control
period), :meth:`WorldEnv._observation` and :meth:`WorldEnv._reward`. One env step is one control
period of the scenario (``1 / control_rate`` seconds). Observations are built from the sensing
tick at the end of the step (``World.last_measurement`` and the odometry), never from the
simulator's true state, which only feeds ``info``, rewards and the termination checks.

The environments pickle and ``copy.deepcopy`` (see :meth:`WorldEnv.__getstate__`).
"""

from __future__ import annotations

import inspect
import io
import os
import pickle
import types
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from numba import njit

from teamloc.geometry import wrap_scalar
from teamloc.models.scene import (
    FOOTPRINT_RADIUS,
    GROUP_BOUNDARY,
    TOP_CAMERA,
    build_scene,
    top_camera_extent,
)
from teamloc.sim.scenario import Scenario, load_scenario
from teamloc.sim.sensors.odometry import odometry_high
from teamloc.sim.sensors.range import range_high
from teamloc.sim.world import World

ScenarioLike = Scenario | str | os.PathLike | dict[str, Any]
# render_camera values (see WorldEnv).
RENDER_CAMERAS = ("overview", "top")
# The top view's robot markers, per kind (the rerun logs' colours, 0-1).
MARKER_COLORS = {"epuck": (0.90, 0.47, 0.16), "quadrotor": (0.16, 0.47, 0.90)}
LANDMARK_COLOR = (0.95, 0.75, 0.1, 1.0)


def odometry_bound(scenario: Scenario) -> float:
    """Half-width [m] of the odometry position boxes: twice the arena's largest extent.

    Dead reckoning stays within the arena plus its drift; the bound is never reached in
    practice, and values beyond it are clipped so that observations stay inside the space.
    """
    return odometry_high(scenario.layout)


def range_bound(scenario: Scenario) -> float:
    """Upper end [m] of the range box: the sensor's reach plus bias and six noise sigmas."""
    return range_high(scenario.sensors.range)


@dataclass(frozen=True)
class ActionField:
    """One array of an environment's action, as :meth:`WorldEnv._finish_spaces` checks it.

    Parameters
    ----------
    key : str or None
        Its key in the ``Dict`` action space; ``None`` when the action space is this one Box.
    shape : tuple of int
        ``(rows, columns)``, one row per robot, or ``(columns,)`` for a single robot.
    robots : tuple of str
        The robot each row commands (one name for a 1-D field).
    columns : str
        What the columns are, for error messages (e.g. ``"left/right wheel speeds"``).
    scale : float, optional
        The command :meth:`WorldEnv._apply_action` gets is the action clipped to [-1, 1]
        times this (computed in the same compiled call as the check); ``None``: the action
        itself.
    """

    key: str | None
    shape: tuple[int, ...]
    robots: tuple[str, ...]
    columns: str
    scale: float | None = None

    @property
    def name(self) -> str:
        """How error messages name it."""
        return "action" if self.key is None else f"action {self.key!r}"

    @property
    def size(self) -> int:
        """Number of entries."""
        return int(np.prod(self.shape))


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
    render_camera : str
        The ``rgb_array`` view: ``"overview"`` (perspective, looking down on the arena at 70
        degrees from the -y side) or ``"top"`` (the model's orthographic ``top`` camera: the
        whole arena straight from above, world +y up, each robot on a disc in its kind's
        colour with a dark arrowhead along its heading, sized to stay visible on a 480 x 480
        frame; see :meth:`_draw_markers`).
    rrd_dir : str or os.PathLike
        Folder for the ``"rerun"`` episode logs.
    flat_actions : bool
        One float32 ``Box(-1, 1)`` action: the native action's arrays concatenated in its key
        order (sorted by name), each flattened row-major (layout in ``action_slices``; equal to
        ``gymnasium.spaces.flatten(env.dict_action_space, action)``).
    flat_observations : bool
        One float32 ``Box`` observation: the ``Dict`` observation's arrays in its key order
        (sorted by name), each flattened row-major, masks as 0.0 / 1.0 (layout in
        ``observation_slices``; equal to ``gymnasium.spaces.flatten`` of the ``Dict``
        observation; :meth:`unflatten_observation` inverts it).

    Attributes
    ----------
    dict_observation_space : gymnasium.spaces.Dict
        The structured observation space (also with ``flat_observations``).
    dict_action_space : gymnasium.spaces.Space
        The native action space (also with ``flat_actions``).
    observation_slices : dict
        Key -> ``(slice, shape)`` of that array in the flat observation (computed either way).
    action_slices : dict
        Action field key -> ``(slice, shape)`` in the flat action (computed either way).

    Raises
    ------
    ValueError
        An unknown ``render_mode`` or ``render_camera``.

    Notes
    -----
    Actions are checked before anything is commanded: a missing or unknown key, a wrong shape
    or a NaN / inf entry raises ``ValueError`` naming the field (and the robot), and the env is
    left as it was (the step can be retried). ``step`` before the first ``reset``, or after
    a step that returned ``terminated`` or ``truncated``, raises
    :class:`gymnasium.error.ResetNeeded` (as gymnasium's ``OrderEnforcing`` wrapper does for
    a step before reset).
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
        *,
        flat_actions: bool = False,
        flat_observations: bool = False,
        render_camera: str = "overview",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        if render_camera not in RENDER_CAMERAS:
            raise ValueError(
                f"render_camera must be one of {list(RENDER_CAMERAS)}, got {render_camera!r}"
            )
        self.render_camera = render_camera
        source = self.default_scenario if scenario is None else scenario
        self.scenario = source if isinstance(source, Scenario) else load_scenario(source)
        self.world = World(self.scenario)
        self.render_mode = render_mode
        self.terminate_on_collision = terminate_on_collision
        self.terminate_on_exit = terminate_on_exit
        self.render_size = _render_size(render_size)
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
        self._camera = self._make_camera()
        self._episode = 0
        self._unlogged_steps = 0
        self.steps = 0
        self.flat_actions = bool(flat_actions)
        self.flat_observations = bool(flat_observations)
        self._action_fields: tuple[ActionField, ...] | None = None
        self._started = False  # reset has been called
        self._ended = False  # the last step terminated or truncated the episode

    def _finish_spaces(self, fields: list[ActionField] | None) -> None:
        """Record the action fields and build the flat spaces; call at the end of
        ``__init__``, once ``action_space`` and ``observation_space`` (a ``Dict``) are set.

        Parameters
        ----------
        fields : list of ActionField or None
            The action's arrays, each with a ``[-1, 1]`` ``Box`` in ``action_space`` (the
            whole space when its ``key`` is ``None``); the flat action concatenates them in the
            ``Dict``'s key order (sorted), as ``gymnasium.spaces.flatten`` does. ``None``:
            actions are passed to :meth:`_apply_action` unchecked.
        """
        if fields is not None and isinstance(self.action_space, spaces.Dict):
            order = list(self.action_space.spaces)  # gymnasium sorts a Dict's keys
            fields = sorted(fields, key=lambda f: order.index(f.key))
        self._action_fields = None if fields is None else tuple(fields)
        # The checked actions' float64 arrays (see _field_array), and the keys a Dict
        # action must have, for a one-comparison structure check.
        self._action_buffers = {f.key: np.zeros(f.shape) for f in self._action_fields or ()}
        self._action_keys = {f.key for f in self._action_fields or ()}
        self._box_action = fields is not None and len(fields) == 1 and fields[0].key is None
        self.dict_action_space = self.action_space
        self.action_slices = _layout((f.key, f.shape) for f in self._action_fields or ())
        self.dict_observation_space = self.observation_space
        self.observation_slices = _layout(
            (k, s.shape) for k, s in self.dict_observation_space.spaces.items()
        )
        self._obs_dtypes = {k: s.dtype for k, s in self.dict_observation_space.spaces.items()}
        if self.flat_actions and self._action_fields is not None:
            size = sum(f.size for f in self._action_fields)
            self.action_space = spaces.Box(-1.0, 1.0, (size,), np.float32)
        if self.flat_observations:
            low, high = [], []
            for space in self.dict_observation_space.spaces.values():
                if isinstance(space, spaces.MultiBinary):
                    low.append(np.zeros(space.shape, np.float32).ravel())
                    high.append(np.ones(space.shape, np.float32).ravel())
                else:
                    low.append(np.asarray(space.low, np.float32).ravel())
                    high.append(np.asarray(space.high, np.float32).ravel())
            self.observation_space = spaces.Box(
                np.concatenate(low), np.concatenate(high), dtype=np.float32
            )

    # --- flat layouts ----------------------------------------------------------------------
    def flatten_observation(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """The flat observation of a ``Dict`` one (see ``flat_observations``).

        Parameters
        ----------
        obs : dict
            Arrays of ``dict_observation_space``.

        Returns
        -------
        numpy.ndarray
            (D,) float32: the arrays in key order, each row-major (``observation_slices``).
        """
        return np.concatenate(
            [np.asarray(obs[k], np.float32).ravel() for k in self.observation_slices]
        )

    def unflatten_observation(self, flat: np.ndarray) -> dict[str, np.ndarray]:
        """The ``Dict`` observation of a flat one (inverse of :meth:`flatten_observation`).

        Parameters
        ----------
        flat : numpy.ndarray
            (D,) flat observation.

        Returns
        -------
        dict
            Key -> array of the ``dict_observation_space`` shape and dtype.

        Raises
        ------
        ValueError
            ``flat`` is not of the flat observation's shape.
        """
        flat = np.asarray(flat)
        size = sum(s.stop - s.start for s, _ in self.observation_slices.values())
        if flat.shape != (size,):
            raise ValueError(f"flat observation must have shape ({size},), got {flat.shape}")
        return {
            k: flat[s].reshape(shape).astype(self._obs_dtypes[k])
            for k, (s, shape) in self.observation_slices.items()
        }

    def flatten_action(self, action: Any) -> np.ndarray:
        """The flat action (see ``flat_actions``) of a native one.

        Parameters
        ----------
        action : dict or array_like
            An action of ``dict_action_space`` (e.g. from a policy written for the ``Dict``).

        Returns
        -------
        numpy.ndarray
            (D,) float32: the fields in key order, each row-major (``action_slices``).

        Raises
        ------
        ValueError
            The action is not a valid native action (see :meth:`step`).
        """
        if self._action_fields is None:
            raise ValueError(f"{type(self).__name__} declares no action fields to flatten")
        parts = self._check_native_action(action, commands=False)
        return np.concatenate([parts[f.key].ravel() for f in self._action_fields]).astype(
            np.float32
        )

    # --- gymnasium API ---------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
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
        observation : dict or numpy.ndarray
            Sensor arrays of tick 0 (flat with ``flat_observations``).
        info : dict
            Ground truth (``time``, ``true_poses``) and the subclass's figures.
        """
        super().reset(seed=seed)
        self._flush_rerun()
        self.world.reset(seed=int(self.np_random.integers(2**63 - 1)))
        self.world.step(0)  # sense tick 0: the first observation
        self.steps = 0
        self._truth = self.world.sensed_poses()
        self._true_planar = _planar(self._truth)
        self._episode_reset()
        self._started, self._ended = True, False
        return self._present(self._observation()), self._info()

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """One control period: apply ``action``, advance the world, sense.

        Parameters
        ----------
        action : dict or numpy.ndarray
            An element of ``action_space``: the subclass's native action, or the flat ``Box``
            vector with ``flat_actions``.

        Returns
        -------
        tuple
            ``(observation, reward, terminated, truncated, info)``; ``info`` adds
            ``collided`` and ``outside`` (N,) bool.

        Raises
        ------
        gymnasium.error.ResetNeeded
            Before the first :meth:`reset`, or after the episode ended (a step returned
            ``terminated`` or ``truncated``) without a reset since.
        ValueError
            A malformed action: not the action space's structure (missing or unknown key),
            a wrong shape, or a NaN / inf entry (named with its robot). Nothing is applied and
            the env is unchanged.
        """
        if not self._started:
            raise ResetNeeded("Cannot call env.step() before calling env.reset()")
        if self._ended:
            raise ResetNeeded(
                "Cannot call env.step() after the episode terminated or truncated: "
                "call env.reset() first"
            )
        if self._action_fields is not None:
            action = self._check_action(action)
        self._apply_action(action)
        world = self.world
        world.step()
        self.steps += 1
        self._unlogged_steps += 1
        self._truth = world.sensed_poses()
        obs = self._observation()
        reward = self._reward()
        collided, outside, terminated = self._failures()
        truncated = bool(world.done) and not terminated
        info = self._info()
        info["collided"] = collided
        info["outside"] = outside
        if terminated or truncated:
            self._ended = True
            self._flush_rerun()
        if self.flat_observations:
            obs = self.flatten_observation(obs)
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The current frame (``"rgb_array"``; ``render_camera`` picks the view), else
        ``None``. MuJoCo's default geom groups are shown (the robots' visual geoms; not the
        collision-only wheel spheres); the ``top`` view also shows the boundary walls and
        draws a marker at every robot (:meth:`_draw_markers`)."""
        if self.render_mode != "rgb_array":
            return None
        top = self.render_camera == "top"
        if self._renderer is None:
            h, w = self.render_size
            self._renderer = mujoco.Renderer(self.world.model, h, w)
            if top:
                # The model's camera frames the arena's larger side vertically; a frame
                # narrower than tall needs a taller view to keep the arena's width in it.
                extent = top_camera_extent(self.scenario.layout)
                self.world.model.cam_fovy[self._camera] = extent * max(1.0, h / w)
        option = mujoco.MjvOption()
        if top:
            option.geomgroup[GROUP_BOUNDARY] = 1
        self._renderer.update_scene(self.world.data, self._camera, option)
        if top:
            self._draw_markers(self._renderer.scene)
        return self._renderer.render()

    def _draw_markers(self, scene: mujoco.MjvScene) -> None:
        """Top view: per robot, a translucent floor disc of radius ``r`` in its kind's
        colour and a darker arrowhead along its heading reaching ``1.8 r`` ahead of its
        centre, on the floor under the robot (which stays visible on top). ``r`` is at least
        1/45 of the view's extent (about 11 px on a 480 px frame; an e-puck alone is 7 px
        across in a 5 m arena). Landmarks get a yellow disc of at least 1/90 of the extent
        (their beacon poles are 1.5 cm thin)."""
        planar = self.world.planar_poses()
        extent = top_camera_extent(self.scenario.layout)
        cylinder = mujoco.mjtGeom.mjGEOM_CYLINDER
        for x, y, _ in self.world.team.landmark_pos:
            if scene.ngeom + 1 > scene.maxgeom:
                return
            size = (max(0.04, extent / 90.0), 0.001, 0.0)
            _decor(scene, cylinder, size, (x, y, 0.003), LANDMARK_COLOR)
        for i, kind in enumerate(self.scenario.kinds):
            if scene.ngeom + 3 > scene.maxgeom:
                return
            radius = max(1.5 * FOOTPRINT_RADIUS[kind], extent / 45.0)
            rgb = MARKER_COLORS[kind]
            x, y, yaw = planar[i]
            c, n = np.cos(yaw), np.sin(yaw)
            _decor(scene, cylinder, (radius, 0.001, 0.0), (x, y, 0.002), (*rgb, 0.4))
            # A dark arrowhead: two right triangles on the heading's axis, from 0.3 r behind
            # the centre to 1.8 r ahead, 1.6 r wide.
            fwd, left, up = np.array([c, n, 0.0]), np.array([-n, c, 0.0]), np.array([0, 0, 1.0])
            base = np.array([x, y, 0.004]) - 0.3 * radius * fwd
            dark = (*(0.45 * v for v in rgb), 1.0)
            tri, length = mujoco.mjtGeom.mjGEOM_TRIANGLE, 2.1 * radius
            halfw = 0.8 * radius
            _decor(scene, tri, (length, halfw, 0), base, dark, np.column_stack([fwd, left, up]))
            _decor(scene, tri, (halfw, length, 0), base, dark, np.column_stack([-left, fwd, up]))

    def close(self) -> None:
        """Write a pending rerun episode and release the renderer."""
        self._flush_rerun()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- pickling --------------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        """The env's state for ``pickle`` and ``copy`` (``copy.copy`` copies deeply too).

        Everything is kept, so a copy continues exactly like the original (same observations,
        rewards and infos for the same actions): the scenario and options, the episode so far
        (step count, recording, estimator state), every random generator (``np_random`` and
        the world's noise and motion streams) and the MuJoCo state (``MjModel`` and ``MjData``
        through MuJoCo's own pickling, warm starts included). Left out: the ``MjSpec`` (MuJoCo
        cannot pickle it; :meth:`__setstate__` rebuilds it from the scenario), the offscreen
        renderer (made again on the next ``render()``) and the camera (rebuilt). Values that
        the estimators compute lazily (zero-argument local functions) are stored computed.
        In ``"rerun"`` mode a copy writes its episodes under the same ``rrd_dir`` and names as
        the original: give it its own ``rrd_dir``.

        Returns
        -------
        dict
            ``{"pickled": bytes}``: the attribute dict, pickled by :class:`_EnvPickler`.
        """
        buffer = io.BytesIO()
        _EnvPickler(buffer, pickle.HIGHEST_PROTOCOL).dump(self.__dict__)
        return {"pickled": buffer.getvalue()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore :meth:`__getstate__`'s state, rebuilding the ``MjSpec`` and the camera."""
        self.__dict__.update(pickle.loads(state["pickled"]))
        sc = self.scenario
        self.world.spec = build_scene(sc.layout, sc.placements, sc.physics_dt)
        self._camera = self._make_camera()

    # --- actions ---------------------------------------------------------------------------
    def _check_action(self, action: Any) -> dict[str | None, np.ndarray]:
        """Field key -> float64 command array (see ``ActionField.scale``) of a flat or native
        action, every entry checked."""
        if not self.flat_actions:
            return self._check_native_action(action)
        fields = self._action_fields
        size = sum(f.size for f in fields)
        arr = _numeric(action, "flat action", (size,))
        if arr.shape != (size,):
            layout = ", ".join(f"{f.key or 'action'} {f.shape}" for f in fields)
            raise ValueError(f"flat action must have shape ({size},) ({layout}), got {arr.shape}")
        out = {}
        for f in fields:
            s = self.action_slices[f.key][0]
            where = f" (flat entries {s.start}..{s.stop - 1})"
            out[f.key] = self._command(f, _finite(f, arr[s].reshape(f.shape), where))
        return out

    def _field_array(self, field: ActionField, value: Any, command: bool = True) -> np.ndarray:
        """``value`` as a float64 array of the field's shape with finite entries, as its
        command (``command``; see ``ActionField.scale``) or as it is. A float array of that
        shape (the usual action) is checked and written into the field's buffer (valid until
        the next check) by one compiled call, anything else goes through the general
        conversion."""
        if type(value) is np.ndarray and value.shape == field.shape and value.dtype.char in "fd":
            out = self._action_buffers[field.key]
            scale = field.scale
            clip = command and scale is not None
            if _copy_finite(value, out, clip, scale if clip else 1.0):
                return out
            return _finite(field, np.asarray(value, dtype=float), "")  # raises, naming it
        arr = _checked_field(field, value)
        return self._command(field, arr) if command else arr

    def _command(self, field: ActionField, arr: np.ndarray) -> np.ndarray:
        """The command of a checked float64 action array: clipped to [-1, 1] and scaled into
        the field's buffer where the field has a scale, else ``arr`` itself."""
        if field.scale is None:
            return arr
        out = self._action_buffers[field.key]
        _copy_finite(arr, out, True, field.scale)
        return out

    def _check_native_action(
        self, action: Any, commands: bool = True
    ) -> dict[str | None, np.ndarray]:
        """Field key -> float64 array of a native action, every entry checked: the commands
        (``commands``; see ``ActionField.scale``) or the values as they are."""
        fields = self._action_fields
        if self._box_action:
            return {None: self._field_array(fields[0], action, commands)}
        if type(action) is dict and action.keys() == self._action_keys:  # the usual case
            checked = {}
            for f in fields:  # a loop: a comprehension is one more call (Python 3.11)
                checked[f.key] = self._field_array(f, action[f.key], commands)
            return checked
        keys = [f.key for f in fields]
        if not isinstance(action, Mapping):
            raise ValueError(
                f"action must be a dict with keys {keys} (or use flat_actions=True), "
                f"got {type(action).__name__}"
            )
        unknown = [k for k in action if k not in keys]
        if unknown:
            raise ValueError(f"action has unknown key {unknown[0]!r}; its keys are {keys}")
        missing = [k for k in keys if k not in action]
        if missing:
            raise ValueError(f"action is missing key {missing[0]!r}; its keys are {keys}")
        return {f.key: self._field_array(f, action[f.key], commands) for f in fields}

    # --- hooks for subclasses --------------------------------------------------------------
    def _episode_reset(self) -> None:
        """Reset subclass state after the world has been reset (tick 0 sensed)."""

    def _apply_action(self, action: Any) -> None:
        """Command one control period. With action fields, ``action`` is the checked dict
        field key -> float64 array (key ``None`` for a single-Box action): the action clipped
        to [-1, 1] times the field's ``scale``, or the action itself for a field without
        one."""
        raise NotImplementedError

    def _observation(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _reward(self) -> float:
        raise NotImplementedError

    def _info(self) -> dict[str, Any]:
        """Ground truth for analysis (never part of the observation)."""
        return {"time": self.world.time, "true_poses": self._true_planar}

    # --- helpers ---------------------------------------------------------------------------
    def _present(self, obs: dict[str, np.ndarray]) -> Any:
        """The observation as the observation space has it (flat or ``Dict``)."""
        return self.flatten_observation(obs) if self.flat_observations else obs

    def _failures(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """(N,) robots in a contact other than with the floor; (N,) robots outside the arena;
        whether these end the episode (``terminate_on_collision`` / ``terminate_on_exit``).
        Also sets the true planar poses of the step's ``info`` (the same compiled call)."""
        n = len(self._truth)
        # Fresh arrays (they go to the info) made here: a compiled call's returned arrays cost
        # about 1 us each to hand back. The two flags are the rows of one array: an
        # allocation costs about twice a row's view.
        planar, flags = np.empty((n, 3)), np.zeros((2, n), np.bool_)
        ended = _failure_flags(
            self.world.data.contact.geom,  # (ncon, 2): MuJoCo's active contacts
            self._floor,
            self._geom_robot,
            self._truth,
            self._box,
            self.terminate_on_collision,
            self.terminate_on_exit,
            planar,
            flags,
        )
        self._true_planar = planar
        return flags[0], flags[1], ended

    def _flush_rerun(self) -> None:
        """Write the episode so far to an .rrd file (``"rerun"`` mode, once per episode)."""
        if self.render_mode != "rerun" or self._unlogged_steps == 0:
            return
        from teamloc.sim.rerun_log import log_recording

        name = f"{self.scenario.name}-episode{self._episode:04d}.rrd"
        log_recording(self.world.recording(), self.rrd_dir / name)
        self._episode += 1
        self._unlogged_steps = 0

    def _make_camera(self) -> mujoco.MjvCamera | int:
        """The ``render_camera``'s camera: the overview free camera or the ``top`` model
        camera's id."""
        if self.render_camera == "top":
            return int(self.world.model.camera(TOP_CAMERA).id)
        return self._overview_camera()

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


class _EnvPickler(pickle.Pickler):
    """Pickles an env's attributes: the MuJoCo objects that cannot be pickled (``MjSpec``, the
    renderer, the camera) as ``None``, lazily computed values (zero-argument local functions,
    which pickle cannot store) as their values."""

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, mujoco.MjSpec | mujoco.Renderer | mujoco.MjvCamera):
            return _none, ()
        if isinstance(obj, types.FunctionType) and "<" in obj.__qualname__:  # <locals>, <lambda>
            if not inspect.signature(obj).parameters:
                return _Constant, (obj(),)
        return NotImplemented


def _decor(
    scene: mujoco.MjvScene, kind: mujoco.mjtGeom, size, pos, rgba, frame=None
) -> mujoco.MjvGeom:
    """Append a decoration geom (no model object) to ``scene``; returns it. Size and position
    must be given here: set on the geom afterwards, MuJoCo 4.0.1 did not draw it. ``frame``:
    the geom's axes as the columns of a rotation matrix (default the world's)."""
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom,
        kind,
        np.asarray(size, float),
        np.asarray(pos, float),
        (np.eye(3) if frame is None else np.asarray(frame, float)).ravel(),
        np.asarray(rgba, np.float32),
    )
    # mjv_initGeom leaves these unset.
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    geom.transparent = rgba[3] < 1.0
    geom.objtype, geom.objid = mujoco.mjtObj.mjOBJ_UNKNOWN, -1
    scene.ngeom += 1
    return geom


def _none() -> None:
    return None


class _Constant:
    """A picklable zero-argument function returning ``value``."""

    def __init__(self, value: Any) -> None:
        self.value = value

    def __call__(self) -> Any:
        return self.value


def _layout(items) -> dict[Any, tuple[slice, tuple[int, ...]]]:
    """Key -> (slice, shape) of arrays concatenated flat in the given order."""
    out, start = {}, 0
    for key, shape in items:
        size = int(np.prod(shape))
        out[key] = (slice(start, start + size), tuple(shape))
        start += size
    return out


@njit(cache=True)
def _planar(poses):
    """(N, 3) x, y, yaw of (N, 7) poses x y z qw qx qy qz (per step: one compiled call)."""
    out = np.empty((poses.shape[0], 3))
    _planar_into(poses, out)
    return out


@njit(cache=True)
def _planar_into(poses, out):
    """:func:`_planar` into ``out``."""
    for i in range(poses.shape[0]):
        w, x, y, z = poses[i, 3], poses[i, 4], poses[i, 5], poses[i, 6]
        out[i, 0], out[i, 1] = poses[i, 0], poses[i, 1]
        out[i, 2] = wrap_scalar(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


@njit(cache=True)
def _failure_flags(contacts, floor, geom_robot, poses, box, on_collision, on_exit, planar, flags):
    """Into ``planar`` (N, 3) the planar poses of ``poses`` (see :func:`_planar`), into
    ``flags[0]`` (N,) the robots in a contact other than with the floor (``contacts``: (m, 2)
    geom pairs), into ``flags[1]`` (N,) those whose position lies outside ``box`` (2, 3), all
    False on entry; returns whether any of them ends the episode (a collision with
    ``on_collision``, a robot outside with ``on_exit``)."""
    n = poses.shape[0]
    collided, outside = flags[0], flags[1]
    for k in range(contacts.shape[0]):
        g0, g1 = contacts[k, 0], contacts[k, 1]
        if g0 == floor or g1 == floor:
            continue
        for g in (g0, g1):
            r = geom_robot[g]
            if r >= 0:
                collided[r] = True
    for i in range(n):
        for c in range(3):
            if poses[i, c] < box[0, c] or poses[i, c] > box[1, c]:
                outside[i] = True
    _planar_into(poses, planar)
    return (on_collision and collided.any()) or (on_exit and outside.any())


def _numeric(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    # None became a 0-d NaN and complex values lost their imaginary part with a warning.
    try:
        if value is not None and not np.iscomplexobj(value):
            return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        pass
    kind = type(value).__name__
    if isinstance(value, np.ndarray):
        kind = f"an array of {value.dtype}"
    raise ValueError(f"{name} must be a real numeric array of shape {shape}, got {kind}")


def _checked_field(field: ActionField, value: Any) -> np.ndarray:
    """``value`` as a float64 array of the field's shape with finite entries."""
    arr = _numeric(value, field.name, field.shape)
    if arr.shape != field.shape:
        raise ValueError(
            f"{field.name} must have shape {field.shape} ({field.columns} of "
            f"{_robots(field)}), got {arr.shape}"
        )
    return _finite(field, arr, "")


def _finite(field: ActionField, arr: np.ndarray, where: str) -> np.ndarray:
    if _all_finite(arr):
        return arr
    bad = ~np.isfinite(arr)
    if bad.any():
        row = int(np.argwhere(bad)[0][0]) if arr.ndim == 2 else 0
        values = (arr[row] if arr.ndim == 2 else arr).tolist()
        raise ValueError(
            f"{field.name}{where} of robot {field.robots[row]!r} is not finite ({values}): "
            f"{field.columns} must be finite (values outside [-1, 1] are clipped)"
        )
    return arr


@njit(cache=True)
def _all_finite(arr):
    # Compiled: a numpy reduction costs a few microseconds per step on a 20-entry action.
    for v in arr.flat:
        if not np.isfinite(v):
            return False
    return True


@njit(cache=True)
def _copy_finite(value, out, clip, scale):
    """``out[...] = value`` as float64, clipped to [-1, 1] and times ``scale`` if ``clip``
    (the command: one compiled call for the check and the scaling); whether every entry is
    finite."""
    finite = True
    for idx in np.ndindex(value.shape):
        v = np.float64(value[idx])
        out[idx] = min(max(v, -1.0), 1.0) * scale if clip else v
        finite &= np.isfinite(v)
    return finite


def _robots(field: ActionField) -> str:
    names = field.robots
    return f"robot {names[0]!r}" if len(names) == 1 else f"robots {', '.join(names)}"


_MAX_RENDER_SIDE = 16384  # pixels: beyond what an OpenGL offscreen buffer takes


def _render_size(value) -> tuple[int, int]:
    """``render_size`` checked: (height, width), positive whole numbers of pixels."""
    try:
        h, w = value
    except (TypeError, ValueError):
        raise ValueError(f"render_size: (height, width) in pixels, got {value!r}") from None
    sides = []
    for side in (h, w):
        if isinstance(side, bool) or not isinstance(side, (int, np.integer)):
            raise ValueError(f"render_size: whole numbers of pixels, got {value!r}")
        if not 1 <= side <= _MAX_RENDER_SIDE:
            raise ValueError(f"render_size: each side in [1, {_MAX_RENDER_SIDE}], got {value!r}")
        sides.append(int(side))
    return sides[0], sides[1]
