"""Fuzzing the scenario loader: generated dicts and TOML files either load or raise
``ScenarioError`` (a ``ValueError``; ``FileNotFoundError`` only for missing paths).

The cases start from real scenarios (the shipped files, raw and resolved) and mutate them -
a value replaced by an edge-case number or by junk of any type, a key dropped or added - so
that most of them get deep into the validation instead of failing at the first key; fully
random tables, TOML text and damaged bytes cover the parser itself.
"""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from teamloc.sim.scenario import ScenarioError, load_scenario, scenario_names, scenario_path

BOUNDARY = "scenario"
DOCUMENTED = (ScenarioError,)  # FileNotFoundError is only for paths that do not exist


def _raw(name: str) -> dict:
    return tomllib.loads(scenario_path(name).read_text())


# Raw files exercise the defaults and random layouts; resolved ones (explicit walls, pillars,
# poses, every sensor table) put a value at every key the loader reads.
BASES = [_raw(n) for n in scenario_names()] + [load_scenario(n).to_dict() for n in scenario_names()]

# Numbers at and around the loader's limits (MAX_PHYSICS_DT 0.01 s, MAX_ROBOTS and
# MAX_OBSTACLES 1000, probabilities [0, 1), fields of view (0, 360]) and the float/int edges.
EDGE_NUMBERS = st.sampled_from(
    [0, 1, -1, 2, 3, 4, 1000, 1001, 10**6, 2**63, -(2**63), 2**64, 10**400]
    + [0.0, -0.0, 0.5, 0.999999, 1.0, 0.005, 0.01, 0.0100001, 360.0, 360.1, 1e-3, 0.02]
    + [5e-324, 1e-300, 1e300, 1.7976931348623157e308, math.inf, -math.inf, math.nan]
)
NUMBERS = EDGE_NUMBERS | st.integers() | st.floats()
SCALARS = NUMBERS | st.booleans() | st.text(max_size=20) | st.none()
# Anything a TOML parser (or a Python caller) can put at a key: scalars, lists, tables,
# tuples, nested a few levels.
JUNK = st.recursive(
    SCALARS,
    lambda inner: (
        st.lists(inner, max_size=5)
        | st.tuples(inner, inner)
        | st.dictionaries(st.text(max_size=10), inner, max_size=4)
    ),
    max_leaves=12,
)


def _paths(node, prefix=()):
    """Every key path into a nested dict/list, the root included."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            yield from _paths(v, (*prefix, k))


def _parent(root, path):
    node = root
    for key in path[:-1]:
        node = node[key]
    return node


@st.composite
def mutated(draw) -> dict:
    """A base scenario with 1-4 mutations at random key paths."""
    scenario = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.sampled_from([1, 1, 2, 3, 4]))):
        paths = [p for p in _paths(scenario) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _parent(scenario, path), path[-1]
        value = parent[key]
        op = draw(st.sampled_from(["nudge", "nudge", "number", "junk", "drop", "add", "grow"]))
        if op == "nudge" and isinstance(value, int | float) and not isinstance(value, bool):
            # A plausible value near the old one: most such scenarios still load, and those
            # that do not fail deep in the checks (overlaps, packing, rates).
            factor = draw(st.sampled_from([0.5, 0.9, 1.1, 1.5, 2, 10, -1]))
            parent[key] = type(value)(value * factor) if factor != -1 else -value
        elif op in ("number", "nudge"):
            parent[key] = draw(NUMBERS)
        elif op == "junk":
            parent[key] = draw(JUNK)
        elif op == "drop":
            del parent[key]
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.text(max_size=10))] = draw(JUNK)
        elif op == "grow" and isinstance(parent[key], list):
            # A list one longer or shorter than the count it must match (poses, offsets).
            lst = parent[key]
            if lst and draw(st.booleans()):
                lst.pop()
            else:
                lst.append(copy.deepcopy(lst[0]) if lst else draw(JUNK))
    return scenario


def _check(fuzz, source) -> None:
    """The property; a scenario that loads is a world that can be built - every robot at a
    finite pose inside the arena, finite obstacles - and round-trips through ``to_dict``."""
    sc = fuzz(BOUNDARY, lambda: load_scenario(source), DOCUMENTED, quiet=True)
    if isinstance(sc, BaseException):
        return
    assert sc.n_ticks >= 1
    half = np.asarray(sc.layout.size) / 2
    assert np.all(np.isfinite(half)) and np.isfinite(sc.layout.height)
    for robot in sc.robots:
        assert np.all(np.isfinite(robot.pose)), robot
        assert np.all(np.abs(robot.pose[:2]) <= half), robot
    for part in (sc.layout.walls, sc.layout.pillars, sc.layout.landmarks):
        assert np.all(np.isfinite(part))
    again = load_scenario(sc.to_dict())
    assert again.to_dict() == sc.to_dict()


# Found by this fuzzer: each took 20-60 s (placement loops in Python over every obstacle).
DENSE_PILLARS = {
    "arena": {"kind": "pillars", "size": [16, 16], "n_pillars": 1000, "pillar_radius": [0.1, 0.1]},
    "robots": [{"kind": "epuck"}],
}
MANY_WALLS = {
    "arena": {"kind": "walls", "size": [1e4, 1e4], "n_walls": 1000},
    "robots": [{"kind": "epuck", "count": 1000}],
}


# Found by this fuzzer: a 400-digit integer (TOML integers are unbounded) raised
# OverflowError in the number check.
HUGE_INTEGER = {"duration": 10**400, "robots": [{"kind": "epuck"}]}
# A physics step of 5e-324 s: the steps per control period overflowed (OverflowError).
TINY_STEP = {"physics_dt": 5e-324, "robots": [{"kind": "epuck"}]}
# An arena of 1e308 m: its area overflowed (RuntimeWarning), random walls had zero length.
HUGE_ARENA = {"arena": {"kind": "walls", "size": [1e308, 1e308]}, "robots": [{"kind": "epuck"}]}
# A duration of 1e308 s loaded, then n_ticks overflowed (OverflowError).
ENDLESS = {"duration": 1e308, "robots": [{"kind": "epuck"}]}


@given(mutated())
@example(DENSE_PILLARS)
@example(MANY_WALLS)
@example(HUGE_INTEGER)
@example(TINY_STEP)
@example(ENDLESS)
@example(HUGE_ARENA)
def test_mutated_scenario_dicts(fuzz, scenario):
    _check(fuzz, scenario)


TOP_KEYS = ["seed", "name", "duration", "physics_dt", "control_rate", "sensing_rate"]
TOP_KEYS += ["arena", "robots", "sensors", "recording"]


# Found by this fuzzer: an unknown key "\n" made a message of two lines; a Python dict with
# both int and str keys made sorting the unknown keys raise TypeError.
@given(st.dictionaries(st.sampled_from(TOP_KEYS) | st.text(max_size=8), JUNK, max_size=6))
@example({"arena": {"\n": 1}, "robots": [{"kind": "epuck"}]})
@example({1: 2, "x": 3, "robots": [{"kind": "epuck"}]})
def test_random_scenario_tables(fuzz, scenario):
    _check(fuzz, scenario)


def _toml(value) -> str:
    """``value`` as a TOML inline value (JSON-like strings are valid TOML basic strings)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)  # inf, -inf, 1e+300: valid TOML
    if isinstance(value, str):
        return '"' + "".join(_toml_char(c) for c in value) + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml(str(k))} = {_toml(v)}" for k, v in value.items()) + "}"
    return '""'  # None: TOML has no null


def _toml_char(c: str) -> str:
    if c in '"\\':
        return "\\" + c
    if ord(c) < 0x20 or ord(c) == 0x7F:
        return f"\\u{ord(c):04x}"
    if 0xD800 <= ord(c) <= 0xDFFF:
        return "?"  # a lone surrogate cannot be written as UTF-8
    return c


def _dumps(scenario: dict) -> str:
    return "".join(f"{_toml(str(k))} = {_toml(v)}\n" for k, v in scenario.items())


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("scenario_fuzz")


@given(mutated())
def test_mutated_scenario_files(fuzz, folder, scenario):
    path = folder / "case.toml"
    path.write_text(_dumps(scenario), encoding="utf-8")
    _check(fuzz, path)


@st.composite
def damaged_bytes(draw) -> bytes:
    """A shipped file's bytes with a few bytes flipped, cut or inserted."""
    data = bytearray(scenario_path(draw(st.sampled_from(scenario_names()))).read_bytes())
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(data)))
        op = draw(st.sampled_from(["flip", "cut", "insert"]))
        if op == "flip" and at < len(data):
            data[at] = draw(st.integers(0, 255))
        elif op == "cut":
            del data[at : at + draw(st.integers(1, 40))]
        else:
            data[at:at] = draw(st.binary(min_size=1, max_size=8) | st.sampled_from([b"[", b"{"]))
    return bytes(data)


@given(damaged_bytes() | st.binary(max_size=200))
@example(b"a = " + b"[" * 5000)  # deep nesting: tomllib's RecursionError
@example(b"\xff\xfe not utf-8")
@example(b"")
def test_damaged_scenario_files(fuzz, folder, data):
    path = folder / "damaged.toml"
    path.write_bytes(data)
    _check(fuzz, path)


def test_missing_file_is_file_not_found(folder):
    # The one documented non-ScenarioError: a path (not a shipped name) that does not exist.
    with pytest.raises(FileNotFoundError):
        load_scenario(folder / "no_such.toml")
