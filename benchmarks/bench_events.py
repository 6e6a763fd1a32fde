"""Cost of the simulator's events between MuJoCo calls (issue 16): control, attitude, sensing.

One 20 e-puck + 4 quadrotor run (random waypoints among pillars, four landmarks, bearings to
2.5 m and ranges to 3 m: the team scenario of the simulation-core benchmark) per physics step
size. Per repeat, interleaved so that load changes hit all alike:

* the full run and a bare ``mj_step(m, d, nstep)`` loop over as many steps, in CPU seconds of
  this process (``time.process_time``): the full/bare ratio;
* the same run with every event timed (``time.perf_counter_ns`` around each call, the timer's
  own cost subtracted; the timers replace ``World._control``/``_attitude`` on the instance, so
  this run takes the Python event loop, one call per event, where the full run above takes
  the compiled one, :func:`teamloc.sim.events.advance`): control (planners, go-to-goal,
  quadrotor position loop; where a tree runs the attitude event of the same step in the same
  call, that one too), attitude (the quadrotor attitude loop and mixer, in calls of their
  own), the wheel and quadrotor odometry
  (encoder reading, dead reckoning, velocity integration, their rows), the pair sensing
  (``Sensors.measure`` but the odometry: geometry, reach, line of sight, the pair sensors'
  draws and rows) and the rest of the sensing tick (``mj_kinematics``, appending the rows to
  the stream buffers, the truth). Per event type: calls,
  median and mean microseconds per call, and the type's total (mean times calls) as a share
  of the bare run's time; then the sum of the shares, and what the full/bare ratio leaves
  beyond bare physics and the events (the event loop, ``mj_step``'s calls, the timers; with
the compiled loop the full run has no per-event Python calls, so this can be negative). The
  event timings are wall-clock (a CPU-time clock costs microseconds per reading here): the mean
  leaves out samples over 20 times the median, an event during which the process was
  descheduled (those last milliseconds; the slowest genuine events, new random goals, a few
  times the median).

Figures are medians over the repeats. ``--against REV`` also runs the same measurements on the
git revision ``REV`` of this repository (extracted to a temporary folder and imported from
there; or a folder holding a ``teamloc`` package), alternating one repeat of each per round in
fresh processes, and prints the two side by side: before (``REV``) and after (the working tree,
or the folder ``--tree``).

Usage: python benchmarks/bench_events.py [--quick] [--repeats 5] [--dt 0.005 0.002]
[--duration 10] [--against REV] [--tree DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import mujoco

from teamloc.sim.world import World

EVENTS = ("control", "attitude", "odometry", "quad_odometry", "sensing", "sensing_rest")
REPO = Path(__file__).resolve().parent.parent


def team_scenario(n_ground: int, n_air: int, duration: float, physics_dt: float) -> dict:
    """The simulation-core benchmark's team: random waypoints among pillars (``bench_sim.py``'s,
    written out here because ``--against`` runs this file on older code, which
    ``bench_sim.py``'s imports may not match)."""
    robots = [{"kind": "epuck", "count": n_ground, "motion": "random_waypoints"}]
    if n_air:
        robots.append({"kind": "quadrotor", "count": n_air, "motion": "random_waypoints"})
    return {
        "seed": 0,
        "duration": duration,
        "physics_dt": physics_dt,
        "arena": {
            "kind": "pillars",
            "size": [5.0, 5.0],
            "landmarks": [[0.0, 2.0], [0.0, -2.0], [2.0, 0.0], [-2.0, 0.0]],
        },
        "robots": robots,
        "sensors": {"bearing": {"max_range": 2.5}, "range": {"max_range": 3.0}},
    }


def cpu_seconds(fn) -> float:
    """CPU time of this process spent in ``fn()`` [s] (time descheduled does not count)."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def timer_overhead_ns() -> float:
    """Median cost [ns] of the timing wrapper around a call that does nothing."""
    samples = []
    record = samples.append

    def nothing() -> None:
        return None

    for _ in range(20000):
        t0 = time.perf_counter_ns()
        nothing()
        record(time.perf_counter_ns() - t0)
    return float(statistics.median(samples))


class EventTimer:
    """Times each call of ``owner.<attr>`` (an instance attribute shadows the method)."""

    def __init__(self, owner: object, attr: str) -> None:
        self.samples: list[int] = []
        real = getattr(owner, attr)
        record = self.samples.append
        clock = time.perf_counter_ns

        def timed(*args):
            t0 = clock()
            out = real(*args)
            record(clock() - t0)
            return out

        setattr(owner, attr, timed)


def timed_run(world: World, overhead: float) -> dict:
    """One run with every event timed: per type, count, median and mean [us]."""
    world.reset()
    sensors = world.sensors.sensors
    timers = {
        "control": EventTimer(world, "_control"),
        "attitude": EventTimer(world, "_attitude"),
        "sense": EventTimer(world, "_sense"),
        "measure": EventTimer(world.sensors, "measure"),
        "odometry": EventTimer(sensors["odometry"], "measure"),
        "quad_odometry": EventTimer(sensors["quad_odometry"], "measure"),
    }
    try:
        world.run()
    finally:
        for owner, attr in (
            (world, "_control"),
            (world, "_attitude"),
            (world, "_sense"),
            (world.sensors, "measure"),
        ):
            delattr(owner, attr)
        for name in ("odometry", "quad_odometry"):
            delattr(sensors[name], "measure")
    samples = {k: [s - overhead for s in t.samples] for k, t in timers.items()}
    # The odometry calls run inside Sensors.measure, which runs inside the sensing tick: each
    # part is the difference (each inner timer's own cost counted in the outer one too).
    inner = [a + b for a, b in zip(samples["odometry"], samples["quad_odometry"], strict=True)]
    measure = samples.pop("measure")
    samples["sensing"] = [m - i - overhead for m, i in zip(measure, inner, strict=True)]
    rest = zip(samples.pop("sense"), measure, strict=True)
    samples["sensing_rest"] = [s - m - overhead for s, m in rest]
    return {k: event_stats(v) for k, v in samples.items()}


def event_stats(samples: list[float]) -> dict:
    """Count, median and mean [us] of one event type's durations [ns]; the mean without the
    samples over 20 times the median (descheduled)."""
    if not samples:
        return {"count": 0, "median_us": 0.0, "mean_us": 0.0}
    median = statistics.median(samples)
    kept = [s for s in samples if s <= 20 * max(median, 1.0)]
    return {
        "count": len(samples),
        "median_us": median / 1e3,
        "mean_us": statistics.fmean(kept) / 1e3,
    }


def one_repeat(duration: float, physics_dt: float) -> dict:
    """Full run, bare physics and a timed run of one world, in that order."""
    world = World(team_scenario(20, 4, duration, physics_dt))
    # One whole run first: every compiled kernel the run calls is loaded (from numba's cache
    # on disk, tens of milliseconds each) before the timings, also those that only run later
    # (after the first arrival, say).
    world.run()
    steps = world.total_steps

    def full() -> None:
        world.reset()
        world.run()

    def bare() -> None:
        mujoco.mj_resetData(world.model, world.data)
        mujoco.mj_step(world.model, world.data, steps)

    out = {"steps": steps, "full_s": cpu_seconds(full), "bare_s": cpu_seconds(bare)}
    out["events"] = timed_run(world, timer_overhead_ns())
    return out


def measure(duration: float, dts: list[float], repeats: int) -> dict:
    """``repeats`` rounds of :func:`one_repeat` per step size, the sizes interleaved."""
    runs: dict[str, list] = {str(dt): [] for dt in dts}
    for _ in range(repeats):
        for dt in dts:
            runs[str(dt)].append(one_repeat(duration, dt))
    return runs


def summarise(runs: list[dict]) -> dict:
    """Medians over repeats: run times, ratio, and per event type its cost and share."""
    bare = statistics.median(r["bare_s"] for r in runs)
    out = {
        "steps": runs[0]["steps"],
        "full_s": statistics.median(r["full_s"] for r in runs),
        "bare_s": bare,
        "ratio": statistics.median(r["full_s"] / r["bare_s"] for r in runs),
    }
    for name in EVENTS:
        ev = [r["events"][name] for r in runs]
        out[name] = {
            "count": int(statistics.median(e["count"] for e in ev)),
            "median_us": statistics.median(e["median_us"] for e in ev),
            "mean_us": statistics.median(e["mean_us"] for e in ev),
            "share": statistics.median(
                e["count"] * e["mean_us"] * 1e-6 / r["bare_s"]
                for e, r in zip(ev, runs, strict=True)
            ),
        }
    return out


def print_table(duration: float, dt: str, columns: dict[str, dict]) -> None:
    """One step size: a column per tree (label -> :func:`summarise` output)."""
    first = next(iter(columns.values()))
    print(
        f"[events] 20 e-pucks + 4 quadrotors, {duration:g} s simulated, physics_dt {dt} s "
        f"({first['steps']} steps); CPU s, medians"
    )
    print(f"  {'':16}" + "".join(f"{label:>40}" for label in columns))
    for key, label in (("bare_s", "bare mj_step [s]"), ("full_s", "full run [s]")):
        print(f"  {label:16}" + "".join(f"{c[key]:>40.3f}" for c in columns.values()))
    print(
        f"  {'full / bare':16}"
        + "".join(f"{c['ratio']:>40.3f}" for c in columns.values())
        + "   (target <= 1.3 at 5 ms, <= 1.15 at 2 ms)"
    )
    print(f"  {'per event:':16}" + f"{'calls  median / mean us   x bare':>40}" * len(columns))
    for name in EVENTS:
        cells = "".join(
            f"{c[name]['count']:>14}{c[name]['median_us']:>9.1f} /{c[name]['mean_us']:>7.1f}"
            f"{c[name]['share']:>8.3f}x"
            for c in columns.values()
        )
        print(f"  {name:16}{cells}")
    shares = [sum(c[name]["share"] for name in EVENTS) for c in columns.values()]
    print(f"  {'events, sum':16}" + "".join(f"{x:>39.3f}x" for x in shares))
    rest = [c["ratio"] - 1.0 - x for c, x in zip(columns.values(), shares, strict=True)]
    print(f"  {'rest of the run':16}" + "".join(f"{x:>39.3f}x" for x in rest))


def child_runs(tree: Path, args: argparse.Namespace) -> dict:
    """One repeat of :func:`measure` in a fresh process importing ``teamloc`` from ``tree``."""
    cmd = [sys.executable, __file__, "--child", "--repeats", "1", "--duration", str(args.duration)]
    cmd += ["--dt", *map(str, args.dt)]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.splitlines()[-1])


def extract(rev: str, into: Path) -> Path:
    """The files of git revision ``rev`` of this repository, under ``into``."""
    archive = into / "tree.tar"
    with archive.open("wb") as f:
        subprocess.run(["git", "-C", str(REPO), "archive", rev], stdout=f, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    return into / "tree"


def compare(args: argparse.Namespace) -> None:
    """Rounds alternating the baseline and the working tree, one repeat each."""
    with tempfile.TemporaryDirectory() as tmp:
        against = Path(args.against)
        before = against if against.is_dir() else extract(args.against, Path(tmp))
        after = REPO if args.tree is None else Path(args.tree)
        trees = {f"before ({args.against})": before, f"after ({args.tree or 'this tree'})": after}
        runs: dict[str, dict[str, list]] = {k: {str(dt): [] for dt in args.dt} for k in trees}
        for _ in range(args.repeats):
            for label, tree in trees.items():
                for dt, got in child_runs(tree, args).items():
                    runs[label][dt].extend(got)
    for dt in map(str, args.dt):
        print_table(args.duration, dt, {k: summarise(v[dt]) for k, v in runs.items()})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 s runs, 1 repeat (smoke test)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--dt", type=float, nargs="+", default=[0.005, 0.002])
    ap.add_argument("--against", metavar="REV", help="git revision (or folder) to compare with")
    ap.add_argument("--tree", metavar="DIR", help="folder to measure against it (default: here)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.quick:
        args.duration, args.repeats = 2.0, 1
    if args.child:
        print(json.dumps(measure(args.duration, args.dt, args.repeats)))
    elif args.against:
        compare(args)
    else:
        runs = measure(args.duration, args.dt, args.repeats)
        for dt, got in runs.items():
            print_table(args.duration, dt, {"this tree": summarise(got)})


if __name__ == "__main__":
    main()
