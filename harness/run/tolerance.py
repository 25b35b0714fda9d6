"""Success rate of the final policies as a function of the success thresholds (the tolerance study).

A success ends an episode at the first step that meets the thresholds, and the deterministic policy's
actions do not depend on the thresholds (the observation does not hold them). So one rollout per target in
which success never ends the episode answers every threshold at once: under thresholds T the episode
succeeds iff some step before the first collision meets T.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import torch

from envs import UR5SuctionEnv
from envs.parallel import agent_observations
from envs.rollout import run_episode
from envs.task import Metrics, meets_thresholds

from ..cast import REFERENCES
from ..config import RunConfig
from ..store import completed_trials, read_json, write_csv
from ..thresholds import thresholds_of
from .replay import final_policy
from .rollout import evaluation_targets

# (criterion, thresholds swept); the other two criteria stay at the profile's values.
GRID = {
    "horizontal_m": np.array([0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.04, 0.05, 0.075, 0.10]),
    "height_max_m": np.array([0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.075, 0.10]),
    "angle_deg": np.array([2.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 45.0]),
}
# A horizontal threshold of a nanometre: no rollout meets it, so success never ends one (the other thresholds,
# which also place the reachable target region, stay as they are).
NEVER_SUCCEEDS = {"success_horizontal_m": 1e-9}


def rollout_metrics(env: UR5SuctionEnv, agent, multi_agent: bool, targets: np.ndarray, seed: int) -> np.ndarray:
    """Per-step (horizontal m, height m, angle deg) of the deterministic policy on each target, ``[targets, steps, 3]``;
    steps after a collision or the time limit are NaN."""
    n = env.action_space.shape[0]
    out = np.full((len(targets), env.config.max_episode_steps, 3), np.nan)

    def policy(obs: np.ndarray) -> np.ndarray:
        return agent.act(agent_observations(obs, n) if multi_agent else obs, explore=False).reshape(n)

    for i, xy in enumerate(targets):
        steps = []

        def record(_, obs, action, reward, next_obs, terminated, truncated, info) -> None:
            if not info["collision"]:
                steps.append((info["horizontal_distance_m"], info["height_m"], info["angle_deg"]))

        run_episode(env, policy, {"seed": seed + i, "options": {"target_xy": xy}}, record)
        if steps:
            out[i, : len(steps)] = steps
    return out


def success_under(
    metrics: np.ndarray, horizontal_m: float, height_min_m: float, height_max_m: float, angle_deg: float
) -> np.ndarray:
    """Per target: whether any recorded step meets the thresholds, by the env's own rule (:func:`envs.task.meets_thresholds`)."""
    steps = Metrics(metrics[..., 0], metrics[..., 1], metrics[..., 2])
    return meets_thresholds(steps, horizontal_m, height_min_m, height_max_m, angle_deg).any(axis=-1)


def tolerance_rows(metrics: np.ndarray, config: RunConfig) -> list[dict]:
    """Success rate for every threshold of :data:`GRID`, the other criteria at the profile's values."""
    env = config.env
    base = thresholds_of(env)
    rows = []
    for criterion, values in GRID.items():
        for value in values:
            t = {**base, criterion: float(value)}
            rate = success_under(metrics, t["horizontal_m"], env.success_height_min_m, t["height_max_m"], t["angle_deg"]).mean()
            rows.append({"criterion": criterion, "threshold": float(value), "success_rate": float(rate)})
    return rows


def tolerance_table(root: Path, profile: str, trusted: tuple[str, ...] = ()) -> pd.DataFrame:
    """Rolls out every complete learner trial's final policy on the profile's evaluation targets (``trusted``: the
    outside learners the user named, whose code may be imported); one row per (algo, seed, criterion, threshold)."""
    rows = []
    for algo, seed, folder in completed_trials(root, profile):
        if algo in REFERENCES:
            continue
        config = RunConfig.from_dict(read_json(folder / "meta.json")["config"])
        torch.set_num_threads(config.train.torch_threads)  # as in training: never oversubscribe a sweep running beside
        env = UR5SuctionEnv(config.env.replace(**NEVER_SUCCEEDS))
        agent, multi_agent, _ = final_policy(folder, env, trusted)
        targets = evaluation_targets(env, config.train.eval_episodes, config.train.eval_seed)
        metrics = rollout_metrics(env, agent, multi_agent, targets, config.train.eval_seed)
        env.close()
        rows += [{"algo": algo, "seed": seed, **row} for row in tolerance_rows(metrics, config)]
    if not rows:
        raise FileNotFoundError(f"no complete learner trials of profile {profile!r} under {root}")
    return pd.DataFrame(rows)


def write_tolerance_table(root: Path, profile: str, out_dir: Path, trusted: tuple[str, ...] = ()) -> Path:
    """``<out_dir>/<profile>_tolerance.csv`` (the figure reads it; rollouts take seconds per trial)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{profile}_tolerance.csv"
    write_csv(path, tolerance_table(root, profile, trusted))
    return path
