"""The paper's claims, one row each, against our measurements with a verdict.

Verdict words (one vocabulary for every claim, :mod:`.words`, stated in paper_repro.md), each read on a named
interval (the wider of the 95% bootstrap interval over seeds and Welch's or the t interval):

- a level (96% success, 1.45 cm): ``consistent with the paper's`` when the paper's value lies inside, else
  ``higher than the paper's`` / ``lower than the paper's``;
- a difference against DDPG-Single (+19 points, +44%): ``no difference detected`` when the interval contains 0,
  ``consistent with the paper's``, ``direction as the paper's, larger`` / ``smaller``, or ``opposite``;
- a claim of no difference ("converges", "DDPG fails to learn"): ``consistent with the paper's (no difference
  detected)``, which is not proof of none, or ``unlike the paper's: a difference detected``;
- an ordering, from each pair's P(X > Y) interval: ``order as the paper's``, ``order unlike the paper's`` or
  ``order not resolved``;
- ``not testable``: the quantity is undefined at this profile (a budget shorter than the claim needs, a
  ratio over a zero baseline, fewer than 3 seeds), with the reason;
- ``not the paper's task``: the profile's success thresholds, target region or episode length differ from the
  paper's (:data:`paper.TASK`; e.g. ``smoke``'s eased task), so its numbers say nothing about the claim.

Every table states the task its rows rest on (column ``task``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..cast import RANDOM, label
from . import paper, words
from .comparisons import (
    BEST_PAIRS,
    CLAIM_COMPARISONS,
    CLAIMED,
    CONVERGES,
    DDPG_FAILS,
    DESCENT_PAIRS,
    MIN_SEEDS,
    NOT_THE_PAPERS_TASK,
    Comparison,
    evaluate,
)
from .results import CONVERGENCE_FRACTION, DESCENT_FRACTION, Results, curves
from .stats import DETECT_ALPHA, DETECT_POWER, format_ci, improvement_ci, probability_of_improvement

PAPER_ORDER = paper.DESCENT_ORDER
PEAK_EPISODE, PEAK_BAND = paper.PEAK_EPISODE, paper.PEAK_BAND
# The claims' wording, shared by their rows and by the rows that say a claim cannot be judged yet.
CLAIM_SUCCESS = "CD-MADDPG final success rate"
CLAIM_DISTANCE = "CD-MADDPG converged minimum distance"
CLAIM_POINTS = "success rate: CD-MADDPG over DDPG-Single (absolute points)"
CLAIM_SUCCESS_RELATIVE = "success rate: CD-MADDPG over DDPG-Single (relative)"
CLAIM_DISTANCE_RELATIVE = "distance accuracy: CD-MADDPG over DDPG-Single (relative)"
EVALUATION_NOTE = "final evaluation of the deterministic policy on the fixed targets"
NO_SUCCESS = "no algorithm succeeds at this budget"
CLAIM_DESCENT = "initial descent of the distance curve: CD-MADDPG > DDPG-Single > MADDPG > DDPG"
CLAIM_DDPG_FAILS = "DDPG fails to learn (its distance does not improve on chance)"
CLAIM_BEST = "CD-MADDPG has the best success rate of the four (figure 5)"
CLAIM_PEAK = "CD-MADDPG's success peaks near 13,000 episodes, then stays within 80-100%"
CLAIM_CONVERGES = "CD-MADDPG's {} converges (figures 6, 8, 9)"  # reward, angular error, height
ORDER_TEXT, PEAK_TEXT = " > ".join(label(a) for a in PAPER_ORDER), "peak ~13,000; 80-100% after"


@dataclass(frozen=True)
class ClaimWording:
    """How a claim of :data:`comparisons.CLAIMED` reads in the claims table: the claim, the paper's value in words,
    what our number is, and its unit (points, cm or %)."""

    comparison: Comparison
    claim: str
    paper: str
    note: str
    unit: str

    @property
    def arms(self) -> tuple[str, ...]:
        return tuple(a for a in (self.comparison.arm, self.comparison.against) if a is not None)


def _claimed_groups() -> list[list[ClaimWording]]:
    """The claims of :data:`comparisons.CLAIMED`, in the table's order, grouped by the learners they need."""
    by_id = {c.id: c for c in CLAIMED}
    success, distance = f"{paper.SUCCESS_RATE:.0%}", f"{paper.MIN_DISTANCE_M * 100:g} cm"
    points, relative = f"+{paper.HEADLINE['success']:.0%}", f"+{paper.HEADLINE['min_horizontal_distance_m']:.0%}"
    tail = "converged minimum distance (last 10% of training)"
    return [
        [
            ClaimWording(by_id["claim:success"], CLAIM_SUCCESS, success, EVALUATION_NOTE, "%"),
            ClaimWording(by_id["claim:distance"], CLAIM_DISTANCE, distance, "mean over the last 10% of training episodes", " cm"),
        ],
        [
            ClaimWording(by_id["claim:success_points"], CLAIM_POINTS, points, "final evaluation success", " points"),
            ClaimWording(by_id["claim:success_relative"], CLAIM_SUCCESS_RELATIVE, points, "final evaluation success", "%"),
            ClaimWording(by_id["claim:distance_relative"], CLAIM_DISTANCE_RELATIVE, relative, tail, "%"),
        ],
    ]


def _ours(r: pd.Series, unit: str) -> str:
    """Our estimate with its interval, in percent (a rate, a difference) or cm (a distance); '-' where undefined."""
    if not r["defined"]:
        return "-"
    if pd.isna(r["against"]):
        return format_ci(r["estimate"], r["ci_low"], r["ci_high"], 100, ".3g", unit)
    return format_ci(r["estimate"], r["ci_low"], r["ci_high"], 100, "+.3g", "%")


def _n(r: pd.Series) -> str:
    return str(r["n"]) if pd.isna(r["against"]) else f"{r['n']} / {r['n_against']}"


def _shown_detectable(r: pd.Series, unit: str) -> str:
    """The row's detectable difference (t quantiles) in the claim's unit; '-' without one."""
    if not r["defined"] or not np.isfinite(r["detectable_t"]):
        return "-"
    shown = " points" if unit == "%" and pd.isna(r["against"]) else unit
    return f"{r['detectable_t'] * 100:.3g}{shown}"


def _tests(r: pd.Series, sign: float = 1.0, scale: float = 100.0) -> str:
    """Beside the bootstrap interval: the permutation p-value and Welch's interval of a difference (Welch's only for
    an absolute one), or the t interval of one learner's mean; ``sign`` -1 reads the difference the other way."""
    if not r["defined"]:
        return "-"
    low, high = sorted((sign * r["welch_low"] * scale, sign * r["welch_high"] * scale))
    if pd.isna(r["against"]):
        return f"t [{low:.3g}, {high:.3g}]"
    return f"p = {r['p_permutation']:.2g}" + ("" if r["relative"] else f"; Welch [{low:+.3g}, {high:+.3g}]")


def _improvements(results: Results, pairs: pd.DataFrame) -> tuple[str, str]:
    """P(X > Y) with its bootstrap interval for each pair of an ordering claim (X the side claimed better; both
    orderings' quantities are higher-is-better: the descent's drop, final success), and the order's word from them."""
    parts, intervals = [], []
    for _, r in pairs.iterrows():
        x, y = (results.scores(arm, r["source"], r["metric"]) for arm in (r["arm"], r["against"]))
        low, high = improvement_ci(x, y)
        intervals.append((low, high))
        parts.append(f"{label(r['arm'])} > {label(r['against'])} {probability_of_improvement(x, y):.2f} [{low:.2f}, {high:.2f}]")
    return "P(X > Y): " + "; ".join(parts), words.ordering_word(intervals)


def _least_detectable(pairs: pd.DataFrame, unit: str) -> str:
    """The largest of the pairs' detectable differences (the pair these seeds resolve least), in cm or points."""
    value = max(pairs["detectable_t"])  # in the registry's order, as Python's max keeps the first of equals
    return "-" if not np.isfinite(value) else f"{value * 100:.3g}{unit}"


@dataclass
class _ClaimRows:
    """The claims table as it is built: one row per claim, each judged "not testable" where too few seeds or no trials
    stand behind it, and none judged on a task other than the paper's."""

    present: set[str]
    profile: str
    differences: list[str]
    rows: list[dict] = field(default_factory=list)

    def add(
        self, claim: str, claimed: str, ours: str, n: str, result: str, note: str, detectable: str = "-", tests: str = "-"
    ) -> None:
        counts = [int(v) for v in n.split("/") if v.strip().isdigit()]
        if counts and min(counts) < MIN_SEEDS and result != "not testable":
            result, note = "not testable", f"fewer than {MIN_SEEDS} seeds: too few to judge by; {note}"
        if self.differences and result != "not testable":
            result = NOT_THE_PAPERS_TASK
        self.rows.append(
            {
                "claim": claim,
                "paper": claimed,
                "ours": ours,
                "tests": tests,
                "n_seeds": n,
                "detectable": detectable,
                "verdict": result,
                "note": note,
            }
        )

    def available(self, claims: tuple[tuple[str, str], ...], *algos: str) -> bool:
        """True when every algorithm has trials; otherwise each claim gets a "not testable" row naming what is missing."""
        missing = [label(a) for a in algos if a not in self.present]
        for claim, claimed in claims if missing else ():
            self.add(
                claim,
                claimed,
                "-",
                "0",
                "not testable",
                f"no complete trial of {', '.join(missing)} in profile `{self.profile}` yet",
            )
        return not missing


def claims_table(results: Results) -> pd.DataFrame:
    """One row per claim: the paper's statement and value, ours with interval and n, the verdict, a note and the task."""
    env = paper.common_task(config.env for config in results.configs.values())
    table = _ClaimRows(set(results.arms), results.name, paper.task_differences(env))
    evaluated = evaluate(results, CLAIM_COMPARISONS).set_index("id")
    _comparison_rows(table, evaluated)
    _descent_row(table, results, evaluated)
    _ddpg_fails_row(table, evaluated)
    _best_row(table, results, evaluated)
    _late_rows(table, results, evaluated)
    return pd.DataFrame(table.rows).assign(task=paper.task_description(env), task_differences="; ".join(table.differences))


def _comparison_rows(table: _ClaimRows, evaluated: pd.DataFrame) -> None:
    """The claims that are one registered comparison each (:data:`CLAIMS`), group by group."""
    for group in _claimed_groups():
        if table.available(tuple((w.claim, w.paper) for w in group), *group[0].arms):
            for w in group:
                r = evaluated.loc[w.comparison.id]
                note = w.note if r["verdict"] != "not testable" or not r["reason"] else f"{r['reason']}; {w.note}"
                note = r["reason"] if not r["defined"] else note  # an undefined quantity: the reason is all there is
                table.add(w.claim, w.paper, _ours(r, w.unit), _n(r), r["verdict"], note, _shown_detectable(r, w.unit), _tests(r))


def _descent_row(table: _ClaimRows, results: Results, evaluated: pd.DataFrame) -> None:
    """The paper's order of the four by how fast their distance falls early, from the six pairwise intervals."""
    if not table.available(((CLAIM_DESCENT, ORDER_TEXT),), *PAPER_ORDER):
        return
    pairs = evaluated.loc[[c.id for c in DESCENT_PAIRS]]
    drop = {algo: results.scores(algo, "initial_descent", "min_horizontal_distance_m") for algo in PAPER_ORDER}
    improvements, word = _improvements(results, pairs)
    ours_order = sorted(PAPER_ORDER, key=lambda algo: -drop[algo].mean())
    table.add(
        CLAIM_DESCENT,
        ORDER_TEXT,
        " > ".join(f"{label(a)} {drop[a].mean() * 100:.1f} cm" for a in ours_order),
        "/".join(str(drop[a].size) for a in ours_order),
        word,
        f"drop of the smoothed minimum distance over the first {DESCENT_FRACTION:.0%} of training; verdict from the "
        "six pairs' P(X > Y) intervals",
        _least_detectable(pairs, " cm (least detectable pair)"),
        improvements,
    )


def _ddpg_fails_row(table: _ClaimRows, evaluated: pd.DataFrame) -> None:
    """The paper's DDPG ends no closer than random: DDPG's converged distance minus the random floor's."""
    if not table.available(((CLAIM_DDPG_FAILS, "no better than random"),), "ddpg", RANDOM):
        return
    r = evaluated.loc[DDPG_FAILS.id]  # positive = DDPG closer; the claim reads DDPG's distance minus random's
    farther, low, high = -r["estimate"], -r["ci_high"], -r["ci_low"]
    named = words.named_interval(low, high, -r["welch_high"], -r["welch_low"])
    table.add(
        CLAIM_DDPG_FAILS,
        "no better than random",
        f"DDPG minus random {format_ci(farther, low, high, 100, '+.3g', ' cm')}",
        _n(r),
        words.CONSISTENT if named[0] > 0 else words.null_word(*named),  # farther than random is no better either
        "converged minimum distance against the uniform random policy run as a trial",
        _shown_detectable(r, " cm"),
        _tests(r, sign=-1.0),
    )


def _best_row(table: _ClaimRows, results: Results, evaluated: pd.DataFrame) -> None:
    """CD-MADDPG the best of the four: its final success minus each other's, judged as an ordering."""
    if not table.available(((CLAIM_BEST, "best"),), *PAPER_ORDER):
        return
    pairs = evaluated.loc[[c.id for c in BEST_PAIRS]]
    anyone = any(np.any(results.scores(a, "final_eval", "success") > 0) for a in PAPER_ORDER)
    improvements, word = _improvements(results, pairs)
    table.add(
        CLAIM_BEST,
        "best",
        ", ".join(f"vs {label(r['against'])} {r['estimate'] * 100:+.3g} points" for _, r in pairs.iterrows()),
        str(pairs["n"].iloc[0]),
        word if anyone else words.NOT_TESTABLE,
        "final evaluation success, CD-MADDPG minus each other algorithm" if anyone else "no algorithm succeeds at this budget",
        _least_detectable(pairs, " points (least detectable pair)"),
        improvements if anyone else "-",
    )


CONVERGING_VALUES = (("return", "reward"), ("final_angle_deg", "angular error"), ("final_height_m", "height"))


def _late_rows(table: _ClaimRows, results: Results, evaluated: pd.DataFrame) -> None:
    """CD-MADDPG's late training: its success peak near episode 13,000 and a steady band after it, and its reward,
    angular error and height converging."""
    late_claims = (
        (CLAIM_PEAK, PEAK_TEXT),
        *((CLAIM_CONVERGES.format(what), "converges (values lost)") for _, what in CONVERGING_VALUES),
    )
    if not table.available(late_claims, "cd_maddpg"):
        return
    if results.budget < PEAK_EPISODE:
        table.add(
            CLAIM_PEAK, PEAK_TEXT, "-", "-", "not testable", f"profile `{table.profile}` trains {results.budget:,} episodes"
        )
    else:
        x, success_curves = curves(results.episodes, "cd_maddpg", "success")
        mean_curve = success_curves.mean(axis=0)
        peak = int(x[int(np.argmax(mean_curve))])
        after = mean_curve[x >= peak]
        inside = PEAK_BAND[0] <= after.min() and after.max() <= PEAK_BAND[1]
        near = abs(peak - PEAK_EPISODE) <= 0.2 * PEAK_EPISODE
        table.add(
            CLAIM_PEAK,
            PEAK_TEXT,
            f"peak at episode {peak:,} ({mean_curve.max():.2f}); after it {after.min():.2f}-{after.max():.2f}",
            str(success_curves.shape[0]),
            words.CONSISTENT if inside and near else words.UNLIKE,
            "seed-mean of the smoothed training success; 'near' = within 20% of 13,000 episodes",
        )
    for (column, what), comparison in zip(CONVERGING_VALUES, CONVERGES):
        r = evaluated.loc[comparison.id]
        scale, unit = (100, " cm") if column == "final_height_m" else (1, "")
        table.add(
            CLAIM_CONVERGES.format(what),
            "converges (values lost)",
            f"change over the last {CONVERGENCE_FRACTION:.0%}: "
            + format_ci(r["estimate"], r["ci_low"], r["ci_high"], scale, ".3g", unit),
            str(r["n"]),
            words.null_word(*words.named_interval(r["ci_low"], r["ci_high"], r["welch_low"], r["welch_high"])),
            "converged = no change between the last two tenths of training: the claim is the value 0, which an "
            "interval can be consistent with but never prove",
            "-" if not np.isfinite(r["detectable_t"]) else f"{r['detectable_t'] * scale:.3g}{unit}",
            _tests(r, scale=scale),
        )


CLAIMS_INTRO = (
    "Profile `{profile}`. Task: {task}. Intervals: 95% bootstrap over seeds; n = seeds (ours / baseline where two); "
    "tests, beside the bootstrap: for a difference the two-sided permutation p-value and Welch's t interval (absolute "
    "differences), for one learner's value the t interval of its mean, for an ordering the probability of improvement "
    "P(X > Y) of each pair with its bootstrap interval; detectable = the true difference these seeds would flag at "
    "p < {alpha} with {power:.0%} power (two-sided Welch t test, t quantiles, from the seeds' own spread; against the "
    "paper's value for one learner, between the two for a comparison)."
)
NOT_THE_TASK = "**Not the paper's task**, so no claim is judged on it: {differences}."
CLAIMS_HEADER = "| claim | paper | ours | tests | n | detectable | verdict | note |\n|---|---|---|---|---|---|---|---|"


def claims_markdown(table: pd.DataFrame, profile: str) -> str:
    """The claims table as Markdown under its note (and, off the paper's task, the line that says so)."""
    task, differences = (table["task"].iloc[0], table["task_differences"].iloc[0]) if len(table) else ("-", "")
    lines = [CLAIMS_INTRO.format(profile=profile, task=task, alpha=DETECT_ALPHA, power=DETECT_POWER), ""]
    if differences:
        lines += [NOT_THE_TASK.format(differences=differences), ""]
    lines.append(CLAIMS_HEADER)
    for _, r in table.iterrows():
        cells = (r["claim"], r["paper"], r["ours"], r["tests"], r["n_seeds"], r["detectable"], f"**{r['verdict']}**", r["note"])
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"
