"""The algorithms the harness can run: the paper's four, two ablations, and how each wires the core.

A new variant is one entry here: it picks per-joint agents or one agent, a local or centralized critic,
and uniform, TD-error or curiosity-prioritized replay (the harness names it in ``harness/cast.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .buffers import ObsFromState
from .config import LearnerConfig
from .learner import Dims, OffPolicyLearner


@dataclass(frozen=True)
class AlgorithmSpec:
    """Capabilities of a registered algorithm."""

    id: str
    multi_agent: bool
    """One agent per joint on agent observations (True) or one agent on the global observation (False)."""
    centralized_critic: bool
    """Critics see the global state and every agent's action (CTDE)."""
    priority: str | None
    """Replay priority: None (uniform), 'td' (|TD error|) or 'curiosity' (forward-model residual)."""
    description: str


ALGORITHMS: dict[str, AlgorithmSpec] = {
    spec.id: spec
    for spec in (
        AlgorithmSpec(
            "ddpg", True, False, None, "six independent per-joint DDPG learners, each critic on its own obs and action"
        ),
        AlgorithmSpec("ddpg_single", False, False, None, "one DDPG agent driving all six joints from the global observation"),
        AlgorithmSpec("maddpg", True, True, None, "six per-joint actors, centralized critics Q_i(s, a_1..a_6), uniform replay"),
        AlgorithmSpec("cd_maddpg", True, True, "curiosity", "MADDPG with curiosity-driven prioritized replay (CD-PER)"),
        AlgorithmSpec("maddpg_td_per", True, True, "td", "ablation: MADDPG with TD-error prioritized replay"),
        AlgorithmSpec("ddpg_single_cd_per", False, False, "curiosity", "ablation: the single agent with CD-PER"),
    )
}
PAPER_ALGORITHMS = ("ddpg", "ddpg_single", "maddpg", "cd_maddpg")


def get_spec(algo_id: str) -> AlgorithmSpec:
    """The spec of a registered algorithm, with the known ids in the error."""
    try:
        return ALGORITHMS[algo_id]
    except KeyError:
        raise ValueError(f"unknown algorithm {algo_id!r}; known: {', '.join(ALGORITHMS)}") from None


def make_learner(
    algo_id: str, dims: Dims, config: LearnerConfig, seed: int, obs_from_state: ObsFromState | None = None
) -> OffPolicyLearner:
    """Builds a registered algorithm's learner for the given sizes (``obs_from_state``: see :class:`ReplayBuffer`)."""
    spec = get_spec(algo_id)
    if not spec.multi_agent and dims.n_agents != 1:
        raise ValueError(f"{algo_id} is single-agent: dims.n_agents must be 1, got {dims.n_agents}")
    return OffPolicyLearner(
        dims, config, seed, centralized_critic=spec.centralized_critic, priority=spec.priority, obs_from_state=obs_from_state
    )
