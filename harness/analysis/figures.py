"""The paper's data figures, regenerated headless (Agg) from the store: convergence curves (figures 5-9) and the
success tolerance. The scene renders (figures 3-4) need the simulator and live in :mod:`harness.run.scenes`.

Plotting functions return ``(fig, ax)`` and never choose paths; :func:`write_figures` does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..cast import REFERENCES, colour, label
from ..finals import smoothing_window
from ..images import plt, save_figure
from ..store import TABLES_DIR
from ..thresholds import thresholds_of
from . import paper
from .results import Results
from .stats import mean_and_band, smooth

X_AXES = {"episode": "training episode", "env_steps": "env steps"}
ENV_STEP_POINTS = 200  # the common grid seeds' curves are interpolated on when plotted against env steps


def convergence_figure(
    episodes: pd.DataFrame,
    column: str,
    ylabel: str,
    scale: float,
    title: str,
    window: int,
    paper_value: float | None = None,
    x_axis: str = "episode",
    levels: tuple[tuple[float, str], ...] = (),
    note: str | None = None,
):
    """Mean over seeds of the smoothed per-episode ``column`` against episodes (or, with ``x_axis="env_steps"``,
    against env steps: each seed's curve interpolated on a common grid, since seeds' episodes differ in length), with
    a 95% bootstrap band, from the first full smoothing window on (before it a trailing mean of a few episodes
    spikes). The references run as trials (random, scripted IK) are level lines at their mean, ``paper_value``
    (already scaled) is the paper's own, ``levels`` are further (value, legend) lines (the success thresholds) and
    ``note`` is written across the plot (nothing succeeds); success rates keep the axis [0, 1]. The legend sits
    outside the data."""
    if x_axis not in X_AXES:
        raise ValueError(f"x_axis must be one of {', '.join(X_AXES)}, got {x_axis!r}")
    fig, ax = plt.subplots(figsize=(7.6, 4.0), layout="constrained")
    for algo, frame in episodes.groupby("algo", sort=True):
        pivot = frame.pivot_table(index="seed", columns="episode", values=column).dropna(axis=1)
        if algo in REFERENCES:
            level = float(pivot.to_numpy(np.float64).mean() * scale)
            ax.axhline(level, color=colour(algo), linestyle="--", linewidth=1, label=f"{label(algo)} (n={len(pivot)}, mean)")
            continue
        x, curves = _smoothed(pivot, scale, window)
        if x_axis == "env_steps":
            start = pivot.shape[1] - x.size
            steps = frame.pivot_table(index="seed", columns="episode", values="env_steps")[pivot.columns].to_numpy()[:, start:]
            x = np.linspace(steps[:, 0].max(), steps[:, -1].min(), ENV_STEP_POINTS)
            curves = np.stack([np.interp(x, s, c) for s, c in zip(steps, curves)])
        middle, low, high = mean_and_band(curves)
        color = colour(algo)
        ax.plot(x, middle, color=color, label=f"{label(algo)} (n={len(pivot)})", linewidth=1.5)
        ax.fill_between(x, low, high, color=color, alpha=0.2, linewidth=0)
    if paper_value is not None:
        ax.axhline(paper_value, color="#D55E00", linestyle=":", linewidth=1.5, label="paper: CD-MADDPG")
    for value, legend in levels:
        ax.axhline(value, color="k", linestyle="-.", linewidth=0.8, label=legend)
    if note is not None:
        ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center", fontsize=10, color="#444444")
    if column in SUCCESS_COLUMNS:
        ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(X_AXES[x_axis])
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig, ax


def _smoothed(pivot: pd.DataFrame, scale: float, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Episodes and the trailing-mean curves ``[n_seeds, n_points]`` of a seed x episode pivot, from the first full
    window on (before it a trailing mean of a few episodes spikes)."""
    start = min(window, pivot.shape[1]) - 1
    return pivot.columns.to_numpy()[start:], smooth(pivot.to_numpy(np.float64) * scale, window)[:, start:]


def default_tuned_figure(default: pd.DataFrame, tuned: pd.DataFrame, column: str, ylabel: str, window: int, title: str):
    """One panel per learner: the mean over seeds of its smoothed training ``column`` under the default and the tuned
    configuration, each with a 95% bootstrap band (the episodes tables of the two runs, learners in ``algo``)."""
    algos = [a for a in sorted(set(tuned["algo"])) if a not in REFERENCES and a in set(default["algo"])]
    fig, axes = plt.subplots(1, len(algos), figsize=(3.2 * len(algos), 3.4), layout="constrained", sharey=True, squeeze=False)
    for ax, algo in zip(axes[0], algos):
        for episodes, style, name in ((default, ":", "default"), (tuned, "-", "tuned")):
            pivot = episodes[episodes["algo"] == algo].pivot_table(index="seed", columns="episode", values=column)
            x, curves = _smoothed(pivot.dropna(axis=1), 1.0, window)
            middle, low, high = mean_and_band(curves)
            ax.plot(x, middle, color=colour(algo), linestyle=style, linewidth=1.5, label=f"{name} (n={len(pivot)})")
            ax.fill_between(x, low, high, color=colour(algo), alpha=0.15, linewidth=0)
        ax.set_title(label(algo), fontsize=9)
        ax.set_xlabel("training episode")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    axes[0, 0].set_ylabel(ylabel)
    if column == "success":
        axes[0, 0].set_ylim(-0.02, 1.02)
    fig.suptitle(title, fontsize=10)
    return fig, axes


TOLERANCE_AXES = {  # criterion of harness.run.tolerance.GRID -> (x label, scale to display units)
    "horizontal_m": ("horizontal threshold (cm)", 100.0),
    "height_max_m": ("upper height threshold (cm)", 100.0),
    "angle_deg": ("angle threshold (deg)", 1.0),
}


def tolerance_figure(table: pd.DataFrame, defaults: dict[str, float], title: str):
    """Final-policy success rate against each success threshold (the others at the profile's values), mean over
    seeds, 95% band."""
    fig, axes = plt.subplots(1, 3, figsize=(12.5, 3.6), layout="constrained", sharey=True)
    for ax, (criterion, (xlabel, scale)) in zip(axes, TOLERANCE_AXES.items()):
        rows = table[table.criterion == criterion]
        for algo, frame in rows.groupby("algo", sort=True):
            pivot = frame.pivot_table(index="seed", columns="threshold", values="success_rate")
            middle, low, high = mean_and_band(pivot.to_numpy(np.float64))
            x = pivot.columns.to_numpy() * scale
            ax.plot(x, middle, marker="o", markersize=3, color=colour(algo), label=f"{label(algo)} (n={len(pivot)})")
            ax.fill_between(x, low, high, color=colour(algo), alpha=0.2, linewidth=0)
        ax.axvline(defaults[criterion] * scale, color="k", linestyle=":", linewidth=1)
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("final-policy success rate")
    axes[0].set_ylim(-0.02, 1.02)
    axes[-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(title, fontsize=10)
    return fig, axes


DIAGNOSTIC_PANELS = (  # (column, y label, log scale)
    ("critic_loss", "critic loss (per agent)", True),
    ("q_mean", "mean Q of the batch", False),
    ("critic_grad_norm", "critic gradient norm before clipping", True),
    ("critic_clipped", "share of critic updates clipped", False),
)


def diagnostics_figure(diagnostics: pd.DataFrame, clip_norm: float | None, title: str):
    """Per algorithm, the mean over seeds of each evaluation interval's training diagnostics, at the interval's end."""
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 6.4), layout="constrained", sharex=True)
    for ax, (column, ylabel, log) in zip(axes.flat, DIAGNOSTIC_PANELS):
        for algo, frame in diagnostics.groupby("algo", sort=True):
            if column not in frame or frame[column].isna().all():
                continue
            curve = frame.groupby("episode")[column].mean()
            ax.plot(curve.index, curve.to_numpy(), color=colour(algo), label=f"{label(algo)} (n={frame['seed'].nunique()})")
        if column == "critic_grad_norm" and clip_norm:
            ax.axhline(clip_norm, color="k", linestyle=":", linewidth=1, label=f"clip norm {clip_norm:g}")
            ax.legend(fontsize=7)
        ax.set_yscale("log" if log else "linear")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("training episode")
    if axes[0, 0].get_legend_handles_labels()[0]:  # an outside learner may report none of these diagnostics
        axes[0, 0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig, axes


# The paper's own values of what a convergence figure plots (figures 5 and 7), drawn as reference lines on the
# paper's task only (on another one, smoke's eased task say, they would compare unlike with unlike).
PAPER_VALUES = {"success": paper.SUCCESS_RATE, "min_horizontal_distance_m": paper.MIN_DISTANCE_M}
SUCCESS_COLUMNS = ("success", "success_rate")
SUCCESS_LINES = {  # column plotted -> the EnvConfig fields of its success thresholds, and their words
    "min_horizontal_distance_m": (("success_horizontal_m", "success: final distance <= {:g}{}"),),
    "final_angle_deg": (("success_angle_deg", "success: angle <= {:g}{}"),),
    "final_height_m": (
        ("success_height_min_m", "success: height >= {:g}{}"),
        ("success_height_max_m", "success: height <= {:g}{}"),
    ),
}
TRAINING_SUCCESS = "training success (exploring episodes)"
NOTHING_TRAINING = "no learner succeeds in any training episode by episode {:,}"
NOTHING_EVALUATED = "no learner's policy succeeds on any evaluation target by episode {:,}"
EVALUATION = paper.PaperFigure(
    5, "", "success_rate", "fig5_evaluation_success", "final-policy evaluation success", 1.0, 100.0, "%"
)
"""Beside figure 5 (training success, a trailing mean of exploring episodes): the deterministic policy's success on
the fixed evaluation targets at each evaluation, whose last point is the headline "final success"."""


def write_figures(root: Path, profile: str, out_dir: Path, tables_dir: Path = TABLES_DIR, x_axis: str = "episode") -> list[Path]:
    """Writes figures 5-9 for a profile as PNG and PDF, the training diagnostics when its trials recorded them, and the
    tolerance figure when its table exists; returns the paths. With ``x_axis="env_steps"`` figures 5-9 are drawn
    against env steps instead, as ``<profile>_<figure>_env_steps``."""
    return draw_figures(Results.open(root, profile), out_dir, tables_dir, x_axis)


def draw_figures(results: Results, out_dir: Path, tables_dir: Path = TABLES_DIR, x_axis: str = "episode") -> list[Path]:
    """:func:`write_figures` for any set of results (a profile, or arms joined from several runs), named
    ``<results.name>_*``. Where the arms' clip norms differ, the diagnostics draw none."""
    out_dir.mkdir(parents=True, exist_ok=True)
    profile, episodes = results.name, results.episodes
    window = smoothing_window(results.budget)
    paths = []
    task = paper.common_task(config.env for config in results.configs.values())
    on_papers_task = not paper.task_differences(task)
    nothing = {  # a success figure with no success in it says so, lest a flat zero line read as a broken plot
        column: None if (frame.loc[~frame["algo"].isin(REFERENCES), column] > 0).any() else words.format(results.budget)
        for column, frame, words in (("success", episodes, NOTHING_TRAINING), ("success_rate", results.evals, NOTHING_EVALUATED))
    }
    for figure in (*paper.FIGURES, EVALUATION):
        evaluations = figure is EVALUATION
        if evaluations and x_axis != "episode":
            continue
        smoothing = f"{window}-episode trailing mean" if not evaluations else "each evaluation, no smoothing"
        title = f"Fig. {figure.number}, profile {profile}: mean over seeds (n in legend)\n95% bootstrap band, {smoothing}"
        claimed = PAPER_VALUES.get("success" if evaluations else figure.column) if on_papers_task else None
        levels = tuple(
            (getattr(task, field) * figure.plot_scale, words.format(getattr(task, field) * figure.plot_scale, figure.unit))
            for field, words in SUCCESS_LINES.get(figure.column, ())
        )
        note = nothing.get(figure.column)
        ylabel = TRAINING_SUCCESS if figure.column == "success" else figure.ylabel
        fig, _ = convergence_figure(
            results.evals if evaluations else episodes,
            figure.column,
            ylabel,
            figure.plot_scale,
            title,
            1 if evaluations else window,
            None if claimed is None else claimed * figure.plot_scale,
            x_axis,
            levels,
            note,
        )
        paths += save_figure(fig, out_dir, f"{profile}_{figure.stem}" + ("" if x_axis == "episode" else f"_{x_axis}"))
    diagnostics = results.table("diagnostics")
    if len(diagnostics):
        clips = {config.learner.grad_clip_norm for config in results.configs.values()}
        clip = clips.pop() if len(clips) == 1 else None
        title = f"Training diagnostics, profile {profile}: mean over seeds of each evaluation interval's update means"
        fig, _ = diagnostics_figure(diagnostics, clip, title)
        paths += save_figure(fig, out_dir, f"{profile}_diagnostics")
    tolerance_csv = tables_dir / f"{profile}_tolerance.csv"
    if tolerance_csv.exists():
        defaults = thresholds_of(results.config().env)
        title = (
            f"Success tolerance, profile {profile}: final policies on the evaluation targets, one threshold varied "
            "(dotted: the profile's value)\nmean over seeds, 95% bootstrap band"
        )
        fig, _ = tolerance_figure(pd.read_csv(tolerance_csv), defaults, title)
        paths += save_figure(fig, out_dir, f"{profile}_tolerance")
    return paths
