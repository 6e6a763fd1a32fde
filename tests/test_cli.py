"""The teamloc command line and the rerun log it writes."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from teamloc.cli import main
from teamloc.sim.datasets import find_dataset, has_dataset
from teamloc.sim.recording import Recording

SCENARIO = """
name = "cli-test"
seed = 3
duration = 1.0
[arena]
kind = "pillars"
pillars = [[0.8, 0.8, 0.15]]
landmarks = [[0.0, 1.5], [1.5, 0.0]]
[[robots]]
kind = "epuck"
count = 3
motion = "random_waypoints"
[[robots]]
kind = "quadrotor"
count = 1
"""

RERUN = Path(sys.executable).with_name("rerun")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    (tmp / "s.toml").write_text(SCENARIO)
    assert main(["simulate", str(tmp / "s.toml"), "--out", str(tmp / "out"), "--quiet"]) == 0
    return tmp / "out"


def test_simulate_writes_recording_and_verified_rrd(run_dir):
    rec = Recording.load(run_dir)
    assert rec.n_robots == 4 and rec.n_ticks == 21
    rrd = run_dir / "run.rrd"
    assert rrd.stat().st_size > 10_000
    if not RERUN.exists():
        pytest.skip("rerun CLI not installed next to the interpreter")
    res = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_rrd_contains_the_logged_entities(run_dir):
    if not RERUN.exists():
        pytest.skip("rerun CLI not installed next to the interpreter")
    res = subprocess.run(
        [str(RERUN), "rrd", "stats", str(run_dir / "run.rrd")], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    res = subprocess.run(
        [str(RERUN), "rrd", "print", str(run_dir / "run.rrd")], capture_output=True, text=True
    )
    for entity in (
        "/world/robots/epuck0",
        "/world/sensing/bearing_graph",
        "/world/paths/odometry",
        "/world/odometry",
        "/errors/odometry_drift_m/epuck0",
        "/world/arena/pillars",
        "/errors/bearing_abs_error_deg",
    ):
        assert entity in res.stdout, entity


def test_info_and_log_rrd(run_dir, capsys, tmp_path):
    assert main(["info", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "3 epuck" in out and "bearings" in out
    target = tmp_path / "again.rrd"
    assert main(["log-rrd", str(run_dir), "--out", str(target)]) == 0
    assert target.stat().st_size > 10_000


def test_bad_scenario_exits_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENARIO.replace("count = 3", "count = 3\nwheels = 4"))
    res = subprocess.run(
        [sys.executable, "-m", "teamloc.cli", "simulate", str(bad), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2
    assert "robots[0].wheels: unknown key" in res.stderr
    assert "Traceback" not in res.stderr


def test_missing_paths_exit_2(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nothing")]) == 2
    assert main(["simulate", str(tmp_path / "none.toml"), "--out", str(tmp_path)]) == 2
    assert "not found" in capsys.readouterr().err


def test_help_everywhere():
    for args in (
        ["--help"],
        ["demo", "--help"],
        ["simulate", "--help"],
        ["info", "--help"],
        ["log-rrd", "--help"],
    ):
        with pytest.raises(SystemExit) as e:
            main(args)
        assert e.value.code == 0


def test_scenarios_lists_every_shipped_scenario_and_each_simulates_by_name(capsys):
    from teamloc.sim.scenario import scenario_names

    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == scenario_names()
    assert any("quadrotor" in line for line in lines)


def test_summary_prints_every_stream_and_its_figures(tmp_path, capsys):
    """The summary lines come from the registry: a sensor added there (landmark range) shows
    up with its count and its error figures."""
    (tmp_path / "s.toml").write_text(
        SCENARIO + "[sensors.landmark_range]\nenabled = true\nnoise_std = 0.0\n"
    )
    out_dir = tmp_path / "out"
    assert main(["simulate", str(tmp_path / "s.toml"), "--out", str(out_dir), "--no-rrd"]) == 0
    capsys.readouterr()
    assert main(["info", str(out_dir)]) == 0
    out = capsys.readouterr().out
    counts = next(line for line in out.splitlines() if line.startswith("measurements: "))
    rec = Recording.load(out_dir)
    for name, rows in rec.streams.items():
        assert (f"{name} {len(rows)}" in counts) == bool(len(rows)), name
    assert "landmark range error: mean 0.0000 m" in out
    assert "bearing |error| vs truth" in out and "odometry drift at the end" in out
    assert main(["info", str(out_dir), "--json"]) == 0
    import json

    s = json.loads(capsys.readouterr().out)
    assert s["landmark_range_error_m"]["n"] == len(rec.landmark_ranges)


# --- teamloc localize ---------------------------------------------------------------------

LOCALIZE_SCENARIO = """
name = "localize-test"
seed = 5
duration = 6.0
[arena]
kind = "open"
landmarks = [[0.0, 1.8], [0.0, -1.8], [1.8, 0.0], [-1.8, 0.0]]
[[robots]]
kind = "epuck"
count = 4
motion = "random_waypoints"
poses = [[-0.5, -0.5, 0.0], [0.5, -0.5, 1.5], [0.5, 0.5, 3.0], [-0.5, 0.5, -1.5]]
[sensors.bearing]
max_range = 3.0
[sensors.landmark_bearing]
max_range = 5.0
"""


@pytest.fixture(scope="module")
def localize_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("localize")
    (tmp / "s.toml").write_text(LOCALIZE_SCENARIO)
    assert (
        main(["simulate", str(tmp / "s.toml"), "--out", str(tmp / "run"), "--quiet", "--no-rrd"])
        == 0
    )
    return tmp


def test_localize_writes_estimates_and_a_verified_log(localize_run, capsys):
    from teamloc.adapters.localization import load_estimates

    out = localize_run / "loc"
    assert main(["localize", str(localize_run / "run"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "localization: smoother, world frame" in text and "dead reckoning" in text
    assert "coverage:" in text and "NEES" in text and "real time" in text
    est = load_estimates(out)
    rec = Recording.load(localize_run / "run")
    T, N = rec.n_ticks, rec.n_robots
    assert est["positions"].shape == (T, N, 3) and est["covariance"].shape == (T, N, 4, 4)
    assert est["yaw"].shape == (T, N) and est["localized"].dtype == bool
    np.testing.assert_array_equal(est["times"], rec.times)
    assert str(est["frame"]) == "world" and str(est["method"]) == "smoother"
    # Every robot localized from early on, to within a few centimetres of the truth.
    assert est["localized"][-1].all() and est["localized"].mean() > 0.9
    ok = est["localized"]
    err = np.linalg.norm(est["positions"][..., :2] - rec.truth[..., :2], axis=-1)[ok]
    assert np.median(err) < 0.02
    rrd = out / "run.rrd"
    assert rrd.stat().st_size > 10_000
    if RERUN.exists():
        res = subprocess.run(
            [str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True
        )
        assert res.returncode == 0, res.stderr
        res = subprocess.run([str(RERUN), "rrd", "print", str(rrd)], capture_output=True, text=True)
        for entity in ("/world/estimate/", "/world/estimate/covariance", "/errors_m/estimate/",
                       "/errors_deg/estimate/", "/world/dead_reckoning/paths"):  # fmt: skip
            assert entity in res.stdout, entity


@pytest.mark.parametrize(
    "extra, frame",
    [
        (["--method", "ekf"], "world"),
        (["--method", "dead-reckoning"], "world"),
        (["--without", "landmarks"], "team"),
        (["--without", "robots"], "world"),
        (["--without", "landmarks:epuck1,epuck2"], "world"),
        (["--keyframe-every", "2", "--window", "10"], "world"),
    ],
)
def test_localize_options(localize_run, extra, frame):
    from teamloc.adapters.localization import load_estimates

    out = localize_run / ("opt-" + "-".join(extra).replace(":", "_").replace(",", "_"))
    assert (
        main(
            [
                "localize",
                str(localize_run / "run"),
                "--out",
                str(out),
                "--no-rrd",
                "--quiet",
                *extra,
            ]
        )
        == 0
    )
    est = load_estimates(out)
    assert str(est["frame"]) == frame
    assert not (out / "run.rrd").exists()
    assert est["localized"][-1].sum() >= 3


@pytest.mark.parametrize(
    "args, message",
    [
        (["--without", "walls"], "--without"),
        (["--without", "landmarks:nobody"], "unknown robot 'nobody'"),
        (["--start", "3"], "only for MRCLAM"),
        (["--keyframe-every", "0"], "--keyframe-every: an integer in [1, 10]"),
        (["--method", "ekf", "--keyframe-every", "2"], "options of --method smoother only"),
        (["--window", "1"], "--window: an integer in [2, 1000]"),
        (["--window", "1001"], "--window: an integer in [2, 1000]"),
        (["--without", "landmarks", "--without", "robots"], "--without: give it once"),
        (["--without", ""], "--without"),
        (["--without", "landmarks:epuck1,,epuck2"], "an empty name"),
        (["--without", "landmarks:epuck1,epuck1"], "'epuck1' named twice"),
        (["--start", "nan"], "--start: a number of seconds"),
    ],
)
def test_localize_bad_input_is_one_line(localize_run, args, message, capsys):
    code = main(["localize", str(localize_run / "run"), "--out", str(localize_run / "bad"), *args])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err and err.count("\n") == 1


def test_localize_missing_path(tmp_path, capsys):
    assert main(["localize", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.skipif(not has_dataset("MRCLAM_Dataset6"), reason="MRCLAM dataset 6 not available")
def test_localize_an_mrclam_archive(tmp_path, capsys):
    from teamloc.adapters.localization import load_estimates

    path = find_dataset("MRCLAM_Dataset6")
    assert main(["localize", str(path), "--out", str(tmp_path), "--end", "120", "--no-rrd"]) == 0
    assert "Robot1" in capsys.readouterr().out
    est = load_estimates(tmp_path)
    assert est["positions"].shape[1] == 5 and str(est["frame"]) == "world"
    assert est["localized"][-1].all()


@pytest.mark.skipif(not has_dataset("MRCLAM_Dataset6"), reason="MRCLAM dataset 6 not available")
def test_localize_a_dataset_by_name_prints_the_later_estimates(tmp_path, capsys):
    # The name is looked up where find_dataset looks (TEAMLOC_DATA); the smoother's
    # fixed-lag and whole-run estimates of the same ticks are better than the on-line ones.
    args = ["localize", "MRCLAM_Dataset6", "--out", str(tmp_path), "--end", "120", "--no-rrd"]
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    rmse = {line[:12].strip(): line[12:].split()[0] for line in lines if line[12:].strip()}
    online, lagged, whole = (float(rmse[k]) for k in ("all, online", "fixed-lag", "whole run"))
    assert whole < online and lagged <= online * 1.05


def test_output_locations_are_checked_before_the_run(localize_run, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    run = str(localize_run / "run")
    cases = [
        (["localize", run, "--out", str(afile)], "exists and is not a directory"),
        (["localize", run, "--out", str(afile / "sub")], "cannot create it"),
        (["localize", run, "--out", ""], "empty path"),
        (["demo", "--out", str(afile)], "exists and is not a directory"),
        (["simulate", "open", "--out", str(afile)], "exists and is not a directory"),
        (["log-rrd", run, "--out", str(tmp_path / "no" / "x.rrd")], "does not exist"),
    ]
    for args, message in cases:
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, (args, err)


@pytest.mark.skipif(not Path("/proc/self/fdinfo").is_dir(), reason="needs Linux /proc")
def test_an_out_folder_that_takes_no_files_is_one_line_before_the_run(localize_run, capsys):
    # The folder exists and its permission bits allow writing, but no file can be made there.
    args = ["localize", str(localize_run / "run"), "--out", "/proc/self/fdinfo"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "cannot write there" in err and err.count("\n") == 1


def test_a_failed_write_of_the_estimates_is_one_line(localize_run, tmp_path, monkeypatch, capsys):
    import teamloc.adapters.localization as adapter

    def refuse(path, arrays):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(adapter, "write_npz", refuse)
    assert main(["localize", str(localize_run / "run"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "cannot write the estimates (Permission denied)" in err and err.count("\n") == 1


def test_a_recording_that_cannot_be_written_is_one_line(tmp_path, monkeypatch, capsys):
    def refuse(self, path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(Recording, "save", refuse)
    assert main(["simulate", "open", "--out", str(tmp_path / "o"), "--quiet", "--no-rrd"]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_an_interrupted_or_failed_command_leaves_no_empty_output_folder(
    localize_run, tmp_path, monkeypatch, capsys
):
    import teamloc.cli as cli

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_localize", interrupt)
    out = tmp_path / "new" / "deeper"
    assert main(["localize", str(localize_run / "run"), "--out", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    monkeypatch.undo()
    # A bad --without is found after the folder was made: it goes again too.
    args = ["localize", str(localize_run / "run"), "--out", str(out), "--without", "landmarks:x"]
    assert main(args) == 2
    assert not (tmp_path / "new").exists()
    # A folder that was there before stays.
    (tmp_path / "kept").mkdir()
    assert main([*args[:3], str(tmp_path / "kept"), *args[4:]]) == 2
    assert (tmp_path / "kept").is_dir()


def test_the_estimates_record_their_settings(localize_run):
    import json

    from teamloc.adapters.localization import load_estimates

    out = localize_run / "settings"
    args = ["localize", str(localize_run / "run"), "--out", str(out), "--no-rrd", "--quiet"]
    assert main([*args, "--without", "robots", "--window", "12"]) == 0
    settings = json.loads(str(load_estimates(out)["settings"]))
    assert settings["method"] == "smoother" and settings["without"] == "robots"
    assert settings["window"] == 12 and settings["keyframe_every"] == 1


def test_a_damaged_recording_is_one_line(localize_run, tmp_path, capsys):
    bad = tmp_path / "bad"
    bad.mkdir()
    data = (localize_run / "run" / "recording.npz").read_bytes()
    (bad / "recording.npz").write_bytes(data[: len(data) // 2])
    for command in (["info", str(bad)], ["localize", str(bad), "--out", str(tmp_path / "o")]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert "not a readable teamloc recording" in err and err.count("\n") == 1


def test_without_names_are_stripped_and_an_empty_list_is_named(localize_run, capsys):
    out = str(localize_run / "names")
    run = str(localize_run / "run")
    args = ["localize", run, "--out", out, "--no-rrd", "--quiet"]
    assert main([*args, "--without", "landmarks:epuck1, epuck2"]) == 0
    assert main([*args, "--without", "landmarks:"]) == 2
    assert "no robot named" in capsys.readouterr().err


def test_relative_only_prints_the_frame_free_pair_errors(localize_run, capsys):
    out = str(localize_run / "rel")
    assert main(["localize", str(localize_run / "run"), "--out", out, "--no-rrd",
                 "--without", "landmarks"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "team frame" in text and "relative positions of robot pairs" in text


@pytest.mark.skipif(not has_dataset("MRCLAM_Dataset6"), reason="MRCLAM dataset 6 not available")
@pytest.mark.parametrize("span", [["--start", "-5", "--end", "50"], ["--end", "5000"]])
def test_a_span_outside_the_dataset_is_rejected(tmp_path, span, capsys):
    assert main(["localize", "MRCLAM_Dataset6", "--out", str(tmp_path), *span]) == 2
    assert "outside the dataset" in capsys.readouterr().err


@pytest.mark.skipif(not has_dataset("MRCLAM_Dataset6"), reason="MRCLAM dataset 6 not available")
def test_a_span_where_nobody_is_tied_says_so(tmp_path, capsys):
    assert (
        main(["localize", "MRCLAM_Dataset6", "--out", str(tmp_path), "--end", "5", "--no-rrd"]) == 0
    )
    assert "no robot was localized" in capsys.readouterr().out


def test_kernel_compilations_count_fresh_compiles(tmp_path, monkeypatch):
    """The localize summary says when a run compiled numba kernels (a first run): the count
    rises by one when a cached kernel of a teamloc module misses its cache."""
    import importlib.util

    from teamloc.cli import _kernel_compilations

    src = tmp_path / "probe.py"
    src.write_text("from numba import njit\n\n@njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    spec = importlib.util.spec_from_file_location("teamloc._compile_probe", src)
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    monkeypatch.setitem(sys.modules, "teamloc._compile_probe", probe)
    before = _kernel_compilations()
    assert probe.twice(2.0) == 4.0  # compiled now: its cache (beside the file) is empty
    assert _kernel_compilations() == before + 1


def test_an_out_folder_named_like_a_file_gets_the_recording(tmp_path):
    # `--out runs/x.npz` is a folder (--out always is): the run was lost to an
    # IsADirectoryError after the whole simulation.
    (tmp_path / "s.toml").write_text(SCENARIO)
    out = tmp_path / "runs" / "x.npz"
    assert main(["simulate", str(tmp_path / "s.toml"), "--out", str(out), "--quiet"]) == 0
    assert (out / "recording.npz").is_file() and (out / "run.rrd").is_file()
    assert main(["info", str(out)]) == 0
