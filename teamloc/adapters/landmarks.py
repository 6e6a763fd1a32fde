"""Inputs of the landmark-based estimators (Shames et al.): angles subtended by landmark pairs
at each robot, inter-robot ranges, and the sign information of inter-robot bearings.

A robot measures the azimuth of each landmark in its body frame; the difference of two is
the angle subtended by the pair, which does not depend on the robot's heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teamloc.adapters.bearings import azimuth_matrix
from teamloc.adapters.pooling import circular_mean, tick_window
from teamloc.adapters.ranges import pair_ranges
from teamloc.geometry import wrap_angle
from teamloc.sim.recording import Recording


@dataclass(frozen=True)
class SubtendedAngles:
    """Angles subtended by two landmarks at each agent (inputs of ``estimators.landmarks``).

    Attributes
    ----------
    agents : numpy.ndarray
        (k,) robot indices that saw both landmarks in the window.
    subtended : numpy.ndarray
        (k,) the angle between the two landmark directions, in (0, pi).
    side : numpy.ndarray
        (k,) +1 when landmark 1 appears counter-clockwise of landmark 0 (the agent is on the
        left of the directed line landmark 0 -> landmark 1), -1 otherwise: the signed-bearing
        information the simulated sensors give.
    distances : numpy.ndarray
        (k, k) mean inter-agent range over the window (NaN where unmeasured; one-way
        real-data ranges are averaged over both directions).
    """

    agents: np.ndarray
    subtended: np.ndarray
    side: np.ndarray
    distances: np.ndarray


def _landmark_azimuths(lb: np.ndarray, n: int, landmark: int) -> np.ndarray:
    """(n,) circular-mean azimuth of one landmark per observer (NaN where not seen)."""
    sel = lb["landmark"] == landmark
    mean, count = circular_mean(lb["observer"][sel].astype(np.int64), lb["azimuth"][sel], n)
    return np.where(count > 0, mean, np.nan)


def subtended_angles(
    rec: Recording, tick: int, landmarks: tuple[int, int] = (0, 1), window: int = 1
) -> SubtendedAngles:
    """Subtended angles at the agents that saw both ``landmarks``, and their ranges.

    Parameters
    ----------
    rec : Recording
        Simulated or real recording with landmark bearings and ranges.
    tick : int
        First tick of the window.
    landmarks : tuple of int, default (0, 1)
        The landmark pair.
    window : int, default 1
        Number of ticks pooled.

    Returns
    -------
    SubtendedAngles
        Angles, sides and the agents' mean distances.

    Raises
    ------
    ValueError
        If ``window`` is smaller than 1.

    Examples
    --------
    >>> sa = subtended_angles(rec, 30)  # doctest: +SKIP
    >>> sa.distances.shape == (len(sa.agents), len(sa.agents))  # doctest: +SKIP
    True
    """
    n = rec.n_robots
    lb = tick_window(rec.landmark_bearings, tick, window)
    az = [_landmark_azimuths(lb, n, lm) for lm in landmarks]
    both = np.isfinite(az[0]) & np.isfinite(az[1])
    agents = np.flatnonzero(both)
    delta = wrap_angle(az[1][agents] - az[0][agents])
    r = tick_window(rec.ranges, tick, window)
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
class LandmarkAngles:
    """Inputs of ``estimators.landmarks.localize_formation`` from one window.

    Attributes
    ----------
    n : int
        Number of robots (agent indices are the recording's).
    angles : numpy.ndarray
        (k, 4) rows ``(agent, j, l, theta)``: the signed angle at ``agent`` from its bearing
        to landmark ``j`` to its bearing to landmark ``l`` (``j < l``), i.e.
        ``wrap(az_l - az_j)`` of the circular-mean body-frame azimuths over the window
        (positive: the agent is left of the directed line ``j -> l``).
    edges : numpy.ndarray
        (e, 2) pairs ``i < j`` ranged in the window.
    distances : numpy.ndarray
        (e,) their mean range [m] (both directions of one-way ranges pooled).
    seen : numpy.ndarray
        (n, L) whether each robot saw each landmark in the window.
    """

    n: int
    angles: np.ndarray
    edges: np.ndarray
    distances: np.ndarray
    seen: np.ndarray


def _landmark_pairs(az: np.ndarray, lms: np.ndarray, pairs: str) -> list[tuple[int, int]]:
    """The landmark pairs ``(j, l)`` of one robot: all of them, or the azimuth-order chain."""
    if pairs == "all":
        return [(j, l_) for a, j in enumerate(lms) for l_ in lms[a + 1 :]]
    order = lms[np.argsort(az[lms])]
    gaps = np.mod(np.diff(az[order], append=az[order[0]] + 2 * np.pi), 2 * np.pi)
    skip = int(np.argmax(gaps))
    jl = [tuple(sorted((order[k], order[(k + 1) % len(order)]))) for k in range(len(order))]
    return [p for k, p in enumerate(jl) if k != skip]


def landmark_angles(
    rec: Recording, tick: int, window: int = 1, pairs: str = "all"
) -> LandmarkAngles:
    """Subtended angles of landmark pairs at every robot, and the inter-robot ranges, of ticks
    ``[tick, tick + window)``.

    Angles within 1e-9 rad of 0 or pi are dropped (``localize_formation`` needs
    ``0 < |theta| < pi``).

    Parameters
    ----------
    rec : Recording
        Simulated or real recording with landmark bearings and ranges.
    tick : int
        First tick of the window.
    window : int, default 1
        Number of ticks pooled.
    pairs : {"all", "chain"}, default "all"
        ``"all"``: every pair of landmarks a robot saw (as Shames et al. Sec. IX-A-4, where
        each agent measures each pair; the angles of one robot then share azimuth errors).
        ``"chain"``: for m landmarks seen, the m - 1 angles between neighbours in azimuth
        order, leaving out the largest gap: independent differences of the m azimuths, none
        of them near pi unless the landmarks surround the robot evenly.

    Returns
    -------
    LandmarkAngles
        The window's angles, ranged pairs and sightings.

    Raises
    ------
    ValueError
        If ``pairs`` is not ``"all"`` or ``"chain"``, or ``window`` is smaller than 1.

    Examples
    --------
    >>> la = landmark_angles(rec, 30, pairs="chain")  # doctest: +SKIP
    """
    if pairs not in ("all", "chain"):
        raise ValueError(f"pairs must be 'all' or 'chain', got {pairs!r}")
    n, n_lm = rec.n_robots, rec.n_landmarks
    lb = tick_window(rec.landmark_bearings, tick, window)
    key = lb["observer"].astype(np.int64) * n_lm + lb["landmark"]
    az, count = circular_mean(key, lb["azimuth"], n * n_lm)
    az, seen = az.reshape(n, n_lm), (count > 0).reshape(n, n_lm)
    rows = []
    for i in range(n):
        lms = np.flatnonzero(seen[i])
        if len(lms) < 2:
            continue
        for j, l_ in _landmark_pairs(az[i], lms, pairs):
            theta = float(wrap_angle(az[i, l_] - az[i, j]))
            if 1e-9 < abs(theta) < np.pi - 1e-9:
                rows.append((i, j, l_, theta))
    _, edges, distances = pair_ranges(tick_window(rec.ranges, tick, window), n)
    return LandmarkAngles(
        n=n,
        angles=np.array(rows, dtype=float).reshape(-1, 4),
        edges=edges,
        distances=distances,
        seen=seen,
    )


def triangle_orientation(
    rec: Recording, tick: int, agents: tuple[int, int, int] = (0, 1, 2), window: int = 1
) -> int | None:
    """Orientation of the triangle ``agents`` from inter-robot bearings.

    At a vertex that sees the other two, the next vertex (in the order ``agents``) lies
    counter-clockwise of the previous one exactly when the triangle is counter-clockwise. The
    first vertex (in order) that sees both decides. This is the ``orientation`` option of
    ``estimators.landmarks``.

    Parameters
    ----------
    rec : Recording
        Simulated or real recording.
    tick : int
        First tick of the window.
    agents : tuple of int, default (0, 1, 2)
        The triangle's vertices, in order.
    window : int, default 1
        Number of ticks pooled.

    Returns
    -------
    int or None
        +1 counter-clockwise, -1 clockwise, None when no vertex sees the other two.

    Raises
    ------
    ValueError
        If ``window`` is smaller than 1.

    Examples
    --------
    >>> triangle_orientation(rec, 10)  # doctest: +SKIP
    1
    """
    az = azimuth_matrix(rec, tick, window)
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
    """Inter-robot bearings measured from the direction of a landmark, so that no heading is
    needed: the ``relative_bearings`` input of ``estimators.landmarks.two_landmark_solutions``.

    Parameters
    ----------
    rec : Recording
        Simulated or real recording.
    tick : int
        First tick of the window.
    agents : tuple of int, default (0, 1, 2)
        The robots, in the order of the result's rows and columns.
    landmark : int, default 0
        The reference landmark.
    window : int, default 1
        Number of ticks pooled.

    Returns
    -------
    numpy.ndarray
        (a, a) ``[p, q] = wrap(az(agents[p] -> agents[q]) - az(agents[p] -> landmark))``
        [rad]; NaN where either was not seen, and on the diagonal.

    Raises
    ------
    ValueError
        If ``landmark`` is not a landmark of the recording, or ``window`` is smaller than 1.

    Examples
    --------
    >>> heading_free_bearings(rec, 30, landmark=1).shape  # doctest: +SKIP
    (3, 3)
    """
    n, n_lm = rec.n_robots, rec.n_landmarks
    if not 0 <= landmark < n_lm:
        raise ValueError(f"landmark {landmark} not in the recording's {n_lm} landmarks")
    lb = tick_window(rec.landmark_bearings, tick, window)
    lm_az = _landmark_azimuths(lb, n, landmark)
    idx = np.asarray(agents, dtype=np.int64)
    out = wrap_angle(azimuth_matrix(rec, tick, window)[np.ix_(idx, idx)] - lm_az[idx, None])
    np.fill_diagonal(out, np.nan)
    return out
