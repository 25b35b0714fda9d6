"""The reading engine: a pre-registered reading as data (:class:`Plan`: its arms, contrasts, families, seeds and
level) and one function that reads it (:func:`read`): the arms joined once, every contrast evaluated by the pure
statistics (:func:`.comparisons.evaluate`), Holm within each family, the two-sided words (:mod:`.words`) on the
named interval. A reading module (:mod:`.readings`) holds only what is its own: its plan, templates, extra tables.

Reads files only (no torch, no simulator); the plan's numbers come from the pinned plan modules.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .comparisons import Comparison, evaluate, read_directions
from .results import Arm, Results, completed_seeds
from .words import difference_word, level_word, named_interval


@dataclass(frozen=True)
class Plan:
    """What a reading reads: arms (name -> stored run and learner), contrasts, each contrast's Holm family (None: read
    uncorrected), the seeds every arm must hold before it is read, and the two-sided level."""

    name: str
    arms: Mapping[str, Arm]
    contrasts: tuple[Comparison, ...]
    families: Mapping[str, str | None]
    seeds: tuple[int, ...]
    alpha: float = 0.05
    words: bool = True
    """Whether rows carry the two-sided ``word`` (a reading whose committed tables predate the words has none)."""

    def __post_init__(self) -> None:
        unknown = {a for c in self.contrasts for a in (c.arm, c.against) if a is not None} - set(self.arms)
        if unknown:
            raise ValueError(f"reading {self.name!r}: contrasts name arms it lacks: {', '.join(sorted(unknown))}")
        missing = [c.id for c in self.contrasts if c.id not in self.families]
        if missing:
            raise ValueError(f"reading {self.name!r}: contrasts without a family: {', '.join(missing)}")


def seeds_in(plan: Plan, runs_root: Path) -> dict[str, int]:
    """Per arm, how many of the plan's seeds it holds complete."""
    return {name: len(completed_seeds(runs_root, arm) & set(plan.seeds)) for name, arm in plan.arms.items()}


def complete(plan: Plan, runs_root: Path) -> bool:
    """Whether every arm holds every pre-registered seed (a reading is read whole or not at all)."""
    return all(n == len(plan.seeds) for n in seeds_in(plan, runs_root).values())


def join(plan: Plan, runs_root: Path) -> Results:
    """The plan's arms, opened and verified once, restricted to its seeds."""
    return join_arms(runs_root, plan.name, plan.arms).of_seeds(plan.seeds)


def join_arms(runs_root: Path, name: str, arms: Mapping[str, Arm]) -> Results:
    """Arms, opened and verified once, on every seed they hold: for a reading whose arms are those that exist (the
    held-out check reads each run as it comes in). The one place a reading joins runs."""
    return Results.join(runs_root, name, arms)


def read(plan: Plan, results: Results) -> pd.DataFrame:
    """Every contrast of the plan as one tidy row (:data:`.comparisons.COLUMNS`) with ``family``, ``p_holm``,
    ``direction`` and ``word``: the two-sided word on the wider of the bootstrap and Welch (a level: t) intervals,
    against the contrast's paper value where it has one."""
    table = read_directions(evaluate(results, plan.contrasts), dict(plan.families), plan.alpha)
    if plan.words:
        by_id = {c.id: c for c in plan.contrasts}
        table["word"] = [_word(row, by_id[row.id]) for row in table.itertuples()]
    return table


def _word(row, contrast: Comparison) -> str:
    """The two-sided word of one row on its named interval (a relative difference: the bootstrap alone)."""
    welch = (float("nan"),) * 2 if row.relative else (row.welch_low, row.welch_high)
    low, high = named_interval(row.ci_low, row.ci_high, *welch)
    if contrast.against is None:
        return (
            level_word(low, high, contrast.paper, distance=contrast.metric.endswith("distance_m"))
            if contrast.paper is not None
            else ""
        )
    return difference_word(low, high, contrast.paper)
