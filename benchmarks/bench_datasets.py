"""Benchmark: load an MRCLAM dataset (default: dataset 6 from its archive) into a Recording.

Prints the wall time (best of ``--repeat`` untraced runs; target < 10 s), the peak memory
allocated during one traced run (tracemalloc; target < 1 GB) and the process's peak
resident set size (``ru_maxrss``, which includes the interpreter and numpy).

    .venv/bin/python benchmarks/bench_datasets.py [PATH] [--tick 0.2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

from teamloc.sim.datasets import find_dataset, load_mrclam, mrclam_recording, read_mrclam

DEFAULT = "MRCLAM_Dataset6"  # found through TEAMLOC_DATA (see teamloc.sim.datasets.find_dataset)
TIME_TARGET_S = 10.0
MEMORY_TARGET_B = 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", nargs="?", default=DEFAULT, help="dataset path or name")
    parser.add_argument("--tick", type=float, default=0.2, help="tick window [s]")
    parser.add_argument("--repeat", type=int, default=3, help="untraced timing runs")
    args = parser.parse_args()
    args.path = find_dataset(args.path)

    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        data = read_mrclam(args.path)
        t1 = time.perf_counter()
        rec = mrclam_recording(data, tick=args.tick)
        t2 = time.perf_counter()
        times.append((t2 - t0, t1 - t0, t2 - t1))
    total, read, build = min(times)

    tracemalloc.start()
    load_mrclam(args.path, tick=args.tick)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux

    s = rec.summary()
    print(f"source            {args.path.name} (tick {args.tick} s)")
    print(f"recording         {s['ticks']} ticks x {rec.n_robots} robots, {s['duration_s']:.1f} s")
    print(f"streams           {s['bearings']} robot sightings, {s['landmark_bearings']} landmark")
    print(f"                  sightings, {rec.meta['spurious']['total']} spurious dropped")
    print(
        f"load time         {total:.3f} s best of {args.repeat} (read+parse {read:.3f} s, "
        f"recording {build:.3f} s); target < {TIME_TARGET_S:.0f} s: "
        f"{'OK' if total < TIME_TARGET_S else 'MISSED'}"
    )
    print(
        f"peak traced mem   {peak / 1e6:.1f} MB; target < {MEMORY_TARGET_B / 1e9:.0f} GB: "
        f"{'OK' if peak < MEMORY_TARGET_B else 'MISSED'}"
    )
    print(f"peak RSS          {maxrss / 1e6:.1f} MB (whole process, interpreter included)")
    print(f"recording size    {s['memory_MB']:.2f} MB of arrays")


if __name__ == "__main__":
    main()
