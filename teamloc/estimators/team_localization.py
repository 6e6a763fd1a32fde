"""Online cooperative localization of a robot team: a fixed-lag smoother, with a centralized
EKF and dead reckoning as baselines behind the same interface.

Every robot has a pose at every tick - ``(x, y, yaw)`` for ground robots (their height is
known), ``(x, y, z, yaw)`` for aerial ones - and the team's measurements tie them together:
wheel or velocity odometry between a robot's consecutive poses, bearings (azimuth, and
elevation between ground and air) and ranges between robots, bearings and ranges to landmarks
at known positions. Inputs are arrays (:class:`~teamloc.estimators.team_data.TeamData`, or one
tick's rows at a time); nothing here knows about simulators or files.

Streaming use (an environment, an on-line robot)::

    loc = TeamLocalizer(model)
    for k in range(data.n_ticks):
        est = loc.update(**data.at_tick(k))      # TeamEstimate at this tick

Batch use: :func:`localize_team` runs the same update over a whole run and, for the smoother,
then solves the whole run jointly (every tick smoothed with all the data).

Back-end (:class:`TeamLocalizer`)
---------------------------------
A nonlinear least-squares problem over a sliding window of the last ``window`` ticks, solved by
Gauss-Newton on its block-tridiagonal normal equations
(:func:`~teamloc.estimators.team_factors.solve_block_tridiagonal`: odometry is the only factor
between ticks, so the sparse system is solved block by block in ``O(window n^3)``). When the
window is full its oldest tick is marginalized into a Gaussian prior on the next one (the
Schur complement of the linearized problem: fixed-lag smoothing). Measurements are whitened
by their standard deviations and weighted by a robust loss (Huber by default) through
iteratively reweighted least squares, after a gate: a measurement whose innovation against the
prediction (the last estimate moved by odometry, with its covariance) exceeds the chi-square
quantile ``gate_probability`` is rejected. The estimate of the newest tick comes with its
marginal covariance (the last Schur complement's inverse).

Window approximation: the marginalization fixes the linearization point of everything older
than the window. With a window at least as long as the run, the last update's window is the
batch solution (to the solver's tolerance); shorter windows trade that for constant cost per
tick.

Frames and cold start
---------------------
With landmarks in the data the estimates are in the world frame; without, in a *team frame*:
the pose of a reference robot at the first tick is the origin (the gauge). A robot enters the
estimate only when :mod:`teamloc.estimators.cold_start` places it from the measurements that tie
it to landmarks or to robots already placed (the papers' snapshot methods: headings from mutual
bearings, positions from bearing embeddings, frames from ranges and odometry, landmark
solutions tracked over time); until then it is reported as not localized. Each placement is
recorded (:class:`Placement`: which robot, when, by which method).

Robots whose measurements keep failing the gate (a kidnapped robot: teleported, or its
odometry broken) are dropped from the estimate and placed again by the cold start.

Baselines
---------
:class:`TeamEKF` - the centralized extended Kalman filter over the joint team state (odometry
prediction, sequential scalar updates with the same gate), the classical cooperative
localization baseline. :class:`DeadReckoning` - each robot's odometry from its first placement,
never corrected. Both share the cold start, so the three differ only in how they fuse.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np
from scipy.stats import chi2

from teamloc.estimators import team_factors as tf
from teamloc.estimators.cold_start import ColdStart, ColdStartConfig, History, Proposal
from teamloc.estimators.fixed_lag import Window
from teamloc.estimators.graphs import shown, validate_count, validate_number
from teamloc.estimators.odometry import (
    accumulate_increments,
    between,
    compose,
    compose_increments,
)
from teamloc.estimators.team_data import (
    STREAMS,
    ScalarFactors,
    TeamData,
    TeamModel,
    check_rows,
    empty_rows,
)
from teamloc.geometry import wrap_angle

__all__ = [
    "DeadReckoning",
    "LocalizationResult",
    "LocalizerConfig",
    "METHODS",
    "Placement",
    "TeamEKF",
    "TeamEstimate",
    "TeamLocalizer",
    "block_tridiagonal_marginals",
    "filtering_bound",
    "localize_team",
    "smooth_run",
]

METHODS = ("smoother", "ekf", "dead-reckoning")
FRAMES = ("auto", "world", "team")
MAX_WINDOW = 1000  # ticks (blocks) in the smoother's window


@dataclass(frozen=True)
class LocalizerConfig:
    """Settings of the team localizers (defaults suit 5-20 Hz ticks).

    Attributes
    ----------
    window : int
        Ticks in the smoother's sliding window, in [2, 1000].
    iterations : int
        Gauss-Newton iterations per update, in [1, 100]; blocks that the last iteration moved
        beyond ``relinearize`` are linearized again at the start of the next update.
    relinearize : float
        A block of the window is linearized again when its estimate has moved more than this
        from its linearization point (metres or radians, largest coordinate; >= 0, 0: always).
    robust : str
        ``"huber"``, ``"cauchy"`` or ``"none"``: the loss on whitened residuals.
    robust_scale : float
        Its scale in standard deviations (> 0).
    odometry_robust_scale : float
        Huber scale on each odometry increment's Mahalanobis norm (> 0; ``inf``: least
        squares) in the smoother: a robot pushing against an obstacle reports wheel motion
        it does not make, and its other measurements should win then.
    gate_probability : float
        Chi-square quantile of the innovation gate, in (0, 1); 1 disables the gate.
    frame : str
        ``"auto"`` (world when the model has landmarks, else team), ``"world"`` or ``"team"``.
    reference : int
        The robot whose first pose is the team frame's origin (>= 0, below the team size).
    fallback_speed : float
        For a robot with no odometry at a tick: a zero increment with the covariance of a
        random walk whose standard deviation over one second is ``fallback_speed`` in each
        position coordinate [m] and in yaw [rad] (variance ``fallback_speed**2 * dt`` per tick,
        so that the tick rate does not change the motion allowed per second).
    kidnap_window : int
        Gated measurements per robot looked back on by the kidnap detector, in [1, 10000].
    kidnap_fraction : float
        Fraction of them rejected that declares the robot lost, in (0, 1].
    keyframe_every : int
        Smoother only: ticks per block of its window, in [1, 10]. With k > 1 the
        measurements of the ticks between two blocks join the later block, moved to its
        instant by each robot's odometry (exact motion offsets, vertical ones included; the
        odometry's uncertainty over those ticks widens each measurement's sigma through its
        Jacobian, but its errors are shared by all of a robot's measurements and that
        correlation is neglected), and the estimate at those ticks is the prediction from
        the last block; the window then spans ``window * k`` ticks. A placement or a loss
        makes a block at once. Most of the smoother's cost is per block: for large teams at
        high sensing rates k = 2-3 costs little accuracy (measured on 5 robots with noisy
        odometry: RMSE 5.9 / 7.4 / 8.8 / 11.9 mm and NEES 2.9 / 3.8 / 4.6 / 5.7 of 3 at
        k = 1 / 3 / 5 / 10); beyond 10 it approaches dead reckoning.
    cold_start : ColdStartConfig
        Settings of the placement of robots.
    """

    window: int = 20
    iterations: int = 1
    relinearize: float = 1e-2
    robust: str = "huber"
    robust_scale: float = 2.5
    odometry_robust_scale: float = 3.0
    gate_probability: float = 0.999
    frame: str = "auto"
    reference: int = 0
    fallback_speed: float = 0.5
    kidnap_window: int = 12
    kidnap_fraction: float = 0.75
    keyframe_every: int = 1
    cold_start: ColdStartConfig = field(default_factory=ColdStartConfig)

    def __post_init__(self) -> None:
        counts = {  # field: (smallest, largest); the largest keeps the memory finite
            "window": (2, MAX_WINDOW),
            "iterations": (1, 100),
            "reference": (0, None),
            "kidnap_window": (1, 10_000),
            "keyframe_every": (1, 10),
        }
        for name, (low, high) in counts.items():
            value = validate_count(getattr(self, name), self._name(name), minimum=low, maximum=high)
            self._set(name, value)
        numbers = {  # field: validate_number bounds
            "relinearize": {"at_least": 0.0},
            "robust_scale": {"above": 0.0},
            "gate_probability": {"above": 0.0, "at_most": 1.0},
            "fallback_speed": {"above": 0.0},
            "kidnap_fraction": {"above": 0.0, "at_most": 1.0},
        }
        for name, bounds in numbers.items():
            self._set(name, validate_number(getattr(self, name), self._name(name), **bounds))
        scale = self.odometry_robust_scale
        if not (isinstance(scale, float | np.floating) and scale == np.inf):  # inf: no loss
            try:
                scale = validate_number(scale, self._name("odometry_robust_scale"), above=0.0)
            except ValueError:
                raise ValueError(
                    f"{self._name('odometry_robust_scale')}: must be a number > 0 or inf, "
                    f"got {shown(scale)}"
                ) from None
        self._set("odometry_robust_scale", float(scale))
        for name, allowed in (("robust", tf.ROBUST_LOSSES), ("frame", FRAMES)):
            value = getattr(self, name)
            if not (isinstance(value, str) and value in allowed):
                raise ValueError(
                    f"{self._name(name)}: must be one of {allowed}, got {shown(value)}"
                )
        if not isinstance(self.cold_start, ColdStartConfig):
            raise ValueError(
                f"{self._name('cold_start')}: must be a ColdStartConfig, "
                f"got {shown(self.cold_start)}"
            )

    def _name(self, field_name: str) -> str:
        return f"LocalizerConfig.{field_name}"

    def _set(self, field_name: str, value: object) -> None:
        # Frozen: the checked value (a plain int or float) replaces what was given.
        object.__setattr__(self, field_name, value)


@dataclass(frozen=True)
class Placement:
    """A robot entering the estimate.

    Attributes
    ----------
    robot, tick : int
        Which robot, at which tick.
    time : float
        That tick's time [s].
    method : str
        The cold-start method that placed it (see :mod:`teamloc.estimators.cold_start`).
    anchors : tuple of int
        The robots it was placed relative to (empty for landmarks or the gauge).
    """

    robot: int
    tick: int
    time: float
    method: str
    anchors: tuple[int, ...] = ()


@dataclass(frozen=True)
class TeamEstimate:
    """The team's estimate at one tick.

    Attributes
    ----------
    time : float
        Tick time [s].
    positions : (N, 3) ndarray
        Body-origin positions in the estimate's frame [m] (NaN where not localized).
    yaw : (N,) ndarray
        Headings [rad, in [-pi, pi)] (NaN where not localized).
    covariance : (N, 4, 4) ndarray
        Covariance over ``(x, y, z, yaw)`` (zero z row and column for ground robots; NaN where
        not localized).
    localized : (N,) bool ndarray
    frame : str
        ``"world"`` or ``"team"``.
    """

    time: float
    positions: np.ndarray
    yaw: np.ndarray
    covariance: np.ndarray
    localized: np.ndarray
    frame: str


@dataclass(frozen=True)
class LocalizationResult:
    """A whole run's estimates (see :func:`localize_team`).

    Attributes
    ----------
    times : (T,) ndarray
    positions : (T, N, 3) ndarray
        On-line estimates: each tick's estimate with the data up to that tick.
    yaw : (T, N) ndarray
    covariance : (T, N, 4, 4) ndarray
    localized : (T, N) bool ndarray
    frame, method : str
    placements : tuple of Placement
    losses : tuple of (robot, tick)
        Robots dropped by the kidnap detector.
    accepted, rejected : int
        Scalar measurements accepted and rejected by the gate.
    lagged_positions, lagged_yaw : ndarray or None
        The smoother's fixed-lag estimates: each tick's poses when it left the window
        (``window - 1`` ticks later, with the data up to then); None for the baselines.
    smoothed_positions, smoothed_yaw, smoothed_covariance : ndarray or None
        The smoother's whole-run solution (every tick with all the data); None for the
        baselines.
    runtime_s : float
        Process time of the run [s].
    """

    times: np.ndarray
    positions: np.ndarray
    yaw: np.ndarray
    covariance: np.ndarray
    localized: np.ndarray
    frame: str
    method: str
    placements: tuple[Placement, ...]
    losses: tuple[tuple[int, int], ...]
    accepted: int
    rejected: int
    smoothed_positions: np.ndarray | None
    smoothed_yaw: np.ndarray | None
    smoothed_covariance: np.ndarray | None
    runtime_s: float
    lagged_positions: np.ndarray | None = None
    lagged_yaw: np.ndarray | None = None


# --------------------------------------------------------------------------------------------
# shared machinery
# --------------------------------------------------------------------------------------------


class _Team:
    """Index maps of the model: block layout of the state and per-robot constants."""

    def __init__(self, model: TeamModel) -> None:
        self.model = model
        self.n = model.n_robots
        self.air = model.air
        self.dof = model.dof
        self.col = -np.ones((self.n, 4), dtype=np.int64)
        off = 0
        for r in range(self.n):
            coords = (0, 1, 2, 3) if self.air[r] else (0, 1, 3)
            for c in coords:
                self.col[r, c] = off
                off += 1
        self.size = off
        self.zfix = np.where(self.air, 0.0, model.ground_z)
        self.eye_dz = model.eye_dz
        self.landmarks = np.ascontiguousarray(model.landmarks, dtype=float)
        self._idle: dict[bytes, np.ndarray] = {}

    def robot_cols(self, robots: np.ndarray) -> np.ndarray:
        """Block indices of the given robots' coordinates."""
        c = self.col[robots].ravel()
        return c[c >= 0]

    @property
    def yaw_cols(self) -> np.ndarray:
        return self.col[:, 3]

    def idle_cols(self, active: np.ndarray) -> np.ndarray:
        """Block indices of the robots not in the estimate (kept per pattern: few occur)."""
        key = active.tobytes()
        cols = self._idle.get(key)
        if cols is None:
            cols = self._idle[key] = self.robot_cols(np.flatnonzero(~active))
        return cols

    def vector(self, X: np.ndarray) -> np.ndarray:
        """Poses (N, 4) as a block vector (n,)."""
        ok = self.col >= 0
        v = np.zeros(self.size)
        v[self.col[ok]] = X[ok]
        return v

    def apply(self, X: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """Poses (N, 4) moved by a block step (n,), yaw wrapped."""
        ok = self.col >= 0
        out = X.copy()
        out[ok] += delta[self.col[ok]]
        out[:, 3] = wrap_angle(out[:, 3])
        return out

    def apply_all(self, X: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """Poses (K, N, 4) moved by block steps (K, n), yaw wrapped."""
        ok = self.col >= 0
        out = X.copy()
        out[:, ok] += delta[:, self.col[ok]]
        out[..., 3] = wrap_angle(out[..., 3])
        return out

    def infos(self, covs: np.ndarray, robots: np.ndarray) -> np.ndarray:
        """(m, 4, 4) information matrices of robots' (m, 4, 4) covariances over their own
        coordinates (zero rows and columns for the fixed z of ground robots)."""
        covs = np.ascontiguousarray(covs, dtype=float).reshape(-1, 4, 4)
        return tf._robot_infos(covs, self.air[robots])

    def cov4_all(self, block_cov: np.ndarray) -> np.ndarray:
        """(..., N, 4, 4) per-robot covariances of block covariances (..., n, n) (zero for the
        fixed z of ground robots)."""
        ok = self.col >= 0
        idx = np.where(ok, self.col, 0)
        out = block_cov[..., idx[:, :, None], idx[:, None, :]]
        return out * (ok[:, :, None] & ok[:, None, :])

    def cov4(self, block_cov: np.ndarray, r: int) -> np.ndarray:
        """(4, 4) covariance of robot r from a block covariance (zero z for ground robots)."""
        return self.cov4_all(block_cov)[r]

    def info4(self, cov: np.ndarray, r: int) -> np.ndarray:
        """(4, 4) information of robot r's (4, 4) covariance over its own coordinates."""
        out = np.zeros((4, 4))
        ok = np.flatnonzero(self.col[r] >= 0)
        out[np.ix_(ok, ok)] = np.linalg.inv(cov[np.ix_(ok, ok)])
        return out


def _tick_increments(
    team: _Team, odometry: np.ndarray, dt: float, speed: float
) -> tuple[np.ndarray, np.ndarray]:
    """Every robot's odometry increment over one tick and its covariance, (N, 4) and
    (N, 4, 4): the odometry rows, and for a robot without one a zero increment with the
    covariance of a random walk of ``speed`` per square-root second in each coordinate
    (``LocalizerConfig.fallback_speed``): over a second its standard deviation is ``speed``,
    whatever the tick."""
    var = speed**2 * max(dt, 1e-3)
    delta = np.zeros((team.n, 4))
    diag = np.where(team.air[:, None], 1.0, np.array([1.0, 1.0, 0.0, 1.0])) * var
    cov = diag[:, :, None] * np.eye(4)
    robots = odometry["robot"]
    delta[robots] = odometry["delta"]
    cov[robots] = odometry["covariance"]
    return delta, cov


def _gate(team: _Team, f: ScalarFactors, X: np.ndarray, P: np.ndarray, threshold: float):
    """Innovation test of factors at one tick: (accepted mask, squared Mahalanobis distances)."""
    if not len(f):
        return np.zeros(0, bool), np.zeros(0)
    d2 = tf._gate(
        f.kind, f.a, f.b, f.z, f.sigma, f.oa, f.ob, X, P, team.col, team.landmarks, team.zfix,
        team.eye_dz, team.air,
    )  # fmt: skip
    return d2 <= threshold, d2


class _KidnapMonitor:
    """Per robot, the fraction of its recent gated measurements that the gate rejected: an
    exponential average over about ``length`` measurements (a measurement between two robots
    counts for both)."""

    def __init__(self, n: int, length: int, fraction: float) -> None:
        self.n, self.length, self.fraction = n, length, fraction
        self.keep = 1.0 - 1.0 / length
        self.rejected = np.zeros(n)
        self.count = np.zeros(n, dtype=np.int64)

    def record(self, f: ScalarFactors, accepted: np.ndarray) -> None:
        if not len(f):
            return
        robot_b = f.kind < tf.LANDMARK_AZIMUTH
        who = np.concatenate([f.a, f.b[robot_b]])
        bad = ~np.concatenate([accepted, accepted[robot_b]])
        m = np.bincount(who, minlength=self.n)
        rej = np.bincount(who, weights=bad, minlength=self.n)
        seen = m > 0
        decay = self.keep ** m[seen]
        self.rejected[seen] = decay * self.rejected[seen] + (1 - decay) * rej[seen] / m[seen]
        self.count += m

    def lost(self) -> list[int]:
        return np.flatnonzero(
            (self.count >= self.length) & (self.rejected >= self.fraction)
        ).tolist()

    def reset(self, r: int) -> None:
        self.rejected[r] = 0.0
        self.count[r] = 0


def _as_rows(stream: str, rows: np.ndarray | None) -> np.ndarray:
    return empty_rows(stream) if rows is None else np.asarray(rows)


class _Localizer:
    """What the three methods share: inputs, cold start, gating, kidnap detection, output."""

    method = ""

    def __init__(self, model: TeamModel, config: LocalizerConfig | None = None) -> None:
        if not (config is None or isinstance(config, LocalizerConfig)):
            raise ValueError(f"config: must be a LocalizerConfig or None, got {shown(config)}")
        self.config = LocalizerConfig() if config is None else config
        self.team = _Team(model)
        cfg = self.config
        if cfg.reference >= model.n_robots:
            raise ValueError(
                f"LocalizerConfig.reference: must be < {model.n_robots}, got {cfg.reference}"
            )
        if cfg.frame == "auto":
            self.frame = "world" if len(model.landmarks) else "team"
        else:
            self.frame = cfg.frame
        if self.frame == "world" and not len(model.landmarks):
            raise ValueError("LocalizerConfig.frame: 'world' needs landmarks in the model")
        self.threshold = (
            np.inf if cfg.gate_probability >= 1 else float(chi2.ppf(cfg.gate_probability, 1))
        )
        self.cold = ColdStart(model, self.frame, cfg.cold_start)
        n = model.n_robots
        self.history = History(n, cfg.cold_start.horizon)
        self.kidnap = _KidnapMonitor(n, cfg.kidnap_window, cfg.kidnap_fraction)
        self.tick = -1
        self.time = np.nan
        self.X = np.zeros((n, 4))
        self.X[:, 2] = self.team.zfix
        self.P = np.eye(self.team.size)
        self.active = np.zeros(n, dtype=bool)
        self.placements: list[Placement] = []
        self.losses: list[tuple[int, int]] = []
        self.accepted = 0
        self.rejected = 0
        self._validate = True  # localize_team validates the whole run once instead

    # --- inputs ---------------------------------------------------------------------------
    def update(
        self,
        time: float,
        odometry: np.ndarray | None = None,
        bearings: np.ndarray | None = None,
        ranges: np.ndarray | None = None,
        landmark_bearings: np.ndarray | None = None,
        landmark_ranges: np.ndarray | None = None,
    ) -> TeamEstimate:
        """Fuse one tick's measurements and return the estimate at that tick.

        Parameters
        ----------
        time : float
            The tick's time [s], later than the previous one.
        odometry, bearings, ranges, landmark_bearings, landmark_ranges : record arrays
            This tick's rows (layouts of :mod:`teamloc.estimators.team_data`; their ``tick``
            column is ignored). Odometry rows are the increments since the previous tick.

        Returns
        -------
        TeamEstimate
            The estimate at this tick (as :meth:`estimate` gives it).

        Raises
        ------
        ValueError
            Time not increasing, or rows out of range (indices, non-finite values).

        Examples
        --------
        >>> from teamloc.estimators.team_data import TeamModel
        >>> loc = TeamLocalizer(TeamModel(kinds=("ground", "ground")))  # team frame
        >>> est = loc.update(0.0)  # no measurements: only the reference robot is placed
        >>> est.localized.tolist(), est.positions[1].tolist()
        ([True, False], [nan, nan, nan])
        """
        time = float(time)
        if not np.isfinite(time) or (self.tick >= 0 and not time > self.time):
            raise ValueError(f"time: must be finite and increase, got {time} after {self.time}")
        rows = {
            name: _as_rows(name, v)
            for name, v in zip(
                STREAMS,
                (odometry, bearings, ranges, landmark_bearings, landmark_ranges),
                strict=True,
            )
        }
        if self._validate:
            n_lm = len(self.team.landmarks)
            for name, r in rows.items():
                if r.dtype != STREAMS[name]:
                    raise ValueError(f"{name}: dtype must be teamloc's {name} layout")
                check_rows(name, r, self.team.n, n_lm)
        factors = ScalarFactors.from_rows(
            rows["bearings"], rows["ranges"], rows["landmark_bearings"], rows["landmark_ranges"]
        )
        return self._update(time, rows["odometry"], factors)

    def _update(self, time: float, odometry: np.ndarray, factors: ScalarFactors) -> TeamEstimate:
        """:meth:`update` after validation, with the tick's factors already built (a whole
        run builds them once: :func:`localize_team`)."""
        dt = time - self.time if self.tick >= 0 else 0.0
        self.tick += 1
        self.time = time
        if len(factors) and not (factors.tick == self.tick).all():
            factors = replace(factors, tick=np.full(len(factors), self.tick, np.int64))
        incs = _tick_increments(self.team, odometry, dt, self.config.fallback_speed)
        self._step(incs, factors)
        return self.estimate()

    # --- the per-tick pipeline ------------------------------------------------------------
    def _step(self, incs: tuple[np.ndarray, np.ndarray], factors: ScalarFactors) -> None:
        first = self.tick == 0
        if not first:
            self._predict(*incs)
        self.history.push(self.tick, self.time, incs[0], factors)
        usable = factors.select(self._usable(factors))
        accepted, d2 = _gate(self.team, usable, self.X, self.P, self.threshold)
        self.kidnap.record(usable, accepted)
        self.accepted += int(accepted.sum())
        self.rejected += int((~accepted).sum())
        self._fuse(usable.select(accepted), first)
        self._place(first)
        self._drop_lost()
        P = self.P.copy()
        self.history.record_estimate(self.X, self.active, partial(self.team.cov4_all, P))

    def _usable(self, f: ScalarFactors) -> np.ndarray:
        ok = self.active[f.a]
        robot_b = f.kind < tf.LANDMARK_AZIMUTH
        ok[robot_b] &= self.active[f.b[robot_b]]
        return ok

    def _place(self, first: bool) -> None:
        proposals = self.cold.propose(
            self.history,
            self.X,
            self.active,
            self._robot_covariances,
            first,
            reference=self.config.reference,
        )
        for p in proposals:
            if self.active[p.robot]:
                continue
            self._activate(p)
            self.placements.append(
                Placement(
                    robot=p.robot,
                    tick=self.tick,
                    time=self.time,
                    method=p.method,
                    anchors=p.anchors,
                )
            )
            self.kidnap.reset(p.robot)
        if proposals:
            self._after_placement()

    def _drop_lost(self) -> None:
        for r in self.kidnap.lost():
            if self.active[r] and not (self.frame == "team" and r == self.config.reference):
                self._deactivate(r)
                self.losses.append((r, self.tick))
            self.kidnap.reset(r)

    def _robot_covariances(self) -> np.ndarray:
        return self.team.cov4_all(self.P)

    def estimate(self) -> TeamEstimate:
        """The estimate at the latest tick (raises before the first update).

        Returns
        -------
        TeamEstimate
            Poses and covariances of the robots in the estimate, NaN for the others.

        Raises
        ------
        RuntimeError
            No update yet.

        Examples
        --------
        >>> from teamloc.estimators.team_data import TeamModel
        >>> ekf = TeamEKF(TeamModel(kinds=("ground",)))
        >>> _ = ekf.update(0.5)
        >>> ekf.estimate().time, ekf.estimate().frame
        (0.5, 'team')
        """
        if self.tick < 0:
            raise RuntimeError("estimate: no update yet")
        n = self.team.n
        pos = self.X[:, :3].copy()
        pos[:, 2] = np.where(self.team.air, self.X[:, 2], self.team.zfix)
        cov = self._robot_covariances()
        pos[~self.active] = np.nan
        yaw = np.where(self.active, self.X[:, 3], np.nan)
        cov[~self.active] = np.nan
        return TeamEstimate(
            time=self.time,
            positions=pos,
            yaw=yaw,
            covariance=cov.reshape(n, 4, 4),
            localized=self.active.copy(),
            frame=self.frame,
        )

    # --- to be provided by each method ----------------------------------------------------
    def _predict(self, delta: np.ndarray, cov: np.ndarray) -> None:
        """Move the state and its covariance to the new tick by the robots' odometry
        increments (N, 4) and their covariances (N, 4, 4)."""
        X = self.X.copy()
        moving = np.flatnonzero(self.active)
        if len(moving):
            X[moving] = compose(self.X[moving], delta[moving])
        self.P = tf._propagate_covariance(self.P, self.X, delta, cov, self.active, self.team.col)
        self.X = X

    def _fuse(self, f: ScalarFactors, first: bool) -> None:
        raise NotImplementedError

    def _activate(self, p: Proposal) -> None:
        r = p.robot
        self.X[r] = p.pose
        if not self.team.air[r]:
            self.X[r, 2] = self.team.zfix[r]
        cr = self.team.robot_cols(np.array([r]))
        self.P[cr, :] = 0.0
        self.P[:, cr] = 0.0
        ok = np.flatnonzero(self.team.col[r] >= 0)
        self.P[np.ix_(cr, cr)] = p.covariance[np.ix_(ok, ok)]
        self.active[r] = True

    def _after_placement(self) -> None:
        pass

    def _deactivate(self, r: int) -> None:
        self.active[r] = False
        cr = self.team.robot_cols(np.array([r]))
        self.P[cr, :] = 0.0
        self.P[:, cr] = 0.0
        self.P[cr, cr] = 1.0


# --------------------------------------------------------------------------------------------
# the fixed-lag smoother
# --------------------------------------------------------------------------------------------

_NO_ROBOTS = np.zeros(0, np.int64)


@dataclass
class _Block:
    """One tick of the window: poses, linearization point, robots in the estimate, factors."""

    tick: int
    time: float
    X: np.ndarray
    X_lin: np.ndarray
    active: np.ndarray
    factors: ScalarFactors
    # odometry from the previous block: robots, increments, information matrices
    odo_robot: np.ndarray = field(default_factory=lambda: _NO_ROBOTS)
    odo_delta: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    odo_info: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    # pose priors (placements, the gauge): robots, means, information matrices
    prior_robot: np.ndarray = field(default_factory=lambda: _NO_ROBOTS)
    prior_mean: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    prior_info: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    # ticks after this block and before the next (keyframes): (tick, odometry since this
    # block (N, 4), its covariance (N, 4, 4))
    after: list = field(default_factory=list)


class _Linearizer:
    """Hessians and gradients of one block's factors and of odometry links, at given poses."""

    def __init__(self, team: _Team, loss: int, scale: float, odometry_scale: float) -> None:
        self.team, self.loss, self.scale = team, loss, scale
        self.odometry_scale = float(odometry_scale)

    def own(self, blk: _Block, X: np.ndarray, prior=None) -> tuple[np.ndarray, np.ndarray, float]:
        """Measurements, pose priors, the marginalization prior ``(x_p, Lambda, b)`` if given,
        and unit pins on the coordinates of robots not in the estimate."""
        t, n = self.team, self.team.size
        H, g = np.zeros((n, n)), np.zeros(n)
        f = blk.factors
        cost = tf._block_measurements(
            X, f.kind, f.a, f.b, f.z, f.sigma, f.oa, f.ob, t.landmarks, t.zfix, t.eye_dz, t.air,
            t.col, self.loss, self.scale, H, g,
        )  # fmt: skip
        if len(blk.prior_robot):
            cost += tf._accumulate_pose_priors(
                X[None], np.zeros(len(blk.prior_robot), np.int64), blk.prior_robot,
                blk.prior_mean, blk.prior_info, t.col, H[None], g[None],
            )  # fmt: skip
        if prior is not None:
            x_p, lam, b = prior
            e = t.vector(X) - t.vector(x_p)
            e[t.yaw_cols] = wrap_angle(e[t.yaw_cols])
            H += lam
            g += b + lam @ e
            cost += float(b @ e + 0.5 * e @ lam @ e)
        idle = t.idle_cols(blk.active)
        H[idle, :] = 0.0
        H[:, idle] = 0.0
        H[idle, idle] = 1.0
        g[idle] = 0.0
        return H, g, float(cost)

    def link(self, prev: _Block, cur: _Block, X_prev: np.ndarray, X_cur: np.ndarray):
        """The odometry from ``prev`` to ``cur``: (H on prev, g on prev, H on cur, g on cur,
        coupling, cost)."""
        t, n = self.team, self.team.size
        D, B, g = np.zeros((2, n, n)), np.zeros((2, n, n)), np.zeros((2, n))
        X = np.empty((2, *X_cur.shape))
        X[0], X[1] = X_prev, X_cur
        cost = tf._accumulate_odometry(
            X, np.zeros(len(cur.odo_robot), np.int64), cur.odo_robot,
            cur.odo_delta, cur.odo_info, t.col, D, B, g, False, self.odometry_scale,
        )  # fmt: skip
        return D[0], g[0], D[1], g[1], B[0], float(cost)


class TeamLocalizer(_Localizer):
    """Fixed-lag smoother over the team's poses (see the module docstring).

    Parameters
    ----------
    model : TeamModel
        The robots and the landmarks.
    config : LocalizerConfig, optional
    keep_history : bool
        Keep every tick's factors, so that :func:`smooth_run` can solve the whole run jointly.

    Examples
    --------
    Two ground robots that see a landmark between them, with range and bearing:

    >>> import numpy as np
    >>> from teamloc.estimators.team_data import TeamModel, empty_rows
    >>> model = TeamModel(kinds=("ground", "ground"), landmarks=[[0.5, 0.0], [0.5, 1.0]])
    >>> loc = TeamLocalizer(model)
    >>> lb = empty_rows("landmark_bearings", 4)
    >>> lb["observer"], lb["landmark"] = [0, 0, 1, 1], [0, 1, 0, 1]
    >>> lb["azimuth"] = [0.0, np.arctan2(1, 0.5), np.pi, np.arctan2(1, -0.5)]
    >>> lb["sigma_azimuth"], lb["sigma_elevation"] = 0.01, np.inf
    >>> lr = empty_rows("landmark_ranges", 4)
    >>> lr["observer"], lr["landmark"], lr["sigma"] = [0, 0, 1, 1], [0, 1, 0, 1], 0.01
    >>> lr["range"] = [0.5, np.hypot(0.5, 1), 0.5, np.hypot(0.5, 1)]
    >>> for k in range(6):  # the cold start tries every 5 ticks
    ...     est = loc.update(0.1 * k, landmark_bearings=lb, landmark_ranges=lr)
    >>> est.localized.tolist(), np.round(est.positions[:, :2], 6).tolist()
    ([True, True], [[0.0, 0.0], [1.0, 0.0]])
    """

    method = "smoother"

    def __init__(
        self, model: TeamModel, config: LocalizerConfig | None = None, *, keep_history: bool = False
    ) -> None:
        super().__init__(model, config)
        cfg = self.config
        self.blocks: list[_Block] = []
        self.window = Window(self.team.size, cfg.window)
        self.prior: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # x_p, Lambda, b
        self.keep_history = keep_history
        self.archive: list[_Block] = []
        self.loss = tf.ROBUST_LOSSES.index(cfg.robust)
        self._stale: list[int] = []  # blocks to linearize again at the next update
        self.lin = _Linearizer(self.team, self.loss, cfg.robust_scale, cfg.odometry_robust_scale)
        n = model.n_robots
        # Each robot's odometry since the last block, and the factors of the ticks since then
        # with that odometry at their tick (keyframe_every > 1).
        self._acc = (np.zeros((n, 4)), np.zeros((n, 4, 4)))
        # (factors, odometry since the last block then, and since then: delta, covariance)
        self._buffer: list[tuple[ScalarFactors, np.ndarray, list[np.ndarray]]] = []

    # --- per tick -------------------------------------------------------------------------
    def _predict(self, delta: np.ndarray, cov: np.ndarray) -> None:
        super()._predict(delta, cov)
        accumulate_increments(*self._acc, delta, cov)
        for _, _, since in self._buffer:
            accumulate_increments(*since, delta, cov)

    def _fuse(self, f: ScalarFactors, first: bool) -> None:
        if self.blocks and self.tick - self.blocks[-1].tick < self.config.keyframe_every:
            n = self.team.n
            self._buffer.append((f, self._acc[0].copy(), [np.zeros((n, 4)), np.zeros((n, 4, 4))]))
            self.blocks[-1].after.append((self.tick, self._acc[0].copy(), self._acc[1].copy()))
            return
        self._add_block(f)

    def _add_block(self, f: ScalarFactors) -> None:
        """A block at this tick with its factors and those buffered since the last block."""
        # Blocks that the last solve moved beyond the threshold are linearized again first
        # (iSAM2's fluid relinearization, one update late): one solve per tick suffices.
        self._relinearize_blocks([k for k in self._stale if k < len(self.blocks)])
        self._stale = []
        if self._buffer:
            f = ScalarFactors.concatenate([self._moved(*b) for b in self._buffer] + [f])
            self._buffer = []
        blk = _Block(
            tick=self.tick, time=self.time, X=self.X.copy(), X_lin=self.X.copy(),
            active=self.active.copy(), factors=f,
        )  # fmt: skip
        if self.blocks:
            prev = self.blocks[-1]
            linked = np.flatnonzero(self.active & prev.active)
            blk.odo_robot = linked.astype(np.int64)
            blk.odo_delta = self._acc[0][linked]
            blk.odo_info = self.team.infos(self._acc[1][linked], linked)
        n = self.team.n
        self._acc = (np.zeros((n, 4)), np.zeros((n, 4, 4)))
        self.blocks.append(blk)
        H, g, _ = self.lin.own(blk, blk.X_lin, self._prior_for(len(self.blocks) - 1))
        if len(self.blocks) > 1:
            prev = self.blocks[-2]
            Hp, gp, Hc, gc, Bc, _ = self.lin.link(prev, blk, prev.X_lin, blk.X_lin)
            self.window.append(H, g, Bc, Hp, Hc, gp, gc)
        else:
            self.window.append(H, g, np.zeros_like(H))
        self._iterate(self.config.iterations)
        if len(self.blocks) > self.config.window:
            self._marginalize_oldest()

    def _moved(
        self, f: ScalarFactors, odometry_then: np.ndarray, since: list[np.ndarray]
    ) -> ScalarFactors:
        """Factors of an earlier tick (when each robot's odometry since the last block was
        ``odometry_then``) with their motion offsets from this tick's poses instead, and
        their sigmas widened by the uncertainty of the odometry since then (``since``: its
        increment and covariance per robot) carried through each measurement's Jacobian."""
        oa, ob = tf._offsets_from_later_pose(
            odometry_then, self._acc[0], f.kind, f.a, f.b, f.oa, f.ob
        )
        t = self.team
        robot_b = f.kind < tf.LANDMARK_AZIMUTH
        ib = np.where(robot_b, f.b, f.a)
        _, ja, jb = tf.measurement_jacobians(
            f.kind, f.a, f.b, f.z, oa, ob, self.X[f.a], self.X[ib], t.landmarks, t.zfix,
            t.eye_dz, t.air,
        )  # fmt: skip
        extra = tf._offset_variance(ja, f.a, self.X, since[1]) + np.where(
            robot_b, tf._offset_variance(jb, ib, self.X, since[1]), 0.0
        )
        sigma = np.sqrt(f.sigma**2 + extra)
        return replace(f, oa=oa, ob=ob, sigma=sigma, tick=np.full(len(f), self.tick, np.int64))

    def _keyframe_now(self) -> None:
        """A block at this tick if the last one is older (placements and losses change the
        robots in the estimate, which only happens at a block)."""
        if self.blocks and self.blocks[-1].tick != self.tick:
            self.blocks[-1].after.pop()  # this tick gets a block instead
            self._add_block(ScalarFactors.empty())  # its factors are the buffer's last

    def _prior_for(self, k: int):
        return self.prior if k == 0 else None

    def _relinearize_blocks(self, ks) -> None:
        """Linearize blocks ``ks`` again at their current estimates: their own factors, and
        each odometry link that touches one of them once (neighbouring blocks share one)."""
        if not len(ks):
            return
        ks = sorted({int(k) for k in ks})
        own = {}
        for k in ks:
            blk = self.blocks[k]
            blk.X_lin = blk.X.copy()
            H, g, _ = self.lin.own(blk, blk.X_lin, self._prior_for(k))
            own[k] = (H, g)
        links = {}
        for j in sorted({j for k in ks for j in (k, k + 1) if 0 < j < len(self.blocks)}):
            a, b = self.blocks[j - 1], self.blocks[j]
            Hp, gp, Hc, gc, Bc, _ = self.lin.link(a, b, a.X_lin, b.X_lin)
            links[j] = (Hp, gp, Hc, gc, Bc)
        self.window.replace(own, links)

    def _iterate(self, iterations: int) -> None:
        thr = self.config.relinearize
        for it in range(iterations):
            try:
                delta = self.window.solve()
            except np.linalg.LinAlgError:
                break
            X_lin = np.stack([blk.X_lin for blk in self.blocks])
            X = self.team.apply_all(X_lin, delta)
            for blk, x in zip(self.blocks, X, strict=True):
                blk.X = x
            self.P = self.window.last_covariance()
            moved = np.flatnonzero(np.abs(X - X_lin).max(axis=(1, 2)) > thr)
            if not len(moved):
                break
            if it == iterations - 1:
                self._stale = moved.tolist()
                break
            self._relinearize_blocks(moved)
        self.X = self.blocks[-1].X.copy()

    def _activate(self, p: Proposal) -> None:
        self._keyframe_now()
        super()._activate(p)
        blk = self.blocks[-1]
        blk.active[p.robot] = True
        blk.X[p.robot] = self.X[p.robot]
        info = self.team.info4(p.covariance, p.robot)
        blk.prior_robot = np.append(blk.prior_robot, p.robot)
        blk.prior_mean = np.vstack([blk.prior_mean, self.X[p.robot][None]])
        blk.prior_info = np.concatenate([blk.prior_info, info[None]])

    def _after_placement(self) -> None:
        self._relinearize_blocks([len(self.blocks) - 1])
        self._iterate(1)

    def _deactivate(self, r: int) -> None:
        self._keyframe_now()
        super()._deactivate(r)
        for blk in self.blocks:
            blk.active[r] = False
            f = blk.factors
            keep = (f.a != r) & ~((f.kind < tf.LANDMARK_AZIMUTH) & (f.b == r))
            blk.factors = f.select(keep)
            k = blk.odo_robot != r
            blk.odo_robot, blk.odo_delta, blk.odo_info = (
                blk.odo_robot[k],
                blk.odo_delta[k],
                blk.odo_info[k],
            )
            k = blk.prior_robot != r
            blk.prior_robot, blk.prior_mean, blk.prior_info = (
                blk.prior_robot[k],
                blk.prior_mean[k],
                blk.prior_info[k],
            )
        if self.prior is not None:
            x_p, lam, b = self.prior
            cr = self.team.robot_cols(np.array([r]))
            lam, b = lam.copy(), b.copy()
            lam[cr, :] = 0.0
            lam[:, cr] = 0.0
            b[cr] = 0.0
            self.prior = (x_p, lam, b)
        self._relinearize_blocks(range(len(self.blocks)))
        self._iterate(1)

    def _marginalize_oldest(self) -> None:
        """Fold the oldest block into a prior on the next one (Schur complement)."""
        old_prior = self.prior
        lam, b = self.window.marginalize_first()
        # The window added (lam, b) to the new first block's own factors, linearized at its
        # X_lin; the old prior was part of the old block 0 and is inside lam now.
        del old_prior
        if self.keep_history:
            self.archive.append(self.blocks[0])
        self.blocks.pop(0)
        self._stale = [k - 1 for k in self._stale if k > 0]
        self.prior = (self.blocks[0].X_lin.copy(), lam, b)

    # --- whole run ------------------------------------------------------------------------
    def _history_blocks(self) -> list[_Block]:
        """Every block kept (needs ``keep_history``), oldest first."""
        return [*self.archive, *self.blocks]


# --------------------------------------------------------------------------------------------
# baselines
# --------------------------------------------------------------------------------------------


class TeamEKF(_Localizer):
    """Centralized extended Kalman filter over the joint team state (a baseline).

    Odometry increments predict each placed robot; every gated scalar measurement updates the
    joint state in turn (the Joseph form keeps the covariance symmetric positive definite).
    Same inputs, cold start and gate as :class:`TeamLocalizer`.

    Examples
    --------
    >>> import numpy as np
    >>> from teamloc.estimators.team_data import TeamModel, empty_rows
    >>> model = TeamModel(kinds=("ground",), landmarks=[[1.0, 0.0], [0.0, 1.0]])
    >>> ekf = TeamEKF(model)
    >>> lb = empty_rows("landmark_bearings", 2)
    >>> lb["landmark"], lb["azimuth"], lb["sigma_azimuth"] = [0, 1], [0.0, np.pi / 2], 0.01
    >>> lb["sigma_elevation"] = np.inf
    >>> lr = empty_rows("landmark_ranges", 2)
    >>> lr["landmark"], lr["range"], lr["sigma"] = [0, 1], 1.0, 0.01
    >>> est = [ekf.update(0.1 * k, landmark_bearings=lb, landmark_ranges=lr) for k in range(6)][-1]
    >>> (np.round(est.positions[0, :2], 6) + 0.0).tolist(), round(float(est.yaw[0]), 6) + 0.0
    ([0.0, 0.0], 0.0)
    """

    method = "ekf"

    def _fuse(self, f: ScalarFactors, first: bool) -> None:
        t = self.team
        if len(f):
            tf._ekf_updates(
                f.kind, f.a, f.b, f.z, f.sigma, f.oa, f.ob, self.X, self.P, t.col, t.landmarks,
                t.zfix, t.eye_dz, t.air,
            )  # fmt: skip


class DeadReckoning(_Localizer):
    """Each robot's odometry from its first placement, never corrected (a baseline).

    Placement is the shared cold start; after it, measurements are ignored.

    Examples
    --------
    >>> import numpy as np
    >>> from teamloc.estimators.team_data import TeamModel, empty_rows
    >>> dr = DeadReckoning(TeamModel(kinds=("ground",)))  # team frame: robot 0 is the origin
    >>> odo = empty_rows("odometry", 1)
    >>> odo["delta"] = [0.1, 0.0, 0.0, 0.0]
    >>> odo["covariance"] = np.diag([1e-4, 1e-4, 0.0, 1e-4])
    >>> est = [dr.update(0.1 * k, odometry=odo) for k in range(3)][-1]
    >>> np.round(est.positions[0], 6).tolist()
    [0.2, 0.0, 0.0]
    """

    method = "dead-reckoning"

    def _usable(self, f: ScalarFactors) -> np.ndarray:
        return np.zeros(len(f), dtype=bool)

    def _fuse(self, f: ScalarFactors, first: bool) -> None:
        pass

    def _drop_lost(self) -> None:
        pass


_CLASSES = {"smoother": TeamLocalizer, "ekf": TeamEKF, "dead-reckoning": DeadReckoning}


def localize_team(
    model: TeamModel,
    data: TeamData,
    method: str = "smoother",
    config: LocalizerConfig | None = None,
    *,
    smooth: bool = True,
) -> LocalizationResult:
    """Localize a team over a whole run.

    Parameters
    ----------
    model : TeamModel
    data : TeamData
        The run's measurements (validated against the model).
    method : str
        ``"smoother"`` (:class:`TeamLocalizer`), ``"ekf"`` (:class:`TeamEKF`) or
        ``"dead-reckoning"`` (:class:`DeadReckoning`).
    config : LocalizerConfig, optional
    smooth : bool
        For the smoother: also solve the whole run jointly (``smoothed_*`` fields), starting
        from the on-line estimates, with the factors the on-line pass accepted.

    Returns
    -------
    LocalizationResult
        On-line estimates at every tick (what the team knew then), and the smoothed ones.

    Examples
    --------
    >>> import numpy as np
    >>> from teamloc.estimators.team_data import TeamData, TeamModel, empty_rows
    >>> model = TeamModel(kinds=("ground",))
    >>> odo = empty_rows("odometry", 4)
    >>> odo["tick"], odo["delta"] = [1, 2, 3, 4], [0.1, 0.0, 0.0, 0.0]
    >>> odo["covariance"] = np.diag([1e-4, 1e-4, 0.0, 1e-4])
    >>> data = TeamData(times=np.arange(5) * 0.1, n_robots=1, odometry=odo)
    >>> res = localize_team(model, data)
    >>> np.round(res.positions[:, 0, 0], 6).tolist(), res.frame, bool(res.localized.all())
    ([0.0, 0.1, 0.2, 0.3, 0.4], 'team', True)
    """
    if not (isinstance(method, str) and method in _CLASSES):
        raise ValueError(f"method: must be one of {', '.join(METHODS)}, got {shown(method)}")
    data.validate(model)
    t0 = _time.process_time()
    kwargs = {"keep_history": smooth} if method == "smoother" else {}
    loc = _CLASSES[method](model, config, **kwargs)
    T, n = data.n_ticks, model.n_robots
    pos = np.full((T, n, 3), np.nan)
    yaw = np.full((T, n), np.nan)
    cov = np.full((T, n, 4, 4), np.nan)
    localized = np.zeros((T, n), dtype=bool)
    loc._validate = False
    # The factors of the whole run at once, in each tick's order (stable sort by tick).
    f = ScalarFactors.from_rows(
        data.bearings, data.ranges, data.landmark_bearings, data.landmark_ranges
    )
    f = f.select(np.argsort(f.tick, kind="stable"))
    fb = np.searchsorted(f.tick, np.arange(T + 1))
    ob = np.searchsorted(data.odometry["tick"], np.arange(T + 1))
    for k in range(T):
        ticks = f.select(slice(fb[k], fb[k + 1]))
        est = loc._update(float(data.times[k]), data.odometry[ob[k] : ob[k + 1]], ticks)
        pos[k], yaw[k], cov[k], localized[k] = est.positions, est.yaw, est.covariance, est.localized
    smoothed = (None, None, None)
    lagged = (None, None)
    if method == "smoother" and smooth and T == 0:  # nothing to smooth: empty, not None
        smoothed = (pos.copy(), yaw.copy(), cov.copy())
        lagged = (pos.copy(), yaw.copy())
    elif method == "smoother" and smooth:
        lagged = _lagged(loc)
        smoothed = smooth_run(loc)
    return LocalizationResult(
        times=data.times.copy(),
        positions=pos,
        yaw=yaw,
        covariance=cov,
        localized=localized,
        frame=loc.frame,
        method=method,
        placements=tuple(loc.placements),
        losses=tuple(loc.losses),
        accepted=loc.accepted,
        rejected=loc.rejected,
        smoothed_positions=smoothed[0],
        smoothed_yaw=smoothed[1],
        smoothed_covariance=smoothed[2],
        lagged_positions=lagged[0],
        lagged_yaw=lagged[1],
        runtime_s=_time.process_time() - t0,
    )


def _lagged(loc: TeamLocalizer) -> tuple[np.ndarray, np.ndarray]:
    """Each kept block's poses as they were when it left the window (the last window's blocks:
    as they are now)."""
    blocks = loc._history_blocks()
    X, active, _ = _every_tick(blocks, np.stack([b.X for b in blocks]))
    team = loc.team
    pos = np.stack([X[..., 0], X[..., 1], np.where(team.air, X[..., 2], team.zfix)], axis=-1)
    pos[~active] = np.nan
    return pos, np.where(active, X[..., 3], np.nan)


def _every_tick(blocks: list[_Block], X: np.ndarray, cov: np.ndarray | None = None):
    """Per-block poses (K, N, 4) (and per-robot covariances (K, N, 4, 4)) at every tick: the
    ticks between two blocks (``keyframe_every`` > 1) are the earlier block moved by each
    robot's odometry since it. Returns (poses, robots in the estimate, covariances)."""
    if not any(b.after for b in blocks):
        return X, np.stack([b.active for b in blocks]), cov
    xs, act, covs = [], [], []
    for k, blk in enumerate(blocks):
        xs.append(X[k])
        act.append(blk.active)
        covs.append(None if cov is None else cov[k])
        for _, delta, q in blk.after:
            c0 = np.zeros_like(q) if cov is None else np.nan_to_num(cov[k])
            x, c = compose_increments(X[k], c0, delta, q)
            xs.append(np.where(blk.active[:, None], x, X[k]))
            act.append(blk.active)
            covs.append(None if cov is None else np.where(blk.active[:, None, None], c, np.nan))
    return np.stack(xs), np.stack(act), None if cov is None else np.stack(covs)


def smooth_run(
    loc: TeamLocalizer, iterations: int = 10, tol: float = 1e-9
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The whole run of a :class:`TeamLocalizer` (built with ``keep_history=True``) solved
    jointly: Gauss-Newton over every tick from the on-line estimates, with every factor the
    on-line pass accepted, every placement prior and no marginalization (every block
    relinearized at every iteration).

    Parameters
    ----------
    loc : TeamLocalizer
        A localizer after its run's updates (without ``keep_history``, only the ticks still
        in its window are solved, and without the prior of the ticks marginalized).
    iterations : int
        Most Gauss-Newton iterations (it stops earlier, without the step, when a step would
        raise the cost).
    tol : float
        It stops once a step lowers the cost by at most ``tol * max(cost, 1)``.

    Returns
    -------
    positions : (T, N, 3) ndarray
        Smoothed positions in the localizer's frame (NaN where not localized).
    yaw : (T, N) ndarray
        Smoothed headings.
    covariance : (T, N, 4, 4) ndarray
        Marginal covariances over ``(x, y, z, yaw)`` given all the data.

    Examples
    --------
    One robot driving 0.1 m per tick by odometry; the window holds two ticks, the whole run is
    solved again at the end:

    >>> from teamloc.estimators.team_data import TeamModel, empty_rows
    >>> loc = TeamLocalizer(TeamModel(kinds=("ground",)), LocalizerConfig(window=2),
    ...                     keep_history=True)
    >>> odo = empty_rows("odometry", 1)
    >>> odo["delta"], odo["covariance"] = [0.1, 0.0, 0.0, 0.0], np.diag([1e-4, 1e-4, 0.0, 1e-4])
    >>> for k in range(4):
    ...     _ = loc.update(0.1 * k, odometry=odo)
    >>> pos, yaw, cov = smooth_run(loc)
    >>> np.round(pos[:, 0, 0], 6).tolist(), np.round(cov[:, 0, 0, 0] * 1e4, 4).tolist()
    ([0.0, 0.1, 0.2, 0.3], [0.0001, 1.0001, 2.0001, 3.0001])
    """
    blocks = loc._history_blocks()
    team = loc.team
    X = np.stack([b.X for b in blocks])
    system = _RunSystem(blocks, team, loc.lin)
    D, B, g, cost = system(X)
    for _ in range(iterations):
        delta, _, ok = tf.solve_block_tridiagonal(D, B, g)
        if not ok:
            break
        X_try = team.apply_all(X, delta)
        D2, B2, g2, cost_try = system(X_try)
        if cost_try > cost * (1 + 1e-9) + 1e-12:
            break
        done = cost - cost_try <= tol * max(cost, 1.0)
        X, D, B, g, cost = X_try, D2, B2, g2, cost_try
        if done:
            break
    marg = block_tridiagonal_marginals(D, B)
    X, active, cov = _every_tick(blocks, X, team.cov4_all(marg))
    pos = np.stack([X[:, :, 0], X[:, :, 1], np.where(team.air, X[:, :, 2], team.zfix)], axis=-1)
    pos[~active] = np.nan
    yaw = np.where(active, X[:, :, 3], np.nan)
    cov[~active] = np.nan
    return pos, yaw, cov


class _RunSystem:
    """The normal equations of a whole run of blocks: every block's scalar factors, pose priors
    and unit pins (what :meth:`_Linearizer.own` adds without a marginalization prior) and every
    odometry link (:meth:`_Linearizer.link`), gathered once into flat arrays with each term's
    block, then accumulated at given poses by one compiled call per kind of term (per block
    calls cost more than the arithmetic for small teams)."""

    def __init__(self, blocks: list[_Block], team: _Team, lin: _Linearizer) -> None:
        self.team, self.lin = team, lin
        self.T, n = len(blocks), team.size
        self.f = ScalarFactors.concatenate([b.factors for b in blocks])
        self.f_blk = _block_index([len(b.factors) for b in blocks])
        self.p_blk = _block_index([len(b.prior_robot) for b in blocks])
        self.p_robot = np.concatenate([b.prior_robot for b in blocks]).astype(np.int64)
        self.p_mean = np.concatenate([b.prior_mean for b in blocks]).reshape(-1, 4)
        self.p_info = np.concatenate([b.prior_info for b in blocks]).reshape(-1, 4, 4)
        links = blocks[1:]  # block k's odometry comes from block k - 1
        self.o_blk = _block_index([len(b.odo_robot) for b in links])
        self.o_robot = np.concatenate([_NO_ROBOTS, *(b.odo_robot for b in links)]).astype(np.int64)
        self.o_delta = np.concatenate([np.zeros((0, 4)), *(b.odo_delta for b in links)])
        self.o_info = np.concatenate([np.zeros((0, 4, 4)), *(b.odo_info for b in links)])
        self.idle = np.zeros((self.T, n), dtype=bool)
        for k, b in enumerate(blocks):
            self.idle[k, team.idle_cols(b.active)] = True

    def __call__(self, X: np.ndarray):
        """``(D, B, g, cost)`` at the poses X (T, N, 4)."""
        t, lin, f = self.team, self.lin, self.f
        T, n = self.T, t.size
        D, B, g = np.zeros((T, n, n)), np.zeros((T, n, n)), np.zeros((T, n))
        cost = tf._accumulate_measurements(
            X, self.f_blk, f.kind, f.a, f.b, f.z, f.sigma, f.oa, f.ob, t.landmarks, t.zfix,
            t.eye_dz, t.air, t.col, lin.loss, lin.scale, D, g, np.empty(len(f)),
        )  # fmt: skip
        cost += tf._accumulate_pose_priors(
            X, self.p_blk, self.p_robot, self.p_mean, self.p_info, t.col, D, g
        )
        # Pins before the links: a robot not in the estimate has no odometry link there.
        D[self.idle[:, :, None] | self.idle[:, None, :]] = 0.0
        k, i = np.nonzero(self.idle)
        D[k, i, i] = 1.0
        g[self.idle] = 0.0
        cost += tf._accumulate_odometry(
            X, self.o_blk, self.o_robot, self.o_delta, self.o_info, t.col, D, B, g, False,
            lin.odometry_scale,
        )  # fmt: skip
        return D, B, g, float(cost)


def _block_index(counts: list[int]) -> np.ndarray:
    """Each term's block, for terms listed block by block (``counts[k]`` in block k)."""
    return np.repeat(np.arange(len(counts), dtype=np.int64), np.asarray(counts, dtype=np.int64))


def block_tridiagonal_marginals(D: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Diagonal blocks (K, n, n) of ``H^{-1}`` for the block-tridiagonal ``H`` of
    :func:`~teamloc.estimators.team_factors.solve_block_tridiagonal` (forward Schur sweep,
    then the backward recursion ``C_k = S_k^{-1} + S_k^{-1} B_k C_{k+1} B_k^T S_k^{-1}``).

    Parameters
    ----------
    D : (K, n, n) ndarray
        Diagonal blocks of ``H`` (symmetric).
    B : (K, n, n) ndarray
        ``B[k]`` couples block k to block k + 1 (``B[K-1]`` is unused).

    Returns
    -------
    (K, n, n) ndarray
        ``C_k``, the marginal covariance of each block.

    Raises
    ------
    numpy.linalg.LinAlgError
        A Schur complement is singular.

    Examples
    --------
    >>> D = np.array([[[2.0]], [[2.0]]]); B = np.array([[[-1.0]], [[0.0]]])
    >>> np.round(block_tridiagonal_marginals(D, B)[:, 0, 0], 6).tolist()  # inv([[2,-1],[-1,2]])
    [0.666667, 0.666667]
    """
    K = len(D)
    Sinv = np.empty_like(D)
    for k in range(K):
        S = D[k] if k == 0 else D[k] - B[k - 1].T @ Sinv[k - 1] @ B[k - 1]
        Sinv[k] = np.linalg.inv(S)
    C = np.empty_like(D)
    C[-1] = Sinv[-1]
    for k in range(K - 2, -1, -1):
        G = Sinv[k] @ B[k]
        C[k] = Sinv[k] + G @ C[k + 1] @ G.T
    return C


def filtering_bound(
    model: TeamModel,
    data: TeamData,
    poses: np.ndarray,
    config: LocalizerConfig | None = None,
    prior_sigma: tuple[float, float] = (10.0, 3.0),
) -> np.ndarray:
    """Cramer-Rao bound of the on-line estimate at every tick, for the same problem at the
    true poses.

    The localizer's factors (every measurement of ``data``, no gate, no robust loss, the same
    standard deviations and odometry covariances), linearized at the truth, swept tick by tick
    with the window's marginalization: ``S_k^{-1}`` of the last block is the inverse Fisher
    information of tick k's poses given the data up to tick k, a lower bound on the covariance
    of any unbiased estimator of them from those data. Each robot gets a weak prior at its first
    tick (``prior_sigma`` metres and radians, negligible beside any measurement) so that robots
    not yet tied to the frame have a finite bound; in the team frame the reference robot's first
    pose is fixed (the gauge).

    Parameters
    ----------
    model, data : TeamModel, TeamData
    poses : (T, N, 4) ndarray
        True poses ``(x, y, z, yaw)`` in the estimate's frame.
    config : LocalizerConfig, optional
        Its frame and reference robot are used.
    prior_sigma : (float, float)
        The weak first-tick prior [m], [rad].

    Returns
    -------
    (T, N, 4, 4) ndarray
        Bound on each robot's covariance over ``(x, y, z, yaw)``.

    Examples
    --------
    One robot ranging a landmark 1 m away along x twice, the bound on x is sigma^2 / 2:

    >>> import numpy as np
    >>> from teamloc.estimators.team_data import TeamData, TeamModel, empty_rows
    >>> model = TeamModel(kinds=("ground",), landmarks=[[1.0, 0.0]])
    >>> lr = empty_rows("landmark_ranges", 2)
    >>> lr["range"], lr["sigma"] = 1.0, 0.1
    >>> data = TeamData(times=np.array([0.0]), n_robots=1, landmark_ranges=lr)
    >>> crb = filtering_bound(model, data, np.zeros((1, 1, 4)))
    >>> round(float(crb[0, 0, 0, 0]), 6)
    0.005
    """
    cfg = LocalizerConfig() if config is None else config
    team = _Team(model)
    data.validate(model)
    T, n = data.n_ticks, team.n
    frame = cfg.frame if cfg.frame != "auto" else ("world" if len(model.landmarks) else "team")
    lin = _Linearizer(team, 0, 1.0, np.inf)  # the bound: least squares at the truth
    window = Window(team.size, cfg.window)
    bounds = np.full((T, n, 4, 4), np.nan)
    odo = {name: np.searchsorted(getattr(data, name)["tick"], np.arange(T + 1)) for name in STREAMS}
    weak = np.diag(
        [prior_sigma[0] ** 2, prior_sigma[0] ** 2, prior_sigma[0] ** 2, prior_sigma[1] ** 2]
    )
    prev = None
    for k in range(T):
        rows = {name: getattr(data, name)[b[k] : b[k + 1]] for name, b in odo.items()}
        f = ScalarFactors.from_rows(
            rows["bearings"], rows["ranges"], rows["landmark_bearings"], rows["landmark_ranges"]
        )
        X = poses[k].astype(float).copy()
        X[:, 2] = np.where(team.air, X[:, 2], team.zfix)
        blk = _Block(
            tick=k, time=float(data.times[k]), X=X, X_lin=X, active=np.ones(n, bool), factors=f
        )
        if k == 0:
            covs = np.repeat(weak[None], n, axis=0)
            if frame == "team":
                covs[cfg.reference] = np.diag([1e-12, 1e-12, 1e-12, 1e-12])
            robots = np.arange(n)
            blk.prior_robot, blk.prior_mean = robots.astype(np.int64), X.copy()
            blk.prior_info = team.infos(covs, robots)
        else:
            dt = float(data.times[k] - data.times[k - 1])
            _, cov = _tick_increments(team, rows["odometry"], dt, cfg.fallback_speed)
            robots = np.arange(n, dtype=np.int64)
            blk.odo_robot = robots
            blk.odo_delta = between(prev.X, X)  # at the truth: zero odometry residual
            blk.odo_info = team.infos(cov, robots)
        H, g, _ = lin.own(blk, X)
        if prev is None:
            window.append(H, g, np.zeros_like(H))
        else:
            Hp, gp, Hc, gc, Bc, _ = lin.link(prev, blk, prev.X, X)
            window.append(H, g, Bc, Hp, Hc, gp, gc)
        if not window.factor():
            raise np.linalg.LinAlgError("filtering_bound: the information is not positive definite")
        bounds[k] = team.cov4_all(window.last_covariance())
        if window.K > cfg.window:
            window.marginalize_first()
        prev = blk
    return bounds
