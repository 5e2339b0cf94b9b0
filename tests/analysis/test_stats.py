"""Statistics over seeds on tiny arrays whose answers are worked out by hand."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from sensecost.analysis import stats

finite = st.floats(-100, 100, allow_nan=False, allow_infinity=False)


@pytest.fixture
def no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# ----------------------------------------------------------------------------- iqm


def test_iqm_is_the_mean_of_the_middle_half():
    # sorted: -50 1 | 2 3 4 5 | 6 100 -> (2 + 3 + 4 + 5) / 4
    assert stats.iqm(np.array([1, 2, 3, 4, 100, -50, 5, 6])) == 3.5
    assert stats.iqm(np.array([1.0, 2.0, 3.0, 4.0])) == 2.5
    assert isinstance(stats.iqm(np.array([1.0, 2.0])), float)


def test_iqm_along_an_axis():
    x = np.array([[1, 2, 3, 4], [10, 0, 1000, 20]])
    np.testing.assert_array_equal(stats.iqm(x, axis=1), [2.5, 15.0])
    np.testing.assert_array_equal(stats.iqm(x.T, axis=0), [2.5, 15.0])


# ----------------------------------------------------------------------------- bootstrap_ci


def test_bootstrap_ci_contains_the_statistic():
    x = np.array([0.1, 0.5, 0.3, 0.9, 0.7, 0.2, 0.4])
    low, high = stats.bootstrap_ci(x)
    assert low < x.mean() < high
    low, high = stats.bootstrap_ci(x, "iqm")
    assert low < stats.iqm(x) < high


def test_bootstrap_ci_narrows_with_more_seeds():
    rng = np.random.default_rng(1)
    few = stats.bootstrap_ci(rng.normal(size=10))
    many = stats.bootstrap_ci(rng.normal(size=400))
    assert many[1] - many[0] < (few[1] - few[0]) / 3


def test_bootstrap_ci_of_two_seeds_spans_them():
    # resample means are 0, 0.5, 1 with probabilities 1/4, 1/2, 1/4: the 2.5% and 97.5%
    # ends are the two seeds' values
    assert stats.bootstrap_ci(np.array([0.0, 1.0])) == (0.0, 1.0)


def test_bootstrap_ci_is_deterministic_given_the_seed():
    x = np.random.default_rng(0).normal(size=7)
    assert stats.bootstrap_ci(x, seed=3) == stats.bootstrap_ci(x, seed=3)
    assert stats.bootstrap_ci(x, seed=3) != stats.bootstrap_ci(x, seed=4)


@pytest.mark.parametrize("statistic", ["mean", "iqm"])
def test_bootstrap_ci_degenerate_input(no_warnings, statistic):
    assert stats.bootstrap_ci(np.array([0.7]), statistic) == (0.7, 0.7)
    low, high = stats.bootstrap_ci(np.full(5, 0.25), statistic)
    assert low == high == 0.25


def test_bootstrap_ci_falls_back_to_percentile_when_bca_fails(no_warnings):
    # every jackknife IQM is 1, so BCa's acceleration is 0/0; the percentile interval works
    x = np.array([0.0] + [1.0] * 19)
    assert stats.bootstrap_ci(x, "iqm") == (1.0, 1.0)


@pytest.mark.parametrize("statistic", ["mean", "iqm"])
def test_bootstrap_ci_is_scipys_bca(statistic):
    """The same resamples and formulas as scipy.stats.bootstrap(method="BCa")."""
    from scipy import stats as sps

    func = {"mean": np.mean, "iqm": stats.iqm}[statistic]
    for n, seed in ((5, 0), (12, 1), (20, 2)):
        x = np.random.default_rng(seed).normal(size=n) ** 2
        ref = sps.bootstrap(
            (x,), func, n_resamples=500, method="BCa", vectorized=True,
            rng=np.random.default_rng(seed),
        ).confidence_interval  # fmt: skip
        got = stats.bootstrap_ci(x, statistic, n_resamples=500, seed=seed)
        assert got == pytest.approx((ref.low, ref.high), rel=1e-9, abs=1e-12)


def test_bootstrap_ci_of_columns_is_each_columns():
    x = np.random.default_rng(5).normal(size=(9, 4))
    x[:, 2] = 0.5  # a constant column: its value, twice
    low, high = stats.bootstrap_ci(x, seed=7)
    for m in range(4):
        assert (low[m], high[m]) == pytest.approx(stats.bootstrap_ci(x[:, m], seed=7), rel=1e-12)
    assert low[2] == high[2] == 0.5


def test_bootstrap_ci_rejects_bad_input():
    with pytest.raises(ValueError, match="statistic"):
        stats.bootstrap_ci(np.array([1.0, 2.0]), "median")
    with pytest.raises(ValueError, match="finite"):
        stats.bootstrap_ci(np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="shape"):
        stats.bootstrap_ci(np.zeros(0))


@settings(max_examples=40, deadline=None)
@given(
    x=hnp.arrays(float, st.integers(1, 25), elements=finite),
    statistic=st.sampled_from(["mean", "iqm"]),
)
def test_bootstrap_ci_is_an_ordered_finite_interval(x, statistic):
    low, high = stats.bootstrap_ci(x, statistic, n_resamples=200)
    assert np.isfinite(low) and np.isfinite(high)
    assert low <= high
    slack = 1e-9 * (1 + np.abs(x).max())  # a resample mean may round past the extremes
    assert x.min() - slack <= low and high <= x.max() + slack


# ----------------------------------------------------------------------------- curves


def test_rolling_mean_window_one_is_the_identity():
    x = np.array([[0.1, 0.7, -0.3], [1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(stats.rolling_mean(x, 1), x)


def test_rolling_mean_trailing_window():
    np.testing.assert_allclose(stats.rolling_mean(np.array([[1, 2, 3, 4]]), 3), [[1, 1.5, 2, 3]])
    # a window longer than the run is the running mean; rows are independent
    x = np.array([[2.0, 4.0, 0.0], [1.0, 1.0, 4.0]])
    np.testing.assert_allclose(stats.rolling_mean(x, 10), [[2, 3, 2], [1, 1, 2]])
    np.testing.assert_allclose(stats.rolling_mean(np.array([1.0, 3.0, 5.0]), 2), [1, 2, 4])
    with pytest.raises(ValueError, match="window"):
        stats.rolling_mean(x, 0)


@given(value=finite, n=st.integers(1, 3), e=st.integers(1, 60), window=st.integers(1, 80))
def test_rolling_mean_of_a_constant_is_that_constant(value, n, e, window):
    out = stats.rolling_mean(np.full((n, e), value), window)
    assert np.all(out == value)


@given(
    x=hnp.arrays(float, st.tuples(st.integers(1, 3), st.integers(1, 40)), elements=finite),
    window=st.integers(1, 50),
)
def test_rolling_mean_matches_a_loop(x, window):
    expected = np.array(
        [[row[max(0, t - window + 1) : t + 1].mean() for t in range(len(row))] for row in x]
    )
    np.testing.assert_allclose(stats.rolling_mean(x, window), expected, rtol=1e-9, atol=1e-9)


def test_downsample():
    idx = stats.downsample(10_000, 200)
    assert len(idx) == 200 and idx[0] == 49 and idx[-1] == 9_999
    assert np.all(np.diff(idx) == 50)
    np.testing.assert_array_equal(stats.downsample(10, 3), [2, 6, 9])
    np.testing.assert_array_equal(stats.downsample(5, 10), np.arange(5))
    np.testing.assert_array_equal(stats.downsample(1, 1), [0])
    with pytest.raises(ValueError):
        stats.downsample(0, 5)


@given(n_episodes=st.integers(1, 5_000), n_points=st.integers(1, 500))
def test_downsample_properties(n_episodes, n_points):
    idx = stats.downsample(n_episodes, n_points)
    assert idx[-1] == n_episodes - 1 and idx[0] >= 0
    assert np.all(np.diff(idx) > 0)
    assert len(idx) == min(n_episodes, n_points)


def test_curve_band_of_a_constant_has_zero_width(no_warnings):
    curve = stats.curve_band(np.full((3, 50), 0.3), window=7, n_points=10)
    np.testing.assert_array_equal(curve.x, np.arange(5, 51, 5))
    for part in (curve.mean, curve.low, curve.high):
        np.testing.assert_array_equal(part, np.full(10, 0.3))


def test_curve_band_of_one_seed_is_the_seed(no_warnings):
    values = np.array([[0.0, 1.0, 0.0, 1.0]])
    curve = stats.curve_band(values, window=2, n_points=4)
    for part in (curve.mean, curve.low, curve.high):
        np.testing.assert_array_equal(part, [0.0, 0.5, 0.5, 0.5])


def test_curve_band_on_two_seeds():
    values = np.array([[0, 2, 4, 6], [2, 2, 8, 10]])
    curve = stats.curve_band(values, window=1, n_points=4, episodes=np.array([10, 20, 30, 40]))
    np.testing.assert_array_equal(curve.x, [10, 20, 30, 40])
    np.testing.assert_array_equal(curve.mean, [1, 2, 6, 8])
    # resample means are the two seeds' values or their mean, so a 95% band spans the seeds
    np.testing.assert_array_equal(curve.low, [0, 2, 4, 6])
    np.testing.assert_array_equal(curve.high, [2, 2, 8, 10])
    smooth = stats.curve_band(values, window=2, n_points=2)
    np.testing.assert_array_equal(smooth.x, [2, 4])
    np.testing.assert_array_equal(smooth.mean, [1.5, 7.0])  # seeds (1, 2) and (5, 9)


def test_curve_band_is_deterministic_and_ordered():
    values = np.random.default_rng(0).random((6, 300))
    a = stats.curve_band(values, window=20, n_points=30, seed=5)
    b = stats.curve_band(values, window=20, n_points=30, seed=5)
    np.testing.assert_array_equal(a.low, b.low)
    assert np.all(a.low <= a.mean) and np.all(a.mean <= a.high)
    assert np.all(a.low < a.high)


# ----------------------------------------------------------------------------- speed

EPISODES = np.array([10, 20, 30, 40, 50])


def test_first_crossing():
    curve = np.array([0.0, 0.2, 0.5, 0.9, 0.8])
    assert stats.first_crossing(curve, EPISODES, 0.5) == 30.0
    assert stats.first_crossing(curve, EPISODES, 0.85) == 40.0
    assert stats.first_crossing(curve, EPISODES, -1.0) == 10.0
    assert np.isnan(stats.first_crossing(curve, EPISODES, 0.95))


def test_crossing_episode_known_crossings():
    # seed 0 crosses 0.5 at 20, seed 1 at 40, their mean (0, .3, .4, .8, 1) at 40;
    # a resample of seed 0 twice (probability 1/4) crosses at 20, every other one at 40
    per_seed = np.array([[0.0, 0.6, 0.6, 1.0, 1.0], [0.0, 0.0, 0.2, 0.6, 1.0]])
    assert stats.crossing_episode(per_seed, EPISODES, 0.5) == stats.Estimate(40.0, 20.0, 40.0)


def test_crossing_episode_never_crossing_counts_as_inf():
    per_seed = np.array([[0.0, 0.6, 0.6, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0, 0.0]])
    # the mean reaches 0.5 only: it never crosses 0.9; only seed 0 twice does (at 40)
    est = stats.crossing_episode(per_seed, EPISODES, 0.9)
    assert np.isnan(est.value) and est.low == 40.0 and est.high == np.inf
    est = stats.crossing_episode(per_seed, EPISODES, 2.0)
    assert np.isnan(est.value) and est.low == est.high == np.inf


def test_crossing_without_evaluation_points(no_warnings):
    none = np.zeros((3, 0))
    est = stats.crossing_episode(none, np.zeros(0, dtype=int), 0.5)
    assert np.isnan(est.value) and est.low == est.high == np.inf
    assert np.isnan(stats.speedup(none, none, np.zeros(0, dtype=int), 0.5).value)


def test_crossing_episode_of_one_seed(no_warnings):
    per_seed = np.array([[0.0, 0.3, 0.6, 0.9, 1.0]])
    assert stats.crossing_episode(per_seed, EPISODES, 0.6) == stats.Estimate(30.0, 30.0, 30.0)


SPEED_EPISODES = np.array([100, 200, 300, 400, 500])
FAST = np.array([[0.9, 1.0, 1.0, 1.0, 1.0], [0.8, 0.9, 1.0, 1.0, 1.0], [0.85, 1, 1, 1, 1]])
SLOW = np.array([[0.0, 0.1, 0.3, 0.8, 1.0], [0.0, 0.2, 0.4, 0.9, 1.0]])


def test_speedup_of_a_method_four_times_faster():
    est = stats.speedup(SLOW, FAST, SPEED_EPISODES, 0.75)
    assert est == stats.Estimate(4.0, 4.0, 4.0)
    # the other way round: a quarter
    assert stats.speedup(FAST, SLOW, SPEED_EPISODES, 0.75).value == 0.25


def test_speedup_when_a_curve_never_crosses():
    never = np.zeros((2, 5))
    assert stats.speedup(never, FAST, SPEED_EPISODES, 0.75) == stats.Estimate(
        np.inf, np.inf, np.inf
    )
    assert stats.speedup(FAST, never, SPEED_EPISODES, 0.75) == stats.Estimate(0.0, 0.0, 0.0)
    est = stats.speedup(never, never, SPEED_EPISODES, 0.75)
    assert np.isnan(est.value) and np.isnan(est.low) and np.isnan(est.high)


def test_speedup_interval_with_varied_seeds():
    rng = np.random.default_rng(2)
    ramp = np.linspace(0, 1, 5)
    base = np.clip(ramp * rng.uniform(0.6, 1.4, (5, 1)), 0, 1)
    ours = np.clip(3 * ramp * rng.uniform(0.6, 1.4, (5, 1)), 0, 1)
    est = stats.speedup(base, ours, SPEED_EPISODES, 0.7, seed=1)
    assert est.low <= est.value <= est.high
    assert est.value > 1
    assert est == stats.speedup(base, ours, SPEED_EPISODES, 0.7, seed=1)
    with pytest.raises(ValueError, match="positive"):
        stats.speedup(base, ours, SPEED_EPISODES - 100, 0.7)


# ----------------------------------------------------------------------------- tasks


def test_stratified_bootstrap_value_is_the_pooled_iqm():
    scores = np.random.default_rng(0).normal(size=(8, 3))
    est = stats.stratified_bootstrap(scores, n_resamples=300)
    assert est.value == stats.iqm(scores.ravel())
    assert est.low < est.value < est.high
    assert est == stats.stratified_bootstrap(scores, n_resamples=300)


def test_stratified_bootstrap_resamples_within_tasks():
    # task 0 is all 0 and task 1 all 10: a stratified resample keeps half of each, so the
    # mean of every resample is 5 (an unstratified one would vary)
    scores = np.array([[0.0, 10.0]] * 6)
    est = stats.stratified_bootstrap(scores, statistic=np.mean, n_resamples=200)
    assert est == stats.Estimate(5.0, 5.0, 5.0)


def test_stratified_bootstrap_degenerate(no_warnings):
    assert stats.stratified_bootstrap(np.full((4, 2), 0.5)) == stats.Estimate(0.5, 0.5, 0.5)
    one = np.array([[0.1, 0.2, 0.3, 0.4]])
    v = stats.iqm(one.ravel())
    assert stats.stratified_bootstrap(one, n_resamples=50) == stats.Estimate(v, v, v)


def test_probability_of_improvement():
    x = np.random.default_rng(0).normal(size=(6, 3))
    same = stats.probability_of_improvement(x, x.copy())
    assert same.value == 0.5 and same.low < 0.5 < same.high
    better = stats.probability_of_improvement(x + 10, x)
    assert better == stats.Estimate(1.0, 1.0, 1.0)
    assert stats.probability_of_improvement(x, x + 10).value == 0.0


def test_probability_of_improvement_by_hand():
    # task 0: 1 vs (0, 2) and 3 vs (0, 2): 3 wins of 4 -> 0.75
    # task 1: 2 vs (2, 1) twice: a tie and a win each -> 0.75; task 2: all ties -> 0.5
    x = np.array([[1.0, 2.0, 5.0], [3.0, 2.0, 5.0]])
    y = np.array([[0.0, 2.0, 5.0], [2.0, 1.0, 5.0]])
    assert stats.probability_of_improvement(x, y).value == pytest.approx(2 / 3)
    # different numbers of runs
    # 1 against (0, 2); resampling y gives (0, 0), (0, 2) or (2, 2): 1, 0.5 or 0
    est = stats.probability_of_improvement(x[:1, :1], y[:, :1])
    assert est == stats.Estimate(0.5, 0.0, 1.0)


def test_performance_profile_by_hand():
    scores = np.array([[0.1, 0.5], [0.9, 0.3]])
    taus = np.array([0.0, 0.2, 0.4, 0.6, 1.0])
    profile = stats.performance_profile(scores, taus, n_resamples=500)
    np.testing.assert_array_equal(profile.x, taus)
    np.testing.assert_allclose(profile.mean, [1.0, 0.75, 0.5, 0.25, 0.0])
    for part in (profile.mean, profile.low, profile.high):
        assert np.all(np.diff(part) <= 0)
    assert np.all(profile.low <= profile.mean) and np.all(profile.mean <= profile.high)
    assert profile.low[0] == profile.high[0] == 1.0 and profile.low[-1] == profile.high[-1] == 0


@settings(max_examples=25, deadline=None)
@given(scores=hnp.arrays(float, st.tuples(st.integers(1, 6), st.integers(1, 3)), elements=finite))
def test_performance_profile_is_non_increasing(scores):
    taus = np.linspace(-100, 100, 21)
    profile = stats.performance_profile(scores, taus, n_resamples=100)
    for part in (profile.mean, profile.low, profile.high):
        assert np.all(np.diff(part) <= 0)
    assert np.all(profile.low <= profile.high)


def test_curve_band_of_several_metrics_is_each_metrics():
    rng = np.random.default_rng(4)
    stack = rng.normal(size=(3, 5, 40))
    both = stats.curve_band(stack, window=7, n_points=9, seed=2)
    assert both.mean.shape == both.low.shape == (3, 9)
    for m in range(3):
        one = stats.curve_band(stack[m], window=7, n_points=9, seed=2)
        np.testing.assert_array_equal(one.x, both.x)
        np.testing.assert_allclose(one.mean, both.mean[m], rtol=1e-12)
        np.testing.assert_allclose(one.low, both.low[m], rtol=1e-12)
        np.testing.assert_allclose(one.high, both.high[m], rtol=1e-12)


def test_crossing_episodes_are_the_single_threshold_estimates():
    rng = np.random.default_rng(5)
    per_seed = np.cumsum(rng.random((12, 40)), axis=1) / 20
    episodes = np.arange(1, 41) * 10
    thresholds = [0.3, 0.7, 5.0]  # the last is never reached
    many = stats.crossing_episodes(per_seed, episodes, thresholds, n_resamples=300, seed=2)
    for threshold, est in zip(thresholds, many, strict=True):
        one = stats.crossing_episode(per_seed, episodes, threshold, n_resamples=300, seed=2)
        assert (est.value, est.low, est.high) == pytest.approx(
            (one.value, one.low, one.high), nan_ok=True, abs=0
        )
    assert np.isnan(many[2].value) and np.isinf(many[2].high)
    # a higher threshold is reached no sooner, in the estimate and in the interval
    assert many[0].value <= many[1].value and many[0].low <= many[1].low
    assert many[0].high <= many[1].high


def test_blockwise_crossings_are_those_of_the_whole_resampled_curves():
    # values in quarters: every sum is exact, so the blocks must give the very same bits
    rng = np.random.default_rng(9)
    n_seeds, n_points = 15, 3 * stats.CROSSING_BLOCK + 17
    values = np.cumsum(rng.integers(0, 3, size=(n_seeds, n_points)), axis=1) / 4.0
    values[:4] = 0.0  # some seeds never learn: some resamples never cross 150
    episodes = np.arange(1, n_points + 1) * 5
    counts = stats._resample_counts(np.random.default_rng(1), n_seeds, 400)
    thresholds = [3.0, 150.0, 1e9]
    whole = stats._resampled_means(values, counts)
    got = stats._resampled_crossings(values, counts, episodes, thresholds)
    for threshold, blockwise in zip(thresholds, got, strict=True):
        assert np.array_equal(blockwise, stats._first_crossings(whole, episodes, threshold))
    assert np.isinf(got[2]).all() and np.isfinite(got[0]).all()
    assert np.isinf(got[1]).any() and np.isfinite(got[1]).any()


@pytest.mark.parametrize("shape", [(20, 31), (5, 3), (7, 1)])
def test_batched_stratified_bootstrap_gives_the_per_resample_numbers(shape):
    rng = np.random.default_rng(11)
    scores = rng.random(shape) / rng.choice([1.0, 3.0, 7.0], size=shape)
    one_by_one = stats.stratified_bootstrap(scores, lambda s: stats.iqm_of_all(s), seed=4)
    batched = stats.stratified_bootstrap(scores, seed=4)  # iqm_of_each, in batches
    assert (batched.value, batched.low, batched.high) == (
        one_by_one.value, one_by_one.low, one_by_one.high
    )  # fmt: skip
    median = stats.stratified_bootstrap(
        scores, lambda s: float(np.median(s)), seed=4, n_resamples=600,
        batched=lambda r: np.median(r.reshape(len(r), -1), axis=1),
    )  # fmt: skip
    loop = stats.stratified_bootstrap(
        scores, lambda s: float(np.median(s)), seed=4, n_resamples=600
    )
    assert (median.low, median.high) == (loop.low, loop.high)
