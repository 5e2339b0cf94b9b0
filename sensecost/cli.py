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

#: The top-level --help: what sensecost is, then examples (one per line, as typed).
APP_HELP = """Reinforcement learning in the presence of sensing costs: thesis experiments,
exact solutions and benchmarks.

Examples:

  sensecost run cliff                     # run a spec, by name
  sensecost run cliff --episodes 2000 --seeds 5   # a quick run
  sensecost run cliff gamma=0.99          # an override by dotted path
  sensecost run cliff --print-spec        # the resolved spec; runs nothing
  sensecost sweep cliff agents.ours.k_max=1,3,7   # a sweep axis
  sensecost report                        # rebuild existing results
  sensecost solve cliff1 --k-max 7        # the exact optimum of a map
  sensecost examples .                    # copy the example specs here

A bare name is ./NAME.yaml, else ./experiments/NAME.yaml, else the shipped
example; the first line a command prints names the file it read. Outputs go
to results/NAME/, runs to .sensecost/cache/. Every command: docs/commands.md."""

app = typer.Typer(
    name="sensecost",
    help=APP_HELP,
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


def _print_version(value: bool) -> None:
    if value:
        from sensecost import KERNEL_VERSION, __version__

        print(f"sensecost {__version__} (kernel {KERNEL_VERSION})")
        raise typer.Exit()


@app.callback()
def _options(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_print_version,
            is_eager=True,
            help="Print the version (and the kernel version of the cache keys) and exit.",
        ),
    ] = False,
) -> None:
    """Reinforcement learning in the presence of sensing costs (see APP_HELP)."""


def fitted(table: Table, ids: tuple[str, ...] = ()) -> Table:
    """``table`` made to fit the terminal without cutting anything.

    Every column folds what it cannot wrap (never an ellipsis). The ``ids`` columns
    (what users type: env ids, labels) keep each value on one line while the table can
    fit that way: they get their full width, the other columns share the rest, each at
    least its longest word; when that is too wide, the outer border and then the cell
    padding go first. Only on a terminal too narrow even then do ids fold too.
    """
    from rich.measure import Measurement

    columns = table.columns
    for column in columns:
        column.overflow = "fold"
        column.no_wrap = False
    if not columns:
        return table
    options = console.options
    lows, highs = [], []
    for column in columns:
        header = Measurement.get(console, options, column.header)
        cells = [Measurement.get(console, options, c) for c in column.cells]
        is_id = str(column.header) in ids
        lows.append(max([header.minimum] + [m.maximum if is_id else m.minimum for m in cells]))
        highs.append(max([header.maximum] + [m.maximum for m in cells]))
    n = len(columns)
    _, right, _, left = table.padding
    for show_edge, pad in ((table.show_edge, left + right), (False, left + right), (False, 0)):
        room = console.width - ((n + 1) if show_edge else (n - 1)) - n * pad
        if sum(highs) <= room and show_edge == table.show_edge:
            return table  # fits as it is
        if sum(lows) <= room:
            break
    else:
        return table  # too narrow to keep ids whole: rich folds every column
    table.show_edge = show_edge
    if pad == 0:
        table.padding = (0, 0, 0, 0)
    widths = list(lows)
    spare = room - sum(lows)
    wants = [h - lo for h, lo in zip(highs, lows, strict=True)]
    total = sum(wants)
    for i, want in enumerate(wants):
        widths[i] += min(want, spare * want // total) if total else 0
    for column, w in zip(columns, widths, strict=True):
        column.width = max(w, 1)
    return table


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

    table = Table("name", "size", "~ cells", "slip", "gymnasium id")
    for name, grid in NAMED_MAPS.items():
        stoch = len(grid.cells("~"))
        slip = f"{grid.slip:g}" if stoch else "-"
        table.add_row(name, f"{grid.height}x{grid.width}", str(stoch), slip, f"sensecost/{name}-v0")
    console.print(fitted(table, ids=("name", "gymnasium id")))
    console.print(
        "~ cells: stochastic cells. Every map is also sensecost/<name>-sensing-v0, wrapped "
        "in SensingCost. Also: inline maps and random maps in a spec (sensecost show SPEC "
        "--env NAME), and Gymnasium ids with a P table (FrozenLake-v1, CliffWalking-v1, "
        "Taxi-v4).",
        highlight=False,
    )


def complete_spec(incomplete: str) -> list[str]:
    """Shell completion of a spec argument: bare names of the specs in experiments/ and
    of the shipped examples, or YAML files when a path is being typed."""
    from sensecost.experiment.examples import EXPERIMENTS, example_names

    if "/" in incomplete or incomplete.startswith("."):
        return sorted(
            str(p)
            for p in Path().glob(f"{incomplete}*")
            if p.suffix in (".yaml", ".yml") or p.is_dir()
        )
    names = set(example_names())
    if EXPERIMENTS.is_dir():
        names |= {p.stem for p in EXPERIMENTS.glob("*.yaml")}
    names |= {p.name for p in Path().glob("*.yaml")}
    return sorted(n for n in names if n.startswith(incomplete))


def complete_target(incomplete: str) -> list[str]:
    """Shell completion of show/solve: named maps, then spec names."""
    from sensecost.envs.maps import NAMED_MAPS

    maps = [n for n in NAMED_MAPS if n.startswith(incomplete)]
    return maps + [n for n in complete_spec(incomplete) if n not in maps]


TargetArg = Annotated[
    str,
    typer.Argument(
        help="A named map, random map id or Gymnasium id; or a spec (a YAML file or a bare "
        "name such as cliff) with --env naming one of its envs.",
        show_default=False,
        autocompletion=complete_target,
    ),
]
EnvOpt = Annotated[
    str | None,
    typer.Option(
        "--env",
        help="With a spec: the env, by label, name, id or position (0, 1, ...); needed when "
        "the spec has more than one.",
    ),
]
PointOpt = Annotated[
    str | None,
    typer.Option(
        "--point", help="With a spec that has a sweep or variants: the point (default: the first)."
    ),
]


def _is_spec_file(target: str) -> bool:
    return target.endswith((".yaml", ".yml")) or Path(target).is_file()


def _target(target: str, env: str | None, point: str | None):
    """``(mdp, title, env_spec, spec)`` of a show/solve target: an env by name, or an env
    of a spec (``env_spec`` and ``spec`` are None for the former)."""
    from sensecost.envs import UnknownEnvError

    if env is None and point is None and not _is_spec_file(target):
        try:
            from sensecost.envs import load_env

            return load_env(target), target, None, None
        except UnknownEnvError as exc:
            from sensecost.experiment import SpecError
            from sensecost.experiment.examples import find_spec

            try:
                find_spec(target)  # not an env, but a spec by its bare name
            except SpecError:
                raise fail(str(exc)) from None
        except ValueError as exc:
            raise fail(str(exc)) from None
    return _spec_env(target, env, point)


def _spec_env(target: str, env: str | None, point: str | None):
    from sensecost.experiment import SpecError, load_spec
    from sensecost.experiment.examples import find_spec

    try:
        path = find_spec(target)
        points = load_spec(path)
    except SpecError as exc:
        raise fail(str(exc)) from None
    labels = [p.label for p in points]
    if point is not None and point not in labels:
        raise fail(f"{path}: no point {point!r}; points: {', '.join(labels)}")
    chosen = points[labels.index(point)] if point is not None else points[0]
    spec = chosen.spec
    envs = spec.resolved_envs()
    known = ", ".join(e.label for e in envs[:12]) + (", ..." if len(envs) > 12 else "")
    if env is None:
        if len(envs) != 1:
            raise fail(f"{path}: defines {len(envs)} envs; choose one with --env ({known})")
        hits = envs
    elif env.isdigit() and int(env) < len(envs):
        hits = [envs[int(env)]]
    else:
        hits = [e for e in envs if env == e.label] or [e for e in envs if env in (e.name, e.id)]
    if not hits:
        raise fail(f"{path}: no env {env!r}; envs: {known} (or a position 0..{len(envs) - 1})")
    if len(hits) > 1:
        shown = ", ".join(e.label for e in hits)
        raise fail(f"{path}: {env!r} names {len(hits)} envs ({shown}); use a label")
    chosen_env = hits[0]
    where = f"{path}" + (f", point {chosen.label}" if len(points) > 1 else "")
    try:
        mdp = chosen_env.mdp()
    except ValueError as exc:
        raise fail(f"{path}: env {chosen_env.label!r}: {exc}") from None
    return mdp, f"{chosen_env.label} ({where})", chosen_env, spec


@app.command()
def show(target: TargetArg, env: EnvOpt = None, point: PointOpt = None) -> None:
    """Draw a map in text; stochastic cells are marked ``~`` (blue in a terminal).

    Any env a spec defines can be drawn: ``sensecost show SPEC --env NAME`` (inline
    maps, random maps, Gymnasium envs, with the spec's slip).
    """
    mdp, title, env_spec, _ = _target(target, env, point)
    facts = [] if mdp.grid is not None else [f"{mdp.n_states} states, {mdp.n_actions} actions"]
    if env_spec is not None:
        facts.append(f"max_steps {env_spec.max_steps}")
        if env_spec.is_grid:
            facts.append(f"slip {env_spec.slip:g}")
    if facts:
        no_grid = " (no grid)" if mdp.grid is None else ""
        console.print(f"{title}: {', '.join(facts)}{no_grid}", highlight=False)
    if mdp.grid is None:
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


def _solve_defaults() -> dict:
    """solve's settings without a spec agent: the skip agent's defaults (AgentSpec)."""
    from sensecost.agents.spec import AgentSpec

    return AgentSpec(kind="skip").objective()


#: solve's settings without a spec agent (the skip agent's: k_max, cost, cost_mode, gamma).
SOLVE_DEFAULTS = _solve_defaults()


def _check_solve_limits(
    mdp, *, k_max: int, cost: float, gamma: float, horizon: int, measure_each_step: bool = False
) -> None:
    """Exit 2 before solving when the numbers are out of range or the work (states x
    actions x k_max x horizon) exceeds ``limits.MAX_SOLVE_WORK`` (docs/limits.md).

    With ``measure_each_step`` the work is the belief-state DP's, which
    ``sensecost.solve_acno`` bounds itself (a ValueError naming the limit, docs/acno.md).
    """
    import math

    from sensecost.agents.spec import MAX_K
    from sensecost.core import limits

    if not math.isfinite(cost) or not math.isfinite(gamma):
        raise fail(f"--cost and --gamma must be finite numbers, got cost {cost}, gamma {gamma}")
    if cost > limits.MAX_COST:
        raise fail(f"--cost {cost:g}: the limit is {limits.MAX_COST:,.0f} (docs/limits.md)")
    if k_max > MAX_K:
        raise fail(f"--k-max {k_max}: the limit is {MAX_K} (docs/limits.md)")
    if horizon > limits.MAX_STEPS:
        raise fail(
            f"--horizon {horizon:,}: the limit is {limits.MAX_STEPS:,} steps (docs/limits.md)"
        )
    work = mdp.n_states * mdp.n_actions * k_max * horizon
    if work > limits.MAX_SOLVE_WORK and not measure_each_step:
        raise fail(
            f"this solution is {work:,} units of work (states {mdp.n_states} x actions "
            f"{mdp.n_actions} x k_max {k_max} x horizon {horizon}); the limit is "
            f"{limits.MAX_SOLVE_WORK:,} (docs/limits.md): lower --k-max or --horizon"
        )


@app.command()
def solve(
    target: TargetArg,
    env: EnvOpt = None,
    agent: Annotated[
        str | None,
        typer.Option(
            "--agent",
            help="With a spec: solve for this agent's objective (its k_max, cost, cost_mode "
            "and gamma; AgentSpec.objective).",
        ),
    ] = None,
    point: PointOpt = None,
    k_max: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="Largest repetition count k; with --measure-each-step, the most steps "
            "between two measurements (default: the agent's, else 7).",
        ),
    ] = None,
    cost: Annotated[
        float | None,
        typer.Option(
            min=0.0,
            help="Sensing cost c >= 0: the reward of each unobserved step (skip_reward) or "
            "the charge of each decision (observation_cost). Default: the agent's, else 0.01.",
        ),
    ] = None,
    gamma: Annotated[
        float | None,
        typer.Option(
            min=0.0, max=1.0, help="Discount factor (default: the agent's, the spec's, else 1)."
        ),
    ] = None,
    horizon: Annotated[
        int | None,
        typer.Option(min=1, help="Time limit in env steps (default: the env's max_steps, 100)."),
    ] = None,
    cost_mode: Annotated[
        str | None,
        typer.Option(
            "--cost-mode",
            help="skip_reward (+c per unobserved step, thesis eq. 3.1) or observation_cost "
            "(-c per decision). Default: the agent's, else skip_reward.",
        ),
    ] = None,
    measure_each_step: Annotated[
        bool,
        typer.Option(
            "--measure-each-step",
            help="Solve the measure-each-step problem instead (an ACNO-MDP: at every step "
            "an action and whether to measure the state first, at most --k-max steps "
            "between measurements; a belief-state DP, docs/acno.md).",
        ),
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Exact optimum by finite-horizon dynamic programming over macro-actions (a, k).

    With a spec (``sensecost solve SPEC --env NAME --agent NAME``) the horizon is the
    env's max_steps and the objective the agent's; options given override them. JSON keys
    are those of ``sensecost.solve.Solution.to_dict``. With ``--measure-each-step``, the
    optimum of choosing at every step an action and whether to measure first
    (``sensecost.solve_acno``, docs/acno.md); its JSON has the same keys and two more,
    ``policy_observations`` and ``fewest_observations``.
    """
    from sensecost.solve import COST_MODES
    from sensecost.solve import solve as solve_mdp

    if agent is None:
        mdp, title, env_spec, spec = _target(target, env, point)
    else:  # an agent belongs to a spec
        mdp, title, env_spec, spec = _spec_env(target, env, point)
    settings = dict(SOLVE_DEFAULTS)
    if spec is not None:
        settings["gamma"] = spec.gamma
        if agent is not None:
            agents = spec.resolved_agents()
            if agent not in agents:
                raise fail(f"{target}: no agent {agent!r}; agents: {', '.join(agents)}")
            settings.update(agents[agent].objective())
            title += f", agent {agent} ({agents[agent].kind})"
    given = {"k_max": k_max, "cost": cost, "cost_mode": cost_mode, "gamma": gamma}
    settings.update({k: v for k, v in given.items() if v is not None})
    horizon = horizon or (env_spec.max_steps if env_spec is not None else 100)
    if settings["cost_mode"] not in COST_MODES:
        raise fail(
            f"--cost-mode must be one of {', '.join(COST_MODES)}, got {settings['cost_mode']!r}"
        )
    k_max, cost, cost_mode, gamma = (settings[k] for k in ("k_max", "cost", "cost_mode", "gamma"))
    _check_solve_limits(
        mdp,
        k_max=k_max,
        cost=cost,
        gamma=gamma,
        horizon=horizon,
        measure_each_step=measure_each_step,
    )
    solver = solve_mdp
    if measure_each_step:
        from sensecost.solve_acno import solve_measure_each_step as solver
    try:
        solution = solver(
            mdp, k_max=k_max, cost=cost, gamma=gamma, horizon=horizon, cost_mode=cost_mode
        )
    except ValueError as exc:
        raise fail(f"{target}: {exc}") from None
    figures = solution.to_dict()
    if as_json:
        print(json.dumps(figures))
        return
    from sensecost.envs.actions import ACTION_NAMES

    title = f"{title}: k_max {k_max}, c {cost:g} ({cost_mode}), gamma {gamma:g}, horizon {horizon}"
    if measure_each_step:
        title += ", measure each step"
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
    console.print(fitted(table, ids=("figure",)))


@app.command()
def bench(
    env: Annotated[str, typer.Option(help="Named map to train on.")] = "cliff1",
    episodes: Annotated[int, typer.Option(min=1)] = 10_000,
    seed: Annotated[int, typer.Option(min=0)] = 0,
    repeats: Annotated[int, typer.Option(min=1, help="Kernel timings; the best counts.")] = 3,
    pipeline: Annotated[
        bool,
        typer.Option(
            "--pipeline",
            help="Also run a spec (--spec) from an empty temporary cache, as sensecost run "
            "does, and compare its wall time with the summed kernel time over the jobs.",
        ),
    ] = False,
    spec: Annotated[
        Path, typer.Option(help="With --pipeline: the spec to run (a file or a bare name).")
    ] = Path("experiments/cliff.yaml"),
    jobs: JobsOpt = None,
    backend: BackendOpt = "processes",
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Time the kernels (q, skip, temporl, amrl) against their pure-Python twins; with
    --pipeline, also the whole pipeline of a spec (in a new process, from an empty
    temporary cache) against its kernel bound.

    JSON keys are documented in ``sensecost.bench.run_bench`` (and, under ``pipeline``,
    ``sensecost.bench.run_pipeline_bench``).
    """
    from sensecost.bench import run_bench, run_pipeline_bench_fresh

    _load(env)
    if pipeline:
        from sensecost.experiment import SpecError
        from sensecost.experiment.examples import find_spec
        from sensecost.run.execute import check_backend

        try:
            path = find_spec(spec)
            backend = check_backend(backend)
        except (SpecError, ValueError) as exc:
            raise fail(str(exc)) from None
    figures = run_bench(env=env, episodes=episodes, seed=seed, repeats=repeats)
    if pipeline:
        # in a new process, as `sensecost run` starts: nothing loaded yet
        figures["pipeline"] = run_pipeline_bench_fresh(path, jobs=jobs, backend=backend)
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
    console.print(fitted(table, ids=("agent",)))
    console.print(
        f"first kernel call (compilation or numba cache load): {figures['compile_seconds']:.2f} s",
        style="dim",
    )
    if pipeline:
        _print_pipeline(figures["pipeline"])


def _print_pipeline(f: dict) -> None:
    table = Table(
        "stage",
        "seconds",
        title=f"pipeline: {f['spec']} from an empty cache, {f['runs']} runs, "
        f"{f['jobs']} {f['backend']} worker(s) on {f['cores']} cores",
    )
    for key, name in (
        ("plan_seconds", "import the runner, read and validate the spec, build the runs"),
        ("startup_seconds", "load the kernels, start the workers"),
        ("execute_seconds", "until the last run is stored (startup included)"),
        ("outputs_seconds", "write the outputs (manifest, tables, figures)"),
        ("wall_seconds", "wall time"),
        ("kernel_seconds", "inside the kernels (summed over runs)"),
        ("kernel_bound_seconds", f"kernel bound (summed / {f['jobs']} jobs)"),
    ):
        table.add_row(name, f"{f[key]:.2f}")
    console.print(fitted(table, ids=("stage",)))
    console.print(
        f"wall time / kernel bound: {f['ratio']:.2f}x "
        f"(runs alone, without the outputs: {f['execute_ratio']:.2f}x)",
        highlight=False,
    )


# --- experiments ---------------------------------------------------------------------

JobsOpt = Annotated[
    int | None, typer.Option("--jobs", "-j", min=1, help="Parallel runs (default: all cores).")
]
BackendOpt = Annotated[
    str,
    typer.Option(
        help="processes (worker processes on this machine; a worker that dies costs only its "
        "run), threads (threads of this process: no process start, no isolation) or dask "
        "(a Dask cluster). loky is the former name of processes."
    ),
]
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
    bool,
    typer.Option(
        "--tidy/--no-tidy",
        help="Also write the per-episode data: episodes (one row per training episode) and "
        "evals (one row per evaluation point).",
    ),
]
TidyFormatOpt = Annotated[
    str,
    typer.Option("--tidy-format", help="Format of the per-episode data: parquet or csv."),
]
PrintSpecOpt = Annotated[
    bool,
    typer.Option(
        "--print-spec",
        help="Print the resolved spec (overrides applied, defaults filled in: the spec.yaml "
        "its results folder gets) and run nothing.",
    ),
]


OverridesArg = Annotated[
    list[str] | None,
    typer.Argument(
        metavar="[KEY=VALUE]...",
        help="Overrides by dotted field path, validated as the YAML is: gamma=0.9 "
        "agents.ours.k_max=3 envs.cliff1-stochastic.slip=0.2 (an env by label, name, id, "
        "position or *; an agent by label or *).",
        show_default=False,
    ),
]
SweepArg = Annotated[
    list[str] | None,
    typer.Argument(
        metavar="[KEY=V1,V2,...]...",
        help="Sweep axes by dotted field path (agents.ours.cost=0,0.01,0.05), added to the "
        "spec's grid or replacing its axis of the same path; KEY=VALUE with one value is an "
        "override.",
        show_default=False,
    ),
]


def _assignments(items, spec_file: Path, *, sweeping: bool):
    """(overrides, sweep axes or None) of command-line ``KEY=VALUE`` items. In ``sweep``,
    a comma-separated list is an axis; one value is an override, unless the spec sweeps
    that path (then it is an axis of one value)."""
    from sensecost.experiment.load import parse_assignments, read_yaml

    if not sweeping:
        return parse_assignments(list(items or [])), None
    parsed = parse_assignments(list(items or []), lists=True)
    swept = set()
    if parsed:
        data = read_yaml(spec_file)[0]
        grid = data.get("sweep") if isinstance(data, dict) else None
        swept = set(grid) if isinstance(grid, dict) else set()
    overrides = {k: v[0] for k, v in parsed.items() if len(v) == 1 and k not in swept}
    axes = {k: v for k, v in parsed.items() if k not in overrides}
    return overrides, axes or None


def _plan(spec: Path, out: Path, episodes, seeds, items=None, *, sweeping: bool = False):
    """The plan of ``spec`` (a path or bare name) with command-line overrides ``items``."""
    from sensecost.experiment import SpecError
    from sensecost.experiment.examples import find_spec
    from sensecost.pipeline import plan

    try:
        path = find_spec(spec)
        overrides, axes = _assignments(items, path, sweeping=sweeping)
        for key, value in (("episodes", episodes), ("seeds", seeds)):
            if value is not None and key in overrides:
                raise SpecError(f"{key} is given twice: --{key} {value} and {key}=...")
        return plan(path, out=out, episodes=episodes, seeds=seeds, overrides=overrides, sweep=axes)
    except SpecError as exc:
        message = str(exc)
        if not sweeping and any("," in str(v) for v in (items or [])):
            message += " (to sweep several values, use 'sensecost sweep SPEC KEY=V1,V2')"
        raise fail(message) from None


def _describe_overrides(overrides: dict) -> str:
    return ", ".join(
        f"{k}={json.dumps(v)}" if not isinstance(v, str) else f"{k}={v}"
        for k, v in overrides.items()
        if k != "sweep"
    )


def _spec_line(p) -> str:
    """The line that says which file a command read: ``cliff: ./cliff.yaml`` (for a plan
    rebuilt from a results folder, its spec.yaml and the file it was resolved from)."""
    from sensecost.experiment.examples import spec_origin

    shown = spec_origin(p.spec_file)
    if p.origin is not None and Path(p.origin) != Path(p.spec_file):
        shown += f" (the resolved spec of {p.origin})"
    return f"[bold]{escape(p.name)}[/]: {escape(shown)}"


def _print_spec(p) -> None:
    """``--print-spec``: the plan's resolved spec on stdout, as its results folder's
    spec.yaml holds it (``sensecost run SPEC --print-spec > mine.yaml`` gives a file that
    runs); which file it came from goes to stderr."""
    from sensecost.pipeline.plans import resolved_spec_text

    err_console.print(_spec_line(p), highlight=False)
    console.out(resolved_spec_text(p), end="", highlight=False)


def _print_matrix(p, cache: Path) -> None:
    from sensecost.pipeline.session import cache_state

    state = cache_state(p, cache)
    spec = p.points[0].spec
    console.print(_spec_line(p), highlight=False)
    if p.overrides:
        shown = _describe_overrides(p.overrides)
        if shown:
            console.print(f"  overrides: {shown}", highlight=False)
        if p.overrides.get("sweep"):
            axes = ", ".join(f"{k}={json.dumps(v)}" for k, v in p.overrides["sweep"].items())
            console.print(f"  sweep axes from the command line: {axes}", highlight=False)
    if p.has_sweep:
        console.print(f"  sweep points: {', '.join(pt.label for pt in p.points)}")
    labels = [e.label for e in spec.envs]
    shown = ", ".join(labels[:8]) + (f", ... ({len(labels)} in all)" if len(labels) > 8 else "")
    console.print(f"  envs: {shown}")
    console.print(f"  agents: {', '.join(spec.agents)}")
    corrupt = f", {state.corrupt} corrupt (recomputed)" if state.corrupt else ""
    # without a cache nothing is checked and the runs are only counted, per point
    shared = " over the points (shared runs counted per point)" if not state.distinct else ""
    shared = shared if p.has_sweep else ""
    # the one place that says the counts are of distinct runs: the bar and the footer
    # count the same runs
    per_point = p.n_runs
    distinct = (
        f"; distinct runs: the {len(p.points)} points have {per_point}, a run they share "
        "counted once"
        if state.distinct and per_point != state.total
        else ""
    )
    console.print(
        f"  seeds: {len(spec.seed_indices)}, episodes: {spec.episodes}, "
        f"runs: {state.total}{shared} ({state.stored} cached{corrupt}, "
        f"{state.total - state.stored} to compute){distinct}",
        highlight=False,
    )
    console.print(f"  outputs: {p.out_dir}/   cache: {cache}/")


#: Rows of a summary printed to the terminal at most; the rest are in table.md (a sweep of
#: a few hundred points would take seconds to print and fill screens).
MAX_PRINTED_ROWS = 48


def _summary_table(summary, title: str, out_dir=None) -> Table:
    """The final-evaluation summary as a terminal table, its first ``MAX_PRINTED_ROWS``
    rows; a caption says how many more there are and where (``out_dir``/table.md)."""
    hidden = max(0, len(summary) - MAX_PRINTED_ROWS)
    caption = None
    if hidden:
        where = f" (all of them in {out_dir}/table.md)" if out_dir is not None else ""
        caption = f"... and {hidden} more rows{where}"
    summary = summary.head(MAX_PRINTED_ROWS)
    table = Table(title=title, caption=caption)
    has_point = (summary["point"] != "").any()
    cols = (["point"] if has_point else []) + [
        "env",
        "agent",
        "n_seeds",
        "ext_return",
        "success",
        "decisions",
        "steps",
    ]
    heads = {"ext_return": "final return", "n_seeds": "seeds"}
    for c in cols:
        table.add_column(
            heads.get(c, c), justify="right" if c not in ("point", "env", "agent") else "left"
        )
    for row in summary.itertuples(index=False):
        values = []
        for c in cols:
            v = getattr(row, c)
            metric = c not in ("point", "env", "agent", "n_seeds") and isinstance(v, int | float)
            values.append(f"{v:.3f}" if metric else str(v))
        table.add_row(*values)
    return table


def _run_plans(
    plans, *, jobs, backend, scheduler, cache, force, tidy, tidy_format="parquet"
) -> None:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from sensecost.pipeline import run_plan
    from sensecost.run.execute import check_backend

    try:  # a missing package or a bad scheduler address fails here, in seconds
        backend = check_backend(backend, scheduler)
    except ValueError as exc:
        raise fail(str(exc)) from None
    from sensecost.run.options import TIDY_FORMATS, RunOptions

    if tidy_format not in TIDY_FORMATS:
        raise fail(f"--tidy-format must be one of {', '.join(TIDY_FORMATS)}, got {tidy_format!r}")
    options = RunOptions(jobs, backend, scheduler, force, tidy, tidy_format)
    failures = 0
    interrupted = False
    output_errors = []
    from sensecost.run.store import probe_writable

    for p in plans:
        probe_writable(cache, "--cache")  # before anything is shown or computed
        probe_writable(p.out_dir, "--out")
        p.tasks  # noqa: B018 (built once, before the matrix is shown and the runs start)
        _print_matrix(p, cache)
        columns = (
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[unit]}"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
        )
        with Progress(*columns, console=err_console, transient=False) as progress:
            bar = progress.add_task(p.name, total=len({t.key for t in p.tasks}), unit="runs")
            seen: set[str] = set()
            kernels_bar: list = []

            def compiling(done, total, progress=progress, kernels_bar=kernels_bar):
                # numba compiles what its cache lacks: tens of seconds, once per install
                if not kernels_bar:
                    kernels_bar.append(
                        progress.add_task(
                            "compiling kernels, first run only", total=total, unit="kernels"
                        )
                    )
                progress.update(kernels_bar[0], completed=done)

            def advance(outcome, bar=bar, progress=progress, seen=seen):
                if outcome.task.key in seen:  # a run shared by sweep points: counted once
                    return
                seen.add(outcome.task.key)
                progress.advance(bar)
                if outcome.status == "failed":
                    progress.console.print(
                        f"[red]failed:[/] {escape(outcome.task.label)}: {escape(outcome.error)}",
                        highlight=False,
                    )

            result = run_plan(p, options, cache=cache, on_progress=advance, on_compile=compiling)
        report = result.report
        if result.output_error:
            output_errors.append(result.output_error)
            err_console.print(
                f"[bold red]error:[/] {escape(result.output_error)}",
                highlight=False,
                soft_wrap=True,
            )
        for msg in report.corrupt:
            err_console.print(
                f"[yellow]corrupt cache file recomputed:[/] {escape(msg)}", highlight=False
            )
        if not result.summary.empty:
            title = f"{p.name}: final greedy evaluation"
            table = _summary_table(result.summary, title, p.out_dir)
            console.print(fitted(table, ids=("point", "env", "agent")))
        failed = len({o.task.key for o in report.failed})
        console.print(
            f"{report.distinct('computed', 'recomputed-corrupt')} computed, "
            f"{report.distinct('cached')} cached, {failed} failed; outputs in {p.out_dir}/"
        )
        failures += failed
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
        err_console.print(
            f"[red]{failures} run(s) failed[/]; see the messages above. Every other run is "
            "stored; the same command retries the failed ones."
        )
        raise typer.Exit(code=1)
    if output_errors:
        raise typer.Exit(code=1)


@app.command()
def run(
    spec: Annotated[
        Path,
        typer.Argument(
            help="Experiment spec: a YAML file, or a bare name (cliff) looked up as "
            "./cliff.yaml, then ./experiments/cliff.yaml, then among the shipped examples.",
            show_default=False,
            autocompletion=complete_spec,
        ),
    ],
    overrides: OverridesArg = None,
    jobs: JobsOpt = None,
    backend: BackendOpt = "processes",
    scheduler: SchedulerOpt = None,
    out: OutOpt = Path("results"),
    cache: CacheOpt = Path(".sensecost/cache"),
    force: ForceOpt = False,
    episodes: EpisodesOpt = None,
    seeds: SeedsOpt = None,
    dry_run: DryOpt = False,
    tidy: TidyOpt = True,
    tidy_format: TidyFormatOpt = "parquet",
    print_spec: PrintSpecOpt = False,
) -> None:
    """Run a spec: envs x agents x seeds (and every sweep point, if it has a sweep).

    KEY=VALUE overrides change the spec as if written in it (sensecost run cliff
    gamma=0.99 agents.ours.cost=0.05); an overridden run writes to results/<name>+<overrides>/.
    The first line printed names the file that was read (cliff: ./cliff.yaml).
    """
    p = _plan(spec, out, episodes, seeds, overrides)
    if print_spec:
        _print_spec(p)
        return
    if dry_run:
        _print_matrix(p, cache)
        return
    _run_plans(
        [p],
        jobs=jobs,
        backend=backend,
        scheduler=scheduler,
        cache=cache,
        force=force,
        tidy=tidy,
        tidy_format=tidy_format,
    )


@app.command()
def sweep(
    spec: Annotated[
        Path | None,
        typer.Argument(
            help="A spec (a YAML file or a bare name) with a sweep: section, or any spec "
            "given sweep axes; default: every spec with a sweep: section in experiments/.",
            show_default=False,
            autocompletion=complete_spec,
        ),
    ] = None,
    axes: SweepArg = None,
    jobs: JobsOpt = None,
    backend: BackendOpt = "processes",
    scheduler: SchedulerOpt = None,
    out: OutOpt = Path("results"),
    cache: CacheOpt = Path(".sensecost/cache"),
    force: ForceOpt = False,
    episodes: EpisodesOpt = None,
    seeds: SeedsOpt = None,
    dry_run: DryOpt = False,
    tidy: TidyOpt = True,
    tidy_format: TidyFormatOpt = "parquet",
    experiments: Annotated[Path, typer.Option(help="Where to look without SPEC.")] = Path(
        "experiments"
    ),
    print_spec: PrintSpecOpt = False,
) -> None:
    """Run every point of a sweep grid (without SPEC: all sweep specs in experiments/).

    KEY=V1,V2 adds a sweep axis from the command line (sensecost sweep cliff
    agents.ours.k_max=1,3,7); the grid is the cross product of all axes.
    """
    if spec is not None and "=" in str(spec) and not spec.exists():
        raise fail(f"{spec}: give the spec first: sensecost sweep SPEC KEY=V1,V2")
    if spec is not None:
        plans = [_plan(spec, out, episodes, seeds, axes, sweeping=True)]
        if not plans[0].has_sweep:
            raise fail(
                f"{spec}: has no 'sweep:' section and no axis was given (KEY=V1,V2); "
                f"use 'sensecost run {spec}'"
            )
    else:
        from sensecost.experiment.examples import spec_folder

        folder = spec_folder(experiments)
        files = sorted(folder.glob("*.yaml")) if folder else []
        plans = [p for p in (_plan(f, out, episodes, seeds) for f in files) if p.has_sweep]
        if not plans:
            raise fail(f"no spec with a 'sweep:' section in {experiments}/")
    if print_spec:
        for i, p in enumerate(plans):
            if i:
                console.out("---", highlight=False)  # one YAML document per spec
            _print_spec(p)
        return
    if dry_run:
        for p in plans:
            _print_matrix(p, cache)
        return
    _run_plans(
        plans,
        jobs=jobs,
        backend=backend,
        scheduler=scheduler,
        cache=cache,
        force=force,
        tidy=tidy,
        tidy_format=tidy_format,
    )


def _report_one(p, cache: Path, *, table: bool = True) -> bool:
    """Rebuild one plan's outputs from ``cache`` and say so; True when every run is
    stored. ``table``: print the summary table too.

    Raises:
        RunsLost: runs the folder was made from are not in ``cache`` (nothing rewritten).
    """
    from sensecost.pipeline.publish import FolderBusy
    from sensecost.pipeline.session import report_plan
    from sensecost.run.store import NotWritable

    try:
        res = report_plan(p, cache=cache)
    except FolderBusy as exc:
        raise fail(str(exc)) from None
    except (NotWritable, OSError) as exc:
        raise fail(f"{p.out_dir}: cannot write the outputs: {exc}") from None
    runs = res.manifest["runs"]
    total = len({r["key"] for r in runs})
    missing = {}
    for r in res.missing:  # a run shared by sweep points, once
        missing.setdefault(r["key"], r)
    missing = list(missing.values())
    console.print(_spec_line(p), highlight=False)
    console.print(
        f"  {total - len(missing)} of {total} runs stored; outputs in {p.out_dir}/",
        highlight=False,
    )
    if table and not res.summary.empty:
        title = f"{p.name}: final greedy evaluation"
        table = _summary_table(res.summary, title, p.out_dir)
        console.print(fitted(table, ids=("point", "env", "agent")))
    if missing:
        shown = [
            f"{'[' + r['point'] + '] ' if r['point'] else ''}{r['env']} / {r['agent']} / "
            f"seed {r['seed']}"
            for r in missing[:10]
        ]
        more = f" and {len(missing) - 10} more" if len(missing) > 10 else ""
        err_console.print(
            f"[yellow]missing {len(missing)} run(s)[/] (the outputs cover the rest and say "
            f"so): {escape(', '.join(shown))}{more}; 'sensecost run {escape(str(p.source))}' "
            "computes them",
            highlight=False,
            soft_wrap=True,
        )
    return not missing


def results_folders(out: Path) -> list[Path]:
    """Every results folder under ``out`` (a folder holding manifest.json, nested ones
    such as a study's confirmation runs included; staging folders left out), sorted."""
    if not out.is_dir():
        return []
    found = []
    for manifest in out.rglob("manifest.json"):
        parts = manifest.parent.relative_to(out).parts
        if not any(part.startswith(".") for part in parts):
            found.append(manifest.parent)
    return sorted(found)


def _report_existing(out: Path, cache: Path | None) -> None:
    """``sensecost report`` without a target: rebuild the results folders under ``out``
    whose runs are in the cache, each from its own spec.yaml; create nothing else."""
    from sensecost.experiment import SpecError
    from sensecost.pipeline.session import RunsLost, cache_state, replan

    if out.exists() and not out.is_dir():
        raise fail(f"--out {out}: is not a folder")
    folders = results_folders(out)
    if not folders:
        others = sorted(d.name for d in out.iterdir() if d.is_dir()) if out.is_dir() else []
        others = [d for d in others if not d.startswith(".")]
        held = (
            f" ({len(others)} folder(s) without one: {', '.join(others[:6])}"
            f"{', ...' if len(others) > 6 else ''}; outputs kept in git or written by an older "
            "sensecost)"
            if others
            else ""
        )
        console.print(
            f"nothing to rebuild: {out}/ holds no results folder (a folder with "
            f"manifest.json){held}. Without a target, 'sensecost report' rebuilds only the "
            "results of specs that were run, and creates nothing. Run one first (sensecost "
            "run cliff), rebuild one spec's outputs from the cache (sensecost report cliff), "
            "or run and rebuild every example (sensecost reproduce).",
            highlight=False,
            soft_wrap=True,
        )
        return
    incomplete, skipped = 0, []
    for folder in folders:
        try:
            manifest = json.loads((folder / "manifest.json").read_text())
            p = replan(folder, manifest)
            folder_cache = Path(manifest["cache"]) if cache is None else cache
        except (SpecError, OSError, KeyError, TypeError, ValueError) as exc:
            skipped.append(f"{folder} (cannot rebuild its plan: {exc})")
            continue
        state = cache_state(p, folder_cache)
        if state.stored == 0:
            skipped.append(f"{folder} (none of its {state.total} runs is in {folder_cache})")
            continue
        try:
            incomplete += not _report_one(p, folder_cache, table=False)
        except RunsLost as exc:
            skipped.append(str(exc))
    if skipped:
        err_console.print(
            f"[yellow]left as they are, {len(skipped)} folder(s)[/] whose runs are not in the "
            f"cache: {escape('; '.join(skipped))}",
            highlight=False,
            soft_wrap=True,
        )
    if incomplete:
        raise typer.Exit(code=1)


@app.command()
def report(
    target: Annotated[
        Path | None,
        typer.Argument(
            help="A spec (a YAML file or a bare name) or an experiment's results folder "
            "(it holds manifest.json); default: every results folder under OUT whose runs "
            "are in the cache.",
            show_default=False,
            autocompletion=complete_spec,
        ),
    ] = None,
    out: OutOpt = Path("results"),
    cache: Annotated[
        Path | None,
        typer.Option(
            help="Run cache (default: for a results folder, the cache its manifest names; "
            "else .sensecost/cache)."
        ),
    ] = None,
    episodes: EpisodesOpt = None,
    seeds: SeedsOpt = None,
) -> None:
    """Rebuild outputs (tables, curves, figures) from the cache, running nothing.

    Without TARGET: every results folder under OUT (one with manifest.json) whose runs
    are in the cache, each from its own spec.yaml; a spec that was never run gets no
    folder. Missing runs are named (exit 1), and outputs drawn from part of the runs say
    so; outputs already up to date are left as they are.
    """
    from sensecost.experiment import SpecError
    from sensecost.pipeline.session import RunsLost, cache_state, replan

    if target is None:
        if episodes is not None or seeds is not None:
            raise fail(
                "--episodes and --seeds choose the quick variant of a spec: give the spec "
                "(sensecost report cliff --episodes 2000)"
            )
        _report_existing(out, cache)
        return
    if (target / "manifest.json").is_file():
        try:
            p = replan(target)
            if cache is None:
                cache = Path(json.loads((target / "manifest.json").read_text())["cache"])
        except (SpecError, OSError, KeyError, ValueError) as exc:
            raise fail(f"{target}: cannot rebuild its plan from manifest.json: {exc}") from None
    elif target.is_dir():
        raise fail(f"{target}: a folder without manifest.json; give a spec or a results folder")
    else:
        p = _plan(target, out, episodes, seeds)
    cache = Path(".sensecost/cache") if cache is None else cache
    if not p.out_dir.exists():
        state = cache_state(p, cache)
        if state.stored == 0:  # never run: no folder for it
            console.print(_spec_line(p), highlight=False)
            err_console.print(
                f"[yellow]nothing to rebuild[/]: none of its {state.total} runs is in "
                f"{escape(str(cache))}, so no {escape(str(p.out_dir))}/ was created; "
                f"'sensecost run {escape(str(p.source))}' computes them",
                highlight=False,
                soft_wrap=True,
            )
            raise typer.Exit(code=1)
    try:
        complete = _report_one(p, cache)
    except RunsLost as exc:
        err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        raise typer.Exit(code=1) from None
    if not complete:
        raise typer.Exit(code=1)


@app.command()
def validate(
    specs: Annotated[
        list[Path],
        typer.Argument(help="Spec files (or bare names: cliff).", autocompletion=complete_spec),
    ],
) -> None:
    """Check specs without running anything."""
    from sensecost.experiment import SpecError
    from sensecost.experiment.examples import find_spec, spec_origin
    from sensecost.pipeline import plan

    bad = 0
    for f in specs:
        try:
            found = find_spec(f)
            p = plan(found)
        except SpecError as exc:
            err_console.print(
                f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True
            )
            bad += 1
            continue
        console.print(
            f"ok: {spec_origin(found)} ({p.name}: {p.n_runs} runs, {len(p.points)} point(s))",
            highlight=False,
        )
    if bad:
        raise typer.Exit(code=2)


@app.command()
def schema(
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the schema to this file.")
    ] = None,
) -> None:
    """Print the JSON Schema of a spec file, for editors (completion and checking).

    See docs/schema.md: e.g. ``sensecost schema -o sensecost.schema.json`` and the first
    line ``# yaml-language-server: $schema=sensecost.schema.json`` in a spec.
    """
    from sensecost.experiment.schema import spec_schema

    text = json.dumps(spec_schema(), indent=2) + "\n"
    if out is None:
        print(text, end="")
        return
    from sensecost.core.files import write_atomic

    try:
        write_atomic(out, text)
    except OSError as exc:
        raise fail(f"{out}: cannot write the schema ({exc.strerror})") from None
    console.print(f"wrote {out}")


@app.command()
def examples(
    dest: Annotated[
        Path | None,
        typer.Argument(help="Folder to copy the example specs into; without it, list them."),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite files in DEST.")] = False,
) -> None:
    """List the example specs shipped with sensecost, or copy them into DEST.

    ``sensecost examples .`` copies them here, to edit: ``sensecost run cliff`` then runs
    ./cliff.yaml, which wins over the shipped example of that name.
    ``sensecost examples experiments`` gives the specs that ``sensecost reproduce`` runs.
    """
    from sensecost.experiment import SpecError
    from sensecost.experiment.examples import copy_examples, example_specs, examples_dir

    if dest is None:
        specs = example_specs()
        if not specs:
            raise fail("no example specs are installed with this sensecost")
        table = Table("name", "description", title=f"example specs in {examples_dir()}")
        from sensecost.experiment.load import read_yaml

        for p in specs:
            try:
                data = read_yaml(p)[0]
            except SpecError:
                data = {}
            table.add_row(p.stem, str(data.get("description", "")))
        console.print(fitted(table, ids=("name",)))
        console.print("run one by name: sensecost run cliff; copy them: sensecost examples DIR")
        return
    try:
        written = copy_examples(dest, force=force)
    except SpecError as exc:
        raise fail(str(exc)) from None
    console.print(
        f"copied {len(written)} specs into {dest}/: {', '.join(p.stem for p in written)}",
        highlight=False,
    )


@app.command("list")
def list_specs(
    directory: Annotated[Path, typer.Argument(help="Folder of specs.")] = Path("experiments"),
    out: OutOpt = Path("results"),
    cache: CacheOpt = Path(".sensecost/cache"),
) -> None:
    """List the specs in a folder and whether their results are complete, partial or missing."""
    from sensecost.experiment import SpecError
    from sensecost.experiment.examples import spec_folder
    from sensecost.pipeline import plan
    from sensecost.pipeline.session import cache_state

    folder = spec_folder(directory)
    if folder is None:
        raise fail(f"{directory}: no such folder")
    directory = folder
    table = Table("spec", "name", "runs", "cached", "status", "outputs")
    for f in sorted(directory.glob("*.yaml")):
        try:
            p = plan(f, out=out)
            state = cache_state(p, cache)
            has_out = (p.out_dir / "manifest.json").exists()
        except SpecError as exc:
            reason = str(exc).replace(f"{f}, ", "").replace(f"{f}: ", "")  # the row says
            reason = reason if len(reason) <= 160 else reason[:157] + "..."
            status = f"[red]invalid[/]: {escape(reason)}"
            table.add_row(escape(str(f)), "-", "-", "-", status, "-")
            continue
        except Exception as exc:  # one bad file never hides the others
            reason = escape(f"{type(exc).__name__}: {exc}")
            table.add_row(escape(str(f)), "-", "-", "-", f"[red]error[/]: {reason}", "-")
            continue
        stored = state.stored
        status = "complete" if stored == state.total else ("partial" if stored else "missing")
        if state.corrupt:
            status += f" ({state.corrupt} corrupt)"
        table.add_row(
            escape(str(f)),
            escape(p.name),
            str(state.total),
            str(stored),
            status,
            escape(str(p.out_dir)) if has_out else "-",
        )
    console.print(fitted(table, ids=("spec", "name")))
    console.print(
        "cached: files whose zip directory is whole; their arrays are checked (CRC) when a "
        "run loads them, and a damaged one is recomputed.",
        style="dim",
        highlight=False,
    )


@app.command()
def reproduce(
    experiments: Annotated[
        Path,
        typer.Option(
            help="Folder of specs to run (without an experiments/ folder here: the shipped "
            "examples)."
        ),
    ] = Path("experiments"),
    jobs: JobsOpt = None,
    out: OutOpt = Path("results"),
    cache: CacheOpt = Path(".sensecost/cache"),
    episodes: EpisodesOpt = None,
    seeds: SeedsOpt = None,
    study: Annotated[
        bool,
        typer.Option(
            "--study/--no-study",
            help="Compute the readings study's runs too (its screen and confirmations: "
            "what ``make study`` does). Without it, a study is rebuilt from the cache when "
            "every run it needs is there, and otherwise left as last published.",
        ),
    ] = False,
) -> None:
    """Run every spec in EXPERIMENTS, then write each experiment's outputs and the README
    (what ``make figures`` does; ``make study`` adds ``--study``).

    Runs in the cache are not recomputed and outputs that are up to date are not
    rewritten. OUT/README.md (OUT/README+<overrides>.md with --episodes or --seeds) is
    rendered only when one of its inputs changed (results folders, analysis code), and
    written only when its text did, so a second run on a clean tree changes no file.
    """
    import time

    from sensecost.experiment.examples import spec_folder
    from sensecost.pipeline import cache_status, run_plan
    from sensecost.pipeline.outputs import experiment_outputs
    from sensecost.pipeline.session import output_folder
    from sensecost.report.readme import Experiment, write_readme

    t0 = time.perf_counter()
    folder = spec_folder(experiments)
    if folder is not None and folder != experiments:
        console.print(f"no {experiments}/ here: running the shipped examples ({folder})")
    files = sorted(folder.glob("*.yaml")) if folder else []
    if not files:
        raise fail(f"no spec files (*.yaml) in {experiments}/")
    from sensecost.experiment import SpecError
    from sensecost.pipeline.outputs import fresh_results
    from sensecost.pipeline.plans import check_unique_names

    try:
        check_unique_names(files)
    except SpecError as exc:
        raise fail(str(exc)) from None
    quick = {k: v for k, v in (("episodes", episodes), ("seeds", seeds)) if v is not None}
    done = []

    def results_of(p):
        """The plan's Results: its missing runs computed first (failures end the command)."""
        stored, total = cache_status(p, cache)
        computed = 0
        if stored < total:
            _print_matrix(p, cache)
            result = run_plan(p, cache=cache, jobs=jobs, tidy=False)
            r = result.report
            done = ("computed", "recomputed-corrupt")
            computed = len({o.task.key for o in r.outcomes if o.status in done})
            for o in r.failed:
                err_console.print(f"[red]failed:[/] {o.task.label}: {o.error}", highlight=False)
            if r.interrupted:
                err_console.print("interrupted: finished runs are kept; rerun to continue.")
                raise typer.Exit(code=130)
            if r.failed:
                raise fail(
                    f"{p.spec_file}: {len(r.failed)} run(s) failed; the report needs every run"
                )
            if result.output_error:
                raise fail(result.output_error)
            outcome = result.results
        else:
            try:
                outcome = experiment_outputs(p, cache)
            except OSError as exc:
                raise fail(f"could not write the outputs in {p.out_dir}: {exc}") from None
        distinct = len({t.key for t in p.tasks})  # a run that points share counted once
        console.print(
            f"{p.name}: {distinct} runs ({computed} computed); outputs in {p.out_dir}/ "
            f"({time.perf_counter() - t0:.1f} s)",
            highlight=False,
        )
        return outcome

    from sensecost.pipeline.study import NotCached, PublishedStudy, check_study
    from sensecost.pipeline.study import study as run_study
    from sensecost.report.claims import report_of

    def cached_only(p):
        """A study's plan without --study: its Results if every run is in the cache."""
        stored, total = cache_status(p, cache)
        if stored < total:
            raise NotCached(f"{p.name}: {total - stored:,} of {total:,} runs")
        return results_of(p)

    def not_cached(f, p_out: Path, why: str) -> None:
        console.print(
            f"{f.stem}: the readings study needs runs that are not in the cache ({why}); "
            "`make study` (sensecost reproduce --study) computes them. Its README section "
            "is kept as last published.",
            highlight=False,
        )
        stub = PublishedStudy.of(f, p_out)
        if stub is not None:
            done.append(Experiment(stub.path, stub))

    for f in files:
        fresh = fresh_results(f, out, cache, overrides=quick)
        if fresh is not None:  # up to date: found without planning the spec
            done.append(Experiment(fresh.path, fresh))
            console.print(f"{fresh.name}: up to date in {fresh.path}/", highlight=False)
            continue
        p = _plan(f, out, episodes, seeds)
        ranked = p.points[0].spec.report is not None and p.points[0].spec.report.rank is not None
        if ranked and study:
            try:  # a study that could not be completed is refused before anything runs
                check_study(p.points[0].spec, p.points[0].spec.report, folder)
            except SpecError as exc:
                raise fail(f"{f}: {exc}") from None
        if ranked and not study:
            try:
                done.append(Experiment(p.out_dir, cached_only(p)))
            except NotCached as exc:
                not_cached(f, p.out_dir, str(exc))
            continue
        done.append(Experiment(p.out_dir, results_of(p)))
    for exp in list(done):
        report = report_of(exp.results)
        if isinstance(exp.results, PublishedStudy) or report is None or report.rank is None:
            continue
        try:
            written = run_study(
                exp.results, report, folder, results_of if study else cached_only, quick
            )
        except NotCached as exc:
            done.remove(exp)
            not_cached(
                Path(exp.results.manifest.get("spec_file", exp.folder.name)), exp.folder, str(exc)
            )
            continue
        state = "written" if written else "up to date"
        console.print(f"{exp.results.name}: ranked study {state} in {exp.folder}/", highlight=False)
    command = (
        "sensecost reproduce"
        + (f" --episodes {episodes}" if episodes else "")
        + (f" --seeds {seeds}" if seeds else "")
    )
    path = out / f"{output_folder('README', quick)}.md"
    try:
        written = write_readme(done, path, command, experiments_dir=str(folder))
    except OSError as exc:
        raise fail(f"could not write {path}: {exc}") from None
    state = "written" if written else "up to date, not rewritten"
    console.print(f"report: {path} ({state}; {time.perf_counter() - t0:.1f} s)", highlight=False)


INTERRUPTED = (
    "interrupted: every finished run is kept in the cache; rerun the same command to finish."
)


def _internal_error(exc: BaseException) -> None:
    err_console.print(
        f"[bold red]internal error[/] (a bug in sensecost, not in your input): "
        f"{escape(type(exc).__name__)}: {escape(str(exc))}. Every run computed so far is "
        "stored in the cache. Please report this with the command line; "
        "SENSECOST_DEBUG=1 shows the traceback.",
        highlight=False,
        soft_wrap=True,
    )


def _guarded(command):
    """``command`` with every exception turned into a message and an exit code: user
    errors (a spec, a folder that cannot be written, a backend that cannot be used) exit
    2, Ctrl-C 130, anything else (a bug) 1 with one paragraph instead of a traceback."""
    import functools

    @functools.wraps(command)
    def guarded(*args, **kwargs):
        from typer.exceptions import TyperException

        from sensecost.experiment import SpecError
        from sensecost.run.execute import BackendError
        from sensecost.run.store import NotWritable

        try:
            return command(*args, **kwargs)
        except (typer.Exit, typer.Abort, TyperException):  # exits and usage errors
            raise
        except KeyboardInterrupt:
            err_console.print(INTERRUPTED, highlight=False)
            raise typer.Exit(code=130) from None
        except (SpecError, NotWritable, BackendError) as exc:
            raise fail(str(exc)) from None
        except BrokenPipeError:
            raise
        except Exception as exc:
            import os

            if os.environ.get("SENSECOST_DEBUG"):
                raise
            _internal_error(exc)
            raise typer.Exit(code=1) from None

    return guarded


for _info in app.registered_commands:
    _info.callback = _guarded(_info.callback)


class _PipeSafe:
    """A text stream that goes quiet once its reader has gone (a closed pipe, as after
    ``| head -n 1``) instead of raising: the command goes on computing and storing."""

    def __init__(self, stream):
        self._stream = stream
        self._closed = False

    def write(self, text: str) -> int:
        if not self._closed:
            try:
                self._stream.write(text)
            except (BrokenPipeError, ValueError):
                self._closed = True
        return len(text)

    def flush(self) -> None:
        if not self._closed:
            try:
                self._stream.flush()
            except (BrokenPipeError, ValueError):
                self._closed = True

    def isatty(self) -> bool:
        return not self._closed and self._stream.isatty()

    def fileno(self) -> int:
        return self._stream.fileno()

    @property
    def encoding(self) -> str:
        return getattr(self._stream, "encoding", "utf-8")


def main() -> None:
    """Console entry point: the Typer app, where nothing ends in a traceback.

    Exit codes: 0 success, 1 a run failed (the others finished) or an internal error, 2
    bad input (spec, options, folders, backend), 130 Ctrl-C (finished runs are kept: the
    cache is written atomically, run by run). Typer turns usage errors into exit 2 and
    Ctrl-C into 130; the commands' own errors are handled by ``_guarded``.

    The process ends with ``os._exit`` once its output is flushed: every file is closed
    by then, and tearing down numba's compiled kernels and the imported libraries costs
    up to a second, which Ctrl-C must not wait for.
    """
    import os
    import signal
    import sys

    def stop(signum, frame):  # SIGTERM and SIGHUP stop as Ctrl-C does: finished runs kept
        raise KeyboardInterrupt

    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), stop)
    console.file = _PipeSafe(sys.stdout)  # `sensecost run SPEC | head -n 1` still runs
    err_console.file = _PipeSafe(sys.stderr)
    try:
        app()
        code = 0
    except SystemExit as exc:
        if isinstance(exc.code, int) or exc.code is None:
            code = exc.code or 0
        else:  # sys.exit("message")
            print(exc.code, file=sys.stderr)
            code = 1
    except KeyboardInterrupt:
        err_console.print(INTERRUPTED, highlight=False)
        code = 130
    except Exception as exc:
        if os.environ.get("SENSECOST_DEBUG"):
            raise
        _internal_error(exc)
        code = 1
    import contextlib

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):  # a closed pipe: nothing more can be said
            stream.flush()
    os._exit(code)


if __name__ == "__main__":
    main()
