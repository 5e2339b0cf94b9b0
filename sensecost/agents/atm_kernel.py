"""The numba kernel of ``atm``, Act-Then-Measure (Dyna-ATMQ; Krale, Simao and Jansen,
ICAPS 2023, arXiv 2303.08271); its pure-Python twin is ``atm_reference.py`` and the
algorithm, with every choice made here, is described in ``docs/acno.md``.

The two drivers, ``train`` and ``evaluate``, have the contract of ``kernels.train`` and
``kernels.evaluate`` (same arguments, same six metrics), so ``agents.run`` calls them in
their place for this kind.

Tables: ``Q`` (S, A), the value of each (state, action) as if the state were known; the
model ``M`` (S * A, S + 3): per (state, action) row the counts of each measured next
state (columns 0..S-1), of steps that ended the episode (column ``S``), of all counted
steps (``S + 1``) and the sum of their rewards (``S + 2``). Scratch ``sf`` (3 S + A,):
the belief, the predicted next belief, ``V[s] = max_a Q[s, a]`` (kept in step with Q)
and the belief-weighted Q of the current belief. Scratch ``si`` (S * A * (S + 1),): the
model's index, per row ``r`` at ``r * (S + 1)`` the number of next states counted so far
and then those states in increasing order (rebuilt from M when a driver starts, kept in
step with M): the model's sums run over them alone, in the order a pass over every
state would take, so they give the same bits at a fraction of the cost.

One step (``b`` the belief, a distribution over states; ``j`` steps since the last
measurement; the start is observed, for free):

1. ``qb[a] = sum_s b(s) Q[s, a]``; the control action is epsilon-greedy over qb (the ATM
   heuristic: act as if the state will be known after this step).
2. ``b'`` = the model's prediction of the next state from ``b`` and ``a``, given that the
   episode goes on; a row without data predicts "did not move".
3. Measure the next state if the action was exploratory (learning only), or ``j + 1 =
   k_max``, or ``b`` is one surely known state whose pair was tried fewer than
   ``model_visits`` times, or the measuring value ``sum_s' b'(s') V(s') - max_a sum_s'
   b'(s') Q[s', a]`` (what acting on the true next state gains over acting on b')
   exceeds ``obs_cost``.
4. The true environment steps; the reward and the end of the episode are always seen.
5. Learning: the model counts the step if ``b`` was one state and the step was measured
   or ended the episode; every state of ``b`` updates ``Q[s, a] += alpha b(s) (r + gamma
   sum_s' b1(s') V(s') - Q[s, a])`` (no bootstrap at a terminal step), ``b1`` the next
   belief (the measured state, or b'); then ``planning_steps`` Dyna updates, each of a
   (state, action) pair drawn uniformly, towards the model's expected reward plus gamma
   times its expected V of the next state (pairs without data are skipped).

Random draws, in order (the twin follows them): one for the start if there are several
start states; per step, the action's draws (learning: u_explore then u_pick; greedy:
u_pick), one for the environment step if the TRUE (state, action) has several outcomes,
then (learning) one per planning update. Records are (episode, most likely state of the
belief, action, 1, 1); ``visits`` counts the TRUE states.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sensecost.agents.kernels import _random, on_disk
from sensecost.envs.actions import CONTINUE, TRUNCATED


@njit(cache=True, nogil=True, inline="always")
def _pick(qb, u_explore, u_pick, eps, tie_random):
    """Epsilon-greedy index into the row ``qb`` (the semantics of ``kernels._choose``):
    uniform ``int(u_pick * n)`` when ``u_explore < eps``, else the largest entry with
    ties broken by ``u_pick`` (the ``int(u_pick * n_ties)``-th) or by first position."""
    n = qb.shape[0]
    choice = int(u_pick * n)
    if u_explore >= eps:
        best = qb[0]
        choice = 0
        n_best = 1
        for i in range(1, n):
            if qb[i] > best:
                best = qb[i]
                choice = i
                n_best = 1
            elif qb[i] == best:
                n_best += 1
        if n_best > 1 and tie_random:
            pick = int(u_pick * n_best)
            i = choice
            while pick > 0:
                i += 1
                if qb[i] == best:
                    pick -= 1
            choice = i
    return choice


@njit(cache=True, nogil=True, inline="always")
def _sample(cum, u):
    i = 0
    while u >= cum[i]:
        i += 1
    return i


@njit(cache=True, nogil=True)
def _row_values(Q, V):
    """``V[s] = max_a Q[s, a]`` for every state."""
    for s in range(Q.shape[0]):
        best = Q[s, 0]
        for a in range(1, Q.shape[1]):
            if Q[s, a] > best:
                best = Q[s, a]
        V[s] = best


@njit(cache=True, nogil=True, inline="always")
def _set_value(Q, V, s):
    best = Q[s, 0]
    for a in range(1, Q.shape[1]):
        if Q[s, a] > best:
            best = Q[s, a]
    V[s] = best


@njit(cache=True, nogil=True, inline="always")
def _belief_q(Q, b, qb):
    """``qb[a] = sum_s b(s) Q[s, a]``, over the states of b in increasing order."""
    n_actions = Q.shape[1]
    for a in range(n_actions):
        qb[a] = 0.0
    for s in range(b.shape[0]):
        w = b[s]
        if w > 0.0:
            for a in range(n_actions):
                qb[a] += w * Q[s, a]


@njit(cache=True, nogil=True)
def _index(M, si):
    """Build the model's index ``si`` (see the module docstring) from the counts M."""
    n_states = M.shape[1] - 3
    width = n_states + 1
    for row in range(M.shape[0]):
        base = row * width
        n = 0
        for s1 in range(n_states):
            if M[row, s1] > 0.0:
                si[base + 1 + n] = s1
                n += 1
        si[base] = n


@njit(cache=True, nogil=True, inline="always")
def _indexed(si, row, s1, n_states):
    """Add next state ``s1``, counted for the first time in ``row``, to the index."""
    base = row * (n_states + 1)
    n = si[base]
    i = n
    while i > 0 and si[base + i] > s1:  # shift the larger ones up: the list stays sorted
        si[base + 1 + i] = si[base + i]
        i -= 1
    si[base + 1 + i] = s1
    si[base] = n + 1


@njit(cache=True, nogil=True)
def _predict(M, si, b, a, n_actions, out):
    """The next belief after ``a`` from ``b``, given that the episode goes on, into
    ``out``: ``sum_s b(s) M[s, a, s'] / n(s, a)``, normalised; a row without data keeps
    its mass where it is. If every row says the episode ends, ``out`` is ``b``."""
    n_states = b.shape[0]
    width = n_states + 1
    for s1 in range(n_states):
        out[s1] = 0.0
    for s in range(n_states):
        w = b[s]
        if w > 0.0:
            row = s * n_actions + a
            n = M[row, n_states + 1]
            if n == 0.0:
                out[s] += w
            else:
                base = row * width
                for i in range(si[base]):
                    s1 = si[base + 1 + i]
                    out[s1] += w * (M[row, s1] / n)
    total = 0.0
    for s1 in range(n_states):
        total += out[s1]
    if total > 0.0:
        for s1 in range(n_states):
            out[s1] = out[s1] / total
    else:
        for s1 in range(n_states):
            out[s1] = b[s1]


@njit(cache=True, nogil=True)
def _measuring_value(Q, V, b, qb):
    """``sum_s b(s) V(s) - max_a sum_s b(s) Q[s, a]``: what knowing the state drawn from
    ``b`` gains over acting on ``b`` (0 for a single state); ``qb`` is scratch."""
    _belief_q(Q, b, qb)
    known = 0.0
    for s in range(b.shape[0]):
        if b[s] > 0.0:
            known += b[s] * V[s]
    best = qb[0]
    for a in range(1, qb.shape[0]):
        if qb[a] > best:
            best = qb[a]
    return known - best


@njit(cache=True, nogil=True)
def _plan(p, Q, M, si, V, rng):
    """``p.planning_steps`` Dyna updates from the model (one draw each)."""
    n_states, n_actions = Q.shape
    n_pairs = n_states * n_actions
    width = n_states + 1
    for _ in range(p.planning_steps):
        row = int(_random(rng) * n_pairs)
        n = M[row, n_states + 1]
        if n > 0.0:
            expected = 0.0
            base = row * width
            for i in range(si[base]):
                s1 = si[base + 1 + i]
                expected += M[row, s1] * V[s1]
            s = row // n_actions
            a = row - s * n_actions
            target = M[row, n_states + 2] / n + p.gamma * (expected / n)
            Q[s, a] += p.alpha * (target - Q[s, a])
            _set_value(Q, V, s)


@njit(cache=True, nogil=True)
def _episodes(
    mdp, p, Q, M, si, sf, epsilons, learn, rng, out, records, n_recorded, visits, n_visited
):
    """Run ``len(epsilons)`` ATM episodes (see the module docstring); the arguments are
    those of ``kernels._episodes``. Returns the records written."""
    n_states, n_actions = Q.shape
    b = sf[0:n_states]
    b2 = sf[n_states : 2 * n_states]
    V = sf[2 * n_states : 3 * n_states]
    qb = sf[3 * n_states : 3 * n_states + n_actions]
    n_col = n_states + 1
    starts = mdp.start_states
    o_ext, o_tot, o_steps, o_dec, o_outcome, o_obs = out
    n_rec = 0
    for e in range(epsilons.shape[0]):
        eps = epsilons[e]
        record = e < n_recorded
        count = e < n_visited
        s = starts[0]  # the true state
        if starts.shape[0] > 1:
            s = starts[_sample(mdp.start_cum, _random(rng))]
        if count:
            visits[s] += 1
        for i in range(n_states):
            b[i] = 0.0
        b[s] = 1.0
        point = s  # the one state of b, or -1 if b has several
        j = 0  # steps since the last measurement
        t = 0
        ext = 0.0
        observations = 0
        outcome = TRUNCATED
        while t < p.max_steps and outcome == TRUNCATED:
            _belief_q(Q, b, qb)
            explored = False
            if learn:
                u = _random(rng)
                a = _pick(qb, u, _random(rng), eps, p.tie_random)
                explored = u < eps
            else:
                a = _pick(qb, 1.0, _random(rng), 0.0, p.tie_random)
            _predict(M, si, b, a, n_actions, b2)
            measure = explored or j + 1 >= p.k_max
            if not measure and point >= 0:
                measure = M[point * n_actions + a, n_col] < p.model_visits
            if not measure:
                measure = _measuring_value(Q, V, b2, qb) > p.obs_cost
            i = 0
            if mdp.n_outcomes[s, a] > 1:
                i = _sample(mdp.cum_prob[s, a], _random(rng))
            s1 = mdp.next_state[s, a, i]
            r = mdp.reward[s, a, i]
            term = mdp.terminal[s, a, i]
            ext += r
            t += 1
            if count:
                visits[s1] += 1
            if record:
                likely = 0
                for k in range(1, n_states):
                    if b[k] > b[likely]:
                        likely = k
                records[n_rec, 0] = e
                records[n_rec, 1] = likely
                records[n_rec, 2] = a
                records[n_rec, 3] = 1
                records[n_rec, 4] = 1
                n_rec += 1
            if measure:
                observations += 1
            if learn:
                if point >= 0 and (measure or term != CONTINUE):
                    row = point * n_actions + a
                    if term == CONTINUE and M[row, s1] == 0.0:
                        _indexed(si, row, s1, n_states)
                    M[row, s1 if term == CONTINUE else n_states] += 1.0
                    M[row, n_col] += 1.0
                    M[row, n_states + 2] += r
                target = r
                if term == CONTINUE:
                    if measure:
                        target += p.gamma * V[s1]
                    else:
                        boot = 0.0
                        for k in range(n_states):
                            if b2[k] > 0.0:
                                boot += b2[k] * V[k]
                        target += p.gamma * boot
                for k in range(n_states):
                    w = b[k]
                    if w > 0.0:
                        Q[k, a] += p.alpha * w * (target - Q[k, a])
                        _set_value(Q, V, k)
                _plan(p, Q, M, si, V, rng)
            if measure:
                for k in range(n_states):
                    b[k] = 0.0
                b[s1] = 1.0
                point = s1
                j = 0
            else:
                point = -1
                n_support = 0
                for k in range(n_states):
                    b[k] = b2[k]
                    if b2[k] > 0.0:
                        n_support += 1
                        point = k
                if n_support != 1:
                    point = -1
                j += 1
            s = s1
            if term != CONTINUE:
                outcome = term
        o_ext[e] = ext
        o_tot[e] = ext - p.obs_cost * observations
        o_steps[e] = t
        o_dec[e] = t
        o_outcome[e] = outcome
        o_obs[e] = observations
    return n_rec


@njit(cache=True, nogil=True)
def evaluate(mdp, p, Q, M, si, sf, rng, n_episodes, n_recorded, out, records, visits):
    """``n_episodes`` greedy episodes (the contract of ``kernels.evaluate``)."""
    n_states = Q.shape[0]
    _row_values(Q, sf[2 * n_states : 3 * n_states])
    _index(M, si)
    greedy = np.zeros(n_episodes)
    return _episodes(
        mdp, p, Q, M, si, sf, greedy, False, rng, out, records, n_recorded, visits, n_recorded
    )


@njit(cache=True, nogil=True)
def train(
    mdp,
    p,
    Q,
    M,
    si,
    sf,
    epsilons,
    train_rng,
    eval_rng,
    eval_every,
    eval_episodes,
    out,
    eval_out,
    visits,
):
    """Train for ``len(epsilons)`` episodes, evaluating greedily every ``eval_every`` (the
    contract of ``kernels.train``)."""
    n_episodes = epsilons.shape[0]
    n_states = Q.shape[0]
    _row_values(Q, sf[2 * n_states : 3 * n_states])
    _index(M, si)
    no_records = np.zeros((0, 5), dtype=np.int64)
    no_visits = np.zeros(0, dtype=np.int64)
    greedy = np.zeros(eval_episodes)
    o_ext, o_tot, o_steps, o_dec, o_outcome, o_obs = out
    e_ext, e_tot, e_steps, e_dec, e_outcome, e_obs = eval_out
    start = 0
    point = 0
    while start < n_episodes:
        stop = n_episodes if eval_every <= 0 else min(n_episodes, start + eval_every)
        batch = (
            o_ext[start:stop],
            o_tot[start:stop],
            o_steps[start:stop],
            o_dec[start:stop],
            o_outcome[start:stop],
            o_obs[start:stop],
        )
        _episodes(
            mdp,
            p,
            Q,
            M,
            si,
            sf,
            epsilons[start:stop],
            True,
            train_rng,
            batch,
            no_records,
            0,
            visits,
            stop - start,
        )
        if eval_every > 0:
            row = (
                e_ext[point],
                e_tot[point],
                e_steps[point],
                e_dec[point],
                e_outcome[point],
                e_obs[point],
            )
            _episodes(
                mdp, p, Q, M, si, sf, greedy, False, eval_rng, row, no_records, 0, no_visits, 0
            )
            point += 1
        start = stop


def is_compiled_on_disk() -> bool:
    """Whether numba's cache holds ``train`` and ``evaluate`` compiled."""
    return on_disk(train) and on_disk(evaluate)
