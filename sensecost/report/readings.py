"""The readings study: which algorithm did the thesis run? (docs/readings.md)

A spec whose report block has ``rank:`` (experiments/readings.yaml) sweeps settings of the
agents, the readings of the sensing cost crossed with other factors, at a few seeds.
``sensecost reproduce --study`` (``make study``) then calls
``sensecost.pipeline.study.study``, which

1. collapses the points whose runs are identical into one setting (``settings``);
2. scores every (setting, protocol) unit against the thesis' table cells in units of noise
   and resamples the seeds (``sensecost.report.score``);
3. confirms every setting within noise of the best at fresh seeds, and resamples again;
4. answers, per factor, whether its level is identified, and measures the hypotheses;
5. measures contrasts (``contrasts``): for one metric of one (env, agent), the mean over
   settings at each level of each factor, and the mean paired difference to the first
   level with every other factor held fixed.

Every sentence that states a conclusion is built here by a rule from these frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from sensecost.analysis.frame import swept_column
from sensecost.experiment.load import _short_names
from sensecost.report import score
from sensecost.report.claims import (
    Verdict,
    evaluate_all,
    fmt,
)
from sensecost.report.thesis_claims import CLAIMS, table_claims

# --- settings --------------------------------------------------------------------------


def settings(results) -> pd.DataFrame:
    """One row per distinct setting: points whose runs have the same cache keys are one
    setting (an option that does not apply, such as the baseline's ``cost_in_q`` under
    ``skip_reward``, changes no run). Columns: ``setting`` (the first point's label),
    ``points`` (every equivalent label, ' | '-joined), ``n_points``, and each swept
    path's value (of the first point)."""
    runs = results.runs
    paths = list(results.manifest.get("sweep") or {})
    groups: dict[tuple, list[str]] = {}
    for point, sub in runs.groupby("point", sort=False):
        keys = tuple(sorted(sub["key"]))
        groups.setdefault(keys, []).append(str(point))
    rows = []
    first_rows = runs.drop_duplicates("point").set_index("point")
    for labels in groups.values():
        row = {"setting": labels[0], "points": " | ".join(labels), "n_points": len(labels)}
        for p in paths:
            row[p] = first_rows.loc[labels[0], swept_column(p)]
        rows.append(row)
    return pd.DataFrame(rows)


def claims_of(report) -> list:
    """The claims a ranked study checks: every cell of its thesis tables, then its named
    claims (the block's ``claims``)."""
    tables = report.tables if report is not None else []
    out = [c for t in tables for c in table_claims(t) if "/" in c.id and c.id.count("/") == 4]
    return out + [CLAIMS[i] for i in (report.claims if report is not None else [])]


def verdicts(results, report) -> list[Verdict]:
    """The facts on every point of ``results`` (per point)."""
    return evaluate_all(claims_of(report), results)


# --- contrasts --------------------------------------------------------------------------


def contrasts(
    summary: pd.DataFrame,
    setting_frame: pd.DataFrame,
    env: str,
    agent: str,
    metric: str,
    factors: Sequence[str],
) -> pd.DataFrame:
    """How ``metric`` of (``env``, ``agent``) depends on each factor, over the settings.

    One row per (factor, level): ``mean`` over the settings at that level, ``n``
    settings, and ``paired`` (the mean over matched pairs of the difference to the
    factor's first level, every other factor held fixed), ``pairs`` (how many matched
    pairs), ``spread`` (max minus min of ``mean`` over the factor's levels).
    """
    rows = summary[(summary["env"] == env) & (summary["agent"] == agent)]
    values = rows.set_index("point")[metric]
    frame = setting_frame[setting_frame["setting"].isin(values.index)].copy()
    frame["value"] = frame["setting"].map(values)
    out = []
    for factor in factors:
        if factor not in frame:
            continue
        others = [f for f in factors if f != factor and f in frame]
        levels = list(dict.fromkeys(frame[factor]))
        means = {lv: frame.loc[frame[factor] == lv, "value"].mean() for lv in levels}
        spread = max(means.values()) - min(means.values()) if means else math.nan
        base = frame.loc[frame[factor] == levels[0], [*others, "value"]]
        base = base.rename(columns={"value": "base"})
        for lv in levels:
            mine = frame[frame[factor] == lv]
            if others:
                matched = mine[[*others, "value"]].merge(base, on=others, how="inner")
                diffs = matched["value"] - matched["base"]
                paired = float(diffs.mean()) if len(matched) else math.nan
                pairs = len(matched)
            else:
                paired = float(mine["value"].mean() - means[levels[0]])
                pairs = len(mine)
            out.append(
                {
                    "env": env,
                    "agent": agent,
                    "metric": metric,
                    "factor": factor,
                    "level": lv,
                    "mean": float(means[lv]),
                    "n": len(mine),
                    "paired": paired,
                    "pairs": pairs,
                    "spread": spread,
                }
            )
    return pd.DataFrame(out)


def effects(frame: pd.DataFrame) -> pd.Series:
    """Each factor's effect: the largest paired difference, in absolute value, between a
    level and the first one with every other factor fixed (NaN pairs ignored). Unlike
    the spread of the level means, it is not confounded by settings that exist at one
    level only. Sorted largest first (ties by spread)."""
    rows = []
    for factor, sub in frame.groupby("factor", sort=False):
        paired = sub["paired"].abs()
        rows.append(
            (
                factor,
                float(paired.max()) if paired.notna().any() else 0.0,
                float(sub["spread"].iloc[0]),
            )
        )
    rows.sort(key=lambda r: (-r[1], -r[2]))
    return pd.Series({f: e for f, e, _ in rows}, dtype=float)


def strongest_factor(frame: pd.DataFrame) -> dict | None:
    """The factor with the largest paired effect (``effects``), its first level and the
    level whose paired difference is largest; the runner-up factor. None if empty."""
    if frame.empty:
        return None
    by = effects(frame)
    factor = by.index[0]
    sub = frame[frame["factor"] == factor]
    base = sub.iloc[0].to_dict()
    moved = sub.loc[sub["paired"].abs().fillna(-1).idxmax()].to_dict()
    return {
        "factor": factor,
        "effect": float(by.iloc[0]),
        "base": base,
        "moved": moved,
        "second": by.index[1] if len(by) > 1 else None,
        "second_effect": float(by.iloc[1]) if len(by) > 1 else math.nan,
    }


def contrast_markdown(frame: pd.DataFrame) -> str:
    """Every factor of a contrast frame as one row, largest effect first: its effect,
    and per level the mean over the settings and, in brackets, the paired difference
    to the first level with every other factor fixed."""
    lines = ["| factor | effect | levels: mean (paired difference to the first level) |"]
    lines.append("|---|---|---|")
    order = effects(frame)
    for factor in order.index:
        sub = frame[frame["factor"] == factor]
        cells = "; ".join(
            f"{r['level']}: {fmt(r['mean'], 2)} ({fmt(r['paired'], 2)})"
            for r in sub.to_dict("records")
        )
        lines.append(f"| {factor} | {fmt(order[factor], 2)} | {cells} |")
    return "\n".join(lines)


def explain_contrast(frame: pd.DataFrame, what: str) -> str:
    """One sentence naming the factor with the largest paired effect on ``what``, with
    the measured difference and the level means, and the runner-up factor."""
    top = strongest_factor(frame)
    if top is None:
        return f"no setting measured {what}."
    base, moved = top["base"], top["moved"]
    if top["effect"] == 0:
        return f"no factor changes {what} when the others are held fixed."
    text = (
        f"{what} moves most with {top['factor']}: with every other factor fixed, "
        f"{moved['level']} changes it by {fmt(moved['paired'], 2)} against {base['level']} "
        f"(over {moved['pairs']} matched pairs of settings; the means are "
        f"{fmt(moved['mean'], 2)} and {fmt(base['mean'], 2)})"
    )
    if top["second"] is not None:
        text += f"; next is {top['second']} (effect {fmt(top['second_effect'], 2)})"
    return text + "."


# --- confirmation ----------------------------------------------------------------------


def setting_overrides(setting_row: pd.Series, paths: Sequence[str], agents: Sequence[str]):
    """The dotted overrides that put a spec with ``agents`` in this setting: every swept
    path, except those of agents the spec does not have."""
    out = {}
    for p in paths:
        parts = p.split(".")
        if parts[0] == "agents" and parts[1] != "*" and parts[1] not in agents:
            continue
        value = setting_row[p]
        if isinstance(value, float) and value.is_integer() and p.endswith("k_max"):
            value = int(value)
        out[p] = value.item() if hasattr(value, "item") else value
    return out


# --- the study -------------------------------------------------------------------------

#: What results/README.md links (the ranking of every unit, the answers, the cells).
PUBLISHED = (
    "study.md",
    "units.csv",
    "factors.csv",
    "cells.csv",
    "confirmed.csv",
    "hypotheses.csv",
)


def _values_text(row, paths: Sequence[str]) -> str:

    names = _short_names(list(paths))
    return ", ".join(f"{n} {row[p]}" for n, p in zip(names, paths, strict=True))


def _count(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _pct(x: float) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.0f}%"


def factor_sentence(row: dict, name: str) -> str:
    """One factor's answer, by ``score.final_verdicts``' rule."""
    share = _pct(row["confirm_share"])
    if row["identified"]:
        how = (
            f"it wins in {share} of the confirmation's resamples"
            if row["compared"]
            else f"every confirmed setting has it, and the screen's resamples pick it in "
            f"{_pct(row['screen_share'])}"
        )
        return f"{name}: identified, {row['level']} ({how})."
    if not row["compared"]:
        return (
            f"{name}: not identified: every confirmed setting has {row['level']}, but the "
            f"screen's resamples pick {row['screen_level']} in only "
            f"{_pct(row['screen_share'])} (the rule asks {_pct(score.IDENTIFIED_SHARE)})."
        )
    return (
        f"{name}: not identified: the most frequent winning level, {row['level']}, wins in "
        f"{share} of the confirmation's resamples (the rule asks "
        f"{_pct(score.IDENTIFIED_SHARE)})."
    )


def closest_sentence(best: dict, paths: Sequence[str], n_cells: int, confirm_n: int) -> str:
    """The closest unit under the rule, stated as such (not as what the thesis ran)."""
    return (
        f"Closest under rule R (the smallest sum of z over the {n_cells} scored cells, at "
        f"the confirmation's {confirm_n} fresh seeds): {_values_text(best, paths)}, read "
        f"under {score.PROTOCOLS[best['protocol']]}; score {fmt(best['score'], 1)} (95% "
        f"bootstrap interval {fmt(best['score_low'], 1)} to {fmt(best['score_high'], 1)}); "
        f"it is the closest in {_pct(best['wins'])} of the confirmation's resamples. "
        "Closest is not the same as what the thesis ran: the answers per factor say which "
        "of its choices the numbers pin down."
    )


def effect_sentence(effects: pd.DataFrame, factor: str, what: str) -> str | None:
    """How the score moves with ``factor`` (paired differences over the screen's units,
    every other factor fixed); None if the factor was not swept."""
    sub = effects[effects["factor"] == factor]
    if sub.empty:
        return None
    base = sub.iloc[0]
    parts = [
        f"{r['level']} {fmt(r['paired'], 1)} ({r['pairs']} pairs)"
        for r in sub.iloc[1:].to_dict("records")
    ]
    best = sub.loc[sub["paired"].idxmin()]
    verdict = (
        f"{best['level']} brings the units closest to the thesis"
        if best["paired"] < 0
        else f"no level brings the units closer than {base['level']}"
    )
    return (
        f"{what}: against {base['level']}, the mean paired change of the screen's score is "
        + "; ".join(parts)
        + f" (negative: closer); {verdict}."
    )


def _literal_confirmed(rows: pd.DataFrame) -> str:
    best = rows.sort_values("score").iloc[0]
    return (
        f"; confirmed, its closest unit (under {score.PROTOCOLS[best['protocol']]}) scores "
        f"{fmt(best['score'], 1)} [{fmt(best['score_low'], 1)}, {fmt(best['score_high'], 1)}] "
        f"and is the closest in {_pct(rows['wins'].sum())} of the resamples."
    )


def h3_sentence(h3: pd.DataFrame, low: float, high: float) -> str:
    """H3's effect: the closest unit's score on the original maps and on the variants,
    called a change only when the variants' score falls outside the original's 95%
    bootstrap interval [low, high]."""
    return variant_sentence(
        "H3, the maps: with every free cell of each stochastic map stochastic", h3, low, high
    )


def float32_sentence(f32: pd.DataFrame, low: float, high: float) -> str:
    """H2's float32 half: the closest unit's score with float64 and with float32 tables,
    by the rule of ``h3_sentence``."""
    return variant_sentence(
        "H2, float32: with every agent's Q and J stored in float32 (agents.*.precision)",
        f32,
        low,
        high,
    )


def variant_sentence(what: str, h3: pd.DataFrame, low: float, high: float) -> str:
    """A variant's effect (``what``): the closest unit's score in its original runs and
    in the variant's, per env and in all (``h3``: env, original, variant, change), called
    a change only when the variant's score falls outside the original's 95% bootstrap
    interval [low, high]."""
    total_o, total_v = float(h3["original"].sum()), float(h3["variant"].sum())
    per = "; ".join(
        f"{r['env']} {fmt(r['original'], 1)} to {fmt(r['variant'], 1)}"
        for r in h3.to_dict("records")
        if r["change"] != 0
    )
    if low <= total_v <= high:
        verdict = (
            f"inside the original's 95% interval, {fmt(low, 1)} to {fmt(high, 1)}: no "
            "change beyond noise"
        )
    else:
        verdict = (
            f"{'closer' if total_v < total_o else 'farther'}, outside the original's 95% "
            f"interval, {fmt(low, 1)} to {fmt(high, 1)}"
        )
    return (
        f"{what}, the closest unit's score goes from {fmt(total_o, 1)} to "
        f"{fmt(total_v, 1)} ({verdict}; per map: {per or 'no change'})."
    )


def _units_markdown(confirmed: pd.DataFrame, paths: Sequence[str]) -> str:
    names = _short_names(list(paths))
    head = [
        *names,
        "protocol",
        "screen score (rank)",
        "confirmation score [95%]",
        "closest in",
        "its setting closest in",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by_setting = confirmed.groupby("setting")["wins"].sum()
    for r in confirmed.sort_values("score").to_dict("records"):
        cells = [str(r[p]) for p in paths] + [r["protocol"]]
        cells += [
            f"{fmt(r['screen_score'], 1)} ({r['screen_rank']})",
            f"{fmt(r['score'], 1)} [{fmt(r['score_low'], 1)}, {fmt(r['score_high'], 1)}]",
            _pct(r["wins"]),
            _pct(by_setting[r["setting"]]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def replicate_roots(answers: pd.DataFrame) -> list[int]:
    """The screens' root seeds of ``score.replicated_verdicts``' columns, the study's first."""
    return [int(c.removeprefix("level_")) for c in answers.columns if c.startswith("level_")]


def replicated_sentence(row: dict, name: str, roots: Sequence[int]) -> str:
    """One factor's answer over the replicates, by ``score.replicated_verdicts``' rule."""
    parts = "; ".join(
        f"root seeds {r} and {r + 1}: "
        + (
            f"identified, {row[f'level_{r}']}"
            if row[f"identified_{r}"]
            else f"not identified (most often {row[f'level_{r}']})"
        )
        for r in roots
    )
    if row["identified"]:
        return f"{name}: identified, {row['level']}, in every replicate ({parts})."
    return f"{name}: not identified: the replicates do not agree on an identified level ({parts})."


def _answers_markdown(answers: pd.DataFrame, short: dict) -> str:
    roots = replicate_roots(answers)
    head = ["factor", "answer", "level", "confirmation resamples", "screen resamples"]
    if len(roots) > 1:
        head += [f"root seeds {r}/{r + 1}" for r in roots]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in answers.to_dict("records"):
        cells = [
            short.get(r["factor"], r["factor"]),
            "identified" if r["identified"] else "not identified",
            str(r["level"]),
            f"{_pct(r['confirm_share'])}{'' if r['compared'] else ' (one level confirmed)'}",
            f"{r['screen_level']}: {_pct(r['screen_share'])}",
        ]
        if len(roots) > 1:
            cells += [
                f"{r[f'level_{x}']}" + ("" if r[f"identified_{x}"] else " (not identified)")
                for x in roots
            ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _cells_markdown(cells: pd.DataFrame) -> str:
    lines = [
        "| env | agent | metric | thesis | ours (mean) | seed sd | z |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in cells.to_dict("records"):
        d = 3 if r["metric"] == "reward" else 2
        lines.append(
            f"| {r['env']} | {r['agent']} | {r['metric']} | {r['value']:.{int(r['digits'])}f} | "
            f"{fmt(r['ours'], d)} | {fmt(r['sd'], d)} | {fmt(r['z'], 1)} |"
        )
    return "\n".join(lines)


def _paths_markdown(frame: pd.DataFrame) -> str:
    lines = [
        "| env | success | steps | decisions | shortest path | fewest decisions |",
        "|---|---|---|---|---|---|",
    ]
    for r in frame.to_dict("records"):
        lines.append(
            f"| {r['env']} | {fmt(r['success'], 2)} | {fmt(r['steps'], 1)} | "
            f"{fmt(r['decisions'], 2)} | {fmt(r['shortest_path'], 0)} | "
            f"{fmt(r['fewest_decisions'], 0)} |"
        )
    return "\n".join(lines)


def study_markdown(
    *,
    units: pd.DataFrame,
    confirmed: pd.DataFrame,
    answers: pd.DataFrame,
    effects: pd.DataFrame,
    h3: pd.DataFrame | None,
    paths: Sequence[str],
    f32: pd.DataFrame | None = None,
    screen_n: int,
    confirm_n: int,
    roots: tuple[int, int],
    shared: int,
    near_settings: Sequence[str],
    chosen: Sequence[str],
    cells: pd.DataFrame,
    unverifiable: pd.DataFrame,
    resamples: int,
    named: Sequence,
    tables: dict[str, str],
    contrasts_md: Sequence[tuple[str, str]],
    literal: str | None = None,
    cell_frame: pd.DataFrame | None = None,
    path_frame: pd.DataFrame | None = None,
    replicates: Sequence[dict] = (),
    shared_across: int = 0,
) -> str:
    """The study's part of results/README.md; every sentence is built from the frames."""
    short = dict(zip(paths, _short_names(list(paths)), strict=True))
    short["protocol"] = "protocol"
    n_settings = units["setting"].nunique()
    n_cells = len(cells) - len(unverifiable)
    out = []
    near_units = int(units["within_noise"].sum())
    cut = len(set(near_settings) - set(chosen))
    extra = len(set(chosen) - set(near_settings))
    names = list(dict.fromkeys(cells["table"].astype(str)))
    tables_named = ("Tables " if len(names) > 1 else "Table ") + " and ".join(names)
    out.append(
        f"**Method** (docs/readings.md). The screen reads each of {n_settings} distinct "
        f"settings under {units['protocol'].nunique()} protocols ({len(units)} units) at "
        f"{screen_n} seeds (root seed {roots[0]}). A unit's score is the sum over the "
        f"{n_cells} scored cells of {tables_named} of z = |our mean - thesis| / SE, "
        "SE combining our seeds' error, the thesis' own at its 20 seeds (estimated from the "
        "same unit's seed spread) and its rounding; lower is closer. "
        f"{_count(near_units, 'unit')} ({_count(len(near_settings), 'setting')}) "
        f"{'is' if near_units == 1 else 'are'} within noise of the best (scoring at most "
        "its score in more than "
        f"{_pct(1 - score.NOISE_SHARE)} of {resamples} paired bootstrap resamples of the "
        f"seeds). {_count(len(chosen), 'setting')}, "
        + (f"those within noise and the next best {extra}" if extra else "those within noise")
        + (f" (the cap `rank.confirm_max` left out {cut} within noise)" if cut else "")
        + f", are rerun at {confirm_n} fresh seeds (root seed {roots[1]}; {shared} of their "
        "runs are the screen's), and every protocol of each is rescored and resampled."
    )
    if len(unverifiable):
        listed = "; ".join(
            f"{r['env']} {r['agent']} {r['metric']} {r['value']:g} (our map needs at least "
            f"{r['fewest']:g})"
            for r in unverifiable.to_dict("records")
        )
        out.append(
            f"**Unverifiable on the reconstructed maps** (left out of every score): {listed}."
        )
    roots = replicate_roots(answers)
    out.append("**Answers, one per factor**")
    if len(roots) > 1:
        out.append(
            f"The whole study is run at {len(roots)} pairs of root seeds (screen, then "
            f"confirmation: {', '.join(f'{r} and {r + 1}' for r in roots)}; "
            f"{shared_across} runs shared between them); the level, confirmation and screen "
            f"columns are those of root seeds {roots[0]} and {roots[0] + 1}. A factor is "
            "identified only at the same level in every replicate."
        )
    out.append(_answers_markdown(answers, short))
    lines = []
    for r in answers.to_dict("records"):
        name = short.get(r["factor"], r["factor"])
        if len(roots) > 1:
            lines.append(f"- {replicated_sentence(r, name, roots)}")
            own = {**r, "identified": r[f"identified_{roots[0]}"]}
            lines.append(
                f"  At root seeds {roots[0]} and {roots[0] + 1}: {factor_sentence(own, name)}"
            )
        else:
            lines.append(f"- {factor_sentence(r, name)}")
    out.append("\n".join(lines))
    best = confirmed.sort_values("score").iloc[0].to_dict()
    out.append(closest_sentence(best, paths, n_cells, confirm_n))
    for rep in replicates:
        a, b = rep["roots"]
        out.append(
            f"At root seeds {a} and {b} ({rep['chosen']} settings confirmed, {rep['shared']} "
            f"runs shared between their screen and confirmation), the closest unit is "
            f"{_values_text(rep['best'], paths)}, read under "
            f"{score.PROTOCOLS[rep['best']['protocol']]} (closest in "
            f"{_pct(rep['best']['wins'])} of its resamples)."
        )
    out.append(
        "**Robustness**: every confirmed unit, closest first (score: the sum of z; closest "
        f"in: the share of the confirmation's {resamples} resamples in which it has the "
        "smallest score; its setting's: the same summed over the setting's protocols)."
    )
    out.append(_units_markdown(confirmed, paths))
    if literal is not None and literal in set(units["setting"]):
        lit = units[units["setting"] == literal].sort_values("screen_score").iloc[0]
        out.append(
            f"The thesis' literal reading ({_values_text(lit, paths)}) ranks "
            f"{int(lit['screen_rank'])} of {len(units)} units in the screen (score "
            f"{fmt(lit['screen_score'], 1)}, under {score.PROTOCOLS[lit['protocol']]}); "
            f"{'it is' if lit['within_noise'] else 'it is not'} within noise of the best"
            + (
                "."
                if literal not in set(confirmed["setting"])
                else _literal_confirmed(confirmed[confirmed["setting"] == literal])
            )
        )
    out.append("**Hypotheses** (their effects on the screen's score, every other factor fixed)")
    items = []
    h1 = effect_sentence(effects, "protocol", "H1, the protocol")
    if h1:
        answer = answers[answers["factor"] == "protocol"]
        if len(answer):
            a = answer.iloc[0]
            h1 = h1.removesuffix(".") + (
                f"; among the confirmed units the closest read {a['level']} "
                f"({'identified' if a['identified'] else 'not identified'}, above)."
            )
        items.append(h1)
    ties = [f for f in paths if f.endswith("tie_break")]
    for f in ties:
        items.append(effect_sentence(effects, f, f"H2, {short[f]}"))
    if not ties:
        items.append("H2, tie-breaking: not swept in this study.")
    best_row = confirmed.sort_values("score").iloc[0]
    if f32 is not None and len(f32):
        items.append(float32_sentence(f32, best_row["score_low"], best_row["score_high"]))
    else:
        items.append("H2, float32: not run in this study (`rank.float32_tables: false`).")
    if h3 is not None and len(h3):
        items.append(h3_sentence(h3, best_row["score_low"], best_row["score_high"]))
    else:
        items.append("H3, the maps: not run in this study (`rank.map_variants: false`).")
    out.append("\n".join(f"- {t}" for t in items))
    if cell_frame is not None and len(cell_frame):
        out.append("**The closest unit, cell by cell** (at the confirmation's seeds)")
        out.append(_cells_markdown(cell_frame))
    if path_frame is not None and len(path_frame):
        out.append(
            "**Steps and decisions of the closest setting's method** (its confirmation runs: "
            "mean per final greedy episode over the seeds, beside our map's shortest path and "
            "fewest decisions to the goal, from the exact solver)"
        )
        out.append(_paths_markdown(path_frame))
    if named:
        out.append("**The thesis' claims under the closest setting** (confirmation runs)")
        out.append("\n".join(f"- `{v.id}` ({e}): {v.status}. {v.sentence}" for e, v in named))
    for table, md in tables.items():
        out.append(f"**Table {table} under the closest setting**")
        out.append(md)
    if contrasts_md:
        out.append(
            "**What moves the numbers** (measured contrasts over the settings of the screen; "
            "a factor's effect is its largest paired difference between a level and the "
            "first level, every other factor held fixed):"
        )
        for sentence, table in contrasts_md:
            out.append(f"- {sentence}")
            out.append(table)
    return "\n\n".join(out) + "\n"


def _by_claim(named, verdict) -> list[str]:
    """``claim (experiment, ...)`` for the claims with this verdict, in order."""
    where: dict[str, list[str]] = {}
    for experiment, v in named:
        if v.verdict is verdict:
            where.setdefault(v.id, []).append(experiment)
    return [f"{i} ({', '.join(e)})" for i, e in where.items()]
