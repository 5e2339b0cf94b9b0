"""The Python API: run a spec, load results, compare two agents (docs/api.md).

    import sensecost
    res = sensecost.run_spec("cliff", episodes=500, seeds=5)  # a path, a bare name, a dict
    res.summary                                              # pandas frames
    res.compare("q", "ours")          # IQM difference, P(improvement), speed-up, with CIs
    same = sensecost.load(res.path)                          # the same object, from disk

Everything here is a thin layer over the runner (``runner.session``) and the analysis
(``analysis.results``, ``analysis.stats``): ``run_spec`` is ``sensecost run`` without the
terminal, and ``compare`` reads the frames every table and figure reads.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sensecost.analysis.results import Results, load
from sensecost.analysis.stats import (
    Estimate,
    iqm_of_all,
    probability_of_improvement,
    speedup,
    stratified_bootstrap,
)
from sensecost.runner import store
from sensecost.runner.load import SpecError

__all__ = ["Comparison", "Results", "RunsFailed", "SpecError", "compare", "load", "run_spec"]


class RunsFailed(RuntimeError):
    """Some runs of ``run_spec`` failed; the others are stored and in ``.results``."""

    def __init__(self, message: str, results: Results | None):
        super().__init__(message)
        self.results = results


def _override_paths(fields: Mapping[str, Any]) -> dict[str, Any]:
    """Keyword overrides as dotted paths: ``agents__ours__k_max=3`` is
    ``agents.ours.k_max``."""
    return {key.replace("__", "."): value for key, value in fields.items()}


def _spec_file(spec, out: Path, overrides: dict, sweep: dict | None) -> Path:
    """The spec file to plan from: a path or bare name as given, or a spec dict saved as
    ``<output folder>/spec.yaml`` (so ``load`` can find it again)."""
    if not isinstance(spec, Mapping):
        from sensecost.runner.examples import find_spec

        return find_spec(spec)
    import yaml

    from sensecost.runner.load import load_spec_data
    from sensecost.runner.outputs import write_atomic
    from sensecost.runner.session import output_folder

    data = json.loads(json.dumps(dict(spec)))  # plain data; a TypeError for anything else
    points = load_spec_data(data, "<spec dict>", overrides=overrides, sweep=sweep)
    folder = Path(out) / output_folder(points[0].spec.name, overrides, sweep)
    path = folder / "spec.yaml"
    text = yaml.safe_dump(data, sort_keys=False)
    header = f"# the spec given to sensecost.run_spec (sha256 {_digest(text)[:12]})\n"
    if not path.exists() or path.read_text() != header + text:
        write_atomic(path, header + text)
    return path


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def run_spec(
    spec: str | Path | Mapping[str, Any],
    *,
    out: str | Path = "results",
    cache: str | Path = store.DEFAULT_CACHE,
    jobs: int | None = None,
    backend: str = "processes",
    scheduler: str | None = None,
    force: bool = False,
    tidy: bool = False,
    overrides: Mapping[str, Any] | None = None,
    sweep: Mapping[str, list] | None = None,
    **fields: Any,
) -> Results:
    """Run a spec (every run not yet in the cache) and return its ``Results``.

    Args:
        spec: a spec file, a bare name (``"cliff"``: ``experiments/cliff.yaml``, else the
            shipped example), or the spec itself as a dict (saved as ``spec.yaml`` in
            the output folder).
        out: the output root; results go to ``out/<name>/``, or ``out/<name>+<overrides>/``.
        cache: the run cache.
        jobs, backend, scheduler: as ``sensecost run --jobs --backend --scheduler``.
        force: recompute runs that are cached.
        tidy: also write the per-episode tables (``runs``/``evals`` files).
        overrides: dotted paths to values, ``{"agents.ours.k_max": 3}``, validated as the
            YAML is (as ``sensecost run SPEC key=value``).
        sweep: dotted paths to lists of values: extra sweep axes.
        **fields: more overrides by keyword; ``__`` stands for ``.``
            (``gamma=0.9``, ``episodes=500``, ``agents__ours__cost=0.05``).

    Raises:
        SpecError: an invalid spec or override (the message names file, field, allowed).
        RunsFailed: some runs failed; the rest are stored, ``.results`` holds them.
        OSError: the outputs could not be written (every computed run is stored).
        KeyboardInterrupt: interrupted; finished runs are kept in the cache.
    """
    from sensecost.runner.session import plan, run_plan

    changes = {**_override_paths(fields), **dict(overrides or {})}
    axes = {k: list(v) for k, v in sweep.items()} if sweep else None
    path = _spec_file(spec, Path(out), changes, axes)
    p = plan(path, out=out, overrides=changes, sweep=axes)
    session = run_plan(
        p, cache=cache, jobs=jobs, backend=backend, scheduler=scheduler, force=force, tidy=tidy
    )
    if session.report.interrupted:
        raise KeyboardInterrupt("interrupted: finished runs are kept in the cache")
    if session.output_error:
        raise OSError(session.output_error)
    # The frames as published (the same numbers and types ``load`` reads later), not
    # the in-memory ones they were written from; absolute paths, so that the object
    # keeps working after a change of folder.
    results = Results(p.out_dir.resolve(), cache=Path(cache).resolve())
    failed = session.report.failed
    if failed:
        first = failed[0]
        raise RunsFailed(
            f"{len(failed)} run(s) failed, e.g. {first.task.label}: {first.error}", results
        )
    return results


# --- comparing two agents ---------------------------------------------------------------


@dataclass(frozen=True)
class Comparison:
    """``b`` against ``a`` on one metric of the final greedy evaluation, over seeds and envs.

    Scores are per seed (one number per run: the mean over its final greedy episodes),
    arranged (n_seeds, n_envs). Every interval is a 95% percentile bootstrap that resamples
    seeds within each env (stratified), the two agents independently.

    Attributes:
        iqm_a, iqm_b: interquartile mean of each agent's scores, pooled over seeds and envs.
        difference: ``IQM(b) - IQM(a)``, in the metric's units (> 0: b scores higher).
        probability_of_improvement: ``P(a run of b scores above a run of a)``, ties
            counting half, averaged over envs (0.5: no difference).
        speedup: how many times fewer training episodes b needs than a for the seed-mean
            greedy return to first reach ``reach`` of the exact optimum (``> 1``: b learns
            faster); on the mean over envs of each env's return divided by its optimum.
            NaN when no env has a positive optimum, or neither agent ever gets there.
        per_env: one row per env with the same figures env by env.
    """

    a: str
    b: str
    metric: str
    envs: tuple[str, ...]
    n_seeds: int
    iqm_a: Estimate
    iqm_b: Estimate
    difference: Estimate
    probability_of_improvement: Estimate
    speedup: Estimate
    reach: float
    per_env: pd.DataFrame

    def __str__(self) -> str:
        def est(e: Estimate, digits: int = 3) -> str:
            return f"{e.value:.{digits}g} [{e.low:.{digits}g}, {e.high:.{digits}g}]"

        return (
            f"{self.b} vs {self.a} on {self.metric} ({len(self.envs)} env(s), "
            f"{self.n_seeds} seeds): IQM {est(self.iqm_b)} vs {est(self.iqm_a)}; "
            f"difference {est(self.difference)}; P({self.b} > {self.a}) "
            f"{est(self.probability_of_improvement)}; speed-up to {self.reach:.0%} of "
            f"the optimum {est(self.speedup)}"
        )

    def to_dict(self) -> dict[str, Any]:
        """The figures as plain data (estimates as {value, low, high})."""
        out: dict[str, Any] = {"a": self.a, "b": self.b, "metric": self.metric}
        out.update(envs=list(self.envs), n_seeds=self.n_seeds, reach=self.reach)
        for name in ("iqm_a", "iqm_b", "difference", "probability_of_improvement", "speedup"):
            e = getattr(self, name)
            out[name] = {"value": e.value, "low": e.low, "high": e.high}
        return out


def _select(a) -> tuple[str | None, str]:
    """(point or None, agent) of a selection: an agent label or a (point, agent) pair."""
    if isinstance(a, tuple | list) and len(a) == 2:
        return str(a[0]), str(a[1])
    return None, str(a)


def _optima(results: Results, envs: list[str]) -> dict[str, float]:
    """Each env's optimal expected extrinsic return (undiscounted, one-step agent, its
    time limit): the one target both agents' returns are measured against."""
    from sensecost.runner.session import replan
    from sensecost.solve import solve

    configs = {}
    for t in replan(results.path, results.manifest).tasks:
        if t.env in envs and t.env not in configs:
            configs[t.env] = t.config.env
    out = {}
    for label, env in configs.items():
        try:
            solution = solve(env.mdp(), k_max=1, cost=0.0, gamma=1.0, horizon=env.max_steps)
            out[label] = solution.optimal_extrinsic_return
        except (ValueError, MemoryError):
            out[label] = math.nan
    return out


def _nan() -> Estimate:
    return Estimate(value=math.nan, low=math.nan, high=math.nan)


def compare(
    results: Results,
    a,
    b,
    *,
    metric: str = "ext_return",
    point: str | None = None,
    envs: list[str] | None = None,
    reach: float = 0.9,
    seed: int = 0,
) -> Comparison:
    """Compare agent ``b`` against agent ``a`` (see ``Comparison``).

    Args:
        results: an experiment's ``Results``.
        a, b: agent labels (``"q"``, ``"ours"``), or ``(point, agent)`` pairs to compare
            across sweep points (``("k_max=1", "ours")``).
        metric: a column of the runs frame (``ext_return``, ``total_return``, ``steps``,
            ``decisions``, ``observations``, ``success``).
        point: the sweep point of both (default: the only one; required when there are
            several and ``a``/``b`` are plain labels).
        envs: env labels to compare on (default: every env both agents ran on).
        reach: the fraction of each env's optimum the speed-up is measured at.
        seed: seed of the bootstraps (results are deterministic given it).

    Raises:
        ValueError: an unknown agent, point, env or metric, or no runs to compare.
    """
    runs = results.runs
    if metric not in runs.columns:
        raise ValueError(f"no metric {metric!r} in the runs frame; columns: {', '.join(runs)}")
    points = sorted(set(runs["point"].astype(str)))

    def rows(selection):
        where, agent = _select(selection)
        where = point if where is None else where
        if where is None:
            if len(points) > 1:
                raise ValueError(
                    f"{results.path}: several sweep points ({', '.join(points)}); give "
                    "point=... or (point, agent) pairs"
                )
            where = points[0]
        if where not in points:
            raise ValueError(f"no point {where!r}; points: {', '.join(points)}")
        sel = runs[(runs["point"].astype(str) == where) & (runs["agent"] == agent)]
        if sel.empty:
            agents = sorted(set(runs.loc[runs["point"].astype(str) == where, "agent"]))
            raise ValueError(f"no agent {agent!r} at point {where!r}; agents: {', '.join(agents)}")
        return where, agent, sel

    pa, la, ra = rows(a)
    pb, lb, rb = rows(b)
    common = [e for e in dict.fromkeys(ra["env"]) if e in set(rb["env"])]
    chosen = common if envs is None else list(envs)
    unknown = [e for e in chosen if e not in common]
    if unknown or not chosen:
        raise ValueError(
            f"env(s) {', '.join(unknown) or '(none)'} not run by both; common: {', '.join(common)}"
        )
    seeds = sorted(set(ra["seed"]) & set(rb["seed"]))

    def scores(sel) -> np.ndarray:
        table = sel.pivot_table(index="seed", columns="env", values=metric, aggfunc="first")
        return table.loc[seeds, chosen].to_numpy(dtype=float)  # (n_seeds, n_envs)

    sa, sb = scores(ra), scores(rb)
    n = len(chosen)
    both = np.concatenate([sa, sb], axis=1)

    def diff(s):
        return iqm_of_all(s[:, n:]) - iqm_of_all(s[:, :n])

    kw = {"seed": seed}
    iqm_a = stratified_bootstrap(sa, **kw)
    iqm_b = stratified_bootstrap(sb, **kw)
    difference = stratified_bootstrap(both, statistic=diff, **kw)
    poi = probability_of_improvement(sb, sa, **kw)

    optima = _optima(results, chosen)
    curves_a, curves_b, episodes = _eval_curves(results, pa, la, pb, lb, chosen, seeds, metric)
    per_env = []
    for j, env in enumerate(chosen):
        opt = optima.get(env, math.nan)
        sp = _nan()
        if episodes is not None and opt > 0 and metric == "ext_return":
            sp = speedup(curves_a[:, j], curves_b[:, j], episodes, reach * opt, **kw)
        col_a, col_b = sa[:, [j]], sb[:, [j]]
        per_env.append(
            {
                "env": env,
                "optimum": opt,
                "iqm_a": iqm_of_all(col_a),
                "iqm_b": iqm_of_all(col_b),
                "difference": iqm_of_all(col_b) - iqm_of_all(col_a),
                "probability_of_improvement": probability_of_improvement(col_b, col_a, **kw).value,
                "speedup": sp.value,
                "speedup_low": sp.low,
                "speedup_high": sp.high,
            }
        )
    pooled = _nan()
    positive = [j for j, env in enumerate(chosen) if optima.get(env, math.nan) > 0]
    if episodes is not None and positive and metric == "ext_return":
        scale = np.array([optima[chosen[j]] for j in positive])
        norm_a = (curves_a[:, positive] / scale[None, :, None]).mean(axis=1)
        norm_b = (curves_b[:, positive] / scale[None, :, None]).mean(axis=1)
        pooled = speedup(norm_a, norm_b, episodes, reach, **kw)
    name_a = la if pa == pb else f"{la}@{pa}"
    name_b = lb if pa == pb else f"{lb}@{pb}"
    return Comparison(
        a=name_a,
        b=name_b,
        metric=metric,
        envs=tuple(chosen),
        n_seeds=len(seeds),
        iqm_a=iqm_a,
        iqm_b=iqm_b,
        difference=difference,
        probability_of_improvement=poi,
        speedup=pooled,
        reach=reach,
        per_env=pd.DataFrame(per_env),
    )


def _eval_curves(results: Results, pa, la, pb, lb, envs, seeds, metric):
    """(n_seeds, n_envs, P) greedy evaluation curves of both agents, and (P,) episodes;
    (None, None, None) when the experiment has no periodic evaluation."""
    evals = results.evals
    if evals.empty or metric not in evals.columns:
        return None, None, None

    def cube(where, agent):
        sel = evals[(evals["point"].astype(str) == where) & (evals["agent"] == agent)]
        table = sel.pivot_table(index=["seed", "env"], columns="episode", values=metric)
        episodes = table.columns.to_numpy(dtype=float)
        out = np.stack([[table.loc[(s, e)].to_numpy(dtype=float) for e in envs] for s in seeds])
        return out, episodes

    ca, ep_a = cube(pa, la)
    cb, ep_b = cube(pb, lb)
    if ca.shape != cb.shape or not np.array_equal(ep_a, ep_b):
        return None, None, None
    return ca, cb, ep_a
