"""Soak: long runs with bounded memory and no NaN (issue 14, part 6).

Cases, each in a fresh subprocess so that its peak RSS is its own:

* ``log``: 600 s of 20 e-pucks as ``teamloc simulate --quiet`` does it (run, ``recording.npz``,
  the rerun log ``run.rrd``; the world alive throughout), then the summary that ``simulate``
  prints without ``--quiet`` (``summary_metrics``), whose peak is reported on its own;
* ``nolog``: the same without the rerun log (``--no-rrd``);
* ``hour``: 3600 s of 20 e-pucks + 4 quadrotors, with the rerun log.

Each prints the recording's in-memory size (the nbytes of its arrays), the peak RSS
(``ru_maxrss``) before the summary and after it, the peak of each phase (RSS sampled every
20 ms), and the growth: the peak minus the RSS after the imports (the target's baseline), and
for comparison minus the RSS once numba has started LLVM's JIT (one tiny kernel: ~65 MB that
any numba program pays on its first kernel) and minus the RSS after a 1 s warm-up run logged
to a scratch file (our kernels, MuJoCo and rerun loaded). Targets: a run with the rerun log
grows the process by at most 2x its recording's size above the imports (PASS/FAIL), and no
NaN or infinity in the truth, the times or any stream.

Usage: python benchmarks/bench_soak.py [--quick] [--only log nolog hour]
"""

from __future__ import annotations

import argparse
import gc
import json
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

TARGET_RATIO = 2.0
CASES = {
    # name: (e-pucks, quadrotors, duration [s], quick duration [s], rerun log)
    "log": (20, 0, 600.0, 60.0, True),
    "nolog": (20, 0, 600.0, 60.0, False),
    "hour": (20, 4, 3600.0, 120.0, True),
}


def scenario(n_ground: int, n_air: int, duration: float) -> dict:
    """The team arena of ``bench_sim.py`` (pillars, four landmarks, bearings to 2.5 m and
    ranges to 3 m), at the default precision (float64)."""
    from bench_sim import team_scenario  # here: the child measures RSS before its imports

    return {**team_scenario(n_ground, n_air, duration, seed=3), "name": "soak"}


# --- the child: one case ------------------------------------------------------------------------
def rss_mb() -> float:
    """The resident set size of this process now [MB]."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 1e6


def peak_rss_mb() -> float:
    """The peak resident set size of this process so far [MB] (``ru_maxrss``: KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6


class Sampler:
    """Samples the RSS every ``period`` seconds on a thread; the peak per phase."""

    def __init__(self, period: float = 0.02) -> None:
        self.period, self.phase, self.peaks = period, "start", {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.note()
            time.sleep(self.period)

    def note(self) -> None:
        self.peaks[self.phase] = max(self.peaks.get(self.phase, 0.0), rss_mb())

    def enter(self, phase: str) -> None:
        self.note()
        self.phase = phase
        self.note()

    def stop(self) -> dict[str, float]:
        self.note()
        self._stop.set()
        self._thread.join()
        return self.peaks


def non_finite(rec) -> list[str]:
    """The arrays (truth, times, stream fields) holding a NaN or an infinity."""
    import numpy as np

    bad = [name for name in ("times", "truth") if not np.isfinite(getattr(rec, name)).all()]
    for name, rows in rec.streams.items():
        for field in rows.dtype.names:
            if rows.dtype[field].kind == "f" and not np.isfinite(rows[field]).all():
                bad.append(f"{name}.{field}")
    return bad


def run_case(name: str, duration: float) -> dict:
    """One case in this process (the child); its figures as a dict."""
    rss_start = rss_mb()
    from teamloc.sim.analysis import summary_metrics
    from teamloc.sim.rerun_log import log_recording
    from teamloc.sim.world import World

    n_ground, n_air, _, _, rrd = CASES[name]
    gc.collect()
    rss_imports = rss_mb()
    # numba starts LLVM's JIT on the first kernel it runs or loads (~65 MB, the same for any
    # numba program): one tiny kernel of the package, to tell that apart from ours.
    from teamloc.geometry import wrap_scalar

    wrap_scalar(0.0)
    rss_jit = rss_mb()
    with tempfile.TemporaryDirectory() as tmp:
        warm = World(scenario(n_ground, n_air, 1.0)).run()
        log_recording(warm, Path(tmp) / "warm.rrd")
        summary_metrics(warm)
        del warm
    gc.collect()
    rss_warm = rss_mb()
    sampler = Sampler()
    t0 = time.perf_counter()
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        sampler.enter("run")
        # The world lives on while the recording is saved and logged, as in `teamloc simulate`.
        world = World(scenario(n_ground, n_air, duration))
        rec = world.run()
        times["run"] = time.perf_counter() - t0
        sampler.enter("save")
        rec.save(out)
        npz = (out / "recording.npz").stat().st_size
        size_rrd = 0
        if rrd:
            sampler.enter("rerun log")
            t1 = time.perf_counter()
            log_recording(rec, out / "run.rrd")
            times["rerun log"] = time.perf_counter() - t1
            size_rrd = (out / "run.rrd").stat().st_size
        peak = peak_rss_mb()
        # `teamloc simulate` without --quiet prints the summary: measured, but on its own.
        sampler.enter("summary")
        summary_metrics(rec)
        peak_summary = peak_rss_mb()
        sampler.enter("checks")
        bad = non_finite(rec)
        rows = {k: len(v) for k, v in rec.streams.items() if len(v)}
        nbytes = rec.nbytes
        del world
    phases = sampler.stop()
    return {
        "case": name,
        "duration": duration,
        "robots": [n_ground, n_air],
        "rss_start": rss_start,
        "rss_imports": rss_imports,
        "rss_jit": rss_jit,
        "rss_warm": rss_warm,
        "peak": peak,
        "peak_summary": peak_summary,
        "phases": phases,
        "nbytes": nbytes,
        "npz": npz,
        "rrd": size_rrd,
        "ticks": rec.n_ticks,
        "rows": rows,
        "non_finite": bad,
        "times": times,
    }


# --- the parent: a subprocess per case, the report ----------------------------------------------
def spawn(name: str, duration: float) -> dict:
    cmd = [sys.executable, __file__, "--case", name, "--duration", str(duration)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.stderr.write(done.stderr)
        raise SystemExit(f"case {name} failed (exit {done.returncode})")
    return json.loads(done.stdout.strip().splitlines()[-1])


def report(r: dict, judge_ratio: bool = True) -> bool:
    """Print a case's figures; whether its targets pass (the ratio's only if
    ``judge_ratio``: the fixed costs of a short run dwarf its recording)."""
    mb = r["nbytes"] / 1e6
    grow_warm, grow_imports = r["peak"] - r["rss_warm"], r["peak"] - r["rss_imports"]
    ratio, ratio_imports = grow_warm / mb, grow_imports / mb
    g, a = r["robots"]
    team = f"{g} e-pucks" + (f" + {a} quadrotors" if a else "")
    log = "with the rerun log" if r["rrd"] else "without the rerun log"
    print(f"[{r['case']}] {r['duration']:g} s, {team}, {log}: {r['ticks']} ticks")
    log = f", log {r['times']['rerun log']:.1f} s" if r["rrd"] else ""
    rows = ", ".join(f"{k} {v}" for k, v in r["rows"].items())
    print(f"  rows: {rows}; run {r['times']['run']:.0f} s{log}")
    print(
        f"  recording {mb:.1f} MB in memory, recording.npz {r['npz'] / 1e6:.1f} MB"
        + (f", run.rrd {r['rrd'] / 1e6:.1f} MB" if r["rrd"] else "")
    )
    print(
        f"  RSS: after imports {r['rss_imports']:.0f} MB, numba's JIT started "
        f"{r['rss_jit']:.0f} MB, after warm-up {r['rss_warm']:.0f} MB, "
        f"peak {r['peak']:.0f} MB (run, save{', log' if r['rrd'] else ''}); with the summary "
        f"after them {r['peak_summary']:.0f} MB"
    )
    print("  phase peaks: " + ", ".join(f"{k} {v:.0f} MB" for k, v in r["phases"].items()))
    grow_jit = r["peak"] - r["rss_jit"]
    growth = (
        f"growth above the imports {grow_imports:.0f} MB = {ratio_imports:.2f}x the recording; "
        f"above the imports and numba's JIT start ({r['rss_jit'] - r['rss_imports']:.0f} MB) "
        f"{grow_jit / mb:.2f}x; above the 1 s warm-up {grow_warm:.0f} MB = {ratio:.2f}x"
    )
    ok = True
    if r["rrd"]:
        # Judged as the target words it: peak RSS minus the RSS after the imports.
        passed = ratio_imports <= TARGET_RATIO
        ok &= passed or not judge_ratio
        verdict = ("PASS" if passed else "FAIL") if judge_ratio else "not judged (--quick)"
        print(f"  {growth}; target <= {TARGET_RATIO:g}x above the imports: {verdict}")
    else:
        print(f"  {growth}; no target without the log")
    finite = not r["non_finite"]
    ok &= finite
    print(
        "  no NaN/inf in truth, times or any stream: "
        + ("PASS" if finite else "FAIL (" + ", ".join(r["non_finite"]) + ")")
    )
    return ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    ap.add_argument("--only", choices=list(CASES), nargs="*")
    ap.add_argument("--case", choices=list(CASES), help=argparse.SUPPRESS)  # the child
    ap.add_argument("--duration", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        print(json.dumps(run_case(args.case, args.duration)))
        return
    ok = True
    for name in args.only or list(CASES):
        duration = CASES[name][3 if args.quick else 2]
        ok &= report(spawn(name, duration), judge_ratio=not args.quick)
        sys.stdout.flush()
    print("all targets: " + ("PASS" if ok else "FAIL"))
    raise SystemExit(0 if ok else 1)


if __name__ == "__main__":
    main()
