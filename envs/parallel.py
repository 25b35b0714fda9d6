"""The per-joint multi-agent view of the task, following PettingZoo's ParallelEnv API.

Agent ``joint_i`` commands joint i with a one-dimensional action in [-1, 1]. Its observation is the global
observation, then its own joint angle / pi, then its one-hot id; all agents share the global reward.
``state()`` returns the global observation for centralized critics.
"""

from __future__ import annotations

import functools
import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .config import EnvConfig
from .kinematics import N_JOINTS
from .ur5_env import OBS_BOUNDS, UR5SuctionEnv

AGENTS = tuple(f"joint_{i + 1}" for i in range(N_JOINTS))
AGENT_OBS_BOUNDS = np.concatenate([OBS_BOUNDS, [2.0], np.ones(N_JOINTS)]).astype(np.float32)


def agent_observations(global_obs: np.ndarray, n_agents: int = N_JOINTS) -> np.ndarray:
    """Per-agent observations ``[..., n, D + 1 + n]`` from global observations ``[..., D]`` whose first n entries
    are the joints."""
    global_obs = np.asarray(global_obs, dtype=np.float32)
    dim = global_obs.shape[-1]
    out = np.empty(global_obs.shape[:-1] + (n_agents, dim + 1 + n_agents), np.float32)
    out[..., :dim] = global_obs[..., None, :]
    out[..., dim] = global_obs[..., :n_agents]
    out[..., dim + 1 :] = np.eye(n_agents, dtype=np.float32)
    return out


class UR5SuctionParallelEnv(ParallelEnv):
    """Six joint agents acting in parallel on one :class:`UR5SuctionEnv` (constructor arguments are passed on)."""

    metadata = {"name": "ur5_suction_reach_v0", "render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None, **overrides: Any) -> None:
        self.env = UR5SuctionEnv(config, render_mode=render_mode, **overrides)
        self.render_mode = render_mode
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._state = np.zeros(OBS_BOUNDS.size, dtype=np.float32)
        self.state_space = self.env.observation_space

    @functools.cache
    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-AGENT_OBS_BOUNDS, AGENT_OBS_BOUNDS, dtype=np.float32)

    @functools.cache
    def action_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (1,), np.float32)

    def _split(self, global_obs: np.ndarray) -> dict[str, np.ndarray]:
        self._state = global_obs
        per_agent = agent_observations(global_obs)
        return {agent: per_agent[i] for i, agent in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        """As :meth:`UR5SuctionEnv.reset`; options it does not know are dropped with a warning, not an error, since
        PettingZoo's own API test passes a dummy option."""
        options = dict(options or {})
        unknown = sorted(set(options) - set(self.env.RESET_OPTIONS))
        if unknown:
            warnings.warn(
                f"reset options {unknown} are not UR5 options and were ignored; known: {self.env.RESET_OPTIONS}", stacklevel=2
            )
            options = {key: value for key, value in options.items() if key not in unknown}
        global_obs, info = self.env.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        return self._split(global_obs), {agent: dict(info) for agent in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(f"actions missing for agents {missing}")
        joint_action = np.concatenate([self._agent_action(agent, actions[agent]) for agent in self.possible_agents])
        global_obs, reward, terminated, truncated, info = self.env.step(joint_action)
        obs = self._split(global_obs)
        agents = self.agents
        if terminated or truncated:
            self.agents = []
        return (
            obs,
            {agent: reward for agent in agents},
            {agent: terminated for agent in agents},
            {agent: truncated for agent in agents},
            {agent: dict(info) for agent in agents},
        )

    @staticmethod
    def _agent_action(agent: str, action: Any) -> np.ndarray:
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != (1,):
            raise ValueError(f"action of {agent} must hold exactly 1 value, got shape {np.shape(action)}")
        return action

    def state(self) -> np.ndarray:
        """The global observation (for centralized critics)."""
        return self._state.copy()

    def render(self) -> np.ndarray | None:
        return self.env.render()

    def close(self) -> None:
        self.env.close()
