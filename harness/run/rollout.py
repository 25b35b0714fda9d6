"""Episodes: the seeds of training episodes, the fixed evaluation targets, one episode, one evaluation."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from algorithms import Transition
from envs import UR5SuctionEnv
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
    """Runs one episode; stores transitions and updates when exploring. Returns the episode's row values."""
    n = env.action_space.shape[0]
    view = (lambda o: agent_observations(o, n)) if multi_agent else (lambda o: o)
    clock = time.perf_counter
    obs, info = env.reset(**reset_kwargs)
    agent_obs = view(obs)
    total, length, min_horizontal, done = 0.0, 0, info["horizontal_distance_m"], False
    while not done:
        action = agent.act(agent_obs, explore)
        t0 = clock()
        next_obs, reward, terminated, truncated, info = env.step(action.reshape(n))
        t1 = clock()
        next_agent_obs = view(next_obs)
        if explore:
            agent.store(Transition(agent_obs, obs, action, reward, next_agent_obs, next_obs, terminated))
            t2 = clock()
            agent.update()
            if times is not None:
                times.update_s += clock() - t2
        if times is not None:
            times.env_s += t1 - t0
        obs, agent_obs = next_obs, next_agent_obs
        total, length = total + reward, length + 1
        min_horizontal = min(min_horizontal, info["horizontal_distance_m"])
        done = terminated or truncated
    return {
        "return": total,
        "success": bool(info["is_success"]),
        "collision": bool(info["collision"]),
        "min_horizontal_distance_m": min_horizontal,
        "final_horizontal_distance_m": info["horizontal_distance_m"],
        "final_height_m": info["height_m"],
        "final_angle_deg": info["angle_deg"],
        "length": length,
    }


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
