"""Small pure statistics over seeds (after rliable): point estimates, bootstrap intervals, curves.

Seeds are the resampling unit. On a single task the stratified bootstrap reduces to a plain percentile
bootstrap over seeds; every function takes an explicit generator seed so tables are byte-stable.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import math
import warnings
from collections.abc import Callable, Iterator

import numpy as np
from scipy import stats as scipy_stats

Statistic = Callable[[np.ndarray], np.ndarray]  # reduces the last axis
BOOTSTRAP_REPS = 10_000


def mean(x: np.ndarray) -> np.ndarray:
    return np.mean(x, axis=-1)


def iqm(x: np.ndarray) -> np.ndarray:
    """Interquartile mean over the last axis: the mean of the middle 50% (25% trimmed from each end)."""
    return scipy_stats.trim_mean(x, 0.25, axis=-1)


def bootstrap_ci(
    values: np.ndarray, statistic: Statistic = mean, reps: int = BOOTSTRAP_REPS, level: float = 0.95, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over the seeds in ``values [n_seeds]``."""
    values = np.asarray(values, np.float64)
    if values.size < 2:  # resampling one seed gives a zero-width "interval": there is none
        return (np.nan, np.nan)
    rng = np.random.default_rng(seed)
    resampled = statistic(values[rng.integers(0, values.size, size=(reps, values.size))])
    alpha = (1 - level) / 2
    low, high = np.quantile(resampled, [alpha, 1 - alpha])
    return float(low), float(high)


def format_ci(value: float, low: float, high: float, scale: float = 1.0, fmt: str = ".2f", unit: str = "") -> str:
    """How every table writes an estimate with its interval: ``value[unit] [low, high]``, or ``[n/a]`` without one (one seed)."""
    interval = f"[{low * scale:{fmt}}, {high * scale:{fmt}}]" if np.isfinite(low) and np.isfinite(high) else "[n/a]"
    return f"{value * scale:{fmt}}{unit} {interval}"


def summarize(values: np.ndarray, seed: int = 0) -> dict[str, float]:
    """n, mean, std (ddof 1), IQM and the 95% bootstrap interval of the mean over seeds."""
    values = np.asarray(values, np.float64)
    low, high = bootstrap_ci(values, mean, seed=seed)
    return {
        "n": int(values.size),
        "mean": float(values.mean()) if values.size else np.nan,
        "std": float(values.std(ddof=1)) if values.size > 1 else np.nan,
        "iqm": float(iqm(values)) if values.size else np.nan,
        "ci_low": low,
        "ci_high": high,
    }


def difference_ci(
    a: np.ndarray, b: np.ndarray, relative: bool, reps: int = BOOTSTRAP_REPS, level: float = 0.95, seed: int = 0
) -> dict[str, float]:
    """mean(a) - mean(b), or that over |mean(b)| when ``relative``, with a bootstrap interval resampling each group's seeds."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)

    def estimate(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        d = x.mean(axis=-1) - y.mean(axis=-1)
        return d / np.abs(y.mean(axis=-1)) if relative else d

    if a.size == 0 or b.size == 0:
        return {"estimate": np.nan, "ci_low": np.nan, "ci_high": np.nan}
    with np.errstate(divide="ignore", invalid="ignore"):
        point = float(estimate(a, b))
    if a.size < 2 or b.size < 2:  # as in bootstrap_ci: no interval from one seed
        return {"estimate": point, "ci_low": np.nan, "ci_high": np.nan}
    rng = np.random.default_rng(seed)
    ra = a[rng.integers(0, a.size, size=(reps, a.size))]
    rb = b[rng.integers(0, b.size, size=(reps, b.size))]
    with np.errstate(divide="ignore", invalid="ignore"):
        resampled = estimate(ra, rb)
    alpha = (1 - level) / 2
    finite = resampled[np.isfinite(resampled)]
    if finite.size == 0:
        return {"estimate": point, "ci_low": np.nan, "ci_high": np.nan}
    low, high = np.quantile(finite, [alpha, 1 - alpha])
    return {"estimate": point, "ci_low": float(low), "ci_high": float(high)}


DETECT_ALPHA, DETECT_POWER = 0.05, 0.8


def detectable_difference(*groups: np.ndarray, alpha: float = DETECT_ALPHA, power: float = DETECT_POWER) -> float:
    """The smallest true difference in means that a two-sided test at level ``alpha`` finds with probability
    ``power``, from the groups' own spread over seeds (normal approximation): one group against a fixed value, or
    two groups against each other. NaN when a group has fewer than two seeds."""
    groups = tuple(np.asarray(g, np.float64) for g in groups)
    if any(g.size < 2 for g in groups):
        return float("nan")
    z = scipy_stats.norm.ppf(1 - alpha / 2) + scipy_stats.norm.ppf(power)
    return float(z * np.sqrt(sum(g.var(ddof=1) / g.size for g in groups)))


PERMUTATIONS = 200_000
"""Splits a permutation test evaluates: every split where there are no more (10 and 10 seeds: 184,756), else this
many drawn at random with a fixed seed."""


def permutation_p_value(a: np.ndarray, b: np.ndarray, seed: int = 0) -> float:
    """Two-sided permutation test of mean(a) - mean(b) for two independent groups of seeds: exact over every split of
    the pooled seeds where they are at most :data:`PERMUTATIONS`, else scipy's ``permutation_test`` on that many
    random splits. NaN when a group has no seed.

    The exact path enumerates the splits itself, with scipy's p-value convention (the observed split among them, ties
    within 100 ulp of the observed difference counted as reached, twice the smaller tail, at most 1): scipy's own
    exact path takes seconds for 10 and 10 seeds, this one milliseconds, and a test keeps the two equal."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.size == 0 or b.size == 0:
        return float("nan")
    pooled, k = np.concatenate([a, b]), a.size
    splits = math.comb(pooled.size, k)
    if splits > PERMUTATIONS:
        result = scipy_stats.permutation_test(
            (a, b),
            lambda x, y, axis: np.mean(x, axis=axis) - np.mean(y, axis=axis),
            permutation_type="independent",
            alternative="two-sided",
            vectorized=True,
            n_resamples=PERMUTATIONS,
            rng=np.random.default_rng(seed),
        )
        return float(result.pvalue)
    first = pooled[_splits(pooled.size, k)]
    null = first.mean(axis=1) - (pooled.sum() - first.sum(axis=1)) / b.size
    observed = a.mean() - b.mean()
    gamma = abs(observed) * 100 * np.finfo(np.float64).eps
    less, greater = np.mean(null <= observed + gamma), np.mean(null >= observed - gamma)
    return float(min(1.0, 2 * min(less, greater)))


@functools.lru_cache(maxsize=8)
def _splits(n: int, k: int) -> np.ndarray:
    """Every choice of ``k`` of ``n`` pooled seeds as rows of indices ``[comb(n, k), k]`` (kept: a report tests many
    pairs of the same sizes)."""
    flat = itertools.chain.from_iterable(itertools.combinations(range(n), k))
    chosen = np.fromiter(flat, np.intp, math.comb(n, k) * k).reshape(-1, k)
    chosen.flags.writeable = False
    return chosen


def welch_interval(a: np.ndarray, b: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Welch's t interval of mean(a) - mean(b) (unequal variances); NaN where a group has fewer than two seeds or
    neither has any spread (there is no standard error)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.size < 2 or b.size < 2 or (a.var() == 0 and b.var() == 0):
        return (float("nan"), float("nan"))
    with _nearly_identical_seeds_allowed():
        interval = scipy_stats.ttest_ind(a, b, equal_var=False).confidence_interval(level)
    return float(interval.low), float(interval.high)


def t_interval(a: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Student's t interval of one group's mean; NaN with fewer than two seeds or no spread."""
    a = np.asarray(a, np.float64)
    if a.size < 2 or a.var() == 0:
        return (float("nan"), float("nan"))
    with _nearly_identical_seeds_allowed():
        interval = scipy_stats.ttest_1samp(a, 0.0).confidence_interval(level)
    return float(interval.low), float(interval.high)


@contextlib.contextmanager
def _nearly_identical_seeds_allowed() -> Iterator[None]:
    """scipy warns of precision loss when the seeds are nearly identical; the interval is then nearly zero wide, as it
    should be, so the warning tells a reader nothing the interval does not."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Precision loss occurred", category=RuntimeWarning)
        yield


def smallest_detectable(spreads: list[tuple[float, int]], alpha: float = 0.05, power: float = 0.8) -> float:
    """The true difference in means that a two-sided Welch test at level ``alpha`` flags with probability ``power``,
    for groups of the given (standard deviation, seeds): one group against a fixed value, or two against each other;
    Student t quantiles at the Welch-Satterthwaite degrees of freedom. NaN where a group has zero spread or fewer than
    two seeds (the seeds say nothing of the noise)."""
    if not spreads or any(n < 2 or not std > 0 for std, n in spreads):
        return float("nan")
    variances = [std**2 / n for std, n in spreads]
    df = sum(variances) ** 2 / sum(v**2 / (n - 1) for v, (_, n) in zip(variances, spreads))
    t = scipy_stats.t.ppf(1 - alpha / 2, df) + scipy_stats.t.ppf(power, df)
    return float(t * math.sqrt(sum(variances)))


def holm(p_values: list[float]) -> list[float]:
    """Holm's step-down adjustment of a family of p-values (in their order): the k-th smallest times (m - k + 1),
    never below the one before it, at most 1. NaN stays NaN and does not count towards m."""
    finite = sorted((p, i) for i, p in enumerate(p_values) if np.isfinite(p))
    adjusted = [float("nan")] * len(p_values)
    running = 0.0
    for k, (p, i) in enumerate(finite):
        running = max(running, min(1.0, (len(finite) - k) * p))
        adjusted[i] = running
    return adjusted


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) over the seeds of two groups: the share of (x_i, y_j) pairs with x_i > y_j, ties counting one half
    (rliable's probability of improvement; the Mann-Whitney U over n m)."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.size == 0 or y.size == 0:
        return float("nan")
    return float(_improvement(x[None, :], y[None, :])[0])


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """:func:`probability_of_improvement` of each row of ``x [reps, n]`` against the same row of ``y [reps, m]``."""
    greater = (x[:, :, None] > y[:, None, :]).mean(axis=(1, 2))
    ties = (x[:, :, None] == y[:, None, :]).mean(axis=(1, 2))
    return greater + 0.5 * ties


def improvement_ci(
    x: np.ndarray, y: np.ndarray, reps: int = BOOTSTRAP_REPS, level: float = 0.95, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of :func:`probability_of_improvement`, each group's seeds resampled."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.size < 2 or y.size < 2:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    rx, ry = x[rng.integers(0, x.size, size=(reps, x.size))], y[rng.integers(0, y.size, size=(reps, y.size))]
    alpha = (1 - level) / 2
    low, high = np.quantile(_improvement(rx, ry), [alpha, 1 - alpha])
    return float(low), float(high)


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average over the last axis; the first points average what is there so far."""
    values = np.asarray(values, np.float64)
    cumulative = np.cumsum(values, axis=-1)
    out = cumulative.copy()
    out[..., window:] = cumulative[..., window:] - cumulative[..., :-window]
    counts = np.minimum(np.arange(1, values.shape[-1] + 1), window)
    return out / counts


def first_crossing(x: np.ndarray, values: np.ndarray, threshold: float) -> float:
    """The first ``x`` at which ``values`` reaches ``threshold``; NaN when it never does."""
    hits = np.flatnonzero(np.asarray(values) >= threshold)
    return float(np.asarray(x)[hits[0]]) if hits.size else np.nan


def mean_and_band(
    curves: np.ndarray, reps: int = 2_000, level: float = 0.95, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over seeds of ``curves [n_seeds, n_points]`` and a pointwise bootstrap band of that mean."""
    curves = np.asarray(curves, np.float64)
    if curves.shape[0] < 2:  # one seed: no band, as in bootstrap_ci
        return curves.mean(axis=0), np.full(curves.shape[1], np.nan), np.full(curves.shape[1], np.nan)
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, curves.shape[0], size=(reps, curves.shape[0]))
    resampled = curves[picks].mean(axis=1)  # [reps, n_points]
    alpha = (1 - level) / 2
    low, high = np.quantile(resampled, [alpha, 1 - alpha], axis=0)
    return curves.mean(axis=0), low, high
