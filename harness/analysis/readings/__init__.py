"""The registry of pre-registered readings: each one's name, what it reads, and what regenerates its tables
(``python -m harness read NAME``; ``read --list``). A reading is written once its runs are all in and never before;
regenerating one touches its own tables only. Readings on :mod:`harness.analysis.reading` (the engine) live in this
package; the older ones are registered by their writers until they move onto the engine.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Folders:
    """Where a reading reads and writes: the committed store's runs and calibration, tables and figures."""

    runs: Path
    tables: Path
    figures: Path | None
    calibration: Path


@dataclass(frozen=True)
class Reading:
    """One registered reading: its name, one line of what it reads, and its writer (returns the paths written)."""

    name: str
    what: str
    write: Callable[[Folders], list[Path]]


def _paper_tuned(f: Folders) -> list[Path]:
    from .. import tuned_reading

    return tuned_reading.write_reading(f.runs, f.tables, f.figures)


def _ablations(f: Folders) -> list[Path]:
    from . import ablations as ablation_reading

    return ablation_reading.write_reading(f.runs, f.tables)


def _heldout(f: Folders) -> list[Path]:
    from . import heldout

    return heldout.write_reading(f.runs, f.tables)


def _panda_reach(f: Folders) -> list[Path]:
    from .. import calibration

    return calibration.write_calibration(f.calibration, f.tables, f.figures) if f.figures else []


def _update_paths(f: Folders) -> list[Path]:
    from . import update_paths

    return update_paths.write_reading(f.runs, f.tables)


def _robustness(f: Folders) -> list[Path]:
    from .. import robustness

    return robustness.write_robustness(f.runs, f.tables)


def _paper_budget(f: Folders) -> list[Path]:
    from . import paper_budget

    return paper_budget.write_reading(f.runs, f.tables, f.figures)


def _td3_single_check(f: Folders) -> list[Path]:
    from . import td3_single_check

    return td3_single_check.write_reading(f.runs, f.tables)


READINGS: dict[str, Reading] = {
    r.name: r
    for r in (
        Reading("heldout", "the tuning study's selections against their defaults on held-out seeds (3,000 episodes)", _heldout),
        Reading("paper_tuned", "the 3,000-episode selections at the paper's budget (P1-P3, E1-E2)", _paper_tuned),
        Reading("ablations", "the curiosity ablations of the tuned learners (A1-A3)", _ablations),
        Reading("panda_reach", "the calibration of the learners on panda-gym's reach task", _panda_reach),
        Reading("update_paths", "the compiled update path's learning against the reference path's", _update_paths),
        Reading("robustness", "each reading's contrasts on other finals and without each seed", _robustness),
        Reading("td3_single_check", "TD3-Single beside SB3's TD3 before it entered (not pre-registered)", _td3_single_check),
        Reading("paper_budget", "the protocol tuned at the paper's budget: every entrant, its leaderboard", _paper_budget),
    )
}


def read(name: str, folders: Folders) -> list[Path]:
    """Regenerates one reading's tables (and figures); a ValueError naming the readings for an unknown name."""
    if name not in READINGS:
        raise ValueError(f"unknown reading {name!r}; known: {', '.join(READINGS)}")
    return READINGS[name].write(folders)
