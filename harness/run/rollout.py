"""Episodes: the seeds of training episodes, the fixed evaluation targets, one episode, one evaluation."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from algorithms import Transition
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
class EpisodeTimes:
    """Seconds of training spent inside ``env.step`` and inside the learner's ``update`` (gradient steps);
    the rest of a trial's wall time (acting, storing, evaluation, bookkeeping) is overhead."""

    env_s: float = 0.0
    update_s: float = 0.0


def run_episode(
    env, agent, multi_agent: bool, explore: bool, reset_kwargs: dict, times: EpisodeTimes | None = None
) -> dict[str, Any]:
    """Runs one episode of ``agent`` through :func:`envs.rollout.run_episode`; when exploring it stores every transition
    and lets the agent update after each step. Returns the episode's row values."""
    n = env.action_space.shape[0]
    view = (lambda o: agent_observations(o, n)) if multi_agent else (lambda o: o)

    def policy(obs: np.ndarray) -> np.ndarray:
        return agent.act(view(obs), explore).reshape(n)

    def learn(_: int, obs, action, reward, next_obs, terminated, truncated, info) -> None:
        action = action.reshape(n, 1) if multi_agent else action
        agent.store(Transition(view(obs), obs, action, reward, view(next_obs), next_obs, terminated))
        start = time.perf_counter()
        agent.update()
        if times is not None:
            times.update_s += time.perf_counter() - start

    return rollout.run_episode(env, policy, reset_kwargs, learn if explore else None, times)


def evaluate(env, agent, multi_agent: bool, targets: np.ndarray, seed: int) -> dict[str, float]:
    """Means over the fixed targets of the deterministic policy's episodes."""
    rows = [
        run_episode(env, agent, multi_agent, False, {"seed": seed + i, "options": {"target_xy": xy}})
        for i, xy in enumerate(targets)
    ]
    frame = pd.DataFrame(rows)
    out = {
        k: float(frame[k].mean())
        for k in (
            "return",
            "min_horizontal_distance_m",
            "final_horizontal_distance_m",
            "final_height_m",
            "final_angle_deg",
            "length",
        )
    }
    out.update(success_rate=float(frame["success"].mean()), collision_rate=float(frame["collision"].mean()))
    return out
