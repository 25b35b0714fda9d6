"""A committed tuning study as both wings read it: its files, the pre-registered score of its evaluations, its trials
(each checked against its evaluations before anything reads it) and the selection rule (:mod:`harness.protocol`).

Files, per algorithm, under ``results/tuning/<algo>/``: ``journal.log`` (Optuna's journal: every trial's knob values,
intermediate and final scores, state) and ``trial_NNN.csv`` (every evaluation of every tuning seed of trial NNN).
The tuning runner (:mod:`harness.run.tune`) scores and selects with these functions, the analysis wing reports with
them: one score, one rule. Pure functions over files: no torch, no simulator.
"""

from __future__ import annotations

from pathlib import Path

import optuna
import pandas as pd
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState

from . import protocol
from .store import RESULTS_DIR, StoreError

TUNING_ROOT = RESULTS_DIR / "tuning"


EVAL_COLUMNS = ["trial", "seed", "episode", "env_steps", "success_rate", "min_horizontal_distance_m"]


def evaluation_score(success_rate: pd.Series, min_horizontal_distance_m: pd.Series) -> pd.Series:
    """The pre-registered score of single evaluations (see :mod:`harness.protocol`)."""
    closeness = (1 - min_horizontal_distance_m / protocol.SCORE_DISTANCE_SCALE_M).clip(0, 1)
    return success_rate + protocol.SCORE_DISTANCE_WEIGHT * closeness


def intermediate_scores(evals: pd.DataFrame) -> pd.Series:
    """A trial's score at each evaluation episode (its index): per seed the mean of the last
    ``SCORE_LAST_EVALUATIONS`` evaluation scores up to that episode, then the mean over the seeds. Episodes that not
    every seed has reached are left out."""
    frame = evals.sort_values(["seed", "episode"])
    scores = evaluation_score(frame["success_rate"], frame["min_horizontal_distance_m"])
    smoothed = scores.groupby(frame["seed"]).transform(lambda s: s.rolling(protocol.SCORE_LAST_EVALUATIONS, min_periods=1).mean())
    table = pd.DataFrame({"seed": frame["seed"], "episode": frame["episode"], "score": smoothed})
    seeds = table["seed"].nunique()
    by_episode = table.groupby("episode")["score"]
    return by_episode.mean()[by_episode.count() == seeds]


def trial_files(root: Path, algo: str) -> list[Path]:
    return sorted((Path(root) / algo).glob("trial_*.csv"))


def load_evaluations(root: Path, algo: str) -> pd.DataFrame:
    """Every committed evaluation of one algorithm's tuning trials (empty when none)."""
    files = trial_files(root, algo)
    if not files:
        return pd.DataFrame(columns=EVAL_COLUMNS)
    return pd.concat([pd.read_csv(f) for f in files], ignore_index=True)


def late_means(evals: pd.DataFrame) -> pd.DataFrame:
    """Per trial, what its last score is made of: success rate and minimum horizontal distance averaged over each
    seed's last ``SCORE_LAST_EVALUATIONS`` evaluations that every seed reached, then over the seeds."""
    if evals.empty:
        return pd.DataFrame(columns=["success_rate", "min_horizontal_distance_m"], index=pd.Index([], name="trial"))
    reached = evals.groupby(["trial", "seed"])["episode"].max().groupby("trial").min().rename("reached")
    shared = evals.join(reached, on="trial").query("episode <= reached")
    last = shared.sort_values("episode").groupby(["trial", "seed"]).tail(protocol.SCORE_LAST_EVALUATIONS)
    return last.groupby(["trial", "seed"])[["success_rate", "min_horizontal_distance_m"]].mean().groupby("trial").mean()


def journal_path(root: Path, algo: str) -> Path:
    """Where one algorithm's Optuna journal lives."""
    return Path(root) / algo / "journal.log"


def load_study(root: Path, algo: str) -> optuna.Study | None:
    """One algorithm's committed study, read from its journal (None when it has none yet)."""
    path = journal_path(root, algo)
    if not path.exists():
        return None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(path)))
    return optuna.load_study(study_name=f"{protocol.PROFILE}-{algo}", storage=storage)


TRIAL_COLUMNS = ["algo", "trial", "state", "score", "last_episode", "core_hours", "env_steps", "late_success", "late_distance_m"]


def trials_table(root: Path) -> pd.DataFrame:
    """One row per finished trial of every committed study: its state, score (and the late success and distance it is
    made of), how far it trained, its cost and its knob values (the trial's number is its order in the study)."""
    rows = []
    for algo in protocol.ALGORITHMS:
        study = load_study(root, algo)
        evals = load_evaluations(root, algo)
        late = late_means(evals)
        for trial in [] if study is None else study.get_trials(deepcopy=False):
            if not trial.state.is_finished():
                continue
            check_scores(trial, evals[evals.trial == trial.number], journal_path(root, algo))
            rows.append(
                {
                    "algo": algo,
                    "trial": trial.number,
                    "state": trial.state.name.lower(),
                    "score": trial.value,
                    "last_episode": max(trial.intermediate_values, default=0),
                    "core_hours": trial.user_attrs.get("core_seconds", 0.0) / 3600,
                    "env_steps": trial.user_attrs.get("env_steps", 0),
                    "late_success": late["success_rate"].get(trial.number),
                    "late_distance_m": late["min_horizontal_distance_m"].get(trial.number),
                    **{f"knob_{name}": value for name, value in trial.params.items()},
                }
            )
    return pd.DataFrame(rows, columns=TRIAL_COLUMNS if not rows else None)


SCORE_TOLERANCE = 1e-12


def check_scores(trial: optuna.trial.FrozenTrial, evals: pd.DataFrame, journal: Path) -> None:
    """A :class:`StoreError` unless the scores the journal holds for a finished trial (each evaluation's, and the
    final one) are those its evaluations CSV gives (within 1e-12): an edited journal or CSV never selects a trial,
    trains a held-out run or reaches a report."""
    scores = intermediate_scores(evals) if len(evals) else pd.Series(dtype=float)
    recorded = trial.intermediate_values
    computed = {int(episode): float(value) for episode, value in scores.items()}
    same = set(recorded) == set(computed) and all(abs(recorded[e] - computed[e]) <= SCORE_TOLERANCE for e in recorded)
    if same and trial.state == TrialState.COMPLETE:  # a complete trial without evaluations has no score to agree with
        same = bool(computed) and trial.value is not None and abs(trial.value - computed[max(computed)]) <= SCORE_TOLERANCE
    if not same:
        raise StoreError(
            f"{journal}: trial {trial.number}'s scores differ from those of its evaluations CSV "
            f"({journal.parent / f'trial_{trial.number:03d}.csv'}): restore both from git"
        )


def selected_trial(trials: pd.DataFrame, algo: str) -> pd.Series | None:
    """The pre-registered selection: the complete trial with the highest final score, ties to the lower number."""
    complete = trials[(trials["algo"] == algo) & (trials["state"] == "complete")]
    if complete.empty:
        return None
    return complete.sort_values(["score", "trial"], ascending=[False, True]).iloc[0]


def selected_trials(tables_dir: Path) -> dict[str, int]:
    """Each learner's selected trial, from the committed selection (``tuning_selected.csv``)."""
    selected = pd.read_csv(tables_dir / "tuning_selected.csv")
    trials = selected.groupby("algo")["trial"].agg(["min", "max"])
    if (trials["min"] != trials["max"]).any():
        raise ValueError(f"{tables_dir / 'tuning_selected.csv'}: a learner with two selected trials")
    return {algo: int(trials.loc[algo, "min"]) for algo in protocol.ALGORITHMS if algo in trials.index}
