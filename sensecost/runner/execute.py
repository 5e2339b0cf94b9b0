"""Running tasks: skip what is cached, fan the rest out with joblib (loky) or Dask.

Workers only compute; the main process stores each result as it arrives (atomically,
see ``store``), so an interrupted sweep keeps every run that finished, and a rerun
computes only what is missing. Results depend only on a run's configuration and seed,
never on ``--jobs``, the backend or the order in which runs finish.
"""

from __future__ import annotations

import os
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from sensecost.runner import store
from sensecost.runner.compute import compute_run
from sensecost.runner.matrix import RunTask


@dataclass
class Outcome:
    """What happened to one task in this invocation."""

    task: RunTask
    status: str  # "cached", "computed", "failed", "recomputed-corrupt"
    seconds: float = 0.0  # wall time of the computation (this invocation or when cached)
    kernel_seconds: float = 0.0
    error: str = ""


@dataclass
class Report:
    """Every task's outcome, plus the corrupt cache files that were found and redone."""

    outcomes: list[Outcome] = field(default_factory=list)
    corrupt: list[str] = field(default_factory=list)
    interrupted: bool = False
    #: RunResult by cache key of every run loaded or computed here (read once, reused by
    #: the outputs and the report).
    results: dict = field(default_factory=dict)

    def count(self, status: str) -> int:
        """Tasks with this status (a run shared by several sweep points counts per task)."""
        return sum(o.status == status for o in self.outcomes)

    def distinct(self, *statuses: str) -> int:
        """Distinct runs (cache keys) with one of these statuses."""
        return len({o.task.key for o in self.outcomes if o.status in statuses})

    @property
    def failed(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.status == "failed"]


def _worker(config: dict) -> tuple[str, object, float, str]:
    """Compute one run in a worker: (status, result or None, seconds, error text)."""
    t0 = time.perf_counter()
    try:
        result = compute_run(config)
    except Exception as exc:  # reported with its configuration; the sweep goes on
        text = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        return "failed", None, time.perf_counter() - t0, text
    return "computed", result, time.perf_counter() - t0, ""


def default_jobs() -> int:
    return os.cpu_count() or 1


def classify(tasks: list[RunTask], cache: Path, force: bool) -> tuple[list[RunTask], list[RunTask]]:
    """(cached, missing) by what the cache holds; ``force`` treats everything as missing."""
    if force:
        return [], list(tasks)
    cached, missing = [], []
    for t in tasks:
        (cached if store.is_stored(cache, t.key) else missing).append(t)
    return cached, missing


def _iter_loky(todo: list[RunTask], jobs: int) -> Iterator[tuple[RunTask, tuple]]:
    from joblib import Parallel, delayed

    if jobs == 1:
        for task in todo:
            yield task, _worker(task.config)
        return
    parallel = Parallel(n_jobs=jobs, return_as="generator_unordered", batch_size=1)
    results = parallel(delayed(_indexed_worker)(i, t.config) for i, t in enumerate(todo))
    for i, outcome in results:
        yield todo[i], outcome


def _indexed_worker(i: int, config: dict):
    return i, _worker(config)


def _iter_dask(todo: list[RunTask], jobs: int, scheduler: str | None):
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(
            n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    try:
        futures = {
            client.submit(_worker, t.config, key=f"sensecost-{t.key}", pure=False): t for t in todo
        }
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def execute(
    tasks: list[RunTask],
    *,
    cache: Path,
    jobs: int | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    force: bool = False,
    on_progress: Callable[[Outcome], None] | None = None,
) -> Report:
    """Make sure every task is in the cache; return what happened to each.

    Corrupt cache files are reported and recomputed. A failing run is recorded with its
    error and the others still run. On KeyboardInterrupt the finished runs stay stored
    and ``Report.interrupted`` is set.
    """
    cache = Path(cache)
    jobs = jobs or default_jobs()
    store.clean_stale_temporaries(cache)
    report = Report()
    cached, missing = classify(tasks, cache, force)
    todo = list(missing)
    for task in cached:
        try:
            result, meta = store.load_run(cache, task.key)
            report.results[task.key] = result
        except store.CorruptRun as exc:
            report.corrupt.append(str(exc))
            todo.append(task)
            continue
        outcome = Outcome(
            task, "cached", meta.get("wall_seconds", 0.0), meta.get("kernel_seconds", 0.0)
        )
        report.outcomes.append(outcome)
        if on_progress:
            on_progress(outcome)
    corrupt_keys = {t.key for t in todo[len(missing) :]}
    # Duplicate keys (the same run requested twice) are computed once.
    unique: dict[str, RunTask] = {}
    for t in todo:
        unique.setdefault(t.key, t)
    dupes = [t for t in todo if unique[t.key] is not t]
    if backend == "loky":
        stream = _iter_loky(list(unique.values()), jobs)
    elif backend == "dask":
        stream = _iter_dask(list(unique.values()), jobs, scheduler)
    else:
        raise ValueError(f"backend must be 'loky' or 'dask', got {backend!r}")
    done: dict[str, Outcome] = {}
    try:
        for task, (status, result, seconds, error) in stream:
            if status == "computed":
                store.save_run(
                    cache,
                    task.key,
                    result,
                    {"config": task.config.canonical(), "wall_seconds": seconds},
                )
                report.results[task.key] = result
                if task.key in corrupt_keys:
                    status = "recomputed-corrupt"
            outcome = Outcome(task, status, seconds, getattr(result, "kernel_seconds", 0.0), error)
            done[task.key] = outcome
            report.outcomes.append(outcome)
            if on_progress:
                on_progress(outcome)
    except KeyboardInterrupt:
        report.interrupted = True
        close = getattr(stream, "close", None)
        if close:
            close()
        return report
    for t in dupes:
        first = done[t.key]
        outcome = Outcome(t, first.status, first.seconds, first.kernel_seconds, first.error)
        report.outcomes.append(outcome)
        if on_progress:  # one call per task, as for cached ones (the CLI's bar counts tasks)
            on_progress(outcome)
    return report
