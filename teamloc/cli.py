"""The ``teamloc`` command line.

    teamloc demo [--out DIR]                 a mixed team in a pillars arena, 30 s
    teamloc simulate SCENARIO --out DIR      run a scenario file (recording + .rrd)
    teamloc info PATH                        summary of a recording or an MRCLAM dataset
    teamloc log-rrd PATH [--out FILE]        (re)create the rerun log of a recording/dataset
    teamloc experiment list|run|report ...   paper reproductions and sweeps

Bad input (scenario errors, missing or malformed files) prints one line on stderr and exits
with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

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
                [[-1.2, -1.2], [1.2, -1.2], [1.2, 1.2], [-1.2, 1.2]],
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
    from teamloc.sim.rerun_log import log_recording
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


def _load_any(path: Path) -> Recording:
    """A saved recording (dir or .npz) or an MRCLAM dataset (folder or archive)."""
    from teamloc.sim.datasets import load_mrclam, looks_like_mrclam

    if not path.exists():
        raise CliError(f"{path}: no such file or directory")
    if (path.is_dir() and (path / FILENAME).is_file()) or path.suffix == ".npz":
        return Recording.load(path)
    if looks_like_mrclam(path):
        return load_mrclam(path)
    raise CliError(f"{path}: neither a teamloc recording ({FILENAME}) nor an MRCLAM dataset")


def cmd_demo(args: argparse.Namespace) -> int:
    """``teamloc demo``: simulate :data:`DEMO_SCENARIO`."""
    return _simulate(DEMO_SCENARIO, Path(args.out), rrd=not args.no_rrd)


def cmd_simulate(args: argparse.Namespace) -> int:
    """``teamloc simulate``: run a scenario file."""
    from teamloc.sim.scenario import load_scenario

    return _simulate(
        load_scenario(args.scenario), Path(args.out), rrd=not args.no_rrd, quiet=args.quiet
    )


def cmd_info(args: argparse.Namespace) -> int:
    """``teamloc info``: summary of a recording or an MRCLAM dataset."""
    from teamloc.sim.analysis import summary_metrics

    rec = _load_any(Path(args.path))
    s = summary_metrics(rec)
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    name = rec.config.get("name") or rec.config.get("dataset") or Path(args.path).name
    print(f"{name}  (source: {rec.meta.get('source', '?')})")
    _print_summary(s)
    print(f"memory: {s['memory_MB']} MB")
    return 0


def cmd_log_rrd(args: argparse.Namespace) -> int:
    """``teamloc log-rrd``: (re)create the rerun log."""
    from teamloc.sim.rerun_log import log_recording

    src = Path(args.path)
    rec = _load_any(src)
    if args.out:
        out = Path(args.out)
    elif src.is_dir():
        out = src / RRD_NAME
    else:
        out = Path(src.name.split(".")[0] + ".rrd")
    log_recording(rec, out, rays_every=args.rays_every)
    print(f"rerun log: {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``teamloc`` argument parser (experiment commands included)."""
    p = argparse.ArgumentParser(
        prog="teamloc",
        description="Physics-simulated testbed for robot teams localizing from relative sensing.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    d = sub.add_parser(
        "demo",
        help="simulate the demo team (8 e-pucks + 2 quadrotors, 30 s)",
        description="Simulate 8 e-pucks and 2 quadrotors among pillars and "
        "landmarks for 30 s; write the recording and the rerun log.",
    )
    d.add_argument("--out", default="runs/demo", help="output directory (default runs/demo)")
    d.add_argument("--no-rrd", action="store_true", help="skip the rerun log")
    d.set_defaults(func=cmd_demo)

    s = sub.add_parser(
        "simulate",
        help="run a scenario file",
        description="Run a TOML scenario; write DIR/recording.npz and DIR/run.rrd.",
    )
    s.add_argument("scenario", help="scenario file (TOML)")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--no-rrd", action="store_true", help="skip the rerun log")
    s.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    s.set_defaults(func=cmd_simulate)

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
        Exit code: 0, 2 for bad input (one line on stderr), 130 when interrupted.
    """
    from teamloc.sim.scenario import ScenarioError

    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (CliError, ScenarioError, FileNotFoundError, ValueError) as e:
        print(f"teamloc {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
