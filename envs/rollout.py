"""One episode's row, made once: :class:`Episode` (an episode in progress, which a trial group steps itself for K
seeds' envs in lockstep and can replay to resume mid-way) and :func:`run_episode`, the plain Gymnasium loop over it
with a hook after every step.

Training (the group's loop over :class:`Episode`), evaluation, the tolerance study (per-step metrics in the hook),
the scene renders and the task report all build their rows with :class:`Episode`, so an episode's row means the
same everywhere.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np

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
# on_step(env index (0: one env), obs, action, reward, next_obs, terminated, truncated, info), after each env step
OnStep = Callable[[int, np.ndarray, np.ndarray, float, np.ndarray, bool, bool, dict[str, Any]], None]


class Episode:
    """One env's episode in progress: the current observation, the row accumulated so far, and the reset and actions
    that led here (an episode of a deterministic env is replayed from them, to resume it mid-way)."""

    def __init__(self, env: gymnasium.Env, reset: dict[str, Any]) -> None:
        self.env, self.reset, self.actions = env, reset, []
        self.obs, self.info = env.reset(**reset)
        self.row = {"return": 0.0, "length": 0, "min_horizontal_distance_m": self.info["horizontal_distance_m"]}
        self.done = False

    def step(self, action: np.ndarray, clock: Any | None = None) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Steps the env (``clock.env_s`` accumulates the seconds inside ``env.step``) and updates the row."""
        t0 = time.perf_counter() if clock is not None else 0.0
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        if clock is not None:
            clock.env_s += time.perf_counter() - t0
        row = self.row
        row["return"], row["length"] = row["return"] + reward, row["length"] + 1
        row["min_horizontal_distance_m"] = min(row["min_horizontal_distance_m"], info["horizontal_distance_m"])
        self.actions.append(action)
        self.obs, self.info, self.done = next_obs, info, terminated or truncated
        return next_obs, reward, terminated, truncated, info

    def result(self) -> dict[str, Any]:
        """The episode's row: return, success, collision, the minimum and final horizontal distance, the final height
        and angle, and the length."""
        info = self.info
        return {
            **self.row,
            "success": bool(info["is_success"]),
            "collision": bool(info["collision"]),
            "final_horizontal_distance_m": info["horizontal_distance_m"],
            "final_height_m": info["height_m"],
            "final_angle_deg": info["angle_deg"],
        }

    @classmethod
    def replay(cls, env: gymnasium.Env, reset: dict[str, Any], actions: Sequence[np.ndarray]) -> Episode:
        """The episode as it stood after ``actions``, rebuilt by resetting ``env`` the same way and stepping them."""
        episode = cls(env, reset)
        for action in actions:
            episode.step(np.asarray(action))
        return episode


def run_episode(
    env: gymnasium.Env,
    policy: Callable[[np.ndarray], np.ndarray],
    reset: dict[str, Any],
    on_step: OnStep | None = None,
    clock: Any | None = None,
) -> dict[str, Any]:
    """One episode of ``env`` under ``policy(obs) -> action``, reset with ``reset``, calling ``on_step`` after each
    step; returns its row (:meth:`Episode.result`, in :data:`ROW_KEYS` order). ``clock`` (anything with an ``env_s``
    attribute) accumulates the seconds inside ``env.step``."""
    episode = Episode(env, reset)
    while not episode.done:
        obs = episode.obs
        action = policy(obs)
        next_obs, reward, terminated, truncated, info = episode.step(action, clock)
        if on_step is not None:
            on_step(0, obs, action, reward, next_obs, terminated, truncated, info)
    return {key: episode.result()[key] for key in ROW_KEYS}
