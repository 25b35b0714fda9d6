"""The verdict words: one two-sided vocabulary for every claim a table or document judges, so that no word says more
than its interval does. Pure functions of numbers; every reading takes its words from here.

Each word is read on a *named interval*: for a difference the wider of the 95% percentile bootstrap and Welch's
interval (:func:`named_interval`), for one learner's level the wider of the bootstrap and the t interval of its
mean. Zero is checked first, so no word claims a direction that the interval does not:

- a difference with a paper value, oriented so that positive is the paper's claimed direction
  (:func:`difference_word`): the interval contains 0 -> ``no difference detected``; the paper's value inside ->
  ``consistent with the paper's``; wholly beyond it -> ``direction as the paper's, larger``; between 0 and it ->
  ``direction as the paper's, smaller``; wholly below 0 -> ``opposite``;
- one learner's level against the paper's (:func:`level_word`): inside -> ``consistent with the paper's``, else
  ``higher than the paper's`` or ``lower than the paper's`` (a distance: ``closer`` or ``farther than the paper's``);
- a claim of no difference, "converges" or "fails to learn" (:func:`null_word`): the interval contains 0 ->
  ``consistent with the paper's (no difference detected)``, which is no proof of none; else ``unlike the paper's:
  a difference detected``;
- an ordering, from each pair's probability of improvement interval (:func:`ordering_word`): every pair's interval
  above 0.5 -> ``order as the paper's``; any wholly below -> ``order unlike the paper's``; else ``order not
  resolved``.

These words read an unadjusted 95% interval per contrast. The pre-registered readings' ``direction`` column reads
the Holm-adjusted permutation p within a family instead, so the two can differ: a contrast whose interval excludes 0
can still read ``no difference detected`` in ``direction`` once the family's correction is applied (and the
other way round, since a permutation test and an interval are different tests). Those readings also keep their own
rule's word (``magnitude``) in a column of its own, labelled as the pre-registered rule's.
"""

from __future__ import annotations

import math

NO_DIFFERENCE = "no difference detected"
CONSISTENT = "consistent with the paper's"
LARGER = "direction as the paper's, larger"
SMALLER = "direction as the paper's, smaller"
OPPOSITE = "opposite"
HIGHER = "higher than the paper's"
LOWER = "lower than the paper's"
CLOSER, FARTHER = "closer than the paper's", "farther than the paper's"
NULL_HOLDS = f"{CONSISTENT} ({NO_DIFFERENCE})"
NULL_FAILS = "unlike the paper's: a difference detected"
ORDER_AS = "order as the paper's"
ORDER_UNLIKE = "order unlike the paper's"
ORDER_UNRESOLVED = "order not resolved"
UNLIKE = "unlike the paper's"
NOT_TESTABLE = "not testable"
SAYS_CONSISTENT = (CONSISTENT, NULL_HOLDS)
"""The words that place the paper's value inside our interval: the only ones a document may use for agreement."""


def named_interval(low: float, high: float, other_low: float = math.nan, other_high: float = math.nan) -> tuple[float, float]:
    """The wider of two intervals (the bootstrap's and Welch's or the t interval); an undefined second one is ignored."""
    lows = [v for v in (low, other_low) if math.isfinite(v)]
    highs = [v for v in (high, other_high) if math.isfinite(v)]
    return (min(lows), max(highs)) if lows and highs else (math.nan, math.nan)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def difference_word(low: float, high: float, paper: float | None = None) -> str:
    """The word for a difference's interval, positive = the claimed direction (``arm`` better); without a paper
    value only whether a difference is detected and which way ("better" / "worse")."""
    if not _finite(low, high):
        return NOT_TESTABLE
    if low <= 0 <= high:
        return NO_DIFFERENCE
    if high < 0:
        return OPPOSITE if paper is not None else "worse"
    if paper is None:
        return "better"
    if low <= paper <= high:
        return CONSISTENT
    return LARGER if low > paper else SMALLER


def level_word(low: float, high: float, paper: float, distance: bool = False) -> str:
    """The word for one learner's level (a rate; a distance, read as closer or farther) against the paper's value."""
    if not _finite(low, high):
        return NOT_TESTABLE
    if low <= paper <= high:
        return CONSISTENT
    if distance:
        return FARTHER if low > paper else CLOSER
    return HIGHER if low > paper else LOWER


def null_word(low: float, high: float) -> str:
    """The word for a claim that a quantity is 0 (a change that "converges", a gain over chance that "fails")."""
    if not _finite(low, high):
        return NOT_TESTABLE
    return NULL_HOLDS if low <= 0 <= high else NULL_FAILS


def ordering_word(improvement_intervals: list[tuple[float, float]]) -> str:
    """The word for a claimed order from each claimed pair's interval of P(X > Y) (X the side claimed first)."""
    if not improvement_intervals or not all(_finite(low, high) for low, high in improvement_intervals):
        return NOT_TESTABLE
    if any(high < 0.5 for _, high in improvement_intervals):
        return ORDER_UNLIKE
    if all(low > 0.5 for low, _ in improvement_intervals):
        return ORDER_AS
    return ORDER_UNRESOLVED
