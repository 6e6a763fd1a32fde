"""Run an experiment's sweep on a local process pool or on Ray, streaming results to a folder.

Every trial is seeded by :func:`~teamloc.experiments.registry.trial_seed` from (experiment,
grid point, trial index) only, so a sweep gives the same rows whatever the engine, the number
of workers and the order in which trials finish.

A run folder ``DIR`` holds

``manifest.json``
    What runs there: ``experiment``, the effective ``grid`` and ``fixed`` parameters (after
    ``--set`` overrides), ``trials`` per grid point and the ``overrides`` as given. A run into a
    folder that already has a manifest must match it, and then resumes; ``report`` reads it.
``results.jsonl``
    JSON Lines, one object per finished trial, appended as trials finish (in any order)::

        {"point": {...}, "trial": 3, "seed": 1234, "status": "ok", "duration_s": 0.012,
         "row": {...}}
        {"point": {...}, "trial": 4, "seed": 5678, "status": "error", "duration_s": 0.003,
         "error": "ValueError: ...", "traceback": "..."}

    ``point`` holds every parameter of the trial (grid and fixed). Non-finite floats are
    written as the bare tokens ``NaN``/``Infinity`` (as Python's :mod:`json` reads them). A
    trial's record is its identity (``point``, ``trial``): a resumed run skips those present,
    error records included, and drops a partially written last line left by a killed run.
``report.md``, ``results.csv`` and the experiment's own tables and plots
    Written by :func:`teamloc.experiments.reporting.write_report`
    (``teamloc experiment report DIR``).

Only this process holds ``results.jsonl``'s lock: forked pool workers close their copy of it
at once, and die with this process (``PR_SET_PDEATHSIG`` on Linux, a watchdog thread
elsewhere), so a run killed with ``kill -9`` can be resumed at once. SIGTERM stops a run as
Ctrl-C does (:class:`Terminated`).

This module imports only the standard library at load time; tqdm, Ray and the experiments'
dependencies are imported where they are used, so pool workers stay light.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from teamloc.experiments.registry import Experiment, Row, trial_seed

MANIFEST = "manifest.json"
RESULTS = "results.jsonl"
REPORT = "report.md"
RESULTS_CSV = "results.csv"
ENGINES = ("local", "ray")
RAY_INSTALL_HINT = 'the Ray engine needs Ray: pip install "teamloc[distributed]"'

# Keep a few trials queued per worker so workers never idle, without materialising a whole
# (possibly huge) sweep as futures at once.
_QUEUED_PER_WORKER = 4
# Lines of a failing trial's traceback kept in its record (the innermost frames matter).
_TRACEBACK_LINES = 30


class RunError(Exception):
    """A user-facing problem (bad override, mismatched run folder, missing Ray...)."""


class ManifestError(RunError, ValueError):
    """A run folder's ``manifest.json`` that is not valid JSON or not shaped as one."""


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when SIGTERM arrives during :func:`run`.

    A subclass of KeyboardInterrupt, so that ``kill PID`` stops a run exactly as Ctrl-C does:
    workers stopped, finished trials kept, the folder resumable.
    """


class WorkerDiedError(RuntimeError):
    """Recorded for a trial whose worker process died under it (crash, out of memory, kill)."""


# ---------------------------------------------------------------------------------------------
# What to run: the effective grid after overrides, and the trials it expands to.


@dataclass(frozen=True)
class Task:
    """One trial.

    Attributes
    ----------
    point : dict
        All its parameters (grid and fixed).
    trial : int
        Its index at that grid point.
    seed : int
        Its seed (:func:`~teamloc.experiments.registry.trial_seed`).
    """

    point: dict[str, Any]
    trial: int
    seed: int

    @property
    def key(self) -> str:
        """The trial's identity in ``results.jsonl`` (its point and index, as JSON).

        Returns
        -------
        str
            The key.

        Examples
        --------
        >>> Task({"a": 1}, 2, 99).key
        '[{"a": 1}, 2]'
        """
        return _record_key(self.point, self.trial)


@dataclass(frozen=True)
class Sweep:
    """An experiment with its grid, fixed parameters and trial count as this run uses them.

    Attributes
    ----------
    experiment : Experiment
        The declared experiment.
    grid, fixed : dict
        The effective grid and fixed parameters (after ``--set``).
    trials : int
        Trials per grid point.
    overrides : list of str
        The ``--set`` arguments as given.
    """

    experiment: Experiment
    grid: dict[str, list[Any]]
    fixed: dict[str, Any]
    trials: int
    overrides: list[str]

    def tasks(self) -> list[Task]:
        """Every trial in a deterministic order: grid points (as the grid lists), then index.

        Returns
        -------
        list of Task
            The sweep's trials.

        Examples
        --------
        >>> from teamloc.experiments.registry import get
        >>> len(make_sweep(get("kennedy_fig5")).tasks())
        3
        """
        exp = dataclasses.replace(self.experiment, grid=self.grid, fixed=self.fixed)
        return [
            Task(point, k, trial_seed(exp.name, point, k))
            for point in exp.points()
            for k in range(self.trials)
        ]

    def manifest(self) -> dict[str, Any]:
        """What ``manifest.json`` holds for this sweep (as it reads back from JSON).

        Returns
        -------
        dict
            ``experiment``, ``grid``, ``fixed``, ``trials``, ``overrides``.

        Examples
        --------
        >>> from teamloc.experiments.registry import get
        >>> make_sweep(get("kennedy_fig5"), trials=2).manifest()["trials"]
        2
        """
        return _json_roundtrip(
            {
                "experiment": self.experiment.name,
                "grid": self.grid,
                "fixed": self.fixed,
                "trials": self.trials,
                "overrides": self.overrides,
            }
        )


def make_sweep(exp: Experiment, trials: int | None = None, sets: Sequence[str] = ()) -> Sweep:
    """Apply ``--trials`` and ``--set key=value`` overrides to an experiment's declaration.

    Parameters
    ----------
    exp : Experiment
        The experiment.
    trials : int, optional
        Trials per grid point (default the experiment's).
    sets : sequence of str
        ``key=value`` overrides: a grid parameter takes a comma-separated list, a fixed one a
        value; values are parsed to the declared values' types.

    Returns
    -------
    Sweep
        The effective sweep.

    Raises
    ------
    RunError
        On ``trials < 1``, a malformed or repeated override, an unknown parameter or a value
        of the wrong type (each naming the parameter).

    Examples
    --------
    >>> from teamloc.experiments.registry import get
    >>> make_sweep(get("kennedy_table1"), sets=["noise=U1,N0.1"]).grid["noise"]
    ['U1', 'N0.1']
    """
    n = exp.trials if trials is None else trials
    if n < 1:
        raise RunError(f"--trials must be at least 1 (got {n})")
    grid = {k: list(v) for k, v in exp.grid.items()}
    fixed = dict(exp.fixed)
    seen: set[str] = set()
    for item in sets:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise RunError(f"--set {item!r}: expected key=value")
        if key in seen:
            raise RunError(f"--set {key}: given more than once")
        seen.add(key)
        if key in grid:
            grid[key] = _parse_list(key, text, exp.grid[key])
        elif key in fixed:
            fixed[key] = _parse_fixed(key, text, exp.fixed[key])
        else:
            known = [f"{k} (grid)" for k in exp.grid] + [f"{k} (fixed)" for k in exp.fixed]
            raise RunError(
                f"--set {key}: unknown parameter of experiment {exp.name!r}; "
                f"its parameters: {', '.join(known) or 'none'}"
            )
    return Sweep(exp, grid, fixed, n, list(sets))


def _parse_list(key: str, text: str, like: Sequence[Any]) -> list[Any]:
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(t == "" for t in items):
        raise RunError(f"--set {key}={text}: expected one value or a comma-separated list")
    return [_parse_value(key, t, like) for t in items]


def _parse_fixed(key: str, text: str, current: Any) -> Any:
    if isinstance(current, list | tuple):
        return type(current)(_parse_list(key, text, current))
    if "," in text and not isinstance(current, str):
        raise RunError(
            f"--set {key}={text}: {key!r} is a fixed parameter and takes one value, not a list"
        )
    return _parse_value(key, text.strip(), [current])


def _parse_value(key: str, text: str, like: Sequence[Any]) -> Any:
    """Parse ``text`` to the type of the existing values ``like`` (bool, int, float, str, None).

    A value equal to an existing one is that very object (``0`` stays ``0`` in a grid of
    ``[0, 0.5]``), so its seeds, which hash the value's repr, match the declared sweep.
    """
    types = {type(v) for v in like}
    parsed: Any = _NO_VALUE
    if type(None) in types and text.lower() in ("none", "null"):
        parsed = None
    for kind in (bool, int, float, str):
        if parsed is not _NO_VALUE:
            break
        # An int parameter accepts only ints; a float one (or a mix) accepts ints too.
        if kind in types or (kind is float and int in types and float in types):
            parsed = _PARSERS[kind](text)
    if parsed is _NO_VALUE:
        names = " or ".join(sorted(t.__name__ for t in types - {type(None)})) or "None"
        example = ", ".join(repr(v) for v in list(like)[:3])
        raise RunError(f"--set {key}={text}: expected {names} (like {example})")
    for v in like:
        if type(v) is type(parsed) and v == parsed:
            return v
    return parsed


_NO_VALUE = object()


def _parse_bool(text: str) -> Any:
    words = {"true": True, "yes": True, "on": True, "1": True}
    words |= {"false": False, "no": False, "off": False, "0": False}
    return words.get(text.lower(), _NO_VALUE)


def _parse_number(kind: type) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            return kind(text)
        except ValueError:
            return _NO_VALUE

    return parse


_PARSERS: dict[type, Callable[[str], Any]] = {
    bool: _parse_bool,
    int: _parse_number(int),
    float: _parse_number(float),
    str: str,
}


# ---------------------------------------------------------------------------------------------
# One trial, wherever it runs: returns its record as a JSON line.


def execute(trial: Callable[..., Row], task: Task) -> tuple[str, str]:
    """Run one trial; an exception becomes an error record.

    Parameters
    ----------
    trial : callable
        The experiment's trial.
    task : Task
        What to run.

    Returns
    -------
    tuple of str
        ``(status, JSON line)``: ``"ok"`` or ``"error"``, and the record.

    Examples
    --------
    >>> execute(lambda seed, k: {"k": k}, Task({"k": 2}, 0, 7))[0]
    'ok'
    """
    record: dict[str, Any] = {"point": task.point, "trial": task.trial, "seed": task.seed}
    start = time.perf_counter()
    try:
        row = trial(task.seed, **task.point)
        if not isinstance(row, dict):
            raise TypeError(f"trial returned {type(row).__name__}, expected a dict (a row)")
        line = _dumps({**record, "status": "ok", "duration_s": _elapsed(start), "row": row})
        return "ok", line
    except Exception as exc:  # a failing trial is data; the sweep goes on
        return "error", error_line(task, exc, _elapsed(start))


def error_line(task: Task, exc: BaseException, duration: float | None) -> str:
    """The record of a failed trial: error text and the last lines of its traceback.

    Parameters
    ----------
    task : Task
        The trial.
    exc : BaseException
        What it raised.
    duration : float or None
        Its run time [s] (None when unknown).

    Returns
    -------
    str
        The JSON line.

    Examples
    --------
    >>> '"status": "error"' in error_line(Task({}, 0, 1), ValueError("x"), None)
    True
    """
    tb = "".join(traceback.format_exception(exc)).rstrip().splitlines()
    return _dumps(
        {
            "point": task.point,
            "trial": task.trial,
            "seed": task.seed,
            "status": "error",
            "duration_s": duration,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": "\n".join(tb[-_TRACEBACK_LINES:]),
        }
    )


def _elapsed(start: float) -> float:
    return round(time.perf_counter() - start, 6)


def _dumps(record: dict[str, Any]) -> str:
    try:
        return json.dumps(record, default=_to_json)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"trial row is not JSON-serialisable: {exc}") from exc


def _to_json(value: Any) -> Any:
    # numpy scalars and arrays (without importing numpy here), paths and the like.
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"{type(value).__name__} value {value!r}")


def _record_key(point: dict[str, Any], trial: int) -> str:
    return json.dumps([point, trial], sort_keys=True, default=_to_json)


def _json_roundtrip(value: Any) -> Any:
    """The value as it reads back from JSON (tuples become lists), for comparisons."""
    return json.loads(json.dumps(value, default=_to_json))


# ---------------------------------------------------------------------------------------------
# Engines: each yields (status, line) as trials finish.


def _run_local(
    trial: Callable[..., Row], tasks: Sequence[Task], workers: int
) -> Iterator[tuple[str, str]]:
    if workers == 1:  # in this process: no pickling, easy to debug
        for task in tasks:
            yield execute(trial, task)
        return
    # fork on Linux: workers start in milliseconds and already hold the experiment's modules
    # (test or notebook experiments too); elsewhere spawn, which needs importable trials.
    ctx = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    todo = iter(tasks)
    while True:
        pool = _pool(ctx, workers, trial)
        try:
            crashed = yield from _drain_pool(pool, todo, workers)
        except BaseException:  # interrupted, or the consumer stopped: don't wait for trials
            _stop_pool(pool)
            raise
        if not crashed:
            pool.shutdown(wait=False)  # all done; idle workers exit on their own
            return
        # Waiting ends the pool's manager thread, so the next forks happen without it.
        pool.shutdown(wait=True)
        # A worker died (segfault, out of memory, killed): the pool is gone and every trial in
        # flight failed with it. Rerun each alone, so only the trial that kills its worker is
        # recorded as an error, then carry on with a fresh pool.
        for task in crashed:
            yield _run_alone(ctx, trial, task)


def _pool(
    ctx: multiprocessing.context.BaseContext, workers: int, trial: Callable[..., Row]
) -> ProcessPoolExecutor:
    # The trial goes to each worker once, at its start (inherited as is under fork, so lambdas
    # and closures work too), not pickled with every task. The BLAS libraries are looked up
    # here, once, rather than in every worker.
    return ProcessPoolExecutor(
        workers,
        mp_context=ctx,
        initializer=_start_worker,
        initargs=(trial, _native_libs(), os.getpid()),
    )


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued trials and kill the workers now.

    Their running trials would be dropped anyway, and without the kill the interpreter's exit
    waits for each of them to end: a SIGTERM, or a SIGINT sent with ``kill``, reaches only
    this process, not the workers as a terminal's Ctrl-C does.
    """
    # The pool has no public way to reach its workers before Python 3.14 (kill_workers), and
    # shutdown() drops its list of them.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.kill()


_worker_trial: Callable[..., Row] | None = None


def _start_worker(trial: Callable[..., Row], native_libs: list[str], parent: int) -> None:
    global _worker_trial
    _worker_trial = trial
    _die_with_parent(parent)
    # The parent handles both signals for the whole run and kills the workers (_stop_pool); a
    # worker only needs to stay quiet meanwhile. Forked workers inherit the parent's SIGTERM
    # handler (Terminated), which must not run here; SIGINT (a terminal's Ctrl-C reaches the
    # whole process group) gets a no-op Python handler rather than SIG_IGN, which programs a
    # trial starts would inherit.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, _ignore_signal)
    _one_native_thread(native_libs)


def _ignore_signal(signum: int, frame: Any) -> None:
    pass


# prctl(2) option: the signal this process gets when its parent dies (linux/prctl.h).
_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent: int) -> None:
    """End this pool worker when the run's process ``parent`` dies, even by ``kill -9``.

    An orphaned worker would go on computing trials nobody records, keep the run's stdout and
    stderr open (a ``| tee`` never ends) and block the resume. On Linux the kernel sends
    SIGKILL (nothing in a worker needs cleaning up: results go through the parent); elsewhere,
    or if prctl fails, a daemon thread watches for the parent to go.
    """
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
            # The parent may have died between the fork and the prctl call.
            if os.getppid() != parent:
                os._exit(1)
            return
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    """Exit once the parent is gone: this process is reparented (POSIX), or the parent's
    sentinel, a pipe or process handle multiprocessing gives each child, says it ended
    (also on Windows, where a process is never reparented)."""
    process = multiprocessing.parent_process()
    while os.getppid() == parent and (process is None or process.is_alive()):
        if process is None:
            time.sleep(1.0)
        else:
            process.join(timeout=1.0)  # wakes as soon as the sentinel says it ended
    os._exit(1)


# Thread-count setters of the BLAS/OpenMP builds that numpy and scipy wheels ship.
_THREAD_SETTERS = (
    "scipy_openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "openblas_set_num_threads",
    "MKL_Set_Num_Threads",
    "omp_set_num_threads",
)


def _native_libs() -> list[str]:
    """Loaded BLAS/OpenMP libraries of this process (from /proc/self/maps; Linux only)."""
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if ".so" in line}
    except OSError:
        return []
    names = ("blas", "mkl", "omp")
    return sorted(
        p
        for p in paths
        if os.path.basename(p).lower().startswith("lib")
        and any(s in os.path.basename(p).lower() for s in names)
    )


def _one_native_thread(libs: list[str]) -> None:
    """One BLAS/OpenMP thread per pool worker: the workers already fill the CPUs, and
    OpenBLAS threads that spin beside them made 2 workers slower than 1 (measured here).

    Under fork the libraries are already loaded, so environment variables come too late for
    them: call their setters. The variables still cover libraries a trial loads later and
    spawned workers. Ray does the same for its workers.
    """
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    if not libs:
        return
    import ctypes

    for path in libs:
        lib = ctypes.CDLL(path)  # already loaded: this only gets a handle
        for setter in _THREAD_SETTERS:
            if hasattr(lib, setter):
                getattr(lib, setter)(1)


def _execute_in_worker(task: Task) -> tuple[str, str]:
    assert _worker_trial is not None, "pool worker started without its trial"
    return execute(_worker_trial, task)


def _drain_pool(
    pool: ProcessPoolExecutor, todo: Iterator[Task], workers: int
) -> Iterator[tuple[str, str]]:
    """Feed the pool from ``todo``; return the trials in flight if the pool broke, else []."""
    inflight: dict[Future, Task] = {}
    crashed: list[Task] = []
    exhausted = False
    while True:
        while not exhausted and not crashed and len(inflight) < _QUEUED_PER_WORKER * workers:
            task = next(todo, None)
            if task is None:
                exhausted = True
                break
            try:
                inflight[pool.submit(_execute_in_worker, task)] = task
            except BrokenProcessPool:  # broke before we saw a failed future
                crashed.append(task)
        if not inflight:
            return crashed
        done, _ = wait(inflight, return_when=FIRST_COMPLETED)
        for fut in done:
            task = inflight.pop(fut)
            try:
                yield fut.result()
            except BrokenProcessPool:
                crashed.append(task)


def _run_alone(
    ctx: multiprocessing.context.BaseContext, trial: Callable[..., Row], task: Task
) -> tuple[str, str]:
    with _pool(ctx, 1, trial) as pool:
        try:
            return pool.submit(_execute_in_worker, task).result()
        except BrokenProcessPool:
            died = WorkerDiedError("the worker process running this trial died")
            return "error", error_line(task, died, None)


@contextlib.contextmanager
def ray_session(workers: int, address: str | None) -> Iterator[Any]:
    """The ``ray`` module, joined to ``address`` or to a local Ray of ``workers`` CPUs.

    A Ray this process already joined (a notebook, a test, a benchmark) is reused and left
    running; one started here is shut down on exit.

    Parameters
    ----------
    workers : int
        CPUs of a local Ray started here.
    address : str or None
        A cluster to join instead (``auto``, ``HOST:PORT``, ``ray://HOST:10001``).

    Returns
    -------
    contextmanager
        Yields the ``ray`` module.

    Raises
    ------
    RunError
        If Ray is not installed.

    Examples
    --------
    >>> with ray_session(2, None) as ray:  # doctest: +SKIP
    ...     ray.cluster_resources()["CPU"]
    2.0
    """
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise RunError(RAY_INSTALL_HINT) from exc
    return ray


def execute_chunk(trial: Callable[..., Row], tasks: Sequence[Task]) -> list[tuple[str, str]]:
    """Several trials in one Ray task (see :func:`_run_ray`).

    Parameters
    ----------
    trial : callable
        The experiment's trial.
    tasks : sequence of Task
        The trials.

    Returns
    -------
    list of tuple
        :func:`execute` of each.

    Examples
    --------
    >>> [s for s, _ in execute_chunk(lambda seed: {}, [Task({}, 0, 1), Task({}, 1, 2)])]
    ['ok', 'ok']
    """
    return [execute(trial, task) for task in tasks]


def _ray_chunk_size(n_tasks: int, cpus: int) -> int:
    """Trials per Ray task: enough to amortise Ray's few milliseconds of per-task cost on
    short trials, while keeping at least ~8 tasks per CPU for load balance and for
    results streaming to disk as they finish."""
    return max(1, min(_RAY_MAX_CHUNK, n_tasks // (8 * cpus)))


_RAY_MAX_CHUNK = 16


def _run_ray(
    ray: Any, trial: Callable[..., Row], tasks: Sequence[Task]
) -> Iterator[tuple[str, str]]:
    # max_retries=0: a trial that kills its worker is recorded once instead of rerun.
    remote = ray.remote(num_cpus=1, max_retries=0)(execute_chunk)
    trial_ref = ray.put(trial)  # shipped once, not with every task
    cpus = max(int(ray.cluster_resources().get("CPU", 1)), 1)
    size = _ray_chunk_size(len(tasks), cpus)
    chunks = iter([tasks[k : k + size] for k in range(0, len(tasks), size)])
    window = _QUEUED_PER_WORKER * cpus
    inflight: dict[Any, Sequence[Task]] = {}
    while True:
        while len(inflight) < window and (chunk := next(chunks, None)) is not None:
            inflight[remote.remote(trial_ref, chunk)] = chunk
        if not inflight:
            return
        # Block for one result, then take all others already done: one pass over the window
        # per batch, not per trial (the window is large on a large cluster).
        ready, pending = ray.wait(list(inflight), num_returns=1)
        if pending:
            ready += ray.wait(pending, num_returns=len(pending), timeout=0)[0]
        for ref in ready:
            chunk = inflight.pop(ref)
            try:
                yield from ray.get(ref)
            except ray.exceptions.RayError as exc:  # worker died, node lost...
                for task in chunk:
                    yield "error", error_line(task, exc, None)


# ---------------------------------------------------------------------------------------------
# The run: manifest, resume, progress, streaming.


@dataclass(frozen=True)
class RunSummary:
    """What a run did.

    Attributes
    ----------
    total : int
        Trials in the sweep.
    skipped : int
        Already in ``results.jsonl`` when this run started.
    computed : int
        Run now.
    errors : int
        Of those computed now, how many failed.
    failed_before : int
        Of those skipped, how many are error records (a resume does not rerun them).
    """

    total: int
    skipped: int
    computed: int
    errors: int
    failed_before: int = 0


def run(
    exp: Experiment,
    out_dir: str | os.PathLike[str],
    *,
    trials: int | None = None,
    sets: Sequence[str] = (),
    workers: int = 1,
    engine: str = "local",
    ray_address: str | None = None,
    progress: bool = True,
) -> RunSummary:
    """Run (or resume) a sweep of ``exp`` into ``out_dir`` (module docstring for the files).

    Parameters
    ----------
    exp : Experiment
        The experiment.
    out_dir : str or path-like
        The run folder (created if missing; a folder of the same sweep resumes).
    trials : int, optional
        Trials per grid point (default the experiment's).
    sets : sequence of str
        ``--set key=value`` overrides (:func:`make_sweep`).
    workers : int, default 1
        The local pool's size, or the CPUs of a local Ray started on the fly; with
        ``ray_address`` (or a Ray this process already joined) the cluster sets the
        parallelism.
    engine : {"local", "ray"}, default "local"
        Where trials run.
    ray_address : str, optional
        A Ray cluster to join (``--engine ray`` only).
    progress : bool, default True
        Show a progress bar.

    Returns
    -------
    RunSummary
        Trials in the sweep, skipped, computed and failed.

    Raises
    ------
    RunError
        On a bad engine, worker count, Ray address or override, Ray missing, a folder that
        holds another sweep, or a second run writing to the same folder.
    ManifestError
        If the folder's ``manifest.json`` is not valid JSON or not shaped as one (also a
        ValueError).
    Terminated
        On SIGTERM (a KeyboardInterrupt, as Ctrl-C raises; both leave the folder
        resumable). Only when called from the main thread of a process whose SIGTERM is
        left at its default.

    Examples
    --------
    >>> run(get("kennedy_fig5"), "runs/f5", progress=False)  # doctest: +SKIP
    RunSummary(total=3, skipped=0, computed=3, errors=0, failed_before=0)
    """
    _check_engine(engine, workers, ray_address)
    sweep = make_sweep(exp, trials, sets)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _write_or_check_manifest(out, sweep)
    tasks = sweep.tasks()
    with contextlib.ExitStack() as stack:
        stack.enter_context(_sigterm_as_interrupt())
        results = stack.enter_context(_locked_results(out / RESULTS))
        todo, failed_before = _still_to_run(out / RESULTS, tasks)
        stream = _trial_stream(stack, exp, todo, engine, workers, ray_address)
        bar = _progress_bar()(
            total=len(tasks),
            initial=len(tasks) - len(todo),
            unit="trial",
            desc=exp.name,
            disable=not progress,
            dynamic_ncols=True,
        )
        with bar:
            errors = _write_records(stream, results, bar)
    skipped = len(tasks) - len(todo)
    return RunSummary(len(tasks), skipped, len(todo), errors, failed_before)


def _still_to_run(results: Path, tasks: Sequence[Task]) -> tuple[list[Task], int]:
    """The tasks with no record in ``results`` yet, and how many of the others failed."""
    records = _read_records(results)
    status = {_record_key(r["point"], r["trial"]): r.get("status") for r in records}
    todo = [t for t in tasks if t.key not in status]
    return todo, sum(status.get(t.key) == "error" for t in tasks)


def _trial_stream(
    stack: contextlib.ExitStack,
    exp: Experiment,
    todo: Sequence[Task],
    engine: str,
    workers: int,
    ray_address: str | None,
) -> Iterator[tuple[str, str]]:
    """The engine's stream of finished trials, closed when ``stack`` ends."""
    if engine == "local":
        stream = _run_local(exp.trial, todo, workers)
    elif todo:  # Ray starts before the progress bar, so its rate and ETA are the trials'
        ray = stack.enter_context(ray_session(workers, ray_address))
        stream = _run_ray(ray, exp.trial, todo)
    else:
        return iter(())
    # Closing the stream stops the pool however the run ends, also when the exception
    # (Ctrl-C, SIGTERM) comes while a record is being written rather than in the pool.
    stack.callback(stream.close)
    return stream


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` in the main thread while the context lasts.

    By default SIGTERM ends Python at once: no cleanup, so pool workers were left behind and
    a Ray started here kept running. As an exception it unwinds like Ctrl-C. A handler the
    program set itself is left alone, and only the main thread can set one.
    """
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGTERM) != signal.SIG_DFL
    ):
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated(f"terminated by signal {signum}")


def _check_engine(engine: str, workers: int, ray_address: str | None) -> None:
    if engine not in ENGINES:
        raise RunError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
    if workers < 1:
        raise RunError(f"--workers must be at least 1 (got {workers})")
    if ray_address and engine != "ray":
        raise RunError("--ray-address needs --engine ray")
    if engine == "ray":
        _import_ray()  # before anything is written to out_dir


def _write_records(stream: Iterable[tuple[str, str]], results: BinaryIO, bar) -> int:
    """Append each finished trial's record as it comes; the number of failed ones."""
    errors = 0
    for status, line in stream:
        results.write(line.encode() + b"\n")
        results.flush()  # a killed run keeps every finished trial
        errors += status == "error"
        bar.update()
        if errors:
            bar.set_postfix(errors=errors, refresh=False)
    return errors


def _progress_bar() -> type:
    """tqdm without its monitor thread: we update on every trial, and pool workers are forked
    from this process, which is safest with no other threads running."""
    from tqdm import tqdm

    class Bar(tqdm):
        monitor_interval = 0

    return Bar


def _write_or_check_manifest(out: Path, sweep: Sweep) -> None:
    path = out / MANIFEST
    wanted = sweep.manifest()
    if not path.exists():
        if (out / RESULTS).exists():
            raise RunError(f"{out} has {RESULTS} but no {MANIFEST}; choose another --out")
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps(wanted, indent=2) + "\n")
        os.replace(tmp, path)
        return
    have = read_manifest(out)
    diffs = [
        f"{k}: {have.get(k)!r} there, {wanted[k]!r} now"
        for k in ("experiment", "grid", "fixed", "trials")
        if have.get(k) != wanted[k]
    ]
    if diffs:
        given = " ".join(_cli_overrides(have)) or "no overrides"
        raise RunError(
            f"{out} holds another run ({'; '.join(diffs)}). To resume it, run "
            f"{have.get('experiment')} with {given}; otherwise choose another --out"
        )


def _cli_overrides(manifest: dict[str, Any]) -> list[str]:
    return [f"--trials {manifest.get('trials')}"] + [
        f"--set {s}" for s in manifest.get("overrides", [])
    ]


@contextlib.contextmanager
def _locked_results(path: Path) -> Iterator[BinaryIO]:
    """``results.jsonl`` opened for appending, locked against a second run into the same
    folder, with a partial last line (left by a killed run) cut off first."""
    with path.open("a+b") as f, _run_lock(path):
        f.seek(0)
        data = f.read()
        if data and not data.endswith(b"\n"):
            f.truncate(data.rfind(b"\n") + 1)
        yield f


@contextlib.contextmanager
def _run_lock(path: Path) -> Iterator[None]:
    """An exclusive flock on ``path`` for as long as the context lasts, held by this process
    alone.

    A flock belongs to the open file description, which forked children share: a pool worker
    that kept its copy would hold the lock after this process died, and a resume would find
    the folder busy. So the lock has a descriptor of its own, no Python file object owns it,
    and every child forked meanwhile closes it at once (:func:`_close_run_locks`); O_CLOEXEC
    keeps it from programs started with exec.
    """
    try:
        import fcntl
    except ImportError:  # Windows: no advisory locks; don't run twice into one folder
        yield
        return
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise RunError(f"another run is writing to {path.parent}") from exc
        _RUN_LOCKS.add(fd)
        try:
            yield
        finally:
            _RUN_LOCKS.discard(fd)
    finally:
        os.close(fd)


# Descriptors of the run locks this process holds (see _run_lock).
_RUN_LOCKS: set[int] = set()


def _close_run_locks() -> None:
    """In a freshly forked child: let go of the parent's run locks. Closing (never LOCK_UN,
    which would release the parent's lock too) drops only this process's reference."""
    for fd in _RUN_LOCKS:
        with contextlib.suppress(OSError):
            os.close(fd)
    _RUN_LOCKS.clear()


if hasattr(os, "register_at_fork"):  # POSIX
    os.register_at_fork(after_in_child=_close_run_locks)


def read_manifest(out_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a run folder.

    Parameters
    ----------
    out_dir : str or path-like
        The run folder.

    Returns
    -------
    dict
        ``manifest.json`` (:meth:`Sweep.manifest`).

    Raises
    ------
    RunError
        If the folder has no manifest.
    ManifestError
        If it is not valid JSON, or not an object with each key of :meth:`Sweep.manifest`
        of the right type (one line naming the file and the key; also a ValueError).

    Examples
    --------
    >>> read_manifest("runs/f5")["experiment"]  # doctest: +SKIP
    'kennedy_fig5'
    """
    path = Path(out_dir) / MANIFEST
    try:
        manifest = json.loads(path.read_bytes())
    except FileNotFoundError as exc:
        raise RunError(f"{out_dir} is not a run folder (no {MANIFEST})") from exc
    except UnicodeDecodeError as exc:
        raise ManifestError(f"{path}: not valid JSON (not UTF-8 text: {exc.reason})") from exc
    except json.JSONDecodeError as exc:
        raise ManifestError(f"{path}: not valid JSON: {exc}") from exc
    _check_manifest(path, manifest)
    return manifest


# What each key of manifest.json holds (Sweep.manifest), as error messages name it.
_MANIFEST_KEYS = {
    "experiment": "an experiment name (a string)",
    "grid": "an object mapping each grid parameter to a list of values",
    "fixed": "an object mapping each fixed parameter to its value",
    "trials": "an integer >= 1",
    "overrides": "a list of --set strings",
}


def _check_manifest(path: Path, manifest: Any) -> None:
    """Raise ManifestError, naming the key, unless ``manifest`` has the shape that
    :meth:`Sweep.manifest` writes; the runner and the report index it without checks."""
    if not isinstance(manifest, dict):
        raise ManifestError(
            f"{path}: expected a JSON object with keys {', '.join(_MANIFEST_KEYS)}, "
            f"got {_json_kind(manifest)}"
        )
    missing = [k for k in _MANIFEST_KEYS if k not in manifest]
    if missing:
        keys = "key" if len(missing) == 1 else "keys"
        raise ManifestError(
            f"{path}: missing {keys} {', '.join(map(repr, missing))} "
            f"(a manifest has {', '.join(_MANIFEST_KEYS)})"
        )
    valid = {
        "experiment": lambda v: isinstance(v, str) and v != "",
        "grid": lambda v: isinstance(v, dict),
        "fixed": lambda v: isinstance(v, dict),
        "trials": lambda v: type(v) is int and v >= 1,  # bool is an int; true is no count
        "overrides": lambda v: isinstance(v, list) and all(isinstance(s, str) for s in v),
    }
    for key, ok in valid.items():
        if not ok(manifest[key]):
            raise ManifestError(
                f"{path}: {key!r} must be {_MANIFEST_KEYS[key]}, got {_json_kind(manifest[key])}"
            )
    for name, values in manifest["grid"].items():
        if not isinstance(values, list):
            raise ManifestError(
                f"{path}: grid parameter {name!r} must be a list of values, "
                f"got {_json_kind(values)}"
            )


def _json_kind(value: Any) -> str:
    """A JSON value's type and a short excerpt, for error messages: ``string "20"``."""
    kinds = {dict: "object", list: "array", str: "string", bool: "boolean", type(None): "null"}
    kind = kinds.get(type(value), "number")
    text = json.dumps(value)
    return f"{kind} {text if len(text) <= 40 else text[:37] + '...'}"


def _read_records(path: Path) -> list[dict[str, Any]]:
    """Records of ``results.jsonl``; a partial last line (a run still writing, or killed) is
    ignored, a malformed line elsewhere is an error."""
    if not path.exists():
        return []
    lines = path.read_text(encoding="utf-8").split("\n")
    records = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if i == len(lines) - 1:  # no newline after it: cut off mid-write
                break
            raise RunError(f"{path}:{i + 1}: malformed record: {exc}") from exc
    return records


def load_records(out_dir: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The records of a run folder in sweep order (grid point, then trial index).

    Parameters
    ----------
    out_dir : str or path-like
        The run folder.

    Returns
    -------
    list of dict
        The ``results.jsonl`` records (a partial last line is left out).

    Raises
    ------
    RunError
        If the folder is not a run folder or a record is malformed.

    Examples
    --------
    >>> [r["status"] for r in load_records("runs/f5")]  # doctest: +SKIP
    ['ok', 'ok', 'ok']
    """
    out = Path(out_dir)
    manifest = read_manifest(out)
    order = _point_order(manifest)
    records = _read_records(out / RESULTS)
    return sorted(records, key=lambda r: (order.get(point_key(r["point"]), len(order)), r["trial"]))


def point_key(point: dict[str, Any]) -> str:
    """A grid point as a key that does not depend on the parameters' order.

    Parameters
    ----------
    point : dict
        All of a trial's parameters.

    Returns
    -------
    str
        Sorted-key JSON.

    Examples
    --------
    >>> point_key({"b": 1, "a": 0.5})
    '{"a": 0.5, "b": 1}'
    """
    return json.dumps(point, sort_keys=True, default=_to_json)


def grid_points(manifest: dict[str, Any]) -> list[dict[str, Any]]:
    """The grid points of a run, in sweep order, with the fixed parameters.

    Parameters
    ----------
    manifest : dict
        A run's manifest (:func:`read_manifest`).

    Returns
    -------
    list of dict
        Every point.

    Examples
    --------
    >>> grid_points({"grid": {"a": [1, 2]}, "fixed": {"b": 0}})
    [{'b': 0, 'a': 1}, {'b': 0, 'a': 2}]
    """
    grid = manifest["grid"]
    keys = list(grid)
    return [
        {**manifest["fixed"], **dict(zip(keys, values, strict=True))}
        for values in itertools.product(*(grid[k] for k in keys))
    ]


def _point_order(manifest: dict[str, Any]) -> dict[str, int]:
    return {point_key(p): i for i, p in enumerate(grid_points(manifest))}


def rows_of(records: Iterable[dict[str, Any]]) -> list[Row]:
    """Flat rows of the successful trials, as :func:`registry.run_serial` makes them.

    Parameters
    ----------
    records : iterable of dict
        Records of a run folder (:func:`load_records`).

    Returns
    -------
    list of dict
        Parameters, ``trial`` and the trial's results, of each ``"ok"`` record.

    Examples
    --------
    >>> rows_of([{"point": {"a": 1}, "trial": 0, "status": "ok", "row": {"x": 2}}])
    [{'a': 1, 'trial': 0, 'x': 2}]
    """
    return [{**r["point"], "trial": r["trial"], **r["row"]} for r in records if r["status"] == "ok"]
