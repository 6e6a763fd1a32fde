"""``teamloc experiment list|run|report``: the command line of the experiment runner.

The main CLI adds these with :func:`add_subcommand`; ``python -m teamloc.experiments.cli``
offers the same three commands on their own (see :func:`main`). Each leaf parser sets
``func(args) -> int``; user errors print one line on stderr and return 2, a sweep with failed
trials returns 1, and an interrupted one 130 (Ctrl-C) or 143 (SIGTERM).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence

import teamloc.experiments.registry as registry
import teamloc.experiments.reporting as reporting
import teamloc.experiments.runner as runner

_EPILOG = """\
examples:
  teamloc experiment list
  teamloc experiment run kennedy_table1 --trials 20 --workers 4 --out runs/k1
  teamloc experiment run kennedy_table1 --set noise=U1,N0.1 --set visibility=2,walls --out runs/k2
  teamloc experiment run kennedy_table1 --engine ray --ray-address auto --out runs/k3
  teamloc experiment report runs/k1

Rerunning the same command with the same --out resumes an interrupted run (Ctrl-C, kill).
"""


def add_subcommand(subparsers: argparse._SubParsersAction) -> None:
    """Add ``experiment`` (with ``list``, ``run``, ``report``) to the main CLI's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The main parser's subcommands.

    Examples
    --------
    >>> parser = argparse.ArgumentParser(prog="teamloc")
    >>> add_subcommand(parser.add_subparsers())
    >>> parser.parse_args(["experiment", "list"]).experiment_command
    'list'
    """
    parser = subparsers.add_parser(
        "experiment",
        help="list, run and report paper reproductions (Monte Carlo sweeps)",
        description="List, run (locally or on Ray) and report the registered experiments.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_commands(parser)


def main(argv: Sequence[str] | None = None) -> int:
    """Standalone entry point: ``python -m teamloc.experiments.cli list|run|report ...``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0; 1 if trials of the sweep failed; 2 after a one-line error on stderr;
        130 when interrupted (Ctrl-C), 143 when terminated (SIGTERM).

    Examples
    --------
    >>> main(["list"])  # doctest: +SKIP
    0
    """
    parser = argparse.ArgumentParser(
        prog="python -m teamloc.experiments.cli",
        description="List, run (locally or on Ray) and report the registered experiments.",
        epilog=_EPILOG.replace("teamloc experiment", "python -m teamloc.experiments.cli"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_commands(parser)
    args = parser.parse_args(argv)
    return args.func(args)


def _add_commands(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="experiment_command", required=True, metavar="COMMAND")

    p = sub.add_parser("list", help="the registered experiments, their grids and trial counts")
    p.set_defaults(func=_guarded(_cmd_list, p.prog))

    p = sub.add_parser(
        "run",
        help="run (or resume) a sweep into a folder",
        description="Run every trial of an experiment's grid, streaming results to "
        "DIR/results.jsonl. Rerunning with the same settings and --out resumes: finished "
        "trials are kept. Failed trials are recorded and the run goes on; the exit code is then 1 "
        "(the report lists them; a resume does not rerun them).",
    )
    p.add_argument("name", help="experiment name (see `list`)")
    p.add_argument("--trials", type=int, help="trials per grid point (default: the experiment's)")
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a parameter; a grid parameter takes a comma-separated list "
        "(e.g. --set noise=0.1,0.2); repeatable",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=_cpus(),
        help="local processes, or CPUs of a local Ray (default: %(default)s, the usable CPUs); "
        "a Ray cluster (--ray-address) uses all its CPUs",
    )
    p.add_argument("--engine", choices=runner.ENGINES, default="local", help="default: local")
    p.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="Ray cluster to join (auto, HOST:PORT or ray://HOST:10001); "
        "without it --engine ray starts a local Ray",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="run folder (created if missing)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_guarded(_cmd_run, p.prog))

    p = sub.add_parser(
        "report",
        help="write DIR/report.md (tables, plots, the paper's numbers) for a run folder",
    )
    p.add_argument("dir", metavar="DIR", help="a folder written by `run`")
    p.set_defaults(func=_guarded(_cmd_report, p.prog))


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


def _guarded(cmd: Callable[[argparse.Namespace], int], prog: str):
    """``cmd`` with user errors turned into one line on stderr and exit code 2."""

    def func(args: argparse.Namespace) -> int:
        try:
            return cmd(args)
        except (runner.RunError, ValueError, OSError, ImportError) as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as exc:
            terminated = isinstance(exc, runner.Terminated)  # SIGTERM (kill PID)
            how = "terminated" if terminated else "interrupted"
            print(f"{prog}: {how}; rerun the same command to resume", file=sys.stderr)
            return 143 if terminated else 130

    return func


def _cmd_list(args: argparse.Namespace) -> int:
    names = registry.names()
    if not names:
        print("no experiments registered")
    width = max(map(len, names), default=0)
    for name in names:
        exp = registry.get(name)
        points = 1
        for values in exp.grid.values():
            points *= len(values)
        grid = ", ".join(f"{k}={_short(v)}" for k, v in exp.grid.items())
        summary = exp.description.strip().splitlines()[0] if exp.description.strip() else ""
        print(f"{name:<{width}}  {summary}")
        print(f"{'':<{width}}  {points} points × {exp.trials} trials; grid: {grid or '-'}")
    return 0


def _short(values: list) -> str:
    text = ",".join(map(str, values))
    return text if len(text) <= 40 else text[:37] + "..."


def _cmd_run(args: argparse.Namespace) -> int:
    exp = registry.get(args.name)
    summary = runner.run(
        exp,
        args.out,
        trials=args.trials,
        sets=args.sets,
        workers=args.workers,
        engine=args.engine,
        ray_address=args.ray_address,
        progress=not args.no_progress,
    )
    already = ""
    if summary.skipped:
        before = f" ({summary.failed_before} failed)" if summary.failed_before else ""
        already = f", {summary.skipped} were already done{before}"
    print(
        f"{exp.name}: {summary.computed} trials run ({summary.errors} failed){already}; "
        f"{summary.total} in {args.out}. Report: teamloc experiment report {args.out}",
        file=sys.stderr,
    )
    # Failed trials are data (the report lists them), but a script or CI job that runs the
    # sweep must not take a partial one for a success.
    return 1 if summary.errors or summary.failed_before else 0


def _cmd_report(args: argparse.Namespace) -> int:
    print(reporting.write_report(args.dir))
    return 0


if __name__ == "__main__":
    sys.exit(main())
