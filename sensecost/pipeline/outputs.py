"""What a spec's runs leave in ``results/<name>/``, for any spec, chosen by its structure.

Always:

- ``manifest.json``: the resolved spec, sweep points, seeds, versions (package, kernel,
  analysis code), each run's key, status, timing and the commit that computed it, the
  list of outputs (per figure: its CSVs and how to redraw it), and the digest of the
  inputs they were made from;
- ``runs.csv``: the runs frame (one row per run; ``sensecost.analysis.frame``);
- ``summary.csv``: one row per (point, env, agent), 95% CIs and DP limits; ``table.md``;
- ``curves.csv``: learning curves; ``costs.csv``: returns net of observation prices.

By structure (never by name): with at most ``MAX_PANEL_ENVS`` envs, ``final.png`` (from
summary.csv) and ``curves.png`` (from curves.csv), restricted to the first sweep point
beyond ``MAX_SERIES`` series; ``sweep.png`` with several sweep points or variants (from
summary.csv); ``trajectories.csv``, ``visits.csv`` and one ``trajectories_<env>.png``
per grid env whose final episodes were recorded (``MAX_TRAJECTORY_SERIES`` series at
most); ``speed.csv`` when runs have evaluation points; across at least
``beyond.AGGREGATE_MIN_ENVS`` envs with a positive DP optimum, ``aggregate.csv``,
``improvement.csv``, ``profiles.csv`` and their figures. With ``tidy``:
``episodes.parquet`` and ``evals.parquet`` (or ``.csv``).

Every figure is drawn from its published CSV read back (``frame.read_csv`` of the very
text written), on every usable core (``forked.ForkMap``). Outputs are rebuilt only when
their inputs change (``inputs_digest``: spec, stored runs, analysis code version); a file
is rewritten only when its bytes change.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import os
import platform
import sys
import types
import warnings
from collections.abc import Callable, Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

import sensecost.analysis.figures  # noqa: F401 (imported once, before forking)
import sensecost.pipeline.publish as publish
from sensecost.analysis import beyond, figures
from sensecost.analysis.curves import curve_frame
from sensecost.analysis.figures import DPI, figure_args, median_seed
from sensecost.analysis.frame import (
    FLOAT_FORMAT,
    GROUP,
    csv_text,
    episode_frame,
    eval_frame,
    label_columns,
    read_csv,
    run_frame,
    task_frame,
)
from sensecost.analysis.summary import limits_frame, markdown_table, summarise
from sensecost.core.files import atomic_path, write_if_changed
from sensecost.core.version import (
    ANALYSIS_SOURCES,
    KERNEL_VERSION,
    PLAN_SOURCES,
    __version__,
    code_digest,
)
from sensecost.experiment.load import read_yaml
from sensecost.experiment.matrix import RunTask
from sensecost.pipeline.plans import SPEC_FILE, output_folder, resolved_spec_text
from sensecost.pipeline.results import MISSING, Results
from sensecost.run import store
from sensecost.run.options import TIDY_FORMATS

#: The per-env figures (final metrics, learning curves, sweeps, trajectories) are drawn
#: for at most this many envs (beyond, the aggregates across envs say more).
MAX_PANEL_ENVS = 12
#: The learning-curve and final-metric figures draw at most this many (point, agent)
#: series (lines or bars per env); beyond it, the first sweep point's (``drawn_points``).
MAX_SERIES = 16
#: Trajectories and visits are published for at most this many (point, env, agent)
#: series: all of them when they fit, else the first point's, whole envs in order while
#: they fit (a trajectory panel per series: more would not be read, and weigh megabytes).
MAX_TRAJECTORY_SERIES = 16
#: A figure is saved at ``figures.DPI``, or less for a figure so large that it would pass
#: this many pixels.
MAX_PIXELS = 4_000_000


# ----------------------------------------------------------------------------- files


def write_csv(path: Path, frame: pd.DataFrame) -> bool:
    """A published CSV (``frame.csv_text``), written only if it changed."""

    return write_if_changed(path, csv_text(frame))


def versions() -> dict:
    import matplotlib
    import numba

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "pandas": pd.__version__,
        "matplotlib": matplotlib.__version__,
        "sensecost": __version__,
        "kernel": KERNEL_VERSION,
        "analysis": analysis_version(),
    }


@lru_cache(maxsize=1)
def analysis_version() -> str:
    """12 hex digits identifying the code that turns runs into outputs: the syntax trees
    of ``ANALYSIS_SOURCES`` (without docstrings, as ``sensecost.core.version``) and the
    versions of pandas and matplotlib, which write the tables and draw the figures."""
    import matplotlib

    versions = f"{pd.__version__} {matplotlib.__version__} "
    return hashlib.sha256((versions + code_digest(ANALYSIS_SOURCES)).encode()).hexdigest()[:12]


# ----------------------------------------------------------------------------- inputs


def _spec_dumps(points) -> list:
    return [
        {"label": p.label, "values": p.values, "spec": p.spec.model_dump(mode="json")}
        for p in points
    ]


def stored_keys(tasks: Sequence[RunTask], cache: Path, results: dict | None = None) -> set[str]:
    """Cache keys of the tasks that are in ``results`` or stored in ``cache``."""
    results = results or {}
    keys = {t.key for t in tasks}
    return {k for k in keys if k in results or store.is_stored(cache, k)}


def runs_digest(tasks: Sequence[RunTask], stored: set[str]) -> str:
    """sha256 of every task's labels and key and whether it is stored: what the
    per-episode files hold (they change with nothing else but ``frame.py``)."""
    rows = [[t.point, t.env, t.agent, t.seed_index, t.key, t.key in stored] for t in tasks]
    return hashlib.sha256(json.dumps(rows).encode()).hexdigest()


def inputs_digest(
    points, tasks: Sequence[RunTask], stored: set[str], errors: dict, figures: bool = True
) -> str:
    """sha256 of what an experiment's outputs are made from: every point's resolved spec,
    every task's labels and key, which runs are stored (and the errors of failed ones),
    ``analysis_version``, and whether figures are drawn (``Plan.figures``)."""
    parts = {
        "analysis": analysis_version(),
        "points": _spec_dumps(points),
        "runs": runs_digest(tasks, stored),
        "errors": sorted((k, v) for k, v in errors.items() if v),
    }
    if not figures:  # absent when drawn, so that the usual folders keep their digests
        parts["figures"] = False
    blob = json.dumps(
        parts,
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def quick_digest(spec_sha256: str | None, overrides: dict) -> str:
    """sha256 of what decides a plan before it is validated: the spec file's bytes (their
    sha256 as planned: a spec edited while its runs compute no longer matches), the
    overrides (and command-line sweep axes), ``KERNEL_VERSION``, the code of
    ``PLAN_SOURCES`` (including the spec, env and agent models), ``analysis_version`` and
    the versions of sensecost and gymnasium (whose envs' P tables the runs use). Equal
    digests mean equal plans, so ``fresh_results`` can skip validation and planning."""
    import gymnasium

    parts = {
        "spec": spec_sha256,
        "overrides": overrides,
        "kernel": KERNEL_VERSION,
        "analysis": analysis_version(),
        "plan": code_digest(PLAN_SOURCES),
        "versions": [__version__, gymnasium.__version__],
    }
    blob = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def fresh_results(
    spec_file: str | Path,
    out: str | Path = "results",
    cache: str | Path = store.DEFAULT_CACHE,
    *,
    overrides: dict | None = None,
    sweep: dict | None = None,
    tidy: bool = False,
    tidy_format: str = "parquet",
):
    """The ``Results`` of ``spec_file`` when its outputs in ``out`` are up to date, found
    without validating or planning the spec (``quick_digest`` equal to the manifest's,
    every run the manifest lists stored in ``cache``, every output present); else None,
    and the caller plans and calls ``experiment_outputs`` as usual."""

    overrides = dict(overrides or {})
    try:
        data = read_yaml(Path(spec_file))[0]
        name = overrides.get("name", data.get("name")) if isinstance(data, dict) else None
    except Exception:  # an unreadable spec: planning reports it properly
        return None
    if not isinstance(name, str):
        return None
    try:
        out_dir = Path(out) / output_folder(name, overrides, sweep)
    except Exception:
        return None
    recorded = {**overrides, **({"sweep": sweep} if sweep else {})}
    note = read_note(out_dir)
    try:
        spec_sha256 = hashlib.sha256(Path(spec_file).read_bytes()).hexdigest()
    except OSError:
        return None
    if not note or note.get("quick_sha256") != quick_digest(spec_sha256, recorded):
        return None
    manifest = read_manifest(out_dir)
    if manifest is None or manifest.get("inputs_sha256") != note.get("inputs_sha256"):
        return None
    if manifest.get("spec_file") != str(Path(spec_file).resolve()):
        return None
    runs = manifest.get("runs", [])
    if any(r["status"] in MISSING for r in runs):
        return None
    if note.get("cache_sha256") != cache_fingerprint({r["key"] for r in runs}, cache):
        return None  # a run file is missing, or written since the outputs were made
    if not _outputs_intact(out_dir, manifest, tidy, tidy_format):
        return None
    return Results(out_dir, cache=cache)


#: Untracked file beside the manifest: the ``quick_digest`` of the plan whose outputs the
#: manifest describes (``fresh_results`` reads it; it is local, like the cache).
FRESH_NOTE = ".fresh.json"


def cache_fingerprint(keys, cache: Path) -> str | None:
    """sha256 of the cache folder and of each run file's size and modification time (a
    stat per key); None when one is not stored. A file written since (a recomputed or a
    damaged run) changes it, so runs are verified again (loaded whole) before outputs
    are trusted to be up to date."""
    cache = Path(cache)
    rows = [str(cache.resolve())]
    for key in sorted(set(keys)):
        try:
            st = os.stat(store.path_for(cache, key))
        except OSError:
            return None
        rows.append(f"{key} {st.st_size} {st.st_mtime_ns}")
    return hashlib.sha256("\n".join(rows).encode()).hexdigest()


def read_note(out_dir: Path) -> dict:
    try:
        return json.loads((Path(out_dir) / FRESH_NOTE).read_text())
    except (OSError, ValueError):
        return {}


def note_fresh(plan, digest: str, cache: Path, stored: set[str]) -> None:
    """Record that ``plan.out_dir`` holds the outputs of inputs ``digest`` for this plan,
    made from the (verified) run files of ``stored`` as they are now."""
    note = {
        "quick_sha256": quick_digest(plan.spec_sha256, plan.overrides),
        "inputs_sha256": digest,
        "cache_sha256": cache_fingerprint(stored, cache),
    }
    with contextlib.suppress(OSError):  # only an optimisation
        write_if_changed(plan.out_dir / FRESH_NOTE, json.dumps(note, sort_keys=True) + "\n")


def runs_verified(plan, cache: Path, stored: set[str]) -> bool:
    """Whether the run files of ``stored`` are the ones the outputs were last made (or
    checked) from, by ``cache_fingerprint`` against the note."""
    fingerprint = read_note(plan.out_dir).get("cache_sha256")
    return fingerprint is not None and fingerprint == cache_fingerprint(stored, cache)


def tidy_name(name: str, tidy_format: str) -> str:
    return f"{name}.{tidy_format}"


def read_manifest(out_dir: Path) -> dict | None:
    try:
        return json.loads((Path(out_dir) / "manifest.json").read_text())
    except (OSError, ValueError):
        return None


def up_to_date(
    plan,
    cache: Path,
    *,
    tidy: bool = False,
    tidy_format: str = "parquet",
    stored: set[str] | None = None,
    errors: dict | None = None,
) -> bool:
    """Whether ``plan.out_dir`` holds the outputs of exactly these inputs (and, with
    ``tidy``, the per-episode files in ``tidy_format``): then nothing needs rebuilding."""
    manifest = read_manifest(plan.out_dir)
    if manifest is None:
        return False
    stored = stored_keys(plan.tasks, cache) if stored is None else stored
    if manifest.get("inputs_sha256") != inputs_digest(
        plan.points, plan.tasks, stored, errors or {}, plan.figures
    ):
        return False
    return _outputs_intact(plan.out_dir, manifest, tidy, tidy_format)


def _published_files(manifest: dict, tidy_record: dict | None) -> list[str]:
    """Every file of a published set but the manifest: tables, texts, figures, the
    resolved spec and the per-episode files."""
    listed = manifest.get("outputs") or {}
    files = [*listed.get("tables", []), *listed.get("figures", {}), SPEC_FILE]
    return files + list((tidy_record or {}).get("files", []))


def _outputs_intact(out_dir: Path, manifest: dict, tidy: bool, tidy_format: str) -> bool:
    """Whether every output ``manifest`` lists (tables, figures, the resolved spec, and
    with ``tidy`` the per-episode files in ``tidy_format``) is in ``out_dir`` with the
    bytes it was published with (``publish.outputs_intact``): an edited or deleted
    output is not up to date."""
    record = manifest.get("tidy") or {}
    if tidy and record.get("format") != tidy_format:
        return False
    files = _published_files(manifest, record if tidy else None)
    return publish.outputs_intact(out_dir, manifest, files)


# ----------------------------------------------------------------------------- analyses


def _report(spec):
    return getattr(spec, "report", None)


def _agent_in_role(spec, runs: pd.DataFrame, field: str, kind: str) -> str | None:
    """The agent the report block names in ``field``, else the first agent of ``kind``
    (None if there is none)."""
    report = _report(spec)
    agents = list(dict.fromkeys(runs.agent))
    wanted = getattr(report, field, None) if report is not None else None
    if wanted in agents:
        return wanted
    kinds = dict(zip(runs.agent, runs.kind, strict=True))
    return next((a for a in agents if kinds[a] == kind), None)


def baseline_agent(spec, runs: pd.DataFrame) -> str | None:
    """The agent others are compared with: the report block's ``baseline``, else the
    first agent of kind q; None if there is none."""
    return _agent_in_role(spec, runs, "baseline", "q")


def reference_agent(spec, runs: pd.DataFrame) -> str:
    """The agent whose probability of improvement over the others is reported: the
    report block's ``method``, else the first agent of kind skip, else the first agent."""
    return _agent_in_role(spec, runs, "method", "skip") or runs.agent.iloc[0]


def with_labels(frame: pd.DataFrame, summary: pd.DataFrame, columns: list[str]) -> pd.DataFrame:
    """``frame`` (with point, env, agent) with ``columns`` of the summary after agent."""

    cols = [c for c in columns if c not in frame.columns]
    if not cols or frame.empty:
        return frame
    merged = frame.merge(summary[[*GROUP, *cols]], on=GROUP, how="left")
    order = list(frame.columns)
    at = order.index("agent") + 1
    return merged[[*order[:at], *cols, *order[at:]]]


def drawn_points(summary: pd.DataFrame) -> dict:
    """The args that restrict the learning-curve and final-metric figures to the first
    sweep point when all points would make more than ``MAX_SERIES`` (point, agent) lines
    per panel (sweep.png shows every point); {} when all fit."""
    series = summary[["point", "agent"]].drop_duplicates()
    if len(series) <= MAX_SERIES:
        return {}
    return {"points": [str(summary.point.iloc[0])]}


def trajectory_series(keys: list[tuple]) -> list[tuple]:
    """The (point, env, agent) series whose trajectories are published: every one up to
    ``MAX_TRAJECTORY_SERIES``, else the first point's, whole envs while they fit."""
    if len(keys) <= MAX_TRAJECTORY_SERIES:
        return keys
    first = [k for k in keys if k[0] == keys[0][0]]
    out: list[tuple] = []
    for env in dict.fromkeys(k[1] for k in first):
        members = [k for k in first if k[1] == env]
        if len(out) + len(members) > MAX_TRAJECTORY_SERIES:
            break
        out += members
    return out or first[:MAX_TRAJECTORY_SERIES]


def grid_frames(tasks, results, runs: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(trajectories, visits) of the median seed of each (point, env, agent) on a grid env
    whose final greedy episodes were recorded (``figures.median_seed``), for the series
    of ``trajectory_series``.

    trajectories: point, env, agent, seed, episode, state, row, col, action, k, executed
    (one row per recorded decision). visits: point, env, agent, seed, source ("final":
    the recorded final greedy episodes; "train": every training episode), state, row,
    col, cell (map character), stochastic, visits (one row per cell and source).
    """

    by_key = {(t.point, t.env, t.agent, t.seed_index): t for t in tasks if t.key in results}
    groups = {}
    for key, g in runs.groupby(GROUP, sort=False):
        first = by_key[(*key, int(g.seed.iloc[0]))]
        if first.config.env.mdp().grid is not None and first.config.eval.trajectory_episodes:
            groups[key] = g
    traj_parts, visit_parts = [], []
    for key in trajectory_series(list(groups)):
        g = groups[key]
        mdp = by_key[(*key, int(g.seed.iloc[0]))].config.env.mdp()
        seed = int(g.seed.iloc[median_seed(g.ext_return.to_numpy(), g.decisions.to_numpy())])
        r = results[by_key[(*key, seed)].key]
        h, w = mdp.shape
        labels = dict(zip(GROUP, key, strict=True))
        rec = np.asarray(r.records, dtype=np.int64).reshape(-1, 5)
        traj_parts.append(
            pd.DataFrame(
                {
                    **labels,
                    "seed": seed,
                    "episode": rec[:, 0],
                    "state": rec[:, 1],
                    "row": rec[:, 1] // w,
                    "col": rec[:, 1] % w,
                    "action": rec[:, 2],
                    "k": rec[:, 3],
                    "executed": rec[:, 4],
                }
            )
        )
        states = np.arange(h * w)
        stochastic = (
            np.asarray(mdp.stochastic, dtype=bool)
            if mdp.stochastic is not None
            else np.zeros(h * w, dtype=bool)
        )
        counts = [("final", r.visits)]
        if getattr(r, "train_visits", None) is not None:
            counts.append(("train", r.train_visits))
        for source, values in counts:
            visit_parts.append(
                pd.DataFrame(
                    {
                        **labels,
                        "seed": seed,
                        "source": source,
                        "state": states,
                        "row": states // w,
                        "col": states % w,
                        "cell": list("".join(mdp.grid)),
                        "stochastic": stochastic,
                        "visits": np.asarray(values, dtype=np.int64),
                    }
                )
            )

    def cat(parts):
        return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()

    return cat(traj_parts), cat(visit_parts)


# ----------------------------------------------------------------------------- figures


def _points(frame: pd.DataFrame, points: list[str] | None) -> pd.DataFrame:
    return frame if points is None else frame[frame.point.isin(points)]


def _draw_curves(frames, envs=None, points=None, **facts):

    return figures.curves_figure(_points(frames["curves.csv"], points), envs=envs, **facts)


def _draw_final(frames, points=None, **facts):

    return figures.final_figure(_points(frames["summary.csv"], points), **facts)


def _draw_sweep(frames, **facts):

    return figures.sweep_figure(frames["summary.csv"], **facts)


def _draw_trajectories(frames, env, **facts):

    return figures.trajectories_figure(
        frames["trajectories.csv"], frames["visits.csv"], env, **facts
    )


def _draw_profiles(frames, **facts):

    return figures.plot_profiles(frames["profiles.csv"], caption=figures.aggregate_caption(**facts))


def _draw_aggregate(frames, **facts):

    table = frames["aggregate.csv"]
    return figures.plot_aggregate_intervals(
        table[table.score == "final"], caption=figures.aggregate_caption(**facts)
    )


def _draw_improvement(frames, **facts):

    table = frames["improvement.csv"]
    return figures.plot_improvement(
        table[table.score == "final"], caption=figures.aggregate_caption(**facts)
    )


#: Figure kind -> draw(frames by CSV name, **args) -> Figure.
DRAW: dict[str, Callable] = {
    "curves": _draw_curves,
    "final": _draw_final,
    "sweep": _draw_sweep,
    "trajectories": _draw_trajectories,
    "profiles": _draw_profiles,
    "aggregate": _draw_aggregate,
    "improvement": _draw_improvement,
}


def png_bytes(fig) -> bytes:
    """A figure as PNG bytes (the same bytes for the same drawing), at ``figures.DPI`` or
    less for a figure larger than ``MAX_PIXELS``. Drawn once on an Agg canvas (layout,
    then the drawing: ``savefig`` would lay it out in a first, blind drawing)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    width, height = fig.get_size_inches()
    fig.set_dpi(min(DPI, int((MAX_PIXELS / (width * height)) ** 0.5)))
    canvas = FigureCanvasAgg(fig)
    with warnings.catch_warnings():  # a crowded figure is still saved, as it is
        warnings.filterwarnings("ignore", "constrained_layout not applied", UserWarning)
        canvas.draw()
    return _palette_png(np.asarray(canvas.buffer_rgba())[..., :3])


def _palette_png(rgb: np.ndarray) -> bytes:
    """The PNG of an RGB image with at most 256 colours (median cut, no dithering: the
    same image gives the same bytes), under half the size of the full-colour file."""
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(rgb))
    small = image.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out = io.BytesIO()
    small.save(out, format="PNG")  # optimize=True: 10% smaller, 4 times slower
    return out.getvalue()


#: Figure kinds drawn first, the slowest (a panel per env or per series): the last figure
#: drawn, while the other cores wait, is then a small one.
DRAWN_FIRST = ("curves", "trajectories")


def figure_pool(figures: dict[str, dict], frames: dict[str, pd.DataFrame]):
    """A context manager whose value's ``results()`` are (name, PNG bytes) pairs: each
    figure entry (name -> entry of ``outputs.figures``) drawn from ``frames`` (the
    published tables by file name), ``DRAWN_FIRST`` first.

    They are drawn in this process, one after the other, when ``results()`` is called:
    that was the fastest on two cores. On the cliff spec (six figures, a loaded machine)
    drawing took 8 to 13 s here and 11 to 29 s on two of joblib's loky worker processes,
    each of which first imports pandas, matplotlib and this module (2 to 4 s); joblib's
    threads hold the GIL (11 s), and forking beside the progress display's thread is not
    safe."""

    def draw(name: str) -> tuple[str, bytes]:
        entry = figures[name]
        fig = DRAW[entry["kind"]]({d: frames[d] for d in entry["data"]}, **entry["args"])
        return name, png_bytes(fig)

    order = sorted(figures, key=lambda name: figures[name]["kind"] not in DRAWN_FIRST)
    drawn = types.SimpleNamespace(results=lambda: [draw(name) for name in order])
    return contextlib.nullcontext(drawn)


def draw_figure(out_dir: Path, entry: dict):
    """Draw one figure of an experiment's manifest (``outputs.figures``) from its CSVs in
    ``out_dir``: what the published PNG shows, from the published data."""

    frames = {name: read_csv(Path(out_dir) / name) for name in entry["data"]}
    return DRAW[entry["kind"]](frames, **entry.get("args", {}))


def _safe(label: str) -> str:
    """A file-name part for ``label``: itself when every character is safe, else the
    safe characters and a short hash of the exact label (``m+1`` and ``m-1`` differ)."""
    safe = "".join(ch if ch.isalnum() or ch in "._-" else "-" for ch in label)
    if safe == label:
        return safe
    return f"{safe}-{hashlib.sha256(label.encode()).hexdigest()[:8]}"


# ----------------------------------------------------------------------------- render


def _load_stored(tasks, cache: Path, results: dict) -> tuple[dict, dict, list[str]]:
    """(results, metas, corrupt messages): every stored run of ``tasks``."""
    results = dict(results)
    metas: dict[str, dict] = {}
    corrupt = []
    for t in tasks:
        if t.key in metas:
            continue
        if t.key not in results:
            try:
                results[t.key], metas[t.key] = store.load_run(cache, t.key)
                continue
            except FileNotFoundError:
                continue
            except store.CorruptRun as exc:
                corrupt.append(str(exc))
                continue
        metas[t.key] = store.load_meta(cache, t.key)
    return results, metas, corrupt


def render(
    plan,
    cache: Path,
    results: dict,
    metas: dict,
    *,
    tidy: bool,
    tidy_format: str,
    seed: int = 0,
) -> tuple[dict, dict, dict]:
    """Compute every frame of ``plan``'s stored runs and write the tables and figures.

    Returns (the published tables by file name, as read back from their CSV text;
    outputs {"tables": [...], "figures": {...}}; the tidy record or None).
    """

    out = plan.out_dir
    spec = plan.points[0].spec
    tasks = plan.tasks
    out.mkdir(parents=True, exist_ok=True)
    runs = run_frame(tasks, results, metas)
    labels = label_columns(runs)
    evals = (
        eval_frame(tasks, results, labels)
        if tidy
        else eval_frame(tasks, results, [*GROUP, "seed"], metrics=("ext_return", "decisions"))
    )
    summary = summarise(runs, evals, limits_frame(tasks), seed=seed)
    tables: dict[str, pd.DataFrame] = {"runs.csv": runs, "summary.csv": summary}
    figures: dict[str, dict] = {}
    texts: dict[str, str] = {}
    if not runs.empty:
        labels = [c for c in labels if c != "seed"]
        tables["curves.csv"] = with_labels(curve_frame(tasks, results, seed=seed), summary, labels)
        report = _report(spec)
        costs = getattr(report, "obs_costs", None) or beyond.default_obs_costs(runs)
        tables["costs.csv"] = beyond.costs_table(runs, costs, summary, seed=seed)
        if len(evals):
            base = baseline_agent(spec, runs)
            tables["speed.csv"] = beyond.speed_table(evals, summary, base, seed=seed)
        texts["table.md"] = markdown_table(summary)
        shown = drawn_points(summary)
        facts = figure_args(tasks, summary)  # what the CSVs do not say: seeds, same runs
        envs = list(dict.fromkeys(summary.env))
        if len(envs) <= MAX_PANEL_ENVS:  # figures with a panel or a bar group per env
            figures["final.png"] = {
                "kind": "final",
                "data": ["summary.csv"],
                "args": {**shown, **facts["final"]},
            }
            figures["curves.png"] = {
                "kind": "curves",
                "data": ["curves.csv"],
                "args": {**shown, **facts["curves"]},
            }
            traj, visits = grid_frames(tasks, results, runs)
            if not visits.empty:
                tables["trajectories.csv"] = with_labels(traj, summary, labels)
                tables["visits.csv"] = with_labels(visits, summary, labels)
                for env in dict.fromkeys(visits.env):
                    figures[f"trajectories_{_safe(env)}.png"] = {
                        "kind": "trajectories",
                        "data": ["trajectories.csv", "visits.csv"],
                        "args": {"env": env, **facts["trajectories"]},
                    }
        if summary.point.nunique() > 1 and len(envs) <= MAX_PANEL_ENVS:
            figures["sweep.png"] = {
                "kind": "sweep",
                "data": ["summary.csv"],
                "args": facts["sweep"],
            }
        tables.update(_aggregates(plan, runs, evals, summary, seed))
        if "aggregate.csv" in tables:
            for name, kind, data in (
                ("profiles.png", "profiles", "profiles.csv"),
                ("aggregate.png", "aggregate", "aggregate.csv"),
                ("improvement.png", "improvement", "improvement.csv"),
            ):
                figures[name] = {"kind": kind, "data": [data], "args": facts["aggregates"]}
        if not plan.figures:
            figures = {}
    published_frames = {}
    for name, frame in tables.items():  # as a reader of the file sees it: what is drawn
        text = csv_text(frame)
        write_if_changed(out / name, text)
        published_frames[name] = read_csv(text)
    for name, text in texts.items():
        write_if_changed(out / name, text)
    with figure_pool(figures, published_frames) as pool:  # drawing while the rest is written
        tidy_record = write_tidy_files(plan, results, tidy_format, evals) if tidy else None
        pngs = dict(pool.results())
    for name in figures:
        write_if_changed(out / name, pngs[name])
    outputs = {"tables": [*tables, *texts], "figures": figures}
    return published_frames, outputs, tidy_record


def write_tidy_files(plan, results, tidy_format: str, evals=None) -> dict:
    """episodes.<format> and evals.<format> of the stored runs, with the id columns of
    ``frame.label_columns`` (join runs.csv on point, env, agent, seed for the rest);
    returns the manifest's tidy record (format, files, the runs' digest)."""

    tasks = plan.tasks
    labels = label_columns(task_frame([t for t in tasks if t.key in results]))
    if evals is None:
        evals = eval_frame(tasks, results, labels)
    record = {"format": tidy_format, "files": [], "runs_sha256": runs_digest(tasks, set(results))}
    episodes = episode_frame(tasks, results, labels)
    for name, frame in (("episodes", episodes), ("evals", evals)):
        file = tidy_name(name, tidy_format)
        write_tidy(plan.out_dir / file, frame, tidy_format)
        record["files"].append(file)
    return record


def _write_tidy_only(plan, results, tidy_format: str) -> None:
    """Publish the per-episode files beside up-to-date outputs and record them in the
    manifest (the rest of the manifest stays as it is)."""
    manifest = read_manifest(plan.out_dir)
    old = manifest.get("tidy") or {}
    with publish.staged(plan.out_dir) as stage:
        record = write_tidy_files(dataclasses.replace(plan, out_dir=stage), results, tidy_format)
        for name in set(old.get("files", [])) - set(record["files"]):
            (stage / name).unlink(missing_ok=True)
        manifest["tidy"] = record
        _publish(plan, stage, manifest)


def write_tidy(path: Path, frame: pd.DataFrame, tidy_format: str) -> None:
    """A per-episode frame as Parquet (zstd) or CSV, atomically."""
    if tidy_format not in TIDY_FORMATS:
        raise ValueError(f"tidy format must be one of {', '.join(TIDY_FORMATS)}")
    with atomic_path(path) as tmp:
        if tidy_format == "parquet":
            frame.to_parquet(tmp, engine="pyarrow", compression="zstd", index=False)
        else:  # plain %.6g: millions of rows (the published tables keep "1.0")
            frame.to_csv(tmp, index=False, float_format=FLOAT_FORMAT, lineterminator="\n")


def _aggregates(plan, runs, evals, summary, seed) -> dict[str, pd.DataFrame]:
    """aggregate.csv, improvement.csv and profiles.csv of every sweep point with at least
    ``AGGREGATE_MIN_ENVS`` envs of positive DP optimum and two agents (none otherwise).
    ``score`` "final": final greedy return over the optimum; "auc": the mean greedy
    return over the evaluation points over the optimum."""

    spec = plan.points[0].spec
    positive = summary[pd.to_numeric(summary.limit_return, errors="coerce") > 0]
    if positive.env.nunique() < beyond.AGGREGATE_MIN_ENVS or runs.agent.nunique() < 2:
        return {}
    mdps = {t.env: t.config.env.mdp() for t in plan.tasks}
    kinds = beyond.task_kinds(mdps)
    reference = reference_agent(spec, runs)
    aucs = beyond.auc_frame(evals) if len(evals) else None
    parts: dict[str, list] = {"aggregate.csv": [], "improvement.csv": [], "profiles.csv": []}
    for point in dict.fromkeys(runs.point):
        point_summary = summary[summary.point == point]
        sources = [("final", runs[runs.point == point], "ext_return")]
        if aucs is not None:
            sources.append(("auc", aucs[aucs.point == point], "auc"))
        for score, frame, column in sources:
            scores = beyond.task_scores(frame, point_summary, column)
            tagged = {"point": point, "score": score}
            agg = beyond.aggregate_table(scores, kinds, seed=seed)
            parts["aggregate.csv"].append(agg.assign(**tagged))
            imp = beyond.improvement_table(scores, reference, kinds, seed=seed)
            parts["improvement.csv"].append(imp.assign(**tagged))
            if score == "final":
                parts["profiles.csv"].append(
                    beyond.profile_table(scores, seed=seed).assign(**tagged)
                )
    out = {}
    for name, frames in parts.items():
        frame = pd.concat(frames, ignore_index=True)
        out[name] = frame[
            ["point", "score", *[c for c in frame.columns if c not in ("point", "score")]]
        ]
    return out


# ----------------------------------------------------------------------------- manifest


def manifest_text(manifest: dict) -> str:
    """JSON, indented, except that each run's entry is one compact line (a manifest of
    thousands of runs stays small and diffs one line per run)."""
    runs = manifest.get("runs", [])
    head = json.dumps({**manifest, "runs": "@RUNS@"}, indent=1)
    lines = ",\n  ".join(json.dumps(r, separators=(",", ":")) for r in runs)
    return head.replace('"@RUNS@"', f"[\n  {lines}\n ]" if runs else "[]") + "\n"


def build_manifest(
    plan,
    cache: Path,
    *,
    stored: set[str],
    metas: dict,
    errors: dict,
    digest: str,
    outputs: dict,
    tidy_record: dict | None,
    started: str | None,
    finished: str | None,
    interrupted: bool,
    report=None,
) -> dict:
    """The manifest (module docstring). Each run's ``status`` is what this invocation
    did with it (``report``'s outcome: computed, cached, failed, recomputed-corrupt), or,
    without a report, cached or missing: the manifest is written only when the outputs
    are rebuilt, so a warm invocation, which rebuilds nothing, leaves it as it was."""
    points, tasks = plan.points, plan.tasks
    outcomes = {o.task.key: o for o in report.outcomes} if report is not None else {}
    base = points[0].spec
    commits: dict[str, int] = {}
    for key in {t.key for t in tasks if t.key in stored}:
        commit = metas.get(key, {}).get("commit") or "unknown"
        commits[commit] = commits.get(commit, 0) + 1

    def status_of(t: RunTask) -> str:
        if t.key in outcomes and (outcomes[t.key].status != "cached" or t.key in stored):
            return outcomes[t.key].status
        if t.key in stored:
            return "cached"
        return "failed" if t.key in errors else "missing"

    statuses = {t.key: status_of(t) for t in tasks}

    def entry(t: RunTask) -> dict:
        """One run's line: its ids, key, status, the commit that computed it (``dirty``
        only when its result-deciding code differed from the commit) and its wall time;
        an ``error`` only for a failed run."""
        meta = metas.get(t.key, {})
        wall = meta.get("wall_seconds")
        out = {
            "point": t.point,
            "env": t.env,
            "agent": t.agent,
            "seed": t.seed_index,
            "key": t.key,
            "status": statuses[t.key],
            "commit": meta.get("commit"),
            "wall_seconds": round(wall, 4) if wall is not None else None,
        }
        if meta.get("dirty"):
            out["dirty"] = True
        if errors.get(t.key):
            out["error"] = errors[t.key]
        return out

    return {
        "experiment": base.name,
        "description": base.description,
        "spec_file": str(Path(plan.source).resolve()),
        "spec_sha256": plan.spec_sha256,
        "spec": base.model_dump(mode="json", exclude={"sweep", "variants"}),
        "sweep": base.sweep,
        "variants": base.variants,
        "sweep_points": [{"label": p.label, "values": p.values} for p in points],
        "seeds": base.seed_indices,
        "root_seed": base.root_seed,
        "seed_derivation": "numpy SeedSequence(entropy=root_seed, spawn_key=(sha256 words "
        "of the env identity, seed index)); spawn(2) -> train, eval SFC64",
        "overrides": plan.overrides,
        "versions": versions(),
        "provenance": {
            "computed_by": dict(sorted(commits.items())),
            "dirty_runs": sum(bool(metas.get(k, {}).get("dirty")) for k in stored),
        },
        "command": sys.argv,
        "started": started,
        "finished": finished,
        "cache": str(Path(cache).resolve()),
        "counts": {
            "runs": len(tasks),
            "stored": sum(t.key in stored for t in tasks),
            "missing": sum(t.key not in stored for t in tasks),
            "computed": sum(statuses[t.key] in ("computed", "recomputed-corrupt") for t in tasks),
            "cached": sum(statuses[t.key] == "cached" for t in tasks),
            "failed": sum(statuses[t.key] == "failed" for t in tasks),
            "corrupt_recomputed": len(report.corrupt) if report is not None else 0,
        },
        "interrupted": interrupted,
        "inputs_sha256": digest,
        "tidy": tidy_record,
        "outputs": outputs,
        "outputs_sha256": None,  # filled in by _publish, once the files are written
        "runs": [entry(t) for t in tasks],
    }


def _publish(plan, stage: Path, manifest: dict) -> None:
    """Finish a staged set: the resolved spec, then the manifest with the sha256 of
    every published file (``publish`` swaps the folder in afterwards)."""
    write_if_changed(stage / SPEC_FILE, resolved_spec_text(plan))
    files = _published_files(manifest, manifest.get("tidy"))
    manifest["outputs_sha256"] = publish.hashes(stage, files)
    write_if_changed(stage / "manifest.json", manifest_text(manifest))


def experiment_outputs(
    plan,
    cache: str | Path = store.DEFAULT_CACHE,
    results: dict | None = None,
    *,
    report=None,
    tidy: bool = False,
    tidy_format: str = "parquet",
    started: str | None = None,
    finished: str | None = None,
    seed: int = 0,
):
    """The outputs of ``plan`` from the stored runs (``results`` first, then ``cache``),
    rebuilt only when their inputs changed or a published file was edited; returns the
    experiment's ``Results``.

    The folder is written under its lock and published as one unit (``publish``): a
    reader sees the old set or the new one. Runs nobody stored are missing: the outputs
    cover the rest, and the manifest (and ``Results.missing``) lists them. ``report``
    (``run.execute.Report``) supplies the errors of runs that failed in this invocation.
    Nothing is run here.

    Raises:
        publish.FolderBusy: another process kept the folder's lock too long.
    """
    with publish.lock(plan.out_dir):
        publish.recover(plan.out_dir)
        return _experiment_outputs(
            plan,
            Path(cache),
            dict(results or {}),
            report=report,
            tidy=tidy,
            tidy_format=tidy_format,
            started=started,
            finished=finished,
            seed=seed,
        )


def _experiment_outputs(
    plan, cache: Path, results: dict, *, report, tidy, tidy_format, started, finished, seed
):
    errors = {o.task.key: o.error for o in report.failed} if report is not None else {}
    stored = stored_keys(plan.tasks, cache, results)
    check = {"stored": stored, "errors": errors}
    if up_to_date(plan, cache, tidy=tidy, tidy_format=tidy_format, **check):
        old = read_manifest(plan.out_dir)
        if runs_verified(plan, cache, stored):
            return Results(plan.out_dir, cache=cache, tasks=plan.tasks, results=results)
        # the run files changed since the outputs were made (or were never checked here):
        # read them whole once; up to date if every one still reads back
        results, metas, corrupt = _load_stored(plan.tasks, cache, results)
        if not corrupt:
            computed = report is not None and any(
                o.status in ("computed", "recomputed-corrupt") for o in report.outcomes
            )
            if computed:  # the same numbers, newly computed: the manifest's provenance
                manifest = build_manifest(
                    plan, cache, stored=stored, metas=metas, errors=errors,
                    digest=old["inputs_sha256"], outputs=old["outputs"],
                    tidy_record=old.get("tidy"), started=started, finished=finished,
                    interrupted=False, report=report,
                )  # fmt: skip
                with publish.staged(plan.out_dir) as stage:
                    _publish(plan, stage, manifest)
            note_fresh(plan, old["inputs_sha256"], cache, stored)
            return Results(plan.out_dir, cache=cache, tasks=plan.tasks, results=results)
    if tidy and up_to_date(plan, cache, **check):  # only the per-episode files are due
        results, _, corrupt = _load_stored(plan.tasks, cache, results)
        if {k for k in stored if k in results} == stored:
            _write_tidy_only(plan, results, tidy_format)
            out = Results(plan.out_dir, cache=cache, tasks=plan.tasks, results=results)
            out.corrupt = corrupt
            return out
    results, metas, corrupt = _load_stored(plan.tasks, cache, results)
    stored = {k for k in stored if k in results}
    digest = inputs_digest(plan.points, plan.tasks, stored, errors, plan.figures)
    old = read_manifest(plan.out_dir) or {}
    with publish.staged(plan.out_dir) as stage:
        frames, outputs, tidy_record = render(
            dataclasses.replace(plan, out_dir=stage),
            cache,
            results,
            metas,
            tidy=tidy,
            tidy_format=tidy_format,
            seed=seed,
        )
        if not tidy and old.get("tidy"):
            # an earlier run's per-episode files stay while they hold these very runs
            same = old["tidy"].get("runs_sha256") == runs_digest(plan.tasks, stored)
            tidy_record = old["tidy"] if same else None
        _remove_stale(stage, old, outputs, tidy_record)
        manifest = build_manifest(
            plan,
            cache,
            stored=stored,
            metas=metas,
            errors=errors,
            digest=digest,
            outputs=outputs,
            tidy_record=tidy_record,
            started=started,
            finished=finished,
            interrupted=bool(report is not None and report.interrupted),
            report=report,
        )
        _publish(plan, stage, manifest)
    if not errors:
        note_fresh(plan, digest, cache, stored)
    out = Results(plan.out_dir, cache=cache, tasks=plan.tasks, results=results, frames=frames)
    out.corrupt = corrupt
    return out


def write_interrupted_manifest(plan, cache: Path, report, started: str, finished: str) -> None:
    """The record of an interrupted invocation: which runs are stored so far. A folder
    that holds a published set keeps it whole (it still says what its own runs give; the
    next invocation rebuilds it); an empty one gets a manifest with no outputs."""
    with publish.lock(plan.out_dir):
        publish.recover(plan.out_dir)
        old = read_manifest(plan.out_dir)
        if old is not None and not old.get("interrupted"):
            return
        stored = stored_keys(plan.tasks, cache, report.results)
        metas = {k: store.load_meta(cache, k) for k in stored}
        errors = {o.task.key: o.error for o in report.failed}
        manifest = build_manifest(
            plan,
            cache,
            stored=stored,
            metas=metas,
            errors=errors,
            digest=None,
            outputs={"tables": [], "figures": {}},
            tidy_record=None,
            started=started,
            finished=finished,
            interrupted=True,
            report=report,
        )
        with publish.staged(plan.out_dir) as stage:
            _remove_stale(stage, old or {}, manifest["outputs"], None)
            _publish(plan, stage, manifest)


def _remove_stale(out_dir: Path, old: dict, outputs: dict, tidy_record: dict | None) -> None:
    """Delete the files an earlier manifest listed that these outputs no longer have."""
    before = set((old.get("outputs") or {}).get("tables", []))
    before |= set((old.get("outputs") or {}).get("figures", {}))
    before |= set((old.get("tidy") or {}).get("files", []))
    now = set(outputs["tables"]) | set(outputs["figures"])
    now |= set((tidy_record or {}).get("files", []))
    for name in before - now:
        if "/" not in name and name != "manifest.json":
            (out_dir / name).unlink(missing_ok=True)
