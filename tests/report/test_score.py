"""The readings study's score and its rules (sensecost.report.score), on synthetic seeds
that flip each verdict."""

import math

import numpy as np
import pandas as pd
import pytest

from sensecost.report import score as sc


def _cells(values=(0.5, 50.0), metrics=("reward", "steps")):
    rows = [
        {"table": "4.1", "env": "m", "agent": "ours", "metric": m, "value": v, "digits": 3}
        for v, m in zip(values, metrics, strict=True)
    ]
    frame = pd.DataFrame(rows)
    frame["cell"] = frame["env"] + "/" + frame["agent"] + "/" + frame["metric"]
    return frame


def _data(per_unit: dict, cells=None, factors=None):
    """ScoreData from {unit label: (C, S) array}; factor columns from ``factors``."""
    cells = _cells() if cells is None else cells
    labels = list(per_unit)
    units = pd.DataFrame({"unit": labels, "setting": labels, "protocol": "final"})
    for name, levels in (factors or {}).items():
        units[name] = levels
    values = np.stack([np.asarray(per_unit[u], dtype=float) for u in labels])
    return sc.ScoreData(units=units, cells=cells, values=values, seeds=list(range(values.shape[2])))


def test_a_cell_z_is_the_distance_over_the_combined_standard_error():
    seeds = np.array([[0.4, 0.6, 0.4, 0.6], [50.0, 50.0, 50.0, 50.0]])
    z = sc.cell_z(_data({"a": seeds}))[0]
    sd = np.std([0.4, 0.6, 0.4, 0.6], ddof=1)
    rounding = 0.5e-3 / math.sqrt(3)
    assert z[0] == pytest.approx(0.0)
    # our mean equals the thesis' at steps: z 0 whatever the floor
    assert z[1] == pytest.approx(0.0)
    moved = seeds.copy()
    moved[0] += 0.2  # mean 0.7 against 0.5
    z = sc.cell_z(_data({"a": moved}))[0]
    se = math.sqrt(sd**2 * (1 / 4 + 1 / 20) + rounding**2)
    assert z[0] == pytest.approx(0.2 / se)


def test_a_cell_without_spread_gets_the_floor_not_an_exact_match():
    flat = np.array([[0.52] * 4, [50.0] * 4])
    z = sc.cell_z(_data({"a": flat}))[0]
    se = math.sqrt(sc.SD_FLOOR["reward"] ** 2 * (1 / 4 + 1 / 20) + (0.5e-3 / math.sqrt(3)) ** 2)
    assert z[0] == pytest.approx(0.02 / se)
    assert np.isfinite(z).all()


def test_the_score_sums_the_cells_and_ranks_the_closer_unit_first():
    near = np.array([[0.5, 0.5, 0.6, 0.4], [50.0, 52.0, 48.0, 50.0]])
    far = near + np.array([[0.3], [20.0]])
    s = sc.scores(_data({"near": near, "far": far}))
    assert s[0] < s[1]
    s = sc.scores(_data({"far": far, "near": near}))
    assert s[0] > s[1]


def test_unverifiable_cells_are_steps_below_the_fewest_decisions_of_our_map():
    cells = _cells((0.5, 4.8))
    out = sc.unverifiable_cells(cells, {("m", "ours"): 5.0})
    assert list(out["cell"]) == ["m/ours/steps"] and out["fewest"].iloc[0] == 5.0
    assert sc.unverifiable_cells(cells, {("m", "ours"): 4.0}).empty
    assert sc.unverifiable_cells(cells, {}).empty


def test_bootstrap_resamples_are_paired_and_leave_the_full_sample_score():
    rng = np.random.default_rng(0)
    a = rng.normal([[0.5], [50]], [[0.1], [5]], size=(2, 10))
    data = _data({"a": a, "b": a + np.array([[0.05], [1.0]])})
    counts = np.ones((1, 10))  # the "resample" that draws every seed once
    assert sc.bootstrap_scores(data, counts)[0] == pytest.approx(sc.scores(data))
    counts = sc.resample_counts(10, 200, seed=1)
    assert counts.shape == (200, 10) and (counts.sum(axis=1) == 10).all()
    boot = sc.bootstrap_scores(data, counts)
    assert boot.shape == (200, 2)
    # a and b see the same seeds in every resample: b's shift shows in every one
    assert (boot[:, 1] != boot[:, 0]).all()


def test_within_noise_keeps_close_units_and_drops_far_ones():
    rng = np.random.default_rng(0)
    base = rng.normal([[0.5], [50]], [[0.2], [10]], size=(2, 8))
    twin = base + rng.normal(0, [[0.05], [2]], size=(2, 8))
    far = base + np.array([[0.6], [40.0]])
    data = _data({"base": base, "twin": twin, "far": far})
    point = sc.scores(data)
    boot = sc.bootstrap_scores(data, sc.resample_counts(8, 500, seed=2))
    near = sc.within_noise(point, boot)
    assert near[int(np.argmin(point))]
    assert list(near) == [True, True, False]


def test_win_shares_count_the_resamples_each_unit_wins():
    boot = np.array([[1.0, 2.0], [3.0, 2.0], [1.0, 2.0], [1.0, 1.0]])
    shares = sc.win_shares(boot, ["a", "b"])
    # the last resample is a tie: half a win each, not a win for the first unit
    assert shares["a"] == pytest.approx(0.625) and shares["b"] == pytest.approx(0.375)
    units = pd.DataFrame({"unit": ["a", "b"], "f": ["x", "y"]})
    tied = np.ones((10, 2))  # two settings the seeds cannot tell apart
    frame = sc.identification(tied, units, ["f"]).iloc[0]
    assert frame["share"] == pytest.approx(0.5) and not frame["identified"]


def test_a_factor_is_identified_when_one_level_wins_90_percent_of_resamples():
    units = pd.DataFrame({"unit": ["x", "y", "z"], "f": ["a", "a", "b"], "g": ["1", "2", "1"]})
    # x wins 60%, y 35%, z 5%: f's level a wins 95%, g's 1 only 65%
    winners = [0] * 60 + [1] * 35 + [2] * 5
    boot = np.full((100, 3), 10.0)
    boot[np.arange(100), winners] = 1.0
    frame = sc.identification(boot, units, ["f", "g"]).set_index("factor")
    assert frame.loc["f", "identified"] and frame.loc["f", "level"] == "a"
    assert frame.loc["f", "share"] == pytest.approx(0.95)
    assert not frame.loc["g", "identified"] and frame.loc["g", "share"] == pytest.approx(0.65)
    # flip: z wins more often, and f's a falls under 90%
    winners = [0] * 60 + [1] * 25 + [2] * 15
    boot = np.full((100, 3), 10.0)
    boot[np.arange(100), winners] = 1.0
    frame = sc.identification(boot, units, ["f"]).set_index("factor")
    assert not frame.loc["f", "identified"]


def _stage(factor, level, share, levels):
    return pd.DataFrame(
        [{"factor": factor, "level": level, "share": share, "levels": levels, "identified": False}]
    )


def test_the_final_answer_needs_the_screen_when_the_confirmation_had_one_level():
    # compared at confirmation: its share decides
    ok = sc.final_verdicts(_stage("f", "a", 0.5, 2), _stage("f", "a", 0.95, 2)).iloc[0]
    assert ok["identified"] and ok["compared"]
    no = sc.final_verdicts(_stage("f", "a", 0.99, 2), _stage("f", "a", 0.85, 2)).iloc[0]
    assert not no["identified"]
    # one level confirmed: the screen's resamples must pick it too
    one = sc.final_verdicts(_stage("f", "a", 0.95, 2), _stage("f", "a", 1.0, 1)).iloc[0]
    assert one["identified"] and not one["compared"]
    weak = sc.final_verdicts(_stage("f", "a", 0.7, 2), _stage("f", "a", 1.0, 1)).iloc[0]
    assert not weak["identified"]
    other = sc.final_verdicts(_stage("f", "b", 0.95, 2), _stage("f", "a", 1.0, 1)).iloc[0]
    assert not other["identified"]


def test_paired_effects_compare_levels_with_every_other_factor_fixed():
    units = pd.DataFrame(
        {
            "unit": ["a1", "b1", "a2", "b2"],
            "protocol": ["final", "run", "final", "run"],
            "alpha": [0.1, 0.1, 0.5, 0.5],
        }
    )
    score = pd.Series({"a1": 10.0, "b1": 7.0, "a2": 20.0, "b2": 15.0})
    e = sc.paired_effects(units, score, ["protocol", "alpha"]).set_index(["factor", "level"])
    assert e.loc[("protocol", "run"), "paired"] == pytest.approx(-4.0)
    assert e.loc[("protocol", "run"), "pairs"] == 2
    assert e.loc[("alpha", 0.5), "paired"] == pytest.approx(9.0)
    assert e.loc[("protocol", "final"), "paired"] == pytest.approx(0.0)


def test_seed_values_read_every_protocol_and_the_mean_over_the_run():
    runs = pd.DataFrame(
        {
            "point": ["p", "p"],
            "env": "m",
            "agent": ["q", "other"],
            "seed": [0, 0],
            "ext_return": [1.0, 0.0],
            "decisions": [15.0, 0.0],
            "train_ext_return": [0.9, 0.0],
            "train_decisions": [16.0, 0.0],
        }
    )
    evals = pd.DataFrame(
        {
            "point": "p",
            "env": "m",
            "agent": "q",
            "seed": 0,
            "episode": [100, 200],
            "ext_return": [0.0, 1.0],
            "decisions": [100.0, 20.0],
        }
    )
    v = sc.seed_values(runs, evals, {"q": "q"}).set_index(["protocol", "metric"])["value"]
    assert v[("final", "reward")] == 1.0 and v[("train", "steps")] == 16.0
    assert v[("run", "reward")] == pytest.approx(0.5) and v[("run", "steps")] == 60.0
    assert len(v) == 6  # the agent without a role is left out


def test_score_data_needs_every_cell_of_every_unit():
    values = pd.DataFrame(
        {
            "point": "p",
            "env": "m",
            "role": "ours",
            "seed": [0, 1],
            "protocol": "final",
            "metric": "reward",
            "value": [0.5, 0.6],
        }
    )
    with pytest.raises(ValueError, match="no value of cell 'm/ours/steps'"):
        sc.score_data(values, {"p": "p"}, _cells())
    data = sc.score_data(values, {"p": "p"}, _cells((0.5,), ("reward",)))
    assert data.values.shape == (1, 1, 2) and list(data.units["unit"]) == ["p @ final"]


def test_the_confirmation_takes_every_setting_within_noise_and_the_best_few():
    from sensecost.pipeline.study import confirmation_settings

    units = pd.DataFrame(
        {
            "setting": ["a", "a", "b", "c", "d"],
            "screen_score": [5.0, 1.0, 2.0, 3.0, 9.0],
            "within_noise": [False, True, False, False, True],
        }
    )
    chosen, near = confirmation_settings(units, top=2, cap=10)
    assert near == ["a", "d"] and chosen == ["a", "b", "d"]
    chosen, _ = confirmation_settings(units, top=1, cap=10)
    assert chosen == ["a", "d"]  # d is within noise, however far its point score
    chosen, _ = confirmation_settings(units, top=3, cap=2)
    assert chosen == ["a", "b"]  # the cap keeps the best


# --- the sentences of the README's readings section (sensecost.report.readings) ---------


def test_the_factor_sentence_follows_the_answer():
    from sensecost.report.readings import factor_sentence

    row = {
        "identified": True,
        "level": "0.5",
        "confirm_share": 0.97,
        "compared": True,
        "screen_level": "0.5",
        "screen_share": 0.6,
    }
    assert factor_sentence(row, "alpha") == (
        "alpha: identified, 0.5 (it wins in 97% of the confirmation's resamples)."
    )
    row.update(identified=False, confirm_share=0.7)
    assert factor_sentence(row, "alpha").startswith("alpha: not identified: the most frequent")
    row.update(compared=False, confirm_share=1.0)
    text = factor_sentence(row, "alpha")
    assert "every confirmed setting has 0.5" in text and "only 60%" in text
    row.update(identified=True, screen_share=0.95)
    assert "the screen's resamples pick it in 95%" in factor_sentence(row, "alpha")


def test_h3_calls_a_change_only_outside_the_originals_interval():
    from sensecost.report.readings import h3_sentence

    h3 = pd.DataFrame({"env": ["m1", "m2"], "original": [10.0, 20.0], "variant": [10.0, 15.0]})
    h3["change"] = h3["variant"] - h3["original"]
    inside = h3_sentence(h3, 24.0, 40.0)
    assert "from 30.0 to 25.0" in inside and "no change beyond noise" in inside
    assert "m2 20.0 to 15.0" in inside and "m1" not in inside
    outside = h3_sentence(h3, 28.0, 40.0)
    assert "(closer, outside" in outside
    h3["variant"] = [30.0, 30.0]
    h3["change"] = h3["variant"] - h3["original"]
    assert "(farther, outside" in h3_sentence(h3, 28.0, 40.0)


def test_float32_reads_its_score_change_by_the_same_rule():
    from sensecost.report.readings import float32_sentence

    f32 = pd.DataFrame({"env": ["m1"], "original": [30.0], "variant": [31.0]})
    f32["change"] = f32["variant"] - f32["original"]
    inside = float32_sentence(f32, 25.0, 35.0)
    assert inside.startswith("H2, float32:") and "no change beyond noise" in inside
    assert "(farther, outside" in float32_sentence(f32, 25.0, 30.5)


def test_the_effect_sentence_names_the_level_that_brings_units_closest():
    from sensecost.report.readings import effect_sentence

    effects = pd.DataFrame(
        {
            "factor": ["protocol"] * 3,
            "level": ["final", "train", "run"],
            "mean": [10.0, 12.0, 7.0],
            "paired": [0.0, 2.0, -3.0],
            "pairs": [4, 4, 4],
        }
    )
    text = effect_sentence(effects, "protocol", "H1")
    assert "run brings the units closest" in text and "train 2.0 (4 pairs)" in text
    effects["paired"] = [0.0, 2.0, 3.0]
    assert "no level brings the units closer than final" in effect_sentence(
        effects, "protocol", "H1"
    )
    assert effect_sentence(effects, "alpha", "x") is None


def test_the_map_variants_make_every_free_cell_of_the_stochastic_maps_stochastic():
    from sensecost.envs.maps import NAMED_MAPS
    from sensecost.experiment.load import load_spec
    from sensecost.pipeline.study import variant_envs

    spec = load_spec("experiments/cliff.yaml")[0].spec
    envs = variant_envs(spec)
    assert [e.get("name") or e.get("id") for e in envs] == [
        "cliff1",
        "cliff1-stochastic",
        "cliff2",
        "cliff2-stochastic",
    ]
    assert envs[0] == {"id": "cliff1"} and envs[2] == {"id": "cliff2"}
    variant = envs[1]["map"]
    original = NAMED_MAPS["cliff1-stochastic"].rows
    assert "." not in "".join(variant) and "." in "".join(original)
    # the same cells otherwise: walls, pits, start and goal where they were
    assert [r.replace("~", ".") for r in variant] == [r.replace("~", ".") for r in original]
    assert envs[1]["slip"] == NAMED_MAPS["cliff1-stochastic"].slip


def _answers(level, identified):
    return pd.DataFrame(
        [
            {
                "factor": "f",
                "identified": identified,
                "level": level,
                "confirm_share": 1.0,
                "screen_level": level,
                "screen_share": 1.0,
                "compared": True,
            }
        ]
    )


def test_a_factor_is_identified_only_at_the_same_level_in_every_replicate():
    from sensecost.report.readings import replicated_sentence

    same = sc.replicated_verdicts([_answers("a", True), _answers("a", True)], [0, 2]).iloc[0]
    assert same["identified"] and same["level_2"] == "a"
    assert "identified, a, in every replicate" in replicated_sentence(same, "f", [0, 2])
    flip = sc.replicated_verdicts([_answers("q", False), _answers("j", True)], [0, 2]).iloc[0]
    assert not flip["identified"] and flip["identified_2"] and not flip["identified_0"]
    text = replicated_sentence(flip, "f", [0, 2])
    assert "not identified (most often q)" in text and "root seeds 2 and 3: identified, j" in text
    other = sc.replicated_verdicts([_answers("a", True), _answers("b", True)], [0, 2]).iloc[0]
    assert not other["identified"]  # both sure, of different levels
    alone = sc.replicated_verdicts([_answers("a", True)], [0]).iloc[0]
    assert alone["identified"] and not alone["replicated"]
