"""The tuning study read from its committed files: the score of a trial, the pre-registration text, and the search.

Files, per algorithm, under ``results/tuning/<algo>/``: ``journal.log`` (Optuna's journal: every trial's knob values,
intermediate and final scores, state) and ``trial_NNN.csv`` (every evaluation of every tuning seed of trial NNN),
from which a test recomputes each score the journal holds. Pure statistics over files: no torch, no simulator.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import protocol
from ..cast import label
from ..store import load_meta, profile_config

TUNING_ROOT = Path(__file__).resolve().parents[2] / "results" / "tuning"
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
    steps = protocol.EPISODES * profile_config(runs_root, measured)["env"]["max_episode_steps"]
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
