"""``teamloc experiment list|run|report``: the commands, one-line errors, exit codes."""

from __future__ import annotations

import argparse

import numpy as np

from teamloc.experiments import cli
from teamloc.experiments.registry import Experiment, get, register


def _trial(seed: int, n: int, scale: float) -> dict:
    return {"value": float(np.random.default_rng(seed).normal(0.0, scale, n).mean())}


def _report(rows, out_dir):
    return []


EXP = register(
    Experiment(
        "_test_cli_mean",
        "Means of normal samples (CLI tests).\nA second line.",
        {"n": [3, 5]},
        _trial,
        _report,
        trials=2,
        fixed={"scale": 1.0},
    )
)


def test_errors_are_one_line_and_exit_code_2(tmp_path, capsys):
    out = str(tmp_path / "x")
    assert cli.main(["run", EXP.name, "--set", "n=1.5", "--out", out]) == 2
    assert cli.main(["run", EXP.name, "--set", "n=2", "--set", "n=3", "--out", out]) == 2
    assert cli.main(["run", "_test_cli_nope", "--out", out]) == 2
    assert cli.main(["report", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert (
        err[0]
        == "python -m teamloc.experiments.cli run: error: --set n=1.5: expected int (like 3, 5)"
    )
    assert "--set n: given more than once" in err[1]
    assert "unknown experiment '_test_cli_nope'" in err[2]
    assert "is not a run folder" in err[3] and len(err) == 4


def test_list_shows_the_first_line_and_the_grid(capsys):
    assert get(EXP.name) is EXP
    assert cli.main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    i = next(i for i, line in enumerate(lines) if line.startswith("_test_cli_mean "))
    assert lines[i].endswith(" Means of normal samples (CLI tests).")
    assert lines[i + 1].strip() == "2 points × 2 trials; grid: n=3,5"


def test_run_then_report(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", EXP.name, "--set", "scale=2", "--workers", "1", "--no-progress"]
    assert cli.main([*argv, "--out", str(out)]) == 0
    assert "4 trials run (0 failed)" in capsys.readouterr().err
    assert cli.main([*argv, "--out", str(out)]) == 0  # resumes: nothing left to run
    assert "0 trials run (0 failed), 4 were already done" in capsys.readouterr().err
    assert cli.main(["report", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out / "report.md")
    assert "`scale` = 2.0" in (out / "report.md").read_text()


def test_add_subcommand_builds_the_experiment_commands():
    parser = argparse.ArgumentParser(prog="teamloc")
    cli.add_subcommand(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["experiment", "run", EXP.name, "--out", "o", "--trials", "3"])
    assert args.name == EXP.name and args.trials == 3 and args.engine == "local"
    assert callable(args.func)
