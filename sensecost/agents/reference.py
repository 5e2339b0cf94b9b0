"""A slow, plainly written pure-Python twin of ``kernels.py``.

It exists to be read and to be compared with: given Generators in the same state as the
kernel's streams it must produce identical outputs, float for float, which the tests
check for every agent kind and option. It uses Python lists (numpy scalar indexing in a
Python loop is much slower), draws with ``numpy.random.Generator.random()`` on SFC64 (the
stream the kernel re-implements) and in exactly the order documented in ``kernels.py``.
"""

from __future__ import annotations

import numpy as np

from sensecost.agents.params import (
    AMRL,
    BOOT_J_MAX,
    BOOT_Q,
    OBSERVATION_COST,
    SKIP,
    KernelParams,
)
from sensecost.envs.actions import CONTINUE, TRUNCATED


class ListMDP:
    """The kernel arrays of an MDP as nested Python lists."""

    def __init__(self, kmdp):
        self.cum_prob = kmdp.cum_prob.tolist()
        self.n_outcomes = kmdp.n_outcomes.tolist()
        self.next_state = kmdp.next_state.tolist()
        self.reward = kmdp.reward.tolist()
        self.terminal = kmdp.terminal.tolist()
        self.start_states = kmdp.start_states.tolist()
        self.start_cum = kmdp.start_cum.tolist()


def stored(p: KernelParams, value: float) -> float:
    """``value`` as a table stores it: rounded to float32 with ``p.single_precision``."""
    return float(np.float32(value)) if p.single_precision else value


def choose(row: list[float], u_explore: float, u_pick: float, eps: float, tie_random: bool):
    """Epsilon-greedy index from two uniforms (see ``kernels._choose``)."""
    if u_explore < eps:
        return int(u_pick * len(row))
    best = max(row)
    ties = [i for i, v in enumerate(row) if v == best]
    if len(ties) == 1 or not tie_random:
        return ties[0]
    return ties[int(u_pick * len(ties))]


def pick(row: list[float], eps: float | None, tie_random: bool, rng) -> int:
    """Learning (``eps`` a float) draws two uniforms; greedy (``eps`` None) draws one."""
    if eps is None:
        return choose(row, 1.0, rng.random(), 0.0, tie_random)
    u_explore = rng.random()
    u_pick = rng.random()
    return choose(row, u_explore, u_pick, eps, tie_random)


def start_state(mdp: ListMDP, rng) -> int:
    if len(mdp.start_states) == 1:
        return mdp.start_states[0]
    u = rng.random()
    i = 0
    while u >= mdp.start_cum[i]:
        i += 1
    return mdp.start_states[i]


def env_step(mdp: ListMDP, s: int, a: int, rng) -> tuple[int, float, int]:
    i = 0
    if mdp.n_outcomes[s][a] > 1:
        u = rng.random()
        while u >= mdp.cum_prob[s][a][i]:
            i += 1
    return mdp.next_state[s][a][i], mdp.reward[s][a][i], mdp.terminal[s][a][i]


def intrinsic_rewards(p: KernelParams) -> tuple[float, float]:
    """(r_int of an observed step, r_int of an unobserved step) under ``p.cost_mode``."""
    if p.cost_mode == OBSERVATION_COST:
        return -p.cost, 0.0
    return 0.0, p.cost


def skip_value(p: KernelParams, Q, J, s: int) -> float:
    """What J's target bootstraps from at ``s`` (see ``kernels._skip_value``)."""
    n_actions = len(Q[0])
    if p.skip_bootstrap == BOOT_Q:
        return max(Q[s])
    values = [max(J[s * n_actions + a]) for a in range(n_actions)]
    if p.skip_bootstrap == BOOT_J_MAX:
        return max(values)
    greedy = [a for a in range(n_actions) if Q[s][a] == max(Q[s])]
    if not p.tie_random:
        return values[greedy[0]]
    return sum(values[a] for a in greedy) / len(greedy)


def choose_k(p: KernelParams, J, s: int, a: int, n_actions: int, eps, rng) -> int:
    """The repetition count; ``eps`` None means greedy."""
    if p.kind != SKIP:
        return p.fixed_k
    if p.k_max == 1:
        return 1
    row = J[s * n_actions + a]
    if eps is None and p.k_ties_largest:
        return max(i for i, v in enumerate(row) if v == max(row)) + 1
    return pick(row, eps, p.tie_random, rng) + 1


def skip_train_episode(mdp: ListMDP, p: KernelParams, Q, J, eps: float, rng):
    """One learning episode of the skip family, updating the list tables Q and J.
    Returns (six metrics, [], the states occupied)."""
    n_actions = len(Q[0])
    c_obs, c_skip = intrinsic_rewards(p)
    s = start_state(mdp, rng)
    visited = [s]
    t, ext, tot, decisions, outcome = 0, 0.0, 0.0, 0, TRUNCATED
    while t < p.max_steps and outcome == TRUNCATED:
        a = pick(Q[s], eps, p.tie_random, rng)
        k = choose_k(p, J, s, a, n_actions, eps, rng)
        decisions += 1
        s0 = s
        states, rewards = [], []  # s_j and r_j of the executed steps
        done = False
        disc, g, g_q = 1.0, 0.0, 0.0
        while len(rewards) < k and t < p.max_steps:
            s1, r, term = env_step(mdp, s, a, rng)
            r_int = c_skip if rewards else c_obs
            ext += r
            tot += r + r_int
            t += 1
            visited.append(s1)
            steps = [(s, r, r_int, s1, term)]
            if term != CONTINUE:
                done = True
                outcome = term
                if p.legacy_terminal:
                    # the rest of the macro-step: the terminal state looping on itself
                    # with the last reward repeated, learned from but not counted
                    steps += [(s1, r, c_skip, s1, term)] * (k - len(rewards) - 1)
            for s_j, r_j, r_int_j, s_next, term_j in steps:
                r_q = r_j + r_int_j if p.cost_in_q else r_j
                states.append(s_j)
                rewards.append(r_j)
                g += disc * (r_j + r_int_j)
                g_q += disc * r_q
                disc *= p.gamma
                if p.intermediate_updates:
                    if term_j != CONTINUE and not p.legacy_terminal:
                        target = r_q
                    else:
                        target = r_q + p.gamma * max(Q[s_next])
                    Q[s_j][a] = stored(p, Q[s_j][a] + p.alpha * (target - Q[s_j][a]))
            s = s1
            if done:
                break
        states.append(s)
        n = len(rewards)
        masked = done and not p.legacy_terminal
        boot_q = 0.0 if masked else disc * max(Q[s])
        boot_j = 0.0 if masked or p.kind != SKIP else disc * skip_value(p, Q, J, s)
        if not p.intermediate_updates:
            Q[s0][a] = stored(p, Q[s0][a] + p.alpha * (g_q + boot_q - Q[s0][a]))
        if p.kind == SKIP:
            row = J[s0 * n_actions + a]
            row[k - 1] = stored(p, row[k - 1] + p.alpha * (g + boot_j - row[k - 1]))
            if p.skip_updates_all:
                for i in range(n):
                    sub, sub_disc = 0.0, 1.0
                    for last in range(i, n):
                        sub += sub_disc * (rewards[last] + (c_skip if last > i else c_obs))
                        sub_disc *= p.gamma
                        if i == 0 and last == k - 1:
                            continue  # the chosen macro-step, already updated
                        if masked and last == n - 1:
                            target = sub
                        else:
                            target = sub + sub_disc * skip_value(p, Q, J, states[last + 1])
                        row = J[states[i] * n_actions + a]
                        row[last - i] = stored(
                            p, row[last - i] + p.alpha * (target - row[last - i])
                        )
    return (ext, tot, t, decisions, outcome, decisions), [], visited


def skip_greedy_episode(mdp: ListMDP, p: KernelParams, Q, J, rng):
    """One greedy episode of the skip family: the six metrics, the decisions as
    (state, action, k, steps executed), and the states occupied."""
    n_actions = len(Q[0])
    c_obs, c_skip = intrinsic_rewards(p)
    s = start_state(mdp, rng)
    visited = [s]
    made = []
    t, ext, tot, decisions, outcome = 0, 0.0, 0.0, 0, TRUNCATED
    while t < p.max_steps and outcome == TRUNCATED:
        a = pick(Q[s], None, p.tie_random, rng)
        k = choose_k(p, J, s, a, n_actions, None, rng)
        decisions += 1
        s0, n = s, 0
        while n < k and t < p.max_steps:
            s1, r, term = env_step(mdp, s, a, rng)
            ext += r
            tot += r + (c_skip if n > 0 else c_obs)
            n += 1
            t += 1
            s = s1
            visited.append(s)
            if term != CONTINUE:
                outcome = term
                break
        made.append((s0, a, k, n))
    return (ext, tot, t, decisions, outcome, decisions), made, visited


def amrl_predict(counts: list[float], believed: int) -> int:
    """The most frequent next state in ``counts`` (lowest on ties); ``believed`` if none."""
    best = max(counts)
    if best == 0.0:
        return believed
    return counts.index(best)


def amrl_episode(mdp: ListMDP, p: KernelParams, Q, J, eps, rng):
    """One AMRL episode on list tables Q (S, 2A) and J (S * A, S); ``eps`` None means
    greedy (no learning). Unlike the kernel, the model's prediction is found by scanning
    the row of counts every time. Returns the six metrics, the decisions made as
    (believed state, control action, 1, 1) and the true states occupied."""
    learn = eps is not None
    n_actions = len(Q[0]) // 2
    s = start_state(mdp, rng)  # the true state
    b, known = s, True  # the believed state, and whether it is surely the true one
    visited, made = [s], []
    t, ext, observations, outcome = 0, 0.0, 0, TRUNCATED
    while t < p.max_steps and outcome == TRUNCATED:
        c = pick(Q[b], eps, p.tie_random, rng)
        a, measure = divmod(c, 2)
        s1, r, term = env_step(mdp, s, a, rng)
        ext += r
        t += 1
        visited.append(s1)
        made.append((b, a, 1, 1))
        counts = J[b * n_actions + a]
        if measure:
            observations += 1
            if learn and known:
                counts[s1] += 1.0
            b1, known = s1, True
        else:
            b1, known = amrl_predict(counts, b), False
        if learn:
            target = r - p.obs_cost if measure else r
            if term == CONTINUE:
                target += p.gamma * max(Q[b1])
            Q[b][c] += p.alpha * (target - Q[b][c])
        s, b = s1, b1
        if term != CONTINUE:
            outcome = term
    metrics = (ext, ext - p.obs_cost * observations, t, t, outcome, observations)
    return metrics, made, visited


def episode(mdp: ListMDP, p: KernelParams, Q, J, eps, rng):
    """One episode of any kind; ``eps`` None means greedy. Returns (six metrics,
    decisions as (state, action, k, steps executed), states occupied)."""
    if p.kind == AMRL:
        return amrl_episode(mdp, p, Q, J, eps, rng)
    if eps is None:
        return skip_greedy_episode(mdp, p, Q, J, rng)
    return skip_train_episode(mdp, p, Q, J, eps, rng)


def train(
    kmdp,
    p,
    Q,
    J,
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
    """Same contract as ``kernels.train``, with numpy Generators (SFC64) for the streams;
    Q, J and ``visits`` (numpy) are updated in place, the scratch arrays are not needed."""
    train_with(
        episode, kmdp, p, Q, J, epsilons, train_rng, eval_rng, eval_every, eval_episodes, out,
        eval_out, visits,
    )  # fmt: skip


def evaluate(kmdp, p, Q, J, si, sf, rng, n_episodes, n_recorded, out, records, visits):
    """Same contract as ``kernels.evaluate``."""
    return evaluate_with(episode, kmdp, p, Q, J, rng, n_episodes, n_recorded, out, records, visits)


def train_with(
    run_episode, kmdp, p, Q, J, epsilons, train_rng, eval_rng, eval_every, eval_episodes, out,
    eval_out, visits,
):  # fmt: skip
    """The training driver of every twin: ``run_episode(mdp, p, q, j, eps, rng)`` (eps None:
    greedy) returns (six metrics, decisions made, states visited); Q and J (numpy) are
    updated in place from their list copies."""
    mdp = ListMDP(kmdp)
    q, j = Q.tolist(), J.tolist()
    n_episodes = len(epsilons)
    point = 0
    for e, eps in enumerate(epsilons.tolist()):
        metrics, _, visited = run_episode(mdp, p, q, j, eps, train_rng)
        for arr, value in zip(out, metrics, strict=True):
            arr[e] = value
        for s in visited:
            visits[s] += 1
        if eval_every > 0 and ((e + 1) % eval_every == 0 or e + 1 == n_episodes):
            for i in range(eval_episodes):
                metrics, _, _ = run_episode(mdp, p, q, j, None, eval_rng)
                for arr, value in zip(eval_out, metrics, strict=True):
                    arr[point, i] = value
            point += 1
    Q[:] = np.asarray(q)
    J[:] = np.asarray(j)


def evaluate_with(run_episode, kmdp, p, Q, J, rng, n_episodes, n_recorded, out, records, visits):
    """The evaluation driver of every twin (``train_with``'s ``run_episode``); returns the
    records written."""
    mdp = ListMDP(kmdp)
    q, j = Q.tolist(), J.tolist()
    n_rec = 0
    for i in range(n_episodes):
        metrics, made, visited = run_episode(mdp, p, q, j, None, rng)
        for arr, value in zip(out, metrics, strict=True):
            arr[i] = value
        if i < n_recorded:
            for s0, a, k, n in made:
                records[n_rec] = (i, s0, a, k, n)
                n_rec += 1
            for s in visited:
                visits[s] += 1
    return n_rec
