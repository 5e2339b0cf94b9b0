"""The numba kernels against their pure-Python twin, and the seeding contract."""

import numpy as np
import pytest
from _twin_helpers import assert_identical, run_both
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numba import njit

from sensecost.agents import kernels, make_params, train_agent
from sensecost.agents.spec import FIELD_KINDS, KIND_VALUES
from sensecost.core.seeding import run_generators, run_seed_sequence
from sensecost.envs import load_env, load_inline
from sensecost.envs.spec import EnvSpec


def applicable(kind: str, fields: dict) -> dict:
    """The fields that may be set on ``kind`` (the others are errors there)."""
    return {
        name: value
        for name, value in fields.items()
        if kind in FIELD_KINDS.get(name, (kind,)) and name not in KIND_VALUES.get(kind, {})
    }


ENVS = ["cliff1", "cliff1-stochastic", "zigzag2-stochastic", "FrozenLake-v1"]
AGENTS = {
    "q": dict(kind="q"),
    "skip": dict(kind="skip", k_max=7, cost=0.01),
    "skip-all": dict(kind="skip", k_max=5, cost=0.05, skip_updates="all"),
    "skip-observed-only": dict(kind="skip", k_max=7, intermediate_updates=False),
    "skip-first-tie": dict(kind="skip", k_max=3, tie_break="first", gamma=0.9),
    "fixed": dict(kind="fixed", k=3),
    "fixed-observed-only": dict(kind="fixed", k=2, intermediate_updates=False),
    "q-first-tie": dict(kind="q", tie_break="first", gamma=0.99, alpha=0.5),
    "skip-legacy": dict(kind="skip", k_max=7, legacy_terminal_updates=True, alpha=0.5),
    "skip-all-legacy": dict(
        kind="skip", k_max=4, skip_updates="all", legacy_terminal_updates=True, gamma=0.99
    ),
    "q-legacy": dict(kind="q", legacy_terminal_updates=True),
    "temporl": dict(kind="temporl", k_max=7, alpha=0.5, gamma=0.99),
    "fixed-legacy-observed-only": dict(
        kind="fixed", k=3, legacy_terminal_updates=True, intermediate_updates=False
    ),
}


@pytest.mark.parametrize("env", ENVS)
@pytest.mark.parametrize("agent", list(AGENTS))
def test_kernel_equals_reference(env, agent):
    episodes = 1500 if env == "FrozenLake-v1" else 300  # its only reward is rare at first
    kernel, ref = run_both(load_env(env), make_params(**AGENTS[agent]), episodes=episodes)
    assert_identical(kernel, ref)
    # the comparison is not vacuous: rewards were seen and learned from, and recorded
    assert np.any(kernel.train.ext_return != 0)
    assert np.any(kernel.q != 0)
    assert kernel.records.shape[0] > 0 and kernel.visits.sum() > 0


@pytest.mark.parametrize("schedule", ["linear", "log", "const"])
def test_kernel_equals_reference_for_each_epsilon_schedule(schedule):
    mdp = load_env("cliff2-stochastic")
    params = make_params("skip", skip_updates="all")
    kernel, ref = run_both(mdp, params, epsilon_decay=schedule, epsilon_start=0.5)
    assert_identical(kernel, ref)


def test_truncation_inside_a_macro_step_matches():
    # max_steps 5 with k up to 7: the time limit cuts macro-steps short.
    mdp = load_env("zigzag1-stochastic")
    params = make_params("skip", k_max=7, skip_updates="all", max_steps=5)
    kernel, ref = run_both(mdp, params)
    assert_identical(kernel, ref)
    assert kernel.train.steps.max() == 5


def test_several_start_states_match():
    mdp = load_env("Taxi-v4")
    assert len(mdp.start_states) > 1
    kernel, ref = run_both(mdp, make_params("skip", k_max=3, max_steps=30), episodes=40)
    assert_identical(kernel, ref)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["q", "skip", "fixed", "temporl"]),
    k=st.integers(1, 8),
    cost=st.sampled_from([0.0, 0.01, 0.3]),
    cost_mode=st.sampled_from(["skip_reward", "observation_cost"]),
    cost_in_q=st.booleans(),
    skip_bootstrap=st.sampled_from(["q", "j_greedy", "j_max"]),
    k_ties=st.sampled_from(["random", "largest"]),
    alpha=st.sampled_from([0.1, 0.5, 1.0]),
    gamma=st.sampled_from([1.0, 0.95]),
    intermediate=st.booleans(),
    skip_updates=st.sampled_from(["chosen", "all"]),
    tie_break=st.sampled_from(["random", "first"]),
    legacy=st.booleans(),
    max_steps=st.integers(1, 60),
    env=st.sampled_from(["cliff1", "zigzag2-stochastic", "FrozenLake-v1"]),
    slip_to=st.sampled_from(["any", "other"]),
    seed=st.integers(0, 2**32 - 1),
)
def test_kernel_equals_reference_on_random_options(
    kind,
    k,
    cost,
    cost_mode,
    cost_in_q,
    skip_bootstrap,
    k_ties,
    alpha,
    gamma,
    intermediate,
    skip_updates,
    tie_break,
    legacy,
    max_steps,
    env,
    slip_to,
    seed,
):
    fields = dict(
        k_max=k,
        k=k,
        cost=cost,
        cost_mode=cost_mode,
        cost_in_q=cost_in_q,
        skip_bootstrap=skip_bootstrap,
        k_ties=k_ties,
        alpha=alpha,
        gamma=gamma,
        intermediate_updates=intermediate,
        skip_updates=skip_updates,
        tie_break=tie_break,
        legacy_terminal_updates=legacy,
    )
    params = make_params(kind, max_steps=max_steps, **applicable(kind, fields))
    mdp = load_env(env, slip_to=slip_to) if env.endswith("-stochastic") else load_env(env)
    kernel, ref = run_both(mdp, params, episodes=40, seed=seed)
    assert_identical(kernel, ref)


def test_skip_with_k_max_1_behaves_exactly_like_q():
    # K = 1 draws nothing for the skip choice, so the trajectories are Q-learning's (of a
    # Q that learns the same reward: a plain q learns no cost, the skip agent's Q does)
    mdp = load_env("cliff1-stochastic")
    q = train_agent(mdp, make_params("q", cost_in_q=True), episodes=200, seed=11)
    skip1 = train_agent(mdp, make_params("skip", k_max=1), episodes=200, seed=11)
    np.testing.assert_array_equal(q.train.ext_return, skip1.train.ext_return)
    np.testing.assert_array_equal(q.train.steps, skip1.train.steps)
    np.testing.assert_array_equal(q.q, skip1.q)


def test_episode_metrics_are_consistent():
    mdp = load_env("cliff1")
    params = make_params("skip", k_max=7, cost=0.01, cost_mode="skip_reward")
    r = train_agent(mdp, params, episodes=300, seed=1)
    t = r.train
    assert np.all(t.decisions >= 1) and np.all(t.decisions <= t.steps)
    assert np.all(t.steps <= params.max_steps)
    # total return = extrinsic + c * (steps not observed)
    np.testing.assert_allclose(t.total_return, t.ext_return + 0.01 * (t.steps - t.decisions))
    # outcomes agree with returns on this map: goal +1, pit -1, truncated 0
    np.testing.assert_array_equal(
        t.ext_return, np.select([t.outcome == 1, t.outcome == 2], [1, -1])
    )
    assert set(np.unique(t.outcome)) <= {0, 1, 2}
    np.testing.assert_array_equal(r.eval_after, [*range(100, 301, 100)])
    assert r.eval.ext_return.shape == (3, 10) and r.final.ext_return.shape == (100,)
    # trajectory records: steps executed per decision add up to the recorded episodes' steps
    recorded = r.records[:, 0] < 10
    assert r.records[recorded, 4].sum() == r.final.steps[:10].sum()
    assert r.visits.sum() == r.final.steps[:10].sum() + 10
    # training visits: every start and every state after a step, of every training episode
    assert r.train_visits.sum() == t.steps.sum() + len(t.steps)
    assert r.train_visits[mdp.start_states[0]] >= len(t.steps)


@pytest.mark.parametrize("kind", ["q", "skip", "fixed"])
def test_total_return_under_each_cost_mode(kind):
    # skip_reward: +c on each step that was not observed; observation_cost: -c on each
    # observed step, once per decision (cost_in_q changes what Q learns, not the metrics)
    mdp = load_env("cliff1-stochastic")
    fields = {"k_max": 7} if kind == "skip" else {"k": 3} if kind == "fixed" else {}
    for mode, cost_in_q in (("skip_reward", False), ("observation_cost", True)):
        params = make_params(kind, cost=0.05, cost_mode=mode, cost_in_q=cost_in_q, **fields)
        r = train_agent(mdp, params, episodes=200, seed=3)
        for e in (r.train, r.eval, r.final):
            intrinsic = (
                0.05 * (e.steps - e.decisions) if mode == "skip_reward" else -0.05 * e.decisions
            )
            np.testing.assert_allclose(e.total_return, e.ext_return + intrinsic, atol=1e-12)
        if kind != "q":
            assert np.any(r.train.steps > r.train.decisions)


def test_q_decides_every_step_and_fixed_every_k():
    mdp = load_env("cliff1")
    q = train_agent(mdp, make_params("q"), episodes=50, seed=2)
    np.testing.assert_array_equal(q.train.decisions, q.train.steps)
    fixed = train_agent(mdp, make_params("fixed", k=4), episodes=50, seed=2)
    assert np.all(fixed.train.decisions >= np.ceil(fixed.train.steps / 4))
    assert np.all(fixed.records[:, 3] == 4)


def test_same_seed_same_arrays_different_seed_different_arrays():
    mdp = load_env("zigzag1-stochastic")
    params = make_params("skip")
    env = EnvSpec(id="zigzag1-stochastic").identity()
    a = train_agent(mdp, params, episodes=200, seed=run_seed_sequence(0, env, 0))
    b = train_agent(mdp, params, episodes=200, seed=run_seed_sequence(0, env, 0))
    c = train_agent(mdp, params, episodes=200, seed=run_seed_sequence(0, env, 1))
    assert_identical(a, b)
    assert not np.array_equal(a.train.steps, c.train.steps)


def _state(seq) -> tuple:
    return tuple(seq.generate_state(4))


def test_run_seed_sequences_depend_on_every_part_of_the_identity():
    cliff1, cliff2 = EnvSpec(id="cliff1").identity(), EnvSpec(id="cliff2").identity()
    base = run_seed_sequence(0, cliff1, 0)
    others = [
        run_seed_sequence(1, cliff1, 0),
        run_seed_sequence(0, cliff2, 0),
        run_seed_sequence(0, cliff1, 1),
    ]
    assert len({_state(s) for s in [base, *others]}) == 4
    # not root + i: (root 0, index 1) and (root 1, index 0) are different streams
    assert _state(run_seed_sequence(0, cliff1, 1)) != _state(run_seed_sequence(1, cliff1, 0))
    # the same parts always give the same stream (no salted hash, no global state)
    assert _state(run_seed_sequence(0, cliff1, 0)) == _state(base)


def test_env_identity_is_what_the_env_is_not_its_label_slip_or_time_limit():
    plain = EnvSpec(id="cliff1-stochastic").identity()
    # a label, a slip or a time limit changes no seed (a slip sweep keeps common numbers)
    assert EnvSpec(id="cliff1-stochastic", name="renamed").identity() == plain
    assert EnvSpec(id="cliff1-stochastic", slip=0.3, slip_to="other").identity() == plain
    assert EnvSpec(id="cliff1-stochastic", max_steps=20).identity() == plain
    # what the env is does
    assert EnvSpec(id="cliff1").identity() != plain
    rows = ["S..G"]
    assert EnvSpec(name="a", map=rows).identity() == EnvSpec(name="b", map=rows).identity()
    assert EnvSpec(name="a", map=rows).identity() != EnvSpec(name="a", map=["S.G."]).identity()
    lake = EnvSpec(id="FrozenLake-v1").identity()
    assert EnvSpec(id="FrozenLake-v1", gym_kwargs={"is_slippery": False}).identity() != lake


@njit(cache=False)
def _kernel_draws(state, n):
    """``n`` draws of the kernels' own generator from the stream ``state`` (4,) uint64."""
    out = np.empty(n)
    for i in range(n):
        out[i] = kernels._random(state)
    return out


@pytest.mark.parametrize("entropy", [0, 1, 12345, 2**64 + 7])
def test_the_kernel_stream_is_numpys_sfc64(entropy):
    seq = np.random.SeedSequence(entropy, spawn_key=(3,))
    generator = np.random.Generator(np.random.SFC64(seq))
    state = kernels.rng_state(generator)
    assert state.dtype == np.uint64 and state.shape == (4,)
    n = 20_000
    got = _kernel_draws(state, n)
    # rng_state copies: the Generator has not moved, so it draws the same numbers
    want = np.array([generator.random() for _ in range(n)])
    np.testing.assert_array_equal(got, want, strict=True)
    assert got.tobytes() == want.tobytes()
    assert len(np.unique(got)) == n and got.min() >= 0.0 and got.max() < 1.0
    # both have advanced by n: the next draws agree too, vectorised this time
    np.testing.assert_array_equal(_kernel_draws(state, 1000), generator.random(1000))
    # and a copy taken mid-stream continues the stream
    mid = kernels.rng_state(generator)
    np.testing.assert_array_equal(_kernel_draws(mid, 100), generator.random(100))


def test_rng_state_refuses_streams_it_cannot_copy():
    with pytest.raises(TypeError, match="SFC64"):
        kernels.rng_state(np.random.default_rng(0))  # PCG64
    generator = np.random.Generator(np.random.SFC64(0))
    generator.integers(0, 10, dtype=np.uint32)  # leaves half of a 64-bit word buffered
    with pytest.raises(ValueError, match="buffered"):
        kernels.rng_state(generator)


def test_run_generators_are_sfc64_streams_of_the_seed_sequence():
    seq = run_seed_sequence(0, EnvSpec(id="cliff1").identity(), 2)
    train_rng, eval_rng = run_generators(seq)
    assert isinstance(train_rng.bit_generator, np.random.SFC64)
    assert isinstance(eval_rng.bit_generator, np.random.SFC64)
    again = run_generators(run_seed_sequence(0, EnvSpec(id="cliff1").identity(), 2))
    assert train_rng.random() == again[0].random() and eval_rng.random() == again[1].random()


def test_train_and_eval_streams_are_independent():
    train_rng, eval_rng = run_generators(5)
    assert train_rng.random() != eval_rng.random()
    # evaluation settings never change what training does
    mdp = load_env("cliff1-stochastic")
    params = make_params("skip")
    a = train_agent(mdp, params, episodes=150, seed=5, eval_every=10, eval_episodes=7)
    b = train_agent(mdp, params, episodes=150, seed=5, eval_every=50, eval_episodes=1)
    np.testing.assert_array_equal(a.train.steps, b.train.steps)
    np.testing.assert_array_equal(a.q, b.q)


def test_pits_and_goals_end_training_episodes():
    # A one-row map: whatever the agent does, every episode ends in the pit, the goal or
    # by truncation, and ext return matches the outcome.
    mdp = load_inline(["P.S.G"])
    r = train_agent(mdp, make_params("skip", k_max=3), episodes=100, seed=0)
    assert set(np.unique(r.train.outcome)) <= {0, 1, 2}
    ends = r.train.outcome != 0
    np.testing.assert_array_equal(np.abs(r.train.ext_return[ends]), 1.0)


def test_legacy_terminal_updates_learn_values_at_terminal_states():
    # TempoRL's public code updates the terminal state's own row; ours never does.
    mdp = load_env("cliff1")
    literal = {"cost_mode": "skip_reward", "cost_in_q": False}
    legacy = train_agent(
        mdp, make_params("skip", legacy_terminal_updates=True, **literal), episodes=300, seed=4
    )
    clean = train_agent(mdp, make_params("skip", **literal), episodes=300, seed=4)
    ends = mdp.absorbing
    assert np.all(clean.q[ends] == 0)
    assert np.any(legacy.q[ends] != 0)
    pits = np.flatnonzero(np.array(list("".join(mdp.grid))) == "P")
    assert np.all(legacy.q[pits] <= 0) and np.any(legacy.q[pits] < 0)
    # the episode metrics and the visits count real steps only
    assert legacy.train_visits.sum() == legacy.train.steps.sum() + 300
    np.testing.assert_allclose(
        legacy.train.total_return,
        legacy.train.ext_return + 0.01 * (legacy.train.steps - legacy.train.decisions),
    )


def test_temporl_is_the_skip_agent_without_cost_and_with_all_sub_sequence_updates():
    # TempoRL: no cost, every sub-sequence updated, J bootstrapping from max_a Q
    temporl = make_params("temporl", k_max=5, k_ties="largest")
    same = {"skip_updates": "all", "skip_bootstrap": "q", "k_ties": "largest"}
    assert temporl == make_params("skip", k_max=5, cost=0.0, **same)
    assert temporl != make_params("skip", k_max=5, **same)  # the skip agent pays a cost
    assert temporl != make_params("skip", k_max=5, cost=0.0, skip_updates="all")


@pytest.mark.parametrize(
    ("field", "value"),
    [("cost", 0.3), ("cost", 0.0), ("skip_updates", "chosen"), ("skip_updates", "all")],
)
def test_temporl_refuses_the_values_it_fixes(field, value):
    # even its own fixed value: a spec that sets it would suggest it can be changed
    with pytest.raises(ValueError, match=f"{field} (is fixed at|applies only to kind)"):
        make_params("temporl", **{field: value})


@pytest.mark.parametrize(
    ("kind", "field", "value"),
    [
        ("q", "k_max", 3),
        ("q", "skip_bootstrap", "j_max"),
        ("fixed", "k_ties", "largest"),
        ("skip", "k", 3),
        ("skip", "obs_cost", 0.1),
        ("temporl", "cost_mode", "observation_cost"),
        ("temporl", "obs_cost", 0.1),
        ("amrl", "cost", 0.1),
        ("amrl", "intermediate_updates", False),
    ],
)
def test_fields_that_do_not_apply_to_a_kind_are_errors(kind, field, value):
    with pytest.raises(ValueError, match=f"{field} applies only to kind"):
        make_params(kind, **{field: value})


def test_resolve_normalises_what_does_not_apply_and_fills_what_the_kind_fixes():
    from sensecost.agents import AgentSpec

    # a q agent built around validation (as a broad override could) with a skip field set
    stray = AgentSpec.model_construct(kind="q", k_max=3, skip_bootstrap="j_max").resolve()
    clean = AgentSpec(kind="q").resolve()
    assert stray.model_dump() == clean.model_dump()
    assert stray.k_max == AgentSpec.model_fields["k_max"].default
    temporl = AgentSpec(kind="temporl", k_max=4).resolve(gamma=0.9)
    assert (temporl.cost, temporl.skip_updates, temporl.gamma) == (0.0, "all", 0.9)
    # the kernel's view agrees: q never skips, temporl pays no cost
    assert stray.kernel_params(50) == clean.kernel_params(50)
    assert stray.kernel_params(50).k_max == 1
    assert temporl.kernel_params(50).cost == 0.0


@pytest.mark.parametrize("legacy", [False, True])
def test_terminal_updates_by_hand(legacy):
    # A 3x1 corridor: start at the bottom, goal at the top; UP (action 0, the first tie)
    # repeated k = 3 reaches the goal on the second step. alpha 1, gamma 1, no exploration.
    mdp = load_inline(["G", ".", "S"])
    start, middle, goal = 2, 1, 0
    params = make_params(
        "fixed",
        k=3,
        alpha=1.0,
        gamma=1.0,
        tie_break="first",
        legacy_terminal_updates=legacy,
        cost_mode="skip_reward",
        cost_in_q=False,
    )
    for episodes, (q_start, q_middle, q_goal) in {
        1: (0.0, 1.0, 1.0 if legacy else 0.0),
        2: (1.0, 2.0 if legacy else 1.0, 2.0 if legacy else 0.0),
    }.items():
        r = train_agent(mdp, params, episodes=episodes, seed=0, epsilon_start=0.0)
        # legacy: the third repetition is learned as the goal looping on itself with
        # reward 1, and the goal's own row is not masked, so values grow past 1
        assert r.q[start, 0] == q_start
        assert r.q[middle, 0] == q_middle
        assert r.q[goal, 0] == q_goal
        np.testing.assert_array_equal(r.train.steps, 2)  # only real steps are counted
