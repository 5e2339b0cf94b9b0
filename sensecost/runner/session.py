"""One invocation of ``sensecost run``/``sweep``/``report`` as a library call: load, plan,
run, write."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd

from sensecost import limits
from sensecost.runner import outputs, store
from sensecost.runner.execute import Outcome, Report, classify, execute
from sensecost.runner.load import SpecError, SweepPoint, load_spec
from sensecost.runner.matrix import RunTask, expand

DEFAULT_OUT = Path("results")


@dataclass
class Plan:
    """A spec resolved into its sweep points, and where its outputs go; its tasks are
    built on first use (``tasks``), so a dry run or ``validate`` only counts them."""

    spec_file: Path
    points: list[SweepPoint]
    out_dir: Path
    overrides: dict
    _tasks: list[RunTask] | None = field(default=None, repr=False)

    @property
    def tasks(self) -> list[RunTask]:
        """Every run of every point, in a stable order (``matrix.expand``)."""
        if self._tasks is None:
            self._tasks = expand(self.points)
        return self._tasks

    @property
    def n_runs(self) -> int:
        """Runs over every point (a run shared by two points counts twice), not built."""
        return sum(_point_runs(pt) for pt in self.points)

    def iter_keys(self):
        """The cache key of every task, one point's tasks at a time."""
        if self._tasks is not None:
            yield from (t.key for t in self._tasks)
            return
        for point in self.points:
            yield from (t.key for t in expand([point]))

    @property
    def name(self) -> str:
        return self.points[0].spec.name

    @property
    def has_sweep(self) -> bool:
        return bool(self.points[0].spec.sweep)


def output_folder(name: str, overrides: dict, sweep: dict | None = None) -> str:
    """The results folder name of a spec run with ``overrides``: the spec's name alone
    without overrides, else ``name+key=value+...`` (safe characters only; a hash when
    long), so a quick or overridden run never writes into the spec's own results."""
    import hashlib
    import re

    from sensecost.runner.load import describe_overrides

    if not overrides and not sweep:
        return name
    tag = describe_overrides(overrides, sweep)
    safe = re.sub(r"[^A-Za-z0-9_.,=+-]+", "-", tag).strip("-")
    if len(name) + 1 + len(safe) > 100:
        safe = "overrides-" + hashlib.sha256(tag.encode()).hexdigest()[:12]
    return f"{name}+{safe}"


def plan(
    spec_file: str | Path,
    *,
    out: str | Path = DEFAULT_OUT,
    episodes: int | None = None,
    seeds: int | None = None,
    overrides: dict | None = None,
    sweep: dict | None = None,
) -> Plan:
    """Validate ``spec_file`` and expand it into tasks (raises ``SpecError``).

    ``overrides`` and ``sweep`` are command-line style changes (see ``load_spec``);
    ``episodes`` and ``seeds`` are short for two overrides. An overridden plan writes to
    its own folder (``output_folder``).
    """
    spec_file = Path(spec_file)
    overrides = dict(overrides or {})
    for key, value in (("episodes", episodes), ("seeds", seeds)):
        if value is not None:
            overrides[key] = value
    points = load_spec(spec_file, overrides=overrides, sweep=sweep)
    runs = sum(_point_runs(pt) for pt in points)
    episodes = sum(_point_runs(pt) * pt.spec.episodes for pt in points)
    if runs > limits.MAX_RUNS or episodes > limits.MAX_TOTAL_EPISODES:
        raise SpecError(
            f"{spec_file}: {runs:,} runs of {episodes:,} training episodes over "
            f"{len(points):,} sweep point(s); the limits are {limits.MAX_RUNS:,} runs and "
            f"{limits.MAX_TOTAL_EPISODES:,} episodes per spec (docs/limits.md): sweep "
            "fewer values or split the spec"
        )
    folder = output_folder(points[0].spec.name, overrides, sweep)
    recorded = {**overrides, **({"sweep": sweep} if sweep else {})}
    return Plan(spec_file, points, Path(out) / folder, recorded)


def _point_runs(point: SweepPoint) -> int:
    spec = point.spec
    return len(spec.envs) * len(spec.agents) * len(spec.seed_indices)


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
    """(stored runs, total runs) of a plan, counting each distinct run once; a file that
    fails ``store.entry_state``'s check does not count as stored."""
    state = cache_state(p, cache)
    return state.stored, state.total


@dataclass
class SessionResult:
    plan: Plan
    report: Report
    #: The experiment's outputs (``sensecost.analysis.results.Results``); None when they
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
    *,
    cache: str | Path = store.DEFAULT_CACHE,
    jobs: int | None = None,
    backend: str = "processes",
    scheduler: str | None = None,
    force: bool = False,
    tidy: bool = True,
    tidy_format: str = "parquet",
    on_progress=None,
) -> SessionResult:
    """Run every missing task of ``p`` and write its outputs
    (``outputs.experiment_outputs``; also when interrupted: then the manifest only, so
    that Ctrl-C returns at once; a rerun writes the rest).

    When every run is stored, unchanged since the outputs were made from it
    (``outputs.runs_verified``) and the outputs are up to date with them, nothing is
    loaded, computed or written.

    Raises:
        store.NotWritable: the cache or the output folder cannot be written (checked
            before anything is computed).
        execute.BackendError: the backend cannot be used.
    """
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
        from sensecost.analysis.results import Results

        return SessionResult(p, _all_cached(p, on_progress), Results(p.out_dir, cache=cache))
    report = execute(
        p.tasks,
        cache=cache,
        jobs=jobs,
        backend=backend,
        scheduler=scheduler,
        force=force,
        on_progress=on_progress,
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
    except OSError as exc:
        message = (
            f"could not write the outputs in {p.out_dir}: {exc}; every computed run is "
            f"stored in {cache}, so the same command writes them without computing again"
        )
        return SessionResult(p, report, None, message)
    return SessionResult(p, report, results)


def report_plan(p: Plan, *, cache: str | Path = store.DEFAULT_CACHE):
    """Rebuild ``p``'s outputs from the cache without running anything; returns its
    ``Results`` (``Results.missing`` lists the runs that are not stored)."""
    store.probe_writable(p.out_dir, "--out")
    return outputs.experiment_outputs(p, cache, started=now(), finished=now())


def replan(out_dir: str | Path, manifest: dict | None = None) -> Plan:
    """The plan that wrote ``out_dir``: its manifest's spec file with the recorded
    overrides, writing into ``out_dir`` (raises ``SpecError``, or ``FileNotFoundError``
    without a manifest)."""
    import json

    out_dir = Path(out_dir)
    if manifest is None:
        manifest = json.loads((out_dir / "manifest.json").read_text())
    overrides = dict(manifest.get("overrides") or {})
    sweep = overrides.pop("sweep", None)
    p = plan(manifest["spec_file"], out=out_dir.parent, overrides=overrides, sweep=sweep)
    p.out_dir = out_dir
    return p


__all__ = [
    "CacheState",
    "Outcome",
    "Plan",
    "SessionResult",
    "cache_state",
    "cache_status",
    "classify",
    "plan",
    "replan",
    "report_plan",
    "run_plan",
]
