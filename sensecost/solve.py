"""Exact solutions: finite-horizon dynamic programming with macro-actions.

See docs/design.md#exact-solutions for how the limits are used.

The agent model is the one of docs/design.md#agents-and-update-rules. At an observed state
``s`` with ``h`` environment steps left before the time limit, the agent picks an action
``a`` and a repetition count ``k`` in ``1..k_max``. The action is executed ``k`` times
without observing, stopping early when a step ends the episode (a ``GOAL`` or ``FAIL``
outcome) or when the time limit is reached (truncation: nothing is earned beyond it). A
macro-step that executed ``k'`` steps earns ``sum_{j<k'} gamma^j (r_ext_j + r_int_j)``; the
next decision's value is discounted by ``gamma^k'``. The intrinsic rewards depend on
``cost_mode``, with the cost ``c = cost`` a magnitude (``c >= 0``, in units of the
extrinsic reward) in both:

- ``"skip_reward"`` (the default; thesis eq. 3.1 read literally): ``r_int_0 = 0`` on the
  observed first step and ``r_int_j = +c`` for ``j >= 1``, each executed step that was not
  observed. Undiscounted, an episode's total return is ``ext + c * (steps - decisions)``.
- ``"observation_cost"`` (thesis chapter 1 and section 3.2: "observe at a cost, or skip
  sensing at no cost"): ``r_int_0 = -c`` on the observed first step of each macro-step, that
  is ``-c`` once per decision, and ``r_int_j = 0`` for ``j >= 1``. Undiscounted, an
  episode's total return is ``ext - c * decisions``.

The objective is the expected discounted sum of these (the *total return*); the
*extrinsic return* is the same sum without the ``r_int`` terms. Write ``i0`` for the
intrinsic reward of a macro's first step and ``i1`` for that of each later step
(``(0, c)`` or ``(-c, 0)``).

The recursion runs over (state, steps left) with a table of committed repetitions:

- ``C_h[s, a, m]``: the value at ``s`` with ``h`` steps left when ``m`` more repetitions of
  ``a`` are already committed (``m = 0``: a decision is due, ``C_h[s, a, 0] = V_h(s)``);
  ``V_0 = 0`` (truncation) and absorbing states have value 0.
- the macro value ``Qm_h[s, a, k] = E[r + i0 + gamma * (1 - done) * C_{h-1}[s', a, k - 1]]``
  (the first step always runs when ``h >= 1``, so ``i0`` is always earned);
- ``C_h[s, a, m] = E[r + i1 + gamma * (1 - done) * C_{h-1}[s', a, m - 1]]`` for ``m >= 1``,
  that is ``Qm_h[s, a, m] - i0 + i1`` (the intrinsic reward is earned by the step itself);
- ``V_h(s) = max_{a, k} Qm_h[s, a, k]``.

Expectations are over the outcome slots of the ``TabularMDP`` arrays (padded slots have
probability 0), vectorised over states, actions, outcomes and committed counts. The optimal
policy is time-dependent (it depends on the steps left) and is evaluated with the same
recursion: its extrinsic return, expected decisions, expected steps and success probability.

Ties in the optimal policy are broken deterministically: among the macros whose value is
within ``TIE_TOLERANCE * (1 + |V_h(s)|)`` of the best, the first in a-major, k-ascending
order (``(0, 1), (0, 2), ..., (0, k_max), (1, 1), ...``) is chosen. The tolerance only
absorbs floating-point rounding between macros that are equal in exact arithmetic (for
example a ``k`` larger than the steps left, which is the same as ``k = h``), so the
smallest such ``k`` wins.

Path facts do not depend on rewards or costs, only on the positive-probability support of
the transitions: ``shortest_path`` (fewest steps to a ``GOAL`` outcome), ``goal_step_counts``
(at which exact episode lengths a ``GOAL`` outcome is possible) and ``fewest_decisions``
(fewest macros ``(a, k)`` to a ``GOAL`` outcome).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from sensecost.envs.actions import CONTINUE, GOAL
from sensecost.envs.mdp import TabularMDP

#: Relative tolerance under which two macro values count as a tie (see module docstring).
TIE_TOLERANCE = 1e-12

#: The readings of the sensing cost (see the module docstring), the default first.
COST_MODES = ("skip_reward", "observation_cost")

# Channels of the policy evaluation (``evaluate_policy``), in this order.
EVAL_CHANNELS = ("extrinsic_return", "total_return", "steps", "decisions", "success")


@dataclass(frozen=True)
class Solution:
    """The exact optimum of one env under one agent setting, and what its policy does.

    Returns are expected discounted sums (discount ``gamma`` per environment step) from the
    start distribution over at most ``horizon`` environment steps; steps, decisions and
    success are undiscounted expectations of one episode of the total-return-optimal policy.

    Attributes:
        env: the MDP's name.
        k_max: the largest repetition count a decision may choose (1: primitive actions).
        cost: c >= 0, the magnitude of the sensing cost (units of the extrinsic reward).
        cost_mode: ``"skip_reward"`` (``+c`` on each executed step that was not observed)
            or ``"observation_cost"`` (``-c`` once per decision, on its observed first
            step); see the module docstring.
        gamma: the discount factor per environment step.
        horizon: the time limit in environment steps (``max_steps``).
        optimal_total_return: the largest expected discounted total return (extrinsic plus
            intrinsic rewards under ``cost_mode``) of any policy over macros ``(a, k)``,
            ``k <= k_max``.
        optimal_extrinsic_return: the largest expected discounted extrinsic return (cost
            ignored). It equals the optimum over primitive actions, since ``k = 1`` is
            allowed and open-loop repetition never beats observing.
        policy_extrinsic_return: the expected discounted extrinsic return of the
            total-return-optimal policy (ties broken as in the module docstring).
        policy_decisions: that policy's expected number of decisions (macro choices,
            observations) per episode.
        policy_steps: that policy's expected number of environment steps per episode.
        policy_success: the probability that that policy reaches a ``GOAL`` outcome within
            the horizon.
        shortest_path: the fewest environment steps after which a ``GOAL`` outcome has
            positive probability, counting only paths within the horizon; None when no goal
            can be reached within it.
        fewest_decisions: the fewest decisions ``(a, k)``, ``k <= k_max``, after which a
            ``GOAL`` outcome has positive probability within the horizon. A macro from ``s``
            reaches every state on every positive-probability path of executing ``a`` up to
            ``k`` times (stopping at a terminal outcome or the time limit); on stochastic
            maps this is an optimistic count (slips can help). None when unreachable.
        fewest_decisions_plan: for deterministic MDPs, one plan with ``fewest_decisions``
            decisions, as ``(state, action, k)`` per decision in order, and among such
            plans one with the fewest environment steps; the ``k`` of the last decision is
            the number of steps it needs to reach the goal (a larger ``k`` does the same).
            None for stochastic MDPs or when the goal is unreachable.
    """

    env: str
    k_max: int
    cost: float
    cost_mode: str
    gamma: float
    horizon: int
    optimal_total_return: float
    optimal_extrinsic_return: float
    policy_extrinsic_return: float
    policy_decisions: float
    policy_steps: float
    policy_success: float
    shortest_path: int | None
    fewest_decisions: int | None
    fewest_decisions_plan: list[tuple[int, int, int]] | None

    def to_dict(self) -> dict:
        """A JSON-friendly dict with one key per attribute, named as the attributes.

        Floats are plain Python floats, missing values are None, and
        ``fewest_decisions_plan`` is a list of ``[state, action, k]`` lists (or None).
        """
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float | np.floating):
                out[key] = float(value)
            elif isinstance(value, np.integer):
                out[key] = int(value)
        if self.fewest_decisions_plan is not None:
            out["fewest_decisions_plan"] = [
                [int(s), int(a), int(k)] for s, a, k in self.fewest_decisions_plan
            ]
        return out


def _check(
    k_max: int, cost: float, gamma: float, horizon: int, cost_mode: str = "skip_reward"
) -> None:
    if int(k_max) != k_max or k_max < 1:
        raise ValueError(f"k_max must be an integer >= 1, got {k_max!r}")
    if int(horizon) != horizon or horizon < 0:
        raise ValueError(f"horizon must be an integer >= 0, got {horizon!r}")
    if not (0.0 <= gamma <= 1.0):
        raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
    if not np.isfinite(cost):
        raise ValueError(f"cost must be a finite number, got {cost!r}")
    _check_cost_mode(cost_mode)


def _check_cost_mode(cost_mode: str) -> None:
    if cost_mode not in COST_MODES:
        allowed = ", ".join(repr(m) for m in COST_MODES)
        raise ValueError(f"cost_mode must be one of {allowed}, got {cost_mode!r}")


def _intrinsic(cost: float, cost_mode: str) -> tuple[float, float]:
    """``(i0, i1)``: the intrinsic reward of a macro's first (observed) step and of each
    later (unobserved) step, for a cost magnitude ``cost`` under ``cost_mode``."""
    if cost_mode == "observation_cost":
        return -cost, 0.0
    return 0.0, cost


class _Arrays:
    """The MDP arrays in the forms the recursions use."""

    def __init__(self, mdp: TabularMDP):
        self.n_states, self.n_actions = mdp.n_states, mdp.n_actions
        self.prob = np.asarray(mdp.prob, dtype=np.float64)  # (S, A, M)
        self.next_state = np.asarray(mdp.next_state, dtype=np.int64)  # (S, A, M)
        cont = np.asarray(mdp.terminal) == CONTINUE
        self.cont_prob = self.prob * cont  # (S, A, M): probability of going on to s'
        self.r_exp = np.einsum("sam,sam->sa", self.prob, mdp.reward)  # (S, A)
        self.goal_prob = (self.prob * (np.asarray(mdp.terminal) == GOAL)).sum(axis=2)
        self.action_index = np.arange(self.n_actions)[None, :, None]  # (1, A, 1)
        self.absorbing = np.asarray(mdp.absorbing, dtype=bool)
        self.start_states = np.asarray(mdp.start_states, dtype=np.int64)
        self.start_prob = np.asarray(mdp.start_prob, dtype=np.float64)

    def continuation(self, table: np.ndarray) -> np.ndarray:
        """``sum_m' P(s'|s,a) (1 - done) table[s', a, ...]`` for a table (S, A, ...)."""
        gathered = table[self.next_state, self.action_index]  # (S, A, M, ...)
        weights = self.cont_prob.reshape(self.cont_prob.shape + (1,) * (table.ndim - 2))
        return (weights * gathered).sum(axis=2)


def _optimise(
    arr: _Arrays,
    k_max: int,
    cost: float,
    gamma: float,
    horizon: int,
    cost_mode: str = "skip_reward",
):
    """V (H+1, S) and the greedy macro policy (H+1, S, 2) as [a, k] (-1 where undefined).

    ``cost`` is the magnitude c and ``cost_mode`` one of ``COST_MODES`` (module docstring).
    """
    first, later = _intrinsic(cost, cost_mode)
    n_s, n_a = arr.n_states, arr.n_actions
    values = np.zeros((horizon + 1, n_s))
    policy = np.full((horizon + 1, n_s, 2), -1, dtype=np.int64)
    committed = np.zeros((n_s, n_a, k_max))  # C_{h-1}[s, a, m], m = 0..k_max-1
    live = ~arr.absorbing
    for h in range(1, horizon + 1):
        # E[r + gamma * (1 - done) * C_{h-1}[s', a, m - 1]] without the intrinsic reward.
        step = arr.r_exp[:, :, None] + gamma * arr.continuation(committed)  # (S, A, K)
        macro = step + first  # Qm_h (S, A, K)
        macro[arr.absorbing] = 0.0
        flat = macro.reshape(n_s, n_a * k_max)
        best = flat.max(axis=1)
        choice = np.argmax(flat >= (best - TIE_TOLERANCE * (1.0 + np.abs(best)))[:, None], axis=1)
        values[h] = best
        policy[h, live, 0] = choice[live] // k_max
        policy[h, live, 1] = choice[live] % k_max + 1
        committed = np.empty_like(committed)
        committed[:, :, 0] = best[:, None]
        committed[:, :, 1:] = step[:, :, : k_max - 1] + later
        committed[arr.absorbing] = 0.0
    return values, policy


def optimal_values(
    mdp: TabularMDP,
    *,
    k_max: int = 7,
    cost: float = 0.0,
    gamma: float = 1.0,
    horizon: int = 100,
    cost_mode: str = "skip_reward",
) -> tuple[np.ndarray, np.ndarray]:
    """The optimal value and greedy macro policy at every number of steps left.

    Args:
        mdp, k_max, cost, gamma, horizon, cost_mode: as in ``solve``.

    Returns:
        values: (horizon + 1, S) float64, ``values[h, s]`` is the optimal expected
            discounted total return (extrinsic plus intrinsic rewards under ``cost_mode``,
            units of the extrinsic reward) at an observed state ``s`` with ``h``
            environment steps left, a decision being due (``values[0] = 0``; absorbing
            states are 0).
        policy: (horizon + 1, S, 2) int64, ``policy[h, s] = [a, k]``, the optimal macro at
            ``s`` with ``h`` steps left (ties: first in a-major, k-ascending order, see the
            module docstring); ``[-1, -1]`` at ``h = 0`` and at absorbing states.
    """
    _check(k_max, cost, gamma, horizon, cost_mode)
    return _optimise(_Arrays(mdp), int(k_max), float(cost), float(gamma), int(horizon), cost_mode)


def evaluate_policy(
    mdp: TabularMDP,
    policy: np.ndarray,
    *,
    cost: float = 0.0,
    gamma: float = 1.0,
    cost_mode: str = "skip_reward",
) -> dict[str, float]:
    """Exact expectations of one episode of a time-dependent macro policy.

    Args:
        policy: (H+1, S, 2) int, ``[a, k]`` at each number of steps left ``h`` (as returned
            by ``optimal_values``; the horizon is ``H``; entries at ``h = 0`` and at
            absorbing states are ignored). The largest ``k`` used sets the table size.
        cost, gamma, cost_mode: as in ``solve``; they set the intrinsic rewards of the
            ``total_return`` (the other channels do not depend on them).

    Returns:
        ``extrinsic_return`` and ``total_return`` (expected discounted sums from the start
        distribution; the total return adds the intrinsic rewards of ``cost_mode``),
        ``steps``, ``decisions`` and ``success`` (probability of a ``GOAL`` outcome):
        undiscounted expectations from the start distribution.
    """
    _check_cost_mode(cost_mode)
    first, later = _intrinsic(float(cost), cost_mode)
    arr = _Arrays(mdp)
    policy = np.asarray(policy, dtype=np.int64)
    horizon = policy.shape[0] - 1
    live = ~arr.absorbing
    k_max = max(1, int(policy[1:, live, 1].max())) if horizon > 0 and live.any() else 1
    n_s, n_a, n_q = arr.n_states, arr.n_actions, len(EVAL_CHANNELS)
    disc = np.array([gamma, gamma, 1.0, 1.0, 1.0])
    ones = np.ones((n_s, n_a))
    # Per-step weight of each channel at a decision step and at a committed step.
    w_dec = np.stack([arr.r_exp, arr.r_exp + first, ones, ones, arr.goal_prob], axis=-1)
    w_com = np.stack([arr.r_exp, arr.r_exp + later, ones, 0 * ones, arr.goal_prob], axis=-1)
    table = np.zeros((n_s, n_a, k_max, n_q))  # E_{h-1}[s, a, m, channel]
    states = np.arange(n_s)
    at_decision = np.zeros((n_s, n_q))
    for h in range(1, horizon + 1):
        cont = disc * arr.continuation(table)  # (S, A, K, Q)
        a = np.where(live, policy[h, :, 0], 0)
        k = np.where(live, policy[h, :, 1], 1)
        at_decision = w_dec[states, a] + cont[states, a, k - 1]
        at_decision[arr.absorbing] = 0.0
        table = np.empty_like(table)
        table[:, :, 0] = at_decision[:, None, :]
        table[:, :, 1:] = w_com[:, :, None, :] + cont[:, :, : k_max - 1]
        table[arr.absorbing] = 0.0
    start = arr.start_prob @ at_decision[arr.start_states]
    return {name: float(v) for name, v in zip(EVAL_CHANNELS, start, strict=True)}


def shortest_path(mdp: TabularMDP, *, horizon: int = 100) -> int | None:
    """Fewest environment steps after which a ``GOAL`` outcome has positive probability.

    Breadth-first search over the positive-probability support of one-step transitions
    from every start state; only paths of at most ``horizon`` steps count. None when no
    goal can be reached within the horizon.
    """
    arr = _Arrays(mdp)
    support = arr.prob > 0
    goal_step = support & (np.asarray(mdp.terminal) == GOAL)
    go_on = arr.cont_prob > 0
    frontier = np.zeros(arr.n_states, dtype=bool)
    frontier[arr.start_states[arr.start_prob > 0]] = True
    visited = frontier.copy()
    for t in range(1, horizon + 1):
        if not frontier.any():
            return None
        if goal_step[frontier].any():
            return t
        reached = np.zeros(arr.n_states, dtype=bool)
        reached[arr.next_state[frontier][go_on[frontier]]] = True
        frontier = reached & ~visited
        visited |= reached
    return None


def goal_step_counts(mdp: TabularMDP, *, horizon: int = 100) -> np.ndarray:
    """For each episode length, whether some path of primitive actions ends in the goal then.

    Breadth-first search over (state, t) on the positive-probability support of one-step
    transitions: the agent starts in a start state of positive probability and takes any
    action at each step; every step counts, including one that bumps into a wall or the
    edge and leaves the agent in place. A path stops at its first terminal outcome, so only
    non-terminal (``CONTINUE``) outcomes carry it on; absorbing states do not act.

    Args:
        mdp: the compiled env.
        horizon: the largest number of environment steps considered (``max_steps``).

    Returns:
        (horizon + 1,) bool array: entry ``t`` is True iff some positive-probability path
        of exactly ``t`` environment steps ends with a ``GOAL`` outcome on its ``t``-th
        step (entry 0 is always False). Its first True entry is ``shortest_path``.
    """
    if int(horizon) != horizon or horizon < 0:
        raise ValueError(f"horizon must be an integer >= 0, got {horizon!r}")
    horizon = int(horizon)
    arr = _Arrays(mdp)
    support = arr.prob > 0  # (S, A, M)
    goal_from = (support & (np.asarray(mdp.terminal) == GOAL)).any(axis=(1, 2))  # (S,)
    go_on = arr.cont_prob > 0  # (S, A, M)
    out = np.zeros(horizon + 1, dtype=bool)
    at = np.zeros(arr.n_states, dtype=bool)  # positions after t steps, not yet terminated
    at[arr.start_states[arr.start_prob > 0]] = True
    at &= ~arr.absorbing
    for t in range(1, horizon + 1):
        if not at.any():
            break
        out[t] = goal_from[at].any()
        reached = np.zeros(arr.n_states, dtype=bool)
        reached[arr.next_state[at][go_on[at]]] = True
        at = reached & ~arr.absorbing
    return out


def _fewest_decision_layers(mdp: TabularMDP, k_max: int, horizon: int):
    """Layered search by decisions; returns (fewest decisions or None, layers).

    ``layers[d][s]`` is the fewest environment steps after which ``s`` is an observed state
    after exactly ``d`` decisions, with positive probability (``horizon`` or more: not
    reachable so). Being at ``s`` earlier dominates being there later (more steps are
    left), so the fewest steps per state and layer is all the search needs.
    """
    arr = _Arrays(mdp)
    n_s, n_a = arr.n_states, arr.n_actions
    unreachable = horizon  # a state observed with 0 steps left cannot act any more
    goal_possible = arr.goal_prob > 0  # (S, A)
    src_s, src_a, src_m = np.nonzero(arr.cont_prob > 0)
    dst = arr.next_state[src_s, src_a, src_m]
    layer = np.full(n_s, unreachable, dtype=np.int64)
    layer[arr.start_states[arr.start_prob > 0]] = 0
    layer[arr.absorbing] = unreachable
    layers = [layer]
    for d in range(1, horizon + 1):
        if (layer >= unreachable).all():
            return None, layers
        steps = np.repeat(layer[:, None], n_a, axis=1)  # (S, A): u_{j-1}, paths of a
        nxt_layer = np.full(n_s, unreachable, dtype=np.int64)
        for _ in range(k_max):
            if (goal_possible & (steps < horizon)).any():
                return d, layers
            moved = np.full((n_s, n_a), unreachable, dtype=np.int64)
            np.minimum.at(moved, (dst, src_a), np.minimum(steps[src_s, src_a] + 1, unreachable))
            steps = moved
            nxt_layer = np.minimum(nxt_layer, steps.min(axis=1))
        layer = nxt_layer
        layers.append(layer)
    return None, layers


def _deterministic_plan(mdp: TabularMDP, k_max: int, horizon: int, n_decisions: int, layers):
    """Rebuild one fewest-decision plan of a deterministic MDP from the search layers."""
    n_s, n_a = mdp.n_states, mdp.n_actions
    ns, term = mdp.next_state[:, :, 0], mdp.terminal[:, :, 0]
    # walk[j][s, a]: the state after j repetitions of a from s; alive[j]: no terminal yet;
    # goal_at[j]: the j-th repetition ends in a GOAL outcome.
    cur = np.repeat(np.arange(n_s)[:, None], n_a, axis=1)
    acts = np.repeat(np.arange(n_a)[None, :], n_s, axis=0)
    alive = np.ones((n_s, n_a), dtype=bool)
    walk, alive_at, goal_at = [cur], [alive], [np.zeros_like(alive)]
    for _ in range(k_max):
        goal_at.append(alive & (term[cur, acts] == GOAL))
        alive = alive & (term[cur, acts] == CONTINUE)
        cur = ns[cur, acts]
        walk.append(cur)
        alive_at.append(alive)
    # Last decision: the goal in the fewest total steps; ties by state, action, k.
    before = layers[n_decisions - 1]
    best = None
    for s in range(n_s):
        if before[s] >= horizon:
            continue
        for a in range(n_a):
            for j in range(1, k_max + 1):
                if goal_at[j][s, a] and before[s] + j <= horizon:
                    if best is None or before[s] + j < best[0]:
                        best = (before[s] + j, s, a, j)
                    break
    assert best is not None, "search found a goal that the plan cannot"
    _, s, a, j = best
    plan = [(s, a, j)]
    target = s
    for d in range(n_decisions - 1, 0, -1):
        prev, t = layers[d - 1], layers[d][target]
        found = None
        for a in range(n_a):
            for k in range(1, k_max + 1):
                ok = alive_at[k][:, a] & (walk[k][:, a] == target) & (prev + k == t)
                hits = np.flatnonzero(ok)
                if hits.size:
                    found = (int(hits[0]), a, k)
                    break
            if found:
                break
        assert found is not None, "a layer entry without a predecessor"
        plan.append(found)
        target = found[0]
    plan.reverse()
    return [(int(s), int(a), int(k)) for s, a, k in plan]


def fewest_decisions(
    mdp: TabularMDP, *, k_max: int = 7, horizon: int = 100
) -> tuple[int | None, list[tuple[int, int, int]] | None]:
    """Fewest macro decisions after which a ``GOAL`` outcome has positive probability.

    See ``Solution.fewest_decisions`` for the definition. Returns the count (None when no
    goal is reachable within ``horizon``) and, for deterministic MDPs, one plan as
    ``(state, action, k)`` per decision (else None).
    """
    _check(k_max, 0.0, 1.0, horizon)
    count, layers = _fewest_decision_layers(mdp, int(k_max), int(horizon))
    if count is None or not mdp.is_deterministic:
        return count, None
    return count, _deterministic_plan(mdp, int(k_max), int(horizon), count, layers)


def solve(
    mdp: TabularMDP,
    *,
    k_max: int = 7,
    cost: float = 0.0,
    gamma: float = 1.0,
    horizon: int = 100,
    cost_mode: str = "skip_reward",
) -> Solution:
    """Solve ``mdp`` exactly for an agent choosing macros ``(a, k)``, ``k <= k_max``.

    Args:
        mdp: the compiled env.
        k_max: the largest repetition count (1: a primitive-action agent such as ``q``).
        cost: c >= 0, the magnitude of the sensing cost, in units of the extrinsic reward.
        gamma: the discount per environment step.
        horizon: the time limit in environment steps (the agents' ``max_steps``).
        cost_mode: how c enters the total return (module docstring): ``"skip_reward"``,
            ``+c`` on each executed step after the first of a macro (thesis eq. 3.1), or
            ``"observation_cost"``, ``-c`` on the first (observed) step of each macro,
            once per decision. ``ValueError`` for anything else.

    Returns:
        A ``Solution``; see its attributes for the definitions.
    """
    _check(k_max, cost, gamma, horizon, cost_mode)
    k_max, cost, gamma, horizon = int(k_max), float(cost), float(gamma), int(horizon)
    arr = _Arrays(mdp)
    values, policy = _optimise(arr, k_max, cost, gamma, horizon, cost_mode)
    start = arr.start_states
    optimal_total = float(arr.start_prob @ values[horizon, start])
    # Cost ignored: the primitive-action optimum (macros add nothing without a cost).
    ext_values, _ = _optimise(arr, 1, 0.0, gamma, horizon)
    optimal_ext = float(arr.start_prob @ ext_values[horizon, start])
    stats = evaluate_policy(mdp, policy, cost=cost, gamma=gamma, cost_mode=cost_mode)
    count, plan = fewest_decisions(mdp, k_max=k_max, horizon=horizon)
    return Solution(
        env=mdp.name,
        k_max=k_max,
        cost=cost,
        cost_mode=cost_mode,
        gamma=gamma,
        horizon=horizon,
        optimal_total_return=optimal_total,
        optimal_extrinsic_return=optimal_ext,
        policy_extrinsic_return=stats["extrinsic_return"],
        policy_decisions=stats["decisions"],
        policy_steps=stats["steps"],
        policy_success=stats["success"],
        shortest_path=shortest_path(mdp, horizon=horizon),
        fewest_decisions=count,
        fewest_decisions_plan=plan,
    )
