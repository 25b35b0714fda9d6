"""Trials in progress, read from their files: what ``python -m harness watch`` shows (complete trials are the
tables' business; nothing here feeds a claim or the CI gate)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..store import is_complete, read_progress

WATCH_COLUMNS = ["algo", "seed", "episodes", "of", "recent_success", "recent_min_distance_cm", "eval_success_rate", "eta_min"]


def running_trials(root: Path, profile: str) -> pd.DataFrame:
    """One row per trial of ``profile`` under ``root`` that is running or was stopped part-way: episodes done, the
    recent training success and minimum distance, the last evaluation and the ETA (blank where its progress file
    predates them)."""
    rows = []
    for folder in sorted((Path(root) / profile).glob("*/seed_*")):
        seed = folder.name.removeprefix("seed_")
        progress = read_progress(folder) if seed.isdigit() else None  # a folder the harness did not make: not a trial
        if progress is None or is_complete(folder):
            continue
        number = {
            key: _number(progress.get(key))
            for key in ("of", "recent_success", "recent_min_distance_m", "eval_success_rate", "eta_s")
        }
        rows.append(
            {
                "algo": folder.parent.name,
                "seed": int(seed),
                "episodes": progress["episodes"],
                "of": number["of"],
                "recent_success": number["recent_success"],
                "recent_min_distance_cm": None
                if number["recent_min_distance_m"] is None
                else 100 * number["recent_min_distance_m"],
                "eval_success_rate": number["eval_success_rate"],
                "eta_min": None if number["eta_s"] is None else number["eta_s"] / 60,
            }
        )
    return pd.DataFrame(rows, columns=WATCH_COLUMNS)


def _number(value: object) -> float | None:
    """A progress file's number, or None where it holds something else (a garbled or older file shows blanks)."""
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None
