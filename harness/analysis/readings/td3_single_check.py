"""TD3-Single (examples/td3_single/) beside stable-baselines3's TD3 before it entered the paper-budget protocol: both
on the held-out check's selected DDPG-Single configuration (the run the SB3 peers were committed in; 3,000 episodes,
50 held-out targets), TD3-Single at its own defaults, SB3's TD3 at its own. A sanity check that a learner written
from the contract alone learns as an established TD3 does here, not a pre-registered contrast: read uncorrected.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from ...store import write_csv, write_text
from .. import reading
from ..comparisons import Comparison
from ..results import Arm
from ..stats import format_ci

NAME = "td3_single_check"
RUN = "tune_test-ddpg_single-013"
"""Where SB3's TD3 is committed: beside the selected DDPG-Single of the held-out check."""
OWN_RUN = NAME
"""TD3-Single's trials: the same configuration under a run name of its own (the held-out run keeps its entrants)."""
SEEDS = (2000, 2001, 2002)
MEASURES = (("final_eval", "success", True, "final success", 100, " points"),
            ("train_last_10pct", "min_horizontal_distance_m", False, "converged distance", 100, " cm"))  # fmt: skip


def reading_plan() -> reading.Plan:
    """TD3-Single minus SB3's TD3 on both measures (positive = TD3-Single better), seeds 2000-2002, uncorrected."""
    contrasts = tuple(
        Comparison(f"td3:{metric}", "td3_single", source, metric, higher, "sb3_td3", rule="none")
        for source, metric, higher, *_ in MEASURES
    )
    arms = {"td3_single": Arm(OWN_RUN, "td3_single"), "sb3_td3": Arm(RUN, "sb3_td3")}
    return reading.Plan(NAME, arms, contrasts, {c.id: None for c in contrasts}, SEEDS)


def markdown(table: pd.DataFrame) -> str:
    lines = [
        f"TD3-Single (`{OWN_RUN}`) beside SB3's TD3 (`{RUN}`), both on DDPG-Single's selection at 3,000 episodes "
        "(50 held-out targets), seeds "
        f"{SEEDS[0]}-{SEEDS[-1]}; each at its own defaults. Not pre-registered; read uncorrected; positive = TD3-Single "
        "better.",
        "",
        "| measure | TD3-Single | SB3 TD3 | difference [bootstrap] | Welch | p | word | detectable |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r, (*_, words, scale, unit) in zip(table.itertuples(), MEASURES):
        level = "%" if unit == " points" else " cm"
        lines.append(
            f"| {words} | {r.arm_mean * scale:.3g}{level} | {r.against_mean * scale:.3g}{level} | "
            f"{format_ci(r.estimate, r.ci_low, r.ci_high, scale, '+.2g', unit)} | [{r.welch_low * scale:+.2g}, "
            f"{r.welch_high * scale:+.2g}] | {r.p_permutation:.2g} | {r.word} | "
            + (f"{r.detectable_t * scale:.2g}{unit} |" if math.isfinite(r.detectable_t) else "- (a side without spread) |")
        )
    return "\n".join(lines) + "\n"


def write_reading(runs_root: Path, tables_dir: Path) -> list[Path]:
    """``td3_single_check.csv`` and ``.md`` once both arms hold the three seeds; nothing before."""
    plan = reading_plan()
    if not reading.complete(plan, runs_root):
        return []
    table = reading.read(plan, reading.join(plan, runs_root))
    paths = [tables_dir / f"{NAME}.csv", tables_dir / f"{NAME}.md"]
    write_csv(paths[0], table)
    write_text(paths[1], markdown(table))
    return paths


def section(tables_dir: Path) -> str:
    path = tables_dir / f"{NAME}.md"
    return path.read_text() if path.exists() else "Pending: TD3-Single's three seeds are not all in.\n"
