"""Adapters from a :class:`~teamloc.sim.recording.Recording` to estimator inputs.

The estimators take plain arrays; these functions cut a recording (simulated or real) into
them. Every adapter works on a window of ticks ``[tick, tick + window)``: ``window = 1`` is a
single sensing tick; a longer window pools measurements of robots that do not move (or, for
real data, sightings that do not happen at the same instant).

Conventions follow DESIGN.md: azimuths in the observer's body frame, counter-clockwise,
wrapped to [-pi, pi); robot indices are the recording's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teamloc.geometry import quat_to_matrix, wrap_angle
from teamloc.sim.recording import Recording


def _window(rows: np.ndarray, tick: int, window: int) -> np.ndarray:
    if window < 1:
        raise ValueError(f"window must be >= 1 tick, got {window}")
    lo, hi = np.searchsorted(rows["tick"], [tick, tick + window])
    return rows[lo:hi]


def _circular_mean(key: np.ndarray, angle: np.ndarray, n_keys: int) -> tuple[np.ndarray, ...]:
    """Per key: circular mean of the angles and the number of samples."""
    c = np.bincount(key, weights=np.cos(angle), minlength=n_keys)
    s = np.bincount(key, weights=np.sin(angle), minlength=n_keys)
    count = np.bincount(key, minlength=n_keys)
    return np.arctan2(s, c), count


@dataclass(frozen=True)
class MutualBearings:
    """Mutual angle-of-arrival pairs of a window (inputs of ``estimators.orientation``).

    Attributes:
        n: number of robots.
        edges: (m, 2) pairs ``i < j`` where i saw j and j saw i in the window.
        az_ij, az_ji: (m,) azimuth of j measured by i, and of i measured by j (circular means
            over the window).
        el_ij, el_ji: (m,) elevations likewise (0 for planar e-puck pairs).
        counts: (m, 2) number of samples behind each direction (weights: variance / count).
    """

    n: int
    edges: np.ndarray
    az_ij: np.ndarray
    az_ji: np.ndarray
    el_ij: np.ndarray
    el_ji: np.ndarray
    counts: np.ndarray

    def directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors (m, 3) of j in i's frame and of i in j's frame."""

        def unit(az, el):
            return np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])

        return unit(self.az_ij, self.el_ij), unit(self.az_ji, self.el_ji)


def mutual_bearings(rec: Recording, tick: int, window: int = 1) -> MutualBearings:
    """The mutual bearing pairs of ticks ``[tick, tick + window)``."""
    n = rec.n_robots
    b = _window(rec.bearings, tick, window)
    key = b["observer"].astype(np.int64) * n + b["target"]
    az, count = _circular_mean(key, b["azimuth"], n * n)
    el, _ = _circular_mean(key, b["elevation"], n * n)
    seen = (count > 0).reshape(n, n)
    i, j = np.nonzero(np.triu(seen & seen.T, 1))
    ij, ji = i * n + j, j * n + i
    return MutualBearings(
        n=n,
        edges=np.column_stack([i, j]).astype(np.int64),
        az_ij=az[ij],
        az_ji=az[ji],
        el_ij=el[ij],
        el_ji=el[ji],
        counts=np.column_stack([count[ij], count[ji]]),
    )


@dataclass(frozen=True)
class EdgeRotations:
    """Inputs of the planar orientation estimators (``synchronize``, ``cycle_distributed``,
    ``orientation_crlb``) from one window's mutual pairs.

    Attributes:
        n: number of robots.
        edges: (m, 2) pairs ``i < j`` (as in :class:`MutualBearings`).
        y: (m,) relative rotation ``theta_j - theta_i`` of each pair (Piovan eq. 3.2) [rad].
        sigma: (m,) standard deviation of ``y`` [rad] (small-noise model, see
            :func:`edge_rotations`).
        weights: (m,) inverse variances ``1 / sigma^2`` [rad^-2].
    """

    n: int
    edges: np.ndarray
    y: np.ndarray
    sigma: np.ndarray
    weights: np.ndarray


def edge_rotations(mb: MutualBearings, sigma: float = 1.0) -> EdgeRotations:
    """Relative rotations of the mutual pairs with per-edge weights from the sample counts.

    Each direction's azimuth is the circular mean of ``c`` samples with independent noise of
    standard deviation ``sigma`` [rad], so it has variance ``sigma^2 / c`` (small noise), and
    ``y = az_ij - az_ji + pi`` has ``sigma_y^2 = sigma^2 (1 / c_ij + 1 / c_ji)``: ``2 sigma^2``
    for single samples (Piovan eq. 4.1). With ``sigma = 1`` (the default, for an unknown
    sensor noise) the weights are relative; they only matter where counts differ.
    """
    if not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma must be positive and finite, got {sigma!r}")
    # eq. 3.2 as in estimators.orientation.relative_rotations, which rejects empty windows
    y = wrap_angle(mb.az_ij - mb.az_ji + np.pi)
    var = sigma**2 * np.sum(1.0 / np.asarray(mb.counts, dtype=float), axis=1)
    return EdgeRotations(mb.n, mb.edges, y, np.sqrt(var), 1.0 / var)


def global_bearings(
    rec: Recording, tick: int, headings: np.ndarray | None = None, window: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Bearings rotated into a common frame ("compass" case of Kennedy et al.).

    Args:
        headings: (N,) heading of each robot in the common frame; default the true yaw at
            ``tick`` (an upper bound: a perfect compass).

    Returns:
        edges (m, 2) (observer, target) — one per ordered pair seen in the window — and
        directions (m, 2) unit vectors from observer to target in the common frame.
    """
    n = rec.n_robots
    yaw = rec.yaw()[tick] if headings is None else np.asarray(headings, dtype=float)
    b = _window(rec.bearings, tick, window)
    key = b["observer"].astype(np.int64) * n + b["target"]
    az, count = _circular_mean(key, b["azimuth"], n * n)
    keys = np.flatnonzero(count)
    i, j = keys // n, keys % n
    world = yaw[i] + az[keys]
    ok = np.isfinite(world)
    return (
        np.column_stack([i, j])[ok].astype(np.int64),
        np.column_stack([np.cos(world), np.sin(world)])[ok],
    )


def global_bearings_3d(
    rec: Recording, tick: int, rotations: np.ndarray | None = None, window: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Bearings (azimuth and elevation) rotated into a common 3-D frame by each observer's
    full attitude: the compass-and-IMU case of Kennedy et al. Sec. III with d = 3.

    A row's body-frame unit vector is ``(cos el cos az, cos el sin az, sin el)`` (DESIGN.md
    conventions); the world direction is ``R_i`` times it, ``R_i`` the observer's body → common
    frame rotation. Planar e-pucks report elevation 0, so their directions tilt with the
    chassis' small pitch.

    Args:
        rotations: (N, 3, 3) body → common frame rotation of each robot, used for every row of
            the window; default the true attitude at each row's own tick (an upper bound: a
            perfect compass and IMU).

    Returns:
        edges (m, 2) (observer, target) — one per ordered pair seen in the window — and
        directions (m, 3) unit vectors from observer to target in the common frame (the
        normalised sum of the pair's unit vectors over the window). Rows of robots without a
        finite attitude (missing ground truth) are left out.
    """
    n = rec.n_robots
    b = _window(rec.bearings, tick, window)
    az = b["azimuth"].astype(np.float64)
    el = b["elevation"].astype(np.float64)
    local = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    obs = b["observer"].astype(np.int64)
    if rotations is None:
        rot = quat_to_matrix(rec.truth[b["tick"], obs, 3:7].astype(np.float64))
    else:
        rotations = np.asarray(rotations, dtype=np.float64)
        if rotations.shape != (n, 3, 3):
            raise ValueError(f"rotations must have shape ({n}, 3, 3), got {rotations.shape}")
        rot = rotations[obs]
    world = np.einsum("kab,kb->ka", rot, local)
    keys, inv = np.unique(obs * n + b["target"], return_inverse=True)
    total = np.zeros((len(keys), 3))
    np.add.at(total, inv, world)
    norm = np.linalg.norm(total, axis=1)
    ok = np.isfinite(norm) & (norm > 0)
    edges = np.column_stack([keys // n, keys % n])[ok].astype(np.int64)
    return edges, total[ok] / norm[ok, None]


def relative_bearing_angles(rec: Recording, tick: int, window: int = 1) -> np.ndarray:
    """Rows (i, j, k, theta) for every observer i and pair j < k it saw in the window:
    theta = the counter-clockwise angle at i from the direction of j to that of k, in
    [0, 2*pi) (the input of ``estimators.bearing.relative_bearing_embedding``)."""
    n = rec.n_robots
    b = _window(rec.bearings, tick, window)
    key = b["observer"].astype(np.int64) * n + b["target"]
    az, count = _circular_mean(key, b["azimuth"], n * n)
    seen = (count > 0).reshape(n, n)
    az = az.reshape(n, n)
    i, j, k = np.nonzero(
        seen[:, :, None] & seen[:, None, :] & (np.arange(n)[:, None] < np.arange(n)[None, :])[None]
    )
    theta = np.mod(az[i, k] - az[i, j], 2 * np.pi)
    return np.column_stack([i, j, k, theta])


@dataclass(frozen=True)
class SubtendedAngles:
    """Angles subtended by two landmarks at each agent (inputs of ``estimators.landmarks``).

    Attributes:
        agents: (k,) robot indices that saw both landmarks in the window.
        subtended: (k,) the angle between the two landmark directions, in (0, pi).
        side: (k,) +1 when landmark 1 appears counter-clockwise of landmark 0 (the agent is
            on the left of the directed line landmark 0 → landmark 1), -1 otherwise — the
            signed-bearing information the simulated sensors give.
        distances: (k, k) mean inter-agent range over the window (NaN where unmeasured;
            one-way real-data ranges are averaged over both directions).
    """

    agents: np.ndarray
    subtended: np.ndarray
    side: np.ndarray
    distances: np.ndarray


def subtended_angles(
    rec: Recording, tick: int, landmarks: tuple[int, int] = (0, 1), window: int = 1
) -> SubtendedAngles:
    """Subtended angles at the agents that saw both ``landmarks``, and their ranges."""
    n = rec.n_robots
    lb = _window(rec.landmark_bearings, tick, window)
    l0, l1 = landmarks
    az = []
    for lm in (l0, l1):
        sel = lb["landmark"] == lm
        mean, count = _circular_mean(lb["observer"][sel].astype(np.int64), lb["azimuth"][sel], n)
        az.append(np.where(count > 0, mean, np.nan))
    both = np.isfinite(az[0]) & np.isfinite(az[1])
    agents = np.flatnonzero(both)
    delta = wrap_angle(az[1][agents] - az[0][agents])
    r = _window(rec.ranges, tick, window)
    key = r["i"].astype(np.int64) * n + r["j"]
    total = np.bincount(key, weights=r["range"], minlength=n * n).reshape(n, n)
    count = np.bincount(key, minlength=n * n).reshape(n, n)
    total, count = total + total.T, count + count.T
    with np.errstate(invalid="ignore", divide="ignore"):
        dist = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return SubtendedAngles(
        agents=agents,
        subtended=np.abs(delta),
        side=np.where(delta >= 0, 1, -1),
        distances=dist[np.ix_(agents, agents)],
    )


@dataclass(frozen=True)
class RangeOdometry:
    """Inputs of ``estimators.relpose.relative_pose_from_ranges`` for one robot pair.

    Attributes:
        ticks: (k,) ticks with a range between the pair.
        a: (k, 2) robot A's dead-reckoned positions in A's start frame at those ticks.
        b: (k, 2) robot B's, in B's start frame.
        d: (k,) the ranges (mean of both directions where both were measured).
        truth_p, truth_phi: B's start position and heading in A's start frame, from ground
            truth (for evaluation): b_in_A = p + R(phi) b.
    """

    ticks: np.ndarray
    a: np.ndarray
    b: np.ndarray
    d: np.ndarray
    truth_p: np.ndarray
    truth_phi: float


def range_odometry(
    rec: Recording, robot_a: int, robot_b: int, tick: int = 0, window: int | None = None
) -> RangeOdometry:
    """Ranges between two ground robots with both robots' dead reckoning, over a window.

    The start frames are the robots' frames at the recording's first odometry tick (the
    origin of ``rec.odometry``); the truth of (p, phi) is computed from ground truth there.
    """
    if robot_a == robot_b:
        raise ValueError("range_odometry: robot_a and robot_b must differ")
    window = rec.n_ticks - tick if window is None else window
    r = _window(rec.ranges, tick, window)
    pair = ((r["i"] == robot_a) & (r["j"] == robot_b)) | ((r["i"] == robot_b) & (r["j"] == robot_a))
    r = r[pair]
    ticks, inv = np.unique(r["tick"], return_inverse=True)
    d = np.bincount(inv, weights=r["range"]) / np.bincount(inv)
    odo = rec.odometry
    pos = {}
    for robot in (robot_a, robot_b):
        mine = odo[odo["robot"] == robot]
        idx = np.searchsorted(mine["tick"], ticks)
        if len(mine) == 0 or np.any(idx >= len(mine)) or np.any(mine["tick"][idx] != ticks):
            raise ValueError(f"range_odometry: robot {robot} has no odometry at some range ticks")
        pos[robot] = np.column_stack([mine["x"][idx], mine["y"][idx]])
    t0 = int(odo["tick"].min()) if len(odo) else 0
    yaw = rec.yaw()[t0]
    xa, xb = rec.truth[t0, robot_a, :2], rec.truth[t0, robot_b, :2]
    ca, sa = np.cos(yaw[robot_a]), np.sin(yaw[robot_a])
    rel = xb - xa
    p = np.array([ca * rel[0] + sa * rel[1], -sa * rel[0] + ca * rel[1]])
    return RangeOdometry(
        ticks=ticks,
        a=pos[robot_a],
        b=pos[robot_b],
        d=d,
        truth_p=p,
        truth_phi=float(wrap_angle(yaw[robot_b] - yaw[robot_a])),
    )


@dataclass(frozen=True)
class LandmarkAngles:
    """Inputs of ``estimators.landmarks.localize_formation`` from one window.

    Attributes:
        n: number of robots (agent indices are the recording's).
        angles: (k, 4) rows ``(agent, j, l, theta)``: the signed angle at ``agent`` from its
            bearing to landmark ``j`` to its bearing to landmark ``l`` (``j < l``), i.e.
            ``wrap(az_l - az_j)`` of the circular-mean body-frame azimuths over the window
            (positive: the agent is left of the directed line ``j -> l``).
        edges: (e, 2) pairs ``i < j`` ranged in the window.
        distances: (e,) their mean range [m] (both directions of one-way ranges pooled).
        seen: (n, L) whether each robot saw each landmark in the window.
    """

    n: int
    angles: np.ndarray
    edges: np.ndarray
    distances: np.ndarray
    seen: np.ndarray


def landmark_angles(
    rec: Recording, tick: int, window: int = 1, pairs: str = "all"
) -> LandmarkAngles:
    """Subtended angles of landmark pairs at every robot, and the inter-robot ranges, of ticks
    ``[tick, tick + window)``.

    ``pairs="all"``: every pair of landmarks a robot saw (as Shames et al. Sec. IX-A-4, where
    each agent measures each pair; the angles of one robot then share azimuth errors).
    ``pairs="chain"``: for m landmarks seen, the m - 1 angles between neighbours in azimuth
    order, leaving out the largest gap: independent differences of the m azimuths, none of
    them near pi unless the landmarks surround the robot evenly. Angles within 1e-9 rad of
    0 or pi are dropped (``localize_formation`` needs ``0 < |theta| < pi``).
    """
    if pairs not in ("all", "chain"):
        raise ValueError(f"pairs must be 'all' or 'chain', got {pairs!r}")
    n, n_lm = rec.n_robots, rec.n_landmarks
    lb = _window(rec.landmark_bearings, tick, window)
    key = lb["observer"].astype(np.int64) * n_lm + lb["landmark"]
    az, count = _circular_mean(key, lb["azimuth"], n * n_lm)
    az, seen = az.reshape(n, n_lm), (count > 0).reshape(n, n_lm)
    rows = []
    for i in range(n):
        lms = np.flatnonzero(seen[i])
        if len(lms) < 2:
            continue
        if pairs == "all":
            jl = [(j, l_) for a, j in enumerate(lms) for l_ in lms[a + 1 :]]
        else:
            order = lms[np.argsort(az[i, lms])]
            gaps = np.mod(np.diff(az[i, order], append=az[i, order[0]] + 2 * np.pi), 2 * np.pi)
            skip = int(np.argmax(gaps))
            jl = [tuple(sorted((order[k], order[(k + 1) % len(order)]))) for k in range(len(order))]
            jl = [p for k, p in enumerate(jl) if k != skip]
        for j, l_ in jl:
            theta = float(wrap_angle(az[i, l_] - az[i, j]))
            if 1e-9 < abs(theta) < np.pi - 1e-9:
                rows.append((i, j, l_, theta))
    r = _window(rec.ranges, tick, window)
    i, j = r["i"].astype(np.int64), r["j"].astype(np.int64)
    pair_key = np.minimum(i, j) * n + np.maximum(i, j)
    total = np.bincount(pair_key, weights=r["range"], minlength=n * n)
    cnt = np.bincount(pair_key, minlength=n * n)
    keys = np.flatnonzero(cnt)
    return LandmarkAngles(
        n=n,
        angles=np.array(rows, dtype=float).reshape(-1, 4),
        edges=np.column_stack([keys // n, keys % n]).astype(np.int64),
        distances=total[keys] / cnt[keys],
        seen=seen,
    )


def _azimuth_matrix(rec: Recording, tick: int, window: int) -> np.ndarray:
    """(N, N) circular-mean azimuth of j seen by i over the window (NaN where not seen)."""
    n = rec.n_robots
    b = _window(rec.bearings, tick, window)
    key = b["observer"].astype(np.int64) * n + b["target"]
    az, count = _circular_mean(key, b["azimuth"], n * n)
    return np.where(count > 0, az, np.nan).reshape(n, n)


def triangle_orientation(
    rec: Recording, tick: int, agents: tuple[int, int, int] = (0, 1, 2), window: int = 1
) -> int | None:
    """Orientation of the triangle ``agents`` (+1 counter-clockwise, -1 clockwise) from
    inter-robot bearings: at a vertex that sees the other two, the next vertex (in the order
    ``agents``) lies counter-clockwise of the previous one exactly when the triangle is
    counter-clockwise. The first vertex (in order) that sees both decides; None when none
    does. This is the ``orientation`` option of ``estimators.landmarks``."""
    az = _azimuth_matrix(rec, tick, window)
    for k in range(3):
        i, nxt, prv = agents[k], agents[(k + 1) % 3], agents[(k + 2) % 3]
        d = wrap_angle(az[i, prv] - az[i, nxt])
        if np.isfinite(d) and d != 0:
            return 1 if d > 0 else -1
    return None


def heading_free_bearings(
    rec: Recording,
    tick: int,
    agents: tuple[int, ...] = (0, 1, 2),
    landmark: int = 0,
    window: int = 1,
) -> np.ndarray:
    """``[a, b] = wrap(az(agents[a] -> agents[b]) - az(agents[a] -> landmark))``: inter-robot
    bearings measured from the direction of a landmark, so no heading is needed (NaN where
    either was not seen; the diagonal NaN). The ``relative_bearings`` input of
    ``estimators.landmarks.two_landmark_solutions``."""
    n, n_lm = rec.n_robots, rec.n_landmarks
    if not 0 <= landmark < n_lm:
        raise ValueError(f"landmark {landmark} not in the recording's {n_lm} landmarks")
    lb = _window(rec.landmark_bearings, tick, window)
    sel = lb["landmark"] == landmark
    lm_az, cnt = _circular_mean(lb["observer"][sel].astype(np.int64), lb["azimuth"][sel], n)
    lm_az = np.where(cnt > 0, lm_az, np.nan)
    idx = np.asarray(agents, dtype=np.int64)
    out = wrap_angle(_azimuth_matrix(rec, tick, window)[np.ix_(idx, idx)] - lm_az[idx, None])
    np.fill_diagonal(out, np.nan)
    return out
