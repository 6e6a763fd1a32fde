"""The Shames Sec. IX-B set-up shared by the synthetic and simulated relative-pose studies."""

import math

import numpy as np
import pytest

from teamloc.experiments.relpose_setup import (
    CASES,
    FIG11_SIGMAS,
    METHODS,
    ml_verdict,
    relpose_summary,
    relpose_table,
)


def _row(err: float, crlb: float, amb: bool) -> dict:
    row = {f"{k}_{m}": err for m, _ in METHODS for k in ("err_p", "err_phi")}
    row |= {f"time_{m}_ms": 1.0 for m, _ in METHODS}
    row |= {f"ambiguous_{m}": amb for m, _ in METHODS}
    return row | {"crlb_p": crlb, "crlb_phi": crlb}


def test_setup_matches_the_paper():
    assert CASES["range"] == (0.1, 1e-4) and CASES["odometry"] == (1e-4, 0.1)
    assert len(FIG11_SIGMAS) == 10 and FIG11_SIGMAS[0] == 0.01 and FIG11_SIGMAS[-1] == 0.5
    assert np.all(np.diff(FIG11_SIGMAS) > 0)


def test_summary_means_rms_and_counts():
    s = relpose_summary([_row(1.0, 3.0, True), _row(3.0, 4.0, False)])
    assert s["trials"] == 2 and s["mean_p_ml"] == 2.0
    assert s["rms_p_ml"] == pytest.approx(math.sqrt(5.0))
    assert s["crlb_p"] == pytest.approx(math.sqrt(12.5)) and s["ambiguous_linear"] == 1


def test_table_has_one_line_per_group():
    s = relpose_summary([_row(1.0, 0.5, False)])
    lines = relpose_table("case", ["range", "odometry"], [s, s], str)
    assert len(lines) == 4 and lines[1].count("---") == 9
    assert lines[2].startswith("| range | 1 | 1 / 1 / 1 |") and "= 2.00" in lines[2]


def test_verdict_needs_every_level():
    good = {"mean_p_ml": 1.0, "mean_p_linear": 2.0, "mean_phi_ml": 0.1, "mean_phi_linear": 0.2}
    bad = good | {"mean_phi_ml": 0.3}
    assert ml_verdict([good, good]).endswith("yes.") and ml_verdict([good, bad]).endswith("no.")


def test_degenerate_trials_are_counted_not_averaged():
    # The linear method reports straight-line motion as degenerate (NaN errors): one such
    # trial must not turn the group's mean into NaN.
    from teamloc.experiments.relpose_setup import METHODS, relpose_summary

    def row(err):
        r = {f"{k}_{m}": 1.0 for m, _ in METHODS for k in ("err_p", "err_phi")}
        r |= {f"time_{m}_ms": 2.0 for m, _ in METHODS}
        r |= {f"ambiguous_{m}": False for m, _ in METHODS}
        r |= {"err_p_linear": err, "err_phi_linear": err, "crlb_p": 0.5, "crlb_phi": 0.1}
        return r

    s = relpose_summary([row(3.0), row(float("nan"))])
    assert s["mean_p_linear"] == 3.0 and s["degenerate_linear"] == 1 and s["degenerate_ml"] == 0
    assert np.isnan(relpose_summary([row(float("nan"))])["rms_p_linear"])
