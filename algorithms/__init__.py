"""Off-policy learners: one small core (stacked networks, replay, prioritized replay, forward model) and its variants.

The package's names load on first use (PEP 562), so ``algorithms.config`` (``LearnerConfig``) imports without torch:
the analysis wing reads typed learner configs from it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .buffers import Batch, PrioritizedReplayBuffer, ReplayBuffer, SumTree, Transition
    from .config import LearnerConfig, Wiring
    from .learner import Dims, DivergenceError, OffPolicyLearner, make_learner

_HOMES = {
    "Batch": "buffers",
    "PrioritizedReplayBuffer": "buffers",
    "ReplayBuffer": "buffers",
    "SumTree": "buffers",
    "Transition": "buffers",
    "LearnerConfig": "config",
    "Wiring": "config",
    "Dims": "learner",
    "DivergenceError": "learner",
    "OffPolicyLearner": "learner",
    "make_learner": "learner",
}
__all__ = [
    "Batch",
    "Dims",
    "DivergenceError",
    "LearnerConfig",
    "OffPolicyLearner",
    "PrioritizedReplayBuffer",
    "ReplayBuffer",
    "SumTree",
    "Transition",
    "Wiring",
    "make_learner",
]


def __getattr__(name: str):
    """Imports a name's module the first time the name is used (PEP 562)."""
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOMES])
