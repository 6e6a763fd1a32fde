"""Kennedy et al. Fig. 5 on a simulated run: maximal rigid components of the global-bearing
problem at every sensing tick, coloured in a rerun log of the run.

One trial simulates a scenario (``scenario``: the name of a shipped scenario, e.g.
``pillars`` (two pairs of random pillars, the paper's visibility model 3), or a path to a
TOML file). Its seed is replaced by one drawn from the
trial's seed (so random pillars, paths and noise are the trial's), its duration by
``duration`` and its bearing sensor's range by ``max_range``. Fig. 5 uses 1.5 m on uniform
nodes; the 20 robots of ``pillars`` gather in the middle of the arena, where at 1.5 m they are
one rigid component at about 90 % of the ticks, so the default is 1.0 m (several components
at most ticks; ``--set max_range=1.5`` gives the paper's range). At every
tick the measured bearings are rotated into the world frame by each robot's true heading (the
compass case, :func:`~teamloc.adapters.global_bearings`, one tick per problem) and
split into maximal rigid components (Theorems 2-3,
:func:`~teamloc.estimators.bearing.rigid_components`). Each component with three or more
nodes is aligned to the truth by a similarity (Sec. V-B) for the error. The row summarises
the ticks.

The report re-simulates the first trial (deterministic in its seed) and writes

* ``run.rrd``: :func:`teamloc.sim.rerun_log.log_recording` of the run plus, through its
  ``extra_logging`` hook, ``world/sensing/rigid_components`` (every bearing edge of a tick as
  a line coloured by its component; two-node components thin and grey),
  ``world/sensing/rigid_component_nodes`` (each robot coloured by the largest component it
  belongs to) and the time series ``errors/rigid_component_error_mm`` and
  ``components/count``, ``components/largest``. Colours follow components over time: a
  component keeps the colour of the previous tick's component it shares most nodes with;
* ``kennedy_components.png``: top views (Fig. 5 style) at the first tick, the tick with the
  most components of three or more nodes, and the last tick;
* ``kennedy_components.md``: the statistics over ticks.
"""

from __future__ import annotations

import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from teamloc.adapters import global_bearings
from teamloc.estimators.bearing import RigidComponent, rigid_components
from teamloc.estimators.metrics import component_error
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import (
    draw_components,
    fmt,
    markdown_table,
    pyplot,
    save_figure,
    write_markdown,
)
from teamloc.sim.scenario import scenario_path

GREY = (150, 150, 150, 255)


def _scenario_file(scenario: str) -> Path:
    """A shipped scenario's name or a path to a TOML file (one-line error otherwise)."""
    try:
        return scenario_path(scenario)
    except FileNotFoundError as e:
        raise ValueError(f"scenario {scenario!r}: {e}") from None


def simulate(seed: int, scenario: str, duration: float, max_range: float):
    """The trial's recording.

    Parameters
    ----------
    seed : int
        The trial's seed; the scenario's own seed is drawn from it.
    scenario : str
        A shipped scenario's name or a path to a TOML file.
    duration : float
        Simulated time [s] (replaces the scenario's).
    max_range : float
        Bearing sensor range [m] (replaces the scenario's).

    Returns
    -------
    Recording
        The simulated run (deterministic in ``seed``).

    Raises
    ------
    ValueError
        If the scenario is not found.

    Examples
    --------
    >>> rec = simulate(1, "pillars", 1.0, 1.0)  # doctest: +SKIP
    """
    from teamloc.sim.world import World  # MuJoCo only where a trial simulates

    sc: dict[str, Any] = tomllib.loads(_scenario_file(scenario).read_text(encoding="utf-8"))
    sc["seed"] = int(np.random.SeedSequence(seed).generate_state(1, np.uint64)[0])
    sc["duration"] = duration
    sensors = sc.setdefault("sensors", {})
    sensors.setdefault("bearing", {})["max_range"] = max_range
    return World(sc).run()


def tick_components(rec, tick: int) -> tuple[np.ndarray, list[RigidComponent], float]:
    """The global-bearing problem of one tick (true headings) and its rigid components.

    Parameters
    ----------
    rec : Recording
        A simulated run.
    tick : int
        The tick.

    Returns
    -------
    edges : numpy.ndarray
        (m, 2) (observer, target) of the tick's bearings.
    components : list of RigidComponent
        The maximal rigid components (none without bearings).
    seconds : float
        Wall time of the solve.

    Examples
    --------
    >>> edges, comps, _ = tick_components(rec, 0)  # doctest: +SKIP
    """
    edges, dirs = global_bearings(rec, tick)
    if len(edges) == 0:
        return edges, [], 0.0
    start = time.perf_counter()
    comps = rigid_components(rec.n_robots, edges, dirs)
    return edges, comps, time.perf_counter() - start


def _error_mm(comps: list[RigidComponent], truth: np.ndarray) -> float:
    big = [c for c in comps if len(c.nodes) >= 3]
    return 1000 * component_error(big, truth).mean if big else float("nan")


def components_trial(
    seed: int, scenario: str, duration: float = 20.0, max_range: float = 1.0
) -> Row:
    """One simulated run; statistics of its per-tick rigid components (module docstring).

    Parameters
    ----------
    seed : int
        The trial's seed.
    scenario : str
        A shipped scenario's name or a path to a TOML file.
    duration : float, default 20.0
        Simulated time [s].
    max_range : float, default 1.0
        Bearing sensor range [m].

    Returns
    -------
    dict
        ``seed``, ``n_robots``, ``n_ticks``; over the ticks: mean number of components and
        size of the largest, fraction of ticks with one component, mean fraction of robots in
        components of three or more, fraction of ticks with such components, median and
        90th-percentile error [mm], median solve time [ms].

    Raises
    ------
    ValueError
        If the scenario is not found.

    Examples
    --------
    >>> components_trial(1, "pillars", duration=1.0)["n_ticks"]  # doctest: +SKIP
    20
    """
    rec = simulate(seed, scenario, duration, max_range)
    n = rec.n_robots
    count, largest, coverage, errors, solve = [], [], [], [], []
    for tick in range(rec.n_ticks):
        _, comps, dt = tick_components(rec, tick)
        big = [c for c in comps if len(c.nodes) >= 3]
        count.append(len(comps))
        largest.append(max((len(c.nodes) for c in comps), default=0))
        coverage.append(len(np.unique(np.concatenate([c.nodes for c in big]))) / n if big else 0)
        errors.append(_error_mm(comps, rec.truth[tick, :, :2]))
        solve.append(dt)
    err = np.asarray(errors)
    ok = np.isfinite(err)
    return {
        "seed": seed,
        "n_robots": n,
        "n_ticks": rec.n_ticks,
        "mean_components": float(np.mean(count)),
        "mean_largest": float(np.mean(largest)),
        "fraction_one_component": float(np.mean(np.asarray(largest) == n)),
        "mean_node_coverage": float(np.mean(coverage)),
        "fraction_with_components": float(ok.mean()),
        "median_error_mm": float(np.median(err[ok])) if ok.any() else float("nan"),
        "p90_error_mm": float(np.percentile(err[ok], 90)) if ok.any() else float("nan"),
        "median_solve_ms": 1000 * float(np.median(solve)),
    }


def track_colours(per_tick: list[list[RigidComponent]], palette: int = 20) -> list[list[int]]:
    """A palette index per component per tick, stable over time.

    Components of three or more nodes choose in decreasing size: each takes the colour of the
    previous tick's component it shares the most nodes with (at least two), else a colour the
    previous tick did not use, else any free one.

    Parameters
    ----------
    per_tick : list of list of RigidComponent
        The components of every tick.
    palette : int, default 20
        Number of colours.

    Returns
    -------
    list of list of int
        Per tick, the colour of each component (-1: a two-node component).

    Examples
    --------
    >>> from types import SimpleNamespace as C
    >>> tri, pair = C(nodes=np.array([0, 1, 2])), C(nodes=np.array([3, 4]))
    >>> track_colours([[tri, pair], [pair, tri]])
    [[0, -1], [-1, 0]]
    """
    out: list[list[int]] = []
    prev: dict[int, set[int]] = {}
    for comps in per_tick:
        colours = [-1] * len(comps)
        now: dict[int, set[int]] = {}
        for k in sorted(range(len(comps)), key=lambda k: -len(comps[k].nodes)):
            nodes = set(comps[k].nodes.tolist())
            if len(nodes) < 3:
                continue
            best = max(
                ((len(nodes & old), c) for c, old in prev.items() if c not in now),
                default=(0, -1),
            )
            if best[0] >= 2:
                colour = best[1]
            else:
                free = [c for c in range(palette) if c not in now]
                fresh = [c for c in free if c not in prev]
                colour = (fresh or free or [len(now) % palette])[0]
            colours[k] = colour
            now[colour] = nodes
        prev = now
        out.append(colours)
    return out


@dataclass(frozen=True)
class _Drawing:
    """What the rerun log shows of every tick's components (:func:`component_logger`)."""

    segments: list  # one (2, 3) line per measured pair, all ticks
    segment_rgba: list
    segment_radii: list
    segment_counts: list  # lines per tick
    node_rgba: np.ndarray  # (T, N, 4) each robot in its largest component's colour
    count: list  # components per tick
    largest: list
    error_mm: list


def _drawing(rec, per_tick, eyes: np.ndarray) -> _Drawing:
    """Colour every tick's pairs and robots by their tracked component colours."""
    from matplotlib import colormaps

    cmap = colormaps["tab20"]
    rgba = [tuple(int(255 * c) for c in cmap(k)) for k in range(20)]
    colours = track_colours([comps for _, comps, _ in per_tick])
    d = _Drawing(
        [], [], [], [], np.tile(np.array(GREY, np.uint8), (*eyes.shape[:2], 1)), [], [], []
    )
    for tick, ((edges, comps, _), cols) in enumerate(zip(per_tick, colours, strict=True)):
        # One line per measured pair: both senses of a pair lie in the same component.
        first = {}
        for c, col in zip(comps, cols, strict=True):
            for e in c.edges.tolist():
                first.setdefault(tuple(sorted(edges[e].tolist())), col)
        for (i, j), col in first.items():
            d.segments.append(eyes[tick, [i, j]])
            d.segment_rgba.append(GREY if col < 0 else rgba[col])
            d.segment_radii.append(0.004 if col < 0 else 0.01)
        d.segment_counts.append(len(first))
        for c, col in sorted(zip(comps, cols, strict=True), key=lambda x: len(x[0].nodes)):
            if col >= 0:  # smallest first: a node shows the largest component it is in
                d.node_rgba[tick, c.nodes] = rgba[col]
        d.count.append(len(comps))
        d.largest.append(max((len(c.nodes) for c in comps), default=0))
        d.error_mm.append(_error_mm(comps, rec.truth[tick, :, :2]))
    return d


def component_logger(rec, per_tick: list[tuple[np.ndarray, list[RigidComponent], float]]):
    """The ``extra_logging`` hook of :func:`teamloc.sim.rerun_log.log_recording` that logs
    the components of every tick (module docstring).

    Parameters
    ----------
    rec : Recording
        The simulated run.
    per_tick : list of tuple
        :func:`tick_components` of every tick.

    Returns
    -------
    callable
        ``log(stream, time_columns)``.

    Examples
    --------
    >>> per_tick = [tick_components(rec, t) for t in range(rec.n_ticks)]  # doctest: +SKIP
    >>> log_recording(rec, "run.rrd", extra_logging=component_logger(rec, per_tick))
    ... # doctest: +SKIP
    """
    from teamloc.sim.analysis import eye_positions

    eyes = eye_positions(rec)
    d = _drawing(rec, per_tick, eyes)

    def log(stream, times) -> None:
        _log_lines(stream, times, d)
        _log_nodes(stream, times, d, eyes)
        _log_series(stream, times, d, rec.times)

    return log


def _log_lines(stream, times, d: _Drawing) -> None:
    import rerun as rr

    counts = np.asarray(d.segment_counts)
    if counts.sum():
        stream.send_columns(
            "world/sensing/rigid_components",
            indexes=times,
            columns=rr.LineStrips3D.columns(
                strips=np.asarray(d.segments),
                colors=np.asarray(d.segment_rgba, dtype=np.uint8),
                radii=np.asarray(d.segment_radii),
            ).partition(counts),
        )


def _log_nodes(stream, times, d: _Drawing, eyes: np.ndarray) -> None:
    import rerun as rr

    n_ticks, n_robots = eyes.shape[:2]
    stream.send_columns(
        "world/sensing/rigid_component_nodes",
        indexes=times,
        columns=rr.Points3D.columns(
            positions=eyes.reshape(-1, 3),
            colors=d.node_rgba.reshape(-1, 4),
            radii=np.full(n_ticks * n_robots, 0.045),
        ).partition(np.full(n_ticks, n_robots)),
    )


def _log_series(stream, times, d: _Drawing, tick_times: np.ndarray) -> None:
    import rerun as rr

    for path, values in (("components/count", d.count), ("components/largest", d.largest)):
        stream.send_columns(
            path, indexes=times, columns=rr.Scalars.columns(scalars=np.asarray(values, float))
        )
    e = np.asarray(d.error_mm)
    ok = np.isfinite(e)
    if ok.any():
        ticks = np.flatnonzero(ok)
        stream.send_columns(
            "errors/rigid_component_error_mm",
            indexes=[
                rr.TimeColumn("tick", sequence=ticks),
                rr.TimeColumn("sim_time", duration=tick_times[ticks]),
            ],
            columns=rr.Scalars.columns(scalars=e[ok]),
        )


def write_run(rec, out_dir: Path) -> tuple[Path, Path]:
    """The rerun log of a run with its components coloured, and the Fig.-5-style PNG.

    Parameters
    ----------
    rec : Recording
        The simulated run.
    out_dir : Path
        Where to write.

    Returns
    -------
    tuple of Path
        ``run.rrd`` and ``kennedy_components.png``: top views at the first tick, the tick with
        the most components of three or more nodes, and the last tick.

    Examples
    --------
    >>> rrd, png = write_run(rec, Path("runs/kc"))  # doctest: +SKIP
    """
    from teamloc.sim.rerun_log import log_recording

    per_tick = [tick_components(rec, t) for t in range(rec.n_ticks)]
    rrd = log_recording(
        rec, Path(out_dir) / "run.rrd", rays_every=5, extra_logging=component_logger(rec, per_tick)
    )
    busiest = int(np.argmax([sum(len(c.nodes) >= 3 for c in comps) for _, comps, _ in per_tick]))
    ticks = sorted({0, busiest, rec.n_ticks - 1})
    fig, axes = pyplot().subplots(1, len(ticks), figsize=(4.4 * len(ticks), 4.6), squeeze=False)
    for ax, tick in zip(axes[0], ticks, strict=True):
        _top_view(ax, rec, tick, per_tick[tick])
    max_range = rec.config.get("sensors", {}).get("bearing", {}).get("max_range")
    fig.suptitle(
        f"Maximal rigid components of a simulated run ({rec.config.get('name', 'run')}, "
        f"{rec.n_robots} robots, bearing range {max_range} m, true headings); grey: single edges",
        fontsize=10,
    )
    return rrd, save_figure(fig, Path(out_dir) / "kennedy_components.png")


def _top_view(ax, rec, tick: int, components) -> None:
    arena = rec.config.get("arena", {})
    half = np.asarray(arena.get("size", [4.0, 4.0]), dtype=float) / 2
    edges, comps, _ = components
    draw_components(
        ax, rec.truth[tick, :, :2], edges, comps, arena.get("walls", []), arena.get("pillars", [])
    )
    ax.set_xlim(-half[0] - 0.1, half[0] + 0.1)
    ax.set_ylim(-half[1] - 0.1, half[1] + 0.1)
    ax.set_aspect("equal")
    big = sum(len(c.nodes) >= 3 for c in comps)
    ax.set_title(f"t = {rec.times[tick]:.1f} s: {len(comps)} components, {big} of ≥ 3 nodes")


_COLUMNS = [
    ("mean_components", "components", ".2f"),
    ("mean_largest", "largest", ".2f"),
    ("fraction_one_component", "all in one", ".3f"),
    ("mean_node_coverage", "nodes in ≥ 3", ".3f"),
    ("median_error_mm", "median error (mm)", ".2f"),
    ("p90_error_mm", "p90 error (mm)", ".2f"),
    ("median_solve_ms", "solve (ms)", ".2f"),
]


def components_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Statistics per trial (markdown); ``run.rrd`` and the PNG of the first trial.

    Parameters
    ----------
    rows : list of dict
        The run's rows (:func:`components_trial`).
    out_dir : Path
        Where to write.

    Returns
    -------
    list of Path
        ``kennedy_components.md``, and with rows the PNG and ``run.rrd`` of the first trial
        (re-simulated from its seed).

    Examples
    --------
    >>> paths = components_report(rows, Path("runs/kc"))  # doctest: +SKIP
    """
    out_dir = Path(out_dir)
    rows = sorted(rows, key=lambda r: (str(r["scenario"]), r["trial"]))
    header = ["scenario", "trial", "robots", "ticks"] + [label for _, label, _ in _COLUMNS]
    table = [
        [str(r["scenario"]), str(r["trial"]), str(r["n_robots"]), str(r["n_ticks"])]
        + [fmt(r[k], spec) for k, _, spec in _COLUMNS]
        for r in rows
    ]
    md = write_markdown(
        out_dir / "kennedy_components.md",
        [
            "Per tick: maximal rigid components of the global-bearing problem (true headings); "
            "error of the components of three or more nodes after a similarity alignment; "
            "statistics over the ticks of each run.",
            "",
            *markdown_table(header, table),
        ],
    )
    if not rows:
        return [md]
    r = rows[0]
    rec = simulate(int(r["seed"]), r["scenario"], float(r["duration"]), float(r["max_range"]))
    rrd, png = write_run(rec, out_dir)
    return [md, png, rrd]


register(
    Experiment(
        name="kennedy_components",
        description="Kennedy et al. Fig. 5 on a simulated run: maximal rigid components of the "
        "global-bearing problem at every tick (true headings), coloured in the run's rerun log "
        "(run.rrd) and in top views",
        grid={"scenario": ["pillars"]},
        trial=components_trial,
        report=components_report,
        trials=1,
        fixed={"duration": 20.0, "max_range": 1.0},
    )
)
