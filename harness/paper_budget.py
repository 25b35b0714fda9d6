"""The paper-budget protocol, as data: each entrant tuned *at the budget it is read at* (20,000 episodes), by one
synchronous successive-halving search that every entrant goes through alike, then read on fresh seeds by a rule fixed
here, before the first of its trials.

It answers the paper's question as the paper asks it: does CD-MADDPG beat DDPG-Single when each is at its best at the
paper's budget? (The tuning study of :mod:`harness.protocol`, left as committed, selected at 3,000 episodes and is read
at 20,000 only after the fact: `paper_tuned`.) Both wings read this module and it imports nothing of theirs: the
runner (:mod:`harness.run.enter`, ``python -m harness enter``) searches and trains from it, the reading
(:mod:`harness.analysis.readings.paper_budget`) reads by it. paper_repro.md's section "paper_budget:
pre-registration" is generated from it and a test keeps the two equal; a test pins this file's SHA-256 and shows
from git history that it preceded the first of its trials. What is pre-registered here is never edited: a later
reading is added beside it.

**Entrants.** An entrant is a learner (a cast id or an outside ``package.module:factory``) plus its search space (a
TOML file, :mod:`harness.space`). This round: the paper's four learners with the tuning study's spaces
(``spaces/<id>.toml``) and TD3-Single (``examples/td3_single/``), written only against the public learner contract.

**Search.** :data:`TRIALS` trials per entrant: trial 0 is the entrant's default (the search profile itself, no
knob changed), trials 1.. are drawn independently from the space (``numpy.random.default_rng([SAMPLER_SEED,
trial])``; no model of earlier results, so the draws depend on nothing that ran). Every trial trains
:data:`TUNING_SEEDS` as one stacked group on the search profile: the full 20,000-episode configuration (schedules
as fractions of 20,000 episodes x 100 steps), stopped at the rungs. At each rung of :data:`RUNGS` every trial still
in has been trained to that episode; the :func:`keep` best by :func:`rung_score` go on to the next rung (6 -> 2 ->
1; 9 -> 3 -> 1 as designed), and the default always goes on (so that the selection is compared with it at the
reading budget). Synchronous: a rung's decision waits for all of its trials, so it depends on their results, never
on the order they finished in (Optuna's pruners decide by arrival, which under two processes would make a resumed
search differ from an uninterrupted one). A trial that diverges (a non-finite loss or parameter) scores minus
infinity from that rung on.

**Selection.** Of the trials that reached the last rung, the one with the highest :func:`rung_score` at 20,000
episodes; a tie goes to the lower trial number (the default first).

**Reading.** The selected configuration of each entrant on :data:`READING_SEEDS` with :data:`READING_EVAL_SEED`'s
targets at 20,000 episodes (the reading profile): see :data:`MEASURES`, :data:`FAMILIES` and the generated
pre-registration section for what is read and how.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

ENTRANTS = (
    ("ddpg", "spaces/ddpg.toml"),
    ("ddpg_single", "spaces/ddpg_single.toml"),
    ("maddpg", "spaces/maddpg.toml"),
    ("cd_maddpg", "spaces/cd_maddpg.toml"),
    ("examples.td3_single:td3_single", "examples/td3_single/space.toml"),
)
"""This round's entrants: (learner, search space file). An outside entrant is entered the same way (``python -m
harness enter package.module:factory --space FILE``) and read beside these; its space file is its own, committed
before its first trial."""
NAME = "paper_budget"
"""The reading's name: its runs are ``paper_budget-<entrant>``, its tables ``paper_budget_*``, its search files
``results/paper_budget/<entrant>/``."""
SEARCH_PROFILE = "paper_budget_search"
READING_PROFILE = "paper_budget"
"""configs/paper_budget.toml: the paper profile (20,000 episodes x 100 steps, an evaluation of 50 targets every
500 episodes) on the reading seeds and targets, with the compiled update path; configs/paper_budget_search.toml: the
same on the tuning seeds and targets. A test checks both against the numbers below."""
EPISODES = 20_000
EVAL_EVERY = 500
EVAL_TARGETS = 50
TUNING_SEEDS = (3000, 3001)
READING_SEEDS = tuple(range(4000, 4010))
SEARCH_EVAL_SEED = 16_180
READING_EVAL_SEED = 14_142
SAMPLER_SEED = 20_261_250
USED_SEEDS = {
    "training": (*range(0, 10), 1000, 1001, 1002, *range(2000, 2010)),
    "evaluation": (20_261_213, 31_415, 27_182, 900_000),
    "sampler": tuple(range(20_261_214, 20_261_214 + 20)),
}
"""The seeds earlier studies took (the paper profiles, the tuning study's tuning and held-out seeds, their target
seeds, the calibration's, the tuning study's sampler seeds): a test keeps this protocol's disjoint from them."""

DESIGNED_TRIALS = 9
CUT_TRIALS = 6
BUDGET_CORE_HOURS = 25.0
"""Cost first: the design is 9 trials per entrant (the default and 8 drawn). If the estimate made before the first
trial from the committed costs (the generated section shows it) exceeds the budget, the trial count is cut to 6 for
every entrant alike. Nothing else is cut: 10 reading seeds are the reading's power, 2 tuning seeds the least a
stacked trial has, and the rungs are the budget itself; an estimate still over the budget after the cut is run as
it is and reported against what was measured."""
ESTIMATED_CORE_HOURS_AT_DESIGN = 32.1
"""The estimate at the design (9 trials), generated (:func:`harness.analysis.readings.paper_budget.estimate_rows`)
and checked against it by a test: over the budget, so the cut applies."""
TRIALS = CUT_TRIALS if ESTIMATED_CORE_HOURS_AT_DESIGN > BUDGET_CORE_HOURS else DESIGNED_TRIALS
RUNGS = (2_000, 6_000, 20_000)
ETA = 3
"""Successive halving with eta 3: after rung i the best TRIALS / 3^(i+1) (rounded up) go on: 6 -> 2 -> 1 (9 -> 3 -> 1
as designed), the default beside them."""
UPDATE = "compiled"
"""The update path of the four learners (``learner.update``): the pure compiled step, whose learning the
pre-registered comparison (:mod:`harness.update_paths`) found no difference from the reference step's in (all four
contrasts: no difference detected). An outside entrant runs its own update; the leaderboard says which."""

SCORE_LAST_EVALUATIONS = 4
SCORE_DISTANCE_WEIGHT = 0.5
SCORE_DISTANCE_SCALE_M = 0.30
"""The objective: an evaluation scores success_rate + 0.5 * clip(1 - min_horizontal_distance_m / 0.30, 0, 1) (the
tuning study's score: success alone ties at 0 at the low rungs); a trial's score at a rung is the mean of the last 4
evaluation scores up to that rung's episode, per tuning seed, then the mean over the seeds."""


def evaluation_score(success_rate: float, min_horizontal_distance_m: float) -> float:
    """One evaluation's score (see :data:`SCORE_DISTANCE_WEIGHT`)."""
    closeness = min(1.0, max(0.0, 1.0 - min_horizontal_distance_m / SCORE_DISTANCE_SCALE_M))
    return success_rate + SCORE_DISTANCE_WEIGHT * closeness


def rung_score(evaluations: Mapping[int, Sequence[tuple[int, float, float]]], rung: int) -> float:
    """A trial's score at ``rung``: per seed the mean score of its last :data:`SCORE_LAST_EVALUATIONS` evaluations
    at episodes up to ``rung`` (``evaluations``: seed -> (episode, success_rate, min_horizontal_distance_m)), then the
    mean over the seeds. NaN where a seed has not reached the rung or a value is not finite."""
    per_seed = []
    for rows in evaluations.values():
        upto = sorted((e, s, d) for e, s, d in rows if e <= rung)
        if not upto or upto[-1][0] != rung:
            return math.nan
        scores = [evaluation_score(s, d) for _, s, d in upto[-SCORE_LAST_EVALUATIONS:]]
        per_seed.append(sum(scores) / len(scores))
    mean = sum(per_seed) / len(per_seed) if per_seed else math.nan
    return mean if math.isfinite(mean) else math.nan


def keep(rung_index: int, trials: int | None = None) -> int:
    """How many trials go on from rung ``rung_index`` (0: the first) besides the default: ``trials`` (the protocol's
    :data:`TRIALS`) over ETA to the power of the rungs passed, rounded up (9 -> 3 -> 1; 6 -> 2 -> 1)."""
    return math.ceil((TRIALS if trials is None else trials) / ETA ** (rung_index + 1))


def promoted(scores: Mapping[int, float], rung_index: int, trials: int | None = None) -> list[int]:
    """The trials that go on from rung ``rung_index`` (``scores``: trial -> its score there; NaN or -inf for one that
    diverged): the :func:`keep` best (a tie to the lower number), and the default (trial 0) unless it diverged; in
    trial order."""
    finite = {t: s for t, s in scores.items() if math.isfinite(s)}
    ranked = sorted(finite, key=lambda t: (-finite[t], t))[: keep(rung_index, trials)]
    return sorted(set(ranked) | ({0} & set(finite)))


def selected(scores: Mapping[int, float]) -> int | None:
    """The selection from the last rung's scores: the highest (a tie to the lower number); None if none is finite."""
    finite = {t: s for t, s in scores.items() if math.isfinite(s)}
    return min(finite, key=lambda t: (-finite[t], t)) if finite else None


MEASURES = (
    ("eval_last_4", "success", True, "final success: the mean of the last 4 evaluations (episodes 18,500-20,000)"),
    (
        "train_last_10pct",
        "min_horizontal_distance_m",
        False,
        "converged distance: the mean minimum horizontal distance over the last 10% of training episodes",
    ),
)
"""(source, metric, higher is better, words): the two measures every contrast is read on."""
TO_SUCCESS = 0.9
"""Episodes to 90% success: the first evaluation at which the mean of the last 4 evaluations (that one included)
reaches 0.9; a seed that never does is censored at the budget (shown as "> 20,000"), and an entrant's median is
"> 20,000" when half its seeds or more are censored. Reported per entrant, not contrasted."""
BASELINES = ("ddpg_single", "cd_maddpg")
FAMILIES = {
    "vs DDPG-Single": "every other entrant minus DDPG-Single, on both measures; Holm over the family",
    "vs CD-MADDPG": "every other entrant minus CD-MADDPG, on both measures; Holm over the family",
    "paper": "P1-P3 under this protocol (P1 +19 points, P2 +44% relative distance, P3 no value); Holm over the three",
}
PAPER_QUESTIONS = (
    ("P1", "cd_maddpg", "ddpg_single", "eval_last_4", "success", False, 0.19),
    ("P2", "cd_maddpg", "ddpg_single", "train_last_10pct", "min_horizontal_distance_m", True, 0.44),
    ("P3", "cd_maddpg", "maddpg", "eval_last_4", "success", False, None),
)
"""(id, arm, against, source, metric, relative, the paper's value): the paper's three questions under this protocol;
P1 and P3 on the final success as defined above (not one snapshot), P2 the relative improvement of the converged
distance, (d_single - d_cd) / d_single."""
ALPHA = 0.05
LEVEL = 0.95
POWER = 0.8
"""Every test two-sided at 0.05 after Holm within its family; every interval 95%; the detectable difference at 80%
power with t quantiles. Beside each bootstrap interval: the exact permutation p and Welch's interval. The words are
the two-sided ones (:mod:`harness.analysis.words`) on the wider of the bootstrap and Welch intervals."""
BEST_GROUP = (
    "Instead of bare ranks: the entrant with the highest mean final success, and the group of entrants not "
    "distinguishable from it (the named interval of their difference to it contains 0; uncorrected, and the best is "
    "chosen from the same data, so the group is generous)."
)
DIVERGENCE = (
    "A reading seed whose learner diverges counts at its last finite evaluations and its training episodes up to the "
    "divergence; none is excluded, and the count is shown beside n."
)
CPU_KINDS = (
    "Each seed's CPU kind is recorded (meta.json); where an entrant's seeds ran on more than one kind, the leaderboard says so."
)
