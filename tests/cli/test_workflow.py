"""The researcher's workflow on the command line: overrides and sweep axes, bare spec
names and the shipped examples, the JSON Schema, --version and completion, the Dask
message, tables that never cut an id, and any env of a spec in show and solve."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import jsonschema
import pytest
import yaml
from rich.console import Console

import sensecost
from sensecost import cli as cli_module
from sensecost.envs.maps import NAMED_MAPS
from sensecost.experiment import SpecError, load_spec
from sensecost.experiment.examples import example_specs, examples_dir, find_spec, spec_folder
from sensecost.experiment.load import load_spec_data
from sensecost.experiment.schema import spec_schema
from sensecost.pipeline import plan
from sensecost.solve import solve
from tests._runner_helpers import TINY_SPEC, cli, flat, stored_keys, write_spec

REPO = Path(__file__).resolve().parents[2]

#: 1 env x 2 agents x 1 seed x 20 episodes: the smallest spec that still runs both kinds.
MINI = """\
name: mini
episodes: 20
seeds: 1
eval: {every: 10, episodes: 1, final_episodes: 2, trajectory_episodes: 1}
envs: [cliff1-stochastic]
agents:
  q: {kind: q}
  ours: {kind: skip, k_max: 3, cost: 0.01}
"""

#: Every kind of env a spec can define: an inline map, a random family, a Gymnasium env.
ENVS_SPEC = """\
name: envs
episodes: 10
seeds: 1
gamma: 0.95
max_steps: 40
envs:
  - {name: corridor, map: ["S..~.", "#.#.G"], slip: 0.3, max_steps: 30}
  - {random: {count: 2, sizes: [[4, 4], [5, 5]], seed: 3}}
  - {id: FrozenLake-v1, name: lake}
agents:
  q: {kind: q}
  ours: {kind: skip, k_max: 4, cost: 0.05, cost_mode: observation_cost, gamma: 0.9}
  k2: {kind: fixed, k: 2}
"""


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Run in an empty folder (no experiments/ there)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def narrow(monkeypatch):
    """An 80-column terminal for the CLI's tables."""
    monkeypatch.setattr(cli_module, "console", Console(width=80))


def manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


# --- 1. overrides ---------------------------------------------------------------------


def test_run_overrides_reach_the_runs_the_manifest_and_the_header(in_tmp, narrow):
    spec = write_spec(in_tmp, MINI)
    over = cli(
        "run",
        spec,
        "gamma=0.9",
        "agents.ours.k_max=5",
        "envs.cliff1-stochastic.slip=0.25",
        "--cache",
        in_tmp / "c",
        "--no-tidy",
        "--jobs",
        "1",
    )
    assert over.exit_code == 0, over.output
    text = flat(over.output)
    assert "overrides: gamma=0.9, agents.ours.k_max=5, envs.cliff1-stochastic.slip=0.25" in text
    (folder,) = (in_tmp / "results").iterdir()  # the spec's own results/mini/ is untouched
    assert folder.name.startswith("mini+")
    m = manifest(folder)
    assert m["overrides"] == {
        "gamma": 0.9,
        "agents.ours.k_max": 5,
        "envs.cliff1-stochastic.slip": 0.25,
    }
    assert m["spec"]["gamma"] == 0.9
    assert m["spec"]["agents"]["ours"]["k_max"] == 5
    assert m["spec"]["envs"][0]["slip"] == 0.25
    # the runs are those of the overridden spec, none of the plain spec's
    plain = {t.key for t in plan(spec).tasks}
    changed = {t.key for t in plan(spec, overrides=m["overrides"]).tasks}
    assert {r["key"] for r in m["runs"]} == changed and changed.isdisjoint(plain)
    assert stored_keys(in_tmp / "c") == changed


def test_override_errors_are_the_yaml_errors(in_tmp):
    spec = write_spec(in_tmp, MINI)
    in_yaml = write_spec(in_tmp, MINI.replace("seeds: 1", "seeds: 1\ngamma: 2"), "bad.yaml")
    from_file = cli("run", in_yaml, "--dry-run")
    from_cli = cli("run", spec, "gamma=2", "--dry-run")
    assert from_file.exit_code == from_cli.exit_code == 2
    expected = "field 'gamma': Input should be less than or equal to 1 (got 2)"
    assert expected in flat(from_file.output) and expected in flat(from_cli.output)
    assert "Traceback" not in from_cli.output

    wrong_kind = cli("run", spec, "agents.q.k_max=3", "--dry-run")
    assert wrong_kind.exit_code == 2
    expected = "k_max applies only to kind 'skip', 'temporl' or 'atm', not to 'q'"
    assert expected in flat(wrong_kind.output)

    no_env = cli("run", spec, "envs.nope.slip=0.1", "--dry-run")
    assert no_env.exit_code == 2
    assert "no env 'nope'" in flat(no_env.output)
    assert "cliff1-stochastic" in flat(no_env.output)

    no_equals = cli("run", spec, "gamma", "--dry-run")
    assert no_equals.exit_code == 2 and "write KEY=VALUE" in flat(no_equals.output)

    listed = cli("run", spec, "agents.ours.k_max=1,3", "--dry-run")
    assert listed.exit_code == 2
    assert "use 'sensecost sweep SPEC KEY=V1,V2'" in flat(listed.output)

    twice = cli("run", spec, "episodes=5", "--episodes", "6", "--dry-run")
    assert twice.exit_code == 2 and "episodes is given twice" in flat(twice.output)
    assert not (in_tmp / "results").exists()

    # a spec that sweeps episodes: --episodes used to be overridden by the sweep, silently
    swept = write_spec(in_tmp, MINI + "sweep: {episodes: [5, 10]}\n", name="swept.yaml")
    clash = cli("run", swept, "--episodes", "7", "--dry-run")
    assert clash.exit_code == 2
    assert "the spec sweeps 'episodes'" in flat(clash.output)
    assert not (in_tmp / "results").exists()


def test_sweep_axes_from_the_command_line(in_tmp, narrow):
    spec = write_spec(in_tmp, MINI)
    no_axis = cli("sweep", spec, "--dry-run")
    assert no_axis.exit_code == 2 and "has no 'sweep:' section" in flat(no_axis.output)

    result = cli(
        "sweep",
        spec,
        "agents.ours.k_max=1,3",
        "gamma=0.9",
        "--cache",
        in_tmp / "c",
        "--no-tidy",
        "--jobs",
        "1",
    )
    assert result.exit_code == 0, result.output
    text = flat(result.output)
    assert "sweep axes from the command line: agents.ours.k_max=[1, 3]" in text
    assert "overrides: gamma=0.9" in text
    (folder,) = (in_tmp / "results").iterdir()
    m = manifest(folder)
    assert [p["label"] for p in m["sweep_points"]] == ["k_max=1", "k_max=3"]
    assert m["overrides"] == {"gamma": 0.9, "sweep": {"agents.ours.k_max": [1, 3]}}
    assert m["spec"]["gamma"] == 0.9
    # q is the same at both points (a shared run); ours differs: 3 distinct runs
    assert len(stored_keys(in_tmp / "c")) == 3
    # the summary table fits 80 columns with every point and env label whole
    lines = result.output.splitlines()
    table = [line for line in lines if "cliff1-stochastic" in line and "k_max=" in line]
    assert len(table) == 2 * 2  # points x agents, one line each
    assert max(len(line) for line in lines) <= 80 and "…" not in result.output


def test_sweep_replaces_an_axis_of_the_spec_even_with_one_value(in_tmp):
    spec = write_spec(in_tmp, MINI + "sweep:\n  agents.ours.k_max: [1, 2, 3]\n")
    one = cli("sweep", spec, "agents.ours.k_max=2", "--dry-run")
    assert one.exit_code == 0, one.output
    assert "sweep points: k_max=2 " in flat(one.output) + " "
    # in run, overriding a swept path says how to do it instead
    run = cli("run", spec, "agents.ours.k_max=2", "--dry-run")
    assert run.exit_code == 2 and "sweep it from the command line" in flat(run.output)
    first = cli("sweep", "gamma=1,0.9")
    assert first.exit_code == 2 and "give the spec first" in flat(first.output)


# --- 2. bare names and the shipped examples ---------------------------------------------


def test_bare_names_find_experiments_then_the_shipped_examples(in_tmp):
    (in_tmp / "experiments").mkdir()
    write_spec(in_tmp / "experiments", MINI, "mini.yaml")
    for name in ("mini", "mini.yaml", "experiments/mini.yaml"):
        assert find_spec(name) == Path("experiments/mini.yaml"), name
    # a file that exists wins over experiments/, and so does ./<name>.yaml for a bare name
    write_spec(in_tmp, MINI.replace("name: mini", "name: local"), "mini.yaml")
    assert find_spec("mini.yaml") == Path("mini.yaml")
    assert find_spec("mini") == Path("mini.yaml")
    (in_tmp / "mini.yaml").unlink()
    # not in the project: the shipped example
    assert find_spec("cliff") == examples_dir() / "cliff.yaml"
    result = cli("run", "mini", "--dry-run")
    assert result.exit_code == 0 and "experiments/mini.yaml" in flat(result.output)
    shipped = cli("run", "cliff.yaml", "--dry-run")
    assert shipped.exit_code == 0, shipped.output
    assert str(examples_dir() / "cliff.yaml") in flat(shipped.output)
    missing = cli("run", "nope", "--dry-run")
    assert missing.exit_code == 2
    assert "shipped examples: ablations, agents, atm, cliff" in flat(missing.output)
    assert "Traceback" not in missing.output


def test_examples_copies_the_shipped_specs(in_tmp):
    specs = example_specs()
    assert {p.name for p in specs} == {p.name for p in (REPO / "experiments").glob("*.yaml")}
    listed = cli("examples")
    assert listed.exit_code == 0
    for p in specs:
        assert p.stem in listed.output
    result = cli("examples", in_tmp / "mine")
    assert result.exit_code == 0, result.output
    for p in specs:
        assert (in_tmp / "mine" / p.name).read_bytes() == p.read_bytes()
    (in_tmp / "mine" / "cliff.yaml").write_text("edited")
    again = cli("examples", in_tmp / "mine")
    assert again.exit_code == 2 and "use --force" in flat(again.output)
    assert (in_tmp / "mine" / "cliff.yaml").read_text() == "edited"  # nothing overwritten
    forced = cli("examples", in_tmp / "mine", "--force")
    assert forced.exit_code == 0
    assert (in_tmp / "mine" / "cliff.yaml").read_bytes() == (
        examples_dir() / "cliff.yaml"
    ).read_bytes()


@pytest.mark.slow
def test_reproduce_outside_a_project_runs_the_shipped_examples(in_tmp, monkeypatch):
    shipped = in_tmp / "site" / "examples"
    write_spec(shipped, TINY_SPEC, "tiny.yaml")
    monkeypatch.setattr("sensecost.experiment.examples.examples_dir", lambda: shipped)
    work = in_tmp / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert spec_folder(Path("experiments")) == shipped
    assert spec_folder(Path("elsewhere")) is None
    result = cli("reproduce", "--episodes", "10", "--seeds", "1", "--jobs", "1")
    assert result.exit_code == 0, result.output
    assert "running the shipped examples" in flat(result.output)
    assert (work / "results" / "tiny+episodes=10+seeds=1" / "manifest.json").exists()


# --- 3. the JSON Schema -------------------------------------------------------------------


def test_every_example_spec_validates_against_the_printed_schema(in_tmp):
    result = cli("schema")
    assert result.exit_code == 0
    schema = json.loads(result.output)
    jsonschema.Draft7Validator.check_schema(schema)
    validator = jsonschema.Draft7Validator(schema)
    files = sorted((REPO / "experiments").glob("*.yaml"))
    assert files
    for f in files:
        errors = [e.message for e in validator.iter_errors(yaml.safe_load(f.read_text()))]
        assert errors == [], f
    written = cli("schema", "-o", in_tmp / "s.json")
    assert written.exit_code == 0
    assert json.loads((in_tmp / "s.json").read_text()) == schema


def test_the_schema_has_the_shorthands_and_rejects_what_validate_rejects():
    from sensecost.experiment.spec import Spec

    ours = jsonschema.Draft7Validator(spec_schema())
    plain = jsonschema.Draft7Validator(Spec.model_json_schema())
    short = yaml.safe_load(MINI)  # envs: [cliff1-stochastic], seeds: 1
    family = yaml.safe_load(ENVS_SPEC)
    assert ours.is_valid(short) and ours.is_valid(family)
    assert not plain.is_valid(short)  # pydantic's own schema knows no shorthand
    assert not plain.is_valid(family)

    def bad(**change):
        data = yaml.safe_load(MINI)
        for path, value in change.items():
            target = data
            *head, last = path.split("__")
            for part in head:
                target = target[part]
            target[last] = value
        return data

    for data in (
        bad(agents__q__k_max=3),  # a field of another kind
        bad(agents__ours__kind="temporl", agents__ours__cost=0.1),  # fixed by the kind
        bad(agents__ours__cost_mode="sometimes"),
        bad(gamma=1.5),
        bad(seeds=0),
        bad(seeds=[1, 1]),
        bad(envs=[{"random": {"count": 2, "sizez": [[4, 4], [5, 5]]}}]),
        bad(envs=[{"random": {"count": 2, "sizes": [[4, 4, 4], [5, 5]]}}]),
        bad(envs=[{"id": "cliff1", "slipp": 0.1}]),
        bad(epsilon={"decay": "cosine"}),
        bad(typo=1),
    ):
        assert not ours.is_valid(data), data
        with pytest.raises(SpecError):  # the runner rejects every one of them too
            load_spec_data(data, "bad.yaml")


# --- 4. packaging: --version, completion, Dask, tables ------------------------------------


def test_version_and_completion():
    from importlib.metadata import version

    result = cli("--version")
    assert result.exit_code == 0
    assert result.output.split()[:2] == ["sensecost", sensecost.__version__]
    assert sensecost.__version__ == version("sensecost")
    assert sensecost.KERNEL_VERSION in result.output
    helped = cli("--help")
    assert "--install-completion" in helped.output and "--show-completion" in helped.output


def test_backend_dask_without_dask_says_what_to_install(in_tmp, monkeypatch):
    spec = write_spec(in_tmp, MINI)
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    result = cli("run", spec, "--backend", "dask", "--cache", in_tmp / "c")
    assert result.exit_code == 2
    assert "install sensecost[dask]" in flat(result.output)
    assert "Traceback" not in result.output and "ModuleNotFoundError" not in result.output
    assert not stored_keys(in_tmp / "c")


def test_envs_prints_every_id_whole_at_80_columns(narrow):
    result = cli("envs")
    assert result.exit_code == 0
    lines = result.output.splitlines()
    assert max(len(line) for line in lines) <= 80
    for name in NAMED_MAPS:
        assert any(f"sensecost/{name}-v0" in line for line in lines), name
        assert any(f" {name} " in line for line in lines), name
    assert "sensecost/cliff1-stochastic-v0" in result.output
    assert "…" not in result.output


def test_narrow_terminals_fold_ids_and_never_cut_them(monkeypatch):
    monkeypatch.setattr(cli_module, "console", Console(width=40))
    result = cli("envs")
    assert result.exit_code == 0
    assert "…" not in result.output
    cells = "".join(
        part.strip()
        for line in result.output.splitlines()
        if line.startswith("│")
        for part in line.split("│")[-2:-1]
    )
    assert "sensecost/cliff1-stochastic-v0" in cells  # folded across lines, all there


# --- 5. any env of a spec in show and solve -------------------------------------------------


def test_show_draws_any_env_a_spec_defines(in_tmp):
    spec = write_spec(in_tmp, ENVS_SPEC)
    points = load_spec(spec)
    envs = points[0].spec.resolved_envs()
    inline = cli("show", spec, "--env", "corridor")
    assert inline.exit_code == 0, inline.output
    assert "max_steps 30, slip 0.3" in flat(inline.output)
    assert "S..~." in inline.output and "#.#.G" in inline.output
    random_map = cli("show", spec, "--env", "1")
    assert random_map.exit_code == 0
    assert envs[1].label in random_map.output
    for row in envs[1].mdp().grid:
        assert row in random_map.output.splitlines()
    lake = cli("show", spec, "--env", "lake")
    assert lake.exit_code == 0 and "max_steps 40" in lake.output
    many = cli("show", spec)
    assert many.exit_code == 2 and "choose one with --env" in flat(many.output)
    unknown = cli("show", spec, "--env", "nope")
    assert unknown.exit_code == 2 and "envs: corridor" in flat(unknown.output)
    # a named map is still a named map
    named = cli("show", "cliff1")
    assert named.exit_code == 0 and "S.PPPPPP.G" in named.output


def test_solve_uses_the_spec_horizon_and_the_agent_objective(in_tmp):
    spec = write_spec(in_tmp, ENVS_SPEC)
    s = load_spec(spec)[0].spec
    corridor = s.resolved_envs()[0]
    agents = s.resolved_agents()

    def solved(*args):
        result = cli("solve", spec, "--env", "corridor", "--json", *args)
        assert result.exit_code == 0, result.output
        return json.loads(result.output)

    plain = solved()
    assert plain["horizon"] == 30 and plain["gamma"] == 0.95  # the env's and the spec's
    ours = solved("--agent", "ours")
    objective = agents["ours"].objective()
    assert {k: ours[k] for k in objective} == objective
    assert objective == {"k_max": 4, "cost": 0.05, "cost_mode": "observation_cost", "gamma": 0.9}
    direct = solve(corridor.mdp(), horizon=30, **objective).to_dict()
    assert ours["optimal_total_return"] == pytest.approx(direct["optimal_total_return"])
    fixed = solved("--agent", "k2")
    assert fixed["k_max"] == 1 and fixed["cost"] == 0.0  # fixed k: its extrinsic optimum
    given = solved("--agent", "ours", "--k-max", "2", "--horizon", "12")
    assert given["k_max"] == 2 and given["horizon"] == 12 and given["cost"] == 0.05
    no_agent = cli("solve", spec, "--env", "corridor", "--agent", "nobody")
    assert no_agent.exit_code == 2 and "agents: q, ours, k2" in flat(no_agent.output)


def test_solve_picks_a_sweep_point(in_tmp):
    spec = write_spec(in_tmp, MINI + "sweep:\n  agents.ours.k_max: [1, 5]\n")
    first = cli("solve", spec, "--agent", "ours", "--json")
    assert first.exit_code == 0, first.output
    assert json.loads(first.output)["k_max"] == 1
    second = cli("solve", spec, "--agent", "ours", "--point", "k_max=5", "--json")
    assert json.loads(second.output)["k_max"] == 5
    nope = cli("solve", spec, "--agent", "ours", "--point", "k_max=9")
    assert nope.exit_code == 2 and "points: k_max=1, k_max=5" in flat(nope.output)


def test_reproduce_counts_a_run_that_points_share_once(in_tmp):
    # two variants that change nothing: 2 points, 4 tasks, 2 distinct runs
    text = MINI + "variants:\n  a: {}\n  b: {}\n"
    exp = in_tmp / "experiments"
    write_spec(exp, text, "mini.yaml")
    args = ["reproduce", "--experiments", exp, "--out", in_tmp / "r", "--cache", in_tmp / "c"]
    first = cli(*args, "--jobs", "1")
    assert first.exit_code == 0, first.output
    assert "mini: 2 runs (2 computed)" in flat(first.output)
    (in_tmp / "r" / "mini" / "manifest.json").unlink()  # outputs rebuilt, runs cached
    again = cli(*args, "--jobs", "1")
    assert again.exit_code == 0, again.output
    assert "mini: 2 runs (0 computed)" in flat(again.output)
