"""The paper-budget protocol's runner (:mod:`harness.paper_budget`): one entrant's search, selection and reading
seeds, resumable after a kill at any point.

Search: every trial of a rung trains its tuning seeds as one stacked group on the search profile, stopped at the
rung's episode (:func:`harness.run.group.run_group` with ``until``); what each trial reached is committed as
``<root>/<entrant>/trial_NNN.json`` (its knob values and, per rung, its score, core-seconds and CPU kind) and
``trial_NNN.csv`` (every evaluation of its seeds). The rung decisions are pure functions of those files
(:func:`harness.paper_budget.promoted`), so a resumed search takes them again as an uninterrupted one did. The
groups' checkpoints live under ``build/`` and are not committed: a trial whose checkpoint is gone (another machine)
is trained again from its start, to the same bits, since a seed's run does not depend on where it was stopped.
Reading: the selected configuration's reading seeds, as any sweep (stacked, ``--jobs``, ``--backend dask``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from algorithms.learner import DivergenceError

from .. import paper_budget as plan
from ..config import RunConfig, load_run_config, named_run, profile_name
from ..cpukind import cpu_kind
from ..space import Space, defaults, overrides, sample
from ..store import RESULTS_DIR, exclusive, is_complete, read_json, run_name, trial_dir, verify_trial, write_csv, write_json
from .agents import entrant_id, is_entry_point
from .group import run_group
from .trial import trial_clock_s

SEARCH_ROOT = RESULTS_DIR / plan.NAME
RUNS_ROOT = Path(__file__).resolve().parents[2] / "build" / plan.NAME
Say = Callable[[str], None]
EVAL_COLUMNS = ["trial", "seed", "episode", "env_steps", "success_rate", "min_horizontal_distance_m"]


@dataclass(frozen=True)
class Entrant:
    """What enters: the learner (a cast id or ``package.module:factory``), its space, and the profiles it runs on."""

    learner: str
    space: Space
    search_profile: str = plan.SEARCH_PROFILE
    reading_profile: str = plan.READING_PROFILE
    trials: int = plan.TRIALS
    rungs: tuple[int, ...] = plan.RUNGS

    @property
    def id(self) -> str:
        return entrant_id(self.learner)

    def base(self, profile: str, overrides: list[str] | None = None) -> RunConfig:
        """A profile (with ``overrides``) as this entrant runs it: an outside learner runs its own update, never the
        cast's compiled step."""
        own = ['learner.update="reference"'] if is_entry_point(self.learner) else []
        return load_run_config(profile, own + list(overrides or []))


def params_of(entrant: Entrant, trial: int) -> dict[str, Any]:
    """A trial's knob values: the default's (the search profile itself) for trial 0, else drawn."""
    if trial == 0:
        return defaults(entrant.space, entrant.base(entrant.search_profile))
    return sample(entrant.space, plan.SAMPLER_SEED, trial)


def configured(entrant: Entrant, profile: str, trial: int, name: str) -> RunConfig:
    """``profile`` with trial ``trial``'s knob values (trial 0: none changed), stored as ``name``."""
    base = entrant.base(profile)
    if trial == 0:
        return named_run(base, name=name)
    return named_run(entrant.base(profile, overrides(entrant.space, params_of(entrant, trial), base)), name=name)


def trial_config(entrant: Entrant, trial: int) -> RunConfig:
    return configured(entrant, entrant.search_profile, trial, run_name(profile_name(entrant.search_profile), entrant.id, trial))


def reading_config(entrant: Entrant, trial: int) -> RunConfig:
    """The selected trial's values on the reading profile, stored as ``paper_budget-<entrant>``."""
    return configured(entrant, entrant.reading_profile, trial, f"{profile_name(entrant.reading_profile)}-{entrant.id}")


def _record_path(root: Path, entrant: Entrant, trial: int, suffix: str) -> Path:
    return Path(root) / entrant.id / f"trial_{trial:03d}.{suffix}"


def record(root: Path, entrant: Entrant, trial: int) -> dict[str, Any] | None:
    """A trial's committed record (knob values, config hash, per rung its score, cost and CPU kind), or None."""
    found = read_json(_record_path(root, entrant, trial, "json"))
    return found if isinstance(found, dict) else None


def rung_scores(root: Path, entrant: Entrant, trials: list[int], rung: int) -> dict[int, float] | None:
    """Each trial's recorded score at ``rung``; None while any has not reached it (diverged: minus infinity)."""
    scores = {}
    for trial in trials:
        found = record(root, entrant, trial)
        at = (found or {}).get("rungs", {}).get(str(rung))
        if at is None:
            if (found or {}).get("diverged"):
                scores[trial] = -math.inf
                continue
            return None
        scores[trial] = float(at["score"]) if at["score"] is not None else -math.inf
    return scores


def _evaluations(run_dir: Path) -> pd.DataFrame:
    """A seed's evaluations so far: its finished folder's (checked against its manifest), else its live rows."""
    if is_complete(run_dir):
        verify_trial(run_dir)
        return pd.read_parquet(run_dir / "evals.parquet")
    return pd.read_parquet(run_dir / "evals.live.parquet")


def train_to_rung(entrant: Entrant, trial: int, rung: int, root: Path, runs: Path, say: Say) -> None:
    """Trains trial ``trial`` to ``rung`` (resuming its checkpoints where there are any) and commits its record."""
    config = trial_config(entrant, trial)
    seeds = config.train.seed_range
    dirs = [trial_dir(runs, config.profile, entrant.id, seed) for seed in seeds]
    diverged = None
    try:
        statuses = run_group(entrant.learner, seeds, config, dirs, until=rung if rung < config.train.episodes else None)
    except DivergenceError as error:
        diverged, statuses = str(error), {}
    if "busy" in statuses.values():
        raise RuntimeError(f"{config.profile}: another process is training it")
    found = record(root, entrant, trial) or {
        "entrant": entrant.id,
        "learner": entrant.learner,
        "trial": trial,
        "params": params_of(entrant, trial),
        "config": config.to_dict(),
        "rungs": {},
    }
    if diverged is not None:
        found["diverged"] = f"at rung {rung}: {diverged}"
    else:
        frames = [_evaluations(d).assign(seed=s) for s, d in zip(seeds, dirs)]
        evals = pd.concat(frames, ignore_index=True).assign(trial=trial)[EVAL_COLUMNS]
        write_csv(_record_path(root, entrant, trial, "csv"), evals, exact=tuple(EVAL_COLUMNS))
        rows = {s: list(zip(g["episode"], g["success_rate"], g["min_horizontal_distance_m"])) for s, g in evals.groupby("seed")}
        score = plan.rung_score(rows, rung)
        found["rungs"][str(rung)] = {
            "score": score if math.isfinite(score) else None,
            "core_s": round(max(trial_clock_s(d) for d in dirs), 1),
            "cpu_kind": cpu_kind(),
        }
        say(f"{entrant.id} trial {trial}: rung {rung:,} score {score:.3f}")
    write_json(_record_path(root, entrant, trial, "json"), found)


def search(entrant: Entrant, root: Path = SEARCH_ROOT, runs: Path = RUNS_ROOT, say: Say = print) -> int | None:
    """Runs (or resumes) the entrant's search to its selection; returns the selected trial (None: every trial of the
    last rung diverged)."""
    with exclusive(Path(root) / entrant.id / ".lock", f"the {entrant.id} search under {root}"):
        write_json(
            Path(root) / entrant.id / "space.json",
            {"learner": entrant.learner, "space": entrant.space.path, "knobs": len(entrant.space)},
        )
        entering = list(range(entrant.trials))
        for i, rung in enumerate(entrant.rungs):
            say(f"{entrant.id}: rung {i + 1}/{len(entrant.rungs)} at {rung:,} episodes, trials {entering}")
            for trial in entering:
                if rung_scores(root, entrant, [trial], rung) is None:
                    say(f"{entrant.id} trial {trial}: training to {rung:,} episodes")
                    train_to_rung(entrant, trial, rung, root, runs, say)
            scores = rung_scores(root, entrant, entering, rung)
            if rung == entrant.rungs[-1]:
                return plan.selected(scores)
            entering = plan.promoted(scores, i, entrant.trials)
    return None


def selection(entrant: Entrant, root: Path = SEARCH_ROOT) -> int | None:
    """The selected trial once the search is over (every trial of its last rung recorded), else None."""
    entering = list(range(entrant.trials))
    for i, rung in enumerate(entrant.rungs):
        scores = rung_scores(root, entrant, entering, rung)
        if scores is None:
            return None
        if rung == entrant.rungs[-1]:
            return plan.selected(scores)
        entering = plan.promoted(scores, i, entrant.trials)
    return None


def episodes_done(entrant: Entrant, root: Path = SEARCH_ROOT) -> dict[int, int]:
    """Per recorded trial, the furthest rung it has been trained to (what the cost estimate need not count again)."""
    done = {}
    for trial in range(entrant.trials):
        rungs = (record(root, entrant, trial) or {}).get("rungs", {})
        done[trial] = max((int(r) for r in rungs), default=0)
    return done


def reading_done(entrant: Entrant, trial: int, seed: int, runs_root: Path | None = None) -> bool:
    """Whether the reading seed ``seed`` of the selected configuration is complete in the store."""
    from ..store import RUNS_DIR

    config = reading_config(entrant, trial)
    return is_complete(trial_dir(runs_root or RUNS_DIR, config.profile, entrant.id, seed))
