"""The paper's figures, regenerated headless (Agg): convergence curves (figures 5-9) and the scene (figures 3-4).

Plotting functions return ``(fig, ax)`` and never choose paths; :func:`write_figures` does.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .aggregate import label, smoothing_window  # noqa: E402
from .config import load_run_config  # noqa: E402
from .stats import mean_and_band, smooth  # noqa: E402
from .store import RESULTS_DIR, load_tables  # noqa: E402
from .tolerance import thresholds_of  # noqa: E402
from .trial import RANDOM, REFERENCES, SCRIPTED  # noqa: E402

# One colour per algorithm, everywhere (the Okabe-Ito palette reads in colour-blind vision too).
COLORS = {
    "ddpg": "#E69F00", "ddpg_single": "#56B4E9", "maddpg": "#009E73", "cd_maddpg": "#D55E00",
    "maddpg_td_per": "#CC79A7", "ddpg_single_cd_per": "#0072B2", SCRIPTED: "#000000", RANDOM: "#999999",
}
# (file stem, column, y label, scale, paper figure)
CONVERGENCE = (
    ("fig5_success_rate", "success", "success rate", 1.0, 5),
    ("fig6_reward", "return", "episode return", 1.0, 6),
    ("fig7_min_distance", "min_horizontal_distance_m", "minimum horizontal distance (cm)", 100.0, 7),
    ("fig8_angular_error", "final_angle_deg", "final angular error (deg)", 1.0, 8),
    ("fig9_height", "final_height_m", "final height above the target (cm)", 100.0, 9),
)


def convergence_figure(episodes: pd.DataFrame, column: str, ylabel: str, scale: float, title: str, window: int):
    """Mean over seeds of the smoothed per-episode ``column`` against episodes, with a 95% bootstrap band."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
    for algo, frame in episodes.groupby("algo", sort=True):
        if algo in REFERENCES:
            continue
        pivot = frame.pivot_table(index="seed", columns="episode", values=column).dropna(axis=1)
        curves = smooth(pivot.to_numpy(np.float64) * scale, window)
        middle, low, high = mean_and_band(curves)
        x = pivot.columns.to_numpy()
        color = COLORS.get(algo)
        ax.plot(x, middle, color=color, label=f"{label(algo)} (n={len(pivot)})", linewidth=1.5)
        ax.fill_between(x, low, high, color=color, alpha=0.2, linewidth=0)
    ax.set_xlabel("training episode")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig, ax


TOLERANCE_AXES = {  # criterion of harness.tolerance.GRID -> (x label, scale to display units)
    "horizontal_m": ("horizontal threshold (cm)", 100.0),
    "height_max_m": ("upper height threshold (cm)", 100.0),
    "angle_deg": ("angle threshold (deg)", 1.0),
}


def tolerance_figure(table: pd.DataFrame, defaults: dict[str, float], title: str):
    """Final-policy success rate against each success threshold (the others at the profile's values), mean over seeds, 95% band."""
    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.6), layout="constrained", sharey=True)
    for ax, (criterion, (xlabel, scale)) in zip(axes, TOLERANCE_AXES.items()):
        rows = table[table.criterion == criterion]
        for algo, frame in rows.groupby("algo", sort=True):
            pivot = frame.pivot_table(index="seed", columns="threshold", values="success_rate")
            middle, low, high = mean_and_band(pivot.to_numpy(np.float64))
            x = pivot.columns.to_numpy() * scale
            ax.plot(x, middle, marker="o", markersize=3, color=COLORS.get(algo), label=f"{label(algo)} (n={len(pivot)})")
            ax.fill_between(x, low, high, color=COLORS.get(algo), alpha=0.2, linewidth=0)
        ax.axvline(defaults[criterion] * scale, color="k", linestyle=":", linewidth=1)
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("final-policy success rate")
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig, axes


def scene_figure(image: np.ndarray, title: str):
    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    ax.imshow(image)
    ax.set_axis_off()
    ax.set_title(title, fontsize=10)
    return fig, ax


def scene_images(width: int = 960, height: int = 720, target_xy: tuple[float, float] = (0.55, 0.35)) -> dict[str, np.ndarray]:
    """PyBullet off-screen renders of the arm reaching the pink target (scripted IK), front and top."""
    from envs import EnvConfig, ScriptedIKPolicy, UR5SuctionEnv

    env = UR5SuctionEnv(EnvConfig(render_width=width, render_height=height))
    policy = ScriptedIKPolicy(env.config)
    obs, _ = env.reset(seed=0, options={"target_xy": target_xy})
    for _ in range(env.config.max_episode_steps):
        obs, _, terminated, truncated, _ = env.step(policy.act(obs))
        if terminated or truncated:
            break
    images = {"front": env.render_camera("front"), "top": env.render_camera("top")}
    env.close()
    return images


def _save(fig, out_dir: Path, stem: str) -> list[Path]:
    paths = [out_dir / f"{stem}.png", out_dir / f"{stem}.pdf"]
    for path in paths:
        fig.savefig(path, dpi=150, metadata={"CreationDate": None} if path.suffix == ".pdf" else None)
    plt.close(fig)
    return paths


def write_figures(root: Path, profile: str, out_dir: Path, tables_dir: Path = RESULTS_DIR / "tables") -> list[Path]:
    """Writes figures 3-9 for a profile as PNG and PDF, and the tolerance figure when its table exists; returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    episodes = load_tables(root, profile, "episodes")
    budget = int(episodes["episode"].max())
    window = smoothing_window(budget)
    paths = []
    for stem, column, ylabel, scale, number in CONVERGENCE:
        title = f"Fig. {number}, profile {profile}: mean over seeds (n in legend)\n95% bootstrap band, {window}-episode trailing mean"
        fig, _ = convergence_figure(episodes, column, ylabel, scale, title, window)
        paths += _save(fig, out_dir, f"{profile}_{stem}")
    tolerance_csv = tables_dir / f"{profile}_tolerance.csv"
    if tolerance_csv.exists():
        defaults = thresholds_of(load_run_config(profile).env)
        title = (f"Success tolerance, profile {profile}: final policies on the evaluation targets, one threshold varied "
                 "(dotted: the profile's value)\nmean over seeds, 95% bootstrap band")
        fig, _ = tolerance_figure(pd.read_csv(tolerance_csv), defaults, title)
        paths += _save(fig, out_dir, f"{profile}_tolerance")
    images = scene_images()
    for view, number in (("front", 3), ("top", 4)):
        fig, _ = scene_figure(images[view], f"Fig. {number}: UR5, suction cup and pink target, {view} view\n(scripted IK pose; PyBullet TinyRenderer, off-screen)")
        paths += _save(fig, out_dir, f"fig{number}_scene_{view}")
    return paths
