"""Simulation-core performance (issue 2, part 9), every figure measured in this one run.

1. Full testbed run (physics + control + sensing at 20 Hz + odometry + recording) for
   20 e-pucks + 4 quadrotors vs a bare ``mj_step`` loop on the same compiled model, and the
   run's split (issue 16): physics of its own motion, the events and loop, the sensing ticks'
   compiled part (which the event loop runs: kinematics, line of sight, the sensors' rows) and
   Python part, the truth and recording.
2. Pairwise line-of-sight bearing sensing for 24 robots (552 ordered pairs) per tick.
3. rerun logging overhead relative to a run.
4. One simulated hour with 20 robots at 20 Hz: recording memory and save time.
5. The two line-of-sight backends (issue 16): per-tick time of each in the same runs
   (10 e-pucks; 20 e-pucks + 4 quadrotors; pillars), and their mismatches over >= 1e5
   (observer, target) rays per scenario at random and lattice poses.

Times are CPU seconds of this process (``time.process_time``), medians of repeats.

Usage: python benchmarks/bench_sim.py [--quick] [--only full sensing rerun dt hour los]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from teamloc.sim import sensing
from teamloc.sim.line_of_sight import AnalyticCaster
from teamloc.sim.scenario import scenario_names
from teamloc.sim.sensing import RayCaster
from teamloc.sim.sensors import fused
from teamloc.sim.world import World


def team_scenario(n_ground: int, n_air: int, duration: float, seed: int = 0) -> dict:
    robots = [{"kind": "epuck", "count": n_ground, "motion": "random_waypoints"}]
    if n_air:
        robots.append({"kind": "quadrotor", "count": n_air, "motion": "random_waypoints"})
    return {
        "seed": seed,
        "duration": duration,
        "arena": {
            "kind": "pillars",
            "size": [5.0, 5.0],
            "landmarks": [[0.0, 2.0], [0.0, -2.0], [2.0, 0.0], [-2.0, 0.0]],
        },
        "robots": robots,
        "sensors": {"bearing": {"max_range": 2.5}, "range": {"max_range": 3.0}},
    }


def median_time(fn, repeats: int) -> float:
    """Median CPU time of this process [s]: on a shared machine, time spent descheduled is
    not the code's cost (wall-clock ratios swing with the load, CPU-time ratios much less)."""
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def bench_full_run(duration: float, repeats: int, physics_dt: float) -> None:
    sc = {**team_scenario(20, 4, duration), "physics_dt": physics_dt}
    world = World(sc)
    world.step(5)  # compile the numba kernels (cached on disk) outside the timings
    steps = world.total_steps

    def full():
        world.reset()
        world.run()

    def bare():
        # Same compiled model, from the same initial state: physics only.
        mujoco.mj_resetData(world.model, world.data)
        mujoco.mj_step(world.model, world.data, steps)

    def bare_python_loop():
        mujoco.mj_resetData(world.model, world.data)
        for _ in range(steps):
            mujoco.mj_step(world.model, world.data)

    t_full, t_bare, t_loop = [], [], []
    for _ in range(repeats):  # interleaved, so load changes hit all three alike
        t_full.append(median_time(full, 1))
        t_bare.append(median_time(bare, 1))
        t_loop.append(median_time(bare_python_loop, 1))
    tf, tb, tl = (statistics.median(x) for x in (t_full, t_bare, t_loop))
    print(
        f"[full run] 20 e-pucks + 4 quadrotors, {duration:g} s simulated, "
        f"physics_dt {physics_dt} s ({steps} steps), median of {repeats}"
    )
    print(
        f"  bare mj_step (C loop, nstep):   {tb:.3f} s  = {1e6 * tb / steps:.1f} us/step, "
        f"{duration / tb:.1f}x real time"
    )
    print(f"  bare mj_step (Python loop):     {tl:.3f} s  = {1e6 * tl / steps:.1f} us/step")
    print(
        f"  full testbed run:               {tf:.3f} s  = {duration / tf:.1f}x real time "
        "(target >= 10x at the default physics_dt)"
    )
    target = 1.3 if physics_dt >= 0.005 else 1.15
    print(f"  ratio full / bare (C loop):     {tf / tb:.3f}   (target <= {target})")
    print(f"  ratio full / bare (Py loop):    {tf / tl:.3f}")
    split = run_split(world, repeats)
    print(
        "  split of the full run, x bare (CPU, medians): "
        + ", ".join(f"{k} {v / tb:.3f}" for k, v in split.items())
    )
    backend = world.scenario.sensors.line_of_sight_backend
    compiled = compiled_sensing(world)
    print(
        f"  the compiled sensing ({backend} backend), timed from Python in another run: "
        + ", ".join(f"{k} {v / tb:.3f}" for k, v in compiled.items())
        + " (x bare)"
    )


def run_split(world: World, repeats: int) -> dict[str, float]:
    """Where a full run's CPU time goes [s]: the physics of its own motion (the run's
    controls replayed into ``mj_step`` between the same event steps, no events); the
    sensing ticks' compiled part, which the event loop runs inside its call
    (``mj_kinematics``, geometry and line of sight, the fused rows and true poses: timed from
    Python in another run, :func:`compiled_sensing`); their Python part (``World._sense``
    where Python runs a tick, ``World._record_ticks`` and ``World._flush``: the ticks' spans,
    times and last rows, the copies into the recording's buffers); and the control and
    attitude events with the event loop (the rest)."""
    segments = control_segments(world)

    def replay() -> None:
        mujoco.mj_resetData(world.model, world.data)
        mujoco.mj_forward(world.model, world.data)
        for ctrl, n in segments:
            world.data.ctrl[:] = ctrl
            mujoco.mj_step(world.model, world.data, n)

    names = ("_sense", "_record_ticks", "_flush")
    parts: dict[str, list[float]] = {k: [] for k in ("full", "physics", "python")}
    for _ in range(repeats):
        spent = [0.0]
        real = {name: getattr(World, name) for name in names}
        depth = [0]
        for name in names:
            setattr(World, name, _outermost(real[name], spent, depth))
        try:
            t0 = time.process_time()
            world.reset()
            world.run()
            parts["full"].append(time.process_time() - t0)
        finally:
            for name in names:
                setattr(World, name, real[name])
        parts["python"].append(spent[0])
        parts["physics"].append(median_time(replay, 1))
    compiled = sum(compiled_sensing(world).values())
    # Each part per repeat (the events and loop: what the run spent beyond its ticks and the
    # replay next to it), then medians: differences of medians swing more on a loaded machine.
    full, python = parts["full"], parts["python"]
    rest = [f - s - p - compiled for f, s, p in zip(full, python, parts["physics"], strict=True)]
    return {
        "physics (own motion)": statistics.median(parts["physics"]),
        "control+attitude+loop": statistics.median(rest),
        "sensing compiled": compiled,
        "ticks' Python part (recording)": statistics.median(python),
    }


def _outermost(fn, spent: list, depth: list):
    """``fn`` adding its CPU time to ``spent[0]`` where no other such call encloses it."""

    def timed(*args, **kwargs):
        depth[0] += 1
        t0 = time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            depth[0] -= 1
            if depth[0] == 0:
                spent[0] += time.process_time() - t0

    return timed


def control_segments(world: World) -> list[tuple[np.ndarray, int]]:
    """The controls of one run of ``world`` and the physics steps each held: the run on the
    Python event loop (the same steps and bytes as the compiled one), ``mujoco.mj_step``
    recorded."""
    segments = []
    real = mujoco.mj_step

    def record(m, d, n=1):
        segments.append((d.ctrl.copy(), n))
        real(m, d, n)

    world.reset()
    world._control = world._control  # an instance attribute: the Python loop
    mujoco.mj_step = record
    try:
        world.run()
    finally:
        mujoco.mj_step = real
        del world._control
    return segments


def compiled_sensing(world: World) -> dict[str, float]:
    """CPU seconds of one run of ``world`` in the sensing ticks' compiled parts, by part:
    ``mj_kinematics``; the line of sight (with the analytic backend the whole compiled tick:
    pair geometry, reach, rays and listing are one call; with the mujoco one its casts); the
    shipped sensors' rows (:func:`teamloc.sim.sensors.fused.tick_rows`). The full run calls
    them inside its event loop; here the loop leaves the ticks to ``Sensors.measure``, which
    calls the (timed) kernels from Python."""
    spent: dict[str, float] = {"kinematics": 0.0, "line of sight": 0.0, "rows": 0.0}

    def timing(fn, key):
        def timed(*args):
            t0 = time.process_time()
            out = fn(*args)
            spent[key] += time.process_time() - t0
            return out

        return timed

    real = (mujoco.mj_kinematics, sensing._analytic_tick, RayCaster.cast, fused.tick_rows)
    mujoco.mj_kinematics = timing(real[0], "kinematics")
    sensing._analytic_tick = timing(real[1], "line of sight")
    RayCaster.cast = timing(real[2], "line of sight")
    fused.tick_rows = timing(real[3], "rows")
    try:
        world.reset()
        world._sense_args = None  # the ticks' compiled part left to Sensors.measure
        world.run()
    finally:
        mujoco.mj_kinematics, sensing._analytic_tick, RayCaster.cast, fused.tick_rows = real
        world.reset()
    return spent


def bench_sensing(repeats: int) -> None:
    world = World(team_scenario(20, 4, 5.0, seed=1))
    world.step(100)  # quadrotors airborne, robots spread
    s = world.sensors
    ticks = [median_time(lambda: s.measure(0, world.data), 1) for _ in range(repeats)]
    meas = s.measure(0, world.data)
    b, r, lb = meas["bearings"], meas["ranges"], meas["landmark_bearings"]
    print(f"[sensing] 24 robots (552 ordered pairs) + 4 landmarks, median of {repeats}")
    print(
        f"  one sensing tick (bearing + range + landmark bearing, ray cast): "
        f"{1e3 * statistics.median(ticks):.3f} ms (target <= 2 ms)"
    )
    print(
        f"  measurements in the tick: {len(b)} bearings, {len(r)} ranges, "
        f"{len(lb)} landmark bearings"
    )


def bench_rerun(duration: float, repeats: int = 5) -> None:
    """Run, then log its recording, ``repeats`` times alternating; the overhead is the median
    of the per-pair CPU-time ratios (rerun encodes on background threads: their CPU counts)."""
    from teamloc.sim.rerun_log import log_recording

    world = World(team_scenario(20, 4, duration, seed=2))
    world.step(5)  # the numba kernels load on first use: not part of a run's cost
    ratios, runs, logs = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        world.reset()
        log_recording(world.run(), Path(tmp) / "warm.rrd")  # rerun_log's kernels load
        for k in range(repeats):
            world.reset()
            t0 = time.process_time()
            rec = world.run()
            t1 = time.process_time()
            log_recording(rec, Path(tmp) / f"{k}.rrd")
            runs.append(t1 - t0)
            logs.append(time.process_time() - t1)
            ratios.append(logs[-1] / runs[-1])
    print(
        f"[rerun] {duration:g} s run, {repeats} pairs: simulate median "
        f"{statistics.median(runs):.3f} s, log .rrd median {statistics.median(logs):.3f} s "
        "(CPU, all threads); overhead median "
        f"{100 * statistics.median(ratios):.1f} % (pairs: "
        f"{', '.join(f'{100 * r:.1f}' for r in ratios)}) (target <= 10 %)"
    )


def bench_hour(duration: float) -> None:
    """A long run in each storage precision: memory of the recording and save time."""
    for precision in ("float32", "float64"):
        # 20 e-pucks with the default sensors (bearings to 2 m, ranges to 3 m) among the
        # pillars and landmarks of the team arena.
        sc = {**team_scenario(20, 0, duration, seed=3), "recording": {"precision": precision}}
        sc["sensors"] = {}
        world = World(sc)
        t0 = time.perf_counter()
        rec = world.run()
        t_run = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            path = rec.save(tmp)
            t_save = time.perf_counter() - t0
            size = path.stat().st_size
        print(
            f"[long run] {duration:g} s simulated with 20 e-pucks at 20 Hz, {precision}: "
            f"run {t_run:.1f} s ({duration / t_run:.1f}x real time)"
        )
        print(
            f"  recording memory {rec.nbytes / 1e6:.1f} MB (target <= 500 MB for 1 h), "
            f"save {t_save:.2f} s (target <= 10 s), file {size / 1e6:.1f} MB"
        )
        s = rec.summary()
        print(
            "  rows: "
            + ", ".join(
                f"{k} {s[k]}"
                for k in ("ticks", "bearings", "ranges", "landmark_bearings", "odometry")
            )
        )


class BothCasters:
    """Stands in for a world's caster: each tick casts the same rays with both backends
    (alternating which goes first), times each (CPU), counts their differences, and hands
    the MuJoCo one's answer on."""

    def __init__(self, world: World) -> None:
        self.mujoco = RayCaster(world.model, world.team)
        self.analytic = AnalyticCaster(world.model, world.team)
        self.times = {"mujoco": [], "analytic": []}
        self.rays, self.mismatches = [], 0

    def cast(self, data, eye, rel, dist, mask):
        order = ("mujoco", "analytic") if len(self.rays) % 2 else ("analytic", "mujoco")
        seen = {}
        for name in order:
            t0 = time.process_time_ns()
            seen[name] = getattr(self, name).cast(data, eye, rel, dist, mask)
            self.times[name].append(time.process_time_ns() - t0)
        self.rays.append(int(mask.sum()))
        self.mismatches += int(np.count_nonzero(seen["mujoco"] != seen["analytic"]))
        return seen["mujoco"]


def bench_line_of_sight(duration: float, pairs: int) -> None:
    """Both line-of-sight backends: per-tick time in the same runs, then mismatches."""
    print("[line of sight] analytic vs mujoco (mj_multiRay) backend")
    for label, n_ground, n_air in (("10 e-pucks", 10, 0), ("20 e-pucks + 4 quadrotors", 20, 4)):
        world = World(team_scenario(n_ground, n_air, duration, seed=4))
        world.step(5)  # the numba kernels load: not part of a tick's cost
        world.reset()
        both = world.sensors.rays = BothCasters(world)
        world.run()
        t_mj, t_an = (1e-3 * statistics.median(both.times[k]) for k in ("mujoco", "analytic"))
        print(
            f"  {label} (pillars, {duration:g} s, {len(both.rays)} ticks, median "
            f"{statistics.median(both.rays):.0f} rays/tick): per tick mujoco {t_mj:.1f} us, "
            f"analytic {t_an:.1f} us, ratio {t_mj / t_an:.1f}x; mismatches {both.mismatches} "
            f"of {sum(both.rays)} rays"
        )
    print(f"  mismatches at random and lattice poses (every ordered pair and landmark, >= {pairs})")
    total = [0, 0]
    for name, source in mismatch_scenarios().items():
        n_rays, bad = count_mismatches(World(source), pairs)
        total[0] += n_rays
        total[1] += bad
        print(f"    {name:<28} {n_rays:>8} rays  {bad} mismatches")
    print(f"    {'all':<28} {total[0]:>8} rays  {total[1]} mismatches")


def mismatch_scenarios() -> dict:
    """The shipped scenarios, the benchmark teams and random layouts (walls, pillars, open;
    e-pucks and quadrotors; landmarks at several heights)."""
    out: dict = {name: name for name in scenario_names()}
    out["team 10 (pillars)"] = team_scenario(10, 0, 1.0)
    out["team 20+4 (pillars)"] = team_scenario(20, 4, 1.0)
    for k in range(6):
        rng = np.random.default_rng(100 + k)
        kind = ("open", "walls", "pillars")[k % 3]
        arena = {"kind": kind, "size": [4.0, 4.0], "n_walls": int(rng.integers(1, 6))}
        arena["n_pillars"] = int(rng.integers(1, 9))
        arena["landmarks"] = rng.uniform([-1.8, -1.8, 0.0], [1.8, 1.8, 1.5], (4, 3)).tolist()
        robots = [{"kind": "epuck", "count": int(rng.integers(3, 16))}]
        robots.append({"kind": "quadrotor", "count": int(rng.integers(1, 6)), "altitude": 1.0})
        out[f"random {k} ({kind})"] = {"seed": 200 + k, "arena": arena, "robots": robots}
    return out


def count_mismatches(world: World, pairs: int) -> tuple[int, int]:
    """Rays cast by both backends and their differences, over random and lattice poses
    (every ordered robot pair both ways and every landmark), until ``pairs`` rays."""
    team, rng = world.team, np.random.default_rng(0)
    mujoco_rays, analytic = RayCaster(world.model, team), AnalyticCaster(world.model, team)
    n = team.n
    mask = np.ones((n, n + len(team.landmark_pos)), bool)
    mask[np.arange(n), np.arange(n)] = False
    n_rays = bad = k = 0
    while n_rays < pairs:
        (scatter_poses if k % 2 else lattice_poses)(world, rng)
        mujoco.mj_kinematics(world.model, world.data)
        eye, rel, dist, _, _ = world.sensors.geometry(world.data)
        a = mujoco_rays.cast(world.data, eye, rel, dist, mask)
        b = analytic.cast(world.data, eye, rel, dist, mask)
        n_rays += int(mask.sum())
        bad += int(np.count_nonzero(a != b))
        k += 1
    return n_rays, bad


def _set_pose(world: World, i: int, pos, quat) -> None:
    a = world.team.qpos[i]
    world.data.qpos[a : a + 3], world.data.qpos[a + 3 : a + 7] = pos, quat


def _yaw_quat(yaw: float, tilt=(0.0, 0.0)) -> np.ndarray:
    q = np.array([np.cos(yaw / 2), tilt[0], tilt[1], np.sin(yaw / 2)])
    return q / np.linalg.norm(q)


def scatter_poses(world: World, rng: np.random.Generator) -> None:
    """Random poses anywhere in the arena (into obstacles and each other too): e-pucks
    nearly level, quadrotors at any height, tilted or tumbling."""
    lay, team = world.scenario.layout, world.team
    half = np.asarray(lay.size) / 2
    for i in range(team.n):
        x, y = rng.uniform(-half, half)
        if team.kinds[i] == "quadrotor":
            q = rng.normal(size=4)
            if rng.random() < 0.5:
                q = _yaw_quat(rng.uniform(-np.pi, np.pi), rng.normal(0, 0.2, 2))
            _set_pose(world, i, (x, y, rng.uniform(0.0, lay.height)), q / np.linalg.norm(q))
        else:
            q = _yaw_quat(rng.uniform(-np.pi, np.pi), rng.normal(0, 0.02, 2))
            _set_pose(world, i, (x, y, 0.0205 + rng.normal(0, 0.002)), q)


def lattice_poses(world: World, rng: np.random.Generator, step: float = 0.05) -> None:
    """Poses on a 5 cm lattice, headings a multiple of 90 deg, quadrotors level at the
    e-pucks' eye, chassis top or lattice heights: rays along faces and through edges."""
    lay, team = world.scenario.layout, world.team
    half = np.asarray(lay.size) / 2
    for i in range(team.n):
        x, y = np.round(rng.uniform(-half, half) / step) * step
        z = 0.0205
        if team.kinds[i] == "quadrotor":
            z = rng.choice([0.028, 0.04, 0.065, np.round(rng.uniform(0, lay.height), 1)])
        _set_pose(world, i, (x, y, z), _yaw_quat(rng.integers(4) * np.pi / 2))


def bench_physics_dt(dts: list[float]) -> None:
    """Accuracy and cost against the physics time step: the largest accurate step."""
    from teamloc.models.scene import EPUCK_WHEEL_RADIUS, EPUCK_WHEEL_SEPARATION
    from teamloc.sim.analysis import odometry_errors

    print("[physics_dt] accuracy and cost per simulated second (20 e-pucks + 4 quadrotors)")
    print(
        "  dt [s]   v err %   spin err %   DR pos err 10 s [mm]   DR head err [deg]   "
        "hover err [mm]   max quad tilt [deg]   bare physics [ms per sim s]"
    )
    for dt in dts:
        rate = {"physics_dt": dt, "control_rate": 50.0, "sensing_rate": 20.0}
        one = {
            **rate,
            "seed": 1,
            "duration": 3.0,
            "arena": {"kind": "open", "size": [6, 6]},
            "robots": [{"kind": "epuck", "poses": [[0, 0, 0]]}],
        }
        w = World(one)
        w.command(wheels=np.array([[2.0, 5.0]]))
        w.step(50)
        p0, t0 = w.planar_poses()[0].copy(), w.time
        yaws = [p0[2]]
        for _ in range(50):
            w.step(1)
            yaws.append(w.planar_poses()[0, 2])
        spin = (np.unwrap(yaws)[-1] - yaws[0]) / (w.time - t0)
        spin_ref = 3.0 * EPUCK_WHEEL_RADIUS / EPUCK_WHEEL_SEPARATION
        radius = 3.5 * EPUCK_WHEEL_RADIUS / spin_ref
        v = spin * radius
        path = {
            **rate,
            "seed": 1,
            "duration": 10.0,
            "arena": {"kind": "open"},
            "robots": [
                {
                    "kind": "epuck",
                    "poses": [[0, 0, 0]],
                    "motion": "waypoints",
                    "waypoints": [[0.5, 0.0], [0.5, 0.5], [0.0, 0.4]],
                }
            ],
        }
        rec = World(path).run()
        pos, head = odometry_errors(rec)
        air = {
            **rate,
            "seed": 2,
            "duration": 20.0,
            "arena": {"kind": "open"},
            "robots": [
                {
                    "kind": "quadrotor",
                    "poses": [[0.5, 0.2, 0.3]],
                    "motion": "waypoints",
                    "loop": False,
                    "waypoints": [[0.5, 0.2], [1.0, 1.0, 1.5], [0.5, 0.2, 1.0]],
                }
            ],
        }
        rq = World(air).run()
        settled = rq.times >= 16.0
        hover = np.linalg.norm(rq.truth[settled, 0, :3] - [0.5, 0.2, 1.0], axis=1).max()
        q = rq.truth[:, 0, 3:7]
        tilt = np.rad2deg(np.arccos(np.clip(1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1, 1))).max()
        team = World({**team_scenario(20, 4, 1.0), **rate})
        steps = team.total_steps
        cost = median_time(lambda t=team, k=steps: mujoco.mj_step(t.model, t.data, k), 3)
        print(
            f"  {dt:<8g} {100 * (v / (3.5 * EPUCK_WHEEL_RADIUS) - 1):+8.2f}   "
            f"{100 * (spin / spin_ref - 1):+9.2f}   {1e3 * pos.max():18.1f}   "
            f"{np.rad2deg(np.abs(head)).max():16.2f}   {1e3 * hover:14.1f}   "
            f"{tilt:19.1f}   {1e3 * cost:14.1f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    ap.add_argument("--skip-hour", action="store_true")
    ap.add_argument("--only", choices=["full", "sensing", "rerun", "hour", "dt", "los"], nargs="*")
    args = ap.parse_args()
    q = args.quick
    only = set(args.only or ["full", "sensing", "rerun", "dt", "hour", "los"])
    if "full" in only:
        for dt in (0.002, 0.005):
            bench_full_run(2.0 if q else 10.0, 1 if q else 5, dt)
    if "sensing" in only:
        bench_sensing(20 if q else 200)
    if "los" in only:
        bench_line_of_sight(3.0 if q else 20.0, 10_000 if q else 100_000)
    if "rerun" in only:
        bench_rerun(2.0 if q else 20.0)
    if "dt" in only:
        bench_physics_dt([0.002, 0.005] if q else [0.001, 0.002, 0.0025, 0.005, 0.01])
    if "hour" in only and not args.skip_hour:
        bench_hour(60.0 if q else 3600.0)


if __name__ == "__main__":
    main()
