"""Team localization evaluated: simulated teams against the truth and the Cramer-Rao bound, and
the UTIAS MRCLAM robots against Vicon.

``localization_sim``
    A 4 x 4 m arena with four landmarks on its edges, 60 s of 10 e-pucks driving random
    waypoints (``open``, ``walls`` and ``pillars`` visibility: random walls and pillars occlude
    the bearing sensors) or 8 e-pucks and 2 quadrotors (``mixed``), at three noise levels
    (``low``: 0.25 deg bearings, 1 cm ranges; ``default``: 0.5 deg, 2 cm, the simulator's
    defaults; ``high``: 2 deg, 5 cm). Each trial simulates one seeded run and localizes it with
    the fixed-lag smoother, the centralized EKF and dead reckoning; the on-line position RMSE is
    compared with the Cramer-Rao bound of the same problem at the true poses
    (:func:`~teamloc.estimators.team_localization.filtering_bound`: the same factors, noise
    models and window, linearized at the truth), and the covariances with the errors (mean
    NEES over the expected value, 1 when honest).
``localization_mrclam``
    A whole MRCLAM dataset (dataset 6 by default; ``--set dataset=PATH`` for another) against
    Vicon, headings estimated: with every measurement (``all``), without robot-to-robot
    measurements (``no_robots``), without landmark sightings of robots 4 and 5
    (``no_landmarks_4_5``, the harder setting of the published cooperative-localization tool
    for these data), and relative-only (``no_landmarks``: the papers' setting, scored by the
    error of every robot pair's relative position, which does not depend on the frame).
    Smoother (on-line, fixed-lag and whole-run estimates), EKF and dead reckoning on the same
    data, coverage after each robot's first tie, NEES, run time.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from teamloc.adapters.localization import team_data, truth
from teamloc.estimators.team_data import tie_ticks
from teamloc.estimators.team_localization import filtering_bound, localize_team
from teamloc.estimators.team_metrics import (
    localization_errors,
    relative_pose_errors,
    to_team_frame,
)
from teamloc.experiments.datasets import DEFAULT_DATASET
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.reporting import (
    fmt,
    markdown_table,
    ordered,
    pyplot,
    save_figure,
    write_csv,
    write_markdown,
)

ARENAS = ("open", "walls", "pillars", "mixed")
NOISES = {"low": (0.25, 0.01), "default": (0.5, 0.02), "high": (2.0, 0.05)}
SETTINGS = {
    "all": None,
    "no_robots": "robots",
    "no_landmarks_4_5": "landmarks:Robot4,Robot5",
    "no_landmarks": "landmarks",
}
METHODS = ("smoother", "ekf", "dead-reckoning")
LANDMARKS = [[0.0, 1.9], [0.0, -1.9], [1.9, 0.0], [-1.9, 0.0]]


def sim_scenario(seed: int, arena: str, noise: str, duration: float) -> dict[str, Any]:
    """The simulated run of one ``localization_sim`` trial (see the module docstring)."""
    std_deg, range_std = NOISES[noise]
    robots: list[dict[str, Any]] = [
        {"kind": "epuck", "count": 8 if arena == "mixed" else 10, "motion": "random_waypoints"}
    ]
    if arena == "mixed":
        robots.append({"kind": "quadrotor", "count": 2, "motion": "random_waypoints"})
    bearing = {"kind": "gaussian", "std_deg": std_deg}
    return {
        "name": f"localization-{arena}-{noise}",
        "seed": seed % 2**31,
        "duration": duration,
        "arena": {
            "kind": "open" if arena == "mixed" else arena,
            "size": [4.0, 4.0],
            "landmarks": LANDMARKS,
        },
        "robots": robots,
        "sensors": {
            "bearing": {"noise": bearing},
            "range": {"noise_std": range_std},
            "landmark_bearing": {"noise": bearing},
        },
    }


def sim_trial(seed: int, arena: str, noise: str, duration: float) -> Row:
    """One simulated run localized three ways, with the bound."""
    from teamloc.sim.world import World  # MuJoCo only where a trial simulates

    rec = World(sim_scenario(seed, arena, noise, duration)).run()
    model, data = team_data(rec)
    pos, yaw = truth(rec)
    row: Row = {}
    for method in METHODS:
        t0 = time.process_time()
        res = localize_team(model, data, method, smooth=False)
        secs = time.process_time() - t0
        m = localization_errors(
            res.positions, res.yaw, res.covariance, res.localized, pos, yaw, air=model.air
        )
        key = method.replace("-", "_")
        row[f"rmse_{key}"] = m.position_rmse
        row[f"heading_deg_{key}"] = float(np.degrees(m.heading_rmse))
        row[f"nees_ratio_{key}"] = m.nees_ratio
        row[f"coverage_{key}"] = m.coverage
        row[f"seconds_{key}"] = secs
        if method == "smoother":
            localized = res.localized
    crb = filtering_bound(model, data, np.concatenate([pos, yaw[..., None]], axis=-1))
    dims = np.where(model.air, 3, 2)
    var = crb[..., 0, 0] + crb[..., 1, 1] + np.where(dims == 3, crb[..., 2, 2], 0.0)
    row["crlb"] = float(np.sqrt(np.mean(var[localized])))
    row["ratio_smoother"] = row["rmse_smoother"] / row["crlb"]
    row["ratio_ekf"] = row["rmse_ekf"] / row["crlb"]
    row["duration_s"] = float(rec.times[-1] - rec.times[0])
    return row


def mrclam_trial(seed: int, setting: str, dataset: str) -> Row:
    """One MRCLAM setting localized three ways (deterministic: ``seed`` unused)."""
    from teamloc.sim.datasets import find_dataset, load_mrclam

    rec = load_mrclam(find_dataset(dataset), tick=0.2)
    model, data = team_data(rec, without=SETTINGS[setting])
    pos, yaw = truth(rec)
    frame = "team" if setting == "no_landmarks" else "world"
    tpos, tyaw = to_team_frame(pos, yaw) if frame == "team" else (pos, yaw)
    tie = tie_ticks(data, model, frame)
    row: Row = {"duration_s": float(rec.times[-1] - rec.times[0])}
    for method in METHODS:
        t0 = time.process_time()
        res = localize_team(model, data, method, smooth=(method == "smoother"))
        secs = time.process_time() - t0
        key = method.replace("-", "_")
        estimates = [("", res.positions, res.yaw, res.covariance)]
        if method == "smoother":
            estimates += [
                ("_lagged", res.lagged_positions, res.lagged_yaw, res.covariance),
                ("_smoothed", res.smoothed_positions, res.smoothed_yaw, res.smoothed_covariance),
            ]
        for suffix, p, y, c in estimates:
            m = localization_errors(p, y, c, res.localized, tpos, tyaw, tie=tie)
            row[f"rmse_{key}{suffix}"] = m.position_rmse
            row[f"median_{key}{suffix}"] = m.position_median
            row[f"heading_deg_{key}{suffix}"] = float(np.degrees(m.heading_rmse))
            rel = relative_pose_errors(p, y, res.localized, pos, yaw)
            row[f"relative_median_{key}{suffix}"] = float(np.median(rel)) if len(rel) else np.nan
            if not suffix:
                row[f"coverage_after_tie_{key}"] = m.coverage_after_tie
                row[f"nees_ratio_{key}"] = m.nees_ratio
        row[f"seconds_{key}"] = secs
    return row


# --- reports ------------------------------------------------------------------------------


def _mean(rows: list[Row], key: str) -> float:
    vals = np.array([r[key] for r in rows if key in r], dtype=float)
    return float(np.nanmean(vals)) if len(vals) else float("nan")


def sim_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Table of RMSE, bound, NEES per arena and noise; a plot of RMSE against the bound."""
    header = ["arena", "noise", "trials", "smoother mm", "EKF mm", "dead reckoning mm",
              "CRLB mm", "smoother / CRLB", "NEES / expected", "heading deg"]  # fmt: skip
    table, points = [], []
    for arena in ordered({r["arena"] for r in rows}, ARENAS):
        for noise in ordered({r["noise"] for r in rows if r["arena"] == arena}, tuple(NOISES)):
            sel = [r for r in rows if r["arena"] == arena and r["noise"] == noise]
            vals = {k: _mean(sel, k) for k in sel[0] if isinstance(sel[0][k], float)}
            table.append([
                arena, noise, str(len(sel)), fmt(1e3 * vals["rmse_smoother"]),
                fmt(1e3 * vals["rmse_ekf"]), fmt(1e3 * vals["rmse_dead_reckoning"]),
                fmt(1e3 * vals["crlb"]), fmt(vals["ratio_smoother"]),
                fmt(vals["nees_ratio_smoother"]), fmt(vals["heading_deg_smoother"]),
            ])  # fmt: skip
            points.append((arena, noise, vals["crlb"], vals["rmse_smoother"], vals["rmse_ekf"]))
    lines = [
        "# Team localization in simulation",
        "",
        "On-line position RMSE (each tick's estimate with the data up to it) against the "
        "Cramer-Rao bound of the same problem at the true poses; NEES / expected is 1 for "
        "honest covariances.",
        "",
        *markdown_table(header, table),
    ]
    paths = [write_markdown(out_dir / "localization_sim.md", lines)]
    paths.append(write_csv(out_dir / "localization_sim.csv", rows))
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 4))
    for name, marker in (("smoother", "o"), ("EKF", "x")):
        col = 3 if name == "smoother" else 4
        ax.loglog([p[2] * 1e3 for p in points], [p[col] * 1e3 for p in points], marker, label=name)
    lim = [min(p[2] for p in points) * 1e3 * 0.8, max(p[2] for p in points) * 1e3 * 1.5]
    ax.plot(lim, lim, "k--", lw=0.8, label="the bound")
    ax.set_xlabel("Cramer-Rao bound [mm]")
    ax.set_ylabel("RMSE [mm]")
    ax.legend()
    paths.append(save_figure(fig, out_dir / "localization_sim.png"))
    return paths


def mrclam_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Table of the MRCLAM settings: RMSE of every estimate, heading, relative error, time."""
    header = ["setting", "smoother on-line m", "fixed-lag m", "whole run m", "EKF m",
              "dead reckoning m", "heading deg (on-line)", "relative median m",
              "coverage after tie", "NEES / expected", "smoother s"]  # fmt: skip
    table = []
    for setting in ordered({r["setting"] for r in rows}, tuple(SETTINGS)):
        r = next(x for x in rows if x["setting"] == setting)
        table.append([
            setting, fmt(r["rmse_smoother"]), fmt(r["rmse_smoother_lagged"]),
            fmt(r["rmse_smoother_smoothed"]), fmt(r["rmse_ekf"]),
            fmt(r["rmse_dead_reckoning"]), fmt(r["heading_deg_smoother"]),
            fmt(r["relative_median_smoother"]), fmt(r["coverage_after_tie_smoother"]),
            fmt(r["nees_ratio_smoother"]), fmt(r["seconds_smoother"]),
        ])  # fmt: skip
    dataset = Path(str(rows[0].get("dataset", DEFAULT_DATASET))).name.split(".")[0]
    lines = [
        f"# Team localization on {dataset}",
        "",
        "Position RMSE against Vicon over the whole run, headings estimated. Without "
        "landmarks (relative-only) the estimates are in a team frame: the relative median "
        "(error of every robot pair's relative position) is the frame-free figure.",
        "",
        *markdown_table(header, table),
    ]
    return [
        write_markdown(out_dir / "localization_mrclam.md", lines),
        write_csv(out_dir / "localization_mrclam.csv", rows),
    ]


register(
    Experiment(
        name="localization_sim",
        description="Team localization on simulated teams (open, walls, pillars, mixed "
        "ground/air) at three noise levels: fixed-lag smoother, EKF and dead reckoning against "
        "the truth and the Cramer-Rao bound of the same problem, NEES",
        grid={"arena": list(ARENAS), "noise": list(NOISES)},
        trial=sim_trial,
        report=sim_report,
        trials=3,
        fixed={"duration": 60.0},
    )
)

register(
    Experiment(
        name="localization_mrclam",
        description="Team localization on MRCLAM dataset 6 against Vicon (headings "
        "estimated): all measurements, without robot-to-robot ones, without landmarks for "
        "robots 4 and 5, relative-only; smoother (on-line, fixed-lag, whole run), EKF, dead "
        "reckoning",
        grid={"setting": list(SETTINGS)},
        trial=mrclam_trial,
        report=mrclam_report,
        trials=1,
        fixed={"dataset": DEFAULT_DATASET},
    )
)
