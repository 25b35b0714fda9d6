"""The pre-registration of `paper_tuned`, as data: the paper's question at the paper's budget with every method
**tuned** (at the configuration the pre-registered tuning study selected at 3,000 episodes), beside the **default**
(untuned) `paper` profile, and the rule that reads it.

Committed before the first `paper_tuned` trial ran. paper_repro.md's section "paper_tuned: pre-registration" is
generated from this module (:mod:`harness.analysis.verdict`) and a test keeps the two equal, so an edit made after
the runs shows as a change. Like :mod:`harness.protocol` (the tuning study's, left as committed) it imports nothing of
either wing: the runner trains from it, the analysis reads by it.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import protocol
from .cast import PAPER_ALGORITHMS

BASE_PROFILE = "paper"
"""Each run is the base profile (its budget of 20,000 episodes x 100 steps, its seeds and evaluation targets) with
one learner's selected knob values: ``harness.run.tune.heldout_config(algo, profile="paper")``."""
NAME = "paper_tuned"
"""The reading's name: its runs are stored as ``paper_tuned-<algo>-<selected trial>``, its tables and figures as
``paper_tuned_*``. A profile cannot hold four configurations (one ``[learner]`` and ``[env]`` table; the store refuses
mixed configurations under one name), hence four runs, joined by the reader with `paper`'s random floor."""
ALGORITHMS = PAPER_ALGORITHMS
SEEDS = tuple(range(10))
"""`paper`'s seeds and evaluation targets, on purpose: tuned and default runs of a learner share their seeds."""
FLOOR = ("paper", "random")
"""The random floor comes from the `paper` run: it has no configuration to tune."""
SCHEDULES = (
    "The selected schedules keep their fractions of the budget (noise decay and PER beta are searched as fractions, "
    "and all four selected noise schedules decay over the whole budget: 2 M steps at 20,000 episodes, not the 0.3 M "
    "steps they took at 3,000), because what the search selected is a shape over training, and its absolute length "
    "would leave the noise at its floor for 85% of the paper's budget, a configuration no trial tried."
)


@dataclass(frozen=True)
class Question:
    """One primary question: ``better`` minus ``baseline`` on one per-seed quantity, unpaired (independent seeds)."""

    id: str
    better: str
    baseline: str
    metric: str
    """A per-seed quantity of :func:`harness.finals.per_seed_final`: (source, metric)."""
    source: str
    relative: bool
    """The paper's relative form: (baseline - better) / baseline of a distance (smaller is better)."""
    lower_is_better: bool
    paper_value: float | None
    """The paper's number the magnitude is read against; None: the paper gives none (direction only)."""
    says: str
    caveat: str = ""


QUESTIONS = (
    Question(
        "P1",
        "cd_maddpg",
        "ddpg_single",
        "success",
        "final_eval",
        relative=False,
        lower_is_better=False,
        paper_value=0.19,
        says="CD-MADDPG minus DDPG-Single, final evaluation success, in points (the paper's +19%)",
    ),
    Question(
        "P2",
        "cd_maddpg",
        "ddpg_single",
        "min_horizontal_distance_m",
        "train_last_10pct",
        relative=True,
        lower_is_better=True,
        paper_value=0.44,
        says="CD-MADDPG over DDPG-Single, relative improvement of the converged minimum distance (mean over the last "
        "10% of training episodes; (d_single - d_cd) / d_single, the paper's +44% distance accuracy)",
    ),
    Question(
        "P3",
        "cd_maddpg",
        "maddpg",
        "success",
        "final_eval",
        relative=False,
        lower_is_better=False,
        paper_value=None,
        says="CD-MADDPG (its selection) minus MADDPG (its selection), final evaluation success, in points",
        caveat="It compares two different selected configurations (PER knobs, update schedule and collision reward all "
        "differ): not a clean test of curiosity, which the ablations at the tuning budget are",
    ),
)
ALPHA = 0.05
"""Two-sided level of every test, after Holm's correction over the three questions."""
LEVEL = 0.95
"""Of every interval."""
POWER = 0.8
POWER_SPREADS = protocol.TEST_SEEDS
"""The power statement reads each learner's spread over these held-out seeds (its selected configuration at 3,000
episodes, the check committed before this reading), projected to len(SEEDS) seeds per side."""
DIVERGENCE = (
    "A seed whose learner diverges (a non-finite loss or parameter) is written as it stood and counts at its last finite "
    "evaluation (success) and over its training episodes up to the divergence (the converged distance: the last 10% of "
    "them); no seed is excluded, the count of diverged seeds is shown beside n, and the rest of its stacked group "
    "resumes without it from their last checkpoint."
)
WORSE_THAN_DEFAULT = (
    "If a tuned configuration does worse at 20,000 episodes than its default `paper` run, both are reported as measured: "
    "nothing is re-selected, re-tuned or rerun."
)
