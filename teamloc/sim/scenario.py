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
import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from teamloc.models.scene import (
    EPUCK_EYE,
    EPUCK_REST_HEIGHT,
    FOOTPRINT_RADIUS,
    ArenaLayout,
    RobotPlacement,
)
from teamloc.sim.recording import PRECISIONS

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
# Streams of the scenario seed (SeedSequence.spawn order): adding one never shifts another.
SEED_STREAMS = ("layout", "motion", "bearing", "range", "landmark_bearing", "odometry")


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """One independent seed sequence per component (``SEED_STREAMS``) from one seed."""
    children = np.random.SeedSequence(seed).spawn(len(SEED_STREAMS))
    return dict(zip(SEED_STREAMS, children, strict=True))


class ScenarioError(ValueError):
    """A scenario key is missing, unknown, of the wrong type or out of range."""


_REQUIRED = object()


class _Table:
    """Reads one TOML table, checking types, and rejects keys nobody asked for."""

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{path or 'scenario'}: must be a table, got {_tname(data)}")
        self.data, self.path, self.used = data, path, set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def get(self, name: str, conv: Callable[[Any, str], Any], default: Any = _REQUIRED) -> Any:
        self.used.add(name)
        if name not in self.data:
            if default is _REQUIRED:
                raise ScenarioError(f"{self.key(name)}: required key is missing")
            return default
        return conv(self.data[name], self.key(name))

    def has(self, name: str) -> bool:
        return name in self.data

    def table(self, name: str) -> _Table:
        self.used.add(name)
        return _Table(self.data.get(name, {}), self.key(name))

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ScenarioError(f"{self.key(unknown[0])}: unknown key")


def _tname(v: Any) -> str:
    return type(v).__name__


def _float(v: Any, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{key}: expected a number, got {_tname(v)} {v!r}")
    if not math.isfinite(v):
        raise ScenarioError(f"{key}: must be finite, got {v!r}")
    return float(v)


def _positive(v: Any, key: str) -> float:
    x = _float(v, key)
    if x <= 0:
        raise ScenarioError(f"{key}: must be > 0, got {v!r}")
    return x


def _nonneg(v: Any, key: str) -> float:
    x = _float(v, key)
    if x < 0:
        raise ScenarioError(f"{key}: must be >= 0, got {v!r}")
    return x


def _probability(v: Any, key: str) -> float:
    x = _float(v, key)
    if not 0.0 <= x < 1.0:
        raise ScenarioError(f"{key}: must be in [0, 1), got {v!r}")
    return x


def _int(v: Any, key: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(f"{key}: expected an integer, got {_tname(v)} {v!r}")
    return v


def _pos_int(v: Any, key: str) -> int:
    x = _int(v, key)
    if x < 1:
        raise ScenarioError(f"{key}: must be >= 1, got {v!r}")
    return x


def _bool(v: Any, key: str) -> bool:
    if not isinstance(v, bool):
        raise ScenarioError(f"{key}: expected true or false, got {_tname(v)} {v!r}")
    return v


def _str(v: Any, key: str) -> str:
    if not isinstance(v, str):
        raise ScenarioError(f"{key}: expected a string, got {_tname(v)} {v!r}")
    return v


def _choice(options: tuple[str, ...]) -> Callable[[Any, str], str]:
    def conv(v: Any, key: str) -> str:
        s = _str(v, key)
        if s not in options:
            raise ScenarioError(f"{key}: must be one of {', '.join(options)}; got {s!r}")
        return s

    return conv


def _rows(widths: tuple[int, ...]) -> Callable[[Any, str], np.ndarray]:
    """A list of number rows, each of one of the allowed widths (padded to the largest)."""

    def conv(v: Any, key: str) -> np.ndarray:
        if not isinstance(v, list):
            raise ScenarioError(f"{key}: expected a list of rows, got {_tname(v)}")
        out = np.zeros((len(v), max(widths)))
        for k, row in enumerate(v):
            if not isinstance(row, list) or len(row) not in widths:
                want = " or ".join(str(w) for w in widths)
                raise ScenarioError(f"{key}[{k}]: expected a list of {want} numbers, got {row!r}")
            out[k, : len(row)] = [_float(x, f"{key}[{k}]") for x in row]
            if len(row) < max(widths):
                out[k, len(row) :] = np.nan
        return out

    return conv


def _vector(n: int, check: Callable[[Any, str], float] = _float) -> Callable[[Any, str], tuple]:
    def conv(v: Any, key: str) -> tuple:
        if not isinstance(v, list) or len(v) != n:
            raise ScenarioError(f"{key}: expected a list of {n} numbers, got {v!r}")
        return tuple(check(x, key) for x in v)

    return conv


# --- configuration records -----------------------------------------------------------------


@dataclass(frozen=True)
class NoiseConfig:
    """Angular noise: ``gaussian`` (std_deg), ``uniform`` (half_width_deg) or ``none``."""

    kind: str = "gaussian"
    std_deg: float = 0.5
    half_width_deg: float = 0.0

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n noise draws in radians."""
        if self.kind == "gaussian":
            return rng.normal(0.0, np.deg2rad(self.std_deg), n)
        if self.kind == "uniform":
            w = np.deg2rad(self.half_width_deg)
            return rng.uniform(-w, w, n)
        return np.zeros(n)

    @property
    def std_rad(self) -> float:
        """Standard deviation of one draw [rad]."""
        if self.kind == "gaussian":
            return float(np.deg2rad(self.std_deg))
        if self.kind == "uniform":
            return float(np.deg2rad(self.half_width_deg) / np.sqrt(3.0))
        return 0.0


def _noise(v: Any, key: str) -> NoiseConfig:
    t = _Table(v, key)
    kind = t.get("kind", _choice(("gaussian", "uniform", "none")))
    std = t.get("std_deg", _nonneg, 0.0)
    half = t.get("half_width_deg", _nonneg, 0.0)
    if kind == "gaussian" and not t.has("std_deg"):
        raise ScenarioError(f"{t.key('std_deg')}: required for gaussian noise")
    if kind == "uniform" and not t.has("half_width_deg"):
        raise ScenarioError(f"{t.key('half_width_deg')}: required for uniform noise")
    t.done()
    return NoiseConfig(kind, std, half)


@dataclass(frozen=True)
class BearingConfig:
    enabled: bool = True
    max_range: float = 2.0
    fov_deg: float = 360.0
    noise: NoiseConfig = NoiseConfig()
    dropout: float = 0.0
    outlier_rate: float = 0.0
    line_of_sight: bool = True


@dataclass(frozen=True)
class RangeConfig:
    enabled: bool = True
    max_range: float = 3.0
    noise_std: float = 0.02
    bias: float = 0.0
    dropout: float = 0.0
    line_of_sight: bool = False


@dataclass(frozen=True)
class LandmarkBearingConfig:
    enabled: bool = True
    max_range: float = 10.0
    fov_deg: float = 360.0
    noise: NoiseConfig = NoiseConfig()
    dropout: float = 0.0


@dataclass(frozen=True)
class OdometryConfig:
    """Wheel encoders; errors come from the physics plus these optional terms.

    ``radius_error_std``: per-wheel relative radius error drawn once per robot (calibration
    error: dead reckoning uses the nominal radius). ``tick_noise_std``: a Gaussian random walk
    on each wheel's tick reading, one step per sensing tick [ticks] (errors accumulate along
    the path, as slip does).
    """

    enabled: bool = True
    ticks_per_rev: int = 1000
    radius_error_std: float = 0.0
    tick_noise_std: float = 0.0


@dataclass(frozen=True)
class QuadOdometryConfig:
    """Quadrotor odometry: integrated body velocity and yaw rate, each measured with white
    noise plus a random-walk bias (std of the bias increment per sqrt(second))."""

    enabled: bool = True
    velocity_noise_std: float = 0.02  # m/s
    yaw_rate_noise_std: float = 0.01  # rad/s
    velocity_bias_walk: float = 0.005  # m/s/sqrt(s)


@dataclass(frozen=True)
class SensorsConfig:
    bearing: BearingConfig = BearingConfig()
    range: RangeConfig = RangeConfig()
    landmark_bearing: LandmarkBearingConfig = LandmarkBearingConfig()
    odometry: OdometryConfig = OdometryConfig()
    quad_odometry: QuadOdometryConfig = QuadOdometryConfig()


@dataclass(frozen=True)
class RobotConfig:
    """One robot, resolved from its ``[[robots]]`` group."""

    index: int
    kind: str
    name: str
    pose: tuple[float, float, float]
    motion: str
    speed: float
    waypoints: np.ndarray  # (k, 2) or (k, 3); empty unless motion == "waypoints"
    loop: bool
    altitude: float  # quadrotors: cruise height [m]
    leader: int  # formation: leader's index, else -1
    offset: tuple[float, float]  # formation: (dx, dy) in the leader's body frame


@dataclass(frozen=True)
class Scenario:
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
        return [RobotPlacement(r.kind, r.name, r.pose) for r in self.robots]

    @property
    def kinds(self) -> list[str]:
        return [r.kind for r in self.robots]

    @property
    def n_ticks(self) -> int:
        return int(round(self.duration * self.sensing_rate)) + 1

    def seeds(self) -> dict[str, np.random.SeedSequence]:
        """One independent seed sequence per component."""
        return seed_streams(self.seed)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as a scenario dict (explicit layout and poses, no randomness);
        ``load_scenario(s.to_dict())`` gives an equal scenario."""
        lay = self.layout
        groups = []
        for r in self.robots:
            g: dict[str, Any] = {
                "kind": r.kind,
                "count": 1,
                "name": r.name,
                "poses": [list(r.pose)],
                "motion": r.motion,
                "speed": r.speed,
            }
            if r.kind == "quadrotor":
                g["altitude"] = r.altitude
            if r.motion == "waypoints":
                g["waypoints"] = [[float(x) for x in w if not np.isnan(x)] for w in r.waypoints]
                g["loop"] = r.loop
            if r.motion == "formation":
                g["leader"] = r.leader
                g["offsets"] = [list(r.offset)]
            groups.append(g)
        sensors = asdict(self.sensors)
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
            "robots": groups,
            "sensors": sensors,
            "recording": {"precision": self.precision},
        }


# --- loading ---------------------------------------------------------------------------------


def scenario_names() -> list[str]:
    """Names of the example scenarios shipped with teamloc (``load_scenario(name)`` reads
    them)."""
    files = importlib.resources.files("teamloc.scenarios").iterdir()
    return sorted(f.name[: -len(".toml")] for f in files if f.name.endswith(".toml"))


def scenario_path(source: str | os.PathLike) -> Path:
    """The TOML file of ``source``: an existing path, or the name of a shipped scenario
    (:func:`scenario_names`), with or without ``.toml``.

    Raises:
        FileNotFoundError: neither a file nor a shipped scenario's name.
    """
    path = Path(source)
    if path.exists() or path.parent != Path("."):
        return path
    stem = path.name[: -len(".toml")] if path.name.endswith(".toml") else path.name
    if stem in scenario_names():
        return Path(str(importlib.resources.files("teamloc.scenarios") / f"{stem}.toml"))
    raise FileNotFoundError(
        f"scenario file not found: {source} (shipped scenarios: {', '.join(scenario_names())})"
    )


def load_scenario(source: str | os.PathLike | dict[str, Any]) -> Scenario:
    """Parse and validate a scenario from a TOML file path, a shipped scenario's name (see
    :func:`scenario_names`) or a dict.

    Raises:
        ScenarioError: naming the offending key.
        FileNotFoundError: when the path does not exist.
    """
    if isinstance(source, dict):
        data = source
    else:
        path = scenario_path(source)
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise FileNotFoundError(f"scenario file not found: {path}") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    top = _Table(data, "")
    seed = top.get("seed", _int, 0)
    if seed < 0:
        raise ScenarioError(f"seed: must be >= 0, got {seed}")
    name = top.get("name", _str, "scenario")
    duration = top.get("duration", _positive, 20.0)
    physics_dt = top.get("physics_dt", _positive, DEFAULT_PHYSICS_DT)
    control_rate = top.get("control_rate", _positive, 50.0)
    sensing_rate = top.get("sensing_rate", _positive, 20.0)
    for key, rate in (("control_rate", control_rate), ("sensing_rate", sensing_rate)):
        steps = 1.0 / (rate * physics_dt)
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ScenarioError(
                f"{key}: its period 1/{rate:g} s must be a whole number of physics_dt "
                f"({physics_dt:g} s) steps"
            )
    layout_rng = np.random.default_rng(seed_streams(seed)["layout"])

    arena_kind, layout = _arena(top.table("arena"), layout_rng)
    sensors = _sensors(top.table("sensors"))
    groups = top.get("robots", lambda v, k: v, [])
    if not isinstance(groups, list) or not groups:
        raise ScenarioError("robots: expected a non-empty array of [[robots]] tables")
    robots = _robots(groups, layout, layout_rng)
    rec = top.table("recording")
    precision = rec.get("precision", _choice(PRECISIONS), "float64")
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


def _arena(t: _Table, rng: np.random.Generator) -> tuple[str, ArenaLayout]:
    kind = t.get("kind", _choice(ARENA_KINDS), "open")
    size = np.array(t.get("size", _vector(2, _positive), (4.0, 4.0)))
    height = t.get("height", _positive, 2.0)
    thickness = t.get("wall_thickness", _positive, 0.02)
    n_walls = t.get("n_walls", _int, 2)
    n_pillars = t.get("n_pillars", _int, 4)
    pillar_radius = t.get("pillar_radius", _vector(2, _positive), (0.1, 0.2))
    wall_length = t.get("wall_length", _vector(2, _positive), (1.0, 2.0))
    landmark_z = t.get("landmark_height", _nonneg, None)
    for key, lo, hi in (("pillar_radius", *pillar_radius), ("wall_length", *wall_length)):
        if lo > hi:
            raise ScenarioError(f"{t.key(key)}: [min, max] with min <= max, got [{lo}, {hi}]")
    for key, n in (("n_walls", n_walls), ("n_pillars", n_pillars)):
        if n < 0:
            raise ScenarioError(f"{t.key(key)}: must be >= 0, got {n}")
    half = size / 2

    walls = t.get("walls", _rows((4,)), None)
    if walls is None:
        walls = _random_walls(rng, half, n_walls, wall_length) if kind == "walls" else None
    walls = np.zeros((0, 4)) if walls is None else walls
    for k, w in enumerate(walls):
        if np.any(np.abs(w.reshape(2, 2)) > half):
            raise ScenarioError(f"{t.key('walls')}[{k}]: wall end outside the arena")
        if np.hypot(w[2] - w[0], w[3] - w[1]) == 0:
            raise ScenarioError(f"{t.key('walls')}[{k}]: wall has zero length")

    pillars = t.get("pillars", _rows((3,)), None)
    if pillars is None:
        pillars = (
            _random_pillars(rng, half, n_pillars, pillar_radius) if kind == "pillars" else None
        )
    pillars = np.zeros((0, 3)) if pillars is None else pillars
    for k, p in enumerate(pillars):
        if p[2] <= 0:
            raise ScenarioError(f"{t.key('pillars')}[{k}]: radius must be > 0")
        if np.any(np.abs(p[:2]) + p[2] > half):
            raise ScenarioError(f"{t.key('pillars')}[{k}]: pillar outside the arena")

    default_z = EPUCK_REST_HEIGHT + EPUCK_EYE[2] if landmark_z is None else landmark_z
    landmarks = t.get("landmarks", _rows((2, 3)), np.zeros((0, 3)))
    landmarks = landmarks.reshape(-1, 3)
    landmarks[np.isnan(landmarks[:, 2]), 2] = default_z
    for k, lm in enumerate(landmarks):
        if np.any(np.abs(lm[:2]) > half) or not 0 <= lm[2] <= height:
            raise ScenarioError(f"{t.key('landmarks')}[{k}]: landmark outside the arena")
    t.done()
    return kind, ArenaLayout(
        size=size,
        height=height,
        walls=walls,
        pillars=pillars,
        landmarks=landmarks,
        wall_thickness=thickness,
    )


def _random_walls(rng, half, n, length_range) -> np.ndarray:
    walls = []
    for _ in range(1000 * max(n, 1)):
        if len(walls) == n:
            break
        length = rng.uniform(*length_range)
        c = rng.uniform(-half, half)
        a = rng.uniform(0, np.pi)
        d = 0.5 * length * np.array([np.cos(a), np.sin(a)])
        w = np.concatenate([c - d, c + d])
        if np.all(np.abs(w.reshape(2, 2)) <= half - 0.1):
            walls.append(w)
    if len(walls) < n:
        raise ScenarioError("arena.n_walls: could not place that many walls in the arena")
    return np.array(walls).reshape(-1, 4)


def _random_pillars(rng, half, n, radius_range) -> np.ndarray:
    pillars: list[np.ndarray] = []
    for _ in range(1000 * max(n, 1)):
        if len(pillars) == n:
            break
        r = rng.uniform(*radius_range)
        c = rng.uniform(-half + r + 0.1, half - r - 0.1)
        if all(np.hypot(*(c - p[:2])) > r + p[2] + 0.2 for p in pillars):
            pillars.append(np.array([c[0], c[1], r]))
    if len(pillars) < n:
        raise ScenarioError("arena.n_pillars: could not place that many pillars in the arena")
    return np.array(pillars).reshape(-1, 3)


def _sensors(t: _Table) -> SensorsConfig:
    b = t.table("bearing")
    bearing = BearingConfig(
        enabled=b.get("enabled", _bool, True),
        max_range=b.get("max_range", _positive, 2.0),
        fov_deg=b.get("fov_deg", _fov, 360.0),
        noise=b.get("noise", _noise, NoiseConfig()),
        dropout=b.get("dropout", _probability, 0.0),
        outlier_rate=b.get("outlier_rate", _probability, 0.0),
        line_of_sight=b.get("line_of_sight", _bool, True),
    )
    b.done()
    r = t.table("range")
    rng_cfg = RangeConfig(
        enabled=r.get("enabled", _bool, True),
        max_range=r.get("max_range", _positive, 3.0),
        noise_std=r.get("noise_std", _nonneg, 0.02),
        bias=r.get("bias", _float, 0.0),
        dropout=r.get("dropout", _probability, 0.0),
        line_of_sight=r.get("line_of_sight", _bool, False),
    )
    r.done()
    lb = t.table("landmark_bearing")
    landmark = LandmarkBearingConfig(
        enabled=lb.get("enabled", _bool, True),
        max_range=lb.get("max_range", _positive, 10.0),
        fov_deg=lb.get("fov_deg", _fov, 360.0),
        noise=lb.get("noise", _noise, NoiseConfig()),
        dropout=lb.get("dropout", _probability, 0.0),
    )
    lb.done()
    o = t.table("odometry")
    odometry = OdometryConfig(
        enabled=o.get("enabled", _bool, True),
        ticks_per_rev=o.get("ticks_per_rev", _pos_int, 1000),
        radius_error_std=o.get("radius_error_std", _nonneg, 0.0),
        tick_noise_std=o.get("tick_noise_std", _nonneg, 0.0),
    )
    o.done()
    q = t.table("quad_odometry")
    quad = QuadOdometryConfig(
        enabled=q.get("enabled", _bool, True),
        velocity_noise_std=q.get("velocity_noise_std", _nonneg, 0.02),
        yaw_rate_noise_std=q.get("yaw_rate_noise_std", _nonneg, 0.01),
        velocity_bias_walk=q.get("velocity_bias_walk", _nonneg, 0.005),
    )
    q.done()
    t.done()
    return SensorsConfig(bearing, rng_cfg, landmark, odometry, quad)


def _fov(v: Any, key: str) -> float:
    x = _positive(v, key)
    if x > 360.0:
        raise ScenarioError(f"{key}: must be in (0, 360], got {v!r}")
    return x


@dataclass(frozen=True)
class _Group:
    """One ``[[robots]]`` table, parsed but not yet placed."""

    table: _Table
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
    half = np.asarray(layout.size) / 2
    parsed = []
    total = 0
    for g_index, g in enumerate(groups):
        t = _Table(g, f"robots[{g_index}]")
        kind = t.get("kind", _choice(ROBOT_KINDS))
        count = t.get("count", _pos_int, 1)
        prefix = t.get("name", _str, None)
        motion = t.get("motion", _choice(MOTIONS[kind]), DEFAULT_MOTION[kind])
        speed = t.get("speed", _positive, DEFAULT_SPEED[kind])
        if speed > MAX_SPEED[kind]:
            raise ScenarioError(f"{t.key('speed')}: at most {MAX_SPEED[kind]} m/s for {kind}")
        poses = t.get("poses", _rows((2, 3)), None)
        if poses is not None:
            if len(poses) != count:
                raise ScenarioError(f"{t.key('poses')}: {len(poses)} poses for count = {count}")
            poses[np.isnan(poses[:, 2]), 2] = 0.0
        altitude = t.get("altitude", _positive, 1.0) if kind == "quadrotor" else 0.0
        if kind == "quadrotor" and altitude > layout.height - 0.1:
            raise ScenarioError(
                f"{t.key('altitude')}: {altitude} m is above the arena's height "
                f"({layout.height} m, less 0.1 m clearance)"
            )
        waypoints = _waypoints(t, count, motion, kind, layout)
        loop = t.get("loop", _bool, True)
        leader = t.get("leader", _int, None)
        offsets = t.get("offsets", _rows((2,)), None)
        if motion == "formation":
            if leader is None or offsets is None:
                raise ScenarioError(f"{t.path}: motion = 'formation' needs leader and offsets")
            if len(offsets) != count:
                raise ScenarioError(f"{t.key('offsets')}: {len(offsets)} offsets, count {count}")
        t.done()
        parsed.append(
            _Group(
                t,
                kind,
                count,
                prefix,
                motion,
                speed,
                poses,
                altitude,
                waypoints,
                loop,
                leader,
                offsets,
            )
        )
        total += count

    robots: list[RobotConfig] = []
    placed: list[tuple[float, float, float]] = []  # x, y, footprint radius
    for g in parsed:
        t, kind, count, poses, leader = g.table, g.kind, g.count, g.poses, g.leader
        if leader is not None and not 0 <= leader < total:
            raise ScenarioError(f"{t.key('leader')}: no robot with index {leader}")
        radius = FOOTPRINT_RADIUS[kind]
        for k in range(count):
            index = len(robots)
            if leader is not None and leader == index:
                raise ScenarioError(f"{t.key('leader')}: robot {index} cannot lead itself")
            if poses is not None:
                pose = tuple(float(v) for v in poses[k])
                problem = _placement_problem(pose[:2], radius, half, layout, placed)
                if problem:
                    raise ScenarioError(f"{t.key('poses')}[{k}]: {problem}")
            else:
                pose = _random_pose(rng, radius, half, layout, placed, t.key("count"))
            placed.append((pose[0], pose[1], radius))
            prefix = g.prefix
            name = (prefix if count == 1 else f"{prefix}{k}") if prefix else f"{kind}{index}"
            if any(r.name == name for r in robots):
                raise ScenarioError(f"{t.key('name')}: robot name {name!r} used twice")
            robots.append(
                RobotConfig(
                    index=index,
                    kind=kind,
                    name=name,
                    pose=pose,
                    motion=g.motion,
                    speed=g.speed,
                    waypoints=g.waypoints[k] if g.waypoints is not None else np.zeros((0, 2)),
                    loop=g.loop,
                    altitude=g.altitude,
                    leader=-1 if leader is None else leader,
                    offset=tuple(g.offsets[k]) if g.offsets is not None else (0.0, 0.0),
                )
            )
    return robots


def _waypoints(t: _Table, count: int, motion: str, kind: str, layout: ArenaLayout):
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
        w = _rows(widths)(lst, sub)
        if len(w) == 0:
            raise ScenarioError(f"{sub}: needs at least one waypoint")
        if np.any(np.abs(w[:, :2]) > half):
            raise ScenarioError(f"{sub}: waypoint outside the arena")
        if w.shape[1] == 3 and np.any(w[:, 2] > layout.height - 0.1):
            raise ScenarioError(f"{sub}: waypoint above the arena's height")
        out.append(w)
    return out


def _placement_problem(xy, radius, half, layout: ArenaLayout, placed) -> str | None:
    x, y = xy
    if abs(x) + radius > half[0] or abs(y) + radius > half[1]:
        return "robot outside the arena"
    for px, py, pr in layout.pillars:
        if np.hypot(x - px, y - py) < radius + pr:
            return "robot overlaps a pillar"
    for w in layout.walls:
        if _point_segment_distance(np.array([x, y]), w) < radius + layout.wall_thickness / 2:
            return "robot overlaps a wall"
    for lx, ly, _ in layout.landmarks:
        if np.hypot(x - lx, y - ly) < radius + layout.landmark_radius:
            return "robot overlaps a landmark"
    for k, (ox, oy, orad) in enumerate(placed):
        if np.hypot(x - ox, y - oy) < radius + orad:
            return f"robot overlaps robot {k}"
    return None


def _random_pose(rng, radius, half, layout, placed, key) -> tuple[float, float, float]:
    margin = radius + 0.02
    for _ in range(10000):
        xy = rng.uniform(-half + margin, half - margin)
        # A little clearance beyond touching keeps random robots from starting in contact.
        if _placement_problem(xy, radius + 0.01, half, layout, placed) is None:
            return (float(xy[0]), float(xy[1]), float(rng.uniform(-np.pi, np.pi)))
    raise ScenarioError(f"{key}: cannot place that many robots in the arena without overlap")


def _point_segment_distance(p: np.ndarray, w: np.ndarray) -> float:
    a, b = w[:2], w[2:]
    ab = b - a
    s = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
    return float(np.hypot(*(p - (a + s * ab))))
