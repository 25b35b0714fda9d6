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


def score_arrays(evals: pd.DataFrame, eval_targets: pd.DataFrame) -> tuple[dict[str, np.ndarray], list[str]]:
    """rliable's input: per algorithm, each seed's final evaluation success rate as ``[seeds, 1]`` (one task), and,
    where every seed recorded its evaluations per target, ``<algo>_per_target``: success on each target ``[seeds,
    targets]``; rows in seed order. Also one line per array left out, saying why (an array with some seeds missing
    would pair the wrong rows with rliable's other algorithms)."""

    def final_rows(frame: pd.DataFrame) -> pd.DataFrame:
        return frame[frame["episode"] == frame.groupby(["algo", "seed"])["episode"].transform("max")].sort_values("seed")

    arrays = {algo: frame["success_rate"].to_numpy(np.float64)[:, None] for algo, frame in final_rows(evals).groupby("algo")}
    seeds = evals.groupby("algo")["seed"].nunique()
    per_target = {} if eval_targets.empty else dict(tuple(final_rows(eval_targets).groupby("algo")))
    left_out = []
    for algo in sorted(arrays):
        frame = per_target.get(algo)
        have = 0 if frame is None else frame["seed"].nunique()
        if have == seeds[algo]:
            arrays[f"{algo}_per_target"] = frame.pivot(index="seed", columns="target", values="success").to_numpy(np.float64)
        else:
            left_out.append(
                f"left out {algo}_per_target: {have} of its {seeds[algo]} seeds recorded their evaluations per target "
                "(trials run before they were kept); its final success is in the scores as [seeds, 1]"
            )
    return arrays, left_out


def export_profile(root: Path, profile: str, out: Path) -> tuple[list[Path], list[str]]:
    """Writes ``<profile>_<table>.parquet`` for each kind of row, ``<profile>_finals.csv`` (one row per algo, seed,
    source, metric) and ``<profile>_scores.npz`` (:func:`score_arrays`) into ``out``; returns the paths and one line
    for each thing it left out, saying why."""
    if not completed_trials(root, profile):
        raise FileNotFoundError(f"no complete trials of profile {profile!r} under {root}: nothing to export")
    out.mkdir(parents=True, exist_ok=True)
    tables = {name: long_table(root, profile, name) for name in TABLES}
    paths, left_out = [], []
    for name, frame in tables.items():  # every file written atomically: a kill leaves no half-written export
        if len(frame):
            write_table(out / f"{profile}_{name}.parquet", frame)
            paths.append(out / f"{profile}_{name}.parquet")
        else:
            left_out.append(f"left out {profile}_{name}.parquet: no trial of the profile recorded {name}")
    finals = per_seed_final(tables["episodes"], tables["evals"])
    finals.insert(0, "profile", profile)
    write_text(out / f"{profile}_finals.csv", finals.to_csv(index=False))
    arrays, left_arrays = score_arrays(tables["evals"], tables["eval_targets"])
    scores = io.BytesIO()
    np.savez(scores, **arrays)
    atomic_write_bytes(out / f"{profile}_scores.npz", scores.getvalue())
    return [*paths, out / f"{profile}_finals.csv", out / f"{profile}_scores.npz"], left_out + left_arrays
