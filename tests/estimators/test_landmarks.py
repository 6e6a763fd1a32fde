"""Tests for teamloc.estimators.landmarks (Shames et al. 2011, Sec. III-V, VII)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.optimize

from teamloc.estimators import landmarks as lm
from teamloc.geometry import rot2, wrap_angle

L_PAPER = np.array([[0.0, 1.0], [0.0, -1.0]])


def _dists(T: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.norm(T[i] - T[j]) for i, j in ((0, 1), (0, 2), (1, 2))])


def _random_problem(rng: np.random.Generator, side: int = 1):
    """Random landmarks, three agents on ``side`` (canonical coordinates scaled by h)."""
    L = rng.normal(size=(2, 2)) * 3.0
    u = (L[1] - L[0]) / np.linalg.norm(L[1] - L[0])
    n = np.array([-u[1], u[0]])
    h = np.linalg.norm(L[1] - L[0]) / 2
    X = np.column_stack([side * rng.uniform(0.05, 4.0, 3), rng.uniform(-3.0, 3.0, 3)]) * h
    T = L.mean(0) + X[:, :1] * n + X[:, 1:] * (-u)
    lam, s = lm.subtended_angles(T, L)
    assert np.all(s == side)
    return T, lam, _dists(T), L, h


def _reflect_bisector(P: np.ndarray, L: np.ndarray) -> np.ndarray:
    mid = L.mean(0)
    u = (L[1] - L[0]) / np.linalg.norm(L[1] - L[0])
    return P - 2.0 * ((P - mid) @ u)[..., None] * u


# --------------------------------------------------------------------------------------------
# part 1: circle and arc
# --------------------------------------------------------------------------------------------


def test_subtended_circle_valid_arc_sees_lambda_other_arc_sees_supplement():
    rng = np.random.default_rng(0)
    for _ in range(20):
        L = rng.normal(size=(2, 2)) * 2
        lam = rng.uniform(0.05, math.pi - 0.05)
        side = int(rng.choice([-1, 1]))
        c = lm.subtended_circle(lam, L, side)
        assert np.allclose(np.linalg.norm(L - c.centre, axis=1), c.radius)
        assert math.isclose(c.radius, np.linalg.norm(L[1] - L[0]) / (2 * math.sin(lam)))
        ang = rng.uniform(-math.pi, math.pi, 50)
        pts = c.centre + c.radius * np.column_stack([np.cos(ang), np.sin(ang)])
        seen, s = lm.subtended_angles(pts, L)
        valid = c.on_valid_arc(pts)
        assert np.all(s[valid] == side) and np.all(s[~valid] == -side)
        assert np.allclose(seen[valid], lam)
        assert np.allclose(seen[~valid], math.pi - lam)
        mid = L.mean(0) + side * c.radius * np.array([-(L[1] - L[0])[1], (L[1] - L[0])[0]])
        # the arc runs counter-clockwise from arc_start to arc_end through the valid side
        span = (c.arc_end - c.arc_start) % (2 * math.pi)
        assert math.isclose(span, 2 * math.pi - 2 * lam, rel_tol=1e-9) or math.isclose(
            span, 2 * lam, rel_tol=1e-9
        )
        assert mid.shape == (2,)


def test_signed_subtended_angles_give_side():
    T = np.array([[1.0, 0.3], [-2.0, 0.1]])
    az0 = np.arctan2(L_PAPER[0, 1] - T[:, 1], L_PAPER[0, 0] - T[:, 0]) - 0.7  # heading 0.7
    az1 = np.arctan2(L_PAPER[1, 1] - T[:, 1], L_PAPER[1, 0] - T[:, 0]) - 0.7
    lam, side = lm.signed_subtended_angles(az0, az1)
    ref, ref_side = lm.subtended_angles(T, L_PAPER)
    assert np.allclose(lam, ref) and np.array_equal(side, ref_side)
    assert side.tolist() == [1.0, -1.0]  # x > 0 is left of landmark 0 -> landmark 1


# --------------------------------------------------------------------------------------------
# part 2: all solutions
# --------------------------------------------------------------------------------------------


def test_noise_free_truth_among_solutions_with_mirror_pairs_on_valid_arcs():
    rng = np.random.default_rng(1)
    counts = set()
    for k in range(300):
        side = 1 if k % 2 == 0 else -1
        T, lam, d, L, h = _random_problem(rng, side)
        r = lm.two_landmark_solutions(lam, d, L, side)
        assert r.status == "ok"
        k_sol = len(r.solutions)
        counts.add(k_sol)
        assert 1 <= k_sol <= 12 and r.solutions.shape == (k_sol, 3, 2)
        err = np.abs(r.solutions - T).max(axis=(1, 2))
        assert err.min() <= 1e-8 * h
        # every solution reproduces the measurements, on the valid side (Remark 1)
        lam_s = np.array([lm.subtended_angles(S, L)[0] for S in r.solutions])
        side_s = np.array([lm.subtended_angles(S, L)[1] for S in r.solutions])
        assert np.allclose(lam_s, lam, atol=1e-8) and np.all(side_s == side)
        assert np.allclose([_dists(S) for S in r.solutions], d, atol=1e-8 * h)
        # mirror pairs about the perpendicular bisector (Theorem 6), opposite orientations
        assert np.all(r.mirror_index >= 0)
        assert np.allclose(
            _reflect_bisector(r.solutions, L), r.solutions[r.mirror_index], atol=1e-8 * h
        )
        assert np.array_equal(r.orientation[r.mirror_index], -r.orientation)
        assert np.all(r.multiplicity >= 1) and np.all(np.isfinite(r.sensitivity))
    assert counts <= {2, 4, 6, 8, 10, 12} and {2, 4, 8} <= counts


def test_cocircular_agents_give_infinite():
    a = 0.7
    rc = math.hypot(a, 1.0)
    ang = np.array([-0.6, 0.3, 1.1])
    T = np.column_stack([a + rc * np.cos(ang), rc * np.sin(ang)])
    lam, _ = lm.subtended_angles(T, L_PAPER)
    r = lm.two_landmark_solutions(lam, _dists(T), L_PAPER)
    assert r.status == "infinite" and r.solutions.shape == (0, 3, 2)
    assert math.isclose(r.continuum_radius, rc)
    assert np.allclose(r.centres[0], [a, 0.0])
    # same circle but a triangle that does not fit it
    r = lm.two_landmark_solutions(lam, _dists(T) * 0.9, L_PAPER)
    assert r.status == "none" and "circumradius" in r.message


def _fold_configuration(T0, T1, y):
    def det(x):
        return lm.singular_geometry_determinant(np.array([T0, T1, [x, y]]), L_PAPER)

    xs = np.linspace(0.05, 12, 600)
    v = np.array([det(x) for x in xs])
    k = np.flatnonzero(np.diff(np.sign(v)))[0]
    x = scipy.optimize.brentq(det, xs[k], xs[k + 1], xtol=1e-15)
    return np.array([T0, T1, [x, y]])


def test_constructed_tangency_has_multiplicity_two():
    T = _fold_configuration(np.array([2.0, 2.5]), np.array([3.0, -1.5]), -1.0)
    lam, _ = lm.subtended_angles(T, L_PAPER)
    assert lm.jacobian_min_singular_value(T, L_PAPER) < 1e-10
    r = lm.two_landmark_solutions(lam, _dists(T), L_PAPER)
    i = int(np.argmin(np.abs(r.solutions - T).max(axis=(1, 2))))
    assert np.abs(r.solutions[i] - T).max() < 1e-9
    assert r.multiplicity[i] == 2 and r.multiplicity[r.mirror_index[i]] == 2
    assert np.isinf(r.sensitivity[i])
    # every other solution is simple and well away
    assert np.all(np.delete(r.multiplicity, [i, r.mirror_index[i]]) == 1)


def test_inconsistent_distances_give_none():
    lam = np.array([0.8, 0.9, 1.0])
    r = lm.two_landmark_solutions(lam, [1.0, 1.0, 3.0], L_PAPER)
    assert r.status == "none" and "triangle inequality" in r.message
    # a valid triangle far too large for the small circles near the landmark segment
    r = lm.two_landmark_solutions([3.0, 3.05, 3.1], [50.0, 50.0, 50.0], L_PAPER)
    assert r.status == "none" and r.solutions.shape == (0, 3, 2)


def test_agents_on_both_sides_with_signed_bearings():
    rng = np.random.default_rng(2)
    found = 0
    for _ in range(40):
        T = np.column_stack([rng.uniform(0.2, 3, 3) * [1, -1, 1], rng.uniform(-2, 2, 3)])
        lam, side = lm.subtended_angles(T, L_PAPER)
        r = lm.two_landmark_solutions(lam, _dists(T), L_PAPER, side)
        assert r.status == "ok"
        found += np.abs(r.solutions - T).max(axis=(1, 2)).min() < 1e-8
        sides = np.array([lm.subtended_angles(S, L_PAPER)[1] for S in r.solutions])
        assert np.all(sides == side)
    assert found == 40


def test_orientation_from_signed_bearings_removes_the_mirror_family():
    rng = np.random.default_rng(3)
    for _ in range(50):
        T, lam, d, L, h = _random_problem(rng)
        az = np.arctan2(*(T[1:] - T[0]).T[::-1]) - rng.uniform(-3, 3)  # unknown heading
        o = lm.orientation_from_bearings(az[0], az[1])
        full = lm.two_landmark_solutions(lam, d, L)
        r = lm.two_landmark_solutions(lam, d, L, orientation=o)
        assert len(r.solutions) * 2 == len(full.solutions)
        assert np.all(r.mirror_index == -1) and np.all(r.orientation == o)
        assert np.abs(r.solutions - T).max(axis=(1, 2)).min() <= 1e-8 * h
        mirrored = _reflect_bisector(r.solutions, L)
        gaps = np.abs(mirrored[:, None] - r.solutions[None]).max(axis=(2, 3))
        assert gaps.min() > 1e-6 * h


def test_relative_bearings_select_the_true_solution():
    rng = np.random.default_rng(4)
    for _ in range(30):
        T, lam, d, L, h = _random_problem(rng)
        heading = rng.uniform(-math.pi, math.pi, 3)
        land_az = np.stack(
            [np.arctan2(L[k, 1] - T[:, 1], L[k, 0] - T[:, 0]) - heading for k in range(2)], 1
        )
        agent_az = np.arctan2(T[None, :, 1] - T[:, None, 1], T[None, :, 0] - T[:, None, 0])
        agent_az = agent_az - heading[:, None]
        agent_az[0, 2] = np.nan  # one bearing missing
        rb = lm.relative_bearings_from_azimuths(land_az, agent_az)
        r = lm.two_landmark_solutions(lam, d, L, relative_bearings=rb, bearing_tol=1e-6)
        assert len(r.solutions) == 1 and r.bearing_residual[0] < 1e-9
        assert np.abs(r.solutions[0] - T).max() <= 1e-8 * h


def test_collinear_agents_are_merged_across_chiralities():
    T = np.array([[1.0, 0.5], [2.0, 0.0], [3.0, -0.5]])
    lam, _ = lm.subtended_angles(T, L_PAPER)
    r = lm.two_landmark_solutions(lam, _dists(T), L_PAPER)
    i = int(np.argmin(np.abs(r.solutions - T).max(axis=(1, 2))))
    assert np.abs(r.solutions[i] - T).max() < 1e-7
    assert np.all(r.multiplicity == 2)  # a collinear triangle is singular (flexible)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(subtended=[0.5, np.nan, 1.0]), "subtended must be finite"),
        (dict(subtended=[0.5, 0.0, 1.0]), "open interval"),
        (dict(subtended=[0.5, 1.0, math.pi]), "open interval"),
        (dict(subtended=[0.5, 1.0]), r"subtended must have shape \(3,\)"),
        (dict(distances=[1.0, 1.0]), r"distances must have shape \(3,\)"),
        (dict(distances=[1.0, -1.0, 1.0]), "distances must be positive"),
        (dict(distances=[1.0, np.inf, 1.0]), "distances must be finite"),
        (dict(landmarks=[[1.0, 1.0], [1.0, 1.0]]), "landmarks 0 and 1 coincide"),
        (dict(landmarks=[[0.0, 1.0]]), r"landmarks must have shape \(2, 2\)"),
        (dict(side=0), "side entries must be"),
        (dict(side=[1, 1]), "side must be"),
    ],
)
def test_bad_input_raises_value_error_naming_the_problem(kwargs, match):
    args = dict(subtended=[0.5, 0.7, 1.0], distances=[1.0, 1.2, 1.5], landmarks=L_PAPER, side=1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        lm.two_landmark_solutions(**args)


def test_triangle_on_circles_general_anchors():
    rng = np.random.default_rng(5)
    for _ in range(100):
        shape = rng.normal(size=(3, 2))
        anchors = rng.normal(size=(3, 2)) * 2
        theta, q = rng.uniform(-math.pi, math.pi), rng.normal(size=2)
        T = q + shape @ rot2(theta).T
        sol = lm.triangle_on_circles(anchors, np.linalg.norm(T - anchors, axis=1), shape)
        assert len(sol.points) <= 6 and sol.degree <= 6
        err = np.abs(sol.points - T).max(axis=(1, 2))
        i = int(np.argmin(err))
        assert err[i] < 1e-8
        assert abs(wrap_angle(sol.poses[i, 2] - theta)) < 1e-8
        assert np.allclose(sol.poses[i, :2], q, atol=1e-8)


# --------------------------------------------------------------------------------------------
# part 5: sensitivity
# --------------------------------------------------------------------------------------------


def test_jacobian_matches_finite_differences_and_paper_eq_12_13():
    P = np.array([[1.0, 0.5], [2.0, -1.3], [0.3, 2.0]])
    J = lm.measurement_jacobian(P, L_PAPER)

    def F(z):
        Q = z.reshape(3, 2)
        return np.concatenate([lm.subtended_angles(Q, L_PAPER)[0], _dists(Q) ** 2])

    z = P.ravel()
    Jn = np.array([(F(z + 1e-6 * e) - F(z - 1e-6 * e)) / 2e-6 for e in np.eye(6)]).T
    assert np.allclose(J, Jn, atol=1e-6)
    # eq. (12)-(13): dg/dx, dg/dy of g = cos(lambda) in the paper's frame, rows -csc(l) dg
    for i, (x, y) in enumerate(P):
        den = ((x * x + (y + 1) ** 2) * (x * x + (y - 1) ** 2)) ** 1.5
        gx, gy = 4 * x * (x * x - y * y + 1) / den, 8 * x * x * y / den
        lam = lm.subtended_angles(P[i : i + 1], L_PAPER)[0][0]
        assert np.allclose(J[i, 2 * i : 2 * i + 2], -np.array([gx, gy]) / math.sin(lam))


def test_singular_geometry_determinant_vanishes_with_the_jacobian():
    rng = np.random.default_rng(6)
    for _ in range(20):
        P = np.column_stack([rng.uniform(0.2, 4, 3), rng.uniform(-3, 3, 3)])
        assert lm.singular_geometry_determinant(P, L_PAPER) != 0
        assert lm.jacobian_min_singular_value(P, L_PAPER) > 1e-8
    T = _fold_configuration(np.array([2.0, 2.5]), np.array([3.0, -1.5]), 2.0)
    assert abs(lm.singular_geometry_determinant(T, L_PAPER)) < 1e-12
    assert lm.jacobian_min_singular_value(T, L_PAPER) < 1e-10
    # equal angles (agents co-circular with the landmarks) are singular (Sec. VII)
    ang = np.array([-0.5, 0.4, 1.2])
    C = np.column_stack([0.5 + math.hypot(0.5, 1) * np.cos(ang), math.hypot(0.5, 1) * np.sin(ang)])
    assert lm.jacobian_min_singular_value(C, L_PAPER) < 1e-10


def test_sensitivity_map_and_the_papers_fig9_configuration():
    L = np.array([[0.0, 10.0], [0.0, -10.0]])
    xs, ys = np.linspace(5, 100, 12), np.linspace(-50, 50, 9)
    fixed = np.array([[20.0, 30.0], [40.0, -25.0], [0.0, 0.0]])
    M = lm.sensitivity_map(L, fixed, xs, ys)
    assert M.shape == (9, 12) and np.all(M[np.isfinite(M)] >= 0)
    ref = lm.jacobian_min_singular_value(np.array([fixed[0], fixed[1], [xs[3], ys[2]]]), L)
    assert math.isclose(M[2, 3], ref, rel_tol=1e-9)
    # As printed, Fig. 9 puts T1 = (20, 30) and T2 = (40, -30): antipodal on one circle
    # through the landmarks, so J_F is singular for every T3 (see the experiment's notes).
    paper = np.array([[20.0, 30.0], [40.0, -30.0], [0.0, 0.0]])
    assert np.nanmax(lm.sensitivity_map(L, paper, xs, ys)) < 1e-9


def test_predicted_position_rms_matches_monte_carlo():
    rng = np.random.default_rng(7)
    T = np.array([[1.5, 1.0], [2.5, -0.5], [1.0, -1.5]])
    lam, _ = lm.subtended_angles(T, L_PAPER)
    d = _dists(T)
    sa, sd = 1e-4, 1e-4
    pred = lm.predicted_position_rms(T, L_PAPER, sa, sd)
    err = []
    for _ in range(200):
        r = lm.two_landmark_solutions(
            lam + sa * rng.normal(size=3), d + sd * rng.normal(size=3), L_PAPER
        )
        err.append(np.sum((r.solutions - T) ** 2, axis=(1, 2)).min())
    assert 0.8 < math.sqrt(np.mean(err)) / pred < 1.2


# --------------------------------------------------------------------------------------------
# part 4: formations
# --------------------------------------------------------------------------------------------


def _formation_measurements(P, L, pairs, rng=None, sa=0.0, sd=0.0):
    ang = []
    for i, p in enumerate(P):
        for j, k in pairs:
            a, b = L[j] - p, L[k] - p
            th = math.atan2(a[0] * b[1] - a[1] * b[0], a @ b)
            ang.append((i, j, k, th + (sa * rng.normal() if sa else 0.0)))
    E = np.array(list(itertools.combinations(range(len(P)), 2)))
    D = np.linalg.norm(P[E[:, 0]] - P[E[:, 1]], axis=1)
    if sd:
        D = D + sd * rng.normal(size=len(D))
    return np.array(ang), E, D


def test_theorem6_extra_angle_agent_leaves_the_mirror_pair():
    rng = np.random.default_rng(8)
    P = np.column_stack([rng.uniform(0.3, 3, 4), rng.uniform(-2, 2, 4)])
    ang, E, D = _formation_measurements(P, L_PAPER, [(0, 1)])
    r = lm.localize_formation(L_PAPER, ang, E, D)
    exact = r.solutions[r.costs < 1e-20]
    assert r.status == "ok" and r.ambiguous and len(exact) == 2
    assert min(np.abs(S - P).max() for S in exact) < 1e-9
    assert np.allclose(_reflect_bisector(exact[0], L_PAPER), exact[1], atol=1e-9)
    o = int(np.sign(np.cross(np.r_[P[1] - P[0], 0], np.r_[P[2] - P[0], 0])[2]))
    r = lm.localize_formation(L_PAPER, ang, E, D, orientation=o)
    assert not r.ambiguous and np.abs(r.positions - P).max() < 1e-9


def test_theorem5_solutions_of_the_triangle_extend_to_the_formation():
    rng = np.random.default_rng(9)
    P = np.column_stack([rng.uniform(0.3, 3, 4), rng.uniform(-2, 2, 4)])
    ang, E, D = _formation_measurements(P, L_PAPER, [(0, 1)])
    ang = ang[ang[:, 0] < 3]  # agent 3 measures distances only
    r = lm.localize_formation(L_PAPER, ang, E, D)
    lam, _ = lm.subtended_angles(P[:3], L_PAPER)
    tri = lm.two_landmark_solutions(lam, _dists(P[:3]), L_PAPER)
    exact = r.solutions[r.costs < 1e-20]
    assert len(exact) == len(tri.solutions) <= 12 and r.ambiguous
    assert min(np.abs(S - P).max() for S in exact) < 1e-9


def test_extra_landmark_gives_a_unique_solution_and_noise_is_handled():
    L3 = np.array([[0.0, 1.0], [0.0, -1.0], [-1.5, 0.3]])
    P = np.array([[5.0, -3.0], [2.0, 1.0], [1.0, 4.0]])
    pairs = [(0, 1), (0, 2), (1, 2)]
    ang, E, D = _formation_measurements(P, L3, pairs)
    r = lm.localize_formation(L3, ang, E, D)
    assert r.status == "ok" and not r.ambiguous and np.abs(r.positions - P).max() < 1e-9
    rng = np.random.default_rng(10)
    for cost in ("paper", "ml"):
        ang, E, D = _formation_measurements(P, L3, pairs, rng, sa=0.005, sd=0.01)
        r = lm.localize_formation(L3, ang, E, D, cost=cost, sigma_angle=0.005, sigma_distance=0.01)
        assert r.valid and np.abs(r.positions - P).max() < 0.3
        # no refinement from the truth finds a lower minimum than the reported one
        pr = lm._parse_formation(L3, ang, E, D, None)

        def res(x, pr=pr, cost=cost):
            return lm._residuals(pr, x, cost, 0.005, 0.01)[0]

        local = scipy.optimize.least_squares(res, P.ravel(), method="lm").fun
        assert r.cost <= np.sum(local**2) * (1 + 1e-9) + 1e-15
        assert r.residual > 0 and r.angle_rms > 0 and r.distance_rms > 0


@pytest.mark.parametrize("seed", [8, 9])
def test_merging_seeds_keeps_every_distinct_minimum(seed):
    # Theorems 5 and 6's exact solution sets (2 and up to 12 formations) are found whether
    # near seeds are merged or not: distinct minima lie far apart, seeds in one basin close.
    rng = np.random.default_rng(seed)
    P = np.column_stack([rng.uniform(0.3, 3, 4), rng.uniform(-2, 2, 4)])
    ang, E, D = _formation_measurements(P, L_PAPER, [(0, 1)])
    if seed == 9:
        ang = ang[ang[:, 0] < 3]
    full = lm.localize_formation(L_PAPER, ang, E, D)
    merged = lm.localize_formation(L_PAPER, ang, E, D, merge_seeds=0.02)
    exact = full.solutions[full.costs < 1e-20]
    exact_m = merged.solutions[merged.costs < 1e-20]
    assert len(exact_m) == len(exact) >= 2 and merged.ambiguous
    for S in exact:
        assert min(np.abs(S - T).max() for T in exact_m) < 1e-9
    assert merged.n_seeds <= full.n_seeds


def test_merging_seeds_on_a_large_noisy_formation_finds_the_same_minimum():
    L4 = np.array([[0.0, 2.9], [0.0, -2.9], [2.9, 0.0], [-2.9, 0.0]])
    rng = np.random.default_rng(11)
    P = rng.uniform(-2.5, 2.5, (16, 2))
    ang, E, D = _formation_measurements(P, L4, [(0, 1), (0, 2), (1, 3)], rng, sa=0.005, sd=0.01)
    kw = dict(cost="ml", sigma_angle=0.005, sigma_distance=0.01)
    full = lm.localize_formation(L4, ang, E, D, **kw)
    merged = lm.localize_formation(L4, ang, E, D, merge_seeds=0.02, **kw)
    assert merged.status == full.status == "ok"
    assert np.abs(merged.positions - full.positions).max() < 1e-6
    assert merged.cost == pytest.approx(full.cost, rel=1e-9)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_merge_seeds_must_be_a_finite_fraction(bad):
    P = np.array([[5.0, -3.0], [2.0, 1.0], [1.0, 4.0]])
    L3 = np.array([[0.0, 1.0], [0.0, -1.0], [-1.5, 0.3]])
    ang, E, D = _formation_measurements(P, L3, [(0, 1), (0, 2), (1, 2)])
    with pytest.raises(ValueError, match="merge_seeds"):
        lm.localize_formation(L3, ang, E, D, merge_seeds=bad)


def test_localize_formation_accepts_a_pair_ranged_from_both_ends():
    """Edges are range measurements: (0, 1) and (1, 0) are two readings of one pair."""
    L3 = np.array([[0.0, 1.0], [0.0, -1.0], [-1.5, 0.3]])
    P = np.array([[5.0, -3.0], [2.0, 1.0], [1.0, 4.0]])
    ang, E, D = _formation_measurements(P, L3, [(0, 1), (0, 2), (1, 2)])
    E2, D2 = np.vstack([E, E[:1, ::-1]]), np.r_[D, D[:1]]
    r = lm.localize_formation(L3, ang, E2, D2)
    assert r.status == "ok" and not r.ambiguous and np.abs(r.positions - P).max() < 1e-9


def test_localize_formation_bad_input():
    ang = np.array([[0, 0, 1, 0.5]])
    with pytest.raises(ValueError, match="one entry per edge"):
        lm.localize_formation(L_PAPER, ang, [[0, 1]], [1.0, 2.0])
    with pytest.raises(ValueError, match="0 < \\|angle\\| < pi"):
        lm.localize_formation(L_PAPER, [[0, 0, 1, 0.0]], [[0, 1]], [1.0])
    with pytest.raises(ValueError, match="reference landmark 2 but only 2"):
        lm.localize_formation(L_PAPER, [[0, 0, 2, 0.5]], [[0, 1]], [1.0])
    with pytest.raises(ValueError, match="cost must be"):
        lm.localize_formation(L_PAPER, ang, [[0, 1]], [1.0], cost="sos")
    with pytest.raises(ValueError, match="edges must join two distinct nodes"):
        lm.localize_formation(L_PAPER, ang, [[1, 1]], [1.0])
    with pytest.raises(ValueError, match=r"edges must hold node indices in \[0, 2\)"):
        lm.localize_formation(L_PAPER, ang, [[0, 2]], [1.0], n_agents=2)
    with pytest.raises(ValueError, match=r"angles must hold agent indices in \[0, 1\)"):
        lm.localize_formation(L_PAPER, [[1, 0, 1, 0.5]], [], [], n_agents=1)
    r = lm.localize_formation(L_PAPER, ang, [[0, 1]], [1.0])
    assert r.status in ("none", "underdetermined") and np.all(np.isnan(r.positions))


# --------------------------------------------------------------------------------------------
# part 6: temporal disambiguation
# --------------------------------------------------------------------------------------------


def _fold_path():
    T0, T1 = np.array([2.0, 2.5]), np.array([3.0, -1.5])
    xc = _fold_configuration(T0, T1, -1.0)[2, 0]
    truth, sets, mults = [], [], []
    for x in np.linspace(xc - 0.3, xc + 0.3, 61):
        T = np.array([T0, T1, [x, -1.0]])
        lam, _ = lm.subtended_angles(T, L_PAPER)
        r = lm.two_landmark_solutions(lam, _dists(T), L_PAPER)
        truth.append(T)
        sets.append(r.solutions)
        mults.append(r.multiplicity)
    return np.array(truth), sets, mults


def test_tracking_follows_the_true_branch_through_a_double_solution():
    truth, sets, mults = _fold_path()
    tr = lm.track_branches(sets, sigma=0.02, multiplicities=mults, initial=truth[0])
    assert np.abs(tr.estimate - truth).max() < 1e-9
    assert 30 in tr.merges and np.all(tr.n_branches >= 1)


def test_tracking_recovers_a_unique_branch_from_odometry():
    start = np.array([[2.0, 2.5], [3.0, -1.5], [1.5, -0.5]])
    vel = np.array([[0.01, 0.02], [-0.01, 0.015], [0.02, -0.01]])
    truth = start + np.arange(40)[:, None, None] * vel
    sets = []
    for T in truth:
        lam, _ = lm.subtended_angles(T, L_PAPER)
        sets.append(lm.two_landmark_solutions(lam, _dists(T), L_PAPER).solutions)
    steps = np.linalg.norm(np.diff(truth, axis=0), axis=-1)
    # heading-free step lengths cannot separate the mirror family (reflection keeps them)
    tr = lm.track_branches(sets, sigma=1e-3, step_lengths=steps)
    assert tr.n_branches[0] == len(sets[0]) and tr.n_branches[-1] == 2
    # world-frame displacements (odometry with a known heading) single out the truth
    tr = lm.track_branches(sets, sigma=1e-3, displacements=np.diff(truth, axis=0))
    assert tr.n_branches[-1] == 1 and tr.recovered and tr.recovered[0] <= 3
    assert np.abs(tr.estimate - truth).max() < 1e-9


def _moving_sets(T=40):
    start = np.array([[2.0, 2.5], [3.0, -1.5], [1.5, -0.5]])
    vel = np.array([[0.01, 0.02], [-0.01, 0.015], [0.02, -0.01]])
    truth = start + np.arange(T)[:, None, None] * vel
    sets = []
    for T_ in truth:
        lam, _ = lm.subtended_angles(T_, L_PAPER)
        sets.append(lm.two_landmark_solutions(lam, _dists(T_), L_PAPER).solutions)
    return truth, sets


def test_tracking_coasts_through_empty_sets_with_the_odometry_of_the_gap():
    truth, sets = _moving_sets()
    empty = [12, 13, 14, 15]
    for t in empty:
        sets[t] = np.zeros((0, 3, 2))
    tr = lm.track_branches(sets, sigma=1e-3, displacements=np.diff(truth, axis=0))
    assert tr.gaps == empty and tr.lost == []
    assert np.all(np.isnan(tr.estimate[empty])) and np.all(tr.branch_index[empty] == -1)
    have = np.setdiff1d(np.arange(len(truth)), empty)
    assert np.abs(tr.estimate[have] - truth[have]).max() < 1e-9
    assert tr.n_branches[-1] == 1 and np.all(tr.n_branches[empty] == tr.n_branches[11])


def test_tracking_gate_grows_over_a_gap():
    # Continuity only, 2.2 cm per step per coordinate at most: a one-step gate of 3 sigma with
    # sigma = 1 cm passes each step, but a 4-step jump only with the random-walk growth.
    truth, sets = _moving_sets()
    gap = [20, 21, 22]
    for t in gap:
        sets[t] = np.zeros((0, 3, 2))
    tr = lm.track_branches(sets, sigma=0.01, initial=truth[0], gate=9.0 * 6)
    assert tr.lost == [] and tr.gaps == gap
    have = np.setdiff1d(np.arange(len(truth)), gap)
    assert np.abs(tr.estimate[have] - truth[have]).max() < 1e-9


def test_tracking_keeps_the_segment_before_a_loss():
    truth, sets = _moving_sets()
    jump = np.array([0.5, 0.0])  # the team is carried 0.5 m at step 25: no gate holds
    truth[25:] += jump
    for t in range(25, len(truth)):
        lam, _ = lm.subtended_angles(truth[t], L_PAPER)
        sets[t] = lm.two_landmark_solutions(lam, _dists(truth[t]), L_PAPER).solutions
    disp = np.diff(truth, axis=0)
    disp[24] -= jump  # the odometry did not see the jump
    tr = lm.track_branches(sets, sigma=1e-3, displacements=disp)
    assert tr.lost == [25] and np.all(tr.branch_index >= 0)
    # before the loss: the branch singled out by odometry up to step 24 (the truth)
    assert np.abs(tr.estimate[:25] - truth[:25]).max() < 1e-9
    assert np.abs(tr.estimate[-1] - truth[-1]).max() < 1e-9


def test_tracking_per_agent_sigma_keeps_a_noisy_agent_in_the_gate():
    truth, sets = _moving_sets(30)
    rng = np.random.default_rng(4)
    noisy = [
        s + np.array([0.0, 0.0, 1.0])[None, :, None] * rng.normal(0, 0.02, (len(s), 3, 2))
        for s in sets
    ]  # agent 2's fixes are 2 cm off, the others exact
    disp = np.diff(truth, axis=0)
    tight = lm.track_branches(noisy, sigma=1e-3, displacements=disp, initial=truth[0])
    assert tight.lost  # one sigma for all: agent 2 leaves the gate
    per_agent = np.array([1e-3, 1e-3, 0.03])
    tr = lm.track_branches(noisy, sigma=per_agent, displacements=disp, initial=truth[0])
    assert tr.lost == [] and tr.n_branches[-1] == 1
    assert np.abs(tr.estimate[:, :2] - truth[:, :2]).max() < 1e-9
    # a full (T-1, n) array of one value is the scalar
    same = lm.track_branches(
        noisy, sigma=np.full((29, 3), 0.03), displacements=disp, initial=truth[0]
    )
    ref = lm.track_branches(noisy, sigma=0.03, displacements=disp, initial=truth[0])
    np.testing.assert_array_equal(same.branch_index, ref.branch_index)
    np.testing.assert_allclose(same.cost, ref.cost, rtol=1e-12)


def test_tracking_bad_input():
    with pytest.raises(ValueError, match="sigma must be positive"):
        lm.track_branches([np.zeros((1, 3, 2))], sigma=0.0)
    with pytest.raises(ValueError, match="sigma must be a scalar or broadcast"):
        lm.track_branches([np.zeros((1, 3, 2))] * 3, sigma=np.ones((3, 3)))
    with pytest.raises(ValueError, match="displacements must have shape"):
        lm.track_branches([np.zeros((1, 3, 2))] * 2, sigma=1.0, displacements=np.zeros((2, 3, 2)))


def test_ml_residuals_at_a_landmark_are_infinite_not_an_exception():
    # A seed may land on a landmark: the solver must see inf residuals (and step away).
    pr = lm._parse_formation(L_PAPER, [[0, 0, 1, 0.5], [1, 0, 1, 0.6]], [[0, 1]], [1.0], None)
    x = np.concatenate([L_PAPER[0], [3.0, 1.0]])
    r, J = lm._residuals(pr, x, "ml", 0.01, 0.01)
    assert not np.all(np.isfinite(r)) or not np.all(np.isfinite(J))
    r, J = lm._residuals(pr, x + 0.1, "ml", 0.01, 0.01)
    assert np.all(np.isfinite(r)) and np.all(np.isfinite(J))


# --------------------------------------------------------------------------------------------
# reliability: numeric settings and indices fail fast, with one line naming the argument
# --------------------------------------------------------------------------------------------

# Three agents with four exact solutions (two mirror pairs) from the paper's two landmarks.
P_FOUR = np.array([[1.4, -0.5], [0.4, -2.3], [2.8, 0.9]])
L3 = np.array([[0.0, 1.0], [0.0, -1.0], [-1.5, 0.3]])
P3 = np.array([[5.0, -3.0], [2.0, 1.0], [1.0, 4.0]])


def _four_solution_data():
    lam, side = lm.subtended_angles(P_FOUR, L_PAPER)
    return lam, _dists(P_FOUR), L_PAPER, side


def test_negative_root_tol_raises_instead_of_reporting_no_solution():
    lam, d, L, side = _four_solution_data()
    assert len(lm.two_landmark_solutions(lam, d, L, side).solutions) == 4
    # formerly status "none": no root passed the test |imag| <= -1
    with pytest.raises(ValueError, match=r"^root_tol: must be a finite number > 0, got -1$"):
        lm.two_landmark_solutions(lam, d, L, side, root_tol=-1)


def test_nan_tol_sigma_inf_and_no_seeds_are_rejected():
    lam, d, L, side = _four_solution_data()
    with pytest.raises(ValueError, match=r"^tol: must be a finite number >= 0, got nan$"):
        lm.two_landmark_solutions(lam, d, L, side, tol=math.nan)
    ang, E, D = _formation_measurements(P3, L3, [(0, 1), (0, 2), (1, 2)])
    for seeds in (0, -3):
        with pytest.raises(ValueError, match=rf"^max_seeds: must be an integer >= 1, got {seeds}"):
            lm.localize_formation(L3, ang, E, D, max_seeds=seeds)
    with pytest.raises(ValueError, match=r"^sigma_angle: must be a finite number > 0, got inf"):
        lm.localize_formation(L3, ang, E, D, cost="ml", sigma_angle=math.inf)
    with pytest.raises(ValueError, match=r"^sigma_angle: must be a finite number > 0, got inf"):
        lm.predicted_position_rms(P3, L_PAPER, math.inf, 0.01)


@pytest.mark.parametrize("bad", [math.inf, 1e20, -1e20, 2.0**63])
def test_huge_or_infinite_edge_indices_name_edges_without_a_cast_warning(bad, recwarn):
    ang, E, D = _formation_measurements(P3, L3, [(0, 1), (0, 2), (1, 2)])
    edges = E.astype(float)
    edges[2, 1] = bad
    with pytest.raises(ValueError, match=r"^edges must hold"):
        lm.localize_formation(L3, ang, edges, D)
    with pytest.raises(ValueError, match=r"^edges must hold"):
        lm.localize_formation(L3, ang, edges, D, n_agents=3)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_string_edges_and_angle_indices_fail_with_value_errors_naming_them(recwarn):
    ang, E, D = _formation_measurements(P3, L3, [(0, 1), (0, 2), (1, 2)])
    with pytest.raises(ValueError, match=r"^edges must hold integer node indices"):
        lm.localize_formation(L3, ang, E.astype(str), D)
    with pytest.raises(ValueError, match=r"^edges must hold integer node indices"):
        lm.localize_formation(L3, ang, [["a", "b"], ["a", "c"], ["b", "c"]], D)
    with pytest.raises(ValueError, match=r"^edges must have shape \(m, 2\)"):
        lm.localize_formation(L3, ang, [[0, 1], [0, 2], [1]], D)
    big = ang.copy()
    big[0, 0] = 1e20  # an agent index that int64 cannot hold
    with pytest.raises(
        ValueError, match=r"^angles must hold agent indices in \[0, 3\), got 1e\+20"
    ):
        lm.localize_formation(L3, big, E, D, n_agents=3)
    big[0, 0], big[0, 2] = 0, 1e20
    with pytest.raises(ValueError, match=r"^angles reference landmark 1e\+20 but only 3"):
        lm.localize_formation(L3, big, E, D)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_without_n_agents_an_index_beyond_the_measurements_is_an_error():
    """The largest index sets the team size; one past every measurement is a mistake (and
    formerly allocated per agent: 1e15 would exhaust memory)."""
    ang, E, D = _formation_measurements(P3, L3, [(0, 1), (0, 2), (1, 2)])
    far = E.copy()
    far[2, 1] = 1000
    with pytest.raises(ValueError, match=r"^edges must hold agent indices in \[0, 15\) when"):
        lm.localize_formation(L3, ang, far, D)
    far[2, 1] = 10**15
    with pytest.raises(ValueError, match=r"^edges must hold agent indices"):
        lm.localize_formation(L3, ang, far, D)
    hi = ang.copy()
    hi[-1, 0] = 1000
    with pytest.raises(ValueError, match=r"^angles must hold agent indices in \[0, 15\) when"):
        lm.localize_formation(L3, hi, E, D)
    # with the count given the index is checked against it
    with pytest.raises(ValueError, match=r"^edges must hold node indices in \[0, 3\)"):
        lm.localize_formation(L3, ang, far, D, n_agents=3)


def test_azimuth_inputs_must_be_finite():
    with pytest.raises(ValueError, match=r"^landmark_azimuths: must be finite"):
        lm.relative_bearings_from_azimuths(np.full((3, 2), np.nan), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"^agent_azimuths: must be finite or NaN"):
        lm.relative_bearings_from_azimuths(np.zeros((3, 2)), np.full((3, 3), np.inf))


def _landmark_calls():
    """(function, parameter, call with that parameter set, bad values) for every numeric
    setting of the module's public functions; negatives only where they are meaningless."""
    lam, d, L, side = _four_solution_data()
    ang, E, D = _formation_measurements(P3, L3, [(0, 1), (0, 2), (1, 2)])
    S = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    anchors = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
    radii = np.array([1.0, 2.5, 2.2])
    circle = lm.subtended_circle(np.pi / 2, L_PAPER)
    sets = [np.zeros((2, 1, 2)), np.ones((2, 1, 2))]
    signed = (math.nan, math.inf, -math.inf)
    unsigned = (math.nan, math.inf, -1.0)
    return [
        ("two_landmark_solutions", "bearing_tol", unsigned,
         lambda v: lm.two_landmark_solutions(lam, d, L, side, bearing_tol=v)),
        ("two_landmark_solutions", "root_tol", unsigned,
         lambda v: lm.two_landmark_solutions(lam, d, L, side, root_tol=v)),
        ("two_landmark_solutions", "tol", unsigned,
         lambda v: lm.two_landmark_solutions(lam, d, L, side, tol=v)),
        ("triangle_on_circles", "root_tol", unsigned,
         lambda v: lm.triangle_on_circles(anchors, radii, S, root_tol=v)),
        ("triangle_on_circles", "alpha0", signed,
         lambda v: lm.triangle_on_circles(anchors, radii, S, alpha0=v)),
        ("SubtendedCircle.on_valid_arc", "tol", unsigned,
         lambda v: circle.on_valid_arc([[1.0, 0.0]], tol=v)),
        ("orientation_from_bearings", "azimuth_0to1", signed,
         lambda v: lm.orientation_from_bearings(v, 0.5)),
        ("orientation_from_bearings", "azimuth_0to2", signed,
         lambda v: lm.orientation_from_bearings(0.0, v)),
        ("predicted_position_rms", "sigma_angle", unsigned,
         lambda v: lm.predicted_position_rms(P3, L_PAPER, v, 0.01)),
        ("predicted_position_rms", "sigma_distance", unsigned,
         lambda v: lm.predicted_position_rms(P3, L_PAPER, 0.01, v)),
        ("sensitivity_map", "moving", unsigned,
         lambda v: lm.sensitivity_map(L_PAPER, P3, [1.0], [0.0], moving=v)),
        *[
            ("localize_formation", name, unsigned,
             lambda v, name=name: lm.localize_formation(L3, ang, E, D, **{name: v}))
            for name in (
                "sigma_angle", "sigma_distance", "max_seeds", "tie_rtol", "tie_atol", "n_agents"
            )
        ],
        *[
            ("track_branches", name, unsigned,
             lambda v, name=name: lm.track_branches(sets, sigma=0.2, **{name: v}))
            for name in ("gate", "prune", "max_branches")
        ],
    ]  # fmt: skip


LANDMARK_CASES = [
    pytest.param(call, name, bad, id=f"{fn}-{name}-{bad}")
    for fn, name, bads, call in _landmark_calls()
    for bad in bads
]


@pytest.mark.parametrize(("call", "name", "bad"), LANDMARK_CASES)
def test_every_numeric_setting_rejects_nan_inf_and_negatives(call, name, bad):
    with pytest.raises(ValueError, match=rf"^{name}: must be ") as info:
        call(bad)
    assert "\n" not in str(info.value)


def test_every_numeric_setting_accepts_its_default_range():
    """The same calls with valid values run (so the cases above test the setting alone)."""
    good = {"moving": 2, "max_seeds": 4, "max_branches": 2, "n_agents": 3, "azimuth_0to1": 0.0}
    for _fn, name, _bads, call in _landmark_calls():
        call(good.get(name, 0.5))
