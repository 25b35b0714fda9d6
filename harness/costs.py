"""What trials cost, from their meta.json: a trial's core seconds (a stacked group's time shared by its seeds), a
profile's sweep status against the seeds it asks for, a measured profile's cost per env step projected to another
budget, and the estimate every command that trains prints before it trains (:func:`estimate`, :func:`plan_lines`).

Shared by both wings: the running wing estimates what it is about to train, the analysing wing reports what was
spent. Pure arithmetic over stored numbers (no torch, no simulator); a stored number that is not a finite positive
is skipped, never trusted, since an estimate must not be steered by a damaged or planted file.
"""

from __future__ import annotations

import math
import shlex
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from .cpukind import cpu_kind, recorded_kind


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


CONFIRM_ABOVE_CORE_HOURS = 2.0
"""A plan estimated above this stops before training and says how to go on (``--yes``; ``YES=1`` in make): the
default ``make reproduce`` (quick, about 1.5 core-hours) runs as it always did, ``PROFILE=paper`` (tens of hours) asks."""
COST_KEYS = ("hidden_sizes", "forward_hidden_sizes", "batch_size", "train_every", "gradient_steps")
"""The learner settings a step's cost depends on most: trials that share them share a cost per env step."""


@dataclass(frozen=True)
class Reference:
    """One committed trial's cost as the estimator reads it from its meta.json."""

    algo: str
    kind: str
    config_hash: str
    cost_key: tuple
    core_s: float
    env_steps: float
    step_limit: float
    """Its episodes times its step limit: the most env steps it could have taken."""


def _positive(value: Any) -> float | None:
    return (
        float(value)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
        else None
    )


def cost_key(learner: dict[str, Any]) -> tuple:
    """The learner settings of :data:`COST_KEYS`, comparable across trials (lists as tuples)."""
    return tuple(tuple(v) if isinstance(v, list) else v for v in (learner.get(k) for k in COST_KEYS))


def committed_references(runs_root: Path) -> list[Reference]:
    """Every complete trial under ``runs_root`` whose meta.json gives a usable cost (its manifest exists; sizes,
    times and steps finite and positive). Reads meta.json files only, with the store's bounded reader."""
    from .store import config_hash, read_json

    metas = []
    for manifest in sorted(Path(runs_root).glob("*/*/seed_*/manifest.json")):
        try:
            meta = read_json(manifest.parent / "meta.json")
        except Exception:  # an estimate skips what it cannot read; verify says why
            continue
        if isinstance(meta, dict) and isinstance(meta.get("config"), dict) and isinstance(meta.get("algo"), str):
            metas.append(meta)
    frame = pd.DataFrame(
        {
            "algo": [m["algo"] for m in metas],
            "wall_time_s": [_positive(m.get("wall_time_s")) for m in metas],
            "stack": [_positive(m.get("stack")) or 1.0 for m in metas],
            "stack_seeds": [tuple(m["stack_seeds"]) if isinstance(m.get("stack_seeds"), list) else None for m in metas],
        }
    )
    if frame.empty:
        return []
    cost = trial_cost_s(frame)
    refs = []
    for meta, core_s in zip(metas, cost):
        config, steps = meta["config"], _positive(meta.get("env_steps"))
        train, env, learner = (config.get(k) if isinstance(config.get(k), dict) else {} for k in ("train", "env", "learner"))
        limit = (_positive(train.get("episodes")) or 0) * (_positive(env.get("max_episode_steps")) or 0)
        if steps is None or not limit or core_s is None or not math.isfinite(core_s) or core_s <= 0:
            continue
        refs.append(
            Reference(meta["algo"], recorded_kind(meta), config_hash(config), cost_key(learner), float(core_s), steps, limit)
        )
    return refs


@dataclass(frozen=True)
class Estimate:
    """What a plan will cost: the trials left, their episodes, core-hours and wall hours under ``jobs`` and
    ``stack``, and how the numbers were got (``basis``: one line per learner; ``unknown``: learners with no
    committed cost, left out of the hours)."""

    trials: int
    episodes: int
    core_hours: float
    wall_hours: float
    basis: tuple[str, ...]
    unknown: tuple[str, ...]

    def __add__(self, other: Estimate) -> Estimate:
        return Estimate(
            self.trials + other.trials,
            self.episodes + other.episodes,
            self.core_hours + other.core_hours,
            self.wall_hours + other.wall_hours,
            self.basis + other.basis,
            tuple(dict.fromkeys(self.unknown + other.unknown)),
        )


NOTHING = Estimate(0, 0, 0.0, 0.0, (), ())


def per_trial_core_s(config: dict[str, Any], algo: str, refs: Sequence[Reference], kind: str) -> tuple[float, str] | None:
    """One trial's core-seconds for ``algo`` under the resolved ``config`` on CPU kind ``kind``, and in words where
    it came from: the committed trials of the same configuration if any (their median cost), else those sharing its
    cost settings (:data:`COST_KEYS`), else any of the learner's, scaled by env steps (their median cost per step
    times their median share of the step limit times this plan's limit). Trials of this kind are preferred; without
    any, every kind's, and the basis says so. None where the learner has no committed trial at all."""
    from .store import config_hash

    train, env = config["train"], config["env"]
    limit = train["episodes"] * env["max_episode_steps"]
    mine = [r for r in refs if r.algo == algo]
    if not mine:
        return None
    here = [r for r in mine if r.kind == kind]
    pool, where = (
        (here, "on this CPU kind") if here else (mine, f"on {len({r.kind for r in mine})} other CPU kinds, none on this one")
    )
    same = [r for r in pool if r.config_hash == config_hash(config)]
    if same:
        cost = float(pd.Series([r.core_s for r in same]).median())
        return (
            cost,
            f"{algo}: {cost / 3600:.2f} core-h a trial, the median of {len(same)} committed trials of this configuration {where}",
        )
    key = cost_key(config["learner"])
    alike = [r for r in pool if r.cost_key == key]
    chosen, how = (alike, "sharing its network and update settings") if alike else (pool, "of other settings")
    per_step = float(pd.Series([r.core_s / r.env_steps for r in chosen]).median())
    fill = float(pd.Series([r.env_steps / r.step_limit for r in chosen]).median())
    cost = per_step * fill * limit
    return cost, (
        f"{algo}: {cost / 3600:.2f} core-h a trial (upper bound {per_step * limit / 3600:.2f}: every episode at its step "
        f"limit), from {len(chosen)} committed trials {how} {where}: {1e3 * per_step:.2f} core-ms per env step, "
        f"{fill:.0%} of the step limit used"
    )


def estimate(
    config: dict[str, Any], left: Sequence[str], jobs: int, stack: int, runs_root: Path, kind: str | None = None
) -> Estimate:
    """The cost of training the trials ``left`` (one learner id per trial still to train) of the resolved ``config``
    with ``jobs`` processes of up to ``stack`` seeds each: core-hours from :func:`per_trial_core_s`, wall hours as
    the groups (K seeds share one core, so a group takes K trials' time) spread over the processes."""
    kind = kind or cpu_kind()
    refs = committed_references(runs_root)
    counts = pd.Series(list(left), dtype=object).value_counts(sort=False)
    core_s, groups, basis, unknown = 0.0, [], [], []
    for algo, n in counts.items():
        found = per_trial_core_s(config, algo, refs, kind)
        if found is None:
            unknown.append(algo)
            continue
        cost, said = found
        core_s += n * cost
        basis.append(said)
        groups += [min(stack, n - i) * cost for i in range(0, n, stack)]
    wall_s = max(sum(groups) / max(1, min(jobs, len(groups))), max(groups, default=0.0))
    episodes = len(left) * int(config["train"]["episodes"])
    return Estimate(len(left), episodes, core_s / 3600, wall_s / 3600, tuple(basis), tuple(unknown))


def plan_lines(what: str, plan: Estimate) -> list[str]:
    """The plan in words: what, the trials and episodes left, the estimated core-hours and wall time, its basis."""
    if not plan.trials:
        return [f"{what}: nothing left to train"]
    lines = [
        f"{what}: {plan.trials} trial(s) left, {plan.episodes:,} episodes; estimated {plan.core_hours:.1f} core-hours, "
        f"{plan.wall_hours:.1f} h wall on this machine ({cpu_kind()}), from the committed costs"
    ]
    lines += [f"  {line}" for line in plan.basis]
    if plan.unknown:
        lines.append(f"  no committed cost for {', '.join(plan.unknown)}: left out of the estimate")
    return lines


def needs_confirmation(plan: Estimate, yes: bool) -> str | None:
    """The one line that stops a plan above :data:`CONFIRM_ABOVE_CORE_HOURS` not confirmed with ``--yes``, naming
    the command that goes on; None where it may go on."""
    if yes or plan.core_hours <= CONFIRM_ABOVE_CORE_HOURS:
        return None
    again = shlex.join(["python", "-m", "harness", *sys.argv[1:], "--yes"])
    return (
        f"stopped before training: about {plan.core_hours:.1f} core-hours ({plan.wall_hours:.1f} h wall) is over "
        f"{CONFIRM_ABOVE_CORE_HOURS:g}; to go on: {again} (make: YES=1)"
    )


def tuning_estimate(trials_csv: Path, left: dict[str, int]) -> Estimate:
    """The cost of ``left`` more tuning-study trials per learner, one at a time in one process (its seeds stacked):
    each learner's median core-hours per trial in the committed study table (``tuning_trials.csv``)."""
    table = pd.read_csv(trials_csv) if Path(trials_csv).exists() else pd.DataFrame(columns=["algo", "core_hours"])
    hours, basis, unknown = 0.0, [], []
    for algo, n in left.items():
        measured = pd.to_numeric(table.loc[table["algo"] == algo, "core_hours"], errors="coerce").dropna()
        if measured.empty:
            unknown.append(algo)
            continue
        hours += n * float(measured.median())
        basis.append(
            f"{algo}: {float(measured.median()):.2f} core-h a trial, the median of its {len(measured)} committed study trials"
        )
    return Estimate(sum(left.values()), 0, hours, hours, tuple(basis), tuple(unknown))


def search_trial_equivalents(trials: int, done: dict[int, int] | None = None) -> float:
    """The paper-budget search's cost (:mod:`harness.paper_budget`) in 20,000-episode seeds, at most: every trial to
    the first rung, then the kept ones and the default (counted apart from them: the case where it is not among
    them) to each next rung; less what is ``done`` (trial -> the episodes it has been trained to, per seed)."""
    from . import paper_budget as plan

    episodes, reached = trials * plan.RUNGS[0], plan.RUNGS[0]
    for i, rung in enumerate(plan.RUNGS[1:]):
        episodes += (plan.keep(i, trials) + 1) * (rung - reached)
        reached = rung
    episodes -= sum((done or {}).values())
    return len(plan.TUNING_SEEDS) * max(0, episodes) / plan.EPISODES
