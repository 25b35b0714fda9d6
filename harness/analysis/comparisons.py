"""What is compared, as data: one frozen :class:`Comparison` per comparison (the arms, the per-seed quantity, which
direction is better, absolute or relative, the paper's value, the verdict rule), and one function,
:func:`evaluate`, that turns any list of them into one long tidy table. Every table of comparisons (the headline,
the ablations, the held-out gains, the sensitivity rows, the claims that compare) is a filter and a format of it.

Every row carries the same measures: the estimate with its 95% percentile bootstrap interval over seeds, a
permutation test and a Welch interval beside it (with 5-10 seeds a reader should see all three), the smallest
difference these seeds detect (normal approximation, as the committed tables state it, and with t quantiles), n per
arm and the verdict. Differences are oriented: positive = ``arm`` better.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..cast import label
from ..finals import FINAL_SOURCES
from . import paper, words
from .results import Results
from .stats import (
    bootstrap_ci,
    detectable_difference,
    difference_ci,
    holm,
    permutation_p_value,
    smallest_detectable,
    t_interval,
    welch_interval,
)

MIN_SEEDS = 3
"""Below this a bootstrap over seeds only spans the seeds' own values: no verdict ("not testable")."""
NOT_THE_PAPERS_TASK = "not the paper's task"
NO_DIFFERENCE = words.NO_DIFFERENCE
"""A direction read where the test does not reach its level: never "no difference"."""
RULES = ("interval", "none")
"""How a row's verdict is read: ``interval`` against the paper's value (:func:`verdict`); ``none``: no verdict."""


@dataclass(frozen=True)
class Comparison:
    """``arm`` against ``against`` (another arm), or against the paper's value alone when ``against`` is None, on one
    per-seed quantity (:meth:`Results.scores`: ``source``, ``metric``)."""

    id: str
    arm: str
    source: str
    metric: str
    higher_is_better: bool
    against: str | None = None
    relative: bool = False
    """The difference over the baseline's mean magnitude (the paper's "+44% distance accuracy")."""
    paper: float | None = None
    """The paper's value of the quantity (one arm) or of the difference (two arms); None where it reports none."""
    rule: str = "interval"
    what: str = ""
    """What the comparison isolates, in words (the ablations' first column)."""

    def __post_init__(self) -> None:
        if self.rule not in RULES:
            raise ValueError(f"comparison {self.id!r}: rule {self.rule!r} is not one of {', '.join(RULES)}")
        if self.relative and self.against is None:
            raise ValueError(f"comparison {self.id!r}: a relative difference needs an arm to compare against")


COLUMNS = [
    "id",
    "arm",
    "against",
    "source",
    "metric",
    "relative",
    "n",
    "n_against",
    "arm_mean",
    "against_mean",
    "estimate",
    "ci_low",
    "ci_high",
    "p_permutation",
    "welch_low",
    "welch_high",
    "detectable",
    "detectable_t",
    "paper",
    "verdict",
    "reason",
    "defined",
]


def verdict(row: dict, paper_value: float, difference: bool) -> str:
    """A row's word (:mod:`.words`) against the paper's value, on its named interval: for a difference (oriented,
    positive = ``arm`` better) the wider of the bootstrap and Welch (the bootstrap alone for a relative one), for one
    learner's level the wider of the bootstrap and the t interval of its mean; ``not testable`` without an interval."""
    welch = (math.nan, math.nan) if row["relative"] else (row["welch_low"], row["welch_high"])
    low, high = words.named_interval(row["ci_low"], row["ci_high"], *welch)
    if difference:
        return words.difference_word(low, high, paper_value)
    return words.level_word(low, high, paper_value, distance=row["metric"].endswith("distance_m"))


def evaluate(results: Results, comparisons: Iterable[Comparison]) -> pd.DataFrame:
    """One row per comparison (:data:`COLUMNS`), leaving out those that would say nothing: one naming an arm
    ``results`` lacks (a profile that did not run an ablation's arm), and one on the evaluations' tail where, for
    every arm it names, that tail is the final evaluation itself (one evaluation in the last 10%)."""
    rows = [_row(results, c) for c in comparisons if _informative(results, c)]
    return pd.DataFrame(rows, columns=COLUMNS)


def _informative(results: Results, c: Comparison) -> bool:
    arms = [arm for arm in (c.arm, c.against) if arm is not None]
    if not set(arms) <= set(results.arms):
        return False
    if c.source != "eval_last_10pct":
        return True
    same = [np.array_equal(results.scores(a, c.source, c.metric), results.scores(a, "final_eval", c.metric)) for a in arms]
    return not all(same)


def _row(results: Results, c: Comparison) -> dict:
    a = results.scores(c.arm, c.source, c.metric)
    row = {"id": c.id, "arm": c.arm, "against": c.against, "source": c.source, "metric": c.metric, "relative": c.relative}
    row |= {"n": a.size, "arm_mean": a.mean() if a.size else np.nan, "paper": c.paper, "reason": "", "defined": True}
    if c.against is None:
        low, high = bootstrap_ci(a)
        t_low, t_high = t_interval(a)
        row |= {"n_against": 0, "against_mean": np.nan, "estimate": row["arm_mean"], "ci_low": low, "ci_high": high}
        row |= {"p_permutation": np.nan, "welch_low": t_low, "welch_high": t_high}
        row |= {"detectable": detectable_difference(a), "detectable_t": _t_detectable(a)}
    else:
        b = results.scores(c.against, c.source, c.metric)
        sign = 1.0 if c.higher_is_better else -1.0
        row["defined"] = not (c.relative and (not b.size or b.mean() == 0))
        scale = 1 / abs(b.mean()) if c.relative and row["defined"] else 1.0
        difference = difference_ci(sign * a, sign * b, relative=c.relative)
        welch = welch_interval(sign * a, sign * b)
        row |= {"n_against": b.size, "against_mean": b.mean() if b.size else np.nan, **difference}
        row |= {"p_permutation": permutation_p_value(a, b), "welch_low": welch[0] * scale, "welch_high": welch[1] * scale}
        row |= {"detectable": detectable_difference(a, b) * scale, "detectable_t": _t_detectable(a, b) * scale}
        if not row["defined"]:
            what = "rate" if c.metric in ("success", "success_rate", "collision") else "mean"
            row["reason"] = f"{label(c.against)}'s {what} is 0: a relative change is undefined"
    row["verdict"] = _verdict(results, c, row)
    return row


def _verdict(results: Results, c: Comparison, row: dict) -> str:
    """The rule's verdict, read only where the quantity is defined, has an interval, rests on at least
    :data:`MIN_SEEDS` seeds per arm, and on the paper's task (each failed condition says why in ``reason``)."""
    if c.rule == "none" or c.paper is None:
        return ""
    if not row["defined"]:
        return "not testable"
    judged = verdict(row, c.paper, difference=c.against is not None)
    if judged == words.NOT_TESTABLE:  # no interval (one seed)
        return judged
    if min([row["n"]] + ([row["n_against"]] if c.against is not None else [])) < MIN_SEEDS:
        row["reason"] = f"fewer than {MIN_SEEDS} seeds: too few to judge by"
        return "not testable"
    if any(paper.task_differences(results.config(arm).env) for arm in {c.arm, c.against} - {None}):
        row["reason"] = "the task differs from the paper's"
        return NOT_THE_PAPERS_TASK
    return judged


def _t_detectable(*groups: np.ndarray) -> float:
    """:func:`stats.smallest_detectable` of the groups' own spreads and sizes."""
    return smallest_detectable([(float(g.std(ddof=1)) if g.size > 1 else np.nan, g.size) for g in groups])


HEADLINE = tuple(
    Comparison(
        f"headline:{source}:{metric}:{'relative' if relative else 'absolute'}",
        "cd_maddpg",
        source,
        metric,
        higher_is_better,
        against="ddpg_single",
        relative=relative,
        paper=paper.HEADLINE[metric],
        rule="none",
    )
    for source in FINAL_SOURCES
    for metric, higher_is_better in (("success", True), ("min_horizontal_distance_m", False))
    for relative in (False, True)
)
"""The paper's headline, CD-MADDPG over DDPG-Single, in every source and both forms (the paper does not say which)."""


ABLATION_CONTRASTS = (  # (what the contrast isolates, arm, the arm it is measured against)
    ("decoupling, both with curiosity replay", "cd_maddpg", "ddpg_single_cd_per"),
    ("decoupling, both with uniform replay", "maddpg", "ddpg_single"),
    ("curiosity replay, per-joint agents", "cd_maddpg", "maddpg"),
    ("curiosity replay, single agent", "ddpg_single_cd_per", "ddpg_single"),
    ("curiosity vs TD-error priorities, per-joint agents", "cd_maddpg", "maddpg_td_per"),
    ("the paper's comparison (decoupling + curiosity)", "cd_maddpg", "ddpg_single"),
)
MEASURES = (("train_last_10pct", "min_horizontal_distance_m", False), ("final_eval", "success", True))
"""The measures every study reports: converged minimum distance (training tail) and final evaluation success."""
ABLATIONS = tuple(
    Comparison(f"ablation:{arm}-{against}:{metric}", arm, source, metric, higher, against=against, rule="none", what=what)
    for what, arm, against in ABLATION_CONTRASTS
    for source, metric, higher in MEASURES
)
"""The ablations that separate the paper's two ideas, each in both measures (no paper value: no verdict)."""


CLAIMED = (
    Comparison("claim:success", "cd_maddpg", "final_eval", "success", True, paper=paper.SUCCESS_RATE),
    Comparison("claim:distance", "cd_maddpg", "train_last_10pct", "min_horizontal_distance_m", False, paper=paper.MIN_DISTANCE_M),
    # The paper's "+19%" success could be points or relative; its "+44%" distance accuracy can only be relative.
    Comparison(
        "claim:success_points", "cd_maddpg", "final_eval", "success", True, "ddpg_single", paper=paper.HEADLINE["success"]
    ),
    Comparison(
        "claim:success_relative", "cd_maddpg", "final_eval", "success", True, "ddpg_single", True, paper.HEADLINE["success"]
    ),
    Comparison(
        "claim:distance_relative",
        "cd_maddpg",
        "train_last_10pct",
        "min_horizontal_distance_m",
        False,
        "ddpg_single",
        True,
        paper.HEADLINE["min_horizontal_distance_m"],
    ),
)
"""The paper's claims that are one quantity against its value: CD-MADDPG's success and distance, and its headline."""


def read_directions(table: pd.DataFrame, families: dict[str, str | None], alpha: float) -> pd.DataFrame:
    """The pre-registered reading of a direction: ``p_holm``, Holm's adjustment of the permutation p-values within
    each family (``families``: comparison id -> family, None for a comparison read uncorrected), and ``direction``:
    "better" or "worse" (the estimate's sign) where it is below ``alpha``, else "no difference detected"."""
    table = table.copy()
    table["family"] = [families[i] for i in table["id"]]
    table["p_holm"] = table["p_permutation"].astype(float)
    for family, rows in table.groupby("family", dropna=True).groups.items():
        table.loc[rows, "p_holm"] = holm(list(table.loc[rows, "p_permutation"]))
    table["direction"] = [
        NO_DIFFERENCE if not p < alpha else ("better" if estimate > 0 else "worse")
        for p, estimate in zip(table["p_holm"], table["estimate"])
    ]
    return table


DESCENT_PAIRS = tuple(
    Comparison(f"claim:descent:{a}-{b}", a, "initial_descent", "min_horizontal_distance_m", True, b, rule="none")
    for a, b in itertools.combinations(paper.DESCENT_ORDER, 2)
)
"""The initial descent of the distance curve (figure 7), every pair in the paper's order (positive = the faster drop
as claimed): the claim's ordering verdict reads all six."""
BEST_PAIRS = tuple(
    Comparison(f"claim:best:{other}", "cd_maddpg", "final_eval", "success", True, other, rule="none")
    for other in ("ddpg", "ddpg_single", "maddpg")
)
"""CD-MADDPG's final success against each other learner of the paper (figure 5's "best")."""
DDPG_FAILS = Comparison("claim:ddpg_fails", "ddpg", "train_last_10pct", "min_horizontal_distance_m", False, "random", rule="none")
"""DDPG against the random policy run as a trial (the claim: DDPG comes no closer, a difference of at most 0)."""
CONVERGES = tuple(
    Comparison(f"claim:converges:{column}", "cd_maddpg", "late_trend", column, True, rule="none")
    for column in ("return", "final_angle_deg", "final_height_m")
)
"""CD-MADDPG's reward, angular error and height over the last tenth of training against the tenth before (the claim:
a change of 0)."""
CLAIM_COMPARISONS = CLAIMED + DESCENT_PAIRS + (DDPG_FAILS,) + BEST_PAIRS + CONVERGES
