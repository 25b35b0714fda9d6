"""The tuning study's runner: one Optuna study per algorithm, run one trial at a time from :mod:`harness.protocol`.

A trial trains the tuning seeds of one configuration as a stacked group (``build/tuning/...``: checkpoints, local),
reports its score at every evaluation that all seeds have made, and stops when the pre-registered pruner says so
(state PRUNED) or when a learner diverges (state FAIL: non-finite losses or parameters).
What is committed, per algorithm under ``results/tuning/<algo>/``: Optuna's journal (text; the study resumes from
it) and one CSV of evaluations per finished trial. A study killed mid-trial resumes that trial from its seeds'
checkpoints; TPE is reseeded per trial, so the resumed study is the one an uninterrupted run would have given (one
window is not covered: a kill between a score's report and its pruning check, microseconds apart, or between a
pruned trial's last report and its being told, lets the resumed trial run on to its next evaluation).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
from optuna.distributions import BaseDistribution, CategoricalDistribution, FloatDistribution
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend
from optuna.trial import FrozenTrial, TrialState

from algorithms.learner import DivergenceError

from .. import protocol, tuned_ablations
from ..config import RunConfig, load_run_config, named_run
from ..store import atomic_write, exclusive, is_complete, run_name, trial_dir, verify_trial
from ..study import EVAL_COLUMNS, TUNING_ROOT, intermediate_scores, journal_path, selected_trial, trials_table
from .group import run_group
from .trial import trial_clock_s

RUNS_ROOT = Path(__file__).resolve().parents[2] / "build" / "tuning"
Say = Callable[[str], None]  # one line per finished trial


class Pruned(Exception):
    """Raised from an evaluation to stop a trial that the pruner stopped."""


def distributions(algo: str) -> dict[str, BaseDistribution]:
    """The Optuna distributions of one algorithm's knobs."""
    out: dict[str, BaseDistribution] = {}
    for knob in protocol.space(algo):
        if knob.kind == "choice":
            out[knob.name] = CategoricalDistribution(knob.choices)
        else:
            out[knob.name] = FloatDistribution(knob.low, knob.high, log=knob.kind == "log")
    return out


def todays_params(algo: str, config: RunConfig) -> dict[str, Any]:
    """Today's configuration (the tuning profile itself) as knob values: the study's trial 0."""
    learner, env, train = config.learner, config.env, config.train
    steps = protocol.nominal_steps(train.episodes, env.max_episode_steps)
    worst = protocol.worst_carry_on_return(env.max_step_penalty, learner.gamma, env.max_episode_steps)
    derived = {
        "noise_decay_fraction": learner.noise_decay_steps / steps,
        "per_beta_fraction": learner.per_beta_steps / steps,
        "collision_scale": env.collision_reward / worst,
    }
    params = {k.name: derived[k.name] if k.name in derived else getattr(learner, k.name) for k in protocol.space(algo)}
    outside = [f"{k.name}={params[k.name]!r} ({k.describe()})" for k in protocol.space(algo) if not k.contains(params[k.name])]
    if outside:
        raise ValueError(f"profile {config.profile!r}: today's values lie outside the search space: {'; '.join(outside)}")
    return params


def trial_config(algo: str, number: int, params: dict[str, Any], profile: str = protocol.PROFILE) -> RunConfig:
    """The run config of one trial: the tuning profile with the knob values, stored as ``<profile>-<algo>-<NNN>``."""
    base = load_run_config(profile)
    overrides = protocol.knob_overrides(params, base.train.episodes, base.env.max_episode_steps, base.env.max_step_penalty)
    return named_run(load_run_config(profile, overrides), name=f"{base.profile}-{algo}-{number:03d}")


def open_study(algo: str, root: Path = TUNING_ROOT) -> optuna.Study:
    """The algorithm's study, created on first use, with the pre-registered pruner. An existing study is loaded
    without a write (Optuna's ``create_study(load_if_exists=True)`` would append a line to the journal each time)."""
    path = journal_path(root, algo)
    path.parent.mkdir(parents=True, exist_ok=True)
    storage = JournalStorage(JournalFileBackend(str(path)))
    pruner = optuna.pruners.MedianPruner(
        n_startup_trials=protocol.PRUNER_STARTUP_TRIALS, n_warmup_steps=protocol.PRUNER_WARMUP_EPISODES
    )
    name = f"{protocol.PROFILE}-{algo}"
    if any(study.study_name == name for study in storage.get_all_studies()):
        return optuna.load_study(study_name=name, storage=storage, pruner=pruner)
    return optuna.create_study(study_name=name, storage=storage, direction="maximize", pruner=pruner)


def _next_trial(study: optuna.Study, algo: str, profile: str) -> optuna.Trial:
    """The trial to run: an unfinished one (a killed run), else a new one (trial 0: today's configuration)."""
    running = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.RUNNING]
    if running:
        return optuna.Trial(study, running[0]._trial_id)
    number = len(study.get_trials(deepcopy=False))
    if number == 0:
        study.enqueue_trial(todays_params(algo, load_run_config(profile)), user_attrs={"origin": "today"})
    study.sampler = optuna.samplers.TPESampler(seed=protocol.SAMPLER_SEED + number, n_startup_trials=protocol.STARTUP_TRIALS)
    return study.ask(distributions(algo))


def _rows(number: int, seed: int, evals: list[dict[str, Any]]) -> pd.DataFrame:
    """One seed's evaluations as the committed CSV's rows: trial and seed first, the store's own key columns dropped."""
    frame = pd.DataFrame(evals).drop(columns=["profile", "algo", "seed"], errors="ignore")
    frame.insert(0, "seed", seed)
    frame.insert(0, "trial", number)
    return frame[EVAL_COLUMNS + [c for c in frame.columns if c not in EVAL_COLUMNS]]


def _finished_evals(run_dir: Path) -> list[dict[str, Any]]:
    """A complete seed's evaluations, read after checking its folder against its manifest."""
    verify_trial(run_dir)
    return pd.read_parquet(run_dir / "evals.parquet").to_dict("records")


def run_trial(
    study: optuna.Study, trial: optuna.Trial, algo: str, root: Path, runs: Path, tick: Callable[[], None], profile: str
) -> FrozenTrial:
    """Trains one trial's tuning seeds as one group, reporting and pruning at each evaluation; writes its CSV of
    evaluations, then tells the study. Returns the finished trial."""
    frozen = study._storage.get_trial(trial._trial_id)
    config = trial_config(algo, trial.number, frozen.params, profile)
    seeds = config.train.seed_range
    dirs = [trial_dir(runs, config.profile, algo, seed) for seed in seeds]
    evals: dict[int, list[dict[str, Any]]] = {}
    for seed, run_dir in zip(seeds, dirs):  # seeds a killed run finished: their evaluations are in their folders
        if is_complete(run_dir):
            evals[seed] = _finished_evals(run_dir)
    reported = set(frozen.intermediate_values)

    def on_evaluation(seed: int, seen: list[dict[str, Any]]) -> None:
        evals[seed] = seen
        if len(evals) < len(seeds):
            return
        scores = intermediate_scores(pd.concat([_rows(trial.number, s, e) for s, e in evals.items()]))
        for episode, value in scores.items():
            if int(episode) not in reported:
                trial.report(float(value), int(episode))
                reported.add(int(episode))
                if trial.should_prune():
                    raise Pruned

    earlier_s = max(trial_clock_s(run_dir) for run_dir in dirs)  # a resumed trial's time up to its checkpoints
    started = time.perf_counter()
    state = TrialState.COMPLETE
    try:
        run_group(algo, seeds, config, dirs, lambda seed, done: tick(), on_evaluation)
    except (Pruned, DivergenceError) as stop:
        state = TrialState.PRUNED if isinstance(stop, Pruned) else TrialState.FAIL
        if isinstance(stop, DivergenceError):
            trial.set_user_attr("failure", f"diverged: {stop}")
        for run_dir in dirs:
            (run_dir / "checkpoint.pt").unlink(missing_ok=True)
    if state == TrialState.COMPLETE:
        evals = {seed: _finished_evals(run_dir) for seed, run_dir in zip(seeds, dirs)}
    rows = pd.concat([_rows(trial.number, s, evals[s]) for s in seeds], ignore_index=True)
    out = Path(root) / algo / f"trial_{trial.number:03d}.csv"
    atomic_write(out, lambda tmp: rows.to_csv(tmp, index=False))
    spent = earlier_s + time.perf_counter() - started  # the trial's cost as if run once (what a kill lost: not counted)
    trial.set_user_attr("core_seconds", round(spent, 1))
    trial.set_user_attr("env_steps", int(rows.groupby("seed")["env_steps"].max().sum()))
    if state == TrialState.COMPLETE:
        study.tell(trial, float(intermediate_scores(rows).iloc[-1]))
    else:
        study.tell(trial, state=state)
    return study._storage.get_trial(trial._trial_id)


def finished_trials(algo: str, root: Path = TUNING_ROOT) -> int:
    """How many trials of ``algo``'s study under ``root`` have finished (0 where it has none yet); opens nothing new."""
    if not journal_path(root, algo).exists():
        return 0
    return sum(t.state.is_finished() for t in open_study(algo, root).get_trials(deepcopy=False))


def run_study(
    algo: str,
    trials: int = protocol.TRIALS,
    root: Path = TUNING_ROOT,
    runs: Path = RUNS_ROOT,
    say: Say = print,
    tick: Callable[[], None] = lambda: None,
    profile: str = protocol.PROFILE,
) -> optuna.Study:
    """Runs (or resumes) one algorithm's study until it holds ``trials`` finished trials (``profile``: the
    protocol's; tests give a small one)."""
    optuna.logging.set_verbosity(logging.WARNING)
    with exclusive(Path(root) / algo / ".lock", f"the {algo} study under {root}"):
        return _run_study(algo, trials, root, runs, say, tick, profile)


def _run_study(algo: str, trials: int, root: Path, runs: Path, say: Say, tick: Callable[[], None], profile: str) -> optuna.Study:
    study = open_study(algo, root)
    while True:
        finished = [t for t in study.get_trials(deepcopy=False) if t.state.is_finished()]
        if len(finished) >= trials:
            return study
        trial = _next_trial(study, algo, profile)
        done = run_trial(study, trial, algo, Path(root), Path(runs), tick, profile)
        best = study.best_trial if any(t.state == TrialState.COMPLETE for t in study.trials) else None
        value = "-" if done.value is None else f"{done.value:.3f}"
        say(
            f"{algo} trial {done.number + 1}/{trials}: {done.state.name.lower()}, score {value} "
            f"({done.user_attrs['core_seconds'] / 60:.1f} min)"
            + (f"; best {best.value:.3f} (trial {best.number})" if best else "")
        )


def heldout_config(
    algo: str, root: Path = TUNING_ROOT, profile: str = protocol.TEST_PROFILE, prefix: str | None = None
) -> RunConfig:
    """The config of the selected trial on ``profile``: its values with the trial's knob values (schedules as the same
    fractions of the profile's budget, the collision reward from the trial's gamma), stored as
    ``<prefix>-<algo>-<NNN>`` (prefix: the profile's name; the held-out check's ``tune_test-<algo>-<NNN>``, the
    `paper_tuned` runs'). Refused until the study has all its trials (selection is over the whole search)."""
    number, params = selected_params(algo, root)
    base = load_run_config(profile)
    overrides = protocol.knob_overrides(params, base.train.episodes, base.env.max_episode_steps, base.env.max_step_penalty)
    return named_run(load_run_config(profile, overrides), name=run_name(prefix or base.profile, algo, number))


def selected_params(algo: str, root: Path = TUNING_ROOT) -> tuple[int, dict[str, Any]]:
    """The selected trial of a complete study and its knob values; a ValueError while the study is incomplete."""
    study = open_study(algo, root)
    finished = [t for t in study.get_trials(deepcopy=False) if t.state.is_finished()]
    if len(finished) < protocol.TRIALS:
        raise ValueError(
            f"the {algo} study has {len(finished)} of {protocol.TRIALS} trials: the held-out check waits for the whole "
            f"search (python -m harness tune --algos {algo})"
        )
    chosen = selected_trial(trials_table(root), algo)
    if chosen is None:
        raise ValueError(f"the {algo} study has no complete trial to select")
    number = int(chosen["trial"])
    return number, dict(study.trials[number].params)


def arm_config(arm: tuned_ablations.Arm, root: Path = TUNING_ROOT) -> RunConfig:
    """An ablation arm's config (pre-registered in :mod:`harness.tuned_ablations`): its parent's selected knob values
    on the held-out profile, with the PER knobs of ``arm.per_from``'s selection added where it has them, stored as
    ``ablation-<arm>``."""
    _, params = selected_params(arm.parent, root)
    if arm.per_from is not None:
        _, donor = selected_params(arm.per_from, root)
        params |= {knob: donor[knob] for knob in tuned_ablations.PER_KNOBS}
    base = load_run_config(tuned_ablations.PROFILE)
    overrides = protocol.knob_overrides(params, base.train.episodes, base.env.max_episode_steps, base.env.max_step_penalty)
    return named_run(load_run_config(tuned_ablations.PROFILE, overrides), name=f"{tuned_ablations.ARM_PREFIX}-{arm.name}")
