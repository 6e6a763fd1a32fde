"""The reporting helpers (cells, tables, files, figures) and the run report of a folder."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from teamloc.experiments import reporting as rp
from teamloc.experiments import runner
from teamloc.experiments.registry import Experiment, PaperTable, register


def test_fmt_formats_numbers_and_leaves_the_rest():
    assert rp.fmt(0.012345) == "0.0123" and rp.fmt(12.5, ".1f") == "12.5"
    assert rp.fmt(float("nan")) == rp.fmt(float("inf"), ".2f") == "–"
    assert rp.fmt(np.float64(2.0), ".2f") == "2.00"
    assert rp.fmt(123456) == "123456" and rp.fmt(np.int64(7)) == "7"
    assert rp.fmt(True) == "True" and rp.fmt("walls") == "walls" and rp.fmt(None) == "None"


def test_mean_pm_std_rounds_like_papers():
    assert rp.mean_pm_std(0.123456, 0.0456) == "0.123 ± 0.046"
    assert rp.mean_pm_std(12.34, 1.5) == "12.3 ± 1.5"
    assert rp.mean_pm_std(5.0, 0.0) == "5 ± 0"


def test_markdown_table_and_files(tmp_path):
    lines = rp.markdown_table(["a", "b"], [["1", "2"], ["3", "4"]])
    assert lines == ["| a | b |", "|---|---|", "| 1 | 2 |", "| 3 | 4 |"]
    md = rp.write_markdown(tmp_path / "t.md", lines)
    assert md.read_text() == "\n".join(lines) + "\n"
    csv1 = rp.write_csv(tmp_path / "d.csv", [{"x": 1, "y": 0.5}, {"y": 2, "z": "q"}])
    assert csv1.read_text().splitlines() == ["x,y,z", "1,0.5,", ",2,q"]
    csv2 = rp.write_table_csv(tmp_path / "t.csv", ["h1", "h2"], [[1, math.nan], ["a", 2.5]])
    assert csv2.read_text().splitlines() == ["h1,h2", "1,nan", "a,2.5"]


def test_summary_stats_and_ordered():
    assert rp.summary_stats([2.0, np.nan, 4.0]) == (3.0, pytest.approx(math.sqrt(2)), 3.0, 2)
    assert rp.summary_stats([5.0]) == (5.0, 0.0, 5.0, 1)
    m, s, med, k = rp.summary_stats([np.inf])
    assert k == 0 and math.isnan(m) and math.isnan(s) and math.isnan(med)
    assert rp.ordered(["b", "z", "a", "b"], ["a", "b", "c"]) == ["a", "b", "z"]


def test_figures(tmp_path):
    plt = rp.pyplot()
    assert plt.get_backend().lower() == "agg"
    fig, ax = plt.subplots()
    rp.plot_cdf(ax, np.array([]), label="none")  # nothing to draw
    rp.plot_cdf(ax, np.array([2.0, 1.0]), "r--", label="x")
    assert len(ax.lines) == 1 and ax.lines[0].get_ydata().tolist() == [0.5, 1.0]
    bars = rp.log_bars(ax, np.arange(2), [(2.0, 5.0, 1.5, 3), (1.0, 0.1, 1.0, 2)], 0.4, "b")
    assert [b.get_height() for b in bars] == [2.0, 1.0]
    png = rp.save_figure(fig, tmp_path / "f.png", dpi=50)
    assert png.stat().st_size > 0 and fig.number not in plt.get_fignums()  # closed


def test_component_colours_and_drawing():
    comps = [
        SimpleNamespace(nodes=np.array([0, 1]), edges=np.array([0])),
        SimpleNamespace(nodes=np.array([1, 2, 3]), edges=np.array([1, 2])),
        SimpleNamespace(nodes=np.array([3, 4, 5, 6]), edges=np.array([3, 4, 5])),
    ]
    colours = rp.component_colours(comps)
    assert colours[0] == (0.6, 0.6, 0.6, 1.0)  # two-node components are grey
    assert colours[2] != colours[1] != colours[0]  # the largest gets the first colour
    fig, ax = rp.pyplot().subplots()
    p = np.random.default_rng(0).random((7, 2))
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 6]])
    dots = rp.draw_components(ax, p, edges, comps, walls=[[0, 0, 1, 1]], pillars=[[0.5, 0.5, 0.1]])
    assert len(ax.collections) == 4 and dots.get_offsets().shape == (7, 2)
    rp.pyplot().close(fig)


def _trial(seed: int, n: int) -> dict:
    if seed % 3 == 0:
        raise ValueError("no luck")
    return {"score": float(n + np.random.default_rng(seed).random()), "ok": True}


def _report(rows, out_dir):
    return [rp.write_markdown(out_dir / "extra.md", ["one line"])]


def _broken_report(rows, out_dir):
    raise RuntimeError("plotting failed")


EXP = register(
    Experiment(
        "_test_reporting",
        "Scores (reporting tests).",
        {"n": [1, 2]},
        _trial,
        _report,
        trials=6,
        paper=PaperTable("Made-up et al., Table 2", [{"n": 2, "score": 2.25}]),
    )
)
BROKEN = register(
    Experiment("_test_reporting_broken", "Broken report.", {"n": [1]}, _trial, _broken_report, 2)
)


def test_run_report_summarises_points_embeds_outputs_and_lists_failures(tmp_path):
    runner.run(EXP, tmp_path, workers=1, progress=False)
    report = rp.write_report(tmp_path).read_text()
    assert report.startswith("# _test_reporting\n\nScores (reporting tests).")
    assert "| n | #ok | #failed | score | score (paper) | ok |" in report
    line = next(x for x in report.splitlines() if x.startswith("| 2 |"))
    assert "| 2.25 |" in line and " ± " in line
    assert "### extra\n\none line" in report and "## Failed trials" in report
    assert "ValueError: no luck" in report
    records = runner.load_records(tmp_path)
    csv = (tmp_path / runner.RESULTS_CSV).read_text().splitlines()
    assert len(csv) == 1 + len(records) and csv[0].startswith("n,trial,seed,status")


def test_a_failing_report_still_writes_the_summary(tmp_path):
    runner.run(BROKEN, tmp_path, workers=1, progress=False)
    with pytest.raises(runner.RunError, match="plotting failed"):
        rp.write_report(tmp_path)
    text = (tmp_path / runner.REPORT).read_text()
    assert "## Summary" in text and "RuntimeError: plotting failed" in text
