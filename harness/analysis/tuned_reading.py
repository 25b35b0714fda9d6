"""The `paper_tuned` reading, by the rule :mod:`harness.paper_tuned` pre-registered: its four runs and `paper`'s
random floor joined into one set of results, and the primary questions P1-P3 evaluated as registry rows
(:mod:`.comparisons`) with Holm's correction, a direction and, where the paper gives a number, a magnitude verdict.

The reading is read only once every run has all its seeds (:func:`complete`): an interim table would invite reading
a verdict before its data are in.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import paper_tuned as plan
from ..store import completed_trials, run_name
from .comparisons import Comparison, evaluate, read_directions
from .results import Arm, Results


def arms(selected: dict[str, int]) -> dict[str, Arm]:
    """Each learner's `paper_tuned` run (``selected``: its selected trial) and the random floor of `paper`."""
    tuned = {algo: Arm(run_name(plan.NAME, algo, trial), algo) for algo, trial in selected.items()}
    return tuned | {plan.FLOOR[1]: Arm(*plan.FLOOR)}


def complete(runs_root: Path, selected: dict[str, int]) -> bool:
    """Whether every `paper_tuned` run holds all its pre-registered seeds (a diverged seed counts: it is written)."""
    for arm in arms(selected).values():
        seeds = {seed for algo, seed, _ in completed_trials(runs_root, arm.run) if algo == arm.algo}
        if not set(plan.SEEDS) <= seeds:
            return False
    return True


def primary_comparisons() -> tuple[Comparison, ...]:
    """P1-P3 as comparisons: ``better`` against ``baseline``, positive = ``better`` better; a magnitude verdict where
    the paper gives a number."""
    return tuple(
        Comparison(
            q.id,
            q.better,
            q.source,
            q.metric,
            higher_is_better=not q.lower_is_better,
            against=q.baseline,
            relative=q.relative,
            paper=q.paper_value,
            rule="interval" if q.paper_value is not None else "none",
            what=q.says,
        )
        for q in plan.QUESTIONS
    )


def primary_table(results: Results) -> pd.DataFrame:
    """The evaluated P1-P3 with the pre-registered reading: ``p_holm`` (Holm over the three permutation p-values),
    ``direction`` (the estimate's sign where p_holm < ALPHA, else "no difference detected") and ``magnitude`` (the
    interval rule against the paper's value, P1 and P2). Welch's interval is kept for the absolute differences only."""
    table = read_directions(evaluate(results, primary_comparisons()), {q.id: "primary" for q in plan.QUESTIONS}, plan.ALPHA)
    table.loc[table["relative"], ["welch_low", "welch_high"]] = np.nan
    return table.rename(columns={"verdict": "magnitude"})
