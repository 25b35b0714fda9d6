"""The reading of the ablations at the tuning budget and of the held-out check at 10 seeds, by the rule
:mod:`harness.tuned_ablations` pre-registered: each selected configuration's held-out run and each ablation arm
joined into one set of results, and the contrasts evaluated as registry rows (:mod:`.comparisons`): Holm's correction
within the primary family (A1-A4) and within the confirmation (C1-C2), the secondary contrasts uncorrected.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ... import protocol
from ... import tuned_ablations as plan
from ...cast import label
from ...store import run_name, write_csv, write_text
from ...study import selected_trials
from .. import reading
from ..comparisons import Comparison
from ..results import Arm, Results
from ..stats import difference_ci, format_ci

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


DISTANCE = "min_horizontal_distance_m"
"""Shown beside each contrast's success, never read: the final minimum horizontal distance, positive = closer."""


def reading_plan(selected: dict[str, int]) -> reading.Plan:
    """The pre-registered plan: the arms every contrast names, every contrast with its family, the 10 seeds (no
    two-sided words: its committed tables read the pre-registered direction)."""
    return reading.Plan("tuned_ablations", expected_arms(selected), contrasts(), FAMILIES, plan.SEEDS, plan.ALPHA, words=False)


def contrast_table(results: Results, ids: set[str] | None = None) -> pd.DataFrame:
    """The contrasts (all, or those in ``ids``) whose two arms ``results`` holds, with the pre-registered reading
    (``p_holm``, ``direction``, Holm within each family of those read) and the distance beside (``distance_*``)."""
    held = [c for c in contrasts() if {c.arm, c.against} <= set(results.arms) and (ids is None or c.id in ids)]
    chosen = reading.Plan("tuned_ablations", results.arms, tuple(held), FAMILIES, plan.SEEDS, plan.ALPHA, words=False)
    table = reading.read(chosen, results)
    read = set(table["id"])
    closer = {  # the bootstrap alone: nothing is tested on the distance
        c.id: difference_ci(-results.scores(c.arm, c.source, DISTANCE), -results.scores(c.against, c.source, DISTANCE), False)
        for c in chosen.contrasts
        if c.id in read
    }
    beside = pd.DataFrame.from_dict(closer, orient="index")[["estimate", "ci_low", "ci_high"]].add_prefix("distance_")
    return table.join(beside, on="id")


def confirmation_on_new_seeds(results: Results) -> pd.DataFrame:
    """The confirmation contrasts read on the 5 new seeds alone, with the same test."""
    confirmation = {c.id for c in plan.CONFIRMATION}
    return contrast_table(results.of_seeds(plan.NEW_SEEDS), confirmation)


def expected_arms(selected: dict[str, int]) -> dict[str, Arm]:
    """The arms the reading needs, each on :data:`harness.tuned_ablations.SEEDS`: every contrast's two sides."""
    every = {side for c in (*plan.PRIMARY, *plan.SECONDARY, *plan.CONFIRMATION) for side in (c.better, c.baseline)}
    return {name: arm for name, arm in arms(selected).items() if name in every}


def trials_in(runs_root: Path, selected: dict[str, int]) -> tuple[int, int]:
    """How many of the trials the reading needs are complete, and how many it needs."""
    held = reading.seeds_in(reading_plan(selected), runs_root)
    return sum(held.values()), len(held) * len(plan.SEEDS)


def side_label(side: str) -> str:
    """A contrast's side in words: a learner's selected configuration, or an arm and whose configuration it runs."""
    if not side.startswith("arm:"):
        return f"{label(side)} (selected)"
    arm = next(a for a in plan.ARMS if a.name == side.removeprefix("arm:"))
    return f"{arm.name} ({label(arm.algo)} on {label(arm.parent)}'s selection)"


HEADER = (
    "| contrast | what it isolates | better - baseline | success (points) [bootstrap] | Welch | n | p | p (Holm) | "
    "direction | detectable | distance (cm closer) [bootstrap] |\n|---|---|---|---|---|---|---|---|---|---|---|"
)
NOTE = (
    "Which idea carries the gain, at the tuning budget ({episodes:,} episodes, {targets} held-out targets), by the rule "
    "pre-registered above: final evaluation success, positive = the first side better; interval: 95% percentile "
    "bootstrap; Welch: Welch's t interval; p: two-sided exact permutation test, Holm-adjusted within the primary "
    "contrasts (A1-A4) and within the confirmation (C1-C2), the secondary ones (S) uncorrected; direction: the "
    "estimate's sign where that p < {alpha}, else no difference detected; detectable: the true difference these "
    "seeds would flag at p < 0.05 with 80% power (Welch t quantiles); distance: the final minimum horizontal "
    "distance, shown beside and not read. A row marked * compares two different selected configurations. `quick`'s "
    "ablation table stays the 1,000-episode reading."
)


def contrast_markdown(table: pd.DataFrame, seeds: str) -> str:
    """The contrast table as Markdown, one row per contrast, under its note."""
    says = {c.id: c for c in (*plan.PRIMARY, *plan.SECONDARY, *plan.CONFIRMATION)}
    rows = []
    for r in table.itertuples():
        c = says[r.id]
        welch = f"[{100 * r.welch_low:+.0f}, {100 * r.welch_high:+.0f}]"
        holm = "-" if pd.isna(r.family) else f"{r.p_holm:.2g}"
        detectable = f"{100 * r.detectable_t:.0f}" if np.isfinite(r.detectable_t) else "-"  # - : a side has no spread
        rows.append(
            f"| {r.id}{' *' if c.caveat else ''} | {c.says} | {side_label(c.better)} - {side_label(c.baseline)} | "
            f"{format_ci(r.estimate, r.ci_low, r.ci_high, 100, '+.0f')} | {welch} | {r.n} / {r.n_against} | "
            f"{r.p_permutation:.2g} | {holm} | {r.direction} | {detectable} | "
            f"{format_ci(r.distance_estimate, r.distance_ci_low, r.distance_ci_high, 100, '+.1f')} |"
        )
    note = NOTE.format(episodes=protocol.EPISODES, targets=protocol.TEST_TARGETS, alpha=plan.ALPHA)
    return f"{note} Seeds: {seeds}.\n\n{HEADER}\n" + "\n".join(rows) + "\n"


def write_reading(runs_root: Path, tables_dir: Path) -> list[Path]:
    """Once every arm the reading needs has its 10 seeds (nothing before): ``tuned_ablations.{csv,md}`` (the pooled
    10 seeds) and ``tuned_ablations_confirmation.{csv,md}`` (the 5 new seeds alone)."""
    selected = selected_trials(tables_dir)
    done, needed = trials_in(runs_root, selected)
    if done < needed:
        return []
    results = reading.join(reading_plan(selected), runs_root)
    paths = []
    for name, table, seeds in (
        ("tuned_ablations", contrast_table(results), f"{plan.SEEDS[0]}-{plan.SEEDS[-1]}"),
        (
            "tuned_ablations_confirmation",
            confirmation_on_new_seeds(results),
            f"the new {plan.NEW_SEEDS[0]}-{plan.NEW_SEEDS[-1]} alone",
        ),
    ):
        write_csv(tables_dir / f"{name}.csv", table)
        write_text(tables_dir / f"{name}.md", contrast_markdown(table, seeds))
        paths += [tables_dir / f"{name}.csv", tables_dir / f"{name}.md"]
    return paths


PENDING = "Pending: {done} of the {needed} trials this reading needs are in (each contrast's two sides on seeds {seeds}).\n"


def reading_section(tables_dir: Path, runs_root: Path) -> str:
    """The generated section: the pooled table and the confirmation once written, else how many trials are in."""
    pooled, confirmation = tables_dir / "tuned_ablations.md", tables_dir / "tuned_ablations_confirmation.md"
    if not pooled.exists():
        done, needed = trials_in(runs_root, selected_trials(tables_dir))
        return PENDING.format(done=done, needed=needed, seeds=f"{plan.SEEDS[0]}-{plan.SEEDS[-1]}")
    return pooled.read_text() + "\nThe confirmation on the new seeds alone:\n\n" + confirmation.read_text()
