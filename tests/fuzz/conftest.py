"""Property-based fuzzing of the input boundaries (Hypothesis).

Every fuzz test feeds generated inputs to one boundary through the ``fuzz`` fixture, which
states the one property they share: the call returns, or raises one of the boundary's
documented exception types with a one-line message - never another exception (TypeError,
IndexError, KeyError, LinAlgError, ...), and never runs past :data:`HANG_S` seconds.

Profiles, picked by the ``HYPOTHESIS_PROFILE`` environment variable:

* ``ci`` (default): ``EXAMPLES_CI`` examples per test, derandomized (the same cases on every
  run, so CI cannot turn red by luck), no example database (nothing written into the repo);
* ``bench``: ``EXAMPLES_BENCH`` examples per test, random (``benchmarks/bench_fuzz.py``).

Every boundary has at least three tests, so a boundary gets a few hundred cases in CI and
more than 1000 in the bench profile. With ``TEAMLOC_FUZZ_STATS=<file>`` the session writes
each boundary's counts (cases, returned, documented errors, undocumented errors, hangs,
slowest case) to that JSON file.
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time
import warnings
from collections import defaultdict
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis.configuration import set_hypothesis_home_dir

EXAMPLES_CI = 100
EXAMPLES_BENCH = 400
# Per-example deadline (Hypothesis times the whole example, file writing included). The
# slowest cases benchmarks/bench_fuzz.py measured on a shared 2-core machine: 1.3 s (a
# localize_team run), 0.6 s (1000 pillars placed), typically a few ms; 5 s leaves a busy CI
# runner 4x while the blow-ups fixed here (20-80 s scenario placements, endless solves) still
# fail it. The numba kernels are compiled before the cases run (see test_estimators_fuzz).
DEADLINE_MS = 5000
# A case that runs this long is a hang: the watchdog interrupts it (the deadline can only
# judge an example once it has returned).
HANG_S = 30.0

_COMMON = {
    "deadline": DEADLINE_MS,
    "database": None,  # never write .hypothesis/ into the repository
    "print_blob": False,
    # Generated arrays and files are large by design, and some strategies filter.
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
}
# Hypothesis keeps caches (unicode tables, constants) in ./.hypothesis even without an example
# database: keep them out of the repository too.
set_hypothesis_home_dir(os.path.join(tempfile.gettempdir(), "teamloc-hypothesis"))
settings.register_profile("ci", max_examples=EXAMPLES_CI, derandomize=True, **_COMMON)
settings.register_profile("bench", max_examples=EXAMPLES_BENCH, derandomize=False, **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


class Hang(AssertionError):
    """A case that ran past :data:`HANG_S` (an ``Exception``, so that Hypothesis reports it as
    a failing example like any other)."""


@contextmanager
def _watchdog(seconds: float):
    """Raise :class:`Hang` in the main thread after ``seconds`` (SIGALRM; pytest runs tests in
    the main thread)."""

    def fire(signum, frame):
        raise Hang(f"the case ran longer than {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


class Fuzz:
    """Runs one generated case against a boundary, checks the property and keeps counts."""

    def __init__(self) -> None:
        self.stats: dict[str, dict[str, Any]] = defaultdict(
            lambda: {
                "cases": 0,
                "returned": 0,
                "documented": 0,
                "undocumented": 0,
                "hangs": 0,
                "warned": 0,
                "errors": defaultdict(int),
                "slowest_s": 0.0,
            }
        )

    def __call__(
        self,
        boundary: str,
        call: Callable[[], Any],
        documented: tuple[type[BaseException], ...] = (ValueError,),
        *,
        quiet: bool = False,
    ) -> BaseException | Any:
        """``call()``; returns its result, or the documented exception it raised.

        With ``quiet`` the call must also emit no ``RuntimeWarning`` (numpy's "overflow" or
        "invalid value encountered in cast"): a file loader validates its input before it
        computes, so such a warning means a value slipped through as garbage. Elsewhere the
        cases with warnings are only counted.

        Raises
        ------
        AssertionError
            The call raised an undocumented exception (chained), a documented one whose
            message is empty or spans several lines, hung (:class:`Hang`), or warned when
            ``quiet``.
        """
        s = self.stats[boundary]
        s["cases"] += 1
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught, _watchdog(HANG_S):
                warnings.simplefilter("always")
                result = call()
        except Hang:
            s["hangs"] += 1
            raise
        except documented as exc:
            if not _leaked(exc, documented):
                result = exc
            else:
                s["undocumented"] += 1
                s["errors"][type(exc).__name__] += 1
                raise AssertionError(f"{boundary}: leaked {type(exc).__name__}: {exc}") from exc
        except Exception as exc:
            s["undocumented"] += 1
            s["errors"][type(exc).__name__] += 1
            raise AssertionError(
                f"{boundary}: undocumented {type(exc).__name__}: {exc}"[:2000]
            ) from exc
        finally:
            s["slowest_s"] = max(s["slowest_s"], time.perf_counter() - t0)
        runtime = [w for w in caught if issubclass(w.category, RuntimeWarning)]
        s["warned"] += bool(runtime)
        if quiet and runtime:
            w = runtime[0]
            raise AssertionError(f"{boundary}: {w.message} ({w.filename}:{w.lineno})")
        if isinstance(result, documented):
            s["documented"] += 1
            s["errors"][type(result).__name__] += 1
            message = str(result)
            assert message and "\n" not in message, f"not a one-line message: {message!r}"
        else:
            s["returned"] += 1
        return result


def _leaked(exc: BaseException, documented: tuple[type[BaseException], ...]) -> bool:
    """A numpy LinAlgError is a ValueError subclass, but one that escaped from a solver deep
    inside, not a check of the input: undocumented unless the boundary lists it."""
    return isinstance(exc, np.linalg.LinAlgError) and np.linalg.LinAlgError not in documented


_FUZZ = Fuzz()


@pytest.fixture(scope="session")
def fuzz() -> Fuzz:
    """The session's :class:`Fuzz` (session-scoped: Hypothesis reruns the test body, not the
    fixture, for each example)."""
    return _FUZZ


def pytest_sessionfinish(session, exitstatus) -> None:
    path = os.environ.get("TEAMLOC_FUZZ_STATS")
    if path and _FUZZ.stats:
        with open(path, "w") as fh:
            json.dump(_FUZZ.stats, fh, indent=1, sort_keys=True)
