"""Aggregated tables of an experiment: summary rows, tidy curves, the thesis-layout table.

Everything here is a pure function of ``Group`` objects (``collect.py``) and the DP
solver; writing files is ``report.py``'s job.
"""

from __future__ import annotations

import json
from functools import lru_cache

import numpy as np
import pandas as pd

from sensecost.analysis import stats
from sensecost.analysis.collect import Group
from sensecost.analysis.thesis import thesis_value
from sensecost.solve import fewest_decisions, optimal_values, shortest_path

#: Rolling window (training episodes) of the learning curves.
CURVE_WINDOW = 100
#: Points per curve in curves.csv (down-sampled so the file stays small).
CURVE_POINTS = 100
#: Fractions of the DP optimum that define "learning speed".
SPEED_FRACTIONS = (0.5, 0.9)
CURVE_METRICS = ("ext_return", "decisions", "steps")


def _env_mdp(frozen: str):
    from sensecost.envs.spec import compile_config

    return compile_config(frozen)


@lru_cache(maxsize=1024)
def _optimal_return(frozen: str, horizon: int) -> float:
    """Optimal expected extrinsic return from the start distribution, undiscounted."""
    mdp = _env_mdp(frozen)
    values, _ = optimal_values(mdp, k_max=1, cost=0.0, gamma=1.0, horizon=horizon)
    return float(values[horizon, mdp.start_states] @ mdp.start_prob)


@lru_cache(maxsize=1024)
def _shortest(frozen: str, horizon: int):
    return shortest_path(_env_mdp(frozen), horizon=horizon)


@lru_cache(maxsize=1024)
def _fewest(frozen: str, k_max: int, horizon: int):
    return fewest_decisions(_env_mdp(frozen), k_max=k_max, horizon=horizon)[0]


def dp_limits(group: Group) -> dict:
    """Exact figures for the group's env and agent settings (``sensecost.solve``).

    ``limit_return``: the optimal expected extrinsic return, undiscounted (gamma 1; the
    unit of the measured rewards). ``limit_steps``: the fewest environment steps that can
    reach the goal. ``limit_decisions``: the fewest decisions that can reach the goal
    with the agent's k_max (1 for q and amrl; for fixed, ceil(shortest path / k)).
    Each figure is computed once per env (and k_max).
    """
    env = group.config.env
    agent = group.config.agent
    frozen = json.dumps(env.config(), sort_keys=True)
    horizon = env.max_steps
    steps = _shortest(frozen, horizon)
    k_max = agent.k_max if agent.kind in ("skip", "temporl") else 1
    decisions = _fewest(frozen, k_max, horizon) if k_max > 1 else steps
    if agent.kind == "fixed" and steps is not None:
        decisions = int(np.ceil(steps / agent.k))
    return {
        "limit_return": _optimal_return(frozen, horizon),
        "limit_steps": steps,
        "limit_decisions": decisions,
    }


def thesis_columns(env: str, agent: str) -> dict:
    """The thesis' reward and steps for (env, agent), where it has them ("ours"/"q")."""
    return {
        "thesis_return": thesis_value(env, agent, "reward"),
        "thesis_steps": thesis_value(env, agent, "steps"),
    }


def eval_curve(group: Group, metric: str = "ext_return") -> np.ndarray:
    """(n_seeds, P) a metric averaged over each evaluation point's greedy episodes."""
    if metric == "success":
        return (group.eval["outcome"] == 1).mean(axis=2)
    return group.eval[metric].mean(axis=2)


def learning_speed(group: Group, target: float, seed: int = 0) -> dict:
    """First episode at which the seed-mean greedy reward reaches each fraction of
    ``target`` (the DP optimum), with a bootstrap CI over seeds."""
    out = {}
    curve = eval_curve(group)
    for frac in SPEED_FRACTIONS:
        est = stats.crossing_episode(curve, group.eval_after, frac * target, seed=seed)
        tag = f"{int(frac * 100)}"
        out[f"episodes_to_{tag}"] = est.value
        out[f"episodes_to_{tag}_ci_low"] = est.low
        out[f"episodes_to_{tag}_ci_high"] = est.high
    return out


def summary_frame(groups: list[Group], seed: int = 0) -> pd.DataFrame:
    """One row per (point, env, agent): final metrics with CIs, training averages,
    learning speed, the DP limits and the thesis' values (documented in results/README)."""
    rows = []
    for g in groups:
        limits = dp_limits(g)
        row = {"point": g.point, "env": g.env, "agent": g.agent, "kind": g.kind}
        row.update(stats.final_metrics(g.final, g.train, seed=seed))
        row.update(learning_speed(g, limits["limit_return"], seed=seed))
        row.update(limits)
        row.update(thesis_columns(g.env, g.agent))
        rows.append(row)
    return pd.DataFrame(rows)


def speedup_frame(
    groups: list[Group], baseline: str = "q", method: str = "ours", seed: int = 0
) -> pd.DataFrame:
    """Per (point, env): episodes-to-fraction of the baseline over the method's, with CI."""
    by_key = {(g.point, g.env, g.agent): g for g in groups}
    rows = []
    for (point, env, agent), g in by_key.items():
        if agent != method or (point, env, baseline) not in by_key:
            continue
        b = by_key[(point, env, baseline)]
        target = dp_limits(g)["limit_return"]
        row = {"point": point, "env": env}
        for frac in SPEED_FRACTIONS:
            est = stats.speedup(
                eval_curve(b), eval_curve(g), g.eval_after, frac * target, seed=seed
            )
            tag = f"{int(frac * 100)}"
            row[f"speedup_{tag}"] = est.value
            row[f"speedup_{tag}_ci_low"] = est.low
            row[f"speedup_{tag}_ci_high"] = est.high
        rows.append(row)
    return pd.DataFrame(rows)


def curves_frame(
    groups: list[Group], window: int = CURVE_WINDOW, n_points: int = CURVE_POINTS, seed: int = 0
) -> pd.DataFrame:
    """Tidy learning curves: point, env, agent, source, episode, metric, mean, ci_low,
    ci_high. ``source`` "train" rows are the training episodes smoothed by a trailing
    ``window``; "eval" rows are the greedy evaluations, unsmoothed."""
    frames = []
    for g in groups:
        for source in ("train", "eval"):
            for metric in (*CURVE_METRICS, "success"):
                if source == "train":
                    values = (g.train["outcome"] == 1) if metric == "success" else g.train[metric]
                    curve = stats.curve_band(
                        values.astype(float), window=window, n_points=n_points, seed=seed
                    )
                else:
                    if len(g.eval_after) == 0:
                        continue
                    curve = stats.curve_band(
                        eval_curve(g, metric),
                        window=1,
                        n_points=n_points,
                        episodes=g.eval_after,
                        seed=seed,
                    )
                frames.append(
                    pd.DataFrame(
                        {
                            "point": g.point,
                            "env": g.env,
                            "agent": g.agent,
                            "source": source,
                            "episode": curve.x,
                            "metric": metric,
                            "mean": curve.mean,
                            "ci_low": curve.low,
                            "ci_high": curve.high,
                        }
                    )
                )
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _fmt(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return "–"
    if isinstance(x, float) and np.isinf(x):
        return "never"
    return f"{x:.{digits}f}"


def _ci(row, key, digits=3) -> str:
    return (
        f"{_fmt(row[f'{key}_mean'], digits)} "
        f"[{_fmt(row[f'{key}_ci_low'], digits)}, {_fmt(row[f'{key}_ci_high'], digits)}]"
    )


def thesis_table(summary: pd.DataFrame, title: str, agents=("q", "ours")) -> str:
    """Markdown laid out like Tables 4.1 and 4.2: (a) rewards, (b) steps; ours beside the
    thesis' and the DP limit. Steps are environment steps for q, decisions for the rest,
    as in the thesis. Ours = final greedy evaluation (100 episodes per seed), mean and
    95% bootstrap CI over seeds; "train" = mean of the last 100 training episodes."""
    s = summary[summary.point == ""] if "point" in summary else summary
    lines = [f"**{title}**", ""]
    head = (
        "| env | "
        + " | ".join(f"{a} (ours) | {a} train | {a} thesis" for a in agents)
        + " | limit |"
    )
    sep = "|---|" + "---|" * (3 * len(agents) + 1)
    for part, metric in (("(a) Average rewards", "return"), ("(b) Average steps", "steps")):
        lines += [part, "", head, sep]
        for env in dict.fromkeys(s.env):
            cells = [env]
            limit = None
            for a in agents:
                hit = s[(s.env == env) & (s.agent == a)]
                if hit.empty:
                    cells += ["–"] * 3
                    continue
                r = hit.iloc[0]
                if metric == "return":
                    cells += [
                        _ci(r, "return"),
                        _fmt(r["train_return_mean"]),
                        _fmt(r["thesis_return"]),
                    ]
                    limit = _fmt(r["limit_return"])
                else:
                    key = "steps" if r["kind"] == "q" else "decisions"
                    cells += [
                        _ci(r, key, 2),
                        _fmt(r[f"train_{key}_mean"], 2),
                        _fmt(r["thesis_steps"], 2),
                    ]
                    lim = [
                        f"{r['limit_steps']} steps"
                        if r["kind"] == "q"
                        else f"{r['limit_decisions']} decisions"
                    ]
                    limit = (limit + ", " if limit else "") + lim[0]
            cells.append(limit or "–")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def thesis_distance(summary: pd.DataFrame) -> pd.DataFrame:
    """Per point: mean absolute difference from the thesis' table cells, for rewards and
    for steps, under two protocols: final greedy evaluation, and the mean of the last
    100 training episodes. Only cells the thesis reports enter (q and ours)."""
    rows = []
    for point, s in summary.groupby("point", sort=False):
        s = s[s.thesis_return.notna()]
        if s.empty:
            continue
        steps_key = np.where(s.kind == "q", "steps", "decisions")
        greedy_steps = np.where(steps_key == "steps", s.steps_mean, s.decisions_mean)
        train_steps = np.where(steps_key == "steps", s.train_steps_mean, s.train_decisions_mean)
        rows.append(
            {
                "point": point,
                "cells": len(s),
                "reward_mad_greedy": float(np.mean(np.abs(s.return_mean - s.thesis_return))),
                "reward_mad_train": float(np.mean(np.abs(s.train_return_mean - s.thesis_return))),
                "steps_mad_greedy": float(np.mean(np.abs(greedy_steps - s.thesis_steps))),
                "steps_mad_train": float(np.mean(np.abs(train_steps - s.thesis_steps))),
            }
        )
    return pd.DataFrame(rows)
