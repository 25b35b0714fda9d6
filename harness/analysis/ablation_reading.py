"""The reading of the ablations at the tuning budget and of the held-out check at 10 seeds, by the rule
:mod:`harness.tuned_ablations` pre-registered: each selected configuration's held-out run and each ablation arm
joined into one set of results, and the contrasts evaluated as registry rows (:mod:`.comparisons`): Holm's correction
within the primary family (A1-A4) and within the confirmation (C1-C2), the secondary contrasts uncorrected.
"""

from __future__ import annotations

import pandas as pd

from .. import protocol
from .. import tuned_ablations as plan
from ..store import run_name
from .comparisons import Comparison, evaluate, read_directions
from .results import Arm, Results

FAMILIES = {c.id: "primary" for c in plan.PRIMARY} | {c.id: None for c in plan.SECONDARY}
FAMILIES |= {c.id: "confirmation" for c in plan.CONFIRMATION}
"""Each contrast's Holm family (None: read uncorrected)."""


def arms(selected: dict[str, int]) -> dict[str, Arm]:
    """Each learner's selected configuration's held-out run (``selected``: its selected trial) under the learner's id,
    and each ablation arm under ``arm:<name>``, as the contrasts name them."""
    learners = {algo: Arm(run_name(protocol.TEST_PROFILE, algo, trial), algo) for algo, trial in selected.items()}
    return learners | {f"arm:{a.name}": Arm(f"{plan.ARM_PREFIX}-{a.name}", a.algo) for a in plan.ARMS}


def contrasts() -> tuple[Comparison, ...]:
    """Every pre-registered contrast: final evaluation success in points, positive = ``better`` better."""
    every = (*plan.PRIMARY, *plan.SECONDARY, *plan.CONFIRMATION)
    return tuple(Comparison(c.id, c.better, "final_eval", plan.METRIC, True, c.baseline, rule="none", what=c.says) for c in every)


def contrast_table(results: Results) -> pd.DataFrame:
    """The contrasts whose two arms ``results`` holds, with the pre-registered reading (``p_holm``, ``direction``)."""
    return read_directions(evaluate(results, contrasts()), FAMILIES, plan.ALPHA)


def confirmation_on_new_seeds(results: Results) -> pd.DataFrame:
    """The confirmation contrasts read on the 5 new seeds alone, with the same test."""
    confirmation = [c for c in contrasts() if FAMILIES[c.id] == "confirmation"]
    return read_directions(evaluate(results.of_seeds(plan.NEW_SEEDS), confirmation), FAMILIES, plan.ALPHA)
