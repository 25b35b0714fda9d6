"""Watch a stored policy: a trial's final policy (``policy.pt``, loaded as weights only) rolled out on the profile's
first evaluation targets and rendered off-screen (PyBullet TinyRenderer) into a GIF or MP4 with imageio."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from envs import UR5SuctionEnv

from ..cast import REFERENCES, label
from ..config import RunConfig
from ..finals import median_seed, per_seed_final
from ..store import StoreError, atomic_write, completed_trials, load_tables, trial_dir, verify_trial, write_csv
from .agents import build_agent, stored_agent
from .rollout import evaluation_targets, run_episode

HOLD_FRAMES = 5  # the last frame of each episode is shown this many times, so episodes are told apart


def final_policy(run_dir: Path, env: UR5SuctionEnv, trusted: tuple[str, ...] = ()) -> tuple[Any, bool, dict[str, Any]]:
    """The agent of a complete trial with its final policy loaded, whether it takes per-joint observations, and the
    trial's meta.json: the trial is verified against its manifest first, its learner built only as
    :func:`~harness.run.agents.stored_agent` allows (``trusted``: outside learners the user named), ``policy.pt``
    loaded as weights only."""
    meta = verify_trial(run_dir)
    if meta["status"] != "complete":
        raise StoreError(f"{run_dir}: a {meta['status']} trial has no final policy to roll out")
    config = RunConfig.from_dict(meta["config"])
    agent, multi_agent = build_agent(stored_agent(meta, trusted), env, config, int(meta["seed"]))
    try:
        state = torch.load(Path(run_dir) / "policy.pt", weights_only=True)  # weights only: no pickle runs code
    except Exception as error:  # noqa: BLE001 - whatever a crafted file raises, it is one line naming the file
        raise StoreError(f"{Path(run_dir) / 'policy.pt'}: not a policy's weights ({type(error).__name__})") from None
    agent.load_policy_state_dict(state)
    return agent, multi_agent, meta


def replay_frames(
    run_dir: Path,
    targets: int = 3,
    width: int = 320,
    height: int = 240,
    camera: str = "front",
    trusted: tuple[str, ...] = (),
) -> tuple[list[np.ndarray], list[dict[str, Any]]]:
    """The rendered frames ``[H, W, 3]`` of the deterministic final policy's episodes on the first ``targets``
    evaluation targets of the trial's profile (each reset exactly as in its evaluations), and each episode's row."""
    config = RunConfig.from_dict(verify_trial(run_dir)["config"])
    if not 1 <= targets <= config.train.eval_episodes:
        raise ValueError(f"--targets must be between 1 and the profile's {config.train.eval_episodes} evaluation targets")
    env = UR5SuctionEnv(config.env.replace(render_width=width, render_height=height))
    try:
        agent, multi_agent, _ = final_policy(run_dir, env, trusted)
        frames: list[np.ndarray] = []
        rows = []
        seed = config.train.eval_seed

        def capture(*_: Any) -> None:
            frames.append(env.render_camera(camera))

        for i, xy in enumerate(evaluation_targets(env, config.train.eval_episodes, seed)[:targets]):
            reset = {"seed": seed + i, "options": {"target_xy": xy}}  # as in the trial's evaluations
            rows.append(run_episode(env, agent, multi_agent, reset, on_step=capture))
            frames += [frames[-1]] * HOLD_FRAMES
        return frames, rows
    finally:
        env.close()


def write_replay(run_dir: Path, out: Path, targets: int = 3, fps: int = 10, **render: Any) -> list[dict[str, Any]]:
    """Writes the replay of :func:`replay_frames` to ``out`` (``.gif``, or ``.mp4`` with imageio-ffmpeg installed);
    returns each episode's row (success, distances, angle)."""
    import imageio.v3 as iio

    out = Path(out)
    if out.suffix not in (".gif", ".mp4"):
        raise ValueError(f"{out}: the replay is written as .gif or .mp4")
    if out.suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ValueError("writing .mp4 needs imageio-ffmpeg: pip install -e .[video] (or write a .gif)") from None
    frames, rows = replay_frames(run_dir, targets, **render)
    timing = {"duration": 1000 / fps, "loop": 0} if out.suffix == ".gif" else {"fps": fps}
    atomic_write(out, lambda tmp: iio.imwrite(tmp, np.stack(frames), extension=out.suffix, **timing))
    return rows


ANIMATION_TARGETS = 3
ANIMATION_SIZE = (256, 192)  # small enough that the README's four GIFs stay a few hundred kB each


def write_animations(root: Path, profile: str, figures_dir: Path, tables_dir: Path, trusted: tuple[str, ...] = ()) -> list[Path]:
    """For each learner of ``profile``: its median-success trial (final evaluation; :func:`median_seed`) replayed on
    the profile's first :data:`ANIMATION_TARGETS` evaluation targets into ``<figures_dir>/animations/<profile>_<algo>.gif``,
    and ``<tables_dir>/<profile>_animations.csv`` naming the seed chosen and each episode's outcome."""
    finals = per_seed_final(load_tables(root, profile, "episodes"), load_tables(root, profile, "evals"))
    algos = sorted({algo for algo, _, _ in completed_trials(root, profile)} - set(REFERENCES))
    rows, paths = [], []
    for algo in algos:
        seed = median_seed(finals, algo)
        gif = figures_dir / "animations" / f"{profile}_{algo}.gif"
        width, height = ANIMATION_SIZE
        folder = trial_dir(root, profile, algo, seed)
        episodes = write_replay(folder, gif, ANIMATION_TARGETS, width=width, height=height, trusted=trusted)
        success = finals[(finals.algo == algo) & (finals.seed == seed) & (finals.metric == "success")]
        rows += [
            {
                "algo": algo,
                "label": label(algo),
                "seed": seed,
                "seeds": int(finals[finals.algo == algo]["seed"].nunique()),
                "final_eval_success": float(success[success.source == "final_eval"]["value"].iloc[0]),
                "target": i,
                "success": bool(episode["success"]),
                "final_horizontal_distance_m": episode["final_horizontal_distance_m"],
                "final_angle_deg": episode["final_angle_deg"],
                "animation": gif.relative_to(figures_dir.parent).as_posix(),
            }
            for i, episode in enumerate(episodes)
        ]
        paths.append(gif)
    table = tables_dir / f"{profile}_animations.csv"
    tables_dir.mkdir(parents=True, exist_ok=True)
    write_csv(table, pd.DataFrame(rows))
    return [*paths, table]
