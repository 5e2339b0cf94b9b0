"""A spec resolved into its runs and the results folder they go to: ``Plan``, ``plan``,
``output_folder`` and ``replan`` (the plan that wrote a results folder)."""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from sensecost.agents.spec import FIELD_KINDS
from sensecost.core import limits
from sensecost.experiment.load import (
    SpecError,
    SweepPoint,
    describe_overrides,
    load_spec,
    read_yaml,
)
from sensecost.experiment.matrix import RunTask, expand

DEFAULT_OUT = Path("results")


@dataclass
class Plan:
    """A spec resolved into its sweep points, and where its outputs go; its tasks are
    built on first use (``tasks``), so a dry run or ``validate`` only counts them."""

    spec_file: Path
    points: list[SweepPoint]
    out_dir: Path
    overrides: dict
    #: sha256 of the spec file's bytes as they were planned (not as they are later).
    spec_sha256: str = ""
    #: The file the user named, when the plan was rebuilt from a results folder's
    #: ``spec.yaml`` (``replan``); else the spec file itself.
    origin: Path | None = None
    #: Whether the outputs include the figures; False for folders that no report shows
    #: (the readings study's confirmations, replicates and map variants): their tables
    #: and manifest are written, their figures are not drawn.
    figures: bool = True
    _tasks: list[RunTask] | None = field(default=None, repr=False)

    @property
    def tasks(self) -> list[RunTask]:
        """Every run of every point, in a stable order (``matrix.expand``)."""
        if self._tasks is None:
            self._tasks = expand(self.points)
        return self._tasks

    @property
    def n_runs(self) -> int:
        """Runs over every point (a run shared by two points counts twice), not built."""
        return sum(_point_runs(pt) for pt in self.points)

    def iter_keys(self):
        """The cache key of every task, one point's tasks at a time."""
        if self._tasks is not None:
            yield from (t.key for t in self._tasks)
            return
        for point in self.points:
            yield from (t.key for t in expand([point]))

    @property
    def name(self) -> str:
        return self.points[0].spec.name

    @property
    def has_sweep(self) -> bool:
        return bool(self.points[0].spec.sweep)

    @property
    def source(self) -> Path:
        """The spec file the user named (``origin``, else ``spec_file``)."""
        return self.origin if self.origin is not None else self.spec_file


#: The resolved spec a results folder holds beside its outputs (``resolved_spec_text``).
SPEC_FILE = "spec.yaml"


def resolved_spec(p: Plan) -> dict:
    """The plan's spec as plain data: overrides applied, every default filled in, and
    for each agent only the fields that apply to its kind; it validates and expands to
    the very same runs (keys) and sweep points."""
    base = p.points[0].base or p.points[0].spec
    data = base.model_dump(mode="json")
    for agent in data.get("agents", {}).values():
        for name, kinds in FIELD_KINDS.items():
            if agent.get("kind") not in kinds:
                agent.pop(name, None)
    return data


def resolved_spec_text(p: Plan) -> str:
    """``resolved_spec`` as the YAML of a results folder's ``spec.yaml``."""
    head = (
        f"# The resolved spec of {p.name} (overrides applied, defaults filled in);\n"
        f"# 'sensecost run {SPEC_FILE}' in this folder reruns exactly these runs.\n"
    )
    return head + yaml.safe_dump(resolved_spec(p), sort_keys=False, allow_unicode=True)


def output_folder(name: str, overrides: dict, sweep: dict | None = None) -> str:
    """The results folder name of a spec run with ``overrides``: the spec's name alone
    without overrides, else ``name+key=value+...`` (safe characters only; a hash when
    long), so a quick or overridden run never writes into the spec's own results."""
    if not overrides and not sweep:
        return name
    tag = describe_overrides(overrides, sweep)
    safe = re.sub(r"[^A-Za-z0-9_.,=+-]+", "-", tag).strip("-")
    exact = hashlib.sha256(tag.encode()).hexdigest()
    if len(name) + 1 + len(safe) > 100:
        safe = "overrides-" + exact[:12]
    elif safe != tag:  # characters were replaced: the exact value decides the name too
        safe = f"{safe}-{exact[:8]}"
    return f"{name}+{safe}"


def plan(
    spec_file: str | Path,
    *,
    out: str | Path = DEFAULT_OUT,
    episodes: int | None = None,
    seeds: int | None = None,
    overrides: dict | None = None,
    sweep: dict | None = None,
) -> Plan:
    """Validate ``spec_file`` and expand it into tasks (raises ``SpecError``).

    ``overrides`` and ``sweep`` are command-line style changes (see ``load_spec``);
    ``episodes`` and ``seeds`` are short for two overrides. An overridden plan writes to
    its own folder (``output_folder``).
    """
    spec_file = Path(spec_file)
    overrides = dict(overrides or {})
    for key, value in (("episodes", episodes), ("seeds", seeds)):
        if value is not None:
            overrides[key] = value
    before = _bytes_sha256(spec_file)
    points = load_spec(spec_file, overrides=overrides, sweep=sweep)
    if _bytes_sha256(spec_file) != before:
        raise SpecError(f"{spec_file}: the file changed while it was read; run again")
    runs = sum(_point_runs(pt) for pt in points)
    episodes = sum(_point_runs(pt) * pt.spec.episodes for pt in points)
    if runs > limits.MAX_RUNS or episodes > limits.MAX_TOTAL_EPISODES:
        raise SpecError(
            f"{spec_file}: {runs:,} runs of {episodes:,} training episodes over "
            f"{len(points):,} sweep point(s); the limits are {limits.MAX_RUNS:,} runs and "
            f"{limits.MAX_TOTAL_EPISODES:,} episodes per spec (docs/limits.md): sweep "
            "fewer values or split the spec"
        )
    folder = output_folder(points[0].spec.name, overrides, sweep)
    recorded = {**overrides, **({"sweep": sweep} if sweep else {})}
    return Plan(spec_file, points, Path(out) / folder, recorded, before or "")


def _bytes_sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None  # load_spec says what is wrong with the file


def _point_runs(point: SweepPoint) -> int:
    spec = point.spec
    return len(spec.envs) * len(spec.agents) * len(spec.seed_indices)


def replan(out_dir: str | Path, manifest: dict | None = None) -> Plan:
    """The plan that wrote ``out_dir``, from the folder alone: its ``spec.yaml`` (the
    resolved spec, overrides applied), writing into ``out_dir``; no other spec file is
    read, so moving or editing the original changes nothing here.

    Raises:
        SpecError: the folder has no manifest or no ``spec.yaml``, or they do not parse.
    """
    out_dir = Path(out_dir)
    if manifest is None:
        try:
            manifest = json.loads((out_dir / "manifest.json").read_text())
        except (OSError, ValueError) as exc:
            raise SpecError(f"{out_dir}: not a results folder (manifest.json: {exc})") from None
    spec = out_dir / SPEC_FILE
    if not spec.is_file():
        raise SpecError(
            f"{out_dir}: has no {SPEC_FILE} (written by an older sensecost); rebuild the "
            f"folder from its spec: sensecost report {manifest.get('spec_file', 'SPEC')}"
        )
    p = plan(spec, out=out_dir.parent)
    p.out_dir = out_dir
    p.overrides = dict(manifest.get("overrides") or {})
    origin = manifest.get("spec_file")
    p.origin = Path(origin) if origin else None
    return p


def check_unique_names(files) -> None:
    """Reject spec files that share one ``name`` (they would write one results folder).

    Raises:
        SpecError: naming both files and the name.
    """
    seen: dict[str, Path] = {}
    for f in files:
        try:
            data = read_yaml(Path(f))[0]
        except SpecError:
            continue  # planning the file reports what is wrong with it
        name = data.get("name") if isinstance(data, dict) else None
        if not isinstance(name, str):
            continue
        if name in seen:
            raise SpecError(
                f"{seen[name]} and {f} both have name: {name}, so both would write "
                f"results/{name}/; give one of them another name"
            )
        seen[name] = Path(f)
