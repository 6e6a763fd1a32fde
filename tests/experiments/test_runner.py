"""The sweep runner and its CLI, on throwaway experiments registered here (names start _test_)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from teamloc.experiments import runner
from teamloc.experiments.registry import (
    Experiment,
    PaperTable,
    register,
    run_serial,
    trial_seed,
)


def _noisy_sum(seed: int, noise: float, n: int, bias: float) -> dict:
    rng = np.random.default_rng(seed)
    x = rng.normal(bias, noise, size=n)
    return {"mean": float(x.mean()), "spread": float(np.ptp(x)), "small": bool(x.std() < noise)}


def _flaky(seed: int, noise: float, n: int, bias: float) -> dict:
    if seed % 3 == 0:
        raise ValueError(f"no solution for seed {seed}")
    return _noisy_sum(seed, noise, n, bias)


def _crashing(seed: int, noise: float, n: int, bias: float) -> dict:
    if seed % 4 == 0:
        os._exit(3)  # like a segfault: the worker process is gone
    return _noisy_sum(seed, noise, n, bias)


def _report(rows: list[dict], out_dir: Path) -> list[Path]:
    table = out_dir / "by_n.md"
    table.write_text("| n | trials |\n|---|---|\n" + f"| all | {len(rows)} |\n")
    return [table]


GRID = {"noise": [0.1, 0.5], "n": [3, 5]}
SUM = register(
    Experiment(
        "_test_runner_sum",
        "Noisy sums (runner tests).",
        GRID,
        _noisy_sum,
        _report,
        trials=6,
        fixed={"bias": 0.0},
        paper=PaperTable(
            "Made-up et al., Table 9", [{"noise": 0.1, "n": 3, "spread": "0.2 ± 0.1"}]
        ),
    )
)
FIXED = {"bias": 0.0}
FLAKY = register(
    Experiment("_test_runner_flaky", "Fails on some seeds.", GRID, _flaky, _report, 6, FIXED)
)
CRASHING = register(
    Experiment("_test_runner_crash", "Kills its worker.", GRID, _crashing, _report, 4, FIXED)
)


def _sum_tasks() -> list[runner.Task]:
    return runner.make_sweep(SUM).tasks()


def _records(out: Path) -> list[dict]:
    """Records without their run-dependent fields (timing, traceback frames)."""
    keep = ("point", "trial", "seed", "status", "row", "error")
    return [{k: r[k] for k in keep if k in r} for r in runner.load_records(out)]


def test_local_one_and_two_workers_give_the_same_rows_as_serial(tmp_path):
    one = runner.run(SUM, tmp_path / "w1", workers=1, progress=False)
    two = runner.run(SUM, tmp_path / "w2", workers=2, progress=False)
    assert one == two == runner.RunSummary(total=24, skipped=0, computed=24, errors=0)
    assert _records(tmp_path / "w1") == _records(tmp_path / "w2")
    assert runner.rows_of(runner.load_records(tmp_path / "w2")) == run_serial(SUM)
    first = runner.load_records(tmp_path / "w2")[0]
    assert first["seed"] == trial_seed(SUM.name, {"bias": 0.0, "noise": 0.1, "n": 3}, 0)


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip(
        "ray", reason='Ray not installed (pip install "teamloc[distributed]")'
    )
    # Trials defined in this test module travel by value: Ray workers need not import it.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_ray_gives_the_same_records_as_the_local_pool(tmp_path, local_ray):
    runner.run(FLAKY, tmp_path / "local", workers=2, progress=False)
    summary = runner.run(FLAKY, tmp_path / "ray", engine="ray", workers=2, progress=False)
    assert summary.computed == 24 and summary.errors > 0
    assert _records(tmp_path / "ray") == _records(tmp_path / "local")
    assert local_ray.is_initialized()  # the runner leaves a Ray it did not start running


def test_ray_engine_without_ray_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    with pytest.raises(runner.RunError, match=r'pip install "teamloc\[distributed\]"'):
        runner.run(SUM, tmp_path / "out", engine="ray", progress=False)
    assert not (tmp_path / "out").exists()


def test_a_failing_trial_is_recorded_and_the_run_goes_on(tmp_path):
    summary = runner.run(FLAKY, tmp_path, workers=2, progress=False)
    records = runner.load_records(tmp_path)
    failed = [r for r in records if r["status"] == "error"]
    assert summary.errors == len(failed) > 0 and len(records) == 24
    assert all(r["seed"] % 3 == 0 for r in failed)
    assert all(r["status"] == "ok" and "mean" in r["row"] for r in records if r["seed"] % 3)
    r = failed[0]
    assert r["error"] == f"ValueError: no solution for seed {r['seed']}"
    assert "_flaky" in r["traceback"] and "raise ValueError" in r["traceback"]


@pytest.mark.parametrize(
    ("result", "error"),
    [
        ({"x": object()}, "TypeError: trial row is not JSON-serialisable"),
        ([1.0], "TypeError: trial returned list, expected a dict (a row)"),
    ],
)
def test_a_trial_that_returns_no_json_row_is_an_error(result, error):
    task = runner.Task({"k": 1}, 0, 7)
    status, line = runner.execute(lambda seed, k: result, task)
    record = json.loads(line)
    assert status == record["status"] == "error" and record["error"].startswith(error)
    ok = runner.execute(lambda seed, k: {"v": np.float64(seed) / 2, "a": np.arange(2)}, task)
    assert json.loads(ok[1])["row"] == {"v": 3.5, "a": [0, 1]}


def test_a_trial_that_kills_its_worker_is_recorded_alone(tmp_path):
    summary = runner.run(CRASHING, tmp_path, workers=2, progress=False)
    records = runner.load_records(tmp_path)
    assert len(records) == summary.total == 16
    died = [r for r in records if r["status"] == "error"]
    assert summary.errors == len(died) == sum(r["seed"] % 4 == 0 for r in records) > 0
    assert all(r["seed"] % 4 == 0 for r in died)
    assert all(r["error"].startswith("WorkerDiedError: the worker process") for r in died)


_SLOW_MODULE = """
    import sys, time
    from teamloc.experiments.cli import main
    from teamloc.experiments.registry import Experiment, register

    def slow(seed, k):
        time.sleep(0.1)
        return {"value": seed % 1000, "k": k}

    register(Experiment("_test_runner_slow", "Slow trials.", {"k": [1, 2, 3]}, slow,
                        lambda rows, out: [], trials=10))
    sys.exit(main(sys.argv[1:]))
"""


def test_a_killed_run_resumes_without_duplicated_or_missing_trials(tmp_path):
    script = tmp_path / "slow_cli.py"
    script.write_text(textwrap.dedent(_SLOW_MODULE))
    out = tmp_path / "run"
    results = out / runner.RESULTS
    cmd = [sys.executable, str(script), "run", "_test_runner_slow", "--workers", "2"]
    cmd += ["--no-progress", "--out", str(out)]
    # Its own session, so the kill takes the pool's workers with it, as a dying node would.
    proc = subprocess.Popen(cmd, start_new_session=True, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 30
    while not (results.exists() and results.read_text().count("\n") >= 6):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = results.read_text()
    kept = before[: before.rfind("\n") + 1]
    n_before = kept.count("\n")
    assert 6 <= n_before < 30
    # As if the kill had come in the middle of writing a record.
    results.write_text(kept + '{"point": {"k": 2}, "tri')

    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{30 - n_before} trials run (0 failed), {n_before} were already done" in rerun.stderr
    text = results.read_text()
    assert text.startswith(kept)  # finished trials kept as they were, not recomputed
    records = [json.loads(line) for line in text.splitlines()]
    keys = [(r["point"]["k"], r["trial"]) for r in records]
    assert len(keys) == len(set(keys)) == 30
    assert set(keys) == {(k, i) for k in (1, 2, 3) for i in range(10)}
    assert all(r["status"] == "ok" for r in records)


def test_a_run_folder_refuses_a_different_sweep(tmp_path):
    runner.run(SUM, tmp_path, trials=2, progress=False)
    with pytest.raises(runner.RunError, match="trials: 2 there, 3 now.*--trials 2"):
        runner.run(SUM, tmp_path, trials=3, progress=False)
    again = runner.run(SUM, tmp_path, trials=2, workers=2, progress=False)
    assert (again.skipped, again.computed) == (8, 0)


def test_set_parses_values_to_the_parameters_types():
    sweep = runner.make_sweep(SUM, sets=["noise=0.1,0.25", "n=4", "bias=1"])
    assert sweep.grid == {"noise": [0.1, 0.25], "n": [4]}
    assert sweep.fixed == {"bias": 1.0} and isinstance(sweep.fixed["bias"], float)
    assert sweep.manifest()["overrides"] == ["noise=0.1,0.25", "n=4", "bias=1"]
    # A point of the declared grid keeps its seeds.
    subset = runner.make_sweep(SUM, sets=["n=5"]).tasks()
    assert [t.seed for t in subset] == [t.seed for t in _sum_tasks() if t.point["n"] == 5]
    mixed = Experiment(
        "_mixed", "", {"x": [0, 0.5], "flag": [True], "mode": ["a"]}, _flaky, _report
    )
    sweep = runner.make_sweep(mixed, sets=["x=0,1.5", "flag=false,yes", "mode=b"])
    assert sweep.grid == {"x": [0, 1.5], "flag": [False, True], "mode": ["b"]}
    assert type(sweep.grid["x"][0]) is int


@pytest.mark.parametrize(
    ("item", "message"),
    [
        (
            "sigma=0.1",
            "--set sigma: unknown parameter of experiment '_test_runner_sum'; its "
            "parameters: noise \\(grid\\), n \\(grid\\), bias \\(fixed\\)",
        ),
        ("n=2.5", "--set n=2.5: expected int"),
        ("noise=low", "--set noise=low: expected float"),
        ("noise=0.1,,0.2", "--set noise=0.1,,0.2: expected one value or a comma-separated list"),
        ("bias=0,1", "--set bias=0,1: 'bias' is a fixed parameter and takes one value"),
        ("noise", "--set 'noise': expected key=value"),
    ],
)
def test_set_rejects_bad_keys_and_values_naming_the_key(item, message):
    with pytest.raises(runner.RunError, match=message):
        runner.make_sweep(SUM, sets=[item])
