"""The agent's config: one pydantic model, every field documented where it is declared.

``AgentSpec`` is what a spec's ``agents:`` entries validate into. ``resolve`` fills the
learning fields a spec sets for every agent (gamma, alpha, epsilon) and normalises the
fields that do not apply to the agent's kind to their defaults, so two agents that must
learn the same thing have the same resolved config (and the same cache key).
``kernel_params`` turns a resolved agent into the kernels' ``KernelParams``.

Which fields apply to which kind is written once, in ``FIELD_KINDS``; the values a kind
fixes (TempoRL: no cost, every sub-sequence updated) once, in ``KIND_VALUES``; the
defaults a kind has other than the field's own (q: vanilla Q-learning, the sensing cost
not learned) once, in ``KIND_DEFAULTS``.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from sensecost.agents.params import KernelParams, params_of
from sensecost.core import limits
from sensecost.core.models import Probability, Strict

MAX_K = limits.MAX_K
#: The thesis' discount factor (section 4.1.3: "We use gamma = 1 for all our experiments").
DEFAULT_GAMMA = 1.0
#: The learning rate; the thesis gives none.
DEFAULT_ALPHA = 0.1

AgentKind = Literal["q", "skip", "fixed", "temporl", "amrl", "atm"]

#: field -> the kinds it applies to; setting it on another kind is an error.
FIELD_KINDS: dict[str, tuple[str, ...]] = {
    "k_max": ("skip", "temporl", "atm"),
    "k": ("fixed",),
    "cost": ("q", "skip", "fixed"),
    "cost_mode": ("q", "skip", "fixed"),
    "cost_in_q": ("q", "skip", "fixed"),
    "skip_bootstrap": ("skip",),
    "skip_updates": ("skip",),
    "k_ties": ("skip", "temporl"),
    "obs_cost": ("amrl", "atm"),
    "planning_steps": ("atm",),
    "model_visits": ("atm",),
    "legacy_terminal_updates": ("q", "skip", "fixed", "temporl"),
    "intermediate_updates": ("q", "skip", "fixed"),
    "precision": ("q", "skip", "fixed", "temporl"),
}
#: kind -> the values it fixes whatever the spec says (and may not be set).
KIND_VALUES: dict[str, dict[str, Any]] = {
    # TempoRL: no sensing cost, every sub-sequence updated, J bootstrapping from max_a Q
    "temporl": {"cost": 0.0, "skip_updates": "all", "skip_bootstrap": "q"}
}
#: kind -> defaults of fields that apply to it, where they differ from the field's own;
#: a spec may still set the field. q is vanilla Q-learning unless a spec asks for a
#: cost-aware one: its Q learns the extrinsic reward only (docs/design.md, "Agents and
#: update rules"); the skip and fixed agents learn the total reward by default.
KIND_DEFAULTS: dict[str, dict[str, Any]] = {"q": {"cost_in_q": False}}


class EpsilonSpec(Strict):
    """Exploration: the same rate drives the action and the skip choice."""

    start: Probability = Field(1.0, description="Rate at the first training episode.")
    end: Probability = Field(0.0, description="Rate at the last training episode.")
    decay: Literal["linear", "log", "const"] = Field(
        "linear",
        description="linear (the thesis: 'epsilon is linearly decayed from 1.0 to 0.0 over "
        "all episodes'), log (geometric down to max(end, 1e-6), as TempoRL) or const "
        "(start throughout).",
    )


class AgentSpec(Strict):
    """One agent. Fields that do not apply to its kind may not be set."""

    kind: AgentKind = Field(
        description="q: Q-learning, one decision per step (the thesis' baseline, 'k = 1'). "
        "skip: the thesis' agent, a behaviour table Q for the action and a skip table J "
        "for how many steps to repeat it. fixed: the chosen action repeated k times. "
        "temporl: TempoRL (Biedenkapp et al., ICML 2021), the skip agent with c = 0 and "
        "skip_updates all. amrl: Active-Measure RL (Bellinger et al., 2021), which decides "
        "every step whether to pay obs_cost to measure the next state. atm: Act-Then-Measure "
        "(Dyna-ATMQ; Krale, Simao and Jansen, ICAPS 2023), which keeps a belief over states "
        "from a learned model, acts on the belief-weighted Q and measures when the "
        "measuring value exceeds obs_cost (docs/acno.md)."
    )
    k_max: int = Field(
        7,
        ge=1,
        le=MAX_K,
        description="skip, temporl: the largest repetition count K ('We set k_max = 7 in "
        "most of our experiments'). atm: the most steps it runs without a measurement, so "
        "that its belief stays bounded (k_max 1: it measures every step); the same cap as "
        "solve --measure-each-step --k-max. Ours, not the paper's: its code caps at the "
        "number of states; 7 makes the agent comparable with that optimum and the skip agent.",
    )
    k: int = Field(2, ge=1, le=MAX_K, description="fixed: the constant repetition count.")
    cost: float = Field(
        0.01,
        ge=0.0,
        description="c >= 0, the magnitude of the sensing cost; how it enters the reward is "
        "cost_mode. The thesis gives no value; 0.01 is this project's default.",
    )
    cost_mode: Literal["skip_reward", "observation_cost"] = Field(
        "observation_cost",
        description="skip_reward: +c on every step that is not observed (eq. 3.1, "
        "'r_int(t) = 0 if observing at timestep t, c otherwise'). observation_cost: -c on "
        "every observed step, once per decision (chapter 1: 'the agent can either choose "
        "to observe at a cost, or to skip sensing the environment (at no cost)').",
    )
    cost_in_q: bool = Field(
        True,
        description="Whether Q's one-step updates learn the total reward r_ext + r_int "
        "(eq. 3.2, 'the total reward function can be expressed as r = r_ext(s_t) + "
        "r_int(t)') or the extrinsic reward only (the skip table always learns the total). "
        "Default: true for skip and fixed, false for q: a plain kind q is vanilla "
        "Q-learning (the thesis' and TempoRL's baseline); set true for a cost-aware q.",
    )
    skip_bootstrap: Literal["q", "j_greedy", "j_max"] = Field(
        "j_greedy",
        description="skip: what J's target bootstraps from at the state s' where a "
        "macro-step ends. q: gamma^n max_a Q(s'). j_greedy: gamma^n max_k J(s', a*, k) for "
        "the greedy action a* of Q(s'), the value of the composite greedy policy "
        "('pi_a first determines the action given the current state, and pi_k outputs "
        "the skip number given current state and action'; with random tie-breaking the "
        "mean over tied a*). j_max: gamma^n max_{a,k} J(s', a, k).",
    )
    intermediate_updates: bool = Field(
        True,
        description="Update Q with every executed one-step transition; false: once "
        "per macro-step from what was observed.",
    )
    skip_updates: Literal["chosen", "all"] = Field(
        "chosen",
        description="skip: update J for the chosen k only, or also for every "
        "sub-sequence of the macro-step (TempoRL).",
    )
    tie_break: Literal["random", "first"] = Field(
        "random", description="How greedy ties are broken (actions, and skips in training)."
    )
    k_ties: Literal["random", "largest"] = Field(
        "random",
        description="skip, temporl: at greedy evaluation, how ties between skip lengths are "
        "broken: as tie_break, or the largest k (TempoRL's code).",
    )
    obs_cost: float = Field(
        0.01,
        ge=0.0,
        description="amrl, atm: the cost of measuring the next state, subtracted from its "
        "reward. (ATM's code uses 0.05 on its Frozen Lake maps, Run.py of the authors' "
        "repository LAVA-LAB/ATM.)",
    )
    planning_steps: int = Field(
        25,
        ge=0,
        le=1000,
        description="atm: Dyna planning updates per real step, each an expected Q update of "
        "one (state, action) pair drawn uniformly, from the learned model (the paper's "
        "'Dyna-Q variant'; 25 is the value of the authors' code for Dyna-ATMQ, "
        "'BAM_QMDP+' in their Run.py; 0 gives their variant without planning). The "
        "paper's method sections were not in the sources at hand, so the code is cited.",
    )
    model_visits: int = Field(
        50,
        ge=0,
        le=1_000_000,
        description="atm: measure the next state whenever the agent surely knows its state "
        "and has tried that (state, action) fewer than this many times, so the model "
        "learns every pair it uses (the paper's exploration by measuring; 50 is "
        "NmbrOptimiticTries of the authors' code). 0: measure only by measuring value.",
    )
    precision: Literal["float64", "float32"] = Field(
        "float64",
        description="q, skip, fixed, temporl: how Q and J store their values: float64, or "
        "float32 (every updated value rounded to single precision, as a float32 array or "
        "tensor keeps it; each update's arithmetic is float64). At gamma 1 values near 1 "
        "tie sooner in float32 (the readings study's hypothesis H2).",
    )
    legacy_terminal_updates: bool = Field(
        False,
        description="Re-implement TempoRL's public tabular code at episode ends "
        "(docs/design.md): the rest of a macro-step that ended the episode is still "
        "learned from, and no target is masked at terminal states.",
    )
    gamma: Probability | None = Field(None, description="Overrides the spec's gamma.")
    alpha: float | None = Field(None, gt=0.0, le=1.0, description="Overrides the spec's alpha.")
    epsilon: EpsilonSpec | None = Field(None, description="Overrides the spec's epsilon.")

    @model_validator(mode="before")
    @classmethod
    def _kind_defaults(cls, data: Any) -> Any:
        """Fill the kind's own defaults (``KIND_DEFAULTS``) for the fields the spec leaves
        unset, so that they are part of the validated agent (its dump, the manifest, the
        resolved spec.yaml) and not only of its resolution."""
        kind = data.get("kind") if isinstance(data, dict) else None
        if isinstance(kind, str):  # any other kind is refused by the field itself
            missing = {n: v for n, v in KIND_DEFAULTS.get(kind, {}).items() if n not in data}
            if missing:
                data = {**data, **missing}
        return data

    @model_validator(mode="after")
    def _fields_apply_to_kind(self) -> AgentSpec:
        for name in sorted(self.model_fields_set):
            kinds = FIELD_KINDS.get(name)
            if kinds is not None and self.kind not in kinds:
                names = [repr(k) for k in kinds]
                allowed = " or ".join([", ".join(names[:-1]), names[-1]] if names[1:] else names)
                raise ValueError(f"{name} applies only to kind {allowed}, not to {self.kind!r}")
            if name in KIND_VALUES.get(self.kind, {}):
                fixed = KIND_VALUES[self.kind][name]
                raise ValueError(f"{name} is fixed at {fixed!r} for kind {self.kind!r}")
        return self

    @property
    def is_resolved(self) -> bool:
        return None not in (self.gamma, self.alpha, self.epsilon)

    def resolve(
        self,
        *,
        gamma: float = DEFAULT_GAMMA,
        alpha: float = DEFAULT_ALPHA,
        epsilon: EpsilonSpec | None = None,
    ) -> AgentSpec:
        """The agent with every field explicit: its own gamma, alpha and epsilon, or the
        spec's given here; fields that do not apply to its kind at their defaults, and
        the values its kind fixes."""
        values = dict(self)
        for name, kinds in FIELD_KINDS.items():
            if self.kind not in kinds:
                values[name] = type(self).model_fields[name].default
        for name, value in KIND_DEFAULTS.get(self.kind, {}).items():
            if name not in self.model_fields_set:  # built around validation
                values[name] = value
        values.update(KIND_VALUES.get(self.kind, {}))
        if self.kind == "q":
            # One step per decision: an observed-only update is the one-step update, and no
            # macro-step outlives the episode (nor is a terminal row of Q ever learned, so
            # TempoRL's unmasked targets are the masked ones).
            values["intermediate_updates"] = True
            values["legacy_terminal_updates"] = False
            if self.cost_mode == "skip_reward":
                # no step goes unobserved, so there is no intrinsic reward to learn or not
                values["cost_in_q"] = False
        values["gamma"] = self.gamma if self.gamma is not None else float(gamma)
        values["alpha"] = self.alpha if self.alpha is not None else float(alpha)
        values["epsilon"] = self.epsilon or epsilon or EpsilonSpec()
        return type(self).model_construct(_fields_set=set(values), **values)

    def kernel_params(self, max_steps: int) -> KernelParams:
        """The kernels' record of this agent on an env with time limit ``max_steps``."""
        return params_of(self if self.is_resolved else self.resolve(), max_steps)

    def objective(self) -> dict[str, Any]:
        """What this agent's learned values estimate, as ``sensecost.solve`` arguments:
        ``k_max``, ``cost``, ``cost_mode`` and ``gamma`` (the horizon is the env's).

        - skip and temporl: the skip table J learns the total reward of its macro-steps,
          so the objective is the total return over macros with k <= k_max;
        - q: one step per decision; Q learns the total reward only with ``cost_in_q``
          (under ``skip_reward`` a one-step agent earns no intrinsic reward either way);
        - fixed, amrl and atm: their extrinsic return (the solver has no fixed-k agent,
          and the measure-each-step optimum is ``solve_acno``'s, which the results README
          shows beside atm), so the limit is the one-step extrinsic optimum.
        """
        a = self if self.is_resolved else self.resolve()
        if a.kind in ("skip", "temporl"):
            return {"k_max": a.k_max, "cost": a.cost, "cost_mode": a.cost_mode, "gamma": a.gamma}
        cost = a.cost if a.kind == "q" and a.cost_in_q else 0.0
        return {"k_max": 1, "cost": cost, "cost_mode": a.cost_mode, "gamma": a.gamma}

    def settings(self) -> dict[str, Any]:
        """The resolved agent as flat columns (``epsilon.start`` and so on) for tables;
        fields that do not apply to its kind are None."""
        a = self if self.is_resolved else self.resolve()
        out = {}
        for name, value in a.model_dump(mode="json").items():
            if a.kind not in FIELD_KINDS.get(name, (a.kind,)):
                out[name] = None
            elif isinstance(value, dict):
                out.update({f"{name}.{k}": v for k, v in value.items()})
            else:
                out[name] = value
        return out


def make_params(kind: str = "skip", *, max_steps: int = 100, **fields) -> KernelParams:
    """KernelParams of an agent given by its spec fields (a shortcut for code and tests):
    ``make_params("skip", k_max=3, gamma=0.9)``. Defaults are AgentSpec's."""
    return AgentSpec(kind=kind, **fields).kernel_params(max_steps)
