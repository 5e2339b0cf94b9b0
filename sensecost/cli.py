"""The ``sensecost`` command line: a thin Typer layer over library functions.

Every command's logic lives in a library module a test can call directly; this module
only parses arguments, formats output and turns user errors into exit code 2.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

app = typer.Typer(
    name="sensecost",
    help="Reinforcement learning in the presence of sensing costs: thesis experiments, "
    "exact solutions and benchmarks.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


def fail(message: str) -> typer.Exit:
    """Print a one-paragraph error (no traceback) and return the exit to raise (code 2)."""
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    return typer.Exit(code=2)


def _load(env: str):
    from sensecost.envs import MapError, UnknownEnvError, load_env

    try:
        return load_env(env)
    except (UnknownEnvError, MapError, ValueError) as exc:
        raise fail(str(exc)) from None


@app.command()
def envs() -> None:
    """List the named maps."""
    from sensecost.envs.maps import NAMED_MAPS

    table = Table("name", "size", "stochastic cells", "slip", "gymnasium id")
    for name, grid in NAMED_MAPS.items():
        stoch = len(grid.cells("~"))
        slip = f"{grid.slip:g}" if stoch else "-"
        table.add_row(name, f"{grid.height}x{grid.width}", str(stoch), slip, f"sensecost/{name}-v0")
    console.print(table)
    console.print(
        "Also: inline maps in a spec, and Gymnasium ids with a P table "
        "(FrozenLake-v1, CliffWalking-v1, Taxi-v4)."
    )


@app.command()
def show(env: Annotated[str, typer.Argument(help="A named map or Gymnasium id.")]) -> None:
    """Draw a map in text; stochastic cells are marked ``~`` (blue in a terminal)."""
    mdp = _load(env)
    if mdp.grid is None:
        console.print(f"{env}: {mdp.n_states} states, {mdp.n_actions} actions (no grid)")
        return
    w = len(mdp.grid[0])
    styles = {"P": "bold white on black", "G": "bold green", "S": "bold yellow", "#": "dim"}
    for r, row in enumerate(mdp.grid):
        cells = []
        for c, ch in enumerate(row):
            stoch = mdp.stochastic is not None and mdp.stochastic[r * w + c]
            shown = "~" if stoch and ch in ".~" else ch
            style = "bold blue" if stoch else styles.get(ch, "")
            cells.append(f"[{style}]{shown}[/]" if style else shown)
        console.print("".join(cells), highlight=False)
    console.print("S start, G goal, P pit, . free, ~ stochastic, # wall", style="dim")


@app.command()
def solve(
    env: Annotated[str, typer.Argument(help="A named map or Gymnasium id.")],
    k_max: Annotated[int, typer.Option(min=1, help="Largest repetition count k.")] = 7,
    cost: Annotated[
        float,
        typer.Option(
            min=0.0,
            help="Sensing cost c >= 0: the reward of each unobserved step (skip_reward) or "
            "the charge of each decision (observation_cost).",
        ),
    ] = 0.01,
    gamma: Annotated[float, typer.Option(min=0.0, max=1.0, help="Discount factor.")] = 1.0,
    horizon: Annotated[int, typer.Option(min=1, help="Time limit in env steps.")] = 100,
    cost_mode: Annotated[
        str,
        typer.Option(
            "--cost-mode",
            help="skip_reward (+c per unobserved step, thesis eq. 3.1) or observation_cost "
            "(-c per decision).",
        ),
    ] = "skip_reward",
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Exact optimum by finite-horizon dynamic programming over macro-actions (a, k).

    JSON keys are those of ``sensecost.solve.Solution.to_dict``.
    """
    from sensecost.solve import COST_MODES
    from sensecost.solve import solve as solve_mdp

    if cost_mode not in COST_MODES:
        raise fail(f"--cost-mode must be one of {', '.join(COST_MODES)}, got {cost_mode!r}")
    solution = solve_mdp(
        _load(env), k_max=k_max, cost=cost, gamma=gamma, horizon=horizon, cost_mode=cost_mode
    )
    figures = solution.to_dict()
    if as_json:
        print(json.dumps(figures))
        return
    from sensecost.envs.actions import ACTION_NAMES

    mdp = _load(env)
    title = f"{env}: k_max {k_max}, c {cost} ({cost_mode}), gamma {gamma}, horizon {horizon}"
    table = Table("figure", "value", title=title)
    for key, value in figures.items():
        if key == "fewest_decisions_plan" and value is not None:
            width = mdp.shape[1] if mdp.shape else None
            steps = []
            for state, action, k in value:
                where = f"({state // width},{state % width})" if width else f"s{state}"
                name = ACTION_NAMES[action] if mdp.n_actions == 4 and width else f"a{action}"
                steps.append(f"{where} {name} x{k}")
            value = ", ".join(steps)
        elif isinstance(value, float):
            value = f"{value:.6g}"
        table.add_row(key, str(value))
    console.print(table)


@app.command()
def bench(
    env: Annotated[str, typer.Option(help="Named map to train on.")] = "cliff1",
    episodes: Annotated[int, typer.Option(min=1)] = 10_000,
    seed: Annotated[int, typer.Option(min=0)] = 0,
    repeats: Annotated[int, typer.Option(min=1, help="Kernel timings; the best counts.")] = 3,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Time the kernels (q, skip, temporl, amrl) against their pure-Python twins.

    JSON keys are documented in ``sensecost.bench.run_bench``.
    """
    from sensecost.bench import run_bench

    _load(env)
    figures = run_bench(env=env, episodes=episodes, seed=seed, repeats=repeats)
    if as_json:
        print(json.dumps(figures))
        return
    table = Table(
        "agent",
        "env steps",
        "kernel s",
        "kernel steps/s",
        "reference s",
        "reference steps/s",
        "kernel / reference",
        title=f"{env}, {episodes} episodes, seed {seed} (compilation excluded)",
    )
    for name, row in figures["agents"].items():
        table.add_row(
            name,
            f"{row['env_steps']:,}",
            f"{row['kernel_seconds']:.4f}",
            f"{row['kernel_steps_per_second'] / 1e6:.1f} M",
            f"{row['reference_seconds']:.3f}",
            f"{row['reference_steps_per_second'] / 1e6:.2f} M",
            f"{row['speedup']:.0f}x",
        )
    console.print(table)
    console.print(
        f"first kernel call (compilation or numba cache load): {figures['compile_seconds']:.2f} s",
        style="dim",
    )


# --- experiments ---------------------------------------------------------------------

JobsOpt = Annotated[
    int | None, typer.Option("--jobs", "-j", min=1, help="Parallel runs (default: all cores).")
]
BackendOpt = Annotated[str, typer.Option(help="loky (this machine) or dask (a Dask cluster).")]
SchedulerOpt = Annotated[
    str | None,
    typer.Option(help="Dask scheduler address; without it --backend dask starts a local cluster."),
]
OutOpt = Annotated[Path, typer.Option(help="Output root; results go to OUT/<name>/.")]
CacheOpt = Annotated[Path, typer.Option(help="Run cache (content-addressed, outside git).")]
ForceOpt = Annotated[bool, typer.Option("--force", help="Recompute even if cached.")]
EpisodesOpt = Annotated[int | None, typer.Option(min=1, help="Override episodes (quick run).")]
SeedsOpt = Annotated[int | None, typer.Option(min=1, help="Override the number of seeds.")]
DryOpt = Annotated[
    bool, typer.Option("--dry-run", help="Print the run matrix and cache state; run nothing.")
]
TidyOpt = Annotated[
    bool, typer.Option("--tidy/--no-tidy", help="Write the tidy runs.csv/evals.csv/final.csv.")
]


def _plan(spec: Path, out: Path, episodes, seeds):
    from sensecost.runner import SpecError, plan

    try:
        return plan(spec, out=out, episodes=episodes, seeds=seeds)
    except SpecError as exc:
        raise fail(str(exc)) from None


def _print_matrix(p, cache: Path) -> None:
    from sensecost.runner import cache_status

    stored, total = cache_status(p, cache)
    spec = p.points[0].spec
    console.print(f"[bold]{p.name}[/] ({p.spec_file})")
    if p.has_sweep:
        console.print(f"  sweep points: {', '.join(pt.label for pt in p.points)}")
    labels = [e.label for e in spec.envs]
    shown = ", ".join(labels[:8]) + (f", ... ({len(labels)} in all)" if len(labels) > 8 else "")
    console.print(f"  envs: {shown}")
    console.print(f"  agents: {', '.join(spec.agents)}")
    console.print(
        f"  seeds: {len(spec.seed_indices)}, episodes: {spec.episodes}, "
        f"runs: {total} ({stored} cached, {total - stored} to compute)"
    )
    console.print(f"  outputs: {p.out_dir}/   cache: {cache}/")


def _summary_table(summary, title: str) -> Table:
    table = Table(title=title)
    has_point = (summary["point"] != "").any()
    cols = (["point"] if has_point else []) + [
        "env",
        "agent",
        "n_seeds",
        "ext_return",
        "success_rate",
        "decisions",
        "steps",
    ]
    heads = {"ext_return": "final return", "success_rate": "success", "n_seeds": "seeds"}
    for c in cols:
        table.add_column(
            heads.get(c, c), justify="right" if c not in ("point", "env", "agent") else "left"
        )
    for row in summary.itertuples(index=False):
        values = []
        for c in cols:
            v = getattr(row, c)
            values.append(f"{v:.3f}" if isinstance(v, float) else str(v))
        table.add_row(*values)
    return table


def _run_plans(plans, *, jobs, backend, scheduler, cache, force, tidy) -> None:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from sensecost.runner import run_plan

    if backend not in ("loky", "dask"):
        raise fail(f"--backend must be 'loky' or 'dask', got {backend!r}")
    if scheduler and backend != "dask":
        raise fail("--scheduler needs --backend dask")
    failures = 0
    interrupted = False
    for p in plans:
        _print_matrix(p, cache)
        columns = (
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("runs"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
        )
        with Progress(*columns, console=err_console, transient=False) as progress:
            bar = progress.add_task(p.name, total=len(p.tasks))

            def advance(outcome, bar=bar, progress=progress):
                progress.advance(bar)
                if outcome.status == "failed":
                    progress.console.print(
                        f"[red]failed:[/] {outcome.task.label}: {outcome.error}", highlight=False
                    )

            result = run_plan(
                p,
                cache=cache,
                jobs=jobs,
                backend=backend,
                scheduler=scheduler,
                force=force,
                tidy=tidy,
                on_progress=advance,
            )
        report = result.report
        for msg in report.corrupt:
            err_console.print(f"[yellow]corrupt cache file recomputed:[/] {msg}", highlight=False)
        if not result.summary.empty:
            console.print(_summary_table(result.summary, f"{p.name}: final greedy evaluation"))
        done = report.count("computed") + report.count("recomputed-corrupt")
        distinct = report.distinct("computed", "recomputed-corrupt")
        shared = f" ({distinct} distinct runs)" if distinct != done else ""
        console.print(
            f"{done} computed{shared}, {report.count('cached')} cached, "
            f"{len(report.failed)} failed; outputs in {p.out_dir}/"
        )
        failures += len(report.failed)
        if report.interrupted:
            interrupted = True
            break
    if interrupted:
        err_console.print(
            "interrupted: every finished run is kept in the cache; rerun the same command "
            "to compute the rest."
        )
        raise typer.Exit(code=130)
    if failures:
        err_console.print(f"[red]{failures} run(s) failed[/]; see the messages above.")
        raise typer.Exit(code=1)


@app.command()
def run(
    spec: Annotated[Path, typer.Argument(help="Experiment spec (YAML).")],
    jobs: JobsOpt = None,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    out: OutOpt = Path("results"),
    cache: CacheOpt = Path(".sensecost/cache"),
    force: ForceOpt = False,
    episodes: EpisodesOpt = None,
    seeds: SeedsOpt = None,
    dry_run: DryOpt = False,
    tidy: TidyOpt = True,
) -> None:
    """Run a spec: envs x agents x seeds (and every sweep point, if it has a sweep)."""
    p = _plan(spec, out, episodes, seeds)
    if dry_run:
        _print_matrix(p, cache)
        return
    _run_plans(
        [p], jobs=jobs, backend=backend, scheduler=scheduler, cache=cache, force=force, tidy=tidy
    )


@app.command()
def sweep(
    spec: Annotated[
        Path | None,
        typer.Argument(
            help="A spec with a sweep: section; default: every such spec in experiments/."
        ),
    ] = None,
    jobs: JobsOpt = None,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    out: OutOpt = Path("results"),
    cache: CacheOpt = Path(".sensecost/cache"),
    force: ForceOpt = False,
    episodes: EpisodesOpt = None,
    seeds: SeedsOpt = None,
    dry_run: DryOpt = False,
    tidy: TidyOpt = True,
    experiments: Annotated[Path, typer.Option(help="Where to look without SPEC.")] = Path(
        "experiments"
    ),
) -> None:
    """Run every point of a sweep grid (without SPEC: all sweep specs in experiments/)."""
    if spec is not None:
        plans = [_plan(spec, out, episodes, seeds)]
        if not plans[0].has_sweep:
            raise fail(f"{spec}: has no 'sweep:' section; use 'sensecost run {spec}'")
    else:
        files = sorted(experiments.glob("*.yaml")) if experiments.is_dir() else []
        plans = [p for p in (_plan(f, out, episodes, seeds) for f in files) if p.has_sweep]
        if not plans:
            raise fail(f"no spec with a 'sweep:' section in {experiments}/")
    if dry_run:
        for p in plans:
            _print_matrix(p, cache)
        return
    _run_plans(
        plans, jobs=jobs, backend=backend, scheduler=scheduler, cache=cache, force=force, tidy=tidy
    )


@app.command()
def validate(specs: Annotated[list[Path], typer.Argument(help="Spec files.")]) -> None:
    """Check specs without running anything."""
    from sensecost.runner import SpecError, plan

    bad = 0
    for f in specs:
        try:
            p = plan(f)
        except SpecError as exc:
            err_console.print(
                f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True
            )
            bad += 1
            continue
        console.print(f"ok: {f} ({p.name}: {len(p.tasks)} runs, {len(p.points)} point(s))")
    if bad:
        raise typer.Exit(code=2)


@app.command("list")
def list_specs(
    directory: Annotated[Path, typer.Argument(help="Folder of specs.")] = Path("experiments"),
    out: OutOpt = Path("results"),
    cache: CacheOpt = Path(".sensecost/cache"),
) -> None:
    """List the specs in a folder and whether their results are complete, partial or missing."""
    from sensecost.runner import SpecError, cache_status, plan

    if not directory.is_dir():
        raise fail(f"{directory}: no such folder")
    table = Table("spec", "name", "runs", "cached", "status", "outputs")
    for f in sorted(directory.glob("*.yaml")):
        try:
            p = plan(f, out=out)
        except SpecError:
            table.add_row(str(f), "-", "-", "-", "[red]invalid[/] (sensecost validate)", "-")
            continue
        stored, total = cache_status(p, cache)
        status = "complete" if stored == total else ("partial" if stored else "missing")
        has_out = (p.out_dir / "manifest.json").exists()
        table.add_row(
            str(f), p.name, str(total), str(stored), status, str(p.out_dir) if has_out else "-"
        )
    console.print(table)


@app.command()
def reproduce(
    experiments: Annotated[Path, typer.Option(help="Folder of specs to run.")] = Path(
        "experiments"
    ),
    jobs: JobsOpt = None,
    out: OutOpt = Path("results"),
    cache: CacheOpt = Path(".sensecost/cache"),
    episodes: EpisodesOpt = None,
    seeds: SeedsOpt = None,
) -> None:
    """Run every spec in EXPERIMENTS and write the report (what ``make figures`` does).

    Writes results/<experiment>/ (summary.csv, curves.csv, table.md, figures) and
    results/README.md, which states this command's wall time.
    """
    import os
    import time

    from sensecost.analysis.report import report_experiment, write_readme
    from sensecost.runner import run_plan

    t0 = time.perf_counter()
    files = sorted(experiments.glob("*.yaml")) if experiments.is_dir() else []
    if not files:
        raise fail(f"no spec files (*.yaml) in {experiments}/")
    plans = [_plan(f, out, episodes, seeds) for f in files]
    computed = cached = 0
    reports = {}
    for p in plans:
        _print_matrix(p, cache)
        result = run_plan(p, cache=cache, jobs=jobs, tidy=False)
        r = result.report
        computed += r.count("computed") + r.count("recomputed-corrupt")
        cached += r.count("cached")
        for o in r.failed:
            err_console.print(f"[red]failed:[/] {o.task.label}: {o.error}", highlight=False)
        if r.interrupted:
            err_console.print("interrupted: finished runs are kept; rerun to continue.")
            raise typer.Exit(code=130)
        if r.failed:
            raise fail(f"{p.spec_file}: {len(r.failed)} run(s) failed; the report needs every run")
        rep = report_experiment(p, cache, results=r.results)
        rep.groups = []  # the arrays are no longer needed; keep memory flat
        reports[p.name] = rep
        console.print(f"  reported: {p.out_dir}/ ({time.perf_counter() - t0:.1f} s so far)")
    timing = {"started": t0, "computed": computed, "cached": cached, "cores": os.cpu_count()}
    command = (
        "sensecost reproduce"
        + (f" --episodes {episodes}" if episodes else "")
        + (f" --seeds {seeds}" if seeds else "")
    )
    path = write_readme(reports, out, command, timing=timing)
    console.print(f"report: {path} ({time.perf_counter() - t0:.1f} s)")


def main() -> None:
    """Console entry point: the Typer app, with Ctrl-C outside a run made quiet too.

    Inside a run, Ctrl-C is handled where the runs are (finished runs are kept, exit
    130); this catches it anywhere else (loading cached runs, writing outputs), where
    nothing is lost either, since every file is written atomically.
    """
    try:
        app()
    except KeyboardInterrupt:
        err_console.print(
            "interrupted: every finished run is kept in the cache; rerun the same command "
            "to finish."
        )
        raise SystemExit(130) from None


if __name__ == "__main__":
    main()
