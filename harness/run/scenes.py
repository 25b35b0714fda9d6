"""The scene figures (the paper's figures 3-4): PyBullet off-screen renders of the arm reaching the pink target."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from envs import EnvConfig, ScriptedIKPolicy, UR5SuctionEnv
from envs.rollout import run_episode

from ..images import plt, save_figure


def scene_images(width: int = 960, height: int = 720, target_xy: tuple[float, float] = (0.55, 0.35)) -> dict[str, np.ndarray]:
    """Front and top renders of the scripted IK policy's final pose on one target."""
    env = UR5SuctionEnv(EnvConfig(render_width=width, render_height=height))
    policy = ScriptedIKPolicy(env.config)
    run_episode(env, policy.act, {"seed": 0, "options": {"target_xy": target_xy}})
    images = {"front": env.render_camera("front"), "top": env.render_camera("top")}
    env.close()
    return images


def scene_figure(image: np.ndarray, title: str):
    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    ax.imshow(image)
    ax.set_axis_off()
    ax.set_title(title, fontsize=10)
    return fig, ax


def write_scene_figures(out_dir: Path) -> list[Path]:
    """``fig3_scene_front`` and ``fig4_scene_top``, PNG and PDF."""
    out_dir.mkdir(parents=True, exist_ok=True)
    images = scene_images()
    paths = []
    for view, number in (("front", 3), ("top", 4)):
        title = (
            f"Fig. {number}: UR5, suction cup and pink target, {view} view\n(scripted IK pose; PyBullet TinyRenderer, off-screen)"
        )
        fig, _ = scene_figure(images[view], title)
        paths += save_figure(fig, out_dir, f"fig{number}_scene_{view}")
    return paths
