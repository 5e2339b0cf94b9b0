"""One invocation of ``sensecost run``/``sweep``/``report`` as a library call: load, plan,
run, write."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd

import sensecost.pipeline.outputs as outputs
import sensecost.pipeline.publish as publish
from sensecost.pipeline.plans import DEFAULT_OUT, Plan, output_folder, plan, replan
from sensecost.pipeline.results import MISSING, Results
from sensecost.run import store
from sensecost.run.execute import Outcome, Report, classify, execute
from sensecost.run.options import RunOptions


@dataclass
class CacheState:
    """What the cache holds of a plan's distinct runs (``store.entry_state`` of each:
    a cheap check of the file's zip directory; the arrays are verified when loaded).

    ``total`` counts distinct runs (``distinct``), except when the runs were not built
    and the cache is empty or missing: then nothing needs checking, no cache key is
    computed, and ``total`` is ``Plan.n_runs`` (a run shared by sweep points counted per
    point)."""

    total: int
    stored: int
    corrupt: int
    distinct: bool = True

    @property
    def missing(self) -> int:
        return self.total - self.stored - self.corrupt


def cache_state(p: Plan, cache: Path) -> CacheState:
    """The state of every distinct run of ``p`` in ``cache``."""
    cache = Path(cache)
    if p._tasks is None and (not cache.is_dir() or not any(cache.iterdir())):
        return CacheState(p.n_runs, 0, 0, distinct=False)
    keys = set(p.iter_keys())
    states = [store.entry_state(cache, k) for k in keys]
    return CacheState(len(keys), states.count("stored"), states.count("corrupt"))


def cache_status(p: Plan, cache: Path) -> tuple[int, int]:
    """(stored runs, total runs) of a plan as ``CacheState`` counts them: each distinct
    run once, except with an empty cache and the runs not yet built (then the total is
    ``Plan.n_runs``, for a cheap "none stored"); a file that fails
    ``store.entry_state``'s check does not count as stored."""
    state = cache_state(p, cache)
    return state.stored, state.total


@dataclass
class SessionResult:
    plan: Plan
    report: Report
    #: The experiment's outputs (``sensecost.pipeline.results.Results``); None when they
    #: could not be written.
    results: object | None = None
    #: Why the outputs could not be written ("" when they were); the runs are stored.
    output_error: str = ""

    @property
    def summary(self) -> pd.DataFrame:
        """The summary frame (empty when there are no outputs)."""
        return self.results.summary if self.results is not None else pd.DataFrame()


def now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _all_cached(p: Plan, on_progress=None) -> Report:
    """The report of an invocation that found every run stored and the outputs up to
    date: nothing is loaded or computed."""
    report = Report(outcomes=[Outcome(t, "cached") for t in p.tasks])
    if on_progress:
        for outcome in report.outcomes:
            on_progress(outcome)
    return report


def run_plan(
    p: Plan,
    options: RunOptions | None = None,
    *,
    cache: str | Path = store.DEFAULT_CACHE,
    on_progress=None,
    on_compile=None,
    **fields,
) -> SessionResult:
    """Run every missing task of ``p`` and write its outputs
    (``outputs.experiment_outputs``; also when interrupted: then the manifest only, so
    that Ctrl-C returns at once; a rerun writes the rest).

    ``options`` (``RunOptions``: jobs, backend, scheduler, force, tidy) say how; its
    fields may also be given by keyword (``jobs=2``). ``on_progress(outcome)`` hears of
    each run, ``on_compile(done, total)`` of kernels compiled first (``execute.execute``).
    When every run is stored, unchanged since the outputs were made from it
    (``outputs.runs_verified``) and the outputs are up
    to date with them, nothing is loaded, computed or written.

    Raises:
        store.NotWritable: the cache or the output folder cannot be written (checked
            before anything is computed).
        execute.BackendError: the backend cannot be used.
    """
    options = dataclasses.replace(options or RunOptions(), **fields)
    force, tidy, tidy_format = options.force, options.tidy, options.tidy_format
    cache = Path(cache)
    store.probe_writable(cache, "--cache")
    store.probe_writable(p.out_dir, "--out")
    started = now()
    stored = outputs.stored_keys(p.tasks, cache)
    fresh = not force and len(stored) == len({t.key for t in p.tasks})
    fresh = fresh and outputs.up_to_date(
        p, cache, tidy=tidy, tidy_format=tidy_format, stored=stored
    )
    if fresh and outputs.runs_verified(p, cache, stored):
        return SessionResult(p, _all_cached(p, on_progress), Results(p.out_dir, cache=cache))
    report = execute(
        p.tasks,
        cache=cache,
        jobs=options.jobs,
        backend=options.backend,
        scheduler=options.scheduler,
        force=force,
        on_progress=on_progress,
        on_compile=on_compile,
    )
    try:
        if report.interrupted:
            outputs.write_interrupted_manifest(p, cache, report, started, now())
            return SessionResult(p, report)
        results = outputs.experiment_outputs(
            p,
            cache,
            report.results,
            report=report,
            tidy=tidy,
            tidy_format=tidy_format,
            started=started,
            finished=now(),
        )
    except (OSError, publish.FolderBusy) as exc:
        message = (
            f"could not write the outputs in {p.out_dir}: {exc}; every computed run is "
            f"stored in {cache}, so the same command writes them without computing again"
        )
        return SessionResult(p, report, None, message)
    return SessionResult(p, report, results)


class RunsLost(Exception):
    """Rebuilding a results folder would drop runs its published set was made from (they
    are gone from the cache): nothing is written; ``lost`` lists the manifest's entries."""

    def __init__(self, message: str, lost: list[dict]):
        super().__init__(message)
        self.lost = lost


def report_plan(p: Plan, *, cache: str | Path = store.DEFAULT_CACHE):
    """Rebuild ``p``'s outputs from the cache without running anything; returns its
    ``Results`` (``Results.missing`` lists the runs that are not stored).

    Raises:
        RunsLost: runs the folder's published set was made from are not in ``cache``
            (another cache, or deleted): the folder is left as it is.
    """
    store.probe_writable(p.out_dir, "--out")
    old = outputs.read_manifest(p.out_dir)
    if old is not None and old.get("outputs_sha256"):
        stored = outputs.stored_keys(p.tasks, Path(cache))
        keys = {t.key for t in p.tasks}
        lost = [
            r
            for r in old.get("runs", [])
            if r["status"] not in MISSING and r["key"] in keys and r["key"] not in stored
        ]
        if lost:
            raise RunsLost(
                f"{p.out_dir}: {len(lost)} run(s) its outputs were made from are not in "
                f"{cache}; nothing was rewritten (give the cache that holds them with "
                f"--cache, or rerun the spec: sensecost run {p.source})",
                lost,
            )
    return outputs.experiment_outputs(p, cache, started=now(), finished=now())


__all__ = [
    "DEFAULT_OUT",
    "CacheState",
    "Outcome",
    "Plan",
    "SessionResult",
    "cache_state",
    "cache_status",
    "classify",
    "output_folder",
    "plan",
    "replan",
    "RunOptions",
    "RunsLost",
    "report_plan",
    "run_plan",
]
