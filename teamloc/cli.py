"""The ``teamloc`` command line.

    teamloc demo [--out DIR]                 simulate a mixed team for 30 s and localize it
    teamloc simulate SCENARIO --out DIR      run a scenario file (recording + .rrd)
    teamloc localize PATH --out DIR          localize a team: a simulated run or MRCLAM data
    teamloc info PATH                        summary of a recording or an MRCLAM dataset
    teamloc log-rrd PATH [--out FILE]        (re)create the rerun log of a recording/dataset
    teamloc experiment list|run|report ...   paper reproductions and sweeps

Bad input (scenario errors, missing or malformed files) prints one line on stderr and exits
with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from teamloc.experiments.cli import add_subcommand as add_experiment_commands
from teamloc.sim.recording import FILENAME, Recording

RRD_NAME = "run.rrd"

DEMO_SCENARIO: dict[str, Any] = {
    "name": "demo",
    "seed": 7,
    "duration": 30.0,
    "physics_dt": 0.005,
    "control_rate": 50.0,
    "sensing_rate": 20.0,
    "arena": {
        "kind": "pillars",
        "size": [4.0, 4.0],
        "n_pillars": 4,
        "landmarks": [[0.0, 1.8], [0.0, -1.8], [1.8, 0.0], [-1.8, 0.0]],
    },
    "robots": [
        {"kind": "epuck", "count": 8, "motion": "random_waypoints"},
        {
            "kind": "quadrotor",
            "count": 2,
            "altitude": 1.0,
            "motion": "waypoints",
            "waypoints": [
                # a loop that keeps 0.45 m clear of the layout's pillars
                [[-0.9, -0.6], [0.2, -0.7], [0.8, 0.6], [-0.7, 0.7]],
                [[1.0, 0.0, 1.4], [-1.0, 0.0, 0.8]],
            ],
        },
    ],
    "sensors": {
        "bearing": {"max_range": 2.5, "noise": {"kind": "gaussian", "std_deg": 0.5}},
        "range": {"max_range": 3.0, "noise_std": 0.02},
        "landmark_bearing": {"max_range": 6.0, "noise": {"kind": "gaussian", "std_deg": 0.5}},
        "odometry": {"ticks_per_rev": 1000},
    },
}


class CliError(Exception):
    """A user-facing error: printed on one line, exit code 2."""


def _simulate(scenario: Any, out: Path, rrd: bool, quiet: bool = False) -> int:
    from tqdm import tqdm

    from teamloc.sim.analysis import summary_metrics
    from teamloc.sim.world import World

    t0 = time.perf_counter()
    world = World(scenario)
    sc = world.scenario
    with tqdm(
        total=sc.duration,
        unit="sim s",
        desc=sc.name,
        disable=quiet,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]",
    ) as bar:
        rec = world.run(progress=lambda t: bar.update(t - bar.n))
    t_sim = time.perf_counter() - t0
    path = rec.save(out)
    lines = [f"recording: {path}"]
    if rrd:
        from teamloc.sim.rerun_log import log_recording  # only when the log is written

        t1 = time.perf_counter()
        log_recording(rec, out / RRD_NAME)
        lines.append(f"rerun log: {out / RRD_NAME}  ({time.perf_counter() - t1:.2f} s)")
    if not quiet:
        _print_summary(summary_metrics(rec))
        print(
            f"simulated {sc.duration:g} s in {t_sim:.1f} s ({sc.duration / t_sim:.1f}x real time)"
        )
        print("\n".join(lines))
    return 0


def _print_summary(s: dict[str, Any]) -> None:
    """Print a :func:`~teamloc.sim.analysis.summary_metrics` dict: team, the rows of every
    stream that has some, and each stream's error figures (registry order)."""
    from teamloc.sim.registry import STREAMS

    robots = ", ".join(f"{n} {k}" for k, n in s["robots"].items())
    print(
        f"robots: {robots}; landmarks: {s['landmarks']}; ticks: {s['ticks']} "
        f"({s['duration_s']:.1f} s)"
    )
    print("measurements: " + ", ".join(f"{k} {s[k]}" for k in STREAMS if s.get(k)))
    for stream in STREAMS.values():
        for m in stream.metrics:
            st = s.get(m.key)
            if st and st.get("n"):
                extra = f", std {st['std']:.4f}" if "std" in st else f", p90 {st['p90']:.4f}"
                print(
                    f"{m.label}: mean {st['mean']:.4f} {m.unit}, median {st['median']:.4f}{extra}"
                )


def _load_any(path: Path, start: float | None = None, end: float | None = None) -> Recording:
    """A saved recording (dir or .npz) or an MRCLAM dataset (folder, archive or name such as
    ``MRCLAM_Dataset6``); ``start`` and ``end`` [s] cut an MRCLAM dataset's time span."""
    from teamloc.sim.datasets import find_dataset, load_mrclam, looks_like_mrclam

    if not path.exists():
        # Not a path: an MRCLAM dataset's name, looked up in TEAMLOC_DATA and the data dir.
        try:
            path = find_dataset(path)
        except FileNotFoundError as exc:
            raise CliError(str(exc)) from None
    if (path.is_dir() and (path / FILENAME).is_file()) or path.suffix == ".npz":
        if start is not None or end is not None:
            raise CliError("--start/--end: only for MRCLAM datasets")
        return Recording.load(path)
    if looks_like_mrclam(path):
        return load_mrclam(path, start=start, end=end)
    raise CliError(f"{path}: neither a teamloc recording ({FILENAME}) nor an MRCLAM dataset")


_CREATED: list[Path] = []  # output folders this process created (removed again if left empty)


def _output_dir(value: str) -> Path:
    """``--out`` as a directory that exists and takes files, checked before a long run (by
    writing a file there: permission bits do not tell for root, or for /proc and /sys)."""
    if not str(value).strip():
        raise CliError("--out: an empty path")
    out = Path(value)
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out}: exists and is not a directory")
    missing = [p for p in (out, *out.parents) if not p.exists()]
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"--out {out}: cannot create it ({exc.strerror or exc})") from None
    _CREATED.extend(missing)  # deepest first
    try:
        fd, probe = tempfile.mkstemp(dir=out, prefix=".teamloc-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise CliError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    return out


def _remove_empty_outputs() -> None:
    """Remove the output folders this process created that are still empty (an interrupted
    or failed command leaves nothing behind)."""
    for path in _CREATED:
        try:
            path.rmdir()
        except OSError:
            break  # not empty (or gone): its parents are not empty either
    _CREATED.clear()


def _output_file(value: str) -> Path:
    """An output file's path whose folder exists and is writable (not created)."""
    out = Path(value)
    if not str(value).strip() or out.is_dir():
        raise CliError(f"--out {value!r}: must name a file")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise CliError(f"--out {out}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"--out {out}: folder {parent} is not writable")
    return out


def cmd_demo(args: argparse.Namespace) -> int:
    """``teamloc demo``: simulate :data:`DEMO_SCENARIO`, then localize the team."""
    out = _output_dir(args.out)
    code = _simulate(DEMO_SCENARIO, out, rrd=False)
    if code:
        return code
    print()
    return _localize(
        Recording.load(out), out, method="smoother", without=None, rrd=not args.no_rrd, quiet=False
    )


def cmd_localize(args: argparse.Namespace) -> int:
    """``teamloc localize``: localize a team from a recording or an MRCLAM dataset."""
    from teamloc.estimators.team_localization import MAX_WINDOW, LocalizerConfig

    if not 1 <= args.keyframe_every <= 10:
        raise CliError(f"--keyframe-every: an integer in [1, 10], got {args.keyframe_every}")
    if not 2 <= args.window <= MAX_WINDOW:
        raise CliError(f"--window: an integer in [2, {MAX_WINDOW}], got {args.window}")
    if args.method != "smoother" and (args.keyframe_every != 1 or args.window != 20):
        raise CliError("--window / --keyframe-every: options of --method smoother only")
    without = _one_without(args.without)
    for name in ("start", "end"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise CliError(f"--{name}: a number of seconds, got {value}")
    config = LocalizerConfig(window=args.window, keyframe_every=args.keyframe_every)
    rec = _load_any(Path(args.path), start=args.start, end=args.end)
    out = _output_dir(args.out)
    settings = {
        "input": str(args.path),
        "method": args.method,
        "without": without,
        "window": args.window,
        "keyframe_every": args.keyframe_every,
        "start": args.start,
        "end": args.end,
    }
    return _localize(
        rec,
        out,
        method=args.method,
        without=without,
        rrd=not args.no_rrd,
        quiet=args.quiet,
        config=config,
        settings=settings,
    )


def _one_without(values: list[str] | None) -> str | None:
    """The ``--without`` value; given twice is an error (the settings do not combine)."""
    if not values:
        return None
    if len(values) > 1:
        shown = " and ".join(repr(v) for v in values)
        raise CliError(f"--without: give it once, got {shown}")
    return values[0]


def _localize(
    rec: Recording,
    out: Path,
    method: str,
    without: str | None,
    rrd: bool,
    quiet: bool,
    config=None,
    settings: dict[str, Any] | None = None,
) -> int:
    """Localize a recording's team; write estimates.npz and run.rrd; print the summary."""
    from teamloc.adapters.localization import save_estimates, team_data, truth
    from teamloc.estimators.team_data import tie_ticks
    from teamloc.estimators.team_localization import localize_team
    from teamloc.estimators.team_metrics import (
        localization_errors,
        relative_pose_errors,
        to_team_frame,
    )

    model, data = team_data(rec, without=without)
    misses = _kernel_compilations()
    t0 = time.perf_counter()
    res = localize_team(model, data, method, config)
    wall = time.perf_counter() - t0
    compiled = _kernel_compilations() - misses
    baseline = localize_team(model, data, "dead-reckoning") if method != "dead-reckoning" else res
    true_pos, true_yaw = truth(rec)
    if res.frame == "team":
        true_pos, true_yaw = to_team_frame(true_pos, true_yaw)
    tie = tie_ticks(data, model, res.frame)
    settings = settings or {"method": method, "without": without}
    try:
        path = save_estimates(out, res, rec.names, tie, settings=settings)
    except OSError as exc:
        raise CliError(f"--out {out}: cannot write the estimates ({exc.strerror or exc})") from None
    names = [str(n) for n in rec.names]
    air = model.air

    def errors(r, positions=None, yaw=None):
        return localization_errors(
            r.positions if positions is None else positions,
            r.yaw if yaw is None else yaw,
            r.covariance,
            r.localized,
            true_pos,
            true_yaw,
            air=air,
            tie=tie,
            names=names,
        )

    ours, dr = errors(res), errors(baseline)
    # Without landmarks the frame is the team's own: pairs' relative positions are the measure.
    rel = (
        relative_pose_errors(res.positions, res.yaw, res.localized, true_pos, true_yaw)
        if res.frame == "team"
        else None
    )
    # The smoother's later looks at the same ticks (positions and headings only).
    later = {}
    if res.lagged_positions is not None:
        later["fixed-lag"] = errors(res, res.lagged_positions, res.lagged_yaw)
    if res.smoothed_positions is not None:
        later["whole run"] = errors(res, res.smoothed_positions, res.smoothed_yaw)
    lines = [f"estimates: {path}"]
    if rrd:
        from teamloc.sim.rerun_estimates import log_localization

        t1 = time.perf_counter()
        est, base = _world_estimates(rec, res), _world_estimates(rec, baseline)
        try:
            log_localization(
                rec, est, out / RRD_NAME, baseline=base if baseline is not res else None
            )
        except OSError as exc:
            raise CliError(
                f"--out {out}: cannot write {RRD_NAME} ({exc.strerror or exc})"
            ) from None
        lines.append(f"rerun log: {out / RRD_NAME}  ({time.perf_counter() - t1:.2f} s)")
    if not quiet:
        duration = float(rec.times[-1] - rec.times[0]) if rec.n_ticks > 1 else 0.0
        reference = names[config.reference if config is not None else 0]
        _print_localization(res, ours, dr, names, wall, duration, without, later, rel, reference)
        no_odometry = [n for r, n in enumerate(names) if not np.any(data.odometry["robot"] == r)]
        if no_odometry:
            print(
                f"note: no odometry for {', '.join(no_odometry)}: between measurements their "
                "estimates follow a random walk of LocalizerConfig.fallback_speed per square-root "
                "second in each coordinate"
            )
        if compiled:
            print(
                f"  (this run compiled {compiled} numba kernels, as the first run on a machine "
                "does; later runs load them from the cache and take a fraction of this time)"
            )
        print("\n".join(lines))
    return 0


def _world_estimates(rec: Recording, res):
    """Estimates mapped into the world for display (team frame: through the reference robot's
    true first pose, which defines that frame)."""
    from teamloc.adapters.localization import truth
    from teamloc.sim.rerun_estimates import Estimates

    pos, yaw = res.positions.copy(), res.yaw.copy()
    if res.frame == "team":
        true_pos, true_yaw = truth(rec)
        c, s = np.cos(true_yaw[0, 0]), np.sin(true_yaw[0, 0])
        x, y = pos[..., 0].copy(), pos[..., 1].copy()
        pos[..., 0] = true_pos[0, 0, 0] + c * x - s * y
        pos[..., 1] = true_pos[0, 0, 1] + s * x + c * y
        yaw = yaw + true_yaw[0, 0]
    return Estimates(positions=pos, yaw=yaw, covariance=res.covariance, localized=res.localized)


def _kernel_compilations() -> int:
    """Numba kernels of the loaded teamloc modules compiled so far in this process (cache
    misses: not found in, or stale in, the on-disk cache)."""
    kernels = {}  # by id: a kernel imported into several modules counts once
    for name, module in list(sys.modules.items()):
        if name.startswith("teamloc.") and module is not None:
            for obj in vars(module).values():
                if hasattr(obj, "py_func") and hasattr(getattr(obj, "stats", None), "cache_misses"):
                    kernels[id(obj)] = obj
    return sum(sum(k.stats.cache_misses.values()) for k in kernels.values())


def _print_localization(
    res, ours, dr, names, wall, duration, without, later, rel, reference
) -> None:
    frame = "world frame" if res.frame == "world" else f"team frame ({reference}'s start = origin)"
    setting = f", without {without}" if without else ""
    print(f"localization: {res.method}, {frame}{setting}")
    if ours.n == 0:
        print(
            "no robot was localized against ground truth: nothing tied the robots to landmarks or "
            "to each other in this span (or there is no ground truth)"
        )
    print(
        f"{'robot':<12}{'RMSE m':>9}{'median':>9}{'p90':>9}{'head deg':>10}   dead reckoning RMSE m"
    )
    for name in names:
        p, m, q, h = ours.per_robot[name]
        base = dr.per_robot[name][0]
        print(f"{name:<12}{p:>9.3f}{m:>9.3f}{q:>9.3f}{np.degrees(h):>10.2f}   {base:.3f}")
    print(
        f"{'all, online':<12}{ours.position_rmse:>9.3f}{ours.position_median:>9.3f}"
        f"{ours.position_p90:>9.3f}"
        f"{np.degrees(ours.heading_rmse):>10.2f}   {dr.position_rmse:.3f}"
    )
    for label, e in later.items():
        print(
            f"{label:<12}{e.position_rmse:>9.3f}{e.position_median:>9.3f}{e.position_p90:>9.3f}"
            f"{np.degrees(e.heading_rmse):>10.2f}   (the same ticks, estimated later)"
        )
    if rel is not None and len(rel):
        print(
            f"relative positions of robot pairs (frame-free): median {np.median(rel):.3f} m, "
            f"p90 {np.percentile(rel, 90):.3f} m"
        )
    placed = ", ".join(f"{names[p.robot]} @{p.time:.2f}s {p.method}" for p in res.placements[:12])
    more = f" (+{len(res.placements) - 12})" if len(res.placements) > 12 else ""
    print(f"placed: {placed}{more}")
    never = [n for r, n in enumerate(names) if not res.localized[:, r].any()]
    if never:
        print(
            f"never placed: {', '.join(never)} (no measurements tied them to landmarks or to "
            "placed robots: too few, or not enough geometry, e.g. bearings alone without motion "
            "or range)"
        )
    if res.losses:
        print("lost (kidnap detector): " + ", ".join(f"{names[r]} tick {k}" for r, k in res.losses))
    print(
        f"coverage: {ours.coverage:.3f} of robot-ticks ({ours.coverage_after_tie:.3f} after each "
        f"robot's first tie); NEES {ours.nees:.2f} (expected {ours.nees_expected:.2f}); "
        f"gate: {res.accepted} accepted, {res.rejected} rejected"
    )
    rt = duration / wall if wall > 0 else float("inf")
    print(
        f"run time (wall clock): {wall:.2f} s for {duration:.1f} s of data ({rt:.1f}x real "
        f"time; estimates.npz runtime_s is CPU time: {res.runtime_s:.2f} s)"
    )


def cmd_simulate(args: argparse.Namespace) -> int:
    """``teamloc simulate``: run a scenario file."""
    from teamloc.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    return _simulate(scenario, _output_dir(args.out), rrd=not args.no_rrd, quiet=args.quiet)


def cmd_scenarios(args: argparse.Namespace) -> int:
    """``teamloc scenarios``: the shipped scenarios, one per line with its robots and arena."""
    from teamloc.sim.scenario import load_scenario, scenario_names

    for name in scenario_names():
        sc = load_scenario(name)
        kinds: dict[str, int] = {}
        for r in sc.robots:
            kinds[r.kind] = kinds.get(r.kind, 0) + 1
        team = ", ".join(f"{n} {k}" for k, n in kinds.items())
        print(f"{name:<16} {team}; {sc.arena_kind} arena, {sc.duration:g} s")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    """``teamloc info``: summary of a recording or an MRCLAM dataset."""
    from teamloc.sim.analysis import summary_metrics

    rec = _load_any(Path(args.path))
    s = summary_metrics(rec)
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    name = rec.config.get("name") or rec.config.get("dataset") or Path(args.path).name
    source = rec.meta.get("source") or rec.config.get("source") or "?"
    print(f"{name}  (source: {source})")
    _print_summary(s)
    print(f"memory: {s['memory_MB']} MB")
    return 0


def cmd_log_rrd(args: argparse.Namespace) -> int:
    """``teamloc log-rrd``: (re)create the rerun log."""
    from teamloc.sim.rerun_log import log_recording

    src = Path(args.path)
    rec = _load_any(src)
    if args.out:
        out = _output_file(args.out)
    elif src.is_dir():
        out = src / RRD_NAME
    else:
        out = Path(src.name.split(".")[0] + ".rrd")
    log_recording(rec, out, rays_every=args.rays_every)
    print(f"rerun log: {out}")
    return 0


def _add_localize_command(sub) -> None:
    """The ``localize`` subcommand."""
    loc = sub.add_parser(
        "localize",
        help="localize a team: a simulated run or an MRCLAM dataset",
        description="Fuse odometry, robot-to-robot and landmark measurements into every "
        "robot's pose at every tick; write DIR/estimates.npz and DIR/run.rrd and print the "
        "errors against ground truth.",
    )
    loc.add_argument(
        "path",
        help="run directory (recording.npz), or MRCLAM folder/archive or dataset name "
        "(looked up in TEAMLOC_DATA)",
    )
    loc.add_argument("--out", required=True, help="output directory")
    loc.add_argument(
        "--method",
        choices=("smoother", "ekf", "dead-reckoning"),
        default="smoother",
        help="fixed-lag smoother (default), centralized EKF, or dead reckoning",
    )
    loc.add_argument(
        "--without",
        action="append",
        metavar="WHAT",
        help="drop measurements: 'landmarks' (relative-only), 'landmarks:NAME,NAME' (those "
        "robots' landmark sightings) or 'robots' (robot-to-robot measurements)",
    )
    loc.add_argument(
        "--window",
        type=int,
        default=20,
        help="smoother: blocks in its window, in [2, 1000] (default 20)",
    )
    loc.add_argument(
        "--keyframe-every",
        type=int,
        default=1,
        metavar="K",
        help="smoother: one window block every K ticks, the ticks between joining the next "
        "(default 1; 2-3 for large teams at high sensing rates)",
    )
    loc.add_argument("--start", type=float, help="MRCLAM: first second of the dataset to use")
    loc.add_argument("--end", type=float, help="MRCLAM: the second to stop at")
    loc.add_argument("--no-rrd", action="store_true", help="skip the rerun log")
    loc.add_argument("--quiet", action="store_true", help="no summary")
    loc.set_defaults(func=cmd_localize)


def build_parser() -> argparse.ArgumentParser:
    """The ``teamloc`` argument parser (experiment commands included)."""
    p = argparse.ArgumentParser(
        prog="teamloc",
        description="Physics-simulated testbed for robot teams localizing from relative sensing.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    d = sub.add_parser(
        "demo",
        help="simulate the demo team (8 e-pucks + 2 quadrotors, 30 s) and localize it",
        description="Simulate 8 e-pucks and 2 quadrotors among pillars and landmarks for 30 s, "
        "localize the team from its own sensors (fixed-lag smoother), print the errors beside "
        "dead reckoning; write the recording, the estimates and the rerun log.",
    )
    d.add_argument("--out", default="runs/demo", help="output directory (default runs/demo)")
    d.add_argument("--no-rrd", action="store_true", help="skip the rerun log")
    d.set_defaults(func=cmd_demo)

    s = sub.add_parser(
        "simulate",
        help="run a scenario file",
        description="Run a TOML scenario; write DIR/recording.npz and DIR/run.rrd.",
    )
    s.add_argument(
        "scenario", help="scenario file (TOML) or a shipped scenario's name (teamloc scenarios)"
    )
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--no-rrd", action="store_true", help="skip the rerun log")
    s.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    s.set_defaults(func=cmd_simulate)

    sc = sub.add_parser(
        "scenarios",
        help="list the shipped scenarios",
        description="The scenarios shipped with teamloc, by name (teamloc simulate NAME).",
    )
    sc.set_defaults(func=cmd_scenarios)

    _add_localize_command(sub)

    i = sub.add_parser(
        "info",
        help="summarise a recording or an MRCLAM dataset",
        description="Counts per stream and errors against ground truth.",
    )
    i.add_argument("path", help="recording directory/.npz, or MRCLAM folder/archive")
    i.add_argument("--json", action="store_true", help="print the summary as JSON")
    i.set_defaults(func=cmd_info)

    r = sub.add_parser(
        "log-rrd",
        help="(re)create the rerun log of a recording or dataset",
        description="Write a rerun .rrd log (default: DIR/run.rrd).",
    )
    r.add_argument("path", help="recording directory/.npz, or MRCLAM folder/archive")
    r.add_argument("--out", help="output .rrd file")
    r.add_argument(
        "--rays-every",
        type=int,
        default=1,
        metavar="K",
        help="draw bearing rays at every K-th tick only (default 1)",
    )
    r.set_defaults(func=cmd_log_rrd)

    add_experiment_commands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit code: 0, 2 for bad input or a file that cannot be read or written (one line on
        stderr), 130 when interrupted, 141 when the output pipe closed.
    """
    from teamloc.sim.scenario import ScenarioError

    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (CliError, ScenarioError, FileNotFoundError, ValueError) as e:
        _remove_empty_outputs()
        print(f"teamloc {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        main_thread = threading.current_thread() is threading.main_thread()
        # A second Ctrl-C while this reports must not end in a traceback.
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
        try:
            _remove_empty_outputs()
            print("interrupted", file=sys.stderr)
        finally:
            if main_thread:
                signal.signal(signal.SIGINT, previous)
        return 130
    except BrokenPipeError:
        # The reader went away (``teamloc info ... | head``): stop quietly, as Unix tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as e:  # a file that cannot be written or read (disk full, permissions)
        _remove_empty_outputs()
        where = f": {e.filename}" if e.filename else ""
        print(f"teamloc {args.command}: error: {e.strerror or e}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
