"""What acts in a trial: a registered learner wired to the env's sizes, or a fixed reference policy (scripted IK, random)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from algorithms import Dims, Transition, get_spec, make_learner
from envs import ScriptedIKPolicy, UR5SuctionEnv
from envs.parallel import agent_observations

from ..cast import RANDOM, SCRIPTED
from ..config import RunConfig


class ReferenceAgent:
    """A fixed policy behind the learner protocol (it acts and learns nothing): the scripted IK ceiling or a
    uniform random floor."""

    def __init__(self, act: Callable[[np.ndarray], np.ndarray], rng: np.random.Generator | None = None) -> None:
        """``rng``: the generator ``act`` draws from, if any; its state is checkpointed so a resumed trial continues
        the same stream."""
        self._act, self.rng, self.env_steps, self.updates = act, rng, 0, 0

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        return self._act(obs)

    def store(self, transition: Transition) -> None:
        self.env_steps += 1

    def update(self) -> dict[str, float]:
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {"env_steps": self.env_steps, "rng": self.rng.bit_generator.state if self.rng is not None else None}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.env_steps = state["env_steps"]
        if self.rng is not None:
            self.rng.bit_generator.state = state["rng"]

    def policy_state_dict(self) -> dict[str, Any]:
        return {}


def dims_for(env: Any, multi_agent: bool) -> Dims:
    """Learner sizes for a Box env: one agent on the global observation, or one agent per action dimension
    on the per-joint observations of :func:`envs.parallel.agent_observations`."""
    obs_dim, n = env.observation_space.shape[0], env.action_space.shape[0]
    if multi_agent:
        return Dims(n, agent_observations(np.zeros(obs_dim), n).shape[-1], obs_dim, 1)
    return Dims(1, obs_dim, obs_dim, n)


def observation_view(dims: Dims, multi_agent: bool) -> Callable[[np.ndarray], np.ndarray]:
    """How agent observations ``[batch, n_agents, obs_dim]`` follow from global observations ``[batch, D]``, so the
    replay need not store them: the per-joint views, or the global observation itself for the single agent."""
    if multi_agent:
        return functools.partial(agent_observations, n_agents=dims.n_agents)
    return functools.partial(np.expand_dims, axis=1)


def build_agent(algo: str, env: UR5SuctionEnv, config: RunConfig, seed: int) -> tuple[Any, bool]:
    """The learner (or the scripted reference) for ``algo``, and whether it takes per-joint observations."""
    if algo == SCRIPTED:
        return ReferenceAgent(ScriptedIKPolicy(env.config).act), False
    if algo == RANDOM:
        rng = np.random.default_rng(seed)
        return ReferenceAgent(lambda obs: rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32), rng), False
    spec = get_spec(algo)
    dims = dims_for(env, spec.multi_agent)
    return make_learner(
        algo, dims, config.learner, seed, obs_from_state=observation_view(dims, spec.multi_agent)
    ), spec.multi_agent
