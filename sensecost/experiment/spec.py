"""Experiment specs: one YAML file, validated by pydantic models with ``extra="forbid"``.

A spec holds one config object per concept: ``EnvSpec`` (sensecost.envs.spec),
``AgentSpec`` and ``EpsilonSpec`` (sensecost.agents.spec), ``EvalSpec`` here, and
``Spec`` around them. Every field is documented, and has its default, where it is
declared. A spec resolves in layers: the top-level learning fields (gamma, alpha,
epsilon, max_steps) are the defaults of every agent and env, which may override them.
``RunConfig`` is what one run computes: a resolved env, a resolved agent, the episode
count, the evaluation protocol and the seed; its canonical dump is the run's cache key.
"""

from __future__ import annotations

import hashlib
import json
import re
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from sensecost.agents.spec import DEFAULT_ALPHA, DEFAULT_GAMMA, AgentSpec, EpsilonSpec
from sensecost.core import limits
from sensecost.core.models import NAME_RULE, Probability, Strict, check_name
from sensecost.envs.spec import DEFAULT_MAX_STEPS, EnvSpec, RandomFamilySpec
from sensecost.experiment.claim_ids import CLAIM_IDS
from sensecost.solve import shortest_path

__all__ = [
    "AgentSpec",
    "EnvSpec",
    "EpsilonSpec",
    "EvalSpec",
    "RandomFamilySpec",
    "ReportSpec",
    "RunConfig",
    "Spec",
]


#: Text that spells a number: YAML 1.1 reads ``1e-3`` (no dot) as text, pydantic as 0.001.
_NUMBER_TEXT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")
SWEEP_TYPES = (
    "numbers (ints and floats may mix), true/false, text, lists or mappings; null (the "
    "default) may stand among any of them"
)


def _sweep_kind(value) -> str | None:
    """The type of a sweep value, as the values of one axis must share it; None for null."""
    if value is None:
        return None
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, int | float):
        return "numbers"
    if isinstance(value, str):
        return "numbers" if _NUMBER_TEXT.fullmatch(value.strip()) else "text"
    if isinstance(value, dict):
        return "mappings"
    if isinstance(value, list | tuple):
        return "lists"
    return type(value).__name__


def _sweep_key(value) -> Any:
    """What two sweep values compare by: numbers by value (2, 2.0 and '2' are one point),
    anything else by its canonical JSON."""
    if _sweep_kind(value) != "numbers":
        return ("json", json.dumps(value, sort_keys=True, default=str))
    if isinstance(value, int):  # float() of a huge int would overflow
        return ("number", value)
    number = float(value)
    return ("number", int(number) if number.is_integer() else number)


def _shown(value) -> str:
    text = json.dumps(value, default=str) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


class EvalSpec(Strict):
    """Greedy evaluation (epsilon 0, no learning, its own random stream)."""

    every: int = Field(
        100,
        ge=0,
        le=limits.MAX_EPISODES,
        description="Evaluate after every this many training episodes and "
        "after the last one; 0 turns periodic evaluation off.",
    )
    episodes: int = Field(
        10, ge=1, le=limits.MAX_EVAL_EPISODES, description="Greedy episodes per evaluation point."
    )
    final_episodes: int = Field(
        100,
        ge=1,
        le=limits.MAX_EVAL_EPISODES,
        description="Greedy episodes of the final policy: the tables' figures ('after 10k "
        "training episodes').",
    )
    trajectory_episodes: int = Field(
        10,
        ge=0,
        le=limits.MAX_TRAJECTORY_EPISODES,
        description="Final episodes whose decisions and visits are recorded for the "
        "trajectory figures (the thesis: 'as observed during 10 episodes').",
    )

    def greedy_episodes(self, episodes: int) -> int:
        """Greedy episodes one run plays: every evaluation point's, plus the final ones."""
        points = 0 if self.every == 0 else -(-episodes // self.every)
        return points * self.episodes + self.final_episodes


ThesisTable = Literal["4.1", "4.2"]


class RankSpec(Strict):
    """A ranked study (sensecost.report.readings, docs/readings.md): the spec's points are
    settings, each read under every protocol; the screen scores them against the thesis'
    table cells in units of noise (sensecost.report.score), and every setting within noise
    of the best is confirmed on other specs at fresh seeds (another root seed)."""

    top: int = Field(
        8,
        ge=1,
        le=40,
        description="At least this many of the best settings are confirmed (by their best "
        "unit's screen score); more when more are within noise of the best, up to "
        "confirm_max.",
    )
    confirm_max: int = Field(
        24,
        ge=1,
        le=80,
        description="The most settings confirmed; the report says when the cap left out "
        "settings within noise of the best.",
    )
    confirm: list[str] = Field(
        default_factory=list,
        max_length=20,
        description="Specs (names in the same folder, without .yaml) to rerun with each "
        "confirmed setting as overrides; their report blocks say which facts are checked.",
    )
    confirm_seeds: int = Field(
        20,
        ge=2,
        le=limits.MAX_SEEDS,
        description="Seeds of every confirmation run (the thesis' 20 by default).",
    )
    confirm_root_seed: int | None = Field(
        None,
        ge=0,
        description="Root seed of the confirmation runs (default: the screen's plus one); "
        "it must differ from the screen's, so that the two share no seed.",
    )
    protocols: list[Literal["final", "train", "run"]] = Field(
        default_factory=lambda: ["final", "train", "run"],
        min_length=1,
        description="The protocols each setting is read under (sensecost.report.score): "
        "final greedy evaluation, last 100 training episodes, mean of the greedy "
        "evaluations over the run.",
    )
    replicates: list[Annotated[int, Field(ge=0)]] = Field(
        default_factory=list,
        max_length=5,
        description="Root seeds at which the whole study (screen, then confirmation at the "
        "next root seed) is run again; a factor is identified only at the same level in "
        "every replicate.",
    )
    resamples: int = Field(
        1000, ge=100, le=20000, description="Bootstrap resamples of the seeds, per stage."
    )
    map_variants: bool = Field(
        True,
        description="Hypothesis H3: rerun the closest setting with every stochastic map "
        "replaced by its alternative reconstruction (every free cell stochastic).",
    )
    float32_tables: bool = Field(
        True,
        description="Hypothesis H2 (its second half): rerun the closest setting's "
        "confirmation with every agent's tables in float32 (agents.*.precision: float32).",
    )
    explain: list[str] = Field(
        default_factory=list,
        max_length=20,
        description="Contrasts to measure and report, as 'env/agent/metric' (a summary "
        "metric, e.g. zigzag2/ours/success): how the metric moves with each swept factor.",
    )

    @field_validator("explain")
    @classmethod
    def _targets(cls, value: list[str]) -> list[str]:
        for item in value:
            if item.count("/") != 2 or not all(item.split("/")):
                raise ValueError(f"explain entry {item!r}: write env/agent/metric")
        return value


class ReportSpec(Strict):
    """What results/README.md says about an experiment beyond its generic outputs: the
    thesis table it reproduces and the thesis claims it checks (sensecost.report.claims).
    A spec without a report block gets no thesis text anywhere."""

    title: str = Field(
        "",
        max_length=200,
        description="Heading of the experiment's section in results/README.md (default: "
        "the spec's description, else its name).",
    )
    order: int | None = Field(
        None,
        ge=0,
        description="Position of the section in results/README.md, lower first; sections "
        "without one follow, by spec file name.",
    )
    thesis_table: ThesisTable | list[ThesisTable] | None = Field(
        None,
        description="The thesis table(s) the spec reproduces, '4.1' (cliff) or '4.2' "
        "(zigzag); their values are in sensecost/data/thesis_values.csv, and every cell is "
        "checked against ours under both protocols (final greedy, last training episodes).",
    )
    claims: list[str] = Field(
        default_factory=list,
        description="Ids of the thesis claims checked on this experiment "
        "(sensecost.experiment.claim_ids.CLAIM_IDS).",
    )
    baseline: str | None = Field(
        "q",
        description="Agent label the claims compare against (the thesis' Q-learning "
        "baseline); null when the spec has none.",
    )
    method: str | None = Field(
        "ours", description="Agent label of the thesis' method (the skip agent)."
    )
    envs: list[str] | None = Field(
        None,
        description="Env labels the claims are checked on (default: every env of the spec).",
    )
    rank: RankSpec | None = Field(
        None,
        description="Rank the spec's points by the thesis' facts and confirm the best on "
        "other specs (a study of which setting the thesis ran; docs/readings.md).",
    )
    obs_costs: list[Annotated[float, Field(ge=0.0, le=limits.MAX_COST)]] | None = Field(
        None,
        max_length=20,
        description="Prices per observation at which costs.csv gives every agent's costed "
        "return (default: 0 and every cost an agent of the spec pays or is paid).",
    )

    @field_validator("thesis_table", mode="before")
    @classmethod
    def _table_names(cls, value):
        """YAML reads an unquoted 4.1 as a number; the table is named by its string."""
        if isinstance(value, list):
            return [f"{v:.1f}" if isinstance(v, float) else v for v in value]
        return f"{value:.1f}" if isinstance(value, float) else value

    @field_validator("claims")
    @classmethod
    def _known_claims(cls, value: list[str]) -> list[str]:

        unknown = [c for c in value if c not in CLAIM_IDS]
        if unknown:
            raise ValueError(
                f"unknown claim id(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(CLAIM_IDS)}"
            )
        if len(set(value)) != len(value):
            raise ValueError("claims lists an id twice")
        return value

    @property
    def tables(self) -> list[str]:
        """The thesis tables as a list ([] without one)."""
        if self.thesis_table is None:
            return []
        return [self.thesis_table] if isinstance(self.thesis_table, str) else self.thesis_table

    @property
    def checks_thesis(self) -> bool:
        """Whether the block asks for any thesis check (claims or a table)."""
        return bool(self.claims or self.tables)


class Spec(Strict):
    """An experiment: envs x agents x seeds (x sweep points)."""

    name: str = Field(description=f"Output folder results/<name>/; {NAME_RULE}.")
    description: str = Field("", description="Free text, copied into the manifest.")
    episodes: int = Field(
        10_000,
        ge=1,
        le=limits.MAX_EPISODES,
        description="Training episodes per run (the thesis: 10k).",
    )
    seeds: int | list[Annotated[int, Field(ge=0, le=limits.MAX_SEED_INDEX)]] = Field(
        20,
        description="How many seeds (indices 0..n-1), or an explicit list of indices (the "
        "thesis: 'averaged results over 20 random seeds').",
    )
    root_seed: int = Field(
        0, ge=0, le=limits.MAX_SEED_INDEX, description="Root of every run's SeedSequence."
    )
    max_steps: int = Field(
        DEFAULT_MAX_STEPS,
        ge=1,
        le=limits.MAX_STEPS,
        description="Time limit in environment steps (the thesis: 100); envs may override it.",
    )
    gamma: Probability = Field(
        DEFAULT_GAMMA, description="Discount factor (the thesis: 1); agents may override it."
    )
    alpha: float = Field(
        DEFAULT_ALPHA,
        gt=0.0,
        le=1.0,
        description="Learning rate; the thesis gives none. Agents may override it.",
    )
    epsilon: EpsilonSpec = Field(default_factory=EpsilonSpec)
    eval: EvalSpec = Field(default_factory=EvalSpec)
    envs: list[EnvSpec] = Field(
        min_length=1,
        max_length=limits.MAX_ENVS,
        description="Env entries; a plain string is short for {id: <string>}, and "
        "{random: {...}} expands into a family of random maps.",
    )
    agents: dict[str, AgentSpec] = Field(
        min_length=1, max_length=limits.MAX_AGENTS, description="Agents by label."
    )
    sweep: dict[str, list[Any]] | None = Field(
        None, description="Dotted field path -> values; the grid is their cross product."
    )
    variants: dict[str, dict[str, Any]] | None = Field(
        None,
        description="Named points, each a mapping of dotted field path -> value "
        "(``agents.*.x`` sets x on every agent): one factor at a time, where a sweep "
        "would be a cross product. Exclusive with sweep.",
    )
    report: ReportSpec | None = Field(
        None,
        description="What results/README.md says about the experiment: its thesis table "
        "and claims (ReportSpec); without it, no thesis text.",
    )

    @field_validator("name")
    @classmethod
    def _safe_name(cls, value: str) -> str:
        return check_name(value, "experiment name")

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, value):
        if isinstance(value, int):
            if not 1 <= value <= limits.MAX_SEEDS:
                raise ValueError(f"seeds must be between 1 and {limits.MAX_SEEDS:,}")
        elif not value or len(set(value)) != len(value):
            raise ValueError("an explicit seed list must be non-empty without repeats")
        elif len(value) > limits.MAX_SEEDS:
            raise ValueError(f"at most {limits.MAX_SEEDS:,} seeds")
        return value

    @field_validator("envs", mode="before")
    @classmethod
    def _env_strings(cls, value):
        """Strings are short for {id: ...}; {random: {...}} expands into its maps."""
        if not isinstance(value, list):
            return value
        out = []
        for v in value:
            if isinstance(v, str):
                out.append({"id": v})
            elif isinstance(v, dict) and set(v) == {"random"}:
                family = RandomFamilySpec.model_validate(v["random"])
                out.extend({"id": env_id} for env_id in family.env_ids())
            else:
                out.append(v)
            if len(out) > limits.MAX_ENVS:
                raise ValueError(f"at most {limits.MAX_ENVS:,} envs in one spec")
        return out

    @field_validator("agents")
    @classmethod
    def _agent_names(cls, value: dict[str, AgentSpec]):
        for name in value:
            check_name(name, "agent name")
        return value

    @field_validator("sweep")
    @classmethod
    def _sweep_lists(cls, value):
        if value is not None:
            if not value:
                raise ValueError("sweep is empty; give at least one field path")
            size = 1
            for path, values in value.items():
                if not values:
                    raise ValueError(f"sweep list for {path!r} is empty")
                kinds: dict[str, Any] = {}  # kind -> its first value
                for v in values:
                    kind = _sweep_kind(v)
                    if kind is not None:
                        kinds.setdefault(kind, v)
                if len(kinds) > 1:
                    raise ValueError(
                        f"sweep list for {path!r} mixes {' and '.join(kinds)} "
                        f"({', '.join(map(_shown, kinds.values()))}); the values of one sweep "
                        f"axis must be of one type: {SWEEP_TYPES}"
                    )
                seen = {}
                for v in values:
                    key = _sweep_key(v)
                    if key in seen:
                        raise ValueError(
                            f"sweep list for {path!r} repeats the value {v!r} (as "
                            f"{seen[key]!r}); each point must be distinct"
                        )
                    seen[key] = v
                size *= len(values)
            if size > limits.MAX_POINTS:
                raise ValueError(
                    f"the sweep grid has {size:,} points; the limit is {limits.MAX_POINTS:,}"
                )
        return value

    @field_validator("variants")
    @classmethod
    def _variant_names(cls, value):
        if value is not None:
            if not value:
                raise ValueError("variants is empty; give at least one named variant")
            if len(value) > limits.MAX_POINTS:
                raise ValueError(f"at most {limits.MAX_POINTS:,} variants")
            for name in value:
                check_name(name, "variant name")
        return value

    @model_validator(mode="after")
    def _whole_spec(self) -> Spec:
        if self.sweep and self.variants:
            raise ValueError("a spec has either a sweep (a grid) or variants (named points)")
        labels = [e.label for e in self.envs]
        dupes = sorted({x for x in labels if labels.count(x) > 1})
        if dupes:
            raise ValueError(f"env labels must be unique; repeated: {', '.join(dupes)}")
        runs = len(self.envs) * len(self.agents) * len(self.seed_indices)
        if runs > limits.MAX_RUNS:
            raise ValueError(
                f"{runs:,} runs (envs x agents x seeds); the limit is {limits.MAX_RUNS:,}"
            )
        if runs * self.episodes > limits.MAX_TOTAL_EPISODES:
            raise ValueError(
                f"{runs:,} runs of {self.episodes:,} episodes; the limit is "
                f"{limits.MAX_TOTAL_EPISODES:,} training episodes per spec"
            )
        greedy = self.eval.greedy_episodes(self.episodes)
        if greedy > limits.MAX_EVAL_EPISODES:
            raise ValueError(
                f"eval asks for {greedy:,} greedy episodes per run; the limit is "
                f"{limits.MAX_EVAL_EPISODES:,} (raise eval.every or lower eval.episodes)"
            )
        self._check_reachable()
        return self

    @model_validator(mode="after")
    def _report_refs(self) -> Spec:
        """The report block names agents and envs of this spec."""
        r = self.report
        if r is None or not r.checks_thesis:
            return self
        for role in ("baseline", "method"):
            label = getattr(r, role)
            if label is not None and label not in self.agents:
                raise ValueError(
                    f"report.{role} {label!r} is not an agent of the spec; agents: "
                    f"{', '.join(self.agents)} (or null)"
                )
        labels = [e.label for e in self.envs]
        missing = [e for e in r.envs or [] if e not in labels]
        if missing:
            shown = ", ".join(labels[:12]) + (", ..." if len(labels) > 12 else "")
            raise ValueError(
                f"report.envs names {', '.join(map(repr, missing))}, not env(s) of the "
                f"spec; envs: {shown}"
            )
        return self

    def _check_reachable(self) -> None:
        """Every env's goal can be reached within its time limit (else no agent can ever
        succeed, and the DP limits are meaningless)."""

        for env in self.resolved_envs():
            if not env.is_grid:
                continue
            if shortest_path(env.mdp(), horizon=env.max_steps) is None:
                raise ValueError(
                    f"env {env.label!r}: no goal can be reached from the start within "
                    f"max_steps = {env.max_steps} steps"
                )

    @property
    def seed_indices(self) -> list[int]:
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)

    def resolved_envs(self) -> list[EnvSpec]:
        """The envs with their time limit and slip filled in."""
        return [e.resolve(self.max_steps) for e in self.envs]

    def resolved_agents(self) -> dict[str, AgentSpec]:
        """The agents with gamma, alpha and epsilon filled in and normalised by kind."""
        return {
            name: a.resolve(gamma=self.gamma, alpha=self.alpha, epsilon=self.epsilon)
            for name, a in self.agents.items()
        }


class RunConfig(Strict):
    """Everything one run computes from: resolved env and agent, episodes, evaluation,
    and its seed (root seed, env identity, seed index; never a label)."""

    env: EnvSpec
    agent: AgentSpec
    episodes: int
    eval: EvalSpec
    root_seed: int
    seed_index: int

    def canonical(self) -> dict:
        """JSON data of what the run computes; labels excluded."""
        return {
            "env": self.env.config(),
            "agent": self.agent.model_dump(mode="json"),
            "episodes": self.episodes,
            "eval": self.eval.model_dump(mode="json"),
            "seed": {"root": self.root_seed, "env": self.env.identity(), "index": self.seed_index},
        }

    def key(self, kernel_version: str) -> str:
        """The run's cache key: sha256 of its canonical dump and the kernel version."""
        blob = json.dumps({"run": self.canonical(), "kernel": kernel_version}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()
