"""What trials cost, from their meta.json: a trial's core seconds (a stacked group's time shared by its seeds), a
profile's sweep status against the seeds it asks for, and a measured profile's cost per env step projected to another
budget. Numbers only; the report formats them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd


def trial_cost_s(meta: pd.DataFrame) -> pd.Series:
    """Core seconds per trial: its wall time alone; in a group of K seeds, the group's (its slowest seed's) wall time
    over K. A group is known by its seeds (``stack_seeds``) or, for groups recorded before that, by algorithm and K."""
    stack = meta["stack"].fillna(1) if "stack" in meta else pd.Series(1, index=meta.index)
    seeds = meta["stack_seeds"] if "stack_seeds" in meta else pd.Series(None, index=meta.index, dtype=object)
    key = [
        f"{algo} {group if isinstance(group, tuple) else k}" if k > 1 else None
        for algo, k, group in zip(meta["algo"], stack, seeds)
    ]
    key = pd.Series(key, index=meta.index, dtype=object)
    slowest = meta["wall_time_s"].groupby(key).transform("max")
    return (slowest / stack).where(key.notna(), meta["wall_time_s"])


def sweep_status(meta: pd.DataFrame, seeds: int, algos: Sequence[str]) -> pd.DataFrame:
    """Per algorithm: its complete seeds, the trials left of ``seeds``, its median cost per trial (core seconds; only
    its stacked trials once it has any: they are what the rest will run as, NaN with none) and its largest K."""
    meta = meta.assign(stack=meta["stack"].fillna(1) if "stack" in meta else 1).assign(cost_s=trial_cost_s)
    rows = []
    for algo in algos:
        trials = meta[meta.algo == algo]
        grouped = trials["stack"] > 1
        timed = trials[grouped] if grouped.any() else trials
        rows.append(
            {
                "algo": algo,
                "seeds": sorted(int(s) for s in trials.seed),
                "left": max(0, seeds - len(trials)),
                "median_cost_s": float(timed["cost_s"].median()) if len(trials) else float("nan"),
                "stack": int(timed["stack"].max()) if grouped.any() else 1,
            }
        )
    return pd.DataFrame(rows, columns=["algo", "seeds", "left", "median_cost_s", "stack"])


@dataclass(frozen=True)
class SweepTotals:
    """What a sweep's status adds up to: trials left, their core-seconds at the median costs (the learners with no
    complete trial to time left out, named in ``unknown``), the whole sweep's core-seconds (NaN while one has none)
    and the learners timed on stacked trials, with their K."""

    left_trials: int
    left_s: float
    whole_s: float
    unknown: tuple[str, ...]
    stacked: tuple[tuple[str, int], ...]


def sweep_totals(status: pd.DataFrame, seeds: int) -> SweepTotals:
    """:class:`SweepTotals` of a :func:`sweep_status` table for a sweep of ``seeds`` seeds per learner."""
    timed = status[status["median_cost_s"].notna()]
    return SweepTotals(
        left_trials=int(status["left"].sum()),
        left_s=float((timed["left"] * timed["median_cost_s"]).sum()),
        whole_s=float((seeds * status["median_cost_s"]).sum(min_count=len(status))),
        unknown=tuple(status.loc[(status["left"] > 0) & status["median_cost_s"].isna(), "algo"]),
        stacked=tuple((r.algo, int(r.stack)) for r in status.itertuples() if r.stack > 1),
    )


def projected_trial_hours(runtime: pd.DataFrame, algos: Sequence[str], train_steps: int) -> dict[str, float]:
    """Hours of one trial per algorithm at ``train_steps`` env steps, at the seconds per env step a profile's runtime
    table measured (its median trial's wall time over its median env steps)."""
    per_step = runtime["median_trial_wall_s"] / runtime["median_env_steps"]
    return {algo: float(per_step[algo] * train_steps / 3600) for algo in algos}
