"""Kernel == twin, float for float, for every combination of the agents' options.

The readings of the sensing cost (``cost_mode``, ``cost_in_q``, ``skip_bootstrap``,
``k_ties``) are crossed with every existing option (``skip_updates``,
``intermediate_updates``, ``legacy_terminal_updates``, ``tie_break``) for each kind, on
a tiny deterministic map and on the same map with slippery cells, once with each
``slip_to``. The maps and runs are small enough for the pure-Python twin to run the
whole product in a few seconds; every comparison checks that something was learned,
and a second test checks that every option changes the kernel's results somewhere, so
that no option can silently be ignored by both implementations.
"""

import hashlib
import itertools

import numpy as np
import pytest
from _twin_helpers import assert_identical, run_both

from sensecost.agents import make_params, train_agent
from sensecost.agents.spec import FIELD_KINDS
from sensecost.envs import load_inline

#: Every option of the skip family and the values it takes.
OPTIONS = {
    "cost_mode": ("skip_reward", "observation_cost"),
    "cost_in_q": (False, True),
    "skip_bootstrap": ("q", "j_greedy", "j_max"),
    "k_ties": ("random", "largest"),
    "skip_updates": ("chosen", "all"),
    "intermediate_updates": (True, False),
    "legacy_terminal_updates": (False, True),
    "tie_break": ("random", "first"),
}
#: Each kind's fixed settings (a cost > 0, so that the readings differ).
BASE = {
    "skip": dict(k_max=3, cost=0.05),
    "q": dict(cost=0.05),
    "fixed": dict(k=2, cost=0.05),
    "temporl": dict(k_max=3),
}
LEARNING = dict(max_steps=20, alpha=0.5, gamma=0.9)
RUN = dict(episodes=40, seed=3, eval_every=20, eval_episodes=2, final_episodes=4)
RUN["trajectory_episodes"] = 2

#   S . ~ . G      a pit below the path, slippery cells around it: episodes end at the
#   . ~ P ~ .      goal, in the pit or by the time limit, and macro-steps get cut short
#   . . . . .
STOCHASTIC = ["S.~.G", ".~P~.", "....."]
DETERMINISTIC = [row.replace("~", ".") for row in STOCHASTIC]
MAPS = {
    "deterministic": load_inline(DETERMINISTIC, name="det"),
    "slip-any": load_inline(STOCHASTIC, slip=0.3, slip_to="any", name="any"),
    "slip-other": load_inline(STOCHASTIC, slip=0.3, slip_to="other", name="other"),
}


def option_names(kind: str) -> list[str]:
    """The options that apply to ``kind`` (tie_break applies to every kind)."""
    return [name for name in OPTIONS if kind in FIELD_KINDS.get(name, (kind,))]


def combinations(kind: str) -> list[dict]:
    names = option_names(kind)
    grid = itertools.product(*(OPTIONS[n] for n in names))
    return [dict(zip(names, values, strict=True)) for values in grid]


def case_id(kind: str, options: dict) -> str:
    return "-".join([kind, *(f"{v}" for v in options.values())])


CASES = [(kind, options) for kind in BASE for options in combinations(kind)]


def test_the_product_is_complete():
    # 2 * 2 * 3 * 2 * 2 * 2 * 2 * 2 for skip; q and fixed take the five options that apply
    # to them; temporl fixes its cost and updates and keeps k_ties and tie_break
    counts = {kind: sum(k == kind for k, _ in CASES) for kind in BASE}
    assert counts == {"skip": 384, "q": 32, "fixed": 32, "temporl": 8}
    assert MAPS["deterministic"].is_deterministic
    assert not MAPS["slip-any"].is_deterministic and not MAPS["slip-other"].is_deterministic
    # the two slip_to maps really differ (the DP check of their values is in test_solve)
    assert not np.array_equal(MAPS["slip-any"].prob, MAPS["slip-other"].prob)


@pytest.mark.parametrize("env", list(MAPS))
@pytest.mark.parametrize(("kind", "options"), CASES, ids=[case_id(*c) for c in CASES])
def test_kernel_equals_twin(env, kind, options):
    params = make_params(kind, **LEARNING, **BASE[kind], **options)
    kernel, twin = run_both(MAPS[env], params, **RUN)
    assert_identical(kernel, twin)
    # not vacuous: rewards were seen and learned from, and the final episodes recorded
    t = kernel.train
    assert np.any(t.ext_return != 0)
    assert np.any(kernel.tables["q"] != 0)
    if "skip" in kernel.tables:
        assert np.any(kernel.tables["skip"] != 0)
        assert np.any(t.steps > t.decisions)  # some macro-step repeated its action
    if params.cost > 0 and options.get("cost_mode") == "observation_cost":
        assert np.any(t.total_return != t.ext_return)
    assert kernel.records.shape[0] > 0 and kernel.visits.sum() > 0


def digest(result) -> str:
    h = hashlib.sha256()
    for name, array in sorted(result.to_arrays().items()):
        h.update(name.encode())
        h.update(array.tobytes())
    return h.hexdigest()


#: Options that cannot change a ``q`` run: with k = 1 every macro-step is one observed
#: step, so its one update is the one-step update, and nothing is left of a macro-step
#: that ends the episode (q never acts in a terminal state, so its row stays 0).
NO_EFFECT = {"q": {"intermediate_updates", "legacy_terminal_updates"}}


@pytest.mark.parametrize("kind", list(BASE))
def test_every_option_changes_the_results_somewhere(kind):
    """For each option, some pair of runs that differ only in it differ in their arrays
    (on some map): an option that both implementations ignored would fail here."""
    names = option_names(kind)
    changed = {name: 0 for name in names}
    for mdp in MAPS.values():
        runs = {}
        for options in combinations(kind):
            params = make_params(kind, **LEARNING, **BASE[kind], **options)
            runs[tuple(options.values())] = digest(train_agent(mdp, params, **RUN))
        for values, d in runs.items():
            for i, name in enumerate(names):
                for other in OPTIONS[name]:
                    flipped = (*values[:i], other, *values[i + 1 :])
                    changed[name] += runs[flipped] != d
    for name in names:
        if name in NO_EFFECT.get(kind, ()):
            assert changed[name] == 0, name
        else:
            assert changed[name] > 0, name


def test_slip_to_changes_the_results():
    params = make_params("skip", **LEARNING, **BASE["skip"])
    any_, other = (train_agent(MAPS[m], params, **RUN) for m in ("slip-any", "slip-other"))
    assert digest(any_) != digest(other)


#: ``precision: float32`` on every kind it applies to, with the options that decide which
#: tables are stored where (each J update path, the observed-only Q update, TempoRL's
#: sub-sequences), on every map: a smaller product than ``CASES``, the same check.
FLOAT32_CASES = [
    (kind, options)
    for kind in BASE
    for options in combinations(kind)
    if options.get("tie_break", "random") == "random"
    and options.get("cost_mode", "observation_cost") == "observation_cost"
    and options.get("k_ties", "random") == "random"
]


@pytest.mark.parametrize(
    ("kind", "options"), FLOAT32_CASES, ids=[case_id(*c) for c in FLOAT32_CASES]
)
def test_float32_tables_kernel_equals_twin_and_store_single_precision(kind, options):
    params = make_params(kind, **LEARNING, **BASE[kind], **options, precision="float32")
    double = make_params(kind, **LEARNING, **BASE[kind], **options)
    differs = False
    for mdp in MAPS.values():
        kernel, twin = run_both(mdp, params, **RUN)
        assert_identical(kernel, twin)
        for table in kernel.tables.values():
            assert np.any(table != 0)
            assert np.array_equal(table, table.astype(np.float32).astype(np.float64))
        differs |= digest(kernel) != digest(train_agent(mdp, double, **RUN))
    assert differs  # rounding each stored value changes what is learned somewhere
