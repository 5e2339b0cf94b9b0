"""Analyses beyond the per-group summary, over the frames of ``frame.py``, for any spec.

- ``costs_table``: every agent on the same footing: the return net of a price per
  observation (the "costed return"), with decisions and observations beside it.
- ``speed_table``: TempoRL's learning-speed metrics (Biedenkapp et al., ICML 2021):
  the area under the greedy learning curve normalised over the reward range as TempoRL
  normalises it, decisions per evaluation episode over the run, episodes to half the
  curve's maximum, and the speed-up over a baseline agent (docs/design.md, "TempoRL's
  metrics", says where each definition comes from).
- ``task_scores``, ``aggregate_table``, ``improvement_table``, ``profile_table``: scores
  across many envs (tasks) normalised by each env's DP optimum, aggregated as Agarwal et
  al. (NeurIPS 2021) recommend: IQM with a stratified bootstrap, probability of
  improvement, performance profiles (``stats`` computes them).

Which of them an experiment gets follows from its structure (``analyses``), or from its
spec's ``report:`` block. Units: returns are undiscounted extrinsic returns per episode;
decisions and observations counts per episode; "episode" columns training episodes.
Every bootstrap resamples seeds (runs), is seeded by ``seed`` and gives 95% intervals.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from sensecost.analysis import stats
from sensecost.analysis.frame import GROUP
from sensecost.analysis.summary import (
    LIMIT_COLUMNS,
    SUMMARY_METRICS,
    eval_matrices,
    mean_ci,
    put_ci,
)

#: Trailing window (evaluation points) that smooths the greedy curve before the
#: half-maximum crossing of ``speed_table``.
SPEED_WINDOW = 10
#: The range of an episode's return over which TempoRL normalises its AUC: a pit's -1 to
#: the goal's +1 (automl/TabularTempoRL, utils/plotting.py, ``plot_rewards``: the AUC is
#: the mean of ``(rewards + 1) / 2``).
TEMPORL_REWARD_RANGE = (-1.0, 1.0)
#: Score at or above which a run counts as "near optimal" in ``aggregate_table``.
NEAR_OPTIMAL = 0.9
#: Thresholds of ``profile_table`` (normalised score).
PROFILE_TAUS = np.linspace(0.0, 1.2, 61)
#: An experiment with at least this many envs with a positive DP optimum gets the
#: aggregates across envs.
AGGREGATE_MIN_ENVS = 10


def costed_column(obs_cost: float) -> str:
    """Column name of the costed return at ``obs_cost``: ``costed_0``, ``costed_0.01``."""
    return f"costed_{float(obs_cost):g}"


def _ids(summary: pd.DataFrame | None, rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` (keyed by point, env, agent) with the summary's id and settings columns in
    front, so that every table carries the swept values and agent settings."""
    if summary is None or summary.empty:
        return rows

    skip = {"n_seeds", *LIMIT_COLUMNS}
    skip.update(c for m in SUMMARY_METRICS for c in (m, f"{m}_ci_low", f"{m}_ci_high"))
    skip.update(c for c in summary.columns if c.startswith("episodes_to_"))
    ids = summary[[c for c in summary.columns if c not in skip]]
    extra = [c for c in rows.columns if c not in GROUP]
    return ids.merge(rows, on=GROUP, how="right")[[*ids.columns, *extra]]


# ----------------------------------------------------------------------------- costs


def default_obs_costs(runs: pd.DataFrame) -> list[float]:
    """0 and every cost an agent of the experiment pays or is paid (``cost``,
    ``obs_cost``), sorted: the prices at which the costed return is worth reading."""
    costs = {0.0}
    for col in ("cost", "obs_cost"):
        if col in runs:
            costs.update(float(c) for c in runs[col].dropna())
    return sorted(costs)


def costs_table(
    runs: pd.DataFrame,
    obs_costs: Sequence[float] = (0.0, 0.01),
    summary: pd.DataFrame | None = None,
    seed: int = 0,
) -> pd.DataFrame:
    """One row per (point, env, agent): ``n_seeds``, the final greedy ``ext_return``,
    ``decisions`` and ``observations`` and, for each price c, ``costed_column(c)``: the
    return net of c per observation, ``ext_return - c * observations`` per seed, with
    95% CIs over seeds (``mean_ci``). For q, skip, fixed and temporl an observation is a
    decision; amrl decides every step and measures only some.

    Raises:
        ValueError: non-finite or repeated prices.
    """
    costs = [float(c) for c in obs_costs]
    names = [costed_column(c) for c in costs]
    if not all(np.isfinite(costs)) or len(set(names)) != len(names):
        raise ValueError(f"obs_costs must be finite and distinct, got {list(obs_costs)}")
    rows = []
    for key, g in runs.groupby(GROUP, sort=False):
        row = dict(zip(GROUP, key, strict=True))
        row["n_seeds"] = len(g)
        ext, obs = g["ext_return"].to_numpy(float), g["observations"].to_numpy(float)
        columns = [ext, g["decisions"].to_numpy(float), obs, *(ext - c * obs for c in costs)]
        triples = zip(*mean_ci(np.stack(columns, axis=1), seed), strict=True)
        for name, triple in zip(
            ["ext_return", "decisions", "observations", *names], triples, strict=True
        ):
            put_ci(row, name, tuple(float(v) for v in triple))
        rows.append(row)
    return _ids(summary, pd.DataFrame(rows))


# ----------------------------------------------------------------------------- speed


def _checked_range(reward_range) -> tuple[float, float]:
    lo, hi = (float(v) for v in reward_range)
    if not lo < hi:
        raise ValueError(f"reward_range must be (lo, hi) with lo < hi, got {reward_range}")
    return lo, hi


def normalised_auc(
    reward: np.ndarray, reward_range: tuple[float, float] = TEMPORL_REWARD_RANGE
) -> np.ndarray:
    """TempoRL's normalised AUC of greedy learning curves, per seed: the mean over the
    evaluation points of ``(R - lo) / (hi - lo)``, ``(lo, hi)`` = ``reward_range``; with
    TempoRL's range (-1, 1) that is the mean of ``(R + 1) / 2`` (automl/TabularTempoRL,
    utils/plotting.py, ``plot_rewards``), 1 = the goal from the first evaluation on, 0 =
    a pit at every evaluation. Its mean over seeds is the mean over points of the
    seed-mean normalised curve, the number TempoRL prints.

    Args:
        reward: (n_seeds, P) greedy return at each evaluation point (NaN where a seed has
            no evaluation there: left out of that seed's mean).
        reward_range: (lo, hi), lo < hi.

    Returns:
        (n_seeds,) floats; NaN for a seed with a return outside the range (the
        normalisation would not be over the range its returns take) or no evaluation.

    Raises:
        ValueError: lo >= hi.
    """
    lo, hi = _checked_range(reward_range)
    r = np.asarray(reward, dtype=float)
    r = r[None] if r.ndim == 1 else r
    out = np.full(r.shape[0], np.nan)
    finite = np.isfinite(r)
    inside = np.all(~finite | ((r >= lo) & (r <= hi)), axis=1) & finite.any(axis=1)
    scaled = np.where(finite, (r - lo) / (hi - lo), 0.0)
    counts = finite.sum(axis=1)
    out[inside] = scaled[inside].sum(axis=1) / counts[inside]
    return out


def speed_table(
    evals: pd.DataFrame,
    summary: pd.DataFrame,
    baseline: str | None,
    window: int = SPEED_WINDOW,
    seed: int = 0,
    reward_range: tuple[float, float] = TEMPORL_REWARD_RANGE,
) -> pd.DataFrame:
    """TempoRL's learning-speed metrics, one row per (point, env, agent).

    Let R be the (n_seeds, P) greedy return at each evaluation point (the mean over that
    point's evaluation episodes, the evals frame's ``ext_return``).

    - ``auc``: TempoRL's normalised AUC (``normalised_auc``): per seed, the mean over the
      P points of ``(R - lo) / (hi - lo)`` over ``reward_range`` (TempoRL's: -1 to 1);
      NaN when a seed's return leaves the range (say Taxi's; read ``auc_optimum``).
    - ``auc_optimum``: per seed, the mean over the P points of R / ``limit_return`` (the
      env's DP optimum under the agent's objective, from ``summary``): 1 = optimal from
      the first evaluation on; NaN when the optimum is not positive.
    - ``decisions``: TempoRL's "Decisions": per seed, the mean over the P points of the
      decisions per evaluation episode (the evals frame's ``decisions``; NaN when the
      frame has none). Early greedy policies that loop until the time limit count.
    - ``max_return``: the maximum of the seed-mean curve after a trailing mean over
      ``window`` points per seed (``stats.rolling_mean``; it tames curves of one
      evaluation episode per point).
    - ``half_max_episode``: the first evaluation at which that smoothed seed-mean curve
      reaches half its own maximum (``stats.crossing_episode``); NaN for a maximum <= 0.
    - ``speedup`` (rows other than the baseline's): the baseline's episodes to half its
      maximum over this row's episodes to half its own maximum, on the same (point, env)
      (``stats.speedup``; > 1: faster than the baseline). NaN without a baseline row.

    Each metric has ``_ci_low`` and ``_ci_high`` (95% bootstrap over seeds).

    Raises:
        ValueError: ``window`` < 1, or a ``reward_range`` with lo >= hi.
    """
    if window < 1:
        raise ValueError(f"window must be at least 1, got {window}")
    reward_range = _checked_range(reward_range)
    limits = {
        tuple(r[c] for c in GROUP): r["limit_return"]
        for r in summary[[*GROUP, "limit_return"]].to_dict("records")
    }
    decisions = eval_matrices(evals, "decisions") if "decisions" in evals else {}
    nan3 = (np.nan, np.nan, np.nan)
    curves: dict[tuple, tuple[np.ndarray, np.ndarray, float]] = {}
    rows = []
    for key, (reward, episodes) in eval_matrices(evals).items():
        row = dict(zip(GROUP, key, strict=True))
        row["n_seeds"] = reward.shape[0]
        auc = normalised_auc(reward, reward_range)
        put_ci(row, "auc", nan3 if np.isnan(auc).any() else mean_ci(auc, seed))
        limit = limits.get(key)
        usable = limit is not None and np.isfinite(limit) and limit > 0
        per_seed = np.nanmean(reward, axis=1) / limit if usable else None
        put_ci(row, "auc_optimum", mean_ci(per_seed, seed) if usable else nan3)
        if key in decisions:
            put_ci(row, "decisions", mean_ci(np.nanmean(decisions[key][0], axis=1), seed))
        else:
            put_ci(row, "decisions", nan3)
        smooth = stats.rolling_mean(reward, window)
        top = float(smooth.mean(axis=0).max())
        row["max_return"] = top
        if top > 0:
            est = stats.crossing_episode(smooth, episodes, 0.5 * top, seed=seed)
            put_ci(row, "half_max_episode", est)
        else:
            put_ci(row, "half_max_episode", nan3)
        put_ci(row, "speedup", nan3)
        curves[key] = (smooth, episodes, top)
        rows.append(row)
    for row in rows:
        point, env, agent = (row[c] for c in GROUP)
        base = (point, env, baseline)
        if baseline is None or agent == baseline or base not in curves:
            continue
        curve_m, ep_m, top_m = curves[(point, env, agent)]
        curve_b, ep_b, top_b = curves[base]
        if top_m <= 0 or top_b <= 0 or not np.array_equal(ep_m, ep_b):
            continue
        est = stats.speedup(curve_b - 0.5 * top_b, curve_m - 0.5 * top_m, ep_m, 0.0, seed=seed)
        put_ci(row, "speedup", est)
    return _ids(summary, pd.DataFrame(rows))


# ----------------------------------------------------------------------- across tasks


class TaskScores(dict):
    """agent -> (n_runs, n_tasks) float scores, with what the columns are.

    Attributes:
        tasks: (n_tasks,) env labels, the column order of every array.
        optimum: (n_tasks,) the DP optimum each column was divided by.
        agent_kinds: agent -> agent kind, for colours.
        skipped: env labels left out because their optimum is not positive.
    """

    def __init__(self, scores, tasks, optimum, agent_kinds=None, skipped=()):
        super().__init__(scores)
        self.tasks = tuple(tasks)
        self.optimum = np.asarray(optimum, dtype=float)
        self.agent_kinds = dict(agent_kinds or {})
        self.skipped = tuple(skipped)


def task_scores(
    per_seed: pd.DataFrame,
    summary: pd.DataFrame,
    column: str = "ext_return",
    agents: Sequence[str] | None = None,
) -> TaskScores:
    """Per-seed values over each env's DP optimum, as (n_seeds, n_tasks) per agent.

    Args:
        per_seed: one row per (env, agent, seed) of one sweep point, e.g. the runs frame
            (``column`` "ext_return": the final greedy return) or ``auc_frame``.
        summary: the summary of the same point; its ``limit_return`` of the first agent
            on each env is the optimum (one per env: the extrinsic optimum is the same
            for every agent of a one-step objective).

    Envs whose optimum is not positive are left out (``skipped``).

    Raises:
        ValueError: several points, a missing (env, agent), differing seed sets.
    """
    if per_seed["point"].nunique() > 1:
        raise ValueError("task_scores needs one sweep point; select it first")
    agents = list(dict.fromkeys(per_seed.agent)) if agents is None else list(agents)
    rows = per_seed[per_seed.agent.isin(agents)]
    tasks = list(dict.fromkeys(rows.env))
    first = summary[summary.agent == agents[0]].set_index("env")["limit_return"]
    optimum = {env: first.get(env) for env in tasks}
    kept = [
        e for e in tasks if optimum[e] is not None and np.isfinite(optimum[e]) and optimum[e] > 0
    ]
    if not kept:
        raise ValueError("no env has a positive DP optimum")
    scores, seeds = {}, None
    for agent in agents:
        table = rows[rows.agent == agent].pivot_table(
            index="seed", columns="env", values=column, aggfunc="first"
        )
        missing = [e for e in kept if e not in table.columns]
        if missing or table[kept].isna().any().any():
            raise ValueError(f"every env needs every seed of {agent}; missing on {missing[:5]}")
        if seeds is not None and not table.index.equals(seeds):
            raise ValueError(f"{agent}: seeds {list(table.index)}, not {list(seeds)}")
        seeds = table.index
        scores[agent] = table[kept].to_numpy(dtype=float) / np.array([optimum[e] for e in kept])
    kinds = {}
    if "kind" in summary:
        kinds = dict(zip(summary.agent, summary.kind, strict=True))
    skipped = [e for e in tasks if e not in kept]
    return TaskScores(scores, kept, [optimum[e] for e in kept], kinds, skipped)


def auc_frame(evals: pd.DataFrame) -> pd.DataFrame:
    """One row per (point, env, agent, seed): ``auc``, the mean greedy return over the
    run's evaluation points (divide by the optimum with ``task_scores``)."""
    out = evals.groupby([*GROUP, "seed"], sort=False, observed=True)["ext_return"].mean()
    return out.rename("auc").reset_index()


def task_kinds(env_mdps: Mapping[str, object]) -> dict[str, str]:
    """ "deterministic" or "stochastic" for each env label, from its compiled MDP (an
    action with more than one outcome makes it stochastic)."""
    return {
        env: "stochastic" if bool(np.any(mdp.n_outcomes > 1)) else "deterministic"
        for env, mdp in env_mdps.items()
    }


def _subsets(scores: TaskScores, kinds: Mapping[str, str] | None) -> dict[str, np.ndarray]:
    """Label -> column indices: "all", then one per task kind (when there are two)."""
    out = {"all": np.arange(len(scores.tasks))}
    labels = [kinds.get(t) for t in scores.tasks] if kinds else []
    if len(set(labels)) > 1:
        for kind in dict.fromkeys(labels):
            out[kind] = np.flatnonzero(np.asarray(labels, dtype=object) == kind)
    return out


def aggregate_table(
    scores: TaskScores,
    kinds: Mapping[str, str] | None = None,
    near_optimal: float = NEAR_OPTIMAL,
    seed: int = 0,
    n_resamples: int = 2000,
) -> pd.DataFrame:
    """Per (task subset, agent): ``iqm`` (``stats.iqm`` of all runs' scores pooled),
    ``mean``, ``median`` and ``frac_ge_<near_optimal>``, each with a stratified-bootstrap
    95% CI (``stats.stratified_bootstrap``), and n_runs, n_tasks. Subsets: "all", then
    each task kind of ``kinds`` when the tasks have two or more."""
    frac = f"frac_ge_{near_optimal:g}"
    statistics = {  # each with its batched form (stats.stratified_bootstrap)
        "iqm": (stats.iqm_of_all, stats.iqm_of_each),
        "mean": (lambda s: float(np.mean(s)), lambda r: r.reshape(len(r), -1).mean(axis=1)),
        "median": (
            lambda s: float(np.median(s)),
            lambda r: np.median(r.reshape(len(r), -1), axis=1),
        ),
        frac: (
            lambda s: float(np.mean(s >= near_optimal)),
            lambda r: (r.reshape(len(r), -1) >= near_optimal).mean(axis=1),
        ),
    }
    rows = []
    for label, columns in _subsets(scores, kinds).items():
        for agent, s in scores.items():
            sub = np.asarray(s, dtype=float)[:, columns]
            row = {"tasks": label, "agent": agent, "kind": scores.agent_kinds.get(agent)}
            row["n_runs"], row["n_tasks"] = sub.shape
            for name, (fn, each) in statistics.items():
                est = stats.stratified_bootstrap(
                    sub, fn, n_resamples=n_resamples, seed=seed, batched=each
                )
                put_ci(row, name, est)
            rows.append(row)
    return pd.DataFrame(rows)


def improvement_table(
    scores: TaskScores,
    reference: str,
    kinds: Mapping[str, str] | None = None,
    seed: int = 0,
    n_resamples: int = 2000,
) -> pd.DataFrame:
    """P(reference > other) for each other agent, per task subset
    (``stats.probability_of_improvement``; 0.5 = no difference), with a stratified
    bootstrap 95% CI."""
    if reference not in scores:
        raise ValueError(f"reference {reference!r} not in scores ({', '.join(scores)})")
    rows = []
    for label, columns in _subsets(scores, kinds).items():
        x = np.asarray(scores[reference], dtype=float)[:, columns]
        for agent, s in scores.items():
            if agent == reference:
                continue
            y = np.asarray(s, dtype=float)[:, columns]
            est = stats.probability_of_improvement(x, y, n_resamples=n_resamples, seed=seed)
            row = {"tasks": label, "reference": reference, "other": agent}
            row["reference_kind"] = scores.agent_kinds.get(reference)
            row["other_kind"] = scores.agent_kinds.get(agent)
            row["n_tasks"] = len(columns)
            put_ci(row, "probability", est)
            rows.append(row)
    return pd.DataFrame(rows)


def profile_table(
    scores: TaskScores, taus: np.ndarray = PROFILE_TAUS, seed: int = 0, n_resamples: int = 2000
) -> pd.DataFrame:
    """Performance profiles: per (agent, tau), the fraction of runs (pooled over tasks)
    scoring above tau, with its stratified-bootstrap 95% band
    (``stats.performance_profile``)."""
    parts = []
    for agent, s in scores.items():
        curve = stats.performance_profile(s, taus, n_resamples=n_resamples, seed=seed)
        parts.append(
            pd.DataFrame(
                {
                    "agent": agent,
                    "kind": scores.agent_kinds.get(agent),
                    "tau": curve.x,
                    "fraction": curve.mean,
                    "ci_low": curve.low,
                    "ci_high": curve.high,
                }
            )
        )
    return pd.concat(parts, ignore_index=True)
