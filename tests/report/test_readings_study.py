"""The readings study's rules (sensecost.report.readings) and the trajectory facts of
Figure 4.3 (sensecost.report.thesis_claims), on synthetic inputs that flip each verdict."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from sensecost.envs import load_env
from sensecost.envs.actions import DOWN, RIGHT, UP
from sensecost.report import readings
from sensecost.report.claims import evaluate
from sensecost.report.thesis_claims import CLAIMS

# --- contrasts --------------------------------------------------------------------------


def _grid():
    """Four settings over two factors; ``success`` = 0.8 * (mode == obs) + 0.1 * (alpha 0.5)."""
    rows, summary = [], []
    for mode in ("skip_reward", "observation_cost"):
        for alpha in (0.1, 0.5):
            label = f"mode={mode},alpha={alpha}"
            rows.append({"setting": label, "cost_mode": mode, "alpha": alpha})
            value = 0.8 * (mode == "observation_cost") + 0.1 * (alpha == 0.5)
            summary.append({"point": label, "env": "zz", "agent": "ours", "success": value})
    return pd.DataFrame(summary), pd.DataFrame(rows)


def test_contrasts_give_level_means_and_paired_differences():
    summary, frame = _grid()
    c = readings.contrasts(summary, frame, "zz", "ours", "success", ["cost_mode", "alpha"])
    mode = c[c["factor"] == "cost_mode"].set_index("level")
    assert mode.loc["skip_reward", "mean"] == pytest.approx(0.05)
    assert mode.loc["observation_cost", "mean"] == pytest.approx(0.85)
    assert mode.loc["observation_cost", "paired"] == pytest.approx(0.8)
    assert mode.loc["observation_cost", "pairs"] == 2
    assert mode.loc["skip_reward", "paired"] == pytest.approx(0.0)
    alpha = c[c["factor"] == "alpha"].set_index("level")
    assert alpha.loc[0.5, "paired"] == pytest.approx(0.1)
    assert c[c["factor"] == "cost_mode"]["spread"].iloc[0] == pytest.approx(0.8)


def test_the_explanation_names_the_factor_that_moves_the_metric_most():
    summary, frame = _grid()
    c = readings.contrasts(summary, frame, "zz", "ours", "success", ["cost_mode", "alpha"])
    text = readings.explain_contrast(c, "success")
    assert text.startswith("success moves most with cost_mode")
    assert "observation_cost changes it by 0.80 against skip_reward" in text
    assert "the means are 0.85 and 0.05" in text and "next is alpha (effect 0.10)" in text
    # flip: make alpha the stronger factor
    summary["success"] = [
        0.1 * (m == "observation_cost") + 0.9 * (a == 0.5)
        for m, a in zip(frame["cost_mode"], frame["alpha"], strict=True)
    ]
    c = readings.contrasts(summary, frame, "zz", "ours", "success", ["cost_mode", "alpha"])
    assert readings.explain_contrast(c, "success").startswith("success moves most with alpha")
    assert readings.explain_contrast(c.iloc[0:0], "x") == "no setting measured x."


def test_a_factor_confounded_by_missing_settings_is_not_called_an_effect():
    # 'b' exists at True only where 'a' is on (as the baseline's cost_in_q exists only
    # under observation_cost): its level means differ, its paired effect is zero
    rows, summary = [], []
    for a, b in [(False, False), (True, False), (True, True)]:
        label = f"a={a},b={b}"
        rows.append({"setting": label, "a": a, "b": b})
        summary.append({"point": label, "env": "e", "agent": "x", "m": 1.0 * a})
    c = readings.contrasts(pd.DataFrame(summary), pd.DataFrame(rows), "e", "x", "m", ["a", "b"])
    eff = readings.effects(c)
    assert eff["a"] == pytest.approx(1.0) and eff["b"] == pytest.approx(0.0)
    spread_b = c[c["factor"] == "b"]["spread"].iloc[0]
    assert spread_b == pytest.approx(0.5)  # the confounded marginal difference
    assert readings.explain_contrast(c, "m").startswith("m moves most with a")


def test_setting_overrides_skip_agents_the_spec_does_not_have():
    row = pd.Series(
        {
            "agents.*.cost_mode": "observation_cost",
            "agents.q.cost_in_q": True,
            "agents.ours.skip_bootstrap": "j_max",
            "alpha": np.float64(0.5),
        }
    )
    over = readings.setting_overrides(row, list(row.index), ["ours"])
    assert over == {
        "agents.*.cost_mode": "observation_cost",
        "agents.ours.skip_bootstrap": "j_max",
        "alpha": 0.5,
    }
    assert type(over["alpha"]) is float
    assert "agents.q.cost_in_q" in readings.setting_overrides(row, list(row.index), ["q", "ours"])


# --- Figure 4.3b and 4.3c ---------------------------------------------------------------


class _Fake:
    """A results object with a summary, a runs frame and recorded trajectories."""

    def __init__(self, env, records, visits, success=1.0, gamma=1.0):
        seeds = sorted(records)
        self.manifest = {"spec": {"report": {"baseline": "q", "method": "ours"}}}
        self.summary = pd.DataFrame(
            [
                {
                    "point": "",
                    "env": env,
                    "agent": "ours",
                    "success": success,
                    "success_ci_low": success,
                    "success_ci_high": success,
                    "gamma": gamma,
                }
            ]
        )
        self.curves = pd.DataFrame(columns=["point", "env", "agent", "episode", "mean"])
        self.runs = pd.DataFrame({"point": "", "env": env, "agent": "ours", "seed": seeds})
        self._records, self._visits = records, visits

    def records(self, point, env, agent, seed):
        return np.asarray(self._records[seed], dtype=np.int64).reshape(-1, 5)

    def visits(self, point, env, agent, seed):
        return self._visits[seed]


def _cliff1_opening(second_k, first_k=5):
    start = int(load_env("cliff1").start_states[0])
    return [(0, start, UP, first_k, 5), (0, 0, RIGHT, second_k, second_k), (0, 7, RIGHT, 2, 2)]


def test_fig43b_accepts_the_up_skips_tied_at_gamma_1_and_only_x5_below_it():
    empty = np.zeros(60, dtype=np.int64)
    longer = {0: _cliff1_opening(7, 6), 1: _cliff1_opening(7, 7), 2: _cliff1_opening(7, 6)}
    # at gamma 1, UP x6 and x7 stop at the wall in the corner: equal in value to UP x5
    v = evaluate(
        CLAIMS["fig4.3b-trajectory"], _Fake("cliff1", longer, dict.fromkeys(longer, empty))
    )
    assert v.verdict is True and "x5/6/7" in v.sentence
    # discounted, the wasted steps cost: only UP x5 is the figure's move
    fake = _Fake("cliff1", longer, dict.fromkeys(longer, empty), gamma=0.99)
    v = evaluate(CLAIMS["fig4.3b-trajectory"], fake)
    assert v.verdict is False and v.evidence["up_skips"] == [5]


def test_fig43b_holds_when_most_seeds_open_with_up5_then_skip7_at_the_corner():
    empty = np.zeros(60, dtype=np.int64)
    good = {0: _cliff1_opening(7), 1: _cliff1_opening(7), 2: _cliff1_opening(6)}
    v = evaluate(CLAIMS["fig4.3b-trajectory"], _Fake("cliff1", good, dict.fromkeys(good, empty)))
    assert v.verdict is True and v.evidence["matching"] == 2 and v.evidence["seeds"] == 3
    bad = {0: _cliff1_opening(6), 1: _cliff1_opening(6), 2: _cliff1_opening(7)}
    v = evaluate(CLAIMS["fig4.3b-trajectory"], _Fake("cliff1", bad, dict.fromkeys(bad, empty)))
    assert v.verdict is False and "1 of 3 seeds" in v.sentence
    other = evaluate(CLAIMS["fig4.3b-trajectory"], _Fake("cliff2", good, {}))
    assert other.verdict is None  # no cliff1 in the experiment


def _stochastic_case(k_stoch, k_det, far, near, success=1.0):
    mdp = load_env("cliff1-stochastic")
    h, w = mdp.shape
    stoch = int(np.flatnonzero(mdp.stochastic)[0])
    det = int(np.flatnonzero(~mdp.stochastic & ~mdp.absorbing)[0])
    rec = [(0, stoch, RIGHT, k_stoch, 1), (0, det, DOWN, k_det, 1)]
    visits = np.zeros((h, w), dtype=np.int64)
    visits[2, w - 1] = far
    visits[2, w - 2] = near
    return _Fake("cliff1-stochastic", {0: rec}, {0: visits.ravel()}, success)


def test_fig43c_needs_the_goal_shorter_stochastic_skips_and_the_far_column():
    claim = CLAIMS["fig4.3c-stochastic"]
    assert evaluate(claim, _stochastic_case(2, 5, 9, 1)).verdict is True
    assert evaluate(claim, _stochastic_case(5, 2, 9, 1)).verdict is False  # longer skips
    assert evaluate(claim, _stochastic_case(2, 5, 1, 9)).verdict is False  # near column
    low = evaluate(claim, _stochastic_case(2, 5, 9, 1, success=0.2))
    assert low.verdict is False and "success" in low.sentence
    assert not math.isnan(low.evidence["mean_k_stochastic"])


# --- the whole study, end to end -----------------------------------------------------------

SCREEN = """\
name: screen
episodes: 1000
seeds: 4
root_seed: {root}
eval: {{every: 50, episodes: 2, final_episodes: 5, trajectory_episodes: 2}}
envs: [cliff1, cliff1-stochastic]
agents:
  q: {{kind: q, cost_mode: observation_cost, cost_in_q: false}}
  ours: {{kind: skip, cost_mode: observation_cost, cost_in_q: true, skip_bootstrap: q}}
sweep:
  alpha: [0.5, 0.001]
  agents.*.cost_mode: [skip_reward, observation_cost]
report:
  thesis_table: "4.1"
  rank: {{top: 1, confirm: [mini], confirm_seeds: 6, resamples: 200, protocols: [final, run],
          map_variants: {variants}, float32_tables: {variants},
          explain: [cliff1/ours/success]}}
"""

MINI = """\
name: mini
episodes: 1000
seeds: 4
eval: {every: 50, episodes: 2, final_episodes: 5, trajectory_episodes: 2}
envs: [cliff1, cliff1-stochastic]
agents:
  q: {kind: q, cost_mode: observation_cost, cost_in_q: false}
  ours: {kind: skip, cost_mode: observation_cost, cost_in_q: true, skip_bootstrap: q}
report:
  thesis_table: "4.1"
  claims: [fig4.3b-trajectory, faster-than-q]
"""


def _study(tmp_path, root, variants="false", study=True):
    from typer.testing import CliRunner

    from sensecost.cli import app

    exp = tmp_path / "experiments"
    exp.mkdir(parents=True, exist_ok=True)
    (exp / "screen.yaml").write_text(SCREEN.format(root=root, variants=variants))
    (exp / "mini.yaml").write_text(MINI)
    out, cache = tmp_path / "results", tmp_path / "cache"
    args = ["reproduce", "--experiments", str(exp), "--out", str(out), "--cache", str(cache)]
    result = CliRunner().invoke(app, [*args, "--jobs", "1", "--study" if study else "--no-study"])
    return result, out, args


@pytest.mark.slow
def test_the_study_scores_confirms_on_fresh_seeds_and_reports(tmp_path):
    from typer.testing import CliRunner

    from sensecost.cli import app

    result, out, args = _study(tmp_path, 0, variants="true")
    assert result.exit_code == 0, result.output
    folder = out / "screen"
    units = pd.read_csv(folder / "units.csv")
    # 4 settings, each under the 2 protocols the block asks for
    assert len(units) == 8 and set(units["protocol"]) == {"final", "run"}
    assert units["within_noise"].any()
    confirmed = pd.read_csv(folder / "confirmed.csv")
    near = set(units.loc[units["within_noise"], "setting"])
    assert set(confirmed["setting"]) == near  # every setting within noise, under the cap
    # the confirmation shares no run with the screen: another root seed, at its own seeds
    screen_keys = set(pd.read_csv(folder / "runs.csv")["key"])
    for runs in folder.glob("confirm-*/mini/runs.csv"):
        conf = pd.read_csv(runs)
        assert not screen_keys & set(conf["key"])
        assert sorted(set(conf["seed"])) == list(range(6))
    study = (folder / "study.md").read_text()
    assert "0 of their runs are the screen's" in study
    assert "Closest under rule R" in study and "H3, the maps" in study
    factors = pd.read_csv(folder / "factors.csv")
    assert set(factors["factor"]) == {"alpha", "agents.*.cost_mode", "protocol"}
    for r in factors.to_dict("records"):
        assert r["identified"] == (
            r["confirm_share"] >= 0.9 and (r["compared"] or r["screen_share"] >= 0.9)
        )
    assert (folder / "variant-maps" / "mini" / "manifest.json").exists()
    # H2's float32 half: the closest setting rerun with float32 tables, scored beside it
    f32 = pd.read_csv(folder / "float32" / "mini" / "runs.csv")
    assert set(f32["precision"]) == {"float32"} and set(f32["seed"]) == set(range(6))
    hyp = pd.read_csv(folder / "hypotheses.csv")
    assert set(hyp.loc[hyp["factor"] == "agents.*.precision", "what"]) == {
        "cliff1 float32", "cliff1-stochastic float32"
    }  # fmt: skip
    assert "H2, float32: with every agent's Q and J stored in float32" in study
    # the screen's own folder has its figures; confirmations and map variants, which no
    # report shows, have their tables and manifests but no figures
    assert (folder / "final.png").exists()
    unshown = [*folder.glob("confirm-*/mini"), folder / "variant-maps" / "mini"]
    assert unshown and all((f / "summary.csv").exists() for f in unshown)
    assert not [png for f in unshown for png in f.glob("*.png")]
    assert all(not json.loads((f / "manifest.json").read_text())["outputs"]["figures"]
               for f in unshown)  # fmt: skip
    readme = (out / "README.md").read_text()
    assert "Answers, one per factor" in readme
    # a second reproduce computes nothing and rewrites no file
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    again = CliRunner().invoke(app, [*args, "--jobs", "1"])
    assert again.exit_code == 0, again.output
    after = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    assert after == before


@pytest.mark.slow
def test_replicates_rerun_the_whole_study_and_need_every_one_to_agree(tmp_path):
    from typer.testing import CliRunner

    from sensecost.cli import app

    exp = tmp_path / "experiments"
    exp.mkdir()
    text = SCREEN.format(root=0, variants="false").replace(
        "resamples: 200,", "resamples: 200, replicates: [4],"
    )
    (exp / "screen.yaml").write_text(text)
    (exp / "mini.yaml").write_text(MINI)
    out = tmp_path / "results"
    args = ["reproduce", "--experiments", str(exp), "--out", str(out)]
    result = CliRunner().invoke(
        app, [*args, "--cache", str(tmp_path / "c"), "--jobs", "1", "--study"]
    )
    assert result.exit_code == 0, result.output
    folder = out / "screen"
    assert (folder / "replicate-4" / "manifest.json").exists()
    assert (folder / "replicate-4" / "confirm-1" / "mini" / "manifest.json").exists()
    factors = pd.read_csv(folder / "factors.csv")
    for r in factors.to_dict("records"):
        same = r["level_0"] == r["level_4"]
        assert r["identified"] == (r["identified_0"] and r["identified_4"] and same)
    study = (folder / "study.md").read_text()
    assert "0 runs shared between them" in study and "At root seeds 4 and 5" in study
    # a replicate on a root seed the study already uses is refused
    (exp / "screen.yaml").write_text(text.replace("replicates: [4]", "replicates: [1]"))
    result = CliRunner().invoke(
        app, [*args, "--cache", str(tmp_path / "c"), "--jobs", "1", "--study"]
    )
    assert result.exit_code == 2 and "repeat a root seed" in result.output


@pytest.mark.slow
def test_the_identified_factors_agree_at_two_root_seeds(tmp_path):
    answers = []
    for root in (0, 5):
        result, out, _ = _study(tmp_path / f"root{root}", root)
        assert result.exit_code == 0, result.output
        f = pd.read_csv(out / "screen" / "factors.csv").set_index("factor")
        answers.append({k: (r["level"] if r["identified"] else None) for k, r in f.iterrows()})
    assert answers[0] == answers[1]
    # alpha 0.001 learns nothing in 1000 episodes, and under skip_reward ours stalls in
    # long skips: verdicts the seeds cannot move
    assert answers[0]["alpha"] == "0.5"
    assert answers[0]["agents.*.cost_mode"] == "observation_cost"


def test_figures_without_the_study_keep_its_published_section(tmp_path):
    result, out, _ = _study(tmp_path, 0, study=False)
    assert result.exit_code == 0, result.output
    assert "make study" in result.output
    assert not (out / "screen" / "study.md").exists()
    # once published, a reproduce without the runs keeps the section as it was
    (out / "screen").mkdir(parents=True, exist_ok=True)
    (out / "screen" / "study.md").write_text("**Answers, one per factor** (published)\n")
    result, out, _ = _study(tmp_path, 1, study=False)
    assert result.exit_code == 0, result.output
    readme = (out / "README.md").read_text()
    assert "**Answers, one per factor** (published)" in readme and "make study" in readme


def test_a_confirmation_on_the_screens_root_seed_is_refused(tmp_path):
    bad = SCREEN.replace("resamples: 200", "resamples: 200, confirm_root_seed: 3")
    exp = tmp_path / "experiments"
    exp.mkdir()
    (exp / "screen.yaml").write_text(bad.format(root=3, variants="false"))
    (exp / "mini.yaml").write_text(MINI)
    from typer.testing import CliRunner

    from sensecost.cli import app

    args = ["reproduce", "--experiments", str(exp), "--out", str(tmp_path / "r")]
    result = CliRunner().invoke(
        app, [*args, "--cache", str(tmp_path / "c"), "--jobs", "1", "--study"]
    )
    assert result.exit_code == 2, result.output
    assert "rerun the screen's seeds" in result.output
    assert "Traceback" not in result.output


def test_the_contrast_table_lists_every_factor_by_spread():
    summary, frame = _grid()
    c = readings.contrasts(summary, frame, "zz", "ours", "success", ["cost_mode", "alpha"])
    table = readings.contrast_markdown(c).splitlines()
    assert table[0].startswith("| factor | effect |")
    assert table[2].startswith("| cost_mode | 0.80 |")
    assert "observation_cost: 0.85 (0.80)" in table[2]
    assert table[3].startswith("| alpha | 0.10 |")


def test_confirmation_specs_that_miss_a_screened_map_are_refused(tmp_path):
    from typer.testing import CliRunner

    from sensecost.cli import app

    exp = tmp_path / "experiments"
    exp.mkdir()
    (exp / "screen.yaml").write_text(SCREEN.format(root=0, variants="false"))
    (exp / "mini.yaml").write_text(
        MINI.replace("envs: [cliff1, cliff1-stochastic]", "envs: [cliff1]")
    )
    args = ["reproduce", "--experiments", str(exp), "--out", str(tmp_path / "r")]
    result = CliRunner().invoke(
        app, [*args, "--cache", str(tmp_path / "c"), "--jobs", "1", "--study"]
    )
    assert result.exit_code == 2, result.output
    assert "do not give every cell the screen scores" in result.output
    assert "cliff1-stochastic" in result.output


@pytest.mark.slow
def test_a_clone_without_the_studys_runs_renders_the_same_page(tmp_path):
    # make study on one machine, make figures on a clean clone (no study runs cached):
    # the committed README must not change
    result, out, _ = _study(tmp_path, 0, study=True)
    assert result.exit_code == 0, result.output
    page = (out / "README.md").read_text()
    assert "computed by `make study`" in page
    import shutil

    shutil.rmtree(tmp_path / "cache")
    (out / "README.md").unlink()
    for f in (out / "screen").rglob("*"):  # a clone has the published files alone
        if f.is_file() and f.name not in readings.PUBLISHED:
            f.unlink()
    result, out, _ = _study(tmp_path, 0, study=False)
    assert result.exit_code == 0, result.output
    assert "make study" in result.output  # it says how to get the runs
    assert (out / "README.md").read_text() == page


def test_confirmation_specs_together_cover_the_screened_maps(tmp_path):
    from sensecost.experiment.load import SpecError, load_spec
    from sensecost.pipeline.study import check_study

    (tmp_path / "screen.yaml").write_text(
        SCREEN.format(root=0, variants="false").replace("confirm: [mini]", "confirm: [a, b]")
    )
    for name, envs in (("a", "[cliff1]"), ("b", "[cliff1-stochastic]")):
        (tmp_path / f"{name}.yaml").write_text(
            MINI.replace("name: mini", f"name: {name}").replace(
                "envs: [cliff1, cliff1-stochastic]", f"envs: {envs}"
            )
        )
    spec = load_spec(tmp_path / "screen.yaml")[0].spec
    check_study(spec, spec.report, tmp_path)  # each has half of the maps: together, all
    (tmp_path / "b.yaml").write_text(
        MINI.replace("name: mini", "name: b")
        .replace("envs: [cliff1, cliff1-stochastic]", "envs: [cliff1-stochastic]")
        .replace("  q: {kind: q, cost_mode: observation_cost, cost_in_q: false}\n", "")
        .split("report:")[0]
    )
    with pytest.raises(SpecError, match=r"they lack q \(in b\)"):
        check_study(spec, spec.report, tmp_path)
