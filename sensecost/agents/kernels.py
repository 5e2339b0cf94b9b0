"""The numba kernels: the training and evaluation drivers of every agent kind.

Two episode loops sit under the drivers: the skip family (``q`` is ``fixed`` with k = 1,
``skip`` and ``temporl`` pick k from their skip table J) and ``amrl`` (Active-Measure RL,
which decides every step whether to pay to measure; see ``docs/amrl.md``). Both loops
take the same arguments and return the same six metrics, so ``train`` and ``evaluate``
are written once. The pure-Python twin in ``reference.py`` mirrors this module.

Specialisation: what decides which code a loop runs (learning or greedy, how k is chosen,
which tables are updated and how, what J bootstraps from, tie-breaking, the table widths:
``static_settings``) is a compile-time constant of the loop, so a loop carries no branch,
load or register for what its agent does not do. ``train`` and ``evaluate`` look up the
driver compiled for an agent's settings and compile it on its first call (or load it from
numba's cache): a spec compiles only the loops its agents run. Settings that only choose
between values (the costs and the cost mode, cost_in_q, gamma, alpha, the time limit,
fixed's k, k_ties at evaluation) are read at run time, so agents that differ only in them
share one compiled loop.

Random numbers: each run owns two SFC64 streams (training and evaluation), each a (4,)
uint64 state array taken from ``numpy.random.SFC64`` seeded by the run's SeedSequence
(``sensecost.core.seeding``). ``_random`` advances the state exactly as numpy does and returns
``(x >> 11) * 2**-53``, the double ``numpy.random.Generator(SFC64).random()`` returns, so
the twin, which calls that numpy method, draws the same numbers (the tests check it).

Draw order (the twin follows it to the letter):
- start: one draw if the MDP has several start states;
- action: while learning, two draws (u_explore, u_pick): explore uniformly with u_pick
  when u_explore < eps, else greedy with ties broken by u_pick; greedy evaluation
  draws only u_pick;
- skip (``skip`` with K > 1): the same draws on J[s * A + a]; at greedy evaluation with
  ``k_ties: largest`` no draw (the largest of the tied k is taken);
- each environment step: one draw if (s, a) has several outcomes.
``amrl`` draws its augmented action (a, measure) like an action, over 2A columns.

Indexing: the loops read their tables through flat views with unsigned indices
(``uint64(i)``); indices are never negative, and numba then leaves out the wrap-around
of negative indices, an add and a select on every access.
"""

from __future__ import annotations

import hashlib
import threading
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import int64, njit, types, uint64
from numba.extending import overload

from sensecost.agents.params import (
    AMRL,
    BOOT_J_GREEDY,
    BOOT_J_MAX,
    BOOT_Q,
    OBSERVATION_COST,
    SKIP,
    kernel_tables,
)
from sensecost.agents.spec import make_params
from sensecost.envs.actions import CONTINUE, TRUNCATED
from sensecost.envs.mdp import TabularMDP

_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


class KernelMDP(NamedTuple):
    """The arrays of a TabularMDP that the kernels read (see ``TabularMDP``)."""

    cum_prob: np.ndarray  # (S, A, M) float64
    n_outcomes: np.ndarray  # (S, A) int64
    next_state: np.ndarray  # (S, A, M) int64
    reward: np.ndarray  # (S, A, M) float64
    terminal: np.ndarray  # (S, A, M) int8
    start_states: np.ndarray  # (n,) int64
    start_cum: np.ndarray  # (n,) float64


def kernel_mdp(mdp: TabularMDP) -> KernelMDP:
    return KernelMDP(
        cum_prob=mdp.cum_prob(),
        n_outcomes=np.ascontiguousarray(mdp.n_outcomes, dtype=np.int64),
        next_state=np.ascontiguousarray(mdp.next_state, dtype=np.int64),
        reward=np.ascontiguousarray(mdp.reward, dtype=np.float64),
        terminal=np.ascontiguousarray(mdp.terminal, dtype=np.int8),
        start_states=np.ascontiguousarray(mdp.start_states, dtype=np.int64),
        start_cum=mdp.start_cum(),
    )


def rng_state(generator: np.random.Generator) -> np.ndarray:
    """(4,) uint64 kernel stream with the state of an SFC64 ``generator`` (a copy).

    The kernel advances its copy; the Generator itself is left where it was, so a twin
    given the Generator draws the same numbers.
    """
    bits = generator.bit_generator
    if not isinstance(bits, np.random.SFC64):
        raise TypeError(f"the kernels draw from SFC64 streams, got {type(bits).__name__}")
    if bits.state["has_uint32"]:
        raise ValueError("an SFC64 stream with a buffered 32-bit half cannot be copied")
    return np.array(bits.state["state"]["state"], dtype=np.uint64)


# --- helpers ----------------------------------------------------------------------------
# Small ones are compiled on their own and inlined by LLVM; ``inline="always"`` (numba
# inlines them before typing) is kept for those LLVM would not inline. Those compiled for
# several signatures (a width, as a constant, is part of theirs) are not cached on disk:
# numba's cache index of a function is rewritten, not merged, by each process that adds
# to it, so two processes adding different signatures at once could leave one's entry
# pointing at the other's code. Only the drivers, which hold all the code they call, are
# cached, each in files of its own.


@njit(cache=True, nogil=True)
def _random(state):
    """Next uniform double in [0, 1) of the SFC64 stream ``state`` (4,) uint64."""
    a = state[0]
    b = state[1]
    c = state[2]
    counter = state[3]
    tmp = a + b + counter
    state[3] = counter + uint64(1)
    state[0] = b ^ (b >> uint64(11))
    state[1] = c + (c << uint64(3))
    state[2] = ((c << uint64(24)) | (c >> uint64(40))) + tmp
    # The 53-bit value fits an int64, whose conversion to double is one instruction.
    return float(int64(tmp >> uint64(11))) * _TO_UNIT


@njit(cache=True, nogil=True)
def _draw(st):
    """``_random`` on a stream held in a local (4,) tuple: (uniform, next tuple).

    A loop that draws often keeps its stream in registers this way and writes it back to
    its (4,) array once, at the end.
    """
    a, b, c, counter = st
    tmp = a + b + counter
    st = (
        b ^ (b >> uint64(11)),
        c + (c << uint64(3)),
        ((c << uint64(24)) | (c >> uint64(40))) + tmp,
        counter + uint64(1),
    )
    return float(int64(tmp >> uint64(11))) * _TO_UNIT, st


@njit(nogil=True)
def _row_max(table, start, n):
    """The largest of the ``n`` entries of the flat ``table`` from ``start``."""
    best = table[uint64(start)]
    for i in range(1, n):
        v = table[uint64(start + i)]
        best = v if v > best else best
    return best


@njit(cache=True, nogil=True, inline="always")
def _choose(table, start, n, u_explore, u_pick, eps, tie_random):
    """Epsilon-greedy offset into the ``n`` entries of the flat ``table`` from ``start``,
    from two uniforms drawn by the caller.

    Explores (uniform offset ``int(u_pick * n)``) when ``u_explore < eps``; otherwise
    takes the largest entry, ties broken by ``u_pick`` (the ``int(u_pick * n_ties)``-th
    tie) or by first position.
    """
    # One exit point, no early return: numba's reference-count pruning then removes the
    # per-call incref/decref of ``table`` that a multi-exit helper would keep.
    choice = int(u_pick * n)
    if u_explore >= eps:
        best = table[uint64(start)]
        choice = 0
        n_best = 1
        for i in range(1, n):
            # Selects rather than branches: which entry is largest is hard to predict.
            v = table[uint64(start + i)]
            above = v > best
            n_best = 1 if above else n_best + (v == best)
            choice = i if above else choice
            best = v if above else best
        if n_best > 1 and tie_random:
            pick = int(u_pick * n_best)  # the pick-th tie from the first one
            while pick > 0:
                choice += 1
                pick -= table[uint64(start + choice)] == best
    return choice


@njit(nogil=True)
def _last_max(table, start, n):
    """Offset of the last largest of the ``n`` entries of ``table`` from ``start``
    (``k_ties: largest``)."""
    best = table[uint64(start)]
    last = 0
    for i in range(1, n):
        v = table[uint64(start + i)]
        if v >= best:
            best = v
            last = i
    return last


@njit(nogil=True)
def _sample(cum, start, u):
    """Offset from ``start`` of the first entry of the cumulative ``cum`` above ``u``."""
    i = 0
    while u >= cum[uint64(start + i)]:
        i += 1
    return i


@njit(cache=True, nogil=True, inline="always")
def _skip_value(boot, tie_random, q, j, s, best_q, n_actions, n_k):
    """What J's target bootstraps from at state ``s`` (``skip_bootstrap`` ``boot``), given
    ``best_q = max_a Q[s, a]``; ``q`` and ``j`` are the flat tables (S * A,) and
    (S * A * K,).

    BOOT_Q: ``best_q``. BOOT_J_MAX: ``max_{a, k} J[s * A + a, k]``. BOOT_J_GREEDY:
    ``max_k J[s * A + a*, k]`` for the greedy action a* of Q[s], the value of the
    composite greedy policy: with random tie-breaking the mean over the tied a*, else
    the first.
    """
    row = s * n_actions
    value = best_q  # one exit point (see ``_choose``)
    if boot == BOOT_J_MAX:
        value = _row_max(j, row * n_k, n_k)
        for a in range(1, n_actions):
            value = max(value, _row_max(j, (row + a) * n_k, n_k))
    elif boot == BOOT_J_GREEDY:
        total = 0.0
        n_ties = 0
        for a in range(n_actions):
            if q[uint64(row + a)] == best_q and (tie_random or n_ties == 0):
                total += _row_max(j, (row + a) * n_k, n_k)
                n_ties += 1
        value = total / n_ties
    return value


@njit(cache=True, nogil=True, inline="always")
def _bootstrap(boot, tie_random, q, j, buf_s, boot_max, t, n_actions, n_k):
    """What a sub-sequence ending at step t of a macro-step bootstraps from, at the state
    after it (see ``_sub_sequence_updates``)."""
    if boot == BOOT_Q:
        value = boot_max[uint64(t)]
    else:
        s1 = buf_s[uint64(t + 1)]
        best = _row_max(q, s1 * n_actions, n_actions)
        value = _skip_value(boot, tie_random, q, j, s1, best, n_actions, n_k)
    return value


@njit(cache=True, nogil=True, inline="always")
def _stored(value, single):
    """``value`` as a table stores it: rounded to float32 with ``single``
    (``precision: float32``), else itself."""
    if single:
        return np.float64(np.float32(value))
    return value


@njit(cache=True, nogil=True, inline="always")
def _sub_sequence_updates(
    boot, tie_random, gamma, alpha, q, j, a, n, k, done, buf_s, buf_r, boot_max, c_obs, c_skip,
    n_actions, n_k, single,
):  # fmt: skip
    """``skip_updates: all``: update J[s_i, a][t - i] for every sub-sequence i <= t < n.

    The chosen macro-step itself (i = 0, t = k - 1) was already updated by the caller.
    Each sub-sequence's first step is its observed one (intrinsic reward ``c_obs``, the
    others ``c_skip``). ``done``: the last step ended the episode, so sub-sequences
    ending there do not bootstrap. ``boot_max`` (n,): scratch for ``max_a Q`` at the
    state after each step: with BOOT_Q, J's targets read only Q, which these updates
    leave alone, so each is read once rather than once per sub-sequence.

    The pairs (i, t) are taken in the order of the nested loops, i then t, with each
    sub-sequence's last step apart: only it can be the chosen pair (t = k - 1 >= n - 1)
    or end the episode, so the inner loop has no branch on k, n or ``done``.
    """
    if boot == BOOT_Q:
        for t in range(n):
            boot_max[uint64(t)] = _row_max(q, buf_s[uint64(t + 1)] * n_actions, n_actions)
    for i in range(n):
        g = 0.0
        disc = 1.0
        row = (buf_s[uint64(i)] * n_actions + a) * n_k - i  # J[s_i, a][t - i] is j[row + t]
        for t in range(i, n - 1):
            g += disc * (buf_r[uint64(t)] + (c_skip if t > i else c_obs))
            disc *= gamma
            target = g + disc * _bootstrap(
                boot, tie_random, q, j, buf_s, boot_max, t, n_actions, n_k
            )
            at = uint64(row + t)
            j[at] = _stored(j[at] + alpha * (target - j[at]), single)
        t = n - 1
        g += disc * (buf_r[uint64(t)] + (c_skip if t > i else c_obs))
        disc *= gamma
        if not (i == 0 and n == k):  # else the chosen macro-step, already updated
            if done:
                target = g
            else:
                target = g + disc * _bootstrap(
                    boot, tie_random, q, j, buf_s, boot_max, t, n_actions, n_k
                )
            at = uint64(row + t)
            j[at] = _stored(j[at] + alpha * (target - j[at]), single)


@njit(cache=True, nogil=True)
def _predictions(J, pred):
    """Fill ``pred`` (S * A,) int64 with each row's most frequent next state in the
    counts ``J`` (S * A, S) (lowest on ties), -1 where nothing was counted."""
    for row in range(J.shape[0]):
        pred[row] = -1
        best = 0.0
        for s1 in range(J.shape[1]):
            if J[row, s1] > best:
                best = J[row, s1]
                pred[row] = s1


@njit(cache=True, nogil=True)
def _count(counts, pred, row, s1, n_states):
    """Count the transition ``row -> s1`` in the flat (S * A * S,) ``counts`` and keep
    ``pred[row]`` the row's arg-max.

    Counts only grow, so only ``s1`` can overtake the current most frequent next state;
    ties go to the lower state index, as in ``_predictions``.
    """
    at = uint64(row * n_states + s1)
    counts[at] += 1.0
    best = pred[uint64(row)]
    if best < 0:
        pred[uint64(row)] = s1
    else:
        n = counts[at]
        b = counts[uint64(row * n_states + best)]
        if n > b or (n == b and s1 < best):
            pred[uint64(row)] = s1


# --- static settings -------------------------------------------------------------------

#: The two episode loops.
SKIP_FAMILY, AMRL_FAMILY = 0, 1


#: A setting a loop reads from its KernelParams at run time (rather than a constant).
RUNTIME = -1


class SkipSettings(NamedTuple):
    """What a skip-family loop is compiled for (fields as in ``KernelParams``); RUNTIME:
    read from the KernelParams at run time."""

    learn: bool  # training (explore, update); else greedy evaluation
    choose_k: bool  # k from the skip table (SKIP with K > 1); else k = fixed_k
    one_step: bool  # k = 1 (q, skip with K = 1, fixed with k = 1)
    is_skip: bool  # learns the skip table J
    intermediate: bool
    skip_all: bool
    legacy: bool
    n_actions: int  # A, the width of Q
    n_k: int  # K, the width of J
    cost_in_q: int  # RUNTIME, or a bool
    boot: int  # a BOOT_ code (or RUNTIME)
    tie_random: int  # a bool (or RUNTIME)
    k_ties_largest: int  # a bool, or RUNTIME
    single: int  # tables stored in float32 (a bool, or RUNTIME)


class AmrlSettings(NamedTuple):
    """What an AMRL loop is compiled for."""

    learn: bool
    n_actions: int  # A (Q has 2A columns)
    tie_random: int  # a bool (or RUNTIME)


def static_settings(p, n_q: int, n_j: int) -> tuple:
    """(family, training settings, greedy settings) of an agent ``p`` whose tables Q and
    J have ``n_q`` and ``n_j`` columns: what its drivers are compiled for, as plain
    tuples (``SkipSettings`` or ``AmrlSettings`` fields).

    Settings a loop does not read are normalised (greedy evaluation ignores every
    learning setting), so that agents which run the same code share its compiled loop.
    """
    if p.kind == AMRL:
        learn = AmrlSettings(learn=True, n_actions=n_q // 2, tie_random=bool(p.tie_random))
        return AMRL_FAMILY, tuple(learn), tuple(learn._replace(learn=False))
    key = _skip_settings(p, n_q, n_j)
    return key if key in specialised() else GENERIC_SKIP


def _skip_settings(p, n_q: int, n_j: int) -> tuple:
    """The settings a skip-family loop of ``p`` is specialised for."""
    is_skip = p.kind == SKIP
    choose_k = is_skip and p.k_max > 1
    learn = SkipSettings(
        learn=True,
        choose_k=choose_k,
        one_step=not choose_k and p.fixed_k == 1,
        is_skip=is_skip,
        intermediate=bool(p.intermediate_updates),
        skip_all=is_skip and bool(p.skip_updates_all),
        legacy=bool(p.legacy_terminal),
        n_actions=n_q,
        n_k=n_j if choose_k else 1,
        cost_in_q=RUNTIME,
        boot=int(p.skip_bootstrap) if is_skip else BOOT_Q,
        tie_random=bool(p.tie_random),
        k_ties_largest=False,
        single=bool(p.single_precision),
    )
    greedy = learn._replace(
        learn=False,
        is_skip=False,
        intermediate=True,
        skip_all=False,
        legacy=False,
        cost_in_q=False,
        boot=BOOT_Q,
        k_ties_largest=RUNTIME if choose_k else False,
        single=False,
    )
    return SKIP_FAMILY, tuple(learn), tuple(greedy)


#: The agents whose loops are compiled for their own settings (the rest share the generic
#: loop): each kind at its defaults, and the thesis' literal reading, on a map of four
#: actions with k_max 7, which is what the thesis' experiments run.
SPECIALISED_AGENTS = (
    dict(kind="q"),
    dict(kind="skip"),
    dict(kind="skip", cost_mode="skip_reward", cost_in_q=False, skip_bootstrap="q"),
    dict(kind="temporl"),
)
SPECIALISED_WIDTHS = (4, 7)

#: The generic skip-family driver: every setting but learning is read at run time, so
#: one compiled loop serves any agent (fewer compiles, a slower loop).
GENERIC_SKIP = (
    SKIP_FAMILY,
    tuple(SkipSettings(True, *[RUNTIME] * 13)),
    tuple(SkipSettings(False, *[RUNTIME] * 13)),
)


@lru_cache(maxsize=1)
def specialised() -> frozenset:
    """The static settings of ``SPECIALISED_AGENTS`` (skip family)."""
    n_actions, k_max = SPECIALISED_WIDTHS
    out = set()
    for fields in SPECIALISED_AGENTS:
        p = make_params(**fields)
        if p.kind == SKIP:
            p = make_params(**fields, k_max=k_max)
        q, aux = kernel_tables(p, 1, n_actions)
        out.add(_skip_settings(p, q[1], aux[1]))
    return frozenset(out)


def _constants(settings_type, cls):
    """The ``cls`` settings that a numba tuple type of literals stands for; None if it is
    not one (numba then retries with literal types)."""
    if not isinstance(settings_type, types.BaseTuple):
        return None
    values = []
    for t in settings_type.types:
        if not isinstance(t, types.Literal):
            return None
        values.append(t.literal_value)
    return cls(*values)


# --- the episode loops -----------------------------------------------------------------


def _skip_episodes(
    mdp, p, Q, J, si, sf, epsilons, rng, out, records, n_recorded, visits, n_visited, settings
):
    """Run ``len(epsilons)`` episodes of the skip family (q, skip, fixed, temporl):
    learning in place on Q and J, or greedy (no exploration draws, no updates), as
    ``settings`` (a ``SkipSettings`` tuple of constants) says; the overload below
    compiles the loop for it.

    ``epsilons`` (n,) float64: the exploration rate of each episode. ``si``/``sf`` are the
    kind's scratch arrays (``params.scratch_sizes``): the states (K + 1,) and extrinsic
    rewards (K,) of a macro-step (written only for ``skip_updates: all``, their one
    reader). ``out``: six (n,) arrays (extrinsic return, total return, env steps,
    decisions, outcome, observations). The first ``n_recorded`` episodes append each
    decision to ``records`` (R, 5) int64 as (episode, state, action, k, steps executed),
    and the first ``n_visited`` count every state they occupy (the start and after every
    step) in ``visits`` (S,) int64. Returns the records written.
    """
    raise NotImplementedError("compiled only (numba)")


@overload(_skip_episodes, prefer_literal=True)
def _skip_episodes_impl(
    mdp, p, Q, J, si, sf, epsilons, rng, out, records, n_recorded, visits, n_visited, settings
):
    f = _constants(settings, SkipSettings)
    if f is None:
        return None
    # Constants of the compiled loop: numba prunes the branches they decide before typing.
    LEARN = f.learn
    GENERIC = f.is_skip == RUNTIME  # the generic loop: what the agent does, read at run time
    CHOOSE_K = f.choose_k
    ONE_STEP = f.one_step
    IS_SKIP = f.is_skip
    NA = f.n_actions
    NK = f.n_k
    INTERMEDIATE = f.intermediate
    SKIP_ALL = f.skip_all
    LEGACY_TERMINAL = f.legacy
    COST_IN_Q = f.cost_in_q
    BOOT = f.boot
    TIE = f.tie_random
    LAST_K = f.k_ties_largest
    SINGLE = f.single

    def impl(
        mdp, p, Q, J, si, sf, epsilons, rng, out, records, n_recorded, visits, n_visited, settings
    ):
        cost_in_q = p.cost_in_q if COST_IN_Q == RUNTIME else COST_IN_Q
        boot = p.skip_bootstrap if BOOT == RUNTIME else BOOT
        tie = p.tie_random if TIE == RUNTIME else TIE
        last_k = p.k_ties_largest if LAST_K == RUNTIME else LAST_K
        single = p.single_precision if SINGLE == RUNTIME else SINGLE
        if GENERIC:  # as ``_skip_settings`` derives them
            is_skip = p.kind == SKIP
            choose_k = is_skip and p.k_max > 1
            one_step = not choose_k and p.fixed_k == 1
            na = Q.shape[1]
            nk = J.shape[1] if choose_k else 1
            intermediate = bool(p.intermediate_updates)
            skip_all = is_skip and bool(p.skip_updates_all)
            legacy_terminal = bool(p.legacy_terminal)
        else:
            is_skip = IS_SKIP
            choose_k = CHOOSE_K
            one_step = ONE_STEP
            na = NA
            nk = NK
            intermediate = INTERMEDIATE
            skip_all = SKIP_ALL
            legacy_terminal = LEGACY_TERMINAL
        macro = LEARN and (is_skip or not intermediate)  # macro-step returns are learned
        keep = macro and is_skip and skip_all  # the macro-step's steps are kept
        q_macro = macro and not intermediate  # Q learns once per macro-step
        steps = LEARN and intermediate  # Q learns every step
        legacy = LEARN and legacy_terminal  # the macro-step outlives the episode's end
        mask = not legacy_terminal
        # The tables and the MDP as flat views: Q[s, a] is q[s * A + a], J[row, k - 1]
        # is j[row * K + k - 1], and (s, a, i) of the MDP is at (s * A + a) * M + i.
        q = Q.reshape(Q.size)
        j = J.reshape(J.size)
        n_sa = mdp.n_outcomes.size
        m = mdp.next_state.shape[2]
        n_out = mdp.n_outcomes.reshape(n_sa)
        cum = mdp.cum_prob.reshape(n_sa * m)
        nxt = mdp.next_state.reshape(n_sa * m)
        rew = mdp.reward.reshape(n_sa * m)
        term_of = mdp.terminal.reshape(n_sa * m)
        stochastic = n_out.max() > 1  # else no step draws, checked once per call
        starts = mdp.start_states
        start_cum = mdp.start_cum
        o_ext, o_tot, o_steps, o_dec, o_outcome, o_obs = out
        buf_s = si
        buf_r = sf
        boot_max = np.empty(buf_r.shape[0])  # scratch of ``_sub_sequence_updates``
        if p.cost_mode == OBSERVATION_COST:
            c_obs = -p.cost  # the observed first step of each macro-step
            c_skip = 0.0
        else:
            c_obs = 0.0
            c_skip = p.cost  # every executed step that was not observed
        max_steps = p.max_steps
        gamma = p.gamma
        alpha = p.alpha
        fixed_k = p.fixed_k
        st = (rng[0], rng[1], rng[2], rng[3])  # the stream, as a local (see ``_draw``)
        n_rec = 0
        for e in range(epsilons.shape[0]):
            eps = epsilons[e]
            record = False
            if not LEARN:
                record = e < n_recorded
            count = e < n_visited
            s = starts[0]
            if starts.shape[0] > 1:
                u, st = _draw(st)
                s = starts[_sample(start_cum, 0, u)]
            if count:
                visits[uint64(s)] += 1
            t = 0
            ext = 0.0
            tot = 0.0
            decisions = 0
            outcome = TRUNCATED
            while t < max_steps and outcome == TRUNCATED:
                if LEARN:
                    u, st = _draw(st)
                    u_pick, st = _draw(st)
                    a = _choose(q, s * na, na, u, u_pick, eps, tie)
                else:
                    u_pick, st = _draw(st)
                    a = _choose(q, s * na, na, 1.0, u_pick, 0.0, tie)
                if one_step:
                    k = 1
                else:
                    k = fixed_k
                if choose_k:
                    row = (s * na + a) * nk
                    if LEARN:
                        u, st = _draw(st)
                        u_pick, st = _draw(st)
                        k = _choose(j, row, nk, u, u_pick, eps, tie) + 1
                    elif last_k:
                        k = _last_max(j, row, nk) + 1
                    else:
                        u_pick, st = _draw(st)
                        k = _choose(j, row, nk, 1.0, u_pick, 0.0, tie) + 1
                decisions += 1
                s0 = s
                n = 0
                done = False
                disc = 1.0
                g = 0.0
                g_q = 0.0  # what an observed-only update of Q learns (extrinsic, or total)
                r = 0.0
                term = CONTINUE
                while n < k and (t < max_steps or done):
                    if legacy and done:
                        # legacy_terminal_updates: the episode has ended, but the rest of
                        # the macro-step is still learned from, as the terminal state
                        # looping on itself with the last reward repeated (not a real
                        # step: not counted).
                        s1 = s
                        r_int = c_skip
                    else:
                        sa = s * na + a
                        i = sa * m
                        if stochastic and n_out[uint64(sa)] > 1:
                            u, st = _draw(st)
                            i += _sample(cum, i, u)
                        s1 = nxt[uint64(i)]
                        r = rew[uint64(i)]
                        term = term_of[uint64(i)]
                        r_int = c_skip if n > 0 else c_obs
                        ext += r
                        tot += r + r_int
                        t += 1
                        if count:
                            visits[uint64(s1)] += 1
                    r_q = r + r_int if cost_in_q else r
                    if macro:
                        if keep:
                            buf_s[uint64(n)] = s
                            buf_r[uint64(n)] = r
                        g += disc * (r + r_int)
                        g_q += disc * r_q
                        disc *= gamma
                    if steps:
                        if mask and term != CONTINUE:
                            target = r_q
                        else:
                            target = r_q + gamma * _row_max(q, s1 * na, na)
                        at = uint64(s * na + a)
                        q[at] = _stored(q[at] + alpha * (target - q[at]), single)
                    n += 1
                    s = s1
                    if term != CONTINUE and not done:
                        done = True
                        outcome = term
                        if not legacy:
                            break
                if record:
                    records[n_rec, 0] = e
                    records[n_rec, 1] = s0
                    records[n_rec, 2] = a
                    records[n_rec, 3] = k
                    records[n_rec, 4] = n
                    n_rec += 1
                if macro:
                    if keep:
                        buf_s[uint64(n)] = s
                    masked = mask and done
                    # Both bootstraps are read before either table is updated.
                    boot_q = 0.0
                    boot_j = 0.0
                    if not masked:
                        best_q = _row_max(q, s * na, na)
                        boot_q = disc * best_q
                        boot_j = boot_q
                        if is_skip and boot != BOOT_Q:
                            boot_j = disc * _skip_value(boot, tie, q, j, s, best_q, na, nk)
                    if q_macro:
                        at = uint64(s0 * na + a)
                        q[at] = _stored(q[at] + alpha * (g_q + boot_q - q[at]), single)
                    if is_skip:
                        at = uint64((s0 * na + a) * nk + k - 1)
                        j[at] = _stored(j[at] + alpha * (g + boot_j - j[at]), single)
                        if keep:
                            _sub_sequence_updates(
                                boot, tie, gamma, alpha, q, j, a, n, k, masked, buf_s, buf_r,
                                boot_max, c_obs, c_skip, na, nk, single,
                            )  # fmt: skip
            o_ext[e] = ext
            o_tot[e] = tot
            o_steps[e] = t
            o_dec[e] = decisions
            o_outcome[e] = outcome
            o_obs[e] = decisions
        rng[0], rng[1], rng[2], rng[3] = st
        return n_rec

    return impl


def _amrl_episodes(
    mdp, p, Q, J, si, sf, epsilons, rng, out, records, n_recorded, visits, n_visited, settings
):
    """AMRL-Q episodes (Bellinger et al., 2021); the contract of ``_skip_episodes``, and
    ``docs/amrl.md``.

    At every step the agent picks an augmented action c = 2a + m from ``Q[b]`` (S, 2A),
    where ``b`` is the state it believes it is in: control action ``a`` is executed and,
    with m = 1, it pays ``obs_cost`` to measure the next state. Without a measurement it
    moves its belief to the model's prediction ``si[b * A + a]`` (the most frequent next
    state counted in ``J`` (S * A, S), kept in step with J), or stays if there is none.
    The reward and the end of the episode are always observed. Records are (episode,
    believed state, control action, 1, 1); ``visits`` counts the TRUE states.
    Compiled per ``settings`` (an ``AmrlSettings`` tuple of constants).
    """
    raise NotImplementedError("compiled only (numba)")


@overload(_amrl_episodes, prefer_literal=True)
def _amrl_episodes_impl(
    mdp, p, Q, J, si, sf, epsilons, rng, out, records, n_recorded, visits, n_visited, settings
):
    f = _constants(settings, AmrlSettings)
    if f is None:
        return None
    LEARN = f.learn
    NA = f.n_actions
    NC = 2 * NA  # the augmented actions
    TIE = f.tie_random

    def impl(
        mdp, p, Q, J, si, sf, epsilons, rng, out, records, n_recorded, visits, n_visited, settings
    ):
        tie = p.tie_random if TIE == RUNTIME else TIE
        q = Q.reshape(Q.size)
        counts = J.reshape(J.size)
        n_states = J.shape[1]
        n_sa = mdp.n_outcomes.size
        m = mdp.next_state.shape[2]
        n_out = mdp.n_outcomes.reshape(n_sa)
        cum = mdp.cum_prob.reshape(n_sa * m)
        nxt = mdp.next_state.reshape(n_sa * m)
        rew = mdp.reward.reshape(n_sa * m)
        term_of = mdp.terminal.reshape(n_sa * m)
        stochastic = n_out.max() > 1
        starts = mdp.start_states
        start_cum = mdp.start_cum
        o_ext, o_tot, o_steps, o_dec, o_outcome, o_obs = out
        pred = si
        obs_cost = p.obs_cost
        gamma = p.gamma
        alpha = p.alpha
        max_steps = p.max_steps
        st = (rng[0], rng[1], rng[2], rng[3])
        n_rec = 0
        for e in range(epsilons.shape[0]):
            eps = epsilons[e]
            record = False
            if not LEARN:
                record = e < n_recorded
            count = e < n_visited
            s = starts[0]  # the true state
            if starts.shape[0] > 1:
                u, st = _draw(st)
                s = starts[_sample(start_cum, 0, u)]
            if count:
                visits[uint64(s)] += 1
            b = s  # the believed state: the start is observed for free
            known = True  # b is the true state (it was measured, or it is the start)
            t = 0
            ext = 0.0
            observations = 0
            outcome = TRUNCATED
            while t < max_steps and outcome == TRUNCATED:
                if LEARN:
                    u, st = _draw(st)
                    u_pick, st = _draw(st)
                    c = _choose(q, b * NC, NC, u, u_pick, eps, tie)
                else:
                    u_pick, st = _draw(st)
                    c = _choose(q, b * NC, NC, 1.0, u_pick, 0.0, tie)
                a = c >> 1
                measure = (c & 1) == 1
                sa = s * NA + a
                i = sa * m
                if stochastic and n_out[uint64(sa)] > 1:
                    u, st = _draw(st)
                    i += _sample(cum, i, u)
                s1 = nxt[uint64(i)]
                r = rew[uint64(i)]
                term = term_of[uint64(i)]
                ext += r
                t += 1
                if count:
                    visits[uint64(s1)] += 1
                if record:
                    records[n_rec, 0] = e
                    records[n_rec, 1] = b
                    records[n_rec, 2] = a
                    records[n_rec, 3] = 1
                    records[n_rec, 4] = 1
                    n_rec += 1
                row = b * NA + a
                if measure:
                    observations += 1
                    b1 = s1
                    if LEARN and known:
                        _count(counts, pred, row, s1, n_states)
                    known = True
                else:
                    b1 = pred[uint64(row)]
                    if b1 < 0:
                        b1 = b  # nothing seen yet for (b, a): assume the agent did not move
                    known = False
                if LEARN:
                    target = r - obs_cost if measure else r
                    if term == CONTINUE:
                        target += gamma * _row_max(q, b1 * NC, NC)
                    at = uint64(b * NC + c)
                    q[at] += alpha * (target - q[at])
                s = s1
                b = b1
                if term != CONTINUE:
                    outcome = term
            o_ext[e] = ext
            o_tot[e] = ext - obs_cost * observations
            o_steps[e] = t
            o_dec[e] = t
            o_outcome[e] = outcome
            o_obs[e] = observations
        rng[0], rng[1], rng[2], rng[3] = st
        return n_rec

    return impl


# --- the drivers -----------------------------------------------------------------------

#: What a driver call does.
TRAIN, EVALUATE = 0, 1

# fmt: off
# (the calls below pass their arguments in the order of the signatures, packed)


#: This module's source as imported: part of each driver's cache key. Numba stamps a
#: cache with the source file's time when the function is made, which for a driver is on
#: first use: without this, a process that imported an older version of this file and
#: made a driver after it changed would leave its code where newer processes load it.
_SOURCE = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]


def _make_driver(family, learn, greedy):
    """The driver of one (family, training settings, greedy settings): ``train`` and
    ``evaluate`` in one compiled function, so that the greedy loop both use is compiled
    into one library (and machine code) per agent, not two. Numba compiles it on its
    first call, or loads it from its cache: files named for the settings (``driver_`` and
    their digest), an entry keyed by the closure's cells (the settings, ``_SOURCE`` and
    the loop, a module function, pickled by name)."""
    episodes = _amrl_episodes if family == AMRL_FAMILY else _skip_episodes
    amrl = family == AMRL_FAMILY
    source = _SOURCE

    def driver(
        mode, mdp, p, Q, J, si, sf, eps, train_rng, eval_rng, eval_every, eval_episodes, out,
        eval_out, visits, records, n_recorded,
    ):
        _ = source  # (in the closure, so in the cache key)
        if amrl:
            _predictions(J, si)
        if mode == EVALUATE:
            return episodes(
                mdp, p, Q, J, si, sf, eps, eval_rng, out, records, n_recorded, visits,
                n_recorded, greedy,
            )
        no_visits = visits[:0]
        none = no_visits.shape[0]  # 0 at run time: the same greedy loop as evaluate's
        greedy_eps = np.zeros(eval_episodes)
        o_ext, o_tot, o_steps, o_dec, o_outcome, o_obs = out
        e_ext, e_tot, e_steps, e_dec, e_outcome, e_obs = eval_out
        n_episodes = eps.shape[0]
        start = 0
        point = 0
        while start < n_episodes:
            stop = n_episodes if eval_every <= 0 else min(n_episodes, start + eval_every)
            batch = (
                o_ext[start:stop], o_tot[start:stop], o_steps[start:stop],
                o_dec[start:stop], o_outcome[start:stop], o_obs[start:stop],
            )
            episodes(
                mdp, p, Q, J, si, sf, eps[start:stop], train_rng, batch, records, none, visits,
                stop - start, learn,
            )
            if eval_every > 0:
                row = (
                    e_ext[point], e_tot[point], e_steps[point],
                    e_dec[point], e_outcome[point], e_obs[point],
                )
                episodes(
                    mdp, p, Q, J, si, sf, greedy_eps, eval_rng, row, records, none, no_visits,
                    none, greedy,
                )
                point += 1
            start = stop
        return 0

    tag = hashlib.sha256(repr((family, learn, greedy)).encode()).hexdigest()[:12]
    driver.__qualname__ = f"driver_{tag}"  # numba names the cache files by it
    return njit(cache=True, nogil=True)(driver)


_DRIVERS: dict = {}
_LOCK = threading.Lock()


def driver_for(p, n_q: int, n_j: int):
    """The driver of an agent ``p`` whose tables Q and J have ``n_q`` and ``n_j``
    columns (one per static settings, made on first use)."""
    key = static_settings(p, n_q, n_j)
    with _LOCK:
        driver = _DRIVERS.get(key)
        if driver is None:
            driver = _DRIVERS[key] = _make_driver(*key)
    return driver


def is_compiled_on_disk(p, n_q: int, n_j: int) -> bool:
    """Whether numba's cache holds a compiled driver of these settings (its index file
    exists), so that a process loads it rather than compiling it: what a first run is
    told it waits for."""
    return on_disk(driver_for(p, n_q, n_j))


def on_disk(dispatcher) -> bool:
    """Whether numba's cache has an index file for the compiled ``dispatcher`` (False
    when numba keeps no cache for it, or this numba lays its cache out otherwise)."""
    cache = getattr(dispatcher, "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return bool(index) and Path(index).exists()


def train(
    mdp, p, Q, J, si, sf, epsilons, train_rng, eval_rng, eval_every, eval_episodes, out,
    eval_out, visits,
):
    """Train for ``len(epsilons)`` episodes, evaluating greedily every ``eval_every``.

    ``out``: six (E,) arrays (extrinsic return, total return, steps, decisions, outcome,
    observations) of the training episodes. ``eval_out``: six (P, eval_episodes) arrays
    of the same metrics at each evaluation point, where the points are after every
    ``eval_every``-th episode and after the last one. Training draws only from
    ``train_rng`` and evaluation only from ``eval_rng`` ((4,) uint64 SFC64 states), so
    evaluation never changes what is learned. ``visits`` (S,) int64 counts every state
    occupied in training (the starts and after every step). Episodes run in batches
    between evaluation points, so per-episode bookkeeping is a few array writes.
    """
    no_records = np.zeros((0, 5), dtype=np.int64)
    driver_for(p, Q.shape[1], J.shape[1])(
        TRAIN, mdp, p, Q, J, si, sf, epsilons, train_rng, eval_rng, eval_every, eval_episodes,
        out, eval_out, visits, no_records, 0,
    )


def evaluate(mdp, p, Q, J, si, sf, rng, n_episodes, n_recorded, out, records, visits):
    """``n_episodes`` greedy episodes; the first ``n_recorded`` are recorded.

    ``out`` is a tuple of six (n_episodes,) arrays: extrinsic return, total return,
    steps, decisions, outcome, observations. Returns the number of decision records
    written to ``records`` (R, 5); the first ``n_recorded`` episodes also count the
    states they occupy in ``visits`` (S,).
    """
    no_points = tuple(np.zeros((0, 0), dtype=a.dtype) for a in out)  # train's eval_out
    return driver_for(p, Q.shape[1], J.shape[1])(
        EVALUATE, mdp, p, Q, J, si, sf, np.zeros(n_episodes), rng, rng, 0, 0, out, no_points,
        visits, records, n_recorded,
    )


# fmt: on
