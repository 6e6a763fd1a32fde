"""``teamloc/RelativePose-v0``: drive one e-puck so that range + odometry fix the relative pose.

Two e-pucks range to each other (two-way ranging) and know their own wheel odometry. The
unknown is the *relative pose* ``(p, phi)`` of robot 1's start frame in robot 0's start frame:
a point ``x`` of frame 1 is ``p + R(phi) x`` in frame 0, so with the dead-reckoned positions
``a_t`` (robot 0, frame 0) and ``b_t`` (robot 1, frame 1) the ranges are
``d_t = |a_t - p - R(phi) b_t| + noise`` (Shames et al. 2011, Sec. IX-X). The agent drives
robot 0; robot 1 circles open-loop with a speed and turn rate drawn per episode. How well the
ranges fix ``(p, phi)`` depends on the agent's path.

Default scenario (:data:`RELPOSE_SCENARIO`): a 3 m x 3 m walled arena, range noise 2 cm, no
bearings or landmarks, 20 Hz control and sensing, 10 ms physics step (see
:mod:`teamloc.envs.team` for its odometry accuracy), 20 s episodes (400 steps).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teamloc.envs.base import ActionField, ScenarioLike, WorldEnv, odometry_bound, range_bound
from teamloc.estimators.relpose import relative_pose_from_ranges, relpose_crlb
from teamloc.geometry import rot2, wrap_angle
from teamloc.models.scene import EPUCK_MAX_WHEEL_SPEED
from teamloc.sim.control import unicycle_to_wheels

REWARDS = ("error", "crlb")
PARTNER_SPEED = (0.03, 0.08)  # m/s, range of robot 1's forward speed
PARTNER_TURN = (0.15, 0.5)  # rad/s, range of |turn rate| (either sign)

RELPOSE_SCENARIO: dict[str, Any] = {
    "name": "relative-pose",
    "seed": 0,
    "duration": 20.0,
    "physics_dt": 0.01,
    "control_rate": 20.0,
    "sensing_rate": 20.0,
    "arena": {"kind": "open", "size": [3.0, 3.0]},
    "robots": [
        {"kind": "epuck", "count": 2, "poses": [[-0.4, 0.0, 0.0], [0.4, 0.2, 2.0]]},
    ],
    "sensors": {
        "bearing": {"enabled": False},
        "landmark_bearing": {"enabled": False},
        "range": {"max_range": 3.0, "noise_std": 0.02},
    },
}


def partner_position_error(estimate: np.ndarray, truth: np.ndarray, b: np.ndarray) -> float:
    """How far apart two relative poses put robot 1's current position.

    Parameters
    ----------
    estimate, truth : numpy.ndarray
        (3,) relative poses ``(px, py, phi)`` of robot 1's start frame in robot 0's.
    b : numpy.ndarray
        (2,) robot 1's current odometry position in its own start frame [m].

    Returns
    -------
    float
        The distance [m] between ``p + R(phi) b`` of the two, in robot 0's start frame.
    """
    q_est = estimate[:2] + rot2(estimate[2]) @ b
    q_true = truth[:2] + rot2(truth[2]) @ b
    return float(np.hypot(*(q_est - q_true)))


def partner_position_crlb(
    theta: np.ndarray, a: np.ndarray, b: np.ndarray, sigma: float, b_now: np.ndarray
) -> float:
    """Cramer-Rao bound [m] (RMS) on robot 1's position ``p + R(phi) b_now`` in frame 0.

    The bound on ``(p, phi)`` of :func:`teamloc.estimators.relpose.relpose_crlb` mapped
    through the Jacobian of that position.

    Parameters
    ----------
    theta : numpy.ndarray
        (3,) the relative pose ``(px, py, phi)``.
    a, b : numpy.ndarray
        (T, 2) odometry positions of robots 0 and 1 at the range instants [m].
    sigma : float
        Standard deviation of a range [m].
    b_now : numpy.ndarray
        (2,) robot 1's current odometry position [m].

    Returns
    -------
    float
        The bound [m]; ``inf`` when the ranges do not fix all three parameters (fewer than
        three, or a degenerate path).
    """
    if len(a) < 3:
        return float("inf")
    cov = relpose_crlb(a, b, theta[:2], theta[2], sigma)
    if not np.all(np.isfinite(cov)):
        return float("inf")
    g = np.column_stack([np.eye(2), rot2(theta[2] + np.pi / 2) @ b_now])  # d q_now / d theta
    return float(np.sqrt(max(np.trace(g @ cov @ g.T), 0.0)))


class RelativePoseEnv(WorldEnv):
    """Range + odometry relative pose of two e-pucks (see the module docstring).

    Action: ``Box(-1, 1, (2,), float32)``, robot 0's left/right wheel speeds as a fraction of
    the maximum (2 pi rad/s); values outside are clipped, a NaN / inf entry or another shape
    raises ``ValueError`` (nothing is commanded, the partner keeps circling on the next valid
    step). ``flat_actions=True`` is accepted and changes nothing (the action is one ``Box``).

    Observation (``Dict``, ``float32`` and an ``int8`` mask), from the last sensing tick:

    * ``"range"`` (1,) [m, 0..max_range + |bias| + 6 sigma] and ``"range_mask"`` (1,): the
      two-way range between the robots, when measured;
    * ``"odometry"`` (2, 3) [m, m, rad]: dead-reckoned x, y, theta of robot 0 (row 0) and of
      robot 1 (row 1, as if communicated), each in its own start frame.

    With ``flat_observations=True`` the observation is one float32 ``Box`` of 8 entries, in the
    ``Dict``'s key order: ``odometry`` (entries 0-2 robot 0's x, y, theta, 3-5 robot 1's),
    ``range`` (6) and ``range_mask`` (7, 0.0 or 1.0); ``env.observation_slices`` and
    :meth:`unflatten_observation` as in :class:`~teamloc.envs.team.TeamLocalizationEnv`.

    Reward (``reward=``), after every step from the ranges of the episode so far:

    * ``"error"`` (default): minus the distance [m] between robot 1's current position as placed
      by the maximum-likelihood estimate of
      :func:`teamloc.estimators.relpose.relative_pose_from_ranges` and as placed by the true
      relative pose (so both the position and the heading error count). The estimator's cost
      grows with the number of ranges (about 0.1 ms each here), so it sees at most
      ``max_samples`` of them, evenly thinned over the episode (the newest always included);
      ``None`` uses all.
    * ``"crlb"``: minus the Cramer-Rao bound [m] on that position from all the ranges
      (estimator independent; :func:`teamloc.estimators.relpose.relpose_crlb`).

    Both are capped at the arena's diagonal, which is also the value while there is no
    estimate (fewer than 3 ranges, estimator failure, or a path that leaves the pose
    undetermined).

    ``info``: ``time``, ``true_poses`` (2, 3), ``true_relative_pose`` (3,) ``(px, py, phi)``;
    after a step ``collided`` / ``outside``, and ``error`` [m] with ``estimate`` (3,) and
    ``ambiguous`` (once there is an estimate) for the ``"error"`` reward, or ``crlb`` [m].

    Episode end: ``terminated`` when a robot collides or leaves the arena (unless disabled),
    ``truncated`` at the scenario's ``duration``; stepping again before ``reset`` raises
    :class:`gymnasium.error.ResetNeeded`. The env pickles and ``copy.deepcopy``-s with its
    whole state (see :meth:`~teamloc.envs.base.WorldEnv.__getstate__`).

    Other arguments: see :class:`~teamloc.envs.base.WorldEnv`.
    """

    default_scenario = RELPOSE_SCENARIO

    def __init__(
        self,
        scenario: ScenarioLike | None = None,
        render_mode: str | None = None,
        reward: str = "error",
        max_samples: int | None = 100,
        terminate_on_collision: bool = True,
        terminate_on_exit: bool = True,
        render_size: tuple[int, int] = (360, 480),
        rrd_dir: str = "rerun_episodes",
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
        sc = self.scenario
        if sc.kinds != ["epuck", "epuck"]:
            raise ValueError(f"RelativePose-v0 needs exactly two e-pucks, got {sc.kinds}")
        if not (sc.sensors.range.enabled and sc.sensors.odometry.enabled):
            raise ValueError("RelativePose-v0 needs the range sensor and wheel odometry enabled")
        self.reward_kind = reward
        self.max_samples = max_samples
        self.cap = float(np.hypot(*sc.layout.size))
        self._sigma = max(sc.sensors.range.noise_std, 1e-3)
        self._range_high = np.float32(range_bound(sc))
        odo = np.array([odometry_bound(sc)] * 2 + [np.pi], dtype=np.float32)
        self._odo_high = np.broadcast_to(odo, (2, 3)).copy()
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Dict(
            {
                "range": spaces.Box(0.0, self._range_high, (1,), np.float32),
                "range_mask": spaces.MultiBinary(1),
                "odometry": spaces.Box(-self._odo_high, self._odo_high, (2, 3), np.float32),
            }
        )
        x0, x1 = (np.array(r.pose) for r in sc.robots)
        self.true_relative_pose = np.array(
            [*(rot2(x0[2]).T @ (x1[:2] - x0[:2])), wrap_angle(x1[2] - x0[2])]
        )
        own = (sc.robots[0].name,)
        self._finish_spaces(
            [ActionField(None, (2,), own, "left/right wheel speeds", EPUCK_MAX_WHEEL_SPEED)]
        )

    # --- hooks ---------------------------------------------------------------------------
    def _episode_reset(self) -> None:
        rng = self.np_random
        v = rng.uniform(*PARTNER_SPEED)
        w = rng.uniform(*PARTNER_TURN) * rng.choice([-1.0, 1.0])
        self._partner = unicycle_to_wheels(np.array([v]), np.array([w]))[0]
        self._a: list[np.ndarray] = []
        self._b: list[np.ndarray] = []
        self._d: list[float] = []
        self._record()
        self._stats: dict[str, Any] = {}

    def _record(self) -> None:
        """Keep this tick's odometry positions and range (when measured) for the estimator."""
        ranges = self.world.last_measurement["ranges"]
        if len(ranges):
            pose = self.world.wheels.pose
            self._a.append(pose[0, :2].copy())
            self._b.append(pose[1, :2].copy())
            self._d.append(float(ranges["range"][0]))

    def _apply_action(self, action: dict[None, np.ndarray]) -> None:
        own = action[None]  # the wheel speeds [rad/s]: clipped and scaled by the check
        self.world.command(wheels=np.stack([own, self._partner]))

    def _observation(self) -> dict[str, np.ndarray]:
        ranges = self.world.last_measurement["ranges"]
        rng = np.zeros(1, np.float32)
        mask = np.zeros(1, np.int8)
        if len(ranges):
            rng[0] = np.clip(ranges["range"][0], 0.0, self._range_high)
            mask[0] = 1
        odo = np.clip(self.world.wheels.pose.astype(np.float32), -self._odo_high, self._odo_high)
        return {"range": rng, "range_mask": mask, "odometry": odo}

    def _reward(self) -> float:
        self._record()
        a, b = np.array(self._a).reshape(-1, 2), np.array(self._b).reshape(-1, 2)
        d = np.array(self._d)
        b_now = self.world.wheels.pose[1, :2]
        truth = self.true_relative_pose
        if self.reward_kind == "crlb":
            bound = min(partner_position_crlb(truth, a, b, self._sigma, b_now), self.cap)
            self._stats = {"crlb": bound}
            return -bound
        self._stats = {"error": self.cap}
        res = self._estimate(a, b, d)
        if res is not None:
            estimate = np.array([*np.asarray(res.p, dtype=float), float(res.phi)])
            error = min(partner_position_error(estimate, truth, b_now), self.cap)
            self._stats = {"error": error, "estimate": estimate, "ambiguous": bool(res.ambiguous)}
        return -self._stats["error"]

    def _estimate(self, a: np.ndarray, b: np.ndarray, d: np.ndarray):
        """The estimator's result on (a thinning of) the ranges so far; ``None`` without one."""
        if len(d) < 3:
            return None
        if self.max_samples is not None and len(d) > self.max_samples:
            keep = np.unique(np.linspace(len(d) - 1, 0, self.max_samples).round().astype(int))
            a, b, d = a[keep], b[keep], d[keep]
        try:
            return relative_pose_from_ranges(a, b, d, sigma=self._sigma)
        except ValueError:  # data the estimator rejects (e.g. degenerate)
            return None

    def _info(self) -> dict[str, Any]:
        info = super()._info()
        info["true_relative_pose"] = self.true_relative_pose.copy()
        info.update(self._stats)
        return info
