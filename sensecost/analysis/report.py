"""The reproduction report: per-experiment tables and figures, and ``results/README.md``.

``sensecost reproduce`` (what ``make figures`` runs) hands each experiment's runs to
``report_experiment``, which writes into ``results/<experiment>/``:

- ``summary.csv``: one row per (point, env, agent); columns documented in
  ``SUMMARY_COLUMNS`` and in results/README.md;
- ``speedup.csv``: learning speed of ours over Q per (point, env), with CIs;
- ``curves.csv``: tidy learning curves (point, env, agent, source, episode, metric,
  mean, ci_low, ci_high), down-sampled to ``tables.CURVE_POINTS`` points per curve;
- ``table.md``: the thesis-layout table (cliff and zigzag experiments);
- the figures as PNG, and the extra tables of ``beyond_report``;

and ``write_readme`` assembles ``results/README.md`` from them.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from sensecost.analysis import beyond_report, figures, tables
from sensecost.analysis.collect import Group, collect
from sensecost.runner.outputs import git_state, write_atomic, write_csv
from sensecost.runner.session import Plan

#: summary.csv columns and what they hold (also rendered into results/README.md).
SUMMARY_COLUMNS = {
    "point": "sweep point or variant label ('' for none)",
    "env": "env label",
    "agent": "agent label",
    "kind": "agent kind (q, skip, fixed)",
    "n_seeds": "seeds aggregated",
    "return_mean": "final greedy extrinsic return: mean over seeds of each seed's mean "
    "over its final greedy episodes",
    "return_ci_low": "95% bootstrap CI (BCa over seeds) of return_mean, low end",
    "return_ci_high": "... high end",
    "return_iqm": "interquartile mean over seeds of the per-seed final return",
    "success_rate": "fraction of final greedy episodes that reach a goal (seed mean)",
    "decisions_mean": "final greedy decisions per episode (seed mean), with _ci_low/_ci_high",
    "steps_mean": "final greedy environment steps per episode (seed mean), with CIs",
    "train_return_mean": "mean extrinsic return of the last 100 training episodes (the "
    "other protocol the thesis may have used), with CIs",
    "train_decisions_mean": "decisions per episode over the last 100 training episodes",
    "train_steps_mean": "environment steps per episode over the last 100 training episodes",
    "episodes_to_50": "first evaluation episode at which the seed-mean greedy return "
    "reaches 0.5 of the DP optimum (inf: never), with a bootstrap CI",
    "episodes_to_90": "the same for 0.9 of the optimum",
    "limit_return": "DP: optimal expected extrinsic return (undiscounted, horizon max_steps)",
    "limit_steps": "DP: fewest environment steps that can reach the goal",
    "limit_decisions": "DP: fewest decisions that can reach the goal with this agent's k",
    "thesis_return": "the thesis' reward for this cell (Tables 4.1, 4.2), where it has one",
    "thesis_steps": "the thesis' steps (env steps for Q, decisions for ours)",
}

FIGURE_SPECS = {
    # experiment -> (figure number, envs, trajectory map)
    "cliff": ("4.2", ["cliff1", "cliff1-stochastic", "cliff2", "cliff2-stochastic"], "cliff1"),
    "zigzag": (
        "4.4",
        ["zigzag1", "zigzag1-stochastic", "zigzag2", "zigzag2-stochastic"],
        "zigzag2",
    ),
}
TRAJECTORY_FIGURE = {"cliff": "4.3", "zigzag": "4.5"}
#: curves.csv is written for experiments with at most this many (point, env, agent)
#: groups and no variants.
MAX_CURVE_GROUPS = 64
SWEEP_FIGURE = {"cliff2_cost": "4.6a", "cliff2_kmax": "4.6b"}


@dataclass
class ExperimentReport:
    """What ``report_experiment`` computed and wrote for one experiment."""

    name: str
    plan: Plan
    groups: list[Group]
    summary: pd.DataFrame
    speedups: pd.DataFrame
    files: dict[str, Path] = field(default_factory=dict)
    #: experiment-specific tables and figures (``beyond_report.extra_outputs``)
    extra: dict = field(default_factory=dict)


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=figures.DPI)
    return path


def _trajectory_figure(groups: list[Group], env: str, stochastic: str) -> Figure | None:
    """Q deterministic, ours deterministic, ours stochastic (Figures 4.3 and 4.5)."""
    wanted = [
        (env, "q", "Q-learning (k = 1), deterministic"),
        (env, "ours", "ours (k_max = 7), deterministic"),
        (stochastic, "ours", "ours (k_max = 7), stochastic"),
    ]
    by_key = {(g.env, g.agent): g for g in groups if g.point == ""}
    panels = [(by_key[(e, a)], title) for e, a, title in wanted if (e, a) in by_key]
    if not panels:
        return None
    fig = Figure(figsize=(5.2 * len(panels), 3.9), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (g, title) in zip(axes, panels, strict=True):
        i = figures.median_seed(g)
        mdp = g.config.env.mdp()
        figures.plot_trajectories(
            mdp,
            g.records[i],
            g.visits[i],
            ax=ax,
            title=f"{title}\n{g.env}, seed {g.seeds[i]} (median return)",
        )
    return fig


def report_experiment(
    p: Plan, cache: Path, seed: int = 0, results: dict | None = None
) -> ExperimentReport:
    """Aggregate one experiment's runs (``results`` first, then the cache) and write its
    tables and figures."""
    out = p.out_dir
    groups = collect(p.tasks, cache, results)
    summary = tables.summary_frame(groups, seed=seed)
    speedups = tables.speedup_frame(groups, seed=seed)
    rep = ExperimentReport(p.name, p, groups, summary, speedups)
    write_csv(out / "summary.csv", summary)
    rep.files["summary"] = out / "summary.csv"
    if not speedups.empty:
        write_csv(out / "speedup.csv", speedups)
        rep.files["speedup"] = out / "speedup.csv"
    if not p.points[0].spec.variants and len(groups) <= MAX_CURVE_GROUPS:
        # Variant studies (the ablations: 128 groups) and many-map studies are read through
        # their tables; their curves would be most of the committed results' size and of
        # the report's time.
        write_csv(out / "curves.csv", tables.curves_frame(groups, seed=seed))
        rep.files["curves"] = out / "curves.csv"
    name = p.name
    if name in FIGURE_SPECS:
        number, envs, traj_env = FIGURE_SPECS[name]
        write_atomic(out / "table.md", tables.thesis_table(summary, f"Table for {name}"))
        rep.files["table"] = out / "table.md"
        fig = figures.learning_curves_figure(
            [g for g in groups if g.point == ""],
            envs,
            suptitle=f"Figure {number}: learning curves, mean over {groups[0].n_seeds} seeds "
            f"(rolling {tables.CURVE_WINDOW} episodes, 95% bootstrap band)",
        )
        rep.files["curves_png"] = _save(fig, out / f"fig{number.replace('.', '_')}_curves.png")
        fig = _trajectory_figure(groups, traj_env, f"{traj_env}-stochastic")
        if fig is not None:
            number = TRAJECTORY_FIGURE[name]
            rep.files["trajectories_png"] = _save(
                fig, out / f"fig{number.replace('.', '_')}_trajectories.png"
            )
        fig = figures.plot_final_decisions(summary)
        rep.files["decisions_png"] = _save(fig, out / "final_decisions.png")
    elif name in beyond_report.EXPERIMENTS:
        rep.extra = beyond_report.extra_outputs(name, groups, out, seed=seed)
    elif name in SWEEP_FIGURE:
        number = SWEEP_FIGURE[name]
        swept = [g for g in groups if g.agent == "ours"]
        envs = list(dict.fromkeys(g.env for g in swept))
        fig = figures.learning_curves_figure(
            swept,
            envs,
            label_by="point",
            suptitle=f"Figure {number}: ours on {', '.join(envs)}, mean over "
            f"{swept[0].n_seeds} seeds (rolling {tables.CURVE_WINDOW} episodes)",
        )
        rep.files["curves_png"] = _save(fig, out / f"fig{number.replace('.', '_')}_sweep.png")
    return rep


# --- results/README.md ---------------------------------------------------------------


def _f(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return "–"
    if isinstance(x, float) and np.isinf(x):
        return "never"
    if isinstance(x, float | np.floating):
        return f"{x:.{digits}f}"
    return str(x)


def _md_table(frame: pd.DataFrame, columns: dict[str, str], digits=3) -> str:
    head = "| " + " | ".join(columns.values()) + " |"
    sep = "|" + "---|" * len(columns)
    rows = [
        "| " + " | ".join(_f(r[c], digits) for c in columns) + " |" for _, r in frame.iterrows()
    ]
    return "\n".join([head, sep, *rows])


def _img(rep: ExperimentReport, key: str, root: Path, alt: str) -> str:
    if key not in rep.files:
        return ""
    return f"![{alt}]({rep.files[key].relative_to(root).as_posix()})"


def _speed_cell(row, tag) -> str:
    return (
        f"{_f(row[f'speedup_{tag}'], 2)} [{_f(row[f'speedup_{tag}_ci_low'], 2)}, "
        f"{_f(row[f'speedup_{tag}_ci_high'], 2)}]"
    )


def _speed_table(rep: ExperimentReport) -> str:
    if rep.speedups.empty:
        return ""
    s = rep.summary.set_index(["point", "env", "agent"])
    rows = []
    for _, r in rep.speedups.iterrows():
        q = s.loc[(r.point, r.env, "q")]
        o = s.loc[(r.point, r.env, "ours")]
        rows.append(
            {
                "env": r.env,
                "q50": q.episodes_to_50,
                "o50": o.episodes_to_50,
                "s50": _speed_cell(r, "50"),
                "q90": q.episodes_to_90,
                "o90": o.episodes_to_90,
                "s90": _speed_cell(r, "90"),
            }
        )
    return _md_table(
        pd.DataFrame(rows),
        {
            "env": "env",
            "q50": "Q: episodes to 50%",
            "o50": "ours: episodes to 50%",
            "s50": "speed-up [95% CI]",
            "q90": "Q: episodes to 90%",
            "o90": "ours: episodes to 90%",
            "s90": "speed-up [95% CI]",
        },
        digits=0,
    )


def _sweep_table(rep: ExperimentReport) -> str:
    s = rep.summary[rep.summary.agent == "ours"].sort_values("env", kind="stable").copy()
    for col in ("episodes_to_50", "episodes_to_90"):
        s[col] = [
            f"{v:.0f}" if np.isfinite(v) else ("never" if np.isinf(v) else "–") for v in s[col]
        ]
    return _md_table(
        s,
        {
            "env": "env",
            "point": "point",
            "return_mean": "final return",
            "success_rate": "success",
            "decisions_mean": "decisions",
            "steps_mean": "env steps",
            "train_return_mean": "last-100 training return",
            "episodes_to_50": "episodes to 50%",
            "episodes_to_90": "episodes to 90%",
        },
    )


def build_readme(reports: dict[str, ExperimentReport], root: Path, meta: dict) -> str:
    """results/README.md: every table and figure beside the thesis, and the account."""
    from sensecost.analysis import narrative

    parts = [
        "# sensecost: the thesis' chapter 4, reproduced",
        "",
        f"Generated by `{meta['command']}` from commit `{meta['commit']}`"
        f"{' (with uncommitted changes)' if meta.get('dirty') else ''} on {meta['date']}; "
        f"{meta['runs']} runs (wall time at the end). Every number on this page comes from "
        "these runs; nothing is typed in except "
        "the thesis' own values (`sensecost/data/thesis_values.csv`, from its Tables 4.1 "
        "and 4.2).",
        "",
        narrative.protocol(),
        "",
    ]
    for name, title, number in (
        ("cliff", "Cliff: Table 4.1, Figures 4.2 and 4.3", "4.1"),
        ("zigzag", "ZigZag: Table 4.2, Figures 4.4 and 4.5", "4.2"),
    ):
        rep = reports.get(name)
        if rep is None:
            continue
        parts += [
            f"## {title}",
            "",
            f"Table {number}, ours beside the thesis'. Cells: final greedy evaluation "
            "(mean over 20 seeds of 100 greedy episodes each) with its 95% bootstrap CI; "
            "'train': the mean of the last 100 training episodes; 'thesis': the thesis' "
            "value; 'limit': the exact optimum from the DP solver.",
            "",
            tables.thesis_table(rep.summary, f"Table {number}"),
            "",
            _img(rep, "curves_png", root, f"Figure {FIGURE_SPECS[name][0]}"),
            "",
            narrative.curves_caption(name),
            "",
            _img(rep, "trajectories_png", root, f"Figure {TRAJECTORY_FIGURE[name]}"),
            "",
            narrative.trajectories_caption(rep),
            "",
            _img(rep, "decisions_png", root, "final decisions"),
            "",
            "Learning speed: the first evaluation at which the seed-mean greedy return "
            "reaches 50% and 90% of the DP optimum, and the speed-up of ours over Q "
            "(Q's episodes / ours; bootstrap CI over seeds; 'never' when the mean curve "
            "never gets there).",
            "",
            _speed_table(rep),
            "",
        ]
    for name, title in (
        ("cliff2_cost", "Figure 4.6a: the intrinsic reward c"),
        ("cliff2_kmax", "Figure 4.6b: the maximum skip k_max"),
    ):
        rep = reports.get(name)
        if rep is None:
            continue
        parts += [
            f"## {title}",
            "",
            narrative.sweep_intro(name),
            "",
            _img(rep, "curves_png", root, title),
            "",
            _sweep_table(rep),
            "",
        ]
    rep = reports.get("ablations")
    if rep is not None:
        dist = tables.thesis_distance(rep.summary)
        parts += [
            "## Why the numbers differ: ablations",
            "",
            narrative.ablations_intro(),
            "",
            _md_table(
                dist,
                {
                    "point": "setting",
                    "reward_mad_greedy": "reward MAD, greedy",
                    "reward_mad_train": "reward MAD, training",
                    "steps_mad_greedy": "steps MAD, greedy",
                    "steps_mad_train": "steps MAD, training",
                },
            ),
            "",
            narrative.ablations_verdict(dist, rep.summary),
            "",
            "Per setting, the final greedy reward and steps of every cell "
            "(`results/ablations/summary.csv` has everything):",
            "",
            narrative.ablation_grid(rep.summary),
            "",
        ]
    parts += ["## What holds, what does not, and why", "", narrative.claims(reports), ""]
    if any(n in reports for n in beyond_report.EXPERIMENTS):
        parts += [beyond_report.section(reports, root), "", beyond_report.evidence(reports), ""]
    parts += [
        "## Files",
        "",
        narrative.files_section(SUMMARY_COLUMNS),
        "",
    ]
    return "\n".join(parts)


def write_readme(
    reports: dict[str, ExperimentReport], root: Path, command: str, timing: dict | None = None
) -> Path:
    """Write ``root/README.md`` from the experiments' reports; returns its path.

    ``timing``: {"started" (a ``time.perf_counter`` value), "computed", "cached",
    "cores"} of the invocation that produced the runs; the wall time from "started" to
    the writing of the README is stated at its end.
    """
    import time

    git = git_state(outputs=root)
    date = subprocess.run(
        ["date", "-u", "+%Y-%m-%d %H:%M UTC"], capture_output=True, text=True
    ).stdout.strip()
    meta = {
        "command": command,
        "commit": (git["commit"] or "unknown")[:12],
        "dirty": git["dirty"],
        "date": date,
        "runs": sum(len(r.plan.tasks) for r in reports.values()),
    }
    text = build_readme(reports, root, meta)
    if timing is not None:
        seconds = time.perf_counter() - timing["started"]
        text += (
            "\n## Wall time\n\n"
            f"This report's `{command}` took {seconds:.0f} s on this machine "
            f"({timing.get('cores', '?')} cores): {timing['computed']} runs computed, "
            f"{timing['cached']} taken from the cache, then the tables and figures.\n"
        )
    path = root / "README.md"
    write_atomic(path, text)
    return path
