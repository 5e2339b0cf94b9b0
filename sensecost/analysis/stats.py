"""Statistics over seeds: interquartile means, bootstrap confidence intervals, smoothed
learning curves with bands, learning speed, and aggregates across tasks.

Every function is pure: numpy arrays of a stated shape in, numbers or small frozen
records out. Arrays of runs put seeds (runs) first: ``(n_seeds, E)`` per training episode,
``(n_seeds, P)`` per evaluation point, ``(n_runs, n_tasks)`` for scores across tasks (the
layout of rliable's ``metrics.py``, which is the reference for *what* the cross-task
aggregates compute; the code here is our own, on numpy and scipy).

Conventions shared by every bootstrap below:

- A bootstrap takes ``seed`` (an int) and is deterministic given it: the resamples come
  from ``numpy.random.default_rng(seed)``.
- Resampling is over seeds (runs), never over episodes: a seed is the independent unit.
  Across tasks the resampling is stratified, runs resampled independently within each task.
- ``confidence`` is the two-sided coverage, e.g. 0.95 gives the 2.5% and 97.5% ends.
- Degenerate input (one seed, or every seed equal) gives the statistic itself as both ends
  of the interval, without warnings and without NaN.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps

__all__ = [
    "Curve",
    "Estimate",
    "bootstrap_ci",
    "crossing_episode",
    "crossing_episodes",
    "curve_band",
    "downsample",
    "first_crossing",
    "iqm",
    "iqm_of_all",
    "performance_profile",
    "probability_of_improvement",
    "rolling_mean",
    "speedup",
    "stratified_bootstrap",
]


@dataclass(frozen=True, eq=False)
class Curve:
    """A curve with a confidence band, all arrays of shape (m,).

    Attributes:
        x: the abscissa: episode numbers (1-based training episodes) for learning curves,
            thresholds tau for a performance profile.
        mean: the point estimate at each x (the mean over seeds; for a performance
            profile, the fraction of runs above tau, i.e. the mean of an indicator).
        low: lower end of the confidence band.
        high: upper end of the confidence band.
    """

    x: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray


@dataclass(frozen=True)
class Estimate:
    """A scalar estimate with the two ends of its confidence interval."""

    value: float
    low: float
    high: float


# ----------------------------------------------------------------------------- helpers


def _alpha(confidence: float) -> float:
    """The tail probability on each side of a two-sided interval."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    return (1.0 - confidence) / 2.0


def _check_resamples(n_resamples: int) -> None:
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be at least 1, got {n_resamples}")


def _as_2d(values: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if a.ndim != 2 or a.shape[0] == 0:
        raise ValueError(f"{name} must have shape (n_seeds, n) with n_seeds >= 1, got {a.shape}")
    return a


def _resample_counts(rng: np.random.Generator, n: int, n_resamples: int) -> np.ndarray:
    """(n_resamples, n) how often each of n seeds appears in each bootstrap resample.

    Each row is n seed indices drawn uniformly with replacement, counted; a weighted sum
    ``counts @ values / n`` then gives every resample's mean at once.
    """
    idx = rng.integers(0, n, size=(n_resamples, n))
    flat = idx + n * np.arange(n_resamples)[:, None]
    return (
        np.bincount(flat.ravel(), minlength=n_resamples * n).reshape(n_resamples, n).astype(float)
    )


def _seed_mean(values: np.ndarray) -> np.ndarray:
    """(n,) mean over axis 0 of (n_seeds, n); exactly the common value where seeds agree."""
    same = np.all(values == values[0], axis=0)
    return np.where(same, values[0], values.mean(axis=0))


def _resampled_means(values: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(B, n) seed-means of (n_seeds, n) ``values`` under each row of ``counts`` (B, n_seeds).

    Columns where every seed agrees give exactly that value in every resample.
    """
    same = np.all(values == values[0], axis=0)
    means = counts @ values / values.shape[0]
    return np.where(same, values[0], means)


def _first_crossings(curves: np.ndarray, episodes: np.ndarray, threshold: float) -> np.ndarray:
    """(...,) first episode at which each curve (..., P) reaches ``threshold``; inf if never."""
    if curves.shape[-1] == 0:
        return np.full(curves.shape[:-1], np.inf)
    hit = curves >= threshold
    first = np.argmax(hit, axis=-1)
    return np.where(hit.any(axis=-1), episodes[first].astype(float), np.inf)


def _order_interval(samples: np.ndarray, alpha: float) -> tuple[float, float]:
    """Percentile interval from order statistics (no interpolation, so +inf stays +inf)."""
    low, high = np.quantile(samples, [alpha, 1.0 - alpha], method="inverted_cdf")
    return float(low), float(high)


def _check_curve_axes(episodes: np.ndarray, n_points: int, name: str) -> np.ndarray:
    ep = np.asarray(episodes)
    if ep.shape != (n_points,):
        raise ValueError(f"episodes must have shape ({n_points},) to match {name}, got {ep.shape}")
    return ep


# ----------------------------------------------------------------------------- scalars


def iqm(x: np.ndarray, axis: int = -1) -> np.ndarray | float:
    """Interquartile mean: the mean of the middle half of ``x`` along ``axis``.

    ``floor(n / 4)`` values are dropped from each end of the n sorted values (as
    ``scipy.stats.trim_mean(x, 0.25)``), so for n not a multiple of 4 slightly more than
    half is kept. Robust to outlying seeds, and more efficient than the median (Agarwal
    et al., NeurIPS 2021). The one definition of the IQM in sensecost.

    Args:
        x: any shape, in the units of the metric.
        axis: the axis to reduce.

    Returns:
        A float for 1-D input, else an array with ``axis`` removed.
    """
    a = np.sort(np.asarray(x, dtype=float), axis=axis)
    n = a.shape[axis]
    cut = n // 4
    out = np.take(a, np.arange(cut, n - cut), axis=axis).mean(axis=axis)
    return float(out) if np.ndim(out) == 0 else out


_STATISTICS: dict[str, Callable[..., np.ndarray]] = {"mean": np.mean, "iqm": iqm}


def _jackknife(a: np.ndarray, func) -> np.ndarray:
    """(n, M) the statistic of ``a`` (n, M) without each row in turn."""
    n = a.shape[0]
    if func is np.mean:
        return (a.sum(axis=0) - a) / (n - 1)
    keep = ~np.eye(n, dtype=bool)
    return np.stack([func(a[keep[i]], axis=0) for i in range(n)])


def _quantiles(sorted_boot: np.ndarray, probs: np.ndarray) -> np.ndarray:
    """(M,) quantile ``probs[m]`` of each column of (B, M) sorted values (linear
    interpolation between order statistics, as ``numpy.quantile``); NaN for a NaN
    probability."""
    b = sorted_boot.shape[0]
    bad = ~np.isfinite(probs)
    pos = np.clip(np.where(bad, 0.0, probs), 0.0, 1.0) * (b - 1)
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, b - 1)
    cols = np.arange(sorted_boot.shape[1])
    frac = pos - lo
    out = sorted_boot[lo, cols] * (1 - frac) + sorted_boot[hi, cols] * frac
    return np.where(bad, np.nan, out)


def bootstrap_ci(
    x: np.ndarray,
    statistic: str = "mean",
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
):
    """Bootstrap confidence interval of a statistic of per-seed values, for one metric
    or for several at once (the same resamples of the seeds for every column).

    The bias-corrected and accelerated (BCa) interval of Efron & Tibshirani (1993,
    sections 14.3 and 15.4), computed as ``scipy.stats.bootstrap(..., method="BCa")``
    does (the same resamples for the same seed; z0 from the fraction of resampled
    statistics below the estimate, ties counting half, values within rounding of it
    being ties; the acceleration from the jackknife), vectorised over columns. Where BCa
    fails (a non-finite end or a low end above the high end, which happens for heavily
    tied data, e.g. the IQM of success rates that are mostly 1), the percentile interval
    of the same resamples is used.

    Args:
        x: (n_seeds,) or (n_seeds, M): one finite value per seed (and metric).
        statistic: ``"mean"`` or ``"iqm"`` (interquartile mean, see ``iqm``).
        confidence: two-sided coverage.
        n_resamples: bootstrap resamples.
        seed: seed of the resampling; the result is deterministic given it.

    Returns:
        (low, high): floats for 1-D ``x``, else (M,) arrays. With one seed or all of a
        column's values equal: the statistic itself, twice.

    Raises:
        ValueError: ``x`` empty or of more than 2 dimensions, non-finite values, an
            unknown statistic.
    """
    if statistic not in _STATISTICS:
        raise ValueError(f"statistic must be one of {sorted(_STATISTICS)}, got {statistic!r}")
    a = np.asarray(x, dtype=float)
    one = a.ndim == 1
    if one:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] == 0:
        raise ValueError(f"x must have shape (n_seeds,) or (n_seeds, M), got {np.shape(x)}")
    if not np.all(np.isfinite(a)):
        raise ValueError("x must be finite")
    alpha = _alpha(confidence)
    _check_resamples(n_resamples)
    func = _STATISTICS[statistic]
    n = a.shape[0]
    theta = np.asarray(func(a, axis=0), dtype=float)
    low, high = theta.copy(), theta.copy()
    varies = np.flatnonzero(~np.all(a == a[0], axis=0)) if n > 1 else np.zeros(0, int)
    if varies.size:
        v = a[:, varies]
        idx = np.random.default_rng(seed).integers(0, n, size=(n_resamples, n))
        boot = np.sort(func(v[idx], axis=1), axis=0)  # (B, M')
        th = theta[varies]
        with np.errstate(all="ignore"):
            # a resample of the very seeds drawn again has the estimate as its statistic,
            # up to rounding: values within rounding of it are ties, counted half
            tie = np.abs(boot - th) <= 1e-12 * (1.0 + np.abs(th))
            below = (boot < th) & ~tie
            z0 = sps.norm.ppf((below.sum(0) + 0.5 * tie.sum(0)) / n_resamples)
            d = _jackknife(v, func)
            d = d.mean(axis=0) - d
            acc = (d**3).sum(0) / (6 * (d**2).sum(0) ** 1.5)
            z = sps.norm.ppf(alpha)
            p_low = sps.norm.cdf(z0 + (z0 + z) / (1 - acc * (z0 + z)))
            p_high = sps.norm.cdf(z0 + (z0 - z) / (1 - acc * (z0 - z)))
            bca_low, bca_high = _quantiles(boot, p_low), _quantiles(boot, p_high)
        ok = np.isfinite(bca_low) & np.isfinite(bca_high) & (bca_low <= bca_high)
        ok &= np.isfinite(p_low) & np.isfinite(p_high)
        m = len(varies)
        pct_low = _quantiles(boot, np.full(m, alpha))
        pct_high = _quantiles(boot, np.full(m, 1.0 - alpha))
        low[varies] = np.where(ok, bca_low, pct_low)
        high[varies] = np.where(ok, bca_high, pct_high)
    if one:
        return float(low[0]), float(high[0])
    return low, high


# ----------------------------------------------------------------------------- curves


def rolling_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average along the last axis.

    Entry t is the mean of episodes ``max(0, t - window + 1) .. t`` of the same seed, so
    the first ``window - 1`` entries average the episodes available so far (no NaN).

    Args:
        x: (n_seeds, E) per-episode values (also accepts (E,)).
        window: episodes per average, >= 1; 1 returns ``x`` unchanged (as floats).

    Returns:
        An array of the shape of ``x``, float. A constant row stays exactly constant.
    """
    if window < 1:
        raise ValueError(f"window must be at least 1, got {window}")
    a = np.asarray(x, dtype=float)
    if window == 1 or a.shape[-1] == 0:
        return a.copy()
    # Centre each row on its first value before the cumulative sum: it keeps the sum small
    # (less rounding over long runs) and makes a constant row exactly constant.
    ref = a[..., :1]
    csum = np.cumsum(a - ref, axis=-1)
    csum = np.concatenate([np.zeros_like(ref), csum], axis=-1)
    e = a.shape[-1]
    t = np.arange(1, e + 1)
    start = np.maximum(0, t - window)
    return (csum[..., t] - csum[..., start]) / (t - start) + ref


def downsample(n_episodes: int, n_points: int) -> np.ndarray:
    """Indices of ``n_points`` evenly spaced episodes, counted back from the last one.

    Index ``E - 1 - round(j * E / n_points)`` for j = 0 .. n_points - 1 (halves round up),
    so 10,000 episodes at 200 points are episodes 50, 100, ..., 10,000 (1-based), and the
    spacing is as even as whole episodes allow otherwise. All E indices when
    ``n_points >= E``.

    Args:
        n_episodes: the number of episodes E, >= 1.
        n_points: the wanted number of points, >= 1.

    Returns:
        (min(E, n_points),) int64 0-based indices into the episodes, unique and
        increasing, the last one E - 1.
    """
    if n_episodes < 1 or n_points < 1:
        raise ValueError(
            f"n_episodes and n_points must be at least 1, got {n_episodes} and {n_points}"
        )
    if n_points >= n_episodes:
        return np.arange(n_episodes, dtype=np.int64)
    j = np.arange(n_points, dtype=np.int64)
    offset = (2 * j * n_episodes + n_points) // (2 * n_points)  # round(j * E / n), exact
    return np.unique(n_episodes - 1 - offset)


def curve_band(
    values: np.ndarray,
    window: int = 100,
    n_points: int = 200,
    episodes: np.ndarray | None = None,
    confidence: float = 0.95,
    n_resamples: int = 1000,
    seed: int = 0,
) -> Curve:
    """A learning curve: the seed-mean of a smoothed metric with a bootstrap band over seeds.

    Each seed's curve is smoothed with ``rolling_mean(window)``, read at the episodes
    ``downsample(E, n_points)``, and averaged over seeds; the band is the percentile
    bootstrap of that mean, resampling seeds (all points at once, ``n_resamples`` times,
    with linear interpolation between order statistics).

    Args:
        values: (n_seeds, E) a metric per episode (training episodes, or evaluation
            points), or (M, n_seeds, E) for M metrics at once (the same resamples of the
            seeds for every metric).
        window: smoothing window in entries of ``values``; 1 for evaluation curves.
        n_points: how many points to keep (all E if fewer), see ``downsample``.
        episodes: (E,) the x value of each entry; default 1..E (training episodes). For
            evaluation curves pass ``eval_after``.
        confidence: two-sided coverage of the band.
        n_resamples: bootstrap resamples.
        seed: seed of the resampling.

    Returns:
        Curve with ``x`` of shape (m,) and ``mean``, ``low``, ``high`` of shape (m,), or
        (M, m) for M metrics. Where all seeds agree (e.g. one seed), the band has zero
        width and equals the value.
    """
    stacked = np.asarray(values, dtype=float)
    if stacked.ndim == 3:
        if stacked.shape[0] == 0:
            raise ValueError("values of shape (M, n_seeds, E) need M >= 1")
        v = stacked
    else:
        v = _as_2d(values, "values")[None]
    m_metrics, n, e = v.shape
    if n == 0:
        raise ValueError(f"values must have n_seeds >= 1, got {stacked.shape}")
    alpha = _alpha(confidence)
    _check_resamples(n_resamples)
    if e == 0:
        raise ValueError("values must have at least one episode")
    x = np.arange(1, e + 1) if episodes is None else _check_curve_axes(episodes, e, "values")
    idx = downsample(e, n_points)
    p = len(idx)
    # (n_seeds, M * m): every metric's points side by side, resampled together
    smooth = rolling_mean(v, window)[:, :, idx].transpose(1, 0, 2).reshape(n, m_metrics * p)
    mean = _seed_mean(smooth)
    counts = _resample_counts(np.random.default_rng(seed), n, n_resamples)
    boot = _resampled_means(smooth, counts)
    low, high = np.quantile(boot, [alpha, 1.0 - alpha], axis=0)
    same = np.all(smooth == smooth[0], axis=0)
    low = np.where(same, mean, low)
    high = np.where(same, mean, high)
    shape = (m_metrics, p) if stacked.ndim == 3 else (p,)
    return Curve(
        x=x[idx].copy(), mean=mean.reshape(shape), low=low.reshape(shape), high=high.reshape(shape)
    )


# ----------------------------------------------------------------------------- speed


def first_crossing(curve: np.ndarray, episodes: np.ndarray, threshold: float) -> float:
    """The first episode at which ``curve`` reaches ``threshold`` (``>=``).

    Args:
        curve: (P,) a metric at P points (NaN never counts as reaching).
        episodes: (P,) the episode of each point.
        threshold: in the units of the metric.

    Returns:
        That episode as a float, or NaN if the curve never reaches the threshold.
    """
    c = np.asarray(curve, dtype=float)
    if c.ndim != 1:
        raise ValueError(f"curve must have shape (P,), got {c.shape}")
    ep = _check_curve_axes(episodes, c.shape[0], "curve")
    if c.size == 0:
        return float("nan")
    out = float(_first_crossings(c, ep, threshold))
    return float("nan") if np.isinf(out) else out


def _crossing_resamples(
    per_seed: np.ndarray,
    episodes: np.ndarray,
    threshold: float,
    rng: np.random.Generator,
    n_resamples: int,
) -> np.ndarray:
    """(B,) first crossing of the seed-mean curve of each bootstrap resample; inf if never."""
    counts = _resample_counts(rng, per_seed.shape[0], n_resamples)
    return _resampled_crossings(per_seed, counts, episodes, [threshold])[0]


#: Evaluation points per block of ``_resampled_crossings``.
CROSSING_BLOCK = 256


def _resampled_crossings(
    values: np.ndarray, counts: np.ndarray, episodes: np.ndarray, thresholds
) -> list[np.ndarray]:
    """Per threshold, (B,) the first crossing of each resample's seed-mean curve (inf if
    never): ``_first_crossings(_resampled_means(values, counts), ...)``, computed a block
    of ``CROSSING_BLOCK`` points at a time until every resample has crossed every
    threshold, so that curves which get there early cost a few blocks, not the run."""
    n_points = values.shape[1]
    firsts = [np.full(counts.shape[0], np.inf) for _ in thresholds]
    for start in range(0, n_points, CROSSING_BLOCK):
        if all(np.isfinite(f).all() for f in firsts):
            break
        stop = min(n_points, start + CROSSING_BLOCK)
        means = _resampled_means(values[:, start:stop], counts)
        for threshold, first in zip(thresholds, firsts, strict=True):
            todo = np.isinf(first)
            found = _first_crossings(means[todo], episodes[start:stop], threshold)
            first[todo] = found
    return firsts


def crossing_episode(
    per_seed: np.ndarray,
    episodes: np.ndarray,
    threshold: float,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> Estimate:
    """How many episodes the seed-mean curve needs to reach ``threshold``, with a CI.

    Args:
        per_seed: (n_seeds, P) a metric per seed at P evaluation points (e.g. greedy
            extrinsic reward averaged over that point's evaluation episodes).
        episodes: (P,) training episodes completed at each point (``eval_after``).
        threshold: in the units of the metric.
        confidence: two-sided coverage.
        n_resamples: bootstrap resamples of the seeds.
        seed: seed of the resampling.

    Returns:
        Estimate: ``value`` is ``first_crossing`` of the seed-mean curve (NaN if it never
        crosses). ``low``, ``high`` are the percentile bootstrap interval over seeds of the
        same statistic, taken as order statistics of the resampled crossings (so they are
        evaluation episodes, never interpolated). A resample whose mean curve never
        crosses counts as +inf, so ``high`` (and ``low``) may be inf: "not within the
        training budget" at that confidence.
    """
    return crossing_episodes(per_seed, episodes, [threshold], confidence, n_resamples, seed)[0]


def crossing_episodes(
    per_seed: np.ndarray,
    episodes: np.ndarray,
    thresholds: Sequence[float],
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> list[Estimate]:
    """``crossing_episode`` at each of ``thresholds``, the same numbers as one call each
    (the same resamples of the seeds), from one matrix of resampled mean curves."""
    ps = _as_2d(per_seed, "per_seed")
    ep = _check_curve_axes(episodes, ps.shape[1], "per_seed")
    alpha = _alpha(confidence)
    _check_resamples(n_resamples)
    mean = _seed_mean(ps)
    counts = _resample_counts(np.random.default_rng(seed), ps.shape[0], n_resamples)
    crossings = _resampled_crossings(ps, counts, ep, thresholds)
    out = []
    for threshold, boot in zip(thresholds, crossings, strict=True):
        value = first_crossing(mean, ep, threshold)
        low, high = _order_interval(boot, alpha)
        out.append(Estimate(value=value, low=low, high=high))
    return out


def _ratio(baseline: np.ndarray, method: np.ndarray) -> np.ndarray:
    """baseline / method for crossing episodes in (0, inf]; inf / inf is NaN."""
    b = np.asarray(baseline, dtype=float)
    m = np.asarray(method, dtype=float)
    both = np.isinf(b) & np.isinf(m)
    out = np.full(np.broadcast(b, m).shape, np.nan)
    np.divide(b, m, out=out, where=~both)
    return out


def speedup(
    baseline: np.ndarray,
    method: np.ndarray,
    episodes: np.ndarray,
    threshold: float,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> Estimate:
    """How many times fewer episodes ``method`` needs than ``baseline`` to reach a threshold.

    The ratio ``crossing(baseline) / crossing(method)`` of the seed-mean curves'
    ``first_crossing``: with the Q-learning baseline and our agent as method, > 1 means
    ours learns faster. A curve that never crosses counts as crossing at +inf, so the
    ratio is inf if only the baseline never crosses, 0 if only the method never crosses,
    and NaN (undefined) if neither does.

    The CI is a percentile bootstrap with the two seed sets resampled independently
    (order statistics of the resampled ratios). Resamples in which neither curve crosses
    carry no information on the ratio and are left out; if every resample is such, the
    interval is (NaN, NaN).

    Args:
        baseline: (n_seeds_b, P) per-seed metric at each evaluation point.
        method: (n_seeds_m, P) the same for the method; the seed counts may differ.
        episodes: (P,) training episodes completed at each point, all > 0.
        threshold: in the units of the metric.
        confidence: two-sided coverage.
        n_resamples: bootstrap resamples.
        seed: seed of the resampling.

    Returns:
        Estimate of the ratio (dimensionless).
    """
    b = _as_2d(baseline, "baseline")
    m = _as_2d(method, "method")
    if b.shape[1] != m.shape[1]:
        raise ValueError(f"baseline and method need the same points, got {b.shape} and {m.shape}")
    ep = _check_curve_axes(episodes, b.shape[1], "baseline")
    if np.any(ep <= 0):
        raise ValueError("episodes must be positive for a ratio of crossing episodes")
    alpha = _alpha(confidence)
    _check_resamples(n_resamples)

    def crossing(v: np.ndarray) -> float:
        c = first_crossing(_seed_mean(v), ep, threshold)
        return np.inf if np.isnan(c) else c

    value = float(_ratio(crossing(b), crossing(m)))
    rng = np.random.default_rng(seed)
    boot_b = _crossing_resamples(b, ep, threshold, rng, n_resamples)
    boot_m = _crossing_resamples(m, ep, threshold, rng, n_resamples)
    ratios = _ratio(boot_b, boot_m)
    ratios = ratios[~np.isnan(ratios)]
    if ratios.size == 0:
        return Estimate(value=value, low=float("nan"), high=float("nan"))
    low, high = _order_interval(ratios, alpha)
    return Estimate(value=value, low=low, high=high)


# ----------------------------------------------------------------------------- tasks


def iqm_of_all(scores: np.ndarray) -> float:
    """IQM of every score of (n_runs, n_tasks), pooled over runs and tasks."""
    return iqm(np.ravel(np.asarray(scores, dtype=float)))


def _check_scores(scores: np.ndarray, name: str = "scores") -> np.ndarray:
    s = np.asarray(scores, dtype=float)
    if s.ndim != 2 or s.shape[0] == 0 or s.shape[1] == 0:
        raise ValueError(f"{name} must have shape (n_runs, n_tasks), both >= 1, got {s.shape}")
    return s


def iqm_of_each(resamples: np.ndarray) -> np.ndarray:
    """(B,) ``iqm_of_all`` of each of (B, n_runs, n_tasks) resamples, the same numbers."""
    return iqm(resamples.reshape(len(resamples), -1), axis=1)


#: Resamples of ``stratified_bootstrap`` a batched statistic takes at a time.
BOOTSTRAP_BATCH = 250


def stratified_bootstrap(
    scores: np.ndarray,
    statistic: Callable[[np.ndarray], float] = iqm_of_all,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
    batched: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Estimate:
    """A statistic of scores across tasks with a stratified percentile bootstrap CI.

    Each resample draws ``n_runs`` runs with replacement independently within every task
    (stratified by task, as Agarwal et al., NeurIPS 2021, recommend), and applies
    ``statistic`` to the resampled (n_runs, n_tasks) array.

    Args:
        scores: (n_runs, n_tasks) one score per run and task (normalised if tasks differ).
        statistic: (n_runs, n_tasks) -> float; default: the IQM of all scores pooled.
        confidence: two-sided coverage.
        n_resamples: bootstrap resamples.
        seed: seed of the resampling.
        batched: the same statistic of each of (B, n_runs, n_tasks) resamples at once,
            (B,) (``iqm_of_each`` for the default); without it ``statistic`` is applied
            to each resample in turn. The draws are the same either way, and so are the
            numbers.

    Returns:
        Estimate: ``value`` = ``statistic(scores)``, and the percentile interval.
    """
    s = _check_scores(scores)
    alpha = _alpha(confidence)
    _check_resamples(n_resamples)
    n_runs, n_tasks = s.shape
    rng = np.random.default_rng(seed)
    boot = np.empty(n_resamples)
    if batched is None:
        batched = (
            iqm_of_each
            if statistic is iqm_of_all
            else lambda resamples: np.array([statistic(r) for r in resamples])
        )
    idx = np.empty((min(BOOTSTRAP_BATCH, n_resamples), n_runs, n_tasks), dtype=np.int64)
    for start in range(0, n_resamples, BOOTSTRAP_BATCH):
        stop = min(n_resamples, start + BOOTSTRAP_BATCH)
        for i in range(stop - start):  # one draw per resample, in resample order
            idx[i] = rng.integers(0, n_runs, size=(n_runs, n_tasks))
        block = np.broadcast_to(s, (stop - start, n_runs, n_tasks))
        boot[start:stop] = batched(np.take_along_axis(block, idx[: stop - start], axis=1))
    low, high = np.quantile(boot, [alpha, 1.0 - alpha])
    return Estimate(value=float(statistic(s)), low=float(low), high=float(high))


def probability_of_improvement(
    x: np.ndarray,
    y: np.ndarray,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> Estimate:
    """Average probability that a run of X scores above a run of Y, over tasks.

    Per task, ``P(X > Y) + 0.5 P(X = Y)`` over all pairs of runs (the Mann-Whitney U
    statistic over ``n_x * n_y``); then the mean over tasks. 0.5 means no difference,
    1 that every run of X beats every run of Y on every task.

    Args:
        x: (n_runs_x, n_tasks) scores of algorithm X.
        y: (n_runs_y, n_tasks) scores of algorithm Y; same tasks, the run counts may differ.
        confidence: two-sided coverage.
        n_resamples: bootstrap resamples; X's and Y's runs are resampled independently
            within each task.
        seed: seed of the resampling.

    Returns:
        Estimate of the probability, with the percentile interval.
    """
    xs = _check_scores(x, "x")
    ys = _check_scores(y, "y")
    if xs.shape[1] != ys.shape[1]:
        raise ValueError(f"x and y need the same tasks, got {xs.shape} and {ys.shape}")
    alpha = _alpha(confidence)
    _check_resamples(n_resamples)
    n_x, n_tasks = xs.shape
    n_y = ys.shape[0]
    rng = np.random.default_rng(seed)
    value = 0.0
    boot = np.zeros(n_resamples)
    for t in range(n_tasks):
        diff = xs[:, t, None] - ys[None, :, t]
        wins = (diff > 0) + 0.5 * (diff == 0)  # (n_x, n_y)
        value += wins.mean()
        cx = _resample_counts(rng, n_x, n_resamples)
        cy = _resample_counts(rng, n_y, n_resamples)
        boot += ((cx @ wins) * cy).sum(axis=1) / (n_x * n_y)
    value /= n_tasks
    boot /= n_tasks
    low, high = np.quantile(boot, [alpha, 1.0 - alpha])
    return Estimate(value=float(value), low=float(low), high=float(high))


def performance_profile(
    scores: np.ndarray,
    taus: np.ndarray,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> Curve:
    """Score distribution: the fraction of runs scoring above each threshold tau.

    Runs are pooled over tasks (every task has ``n_runs`` runs, so this is also the mean
    over tasks of the per-task fraction). The band is a stratified percentile bootstrap
    (runs resampled within each task). For increasing ``taus`` the profile and both ends
    of its band are non-increasing.

    Args:
        scores: (n_runs, n_tasks) one score per run and task.
        taus: (K,) thresholds, in the units of the scores.
        confidence: two-sided coverage.
        n_resamples: bootstrap resamples.
        seed: seed of the resampling.

    Returns:
        Curve with ``x`` = taus and ``mean``, ``low``, ``high`` the fraction (K,).
    """
    s = _check_scores(scores)
    tau = np.asarray(taus, dtype=float)
    if tau.ndim != 1:
        raise ValueError(f"taus must have shape (K,), got {tau.shape}")
    alpha = _alpha(confidence)
    _check_resamples(n_resamples)
    n_runs, n_tasks = s.shape
    total = n_runs * n_tasks
    above = s[:, :, None] > tau  # (n_runs, n_tasks, K)
    value = above.sum(axis=(0, 1)) / total
    rng = np.random.default_rng(seed)
    boot = np.zeros((n_resamples, tau.size))
    for t in range(n_tasks):
        counts = _resample_counts(rng, n_runs, n_resamples)
        boot += counts @ above[:, t, :]
    boot /= total
    low, high = np.quantile(boot, [alpha, 1.0 - alpha], axis=0)
    return Curve(x=tau.copy(), mean=value, low=low, high=high)
