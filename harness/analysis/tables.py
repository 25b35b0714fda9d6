"""Tables from the results store: final values with intervals, episodes to 80% success, the headline comparison,
run time, and (from :mod:`.claims` and :mod:`.studies`) the claims and ablations.

Reads only files; writes ``<out>/<profile>_{final,to80,headline,runtime,claims,ablations}.{csv,md}``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..cast import REFERENCES, label
from ..finals import smoothing_window
from ..store import publish_set, write_csv, write_text
from .claims import claims_markdown, claims_table
from .comparisons import ABLATIONS, HEADLINE, evaluate
from .results import Results
from .stats import first_crossing, smooth, summarize
from .studies import ablation_markdown, ablation_table

SUCCESS_THRESHOLD = 0.8


def final_table(finals: pd.DataFrame) -> pd.DataFrame:
    """Mean, std, IQM and 95% bootstrap interval over seeds for each algorithm, source and metric."""
    rows = []
    for (algo, source, metric), group in finals.groupby(["algo", "source", "metric"], sort=True):
        rows.append({"algo": algo, "source": source, "metric": metric, **summarize(group["value"].to_numpy())})
    return pd.DataFrame(rows)


def episodes_to_threshold(episodes: pd.DataFrame, threshold: float = SUCCESS_THRESHOLD) -> pd.DataFrame:
    """Per algorithm: how many seeds' smoothed training success reached the threshold, and after how many episodes."""
    rows = []
    for algo, frame in episodes.groupby("algo", sort=True):
        crossings = []
        for _, seed_frame in frame.groupby("seed", sort=True):
            seed_frame = seed_frame.sort_values("episode")
            curve = smooth(seed_frame["success"].to_numpy(float), smoothing_window(len(seed_frame)))
            crossings.append(first_crossing(seed_frame["episode"].to_numpy(), curve, threshold))
        crossings = np.array(crossings)
        reached = crossings[~np.isnan(crossings)]
        rows.append(
            {
                "algo": algo,
                "n_seeds": len(crossings),
                "n_reached": len(reached),
                "median_episodes": float(np.median(reached)) if reached.size else np.nan,
                "min_episodes": float(reached.min()) if reached.size else np.nan,
                "max_episodes": float(reached.max()) if reached.size else np.nan,
                "window": smoothing_window(int(frame.groupby("seed").size().max())),
            }
        )
    return pd.DataFrame(rows)


HEADLINE_COLUMNS = [
    "source",
    "metric",
    "cd_maddpg_mean",
    "ddpg_single_mean",
    "n_cd_maddpg",
    "n_ddpg_single",
    "improvement_abs",
    "abs_ci_low",
    "abs_ci_high",
    "improvement_rel",
    "rel_ci_low",
    "rel_ci_high",
    "paper_improvement",
]


def headline_table(comparisons: pd.DataFrame) -> pd.DataFrame:
    """The paper's two comparisons (:data:`comparisons.HEADLINE` rows of the evaluated table) as improvements of
    CD-MADDPG over DDPG-Single (positive = better), absolute and relative side by side."""
    rows = comparisons[comparisons["id"].str.startswith("headline:")]
    out = []
    for (source, metric), pair in rows.groupby(["source", "metric"], sort=False):
        absolute, relative = (pair[pair["relative"] == form].iloc[0] for form in (False, True))
        out.append(
            [source, metric, absolute["arm_mean"], absolute["against_mean"], absolute["n"], absolute["n_against"]]
            + [absolute["estimate"], absolute["ci_low"], absolute["ci_high"]]
            + [relative["estimate"], relative["ci_low"], relative["ci_high"], absolute["paper"]]
        )
    return pd.DataFrame(out, columns=HEADLINE_COLUMNS)


def runtime_table(meta: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm: trials, median and total wall time, env steps, and the share of time in updates and in the env."""
    rows = []
    for algo, group in meta.groupby("algo", sort=True):
        rows.append(
            {
                "algo": algo,
                "trials": len(group),
                "median_trial_wall_s": float(group["wall_time_s"].median()),
                "total_wall_s": float(group["wall_time_s"].sum()),
                "median_env_steps": float(group["env_steps"].median()),
                "median_steps_per_s": float((group["env_steps"] / group["wall_time_s"]).median()),
                "median_update_share": float((group["update_time_s"] / group["wall_time_s"]).median()),
                "median_env_share": float((group["env_time_s"] / group["wall_time_s"]).median()),
                "cpu": " + ".join(sorted(group["cpu"].unique())),  # trials of one algorithm may have run on several CPU kinds
                "torch_threads": int(group["torch_threads"].iloc[0]),
            }
        )
    return pd.DataFrame(rows)


def _markdown(frame: pd.DataFrame, title: str, note: str) -> str:
    shown = frame.copy()
    if "algo" in shown:
        shown["algo"] = shown["algo"].map(label)
    return f"# {title}\n\n{note}\n\n{shown.to_markdown(index=False, floatfmt='.4g')}\n"


def write_tables(root: Path, profile: str, out_dir: Path) -> list[Path]:
    """Writes the profile's tables as CSV and Markdown; returns the paths."""
    return write_result_tables(Results.open(root, profile), out_dir)  # the references, when run, are ceiling and floor


def write_result_tables(results: Results, out_dir: Path) -> list[Path]:
    """Writes the tables of any set of results (a profile, or arms joined from several runs) as
    ``<out>/<results.name>_*.{csv,md}``; returns the paths."""
    profile = results.name
    comparisons = evaluate(results, HEADLINE + ABLATIONS)
    episodes = results.episodes
    learners = episodes[~episodes.algo.isin(REFERENCES)]
    seeds = episodes.groupby("algo")["seed"].nunique().to_dict()
    seed_note = ", ".join(f"{label(a)} {n}" for a, n in seeds.items())
    tables = {
        "final": (
            final_table(results.finals),
            "Final values over seeds",
            f"Profile `{profile}`; seeds per algorithm: {seed_note}. `train_last_10pct`: mean over the last 10% of training "
            "episodes; `final_eval`: the last evaluation of the deterministic policy on the fixed targets; `eval_last_10pct`: "
            "the mean of the last 10% of those evaluations (at least one). Interval: 95% "
            "percentile bootstrap of the mean over seeds. Distances and heights in metres, angles in degrees.",
        ),
        "to80": (
            episodes_to_threshold(learners),
            "Episodes to 80% training success",
            f"Profile `{profile}`. Trailing-mean smoothed training success (window in the table); seeds that never reach 80% "
            "are counted in n_seeds but not in the episode statistics.",
        ),
        "headline": (
            headline_table(comparisons),
            "CD-MADDPG against DDPG-Single (the paper's headline)",
            f"Profile `{profile}`. Improvement = CD-MADDPG better by (positive): success rate in points (abs) or relative to "
            "DDPG-Single; minimum distance reduction in metres (abs) or relative. The paper reports +19% success and +44% "
            "distance accuracy without saying which definition; both are given, with 95% bootstrap intervals.",
        ),
        "runtime": (
            runtime_table(results.meta),
            "Run time",
            f"Profile `{profile}`. Wall time of each trial (one process, one torch thread); with `--jobs 2` two trials run "
            "at once. Shares of the trial's wall time: inside the learner's update calls (gradient steps; in the `quick_dense` "
            "trials and two `quick` ones, the oldest, its store calls too) and inside env.step; steps per second: training env "
            "steps over wall time.",
        ),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (frame, title, note) in tables.items():
        csv_path, md_path = out_dir / f"{profile}_{name}.csv", out_dir / f"{profile}_{name}.md"
        write_csv(csv_path, frame)
        write_text(md_path, _markdown(frame, title, note))
        paths += [csv_path, md_path]
    # Claims and ablations have their own Markdown layout (.claims, .studies).
    studies = {"claims": (claims_table(results), claims_markdown, "The paper's claims")}
    ablations = ablation_table(comparisons)
    if len(ablations):
        studies["ablations"] = (ablations, ablation_markdown, "Ablations: decoupling and curiosity-driven replay")
    for name, (frame, markdown, title) in studies.items():
        csv_path, md_path = out_dir / f"{profile}_{name}.csv", out_dir / f"{profile}_{name}.md"
        write_csv(csv_path, frame)
        write_text(md_path, f"# {title}\n\n{markdown(frame, profile)}")
        paths += [csv_path, md_path]
    return paths + [publish_set(out_dir, profile, paths)]
