"""The one source of truth for dynamics: a finite MDP as plain numpy arrays.

Grid maps (``sensecost.envs.maps``) and Gymnasium toy-text envs with a ``P`` table compile
into the same ``TabularMDP``; the kernels, the Gymnasium env, the DP solver and the plots
all read these arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sensecost.envs.actions import ACTION_DELTAS, CONTINUE, FAIL, GOAL, N_ACTIONS
from sensecost.envs.maps import GridMap


@dataclass(frozen=True, eq=False)
class TabularMDP:
    """Outcomes of every (state, action), padded to ``M`` outcomes.

    Shapes: ``S`` states, ``A`` actions, ``M`` the most outcomes of any (state, action).

    Attributes:
        name: label for messages and outputs.
        n_outcomes: (S, A) int64, how many of the M slots are used.
        prob: (S, A, M) float64, probability of each outcome (0 in unused slots); each
            (s, a) row sums to 1.
        next_state: (S, A, M) int64.
        reward: (S, A, M) float64, the extrinsic reward of the step.
        terminal: (S, A, M) int8, ``CONTINUE`` (0), ``GOAL`` (1) or ``FAIL`` (2): whether
            the step ends the episode and how.
        start_states: (n,) int64, the possible start states.
        start_prob: (n,) float64, their probabilities (sums to 1).
        absorbing: (S,) bool, states in which an episode has already ended (pits, goals);
            no agent ever acts there.
        grid: the map's rows for grid MDPs (rendering, plots), else None.
        stochastic: (S,) bool, the states whose actions can slip (for drawing).
    """

    name: str
    n_outcomes: np.ndarray
    prob: np.ndarray
    next_state: np.ndarray
    reward: np.ndarray
    terminal: np.ndarray
    start_states: np.ndarray
    start_prob: np.ndarray
    absorbing: np.ndarray
    grid: tuple[str, ...] | None = None
    stochastic: np.ndarray | None = field(default=None)

    @property
    def n_states(self) -> int:
        return int(self.prob.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.prob.shape[1])

    @property
    def shape(self) -> tuple[int, int] | None:
        """(height, width) of a grid MDP, else None."""
        if self.grid is None:
            return None
        return len(self.grid), len(self.grid[0])

    @property
    def is_deterministic(self) -> bool:
        return bool(np.all(self.n_outcomes == 1)) and len(self.start_states) == 1

    def cum_prob(self) -> np.ndarray:
        """(S, A, M) float64 cumulative outcome probabilities; the last used slot is 1.0.

        The kernels sample outcome ``i`` as the first slot with ``u < cum_prob[s, a, i]``,
        so unused slots are set to 1.0 too and can never be chosen before a used one.
        """
        cum = np.cumsum(self.prob, axis=2)
        used = np.arange(self.prob.shape[2])[None, None, :] < (self.n_outcomes[:, :, None] - 1)
        return np.where(used, cum, 1.0)

    def start_cum(self) -> np.ndarray:
        """(n,) float64 cumulative start probabilities; the last entry is 1.0."""
        cum = np.cumsum(self.start_prob)
        cum[-1] = 1.0
        return cum


def _pack(name, outcomes, start_states, start_prob, absorbing, grid=None, stochastic=None):
    """Pad per-(s, a) outcome lists ``[(p, s', r, terminal), ...]`` into a TabularMDP.

    Outcomes with the same (s', r, terminal) are merged so that each slot is distinct.
    """
    n_states, n_actions = len(outcomes), len(outcomes[0])
    merged = []
    for s in range(n_states):
        row = []
        for a in range(n_actions):
            acc: dict[tuple[int, float, int], float] = {}
            for p, nxt, r, term in outcomes[s][a]:
                if p > 0:
                    key = (int(nxt), float(r), int(term))
                    acc[key] = acc.get(key, 0.0) + float(p)
            row.append(acc)
        merged.append(row)
    m = max(len(acc) for row in merged for acc in row)
    prob = np.zeros((n_states, n_actions, m))
    next_state = np.zeros((n_states, n_actions, m), dtype=np.int64)
    reward = np.zeros((n_states, n_actions, m))
    terminal = np.zeros((n_states, n_actions, m), dtype=np.int8)
    n_outcomes = np.zeros((n_states, n_actions), dtype=np.int64)
    for s in range(n_states):
        for a in range(n_actions):
            acc = merged[s][a]
            total = sum(acc.values())
            for i, ((nxt, r, term), p) in enumerate(acc.items()):
                prob[s, a, i] = p / total
                next_state[s, a, i] = nxt
                reward[s, a, i] = r
                terminal[s, a, i] = term
                next_state[s, a, i + 1 :] = nxt  # padding points somewhere valid
            n_outcomes[s, a] = len(acc)
    return TabularMDP(
        name=name,
        n_outcomes=n_outcomes,
        prob=prob,
        next_state=next_state,
        reward=reward,
        terminal=terminal,
        start_states=np.asarray(start_states, dtype=np.int64),
        start_prob=np.asarray(start_prob, dtype=np.float64),
        absorbing=np.asarray(absorbing, dtype=bool),
        grid=grid,
        stochastic=None if stochastic is None else np.asarray(stochastic, dtype=bool),
    )


def _slip_prob(grid: GridMap, chosen: int, executed: int) -> float:
    """Probability that ``executed`` runs when ``chosen`` is taken on a ``~`` cell."""
    if grid.slip_to == "other":
        return 1.0 - grid.slip if executed == chosen else grid.slip / (N_ACTIONS - 1)
    return (1.0 - grid.slip) * (executed == chosen) + grid.slip / N_ACTIONS


def from_grid(grid: GridMap) -> TabularMDP:
    """Compile a validated grid map (docs/design.md#environments) into a TabularMDP.

    Moves off the grid or into ``#`` stay in place with reward 0; entering ``P`` gives -1
    and ``FAIL``, entering ``G`` gives +1 and ``GOAL``. On ``~`` cells the executed action
    is, with probability ``grid.slip``, drawn uniformly from all four actions
    (``grid.slip_to == "any"``) or from the three others (``"other"``). Pits and
    goals are absorbing: their own rows are zero-reward self-loops that are never used.
    """
    h, w = grid.height, grid.width
    cells = "".join(grid.rows)

    def move(r: int, c: int, a: int) -> tuple[int, float, int]:
        dr, dc = ACTION_DELTAS[a]
        nr, nc = r + dr, c + dc
        if not (0 <= nr < h and 0 <= nc < w) or grid.rows[nr][nc] == "#":
            nr, nc = r, c
        ch = grid.rows[nr][nc]
        if ch == "P":
            return nr * w + nc, -1.0, FAIL
        if ch == "G":
            return nr * w + nc, 1.0, GOAL
        return nr * w + nc, 0.0, CONTINUE

    outcomes = []
    for s, ch in enumerate(cells):
        r, c = divmod(s, w)
        row = []
        for a in range(N_ACTIONS):
            if ch in "PG":
                row.append([(1.0, s, 0.0, FAIL if ch == "P" else GOAL)])
            elif ch == "~" and grid.slip > 0:
                row.append([(_slip_prob(grid, a, b), *move(r, c, b)) for b in range(N_ACTIONS)])
            else:
                row.append([(1.0, *move(r, c, a))])
        outcomes.append(row)
    sr, sc = grid.start
    absorbing = [ch in "PG" for ch in cells]
    stochastic = [ch == "~" and grid.slip > 0 for ch in cells]
    return _pack(grid.name, outcomes, [sr * w + sc], [1.0], absorbing, grid.rows, stochastic)


def from_gymnasium(env, name: str | None = None) -> TabularMDP:
    """Compile a Gymnasium env whose unwrapped env has a ``P`` table (toy-text envs).

    ``P[s][a]`` is a list of ``(prob, next_state, reward, terminated)``. The start
    distribution is ``initial_state_distrib`` when the env has one, else the state that
    ``reset(seed=0)`` returns. A terminating step is ``GOAL`` when its reward is the
    largest reward of any terminating step of the env, else ``FAIL`` (FrozenLake's holes,
    for example). A state is absorbing when some step into it terminates; its own rows
    become zero-reward self-loops, as on grid maps.

    Raises:
        ValueError: the env has no ``P`` table.
    """
    base = env.unwrapped
    table = getattr(base, "P", None)
    if not isinstance(table, dict):
        raise ValueError(
            f"{name or env}: the unwrapped env has no P table; only tabular envs with "
            "P[s][a] = [(prob, next_state, reward, terminated), ...] can be compiled"
        )
    n_states = len(table)
    n_actions = len(table[0])
    term_rewards = [
        float(r) for s in table for a in table[s] for p, _, r, t in table[s][a] if t and p > 0
    ]
    goal_reward = max(term_rewards) if term_rewards else None
    outcomes = []
    absorbing = np.zeros(n_states, dtype=bool)
    for s in range(n_states):
        row = []
        for a in range(n_actions):
            row.append(
                [
                    (
                        p,
                        int(nxt),
                        float(r),
                        (GOAL if float(r) == goal_reward else FAIL) if t else CONTINUE,
                    )
                    for p, nxt, r, t in table[s][a]
                ]
            )
            for p, nxt, _, t in table[s][a]:
                if t and p > 0:
                    absorbing[int(nxt)] = True
        outcomes.append(row)
    # Absorbing states become zero-reward self-loops, as on grid maps: nothing ever acts
    # there, and the DP and the kernels then need no special case for them.
    for s in np.flatnonzero(absorbing):
        kinds = [o[3] for row in outcomes for acts in row for o in acts if o[1] == s and o[3]]
        kind = GOAL if GOAL in kinds else FAIL
        outcomes[s] = [[(1.0, int(s), 0.0, kind)] for _ in range(n_actions)]
    dist = getattr(base, "initial_state_distrib", None)
    if dist is not None:
        dist = np.asarray(dist, dtype=np.float64)
        start_states = np.flatnonzero(dist > 0)
        start_prob = dist[start_states] / dist[start_states].sum()
    else:
        s0, _ = env.reset(seed=0)
        start_states, start_prob = [int(s0)], [1.0]
    grid = None
    desc = getattr(base, "desc", None)
    if desc is not None and np.asarray(desc).ndim == 2:
        # FrozenLake's letters in our grammar: F(rozen) is free, H(ole) is a pit.
        letters = {"F": ".", "H": "P"}
        grid = tuple(
            "".join(
                letters.get(c, c)
                for c in (ch.decode() if isinstance(ch, bytes) else str(ch) for ch in row)
            )
            for row in np.asarray(desc)
        )
        if len(grid) * len(grid[0]) != n_states:
            grid = None
    label = name or (env.spec.id if env.spec is not None else type(base).__name__)
    mdp = _pack(label, outcomes, start_states, start_prob, absorbing, grid)
    stochastic = np.any(mdp.n_outcomes > 1, axis=1) & ~mdp.absorbing
    return _pack(label, outcomes, start_states, start_prob, absorbing, grid, stochastic)
