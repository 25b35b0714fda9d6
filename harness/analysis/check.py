"""The CI regression gate: each algorithm's final evaluation success must not fall below the committed baseline.

The baseline (``results/baselines/<profile>.json``) has one entry per CPU kind, each regenerated from committed
results of that kind by ``python -m harness check --profile smoke --write-baseline --root ROOT`` (``make baseline``),
never edited by hand: ``results/runs`` (AMD EPYC, AVX2) and ``results/reference/check_runs/<kind>``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from ..cast import REFERENCES, label
from ..cpukind import recorded_kind
from ..store import (
    RUNS_DIR,
    StoreError,
    completed_trials,
    config_hash,
    load_meta,
    profile_config,
    read_json,
    write_json,
)
from .results import Results

MIN_TOLERANCE = 0.15


def current_success(root: Path, profile: str) -> dict[str, float]:
    """Mean over seeds of each learner's final evaluation success rate (the scripted and random references are not checked)."""
    finals = Results.open(root, profile).finals
    pick = finals[(finals.source == "final_eval") & (finals.metric == "success")]
    return {algo: float(group["value"].mean()) for algo, group in pick.groupby("algo", sort=True) if algo not in REFERENCES}


def compare(current: dict[str, float], baseline: dict[str, dict[str, float]]) -> list[str]:
    """Failure messages, one per algorithm below its baseline minus tolerance (or missing)."""
    failures = []
    for algo, entry in sorted(baseline.items()):
        floor = entry["success"] - entry["tolerance"]
        if algo not in current:
            failures.append(f"{label(algo)}: no complete results to check")
        elif not math.isfinite(current[algo]) or not math.isfinite(floor):
            failures.append(f"{label(algo)}: a non-finite success ({current[algo]}) or baseline ({floor}) never passes")
        elif current[algo] < floor:
            failures.append(
                f"{label(algo)}: final evaluation success {current[algo]:.2f} < baseline {entry['success']:.2f} - "
                f"tolerance {entry['tolerance']:.2f}"
            )
    return failures


def trials_cpu(root: Path, profile: str) -> str:
    """The CPU kind (:mod:`harness.cpukind`) the checked trials ran on (one kind: trajectories differ between kinds)."""
    cpus = {recorded_kind(meta) for meta in load_meta(root, profile).to_dict("records")}
    if len(cpus) != 1:
        raise StoreError(
            f"the {profile!r} trials under {root} ran on several CPU kinds ({', '.join(sorted(cpus))}); check one kind at a time"
        )
    return cpus.pop()


def baseline_for(stored: dict[str, Any], cpu: str) -> tuple[dict[str, dict[str, float]], str]:
    """The baseline of this CPU kind, or (for a kind without one) each algorithm's loosest floor among the known kinds."""
    kinds = stored["cpus"]
    if cpu in kinds:
        return kinds[cpu]["algorithms"], f"the baseline of this CPU kind ({cpu})"
    loosest: dict[str, dict[str, float]] = {}
    for entry in kinds.values():
        for algo, value in entry["algorithms"].items():
            if (
                algo not in loosest
                or value["success"] - value["tolerance"] < loosest[algo]["success"] - loosest[algo]["tolerance"]
            ):
                loosest[algo] = value
    return loosest, f"no baseline for CPU {cpu!r}: the loosest floor of {', '.join(sorted(kinds))}"


def run_check(root: Path, profile: str, baseline_path: Path, write: bool = False) -> int:
    """Prints the comparison; returns the exit code (0 pass, 1 regression, 2 no baseline).

    The baseline holds one entry per CPU kind, each from committed trials of that kind: the same code on the same
    kind reproduces its trials bit for bit, while another kind's trajectories differ from the first update on
    (README, Determinism), which at 3 seeds can move a mean success by a third. ``write`` adds or replaces the
    entry of the kind that ran the trials under ``root``.
    """
    current = current_success(root, profile)
    cpu = trials_cpu(root, profile)
    stored = read_json(baseline_path)
    if write:
        committed = completed_trials(RUNS_DIR, profile)  # the committed trials hold the profile's own configuration
        own = config_hash(profile_config(RUNS_DIR, profile)) if committed else None
        if own is not None and config_hash(profile_config(root, profile)) != own:
            print(
                f"error: the {profile!r} trials under {root} are not of the profile's own configuration (that of "
                f"{RUNS_DIR / profile}): a baseline is written only from those",
                file=sys.stderr,
            )
            return 2
        entries = {algo: {"success": value, "tolerance": max(MIN_TOLERANCE, value / 2)} for algo, value in current.items()}
        kinds = (stored or {}).get("cpus", {})
        kinds[cpu] = {"algorithms": entries}
        metric = "final evaluation success rate, mean over seeds"
        write_json(baseline_path, {"profile": profile, "metric": metric, "cpus": kinds})
        print(f"wrote the {cpu} entry of {baseline_path}")
        return 0
    if stored is None:
        print(
            f"no baseline at {baseline_path}; create it with: python -m harness check --profile {profile} --write-baseline",
            file=sys.stderr,
        )
        return 2
    baseline, source = baseline_for(stored, cpu)
    print(f"comparing with {source}")
    for algo, entry in sorted(baseline.items()):
        print(
            f"{label(algo):22s} now {current.get(algo, float('nan')):.2f}   baseline {entry['success']:.2f} +- "
            f"{entry['tolerance']:.2f}"
        )
    failures = compare(current, baseline)
    for message in failures:
        print(f"REGRESSION {message}", file=sys.stderr)
    print("check passed" if not failures else f"check FAILED for {len(failures)} algorithm(s)")
    return 1 if failures else 0
