"""Gather a plan's stored runs into one ``Group`` per (sweep point, env, agent).

A Group stacks its seeds' arrays, so every analysis function below it works on plain
arrays of stated shape (seeds first).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sensecost.runner import store
from sensecost.runner.matrix import RunTask
from sensecost.runner.spec import RunConfig

METRIC_NAMES = ("ext_return", "total_return", "steps", "decisions", "outcome", "observations")


@dataclass
class Group:
    """All seeds of one (point, env, agent).

    Attributes:
        point, env, agent: labels ("" point for a spec without sweep or variants).
        config: the resolved run config of the group's first seed (env, agent, episodes,
            eval; see ``runner.matrix``).
        seeds: (n,) seed indices, in the order of the arrays.
        train: metric -> (n, E) per training episode.
        eval_after: (P,) training episodes completed at each evaluation point.
        eval: metric -> (n, P, n_eval) greedy metrics at each evaluation point.
        final: metric -> (n, F) greedy metrics of the final policy.
        records: n arrays (R_i, 5) of recorded final decisions (episode, state, action,
            k, steps executed).
        visits: (n, S) state visit counts of the recorded final episodes.
    """

    point: str
    env: str
    agent: str
    config: RunConfig
    seeds: np.ndarray
    train: dict[str, np.ndarray]
    eval_after: np.ndarray
    eval: dict[str, np.ndarray]
    final: dict[str, np.ndarray]
    records: list[np.ndarray] = field(default_factory=list)
    visits: np.ndarray | None = None

    @property
    def n_seeds(self) -> int:
        return len(self.seeds)

    @property
    def kind(self) -> str:
        return self.config.agent.kind


def collect(tasks: list[RunTask], cache: Path, results: dict | None = None) -> list[Group]:
    """One Group per (point, env, agent) in task order, from the runs in ``cache``.

    ``results`` (RunResult by cache key, e.g. ``Report.results``) is used before the
    cache. Runs missing from both are left out (a group may have fewer seeds than asked);
    a group with no stored run is left out.
    """
    results = results or {}
    order: dict[tuple[str, str, str], list[RunTask]] = {}
    for t in tasks:
        order.setdefault((t.point, t.env, t.agent), []).append(t)
    groups = []
    for (point, env, agent), members in order.items():
        runs, seeds = [], []
        for t in members:
            if t.key in results:
                runs.append(results[t.key])
            else:
                try:
                    runs.append(store.load_run(cache, t.key)[0])
                except (FileNotFoundError, store.CorruptRun):
                    continue
            seeds.append(t.seed_index)
        if not runs:
            continue

        def stack(part, name, runs=runs):
            return np.stack([getattr(getattr(r, part), name) for r in runs])

        groups.append(
            Group(
                point=point,
                env=env,
                agent=agent,
                config=members[0].config,
                seeds=np.asarray(seeds),
                train={m: stack("train", m) for m in METRIC_NAMES},
                eval_after=runs[0].eval_after,
                eval={m: stack("eval", m) for m in METRIC_NAMES},
                final={m: stack("final", m) for m in METRIC_NAMES},
                records=[r.records for r in runs],
                visits=np.stack([r.visits for r in runs]),
            )
        )
    return groups
