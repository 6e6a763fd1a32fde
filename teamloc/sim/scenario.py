"""Scenario files (TOML) → a validated, fully resolved :class:`Scenario`.

Every key is checked before anything is simulated: unknown keys, wrong types, non-positive
rates or ranges, robots overlapping each other or the obstacles or leaving the arena, a
quadrotor altitude above the arena's height — each raises :class:`ScenarioError` (a
``ValueError``) whose message starts with the dotted key, e.g. ``robots[1].altitude``.

Random parts (pillars and walls when the arena kind asks for them but lists none, robot poses
when none are listed) are drawn from the scenario seed's ``layout`` stream and then written
into the resolved scenario, so ``Scenario.to_dict()`` reproduces the same world without
randomness. The keys and their meaning are documented in the README ("Scenario files").
"""

from __future__ import annotations

import importlib.resources
import itertools
import math
import os
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from teamloc.models.scene import (
    EPUCK_EYE,
    EPUCK_REST_HEIGHT,
    FOOTPRINT_RADIUS,
    ArenaLayout,
    RobotPlacement,
)
from teamloc.sim.config import (
    NoiseConfig,
    ScenarioError,
    Table,
    boolean,
    choice,
    integer,
    nonnegative,
    positive,
    positive_int,
    read_settings,
    rows,
    string,
    vector,
)
from teamloc.sim.line_of_sight import DEFAULT_LINE_OF_SIGHT_BACKEND, LINE_OF_SIGHT_BACKENDS
from teamloc.sim.registry import SEED_STREAMS, SENSORS
from teamloc.sim.streams import PRECISIONS

__all__ = [
    "NoiseConfig",
    "RobotConfig",
    "Scenario",
    "ScenarioError",
    "SensorsConfig",
    "load_scenario",
    "scenario_names",
    "scenario_path",
    "seed_streams",
]

ROBOT_KINDS = ("epuck", "quadrotor")
MOTIONS = {
    "epuck": ("static", "random_waypoints", "waypoints", "formation"),
    "quadrotor": ("static", "hover", "random_waypoints", "waypoints"),
}
DEFAULT_MOTION = {"epuck": "static", "quadrotor": "hover"}
DEFAULT_SPEED = {"epuck": 0.1, "quadrotor": 0.3}  # m/s
MAX_SPEED = {"epuck": 0.129, "quadrotor": 1.0}  # m/s: e-puck 1000 steps/s; quadrotor chosen
ARENA_KINDS = ("open", "walls", "pillars")
# The largest step at which the kinematics stay accurate (benchmarks/bench_sim.py, dt sweep:
# wheel-speed kinematics within 0.1 %, dead reckoning 3 mm / 0.6 deg off after 10 s, quadrotor
# hover within 1 mm); 2 ms is a third as far off but costs 2.5x the physics.
DEFAULT_PHYSICS_DT = 0.005
# Above this step the e-puck's wheel contacts sink into the floor (measured: 2 mm at
# 0.02 s, 24 mm - through the floor - at 0.05 s; at 0.01 s the motion equals the default's).
MAX_PHYSICS_DT = 0.01
# Simulated time: 11.6 days, weeks of computing at the default step. A larger duration
# (1e308 s) loaded and then overflowed n_ticks.
MAX_DURATION = 1e6
# An arena's sides and height [m]: a sports field fits. Beyond some 1e150 m its area
# overflowed (numpy warnings, inf free floor), and at 1e308 m random walls collapsed to
# zero length (1 m is below the float spacing there).
MAX_ARENA_SIZE = 1000.0
MAX_SCENARIO_BYTES = 1 << 20  # a scenario is a few kB; anything near this is not one
MAX_ROBOTS = 1000
MAX_OBSTACLES = 1000  # random walls / pillars each
# Random sequential placement of disks jams near 55 % of the area; beyond half, placing
# fails after a long search, so such scenarios are refused before it starts.
MAX_PACKING = 0.5


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """One independent seed sequence per component from one seed.

    The components are :data:`teamloc.sim.registry.SEED_STREAMS`: ``layout``, ``motion``, then
    one per distinct sensor generator, in ``SeedSequence.spawn`` order (append-only, so adding
    a sensor never changes another component's draws).

    Parameters
    ----------
    seed : int
        The scenario seed.

    Returns
    -------
    dict
        Component name -> :class:`numpy.random.SeedSequence`.
    """
    children = np.random.SeedSequence(seed).spawn(len(SEED_STREAMS))
    return dict(zip(SEED_STREAMS, children, strict=True))


# --- configuration records -----------------------------------------------------------------
class SensorsConfig(Mapping[str, Any]):
    """The resolved ``[sensors.<section>]`` tables, one settings record per registered sensor.

    Read a sensor's settings as an attribute or by section: ``cfg.range.max_range`` or
    ``cfg["range"].max_range``. Iterating gives the sections in registry order. The one
    setting of the whole suite, ``line_of_sight_backend``, is an attribute; it is how line
    of sight is computed, not part of the world (both backends give the same visibility),
    so it takes no part in equality or :meth:`to_dict`.

    Parameters
    ----------
    settings : mapping, optional
        Section -> settings record; sections not given get their defaults.
    line_of_sight_backend : str, optional
        How line of sight is computed: ``"analytic"`` or ``"mujoco"`` (``mj_multiRay``).

    Raises
    ------
    KeyError
        A section no registered sensor has.
    ValueError
        An unknown line-of-sight backend.
    """

    def __init__(
        self,
        settings: Mapping[str, Any] | None = None,
        line_of_sight_backend: str = DEFAULT_LINE_OF_SIGHT_BACKEND,
    ) -> None:
        if line_of_sight_backend not in LINE_OF_SIGHT_BACKENDS:
            raise ValueError(f"SensorsConfig: unknown backend {line_of_sight_backend!r}")
        self.line_of_sight_backend = line_of_sight_backend
        given = dict(settings or {})
        unknown = sorted(set(given) - {cls.section for cls in SENSORS})
        if unknown:
            raise KeyError(f"SensorsConfig: no sensor with section {unknown[0]!r}")
        self._settings = {cls.section: given.get(cls.section, cls.settings()) for cls in SENSORS}

    def __getitem__(self, section: str) -> Any:
        return self._settings[section]

    def __iter__(self) -> Iterator[str]:
        return iter(self._settings)

    def __len__(self) -> int:
        return len(self._settings)

    def __getattr__(self, section: str) -> Any:
        try:
            return self.__dict__["_settings"][section]
        except KeyError:
            raise AttributeError(f"SensorsConfig has no sensor {section!r}") from None

    def __repr__(self) -> str:
        return f"SensorsConfig({self._settings!r})"

    def to_dict(self) -> dict[str, Any]:
        """The tables as plain dicts. A sensor that is off by default is written only when
        its settings differ from the defaults, so that the resolved scenario (and with it a
        recording's ``config``) of a scenario that never mentions it is what it was before
        the sensor existed. The line-of-sight backend is not written: a recording is the
        same byte for byte whichever backend computed it."""
        out = {}
        for cls in SENSORS:
            cfg = self._settings[cls.section]
            default = cls.settings()
            if default.enabled or cfg != default:
                out[cls.section] = asdict(cfg)
        return out


@dataclass(frozen=True)
class RobotConfig:
    """One robot, resolved from its ``[[robots]]`` group.

    Attributes
    ----------
    index, kind, name : int, str, str
        Position in the team, ``"epuck"`` or ``"quadrotor"``, unique name.
    pose : tuple of float
        Start pose x [m], y [m], yaw [rad].
    motion : str
        Motion mode; ``speed`` its cruise speed [m/s].
    waypoints : numpy.ndarray
        (k, 2) or (k, 3) points; empty unless ``motion == "waypoints"``; ``loop`` over them.
    altitude : float
        Quadrotors: cruise height [m] (0 for e-pucks).
    leader : int
        Formation: the leader's index, else -1; ``offset`` (dx, dy) in the leader's body frame.
    """

    index: int
    kind: str
    name: str
    pose: tuple[float, float, float]
    motion: str
    speed: float
    waypoints: np.ndarray
    loop: bool
    altitude: float
    leader: int
    offset: tuple[float, float]

    def to_group(self) -> dict[str, Any]:
        """This robot as a one-robot ``[[robots]]`` group (explicit pose and name)."""
        g: dict[str, Any] = {
            "kind": self.kind,
            "count": 1,
            "name": self.name,
            "poses": [list(self.pose)],
            "motion": self.motion,
            "speed": self.speed,
        }
        if self.kind == "quadrotor":
            g["altitude"] = self.altitude
        if self.motion == "waypoints":
            g["waypoints"] = [[float(x) for x in w if not np.isnan(x)] for w in self.waypoints]
            g["loop"] = self.loop
        if self.motion == "formation":
            g["leader"] = self.leader
            g["offsets"] = [list(self.offset)]
        return g


@dataclass(frozen=True)
class Scenario:
    """A validated, fully resolved scenario (see :func:`load_scenario`).

    Attributes
    ----------
    seed : int
        The one seed (split per component by :func:`seed_streams`).
    duration, physics_dt : float
        Simulated time and MuJoCo step [s].
    control_rate, sensing_rate : float
        Controller and sensing rates [Hz] (whole numbers of physics steps per period).
    layout : ArenaLayout
        The arena's concrete geometry; ``arena_kind`` its kind.
    robots : tuple of RobotConfig
        The team.
    sensors : SensorsConfig
        The sensors' settings.
    name : str
        Run name.
    precision : str
        Storage precision of the recording, ``"float64"`` or ``"float32"``.
    """

    seed: int
    duration: float
    physics_dt: float
    control_rate: float
    sensing_rate: float
    layout: ArenaLayout
    arena_kind: str
    robots: tuple[RobotConfig, ...]
    sensors: SensorsConfig
    name: str = "scenario"
    precision: str = "float64"

    @property
    def placements(self) -> list[RobotPlacement]:
        """The robots as scene placements (kind, name, start pose)."""
        return [RobotPlacement(r.kind, r.name, r.pose) for r in self.robots]

    @property
    def kinds(self) -> list[str]:
        """The robots' kinds, in team order."""
        return [r.kind for r in self.robots]

    @property
    def n_ticks(self) -> int:
        """Sensing ticks of a whole run (tick 0 at the start, the last at ``duration``)."""
        return int(round(self.duration * self.sensing_rate)) + 1

    def seeds(self) -> dict[str, np.random.SeedSequence]:
        """One independent seed sequence per component (:func:`seed_streams`)."""
        return seed_streams(self.seed)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as a scenario dict (explicit layout and poses, no randomness);
        ``load_scenario(s.to_dict())`` gives an equal scenario."""
        lay = self.layout
        return {
            "name": self.name,
            "seed": self.seed,
            "duration": self.duration,
            "physics_dt": self.physics_dt,
            "control_rate": self.control_rate,
            "sensing_rate": self.sensing_rate,
            "arena": {
                "kind": self.arena_kind,
                "size": [float(v) for v in lay.size],
                "height": lay.height,
                "walls": lay.walls.tolist(),
                "pillars": lay.pillars.tolist(),
                "landmarks": lay.landmarks.tolist(),
                "wall_thickness": lay.wall_thickness,
            },
            "robots": [r.to_group() for r in self.robots],
            "sensors": self.sensors.to_dict(),
            "recording": {"precision": self.precision},
        }


# --- loading ---------------------------------------------------------------------------------
def scenario_names() -> list[str]:
    """Names of the example scenarios shipped with teamloc (``load_scenario(name)`` reads
    them)."""
    files = importlib.resources.files("teamloc.scenarios").iterdir()
    return sorted(f.name[: -len(".toml")] for f in files if f.name.endswith(".toml"))


def scenario_path(source: str | os.PathLike) -> Path:
    """The TOML file of ``source``.

    Parameters
    ----------
    source : str or os.PathLike
        An existing path, or the name of a shipped scenario (:func:`scenario_names`), with or
        without ``.toml``.

    Returns
    -------
    pathlib.Path
        The file.

    Raises
    ------
    FileNotFoundError
        Neither a file nor a shipped scenario's name.
    """
    path = Path(source)
    stem = path.name[: -len(".toml")] if path.name.endswith(".toml") else path.name
    # A bare name that is a folder here (often the output of an earlier `simulate NAME --out
    # NAME`) is not a scenario file: the shipped scenario of that name is meant.
    shadowed = path.is_dir() and path.parent == Path(".") and stem in scenario_names()
    if (path.exists() and not shadowed) or path.parent != Path("."):
        return path
    if stem in scenario_names():
        return Path(str(importlib.resources.files("teamloc.scenarios") / f"{stem}.toml"))
    raise FileNotFoundError(
        f"scenario file not found: {source} (shipped scenarios: {', '.join(scenario_names())})"
    )


def load_scenario(source: str | os.PathLike | dict[str, Any]) -> Scenario:
    """Parse and validate a scenario.

    Parameters
    ----------
    source : str, os.PathLike or dict
        A TOML file path, a shipped scenario's name (see :func:`scenario_names`) or a dict.

    Returns
    -------
    Scenario
        Resolved: random layout parts and poses drawn from the seed's ``layout`` stream.

    Raises
    ------
    ScenarioError
        Naming the offending key.
    FileNotFoundError
        When the path does not exist.

    Examples
    --------
    >>> sc = load_scenario({"robots": [{"kind": "epuck", "count": 3}]})
    >>> len(sc.robots), sc.sensors.range.max_range
    (3, 3.0)
    """
    top = Table(_scenario_data(source), "")
    seed = top.get("seed", integer, 0)
    if seed < 0:
        raise ScenarioError(f"seed: must be >= 0, got {seed}")
    name = top.get("name", string, "scenario")
    duration = top.get("duration", positive, 20.0)
    if duration > MAX_DURATION:
        raise ScenarioError(f"duration: at most {MAX_DURATION:g} s, got {duration}")
    physics_dt, control_rate, sensing_rate = _rates(top)
    layout_rng = np.random.default_rng(seed_streams(seed)["layout"])
    arena_kind, layout = _arena(top.table("arena"), layout_rng)
    sensors = _sensors(top.table("sensors"))
    groups = top.get("robots", lambda v, k: v, [])
    if not isinstance(groups, list) or not groups:
        raise ScenarioError("robots: expected a non-empty array of [[robots]] tables")
    robots = _robots(groups, layout, layout_rng)
    rec = top.table("recording")
    precision = rec.get("precision", choice(PRECISIONS), "float64")
    rec.done()
    top.done()
    return Scenario(
        seed=seed,
        duration=duration,
        physics_dt=physics_dt,
        control_rate=control_rate,
        sensing_rate=sensing_rate,
        layout=layout,
        arena_kind=arena_kind,
        robots=tuple(robots),
        sensors=sensors,
        name=name,
        precision=precision,
    )


def _scenario_data(source: str | os.PathLike | dict[str, Any]) -> dict[str, Any]:
    """The scenario as a dict: ``source`` itself, or its TOML file parsed."""
    if isinstance(source, dict):
        return source
    path = scenario_path(source)
    text = _read_scenario_text(path)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not a scenario (tables or arrays nested too deep)") from None


def _read_scenario_text(path: Path) -> str:
    """The file's text: a regular file of at most :data:`MAX_SCENARIO_BYTES`, UTF-8."""
    try:
        if path.is_dir():
            raise ScenarioError(f"{path}: is a directory, not a scenario file")
        if not path.is_file():
            if not path.exists():
                raise FileNotFoundError(f"scenario file not found: {path}")
            raise ScenarioError(f"{path}: not a regular file")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_SCENARIO_BYTES + 1)
    except OSError as e:
        if isinstance(e, FileNotFoundError):
            raise FileNotFoundError(f"scenario file not found: {path}") from None
        raise ScenarioError(f"{path}: cannot be read ({e.strerror or e})") from None
    if len(raw) > MAX_SCENARIO_BYTES:
        raise ScenarioError(f"{path}: larger than {MAX_SCENARIO_BYTES} bytes: not a scenario")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {e.start})") from None


def _rates(top: Table) -> tuple[float, float, float]:
    """``physics_dt``, ``control_rate`` and ``sensing_rate``; each period a whole number of
    physics steps."""
    physics_dt = top.get("physics_dt", positive, DEFAULT_PHYSICS_DT)
    if physics_dt > MAX_PHYSICS_DT:
        raise ScenarioError(
            f"physics_dt: at most {MAX_PHYSICS_DT} s (the wheel contacts sink into the floor "
            f"above it), got {physics_dt}"
        )
    control_rate = top.get("control_rate", positive, 50.0)
    sensing_rate = top.get("sensing_rate", positive, 20.0)
    for key, rate in (("control_rate", control_rate), ("sensing_rate", sensing_rate)):
        steps = 1.0 / (rate * physics_dt)  # inf for a period beyond the float range
        if not math.isfinite(steps) or abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ScenarioError(
                f"{key}: its period 1/{rate:g} s must be a whole number of physics_dt "
                f"({physics_dt:g} s) steps"
            )
    return physics_dt, control_rate, sensing_rate


def _arena(t: Table, rng: np.random.Generator) -> tuple[str, ArenaLayout]:
    """The ``[arena]`` table: kind and concrete layout (random walls/pillars drawn from
    ``rng`` when the kind asks for them and none are listed)."""
    kind = t.get("kind", choice(ARENA_KINDS), "open")
    size = np.array(t.get("size", vector(2, positive), (4.0, 4.0)))
    height = t.get("height", positive, 2.0)
    for key, value in (("size", size.max()), ("height", height)):
        if value > MAX_ARENA_SIZE:
            raise ScenarioError(f"{t.key(key)}: at most {MAX_ARENA_SIZE:g} m, got {value:g}")
    thickness = t.get("wall_thickness", positive, 0.02)
    half = size / 2
    walls = _walls(t, rng, half, kind == "walls")
    pillars = _pillars(t, rng, half, kind == "pillars")
    landmarks = _landmarks(t, half, height)
    t.done()
    return kind, ArenaLayout(
        size=size,
        height=height,
        walls=walls,
        pillars=pillars,
        landmarks=landmarks,
        wall_thickness=thickness,
    )


def _count_and_range(t: Table, count_key: str, n: int, range_key: str, default: tuple):
    """A random-obstacle count (>= 0) and its [min, max] size range (min <= max)."""
    count = t.get(count_key, integer, n)
    lo, hi = t.get(range_key, vector(2, positive), default)
    if lo > hi:
        raise ScenarioError(f"{t.key(range_key)}: [min, max] with min <= max, got [{lo}, {hi}]")
    if not 0 <= count <= MAX_OBSTACLES:
        raise ScenarioError(f"{t.key(count_key)}: must be in [0, {MAX_OBSTACLES}], got {count}")
    return count, (lo, hi)


def _walls(t: Table, rng: np.random.Generator, half: np.ndarray, random: bool) -> np.ndarray:
    """``arena.walls`` (k, 4), or ``n_walls`` random ones when ``random`` and none are listed."""
    n, length = _count_and_range(t, "n_walls", 2, "wall_length", (1.0, 2.0))
    walls = t.get("walls", rows((4,)), None)
    if walls is None:
        walls = _random_walls(rng, half, n, length) if random else np.zeros((0, 4))
    for k, w in enumerate(walls):
        if np.any(np.abs(w.reshape(2, 2)) > half):
            raise ScenarioError(f"{t.key('walls')}[{k}]: wall end outside the arena")
        if np.hypot(w[2] - w[0], w[3] - w[1]) == 0:
            raise ScenarioError(f"{t.key('walls')}[{k}]: wall has zero length")
    return walls


def _pillars(t: Table, rng: np.random.Generator, half: np.ndarray, random: bool) -> np.ndarray:
    """``arena.pillars`` (k, 3), or ``n_pillars`` random ones when ``random`` and none are
    listed."""
    n, radius = _count_and_range(t, "n_pillars", 4, "pillar_radius", (0.1, 0.2))
    pillars = t.get("pillars", rows((3,)), None)
    if pillars is None:
        pillars = _random_pillars(rng, half, n, radius) if random else np.zeros((0, 3))
    for k, p in enumerate(pillars):
        if p[2] <= 0:
            raise ScenarioError(f"{t.key('pillars')}[{k}]: radius must be > 0")
        if np.any(np.abs(p[:2]) + p[2] > half):
            raise ScenarioError(f"{t.key('pillars')}[{k}]: pillar outside the arena")
    return pillars


def _landmarks(t: Table, half: np.ndarray, height: float) -> np.ndarray:
    """``arena.landmarks`` (L, 3); ``[x, y]`` ones at ``landmark_height`` (default: the
    e-puck's sensor height)."""
    landmark_z = t.get("landmark_height", nonnegative, None)
    default_z = EPUCK_REST_HEIGHT + EPUCK_EYE[2] if landmark_z is None else landmark_z
    landmarks = t.get("landmarks", rows((2, 3)), np.zeros((0, 3))).reshape(-1, 3)
    landmarks[np.isnan(landmarks[:, 2]), 2] = default_z
    for k, lm in enumerate(landmarks):
        if np.any(np.abs(lm[:2]) > half) or not 0 <= lm[2] <= height:
            raise ScenarioError(f"{t.key('landmarks')}[{k}]: landmark outside the arena")
    return landmarks


def _random_walls(rng, half, n, length_range) -> np.ndarray:
    if n and (np.any(half <= 0.1) or length_range[0] > 2 * np.hypot(*(half - 0.1))):
        raise ScenarioError("arena.n_walls: the arena is too small for walls of that length")
    # Each try draws a length, a centre and an angle and keeps the wall if it is inside.
    walls = np.zeros((0, 4))
    for state, u in _tries(rng, 1000 * n, 4):
        length = _uniform(*length_range, u[:, 0])
        c = _uniform(-half, half, u[:, 1:3])
        a = _uniform(0, np.pi, u[:, 3])
        d = 0.5 * length[:, None] * np.column_stack([np.cos(a), np.sin(a)])
        w = np.concatenate([c - d, c + d], axis=1)
        inside = np.flatnonzero(np.all(np.abs(w.reshape(-1, 2, 2)) <= half - 0.1, axis=(1, 2)))
        take = inside[: n - len(walls)]
        walls = np.vstack([walls, w[take]])
        if len(walls) == n:
            _rewind(rng, state, 4 * (take[-1] + 1))
            break
    if len(walls) < n:
        raise ScenarioError("arena.n_walls: could not place that many walls in the arena")
    return walls


def _random_pillars(rng, half, n, radius_range) -> np.ndarray:
    r0, r1 = radius_range
    if n and np.any(half <= r0 + 0.1):
        raise ScenarioError("arena.n_pillars: the arena is too small for pillars of that radius")
    # Each pillar keeps a disk of radius r + 0.1 clear of the next one's (0.2 m apart); with
    # r uniform in [r0, r1] such a disk covers pi E[(r + 0.1)^2] on average. (Bounding it by
    # the smallest radius let 1000 pillars of 0.1-2 m in a 16 m arena search a minute.)
    a, b = r0 + 0.1, r1 + 0.1
    mean_square = a * a if b == a else (b**3 - a**3) / (3 * (b - a))
    if n * np.pi * mean_square > MAX_PACKING * np.prod(2 * half):
        raise ScenarioError(
            f"arena.n_pillars: {n} pillars of radius {r0}-{r1} m do not fit in the arena "
            f"(their clearance disks would cover over {MAX_PACKING:.0%} of it)"
        )
    # Each try draws a radius and a centre and keeps the pillar if it is clear of the ones
    # kept before. A batch of tries is tested against the pillars kept before the batch at
    # once; only the tries that pass are tested one by one against those kept since.
    pillars = np.empty((n, 3))
    placed = 0
    for state, u in _tries(rng, 1000 * n, 3):
        r = _uniform(*radius_range, u[:, 0])
        c = _uniform(-half + r[:, None] + 0.1, half - r[:, None] - 0.1, u[:, 1:3])
        before = placed
        for j in np.flatnonzero(_clear_of(c, r, pillars[:placed])):
            q = pillars[before:placed]
            if np.all(np.hypot(c[j, 0] - q[:, 0], c[j, 1] - q[:, 1]) > r[j] + q[:, 2] + 0.2):
                pillars[placed] = c[j, 0], c[j, 1], r[j]
                placed += 1
                if placed == n:
                    _rewind(rng, state, 3 * (j + 1))
                    break
        if placed == n:
            break
    if placed < n:
        raise ScenarioError("arena.n_pillars: could not place that many pillars in the arena")
    return pillars


def _clear_of(c: np.ndarray, r: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(k,) bool: which candidate pillars (centres ``c``, radii ``r``) keep 0.2 m from every
    pillar of ``p`` (a k-d tree finds the pairs near enough to matter; the test itself is the
    exact one, ``hypot > r + r' + 0.2``)."""
    clear = np.ones(len(c), dtype=bool)
    if len(p) == 0:
        return clear
    reach = (r + p[:, 2].max() + 0.2) * (1 + 1e-9) + 1e-9  # wider than any failing pair
    near = cKDTree(p[:, :2]).query_ball_point(c, reach, return_sorted=False)
    counts = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
    i = np.repeat(np.arange(len(c)), counts)
    k = np.fromiter(itertools.chain.from_iterable(near), dtype=np.int64, count=counts.sum())
    clear[i[~(np.hypot(c[i, 0] - p[k, 0], c[i, 1] - p[k, 1]) > r[i] + p[k, 2] + 0.2)]] = False
    return clear


def _sensors(t: Table) -> SensorsConfig:
    """The ``[sensors]`` table: ``line_of_sight_backend``, then one ``[sensors.<section>]``
    per registered sensor."""
    backend = t.get(
        "line_of_sight_backend", choice(LINE_OF_SIGHT_BACKENDS), DEFAULT_LINE_OF_SIGHT_BACKEND
    )
    settings = {cls.section: read_settings(cls.settings, t.table(cls.section)) for cls in SENSORS}
    t.done()
    return SensorsConfig(settings, backend)


@dataclass(frozen=True)
class _Group:
    """One ``[[robots]]`` table, parsed but not yet placed."""

    table: Table
    kind: str
    count: int
    prefix: str | None
    motion: str
    speed: float
    poses: np.ndarray | None
    altitude: float
    waypoints: list[np.ndarray] | None
    loop: bool
    leader: int | None
    offsets: np.ndarray | None


def _robots(groups: list[Any], layout: ArenaLayout, rng: np.random.Generator) -> list[RobotConfig]:
    """Every ``[[robots]]`` group parsed, then its robots placed (given or random poses)."""
    parsed = [_group(g, f"robots[{k}]", layout) for k, g in enumerate(groups)]
    total = sum(g.count for g in parsed)
    _check_room(parsed, layout)
    robots: list[RobotConfig] = []
    names: set[str] = set()
    placed = _Footprints(total)
    for g in parsed:
        if g.leader is not None and not 0 <= g.leader < total:
            raise ScenarioError(f"{g.table.key('leader')}: no robot with index {g.leader}")
        for k in range(g.count):
            robots.append(_place(g, k, len(robots), layout, placed, rng))
            if robots[-1].name in names:
                raise ScenarioError(
                    f"{g.table.key('name')}: robot name {robots[-1].name!r} used twice"
                )
            names.add(robots[-1].name)
    return robots


class _Footprints:
    """The robots placed so far as disks (x, y, radius) in one array, so that testing a
    candidate pose against all of them is one vectorised comparison (a Python loop over them
    made 1000 robots among 1000 walls take a minute)."""

    def __init__(self, capacity: int) -> None:
        self.disks = np.empty((capacity, 3))
        self.count = 0

    def add(self, x: float, y: float, radius: float) -> None:
        self.disks[self.count] = x, y, radius
        self.count += 1

    def first_overlap(self, x: float, y: float, radius: float) -> int:
        """The first placed robot that a disk at (x, y) overlaps, or -1."""
        d = self.disks[: self.count]
        hit = np.flatnonzero(np.hypot(x - d[:, 0], y - d[:, 1]) < radius + d[:, 2])
        return int(hit[0]) if hit.size else -1

    def overlaps(self, x: np.ndarray, y: np.ndarray, radius: float) -> np.ndarray:
        """(k,) bool: which of the disks at (x, y) overlap a placed robot."""
        d = self.disks[: self.count]
        return np.any(np.hypot(x[:, None] - d[:, 0], y[:, None] - d[:, 1]) < radius + d[:, 2], 1)


def _check_room(groups: list[_Group], layout: ArenaLayout) -> None:
    """Refuse teams that cannot fit before placing anyone: at most :data:`MAX_ROBOTS`, no
    robot wider than the arena, footprints covering at most :data:`MAX_PACKING` of the area
    left free by the pillars."""
    total = sum(g.count for g in groups)
    key = groups[-1].table.key("count")
    if total > MAX_ROBOTS:
        raise ScenarioError(f"{key}: at most {MAX_ROBOTS} robots in all, got {total}")
    half = np.asarray(layout.size) / 2
    for g in groups:
        if np.any(half <= FOOTPRINT_RADIUS[g.kind] + 0.02):
            raise ScenarioError(
                f"arena.size: {[float(v) for v in layout.size]} m is too small for robots "
                f"of kind {g.kind!r} (footprint radius {FOOTPRINT_RADIUS[g.kind]} m)"
            )
    free = np.prod(layout.size) - np.sum(np.pi * np.asarray(layout.pillars)[:, 2] ** 2)
    used = sum(g.count * np.pi * (FOOTPRINT_RADIUS[g.kind] + 0.01) ** 2 for g in groups)
    if used > MAX_PACKING * free:
        raise ScenarioError(
            f"{key}: {total} robots cover {used:.2f} m^2 of the arena's {free:.2f} m^2 free "
            f"floor; at most {MAX_PACKING:.0%} can be placed"
        )


def _group(data: Any, path: str, layout: ArenaLayout) -> _Group:
    """One ``[[robots]]`` table, checked (kind, count, motion, speed, poses, altitude,
    waypoints, formation)."""
    t = Table(data, path)
    kind = t.get("kind", choice(ROBOT_KINDS))
    count = t.get("count", positive_int, 1)
    prefix = t.get("name", string, None)
    motion = t.get("motion", choice(MOTIONS[kind]), DEFAULT_MOTION[kind])
    speed = t.get("speed", positive, DEFAULT_SPEED[kind])
    if speed > MAX_SPEED[kind]:
        raise ScenarioError(f"{t.key('speed')}: at most {MAX_SPEED[kind]} m/s for {kind}")
    poses = t.get("poses", rows((2, 3)), None)
    if poses is not None:
        if len(poses) != count:
            raise ScenarioError(f"{t.key('poses')}: {len(poses)} poses for count = {count}")
        poses[np.isnan(poses[:, 2]), 2] = 0.0
    altitude = _altitude(t, kind, layout)
    waypoints = _waypoints(t, count, motion, kind, layout)
    loop = t.get("loop", boolean, True)
    leader = t.get("leader", integer, None)
    offsets = t.get("offsets", rows((2,)), None)
    if motion == "formation":
        if leader is None or offsets is None:
            raise ScenarioError(f"{t.path}: motion = 'formation' needs leader and offsets")
        if len(offsets) != count:
            raise ScenarioError(f"{t.key('offsets')}: {len(offsets)} offsets, count {count}")
    t.done()
    return _Group(
        table=t,
        kind=kind,
        count=count,
        prefix=prefix,
        motion=motion,
        speed=speed,
        poses=poses,
        altitude=altitude,
        waypoints=waypoints,
        loop=loop,
        leader=leader,
        offsets=offsets,
    )


def _altitude(t: Table, kind: str, layout: ArenaLayout) -> float:
    """A quadrotor group's cruise altitude (0.1 m below the arena's height at most); 0 for
    ground robots."""
    if kind != "quadrotor":
        return 0.0
    altitude = t.get("altitude", positive, 1.0)
    if altitude > layout.height - 0.1:
        raise ScenarioError(
            f"{t.key('altitude')}: {altitude} m is above the arena's height "
            f"({layout.height} m, less 0.1 m clearance)"
        )
    return altitude


def _place(
    g: _Group,
    k: int,
    index: int,
    layout: ArenaLayout,
    placed: _Footprints,
    rng: np.random.Generator,
) -> RobotConfig:
    """Robot ``k`` of group ``g`` (team index ``index``) at its given pose or a random free
    one; appends its footprint to ``placed``."""
    t, radius = g.table, FOOTPRINT_RADIUS[g.kind]
    half = np.asarray(layout.size) / 2
    if g.leader is not None and g.leader == index:
        raise ScenarioError(f"{t.key('leader')}: robot {index} cannot lead itself")
    if g.poses is not None:
        pose = tuple(float(v) for v in g.poses[k])
        problem = _placement_problem(pose[:2], radius, half, layout, placed)
        if problem:
            raise ScenarioError(f"{t.key('poses')}[{k}]: {problem}")
    else:
        pose = _random_pose(rng, radius, half, layout, placed, t.key("count"))
    placed.add(pose[0], pose[1], radius)
    if g.prefix:
        name = g.prefix if g.count == 1 else f"{g.prefix}{k}"
    else:
        name = f"{g.kind}{index}"
    return RobotConfig(
        index=index,
        kind=g.kind,
        name=name,
        pose=pose,
        motion=g.motion,
        speed=g.speed,
        waypoints=g.waypoints[k] if g.waypoints is not None else np.zeros((0, 2)),
        loop=g.loop,
        altitude=g.altitude,
        leader=-1 if g.leader is None else g.leader,
        offset=tuple(g.offsets[k]) if g.offsets is not None else (0.0, 0.0),
    )


def _waypoints(t: Table, count: int, motion: str, kind: str, layout: ArenaLayout):
    """``waypoints``: one list of points shared by the group, or one list per robot."""
    if not t.has("waypoints"):
        if motion == "waypoints":
            raise ScenarioError(f"{t.key('waypoints')}: required for motion = 'waypoints'")
        return None
    raw = t.get("waypoints", lambda v, k: v)
    key = t.key("waypoints")
    widths = (2, 3) if kind == "quadrotor" else (2,)
    per_robot = (
        isinstance(raw, list)
        and raw
        and isinstance(raw[0], list)
        and raw[0]
        and (isinstance(raw[0][0], list))
    )
    lists = raw if per_robot else [raw] * count
    if len(lists) != count:
        raise ScenarioError(f"{key}: {len(lists)} waypoint lists for count = {count}")
    half = np.asarray(layout.size) / 2
    out = []
    for k, lst in enumerate(lists):
        sub = f"{key}[{k}]" if per_robot else key
        w = rows(widths)(lst, sub)
        if len(w) == 0:
            raise ScenarioError(f"{sub}: needs at least one waypoint")
        if np.any(np.abs(w[:, :2]) > half):
            raise ScenarioError(f"{sub}: waypoint outside the arena")
        if w.shape[1] == 3 and np.any(w[:, 2] > layout.height - 0.1):
            raise ScenarioError(f"{sub}: waypoint above the arena's height")
        out.append(w)
    return out


_PROBLEMS = ("robot outside the arena", "robot overlaps a pillar", "robot overlaps a wall")
_PROBLEMS += ("robot overlaps a landmark",)


def _conflicts(x, y, radius, half, layout: ArenaLayout) -> np.ndarray:
    """For robots of footprint ``radius`` at positions ``(x, y)`` (arrays of k), which of
    :data:`_PROBLEMS` each one has, as a (4, k) bool array (robots placed before aside)."""
    x, y = np.asarray(x, dtype=float)[:, None], np.asarray(y, dtype=float)[:, None]
    p, lm = layout.pillars, layout.landmarks
    return np.stack(
        [
            ((np.abs(x) + radius > half[0]) | (np.abs(y) + radius > half[1]))[:, 0],
            np.any(np.hypot(x - p[:, 0], y - p[:, 1]) < radius + p[:, 2], axis=1),
            np.any(_segment_distances(x, y, layout.walls) < radius + layout.wall_thickness / 2, 1),
            np.any(np.hypot(x - lm[:, 0], y - lm[:, 1]) < radius + layout.landmark_radius, 1),
        ]
    )


def _free(x, y, radius, half, layout: ArenaLayout, placed: _Footprints) -> np.ndarray:
    """(k,) bool: where a robot of footprint ``radius`` fits, clear of the robots placed."""
    return ~_conflicts(x, y, radius, half, layout).any(axis=0) & ~placed.overlaps(x, y, radius)


def _placement_problem(xy, radius, half, layout: ArenaLayout, placed: _Footprints) -> str | None:
    """Why a robot of footprint ``radius`` cannot stand at ``xy`` (None: it can)."""
    found = np.flatnonzero(_conflicts([xy[0]], [xy[1]], radius, half, layout)[:, 0])
    if found.size:
        return _PROBLEMS[found[0]]
    k = placed.first_overlap(xy[0], xy[1], radius)
    return None if k < 0 else f"robot overlaps robot {k}"


def _random_pose(rng, radius, half, layout, placed, key) -> tuple[float, float, float]:
    """The first of up to 10000 random positions where the robot is free, and a random yaw."""
    margin = radius + 0.02
    for state, u in _tries(rng, 10000, 2):
        xy = _uniform(-half + margin, half - margin, u)
        # A little clearance beyond touching keeps random robots from starting in contact.
        free = np.flatnonzero(_free(xy[:, 0], xy[:, 1], radius + 0.01, half, layout, placed))
        if free.size:
            j = free[0]
            _rewind(rng, state, 2 * (j + 1))
            return (float(xy[j, 0]), float(xy[j, 1]), float(rng.uniform(-np.pi, np.pi)))
    raise ScenarioError(f"{key}: cannot place that many robots in the arena without overlap")


# --- rejection sampling in batches ------------------------------------------------------
# The random layouts are rejection sampling: try after try, draw a few uniform numbers and
# keep the result if it fits. One try at a time made the worst scenarios (1000 pillars near
# the packing limit, 1000 robots among 1000 walls, 1000 walls that do not fit) take 20-80 s,
# so the tries are drawn and tested in batches. A layout is the same as one try at a time
# gives: ``rng.random`` yields the very numbers the per-try ``rng.uniform`` calls drew, and
# after the kept try ``rng`` is put back where the per-try loop would have left it.
_BATCH = 4096


def _tries(rng: np.random.Generator, tries: int, width: int):
    """Batches of ``tries`` tries of ``width`` uniform draws each (the caller breaks off
    once it has what it needs).

    Yields ``(state, u)``: the generator's state before the batch and the (k, width) draws
    in [0, 1), batches of 4, 16, ... up to :data:`_BATCH` tries (a loop that succeeds at once
    draws little)."""
    tried, size = 0, 4
    while tried < tries:
        k = min(size, tries - tried)
        state = rng.bit_generator.state
        yield state, rng.random((k, width))
        tried += k
        size = min(4 * size, _BATCH)


def _rewind(rng: np.random.Generator, state: dict, draws: int) -> None:
    """Put ``rng`` where it is ``draws`` draws after ``state`` (just past the kept try)."""
    rng.bit_generator.state = state
    rng.random(draws)


def _uniform(low, high, u):
    """``rng.uniform(low, high)`` from its unit draw ``u``: numpy computes exactly this."""
    return low + (high - low) * u


def _segment_distances(x, y, walls: np.ndarray) -> np.ndarray:
    """Distances from points (x, y) to the wall segments ``(x0, y0, x1, y1)`` of ``walls``
    (broadcast: (k, 1) points give (k, walls))."""
    ax, ay, bx, by = walls[:, 0], walls[:, 1], walls[:, 2], walls[:, 3]
    abx, aby = bx - ax, by - ay
    s = ((x - ax) * abx + (y - ay) * aby) / np.maximum(abx * abx + aby * aby, 1e-300)
    s = np.clip(s, 0.0, 1.0)
    return np.hypot(x - (ax + s * abx), y - (ay + s * aby))
