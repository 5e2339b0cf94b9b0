"""The readings study of a ranked experiment (docs/readings.md): score the screen's
settings under every protocol against the thesis' table cells in units of noise, confirm
every setting within noise of the best on the thesis' own specs at fresh seeds (another
root seed, so the two stages share no run), resample the seeds of both stages to see
how often each choice wins, test the hypotheses, and write the study's files into the
experiment's folder. The rules are ``sensecost.report.score``; the prose is
``sensecost.report.readings``."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from sensecost.core.files import write_if_changed
from sensecost.core.version import REPORT_SOURCES, code_digest
from sensecost.envs.maps import NAMED_MAPS, mark_stochastic
from sensecost.experiment.load import SpecError, _short_names, load_spec
from sensecost.pipeline.outputs import analysis_version, write_csv
from sensecost.pipeline.plans import plan
from sensecost.report import score as sc
from sensecost.report.claims import report_of
from sensecost.report.readings import (
    contrast_markdown,
    contrasts,
    explain_contrast,
    setting_overrides,
    settings,
    study_markdown,
)
from sensecost.report.readme import thesis_table_markdown
from sensecost.report.thesis_claims import evaluate_report

#: The last line of study.md records the digest of the study's inputs (``study_digest``).
DIGEST_MARK = "<!-- study inputs: "
#: The bootstrap streams of the two stages (fixed, so a rerun draws the same resamples).
SCREEN_STREAM, CONFIRM_STREAM = 2024, 2025


def study_digest(exp_results, spec_folder: Path, confirm, overrides: dict | None) -> str:
    """A digest of everything the study reads: the screen's inputs (its manifest's
    ``inputs_sha256``), the confirmation specs' bytes, the quick overrides, the thesis'
    values and the study's code (the report's and this module's). Equal digests mean an
    equal study."""
    h = hashlib.sha256()
    h.update(str(exp_results.manifest.get("inputs_sha256")).encode())
    h.update(analysis_version().encode())
    h.update(json.dumps(overrides or {}, sort_keys=True).encode())
    for name in confirm:
        path = spec_folder / f"{name}.yaml"
        h.update(path.read_bytes() if path.exists() else b"missing")
    h.update(code_digest((*REPORT_SOURCES, *STUDY_SOURCES)).encode())
    return h.hexdigest()[:16]


#: The study's own code beside the report's: its selection and confirmation rules.
STUDY_SOURCES = ("pipeline/study.py",)


def recorded_study_digest(folder: Path) -> str | None:
    """The digest recorded in ``folder/study.md`` (None without one)."""
    path = Path(folder) / "study.md"
    if not path.exists():
        return None
    last = path.read_text().rstrip().splitlines()[-1:]
    if last and last[0].startswith(DIGEST_MARK):
        return last[0][len(DIGEST_MARK) :].removesuffix(" -->")
    return None


#: The files ``study`` writes into the experiment's folder.
STUDY_FILES = (
    "settings.csv",
    "units.csv",
    "factors.csv",
    "cells.csv",
    "confirmed.csv",
    "hypotheses.csv",
    "study.md",
)


class NotCached(Exception):
    """A study's plan whose runs are not all in the cache (``reproduce`` without
    ``--study`` computes none)."""


@dataclasses.dataclass
class PublishedStudy:
    """A study's results folder as last published (its ``study.md``), for the README when
    its runs are not in the cache: no frames, only the section's text
    (``sensecost.report.readme`` reads ``published_only``)."""

    path: Path
    manifest: dict
    published_only: bool = True

    @classmethod
    def of(cls, spec_file: Path, folder: Path) -> PublishedStudy | None:
        """The published study of ``spec_file`` in ``folder`` (None without study.md)."""
        folder = Path(folder)
        if not (folder / "study.md").exists():
            return None
        spec = load_spec(spec_file)[0].spec
        dumped = spec.model_dump(mode="json", exclude_none=True)
        manifest = {"experiment": spec.name, "spec": dumped, "spec_file": str(spec_file)}
        return cls(path=folder, manifest=manifest)

    @property
    def summary(self) -> pd.DataFrame:
        return pd.DataFrame(columns=["point", "env", "agent"])

    @property
    def curves(self) -> pd.DataFrame:
        return pd.DataFrame(columns=["point", "env", "agent", "episode", "mean"])


def confirm_root_seed(screen: int, report) -> tuple[int, int]:
    """(the screen's root seed ``screen``, the confirmation's); raises SpecError when
    they are the same (the confirmation would rerun the screen's seeds)."""
    confirm = report.rank.confirm_root_seed
    confirm = screen + 1 if confirm is None else int(confirm)
    if confirm == screen:
        raise SpecError(
            f"the readings study's confirmation root seed ({confirm}) is the screen's: the "
            "confirmation would rerun the screen's seeds. Set report.rank.confirm_root_seed "
            "to another value (or leave it out: the screen's plus one)."
        )
    return screen, confirm


def check_study(spec, report, spec_folder: Path) -> None:
    """Refuse, before anything is computed, a study that could not be completed: root
    seeds that repeat (``study_roots``), confirm specs (``rank.confirm``, beside the spec
    in ``spec_folder``) that together lack an env of the thesis' cells the screen
    scores, or one that lacks either of its two agents. Raises SpecError."""
    study_roots(int(spec.root_seed), report)
    cells = sc.thesis_cells(report.tables)
    needed = set(cells["env"]) & {env.label for env in spec.envs}
    agents = {a for a in (report.baseline, report.method) if a is not None}
    covered: set[str] = set()
    lacking = []
    for name in report.rank.confirm:
        loaded = load_spec(spec_folder / f"{name}.yaml")[0].spec
        covered |= {env.label for env in loaded.envs}
        lacking += [f"{a} (in {name})" for a in sorted(agents - set(loaded.agents))]
    lacking = sorted(needed - covered) + lacking
    if lacking:
        raise SpecError(
            f"the readings study's confirmation specs ({', '.join(report.rank.confirm)}) "
            f"do not give every cell the screen scores: they lack {', '.join(lacking)}. "
            "Name confirm specs (report.rank.confirm) whose envs and agents include the "
            "screen's."
        )


def confirmation_settings(units: pd.DataFrame, top: int, cap: int) -> tuple[list, list]:
    """(the settings to confirm, the settings within noise of the best): every setting
    with a unit within noise, and the ``top`` best settings by their best unit's screen
    score, best first, at most ``cap``."""
    order = units.sort_values("screen_score", kind="stable")
    ranked = list(dict.fromkeys(order["setting"]))
    near = list(dict.fromkeys(order.loc[order["within_noise"], "setting"]))
    wanted = set(near) | set(ranked[:top])
    return [s for s in ranked if s in wanted][:cap], near


def _point_setting(setting_frame: pd.DataFrame) -> dict[str, str]:
    out = {}
    for r in setting_frame.to_dict("records"):
        for p in str(r["points"]).split(" | "):
            out[p] = r["setting"]
    return out


def _fewest(summary: pd.DataFrame, roles: dict) -> dict:
    """(env, thesis agent) -> the fewest decisions that reach our goal (DP)."""
    out = {}
    if "limit_decisions" not in summary:
        return out
    for r in summary.to_dict("records"):
        role = roles.get(r["agent"])
        if role is not None and not pd.isna(r["limit_decisions"]):
            out.setdefault((r["env"], role), float(r["limit_decisions"]))
    return out


def variant_envs(spec) -> list:
    """The spec's envs with each stochastic named map of the thesis replaced by its
    alternative reconstruction (hypothesis H3): every free cell stochastic, the same slip,
    under the same label (so its table cells are matched)."""
    out = []
    for e in spec.envs:
        name = e.id if e.id is not None else None
        base = NAMED_MAPS.get(name) if name else None
        if base is not None and "~" in "".join(base.rows):
            rows = list(mark_stochastic(tuple(r.replace("~", ".") for r in base.rows), range(99)))
            out.append({"name": e.name or name, "map": rows, "slip": base.slip})
        else:
            out.append(e.model_dump(exclude_none=True, exclude_defaults=True))
    return out


def _confirm_runs(setting_row, paths, specs, folder: Path, tag: str, extra: dict, run):
    """Run the confirm ``specs`` in one setting with ``extra`` overrides; (runs frame,
    evals frame, named verdicts, table markdown by table, cache keys)."""
    runs, evals, named, tables, keys = [], [], [], {}, set()
    for spec in specs:
        loaded = load_spec(spec)[0].spec
        over = {**setting_overrides(setting_row, paths, list(loaded.agents)), **extra}
        if "envs" in extra and callable(extra["envs"]):
            over["envs"] = extra["envs"](loaded)
        p = plan(spec, out=folder, overrides=over)
        # a confirmation's figures are shown by no report: not drawn
        p = dataclasses.replace(p, out_dir=folder / tag / p.points[0].spec.name, figures=False)
        keys |= {t.key for t in p.tasks}
        res = run(p)
        r = res.runs.copy()
        r["point"] = setting_row["setting"]
        runs.append(r)
        e = res.evals.copy()
        e["point"] = setting_row["setting"]
        evals.append(e)
        verdicts = evaluate_report(res)
        named += [(p.points[0].spec.name, v) for v in verdicts if not v.id.startswith("table-")]
        report = report_of(res)
        for t in report.tables if report is not None else []:
            tables[t] = thesis_table_markdown(verdicts, t)
    return pd.concat(runs), pd.concat(evals), named, tables, keys


def study_roots(screen_root: int, report) -> list[tuple[int, int]]:
    """(screen root seed, confirmation root seed) of the study and of each replicate
    (``rank.replicates``: the screen rerun at that root seed, confirmed at the next);
    raises SpecError unless every root seed is distinct (two stages sharing a root seed
    would share their runs)."""
    screen, confirm = confirm_root_seed(screen_root, report)
    pairs = [(screen, confirm)] + [(int(r), int(r) + 1) for r in report.rank.replicates]
    seen = [x for pair in pairs for x in pair]
    if len(set(seen)) != len(seen):
        raise SpecError(
            f"the readings study's root seeds {pairs} (screen, confirmation; the study's "
            "first, then each of rank.replicates with the next root seed for its "
            "confirmation) repeat a root seed: two stages would share their runs. Choose "
            "replicates whose root seeds, and the ones after them, are all different."
        )
    return pairs


def _stage(exp_results, report, spec_folder: Path, run, overrides, confirm_root, folder):
    """One screen and its confirmation: the screen's units scored and resampled, every
    setting within noise (and the best ``rank.top``) confirmed at ``confirm_root`` into
    ``folder``, the confirmed units scored and resampled, the answers per factor."""
    rank = report.rank
    paths = list(exp_results.manifest.get("sweep") or {})
    factors = [*paths, "protocol"]
    roles = {report.baseline: "q", report.method: "ours"}
    setting_frame = settings(exp_results)
    point_setting = _point_setting(setting_frame)
    cells = sc.thesis_cells(report.tables)
    cells = cells[cells["env"].isin(set(exp_results.summary["env"]))].reset_index(drop=True)
    unverifiable = sc.unverifiable_cells(cells, _fewest(exp_results.summary, roles))
    scored = cells[~cells["cell"].isin(set(unverifiable["cell"]))].reset_index(drop=True)

    # --- the screen
    values = sc.seed_values(exp_results.runs, exp_results.evals, roles)
    screen = sc.score_data(
        values, point_setting, scored, setting_frame[["setting", *paths]], rank.protocols
    )
    s_point = sc.scores(screen)
    s_boot = sc.bootstrap_scores(
        screen, sc.resample_counts(screen.n, rank.resamples, SCREEN_STREAM)
    )
    near = sc.within_noise(s_point, s_boot)
    units = screen.units.copy()
    units["screen_score"] = s_point
    units["screen_wins"] = sc.win_shares(s_boot, units["unit"]).to_numpy()
    units["within_noise"] = near
    units["screen_rank"] = units["screen_score"].rank(method="first").astype(int)
    screen_id = sc.identification(s_boot, units, factors)

    # --- the confirmation: the best `top` settings and every other within noise of the
    # best, best first, up to `confirm_max`
    chosen, near_settings = confirmation_settings(units, rank.top, rank.confirm_max)
    specs = [spec_folder / f"{name}.yaml" for name in rank.confirm]
    extra = {"root_seed": confirm_root, "seeds": rank.confirm_seeds}
    if overrides and "episodes" in overrides:
        extra["episodes"] = overrides["episodes"]
    rows = setting_frame.set_index("setting")
    c_runs, c_evals, named, tables, c_keys = [], [], {}, {}, set()
    for i, setting in enumerate(chosen, 1):
        row = rows.loc[setting].copy()
        row["setting"] = setting
        r, e, n, t, k = _confirm_runs(row, paths, specs, folder, f"confirm-{i}", extra, run)
        c_runs.append(r)
        c_evals.append(e)
        named[setting], tables[setting], c_keys = n, t, c_keys | k
    shared = len(c_keys & set(exp_results.runs["key"]))
    c_runs = pd.concat(c_runs)
    c_values = sc.seed_values(c_runs, pd.concat(c_evals), roles)
    try:
        conf = sc.score_data(
            c_values,
            {s: s for s in chosen},
            scored,
            setting_frame[["setting", *paths]],
            rank.protocols,
        )
    except ValueError as exc:
        raise SpecError(
            f"the readings study's confirmation specs ({', '.join(rank.confirm)}) do not "
            f"give every cell the screen scores: {exc}. Name confirm specs (report.rank."
            "confirm) whose envs and agents include the screen's."
        ) from None
    c_point = sc.scores(conf)
    c_boot = sc.bootstrap_scores(conf, sc.resample_counts(conf.n, rank.resamples, CONFIRM_STREAM))
    c_lo, c_hi = np.quantile(c_boot, [0.025, 0.975], axis=0)
    confirmed = conf.units.copy()
    confirmed["score"], confirmed["score_low"], confirmed["score_high"] = c_point, c_lo, c_hi
    confirmed["wins"] = sc.win_shares(c_boot, confirmed["unit"]).to_numpy()
    confirmed = confirmed.merge(units[["unit", "screen_score", "screen_rank"]], on="unit")
    confirm_id = sc.identification(c_boot, conf.units, factors)
    return {
        "paths": paths,
        "factors": factors,
        "roles": roles,
        "setting_frame": setting_frame,
        "rows": rows,
        "cells": cells,
        "scored": scored,
        "unverifiable": unverifiable,
        "units": units,
        "screen_n": screen.n,
        "confirm_n": conf.n,
        "conf": conf,
        "confirmed": confirmed,
        "best": confirmed.loc[int(np.argmin(c_point))],
        "answers": sc.final_verdicts(screen_id, confirm_id),
        "chosen": chosen,
        "near_settings": near_settings,
        "shared": shared,
        "named": named,
        "tables": tables,
        "c_runs": c_runs,
        "c_values": c_values,
        "specs": specs,
        "extra": extra,
        "keys": c_keys | set(exp_results.runs["key"]),
    }


def study(exp_results, report, spec_folder: Path, run, overrides: dict | None = None) -> dict:
    """Run the readings study of one experiment and write its files into its folder
    (``STUDY_FILES``). ``run(plan) -> Results`` computes (or loads) a confirmation or a
    replicate's plan; ``overrides`` are the quick ones of this invocation (``--episodes``,
    ``--seeds``), applied to the replicates' screens too and ``--episodes`` to every
    confirmation (whose seeds are ``rank.confirm_seeds``). Returns the frames written, by
    file name."""

    folder = Path(exp_results.path)
    rank = report.rank
    digest = study_digest(exp_results, spec_folder, rank.confirm, overrides)
    if recorded_study_digest(folder) == digest and all((folder / n).exists() for n in STUDY_FILES):
        return {}
    screen_root = int((exp_results.manifest.get("spec") or {}).get("root_seed", 0) or 0)
    roots = study_roots(screen_root, report)
    main = _stage(exp_results, report, spec_folder, run, overrides, roots[0][1], folder)
    paths, roles, scored = main["paths"], main["roles"], main["scored"]
    short = dict(zip(paths, _short_names(paths), strict=True))
    stages = [main]
    spec_file = exp_results.manifest.get("spec_file")
    for screen_root, confirm_root in roots[1:]:
        sub = folder / f"replicate-{screen_root}"
        p = plan(spec_file, out=folder, overrides={**(overrides or {}), "root_seed": screen_root})
        p = dataclasses.replace(p, out_dir=sub, figures=False)
        stages.append(_stage(run(p), report, spec_folder, run, overrides, confirm_root, sub))
    shared_across = sum(
        len(a["keys"] & b["keys"]) for i, a in enumerate(stages) for b in stages[i + 1 :]
    )
    answers = sc.replicated_verdicts([s["answers"] for s in stages], [r for r, _ in roots])
    best = main["best"]

    # --- the hypotheses
    units, extra, specs, rows = main["units"], main["extra"], main["specs"], main["rows"]
    effects = sc.paired_effects(units, units.set_index("unit")["screen_score"], main["factors"])
    row = rows.loc[best["setting"]].copy()
    row["setting"] = best["setting"]

    def rerun(tag: str, over: dict) -> pd.DataFrame:
        """The closest setting's confirmation rerun with ``over`` into ``folder / tag``,
        scored per env beside the original (``_variant_frame``)."""
        r, e, _, _, _ = _confirm_runs(row, paths, specs, folder, tag, {**extra, **over}, run)
        unit = ({best["setting"]: best["setting"]}, scored, None, [best["protocol"]])
        return _variant_frame(
            sc.score_data(main["c_values"], *unit),
            sc.score_data(sc.seed_values(r, e, roles), *unit),
        )

    h3 = rerun("variant-maps", {"envs": variant_envs}) if rank.map_variants else None
    f32 = rerun("float32", {"agents.*.precision": "float32"}) if rank.float32_tables else None
    hypotheses = _hypotheses_frame(effects, h3, short, f32)
    cell_frame = _cell_frame(main["conf"], best["unit"])
    path_frame = _path_frame(main["c_runs"], best["setting"], exp_results.summary, roles)

    md = study_markdown(
        units=units,
        confirmed=main["confirmed"],
        answers=answers,
        effects=effects,
        h3=h3,
        f32=f32,
        paths=paths,
        screen_n=main["screen_n"],
        confirm_n=main["confirm_n"],
        roots=roots[0],
        shared=main["shared"],
        near_settings=main["near_settings"],
        chosen=main["chosen"],
        cells=main["cells"],
        unverifiable=main["unverifiable"],
        resamples=rank.resamples,
        named=main["named"].get(best["setting"], []),
        tables=main["tables"].get(best["setting"], {}),
        contrasts_md=_contrast_sentences(exp_results, main["setting_frame"], report, paths, short),
        literal=_literal_setting(main["setting_frame"], paths, spec_folder, rank.confirm),
        cell_frame=cell_frame,
        path_frame=path_frame,
        replicates=[
            {"roots": pair, "best": s["best"], "chosen": len(s["chosen"]), "shared": s["shared"]}
            for pair, s in zip(roots[1:], stages[1:], strict=True)
        ],
        shared_across=shared_across,
    )
    frames = {
        "settings.csv": main["setting_frame"],
        "units.csv": units,
        "factors.csv": answers,
        "cells.csv": cell_frame,
        "confirmed.csv": main["confirmed"],
        "hypotheses.csv": hypotheses,
    }
    for name, frame in frames.items():
        write_csv(folder / name, frame)
    write_if_changed(folder / "study.md", md + f"\n{DIGEST_MARK}{digest} -->\n")
    return frames


def _cell_frame(data: sc.ScoreData, unit: str) -> pd.DataFrame:
    """One row per scored cell of ``unit``: the thesis' value, our mean and seed sd, z."""
    u = list(data.units["unit"]).index(unit)
    z = sc.cell_z(data)[u]
    frame = data.cells.copy()
    frame["unit"] = unit
    frame["ours"] = data.values[u].mean(axis=1)
    frame["sd"] = data.values[u].std(axis=1, ddof=1) if data.n > 1 else 0.0
    frame["z"] = z
    return frame


def _path_frame(runs: pd.DataFrame, setting: str, summary: pd.DataFrame, roles: dict):
    """Per env: the method's mean env steps and decisions per final greedy episode in the
    closest setting's confirmation runs, beside our map's shortest path (the baseline's
    DP steps) and fewest decisions (the method's)."""
    method = next((a for a, r in roles.items() if r == "ours"), None)
    baseline = next((a for a, r in roles.items() if r == "q"), None)
    mine = runs[(runs["point"] == setting) & (runs["agent"] == method)]
    rows = []
    for env, sub in mine.groupby("env", sort=False):
        lim = summary[summary["env"] == env]
        q = lim[lim["agent"] == baseline]
        o = lim[lim["agent"] == method]
        rows.append(
            {
                "env": env,
                "steps": float(sub["steps"].mean()),
                "decisions": float(sub["decisions"].mean()),
                "success": float(sub["success"].mean()) if "success" in sub else math.nan,
                "shortest_path": float(q["limit_steps"].iloc[0]) if len(q) else math.nan,
                "fewest_decisions": float(o["limit_decisions"].iloc[0]) if len(o) else math.nan,
            }
        )
    return pd.DataFrame(rows)


def _variant_frame(original: sc.ScoreData, variant: sc.ScoreData) -> pd.DataFrame:
    """Per env: the sum of z over its cells in the original runs and in the variant's
    (H3: the alternative maps; H2: float32 tables)."""
    rows = []
    zo, zv = sc.cell_z(original)[0], sc.cell_z(variant)[0]
    for env in dict.fromkeys(original.cells["env"]):
        mask = (original.cells["env"] == env).to_numpy()
        rows.append(
            {"env": env, "original": float(zo[mask].sum()), "variant": float(zv[mask].sum())}
        )
    frame = pd.DataFrame(rows)
    frame["change"] = frame["variant"] - frame["original"]
    return frame


def _hypotheses_frame(effects: pd.DataFrame, h3, short, f32=None) -> pd.DataFrame:
    rows = [
        {"hypothesis": "H1", "what": "protocol", **r}
        for r in effects[effects["factor"] == "protocol"].to_dict("records")
    ]
    for r in effects.to_dict("records"):
        if str(r["factor"]).endswith("tie_break"):
            rows.append({"hypothesis": "H2", "what": short.get(r["factor"], r["factor"]), **r})
    variants = (
        ("H2", f32, "float32", "agents.*.precision", "float32"),
        ("H3", h3, "variant", "map", "every free cell stochastic"),
    )
    for hypothesis, frame, suffix, factor, level in variants:
        for r in [] if frame is None else frame.to_dict("records"):
            rows.append(
                {
                    "hypothesis": hypothesis,
                    "what": f"{r['env']} {suffix}",
                    "factor": factor,
                    "level": level,
                    "mean": r["variant"],
                    "paired": r["change"],
                    "pairs": 1,
                }
            )
    return pd.DataFrame(rows)


def _contrast_sentences(exp_results, setting_frame, report, paths, short) -> list:
    out = []
    for target in report.rank.explain:
        env, agent, metric = target.split("/")
        c = contrasts(exp_results.summary, setting_frame, env, agent, metric, paths)
        if not c.empty:
            c["factor"] = c["factor"].map(short)
        out.append(
            (
                explain_contrast(c, f"On {env}, the final {metric} of {agent}"),
                contrast_markdown(c) if not c.empty else "",
            )
        )
    return out


def _literal_setting(setting_frame: pd.DataFrame, paths, spec_folder: Path, confirm):
    """The setting whose values are those the confirm specs state (the literal reading),
    if the screen has it: each path's value as the first confirm spec resolves it."""

    if not confirm:
        return None
    spec = load_spec(spec_folder / f"{confirm[0]}.yaml")[0].spec
    agents = spec.resolved_agents()
    wanted = {}
    for p in paths:
        parts = p.split(".")
        if parts[0] == "agents":
            name = parts[1] if parts[1] != "*" else next(iter(agents))
            if name not in agents:
                continue
            wanted[p] = getattr(agents[name], parts[2])
        else:
            wanted[p] = getattr(spec, p)
    for r in setting_frame.to_dict("records"):
        if all(_same(r[p], v) for p, v in wanted.items()):
            return r["setting"]
    return None


def _same(a, b) -> bool:
    if isinstance(b, bool) or isinstance(a, bool):
        return str(a).lower() == str(b).lower()
    try:
        return math.isclose(float(a), float(b))
    except (TypeError, ValueError):
        return str(a) == str(b)
