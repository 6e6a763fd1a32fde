"""Benchmark: the fuzz suite (tests/fuzz) with Hypothesis's ``bench`` profile.

Runs ``pytest tests/fuzz`` in a subprocess with ``HYPOTHESIS_PROFILE=bench`` (400 examples per
test, three or more tests per boundary, random: a fresh seed each run unless ``--seed``) and
prints, per input boundary, what that run measured:

* ``generated``: cases generated and run;
* ``returned``: cases that loaded or solved; ``documented``: cases that raised the boundary's
  documented error (by type);
* ``tracebacks``: cases that raised anything else; ``hangs``: cases past the watchdog;
  ``warned``: cases that emitted a RuntimeWarning (allowed for
  estimators, a failure for the file loaders);
* ``slowest``: the slowest single case [s];

then every failing test with its first error line. Target: >= 1000 generated cases per
boundary, 0 tracebacks, 0 hangs. Exit status 1 when a test failed or a target is missed.

    .venv/bin/python benchmarks/bench_fuzz.py [--seed N] [-k EXPR]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_CASES = 1000


def _failures(junit: Path) -> list[tuple[str, str]]:
    """(test id, first line of the error) of each failed or erroring test."""
    out = []
    for case in ET.parse(junit).getroot().iter("testcase"):
        for bad in (*case.findall("failure"), *case.findall("error")):
            text = (bad.get("message") or bad.text or "").strip().splitlines()
            out.append((f"{case.get('classname')}::{case.get('name')}", (text or ["?"])[0][:200]))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=None, help="Hypothesis seed (default: random)")
    parser.add_argument("-k", default=None, help="only the fuzz tests matching this expression")
    args = parser.parse_args()
    seed = random.randrange(2**32) if args.seed is None else args.seed

    with tempfile.TemporaryDirectory() as tmp:
        stats_path, junit = Path(tmp) / "stats.json", Path(tmp) / "junit.xml"
        env = dict(os.environ, HYPOTHESIS_PROFILE="bench", TEAMLOC_FUZZ_STATS=str(stats_path))
        cmd = [sys.executable, "-m", "pytest", "tests/fuzz", "-q", "-p", "no:cacheprovider"]
        cmd += [f"--hypothesis-seed={seed}", f"--junitxml={junit}"]
        cmd += ["-k", args.k] if args.k else []
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if not stats_path.exists() or not junit.exists():
            print(proc.stdout[-3000:], proc.stderr[-3000:], sep="\n")
            print("the fuzz suite did not run")
            return 1
        stats = json.loads(stats_path.read_text())
        failures = _failures(junit)

    print(f"fuzz suite, profile 'bench', seed {seed}: {wall:.0f} s, pytest exit {proc.returncode}")
    head = f"{'boundary':<30}{'generated':>10}{'returned':>10}{'documented':>11}"
    head += f"{'tracebacks':>11}{'hangs':>6}{'warned':>7}{'slowest':>9}"
    print(head)
    missed = []
    for name, s in sorted(stats.items()):
        generated = s["cases"]
        if generated < TARGET_CASES:
            missed.append(name)
        print(
            f"{name:<30}{generated:>10}{s['returned']:>10}{s['documented']:>11}"
            f"{s['undocumented']:>11}{s['hangs']:>6}{s['warned']:>7}"
            f"{s['slowest_s']:>8.3f}s"
        )
    documented = {}
    for s in stats.values():
        for kind, count in s["errors"].items():
            documented[kind] = documented.get(kind, 0) + count
    print("errors by type (documented and not):", dict(sorted(documented.items())))
    total = sum(s["cases"] for s in stats.values())
    tracebacks = sum(s["undocumented"] for s in stats.values())
    hangs = sum(s["hangs"] for s in stats.values())
    print(f"total: {total} cases, {tracebacks} tracebacks, {hangs} hangs")
    if missed:
        print(f"MISSED: fewer than {TARGET_CASES} cases for {', '.join(missed)}")
    for test, line in failures:
        print(f"FAILED {test}: {line}")
    print("OK" if not failures and not missed and proc.returncode == 0 else "NOT OK")
    return 0 if not failures and not missed and proc.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
