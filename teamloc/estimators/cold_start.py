"""Cold start of team localization: placing a robot with no prior from what ties it to the team.

A robot enters the team estimate (:mod:`teamloc.estimators.team_localization`) when its recent
measurements pin its pose down relative to known things: landmarks at known positions, and
robots already in the estimate. Its unknown is one pose - where it is *now* - because its own
odometry carries every earlier measurement of the last ``horizon`` seconds to the present
(motion compensation). Candidate poses (*seeds*) come from the closed-form and snapshot
estimators, each suited to one kind of data:

* ``"gauge"`` - the team frame's reference robot at the first tick (no landmarks);
* ``"landmark_registration"`` / ``"range_bearing_registration"`` - range and bearing
  sightings of at least two distinct known points (landmarks / placed robots) from the robot:
  the points in the robot's frame against their known positions, a rigid 2-D alignment
  (:func:`teamloc.estimators.metrics.align`, Umeyama's closed form);
* ``"range_bearing_track"`` - placed robots see the robot with range and bearing: its positions
  against its odometry track, aligned the same way (the robot's heading from its motion);
* ``"mutual_bearings"`` - the robot and placed robots see each other: relative headings
  ``theta_j - theta_i = az_ij - az_ji + pi`` (Piovan). At the latest tick with mutual pairs,
  :func:`teamloc.estimators.orientation.frame_localization` (headings by ``synchronize``,
  positions by the global bearing embedding, scale from a range or from two placed robots)
  in a placed robot's frame; and over every buffered pair, the headings' circular mean (the
  synchronization of a star whose other ends are known) with the position along the bearing
  lines;
* ``"bearings"`` - bearings only (to landmarks or between robots): for each heading of a grid,
  the position that best meets every bearing line (linear least squares);
* ``"ranges_odometry"`` - ranges only, to placed robots: the global optimum of the relative
  pose from ranges and odometry (:func:`teamloc.estimators.relpose.relative_pose_from_ranges`,
  Shames et al. Problem 2), which needs the robots to move;
* ``"landmark_formation"`` - two or more unplaced robots with bearings to two or more
  landmarks and ranges among them at one tick: every formation solution of Shames et al.
  (:func:`teamloc.estimators.landmarks.localize_formation`, all minima of the ML cost), each
  refined jointly on all of the tick's measurements among these robots (their bearings to
  each other break the mirror symmetry of two landmarks); when several survive, they are
  followed over the tries and disambiguated by
  :func:`teamloc.estimators.landmarks.track_branches` (odometry path lengths).

Every seed is refined by robust Gauss-Newton on all of the robot's buffered measurements (the
known robots' poses fixed, their uncertainty added to the measurement variances) and accepted
only if the solution is unambiguous (no other seed converges to a distinct pose whose cost is
within ``ambiguity`` of the best), enough measurements agree with it (inliers within
``inlier_sigma`` standard deviations, at least ``min_inlier_fraction`` of them) and its
covariance is tight (``max_position_sigma``, ``max_yaw_sigma``). The placement covariance is the
inverse Gauss-Newton information, inflated by ``inflation``; these measurements were never
fused for this robot (it was not in the estimate), so the prior does not count them twice.

Examples
--------
>>> import numpy as np
>>> from teamloc.estimators.team_data import ScalarFactors, TeamModel
>>> model = TeamModel(kinds=("ground",), landmarks=[[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0]])
>>> hist = History(1, horizon=5.0)
>>> az = np.arctan2([0.0 - 1.0, 2.0 - 1.0, 0.0 - 1.0], [2.0 - 1.0, 0.0 - 1.0, -2.0 - 1.0]) - 0.3
>>> f = ScalarFactors(np.full(3, 3), np.zeros(3, int), np.arange(3), az, np.full(3, 0.01),
...                   np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3, int))
>>> hist.push(0, 0.0, np.zeros((1, 4)), f)
>>> cs = ColdStart(model, "world", ColdStartConfig(min_factors=3))
>>> (p,) = cs.propose(hist, np.zeros((1, 4)), np.zeros(1, bool), np.zeros((1, 4, 4)), True)
>>> p.method, np.round(p.pose[[0, 1, 3]], 6).tolist()
('bearings', [1.0, 1.0, 0.3])
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from teamloc.estimators import team_factors as tf
from teamloc.estimators.graphs import validate_count, validate_number
from teamloc.estimators.landmarks import localize_formation, track_branches
from teamloc.estimators.metrics import align
from teamloc.estimators.odometry import between, compose
from teamloc.estimators.orientation import frame_localization
from teamloc.estimators.relpose import relative_pose_from_ranges
from teamloc.estimators.team_data import ScalarFactors, TeamModel
from teamloc.geometry import wrap_angle

__all__ = ["ColdStart", "ColdStartConfig", "History", "Proposal", "SEED_METHODS"]

SEED_METHODS = (
    "gauge",
    "landmark_registration",
    "range_bearing_registration",
    "range_bearing_track",
    "mutual_bearings",
    "bearings",
    "ranges_odometry",
    "landmark_formation",
)
_HEADING_GRID = 24


@dataclass(frozen=True)
class ColdStartConfig:
    """Settings of the cold start (see the module docstring).

    Attributes
    ----------
    horizon : float
        Seconds of measurements and odometry kept for placing a robot (> 0).
    every : int
        Try to place unplaced robots every this many ticks (>= 1).
    min_factors : int
        Scalar measurements a robot needs before a try (>= 3).
    max_position_sigma, max_yaw_sigma : float
        Largest accepted placement standard deviations [m], [rad].
    inlier_sigma : float
        Whitened residual within which a measurement agrees with a solution.
    min_inlier_fraction : float
        Fraction of the measurements that must agree, in (0, 1].
    ambiguity : float
        Cost margin (chi-square units) by which the best solution must beat any distinct one.
    inflation : float
        Factor on the placement covariance (>= 1): the odometry that carried the measurements
        to the present is not in the Gauss-Newton information.
    gauge_sigma : float
        Standard deviation of the reference robot's first pose in the team frame (> 0).
    min_parallax : float
        Azimuths alone (no range, no elevation) to fewer than three distinct known points fix
        a pose only through motion: the direction to some point must turn by at least this
        much [rad] over the buffered measurements. Two landmarks seen from a robot that
        barely moves leave it anywhere on an arc, and there the Gauss-Newton covariance of
        a wrong point of the arc looks tight (measured: 2 m off with sigma 0.12 m after 7 cm of
        motion), so the test is geometric.
    formation_merge : float
        ``merge_seeds`` of the landmark-formation solve (fraction of the scene, >= 0): seeds
        already in a found minimum's basin are skipped (24 robots: the cold start's formation
        solve several times cheaper; 0 tries every seed).
    """

    horizon: float = 10.0
    every: int = 5
    min_factors: int = 6
    max_position_sigma: float = 0.3
    max_yaw_sigma: float = 0.15
    inlier_sigma: float = 3.0
    min_inlier_fraction: float = 0.75
    ambiguity: float = 9.0
    inflation: float = 2.0
    gauge_sigma: float = 1e-4
    min_parallax: float = 0.2
    formation_merge: float = 0.02

    def __post_init__(self) -> None:
        for name, low in (("every", 1), ("min_factors", 3)):
            value = validate_count(getattr(self, name), f"ColdStartConfig.{name}", minimum=low)
            object.__setattr__(self, name, value)  # frozen: the checked plain int
        numbers = {  # field: validate_number bounds
            "horizon": {"above": 0.0},
            "max_position_sigma": {"above": 0.0},
            "max_yaw_sigma": {"above": 0.0},
            "inlier_sigma": {"above": 0.0},
            "min_inlier_fraction": {"above": 0.0, "at_most": 1.0},
            "ambiguity": {"at_least": 0.0},
            "inflation": {"at_least": 1.0},
            "gauge_sigma": {"above": 0.0},
            "min_parallax": {"at_least": 0.0, "at_most": np.pi},
            "formation_merge": {"at_least": 0.0},
        }
        for name, bounds in numbers.items():
            value = validate_number(getattr(self, name), f"ColdStartConfig.{name}", **bounds)
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class Proposal:
    """A placement: robot, pose ``(x, y, z, yaw)`` now, its (4, 4) covariance, the method and
    the robots it was placed relative to.

    Attributes
    ----------
    robot : int
        The robot placed.
    pose : (4,) ndarray
        Its pose ``(x, y, z, yaw)`` at the latest tick, in the estimate's frame (z: the model
        height for ground robots).
    covariance : (4, 4) ndarray
        The placement covariance (zero z row and column for ground robots).
    method : str
        The seed method that found it, one of :data:`SEED_METHODS`.
    anchors : tuple of int
        The placed robots whose measurements tied it (empty for landmarks or the gauge).
    """

    robot: int
    pose: np.ndarray
    covariance: np.ndarray
    method: str
    anchors: tuple[int, ...] = ()


@dataclass
class _Tick:
    tick: int
    time: float
    delta: np.ndarray  # (N, 4) odometry increments from the previous tick
    factors: ScalarFactors
    X: np.ndarray | None = None  # (N, 4) estimate after the tick's update
    active: np.ndarray | None = None
    covs: np.ndarray | None = None


class History:
    """The last ``horizon`` seconds of measurements, odometry and team estimates.

    The cold start's input: a localizer pushes every tick's odometry and factors, then
    records its estimate after the tick's update (:meth:`ColdStart.propose` reads the
    measurements of ticks with a recorded estimate only).

    Parameters
    ----------
    n_robots : int
        Team size N.
    horizon : float
        Seconds kept [s]: ticks older than ``horizon`` before the latest are dropped.

    Attributes
    ----------
    ticks : collections.deque
        The kept ticks, oldest first.

    Examples
    --------
    >>> h = History(1, horizon=1.0)
    >>> odo = np.array([[0.1, 0.0, 0.0, 0.0]])  # robot 0 moves 10 cm per tick
    >>> for k in range(4):
    ...     h.push(k, 0.5 * k, odo, ScalarFactors.empty())
    >>> [t.tick for t in h.ticks]  # tick 0 (t = 0 s) is more than 1 s before t = 1.5 s
    [1, 2, 3]
    """

    def __init__(self, n_robots: int, horizon: float) -> None:
        self.n, self.horizon = n_robots, horizon
        self.ticks: deque[_Tick] = deque()

    def push(
        self,
        tick: int,
        time: float,
        delta: np.ndarray,
        factors: ScalarFactors,
    ) -> None:
        """Add a tick's odometry increments and factors.

        Parameters
        ----------
        tick : int
            The tick's index.
        time : float
            Its time [s], not earlier than the previous tick's.
        delta : (N, 4) ndarray
            Each robot's odometry increment ``(dx, dy, dz, dyaw)`` from the previous tick
            (body frame; copied).
        factors : ScalarFactors
            The tick's measurements.

        Examples
        --------
        >>> h = History(2, horizon=5.0)
        >>> delta = np.array([[0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.2]])
        >>> h.push(0, 0.0, delta, ScalarFactors.empty())
        >>> len(h.ticks), h.ticks[-1].delta.tolist()
        (1, [[0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.2]])
        """
        delta = np.array(delta, dtype=float).reshape(self.n, 4)
        self.ticks.append(_Tick(tick=tick, time=time, delta=delta, factors=factors))
        while self.ticks and self.ticks[0].time < time - self.horizon:
            self.ticks.popleft()

    def record_estimate(
        self, X: np.ndarray, active: np.ndarray, covs: np.ndarray | Callable[[], np.ndarray]
    ) -> None:
        """The team estimate after the latest tick's update: poses, which robots are in it,
        and their (N, 4, 4) covariances (an array, or a callable giving it when needed).

        Parameters
        ----------
        X : (N, 4) ndarray
            Poses ``(x, y, z, yaw)`` (copied).
        active : (N,) bool ndarray
            The robots in the estimate (copied).
        covs : (N, 4, 4) ndarray or callable
            Their covariances, or a function of no arguments returning them (evaluated only
            if a placement needs them).

        Examples
        --------
        >>> h = History(1, horizon=5.0)
        >>> h.push(0, 0.0, np.zeros((1, 4)), ScalarFactors.empty())
        >>> h.record_estimate(np.ones((1, 4)), np.ones(1, bool), np.zeros((1, 4, 4)))
        >>> h.ticks[-1].X.tolist(), h.ticks[-1].active.tolist()
        ([[1.0, 1.0, 1.0, 1.0]], [True])
        """
        last = self.ticks[-1]
        last.X, last.active, last.covs = X.copy(), active.copy(), covs

    def _tracks(self) -> np.ndarray:
        """(K, N, 4): each robot's odometry pose at every kept tick in its body frame now."""
        K = len(self.ticks)
        fwd = np.zeros((K, self.n, 4))
        for k in range(1, K):
            fwd[k] = compose(fwd[k - 1], self.ticks[k].delta)
        now = np.repeat(fwd[-1][None], K, axis=0).reshape(-1, 4)
        return between(now, fwd.reshape(-1, 4)).reshape(K, self.n, 4)


@dataclass
class _Resection:
    """One robot's buffered measurements against known things, for Gauss-Newton in its pose
    now. ``q`` are its odometry poses (relative to now) at each factor's tick; ``known`` the
    other end's pose (robots) and ``known_cov`` its covariance; ``observer`` whether the robot
    is the factor's observer."""

    robot: int
    f: ScalarFactors
    q: np.ndarray
    known: np.ndarray
    known_cov: np.ndarray
    observer: np.ndarray
    anchors: tuple[int, ...] = field(default=())


class ColdStart:
    """Places robots that are not in the estimate (see the module docstring).

    Parameters
    ----------
    model : TeamModel
    frame : str
        ``"world"`` or ``"team"``.
    config : ColdStartConfig, optional
    """

    def __init__(self, model: TeamModel, frame: str, config: ColdStartConfig | None = None) -> None:
        self.model, self.frame = model, frame
        self.config = ColdStartConfig() if config is None else config
        self.air = model.air
        self.zfix = np.where(self.air, 0.0, model.ground_z)
        self.eye_dz = model.eye_dz
        self.landmarks = np.ascontiguousarray(model.landmarks, dtype=float)
        self._calls = 0
        # Formation candidates of recent tries: (agents, tick, solutions (k, n, 2)).
        self._formations: list[tuple[tuple[int, ...], int, np.ndarray]] = []

    def propose(
        self,
        history: History,
        X: np.ndarray,
        active: np.ndarray,
        covs: np.ndarray | Callable[[], np.ndarray],
        first: bool,
        reference: int = 0,
    ) -> list[Proposal]:
        """Placements for robots not ``active`` at the latest tick of ``history``.

        Tries every ``config.every`` calls (and at the first tick); the current estimate is
        recorded into ``history`` for the latest tick when it tries.

        Parameters
        ----------
        history : History
            Recent measurements and estimates (the latest tick's estimate not yet recorded).
        X, active, covs : (N, 4), (N,) arrays and (N, 4, 4) array or a callable giving it
            The current team estimate.
        first : bool
            Whether this is the run's first tick (the gauge is placed then).
        reference : int
            The team frame's reference robot.

        Returns
        -------
        list of Proposal
            At most one per unplaced robot; at the first tick in the team frame, only the
            gauge (the reference robot at the origin).

        Examples
        --------
        In the team frame the first tick places the reference robot at the origin:

        >>> cs = ColdStart(TeamModel(kinds=("ground", "ground")), "team")
        >>> hist = History(2, horizon=5.0)
        >>> hist.push(0, 0.0, np.zeros((2, 4)), ScalarFactors.empty())
        >>> (p,) = cs.propose(hist, np.zeros((2, 4)), np.zeros(2, bool), np.zeros((2, 4, 4)), True)
        >>> p.robot, p.method, p.pose.tolist(), np.sqrt(np.diag(p.covariance)).tolist()
        (0, 'gauge', [0.0, 0.0, 0.0, 0.0], [0.0001, 0.0001, 0.0, 0.0001])
        """
        if first and self.frame == "team" and not active[reference]:
            pose = np.array([0.0, 0.0, self.zfix[reference], 0.0])
            cov = np.diag(np.array([1.0, 1.0, 1.0 if self.air[reference] else 0.0, 1.0]))
            return [Proposal(reference, pose, cov * self.config.gauge_sigma**2, "gauge")]
        self._calls += 1
        if not first and (self._calls - 1) % self.config.every:
            return []
        if not len(history.ticks) or active.all():
            return []
        history.record_estimate(X, active, covs)
        tracks = history._tracks()
        out = self._formation(history, active)
        placed = {p.robot for p in out}
        for r in np.flatnonzero(~active):
            if r in placed:
                continue
            res = self._resection(history, tracks, int(r))
            if res is None or len(res.f) < self.config.min_factors:
                continue
            best = self._solve(res)
            if best is not None:
                out.append(best)
        return out

    # --- the formation of unplaced robots (Shames et al.) ----------------------------------
    def _formation(self, history: History, active: np.ndarray) -> list[Proposal]:
        """Two or more unplaced robots that see two or more landmarks by bearing at the latest
        tick, tied by ranges among them: the formation solutions of
        :func:`~teamloc.estimators.landmarks.localize_formation` (all minima of the ML cost);
        a unique one is used at once, several are followed over tries by
        :func:`~teamloc.estimators.landmarks.track_branches` until one branch remains."""
        if len(self.landmarks) < 2:
            return []
        last = history.ticks[-1]
        problem = _formation_problem(last.factors, active | self.air, self.landmarks)
        if problem is None:
            self._formations = []
            return []
        agents, angles, edges, dist, sa, sd = problem
        try:
            res = localize_formation(
                self.landmarks[:, :2], angles, edges, dist, n_agents=len(agents), cost="ml",
                sigma_angle=sa, sigma_distance=sd, merge_seeds=self.config.formation_merge,
            )  # fmt: skip
        except ValueError:
            return []
        if res.status != "ok":
            return []
        keep = res.costs <= res.costs[0] + self.config.ambiguity
        sols = self._consistent(last.factors, agents, res.solutions[keep])
        if self._formations and self._formations[-1][0] != agents:
            self._formations = []
        self._formations.append((agents, last.tick, sols))
        if len(sols) > 1:
            sols = self._track_formation(history, agents)
            if sols is None:
                return []
        self._formations = []
        return self._place_formation(last.factors, agents, sols[0], edges, dist, sd)

    def _consistent(
        self, f: ScalarFactors, agents: tuple[int, ...], sols: np.ndarray
    ) -> np.ndarray:
        """The candidate formations whose poses also fit this tick's other measurements among
        the agents (their bearings to each other break the mirror symmetry of two landmarks),
        within ``ambiguity`` of the best."""
        if len(sols) < 2:
            return sols
        refined, costs = [], []
        for sol in sols:
            out = _refine_formation(
                f, agents, self._headings(f, agents, sol), self.landmarks, self.zfix,
                self.eye_dz, self.air, self.config.inlier_sigma,
            )  # fmt: skip
            if out is not None:
                refined.append(out[0][:, :2])
                costs.append(out[3])
        if not refined:
            return sols[:0]
        costs = np.array(costs)
        keep = costs <= costs.min() + self.config.ambiguity
        # Minima that refine to the same formation are one candidate.
        uniq: list[np.ndarray] = []
        for k in np.flatnonzero(keep)[np.argsort(costs[keep])]:
            if all(np.abs(refined[k] - u).max() > 3 * self.config.max_position_sigma for u in uniq):
                uniq.append(refined[k])
        return np.array(uniq)

    def _headings(self, f: ScalarFactors, agents: tuple[int, ...], positions: np.ndarray):
        """(n, 4) poses: the positions with each agent's heading from its landmark bearings."""
        lm = f.kind == tf.LANDMARK_AZIMUTH
        poses = np.zeros((len(agents), 4))
        for k, r in enumerate(agents):
            sel = lm & (f.a == r)
            d = self.landmarks[f.b[sel], :2] - positions[k]
            yaw = np.arctan2(d[:, 1], d[:, 0]) - f.z[sel]
            heading = np.arctan2(np.sin(yaw).sum(), np.cos(yaw).sum())
            poses[k] = [positions[k, 0], positions[k, 1], self.zfix[r], heading]
        return poses

    def _track_formation(self, history: History, agents: tuple[int, ...]) -> np.ndarray | None:
        """The last positions of the one branch left, or None while several remain."""
        sets = [s for _, _, s in self._formations]
        if len(sets) < 3:
            return None
        ticks = [t for _, t, _ in self._formations]
        steps = _path_lengths(history, ticks, agents)
        try:
            tr = track_branches(sets, sigma=0.02 + 0.1 * steps, step_lengths=steps)
        except ValueError:
            return None
        if tr.n_branches[-1] != 1 or tr.branch_index[-1] < 0:
            return None
        return tr.estimate[-1][None]

    def _place_formation(self, f, agents, positions, edges, dist, sd) -> list[Proposal]:
        """Headings from each agent's landmark bearings, then a joint robust Gauss-Newton of
        the agents' poses on this tick's measurements among them; placed if enough of them
        agree and the information (its inverse, inflated, is the covariance) is tight."""
        cfg = self.config
        seed = self._headings(f, agents, positions)
        sol = _refine_formation(
            f, agents, seed, self.landmarks, self.zfix, self.eye_dz, self.air, cfg.inlier_sigma
        )
        if sol is None:
            return []
        poses, info, inliers, _ = sol
        if inliers.mean() < cfg.min_inlier_fraction:
            return []
        try:
            cov = np.linalg.inv(info)
        except np.linalg.LinAlgError:
            return []
        out = []
        for k, r in enumerate(agents):
            c = cov[3 * k : 3 * k + 3, 3 * k : 3 * k + 3]
            sig = np.sqrt(np.clip(np.diag(c), 0, None))
            if max(sig[0], sig[1]) > cfg.max_position_sigma or sig[2] > cfg.max_yaw_sigma:
                return []
            full = np.zeros((4, 4))
            full[np.ix_([0, 1, 3], [0, 1, 3])] = c * cfg.inflation
            out.append(Proposal(int(r), poses[k], full, "landmark_formation", ()))
        return out

    # --- data -----------------------------------------------------------------------------
    def _resection(self, history: History, tracks: np.ndarray, r: int) -> _Resection | None:
        parts, q, known, kcov, obs = [], [], [], [], []
        anchors: set[int] = set()
        for k, t in enumerate(history.ticks):
            f = t.factors
            if not len(f) or t.active is None:
                continue
            is_lm = f.kind >= tf.LANDMARK_AZIMUTH
            as_obs = (f.a == r) & (is_lm | t.active[np.where(is_lm, 0, f.b)])
            as_tgt = ~is_lm & (f.b == r) & t.active[f.a]
            sel = np.flatnonzero(as_obs | as_tgt)
            if not len(sel):
                continue
            other = np.where(as_obs[sel], np.where(is_lm[sel], r, f.b[sel]), f.a[sel])
            parts.append(f.select(sel))
            q.append(np.repeat(tracks[k, r][None], len(sel), axis=0))
            known.append(t.X[other])
            if callable(t.covs):
                t.covs = t.covs()
            kcov.append(np.where(is_lm[sel][:, None, None], 0.0, t.covs[other]))
            obs.append(as_obs[sel])
            anchors |= {int(o) for o, lm in zip(other, is_lm[sel], strict=True) if not lm}
        if not parts:
            return None
        return _Resection(
            robot=r,
            f=ScalarFactors.concatenate(parts),
            q=np.concatenate(q),
            known=np.concatenate(known),
            known_cov=np.concatenate(kcov),
            observer=np.concatenate(obs),
            anchors=tuple(sorted(anchors)),
        )

    # --- solving --------------------------------------------------------------------------
    def _solve(self, res: _Resection) -> Proposal | None:
        seeds = self._screen(res, self._seeds(res))
        if not seeds:
            return None
        solutions = []
        for pose, method in seeds:
            sol = self._refine(res, pose)
            if sol is not None:
                solutions.append((*sol, method))
        if not solutions:
            return None
        solutions.sort(key=lambda s: s[1])
        pose, cost, info, inliers, method = solutions[0]
        cfg = self.config
        for other, c2, *_ in solutions[1:]:
            d = other - pose
            d[3] = wrap_angle(d[3])
            distinct = (
                np.hypot(d[0], d[1]) > 3 * cfg.max_position_sigma
                or abs(d[3]) > 3 * cfg.max_yaw_sigma
            )
            if distinct and c2 - cost < cfg.ambiguity:
                return None
        if inliers.mean() < cfg.min_inlier_fraction or inliers.sum() < cfg.min_factors:
            return None
        if not self._observable(res, pose):
            return None
        dofs = self._dofs(res.robot)
        try:
            cov_d = np.linalg.inv(info)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(cov_d)) or np.any(np.diag(cov_d) <= 0):
            return None
        sig = np.sqrt(np.diag(cov_d))
        if max(sig[0], sig[1]) > cfg.max_position_sigma or sig[-1] > cfg.max_yaw_sigma:
            return None
        cov = np.zeros((4, 4))
        cov[np.ix_(dofs, dofs)] = cov_d * cfg.inflation
        return Proposal(res.robot, pose, cov, method, res.anchors)

    def _observable(self, res: _Resection, pose: np.ndarray) -> bool:
        """Whether the measurements fix the pose by their geometry (``min_parallax``): some
        range or elevation, three distinct known points, or enough parallax."""
        f = res.f
        if np.any(f.kind % 3 != tf.AZIMUTH):
            return True
        lm = f.kind >= tf.LANDMARK_AZIMUTH
        point = np.where(lm, f.b, np.where(res.observer, f.b, f.a) + len(self.landmarks))
        keys = np.unique(point)
        if len(keys) >= 3:
            return True
        d = self._known_points(res)[:, :2] - self._poses(res, pose)[:, :2]
        ang = np.arctan2(d[:, 1], d[:, 0])
        turn = 0.0
        for key in keys:
            a = ang[point == key]
            mean = np.arctan2(np.sin(a).sum(), np.cos(a).sum())
            dev = wrap_angle(a - mean)
            turn = max(turn, float(dev.max() - dev.min()))
        return turn >= self.config.min_parallax

    def _screen(self, res: _Resection, seeds: list, keep: int = 6) -> list:
        """The ``keep`` seeds of lowest robust cost (a heading grid gives many poor seeds; a
        few Gauss-Newton steps from the best ones find every basin that matters)."""
        if len(seeds) <= keep:
            return seeds
        c = self.config.inlier_sigma
        costs = []
        for pose, _ in seeds:
            u = self._linearize(res, np.asarray(pose, dtype=float))[0]
            a = np.abs(u)
            costs.append(
                np.sum(np.where(a <= c, a * a, 2 * c * a - c * c))
                if np.all(np.isfinite(u))
                else np.inf
            )
        order = np.argsort(costs, kind="stable")[:keep]
        return [seeds[i] for i in order]

    def _dofs(self, r: int) -> np.ndarray:
        return np.array([0, 1, 2, 3]) if self.air[r] else np.array([0, 1, 3])

    def _poses(self, res: _Resection, pose: np.ndarray) -> np.ndarray:
        return compose(np.repeat(pose[None], len(res.q), axis=0), res.q)

    def _linearize(self, res: _Resection, pose: np.ndarray):
        """Whitened residuals (m,), their Jacobian over the robot's pose now (m, dofs) and the
        effective standard deviations."""
        f, r = res.f, res.robot
        mine = self._poses(res, pose)
        pa = np.where(res.observer[:, None], mine, res.known)
        pb = np.where(res.observer[:, None], res.known, mine)
        resid, ja, jb = tf.measurement_jacobians(
            f.kind,
            f.a,
            f.b,
            f.z,
            f.oa,
            f.ob,
            pa,
            pb,
            self.landmarks,
            self.zfix,
            self.eye_dz,
            self.air,
        )
        j_mine = np.where(res.observer[:, None], ja, jb)
        j_known = np.where(res.observer[:, None], jb, ja)
        var = f.sigma**2 + np.einsum("mi,mij,mj->m", j_known, res.known_cov, j_known)
        # d pose(t) / d pose_now through compose(pose_now, q): the yaw moves the position.
        c, s = np.cos(pose[3]), np.sin(pose[3])
        M = np.repeat(np.eye(4)[None], len(res.q), axis=0)
        M[:, 0, 3] = -s * res.q[:, 0] - c * res.q[:, 1]
        M[:, 1, 3] = c * res.q[:, 0] - s * res.q[:, 1]
        J = np.einsum("mi,mij->mj", j_mine, M)[:, self._dofs(r)]
        sd = np.sqrt(var)
        return resid / sd, J / sd[:, None], sd

    def _refine(self, res: _Resection, pose: np.ndarray, iterations: int = 15):
        """Robust Gauss-Newton from ``pose``: (pose, cost, information, inlier mask) or None."""
        pose = pose.astype(float).copy()
        dofs = self._dofs(res.robot)
        c = self.config.inlier_sigma
        for _ in range(iterations):
            u, J, _ = self._linearize(res, pose)
            if not np.all(np.isfinite(u)):
                return None
            w = np.where(np.abs(u) <= c, 1.0, c / np.maximum(np.abs(u), 1e-300))
            H = J.T @ (w[:, None] * J)
            try:
                step = np.linalg.solve(H + 1e-9 * np.eye(len(dofs)), J.T @ (w * u))
            except np.linalg.LinAlgError:
                return None
            # u = (z - h) / sd and J = dh/dpose / sd: u(pose + step) ~ u - J step.
            pose[dofs] += step
            pose[3] = wrap_angle(pose[3])
            if np.linalg.norm(step) < 1e-10:
                break
        u, J, _ = self._linearize(res, pose)
        if not np.all(np.isfinite(u)):
            return None
        inliers = np.abs(u) <= c
        cost = float(np.sum(np.where(inliers, u**2, 2 * c * np.abs(u) - c * c)))
        info = J[inliers].T @ J[inliers]
        return pose, cost, info, inliers

    # --- seeds ----------------------------------------------------------------------------
    def _seeds(self, res: _Resection) -> list[tuple[np.ndarray, str]]:
        seeds = []
        z0 = self._z_seed(res)
        for make in (self._registration_seeds, self._track_seeds, self._mutual_seeds):
            seeds += make(res, z0)
        if not seeds:
            seeds += self._bearing_seeds(res, z0)
        if not seeds:
            seeds += self._range_seeds(res, z0)
        return seeds

    def _z_seed(self, res: _Resection) -> float:
        r = res.robot
        if not self.air[r]:
            return float(self.zfix[r])
        return 1.0

    def _known_points(self, res: _Resection) -> np.ndarray:
        """World sensor-origin position (m, 3) of each factor's known end at its instant."""
        f = res.f
        lm = f.kind >= tf.LANDMARK_AZIMUTH
        out = np.zeros((len(f), 3))
        if lm.any():
            out[lm] = self.landmarks[f.b[lm]]
        rob = ~lm
        if rob.any():
            other = np.where(res.observer, f.b, f.a)[rob]
            off = np.where(res.observer[:, None], f.ob, f.oa)[rob]
            k = res.known[rob]
            c, s = np.cos(k[:, 3]), np.sin(k[:, 3])
            out[rob, 0] = k[:, 0] + c * off[:, 0] - s * off[:, 1]
            out[rob, 1] = k[:, 1] + s * off[:, 0] + c * off[:, 1]
            out[rob, 2] = np.where(self.air[other], k[:, 2], self.zfix[other]) + self.eye_dz[other]
        return out

    def _paired(self, res: _Resection, observer: bool):
        """(azimuth index, range index) pairs: an azimuth with the robot on the given side and
        a range between the same two ends at the same tick (robot ranges in either order)."""
        f = res.f
        az = np.flatnonzero((f.kind % 3 == tf.AZIMUTH) & (res.observer == observer))
        rg = np.flatnonzero(f.kind % 3 == tf.RANGE)
        if not len(az) or not len(rg):
            return np.zeros((0, 2), int)

        def key(i: int) -> tuple:
            lm = bool(f.kind[i] >= tf.LANDMARK_AZIMUTH)
            ends = (int(f.a[i]), int(f.b[i])) if lm else tuple(sorted((int(f.a[i]), int(f.b[i]))))
            return (int(f.tick[i]), lm, ends)

        by_key = {key(i): i for i in rg}
        pairs = [(i, by_key[key(i)]) for i in az if key(i) in by_key]
        return np.array(pairs, dtype=int).reshape(-1, 2)

    def _registration_seeds(self, res: _Resection, z0: float):
        """The robot sights known points with range and bearing: align the points."""
        pairs = self._paired(res, observer=True)
        if len(pairs) < 2:
            return []
        f = res.f
        i, j = pairs[:, 0], pairs[:, 1]
        world = self._known_points(res)[i, :2]
        if np.ptp(world, axis=0).max() < 0.2:
            return []
        # Sighted point in the robot's frame now: q(t) + offset, then range along azimuth.
        at = compose(res.q[i], np.column_stack([f.oa[i, :2], np.zeros(len(i)), f.oa[i, 2]]))
        ang = at[:, 3] + f.z[i]
        local = at[:, :2] + f.z[j][:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        try:
            al = align(local, world, scale=False)
        except ValueError:
            return []
        yaw = float(np.arctan2(al.rotation[1, 0], al.rotation[0, 0]))
        lm = bool(np.all(f.kind[i] >= tf.LANDMARK_AZIMUTH))
        method = "landmark_registration" if lm else "range_bearing_registration"
        return [(np.array([*al.translation, z0, yaw]), method)]

    def _track_seeds(self, res: _Resection, z0: float):
        """Placed robots sight the robot with range and bearing: align its odometry track."""
        pairs = self._paired(res, observer=False)
        if len(pairs) < 2:
            return []
        f = res.f
        i, j = pairs[:, 0], pairs[:, 1]
        k = res.known[i]
        eye = self._known_points(res)[i, :2]
        ang = k[:, 3] + f.oa[i, 2] + f.z[i]
        world = eye + f.z[j][:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        local = compose(res.q[i], np.column_stack([f.ob[i, :2], np.zeros(len(i)), f.ob[i, 2]]))[
            :, :2
        ]
        if np.ptp(local, axis=0).max() < 0.2:
            return []
        try:
            al = align(local, world, scale=False)
        except ValueError:
            return []
        yaw = float(np.arctan2(al.rotation[1, 0], al.rotation[0, 0]))
        return [(np.array([*al.translation, z0, yaw]), "range_bearing_track")]

    def _mutual_seeds(self, res: _Resection, z0: float):
        """The robot and placed robots see each other: at the latest tick with mutual pairs,
        :func:`~teamloc.estimators.orientation.frame_localization` (headings synchronized
        over the mutual pairs, positions from the global bearing embedding, scale from a
        range or from two placed robots) in a placed robot's frame; over all the buffered
        pairs, the synchronized heading with the position along the bearing lines."""
        f = res.f
        az = f.kind == tf.AZIMUTH
        mine = np.flatnonzero(az & res.observer)
        theirs = np.flatnonzero(az & ~res.observer)
        if not len(mine) or not len(theirs):
            return []
        index = {(f.tick[i], f.a[i], f.b[i]): i for i in theirs}
        pairs = [
            (i, index[(f.tick[i], f.b[i], f.a[i])])
            for i in mine
            if (f.tick[i], f.b[i], f.a[i]) in index
        ]
        if not pairs:
            return []
        i, j = np.array(pairs).T
        seeds = self._frame_seed(res, z0, i, j)
        return seeds + self._bearing_seeds(
            res, z0, headings=np.array([self._mutual_heading(res, i, j)]), method="mutual_bearings"
        )

    def _mutual_heading(self, res: _Resection, i: np.ndarray, j: np.ndarray) -> float:
        """The robot's heading now from mutual pairs (``i`` its azimuths, ``j`` the placed
        robots'), each placed robot's heading known: the synchronization of a star graph
        whose other ends are fixed, which is the circular mean of the pairs' headings
        ``theta_r = theta_b + az_br - az_rb + pi`` (Piovan eq. 3.2), each carried to now by
        the robot's odometry."""
        f = res.f
        yaw_b = res.known[i, 3] + f.oa[j, 2]
        yaw_at = yaw_b + wrap_angle(f.z[j] - f.z[i] + np.pi) - f.ob[j, 2]
        yaw_now = wrap_angle(yaw_at - res.q[i, 3])
        return float(np.arctan2(np.sin(yaw_now).sum(), np.cos(yaw_now).sum()))

    def _frame_seed(self, res: _Resection, z0: float, i: np.ndarray, j: np.ndarray):
        """Frame localization of the robot and the placed robots it sees mutually at the
        latest such tick (ground robots; a star graph, bearing rigid), mapped into the
        estimate's frame through the placed robots' poses and carried to now by odometry."""
        f = res.f
        if self.air[res.robot]:
            return []
        last = f.tick[i] == f.tick[i].max()
        i, j = i[last], j[last]
        others = f.b[i]
        if self.air[others].any():
            return []
        k = len(others)
        # Nodes 0..k-1: the placed robots; node k: this robot. Each edge (m, k): az at m is
        # the placed robot's azimuth of the robot, az at k the robot's azimuth of it.
        edges = np.column_stack([np.arange(k), np.full(k, k)])
        rg = np.flatnonzero((f.kind == tf.RANGE) & (f.tick == f.tick[i[0]]))
        ranges = np.full(k, np.nan)
        for m, b in enumerate(others):
            hit = rg[((f.a[rg] == b) | (f.b[rg] == b))]
            if len(hit):
                ranges[m] = float(np.mean(f.z[hit]))
        if np.isnan(ranges).all() and k < 2:
            return []  # no scale
        try:
            fr = frame_localization(k + 1, edges, f.z[j], f.z[i], ranges)
        except ValueError:
            return []
        if not fr.rigid:
            return []
        known = res.known[i]
        if fr.scale_fixed:
            # node 0's frame -> the estimate's frame through node 0's pose
            c, s_ = np.cos(known[0, 3]), np.sin(known[0, 3])
            R = np.array([[c, -s_], [s_, c]])
            xy = known[0, :2] + R @ fr.positions[k]
            yaw = known[0, 3] + fr.theta[k]
        else:
            # unit scale: the similarity that puts the placed robots where they are
            try:
                fit = align(fr.positions[:k], known[:, :2], scale=True)
            except ValueError:
                return []
            xy = fit.apply(fr.positions[k][None])[0]
            yaw = np.arctan2(fit.rotation[1, 0], fit.rotation[0, 0]) + fr.theta[k]
        at = np.array([[xy[0], xy[1], z0, wrap_angle(yaw)]])
        q = res.q[i[0]][None]
        now = compose(at, between(q, np.zeros((1, 4))))[0]
        now[2] = z0
        return [(now, "mutual_bearings")]

    def _bearing_seeds(self, res: _Resection, z0: float, headings=None, method: str = "bearings"):
        """For each heading, the position that best meets every azimuth line (linear least
        squares on the lines' cross products)."""
        f = res.f
        az = np.flatnonzero(f.kind % 3 == tf.AZIMUTH)
        if len(az) < 2:
            return []
        pts = self._known_points(res)[az, :2]
        q, obs = res.q[az], res.observer[az]
        if headings is None:
            headings = np.linspace(-np.pi, np.pi, _HEADING_GRID, endpoint=False)
        seeds = []
        for yaw in headings:
            c, s = np.cos(yaw), np.sin(yaw)
            rq = np.column_stack([c * q[:, 0] - s * q[:, 1], s * q[:, 0] + c * q[:, 1]])
            off = np.where(obs[:, None], f.oa[az], f.ob[az])
            yaw_t = yaw + q[:, 3] + off[:, 2]
            ro = np.column_stack(
                [
                    np.cos(yaw_t) * off[:, 0] - np.sin(yaw_t) * off[:, 1],
                    np.sin(yaw_t) * off[:, 0] + np.cos(yaw_t) * off[:, 1],
                ]
            )
            # Observer: direction from the robot; target: from the known observer.
            known_yaw = res.known[az, 3] + np.where(obs, 0.0, f.oa[az, 2])
            ang = np.where(obs, yaw_t + f.z[az], known_yaw + f.z[az])
            d = np.column_stack([np.cos(ang), np.sin(ang)])
            # Lines: the robot's eye e = T + R q + R_t o lies on the line through P along d.
            base = pts - rq - ro
            A = np.column_stack([-d[:, 1], d[:, 0]])
            b = -d[:, 1] * base[:, 0] + d[:, 0] * base[:, 1]
            if np.linalg.matrix_rank(A) < 2:
                continue
            t_xy = np.linalg.lstsq(A, b, rcond=None)[0]
            seeds.append((np.array([t_xy[0], t_xy[1], z0, yaw]), method))
        return seeds

    def _range_seeds(self, res: _Resection, z0: float):
        """Ranges only: relative pose from ranges and odometry (global optimum)."""
        f = res.f
        rg = np.flatnonzero(f.kind % 3 == tf.RANGE)
        if len(rg) < 6:
            return []
        pts = self._known_points(res)[rg, :2]
        own = compose(
            res.q[rg],
            np.column_stack(
                [
                    np.where(res.observer[rg, None], f.oa[rg, :2], f.ob[rg, :2]),
                    np.zeros(len(rg)),
                    np.zeros(len(rg)),
                ]
            ),
        )[:, :2]
        if np.ptp(own, axis=0).max() < 0.2:
            return []
        try:
            rp = relative_pose_from_ranges(pts, own, f.z[rg], sigma=f.sigma[rg], all_solutions=True)
        except ValueError:
            return []
        sols = rp.solutions if rp.solutions is not None else np.array([[*rp.p, rp.phi]])
        return [(np.array([s[0], s[1], z0, s[2]]), "ranges_odometry") for s in sols]


def _formation_problem(f: ScalarFactors, excluded: np.ndarray, landmarks: np.ndarray):
    """The inputs of ``localize_formation`` for this tick's robots not in ``excluded`` (placed
    robots, aerial robots: the formation is planar) that see two or more landmarks by bearing:
    (agents, angle rows, edges, distances, sigma_angle, sigma_distance), or None."""
    lm = (f.kind == tf.LANDMARK_AZIMUTH) & ~excluded[f.a]
    seen: dict[int, dict[int, tuple[float, float]]] = {}
    for a, b, z, s in zip(f.a[lm], f.b[lm], f.z[lm], f.sigma[lm], strict=True):
        seen.setdefault(int(a), {})[int(b)] = (float(z), float(s))
    agents = tuple(sorted(r for r, d in seen.items() if len(d) >= 2))
    if len(agents) < 2:  # one robot alone: the per-robot resection covers it
        return None
    index = {r: k for k, r in enumerate(agents)}
    rows, sig = [], []
    for r in agents:
        marks = sorted(seen[r])
        for i, j in zip(marks, marks[1:], strict=False):  # neighbours: independent angles
            rows.append((index[r], i, j, float(wrap_angle(seen[r][j][0] - seen[r][i][0]))))
            sig.append(np.hypot(seen[r][i][1], seen[r][j][1]))
    rg = (f.kind == tf.RANGE) & np.isin(f.a, agents) & np.isin(f.b, agents)
    edges = np.array(
        [[index[int(a)], index[int(b)]] for a, b in zip(f.a[rg], f.b[rg], strict=True)],
        dtype=np.int64,
    ).reshape(-1, 2)
    dist = f.z[rg].astype(float)
    sd = float(np.median(f.sigma[rg])) if rg.any() else 1.0
    if len(agents) > 1 and not len(edges):
        return None
    return agents, np.array(rows, dtype=float), edges, dist, float(np.median(sig)), sd


def _path_lengths(history: History, ticks: list[int], agents: tuple[int, ...]) -> np.ndarray:
    """(T-1, n) distance each agent's odometry travelled between consecutive tries."""
    by_tick = {t.tick: t.delta for t in history.ticks}
    out = np.zeros((len(ticks) - 1, len(agents)))
    for k in range(len(ticks) - 1):
        for t in range(ticks[k] + 1, ticks[k + 1] + 1):
            d = by_tick.get(t)
            if d is not None:
                out[k] += np.hypot(d[list(agents), 0], d[list(agents), 1])
    return out


def _formation_system(f, agents, poses, landmarks, zfix, eye_dz, air):
    """Whitened residuals (m,) and Jacobian (m, 3n) over the agents' (x, y, yaw) of this
    tick's measurements among them (landmark bearings and ranges, their bearings and ranges
    to each other), at ``poses`` (n, 4)."""
    n = len(agents)
    index = {r: k for k, r in enumerate(agents)}
    inside = np.isin(f.a, agents) & ((f.kind >= tf.LANDMARK_AZIMUTH) | np.isin(f.b, agents))
    g = f.select(inside)
    X = np.zeros((len(zfix), 4))
    X[list(agents)] = poses
    robot_b = g.kind < tf.LANDMARK_AZIMUTH
    ib = np.where(robot_b, g.b, g.a)
    r, ja, jb = tf.measurement_jacobians(
        g.kind, g.a, g.b, g.z, g.oa, g.ob, X[g.a], X[ib], landmarks, zfix, eye_dz, air
    )
    J = np.zeros((len(g), 3 * n))
    for m in range(len(g)):
        k = index[int(g.a[m])]
        J[m, 3 * k : 3 * k + 3] += ja[m, [0, 1, 3]] / g.sigma[m]
        if robot_b[m]:
            k = index[int(g.b[m])]
            J[m, 3 * k : 3 * k + 3] += jb[m, [0, 1, 3]] / g.sigma[m]
    return r / g.sigma, J


def _refine_formation(f, agents, poses, landmarks, zfix, eye_dz, air, c: float, iters: int = 20):
    """Robust Gauss-Newton of the agents' poses on this tick's measurements among them:
    (poses, information (3n, 3n), inlier mask, robust cost) or None."""
    poses = poses.copy()
    for _ in range(iters):
        u, J = _formation_system(f, agents, poses, landmarks, zfix, eye_dz, air)
        if not np.all(np.isfinite(u)):
            return None
        w = np.where(np.abs(u) <= c, 1.0, c / np.maximum(np.abs(u), 1e-300))
        H = J.T @ (w[:, None] * J)
        # Relative damping: an agent without measurements among the others leaves zero
        # columns, and an absolute 1e-12 vanishes beside the 1/sigma^2 of the others.
        H += (1e-12 * max(float(np.max(np.diag(H), initial=0.0)), 1.0)) * np.eye(len(H))
        try:
            step = np.linalg.solve(H, J.T @ (w * u))
        except np.linalg.LinAlgError:  # degenerate: this formation cannot be refined
            return None
        poses[:, [0, 1, 3]] += step.reshape(-1, 3)
        poses[:, 3] = wrap_angle(poses[:, 3])
        if np.abs(step).max() < 1e-10:
            break
    u, J = _formation_system(f, agents, poses, landmarks, zfix, eye_dz, air)
    inliers = np.abs(u) <= c
    cost = float(np.sum(np.where(inliers, u**2, 2 * c * np.abs(u) - c * c)))
    info = J[inliers].T @ J[inliers] + 1e-12 * np.eye(J.shape[1])
    return poses, info, inliers, cost
