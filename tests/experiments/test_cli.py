"""``teamloc experiment list|run|report``: the commands, one-line errors, exit codes."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from teamloc.experiments import cli, runner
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


def _fails_on_5(seed: int, n: int, scale: float) -> dict:
    if n == 5:
        raise ValueError(f"no luck with n={n}")
    return _trial(seed, n, scale)


FLAKY = register(
    Experiment(
        "_test_cli_flaky",
        "Fails at n=5 (CLI tests).",
        {"n": [3, 5]},
        _fails_on_5,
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


def test_a_sweep_with_failed_trials_exits_1_also_when_resumed(tmp_path, capsys):
    out = str(tmp_path / "run")
    argv = ["run", FLAKY.name, "--workers", "1", "--no-progress", "--out", out]
    assert cli.main(argv) == 1
    assert "4 trials run (2 failed);" in capsys.readouterr().err
    # A resume does not rerun failed trials: the folder still holds a failed sweep.
    assert cli.main(argv) == 1
    assert "0 trials run (0 failed), 4 were already done (2 failed);" in capsys.readouterr().err
    assert cli.main(["report", out]) == 0  # the report itself worked, and lists them
    report = (tmp_path / "run" / "report.md").read_text()
    assert "## Failed trials" in report and report.count("ValueError: no luck with n=5") == 2


def _manifest() -> dict:
    return runner.make_sweep(EXP).manifest()


def _without(key: str) -> dict:
    m = _manifest()
    del m[key]
    return m


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        (
            "[1, 2]",
            "expected a JSON object with keys experiment, grid, fixed, trials, overrides, "
            "got array [1, 2]",
        ),
        (json.dumps(_without("grid")), "missing key 'grid' (a manifest has experiment, grid,"),
        (
            json.dumps({**_manifest(), "trials": "2"}),
            "'trials' must be an integer >= 1, got string \"2\"",
        ),
        (
            json.dumps({**_manifest(), "fixed": None}),
            "'fixed' must be an object mapping each fixed parameter to its value, got null",
        ),
        (
            json.dumps({**_manifest(), "grid": {"n": 3}}),
            "grid parameter 'n' must be a list of values, got number 3",
        ),
        ('{"experiment": "_test_cli_mean", ', ": not valid JSON: Expecting property name"),
    ],
    ids=["list", "missing-key", "trials-string", "fixed-null", "grid-scalar", "invalid-json"],
)
@pytest.mark.parametrize("command", ["run", "report"])
def test_a_wrong_shaped_manifest_is_a_one_line_error(tmp_path, capsys, command, text, problem):
    out = tmp_path / "run"
    out.mkdir()
    (out / runner.MANIFEST).write_text(text)
    argv = {
        "run": ["run", EXP.name, "--no-progress", "--out", str(out)],
        "report": ["report", str(out)],
    }[command]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    prefix = f"python -m teamloc.experiments.cli {command}: error: {out / runner.MANIFEST}"
    assert len(err) == 1 and err[0].startswith(prefix) and problem in err[0], err
    assert not (out / runner.RESULTS).exists()  # nothing ran
