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
    return {algo: mean for algo, (mean, _) in current_levels(root, profile).items()}


def current_levels(root: Path, profile: str) -> dict[str, tuple[float, int]]:
    """Per learner (the references left out): its mean final evaluation success and its number of seeds."""
    finals = Results.open(root, profile).finals
    pick = finals[(finals.source == "final_eval") & (finals.metric == "success")]
    return {
        algo: (float(group["value"].mean()), int(group["seed"].nunique()))
        for algo, group in pick.groupby("algo", sort=True)
        if algo not in REFERENCES
    }


def compare(current: dict[str, float], baseline: dict[str, dict[str, float]], seeds: dict[str, int] | None = None) -> list[str]:
    """Failure messages, one per algorithm below its baseline minus tolerance, missing, or (with ``seeds``, each
    learner's seeds in the store) on fewer seeds than the baseline was made from."""
    failures = []
    for algo, entry in sorted(baseline.items()):
        floor = entry["success"] - entry["tolerance"]
        if algo not in current:
            failures.append(f"{label(algo)}: no complete results to check")
        elif seeds is not None and "seeds" in entry and seeds.get(algo, 0) < entry["seeds"]:
            failures.append(f"{label(algo)}: {seeds.get(algo, 0)} seed(s) in the store, the baseline's {entry['seeds']}")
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


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def baseline_problem(stored: Any) -> str | None:
    """Why a stored baseline cannot gate anything (no kinds, a kind without learners, a value that is not a finite
    number, a seed count that is not a positive integer, no configuration hash), or None."""
    if not isinstance(stored, dict) or not isinstance(stored.get("cpus"), dict) or not stored["cpus"]:
        return "it has no CPU kinds"
    if not isinstance(stored.get("config_hash"), str):
        return "it records no configuration hash (regenerate it: make baseline)"
    for kind, entry in stored["cpus"].items():
        algos = entry.get("algorithms") if isinstance(entry, dict) else None
        if not isinstance(algos, dict) or not algos:
            return f"its {kind} entry has no learners"
        for algo, value in algos.items():
            if not isinstance(value, dict) or not all(_number(value.get(k)) for k in ("success", "tolerance")):
                return f"its {kind} entry for {algo} has a success or tolerance that is not a finite number"
            seeds = value.get("seeds")
            if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
                return f"its {kind} entry for {algo} has no positive whole seed count"
    return None


def run_check(root: Path, profile: str, baseline_path: Path, write: bool = False) -> int:
    """Prints the comparison; returns the exit code (0 pass, 1 regression, 2 no baseline).

    The baseline holds one entry per CPU kind, each from committed trials of that kind: the same code on the same
    kind reproduces its trials bit for bit, while another kind's trajectories differ from the first update on
    (README, Determinism), which at 3 seeds can move a mean success by a third. ``write`` adds or replaces the
    entry of the kind that ran the trials under ``root``.
    """
    levels = current_levels(root, profile)
    current, seeds = {a: m for a, (m, _) in levels.items()}, {a: n for a, (_, n) in levels.items()}
    cpu = trials_cpu(root, profile)
    stored = read_json(baseline_path)
    checked_hash = config_hash(profile_config(root, profile))
    if write:
        committed = completed_trials(RUNS_DIR, profile)  # the committed trials hold the profile's own configuration
        own = config_hash(profile_config(RUNS_DIR, profile)) if committed else None
        if own is not None and checked_hash != own:
            print(
                f"error: the {profile!r} trials under {root} are not of the profile's own configuration (that of "
                f"{RUNS_DIR / profile}): a baseline is written only from those",
                file=sys.stderr,
            )
            return 2
        entries = {
            algo: {"success": value, "tolerance": max(MIN_TOLERANCE, value / 2), "seeds": seeds[algo]}
            for algo, value in current.items()
        }
        kinds = (stored or {}).get("cpus", {}) if (stored or {}).get("config_hash") == checked_hash else {}
        kinds[cpu] = {"algorithms": entries}
        metric = "final evaluation success rate, mean over seeds"
        write_json(baseline_path, {"profile": profile, "metric": metric, "config_hash": checked_hash, "cpus": kinds})
        print(f"wrote the {cpu} entry of {baseline_path}")
        return 0
    if stored is None:
        print(
            f"no baseline at {baseline_path}; create it with: python -m harness check --profile {profile} --write-baseline",
            file=sys.stderr,
        )
        return 2
    problem = baseline_problem(stored)
    if problem is not None:
        print(f"error: {baseline_path} cannot gate anything: {problem}", file=sys.stderr)
        return 2
    if stored["config_hash"] != checked_hash:
        print(
            f"error: the {profile!r} trials under {root} ran another configuration (hash {checked_hash[:12]}) than the "
            f"baseline was made from ({stored['config_hash'][:12]}): the gate compares like with like only",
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
    failures = compare(current, baseline, seeds)
    for message in failures:
        print(f"REGRESSION {message}", file=sys.stderr)
    print("check passed" if not failures else f"check FAILED for {len(failures)} algorithm(s)")
    return 1 if failures else 0
