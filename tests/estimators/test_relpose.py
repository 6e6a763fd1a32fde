"""Tests for teamloc.estimators.relpose (Shames et al. 2011, Sec. VI, VIII-B)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize

from teamloc.estimators import relpose as rp
from teamloc.geometry import wrap_angle


def _R(phi: float) -> np.ndarray:
    return np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])


def _instance(rng, n, sd=0.0):
    """A and B random walks; B's start pose (p, phi) in A's frame; ranges with noise sd."""
    a = np.cumsum(np.vstack([[0, 0], rng.normal(size=(n - 1, 2)) * 0.4]), 0)
    b = np.cumsum(np.vstack([[0, 0], rng.normal(size=(n - 1, 2)) * 0.4]), 0)
    p, phi = rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi)
    d = np.linalg.norm(a - p - b @ _R(phi).T, axis=1)
    return a, b, np.abs(d + sd * rng.normal(size=n)), p, phi


def test_convention_counter_clockwise_and_b_in_a():
    b = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 2.0], [-1.0, 1.5]])
    a = np.array([[0.0, 0.0], [0.5, 0.2], [1.0, -0.3], [1.2, 0.8], [0.4, 1.5]])
    p, phi = np.array([2.0, 1.0]), math.pi / 2  # B's x axis points along A's y axis
    b_in_a = p + b @ _R(phi).T
    assert np.allclose(b_in_a[1], [2.0, 2.0])
    r = rp.relative_pose_from_ranges(a, b, np.linalg.norm(a - b_in_a, axis=1))
    assert np.allclose(r.p, p, atol=1e-9) and math.isclose(r.phi, phi, abs_tol=1e-9)


@pytest.mark.parametrize("use_sigma", [False, True])
def test_exact_for_n_at_least_4_without_noise(use_sigma):
    rng = np.random.default_rng(0)
    for _ in range(60):
        n = int(rng.integers(4, 21))
        a, b, d, p, phi = _instance(rng, n)
        # (a tiny sigma: with n = 4 another pose may fit the ranges to a millimetre, which the
        # ML ambiguity test rightly reports at sigma = 1 mm)
        r = rp.relative_pose_from_ranges(a, b, d, sigma=1e-6 if use_sigma else None)
        assert np.abs(r.p - p).max() < 1e-8 and abs(wrap_angle(r.phi - phi)) < 1e-8
        assert not r.ambiguous and r.cost < 1e-12 and r.range_rms < 1e-8
        assert r.objective == ("ml" if use_sigma else "paper")


def test_minimal_case_n3_truth_among_all_solutions():
    rng = np.random.default_rng(1)
    counts = set()
    for _ in range(100):
        a, b, d, p, phi = _instance(rng, 3)
        r = rp.relative_pose_from_ranges(a, b, d, all_solutions=True)
        k = len(r.solutions)
        counts.add(k)
        assert 1 <= k <= 6 and r.ambiguous == (k > 1)
        err = np.abs(r.solutions[:, :2] - p).max(1) + np.abs(wrap_angle(r.solutions[:, 2] - phi))
        assert err.min() < 1e-8
        for q in r.solutions:
            assert rp.relpose_cost(a, b, d, q[:2], q[2]) < 1e-14
    assert max(counts) >= 2


def test_straight_line_motion_is_ambiguous():
    p, phi = np.array([1.5, -0.7]), 0.8
    # irregular speeds: two exact solutions, the truth and B's path reflected in A's line
    s_a = np.array([0, 0.3, 0.5, 1.1, 1.6, 2.0, 2.6, 3.0])
    s_b = np.array([0, 0.5, 0.7, 0.9, 1.5, 2.2, 2.3, 3.1])
    a = np.column_stack([s_a, 0 * s_a])
    b_world = np.column_stack([0.5 + 0.3 * s_b, 2.0 + 0.6 * s_b])
    b = (b_world - p) @ _R(phi)
    d = np.linalg.norm(a - b_world, axis=1)
    r = rp.relative_pose_from_ranges(a, b, d, all_solutions=True)
    assert r.ambiguous
    exact = r.solutions[r.solution_costs < 1e-20]
    assert len(exact) == 2
    assert np.min(np.abs(exact - np.r_[p, phi]).max(1)) < 1e-9
    other = exact[np.argmax(np.abs(exact - np.r_[p, phi]).max(1))]
    assert np.allclose(other[:2] + b @ _R(other[2]).T, b_world * [1, -1], atol=1e-9)
    assert rp.relative_pose_from_ranges(a, b, d + 0.01, sigma=0.01).ambiguous
    assert rp.linear_relative_pose(a, b, d).ambiguous
    # constant speeds (ranges quadratic in time): four exact solutions, not the paper's two
    t = np.linspace(0, 3, 8)
    a = np.column_stack([t, 0 * t])
    b_world = np.column_stack([0.5 + 0.3 * t, 2.0 + 0.6 * t])
    b = (b_world - p) @ _R(phi)
    d = np.linalg.norm(a - b_world, axis=1)
    r = rp.relative_pose_from_ranges(a, b, d, all_solutions=True)
    exact = r.solutions[r.solution_costs < 1e-20]
    assert r.ambiguous and len(exact) == 4
    assert np.min(np.abs(exact - np.r_[p, phi]).max(1)) < 1e-9


def test_equal_displacements_and_standing_still_are_ambiguous():
    rng = np.random.default_rng(2)
    p, phi = np.array([1.5, -0.7]), 0.8
    a = np.cumsum(np.vstack([[0, 0], rng.normal(size=(7, 2)) * 0.5]), 0)
    b_world = a + np.array([1.0, 0.5])  # the same world displacements (Fig. 3(b))
    b = (b_world - p) @ _R(phi)
    assert rp.relative_pose_from_ranges(a, b, np.linalg.norm(a - b_world, axis=1)).ambiguous
    still = np.zeros((8, 2))
    assert rp.relative_pose_from_ranges(a, still, np.linalg.norm(a - p, axis=1)).ambiguous


def _dense_reference(a, b, d, sigma):
    """Brute force: a 360 x 40 x 40 grid over (phi, p) around the data, then Nelder-Mead and
    BFGS from the best cells of distinct headings."""
    phis = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    span = np.abs(a).max() + np.abs(b).max() + d.max() + 1.0
    g = np.linspace(-span, span, 40)
    PP = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    c, s = np.cos(phis), np.sin(phis)
    rb = np.stack([c[:, None] * b[:, 0] - s[:, None] * b[:, 1],
                   s[:, None] * b[:, 0] + c[:, None] * b[:, 1]], -1)  # fmt: skip
    f = np.empty((len(phis), len(PP)))
    for k in range(0, len(phis), 40):
        e = a[None, None] - PP[None, :, None] - rb[k : k + 40, None]
        r = np.sqrt(np.sum(e * e, -1))
        f[k : k + 40] = (
            np.sum((r * r - d * d) ** 2, -1)
            if sigma is None
            else np.sum(((r - d) / sigma) ** 2, -1)
        )
    j = np.argmin(f, 1)
    best = np.argsort(f[np.arange(len(phis)), j])[:8]

    def fun(y):
        return rp.relpose_cost(a, b, d, y[:2], y[2], sigma)

    vals = []
    for k in best:
        opts = dict(xatol=1e-10, fatol=1e-14, maxiter=3000)
        r1 = scipy.optimize.minimize(fun, [*PP[j[k]], phis[k]], method="Nelder-Mead", options=opts)
        r2 = scipy.optimize.minimize(fun, r1.x, method="BFGS", options=dict(gtol=1e-12))
        vals.append(min(r1.fun, r2.fun))
    return min(vals)


@pytest.mark.parametrize("use_sigma", [False, True])
def test_global_minimum_beats_a_dense_reference_search(use_sigma):
    rng = np.random.default_rng(3)
    for k in range(3):
        sd = (0.05, 0.3)[k % 2]
        a, b, d, _, _ = _instance(rng, int(rng.integers(4, 9)), sd)
        sigma = sd if use_sigma else None
        r = rp.relative_pose_from_ranges(a, b, d, sigma=sigma)
        assert math.isclose(r.cost, rp.relpose_cost(a, b, d, r.p, r.phi, sigma), rel_tol=1e-9)
        assert r.cost <= _dense_reference(a, b, d, sigma) * (1 + 1e-7) + 1e-12


def test_linear_baseline_exact_without_noise():
    rng = np.random.default_rng(4)
    for n in (6, 7, 12):
        a, b, d, p, phi = _instance(rng, n)
        r = rp.linear_relative_pose(a, b, d)
        assert r.objective == "linear" and not r.ambiguous
        assert np.abs(r.p - p).max() < 1e-7 and abs(wrap_angle(r.phi - phi)) < 1e-7
    with pytest.raises(ValueError, match="at least 6"):
        rp.linear_relative_pose(a[:5], b[:5], d[:5])


def test_ml_beats_linear_and_approaches_the_crlb():
    rng = np.random.default_rng(5)
    a, b, d0, p, phi = _instance(rng, 12)
    sd = 0.05
    crlb = rp.relpose_crlb(a, b, p, phi, sd)
    err, err_lin = [], []
    for _ in range(150):
        d = d0 + sd * rng.normal(size=12)
        r = rp.relative_pose_from_ranges(a, b, d, sigma=sd)
        lin = rp.linear_relative_pose(a, b, d)
        err.append(np.sum((r.p - p) ** 2))
        err_lin.append(np.sum((lin.p - p) ** 2))
    rmse = math.sqrt(np.mean(err))
    assert rmse < math.sqrt(np.mean(err_lin))
    assert 0.8 < rmse / math.sqrt(crlb[0, 0] + crlb[1, 1]) < 1.25


def test_crlb_matches_numeric_fisher_and_odometry_enters_as_effective_variance():
    rng = np.random.default_rng(6)
    a, b, _, p, phi = _instance(rng, 9)

    def ranges(th):
        return np.linalg.norm(a - th[:2] - b @ _R(th[2]).T, axis=1)

    th = np.r_[p, phi]
    J = np.array([(ranges(th + 1e-6 * e) - ranges(th - 1e-6 * e)) / 2e-6 for e in np.eye(3)]).T
    assert np.allclose(rp.relpose_crlb(a, b, p, phi, 0.1), np.linalg.inv(J.T @ J / 0.01))
    eff = rp.relpose_crlb(a, b, p, phi, math.sqrt(0.01 + 2 * 0.02**2))
    assert np.allclose(rp.relpose_crlb(a, b, p, phi, 0.1, 0.02), eff)
    C = rp.relpose_crlb(a, b, p, phi, 0.1)
    assert np.allclose(C, C.T) and np.all(np.linalg.eigvalsh(C) > 0)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.zeros((4, 2)), np.zeros((3, 2)), np.ones(4)), "b must have the shape of a"),
        ((np.zeros((4, 2)), np.zeros((4, 2)), np.ones(3)), r"d must have shape \(4,\)"),
        ((np.zeros((4, 3)), np.zeros((4, 3)), np.ones(4)), r"a must have shape \(n, 2\)"),
        ((np.full((4, 2), np.nan), np.zeros((4, 2)), np.ones(4)), "a must be finite"),
        ((np.zeros((4, 2)), np.zeros((4, 2)), [1, 1, np.inf, 1]), "d must be finite"),
        ((np.zeros((4, 2)), np.zeros((4, 2)), [1, -1, 1, 1]), "non-negative"),
        ((np.zeros((2, 2)), np.zeros((2, 2)), np.ones(2)), "at least 3"),
    ],
)
def test_bad_input_raises_value_error_naming_the_problem(args, match):
    with pytest.raises(ValueError, match=match):
        rp.relative_pose_from_ranges(*args)


def test_bad_sigma():
    a, b, d, _, _ = _instance(np.random.default_rng(7), 5)
    with pytest.raises(ValueError, match="sigma must be positive"):
        rp.relative_pose_from_ranges(a, b, d, sigma=0.0)
    with pytest.raises(ValueError, match=r"sigma must be a scalar or have shape \(5,\)"):
        rp.relative_pose_from_ranges(a, b, d, sigma=[0.1, 0.1])


# --- reliability: degenerate linear systems and numeric settings ------------------------------


def _straight_lines(noise=0.0, seed=0):
    """Both robots drive straight (irregular speeds); A along its x axis, B at a slant."""
    p, phi = np.array([1.5, -0.7]), 0.8
    s_a = np.array([0, 0.3, 0.5, 1.1, 1.6, 2.0, 2.6, 3.0])
    s_b = np.array([0, 0.5, 0.7, 0.9, 1.5, 2.2, 2.3, 3.1])
    a = np.column_stack([s_a, 0 * s_a])
    b_world = np.column_stack([0.5 + 0.3 * s_b, 2.0 + 0.6 * s_b])
    b = (b_world - p) @ _R(phi)
    d = np.linalg.norm(a - b_world, axis=1)
    return a, b, d + noise * np.random.default_rng(seed).normal(size=len(d))


@pytest.mark.parametrize("turn", [0.0, 0.3])
@pytest.mark.parametrize("noise", [0.0, 0.01])
def test_linear_baseline_reports_straight_line_motion_as_degenerate(turn, noise, recwarn):
    """Formerly p = [-2.26, 8.5e299] (A along its x axis: a zero column scaled by 1e-300) or a
    finite pose 20 m off with cost 7e5 (A's line turned): the system has rank 4 of 7."""
    a, b, d = _straight_lines(noise)
    r = rp.linear_relative_pose(a @ _R(turn).T, b, d)
    assert r.status == "degenerate" and "rank 4" in r.message and "\n" not in r.message
    assert np.isnan(r.p).all() and math.isnan(r.phi) and math.isnan(r.cost)
    assert math.isnan(r.range_rms) and r.ambiguous and r.objective == "linear"
    assert r.solutions.shape == (0, 3) and r.solution_costs.shape == (0,)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


@pytest.mark.parametrize("straight", ["a", "b"])
@pytest.mark.parametrize("turn", [0.0, 0.3])
def test_linear_baseline_with_one_robot_straight_still_finds_the_pose(straight, turn, recwarn):
    """Rank 6, the null direction in p (A straight) or in R^T p (B straight): the heading and
    the other one stay determined. Formerly A along its x axis gave p_y = -2.6e302."""
    t = np.linspace(0.0, 3.0, 8)
    curve = np.column_stack([np.sin(t), 1.0 - np.cos(t)])
    line = np.column_stack([t, 0.0 * t]) @ _R(turn).T
    a, b = (line, curve) if straight == "a" else (curve, line)
    p, phi = np.array([4.0, -1.0]), 0.8
    d = np.linalg.norm(a - (p + b @ _R(phi).T), axis=1)
    r = rp.linear_relative_pose(a, b, d)
    assert r.status == "ok" and r.message == ""
    assert np.abs(r.p - p).max() < 1e-9 and abs(wrap_angle(r.phi - phi)) < 1e-9
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_results_of_every_estimator_say_ok():
    a, b, d, _, _ = _instance(np.random.default_rng(8), 8)
    for r in (
        rp.relative_pose_from_ranges(a, b, d),
        rp.relative_pose_from_ranges(a[:3], b[:3], d[:3]),
        rp.relative_pose_from_ranges(a, b, d, sigma=0.1),
        rp.linear_relative_pose(a, b, d),
    ):
        assert r.status == "ok" and r.message == "" and np.isfinite(r.p).all()


def test_nan_ambiguity_threshold_is_rejected():
    """A NaN threshold made every tie test false: never ambiguous, without a word."""
    a, b, d = _straight_lines()
    with pytest.raises(ValueError, match=r"^ambiguity_threshold: must be a finite number >= 0"):
        rp.relative_pose_from_ranges(a, b, d, ambiguity_threshold=np.nan)


def _relpose_calls():
    a, b, d, p, phi = _instance(np.random.default_rng(9), 6)
    return [
        ("relative_pose_from_ranges", "sigma", (np.nan, np.inf, -1.0),
         lambda v: rp.relative_pose_from_ranges(a, b, d, sigma=v)),
        ("relative_pose_from_ranges", "ambiguity_threshold", (np.nan, np.inf, -1.0),
         lambda v: rp.relative_pose_from_ranges(a, b, d, ambiguity_threshold=v)),
        ("relpose_cost", "phi", (np.nan, np.inf, -np.inf),
         lambda v: rp.relpose_cost(a, b, d, p, v)),
        ("relpose_cost", "sigma", (np.nan, np.inf, -1.0),
         lambda v: rp.relpose_cost(a, b, d, p, phi, sigma=v)),
        ("relpose_cost", "p", (np.nan, np.inf, -np.inf),
         lambda v: rp.relpose_cost(a, b, d, [v, 0.0], phi)),
        ("relpose_crlb", "phi", (np.nan, np.inf, -np.inf),
         lambda v: rp.relpose_crlb(a, b, p, v, 0.1)),
        ("relpose_crlb", "p", (np.nan, np.inf, -np.inf),
         lambda v: rp.relpose_crlb(a, b, [0.0, v], phi, 0.1)),
        ("relpose_crlb", "sigma_range", (np.nan, np.inf, -1.0),
         lambda v: rp.relpose_crlb(a, b, p, phi, v)),
        ("relpose_crlb", "sigma_odometry", (np.nan, np.inf, -1.0),
         lambda v: rp.relpose_crlb(a, b, p, phi, 0.1, v)),
    ]  # fmt: skip


RELPOSE_CASES = [
    pytest.param(call, name, bad, id=f"{fn}-{name}-{bad}")
    for fn, name, bads, call in _relpose_calls()
    for bad in bads
]


@pytest.mark.parametrize(("call", "name", "bad"), RELPOSE_CASES)
def test_every_numeric_setting_rejects_nan_inf_and_negatives(call, name, bad):
    # (sigma is the per-range array check: "sigma must be positive and finite ...")
    with pytest.raises(ValueError, match=rf"^{name}:? must be ") as info:
        call(bad)
    assert "\n" not in str(info.value)


def test_every_numeric_setting_accepts_a_valid_value():
    for _fn, name, _bads, call in _relpose_calls():
        call(0.0 if name in ("p", "sigma_odometry", "ambiguity_threshold") else 0.1)
