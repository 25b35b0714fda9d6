"""Freshly trained trials set beside the committed ones of the same profile, algorithm and seed, trial by trial.

On the CPU kind that made the committed trial (:mod:`harness.cpukind`) the same code and seed must give the same rows
to the last bit, so a fresh trial is either equal or differs from some episode on: the first differing episode and
column say where. On another kind a last-bit difference in the first gradient step grows into different episodes,
so rows are not comparable; the fresh trial's final success and converged distance are set against the spread of the
committed seeds instead. Reads files only.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..cast import label
from ..cpukind import recorded_kind
from ..store import MANIFEST, RUNS_DIR, config_hash, read_json
from .results import Results

COMPARED_TABLES = ("episodes", "evals")
"""The tables compared row for row (wall time aside: it is a measurement of the machine, not of the trial)."""
UNTIMED = ("wall_time_s",)
SPREAD_METRICS = {
    ("final_eval", "success"): ("final success", 100, "%"),
    ("train_last_10pct", "min_horizontal_distance_m"): ("converged distance", 100, " cm"),
}
"""What a fresh trial from another CPU kind is set against the committed seeds' spread on: (source, metric) ->
(words, display scale, unit)."""
VERDICTS = ("equal", "differs", "other CPU kind", "other configuration", "no committed trial")


def stored_profiles(root: Path) -> list[str]:
    """The names under ``root`` that hold at least one finished trial (``<name>/<algo>/seed_<n>/manifest.json``)."""
    return sorted({path.parents[2].name for path in Path(root).glob(f"*/*/seed_*/{MANIFEST}")})


def compare_stores(fresh_root: Path, committed_root: Path = RUNS_DIR) -> pd.DataFrame:
    """One row per fresh trial: profile, algo, seed, both CPU kinds, ``verdict`` (one of :data:`VERDICTS`) and
    ``detail`` (where rows first differ, or the fresh values against the committed seeds' range)."""
    rows = []
    for profile in stored_profiles(fresh_root):
        fresh = Results.open(fresh_root, profile)
        committed = Results.open(committed_root, profile) if (Path(committed_root) / profile).is_dir() else None
        for meta in fresh.meta.to_dict("records"):
            algo, seed = str(meta["algo"]), int(meta["seed"])
            row = {"profile": profile, "algo": algo, "learner": label(algo), "seed": seed}
            rows.append(row | _compare(fresh, committed, algo, seed, meta))
    columns = ["profile", "algo", "learner", "seed", "fresh_kind", "committed_kind", "verdict", "detail"]
    return pd.DataFrame(rows, columns=columns)


def unfinished_trials(root: Path) -> list[str]:
    """Each trial folder under ``root`` that :func:`compare_stores` leaves out because it has no manifest (it has not
    finished), as ``<profile>/<algo>/seed_<n> (why)``."""
    skipped = []
    for folder in sorted(Path(root).glob("*/*/seed_*")):
        if folder.is_dir() and not (folder / MANIFEST).exists():
            why = "still training or stopped: a checkpoint, no manifest" if (folder / "checkpoint.pt").exists() else "no manifest"
            skipped.append(f"{folder.relative_to(root)} ({why})")
    return skipped


def _compare(fresh: Results, committed: Results | None, algo: str, seed: int, meta: dict) -> dict[str, str]:
    row = {"fresh_kind": recorded_kind(meta), "committed_kind": "-"}
    theirs = None if committed is None else committed.meta[(committed.meta.algo == algo) & (committed.meta.seed == seed)]
    if theirs is None or theirs.empty:
        return row | {"verdict": "no committed trial", "detail": "-"}
    row["committed_kind"] = recorded_kind(theirs.iloc[0].to_dict())
    if config_hash(_config(fresh, algo, seed)) != config_hash(_config(committed, algo, seed)):
        return row | {"verdict": "other configuration", "detail": "the trials ran with different configurations"}
    if row["fresh_kind"] != row["committed_kind"]:
        return row | {"verdict": "other CPU kind", "detail": _against_spread(fresh, committed, algo, seed)}
    for name in COMPARED_TABLES:
        difference = first_difference(_rows(fresh, name, algo, seed), _rows(committed, name, algo, seed))
        if difference is not None:
            episode, column = difference
            return row | {"verdict": "differs", "detail": f"{name}: first at episode {episode}, column {column}"}
    return row | {"verdict": "equal", "detail": "every row equal to the last bit (wall time aside)"}


def _config(results: Results, algo: str, seed: int) -> dict:
    folder = results.root / results.name / algo / f"seed_{seed}"
    return read_json(folder / "meta.json")["config"]


def _rows(results: Results, name: str, algo: str, seed: int) -> pd.DataFrame:
    table = results.episodes if name == "episodes" else results.evals
    picked = table[(table["algo"] == algo) & (table["seed"] == seed)]
    return picked.drop(columns=[c for c in UNTIMED if c in picked]).reset_index(drop=True)


def first_difference(fresh: pd.DataFrame, committed: pd.DataFrame) -> tuple[int, str] | None:
    """The first (episode, column) where two trials' rows differ in any bit, or None when every row is equal; a
    table with rows the other lacks differs at the first missing episode (column ``rows``)."""
    columns = sorted(set(fresh.columns) | set(committed.columns))
    for i in range(min(len(fresh), len(committed))):
        for column in columns:
            if column not in fresh or column not in committed or not _same(fresh[column].iloc[i], committed[column].iloc[i]):
                return int(committed["episode"].iloc[i]), column
    if len(fresh) != len(committed):
        longer = fresh if len(fresh) > len(committed) else committed
        return int(longer["episode"].iloc[min(len(fresh), len(committed))]), "rows"
    return None


def _same(a: object, b: object) -> bool:
    return bool(pd.isna(a) and pd.isna(b)) or bool(a == b)


def _against_spread(fresh: Results, committed: Results, algo: str, seed: int) -> str:
    parts = []
    for (source, metric), (words, scale, unit) in SPREAD_METRICS.items():
        value = float(fresh.scores(algo, source, metric)[list(_seeds(fresh, algo)).index(seed)])
        seeds = committed.scores(algo, source, metric)
        low, high = float(seeds.min()), float(seeds.max())
        where = "within" if low <= value <= high else "outside"
        parts.append(
            f"{words} {value * scale:.3g}{unit}, {where} the committed seeds' range {low * scale:.3g}-{high * scale:.3g}{unit} "
            f"(n={seeds.size})"
        )
    return "; ".join(parts)


def _seeds(results: Results, algo: str) -> list[int]:
    """An arm's seeds in the order :meth:`Results.scores` gives its values."""
    return sorted(set(results.episodes.loc[results.episodes["algo"] == algo, "seed"]))


def compare_markdown(table: pd.DataFrame, skipped: list[str] | None = None) -> str:
    """The comparison as a Markdown table, one row per fresh trial, with a count of each verdict under it and the
    unfinished trials it left out (:func:`unfinished_trials`), each with why."""
    counts = ", ".join(f"{n} {verdict}" for verdict, n in table["verdict"].value_counts().items())
    text = f"{table.to_markdown(index=False)}\n\n{len(table)} fresh trial(s): {counts}\n"
    if skipped:
        text += f"skipped {len(skipped)} unfinished trial(s): {', '.join(skipped)}\n"
    return text
