"""Episodes: the seeds of training episodes, the fixed evaluation targets, one policy episode, one evaluation."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from envs import UR5SuctionEnv, rollout
from envs.parallel import agent_observations


def episode_seed(seed: int, episode: int) -> int:
    """The env seed of training episode ``episode`` of trial ``seed``: resumable without saving the env's RNG."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


def evaluation_targets(env: UR5SuctionEnv, n: int, seed: int) -> np.ndarray:
    """The fixed evaluation set ``[n, 2]``: the same targets for every algorithm and seed of a profile."""
    rng = np.random.default_rng(seed)
    return np.array([env.region.sample(rng) for _ in range(n)])


@dataclass
class Diagnostics:
    """Means of what the learner's updates report (losses, mean Q, pre-clip gradient norms, clipped share, priority
    ESS) over each evaluation interval: one row per interval, written to ``diagnostics.parquet``."""

    rows: list[dict] = field(default_factory=list)
    sums: dict[str, float] = field(default_factory=dict)
    count: int = 0

    def add(self, values: dict[str, float]) -> None:
        for key, value in values.items():
            self.sums[key] = self.sums.get(key, 0.0) + value
        self.count += 1

    def close_interval(self, episode: int, env_steps: int, updates: int) -> None:
        """Ends the interval at ``episode``: one row of means (none when no update ran in it)."""
        if self.count:
            means = {key: total / self.count for key, total in self.sums.items()}
            self.rows.append({"episode": episode, "env_steps": env_steps, "updates": updates, "n_updates": self.count, **means})
        self.sums, self.count = {}, 0


@dataclass
class EpisodeTimes:
    """Seconds of training spent inside ``env.step`` and inside the learner's ``update`` (gradient steps);
    the rest of a trial's wall time (acting, storing, evaluation, bookkeeping) is overhead."""

    env_s: float = 0.0
    update_s: float = 0.0


def run_episode(env, agent, multi_agent: bool, reset_kwargs: dict, on_step: rollout.OnStep | None = None) -> dict[str, Any]:
    """One episode of ``agent``'s deterministic policy through :func:`envs.rollout.run_episode`, calling ``on_step``
    after each step (a replay renders there); returns the row values. (Training episodes are the group's own loop.)"""
    n = env.action_space.shape[0]

    def policy(obs: np.ndarray) -> np.ndarray:
        return agent.act(agent_observations(obs, n) if multi_agent else obs, False).reshape(n)

    return rollout.run_episode(env, policy, reset_kwargs, on_step)


def evaluate_per_target(env, agent, multi_agent: bool, targets: np.ndarray, seed: int) -> list[dict[str, Any]]:
    """One row per fixed target: its index and position, then the deterministic policy's episode on it."""
    return [
        {
            "target": i,
            "target_x_m": float(xy[0]),
            "target_y_m": float(xy[1]),
            **run_episode(env, agent, multi_agent, {"seed": seed + i, "options": {"target_xy": xy}}),
        }
        for i, xy in enumerate(targets)
    ]


def summarize_evaluation(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Means over the targets of :func:`evaluate_per_target`'s rows (success and collision as rates)."""
    frame = pd.DataFrame(rows)
    out = {k: float(frame[k].mean()) for k in rollout.ROW_KEYS if k not in ("success", "collision")}
    out.update(success_rate=float(frame["success"].mean()), collision_rate=float(frame["collision"].mean()))
    return out
