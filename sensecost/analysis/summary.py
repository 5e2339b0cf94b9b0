"""One row per (point, env, agent): means over seeds with 95% CIs, the DP limits of the
agent's own objective, and learning speed; and the readable ``table.md``.

Every CI in sensecost's tables comes from ``mean_ci``; every number in its Markdown from
``fmt``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import pandas as pd

from sensecost.analysis import stats
from sensecost.analysis.frame import GROUP, METRICS, TRAIN_METRICS, integer_column
from sensecost.envs.spec import compile_config
from sensecost.experiment.matrix import RunTask
from sensecost.solve import evaluate_policy, fewest_decisions, optimal_values, shortest_path

#: Metrics of the runs frame that the summary averages over seeds.
SUMMARY_METRICS = (*METRICS, *(f"train_{m}" for m in TRAIN_METRICS))
#: Fractions of ``limit_return`` that define learning speed (``episodes_to_50``, ...).
SPEED_FRACTIONS = (0.5, 0.9)
#: Columns of the runs frame that vary within a group (not copied into the summary).
PER_RUN = ("seed", "key", "commit", *SUMMARY_METRICS)
#: The DP limit columns (``dp_limits``).
LIMIT_COLUMNS = (
    "limit_return",
    "limit_total",
    "limit_success",
    "limit_steps",
    "limit_decisions",
    "limit_policy_decisions",
    "limit_policy_steps",
)
#: The DP limit columns that count (whole numbers, or missing: ``Int64``).
INTEGER_LIMITS = ("limit_steps", "limit_decisions")


def mean_ci(values, seed: int = 0):
    """(mean, ci_low, ci_high) over seeds: the 95% bootstrap CI of the mean of per-seed
    values (``stats.bootstrap_ci``, BCa), the one CI helper of sensecost's tables.

    ``values``: (n_seeds,) gives three floats; (n_seeds, M) gives three (M,) arrays, every
    column resampled with the same seeds. Non-finite values are left out (a column with
    none left: NaN x 3).
    """
    x = np.asarray(values, dtype=float)
    if x.ndim == 1:
        mean, low, high = mean_ci(x[:, None], seed)
        return float(mean[0]), float(low[0]), float(high[0])
    m = x.shape[1]
    mean, low, high = np.full(m, math.nan), np.full(m, math.nan), np.full(m, math.nan)
    finite = np.isfinite(x)
    whole = finite.all(axis=0) & (x.shape[0] > 0)
    if whole.any():
        low[whole], high[whole] = stats.bootstrap_ci(x[:, whole], "mean", seed=seed)
        mean[whole] = x[:, whole].mean(axis=0)
    for j in np.flatnonzero(~whole & finite.any(axis=0)):  # columns with gaps, one by one
        col = x[finite[:, j], j]
        low[j], high[j] = stats.bootstrap_ci(col, "mean", seed=seed)
        mean[j] = col.mean()
    return mean, low, high


def put_ci(row: dict, name: str, estimate) -> None:
    """``row[name]``, ``row[name_ci_low]``, ``row[name_ci_high]`` from a (value, low,
    high) triple or a ``stats.Estimate``."""
    if isinstance(estimate, stats.Estimate):
        estimate = (estimate.value, estimate.low, estimate.high)
    row[name], row[f"{name}_ci_low"], row[f"{name}_ci_high"] = estimate


# ----------------------------------------------------------------------------- limits


@lru_cache(maxsize=4096)
def _limits(env_json: str, objective_json: str, fixed_k: int | None) -> tuple:

    mdp = compile_config(env_json)
    horizon = json.loads(env_json)["max_steps"]
    obj = json.loads(objective_json)
    values, policy = optimal_values(
        mdp,
        k_max=obj["k_max"],
        cost=obj["cost"],
        gamma=obj["gamma"],
        horizon=horizon,
        cost_mode=obj["cost_mode"],
    )
    total = float(mdp.start_prob @ values[horizon, mdp.start_states])
    # undiscounted expectations of the optimal policy (its total return stays discounted)
    policy_stats = evaluate_policy(
        mdp, policy, cost=obj["cost"], gamma=1.0, cost_mode=obj["cost_mode"]
    )
    steps = shortest_path(mdp, horizon=horizon)
    if fixed_k is not None:
        decisions = None if steps is None else math.ceil(steps / fixed_k)
    elif obj["k_max"] > 1:
        decisions = fewest_decisions(mdp, k_max=obj["k_max"], horizon=horizon)[0]
    else:
        decisions = steps
    return (
        policy_stats["extrinsic_return"],
        total,
        policy_stats["success"],
        steps,
        decisions,
        policy_stats["decisions"],
        policy_stats["steps"],
    )


def dp_limits(task: RunTask) -> dict[str, float | None]:
    """The exact figures of a task's env under its agent's own objective
    (``AgentSpec.objective``; horizon: the env's max_steps), as ``LIMIT_COLUMNS``:

    - ``limit_return``: undiscounted expected extrinsic return of the optimal policy;
    - ``limit_total``: its expected total return, discounted as the agent discounts;
    - ``limit_success``: its probability of reaching a goal;
    - ``limit_steps``: the fewest environment steps that can reach a goal;
    - ``limit_decisions``: the fewest decisions that can, with the agent's k_max
      (``ceil(limit_steps / k)`` for fixed);
    - ``limit_policy_decisions``, ``limit_policy_steps``: the optimal policy's expected
      decisions and steps per episode.

    Every value is None when the solver cannot handle the env (it raises ValueError).
    Computed once per (env, objective).
    """
    env, agent = task.config.env, task.config.agent
    env_json = json.dumps(env.config(), sort_keys=True)
    objective = json.dumps(agent.objective(), sort_keys=True)
    fixed_k = agent.k if agent.kind == "fixed" else None
    try:
        values = _limits(env_json, objective, fixed_k)
    except ValueError:
        values = (None,) * len(LIMIT_COLUMNS)
    return dict(zip(LIMIT_COLUMNS, values, strict=True))


#: ``DataFrame.attrs`` keys: the distinct runs (cache keys) planned, set by
#: ``limits_frame``, and those a summary was computed from, set by ``summarise``; with
#: both, ``markdown_table`` says when it shows part of the runs.
PLANNED_RUNS = "planned_runs"
STORED_RUNS = "stored_runs"


def limits_frame(tasks: Sequence[RunTask]) -> pd.DataFrame:
    """``dp_limits`` of each (point, env, agent) of ``tasks``, in task order (the
    ``INTEGER_LIMITS`` as integers, ``Int64`` where some are missing)."""
    rows, seen = [], set()
    for t in tasks:
        key = (t.point, t.env, t.agent)
        if key not in seen:
            seen.add(key)
            rows.append({"point": t.point, "env": t.env, "agent": t.agent, **dp_limits(t)})
    frame = pd.DataFrame(rows, columns=[*GROUP, *LIMIT_COLUMNS])
    frame.attrs[PLANNED_RUNS] = len({t.key for t in tasks})  # for markdown_table
    return _integers(frame, {c: [r[c] for r in rows] for c in INTEGER_LIMITS})


def _integers(frame: pd.DataFrame, columns: dict[str, list]) -> pd.DataFrame:
    """``frame`` with each of ``columns`` (name -> its values) as an integer column when
    its values are whole numbers (``frame.integer_column``)."""
    for name, values in columns.items():
        column = integer_column(values)
        if column is not None:
            frame[name] = column
    return frame


# ----------------------------------------------------------------------------- speed


def learning_speed(
    per_seed: np.ndarray, episodes: np.ndarray, limit: float | None, seed: int = 0
) -> dict[str, float]:
    """``episodes_to_<f>`` for f in ``SPEED_FRACTIONS`` (with ``_ci_low``/``_ci_high``):
    the first evaluation at which the seed-mean greedy return reaches f * ``limit``;
    inf = never within the run. NaN when the limit is not positive (a fraction of it
    means nothing) or there are no evaluation points.

    Args:
        per_seed: (n_seeds, P) greedy extrinsic return at each evaluation point.
        episodes: (P,) training episodes completed at each point.
    """
    out = {}
    usable = limit is not None and np.isfinite(limit) and limit > 0 and per_seed.size > 0
    names = [f"episodes_to_{round(frac * 100)}" for frac in SPEED_FRACTIONS]
    if not usable:
        for name in names:
            put_ci(out, name, (math.nan,) * 3)
        return out
    thresholds = [frac * limit for frac in SPEED_FRACTIONS]
    estimates = stats.crossing_episodes(per_seed, episodes, thresholds, seed=seed)
    for name, est in zip(names, estimates, strict=True):
        value = math.inf if math.isnan(est.value) else est.value
        put_ci(out, name, (value, est.low, est.high))
    return out


def _codes(values: pd.Series) -> np.ndarray:
    """(N,) int64 codes of a column, equal exactly where the values are: a categorical's
    own codes (no pass over its N values), else ``pd.factorize``'s."""
    if isinstance(values.dtype, pd.CategoricalDtype):
        return values.cat.codes.to_numpy().astype(np.int64)
    return pd.factorize(values, sort=False)[0].astype(np.int64)


def group_rows(frame: pd.DataFrame) -> dict[tuple, np.ndarray]:
    """(point, env, agent) -> the row positions of that group, in order of appearance.

    The frames of the outputs hold each run's rows together, and each group's runs one
    after the other, so the groups are usually contiguous blocks: then they are found in
    one pass (no sort of the N rows); otherwise by sorting the group keys."""
    codes = [_codes(frame[c]) for c in GROUP]
    combined = codes[0] + 1
    for c in codes[1:]:
        combined = combined * (int(c.max()) + 2 if len(c) else 1) + (c + 1)
    columns = [frame[c] for c in GROUP]
    n = len(combined)
    starts = np.flatnonzero(np.diff(combined)) + 1 if n else np.zeros(0, dtype=np.int64)
    firsts = np.concatenate([[0], starts]) if n else starts
    if len(np.unique(combined[firsts])) == len(firsts):  # one block per group
        parts = np.split(np.arange(n), starts)
        return {_key(columns, i): part for i, part in zip(firsts, parts, strict=True)}
    uniques, first, inverse = np.unique(combined, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rows = np.argsort(inverse, kind="stable")
    bounds = np.cumsum(np.bincount(inverse, minlength=len(uniques)))
    parts = np.split(rows, bounds[:-1])
    return {_key(columns, first[g]): parts[g] for g in order}


def _key(columns: list[pd.Series], i: int) -> tuple[str, ...]:
    return tuple(str(col.iat[int(i)]) for col in columns)


def eval_matrices(
    evals: pd.DataFrame, metric: str = "ext_return"
) -> dict[tuple, tuple[np.ndarray, np.ndarray]]:
    """(point, env, agent) -> ((n_seeds, P) ``metric`` by seed and evaluation point,
    (P,) episodes) of the evals frame (seeds in increasing order)."""
    if evals is None or evals.empty:
        return {}
    seeds = evals["seed"].to_numpy()
    episodes = evals["episode"].to_numpy()
    values = evals[metric].to_numpy(dtype=float)
    out = {}
    for key, rows in group_rows(evals).items():
        s, e, v = seeds[rows], episodes[rows], values[rows]
        useeds, ueps = np.unique(s), np.unique(e)
        if len(rows) == len(useeds) * len(ueps):
            # a run's points are in order, and runs come by seed: then no sort is needed
            ordered = len(rows) < 2 or bool(
                np.all((np.diff(s) > 0) | ((np.diff(s) == 0) & (np.diff(e) > 0)))
            )
            order = slice(None) if ordered else np.lexsort((e, s))
            out[key] = (v[order].reshape(len(useeds), len(ueps)), ueps)
        else:  # ragged (seeds evaluated at different points): NaN where a seed has none
            table = pd.DataFrame({"seed": s, "episode": e, "v": v}).pivot_table(
                index="seed", columns="episode", values="v", aggfunc="first"
            )
            out[key] = (table.to_numpy(dtype=float), table.columns.to_numpy())
    return out


# ----------------------------------------------------------------------------- summary


def summarise(
    runs: pd.DataFrame,
    evals: pd.DataFrame | None = None,
    limits: pd.DataFrame | None = None,
    seed: int = 0,
) -> pd.DataFrame:
    """One row per (point, env, agent) of the runs frame, in order of appearance.

    Columns: the group's id and settings columns (constant within a group), ``n_seeds``,
    then for every metric M of ``SUMMARY_METRICS``: ``M`` (mean over seeds), ``M_ci_low``
    and ``M_ci_high`` (``mean_ci``); then ``LIMIT_COLUMNS`` (from ``limits``, empty
    without it) and learning speed ``episodes_to_50``, ``episodes_to_90`` with CIs (from
    ``evals``; NaN without it).

    ``attrs``: ``STORED_RUNS``, the distinct runs it was computed from, and, with
    ``limits`` from ``limits_frame``, ``PLANNED_RUNS``, the distinct runs planned.
    """
    if runs.empty:
        return pd.DataFrame(columns=[*GROUP, "n_seeds"])
    ids = [c for c in runs.columns if c not in PER_RUN]
    limit_rows = {}
    if limits is not None:
        for row in limits.to_dict("records"):
            limit_rows[(row["point"], row["env"], row["agent"])] = row
    curves = eval_matrices(evals)
    groups = group_rows(runs)
    firsts = runs.iloc[[rows[0] for rows in groups.values()]][ids].to_dict("records")
    metrics = runs[list(SUMMARY_METRICS)].to_numpy(dtype=float)
    out = []
    for (key, rows), row in zip(groups.items(), firsts, strict=True):
        row["n_seeds"] = len(rows)
        means, lows, highs = mean_ci(metrics[rows], seed)
        for m, triple in zip(SUMMARY_METRICS, zip(means, lows, highs, strict=True), strict=True):
            put_ci(row, m, tuple(float(v) for v in triple))
        limit = limit_rows.get(key, {})
        for c in LIMIT_COLUMNS:
            row[c] = limit.get(c)
        per_seed, episodes = curves.get(key, (np.zeros((0, 0)), np.zeros(0)))
        row.update(learning_speed(per_seed, episodes, row["limit_return"], seed))
        out.append(row)
    frame = pd.DataFrame(out)
    frame.attrs[STORED_RUNS] = int(runs["key"].nunique()) if "key" in runs else len(runs)
    if limits is not None and PLANNED_RUNS in limits.attrs:
        frame.attrs[PLANNED_RUNS] = limits.attrs[PLANNED_RUNS]
    for col in ids:  # the runs' own dtypes (to_dict turns Int64 into objects)
        frame[col] = frame[col].astype(runs[col].dtype)
    return _integers(frame, {c: [r[c] for r in out] for c in INTEGER_LIMITS})


# ----------------------------------------------------------------------------- text


def fmt(x, digits: int = 3) -> str:
    """A number as sensecost's tables write it: ``digits`` decimals, "–" for missing,
    "never" for inf (a speed never reached), integers as integers."""
    if x is None or x is pd.NA or (isinstance(x, float | np.floating) and np.isnan(x)):
        return "–"
    if isinstance(x, float | np.floating) and np.isinf(x):
        return "never" if x > 0 else "-inf"
    if isinstance(x, bool | np.bool_):
        return str(bool(x))
    if isinstance(x, int | np.integer):
        return str(int(x))
    if isinstance(x, float | np.floating):
        return f"{x:.{digits}f}"
    return str(x)


def fmt_ci(row, name: str, digits: int = 3) -> str:
    """``M [low, high]`` of a summary row's metric ``name``."""
    low, high = row.get(f"{name}_ci_low"), row.get(f"{name}_ci_high")
    return f"{fmt(row[name], digits)} [{fmt(low, digits)}, {fmt(high, digits)}]"


#: The columns of ``table.md``: (header, summary column, digits, with CI).
TABLE_COLUMNS = (
    ("seeds", "n_seeds", 0, False),
    ("return", "ext_return", 3, True),
    ("success", "success", 3, True),
    ("decisions", "decisions", 2, True),
    ("observations", "observations", 2, False),
    ("steps", "steps", 2, True),
    ("DP return (undiscounted)", "limit_return", 3, False),
    ("DP decisions", "limit_decisions", 0, False),
    ("episodes to 90%", "episodes_to_90", 0, False),
)


def partial_note(stored: int | None, planned: int | None) -> str:
    """The line that says a table shows part of the runs ("6 of 8 runs"); "" when it
    shows every planned run, or the counts are not known."""
    if stored is None or planned is None or stored >= planned:
        return ""
    return (
        f"**Partial data: {stored} of {planned} runs.** {planned - stored} run(s) were not "
        "in the cache when this table was made: each row averages the seeds it has (its "
        "seeds column), and a row with none is left out."
    )


def markdown_table(
    summary: pd.DataFrame, *, stored: int | None = None, planned: int | None = None
) -> str:
    """The summary as a Markdown table: one row per (point, env, agent); final greedy
    metrics as mean [95% CI] over seeds, beside the DP limits. Every return in it is
    undiscounted, as its headers say ("DP return (undiscounted)": ``limit_return``, the
    expected undiscounted return of the policy that is optimal for the agent's own,
    possibly discounted, objective; ``sensecost solve`` prints discounted returns)."""
    # drawn from part of the planned runs (distinct runs, by default those the summary's
    # attrs record): a first line says so
    stored = summary.attrs.get(STORED_RUNS) if stored is None else stored
    planned = summary.attrs.get(PLANNED_RUNS) if planned is None else planned
    note = partial_note(stored, planned)
    has_point = bool((summary["point"] != "").any()) if "point" in summary else False
    label_cols = (["point"] if has_point else []) + ["env", "agent"]
    heads = label_cols + [h for h, *_ in TABLE_COLUMNS]
    lines = [note, ""] if note else []
    lines += ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for row in summary.to_dict("records"):
        cells = [str(row[c]) for c in label_cols]
        for _, col, digits, ci in TABLE_COLUMNS:
            value = row.get(col)
            cells.append(fmt_ci(row, col, digits) if ci else fmt(value, digits))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
