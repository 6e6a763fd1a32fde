"""Sweep runner throughput: local pool with 1 and 2 workers, and Ray with 2 CPUs.

Targets (issue 8), on a 100-trial sweep of Kennedy Table I:

* 2 local workers at least 1.7x as fast as 1 worker;
* the Ray engine with 2 CPUs at most 15 % slower than the 2-worker local pool, Ray's start-up
  excluded (it is started once, before the timed runs, and reused by the runner);
* identical results from all three.

The engines run interleaved, ``--repeats`` times, each into a fresh folder, so load from other
processes on shared cores hits them alike; the figures are medians over the repeats, and the
ratios are those of the medians of this one run. Each repeat also measures what the machine
gives at that moment: a pure-Python CPU loop in 1 process vs split over 2 forked processes;
the runner's speed-up cannot beat that one.

    .venv/bin/python benchmarks/bench_runner.py [--repeats 5]
"""

from __future__ import annotations

import os

# Like for like: one BLAS thread in this process too (1 worker runs here), as the runner gives
# each pool worker and Ray each of its workers. Must precede numpy's import.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import multiprocessing  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from teamloc.experiments import registry, runner  # noqa: E402

# 4 visibility models x 1 noise level x 25 trials = 100 trials of Kennedy Table I.
SETS = ["visibility=1.5,3,walls,pillars", "noise=U1"]
TRIALS = 25


def timed_run(exp: registry.Experiment, out: Path, engine: str, workers: int) -> float:
    start = time.perf_counter()
    summary = runner.run(
        exp, out, trials=TRIALS, sets=SETS, workers=workers, engine=engine, progress=False
    )
    elapsed = time.perf_counter() - start
    assert summary.computed == summary.total == 100 and summary.errors == 0, summary
    return elapsed


def _burn(n: int) -> int:
    total = 0
    for i in range(n):
        total += i
    return total


def machine_speedup(n: int = 4_000_000) -> float:
    """Wall time of a CPU loop in this process over the same work split in 2 processes."""
    start = time.perf_counter()
    _burn(n)
    serial = time.perf_counter() - start
    ctx = multiprocessing.get_context("fork")
    start = time.perf_counter()
    procs = [ctx.Process(target=_burn, args=(n // 2,)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    return serial / (time.perf_counter() - start)


def comparable(out: Path) -> list[dict]:
    """Records without their timings."""
    return [{k: v for k, v in r.items() if k != "duration_s"} for r in runner.load_records(out)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--no-ray", action="store_true", help="local pool only")
    args = parser.parse_args()

    exp = registry.get("kennedy_table1")
    configs = [("local", 1), ("local", 2)] + ([] if args.no_ray else [("ray", 2)])
    if not args.no_ray:
        import ray

        start = time.perf_counter()
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        print(f"Ray start-up (num_cpus=2): {time.perf_counter() - start:.2f} s (not timed below)")
        # One untimed sweep, so Ray's worker processes exist and have imported the trial.
        with tempfile.TemporaryDirectory(prefix="bench_runner_") as tmp:
            timed_run(exp, Path(tmp) / "warm", "ray", 2)

    times: dict[tuple[str, int], list[float]] = {c: [] for c in configs}
    machine: list[float] = []
    with tempfile.TemporaryDirectory(prefix="bench_runner_") as tmp:
        reference = None
        for rep in range(args.repeats):
            machine.append(machine_speedup())
            for engine, workers in configs:
                out = Path(tmp) / f"{engine}{workers}_{rep}"
                times[engine, workers].append(timed_run(exp, out, engine, workers))
                records = comparable(out)
                reference = reference or records
                assert records == reference, f"{engine} x{workers} gave different results"

    med = {c: statistics.median(t) for c, t in times.items()}
    print(f"kennedy_table1, 100 trials (--set {' --set '.join(SETS)} --trials {TRIALS}),")
    print(f"median of {args.repeats} interleaved repeats:")
    for (engine, workers), t in times.items():
        spread = ", ".join(f"{x:.2f}" for x in t)
        print(f"  {engine:<5} x{workers}: {med[engine, workers]:.2f} s  ({spread})")
    speedup = med["local", 1] / med["local", 2]
    print(f"local 2 workers vs 1: {speedup:.2f}x  (target >= 1.70x: {_verdict(speedup >= 1.7)})")
    print(
        f"  the machine meanwhile, CPU loop in 2 processes vs 1: "
        f"{statistics.median(machine):.2f}x  ({', '.join(f'{x:.2f}' for x in machine)})"
    )
    if not args.no_ray:
        slower = med["ray", 2] / med["local", 2] - 1
        print(
            f"ray 2 CPUs vs local 2 workers: {100 * slower:+.1f} %  "
            f"(target <= +15 %: {_verdict(slower <= 0.15)})"
        )
    print(f"identical results across engines and worker counts: {_verdict(True)}")


def _verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


if __name__ == "__main__":
    main()
