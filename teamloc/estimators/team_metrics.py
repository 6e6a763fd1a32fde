"""How good a team localization is: errors against truth, coverage, covariance consistency.

* :func:`to_team_frame` - truth expressed in the team frame of a localizer run without
  landmarks (the reference robot's first true pose is the origin: the frame's definition, not a
  fitted alignment);
* :func:`localization_errors` - per robot and overall position and heading RMSE, median and
  90th percentile, coverage (fraction of robot-ticks localized, also counted from each robot's
  first *tie* tick), and the mean NEES against its expected value (the state dimension);
* :func:`relative_pose_errors` - frame-free: the error of each robot pair's relative position
  (robot j's position in robot i's frame), for relative-only settings.

Examples
--------
>>> import numpy as np
>>> pos = np.zeros((2, 1, 3)); yaw = np.zeros((2, 1))
>>> cov = np.broadcast_to(np.diag([0.01, 0.01, 0.0, 0.01]), (2, 1, 4, 4))
>>> m = localization_errors(pos + [0.1, 0, 0], yaw, cov, np.ones((2, 1), bool), pos, yaw)
>>> round(m.position_rmse, 6), round(m.nees_ratio, 6), m.coverage
(0.1, 0.333333, 1.0)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teamloc.geometry import wrap_angle

__all__ = ["LocalizationErrors", "localization_errors", "relative_pose_errors", "to_team_frame"]


@dataclass(frozen=True)
class LocalizationErrors:
    """Errors of a run's estimates against truth (NaN truth and unlocalized ticks left out).

    Attributes
    ----------
    position_rmse, position_median, position_p90 : float
        Horizontal position error over all robot-ticks [m].
    heading_rmse, heading_median, heading_p90 : float
        Absolute heading error [rad].
    per_robot : dict
        ``{name: (position_rmse, position_median, position_p90, heading_rmse)}``.
    coverage : float
        Fraction of robot-ticks localized.
    coverage_after_tie : float
        The same, counted from each robot's first tie tick (see :func:`localization_errors`).
    nees : float
        Mean normalized estimation error squared over the robots' estimated coordinates.
    nees_expected : float
        Its expected value for honest covariances (the mean state dimension: 3 ground, 4 air).
    n : int
        Robot-ticks scored.
    """

    position_rmse: float
    position_median: float
    position_p90: float
    heading_rmse: float
    heading_median: float
    heading_p90: float
    per_robot: dict
    coverage: float
    coverage_after_tie: float
    nees: float
    nees_expected: float
    n: int

    @property
    def nees_ratio(self) -> float:
        """``nees / nees_expected``: 1 for honest covariances."""
        return self.nees / self.nees_expected if self.nees_expected else float("nan")


def to_team_frame(
    positions: np.ndarray, yaw: np.ndarray, reference: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """True poses (T, N, 3), (T, N) in the frame of robot ``reference``'s first pose.

    The team frame of a localizer run without landmarks: its origin is the reference robot's
    position at tick 0 (horizontally; heights are kept) and its x axis that robot's heading.

    Parameters
    ----------
    positions : (T, N, 3) ndarray
        True positions in the world frame [m].
    yaw : (T, N) ndarray
        True headings [rad].
    reference : int
        The team frame's reference robot.

    Returns
    -------
    positions : (T, N, 3) ndarray
        The positions in the team frame (z unchanged).
    yaw : (T, N) ndarray
        The headings relative to the reference's first heading, wrapped to ``[-pi, pi)``.

    Examples
    --------
    >>> pos = np.array([[[1.0, 1.0, 0.0], [1.0, 2.0, 0.5]]]); yaw = np.array([[np.pi / 2, 0.0]])
    >>> tp, ty = to_team_frame(pos, yaw)  # robot 1 is 1 m ahead of robot 0, facing its right
    >>> (np.round(tp, 6) + 0.0).tolist(), (np.round(ty, 6) + 0.0).tolist()
    ([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.5]]], [[0.0, -1.570796]])
    """
    origin, heading = positions[0, reference, :2], yaw[0, reference]
    c, s = np.cos(heading), np.sin(heading)
    d = positions[..., :2] - origin
    out = positions.copy()
    out[..., 0] = c * d[..., 0] + s * d[..., 1]
    out[..., 1] = -s * d[..., 0] + c * d[..., 1]
    return out, wrap_angle(yaw - heading)


def _stats(x: np.ndarray) -> tuple[float, float, float]:
    x = x[np.isfinite(x)]
    if not len(x):
        return (float("nan"),) * 3
    return float(np.sqrt(np.mean(x**2))), float(np.median(x)), float(np.percentile(x, 90))


def localization_errors(
    positions: np.ndarray,
    yaw: np.ndarray,
    covariance: np.ndarray,
    localized: np.ndarray,
    true_positions: np.ndarray,
    true_yaw: np.ndarray,
    *,
    air: np.ndarray | None = None,
    tie: np.ndarray | None = None,
    names: list[str] | None = None,
) -> LocalizationErrors:
    """Errors of estimates (T, N, ...) against truth in the same frame.

    Parameters
    ----------
    positions, yaw, covariance, localized : arrays (T, N, 3), (T, N), (T, N, 4, 4), (T, N)
        A localizer's output.
    true_positions, true_yaw : arrays (T, N, 3), (T, N)
        Truth (NaN where unknown).
    air : (N,) bool, optional
        Aerial robots (their z counts in the position error and the NEES); default none.
    tie : (N,) int, optional
        Each robot's first tick at which its measurements tie it to landmarks or the team
        (``-1``: never); coverage after it is ``coverage_after_tie``. Default: tick 0.
    names : list of str, optional
        Robot names for ``per_robot`` (default ``robot0``, ...).

    Returns
    -------
    LocalizationErrors
        Position errors are horizontal for ground robots and 3-D for aerial ones.

    Examples
    --------
    Robot 1 is tied to the frame at tick 1 but localized only at tick 2, 0.2 m off:

    >>> truth, yaw = np.zeros((3, 2, 3)), np.zeros((3, 2))
    >>> est = truth.copy(); est[:, 1, 1] = 0.2
    >>> cov = np.broadcast_to(np.diag([0.01, 0.01, 0.0, 0.01]), (3, 2, 4, 4))
    >>> localized = np.array([[True, False], [True, False], [True, True]])
    >>> m = localization_errors(est, yaw, cov, localized, truth, yaw, tie=np.array([0, 1]))
    >>> m.n, round(m.coverage, 6), round(m.coverage_after_tie, 6), m.per_robot["robot1"][0]
    (4, 0.666667, 0.8, 0.2)
    >>> round(m.position_rmse, 6), m.nees, m.nees_expected  # NEES: (0 + 0 + 0 + 4) / 4
    (0.1, 1.0, 3.0)
    """
    T, N = localized.shape
    air = np.zeros(N, bool) if air is None else np.asarray(air, bool)
    names = [f"robot{r}" for r in range(N)] if names is None else [str(x) for x in names]
    diff = positions - true_positions
    pos_err = np.where(air, np.linalg.norm(diff, axis=-1), np.linalg.norm(diff[..., :2], axis=-1))
    head_err = np.abs(wrap_angle(yaw - true_yaw))
    scored = localized & np.isfinite(pos_err) & np.isfinite(head_err)
    pos_err = np.where(scored, pos_err, np.nan)
    head_err = np.where(scored, head_err, np.nan)
    p = _stats(pos_err)
    h = _stats(head_err)
    per = {names[r]: (*_stats(pos_err[:, r]), _stats(head_err[:, r])[0]) for r in range(N)}
    # NEES over the estimated coordinates: x, y, (z), yaw.
    e = np.concatenate([diff, wrap_angle(yaw - true_yaw)[..., None]], axis=-1)
    nees, dof = [], []
    for is_air in (False, True):
        sel = scored & (air[None, :] == is_air)
        if not sel.any():
            continue
        c = np.array([0, 1, 2, 3]) if is_air else np.array([0, 1, 3])
        ee = e[sel][:, c]
        C = covariance[sel][:, c[:, None], c[None, :]]
        nees.append(np.einsum("mi,mij,mj->m", ee, np.linalg.inv(C), ee))
        dof.append(np.full(len(ee), len(c)))
    nees_all = np.concatenate(nees) if nees else np.zeros(0)
    dof_all = np.concatenate(dof) if dof else np.zeros(0)
    tie = np.zeros(N, int) if tie is None else np.asarray(tie, int)
    after = (np.arange(T)[:, None] >= tie[None, :]) & (tie[None, :] >= 0)
    return LocalizationErrors(
        position_rmse=p[0],
        position_median=p[1],
        position_p90=p[2],
        heading_rmse=h[0],
        heading_median=h[1],
        heading_p90=h[2],
        per_robot=per,
        coverage=float(localized.mean()),
        coverage_after_tie=float(localized[after].mean()) if after.any() else float("nan"),
        nees=float(nees_all.mean()) if len(nees_all) else float("nan"),
        nees_expected=float(dof_all.mean()) if len(dof_all) else float("nan"),
        n=int(scored.sum()),
    )


def relative_pose_errors(
    positions: np.ndarray,
    yaw: np.ndarray,
    localized: np.ndarray,
    true_positions: np.ndarray,
    true_yaw: np.ndarray,
) -> np.ndarray:
    """Errors [m] of every robot pair's relative position at every tick: the distance between
    the estimated and the true position of robot j in robot i's frame, for every ordered pair
    (i, j), i != j, both localized with known truth.

    Parameters
    ----------
    positions, yaw : (T, N, 3), (T, N) ndarray
        Estimated positions and headings, in any frame.
    localized : (T, N) bool ndarray
        Where the estimates exist.
    true_positions, true_yaw : (T, N, 3), (T, N) ndarray
        Truth, in any frame (NaN where unknown).

    Returns
    -------
    (m,) ndarray
        One error per scored (tick, i, j).

    Examples
    --------
    >>> pos = np.array([[[0.0, 0, 0], [1.0, 0, 0]]]); yaw = np.zeros((1, 2))
    >>> est = pos + [[[5.0, 5, 0], [5.0, 5, 0]]]  # a common offset: no relative error
    >>> relative_pose_errors(est, yaw, np.ones((1, 2), bool), pos, yaw).tolist()
    [0.0, 0.0]
    """

    def rel(P, Y):
        d = P[:, None, :, :2] - P[:, :, None, :2]  # [t, i, j] = p_j - p_i
        c, s = np.cos(Y)[:, :, None], np.sin(Y)[:, :, None]
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)

    err = np.linalg.norm(rel(positions, yaw) - rel(true_positions, true_yaw), axis=-1)
    ok = localized[:, :, None] & localized[:, None, :]
    ok &= ~np.eye(localized.shape[1], dtype=bool)[None]
    ok &= np.isfinite(err)
    return err[ok]
