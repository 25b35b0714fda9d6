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


def calibration_markdown(table: pd.DataFrame, differences: pd.DataFrame) -> str:
    """The two tables as Markdown under their note."""
    shown = table.assign(side=table["side"].map(label))
    note = NOTE.format(env=plan.ENV_ID, seeds=int(table["n"].max()), episodes=plan.EPISODES, evaluations=plan.EVAL_EPISODES)
    return (
        f"# Calibration on {plan.ENV_ID}\n\n{note}\n\n{shown.to_markdown(index=False, floatfmt='.4g')}\n\n"
        f"{differences.to_markdown(index=False, floatfmt='.4g')}\n"
    )


def write_calibration(root: Path, tables_dir: Path, figures_dir: Path) -> list[Path]:
    """``calibration.csv``, ``calibration_differences.csv``, ``calibration.md`` and the learning-curve figure
    (evaluation success against env steps, both sides)."""
    table, differences = calibration_tables(root)
    tables_dir.mkdir(parents=True, exist_ok=True)
    paths = [tables_dir / "calibration.csv", tables_dir / "calibration_differences.csv", tables_dir / "calibration.md"]
    write_csv(paths[0], table)
    write_csv(paths[1], differences)
    write_text(paths[2], calibration_markdown(table, differences))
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
    "Read against SB3 on the same loop and seeds, not against a published number."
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
    return SENTENCE.format(env=plan.ENV_ID, seeds=int(table["n"].max()), **values) + "\n"
