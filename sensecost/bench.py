"""The engine benchmark (``sensecost bench``, ``make bench``).

Times training on one MDP with one seed: the ``q`` and ``skip`` kernels (the targets),
``temporl`` and ``amrl``, each beside its pure-Python reference on the same work, in the
same process. Compilation (or loading the numba cache) is timed separately and excluded
from the throughput figures.
"""

from __future__ import annotations

import platform
import time

import numpy as np

from sensecost.agents import kernels, reference
from sensecost.agents.params import epsilon_schedule, scratch_sizes, table_shapes
from sensecost.agents.run import Episodes
from sensecost.agents.spec import make_params
from sensecost.envs import load_env
from sensecost.seeding import run_generators

BENCH_AGENTS = {
    "q": dict(kind="q"),
    "skip": dict(kind="skip", k_max=7, cost=0.01),
    "temporl": dict(kind="temporl", k_max=7),
    "amrl": dict(kind="amrl", obs_cost=0.01),
}


def _train_once(backend, kmdp, params, n_states, n_actions, episodes, seed) -> tuple[float, int]:
    """(seconds, environment steps) of one training run without evaluation."""
    tables = [np.zeros(s) for s in table_shapes(params, n_states, n_actions).values()]
    q = tables[0]
    aux = tables[1] if len(tables) > 1 else np.zeros((n_states * n_actions, 1))
    n_int, n_float = scratch_sizes(params, n_states, n_actions)
    si, sf = np.zeros(n_int, dtype=np.int64), np.zeros(n_float)
    eps = epsilon_schedule(episodes)
    train_rng, eval_rng = run_generators(seed)
    if backend is kernels:
        train_rng, eval_rng = kernels.rng_state(train_rng), kernels.rng_state(eval_rng)
    out = Episodes.empty(episodes)
    no_eval = Episodes.empty((0, 0))
    t0 = time.perf_counter()
    backend.train(
        kmdp,
        params,
        q,
        aux,
        si,
        sf,
        eps,
        train_rng,
        eval_rng,
        0,
        0,
        out.arrays(),
        no_eval.arrays(),
    )
    return time.perf_counter() - t0, int(out.steps.sum())


def run_bench(
    env: str = "cliff1",
    episodes: int = 10_000,
    seed: int = 0,
    repeats: int = 3,
    reference_too: bool = True,
) -> dict:
    """Benchmark figures as a JSON-friendly dict.

    Keys: ``env``, ``episodes``, ``seed``, ``machine``, ``python``, ``numba``,
    ``compile_seconds`` (the kernel's first call, on a tiny run: compilation or loading
    numba's cache), and ``agents``: per agent name, ``env_steps`` (training steps of the
    run), ``kernel_seconds`` (best of ``repeats``), ``kernel_steps_per_second``, and when
    the reference runs, ``reference_seconds``, ``reference_steps_per_second`` and
    ``speedup`` (kernel over reference throughput).
    """
    import numba

    mdp = load_env(env)
    kmdp = kernels.kernel_mdp(mdp)
    figures: dict = {
        "env": env,
        "episodes": episodes,
        "seed": seed,
        "machine": platform.machine(),
        "python": platform.python_version(),
        "numba": numba.__version__,
        "compile_seconds": 0.0,
        "agents": {},
    }
    # One kernel serves every kind; its first call compiles it (or loads numba's cache).
    t0 = time.perf_counter()
    for kw in BENCH_AGENTS.values():
        _train_once(kernels, kmdp, make_params(**kw), mdp.n_states, mdp.n_actions, 2, seed)
    figures["compile_seconds"] = time.perf_counter() - t0
    for name, kw in BENCH_AGENTS.items():
        params = make_params(**kw)
        runs = [
            _train_once(kernels, kmdp, params, mdp.n_states, mdp.n_actions, episodes, seed)
            for _ in range(repeats)
        ]
        seconds = min(r[0] for r in runs)
        steps = runs[0][1]
        row = {
            "env_steps": steps,
            "kernel_seconds": seconds,
            "kernel_steps_per_second": steps / seconds,
        }
        if reference_too:
            ref_seconds, ref_steps = _train_once(
                reference, kmdp, params, mdp.n_states, mdp.n_actions, episodes, seed
            )
            assert ref_steps == steps, "kernel and reference disagree; run the tests"
            row["reference_seconds"] = ref_seconds
            row["reference_steps_per_second"] = steps / ref_seconds
            row["speedup"] = ref_seconds / seconds
        figures["agents"][name] = row
    return figures
