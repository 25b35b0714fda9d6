"""Per-seed final values: what every table, claim and study reduces a trial to, and what a replay picks its median seed
by (pure functions of the stored rows, shared by both wings)."""

from __future__ import annotations

import numpy as np
import pandas as pd

TRAIN_METRICS = (
    "success",
    "return",
    "min_horizontal_distance_m",
    "final_horizontal_distance_m",
    "final_angle_deg",
    "final_height_m",
)
EVAL_METRICS = (
    "success_rate",
    "return",
    "min_horizontal_distance_m",
    "final_horizontal_distance_m",
    "final_angle_deg",
    "final_height_m",
)
TAIL_FRACTION = 0.1
FINAL_SOURCES = ("train_last_10pct", "final_eval", "eval_last_10pct")
"""The sources of :func:`per_seed_final`: the training tail, the final evaluation, the evaluations' tail."""


def tail_mean(values: np.ndarray, fraction: float = 0.1) -> float:
    """Mean of the last ``fraction`` of a per-episode series (at least one element)."""
    values = np.asarray(values, np.float64)
    k = max(1, int(round(fraction * values.size)))
    return float(values[-k:].mean())


def smoothing_window(episodes: int) -> int:
    """Trailing window (episodes) for success curves: 2% of the budget, at least 10."""
    return max(10, episodes // 50)


def per_seed_final(episodes: pd.DataFrame, evals: pd.DataFrame) -> pd.DataFrame:
    """One row per (algo, seed, source, metric): the last 10% of training episodes, the final evaluation, and the
    mean of the last 10% of evaluations (one evaluation is a noisy snapshot of a policy that still changes)."""
    rows = []
    for (algo, seed), frame in episodes.groupby(["algo", "seed"], sort=True):
        frame = frame.sort_values("episode")
        for metric in TRAIN_METRICS:
            rows.append((algo, seed, "train_last_10pct", metric, tail_mean(frame[metric].to_numpy(), TAIL_FRACTION)))
    for (algo, seed), frame in evals.groupby(["algo", "seed"], sort=True):
        frame = frame.sort_values("episode")
        for metric in EVAL_METRICS:
            name = "success" if metric == "success_rate" else metric
            rows.append((algo, seed, "final_eval", name, float(frame[metric].iloc[-1])))
            rows.append((algo, seed, "eval_last_10pct", name, tail_mean(frame[metric].to_numpy(), TAIL_FRACTION)))
    return pd.DataFrame(rows, columns=["algo", "seed", "source", "metric", "value"])


def seed_values(finals: pd.DataFrame, algo: str, source: str, metric: str) -> np.ndarray:
    """One algorithm's per-seed values of a :func:`per_seed_final` quantity, in seed order."""
    pick = finals[(finals.algo == algo) & (finals.source == source) & (finals.metric == metric)]
    return pick.sort_values("seed")["value"].to_numpy(np.float64)


def median_seed(finals: pd.DataFrame, algo: str, source: str = "final_eval", metric: str = "success") -> int:
    """The seed whose value is the algorithm's median (the lower of the two middle ones for an even count; ties by
    seed number): a typical trial chosen by a rule, not by eye (the README's animations)."""
    pick = finals[(finals.algo == algo) & (finals.source == source) & (finals.metric == metric)]
    if pick.empty:
        raise ValueError(f"no {source} {metric} of {algo!r} to choose a seed from")
    ordered = pick.sort_values(["value", "seed"], kind="stable")
    return int(ordered["seed"].iloc[(len(ordered) - 1) // 2])
