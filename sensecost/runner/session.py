"""One invocation of ``sensecost run``/``sweep`` as a library call: load, plan, run, write."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd

from sensecost.runner import store
from sensecost.runner.execute import Outcome, Report, classify, execute
from sensecost.runner.load import SweepPoint, load_spec
from sensecost.runner.matrix import RunTask, expand
from sensecost.runner.outputs import write_outputs

DEFAULT_OUT = Path("results")


@dataclass
class Plan:
    """A spec resolved into its tasks, and where its outputs go."""

    spec_file: Path
    points: list[SweepPoint]
    tasks: list[RunTask]
    out_dir: Path
    overrides: dict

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
    safe = re.sub(r"[^A-Za-z0-9_.=+-]+", "-", tag.replace(",", "+")).strip("-")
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
    tasks = expand(points)
    folder = output_folder(points[0].spec.name, overrides, sweep)
    recorded = {**overrides, **({"sweep": sweep} if sweep else {})}
    return Plan(spec_file, points, tasks, Path(out) / folder, recorded)


def cache_status(p: Plan, cache: Path) -> tuple[int, int]:
    """(stored runs, total runs) of a plan, counting each distinct run once."""
    keys = {t.key for t in p.tasks}
    return sum(store.is_stored(cache, k) for k in keys), len(keys)


@dataclass
class SessionResult:
    plan: Plan
    report: Report
    summary: pd.DataFrame


def now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def run_plan(
    p: Plan,
    *,
    cache: str | Path = store.DEFAULT_CACHE,
    jobs: int | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    force: bool = False,
    tidy: bool = True,
    on_progress=None,
) -> SessionResult:
    """Run every missing task of ``p`` and write its outputs (also when interrupted)."""
    cache = Path(cache)
    started = now()
    report = execute(
        p.tasks,
        cache=cache,
        jobs=jobs,
        backend=backend,
        scheduler=scheduler,
        force=force,
        on_progress=on_progress,
    )
    summary = write_outputs(
        p.out_dir,
        spec_file=p.spec_file,
        points=p.points,
        tasks=p.tasks,
        report=report,
        cache=cache,
        started=started,
        finished=now(),
        overrides=p.overrides,
        tidy=tidy,
    )
    return SessionResult(p, report, summary)


__all__ = ["Outcome", "Plan", "SessionResult", "cache_status", "classify", "plan", "run_plan"]
