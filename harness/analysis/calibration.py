"""The calibration read from its store: this project's DDPG-Single against stable-baselines3's DDPG on panda-gym's
``PandaReachDense-v3`` in one common setting (:mod:`harness.calibration`), so that a reader can see whether the
baseline code the paper is judged with is sound. Read against SB3 on the same loop and seeds, not against a published
number (rl-baselines3-zoo publishes one run per setting and none in this one). Pure statistics over files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import calibration as plan
from ..cast import label
from ..images import save_figure
from ..store import load_meta, load_tables, write_csv, write_text
from .figures import convergence_figure
from .stats import bootstrap_ci, difference_ci, format_ci, permutation_p_value, welch_interval

MEASURES = (("success_rate", "final success", 100.0, "%"), ("final_distance_m", "final distance to the goal", 100.0, " cm"))
"""Per seed, from the final evaluation (the deterministic policy on the 20 fixed reset seeds)."""
COLUMNS = ["side", "measure", "n", "mean", "ci_low", "ci_high", "env_steps_per_s", "wall_steps_per_s"]
DIFFERENCE_COLUMNS = ["measure", "estimate", "ci_low", "ci_high", "p_permutation", "welch_low", "welch_high"]


def final_values(evals: pd.DataFrame, side: str, column: str) -> np.ndarray:
    """One side's final-evaluation ``column`` per seed, in seed order."""
    frame = evals[evals["algo"] == side]
    last = frame[frame["episode"] == frame.groupby("seed")["episode"].transform("max")]
    return last.sort_values("seed")[column].to_numpy(np.float64)


def calibration_tables(root: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per side and measure: seeds, mean and 95% bootstrap interval, and speed (env steps per second of env time and
    of wall time, medians over seeds, measured in the same runs); and our side minus SB3's per measure: the
    difference, its bootstrap interval, the permutation p-value and Welch's interval."""
    evals, meta = load_tables(root, plan.NAME, "evals"), load_meta(root, plan.NAME)
    rows, differences = [], []
    for column, words, _, _ in MEASURES:
        values = {side: final_values(evals, side, column) for side in plan.SIDES}
        for side, seeds in values.items():
            low, high = bootstrap_ci(seeds)
            runs = meta[meta["algo"] == side]
            env_rate = float((runs["env_steps"] / runs["env_time_s"]).median())
            wall_rate = float((runs["env_steps"] / runs["wall_time_s"]).median())
            rows.append(dict(zip(COLUMNS, (side, words, seeds.size, seeds.mean(), low, high, env_rate, wall_rate))))
        ours, theirs = values[plan.SIDES[0]], values[plan.SIDES[1]]
        gap = difference_ci(ours, theirs, relative=False)
        welch = welch_interval(ours, theirs)
        differences.append(
            {
                "measure": words,
                **gap,
                "p_permutation": permutation_p_value(ours, theirs),
                "welch_low": welch[0],
                "welch_high": welch[1],
            }
        )
    return pd.DataFrame(rows, columns=COLUMNS), pd.DataFrame(differences)[DIFFERENCE_COLUMNS]


NOTE = (
    "Calibration: this project's DDPG-Single and stable-baselines3's DDPG on panda-gym's {env} (the Dict observation "
    "flattened; every reset seeded from the seed and episode), {seeds} seeds each, {episodes:,} training episodes of at "
    "most 50 steps, in one setting both can express (`harness/calibration.py`: the same network, learning rate for "
    "actor and critic, tau, gamma, batch, warm-up and one update per step; clipping off, constant noise, uniform "
    "replay). Final evaluation: the deterministic policy on {evaluations} fixed reset seeds; mean over seeds [95% "
    "bootstrap interval]. Speed: env steps per second of env time and of wall time (training included), medians over "
    "seeds, measured in the same runs on the machine that ran them. Below: DDPG-Single minus SB3 DDPG, with the "
    "bootstrap interval, the two-sided permutation p-value and Welch's t interval."
)


SPEED_NOTE = (
    "Both sides' finals saturate, so they cannot tell a weak learner from a strong one. How fast each learns, from "
    "the same committed evaluation curves: env steps to the first evaluation at 90% success or more (a seed that "
    "never gets there is censored at its last evaluation, counted in `censored`), and the area under the success "
    "and the final distance curves (trapezoidal over episodes, as a mean over the curve). Below: DDPG-Single minus "
    "SB3 DDPG, as above."
)


def calibration_markdown(table: pd.DataFrame, differences: pd.DataFrame) -> str:
    """The two tables as Markdown under their note."""
    shown = table.assign(side=table["side"].map(label))
    note = NOTE.format(env=plan.ENV_ID, seeds=int(table["n"].max()), episodes=plan.EPISODES, evaluations=plan.EVAL_EPISODES)
    return (
        f"# Calibration on {plan.ENV_ID}\n\n{note}\n\n{shown.to_markdown(index=False, floatfmt='.4g')}\n\n"
        f"{differences.to_markdown(index=False, floatfmt='.4g')}\n"
    )


SPEED_MEASURES = (
    ("steps_to_90", "env steps to 90% evaluation success", 1.0, ""),
    ("success_auc", "area under the evaluation success curve", 100.0, "%"),
    ("distance_auc", "area under the final distance curve", 100.0, " cm"),
)
"""How fast each side learns, per seed, from its committed evaluation curve: beside the finals, which saturate."""
SPEED_COLUMNS = ["measure", "side", "n", "censored", "mean", "ci_low", "ci_high"]


def learning_speed(evals: pd.DataFrame, side: str) -> pd.DataFrame:
    """Per seed: the env steps at its first evaluation with success >= 0.9 (censored at its last evaluation's env
    steps where it never gets there, flagged), and the mean success and final distance over its evaluation curve
    (the area under each curve, trapezoidal in episodes, over the episodes it spans)."""
    rows = []
    for seed, frame in evals[evals["algo"] == side].sort_values("episode").groupby("seed", sort=True):
        x = frame["episode"].to_numpy(np.float64)
        reached = frame[frame["success_rate"] >= 0.9]
        span = x[-1] - x[0]
        rows.append(
            {
                "seed": seed,
                "steps_to_90": float((reached if len(reached) else frame)["env_steps"].iloc[0 if len(reached) else -1]),
                "censored": not len(reached),
                "success_auc": float(np.trapezoid(frame["success_rate"].to_numpy(np.float64), x) / span),
                "distance_auc": float(np.trapezoid(frame["final_distance_m"].to_numpy(np.float64), x) / span),
            }
        )
    return pd.DataFrame(rows)


def speed_tables(root: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per measure of :data:`SPEED_MEASURES` and side: seeds, censored seeds, mean and bootstrap interval; and our
    side minus SB3's, with the permutation p and Welch's interval."""
    evals = load_tables(root, plan.NAME, "evals")
    speed = {side: learning_speed(evals, side) for side in plan.SIDES}
    rows, differences = [], []
    for column, words, _, _ in SPEED_MEASURES:
        for side, frame in speed.items():
            low, high = bootstrap_ci(frame[column].to_numpy())
            censored = int(frame["censored"].sum()) if column == "steps_to_90" else 0
            rows.append(dict(zip(SPEED_COLUMNS, (words, side, len(frame), censored, frame[column].mean(), low, high))))
        ours, theirs = (speed[side][column].to_numpy() for side in plan.SIDES)
        welch = welch_interval(ours, theirs)
        differences.append(
            {"measure": words, **difference_ci(ours, theirs, relative=False), "p_permutation": permutation_p_value(ours, theirs)}
            | {"welch_low": welch[0], "welch_high": welch[1]}
        )
    return pd.DataFrame(rows, columns=SPEED_COLUMNS), pd.DataFrame(differences)[DIFFERENCE_COLUMNS]


def write_calibration(root: Path, tables_dir: Path, figures_dir: Path) -> list[Path]:
    """``calibration.csv``, ``calibration_differences.csv``, ``calibration.md`` and the learning-curve figure
    (evaluation success against env steps, both sides)."""
    table, differences = calibration_tables(root)
    speed, speed_differences = speed_tables(root)
    tables_dir.mkdir(parents=True, exist_ok=True)
    paths = [tables_dir / "calibration.csv", tables_dir / "calibration_differences.csv", tables_dir / "calibration.md"]
    paths.append(tables_dir / "calibration_speed.csv")
    write_csv(paths[0], table)
    write_csv(paths[1], differences)
    write_csv(paths[3], pd.concat([speed, speed_differences.assign(side="difference")], ignore_index=True))
    speed_text = SPEED_NOTE + "\n\n" + speed.assign(side=speed["side"].map(label)).to_markdown(index=False, floatfmt=".4g")
    speed_text += "\n\n" + speed_differences.to_markdown(index=False, floatfmt=".4g") + "\n"
    write_text(paths[2], calibration_markdown(table, differences) + "\n" + speed_text)
    evals = load_tables(root, plan.NAME, "evals")
    title = f"Calibration on {plan.ENV_ID}: evaluation success\nmean over seeds (n in legend), 95% bootstrap band"
    fig, _ = convergence_figure(evals, "success_rate", "evaluation success", 1.0, title, 1, x_axis="env_steps")
    figures_dir.mkdir(parents=True, exist_ok=True)
    return paths + save_figure(fig, figures_dir, "calibration_curves")


SENTENCE = (
    "On panda-gym's {env} ({seeds} seeds per side, one common setting, `python -m harness calibrate`), this project's "
    "DDPG-Single reached {ours_success} final success and {ours_distance} final distance to the goal, stable-baselines3's "
    "DDPG {sb3_success} and {sb3_distance} (DDPG-Single minus SB3: {gap_success} points, permutation p = {p_success:.2g}; "
    "{gap_distance} cm, p = {p_distance:.2g}); env steps per second of env time, DDPG-Single {ours_rate:.0f}, SB3 "
    "{sb3_rate:.0f} (wall time, training included: {ours_wall:.0f} and {sb3_wall:.0f}), measured in the same runs. "
    "Read against SB3 on the same loop and seeds, not against a published number. Both finals saturate; how fast "
    "each learns: {ours_to90} against {sb3_to90} env steps to 90% evaluation success (difference {gap_to90}, p = "
    "{p_to90:.2g}), area under the success curve {ours_auc} against {sb3_auc} (p = {p_auc:.2g})."
)
PENDING = "The calibration on panda-gym's {env} has not run yet (`python -m harness calibrate`)."


def calibration_section(tables_dir: Path) -> str:
    """The calibration in one paragraph, from its committed tables (or that it has not run)."""
    if not (tables_dir / "calibration.csv").exists():
        return PENDING.format(env=plan.ENV_ID) + "\n"
    table = pd.read_csv(tables_dir / "calibration.csv").set_index(["side", "measure"])
    gaps = pd.read_csv(tables_dir / "calibration_differences.csv").set_index("measure")
    (_, success, scale, unit), (_, distance, _, dunit) = MEASURES
    values = {}
    for prefix, side in zip(("ours", "sb3"), plan.SIDES):
        for key, measure, u in (("success", success, unit), ("distance", distance, dunit)):
            r = table.loc[(side, measure)]
            values[f"{prefix}_{key}"] = format_ci(r["mean"], r["ci_low"], r["ci_high"], scale, ".3g", u)
        values[f"{prefix}_rate"] = table.loc[(side, success), "env_steps_per_s"]
        values[f"{prefix}_wall"] = table.loc[(side, success), "wall_steps_per_s"]
    for key, measure in (("success", success), ("distance", distance)):
        g = gaps.loc[measure]
        values[f"gap_{key}"] = format_ci(g["estimate"], g["ci_low"], g["ci_high"], 100, "+.3g")
        values[f"p_{key}"] = g["p_permutation"]
    speed = pd.read_csv(tables_dir / "calibration_speed.csv").set_index(["measure", "side"])
    (_, to90, _, _), (_, auc, _, _) = SPEED_MEASURES[:2]
    for prefix, side in zip(("ours", "sb3"), plan.SIDES):
        r = speed.loc[(to90, side)]
        values[f"{prefix}_to90"] = format_ci(r["mean"], r["ci_low"], r["ci_high"], 1, ".3g")
        r = speed.loc[(auc, side)]
        values[f"{prefix}_auc"] = format_ci(r["mean"], r["ci_low"], r["ci_high"], 100, ".3g", "%")
    for key, measure, scale in (("to90", to90, 1), ("auc", auc, 100)):
        g = speed.loc[(measure, "difference")]
        values[f"gap_{key}"] = format_ci(g["estimate"], g["ci_low"], g["ci_high"], scale, "+.3g")
        values[f"p_{key}"] = g["p_permutation"]
    return SENTENCE.format(env=plan.ENV_ID, seeds=int(table["n"].max()), **values) + "\n"
