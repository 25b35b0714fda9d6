"""A profile's results as tidy files for other tools: one long table per kind of row, the per-seed finals, and
rliable-ready score arrays (``{algo: [runs, tasks]}``), all read from the store, nothing rerun."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

from ..finals import per_seed_final
from ..store import TABLES, TIDY_COLUMNS, atomic_write_bytes, completed_trials, load_tables, write_table, write_text


def long_table(root: Path, profile: str, name: str) -> pd.DataFrame:
    """Every complete trial's ``name`` rows (``episodes``, ``evals``, ``eval_targets``, ``diagnostics``), each row
    starting with its profile, algo and seed; trials without that table (older ones) are left out."""
    frame = load_tables(root, profile, name, optional=name != "episodes")
    rest = [c for c in frame.columns if c not in TIDY_COLUMNS]
    return pd.concat(
        [pd.DataFrame({"profile": profile, "algo": frame["algo"], "seed": frame["seed"].astype("int64")}), frame[rest]], axis=1
    )


def score_arrays(evals: pd.DataFrame, eval_targets: pd.DataFrame) -> dict[str, np.ndarray]:
    """rliable's input: per algorithm, each seed's final evaluation success rate as ``[seeds, 1]`` (one task), and,
    where every seed recorded its evaluations per target, ``<algo>_per_target``: success on each target ``[seeds,
    targets]``; rows in seed order."""

    def final_rows(frame: pd.DataFrame) -> pd.DataFrame:
        return frame[frame["episode"] == frame.groupby(["algo", "seed"])["episode"].transform("max")].sort_values("seed")

    arrays = {algo: frame["success_rate"].to_numpy(np.float64)[:, None] for algo, frame in final_rows(evals).groupby("algo")}
    if eval_targets.empty:  # trials run before evaluations were kept per target
        return arrays
    seeds = evals.groupby("algo")["seed"].nunique()
    for algo, frame in final_rows(eval_targets).groupby("algo"):
        if frame["seed"].nunique() == seeds[algo]:
            table = frame.pivot(index="seed", columns="target", values="success")
            arrays[f"{algo}_per_target"] = table.to_numpy(np.float64)
    return arrays


def export_profile(root: Path, profile: str, out: Path) -> list[Path]:
    """Writes ``<profile>_<table>.parquet`` for each kind of row, ``<profile>_finals.csv`` (one row per algo, seed,
    source, metric) and ``<profile>_scores.npz`` (:func:`score_arrays`) into ``out``; returns the paths."""
    if not completed_trials(root, profile):
        raise FileNotFoundError(f"no complete trials of profile {profile!r} under {root}: nothing to export")
    out.mkdir(parents=True, exist_ok=True)
    tables = {name: long_table(root, profile, name) for name in TABLES}
    paths = []
    for name, frame in tables.items():  # every file written atomically: a kill leaves no half-written export
        if len(frame):
            write_table(out / f"{profile}_{name}.parquet", frame)
            paths.append(out / f"{profile}_{name}.parquet")
    finals = per_seed_final(tables["episodes"], tables["evals"])
    finals.insert(0, "profile", profile)
    write_text(out / f"{profile}_finals.csv", finals.to_csv(index=False))
    scores = io.BytesIO()
    np.savez(scores, **score_arrays(tables["evals"], tables["eval_targets"]))
    atomic_write_bytes(out / f"{profile}_scores.npz", scores.getvalue())
    return [*paths, out / f"{profile}_finals.csv", out / f"{profile}_scores.npz"]
