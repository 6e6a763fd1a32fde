"""Shames et al. (2011) Sec. IX-B on e-pucks simulated in MuJoCo: robot-to-robot relative pose
(Problem 2) from the simulated range sensor and wheel odometry.

Two e-pucks drive ``random_waypoints`` at 0.1 m/s in the paper's 3.2 m x 2.5 m arena from
random start poses (:func:`pair_scenario`). Every 2 s (``n = 10`` instants, 18 s) the pair's
range (``sensors.range``) and both robots' dead reckoning from their wheel encoders
(``sensors.odometry``, in each robot's start frame) go to
:func:`~teamloc.estimators.relpose.relative_pose_from_ranges` (ML with the effective range
sigma ``sqrt(sigma_r^2 + 2 sigma_o^2)``, and the paper's cost (25)) and to
:func:`~teamloc.estimators.relpose.linear_relative_pose`
(:func:`~teamloc.adapters.range_odometry`); the truth is B's start pose in A's
start frame from the simulator. The CRLB (:func:`~teamloc.estimators.relpose.relpose_crlb`) is
evaluated on the true trajectories with the nominal sigmas (odometry sigma 0 at the start).

Mapping the paper's noise onto the simulator:

* Range variance -> ``sensors.range.noise_std = sqrt(variance)`` (additive Gaussian, as the
  paper); a negative draw is reflected (``|d|``, as in the synthetic experiment).
* Odometry variance -> ``sensors.odometry.tick_noise_std``. The simulator's encoder noise is a
  random walk on each wheel's tick count (integrated, so the dead-reckoning error grows along
  the path and is correlated between instants), whereas the paper adds independent noise to
  each reported position. We calibrated ``tick_noise_std`` so that the RMS per-axis error of the
  dead-reckoned positions over the nine instants after the start equals the paper's standard
  deviation (60 runs of this scenario each): 0.35 ticks gives 0.0098 m (variance 1e-4 m^2;
  the physics alone gives 0.0057 m), 16.5 ticks about 0.32 m (variance 0.1 m^2, between
  0.293 m at 15 and 0.327 m at 17 ticks; with such noise the dead reckoning's heading wanders
  by tens of degrees, so the errors are far from Gaussian). Each trial
  records the realised RMS (``odom_rms``).

``shames_sim_relpose_noise`` (Sec. IX-B-1): ``range`` = range variance 0.1 m^2 with odometry
variance 1e-4 m^2, ``odometry`` = the reverse. ``shames_sim_relpose_vs_linear`` (Fig. 11): ten
range-noise levels with odometry variance 1e-4 m^2.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from teamloc.adapters import range_odometry
from teamloc.estimators.relpose import (
    linear_relative_pose,
    relative_pose_from_ranges,
    relpose_crlb,
)
from teamloc.experiments.registry import Experiment, Row, register
from teamloc.experiments.relpose_setup import (
    ARENA,
    CASES,
    FIG11_SIGMAS,
    ml_verdict,
    relpose_summary,
    relpose_table,
)
from teamloc.experiments.reporting import (
    markdown_table,
    pyplot,
    save_figure,
    write_csv,
    write_markdown,
)
from teamloc.sim.world import World

__all__ = ["TICK_NOISE", "pair_scenario", "tick_noise_for"]

NOISE = "shames_sim_relpose_noise"
VS_LINEAR = "shames_sim_relpose_vs_linear"
N_RANGES = 10
EVERY = 40  # sensing ticks between ranges: 2 s at 20 Hz
SPEED = 0.1  # m/s
# Odometry standard deviation [m] -> encoder tick noise (module docstring: calibrated).
TICK_NOISE = {0.01: 0.35, round(math.sqrt(0.1), 4): 16.5}


def tick_noise_for(sigma_odom: float) -> float:
    """The encoder noise that gives a per-axis dead-reckoning RMS of ``sigma_odom`` on these
    paths (the calibrated values of :data:`TICK_NOISE`).

    Parameters
    ----------
    sigma_odom : float
        Odometry standard deviation [m] (0.01 or sqrt(0.1)).

    Returns
    -------
    float
        ``sensors.odometry.tick_noise_std`` [ticks].

    Raises
    ------
    ValueError
        If there is no calibration for ``sigma_odom``.

    Examples
    --------
    >>> tick_noise_for(0.01)
    0.35
    """
    key = round(float(sigma_odom), 4)
    if key not in TICK_NOISE:
        raise ValueError(f"no calibration for sigma_odom = {sigma_odom}; known: {list(TICK_NOISE)}")
    return TICK_NOISE[key]


def pair_scenario(seed: int, sigma_range: float, tick_noise: float, n: int = N_RANGES) -> dict:
    """Two e-pucks on random waypoints for ``(n - 1) * 2`` s with the given sensor noise.

    Parameters
    ----------
    seed : int
        The simulator's seed.
    sigma_range : float
        Range noise standard deviation [m].
    tick_noise : float
        Encoder noise (:func:`tick_noise_for`).
    n : int, default 10
        Range instants, 2 s apart.

    Returns
    -------
    dict
        A scenario for :class:`~teamloc.sim.world.World`.

    Examples
    --------
    >>> pair_scenario(1, 0.1, 0.35)["duration"]
    18.0
    """
    return {
        "seed": int(seed),
        "duration": (n - 1) * EVERY / 20.0,
        "arena": {"kind": "open", "size": list(ARENA)},
        "robots": [{"kind": "epuck", "count": 2, "motion": "random_waypoints", "speed": SPEED}],
        "sensors": {
            "bearing": {"enabled": False},
            "landmark_bearing": {"enabled": False},
            "range": {"max_range": 5.0, "noise_std": float(sigma_range)},
            "odometry": {"tick_noise_std": float(tick_noise)},
        },
    }


def _in_start_frame(rec, robot: int, ticks: np.ndarray) -> np.ndarray:
    """True positions (k, 2) of ``robot`` at ``ticks`` in its true frame at tick 0."""
    yaw = float(rec.yaw()[0, robot])
    c, s = math.cos(yaw), math.sin(yaw)
    d = rec.truth[ticks, robot, :2] - rec.truth[0, robot, :2]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def _trial(seed: int, sigma_range: float, sigma_odom: float, n: int) -> Row:
    rec = World(pair_scenario(seed, sigma_range, tick_noise_for(sigma_odom), n)).run()
    ro = range_odometry(rec, 0, 1)
    keep = (ro.ticks % EVERY == 0) & (ro.ticks < n * EVERY)
    ticks = ro.ticks[keep]
    a, b, d = ro.a[keep], ro.b[keep], np.abs(ro.d[keep])
    p, phi = ro.truth_p, ro.truth_phi
    a_true, b_true = _in_start_frame(rec, 0, ticks), _in_start_frame(rec, 1, ticks)
    so = np.full(len(d), float(sigma_odom))
    so[ticks == 0] = 0.0  # the start of dead reckoning is exact by definition
    crlb = relpose_crlb(a_true, b_true, p, phi, sigma_range, so)
    odo_err = np.concatenate([(a - a_true)[ticks > 0], (b - b_true)[ticks > 0]])
    row: Row = {
        "ranges": len(d),
        "odom_rms": float(np.sqrt(np.mean(odo_err**2))),
        "crlb_p": float(math.sqrt(crlb[0, 0] + crlb[1, 1])),
        "crlb_phi": float(math.sqrt(crlb[2, 2])),
        "start_distance": float(np.hypot(*p)),
    }
    s_eff = np.sqrt(sigma_range**2 + 2.0 * so**2)
    for label, fn, kw in (
        ("ml", relative_pose_from_ranges, {"sigma": s_eff}),
        ("paper", relative_pose_from_ranges, {}),
        ("linear", linear_relative_pose, {}),
    ):
        t0 = time.perf_counter()
        with np.errstate(all="ignore"):  # the linear system may be ill-conditioned
            r = fn(a, b, d, **kw)
        row[f"time_{label}_ms"] = 1e3 * (time.perf_counter() - t0)
        ep = float(np.linalg.norm(r.p - p))
        row[f"err_p_{label}"] = ep if math.isfinite(ep) else math.inf
        ef = abs(math.remainder(r.phi - phi, 2 * math.pi))
        row[f"err_phi_{label}"] = ef if math.isfinite(ef) else math.pi
        row[f"ambiguous_{label}"] = bool(r.ambiguous)
    return row


def _noise_trial(seed: int, case: str, n: int) -> Row:
    vr, vo = CASES[case]
    return _trial(seed, math.sqrt(vr), math.sqrt(vo), n)


def _fig11_trial(seed: int, sigma_range: float, sigma_odom: float, n: int) -> Row:
    return _trial(seed, sigma_range, sigma_odom, n)


def _medians(sel: list[Row]) -> str:
    return " / ".join(
        f"{float(np.median([r[f'err_p_{m}'] for r in sel])):.4g}" for m in ("ml", "paper", "linear")
    )


def _odometry_rms(sel: list[Row]) -> str:
    return f"{float(np.sqrt(np.mean([r['odom_rms'] ** 2 for r in sel]))):.4f}"


def _noise_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """The Sec. IX-B-1 table of the two noise cases, with the realised odometry noise and
    the median errors."""
    out_dir = Path(out_dir)
    cases = [c for c in CASES if any(r["case"] == c for r in rows)]
    groups = [[r for r in rows if r["case"] == c] for c in cases]
    summaries = [relpose_summary(g) for g in groups]
    extra = markdown_table(
        ["case", "realised odometry RMS per axis [m]", "median |Δp| ML / (25) / linear [m]"],
        ([c, _odometry_rms(g), _medians(g)] for c, g in zip(cases, groups, strict=True)),
    )
    lines = [
        (
            "Relative pose, Sec. IX-B-1 on MuJoCo e-pucks: 'range' = range variance 0.1 m² "
            "(range.noise_std 0.316 m) with odometry variance 1e-4 m² (odometry.tick_noise_std "
            "0.35), 'odometry' = the reverse (noise_std 0.01 m, tick_noise_std 16.5); n = 10 "
            "ranges 2 s apart, random waypoints in 3.2 x 2.5 m. CRLB with the nominal sigmas on "
            "the true paths (it ignores that the simulated odometry errors are integrated)."
        ),
        "",
        *relpose_table("case", cases, summaries, str),
        "",
        *extra,
    ]
    md = write_markdown(out_dir / f"{NOISE}.md", lines)
    return [md, write_csv(out_dir / f"{NOISE}.csv", rows)]


def _fig11_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Fig. 11 on the simulator: the table per range-noise level, medians, and the median
    errors against the CRLB."""
    out_dir = Path(out_dir)
    sig = sorted({r["sigma_range"] for r in rows})
    groups = [[r for r in rows if r["sigma_range"] == s] for s in sig]
    summaries = [relpose_summary(g) for g in groups]
    extra = markdown_table(
        ["σ_range [m]", "median |Δp| ML / (25) / linear [m]", "realised odometry RMS [m]"],
        ([f"{s:g}", _medians(g), _odometry_rms(g)] for s, g in zip(sig, groups, strict=True)),
    )
    lines = [
        (
            "Fig. 11 on MuJoCo e-pucks: relative pose vs the simulated range sensor's noise "
            "(odometry variance 1e-4 m² as odometry.tick_noise_std 0.35; n = 10). Ours: the global "
            "minima of the ML cost and of (25); linear: Zhou-Roumeliotis style. Means are "
            "dominated by the linear method's failures; the medians are in the second table."
        ),
        "",
        *relpose_table("σ_range [m]", sig, summaries, lambda s: f"{s:g}"),
        "",
        *extra,
    ]
    lines += ["", ml_verdict(summaries)]
    md = write_markdown(out_dir / f"{VS_LINEAR}.md", lines)
    csv_path = write_csv(out_dir / f"{VS_LINEAR}.csv", rows)
    return [md, csv_path, _fig11_png(sig, groups, summaries, out_dir / f"{VS_LINEAR}.png")]


def _fig11_png(sig, groups, summaries, path: Path) -> Path:
    fig, axes = pyplot().subplots(1, 2, figsize=(11, 4.5))
    for ax, key, unit in ((axes[0], "p", "m"), (axes[1], "phi", "rad")):
        for m, label, mk in (
            ("ml", "ML (ours)", "o-"),
            ("paper", "cost (25) (ours)", "s--"),
            ("linear", "linear", "^:"),
        ):
            med = [float(np.median([r[f"err_{key}_{m}"] for r in g])) for g in groups]
            ax.loglog(sig, med, mk, label=f"median, {label}")
        ax.loglog(sig, [s[f"crlb_{key}"] for s in summaries], "k-", lw=2, label="CRLB (RMS)")
        ax.set_xlabel("range noise σ [m]")
        ax.set_ylabel(f"error in {'p' if key == 'p' else 'φ'} [{unit}]")
        ax.legend(fontsize=8)
    fig.suptitle("Fig. 11 in MuJoCo: relative pose from the simulated range sensor and encoders")
    return save_figure(fig, path)


EXPERIMENTS = {
    NOISE: register(
        Experiment(
            name=NOISE,
            description="Shames Sec. IX-B-1 in MuJoCo: relative pose of two e-pucks from the "
            "simulated range sensor and wheel odometry, range variance 0.1 m^2 / odometry "
            "1e-4 m^2 and the reverse; ML and cost (25) global minima, linear, CRLB",
            grid={"case": list(CASES)},
            trial=_noise_trial,
            report=_noise_report,
            trials=50,
            fixed={"n": N_RANGES},
        )
    ),
    VS_LINEAR: register(
        Experiment(
            name=VS_LINEAR,
            description="Shames Fig. 11 in MuJoCo: relative pose errors over 10 simulated "
            "range-noise levels, ours (ML, cost (25)) vs the linear method, with the CRLB",
            grid={"sigma_range": FIG11_SIGMAS},
            trial=_fig11_trial,
            report=_fig11_report,
            trials=30,
            fixed={"sigma_odom": 0.01, "n": N_RANGES},
        )
    ),
}
