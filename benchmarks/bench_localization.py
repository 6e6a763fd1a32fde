"""Team localization: coverage, accuracy and speed on real robots and in simulation.

Every figure is measured in this one run, on one core (the process pins itself to one CPU and
BLAS to one thread before numpy is imported); times are process CPU time, so a busy machine
inflates the wall clock but not the figures. The baselines run in the same process on the same
data.

1. MRCLAM dataset 6 (900 s, 5 robots, landmarks + robot measurements, headings estimated):
   coverage after each robot's first tie, position and heading RMSE against Vicon of the
   smoother's on-line estimates (each tick with the data up to it), its fixed-lag estimates
   (each tick when it leaves the window) and its whole-run solution; the centralized EKF and
   dead reckoning on the same data; the first 600 s; robots 4 and 5 without landmarks; and the
   relative-only setting (no landmarks): relative-pose errors between robot pairs. Run time and
   real-time factor. Targets: coverage >= 99 %, RMSE <= 0.10 m and <= 3 deg, better than the
   EKF, <= 0.20 m without landmarks for robots 4 and 5, relative-only median <= 0.25 m, whole
   run <= 9 s.
2. Simulation, 10 e-pucks with the default sensors (60 s): RMSE against the Cramer-Rao bound of
   the same problem at the true poses (target <= 1.2x) and the mean NEES against its expected
   value (target in [0.7, 1.5]).
3. Speed: 20 e-pucks + 4 quadrotors at 20 Hz sensing, the localizer alone against real time
   (target >= 20x), with a window block at every tick and at every 2nd and 3rd tick
   (``keyframe_every``: the ticks between blocks join the next one), with the accuracy of
   each; one streaming update for 10 e-pucks (target <= 2 ms).

The dataset is found through TEAMLOC_DATA (or pass a path); without it part 1 is skipped.

Usage: python benchmarks/bench_localization.py [--dataset PATH] [--quick] [--only PART]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from teamloc.adapters.localization import team_data, truth  # noqa: E402
from teamloc.estimators.team_data import tie_ticks  # noqa: E402
from teamloc.estimators.team_localization import (  # noqa: E402
    LocalizerConfig,
    TeamLocalizer,
    filtering_bound,
    localize_team,
)
from teamloc.estimators.team_metrics import (  # noqa: E402
    localization_errors,
    relative_pose_errors,
    to_team_frame,
)
from teamloc.geometry import wrap_angle  # noqa: E402

SIM_SCENARIO = {
    "name": "bench-localization",
    "seed": 1,
    "duration": 60.0,
    "arena": {
        "kind": "open",
        "size": [4.0, 4.0],
        "landmarks": [[0.0, 1.9], [0.0, -1.9], [1.9, 0.0], [-1.9, 0.0]],
    },
    "robots": [{"kind": "epuck", "count": 10, "motion": "random_waypoints"}],
}


def _errors(res, pos, yaw, tie, which="online", names=None):
    p = {
        "online": res.positions,
        "lagged": res.lagged_positions,
        "smoothed": res.smoothed_positions,
    }[which]
    y = {"online": res.yaw, "lagged": res.lagged_yaw, "smoothed": res.smoothed_yaw}[which]
    cov = res.smoothed_covariance if which == "smoothed" else res.covariance
    return localization_errors(p, y, cov, res.localized, pos, yaw, tie=tie, names=names)


def _line(label, m, seconds=None, duration=None):
    text = (
        f"  {label:<34} RMSE {m.position_rmse:6.3f} m  median {m.position_median:6.3f}  "
        f"p90 {m.position_p90:6.3f}  heading {np.degrees(m.heading_rmse):6.3f} deg"
    )
    if seconds is not None:
        text += f"  {seconds:5.1f} s ({duration / seconds:5.0f}x real time)"
    print(text)


def _heading_by_gap(res, yaw, data) -> None:
    """The whole-run heading error by the time from each robot-tick to the robot's nearest
    own landmark sighting: where the heading error comes from (between sightings only
    odometry and the robots' bearings carry it)."""
    t = data.times
    T, N = yaw.shape
    gap = np.full((T, N), np.inf)
    lb = data.landmark_bearings
    for r in range(N):
        seen = t[np.unique(lb["tick"][lb["observer"] == r])]
        if len(seen):
            k = np.searchsorted(seen, t)
            before = seen[np.maximum(k - 1, 0)]
            after = seen[np.minimum(k, len(seen) - 1)]
            gap[:, r] = np.minimum(np.abs(t - before), np.abs(after - t))
    e = np.degrees(wrap_angle(res.smoothed_yaw - yaw))
    ok = res.localized & np.isfinite(e)
    total = np.sum(e[ok] ** 2)
    bins = (
        (0, 1e-6, "at a sighting"),
        (1e-6, 1, "under 1 s"),
        (1, 5, "1-5 s"),
        (5, 20, "5-20 s"),
        (20, np.inf, "20 s or more"),
    )
    print("      whole-run heading by time to the robot's nearest landmark sighting:")
    for lo, hi, label in bins:
        s = ok & (gap >= lo) & (gap < hi)
        if s.any():
            rms = np.sqrt(np.mean(e[s] ** 2))
            print(
                f"        {label}: {s.sum() / ok.sum():.0%} of ticks, RMSE {rms:.2f} deg, "
                f"{np.sum(e[s] ** 2) / total:.0%} of the squared error"
            )


def mrclam(path: str | None) -> None:
    from teamloc.sim.datasets import find_dataset, has_dataset, load_mrclam

    name = path or "MRCLAM_Dataset6"
    if not has_dataset(name):
        print(f"1. MRCLAM: {name} not found (set TEAMLOC_DATA); skipped")
        return
    rec = load_mrclam(find_dataset(name), tick=0.2)
    duration = float(rec.times[-1] - rec.times[0])
    pos, yaw = truth(rec)
    print(
        f"1. MRCLAM {name}: {rec.n_robots} robots, {duration:.0f} s, {rec.n_ticks} ticks of 0.2 s"
    )
    model, data = team_data(rec)
    tie = tie_ticks(data, model, "world")
    results = {}
    for method in ("smoother", "ekf", "dead-reckoning"):
        t0 = time.process_time()
        res = localize_team(model, data, method, smooth=(method == "smoother"))
        results[method] = (res, time.process_time() - t0)
    res, secs = results["smoother"]
    m = _errors(res, pos, yaw, tie)
    # The on-line pass alone (the whole-run solve after it is extra):
    t0 = time.process_time()
    localize_team(model, data, "smoother", smooth=False)
    online_secs = time.process_time() - t0
    print(
        f"  coverage after each robot's first tie {m.coverage_after_tie:.4f} "
        f"(all robot-ticks {m.coverage:.3f}); NEES {m.nees:.1f} (expected {m.nees_expected:.0f})"
    )
    _line("smoother, on-line", m, online_secs, duration)
    _line("smoother, fixed-lag (window)", _errors(res, pos, yaw, tie, "lagged"))
    _line("smoother, whole run", _errors(res, pos, yaw, tie, "smoothed"), secs, duration)
    _heading_by_gap(res, yaw, data)
    for method in ("ekf", "dead-reckoning"):
        r, s = results[method]
        _line(f"{method}, on-line", _errors(r, pos, yaw, tie), s, duration)
    first = rec.times <= rec.times[0] + 600.0
    for method in ("smoother", "ekf"):
        r, _ = results[method]
        sub = localization_errors(
            r.positions[first], r.yaw[first], r.covariance[first], r.localized[first],
            pos[first], yaw[first],
        )  # fmt: skip
        _line(f"{method}, on-line, first 600 s", sub)
    model2, data2 = team_data(rec, without="landmarks:Robot4,Robot5")
    r2 = localize_team(model2, data2, "smoother")
    m2 = _errors(r2, pos, yaw, tie_ticks(data2, model2, "world"), names=list(rec.names))
    _line("no landmarks for robots 4, 5", m2)
    print(
        "      without landmarks: "
        + ", ".join(f"{n} RMSE {m2.per_robot[n][0]:.3f} m" for n in ("Robot4", "Robot5"))
    )
    r2e = localize_team(model2, data2, "ekf")
    _line("  the same, EKF", _errors(r2e, pos, yaw, tie_ticks(data2, model2, "world")))
    model3, data3 = team_data(rec, without="landmarks")
    r3 = localize_team(model3, data3, "smoother")
    rel = relative_pose_errors(r3.positions, r3.yaw, r3.localized, pos, yaw)
    rel_l = relative_pose_errors(r3.lagged_positions, r3.lagged_yaw, r3.localized, pos, yaw)
    cover = localization_errors(
        r3.positions, r3.yaw, r3.covariance, r3.localized, *to_team_frame(pos, yaw),
        tie=tie_ticks(data3, model3, "team"),
    ).coverage_after_tie  # fmt: skip
    print(
        "  relative only (no landmarks): pair relative-position error median "
        f"{np.median(rel):.3f} m, "
        f"p90 {np.percentile(rel, 90):.3f} (fixed-lag median {np.median(rel_l):.3f}); "
        f"coverage after tie {cover:.3f}"
    )


def simulation(quick: bool) -> None:
    from teamloc.sim import World

    sc = dict(SIM_SCENARIO, duration=20.0 if quick else 60.0)
    rec = World(sc).run()
    model, data = team_data(rec)
    pos, yaw = truth(rec)
    res = localize_team(model, data, "smoother", smooth=False)
    crb = filtering_bound(model, data, np.concatenate([pos, yaw[..., None]], axis=-1))
    ok = res.localized
    err = np.linalg.norm(res.positions[..., :2] - pos[..., :2], axis=-1)[ok]
    bound = np.sqrt(np.mean((crb[..., 0, 0] + crb[..., 1, 1])[ok]))
    m = localization_errors(res.positions, res.yaw, res.covariance, res.localized, pos, yaw)
    rmse = float(np.sqrt(np.mean(err**2)))
    print(f"2. simulation, 10 e-pucks, default sensors, {sc['duration']:.0f} s")
    print(
        f"  RMSE {rmse * 1000:.2f} mm, Cramer-Rao bound {bound * 1000:.2f} mm: "
        f"ratio {rmse / bound:.3f} "
        f"(target <= 1.2); heading {np.degrees(m.heading_rmse):.3f} deg, bound "
        f"{np.degrees(np.sqrt(np.mean(crb[..., 3, 3][ok]))):.3f} deg"
    )
    print(
        f"  mean NEES {m.nees:.2f}, expected {m.nees_expected:.0f}: ratio {m.nees_ratio:.2f} "
        f"(target 0.7-1.5); coverage {m.coverage:.3f}"
    )


def speed(quick: bool) -> None:
    from teamloc.sim import World

    big = {
        "name": "bench-big",
        "seed": 2,
        "duration": 10.0 if quick else 30.0,
        "arena": {
            "kind": "open",
            "size": [6.0, 6.0],
            "landmarks": [[0, 2.9], [0, -2.9], [2.9, 0], [-2.9, 0]],
        },
        "robots": [
            {"kind": "epuck", "count": 20, "motion": "random_waypoints"},
            {"kind": "quadrotor", "count": 4, "motion": "random_waypoints"},
        ],
    }
    rec = World(big).run()
    model, data = team_data(rec)
    pos, yaw = truth(rec)
    dur = float(rec.times[-1] - rec.times[0])
    print("3. speed")
    localize_team(model, data, "smoother", smooth=False)  # compiled kernels warm
    # Rounds over the three settings (a shared machine drifts in speed: each setting sees
    # the same drift), the median of each.
    secs: dict[int, list[float]] = {1: [], 2: [], 3: []}
    results = {}
    for _ in range(3):
        for k in secs:
            t0 = time.process_time()
            results[k] = localize_team(
                model, data, "smoother", LocalizerConfig(keyframe_every=k), smooth=False
            )
            secs[k].append(time.process_time() - t0)
    for k, res in results.items():
        s = float(np.median(secs[k]))
        m = localization_errors(res.positions, res.yaw, res.covariance, res.localized, pos, yaw)
        first = res.placements[-1].tick  # the last robot placed: the cold start is over
        print(
            f"  20 e-pucks + 4 quadrotors at 20 Hz, one block every {k} tick(s): "
            f"{s:.2f} s for {dur:.0f} s ({dur / s:.1f}x real time; target >= 20x); "
            f"RMSE {m.position_rmse * 1000:.2f} mm, heading {np.degrees(m.heading_rmse):.3f} deg, "
            f"NEES {m.nees:.2f} (expected {m.nees_expected:.0f}); all placed at tick {first}"
        )
    ten = World(dict(SIM_SCENARIO, duration=20.0)).run()
    model, data = team_data(ten)
    ticks = [data.at_tick(k) for k in range(data.n_ticks)]
    loc = TeamLocalizer(model)
    for k in range(40):
        loc.update(**ticks[k])
    times = []
    for k in range(40, len(ticks)):
        t0 = time.process_time()
        loc.update(**ticks[k])
        times.append(time.process_time() - t0)
    t = np.array(times) * 1e3
    print(
        f"  streaming update, 10 e-pucks: median {np.median(t):.2f} ms, "
        f"p90 {np.percentile(t, 90):.2f} ms "
        f"(target <= 2 ms)"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", help="MRCLAM dataset path or name (default MRCLAM_Dataset6)")
    p.add_argument("--quick", action="store_true", help="shorter simulated runs")
    p.add_argument(
        "--only", choices=("mrclam", "simulation", "speed"), help="run one part of the three"
    )
    args = p.parse_args()
    if args.only in (None, "mrclam"):
        mrclam(args.dataset)
    if args.only in (None, "simulation"):
        simulation(args.quick)
    if args.only in (None, "speed"):
        speed(args.quick)


if __name__ == "__main__":
    main()
