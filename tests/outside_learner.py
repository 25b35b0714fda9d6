"""An outside learner, as a user would write one: not registered anywhere, run as
``--algos outside_learner:hill_climber`` (with this folder on PYTHONPATH)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


class HillClimber:
    """A linear policy improved by random search on episode returns: small, deterministic for its seed, and enough
    to exercise every part of the Agent protocol (``harness.run.agents.Agent``)."""

    def __init__(self, obs_dim: int, action_dim: int, episode_steps: int, seed: int, sigma: float = 0.1) -> None:
        self.rng, self.episode_steps, self.steps_in_episode = np.random.default_rng(seed), episode_steps, 0
        self.sigma = sigma
        self.weights = np.zeros((action_dim, obs_dim))
        self.trial = self.weights.copy()
        self.best_return, self.episode_return = -np.inf, 0.0
        self.env_steps, self.updates = 0, 0

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        weights = self.trial if explore else self.weights
        return np.tanh(weights @ obs).astype(np.float32)

    def store(self, transition: Any) -> None:
        self.env_steps, self.steps_in_episode = self.env_steps + 1, self.steps_in_episode + 1
        self.episode_return += float(transition.reward)
        if transition.terminated or self.steps_in_episode == self.episode_steps:  # the episode ended: keep the better
            if self.episode_return > self.best_return:
                self.best_return, self.weights = self.episode_return, self.trial
            self.trial = self.weights + self.sigma * self.rng.standard_normal(self.weights.shape)
            self.episode_return, self.steps_in_episode = 0.0, 0

    def update(self) -> dict[str, float]:
        self.updates += 1
        return {"best_return": float(self.best_return) if np.isfinite(self.best_return) else 0.0}

    def state_dict(self) -> dict[str, Any]:
        return {
            "weights": self.weights,
            "trial": self.trial,
            "best_return": self.best_return,
            "episode_return": self.episode_return,
            "steps_in_episode": self.steps_in_episode,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.weights, self.trial = state["weights"], state["trial"]
        self.best_return, self.episode_return = state["best_return"], state["episode_return"]
        self.steps_in_episode = state["steps_in_episode"]
        self.env_steps, self.updates = state["env_steps"], state["updates"]
        self.rng.bit_generator.state = state["rng"]

    def policy_state_dict(self) -> dict[str, Any]:
        return {"weights": torch.from_numpy(self.weights.copy())}

    def load_policy_state_dict(self, state: dict[str, Any]) -> None:
        self.weights = state["weights"].numpy()


def hill_climber(env, config, seed: int) -> HillClimber:
    """The factory the harness calls: ``factory(env, config, seed)``; its one knob, the search step ``sigma``, from the
    configuration's ``[entrant]`` section."""
    sigma = float(config.entrant_knobs.get("sigma", 0.1))
    return HillClimber(env.observation_space.shape[0], env.action_space.shape[0], config.env.max_episode_steps, seed, sigma)
