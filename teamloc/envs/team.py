"""``teamloc/TeamLocalization-v0``: one agent drives the whole team to keep it localizable.

The agent commands every robot at the control rate and observes what the robots' own sensors
report at the end of each step: bearings and ranges between robots, landmark bearings and
odometry. Nothing in the observation comes from the simulator's true state; the truth is in
``info["true_poses"]``.

Default scenario (:data:`TEAM_SCENARIO`): 10 e-pucks at fixed random start poses in a walled
3.5 m x 3.5 m arena with 3 pillars (occluders) and 4 landmarks, bearing range 1.2 m (0.5 deg
noise), range 2 m (2 cm), control and sensing at 20 Hz, 20 s episodes (400 steps). The team
starts connected; random driving splits it, a policy that keeps neighbours in sight does not
(``examples/evaluate.py``). Its physics step is 10 ms (5 MuJoCo steps per env step) instead of the
simulator's default 5 ms, for speed. Measured with the same wheel commands for 30 s
(10 e-pucks, turning at up to 1 rad/s): dead-reckoning drift against the robots' true paths
was 2.0 mm / 0.15 deg (mean) at 2 ms, 5.6 mm / 0.58 deg at 10 ms, 9.8 mm / 1.1 deg at 12.5 ms
and 66 mm / 5.9 deg (max 28 deg) at 25 ms, so 10 ms is the largest step that keeps the
odometry close to the fine-step model. Quadrotors at 10 ms took off, hovered and cruised at
0.3 m/s within 1 mm of their 2 ms paths over 6 s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teamloc.adapters.localization import TeamStream
from teamloc.envs.base import ActionField, ScenarioLike, WorldEnv, odometry_bound
from teamloc.envs.observation import MutualBearingGraph, SensorObservation
from teamloc.envs.rewards import largest_rigid_component, orientation_error
from teamloc.estimators.team_localization import TeamLocalizer
from teamloc.geometry import yaw_of
from teamloc.models.scene import EPUCK_MAX_WHEEL_SPEED, EYE
from teamloc.sim.scenario import MAX_SPEED

REWARDS = ("cycles", "rigid", "orientation", "localization")
UNLOCALIZED_ERROR = 1.0  # m: what a robot not (yet) in the estimate costs the localization reward
QUAD_MAX_SPEED = MAX_SPEED["quadrotor"]  # m/s, the scale of quadrotor velocity actions
QUAD_LEASH = 0.25  # m: the set-point never runs further than this ahead of the quadrotor
QUAD_MARGIN = 0.2  # m: set-points keep this far from the arena's walls, floor and ceiling

TEAM_SCENARIO: dict[str, Any] = {
    "name": "team-localization",
    "seed": 0,
    "duration": 20.0,
    "physics_dt": 0.01,
    "control_rate": 20.0,
    "sensing_rate": 20.0,
    "arena": {
        "kind": "pillars",
        "size": [3.5, 3.5],
        "n_pillars": 3,
        "pillar_radius": [0.1, 0.2],
        "landmarks": [[0.0, 1.65], [0.0, -1.65], [1.65, 0.0], [-1.65, 0.0]],
    },
    "robots": [{"kind": "epuck", "count": 10, "motion": "static"}],
    "sensors": {
        "bearing": {"max_range": 1.2, "noise": {"kind": "gaussian", "std_deg": 0.5}},
        "range": {"max_range": 2.0, "noise_std": 0.02},
        "landmark_bearing": {"max_range": 3.0, "noise": {"kind": "gaussian", "std_deg": 0.5}},
    },
}


class TeamLocalizationEnv(WorldEnv):
    """The whole team as one agent (see the module docstring).

    N robots (``N_g`` e-pucks, ``N_a`` quadrotors, in the scenario's order), L landmarks.

    Action (``Dict``; a key only for the kinds in the team):

    * ``"wheels"``: ``Box(-1, 1, (N_g, 2), float32)``, left/right wheel speed of each e-puck as a
      fraction of the maximum (2 pi rad/s = 0.129 m/s at the rim);
    * ``"quad_velocity"``: ``Box(-1, 1, (N_a, 3), float32)``, world-frame velocity set-point of
      each quadrotor as a fraction of 1 m/s. It moves a position set-point (starting at the
      robot's cruise altitude above its start) that stays inside the arena and horizontally
      within 0.25 m of the quadrotor; the simulator's cascaded controller tracks it.

    Values outside [-1, 1] are clipped; a NaN or inf entry, a missing or unknown key or a wrong
    shape raises ``ValueError`` naming the field and the robot (nothing is commanded).

    With ``flat_actions=True`` the action is one ``Box(-1, 1, (3 N_a + 2 N_g,), float32)``
    (what Stable-Baselines3 and most RL libraries take): the ``Dict``'s arrays in its key
    order, each row-major, so ``"quad_velocity"`` first (entries ``3 k .. 3 k + 2`` are the
    k-th quadrotor's x, y, z) and then ``"wheels"`` (entries ``3 N_a + 2 k`` and
    ``3 N_a + 2 k + 1`` the k-th e-puck's left and right wheel), the same vector as
    ``gymnasium.spaces.flatten(env.dict_action_space, action)``. ``env.action_slices`` maps
    each key to its ``(slice, shape)``; :meth:`flatten_action` converts a ``Dict`` action.

    Observation (``Dict``), all ``float32`` except the ``int8`` masks; row ``i`` is what robot
    ``i`` measured at the last sensing tick, in its own body frame (x forward, y left, z up).
    Each enabled sensor of the registry contributes its keys (:mod:`teamloc.envs.observation`);
    with the shipped sensors:

    * ``"azimuth"`` (N, N) [rad, -pi..pi]: bearing of robot j, counter-clockwise;
      ``"elevation"`` (N, N) [rad, -pi/2..pi/2] (0 between two e-pucks: planar sensors);
      ``"bearing_mask"`` (N, N): 1 where measured (line of sight, range, field of view,
      dropout); entries without a measurement are 0.
    * ``"range"`` (N, N) [m, 0..max_range + |bias| + 6 sigma]: symmetric two-way ranging;
      ``"range_mask"`` (N, N).
    * ``"landmark_azimuth"``, ``"landmark_elevation"``, ``"landmark_mask"`` (N, L): the same for
      the landmarks (only when the scenario has landmarks); ``"landmark_range"`` and
      ``"landmark_range_mask"`` (N, L) when the landmark range sensor is enabled.
    * ``"odometry"`` (N, 4) [m, m, m, rad]: dead-reckoned x, y, z, yaw in each robot's own
      start frame — wheel encoders for e-pucks (z = 0), integrated body velocity for
      quadrotors; rows of robots whose odometry the scenario disables are 0 (the key is
      there while either odometry is enabled).

    Reward (``reward=``), computed on the mutual-bearing graph of the last tick:

    * ``"cycles"`` (default): its number of independent cycles ``m - n + c`` (at most
      ``(N - 1)(N - 2) / 2``);
    * ``"rigid"``: the number of robots in its largest bearing-rigid component (1..N);
    * ``"orientation"``: minus the RMS heading error [rad] of the certified synchroniser
      (:func:`teamloc.estimators.orientation.synchronize`) against the truth, robots not
      connected to robot 0 counting as an uninformed guess (pi / sqrt(3) rad);
    * ``"localization"``: minus the mean position error [m] of the team localizer
      (:class:`~teamloc.estimators.team_localization.TeamLocalizer`) running on-line on the
      env's own measurements (horizontal error for e-pucks, 3-D for quadrotors; a robot not yet
      localized costs ``UNLOCALIZED_ERROR`` = 1 m): active localization proper. Without
      landmarks the estimate is in the team frame (robot 0's start pose), and so is the truth
      it is scored against.

    With ``observe_estimate=True`` (or the ``"localization"`` reward) the localizer runs every
    step, and ``observe_estimate=True`` adds its current estimate to the observation - never
    the truth: ``"estimate_position"`` (N, 3) [m] (world or team frame),
    ``"estimate_yaw"`` (N,) [rad], ``"estimate_std"`` (N, 4) standard deviations of
    x, y, z, yaw (0 for a ground robot's fixed z) and ``"estimate_mask"`` (N,) int8 (1 where
    localized; the other entries of unlocalized robots are 0). One localizer update costs about
    1.5 ms for 10 robots on top of the env step.

    With ``flat_observations=True`` the observation is one float32 ``Box`` (no (N, N) arrays,
    which Stable-Baselines3 warns about): the arrays above in the ``Dict``'s key order (sorted
    by name), each flattened row-major (entry [i, j] of an (N, M) array at ``start + i M + j``),
    masks as 0.0 / 1.0, the same vector as
    ``gymnasium.spaces.flatten(env.dict_observation_space, obs)``. ``env.observation_slices``
    maps each key to its ``(slice, shape)`` and :meth:`unflatten_observation` gives the
    ``Dict`` back. With the shipped sensors (landmark range off) the order and sizes are
    ``azimuth``, ``bearing_mask``, ``elevation`` N² each; with ``observe_estimate``
    ``estimate_mask`` N, ``estimate_position`` 3 N, ``estimate_std`` 4 N, ``estimate_yaw`` N;
    with landmarks ``landmark_azimuth``, ``landmark_elevation``, ``landmark_mask`` N L each;
    ``odometry`` 4 N; ``range``, ``range_mask`` N² each: 5 N² + 3 N L + 4 N entries (660 in
    the default scenario, N = 10 and L = 4). The bounds are those of the ``Dict`` spaces.

    ``info``: ``time`` [s], ``true_poses`` (N, 3) true x, y, yaw, ``cycles``, ``components``
    (of the mutual-bearing graph), ``collided`` / ``outside`` (N,) bool after a step,
    ``orientation_error`` [rad] (N,) with the orientation reward, and ``localization_error``
    [m] (N,; inf where not localized) and ``localized`` (N,) bool while the localizer runs.

    Episode end: ``terminated`` when a robot collides or leaves the arena (unless disabled),
    ``truncated`` at the scenario's ``duration``; stepping again before ``reset`` raises
    :class:`gymnasium.error.ResetNeeded`.

    The env pickles and ``copy.deepcopy``-s with its whole state: a copy continues exactly
    like the original (see :meth:`~teamloc.envs.base.WorldEnv.__getstate__`).

    Other arguments: see :class:`~teamloc.envs.base.WorldEnv` (render modes and
    ``render_camera="overview" | "top"``, termination on collision or leaving the arena,
    ``flat_actions``, ``flat_observations``).
    """

    default_scenario = TEAM_SCENARIO

    def __init__(
        self,
        scenario: ScenarioLike | None = None,
        render_mode: str | None = None,
        reward: str = "cycles",
        terminate_on_collision: bool = True,
        terminate_on_exit: bool = True,
        render_size: tuple[int, int] = (360, 480),
        rrd_dir: str = "rerun_episodes",
        observe_estimate: bool = False,
        *,
        flat_actions: bool = False,
        flat_observations: bool = False,
        render_camera: str = "overview",
    ) -> None:
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
        super().__init__(
            scenario,
            render_mode,
            terminate_on_collision,
            terminate_on_exit,
            render_size,
            rrd_dir,
            flat_actions=flat_actions,
            flat_observations=flat_observations,
            render_camera=render_camera,
        )
        self.reward_kind = reward
        team, sc = self.world.team, self.scenario
        self.n = team.n
        self.n_landmarks = len(team.landmark_pos)
        self._ground, self._air = team.ground, team.air
        self._dim = 3 if len(team.air) else 2

        act: dict[str, spaces.Space] = {}
        fields = []
        names = team.names
        if len(self._ground):
            act["wheels"] = spaces.Box(-1.0, 1.0, (len(self._ground), 2), np.float32)
            robots = tuple(names[i] for i in self._ground)
            fields.append(
                ActionField(
                    "wheels",
                    (len(robots), 2),
                    robots,
                    "left/right wheel speeds",
                    scale=EPUCK_MAX_WHEEL_SPEED,
                )
            )
        if len(self._air):
            act["quad_velocity"] = spaces.Box(-1.0, 1.0, (len(self._air), 3), np.float32)
            robots = tuple(names[i] for i in self._air)
            fields.append(
                ActionField(
                    "quad_velocity",
                    (len(robots), 3),
                    robots,
                    "x/y/z velocity set-points",
                    scale=QUAD_MAX_SPEED,
                )
            )
        self.action_space = spaces.Dict(act)

        self._sensing = SensorObservation(sc)
        self._graph = MutualBearingGraph(self.n)
        # The observation fills the mutual-bearing graph where it has the bearing mask.
        self._bearing_mask = self._sensing.mask_of("bearings")
        obs_spaces = self._sensing.spaces()
        if not isinstance(observe_estimate, (bool, np.bool_)):
            raise ValueError(f"observe_estimate: True or False, got {observe_estimate!r}")
        self.observe_estimate = bool(observe_estimate)
        self._localizing = self.observe_estimate or reward == "localization"
        if self._localizing:
            self._stream = TeamStream(
                sc.to_dict(),
                sc.kinds,
                [r.name for r in sc.robots],
                np.array([EYE[k] for k in sc.kinds]),
                team.landmark_pos,
            )
        if self.observe_estimate:
            obs_spaces.update(_estimate_spaces(self.n, odometry_bound(sc), sc.layout.height))
        self.observation_space = spaces.Dict(obs_spaces)
        self._set_point = np.zeros((len(self._air), 3))
        self._has_ground, self._has_air = len(self._ground) > 0, len(self._air) > 0
        # The info entries that are arrays (copied for every info), of those this env keeps.
        self._array_stats = ("orientation_error",) if reward == "orientation" else ()
        if self._localizing:
            self._array_stats += ("localization_error", "localized")
        self._finish_spaces(fields)

    # --- hooks ---------------------------------------------------------------------------
    def _episode_reset(self) -> None:
        start = np.array([self.scenario.robots[i].pose for i in self._air]).reshape(-1, 3)
        alt = np.array([self.scenario.robots[i].altitude for i in self._air])
        self._set_point = np.column_stack([start[:, :2], alt])
        self._stats: dict[str, Any] = {}
        if self._localizing:
            self._stream.reset()
            self._localizer = TeamLocalizer(self._stream.model)
            self._localized_tick = -1
            self._estimate = None
            self._reference = self._truth[0].copy()  # the team frame's origin, if no landmarks

    def _apply_action(self, action: dict[str, np.ndarray]) -> None:
        # The checked commands: wheel speeds [rad/s] and set-point velocities [m/s], clipped
        # and scaled by the check (ActionField.scale); World.command copies them.
        wheels = action["wheels"] if self._has_ground else None
        if not self._has_air:
            self.world.command(wheels=wheels)
            return
        velocity = action["quad_velocity"]
        pos = self._truth[self._air, :3]
        lo = np.array([*(-self._half + QUAD_MARGIN), QUAD_MARGIN])
        hi = np.array([*(self._half - QUAD_MARGIN), self.scenario.layout.height - QUAD_MARGIN])
        sp = self._set_point + velocity * self.dt
        # A horizontal leash keeps the set-point from winding up while the quadrotor is
        # blocked (vertically the clip to the arena suffices, and take-off stays fast).
        sp[:, :2] = np.clip(sp[:, :2], pos[:, :2] - QUAD_LEASH, pos[:, :2] + QUAD_LEASH)
        sp = np.clip(sp, lo, hi)
        # Feed forward the set-point's actual velocity, not the commanded one, so that a
        # clipped set-point does not keep pushing the quadrotor into a wall.
        velocity = (sp - self._set_point) / self.dt
        self._set_point = sp
        self.world.command(wheels=wheels, quad_position=self._set_point, quad_velocity=velocity)

    def _observation(self) -> dict[str, np.ndarray]:
        meas = self.world.last_measurement
        obs = self._sensing.observe(meas, self._graph)  # also the mutual-bearing graph
        if self._bearing_mask is None:  # bearings not observed: the graph from the rows
            self._graph.update(meas["bearings"])
        if self._localizing:
            self._localize(meas)
            if self.observe_estimate:
                obs.update(_estimate_observation(self._estimate))
        return obs

    def _localize(self, meas: dict[str, np.ndarray]) -> None:
        """Feed the latest sensing tick to the on-line localizer (once per tick)."""
        tick = self.world.tick - 1
        if tick == self._localized_tick:
            return
        time = tick / self.scenario.sensing_rate
        self._estimate = self._localizer.update(**self._stream.update_args(meas, time))
        self._localized_tick = tick
        self._stats["localization_error"] = self._localization_error()
        self._stats["localized"] = self._estimate.localized.copy()

    def _localization_error(self) -> np.ndarray:
        """(N,) position error of the estimate against the truth in its frame (inf where not
        localized)."""
        est = self._estimate
        true = self._truth[:, :3].astype(float).copy()
        if est.frame == "team":
            ref = self._reference
            yaw0 = float(yaw_of(ref[3:7]))
            c, s_ = np.cos(yaw0), np.sin(yaw0)
            d = true[:, :2] - ref[:2]
            true[:, 0], true[:, 1] = c * d[:, 0] + s_ * d[:, 1], -s_ * d[:, 0] + c * d[:, 1]
        diff = est.positions - true
        air = np.isin(np.arange(self.n), self._air)
        err = np.where(air, np.linalg.norm(diff, axis=1), np.linalg.norm(diff[:, :2], axis=1))
        # inf rather than NaN where not localized: infos compare equal across equal episodes
        return np.where(est.localized, err, np.inf)

    def _reward(self) -> float:
        n, (m, components) = self.n, self._graph.counts
        stats, kind = self._stats, self.reward_kind
        stats["cycles"] = cycles = m - n + components
        stats["components"] = components
        if kind == "cycles":  # the default first
            return float(cycles)
        if kind == "localization":
            err = stats["localization_error"]
            # 0.0 - x, not -x: a perfect estimate scores 0.0, not -0.0
            return 0.0 - float(np.mean(np.where(np.isfinite(err), err, UNLOCALIZED_ERROR)))
        edges = self._graph.edges()
        if kind == "rigid":
            return float(largest_rigid_component(n, edges, self._dim))
        b = self.world.last_measurement["bearings"]
        az = np.zeros((n, n))
        az[b["observer"], b["target"]] = b["azimuth"]
        rms, err = orientation_error(
            n,
            edges,
            az[edges[:, 0], edges[:, 1]],
            az[edges[:, 1], edges[:, 0]],
            yaw_of(self._truth[:, 3:7]),
        )
        self._stats["orientation_error"] = err
        return 0.0 - float(rms)

    def _info(self) -> dict[str, Any]:
        stats = self._stats
        if self.steps == 0:
            # Reset: the graph statistics of tick 0 (no reward is computed at reset).
            m, components = self._graph.counts
            stats["cycles"] = m - self.n + components
            stats["components"] = components
        # WorldEnv._info's entries, written out here (one call less per step).
        info = {"time": self.world.time, "true_poses": self._true_planar}
        info.update(stats)
        # Fresh arrays each call: users keep infos, and a tick without a new estimate must not
        # hand out the same object twice.
        for key in self._array_stats:
            if key in info:  # orientation_error: not at reset
                info[key] = info[key].copy()
        return info


def _estimate_spaces(n: int, bound: float, height: float) -> dict[str, spaces.Space]:
    """Observation spaces of the localizer's estimate (see :class:`TeamLocalizationEnv`)."""
    lo = np.array([-bound, -bound, -1.0], dtype=np.float32)
    hi = np.array([bound, bound, height + 1.0], dtype=np.float32)
    return {
        "estimate_position": spaces.Box(np.tile(lo, (n, 1)), np.tile(hi, (n, 1)), dtype=np.float32),
        "estimate_yaw": spaces.Box(-np.pi, np.pi, (n,), np.float32),
        "estimate_std": spaces.Box(0.0, bound, (n, 4), np.float32),
        "estimate_mask": spaces.Box(0, 1, (n,), np.int8),
    }


def _estimate_observation(est) -> dict[str, np.ndarray]:
    """The estimate as observation arrays: zeros where not localized, clipped to the spaces."""
    ok = est.localized
    std = np.sqrt(np.clip(np.diagonal(est.covariance, axis1=1, axis2=2), 0.0, None))
    return {
        "estimate_position": np.where(ok[:, None], est.positions, 0.0).astype(np.float32),
        "estimate_yaw": np.clip(np.where(ok, est.yaw, 0.0), -np.pi, np.pi).astype(np.float32),
        "estimate_std": np.where(ok[:, None], std, 0.0).astype(np.float32),
        "estimate_mask": ok.astype(np.int8),
    }
