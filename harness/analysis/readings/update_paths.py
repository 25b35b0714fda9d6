"""The learning comparison between the two update paths, by the rule :mod:`harness.update_paths` pre-registered:
each learner's compiled run beside its committed reference run, four contrasts, Holm over the four, the two-sided
words. Read only once every run holds all its seeds."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ... import update_paths as plan
from ...cast import label
from ...store import write_csv, write_text
from .. import reading
from ..comparisons import Comparison
from ..results import Arm
from ..stats import format_ci

NAME = "update_paths"


def arms() -> dict[str, Arm]:
    """``<algo>:reference`` and ``<algo>:compiled`` for each learner of the comparison."""
    pairs = {}
    for algo, run in plan.RUNS.items():
        pairs[f"{algo}:reference"] = Arm(run, algo)
        pairs[f"{algo}:compiled"] = Arm(run + plan.COMPILED_SUFFIX, algo)
    return pairs


def contrasts() -> tuple[Comparison, ...]:
    """Compiled minus reference, per learner and measure (positive = compiled better: higher success, closer)."""
    return tuple(
        Comparison(f"{algo}:{metric}", f"{algo}:compiled", source, metric, higher, f"{algo}:reference", rule="none")
        for algo in plan.RUNS
        for source, metric, higher in plan.MEASURES
    )


def reading_plan() -> reading.Plan:
    """The pre-registered plan: the eight arms, the four contrasts in one Holm family, the ten seeds."""
    chosen = contrasts()
    return reading.Plan(NAME, arms(), chosen, {c.id: "primary" for c in chosen}, plan.SEEDS, plan.ALPHA)


def complete(runs_root: Path) -> bool:
    """Whether every arm holds every pre-registered seed."""
    return reading.complete(reading_plan(), runs_root)


def reading_table(runs_root: Path) -> pd.DataFrame:
    """The four contrasts with Holm over them, the direction and the two-sided word on the named interval."""
    chosen = reading_plan()
    return reading.read(chosen, reading.join(chosen, runs_root))


HEADER = (
    "Pre-registered in `harness/update_paths.py` before the first compiled run. Compiled minus reference, "
    "{n} seeds a side (2000-2009, 3,000 episodes, 50 held-out targets); positive = compiled better (higher success, "
    "closer); interval: 95% percentile bootstrap; Welch's interval; p: exact permutation, Holm over the four; "
    "word: the two-sided words on the wider of the two intervals; detectable: what these seeds flag with 80% "
    "power.\n\n"
    "| learner | measure | reference | compiled | compiled - reference [bootstrap] | Welch | p (Holm) | word | detectable |\n"
    "|---|---|---|---|---|---|---|---|---|\n"
)
MEASURE_WORDS = {
    "success": ("success, mean of the last 4 evaluations", 100, " points", "%"),
    "min_horizontal_distance_m": ("converged distance", 100, " cm", " cm"),
}
"""How each measure is shown: words, display scale, unit of a difference, unit of a level."""


def markdown(table: pd.DataFrame) -> str:
    """The reading as a Markdown table under its note."""
    rows = []
    for r in table.itertuples():
        words, scale, unit, level_unit = MEASURE_WORDS[r.metric]
        rows.append(
            f"| {label(r.id.split(':')[0])} | {words} | {r.against_mean * scale:.3g}{level_unit} | "
            f"{r.arm_mean * scale:.3g}{level_unit} | {format_ci(r.estimate, r.ci_low, r.ci_high, scale, '+.2g', unit)} "
            f"| [{r.welch_low * scale:+.2g}, {r.welch_high * scale:+.2g}] | {r.p_holm:.2g} | {r.word} | "
            f"{r.detectable_t * scale:.2g}{unit} |"
        )
    return HEADER.format(n=int(table["n"].min())) + "\n".join(rows) + "\n"


PENDING = "Pending: the compiled runs are not all in ({done} of {total} trials).\n"


def reading_section(tables_dir: Path, runs_root: Path) -> str:
    """The generated section: the committed table, or how many trials are in."""
    path = tables_dir / f"{NAME}.md"
    if not path.exists():
        held = reading.seeds_in(reading_plan(), runs_root)
        return PENDING.format(done=sum(held.values()), total=len(held) * len(plan.SEEDS))
    return path.read_text()


def write_reading(runs_root: Path, tables_dir: Path) -> list[Path]:
    """Once every arm is complete: ``update_paths.csv`` and ``.md``; nothing before."""
    if not complete(runs_root):
        return []
    table = reading_table(runs_root)
    csv_path, md_path = tables_dir / f"{NAME}.csv", tables_dir / f"{NAME}.md"
    write_csv(csv_path, table)
    write_text(md_path, markdown(table))
    return [csv_path, md_path]
