"""The CI regression gate: each algorithm's final evaluation success must not fall below the committed baseline.

The baseline (``results/baselines/<profile>.json``) is regenerated from real results by
``python -m harness check --profile smoke --write-baseline``, never edited by hand.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..cast import REFERENCES, label
from ..store import load_tables, read_json, write_json
from .finals import per_seed_final

MIN_TOLERANCE = 0.15


def current_success(root: Path, profile: str) -> dict[str, float]:
    """Mean over seeds of each learner's final evaluation success rate (the scripted and random references are not checked)."""
    finals = per_seed_final(load_tables(root, profile, "episodes"), load_tables(root, profile, "evals"))
    pick = finals[(finals.source == "final_eval") & (finals.metric == "success")]
    return {algo: float(group["value"].mean()) for algo, group in pick.groupby("algo", sort=True) if algo not in REFERENCES}


def compare(current: dict[str, float], baseline: dict[str, dict[str, float]]) -> list[str]:
    """Failure messages, one per algorithm below its baseline minus tolerance (or missing)."""
    failures = []
    for algo, entry in sorted(baseline.items()):
        floor = entry["success"] - entry["tolerance"]
        if algo not in current:
            failures.append(f"{label(algo)}: no complete results to check")
        elif current[algo] < floor:
            failures.append(
                f"{label(algo)}: final evaluation success {current[algo]:.2f} < baseline {entry['success']:.2f} - "
                f"tolerance {entry['tolerance']:.2f}"
            )
    return failures


def run_check(root: Path, profile: str, baseline_path: Path, write: bool = False) -> int:
    """Prints the comparison; returns the exit code (0 pass, 1 regression, 2 no baseline)."""
    current = current_success(root, profile)
    if write:
        entries = {algo: {"success": value, "tolerance": max(MIN_TOLERANCE, value / 2)} for algo, value in current.items()}
        write_json(
            baseline_path, {"profile": profile, "metric": "final evaluation success rate, mean over seeds", "algorithms": entries}
        )
        print(f"wrote {baseline_path}")
        return 0
    stored = read_json(baseline_path)
    if stored is None:
        print(
            f"no baseline at {baseline_path}; create it with: python -m harness check --profile {profile} --write-baseline",
            file=sys.stderr,
        )
        return 2
    for algo, entry in sorted(stored["algorithms"].items()):
        print(
            f"{label(algo):22s} now {current.get(algo, float('nan')):.2f}   baseline {entry['success']:.2f} +- "
            f"{entry['tolerance']:.2f}"
        )
    failures = compare(current, stored["algorithms"])
    for message in failures:
        print(f"REGRESSION {message}", file=sys.stderr)
    print("check passed" if not failures else f"check FAILED for {len(failures)} algorithm(s)")
    return 1 if failures else 0
