"""The set-up of Shames et al. (2011) Sec. IX-B that the synthetic and the simulated
relative-pose reproductions share: the arena, the noise cases, the Fig. 11 noise levels, and
the result table over the three estimators.

Rows are the trials' results with, per estimator ``m`` in :data:`METHODS`, the errors
``err_p_m`` [m] and ``err_phi_m`` [rad], the solve time ``time_m_ms`` and the flag
``ambiguous_m``, plus the Cramer-Rao bounds ``crlb_p`` [m] and ``crlb_phi`` [rad].
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from teamloc.experiments.registry import Row
from teamloc.experiments.reporting import markdown_table

ARENA = (3.2, 2.5)  # the paper's 320 cm x 250 cm
CASES = {"range": (0.1, 1e-4), "odometry": (1e-4, 0.1)}  # (range, odometry) variances [m^2]
FIG11_SIGMAS = [float(s) for s in np.round(np.geomspace(0.01, 0.5, 10), 4)]
METHODS = (("ml", "ML (ours)"), ("paper", "cost (25) (ours)"), ("linear", "linear [25]"))


def relpose_summary(sel: list[Row]) -> dict[str, float]:
    """Statistics of a group of trials, per estimator and for the bound.

    Parameters
    ----------
    sel : list of dict
        The group's rows (module docstring).

    Returns
    -------
    dict
        ``trials``; per estimator ``m`` the mean and RMS errors ``mean_p_m``, ``mean_phi_m``,
        ``rms_p_m``, ``rms_phi_m`` over the trials where it gave an estimate, the count
        ``degenerate_m`` of those where it did not (NaN errors: an estimator that reports its
        geometry degenerate - e.g. the linear method when both robots drive straight), the
        median time ``time_m_ms`` and the count ``ambiguous_m``; and the RMS bounds
        ``crlb_p``, ``crlb_phi``.

    Examples
    --------
    >>> row = {f"{k}_{m}": 1.0 for m, _ in METHODS for k in ("err_p", "err_phi")}
    >>> row |= {f"time_{m}_ms": 2.0 for m, _ in METHODS}
    >>> row |= {f"ambiguous_{m}": False for m, _ in METHODS}
    >>> relpose_summary([row | {"crlb_p": 0.5, "crlb_phi": 0.1}])["rms_p_ml"]
    1.0
    """
    out: dict[str, Any] = {"trials": len(sel)}
    for m, _ in METHODS:
        ep = np.array([r[f"err_p_{m}"] for r in sel], dtype=float)
        ef = np.array([r[f"err_phi_{m}"] for r in sel], dtype=float)
        ok = np.isfinite(ep) & np.isfinite(ef)
        ep, ef = ep[ok], ef[ok]
        some = bool(ok.any())
        out[f"mean_p_{m}"] = float(ep.mean()) if some else float("nan")
        out[f"mean_phi_{m}"] = float(ef.mean()) if some else float("nan")
        out[f"rms_p_{m}"] = float(np.sqrt(np.mean(ep**2))) if some else float("nan")
        out[f"rms_phi_{m}"] = float(np.sqrt(np.mean(ef**2))) if some else float("nan")
        out[f"degenerate_{m}"] = int((~ok).sum())
        out[f"time_{m}_ms"] = float(np.median([r[f"time_{m}_ms"] for r in sel]))
        out[f"ambiguous_{m}"] = int(sum(bool(r[f"ambiguous_{m}"]) for r in sel))
    out["crlb_p"] = float(np.sqrt(np.mean([r["crlb_p"] ** 2 for r in sel])))
    out["crlb_phi"] = float(np.sqrt(np.mean([r["crlb_phi"] ** 2 for r in sel])))
    return out


def relpose_table(
    label: str, groups: Sequence[Any], summaries: Sequence[dict], name: Callable[[Any], str]
) -> list[str]:
    """The markdown table of :func:`relpose_summary` per group.

    Parameters
    ----------
    label : str
        Title of the group column.
    groups : sequence
        The group values.
    summaries : sequence of dict
        Their summaries.
    name : callable
        The group column's text of a group value.

    Returns
    -------
    list of str
        The table's lines: mean errors of the three estimators, RMS error of ML against the
        CRLB, median solve times and ambiguity counts.

    Examples
    --------
    >>> lines = relpose_table("case", ["range"], [summary], str)  # doctest: +SKIP
    """
    header = [
        label,
        "trials",
        "mean |Δp| ML / (25) / linear [m]",
        "mean |Δφ| ML / (25) / linear [rad]",
        "RMS |Δp| ML / CRLB",
        "RMS Δφ ML / CRLB",
        "median time ML / (25) / linear [ms]",
        "ambiguous ML / (25) / linear",
        "degenerate ML / (25) / linear",
    ]
    return markdown_table(
        header, [_cells(name(g), s) for g, s in zip(groups, summaries, strict=True)]
    )


def _cells(group: str, s: dict) -> list[str]:
    trip = [" / ".join(f"{s[f'{k}_{m}']:.4g}" for m, _ in METHODS) for k in ("mean_p", "mean_phi")]
    return [
        group,
        str(s["trials"]),
        *trip,
        f"{s['rms_p_ml']:.4g} / {s['crlb_p']:.4g} = {s['rms_p_ml'] / s['crlb_p']:.2f}",
        f"{s['rms_phi_ml']:.4g} / {s['crlb_phi']:.4g} = {s['rms_phi_ml'] / s['crlb_phi']:.2f}",
        " / ".join(f"{s[f'time_{m}_ms']:.2f}" for m, _ in METHODS),
        " / ".join(str(s[f"ambiguous_{m}"]) for m, _ in METHODS),
        " / ".join(str(s.get(f"degenerate_{m}", 0)) for m, _ in METHODS),
    ]


def ml_verdict(summaries: Sequence[dict]) -> str:
    """Whether the ML estimate's mean errors are at most the linear method's at every level.

    Parameters
    ----------
    summaries : sequence of dict
        :func:`relpose_summary` of each group.

    Returns
    -------
    str
        The report's sentence.

    Examples
    --------
    >>> s = {"mean_p_ml": 1, "mean_p_linear": 2, "mean_phi_ml": 0.1, "mean_phi_linear": 0.1}
    >>> ml_verdict([s])
    'ML mean errors <= linear at every level: yes.'
    """
    le = all(
        s["mean_p_ml"] <= s["mean_p_linear"] and s["mean_phi_ml"] <= s["mean_phi_linear"]
        for s in summaries
    )
    return f"ML mean errors <= linear at every level: {'yes' if le else 'no'}."
