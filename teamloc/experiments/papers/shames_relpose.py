"""Shames et al. (2011) Sec. IX-B on synthetic data: robot-to-robot relative pose from ranges
and odometry (Problem 2), against the linear method of Zhou and Roumeliotis and the
Cramer-Rao bound.

Trajectories (:func:`epuck_pair`): two e-puck-like unicycles (speed 0.05-0.12 m/s, heading
rate a random walk) inside the paper's 3.2 m x 2.5 m arena, ``n`` range measurements
``dt`` seconds apart. A's start frame is the world frame; B starts 0.5-1.5 m away with a
uniform heading. Odometry: every reported position except the start (exact by definition)
carries independent N(0, sigma_odom^2) noise per axis (the paper does not say how it adds
odometry noise; integrated random-walk errors would need a correlated bound), ranges
N(0, sigma_range^2).

Estimators: :func:`~teamloc.estimators.relpose.relative_pose_from_ranges` with the ML cost
(effective range sigma ``sqrt(sigma_range^2 + 2 sigma_odom^2)``, the model of
:func:`~teamloc.estimators.relpose.relpose_crlb`) and with the paper's cost (25), and
:func:`~teamloc.estimators.relpose.linear_relative_pose`.

``shames_relpose_noise`` (Sec. IX-B-1, second scenario): range variance 0.1 m^2 with odometry
variance 1e-4 m^2, and the reverse; 100 trials each (the paper's numbers are withheld).

``shames_relpose_vs_linear`` (Sec. IX-B-3, Fig. 11): 10 range-noise levels, odometry variance
1e-4 m^2, 100 rounds each; mean errors of p and phi for the three estimators with the CRLB as
a series (the paper's SOS solve took 17.17 s against 0.01 s for the linear method; the solve
times are in the table).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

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
    METHODS,
    ml_verdict,
    relpose_summary,
    relpose_table,
)
from teamloc.experiments.reporting import pyplot, save_figure, write_csv, write_markdown
from teamloc.geometry import rot2

__all__ = ["epuck_pair"]

NOISE = "shames_relpose_noise"
VS_LINEAR = "shames_relpose_vs_linear"


def _unicycle(rng: np.random.Generator, start: np.ndarray, heading: float, n: int, dt: float):
    """World positions at n instants dt apart; 0.1 s integration steps; the heading turns back
    towards the arena centre near the walls."""
    speed = rng.uniform(0.05, 0.12)
    pos, th, omega = start.astype(float).copy(), heading, 0.0
    out = [pos.copy()]
    half = np.array(ARENA) / 2 - 0.1
    for _ in range(n - 1):
        for _ in range(int(round(dt / 0.1))):
            omega = 0.9 * omega + rng.normal(0.0, 0.15)
            if np.any(np.abs(pos) > half - 0.2):
                to_centre = math.atan2(-pos[1], -pos[0])
                omega = 2.0 * math.remainder(to_centre - th, 2 * math.pi)
            th += omega * 0.1
            pos = np.clip(pos + speed * 0.1 * np.array([math.cos(th), math.sin(th)]), -half, half)
        out.append(pos.copy())
    return np.array(out)


def epuck_pair(rng: np.random.Generator, n: int = 10, dt: float = 2.0):
    """Two e-puck-like paths in the arena (module docstring).

    Parameters
    ----------
    rng : numpy.random.Generator
        The geometry's random stream.
    n : int, default 10
        Instants (range measurements).
    dt : float, default 2.0
        Time between instants [s].

    Returns
    -------
    a : numpy.ndarray
        (n, 2) A's true positions in A's start frame (the world frame).
    b : numpy.ndarray
        (n, 2) B's true positions in B's start frame.
    p : numpy.ndarray
        (2,) B's start position in A's frame.
    phi : float
        B's start heading in A's frame [rad].

    Examples
    --------
    >>> a, b, p, phi = epuck_pair(np.random.default_rng(0))
    >>> a.shape, bool(np.allclose(a[0], 0) and np.allclose(b[0], 0))
    ((10, 2), True)
    """
    a_start = rng.uniform(-0.6, 0.6, 2) * np.array(ARENA)
    a_head = rng.uniform(-math.pi, math.pi)
    for _ in range(100):
        r, ang = rng.uniform(0.5, 1.5), rng.uniform(-math.pi, math.pi)
        b_start = a_start + r * np.array([math.cos(ang), math.sin(ang)])
        if np.all(np.abs(b_start) < np.array(ARENA) / 2 - 0.2):
            break
    b_head = rng.uniform(-math.pi, math.pi)
    A_w = _unicycle(rng, a_start, a_head, n, dt)
    B_w = _unicycle(rng, b_start, b_head, n, dt)
    # Express both in their own start frames; A's start frame is the reference.
    RA = rot2(a_head)
    a = (A_w - a_start) @ RA
    bA = (B_w - a_start) @ RA  # B's positions in A's start frame
    phi = math.remainder(b_head - a_head, 2 * math.pi)
    p = bA[0]
    b = (bA - p) @ rot2(phi)
    return a, b, p, phi


def _trial(seed: int, sigma_range: float, sigma_odom: float, n: int) -> Row:
    geo, noise = np.random.default_rng(seed).spawn(2)
    a, b, p, phi = epuck_pair(geo, n)
    d = np.linalg.norm(a - p - b @ rot2(phi).T, axis=1)
    so = np.full(n, sigma_odom)
    so[0] = 0.0
    a_n = a + so[:, None] * noise.normal(size=a.shape)
    b_n = b + so[:, None] * noise.normal(size=b.shape)
    d_n = np.abs(d + sigma_range * noise.normal(size=n))
    s_eff = np.sqrt(sigma_range**2 + 2.0 * so**2)
    crlb = relpose_crlb(a, b, p, phi, sigma_range, so)
    row: Row = {
        "crlb_p": float(math.sqrt(crlb[0, 0] + crlb[1, 1])),
        "crlb_phi": float(math.sqrt(crlb[2, 2])),
        "path_length_a": float(np.sum(np.linalg.norm(np.diff(a, axis=0), axis=1))),
        "path_length_b": float(np.sum(np.linalg.norm(np.diff(b, axis=0), axis=1))),
    }
    for label, fn, kw in (
        ("ml", relative_pose_from_ranges, {"sigma": s_eff}),
        ("paper", relative_pose_from_ranges, {}),
        ("linear", linear_relative_pose, {}),
    ):
        t0 = time.perf_counter()
        r = fn(a_n, b_n, d_n, **kw)
        row[f"time_{label}_ms"] = 1e3 * (time.perf_counter() - t0)
        row[f"err_p_{label}"] = float(np.linalg.norm(r.p - p))
        row[f"err_phi_{label}"] = abs(math.remainder(r.phi - phi, 2 * math.pi))
        row[f"ambiguous_{label}"] = r.ambiguous
    return row


def _noise_trial(seed: int, case: str, n: int) -> Row:
    vr, vo = CASES[case]
    return _trial(seed, math.sqrt(vr), math.sqrt(vo), n)


def _fig11_trial(seed: int, sigma_range: float, sigma_odom: float, n: int) -> Row:
    return _trial(seed, sigma_range, sigma_odom, n)


def _noise_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """The Sec. IX-B-1 table of the two noise cases."""
    out_dir = Path(out_dir)
    cases = [c for c in CASES if any(r["case"] == c for r in rows)]
    summaries = [relpose_summary([r for r in rows if r["case"] == c]) for c in cases]
    lines = [
        "Relative pose, Sec. IX-B-1: 'range' = range variance 0.1 m² with odometry variance "
        "1e-4 m², 'odometry' = the reverse (n = 10 ranges 2 s apart, e-puck-like paths in "
        "3.2 x 2.5 m). CRLB: RMS over trials of sqrt(trace) for p and sqrt for φ.",
        "",
        *relpose_table("case", cases, summaries, str),
    ]
    md = write_markdown(out_dir / f"{NOISE}.md", lines)
    return [md, write_csv(out_dir / f"{NOISE}.csv", rows)]


def _fig11_report(rows: list[Row], out_dir: Path) -> list[Path]:
    """Fig. 11: the table per range-noise level and RMS errors against the CRLB."""
    out_dir = Path(out_dir)
    sig = sorted({r["sigma_range"] for r in rows})
    summaries = [relpose_summary([r for r in rows if r["sigma_range"] == s]) for s in sig]
    lines = [
        "Fig. 11: relative pose vs range noise (odometry variance 1e-4 m², n = 10). Ours: the "
        "global minima of the ML cost and of the paper's cost (25); linear: Zhou-Roumeliotis "
        "style. CRLB: RMS over trials of the bound of each geometry.",
        "",
        *relpose_table("σ_range [m]", sig, summaries, lambda s: f"{s:g}"),
    ]
    lines += ["", ml_verdict(summaries)]
    md = write_markdown(out_dir / f"{VS_LINEAR}.md", lines)
    csv_path = write_csv(out_dir / f"{VS_LINEAR}.csv", rows)
    fig, axes = pyplot().subplots(1, 2, figsize=(11, 4.5))
    for ax, key, unit in ((axes[0], "p", "m"), (axes[1], "phi", "rad")):
        for (m, label), mk in zip(METHODS, ("o-", "s--", "^:"), strict=True):
            ax.loglog(sig, [s[f"rms_{key}_{m}"] for s in summaries], mk, label=f"RMS, {label}")
        ax.loglog(sig, [s[f"crlb_{key}"] for s in summaries], "k-", lw=2, label="CRLB")
        ax.set_xlabel("range noise σ [m]")
        ax.set_ylabel(f"error in {'p' if key == 'p' else 'φ'} [{unit}]")
        ax.legend(fontsize=8)
    fig.suptitle("Fig. 11: relative pose from ranges and odometry, 100 rounds per level")
    return [md, csv_path, save_figure(fig, out_dir / f"{VS_LINEAR}.png")]


EXPERIMENTS = {
    NOISE: register(
        Experiment(
            name=NOISE,
            description="Shames Sec. IX-B-1: relative pose with range variance 0.1 m^2 / "
            "odometry 1e-4 m^2 and the reverse; ML and cost (25) global minima, linear, CRLB",
            grid={"case": list(CASES)},
            trial=_noise_trial,
            report=_noise_report,
            trials=100,
            fixed={"n": 10},
        )
    ),
    VS_LINEAR: register(
        Experiment(
            name=VS_LINEAR,
            description="Shames Fig. 11: relative pose errors over 10 range-noise levels, ours "
            "(ML, cost (25)) vs the linear method, with the CRLB",
            grid={"sigma_range": FIG11_SIGMAS},
            trial=_fig11_trial,
            report=_fig11_report,
            trials=100,
            fixed={"sigma_odom": 0.01, "n": 10},
        )
    ),
}
