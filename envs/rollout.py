"""The one rollout loop: K envs stepped in lockstep, one episode each, with a hook after every step.

Training (store and update in the hook), evaluation, the tolerance study (per-step metrics in the hook), the
scene renders and the task report all run their episodes through :func:`run_episodes`, so an episode's row
means the same everywhere. With K = 1 it is the plain Gymnasium loop: reset, then act and step until the
episode terminates or is truncated.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np

# act(indices of the envs still running, their observations) -> their actions, in the same order
Act = Callable[[list[int], list[np.ndarray]], list[np.ndarray]]
ROW_KEYS = (
    "return",
    "success",
    "collision",
    "min_horizontal_distance_m",
    "final_horizontal_distance_m",
    "final_height_m",
    "final_angle_deg",
    "length",
)
# on_step(env index, obs, action, reward, next_obs, terminated, truncated, info), after each env step
OnStep = Callable[[int, np.ndarray, np.ndarray, float, np.ndarray, bool, bool, dict[str, Any]], None]


def run_episodes(
    envs: Sequence[gymnasium.Env],
    act: Act,
    resets: Sequence[dict[str, Any]],
    on_step: OnStep | None = None,
    clock: Any | None = None,
) -> list[dict[str, Any]]:
    """Runs one episode in each env (reset with ``resets[k]``) in lockstep; returns one row per env: return, success,
    collision, the minimum and final horizontal distance, the final height and angle, and the length. ``clock``
    (anything with an ``env_s`` attribute) accumulates the seconds inside ``env.step``."""
    if len(envs) != len(resets):
        raise ValueError(f"{len(envs)} envs but {len(resets)} reset arguments")
    obs, rows, infos = [], [], []
    for env, reset in zip(envs, resets):
        first, info = env.reset(**reset)
        obs.append(first)
        infos.append(info)
        rows.append({"return": 0.0, "length": 0, "min_horizontal_distance_m": info["horizontal_distance_m"]})
    running = list(range(len(envs)))
    while running:
        actions = act(running, [obs[k] for k in running])
        still = []
        for k, action in zip(running, actions):
            t0 = time.perf_counter() if clock is not None else 0.0
            next_obs, reward, terminated, truncated, info = envs[k].step(action)
            if clock is not None:
                clock.env_s += time.perf_counter() - t0
            if on_step is not None:
                on_step(k, obs[k], action, reward, next_obs, terminated, truncated, info)
            row = rows[k]
            row["return"], row["length"] = row["return"] + reward, row["length"] + 1
            row["min_horizontal_distance_m"] = min(row["min_horizontal_distance_m"], info["horizontal_distance_m"])
            obs[k], infos[k] = next_obs, info
            if not (terminated or truncated):
                still.append(k)
        running = still
    for row, info in zip(rows, infos):
        row.update(
            success=bool(info["is_success"]),
            collision=bool(info["collision"]),
            final_horizontal_distance_m=info["horizontal_distance_m"],
            final_height_m=info["height_m"],
            final_angle_deg=info["angle_deg"],
        )
    return [{key: row[key] for key in ROW_KEYS} for row in rows]


def run_episode(
    env: gymnasium.Env,
    policy: Callable[[np.ndarray], np.ndarray],
    reset: dict[str, Any],
    on_step: OnStep | None = None,
    clock: Any | None = None,
) -> dict[str, Any]:
    """One episode of one env under ``policy(obs) -> action`` (:func:`run_episodes` with K = 1)."""
    return run_episodes([env], lambda _, batch: [policy(batch[0])], [reset], on_step, clock)[0]
