"""The tuning study's report: the pre-registration text, the search's tables, sections and figure (the study's files,
score and selection rule are :mod:`harness.study`; its held-out check is :mod:`harness.analysis.readings.heldout`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import optuna
import pandas as pd
from optuna.trial import TrialState

from .. import protocol
from ..cast import colour, label
from ..store import RUNS_DIR, load_meta, write_csv
from ..study import (
    intermediate_scores,
    load_evaluations,
    load_study,
    selected_trial,
    trial_files,
    trials_table,
)
from .readings import heldout
from .results import stored_config


def preregistration_section() -> str:
    """The pre-registration, generated from :mod:`harness.protocol` (a test keeps the committed text equal to it)."""
    seeds, tests = protocol.SEEDS, protocol.TEST_SEEDS
    lines = [
        f"Profile `{protocol.PROFILE}` (configs/{protocol.PROFILE}.toml): the paper's task, success rule and episode "
        f"length, a budget of {protocol.EPISODES:,} episodes, evaluation of the deterministic policy every "
        f"{protocol.EVAL_EVERY} episodes on {protocol.EVAL_TARGETS} fixed targets of its own, the `paper` profile's "
        "learner settings with its schedules (noise decay, PER beta) as the same fractions of this budget. Tuning seeds "
        f"{seeds[0]}-{seeds[-1]}, trained as one stacked group.",
        "",
        f"- **Trials**: {protocol.TRIALS} per algorithm, the same for all four "
        f"({', '.join(protocol.ALGORITHMS)}). Trial 0 is today's configuration; trials 1-{protocol.TRIALS - 1} are "
        f"sampled by Optuna's TPE sampler, reseeded before each trial with {protocol.SAMPLER_SEED} + the trial's number, "
        f"the first {protocol.STARTUP_TRIALS - 1} sampled ones at random ({protocol.STARTUP_TRIALS} startup trials with "
        "trial 0). One study per algorithm, run one trial at a time, so the study is a deterministic function of the code.",
        f"- **Score** of one evaluation: success rate + {protocol.SCORE_DISTANCE_WEIGHT} x clip(1 - mean minimum horizontal "
        f"distance / {protocol.SCORE_DISTANCE_SCALE_M:.2f} m, 0, 1), so a learner that comes closer scores higher before "
        f"it ever succeeds. A trial's score at an evaluation: per seed the mean of its last "
        f"{protocol.SCORE_LAST_EVALUATIONS} evaluation scores up to it, then the mean over the {len(seeds)} tuning seeds "
        "(never one seed). Its final score is that at the last evaluation.",
        f"- **Pruner**: Optuna's MedianPruner ({protocol.PRUNER_STARTUP_TRIALS} startup trials, warm-up "
        f"{protocol.PRUNER_WARMUP_EPISODES:,} episodes): from the evaluation at episode {protocol.PRUNER_WARMUP_EPISODES:,} "
        "on, a trial whose score is below the median of the earlier complete trials' scores at the same evaluation stops. "
        "Pruned trials count towards the trials; they cannot be selected. A trial whose learner diverges (a non-finite "
        "loss or parameter on any seed) stops there as failed: it counts towards the trials and cannot be selected.",
        "- **Selection**: per algorithm, the complete trial with the highest final score (ties: the lower trial number).",
        f"- **Held-out check**: the selected and today's configuration of each algorithm, profile `{protocol.TEST_PROFILE}` "
        f"(the tuning budget; test seeds {tests[0]}-{tests[-1]} and {protocol.TEST_TARGETS} evaluation targets, both apart "
        "from every tuning and `paper` seed and target): final success and minimum distance with 95% bootstrap "
        "intervals, both configurations side by side.",
        "- **Peers**: stable-baselines3 DDPG and TD3 on the same env, 3 seeds at the tuning budget, with the width and "
        "the update schedule of the selected DDPG-Single.",
        "- **If compute runs short**: no study is cut alone. The report then uses the first N trials of every algorithm, "
        "N the smallest count all four have finished, and says so.",
        f"- **Fixed** (not searched): {protocol.FIXED}.",
        "",
        "| knob | range | sets | searched for | why |",
        "|---|---|---|---|---|",
    ]
    for knob in protocol.SPACE:
        algos = "all four" if knob.algos == protocol.ALGORITHMS else ", ".join(knob.algos)
        lines.append(f"| `{knob.name}` | {knob.describe()} | `{knob.sets}` | {algos} | {knob.why} |")
    return "\n".join(lines) + "\n"


def estimate_section(runs_root: Path, measured: str = "paper") -> str:
    """Core-hours the search would take unpruned, per algorithm, from the seconds per env step and per gradient step
    that ``measured``'s trials (each run alone) took, every episode at its step limit (an upper bound)."""
    meta = load_meta(runs_root, measured)
    alone = meta["stack"].isna() if "stack" in meta else True
    meta = meta[meta["algo"].isin(protocol.ALGORITHMS) & alone]
    steps = protocol.EPISODES * stored_config(runs_root, measured).env.max_episode_steps
    per_trial = len(protocol.SEEDS) * steps
    choices = next(k for k in protocol.SPACE if k.name == "train_every").choices
    lines = [
        f"From `{measured}` trials run alone: milliseconds per env step outside updates and per gradient step (medians "
        f"over seeds), at {protocol.EPISODES:,} episodes of at most {steps // protocol.EPISODES} steps, "
        f"{len(protocol.SEEDS)} seeds, {protocol.TRIALS} trials, each update schedule equally likely. Unpruned and "
        "unstacked, so an upper bound: stacking the seeds and pruning both make it smaller.",
        "",
        f"| algorithm | ms per env step | ms per gradient step | core-hours per trial, 1 step per {max(choices)} "
        f"| per {min(choices)} | search (core-h) | with 1/{min(protocol.UNSHRUNK_TRAIN_EVERY)} too |",
        "|---|---|---|---|---|---|---|",
    ]
    totals = [0.0, 0.0]
    for algo in protocol.ALGORITHMS:
        rows = meta[meta["algo"] == algo]
        act = float(((rows["wall_time_s"] - rows["update_time_s"]) / rows["env_steps"]).median())
        update = float((rows["update_time_s"] / rows["updates"]).median())

        def hours(every: int) -> float:
            return per_trial * (act + update / every) / 3600

        search = [protocol.TRIALS * sum(map(hours, c)) / len(c) for c in (choices, protocol.UNSHRUNK_TRAIN_EVERY)]
        totals = [t + s for t, s in zip(totals, search)]
        lines.append(
            f"| {label(algo)} | {act * 1e3:.2f} | {update * 1e3:.1f} | {hours(max(choices)):.2f} | "
            f"{hours(min(choices)):.2f} | {search[0]:.0f} | {search[1]:.0f} |"
        )
    lines.append(f"| all four | | | | | **{totals[0]:.0f}** | {totals[1]:.0f} |")
    return "\n".join(lines) + "\n"


def replayed_outcomes(scores: dict[int, pd.Series]) -> dict[int, tuple[str, int]]:
    """Each trial's outcome under the pre-registered pruner, replayed in trial order from its scores at each
    evaluation episode (a :func:`intermediate_scores` series per trial number), as Optuna's MedianPruner applies it:
    once :data:`~harness.protocol.PRUNER_STARTUP_TRIALS` earlier trials are complete, from the warm-up episode on, a
    trial stops at the first evaluation where its best score so far is below the median of the earlier complete
    trials' scores at that evaluation. ('pruned', that episode) or ('complete', its last episode)."""
    complete: list[pd.Series] = []
    outcomes = {}
    for number in sorted(scores):
        series = scores[number].sort_index()
        outcome = ("complete", int(series.index[-1]))
        for i, (episode, _) in enumerate(series.items()):
            if len(complete) < protocol.PRUNER_STARTUP_TRIALS or episode < protocol.PRUNER_WARMUP_EPISODES:
                continue
            others = [float(s[episode]) for s in complete if episode in s.index]
            if others and float(series.iloc[: i + 1].max()) < float(np.nanpercentile(others, 50)):
                outcome = ("pruned", int(episode))
                break
        outcomes[number] = outcome
        if outcome[0] == "complete":
            complete.append(series)
    return outcomes


def study_problems(root: Path, algo: str) -> list[str]:
    """What is wrong with one committed study, as sentences (none: it is whole): exactly the protocol's number of
    finished trials and none running; one evaluations CSV per journal trial and no other, each with every tuning
    seed; each trial's pruned or complete outcome the one the pruner gives when replayed from the CSVs
    (:func:`replayed_outcomes`). Protects against a dropped, added or renumbered trial and an edited score."""
    study = load_study(root, algo)
    if study is None:
        return [f"{algo}: no journal"]
    trials = study.get_trials(deepcopy=False)
    problems = []
    finished = [t for t in trials if t.state.is_finished()]
    if len(finished) != len(trials) or len(finished) != protocol.TRIALS:
        problems.append(f"{algo}: {len(finished)} finished of {len(trials)} trials; the protocol has {protocol.TRIALS}")
    csvs = {int(p.stem.removeprefix("trial_")) for p in trial_files(root, algo)}
    if csvs != {t.number for t in trials}:
        problems.append(f"{algo}: evaluation CSVs of trials {sorted(csvs)}, journal trials {[t.number for t in trials]}")
    evals = load_evaluations(root, algo)
    scores = {}
    for trial in finished:
        rows = evals[evals.trial == trial.number]
        if set(rows.seed) != set(protocol.SEEDS):
            problems.append(f"{algo} trial {trial.number}: seeds {sorted(set(rows.seed))}, not {list(protocol.SEEDS)}")
        elif trial.state != TrialState.FAIL:
            scores[trial.number] = intermediate_scores(rows)
    replayed = replayed_outcomes(scores)
    for trial in finished:
        if trial.number not in replayed:
            continue
        state, episode = replayed[trial.number]
        recorded = (trial.state.name.lower(), max(trial.intermediate_values, default=-1))
        if (state, episode) != recorded:
            problems.append(f"{algo} trial {trial.number}: {recorded[0]} at {recorded[1]}, the pruner gives {state} at {episode}")
    return problems


def selected_table(trials: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm and knob: today's value (trial 0) and the selected trial's."""
    rows = []
    for algo in protocol.ALGORITHMS:
        chosen = selected_trial(trials, algo)
        today = trials[(trials["algo"] == algo) & (trials["trial"] == 0)]
        if chosen is None or today.empty:
            continue
        for knob in protocol.space(algo):
            column = f"knob_{knob.name}"
            rows.append(
                {
                    "algo": algo,
                    "knob": knob.name,
                    "today": today.iloc[0][column],
                    "selected": chosen[column],
                    "trial": chosen.trial,
                }
            )
    return pd.DataFrame(rows, columns=["algo", "knob", "today", "selected", "trial"])


def importance_table(root: Path, minimum_complete: int = protocol.STARTUP_TRIALS) -> pd.DataFrame:
    """Which knobs mattered: Optuna's PED-ANOVA importance of each knob for the final score, per algorithm with at
    least ``minimum_complete`` complete trials (fewer say nothing)."""
    rows = []
    for algo in protocol.ALGORITHMS:
        study = load_study(root, algo)
        if study is None or len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) < minimum_complete:
            continue
        evaluator = optuna.importance.PedAnovaImportanceEvaluator()
        found = optuna.importance.get_param_importances(study, evaluator=evaluator)
        for knob, value in sorted(found.items(), key=lambda item: (-item[1], item[0])):  # ties by name: byte-stable
            rows.append({"algo": algo, "knob": knob, "importance": value})
    return pd.DataFrame(rows, columns=["algo", "knob", "importance"])


def _value(value: object) -> str:
    """A knob value as a table shows it: numbers to 3 significant digits, words as they are."""
    try:
        return f"{float(value):.3g}"
    except ValueError:
        return str(value)


def results_section(tables_dir: Path) -> str:
    """How far each study is, what it cost, and (once it has complete trials) what it selected against today."""
    trials = pd.read_csv(tables_dir / "tuning_trials.csv")
    if trials.empty:
        return "No tuning trial has finished yet.\n"
    lines = [
        "| learner | trials (complete / pruned / failed) | core-hours | today's (trial 0): score (success, distance) "
        "| best: score (success, distance), trial |",
        "|---|---|---|---|---|",
    ]

    def score(row: pd.Series) -> str:  # a score with what it is made of, late in the trial
        return f"{row['score']:.3f} ({row['late_success']:.0%}, {100 * row['late_distance_m']:.1f} cm)"

    for algo in protocol.ALGORITHMS:
        rows = trials[trials["algo"] == algo]
        if rows.empty:
            lines.append(f"| {label(algo)} | 0 of {protocol.TRIALS} | 0 | - | - |")
            continue
        counts = rows["state"].value_counts()
        today = rows[(rows["trial"] == 0) & rows["score"].notna()]
        chosen = selected_trial(trials, algo)
        lines.append(
            f"| {label(algo)} | {len(rows)} of {protocol.TRIALS} ({counts.get('complete', 0)} / {counts.get('pruned', 0)} / "
            f"{counts.get('fail', 0)}) | {rows['core_hours'].sum():.1f} | "
            + (score(today.iloc[0]) if len(today) else "-")
            + " | "
            + ("-" if chosen is None else f"{score(chosen)}, trial {int(chosen['trial'])}")
            + " |"
        )
    lines += [
        "",
        f"Success and distance: what a trial's last score is made of, the evaluation success rate and minimum "
        f"horizontal distance over each tuning seed's last {protocol.SCORE_LAST_EVALUATIONS} evaluations, mean over "
        "the seeds.",
    ]
    checked = pd.read_csv(tables_dir / "tuning_heldout.csv")
    studies_complete = all((trials["algo"] == algo).sum() >= protocol.TRIALS for algo in protocol.ALGORITHMS)
    lines += ["", spent_line(trials, checked, studies_complete)]
    left = remaining_line(trials, checked)
    if left:
        lines += ["", left]
    selected = pd.read_csv(tables_dir / "tuning_selected.csv")
    if not selected.empty:
        algos = [a for a in protocol.ALGORITHMS if a in set(selected["algo"])]
        provisional = f" so far; a study with fewer than {protocol.TRIALS} trials is provisional"
        lines += [
            "",
            f"Selected (today's value -> the selected trial's{'' if studies_complete else provisional}):",
            "",
            "| knob | " + " | ".join(label(a) for a in algos) + " |",
            "|---|" + "---|" * len(algos),
        ]
        for knob in protocol.SPACE:
            cells = []
            for algo in algos:
                row = selected[(selected["algo"] == algo) & (selected["knob"] == knob.name)]
                cells.append("" if row.empty else f"{_value(row.iloc[0]['today'])} -> {_value(row.iloc[0]['selected'])}")
            lines.append(f"| `{knob.name}` | " + " | ".join(cells) + " |")
    importance = pd.read_csv(tables_dir / "tuning_importance.csv")
    if not importance.empty:
        lines += ["", "What mattered (PED-ANOVA importance for the final score, the three largest):", ""]
        for algo, rows in importance.groupby("algo", sort=False):
            top = rows.sort_values("importance", ascending=False).head(3)
            lines.append(f"- {label(algo)}: " + ", ".join(f"`{r.knob}` {r.importance:.2f}" for r in top.itertuples()))
    return "\n".join(lines) + "\n" + paired_lines(trials)


def spent_line(trials: pd.DataFrame, checked: pd.DataFrame, complete: bool) -> str:
    """The tuning budget each learner has used, in core-hours: its search and its held-out runs (the SB3 peers' runs
    are counted apart); ``checked`` is the held-out table (:func:`harness.analysis.readings.heldout.heldout_table`), one row per
    metric, so each run's entrant is counted once; "so far" unless every study is ``complete``."""
    costs = checked.drop_duplicates(["run", "entrant"])
    own = costs[costs["algo"] == costs["entrant"]].groupby("algo")["core_hours"].sum()
    parts = [
        f"{label(algo)} {trials.loc[trials['algo'] == algo, 'core_hours'].sum():.1f} + {own.get(algo, 0.0):.1f}"
        for algo in protocol.ALGORITHMS
    ]
    peers = costs.loc[costs["algo"] != costs["entrant"], "core_hours"].sum()
    total = trials["core_hours"].sum() + costs["core_hours"].sum()
    return (
        f"Spent{'' if complete else ' so far'} (core-hours, the search + its held-out runs): "
        + ", ".join(parts)
        + f"; the SB3 peers {peers:.1f}; {total:.1f} in all."
    )


def remaining_line(trials: pd.DataFrame, checked: pd.DataFrame) -> str:
    """What the search and its held-out check still cost, at each study's median complete-trial cost so far: the
    trials left, and each held-out run not yet trained (its test seeds against a trial's tuning seeds); ``checked``
    is the held-out table (:func:`harness.analysis.readings.heldout.heldout_table`)."""
    per_run = len(protocol.TEST_SEEDS) / len(protocol.SEEDS)
    hours, untimed, runs_left, trials_left = 0.0, [], 0, 0
    for algo in protocol.ALGORITHMS:
        rows = trials[trials["algo"] == algo]
        left = protocol.TRIALS - len(rows)
        done = set(checked.loc[(checked["algo"] == algo) & (checked["entrant"] == algo), "config"])
        runs = len({"today", "selected"} - done)
        trials_left, runs_left = trials_left + left, runs_left + runs
        median = rows.loc[rows["state"] == "complete", "core_hours"].median()
        if not np.isnan(median):
            hours += (left + runs * per_run) * median
        elif left or runs:
            untimed.append(f"{label(algo)}'s {left} trials and {runs} runs")
    if not trials_left and not runs_left:
        return ""
    return (
        f"Left: {trials_left} trials and {runs_left} held-out runs, about {hours:.1f} core-hours at each study's median "
        f"complete trial so far ({hours / 2:.1f} h on two cores; a held-out run trains {len(protocol.TEST_SEEDS)} "
        f"seeds to a trial's {len(protocol.SEEDS)})"
        + (f", not counting {', '.join(untimed)} (no complete trial to time yet)." if untimed else ".")
    )


SHARED_KNOBS = [f"knob_{k.name}" for k in protocol.SPACE if set(k.algos) == set(protocol.ALGORITHMS)]


def paired_trials(trials: pd.DataFrame) -> pd.DataFrame:
    """The studies' first trials, before TPE takes over: today's configuration and the random draws. Each trial's
    sampler is seeded by its number alone, so these give every learner the same values of the knobs they share; kept
    are the trials where the committed knob values show it."""
    early = trials[trials["trial"] < protocol.STARTUP_TRIALS]
    agree = early.groupby("trial")[SHARED_KNOBS].nunique().le(1).all(axis=1)
    return early[early["trial"].isin(agree.index[agree])]


def paired_lines(trials: pd.DataFrame) -> str:
    """The paired trials as Markdown: one row per trial, each learner's score under the same shared settings."""
    paired = paired_trials(trials)
    algos = [a for a in protocol.ALGORITHMS if a in set(paired["algo"])]
    if len(algos) < 2:
        return ""
    lines = [
        "",
        f"Same settings, different learner (a reading the design allows, not a pre-registered test): trials 0 to "
        f"{protocol.STARTUP_TRIALS - 1} of every study (today's configuration, then the random draws before TPE takes "
        "over) give all four learners the same values of the knobs they share, so each row compares the learners "
        "under one setting. Score (late success); a pruned trial's score is that of its last evaluation.",
        "",
        "| trial | " + " | ".join(label(a) for a in algos) + " |",
        "|---|" + "---|" * len(algos),
    ]
    for number, rows in paired.groupby("trial"):
        by = rows.set_index("algo")
        cells = [
            ""
            if algo not in by.index
            else f"{by.loc[algo, 'score']:.3f} ({by.loc[algo, 'late_success']:.0%})"
            + (", pruned" if by.loc[algo, "state"] == "pruned" else "")
            for algo in algos
        ]
        lines.append(f"| {number}{' (today)' if number == 0 else ''} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def search_figure(trials: pd.DataFrame, importance: pd.DataFrame):
    """Per algorithm, above: every finished trial's score (pruned ones at their last score; today's is trial 0) and
    the best so far; below: which knobs mattered (PED-ANOVA importance), once the study has enough complete trials."""
    from ..images import plt

    columns = len(protocol.ALGORITHMS)
    high = 1.1 * max(trials["score"].max() if trials["score"].notna().any() else 0.0, 0.1)  # one scale for all four
    fig, axes = plt.subplots(2, columns, figsize=(3.8 * columns, 6.4), height_ratios=[1, 1.2], layout="constrained")
    for top, bottom, algo in zip(axes[0], axes[1], protocol.ALGORITHMS):
        rows = trials[trials["algo"] == algo].sort_values("trial")
        for state, style in (
            ("complete", {"color": colour(algo)}),
            ("pruned", {"facecolors": "none", "edgecolors": colour(algo)}),
            ("fail", {"marker": "x", "color": "black"}),
        ):
            part = rows[rows["state"] == state]
            top.scatter(part["trial"], part["score"].fillna(0.0), label=state, **style)
        best = rows["score"].where(rows["state"] == "complete").cummax().ffill()  # a pruned trial leaves it as it was
        top.step(rows["trial"], best, where="post", color=colour(algo), label="best so far")
        top.set_title(label(algo))
        top.set_xlim(-0.5, protocol.TRIALS - 0.5)
        top.set_ylim(0, high)
        top.set_xlabel("trial")
        knobs = importance[importance["algo"] == algo].sort_values("importance")
        bottom.barh(knobs["knob"], knobs["importance"], color=colour(algo))
        bottom.set_xlim(0, 1)
        bottom.set_xlabel("importance for the final score")
        bottom.tick_params(axis="y", labelsize=7)
        if knobs.empty:
            bottom.set_yticks([])
            text = f"fewer than {protocol.STARTUP_TRIALS}\ncomplete trials"
            bottom.text(0.5, 0.5, text, ha="center", va="center", transform=bottom.transAxes)
    axes[0][0].set_ylabel("score (pre-registered)")
    axes[0][-1].legend(fontsize=7, loc="lower right")
    return fig


def write_tuning(root: Path, tables_dir: Path, figures_dir: Path, runs_root: Path = RUNS_DIR) -> list[Path]:
    """The search as data: tuning_trials.csv, tuning_selected.csv, tuning_importance.csv, the held-out check's
    tuning_heldout.csv and tuning_gains.csv (from the held-out runs in ``runs_root``) and the search figure."""
    from ..images import save_figure

    trials = trials_table(root)
    selected = {algo: int(row["trial"]) for algo in protocol.ALGORITHMS if (row := selected_trial(trials, algo)) is not None}
    importance = importance_table(root)
    names = ("tuning_trials", "tuning_selected", "tuning_importance")
    frames = (trials, selected_table(trials), importance)
    paths = [tables_dir / f"{name}.csv" for name in names]
    for path, frame in zip(paths, frames):  # the knob values are the configurations that ran: written in full
        write_csv(path, frame, exact=tuple(c for c in frame.columns if c.startswith("knob_") or c in ("today", "selected")))
    paths += heldout.write_tables(runs_root, tables_dir, selected)
    figures_dir.mkdir(parents=True, exist_ok=True)
    return paths + save_figure(search_figure(trials, importance), figures_dir, "tuning_search")
