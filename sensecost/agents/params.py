"""Agent settings as the kernels see them: one flat, typed record per run.

Users never build these by hand: the spec model ``sensecost.agents.spec.AgentSpec``
declares every field, its default and its documentation once, and ``params_of`` turns a
resolved one into the record below. This module is the one place
the integer codes are defined, and it says which tables each kind learns.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# Agent kinds understood by the kernels. ``temporl`` is SKIP with c = 0 and
# ``skip_updates: all`` (see AgentSpec); AMRL has its own episode loop in kernels.py, ATM
# (Act-Then-Measure) its own kernel module, atm_kernel.py.
Q, SKIP, FIXED, AMRL, ATM = 0, 1, 2, 3, 4
KIND_CODES = {"q": Q, "skip": SKIP, "fixed": FIXED, "temporl": SKIP, "amrl": AMRL, "atm": ATM}

# How the sensing cost c enters the reward (thesis eq. 3.1 against chapter 1).
SKIP_REWARD, OBSERVATION_COST = 0, 1
COST_MODE_CODES = {"skip_reward": SKIP_REWARD, "observation_cost": OBSERVATION_COST}

# What the skip table's target bootstraps from at the state where a macro-step ends.
BOOT_Q, BOOT_J_GREEDY, BOOT_J_MAX = 0, 1, 2
SKIP_BOOTSTRAP_CODES = {"q": BOOT_Q, "j_greedy": BOOT_J_GREEDY, "j_max": BOOT_J_MAX}

# Epsilon schedules.
LINEAR, LOG, CONST = 0, 1, 2
SCHEDULE_CODES = {"linear": LINEAR, "log": LOG, "const": CONST}
#: Floor of the ``log`` schedule (TempoRL's geometric decay goes down to 1e-6).
LOG_FLOOR = 1e-6


class KernelParams(NamedTuple):
    """Everything the kernels need to know about an agent (a numba-friendly record).

    Attributes:
        kind: Q, SKIP, FIXED, AMRL or ATM.
        k_max: K, the number of skip choices (columns of the skip table) for SKIP; for
            ATM the most steps run without a measurement; 1 otherwise.
        fixed_k: the repetition count of FIXED (1 otherwise).
        cost: c >= 0, the magnitude of the sensing cost.
        cost_mode: SKIP_REWARD (+c on every executed step that was not observed) or
            OBSERVATION_COST (-c on every observed step, once per decision).
        cost_in_q: the behaviour table's one-step targets include the intrinsic reward
            (the total reward of thesis eq. 3.2); else they are extrinsic only.
        skip_bootstrap: BOOT_Q (``max_a Q(s')``), BOOT_J_GREEDY (``max_k J(s', a*, k)``
            for the greedy action a* of Q, averaged over tied a* when ties are random) or
            BOOT_J_MAX (``max_{a,k} J(s', a, k)``).
        alpha: learning rate.
        gamma: discount factor per environment step.
        intermediate_updates: update Q with every executed one-step transition (True) or
            once per macro-step from what was observed (False).
        skip_updates_all: also update J for every sub-sequence of a macro-step.
        tie_random: break greedy ties uniformly at random (else: first maximum).
        k_ties_largest: at greedy evaluation, ties between skip lengths go to the
            largest k (no draw); else they follow ``tie_random``.
        max_steps: environment steps after which an episode is truncated.
        legacy_terminal: re-implement two documented behaviours of TempoRL's public
            tabular code (docs/design.md): a macro-step that ends the episode still
            learns from its remaining repetitions (the terminal state looping on itself
            with the last reward), and no target is masked at terminal states.
        obs_cost: AMRL's and ATM's cost of measuring the next state (subtracted from
            its reward).
        planning_steps: ATM's Dyna planning updates per real step (0 for other kinds).
        model_visits: ATM measures after a step from a surely known state whose (state,
            action) pair it has tried fewer than this many times (0 for other kinds).
        single_precision: Q and J store every updated value rounded to float32 (the
            update's arithmetic is float64); the skip family only.
    """

    kind: int
    k_max: int
    fixed_k: int
    cost: float
    cost_mode: int
    cost_in_q: bool
    skip_bootstrap: int
    alpha: float
    gamma: float
    intermediate_updates: bool
    skip_updates_all: bool
    tie_random: bool
    k_ties_largest: bool
    max_steps: int
    legacy_terminal: bool
    obs_cost: float
    planning_steps: int = 0
    model_visits: int = 0
    single_precision: bool = False


def params_of(agent, max_steps: int) -> KernelParams:
    """The KernelParams of a resolved ``AgentSpec`` on an env with time limit
    ``max_steps``: the one place a config becomes kernel settings (its code is part of
    the kernel version, ``sensecost.core.version``)."""
    code = KIND_CODES[agent.kind]
    return KernelParams(
        kind=code,
        k_max=agent.k_max if code in (SKIP, ATM) else 1,
        fixed_k=agent.k if code == FIXED else 1,
        cost=float(agent.cost),
        cost_mode=COST_MODE_CODES[agent.cost_mode],
        cost_in_q=bool(agent.cost_in_q),
        skip_bootstrap=SKIP_BOOTSTRAP_CODES[agent.skip_bootstrap],
        alpha=float(agent.alpha),
        gamma=float(agent.gamma),
        intermediate_updates=bool(agent.intermediate_updates) or code == AMRL,
        skip_updates_all=agent.skip_updates == "all",
        tie_random=agent.tie_break == "random",
        k_ties_largest=agent.k_ties == "largest",
        max_steps=int(max_steps),
        legacy_terminal=bool(agent.legacy_terminal_updates),
        obs_cost=float(agent.obs_cost),
        planning_steps=int(agent.planning_steps) if code == ATM else 0,
        model_visits=int(agent.model_visits) if code == ATM else 0,
        single_precision=agent.precision == "float32",
    )


def table_shapes(p: KernelParams, n_states: int, n_actions: int) -> dict[str, tuple]:
    """The tables an agent learns, by name, with their shapes.

    - ``q``: the behaviour table, (S, A); for AMRL (S, 2A), action a without measuring
      at column 2a and with measuring at 2a + 1.
    - ``skip`` (SKIP): the skip table J, (S * A, K), column k - 1 for repeating k times.
    - ``counts`` (AMRL): its transition model, (S * A, S) measured transition counts.
    - ``model`` (ATM): its learned model, (S * A, S + 3): per (state, action) row the
      counts of each measured next state (columns 0..S-1), of steps that ended the
      episode (column S), of all counted steps (S + 1) and the sum of their rewards
      (S + 2).

    The kernels take two tables, the behaviour table and an auxiliary one (the second
    entry here, or a (S * A, 1) placeholder for kinds that learn none).
    """
    if p.kind == AMRL:
        return {"q": (n_states, 2 * n_actions), "counts": (n_states * n_actions, n_states)}
    if p.kind == ATM:
        return {"q": (n_states, n_actions), "model": (n_states * n_actions, n_states + 3)}
    if p.kind == SKIP:
        return {"q": (n_states, n_actions), "skip": (n_states * n_actions, p.k_max)}
    return {"q": (n_states, n_actions)}


def kernel_tables(p: KernelParams, n_states: int, n_actions: int) -> tuple[tuple, tuple]:
    """The shapes of the two tables the kernels take: the behaviour table and the
    auxiliary one (``table_shapes``' second entry, or the (S * A, 1) placeholder)."""
    shapes = table_shapes(p, n_states, n_actions)
    aux = next((shape for name, shape in shapes.items() if name != "q"), None)
    return shapes["q"], aux or (n_states * n_actions, 1)


def scratch_sizes(p: KernelParams, n_states: int, n_actions: int) -> tuple[int, int]:
    """(int64, float64) scratch lengths of one run: the macro-step buffers of the skip
    family (states K + 1, rewards K), AMRL's predicted next state per (S * A) row, or
    ATM's model index and its beliefs and values (``atm_kernel``: S + 1 ints per (S * A)
    row, 3 S + A floats)."""
    if p.kind == AMRL:
        return n_states * n_actions, 1
    if p.kind == ATM:
        return n_states * n_actions * (n_states + 1), 3 * n_states + n_actions
    longest = max(p.k_max, p.fixed_k)
    return longest + 1, longest


def epsilon_schedule(
    n_episodes: int, start: float = 1.0, end: float = 0.0, schedule: str = "linear"
) -> np.ndarray:
    """(n_episodes,) float64 exploration rate of each training episode.

    - ``linear``: from ``start`` at the first episode to ``end`` at the last (the thesis).
    - ``log``: geometric from ``start`` to ``max(end, 1e-6)`` (TempoRL's log decay).
    - ``const``: ``start`` throughout.

    The same rate drives the action and the skip choice. One array, computed once, is
    read by both the kernel and its reference, so they cannot disagree about it.
    """
    if schedule not in SCHEDULE_CODES:
        raise ValueError(f"epsilon schedule must be one of {sorted(SCHEDULE_CODES)}")
    if n_episodes <= 0:
        return np.zeros(0)
    if schedule == "const" or n_episodes == 1:
        return np.full(n_episodes, float(start))
    frac = np.arange(n_episodes) / (n_episodes - 1)
    if schedule == "linear":
        return start + (end - start) * frac
    floor = max(end, LOG_FLOOR)
    return start * (floor / start) ** frac if start > 0 else np.zeros(n_episodes)
