"""The runs frame and the summary on hand-made runs whose every number is worked out by
hand; the DP limits of each agent's own objective; the published CSV round trip; the
one number format."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from _frame_helpers import episodes, run, tasks_of

from sensecost.analysis import summary as S
from sensecost.analysis.frame import (
    eval_frame,
    label_columns,
    published,
    read_csv,
    run_frame,
    swept_column,
    task_frame,
)
from sensecost.envs.actions import GOAL, TRUNCATED

SPEC = {
    "name": "hand",
    "episodes": 150,
    "seeds": 2,
    "eval": {"every": 50, "episodes": 1, "final_episodes": 2},
    "envs": [{"name": "line", "map": ["S..G"], "max_steps": 10}],
    "agents": {"q": {"kind": "q"}, "ours": {"kind": "skip", "k_max": 2, "cost": 0.1}},
}


@pytest.fixture
def hand():
    """Seed 0 and 1 of agent ``ours``: final returns 1, 0; the last 100 of 150 training
    episodes differ from the first 50, which must not count."""
    tasks = [t for t in tasks_of(SPEC) if t.agent == "ours"]
    train = []
    for late_return, late_dec, late_steps, late_outcome in (
        (np.ones(100), 10, 20, np.full(100, GOAL)),
        (np.tile([1.0, 0.0], 50), 30, 40, np.tile([GOAL, TRUNCATED], 50)),
    ):
        ext = np.concatenate([np.full(50, -1.0), late_return])
        train.append(
            episodes(
                ext,
                decisions=np.r_[np.full(50, 99), np.full(100, late_dec)],
                steps=np.r_[np.full(50, 99), np.full(100, late_steps)],
                outcome=np.r_[np.full(50, 2), late_outcome],
            )
        )
    finals = [
        episodes([1.0, 1.0], steps=[15, 15], decisions=[4, 6], outcome=[GOAL, GOAL]),
        episodes([1.0, -1.0], steps=[20, 100], decisions=[10, 20], outcome=[GOAL, 2]),
    ]
    evals = [episodes([[-1.0], [1.0], [1.0]]), episodes([[-1.0], [-1.0], [1.0]])]
    results = {
        t.key: run(tr, fi, ev, eval_after=[50, 100, 150])
        for t, tr, fi, ev in zip(tasks, train, finals, evals, strict=True)
    }
    return tasks, results


def test_run_frame_by_hand(hand):
    tasks, results = hand
    runs = run_frame(tasks, results, {tasks[0].key: {"commit": "abc"}})
    assert list(runs.seed) == [0, 1]
    np.testing.assert_array_equal(runs.ext_return, [1.0, 0.0])
    np.testing.assert_array_equal(runs.success, [1.0, 0.5])
    np.testing.assert_array_equal(runs.decisions, [5.0, 15.0])
    np.testing.assert_array_equal(runs.steps, [15.0, 60.0])
    np.testing.assert_array_equal(runs.train_ext_return, [1.0, 0.5])
    np.testing.assert_array_equal(runs.train_decisions, [10.0, 30.0])
    np.testing.assert_array_equal(runs.train_success, [1.0, 0.5])
    assert runs.commit.iloc[0] == "abc" and pd.isna(runs.commit.iloc[1])
    assert list(runs.key) == [t.key for t in tasks]
    assert list(runs.columns[:8]) == [
        "point", "env", "env_id", "slip", "slip_to", "max_steps", "n_states", "agent",
    ]  # fmt: skip
    assert runs.env_id.iloc[0] == "inline" and runs.n_states.iloc[0] == 4
    assert runs.kind.iloc[0] == "skip" and runs.k_max.iloc[0] == 2 and pd.isna(runs.k.iloc[0])


def test_summary_by_hand(hand):
    tasks, results = hand
    runs = run_frame(tasks, results)
    evals = eval_frame(tasks, results, ["point", "env", "agent", "seed"], metrics=("ext_return",))
    out = S.summarise(runs, evals, S.limits_frame(tasks))
    assert len(out) == 1
    row = out.iloc[0]
    assert row.n_seeds == 2 and row.kind == "skip" and row.cost == 0.1
    # with two seeds a and b, a 95% bootstrap interval of the mean is (min, max)
    expected = {
        "ext_return": (0.5, 0.0, 1.0),
        "success": (0.75, 0.5, 1.0),
        "decisions": (10.0, 5.0, 15.0),
        "steps": (37.5, 15.0, 60.0),
        "train_ext_return": (0.75, 0.5, 1.0),
        "train_steps": (30.0, 20.0, 40.0),
    }
    for m, (mean, low, high) in expected.items():
        assert (row[m], row[f"{m}_ci_low"], row[f"{m}_ci_high"]) == pytest.approx(
            (mean, low, high)
        ), m
    # DP on "S..G" (3 steps; with k_max 2: 2 decisions), and the agent's cost c = 0.1
    assert row.limit_return == 1.0 and row.limit_success == 1.0
    assert row.limit_steps == 3 and row.limit_decisions == 2
    # the seed-mean greedy curve is -1, 0, 1 after 50, 100, 150 episodes
    assert row.episodes_to_50 == 150.0 and row.episodes_to_90 == 150.0


def test_learning_speed_never_and_without_a_positive_limit():
    per_seed = np.array([[0.0, 0.2, 0.4], [0.0, 0.4, 0.6]])
    eps = np.array([10, 20, 30])
    out = S.learning_speed(per_seed, eps, 1.0)
    assert out["episodes_to_50"] == 30.0 and out["episodes_to_90"] == math.inf
    assert out["episodes_to_90_ci_high"] == math.inf
    for limit in (0.0, -1.0, None, math.nan):
        assert all(math.isnan(v) for v in S.learning_speed(per_seed, eps, limit).values())


def test_limits_follow_each_agents_objective():
    spec = {
        **SPEC,
        "gamma": 0.9,  # (with gamma 1 any path within the time limit is optimal)
        "envs": [{"name": "line", "map": ["S....G"], "max_steps": 12}],
        "agents": {
            "q": {"kind": "q", "cost": 0.0},
            "ours": {"kind": "skip", "k_max": 3, "cost": 0.0},
            "fixed2": {"kind": "fixed", "k": 2},
        },
    }
    limits = S.limits_frame(tasks_of(spec)).set_index("agent")
    assert set(limits.limit_steps) == {5}
    assert limits.loc["q", "limit_decisions"] == 5
    assert limits.loc["ours", "limit_decisions"] == 2  # 3 + 2 steps
    assert limits.loc["fixed2", "limit_decisions"] == 3  # ceil(5 / 2)
    assert limits.loc["q", "limit_policy_steps"] == pytest.approx(5.0)
    assert limits.loc["q", "limit_total"] == pytest.approx(0.9**4)  # reward of step 5
    assert limits.loc["q", "limit_return"] == 1.0  # undiscounted


def test_mean_ci_ignores_nan_and_handles_no_values():
    assert S.mean_ci([1.0, np.nan, 3.0]) == pytest.approx((2.0, 1.0, 3.0))
    assert all(math.isnan(v) for v in S.mean_ci([np.nan]))
    assert S.mean_ci([2.0]) == (2.0, 2.0, 2.0)


def test_fmt_is_the_one_number_format():
    assert S.fmt(0.12345) == "0.123" and S.fmt(2.5, 1) == "2.5"
    assert S.fmt(None) == S.fmt(math.nan) == "–"
    assert S.fmt(math.inf) == "never" and S.fmt(7) == "7" and S.fmt(True) == "True"
    row = {"ext_return": 0.5, "ext_return_ci_low": 0.25, "ext_return_ci_high": 0.75}
    assert S.fmt_ci(row, "ext_return", 2) == "0.50 [0.25, 0.75]"


def test_markdown_table_has_a_row_per_group(hand):
    tasks, results = hand
    out = S.summarise(run_frame(tasks, results), limits=S.limits_frame(tasks))
    text = S.markdown_table(out)
    lines = text.strip().splitlines()
    assert lines[0].startswith("| env | agent | seeds | return |")
    assert lines[2].startswith("| line | ours | 2 | 0.500 [0.000, 1.000] | 0.750 [")
    assert "point" not in lines[0]


def test_published_frames_round_trip_through_csv(hand):
    tasks, results = hand
    runs = run_frame(tasks, results)
    back = published(runs)
    assert list(back.columns) == list(runs.columns)
    assert back.point.tolist() == ["", ""] and back.k.isna().all()
    assert back.cost_in_q.tolist() == runs.cost_in_q.tolist()
    assert back.cost_mode.tolist() == runs.cost_mode.tolist()
    np.testing.assert_array_equal(back.ext_return, runs.ext_return)
    frame = pd.DataFrame({"point": [""], "x": [math.inf], "y": [1 / 3]})
    again = read_csv(published(frame).to_csv(index=False))
    assert again.x.iloc[0] == math.inf and again.y.iloc[0] == float("%.6g" % (1 / 3))


def test_swept_columns_name_the_path_and_avoid_clashes():
    spec = {**SPEC, "sweep": {"gamma": [0.9, 1.0], "agents.ours.k_max": [2, 3]}}
    frame = task_frame(tasks_of(spec))
    assert swept_column("gamma") == "point.gamma" and swept_column("agents.ours.k_max") == (
        "agents.ours.k_max"
    )
    assert {"point.gamma", "agents.ours.k_max", "gamma"} <= set(frame.columns)
    ours = frame[frame.agent == "ours"]
    np.testing.assert_array_equal(ours["agents.ours.k_max"], ours.k_max)
    np.testing.assert_array_equal(frame["point.gamma"], frame.gamma)


def test_label_columns_are_the_ids_that_vary():
    spec = {
        **SPEC,
        "envs": [{"name": "line", "map": ["S..G"]}, {"name": "wet", "map": ["S~.G"], "slip": 0.2}],
        "sweep": {"agents.ours.k_max": [2, 3]},
    }
    frame = task_frame(tasks_of(spec))
    labels = label_columns(frame)
    assert labels[:6] == ["point", "agents.ours.k_max", "env", "slip", "agent", "seed"]
    assert {"kind", "k_max", "skip_bootstrap"} <= set(labels)  # q and skip differ there
    assert not {"gamma", "alpha", "max_steps", "env_id"} & set(labels)  # the same for all


def test_curves_keep_whole_sweep_points_within_the_row_budget(monkeypatch):
    from sensecost.analysis import curves

    spec = {**SPEC, "sweep": {"agents.ours.k_max": [2, 3, 4]}}
    tasks = tasks_of(spec)
    results = {
        t.key: run(episodes(np.ones(150)), episodes([1.0]), episodes([[1.0]])) for t in tasks
    }
    groups = curves.groups_of(tasks, results)
    assert curves.published_groups(groups, results) == groups  # 6 groups x 8 curves fit
    # a budget for two points' curves (2 points x 2 agents x 8 curves x MIN_POINTS rows)
    monkeypatch.setattr(curves, "MAX_ROWS", 2 * 2 * 8 * curves.MIN_POINTS)
    kept = curves.published_groups(groups, results)
    assert sorted({k[0] for k in kept}) == ["k_max=2", "k_max=3"] and len(kept) == 4
    frame = curves.curve_frame(tasks, results)
    assert sorted(set(frame.point)) == ["k_max=2", "k_max=3"] and len(frame) <= curves.MAX_ROWS


@pytest.mark.parametrize("layout", ["blocks", "interleaved"])
@pytest.mark.parametrize("categorical", [True, False])
def test_group_rows_gives_each_groups_rows_in_order_of_appearance(layout, categorical):
    from sensecost.analysis.summary import group_rows

    rng = np.random.default_rng(3)
    keys = [("p1", "e1", "q"), ("p1", "e1", "ours"), ("p2", "e1", "q"), ("p1", "e2", "q")]
    sizes = [5, 3, 4, 6]
    labels = np.repeat(np.arange(len(keys)), sizes)
    if layout == "interleaved":
        labels = rng.permutation(labels)
    frame = pd.DataFrame(
        {name: [keys[i][j] for i in labels] for j, name in enumerate(("point", "env", "agent"))}
    )
    if categorical:
        frame = frame.astype("category")
    got = group_rows(frame)
    seen = list(dict.fromkeys(keys[i] for i in labels))
    assert list(got) == seen  # in order of first appearance
    for key, rows in got.items():
        expected = np.flatnonzero([keys[i] == key for i in labels])
        assert np.array_equal(rows, expected)
