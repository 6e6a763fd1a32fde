"""Fuzzing the estimators' input validation: every public function of ``landmarks``,
``orientation``, ``relpose``, ``bearing``, ``graphs``, ``team_data`` and ``team_localization``
either returns or raises ``ValueError`` (one line naming the argument), for

* ``valid``: random valid-looking inputs - measurements of a random scene (positions,
  headings, a random sensing graph), settings in range - which mostly solve, sometimes hit a
  degenerate geometry (documented as ``ValueError`` too);
* ``values``: the same with one or two arguments replaced by an array of the same shape (or a
  scalar) holding NaN, infinities, huge, zero, negative or out-of-range values;
* ``types``: the same with one or two arguments of another shape (empty, a row short, an extra
  axis, transposed), another dtype (complex, strings, bytes, booleans, objects, unsigned),
  ragged nested lists, or another type altogether (None, a string, a dict).

Each module is one boundary of the benchmark (``estimators.<module>``), with the three tests.
Functions documented to take already validated graphs (``graphs.incidence_matrix`` and the
like) only get valid graphs, and their results are checked (``C B = 0``, the cycle rank).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from teamloc.estimators import bearing, graphs, landmarks, orientation, relpose, team_data
from teamloc.estimators import team_localization as tl


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    """Run each numba-compiled path once before the fuzzing: its first call compiles (or
    loads from the cache) for up to a second or two, which is not the case's time."""
    # The localizers' kernels differ by team (ground, aerial, mixed), landmarks, method and
    # loss: one small run of each combination the fuzz cases draw.
    poses = np.zeros((6, 2, 4))
    poses[:, 0, 0] = np.arange(6) * 0.02
    poses[:, 1] = [1.0, 0.5, 1.0, 0.1]
    for kinds in (("ground", "ground"), ("air", "air"), ("ground", "air")):
        for lms in (np.zeros((0, 3)), [[1.0, 1.0, 0.0], [-1.0, 0.5, 0.3]]):
            model = team_data.TeamModel(kinds=kinds, landmarks=lms)
            data = team_data.synthesize(model, poses, np.arange(6) * 0.1)
            for method in tl.METHODS:
                tl.localize_team(model, data, method)
            for robust in ("cauchy", "none"):
                config = tl.LocalizerConfig(robust=robust, keyframe_every=2, window=3)
                tl.localize_team(model, data, "smoother", config)
    lm, p = np.array([[0.0, 1.0], [0.0, -1.0]]), np.array([[1.0, 0.2], [2.0, -0.5], [1.5, 1.0]])
    lam, side = landmarks.subtended_angles(p, lm)
    d = np.linalg.norm(p[[0, 0, 1]] - p[[1, 2, 2]], axis=1)
    landmarks.two_landmark_solutions(lam, d, lm, side)
    angles = [[k, 0, 1, side[k] * lam[k]] for k in range(3)]
    landmarks.localize_formation(lm, angles, [[0, 1], [0, 2], [1, 2]], d, max_seeds=2)
    t = np.linspace(0.0, 3.0, 8)
    a, b = np.column_stack([t, 0.3 * t**2]), np.column_stack([np.sin(t), 1.0 - np.cos(t)])
    ranges = np.linalg.norm(a - b - [1.0, 2.0], axis=1)
    for sigma in (None, 0.01):
        relpose.relative_pose_from_ranges(a, b, ranges, sigma, all_solutions=sigma is None)
    relpose.linear_relative_pose(a, b, ranges)


# --- scenes -------------------------------------------------------------------------------


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@st.composite
def positions(draw, n: int, d: int = 2) -> np.ndarray:
    """``n`` points in a 10 m box (a seed, not floats: shrinking stays in valid scenes)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return rng.uniform(-5.0, 5.0, (n, d))


@st.composite
def graph(draw, n: int, connected: bool | None = None) -> np.ndarray:
    """Undirected edges (m, 2) without repeats on ``n`` nodes, in random orientation; a
    spanning path first when ``connected`` (drawn when None)."""
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    if connected is None:
        connected = draw(st.booleans())
    chosen = set()
    if connected:
        order = draw(st.permutations(range(n)))
        chosen |= {tuple(sorted(p)) for p in zip(order, order[1:], strict=False)}
    chosen |= set(draw(st.lists(st.sampled_from(pairs), max_size=len(pairs))) if pairs else [])
    edges = sorted(chosen) or pairs[:1]
    flip = draw(st.lists(st.booleans(), min_size=len(edges), max_size=len(edges)))
    return np.array([(j, i) if f else (i, j) for (i, j), f in zip(edges, flip, strict=True)])


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@st.composite
def scene(draw, n_min: int = 2, n_max: int = 6, d: int = 2, connected: bool | None = None):
    """A random scene: positions, headings (2-D) or rotations (3-D), a sensing graph and its
    noise-free measurements (azimuths / unit bearings both ways, ranges)."""
    n = draw(st.integers(n_min, n_max))
    p = draw(positions(n, d))
    e = draw(graph(n, connected))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    i, j = e[:, 0], e[:, 1]
    delta = p[j] - p[i]
    out = {"n": n, "p": p, "edges": e, "ranges": np.linalg.norm(delta, axis=1)}
    if d == 2:
        theta = rng.uniform(-np.pi, np.pi, n)
        world = np.arctan2(delta[:, 1], delta[:, 0])
        out |= {"theta": theta, "az_ij": _wrap(world - theta[i])}
        out |= {"az_ji": _wrap(world + np.pi - theta[j]), "y": _wrap(theta[j] - theta[i])}
        out["directions"] = delta / out["ranges"][:, None]
    else:
        rot = np.stack([_rotation(rng) for _ in range(n)])
        unit = delta / out["ranges"][:, None]
        out |= {"rotations": rot, "directions": unit}
        out |= {"u_ij": np.einsum("kba,kb->ka", rot[i], unit)}
        out |= {"u_ji": np.einsum("kba,kb->ka", rot[j], -unit)}
    return out


# --- mutations ----------------------------------------------------------------------------

BAD_FLOATS = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e308, -1e308, 5e-324, 1e-300]
BAD_FLOATS += [2.0**53, 7.0, math.pi, -math.pi, 2 * math.pi]
BAD_INTS = [0, -1, 1, 2, 3, 7, 2**31, 2**63 - 1, -(2**63), 10**20]
ODD_VALUES = [None, "x", "", True, False, 2.5, -3, 10**30, [], {}, (1, 2), [[1, 2], [3]], 1j]
ODD_VALUES += [np.float32("nan"), np.int64(-2), np.array([]), np.array(["a", "b"])]


@st.composite
def bad_value(draw, template: Any) -> Any:
    """A value like ``template`` (same shape and kind) with bad entries."""
    if isinstance(template, bool | str) or template is None:
        return draw(st.sampled_from(ODD_VALUES))
    if isinstance(template, int | np.integer):
        return draw(st.sampled_from(BAD_INTS))
    if isinstance(template, float | np.floating):
        return draw(st.sampled_from(BAD_FLOATS))
    if isinstance(template, np.ndarray) and template.dtype.names:
        return draw(bad_rows(template))
    if isinstance(template, np.ndarray) and template.dtype.kind in "iuf" and template.size:
        out = template.astype(np.float64 if template.dtype.kind == "f" else np.int64)
        pool = BAD_FLOATS if template.dtype.kind == "f" else BAD_INTS
        flat = out.reshape(-1)
        for k in draw(st.lists(st.integers(0, flat.size - 1), min_size=1, max_size=3)):
            v = draw(st.sampled_from(pool))
            if out.dtype.kind == "i" and abs(v) >= 2**63:
                v = -1
            flat[k] = v
        return out
    return draw(st.sampled_from(ODD_VALUES))


@st.composite
def bad_rows(draw, rows: np.ndarray) -> np.ndarray:
    """Record array ``rows`` with a bad value in one field of one or two rows (an index out
    of range, a NaN or infinite float, a non-positive sigma)."""
    out = rows.copy()
    if not len(out):
        return out
    for _ in range(draw(st.integers(1, 2))):
        field = draw(st.sampled_from(out.dtype.names))
        k = draw(st.integers(0, len(out) - 1))
        column = out[field].reshape(len(out), -1)
        if out.dtype[field].base.kind == "f":
            value = draw(st.sampled_from(BAD_FLOATS))
        else:
            value = draw(st.sampled_from([-1, 3, 5, 1000, 2**31 - 1, -(2**31)]))
        column[k, draw(st.integers(0, column.shape[1] - 1))] = value
    return out


@st.composite
def bad_type(draw, template: Any) -> Any:
    """``template`` in another shape, dtype or type."""
    if isinstance(template, np.ndarray) and template.dtype.names:
        # A record array of another layout, a 2-d one, a plain float array, a list.
        other = team_data.empty_rows(draw(st.sampled_from(STREAM_NAMES)), len(template))
        return draw(
            st.sampled_from(
                [other, template[:, None], template.reshape(1, -1), np.zeros(len(template))]
                + [template.tolist(), other[:0]]
            )
        )
    arr = None
    if isinstance(template, np.ndarray | list | tuple):
        try:
            arr = np.asarray(template)
        except ValueError:  # a list of arrays of different shapes (track_branches' sets)
            arr = None
    options = ["odd", "random"]
    if arr is not None and arr.dtype.kind in "biuf":
        options += ["empty", "short", "axis", "flat", "transpose", "dtype", "dtype", "list"]
    op = draw(st.sampled_from(options))
    if op == "odd":
        return draw(st.sampled_from(ODD_VALUES))
    if op == "random":
        return draw(
            hnp.arrays(
                dtype=st.sampled_from([np.float64, np.int64, np.bool_, np.complex128, "<U3"]),
                shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
            )
        )
    if op == "empty":
        return arr[:0]
    if op == "short":
        return arr[:-1] if arr.ndim and len(arr) else arr.reshape(-1)[:1]
    if op == "axis":
        return arr[None]
    if op == "flat":
        return arr.reshape(-1)
    if op == "transpose":
        return arr.T
    if op == "list":
        rows = arr.tolist()
        if isinstance(rows, list) and rows and isinstance(rows[0], list) and rows[0]:
            rows[0] = rows[0][:-1]  # ragged
        return rows
    dtype = draw(st.sampled_from([np.complex128, "<U8", "S8", np.bool_, object, np.uint64]))
    if dtype is object:
        out = arr.astype(object)
        if out.size:
            out.reshape(-1)[0] = draw(st.sampled_from([None, "a", 1j]))
        return out
    with np.errstate(all="ignore"):
        return arr.astype(dtype)


class Target:
    """A public function, the strategy of its valid-looking keyword arguments, whether junk
    may be fed to it (False: its documented input is an already validated graph), which
    arguments get junk (``inputs``; default all: not the bounds and names a validator is
    called with by the package itself) and a ``check(result, kwargs)`` of a valid input's
    result."""

    def __init__(
        self, fn, valid: st.SearchStrategy, junk: bool = True, check=None, inputs: str = ""
    ) -> None:
        self.fn, self.valid, self.junk, self.check = fn, valid, junk, check
        self.inputs = inputs.split()

    def __repr__(self) -> str:  # Hypothesis prints the targets with the failing case
        return self.fn.__name__


@st.composite
def case(draw, targets: dict[str, Target], kind: str):
    """(function name, keyword arguments) for a test of ``kind``."""
    names = sorted(n for n, t in targets.items() if kind == "valid" or t.junk)
    name = draw(st.sampled_from(names))
    kwargs = dict(draw(targets[name].valid))
    keys = sorted(k for k in kwargs if not targets[name].inputs or k in targets[name].inputs)
    if kind != "valid" and keys:
        for key in draw(st.lists(st.sampled_from(keys), min_size=1, max_size=2, unique=True)):
            kwargs[key] = draw((bad_value if kind == "values" else bad_type)(kwargs[key]))
    return name, kwargs


def _run(fuzz, module: str, targets: dict[str, Target], name_kwargs) -> None:
    name, kwargs = name_kwargs
    target = targets[name]
    result = fuzz(f"estimators.{module}", lambda: target.fn(**kwargs))
    if target.check is not None and not isinstance(result, BaseException):
        target.check(result, kwargs)


def _settings(**ranges) -> st.SearchStrategy:
    """Keyword settings, each drawn from its strategy or left at its default."""
    return st.fixed_dictionaries({}, optional=ranges)


SMALL_POSITIVE = st.sampled_from([1e-9, 1e-6, 1e-3, 0.01, 0.1])


# --- landmarks ------------------------------------------------------------------------------


@st.composite
def landmark_scene(draw, n_min: int = 3, n_max: int = 3):
    """Two landmarks, ``n`` agents, their signed subtended angles, azimuths, distances."""
    n = draw(st.integers(n_min, n_max))
    pts = draw(positions(n + 2))
    lm, p = pts[:2], pts[2:]
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    heading = rng.uniform(-np.pi, np.pi, n)
    to = lm[None, :, :] - p[:, None, :]  # (n, 2 landmarks, 2)
    az_lm = _wrap(np.arctan2(to[..., 1], to[..., 0]) - heading[:, None])
    signed = _wrap(az_lm[:, 1] - az_lm[:, 0])
    d = p[None, :, :] - p[:, None, :]
    az_ag = _wrap(np.arctan2(d[..., 1], d[..., 0]) - heading[:, None])
    dist = np.linalg.norm(d, axis=2)
    return {"lm": lm, "p": p, "signed": signed, "az_lm": az_lm, "az_ag": az_ag, "dist": dist}


@st.composite
def _two_landmark_solutions(draw):
    s = draw(landmark_scene())
    d = s["dist"]
    kwargs = {
        "subtended": np.abs(s["signed"]),
        "distances": np.array([d[0, 1], d[0, 2], d[1, 2]]),
        "landmarks": s["lm"],
        "side": np.sign(s["signed"]).astype(int),
    }
    if draw(st.booleans()):
        kwargs["relative_bearings"] = _wrap(s["az_ag"] - s["az_lm"][:, :1])
    return kwargs | draw(
        _settings(
            orientation=st.sampled_from([1, -1]),
            bearing_tol=st.sampled_from([0.0, 0.05, 1.0]),
            root_tol=SMALL_POSITIVE,
            tol=st.sampled_from([0.0, 1e-9, 1e-3]),
        )
    )


@st.composite
def _localize_formation(draw):
    n = draw(st.integers(3, 5))
    m = draw(st.integers(2, 3))
    pts = draw(positions(n + m))
    lm, p = pts[:m], pts[m:]
    rows = []
    for a in range(n):
        for j, l in [(0, 1), (0, m - 1), (1, m - 1)][: draw(st.integers(1, 3))]:
            if j != l:
                bj = np.arctan2(*(lm[j] - p[a])[::-1])
                bl = np.arctan2(*(lm[l] - p[a])[::-1])
                rows.append([a, j, l, float(_wrap(bl - bj))])
    e = draw(graph(n, connected=True))
    dist = np.linalg.norm(p[e[:, 1]] - p[e[:, 0]], axis=1)
    return (
        {"landmarks": lm, "angles": np.array(rows), "edges": e, "distances": dist}
        | draw(
            _settings(
                n_agents=st.just(n),
                cost=st.sampled_from(["paper", "ml"]),
                sigma_angle=SMALL_POSITIVE,
                sigma_distance=SMALL_POSITIVE,
                orientation=st.sampled_from([1, -1]),
                # Few seeds: the solver's cost is per seed, and the fuzz is about the inputs.
                max_seeds=st.integers(1, 6),
                tie_rtol=st.sampled_from([0.0, 1e-6]),
                tie_atol=st.sampled_from([0.0, 1e-12]),
                merge_seeds=st.sampled_from([0.0, 0.02]),
            )
        )
        | {"max_seeds": draw(st.integers(1, 6))}
    )


@st.composite
def _track_branches(draw):
    T = draw(st.integers(1, 4))
    n = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    sets = [rng.normal(size=(draw(st.integers(0, 3)), n, 2)) for _ in range(T)]
    sets[0] = rng.normal(size=(1, n, 2))
    kwargs = {"solution_sets": sets, "sigma": draw(SMALL_POSITIVE | st.just(0.5))}
    return kwargs | draw(
        _settings(
            multiplicities=st.just([np.ones(len(s), dtype=int) for s in sets]),
            initial=st.just(rng.normal(size=(n, 2))),
            displacements=st.just(rng.normal(size=(T - 1, n, 2))),
            step_lengths=st.just(rng.uniform(0, 1, (T - 1, n))),
            gate=st.sampled_from([0.1, 10.0]),
            prune=st.sampled_from([0.0, 25.0]),
            max_branches=st.integers(1, 8),
        )
    )


def _lm_kwargs(keys: str, n_min: int = 3, n_max: int = 3, **extra):
    """Arguments made of one landmark scene: ``keys`` names which."""

    @st.composite
    def make(draw):
        s = draw(landmark_scene(n_min, n_max))
        pool = {
            "positions": lambda: s["p"],
            "landmarks": lambda: s["lm"],
            "subtended": lambda: np.abs(s["signed"]),
            "side": lambda: np.sign(s["signed"]).astype(int),
            "azimuth_l0": lambda: s["az_lm"][:, 0],
            "azimuth_l1": lambda: s["az_lm"][:, 1],
            "landmark_azimuths": lambda: s["az_lm"],
            "agent_azimuths": lambda: s["az_ag"],
            "azimuth_0to1": lambda: float(s["az_ag"][0, 1]),
            "azimuth_0to2": lambda: float(s["az_ag"][0, 2]),
        }
        return {k: pool[k]() for k in keys.split()} | draw(st.fixed_dictionaries(extra))

    return make()


@st.composite
def _triangle_on_circles(draw):
    s = draw(landmark_scene())
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    anchors = rng.uniform(-3, 3, (3, 2))
    radii = np.linalg.norm(s["p"] - anchors, axis=1)
    return {"anchors": anchors, "radii": radii, "platform": s["p"] - s["p"][0]} | draw(
        _settings(alpha0=st.floats(-4, 4), root_tol=SMALL_POSITIVE)
    )


LANDMARKS = {
    "subtended_circle": Target(landmarks.subtended_circle, _lm_kwargs("subtended landmarks side")),
    "subtended_angles": Target(landmarks.subtended_angles, _lm_kwargs("positions landmarks", 1, 5)),
    "signed_subtended_angles": Target(
        landmarks.signed_subtended_angles, _lm_kwargs("azimuth_l0 azimuth_l1", 1, 5)
    ),
    "orientation_from_bearings": Target(
        landmarks.orientation_from_bearings, _lm_kwargs("azimuth_0to1 azimuth_0to2")
    ),
    "relative_bearings_from_azimuths": Target(
        landmarks.relative_bearings_from_azimuths,
        _lm_kwargs("landmark_azimuths agent_azimuths"),
    ),
    "triangle_on_circles": Target(landmarks.triangle_on_circles, _triangle_on_circles()),
    "two_landmark_solutions": Target(landmarks.two_landmark_solutions, _two_landmark_solutions()),
    "measurement_jacobian": Target(
        landmarks.measurement_jacobian, _lm_kwargs("positions landmarks", 3, 5)
    ),
    "jacobian_min_singular_value": Target(
        landmarks.jacobian_min_singular_value, _lm_kwargs("positions landmarks", 3, 5)
    ),
    "singular_geometry_determinant": Target(
        landmarks.singular_geometry_determinant, _lm_kwargs("positions landmarks")
    ),
    "predicted_position_rms": Target(
        landmarks.predicted_position_rms,
        _lm_kwargs(
            "positions landmarks", 3, 5, sigma_angle=SMALL_POSITIVE, sigma_distance=SMALL_POSITIVE
        ),
    ),
    "sensitivity_map": Target(
        landmarks.sensitivity_map,
        _lm_kwargs(
            "landmarks positions",
            xs=st.just(np.linspace(-4, 4, 4)),
            ys=st.just(np.linspace(-4, 4, 3)),
            moving=st.integers(0, 2),
        ),
    ),
    "localize_formation": Target(landmarks.localize_formation, _localize_formation()),
    "track_branches": Target(landmarks.track_branches, _track_branches()),
}


@given(case(LANDMARKS, "valid"))
def test_landmarks_valid(fuzz, name_kwargs):
    _run(fuzz, "landmarks", LANDMARKS, name_kwargs)


# Regressions found by this fuzzer (the exception each raised before the fix).
L2 = np.array([[0.0, 1.0], [0.0, -1.0]])
P3 = np.array([[1.0, 0.2], [2.0, -0.5], [1.5, 1.0]])
ANGLES3 = [[0, 0, 1, 0.5], [1, 0, 1, 0.4], [2, 0, 1, 0.6]]


# A subtended angle of 5e-324: 1/sin overflowed, then IndexError in the polynomial solve.
FOUND_1 = (
    "two_landmark_solutions",
    {"subtended": [0.44, 5e-324, 0.64], "distances": [2.7, 2.7, 2.1], "landmarks": L2},
)
# n_agents = 1000 beyond the 3 measured agents: minutes of solving (2**31: no end).
FOUND_2 = (
    "localize_formation",
    {
        "landmarks": L2,
        "angles": ANGLES3,
        "edges": [[0, 1], [1, 2]],
        "distances": [1.0, 1.0],
        "n_agents": 1000,
    },
)
# sigma_distance = 1e308: its square overflowed (OverflowError).
FOUND_3 = (
    "predicted_position_rms",
    {"positions": P3, "landmarks": L2, "sigma_angle": 0.1, "sigma_distance": 1e308},
)
# multiplicities = True: TypeError iterating it.
FOUND_4 = (
    "track_branches",
    {"solution_sets": [np.zeros((1, 1, 2))], "sigma": 0.1, "multiplicities": True},
)


# A platform vertex at 1e308 m: NaN polynomial coefficients, then IndexError.
FOUND_30 = (
    "triangle_on_circles",
    {"anchors": P3, "radii": [6.0, 6.4, 2.4], "platform": [[1e308, 0.0], [0.0, 1.0], [1.0, 0.0]]},
)


# Coordinates of 1e308: the Jacobian got infinities, the SVD did not converge (LinAlgError).
FOUND_36 = ("jacobian_min_singular_value", {"positions": [[1.8, 1.1], [-1e308, -1.1], [-1.3, -3.0]],
            "landmarks": L2})  # fmt: skip
FOUND_37 = ("sensitivity_map", {"landmarks": L2, "positions": [[-1.6, -1e308], [-1.3, 1e308],
            [3.1, -3.8]], "xs": [-1.0, 1.0], "ys": [0.0, 1.0], "moving": 0})  # fmt: skip


@given(case(LANDMARKS, "values"))
@example(FOUND_30)
@example(FOUND_36)
@example(FOUND_37)
@example(FOUND_1)
@example(FOUND_2)
@example(FOUND_3)
@example(FOUND_4)
def test_landmarks_values(fuzz, name_kwargs):
    _run(fuzz, "landmarks", LANDMARKS, name_kwargs)


# Dicts and complex numbers where arrays belong: TypeError from numpy's float conversion.
FOUND_5 = (
    "localize_formation",
    {"landmarks": L2, "angles": ANGLES3, "edges": [[0, 1]], "distances": {}},
)
FOUND_6 = ("triangle_on_circles", {"anchors": 1j, "radii": [1.0, 1.0, 1.0], "platform": P3})
FOUND_7 = (
    "relative_bearings_from_azimuths",
    {"landmark_azimuths": np.zeros((3, 2)), "agent_azimuths": {}},
)
# A scalar as the solution sets: TypeError iterating it.
FOUND_8 = ("track_branches", {"solution_sets": np.float32("nan"), "sigma": 0.5})


# A 0-d array as the solution sets: TypeError iterating it.
FOUND_33 = ("track_branches", {"solution_sets": np.array(0.0), "sigma": 0.1})


@given(case(LANDMARKS, "types"))
@example(FOUND_33)
@example(FOUND_5)
@example(FOUND_6)
@example(FOUND_7)
@example(FOUND_8)
def test_landmarks_types(fuzz, name_kwargs):
    _run(fuzz, "landmarks", LANDMARKS, name_kwargs)


# --- orientation ----------------------------------------------------------------------------


def _scene_kwargs(keys: str, d: int = 2, n_min: int = 2, n_max: int = 6, connected=None, **extra):
    """Arguments made of one random scene (see :func:`scene`): ``keys`` names which, with
    ``key=alias`` renaming (``psi=y``)."""

    @st.composite
    def make(draw):
        s = draw(scene(n_min, n_max, d, connected))
        s["weights"] = np.ones(len(s["edges"]))
        out = {}
        for key in keys.split():
            name, _, source = key.partition("=")
            out[name] = s[source or name]
        return out | draw(_settings(**extra))

    return make()


@st.composite
def _ring_estimate(draw):
    n = draw(st.integers(3, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return {"y": _wrap(rng.normal(0, 0.3, n))}


ORIENTATION = {
    "relative_rotations": Target(
        orientation.relative_rotations, _scene_kwargs("edges az_ij az_ji")
    ),
    "ring_estimate": Target(orientation.ring_estimate, _ring_estimate()),
    "absolute_orientations": Target(
        orientation.absolute_orientations,
        _scene_kwargs("n edges psi=y", reference=st.integers(0, 1)),
    ),
    "cycle_distributed": Target(
        orientation.cycle_distributed,
        _scene_kwargs(
            "n edges y",
            kappa=st.sampled_from([0.01, 0.1, 0.5]),
            cycles=st.sampled_from(["fundamental", "minimum"]),
            max_iters=st.integers(0, 200),
            tol=SMALL_POSITIVE,
            history=st.booleans(),
        )
        # Iterations are the cost; a thousand are a test of patience, not of the inputs.
        .map(lambda kw: kw | {"max_iters": min(kw.get("max_iters", 200), 200)}),
    ),
    "synchronize": Target(
        orientation.synchronize,
        _scene_kwargs(
            "n edges y weights", tol=st.sampled_from([0.0, 1e-8]), max_iters=st.integers(0, 50)
        ),
    ),
    "orientation_crlb": Target(
        orientation.orientation_crlb,
        _scene_kwargs("n edges", sigma=st.sampled_from([0.01, 1.0]) | st.just(None)).map(
            lambda kw: kw | {"sigma": kw.get("sigma") or 0.01}
        ),
    ),
    "frame_localization": Target(
        orientation.frame_localization,
        _scene_kwargs("n edges az_ij az_ji ranges weights theta", connected=True),
    ),
    "frame_localization_3d": Target(
        orientation.frame_localization_3d,
        _scene_kwargs("n edges u_ij u_ji ranges rotations", d=3, connected=True),
    ),
    "feasible_rotations": Target(orientation.feasible_rotations, _scene_kwargs("u_ij u_ji", d=3)),
    "triangle_solutions": Target(
        orientation.triangle_solutions, _scene_kwargs("n edges u_ij u_ji", d=3, n_min=3)
    ),
    "localizability_3d": Target(orientation.localizability_3d, _scene_kwargs("n edges", d=3)),
    "synchronize_3d": Target(
        orientation.synchronize_3d,
        _scene_kwargs(
            "n edges u_ij u_ji", d=3, max_iters=st.integers(0, 50), tol=st.sampled_from([0, 1e-12])
        ),
    ),
}


@given(case(ORIENTATION, "valid"))
def test_orientation_valid(fuzz, name_kwargs):
    _run(fuzz, "orientation", ORIENTATION, name_kwargs)


TRIANGLE = np.array([[0, 1], [1, 2], [2, 0]])
UNITS = np.array([[0.0, 0.6, 0.8], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


# Tolerance 0 and 2**63 - 1 iterations: synchronize_3d never returned.
FOUND_9 = (
    "synchronize_3d",
    {"n": 3, "edges": TRIANGLE, "u_ij": UNITS, "u_ji": -UNITS, "max_iters": 2**63 - 1, "tol": 0.0},
)
# 2**40 nodes: MemoryError (8 TiB) inside connected_components.
FOUND_10 = ("absolute_orientations", {"n": 2**40, "edges": TRIANGLE, "psi": [0.1, 0.2, -0.3]})


# sigma = 1e308: an information 1/sigma^2 of 0, a failed Cholesky factorization (LinAlgError).
FOUND_38 = ("orientation_crlb", {"n": 3, "edges": TRIANGLE, "sigma": 1e308})


@given(case(ORIENTATION, "values"))
@example(FOUND_38)
@example(FOUND_9)
@example(FOUND_10)
def test_orientation_values(fuzz, name_kwargs):
    _run(fuzz, "orientation", ORIENTATION, name_kwargs)


# n = None passed validate_edges (its "no node count" mode): TypeError further on.
FOUND_11 = ("absolute_orientations", {"n": None, "edges": TRIANGLE, "psi": [0.1, 0.2, -0.3]})
FOUND_12 = ("synchronize_3d", {"n": None, "edges": TRIANGLE, "u_ij": UNITS, "u_ji": -UNITS})


@given(case(ORIENTATION, "types"))
@example(FOUND_11)
@example(FOUND_12)
def test_orientation_types(fuzz, name_kwargs):
    _run(fuzz, "orientation", ORIENTATION, name_kwargs)


# --- relpose --------------------------------------------------------------------------------


@st.composite
def _relpose(draw, with_p: bool, with_d: bool = True, n_min: int = 3):
    """Two robots' odometry positions a, b (n, 2) in their own frames, the true relative
    pose (p, phi) of b's frame in a's, and the ranges d between them."""
    n = draw(st.integers(n_min, 10))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    a = np.cumsum(rng.normal(0, 0.3, (n, 2)), axis=0)
    b = np.cumsum(rng.normal(0, 0.3, (n, 2)), axis=0)
    if draw(st.booleans()):  # one robot drives straight (a documented degenerate case)
        b = np.outer(np.arange(n) * 0.2, [1.0, 0.0])
    p, phi = rng.uniform(-3, 3, 2), float(rng.uniform(-np.pi, np.pi))
    c, s = math.cos(phi), math.sin(phi)
    d = np.linalg.norm(p + b @ np.array([[c, s], [-s, c]]) - a, axis=1)
    out = {"a": a, "b": b}
    if with_d:
        out["d"] = d
    if with_p:
        out |= {"p": p, "phi": phi}
    return out


RELPOSE = {
    "relative_pose_from_ranges": Target(
        relpose.relative_pose_from_ranges,
        st.tuples(
            _relpose(False),
            _settings(
                sigma=st.sampled_from([0.01, 0.1]),
                all_solutions=st.booleans(),
                ambiguity_threshold=st.sampled_from([0.0, 1.0, 10.0]),
            ),
        ).map(lambda t: t[0] | t[1]),
    ),
    "linear_relative_pose": Target(relpose.linear_relative_pose, _relpose(False, n_min=6)),
    "relpose_cost": Target(
        relpose.relpose_cost,
        st.tuples(_relpose(True), _settings(sigma=st.just(0.05))).map(lambda t: t[0] | t[1]),
    ),
    "relpose_crlb": Target(
        relpose.relpose_crlb,
        st.tuples(
            _relpose(True, with_d=False),
            st.fixed_dictionaries(
                {"sigma_range": st.sampled_from([0.01, 0.1])},
                optional={"sigma_odometry": st.sampled_from([0.0, 0.01])},
            ),
        ).map(lambda t: t[0] | t[1]),
    ),
}


@given(case(RELPOSE, "valid"))
def test_relpose_valid(fuzz, name_kwargs):
    _run(fuzz, "relpose", RELPOSE, name_kwargs)


# A coordinate of 1e308: the search's scale**4 overflowed (OverflowError).
FOUND_13 = (
    "relative_pose_from_ranges",
    {"a": [[0, 0], [1e308, 0], [0, 1]], "b": np.zeros((3, 2)), "d": [1.0, 1.0, 1.0]},
)


# sigma = 1e308 (1e-300): the ML weights became 0 (inf), their sum a divisor
# (ZeroDivisionError in a numba kernel; LinAlgError). Four ranges: three take the minimal
# solver, which has no weights.
A4 = [[0.04, -0.04], [0.3, 0.2], [0.7, -0.1], [1.0, 0.4]]
B4 = [[-0.2, -0.4], [0.1, 0.3], [0.5, 0.1], [0.2, 0.9]]
FOUND_34 = ("relative_pose_from_ranges", {"a": A4, "b": B4, "d": [1.75, 1.57, 1.72, 1.24],
            "sigma": 1e308})  # fmt: skip
FOUND_35 = ("relative_pose_from_ranges", {"a": A4, "b": B4, "d": [1.75, 1.57, 1.72, 1.24],
            "sigma": 1e-300})  # fmt: skip

# Odometry of 1e308 m in relpose_crlb: the SVD of the information did not converge.
FOUND_43 = ("relpose_crlb", {"a": [[0.0, -0.08], [1e308, 0.1], [0.3, 0.2]], "b": P3, "p": [2.4,
            -1.5], "phi": 2.6, "sigma_range": 0.01})  # fmt: skip


@given(case(RELPOSE, "values"))
@example(FOUND_43)
@example(FOUND_34)
@example(FOUND_35)
@example(FOUND_13)
def test_relpose_values(fuzz, name_kwargs):
    _run(fuzz, "relpose", RELPOSE, name_kwargs)


# Dicts for arrays: TypeError from numpy's float conversion.
FOUND_14 = ("linear_relative_pose", {"a": {}, "b": np.zeros((6, 2)), "d": np.ones(6)})
FOUND_15 = (
    "relpose_crlb",
    {"a": {}, "b": np.zeros((3, 2)), "p": [1.0, 0.0], "phi": 0.1, "sigma_range": 0.01},
)


@given(case(RELPOSE, "types"))
@example(FOUND_14)
@example(FOUND_15)
def test_relpose_types(fuzz, name_kwargs):
    _run(fuzz, "relpose", RELPOSE, name_kwargs)


# --- bearing --------------------------------------------------------------------------------


@st.composite
def _relative_bearing_embedding(draw):
    """Angles (i, j, k, theta) at node i from j to k, counter-clockwise in [0, 2 pi)."""
    s = draw(scene(3, 6))
    p, n = s["p"], s["n"]
    rows = []
    for i, j, k in draw(
        st.lists(st.permutations(range(n)).map(lambda t: t[:3]), min_size=1, max_size=8)
    ):
        aj = math.atan2(*(p[j] - p[i])[::-1])
        ak = math.atan2(*(p[k] - p[i])[::-1])
        rows.append([i, j, k, (ak - aj) % (2 * np.pi)])
    out = {"n": n, "angles": np.array(rows)}
    if draw(st.booleans()):
        out["weights"] = np.ones(len(rows))
    return out | draw(_settings(extend=st.booleans(), tol=st.sampled_from([0.0, 1e-9])))


@st.composite
def _triangle_angles(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    k = draw(st.integers(1, 4))
    t = rng.dirichlet([1, 1, 1], k) * np.pi
    out = {"theta_i": t[:, 0], "theta_j": t[:, 1]}
    if draw(st.booleans()):
        out["theta_k"] = t[:, 2]
    return out


@st.composite
def _bearing_scene(draw, keys: str, **extra):
    s = draw(scene(2, 6, d=draw(st.sampled_from([2, 3]))))
    s["d"] = s["p"].shape[1]
    s["weights"] = np.ones(len(s["edges"]))
    return {k: s[k] for k in keys.split()} | draw(_settings(**extra))


BEARING = {
    "bearing_constraint_matrix": Target(
        bearing.bearing_constraint_matrix, _bearing_scene("n edges directions weights")
    ),
    "global_bearing_embedding": Target(
        bearing.global_bearing_embedding,
        _bearing_scene("n edges directions d ranges weights", tol=st.sampled_from([0, 1e-6])),
    ),
    "rigid_components": Target(
        bearing.rigid_components, _bearing_scene("n edges directions", tol=st.just(1e-6))
    ),
    "rigid_components_reference": Target(
        bearing.rigid_components_reference, _bearing_scene("n edges directions")
    ),
    "angle_constraint_matrix": Target(
        bearing.angle_constraint_matrix, st.fixed_dictionaries({"theta": st.floats(-7, 7)})
    ),
    "triangle_constraint_matrix": Target(bearing.triangle_constraint_matrix, _triangle_angles()),
    "relative_bearing_embedding": Target(
        bearing.relative_bearing_embedding, _relative_bearing_embedding()
    ),
}


@given(case(BEARING, "valid"))
def test_bearing_valid(fuzz, name_kwargs):
    _run(fuzz, "bearing", BEARING, name_kwargs)


# n = 2**63 - 1: OverflowError making the sparse matrix's shape.
FOUND_16 = (
    "bearing_constraint_matrix",
    {"n": 2**63 - 1, "edges": [[0, 1]], "directions": [[1.0, 0.0, 0.0]]},
)


# tol = 1e308: tol**2 raised OverflowError; a weight or a direction entry of 1e308: the
# normal matrix (or the row norm) overflowed and the eigen-solver did not converge
# (LinAlgError).
E3 = [[0, 1], [1, 2], [2, 0]]
D3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-0.6, -0.8, 0.0]]
FOUND_39 = ("global_bearing_embedding", {"n": 3, "edges": E3, "directions": D3, "d": 3,
            "tol": 1e308})  # fmt: skip
FOUND_40 = ("global_bearing_embedding", {"n": 3, "edges": E3, "directions": D3, "d": 3,
            "weights": [1.0, 1e308, 1.0]})  # fmt: skip
FOUND_41 = ("global_bearing_embedding", {"n": 3, "edges": E3, "d": 3,
            "directions": [[1e308, 0.0, 0.0], [0.0, 1.0, 0.0], [-0.6, -0.8, 0.0]]})  # fmt: skip


@given(case(BEARING, "values"))
@example(FOUND_39)
@example(FOUND_40)
@example(FOUND_41)
@example(FOUND_16)
def test_bearing_values(fuzz, name_kwargs):
    _run(fuzz, "bearing", BEARING, name_kwargs)


# n = None passed validate_edges (its "no node count" mode): TypeError further on.
FOUND_17 = (
    "rigid_components_reference",
    {"n": None, "edges": [[1, 0]], "directions": [[1.0, 0.0]]},
)
# A dict for the directions: TypeError.
FOUND_18 = ("bearing_constraint_matrix", {"n": 5, "edges": [[1, 0]], "directions": {}})


# An array as d: its repr made a message of several lines.
FOUND_42 = ("global_bearing_embedding", {"n": 3, "edges": E3, "directions": D3,
            "d": -1e8 * np.ones((1, 4))})  # fmt: skip


@given(case(BEARING, "types"))
@example(FOUND_42)
@example(FOUND_17)
@example(FOUND_18)
def test_bearing_types(fuzz, name_kwargs):
    _run(fuzz, "bearing", BEARING, name_kwargs)


# --- graphs ---------------------------------------------------------------------------------


def _bounds(draw) -> dict:
    """Keyword bounds of validate_number: above or at_least, and at_most."""
    low = draw(st.sampled_from([None, 0.0, -1.0]))
    out = {} if low is None else {draw(st.sampled_from(["above", "at_least"])): low}
    return out | draw(_settings(at_most=st.sampled_from([1.0, 10.0])))


@st.composite
def _validate_number(draw):
    value = draw(st.floats() | st.integers() | st.sampled_from([np.float32(0.5), np.int8(3)]))
    return {"value": value, "name": "tol"} | _bounds(draw)


@st.composite
def _validate_count(draw):
    return {"value": draw(st.integers(-5, 50)), "name": "max_iters"} | draw(
        _settings(minimum=st.integers(0, 3), maximum=st.integers(10, 60))
    )


@st.composite
def _valid_graph(draw, n_min: int = 1, values: bool = False):
    n = draw(st.integers(n_min, 8))
    out = {"n": n, "edges": draw(graph(n)) if n > 1 else np.zeros((0, 2), dtype=np.int64)}
    if values:
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        out["values"] = rng.normal(size=len(out["edges"]))
    return out


def _cycle_basis_ok(basis, kwargs) -> None:
    """A cycle basis is orthogonal to the incidence matrix and has the cycle rank."""
    n, e = kwargs["n"], kwargs["edges"]
    B = graphs.incidence_matrix(n, e)
    rank = len(e) - n + graphs.connected_components(n, e).count
    assert basis.matrix.shape == (rank, len(e))
    assert rank == 0 or abs(basis.matrix @ B).max() == 0


def _path_sums(n, edges, values):
    return graphs.path_sums(graphs.spanning_forest(n, edges), values)


def _path_sums_ok(sums, kwargs) -> None:
    """Along tree paths the sums of ``B theta`` telescope to ``theta - theta[root]``."""
    n, e = kwargs["n"], kwargs["edges"]
    forest = graphs.spanning_forest(n, e)
    theta = np.arange(n, dtype=float) ** 1.5
    back = graphs.path_sums(forest, graphs.incidence_matrix(n, e) @ theta)
    comps = graphs.connected_components(n, e)
    root_of = {int(comps.labels[r]): r for r in forest.roots}
    roots = np.array([root_of[int(c)] for c in comps.labels])
    np.testing.assert_allclose(back, theta - theta[roots], atol=1e-9)
    assert sums.shape == (n,)


GRAPHS = {
    "validate_number": Target(graphs.validate_number, _validate_number(), inputs="value"),
    "validate_count": Target(graphs.validate_count, _validate_count(), inputs="value"),
    "validate_node_count": Target(
        graphs.validate_node_count,
        st.fixed_dictionaries({"n": st.integers(-2, 10)}, optional={"minimum": st.integers(0, 3)}),
        inputs="n",
    ),
    "validate_edges": Target(
        graphs.validate_edges,
        st.tuples(
            _valid_graph(),
            _settings(
                allow_empty=st.booleans(), allow_duplicates=st.booleans(), min_nodes=st.just(1)
            ),
        ).map(lambda t: t[0] | t[1]),
        inputs="n edges",
    ),
    "validate_weights": Target(
        graphs.validate_weights,
        st.integers(0, 5).flatmap(
            lambda m: st.fixed_dictionaries(
                {"weights": st.just(np.ones(m)), "m": st.just(m)},
                optional={"scalar": st.booleans()},
            )
        ),
        inputs="weights",
    ),
    "disk_graph": Target(
        graphs.disk_graph,
        st.tuples(st.integers(1, 8).flatmap(positions), st.sampled_from([0.5, 2.0, 20.0])).map(
            lambda t: {"positions": t[0], "radius": t[1]}
        ),
    ),
    # Documented to take validated edges: only valid graphs, results checked.
    "orient_edges": Target(
        graphs.orient_edges, _valid_graph().map(lambda kw: {"edges": kw["edges"]}), junk=False
    ),
    "incidence_matrix": Target(graphs.incidence_matrix, _valid_graph(), junk=False),
    "adjacency_matrix": Target(graphs.adjacency_matrix, _valid_graph(), junk=False),
    "connected_components": Target(graphs.connected_components, _valid_graph(), junk=False),
    "spanning_forest": Target(graphs.spanning_forest, _valid_graph(), junk=False),
    "path_sums": Target(_path_sums, _valid_graph(values=True), junk=False, check=_path_sums_ok),
    "triangles": Target(graphs.triangles, _valid_graph(), junk=False),
    "fundamental_cycle_basis": Target(
        graphs.fundamental_cycle_basis, _valid_graph(), junk=False, check=_cycle_basis_ok
    ),
    "minimum_cycle_basis": Target(
        graphs.minimum_cycle_basis, _valid_graph(), junk=False, check=_cycle_basis_ok
    ),
    "cycle_basis": Target(
        graphs.cycle_basis,
        st.tuples(_valid_graph(), st.sampled_from(["fundamental", "minimum"])).map(
            lambda t: t[0] | {"kind": t[1]}
        ),
        junk=False,
        check=_cycle_basis_ok,
    ),
}


@given(case(GRAPHS, "valid"))
def test_graphs_valid(fuzz, name_kwargs):
    _run(fuzz, "graphs", GRAPHS, name_kwargs)


@given(case(GRAPHS, "values"))
def test_graphs_values(fuzz, name_kwargs):
    _run(fuzz, "graphs", GRAPHS, name_kwargs)


# A complex position and a dict of weights: TypeError.
FOUND_19 = ("disk_graph", {"positions": 1j, "radius": 1.0})
FOUND_20 = ("validate_weights", {"weights": {}, "m": 0})


# Positions of shape (0, 0): the k-d tree read out of bounds (IndexError).
FOUND_31 = ("disk_graph", {"positions": np.zeros((0, 0)), "radius": 0.5})


@given(case(GRAPHS, "types"))
@example(FOUND_31)
@example(FOUND_19)
@example(FOUND_20)
def test_graphs_types(fuzz, name_kwargs):
    _run(fuzz, "graphs", GRAPHS, name_kwargs)


# --- team_data and team_localization -------------------------------------------------------

STREAM_NAMES = list(team_data.STREAMS)


@st.composite
def team_run(draw, t_max: int = 10):
    """A small team's model arguments, true poses (T, N, 4) and tick times."""
    n = draw(st.integers(1, 3))
    T = draw(st.integers(2, t_max))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kinds = tuple(draw(st.lists(st.sampled_from(["ground", "air"]), min_size=n, max_size=n)))
    start = rng.uniform(-1.5, 1.5, (n, 4))
    start[:, 2] = np.where(np.array(kinds) == "air", 1.0, 0.0)
    step = np.zeros((T, n, 4))
    step[1:, :, 0] = 0.02
    step[1:, :, 3] = rng.uniform(-0.05, 0.05, (T - 1, n))
    poses = start + np.cumsum(step, axis=0)
    landmarks = rng.uniform(-2, 2, (draw(st.integers(0, 3)), 3))
    return {"kinds": kinds, "landmarks": landmarks, "poses": poses, "times": 0.1 * np.arange(T)}


def _streams(run: dict, **options) -> dict:
    """The run's noise-free measurement streams (team_data.synthesize) as arrays."""
    model = team_data.TeamModel(kinds=run["kinds"], landmarks=run["landmarks"])
    data = team_data.synthesize(model, run["poses"], run["times"], **options)
    return {name: getattr(data, name) for name in STREAM_NAMES}


def _team_data(kinds, landmarks, times, n_robots, **streams):
    """TeamModel and TeamData built and checked against each other (the constructors and
    ``validate`` are the boundary)."""
    model = team_data.TeamModel(kinds=kinds, landmarks=landmarks)
    data = team_data.TeamData(times=times, n_robots=n_robots, **streams)
    data.validate(model)
    return model, data


def _validated_ok(model_data, kwargs) -> None:
    """What validate accepts is finite (an infinite sigma_elevation: elevation not measured)
    and indexes the team and the tick grid."""
    model, data = model_data
    for name in STREAM_NAMES:
        rows = getattr(data, name)
        for field in rows.dtype.names:
            values = rows[field]
            if field == "sigma_elevation":
                assert not np.any(np.isnan(values)), (name, field)
            elif rows.dtype[field].base.kind == "f":
                assert np.all(np.isfinite(values)), (name, field)
        assert np.all((rows["tick"] >= 0) & (rows["tick"] < data.n_ticks)), name


@st.composite
def _team_data_kwargs(draw):
    run = draw(team_run())
    out = {"kinds": run["kinds"], "landmarks": run["landmarks"], "times": run["times"]}
    return out | {"n_robots": len(run["kinds"])} | _streams(run)


def _ties(kinds, landmarks, times, n_robots, frame, reference, **streams):
    model, data = _team_data(kinds, landmarks, times, n_robots, **streams)
    return team_data.tie_ticks(data, model, frame, reference)


def _without(kinds, landmarks, times, n_robots, drop, robots, **streams):
    model, data = _team_data(kinds, landmarks, times, n_robots, **streams)
    return data.without(drop, robots)


def _at_tick(kinds, landmarks, times, n_robots, tick, **streams):
    model, data = _team_data(kinds, landmarks, times, n_robots, **streams)
    return data.at_tick(tick)


@st.composite
def _check_rows(draw):
    run = draw(team_run())
    streams = _streams(run)
    name = draw(st.sampled_from(STREAM_NAMES))
    n_lm = len(run["landmarks"])
    return {
        "stream": name,
        "rows": streams[name],
        "n_robots": len(run["kinds"]),
        "n_landmarks": n_lm,
    }


@st.composite
def _synthesize(draw):
    run = draw(team_run())
    return {
        "model": team_data.TeamModel(kinds=run["kinds"], landmarks=run["landmarks"]),
        "poses": run["poses"],
        "times": run["times"],
    } | draw(
        _settings(
            rng=st.integers(0, 9).map(np.random.default_rng),
            sigma_bearing=SMALL_POSITIVE,
            sigma_range=SMALL_POSITIVE,
            odometry_sigma=st.just((0.001, 0.001)),
            max_range=st.sampled_from([0.5, 3.0, math.inf]),
            streams=st.sets(st.sampled_from(STREAM_NAMES), min_size=1).map(tuple),
            outlier_rate=st.sampled_from([0.0, 0.1]),
        )
    )


TEAM_DATA = {
    "TeamModel": Target(
        team_data.TeamModel,
        team_run()
        .map(lambda r: {"kinds": r["kinds"], "landmarks": r["landmarks"]})
        .flatmap(
            lambda kw: st.fixed_dictionaries(
                {k: st.just(v) for k, v in kw.items()},
                optional={
                    "ground_z": st.just(np.zeros(len(kw["kinds"]))),
                    "eye_dz": st.just(np.full(len(kw["kinds"]), 0.05)),
                },
            )
        ),
    ),
    "TeamData.validate": Target(_team_data, _team_data_kwargs(), check=_validated_ok),
    "TeamData.at_tick": Target(
        _at_tick, _team_data_kwargs().map(lambda kw: kw | {"tick": len(kw["times"]) - 1})
    ),
    "TeamData.without": Target(
        _without,
        st.tuples(
            _team_data_kwargs(),
            st.lists(st.sampled_from(STREAM_NAMES), max_size=2).map(tuple),
            st.lists(st.integers(0, 2), max_size=2).map(tuple),
        ).map(lambda t: t[0] | {"drop": t[1], "robots": t[2]}),
    ),
    "tie_ticks": Target(
        _ties,
        st.tuples(_team_data_kwargs(), st.sampled_from(["world", "team"])).map(
            lambda t: t[0] | {"frame": t[1], "reference": 0}
        ),
    ),
    "check_rows": Target(team_data.check_rows, _check_rows()),
    "empty_rows": Target(
        team_data.empty_rows,
        st.fixed_dictionaries({"stream": st.sampled_from(STREAM_NAMES), "n": st.integers(0, 5)}),
    ),
    "synthesize": Target(team_data.synthesize, _synthesize()),
}


@given(case(TEAM_DATA, "valid"))
def test_team_data_valid(fuzz, name_kwargs):
    _run(fuzz, "team_data", TEAM_DATA, name_kwargs)


# 2**31 rows: MemoryError (136 GiB).
FOUND_21 = ("empty_rows", {"stream": "landmark_bearings", "n": 2**31})


# A NaN in an odometry delta (a sub-array field) passed validate: its dtype's kind is "V",
# not "f", so check_rows never looked at it; the estimates became NaN.
NAN_DELTA = team_data.empty_rows("odometry", 1)
NAN_DELTA["tick"], NAN_DELTA["delta"] = 1, [0.01, 0.02, math.nan, 0.03]
FOUND_32 = (
    "TeamData.validate",
    {"kinds": ("ground",), "landmarks": np.zeros((0, 3)), "times": np.array([0.0, 0.1]),
     "n_robots": 1, "odometry": NAN_DELTA},
)  # fmt: skip


@given(case(TEAM_DATA, "values"))
@example(FOUND_32)
@example(FOUND_21)
def test_team_data_values(fuzz, name_kwargs):
    _run(fuzz, "team_data", TEAM_DATA, name_kwargs)


# Each an undocumented exception before the fix: TypeError (kinds None, stream unhashable,
# n None, rows a list), IndexError (scalar landmarks), KeyError (unknown stream).
FOUND_22 = ("TeamModel", {"kinds": None})
FOUND_23 = ("TeamModel", {"kinds": ("ground", "air"), "landmarks": 2.5})
FOUND_24 = ("empty_rows", {"stream": np.zeros(0), "n": 1})
FOUND_25 = ("empty_rows", {"stream": "odometry", "n": None})
FOUND_26 = (
    "check_rows",
    {"stream": -2, "rows": team_data.empty_rows("ranges", 1), "n_robots": 2, "n_landmarks": 0},
)
FOUND_27 = (
    "check_rows",
    {
        "stream": "ranges",
        "rows": team_data.empty_rows("ranges", 1).tolist(),
        "n_robots": 2,
        "n_landmarks": 0,
    },
)
FOUND_28 = ("synthesize", {"model": None, "poses": np.zeros((2, 1, 4)), "times": [0.0, 0.1]})
FOUND_29 = (
    "synthesize",
    {
        "model": team_data.TeamModel(kinds=("ground",)),
        "poses": np.zeros((2, 1, 4)),
        "times": [0.0, 0.1],
        "odometry_sigma": -3,
    },
)


@given(case(TEAM_DATA, "types"))
@example(FOUND_22)
@example(FOUND_23)
@example(FOUND_24)
@example(FOUND_25)
@example(FOUND_26)
@example(FOUND_27)
@example(FOUND_28)
@example(FOUND_29)
def test_team_data_types(fuzz, name_kwargs):
    _run(fuzz, "team_data", TEAM_DATA, name_kwargs)


CONFIG_FIELDS = {
    "window": st.integers(2, 6),
    "iterations": st.integers(1, 2),
    "relinearize": st.sampled_from([0.0, 0.01]),
    "robust": st.sampled_from(["huber", "cauchy", "none"]),
    "robust_scale": st.sampled_from([1.0, 2.5]),
    "odometry_robust_scale": st.sampled_from([3.0, math.inf]),
    "gate_probability": st.sampled_from([0.99, 0.999, 1.0]),
    "frame": st.sampled_from(["auto", "world", "team"]),
    "reference": st.integers(0, 2),
    "fallback_speed": st.sampled_from([0.1, 0.5]),
    "kidnap_window": st.integers(1, 12),
    "kidnap_fraction": st.sampled_from([0.5, 1.0]),
    "keyframe_every": st.integers(1, 3),
}


def _localize(kinds, landmarks, times, n_robots, method, smooth, **arrays):
    """localize_team on arrays and settings: the model, the data and the LocalizerConfig
    (its fields given as ``cfg_<field>``, so each one gets junk on its own) are built here;
    their constructors are part of the boundary."""
    config = {k[4:]: arrays.pop(k) for k in list(arrays) if k.startswith("cfg_")}
    model, data = _team_data(kinds, landmarks, times, n_robots, **arrays)
    return tl.localize_team(model, data, method, tl.LocalizerConfig(**config), smooth=smooth)


def _localized_ok(result, kwargs) -> None:
    """An estimate has a row per tick and robot, finite where localized."""
    T, n = np.size(kwargs["times"]), kwargs["n_robots"]  # TeamData flattens the times
    assert result.positions.shape == (T, n, 3)
    assert np.all(np.isfinite(result.positions[result.localized]))


@st.composite
def _localize_kwargs(draw):
    kw = draw(_team_data_kwargs())
    config = draw(st.fixed_dictionaries({}, optional=CONFIG_FIELDS))
    config["reference"] = min(config.get("reference", 0), kw["n_robots"] - 1)
    method = draw(st.sampled_from(list(tl.METHODS)))
    kw |= {"method": method, "smooth": draw(st.booleans())}
    return kw | {f"cfg_{k}": v for k, v in config.items()}


@st.composite
def _config_kwargs(draw):
    return draw(st.fixed_dictionaries({}, optional=CONFIG_FIELDS))


TEAM_LOCALIZATION = {
    "LocalizerConfig": Target(tl.LocalizerConfig, _config_kwargs()),
    "localize_team": Target(_localize, _localize_kwargs(), check=_localized_ok),
}


@given(case(TEAM_LOCALIZATION, "valid"))
def test_team_localization_valid(fuzz, name_kwargs):
    _run(fuzz, "team_localization", TEAM_LOCALIZATION, name_kwargs)


@given(case(TEAM_LOCALIZATION, "values"))
def test_team_localization_values(fuzz, name_kwargs):
    _run(fuzz, "team_localization", TEAM_LOCALIZATION, name_kwargs)


@given(case(TEAM_LOCALIZATION, "types"))
def test_team_localization_types(fuzz, name_kwargs):
    _run(fuzz, "team_localization", TEAM_LOCALIZATION, name_kwargs)


# Bugs this fuzzer found in the localizer, each pinned: LocalizerConfig compared fields with
# numbers before it checked their type (None, strings, arrays: TypeError), accepted
# non-integer iteration counts and references (TypeError, IndexError later) and windows of
# any length (2**31: MemoryError); localize_team tested an unhashable method with `in`
# (TypeError); the cold start divided by zero in a numba kernel on a valid run.
FOUND_CONFIGS = [
    {"window": None},
    {"gate_probability": "0.9"},
    {"robust_scale": np.array(["a"])},
    {"iterations": 1.5},
    {"reference": 0.5},
    {"window": 2**31},
    {"odometry_robust_scale": -math.inf},
    {"cold_start": "default"},
]


@pytest.mark.parametrize("config", FOUND_CONFIGS, ids=[next(iter(c)) for c in FOUND_CONFIGS])
def test_found_localizer_config_bugs(config):
    name = next(iter(config))
    with pytest.raises(ValueError, match=rf"^LocalizerConfig\.{name}: must be "):
        tl.LocalizerConfig(**config)


def test_found_localizer_config_huge_threshold_accepted():
    """An int beyond int64 (np.isfinite raised TypeError) is a valid, huge threshold."""
    assert tl.LocalizerConfig(relinearize=10**20).relinearize == 1e20


def test_found_unhashable_method_bug():
    model = team_data.TeamModel(kinds=("ground",))
    data = team_data.TeamData(times=np.arange(3) * 0.1, n_robots=1)
    with pytest.raises(ValueError, match="^method: must be one of"):
        tl.localize_team(model, data, method=np.array(["ekf"]))


@pytest.mark.parametrize("method", tl.METHODS)
def test_found_cold_start_division_by_zero(method):
    """A valid noise-free run (an aerial and a ground robot, 7 ticks, no landmarks) put a
    cold-start seed straight above the other robot, where the azimuth is undefined: the
    Gauss-Newton step divided by zero inside a numba kernel. Now the factor is NaN there and
    the seed is rejected; the reference robot is placed and the run completes."""
    model = team_data.TeamModel(kinds=("air", "ground"))
    rng = np.random.default_rng(13)
    start = rng.uniform(-1.5, 1.5, (2, 4))
    start[:, 2] = [1.0, 0.0]
    step = np.zeros((7, 2, 4))
    step[1:, :, 0] = 0.02
    step[1:, :, 3] = rng.uniform(-0.05, 0.05, (6, 2))
    data = team_data.synthesize(model, start + np.cumsum(step, axis=0), 0.1 * np.arange(7))
    result = tl.localize_team(model, data, method)
    assert result.localized[:, 0].all()
    assert np.all(np.isfinite(result.positions[result.localized]))


def test_found_smoother_on_no_ticks():
    """A run of zero ticks smoothed: empty arrays (np.stack of no blocks raised)."""
    model = team_data.TeamModel(kinds=("ground",))
    data = team_data.TeamData(times=np.zeros(0), n_robots=1)
    result = tl.localize_team(model, data, "smoother", smooth=True)
    assert result.smoothed_positions.shape == (0, 1, 3) and result.lagged_yaw.shape == (0, 1)


def test_found_config_of_the_wrong_type():
    """A dict as config (found by an outside tester) raised AttributeError."""
    model = team_data.TeamModel(kinds=("ground",))
    data = team_data.TeamData(times=np.arange(3) * 0.1, n_robots=1)
    with pytest.raises(ValueError, match="^config: must be a LocalizerConfig or None, got"):
        tl.localize_team(model, data, "smoother", {"window": 5})
