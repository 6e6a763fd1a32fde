"""The sweep runner and its CLI, on throwaway experiments registered here (names start _test_)."""

from __future__ import annotations

import json
import multiprocessing
import os
import re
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


# ---------------------------------------------------------------------------------------------
# Faults: the parent killed or terminated, the lock and the workers it leaves, bad manifests.

# A registered experiment that is cheap but not instant: 240 trials of a few ms to 0.2 s.
_FAULT_RUN = ["run", "kennedy_table1", "--trials", "10", "--workers", "2", "--no-progress"]
_FAULT_TOTAL = 24 * 10
_HAS_PROC = Path("/proc/self/stat").exists()


def _stat(pid: int) -> list[str] | None:
    """Fields of /proc/PID/stat after the command name (state first), or None if gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2 :].split()


def _children(pid: int) -> set[tuple[int, str]]:
    """(pid, start time) of each child of ``pid``: the start time tells a reused pid apart."""
    kids = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (fields := _stat(int(entry.name))) and int(fields[1]) == pid:
            kids.add((int(entry.name), fields[19]))
    return kids


def _alive(kids: set[tuple[int, str]]) -> set[tuple[int, str]]:
    """Those still running: not gone, not a zombie, not a new process under the same pid."""
    return {
        (pid, start)
        for pid, start in kids
        if (fields := _stat(pid)) and fields[19] == start and fields[0] not in "ZX"
    }


def _start_and_stop(out: Path, sig: signal.Signals):
    """Start the fault sweep into ``out`` with 2 workers, wait for its first records, send
    ``sig`` to the parent alone; its output (which must reach EOF) and the worker processes
    it had. The workers still alive after 5 s are killed, so a failing test leaves none."""
    cmd = [sys.executable, "-m", "teamloc.experiments.cli", *_FAULT_RUN, "--out", str(out)]
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    results = out / runner.RESULTS
    kids: set[tuple[int, str]] = set()
    try:
        deadline = time.monotonic() + 30
        while not (results.exists() and results.read_bytes().count(b"\n") >= 4):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.01)
        kids = _children(proc.pid)
        assert len(kids) == 2  # the pool's workers, forked before the first trial
        os.kill(proc.pid, sig)
        # EOF on the pipes: no worker holds them (a `| tee` of an orphaned run never ended).
        try:
            _, stderr = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            stderr = None
        deadline = time.monotonic() + 5
        while _alive(kids) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = _alive(kids)
    finally:
        proc.kill()
        for pid, _ in _alive(kids):
            os.kill(pid, signal.SIGKILL)
    assert not left, f"workers {sorted(left)} outlived their parent"
    assert stderr is not None, "the run's output pipes stayed open after it ended"
    return cmd, proc.returncode, stderr


def _assert_resumes(cmd: list[str], out: Path) -> None:
    before = (out / runner.RESULTS).read_text()
    kept = before[: before.rfind("\n") + 1]
    n_before = kept.count("\n")
    assert 4 <= n_before < _FAULT_TOTAL
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr  # not "another run is writing to ..."
    done = f"{_FAULT_TOTAL - n_before} trials run (0 failed), {n_before} were already done"
    assert done in rerun.stderr
    text = (out / runner.RESULTS).read_text()
    assert text.startswith(kept)
    records = [json.loads(line) for line in text.splitlines()]
    keys = [runner._record_key(r["point"], r["trial"]) for r in records]
    assert len(keys) == len(set(keys)) == _FAULT_TOTAL
    assert all(r["status"] == "ok" for r in records)


@pytest.mark.skipif(not _HAS_PROC, reason="needs /proc to find the worker processes")
def test_kill_9_of_the_parent_takes_its_workers_and_the_rerun_resumes(tmp_path):
    out = tmp_path / "run"
    cmd, code, _ = _start_and_stop(out, signal.SIGKILL)
    assert code == -signal.SIGKILL
    _assert_resumes(cmd, out)


@pytest.mark.skipif(not _HAS_PROC, reason="needs /proc to find the worker processes")
def test_sigterm_stops_a_run_like_ctrl_c_and_it_resumes(tmp_path):
    out = tmp_path / "run"
    cmd, code, stderr = _start_and_stop(out, signal.SIGTERM)
    assert code == 143, stderr  # 128 + SIGTERM, as a shell reports it; Ctrl-C gives 130
    assert stderr.splitlines()[-1].endswith(": terminated; rerun the same command to resume")
    assert "Traceback" not in stderr
    _assert_resumes(cmd, out)


def _set_and_sleep(event) -> None:
    event.set()
    time.sleep(60)


@pytest.mark.skipif(sys.platform != "linux", reason="fork and flock")
def test_a_forked_child_does_not_keep_the_run_lock(tmp_path):
    path = tmp_path / runner.RESULTS
    ctx = multiprocessing.get_context("fork")
    started = ctx.Event()
    with runner._locked_results(path):
        child = ctx.Process(target=_set_and_sleep, args=(started,))
        child.start()
        assert started.wait(10)  # past the fork's own clean-up
    try:
        # The parent let go: the folder is free although the child it forked lives on.
        with runner._locked_results(path):
            pass
    finally:
        child.kill()
        child.join()


_WATCHDOG = """
    import multiprocessing, os, sys, time
    from pathlib import Path
    from teamloc.experiments import runner

    def worker(parent):
        runner._watch_parent(parent)  # the fallback where prctl is missing

    child = multiprocessing.get_context("fork").Process(target=worker, args=(os.getpid(),))
    child.start()
    time.sleep(0.5)
    start = Path(f"/proc/{child.pid}/stat").read_text().rsplit(")")[1].split()[19]
    Path(sys.argv[1]).write_text(f"{child.pid} {child.is_alive()} {start}")
    os._exit(0)  # as abruptly as kill -9
"""


@pytest.mark.skipif(not _HAS_PROC, reason="needs /proc to watch the worker")
def test_the_watchdog_ends_a_worker_whose_parent_died(tmp_path):
    script = tmp_path / "watchdog.py"
    script.write_text(textwrap.dedent(_WATCHDOG))
    info = tmp_path / "child"
    subprocess.run([sys.executable, str(script), str(info)], timeout=60, check=True)
    pid, alive, start = info.read_text().split()
    assert alive == "True"  # it waited while its parent lived
    kid = {(int(pid), start)}
    deadline = time.monotonic() + 5
    while _alive(kid) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = _alive(kid)
    for p, _ in left:
        os.kill(p, signal.SIGKILL)
    assert not left, "the watchdog left its worker running"


@pytest.mark.parametrize(
    ("wrong", "problem"),
    [
        (
            lambda m: [m],
            "expected a JSON object with keys experiment, grid, fixed, trials, overrides",
        ),
        (lambda m: {"experiment": m["experiment"]}, "missing keys 'grid', 'fixed', 'trials', 'o"),
        (lambda m: {**m, "trials": True}, "'trials' must be an integer >= 1, got boolean true"),
        (lambda m: {**m, "overrides": ["n=3", 4]}, "'overrides' must be a list of --set strings"),
        (lambda m: {**m, "experiment": 7}, "'experiment' must be an experiment name"),
        (lambda m: json.dumps(m)[:-1], "not valid JSON: Expecting ',' delimiter"),
    ],
    ids=["list", "missing-keys", "trials-bool", "overrides-int", "experiment-number", "cut-off"],
)
def test_a_wrong_shaped_manifest_is_a_value_error_naming_file_and_key(tmp_path, wrong, problem):
    runner.run(SUM, tmp_path, trials=1, progress=False)
    manifest = tmp_path / runner.MANIFEST
    content = wrong(json.loads(manifest.read_text()))
    manifest.write_text(content if isinstance(content, str) else json.dumps(content))
    for call in (runner.read_manifest, runner.load_records):
        with pytest.raises(ValueError, match=f"^{re.escape(str(manifest))}: ") as info:
            call(tmp_path)
        assert problem in str(info.value) and isinstance(info.value, runner.RunError)
    with pytest.raises(runner.ManifestError, match=re.escape(problem)):
        runner.run(SUM, tmp_path, trials=1, progress=False)
