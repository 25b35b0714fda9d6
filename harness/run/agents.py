"""What acts in a trial: a registered learner wired to the env's sizes, a fixed reference policy (scripted IK, random),
or a learner of the user's own named by its entry point ``package.module:factory``."""

from __future__ import annotations

import functools
import importlib
import re
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from algorithms import Dims, Transition, make_learner
from envs import ScriptedIKPolicy, UR5SuctionEnv
from envs.parallel import agent_observations

from ..cast import ENTRANTS, check_label, entrant_id, is_entry_point, wiring
from ..config import RunConfig


class Agent(Protocol):
    """What a trial needs of whatever acts: the registered learners, the references and outside learners all have it.

    ``act`` gets the global observation ``[obs_dim]`` (or, when the agent has ``multi_agent = True``, the per-joint
    observations ``[6, joint_obs_dim]``) and returns the action; ``store`` gets each training transition and
    ``update`` runs after it (returning what it wants recorded in ``diagnostics.parquet``, or ``{}``);
    ``state_dict``/``load_state_dict`` checkpoint everything (weights, optimizer, replay, random streams) as tensors,
    arrays and plain Python values; ``policy_state_dict`` is what ``policy.pt`` keeps (tensors and plain values: it
    is loaded with ``weights_only=True``) and ``load_policy_state_dict`` loads it for replays and tolerance rollouts.
    """

    env_steps: int
    updates: int

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray: ...
    def store(self, transition: Transition) -> None: ...
    def update(self) -> dict[str, float]: ...
    def state_dict(self) -> dict[str, Any]: ...
    def load_state_dict(self, state: dict[str, Any]) -> None: ...
    def policy_state_dict(self) -> dict[str, Any]: ...
    def load_policy_state_dict(self, state: dict[str, Any]) -> None: ...


AGENT_MEMBERS = (
    "act",
    "store",
    "update",
    "state_dict",
    "load_state_dict",
    "policy_state_dict",
    "load_policy_state_dict",
    "env_steps",
    "updates",
)
ENTRY_POINT = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_]\w*")


def stored_agent(meta: dict[str, Any], trusted: tuple[str, ...] = ()) -> str:
    """What builds a stored trial's agent again (for a replay or a rollout): its registered id, or its outside
    learner's entry point when that is one the code registers (the SB3 peers) or one the user named (``trusted``,
    from the command line). A name read from a store never chooses code to import on its own: a StoreError else."""
    from ..store import StoreError

    source = meta.get("entry_point", meta.get("algo"))
    if not isinstance(source, str):
        raise StoreError("meta.json names no learner")
    if is_entry_point(source) and source not in {e.entry_point for e in ENTRANTS.values() if e.entry_point} | set(trusted):
        raise StoreError(
            f"meta.json names the outside learner {source!r}: its code runs only when you name it (--learner {source})"
        )
    return source


def load_factory(entry_point: str) -> Callable[[UR5SuctionEnv, RunConfig, int], Agent]:
    """The factory ``package.module:factory`` names, imported; a ValueError saying what is wrong otherwise.

    The factory is called as ``factory(env, config, seed)`` (the trial's env, its :class:`RunConfig`, the seed) and
    returns an :class:`Agent`."""
    if not ENTRY_POINT.fullmatch(entry_point):
        raise ValueError(f"{entry_point!r}: an outside learner is named as package.module:factory")
    module_name, attribute = entry_point.split(":")
    try:
        factory = getattr(importlib.import_module(module_name), attribute)
    except ImportError as error:
        raise ValueError(f"{entry_point!r}: cannot import {module_name} ({error})") from None
    except AttributeError:
        raise ValueError(f"{entry_point!r}: module {module_name} has no {attribute}") from None
    if not callable(factory):
        raise ValueError(f"{entry_point!r}: {attribute} is not callable")
    return factory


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

    def load_policy_state_dict(self, state: dict[str, Any]) -> None:
        pass  # a fixed policy has no weights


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


def scripted_ik(env: UR5SuctionEnv, config: RunConfig, seed: int) -> ReferenceAgent:
    """The ceiling: the damped-least-squares controller of :mod:`envs.scripted`."""
    return ReferenceAgent(ScriptedIKPolicy(env.config).act)


def random_policy(env: UR5SuctionEnv, config: RunConfig, seed: int) -> ReferenceAgent:
    """The floor: uniform random actions from the seed's own generator."""
    rng = np.random.default_rng(seed)
    return ReferenceAgent(lambda obs: rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32), rng)


def build_agent(algo: str, env: UR5SuctionEnv, config: RunConfig, seed: int) -> tuple[Any, bool]:
    """What acts for ``algo``, and whether it takes per-joint observations: a learner of the cast wired to the env's
    sizes, or what an entry point builds (an entrant's of the cast, a reference or a peer, or an outside learner's)."""
    entrant = ENTRANTS.get(algo)
    if config.learner.update == "compiled" and (entrant is None or entrant.role == "peer"):
        raise ValueError(
            f"{algo}: learner.update = 'compiled' is the cast's gradient step; a learner of its own runs its own update "
            'and is trained with learner.update = "reference"'
        )
    if entrant is not None and entrant.entry_point is not None:
        algo = entrant.entry_point
    if not is_entry_point(algo):
        learner = wiring(algo)
        dims = dims_for(env, learner.multi_agent)
        view = observation_view(dims, learner.multi_agent)
        return make_learner(learner, dims, config.learner, seed, obs_from_state=view), learner.multi_agent
    agent = load_factory(algo)(env, config, seed)
    missing = [name for name in AGENT_MEMBERS if not hasattr(agent, name)]
    if missing:
        kind = type(agent).__name__
        raise TypeError(f"{algo} returned a {kind} without {', '.join(missing)} (see harness.run.agents.Agent)")
    if hasattr(agent, "label"):
        check_label(entrant_id(algo), agent.label)
    return agent, bool(getattr(agent, "multi_agent", False))
