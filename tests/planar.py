"""A planar n-joint reach: the same task structure (joint increments, shaped reward, success bonus, time limit)
on a pure-numpy arm, small enough that a correct learner solves it in seconds. Used by the learning tests.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class PlanarReachEnv(gym.Env):
    """Tip of an n-link planar arm (total length 1 m) to a goal point; obs = q / pi, tip, goal, goal - tip."""

    def __init__(
        self, n_joints: int = 2, max_episode_steps: int = 50, max_joint_step_rad: float = 0.1, success_distance_m: float = 0.05
    ) -> None:
        if n_joints < 1:
            raise ValueError(f"n_joints must be >= 1, got {n_joints}")
        self.n = n_joints
        self.lengths = np.full(n_joints, 1.0 / n_joints)
        self.max_episode_steps, self.max_joint_step_rad, self.success_distance_m = (
            max_episode_steps,
            max_joint_step_rad,
            success_distance_m,
        )
        self.home_q = np.concatenate([[np.pi / 4], np.full(n_joints - 1, np.pi / 2 / max(n_joints - 1, 1))])
        self.action_space = spaces.Box(-1.0, 1.0, (n_joints,), np.float32)
        bounds = np.concatenate([np.full(n_joints, 2.0), np.full(6, 2.0)]).astype(np.float32)
        self.observation_space = spaces.Box(-bounds, bounds, dtype=np.float32)
        self.q = self.home_q.copy()
        self.goal = np.zeros(2)
        self.steps = 0

    def tip(self) -> np.ndarray:
        angles = np.cumsum(self.q)
        return np.array([np.sum(self.lengths * np.cos(angles)), np.sum(self.lengths * np.sin(angles))])

    def _obs(self) -> np.ndarray:
        tip = self.tip()
        return np.concatenate([self.q / np.pi, tip, self.goal, self.goal - tip]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        radius, angle = self.np_random.uniform(0.3, 0.9), self.np_random.uniform(0.0, np.pi / 2)
        self.goal = radius * np.array([np.cos(angle), np.sin(angle)])
        self.q, self.steps = self.home_q.copy(), 0
        return self._obs(), {"is_success": False, "distance_m": float(np.linalg.norm(self.goal - self.tip()))}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        action = np.asarray(action, np.float64)
        if action.shape != (self.n,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be {self.n} finite numbers, got {action!r}")
        self.q = np.clip(self.q + np.clip(action, -1, 1) * self.max_joint_step_rad, -2 * np.pi, 2 * np.pi)
        self.steps += 1
        distance = float(np.linalg.norm(self.goal - self.tip()))
        success = distance <= self.success_distance_m
        reward = 10.0 if success else -float(np.tanh(distance / 0.2))
        truncated = not success and self.steps >= self.max_episode_steps
        return self._obs(), reward, success, truncated, {"is_success": success, "distance_m": distance}
